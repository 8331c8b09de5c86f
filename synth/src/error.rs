//! The one error type of `rled-synth`: bad settings, named by field.

/// A setting that cannot be used, with the field it came from, the value and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {reason}")]
pub struct SynthError {
    /// Dotted path of the offending setting, e.g. `gains.gamma`.
    pub field: String,
    /// The value as the user wrote it.
    pub value: String,
    /// Why it cannot be used.
    pub reason: String,
}

impl SynthError {
    /// Build an error for `field` holding `value`.
    pub fn new(field: impl Into<String>, value: impl ToString, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// A number as a person writes it: shortest round-trip digits, in exponent form when it
/// is very large or very small (`1e-300`, not three hundred zeros).
pub fn num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e9).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Check that `x` is finite and strictly positive.
pub fn positive(field: &str, x: f64) -> Result<(), SynthError> {
    if !x.is_finite() {
        Err(SynthError::new(field, num(x), "must be a finite number"))
    } else if x <= 0.0 {
        Err(SynthError::new(field, num(x), "must be > 0"))
    } else {
        Ok(())
    }
}

/// Check that `x` is finite and non-negative.
pub fn non_negative(field: &str, x: f64) -> Result<(), SynthError> {
    if !x.is_finite() {
        Err(SynthError::new(field, num(x), "must be a finite number"))
    } else if x < 0.0 {
        Err(SynthError::new(field, num(x), "must be >= 0"))
    } else {
        Ok(())
    }
}

/// Check that `x` is finite.
pub fn finite(field: &str, x: f64) -> Result<(), SynthError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(SynthError::new(field, num(x), "must be a finite number"))
    }
}

/// Check that a list has exactly `n` entries.
pub fn length(field: &str, got: usize, n: usize) -> Result<(), SynthError> {
    if got == n {
        Ok(())
    } else {
        Err(SynthError::new(
            field,
            format!("<{got} entries>"),
            format!("must have exactly {n} entries"),
        ))
    }
}

/// Serde helper: a list of exactly `K` numbers (serde's fixed-size arrays would silently
/// ignore extra entries). Use as `#[serde(deserialize_with = "exact_array")]`.
pub fn exact_array<'de, D: serde::Deserializer<'de>, const K: usize>(
    d: D,
) -> Result<[f64; K], D::Error> {
    let v = <Vec<f64> as serde::Deserialize>::deserialize(d)?;
    <[f64; K]>::try_from(v.as_slice()).map_err(|_| {
        serde::de::Error::custom(format!("must have exactly {K} entries, got {}", v.len()))
    })
}

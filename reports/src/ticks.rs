//! Axis scales and tick labels: one formatter for every figure. Linear ticks are
//! `k · m · 10^e` (m ∈ {1, 2, 5}) written from the integers, so labels on one axis never
//! repeat and never read "-0"; the step grows until the labels do not overlap at the
//! drawn size. Log axes are labelled at decades (1, 2, 5 × 10^k when the axis spans less
//! than two), minor ticks carry no label.

/// Tick values with their labels.
pub type Labels = [(f64, String)];

/// Whether a set of labels can be drawn (no overlaps, inside the canvas).
pub type Fits<'a> = &'a dyn Fn(&Labels) -> bool;

/// One axis: the range drawn and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    /// Lower end (data units).
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Logarithmic.
    pub log: bool,
    /// Counts: ticks at integers only.
    pub integer: bool,
}

impl Scale {
    /// Where `v` falls, 0 at `lo` and 1 at `hi`.
    pub fn frac(&self, v: f64) -> f64 {
        if self.log {
            (libm::log(v) - libm::log(self.lo)) / (libm::log(self.hi) - libm::log(self.lo))
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    /// Whether `v` can be drawn on this axis.
    pub fn accepts(&self, v: f64) -> bool {
        v.is_finite() && (!self.log || v > 0.0)
    }

    /// A scale covering the finite values (positive ones on a log axis), padded by
    /// `pad` of the span (a factor on a log axis), not below 0 when no value is.
    pub fn from_values(values: &[f64], log: bool, pad: f64) -> Option<Scale> {
        let (lo, hi) = values
            .iter()
            .filter(|v| v.is_finite() && (!log || **v > 0.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if lo > hi {
            return None;
        }
        let (lo2, hi2) = if log {
            if hi > lo {
                let f = libm::pow(hi / lo, pad);
                (lo / f, hi * f)
            } else {
                (lo / 2.0, hi * 2.0)
            }
        } else if hi > lo {
            let p = pad * (hi - lo);
            let l = if lo >= 0.0 { (lo - p).max(0.0) } else { lo - p };
            (l, hi + p)
        } else {
            let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
            let l = if lo >= 0.0 { (lo - d).max(0.0) } else { lo - d };
            (l, hi + d)
        };
        Some(Scale {
            lo: lo2,
            hi: hi2,
            log,
            integer: false,
        })
    }
}

/// Ticks of one axis.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ticks {
    /// Labelled ticks `(value, label)`.
    pub major: Vec<(f64, String)>,
    /// Unlabelled minor ticks (log axes).
    pub minor: Vec<f64>,
}

/// `n · 10^e` with `d` decimals (`e < 0`) written from the integer, so that no float noise
/// and no "-0" can appear.
fn decimal(n: i64, e: i32) -> String {
    if n == 0 {
        return "0".into();
    }
    let sign = if n < 0 { "-" } else { "" };
    let a = n.unsigned_abs();
    if e >= 0 {
        return format!("{sign}{a}{}", "0".repeat(e as usize));
    }
    let d = (-e) as usize;
    let s = format!("{a:0>width$}", width = d + 1);
    let (int, frac) = s.split_at(s.len() - d);
    format!("{sign}{int}.{frac}")
}

/// `n · 10^e` as `m.mmme±x`, normalised per label and without trailing zeros (exact, so
/// distinct values give distinct labels).
fn scientific(n: i64, e: i32) -> String {
    if n == 0 {
        return "0".into();
    }
    let sign = if n < 0 { "-" } else { "" };
    let digits = n.unsigned_abs().to_string();
    let trimmed = digits.trim_end_matches('0');
    let exp = e + digits.len() as i32 - 1;
    let (first, rest) = trimmed.split_at(1);
    if rest.is_empty() {
        format!("{sign}{first}e{exp}")
    } else {
        format!("{sign}{first}.{rest}e{exp}")
    }
}

/// The label of `m · 10^k` on a log axis.
pub fn log_label(m: i64, k: i32) -> String {
    if (-4..=5).contains(&k) {
        decimal(m, k)
    } else {
        format!("{m}e{k}")
    }
}

/// Linear ticks between `lo` and `hi`: the smallest step `m · 10^e` giving at most
/// `max_count` ticks whose labels `fits`.
pub fn linear(lo: f64, hi: f64, integer: bool, max_count: usize, fits: Fits<'_>) -> Ticks {
    let span = hi - lo;
    if span.is_nan() || span <= 0.0 || !span.is_finite() {
        return Ticks::default();
    }
    let mut e = libm::log10(span / max_count.max(2) as f64).floor() as i32 - 1;
    let mut best: Option<Vec<(f64, String)>> = None;
    for _ in 0..40 {
        for m in [1i64, 2, 5] {
            let step = m as f64 * 10f64.powi(e);
            if integer && step < 1.0 {
                continue;
            }
            let k0 = (lo / step - 1e-9).ceil() as i64;
            let k1 = (hi / step + 1e-9).floor() as i64;
            if k1 < k0 {
                return Ticks {
                    major: best.unwrap_or_default(),
                    minor: vec![],
                };
            }
            let count = (k1 - k0 + 1) as usize;
            if count > max_count.max(2) {
                continue;
            }
            let max_abs = lo.abs().max(hi.abs());
            let sci = max_abs >= 1e5 || e < -4;
            let ticks: Vec<(f64, String)> = (k0..=k1)
                .map(|k| {
                    let v = (k * m) as f64 * 10f64.powi(e);
                    let l = if sci {
                        scientific(k * m, e)
                    } else {
                        decimal(k * m, e)
                    };
                    (v, l)
                })
                .collect();
            if count >= 2 && fits(&ticks) {
                return Ticks {
                    major: ticks,
                    minor: vec![],
                };
            }
            if best.is_none() || count >= 2 {
                best = Some(ticks);
            }
        }
        e += 1;
    }
    Ticks::default()
}

/// Log ticks between `lo` and `hi` (both > 0). Candidates are `m · 10^k`; decades are
/// labelled first, then 5s and 2s when fewer than two decades fall on the axis, then the
/// rest; a candidate whose label does not `fit` beside those already taken is dropped.
pub fn log(lo: f64, hi: f64, fits: Fits<'_>) -> Ticks {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Ticks::default();
    }
    let k0 = libm::log10(lo).floor() as i32;
    let k1 = libm::log10(hi).ceil() as i32;
    // (value, label, priority)
    let mut cand: Vec<(f64, String, u8)> = Vec::new();
    for k in k0..=k1 {
        for m in 1..=9i64 {
            let v = m as f64 * 10f64.powi(k);
            if v < lo * (1.0 - 1e-12) || v > hi * (1.0 + 1e-12) {
                continue;
            }
            let p = match m {
                1 => 0,
                5 => 1,
                2 => 2,
                _ => 3,
            };
            cand.push((v, log_label(m, k), p));
        }
    }
    let decades = cand.iter().filter(|c| c.2 == 0).count();
    let labelled_max = if decades >= 2 {
        0
    } else if cand.iter().filter(|c| c.2 <= 2).count() >= 2 {
        2
    } else {
        3
    };
    let mut order: Vec<usize> = (0..cand.len()).collect();
    order.sort_by_key(|&i| (cand[i].2, i));
    let mut taken: Vec<usize> = Vec::new();
    for i in order {
        if cand[i].2 > labelled_max {
            continue;
        }
        let mut t = taken.clone();
        t.push(i);
        t.sort_unstable();
        let ticks: Vec<(f64, String)> = t.iter().map(|&j| (cand[j].0, cand[j].1.clone())).collect();
        if fits(&ticks) {
            taken = t;
        }
    }
    let major: Vec<(f64, String)> = taken
        .iter()
        .map(|&j| (cand[j].0, cand[j].1.clone()))
        .collect();
    // Minor ticks: the unlabelled candidates, unless the decades are too dense for them.
    let minor = if k1 - k0 <= 6 {
        cand.iter()
            .enumerate()
            .filter(|(j, _)| !taken.contains(j))
            .map(|(_, c)| c.0)
            .collect()
    } else {
        vec![]
    };
    Ticks { major, minor }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(_: &[(f64, String)]) -> bool {
        true
    }

    #[test]
    fn decimals_are_exact_and_never_negative_zero() {
        assert_eq!(decimal(0, -3), "0");
        assert_eq!(decimal(-5, -1), "-0.5");
        assert_eq!(decimal(15, -1), "1.5");
        assert_eq!(decimal(-2, -3), "-0.002");
        assert_eq!(decimal(4, 2), "400");
        assert_eq!(scientific(25, -6), "2.5e-5");
        assert_eq!(scientific(55, -7), "5.5e-6");
        assert_eq!(scientific(-100, -7), "-1e-5");
        assert_eq!(scientific(12, 5), "1.2e6");
    }

    #[test]
    fn linear_ticks_are_distinct_and_bounded() {
        let t = linear(-0.0123, 0.0311, false, 8, &all);
        let labels: Vec<&str> = t.major.iter().map(|m| m.1.as_str()).collect();
        assert!(labels.len() >= 3 && labels.len() <= 8, "{labels:?}");
        let mut d = labels.clone();
        d.dedup();
        assert_eq!(d.len(), labels.len(), "{labels:?}");
        assert!(!labels.iter().any(|l| {
            l.starts_with("-0")
                && l.trim_start_matches("-0")
                    .trim_start_matches('.')
                    .chars()
                    .all(|c| c == '0')
        }));
        assert!(labels.contains(&"0"), "{labels:?}");
    }

    #[test]
    fn count_axes_tick_integers() {
        let t = linear(0.0, 3.3, true, 10, &all);
        for (v, l) in &t.major {
            assert_eq!(v.fract(), 0.0);
            assert!(!l.contains('.'), "{l}");
        }
    }

    #[test]
    fn log_axes_label_decades() {
        let t = log(3e-4, 2.0, &all);
        let labels: Vec<&str> = t.major.iter().map(|m| m.1.as_str()).collect();
        assert_eq!(labels, ["0.001", "0.01", "0.1", "1"]);
        assert!(t.minor.len() > 20);
        // Less than a decade: 2 and 5 as well.
        let t = log(5e-4, 2e-3, &all);
        let labels: Vec<&str> = t.major.iter().map(|m| m.1.as_str()).collect();
        assert_eq!(labels, ["0.0005", "0.001", "0.002"]);
    }
}

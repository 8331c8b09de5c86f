//! `[tune]`, the table of the scenario file that says what `rled tune` may change: the
//! free gains and their log-space boxes, the search budget; and how a point of that space
//! becomes the law's gains. Below `scenario` (which holds the table) and `tuning` (which
//! runs the search), so neither imports the other through it.

use rled_synth::error::SynthError;
use rled_synth::{ControllerKind, Gains};
use rled_verify::tune::{FreeGain, TuneBudget};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Gains a tuner may move. `zeta`, `xi` and `adaptation` are scale factors on the
/// scenario's lists (so the shape of ρΔf, ρId and Γ is kept); the others are the gains
/// themselves. `adaptation` is used by RAL only.
pub const GAIN_NAMES: [&str; 19] = [
    "alpha1",
    "alpha2",
    "alpha3",
    "eps1",
    "eps2",
    "beta1",
    "beta2",
    "zeta",
    "xi",
    "adaptation",
    "zeta0",
    "zeta1",
    "zeta2",
    "xi0",
    "xi1",
    "xi2",
    "xi3",
    "xi4",
    "lambda_max",
];

/// The default free gains: every gain of the law that is not part of the spec.
pub const DEFAULT_FREE: [&str; 10] = [
    "alpha1",
    "alpha2",
    "alpha3",
    "eps1",
    "eps2",
    "beta1",
    "beta2",
    "zeta",
    "xi",
    "adaptation",
];

/// `[tune]`: what `rled tune` may change and how long it searches. Every key is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TuneSettings {
    /// Free gains (names of [`GAIN_NAMES`]); `adaptation` is ignored for RBL.
    pub free: Vec<String>,
    /// Box of a free gain, `[lower, upper]`, both > 0 (searched in log space). Default:
    /// the scenario's value × [0.01, 100] (a scale factor: [0.01, 100]).
    pub boxes: BTreeMap<String, Vec<f64>>,
    /// CMA-ES generations at most (the budget).
    pub rounds: usize,
    /// CMA-ES population; 0: `4 + ⌊3 ln n⌋` for n free gains.
    pub population: usize,
    /// Initial CMA-ES step, as a fraction of each box's log-width.
    pub sigma: f64,
    /// Monte-Carlo samples (indices 0 …) in the pool from the start.
    pub pool_samples: u64,
    /// The falsifier attacks the incumbent every this many rounds.
    pub attack_every: usize,
    /// Monte-Carlo samples per attack.
    pub attack_samples: u64,
    /// Largest pool of disturbances.
    pub max_pool: usize,
    /// Seed of the search.
    pub seed: u64,
    /// Seed of the first certification (certification `c` draws from `certify_seed + c`);
    /// absent: derived from `verify.seed` ([`rled_verify::tune::default_certify_seed`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub certify_seed: Option<u64>,
}

impl Default for TuneSettings {
    fn default() -> Self {
        Self {
            free: DEFAULT_FREE.iter().map(|s| s.to_string()).collect(),
            boxes: BTreeMap::new(),
            rounds: 40,
            population: 0,
            sigma: 0.15,
            pool_samples: 8,
            attack_every: 5,
            attack_samples: 200,
            max_pool: 40,
            seed: 1,
            certify_seed: None,
        }
    }
}

impl TuneSettings {
    /// The reduced budget of `--quick` (tests, CI): a few rounds, a small pool and attack.
    pub fn quick(&mut self) {
        self.rounds = self.rounds.min(6);
        self.pool_samples = self.pool_samples.min(3);
        self.attack_every = self.attack_every.min(3);
        self.attack_samples = self.attack_samples.min(20);
        self.max_pool = self.max_pool.min(16);
    }

    /// The search's budget, for a scenario whose `verify.seed` is `verify_seed`.
    pub fn budget(&self, verify_seed: u64) -> TuneBudget {
        TuneBudget {
            rounds: self.rounds,
            population: (self.population > 0).then_some(self.population),
            sigma: self.sigma,
            pool_samples: self.pool_samples,
            attack_every: self.attack_every,
            attack_samples: self.attack_samples,
            max_pool: self.max_pool,
            seed: self.seed,
            certify_seed: self
                .certify_seed
                .unwrap_or_else(|| rled_verify::tune::default_certify_seed(verify_seed)),
        }
    }

    /// Check names and boxes (for `kind`'s law, starting from `gains`), the budget, and
    /// that no certification seed is the scenario's `verify_seed`. Errors name
    /// `tune.<field>`.
    pub fn validate(
        &self,
        kind: ControllerKind,
        gains: &Gains,
        verify_seed: u64,
    ) -> Result<(), SynthError> {
        self.free_gains(kind, gains)?;
        for name in self.boxes.keys() {
            if !self.free.contains(name) {
                return Err(SynthError::new(
                    format!("tune.boxes.{name}"),
                    "<given>",
                    format!("is not a free gain (tune.free = {:?})", self.free),
                ));
            }
        }
        let budget = self.budget(verify_seed);
        budget.validate()?;
        budget.check_certify_seed(verify_seed)
    }

    /// The free gains of `kind`'s law with their boxes and starting values.
    pub fn free_gains(
        &self,
        kind: ControllerKind,
        gains: &Gains,
    ) -> Result<Vec<FreeGain>, SynthError> {
        if self.free.is_empty() {
            return Err(SynthError::new(
                "tune.free",
                "[]",
                "name at least one gain to tune",
            ));
        }
        let mut out: Vec<FreeGain> = Vec::new();
        for (i, name) in self.free.iter().enumerate() {
            let field = format!("tune.free[{i}]");
            let Some(start) = gain_value(gains, name) else {
                return Err(SynthError::new(
                    field,
                    name,
                    format!("unknown gain; one of {}", GAIN_NAMES.join(", ")),
                ));
            };
            if out.iter().any(|g| &g.name == name) {
                return Err(SynthError::new(field, name, "is listed twice"));
            }
            if name == "adaptation" && kind != ControllerKind::Ral {
                continue;
            }
            let bfield = format!("tune.boxes.{name}");
            let (lower, upper) = match self.boxes.get(name) {
                Some(b) => {
                    if b.len() != 2 {
                        return Err(SynthError::new(
                            bfield,
                            format!("<{} entries>", b.len()),
                            "must be [lower, upper]",
                        ));
                    }
                    (b[0], b[1])
                }
                None => {
                    if !(start > 0.0 && start.is_finite()) {
                        return Err(SynthError::new(
                            bfield,
                            "<missing>",
                            format!(
                                "the scenario's {name} = {start} cannot anchor the default box (start × [0.01, 100]): give a box"
                            ),
                        ));
                    }
                    (start * 0.01, start * 100.0)
                }
            };
            if !(lower > 0.0 && lower.is_finite()) {
                return Err(SynthError::new(
                    format!("{bfield}[0]"),
                    lower,
                    "must be > 0 (the box is searched in log space)",
                ));
            }
            if !(upper > lower && upper.is_finite()) {
                return Err(SynthError::new(
                    format!("{bfield}[1]"),
                    upper,
                    format!("must be finite and > lower = {lower}"),
                ));
            }
            out.push(FreeGain {
                name: name.clone(),
                lower,
                upper,
                start: start.clamp(lower, upper),
            });
        }
        Ok(out)
    }
}

/// The value of a tunable gain (`zeta`, `xi`, `adaptation`: the scale factor 1).
pub fn gain_value(g: &Gains, name: &str) -> Option<f64> {
    Some(match name {
        "alpha1" => g.alpha1,
        "alpha2" => g.alpha2,
        "alpha3" => g.alpha3,
        "eps1" => g.eps1,
        "eps2" => g.eps2,
        "beta1" => g.beta1,
        "beta2" => g.beta2,
        "lambda_max" => g.lambda_max,
        "zeta" | "xi" | "adaptation" => 1.0,
        _ => {
            if let Some(i) = indexed(name, "zeta", 3) {
                g.zeta[i]
            } else if let Some(i) = indexed(name, "xi", 5) {
                g.xi[i]
            } else {
                return None;
            }
        }
    })
}

fn indexed(name: &str, prefix: &str, n: usize) -> Option<usize> {
    let i: usize = name.strip_prefix(prefix)?.parse().ok()?;
    (i < n && name.len() == prefix.len() + 1).then_some(i)
}

/// `base` with the free gains set to `x`.
pub fn apply(base: &Gains, free: &[FreeGain], x: &[f64]) -> Gains {
    let mut g = base.clone();
    for (f, &v) in free.iter().zip(x) {
        match f.name.as_str() {
            "alpha1" => g.alpha1 = v,
            "alpha2" => g.alpha2 = v,
            "alpha3" => g.alpha3 = v,
            "eps1" => g.eps1 = v,
            "eps2" => g.eps2 = v,
            "beta1" => g.beta1 = v,
            "beta2" => g.beta2 = v,
            "lambda_max" => g.lambda_max = v,
            "zeta" => g.zeta = base.zeta.map(|z| z * v),
            "xi" => g.xi = base.xi.map(|z| z * v),
            "adaptation" => g.adaptation = base.adaptation.iter().map(|z| z * v).collect(),
            other => {
                if let Some(i) = indexed(other, "zeta", 3) {
                    g.zeta[i] = v;
                } else if let Some(i) = indexed(other, "xi", 5) {
                    g.xi[i] = v;
                }
            }
        }
    }
    g
}

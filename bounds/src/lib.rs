//! `rled-bounds`: the constants ζ, ξ and λmax the laws need, computed from the model with
//! evidence, over a declared domain ([`BoundsSettings`], [`sample::Domain`]).
//!
//! * [`lambda`] — `λmin`/`λmax` of `M` by sampling, vertex enumeration and an SDP
//!   certificate (Clarabel, PSD cones) re-checked by eigenvalues and Cholesky.
//! * [`sample`] — `‖Δf‖` and the exact `‖İ_d‖` at random points of the domain (the
//!   acceleration from the true-parameter forward dynamics at the sampled state and current).
//! * [`fit`] — the LP fits of `ρΔf` and `ρId` and their validation on fresh samples.
//! * [`solver`] — the Clarabel wrappers (statuses, never panics).
//!
//! Units are SI: rad, rad/s, A, N·m, kg·m².

pub mod fit;
pub mod lambda;
pub mod sample;
pub mod settings;
pub mod solver;

pub use settings::{BoundsSettings, FitMode};

use fit::{Fit, Point, Quantity};
use lambda::{LambdaBounds, ParamSet, lambda_bounds};
use rled_synth::error::{finite, non_negative, positive};
use rled_synth::{Arm, ControllerKind, Gains, Params, SynthError, Trajectory, VoltageLaw, paper};
pub use sample::Model;
use sample::{Domain, draw_all};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Version of the `bounds.json` layout.
pub const SCHEMA_VERSION: u32 = 1;

/// What `rled bounds` is asked to compute.
#[derive(Debug, Clone)]
pub struct Problem<A, T, const N: usize, const P: usize> {
    /// The arm, motors, reference (over one period) and payload range.
    pub model: Model<A, T, N, P>,
    /// What RB/RBL believe the parameters are (and RAL's initial estimate).
    pub nominal: Params<P>,
    /// The gains the laws run with while sampling (their ζ, ξ, λmax, γ matter).
    pub gains: Gains,
    /// The scenario's controller: whose constants `selected` reports.
    pub controller: ControllerKind,
    /// Largest `‖w‖` (used when `settings.w_max` is not set), N·m.
    pub w_max_default: f64,
}

/// The domain as recorded in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DomainRecord {
    /// Time window `[start, start + period)`, s.
    pub time: [f64; 2],
    /// Payload range, kg.
    pub payload: [f64; 2],
    /// `a(0)`.
    pub params_empty: Vec<f64>,
    /// `a(payload_max)`.
    pub params_loaded: Vec<f64>,
    /// The laws' nominal parameters.
    pub params_nominal: Vec<f64>,
    /// RAL's box.
    pub param_min: Vec<f64>,
    /// RAL's box.
    pub param_max: Vec<f64>,
    /// `‖ē‖ ≤ r`.
    pub error_radius: f64,
    /// `‖η‖ ≤ r_η`, A.
    pub eta_radius: f64,
    /// `‖w‖ ≤ w_max`, N·m.
    pub w_max: f64,
    /// Paper-mode fits hold for `‖ē‖ ≥ s_min`.
    pub s_min: f64,
    /// Joint ranges for λ, rad.
    pub joint_ranges: Vec<[f64; 2]>,
    /// How the acceleration is obtained.
    pub acceleration: String,
    /// The real plant sampled, when it departs from the laws' motors (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub real_plant: Option<String>,
    /// Whether İ_d uses the arm's exact rates (closed form or forward-mode differentiation; else central differences).
    pub exact_rates: bool,
    /// The gains the laws ran with while sampling.
    pub gains: Gains,
}

/// The constants for one law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LawBounds {
    /// `rb`, `rbl` or `ral`.
    pub controller: ControllerKind,
    /// `γ` (null for RB).
    pub gamma: Option<f64>,
    /// ζ fits (`None` for RAL: with purely parametric uncertainty its model error is `ã`,
    /// handled by adaptation, and `Δf ≡ 0`).
    pub zeta: Option<[Fit; 2]>,
    /// ξ fits, `[full, paper]`.
    pub xi: [Fit; 2],
    /// The paper's constants (ζ = [0, 10, 1], ξ = [0, 1, 10, 15, 25]) on the same fresh
    /// samples, over the full domain and over `s ≥ s_min`.
    pub paper_constants: PaperCheck,
    /// Fitting samples whose acceleration could not be computed (M not positive-definite).
    pub invalid_samples: usize,
}

/// The paper's constants checked on the validation samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperCheck {
    /// `ρΔf` with the paper's ζ (`None` for RAL).
    pub zeta: Option<fit::Validation>,
    /// `ρId` with the paper's ξ.
    pub xi: fit::Validation,
}

/// What `rled simulate --bounds` applies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selected {
    /// The law the constants are for.
    pub controller: ControllerKind,
    /// `γ` they were computed at (null for RB).
    pub gamma: Option<f64>,
    /// `full` or `paper`.
    pub mode: FitMode,
    /// `[ζ0, ζ1, ζ2]` (RAL: RBL's, as the paper uses one ζ).
    pub zeta: [f64; 3],
    /// `[ξ0, …, ξ4]`.
    pub xi: [f64; 5],
    /// Certified `λmax` over RAL's box, kg·m².
    pub lambda_max: f64,
    /// All the selected fits passed validation and the λ certificate passed its re-check.
    pub validated: bool,
}

/// Seconds spent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// λ (all sets).
    pub lambda: f64,
    /// Sampling (fit and validation sets).
    pub sampling: f64,
    /// LPs and validation.
    pub fits: f64,
    /// Everything.
    pub total: f64,
    /// Rayon threads.
    pub threads: usize,
}

/// `bounds.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoundsReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// `rled-bounds` version.
    pub tool_version: String,
    /// The domain.
    pub domain: DomainRecord,
    /// The settings used (samples, seeds, …).
    pub settings: BoundsSettings,
    /// The validation seed in effect.
    pub validation_seed: u64,
    /// `λ` of `M`: `loaded` (the paper's case), `payload_range`, `ral_box`.
    pub lambda: Vec<LambdaBounds>,
    /// ζ and ξ per law.
    pub laws: Vec<LawBounds>,
    /// The constants to apply.
    pub selected: Selected,
    /// Time taken.
    pub timing: Timing,
}

impl BoundsReport {
    /// The constants for `kind` in `mode`: `(ζ, ξ, λmax, all validated)`.
    pub fn constants_for(&self, kind: ControllerKind, mode: FitMode) -> Option<Selected> {
        let idx = match mode {
            FitMode::Full => 0,
            FitMode::Paper => 1,
        };
        let law = self.laws.iter().find(|l| l.controller == kind)?;
        let zeta_fit = match &law.zeta {
            Some(z) => &z[idx],
            None => self
                .laws
                .iter()
                .find(|l| l.controller == ControllerKind::Rbl)?
                .zeta
                .as_ref()
                .map(|z| &z[idx])?,
        };
        let xi_fit = &law.xi[idx];
        let ral = self.lambda.iter().find(|l| l.set == "ral_box")?;
        let lam_ok = ral.max.sdp.as_ref().is_some_and(|c| c.certified);
        Some(Selected {
            controller: kind,
            gamma: law.gamma,
            mode,
            zeta: zeta_fit.applied.clone().try_into().ok()?,
            xi: xi_fit.applied.clone().try_into().ok()?,
            lambda_max: ral.max.best(),
            validated: lam_ok
                && zeta_fit.validation.status == "pass"
                && xi_fit.validation.status == "pass",
        })
    }
}

/// How the sampled plant departs from the laws' model, in words; `None` when it does not.
fn real_plant_text<const N: usize>(
    real: &sample::RealPlant<N>,
    nominal: &rled_synth::Motors<N>,
) -> Option<String> {
    if !real.varies() && real.motors == *nominal {
        return None;
    }
    let list = |v: &rled_synth::Vector<N>| {
        let s: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
        format!("[{}]", s.join(", "))
    };
    let m = &real.motors;
    let t = real.tolerance;
    Some(format!(
        "sampled per point: motors R = {} Ω, L = {} H, K_e = {} V s/rad, K_N = {} N m/A, each times (1 + d), d uniform in ±[{}, {}, {}, {}]; Coulomb friction u · {} N m (u uniform in [0, 1]), smooth sign at {} rad/s. Δf includes the friction and the torque-constant error; R, L, K_e off nominal act through the current only (outside Assumption 4)",
        list(&m.resistance),
        list(&m.inductance),
        list(&m.back_emf),
        list(&m.torque_constant),
        t[0],
        t[1],
        t[2],
        t[3],
        list(&real.coulomb_max),
        real.coulomb_velocity
    ))
}

fn check_params<const P: usize>(field: &str, a: &Params<P>) -> Result<(), SynthError> {
    for i in 0..P {
        finite(&format!("{field}[{i}]"), a[i])?;
    }
    Ok(())
}

/// Compute everything. `Err` only for bad input (naming the field); an unsolved LP or SDP,
/// or a bound that fails validation, is reported in the result.
pub fn compute<A: Arm<N, P>, T: Trajectory<N> + Clone, const N: usize, const P: usize>(
    pb: &Problem<A, T, N, P>,
    settings: &BoundsSettings,
) -> Result<BoundsReport, SynthError> {
    let t_all = Instant::now();
    settings.validate(N)?;
    positive("trajectory period", pb.model.period)?;
    positive("arm.payload_max", pb.model.payload_max)?;
    check_params("arm.params_empty", &pb.model.params_empty)?;
    check_params("arm.params_loaded", &pb.model.params_loaded)?;
    check_params("nominal parameters", &pb.nominal)?;
    let w_max = settings.w_max.unwrap_or(pb.w_max_default);
    non_negative("bounds.w_max", w_max)?;
    pb.gains.validate(P)?;
    let law = |kind| {
        VoltageLaw::new(
            kind,
            pb.model.arm.clone(),
            pb.model.motors,
            pb.nominal,
            pb.gains.clone(),
        )
    };
    let laws: [VoltageLaw<A, N, P>; 3] = [
        law(ControllerKind::Rb)?,
        law(ControllerKind::Rbl)?,
        law(ControllerKind::Ral)?,
    ];
    let ranges = settings.joint_ranges(N);
    let a_min = Params::<P>::from_column_slice(&pb.gains.param_min);
    let a_max = Params::<P>::from_column_slice(&pb.gains.param_max);

    // λ of M over the three parameter sets.
    let t0 = Instant::now();
    let range_text = ranges
        .iter()
        .enumerate()
        .map(|(j, (lo, hi))| format!("θ{} ∈ [{lo:.4}, {hi:.4}]", j + 1))
        .collect::<Vec<_>>()
        .join(", ");
    let sets = [
        (
            "loaded",
            format!("a(payload_max) (the paper's a(250 g)), {range_text}"),
            ParamSet::Point(pb.model.params_loaded),
        ),
        (
            "payload_range",
            format!("a(m), m ∈ [0, {}] kg, {range_text}", pb.model.payload_max),
            ParamSet::Segment(pb.model.params_empty, pb.model.params_loaded),
        ),
        (
            "ral_box",
            format!("RAL's box gains.param_min ≤ a ≤ gains.param_max, {range_text}"),
            ParamSet::Box(a_min, a_max),
        ),
    ];
    let lambda: Vec<LambdaBounds> = sets
        .iter()
        .enumerate()
        .map(|(k, (name, desc, set))| {
            lambda_bounds(
                &pb.model.arm,
                name,
                desc,
                set,
                &ranges,
                settings.lambda_samples,
                settings.seed.wrapping_add(k as u64),
                settings.sdp_margin,
            )
        })
        .collect();
    let t_lambda = t0.elapsed().as_secs_f64();

    // Samples.
    let t0 = Instant::now();
    let dom = Domain {
        model: pb.model.clone(),
        time_start: settings.time_start,
        error_radius: settings.error_radius,
        eta_radius: settings.eta_radius,
        w_max,
    };
    let vseed = settings.validation_seed();
    let fit_set = draw_all(&dom, &laws, settings.seed, settings.samples);
    let val_set = draw_all(&dom, &laws, vseed, settings.validation_samples);
    let t_sampling = t0.elapsed().as_secs_f64();

    // Fits.
    let t0 = Instant::now();
    let pts = |set: &[sample::Sample], k: usize, df: bool| -> Vec<Point> {
        set.iter()
            .map(|x| Point {
                s: x.s,
                eta: x.eta,
                n: if df { x.df[k] } else { x.id[k] },
            })
            .collect()
    };
    let (r, re, smin, sf) = (
        settings.error_radius,
        settings.eta_radius,
        settings.s_min,
        settings.safety_factor,
    );
    let paper_gains = paper::gains();
    let law_bounds: Vec<LawBounds> = ControllerKind::ALL
        .iter()
        .enumerate()
        .map(|(k, &kind)| {
            let both = |q: Quantity, df: bool| -> [Fit; 2] {
                let (a, b) = (pts(&fit_set, k, df), pts(&val_set, k, df));
                let (full, paper) = rayon::join(
                    || fit::fit(q, FitMode::Full, &a, &b, r, re, smin, sf),
                    || fit::fit(q, FitMode::Paper, &a, &b, r, re, smin, sf),
                );
                [full, paper]
            };
            let has_df = kind != ControllerKind::Ral;
            let zeta = has_df.then(|| both(Quantity::Zeta, true));
            let xi = both(Quantity::Xi, false);
            let paper_constants = PaperCheck {
                zeta: has_df.then(|| {
                    fit::validate(
                        Quantity::Zeta,
                        FitMode::Paper,
                        &paper_gains.zeta,
                        &pts(&val_set, k, true),
                        smin,
                    )
                }),
                xi: fit::validate(
                    Quantity::Xi,
                    FitMode::Paper,
                    &paper_gains.xi,
                    &pts(&val_set, k, false),
                    smin,
                ),
            };
            LawBounds {
                controller: kind,
                gamma: kind.has_gamma().then_some(pb.gains.gamma),
                zeta,
                xi,
                paper_constants,
                invalid_samples: fit_set.iter().filter(|x| !x.id[k].is_finite()).count(),
            }
        })
        .collect();
    let t_fits = t0.elapsed().as_secs_f64();

    let mut report = BoundsReport {
        schema_version: SCHEMA_VERSION,
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
        domain: DomainRecord {
            time: [settings.time_start, settings.time_start + pb.model.period],
            payload: [0.0, pb.model.payload_max],
            params_empty: pb.model.params_empty.iter().copied().collect(),
            params_loaded: pb.model.params_loaded.iter().copied().collect(),
            params_nominal: pb.nominal.iter().copied().collect(),
            param_min: pb.gains.param_min.clone(),
            param_max: pb.gains.param_max.clone(),
            error_radius: r,
            eta_radius: re,
            w_max,
            s_min: smin,
            joint_ranges: ranges.iter().map(|&(a, b)| [a, b]).collect(),
            acceleration: "true-parameter forward dynamics at the sampled state and current: \
                 thetadd = M(a(m))^-1 (K_N (I_d + eta) - C(a(m)) thetad - D(a(m)) - G(a(m)) - w), \
                 I_d from the law at the sampled state (section 5's 'inverse dynamics of (1)')"
                .to_string(),
            real_plant: real_plant_text(&pb.model.real, &pb.model.motors),
            exact_rates: pb.model.arm.has_exact_rates(),
            gains: pb.gains.clone(),
        },
        settings: settings.clone(),
        validation_seed: vseed,
        lambda,
        laws: law_bounds,
        selected: Selected {
            controller: pb.controller,
            gamma: None,
            mode: settings.mode,
            zeta: [f64::NAN; 3],
            xi: [f64::NAN; 5],
            lambda_max: f64::NAN,
            validated: false,
        },
        timing: Timing {
            lambda: t_lambda,
            sampling: t_sampling,
            fits: t_fits,
            total: 0.0,
            threads: rayon::current_num_threads(),
        },
    };
    if let Some(sel) = report.constants_for(pb.controller, settings.mode) {
        report.selected = sel;
    }
    report.timing.total = t_all.elapsed().as_secs_f64();
    Ok(report)
}

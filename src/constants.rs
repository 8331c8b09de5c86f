//! The law's constants (ζ, ξ, λmax): computed from a scenario (what `rled bounds`
//! reports) and applied from a `bounds.json` (what `simulate --bounds` and `[controller]
//! bounds` read). Below the command modules, which all reach it from here.

use crate::error::Error;
use crate::scenario::Scenario;
use rled_bounds::{BoundsReport, Model, Problem, Selected};
use rled_synth::{Arm, ControllerKind, Gains};
use std::path::Path;

/// Compute the bounds of a scenario (validating it first).
pub fn compute(s: &Scenario) -> crate::Result<BoundsReport> {
    s.validate()?;
    crate::with_arm!(s, compute_arm, [s], [])
}

fn compute_arm<A: Arm<N, P>, const N: usize, const P: usize>(
    s: &Scenario,
    arm: A,
) -> crate::Result<BoundsReport> {
    let motors = s.motors_for::<N>()?;
    let traj = s.trajectory_for::<N>()?;
    let period = traj.period.ok_or_else(|| {
        Error::setting(
            "trajectory",
            "`rled bounds` needs a periodic reference (one period is the time domain)",
        )
    })?;
    let pb = Problem {
        model: Model {
            arm,
            motors,
            trajectory: traj.trajectory,
            period,
            params_empty: s.params_at::<P>(0.0),
            params_loaded: s.params_at::<P>(s.arm.payload_max),
            payload_max: s.arm.payload_max,
            real: real_plant::<N>(s)?,
        },
        nominal: s.params_at::<P>(s.controller.nominal_payload),
        gains: s.gains.clone(),
        controller: s.controller.kind,
        w_max_default: s.disturbance.peak_norm(),
    };
    Ok(rled_bounds::compute(&pb, &s.bounds)?)
}

/// The real plant `rled bounds` samples: `[plant]` and `[verify.distribution]`'s tolerances
/// (the fixed `[plant] coulomb` and the drawn `coulomb_max` together as the largest level).
fn real_plant<const N: usize>(s: &Scenario) -> crate::Result<rled_bounds::sample::RealPlant<N>> {
    let d = &s.verify.distribution;
    let mut coulomb_max = s
        .coulomb_for::<N>()?
        .map_or(rled_synth::Vector::<N>::zeros(), |c| c.level);
    if let Some(c) = &d.coulomb_max {
        coulomb_max += rled_synth::Vector::<N>::from_column_slice(c);
    }
    Ok(rled_bounds::sample::RealPlant {
        motors: s.plant_motors_for::<N>()?,
        tolerance: d.motors.as_array(),
        coulomb_max,
        coulomb_velocity: s.plant.coulomb_velocity,
    })
}

/// Load `bounds.json` and overwrite `gains.zeta`, `gains.xi` and `gains.lambda_max` with its
/// `selected` constants (λmax: the certified bound over RAL's box). The file must have been
/// computed at the same `γ` (the constants depend on it through `k_y`).
pub fn apply_bounds_file(path: &Path, gains: &mut Gains) -> crate::Result<()> {
    let text = crate::output::read_input(path)
        .map_err(|e| Error::io("cannot read bounds file", path, e))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::invalid(path, format!("not a JSON document: {e}")))?;
    let sel = value
        .get("selected")
        .cloned()
        .ok_or_else(|| Error::invalid(path, "no `selected` constants (not a bounds.json?)"))?;
    let sel: Selected = serde_json::from_value(sel).map_err(|e| {
        Error::invalid(
            path,
            format!("`selected` is incomplete (a fit or the λ certificate did not solve?): {e}"),
        )
    })?;
    apply_selected(path, &sel, gains)
}

/// As [`apply_bounds_file`], but the constants for `kind` (and the file's mode) rather than
/// for the scenario's controller the file was computed with.
pub fn apply_bounds_file_for(
    path: &Path,
    kind: ControllerKind,
    gains: &mut Gains,
) -> crate::Result<()> {
    let text = crate::output::read_input(path)
        .map_err(|e| Error::io("cannot read bounds file", path, e))?;
    let report: BoundsReport = serde_json::from_str(&text)
        .map_err(|e| Error::invalid(path, format!("not a complete bounds.json: {e}")))?;
    let sel = report
        .constants_for(kind, report.settings.mode)
        .ok_or_else(|| Error::invalid(path, format!("no constants for {kind}")))?;
    apply_selected(path, &sel, gains)
}

fn apply_selected(path: &Path, sel: &Selected, gains: &mut Gains) -> crate::Result<()> {
    let all = sel.zeta.iter().chain(&sel.xi).chain([&sel.lambda_max]);
    if all.into_iter().any(|x| !x.is_finite() || *x < 0.0) {
        return Err(Error::invalid(
            path,
            "selected constants are not finite and non-negative",
        ));
    }
    if let Some(g) = sel.gamma {
        if (g - gains.gamma).abs() > 1e-12 * g.abs().max(1.0) {
            return Err(Error::input(
                "gains.gamma",
                gains.gamma,
                format!(
                    "{} was computed at gamma = {g}; ζ and ξ depend on γ (re-run `rled bounds` with this γ)",
                    path.display()
                ),
            ));
        }
    }
    gains.zeta = sel.zeta;
    gains.xi = sel.xi;
    gains.lambda_max = sel.lambda_max;
    Ok(())
}

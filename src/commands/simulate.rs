//! `rled simulate`: one closed-loop run of the scenario.

use super::ControllerArg;
use crate::app::run_scenario;
use crate::output::{json_bytes, write_all_atomic};
use crate::scenario::Scenario;
use clap::Args;
use rled_synth::ControllerKind;
use rled_verify::{DisturbanceSpec, RunOptions, RunSummary};
use std::path::PathBuf;
use std::process::ExitCode;

/// `rled simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario file (TOML); default: the built-in paper scenario.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Controller (overrides controller.kind).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// Attenuation level γ (overrides gains.gamma; RB ignores it).
    #[arg(long, value_name = "G", allow_hyphen_values = true)]
    pub gamma: Option<f64>,
    /// Sampling period, s (overrides simulation.ts).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub ts: Option<f64>,
    /// RK4 steps per sampling period (overrides simulation.substeps).
    #[arg(long, value_name = "N")]
    pub substeps: Option<usize>,
    /// Simulated time, s (overrides simulation.horizon).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub horizon: Option<f64>,
    /// Payload carried by the plant, kg (overrides arm.payload).
    #[arg(long, value_name = "KG", allow_hyphen_values = true)]
    pub payload: Option<f64>,
    /// Run with w = 0 (overrides [disturbance]).
    #[arg(long)]
    pub no_disturbance: bool,
    /// Use ζ, ξ and λmax from a `rled bounds` output (overrides controller.bounds).
    #[arg(long, value_name = "FILE")]
    pub bounds: Option<PathBuf>,
    /// Also check the proof's dissipation inequality (30) along the run (RBL, RAL).
    #[arg(long)]
    pub dissipation: bool,
    /// Write trace.csv and summary.json into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON on standard output.
    #[arg(long)]
    pub json: bool,
    /// Run even if the resource estimate exceeds the documented limits (README, "Limits").
    #[arg(long)]
    pub force_large: bool,
}

/// Apply the command-line overrides to a scenario.
pub fn apply_overrides(s: &mut Scenario, a: &SimulateArgs) {
    if let Some(c) = a.controller {
        s.controller.kind = c.into();
    }
    if let Some(g) = a.gamma {
        s.gains.gamma = g;
    }
    if let Some(ts) = a.ts {
        s.simulation.set_ts(ts);
    }
    if let Some(n) = a.substeps {
        s.simulation.substeps = n;
    }
    if let Some(h) = a.horizon {
        s.simulation.horizon = h;
    }
    if let Some(m) = a.payload {
        s.arm.payload = m;
    }
    if a.no_disturbance {
        s.disturbance = DisturbanceSpec::Zero;
    }
    if let Some(b) = &a.bounds {
        s.controller.bounds = Some(b.clone());
    }
}

/// Replace the gains' ζ, ξ and λmax by those of `controller.bounds`, if it is set.
pub fn apply_bounds(s: &mut Scenario) -> crate::Result<()> {
    if let Some(path) = s.controller.bounds.clone() {
        crate::constants::apply_bounds_file_for(&path, s.controller.kind, &mut s.gains)?;
    }
    Ok(())
}

/// `rled simulate`.
pub fn run(args: &SimulateArgs) -> crate::Result<ExitCode> {
    let mut s = super::load_scenario(args.config.as_deref())?;
    apply_overrides(&mut s, args);
    apply_bounds(&mut s)?;
    s.validate()?;
    if let Some(dir) = &args.out {
        crate::output::check_dir("--out", dir)?;
    }
    let mut budget = crate::budget::Budget::new("simulate", args.force_large);
    crate::budget::simulation(&mut budget, &s, args.out.is_some())?;
    budget.finish("simulation")?;
    if let Some(r) = crate::app::run_system(&s)? {
        // A `[system]` scenario: its figures only (no trace).
        if let Some(dir) = &args.out {
            write_all_atomic(dir, &[("summary.json", json_bytes(&r)?)])?;
        }
        let text = if args.json {
            String::from_utf8(json_bytes(&r)?)?
        } else {
            r.human()
        };
        print!("{text}");
        return Ok(ExitCode::SUCCESS);
    }
    let opts = RunOptions {
        trace: args.out.is_some(),
        dissipation: args.dissipation,
    };
    let (summary, trace) = run_scenario(&s, opts)?;
    if let Some(dir) = &args.out {
        let mut files = vec![("summary.json", json_bytes(&summary)?)];
        if let Some(t) = &trace {
            files.push(("trace.csv", t.to_csv().into_bytes()));
        }
        write_all_atomic(dir, &files)?;
    }
    if args.json {
        print!("{}", String::from_utf8(json_bytes(&summary)?)?);
    } else {
        print!("{}", human(&summary));
        if let Some(dir) = &args.out {
            println!(
                "wrote {}/summary.json and {}/trace.csv",
                dir.display(),
                dir.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn list(xs: &[f64], prec: usize) -> String {
    let v: Vec<String> = xs.iter().map(|x| format!("{x:.prec$e}")).collect();
    format!("[{}]", v.join(", "))
}

/// A short human-readable table of one run.
pub fn human(r: &RunSummary) -> String {
    let mut o = String::new();
    let name = match r.controller {
        ControllerKind::Rb => "RB (γ = ∞)".to_string(),
        k => format!(
            "{} (γ = {})",
            k.name().to_uppercase(),
            rled_synth::error::num(r.gamma.unwrap_or(f64::NAN))
        ),
    };
    let outcome = match r.diverged_at {
        Some(t) => format!(
            "DIVERGED at t = {t:.4} s ({})",
            r.divergence_reason.as_deref().unwrap_or("unknown")
        ),
        None => "completed".to_string(),
    };
    o.push_str(&format!(
        "{name}, ts = {} s, {} substeps, horizon {} s: {outcome}\n",
        rled_synth::error::num(r.ts),
        r.substeps,
        rled_synth::error::num(r.horizon)
    ));
    let l = &r.l2;
    o.push_str(&format!(
        "  ‖z‖_T = {:.4e}   ‖w‖_T = {:.4e}   ratio = {}\n",
        l.z_norm,
        l.w_norm,
        l.ratio.map_or("n/a (w = 0)".into(), |x| format!("{x:.4e}"))
    ));
    match (l.eps0_required, r.spec_holds) {
        (Some(req), Some(holds)) => o.push_str(&format!(
            "  ε0 = {:.4e}   ε0 required = {:.4e}   γ_eff = {:.4e}   ‖z‖_T ≤ γ‖w‖_T + ε0 for all T: {}\n",
            l.eps0,
            req,
            l.gamma_eff,
            if holds {
                "holds"
            } else if r.diverged_at.is_some() {
                "FAILS (the run diverged)"
            } else {
                "FAILS"
            }
        )),
        _ => o.push_str(&format!("  ε0 = {:.4e}   γ_eff = {:.4e}   (RB has no γ to test)\n", l.eps0, l.gamma_eff)),
    }
    let ss = &r.steady_state;
    match (&ss.max_abs_e, &ss.rms_e) {
        (Some(max), Some(rms)) => o.push_str(&format!(
            "  steady state (t ≥ {} s): max|e| = {} rad, rms e = {} rad\n",
            ss.from,
            list(max, 3),
            list(rms, 3)
        )),
        _ => o.push_str(&format!(
            "  steady state (t ≥ {} s): none ({})\n",
            ss.from,
            ss.missing.as_deref().unwrap_or("not computed")
        )),
    }
    o.push_str(&format!(
        "  peak voltage = {} V\n",
        list(&r.peak_voltage, 3)
    ));
    if let Some(p) = &r.final_params {
        o.push_str(&format!("  final estimate â = {}\n", list(p, 4)));
    }
    if let Some(d) = &r.dissipation {
        o.push_str(&format!(
            "  dissipation (30): {} of {} periods violate it (worst excess {:.3e} at t = {:.4} s); integrated from 0: worst excess {:.3e} at t = {:.4} s\n",
            d.violating_periods, d.periods, d.worst_period_excess, d.worst_period_t, d.worst_cumulative_excess, d.worst_cumulative_t
        ));
        o.push_str(&format!(
            "  premises: ‖Δf‖ > ρΔf on {:.1}% of the grid (worst {:.3e}); ‖İ_d‖ > ρId on {:.1}% (worst {:.3e})\n",
            100.0 * d.df_violated_fraction,
            d.df_worst_excess,
            100.0 * d.id_violated_fraction,
            d.id_worst_excess
        ));
    }
    o
}

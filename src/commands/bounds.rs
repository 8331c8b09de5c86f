//! `rled bounds`: ζ, ξ and λmin/λmax of M computed from the scenario's model, with LP fits,
//! SDP certificates and validation on fresh samples (`rled_bounds`). Writes `bounds.json`
//! (`--out`) and prints a table beside the paper's values (or the JSON with `--json`).

use crate::output::{json_bytes, write_atomic};
use clap::Args;
use rled_bounds::fit::{Fit, Validation};
use rled_bounds::{BoundsReport, FitMode};
use rled_synth::paper;
use std::path::PathBuf;
use std::process::ExitCode;

/// `rled bounds` arguments.
#[derive(Debug, Args)]
pub struct BoundsArgs {
    /// Scenario file (TOML); default: the built-in paper scenario.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Fitting samples, and as many validation samples (overrides bounds.samples and
    /// bounds.validation_samples).
    #[arg(long, value_name = "N")]
    pub samples: Option<usize>,
    /// Seed of the fitting samples (overrides bounds.seed; the validation seed is derived
    /// from it unless bounds.validation_seed is set).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Write bounds.json here.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Print the report as JSON on standard output.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS); the result does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Run even if the resource estimate exceeds the documented limits (README, "Limits").
    #[arg(long)]
    pub force_large: bool,
}

/// `rled bounds`.
pub fn run(args: &BoundsArgs) -> crate::Result<ExitCode> {
    let mut budget = crate::budget::Budget::new("bounds", args.force_large);
    budget.threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args, budget))
}

fn run_on_pool(args: &BoundsArgs, mut budget: crate::budget::Budget) -> crate::Result<ExitCode> {
    let mut s = super::load_scenario(args.config.as_deref())?;
    if let Some(n) = args.samples {
        s.bounds.samples = n;
        s.bounds.validation_samples = n;
    }
    if let Some(seed) = args.seed {
        s.bounds.seed = seed;
    }
    s.validate()?;
    if let Some(path) = &args.out {
        crate::output::check_file("--out", path)?;
    }
    crate::budget::bounds(&mut budget, &s)?;
    budget.finish("bounds")?;
    let report = crate::constants::compute(&s)?;
    if let Some(path) = &args.out {
        write_atomic(path, &json_bytes(&report)?)?;
    }
    if args.json {
        print!("{}", String::from_utf8(json_bytes(&report)?)?);
    } else {
        print!("{}", human(&report));
        if let Some(path) = &args.out {
            println!("wrote {}", path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn coeffs(c: &[f64]) -> String {
    let v: Vec<String> = c.iter().map(|x| format!("{x:.4}")).collect();
    format!("[{}]", v.join(", "))
}

fn val_line(v: &Validation) -> String {
    let mut s = format!(
        "{} ({} of {} violated, {:.4}%; worst excess {:.3e}; factor needed {:.4})",
        v.status.to_uppercase(),
        v.violated,
        v.samples,
        100.0 * v.fraction_violated,
        v.max_violation,
        v.factor_needed
    );
    if let Some(b) = &v.below_s_min {
        s.push_str(&format!(
            "; below s_min: {} of {} violated",
            b.violated, b.samples
        ));
    }
    s
}

fn fit_block(o: &mut String, name: &str, f: &Fit, paper: &[f64], idx: &[usize]) {
    let dom = match f.mode {
        FitMode::Full => "‖ē‖ ≤ r".to_string(),
        FitMode::Paper => format!("{} ≤ ‖ē‖ ≤ r", f.valid_for_s_at_least.unwrap_or(f64::NAN)),
    };
    o.push_str(&format!(
        "  {name} {:<5} on {dom}: LP {} ({} samples, {} constraints after pruning, lift {:.1e})\n",
        f.mode.name(),
        f.lp_status,
        f.samples,
        f.constraints,
        f.tolerance_lift
    ));
    o.push_str(&format!(
        "      {:<6} {:>12} {:>12} {:>10}\n",
        "", "fitted", "applied", "paper"
    ));
    for &i in idx {
        o.push_str(&format!(
            "      {name}{i:<5} {:>12.4} {:>12.4} {:>10}\n",
            f.fitted[i],
            f.applied[i],
            format!("{}", paper[i])
        ));
    }
    o.push_str(&format!("      validation: {}\n", val_line(&f.validation)));
}

/// The human-readable table.
pub fn human(r: &BoundsReport) -> String {
    let mut o = String::new();
    let d = &r.domain;
    let st = &r.settings;
    o.push_str(&format!(
        "rled bounds: {} fitting samples (seed {}), {} validation samples (seed {}), {:.2} s on {} threads\n",
        st.samples, st.seed, st.validation_samples, r.validation_seed, r.timing.total, r.timing.threads
    ));
    o.push_str(&format!(
        "domain: t ∈ [{}, {:.4}) s, payload ∈ [0, {}] kg, ‖ē‖ ≤ {}, ‖η‖ ≤ {} A, ‖w‖ ≤ {:.4} N·m, RAL's â in its box\n",
        d.time[0], d.time[1], d.payload[1], d.error_radius, d.eta_radius, d.w_max
    ));
    o.push_str(&format!(
        "acceleration: {}; İ_d {}\n\n",
        "true-parameter forward dynamics at the sampled state and current I = I_d + η",
        if d.exact_rates {
            "exact (the model's exact Ṁ, Ċ, Ḋ, Ġ)"
        } else {
            "by central differences (the arm has no exact rates)"
        }
    ));
    o.push_str("λ of M (kg·m²)           sampled      vertices     SDP          certified    re-check   paper\n");
    for l in &r.lambda {
        for (which, ex) in [("λmax", &l.max), ("λmin", &l.min)] {
            let paper = if l.set == "loaded" && which == "λmax" {
                format!("{}", paper::LAMBDA_MAX)
            } else {
                "-".into()
            };
            let (sdp, cert, chk) = match &ex.sdp {
                Some(c) => (
                    format!("{:.6}", c.value),
                    format!("{:.6}", c.recheck.bound),
                    if c.certified {
                        "pass".to_string()
                    } else {
                        format!("FAIL ({})", c.status)
                    },
                ),
                None => match &ex.lipschitz {
                    Some(c) => (
                        "-".into(),
                        format!("{:.6}", c.bound),
                        format!("Lipschitz (grid {:.4} ± {:.3e})", c.grid_value, c.margin),
                    ),
                    None => ("-".into(), "-".into(), "none: sampled only".into()),
                },
            };
            o.push_str(&format!(
                "  {:<14} {which}  {:<12.6} {:<12} {:<12} {:<12} {:<10} {paper}\n",
                l.set,
                ex.sampled,
                ex.vertex.map_or("-".into(), |v| format!("{v:.6}")),
                sdp,
                cert,
                chk
            ));
        }
    }
    let pg = paper::gains();
    for law in &r.laws {
        o.push_str(&format!(
            "\n{}{}:\n",
            law.controller.name().to_uppercase(),
            law.gamma
                .map_or(" (γ = ∞)".into(), |g| format!(" (γ = {g})"))
        ));
        if let Some(z) = &law.zeta {
            for f in z {
                fit_block(&mut o, "ζ", f, &pg.zeta, &[2, 1, 0]);
            }
        } else {
            o.push_str("  ζ: Δf ≡ 0 for RAL (its model error is ã, handled by adaptation)\n");
        }
        for f in &law.xi {
            fit_block(&mut o, "ξ", f, &pg.xi, &[4, 3, 2, 1, 0]);
        }
        let pc = &law.paper_constants;
        if let Some(z) = &pc.zeta {
            o.push_str(&format!(
                "  paper's ζ on the validation set: {}\n",
                val_line(z)
            ));
        }
        o.push_str(&format!(
            "  paper's ξ on the validation set: {}\n",
            val_line(&pc.xi)
        ));
    }
    let s = &r.selected;
    o.push_str(&format!(
        "\nselected ({}, mode {}): ζ = {}, ξ = {}, λmax = {:.6} — {}\n",
        s.controller,
        s.mode.name(),
        coeffs(&s.zeta),
        coeffs(&s.xi),
        s.lambda_max,
        if s.validated {
            "validated"
        } else {
            "NOT validated (see above)"
        }
    ));
    o
}

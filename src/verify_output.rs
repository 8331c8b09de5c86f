//! What `rled verify` and `rled merge` produce from a finished report: the report file,
//! JUnit XML, one replayable scenario per witness, the human summary, and the exit code
//! from the verdicts. Below the command modules, so that neither imports the other.

use crate::app::replay_scenario;
use crate::output::{json_bytes, write_set};
use crate::scenario::Scenario;
use rled_verify::report::{Candidate, DesignReport, Report, Status};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Write the report, JUnit and witnesses; print; the exit code from the verdicts.
pub fn emit(
    s: &Scenario,
    report: &Report,
    out: Option<&Path>,
    junit: Option<&Path>,
    witness_dir: Option<&Path>,
    json: bool,
) -> crate::Result<ExitCode> {
    // Everything is rendered first, then written together (or not at all).
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    if let Some(p) = out {
        files.push((p.to_path_buf(), json_bytes(report)?));
    }
    if let Some(p) = junit {
        files.push((p.to_path_buf(), junit_xml(report).into_bytes()));
    }
    let mut written = Vec::new();
    if let Some(dir) = witness_dir {
        for d in &report.designs {
            if let Some(w) = d.verdict.as_ref().and_then(|v| v.witness.as_ref()) {
                let path = dir.join(witness_name(d));
                files.push((path.clone(), witness_toml(s, w)?.into_bytes()));
                written.push(path);
            }
        }
    }
    write_set(&files)?;
    if let Some(d) = witness_dir {
        // An empty witness directory still says "no witness".
        std::fs::create_dir_all(d)
            .map_err(|e| crate::Error::io("cannot create directory", d, e))?;
    }
    if json {
        print!("{}", String::from_utf8(json_bytes(report)?)?);
    } else {
        print!("{}", human(report));
        for (what, p) in [("report", out), ("JUnit XML", junit)] {
            if let Some(p) = p {
                println!("wrote {what} to {}", p.display());
            }
        }
        for p in &written {
            println!(
                "wrote witness {} (replay: rled simulate --config {})",
                p.display(),
                p.display()
            );
        }
    }
    let falsified = report.designs.iter().any(|d| {
        d.verdict
            .as_ref()
            .is_some_and(|v| v.status == Status::Falsified)
    });
    Ok(if falsified {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// `witness-<controller>-<γ>.toml`.
pub fn witness_name(d: &DesignReport) -> String {
    format!(
        "witness-{}-{}.toml",
        d.controller,
        d.gamma.map_or("inf".into(), |g| g.to_string())
    )
}

/// A scenario that `rled simulate --config` runs to reproduce the witness exactly.
pub fn witness_toml(s: &Scenario, w: &Candidate) -> crate::Result<String> {
    let r = replay_scenario(
        s,
        &w.controller,
        w.gamma,
        w.payload,
        &w.deviation,
        &w.disturbance,
        w.ts,
        w.substeps,
        w.horizon,
    )?;
    Ok(format!(
        "# rled verify witness: {} with γ = {:?} violates ‖z‖_T ≤ γ‖w‖_T + ε0\n# ({}; eps0_required = {:?}, {:?} with {} substeps).\n# Replay: rled simulate --config THIS_FILE\n{}",
        w.controller,
        w.gamma,
        w.source,
        w.eps0_required,
        w.fine_eps0_required,
        2 * w.substeps,
        toml::to_string(&r)?
    ))
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn design_name(d: &DesignReport) -> String {
    match d.gamma {
        Some(g) => format!("{} gamma={g}", d.controller),
        None => format!("{} (gamma = inf, comparison)", d.controller),
    }
}

/// JUnit XML: one test case per design; a falsified design is a failure.
pub fn junit_xml(r: &Report) -> String {
    let fails = r
        .designs
        .iter()
        .filter(|d| {
            d.verdict
                .as_ref()
                .is_some_and(|v| v.status == Status::Falsified)
        })
        .count();
    let mut o = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"rled verify\" tests=\"{}\" failures=\"{fails}\" errors=\"0\">\n",
        r.designs.len()
    );
    for d in &r.designs {
        o.push_str(&format!(
            "  <testcase classname=\"rled.verify\" name=\"{}\">\n",
            xml(&design_name(d))
        ));
        if let Some(v) = &d.verdict {
            let text = verdict_line(d);
            match v.status {
                Status::Falsified => o.push_str(&format!(
                    "    <failure message=\"falsified\">{}</failure>\n",
                    xml(&text)
                )),
                _ => o.push_str(&format!("    <system-out>{}</system-out>\n", xml(&text))),
            }
        }
        o.push_str("  </testcase>\n");
    }
    o.push_str("</testsuite>\n");
    o
}

fn opt(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |v| format!("{v:.3e}"))
}

fn verdict_line(d: &DesignReport) -> String {
    let Some(v) = &d.verdict else {
        return "shard (no verdict)".into();
    };
    let mc = d.monte_carlo.as_ref();
    let sens = d.sensitivity.as_ref().map_or(String::new(), |s| {
        let per_ts: Vec<String> = s
            .rows
            .iter()
            .filter_map(|r| {
                let (n, k, u) = (r.mc_samples?, r.mc_violations?, r.mc_violation_upper?);
                Some(format!("ts {:.1e}: k = {k}/{n}, p ≤ {u:.3}", r.ts))
            })
            .collect();
        format!(
            "; sampling margin: largest ts not falsified {} (smallest falsified {}){}",
            opt(s.largest_not_falsified_ts),
            opt(s.smallest_falsified_ts),
            if per_ts.is_empty() {
                String::new()
            } else {
                format!("; Monte Carlo at {}", per_ts.join(", "))
            }
        )
    });
    let line = match v.status {
        Status::ComparisonOnly => format!(
            "comparison only (no γ): N = {}, γ_eff max {:.3e}, lower bound on the gain {:.3e}",
            v.samples,
            mc.map_or(0.0, |m| m.gamma_eff.max),
            v.gain_lower_bound
        ),
        Status::Falsified => {
            let w = v.witness.as_ref();
            // A diverged witness has no finite eps0_required to compare.
            let diverged =
                |o: Option<rled_verify::Outcome>| o == Some(rled_verify::Outcome::Diverged);
            let how = if diverged(w.map(|w| w.outcome)) {
                format!(
                    "the run diverges ({} with twice the substeps)",
                    if diverged(w.and_then(|w| w.fine_outcome)) {
                        "also"
                    } else {
                        "not"
                    }
                )
            } else {
                format!(
                    "eps0_required {} > ε0 = {:.4e}, {} with twice the substeps",
                    opt(w.and_then(|w| w.eps0_required)),
                    d.eps0,
                    opt(w.and_then(|w| w.fine_eps0_required)),
                )
            };
            let counted = if v.stopped_early {
                format!(
                    "stopped at the first validated violation: {} sample(s) run, k = {}",
                    v.samples,
                    v.violations.unwrap_or(0)
                )
            } else {
                format!("N = {}, k = {}", v.samples, v.violations.unwrap_or(0))
            };
            format!(
                "FALSIFIED by {} (payload {:.4} kg): {how}; {counted}; lower bound on the gain {:.3e}{sens}",
                w.map_or("?", |w| w.source.as_str()),
                w.map_or(0.0, |w| w.payload),
                v.gain_lower_bound
            )
        }
        Status::NotFalsified => format!(
            "not falsified: N = {}, k = {}, violation rate ≤ {} at confidence 1 − {} (this distribution only); {} search runs; lower bound on the gain {:.3e}{sens}",
            v.samples,
            v.violations.unwrap_or(0),
            opt(v.violation_rate_upper),
            v.beta,
            v.search_evaluations,
            v.gain_lower_bound
        ),
    };
    if v.class.is_empty() {
        line
    } else {
        format!("{line}; {}", v.class)
    }
}

/// The short human summary.
pub fn human(r: &Report) -> String {
    let mut o = String::new();
    if let Some(k) = &r.shard {
        o.push_str(&format!(
            "shard {k} of N = {} samples: {} rows per design; combine with `rled merge`\n",
            r.samples,
            r.designs.first().map_or(0, |d| d.rows.len())
        ));
        return o;
    }
    o.push_str(&format!(
        "rled verify: N = {} samples per design, seed {}\n",
        r.samples, r.seed
    ));
    for d in &r.designs {
        o.push_str(&format!("{:<32} {}\n", design_name(d), verdict_line(d)));
        if let Some(ds) = &d.dissipation {
            o.push_str(&format!(
                "{:<32} (30) integrated fails on {} of {} runs; {}\n",
                "",
                ds.runs_integrated_violated,
                ds.runs,
                ds.diagnosis.first().map_or("", |s| s.as_str())
            ));
        }
        if let Some(m) = &d.margins {
            let axes: Vec<String> = m.axes.iter().map(|a| a.describe()).collect();
            o.push_str(&format!(
                "{:<32} margins on {} probes: {}\n",
                "",
                m.probes.len(),
                axes.join("; ")
            ));
        }
    }
    o
}

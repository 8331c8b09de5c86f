//! End-to-end tests of the `rled` binary: the command-line contract of docs/reference.md, the
//! default scenario, output files, determinism, and one test per kind of bad input.

use super::common::{repo, rled, stderr, stdout, tmpdir};
use std::path::PathBuf;
use std::process::Command;

/// `examples/paper.toml` is the built-in scenario written out: byte for byte what
/// `rled init` prints, and it parses back to the built-in default.
#[test]
fn paper_toml_is_the_default_scenario() {
    let o = rled(&["init"]);
    assert!(o.status.success());
    let file = std::fs::read_to_string(repo("examples/paper.toml")).unwrap();
    assert_eq!(
        stdout(&o),
        file,
        "regenerate with: cargo run --release -- init > examples/paper.toml"
    );
    let parsed = rled::Scenario::from_toml(&file).unwrap();
    assert_eq!(parsed, rled::Scenario::default());
    // And the default takes its numbers from rled_synth::paper.
    assert_eq!(
        parsed.arm.params_loaded,
        Some(rled_synth::paper::PARAMS_LOADED.to_vec())
    );
    assert_eq!(parsed.gains, rled_synth::paper::gains());
}

fn json(args: &[&str]) -> serde_json::Value {
    let o = rled(args);
    assert!(o.status.success(), "rled {args:?} failed: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(&o)))
}

/// `simulate --json` prints the fields docs/reference.md lists, under those names, for every
/// controller and the paper's γ values, at 1 ms and at another ts.
#[test]
fn simulate_json_contract() {
    for ts in ["0.001", "0.0005"] {
        for (c, g) in [
            ("rb", "1.0"),
            ("rbl", "1.0"),
            ("rbl", "0.3"),
            ("rbl", "0.15"),
            ("ral", "1.0"),
            ("ral", "0.3"),
            ("ral", "0.15"),
        ] {
            let v = json(&[
                "simulate",
                "--controller",
                c,
                "--gamma",
                g,
                "--ts",
                ts,
                "--horizon",
                "2.5",
                "--json",
            ]);
            assert_eq!(v["controller"], c);
            assert_eq!(v["ts"].as_f64(), Some(ts.parse().unwrap()));
            assert_eq!(v["substeps"], 10);
            assert_eq!(v["horizon"].as_f64(), Some(2.5));
            assert!(v["outcome"] == "completed" || v["outcome"] == "diverged");
            for k in ["z_norm", "w_norm", "ratio", "eps0", "gamma_eff"] {
                assert!(v["l2"][k].is_number(), "{c}: l2.{k} = {}", v["l2"][k]);
            }
            assert_eq!(v["steady_state"]["from"].as_f64(), Some(1.25));
            assert_eq!(v["steady_state"]["max_abs_e"].as_array().unwrap().len(), 2);
            assert_eq!(v["steady_state"]["rms_e"].as_array().unwrap().len(), 2);
            assert_eq!(v["peak_voltage"].as_array().unwrap().len(), 2);
            match c {
                "rb" => {
                    assert!(
                        v["gamma"].is_null()
                            && v["l2"]["eps0_required"].is_null()
                            && v["final_params"].is_null()
                    );
                }
                "rbl" => {
                    assert_eq!(v["gamma"].as_f64(), Some(g.parse().unwrap()));
                    assert!(v["l2"]["eps0_required"].is_number() && v["final_params"].is_null());
                }
                _ => assert_eq!(v["final_params"].as_array().unwrap().len(), 5),
            }
            // ε0 = √(2ε/β) with the paper's ε = 0.01, β = 1.
            assert!((v["l2"]["eps0"].as_f64().unwrap() - 0.02f64.sqrt()).abs() < 1e-15);
        }
    }
}

/// `--no-disturbance` gives ‖w‖_T = 0, so no ratio.
#[test]
fn no_disturbance() {
    let v = json(&["simulate", "--no-disturbance", "--horizon", "2.5", "--json"]);
    assert_eq!(v["l2"]["w_norm"].as_f64(), Some(0.0));
    assert!(v["l2"]["ratio"].is_null());
}

/// `--out DIR` writes trace.csv (header + rows) and summary.json; two runs are byte-identical.
#[test]
fn out_dir_files_and_determinism() {
    let d1 = tmpdir("out1");
    let d2 = tmpdir("out2");
    for d in [&d1, &d2] {
        let o = rled(&[
            "simulate",
            "--controller",
            "ral",
            "--horizon",
            "2.5",
            "--out",
            d.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let s1 = std::fs::read(d1.join("summary.json")).unwrap();
    let s2 = std::fs::read(d2.join("summary.json")).unwrap();
    assert_eq!(s1, s2, "summary.json must be byte-identical across runs");
    assert_eq!(
        std::fs::read(d1.join("trace.csv")).unwrap(),
        std::fs::read(d2.join("trace.csv")).unwrap()
    );
    let csv = std::fs::read_to_string(d1.join("trace.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[..3], ["t", "e1", "e2"]);
    for col in ["de1", "I1", "eta2", "v1", "w2", "a_hat5"] {
        assert!(header.contains(&col), "missing column {col}");
    }
    let rows: Vec<&str> = lines.collect();
    // 2.5 s at 1 ms with a row every 10 periods.
    assert_eq!(rows.len(), 250);
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    let summary: serde_json::Value = serde_json::from_slice(&s1).unwrap();
    assert_eq!(summary["controller"], "ral");
}

/// The human table names the controller and the verdict of the run.
#[test]
fn human_output() {
    let o = rled(&[
        "simulate",
        "--controller",
        "rbl",
        "--gamma",
        "1.0",
        "--horizon",
        "2.5",
    ]);
    assert!(o.status.success());
    let s = stdout(&o);
    assert!(
        s.contains("RBL (γ = 1)") && s.contains("ratio") && s.contains("peak voltage"),
        "{s}"
    );
}

/// Bad input: exit code 2, one line on stderr naming the problem, nothing written.
fn assert_bad(args: &[&str], needle: &str) {
    let out = tmpdir(&format!(
        "bad-{}",
        needle.replace(['.', ' ', '/', '[', ']'], "_")
    ));
    let mut full: Vec<&str> = args.to_vec();
    let out_s = out.join("res");
    let out_str = out_s.to_str().unwrap().to_string();
    if args.first() == Some(&"simulate") {
        full.extend(["--out", &out_str]);
    }
    let o = rled(&full);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "rled {full:?}: {err}");
    assert!(
        err.contains(needle),
        "rled {full:?}: stderr {err:?} should name {needle:?}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err:?}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
    assert!(!out_s.exists(), "nothing may be written on bad input");
}

fn scenario_file(name: &str, body: &str) -> PathBuf {
    let d = tmpdir(name);
    let p = d.join("s.toml");
    std::fs::write(&p, body).unwrap();
    p
}

#[test]
fn bad_missing_file() {
    assert_bad(
        &["simulate", "--config", "/nonexistent/scenario.toml"],
        "/nonexistent/scenario.toml",
    );
}

#[test]
fn bad_unknown_key() {
    let p = scenario_file("unknown", "[simulation]\nts = 0.001\nbogus_key = 3\n");
    assert_bad(&["simulate", "--config", p.to_str().unwrap()], "bogus_key");
}

#[test]
fn bad_gamma() {
    assert_bad(&["simulate", "--gamma", "0"], "gains.gamma");
    assert_bad(&["simulate", "--gamma", "-0.5"], "gains.gamma");
}

#[test]
fn bad_ts() {
    assert_bad(&["simulate", "--ts", "0"], "simulation.ts");
    assert_bad(&["simulate", "--ts", "-1e-3"], "simulation.ts");
}

#[test]
fn bad_substeps() {
    assert_bad(&["simulate", "--substeps", "0"], "simulation.substeps");
}

#[test]
fn bad_nan() {
    let p = scenario_file("nan", "[gains]\nalpha1 = nan\n");
    assert_bad(
        &["simulate", "--config", p.to_str().unwrap()],
        "gains.alpha1",
    );
    assert_bad(&["simulate", "--horizon", "NaN"], "simulation.horizon");
}

#[test]
fn bad_inductance() {
    let p = scenario_file("inductance", "[motors]\ninductance = [0.016, 0.0]\n");
    assert_bad(
        &["simulate", "--config", p.to_str().unwrap()],
        "motors.inductance[1]",
    );
}

#[test]
fn bad_short_horizon() {
    // Shorter than one sampling period (ts = 1 ms): nothing to simulate.
    assert_bad(&["simulate", "--horizon", "5e-4"], "simulation.horizon");
    // Shorter than a period of the reference (2.5 s) is a valid run: a verify witness
    // often is one.
    let o = rled(&["simulate", "--horizon", "1.0", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_usage() {
    assert_bad(&["simulate", "--controller", "pid"], "pid");
    assert_bad(&["frobnicate"], "frobnicate");
}

/// `init --out` refuses to overwrite without `--force`.
#[test]
fn init_out_refuses_overwrite() {
    let d = tmpdir("init");
    let p = d.join("s.toml");
    let ps = p.to_str().unwrap();
    assert!(rled(&["init", "--out", ps]).status.success());
    assert_eq!(
        std::fs::read_to_string(&p).unwrap(),
        std::fs::read_to_string(repo("examples/paper.toml")).unwrap()
    );
    let o = rled(&["init", "--out", ps]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"));
    assert!(rled(&["init", "--out", ps, "--force"]).status.success());
}

/// `simulate --bounds FILE` replaces ζ, ξ and λmax by a `rled bounds` result: the run
/// changes; a missing file is bad input.
#[test]
fn simulate_with_bounds_file() {
    let d = tmpdir("bounds");
    let b = d.join("bounds.json");
    let o = rled(&["bounds", "--samples", "2000", "--out", b.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let base = json(&["simulate", "--horizon", "2.5", "--json"]);
    let with = json(&[
        "simulate",
        "--horizon",
        "2.5",
        "--json",
        "--bounds",
        b.to_str().unwrap(),
    ]);
    assert_ne!(
        base["l2"], with["l2"],
        "the computed bounds must change the run"
    );
    // The same through the scenario key, relative to the scenario file.
    let p = d.join("s.toml");
    std::fs::write(
        &p,
        "[controller]\nbounds = \"bounds.json\"\n[simulation]\nhorizon = 2.5\n",
    )
    .unwrap();
    let via_key = json(&["simulate", "--config", p.to_str().unwrap(), "--json"]);
    assert_eq!(via_key["l2"], with["l2"]);
    assert_bad(
        &["simulate", "--bounds", "/nonexistent/bounds.json"],
        "/nonexistent/bounds.json",
    );
}

/// `--threads N` runs the parallel commands on N worker threads (over RAYON_NUM_THREADS),
/// with the same result; 0 or a non-number is a usage error naming the option, and
/// nothing is written.
#[test]
fn threads_option() {
    let bounds = |threads: &str, env: Option<&str>| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_rled"));
        c.args([
            "bounds",
            "--samples",
            "1000",
            "--json",
            "--threads",
            threads,
        ]);
        if let Some(e) = env {
            c.env("RAYON_NUM_THREADS", e);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let timing = v.as_object_mut().unwrap().remove("timing").unwrap();
        (v, timing["threads"].as_u64().unwrap())
    };
    let (one, t1) = bounds("1", None);
    let (two, t2) = bounds("2", Some("1"));
    assert_eq!((t1, t2), (1, 2), "the pool has the requested size");
    assert_eq!(one, two, "bounds depends on the thread count");

    let d = tmpdir("threads");
    let out = d.join("out");
    let o = out.to_str().unwrap();
    for bad in ["0", "two", "-1", ""] {
        for args in [
            vec!["verify", "--out", o],
            vec!["merge", "x.json", "--out", o],
            vec!["bounds", "--out", o],
            vec!["reproduce", "--quick", "--out", o],
            vec!["report", "x.json", "--out", o],
        ] {
            let mut full = args.clone();
            full.extend(["--threads", bad]);
            let r = rled(&full);
            let err = stderr(&r);
            assert_eq!(r.status.code(), Some(2), "rled {full:?}: {err}");
            assert!(err.contains("--threads"), "rled {full:?}: {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "one line: {err:?}");
            assert!(!out.exists(), "rled {full:?} wrote {}", out.display());
        }
    }
}

/// `[system] kind = "lti"` (examples/lti.toml, the second-order plant of issue 12):
/// `verify` prints the exact H∞ norm (1/(2ζ√(1 − ζ²)) = 2.551552 for ζ = 0.2) and the
/// 64-segment optimum next to the search's best, falsifies γ = 2 (exit 1) and not γ = 2.6.
#[test]
fn verify_lti_scenario_calibrates() {
    let o = rled(&[
        "verify",
        "--config",
        repo("examples/lti.toml").to_str().unwrap(),
        "--samples",
        "20",
        "--sensitivity-samples",
        "0",
    ]);
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{out}{}", stderr(&o));
    assert!(out.contains("exact H∞ norm 2.5515"), "{out}");
    assert!(out.contains("64-segment"), "{out}");
    let o = rled(&[
        "verify",
        "--config",
        repo("examples/lti.toml").to_str().unwrap(),
        "--samples",
        "20",
        "--sensitivity-samples",
        "0",
        "--json",
    ]);
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let status: Vec<&str> = r["designs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["verdict"]["status"].as_str().unwrap())
        .collect();
    assert_eq!(status, ["falsified", "not-falsified"]);
}

/// An unstable `[system]` is bad input: exit 2, one line naming `system.a`.
#[test]
fn verify_rejects_an_unstable_lti_system() {
    let d = tmpdir("lti-unstable");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        "[system]\nkind = \"lti\"\na = [[1.0]]\nb = [[1.0]]\nc = [[1.0]]\n",
    )
    .unwrap();
    let o = rled(&["verify", "--config", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("system.a") && e.lines().count() == 1, "{e}");
    assert!(o.stdout.is_empty());
}

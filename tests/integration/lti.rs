//! `[system] kind = "lti"` end to end through the binary: `rled verify` falsifies a claim
//! below the system's gain and writes a witness scenario; `rled simulate --config` of that
//! witness replays the run, and the gain it reports is the one `verify.json` states for
//! the witness, bit for bit (both are `Lti`'s one RK4 run of the same `w`, sampling and
//! horizon: the same code, so exact equality, not a tolerance).

use super::common::{rled, tmpdir};
use std::path::PathBuf;

/// The issue's plant `π²/(s² + 0.4πs + π²)` (H∞ norm 2.5516) claimed at γ = 2, small
/// Monte-Carlo and sensitivity budgets, the default search.
const SCENARIO: &str = r#"
[system]
kind = "lti"
a = [[0.0, 1.0], [-9.869604401089358, -1.2566370614359172]]
b = [[0.0], [9.869604401089358]]
c = [[1.0, 0.0]]

[simulation]
ts = 1e-3
substeps = 4
eps0 = 0.0

[verify]
gammas = [2.0]
samples = 20

[verify.sensitivity]
ts = [1e-3]
ts_min = 5e-4
ts_max = 2e-3
bisection_steps = 1
samples = 0
"#;

#[test]
fn a_witness_replays_through_simulate_with_the_gain_verify_states() {
    let d = tmpdir("replay");
    let cfg = d.join("lti.toml");
    std::fs::write(&cfg, SCENARIO).unwrap();
    let out = d.join("verify.json");
    let wdir = d.join("w");
    let o = rled(&[
        "verify",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--witness-dir",
        wdir.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "falsified expected: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let w = &report["designs"][0]["verdict"]["witness"];
    let stated = w["gamma_eff"]
        .as_f64()
        .expect("the witness states its gain");
    assert!(
        stated > 2.0,
        "a witness of γ = 2 has a gain above 2: {stated}"
    );
    let files: Vec<PathBuf> = std::fs::read_dir(&wdir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let o = rled(&["simulate", "--config", files[0].to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(run["gamma_eff"].as_f64(), Some(stated), "{run}");
    assert_eq!(run["eps0_required"], w["eps0_required"], "{run}");
    assert_eq!(run["spec_holds"], serde_json::Value::Bool(false));
    // ‖z‖_T and ‖w‖_T are reported, and their ratio is the ratio reported.
    let (z, wn) = (
        run["z_norm"].as_f64().unwrap(),
        run["w_norm"].as_f64().unwrap(),
    );
    assert_eq!(run["ratio"].as_f64(), Some(z / wn));
    // The human summary names the three figures.
    let o = rled(&["simulate", "--config", files[0].to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("‖z‖_T") && text.contains("‖w‖_T") && text.contains("gain"),
        "{text}"
    );
}

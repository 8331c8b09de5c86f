//! End-to-end tests of `rled bounds` (the binary), and of `apply_bounds_file`.

use super::common::{rled_with, tmpdir};
use std::path::PathBuf;
use std::process::Output;

fn rled(args: &[&str], threads: Option<usize>) -> Output {
    let n = threads.map(|n| n.to_string());
    match &n {
        Some(n) => rled_with(args, &[("RAYON_NUM_THREADS", n)]),
        None => rled_with(args, &[]),
    }
}

fn tmp(name: &str) -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| tmpdir("bounds")).join(name)
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("valid JSON on stdout")
}

#[test]
fn paper_scenario_json() {
    let v = json(&rled(&["bounds", "--json", "--samples", "3000"], None));
    let loaded = v["lambda"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["set"] == "loaded")
        .unwrap();
    // §5: λmax = 0.3295 for a(250 g), 0 ≤ θ2 ≤ 2π (the exact 0.329568… truncated).
    let vertex = loaded["max"]["vertex"].as_f64().unwrap();
    assert_eq!((vertex * 1e4).floor() / 1e4, 0.3295);
    assert_eq!(loaded["max"]["sdp"]["certified"], true);
    assert_eq!(loaded["max"]["sdp"]["status"], "Solved");
    // The record names the domain, the seeds and the acceleration.
    assert_eq!(v["domain"]["payload"][1], 0.25);
    assert!(
        v["domain"]["acceleration"]
            .as_str()
            .unwrap()
            .contains("forward dynamics")
    );
    assert_eq!(v["settings"]["samples"], 3000);
    assert!(v["validation_seed"].as_u64().unwrap() != v["settings"]["seed"].as_u64().unwrap());
    // ζ, ξ for each law; RAL has no Δf.
    let laws = v["laws"].as_array().unwrap();
    assert_eq!(laws.len(), 3);
    assert!(laws[2]["zeta"].is_null());
    for law in laws {
        for f in law["xi"].as_array().unwrap() {
            assert_eq!(f["lp_status"], "Solved");
            assert!(f["fit_max_violation"].as_f64().unwrap() <= 0.0);
        }
    }
    let sel = &v["selected"];
    assert_eq!(sel["controller"], "rbl");
    assert_eq!(sel["zeta"].as_array().unwrap().len(), 3);
    assert_eq!(sel["xi"].as_array().unwrap().len(), 5);
}

#[test]
fn reproducible_for_any_thread_count_and_seed_dependent() {
    let strip = |mut v: serde_json::Value| {
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    let a = strip(json(&rled(
        &["bounds", "--json", "--samples", "2000", "--seed", "5"],
        Some(1),
    )));
    let b = strip(json(&rled(
        &["bounds", "--json", "--samples", "2000", "--seed", "5"],
        Some(2),
    )));
    assert_eq!(a, b);
    let c = strip(json(&rled(
        &["bounds", "--json", "--samples", "2000", "--seed", "6"],
        Some(2),
    )));
    assert_ne!(a["laws"], c["laws"]);
}

#[test]
fn writes_the_file_and_prints_the_table_beside_the_paper() {
    let path = tmp("bounds.json");
    let out = rled(
        &[
            "bounds",
            "--samples",
            "2000",
            "--out",
            path.to_str().unwrap(),
        ],
        None,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("0.3295"), "{text}");
    assert!(text.contains("paper"));
    assert!(text.contains("validation"));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(v["schema_version"], 1);

    // apply_bounds_file takes `selected` (λmax: the RAL-box certificate).
    let mut g = rled_synth::Gains::default();
    rled::constants::apply_bounds_file(&path, &mut g).unwrap();
    let sel = &v["selected"];
    assert_eq!(g.zeta[1], sel["zeta"][1].as_f64().unwrap());
    assert_eq!(g.xi[4], sel["xi"][4].as_f64().unwrap());
    let ral = v["lambda"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["set"] == "ral_box")
        .unwrap();
    assert_eq!(
        g.lambda_max,
        ral["max"]["sdp"]["recheck"]["bound"].as_f64().unwrap()
    );
    assert!(g.lambda_max > 0.3295);
    // For another law.
    let mut g2 = rled_synth::Gains::default();
    rled::constants::apply_bounds_file_for(&path, rled_synth::ControllerKind::Ral, &mut g2)
        .unwrap();
    assert_eq!(g2.lambda_max, g.lambda_max);
    // Computed at γ = 0.15: refused for another γ.
    let mut g3 = rled_synth::Gains {
        gamma: 1.0,
        ..Default::default()
    };
    let err = rled::constants::apply_bounds_file(&path, &mut g3).unwrap_err();
    assert!(format!("{err:#}").contains("gamma"));
}

#[test]
fn scenario_file_bounds_section() {
    let path = tmp("scenario.toml");
    std::fs::write(
        &path,
        "[bounds]\nsamples = 1500\nvalidation_samples = 1000\nerror_radius = 0.3\nmode = \"paper\"\ns_min = 0.02\nsafety_factor = 1.5\n",
    )
    .unwrap();
    let v = json(&rled(
        &["bounds", "--json", "--config", path.to_str().unwrap()],
        None,
    ));
    assert_eq!(v["domain"]["error_radius"], 0.3);
    assert_eq!(v["selected"]["mode"], "paper");
    assert_eq!(v["selected"]["zeta"][0], 0.0);
    assert_eq!(v["selected"]["xi"][0], 0.0);
    let f = &v["laws"][1]["xi"][1];
    assert_eq!(f["valid_for_s_at_least"], 0.02);
    let (fitted, applied) = (
        f["fitted"][2].as_f64().unwrap(),
        f["applied"][2].as_f64().unwrap(),
    );
    assert!((applied - 1.5 * fitted).abs() <= 1e-12 * applied);
}

fn bad(args: &[&str], toml: Option<&str>, field: &str) {
    let mut a: Vec<String> = vec!["bounds".into()];
    a.extend(args.iter().map(|s| s.to_string()));
    if let Some(t) = toml {
        let p = tmp(&format!("bad-{}.toml", field.replace(['[', ']', '.'], "_")));
        std::fs::write(&p, t).unwrap();
        a.push("--config".into());
        a.push(p.to_str().unwrap().into());
    }
    let refs: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
    let out = rled(&refs, None);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{field}: {err}");
    assert!(err.contains(field), "expected {field} in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
}

#[test]
fn bad_input_exits_2_naming_the_field() {
    bad(&["--samples", "0"], None, "bounds.samples");
    bad(
        &[],
        Some("[bounds]\nerror_radius = -1.0\n"),
        "bounds.error_radius",
    );
    bad(
        &[],
        Some("[bounds]\neta_radius = 0.0\n"),
        "bounds.eta_radius",
    );
    bad(
        &[],
        Some("[bounds]\nerror_radius = nan\n"),
        "bounds.error_radius",
    );
    bad(
        &[],
        Some("[bounds]\nvalidation_samples = 0\n"),
        "bounds.validation_samples",
    );
    bad(
        &[],
        Some("[bounds]\ntheta_min = [0.0, 3.0]\ntheta_max = [6.0, 1.0]\n"),
        "bounds.theta_min[1]",
    );
    bad(
        &[],
        Some("[bounds]\ntheta_min = [0.0, 2.0]\ntheta_max = [6.0, 2.0]\n"),
        "bounds.theta_min[1]",
    );
    bad(&[], Some("[bounds]\ns_min = 2.0\n"), "bounds.s_min");
    bad(
        &[],
        Some("[bounds]\nsafety_factor = 0.5\n"),
        "bounds.safety_factor",
    );
    bad(&[], Some("[bounds]\nw_max = inf\n"), "bounds.w_max");
    bad(&[], Some("[bounds]\nunknown_key = 1\n"), "unknown_key");
    bad(&[], Some("[arm]\npayload_max = 0.0\n"), "arm.payload_max");
}

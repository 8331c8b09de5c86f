//! End-to-end tests of `rled tune`: the spec stays fixed, the tuned scenario replays its
//! final verdict byte for byte, same seed gives the same bytes for 1 and 2 threads, and
//! bad `[tune]` input is refused before any work. Budgets are tiny (a 3-s scenario,
//! `--quick`) so the suite stays fast.

use super::common::{rled, s, small_with, tmpdir};
use rled::Scenario;
use rled::tuning::{Spec, design_scenario};
use rled_synth::ControllerKind;
use std::path::{Path, PathBuf};

/// [`super::common::SMALL`] with 8 samples, no sensitivity re-runs, and few tuning rounds.
const VERIFY: &str = "[verify]\nsamples = 8\n[verify.sensitivity]\nsamples = 0\n";
const TUNE: &str = "[tune]\nrounds = 4\npool_samples = 2\nattack_every = 2\nattack_samples = 6\n";
/// The deployed loop (issue 29): sensors, amplifiers and a plant that differs, all spec.
const DEPLOYED: &str = "[simulation.measurement]\nencoder_counts = [4096, 4096]\n\
    velocity = { kind = \"backward-difference\", cutoff_hz = 200.0 }\n\
    current_resolution = [0.01, 0.01]\ncurrent_noise = [0.002, 0.001]\ndelay = 0.0005\n\
    voltage_limit = [48.0, 48.0]\n[plant]\ncoulomb = [0.01, 0.005]\n[plant.motors]\n\
    resistance = [7.0, 9.0]\n[verify.distribution]\ncoulomb_max = [0.01, 0.005]\n\
    [verify.distribution.motors]\nresistance = 0.2\n";

fn small(dir: &Path) -> PathBuf {
    let p = dir.join("small.toml");
    std::fs::write(&p, small_with(&[VERIFY, TUNE])).unwrap();
    p
}

fn without_timings(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).unwrap()).expect("tune.json parses");
    v.as_object_mut().unwrap().remove("timings");
    v
}

/// One tuning of the deployed loop (sensors, amplifiers, a plant that differs, drawn
/// tolerances), run on 1 and on 2 threads: same bytes; every spec field of the tuned
/// scenario equals the input's; `rled verify --config tuned.toml` reproduces the final
/// report byte for byte.
#[test]
fn tuned_scenario_keeps_the_spec_and_replays_its_verdict() {
    let d = tmpdir("replay");
    let cfg = d.join("deployed.toml");
    std::fs::write(&cfg, small_with(&[VERIFY, TUNE, DEPLOYED])).unwrap();
    let (o1, o2) = (d.join("t1"), d.join("t2"));
    for (out, threads) in [(&o1, "1"), (&o2, "2")] {
        let o = rled(&[
            "tune",
            "--config",
            s(&cfg),
            "--controllers",
            "rbl",
            "--gammas",
            "1.0",
            "--out",
            s(out),
            "--threads",
            threads,
        ]);
        let code = o.status.code();
        assert!(
            code == Some(0) || code == Some(1),
            "{code:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // One design: the files are `tuned.toml` and `verify.json`.
    let tuned_name = "tuned.toml";
    let a = std::fs::read(o1.join(tuned_name)).unwrap();
    assert_eq!(
        a,
        std::fs::read(o2.join(tuned_name)).unwrap(),
        "tuned file, 1 vs 2 threads"
    );
    assert_eq!(
        without_timings(&o1.join("tune.json")),
        without_timings(&o2.join("tune.json")),
        "tune.json but for timings, 1 vs 2 threads"
    );

    // The spec: the input scenario's design (rbl, γ = 1) against the tuned file.
    let input = Scenario::from_file(&cfg).unwrap();
    let tuned = Scenario::from_file(&o1.join(tuned_name)).unwrap();
    assert_eq!(
        Spec::of(&design_scenario(&input, ControllerKind::Rbl, 1.0)),
        Spec::of(&tuned),
        "the tuner changed part of the spec"
    );
    assert_eq!(tuned.verify.distribution, input.verify.distribution);
    assert_eq!(tuned.disturbance, input.disturbance);
    assert_eq!(
        tuned.simulation.eps0,
        Some(input.gains.eps0()),
        "ε0 pinned to the input's √(2ε/β)"
    );
    // Something was tuned (the design is not the input's).
    assert_ne!(tuned.gains, input.gains);

    // Replay.
    let replay = d.join("replay.json");
    let o = rled(&[
        "verify",
        "--config",
        s(&o1.join(tuned_name)),
        "--out",
        s(&replay),
    ]);
    assert!(o.status.code() == Some(0) || o.status.code() == Some(1));
    assert_eq!(
        std::fs::read(&replay).unwrap(),
        std::fs::read(o1.join("verify.json")).unwrap(),
        "rled verify --config tuned.toml reproduces the final verdict"
    );
    // tune.json embeds the same report.
    let t = without_timings(&o1.join("tune.json"));
    // That verdict is the last certification's, on a seed that is not the input's: the
    // selection verifies (and the pool and the attacks) drew from verify.seed alone.
    let certs = t["designs"][0]["certifications"].as_array().unwrap();
    assert!(!certs.is_empty());
    let last = certs.last().unwrap()["seed"].as_u64().unwrap();
    assert_eq!(
        tuned.verify.seed, last,
        "tuned.toml carries the certification seed"
    );
    for c in certs {
        assert_ne!(c["seed"].as_u64().unwrap(), input.verify.seed);
    }
    let embedded = &t["designs"][0]["final_verify"];
    let replayed: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&replay).unwrap()).unwrap();
    assert_eq!(embedded, &replayed);
    // The exit code says whether the design was found.
    let ending = t["designs"][0]["ending"].as_str().unwrap();
    let status = replayed["designs"][0]["verdict"]["status"]
        .as_str()
        .unwrap();
    assert!(
        (ending == "not-falsified") == (status == "not-falsified"),
        "{ending} vs {status}"
    );
}

/// Bad `[tune]` input: exit 2, the field named, nothing written.
#[test]
fn bad_tune_settings_are_refused_naming_the_field() {
    let d = tmpdir("bad");
    for (extra, field) in [
        (
            "[tune.boxes]\nalpha1 = [50.0, 5.0]\n",
            "tune.boxes.alpha1[1]",
        ),
        (
            "[tune.boxes]\nalpha2 = [0.0, 5.0]\n",
            "tune.boxes.alpha2[0]",
        ),
        (
            "[tune.boxes]\nalpha2 = [-1.0, 5.0]\n",
            "tune.boxes.alpha2[0]",
        ),
        ("[tune.boxes]\nalpha2 = [1.0]\n", "tune.boxes.alpha2"),
        ("[tune.boxes]\nbogus = [1.0, 2.0]\n", "tune.boxes.bogus"),
        ("[tune]\nfree = [\"alpha1\", \"kp\"]\n", "tune.free[1]"),
        ("[tune]\nfree = []\n", "tune.free"),
        ("[tune]\nrounds = 0\n", "tune.rounds"),
        ("[tune]\nsigma = 0.0\n", "tune.sigma"),
        ("[tune]\nfree = [\"zeta0\"]\n", "tune.boxes.zeta0"),
        // Sized refusals of the budget, before any work.
        (
            "[tune]\nattack_samples = 100000000\n",
            "tune.attack_samples",
        ),
        ("[tune]\npopulation = 1000000000\n", "tune.population"),
        // A certification stream that would reuse the selection's samples (verify.seed = 1).
        ("[tune]\ncertify_seed = 0\n", "tune.certify_seed"),
    ] {
        let cfg = d.join("bad.toml");
        std::fs::write(&cfg, small_with(&[VERIFY, extra])).unwrap();
        let out = d.join("out");
        let o = rled(&["tune", "--config", s(&cfg), "--out", s(&out)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra}: {err}");
        assert!(err.contains(field), "{extra}: expected {field} in: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!out.exists(), "{extra}: wrote output");
    }
    // A zero budget on the command line.
    let cfg = small(&d);
    let o = rled(&["tune", "--config", s(&cfg), "--budget", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("tune.rounds"));
    // RB has no γ to tune for.
    let o = rled(&["tune", "--config", s(&cfg), "--controllers", "rb"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--controllers"));
}

/// `--frontier`: γ scanned upwards, tuning stops at the first γ whose tuned design is not
/// falsified, and the given gains are verified on until one is met.
#[test]
fn frontier_scans_gamma_upwards_and_stops_at_the_first_met() {
    let d = tmpdir("frontier");
    let cfg = small(&d);
    let out = d.join("f");
    let o = rled(&[
        "tune",
        "--config",
        s(&cfg),
        "--controllers",
        "rbl",
        "--gammas",
        "1.0,0.3",
        "--frontier",
        "--ts-list",
        "1e-3",
        "--out",
        s(&out),
    ]);
    let t = without_timings(&out.join("tune.json"));
    let row = &t["frontier"][0];
    // Exit 1 only where the frontier has no γ met at some ts (issue 35 item 12).
    let complete = !row["start_gamma"].is_null() || !row["tuned_gamma"].is_null();
    assert_eq!(
        o.status.code(),
        Some(if complete { 0 } else { 1 }),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let floats = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let tried = floats(&row["tried"]);
    let start_tried = floats(&row["start_tried"]);
    assert!(
        tried.windows(2).all(|w| w[0] < w[1]),
        "{tried:?} not ascending"
    );
    assert!(
        start_tried.starts_with(&tried),
        "{start_tried:?} vs {tried:?}"
    );
    // One design entry per γ tuned, in the same order; only the last may be met (found:
    // the tuning ended on a design nothing falsified, pool witnesses included).
    let designs = t["designs"].as_array().unwrap();
    assert_eq!(designs.len(), tried.len());
    let met: Vec<bool> = designs
        .iter()
        .map(|d| d["ending"] == "not-falsified")
        .collect();
    assert!(met[..met.len() - 1].iter().all(|m| !m), "{met:?}");
    match row["tuned_gamma"].as_f64() {
        Some(g) => {
            assert_eq!(Some(&g), tried.last());
            assert!(met[met.len() - 1]);
        }
        None => {
            assert_eq!(tried, vec![0.3, 1.0]);
            assert!(!met.iter().any(|m| *m));
        }
    }
    match row["start_gamma"].as_f64() {
        Some(g) => {
            assert!(start_tried.contains(&g));
            if start_tried.len() > tried.len() {
                // Verified alone past the tuned γ: the scan stops at the first one met.
                assert_eq!(start_tried.last(), Some(&g));
            }
        }
        None => assert_eq!(start_tried, vec![0.3, 1.0]),
    }
    for d in designs {
        let f = d["tuned_file"].as_str().unwrap();
        assert!(f.starts_with("ts0.001-tuned-rbl-"), "{f}");
        assert!(out.join(f).exists());
    }
}

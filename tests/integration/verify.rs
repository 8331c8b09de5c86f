//! End-to-end tests of `rled verify` and `rled merge`: a falsified design and its
//! replayable witness, determinism across thread counts and shards, and bad input.
//! Budgets are tiny (a 3 s scenario, a few samples) so the suite stays fast.

use super::common::{SMALL, rled, rled_with, s, small, stderr, tmpdir};
use std::path::Path;
use std::process::Output;

fn rled_env(args: &[&str], threads: Option<&str>) -> Output {
    match threads {
        Some(t) => rled_with(args, &[("RAYON_NUM_THREADS", t)]),
        None => rled_with(args, &[]),
    }
}

/// RBL at γ = 0.15 cannot meet its claim at 1 ms (it fails on the paper's own
/// disturbance: ratio ≈ 1.8): `falsified`, exit 1, and the witness replays through
/// `rled simulate` to the same violation, bit for bit.
#[test]
fn overclaimed_design_is_falsified_with_a_replayable_witness() {
    let d = tmpdir("falsified");
    let cfg = small(&d, "");
    let (rep, junit, wd) = (d.join("r.json"), d.join("j.xml"), d.join("w"));
    let r = falsified_with_replayed_witness(&cfg, &rep, &wd, &["--junit", s(&junit)]);
    assert_eq!(r["schema_version"], 1);
    assert_eq!(
        r["designs"][0]["verdict"]["witness"]["counter_example"],
        true
    );
    assert!(
        std::fs::read_to_string(&junit)
            .unwrap()
            .contains("<failure")
    );
}

/// `rled verify` of `cfg` (plus `extra`) into `rep` and `wd`: exit 1, the design falsified,
/// and its witness file replayed by `rled simulate` to the same violation, bit for bit.
/// Returns the report.
fn falsified_with_replayed_witness(
    cfg: &Path,
    rep: &Path,
    wd: &Path,
    extra: &[&str],
) -> serde_json::Value {
    let mut args = vec![
        "verify",
        "--config",
        s(cfg),
        "--out",
        s(rep),
        "--witness-dir",
        s(wd),
    ];
    args.extend(extra);
    let o = rled(&args);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(rep).unwrap()).unwrap();
    let v = &r["designs"][0]["verdict"];
    assert_eq!(v["status"], "falsified");
    let w = &v["witness"];
    let wf = wd.join("witness-rbl-0.15.toml");
    let o = rled(&["simulate", "--config", s(&wf), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sim: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(sim["spec_holds"], false);
    assert_eq!(sim["l2"]["eps0_required"], w["eps0_required"]);
    assert!(sim["l2"]["eps0_required"].as_f64().unwrap() > sim["l2"]["eps0"].as_f64().unwrap());
    r
}

/// 1 thread vs 2 threads (through RAYON_NUM_THREADS and through `--threads N`, which
/// takes precedence), and 3 shards merged vs one run: byte-identical reports.
#[test]
fn reports_do_not_depend_on_threads_or_shards() {
    let d = tmpdir("determinism");
    let cfg = small(&d, "");
    let (a, b) = (d.join("t1.json"), d.join("t2.json"));
    let args = |out: &Path| {
        vec![
            "verify".to_string(),
            "--config".into(),
            s(&cfg).into(),
            "--controllers".into(),
            "rb,rbl".into(),
            "--samples".into(),
            "7".into(),
            "--out".into(),
            s(out).into(),
        ]
    };
    let run = |out: &Path, t: &str, extra: &[&str]| {
        let mut v = args(out);
        v.extend(extra.iter().map(|x| x.to_string()));
        let refs: Vec<&str> = v.iter().map(|x| x.as_str()).collect();
        rled_env(&refs, Some(t))
    };
    let o1 = run(&a, "1", &[]);
    assert!(o1.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o1));
    run(&b, "2", &[]);
    let one = std::fs::read(&a).unwrap();
    assert_eq!(one, std::fs::read(&b).unwrap(), "1 vs 2 threads differ");
    let c = d.join("flag2.json");
    let o = run(&c, "1", &["--threads", "2"]);
    assert_eq!(o.status.code(), o1.status.code(), "{}", stderr(&o));
    assert_eq!(
        one,
        std::fs::read(&c).unwrap(),
        "--threads 2 differs from 1 thread"
    );
    let mut shards = Vec::new();
    for k in 1..=3 {
        let p = d.join(format!("shard{k}.json"));
        let o = run(&p, "1", &["--shard", &format!("{k}/3"), "--threads", "2"]);
        assert!(o.status.success(), "{}", stderr(&o));
        shards.push(p);
    }
    let merged = d.join("merged.json");
    let mut m = vec!["merge"];
    m.extend(shards.iter().map(|p| s(p)));
    m.extend(["--out", s(&merged), "--threads", "1"]);
    let o = rled(&m);
    assert_eq!(o.status.code(), o1.status.code(), "{}", stderr(&o));
    assert_eq!(
        one,
        std::fs::read(&merged).unwrap(),
        "merged shards differ from one run"
    );
}

fn fails_with(args: &[&str], needle: &str) {
    let o = rled(args);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains(needle),
        "{args:?}: `{e}` does not name `{needle}`"
    );
    assert_eq!(e.lines().count(), 1, "one line: {e}");
}

/// Bad input: exit 2 with one line that names the problem.
#[test]
fn bad_input_exits_2_naming_the_problem() {
    let d = tmpdir("bad");
    let cfg = small(&d, "");
    let c = s(&cfg);
    fails_with(
        &["verify", "--config", c, "--shard", "3/2"],
        "--shard = 3/2",
    );
    fails_with(
        &["verify", "--config", c, "--energy-max", "-1"],
        "verify.distribution.energy_max = -1",
    );
    fails_with(
        &["verify", "--config", c, "--beta", "1.5"],
        "verify.beta = 1.5",
    );
    fails_with(&["verify", "--config", c, "--beta", "0"], "verify.beta = 0");
    let empty = d.join("empty.toml");
    std::fs::write(
        &empty,
        SMALL.replace("energy_max = 2.0", "energy_max = 2.0\nfamilies = []"),
    )
    .unwrap();
    fails_with(
        &["verify", "--config", s(&empty)],
        "verify.distribution.families",
    );
    // Shards of different scenarios (different seeds).
    let (p1, p2) = (d.join("a.json"), d.join("b.json"));
    for (p, seed, k) in [(&p1, "1", "1/2"), (&p2, "2", "2/2")] {
        let o = rled(&[
            "verify",
            "--config",
            c,
            "--samples",
            "2",
            "--seed",
            seed,
            "--shard",
            k,
            "--out",
            s(p),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    fails_with(
        &["merge", s(&p1), s(&p2), "--out", s(&d.join("m.json"))],
        "shards of different scenarios",
    );
    // A missing shard.
    fails_with(
        &["merge", s(&p1), "--out", s(&d.join("m.json"))],
        "shard = 2/2",
    );
}

/// `--sensitivity-samples N` sets how many Monte-Carlo samples are re-run at each listed
/// ts of the sensitivity table (0: none), overriding the file.
#[test]
fn sensitivity_samples_option_overrides_the_file() {
    let d = tmpdir("sensitivity-samples");
    let cfg = small(&d, "samples = 50\n");
    for (n, expect) in [("3", Some(3)), ("0", None)] {
        let rep = d.join(format!("r{n}.json"));
        let o = rled(&[
            "verify",
            "--config",
            s(&cfg),
            "--sensitivity-samples",
            n,
            "--out",
            s(&rep),
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&rep).unwrap()).unwrap();
        let rows = r["designs"][0]["sensitivity"]["rows"]
            .as_array()
            .unwrap_or_else(|| panic!("no sensitivity rows: {r}"));
        let listed: Vec<_> = rows.iter().filter(|x| x["bisection"] == false).collect();
        assert!(!listed.is_empty());
        for row in listed {
            assert_eq!(row["mc_samples"].as_u64(), expect, "{row}");
        }
    }
    fails_with(
        &["verify", "--sensitivity-samples", "many"],
        "--sensitivity-samples",
    );
}

/// A verify run may be shorter than a period of the reference (here 1.5 s against 2.5 s);
/// its witness still replays through `rled simulate` to the same violation, and `rled
/// report` draws the page (both refused such a horizon before).
#[test]
fn a_witness_shorter_than_a_reference_period_replays() {
    let d = tmpdir("short");
    let cfg = d.join("short.toml");
    let short = SMALL.replace("horizon = 2.5\ntail = 0.5", "horizon = 1.0\ntail = 0.5");
    assert_ne!(short, SMALL);
    std::fs::write(&cfg, short).unwrap();
    let (rep, wd) = (d.join("r.json"), d.join("w"));
    let r = falsified_with_replayed_witness(&cfg, &rep, &wd, &[]);
    let w = &r["designs"][0]["verdict"]["witness"];
    assert!(w["horizon"].as_f64().unwrap() < 2.5, "{w}");
    let o = rled(&["report", s(&rep), "--out", s(&d.join("page"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("page").join("index.html").exists());
}

/// `--margins` on a deployed loop: three margins per design, each a bracket of neighbouring
/// grid values that the runs it lists support, the same bytes at 1 and 2 threads, a line in
/// the summary, and a figure per margin in `rled report`.
#[test]
fn margins_bracket_their_grid_and_are_drawn() {
    let d = tmpdir("margins");
    // Gains `rled tune --controllers rbl --gammas 1.0` returned for the built-in scenario
    // (rounded): a design that passes the small scenario's ideal loop, so that its margins
    // end inside their ranges rather than at an end.
    let cfg = small(
        &d,
        "[gains]\nalpha1 = 5.09\nalpha2 = 1000.0\nalpha3 = 1000.0\neps1 = 0.0072\neps2 = 0.00077\n\
         beta1 = 0.048\nbeta2 = 2.28\nzeta = [0.0, 5.49, 0.549]\nxi = [0.0, 18.4, 184.0, 276.0, 460.0]\n\
         [simulation.measurement]\nencoder_counts = [4096, 4096]\n\
         [verify.margins]\nbisection_steps = 3\nencoder_counts_min = 256\nencoder_counts_max = 65536\n",
    );
    let run = |out: &Path, threads: &str| {
        rled_env(
            &[
                "verify",
                "--config",
                s(&cfg),
                "--gammas",
                "1.0",
                "--margins",
                "--out",
                s(out),
            ],
            Some(threads),
        )
    };
    let (a, b) = (d.join("m1.json"), d.join("m2.json"));
    let o = run(&a, "1");
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("margins on"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    run(&b, "2");
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());

    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&a).unwrap()).unwrap();
    let m = &r["designs"][0]["margins"];
    let axes = m["axes"].as_array().unwrap();
    let names: Vec<&str> = axes
        .iter()
        .map(|a| a["quantity"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["delay", "encoder_counts", "motor_deviation"]);
    assert_eq!(r["scenario"]["verify"]["margins"]["enabled"], true);
    for a in axes {
        let tested = a["tested"].as_array().unwrap();
        let verdict_at = |v: &serde_json::Value| {
            tested
                .iter()
                .find(|t| &t["value"] == v)
                .map(|t| t["falsified"].as_bool().unwrap())
        };
        let (tol, fal) = (&a["tolerated"], &a["falsified_at"]);
        if !tol.is_null() {
            assert_eq!(verdict_at(tol), Some(false), "{a}");
        }
        if !fal.is_null() {
            assert_eq!(verdict_at(fal), Some(true), "{a}");
        }
        if let (Some(t), Some(f)) = (tol.as_f64(), fal.as_f64()) {
            // Neighbours on the grid: one step apart (the encoder's grid halves).
            let step = a["resolution"].as_f64().unwrap();
            let gap = if a["quantity"] == "encoder_counts" {
                (t - f, t / 2.0)
            } else {
                (f - t, step)
            };
            assert!((gap.0 - gap.1).abs() <= 1e-12 * gap.1.abs().max(1.0), "{a}");
        }
        let range = a["range"].as_array().unwrap();
        assert_eq!(range.len(), 2);
    }
    // The checks above are not vacuous: some margin ends inside its range.
    assert!(
        axes.iter()
            .any(|a| !a["tolerated"].is_null() && !a["falsified_at"].is_null()),
        "{m}"
    );
    let delay = &axes[0];
    assert_eq!(delay["range"][1].as_f64(), Some(1e-3));
    assert_eq!(axes[1]["range"][0].as_f64(), Some(65536.0));
    assert_eq!(axes[2]["range"][1].as_f64(), Some(0.5));

    let out = d.join("page");
    let o = rled(&["report", s(&a), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("Margins of the deployed loop"));
    for q in ["delay", "encoder-counts", "motor-deviation"] {
        let found = std::fs::read_dir(out.join("figures"))
            .unwrap()
            .filter_map(|e| e.ok())
            .any(|e| {
                let n = e.file_name().to_string_lossy().to_string();
                n.starts_with(&format!("margin-{q}-")) && n.ends_with(".svg")
            });
        assert!(found, "no margin figure for {q}");
    }
}

/// `--stop-at-first` on the known-gain LTI system (H∞ norm 2.55, examples/lti.toml) with
/// γ = 1 (the samples violate), 2 (only the search does) and 2.6 (nothing does): the γ = 1
/// design stops at a validated Monte-Carlo violation with exactly the rows the full run
/// has for the samples it ran; γ = 2 runs its samples and search in full and skips the
/// sensitivity; γ = 2.6 is the full run's design, byte for byte; and where a run stops
/// does not depend on the thread count.
#[test]
fn stop_at_first_spends_the_budget_only_where_nothing_falsifies() {
    let d = tmpdir("stop-at-first");
    let cfg = d.join("lti.toml");
    let text = std::fs::read_to_string(super::common::repo("examples/lti.toml"))
        .unwrap()
        .replace("gammas = [2.0, 2.6]", "gammas = [1.0, 2.0, 2.6]");
    assert!(text.contains("gammas = [1.0, 2.0, 2.6]"));
    std::fs::write(&cfg, text + "rows = \"all\"\n").unwrap();
    let run = |name: &str, t: &str, extra: &[&str]| -> (serde_json::Value, Vec<u8>) {
        let out = d.join(name);
        let mut a = vec!["verify", "--config", s(&cfg), "--out", s(&out)];
        a.extend(extra);
        let o = rled_env(&a, Some(t));
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let bytes = std::fs::read(&out).unwrap();
        (serde_json::from_slice(&bytes).unwrap(), bytes)
    };
    let (full, _) = run("full.json", "2", &[]);
    let (first, bytes) = run("first.json", "2", &["--stop-at-first"]);
    let (_, bytes1) = run("first1.json", "1", &["--stop-at-first"]);
    assert_eq!(bytes, bytes1, "where a run stops depends on the threads");
    let (f, e) = (&full["designs"], &first["designs"]);
    let n = full["samples"].as_u64().unwrap();

    // γ = 1: stopped at its first validated Monte-Carlo violation.
    let v = &e[0]["verdict"];
    assert_eq!(v["status"], "falsified");
    assert_eq!(v["stopped_early"], true);
    let ran = v["samples"].as_u64().unwrap();
    assert!(0 < ran && ran < n, "ran {ran} of {n}");
    assert!(
        v["violation_rate_upper"].is_null(),
        "no CP bound after optional stopping"
    );
    assert_eq!(
        e[0]["rows"],
        serde_json::json!(f[0]["rows"].as_array().unwrap()[..ran as usize])
    );
    let w = &v["witness"];
    assert_eq!(w["counter_example"], true);
    let source = w["source"].as_str().unwrap();
    let i: usize = source.rsplit(' ').next().unwrap().parse().expect(source);
    assert!(i < ran as usize, "{source}");
    assert_eq!(
        f[0]["rows"][i]["violation"], true,
        "the witness is a violation of the full run"
    );
    assert!(e[0]["search"].is_null() && e[0]["sensitivity"].is_null());

    // γ = 2: no sample violates, so the samples and the search run in full.
    assert_eq!(f[1]["monte_carlo"]["violations"], 0);
    assert_eq!(e[1]["verdict"]["status"], "falsified");
    assert!(e[1]["verdict"].get("stopped_early").is_none());
    assert_eq!(e[1]["monte_carlo"], f[1]["monte_carlo"]);
    assert_eq!(e[1]["search"], f[1]["search"]);
    assert!(e[1]["sensitivity"].is_null() && !f[1]["sensitivity"].is_null());

    // γ = 2.6: nothing falsifies it; the full run's design.
    assert_eq!(f[2]["verdict"]["status"], "not-falsified");
    assert_eq!(e[2], f[2]);

    let o = rled(&[
        "verify",
        "--config",
        s(&cfg),
        "--stop-at-first",
        "--shard",
        "1/2",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--shard"), "{}", stderr(&o));
}

/// The sensitivity's re-runs at another ts integrate with a step no longer than the
/// design's (1 ms / 10 substeps): 1 substep at 0.1 ms, 20 at 2 ms; with a computation
/// delay of 2 of the 10 steps (0.2 ms) the grid keeps the delay on whole steps, so the
/// substeps are multiples of 10 / gcd(2, 10) = 5.
#[test]
fn sensitivity_reruns_keep_the_designs_step_and_a_delay_on_whole_steps() {
    let d = tmpdir("sens-substeps");
    let substeps_at = |extra: &str| -> Vec<(f64, u64)> {
        let cfg = d.join("s.toml");
        let text = super::common::small_with(&[
            "[verify.sensitivity]\nts = [0.001, 0.0001]\nts_min = 0.0001\nts_max = 0.002\nsamples = 0\n",
            extra,
        ]);
        std::fs::write(&cfg, text).unwrap();
        let out = d.join("v.json");
        let o = rled(&["verify", "--config", s(&cfg), "--out", s(&out)]);
        assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
        let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        let rows = r["designs"][0]["sensitivity"]["rows"]
            .as_array()
            .unwrap()
            .clone();
        rows.iter()
            .map(|x| (x["ts"].as_f64().unwrap(), x["substeps"].as_u64().unwrap()))
            .collect()
    };
    let h = 1e-3 / 10.0;
    for (ts, n) in substeps_at("") {
        assert!(
            ts / n as f64 <= h * (1.0 + 1e-12),
            "ts {ts}: {n} substeps, coarser than the design"
        );
        assert!(
            n == 1 || ts / (n - 1) as f64 > h,
            "ts {ts}: {n} substeps, more than needed"
        );
        if ts == 1e-3 {
            assert_eq!(n, 10);
        }
    }
    let with_delay = substeps_at("[simulation.measurement]\ndelay = 0.0002\n");
    assert!(with_delay.iter().any(|&(ts, _)| ts == 1e-4));
    for (ts, n) in with_delay {
        assert_eq!(
            n % 5,
            0,
            "ts {ts}: {n} substeps do not hold a delay of 2/10 of the period"
        );
        assert!(ts / n as f64 <= h * (1.0 + 1e-12), "ts {ts}: {n} substeps");
        assert!(
            n == 5 || ts / (n - 5) as f64 > h,
            "ts {ts}: {n} substeps, more than needed"
        );
    }
}

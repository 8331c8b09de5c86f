//! Issue 11, one test per class of bad input, through the binary: exit 2, one line on
//! stderr naming the field, no file written (the working directory is compared before
//! and after), never a panic. The class-2 refusals would run for hours if they were not
//! refused before the work; that they return at all is the evidence (nothing is timed).

use super::common::{repo, tmpdir};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh working directory for one case.
fn workdir(name: &str) -> PathBuf {
    tmpdir(&format!("hardening-{name}"))
}

fn listing(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p.clone());
            }
            out.insert(p);
        }
    }
    out
}

fn run_in(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rled"));
    c.args(args)
        .current_dir(dir)
        .env_remove("RAYON_NUM_THREADS");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the rled binary runs")
}

/// `args` run in `dir` exit 2 with one stderr line containing every `needles` entry, and
/// leave `dir` as it was.
fn refused_in(dir: &Path, args: &[&str], env: &[(&str, &str)], needles: &[&str]) {
    let before = listing(dir);
    let o = run_in(dir, args, env);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "rled {args:?}: {err}");
    assert!(!err.contains("panicked"), "rled {args:?} panicked: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "rled {args:?}: not one line: {err}"
    );
    assert!(err.starts_with("error: "), "rled {args:?}: {err}");
    for n in needles {
        assert!(
            err.contains(n),
            "rled {args:?}: {err:?} does not name {n:?}"
        );
    }
    for bad in ["Some(", "None", ".tmp-", "{ ", "\\n"] {
        assert!(
            !err.contains(bad),
            "rled {args:?}: debug text or temp name in {err:?}"
        );
    }
    assert_eq!(listing(dir), before, "rled {args:?} wrote files");
}

/// As [`refused_in`], in a fresh directory holding `files`.
fn refused(name: &str, files: &[(&str, &str)], args: &[&str], needles: &[&str]) {
    let d = workdir(name);
    for (f, text) in files {
        std::fs::write(d.join(f), text).unwrap();
    }
    refused_in(&d, args, &[], needles);
}

/// Class 1: inputs that must not crash the process (capacity overflow, division by zero,
/// failed allocations) are refused before anything is allocated.
#[test]
fn class1_former_crashes_are_refused() {
    refused(
        "tiny-ts",
        &[("s.toml", "[simulation]\nts = 1e-300\n")],
        &["simulate", "--config", "s.toml", "--out", "o"],
        &["simulation.ts = 1e-300"],
    );
    refused(
        "seg0",
        &[("s.toml", "[verify.search]\nsegments = [0, 4]\n")],
        &["verify", "--config", "s.toml", "--out", "v.json"],
        &["verify.search.segments[0] = 0"],
    );
    refused(
        "substeps",
        &[],
        &["simulate", "--substeps", "1000000000000", "--out", "o"],
        &["simulation.substeps = 1000000000000", "RK4 stages"],
    );
    refused(
        "horizon-out",
        &[],
        &["simulate", "--horizon", "1e15", "--out", "o"],
        &["simulation.horizon = 1e15"],
    );
    refused(
        "bounds-samples",
        &[],
        &["bounds", "--samples", "1000000000000", "--out", "b.json"],
        &["bounds.samples", "1.00e12"],
    );
    refused(
        "verify-samples",
        &[],
        &["verify", "--samples", "1000000000000", "--out", "v.json"],
        &["verify.samples", "1.00e12"],
    );
    refused(
        "violation-rate",
        &[],
        &["verify", "--violation-rate", "1e-12", "--out", "v.json"],
        &["verify.violation_rate"],
    );
}

/// Class 2: work that would run for hours (or grow memory without end) is refused before
/// it starts, naming the field and the estimate; `--force-large` lifts a limit.
#[test]
fn class2_runaway_work_is_refused_before_it_starts() {
    refused(
        "ts-1e-9",
        &[],
        &["simulate", "--ts", "1e-9"],
        &[
            "simulation.ts = 1e-9",
            "4.00e11 RK4 stages",
            "--force-large",
        ],
    );
    refused(
        "horizon",
        &[],
        &["simulate", "--horizon", "1e15"],
        &["simulation.horizon = 1e15"],
    );
    refused(
        "long",
        &[("s.toml", "[simulation]\nts = 1e-5\nhorizon = 1e4\n")],
        &["simulate", "--config", "s.toml", "--out", "o"],
        &["simulation.horizon = 10000", "RK4 stages"],
    );
    refused(
        "segments",
        &[("s.toml", "[verify.search]\nsegments = [1000000000]\n")],
        &["verify", "--config", "s.toml"],
        &["verify.search.segments", "unknowns"],
    );
    refused(
        "sens",
        &[("s.toml", "[verify.sensitivity]\nsamples = 1000000000000\n")],
        &["verify", "--config", "s.toml"],
        &["verify.sensitivity.samples"],
    );
    refused(
        "threads",
        &[],
        &["verify", "--threads", "100000"],
        &["--threads = 100000", "cores"],
    );
    // The limits are documented and lifted on request: 100 threads is more than 4 × the
    // cores of any CI runner here, and harmless for a small bounds run.
    let d = workdir("force");
    let many = (4 * std::thread::available_parallelism().map_or(1, |n| n.get()) + 1).to_string();
    refused_in(
        &d,
        &["bounds", "--samples", "500", "--threads", &many],
        &[],
        &["--threads"],
    );
    let o = run_in(
        &d,
        &[
            "bounds",
            "--samples",
            "500",
            "--threads",
            &many,
            "--force-large",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn urdf_case(name: &str, from: &str, to: &str, needles: &[&str]) {
    let text = std::fs::read_to_string(repo("examples/arm3.urdf")).unwrap();
    assert!(text.contains(from), "examples/arm3.urdf changed: {from}");
    let toml = std::fs::read_to_string(repo("examples/arm3.toml")).unwrap();
    refused(
        name,
        &[("arm3.urdf", &text.replace(from, to)), ("arm3.toml", &toml)],
        &["simulate", "--config", "arm3.toml"],
        needles,
    );
}

/// Class 3: input that must not be accepted silently (truncated, dropped, run twice).
#[test]
fn class3_wrong_input_is_no_longer_accepted_silently() {
    refused(
        "xi",
        &[("s.toml", "[gains]\nxi = [1, 2, 3, 4, 5, nan]\n")],
        &["simulate", "--config", "s.toml"],
        &["xi = [1, 2, 3, 4, 5, nan]", "exactly 5 entries"],
    );
    refused(
        "zeta",
        &[("s.toml", "[gains]\nzeta = [1, 2, 3, 4]\n")],
        &["simulate", "--config", "s.toml"],
        &["zeta", "exactly 3 entries"],
    );
    refused(
        "samples-and-rate",
        &[],
        &["verify", "--samples", "10", "--violation-rate", "0.1"],
        &["--samples", "--violation-rate"],
    );
    for (name, key) in [("levels", "energy_levels"), ("segs", "segments")] {
        refused(
            name,
            &[("s.toml", &format!("[verify.search]\n{key} = []\n"))],
            &["verify", "--config", "s.toml"],
            &[&format!("verify.search.{key}"), "search = false"],
        );
    }
    refused(
        "dup",
        &[],
        &["verify", "--gammas", "0.3,0.3"],
        &["verify.gammas[1] = 0.3", "twice"],
    );
    refused_in(
        &workdir("rayon"),
        &["verify", "--samples", "1"],
        &[("RAYON_NUM_THREADS", "abc")],
        &["RAYON_NUM_THREADS", "abc"],
    );
    // URDF links get the DH table's physical checks.
    let upper = r#"ixx="0.0004" ixy="0" ixz="0" iyy="0.0070" iyz="0" izz="0.0070""#;
    urdf_case(
        "negative",
        upper,
        r#"ixx="-0.0004" ixy="0" ixz="0" iyy="0.0070" iyz="0" izz="0.0070""#,
        &["link upper_arm <inertia>", "positive-definite"],
    );
    // A positive-definite inertia that no rigid body has (izz > ixx + iyy).
    urdf_case(
        "triangle",
        upper,
        r#"ixx="0.0004" ixy="0" ixz="0" iyy="0.0070" iyz="0" izz="0.0200""#,
        &[
            "link upper_arm <inertia>",
            "triangle inequality",
            "rigid_inertias",
        ],
    );
    urdf_case(
        "limits",
        r#"lower="-2.0" upper="2.0""#,
        r#"lower="2.0" upper="-2.0""#,
        &["joint shoulder <limit>", "lower <= upper"],
    );
    urdf_case(
        "self-parent",
        r#"<parent link="upper_arm"/>"#,
        r#"<parent link="forearm"/>"#,
        &["joint elbow", "itself"],
    );
    // The DH path refuses the same inertia with the same message.
    let dh = std::fs::read_to_string(repo("examples/arm3_dh.toml")).unwrap();
    let first = dh.find("inertia = [").expect("a DH inertia");
    let end = first + dh[first..].find(']').unwrap() + 1;
    let bad = format!(
        "{}inertia = [-0.0004, 0, 0, 0.007, 0, 0.007]{}",
        &dh[..first],
        &dh[end..]
    );
    refused(
        "dh-negative",
        &[("dh.toml", &bad)],
        &["simulate", "--config", "dh.toml"],
        &["arm.links[0].inertia", "positive-definite"],
    );
    let bad = format!(
        "{}inertia = [0.0004, 0, 0, 0.007, 0, 0.02]{}",
        &dh[..first],
        &dh[end..]
    );
    refused(
        "dh-triangle",
        &[("dh.toml", &bad)],
        &["simulate", "--config", "dh.toml"],
        &["arm.links[0].inertia", "triangle inequality"],
    );
}

/// A small verify scenario (seconds of work); `extra` is appended.
fn small(extra: &str) -> String {
    format!(
        "[simulation]\nhorizon = 2.5\n[verify]\nsamples = 4\ncontrollers = [\"rbl\"]\ngammas = [0.3]\n{extra}\n[verify.distribution]\nhorizon = 0.5\ntail = 0.1\n[verify.sensitivity]\nts = [1e-3]\nsamples = 0\nbisection_steps = 0\n"
    )
}

/// Class 4: results and messages say what happened.
#[test]
fn class4_results_and_messages_say_what_happened() {
    // A run that diverges in its first period has no steady state, and its spec line says why.
    let d = workdir("diverged");
    std::fs::write(
        d.join("s.toml"),
        "[simulation.divergence]\nmax_error = 1e-12\n",
    )
    .unwrap();
    let o = run_in(&d, &["simulate", "--config", "s.toml", "--json"], &[]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["outcome"], "diverged");
    assert!(v["steady_state"]["max_abs_e"].is_null(), "{v}");
    assert!(v["steady_state"]["rms_e"].is_null());
    assert!(
        v["steady_state"]["missing"]
            .as_str()
            .unwrap()
            .contains("diverged")
    );
    assert_eq!(v["spec_holds"], false);
    assert!(
        v["divergence_reason"]
            .as_str()
            .unwrap()
            .contains("simulation.divergence.max_error")
    );
    let o = run_in(&d, &["simulate", "--config", "s.toml"], &[]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("FAILS (the run diverged)"), "{text}");
    assert!(text.contains("steady state (t ≥ 5 s): none"), "{text}");

    // Magnitudes whose squares overflow are refused, not run into inf/NaN.
    refused(
        "amplitude",
        &[(
            "s.toml",
            "[trajectory]\nkind = \"sinusoid\"\namplitude = [1e300, 1]\nfrequency_hz = 0.4\n",
        )],
        &["simulate", "--config", "s.toml"],
        &["trajectory.amplitude[0] = 1e300"],
    );
    refused(
        "disturbance",
        &[(
            "s.toml",
            "[disturbance]\nkind = \"sinusoid\"\namplitude = [1e300, 1]\nfrequency_hz = [1, 1]\n",
        )],
        &["simulate", "--config", "s.toml"],
        &["disturbance.amplitude[0] = 1e300"],
    );
    refused(
        "empty-controller",
        &[],
        &["verify", "--controllers", "rbl,,ral"],
        &["--controllers", "empty entry"],
    );

    // Merge names the first differing key and both values; report names a shard plainly.
    let d = workdir("merge");
    std::fs::write(d.join("s.toml"), small("")).unwrap();
    for (k, seed) in [("1", "1"), ("2", "5")] {
        let shard = format!("{k}/2");
        let out = format!("s{k}.json");
        let o = run_in(
            &d,
            &[
                "verify", "--config", "s.toml", "--shard", &shard, "--seed", seed, "--out", &out,
            ],
            &[],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    refused_in(
        &d,
        &["merge", "s1.json", "s2.json", "--out", "m.json"],
        &[],
        &["scenario.verify.seed = 5", "scenario.verify.seed = 1"],
    );
    refused_in(
        &d,
        &["report", "s1.json", "--out", "page"],
        &[],
        &["shard = 1/2", "rled merge"],
    );
    // An edited report is named as the report names the value.
    let o = run_in(
        &d,
        &["verify", "--config", "s.toml", "--out", "full.json"],
        &[],
    );
    assert!(o.status.code().is_some_and(|c| c <= 1));
    let mut r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("full.json")).unwrap()).unwrap();
    r["designs"][0]["gamma"] = serde_json::json!(-1.0);
    std::fs::write(d.join("edited.json"), r.to_string()).unwrap();
    refused_in(
        &d,
        &["report", "edited.json", "--out", "page"],
        &[],
        &["designs[0].gamma = -1"],
    );
}

/// Class 5: output paths are checked before the work, and a failure writes nothing.
#[test]
fn class5_output_paths_are_checked_before_the_work() {
    let d = workdir("outputs");
    std::fs::create_dir(d.join("DIR")).unwrap();
    std::fs::write(d.join("FILE"), "x").unwrap();
    for (args, needles) in [
        (
            &["verify", "--out", "v.json", "--junit", "DIR"][..],
            &["--junit DIR", "is a directory"][..],
        ),
        (
            &["verify", "--out", "v.json", "--witness-dir", "FILE"],
            &["--witness-dir FILE", "not a directory"],
        ),
        (
            &["verify", "--out", "missing/v.json"],
            &["--out missing/v.json", "does not exist"],
        ),
        (
            &["verify", "--out", "v.json", "--junit", "v.json"],
            &["--junit v.json", "same path as --out"],
        ),
        (&["simulate", "--out", "FILE"], &["--out FILE"]),
        (
            &["bounds", "--out", "DIR"],
            &["--out DIR", "is a directory"],
        ),
        (
            &["reproduce", "--quick", "--out", "FILE"],
            &["--out FILE", "not a directory"],
        ),
        (
            &["report", "nothing.json", "--out", "FILE"],
            &["--out FILE", "not a directory"],
        ),
    ] {
        refused_in(&d, args, &[], needles);
    }
}

/// Class 6: the README's promises match the CLI: which commands take --json, and init
/// --force is documented.
#[test]
fn class6_readme_matches_the_cli() {
    let readme = std::fs::read_to_string(repo("README.md"))
        .unwrap()
        .replace('\n', " ");
    assert!(
        readme.contains("init --force"),
        "README documents init --force"
    );
    for (cmd, json) in [
        ("init", false),
        ("simulate", true),
        ("bounds", true),
        ("verify", true),
        ("merge", true),
        ("report", false),
        ("reproduce", false),
    ] {
        let o = run_in(Path::new("."), &[cmd, "--help"], &[]);
        let help = String::from_utf8_lossy(&o.stdout);
        assert_eq!(help.contains("--json"), json, "rled {cmd} --help");
    }
    assert!(
        readme.contains("`--json` is accepted by `simulate`, `bounds`, `verify` and `merge`"),
        "README says which commands take --json"
    );
    assert!(!readme.contains("every command accepts `--json`"));
}

/// `search = false` turns the search off explicitly; a non-terminal stderr gets plain
/// progress lines.
#[test]
fn search_off_and_plain_progress() {
    let d = workdir("search-off");
    std::fs::write(d.join("s.toml"), small("search = false")).unwrap();
    let o = run_in(&d, &["verify", "--config", "s.toml", "--json"], &[]);
    assert!(o.status.code().is_some_and(|c| c <= 1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["designs"][0]["search"].is_null());
    assert_eq!(v["designs"][0]["verdict"]["search_evaluations"], 0);
    // Progress: an interval of 0 s prints a line per step (stderr is a pipe here).
    let o = run_in(
        &d,
        &["verify", "--config", "s.toml"],
        &[("RLED_PROGRESS_SECONDS", "0")],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("rled verify: monte carlo 4/4 (100%)"), "{err}");
}

/// Inputs found while hardening, beyond the issue's list.
#[test]
fn further_inputs_found_while_hardening() {
    refused(
        "sens-ts",
        &[("s.toml", "[verify.sensitivity]\nts = [1e-300]\n")],
        &["verify", "--config", "s.toml"],
        &["verify.sensitivity.ts[0] = 1e-300", "RK4 stages"],
    );
    refused(
        "sens-ts-min",
        &[("s.toml", "[verify.sensitivity]\nts_min = 1e-300\n")],
        &["verify", "--config", "s.toml"],
        &["verify.sensitivity.ts_min = 1e-300"],
    );
    refused(
        "dist-horizon",
        &[("s.toml", "[verify.distribution]\nhorizon = 1e15\n")],
        &["verify", "--config", "s.toml"],
        &["verify.distribution.horizon"],
    );
    refused(
        "starts",
        &[("s.toml", "[verify.search]\nstarts = 1000000000000\n")],
        &["verify", "--config", "s.toml"],
        &["search runs per design"],
    );
    refused(
        "energy",
        &[("s.toml", "[verify.distribution]\nenergy_max = 1e300\n")],
        &["verify", "--config", "s.toml"],
        &["verify.distribution.energy_max = 1e300"],
    );
    // An existing non-regular file (here a FIFO; `/dev/null` alike) is not replaced.
    let d = workdir("fifo");
    let made = Command::new("mkfifo")
        .arg(d.join("pipe"))
        .status()
        .is_ok_and(|s| s.success());
    if made {
        refused_in(
            &d,
            &["bounds", "--samples", "500", "--out", "pipe"],
            &[],
            &["--out pipe", "not a regular file"],
        );
    }
}

/// A γ so small that the laws' 1/γ² gains overflow is refused, not run into NaN.
#[test]
fn tiny_gamma_is_refused() {
    refused(
        "gamma",
        &[],
        &["simulate", "--gamma", "1e-300"],
        &["gains.gamma = 1e-300"],
    );
    refused(
        "gammas",
        &[],
        &["verify", "--gammas", "0.3,1e-300"],
        &["verify.gammas[1] = 1e-300"],
    );
}

/// The deployed loop's keys (issue 29): negative counts, a delay beyond one period, not a
/// whole number of RK4 steps or NaN, a tolerance of 100 % or more, negative friction.
#[test]
fn deployed_loop_inputs_are_refused() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "counts",
            "[simulation.measurement]\nencoder_counts = [4096, -1]\n",
            &["simulation.measurement.encoder_counts[1] = -1", ">= 0"],
        ),
        (
            "delay-long",
            "[simulation.measurement]\ndelay = 0.002\n",
            &["simulation.measurement.delay = 0.002", "ts = 0.001"],
        ),
        (
            "delay-nan",
            "[simulation.measurement]\ndelay = nan\n",
            &["simulation.measurement.delay = NaN"],
        ),
        (
            "delay-grid",
            "[simulation.measurement]\ndelay = 0.00025\n",
            &["simulation.measurement.delay = 0.00025", "RK4 steps"],
        ),
        (
            "noise",
            "[simulation.measurement]\ncurrent_noise = [0.01, -0.01]\n",
            &["simulation.measurement.current_noise[1] = -0.01"],
        ),
        (
            "tolerance",
            "[verify.distribution.motors]\nresistance = 1.0\n",
            &["verify.distribution.motors.resistance = 1", "< 1"],
        ),
        (
            "coulomb",
            "[plant]\ncoulomb = [0.1, -0.2]\n",
            &["plant.coulomb[1] = -0.2"],
        ),
        (
            "coulomb-max",
            "[verify.distribution]\ncoulomb_max = [0.1]\n",
            &["verify.distribution.coulomb_max", "2"],
        ),
        (
            "plant-motors",
            "[plant.motors]\nresistance = [0.0, 8.9]\n",
            &["plant.motors.resistance[0] = 0"],
        ),
        (
            "margin-deviation",
            "[verify.margins]\nenabled = true\ndeviation_max = 1.0\n",
            &["verify.margins.deviation_max = 1", "(0, 1)"],
        ),
        (
            "margin-counts",
            "[verify.margins]\nencoder_counts_min = 1000\n",
            &["verify.margins.encoder_counts_min = 1000", "power of two"],
        ),
        (
            "margin-order",
            "[verify.margins]\nencoder_counts_min = 4096\nencoder_counts_max = 1024\n",
            &[
                "verify.margins.encoder_counts_max = 1024",
                "> encoder_counts_min",
            ],
        ),
    ];
    for (name, toml, needles) in cases {
        // `simulate` reads no `[verify]` settings.
        if !toml.contains("[verify") {
            refused(
                &format!("deployed-{name}"),
                &[("s.toml", toml)],
                &["simulate", "--config", "s.toml", "--out", "o"],
                needles,
            );
        }
        refused(
            &format!("deployed-verify-{name}"),
            &[("s.toml", toml)],
            &["verify", "--config", "s.toml", "--out", "v.json"],
            needles,
        );
    }
}

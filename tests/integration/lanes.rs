//! `rled verify` gives the same report bytes whatever the SIMD lane width (`--lanes`) and
//! the instruction set dispatched (`RLED_SIMD=baseline` caps it at the build's baseline):
//! the Monte-Carlo samples, and the search's generations, the validation and the
//! sensitivity re-runs, which `--lanes` batches too.

use super::common::{rled_with, small_with, tmpdir};
use std::path::PathBuf;
use std::process::Output;

fn rled(args: &[&str], simd: Option<&str>) -> Output {
    rled_env(args, simd, &[])
}

fn rled_env(args: &[&str], simd: Option<&str>, env: &[(&str, &str)]) -> Output {
    let mut all: Vec<(&str, &str)> = simd.map(|s| ("RLED_SIMD", s)).into_iter().collect();
    all.extend_from_slice(env);
    rled_with(args, &all)
}

/// glibc chooses its `exp`, `log`, `sin` and `cos` by CPU at load time, and its FMA
/// versions round some results differently (about 7 in 10 000 arguments here): this makes
/// it use the versions of a CPU without AVX2 and FMA (ignored elsewhere). No result may
/// depend on it, so the project computes every result with its own `sin_cos` and the
/// `libm` crate.
const GLIBC_WITHOUT_FMA: (&str, &str) = ("GLIBC_TUNABLES", "glibc.cpu.hwcaps=-AVX2,-FMA");

/// [`super::common::SMALL`] for three designs, 13 samples (not a multiple of a width),
/// every row kept, the default disturbance energy; a search of two refinements with
/// generations of 6 (a full and a partial batch at 4 and 8 lanes), sensitivity with 5
/// re-runs per ts.
const LANES: &str = r#"
[verify]
controllers = ["rb", "rbl", "ral"]
gammas = [0.3]
samples = 13
rows = "all"
dissipation = false

[verify.distribution]
energy_max = 20.0

[verify.search]
evaluations_per_stage = 6
population = 6

[verify.sensitivity]
samples = 5
"#;

#[test]
fn reports_do_not_depend_on_lanes_or_dispatch() {
    let d = tmpdir("widths");
    let cfg = d.join("small.toml");
    std::fs::write(&cfg, small_with(&[LANES])).unwrap();
    let run = |name: &str, lanes: Option<&str>, simd: Option<&str>, env: &[(&str, &str)]| {
        let out = d.join(format!("{name}.json"));
        let mut args = vec![
            "verify",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(l) = lanes {
            args.extend(["--lanes", l]);
        }
        let o = rled_env(&args, simd, env);
        assert!(
            o.status.code().is_some_and(|c| c <= 1),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::read(&out).unwrap()
    };
    let one = run("lanes1", Some("1"), None, &[]);
    let no_fma = [GLIBC_WITHOUT_FMA];
    for (name, lanes, simd, env) in [
        ("lanes4", Some("4"), None, &[][..]),
        ("lanes8", Some("8"), None, &[]),
        ("lanes32", Some("32"), None, &[]),
        ("default", None, None, &[]),
        ("baseline2", Some("2"), Some("baseline"), &[]),
        ("baseline8", Some("8"), Some("baseline"), &[]),
        (
            "baseline4-glibc-without-fma",
            Some("4"),
            Some("baseline"),
            &no_fma,
        ),
    ] {
        assert!(
            one == run(name, lanes, simd, env),
            "{name} differs from --lanes 1"
        );
    }
}

/// The deployed loop (current noise, encoders, a filtered backward difference, a partial
/// delay, the voltage limit, motor tolerances and drawn Coulomb friction) with its margins
/// writes the same bytes at every lane width and instruction set, and at 1 and 2 threads:
/// each sample's noise is its own, whatever batch it runs in.
#[test]
fn the_deployed_loop_does_not_depend_on_lanes_dispatch_or_threads() {
    let d = tmpdir("deployed-widths");
    let cfg = d.join("deployed.toml");
    let deployed = "[simulation.measurement]\nencoder_counts = [4096, 8192]\n\
        velocity = { kind = \"backward-difference\", cutoff_hz = 200.0 }\n\
        current_resolution = [0.01, 0.01]\ncurrent_noise = [0.002, 0.001]\nnoise_seed = 7\n\
        voltage_limit = [48.0, 48.0]\ndelay = 0.0004\n\
        [verify]\ncontrollers = [\"rbl\", \"ral\"]\n\
        [verify.distribution]\ncoulomb_max = [0.05, 0.02]\n\
        [verify.distribution.motors]\nresistance = 0.2\ntorque_constant = 0.05\n\
        [verify.margins]\nenabled = true\nbisection_steps = 2\nencoder_counts_min = 1024\nencoder_counts_max = 16384\n";
    std::fs::write(&cfg, small_with(&[LANES, deployed])).unwrap();
    let run = |name: &str, lanes: &str, simd: Option<&str>, threads: &str| {
        let out = d.join(format!("{name}.json"));
        let args = [
            "verify",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--lanes",
            lanes,
            "--threads",
            threads,
        ];
        let o = rled(&args, simd);
        assert!(
            o.status.code().is_some_and(|c| c <= 1),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::read(&out).unwrap()
    };
    let one = run("lanes1", "1", None, "1");
    let r: serde_json::Value = serde_json::from_slice(&one).unwrap();
    assert!(r["designs"][0]["margins"]["axes"].is_array(), "margins ran");
    for (name, lanes, simd, threads) in [
        ("lanes4", "4", None, "2"),
        ("lanes16", "16", None, "1"),
        ("lanes32", "32", None, "2"),
        ("baseline8", "8", Some("baseline"), "2"),
    ] {
        assert!(
            one == run(name, lanes, simd, threads),
            "{name} differs from --lanes 1"
        );
    }
}

/// One run of the built-in scenario and of the 6-joint URDF arm (whose link frames come
/// from roll-pitch-yaw angles) writes the same bytes, the trace too, whichever versions
/// of its functions glibc picked.
#[test]
fn a_run_does_not_depend_on_glibc_s_choice_of_functions() {
    let d = tmpdir("glibc");
    let arm6 = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/arm6.toml");
    for (scenario, config) in [("paper", None), ("arm6", Some(arm6))] {
        let run = |name: &str, env: &[(&str, &str)]| {
            let out = d.join(format!("{scenario}-{name}"));
            let mut args = vec!["simulate", "--out", out.to_str().unwrap()];
            args.extend(config.map(|c| ["--config", c]).iter().flatten());
            let o = rled_env(&args, None, env);
            assert!(
                o.status.success(),
                "{name}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            (
                std::fs::read(out.join("summary.json")).unwrap(),
                std::fs::read(out.join("trace.csv")).unwrap(),
            )
        };
        assert!(
            run("default", &[]) == run("without-fma", &[GLIBC_WITHOUT_FMA]),
            "{scenario}"
        );
    }
}

#[test]
fn lanes_must_be_a_width() {
    for bad in ["3", "0", "64", "x"] {
        let o = rled(&["verify", "--lanes", bad], None);
        assert_eq!(o.status.code(), Some(2));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains("--lanes") && e.contains("1, 2, 4, 8, 16 or 32"),
            "{e}"
        );
    }
}

/// The same for a chain (`examples/arm6.toml`, whose batches run 8 lanes with the forward
/// dynamics dispatched by themselves): 9 samples of 0.5 s at 1 kHz (a full group and a
/// padded one), a small search and sensitivity pass.
#[test]
fn chain_reports_do_not_depend_on_lanes_or_dispatch() {
    let d = tmpdir("chain");
    let examples = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples");
    std::fs::copy(examples.join("arm6.urdf"), d.join("arm6.urdf")).unwrap();
    let base = std::fs::read_to_string(examples.join("arm6.toml")).unwrap();
    let head = &base[..base
        .find("[simulation]")
        .expect("arm6.toml has [simulation]")];
    let cfg = d.join("arm6.toml");
    std::fs::write(
        &cfg,
        format!(
            "{head}{}",
            small_with(&[
                LANES,
                "[simulation]\nhorizon = 0.5\nts = 0.001\n\
                 [verify]\ncontrollers = [\"rbl\"]\nsamples = 9\n\
                 [verify.distribution]\nhorizon = 0.4\ntail = 0.1\n\
                 [verify.sensitivity]\nsamples = 3\n",
            ])
        ),
    )
    .unwrap();
    let run = |name: &str, lanes: &str, simd: Option<&str>| {
        let out = d.join(format!("{name}.json"));
        let args = [
            "verify",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--lanes",
            lanes,
        ];
        let o = rled(&args, simd);
        assert!(
            o.status.code().is_some_and(|c| c <= 1),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::read(&out).unwrap()
    };
    let one = run("lanes1", "1", None);
    for (name, lanes, simd) in [
        ("lanes8", "8", None),
        ("lanes32", "32", None),
        ("avx2", "8", Some("avx2")),
        ("baseline", "8", Some("baseline")),
    ] {
        assert!(
            one == run(name, lanes, simd),
            "{name} differs from --lanes 1"
        );
    }
}

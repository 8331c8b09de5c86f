//! The example arms (vertical two-link, the paper's arm as URDF, 3- and 6-joint URDF
//! chains) through `simulate`, `bounds` and `verify`; malformed URDF is bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rled(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rled"))
        .args(args)
        .output()
        .expect("the rled binary runs")
}

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rled-arms-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An example scenario with short runs appended (a 2.5 s horizon at 1 ms, tiny verify
/// budgets), written next to a copy of its URDF so relative paths still resolve.
fn quick(example: &str) -> PathBuf {
    let d = tmpdir(example.trim_end_matches(".toml"));
    let text = std::fs::read_to_string(examples().join(example)).unwrap();
    for urdf in ["arm3.urdf", "arm6.urdf", "paper_arm.urdf"] {
        std::fs::copy(examples().join(urdf), d.join(urdf)).unwrap();
    }
    let mut t: String = text
        .lines()
        .filter(|l| !l.starts_with("ts = ") && !l.starts_with("[simulation]"))
        .map(|l| format!("{l}\n"))
        .collect();
    t.push_str(
        "\n[simulation]\nts = 0.001\nsubsteps = 4\nhorizon = 2.5\n\
         [bounds]\nsamples = 2000\nvalidation_samples = 2000\nlambda_samples = 2000\n\
         [verify]\ncontrollers = [\"rbl\"]\ngammas = [1.0]\nsamples = 4\n\
         [verify.distribution]\nhorizon = 2.5\ntail = 0.5\n\
         [verify.search]\nenergy_levels = [1.0]\nsegments = [4]\nevaluations_per_stage = 4\npopulation = 4\nstarts = 1\n\
         [verify.sensitivity]\nts = [0.001]\nbisection_steps = 1\nprobes = 1\n",
    );
    let p = d.join(example);
    std::fs::write(&p, t).unwrap();
    p
}

fn json(args: &[&str]) -> serde_json::Value {
    let o = rled(args);
    assert!(
        o.status.success(),
        "rled {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn through_the_pipeline(example: &str, joints: usize) {
    let p = quick(example);
    let ps = p.to_str().unwrap();
    for c in ["rb", "rbl", "ral"] {
        let v = json(&["simulate", "--config", ps, "--controller", c, "--json"]);
        assert!(
            v["outcome"] == "completed" || v["outcome"] == "diverged",
            "{example} {c}"
        );
        assert_eq!(v["peak_voltage"].as_array().unwrap().len(), joints);
    }
    let b = json(&["bounds", "--config", ps, "--json"]);
    assert!(b.is_object(), "{example}: bounds JSON");
    let report = p.with_extension("verify.json");
    let o = rled(&[
        "verify",
        "--config",
        ps,
        "--json",
        "--out",
        report.to_str().unwrap(),
    ]);
    let code = o.status.code();
    assert!(
        code == Some(0) || code == Some(1),
        "{example}: verify exit {code:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let designs = r["designs"].as_array().expect("designs");
    assert!(!designs.is_empty(), "{example}: no designs");
    for d in designs {
        let st = &d["verdict"]["status"];
        assert!(
            st == "falsified" || st == "not-falsified",
            "{example}: verdict {st}"
        );
    }
}

#[test]
fn vertical_arm() {
    through_the_pipeline("vertical.toml", 2);
}

#[test]
fn arm3() {
    through_the_pipeline("arm3.toml", 3);
}

#[test]
fn arm6() {
    through_the_pipeline("arm6.toml", 6);
}

/// The paper's arm as URDF gives the same closed loop as the built-in closed form, to
/// rounding (the URDF is built to have exactly a(250 g); the nominal a(0 g) is not a URDF
/// arm, so the controller here knows the plant: nominal_payload = payload_max).
#[test]
fn paper_arm_as_urdf_matches_closed_form() {
    let d = tmpdir("paper-urdf");
    std::fs::copy(examples().join("paper_arm.urdf"), d.join("paper_arm.urdf")).unwrap();
    let urdf = d.join("urdf.toml");
    std::fs::write(
        &urdf,
        "[arm]\nmodel = \"urdf\"\nurdf = \"paper_arm.urdf\"\npayload_max = 0.25\npayload = 0.0\n\
         [controller]\nnominal_payload = 0.0\n[gains]\nadaptation = []\nparam_min = []\nparam_max = []\n[simulation]\nhorizon = 2.5\n",
    )
    .unwrap();
    let closed = d.join("closed.toml");
    std::fs::write(
        &closed,
        "[arm]\nmodel = \"two-link-horizontal\"\nparams_empty = [0.2285, 0.0275, 0.0311, 0.0471, 0.0189]\n\
         params_loaded = [0.2285, 0.0275, 0.0311, 0.0471, 0.0189]\npayload_max = 0.25\npayload = 0.0\n[simulation]\nhorizon = 2.5\n",
    )
    .unwrap();
    let a = json(&["simulate", "--config", urdf.to_str().unwrap(), "--json"]);
    let b = json(&["simulate", "--config", closed.to_str().unwrap(), "--json"]);
    let (za, zb) = (
        a["l2"]["z_norm"].as_f64().unwrap(),
        b["l2"]["z_norm"].as_f64().unwrap(),
    );
    assert!((za - zb).abs() < 1e-9 * zb, "URDF {za} vs closed form {zb}");
}

fn bad_urdf(name: &str, urdf: &str, needle: &str) {
    let d = tmpdir(name);
    std::fs::write(d.join("bad.urdf"), urdf).unwrap();
    let p = d.join("s.toml");
    std::fs::write(&p, "[arm]\nmodel = \"urdf\"\nurdf = \"bad.urdf\"\n").unwrap();
    for cmd in ["simulate", "bounds", "verify"] {
        let o = rled(&[cmd, "--config", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd} {name}: {err}");
        assert!(
            err.contains(needle),
            "{cmd} {name}: {err:?} should name {needle:?}"
        );
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    }
}

const LINK: &str = r#"<inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

fn joint(name: &str, ty: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{ty}"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
    )
}

#[test]
fn malformed_urdf_is_bad_input() {
    bad_urdf(
        "prismatic",
        &format!(
            r#"<robot name="r"><link name="base"/><link name="a">{LINK}</link>{}</robot>"#,
            joint("slide", "prismatic", "base", "a")
        ),
        "joint slide",
    );
    bad_urdf(
        "floating",
        &format!(
            r#"<robot name="r"><link name="base"/><link name="a">{LINK}</link>{}</robot>"#,
            joint("free", "floating", "base", "a")
        ),
        "joint free",
    );
    bad_urdf(
        "inertial",
        &format!(
            r#"<robot name="r"><link name="base"/><link name="a"/>{}</robot>"#,
            joint("j", "revolute", "base", "a")
        ),
        "link a",
    );
    bad_urdf(
        "loop",
        &format!(
            r#"<robot name="r"><link name="base"/><link name="a">{LINK}</link><link name="b">{LINK}</link>{}{}{}</robot>"#,
            joint("j1", "revolute", "base", "a"),
            joint("j2", "revolute", "a", "b"),
            joint("j3", "revolute", "base", "b")
        ),
        "link b",
    );
    bad_urdf("xml", "<robot name=\"r\"><link", "bad.urdf");
}

/// examples/vertical.toml's parameter lists are TwoLinkPhysical::params of the physical
/// values its header states.
#[test]
fn vertical_example_parameters_follow_from_its_physics() {
    let s = rled::Scenario::from_file(&examples().join("vertical.toml")).unwrap();
    let phys = rled_synth::TwoLinkPhysical {
        mass: [1.897, 0.253],
        length: [0.32, 0.23],
        com: [0.16, 0.115],
        inertia: [0.0162, 0.0011],
        friction: [0.0215, 0.0024],
        g: 9.81,
    };
    for (list, m) in [(&s.arm.params_empty, 0.0), (&s.arm.params_loaded, 0.25)] {
        let want = phys.params(m);
        let got = list.as_ref().unwrap();
        for i in 0..7 {
            assert!(
                (got[i] - want[i]).abs() < 1e-12,
                "parameter {i} at {m} kg: {} vs {}",
                got[i],
                want[i]
            );
        }
    }
}

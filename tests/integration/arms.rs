//! The example arms (vertical two-link, the paper's arm as URDF and as DH tables, 3- and
//! 6-joint URDF chains and their DH tables) through `simulate`, `bounds`, `verify` and
//! `report`; malformed URDF and DH tables are bad input.

use super::common::{rled, tmpdir};
use std::path::{Path, PathBuf};

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples")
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

/// Runs `simulate` (three controllers), `bounds` and `verify` on the quick version of an
/// example; returns the verify report's path.
fn through_the_pipeline(example: &str, joints: usize) -> PathBuf {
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
    report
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
        "[arm]\nmodel = \"urdf\"\nurdf = \"paper_arm.urdf\"\nrigid_inertias = false\npayload_max = 0.25\npayload = 0.0\n\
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

/// A DH arm through the whole pipeline, `rled report` included (it rebuilds the arm from the
/// table stored in the report), timed.
#[test]
fn arm3_dh() {
    let t = std::time::Instant::now();
    let report = through_the_pipeline("arm3_dh.toml", 3);
    let pipeline = t.elapsed().as_secs_f64();
    let out = report.with_extension("html.d");
    let t = std::time::Instant::now();
    let o = rled(&[
        "report",
        report.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("index.html").is_file());
    eprintln!(
        "arm3_dh: simulate x3 + bounds + verify {pipeline:.1} s, report {:.1} s",
        t.elapsed().as_secs_f64()
    );
}

/// Deterministic configurations spread over (−π, π]ᴺ.
fn configurations<const N: usize>(count: usize) -> Vec<rled_synth::Vector<N>> {
    (0..count)
        .map(|k| {
            rled_synth::Vector::<N>::from_fn(|i, _| {
                3.1 * (1.7 * (k * (i + 3)) as f64 + 0.4 * i as f64).sin()
            })
        })
        .collect()
}

/// The same arm from its URDF scenario and from its DH scenario: M, G and friction agree
/// at a(0), a(payload_max / 2) and a(payload_max), so the table, the payload point
/// (`payload_com` in the convention's last frame) and `arm.friction` are handled alike.
fn same_arm<const N: usize, const P: usize>(urdf: &str, dh: &str) {
    use rled_synth::Arm;
    let u = rled::Scenario::from_file(&examples().join(urdf)).unwrap();
    let d = rled::Scenario::from_file(&examples().join(dh)).unwrap();
    u.validate().unwrap();
    d.validate().unwrap();
    let (cu, cd) = (u.chain::<N, P>().unwrap(), d.chain::<N, P>().unwrap());
    assert_eq!(u.arm.payload_max, d.arm.payload_max);
    for m in [0.0, 0.5 * u.arm.payload_max, u.arm.payload_max] {
        let (pu, pd) = (u.params_at::<P>(m), d.params_at::<P>(m));
        let qd = rled_synth::Vector::<N>::from_fn(|i, _| 0.3 * i as f64 - 0.5);
        assert!((cu.friction(&pu, &qd) - cd.friction(&pd, &qd)).amax() < 1e-15);
        for q in configurations::<N>(100) {
            let (mu, md) = (cu.mass_matrix(&pu, &q), cd.mass_matrix(&pd, &q));
            assert!(
                (mu - md).amax() < 1e-12 * (1.0 + mu.amax()),
                "{dh} at {m} kg, q = {q}: M {md} vs {mu}"
            );
            let (gu, gd) = (cu.gravity_torque(&pu, &q), cd.gravity_torque(&pd, &q));
            assert!(
                (gu - gd).amax() < 1e-12 * (1.0 + gu.amax()),
                "{dh} at {m} kg, q = {q}: G {gd} vs {gu}"
            );
        }
    }
}

#[test]
fn arm3_dh_example_is_arm3() {
    same_arm::<3, 33>("arm3.toml", "arm3_dh.toml");
    // And the closed loops agree (RBL's nominal model is the same physics).
    let a = json(&[
        "simulate",
        "--config",
        examples().join("arm3.toml").to_str().unwrap(),
        "--horizon",
        "2.5",
        "--json",
    ]);
    let b = json(&[
        "simulate",
        "--config",
        examples().join("arm3_dh.toml").to_str().unwrap(),
        "--horizon",
        "2.5",
        "--json",
    ]);
    let (za, zb) = (
        a["l2"]["z_norm"].as_f64().unwrap(),
        b["l2"]["z_norm"].as_f64().unwrap(),
    );
    assert!((za - zb).abs() < 1e-9 * za, "URDF {za} vs DH {zb}");
}

/// examples/arm6_dh.toml (standard DH, the flange as frame 6) is examples/arm6.toml.
#[test]
fn arm6_dh_example_is_arm6() {
    same_arm::<6, 66>("arm6.toml", "arm6_dh.toml");
}

/// The paper's arm with a(250 g) as a DH table in either convention gives the closed
/// form's closed loop (as `paper_arm_as_urdf_matches_closed_form`; the model terms are
/// compared to 1e-12 in `rled_synth::dh`'s tests).
#[test]
fn paper_arm_as_dh_matches_closed_form() {
    let d = tmpdir("paper-dh");
    let links = |conv: &str| match conv {
        // Frame i at the far end of link i: centres of mass measured back from it.
        "standard" => [
            (0.32, -0.16, 1.897, 0.1301768),
            (0.23, -0.03, 0.4859375, 0.0080625),
        ],
        _ => [
            (0.0, 0.16, 1.897, 0.1301768),
            (0.32, 0.2, 0.4859375, 0.0080625),
        ],
    };
    let closed = d.join("closed.toml");
    std::fs::write(
        &closed,
        "[arm]\nmodel = \"two-link-horizontal\"\nparams_empty = [0.2285, 0.0275, 0.0311, 0.0471, 0.0189]\n\
         params_loaded = [0.2285, 0.0275, 0.0311, 0.0471, 0.0189]\npayload_max = 0.25\npayload = 0.0\n[simulation]\nhorizon = 2.5\n",
    )
    .unwrap();
    let b = json(&["simulate", "--config", closed.to_str().unwrap(), "--json"]);
    let zb = b["l2"]["z_norm"].as_f64().unwrap();
    for conv in ["standard", "modified"] {
        let mut t = format!(
            "[arm]\nmodel = \"dh\"\nconvention = \"{conv}\"\nrigid_inertias = false\npayload_max = 0.25\npayload = 0.0\nfriction = [0.0471, 0.0189]\n"
        );
        for (a, c, m, izz) in links(conv) {
            t.push_str(&format!(
                "[[arm.links]]\na = {a}\nalpha = 0.0\nd = 0.0\nmass = {m}\ncom = [{c}, 0.0, 0.0]\ninertia = [0.001, 0.0, 0.0, 0.02, 0.0, {izz}]\n"
            ));
        }
        t.push_str(
            "[controller]\nnominal_payload = 0.0\n[gains]\nadaptation = []\nparam_min = []\nparam_max = []\n[simulation]\nhorizon = 2.5\n",
        );
        let p = d.join(format!("{conv}.toml"));
        std::fs::write(&p, t).unwrap();
        let a = json(&["simulate", "--config", p.to_str().unwrap(), "--json"]);
        let za = a["l2"]["z_norm"].as_f64().unwrap();
        assert!(
            (za - zb).abs() < 1e-9 * zb,
            "{conv} DH {za} vs closed form {zb}"
        );
    }
}

/// A DH scenario survives the trips a report and a witness file make: JSON (reports,
/// `rled merge`, `rled report`) and TOML (witness files) give back the same table.
#[test]
fn dh_scenario_round_trips() {
    let s = rled::Scenario::from_file(&examples().join("arm6_dh.toml")).unwrap();
    let back = rled::Scenario::from_json(serde_json::to_value(&s).unwrap()).unwrap();
    assert_eq!(back, s);
    let text = toml::to_string(&s).unwrap();
    let again = rled::Scenario::from_toml(&text).unwrap();
    assert_eq!(again.arm.links, s.arm.links);
    assert_eq!(again.arm.convention, s.arm.convention);
}

/// Bad DH tables: exit 2 from simulate, bounds and verify, one line naming the field and
/// the value, nothing written.
#[test]
fn bad_dh_is_bad_input() {
    let good = std::fs::read_to_string(examples().join("arm3_dh.toml")).unwrap();
    let extra_link = "[[arm.links]]\na = 0.1\nalpha = 0.0\nd = 0.0\nmass = 0.1\ncom = [0.0, 0.0, 0.0]\ninertia = [0.001, 0.0, 0.0, 0.001, 0.0, 0.001]\n";
    let arm_end = good.find("[motors]").unwrap();
    let eight = format!(
        "{}{}{}",
        &good[..arm_end],
        extra_link.repeat(5),
        &good[arm_end..]
    );
    let no_links = {
        let first = good.find("[[arm.links]]").unwrap();
        format!("{}{}", &good[..first], &good[arm_end..])
    };
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "mass",
            good.replacen("mass = 0.9", "mass = -0.9", 1),
            "arm.links[1].mass = -0.9",
        ),
        (
            "nan",
            good.replacen("\nd = 0.2\n", "\nd = nan\n", 1),
            "arm.links[0].d = NaN",
        ),
        (
            "inf",
            good.replacen("com = [0.15, 0.0, 0.0]", "com = [0.15, inf, 0.0]", 1),
            "arm.links[1].com",
        ),
        (
            "inertia",
            good.replacen(
                "inertia = [0.0004, 0.0, 0.0, 0.0070, 0.0, 0.0070]",
                "inertia = [0.0004, 0.0, 0.0, 0.0070, 0.0, -0.0070]",
                1,
            ),
            "arm.links[1].inertia = [0.0004, 0, 0, 0.007, 0, -0.007]: must be positive-definite",
        ),
        (
            "inertia-len",
            good.replacen(
                "inertia = [0.0004, 0.0, 0.0, 0.0070, 0.0, 0.0070]",
                "inertia = [0.0004, 0.0070, 0.0070]",
                1,
            ),
            "arm.links[1].inertia = <3 entries>",
        ),
        (
            "convention",
            good.replacen("convention = \"modified\"", "convention = \"craig\"", 1),
            "`convention = \"craig\"`: unknown variant `craig`",
        ),
        (
            "no-convention",
            good.replacen("convention = \"modified\"\n", "", 1),
            "arm.convention = <missing>",
        ),
        ("eight", eight, "arm.links = <8 links>"),
        ("none", no_links, "arm.links = <0 links>"),
        (
            "limits",
            good.replacen("limits = [-2.0, 2.0]", "limits = [2.0, -2.0]", 1),
            "arm.links[1].limits = [2, -2]",
        ),
        (
            "urdf",
            good.replacen("model = \"dh\"", "model = \"dh\"\nurdf = \"arm3.urdf\"", 1),
            "arm.urdf = <given>",
        ),
    ];
    for (name, text, needle) in cases {
        let d = tmpdir(&format!("bad-dh-{name}"));
        let p = d.join("s.toml");
        std::fs::write(&p, text).unwrap();
        let out = d.join("out");
        for cmd in ["simulate", "bounds", "verify"] {
            let out_arg = match cmd {
                "simulate" => out.clone(),
                _ => out.with_extension("json"),
            };
            let o = rled(&[
                cmd,
                "--config",
                p.to_str().unwrap(),
                "--out",
                out_arg.to_str().unwrap(),
            ]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{cmd} {name}: {err}");
            assert!(
                err.contains(needle),
                "{cmd} {name}: {err:?} should name {needle:?}"
            );
            assert_eq!(err.trim_end().lines().count(), 1, "{err}");
            assert!(!out_arg.exists(), "{cmd} {name}: nothing may be written");
        }
    }
}

/// Parameter lists are an error where the model computes them (URDF, DH): exit 2 naming
/// the list, nothing written.
#[test]
fn parameter_lists_with_computed_models_are_bad_input() {
    let d = tmpdir("params-with-chain");
    std::fs::copy(examples().join("arm3.urdf"), d.join("arm3.urdf")).unwrap();
    for (example, model, field) in [
        ("arm3.toml", "model = \"urdf\"", "params_empty"),
        ("arm3_dh.toml", "model = \"dh\"", "params_loaded"),
    ] {
        let text = std::fs::read_to_string(examples().join(example)).unwrap();
        assert!(text.contains(model), "{example} declares {model}");
        let p = d.join(example);
        std::fs::write(
            &p,
            text.replacen(model, &format!("{model}\n{field} = [1.0]"), 1),
        )
        .unwrap();
        let out = d.join(format!("out-{example}"));
        let o = rled(&[
            "simulate",
            "--config",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{example}: {err}");
        assert!(err.contains(&format!("arm.{field}")), "{example}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(!out.exists(), "{example}: nothing written");
    }
}

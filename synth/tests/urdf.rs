//! URDF loading: the paper's arm as URDF reproduces the closed form; bad files are
//! rejected naming the element.

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rled_synth::urdf::{count_moving_joints, load};
use rled_synth::{Arm, TwoLinkHorizontal, Vector, paper};

fn example(name: &str) -> String {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../examples")
            .join(name),
    )
    .unwrap()
}

/// examples/paper_arm.urdf is built so that its parameters are Table 2's a(250 g) (see the
/// comment in the file); with gravity along the joint axes G = 0, as for the paper's arm.
#[test]
fn paper_arm_urdf_reproduces_closed_form() {
    let arm = load::<2, 22>(&example("paper_arm.urdf"), Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let a = paper::params_at_payload(paper::PAYLOAD_MAX);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut v = || Vector::<2>::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0));
    for _ in 0..200 {
        let (q, qd, phi, psi) = (v(), v(), v(), v());
        let c = &arm.chain;
        let p = &arm.params;
        let tol = 1e-12;
        assert!(
            (c.mass_matrix(p, &q) - TwoLinkHorizontal.mass_matrix(&a, &q)).amax() < tol,
            "M"
        );
        assert!(
            (c.coriolis_matrix(p, &q, &qd) - TwoLinkHorizontal.coriolis_matrix(&a, &q, &qd)).amax()
                < tol,
            "C"
        );
        assert!(
            (c.friction(p, &qd) - TwoLinkHorizontal.friction(&a, &qd)).amax() < tol,
            "D"
        );
        assert!(c.gravity_torque(p, &q).amax() < tol, "G");
        let lhs = c.regressor(&q, &qd, &phi, &psi) * p;
        let rhs = TwoLinkHorizontal.regressor(&q, &qd, &phi, &psi) * a;
        assert!((lhs - rhs).amax() < tol, "Φ a");
    }
}

#[test]
fn example_arms_load() {
    assert_eq!(count_moving_joints(&example("arm3.urdf")).unwrap(), 3);
    assert_eq!(count_moving_joints(&example("arm6.urdf")).unwrap(), 6);
    let a3 = load::<3, 33>(&example("arm3.urdf"), Vector3::new(0.0, 0.0, -9.81)).unwrap();
    // The fixed tool link (0.1 kg) is lumped into the forearm: 0.5 + 0.1 kg.
    assert!(
        (a3.params[20] - 0.6).abs() < 1e-12,
        "forearm mass {}",
        a3.params[20]
    );
    assert_eq!(a3.chain.joints()[1].limits, Some((-2.0, 2.0)));
    let a6 = load::<6, 66>(&example("arm6.urdf"), Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let m = a6.chain.mass_matrix(
        &a6.params,
        &Vector::<6>::new(0.1, -0.5, 0.7, 0.2, -0.3, 0.4),
    );
    assert!(m.cholesky().is_some());
    assert!(
        load::<2, 22>(&example("arm3.urdf"), Vector3::zeros()).is_err(),
        "wrong joint count"
    );
}

const LINK: &str = r#"<inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

fn robot(body: &str) -> String {
    format!("<robot name=\"r\">{body}</robot>")
}

fn joint(name: &str, ty: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{ty}"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
    )
}

fn assert_rejects(text: &str, element: &str) {
    let e = count_moving_joints(text).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(element),
        "error {msg:?} should name {element:?}"
    );
}

#[test]
fn unsupported_joints_are_named() {
    for ty in ["prismatic", "floating", "planar"] {
        let t = robot(&format!(
            r#"<link name="base"/><link name="a">{LINK}</link>{}"#,
            joint("slider", ty, "base", "a")
        ));
        assert_rejects(&t, "joint slider");
    }
}

#[test]
fn missing_inertial_is_named() {
    let t = robot(&format!(
        r#"<link name="base"/><link name="a"/>{}"#,
        joint("j", "revolute", "base", "a")
    ));
    assert_rejects(&t, "link a");
}

#[test]
fn loops_and_branches_are_named() {
    let loop_ = robot(&format!(
        r#"<link name="base"/><link name="a">{LINK}</link><link name="b">{LINK}</link>{}{}{}"#,
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "a", "b"),
        joint("j3", "revolute", "base", "b")
    ));
    assert_rejects(&loop_, "link b");
    let branch = robot(&format!(
        r#"<link name="base"/><link name="a">{LINK}</link><link name="b">{LINK}</link>{}{}"#,
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "base", "b")
    ));
    assert_rejects(&branch, "link base");
    assert_rejects("<robot name=\"r\"><link", "URDF");
}

//! Physics identities of the two-link arm (paper Properties 1–3) on random states, and
//! the voltage laws checked against an independent, component-wise transcription of
//! docs/equations.md.

use proptest::prelude::*;
use rled_synth::{
    Arm, ControllerKind, Gains, Matrix, Measurement, Params, Reference, TwoLinkHorizontal, Vector,
    VoltageLaw, paper,
};

fn vec2() -> impl Strategy<Value = Vector<2>> {
    (-4.0..4.0f64, -4.0..4.0f64).prop_map(|(a, b)| Vector::<2>::new(a, b))
}

/// Any payload in the paper's range gives physical parameters.
fn params() -> impl Strategy<Value = Params<5>> {
    (0.0..=paper::PAYLOAD_MAX).prop_map(paper::params_at_payload)
}

const ARM: TwoLinkHorizontal = TwoLinkHorizontal;

proptest! {
    /// Property 1: M(θ) is symmetric positive-definite.
    #[test]
    fn inertia_symmetric_positive_definite(a in params(), q in vec2()) {
        let m = ARM.mass_matrix(&a, &q);
        prop_assert_eq!(m, m.transpose());
        let eig = m.symmetric_eigenvalues();
        prop_assert!(eig.min() > 0.0, "eigenvalues {eig:?}");
    }

    /// Property 2: Ṁ − 2C is skew-symmetric, with Ṁ = dM/dt along θ̇ by a central difference.
    #[test]
    fn mdot_minus_2c_skew(a in params(), q in vec2(), qd in vec2()) {
        let h = 1e-6;
        let mdot = (ARM.mass_matrix(&a, &(q + qd * h)) - ARM.mass_matrix(&a, &(q - qd * h))) / (2.0 * h);
        let n = mdot - ARM.coriolis_matrix(&a, &q, &qd) * 2.0;
        let sym = (n + n.transpose()).amax();
        // The central difference is accurate to O(h²)·|M'''| plus rounding ~1e-16/h.
        prop_assert!(sym < 1e-8, "‖N + Nᵀ‖∞ = {sym:e}");
    }

    /// Property 3: M φ + C ψ + D(θ̇) + G = Φ(θ, θ̇, φ, ψ) a, for any a (the identity is linear in a).
    #[test]
    fn regressor_identity(q in vec2(), qd in vec2(), phi in vec2(), psi in vec2(),
                          a in prop::array::uniform5(-1.0..1.0f64)) {
        let a = Params::<5>::from(a);
        let t = ARM.terms(&a, &q, &qd);
        let lhs = t.m * phi + t.c * psi + t.d + t.g;
        let rhs = ARM.regressor(&q, &qd, &phi, &psi) * a;
        prop_assert!((lhs - rhs).amax() < 1e-12, "lhs {lhs:?} rhs {rhs:?}");
    }

    /// `terms` agrees with the individual methods, and the specialised forward dynamics
    /// solves M θ̈ = τ − C θ̇ − D − G.
    #[test]
    fn terms_and_forward_dynamics(a in params(), q in vec2(), qd in vec2(), tau in vec2()) {
        let t = ARM.terms(&a, &q, &qd);
        prop_assert!((t.m - ARM.mass_matrix(&a, &q)).amax() < 1e-15);
        prop_assert!((t.c - ARM.coriolis_matrix(&a, &q, &qd)).amax() < 1e-15);
        prop_assert!((t.d - ARM.friction(&a, &qd)).amax() < 1e-15);
        let qdd = ARM.forward_dynamics(&a, &q, &qd, &tau).expect("M is positive-definite");
        let resid = t.m * qdd + t.c * qd + t.d + t.g - tau;
        prop_assert!(resid.amax() < 1e-10 * (1.0 + tau.amax() + qdd.amax()), "residual {resid:?}");
    }

    /// RBL and RAL against an independent transcription of docs/equations.md, joint by joint.
    #[test]
    fn laws_match_notes(q in vec2(), qd in vec2(), cur in vec2(), t in 0.0..10.0f64, gamma in 0.05..2.0f64,
                        payload in 0.0..=paper::PAYLOAD_MAX) {
        let traj = paper::trajectory();
        let r = rled_synth::Trajectory::reference(&traj, t);
        let meas = Measurement { q, qd, current: cur * 0.5 };
        let gains = Gains { gamma, ..paper::gains() };
        let nominal = paper::params_at_payload(payload);
        for kind in ControllerKind::ALL {
            let law = VoltageLaw::new(kind, ARM, paper::motors(), nominal, gains.clone()).unwrap();
            let state = law.initial_state();
            let out = law.step(t, &meas, &r, &state);
            let (v, i_d) = notes_law(kind, &gains, &nominal, t, &meas, &r);
            prop_assert!((out.v - v).amax() < 1e-9 * (1.0 + v.amax()), "{kind}: v {:?} vs {v:?}", out.v);
            prop_assert!((out.i_d - i_d).amax() < 1e-9 * (1.0 + i_d.amax()), "{kind}: I_d");
        }
    }
}

/// The laws written out from docs/equations.md with explicit loops and the printed formulas for M
/// and C (§5), sharing no code with `rled_synth::law` except the constants.
fn notes_law(
    kind: ControllerKind,
    g: &Gains,
    a: &Params<5>,
    t: f64,
    meas: &Measurement<2>,
    r: &Reference<2>,
) -> (Vector<2>, Vector<2>) {
    let (j1, j2, j3, d1, d2) = (a[0], a[1], a[2], a[3], a[4]);
    let (th, thd) = (meas.q, meas.qd);
    let c2 = th[1].cos();
    let s2 = th[1].sin();
    let m = Matrix::<2>::new(j1 + j2 + 2.0 * j3 * c2, j2 + j3 * c2, j2 + j3 * c2, j2);
    let c = Matrix::<2>::new(
        -j3 * s2 * thd[1],
        -j3 * s2 * (thd[0] + thd[1]),
        j3 * s2 * thd[0],
        0.0,
    );
    let d = Vector::<2>::new(d1 * thd[0], d2 * thd[1]);
    let e = th - r.q;
    let ed = thd - r.qd;
    let a1 = g.alpha1;
    let y = ed + a1 * e;
    let ke = (a1 + g.q1.powi(2) + a1.powi(2) * g.q2.powi(2)) / a1 - 2.0 * a1 * g.q2.powi(2);
    let ky = match kind {
        ControllerKind::Rb => g.q2.powi(2),
        _ => 1.0 / (4.0 * g.gamma.powi(2)) + g.q2.powi(2),
    };
    let s = (e[0].powi(2) + e[1].powi(2) + ed[0].powi(2) + ed[1].powi(2)).sqrt();
    let rho_df = g.zeta[2] * s * s + g.zeta[1] * s + g.zeta[0];
    let robust1 = y * (rho_df.powi(2) / (y.norm() * rho_df + g.eps1 * (-g.beta1 * t).exp()));
    let (l, rr, kemf, kn) = (
        paper::INDUCTANCE,
        paper::RESISTANCE,
        paper::BACK_EMF,
        paper::TORQUE_CONSTANT,
    );
    let torque = match kind {
        ControllerKind::Rb | ControllerKind::Rbl => {
            let u1 = -a1 * (m * ed) - a1 * (c * e) - ke * e - ky * y - g.alpha2 * (m * y) - robust1;
            m * r.qdd + c * r.qd + d + u1
        }
        ControllerKind::Ral => {
            let u1 = -ke * e - ky * y - g.alpha2 * g.lambda_max * y - robust1;
            // Φ(θ, θ̇, θ̈r, θ̇r) a = M θ̈r + C θ̇r + D (Property 3, checked above).
            let qd_r = r.qd - a1 * e;
            let qdd_r = r.qdd - a1 * ed;
            m * qdd_r + c * qd_r + d + u1
        }
    };
    let i_d = Vector::<2>::new(torque[0] / kn[0], torque[1] / kn[1]);
    let eta = meas.current - i_d;
    let rho_id =
        g.xi[4] * s.powi(3) + g.xi[3] * s * s + g.xi[2] * s + g.xi[1] * eta.norm() + g.xi[0];
    let l_eta = Vector::<2>::new(l[0] * eta[0], l[1] * eta[1]);
    let den2 = l_eta.norm() * rho_id + g.eps2 * (-g.beta2 * t).exp();
    let mut v = Vector::<2>::zeros();
    for i in 0..2 {
        let u2 = rr[i] * eta[i] + kemf[i] * ed[i]
            - kn[i] * y[i]
            - g.alpha3 * l[i] * eta[i]
            - l[i] * l[i] * eta[i] * rho_id.powi(2) / den2;
        v[i] = rr[i] * i_d[i] + kemf[i] * r.qd[i] + u2;
    }
    (v, i_d)
}

/// RB is RBL with γ = ∞: as γ grows, RBL's voltage tends to RB's.
#[test]
fn rb_is_rbl_at_infinite_gamma() {
    let traj = paper::trajectory();
    let r = rled_synth::Trajectory::reference(&traj, 0.7);
    let meas = Measurement {
        q: r.q + Vector::<2>::new(0.02, -0.01),
        qd: r.qd + Vector::<2>::new(-0.1, 0.2),
        current: Vector::<2>::new(0.4, 0.01),
    };
    let nominal = paper::params_at_payload(0.0);
    let rb = VoltageLaw::new(
        ControllerKind::Rb,
        ARM,
        paper::motors(),
        nominal,
        paper::gains(),
    )
    .unwrap();
    let v_rb = rb.step(0.7, &meas, &r, &rb.initial_state()).v;
    let mut last = f64::INFINITY;
    for gamma in [1.0, 10.0, 100.0, 1e4] {
        let g = Gains {
            gamma,
            ..paper::gains()
        };
        let rbl = VoltageLaw::new(ControllerKind::Rbl, ARM, paper::motors(), nominal, g).unwrap();
        let d = (rbl.step(0.7, &meas, &r, &rbl.initial_state()).v - v_rb).amax();
        assert!(
            d < last,
            "the gap to RB must shrink as γ grows: {d} after {last}"
        );
        last = d;
    }
    assert!(last < 1e-6, "RBL at γ = 1e4 is within {last} of RB");
    assert_eq!(rb.gamma(), None);
}

/// RAL's update is an Euler step of −ΓΦᵀy clamped to the box: it never leaves the box,
/// and inside the box it moves by exactly ts·(−ΓΦᵀy).
#[test]
fn ral_update_projects_onto_box() {
    let traj = paper::trajectory();
    let law = VoltageLaw::new(
        ControllerKind::Ral,
        ARM,
        paper::motors(),
        paper::params_at_payload(0.0),
        paper::gains(),
    )
    .unwrap();
    let (lo, hi) = law.param_box();
    let mut state = law.initial_state();
    let mut moved_freely = false;
    let mut clamped = false;
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        let r = rled_synth::Trajectory::reference(&traj, t);
        // A large, persistent error drives the estimate into the walls.
        let meas = Measurement {
            q: r.q + Vector::<2>::new(0.5, -0.5),
            qd: r.qd + Vector::<2>::new(3.0, 2.0),
            current: Vector::<2>::zeros(),
        };
        let out = law.step(t, &meas, &r, &state);
        let next = law.advance(&state, &out, 1.0);
        for i in 0..5 {
            assert!(
                lo[i] <= next.a_hat[i] && next.a_hat[i] <= hi[i],
                "component {i} left the box"
            );
            let free = state.a_hat[i] + out.a_hat_rate[i];
            if free > lo[i] && free < hi[i] {
                assert_eq!(next.a_hat[i], free);
                moved_freely |= out.a_hat_rate[i] != 0.0;
            } else {
                clamped = true;
            }
        }
        state = next;
    }
    assert!(
        moved_freely && clamped,
        "the test must exercise both branches"
    );
}

/// Settings are validated once, naming the field.
#[test]
fn gains_validation_names_the_field() {
    let bad = [
        (
            Gains {
                gamma: 0.0,
                ..paper::gains()
            },
            "gains.gamma",
        ),
        (
            Gains {
                gamma: f64::NAN,
                ..paper::gains()
            },
            "gains.gamma",
        ),
        (
            Gains {
                alpha2: -1.0,
                ..paper::gains()
            },
            "gains.alpha2",
        ),
        (
            Gains {
                zeta: [0.0, -1.0, 1.0],
                ..paper::gains()
            },
            "gains.zeta[1]",
        ),
        (
            Gains {
                adaptation: vec![0.01; 4],
                ..paper::gains()
            },
            "gains.adaptation",
        ),
    ];
    for (g, field) in bad {
        let err = VoltageLaw::new(
            ControllerKind::Rbl,
            ARM,
            paper::motors(),
            paper::params_at_payload(0.0),
            g,
        )
        .unwrap_err();
        assert_eq!(err.field, field);
    }
    // RAL's initial estimate must lie in its box.
    let g = Gains {
        param_min: vec![1.0; 5],
        param_max: vec![2.0; 5],
        ..paper::gains()
    };
    assert!(
        VoltageLaw::new(
            ControllerKind::Ral,
            ARM,
            paper::motors(),
            paper::params_at_payload(0.0),
            g
        )
        .is_err()
    );
}

/// The paper's λmax = 0.3295 is the largest eigenvalue of M(θ) with a(250 g), which for
/// this arm peaks at θ2 = 0 (cos θ2 = 1).
#[test]
fn paper_lambda_max_is_m_at_theta2_zero() {
    let m = ARM.mass_matrix(
        &paper::params_at_payload(paper::PAYLOAD_MAX),
        &Vector::<2>::zeros(),
    );
    let lmax = m.symmetric_eigenvalues().max();
    assert!((lmax - paper::LAMBDA_MAX).abs() < 1e-4, "λmax = {lmax}");
}

//! The integrator conserves what physics conserves: the vertical two-link arm with no
//! friction, no disturbance, zero voltage, lossless motors (R = 0) and K_e = K_N (so the
//! electrical power K_e θ̇·I equals the mechanical K_N I·θ̇) keeps
//! E = ½ θ̇ᵀ M θ̇ + U(θ) + ½ Iᵀ L I constant, U = g1 sin θ1 + g2 sin(θ1 + θ2).

use rled_synth::{Arm, Motors, TwoLinkPhysical, TwoLinkVertical, Vector};
use rled_verify::disturbance::Zero;
use rled_verify::{Plant, PlantState, open_loop};

const PHYS: TwoLinkPhysical = TwoLinkPhysical {
    mass: [1.897, 0.253],
    length: [0.32, 0.23],
    com: [0.16, 0.115],
    inertia: [0.0162, 0.0011],
    friction: [0.0, 0.0],
    g: 9.81,
};

fn energy(p: &Plant<TwoLinkVertical, 2, 7>, x: &PlantState<2>) -> f64 {
    let a = &p.params;
    let m = p.arm.mass_matrix(a, &x.q);
    let u = a[5] * x.q[0].sin() + a[6] * (x.q[0] + x.q[1]).sin();
    0.5 * x.qd.dot(&(m * x.qd))
        + u
        + 0.5
            * x.current
                .dot(&p.motors.inductance.component_mul(&x.current))
}

/// The conservative arm of the module comment, and its initial state.
fn conservative() -> (Plant<TwoLinkVertical, 2, 7>, PlantState<2>) {
    let k = Vector::<2>::new(0.5, 0.1);
    let plant = Plant::new(
        TwoLinkVertical,
        PHYS.params(0.1),
        Motors {
            inductance: Vector::<2>::new(0.016, 0.003),
            resistance: Vector::<2>::zeros(),
            back_emf: k,
            torque_constant: k,
        },
    );
    let x0 = PlantState {
        q: Vector::<2>::new(0.3, -0.4),
        qd: Vector::<2>::new(0.5, -1.0),
        current: Vector::<2>::new(0.2, -0.1),
    };
    (plant, x0)
}

fn drift(substeps: usize) -> f64 {
    let (plant, x0) = conservative();
    let e0 = energy(&plant, &x0);
    let states = open_loop(
        &plant,
        x0,
        Vector::<2>::zeros(),
        &Zero,
        1e-3,
        substeps,
        3000,
    );
    assert_eq!(states.len(), 3001, "the run must not stop early");
    states
        .iter()
        .map(|x| (energy(&plant, x) - e0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn energy_is_conserved_to_integrator_accuracy() {
    // The arm swings through large angles under gravity (|E| ≈ 1 J); the electrical mode
    // rings at √(K²/(L J)) ≈ 100 rad/s, so h = 0.1 ms resolves it well.
    let d10 = drift(10);
    assert!(d10 < 1e-9, "energy drift {d10:e} J over 3 s at h = 0.1 ms");
    // On coarse steps the drift is truncation error, and RK4's: halving h cuts it ~2⁴.
    let (d1, d2) = (drift(1), drift(2));
    assert!(d2 < d1 / 8.0, "drift {d1:e} → {d2:e}: not fourth order");
    assert!(d10 < d2, "the finest step must drift least");
}

/// Coulomb friction the controller does not know only takes energy out, exactly as much
/// as its work: `E(T) − E(0) = −∫ τ_c·θ̇ dt` (the conservative arm above with
/// `τ_c = c θ̇ / √(θ̇² + v_c²)` added), the integral by the trapezoid rule on the 1 ms grid.
#[test]
fn coulomb_friction_dissipates_its_work() {
    let friction = rled_synth::Coulomb::<2>::new("plant", &[0.05, 0.02], 0.5).unwrap();
    let (mut plant, x0) = conservative();
    plant.coulomb = Some(friction);
    let ts = 1e-3;
    let states = open_loop(&plant, x0, Vector::<2>::zeros(), &Zero, ts, 10, 3000);
    assert_eq!(states.len(), 3001, "the run must not stop early");
    let power = |x: &PlantState<2>| friction.torque(&x.qd).dot(&x.qd);
    let mut work = 0.0;
    for w in states.windows(2) {
        let (e0, e1) = (energy(&plant, &w[0]), energy(&plant, &w[1]));
        assert!(e1 <= e0 + 1e-12, "energy rose from {e0} to {e1} J");
        work += 0.5 * ts * (power(&w[0]) + power(&w[1]));
    }
    let lost = energy(&plant, &states[0]) - energy(&plant, &states[3000]);
    assert!(work > 0.05, "the friction must do real work here: {work} J");
    assert!(
        (lost - work).abs() < 1e-4 * work,
        "energy lost {lost} J, friction work {work} J"
    );
}

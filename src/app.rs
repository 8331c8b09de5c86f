//! The application layer: a scenario turned into closed loops and results, for every front
//! end (the CLI's commands, and the tuner). Nothing here prints or exits; the command
//! modules parse arguments, show progress and write output, and import from here rather
//! than from each other.

use crate::scenario::Scenario;
use rled_synth::{ControllerKind, Vector, VoltageLaw};
use rled_verify::report::{DesignReport, Report, Row, SCHEMA_VERSION};
use rled_verify::{
    ArmSystem, Compiled, Probe, Progress, RunOptions, RunSummary, TestSystem, Trace, simulate,
};

/// Largest `verify.distribution.energy_max`, N²m²s.
pub const MAX_ENERGY: f64 = 1e12;

/// Check a scenario for `rled verify`.
pub fn validate(s: &Scenario) -> crate::Result<()> {
    s.validate()?;
    s.verify.validate(s.arm.payload_max)?;
    if let Some(sys) = &s.system {
        sys.build()?;
        if s.verify.gammas.is_empty() {
            return Err(rled_synth::error::SynthError::new(
                "verify.gammas",
                "[]",
                "list at least one γ for the [system]",
            )
            .into());
        }
    }
    for (i, &g) in s.verify.gammas.iter().enumerate() {
        crate::scenario::gamma_bounded(&format!("verify.gammas[{i}]"), g)?;
    }
    // The samples' and the search's disturbances scale with √energy; beyond this their
    // squares approach overflow and their witnesses could not be replayed.
    let e = s.verify.distribution.energy_max;
    if e > MAX_ENERGY {
        return Err(rled_synth::SynthError::new(
            "verify.distribution.energy_max",
            rled_synth::error::num(e),
            format!("must be at most {MAX_ENERGY:e} N²m²s (disturbances beyond any arm)"),
        )
        .into());
    }
    Ok(())
}

/// A `[system]` scenario's designs: the system at every γ of `verify.gammas`, with the
/// scenario's sampling and `simulation.eps0` (default 0).
fn lti_systems(
    s: &Scenario,
    spec: &rled_verify::lti::SystemSpec,
) -> crate::Result<Vec<Box<dyn TestSystem>>> {
    let base = spec.build()?;
    Ok(s.verify
        .gammas
        .iter()
        .map(|&g| {
            let mut l = base.clone();
            l.gamma = Some(g);
            l.eps0 = s.simulation.eps0.unwrap_or(0.0);
            l.ts = s.simulation.ts;
            l.substeps = s.simulation.substeps;
            Box::new(l) as Box<dyn TestSystem>
        })
        .collect())
}

/// For a `[system]` scenario: the exact H∞ norm and the best gain over the search's finest
/// piecewise-constant basis on its window, next to what the search found.
pub fn lti_summary(s: &Scenario, report: &Report) -> Option<String> {
    let l = s.system.as_ref()?.build().ok()?;
    let d = &s.verify.distribution;
    let segs = s.verify.search.segments.last().copied().unwrap_or(64);
    let opt = l.window_optimum(segs, d.horizon, d.run_horizon());
    let mut out = format!(
        "lti: exact H∞ norm {:.6} (continuous time); best gain over {segs}-segment piecewise-constant w on [0, {}) s, z on [0, {}] s: {opt:.6}\n",
        l.hinf_norm()?,
        d.horizon,
        d.run_horizon()
    );
    for dr in &report.designs {
        let best = dr.search.as_ref().map_or(0.0, |x| {
            x.levels
                .iter()
                .map(|l| l.best_gamma_eff)
                .fold(0.0, f64::max)
        });
        out += &format!(
            "  γ = {}: search best {best:.6} ({:.1} % of the {segs}-segment optimum)\n",
            dr.gamma.unwrap_or(f64::NAN),
            100.0 * best / opt
        );
    }
    Some(out)
}

/// The designs of a scenario: RB once, RBL and RAL at every γ.
pub fn design_list(s: &Scenario) -> Vec<(ControllerKind, Option<f64>)> {
    let mut out = Vec::new();
    for &c in &s.verify.controllers {
        if c.has_gamma() {
            out.extend(s.verify.gammas.iter().map(|&g| (c, Some(g))));
        } else {
            out.push((c, None));
        }
    }
    out
}

/// The closed loops of the scenario's designs, in [`design_list`] order.
pub fn systems(s: &Scenario) -> crate::Result<Vec<Box<dyn TestSystem>>> {
    match &s.system {
        Some(spec) => lti_systems(s, spec),
        None => crate::with_arm!(s, arm_systems, [s], []),
    }
}

/// `rled verify` of the whole scenario (no shards): every sample, then the finishing phase
/// (with `verify.stop_at_first`, up to each design's first validated violation).
pub fn verify(s: &Scenario, progress: &dyn Progress) -> crate::Result<Report> {
    validate(s)?;
    if s.verify.stop_at_first {
        return verify_until_first(s, progress, &rled_verify::Exec::detect());
    }
    let indices: Vec<u64> = (0..s.verify.sample_count()).collect();
    progress.phase("monte carlo", indices.len() as u64);
    let rows = with_systems(s, |sys| {
        Ok(rled_verify::run_samples(sys, &s.verify, &indices, progress))
    })?;
    complete(s, rows, progress)
}

/// `rled verify --stop-at-first` of the whole scenario ([`rled_verify::first`]).
pub fn verify_until_first(
    s: &Scenario,
    progress: &dyn Progress,
    exec: &rled_verify::Exec,
) -> crate::Result<Report> {
    let designs = with_systems(s, |sys| {
        Ok(rled_verify::first::verify_until_first(
            sys,
            &s.verify,
            &nominal(s),
            progress,
            exec,
        ))
    })?;
    header(s, None, designs)
}

/// Build the closed loops and run `f` on them.
pub fn with_systems<R>(
    s: &Scenario,
    f: impl FnOnce(&[&dyn TestSystem]) -> crate::Result<R>,
) -> crate::Result<R> {
    let systems = systems(s)?;
    let refs: Vec<&dyn TestSystem> = systems.iter().map(|b| b.as_ref()).collect();
    f(&refs)
}

fn arm_systems<A: Compiled<N, P>, const N: usize, const P: usize>(
    s: &Scenario,
    arm: A,
) -> crate::Result<Vec<Box<dyn TestSystem>>> {
    let motors = s.motors_for::<N>()?;
    let traj = s.trajectory_for::<N>()?.trajectory;
    let mut out: Vec<Box<dyn TestSystem>> = Vec::new();
    for (kind, gamma) in design_list(s) {
        let mut gains = s.gains.clone();
        if let Some(g) = gamma {
            gains.gamma = g;
        }
        let law = VoltageLaw::new(
            kind,
            arm.clone(),
            motors,
            s.params_at::<P>(s.controller.nominal_payload),
            gains,
        )?;
        let sc = s.clone();
        out.push(A::system(ArmSystem {
            plant: s.plant_at(arm.clone(), s.arm.payload)?,
            law,
            trajectory: traj,
            settings: s.simulation.clone(),
            params_at: Box::new(move |m| sc.params_at::<P>(m)),
            coulomb_max: s
                .verify
                .distribution
                .coulomb_max
                .as_ref()
                .map_or(Vector::<N>::zeros(), |c| Vector::<N>::from_column_slice(c)),
            coulomb_velocity: s.plant.coulomb_velocity,
        }));
    }
    Ok(out)
}

/// The scenario's own disturbance, as `rled simulate` runs it.
pub fn nominal(s: &Scenario) -> Probe {
    Probe {
        source: "scenario disturbance ([disturbance])".into(),
        // A `[system]` scenario without its own [disturbance] starts from w = 0, not the
        // arm's two-joint (65).
        disturbance: if s.system.is_some() && s.disturbance == rled_verify::DisturbanceSpec::paper()
        {
            rled_verify::DisturbanceSpec::Zero
        } else {
            s.disturbance.clone()
        },
        payload: s.arm.payload,
        deviation: rled_verify::Deviation::default(),
        horizon: s.simulation.horizon,
    }
}

pub fn header(
    s: &Scenario,
    shard: Option<String>,
    designs: Vec<DesignReport>,
) -> crate::Result<Report> {
    Ok(Report {
        schema_version: SCHEMA_VERSION,
        tool: format!("rled {}", env!("CARGO_PKG_VERSION")),
        shard,
        scenario: serde_json::to_value(s)?,
        seed: s.verify.seed,
        seeding: "sample i: ChaCha8, key (seed, 0), stream i; search: key (seed, 1)".into(),
        samples: s.verify.sample_count(),
        designs,
    })
}

/// Finish a report from all rows (shared by `verify` and `merge`).
pub fn complete(
    s: &Scenario,
    rows: Vec<Vec<Row>>,
    progress: &dyn Progress,
) -> crate::Result<Report> {
    complete_with(s, rows, progress, &rled_verify::Exec::detect())
}

/// [`complete`] with the lanes of the search, validation and sensitivity runs given
/// (`--lanes`; the report does not depend on them).
pub fn complete_with(
    s: &Scenario,
    rows: Vec<Vec<Row>>,
    progress: &dyn Progress,
    exec: &rled_verify::Exec,
) -> crate::Result<Report> {
    let designs = with_systems(s, |sys| {
        Ok(rled_verify::finish_with(
            sys,
            &s.verify,
            &nominal(s),
            rows,
            progress,
            exec,
        ))
    })?;
    header(s, None, designs)
}

/// The scenario that replays one run of a design: `s` with the design's controller and γ,
/// and the run's payload, disturbance, sampling and horizon. Shared by the witness files
/// and `rled report`, so both replay exactly what `verify` ran.
#[allow(clippy::too_many_arguments)]
pub fn replay_scenario(
    s: &Scenario,
    controller: &str,
    gamma: Option<f64>,
    payload: f64,
    deviation: &rled_verify::Deviation,
    disturbance: &rled_verify::DisturbanceSpec,
    ts: f64,
    substeps: usize,
    horizon: f64,
) -> crate::Result<Scenario> {
    let mut r = s.clone();
    r.controller.kind = match controller {
        "rb" => ControllerKind::Rb,
        "rbl" => ControllerKind::Rbl,
        "ral" => ControllerKind::Ral,
        // A `[system]` scenario: the γ is the design's, the controller key unused.
        _ if s.system.is_some() => {
            r.verify.gammas = gamma.into_iter().collect();
            r.controller.kind
        }
        other => {
            let value = format!("{other:?}");
            return Err(crate::Error::input(
                "controller",
                value,
                "not rb, rbl or ral",
            ));
        }
    };
    if let Some(g) = gamma {
        r.gains.gamma = g;
    }
    r.arm.payload = payload;
    if s.verify.distribution.varies_plant() {
        deviate(&mut r, deviation);
    }
    r.disturbance = disturbance.clone();
    r.simulation.set_ts(ts);
    r.simulation.substeps = substeps;
    r.simulation.horizon = horizon;
    r.simulation.steady_from = None;
    Ok(r)
}

/// `s` with one run's plant deviation written into `[plant]` (the motors' absolute values,
/// the Coulomb level drawn), and the distribution's tolerances cleared: the file describes
/// that one plant.
fn deviate(s: &mut Scenario, d: &rled_verify::Deviation) {
    let m = &s.motors;
    let real = s.plant.motors.clone().unwrap_or_default();
    let scaled = |real: &Option<Vec<f64>>, nominal: &Vec<f64>, k: usize| {
        let base = real.as_ref().unwrap_or(nominal);
        Some(base.iter().map(|x| x * (1.0 + d.motors[k])).collect())
    };
    s.plant.motors = Some(crate::scenario::PlantMotorSpec {
        resistance: scaled(&real.resistance, &m.resistance, 0),
        inductance: scaled(&real.inductance, &m.inductance, 1),
        back_emf: scaled(&real.back_emf, &m.back_emf, 2),
        torque_constant: scaled(&real.torque_constant, &m.torque_constant, 3),
    });
    let dist = &mut s.verify.distribution;
    if let Some(max) = dist.coulomb_max.take() {
        let base = s.plant.coulomb.clone().unwrap_or(vec![0.0; max.len()]);
        s.plant.coulomb = Some(
            base.iter()
                .zip(&max)
                .map(|(c, m)| c + d.coulomb * m)
                .collect(),
        );
    }
    dist.motors = rled_verify::MotorTolerance::default();
}

/// A `[system]` scenario's one run, as `rled simulate` replays it (validating it
/// first): the system at `[controller] gamma` (which a witness file sets to the design's
/// γ) with the scenario's `w`, sampling, horizon and `simulation.eps0`, through the code
/// `rled verify` evaluates it with. `None` for an arm scenario.
pub fn run_system(s: &Scenario) -> crate::Result<Option<rled_verify::LtiRun>> {
    let Some(spec) = &s.system else {
        return Ok(None);
    };
    s.validate()?;
    let mut l = spec.build()?;
    l.gamma = Some(s.gains.gamma);
    l.eps0 = s.simulation.eps0.unwrap_or(0.0);
    let sim = &s.simulation;
    let w = nominal(s).disturbance;
    l.check_disturbance(&w)?;
    Ok(Some(l.replay(&w, sim.ts, sim.substeps, sim.horizon)))
}

/// Run the scenario's closed loop once (validating it first).
pub fn run_scenario(s: &Scenario, opts: RunOptions) -> crate::Result<(RunSummary, Option<Trace>)> {
    s.validate()?;
    crate::with_arm!(s, run_arm, [s], [opts])
}

fn run_arm<A: Compiled<N, P>, const N: usize, const P: usize>(
    s: &Scenario,
    arm: A,
    opts: RunOptions,
) -> crate::Result<(RunSummary, Option<Trace>)> {
    let motors = s.motors_for::<N>()?;
    let mut plant = s.plant_at(arm.clone(), s.arm.payload)?;
    if s.simulation.measurement.current_noise.is_some() {
        // As `verify` seeds a run's noise, so that a witness replays it.
        let seed = s.simulation.measurement.noise_seed;
        plant.noise_seed = rled_verify::noise_seed(seed, &s.disturbance, s.arm.payload);
    }
    let law = VoltageLaw::new(
        s.controller.kind,
        arm,
        motors,
        s.params_at::<P>(s.controller.nominal_payload),
        s.gains.clone(),
    )?;
    let traj = s.trajectory_for::<N>()?.trajectory;
    let dist = s.disturbance.build::<N>()?;
    Ok(simulate(
        &plant,
        &law,
        &traj,
        dist.as_ref(),
        &s.simulation,
        opts,
    ))
}

/// Run `f` on a local rayon pool of `threads` workers (`--threads N`, `threads=` in Python), or, without the
/// option, on rayon's global pool (all cores, or `RAYON_NUM_THREADS` if set). Results do
/// not depend on the thread count; only the wall time does.
pub fn with_threads<R: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> crate::Result<R> + Send,
) -> crate::Result<R> {
    match threads {
        None => f(),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| {
                crate::Error::input("--threads", n, format!("cannot start the thread pool: {e}"))
            })?
            .install(f),
    }
}

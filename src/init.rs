//! `rled init`: the default scenario as commented TOML. The values come from serialising
//! `Scenario::default()` (so they live only in `rled_synth::paper` and the `Default`
//! impls); this module adds only the comments.

use crate::scenario::Scenario;

/// One comment per table header and key (`table.key`), in the order they appear.
const DOCS: &[(&str, &str)] = &[
    (
        "arm",
        "The arm. Parameters are affine in the payload: a(m) = a(0) + (m / payload_max) (a(max) - a(0)).",
    ),
    (
        "arm.model",
        "\"two-link-horizontal\": the paper's arm (section 5), a = [j1, j2, j3, d1, d2]",
    ),
    (
        "arm.params_empty",
        "a(0 g), Table 2: j1, j2, j3 in kg m^2, d1, d2 in N m s/rad",
    ),
    ("arm.params_loaded", "a(250 g), Table 2"),
    (
        "arm.payload_max",
        "kg: the payload at which params_loaded was identified",
    ),
    (
        "arm.payload",
        "kg: the payload the plant carries (the plant runs with a(payload))",
    ),
    (
        "motors",
        "One DC motor per joint, Table 1: L dI/dt + R I + K_e dtheta/dt = v, torque K_N I.",
    ),
    ("motors.inductance", "H"),
    ("motors.resistance", "Ohm"),
    ("motors.back_emf", "V s/rad"),
    ("motors.torque_constant", "N m/A"),
    (
        "trajectory",
        "Reference (64): theta_d = offset + amplitude sin(2 pi f t).",
    ),
    ("trajectory.kind", "\"sinusoid\""),
    ("trajectory.amplitude", "rad per joint (pi/4, -pi/4)"),
    ("trajectory.offset", "rad per joint"),
    (
        "trajectory.frequency_hz",
        "Hz (0.4 Hz: omega = 0.8 pi rad/s)",
    ),
    (
        "controller",
        "Which law, and what it is told about the arm.",
    ),
    (
        "controller.kind",
        "\"rb\" (Dawson et al.: RBL with gamma = inf), \"rbl\" (Theorem 1) or \"ral\" (Theorem 2)",
    ),
    (
        "controller.nominal_payload",
        "kg: RB/RBL use a(nominal_payload); RAL starts its estimate there",
    ),
    (
        "gains",
        "Gains of section 5. rho_df = zeta2 s^2 + zeta1 s + zeta0, rho_id = xi4 s^3 + xi3 s^2 + xi2 s + xi1 |eta| + xi0, s = |[e; de]|.",
    ),
    ("gains.q1", "weight of e in the penalty z = [q1 e; q2 de]"),
    ("gains.q2", "weight of de in the penalty"),
    ("gains.alpha1", "1/s: y = de + alpha1 e"),
    ("gains.alpha2", "1/s: damping of y"),
    ("gains.alpha3", "1/s: damping of the current error eta"),
    (
        "gains.eps1",
        "smoothing of u1's robust term; eps0 = sqrt(2 max(eps1, eps2) / min(beta1, beta2))",
    ),
    ("gains.eps2", "smoothing of u2's robust term"),
    ("gains.beta1", "1/s: decay of eps1 exp(-beta1 t)"),
    ("gains.beta2", "1/s: decay of eps2 exp(-beta2 t)"),
    (
        "gains.gamma",
        "attenuation level of RBL and RAL (RB ignores it); the paper tests 1.0, 0.3, 0.15",
    ),
    (
        "gains.zeta",
        "[zeta0, zeta1, zeta2]; the paper sets zeta0 = 0 on purpose (docs/equations.md)",
    ),
    (
        "gains.xi",
        "[xi0, xi1, xi2, xi3, xi4]; the paper sets xi0 = 0",
    ),
    (
        "gains.lambda_max",
        "kg m^2: largest eigenvalue of M (Assumption 3), used by RAL",
    ),
    (
        "gains.adaptation",
        "diagonal of Gamma, one per parameter (the paper's diag{0.01, 0.01} read as 0.01 I5)",
    ),
    (
        "gains.param_min",
        "RAL's projection box, lower corner: [0.5, 0.15, 0.2, 0.4, 0.1] * a(250 g)",
    ),
    (
        "gains.param_max",
        "upper corner: [1.5, 1.85, 1.8, 1.6, 1.9] * a(250 g)",
    ),
    (
        "disturbance",
        "Torque disturbance w (65), N m, entering as M ddtheta + C dtheta + D + G + w = K_N I.",
    ),
    ("disturbance.kind", "\"zero\" or \"sinusoid\""),
    ("disturbance.amplitude", "N m per joint"),
    (
        "disturbance.frequency_hz",
        "Hz per joint (0.75 Hz: 1.5 pi rad/s)",
    ),
    ("disturbance.phase", "rad per joint"),
    (
        "simulation",
        "Sampled-data loop: zero-order hold every ts, RK4 with `substeps` steps per period.",
    ),
    ("simulation.ts", "s: sampling period (the paper: 1 ms)"),
    ("simulation.substeps", "RK4 steps per sampling period"),
    (
        "simulation.horizon",
        "s: simulated time (at least one sampling period; a verify witness may be shorter than a period of the reference)",
    ),
    (
        "simulation.trace_every",
        "write a trace row every this many sampling periods",
    ),
    (
        "simulation.measurement",
        "Measurement and actuator models, all off by default.",
    ),
    (
        "simulation.measurement.velocity",
        "Velocity: kind = \"exact\", or \"backward-difference\" with cutoff_hz = the low-pass cut-off.",
    ),
    (
        "simulation.measurement.velocity.kind",
        "\"exact\" or \"backward-difference\"",
    ),
    (
        "simulation.divergence",
        "A run whose state leaves these bounds ends as \"diverged\".",
    ),
    (
        "simulation.divergence.max_error",
        "rad (or rad/s): largest |e_i| or |de_i|",
    ),
    ("simulation.divergence.max_current", "A: largest |I_i|"),
    (
        "verify",
        "rled verify: Monte-Carlo and worst-case tests of |z|_T <= gamma |w|_T + eps0. Verdicts are falsified or not-falsified, never verified.",
    ),
    (
        "verify.controllers",
        "RB is reported for comparison only (no gamma)",
    ),
    (
        "verify.gammas",
        "gamma values tested for RBL and RAL (section 5)",
    ),
    (
        "verify.samples",
        "Monte-Carlo samples N per design (violation_rate = eps picks N instead)",
    ),
    (
        "verify.seed",
        "sample i is drawn from ChaCha8 keyed by seed, stream i",
    ),
    (
        "verify.beta",
        "one-sided Clopper-Pearson bound at confidence 1 - beta",
    ),
    (
        "verify.rows",
        "\"worst\" (worst_rows rows + statistics) or \"all\" per-sample rows",
    ),
    (
        "verify.validate",
        "worst Monte-Carlo violations re-simulated with 2x substeps",
    ),
    (
        "verify.dissipation",
        "evaluate V2 and check (30), (3), (21) on every sample",
    ),
    (
        "verify.distribution",
        "The scenario distribution: payload uniform, one family per joint, energy log-uniform.",
    ),
    ("verify.distribution.payload_max", "kg (the paper's 250 g)"),
    (
        "verify.distribution.energy_min",
        "N^2 m^2 s: smallest int_0^H |w|^2 dt",
    ),
    (
        "verify.distribution.energy_max",
        "N^2 m^2 s (the paper's (65) has 5.05 over 10 s)",
    ),
    ("verify.distribution.horizon", "s: time during which w acts"),
    (
        "verify.distribution.tail",
        "s: w = 0 afterwards, so the response's energy still counts",
    ),
    (
        "verify.distribution.frequency_min_hz",
        "Hz: bottom of the oscillating families' band",
    ),
    (
        "verify.search",
        "Worst-case search: CMA-ES over piecewise-constant w per joint, coarse to fine, per energy level, then a frequency stage over the class's band.",
    ),
    (
        "verify.search.sines",
        "sinusoids of the frequency stage (scan, zooms, CMA-ES up to the band's top); 0: none",
    ),
    (
        "verify.search.sine_scan",
        "log-spaced single sinusoids the frequency stage scans",
    ),
    (
        "verify.search.sine_evaluations",
        "CMA-ES runs of the frequency stage per level",
    ),
    (
        "verify.search.energy_levels",
        "fractions of distribution.energy_max",
    ),
    (
        "verify.search.evaluations_per_stage",
        "runs per stage and level",
    ),
    (
        "verify.search.starts",
        "worst Monte-Carlo samples the search starts from",
    ),
    (
        "verify.sensitivity",
        "Sampling-rate sensitivity: the probe set and `samples` Monte-Carlo runs at each ts, and the largest ts not falsified.",
    ),
    ("verify.sensitivity.ts", "s: sampling periods tested"),
    (
        "verify.sensitivity.samples",
        "Monte-Carlo samples re-run at each listed ts (violation count and Clopper-Pearson bound there)",
    ),
    ("verify.sensitivity.ts_min", "s: bisection range"),
    (
        "bounds",
        "rled bounds: the domain zeta, xi and lambda are computed over, and how it is sampled. Acceleration: true-parameter forward dynamics at the sampled state and current.",
    ),
    (
        "bounds.samples",
        "fitting samples (sample i seeded by (seed, i))",
    ),
    (
        "bounds.validation_samples",
        "fresh samples the fits are validated on",
    ),
    ("bounds.seed", "seed of the fitting samples"),
    ("bounds.error_radius", "r: the domain |[e; de]| <= r"),
    (
        "bounds.eta_radius",
        "A: the current perturbation |eta| <= r_eta",
    ),
    (
        "bounds.time_start",
        "s: time window [time_start, time_start + one reference period)",
    ),
    (
        "bounds.s_min",
        "paper mode (zeta0 = xi0 = 0) is fitted and valid only for |[e; de]| >= s_min",
    ),
    (
        "bounds.mode",
        "\"full\" (zeta0, xi0 free; valid on the whole domain) or \"paper\" (zeta0 = xi0 = 0)",
    ),
    (
        "bounds.safety_factor",
        ">= 1: multiplies the fitted coefficients, visibly, before validation",
    ),
    (
        "bounds.lambda_samples",
        "random (theta, a) points for the sampled lambda estimate",
    ),
    (
        "bounds.sdp_margin",
        "kg m^2: margin added to the SDP's lambda before the independent eigenvalue/Cholesky re-check",
    ),
    (
        "tune",
        "rled tune: which gains it may move (in log space, within boxes) and its budget. The spec (gamma, eps0, q1, q2, [disturbance], [verify.distribution], [simulation] with its measurement and actuation, [plant]) is never changed.",
    ),
    (
        "tune.free",
        "zeta, xi, adaptation scale the lists in [gains]; also zeta0..zeta2, xi0..xi4, lambda_max",
    ),
    ("tune.rounds", "CMA-ES generations at most (--budget)"),
    (
        "tune.population",
        "CMA-ES population; 0: 4 + 3 ln(number of free gains)",
    ),
    (
        "tune.sigma",
        "initial step, a fraction of each box's log-width",
    ),
    (
        "tune.pool_samples",
        "Monte-Carlo samples 0.. scored from the start, beside the scenario's w and the witnesses found",
    ),
    (
        "tune.attack_every",
        "rounds between attacks of the falsifier on the incumbent",
    ),
    ("tune.attack_samples", "Monte-Carlo samples per attack"),
    ("tune.max_pool", "largest pool of disturbances"),
    ("tune.seed", "seed of the search"),
    (
        "tune.boxes",
        "[lower, upper] per free gain, both > 0 (default: the scenario's value x [0.01, 100]).",
    ),
    ("bounds.theta_min", "rad per joint (empty: 0)"),
    ("bounds.theta_max", "rad per joint (empty: 2 pi)"),
];

/// Keys that are optional and off by default: shown commented out after their table.
const OPTIONAL: &[(&str, &str)] = &[
    (
        "arm",
        "# model = \"two-link-vertical\"     # Remark 5's arm, a = [j1, j2, j3, d1, d2, g1, g2]; params_empty, params_loaded required",
    ),
    (
        "arm",
        "# model = \"urdf\"                  # a serial chain read from urdf = \"arm.urdf\" (relative to this file); a: 10 inertial parameters per link, friction per joint",
    ),
    (
        "arm",
        "# model = \"dh\"                    # a serial chain from a Denavit-Hartenberg table: convention and one [[arm.links]] per joint (examples/arm3_dh.toml)",
    ),
    (
        "arm",
        "# convention = \"standard\"         # dh: \"standard\" (distal: Rz(theta) Tz(d) Tx(a) Rx(alpha), frame i at the end of link i) or",
    ),
    (
        "arm",
        "#                                 #   \"modified\" (Craig: Rx(alpha) Tx(a) Rz(theta) Tz(d), row i holds a_(i-1), alpha_(i-1); frame i on joint i)",
    ),
    (
        "arm",
        "# gravity = [0.0, 0.0, -9.81]     # urdf, dh: m/s^2 in the base frame",
    ),
    (
        "arm",
        "# friction = [0.02, 0.02]         # urdf, dh: N m s/rad per joint (default: the URDF's damping; 0 for dh)",
    ),
    (
        "arm",
        "# payload_com = [0.0, 0.0, 0.0]   # urdf, dh: m, the point payload in the last link's frame (dh: frame N of the convention)",
    ),
    (
        "arm",
        "# rigid_inertias = true           # urdf, dh: every link inertia must be a rigid body's (triangle inequality); false for identified models",
    ),
    (
        "arm",
        "# [[arm.links]]                   # dh, base to tip: a (m), alpha (rad), d (m), theta_offset (rad, theta = q + theta_offset; default 0),",
    ),
    (
        "arm",
        "#                                 #   mass (kg), com (m, in the link's frame), inertia = [ixx, ixy, ixz, iyy, iyz, izz] (kg m^2, about the com),",
    ),
    (
        "arm",
        "#                                 #   limits = [lower, upper] (rad, optional), name (optional)",
    ),
    (
        "controller",
        "# bounds = \"bounds.json\"    # zeta, xi, lambda_max from `rled bounds` instead of [gains] (path relative to this file)",
    ),
    (
        "bounds",
        "# validation_seed = 7      # default: seed + 0x9E3779B97F4A7C15 (wrapping)",
    ),
    (
        "bounds",
        "# w_max = 1.005           # N m: largest |w| sampled (default: the [disturbance] peak)",
    ),
    (
        "tune",
        "# certify_seed = 42              # seed of the first certification on fresh samples (certification c: certify_seed + c); default: derived from verify.seed, printed by rled tune",
    ),
    ("tune.boxes", "# alpha1 = [1.0, 300.0]          # 1/s"),
    (
        "simulation",
        "# steady_from = 5.0        # s: start of the steady-state window (default: half the horizon)",
    ),
    (
        "simulation",
        "# eps0 = 0.1414           # eps0 of the spec (default: sqrt(2 eps / beta))",
    ),
    (
        "simulation.measurement",
        "# voltage_limit = [24.0, 24.0]   # V per motor, symmetric",
    ),
    (
        "verify.distribution",
        "# frequency_max_hz = 2000.0       # Hz: top of the oscillating families (default 2 / simulation.ts, past Nyquist, so aliasing about 1/ts is tested; below 1/ts the verdict holds for that band only)",
    ),
    (
        "verify.distribution",
        "# coulomb_max = [0.05, 0.02]     # N m per joint: each sample adds u coulomb_max (u uniform in [0, 1]) of friction the controller does not know",
    ),
    (
        "verify.distribution",
        "# [verify.distribution.motors]   # relative tolerances in [0, 1): per sample one deviation per constant, uniform in +-tolerance, for every motor",
    ),
    (
        "verify.distribution",
        "# resistance = 0.2               # R +- 20 % (winding temperature); likewise inductance, back_emf, torque_constant",
    ),
    (
        "simulation.measurement",
        "# encoder_counts = [4096, 4096]  # counts per joint revolution (0: exact): the controller reads q round(theta / q), q = 2 pi / counts",
    ),
    (
        "simulation.measurement",
        "# current_resolution = [0.01, 0.01]  # A: each current reading rounded to a multiple (0: exact)",
    ),
    (
        "simulation.measurement",
        "# current_noise = [0.005, 0.005] # A rms: white Gaussian noise on each current reading, fresh per sample instant",
    ),
    (
        "simulation.measurement",
        "# noise_seed = 0                 # seeds the current noise, mixed with each run's own w and payload",
    ),
    (
        "simulation.measurement",
        "# delay = 0.001                  # s, 0 <= delay <= ts, whole RK4 steps: the voltage computed at t_k acts from t_k + delay",
    ),
    (
        "verify.sensitivity",
        "# [verify.margins]               # the deployed loop's margins per design (rled verify --margins): the largest delay, the coarsest encoder and the largest motor deviation not falsified on the probe set",
    ),
    ("verify.sensitivity", "# enabled = true"),
    (
        "verify.sensitivity",
        "# deviation_max = 0.5            # largest relative deviation of R, L, K_e, K_N tested (every corner); bisection_steps = 5: a resolution of deviation_max / 32",
    ),
    (
        "verify.sensitivity",
        "# encoder_counts_min = 64        # coarsest encoder tested, counts/rev (a power of two); encoder_counts_max = 1048576",
    ),
    (
        "motors",
        "# [plant]                        # the real arm, where it differs from what the controller is given (absent: not at all)",
    ),
    (
        "motors",
        "# coulomb = [0.05, 0.02]         # N m per joint: Coulomb friction the controller does not know, coulomb dtheta / sqrt(dtheta^2 + coulomb_velocity^2)",
    ),
    (
        "motors",
        "# coulomb_velocity = 0.01        # rad/s: the transition velocity of that smooth sign",
    ),
    (
        "motors",
        "# [plant.motors]                 # the motors as they are, absolute values, keys of [motors] (a key left out: [motors]')",
    ),
    (
        "motors",
        "# resistance = [6.0, 7.12]       # Ohm: e.g. windings 20 % below Table 1's",
    ),
];

fn doc(path: &str) -> Option<&'static str> {
    DOCS.iter().find(|(k, _)| *k == path).map(|(_, d)| *d)
}

/// The default scenario as commented TOML.
pub fn default_scenario_toml() -> crate::Result<String> {
    let body = toml::to_string(&Scenario::default())?;
    let mut out = String::from(
        "# rled scenario: the paper's experiment (Ishii, Shen and Qu, section 5).\n\
         # Units are SI. Every key is optional: a key left out takes the value shown here.\n",
    );
    let mut table = String::new();
    let mut pending_optional: Option<String> = None;
    let mut seen: Vec<String> = Vec::new();
    let flush = |out: &mut String, t: &Option<String>| {
        if let Some(t) = t {
            for (tab, line) in OPTIONAL {
                if tab == t {
                    out.push_str(line);
                    out.push('\n');
                }
            }
        }
    };
    for line in body.lines() {
        let trimmed = line.trim();
        if let Some(name) = trimmed.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            flush(&mut out, &pending_optional);
            // The serialiser leaves out a parent table with no keys of its own; write its
            // header when it has documentation or optional keys to show.
            let mut parent = String::new();
            for part in name.split('.').take(name.split('.').count() - 1) {
                if !parent.is_empty() {
                    parent.push('.');
                }
                parent.push_str(part);
                let has_optional = OPTIONAL.iter().any(|(t, _)| *t == parent);
                if !seen.contains(&parent)
                    && (has_optional || doc(&parent).is_some())
                    && parent.contains('.')
                {
                    out.push('\n');
                    if let Some(d) = doc(&parent) {
                        out.push_str(&format!("# {d}\n"));
                    }
                    out.push_str(&format!("[{parent}]\n"));
                    flush(&mut out, &Some(parent.clone()));
                    seen.push(parent.clone());
                }
            }
            seen.push(name.to_string());
            table = name.to_string();
            pending_optional = Some(table.clone());
            out.push('\n');
            if let Some(d) = doc(&table) {
                out.push_str(&format!("# {d}\n"));
            }
            out.push_str(line);
            out.push('\n');
        } else if let Some((key, _)) = trimmed.split_once(" = ") {
            let path = if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            };
            match doc(&path) {
                Some(d) => out.push_str(&format!("{line:<48} # {d}\n")),
                None => {
                    out.push_str(line);
                    out.push('\n');
                }
            }
        } else if !trimmed.is_empty() {
            out.push_str(line);
            out.push('\n');
        }
    }
    flush(&mut out, &pending_optional);
    Ok(out)
}

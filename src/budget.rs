//! The resource budget: before any work, every command estimates what it is about to do
//! (RK4 stages per run and in total, trace rows, samples, search dimension, bytes held in
//! memory, threads) and refuses, with exit 2 and the field that drives the estimate, what
//! exceeds the limits below. `--force-large` lifts the limits for someone who means it;
//! it never lifts the two that protect the process itself (a run longer than 2⁵³ sampling
//! periods, more memory than the machine has), since those would crash, not just take long.
//! Below the limits, a job estimated to take more than [`ANNOUNCE_SECONDS`] prints its
//! estimate on stderr before it starts.
//!
//! Every command (and any new one) builds a [`Budget`], adds what it will run, and calls
//! [`Budget::finish`] before the work.

use crate::error::Error;
use rled_synth::error::num;

/// RK4 stages (derivative evaluations) of one closed-loop run: `4 · substeps · horizon / ts`.
pub const MAX_STAGES_PER_RUN: f64 = 1e9;
/// RK4 stages of a whole command (all runs together): about a day of one core for the
/// paper's arm.
pub const MAX_STAGES_TOTAL: f64 = 1e12;
/// Rows of a trace (`simulate --out`): `horizon / (ts · trace_every)`.
pub const MAX_TRACE_ROWS: f64 = 1e8;
/// Samples of one kind (Monte-Carlo samples, bounds samples, sensitivity samples).
pub const MAX_SAMPLES: f64 = 1e7;
/// Dimension of the worst-case search (CMA-ES keeps a dense covariance of this size²).
pub const MAX_SEARCH_DIMENSION: f64 = 2048.0;
/// Memory the command may hold, bytes (4 GiB).
pub const MAX_BYTES: f64 = 4.0 * 1024.0 * 1024.0 * 1024.0;
/// Worker threads per core.
pub const MAX_THREADS_PER_CORE: usize = 4;
/// Sampling periods of one run that can be counted exactly (never lifted).
pub const MAX_PERIODS: f64 = 9.007_199_254_740_992e15; // 2^53
/// Jobs estimated to take longer than this print their estimate on stderr, s.
pub const ANNOUNCE_SECONDS: f64 = 10.0;

/// Rough single-core cost of one RK4 stage, s, for an arm with `joints` joints (the
/// paper's closed-form arm, or a serial chain). From the user CPU time of `rled simulate
/// --ts 1e-4 --horizon 20` (8·10⁶ stages) on the development machine (shared, 2 cores):
/// the paper's arm 0.25 s, `examples/arm3.toml` 3.0 s, `examples/arm6.toml` 7.9 s. An
/// estimate, not a promise.
pub fn seconds_per_stage(joints: usize, chain: bool) -> f64 {
    if chain {
        // Forward dynamics of a chain (CRBA, Newton–Euler, Cholesky), about quadratic in N.
        1.7e-7 + 2.3e-8 * (joints * joints) as f64
    } else {
        3.0e-8
    }
}

/// One run shape: what fixes its number of RK4 stages, and the fields it comes from.
#[derive(Debug, Clone)]
pub struct RunShape<'a> {
    /// Simulated time, s, and its field.
    pub horizon: (f64, &'a str),
    /// Sampling period, s, and its field.
    pub ts: (f64, &'a str),
    /// RK4 steps per period, and its field.
    pub substeps: (usize, &'a str),
}

impl RunShape<'_> {
    /// Sampling periods.
    pub fn periods(&self) -> f64 {
        (self.horizon.0 / self.ts.0).round().max(1.0)
    }
    /// RK4 stages.
    pub fn stages(&self) -> f64 {
        4.0 * self.substeps.0 as f64 * self.periods()
    }
    /// The field most out of line with the paper's values (1 ms, 10 substeps, 10 s), and
    /// its value, for the message.
    fn culprit(&self) -> String {
        let r_h = self.horizon.0 / 10.0;
        let r_ts = 1e-3 / self.ts.0;
        let r_sub = self.substeps.0 as f64 / 10.0;
        if r_h >= r_ts && r_h >= r_sub {
            format!("{} = {}", self.horizon.1, num(self.horizon.0))
        } else if r_ts >= r_sub {
            format!("{} = {}", self.ts.1, num(self.ts.0))
        } else {
            format!("{} = {}", self.substeps.1, self.substeps.0)
        }
    }
    fn formula(&self) -> String {
        format!(
            "horizon / ts × substeps × 4 = {} s / {} s × {} × 4",
            num(self.horizon.0),
            num(self.ts.0),
            self.substeps.0
        )
    }
}

/// The estimate of one command, checked against the limits as it is built.
#[derive(Debug)]
pub struct Budget {
    command: String,
    force: bool,
    stages: f64,
    seconds: f64,
    bytes: f64,
    bytes_what: String,
    threads: usize,
}

/// `x <= limit`, false for NaN (a NaN estimate is refused).
fn within(x: f64, limit: f64) -> bool {
    x <= limit
}

fn sci(x: f64) -> String {
    if x.abs() < 1e4 && x == x.round() {
        format!("{x}")
    } else {
        format!("{x:.2e}")
    }
}

/// Cores available to this process.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Parse a thread count as `--threads` does (a whole number ≥ 1).
pub fn parse_thread_count(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err("must be a whole number >= 1 (worker threads)".into()),
    }
}

impl Budget {
    /// A budget for `command` (`"verify"`, …); `force` is `--force-large`.
    pub fn new(command: &str, force: bool) -> Self {
        Budget {
            command: command.to_string(),
            force,
            stages: 0.0,
            seconds: 0.0,
            bytes: 0.0,
            bytes_what: String::new(),
            threads: 1,
        }
    }

    fn limit(&self, field: &str, noun: &str, estimate: f64, limit: f64) -> crate::Result<()> {
        if !self.force && !within(estimate, limit) {
            return Err(Error::setting(
                field,
                format!(
                    "{} {noun}, more than the limit {} (see `Limits` in the README); reduce it, or pass --force-large if you mean it",
                    sci(estimate),
                    sci(limit)
                ),
            ));
        }
        Ok(())
    }

    /// A count of `noun` (`field` names the setting that drives it).
    pub fn count(&mut self, field: &str, noun: &str, n: f64) -> crate::Result<()> {
        self.limit(field, noun, n, MAX_SAMPLES)
    }

    /// The worker threads: `--threads` (`flag`), else `RAYON_NUM_THREADS`, else the cores.
    /// A malformed `RAYON_NUM_THREADS` is refused like a malformed `--threads`; more than
    /// [`MAX_THREADS_PER_CORE`] × the cores is refused unless forced.
    pub fn threads(&mut self, flag: Option<usize>) -> crate::Result<usize> {
        let env =
            match std::env::var_os("RAYON_NUM_THREADS") {
                None => None,
                Some(v) => {
                    let text = v.to_string_lossy().into_owned();
                    Some(parse_thread_count(&text).map_err(|why| {
                        Error::input("RAYON_NUM_THREADS", format!("{text:?}"), why)
                    })?)
                }
            };
        let (field, n) = match (flag, env) {
            (Some(n), _) => ("--threads", n),
            (None, Some(n)) => ("RAYON_NUM_THREADS", n),
            (None, None) => ("", cores()),
        };
        let max = MAX_THREADS_PER_CORE * cores();
        if !self.force && n > max {
            return Err(Error::input(
                field,
                n,
                format!(
                    "more than {MAX_THREADS_PER_CORE} × the {} cores of this machine ({max}); pass --force-large if you mean it",
                    cores()
                ),
            ));
        }
        self.threads = n.max(1);
        Ok(n)
    }

    /// A count of samples (`field` names the setting).
    pub fn samples(&mut self, field: &str, n: f64) -> crate::Result<()> {
        self.limit(field, "samples", n, MAX_SAMPLES)
    }

    /// `count` runs of shape `run` on an arm with `joints` joints (`chain`: a serial chain).
    /// Checks the stages of one run, then adds them to the total.
    pub fn runs(
        &mut self,
        run: &RunShape<'_>,
        count: f64,
        joints: usize,
        chain: bool,
    ) -> crate::Result<()> {
        let periods = run.horizon.0 / run.ts.0;
        let stages = run.stages();
        if !self.force && !within(stages, MAX_STAGES_PER_RUN) {
            return Err(Error::setting(
                run.culprit(),
                format!(
                    "one run needs {} RK4 stages ({}), more than the limit {} (see `Limits` in the README); reduce it, or pass --force-large if you mean it",
                    sci(stages),
                    run.formula(),
                    sci(MAX_STAGES_PER_RUN)
                ),
            ));
        }
        if !within(periods, MAX_PERIODS) {
            return Err(Error::setting(
                run.culprit(),
                format!(
                    "{} sampling periods per run (horizon / ts = {} s / {} s) cannot be simulated (the limit, even with --force-large, is 2^53)",
                    sci(periods),
                    num(run.horizon.0),
                    num(run.ts.0)
                ),
            ));
        }
        // The stage grid of one period: reference and disturbance at 2·substeps + 1 times.
        let grid = (2.0 * run.substeps.0 as f64 + 1.0) * joints as f64 * 3.0 * 8.0;
        self.hold(run.substeps.1, "the per-period stage grid", grid)?;
        self.stages += stages * count;
        self.seconds += stages * count * seconds_per_stage(joints, chain);
        Ok(())
    }

    /// A trace of `rows` rows of `columns` values (`field` drives the row count).
    pub fn trace(&mut self, field: &str, rows: f64, columns: usize) -> crate::Result<()> {
        self.limit(field, "trace rows", rows, MAX_TRACE_ROWS)?;
        // Eight bytes per value in memory, about 24 more as CSV text.
        self.hold(field, "the trace", rows * columns as f64 * 32.0)
    }

    /// A search of `dimension` unknowns (`field` drives it).
    pub fn search_dimension(&mut self, field: &str, dimension: f64) -> crate::Result<()> {
        self.limit(
            field,
            "unknowns in the worst-case search",
            dimension,
            MAX_SEARCH_DIMENSION,
        )?;
        // CMA-ES: covariance and its eigenvectors.
        self.hold(field, "the search", 2.0 * dimension * dimension * 8.0)
    }

    /// `bytes` held at once for `what` (`field` drives it).
    pub fn hold(&mut self, field: &str, what: &str, bytes: f64) -> crate::Result<()> {
        self.bytes += bytes;
        if !self.force && !within(self.bytes, MAX_BYTES) {
            return Err(Error::setting(
                field,
                format!(
                    "{what} would need {} of memory, more than the limit {} (see `Limits` in the README); reduce it, or pass --force-large if you mean it",
                    human_bytes(self.bytes),
                    human_bytes(MAX_BYTES)
                ),
            ));
        }
        if !within(self.bytes, physical_memory()) {
            return Err(Error::setting(
                field,
                format!(
                    "{what} would need {} of memory; this machine has {} (not lifted by --force-large)",
                    human_bytes(self.bytes),
                    human_bytes(physical_memory())
                ),
            ));
        }
        if self.bytes_what.is_empty() {
            self.bytes_what = what.to_string();
        }
        Ok(())
    }

    /// Other work of about `seconds` on one core.
    pub fn add_seconds(&mut self, seconds: f64) {
        self.seconds += seconds;
    }

    /// RK4 stages estimated so far.
    pub fn stages(&self) -> f64 {
        self.stages
    }

    /// Estimated wall time on the chosen threads, s.
    pub fn seconds(&self) -> f64 {
        self.seconds / self.threads.min(cores()).max(1) as f64
    }

    /// Check the totals; the line that announces a long job's estimate, if it is long.
    pub fn check(&self, field: &str) -> crate::Result<Option<String>> {
        self.limit(
            field,
            &format!("RK4 stages in all for `rled {}`", self.command),
            self.stages,
            MAX_STAGES_TOTAL,
        )?;
        let t = self.seconds();
        Ok((t > ANNOUNCE_SECONDS).then(|| {
            format!(
                "rled {}: estimated run time {} ({} RK4 stages on {} threads)",
                self.command,
                human_seconds(t),
                sci(self.stages),
                self.threads.min(cores()).max(1)
            )
        }))
    }

    /// [`Budget::check`], printing the announcement on stderr (the command line's way).
    pub fn finish(&self, field: &str) -> crate::Result<()> {
        if let Some(line) = self.check(field)? {
            eprintln!("{line}");
        }
        Ok(())
    }
}

/// `12 s`, `3.4 min`, `2.1 h`, `5.0 days`.
pub fn human_seconds(t: f64) -> String {
    if t < 90.0 {
        format!("about {t:.0} s")
    } else if t < 5400.0 {
        format!("about {:.1} min", t / 60.0)
    } else if t < 172_800.0 {
        format!("about {:.1} h", t / 3600.0)
    } else {
        format!("about {:.1} days", t / 86_400.0)
    }
}

fn human_bytes(b: f64) -> String {
    if b < 1024.0 * 1024.0 {
        format!("{:.0} KiB", b / 1024.0)
    } else if b < 1024.0 * 1024.0 * 1024.0 {
        format!("{:.0} MiB", b / (1024.0 * 1024.0))
    } else {
        format!("{:.1} GiB", b / (1024.0 * 1024.0 * 1024.0))
    }
}

/// Physical memory (Linux `/proc/meminfo`; elsewhere treated as unbounded).
fn physical_memory() -> f64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::INFINITY, |kb| kb * 1024.0)
}

/// The arm's joints and whether it is a serial chain (for the cost per stage).
pub fn arm_size(s: &crate::scenario::Scenario) -> (usize, bool) {
    use crate::scenario::ArmModel;
    match s.arm.model {
        ArmModel::TwoLinkHorizontal | ArmModel::TwoLinkVertical => (2, false),
        ArmModel::Urdf | ArmModel::Dh => (s.chain_joints().unwrap_or(7), true),
    }
}

/// The shape of the scenario's own run (`[simulation]`).
pub fn scenario_run(s: &crate::scenario::Scenario) -> RunShape<'static> {
    RunShape {
        horizon: (s.simulation.horizon, "simulation.horizon"),
        ts: (s.simulation.ts, "simulation.ts"),
        substeps: (s.simulation.substeps, "simulation.substeps"),
    }
}

/// One closed-loop run of a validated scenario (`rled simulate`), with a trace if `trace`.
pub fn simulation(b: &mut Budget, s: &crate::scenario::Scenario, trace: bool) -> crate::Result<()> {
    let (joints, chain) = arm_size(s);
    let run = scenario_run(s);
    b.runs(&run, 1.0, joints, chain)?;
    if trace {
        let rows = run.periods() / s.simulation.trace_every as f64 + 1.0;
        // t, e, ė, I, η, v, w per joint, and RAL's estimate.
        let columns = 1 + 6 * joints + if chain { 11 * joints } else { 7 };
        let field = format!(
            "{} (trace rows = horizon / (ts × simulation.trace_every = {}))",
            run.culprit(),
            s.simulation.trace_every
        );
        b.trace(&field, rows, columns)?;
    }
    Ok(())
}

/// The replays of `rled report`: one traced run (a row per period) per `(horizon, ts,
/// substeps)`.
pub fn replays(
    b: &mut Budget,
    s: &crate::scenario::Scenario,
    runs: &[(f64, f64, usize)],
) -> crate::Result<()> {
    let (joints, chain) = arm_size(s);
    for &(horizon, ts, substeps) in runs {
        let run = RunShape {
            horizon: (horizon, "the witness's horizon"),
            ts: (ts, "the witness's ts"),
            substeps: (substeps, "the witness's substeps"),
        };
        b.runs(&run, 1.0, joints, chain)?;
        b.trace(&run.culprit(), run.periods() + 1.0, 1 + 17 * joints)?;
    }
    Ok(())
}

/// `rled bounds` of a validated scenario.
pub fn bounds(b: &mut Budget, s: &crate::scenario::Scenario) -> crate::Result<()> {
    let st = &s.bounds;
    let (joints, chain) = arm_size(s);
    for (field, n) in [
        ("bounds.samples", st.samples),
        ("bounds.validation_samples", st.validation_samples),
        ("bounds.lambda_samples", st.lambda_samples),
    ] {
        b.samples(field, n as f64)?;
        // Points of every fit (ζ, ξ per law and mode) are kept.
        b.hold(field, "the samples", n as f64 * 512.0)?;
    }
    // About 10 µs per sample and law on one core for the paper's arm (100 000 samples in
    // under 2 s on two cores); a chain costs its forward dynamics more.
    let per = 1e-5 * seconds_per_stage(joints, chain) / seconds_per_stage(2, false);
    b.add_seconds((st.samples + st.validation_samples + st.lambda_samples) as f64 * per);
    Ok(())
}

/// `rled verify` of a validated scenario: `monte_carlo` samples run here (`None` for
/// `rled merge`, whose rows are given; a shard's count for `--shard`), and the finishing
/// phase (search, validation, sensitivity) if `finishing`.
pub fn verification(
    b: &mut Budget,
    s: &crate::scenario::Scenario,
    monte_carlo: Option<u64>,
    finishing: bool,
) -> crate::Result<()> {
    let v = &s.verify;
    let (joints, chain) = arm_size(s);
    let n = v.sample_count() as f64;
    let n_field = if v.violation_rate.is_some() {
        "verify.violation_rate (the k = 0 sample size for it)"
    } else {
        "verify.samples"
    };
    b.samples(n_field, n)?;
    b.samples("verify.sensitivity.samples", v.sensitivity.samples as f64)?;
    let designs: f64 = v
        .controllers
        .iter()
        .map(|c| if c.has_gamma() { v.gammas.len() } else { 1 })
        .sum::<usize>() as f64;
    let gamma_designs: f64 =
        v.controllers.iter().filter(|c| c.has_gamma()).count() as f64 * v.gammas.len() as f64;
    let sim = &s.simulation;
    let d = &v.distribution;
    let run = RunShape {
        horizon: (d.run_horizon(), "verify.distribution.horizon + tail"),
        ts: (sim.ts, "simulation.ts"),
        substeps: (sim.substeps, "simulation.substeps"),
    };
    let fine_sub = sim.substeps.saturating_mul(2);
    let fine = RunShape {
        substeps: (fine_sub, "simulation.substeps"),
        ..run.clone()
    };
    // The rows kept in memory: one per sample and design.
    b.hold(
        n_field,
        "the Monte-Carlo rows",
        n * designs * (256.0 + 24.0 * joints as f64),
    )?;
    if let Some(mc) = monte_carlo {
        let per_run = if v.dissipation { 2.0 } else { 1.0 };
        b.runs(&run, mc as f64 * designs * per_run, joints, chain)?;
    }
    if !finishing {
        return Ok(());
    }
    let samples = v.sample_count();
    let search = &v.search;
    let levels = search.energy_levels.len() as f64;
    if search.enabled && gamma_designs > 0.0 {
        let max_seg = search.segments.iter().copied().max().unwrap_or(0) as f64;
        b.search_dimension(
            "verify.search.segments",
            joints as f64 * max_seg + f64::from(u8::from(search.payload)),
        )?;
        b.hold(
            "verify.search.population",
            "the search's population",
            search.population as f64 * (joints as f64 * max_seg + 1.0) * 8.0,
        )?;
        let pop = search.population.max(1) as f64;
        let gens = (search.evaluations_per_stage as f64 / pop).ceil();
        // Per level: the starts (the scenario's w at each corner of the plant's deviation
        // box, the worst samples, a constant), the CMA-ES stages, and at most the
        // adjoint-free gradient refiner's budget (whole steps within `stages ×
        // evaluations_per_stage` runs), and the frequency stage.
        let refine_stages = rled_verify::worst::REFINE.map_or(0, |r| r.stages);
        let refine = refine_stages as f64 * search.evaluations_per_stage as f64;
        let corners = d.deviation_vertices().len() as f64;
        let evals = levels
            * (search.starts as f64
                + corners
                + 1.0
                + search.segments.len() as f64 * gens * pop
                + refine
                + rled_verify::worst::frequency_runs(search) as f64);
        b.count(
            "verify.search.evaluations_per_stage",
            "search runs per design",
            evals,
        )?;
        b.runs(&run, gamma_designs * evals, joints, chain)?;
    }
    // Candidates (run, and again with twice the substeps) and the gain's lower bound.
    let candidates = gamma_designs * (1.0 + v.validate.min(samples as usize) as f64 + levels);
    b.runs(&run, candidates + designs, joints, chain)?;
    b.runs(&fine, candidates + designs, joints, chain)?;
    let nominal = RunShape {
        substeps: (fine_sub, "simulation.substeps"),
        ..scenario_run(s)
    };
    b.runs(&nominal, 2.0 * designs, joints, chain)?;
    // Sensitivity: the probes at every listed ts (and the samples there), and the
    // bisection in [ts_min, ts_max], counted at the dearer of its ends; each re-run with
    // the substeps it takes there (`TestSystem::substeps_at`).
    if gamma_designs > 0.0 {
        let t = &v.sensitivity;
        let probes = 1.0 + levels + t.probes.min(samples as usize) as f64;
        let quantum = rled_verify::system::delay_quantum(
            sim.measurement.delay_steps(sim.ts, sim.substeps),
            sim.substeps,
        );
        let sub_at =
            |ts: f64| rled_verify::system::rerun_substeps((sim.ts, sim.substeps), quantum, ts);
        let at = |b: &mut Budget, ts: f64, field: &str, count: f64| {
            let r = RunShape {
                ts: (ts, field),
                substeps: (sub_at(ts), "simulation.substeps"),
                ..run.clone()
            };
            let f = RunShape {
                ts: (ts, field),
                substeps: (2 * sub_at(ts), "simulation.substeps"),
                ..fine.clone()
            };
            b.runs(&r, gamma_designs * count, joints, chain)?;
            b.runs(&f, gamma_designs * probes, joints, chain)
        };
        for (i, &ts) in t.ts.iter().enumerate() {
            let field = format!("verify.sensitivity.ts[{i}]");
            at(b, ts, &field, probes + t.samples as f64)?;
        }
        let steps = 2.0 + t.bisection_steps as f64;
        b.count(
            "verify.sensitivity.bisection_steps",
            "bisection runs per design",
            steps * probes,
        )?;
        let stages = |ts: f64| sub_at(ts) as f64 / ts;
        if stages(t.ts_min) >= stages(t.ts_max) {
            at(b, t.ts_min, "verify.sensitivity.ts_min", steps * probes)?;
        } else {
            at(b, t.ts_max, "verify.sensitivity.ts_max", steps * probes)?;
        }
        // Margins: per axis both ends and a bisection to its grid, each probe once (a
        // violation again with twice the substeps, counted as if all violated); the
        // motors' deviation at its 16 corners.
        let m = &v.margins;
        if m.enabled {
            let log2 = |n: f64| n.max(1.0).log2().ceil();
            let delay = 2.0 + log2(sim.substeps as f64);
            let encoder = 2.0
                + log2(
                    (m.encoder_counts_max.trailing_zeros() - m.encoder_counts_min.trailing_zeros())
                        as f64,
                );
            let deviation = 1.0 + 16.0 * (1.0 + m.bisection_steps as f64);
            let per_probe = delay + encoder + deviation;
            b.count(
                "verify.margins.bisection_steps",
                "margin runs per design",
                per_probe * probes,
            )?;
            b.runs(&run, gamma_designs * per_probe * probes, joints, chain)?;
            b.runs(&fine, gamma_designs * per_probe * probes, joints, chain)?;
        }
    }
    Ok(())
}

/// One batch of `rled reproduce`'s closed-loop runs: `count` runs of the scenario's
/// horizon and substeps at sampling period `ts`, traced at every sample instant if
/// `traced` (the traces of all batches are held together until the figures are drawn).
#[derive(Debug, Clone, Copy)]
pub struct Batch {
    /// Sampling period, s.
    pub ts: f64,
    /// Runs.
    pub count: usize,
    /// A trace row per sample instant.
    pub traced: bool,
}

/// `rled reproduce` of a validated scenario: `bounds`, the closed-loop `batches` (§5 and the
/// γ sweep), and a whole `verify` pass with the scenario's (already reduced) settings.
pub fn reproduction(
    b: &mut Budget,
    s: &crate::scenario::Scenario,
    batches: &[Batch],
) -> crate::Result<()> {
    bounds(b, s)?;
    let (joints, chain) = arm_size(s);
    let mut rows = 0.0;
    for batch in batches {
        let run = RunShape {
            ts: (batch.ts, "the reproduction's ts"),
            ..scenario_run(s)
        };
        b.runs(&run, batch.count as f64, joints, chain)?;
        if batch.traced {
            rows += batch.count as f64 * (run.periods() + 1.0);
        }
    }
    // t, e, ė, I, η, v, w per joint, and RAL's estimate, as for `simulate`.
    let columns = 1 + 6 * joints + if chain { 11 * joints } else { 7 };
    b.trace(
        "simulation.horizon (the traces of the §5 runs: a row per sample instant)",
        rows,
        columns,
    )?;
    verification(b, s, Some(s.verify.sample_count()), true)
}

/// `rled tune` for the design scenarios `designs` (one per sampling period, controller and
/// γ, each from `crate::tuning::design_scenario`): per design, at most `tune.rounds` rounds
/// of CMA-ES candidates scored on a pool of up to `tune.max_pool` disturbances, an attack
/// (Monte Carlo with `tune.attack_samples` samples and the worst-case search) every
/// `tune.attack_every` rounds, and full verifications: the starting gains', a selection
/// verify and a certification after each attack that finds nothing (counted for every
/// attack, the worst case) and the final certification.
/// Memory is held one design at a time, so it is counted once.
pub fn tuning(
    b: &mut Budget,
    designs: &[crate::scenario::Scenario],
    t: &crate::tune_settings::TuneSettings,
) -> crate::Result<()> {
    let Some(first) = designs.first() else {
        return Ok(());
    };
    let free = |s: &crate::scenario::Scenario| {
        t.free_gains(s.controller.kind, &s.gains)
            .map_or(1, |f| f.len().max(1))
    };
    let lambda = if t.population > 0 {
        t.population
    } else {
        let n = free(first) as f64;
        4 + (3.0 * n.ln()).floor() as usize
    };
    let attacks = t.rounds.div_ceil(t.attack_every.max(1)) as f64;
    // The pool's fixed part (the scenario's w at its payload, at the range's two ends and
    // at the other corners of the plant's deviation box; the pool samples) and one slot.
    let corners = first.verify.distribution.deviation_vertices().len() as f64 - 1.0;
    let pool = (t.max_pool as f64).max(4.0 + corners + t.pool_samples as f64);
    b.count(
        "tune.rounds × (tune.population + 1) × tune.max_pool",
        "pool runs per design",
        t.rounds as f64 * (lambda as f64 + 1.0) * pool,
    )?;
    b.count("tune.attack_samples", "samples", t.attack_samples as f64)?;
    let bytes = b.bytes;
    let attacks = attacks.max(1.0);
    for (i, s) in designs.iter().enumerate() {
        let (joints, chain) = arm_size(s);
        let d = &s.verify.distribution;
        let run = RunShape {
            horizon: (d.run_horizon(), "verify.distribution.horizon + tail"),
            ts: (s.simulation.ts, "simulation.ts"),
            substeps: (s.simulation.substeps, "simulation.substeps"),
        };
        b.runs(
            &run,
            t.rounds as f64 * (lambda as f64 + 1.0) * pool,
            joints,
            chain,
        )?;
        // The attacks: a verification with the attack's samples and no sensitivity.
        let mut attack = s.clone();
        attack.verify = rled_verify::tune::attack_settings(&s.verify, t.attack_samples);
        let (stages, seconds) = (b.stages, b.seconds);
        verification(b, &attack, Some(t.attack_samples), true)?;
        b.repeat_since(stages, seconds, attacks - 1.0);
        let (stages, seconds) = (b.stages, b.seconds);
        verification(b, s, Some(s.verify.sample_count()), true)?;
        b.repeat_since(stages, seconds, 2.0 * attacks + 1.0);
        if i + 1 < designs.len() {
            // The next design reuses this one's memory.
            b.bytes = bytes;
        }
    }
    Ok(())
}

impl Budget {
    /// Count the work added since the totals were (`stages`, `seconds`) `times` more times.
    fn repeat_since(&mut self, stages: f64, seconds: f64, times: f64) {
        self.stages += (self.stages - stages) * times;
        self.seconds += (self.seconds - seconds) * times;
    }
}

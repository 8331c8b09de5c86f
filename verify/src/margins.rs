//! The deployed loop's margins (`verify.margins`): the largest computation delay, the
//! coarsest encoder and the largest deviation of the motors' constants at which the
//! falsifier's probes find no violation, each by bisection on a grid with everything
//! else as the scenario has it. Like the sampling-rate sensitivity, a margin is a
//! statement about the probe set (the scenario's `w`, the search's best per level, the
//! worst Monte-Carlo samples), not about the whole distribution, and it assumes that a
//! more demanding value never passes where a milder one fails.

use crate::families::Deviation;
use crate::lanes::Exec;
use crate::mc::{MarginSettings, validate_candidates_with};
use crate::report::{MarginAxis, MarginRow, MarginsReport, Probe};
use crate::settings::LoopOverride;
use crate::sim::Outcome;
use crate::system::TestSystem;

/// One axis: a grid of `steps + 1` values, index 0 the mildest, and what a run at index `i`
/// changes.
struct Grid<'a> {
    quantity: &'static str,
    unit: &'static str,
    meaning: String,
    steps: usize,
    value: &'a dyn Fn(usize) -> f64,
    /// The probes and the override of the runs at index `i`.
    runs: &'a dyn Fn(usize) -> (Vec<Probe>, LoopOverride),
}

/// Every corner of `±s` on the four motor constants, Coulomb friction as the probe has it.
fn motor_corners(p: &Probe, s: f64) -> Vec<Probe> {
    let corners = if s == 0.0 { 1 } else { 16u32 };
    (0..corners)
        .map(|bits| {
            let mut motors = [0.0; 4];
            for (k, m) in motors.iter_mut().enumerate() {
                *m = if bits >> k & 1 == 1 { -s } else { s };
            }
            let deviation = Deviation {
                motors,
                coulomb: p.deviation.coulomb,
            };
            Probe {
                source: format!("{}, plant deviation {}", p.source, deviation.describe()),
                deviation,
                ..p.clone()
            }
        })
        .collect()
}

/// The margins of one design on `probes` (its sampling period and substeps as specified).
pub fn margins_in(
    sys: &dyn TestSystem,
    ms: &MarginSettings,
    probes: &[Probe],
    exec: &Exec,
) -> MarginsReport {
    let (ts, substeps) = sys.sampling();
    let plain = |o: LoopOverride| (probes.to_vec(), o);

    let delay_value = |j: usize| j as f64 / substeps as f64 * ts;
    let delay_runs = |j: usize| {
        plain(LoopOverride {
            delay_fraction: Some(j as f64 / substeps as f64),
            ..LoopOverride::default()
        })
    };
    let (lo, hi) = (
        ms.encoder_counts_min.trailing_zeros() as usize,
        ms.encoder_counts_max.trailing_zeros() as usize,
    );
    let counts = |i: usize| 1i64 << (hi - i);
    let encoder_value = |i: usize| counts(i) as f64;
    let encoder_runs = |i: usize| {
        plain(LoopOverride {
            encoder_counts: Some(counts(i)),
            ..LoopOverride::default()
        })
    };
    let cells = 1usize << ms.bisection_steps;
    let deviation_value = |i: usize| i as f64 / cells as f64 * ms.deviation_max;
    let deviation_runs = |i: usize| {
        let s = deviation_value(i);
        let ps = probes.iter().flat_map(|p| motor_corners(p, s)).collect();
        (ps, LoopOverride::default())
    };

    let grids = [
        Grid {
            quantity: "delay",
            unit: "s",
            meaning: format!(
                "the computation delay S in [0, ts] on the RK4 grid of ts / {substeps}, replacing simulation.measurement.delay"
            ),
            steps: substeps,
            value: &delay_value,
            runs: &delay_runs,
        },
        Grid {
            quantity: "encoder_counts",
            unit: "counts/rev",
            meaning: "encoders of 2^k counts per revolution on every joint, replacing simulation.measurement.encoder_counts".into(),
            steps: hi - lo,
            value: &encoder_value,
            runs: &encoder_runs,
        },
        Grid {
            quantity: "motor_deviation",
            unit: "relative",
            meaning: "R, L, K_e and K_N of every motor off by ±s relative to the plant's, at all 16 corners, in place of the run's own deviation".into(),
            steps: cells,
            value: &deviation_value,
            runs: &deviation_runs,
        },
    ];
    MarginsReport {
        probes: probes.iter().map(|p| p.source.clone()).collect(),
        axes: grids
            .iter()
            .map(|g| bisect(sys, g, ts, substeps, exec))
            .collect(),
    }
}

/// The most demanding index not falsified, by bisection: the most demanding end first
/// (a design that passes there needs no more runs), then the mildest, then halving.
fn bisect(sys: &dyn TestSystem, g: &Grid<'_>, ts: f64, substeps: usize, exec: &Exec) -> MarginAxis {
    let mut tested: Vec<MarginRow> = Vec::new();
    let mut at = |i: usize| -> bool {
        let (probes, overrides) = (g.runs)(i);
        let cs = validate_candidates_with(sys, &probes, ts, substeps, overrides, exec);
        let diverged = cs
            .iter()
            .any(|c| c.margin.is_none() && c.outcome == Outcome::Diverged);
        let row = MarginRow {
            value: (g.value)(i),
            falsified: cs.iter().any(|c| c.counter_example),
            gamma_eff_max: cs.iter().map(|c| c.gamma_eff).fold(0.0, f64::max),
            margin_max: (!diverged).then(|| {
                cs.iter()
                    .filter_map(|c| c.margin)
                    .fold(f64::NEG_INFINITY, f64::max)
            }),
        };
        let f = row.falsified;
        tested.push(row);
        f
    };
    let (tolerated, falsified_at) = if !at(g.steps) {
        (Some(g.steps), None)
    } else if at(0) {
        (None, Some(0))
    } else {
        let (mut a, mut b) = (0, g.steps);
        while b - a > 1 {
            let mid = a + (b - a) / 2;
            if at(mid) {
                b = mid;
            } else {
                a = mid;
            }
        }
        (Some(a), Some(b))
    };
    // The grid's step at the answer (the encoder's grid is geometric).
    let k = falsified_at.unwrap_or(g.steps).max(1);
    MarginAxis {
        quantity: g.quantity.into(),
        unit: g.unit.into(),
        meaning: g.meaning.clone(),
        range: [(g.value)(0), (g.value)(g.steps)],
        resolution: ((g.value)(k) - (g.value)(k - 1)).abs(),
        tolerated: tolerated.map(|i| (g.value)(i)),
        falsified_at: falsified_at.map(|i| (g.value)(i)),
        tested,
    }
}

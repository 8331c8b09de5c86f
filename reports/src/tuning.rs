//! Figures of a `rled tune` result: the objective against the round, the distribution of
//! `γ_eff` with the given and the tuned gains, the scenario's own run with both, and the
//! γ frontier. Drawn from data handed in (the command replays the runs).

use crate::figure::{Figure, LinePlot, Series, YScale};
use crate::paper::{NamedFigure, ts_label};
use rled_verify::Trace;

/// One tuned design, as data.
#[derive(Debug)]
pub struct TunedDesign<'a> {
    /// File-name id, e.g. `rbl-0.3` (with a `ts…-` prefix in a frontier).
    pub id: String,
    /// Name in titles, e.g. `RBL, γ = 0.3, ts = 1 ms`.
    pub name: String,
    /// `γ` of the spec.
    pub gamma: f64,
    /// `(round, objective)` of the incumbent.
    pub objective: Vec<(usize, f64)>,
    /// `γ_eff` of every Monte-Carlo sample with the given gains.
    pub gamma_eff_start: Vec<f64>,
    /// The same with the tuned gains.
    pub gamma_eff_tuned: Vec<f64>,
    /// The scenario's own run with the given gains (trace).
    pub run_start: &'a Trace,
    /// The same with the tuned gains.
    pub run_tuned: &'a Trace,
}

fn col(t: &Trace, name: &str) -> Vec<f64> {
    t.column(name).unwrap_or_default()
}

/// The empirical distribution function of the positive values (`γ_eff = 0` means the
/// run stayed within ε0 and has no place on a log axis).
fn ecdf(label: &str, v: &[f64]) -> Series {
    let mut x: Vec<f64> = v
        .iter()
        .copied()
        .filter(|g| *g > 0.0 && g.is_finite())
        .collect();
    x.sort_by(f64::total_cmp);
    let n = v.len().max(1) as f64;
    let zeros = v.len() - x.len();
    // A staircase: the fraction jumps at each sample.
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for (i, &g) in x.iter().enumerate() {
        xs.extend([g, g]);
        ys.extend([(zeros + i) as f64 / n, (zeros + i + 1) as f64 / n]);
    }
    let label = if zeros > 0 {
        format!("{label} ({zeros} of {} runs at γ_eff = 0)", v.len())
    } else {
        label.to_string()
    };
    Series::line(label, xs, ys)
}

/// The figures of one design.
pub fn design_figures(d: &TunedDesign<'_>) -> Vec<NamedFigure> {
    let mut out = vec![
        NamedFigure {
            stem: format!("tune-{}-objective", d.id),
            caption: format!(
                "Objective of the incumbent against the round, {}: max over the pool of (γ_eff − γ)/γ plus the penalties; below 0 every pool run meets the spec. A step up is the pool growing by a witness.",
                d.name
            ),
            figure: {
                let mut p = LinePlot::new(
                    format!("Tuning objective: {}", d.name),
                    "round",
                    "objective (incumbent)",
                    vec![Series::points(
                        "incumbent",
                        d.objective.iter().map(|(r, _)| *r as f64).collect(),
                        d.objective.iter().map(|(_, o)| *o).collect(),
                    )],
                );
                p.hlines = vec![(0.0, "spec met on the pool".into())];
                Figure::Line(p)
            },
        },
        NamedFigure {
            stem: format!("tune-{}-gamma-eff", d.id),
            caption: format!(
                "Empirical distribution of γ_eff over the Monte-Carlo samples of the final verify, given gains against tuned gains, {}; the spec holds for a run iff γ_eff ≤ γ. Runs with γ_eff = 0 (‖z‖ never above ε0) start the curves above 0.",
                d.name
            ),
            figure: {
                let mut p = LinePlot::new(
                    format!("γ_eff, given vs tuned gains: {}", d.name),
                    "γ_eff",
                    "fraction of samples ≤ γ_eff",
                    vec![
                        ecdf("given gains", &d.gamma_eff_start),
                        ecdf("tuned gains", &d.gamma_eff_tuned),
                    ],
                );
                p.vlines = vec![(d.gamma, format!("γ = {}", d.gamma))];
                p.log_x = true;
                p.y_scale = YScale::Linear;
                Figure::Line(p)
            },
        },
    ];
    let n = d
        .run_start
        .columns
        .iter()
        .filter(|c| c.starts_with('e') && c[1..].parse::<usize>().is_ok())
        .count();
    for (prefix, what, unit, stem) in [
        ("e", "Position errors", "e [rad]", "position"),
        ("v", "Input voltages", "v [V]", "voltage"),
    ] {
        let mut series = Vec::new();
        for (label, tr) in [("given", d.run_start), ("tuned", d.run_tuned)] {
            let t = col(tr, "t");
            for i in 1..=n {
                series.push(Series::line(
                    format!("{prefix}{i}, {label} gains"),
                    t.clone(),
                    col(tr, &format!("{prefix}{i}")),
                ));
            }
        }
        out.push(NamedFigure {
            stem: format!("tune-{}-{stem}", d.id),
            caption: format!(
                "{what} on the scenario's own disturbance, given and tuned gains, {}.",
                d.name
            ),
            figure: Figure::Line(LinePlot::new(
                format!("{what}: {}", d.name),
                "time t [s]",
                unit,
                series,
            )),
        });
    }
    out
}

/// One row of the γ frontier.
#[derive(Debug, Clone)]
pub struct FrontierPoint {
    /// Sampling period, s.
    pub ts: f64,
    /// Controller name.
    pub controller: String,
    /// Smallest γ not falsified with the given gains.
    pub start_gamma: Option<f64>,
    /// Smallest γ not falsified with tuned gains.
    pub tuned_gamma: Option<f64>,
}

/// The smallest γ not falsified against the sampling period, per controller, for the
/// given and the tuned gains (a missing point: every γ tried was falsified).
pub fn frontier_figure(rows: &[FrontierPoint]) -> Option<NamedFigure> {
    if rows.is_empty() {
        return None;
    }
    let mut controllers: Vec<&str> = rows.iter().map(|r| r.controller.as_str()).collect();
    controllers.dedup();
    let mut series = Vec::new();
    for c in controllers {
        for (label, pick) in [
            (
                "given gains",
                (|r: &FrontierPoint| r.start_gamma) as fn(&FrontierPoint) -> Option<f64>,
            ),
            ("tuned gains", |r: &FrontierPoint| r.tuned_gamma),
        ] {
            let (x, y): (Vec<f64>, Vec<f64>) = rows
                .iter()
                .filter(|r| r.controller == c)
                .filter_map(|r| pick(r).map(|g| (r.ts * 1e3, g)))
                .unzip();
            series.push(Series::points(format!("{c}, {label}"), x, y));
        }
    }
    let ts_list: Vec<String> = rows.iter().map(|r| ts_label(r.ts)).collect();
    Some(NamedFigure {
        stem: "tune-frontier".into(),
        caption: format!(
            "The γ frontier: the smallest γ tried that the verifier did not falsify, per sampling period ({}), with the given and with tuned gains. A missing marker: every γ tried was falsified.",
            ts_list.join(", ")
        ),
        figure: Figure::Line(LinePlot::new(
            "Smallest γ not falsified",
            "sampling period ts [ms]",
            "γ",
            series,
        )),
    })
}

//! Figures and tables of a `rled verify` report: the histogram of `gamma_eff` per design
//! with γ marked, the worst-case witness `w(t)` with the response it causes, the gain
//! against the sampling period, and the verdicts with their statistics.

use crate::figure::{Figure, Histogram, LinePlot, Series};
use crate::html::Block;
use crate::paper::stop_notes;
use crate::paper::{NamedFigure, fmt_g};
use rled_verify::report::{DesignReport, MarginRow, Report, Status};
use rled_verify::{DisturbanceSpec, Trace};

/// `rbl-0.15`, `rb`.
pub fn design_id(d: &DesignReport) -> String {
    match d.gamma {
        Some(g) => format!("{}-{}", d.controller, fmt_g(g)),
        None => d.controller.clone(),
    }
}

/// `RBL (γ = 0.15)`, `RB (γ = ∞)`.
pub fn design_name(d: &DesignReport) -> String {
    format!(
        "{} (γ = {})",
        d.controller.to_uppercase(),
        d.gamma.map_or("∞".into(), fmt_g)
    )
}

/// The disturbance to draw as a design's worst case: the validated counter-example if
/// there is one, else the worst-case search's best candidate.
#[derive(Debug, Clone)]
pub struct WitnessChoice {
    /// Design id.
    pub design: String,
    /// Where it comes from, in words.
    pub source: String,
    /// The signal.
    pub disturbance: DisturbanceSpec,
    /// Payload, kg.
    pub payload: f64,
    /// The plant's deviation.
    pub deviation: rled_verify::Deviation,
    /// Sampling period, s.
    pub ts: f64,
    /// Substeps.
    pub substeps: usize,
    /// Horizon, s; `None`: the distribution's run horizon (the caller knows it).
    pub horizon: Option<f64>,
    /// A validated counter-example.
    pub counter_example: bool,
}

/// The witness of each design that has one (RBL and RAL).
pub fn witness_choices(r: &Report) -> Vec<WitnessChoice> {
    let mut out = Vec::new();
    for d in &r.designs {
        if d.gamma.is_none() {
            continue;
        }
        if let Some(w) = d.verdict.as_ref().and_then(|v| v.witness.as_ref()) {
            out.push(WitnessChoice {
                design: design_id(d),
                source: format!("validated counter-example ({})", w.source),
                disturbance: w.disturbance.clone(),
                payload: w.payload,
                deviation: w.deviation,
                ts: w.ts,
                substeps: w.substeps,
                horizon: Some(w.horizon),
                counter_example: true,
            });
            continue;
        }
        let best = d.search.as_ref().and_then(|s| {
            s.levels
                .iter()
                .filter(|l| l.best_gamma_eff.is_finite())
                .max_by(|a, b| a.best_gamma_eff.total_cmp(&b.best_gamma_eff))
        });
        if let Some(l) = best {
            out.push(WitnessChoice {
                design: design_id(d),
                source: format!(
                    "worst-case search's best candidate (energy {:.3e} N²·m²·s, γ_eff {:.4}; not a counter-example)",
                    l.energy, l.best_gamma_eff
                ),
                disturbance: l.best_disturbance.clone(),
                payload: l.best_payload,
                deviation: l.best_deviation,
                ts: d.ts,
                substeps: d.substeps,
                horizon: None,
                counter_example: false,
            });
        }
    }
    out
}

/// A replayed witness: the choice, the design's `γ`, `ε0`, the weights `q1, q2` of `z`, and
/// the trace of the run it causes (one row per sample period for an accurate `‖z‖_T`).
#[derive(Debug, Clone)]
pub struct WitnessRun {
    /// What was replayed.
    pub choice: WitnessChoice,
    /// Design name.
    pub name: String,
    /// γ.
    pub gamma: f64,
    /// ε0.
    pub eps0: f64,
    /// `q1`, `q2`.
    pub q: (f64, f64),
    /// The trace.
    pub trace: Trace,
    /// When the replay diverged, s (`None`: it completed).
    pub diverged_at: Option<f64>,
}

/// Running `‖z‖_t` and `γ‖w‖_t + ε0` from a trace (trapezoid rule on its rows).
pub fn running_norms(w: &WitnessRun) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let t = w.trace.column("t").unwrap_or_default();
    let n = w
        .trace
        .columns
        .iter()
        .filter(|c| c.starts_with('w'))
        .count();
    let get = |p: &str, i: usize| w.trace.column(&format!("{p}{i}")).unwrap_or_default();
    let e: Vec<Vec<f64>> = (1..=n).map(|i| get("e", i)).collect();
    let de: Vec<Vec<f64>> = (1..=n).map(|i| get("de", i)).collect();
    let ww: Vec<Vec<f64>> = (1..=n).map(|i| get("w", i)).collect();
    let (q1, q2) = (w.q.0 * w.q.0, w.q.1 * w.q.1);
    let zsq = |k: usize| -> f64 {
        (0..n)
            .map(|i| q1 * e[i][k] * e[i][k] + q2 * de[i][k] * de[i][k])
            .sum()
    };
    let wsq = |k: usize| -> f64 { (0..n).map(|i| ww[i][k] * ww[i][k]).sum() };
    let (mut zi, mut wi) = (0.0, 0.0);
    let mut z = Vec::with_capacity(t.len());
    let mut b = Vec::with_capacity(t.len());
    for k in 0..t.len() {
        if k > 0 {
            let h = t[k] - t[k - 1];
            zi += 0.5 * h * (zsq(k) + zsq(k - 1));
            wi += 0.5 * h * (wsq(k) + wsq(k - 1));
        }
        z.push(zi.sqrt());
        b.push(w.gamma * wi.sqrt() + w.eps0);
    }
    (t, z, b)
}

/// Figures of a witness: `w(t)`, the errors it causes, and `‖z‖_T` against the bound.
pub fn witness_figures(w: &WitnessRun) -> Vec<NamedFigure> {
    let t = w.trace.column("t").unwrap_or_default();
    let n = w
        .trace
        .columns
        .iter()
        .filter(|c| c.starts_with('w'))
        .count();
    let stem = format!("witness-{}", w.choice.design);
    let series = |p: &str, what: &str| -> Vec<Series> {
        (1..=n)
            .map(|i| {
                Series::line(
                    format!("{what}{i}"),
                    t.clone(),
                    w.trace.column(&format!("{p}{i}")).unwrap_or_default(),
                )
            })
            .collect()
    };
    // Every sample instant is handed over: the figure draws the per-pixel envelope.
    let line = |title: String, y: &str, s: Vec<Series>| {
        let notes = stop_notes(&s, w.diverged_at, "");
        let mut p = LinePlot::new(title, "time t [s]", y, s);
        p.notes = notes;
        Figure::Line(p)
    };
    let (tt, z, b) = running_norms(w);
    let src = format!(
        "{}; payload {:.4} kg, ts = {} ms{}",
        w.choice.source,
        w.choice.payload,
        fmt_g(w.choice.ts * 1e3),
        w.diverged_at.map_or(String::new(), |t| format!(
            "; the replay diverged at t = {t:.3} s and the curves stop there"
        ))
    );
    vec![
        NamedFigure {
            stem: format!("{stem}-w"),
            caption: format!("Worst-case disturbance for {}: {src}.", w.name),
            figure: line(
                format!("Worst-case w(t): {}", w.name),
                "torque disturbance w [N·m]",
                series("w", "w"),
            ),
        },
        NamedFigure {
            stem: format!("{stem}-response"),
            caption: format!(
                "Position errors the worst-case disturbance causes for {}{}.",
                w.name,
                w.diverged_at.map_or(String::new(), |t| format!(
                    " (the replay diverged at t = {t:.3} s)"
                ))
            ),
            figure: line(
                format!("Response to the worst case: {}", w.name),
                "position error e [rad]",
                series("e", "e"),
            ),
        },
        NamedFigure {
            stem: format!("{stem}-l2"),
            caption: format!(
                "The L2 spec along the worst case for {}: ‖z‖_T against γ‖w‖_T + ε0 (trapezoid rule on the sample instants); the spec fails where the first exceeds the second.",
                w.name
            ),
            figure: line(
                format!("‖z‖_T against γ‖w‖_T + ε0: {}", w.name),
                "L2 norm over [0, T]",
                vec![
                    Series::line("‖z‖_T", tt.clone(), z),
                    Series::line(format!("{}·‖w‖_T + ε0", fmt_g(w.gamma)), tt, b),
                ],
            ),
        },
    ]
}

/// Histogram of `gamma_eff` and the sensitivity plot of every design.
pub fn report_figures(r: &Report) -> Vec<NamedFigure> {
    let mut out = Vec::new();
    for d in &r.designs {
        let id = design_id(d);
        let name = design_name(d);
        let values: Vec<f64> = d.rows.iter().map(|row| row.gamma_eff).collect();
        if !values.is_empty() {
            let kept = if (values.len() as u64) < r.samples {
                format!(", the {} worst of N = {} kept", values.len(), r.samples)
            } else {
                format!(", N = {}", values.len())
            };
            out.push(NamedFigure {
                stem: format!("hist-{id}"),
                caption: format!(
                    "Distribution of γ_eff = max_T (‖z‖_T − ε0)⁺/‖w‖_T over the Monte-Carlo samples for {name}{kept}{}{}.",
                    if d.gamma.is_some() { "; the spec holds for a sample iff γ_eff ≤ γ" } else { "" },
                    {
                        let k = d.rows.iter().filter(|r| r.outcome != rled_verify::Outcome::Completed).count();
                        if k > 0 { format!("; {k} of these samples diverged") } else { String::new() }
                    }
                ),
                figure: Figure::Histogram(Histogram {
                    title: format!("γ_eff of {name}{kept}"),
                    x_label: "γ_eff [-]".into(),
                    values,
                    bins: 30,
                    marker: d.gamma.map(|g| (g, format!("γ = {}", fmt_g(g)))),
                }),
            });
        }
        if let (Some(s), Some(g)) = (&d.sensitivity, d.gamma) {
            let (x, y): (Vec<f64>, Vec<f64>) =
                s.rows.iter().map(|r| (r.ts, r.gamma_eff_max)).unzip();
            let (fx, fy): (Vec<f64>, Vec<f64>) = s
                .rows
                .iter()
                .filter(|r| r.falsified)
                .map(|r| (r.ts, r.gamma_eff_max))
                .unzip();
            let mut series = vec![Series::line_points(
                "max γ_eff over the probes, per period tested",
                x,
                y,
            )];
            if !fx.is_empty() {
                series.push(Series::points("falsified", fx, fy));
            }
            out.push(NamedFigure {
                stem: format!("sensitivity-{id}"),
                caption: format!(
                    "Largest γ_eff over the probe set against the sampling period for {name}, against the design γ. Largest ts not falsified: {}; smallest falsified: {}.",
                    s.largest_not_falsified_ts.map_or("none".into(), |t| format!("{} ms", fmt_g(t * 1e3))),
                    s.smallest_falsified_ts.map_or("none".into(), |t| format!("{} ms", fmt_g(t * 1e3)))
                ),
                figure: {
                    let mut p = LinePlot::new(
                        format!("Gain against sampling period: {name}"),
                        "sampling period ts [s]",
                        "max γ_eff [-]",
                        series,
                    );
                    p.hlines = vec![(g, format!("γ = {}", fmt_g(g)))];
                    p.log_x = true;
                    Figure::Line(p)
                },
            });
        }
    }
    out
}

/// One figure per margin of every design with margins: the largest γ_eff over the probes
/// at each value tested, the falsified values crossed, against the design γ.
pub fn margin_figures(r: &Report) -> Vec<NamedFigure> {
    let mut out = Vec::new();
    for d in &r.designs {
        let (Some(m), Some(g)) = (&d.margins, d.gamma) else {
            continue;
        };
        let (id, name) = (design_id(d), design_name(d));
        for a in &m.axes {
            let mut rows: Vec<_> = a.tested.iter().collect();
            rows.sort_by(|p, q| p.value.total_cmp(&q.value));
            // The delay in ms, the deviation in %.
            let (scale, x_label, log_x) = match a.quantity.as_str() {
                "delay" => (1e3, "computation delay S [ms]", false),
                "encoder_counts" => (1.0, "encoder resolution [counts/rev]", true),
                _ => (
                    100.0,
                    "deviation of R, L, K_e, K_N (every corner of ±s) [%]",
                    false,
                ),
            };
            let pick = |f: &dyn Fn(&&MarginRow) -> bool| -> (Vec<f64>, Vec<f64>) {
                rows.iter()
                    .filter(|r| f(r))
                    .map(|r| (r.value * scale, r.gamma_eff_max))
                    .unzip()
            };
            // A run that diverged has no γ_eff worth drawing: such values get their own
            // marks at the top of the plot.
            let (x, y) = pick(&|r| r.margin_max.is_some());
            let (fx, fy) = pick(&|r| r.falsified && r.margin_max.is_some());
            let (dx, _) = pick(&|r| r.margin_max.is_none());
            let top = 1.5 * y.iter().copied().fold(g, f64::max);
            let mut series = vec![Series::line_points(
                "max γ_eff over the probes, per value tested",
                x,
                y,
            )];
            if !fx.is_empty() {
                series.push(Series::crosses("falsified", fx, fy));
            }
            if !dx.is_empty() {
                let dy = vec![top; dx.len()];
                series.push(Series::crosses(
                    "a probe diverged (drawn at the top)",
                    dx,
                    dy,
                ));
            }
            let mut p = LinePlot::new(
                format!("Margin, {}: {name}", a.quantity.replace('_', " ")),
                x_label,
                "max γ_eff [-]",
                series,
            );
            p.hlines = vec![(g, format!("γ = {}", fmt_g(g)))];
            p.vlines = a
                .tolerated
                .map(|t| (t * scale, "tolerated".to_string()))
                .into_iter()
                .collect();
            p.log_x = log_x;
            out.push(NamedFigure {
                stem: format!("margin-{}-{id}", a.quantity.replace('_', "-")),
                caption: format!(
                    "Largest γ_eff over the {} probes for {name} as {}: {}. The rest of the loop is as the scenario has it; a bisection, assuming a more demanding value never passes where a milder one fails.",
                    m.probes.len(),
                    a.meaning,
                    a.describe()
                ),
                figure: Figure::Line(p),
            });
        }
    }
    out
}

/// A paragraph per design with margins.
pub fn margin_notes(r: &Report) -> Vec<Block> {
    r.designs
        .iter()
        .filter_map(|d| {
            let m = d.margins.as_ref()?;
            let axes: Vec<String> = m.axes.iter().map(|a| a.describe()).collect();
            Some(Block::Paragraph(format!(
                "{}: margins of the deployed loop on {} probes (the scenario's w, the search's best per level, the worst Monte-Carlo samples): {}.",
                design_name(d),
                m.probes.len(),
                axes.join("; ")
            )))
        })
        .collect()
}

fn opt(x: Option<f64>, prec: usize) -> String {
    x.map_or("n/a".into(), |v| format!("{v:.prec$e}"))
}

/// The verdict table: one row per design with its statistics; `replays` are the witness
/// runs drawn on the page (a replay that diverged says so in the witness column).
pub fn verdict_table(r: &Report, replays: &[WitnessRun]) -> Block {
    let header = [
        "design",
        "verdict",
        "N",
        "violations k",
        "diverged samples",
        "violation rate ≤ (1 − β)",
        "γ_eff mean / p50 / p90 / p99 / max",
        "gain lower bound",
        "search runs",
        "largest ts not falsified",
        "witness",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let rows = r
        .designs
        .iter()
        .map(|d| {
            let v = d.verdict.as_ref();
            let mc = d.monte_carlo.as_ref();
            let (status, class) = match v.map(|v| (v.status, v.stopped_early)) {
                Some((Status::Falsified, true)) => (
                    "falsified (stopped at the first validated violation)",
                    "fail",
                ),
                Some((Status::Falsified, false)) => ("falsified", "fail"),
                Some((Status::NotFalsified, _)) => ("not falsified", "pass"),
                Some((Status::ComparisonOnly, _)) => ("comparison only (no γ)", ""),
                None => ("no verdict (shard)", ""),
            };
            let q = mc.map(|m| &m.gamma_eff);
            vec![
                (design_name(d), String::new()),
                (status.to_string(), class.to_string()),
                (
                    v.map_or("-".into(), |v| v.samples.to_string()),
                    String::new(),
                ),
                (
                    v.and_then(|v| v.violations)
                        .map_or("-".into(), |k| k.to_string()),
                    String::new(),
                ),
                (
                    mc.map_or("-".into(), |m| m.diverged.to_string()),
                    if mc.is_some_and(|m| m.diverged > 0) {
                        "fail".to_string()
                    } else {
                        String::new()
                    },
                ),
                (
                    v.map_or("-".into(), |v| {
                        format!("{} (β = {})", opt(v.violation_rate_upper, 2), v.beta)
                    }),
                    String::new(),
                ),
                (
                    q.map_or("-".into(), |q| {
                        format!(
                            "{:.3} / {:.3} / {:.3} / {:.3} / {:.3}",
                            q.mean, q.p50, q.p90, q.p99, q.max
                        )
                    }),
                    String::new(),
                ),
                (
                    v.map_or("-".into(), |v| format!("{:.4}", v.gain_lower_bound)),
                    String::new(),
                ),
                (
                    v.map_or("-".into(), |v| v.search_evaluations.to_string()),
                    String::new(),
                ),
                (
                    d.sensitivity.as_ref().map_or("-".into(), |s| {
                        s.largest_not_falsified_ts
                            .map_or("none in range".into(), |t| format!("{} ms", fmt_g(t * 1e3)))
                    }),
                    String::new(),
                ),
                (
                    {
                        let cell = v.and_then(|v| v.witness.as_ref()).map_or("-".into(), |w| {
                            format!(
                                "{} (payload {:.3} kg, margin {})",
                                w.source,
                                w.payload,
                                opt(w.margin, 3)
                            )
                        });
                        let id = design_id(d);
                        match replays
                            .iter()
                            .find(|w| w.choice.design == id)
                            .and_then(|w| w.diverged_at)
                        {
                            Some(t) => format!("{cell}; its replay DIVERGED at t = {t:.3} s"),
                            None => cell,
                        }
                    },
                    String::new(),
                ),
            ]
        })
        .collect();
    Block::Cells {
        id: "verdicts".into(),
        header,
        rows,
    }
}

/// Paragraphs about the dissipation evidence of each design.
pub fn dissipation_notes(r: &Report) -> Vec<Block> {
    r.designs
        .iter()
        .filter_map(|d| {
            let ds = d.dissipation.as_ref()?;
            Some(Block::Paragraph(format!(
                "{}: the dissipation inequality (30) integrated from 0 fails on {} of {} runs; premise (3) fails somewhere on {} runs, premise (21) on {}. {}",
                design_name(d),
                ds.runs_integrated_violated,
                ds.runs,
                ds.runs_premise3_violated,
                ds.runs_premise21_violated,
                ds.diagnosis.join(" ")
            )))
        })
        .collect()
}

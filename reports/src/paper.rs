//! The paper's §5 drawn from closed-loop runs: the counterparts of Figures 2–14 (errors
//! and voltages of each run, RAL's estimates), the γ trade-off of Remark 2 (a sweep), and
//! the claims of §5, each as a computed inequality with the numbers that decide it.
//!
//! Nothing here simulates: the runs are handed in (`rled reproduce` makes them).

use crate::figure::{Figure, LinePlot, Note, Series};
use rled_verify::{Outcome, RunSummary, Trace};
use serde::Serialize;

/// A figure with the file stem it is written under and its caption.
#[derive(Debug, Clone)]
pub struct NamedFigure {
    /// File stem (`<stem>.png`, `<stem>.svg`); lowercase, no spaces.
    pub stem: String,
    /// Caption for the HTML page.
    pub caption: String,
    /// The figure.
    pub figure: Figure,
}

/// One closed-loop run of §5.
#[derive(Debug, Clone)]
pub struct Run {
    /// Short id used in file names, e.g. `rbl-0.15` or `w0-rbl-0.15`.
    pub id: String,
    /// Name in titles, e.g. `RBL controller (γ = 0.15)`.
    pub name: String,
    /// The paper's figures this run is the counterpart of, e.g. `Figures 6 and 7`.
    pub paper_figures: String,
    /// Its summary.
    pub summary: RunSummary,
    /// Its trace.
    pub trace: Trace,
}

impl Run {
    /// Whether the run diverged.
    pub fn diverged(&self) -> bool {
        self.summary.outcome == Outcome::Diverged
    }

    /// The steady-state position error `max_i max_{t ≥ from} |e_i(t)|`, rad; `+∞` for a
    /// diverged run (its statistics do not describe a steady state).
    pub fn ss_error(&self) -> f64 {
        if self.diverged() {
            return f64::INFINITY;
        }
        self.summary
            .steady_state
            .max_abs_e
            .iter()
            .flatten()
            .copied()
            .fold(0.0, f64::max)
    }

    /// `ss_error` as text, naming a divergence.
    pub fn ss_text(&self) -> String {
        match self.summary.diverged_at {
            Some(t) => format!("diverged at t = {t:.3} s"),
            None => format!("{:.3e} rad", self.ss_error()),
        }
    }
}

/// The runs of §5 at one sampling period.
#[derive(Debug, Clone)]
pub struct Section5 {
    /// Sampling period, s.
    pub ts: f64,
    /// RBL at the smallest γ with `w = 0` (Figures 2, 3).
    pub baseline: Run,
    /// RB (Figures 4, 5).
    pub rb: Run,
    /// RBL at each γ of `gammas`.
    pub rbl: Vec<Run>,
    /// RAL at each γ of `gammas`.
    pub ral: Vec<Run>,
    /// The γ values, decreasing (the paper's 1.0, 0.3, 0.15).
    pub gammas: Vec<f64>,
    /// The plant's true parameters `a(250 g)`.
    pub a_true: Vec<f64>,
    /// RAL's projection box, lower end.
    pub a_min: Vec<f64>,
    /// RAL's projection box, upper end.
    pub a_max: Vec<f64>,
    /// What every run shares, for the page's words.
    pub setting: Setting,
}

/// What the §5 runs share, as the page names it: the run length, where the steady state
/// starts, the plant's payload and the disturbance. The built-in scenario's is
/// [`Setting::paper`]; `rled reproduce --config` describes its own file's.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// Run length T, s.
    pub horizon: f64,
    /// Start of the steady-state window, s.
    pub steady_from: f64,
    /// The plant's payload, kg (its true parameters are `a(payload)`).
    pub payload: f64,
    /// The disturbance, as a name: "paper's w" or "the scenario's w".
    pub w: String,
}

impl Setting {
    /// The paper's §5: 10 s, steady state from 5 s, 250 g, the paper's w.
    pub fn paper() -> Self {
        Self {
            horizon: 10.0,
            steady_from: 5.0,
            payload: 0.25,
            w: "paper's w".into(),
        }
    }

    /// `a(250 g)`: the plant's true parameters.
    pub fn a_true(&self) -> String {
        format!("a({} g)", fmt_g(self.payload * 1e3))
    }

    /// `e_ss`, as every table and claim uses it.
    pub fn steady_state_definition(&self) -> String {
        format!(
            "e_ss(X) = max_i max_{{t ≥ {} s}} |e_i(t)| of run X at the sample instants ({}, {} s); a diverged run has e_ss = ∞",
            fmt_g(self.steady_from),
            self.w,
            fmt_g(self.horizon)
        )
    }
}

/// A sampling period as text for titles and file names: `1 ms`, `0.1 ms`.
pub fn ts_label(ts: f64) -> String {
    format!("{} ms", fmt_g(ts * 1e3))
}

/// A sampling period for file names: `1ms`, `0.1ms`.
pub fn ts_id(ts: f64) -> String {
    format!("{}ms", fmt_g(ts * 1e3))
}

/// A short decimal (no trailing zeros).
pub fn fmt_g(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// A claim of §5 evaluated on one set of runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claim {
    /// Stable id, e.g. `rbl-monotone`.
    pub id: String,
    /// What §5 says, in its words.
    pub paper: String,
    /// The inequality computed.
    pub inequality: String,
    /// The runs that decide it.
    pub decided_by: String,
    /// The numbers that decide it.
    pub numbers: String,
    /// Whether the inequality holds.
    pub holds: bool,
}

/// Factor for "near zero": the w = 0 error is at most this fraction of RB's under w.
pub const NEAR_ZERO: f64 = 0.1;
/// Relative tolerance for "RAL ≈ RBL".
pub const SIMILAR: f64 = 0.25;
/// Factor for "clearly better".
pub const CLEARLY_BETTER: f64 = 0.8;
/// Smallest relative distance of the final estimate from `a(250 g)` for "does not converge".
pub const NOT_CONVERGED: f64 = 0.10;

fn gamma_name(g: f64) -> String {
    fmt_g(g)
}

/// The claims of §5 on one set of runs (same ids and order for every sampling period).
pub fn claims(s: &Section5) -> Vec<Claim> {
    let mut out = Vec::new();
    let n = s.gammas.len();
    let (hi, lo) = (0, n.saturating_sub(1));
    let g = |i: usize| gamma_name(s.gammas[i]);

    // 1. w = 0: errors almost zero.
    {
        let b = s.baseline.ss_error();
        let rb = s.rb.ss_error();
        out.push(Claim {
            id: "w0-near-zero".into(),
            paper: "With w = 0 the tracking errors are almost zero (Figures 2, 3)".into(),
            inequality: format!(
                "e_ss(RBL γ={}, w=0) ≤ {} · e_ss(RB)",
                g(lo),
                fmt_g(NEAR_ZERO)
            ),
            decided_by: format!("{} and {}", s.baseline.id, s.rb.id),
            numbers: format!(
                "{} vs {} × {}",
                s.baseline.ss_text(),
                fmt_g(NEAR_ZERO),
                s.rb.ss_text()
            ),
            holds: b <= NEAR_ZERO * rb,
        });
    }
    // 2. RB suffers most.
    {
        let rb = s.rb.ss_error();
        let others: Vec<&Run> = s.rbl.iter().chain(&s.ral).collect();
        let (worst, worst_run) = others.iter().map(|r| (r.ss_error(), *r)).fold(
            (f64::NEG_INFINITY, None),
            |acc, (e, r)| {
                if e > acc.0 { (e, Some(r)) } else { acc }
            },
        );
        out.push(Claim {
            id: "rb-largest".into(),
            paper: "The RB controller is affected by w the most (Figure 4 vs 6)".into(),
            inequality: "e_ss(RB) > max over RBL, RAL and every γ of e_ss".into(),
            decided_by: "rb; rbl-*, ral-*".into(),
            numbers: format!(
                "{} vs largest other {} ({})",
                s.rb.ss_text(),
                worst_run.map_or("-".into(), |r| r.ss_text()),
                worst_run.map_or("-".into(), |r| r.id.clone())
            ),
            holds: rb.is_finite() && rb > worst,
        });
    }
    // 3, 4. Errors shrink as γ falls.
    for (runs, name, figs) in [
        (&s.rbl, "RBL", "Figures 6, 8, 9"),
        (&s.ral, "RAL", "Figures 10, 13, 14"),
    ] {
        let e: Vec<f64> = runs.iter().map(Run::ss_error).collect();
        let holds = e.windows(2).all(|w| w[0] > w[1]) && e.last().is_some_and(|x| x.is_finite());
        let chain: Vec<String> = (0..n).map(|i| format!("e_ss({name} γ={})", g(i))).collect();
        let nums: Vec<String> = runs.iter().map(|r| r.ss_text()).collect();
        out.push(Claim {
            id: format!("{}-monotone", name.to_lowercase()),
            paper: format!(
                "{name} steady-state position errors become smaller as γ decreases ({figs})"
            ),
            inequality: chain.join(" > "),
            decided_by: runs
                .iter()
                .map(|r| r.id.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            numbers: nums.join(" > "),
            holds,
        });
    }
    // 5. RAL ≈ RBL at the smallest γ.
    {
        let (a, b) = (s.ral[lo].ss_error(), s.rbl[lo].ss_error());
        out.push(Claim {
            id: "ral-like-rbl".into(),
            paper: format!(
                "RAL at γ = {} performs quite like RBL at γ = {} (Figures 10, 11 vs 6, 7)",
                g(lo),
                g(lo)
            ),
            inequality: format!(
                "|e_ss(RAL γ={0}) − e_ss(RBL γ={0})| ≤ {1} · e_ss(RBL γ={0})",
                g(lo),
                fmt_g(SIMILAR)
            ),
            decided_by: format!("{}, {}", s.ral[lo].id, s.rbl[lo].id),
            numbers: format!(
                "{} vs {} (relative difference {})",
                s.ral[lo].ss_text(),
                s.rbl[lo].ss_text(),
                if a.is_finite() && b.is_finite() && b > 0.0 {
                    format!("{:.1} %", 100.0 * (a - b).abs() / b)
                } else {
                    "n/a".into()
                }
            ),
            holds: a.is_finite() && b.is_finite() && (a - b).abs() <= SIMILAR * b,
        });
    }
    // 6. RAL clearly better at the largest γ.
    {
        let (a, b) = (s.ral[hi].ss_error(), s.rbl[hi].ss_error());
        out.push(Claim {
            id: "ral-beats-rbl".into(),
            paper: format!(
                "RAL is clearly better than RBL at γ = {} (Figure 14 vs 9)",
                g(hi)
            ),
            inequality: format!(
                "e_ss(RAL γ={0}) ≤ {1} · e_ss(RBL γ={0})",
                g(hi),
                fmt_g(CLEARLY_BETTER)
            ),
            decided_by: format!("{}, {}", s.ral[hi].id, s.rbl[hi].id),
            numbers: format!(
                "{} vs {} × {} (ratio {})",
                s.ral[hi].ss_text(),
                fmt_g(CLEARLY_BETTER),
                s.rbl[hi].ss_text(),
                if a.is_finite() && b.is_finite() && b > 0.0 {
                    format!("{:.3}", a / b)
                } else {
                    "n/a".into()
                }
            ),
            holds: a.is_finite() && a <= CLEARLY_BETTER * b,
        });
    }
    // 7. Estimates bounded, not converged.
    out.push(estimate_claim(s, lo));
    // 8. The L2 spec, per design.
    for r in s.rbl.iter().chain(&s.ral) {
        let l = &r.summary.l2;
        let gamma = r.summary.gamma.unwrap_or(f64::NAN);
        let holds = r.summary.spec_holds.unwrap_or(false);
        out.push(Claim {
            id: format!("l2-{}", r.id),
            paper: format!(
                "{}: ‖z‖_T ≤ γ‖w‖_T + ε0 (Theorem {})",
                r.name,
                if r.summary.controller == rled_synth::ControllerKind::Ral {
                    2
                } else {
                    1
                }
            ),
            inequality: format!(
                "max_T (‖z‖_T − {}·‖w‖_T) ≤ ε0 = {:.4} (equivalently γ_eff ≤ γ)",
                gamma_name(gamma),
                l.eps0
            ),
            decided_by: r.id.clone(),
            numbers: format!(
                "{}ε0 required {}, γ_eff {:.4}, ‖z‖/‖w‖ at {} s {}, peak |v| {:.1} V",
                if r.diverged() {
                    format!("{}; ", r.ss_text())
                } else {
                    String::new()
                },
                l.eps0_required.map_or("n/a".into(), |x| format!("{x:.4}")),
                l.gamma_eff,
                fmt_g(s.setting.horizon),
                l.ratio.map_or("n/a".into(), |x| format!("{x:.4}")),
                r.summary.peak_voltage.iter().copied().fold(0.0, f64::max)
            ),
            holds,
        });
    }
    out
}

fn estimate_claim(s: &Section5, lo: usize) -> Claim {
    let r = &s.ral[lo];
    let p = s.a_true.len();
    let cols: Vec<Option<Vec<f64>>> = (1..=p)
        .map(|i| r.trace.column(&format!("a_hat{i}")))
        .collect();
    let mut in_box = !cols.iter().any(Option::is_none);
    let mut worst_out = 0.0f64;
    for (i, c) in cols.iter().enumerate() {
        for &v in c.iter().flatten() {
            let inside = v >= s.a_min[i] && v <= s.a_max[i];
            if !inside {
                in_box = false;
                let ex = (s.a_min[i] - v).max(v - s.a_max[i]);
                worst_out = worst_out.max(if v.is_nan() { f64::INFINITY } else { ex });
            }
        }
    }
    let fin = r.summary.final_params.clone().unwrap_or_default();
    if let Some(f) = &r.summary.final_params {
        for (i, &v) in f.iter().enumerate() {
            let inside = v >= s.a_min[i] && v <= s.a_max[i];
            if !inside {
                in_box = false;
            }
        }
    }
    let dist = fin
        .iter()
        .zip(&s.a_true)
        .map(|(a, t)| ((a - t) / t).abs())
        .fold(f64::NEG_INFINITY, f64::max);
    let rel: Vec<String> = fin
        .iter()
        .zip(&s.a_true)
        .map(|(a, t)| format!("{:.3}", a / t))
        .collect();
    Claim {
        id: "ral-estimates".into(),
        paper: format!(
            "RAL's estimates stay bounded but do not converge to the real values (Figure 12, γ = {})",
            gamma_name(s.gammas[lo])
        ),
        inequality: format!(
            "a_min ≤ â(t) ≤ a_max at every recorded t, and max_i |â_i(T) − {a}_i| / {a}_i ≥ {}",
            fmt_g(NOT_CONVERGED),
            a = s.setting.a_true()
        ),
        decided_by: r.id.clone(),
        numbers: format!(
            "{}; â(T)/{} = [{}], largest relative distance {}",
            if in_box {
                "in the box".to_string()
            } else {
                format!("LEAVES the box (by {worst_out:.3e})")
            },
            s.setting.a_true(),
            rel.join(", "),
            if dist.is_finite() {
                format!("{:.1} %", 100.0 * dist)
            } else {
                "n/a".into()
            }
        ),
        holds: in_box && dist.is_finite() && dist >= NOT_CONVERGED && !r.diverged(),
    }
}

fn col(t: &Trace, name: &str) -> Vec<f64> {
    t.column(name).unwrap_or_default()
}

fn line(title: String, y_label: &str, series: Vec<Series>, diverged_at: Option<f64>) -> Figure {
    let notes = stop_notes(&series, diverged_at, "");
    let mut p = LinePlot::new(title, "time t [s]", y_label, series);
    p.notes = notes;
    Figure::Line(p)
}

/// Where each curve of a diverged run stops: a × at its last finite point, the text
/// `diverged at t = …` beside the first.
pub fn stop_notes(series: &[Series], diverged_at: Option<f64>, who: &str) -> Vec<Note> {
    let Some(t) = diverged_at else {
        return vec![];
    };
    series
        .iter()
        .enumerate()
        .filter_map(|(i, s)| {
            let (x, y) =
                s.x.iter()
                    .zip(&s.y)
                    .rev()
                    .find(|(x, y)| x.is_finite() && y.is_finite())?;
            Some(Note {
                x: *x,
                y: *y,
                text: if i == 0 {
                    format!("{who}diverged at t = {t:.3} s")
                } else {
                    String::new()
                },
            })
        })
        .collect()
}

/// The figures of one run: position errors, velocity errors, input voltages.
pub fn run_figures(r: &Run, ts: f64) -> Vec<NamedFigure> {
    let t = col(&r.trace, "t");
    let n = r
        .trace
        .columns
        .iter()
        .filter(|c| c.starts_with("e") && c[1..].parse::<usize>().is_ok())
        .count();
    let stem = format!("{}-{}", ts_id(ts), r.id);
    let tl = ts_label(ts);
    let mk = |prefix: &str, what: &str| -> Vec<Series> {
        (1..=n)
            .map(|i| {
                Series::line(
                    format!("{what} of link {i}"),
                    t.clone(),
                    col(&r.trace, &format!("{prefix}{i}")),
                )
            })
            .collect()
    };
    let motors: Vec<Series> = (1..=n)
        .map(|i| {
            Series::line(
                format!("v{i} (motor {i})"),
                t.clone(),
                col(&r.trace, &format!("v{i}")),
            )
        })
        .collect();
    let cap = |what: &str| {
        format!(
            "{what}: {} at ts = {tl} (counterpart of the paper's {}).{}",
            r.name,
            r.paper_figures,
            r.summary.diverged_at.map_or(String::new(), |t| format!(
                " The run diverged at t = {t:.3} s: the curves stop there."
            ))
        )
    };
    vec![
        NamedFigure {
            stem: format!("{stem}-position"),
            caption: cap("Position errors"),
            figure: line(
                format!("Position errors: {} (ts = {tl})", r.name),
                "position error e [rad]",
                mk("e", "e"),
                r.summary.diverged_at,
            ),
        },
        NamedFigure {
            stem: format!("{stem}-velocity"),
            caption: cap("Velocity errors"),
            figure: line(
                format!("Velocity errors: {} (ts = {tl})", r.name),
                "velocity error ė [rad/s]",
                mk("de", "ė"),
                r.summary.diverged_at,
            ),
        },
        NamedFigure {
            stem: format!("{stem}-voltage"),
            caption: cap("Input voltages"),
            figure: line(
                format!("Input voltages: {} (ts = {tl})", r.name),
                "voltage v [V]",
                motors,
                r.summary.diverged_at,
            ),
        },
    ]
}

/// Link-1 position error of one controller at every γ (and RB), on one plot.
pub fn gamma_comparison(runs: &[&Run], controller: &str, ts: f64) -> NamedFigure {
    let series: Vec<Series> = runs
        .iter()
        .map(|r| Series::line(r.name.clone(), col(&r.trace, "t"), col(&r.trace, "e1")))
        .collect();
    let mut notes = Vec::new();
    for (r, s) in runs.iter().zip(&series) {
        let who = format!("{} ", r.name.split(" controller").next().unwrap_or(&r.name));
        notes.extend(stop_notes(
            std::slice::from_ref(s),
            r.summary.diverged_at,
            &who,
        ));
    }
    NamedFigure {
        stem: format!("{}-{}-gamma", ts_id(ts), controller.to_lowercase()),
        caption: format!(
            "Position error of link 1 for {controller} at each γ at ts = {} (Figures 6, 8, 9 and 10, 13, 14 overlaid).",
            ts_label(ts)
        ),
        figure: {
            let mut p = LinePlot::new(
                format!(
                    "{controller}: link-1 position error against γ (ts = {})",
                    ts_label(ts)
                ),
                "time t [s]",
                "position error e1 [rad]",
                series,
            );
            p.notes = notes;
            Figure::Line(p)
        },
    }
}

/// RAL's estimates relative to the true parameters (Figure 12).
pub fn estimate_figure(
    r: &Run,
    a_true: &[f64],
    names: &[&str],
    ts: f64,
    setting: &Setting,
) -> Option<NamedFigure> {
    let grams = fmt_g(setting.payload * 1e3);
    let t = col(&r.trace, "t");
    let mut series = Vec::new();
    for (i, a) in a_true.iter().enumerate() {
        let c = r.trace.column(&format!("a_hat{}", i + 1))?;
        let name = names.get(i).copied().unwrap_or("a");
        series.push(Series::line(
            format!("â{} / {name}({grams} g)", i + 1),
            t.clone(),
            c.iter().map(|v| v / a).collect(),
        ));
    }
    Some(NamedFigure {
        stem: format!("{}-{}-estimates", ts_id(ts), r.id),
        caption: format!(
            "Estimated parameters of {} at ts = {}, each divided by its real value {} (counterpart of Figure 12); 1 is the real value.",
            r.name,
            ts_label(ts),
            setting.a_true()
        ),
        figure: {
            let notes = stop_notes(&series, r.summary.diverged_at, "");
            let mut p = LinePlot::new(
                format!("Estimated parameters: {} (ts = {})", r.name, ts_label(ts)),
                "time t [s]",
                format!("â_i / a_i({grams} g) [-]"),
                series,
            );
            p.hlines = vec![(1.0, format!("real value {}", setting.a_true()))];
            p.notes = notes;
            Figure::Line(p)
        },
    })
}

/// The γ trade-off (Remark 2): achieved ratio and peak voltage against γ.
pub fn sweep_figures(
    rbl: &[RunSummary],
    ral: &[RunSummary],
    ts: f64,
    setting: &Setting,
) -> Vec<NamedFigure> {
    let (horizon, w) = (fmt_g(setting.horizon), &setting.w);
    let pts =
        |runs: &[RunSummary], f: &dyn Fn(&RunSummary) -> Option<f64>| -> (Vec<f64>, Vec<f64>) {
            runs.iter()
                .filter(|r| r.outcome == Outcome::Completed)
                .filter_map(|r| Some((r.gamma?, f(r)?)))
                .unzip()
        };
    let ratio = |r: &RunSummary| r.l2.ratio;
    let peak = |r: &RunSummary| Some(r.peak_voltage.iter().copied().fold(0.0, f64::max));
    let gam: Vec<f64> = rbl.iter().filter_map(|r| r.gamma).collect();
    let (x1, y1) = pts(rbl, &ratio);
    let (x2, y2) = pts(ral, &ratio);
    let (x3, y3) = pts(rbl, &peak);
    let (x4, y4) = pts(ral, &peak);
    let tl = ts_label(ts);
    let diverged: Vec<String> = [("RBL", rbl), ("RAL", ral)]
        .iter()
        .flat_map(|(name, runs)| {
            runs.iter()
                .filter(|r| r.outcome != Outcome::Completed)
                .map(move |r| {
                    format!(
                        "{name} γ = {} (at t = {})",
                        r.gamma.map_or("∞".into(), fmt_g),
                        r.diverged_at.map_or("?".into(), |t| format!("{t:.3} s"))
                    )
                })
        })
        .collect();
    let left_out = if diverged.is_empty() {
        "no run diverged".to_string()
    } else {
        format!(
            "diverged, so no value at T = {horizon} s (a × at the top edge of the plot): {}",
            diverged.join(", ")
        )
    };
    // The diverged designs of each controller: a × at the top edge, in its line's colour.
    let stops = |runs: &[RunSummary]| -> (Vec<f64>, Vec<f64>) {
        runs.iter()
            .filter(|r| r.outcome != Outcome::Completed)
            .filter_map(|r| Some((r.gamma?, f64::INFINITY)))
            .unzip()
    };
    let (d1, t1) = stops(rbl);
    let (d2, t2) = stops(ral);
    let with_stops = |mut series: Vec<Series>| {
        for (i, (name, x, y)) in [("RBL", &d1, &t1), ("RAL", &d2, &t2)]
            .into_iter()
            .enumerate()
        {
            if !x.is_empty() {
                series.push(
                    Series::crosses(format!("{name} diverged"), x.clone(), y.clone())
                        .coloured_as(i),
                );
            }
        }
        series
    };
    let plot = |title: String, y_label: &str, series: Vec<Series>| {
        let mut p = LinePlot::new(title, "design γ [-]", y_label, with_stops(series));
        p.log_x = true;
        Figure::Line(p)
    };
    vec![
        NamedFigure {
            stem: format!("sweep-{}-ratio", ts_id(ts)),
            caption: format!(
                "Achieved ‖z‖_T/‖w‖_T at T = {horizon} s against the design γ, {w}, ts = {tl}; {left_out}."
            ),
            figure: plot(
                format!("γ trade-off: achieved ratio against γ (ts = {tl})"),
                "‖z‖_T / ‖w‖_T [-]",
                vec![
                    Series::line_points("RBL", x1, y1),
                    Series::line_points("RAL", x2, y2),
                    Series::dashed("ratio = γ", gam.clone(), gam),
                ],
            ),
        },
        NamedFigure {
            stem: format!("sweep-{}-voltage", ts_id(ts)),
            caption: format!(
                "Peak input voltage max_i max_t |v_i| against the design γ, {w}, ts = {tl}; {left_out}."
            ),
            figure: plot(
                format!("γ trade-off: peak voltage against γ (ts = {tl})"),
                "peak voltage max |v| [V]",
                vec![
                    Series::line_points("RBL", x3, y3),
                    Series::line_points("RAL", x4, y4),
                ],
            ),
        },
    ]
}

/// Every figure of one sampling period's runs.
pub fn section_figures(s: &Section5, param_names: &[&str]) -> Vec<NamedFigure> {
    let mut out = Vec::new();
    for r in std::iter::once(&s.baseline)
        .chain([&s.rb])
        .chain(&s.rbl)
        .chain(&s.ral)
    {
        out.extend(run_figures(r, s.ts));
    }
    let mut rbl: Vec<&Run> = vec![&s.rb];
    rbl.extend(&s.rbl);
    out.push(gamma_comparison(&rbl, "RBL", s.ts));
    let mut ral: Vec<&Run> = vec![&s.rb];
    ral.extend(&s.ral);
    out.push(gamma_comparison(&ral, "RAL", s.ts));
    if let Some(r) = s.ral.last() {
        out.extend(estimate_figure(r, &s.a_true, param_names, s.ts, &s.setting));
    }
    out
}

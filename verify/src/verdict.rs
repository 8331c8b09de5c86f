//! The deterministic finishing phase that `rled verify` and `rled merge` share: from all
//! Monte-Carlo rows ([`crate::mc::run_samples`]), the statistics, the worst-case search
//! (started from the worst samples), the validation of counter-examples, the sampling-rate
//! sensitivity and the verdicts. It depends only on the rows, the settings and the seed,
//! never on the thread count, so a merged report is byte-identical to a single run's.

use crate::lanes::Exec;
use crate::mc::{Progress, RowsKept, VerifySettings, sample_probe, validate_candidates};
use crate::report::*;
use crate::stats::{clopper_pearson_upper, quantile};
use crate::system::TestSystem;
use rayon::prelude::*;

/// Indices of the `k` rows with the largest key (ties: lower index first).
pub(crate) fn worst_by(rows: &[Row], k: usize, key: impl Fn(&Row) -> f64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..rows.len()).collect();
    idx.sort_by(|&a, &b| {
        key(&rows[b])
            .total_cmp(&key(&rows[a]))
            .then(rows[a].index.cmp(&rows[b].index))
    });
    idx.truncate(k);
    idx
}

fn row_severity(r: &Row) -> f64 {
    // Diverged runs first, then by gamma_eff: it exceeds γ exactly on the violations, and
    // unlike eps0_required (0 on every run below γ) it still orders the rest.
    if r.outcome == crate::sim::Outcome::Diverged {
        f64::MAX
    } else {
        r.gamma_eff
    }
}

pub(crate) fn summarise(rows: &[Row], vs: &VerifySettings, has_gamma: bool) -> McSummary {
    let n = rows.len() as u64;
    let k = rows.iter().filter(|r| r.violation == Some(true)).count() as u64;
    let ge: Vec<f64> = rows.iter().map(|r| r.gamma_eff).collect();
    let ratios: Vec<f64> = rows.iter().filter_map(|r| r.ratio).collect();
    let joints = rows.first().map_or(0, |r| r.peak_voltage.len());
    McSummary {
        samples: n,
        violations: has_gamma.then_some(k),
        diverged: rows
            .iter()
            .filter(|r| r.outcome == crate::sim::Outcome::Diverged)
            .count() as u64,
        beta: vs.beta,
        violation_rate_upper: has_gamma.then(|| clopper_pearson_upper(k, n, vs.beta)),
        gamma_eff: Quantiles {
            mean: if n > 0 {
                ge.iter().sum::<f64>() / n as f64
            } else {
                0.0
            },
            p50: quantile(&ge, 0.5).unwrap_or(0.0),
            p90: quantile(&ge, 0.9).unwrap_or(0.0),
            p99: quantile(&ge, 0.99).unwrap_or(0.0),
            max: ge.iter().cloned().fold(0.0, f64::max),
        },
        ratio_max: ratios.iter().cloned().fold(0.0, f64::max),
        peak_voltage_max: (0..joints)
            .map(|j| rows.iter().map(|r| r.peak_voltage[j]).fold(0.0, f64::max))
            .collect(),
    }
}

pub(crate) fn summarise_dissipation(rows: &[Row]) -> Option<DissipationSummary> {
    let with: Vec<(&Row, &RowDissipation)> = rows
        .iter()
        .filter_map(|r| r.dissipation.as_ref().map(|d| (r, d)))
        .collect();
    if with.is_empty() {
        return None;
    }
    let n = with.len() as f64;
    let cum_fail = |d: &RowDissipation| d.worst_cumulative_excess.is_none_or(|x| x > 0.0);
    let runs_integrated_fail = with.iter().filter(|(_, d)| cum_fail(d)).count() as u64;
    let worst = with
        .iter()
        .max_by(|a, b| {
            let ka = a.1.worst_cumulative_excess.unwrap_or(f64::MAX);
            let kb = b.1.worst_cumulative_excess.unwrap_or(f64::MAX);
            ka.total_cmp(&kb).then(b.0.index.cmp(&a.0.index))
        })
        .unwrap();
    let viol: Vec<&(&Row, &RowDissipation)> = with
        .iter()
        .filter(|(r, _)| r.violation == Some(true))
        .collect();
    let df_any = with
        .iter()
        .filter(|(_, d)| d.df_violated_fraction > 0.0)
        .count() as u64;
    let id_any = with
        .iter()
        .filter(|(_, d)| d.id_violated_fraction > 0.0)
        .count() as u64;
    let mean_df = with
        .iter()
        .map(|(_, d)| d.df_violated_fraction)
        .sum::<f64>()
        / n;
    let mean_id = with
        .iter()
        .map(|(_, d)| d.id_violated_fraction)
        .sum::<f64>()
        / n;
    let mean_periods = with
        .iter()
        .map(|(_, d)| d.violating_period_fraction)
        .sum::<f64>()
        / n;
    let mut diagnosis = Vec::new();
    if id_any > 0 {
        diagnosis.push(format!(
            "premise (21) ‖İ_d‖ ≤ ρId fails in {id_any} of {} runs (on {:.1}% of the grid on average): the bounding function does not bound İ_d, so (30) is not implied by the proof",
            with.len(),
            100.0 * mean_id
        ));
    }
    if df_any > 0 {
        diagnosis.push(format!(
            "premise (3) ‖Δf‖ ≤ ρΔf fails in {df_any} of {} runs (on {:.1}% of the grid on average)",
            with.len(),
            100.0 * mean_df
        ));
    }
    if id_any == 0 && df_any == 0 && runs_integrated_fail > 0 {
        diagnosis.push("the premises hold but (30) fails: the sampling (zero-order hold) breaks the continuous-time argument".into());
    }
    if runs_integrated_fail == 0 {
        diagnosis.push("the integrated dissipation inequality (30) holds on every run".into());
    }
    Some(DissipationSummary {
        runs: with.len() as u64,
        runs_integrated_violated: runs_integrated_fail,
        runs_integrated_violated_among_spec_violations: viol
            .iter()
            .filter(|(_, d)| cum_fail(d))
            .count() as u64,
        spec_violations: viol.len() as u64,
        mean_violating_period_fraction: mean_periods,
        worst_cumulative_excess: worst.1.worst_cumulative_excess,
        worst_cumulative_t: worst.1.worst_cumulative_t,
        worst_sample: worst.0.index,
        runs_premise3_violated: df_any,
        runs_premise21_violated: id_any,
        mean_premise3_violated_fraction: mean_df,
        mean_premise21_violated_fraction: mean_id,
        diagnosis,
    })
}

/// Finish a run from all Monte-Carlo rows (`rows[d]` for design `d`, indices `0..N` in
/// order): statistics, search, validation, sensitivity and verdicts.
pub fn finish(
    designs: &[&dyn TestSystem],
    vs: &VerifySettings,
    nominal: &Probe,
    rows: Vec<Vec<Row>>,
    progress: &dyn Progress,
) -> Vec<DesignReport> {
    finish_with(designs, vs, nominal, rows, progress, &Exec::detect())
}

/// [`finish`] with the batches of the search, validation and sensitivity given (the
/// report does not depend on them).
pub fn finish_with(
    designs: &[&dyn TestSystem],
    vs: &VerifySettings,
    nominal: &Probe,
    rows: Vec<Vec<Row>>,
    progress: &dyn Progress,
    exec: &Exec,
) -> Vec<DesignReport> {
    // The search's exact run count: it starts from the scenario's w (at each corner of the
    // plant's deviation box) and the worst rows.
    let corners = nominal_starts(nominal, vs).len();
    let total: u64 = designs
        .iter()
        .zip(&rows)
        .filter(|(d, _)| vs.search.enabled && d.gamma().is_some())
        .map(|(d, r)| crate::worst::planned_runs(*d, vs, corners + vs.search.starts.min(r.len())))
        .sum();
    progress.phase("worst-case search", total);
    designs
        .par_iter()
        .zip(rows.into_par_iter())
        .map(|(sys, rows)| finish_design(*sys, vs, nominal, rows, progress, exec))
        .collect()
}

/// The scenario's `w` as the search starts from it: as the scenario has it, then at each
/// other corner of the plant's deviation box (none without tolerances).
pub(crate) fn nominal_starts(nominal: &Probe, vs: &VerifySettings) -> Vec<Probe> {
    let mut out = vec![nominal.clone()];
    for d in vs.distribution.deviation_vertices() {
        if d != nominal.deviation {
            out.push(Probe {
                source: format!("{}, plant deviation {}", nominal.source, d.describe()),
                deviation: d,
                ..nominal.clone()
            });
        }
    }
    out
}

pub(crate) fn finish_design(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    nominal: &Probe,
    rows: Vec<Row>,
    progress: &dyn Progress,
    exec: &Exec,
) -> DesignReport {
    let gamma = sys.gamma();
    let (ts, substeps) = sys.sampling();
    let mc = summarise(&rows, vs, gamma.is_some());
    let dissipation = summarise_dissipation(&rows);
    let worst = worst_by(
        &rows,
        vs.search.starts.max(vs.sensitivity.probes),
        row_severity,
    );
    let worst_probes: Vec<Probe> = worst
        .iter()
        .map(|&i| sample_probe(vs, sys, rows[i].index))
        .collect();

    // The worst-case search (γ designs only).
    let search = gamma.filter(|_| vs.search.enabled).map(|_| {
        let starts: Vec<Probe> = nominal_starts(nominal, vs)
            .into_iter()
            .chain(worst_probes.iter().take(vs.search.starts).cloned())
            .collect();
        crate::worst::search_in(sys, vs, &starts, progress, exec)
    });

    // Candidates: the scenario's disturbance, the worst Monte-Carlo violations, the
    // search's best per level.
    let mut candidates = Vec::new();
    if gamma.is_some() {
        let mut probes = vec![nominal.clone()];
        let viol: Vec<usize> = worst_by(&rows, vs.validate, row_severity)
            .into_iter()
            .filter(|&i| rows[i].violation == Some(true))
            .collect();
        probes.extend(viol.iter().map(|&i| sample_probe(vs, sys, rows[i].index)));
        if let Some(s) = &search {
            probes.extend(
                s.levels
                    .iter()
                    .map(|l| l.best_probe(vs.distribution.run_horizon())),
            );
        }
        candidates = validate_candidates(sys, &probes, ts, substeps, exec);
    }
    let witness = candidates
        .iter()
        .filter(|c| c.counter_example)
        // Prefer a completed run with the largest validated margin (the clearest witness);
        // a diverged one only when no completed run violates.
        .max_by(|a, b| {
            let ka = a.fine_margin.unwrap_or(-1.0);
            let kb = b.fine_margin.unwrap_or(-1.0);
            ka.total_cmp(&kb)
        })
        .cloned();

    let lower_bound = gain_bound(sys, vs, nominal, &candidates, &rows, search.as_ref());

    // The probe set of the sensitivity and the margins: the scenario's `w`, the search's
    // best per level, the worst Monte-Carlo samples.
    let mut probes = vec![nominal.clone()];
    if let Some(s) = &search {
        probes.extend(
            s.levels
                .iter()
                .map(|l| l.best_probe(vs.distribution.run_horizon())),
        );
    }
    probes.extend(worst_probes.iter().take(vs.sensitivity.probes).cloned());
    // A run that stops at the first validated violation has its verdict here.
    let more = gamma.filter(|_| !(vs.stop_at_first && witness.is_some()));
    let sensitivity = more.map(|_| crate::worst::sensitivity_in(sys, vs, &rows, &probes, exec));
    let margins = more
        .filter(|_| vs.margins.enabled && sys.deployable())
        .map(|_| crate::margins::margins_in(sys, &vs.margins, &probes, exec));

    let verdict = match gamma {
        None => Verdict {
            status: Status::ComparisonOnly,
            samples: mc.samples,
            violations: None,
            violation_rate_upper: None,
            beta: vs.beta,
            search_evaluations: 0,
            gain_lower_bound: lower_bound.gamma_eff,
            witness: None,
            class: vs.distribution.describe(ts),
            stopped_early: false,
        },
        Some(_) => Verdict {
            status: if witness.is_some() {
                Status::Falsified
            } else {
                Status::NotFalsified
            },
            samples: mc.samples,
            violations: mc.violations,
            violation_rate_upper: mc.violation_rate_upper,
            beta: vs.beta,
            search_evaluations: search.as_ref().map_or(0, |s| s.evaluations),
            gain_lower_bound: lower_bound.gamma_eff,
            witness: witness.clone(),
            class: vs.distribution.describe(ts),
            stopped_early: false,
        },
    };

    design_report(
        sys,
        vs,
        rows,
        (mc, dissipation),
        search,
        candidates,
        lower_bound,
        (sensitivity, margins),
        verdict,
    )
}

/// One design's report from its parts, with the rows `verify.rows` keeps (`worst`: the
/// `worst_rows` largest `gamma_eff`, in index order).
#[allow(clippy::too_many_arguments)]
pub(crate) fn design_report(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    mut rows: Vec<Row>,
    (mc, dissipation): (McSummary, Option<DissipationSummary>),
    search: Option<SearchReport>,
    candidates: Vec<Candidate>,
    lower_bound: GainBound,
    (sensitivity, margins): (Option<SensitivityReport>, Option<MarginsReport>),
    verdict: Verdict,
) -> DesignReport {
    if vs.rows == RowsKept::Worst {
        let mut keep = worst_by(&rows, vs.worst_rows, |r| r.gamma_eff);
        keep.sort();
        rows = keep.into_iter().map(|i| rows[i].clone()).collect();
    }
    let (ts, substeps) = sys.sampling();
    DesignReport {
        controller: sys.controller(),
        gamma: sys.gamma(),
        eps0: sys.eps0(),
        ts,
        substeps,
        rows,
        monte_carlo: Some(mc),
        dissipation,
        search,
        candidates,
        gain_lower_bound: Some(lower_bound),
        sensitivity,
        margins,
        verdict: Some(verdict),
    }
}

/// The best lower bound on the gain: the largest `γ_eff` seen (the scenario's `w` among
/// the candidates, the rows, the search's best per level), re-simulated with twice the
/// substeps (the smaller of the two is reported).
pub(crate) fn gain_bound(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    nominal: &Probe,
    candidates: &[Candidate],
    rows: &[Row],
    search: Option<&SearchReport>,
) -> GainBound {
    let (ts, substeps) = sys.sampling();
    let mut best: (f64, Probe) = (nominal_gamma_eff(candidates, nominal), nominal.clone());
    if let Some(&i) = worst_by(rows, 1, |r| r.gamma_eff).first() {
        if rows[i].gamma_eff > best.0 {
            best = (rows[i].gamma_eff, sample_probe(vs, sys, rows[i].index));
        }
    }
    for l in search.iter().flat_map(|s| &s.levels) {
        if l.best_gamma_eff > best.0 {
            best = (
                l.best_gamma_eff,
                l.best_probe(vs.distribution.run_horizon()),
            );
        }
    }
    let fine = sys.evaluate(&best.1.input(ts, 2 * substeps));
    GainBound {
        gamma_eff: best.0.min(fine.gamma_eff),
        source: best.1.source.clone(),
        payload: best.1.payload,
    }
}

fn nominal_gamma_eff(c: &[Candidate], nominal: &Probe) -> f64 {
    c.iter()
        .find(|c| c.source == nominal.source)
        .map_or(0.0, |c| c.gamma_eff)
}

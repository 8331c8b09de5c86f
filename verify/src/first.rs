//! Verification that stops at each design's first validated violation
//! (`rled verify --stop-at-first`, and `rled tune`'s verify of the given gains): for a
//! design with a `γ`, the scenario's `w` first, then the Monte-Carlo samples in index
//! order, in rounds of [`ROUND`] samples, each round's violations validated in index order
//! (twice the substeps, as every verdict's witness); then, if no sample violates, the
//! search and the rest of the full verification. The full budget is spent only on a
//! design nothing falsifies, whose report is the full run's, byte for byte. The rounds do
//! not depend on the thread count, so neither does where a run stops.

use crate::lanes::Exec;
use crate::mc::{Progress, VerifySettings, run_samples_with, sample_probe, validate_candidates};
use crate::report::*;
use crate::system::TestSystem;
use crate::verdict::{
    design_report, finish_design, gain_bound, nominal_starts, summarise, summarise_dissipation,
};
use rayon::prelude::*;

/// Samples per round: two of the Monte-Carlo phase's tasks of 32, few enough to stop soon
/// after a violation, enough to keep two threads busy.
pub const ROUND: u64 = 64;

/// Verify every design until its first validated violation (a design without `γ`, which
/// has nothing to violate, runs its samples in full for the comparison).
pub fn verify_until_first(
    designs: &[&dyn TestSystem],
    vs: &VerifySettings,
    nominal: &Probe,
    progress: &dyn Progress,
    exec: &Exec,
) -> Vec<DesignReport> {
    let n = vs.sample_count();
    let mut rows: Vec<Vec<Row>> = vec![Vec::new(); designs.len()];
    let mut done: Vec<Option<DesignReport>> = vec![None; designs.len()];
    // The scenario's own w first, at the scenario's plant.
    let own: Vec<Vec<Candidate>> = designs
        .par_iter()
        .map(|sys| match sys.gamma() {
            Some(_) => {
                let (ts, sub) = sys.sampling();
                validate_candidates(*sys, std::slice::from_ref(nominal), ts, sub, exec)
            }
            None => Vec::new(),
        })
        .collect();
    for (k, sys) in designs.iter().enumerate() {
        if own[k].first().is_some_and(|c| c.counter_example) {
            done[k] = Some(stopped(*sys, vs, nominal, Vec::new(), own[k].clone()));
        }
    }
    progress.phase("monte carlo, up to the first validated violation", n);
    let mut next = 0;
    while next < n && done.iter().any(Option::is_none) {
        progress.checkpoint();
        let round: Vec<u64> = (next..(next + ROUND).min(n)).collect();
        let active: Vec<usize> = (0..designs.len()).filter(|&k| done[k].is_none()).collect();
        let systems: Vec<&dyn TestSystem> = active.iter().map(|&k| designs[k]).collect();
        let got = run_samples_with(&systems, vs, &round, progress, exec);
        for (&k, new) in active.iter().zip(got) {
            let sys = designs[k];
            let first = rows[k].len();
            rows[k].extend(new);
            if sys.gamma().is_none() {
                continue;
            }
            // This round's violations in index order, validated together; the first
            // that validates stops the design.
            let viol: Vec<&Row> = rows[k][first..]
                .iter()
                .filter(|r| r.violation == Some(true))
                .collect();
            if viol.is_empty() {
                continue;
            }
            let probes: Vec<Probe> = viol
                .iter()
                .map(|r| sample_probe(vs, sys, r.index))
                .collect();
            let (ts, sub) = sys.sampling();
            let cs = validate_candidates(sys, &probes, ts, sub, exec);
            if let Some(i) = cs.iter().position(|c| c.counter_example) {
                let mut candidates = own[k].clone();
                candidates.extend(cs.into_iter().take(i + 1));
                done[k] = Some(stopped(
                    sys,
                    vs,
                    nominal,
                    std::mem::take(&mut rows[k]),
                    candidates,
                ));
            }
        }
        next = round.last().map_or(n, |&i| i + 1);
    }
    // The designs nothing has falsified yet: the full finishing phase on all their rows
    // (its search may still falsify them, and then the sensitivity is skipped).
    let rest: Vec<usize> = (0..designs.len()).filter(|&k| done[k].is_none()).collect();
    let corners = nominal_starts(nominal, vs).len();
    let total: u64 = rest
        .iter()
        .filter(|&&k| vs.search.enabled && designs[k].gamma().is_some())
        .map(|&k| {
            crate::worst::planned_runs(
                designs[k],
                vs,
                corners + vs.search.starts.min(rows[k].len()),
            )
        })
        .sum();
    progress.phase("worst-case search", total);
    let finished: Vec<(usize, DesignReport)> = rest
        .par_iter()
        .map(|&k| {
            let r = rows[k].clone();
            (k, finish_design(designs[k], vs, nominal, r, progress, exec))
        })
        .collect();
    for (k, r) in finished {
        done[k] = Some(r);
    }
    done.into_iter().flatten().collect()
}

/// The report of a design stopped at a validated violation: its rows so far, the
/// candidates (the scenario's `w` first, then the round's violations up to the witness),
/// no search and no sensitivity.
fn stopped(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    nominal: &Probe,
    rows: Vec<Row>,
    candidates: Vec<Candidate>,
) -> DesignReport {
    let ts = sys.sampling().0;
    let mut mc = summarise(&rows, vs, true);
    mc.violation_rate_upper = None;
    let dissipation = summarise_dissipation(&rows);
    let lower_bound = gain_bound(sys, vs, nominal, &candidates, &rows, None);
    let witness = candidates.iter().rev().find(|c| c.counter_example).cloned();
    let verdict = Verdict {
        status: Status::Falsified,
        samples: mc.samples,
        violations: mc.violations,
        violation_rate_upper: None,
        beta: vs.beta,
        search_evaluations: 0,
        gain_lower_bound: lower_bound.gamma_eff,
        witness,
        class: vs.distribution.describe(ts),
        stopped_early: true,
    };
    design_report(
        sys,
        vs,
        rows,
        (mc, dissipation),
        None,
        candidates,
        lower_bound,
        (None, None),
        verdict,
    )
}

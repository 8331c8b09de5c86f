//! A measurement, not a check (ignored by default): the worst-case search on the
//! built-in scenario's designs with the plain and the active CMA-ES covariance update,
//! from the starts `rled verify` uses (the scenario's w and the 3 worst of its Monte-Carlo
//! samples), with the default search budget. It prints each design's best lower bound on
//! the gain; README (Calibrating the falsifier) states the numbers and the choice.
//!
//! `cargo test --release -p rled --test search_active -- --ignored --nocapture`
//! (`RLED_MEASURE_SAMPLES` sets the Monte-Carlo samples the starts are picked from;
//! default 1000, as `rled verify`).

use rled::Scenario;
use rled_verify::families::draw;
use rled_verify::lanes::Exec;
use rled_verify::worst::{SearchOptions, search_opts};
use rled_verify::{Outcome, Probe, Silent, run_samples};

#[test]
#[ignore]
fn plain_and_active_cma_on_the_arm() {
    let s = Scenario::default();
    let n: u64 = std::env::var("RLED_MEASURE_SAMPLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(s.verify.sample_count());
    let vs = &s.verify;
    let systems = rled::app::systems(&s).unwrap();
    let refs: Vec<&dyn rled_verify::TestSystem> = systems.iter().map(|b| b.as_ref()).collect();
    let idx: Vec<u64> = (0..n).collect();
    let rows = run_samples(&refs, vs, &idx, &Silent);
    let nominal = rled::app::nominal(&s);
    for (sys, rows) in refs.iter().zip(&rows) {
        let Some(g) = sys.gamma() else { continue };
        // `mc`'s start order: diverged first, then by gamma_eff, ties by index.
        let mut order: Vec<usize> = (0..rows.len()).collect();
        let key = |i: usize| {
            if rows[i].outcome == Outcome::Diverged {
                f64::MAX
            } else {
                rows[i].gamma_eff
            }
        };
        order.sort_by(|&a, &b| {
            key(b)
                .total_cmp(&key(a))
                .then(rows[a].index.cmp(&rows[b].index))
        });
        let mut starts = vec![nominal.clone()];
        for &i in order.iter().take(vs.search.starts) {
            let d = draw(&vs.distribution, vs.seed, rows[i].index, sys.channels());
            starts.push(Probe {
                source: format!("monte-carlo sample {}", rows[i].index),
                disturbance: d.disturbance,
                payload: d.payload,
                horizon: vs.distribution.run_horizon(),
            });
        }
        let best = |active: bool| {
            let o = SearchOptions {
                active,
                ..SearchOptions::default()
            };
            search_opts(*sys, vs, &starts, &Silent, &Exec::detect(), o)
                .levels
                .iter()
                .map(|l| l.best_gamma_eff)
                .fold(0.0, f64::max)
        };
        let (plain, active) = (best(false), best(true));
        eprintln!(
            "{} γ = {g}: plain {plain:.4}, active {active:.4} ({:+.2} %)",
            sys.controller(),
            100.0 * (active / plain - 1.0)
        );
    }
}

//! A measurement, not a check (ignored by default): the worst-case search on the
//! built-in scenario's designs in several variants — the plain and the active CMA-ES
//! covariance update, with and without the adjoint-free refiner, population 10 (the
//! search before the refiner) or 8 or sized to the dimension — from the starts `rled
//! verify` uses (the scenario's w and the 3 worst of its Monte-Carlo samples), with the
//! default search budget. It prints each design's best lower bound on the gain per
//! variant and the runs; docs/method.md ("Calibrating the falsifier") states the numbers and the
//! choice. `RLED_MEASURE_VARIANTS` (comma-separated names) picks variants.
//!
//! `cargo test --release -p rled --test integration search_active:: -- --ignored --nocapture`
//! (`RLED_MEASURE_SAMPLES` sets the Monte-Carlo samples the starts are picked from;
//! default 1000, as `rled verify`).

use rled::Scenario;
use rled_verify::families::draw;
use rled_verify::lanes::Exec;
use rled_verify::worst::{Lambda, SearchOptions, search_opts};
use rled_verify::{Outcome, Probe, Silent, run_samples};

#[test]
#[ignore]
fn search_variants_on_the_arm() {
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
            let d = draw(
                &vs.distribution,
                vs.seed,
                rows[i].index,
                sys.channels(),
                sys.sampling().0,
            );
            starts.push(Probe {
                source: format!("monte-carlo sample {}", rows[i].index),
                disturbance: d.disturbance,
                payload: d.payload,
                deviation: d.deviation,
                horizon: vs.distribution.run_horizon(),
            });
        }
        let base = SearchOptions::default();
        let variants: Vec<(&str, SearchOptions, usize)> = vec![
            (
                "old",
                SearchOptions {
                    refine: None,
                    ..base
                },
                10,
            ),
            (
                "old-active",
                SearchOptions {
                    refine: None,
                    active: true,
                    ..base
                },
                10,
            ),
            (
                "p8",
                SearchOptions {
                    refine: None,
                    ..base
                },
                8,
            ),
            ("p8+fd", base, 8),
            (
                "p8+fd-active",
                SearchOptions {
                    active: true,
                    ..base
                },
                8,
            ),
            (
                "lambda(n)+fd",
                SearchOptions {
                    lambda: Lambda::Dimension,
                    ..base
                },
                8,
            ),
        ];
        let pick = std::env::var("RLED_MEASURE_VARIANTS").ok();
        let mut line = format!("{} γ = {g}:", sys.controller());
        for (name, o, pop) in &variants {
            if pick
                .as_ref()
                .is_some_and(|p| !p.split(',').any(|v| v == *name))
            {
                continue;
            }
            let mut v = vs.clone();
            v.search.population = *pop;
            let r = search_opts(*sys, &v, &starts, &Silent, &Exec::detect(), *o);
            let best = r
                .levels
                .iter()
                .map(|l| l.best_gamma_eff)
                .fold(0.0, f64::max);
            line += &format!(" {name} {best:.4} ({} runs);", r.evaluations);
        }
        eprintln!("{line}");
    }
}

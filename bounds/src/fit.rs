//! Fitting `ρΔf = ζ2 s² + ζ1 s + ζ0` and `ρId = ξ4 s³ + ξ3 s² + ξ2 s + ξ1 ‖η‖ + ξ0` as
//! LPs, and validating a fit on fresh samples.
//!
//! **The LP.** Minimise the bound integrated over the domain — `∫ ρ ds` over `s ∈ [0, r]`
//! (paper mode: `[s_min, r]`), with the `ξ1‖η‖` term averaged over `‖η‖ ∈ [0, r_η]` —
//! subject to `ρ(sₖ, ηₖ) ≥ nₖ` for every sample `k` and all coefficients `≥ 0`.
//!
//! **Exact pruning.** With non-negative coefficients `ρ` is non-decreasing in `s` and in
//! `‖η‖`, so a sample `k` whose constraint is implied by another sample `j` with
//! `sⱼ ≤ sₖ`, `ηⱼ ≤ ηₖ`, `nⱼ ≥ nₖ` can be dropped without changing the feasible set. Only
//! the non-dominated samples (a staircase of a few hundred) are handed to Clarabel; the
//! count is reported, and every fitting sample is checked after the solve.
//!
//! **Solver tolerance.** Clarabel meets constraints to about 1e-8. The largest remaining
//! violation over the fitting samples is added, visibly (`tolerance_lift`), to the
//! constant coefficient (paper mode: to the linear one, divided by `s`), so the fitted
//! bound is `≥` every fitting sample exactly.

use crate::settings::FitMode;
use crate::solver::lp_nonneg;
use serde::{Deserialize, Serialize};

/// Which bounding function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Quantity {
    /// `ρΔf`, coefficients `[ζ0, ζ1, ζ2]`.
    Zeta,
    /// `ρId`, coefficients `[ξ0, ξ1, ξ2, ξ3, ξ4]`.
    Xi,
}

impl Quantity {
    /// Number of coefficients.
    pub fn len(self) -> usize {
        match self {
            Quantity::Zeta => 3,
            Quantity::Xi => 5,
        }
    }

    /// Always false (there are coefficients).
    pub fn is_empty(self) -> bool {
        false
    }

    /// The basis functions at `(s, ‖η‖)`, in coefficient order.
    fn basis(self, s: f64, eta: f64) -> Vec<f64> {
        match self {
            Quantity::Zeta => vec![1.0, s, s * s],
            Quantity::Xi => vec![1.0, eta, s, s * s, s * s * s],
        }
    }

    /// `∫ basis ds` over `[s0, r]` (with `‖η‖` averaged over `[0, r_η]`).
    fn weights(self, s0: f64, r: f64, r_eta: f64) -> Vec<f64> {
        let p = |k: i32| (r.powi(k + 1) - s0.powi(k + 1)) / f64::from(k + 1);
        match self {
            Quantity::Zeta => vec![p(0), p(1), p(2)],
            Quantity::Xi => vec![p(0), p(0) * 0.5 * r_eta, p(1), p(2), p(3)],
        }
    }

    /// Index of the coefficient that lifts a paper-mode fit (the term linear in `s`).
    fn linear_index(self) -> usize {
        match self {
            Quantity::Zeta => 1,
            Quantity::Xi => 2,
        }
    }
}

/// `ρ(s, ‖η‖)` with coefficients in the order of [`Quantity`].
pub fn eval(q: Quantity, c: &[f64], s: f64, eta: f64) -> f64 {
    match q {
        Quantity::Zeta => (c[2] * s + c[1]) * s + c[0],
        Quantity::Xi => ((c[4] * s + c[3]) * s + c[2]) * s + c[1] * eta + c[0],
    }
}

/// One sampled norm: `s = ‖ē‖`, `‖η‖`, and the norm to bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// `‖ē‖`.
    pub s: f64,
    /// `‖η‖`.
    pub eta: f64,
    /// `‖Δf‖` or `‖İ_d‖`.
    pub n: f64,
}

/// Indices of the non-dominated points (see the module docs); exact for fits whose basis
/// is non-decreasing in `s` and `‖η‖`.
pub fn non_dominated(points: &[Point]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        points[a]
            .s
            .total_cmp(&points[b].s)
            .then(points[a].eta.total_cmp(&points[b].eta))
            .then(points[b].n.total_cmp(&points[a].n))
    });
    // Ranks of ‖η‖ (equal values share a rank) for a Fenwick tree of prefix maxima.
    let mut etas: Vec<f64> = points.iter().map(|p| p.eta).collect();
    etas.sort_by(f64::total_cmp);
    etas.dedup();
    let mut tree = vec![f64::NEG_INFINITY; etas.len() + 1];
    let mut keep = Vec::new();
    for &k in &order {
        let rank = etas.partition_point(|&e| e < points[k].eta) + 1;
        let mut best = f64::NEG_INFINITY;
        let mut i = rank;
        while i > 0 {
            best = best.max(tree[i]);
            i &= i - 1;
        }
        if best >= points[k].n {
            continue;
        }
        keep.push(k);
        let mut i = rank;
        while i < tree.len() {
            tree[i] = tree[i].max(points[k].n);
            i += i & i.wrapping_neg();
        }
    }
    keep.sort_unstable();
    keep
}

/// How a bound fares on a sample set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// `"pass"` (no sample above the bound), `"fail"`, or `"not-solved"`.
    pub status: String,
    /// Samples inside the fit's domain.
    pub samples: usize,
    /// Samples with `n > ρ`.
    pub violated: usize,
    /// `violated / samples`.
    pub fraction_violated: f64,
    /// Largest `n − ρ` (0 if none).
    pub max_violation: f64,
    /// Largest `(n − ρ)/ρ` (0 if none).
    pub max_relative_violation: f64,
    /// `max n/ρ`: the smallest factor on the coefficients that would pass this set.
    pub factor_needed: f64,
    /// Paper mode only: the same figures for the samples with `s < s_min`, outside the
    /// fit's domain (expected to fail: `ρ(0) = 0` there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below_s_min: Option<Box<Validation>>,
}

fn tally(q: Quantity, c: &[f64], pts: impl Iterator<Item = Point>) -> Validation {
    let (mut n, mut viol, mut maxv, mut maxr, mut factor) =
        (0usize, 0usize, 0.0f64, 0.0f64, 0.0f64);
    for p in pts {
        n += 1;
        let rho = eval(q, c, p.s, p.eta);
        let d = p.n - rho;
        if d > 0.0 {
            viol += 1;
            maxv = maxv.max(d);
            maxr = maxr.max(if rho > 0.0 { d / rho } else { f64::INFINITY });
        }
        factor = factor.max(if rho > 0.0 {
            p.n / rho
        } else if p.n > 0.0 {
            f64::INFINITY
        } else {
            0.0
        });
    }
    Validation {
        status: if viol == 0 { "pass" } else { "fail" }.into(),
        samples: n,
        violated: viol,
        fraction_violated: if n > 0 { viol as f64 / n as f64 } else { 0.0 },
        max_violation: maxv,
        max_relative_violation: maxr,
        factor_needed: factor,
        below_s_min: None,
    }
}

/// Validate coefficients `c` on `points` over the domain of `mode`.
pub fn validate(q: Quantity, mode: FitMode, c: &[f64], points: &[Point], s_min: f64) -> Validation {
    match mode {
        FitMode::Full => tally(q, c, points.iter().copied()),
        FitMode::Paper => {
            let mut v = tally(q, c, points.iter().copied().filter(|p| p.s >= s_min));
            v.below_s_min = Some(Box::new(tally(
                q,
                c,
                points.iter().copied().filter(|p| p.s < s_min),
            )));
            v
        }
    }
}

/// One fitted bounding function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// `full` or `paper`.
    pub mode: FitMode,
    /// Paper mode: the fit is valid for `s ≥ s_min` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub valid_for_s_at_least: Option<f64>,
    /// The LP's coefficients (after the tolerance lift), in gains order
    /// (`[ζ0, ζ1, ζ2]` or `[ξ0, …, ξ4]`).
    pub fitted: Vec<f64>,
    /// `fitted × safety_factor`: what is validated and applied.
    pub applied: Vec<f64>,
    /// The visible safety factor.
    pub safety_factor: f64,
    /// Clarabel's status of the LP.
    pub lp_status: String,
    /// LP solved.
    pub lp_solved: bool,
    /// LP objective (the integrated bound).
    pub lp_objective: f64,
    /// LP iterations.
    pub lp_iterations: u32,
    /// Fitting samples in the fit's domain.
    pub samples: usize,
    /// Constraints after exact pruning of dominated samples.
    pub constraints: usize,
    /// What was added to cover Clarabel's tolerance (see the module docs).
    pub tolerance_lift: f64,
    /// Largest `n − ρ` over all fitting samples after the lift (`≤ 0`).
    pub fit_max_violation: f64,
    /// The applied coefficients on the fresh validation samples.
    pub validation: Validation,
}

/// Fit `q` in `mode` to `points`, validate on `fresh`.
#[allow(clippy::too_many_arguments)]
pub fn fit(
    q: Quantity,
    mode: FitMode,
    points: &[Point],
    fresh: &[Point],
    r: f64,
    r_eta: f64,
    s_min: f64,
    safety_factor: f64,
) -> Fit {
    let (s0, first) = match mode {
        FitMode::Full => (0.0, 0),
        FitMode::Paper => (s_min, 1),
    };
    let dom: Vec<Point> = points
        .iter()
        .copied()
        .filter(|p| p.s >= s0 && p.n.is_finite())
        .collect();
    let keep = non_dominated(&dom);
    let w = q.weights(s0, r, r_eta);
    let c: Vec<f64> = w[first..].to_vec();
    let g: Vec<Vec<f64>> = keep
        .iter()
        .map(|&k| {
            q.basis(dom[k].s, dom[k].eta)[first..]
                .iter()
                .map(|b| -b)
                .collect()
        })
        .collect();
    let h: Vec<f64> = keep.iter().map(|&k| -dom[k].n).collect();
    let sol = lp_nonneg(&c, &g, &h);
    let mut coef = vec![0.0; q.len()];
    if sol.x.len() == c.len() {
        for (i, x) in sol.x.iter().enumerate() {
            coef[first + i] = x.max(0.0);
        }
    } else {
        coef.iter_mut().for_each(|x| *x = f64::NAN);
    }
    // Lift by the largest remaining violation (solver tolerance), visibly.
    let max_n = dom.iter().map(|p| p.n).fold(0.0, f64::max);
    let slack = 4.0 * f64::EPSILON * max_n.max(1.0);
    let mut lift = 0.0;
    if sol.solved {
        match mode {
            FitMode::Full => {
                let v = dom
                    .iter()
                    .map(|p| p.n - eval(q, &coef, p.s, p.eta))
                    .fold(f64::NEG_INFINITY, f64::max);
                if v > 0.0 {
                    lift = v + slack;
                    coef[0] += lift;
                }
            }
            FitMode::Paper => {
                let v = dom
                    .iter()
                    .map(|p| (p.n - eval(q, &coef, p.s, p.eta)) / p.s)
                    .fold(f64::NEG_INFINITY, f64::max);
                if v > 0.0 {
                    lift = v + slack / s_min;
                    coef[q.linear_index()] += lift;
                }
            }
        }
    }
    let fit_max_violation = dom
        .iter()
        .map(|p| p.n - eval(q, &coef, p.s, p.eta))
        .fold(f64::NEG_INFINITY, f64::max);
    let applied: Vec<f64> = coef.iter().map(|x| x * safety_factor).collect();
    let mut validation = validate(q, mode, &applied, fresh, s_min);
    if !sol.solved {
        validation.status = "not-solved".into();
    }
    Fit {
        mode,
        valid_for_s_at_least: (mode == FitMode::Paper).then_some(s_min),
        fitted: coef,
        applied,
        safety_factor,
        lp_status: sol.status,
        lp_solved: sol.solved,
        lp_objective: sol.objective,
        lp_iterations: sol.iterations,
        samples: dom.len(),
        constraints: keep.len(),
        tolerance_lift: lift,
        fit_max_violation,
        validation,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cloud(seed: u64, n: usize) -> Vec<Point> {
        // n ≤ 0.5 + 3s + 2s² + 0.7η, reached with random shortfalls.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let s = rng.random_range(0.0..1.0);
                let eta = rng.random_range(0.0..1.0);
                let top = 0.5 + 3.0 * s + 2.0 * s * s + 0.7 * eta;
                Point {
                    s,
                    eta,
                    n: top * rng.random_range(0.5..1.0f64).sqrt(),
                }
            })
            .collect()
    }

    #[test]
    fn pruning_is_exact() {
        let pts = cloud(3, 3000);
        let keep = non_dominated(&pts);
        assert!(keep.len() < pts.len() / 2, "{}", keep.len());
        // Every dropped point is dominated by a kept one.
        for (k, p) in pts.iter().enumerate() {
            if keep.binary_search(&k).is_err() {
                assert!(
                    keep.iter()
                        .any(|&j| pts[j].s <= p.s && pts[j].eta <= p.eta && pts[j].n >= p.n)
                );
            }
        }
        // And the LP over the kept points equals the LP over all points.
        let all: Vec<Vec<f64>> = pts
            .iter()
            .map(|p| Quantity::Xi.basis(p.s, p.eta).iter().map(|b| -b).collect())
            .collect();
        let h: Vec<f64> = pts.iter().map(|p| -p.n).collect();
        let w = Quantity::Xi.weights(0.0, 1.0, 1.0);
        let full = lp_nonneg(&w, &all, &h);
        let f = fit(Quantity::Xi, FitMode::Full, &pts, &pts, 1.0, 1.0, 0.05, 1.0);
        assert!(full.solved && f.lp_solved);
        assert!((full.objective - f.lp_objective).abs() < 1e-7 * full.objective.abs());
    }

    #[test]
    fn fitted_bound_covers_every_fitting_point() {
        for (q, mode) in [
            (Quantity::Zeta, FitMode::Full),
            (Quantity::Zeta, FitMode::Paper),
            (Quantity::Xi, FitMode::Full),
            (Quantity::Xi, FitMode::Paper),
        ] {
            let pts = cloud(9, 20_000);
            let f = fit(q, mode, &pts, &cloud(10, 20_000), 1.0, 1.0, 0.05, 1.0);
            assert!(f.lp_solved, "{q:?} {mode:?}: {}", f.lp_status);
            let s0 = if mode == FitMode::Paper { 0.05 } else { 0.0 };
            for p in pts.iter().filter(|p| p.s >= s0) {
                assert!(
                    eval(q, &f.fitted, p.s, p.eta) >= p.n,
                    "{q:?} {mode:?} at {p:?}"
                );
            }
            assert!(f.fit_max_violation <= 0.0);
            assert!(f.fitted.iter().all(|&c| c >= 0.0));
            if mode == FitMode::Paper {
                assert_eq!(f.fitted[0], 0.0);
            }
        }
    }

    #[test]
    fn validation_catches_a_truncated_bound() {
        let pts = cloud(21, 20_000);
        let fresh = cloud(22, 20_000);
        let f = fit(
            Quantity::Xi,
            FitMode::Full,
            &pts,
            &fresh,
            1.0,
            1.0,
            0.05,
            1.0,
        );
        // Generous: a 10 % safety factor passes this validation set …
        let ok: Vec<f64> = f.fitted.iter().map(|c| c * 1.1).collect();
        assert_eq!(
            validate(Quantity::Xi, FitMode::Full, &ok, &fresh, 0.05).status,
            "pass"
        );
        // … and dropping the cubic term (a truncated bound) is caught.
        let mut cut = ok.clone();
        cut[4] = 0.0;
        cut[3] = 0.0;
        let v = validate(Quantity::Xi, FitMode::Full, &cut, &fresh, 0.05);
        assert_eq!(v.status, "fail");
        assert!(v.violated > 0 && v.max_violation > 0.0 && v.factor_needed > 1.0);
    }

    #[test]
    fn paper_mode_reports_the_region_below_s_min() {
        let pts = cloud(31, 5000);
        let f = fit(
            Quantity::Zeta,
            FitMode::Paper,
            &pts,
            &cloud(32, 5000),
            1.0,
            1.0,
            0.05,
            1.0,
        );
        let below = f.validation.below_s_min.as_ref().unwrap();
        // n ≥ 0.5·√0.5 > 0 = ρ(0) near s = 0: those points must show as violated.
        assert!(below.samples > 0 && below.violated > 0);
    }
}

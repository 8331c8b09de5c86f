//! A small CMA-ES (Hansen, *The CMA Evolution Strategy: A Tutorial*, arXiv:1604.00772,
//! default parameters of Table 1), maximising a black-box function. Deterministic for a
//! given generator; the caller evaluates each generation (in parallel if it likes).
//! Optionally with the active covariance update (the tutorial's negative weights, Eq. 53,
//! and the rescaling of Eq. 46): [`Cmaes::set_active`].

use nalgebra::{DMatrix, DVector};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::Rng;

/// A uniform number in `[0, 1)` from 53 random bits.
pub fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal number (Box–Muller).
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - uniform(rng); // (0, 1]
    let u2 = uniform(rng);
    (-2.0 * libm::log(u1)).sqrt() * libm::cos(std::f64::consts::TAU * u2)
}

/// Two independent standard normal numbers (both outputs of one Box–Muller draw).
pub fn normal_pair(rng: &mut ChaCha8Rng) -> (f64, f64) {
    let u1 = 1.0 - uniform(rng); // (0, 1]
    let u2 = uniform(rng);
    let r = (-2.0 * libm::log(u1)).sqrt();
    let a = std::f64::consts::TAU * u2;
    (r * libm::cos(a), r * libm::sin(a))
}

/// CMA-ES state.
#[derive(Debug, Clone)]
pub struct Cmaes {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    /// The negative weights of ranks `μ + 1 … λ` (the active update), already scaled.
    neg_weights: Vec<f64>,
    active: bool,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chin: f64,
    /// The mean.
    pub mean: DVector<f64>,
    /// The step size.
    pub sigma: f64,
    c: DMatrix<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    pc: DVector<f64>,
    ps: DVector<f64>,
    generation: usize,
    z: Vec<DVector<f64>>,
}

impl Cmaes {
    /// Start at `mean` with step `sigma`; `lambda = None` takes `4 + ⌊3 ln n⌋`.
    pub fn new(mean: Vec<f64>, sigma: f64, lambda: Option<usize>) -> Self {
        let n = mean.len().max(1);
        let nf = n as f64;
        let lambda = lambda
            .unwrap_or(4 + (3.0 * nf.ln()).floor() as usize)
            .max(2);
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| libm::log((lambda as f64 + 1.0) / 2.0) - libm::log((i + 1) as f64))
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        // Ranks μ + 1 … λ: w'_i = ln((λ + 1)/2) − ln i < 0, scaled to sum to
        // −min(α_μ⁻, α_μeff⁻, α_posdef⁻) (tutorial, Eq. 53).
        let neg_raw: Vec<f64> = (mu..lambda)
            .map(|i| libm::log((lambda as f64 + 1.0) / 2.0) - libm::log((i + 1) as f64))
            .collect();
        let neg_sum: f64 = neg_raw.iter().map(|w| w.abs()).sum();
        let mueff_neg = if neg_raw.is_empty() {
            0.0
        } else {
            neg_sum * neg_sum / neg_raw.iter().map(|w| w * w).sum::<f64>()
        };
        let alpha = (1.0 + c1 / cmu)
            .min(1.0 + 2.0 * mueff_neg / (mueff + 2.0))
            .min((1.0 - c1 - cmu) / (nf * cmu));
        let neg_weights: Vec<f64> = neg_raw
            .iter()
            .map(|w| {
                if neg_sum > 0.0 {
                    alpha * w / neg_sum
                } else {
                    0.0
                }
            })
            .collect();
        let chin = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Self {
            n,
            lambda,
            mu,
            weights,
            neg_weights,
            active: false,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chin,
            mean: DVector::from_vec(if mean.is_empty() { vec![0.0] } else { mean }),
            sigma,
            c: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            pc: DVector::zeros(n),
            ps: DVector::zeros(n),
            generation: 0,
            z: Vec::new(),
        }
    }

    /// Switch the active covariance update on or off: the `λ − μ` worst candidates of a
    /// generation enter the rank-μ update with negative weights, their steps rescaled to
    /// the Mahalanobis length `√n` (`w°_i = w_i · n / ‖C^{-1/2} y_i‖²`), which removes
    /// variance from directions that did badly; the weights' sum is capped so that `C`
    /// stays positive definite (`α_posdef⁻`). The mean update is unchanged.
    pub fn set_active(&mut self, on: bool) {
        self.active = on;
    }

    /// Whether the active covariance update is on.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// The covariance matrix `C` (without `σ²`).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.c
    }

    /// Population size.
    pub fn lambda(&self) -> usize {
        self.lambda
    }

    /// The dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The state carried onto a finer grid `x' = P x` (`P` repeats each of the first
    /// `blocks · segments` coordinates `factor` times, block by block, and keeps the
    /// trailing ones): mean and conjugate path `P m`, `P p_c`; covariance `P C Pᵀ` plus the
    /// mean eigenvalue of `C` on the new (within-segment) directions, so they are explored
    /// at the scale learnt so far; the same σ; the step-size path restarts at 0 (its
    /// length is calibrated to the dimension). Strategy parameters are those of the new
    /// dimension with population `lambda`.
    pub fn refine(
        &self,
        blocks: usize,
        segments: usize,
        factor: usize,
        lambda: Option<usize>,
    ) -> Self {
        let coarse = blocks * segments;
        assert!(
            coarse <= self.n,
            "refine: {blocks}×{segments} > dimension {}",
            self.n
        );
        let extra = self.n - coarse;
        let fine = coarse * factor + extra;
        let map = |i: usize| {
            if i < coarse * factor {
                i / factor
            } else {
                i - coarse * factor + coarse
            }
        };
        let p = DMatrix::from_fn(fine, self.n, |i, j| if map(i) == j { 1.0 } else { 0.0 });
        let mean: Vec<f64> = (&p * &self.mean).iter().copied().collect();
        let mut es = Self::new(mean, self.sigma, lambda);
        es.active = self.active;
        let detail = self.c.trace() / self.n as f64;
        let mut c = &p * &self.c * p.transpose();
        // I − P (PᵀP)⁻¹ Pᵀ: the directions that average to 0 within each coarse segment.
        for i in 0..fine {
            for j in 0..fine {
                if map(i) == map(j) && i < coarse * factor {
                    let q = if i == j { 1.0 } else { 0.0 } - 1.0 / factor as f64;
                    c[(i, j)] += detail * q;
                }
            }
        }
        es.c = (&c + c.transpose()) * 0.5;
        let eig = es.c.clone().symmetric_eigen();
        es.b = eig.eigenvectors;
        es.d = eig.eigenvalues.map(|l| l.max(1e-20).sqrt());
        es.pc = &p * &self.pc;
        es
    }

    /// Move the mean (e.g. to a better point found outside the strategy), keeping the
    /// covariance, σ and paths.
    pub fn set_mean(&mut self, mean: &[f64]) {
        assert_eq!(mean.len(), self.n, "set_mean: dimension");
        self.mean = DVector::from_column_slice(mean);
    }

    /// Draw one generation of candidates.
    pub fn ask(&mut self, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
        self.z = (0..self.lambda)
            .map(|_| DVector::from_fn(self.n, |_, _| normal(rng)))
            .collect();
        self.z
            .iter()
            .map(|z| {
                let y = &self.b * z.component_mul(&self.d);
                (&self.mean + y * self.sigma).iter().copied().collect()
            })
            .collect()
    }

    /// Update from the fitness (to be maximised) of the last generation, in `ask` order.
    /// Non-finite fitness ranks last.
    pub fn tell(&mut self, fitness: &[f64]) {
        let n = self.n as f64;
        let mut order: Vec<usize> = (0..self.lambda).collect();
        let key = |i: usize| {
            if fitness[i].is_finite() {
                fitness[i]
            } else {
                f64::NEG_INFINITY
            }
        };
        order.sort_by(|&a, &b| key(b).total_cmp(&key(a)).then(a.cmp(&b)));
        let ys: Vec<DVector<f64>> = self
            .z
            .iter()
            .map(|z| &self.b * z.component_mul(&self.d))
            .collect();
        let mut yw = DVector::zeros(self.n);
        let mut zw = DVector::zeros(self.n);
        for (k, &i) in order.iter().take(self.mu).enumerate() {
            yw += &ys[i] * self.weights[k];
            zw += &self.z[i] * self.weights[k];
        }
        self.mean += &yw * self.sigma;
        self.generation += 1;
        // C^{-1/2} y_w = B z_w.
        let bz = &self.b * &zw;
        self.ps = &self.ps * (1.0 - self.cs) + bz * (self.cs * (2.0 - self.cs) * self.mueff).sqrt();
        let psn = self.ps.norm();
        let hsig =
            psn / (1.0 - (1.0 - self.cs).powi(2 * self.generation as i32)).sqrt() / self.chin
                < 1.4 + 2.0 / (n + 1.0);
        let hs = if hsig { 1.0 } else { 0.0 };
        self.pc = &self.pc * (1.0 - self.cc)
            + &yw * (hs * (self.cc * (2.0 - self.cc) * self.mueff).sqrt());
        let mut rank_mu = DMatrix::zeros(self.n, self.n);
        for (k, &i) in order.iter().take(self.mu).enumerate() {
            rank_mu += &ys[i] * ys[i].transpose() * self.weights[k];
        }
        // Σ w_j: 1 for the positive weights, less with the negative ones.
        let mut wsum = 1.0;
        if self.active {
            for (k, &i) in order.iter().skip(self.mu).enumerate() {
                let w = self.neg_weights[k];
                // ‖C^{-1/2} y‖ = ‖B z‖ = ‖z‖.
                let zz = self.z[i].norm_squared();
                let wo = if zz > 0.0 { w * n / zz } else { 0.0 };
                rank_mu += &ys[i] * ys[i].transpose() * wo;
                wsum += w;
            }
        }
        let delta = (1.0 - hs) * self.cc * (2.0 - self.cc);
        self.c = &self.c * (1.0 - self.c1 - self.cmu * wsum + self.c1 * delta)
            + &self.pc * self.pc.transpose() * self.c1
            + rank_mu * self.cmu;
        self.sigma *= libm::exp((self.cs / self.damps) * (psn / self.chin - 1.0));
        // Re-factor C = B diag(d²) Bᵀ (symmetrised first).
        let sym = (&self.c + self.c.transpose()) * 0.5;
        let eig = sym.clone().symmetric_eigen();
        self.b = eig.eigenvectors;
        self.d = eig.eigenvalues.map(|l| l.max(1e-20).sqrt());
        self.c = sym;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::SeedableRng;

    fn maximise(f: impl Fn(&[f64]) -> f64, x0: Vec<f64>, gens: usize) -> (Vec<f64>, f64) {
        maximise_with(f, x0, gens, false, |_| {})
    }

    /// `maximise`, optionally with the active update, calling `check` after every `tell`.
    fn maximise_with(
        f: impl Fn(&[f64]) -> f64,
        x0: Vec<f64>,
        gens: usize,
        active: bool,
        mut check: impl FnMut(&Cmaes),
    ) -> (Vec<f64>, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut es = Cmaes::new(x0.clone(), 0.5, None);
        es.set_active(active);
        let mut best = (x0.clone(), f(&x0));
        for _ in 0..gens {
            let xs = es.ask(&mut rng);
            let fs: Vec<f64> = xs.iter().map(|x| f(x)).collect();
            for (x, &v) in xs.iter().zip(&fs) {
                if v > best.1 {
                    best = (x.clone(), v);
                }
            }
            es.tell(&fs);
            check(&es);
        }
        best
    }

    /// The negated sphere and the negated Rosenbrock function (maximum 0 at 0 and at 1).
    #[test]
    fn finds_optima() {
        let (x, v) = maximise(
            |x| -x.iter().map(|a| (a - 0.3) * (a - 0.3)).sum::<f64>(),
            vec![2.0; 8],
            150,
        );
        assert!(v > -1e-8, "{v} at {x:?}");
        let rosen = |x: &[f64]| {
            -(0..x.len() - 1)
                .map(|i| 100.0 * (x[i + 1] - x[i] * x[i]).powi(2) + (1.0 - x[i]).powi(2))
                .sum::<f64>()
        };
        let (_, v) = maximise(rosen, vec![0.0; 4], 600);
        assert!(v > -1e-6, "{v}");
    }

    /// Same seed, same path.
    #[test]
    fn deterministic() {
        let f = |x: &[f64]| -(x[0] - 1.0).powi(2) - (x[1] + 2.0).powi(2);
        assert_eq!(
            maximise(f, vec![0.0, 0.0], 20),
            maximise(f, vec![0.0, 0.0], 20)
        );
    }

    fn rosen(x: &[f64]) -> f64 {
        -(0..x.len() - 1)
            .map(|i| 100.0 * (x[i + 1] - x[i] * x[i]).powi(2) + (1.0 - x[i]).powi(2))
            .sum::<f64>()
    }

    /// The smallest eigenvalue of the strategy's `C`, and its condition number.
    fn spectrum(es: &Cmaes) -> (f64, f64) {
        let e = es.covariance().clone().symmetric_eigen().eigenvalues;
        let lo = e.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = e.iter().copied().fold(0.0, f64::max);
        (lo, hi / lo)
    }

    /// With the active update: still the sphere's and Rosenbrock's optima, and `C` stays
    /// symmetric positive definite after every update (the `α_posdef⁻` cap).
    #[test]
    fn active_update_converges_and_keeps_c_positive_definite() {
        let mut min_eig = f64::INFINITY;
        let mut check = |es: &Cmaes| {
            assert!(es.is_active());
            let c = es.covariance();
            assert!((c - c.transpose()).abs().max() == 0.0, "C not symmetric");
            min_eig = min_eig.min(spectrum(es).0);
        };
        let (x, v) = maximise_with(
            |x| -x.iter().map(|a| (a - 0.3) * (a - 0.3)).sum::<f64>(),
            vec![2.0; 8],
            150,
            true,
            &mut check,
        );
        assert!(v > -1e-8, "{v} at {x:?}");
        let (_, v) = maximise_with(rosen, vec![0.0; 4], 600, true, &mut check);
        assert!(v > -1e-6, "{v}");
        assert!(min_eig > 0.0, "C lost definiteness: λmin = {min_eig}");
    }

    /// The negative weights: `λ − μ` of them, negative, summing to
    /// `−min(1 + c1/cμ, 1 + 2 μeff⁻/(μeff + 2), (1 − c1 − cμ)/(n cμ))` (tutorial, Eq. 53),
    /// recomputed here from the tutorial's formulas for n = 10, λ = 10.
    #[test]
    fn negative_weights_follow_the_tutorial() {
        let es = Cmaes::new(vec![0.0; 10], 1.0, Some(10));
        let (n, lambda, mu) = (10.0_f64, 10usize, 5usize);
        let wp: Vec<f64> = (1..=lambda)
            .map(|i| libm::log(5.5) - libm::log(i as f64))
            .collect();
        let pos: f64 = wp[..mu].iter().sum();
        let mueff = pos * pos / wp[..mu].iter().map(|w| w * w).sum::<f64>();
        let neg: f64 = wp[mu..].iter().map(|w| w.abs()).sum();
        let mueff_neg = neg * neg / wp[mu..].iter().map(|w| w * w).sum::<f64>();
        let c1 = 2.0 / ((n + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((n + 2.0).powi(2) + mueff));
        let alpha = [
            1.0 + c1 / cmu,
            1.0 + 2.0 * mueff_neg / (mueff + 2.0),
            (1.0 - c1 - cmu) / (n * cmu),
        ]
        .into_iter()
        .fold(f64::INFINITY, f64::min);
        assert_eq!(es.neg_weights.len(), lambda - mu);
        assert!(es.neg_weights.iter().all(|&w| w < 0.0));
        let sum: f64 = es.neg_weights.iter().sum();
        assert!((sum + alpha).abs() < 1e-12, "{sum} vs −{alpha}");
        // Ordered: the worst candidate gets the most negative weight.
        assert!(es.neg_weights.windows(2).all(|w| w[0] > w[1]));
    }

    /// What the active update is for (Jastrebski & Arnold 2006; Hansen & Ros 2010): on an
    /// ill-conditioned ellipsoid it learns the small axes sooner, so it reaches a target
    /// in fewer generations than the plain update from the same seed.
    #[test]
    fn active_update_is_faster_on_an_ellipsoid() {
        let n = 10;
        let f = |x: &[f64]| {
            -(0..n)
                .map(|i| 1e4f64.powf(i as f64 / (n - 1) as f64) * x[i] * x[i])
                .sum::<f64>()
        };
        let gens_to = |active: bool| {
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let mut es = Cmaes::new(vec![1.0; n], 0.5, None);
            es.set_active(active);
            for g in 0..5000 {
                let xs = es.ask(&mut rng);
                let fs: Vec<f64> = xs.iter().map(|x| f(x)).collect();
                if fs.iter().any(|&v| v > -1e-10) {
                    return g;
                }
                es.tell(&fs);
            }
            5000
        };
        let (plain, active) = (gens_to(false), gens_to(true));
        eprintln!("ellipsoid 1e4, n = 10, to 1e-10: plain {plain}, active {active} generations");
        assert!(active < plain, "active {active} vs plain {plain}");
    }
}

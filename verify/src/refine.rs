//! An adjoint-free local refiner for the worst-case search: gradient ascent on the energy
//! sphere with a forward-difference gradient and a batched line search, using only
//! objective values (so every run goes through `evaluate_batch`, in lanes, and the result
//! does not depend on the lane width or the thread count).
//!
//! The point `x` is a search point of `worst::decode`: `n_signal` signal coordinates (the
//! input's values, which `decode` scales to the level's energy, so the objective does not
//! depend on their scale), then coordinates the refiner leaves alone (the payload). The
//! gradient is taken in a block subspace — `blocks` equal runs of consecutive signal
//! coordinates, each perturbed as a whole — so that its cost (`blocks` runs) is affordable
//! on a fine grid; the step moves the fine point along that gradient, minus its radial
//! part (the objective is scale invariant, so a radial step changes nothing).

/// The refiner's fixed parameters (no randomness: same start, same path).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ascent {
    /// Gradient steps.
    pub steps: usize,
    /// Forward-difference step, added to each coordinate of a block (the signal
    /// coordinates have root mean square 1).
    pub h: f64,
    /// The first line-search scale: candidates at `τ·2^(j−3)`, `j = 0 … line − 1`, times the
    /// signal's length, along the unit ascent direction.
    pub tau: f64,
    /// Line-search candidates per step (one batch).
    pub line: usize,
    /// Conjugate directions (Polak–Ribière, restarted when β < 0 or a step fails) instead
    /// of the plain gradient.
    pub conjugate: bool,
}

impl Ascent {
    /// Runs of one step with `blocks` gradient directions.
    pub fn runs_per_step(&self, blocks: usize) -> usize {
        blocks + self.line
    }
}

/// What [`ascend`] ends with.
#[derive(Debug, Clone, PartialEq)]
pub struct Ascended {
    /// The best point (signal rescaled to root mean square 1).
    pub x: Vec<f64>,
    /// Its objective.
    pub f: f64,
    /// Runs done (a step whose gradient vanishes ends the ascent early).
    pub runs: usize,
}

/// The forward-difference gradient of `f` at `x` in the block directions: `(f(x + h e_k) −
/// f(x)) / h` for each block indicator `e_k` of `blocks` equal consecutive runs of the first
/// `n_signal` coordinates; `f0 = f(x)`; `eval` evaluates a batch of points, in order.
pub fn fd_gradient(
    x: &[f64],
    f0: f64,
    n_signal: usize,
    blocks: usize,
    h: f64,
    eval: &mut dyn FnMut(&[Vec<f64>]) -> Vec<f64>,
) -> Vec<f64> {
    let size = n_signal / blocks;
    let pts: Vec<Vec<f64>> = (0..blocks)
        .map(|k| {
            let mut p = x.to_vec();
            p[k * size..(k + 1) * size].iter_mut().for_each(|a| *a += h);
            p
        })
        .collect();
    eval(&pts).into_iter().map(|f| (f - f0) / h).collect()
}

fn rms_normalise(x: &mut [f64], n_signal: usize) {
    let s = &mut x[..n_signal];
    let rms = (s.iter().map(|a| a * a).sum::<f64>() / n_signal as f64).sqrt();
    if rms > 0.0 && rms.is_finite() {
        s.iter_mut().for_each(|a| *a /= rms);
    }
}

/// Gradient ascent from `x0` (objective `f0`): per step the forward-difference gradient in
/// the `blocks` block directions (one batch of `blocks` runs), its radial part removed, then
/// `p.line` points along it (one batch); the best of them is taken if it improves, and its
/// scale is the next step's `τ`; otherwise `τ` shrinks 16-fold. `blocks` must divide
/// `n_signal`. Every point evaluated goes through `eval`, which returns its objective (to
/// be maximised).
pub fn ascend(
    x0: &[f64],
    f0: f64,
    n_signal: usize,
    blocks: usize,
    p: &Ascent,
    eval: &mut dyn FnMut(&[Vec<f64>]) -> Vec<f64>,
) -> Ascended {
    assert!(
        blocks > 0 && n_signal % blocks == 0,
        "ascend: {blocks} blocks of {n_signal}"
    );
    let mut x = x0.to_vec();
    rms_normalise(&mut x, n_signal);
    let mut f = f0;
    let mut tau = p.tau;
    let mut runs = 0;
    let size = n_signal / blocks;
    // The last gradient (block coordinates) and direction (fine grid), for conjugacy.
    let mut prev: Option<(Vec<f64>, Vec<f64>)> = None;
    for _ in 0..p.steps {
        if !f.is_finite() {
            break;
        }
        let g = fd_gradient(&x, f, n_signal, blocks, p.h, eval);
        runs += blocks;
        // Polak–Ribière: β = g·(g − g₋)/|g₋|², kept ≥ 0.
        let beta = match (&prev, p.conjugate) {
            (Some((gp, _)), true) => {
                let gg: f64 = gp.iter().map(|a| a * a).sum();
                let num: f64 = g.iter().zip(gp).map(|(a, b)| a * (a - b)).sum();
                if gg > 0.0 { (num / gg).max(0.0) } else { 0.0 }
            }
            _ => 0.0,
        };
        // The ascent direction on the fine grid, without its radial part.
        let mut d: Vec<f64> = (0..n_signal).map(|i| g[i / size]).collect();
        if let Some((_, dp)) = &prev {
            if beta > 0.0 {
                d.iter_mut().zip(dp).for_each(|(a, b)| *a += beta * b);
            }
        }
        let xs = &x[..n_signal];
        let xx: f64 = xs.iter().map(|a| a * a).sum();
        let dx: f64 = d.iter().zip(xs).map(|(a, b)| a * b).sum();
        if xx > 0.0 {
            d.iter_mut().zip(xs).for_each(|(a, b)| *a -= dx / xx * b);
        }
        let dn = d.iter().map(|a| a * a).sum::<f64>().sqrt();
        if !(dn > 0.0 && dn.is_finite()) {
            break;
        }
        let r = xx.sqrt();
        let ts: Vec<f64> = (0..p.line).map(|j| tau * 2f64.powi(j as i32 - 3)).collect();
        let cands: Vec<Vec<f64>> = ts
            .iter()
            .map(|t| {
                let mut c = x.clone();
                c[..n_signal]
                    .iter_mut()
                    .zip(&d)
                    .for_each(|(a, b)| *a += t * r * b / dn);
                rms_normalise(&mut c, n_signal);
                c
            })
            .collect();
        let fs = eval(&cands);
        runs += p.line;
        let j = (0..fs.len())
            .max_by(|&a, &b| fs[a].total_cmp(&fs[b]).then(b.cmp(&a)))
            .unwrap_or(0);
        if fs.get(j).is_some_and(|&v| v > f) {
            f = fs[j];
            x = cands[j].clone();
            tau = ts[j].min(1.0);
            // The direction in the new point's scale (x was rescaled to rms 1).
            let scale = (n_signal as f64).sqrt() / r;
            prev = Some((g, d.iter().map(|a| a * scale).collect()));
        } else {
            tau /= 16.0;
            prev = None;
        }
    }
    Ascended { x, f, runs }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Rayleigh quotient `xᵀAx / xᵀx` (scale invariant, like the search's objective) of a
    /// fixed symmetric 6×6 matrix, and its analytic gradient `2(Ax − q x)/xᵀx`.
    fn a() -> [[f64; 6]; 6] {
        let mut a = [[0.0; 6]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v =
                    1.0 / (1.0 + (i as f64 - j as f64).abs()) + if i == j { i as f64 } else { 0.0 };
            }
        }
        a
    }

    fn rayleigh(x: &[f64]) -> f64 {
        let a = a();
        let ax: Vec<f64> = (0..6)
            .map(|i| (0..6).map(|j| a[i][j] * x[j]).sum())
            .collect();
        ax.iter().zip(x).map(|(p, q)| p * q).sum::<f64>() / x.iter().map(|v| v * v).sum::<f64>()
    }

    fn batch(xs: &[Vec<f64>]) -> Vec<f64> {
        xs.iter().map(|x| rayleigh(&x[..6])).collect()
    }

    /// One coordinate per block: the forward differences match the analytic gradient to
    /// O(h); in blocks of 2, the sums of the analytic gradient's pairs.
    #[test]
    fn fd_gradient_matches_the_analytic_gradient() {
        let x = [0.3, -1.2, 0.7, 1.1, -0.4, 0.9, 0.5]; // the last coordinate is left alone
        let q = rayleigh(&x[..6]);
        let a = a();
        let xx: f64 = x[..6].iter().map(|v| v * v).sum();
        let grad: Vec<f64> = (0..6)
            .map(|i| 2.0 * ((0..6).map(|j| a[i][j] * x[j]).sum::<f64>() - q * x[i]) / xx)
            .collect();
        let h = 1e-6;
        let g = fd_gradient(&x, q, 6, 6, h, &mut batch);
        for (a, b) in g.iter().zip(&grad) {
            assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "{g:?} vs {grad:?}");
        }
        let g2 = fd_gradient(&x, q, 6, 3, h, &mut batch);
        for k in 0..3 {
            let b = grad[2 * k] + grad[2 * k + 1];
            assert!((g2[k] - b).abs() < 1e-4 * (1.0 + b.abs()), "{g2:?}");
        }
        // The gradient of a scale-invariant function is orthogonal to the point.
        let radial: f64 = grad.iter().zip(&x).map(|(a, b)| a * b).sum();
        assert!(radial.abs() < 1e-12, "{radial}");
    }

    /// The ascent climbs the Rayleigh quotient to the top eigenvalue (computed here by
    /// 2000 power-iteration steps on A + 10 I), leaves the extra coordinate alone, and
    /// counts its runs.
    #[test]
    fn ascent_reaches_the_top_eigenvalue() {
        let a = a();
        let mut v = vec![1.0; 6];
        for _ in 0..2000 {
            let w: Vec<f64> = (0..6)
                .map(|i| (0..6).map(|j| a[i][j] * v[j]).sum::<f64>() + 10.0 * v[i])
                .collect();
            let n = w.iter().map(|x| x * x).sum::<f64>().sqrt();
            v = w.iter().map(|x| x / n).collect();
        }
        let top = rayleigh(&v);
        let x0 = [1.0, 1.0, -1.0, 1.0, -1.0, 1.0, 0.25];
        let p = Ascent {
            steps: 40,
            h: 1e-6,
            tau: 0.1,
            line: 8,
            conjugate: false,
        };
        let mut count = 0;
        let mut eval = |xs: &[Vec<f64>]| {
            count += xs.len();
            assert!(xs.iter().all(|x| x[6] == 0.25));
            batch(xs)
        };
        let r = ascend(&x0, rayleigh(&x0[..6]), 6, 6, &p, &mut eval);
        assert!(rayleigh(&x0[..6]) < 0.9 * top);
        assert!((r.f - top).abs() < 1e-6 * top, "{} vs {top}", r.f);
        assert_eq!(r.runs, count);
        assert!(r.runs <= 40 * 14);
    }
}

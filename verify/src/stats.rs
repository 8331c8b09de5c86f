//! Statistics of the Monte-Carlo verdict: the one-sided Clopper–Pearson bound on the
//! violation probability, the sample size for a target rate, and quantiles.

/// `ln P(X ≤ k)` for `X ~ Binomial(n, p)`, summed in log space.
fn binomial_cdf(k: u64, n: u64, p: f64) -> f64 {
    if p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return if k >= n { 1.0 } else { 0.0 };
    }
    let (lp, lq) = (libm::log(p), libm::log1p(-p));
    // log C(n, j) by the recurrence C(n, j) = C(n, j−1)·(n − j + 1)/j.
    let mut log_c = 0.0f64;
    let mut terms = Vec::with_capacity(k as usize + 1);
    for j in 0..=k.min(n) {
        if j > 0 {
            log_c += libm::log((n - j + 1) as f64) - libm::log(j as f64);
        }
        terms.push(log_c + j as f64 * lp + (n - j) as f64 * lq);
    }
    let m = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    libm::exp(m + libm::log(terms.iter().map(|t| libm::exp(t - m)).sum::<f64>()))
}

/// The one-sided Clopper–Pearson upper bound on a probability from `k` events in `n`
/// trials at confidence `1 − beta`: the `p` with `P(X ≤ k | p) = beta`
/// (for `k = 0`: `1 − beta^{1/n}`). `1` when `k = n` or `n = 0`.
pub fn clopper_pearson_upper(k: u64, n: u64, beta: f64) -> f64 {
    if n == 0 || k >= n {
        return 1.0;
    }
    if k == 0 {
        return -libm::expm1(libm::log(beta) / n as f64);
    }
    // P(X ≤ k | p) decreases in p: bisect.
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if binomial_cdf(k, n, mid) > beta {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-15 {
            break;
        }
    }
    hi
}

/// The smallest `N` with which `k = 0` violations show a violation rate below `eps` at
/// confidence `1 − beta`: `N ≥ ln(1/β) / ln(1/(1 − ε))`.
pub fn samples_for_rate(eps: f64, beta: f64) -> u64 {
    let n = libm::log(1.0 / beta) / libm::log(1.0 / (1.0 - eps));
    // Guard the ceiling against a product that lands a hair above an integer.
    let c = n.ceil();
    if c - n > 1.0 - 1e-9 {
        n.floor() as u64
    } else {
        c as u64
    }
}

/// The `q`-quantile of `xs` (type 7: linear interpolation between order statistics);
/// `None` for an empty slice. Non-finite values sort last.
pub fn quantile(xs: &[f64], q: f64) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let h = (v.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let (i, f) = (h.floor() as usize, h - h.floor());
    Some(if i + 1 < v.len() && f > 0.0 {
        v[i] + f * (v[i + 1] - v[i])
    } else {
        v[i]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// k = 0 closed form: 1 − β^{1/n}. For n = 3000, β = 0.05 the "rule of three" gives
    /// ≈ 3/n = 0.001 (Hanley & Lippman-Hand, JAMA 249 (1983)); exactly 9.98e-4.
    #[test]
    fn zero_events() {
        let u = clopper_pearson_upper(0, 3000, 0.05);
        assert!((u - (1.0 - 0.05f64.powf(1.0 / 3000.0))).abs() < 1e-15);
        assert!((u - 3.0 / 3000.0).abs() < 2e-6, "{u}");
    }

    /// One-sided 95 % upper limits (β = 0.05), i.e. the upper ends of the two-sided 90 %
    /// Clopper–Pearson intervals: k = 1, n = 10 → 0.3942 (the tabulated (0.0051, 0.3942)
    /// of R's `binom.test(1, 10, conf.level = 0.9)`); k = 5, n = 20 → 0.4556 and
    /// k = 10, n = 100 → 0.1637, recomputed independently by bisection on exact integer
    /// binomial sums (Python `math.comb`).
    #[test]
    fn published_values() {
        for (k, n, want) in [(1, 10, 0.3942), (5, 20, 0.4556), (10, 100, 0.1637)] {
            let got = clopper_pearson_upper(k, n, 0.05);
            assert!((got - want).abs() < 1e-4, "k={k} n={n}: {got} vs {want}");
        }
    }

    /// At the bound, P(X ≤ k) equals β (the defining equation).
    #[test]
    fn defining_equation() {
        for (k, n, b) in [(3u64, 50u64, 1e-3), (0, 7, 0.2), (40, 1000, 1e-3)] {
            let p = clopper_pearson_upper(k, n, b);
            assert!((binomial_cdf(k, n, p) - b).abs() < 1e-9 * b.max(1e-3) * 1e3);
        }
    }

    /// N ≥ ln(1/β)/ln(1/(1−ε)): ε = 0.01, β = 1e-3 → 688 (6.9078/0.01005); and N
    /// samples with k = 0 indeed bound the rate by ε, N − 1 do not.
    #[test]
    fn sample_size() {
        assert_eq!(samples_for_rate(0.01, 1e-3), 688);
        assert_eq!(samples_for_rate(0.05, 0.05), 59);
        for (e, b) in [(0.01, 1e-3), (0.001, 1e-3), (0.1, 1e-6)] {
            let n = samples_for_rate(e, b);
            assert!(clopper_pearson_upper(0, n, b) <= e);
            assert!(clopper_pearson_upper(0, n - 1, b) > e);
        }
    }

    #[test]
    fn quantiles() {
        let xs = [3.0, 1.0, 2.0, 4.0];
        assert_eq!(quantile(&xs, 0.0), Some(1.0));
        assert_eq!(quantile(&xs, 1.0), Some(4.0));
        assert_eq!(quantile(&xs, 0.5), Some(2.5));
        assert_eq!(quantile(&[], 0.5), None);
    }
}

//! `λmin` and `λmax` of `M(θ, a)` over a joint range and a parameter set, three ways:
//!
//! 1. **dense sampling** of `(θ, a)` — a lower estimate of `λmax` (upper of `λmin`);
//! 2. **vertex enumeration** where [`InertiaStructure::MultiAffineInCos`] holds: `M` is
//!    affine in each `cos θⱼ` and in each parameter separately, `λmax` is convex and
//!    `λmin` concave in `M`, so both extremes over the box in `(cos θⱼ, a)` sit at its
//!    vertices — exact;
//! 3. an **SDP** over the vertex matrices (`min λ s.t. λI − Mₖ ⪰ 0`, `max λ s.t.
//!    Mₖ − λI ⪰ 0`), whose answer plus a stated margin `δ` is then **re-checked
//!    independently** by symmetric eigenvalues and a Cholesky factorisation of
//!    `(λ + δ)I − Mₖ` (resp. `Mₖ − (λ − δ)I`) at every vertex.

use crate::solver::{Side, eigen_bound_sdp};
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use rled_synth::{Arm, InertiaStructure, Params, Vector};
use serde::{Deserialize, Serialize};

/// A set of parameter vectors.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamSet<const P: usize> {
    /// One vector (e.g. `a(250 g)`).
    Point(Params<P>),
    /// The segment `a(m)`, `m ∈ [0, m_max]` (parameters affine in the payload).
    Segment(Params<P>, Params<P>),
    /// The box `a_min ≤ a ≤ a_max` (RAL's projection set).
    Box(Params<P>, Params<P>),
}

impl<const P: usize> ParamSet<P> {
    /// The vertices (`M` is multi-affine in the set's coordinates).
    pub fn vertices(&self) -> Vec<Params<P>> {
        match self {
            ParamSet::Point(a) => vec![*a],
            ParamSet::Segment(a, b) => vec![*a, *b],
            ParamSet::Box(lo, hi) => {
                let free: Vec<usize> = (0..P).filter(|&i| lo[i] != hi[i]).collect();
                (0..1usize << free.len())
                    .map(|mask| {
                        let mut v = *lo;
                        for (bit, &i) in free.iter().enumerate() {
                            if mask >> bit & 1 == 1 {
                                v[i] = hi[i];
                            }
                        }
                        v
                    })
                    .collect()
            }
        }
    }

    fn sample(&self, rng: &mut ChaCha8Rng) -> Params<P> {
        match self {
            ParamSet::Point(a) => *a,
            ParamSet::Segment(a, b) => a + (b - a) * rng.random_range(0.0..=1.0),
            ParamSet::Box(lo, hi) => {
                Params::<P>::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * rng.random_range(0.0..=1.0))
            }
        }
    }
}

/// The independent re-check of an SDP bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recheck {
    /// The bound checked: `λ_sdp + δ` (upper) or `λ_sdp − δ` (lower), kg·m².
    pub bound: f64,
    /// The margin `δ`, kg·m².
    pub margin: f64,
    /// Smallest eigenvalue of `bound·I − Mₖ` (upper) or `Mₖ − bound·I` (lower) over the
    /// vertices; `≥ 0` is required.
    pub min_eigenvalue: f64,
    /// Whether a Cholesky factorisation of every such matrix succeeded (positive-definite).
    pub cholesky_ok: bool,
    /// `min_eigenvalue ≥ 0` and `cholesky_ok`.
    pub passed: bool,
}

/// Check `bound` against every matrix independently of the solver: eigenvalues
/// (nalgebra's symmetric eigen-decomposition) and a Cholesky factorisation.
pub fn recheck(mats: &[DMatrix<f64>], bound: f64, margin: f64, side: Side) -> Recheck {
    let mut min_eig = f64::INFINITY;
    let mut chol = true;
    for m in mats {
        let eye = DMatrix::<f64>::identity(m.nrows(), m.ncols());
        let d = match side {
            Side::Upper => eye * bound - m,
            Side::Lower => m - eye * bound,
        };
        let eig = d.clone().symmetric_eigenvalues().min();
        min_eig = min_eig.min(eig);
        chol &= d.cholesky().is_some();
    }
    Recheck {
        bound,
        margin,
        min_eigenvalue: min_eig,
        cholesky_ok: chol,
        passed: min_eig >= 0.0 && chol,
    }
}

/// The SDP certificate of one extreme and its re-check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SdpCertificate {
    /// Clarabel's status.
    pub status: String,
    /// `λ` the SDP returned, kg·m².
    pub value: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Number of LMI blocks (distinct vertex matrices).
    pub blocks: usize,
    /// The independent re-check of `value ± margin`.
    pub recheck: Recheck,
    /// Solver solved and the re-check passed.
    pub certified: bool,
}

/// One extreme eigenvalue by each method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Extreme {
    /// Largest (for λmax) or smallest (for λmin) eigenvalue over the random points.
    pub sampled: f64,
    /// Exact value by vertex enumeration (`None` without multi-affine structure).
    pub vertex: Option<f64>,
    /// The SDP over the vertices and its re-check (`None` without structure).
    pub sdp: Option<SdpCertificate>,
    /// Without vertex structure: a grid of θ at the parameter set's vertices plus the
    /// arm's certified Lipschitz margin (`None` where the arm gives no Lipschitz
    /// constants, or the set is a box with too many vertices to enumerate).
    #[serde(default)]
    pub lipschitz: Option<LipschitzCertificate>,
}

/// `λ` on a grid of θ plus a margin `Σ_j K_j h_j` (`h_j` the largest distance from a θ_j
/// in the range to the nearest grid value): a certified bound, usually loose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LipschitzCertificate {
    /// Grid points per joint.
    pub grid: Vec<usize>,
    /// The arm's constants `K_j`.
    pub constants: Vec<f64>,
    /// The extreme eigenvalue on the grid.
    pub grid_value: f64,
    /// `Σ_j K_j h_j`.
    pub margin: f64,
    /// `grid_value ± margin`: the certified bound.
    pub bound: f64,
}

impl Extreme {
    /// The bound to use: the certified SDP bound (`λ ± δ`), else the exact vertex value,
    /// else the Lipschitz-certified grid bound, else the sampled estimate (not a bound).
    pub fn best(&self) -> f64 {
        match (&self.sdp, self.vertex, &self.lipschitz) {
            (Some(c), _, _) if c.certified => c.recheck.bound,
            (_, Some(v), _) => v,
            (_, _, Some(l)) => l.bound,
            _ => self.sampled,
        }
    }
}

/// `λmin`, `λmax` of `M` over one parameter set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LambdaBounds {
    /// Which set: `loaded`, `payload_range` or `ral_box`.
    pub set: String,
    /// What the set is, in words.
    pub description: String,
    /// Random points sampled.
    pub samples: usize,
    /// Vertices enumerated (θ-vertices × parameter vertices).
    pub vertices: usize,
    /// `λmax`.
    pub max: Extreme,
    /// `λmin`.
    pub min: Extreme,
}

/// `[min, max]` of `cos θ` over `[lo, hi]`.
pub fn cos_range(lo: f64, hi: f64) -> (f64, f64) {
    use std::f64::consts::PI;
    let (a, b) = (libm::cos(lo), libm::cos(hi));
    let (mut cmin, mut cmax) = (a.min(b), a.max(b));
    // Interior multiples of π: even ones are maxima (cos = 1), odd ones minima (cos = −1).
    let k0 = (lo / PI).ceil() as i64;
    let k1 = (hi / PI).floor() as i64;
    for k in k0..=k1.min(k0 + 2) {
        if k.rem_euclid(2) == 0 {
            cmax = 1.0;
        } else {
            cmin = -1.0;
        }
    }
    (cmin, cmax)
}

fn to_dmatrix<const N: usize>(m: &rled_synth::Matrix<N>) -> DMatrix<f64> {
    DMatrix::from_iterator(N, N, m.iter().copied())
}

/// Compute `λmin`/`λmax` of `M` over `ranges` (per joint) × `set`.
#[allow(clippy::too_many_arguments)]
pub fn lambda_bounds<A: Arm<N, P>, const N: usize, const P: usize>(
    arm: &A,
    name: &str,
    description: &str,
    set: &ParamSet<P>,
    ranges: &[(f64, f64)],
    samples: usize,
    seed: u64,
    margin: f64,
) -> LambdaBounds {
    // Dense sampling, one generator per point.
    let (smin, smax) = (0..samples)
        .into_par_iter()
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            let q = Vector::<N>::from_fn(|j, _| {
                let (lo, hi) = ranges[j];
                lo + (hi - lo) * rng.random_range(0.0..=1.0)
            });
            let a = set.sample(&mut rng);
            let e = to_dmatrix(&arm.mass_matrix(&a, &q)).symmetric_eigenvalues();
            (e.min(), e.max())
        })
        .reduce(
            || (f64::INFINITY, f64::NEG_INFINITY),
            |x, y| (x.0.min(y.0), x.1.max(y.1)),
        );

    let (vertex_mats, n_vertices) = match arm.inertia_structure() {
        InertiaStructure::MultiAffineInCos { joints } => {
            // θ-vertices: each listed joint at the angles where cos θⱼ is extreme.
            let mut qs = vec![Vector::<N>::from_fn(|j, _| ranges[j].0)];
            for &j in &joints {
                let (cmin, cmax) = cos_range(ranges[j].0, ranges[j].1);
                let mut next = Vec::with_capacity(qs.len() * 2);
                for q in &qs {
                    for c in [cmin, cmax] {
                        let mut q2 = *q;
                        q2[j] = c.clamp(-1.0, 1.0).acos();
                        next.push(q2);
                    }
                }
                qs = next;
            }
            let mut mats: Vec<DMatrix<f64>> = Vec::new();
            let mut count = 0;
            for a in set.vertices() {
                for q in &qs {
                    count += 1;
                    let m = to_dmatrix(&arm.mass_matrix(&a, q));
                    if !mats.contains(&m) {
                        mats.push(m);
                    }
                }
            }
            (Some(mats), count)
        }
        InertiaStructure::General => (None, 0),
    };

    let lipschitz = match (&vertex_mats, set) {
        (None, ParamSet::Point(_) | ParamSet::Segment(..)) => {
            lipschitz_grid(arm, set, ranges, samples)
        }
        _ => None,
    };
    let extreme = |side: Side, sampled: f64| -> Extreme {
        let Some(mats) = &vertex_mats else {
            return Extreme {
                sampled,
                vertex: None,
                sdp: None,
                lipschitz: lipschitz.as_ref().map(|(grid, k, lo, hi, margin)| {
                    let (grid_value, bound) = match side {
                        Side::Upper => (*hi, hi + margin),
                        Side::Lower => (*lo, lo - margin),
                    };
                    LipschitzCertificate {
                        grid: grid.clone(),
                        constants: k.clone(),
                        grid_value,
                        margin: *margin,
                        bound,
                    }
                }),
            };
        };
        let eigs = mats.iter().map(|m| m.clone().symmetric_eigenvalues());
        let vertex = match side {
            Side::Upper => eigs.map(|e| e.max()).fold(f64::NEG_INFINITY, f64::max),
            Side::Lower => eigs.map(|e| e.min()).fold(f64::INFINITY, f64::min),
        };
        let sol = eigen_bound_sdp(mats, side);
        let value = sol.x.first().copied().unwrap_or(f64::NAN);
        let bound = match side {
            Side::Upper => value + margin,
            Side::Lower => value - margin,
        };
        let recheck = recheck(mats, bound, margin, side);
        Extreme {
            sampled,
            lipschitz: None,
            vertex: Some(vertex),
            sdp: Some(SdpCertificate {
                certified: sol.solved && recheck.passed,
                status: sol.status,
                value,
                iterations: sol.iterations,
                blocks: mats.len(),
                recheck,
            }),
        }
    };
    LambdaBounds {
        set: name.to_string(),
        description: description.to_string(),
        samples,
        vertices: n_vertices,
        max: extreme(Side::Upper, smax),
        min: extreme(Side::Lower, smin),
    }
}

/// `λ` of `M` on a cell-centred grid of θ over `ranges`, at each vertex of `set` (λmax is
/// convex and λmin concave along the segment, so its ends suffice), with the arm's
/// Lipschitz constants: `(grid, K, min λmin, max λmax, margin)`. About `budget`
/// evaluations; joints with `K_j = 0` or an empty range get one grid value.
#[allow(clippy::type_complexity)]
fn lipschitz_grid<A: Arm<N, P>, const N: usize, const P: usize>(
    arm: &A,
    set: &ParamSet<P>,
    ranges: &[(f64, f64)],
    budget: usize,
) -> Option<(Vec<usize>, Vec<f64>, f64, f64, f64)> {
    let vertices = set.vertices();
    // The constants at each vertex; the largest is valid along the whole segment because
    // ‖I_l‖ is convex in the parameters.
    let mut k = vec![0.0f64; N];
    for a in &vertices {
        let kv = arm.inertia_lipschitz(a)?;
        for j in 0..N {
            k[j] = k[j].max(kv[j]);
        }
    }
    let active: Vec<usize> = (0..N)
        .filter(|&j| k[j] > 0.0 && ranges[j].1 > ranges[j].0)
        .collect();
    let per = (budget.max(1) as f64 / vertices.len() as f64).max(1.0);
    let g = if active.is_empty() {
        1
    } else {
        (per.powf(1.0 / active.len() as f64).floor() as usize).max(1)
    };
    let grid: Vec<usize> = (0..N)
        .map(|j| if active.contains(&j) { g } else { 1 })
        .collect();
    let total: usize = grid.iter().product();
    let at = |idx: usize| {
        let mut rem = idx;
        Vector::<N>::from_fn(|j, _| {
            let (lo, hi) = ranges[j];
            let c = rem % grid[j];
            rem /= grid[j];
            lo + (hi - lo) * (c as f64 + 0.5) / grid[j] as f64
        })
    };
    let (lo, hi) = vertices
        .iter()
        .flat_map(|a| (0..total).map(move |i| (a, i)))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(a, i)| {
            let e = to_dmatrix(&arm.mass_matrix(a, &at(i))).symmetric_eigenvalues();
            (e.min(), e.max())
        })
        .reduce(
            || (f64::INFINITY, f64::NEG_INFINITY),
            |x, y| (x.0.min(y.0), x.1.max(y.1)),
        );
    // Every θ_j in [lo, hi] is within half a cell of a grid value.
    let margin: f64 = (0..N)
        .map(|j| k[j] * (ranges[j].1 - ranges[j].0) / (2.0 * grid[j] as f64))
        .sum();
    Some((grid, k, lo, hi, margin))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rled_synth::{TwoLinkHorizontal, paper};

    fn loaded() -> LambdaBounds {
        let a = Params::<5>::from(paper::PARAMS_LOADED);
        let tau = std::f64::consts::TAU;
        lambda_bounds(
            &TwoLinkHorizontal,
            "loaded",
            "",
            &ParamSet::Point(a),
            &[(0.0, tau), (0.0, tau)],
            2000,
            1,
            1e-6,
        )
    }

    /// The paper's arm as a URDF chain has no declared vertex structure, so λ comes from
    /// the Lipschitz grid: its certified bound must contain the exact value the closed form
    /// gives by vertex enumeration (0.329568…), and the grid value must not exceed it.
    #[test]
    fn lipschitz_certificate_contains_the_exact_value() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/paper_arm.urdf"
        ))
        .unwrap();
        let arm = rled_synth::urdf::load::<2, 22>(&text, nalgebra::Vector3::new(0.0, 0.0, -9.81))
            .unwrap();
        let tau = std::f64::consts::TAU;
        let l = lambda_bounds(
            &arm.chain,
            "loaded",
            "",
            &ParamSet::Point(arm.params),
            &[(0.0, tau), (0.0, tau)],
            2000,
            1,
            1e-6,
        );
        let exact = loaded().max.vertex.unwrap();
        let c = l
            .max
            .lipschitz
            .as_ref()
            .expect("a chain gives Lipschitz constants");
        assert!(
            c.grid_value <= exact + 1e-12 && exact <= c.bound,
            "{} ≤ {exact} ≤ {}",
            c.grid_value,
            c.bound
        );
        assert_eq!(l.max.best(), c.bound);
        let lo = l.min.lipschitz.as_ref().unwrap();
        assert!(lo.bound <= loaded().min.vertex.unwrap());
    }

    /// §5: "λmax was estimated as λmax = 0.3295 by calculating λ(M(θ)) for 0 ≤ θ2 ≤ 2π".
    /// The exact value is 0.329568… (at θ2 = 0); the paper's four digits are truncated.
    #[test]
    fn paper_lambda_max_to_four_digits() {
        let l = loaded();
        let v = l.max.vertex.unwrap();
        assert_eq!((v * 1e4).floor() / 1e4, paper::LAMBDA_MAX, "λmax = {v}");
        assert!((v - paper::LAMBDA_MAX).abs() < 1e-4);
        // Closed form at θ2 = 0 from Table 2: the larger eigenvalue of
        // [[j1 + j2 + 2j3, j2 + j3], [j2 + j3, j2]].
        let [j1, j2, j3, _, _] = paper::PARAMS_LOADED;
        let (m11, m12, m22) = (j1 + j2 + 2.0 * j3, j2 + j3, j2);
        let closed = 0.5 * (m11 + m22 + ((m11 - m22).powi(2) + 4.0 * m12 * m12).sqrt());
        assert!((v - closed).abs() < 1e-14);
    }

    #[test]
    fn vertex_enumeration_equals_sdp_and_dominates_sampling() {
        let l = loaded();
        for ex in [&l.max, &l.min] {
            let v = ex.vertex.unwrap();
            let c = ex.sdp.as_ref().unwrap();
            assert!(c.certified, "{c:?}");
            assert!((c.value - v).abs() < 1e-7, "sdp {} vs vertex {v}", c.value);
        }
        assert!(l.max.sampled <= l.max.vertex.unwrap() + 1e-15);
        assert!(l.min.sampled >= l.min.vertex.unwrap() - 1e-15);
        // The RAL box: 2 θ-vertices × 2⁵ parameter vertices.
        let g = paper::gains();
        let set = ParamSet::Box(
            Params::<5>::from_column_slice(&g.param_min),
            Params::<5>::from_column_slice(&g.param_max),
        );
        let tau = std::f64::consts::TAU;
        let b = lambda_bounds(
            &TwoLinkHorizontal,
            "ral_box",
            "",
            &set,
            &[(0.0, tau); 2],
            2000,
            1,
            1e-6,
        );
        assert_eq!(b.vertices, 64);
        let c = b.max.sdp.as_ref().unwrap();
        assert!(c.certified && (c.value - b.max.vertex.unwrap()).abs() < 1e-7);
        assert!(b.max.vertex.unwrap() > l.max.vertex.unwrap());
    }

    #[test]
    fn too_small_lambda_fails_the_recheck() {
        let a = Params::<5>::from(paper::PARAMS_LOADED);
        let m = to_dmatrix(&TwoLinkHorizontal.mass_matrix(&a, &Vector::<2>::zeros()));
        let exact = m.clone().symmetric_eigenvalues().max();
        let ok = recheck(std::slice::from_ref(&m), exact + 1e-6, 1e-6, Side::Upper);
        assert!(ok.passed);
        let bad = recheck(std::slice::from_ref(&m), exact - 1e-4, 0.0, Side::Upper);
        assert!(!bad.passed && !bad.cholesky_ok && bad.min_eigenvalue < 0.0);
        // The same for λmin.
        let lo = m.clone().symmetric_eigenvalues().min();
        assert!(recheck(std::slice::from_ref(&m), lo - 1e-6, 1e-6, Side::Lower).passed);
        assert!(!recheck(std::slice::from_ref(&m), lo + 1e-6, 0.0, Side::Lower).passed);
    }

    #[test]
    fn cos_range_cases() {
        use std::f64::consts::PI;
        assert_eq!(cos_range(0.0, 2.0 * PI), (-1.0, 1.0));
        let (lo, hi) = cos_range(0.1, 0.5);
        assert!((lo - 0.5f64.cos()).abs() < 1e-15 && (hi - 0.1f64.cos()).abs() < 1e-15);
        let (lo, hi) = cos_range(3.0, 3.5);
        assert_eq!(lo, -1.0);
        assert!((hi - 3.5f64.cos().max(3.0f64.cos())).abs() < 1e-15);
    }
}

//! Thin wrappers over Clarabel for the two problem shapes `rled-bounds` solves. An
//! infeasible or unsolved problem is a status in the result, never a panic or an `Err`.
//!
//! Clarabel solves `min ½xᵀPx + qᵀx  s.t.  Ax + s = b, s ∈ K`: the slack is `s = b − Ax`.
//! `PSDTriangleConeT(n)` holds the upper triangle of a symmetric `n × n` matrix column by
//! column, `(0,0), (0,1), (1,1), (0,2), …`, with off-diagonal entries scaled by `√2`
//! ([`svec`]).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, PSDTriangleConeT,
    SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
// Clarabel's PSD cones call BLAS/LAPACK symbols (`dsyevr_`, `dgemm_`, …) that rled-blas
// defines; naming the crate links it into every binary that links this one.
use rled_blas as _;

/// What a solve returned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// Clarabel's status (`Solved`, `PrimalInfeasible`, …) or `SetupError: …`.
    pub status: String,
    /// `true` iff the status is `Solved` (reduced-accuracy `AlmostSolved` is not).
    pub solved: bool,
    /// The primal solution (empty if setup failed).
    pub x: Vec<f64>,
    /// The primal objective `cᵀx`.
    pub objective: f64,
    /// Interior-point iterations.
    pub iterations: u32,
}

fn solve(
    n: usize,
    c: &[f64],
    a: CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Solution {
    let p = CscMatrix::zeros((n, n));
    let settings = match DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .build()
    {
        Ok(s) => s,
        Err(e) => return setup_error(e),
    };
    let mut solver = match DefaultSolver::new(&p, c, &a, b, cones, settings) {
        Ok(s) => s,
        Err(e) => return setup_error(e),
    };
    solver.solve();
    let sol = &solver.solution;
    Solution {
        status: format!("{:?}", sol.status),
        solved: sol.status == SolverStatus::Solved,
        x: sol.x.clone(),
        objective: sol.obj_val,
        iterations: sol.iterations,
    }
}

fn setup_error(e: impl std::fmt::Display) -> Solution {
    Solution {
        status: format!("SetupError: {e}"),
        solved: false,
        x: Vec::new(),
        objective: f64::NAN,
        iterations: 0,
    }
}

/// The LP `min cᵀx  s.t.  G x ≤ h,  x ≥ 0`, with `G` given row by row (`g[k]` has `n`
/// entries, `n = c.len()`).
pub fn lp_nonneg(c: &[f64], g: &[Vec<f64>], h: &[f64]) -> Solution {
    let n = c.len();
    let m = g.len();
    if h.len() != m || g.iter().any(|row| row.len() != n) {
        return setup_error("G, h and c have inconsistent sizes");
    }
    let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    for (k, row) in g.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            if v != 0.0 {
                ii.push(k);
                jj.push(j);
                vv.push(v);
            }
        }
    }
    // x ≥ 0 as −x + s = 0, s ≥ 0.
    for j in 0..n {
        ii.push(m + j);
        jj.push(j);
        vv.push(-1.0);
    }
    let a = CscMatrix::new_from_triplets(m + n, n, ii, jj, vv);
    let mut b = h.to_vec();
    b.extend(std::iter::repeat_n(0.0, n));
    solve(n, c, a, &b, &[NonnegativeConeT(m + n)])
}

/// `svec` of a symmetric matrix: the upper triangle column by column, off-diagonals ×√2 —
/// the order and scaling of Clarabel's `PSDTriangleConeT`.
pub fn svec(m: &DMatrix<f64>) -> Vec<f64> {
    let n = m.nrows();
    let mut v = Vec::with_capacity(n * (n + 1) / 2);
    for j in 0..n {
        for i in 0..=j {
            let x = 0.5 * (m[(i, j)] + m[(j, i)]);
            v.push(if i == j {
                x
            } else {
                x * std::f64::consts::SQRT_2
            });
        }
    }
    v
}

/// One linear matrix inequality `F0 + Σᵢ xᵢ Fᵢ ⪰ 0` (all `n × n` symmetric).
#[derive(Debug, Clone)]
pub struct Lmi {
    /// `F0`.
    pub f0: DMatrix<f64>,
    /// `F1 … Fn`, one per variable.
    pub fi: Vec<DMatrix<f64>>,
}

/// The SDP `min cᵀx  s.t.  F0ₖ + Σᵢ xᵢ Fᵢₖ ⪰ 0` for every block `k`.
pub fn sdp(c: &[f64], lmis: &[Lmi]) -> Solution {
    let n = c.len();
    let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    let mut cones = Vec::new();
    for lmi in lmis {
        let dim = lmi.f0.nrows();
        if lmi.f0.ncols() != dim
            || lmi.fi.len() != n
            || lmi.fi.iter().any(|f| f.nrows() != dim || f.ncols() != dim)
        {
            return setup_error("LMI blocks have inconsistent sizes");
        }
        let row0 = b.len();
        // s = b − A x = svec(F0) + Σ xᵢ svec(Fᵢ): b = svec(F0), column i of A = −svec(Fᵢ).
        b.extend(svec(&lmi.f0));
        for (i, f) in lmi.fi.iter().enumerate() {
            for (k, v) in svec(f).into_iter().enumerate() {
                if v != 0.0 {
                    ii.push(row0 + k);
                    jj.push(i);
                    vv.push(-v);
                }
            }
        }
        cones.push(PSDTriangleConeT(dim));
    }
    let a = CscMatrix::new_from_triplets(b.len(), n, ii, jj, vv);
    solve(n, c, a, &b, &cones)
}

/// Which extreme eigenvalue bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// `min λ s.t. λI − Mₖ ⪰ 0`: the least upper bound `λmax`.
    Upper,
    /// `max λ s.t. Mₖ − λI ⪰ 0`: the greatest lower bound `λmin`.
    Lower,
}

/// `λmax` (or `λmin`) over a finite set of symmetric matrices, by the SDP above.
/// `x[0]` of the solution is `λ`; `objective` is `λ` (Upper) or `−λ` (Lower).
pub fn eigen_bound_sdp(mats: &[DMatrix<f64>], side: Side) -> Solution {
    let Some(first) = mats.first() else {
        return setup_error("no matrices");
    };
    let eye = DMatrix::<f64>::identity(first.nrows(), first.ncols());
    let lmis: Vec<Lmi> = mats
        .iter()
        .map(|m| match side {
            Side::Upper => Lmi {
                f0: -m.clone(),
                fi: vec![eye.clone()],
            },
            Side::Lower => Lmi {
                f0: m.clone(),
                fi: vec![-eye.clone()],
            },
        })
        .collect();
    let c = match side {
        Side::Upper => [1.0],
        Side::Lower => [-1.0],
    };
    sdp(&c, &lmis)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Known optima worked by hand.

    #[test]
    fn lp_known_optimum() {
        // min −x − y  s.t.  x + 2y ≤ 4, 3x + y ≤ 6, x, y ≥ 0: vertex (8/5, 6/5), value −14/5.
        let s = lp_nonneg(
            &[-1.0, -1.0],
            &[vec![1.0, 2.0], vec![3.0, 1.0]],
            &[4.0, 6.0],
        );
        assert!(s.solved, "{}", s.status);
        assert!((s.x[0] - 1.6).abs() < 1e-7 && (s.x[1] - 1.2).abs() < 1e-7);
        assert!((s.objective + 2.8).abs() < 1e-7);
    }

    #[test]
    fn lp_infeasible_is_a_status() {
        // x ≥ 0 and x ≤ −1.
        let s = lp_nonneg(&[1.0], &[vec![1.0]], &[-1.0]);
        assert!(!s.solved);
        assert_eq!(s.status, "PrimalInfeasible");
    }

    #[test]
    fn lp_bad_sizes_is_a_status() {
        let s = lp_nonneg(&[1.0, 2.0], &[vec![1.0]], &[1.0]);
        assert!(!s.solved && s.status.starts_with("SetupError"));
    }

    #[test]
    fn sdp_known_eigenvalues() {
        // [[2, 1], [1, 2]] has eigenvalues 1 and 3; [[4, 0], [0, 0.5]] has 4 and 0.5.
        let a = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let b = DMatrix::from_row_slice(2, 2, &[4.0, 0.0, 0.0, 0.5]);
        let up = eigen_bound_sdp(std::slice::from_ref(&a), Side::Upper);
        assert!(up.solved && (up.x[0] - 3.0).abs() < 1e-6, "{up:?}");
        let lo = eigen_bound_sdp(std::slice::from_ref(&a), Side::Lower);
        assert!(lo.solved && (lo.x[0] - 1.0).abs() < 1e-6, "{lo:?}");
        let up2 = eigen_bound_sdp(&[a.clone(), b.clone()], Side::Upper);
        assert!((up2.x[0] - 4.0).abs() < 1e-6);
        let lo2 = eigen_bound_sdp(&[a, b], Side::Lower);
        assert!((lo2.x[0] - 0.5).abs() < 1e-6);
        // A 3×3 with off-diagonal entries in every position: eigenvalues 1, 2, 4 of
        // Q diag(1, 2, 4) Qᵀ with Q a rotation (checks the svec order and the √2).
        let q = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let d = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 2.0, 4.0));
        let m = q * d * q.transpose();
        let m = DMatrix::from_iterator(3, 3, m.iter().copied());
        let up3 = eigen_bound_sdp(std::slice::from_ref(&m), Side::Upper);
        let lo3 = eigen_bound_sdp(&[m], Side::Lower);
        assert!((up3.x[0] - 4.0).abs() < 1e-6, "{up3:?}");
        assert!((lo3.x[0] - 1.0).abs() < 1e-6, "{lo3:?}");
    }

    #[test]
    fn sdp_infeasible_is_a_status() {
        // diag(x, −x − 1) ⪰ 0 needs x ≥ 0 and x ≤ −1.
        let f0 = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, -1.0]);
        let f1 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let s = sdp(&[1.0], &[Lmi { f0, fi: vec![f1] }]);
        assert!(!s.solved);
        assert_eq!(s.status, "PrimalInfeasible");
    }

    #[test]
    fn svec_order_and_scaling() {
        let m = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 4.0, 2.0, 3.0, 5.0, 4.0, 5.0, 6.0]);
        let r2 = std::f64::consts::SQRT_2;
        assert_eq!(svec(&m), vec![1.0, 2.0 * r2, 3.0, 4.0 * r2, 5.0 * r2, 6.0]);
    }
}

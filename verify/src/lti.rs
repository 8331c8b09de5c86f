//! Linear time-invariant test systems with a known gain: `ẋ = A x + B w`, `z = C x + D w`,
//! `x(0) = 0` (optionally closed by a static state feedback `u = −K x(t_k)` held over each
//! sample period), for calibrating the falsifier. The library computes what the search
//! should find: the H∞ norm ([`hinf_norm`], bisection on the Hamiltonian's imaginary-axis
//! eigenvalues) and the finite-window optimum over piecewise-constant inputs
//! ([`window_optimum`], the top singular value of the lifted input–output matrix).

use crate::disturbance::{Disturbance, DisturbanceSpec};
use crate::l2::{L2Maxima, norm_of, rk4_combine};
use crate::sim::Outcome;
use crate::system::{Eval, EvalInput, TestSystem, diverged};
use faer::Par;
use faer::dyn_stack::{MemBuffer, MemStack};
use nalgebra::DMatrix;
use rled_synth::Vector;
use rled_synth::error::SynthError;

/// The largest number of disturbance channels an [`Lti`] system may have.
pub const MAX_CHANNELS: usize = 6;

/// A continuous-time LTI plant under test (see the module documentation).
#[derive(Debug, Clone)]
pub struct Lti {
    /// Name shown in reports.
    pub name: String,
    /// `A` (n × n).
    pub a: DMatrix<f64>,
    /// `B` (n × m): the disturbance input.
    pub b: DMatrix<f64>,
    /// `C` (p × n).
    pub c: DMatrix<f64>,
    /// `D` (p × m).
    pub d: DMatrix<f64>,
    /// Optional static state feedback `(B_u, K)`: `ẋ += B_u u`, `u = −K x(t_k)`, held over
    /// each sample period (zero-order hold).
    pub feedback: Option<(DMatrix<f64>, DMatrix<f64>)>,
    /// The claimed `γ` (`None`: comparison only).
    pub gamma: Option<f64>,
    /// `ε0` of the spec.
    pub eps0: f64,
    /// Sampling period, s.
    pub ts: f64,
    /// RK4 steps per period.
    pub substeps: usize,
}

impl Lti {
    /// A plant, checked: dimensions agree, entries finite, `1 ≤ m ≤ MAX_CHANNELS`.
    pub fn new(
        name: &str,
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: Option<DMatrix<f64>>,
    ) -> Result<Self, SynthError> {
        let n = a.nrows();
        if n == 0 || a.ncols() != n {
            return Err(SynthError::new(
                "system.a",
                format!("{}×{}", a.nrows(), a.ncols()),
                "must be square and non-empty",
            ));
        }
        if b.nrows() != n || b.ncols() == 0 || b.ncols() > MAX_CHANNELS {
            return Err(SynthError::new(
                "system.b",
                format!("{}×{}", b.nrows(), b.ncols()),
                format!("must have {n} rows (as A) and 1 to {MAX_CHANNELS} columns"),
            ));
        }
        if c.ncols() != n || c.nrows() == 0 {
            return Err(SynthError::new(
                "system.c",
                format!("{}×{}", c.nrows(), c.ncols()),
                format!("must have {n} columns (as A) and at least one row"),
            ));
        }
        let d = d.unwrap_or_else(|| DMatrix::zeros(c.nrows(), b.ncols()));
        if d.nrows() != c.nrows() || d.ncols() != b.ncols() {
            return Err(SynthError::new(
                "system.d",
                format!("{}×{}", d.nrows(), d.ncols()),
                format!(
                    "must be {}×{} (rows of C × columns of B)",
                    c.nrows(),
                    b.ncols()
                ),
            ));
        }
        for (f, m) in [
            ("system.a", &a),
            ("system.b", &b),
            ("system.c", &c),
            ("system.d", &d),
        ] {
            if let Some(x) = m.iter().find(|x| !x.is_finite()) {
                return Err(SynthError::new(f, x, "entries must be finite"));
            }
        }
        Ok(Self {
            name: name.into(),
            a,
            b,
            c,
            d,
            feedback: None,
            gamma: None,
            eps0: 0.0,
            ts: 1e-3,
            substeps: 4,
        })
    }

    /// `A − B_u K` (the continuous-time closed loop; `A` without feedback).
    pub fn closed_loop_a(&self) -> DMatrix<f64> {
        match &self.feedback {
            Some((bu, k)) => &self.a - bu * k,
            None => self.a.clone(),
        }
    }

    /// The H∞ norm of the continuous-time (closed-loop) system; `None` if unstable.
    pub fn hinf_norm(&self) -> Option<f64> {
        hinf_norm(&self.closed_loop_a(), &self.b, &self.c, &self.d)
    }

    /// The best gain over inputs piecewise constant on `segments` equal segments of
    /// `[0, window)`, output measured over `[0, horizon]` (continuous-time closed loop).
    pub fn window_optimum(&self, segments: usize, window: f64, horizon: f64) -> f64 {
        window_optimum(
            &self.closed_loop_a(),
            &self.b,
            &self.c,
            &self.d,
            segments,
            window,
            horizon,
        )
    }

    fn run<const M: usize>(
        &self,
        w: &DisturbanceSpec,
        ts: f64,
        substeps: usize,
        horizon: f64,
        record: Option<&mut Vec<f64>>,
    ) -> (Eval, f64) {
        let Ok(dist) = w.build::<M>() else {
            return (diverged(), f64::NAN);
        };
        run_dyn(self, dist.as_ref(), ts, substeps, horizon, record)
    }
}

/// One run of an [`Lti`] system ([`Lti::replay`]), as `rled simulate` reports it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LtiRun {
    /// The system's name.
    pub system: String,
    /// The claimed `γ` (`None`: nothing to test).
    pub gamma: Option<f64>,
    /// `ε0` of the spec.
    pub eps0: f64,
    /// Sampling period, s.
    pub ts: f64,
    /// RK4 steps per period.
    pub substeps: usize,
    /// Simulated time, s.
    pub horizon: f64,
    /// `completed` or `diverged`.
    pub outcome: Outcome,
    /// `‖z‖_T` at the horizon (`None` if diverged).
    pub z_norm: Option<f64>,
    /// `‖w‖_T` at the horizon (`None` if diverged).
    pub w_norm: Option<f64>,
    /// `‖z‖_T / ‖w‖_T` at the horizon.
    pub ratio: Option<f64>,
    /// The gain `rled verify` reports: `max_T (‖z‖_T − ε0)⁺ / ‖w‖_T`.
    pub gamma_eff: f64,
    /// `max_T (‖z‖_T − γ‖w‖_T)⁺` (`None` without a `γ`).
    pub eps0_required: Option<f64>,
    /// Time of the worst prefix, s.
    pub worst_t: f64,
    /// Whether `‖z‖_T ≤ γ‖w‖_T + ε0` for all `T` (`None` without a `γ`).
    pub spec_holds: Option<bool>,
}

impl LtiRun {
    /// A short human-readable summary (as `rled simulate` prints it).
    pub fn human(&self) -> String {
        let g = self.gamma.map_or("none".into(), rled_synth::error::num);
        let opt = |x: Option<f64>| x.map_or("n/a".into(), |v| format!("{v:.6e}"));
        let mut o = format!(
            "{} (γ = {g}), ts = {} s, {} substeps, horizon {} s: {:?}\n",
            self.system,
            rled_synth::error::num(self.ts),
            self.substeps,
            rled_synth::error::num(self.horizon),
            self.outcome
        );
        o += &format!(
            "  ‖z‖_T = {}   ‖w‖_T = {}   ratio = {}   gain γ_eff = {:.6e}\n",
            opt(self.z_norm),
            opt(self.w_norm),
            opt(self.ratio),
            self.gamma_eff
        );
        if let (Some(req), Some(holds)) = (self.eps0_required, self.spec_holds) {
            o += &format!(
                "  ε0 = {:.4e}   ε0 required = {req:.6e}   ‖z‖_T ≤ γ‖w‖_T + ε0 for all T: {}\n",
                self.eps0,
                if holds { "holds" } else { "FAILS" }
            );
        }
        o
    }
}

/// One RK4 run of an [`Lti`] with disturbance `dist` (channels read off `Vector<M>`).
/// With `record`, `z` at every substep grid point (`p` values per point, from t = 0).
fn run_dyn<const M: usize>(
    sys: &Lti,
    dist: &dyn Disturbance<M>,
    ts: f64,
    substeps: usize,
    horizon: f64,
    mut record: Option<&mut Vec<f64>>,
) -> (Eval, f64) {
    let n = sys.a.nrows();
    let p = sys.c.nrows();
    let h = ts / substeps as f64;
    let periods = ((horizon / ts).round() as usize).max(1);
    let gamma = sys.gamma;
    let mut x = vec![0.0; n];
    let mut u_term = vec![0.0; n]; // B_u u, held over the period
    let (mut zz, mut ww) = (0.0f64, 0.0f64);
    let mut l2 = L2Maxima::<f64>::default();
    let mut grid = [Vector::<M>::zeros(); 3];
    let mut plan = dist.grid_plan(0.5 * h, grid.len());
    // f(x, w) = (A x + B w + B_u u, ‖C x + D w‖², ‖w‖²).
    let mut zbuf = vec![0.0; p];
    let deriv =
        |x: &[f64], w: &Vector<M>, ut: &[f64], dx: &mut [f64], zbuf: &mut [f64]| -> (f64, f64) {
            for i in 0..n {
                let mut s = ut[i];
                for j in 0..n {
                    s += sys.a[(i, j)] * x[j];
                }
                for j in 0..M {
                    s += sys.b[(i, j)] * w[j];
                }
                dx[i] = s;
            }
            let mut z2 = 0.0;
            for i in 0..p {
                let mut s = 0.0;
                for j in 0..n {
                    s += sys.c[(i, j)] * x[j];
                }
                for j in 0..M {
                    s += sys.d[(i, j)] * w[j];
                }
                zbuf[i] = s;
                z2 += s * s;
            }
            (z2, w.norm_squared())
        };
    let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut tmp = vec![0.0; n];
    if let Some(r) = record.as_deref_mut() {
        r.clear();
        r.reserve((periods * substeps + 1) * p);
        dist.torque_grid(0.0, 0.0, &mut grid[..1]);
        let mut dx = vec![0.0; n];
        deriv(&x, &grid[0], &u_term, &mut dx, &mut zbuf);
        r.extend_from_slice(&zbuf);
    }
    for k in 0..periods {
        if let Some((bu, kk)) = &sys.feedback {
            // u = −K x(t_k), held.
            let u = -(kk * nalgebra::DVector::from_column_slice(&x));
            let bu_u = bu * u;
            u_term.copy_from_slice(bu_u.as_slice());
        }
        for j in 0..substeps {
            let idx = k * substeps + j;
            let t0 = idx as f64 * h;
            plan.eval(t0, &mut grid);
            let (q1, r1) = deriv(&x, &grid[0], &u_term, &mut k1, &mut zbuf);
            for i in 0..n {
                tmp[i] = x[i] + 0.5 * h * k1[i];
            }
            let (q2, r2) = deriv(&tmp, &grid[1], &u_term, &mut k2, &mut zbuf);
            for i in 0..n {
                tmp[i] = x[i] + 0.5 * h * k2[i];
            }
            let (q3, r3) = deriv(&tmp, &grid[1], &u_term, &mut k3, &mut zbuf);
            for i in 0..n {
                tmp[i] = x[i] + h * k3[i];
            }
            let (q4, r4) = deriv(&tmp, &grid[2], &u_term, &mut k4, &mut zbuf);
            let h6 = h / 6.0;
            for i in 0..n {
                x[i] = rk4_combine(x[i], k1[i], k2[i], k3[i], k4[i], h6);
            }
            zz = rk4_combine(zz, q1, q2, q3, q4, h6);
            ww = rk4_combine(ww, r1, r2, r3, r4, h6);
            if !x.iter().all(|v| v.is_finite() && v.abs() < 1e12) {
                return (diverged(), f64::NAN);
            }
            if let Some(r) = record.as_deref_mut() {
                // z at t1 (w from the right-hand end of the substep).
                deriv(&x, &grid[2], &u_term, &mut tmp, &mut zbuf);
                r.extend_from_slice(&zbuf);
            }
            l2.update(true, zz, ww, (idx + 1) as f64 * h, gamma, sys.eps0);
        }
    }
    let (zn, wn) = (norm_of(zz), norm_of(ww));
    let e = Eval {
        outcome: Outcome::Completed,
        ratio: (wn > 0.0).then(|| zn / wn),
        eps0_required: gamma.map(|_| l2.eps0_required),
        gamma_eff: l2.gamma_eff,
        margin_signed: gamma.map(|_| l2.margin_signed),
        worst_t: l2.worst_t,
        peak_voltage: Vec::new(),
        w_norm: wn,
        dissipation: None,
    };
    (e, zn)
}

macro_rules! with_channels {
    ($m:expr, $f:ident, $($arg:expr),*) => {
        match $m {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            _ => $f::<6>($($arg),*),
        }
    };
}

fn run_m<const M: usize>(
    s: &Lti,
    w: &DisturbanceSpec,
    ts: f64,
    sub: usize,
    horizon: f64,
    rec: Option<&mut Vec<f64>>,
) -> (Eval, f64) {
    s.run::<M>(w, ts, sub, horizon, rec)
}

fn check_m<const M: usize>(w: &DisturbanceSpec) -> Result<(), SynthError> {
    w.build::<M>().map(|_| ())
}

impl Lti {
    /// Whether `w` has this system's channels and builds (the error names the field).
    pub fn check_disturbance(&self, w: &DisturbanceSpec) -> Result<(), SynthError> {
        with_channels!(self.b.ncols(), check_m, w)
    }

    /// One run with disturbance `w` (what [`TestSystem::evaluate`] computes, with `‖z‖_T`
    /// too): `rled simulate` of a `[system]` scenario, so that a witness replays the
    /// figures `rled verify` states for it bit for bit.
    pub fn replay(&self, w: &DisturbanceSpec, ts: f64, substeps: usize, horizon: f64) -> LtiRun {
        let (e, zn) = with_channels!(self.b.ncols(), run_m, self, w, ts, substeps, horizon, None);
        let completed = e.outcome == Outcome::Completed;
        LtiRun {
            system: self.name.clone(),
            gamma: self.gamma,
            eps0: self.eps0,
            ts,
            substeps,
            horizon,
            outcome: e.outcome,
            z_norm: completed.then_some(zn),
            w_norm: completed.then_some(e.w_norm),
            ratio: e.ratio,
            gamma_eff: e.gamma_eff,
            eps0_required: e.eps0_required,
            worst_t: e.worst_t,
            spec_holds: e.margin(self.eps0).map(|m| m <= 0.0),
        }
    }
}

impl TestSystem for Lti {
    fn controller(&self) -> String {
        self.name.clone()
    }
    fn gamma(&self) -> Option<f64> {
        self.gamma
    }
    fn eps0(&self) -> f64 {
        self.eps0
    }
    fn channels(&self) -> usize {
        self.b.ncols()
    }
    fn sampling(&self) -> (f64, usize) {
        (self.ts, self.substeps)
    }
    fn evaluate(&self, input: &EvalInput<'_>) -> Eval {
        let EvalInput {
            w,
            ts,
            substeps,
            horizon,
            ..
        } = *input;
        with_channels!(self.b.ncols(), run_m, self, w, ts, substeps, horizon, None).0
    }

    /// `Mᵀ M v` for the map `M` from piecewise-constant `w` (values `v`, channel-major,
    /// `segments` per channel over `[0, window)`) to `z` on `[0, horizon]`: one forward run
    /// recording `z`, then the adjoint system `−λ̇ = Aᵀλ + Cᵀz`, `λ(horizon) = 0`, run
    /// backward on the recorded `z` (the time-reversed output), and `Bᵀλ + Dᵀz` averaged
    /// per segment. Without feedback only (the held feedback is not time-invariant).
    fn normal_map(
        &self,
        values: &[f64],
        segments: usize,
        window: f64,
        ts: f64,
        substeps: usize,
        horizon: f64,
    ) -> Option<Vec<f64>> {
        if self.feedback.is_some() {
            return None;
        }
        let m = self.b.ncols();
        let (n, p) = (self.a.nrows(), self.c.nrows());
        let seg = window / segments as f64;
        let w = DisturbanceSpec::PerJoint {
            until: Some(window),
            joints: (0..m)
                .map(|j| crate::disturbance::Signal::PiecewiseConstant {
                    segment: seg,
                    values: values[j * segments..(j + 1) * segments].to_vec(),
                })
                .collect(),
        };
        let mut z = Vec::new();
        let e = with_channels!(m, run_m, self, &w, ts, substeps, horizon, Some(&mut z)).0;
        if e.outcome == Outcome::Diverged {
            return None;
        }
        let h = ts / substeps as f64;
        let steps = z.len() / p - 1;
        // Backward RK4 in τ = horizon − t: dλ/dτ = Aᵀλ + Cᵀ z(horizon − τ), z linear between
        // grid points.
        let mut lam = vec![0.0; n];
        let f = |lam: &[f64], zt: &[f64], out: &mut [f64]| {
            for i in 0..n {
                let mut s = 0.0;
                for j in 0..n {
                    s += self.a[(j, i)] * lam[j];
                }
                for j in 0..p {
                    s += self.c[(j, i)] * zt[j];
                }
                out[i] = s;
            }
        };
        // g(t) = Bᵀλ + Dᵀz at each grid point, integrated per segment (trapezoid).
        let g_at = |lam: &[f64], zt: &[f64], out: &mut [f64]| {
            for c in 0..m {
                let mut s = 0.0;
                for i in 0..n {
                    s += self.b[(i, c)] * lam[i];
                }
                for i in 0..p {
                    s += self.d[(i, c)] * zt[i];
                }
                out[c] = s;
            }
        };
        let mut acc = vec![0.0; m * segments];
        let (mut k1, mut k2, mut k3, mut k4) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut tmp, mut zm) = (vec![0.0; n], vec![0.0; p]);
        let (mut g1, mut g0) = (vec![0.0; m], vec![0.0; m]);
        g_at(&lam, &z[steps * p..], &mut g1);
        for idx in (0..steps).rev() {
            // From grid point idx + 1 down to idx.
            let z1 = &z[(idx + 1) * p..(idx + 2) * p];
            let z0 = &z[idx * p..(idx + 1) * p];
            for i in 0..p {
                zm[i] = 0.5 * (z0[i] + z1[i]);
            }
            f(&lam, z1, &mut k1);
            for i in 0..n {
                tmp[i] = lam[i] + 0.5 * h * k1[i];
            }
            f(&tmp, &zm, &mut k2);
            for i in 0..n {
                tmp[i] = lam[i] + 0.5 * h * k2[i];
            }
            f(&tmp, &zm, &mut k3);
            for i in 0..n {
                tmp[i] = lam[i] + h * k3[i];
            }
            f(&tmp, z0, &mut k4);
            for i in 0..n {
                lam[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            }
            g_at(&lam, z0, &mut g0);
            let t_mid = (idx as f64 + 0.5) * h;
            if t_mid < window {
                let s = ((t_mid / seg) as usize).min(segments - 1);
                for c in 0..m {
                    acc[c * segments + s] += 0.5 * h * (g0[c] + g1[c]);
                }
            }
            std::mem::swap(&mut g0, &mut g1);
        }
        Some(acc.into_iter().map(|v| v / seg).collect())
    }
}

/// The largest singular value of the real matrix `m` (faer SVD, sequential).
pub fn sigma_max(m: &DMatrix<f64>) -> f64 {
    let (r, c) = (m.nrows(), m.ncols());
    if r == 0 || c == 0 {
        return 0.0;
    }
    let a = faer::Mat::<f64>::from_fn(r, c, |i, j| m[(i, j)]);
    let mut s = faer::diag::Diag::<f64>::zeros(r.min(c));
    let par = Par::Seq;
    let ok = faer::linalg::svd::svd(
        a.as_ref(),
        s.as_mut(),
        None,
        None,
        par,
        MemStack::new(&mut MemBuffer::new(faer::linalg::svd::svd_scratch::<f64>(
            r,
            c,
            faer::linalg::svd::ComputeSvdVectors::No,
            faer::linalg::svd::ComputeSvdVectors::No,
            par,
            Default::default(),
        ))),
        Default::default(),
    );
    if ok.is_err() {
        return f64::NAN;
    }
    s.column_vector().iter().fold(0.0f64, |a, &b| a.max(b))
}

/// Eigenvalues `(re, im)` of a real square matrix (faer, sequential).
pub fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<(f64, f64)>> {
    let n = m.nrows();
    let a = faer::Mat::<f64>::from_fn(n, n, |i, j| m[(i, j)]);
    let mut re = faer::diag::Diag::<f64>::zeros(n);
    let mut im = faer::diag::Diag::<f64>::zeros(n);
    let par = Par::Seq;
    faer::linalg::evd::evd_real(
        a.as_ref(),
        re.as_mut(),
        im.as_mut(),
        None,
        None,
        par,
        MemStack::new(&mut MemBuffer::new(faer::linalg::evd::evd_scratch::<f64>(
            n,
            faer::linalg::evd::ComputeEigenvectors::No,
            faer::linalg::evd::ComputeEigenvectors::No,
            par,
            Default::default(),
        ))),
        Default::default(),
    )
    .ok()?;
    Some(
        re.column_vector()
            .iter()
            .zip(im.column_vector().iter())
            .map(|(&a, &b)| (a, b))
            .collect(),
    )
}

/// `σ_max(G(iω))` for `G(s) = C (sI − A)⁻¹ B + D`, by the real embedding of the complex solve.
fn sigma_at(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: &DMatrix<f64>, w: f64) -> f64 {
    let n = a.nrows();
    let m = b.ncols();
    // (iω − A)(Xr + i Xi) = B  ⇔  [−A, −ωI; ωI, −A] [Xr; Xi] = [B; 0].
    let mut k = DMatrix::zeros(2 * n, 2 * n);
    let id = DMatrix::<f64>::identity(n, n);
    k.view_mut((0, 0), (n, n)).copy_from(&(-a));
    k.view_mut((n, n), (n, n)).copy_from(&(-a));
    k.view_mut((0, n), (n, n)).copy_from(&(-(&id * w)));
    k.view_mut((n, 0), (n, n)).copy_from(&(&id * w));
    let mut rhs = DMatrix::zeros(2 * n, m);
    rhs.view_mut((0, 0), (n, m)).copy_from(b);
    let Some(x) = k.lu().solve(&rhs) else {
        return f64::INFINITY;
    };
    let gr = c * x.rows(0, n) + d;
    let gi = c * x.rows(n, n);
    // σ(Gr + iGi) are the singular values of [Gr, −Gi; Gi, Gr] (each twice).
    let p = c.nrows();
    let mut e = DMatrix::zeros(2 * p, 2 * m);
    e.view_mut((0, 0), (p, m)).copy_from(&gr);
    e.view_mut((p, m), (p, m)).copy_from(&gr);
    e.view_mut((0, m), (p, m)).copy_from(&(-&gi));
    e.view_mut((p, 0), (p, m)).copy_from(&gi);
    sigma_max(&e)
}

/// The H∞ norm of `G(s) = C (sI − A)⁻¹ B + D` (`None` if `A` is not Hurwitz): bisection on
/// `γ` (Boyd, Balakrishnan and Kabamba 1989): `γ > ‖G‖∞` iff the Hamiltonian
/// `H(γ) = [A + B R⁻¹ Dᵀ C, B R⁻¹ Bᵀ; −Cᵀ (I + D R⁻¹ Dᵀ) C, −(A + B R⁻¹ Dᵀ C)ᵀ]`,
/// `R = γ² I − Dᵀ D`, has no eigenvalue on the imaginary axis. Relative accuracy 1e-10.
pub fn hinf_norm(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
) -> Option<f64> {
    let n = a.nrows();
    let ev = eigenvalues(a)?;
    if ev.iter().any(|&(re, _)| re >= 0.0) {
        return None;
    }
    // Lower bound: σ(D), σ(G(0)) and σ(G(iω)) at the poles' frequencies.
    let mut lo = sigma_max(d).max(sigma_at(a, b, c, d, 0.0));
    for &(re, im) in &ev {
        let w = (re * re + im * im).sqrt();
        lo = lo
            .max(sigma_at(a, b, c, d, im.abs()))
            .max(sigma_at(a, b, c, d, w));
    }
    let imaginary_eig = |g: f64| -> Option<bool> {
        let r = DMatrix::<f64>::identity(d.ncols(), d.ncols()) * (g * g) - d.transpose() * d;
        let ri = r.try_inverse()?;
        let ae = a + b * &ri * d.transpose() * c;
        let ip = DMatrix::<f64>::identity(c.nrows(), c.nrows()) + d * &ri * d.transpose();
        let mut h = DMatrix::zeros(2 * n, 2 * n);
        h.view_mut((0, 0), (n, n)).copy_from(&ae);
        h.view_mut((0, n), (n, n))
            .copy_from(&(b * &ri * b.transpose()));
        h.view_mut((n, 0), (n, n))
            .copy_from(&(-(c.transpose() * ip * c)));
        h.view_mut((n, n), (n, n)).copy_from(&(-ae.transpose()));
        let e = eigenvalues(&h)?;
        let scale = e.iter().fold(1.0f64, |m, &(x, y)| m.max(x.hypot(y)));
        Some(
            e.iter()
                .any(|&(x, y)| x.abs() <= 1e-9 * scale && y != 0.0 || x == 0.0),
        )
    };
    if lo == 0.0 {
        return Some(0.0);
    }
    let mut hi = 2.0 * lo;
    while imaginary_eig(hi)? {
        lo = hi;
        hi *= 2.0;
        if !hi.is_finite() {
            return None;
        }
    }
    while hi - lo > 1e-10 * hi {
        let mid = 0.5 * (lo + hi);
        if imaginary_eig(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Van Loan: `(e^{F t}, ∫₀ᵗ e^{Fᵀτ} Q e^{Fτ} dτ)` for a square `F` and symmetric `Q`.
fn van_loan(f: &DMatrix<f64>, q: &DMatrix<f64>, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let k = f.nrows();
    let mut big = DMatrix::zeros(2 * k, 2 * k);
    big.view_mut((0, 0), (k, k)).copy_from(&(-f.transpose()));
    big.view_mut((0, k), (k, k)).copy_from(q);
    big.view_mut((k, k), (k, k)).copy_from(f);
    let e = (big * t).exp();
    let phi = e.view((k, k), (k, k)).into_owned();
    let w = phi.transpose() * e.view((0, k), (k, k));
    (phi, (&w + w.transpose()) * 0.5)
}

/// A factor `R` with `Rᵀ R = W` for a symmetric positive-semidefinite `W`.
fn psd_factor(w: &DMatrix<f64>) -> DMatrix<f64> {
    let e = w.clone().symmetric_eigen();
    let mut r = e.eigenvectors.transpose();
    for (i, l) in e.eigenvalues.iter().enumerate() {
        let s = l.max(0.0).sqrt();
        r.row_mut(i).scale_mut(s);
    }
    r
}

/// The largest `‖z‖_{[0, horizon]} / ‖w‖` over `w` piecewise constant on `segments` equal
/// segments of `[0, window)` and zero after (`x(0) = 0`), computed exactly: per segment the
/// ZOH step `x⁺ = Φ x + Γ u` and the output energy `[x; u]ᵀ W [x; u]` (Van Loan), the tail's
/// energy `xᵀ W_tail x`; with `W = Rᵀ R` the output energy is `‖L u‖²` for the lifted
/// (block lower-triangular Toeplitz) matrix `L`, and the gain is `σ_max(L) / √segment`.
pub fn window_optimum(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    segments: usize,
    window: f64,
    horizon: f64,
) -> f64 {
    let (n, m) = (a.nrows(), b.ncols());
    let seg = window / segments as f64;
    // Augmented state (x, u) with u constant.
    let mut f = DMatrix::zeros(n + m, n + m);
    f.view_mut((0, 0), (n, n)).copy_from(a);
    f.view_mut((0, n), (n, m)).copy_from(b);
    let mut cd = DMatrix::zeros(c.nrows(), n + m);
    cd.view_mut((0, 0), (c.nrows(), n)).copy_from(c);
    cd.view_mut((0, n), (c.nrows(), m)).copy_from(d);
    let (ephi, w) = van_loan(&f, &(cd.transpose() * &cd), seg);
    let phi = ephi.view((0, 0), (n, n)).into_owned();
    let gam = ephi.view((0, n), (n, m)).into_owned();
    let r = psd_factor(&w);
    let tail = (horizon - window).max(0.0);
    let rt = if tail > 0.0 {
        psd_factor(&van_loan(a, &(c.transpose() * c), tail).1)
    } else {
        DMatrix::zeros(0, n)
    };
    let rows = segments * (n + m) + rt.nrows();
    let mut l = DMatrix::zeros(rows, segments * m);
    // x_k = Σ_{j<k} Φ^{k−1−j} Γ u_j: column block j of the state map at step k.
    // col(j) holds Φ^{k−1−j} Γ for the current k.
    let mut state_map: Vec<DMatrix<f64>> = Vec::with_capacity(segments);
    for k in 0..=segments {
        // state_map[j] = Φ^{k−1−j} Γ for j < k.
        if k > 0 {
            for s in state_map.iter_mut() {
                *s = &phi * &*s;
            }
            state_map.push(gam.clone());
        }
        if k == segments {
            break;
        }
        // Row block k: R [x_k; u_k].
        let rx = r.columns(0, n).into_owned();
        let ru = r.columns(n, m).into_owned();
        for (j, s) in state_map.iter().enumerate() {
            l.view_mut((k * (n + m), j * m), (n + m, m))
                .copy_from(&(&rx * s));
        }
        l.view_mut((k * (n + m), k * m), (n + m, m)).copy_from(&ru);
    }
    if rt.nrows() > 0 {
        for (j, s) in state_map.iter().enumerate() {
            l.view_mut((segments * (n + m), j * m), (rt.nrows(), m))
                .copy_from(&(&rt * s));
        }
    }
    sigma_max(&l) / seg.sqrt()
}

/// `[system]` of a scenario file: a known-gain system instead of the arm, for calibrating
/// `rled verify` (`kind = "lti"`; matrices as lists of rows).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SystemSpec {
    /// `ẋ = A x + B w (+ B_u u)`, `z = C x + D w`, `u = −K x(t_k)` held over each period.
    Lti {
        /// `A`, n × n.
        a: Vec<Vec<f64>>,
        /// `B`, n × m (m disturbance channels).
        b: Vec<Vec<f64>>,
        /// `C`, p × n.
        c: Vec<Vec<f64>>,
        /// `D`, p × m (default 0).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        d: Option<Vec<Vec<f64>>>,
        /// `B_u`, n × q, for a static state feedback (with `k`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        bu: Option<Vec<Vec<f64>>>,
        /// `K`, q × n (with `bu`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        k: Option<Vec<Vec<f64>>>,
    },
}

fn matrix(field: &str, rows: &[Vec<f64>]) -> Result<DMatrix<f64>, SynthError> {
    let r = rows.len();
    let c = rows.first().map_or(0, |x| x.len());
    if r == 0 || c == 0 {
        return Err(SynthError::new(
            field,
            "[]",
            "must have at least one row and column",
        ));
    }
    for (i, row) in rows.iter().enumerate() {
        if row.len() != c {
            return Err(SynthError::new(
                format!("{field}[{i}]"),
                row.len(),
                format!("entries in this row; row 0 has {c}"),
            ));
        }
        for (j, x) in row.iter().enumerate() {
            if !x.is_finite() {
                return Err(SynthError::new(
                    format!("{field}[{i}][{j}]"),
                    x,
                    "must be finite",
                ));
            }
        }
    }
    Ok(DMatrix::from_fn(r, c, |i, j| rows[i][j]))
}

impl SystemSpec {
    /// The system (γ, ε0 and sampling to be set by the caller), checked.
    pub fn build(&self) -> Result<Lti, SynthError> {
        let SystemSpec::Lti { a, b, c, d, bu, k } = self;
        let d = d.as_ref().map(|d| matrix("system.d", d)).transpose()?;
        let mut s = Lti::new(
            "lti",
            matrix("system.a", a)?,
            matrix("system.b", b)?,
            matrix("system.c", c)?,
            d,
        )?;
        match (bu, k) {
            (None, None) => {}
            (Some(bu), Some(k)) => {
                let (bu, k) = (matrix("system.bu", bu)?, matrix("system.k", k)?);
                let n = s.a.nrows();
                if bu.nrows() != n {
                    return Err(SynthError::new(
                        "system.bu",
                        bu.nrows(),
                        format!("rows; must be {n} (as A)"),
                    ));
                }
                if k.nrows() != bu.ncols() || k.ncols() != n {
                    return Err(SynthError::new(
                        "system.k",
                        format!("{}×{}", k.nrows(), k.ncols()),
                        format!("must be {}×{n} (columns of bu × states)", bu.ncols()),
                    ));
                }
                s.feedback = Some((bu, k));
            }
            (Some(_), None) => return Err(SynthError::new("system.k", "missing", "bu needs k")),
            (None, Some(_)) => return Err(SynthError::new("system.bu", "missing", "k needs bu")),
        }
        if s.hinf_norm().is_none() {
            return Err(SynthError::new(
                "system.a",
                "unstable",
                "the (closed-loop) A must be Hurwitz: an unstable plant has no finite L2 gain",
            ));
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn second_order(
        zeta: f64,
        wn: f64,
    ) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        (
            DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -wn * wn, -2.0 * zeta * wn]),
            DMatrix::from_row_slice(2, 1, &[0.0, wn * wn]),
            DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
            DMatrix::zeros(1, 1),
        )
    }

    /// H∞ norms in closed form: `bc/(s + a)` has `|bc|/a`; `ωn²/(s² + 2ζωn s + ωn²)` has
    /// `1/(2ζ√(1 − ζ²))` for ζ < 1/√2 (the resonant peak).
    #[test]
    fn hinf_matches_closed_forms() {
        let a = DMatrix::from_element(1, 1, -5.0);
        let b = DMatrix::from_element(1, 1, 2.0);
        let c = DMatrix::from_element(1, 1, 1.5);
        let d = DMatrix::zeros(1, 1);
        let g = hinf_norm(&a, &b, &c, &d).unwrap();
        assert!((g - 0.6).abs() < 1e-8, "{g}");
        for zeta in [0.2, 0.05, 0.01] {
            let (a, b, c, d) = second_order(zeta, std::f64::consts::PI);
            let g = hinf_norm(&a, &b, &c, &d).unwrap();
            let exact = 1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt());
            assert!((g - exact).abs() < 1e-7 * exact, "ζ {zeta}: {g} vs {exact}");
        }
        // Unstable: no norm.
        let a = DMatrix::from_element(1, 1, 1.0);
        assert!(hinf_norm(&a, &b, &c, &d).is_none());
        // A feedthrough: ‖1/(s+1) + 2‖∞ = 3 (at ω = 0).
        let a = DMatrix::from_element(1, 1, -1.0);
        let one = DMatrix::from_element(1, 1, 1.0);
        let g = hinf_norm(&a, &one, &one, &DMatrix::from_element(1, 1, 2.0)).unwrap();
        assert!((g - 3.0).abs() < 1e-8, "{g}");
    }

    /// The window optimum is below the H∞ norm, approaches it for a long window, and
    /// for one segment equals the constant input's gain, computed here independently.
    #[test]
    fn window_optimum_bounds() {
        let a = DMatrix::from_element(1, 1, -5.0);
        let b = DMatrix::from_element(1, 1, 2.0);
        let c = DMatrix::from_element(1, 1, 1.5);
        let d = DMatrix::zeros(1, 1);
        let g = window_optimum(&a, &b, &c, &d, 64, 10.0, 12.0);
        assert!(g < 0.6 && g > 0.59, "{g}");
        // One segment of length T, tail 0: x(t) = (b/a)(1 − e^{−at}), ‖z‖² = c² ∫ x².
        let (aa, t) = (5.0f64, 1.0f64);
        let int = (t - 2.0 * (1.0 - libm::exp(-aa * t)) / aa
            + (1.0 - libm::exp(-2.0 * aa * t)) / (2.0 * aa))
            * (2.0f64 / aa).powi(2)
            * 1.5f64.powi(2);
        let g1 = window_optimum(&a, &b, &c, &d, 1, t, t);
        assert!((g1 - (int / t).sqrt()).abs() < 1e-10, "{g1}");
        let (a, b, c, d) = second_order(0.2, std::f64::consts::PI);
        let h = hinf_norm(&a, &b, &c, &d).unwrap();
        let g = window_optimum(&a, &b, &c, &d, 64, 10.0, 12.0);
        assert!(g < h && g > 0.9 * h, "{g} vs {h}");
    }
}

//! Shared helpers: column-major arrays with padded leading dimensions, safe wrappers over
//! the exported symbols, and nalgebra conversions for the references.

#![allow(dead_code, clippy::too_many_arguments)]

use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::ffi::{c_char, c_int};

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A column-major `rows × cols` array with leading dimension `ld > rows`: the padding rows
/// hold NaN, so a routine that reads them produces NaN and one that writes them is caught
/// by [`Stored::padding_untouched`].
#[derive(Debug, Clone)]
pub struct Stored {
    pub rows: usize,
    pub cols: usize,
    pub ld: usize,
    pub data: Vec<f64>,
}

impl Stored {
    pub fn random(rng: &mut ChaCha8Rng, rows: usize, cols: usize) -> Stored {
        let ld = rows + 1 + rng.random_range(0..3usize);
        let mut data = vec![f64::NAN; ld * cols.max(1)];
        for j in 0..cols {
            for i in 0..rows {
                data[i + j * ld] = rng.random_range(-1.0..1.0);
            }
        }
        Stored {
            rows,
            cols,
            ld,
            data,
        }
    }

    pub fn from_matrix(rng: &mut ChaCha8Rng, m: &DMatrix<f64>) -> Stored {
        let mut s = Stored::random(rng, m.nrows(), m.ncols());
        for j in 0..m.ncols() {
            for i in 0..m.nrows() {
                s.data[i + j * s.ld] = m[(i, j)];
            }
        }
        s
    }

    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i + j * self.ld]
    }

    pub fn set(&mut self, i: usize, j: usize, x: f64) {
        self.data[i + j * self.ld] = x;
    }

    pub fn matrix(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.rows, self.cols, |i, j| self.get(i, j))
    }

    /// Overwrites the strict triangle a routine must not read (`upper = true`: the strict
    /// upper one) with NaN.
    pub fn poison_strict(&mut self, upper: bool) {
        for j in 0..self.cols {
            for i in 0..self.rows {
                if (upper && i < j) || (!upper && i > j) {
                    self.set(i, j, f64::NAN);
                }
            }
        }
    }

    /// All of the matrix NaN (an output that must not be read).
    pub fn poison_all(&mut self) {
        for j in 0..self.cols {
            for i in 0..self.rows {
                self.set(i, j, f64::NAN);
            }
        }
    }

    pub fn padding_untouched(&self) -> bool {
        (0..self.cols).all(|j| (self.rows..self.ld).all(|i| self.data[i + j * self.ld].is_nan()))
    }

    pub fn ld(&self) -> i32 {
        self.ld as i32
    }
}

/// The symmetric matrix a routine sees from the `upper` (or lower) triangle of `s`.
pub fn symmetric_from(s: &Stored, upper: bool) -> DMatrix<f64> {
    DMatrix::from_fn(s.rows, s.cols, |i, j| {
        let (r, c) = if (i <= j) == upper { (i, j) } else { (j, i) };
        s.get(r, c)
    })
}

/// A random symmetric positive definite matrix `B Bᵀ + n I` (condition number ≲ 10).
pub fn spd(rng: &mut ChaCha8Rng, n: usize) -> DMatrix<f64> {
    let b = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    &b * b.transpose() + DMatrix::identity(n, n) * n as f64
}

pub fn symmetric(rng: &mut ChaCha8Rng, n: usize) -> DMatrix<f64> {
    let b = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    (&b + b.transpose()) * 0.5
}

/// A strided vector: element `i` at `i·inc` (or `(len − 1 − i)·|inc|` for `inc < 0`), the
/// gaps NaN.
#[derive(Debug, Clone)]
pub struct Strided {
    pub len: usize,
    pub inc: i32,
    pub data: Vec<f64>,
}

impl Strided {
    pub fn random(rng: &mut ChaCha8Rng, len: usize, inc: i32) -> Strided {
        let step = inc.unsigned_abs() as usize;
        let mut v = Strided {
            len,
            inc,
            data: vec![f64::NAN; 1 + (len.max(1) - 1) * step],
        };
        for i in 0..len {
            v.set(i, rng.random_range(-1.0..1.0));
        }
        v
    }

    fn index(&self, i: usize) -> usize {
        let step = self.inc.unsigned_abs() as usize;
        if self.inc > 0 {
            i * step
        } else {
            (self.len - 1 - i) * step
        }
    }

    pub fn get(&self, i: usize) -> f64 {
        self.data[self.index(i)]
    }

    pub fn set(&mut self, i: usize, x: f64) {
        let k = self.index(i);
        self.data[k] = x;
    }

    pub fn vector(&self) -> nalgebra::DVector<f64> {
        nalgebra::DVector::from_fn(self.len, |i, _| self.get(i))
    }

    pub fn gaps_untouched(&self) -> bool {
        let step = self.inc.unsigned_abs() as usize;
        (0..self.data.len())
            .filter(|k| k % step != 0)
            .all(|k| self.data[k].is_nan())
    }
}

/// Largest absolute entry, NaN if any entry is NaN (`f64::max` would drop it, and a NaN
/// read from the poisoned padding or triangle must fail the comparison).
pub fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, &x| {
        if a.is_nan() || x.is_nan() {
            f64::NAN
        } else {
            a.max(x.abs())
        }
    })
}

/// `‖a − b‖_max ≤ tol · scale`, with a message naming the case.
pub fn assert_close(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, scale: f64, what: &str) {
    assert_eq!(a.shape(), b.shape(), "{what}: shapes");
    let err = max_abs(&(a - b));
    assert!(
        err <= tol * scale.max(f64::MIN_POSITIVE),
        "{what}: error {err:e} > {tol:e} × {scale:e}\n{a}\n{b}"
    );
}

// Safe wrappers over the exported symbols (the tests pass correctly sized arrays).

fn ch(c: u8) -> c_char {
    c as c_char
}

#[allow(clippy::too_many_arguments)]
pub fn dgemm(
    ta: u8,
    tb: u8,
    m: usize,
    n: usize,
    k: usize,
    alpha: f64,
    a: &Stored,
    b: &Stored,
    beta: f64,
    c: &mut Stored,
) {
    let (m, n, k) = (m as c_int, n as c_int, k as c_int);
    // SAFETY: the arrays have the shapes and leading dimensions passed.
    unsafe {
        rled_blas::dgemm_(
            &ch(ta),
            &ch(tb),
            &m,
            &n,
            &k,
            &alpha,
            a.data.as_ptr(),
            &a.ld(),
            b.data.as_ptr(),
            &b.ld(),
            &beta,
            c.data.as_mut_ptr(),
            &c.ld(),
        )
    }
}

#[allow(clippy::too_many_arguments)]
pub fn dgemv(t: u8, a: &Stored, alpha: f64, x: &Strided, beta: f64, y: &mut Strided) {
    let (m, n) = (a.rows as c_int, a.cols as c_int);
    // SAFETY: as above.
    unsafe {
        rled_blas::dgemv_(
            &ch(t),
            &m,
            &n,
            &alpha,
            a.data.as_ptr(),
            &a.ld(),
            x.data.as_ptr(),
            &x.inc,
            &beta,
            y.data.as_mut_ptr(),
            &y.inc,
        )
    }
}

pub fn dsymv(uplo: u8, a: &Stored, alpha: f64, x: &Strided, beta: f64, y: &mut Strided) {
    let n = a.rows as c_int;
    // SAFETY: as above.
    unsafe {
        rled_blas::dsymv_(
            &ch(uplo),
            &n,
            &alpha,
            a.data.as_ptr(),
            &a.ld(),
            x.data.as_ptr(),
            &x.inc,
            &beta,
            y.data.as_mut_ptr(),
            &y.inc,
        )
    }
}

pub fn dsyrk(
    uplo: u8,
    t: u8,
    n: usize,
    k: usize,
    alpha: f64,
    a: &Stored,
    beta: f64,
    c: &mut Stored,
) {
    let (n, k) = (n as c_int, k as c_int);
    // SAFETY: as above.
    unsafe {
        rled_blas::dsyrk_(
            &ch(uplo),
            &ch(t),
            &n,
            &k,
            &alpha,
            a.data.as_ptr(),
            &a.ld(),
            &beta,
            c.data.as_mut_ptr(),
            &c.ld(),
        )
    }
}

#[allow(clippy::too_many_arguments)]
pub fn dsyr2k(
    uplo: u8,
    t: u8,
    n: usize,
    k: usize,
    alpha: f64,
    a: &Stored,
    b: &Stored,
    beta: f64,
    c: &mut Stored,
) {
    let (n, k) = (n as c_int, k as c_int);
    // SAFETY: as above.
    unsafe {
        rled_blas::dsyr2k_(
            &ch(uplo),
            &ch(t),
            &n,
            &k,
            &alpha,
            a.data.as_ptr(),
            &a.ld(),
            b.data.as_ptr(),
            &b.ld(),
            &beta,
            c.data.as_mut_ptr(),
            &c.ld(),
        )
    }
}

pub fn dpotrf(uplo: u8, a: &mut Stored) -> i32 {
    let n = a.rows as c_int;
    let mut info = 0;
    // SAFETY: as above.
    unsafe { rled_blas::dpotrf_(&ch(uplo), &n, a.data.as_mut_ptr(), &a.ld(), &mut info) };
    info
}

pub fn dpotrs(uplo: u8, a: &Stored, b: &mut Stored) -> i32 {
    let (n, nrhs) = (a.rows as c_int, b.cols as c_int);
    let mut info = 0;
    // SAFETY: as above.
    unsafe {
        rled_blas::dpotrs_(
            &ch(uplo),
            &n,
            &nrhs,
            a.data.as_ptr(),
            &a.ld(),
            b.data.as_mut_ptr(),
            &b.ld(),
            &mut info,
        )
    };
    info
}

pub fn dgesv(a: &mut Stored, ipiv: &mut [i32], b: &mut Stored) -> i32 {
    let (n, nrhs) = (a.rows as c_int, b.cols as c_int);
    let mut info = 0;
    // SAFETY: as above; ipiv has n entries.
    unsafe {
        rled_blas::dgesv_(
            &n,
            &nrhs,
            a.data.as_mut_ptr(),
            &a.ld(),
            ipiv.as_mut_ptr(),
            b.data.as_mut_ptr(),
            &b.ld(),
            &mut info,
        )
    };
    info
}

/// `?syevr` outputs.
#[derive(Debug)]
pub struct Eig {
    pub info: i32,
    pub m: i32,
    pub w: Vec<f64>,
    pub z: Stored,
    pub isuppz: Vec<i32>,
}

/// Calls `dsyevr_` with a workspace query first and then exactly the returned sizes.
#[allow(clippy::too_many_arguments)]
pub fn dsyevr(
    rng: &mut ChaCha8Rng,
    jobz: u8,
    range: u8,
    uplo: u8,
    a: &mut Stored,
    vl: f64,
    vu: f64,
    il: i32,
    iu: i32,
) -> (Eig, i32, i32) {
    let n = a.rows;
    let mut z = Stored::random(rng, n.max(1), n);
    z.poison_all();
    let mut out = Eig {
        info: 0,
        m: -1,
        w: vec![f64::NAN; n],
        z,
        isuppz: vec![0; 2 * n.max(1)],
    };
    let mut work = vec![0.0f64; 1];
    let mut iwork = vec![0i32; 1];
    let call = |out: &mut Eig,
                a: &mut Stored,
                work: &mut [f64],
                iwork: &mut [i32],
                lwork: i32,
                liwork: i32| {
        let nn = n as c_int;
        // SAFETY: as above; work and iwork have lwork and liwork entries (≥ 1).
        unsafe {
            rled_blas::dsyevr_(
                &ch(jobz),
                &ch(range),
                &ch(uplo),
                &nn,
                a.data.as_mut_ptr(),
                &a.ld(),
                &vl,
                &vu,
                &il,
                &iu,
                &-1.0,
                &mut out.m,
                out.w.as_mut_ptr(),
                out.z.data.as_mut_ptr(),
                &out.z.ld(),
                out.isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &liwork,
                &mut out.info,
            )
        }
    };
    call(&mut out, a, &mut work, &mut iwork, -1, -1);
    assert_eq!(out.info, 0, "workspace query");
    let (lwork, liwork) = (work[0] as i32, iwork[0]);
    let mut work = vec![f64::NAN; lwork as usize];
    let mut iwork = vec![0; liwork as usize];
    call(&mut out, a, &mut work, &mut iwork, lwork, liwork);
    (out, lwork, liwork)
}

/// `?gesvd` / `?gesdd` outputs.
#[derive(Debug)]
pub struct Svd {
    pub info: i32,
    pub s: Vec<f64>,
    pub u: Stored,
    pub vt: Stored,
    pub lwork: i32,
}

/// Calls `dgesvd_` (`dd = false`) or `dgesdd_` with job letters `ju`/`jv` (for gesdd
/// `ju` is `jobz`), a workspace query first and then exactly the returned size.
pub fn dsvd(rng: &mut ChaCha8Rng, dd: bool, ju: u8, jv: u8, a: &mut Stored) -> Svd {
    let (m, n) = (a.rows, a.cols);
    let k = m.min(n);
    let ucols = if ju == b'A' { m } else { k };
    let vrows = if jv == b'A' { n } else { k };
    let mut u = Stored::random(rng, m, ucols);
    u.poison_all();
    let mut vt = Stored::random(rng, vrows, n);
    vt.poison_all();
    let mut out = Svd {
        info: 0,
        s: vec![f64::NAN; k],
        u,
        vt,
        lwork: 0,
    };
    let mut iwork = vec![0i32; 8 * k.max(1)];
    let mut call = |out: &mut Svd, a: &mut Stored, work: &mut [f64], lwork: i32| {
        let (mm, nn) = (m as c_int, n as c_int);
        // SAFETY: as above.
        unsafe {
            if dd {
                rled_blas::dgesdd_(
                    &ch(ju),
                    &mm,
                    &nn,
                    a.data.as_mut_ptr(),
                    &a.ld(),
                    out.s.as_mut_ptr(),
                    out.u.data.as_mut_ptr(),
                    &out.u.ld(),
                    out.vt.data.as_mut_ptr(),
                    &out.vt.ld(),
                    work.as_mut_ptr(),
                    &lwork,
                    iwork.as_mut_ptr(),
                    &mut out.info,
                )
            } else {
                rled_blas::dgesvd_(
                    &ch(ju),
                    &ch(jv),
                    &mm,
                    &nn,
                    a.data.as_mut_ptr(),
                    &a.ld(),
                    out.s.as_mut_ptr(),
                    out.u.data.as_mut_ptr(),
                    &out.u.ld(),
                    out.vt.data.as_mut_ptr(),
                    &out.vt.ld(),
                    work.as_mut_ptr(),
                    &lwork,
                    &mut out.info,
                )
            }
        }
    };
    let mut work = vec![0.0f64; 1];
    call(&mut out, a, &mut work, -1);
    assert_eq!(out.info, 0, "workspace query");
    out.lwork = work[0] as i32;
    let mut work = vec![f64::NAN; out.lwork as usize];
    let lwork = out.lwork;
    call(&mut out, a, &mut work, lwork);
    out
}

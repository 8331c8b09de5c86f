//! BLAS levels 2 and 3: `?gemm`, `?gemv`, `?symv`, `?syrk`, `?syr2k`, with the reference
//! BLAS argument checks (an illegal argument is reported on stderr by [`xerbla`] and the
//! call returns without touching its outputs, as OpenBLAS does) and quick returns
//! (`beta = 0` never reads the output, `alpha = 0` never reads the inputs).
//!
//! Products of fewer than [`SMALL`] multiply-adds (Clarabel's PSD cones here are 2 × 2 to
//! 6 × 6) are plain loops over the faer views: faer's matmul dispatch costs more than the
//! arithmetic at that size, and made the λ certificate 2.7 times slower than OpenBLAS.

use crate::raw::{mat, mat_mut, vector, vector_mut};
use crate::{Scalar, transpose_flag, upper_flag, xerbla};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{BlockStructure, matmul as tri_matmul};
use faer::{Accum, MatMut, MatRef, Par};

/// Below this many multiply-adds a product is a plain loop (see the module note).
const SMALL: usize = 512;

/// `C ← α Σ lhs·rhs + β C` over the lower triangle of `C` (all of it when `full`), one dot
/// product per entry; `beta = 0` never reads `C`.
fn small_product<T: Scalar>(
    mut c: MatMut<'_, T>,
    terms: &[(MatRef<'_, T>, MatRef<'_, T>)],
    alpha: T,
    beta: T,
    full: bool,
) {
    for j in 0..c.ncols() {
        let start = if full { 0 } else { j };
        for i in start..c.nrows() {
            let mut s = T::zero();
            for (a, b) in terms {
                for l in 0..a.ncols() {
                    s += a[(i, l)] * b[(l, j)];
                }
            }
            c[(i, j)] = if beta == T::zero() {
                alpha * s
            } else {
                alpha * s + beta * c[(i, j)]
            };
        }
    }
}

/// Scales the lower triangle of `c` (all of it when `full`) by `beta` and returns how the
/// product is then accumulated: `beta = 0` overwrites without reading.
fn scale<T: Scalar>(mut c: MatMut<'_, T>, beta: T, full: bool) -> Accum {
    if beta == T::zero() {
        return Accum::Replace;
    }
    if beta != T::one() {
        for j in 0..c.ncols() {
            let start = if full { 0 } else { j };
            for i in start..c.nrows() {
                c[(i, j)] *= beta;
            }
        }
    }
    Accum::Add
}

/// Zeroes the lower triangle of `c` (all of it when `full`): `beta = 0` with nothing to add.
fn zero<T: Scalar>(mut c: MatMut<'_, T>, full: bool) {
    for j in 0..c.ncols() {
        let start = if full { 0 } else { j };
        for i in start..c.nrows() {
            c[(i, j)] = T::zero();
        }
    }
}

fn at_least_one(n: i32) -> i32 {
    n.max(1)
}

/// `C ← α op(A) op(B) + β C`.
///
/// # Safety
/// BLAS `?gemm` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn gemm<T: Scalar>(
    transa: u8,
    transb: u8,
    m: i32,
    n: i32,
    k: i32,
    alpha: T,
    a: *const T,
    lda: i32,
    b: *const T,
    ldb: i32,
    beta: T,
    c: *mut T,
    ldc: i32,
) {
    let ta = transpose_flag(transa);
    let tb = transpose_flag(transb);
    let nrowa = if ta == Some(true) { k } else { m };
    let nrowb = if tb == Some(true) { n } else { k };
    let bad = if ta.is_none() {
        1
    } else if tb.is_none() {
        2
    } else if m < 0 {
        3
    } else if n < 0 {
        4
    } else if k < 0 {
        5
    } else if lda < at_least_one(nrowa) {
        8
    } else if ldb < at_least_one(nrowb) {
        10
    } else if ldc < at_least_one(m) {
        13
    } else {
        0
    };
    if bad != 0 {
        return xerbla::<T>("GEMM", bad);
    }
    let (ta, tb) = (ta == Some(true), tb == Some(true));
    let (m, n, k) = (m as usize, n as usize, k as usize);
    if m == 0 || n == 0 || ((alpha == T::zero() || k == 0) && beta == T::one()) {
        return;
    }
    // SAFETY: shapes and leading dimension checked above.
    let c = unsafe { mat_mut(c, m, n, ldc as usize) };
    if alpha == T::zero() || k == 0 {
        if beta == T::zero() {
            zero(c, true);
        } else {
            scale(c, beta, true);
        }
        return;
    }
    let (ra, ca) = if ta { (k, m) } else { (m, k) };
    let (rb, cb) = if tb { (n, k) } else { (k, n) };
    // SAFETY: shapes and leading dimensions checked above.
    let (a, b) = unsafe { (mat(a, ra, ca, lda as usize), mat(b, rb, cb, ldb as usize)) };
    let a = if ta { a.transpose() } else { a };
    let b = if tb { b.transpose() } else { b };
    if m * n * k < SMALL {
        return small_product(c, &[(a, b)], alpha, beta, true);
    }
    let mut c = c;
    let acc = scale(c.as_mut(), beta, true);
    matmul(c, acc, a, b, alpha, Par::Seq);
}

/// `y ← α op(A) x + β y`.
///
/// # Safety
/// BLAS `?gemv` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn gemv<T: Scalar>(
    trans: u8,
    m: i32,
    n: i32,
    alpha: T,
    a: *const T,
    lda: i32,
    x: *const T,
    incx: i32,
    beta: T,
    y: *mut T,
    incy: i32,
) {
    let t = transpose_flag(trans);
    let bad = if t.is_none() {
        1
    } else if m < 0 {
        2
    } else if n < 0 {
        3
    } else if lda < at_least_one(m) {
        6
    } else if incx == 0 {
        8
    } else if incy == 0 {
        11
    } else {
        0
    };
    if bad != 0 {
        return xerbla::<T>("GEMV", bad);
    }
    let t = t == Some(true);
    let (m, n) = (m as usize, n as usize);
    if m == 0 || n == 0 || (alpha == T::zero() && beta == T::one()) {
        return;
    }
    let (lenx, leny) = if t { (m, n) } else { (n, m) };
    // SAFETY: length and increment checked above.
    let mut y = unsafe { vector_mut(y, leny, incy as isize) };
    if alpha == T::zero() {
        if beta == T::zero() {
            zero(y, true);
        } else {
            scale(y, beta, true);
        }
        return;
    }
    // SAFETY: shapes, leading dimension and increment checked above.
    let (a, x) = unsafe { (mat(a, m, n, lda as usize), vector(x, lenx, incx as isize)) };
    let a = if t { a.transpose() } else { a };
    if m * n < SMALL {
        return small_product(y, &[(a, x)], alpha, beta, true);
    }
    let acc = scale(y.as_mut(), beta, true);
    matmul(y, acc, a, x, alpha, Par::Seq);
}

/// `y ← α A x + β y`, `A` symmetric, only its `uplo` triangle read.
///
/// # Safety
/// BLAS `?symv` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn symv<T: Scalar>(
    uplo: u8,
    n: i32,
    alpha: T,
    a: *const T,
    lda: i32,
    x: *const T,
    incx: i32,
    beta: T,
    y: *mut T,
    incy: i32,
) {
    let up = upper_flag(uplo);
    let bad = if up.is_none() {
        1
    } else if n < 0 {
        2
    } else if lda < at_least_one(n) {
        5
    } else if incx == 0 {
        7
    } else if incy == 0 {
        10
    } else {
        0
    };
    if bad != 0 {
        return xerbla::<T>("SYMV", bad);
    }
    let n = n as usize;
    if n == 0 || (alpha == T::zero() && beta == T::one()) {
        return;
    }
    // SAFETY: length and increment checked above.
    let mut y = unsafe { vector_mut(y, n, incy as isize) };
    if alpha == T::zero() {
        if beta == T::zero() {
            zero(y, true);
        } else {
            scale(y, beta, true);
        }
        return;
    }
    // SAFETY: shape, leading dimension and increment checked above.
    let (a, x) = unsafe { (mat(a, n, n, lda as usize), vector(x, n, incx as isize)) };
    // The referenced triangle as the lower one: A x = tril(A) x + strict_tril(A)ᵀ x.
    let low = if up == Some(true) { a.transpose() } else { a };
    if n * n < SMALL {
        for i in 0..n {
            let mut s = T::zero();
            for j in 0..n {
                let aij = if i >= j { low[(i, j)] } else { low[(j, i)] };
                s += aij * x[(j, 0)];
            }
            y[(i, 0)] = if beta == T::zero() {
                alpha * s
            } else {
                alpha * s + beta * y[(i, 0)]
            };
        }
        return;
    }
    let acc = scale(y.as_mut(), beta, true);
    use BlockStructure::{Rectangular, StrictTriangularUpper, TriangularLower};
    tri_matmul(
        y.as_mut(),
        Rectangular,
        acc,
        low,
        TriangularLower,
        x,
        Rectangular,
        alpha,
        Par::Seq,
    );
    tri_matmul(
        y,
        Rectangular,
        Accum::Add,
        low.transpose(),
        StrictTriangularUpper,
        x,
        Rectangular,
        alpha,
        Par::Seq,
    );
}

/// Shared checks of `?syrk` / `?syr2k`; `ld_pos` are the positions of the leading
/// dimensions of the inputs and of `C`.
#[allow(clippy::too_many_arguments)]
fn check_rank_k(
    uplo: u8,
    trans: u8,
    n: i32,
    k: i32,
    lds: &[i32],
    ld_pos: &[i32],
    ldc: i32,
    ldc_pos: i32,
) -> Result<(bool, bool), i32> {
    let up = upper_flag(uplo).ok_or(1)?;
    let t = transpose_flag(trans).ok_or(2)?;
    if n < 0 {
        return Err(3);
    }
    if k < 0 {
        return Err(4);
    }
    let nrowa = if t { k } else { n };
    for (&ld, &pos) in lds.iter().zip(ld_pos) {
        if ld < at_least_one(nrowa) {
            return Err(pos);
        }
    }
    if ldc < at_least_one(n) {
        return Err(ldc_pos);
    }
    Ok((up, t))
}

/// `C ← α op(A) op(A)ᵀ + β C`, only the `uplo` triangle of `C` read and written.
///
/// # Safety
/// BLAS `?syrk` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn syrk<T: Scalar>(
    uplo: u8,
    trans: u8,
    n: i32,
    k: i32,
    alpha: T,
    a: *const T,
    lda: i32,
    beta: T,
    c: *mut T,
    ldc: i32,
) {
    let (up, t) = match check_rank_k(uplo, trans, n, k, &[lda], &[7], ldc, 10) {
        Ok(f) => f,
        Err(pos) => return xerbla::<T>("SYRK", pos),
    };
    let (n, k) = (n as usize, k as usize);
    if n == 0 || ((alpha == T::zero() || k == 0) && beta == T::one()) {
        return;
    }
    // SAFETY: shape and leading dimension checked above.
    let c = unsafe { mat_mut(c, n, n, ldc as usize) };
    // The referenced triangle as the lower one (the result is symmetric).
    let mut c = if up { c.transpose_mut() } else { c };
    if alpha == T::zero() || k == 0 {
        if beta == T::zero() {
            zero(c, false);
        } else {
            scale(c, beta, false);
        }
        return;
    }
    let (ra, ca) = if t { (k, n) } else { (n, k) };
    // SAFETY: shape and leading dimension checked above.
    let a = unsafe { mat(a, ra, ca, lda as usize) };
    let a = if t { a.transpose() } else { a };
    if n * n * k < SMALL {
        return small_product(c, &[(a, a.transpose())], alpha, beta, false);
    }
    let acc = scale(c.as_mut(), beta, false);
    use BlockStructure::{Rectangular, TriangularLower};
    tri_matmul(
        c,
        TriangularLower,
        acc,
        a,
        Rectangular,
        a.transpose(),
        Rectangular,
        alpha,
        Par::Seq,
    );
}

/// `C ← α (op(A) op(B)ᵀ + op(B) op(A)ᵀ) + β C`, only the `uplo` triangle of `C` read and
/// written.
///
/// # Safety
/// BLAS `?syr2k` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn syr2k<T: Scalar>(
    uplo: u8,
    trans: u8,
    n: i32,
    k: i32,
    alpha: T,
    a: *const T,
    lda: i32,
    b: *const T,
    ldb: i32,
    beta: T,
    c: *mut T,
    ldc: i32,
) {
    let (up, t) = match check_rank_k(uplo, trans, n, k, &[lda, ldb], &[7, 9], ldc, 12) {
        Ok(f) => f,
        Err(pos) => return xerbla::<T>("SYR2K", pos),
    };
    let (n, k) = (n as usize, k as usize);
    if n == 0 || ((alpha == T::zero() || k == 0) && beta == T::one()) {
        return;
    }
    // SAFETY: shape and leading dimension checked above.
    let c = unsafe { mat_mut(c, n, n, ldc as usize) };
    let mut c = if up { c.transpose_mut() } else { c };
    if alpha == T::zero() || k == 0 {
        if beta == T::zero() {
            zero(c, false);
        } else {
            scale(c, beta, false);
        }
        return;
    }
    let (ra, ca) = if t { (k, n) } else { (n, k) };
    // SAFETY: shapes and leading dimensions checked above.
    let (a, b) = unsafe { (mat(a, ra, ca, lda as usize), mat(b, ra, ca, ldb as usize)) };
    let (a, b) = if t {
        (a.transpose(), b.transpose())
    } else {
        (a, b)
    };
    if 2 * n * n * k < SMALL {
        return small_product(
            c,
            &[(a, b.transpose()), (b, a.transpose())],
            alpha,
            beta,
            false,
        );
    }
    let acc = scale(c.as_mut(), beta, false);
    use BlockStructure::{Rectangular, TriangularLower};
    tri_matmul(
        c.as_mut(),
        TriangularLower,
        acc,
        a,
        Rectangular,
        b.transpose(),
        Rectangular,
        alpha,
        Par::Seq,
    );
    tri_matmul(
        c,
        TriangularLower,
        Accum::Add,
        b,
        Rectangular,
        a.transpose(),
        Rectangular,
        alpha,
        Par::Seq,
    );
}

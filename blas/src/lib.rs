//! The BLAS/LAPACK routines Clarabel's PSD cones call, in pure Rust.
//!
//! **Why this crate exists.** Clarabel's `sdp` feature calls a dozen dense BLAS/LAPACK
//! routines through the Fortran ABI: `blas-sys` and `lapack-sys` only *declare* `dgemm_`,
//! `dsyevr_`, …, and `blas-src` / `lapack-src` only choose which library defines them. The
//! choices on offer are all system libraries (OpenBLAS, MKL, Accelerate, netlib), so the
//! project used to need `libopenblas-dev` to link, and `cargo run` failed on a machine
//! with nothing but the Rust toolchain. This crate *defines* those symbols instead —
//! `#[unsafe(no_mangle)] extern "C"`, with the reference argument conventions
//! (column-major, leading dimensions, `uplo` / `trans` letters, `lwork = -1` workspace
//! queries, `info` codes) — and computes each with faer (matmul, Cholesky, LU,
//! self-adjoint eigendecomposition, SVD). Linking it into a binary (`use rled_blas as _;`
//! in `rled-bounds`) is all Clarabel needs.
//!
//! Exactly the routines of clarabel 0.11.1's `src/algebra/dense/blas/traits.rs`, in both
//! precisions it instantiates: `?gemm`, `?gemv`, `?symv`, `?syrk`, `?syr2k` (BLAS) and
//! `?potrf`, `?potrs`, `?gesv`, `?syevr`, `?gesvd`, `?gesdd` (LAPACK), `?` = `s`, `d`.
//! Everything runs sequentially (`Par::Seq`): the results do not depend on the thread
//! count, and the matrices Clarabel passes are small.
//!
//! This is the one crate of the workspace allowed `unsafe`: the exported functions take
//! raw pointers. Every `unsafe` block reads a by-reference scalar argument or turns a
//! pointer plus sizes and strides into a faer view ([`raw`]), after the sizes have been
//! checked; the arithmetic is safe faer code.

mod blas;
mod lapack;
mod raw;

use raw::read;
use std::ffi::{c_char, c_int};

/// The two precisions, as faer sees them.
pub(crate) trait Scalar: faer::traits::RealField + Copy {
    /// `S` or `D`, for [`xerbla`]'s message.
    const PREFIX: char;
    /// A workspace size as LAPACK reports it in `work[0]` (rounded up).
    fn count(n: usize) -> Self;
}

impl Scalar for f64 {
    const PREFIX: char = 'D';
    fn count(n: usize) -> f64 {
        n as f64
    }
}

impl Scalar for f32 {
    const PREFIX: char = 'S';
    fn count(n: usize) -> f32 {
        // f32 is exact to 2²⁴; above, round up so that `work[0] as usize ≥ n`.
        let x = n as f32;
        if (x as usize) < n {
            x * (1.0 + f32::EPSILON)
        } else {
            x
        }
    }
}

/// `'N'` → no transpose, `'T'` / `'C'` → transpose (real matrices), else illegal.
pub(crate) fn transpose_flag(c: u8) -> Option<bool> {
    match c.to_ascii_uppercase() {
        b'N' => Some(false),
        b'T' | b'C' => Some(true),
        _ => None,
    }
}

/// `'U'` → upper triangle, `'L'` → lower, else illegal.
pub(crate) fn upper_flag(c: u8) -> Option<bool> {
    match c.to_ascii_uppercase() {
        b'U' => Some(true),
        b'L' => Some(false),
        _ => None,
    }
}

/// The reference BLAS error handler, as OpenBLAS implements it: report the illegal
/// argument on stderr and return (the routine then does nothing).
pub(crate) fn xerbla<T: Scalar>(name: &str, pos: i32) {
    eprintln!(
        " ** On entry to {}{name} parameter number {pos} had an illegal value",
        T::PREFIX
    );
}

/// The exported symbols of one precision. Every scalar argument arrives by reference
/// (Fortran ABI), the character arguments as one `c_char`.
macro_rules! exports {
    ($T:ty; $gemm:ident, $gemv:ident, $symv:ident, $syrk:ident, $syr2k:ident,
     $potrf:ident, $potrs:ident, $gesv:ident, $syevr:ident, $gesvd:ident, $gesdd:ident) => {
        /// BLAS `?gemm`: `C ← α op(A) op(B) + β C`.
        ///
        /// # Safety
        /// The reference BLAS contract: valid pointers, arrays as large as the sizes and
        /// leading dimensions say, `C` not overlapping `A` or `B`.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $gemm(
            transa: *const c_char,
            transb: *const c_char,
            m: *const c_int,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            b: *const $T,
            ldb: *const c_int,
            beta: *const $T,
            c: *mut $T,
            ldc: *const c_int,
        ) {
            // SAFETY: the BLAS contract (scalars by reference, arrays sized as declared).
            unsafe {
                blas::gemm::<$T>(
                    read(transa) as u8,
                    read(transb) as u8,
                    read(m),
                    read(n),
                    read(k),
                    read(alpha),
                    a,
                    read(lda),
                    b,
                    read(ldb),
                    read(beta),
                    c,
                    read(ldc),
                )
            }
        }

        /// BLAS `?gemv`: `y ← α op(A) x + β y`.
        ///
        /// # Safety
        /// The reference BLAS contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $gemv(
            trans: *const c_char,
            m: *const c_int,
            n: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            x: *const $T,
            incx: *const c_int,
            beta: *const $T,
            y: *mut $T,
            incy: *const c_int,
        ) {
            // SAFETY: the BLAS contract.
            unsafe {
                blas::gemv::<$T>(
                    read(trans) as u8,
                    read(m),
                    read(n),
                    read(alpha),
                    a,
                    read(lda),
                    x,
                    read(incx),
                    read(beta),
                    y,
                    read(incy),
                )
            }
        }

        /// BLAS `?symv`: `y ← α A x + β y`, `A` symmetric from its `uplo` triangle.
        ///
        /// # Safety
        /// The reference BLAS contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $symv(
            uplo: *const c_char,
            n: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            x: *const $T,
            incx: *const c_int,
            beta: *const $T,
            y: *mut $T,
            incy: *const c_int,
        ) {
            // SAFETY: the BLAS contract.
            unsafe {
                blas::symv::<$T>(
                    read(uplo) as u8,
                    read(n),
                    read(alpha),
                    a,
                    read(lda),
                    x,
                    read(incx),
                    read(beta),
                    y,
                    read(incy),
                )
            }
        }

        /// BLAS `?syrk`: `C ← α op(A) op(A)ᵀ + β C` on the `uplo` triangle.
        ///
        /// # Safety
        /// The reference BLAS contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $syrk(
            uplo: *const c_char,
            trans: *const c_char,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            beta: *const $T,
            c: *mut $T,
            ldc: *const c_int,
        ) {
            // SAFETY: the BLAS contract.
            unsafe {
                blas::syrk::<$T>(
                    read(uplo) as u8,
                    read(trans) as u8,
                    read(n),
                    read(k),
                    read(alpha),
                    a,
                    read(lda),
                    read(beta),
                    c,
                    read(ldc),
                )
            }
        }

        /// BLAS `?syr2k`: `C ← α (op(A) op(B)ᵀ + op(B) op(A)ᵀ) + β C` on the `uplo`
        /// triangle.
        ///
        /// # Safety
        /// The reference BLAS contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $syr2k(
            uplo: *const c_char,
            trans: *const c_char,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            b: *const $T,
            ldb: *const c_int,
            beta: *const $T,
            c: *mut $T,
            ldc: *const c_int,
        ) {
            // SAFETY: the BLAS contract.
            unsafe {
                blas::syr2k::<$T>(
                    read(uplo) as u8,
                    read(trans) as u8,
                    read(n),
                    read(k),
                    read(alpha),
                    a,
                    read(lda),
                    b,
                    read(ldb),
                    read(beta),
                    c,
                    read(ldc),
                )
            }
        }

        /// LAPACK `?potrf`: Cholesky factorisation in place.
        ///
        /// # Safety
        /// The reference LAPACK contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $potrf(
            uplo: *const c_char,
            n: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            info: *mut c_int,
        ) {
            // SAFETY: the LAPACK contract.
            unsafe { lapack::potrf::<$T>(read(uplo) as u8, read(n), a, read(lda), info) }
        }

        /// LAPACK `?potrs`: solve with a `?potrf` factor.
        ///
        /// # Safety
        /// The reference LAPACK contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $potrs(
            uplo: *const c_char,
            n: *const c_int,
            nrhs: *const c_int,
            a: *const $T,
            lda: *const c_int,
            b: *mut $T,
            ldb: *const c_int,
            info: *mut c_int,
        ) {
            // SAFETY: the LAPACK contract.
            unsafe {
                lapack::potrs::<$T>(
                    read(uplo) as u8,
                    read(n),
                    read(nrhs),
                    a,
                    read(lda),
                    b,
                    read(ldb),
                    info,
                )
            }
        }

        /// LAPACK `?gesv`: `A X = B` by LU with partial pivoting.
        ///
        /// # Safety
        /// The reference LAPACK contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $gesv(
            n: *const c_int,
            nrhs: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            ipiv: *mut c_int,
            b: *mut $T,
            ldb: *const c_int,
            info: *mut c_int,
        ) {
            // SAFETY: the LAPACK contract.
            unsafe {
                lapack::gesv::<$T>(read(n), read(nrhs), a, read(lda), ipiv, b, read(ldb), info)
            }
        }

        /// LAPACK `?syevr`: symmetric eigendecomposition.
        ///
        /// # Safety
        /// The reference LAPACK contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $syevr(
            jobz: *const c_char,
            range: *const c_char,
            uplo: *const c_char,
            n: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            vl: *const $T,
            vu: *const $T,
            il: *const c_int,
            iu: *const c_int,
            abstol: *const $T,
            m: *mut c_int,
            w: *mut $T,
            z: *mut $T,
            ldz: *const c_int,
            isuppz: *mut c_int,
            work: *mut $T,
            lwork: *const c_int,
            iwork: *mut c_int,
            liwork: *const c_int,
            info: *mut c_int,
        ) {
            let _ = abstol; // faer iterates to full accuracy
            // SAFETY: the LAPACK contract.
            unsafe {
                lapack::syevr::<$T>(
                    read(jobz) as u8,
                    read(range) as u8,
                    read(uplo) as u8,
                    read(n),
                    a,
                    read(lda),
                    read(vl),
                    read(vu),
                    read(il),
                    read(iu),
                    m,
                    w,
                    z,
                    read(ldz),
                    isuppz,
                    work,
                    read(lwork),
                    iwork,
                    read(liwork),
                    info,
                )
            }
        }

        /// LAPACK `?gesvd`: singular value decomposition (QR driver).
        ///
        /// # Safety
        /// The reference LAPACK contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $gesvd(
            jobu: *const c_char,
            jobvt: *const c_char,
            m: *const c_int,
            n: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            s: *mut $T,
            u: *mut $T,
            ldu: *const c_int,
            vt: *mut $T,
            ldvt: *const c_int,
            work: *mut $T,
            lwork: *const c_int,
            info: *mut c_int,
        ) {
            // SAFETY: the LAPACK contract.
            unsafe {
                lapack::gesvd::<$T>(
                    read(jobu) as u8,
                    read(jobvt) as u8,
                    read(m),
                    read(n),
                    a,
                    read(lda),
                    s,
                    u,
                    read(ldu),
                    vt,
                    read(ldvt),
                    work,
                    read(lwork),
                    info,
                )
            }
        }

        /// LAPACK `?gesdd`: singular value decomposition (divide-and-conquer driver).
        ///
        /// # Safety
        /// The reference LAPACK contract.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $gesdd(
            jobz: *const c_char,
            m: *const c_int,
            n: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            s: *mut $T,
            u: *mut $T,
            ldu: *const c_int,
            vt: *mut $T,
            ldvt: *const c_int,
            work: *mut $T,
            lwork: *const c_int,
            iwork: *mut c_int,
            info: *mut c_int,
        ) {
            let _ = iwork; // not needed
            // SAFETY: the LAPACK contract.
            unsafe {
                lapack::gesdd::<$T>(
                    read(jobz) as u8,
                    read(m),
                    read(n),
                    a,
                    read(lda),
                    s,
                    u,
                    read(ldu),
                    vt,
                    read(ldvt),
                    work,
                    read(lwork),
                    info,
                )
            }
        }
    };
}

exports!(f64; dgemm_, dgemv_, dsymv_, dsyrk_, dsyr2k_,
         dpotrf_, dpotrs_, dgesv_, dsyevr_, dgesvd_, dgesdd_);
exports!(f32; sgemm_, sgemv_, ssymv_, ssyrk_, ssyr2k_,
         spotrf_, spotrs_, sgesv_, ssyevr_, sgesvd_, sgesdd_);

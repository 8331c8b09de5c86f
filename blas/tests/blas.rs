//! BLAS levels 2 and 3 against products computed another way (nalgebra), on random
//! matrices of sizes 1–12 with leading dimensions larger than the row count (padding NaN),
//! every `trans` / `uplo` letter, negative and non-unit increments, and `beta = 0` with a
//! NaN output (which must not be read). Tolerance: 1e-12 relative to the sum of the
//! magnitudes that enter an entry.

mod common;

use common::*;
use nalgebra::DMatrix;
use rand::RngExt;

fn op(m: &DMatrix<f64>, t: u8) -> DMatrix<f64> {
    if t == b'N' { m.clone() } else { m.transpose() }
}

#[test]
fn gemm_matches_the_dense_product_for_every_trans_pair() {
    let mut rng = rng(1);
    for case in 0..160 {
        let ta = [b'N', b'T', b'C', b'n'][case % 4];
        let tb = [b'N', b'T', b't', b'N'][(case / 4) % 4];
        let (m, n, k) = (
            rng.random_range(1..=12),
            rng.random_range(1..=12),
            rng.random_range(1..=12),
        );
        let a = if ta.eq_ignore_ascii_case(&b'N') {
            Stored::random(&mut rng, m, k)
        } else {
            Stored::random(&mut rng, k, m)
        };
        let b = if tb.eq_ignore_ascii_case(&b'N') {
            Stored::random(&mut rng, k, n)
        } else {
            Stored::random(&mut rng, n, k)
        };
        let mut c = Stored::random(&mut rng, m, n);
        let alpha = rng.random_range(-2.0..2.0);
        let beta = if case % 5 == 0 {
            0.0
        } else {
            rng.random_range(-2.0..2.0)
        };
        let c0 = c.matrix();
        if beta == 0.0 {
            c.poison_all();
        }
        dgemm(ta, tb, m, n, k, alpha, &a, &b, beta, &mut c);
        let (oa, ob) = (
            op(&a.matrix(), ta.to_ascii_uppercase()),
            op(&b.matrix(), tb.to_ascii_uppercase()),
        );
        let c0 = if beta == 0.0 {
            DMatrix::zeros(m, n)
        } else {
            c0
        };
        let want = &oa * &ob * alpha + &c0 * beta;
        let scale = (oa.abs() * ob.abs()).max() * alpha.abs() + max_abs(&c0) * beta.abs();
        assert_close(
            &c.matrix(),
            &want,
            1e-12,
            scale,
            &format!("gemm {} {} {m}x{n}x{k}", ta as char, tb as char),
        );
        assert!(c.padding_untouched(), "gemm wrote outside C");
    }
}

#[test]
fn gemm_with_alpha_zero_scales_c_only() {
    let mut rng = rng(2);
    let a = Stored::random(&mut rng, 3, 4);
    let b = Stored::random(&mut rng, 4, 5);
    let mut c = Stored::random(&mut rng, 3, 5);
    let c0 = c.matrix();
    dgemm(b'N', b'N', 3, 5, 4, 0.0, &a, &b, 0.5, &mut c);
    assert_eq!(c.matrix(), &c0 * 0.5);
}

#[test]
fn gemv_matches_the_dense_product_with_strides() {
    let mut rng = rng(3);
    for case in 0..160 {
        let t = [b'N', b'T', b'C'][case % 3];
        // Sizes 1–12, and 20–40 for every other case so that the faer path (above the
        // plain loop's cut-off) is exercised too.
        let hi = if case % 2 == 0 { 1..=12 } else { 20..=40 };
        let (m, n) = (rng.random_range(hi.clone()), rng.random_range(hi));
        let a = Stored::random(&mut rng, m, n);
        let (lx, ly) = if t == b'N' { (n, m) } else { (m, n) };
        let incs = [1, 2, -1, -3];
        let x = Strided::random(&mut rng, lx, incs[case % 4]);
        let mut y = Strided::random(&mut rng, ly, incs[(case / 4) % 4]);
        let alpha = rng.random_range(-2.0..2.0);
        let beta = if case % 7 == 0 {
            0.0
        } else {
            rng.random_range(-2.0..2.0)
        };
        let y0 = if beta == 0.0 {
            nalgebra::DVector::zeros(ly)
        } else {
            y.vector()
        };
        if beta == 0.0 {
            for i in 0..ly {
                y.set(i, f64::NAN);
            }
        }
        dgemv(t, &a, alpha, &x, beta, &mut y);
        let oa = op(&a.matrix(), if t == b'N' { b'N' } else { b'T' });
        let want = &oa * x.vector() * alpha + &y0 * beta;
        let scale = (oa.abs() * x.vector().abs()).max() * alpha.abs() + y0.amax() * beta.abs();
        let got = DMatrix::from_column_slice(ly, 1, y.vector().as_slice());
        let want = DMatrix::from_column_slice(ly, 1, want.as_slice());
        assert_close(
            &got,
            &want,
            1e-12,
            scale,
            &format!("gemv {} {m}x{n} incx {} incy {}", t as char, x.inc, y.inc),
        );
        assert!(y.gaps_untouched(), "gemv wrote between the elements of y");
    }
}

#[test]
fn symv_reads_only_its_triangle() {
    let mut rng = rng(4);
    for case in 0..96 {
        let uplo = [b'U', b'L'][case % 2];
        // 1–12, and 24–40 for every third case (the faer path).
        let n = if case % 3 == 0 {
            rng.random_range(24..=40)
        } else {
            rng.random_range(1..=12)
        };
        let sym = symmetric(&mut rng, n);
        let mut a = Stored::from_matrix(&mut rng, &sym);
        let full = a.matrix();
        a.poison_strict(uplo == b'L');
        let incs = [1, -2, 3, -1];
        let x = Strided::random(&mut rng, n, incs[(case / 2) % 4]);
        let mut y = Strided::random(&mut rng, n, incs[(case / 8) % 4]);
        let alpha = rng.random_range(-2.0..2.0);
        let beta = if case % 5 == 0 {
            0.0
        } else {
            rng.random_range(-2.0..2.0)
        };
        let y0 = if beta == 0.0 {
            nalgebra::DVector::zeros(n)
        } else {
            y.vector()
        };
        dsymv(uplo, &a, alpha, &x, beta, &mut y);
        let want = &full * x.vector() * alpha + &y0 * beta;
        let scale = (full.abs() * x.vector().abs()).max() * alpha.abs() + y0.amax() * beta.abs();
        let got = DMatrix::from_column_slice(n, 1, y.vector().as_slice());
        let want = DMatrix::from_column_slice(n, 1, want.as_slice());
        assert_close(
            &got,
            &want,
            1e-12,
            scale,
            &format!("symv {} n={n}", uplo as char),
        );
        assert!(y.gaps_untouched());
    }
}

/// Checks the `uplo` triangle of `c` against `want` and that the other strict triangle
/// still holds its NaN (neither read into the result nor written).
fn check_triangle(c: &Stored, want: &DMatrix<f64>, upper: bool, scale: f64, what: &str) {
    let n = c.rows;
    for j in 0..n {
        for i in 0..n {
            let inside = if upper { i <= j } else { i >= j };
            if inside {
                let err = (c.get(i, j) - want[(i, j)]).abs();
                assert!(err <= 1e-12 * scale, "{what}: ({i},{j}) error {err:e}");
            } else {
                assert!(
                    c.get(i, j).is_nan(),
                    "{what}: wrote ({i},{j}) outside the triangle"
                );
            }
        }
    }
    assert!(c.padding_untouched(), "{what}: wrote the padding");
}

#[test]
fn syrk_updates_only_its_triangle() {
    let mut rng = rng(5);
    for case in 0..96 {
        let uplo = [b'U', b'L'][case % 2];
        let t = [b'N', b'T', b'C'][(case / 2) % 3];
        let (n, k) = (rng.random_range(1..=12), rng.random_range(1..=12));
        let a = if t == b'N' {
            Stored::random(&mut rng, n, k)
        } else {
            Stored::random(&mut rng, k, n)
        };
        let sym = symmetric(&mut rng, n);
        let mut c = Stored::from_matrix(&mut rng, &sym);
        let c0 = c.matrix();
        c.poison_strict(uplo == b'L');
        let alpha = rng.random_range(-2.0..2.0);
        let beta = if case % 5 == 0 {
            0.0
        } else {
            rng.random_range(-2.0..2.0)
        };
        if beta == 0.0 {
            c.poison_all();
        }
        dsyrk(uplo, t, n, k, alpha, &a, beta, &mut c);
        let oa = op(&a.matrix(), if t == b'N' { b'N' } else { b'T' });
        let c0 = if beta == 0.0 {
            DMatrix::zeros(n, n)
        } else {
            c0
        };
        let want = &oa * oa.transpose() * alpha + &c0 * beta;
        let scale =
            (oa.abs() * oa.abs().transpose()).max() * alpha.abs() + max_abs(&c0) * beta.abs();
        check_triangle(
            &c,
            &want,
            uplo == b'U',
            scale,
            &format!("syrk {} {} n={n} k={k}", uplo as char, t as char),
        );
    }
}

#[test]
fn syr2k_updates_only_its_triangle() {
    let mut rng = rng(6);
    for case in 0..96 {
        let uplo = [b'U', b'L'][case % 2];
        let t = [b'N', b'T', b'C'][(case / 2) % 3];
        let (n, k) = (rng.random_range(1..=12), rng.random_range(1..=12));
        let (a, b) = if t == b'N' {
            (
                Stored::random(&mut rng, n, k),
                Stored::random(&mut rng, n, k),
            )
        } else {
            (
                Stored::random(&mut rng, k, n),
                Stored::random(&mut rng, k, n),
            )
        };
        let sym = symmetric(&mut rng, n);
        let mut c = Stored::from_matrix(&mut rng, &sym);
        let c0 = c.matrix();
        c.poison_strict(uplo == b'L');
        let alpha = rng.random_range(-2.0..2.0);
        let beta = if case % 5 == 0 {
            0.0
        } else {
            rng.random_range(-2.0..2.0)
        };
        if beta == 0.0 {
            c.poison_all();
        }
        dsyr2k(uplo, t, n, k, alpha, &a, &b, beta, &mut c);
        let tt = if t == b'N' { b'N' } else { b'T' };
        let (oa, ob) = (op(&a.matrix(), tt), op(&b.matrix(), tt));
        let c0 = if beta == 0.0 {
            DMatrix::zeros(n, n)
        } else {
            c0
        };
        let want = (&oa * ob.transpose() + &ob * oa.transpose()) * alpha + &c0 * beta;
        let scale = 2.0
            * (oa.abs() * ob.abs().transpose())
                .max()
                .max((ob.abs() * oa.abs().transpose()).max())
            * alpha.abs()
            + max_abs(&c0) * beta.abs();
        check_triangle(
            &c,
            &want,
            uplo == b'U',
            scale,
            &format!("syr2k {} {} n={n} k={k}", uplo as char, t as char),
        );
    }
}

/// Single precision: the `s` symbols against the `d` ones on the same data, to f32
/// accuracy (the `s` path is the same generic code, instantiated for f32).
#[test]
fn single_precision_blas_agrees_with_double() {
    let mut rng = rng(7);
    let (m, n, k) = (7, 5, 6);
    let a = Stored::random(&mut rng, m, k);
    let b = Stored::random(&mut rng, k, n);
    let mut c = Stored::random(&mut rng, m, n);
    let c32 = |s: &Stored| s.data.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let (a32, b32) = (c32(&a), c32(&b));
    let mut cc = c32(&c);
    let (mi, ni, ki) = (m as i32, n as i32, k as i32);
    // SAFETY: the arrays have the shapes and leading dimensions passed.
    unsafe {
        rled_blas::sgemm_(
            &(b'N' as _),
            &(b'N' as _),
            &mi,
            &ni,
            &ki,
            &1.5f32,
            a32.as_ptr(),
            &a.ld(),
            b32.as_ptr(),
            &b.ld(),
            &0.5f32,
            cc.as_mut_ptr(),
            &c.ld(),
        );
    }
    dgemm(b'N', b'N', m, n, k, 1.5, &a, &b, 0.5, &mut c);
    for j in 0..n {
        for i in 0..m {
            let (x, y) = (cc[i + j * c.ld] as f64, c.get(i, j));
            assert!(
                (x - y).abs() <= 1e-5 * (1.0 + y.abs()),
                "sgemm ({i},{j}): {x} vs {y}"
            );
        }
    }
    // ssyrk, ssymv, sgemv, ssyr2k through the same comparison.
    let sym = symmetric(&mut rng, 6);
    let s = Stored::from_matrix(&mut rng, &sym);
    let s32 = c32(&s);
    let x = Strided::random(&mut rng, 6, 1);
    let x32: Vec<f32> = x.data.iter().map(|&v| v as f32).collect();
    let mut y = Strided::random(&mut rng, 6, 1);
    let mut y32: Vec<f32> = y.data.iter().map(|&v| v as f32).collect();
    let mut y2 = y.clone();
    let mut y2_32 = y32.clone();
    let six = 6;
    // SAFETY: as above.
    unsafe {
        rled_blas::ssymv_(
            &(b'U' as _),
            &six,
            &2.0f32,
            s32.as_ptr(),
            &s.ld(),
            x32.as_ptr(),
            &1,
            &0.25f32,
            y32.as_mut_ptr(),
            &1,
        );
        rled_blas::sgemv_(
            &(b'T' as _),
            &six,
            &six,
            &2.0f32,
            s32.as_ptr(),
            &s.ld(),
            x32.as_ptr(),
            &1,
            &0.25f32,
            y2_32.as_mut_ptr(),
            &1,
        );
    }
    dsymv(b'U', &s, 2.0, &x, 0.25, &mut y);
    dgemv(b'T', &s, 2.0, &x, 0.25, &mut y2);
    for i in 0..6 {
        assert!(
            (y32[i] as f64 - y.get(i)).abs() <= 1e-5 * (1.0 + y.get(i).abs()),
            "ssymv"
        );
        assert!(
            (y2_32[i] as f64 - y2.get(i)).abs() <= 1e-5 * (1.0 + y2.get(i).abs()),
            "sgemv"
        );
    }
    let sym = symmetric(&mut rng, 6);
    let mut c = Stored::from_matrix(&mut rng, &sym);
    let mut cc = c32(&c);
    let mut c2 = c.clone();
    let mut cc2 = cc.clone();
    // SAFETY: as above.
    unsafe {
        rled_blas::ssyrk_(
            &(b'L' as _),
            &(b'N' as _),
            &six,
            &six,
            &1.0f32,
            s32.as_ptr(),
            &s.ld(),
            &1.0f32,
            cc.as_mut_ptr(),
            &c.ld(),
        );
        rled_blas::ssyr2k_(
            &(b'U' as _),
            &(b'T' as _),
            &six,
            &six,
            &1.0f32,
            s32.as_ptr(),
            &s.ld(),
            s32.as_ptr(),
            &s.ld(),
            &1.0f32,
            cc2.as_mut_ptr(),
            &c2.ld(),
        );
    }
    dsyrk(b'L', b'N', 6, 6, 1.0, &s, 1.0, &mut c);
    dsyr2k(b'U', b'T', 6, 6, 1.0, &s, &s, 1.0, &mut c2);
    for j in 0..6 {
        for i in 0..6 {
            let (x, y) = (cc[i + j * c.ld] as f64, c.get(i, j));
            assert!(
                x.is_nan() == y.is_nan() && (x.is_nan() || (x - y).abs() <= 1e-5 * (1.0 + y.abs())),
                "ssyrk"
            );
            let (x, y) = (cc2[i + j * c2.ld] as f64, c2.get(i, j));
            assert!(
                x.is_nan() == y.is_nan() && (x.is_nan() || (x - y).abs() <= 1e-5 * (1.0 + y.abs())),
                "ssyr2k"
            );
        }
    }
}

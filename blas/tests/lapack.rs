//! LAPACK routines against decompositions computed another way (nalgebra's Cholesky, LU,
//! symmetric eigen and SVD, or the defining identity), on random matrices of sizes 1–12
//! with leading dimensions larger than the row count (padding NaN) and the triangle a
//! routine must not read set to NaN. Eigenvalues and singular values to 1e-12 relative
//! to the largest one, reconstructions and orthogonality to 1e-12. Workspace queries are
//! answered by the reference minimum sizes, and each call then runs with exactly that.

mod common;

use common::*;
use nalgebra::DMatrix;
use rand::RngExt;
use std::ffi::c_int;

fn triangle(s: &Stored, upper: bool) -> DMatrix<f64> {
    DMatrix::from_fn(s.rows, s.cols, |i, j| {
        if (upper && i <= j) || (!upper && i >= j) {
            s.get(i, j)
        } else {
            0.0
        }
    })
}

#[test]
fn potrf_factors_spd_matrices_in_either_triangle() {
    let mut rng = rng(11);
    for n in 1..=12 {
        for uplo in [b'U', b'L'] {
            let upper = uplo == b'U';
            let a = spd(&mut rng, n);
            let mut s = Stored::from_matrix(&mut rng, &a);
            s.poison_strict(!upper);
            assert_eq!(dpotrf(uplo, &mut s), 0, "n={n} {}", uplo as char);
            let r = triangle(&s, upper);
            let rebuilt = if upper {
                r.transpose() * &r
            } else {
                &r * r.transpose()
            };
            assert_close(
                &rebuilt,
                &a,
                1e-12,
                max_abs(&a),
                &format!("potrf rebuild n={n}"),
            );
            // The factor is unique (positive diagonal): nalgebra's L.
            let l = a.clone().cholesky().expect("spd").l();
            let want = if upper { l.transpose() } else { l };
            assert_close(
                &r,
                &want,
                1e-12,
                max_abs(&want),
                &format!("potrf factor n={n}"),
            );
            for j in 0..n {
                for i in 0..n {
                    if (upper && i > j) || (!upper && i < j) {
                        assert!(s.get(i, j).is_nan(), "potrf touched the other triangle");
                    }
                }
            }
            assert!(s.padding_untouched());
        }
    }
}

#[test]
fn potrf_reports_the_order_of_the_first_non_positive_minor() {
    let mut rng = rng(12);
    for n in 1..=12 {
        for k in 0..n {
            for uplo in [b'U', b'L'] {
                // The leading k × k block stays positive definite; flipping the sign of
                // a(k, k) makes the order-(k+1) Schur complement a(k,k) − aᵀA⁻¹a negative.
                let mut a = spd(&mut rng, n);
                a[(k, k)] = -a[(k, k)];
                let mut s = Stored::from_matrix(&mut rng, &a);
                assert_eq!(
                    dpotrf(uplo, &mut s),
                    k as i32 + 1,
                    "n={n} k={k} {}",
                    uplo as char
                );
            }
        }
    }
}

#[test]
fn potrs_solves_with_the_factor() {
    let mut rng = rng(13);
    for n in 1..=12 {
        for uplo in [b'U', b'L'] {
            let a = spd(&mut rng, n);
            let mut s = Stored::from_matrix(&mut rng, &a);
            s.poison_strict(uplo == b'L');
            assert_eq!(dpotrf(uplo, &mut s), 0);
            let nrhs = rng.random_range(1..=4);
            let mut b = Stored::random(&mut rng, n, nrhs);
            let b0 = b.matrix();
            assert_eq!(dpotrs(uplo, &s, &mut b), 0);
            let want = a.clone().cholesky().expect("spd").solve(&b0);
            assert_close(
                &b.matrix(),
                &want,
                1e-12,
                max_abs(&want),
                &format!("potrs n={n}"),
            );
            assert!(b.padding_untouched());
        }
    }
}

/// `A` with its rows permuted at random, so that partial pivoting has to swap.
fn pivoting_matrix(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> DMatrix<f64> {
    let base = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0))
        + DMatrix::identity(n, n) * n as f64;
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    DMatrix::from_fn(n, n, |i, j| base[(order[i], j)])
}

#[test]
fn gesv_solves_and_returns_lapack_interchanges() {
    let mut rng = rng(14);
    for n in 1..=12 {
        let a = pivoting_matrix(&mut rng, n);
        let mut s = Stored::from_matrix(&mut rng, &a);
        let nrhs = rng.random_range(1..=4);
        let mut b = Stored::random(&mut rng, n, nrhs);
        let b0 = b.matrix();
        let mut ipiv = vec![0; n];
        assert_eq!(dgesv(&mut s, &mut ipiv, &mut b), 0);
        let want = a.clone().lu().solve(&b0).expect("regular");
        assert_close(
            &b.matrix(),
            &want,
            1e-12,
            max_abs(&want),
            &format!("gesv n={n}"),
        );
        // ipiv: row i swapped with row ipiv[i] (1-based, ≥ i), applied in order to A,
        // gives the L U stored in place.
        let mut pa = a.clone();
        for (i, &p) in ipiv.iter().enumerate() {
            assert!(p as usize > i && p as usize <= n, "ipiv[{i}] = {p}");
            pa.swap_rows(i, p as usize - 1);
        }
        let lu = s.matrix();
        let l = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                1.0
            } else if i > j {
                lu[(i, j)]
            } else {
                0.0
            }
        });
        let u = triangle(&s, true);
        assert_close(
            &(&l * &u),
            &pa,
            1e-12,
            max_abs(&a),
            &format!("gesv P A = L U n={n}"),
        );
        assert!(
            l.iter().all(|x| x.abs() <= 1.0),
            "partial pivoting keeps |L| ≤ 1"
        );
        assert!(s.padding_untouched() && b.padding_untouched());
    }
}

#[test]
fn gesv_reports_an_exactly_zero_pivot_and_leaves_b() {
    let mut rng = rng(15);
    for n in 1..=12 {
        // A zero row stays exactly zero under elimination (its multipliers are 0), and is
        // never chosen as a pivot while another candidate is nonzero, so the zero pivot is
        // the last one: info = n.
        let mut a = pivoting_matrix(&mut rng, n);
        let r0 = rng.random_range(0..n);
        for c in 0..n {
            a[(r0, c)] = 0.0;
        }
        let mut s = Stored::from_matrix(&mut rng, &a);
        let mut b = Stored::random(&mut rng, n, 2);
        let b0 = b.data.clone();
        let mut ipiv = vec![0; n];
        assert_eq!(
            dgesv(&mut s, &mut ipiv, &mut b),
            n as i32,
            "zero row {r0} n={n}"
        );
        assert!(
            b.data
                .iter()
                .zip(&b0)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "B changed"
        );

        // A zero column k: every candidate pivot of step k is exactly zero: info = k + 1.
        let mut a = pivoting_matrix(&mut rng, n);
        let k = rng.random_range(0..n);
        for r in 0..n {
            a[(r, k)] = 0.0;
        }
        let mut s = Stored::from_matrix(&mut rng, &a);
        let mut b = Stored::random(&mut rng, n, 1);
        assert_eq!(
            dgesv(&mut s, &mut ipiv, &mut b),
            k as i32 + 1,
            "zero column {k} n={n}"
        );
    }
}

fn sorted_eigenvalues(a: &DMatrix<f64>) -> Vec<f64> {
    let mut e: Vec<f64> = a
        .clone()
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .copied()
        .collect();
    e.sort_by(f64::total_cmp);
    e
}

#[test]
fn syevr_all_eigenpairs_in_either_triangle() {
    let mut rng = rng(16);
    for n in 1..=12 {
        for uplo in [b'U', b'L'] {
            for jobz in [b'V', b'N'] {
                let a = symmetric(&mut rng, n);
                let mut s = Stored::from_matrix(&mut rng, &a);
                s.poison_strict(uplo == b'L');
                let (e, lwork, liwork) = dsyevr(&mut rng, jobz, b'A', uplo, &mut s, 0.0, 0.0, 0, 0);
                assert_eq!(e.info, 0);
                assert_eq!(e.m, n as i32);
                assert!(lwork >= (26 * n).max(1) as i32 && liwork >= (10 * n).max(1) as i32);
                let want = sorted_eigenvalues(&a);
                let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for (x, y) in e.w.iter().zip(&want) {
                    assert!((x - y).abs() <= 1e-12 * scale, "n={n}: λ {x} vs {y}");
                }
                if jobz == b'V' {
                    let z = e.z.matrix();
                    let lam = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(e.w.clone()));
                    assert_close(
                        &(&a * &z),
                        &(&z * &lam),
                        1e-12,
                        scale,
                        &format!("A Z = Z Λ n={n}"),
                    );
                    assert_close(
                        &(z.transpose() * &z),
                        &DMatrix::identity(n, n),
                        1e-12,
                        1.0,
                        "ZᵀZ = I",
                    );
                    for c in 0..n {
                        let (f, l) = (e.isuppz[2 * c], e.isuppz[2 * c + 1]);
                        assert!(1 <= f && f <= l && l <= n as i32, "isuppz");
                        assert!(z[(f as usize - 1, c)] != 0.0 && z[(l as usize - 1, c)] != 0.0);
                    }
                    assert!(e.z.padding_untouched());
                }
            }
        }
    }
}

#[test]
fn syevr_index_and_value_ranges() {
    let mut rng = rng(17);
    for n in 1..=12 {
        let a = symmetric(&mut rng, n);
        let want = sorted_eigenvalues(&a);
        let il = rng.random_range(1..=n);
        let iu = rng.random_range(il..=n);
        let mut s = Stored::from_matrix(&mut rng, &a);
        let (e, _, _) = dsyevr(
            &mut rng, b'V', b'I', b'U', &mut s, 0.0, 0.0, il as i32, iu as i32,
        );
        assert_eq!((e.info, e.m), (0, (iu - il + 1) as i32));
        for (k, x) in e.w[..e.m as usize].iter().enumerate() {
            assert!(
                (x - want[il - 1 + k]).abs()
                    <= 1e-12 * want.iter().fold(0.0f64, |m, x| m.max(x.abs()))
            );
        }
        // (vl, vu] between eigenvalues: the ones with indices lo..hi.
        let lo = rng.random_range(0..n);
        let hi = rng.random_range(lo + 1..=n);
        let vl = if lo == 0 {
            want[0] - 1.0
        } else {
            0.5 * (want[lo - 1] + want[lo])
        };
        let vu = if hi == n {
            want[n - 1] + 1.0
        } else {
            0.5 * (want[hi - 1] + want[hi])
        };
        let mut s = Stored::from_matrix(&mut rng, &a);
        let (e, _, _) = dsyevr(&mut rng, b'V', b'V', b'L', &mut s, vl, vu, 0, 0);
        assert_eq!((e.info, e.m), (0, (hi - lo) as i32), "n={n} ({vl}, {vu}]");
        let z = e.z.matrix().columns(0, hi - lo).into_owned();
        let lam = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&e.w[..hi - lo]));
        assert_close(
            &(&a * &z),
            &(&z * lam),
            1e-12,
            want.iter().fold(0.0f64, |m, x| m.max(x.abs())),
            "A Z = Z Λ",
        );
    }
}

#[test]
fn syevr_rejects_a_short_workspace_and_a_bad_letter() {
    let n: c_int = 4;
    let mut a = vec![1.0f64; 16];
    let (mut m, mut info) = (0, 0);
    let mut w = vec![0.0; 4];
    let mut z = vec![0.0; 16];
    let mut isuppz = vec![0; 8];
    let mut work = vec![0.0; 103];
    let mut iwork = vec![0; 40];
    let call = |uplo: u8,
                lwork: c_int,
                m: &mut i32,
                info: &mut i32,
                a: &mut [f64],
                w: &mut [f64],
                z: &mut [f64],
                isuppz: &mut [i32],
                work: &mut [f64],
                iwork: &mut [i32]| {
        // SAFETY: arrays of the sizes passed (lwork ≤ 103, liwork = 40).
        unsafe {
            rled_blas::dsyevr_(
                &(b'V' as _),
                &(b'A' as _),
                &(uplo as _),
                &n,
                a.as_mut_ptr(),
                &n,
                &0.0,
                &0.0,
                &0,
                &0,
                &-1.0,
                m,
                w.as_mut_ptr(),
                z.as_mut_ptr(),
                &n,
                isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &40,
                info,
            )
        }
    };
    // The reference minimum is 26 n = 104.
    call(
        b'U',
        103,
        &mut m,
        &mut info,
        &mut a,
        &mut w,
        &mut z,
        &mut isuppz,
        &mut work,
        &mut iwork,
    );
    assert_eq!(info, -18);
    call(
        b'X',
        103,
        &mut m,
        &mut info,
        &mut a,
        &mut w,
        &mut z,
        &mut isuppz,
        &mut work,
        &mut iwork,
    );
    assert_eq!(info, -3);
}

/// Reference minimum `lwork` (LAPACK 3.12 documentation of dgesvd / dgesdd).
fn min_lwork(dd: bool, job: u8, m: usize, n: usize) -> usize {
    let (mn, mx) = (m.min(n), m.max(n));
    if !dd {
        return (3 * mn + mx).max(5 * mn).max(1);
    }
    match job {
        b'N' => 3 * mn + mx.max(7 * mn),
        b'O' => 3 * mn + mx.max(5 * mn * mn + 4 * mn),
        b'S' => 4 * mn * mn + 7 * mn,
        _ => 4 * mn * mn + 6 * mn + mx,
    }
}

fn sorted_singular_values(a: &DMatrix<f64>) -> Vec<f64> {
    let mut s: Vec<f64> = a
        .clone()
        .svd(false, false)
        .singular_values
        .iter()
        .copied()
        .collect();
    s.sort_by(|x, y| y.total_cmp(x));
    s
}

/// Checks an SVD: singular values against nalgebra, orthonormal factors, and
/// `A = U diag(s) VT` over the leading `min(m, n)` vectors.
fn check_svd(
    a: &DMatrix<f64>,
    s: &[f64],
    u: Option<DMatrix<f64>>,
    vt: Option<DMatrix<f64>>,
    what: &str,
) {
    let (m, n) = a.shape();
    let k = m.min(n);
    let want = sorted_singular_values(a);
    let smax = want[0];
    for (x, y) in s.iter().zip(&want) {
        assert!((x - y).abs() <= 1e-12 * smax, "{what}: σ {x} vs {y}");
    }
    if let Some(u) = &u {
        assert_close(
            &(u.transpose() * u),
            &DMatrix::identity(u.ncols(), u.ncols()),
            1e-12,
            1.0,
            &format!("{what}: UᵀU"),
        );
    }
    if let Some(vt) = &vt {
        assert_close(
            &(vt * vt.transpose()),
            &DMatrix::identity(vt.nrows(), vt.nrows()),
            1e-12,
            1.0,
            &format!("{what}: VVᵀ"),
        );
    }
    if let (Some(u), Some(vt)) = (u, vt) {
        let sig = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&s[..k]));
        let rebuilt = u.columns(0, k) * sig * vt.rows(0, k);
        assert_close(&rebuilt, a, 1e-12, smax, &format!("{what}: U Σ Vᵀ"));
    }
}

#[test]
fn gesvd_every_job_pair() {
    let mut rng = rng(18);
    let jobs = [
        (b'S', b'S'),
        (b'A', b'A'),
        (b'N', b'N'),
        (b'O', b'S'),
        (b'A', b'O'),
        (b'S', b'N'),
    ];
    for case in 0..72 {
        let (ju, jv) = jobs[case % jobs.len()];
        let (m, n) = (rng.random_range(1..=12), rng.random_range(1..=12));
        let mut s = Stored::random(&mut rng, m, n);
        let a = s.matrix();
        let out = dsvd(&mut rng, false, ju, jv, &mut s);
        let what = format!("gesvd {}{} {m}x{n}", ju as char, jv as char);
        assert_eq!(out.info, 0, "{what}");
        assert!(
            out.lwork as usize >= min_lwork(false, ju, m, n),
            "{what}: lwork {}",
            out.lwork
        );
        let k = m.min(n);
        let u = match ju {
            b'N' => None,
            b'O' => Some(s.matrix().columns(0, k).into_owned()),
            _ => Some(out.u.matrix()),
        };
        let vt = match jv {
            b'N' => None,
            b'O' => Some(s.matrix().rows(0, k).into_owned()),
            _ => Some(out.vt.matrix()),
        };
        check_svd(&a, &out.s, u, vt, &what);
    }
}

#[test]
fn gesdd_every_job() {
    let mut rng = rng(19);
    for case in 0..72 {
        let jobz = [b'S', b'A', b'N', b'O'][case % 4];
        let (m, n) = (rng.random_range(1..=12), rng.random_range(1..=12));
        let mut s = Stored::random(&mut rng, m, n);
        let a = s.matrix();
        // For 'O' the factor not written into A is square: k × k.
        let out = dsvd(&mut rng, true, jobz, jobz, &mut s);
        let what = format!("gesdd {} {m}x{n}", jobz as char);
        assert_eq!(out.info, 0, "{what}");
        assert!(
            out.lwork as usize >= min_lwork(true, jobz, m, n),
            "{what}: lwork {}",
            out.lwork
        );
        let k = m.min(n);
        let (u, vt) = match jobz {
            b'N' => (None, None),
            b'O' if m >= n => (
                Some(s.matrix().columns(0, k).into_owned()),
                Some(out.vt.matrix()),
            ),
            b'O' => (
                Some(out.u.matrix()),
                Some(s.matrix().rows(0, k).into_owned()),
            ),
            _ => (Some(out.u.matrix()), Some(out.vt.matrix())),
        };
        check_svd(&a, &out.s, u, vt, &what);
    }
}

/// Single precision: the `s` LAPACK symbols against the `d` ones on the same data.
#[test]
fn single_precision_lapack_agrees_with_double() {
    let mut rng = rng(20);
    let n = 7usize;
    let ni = n as c_int;
    let a = spd(&mut rng, n);
    let a32: Vec<f32> = a.iter().map(|&x| x as f32).collect();
    let close = |x: f32, y: f64, what: &str| {
        assert!(
            (x as f64 - y).abs() <= 1e-4 * (1.0 + y.abs()),
            "{what}: {x} vs {y}"
        )
    };

    // spotrf + spotrs.
    let mut f = a32.clone();
    let mut b: Vec<f32> = (0..n).map(|i| i as f32 - 3.0).collect();
    let mut info = 0;
    // SAFETY: n × n arrays with ld = n, b of length n.
    unsafe {
        rled_blas::spotrf_(&(b'L' as _), &ni, f.as_mut_ptr(), &ni, &mut info);
        assert_eq!(info, 0);
        rled_blas::spotrs_(
            &(b'L' as _),
            &ni,
            &1,
            f.as_ptr(),
            &ni,
            b.as_mut_ptr(),
            &ni,
            &mut info,
        );
    }
    assert_eq!(info, 0);
    let x = a
        .clone()
        .cholesky()
        .unwrap()
        .solve(&nalgebra::DVector::from_fn(n, |i, _| i as f64 - 3.0));
    for i in 0..n {
        close(b[i], x[i], "spotrs");
    }

    // sgesv.
    let mut lu = a32.clone();
    let mut b: Vec<f32> = (0..n).map(|i| i as f32 - 3.0).collect();
    let mut ipiv = vec![0; n];
    // SAFETY: as above.
    unsafe {
        rled_blas::sgesv_(
            &ni,
            &1,
            lu.as_mut_ptr(),
            &ni,
            ipiv.as_mut_ptr(),
            b.as_mut_ptr(),
            &ni,
            &mut info,
        )
    };
    assert_eq!(info, 0);
    for i in 0..n {
        close(b[i], x[i], "sgesv");
    }

    // ssyevr.
    let mut e = a32.clone();
    let (mut w, mut z, mut isuppz) = (vec![0f32; n], vec![0f32; n * n], vec![0; 2 * n]);
    let (mut work, mut iwork) = (vec![0f32; 26 * n], vec![0; 10 * n]);
    let mut m = 0;
    let (lw, liw) = ((26 * n) as c_int, (10 * n) as c_int);
    // SAFETY: as above, with the reference workspace sizes.
    unsafe {
        rled_blas::ssyevr_(
            &(b'N' as _),
            &(b'A' as _),
            &(b'U' as _),
            &ni,
            e.as_mut_ptr(),
            &ni,
            &0.0,
            &0.0,
            &0,
            &0,
            &-1.0,
            &mut m,
            w.as_mut_ptr(),
            z.as_mut_ptr(),
            &ni,
            isuppz.as_mut_ptr(),
            work.as_mut_ptr(),
            &lw,
            iwork.as_mut_ptr(),
            &liw,
            &mut info,
        )
    };
    assert_eq!((info, m), (0, ni));
    for (x, y) in w.iter().zip(sorted_eigenvalues(&a)) {
        close(*x, y, "ssyevr");
    }

    // sgesvd / sgesdd, values only.
    for dd in [false, true] {
        let mut g = a32.clone();
        let mut s = vec![0f32; n];
        let mut u = [0f32; 1];
        let mut vt = [0f32; 1];
        let mut work = vec![0f32; 8 * n * n + 8 * n];
        let lw = work.len() as c_int;
        let mut iwork = vec![0; 8 * n];
        // SAFETY: as above; U and VT are not referenced for job 'N' (ld = 1).
        unsafe {
            if dd {
                rled_blas::sgesdd_(
                    &(b'N' as _),
                    &ni,
                    &ni,
                    g.as_mut_ptr(),
                    &ni,
                    s.as_mut_ptr(),
                    u.as_mut_ptr(),
                    &1,
                    vt.as_mut_ptr(),
                    &1,
                    work.as_mut_ptr(),
                    &lw,
                    iwork.as_mut_ptr(),
                    &mut info,
                )
            } else {
                rled_blas::sgesvd_(
                    &(b'N' as _),
                    &(b'N' as _),
                    &ni,
                    &ni,
                    g.as_mut_ptr(),
                    &ni,
                    s.as_mut_ptr(),
                    u.as_mut_ptr(),
                    &1,
                    vt.as_mut_ptr(),
                    &1,
                    work.as_mut_ptr(),
                    &lw,
                    &mut info,
                )
            }
        };
        assert_eq!(info, 0);
        for (x, y) in s.iter().zip(sorted_singular_values(&a)) {
            close(*x, y, "sgesvd/sgesdd");
        }
    }
}

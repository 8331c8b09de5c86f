//! LAPACK: `?potrf`, `?potrs`, `?gesv`, `?syevr`, `?gesvd`, `?gesdd`, with the reference
//! argument checks (`info = −i` for the i-th argument, nothing else touched), `lwork = −1`
//! workspace queries (the reference minimum sizes are returned in `work[0]` / `iwork[0]`;
//! faer allocates its own scratch, so any size at least that minimum is sufficient) and
//! the reference `info > 0` codes. Inputs that LAPACK documents as destroyed are left
//! unchanged here, which no caller can observe as a difference.

use crate::raw::{mat, mat_mut, out, slice_mut, vector_mut};
use crate::{Scalar, upper_flag};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::linalg::lu::partial_pivoting::factor::{lu_in_place, lu_in_place_scratch};
use faer::linalg::svd::{ComputeSvdVectors, svd, svd_scratch};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_unit_lower_triangular_in_place,
    solve_upper_triangular_in_place,
};
use faer::{Mat, MatMut, MatRef, Par};

fn at_least_one(n: i32) -> i32 {
    n.max(1)
}

/// Cholesky factorisation: `A = U'U` (`uplo = 'U'`) or `A = LL'` (`'L'`) in the `uplo`
/// triangle; `info = k > 0` when the leading minor of order `k` is not positive definite.
///
/// # Safety
/// LAPACK `?potrf` contract (see [`crate::raw`]).
pub(crate) unsafe fn potrf<T: Scalar>(uplo: u8, n: i32, a: *mut T, lda: i32, info: *mut i32) {
    // SAFETY: an output scalar.
    let info = unsafe { out(info) };
    let up = upper_flag(uplo);
    *info = if up.is_none() {
        -1
    } else if n < 0 {
        -2
    } else if lda < at_least_one(n) {
        -4
    } else {
        0
    };
    if *info != 0 || n == 0 {
        return;
    }
    let n = n as usize;
    // SAFETY: shape and leading dimension checked above.
    let a = unsafe { mat_mut(a, n, n, lda as usize) };
    // faer factors the lower triangle; the upper one of A is the lower one of Aᵀ, and
    // A = UᵀU is Aᵀ = LLᵀ with L = Uᵀ stored in place.
    let a = if up == Some(true) {
        a.transpose_mut()
    } else {
        a
    };
    let mut buf = MemBuffer::new(cholesky_in_place_scratch::<T>(
        n,
        Par::Seq,
        Default::default(),
    ));
    *info = match cholesky_in_place(
        a,
        Default::default(),
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    ) {
        Ok(_) => 0,
        Err(LltError::NonPositivePivot { index }) => index as i32 + 1,
    };
}

/// Solves `A X = B` with the factor from [`potrf`].
///
/// # Safety
/// LAPACK `?potrs` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn potrs<T: Scalar>(
    uplo: u8,
    n: i32,
    nrhs: i32,
    a: *const T,
    lda: i32,
    b: *mut T,
    ldb: i32,
    info: *mut i32,
) {
    // SAFETY: an output scalar.
    let info = unsafe { out(info) };
    let up = upper_flag(uplo);
    *info = if up.is_none() {
        -1
    } else if n < 0 {
        -2
    } else if nrhs < 0 {
        -3
    } else if lda < at_least_one(n) {
        -5
    } else if ldb < at_least_one(n) {
        -7
    } else {
        0
    };
    if *info != 0 || n == 0 || nrhs == 0 {
        return;
    }
    let (n, nrhs) = (n as usize, nrhs as usize);
    // SAFETY: shapes and leading dimensions checked above.
    let (a, mut b) = unsafe {
        (
            mat(a, n, n, lda as usize),
            mat_mut(b, n, nrhs, ldb as usize),
        )
    };
    // L with A = LLᵀ (for 'U', L = Uᵀ).
    let l = if up == Some(true) { a.transpose() } else { a };
    solve_lower_triangular_in_place(l, b.as_mut(), Par::Seq);
    solve_upper_triangular_in_place(l.transpose(), b, Par::Seq);
}

/// `A X = B` by LU with partial pivoting: `A` is overwritten by `L` (unit, strictly below
/// the diagonal) and `U`, `ipiv` holds the row interchanges (1-based, row `i` swapped with
/// row `ipiv[i]`, in order), `B` by `X`. `info = i > 0` when `U(i, i)` is exactly zero:
/// the factorisation is complete but `X` is not computed.
///
/// # Safety
/// LAPACK `?gesv` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn gesv<T: Scalar>(
    n: i32,
    nrhs: i32,
    a: *mut T,
    lda: i32,
    ipiv: *mut i32,
    b: *mut T,
    ldb: i32,
    info: *mut i32,
) {
    // SAFETY: an output scalar.
    let info = unsafe { out(info) };
    *info = if n < 0 {
        -1
    } else if nrhs < 0 {
        -2
    } else if lda < at_least_one(n) {
        -4
    } else if ldb < at_least_one(n) {
        -7
    } else {
        0
    };
    if *info != 0 || n == 0 {
        return;
    }
    let (n, nrhs) = (n as usize, nrhs as usize);
    // SAFETY: shapes and leading dimensions checked above; ipiv has n entries.
    let (mut a, ipiv) = unsafe { (mat_mut(a, n, n, lda as usize), slice_mut(ipiv, n)) };
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    let mut buf = MemBuffer::new(lu_in_place_scratch::<usize, T>(
        n,
        n,
        Par::Seq,
        Default::default(),
    ));
    lu_in_place(
        a.as_mut(),
        &mut fwd,
        &mut inv,
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    );
    // faer returns the permutation (row i of PA is row fwd[i] of A); LAPACK the sequence
    // of interchanges that produces it.
    let mut at: Vec<usize> = (0..n).collect(); // at[p]: the original row now at position p
    let mut pos: Vec<usize> = (0..n).collect(); // pos[r]: where original row r is now
    for i in 0..n {
        let j = pos[fwd[i]];
        ipiv[i] = j as i32 + 1;
        let (ri, rj) = (at[i], at[j]);
        at.swap(i, j);
        pos[ri] = j;
        pos[rj] = i;
    }
    if let Some(i) = (0..n).find(|&i| a[(i, i)] == T::zero()) {
        *info = i as i32 + 1;
        return;
    }
    if nrhs == 0 {
        return;
    }
    // SAFETY: shape and leading dimension checked above.
    let mut b = unsafe { mat_mut(b, n, nrhs, ldb as usize) };
    for i in 0..n {
        let j = ipiv[i] as usize - 1;
        if j != i {
            for c in 0..nrhs {
                let t = b[(i, c)];
                b[(i, c)] = b[(j, c)];
                b[(j, c)] = t;
            }
        }
    }
    let lu = a.as_ref();
    solve_unit_lower_triangular_in_place(lu, b.as_mut(), Par::Seq);
    solve_upper_triangular_in_place(lu, b, Par::Seq);
}

/// Which eigenvalues `?syevr` returns.
enum Range<T> {
    All,
    /// `vl < λ ≤ vu`.
    Values(T, T),
    /// The `il`-th to `iu`-th smallest, 1-based.
    Indices(usize, usize),
}

/// Eigenvalues (ascending) and optionally orthonormal eigenvectors of a symmetric matrix
/// given by its `uplo` triangle; `range` 'A' (all), 'V' (`vl < λ ≤ vu`) or 'I' (`il..=iu`);
/// `m` receives their number, `isuppz` the 1-based first and last nonzero row of each
/// eigenvector. `abstol` is not needed (faer's QR / divide-and-conquer iteration converges
/// to full accuracy). Workspace: `lwork ≥ max(1, 26n)`, `liwork ≥ max(1, 10n)`.
///
/// # Safety
/// LAPACK `?syevr` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn syevr<T: Scalar>(
    jobz: u8,
    range: u8,
    uplo: u8,
    n: i32,
    a: *const T,
    lda: i32,
    vl: T,
    vu: T,
    il: i32,
    iu: i32,
    m: *mut i32,
    w: *mut T,
    z: *mut T,
    ldz: i32,
    isuppz: *mut i32,
    work: *mut T,
    lwork: i32,
    iwork: *mut i32,
    liwork: i32,
    info: *mut i32,
) {
    // SAFETY: output scalars.
    let (info, m) = unsafe { (out(info), out(m)) };
    let wantz = match jobz.to_ascii_uppercase() {
        b'V' => Some(true),
        b'N' => Some(false),
        _ => None,
    };
    let sel = match range.to_ascii_uppercase() {
        b'A' => Some(Range::All),
        b'V' => Some(Range::Values(vl, vu)),
        b'I' => Some(Range::Indices(il.max(1) as usize, iu.max(0) as usize)),
        _ => None,
    };
    let up = upper_flag(uplo);
    let lwmin = at_least_one(26 * n.max(0));
    let liwmin = at_least_one(10 * n.max(0));
    let lquery = lwork == -1 || liwork == -1;
    *info = if wantz.is_none() {
        -1
    } else if sel.is_none() {
        -2
    } else if up.is_none() {
        -3
    } else if n < 0 {
        -4
    } else if lda < at_least_one(n) {
        -6
    } else if matches!(sel, Some(Range::Values(..))) && n > 0 && vu <= vl {
        -8
    } else if matches!(sel, Some(Range::Indices(..))) && (il < 1 || il > at_least_one(n)) {
        -9
    } else if matches!(sel, Some(Range::Indices(..))) && (iu < n.min(il) || iu > n) {
        -10
    } else if ldz < 1 || (wantz == Some(true) && ldz < n) {
        -15
    } else {
        0
    };
    if *info == 0 {
        // SAFETY: `work` and `iwork` have at least one entry (max(1, lwork) by contract).
        let (work0, iwork0) = unsafe { (slice_mut(work, 1), slice_mut(iwork, 1)) };
        work0[0] = T::count(lwmin as usize);
        iwork0[0] = liwmin;
        if lwork < lwmin && !lquery {
            *info = -18;
        } else if liwork < liwmin && !lquery {
            *info = -20;
        }
    }
    if *info != 0 || lquery {
        return;
    }
    *m = 0;
    let (Some(wantz), Some(sel), Some(up)) = (wantz, sel, up) else {
        return;
    };
    let n = n as usize;
    if n == 0 {
        return;
    }
    // SAFETY: shape and leading dimension checked above.
    let a = unsafe { mat(a, n, n, lda as usize) };
    let low = if up { a.transpose() } else { a };
    let mut s = Mat::<T>::zeros(n, 1);
    let mut u = Mat::<T>::zeros(if wantz { n } else { 0 }, if wantz { n } else { 0 });
    let compute = if wantz {
        ComputeEigenvectors::Yes
    } else {
        ComputeEigenvectors::No
    };
    let mut buf = MemBuffer::new(self_adjoint_evd_scratch::<T>(
        n,
        compute,
        Par::Seq,
        Default::default(),
    ));
    let res = self_adjoint_evd(
        low,
        s.as_mut().col_mut(0).as_diagonal_mut(),
        if wantz { Some(u.as_mut()) } else { None },
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    );
    if res.is_err() {
        *info = 1;
        return;
    }
    let chosen: Vec<usize> = match sel {
        Range::All => (0..n).collect(),
        Range::Indices(il, iu) => (il - 1..iu).collect(),
        Range::Values(vl, vu) => (0..n)
            .filter(|&i| vl < s[(i, 0)] && s[(i, 0)] <= vu)
            .collect(),
    };
    let count = chosen.len();
    *m = count as i32;
    // SAFETY: w has n ≥ count entries.
    let w = unsafe { slice_mut(w, count) };
    for (dst, &i) in w.iter_mut().zip(&chosen) {
        *dst = s[(i, 0)];
    }
    if !wantz || count == 0 {
        return;
    }
    // SAFETY: z is n × count with ldz ≥ n (checked above), isuppz has 2·count entries.
    let (mut z, isuppz) = unsafe {
        (
            mat_mut(z, n, count, ldz as usize),
            slice_mut(isuppz, 2 * count),
        )
    };
    for (c, &i) in chosen.iter().enumerate() {
        let col = u.col(i);
        let nonzero = |r: &usize| col[*r] != T::zero();
        let first = (0..n).find(nonzero).unwrap_or(0);
        let last = (0..n).rev().find(nonzero).unwrap_or(0);
        isuppz[2 * c] = first as i32 + 1;
        isuppz[2 * c + 1] = last as i32 + 1;
        for r in 0..n {
            z[(r, c)] = col[r];
        }
    }
}

/// Where one factor of [`singular`] goes.
enum Factor<'a, T> {
    None,
    /// The `min(m, n)` leading vectors.
    Thin(MatMut<'a, T>),
    /// All of them.
    Full(MatMut<'a, T>),
}

impl<'a, T> Factor<'a, T> {
    fn kind(&self) -> ComputeSvdVectors {
        match self {
            Factor::None => ComputeSvdVectors::No,
            Factor::Thin(_) => ComputeSvdVectors::Thin,
            Factor::Full(_) => ComputeSvdVectors::Full,
        }
    }
    fn view(self) -> Option<MatMut<'a, T>> {
        match self {
            Factor::None => None,
            Factor::Thin(x) | Factor::Full(x) => Some(x),
        }
    }
}

/// `A = U diag(s) Vᵀ` into the caller's views; `v` is written as `V` (pass `VTᵀ`).
/// Returns LAPACK's `info`.
fn singular<T: Scalar>(
    a: MatRef<'_, T>,
    s: MatMut<'_, T>,
    u: Factor<'_, T>,
    v: Factor<'_, T>,
) -> i32 {
    let (m, n) = a.shape();
    let req = svd_scratch::<T>(m, n, u.kind(), v.kind(), Par::Seq, Default::default());
    let mut buf = MemBuffer::new(req);
    // faer 0.24 leaves part of a full factor of a strongly rectangular matrix unwritten
    // (the block beside the leading square one, on its QR path), assuming zeros there;
    // LAPACK callers pass uninitialised arrays.
    let (mut u, mut v) = (u.view(), v.view());
    for f in [u.as_mut(), v.as_mut()].into_iter().flatten() {
        f.fill(T::zero());
    }
    match svd(
        a,
        s.col_mut(0).as_diagonal_mut(),
        u,
        v,
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    ) {
        Ok(()) => 0,
        Err(_) => 1,
    }
}

/// A job letter of `?gesvd` / `?gesdd`.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Job {
    /// All `m` (or `n`) vectors.
    All,
    /// The leading `min(m, n)`.
    Some,
    /// The leading `min(m, n)`, into `A`.
    Overwrite,
    None,
}

fn job(c: u8) -> Option<Job> {
    match c.to_ascii_uppercase() {
        b'A' => Some(Job::All),
        b'S' => Some(Job::Some),
        b'O' => Some(Job::Overwrite),
        b'N' => Some(Job::None),
        _ => None,
    }
}

/// Runs the SVD for `?gesvd` / `?gesdd` once the arguments are checked: `ju` / `jv` say
/// where `U` and `VT` go (`Overwrite` = into `A`, at most one of them).
///
/// # Safety
/// The LAPACK contract for the checked sizes.
#[allow(clippy::too_many_arguments)]
unsafe fn svd_jobs<T: Scalar>(
    ju: Job,
    jv: Job,
    m: usize,
    n: usize,
    a: *mut T,
    lda: usize,
    s: *mut T,
    u: *mut T,
    ldu: usize,
    vt: *mut T,
    ldvt: usize,
) -> i32 {
    let k = m.min(n);
    // SAFETY: shapes and leading dimensions checked by the caller.
    let av = unsafe { mat(a, m, n, lda) };
    let s = unsafe { vector_mut(s, k, 1) };
    let mut tmp = Mat::<T>::zeros(0, 0);
    let uf = match ju {
        Job::None => Factor::None,
        // SAFETY: as above.
        Job::Some => Factor::Thin(unsafe { mat_mut(u, m, k, ldu) }),
        Job::All => Factor::Full(unsafe { mat_mut(u, m, m, ldu) }),
        Job::Overwrite => {
            tmp = Mat::zeros(m, k);
            Factor::Thin(tmp.as_mut())
        }
    };
    let mut tmpv = Mat::<T>::zeros(0, 0);
    let vf = match jv {
        Job::None => Factor::None,
        // SAFETY: as above; VT's transpose is V.
        Job::Some => Factor::Thin(unsafe { mat_mut(vt, k, n, ldvt) }.transpose_mut()),
        Job::All => Factor::Full(unsafe { mat_mut(vt, n, n, ldvt) }.transpose_mut()),
        Job::Overwrite => {
            tmpv = Mat::zeros(n, k);
            Factor::Thin(tmpv.as_mut())
        }
    };
    let info = singular(av, s, uf, vf);
    if info != 0 {
        return info;
    }
    // `av` is not used from here on.
    if ju == Job::Overwrite {
        // SAFETY: A is m × n ⊇ m × k.
        unsafe { mat_mut(a, m, k, lda) }.copy_from(&tmp);
    }
    if jv == Job::Overwrite {
        // SAFETY: A is m × n ⊇ k × n.
        unsafe { mat_mut(a, k, n, lda) }.copy_from(tmpv.transpose());
    }
    0
}

/// Reference minimum `lwork` of `?gesvd`.
fn gesvd_minwork(m: i32, n: i32) -> i32 {
    let (mn, mx) = (m.min(n), m.max(n));
    if mn == 0 {
        1
    } else {
        (3 * mn + mx).max(5 * mn)
    }
}

/// Reference minimum `lwork` of `?gesdd` (LAPACK ≥ 3.7).
fn gesdd_minwork(jobz: Job, m: i32, n: i32) -> i32 {
    let (mn, mx) = (m.min(n), m.max(n));
    if mn == 0 {
        return 1;
    }
    match jobz {
        Job::None => 3 * mn + mx.max(7 * mn),
        Job::Overwrite => 3 * mn + mx.max(5 * mn * mn + 4 * mn),
        Job::Some => 4 * mn * mn + 7 * mn,
        Job::All => 4 * mn * mn + 6 * mn + mx,
    }
}

/// SVD, QR-iteration driver: `jobu`/`jobvt` 'A' (all), 'S' (leading min(m, n)), 'O' (into
/// `A`), 'N'.
///
/// # Safety
/// LAPACK `?gesvd` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn gesvd<T: Scalar>(
    jobu: u8,
    jobvt: u8,
    m: i32,
    n: i32,
    a: *mut T,
    lda: i32,
    s: *mut T,
    u: *mut T,
    ldu: i32,
    vt: *mut T,
    ldvt: i32,
    work: *mut T,
    lwork: i32,
    info: *mut i32,
) {
    // SAFETY: an output scalar.
    let info = unsafe { out(info) };
    let (ju, jv) = (job(jobu), job(jobvt));
    let mn = m.min(n);
    let wantu = matches!(ju, Some(Job::All | Job::Some));
    *info = if ju.is_none() {
        -1
    } else if jv.is_none() || (ju == Some(Job::Overwrite) && jv == Some(Job::Overwrite)) {
        -2
    } else if m < 0 {
        -3
    } else if n < 0 {
        -4
    } else if lda < at_least_one(m) {
        -6
    } else if ldu < 1 || (wantu && ldu < m) {
        -9
    } else if ldvt < 1 || (jv == Some(Job::All) && ldvt < n) || (jv == Some(Job::Some) && ldvt < mn)
    {
        -11
    } else {
        0
    };
    let lquery = lwork == -1;
    if *info == 0 {
        let minwrk = gesvd_minwork(m, n);
        // SAFETY: `work` has at least one entry.
        let work0 = unsafe { slice_mut(work, 1) };
        work0[0] = T::count(minwrk as usize);
        if lwork < minwrk && !lquery {
            *info = -13;
        }
    }
    let (Some(ju), Some(jv)) = (ju, jv) else {
        return;
    };
    if *info != 0 || lquery || m == 0 || n == 0 {
        return;
    }
    // SAFETY: sizes checked above.
    *info = unsafe {
        svd_jobs(
            ju,
            jv,
            m as usize,
            n as usize,
            a,
            lda as usize,
            s,
            u,
            ldu as usize,
            vt,
            ldvt as usize,
        )
    };
}

/// SVD, divide-and-conquer driver: `jobz` 'A', 'S', 'O' (`U` into `A` when `m ≥ n`, else
/// `VT` into `A`), 'N'. `iwork` (8 min(m, n)) is not needed.
///
/// # Safety
/// LAPACK `?gesdd` contract (see [`crate::raw`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn gesdd<T: Scalar>(
    jobz: u8,
    m: i32,
    n: i32,
    a: *mut T,
    lda: i32,
    s: *mut T,
    u: *mut T,
    ldu: i32,
    vt: *mut T,
    ldvt: i32,
    work: *mut T,
    lwork: i32,
    info: *mut i32,
) {
    // SAFETY: an output scalar.
    let info = unsafe { out(info) };
    let jz = job(jobz);
    let mn = m.min(n);
    let (qa, qs, qo) = (
        jz == Some(Job::All),
        jz == Some(Job::Some),
        jz == Some(Job::Overwrite),
    );
    *info = if jz.is_none() {
        -1
    } else if m < 0 {
        -2
    } else if n < 0 {
        -3
    } else if lda < at_least_one(m) {
        -5
    } else if ldu < 1 || ((qa || qs || (qo && m < n)) && ldu < m) {
        -8
    } else if ldvt < 1 || ((qa || (qo && m >= n)) && ldvt < n) || (qs && ldvt < mn) {
        -10
    } else {
        0
    };
    let lquery = lwork == -1;
    let Some(jz) = jz else {
        return;
    };
    if *info == 0 {
        let minwrk = gesdd_minwork(jz, m, n);
        // SAFETY: `work` has at least one entry.
        let work0 = unsafe { slice_mut(work, 1) };
        work0[0] = T::count(minwrk as usize);
        if lwork < minwrk && !lquery {
            *info = -12;
        }
    }
    if *info != 0 || lquery || m == 0 || n == 0 {
        return;
    }
    let (ju, jv) = match jz {
        Job::Overwrite if m >= n => (Job::Overwrite, Job::All),
        Job::Overwrite => (Job::All, Job::Overwrite),
        j => (j, j),
    };
    // SAFETY: sizes checked above.
    *info = unsafe {
        svd_jobs(
            ju,
            jv,
            m as usize,
            n as usize,
            a,
            lda as usize,
            s,
            u,
            ldu as usize,
            vt,
            ldvt as usize,
        )
    };
}

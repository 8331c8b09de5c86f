//! The crate's only `unsafe`: the caller's raw pointers, sizes and strides become faer
//! views (or a scalar, or a slice). Everything after that is safe faer code.
//!
//! The safety contract is the BLAS/LAPACK one: a matrix argument with `rows × cols` and
//! leading dimension `ld ≥ max(1, rows)` points to `ld·(cols − 1) + rows` valid elements
//! (column-major), a vector with `len` and increment `inc ≠ 0` to `1 + (len − 1)·|inc|`
//! elements, every scalar argument to one value, and output arrays do not overlap inputs.
//! The routines check sizes before building a view; a view of zero elements never touches
//! its pointer (which may then be null or dangling).

use faer::{MatMut, MatRef};
use std::ptr::NonNull;

/// Reads a by-reference scalar argument.
///
/// # Safety
/// `p` is valid for one read.
pub(crate) unsafe fn read<T: Copy>(p: *const T) -> T {
    // SAFETY: the caller's contract.
    unsafe { p.read() }
}

/// An output scalar (`info`, `m`).
///
/// # Safety
/// `p` is valid for reads and writes and not aliased for `'a`.
pub(crate) unsafe fn out<'a, T>(p: *mut T) -> &'a mut T {
    // SAFETY: the caller's contract.
    unsafe { &mut *p }
}

fn nonnull<T>(p: *const T, len: usize) -> *const T {
    if len == 0 || p.is_null() {
        NonNull::dangling().as_ptr()
    } else {
        p
    }
}

/// A column-major `rows × cols` matrix with leading dimension `ld`.
///
/// # Safety
/// The module's contract, for `'a`, with no concurrent writes.
pub(crate) unsafe fn mat<'a, T>(p: *const T, rows: usize, cols: usize, ld: usize) -> MatRef<'a, T> {
    let p = nonnull(p, rows * cols);
    // SAFETY: the caller's contract; an empty view is never dereferenced.
    unsafe { MatRef::from_raw_parts(p, rows, cols, 1, ld as isize) }
}

/// Mutable [`mat`].
///
/// # Safety
/// The module's contract, for `'a`, with no other access to those elements.
pub(crate) unsafe fn mat_mut<'a, T>(
    p: *mut T,
    rows: usize,
    cols: usize,
    ld: usize,
) -> MatMut<'a, T> {
    let p = nonnull(p, rows * cols) as *mut T;
    // SAFETY: the caller's contract; an empty view is never dereferenced.
    unsafe { MatMut::from_raw_parts_mut(p, rows, cols, 1, ld as isize) }
}

/// A BLAS vector as a `len × 1` matrix: element `i` is at `p[i·inc]`, or at
/// `p[(len − 1 − i)·|inc|]` for a negative `inc` (the reference BLAS convention).
fn vec_start<T>(p: *const T, len: usize, inc: isize) -> *const T {
    let p = nonnull(p, len);
    if inc < 0 && len > 0 {
        p.wrapping_offset((len as isize - 1) * -inc)
    } else {
        p
    }
}

/// A BLAS vector (see [`vec_start`]).
///
/// # Safety
/// The module's contract, for `'a`, with no concurrent writes.
pub(crate) unsafe fn vector<'a, T>(p: *const T, len: usize, inc: isize) -> MatRef<'a, T> {
    let p = vec_start(p, len, inc);
    // SAFETY: the caller's contract; the start is inside the array for `len > 0`.
    unsafe { MatRef::from_raw_parts(p, len, 1, inc, 0) }
}

/// Mutable [`vector`].
///
/// # Safety
/// The module's contract, for `'a`, with no other access to those elements.
pub(crate) unsafe fn vector_mut<'a, T>(p: *mut T, len: usize, inc: isize) -> MatMut<'a, T> {
    let p = vec_start(p, len, inc) as *mut T;
    // SAFETY: the caller's contract; the start is inside the array for `len > 0`.
    unsafe { MatMut::from_raw_parts_mut(p, len, 1, inc, 0) }
}

/// A contiguous output array (`ipiv`, `isuppz`, the first entries of `work`/`iwork`).
///
/// # Safety
/// `p` is valid for `len` reads and writes, not aliased, for `'a`.
pub(crate) unsafe fn slice_mut<'a, T>(p: *mut T, len: usize) -> &'a mut [T] {
    let p = nonnull(p, len) as *mut T;
    // SAFETY: the caller's contract; an empty slice may use a dangling pointer.
    unsafe { std::slice::from_raw_parts_mut(p, len) }
}

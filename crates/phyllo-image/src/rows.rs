//! Row kernels shared by the filters: plain loops over slices that the compiler vectorises,
//! compiled for AVX2+FMA and SSE4.2 besides the baseline and dispatched at run time
//! (multiversion). The deliberately naive references in each filter's tests check them.

use multiversion::multiversion;

/// A commutative, associative pairwise operation with an identity (min or max).
pub(crate) trait Extremum<T>: Copy + Send + Sync {
    fn op(a: T, b: T) -> T;
    fn identity() -> T;
}

/// `dst[i] = op(dst[i], src[i])`.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn combine_into<T: Copy, O: Extremum<T>>(dst: &mut [T], src: &[T]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = O::op(*d, s);
    }
}

/// `dst[i] = op(a[i], b[i])`.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn combine_pair<T: Copy, O: Extremum<T>>(dst: &mut [T], a: &[T], b: &[T]) {
    for ((d, &x), &y) in dst.iter_mut().zip(a).zip(b) {
        *d = O::op(x, y);
    }
}

/// `dst[i] += k · a[i]`.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn axpy(dst: &mut [f32], a: &[f32], k: f32) {
    for (d, &x) in dst.iter_mut().zip(a) {
        *d += k * x;
    }
}

/// `dst[i] += k · (a[i] + b[i])` (symmetric kernels: one multiply for two taps).
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn axpy_sym(dst: &mut [f32], a: &[f32], b: &[f32], k: f32) {
    for ((d, &x), &y) in dst.iter_mut().zip(a).zip(b) {
        *d += k * (x + y);
    }
}

/// `dst[i] += p[i] − q[i]` in `f64`.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn add_diff(dst: &mut [f64], p: &[f64], q: &[f64]) {
    for ((d, &x), &y) in dst.iter_mut().zip(p).zip(q) {
        *d += x - y;
    }
}

/// `dst[i] += a[i]` in `f64` from `f32`.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn add_f32_to_f64(dst: &mut [f64], a: &[f32]) {
    for (d, &x) in dst.iter_mut().zip(a) {
        *d += f64::from(x);
    }
}

/// `dst[i] −= a[i]` in `f64` from `f32`.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn sub_f32_from_f64(dst: &mut [f64], a: &[f32]) {
    for (d, &x) in dst.iter_mut().zip(a) {
        *d -= f64::from(x);
    }
}

/// `dst[i] += a[i]` in `f64`.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn add_assign(dst: &mut [f64], a: &[f64]) {
    for (d, &x) in dst.iter_mut().zip(a) {
        *d += x;
    }
}

/// `dst[i] = (acc[i] · scale[i] · k) as f32`.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn scaled_to_f32(dst: &mut [f32], acc: &[f64], scale: &[f64], k: f64) {
    for ((d, &a), &s) in dst.iter_mut().zip(acc).zip(scale) {
        *d = (a * s * k) as f32;
    }
}

/// True if any value is NaN (no early exit, so it vectorises).
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(crate) fn any_nan(values: &[f32]) -> bool {
    values.iter().fold(false, |acc, v| acc | v.is_nan())
}

//! Small vector operations that generated kernels call (by absolute path).
//!
//! Vectors are `[T; D]` arrays with `D` a const generic (`N` for vectors in space, `M` for
//! vectors in the parameter domain); every function is `#[inline(always)]` so that, for the
//! small `D` of real bodies, the optimiser sees straight-line code.
//!
//! Singular points have a fixed, finite convention: [`unit`] of the zero vector is the zero
//! vector (the minimum-norm subgradient of `|v|` at 0), so the gradient of a norm is finite
//! everywhere; [`scaled_unit`] and [`axpy_unit`] follow it, and [`recip_or_zero`] carries it
//! to the derivatives of `sqrt` (0 at 0) and `atan2` (0 at the origin).

use crate::real::Real;

#[inline(always)]
pub fn zero<T: Real, const D: usize>() -> [T; D] {
    [T::ZERO; D]
}

#[inline(always)]
pub fn add<T: Real, const D: usize>(a: [T; D], b: [T; D]) -> [T; D] {
    core::array::from_fn(|i| a[i] + b[i])
}

#[inline(always)]
pub fn sub<T: Real, const D: usize>(a: [T; D], b: [T; D]) -> [T; D] {
    core::array::from_fn(|i| a[i] - b[i])
}

#[inline(always)]
pub fn neg<T: Real, const D: usize>(a: [T; D]) -> [T; D] {
    core::array::from_fn(|i| -a[i])
}

/// `s * v`.
#[inline(always)]
pub fn scale<T: Real, const D: usize>(s: T, v: [T; D]) -> [T; D] {
    core::array::from_fn(|i| s * v[i])
}

/// `acc += s * v`.
#[inline(always)]
pub fn axpy<T: Real, const D: usize>(acc: &mut [T; D], s: T, v: [T; D]) {
    for i in 0..D {
        acc[i] += s * v[i];
    }
}

/// `acc += v`.
#[inline(always)]
pub fn accumulate<T: Real, const D: usize>(acc: &mut [T; D], v: [T; D]) {
    for i in 0..D {
        acc[i] += v[i];
    }
}

#[inline(always)]
pub fn dot<T: Real, const D: usize>(a: [T; D], b: [T; D]) -> T {
    let mut s = T::ZERO;
    for i in 0..D {
        s += a[i] * b[i];
    }
    s
}

/// The Euclidean norm.
#[inline(always)]
pub fn norm<T: Real, const D: usize>(v: [T; D]) -> T {
    dot(v, v).sqrt()
}

/// `v / |v|`, and the zero vector where `|v| = 0`.
#[inline(always)]
pub fn unit<T: Real, const D: usize>(v: [T; D], norm_of_v: T) -> [T; D] {
    if norm_of_v > T::ZERO {
        scale(T::ONE / norm_of_v, v)
    } else {
        [T::ZERO; D]
    }
}

/// The vector with `s` at component `i` and zero elsewhere.
#[inline(always)]
pub fn basis<T: Real, const D: usize>(i: usize, s: T) -> [T; D] {
    let mut v = [T::ZERO; D];
    v[i] = s;
    v
}

/// Component `i`.
#[inline(always)]
pub fn component<T: Real, const D: usize>(v: [T; D], i: usize) -> T {
    v[i]
}

/// `1 / x`, and zero where `x = 0`: the derivative factors of `sqrt` and `|v|` at zero follow
/// the zero-vector convention through this.
#[inline(always)]
pub fn recip_or_zero<T: Real>(x: T) -> T {
    if x == T::ZERO {
        T::ZERO
    } else {
        T::ONE / x
    }
}

/// `s * v / |v|` given `norm_of_v = |v|`, and the zero vector where `|v| = 0`: the gradient
/// of `s |v|` with respect to `v`.
#[inline(always)]
pub fn scaled_unit<T: Real, const D: usize>(s: T, v: [T; D], norm_of_v: T) -> [T; D] {
    if norm_of_v > T::ZERO {
        scale(s / norm_of_v, v)
    } else {
        [T::ZERO; D]
    }
}

/// `acc += s * v / |v|` given `norm_of_v = |v|`; nothing where `|v| = 0`.
#[inline(always)]
pub fn axpy_unit<T: Real, const D: usize>(acc: &mut [T; D], s: T, v: [T; D], norm_of_v: T) {
    if norm_of_v > T::ZERO {
        axpy(acc, s / norm_of_v, v);
    }
}

//! Hand-written fluxes of the three built-in potentials, written the way an engineer would
//! write them without the code generator: straight-line arithmetic per term and assignment of
//! its sum indices, accumulated into the same `Flux` type.
//!
//! They serve twice: the tests check that the generated kernels agree with them, and the
//! kernel benchmark measures the generated kernels against them. Each `*_term` takes the same
//! `index` slice a generated `term_flux` takes, so both are driven by the same loop.

#![allow(dead_code)]
// Component loops index several arrays at once, as the formulas do.
#![allow(clippy::needless_range_loop)]

use frechet::{Flux, Jet, Real};

/// `|v|`.
#[inline(always)]
fn norm<T: Real, const N: usize>(v: &[T; N]) -> T {
    let mut s = T::ZERO;
    for x in v {
        s += *x * *x;
    }
    s.sqrt()
}

/// `<a, b>`.
#[inline(always)]
fn dot<T: Real, const N: usize>(a: &[T; N], b: &[T; N]) -> T {
    let mut s = T::ZERO;
    for i in 0..N {
        s += a[i] * b[i];
    }
    s
}

/// Bending, one axis `j = index[0]`: `c_j (|∂²_j r| − |∂²_j s|)²`, flux
/// `2 c_j (R − S) ∂²_j r / R` into `d2[j][j]` (nothing where `R = 0`: the gradient of the norm
/// at zero is taken to be zero).
#[inline(always)]
pub fn bending_term<T: Real, const M: usize, const N: usize>(
    c: &[T; M],
    index: &[usize],
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    flux: &mut Flux<T, M, N>,
) -> T {
    let j = index[0];
    let a = &jet.d2[j][j];
    let r = norm(a);
    let s = norm(&rest.d2[j][j]);
    let e = r - s;
    if r > T::ZERO {
        let g = T::TWO * c[j] * e / r;
        let out = &mut flux.d2[j][j];
        for i in 0..N {
            out[i] += g * a[i];
        }
    }
    c[j] * e * e
}

/// Stretch, one axis `j = index[0]`: `c_j (|∂_j r| − |∂_j s|)²`, flux
/// `2 c_j (R − S) ∂_j r / R` into `d1[j]`.
#[inline(always)]
pub fn stretch_term<T: Real, const M: usize, const N: usize>(
    c: &[T; M],
    index: &[usize],
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    flux: &mut Flux<T, M, N>,
) -> T {
    let j = index[0];
    let a = &jet.d1[j];
    let r = norm(a);
    let s = norm(&rest.d1[j]);
    let e = r - s;
    if r > T::ZERO {
        let g = T::TWO * c[j] * e / r;
        let out = &mut flux.d1[j];
        for i in 0..N {
            out[i] += g * a[i];
        }
    }
    c[j] * e * e
}

/// Shear, one ordered pair `(j, k) = (index[0], index[1])`, `k ≠ j`:
/// `c_jk (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>)²`, flux `2 c_jk p ∂_k r` into `d1[j]` and
/// `2 c_jk p ∂_j r` into `d1[k]`.
#[inline(always)]
pub fn shear_term<T: Real, const M: usize, const N: usize>(
    c: &[[T; M]; M],
    index: &[usize],
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    flux: &mut Flux<T, M, N>,
) -> T {
    let (j, k) = (index[0], index[1]);
    shear_with(c[j][k], j, k, jet, rest, flux)
}

/// Shear, one unordered pair `(j, k) = (index[0], index[1])`, `j < k`: both ordered pairs at
/// once, `(c_jk + c_kj) (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>)²`, as a careful hand-written kernel
/// evaluates a term symmetric in its two axes (and as the generated one does).
#[inline(always)]
pub fn shear_pair<T: Real, const M: usize, const N: usize>(
    c: &[[T; M]; M],
    index: &[usize],
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    flux: &mut Flux<T, M, N>,
) -> T {
    let (j, k) = (index[0], index[1]);
    shear_with(c[j][k] + c[k][j], j, k, jet, rest, flux)
}

/// `coef (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>)²` with its fluxes `2 coef p ∂_k r` into `d1[j]`
/// and `2 coef p ∂_j r` into `d1[k]`.
#[inline(always)]
fn shear_with<T: Real, const M: usize, const N: usize>(
    coef: T,
    j: usize,
    k: usize,
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    flux: &mut Flux<T, M, N>,
) -> T {
    let a = jet.d1[j];
    let b = jet.d1[k];
    let p = dot(&a, &b) - dot(&rest.d1[j], &rest.d1[k]);
    let g = T::TWO * coef * p;
    for i in 0..N {
        flux.d1[j][i] += g * b[i];
    }
    for i in 0..N {
        flux.d1[k][i] += g * a[i];
    }
    coef * p * p
}

/// The whole bending flux: every axis. Returns the density.
pub fn bending_flux<T: Real, const M: usize, const N: usize>(
    c: &[T; M],
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    flux: &mut Flux<T, M, N>,
) -> T {
    let mut total = T::ZERO;
    for j in 0..M {
        total += bending_term(c, &[j], jet, rest, flux);
    }
    total
}

/// The whole stretch flux: every axis. Returns the density.
pub fn stretch_flux<T: Real, const M: usize, const N: usize>(
    c: &[T; M],
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    flux: &mut Flux<T, M, N>,
) -> T {
    let mut total = T::ZERO;
    for j in 0..M {
        total += stretch_term(c, &[j], jet, rest, flux);
    }
    total
}

/// The whole shear flux: every ordered pair `j ≠ k`. Returns the density.
pub fn shear_flux<T: Real, const M: usize, const N: usize>(
    c: &[[T; M]; M],
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    flux: &mut Flux<T, M, N>,
) -> T {
    let mut total = T::ZERO;
    for j in 0..M {
        for k in 0..M {
            if k != j {
                total += shear_term(c, &[j, k], jet, rest, flux);
            }
        }
    }
    total
}

//! Jets: the body's value and first and second derivatives at one point, and the fluxes
//! (partial derivatives of a density) with respect to them.

use crate::real::Real;

/// The 2-jet of a map `Q ⊂ R^M -> R^N` at one point, with the point and the time.
///
/// `d2[j][k]` is `∂_j∂_k r`. A discretisation fills both `d2[j][k]` and `d2[k][j]`; a kernel
/// reads each entry exactly as the density spells it (`d(r, j, k)` reads `d2[j][k]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet<T, const M: usize, const N: usize> {
    /// The point `q` of the parameter domain.
    pub q: [T; M],
    /// The time.
    pub t: T,
    /// `r(q)`.
    pub r: [T; N],
    /// `d1[j] = ∂r/∂q_j`.
    pub d1: [[T; N]; M],
    /// `d2[j][k] = ∂²r/∂q_j∂q_k`.
    pub d2: [[[T; N]; M]; M],
}

impl<T: Real, const M: usize, const N: usize> Jet<T, M, N> {
    /// The jet whose every entry is zero.
    pub const fn zero() -> Self {
        Self {
            q: [T::ZERO; M],
            t: T::ZERO,
            r: [T::ZERO; N],
            d1: [[T::ZERO; N]; M],
            d2: [[[T::ZERO; N]; M]; M],
        }
    }
}

impl<T: Real, const M: usize, const N: usize> Default for Jet<T, M, N> {
    fn default() -> Self {
        Self::zero()
    }
}

/// Partial derivatives of a density with respect to the entries of a [`Jet`]'s body slots.
///
/// Each entry of `r`, `d1` and `d2` is an independent variable: `d2[j][k]` and `d2[k][j]`
/// receive separate fluxes, one for each way the density spells the slot. A discretisation
/// that gathers `d2[j][k]` with some stencil scatters `d2[j][k]`'s flux with the transpose
/// of the same stencil, so the force is the exact gradient of the discrete energy.
///
/// Kernels **accumulate** (`+=`) into a flux, so several potentials can share one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flux<T, const M: usize, const N: usize> {
    /// `∂ℓ/∂r`.
    pub r: [T; N],
    /// `d1[j] = ∂ℓ/∂(∂_j r)`.
    pub d1: [[T; N]; M],
    /// `d2[j][k] = ∂ℓ/∂(∂_j∂_k r)`.
    pub d2: [[[T; N]; M]; M],
}

impl<T: Real, const M: usize, const N: usize> Flux<T, M, N> {
    /// The flux whose every entry is zero.
    pub const fn zero() -> Self {
        Self {
            r: [T::ZERO; N],
            d1: [[T::ZERO; N]; M],
            d2: [[[T::ZERO; N]; M]; M],
        }
    }
}

impl<T: Real, const M: usize, const N: usize> Default for Flux<T, M, N> {
    fn default() -> Self {
        Self::zero()
    }
}

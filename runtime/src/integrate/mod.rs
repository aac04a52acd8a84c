//! Time integrators behind one trait; one family per file.
//!
//! Every integrator keeps its force and stage buffers between steps, sized at construction,
//! so a step allocates nothing. Pinned nodes get zero acceleration and are put back on their
//! prescribed positions after each step ([`Model::constrain`]).

mod rk4;
mod symplectic_euler;
mod verlet;

pub use rk4::Rk4;
pub use symplectic_euler::SymplecticEuler;
pub use verlet::VelocityVerlet;

use crate::error::{Error, Result};
use crate::model::{Model, State};
use crate::real::Real;

/// Advances a [`State`] of a [`Model`] by one time step.
pub trait Integrator<T: Real, const M: usize, const N: usize> {
    /// A short name for reports.
    fn name(&self) -> &'static str;

    /// Advances `state` by `dt` (finite and positive). Fails on a non-finite state, leaving
    /// it as it was.
    fn step(&mut self, model: &Model<T, M, N>, state: &mut State<T, N>, dt: T) -> Result<()>;
}

/// The checks every step starts with.
pub(crate) fn check_step<T: Real, const M: usize, const N: usize>(
    model: &Model<T, M, N>,
    state: &State<T, N>,
    dt: T,
) -> Result<()> {
    if !(dt.is_finite() && dt > T::ZERO) {
        return Err(Error::BadTimeStep { dt: dt.to_f64() });
    }
    model.check_state(state)
}

/// `y = a + s * b`, elementwise.
#[inline]
pub(crate) fn axpy_into<T: Real, const N: usize>(
    y: &mut [[T; N]],
    a: &[[T; N]],
    s: T,
    b: &[[T; N]],
) {
    for ((y, a), b) in y.iter_mut().zip(a).zip(b) {
        for d in 0..N {
            y[d] = a[d] + s * b[d];
        }
    }
}

/// `y += s * b`, elementwise.
#[inline]
pub(crate) fn axpy_in_place<T: Real, const N: usize>(y: &mut [[T; N]], s: T, b: &[[T; N]]) {
    for (y, b) in y.iter_mut().zip(b) {
        for d in 0..N {
            y[d] += s * b[d];
        }
    }
}

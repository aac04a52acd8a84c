//! Time integrators behind one trait; one family per file.
//!
//! Every integrator keeps its force, stage and result buffers between steps, sized at
//! construction, so a step allocates nothing. A step computes the new state into its own
//! buffers and commits it (a swap) only when every position and velocity in Q is finite, so a
//! step that blows up fails and leaves the state as it was. Nodes held by a pin keep their
//! position (their velocity counts as zero over the step); nodes on a path are put on it
//! after each step ([`Model::constrain`]).
//!
//! [`Adaptive`] wraps any of them (any `Integrator` of a declared order) in adaptive steps
//! with an error estimate by step doubling.

mod adaptive;
mod backward_euler;
mod rk4;
mod symplectic_euler;
mod verlet;

pub use adaptive::{Adaptive, AdaptiveReport, Tolerance};
pub use backward_euler::Implicit;
pub use rk4::Rk4;
pub use symplectic_euler::SymplecticEuler;
pub use verlet::VelocityVerlet;

use crate::error::{Error, Result, StatePart};
use crate::model::{Model, State};
use crate::real::Real;

/// Advances a [`State`] of a [`Model`] by one time step.
pub trait Integrator<T: Real, const M: usize, const N: usize> {
    /// A short name for reports.
    fn name(&self) -> &'static str;

    /// Advances `state` by `dt` (finite, positive and not lost in `state.t + dt`).
    ///
    /// Fails on a bad input (`BadTimeStep`, `TimeStepTooSmall`, `NonFiniteTime`,
    /// `StateLength`, `NonFiniteState`) and on a step that would produce a non-finite
    /// position, velocity or stage acceleration (`NonFiniteStep`, naming the step's `t`, `dt`,
    /// node and component); either way the state is left exactly as it was.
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
    model.check_state(state)?;
    if state.t + dt == state.t {
        return Err(Error::TimeStepTooSmall {
            dt: dt.to_f64(),
            t: state.t.to_f64(),
        });
    }
    Ok(())
}

/// Sizes a step's result buffers for `n` nodes.
pub(crate) fn size_state<T: Real, const N: usize>(next: &mut State<T, N>, n: usize) {
    next.x.resize(n, [T::ZERO; N]);
    next.v.resize(n, [T::ZERO; N]);
}

/// Puts the pinned nodes of the step's result `next` (at `next.t`) in place and makes it the
/// state, if it is finite in Q; otherwise fails naming what and leaves `state` alone.
pub(crate) fn commit<T: Real, const M: usize, const N: usize>(
    model: &Model<T, M, N>,
    state: &mut State<T, N>,
    next: &mut State<T, N>,
    dt: T,
) -> Result<()> {
    model.constrain(next, dt)?;
    for (part, a) in [
        (StatePart::Position, &next.x),
        (StatePart::Velocity, &next.v),
    ] {
        if let Some((node, component)) = model.grid().first_non_finite(a) {
            return Err(Error::NonFiniteStep {
                t: state.t.to_f64(),
                dt: dt.to_f64(),
                part,
                node,
                component,
            });
        }
    }
    core::mem::swap(state, next);
    Ok(())
}

/// An evaluation's error inside the step from `t` by `dt`, at positions `x`, as the step's: a
/// non-finite stage state, acceleration or energy is the step blowing up.
pub(crate) fn in_step<T: Real, const M: usize, const N: usize>(
    e: Error,
    model: &Model<T, M, N>,
    x: &[[T; N]],
    t: T,
    dt: T,
) -> Error {
    match e {
        Error::NonFiniteState {
            part,
            node,
            component,
        }
        | Error::NonFiniteForce {
            part,
            node,
            component,
            ..
        } => Error::NonFiniteStep {
            t: t.to_f64(),
            dt: dt.to_f64(),
            part,
            node,
            component,
        },
        Error::NonFiniteEnergy { value, .. } => {
            let (node, component) = model.largest_component(x);
            Error::StepEnergy {
                t: t.to_f64(),
                dt: dt.to_f64(),
                value,
                node,
                component,
            }
        }
        e => e,
    }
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

//! Velocity Verlet: a half kick, a drift, a half kick. Second order and symplectic for
//! conservative forces; one force evaluation per step, reusing the last one when the state
//! has not changed since.

use super::{axpy_in_place, axpy_into, check_step, commit, in_step, size_state, Integrator};
use crate::error::Result;
use crate::model::{Model, State};
use crate::real::Real;

/// Velocity Verlet.
#[derive(Clone, Debug)]
pub struct VelocityVerlet<T, const N: usize> {
    acc: Vec<[T; N]>,
    /// The accelerations at the step's result, and the result itself, kept apart from `acc`
    /// and the state until the result is known to be finite.
    acc_next: Vec<[T; N]>,
    next: State<T, N>,
    /// The model and state the accelerations in `acc` belong to (time and positions, and
    /// velocities for damping), if they are still valid: another model of the same grid
    /// gives the same state other accelerations.
    cached_for: Option<(u64, T)>,
    cached_x: Vec<[T; N]>,
    cached_v: Vec<[T; N]>,
}

impl<T: Real, const N: usize> VelocityVerlet<T, N> {
    /// Buffers sized for `model`.
    pub fn new<const M: usize>(model: &Model<T, M, N>) -> Self {
        let n = model.grid().len();
        Self {
            acc: vec![[T::ZERO; N]; n],
            acc_next: vec![[T::ZERO; N]; n],
            next: State {
                t: T::ZERO,
                x: vec![[T::ZERO; N]; n],
                v: vec![[T::ZERO; N]; n],
            },
            cached_for: None,
            cached_x: vec![[T::ZERO; N]; n],
            cached_v: vec![[T::ZERO; N]; n],
        }
    }

    fn remember(&mut self, model: u64, state: &State<T, N>) {
        self.cached_for = Some((model, state.t));
        self.cached_x.clone_from(&state.x);
        self.cached_v.clone_from(&state.v);
    }

    fn still_valid(&self, model: u64, state: &State<T, N>) -> bool {
        self.cached_for == Some((model, state.t))
            && self.cached_x == state.x
            && self.cached_v == state.v
    }
}

impl<T: Real, const M: usize, const N: usize> Integrator<T, M, N> for VelocityVerlet<T, N> {
    fn name(&self) -> &'static str {
        "velocity Verlet"
    }

    fn step(&mut self, model: &Model<T, M, N>, state: &mut State<T, N>, dt: T) -> Result<()> {
        check_step(model, state, dt)?;
        let n = state.x.len();
        if !self.still_valid(model.id(), state) {
            // `acc` is about to be overwritten: it belongs to no state until this succeeds.
            self.cached_for = None;
            self.acc.resize(n, [T::ZERO; N]);
            model
                .accelerations(&state.x, &state.v, state.t, &mut self.acc)
                .map_err(|e| in_step(e, model, &state.x, state.t, dt))?;
        }
        self.acc_next.resize(n, [T::ZERO; N]);
        size_state(&mut self.next, n);
        let half = T::HALF * dt;
        let next = &mut self.next;
        axpy_into(&mut next.v, &state.v, half, &self.acc);
        model.hold_pinned(&mut next.v);
        axpy_into(&mut next.x, &state.x, dt, &next.v);
        next.t = state.t + dt;
        model
            .accelerations(&next.x, &next.v, next.t, &mut self.acc_next)
            .map_err(|e| in_step(e, model, &next.x, state.t, dt))?;
        axpy_in_place(&mut next.v, half, &self.acc_next);
        commit(model, state, next, dt)?;
        core::mem::swap(&mut self.acc, &mut self.acc_next);
        if model.has_moving_pins() {
            // Moved pins invalidate the accelerations of their neighbours.
            self.cached_for = None;
        } else {
            self.remember(model.id(), state);
        }
        Ok(())
    }
}

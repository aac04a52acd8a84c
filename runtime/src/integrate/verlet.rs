//! Velocity Verlet: a half kick, a drift, a half kick. Second order and symplectic for
//! conservative forces; one force evaluation per step, reusing the last one when the state
//! has not changed since.

use super::{axpy_in_place, check_step, Integrator};
use crate::error::Result;
use crate::model::{Model, State};
use crate::real::Real;

/// Velocity Verlet.
#[derive(Clone, Debug)]
pub struct VelocityVerlet<T, const N: usize> {
    acc: Vec<[T; N]>,
    /// The state the accelerations in `acc` belong to (time and positions, and velocities for
    /// damping), if they are still valid.
    cached_t: Option<T>,
    cached_x: Vec<[T; N]>,
    cached_v: Vec<[T; N]>,
}

impl<T: Real, const N: usize> VelocityVerlet<T, N> {
    /// Buffers sized for `model`.
    pub fn new<const M: usize>(model: &Model<T, M, N>) -> Self {
        let n = model.grid().len();
        Self {
            acc: vec![[T::ZERO; N]; n],
            cached_t: None,
            cached_x: vec![[T::ZERO; N]; n],
            cached_v: vec![[T::ZERO; N]; n],
        }
    }

    fn remember(&mut self, state: &State<T, N>) {
        self.cached_t = Some(state.t);
        self.cached_x.clone_from(&state.x);
        self.cached_v.clone_from(&state.v);
    }

    fn still_valid(&self, state: &State<T, N>) -> bool {
        self.cached_t.is_some_and(|t| t == state.t)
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
        if !self.still_valid(state) {
            self.acc.resize(state.x.len(), [T::ZERO; N]);
            model.accelerations(&state.x, &state.v, state.t, &mut self.acc)?;
        }
        let half = T::HALF * dt;
        axpy_in_place(&mut state.v, half, &self.acc);
        axpy_in_place(&mut state.x, dt, &state.v);
        state.t += dt;
        model.accelerations(&state.x, &state.v, state.t, &mut self.acc)?;
        axpy_in_place(&mut state.v, half, &self.acc);
        model.constrain(state, dt);
        if model.has_moving_pins() {
            // Moved pins invalidate the accelerations of their neighbours.
            self.cached_t = None;
        } else {
            self.remember(state);
        }
        Ok(())
    }
}

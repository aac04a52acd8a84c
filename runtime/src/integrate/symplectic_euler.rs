//! Symplectic (semi-implicit) Euler: `v += dt a(x, v)`, then `x += dt v`. First order,
//! symplectic for conservative forces, one force evaluation per step.

use super::{axpy_in_place, check_step, Integrator};
use crate::error::Result;
use crate::model::{Model, State};
use crate::real::Real;

/// Symplectic Euler.
#[derive(Clone, Debug)]
pub struct SymplecticEuler<T, const N: usize> {
    acc: Vec<[T; N]>,
}

impl<T: Real, const N: usize> SymplecticEuler<T, N> {
    /// Buffers sized for `model`.
    pub fn new<const M: usize>(model: &Model<T, M, N>) -> Self {
        Self {
            acc: vec![[T::ZERO; N]; model.grid().len()],
        }
    }
}

impl<T: Real, const M: usize, const N: usize> Integrator<T, M, N> for SymplecticEuler<T, N> {
    fn name(&self) -> &'static str {
        "symplectic Euler"
    }

    fn step(&mut self, model: &Model<T, M, N>, state: &mut State<T, N>, dt: T) -> Result<()> {
        check_step(model, state, dt)?;
        self.acc.resize(state.x.len(), [T::ZERO; N]);
        model.accelerations(&state.x, &state.v, state.t, &mut self.acc)?;
        axpy_in_place(&mut state.v, dt, &self.acc);
        axpy_in_place(&mut state.x, dt, &state.v);
        state.t += dt;
        model.constrain(state, dt);
        Ok(())
    }
}

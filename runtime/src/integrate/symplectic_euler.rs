//! Symplectic (semi-implicit) Euler: `v += dt a(x, v)`, then `x += dt v`. First order,
//! symplectic for conservative forces, one force evaluation per step.

use super::{axpy_into, check_step, commit, in_step, size_state, Integrator};
use crate::error::Result;
use crate::model::{Model, State};
use crate::real::Real;

/// Symplectic Euler.
#[derive(Clone, Debug)]
pub struct SymplecticEuler<T, const N: usize> {
    acc: Vec<[T; N]>,
    /// The step's result, made the state only when finite.
    next: State<T, N>,
}

impl<T: Real, const N: usize> SymplecticEuler<T, N> {
    /// Buffers sized for `model`.
    pub fn new<const M: usize>(model: &Model<T, M, N>) -> Self {
        let n = model.grid().len();
        Self {
            acc: vec![[T::ZERO; N]; n],
            next: State {
                t: T::ZERO,
                x: vec![[T::ZERO; N]; n],
                v: vec![[T::ZERO; N]; n],
            },
        }
    }
}

impl<T: Real, const M: usize, const N: usize> Integrator<T, M, N> for SymplecticEuler<T, N> {
    fn name(&self) -> &'static str {
        "symplectic Euler"
    }

    fn step(&mut self, model: &Model<T, M, N>, state: &mut State<T, N>, dt: T) -> Result<()> {
        check_step(model, state, dt)?;
        let n = state.x.len();
        self.acc.resize(n, [T::ZERO; N]);
        size_state(&mut self.next, n);
        model
            .accelerations(&state.x, &state.v, state.t, &mut self.acc)
            .map_err(|e| in_step(e, model, &state.x, state.t, dt))?;
        let next = &mut self.next;
        axpy_into(&mut next.v, &state.v, dt, &self.acc);
        model.hold_pinned(&mut next.v);
        axpy_into(&mut next.x, &state.x, dt, &next.v);
        next.t = state.t + dt;
        commit(model, state, next, dt)
    }
}

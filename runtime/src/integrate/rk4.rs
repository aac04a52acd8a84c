//! The classic fourth-order Runge–Kutta method on `(x, v)`: four force evaluations per
//! step, fourth order in `dt`, not symplectic.

use super::{axpy_in_place, axpy_into, check_step, commit, in_step, size_state, Integrator};
use crate::error::Result;
use crate::model::{Model, State};
use crate::real::Real;

/// Classic RK4.
#[derive(Clone, Debug)]
pub struct Rk4<T, const N: usize> {
    x: Vec<[T; N]>,
    v: Vec<[T; N]>,
    /// Stage velocities and accelerations.
    kx: [Vec<[T; N]>; 4],
    kv: [Vec<[T; N]>; 4],
    /// The step's result, made the state only when finite.
    next: State<T, N>,
}

impl<T: Real, const N: usize> Rk4<T, N> {
    /// Buffers sized for `model`.
    pub fn new<const M: usize>(model: &Model<T, M, N>) -> Self {
        let n = model.grid().len();
        let z = || vec![[T::ZERO; N]; n];
        Self {
            x: z(),
            v: z(),
            kx: [z(), z(), z(), z()],
            kv: [z(), z(), z(), z()],
            next: State {
                t: T::ZERO,
                x: z(),
                v: z(),
            },
        }
    }
}

impl<T: Real, const M: usize, const N: usize> Integrator<T, M, N> for Rk4<T, N> {
    fn name(&self) -> &'static str {
        "RK4"
    }

    fn step(&mut self, model: &Model<T, M, N>, state: &mut State<T, N>, dt: T) -> Result<()> {
        check_step(model, state, dt)?;
        let n = state.x.len();
        for b in [&mut self.x, &mut self.v]
            .into_iter()
            .chain(&mut self.kx)
            .chain(&mut self.kv)
        {
            b.resize(n, [T::ZERO; N]);
        }
        size_state(&mut self.next, n);
        let half = T::HALF * dt;
        let t0 = state.t;
        // Stage 1 at (x, v); held nodes do not drift in any stage.
        self.kx[0].clone_from(&state.v);
        model.hold_pinned(&mut self.kx[0]);
        model
            .accelerations(&state.x, &state.v, t0, &mut self.kv[0])
            .map_err(|e| in_step(e, model, &state.x, t0, dt))?;
        // Stages 2..4 at (x + c dt kx, v + c dt kv).
        for (s, c) in [(1, half), (2, half), (3, dt)] {
            axpy_into(&mut self.x, &state.x, c, &self.kx[s - 1]);
            axpy_into(&mut self.v, &state.v, c, &self.kv[s - 1]);
            model.hold_pinned(&mut self.v);
            self.kx[s].clone_from(&self.v);
            model
                .accelerations(&self.x, &self.v, t0 + c, &mut self.kv[s])
                .map_err(|e| in_step(e, model, &self.x, t0, dt))?;
        }
        let sixth = dt / T::from_f64(6.0);
        let third = dt / T::from_f64(3.0);
        let next = &mut self.next;
        next.x.clone_from(&state.x);
        next.v.clone_from(&state.v);
        for (s, w) in [(0, sixth), (1, third), (2, third), (3, sixth)] {
            axpy_in_place(&mut next.x, w, &self.kx[s]);
            axpy_in_place(&mut next.v, w, &self.kv[s]);
        }
        next.t = t0 + dt;
        commit(model, state, next, dt)
    }
}

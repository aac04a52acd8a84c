//! Implicit integrators as minimisations of an incremental potential ([`crate::newton`]):
//! backward Euler (first order, L-stable), its linearisation (one Newton step, the
//! Baraff–Witkin step of production cloth), and BDF2 (second order, L-stable).
//!
//! BDF2 is the second-order method because it keeps what makes backward Euler usable at
//! frame-rate steps on stiff bodies: L-stability (stiff modes are damped, not left ringing as
//! the trapezoidal rule and implicit midpoint leave them), one nonlinear solve a step, and that
//! solve the minimisation of an incremental potential of the same form, so the same Newton
//! method with projected Hessians and a line search applies.

use super::{check_step, commit, in_step, size_state, Integrator};
use crate::error::{Error, Result};
use crate::model::{Model, State};
use crate::newton::{Increment, Newton, NewtonOptions, NewtonReport};
use crate::real::Real;

/// Which implicit method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Method {
    BackwardEuler,
    Linearised,
    Bdf2,
}

/// An implicit integrator: [`Implicit::backward_euler`], [`Implicit::linearised`] or
/// [`Implicit::bdf2`].
#[derive(Debug)]
pub struct Implicit<T, const N: usize> {
    method: Method,
    options: NewtonOptions,
    newton: Newton<T, N>,
    target: Vec<[T; N]>,
    anchor: Vec<[T; N]>,
    next: State<T, N>,
    /// BDF2's history: the state before the last step, that step, and the state it reached
    /// (a step continues the history only from that state, at the same step).
    previous: State<T, N>,
    /// The model and step of that history: another model's history is none.
    previous_dt: Option<(u64, T)>,
    current: State<T, N>,
    saved: State<T, N>,
    last: Option<NewtonReport>,
    halving: u32,
}

impl<T: Real, const N: usize> Implicit<T, N> {
    fn new<const M: usize>(model: &Model<T, M, N>, method: Method) -> Self {
        let n = model.grid().len();
        let empty = || State {
            t: T::ZERO,
            x: vec![[T::ZERO; N]; n],
            v: vec![[T::ZERO; N]; n],
        };
        Self {
            method,
            options: NewtonOptions::default(),
            newton: Newton::default(),
            target: vec![[T::ZERO; N]; n],
            anchor: vec![[T::ZERO; N]; n],
            next: empty(),
            previous: empty(),
            previous_dt: None,
            current: empty(),
            saved: empty(),
            last: None,
            halving: 3,
        }
    }

    /// Backward Euler: the step minimises `½ |x − x_n − h v_n|²_M / h² + E_h(x) − ⟨f, x⟩`
    /// (plus damping) by Newton's method with projected Hessians and a line search, to the
    /// options' tolerance.
    pub fn backward_euler<const M: usize>(model: &Model<T, M, N>) -> Self {
        Self::new(model, Method::BackwardEuler)
    }

    /// Linearised backward Euler (Baraff–Witkin): one Newton step of backward Euler's
    /// minimisation from `x_n`, `(M + h² H⁺) Δv = h (F + f) + …`, with no line search and no
    /// convergence test: one solve a step, first order, stable for stiff bodies, but not
    /// converged where the motion is far from linear over a step.
    pub fn linearised<const M: usize>(model: &Model<T, M, N>) -> Self {
        Self::new(model, Method::Linearised)
    }

    /// BDF2: second order, L-stable; its step minimises an incremental potential of the same
    /// form with `h = 2 dt / 3`. The first step, and any step after a change of `dt` or of the
    /// state by anything but this integrator, is a backward Euler step (BDF2 needs the state
    /// before, at the same step).
    pub fn bdf2<const M: usize>(model: &Model<T, M, N>) -> Self {
        Self::new(model, Method::Bdf2)
    }

    /// The Newton solver's tolerances, caps and linear solver.
    pub fn with_options(mut self, options: NewtonOptions) -> Self {
        self.options = options;
        self
    }

    /// Where a step's Newton solve fails, retry it as two steps of half the size, down to
    /// `levels` halvings (`2^levels` steps); 0 turns this off. Default 3.
    pub fn with_step_halving(mut self, levels: u32) -> Self {
        self.halving = levels;
        self
    }

    /// What the last successful step's Newton solve did.
    pub fn last_report(&self) -> Option<NewtonReport> {
        self.last
    }

    /// Whether the remembered previous state belongs to `state` reached by a step of `dt`.
    fn has_history(&self, model: u64, state: &State<T, N>, dt: T) -> bool {
        self.previous_dt == Some((model, dt))
            && self.current.t == state.t
            && self.current.x == state.x
            && self.current.v == state.v
    }
}

impl<T: Real, const M: usize, const N: usize> Integrator<T, M, N> for Implicit<T, N> {
    fn name(&self) -> &'static str {
        match self.method {
            Method::BackwardEuler => "backward Euler",
            Method::Linearised => "linearised backward Euler",
            Method::Bdf2 => "BDF2",
        }
    }

    fn step(&mut self, model: &Model<T, M, N>, state: &mut State<T, N>, dt: T) -> Result<()> {
        check_step(model, state, dt)?;
        self.halved(model, state, dt, self.halving)
    }
}

/// Whether an implicit step failed for want of convergence, which a shorter step remedies.
fn not_converged(e: &Error) -> bool {
    matches!(
        e,
        Error::NewtonNotConverged { .. }
            | Error::NewtonStalled { .. }
            | Error::LineSearchFailed { .. }
            | Error::LinearSolve { .. }
    )
}

impl<T: Real, const N: usize> Implicit<T, N> {
    /// One step of `dt`, or where it does not converge two of `dt / 2`, `levels` deep. On
    /// failure the state is as it was before the first half.
    fn halved<const M: usize>(
        &mut self,
        model: &Model<T, M, N>,
        state: &mut State<T, N>,
        dt: T,
        levels: u32,
    ) -> Result<()> {
        match self.single(model, state, dt) {
            Err(e) if levels > 0 && not_converged(&e) => {
                let before = state.clone();
                let half = T::HALF * dt;
                let result = self
                    .halved(model, state, half, levels - 1)
                    .and_then(|()| self.halved(model, state, half, levels - 1));
                if result.is_err() {
                    *state = before;
                }
                result
            }
            other => other,
        }
    }

    fn single<const M: usize>(
        &mut self,
        model: &Model<T, M, N>,
        state: &mut State<T, N>,
        dt: T,
    ) -> Result<()> {
        check_step(model, state, dt)?;
        let n = state.x.len();
        size_state(&mut self.next, n);
        self.target.resize(n, [T::ZERO; N]);
        self.anchor.resize(n, [T::ZERO; N]);
        let bdf2 = self.method == Method::Bdf2 && self.has_history(model.id(), state, dt);
        // `h` is the step of the incremental potential, `anchor` the position the step's
        // velocity is measured from: `v_{n+1} = (x_{n+1} − anchor) / h`.
        let h = if bdf2 {
            T::from_f64(2.0 / 3.0) * dt
        } else {
            dt
        };
        if bdf2 {
            let prev = &self.previous;
            let (four, one) = (T::from_f64(4.0 / 3.0), T::from_f64(1.0 / 3.0));
            for i in 0..n {
                for d in 0..N {
                    self.anchor[i][d] = four * state.x[i][d] - one * prev.x[i][d];
                    let v = four * state.v[i][d] - one * prev.v[i][d];
                    self.target[i][d] = self.anchor[i][d] + h * v;
                }
            }
        } else {
            self.anchor.copy_from_slice(&state.x);
            for i in 0..n {
                self.target[i] = core::array::from_fn(|d| state.x[i][d] + h * state.v[i][d]);
            }
        }
        // The first guess: the target (inertia alone), or `x_n` for the linearised step, whose
        // one Newton step from there is the Baraff–Witkin step. Pinned nodes held in place,
        // those on paths put on them at the new time.
        let next = &mut self.next;
        next.t = state.t + dt;
        next.v.copy_from_slice(&state.v);
        if self.method == Method::Linearised {
            next.x.copy_from_slice(&state.x);
        } else {
            next.x.copy_from_slice(&self.target);
        }
        for &i in model.pinned() {
            next.x[i] = state.x[i];
        }
        model.constrain(next, dt)?;
        let inc = Increment {
            t: next.t,
            a: T::ONE / (h * h),
            target: &self.target,
            b: model.loads().damping / h,
            anchor: &self.anchor,
            regularise: false,
            single_step: self.method == Method::Linearised,
        };
        let report = self
            .newton
            .minimise(model, &inc, &mut next.x, &self.options)
            .map_err(|e| in_step(e, model, &next.x, state.t, dt))?;
        for i in 0..n {
            if model.is_free(i) {
                next.v[i] = core::array::from_fn(|d| (next.x[i][d] - self.anchor[i][d]) / h);
            }
        }
        if self.method == Method::Bdf2 {
            self.saved.clone_from(state);
        }
        commit(model, state, next, dt)?;
        self.last = Some(report);
        if self.method == Method::Bdf2 {
            // The state this step started from is the previous one of the next step.
            core::mem::swap(&mut self.previous, &mut self.saved);
            self.previous_dt = Some((model.id(), dt));
            self.current.clone_from(state);
        }
        Ok(())
    }
}

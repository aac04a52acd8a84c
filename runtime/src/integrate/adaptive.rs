//! Adaptive time stepping by step doubling, around any [`Integrator`] of a declared order.
//! The method is described at [`Adaptive`].

use super::{check_step, Integrator};
use crate::error::{Error, Result, StatePart};
use crate::model::{Model, State};
use crate::real::Real;

/// The tolerance on one part of the state: a component's error estimate `e` of a value `y`
/// counts as `|e| / (atol + rtol · |y|)`, passing at most 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance<T> {
    /// Relative tolerance.
    pub rtol: T,
    /// Absolute tolerance.
    pub atol: T,
}

impl<T: Real> Tolerance<T> {
    /// A relative and an absolute tolerance.
    pub fn new(rtol: T, atol: T) -> Self {
        Self { rtol, atol }
    }

    /// Fails unless both are finite and non-negative and not both zero.
    pub fn check(&self, part: StatePart) -> Result<()> {
        let ok = |v: T| v.is_finite() && v >= T::ZERO;
        if ok(self.rtol) && ok(self.atol) && (self.rtol > T::ZERO || self.atol > T::ZERO) {
            Ok(())
        } else {
            Err(Error::BadTolerance {
                part,
                rtol: self.rtol.to_f64(),
                atol: self.atol.to_f64(),
            })
        }
    }
}

/// What one call of [`Adaptive::advance`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveReport<T> {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected tries (a trial step that blew up included).
    pub rejected: usize,
    /// Steps of the wrapped integrator, trial steps of rejected tries included (three per
    /// try, fewer where a trial failed).
    pub integrator_steps: usize,
    /// The smallest and largest accepted step (the last step, shortened to land on the end,
    /// included); 0 where no step was taken.
    pub dt_min_used: T,
    pub dt_max_used: T,
    /// The last accepted step; 0 where no step was taken.
    pub last_dt: T,
    /// The step the next call starts with ([`Adaptive::suggested_dt`]).
    pub next_dt: T,
    /// The largest scaled error estimate of the accepted steps (at most 1).
    pub max_error: T,
}

impl<T: Real> AdaptiveReport<T> {
    fn empty(next_dt: T) -> Self {
        Self {
            accepted: 0,
            rejected: 0,
            integrator_steps: 0,
            dt_min_used: T::ZERO,
            dt_max_used: T::ZERO,
            last_dt: T::ZERO,
            next_dt,
            max_error: T::ZERO,
        }
    }
}

/// The scaled error of a try, and where it is largest.
#[derive(Clone, Copy, Debug)]
struct Estimate {
    /// Infinite where the trial step failed.
    error: f64,
    part: StatePart,
    node: usize,
    component: usize,
}

/// Adaptive steps by step doubling around the integrator `I` of order `order`.
///
/// A try from the state at `t` with step `h` takes one step of `h` (`x₁`) and two of `h/2`
/// (`x₂`) with the wrapped integrator. For a method of order `p` the local error of `x₂` is
/// estimated as `(x₂ − x₁) / (2^p − 1)`, and measured in the scaled max norm
///
/// ```text
/// err = max over free nodes of Q, components d, positions and velocities of
///       |est_d| / (atol + rtol · max(|y_d(t)|, |y_d(t + h)|))
/// ```
///
/// with one `(rtol, atol)` pair for positions and one for velocities ([`Tolerance`]). The try
/// is accepted when `err ≤ 1`: the state becomes `x₂` (the more accurate of the two, not
/// extrapolated unless [`Adaptive::extrapolate`] asks for it: extrapolation raises the order
/// by one but loses properties of the method such as symplecticity, and the estimate then
/// bounds the error of `x₂`, not of the state kept). Otherwise the try is rejected and
/// retried from the unchanged state with a smaller step. Either way the next step is
/// `h · safety · err^(−1/(p+1))`, the factor clamped to `[shrink_limit, growth_limit]`
/// (no growth right after a rejection), and `h` to `[dt_min, dt_max]`.
///
/// A trial step the integrator refuses as blowing up ([`Error::NonFiniteStep`],
/// [`Error::StepEnergy`]) counts as a rejection with the largest shrink; a try rejected at
/// `dt_min` fails with [`Error::ToleranceNotMet`], one rejected more than
/// `max_rejections` times in a row with [`Error::TooManyRejections`]; every other error of
/// the integrator (a bad input) is returned as it is. On failure the state is the last
/// accepted one. Nothing about the wrapped integrator is assumed beyond the trait and its
/// order: it may be explicit or implicit, and keep caches keyed on the state it is given.
///
/// The tolerance bounds the error of each step (per step, not per unit time). The global
/// error is about the sum of the steps' errors as the flow carries them, so it grows with
/// the number of steps and falls like `tol^(p/(p+1))`, not like `tol`: on a harmonic
/// oscillator the tests measure about 0.3–0.4 × steps × tol. With extrapolation the state
/// kept is one order better than the estimate, and there the global error stays within a
/// few tolerances.
///
/// A try costs three steps of the wrapped integrator; the second half step ends on the
/// step's end time itself, so that an integrator caching forces by state (velocity Verlet)
/// finds the accepted state's for the next try's single step. A step below the resolution
/// of `t` (a half step would not advance it: only a last step of a few ulps can be that
/// short) is taken once, without an estimate.
///
/// The trial states live in the struct, so that after the first step nothing is allocated
/// (if the wrapped integrator allocates nothing either).
///
/// Options are set builder-style and checked when a call starts ([`Adaptive::check`]):
///
/// | option | default |
/// |---|---|
/// | [`tolerance`](Adaptive::tolerance) (positions and velocities) | `rtol = atol = 1e-6` |
/// | [`safety`](Adaptive::safety) | 0.9 |
/// | [`step_factor_limits`](Adaptive::step_factor_limits) | ×0.2 .. ×5 |
/// | [`dt_min`](Adaptive::dt_min) | 0 (down to the resolution of `t`) |
/// | [`dt_max`](Adaptive::dt_max) | the largest finite value |
/// | [`max_rejections`](Adaptive::max_rejections) (in a row) | 50 |
/// | [`extrapolate`](Adaptive::extrapolate) | no |
///
/// As an [`Integrator`], `step(model, state, dt)` advances adaptively to exactly
/// `state.t + dt` (as many adaptive steps as that takes) and, on failure, restores the state
/// it was given, as the trait promises.
#[derive(Clone, Debug)]
pub struct Adaptive<I, T, const N: usize> {
    integrator: I,
    order: u32,
    position: Tolerance<T>,
    velocity: Tolerance<T>,
    safety: T,
    shrink_limit: T,
    growth_limit: T,
    dt_min: T,
    dt_max: T,
    max_rejections: usize,
    extrapolate: bool,
    /// The step the next call starts with, from the last accepted step.
    next_dt: Option<T>,
    /// The try's single step and its two half steps.
    one: State<T, N>,
    two: State<T, N>,
    /// The state a call of `Integrator::step` started from, restored on failure.
    start: State<T, N>,
    report: AdaptiveReport<T>,
}

impl<I, T: Real, const N: usize> Adaptive<I, T, N> {
    /// Wraps `integrator`, a method of order `order` (RK4: 4, velocity Verlet: 2, symplectic
    /// Euler: 1), with the default options.
    pub fn new(integrator: I, order: u32) -> Self {
        let empty = || State {
            t: T::ZERO,
            x: Vec::new(),
            v: Vec::new(),
        };
        let tol = Tolerance::new(T::from_f64(1e-6), T::from_f64(1e-6));
        Self {
            integrator,
            order,
            position: tol,
            velocity: tol,
            safety: T::from_f64(0.9),
            shrink_limit: T::from_f64(0.2),
            growth_limit: T::from_f64(5.0),
            dt_min: T::ZERO,
            dt_max: T::MAX,
            max_rejections: 50,
            extrapolate: false,
            next_dt: None,
            one: empty(),
            two: empty(),
            start: empty(),
            report: AdaptiveReport::empty(T::ZERO),
        }
    }

    /// The same relative and absolute tolerance on positions and velocities.
    pub fn tolerance(self, rtol: T, atol: T) -> Self {
        self.position_tolerance(rtol, atol)
            .velocity_tolerance(rtol, atol)
    }

    /// The tolerance on positions.
    pub fn position_tolerance(mut self, rtol: T, atol: T) -> Self {
        self.position = Tolerance::new(rtol, atol);
        self
    }

    /// The tolerance on velocities.
    pub fn velocity_tolerance(mut self, rtol: T, atol: T) -> Self {
        self.velocity = Tolerance::new(rtol, atol);
        self
    }

    /// The safety factor on the optimal step, in (0, 1].
    pub fn safety(mut self, safety: T) -> Self {
        self.safety = safety;
        self
    }

    /// The limits of the factor from one step to the next: `shrink` in (0, 1), `growth` ≥ 1.
    pub fn step_factor_limits(mut self, shrink: T, growth: T) -> Self {
        self.shrink_limit = shrink;
        self.growth_limit = growth;
        self
    }

    /// The smallest step a rejection may shrink to (finite, ≥ 0); a try rejected there fails.
    /// The last step of [`Adaptive::advance`], shortened to land on the end, may be smaller.
    pub fn dt_min(mut self, dt_min: T) -> Self {
        self.dt_min = dt_min;
        self
    }

    /// The largest step (positive, ≥ `dt_min`).
    pub fn dt_max(mut self, dt_max: T) -> Self {
        self.dt_max = dt_max;
        self
    }

    /// How many tries of one step may be rejected in a row before the step fails.
    pub fn max_rejections(mut self, n: usize) -> Self {
        self.max_rejections = n;
        self
    }

    /// Whether an accepted step keeps the Richardson extrapolation `x₂ + (x₂ − x₁)/(2^p − 1)`
    /// (at free nodes) instead of `x₂`.
    pub fn extrapolate(mut self, on: bool) -> Self {
        self.extrapolate = on;
        self
    }

    /// The wrapped integrator.
    pub fn integrator(&self) -> &I {
        &self.integrator
    }

    /// The wrapped integrator, mutably.
    pub fn integrator_mut(&mut self) -> &mut I {
        &mut self.integrator
    }

    /// Unwraps the integrator.
    pub fn into_inner(self) -> I {
        self.integrator
    }

    /// The declared order.
    pub fn order(&self) -> u32 {
        self.order
    }

    /// The step the next call starts with (from the last accepted step), if any.
    pub fn suggested_dt(&self) -> Option<T> {
        self.next_dt
    }

    /// Sets (or, with `None`, forgets) the step the next call starts with.
    pub fn set_suggested_dt(&mut self, dt: Option<T>) {
        self.next_dt = dt;
    }

    /// What the last call of [`Adaptive::advance`] (or `step`) did, up to its error if it
    /// failed.
    pub fn last_report(&self) -> &AdaptiveReport<T> {
        &self.report
    }

    /// Checks every option: the tolerances ([`Error::BadTolerance`]), the order (1 to 16),
    /// safety, factor limits and step bounds ([`Error::BadParameter`]).
    pub fn check(&self) -> Result<()> {
        self.position.check(StatePart::Position)?;
        self.velocity.check(StatePart::Velocity)?;
        let bad = |what, value: f64, extra| Err(Error::BadParameter { what, value, extra });
        if !(1..=16).contains(&self.order) {
            return bad(
                "the adaptive step's order",
                self.order as f64,
                " and between 1 and 16",
            );
        }
        let s = self.safety;
        if !(s.is_finite() && s > T::ZERO && s <= T::ONE) {
            return bad("the adaptive safety factor", s.to_f64(), " and in (0, 1]");
        }
        let s = self.shrink_limit;
        if !(s.is_finite() && s > T::ZERO && s < T::ONE) {
            return bad("the adaptive shrink limit", s.to_f64(), " and in (0, 1)");
        }
        let g = self.growth_limit;
        if !(g.is_finite() && g >= T::ONE) {
            return bad("the adaptive growth limit", g.to_f64(), " and at least 1");
        }
        let d = self.dt_min;
        if !(d.is_finite() && d >= T::ZERO) {
            return bad("dt_min", d.to_f64(), " and non-negative");
        }
        let d = self.dt_max;
        if !(d.is_finite() && d > T::ZERO && d >= self.dt_min) {
            return bad("dt_max", d.to_f64(), ", positive and at least dt_min");
        }
        Ok(())
    }

    /// `2^p − 1`, the factor between the two results' difference and `x₂`'s error.
    fn denominator(&self) -> T {
        T::from_f64(((1u64 << self.order) - 1) as f64)
    }

    /// The step factor the controller picks for a scaled error `err` (unclamped).
    fn optimal_factor(&self, err: T) -> T {
        if err > T::ZERO {
            self.safety * err.powf(-T::ONE / T::from_f64(f64::from(self.order) + 1.0))
        } else {
            T::MAX
        }
    }

    fn clamp_factor(&self, f: T) -> T {
        f.max(self.shrink_limit).min(self.growth_limit)
    }

    fn clamp_dt(&self, dt: T) -> T {
        dt.max(self.dt_min).min(self.dt_max)
    }

    /// Advances `state` to exactly `t_end` in adaptive steps, the last one shortened to land
    /// there (or stretched by up to 1% to avoid a sliver). The first try uses the step the
    /// last accepted step suggested ([`Adaptive::suggested_dt`]), or `dt_first` if there is
    /// none; every call leaves a suggestion for the next, so successive calls continue
    /// smoothly.
    ///
    /// Fails on bad options ([`Adaptive::check`]), a bad state, `dt_first` or `t_end`
    /// ([`Error::BadTimeStep`], [`Error::BadEndTime`]) and on a step that cannot meet the
    /// tolerance ([`Error::ToleranceNotMet`], [`Error::TooManyRejections`]), and with the
    /// wrapped integrator's error where that is not a trial step blowing up; the state is
    /// then the last accepted one (the one it was given, on a bad input).
    pub fn advance<const M: usize>(
        &mut self,
        model: &Model<T, M, N>,
        state: &mut State<T, N>,
        t_end: T,
        dt_first: T,
    ) -> Result<AdaptiveReport<T>>
    where
        I: Integrator<T, M, N>,
    {
        self.check()?;
        model.check_state(state)?;
        if !(t_end.is_finite() && t_end >= state.t) {
            return Err(Error::BadEndTime {
                t: state.t.to_f64(),
                t_end: t_end.to_f64(),
            });
        }
        if !(dt_first.is_finite() && dt_first > T::ZERO) {
            return Err(Error::BadTimeStep {
                dt: dt_first.to_f64(),
            });
        }
        let mut dt = self.clamp_dt(self.next_dt.unwrap_or(dt_first));
        self.report = AdaptiveReport::empty(dt);
        while state.t < t_end {
            dt = self.one_step(model, state, t_end, dt)?;
            self.next_dt = Some(dt);
            self.report.next_dt = dt;
        }
        Ok(self.report)
    }

    /// One accepted step from `state` towards `t_end`, starting with a try of `dt`; returns
    /// the step to try next.
    fn one_step<const M: usize>(
        &mut self,
        model: &Model<T, M, N>,
        state: &mut State<T, N>,
        t_end: T,
        mut dt: T,
    ) -> Result<T>
    where
        I: Integrator<T, M, N>,
    {
        let mut rejections = 0;
        loop {
            let remaining = t_end - state.t;
            let lands = remaining <= dt
                || (remaining <= dt * T::from_f64(1.01) && remaining <= self.dt_max);
            let (h, t_new) = if lands {
                (remaining, t_end)
            } else {
                (dt, state.t + dt)
            };
            let mut est = self.trial(model, state, h, t_new)?;
            if est.error <= 1.0 && self.extrapolate && !self.extrapolated(model) {
                est.error = f64::INFINITY;
            }
            if est.error <= 1.0 {
                let err = T::from_f64(est.error);
                core::mem::swap(state, &mut self.two);
                state.t = t_new;
                let r = &mut self.report;
                if r.accepted == 0 {
                    r.dt_min_used = h;
                    r.dt_max_used = h;
                }
                r.accepted += 1;
                r.dt_min_used = r.dt_min_used.min(h);
                r.dt_max_used = r.dt_max_used.max(h);
                r.last_dt = h;
                r.max_error = r.max_error.max(err);
                let optimal = self.optimal_factor(err);
                let mut factor = self.clamp_factor(optimal);
                if rejections > 0 {
                    factor = factor.min(T::ONE);
                }
                let mut next = h * factor;
                if lands && h < dt {
                    // A step shortened to land: keep the step the controller was on, unless
                    // the error says even that is too long.
                    let bound = if optimal < T::MAX / h {
                        h * optimal
                    } else {
                        dt
                    };
                    next = next.max(dt.min(bound));
                }
                return Ok(self.clamp_dt(next));
            }
            self.report.rejected += 1;
            rejections += 1;
            let factor = if est.error.is_finite() {
                self.clamp_factor(self.optimal_factor(T::from_f64(est.error)))
                    .min(T::ONE)
            } else {
                self.shrink_limit
            };
            let shrunk = (h * factor).max(self.dt_min);
            // At the floor: no smaller step allowed, or none whose half step advances t.
            let floor = h <= self.dt_min || state.t + T::HALF * shrunk == state.t;
            if floor || rejections > self.max_rejections {
                return Err(self.failure(&est, state.t, h, floor, rejections));
            }
            dt = shrunk;
        }
    }

    /// The error of a step whose last try (from `t` by `h`, rejected with estimate `e`) was
    /// at the floor of the step or the last one allowed.
    fn failure(&self, e: &Estimate, t: T, h: T, floor: bool, rejections: usize) -> Error {
        if floor {
            Error::ToleranceNotMet {
                t: t.to_f64(),
                dt: h.to_f64(),
                dt_min: self.dt_min.to_f64(),
                error: e.error,
                part: e.part,
                node: e.node,
                component: e.component,
            }
        } else {
            Error::TooManyRejections {
                t: t.to_f64(),
                dt: h.to_f64(),
                rejections,
                error: e.error,
                part: e.part,
                node: e.node,
                component: e.component,
            }
        }
    }

    /// One try from `state` by `h` to `t_new`: `x₁` into `one`, `x₂` into `two`, and the
    /// scaled error estimate. A trial step that blows up gives an infinite estimate; any
    /// other error of the integrator is returned.
    fn trial<const M: usize>(
        &mut self,
        model: &Model<T, M, N>,
        state: &State<T, N>,
        h: T,
        t_new: T,
    ) -> Result<Estimate>
    where
        I: Integrator<T, M, N>,
    {
        let half = T::HALF * h;
        if state.t + half == state.t || state.t + half >= t_new {
            // Below the resolution of t no half step advances: take the step without an
            // estimate (its error is that of a step of a few ulps of t).
            copy_state(&mut self.two, state);
            self.report.integrator_steps += 1;
            if let Err(e) = self.integrator.step(model, &mut self.two, h) {
                return blown_up(e);
            }
            copy_state(&mut self.one, &self.two);
            return Ok(Estimate {
                error: 0.0,
                part: StatePart::Position,
                node: 0,
                component: 0,
            });
        }
        copy_state(&mut self.one, state);
        self.report.integrator_steps += 1;
        if let Err(e) = self.integrator.step(model, &mut self.one, h) {
            return blown_up(e);
        }
        copy_state(&mut self.two, state);
        // The second half step ends on `t_new` itself (the difference is exact for t ≥ 0),
        // so that the state kept is the one the integrator last saw.
        for _ in 0..2 {
            self.report.integrator_steps += 1;
            let dt = if self.two.t == state.t {
                half
            } else {
                t_new - self.two.t
            };
            if let Err(e) = self.integrator.step(model, &mut self.two, dt) {
                return blown_up(e);
            }
        }
        self.one.t = t_new;
        self.two.t = t_new;
        Ok(self.estimate(model, state))
    }

    /// The scaled max norm of `(x₂ − x₁) / (2^p − 1)` over the free nodes of Q.
    fn estimate<const M: usize>(&self, model: &Model<T, M, N>, state: &State<T, N>) -> Estimate {
        let denominator = self.denominator();
        let mut worst = Estimate {
            error: 0.0,
            part: StatePart::Position,
            node: 0,
            component: 0,
        };
        let mut worst_t = T::ZERO;
        for (part, tol, before, one, two) in [
            (
                StatePart::Position,
                self.position,
                &state.x,
                &self.one.x,
                &self.two.x,
            ),
            (
                StatePart::Velocity,
                self.velocity,
                &state.v,
                &self.one.v,
                &self.two.v,
            ),
        ] {
            for i in model.grid().nodes() {
                if !model.is_free(i) {
                    continue;
                }
                for d in 0..N {
                    let e = (two[i][d] - one[i][d]).abs() / denominator;
                    if e == T::ZERO {
                        continue;
                    }
                    let scale = tol.atol + tol.rtol * before[i][d].abs().max(two[i][d].abs());
                    let r = e / scale;
                    // An infinite ratio (a zero scale) wins too; no ratio is NaN, as the
                    // states are finite and `e > 0`.
                    if r > worst_t {
                        worst_t = r;
                        worst = Estimate {
                            error: if r.is_finite() {
                                r.to_f64()
                            } else {
                                f64::INFINITY
                            },
                            part,
                            node: i,
                            component: d,
                        };
                    }
                }
            }
        }
        worst
    }

    /// Replaces `x₂` by its Richardson extrapolation at the free nodes; false (leaving a
    /// state that must not be kept) where that is not finite.
    fn extrapolated<const M: usize>(&mut self, model: &Model<T, M, N>) -> bool {
        let denominator = self.denominator();
        let mut finite = true;
        for (one, two) in [
            (&self.one.x, &mut self.two.x),
            (&self.one.v, &mut self.two.v),
        ] {
            for i in model.grid().nodes() {
                if !model.is_free(i) {
                    continue;
                }
                for d in 0..N {
                    let y = two[i][d];
                    two[i][d] = y + (y - one[i][d]) / denominator;
                    finite &= two[i][d].is_finite();
                }
            }
        }
        finite
    }
}

/// A trial step's error: a step that blows up, or an implicit step whose Newton solve does
/// not converge, is an infinite estimate (a shorter step is the remedy for both), located
/// where the integrator says; every other error is returned.
fn blown_up(e: Error) -> Result<Estimate> {
    match e {
        Error::NonFiniteStep {
            part,
            node,
            component,
            ..
        } => Ok(Estimate {
            error: f64::INFINITY,
            part,
            node,
            component,
        }),
        Error::StepEnergy {
            node, component, ..
        } => Ok(Estimate {
            error: f64::INFINITY,
            part: StatePart::Position,
            node,
            component,
        }),
        Error::NewtonNotConverged { .. }
        | Error::NewtonStalled { .. }
        | Error::LineSearchFailed { .. }
        | Error::LinearSolve { .. } => Ok(Estimate {
            error: f64::INFINITY,
            part: StatePart::Position,
            node: 0,
            component: 0,
        }),
        e => Err(e),
    }
}

/// `dst = src`, reusing `dst`'s buffers.
fn copy_state<T: Real, const N: usize>(dst: &mut State<T, N>, src: &State<T, N>) {
    dst.t = src.t;
    dst.x.clone_from(&src.x);
    dst.v.clone_from(&src.v);
}

impl<I, T: Real, const M: usize, const N: usize> Integrator<T, M, N> for Adaptive<I, T, N>
where
    I: Integrator<T, M, N>,
{
    fn name(&self) -> &'static str {
        "adaptive (step doubling)"
    }

    /// Advances adaptively to exactly `state.t + dt` ([`Adaptive::advance`] with `dt` as the
    /// first try where there is no suggestion); on failure the state is the one given.
    fn step(&mut self, model: &Model<T, M, N>, state: &mut State<T, N>, dt: T) -> Result<()> {
        check_step(model, state, dt)?;
        copy_state(&mut self.start, state);
        let t_end = state.t + dt;
        match self.advance(model, state, t_end, dt) {
            Ok(_) => Ok(()),
            Err(e) => {
                core::mem::swap(state, &mut self.start);
                Err(e)
            }
        }
    }
}

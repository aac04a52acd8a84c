//! Work–precision measurement: how much accuracy a run buys for its cost.
//!
//! A [`Sweep`] runs one body, built afresh in each precision by a [`ModelFactory`], with every
//! chosen integrator, time step and precision to the same final time, and compares the final
//! positions with a reference solution (f64 RK4 at a much smaller step). The result is a
//! [`WorkPrecision`] table: cost (steps, force evaluations, Hessian assemblies, wall time)
//! against error. Explicit and implicit integrators may run at steps of their own
//! ([`Sweep::dts_for`]): a stiff body's explicit steps are bounded by its stability limit,
//! its implicit ones by the accuracy wanted.

use std::fmt;
use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::assemble::Projection;
use crate::error::{Error, Result};
use crate::integrate::{Implicit, Integrator, Rk4, SymplecticEuler, VelocityVerlet};
use crate::jet::{Flux, Jet};
use crate::model::{Model, ModelBuilder, State};
use crate::potential::{CoefficientError, Potential, Slot, TermInfo};
use crate::real::Real;

/// Builds the same body in any precision, so that f64 and f32 runs start from one description.
pub trait ModelFactory<const M: usize, const N: usize> {
    /// The body, not yet built: the sweep may add a zero-energy probe before building (it
    /// counts force evaluations without changing the motion).
    fn builder<T: Real>(&self) -> Result<ModelBuilder<T, M, N>>;

    /// The state every run starts from; the body at rest unless overridden.
    fn initial_state<T: Real>(&self, model: &Model<T, M, N>) -> State<T, N> {
        model.rest_state()
    }
}

/// The integrators a sweep can run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum IntegratorKind {
    SymplecticEuler,
    VelocityVerlet,
    Rk4,
    /// [`Implicit::backward_euler`]: Newton's method to its default tolerance each step.
    BackwardEuler,
    /// [`Implicit::linearised`] (Baraff–Witkin): one Newton step a step.
    LinearisedBackwardEuler,
    /// [`Implicit::bdf2`].
    Bdf2,
}

impl IntegratorKind {
    /// The explicit kinds, cheapest step first.
    pub const EXPLICIT: [IntegratorKind; 3] = [
        IntegratorKind::SymplecticEuler,
        IntegratorKind::VelocityVerlet,
        IntegratorKind::Rk4,
    ];

    /// The implicit kinds, each step a minimisation by Newton's method ([`Implicit`]).
    pub const IMPLICIT: [IntegratorKind; 3] = [
        IntegratorKind::BackwardEuler,
        IntegratorKind::LinearisedBackwardEuler,
        IntegratorKind::Bdf2,
    ];

    /// Every kind, the explicit ones first.
    pub const ALL: [IntegratorKind; 6] = [
        IntegratorKind::SymplecticEuler,
        IntegratorKind::VelocityVerlet,
        IntegratorKind::Rk4,
        IntegratorKind::BackwardEuler,
        IntegratorKind::LinearisedBackwardEuler,
        IntegratorKind::Bdf2,
    ];

    /// The integrator of this kind, with buffers sized for `model` (implicit ones with the
    /// default [`crate::NewtonOptions`] and step halving).
    pub fn build<T: Real, const M: usize, const N: usize>(
        self,
        model: &Model<T, M, N>,
    ) -> Box<dyn Integrator<T, M, N>> {
        match self {
            IntegratorKind::SymplecticEuler => Box::new(SymplecticEuler::new(model)),
            IntegratorKind::VelocityVerlet => Box::new(VelocityVerlet::new(model)),
            IntegratorKind::Rk4 => Box::new(Rk4::new(model)),
            IntegratorKind::BackwardEuler => Box::new(Implicit::backward_euler(model)),
            IntegratorKind::LinearisedBackwardEuler => Box::new(Implicit::linearised(model)),
            IntegratorKind::Bdf2 => Box::new(Implicit::bdf2(model)),
        }
    }

    /// The method's global order of accuracy in `dt` (what a measured error should show).
    pub fn order(self) -> u32 {
        match self {
            IntegratorKind::SymplecticEuler => 1,
            IntegratorKind::VelocityVerlet => 2,
            IntegratorKind::Rk4 => 4,
            IntegratorKind::BackwardEuler => 1,
            IntegratorKind::LinearisedBackwardEuler => 1,
            IntegratorKind::Bdf2 => 2,
        }
    }

    /// Whether each step solves a nonlinear system (and so assembles Hessians).
    pub fn is_implicit(self) -> bool {
        Self::IMPLICIT.contains(&self)
    }

    /// A short name for tables and plots.
    pub fn name(self) -> &'static str {
        match self {
            IntegratorKind::SymplecticEuler => "symplectic Euler",
            IntegratorKind::VelocityVerlet => "velocity Verlet",
            IntegratorKind::Rk4 => "RK4",
            IntegratorKind::BackwardEuler => "backward Euler",
            IntegratorKind::LinearisedBackwardEuler => "linearised backward Euler",
            IntegratorKind::Bdf2 => "BDF2",
        }
    }
}

impl fmt::Display for IntegratorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The scalar type a run computes in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Precision {
    F64,
    F32,
}

impl fmt::Display for Precision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        })
    }
}

/// Which runs to make: integrators × time steps × precisions, each to `final_time`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    pub final_time: f64,
    pub dts: Vec<f64>,
    /// Steps of their own for some integrators, in place of `dts` (see [`Sweep::dts_for`]).
    pub dts_by_integrator: Vec<(IntegratorKind, Vec<f64>)>,
    pub integrators: Vec<IntegratorKind>,
    pub precisions: Vec<Precision>,
    /// The reference step is the smallest of `dts` divided by this.
    pub reference_refinement: usize,
}

impl Sweep {
    /// Every integrator in f64 and f32 at each of `dts`, with a reference step 8 times smaller
    /// than the smallest of the sweep: RK4's own error at that step is then 8⁴ ≈ 4000 times
    /// below the smallest RK4 error in the table.
    pub fn new(final_time: f64, dts: impl Into<Vec<f64>>) -> Self {
        Self {
            final_time,
            dts: dts.into(),
            dts_by_integrator: Vec::new(),
            integrators: IntegratorKind::ALL.to_vec(),
            precisions: vec![Precision::F64, Precision::F32],
            reference_refinement: 8,
        }
    }

    /// Only these integrators.
    pub fn integrators(mut self, kinds: impl Into<Vec<IntegratorKind>>) -> Self {
        self.integrators = kinds.into();
        self
    }

    /// These time steps for `kinds` instead of the sweep's `dts` (a later call for a kind
    /// replaces an earlier one): implicit integrators at frame-rate steps, say, where the
    /// explicit ones need steps below the stability limit.
    pub fn dts_for(
        mut self,
        kinds: impl IntoIterator<Item = IntegratorKind>,
        dts: impl Into<Vec<f64>>,
    ) -> Self {
        let dts = dts.into();
        for kind in kinds {
            self.dts_by_integrator.retain(|(k, _)| *k != kind);
            self.dts_by_integrator.push((kind, dts.clone()));
        }
        self
    }

    /// The time steps `kind` runs at.
    pub fn dts_of(&self, kind: IntegratorKind) -> &[f64] {
        self.dts_by_integrator
            .iter()
            .find(|(k, _)| *k == kind)
            .map_or(&self.dts, |(_, dts)| dts)
    }

    /// Only these precisions.
    pub fn precisions(mut self, precisions: impl Into<Vec<Precision>>) -> Self {
        self.precisions = precisions.into();
        self
    }

    /// Another reference refinement (at least 1).
    pub fn reference_refinement(mut self, k: usize) -> Self {
        self.reference_refinement = k;
        self
    }

    fn check(&self) -> Result<()> {
        let t = self.final_time;
        if !(t.is_finite() && t > 0.0) {
            return Err(Error::BadParameter {
                what: "final time",
                value: t,
                extra: " and positive",
            });
        }
        let dts = self.integrators.iter().map(|&k| self.dts_of(k));
        for (what, len) in [
            (
                "number of time steps to try",
                dts.clone()
                    .map(<[f64]>::len)
                    .min()
                    .unwrap_or(self.dts.len()),
            ),
            ("number of integrators to try", self.integrators.len()),
            ("number of precisions to try", self.precisions.len()),
            ("reference refinement", self.reference_refinement),
        ] {
            if len == 0 {
                return Err(Error::BadParameter {
                    what,
                    value: 0.0,
                    extra: " and positive",
                });
            }
        }
        if let Some(&dt) = dts.flatten().find(|dt| !(dt.is_finite() && **dt > 0.0)) {
            return Err(Error::BadTimeStep { dt });
        }
        Ok(())
    }

    /// The smallest time step of any run of the sweep.
    fn smallest_dt(&self) -> f64 {
        self.integrators
            .iter()
            .flat_map(|&k| self.dts_of(k))
            .copied()
            .fold(f64::INFINITY, f64::min)
    }

    /// Makes every run and the reference, and tabulates them.
    pub fn run<const M: usize, const N: usize>(
        &self,
        factory: &impl ModelFactory<M, N>,
    ) -> Result<WorkPrecision> {
        self.check()?;
        let reference_dt = self.smallest_dt() / self.reference_refinement as f64;

        // The reference, and a Richardson check of it: RK4's error at `h` is about
        // |x(h) - x(2h)| / (2⁴ - 1).
        let model = factory.builder::<f64>()?.build()?;
        let rk4 = IntegratorKind::Rk4;
        let mut reference = Trajectory::run(&model, factory, rk4, self, reference_dt)?;
        if let Some(e) = reference.failure.take() {
            // Nothing can be measured against a reference that blew up.
            return Err(e);
        }
        let coarse = Trajectory::run(&model, factory, rk4, self, 2.0 * reference_dt)?;
        let reference_error = max_distance(&model, &coarse.x, &reference.x) / 15.0;
        let at_end = State {
            t: self.final_time,
            x: reference.x,
            v: reference.v,
        };
        let energy_scale = reference
            .energy_start
            .abs()
            .max(model.kinetic_energy(&at_end)?);
        let reference = Reference {
            model,
            x: at_end.x,
            energy_scale,
        };

        let mut runs = Vec::new();
        for &precision in &self.precisions {
            match precision {
                Precision::F64 => {
                    self.runs_in::<f64, M, N>(factory, &reference, precision, &mut runs)?
                }
                Precision::F32 => {
                    self.runs_in::<f32, M, N>(factory, &reference, precision, &mut runs)?
                }
            }
        }
        Ok(WorkPrecision {
            final_time: self.final_time,
            reference_dt: self.final_time / steps_to(self.final_time, reference_dt) as f64,
            reference_error,
            runs,
        })
    }

    fn runs_in<T: Real, const M: usize, const N: usize>(
        &self,
        factory: &impl ModelFactory<M, N>,
        reference: &Reference<M, N>,
        precision: Precision,
        runs: &mut Vec<Run>,
    ) -> Result<()> {
        let model = factory.builder::<T>()?.build()?;
        let probe = Probe::default();
        let counted = factory.builder::<T>()?.potential(probe.clone()).build()?;
        for &integrator in &self.integrators {
            for &dt in self.dts_of(integrator) {
                // An implicit step's cost depends on its Newton iterations, so its run is
                // counted as it goes, on the model with the probe: the probe adds exact zeros
                // to forces, energies and Hessians (the same iterations), and its cost, a few
                // per cent of a Newton iteration's, is in the wall time. An explicit run is
                // timed without it and counted over two steps.
                let (run, work) = if integrator.is_implicit() {
                    probe.counting(&counted, factory, |m| {
                        Trajectory::run(m, factory, integrator, self, dt)
                    })?
                } else {
                    let run = Trajectory::run(&model, factory, integrator, self, dt)?;
                    let work = probe.explicit(&counted, factory, integrator, dt, run.steps)?;
                    (run, work)
                };
                let d: Vec<f64> = distances(&reference.model, &run.x, &reference.x).collect();
                let scale = if reference.energy_scale > 0.0 {
                    reference.energy_scale
                } else {
                    1.0
                };
                runs.push(Run {
                    integrator,
                    precision,
                    dt: run.dt,
                    steps: run.steps,
                    force_evaluations: work.forces,
                    hessian_evaluations: work.hessians,
                    wall: run.wall,
                    max_error: d.iter().copied().fold(0.0, f64::max),
                    rms_error: (d.iter().map(|e| e * e).sum::<f64>() / d.len() as f64).sqrt(),
                    energy_drift: (run.energy_end - run.energy_start).abs() / scale,
                    failure: run.failure.as_ref().and_then(Failure::of),
                });
            }
        }
        Ok(())
    }
}

/// The solution every run is compared with.
struct Reference<const M: usize, const N: usize> {
    /// The body in f64, for its grid and masses.
    model: Model<f64, M, N>,
    x: Vec<[f64; N]>,
    /// What energy drifts are relative to: see [`Run::energy_drift`].
    energy_scale: f64,
}

/// What one run left: its final positions (in f64) and energies; `x` is empty if it blew up.
struct Trajectory<const N: usize> {
    /// Why the run stopped early, if it blew up.
    failure: Option<Error>,
    dt: f64,
    steps: usize,
    wall: Duration,
    x: Vec<[f64; N]>,
    v: Vec<[f64; N]>,
    energy_start: f64,
    energy_end: f64,
}

/// The whole number of steps that reaches `final_time` with a step no larger than `dt`, so that
/// every run of a sweep ends at the same time.
fn steps_to(final_time: f64, dt: f64) -> usize {
    ((final_time / dt) * (1.0 - 1e-12)).ceil().max(1.0) as usize
}

impl<const N: usize> Trajectory<N> {
    fn run<T: Real, const M: usize>(
        model: &Model<T, M, N>,
        factory: &impl ModelFactory<M, N>,
        kind: IntegratorKind,
        sweep: &Sweep,
        dt: f64,
    ) -> Result<Self> {
        let steps = steps_to(sweep.final_time, dt);
        let dt = sweep.final_time / steps as f64;
        let h = T::from_f64(dt);
        let mut state = factory.initial_state(model);
        let energy_start = model.total_energy(&state)?.to_f64();
        let mut integrator = kind.build(model);
        let start = Instant::now();
        let mut failure = None;
        for _ in 0..steps {
            match integrator.step(model, &mut state, h) {
                Ok(()) => {}
                // The step blew up, or its Newton solve failed even on halved steps: the
                // integrator cannot run at this dt, which is a result, not a failure of the
                // sweep.
                Err(e) if Failure::of(&e).is_some() => {
                    failure = Some(e);
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        let wall = start.elapsed();
        if failure.is_none() {
            failure = model.check_state(&state).err();
        }
        let widen = |a: &[[T; N]]| -> Vec<[f64; N]> {
            a.iter()
                .map(|p| core::array::from_fn(|d| p[d].to_f64()))
                .collect()
        };
        let energy_end = match model.total_energy(&state) {
            Ok(e) => e.to_f64(),
            // Finite but so large that the energy overflows: blown up as well.
            Err(e @ Error::NonFiniteEnergy { .. }) => {
                failure.get_or_insert(e);
                f64::INFINITY
            }
            Err(e) => return Err(e),
        };
        let (x, v, energy_end) = if failure.is_some() {
            (Vec::new(), Vec::new(), f64::INFINITY)
        } else {
            (widen(&state.x), widen(&state.v), energy_end)
        };
        Ok(Self {
            failure,
            dt,
            steps,
            wall,
            x,
            v,
            energy_start,
            energy_end,
        })
    }
}

/// The largest distance between corresponding nodes of Q; infinite if either run blew up.
fn max_distance<const M: usize, const N: usize>(
    model: &Model<f64, M, N>,
    a: &[[f64; N]],
    b: &[[f64; N]],
) -> f64 {
    distances(model, a, b).fold(0.0, f64::max)
}

fn distances<'a, const M: usize, const N: usize>(
    model: &'a Model<f64, M, N>,
    a: &'a [[f64; N]],
    b: &'a [[f64; N]],
) -> Box<dyn Iterator<Item = f64> + 'a> {
    if a.is_empty() || b.is_empty() {
        return Box::new(std::iter::once(f64::INFINITY));
    }
    Box::new(model.grid().nodes().map(move |i| {
        (0..N)
            .map(|d| (a[i][d] - b[i][d]).powi(2))
            .sum::<f64>()
            .sqrt()
    }))
}

/// A potential of zero energy whose only effect is to count how often its kernel runs: the
/// count of one force evaluation, taken once, turns kernel calls into force evaluations.
/// Its second variation, zero as well, counts the kernel calls of Hessian assemblies apart.
#[derive(Clone, Default)]
struct Probe {
    calls: Arc<AtomicUsize>,
    linear_calls: Arc<AtomicUsize>,
}

/// What one run cost in evaluations.
struct Work {
    forces: usize,
    hessians: usize,
}

static PROBE_TERMS: [TermInfo; 1] = [TermInfo {
    source: "0",
    outer: 0,
    inner: 0,
    constraints: &[],
    reads: &[Slot::Value],
    rest_reads: &[],
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for Probe {
    fn name(&self) -> &'static str {
        "force-evaluation probe"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &PROBE_TERMS
    }
    fn term_density(&self, _: usize, _: &[usize], _: &Jet<T, M, N>, _: &Jet<T, M, N>) -> T {
        T::ZERO
    }
    fn term_flux(
        &self,
        _: usize,
        _: &[usize],
        _: &Jet<T, M, N>,
        _: &Jet<T, M, N>,
        _: &mut Flux<T, M, N>,
    ) -> T {
        self.calls.fetch_add(1, Ordering::Relaxed);
        T::ZERO
    }
    // The provided central differences would call `term_flux` and count a Hessian's kernel
    // calls as force evaluations; the second variation of zero is zero.
    fn term_flux_linear(
        &self,
        _: usize,
        _: &[usize],
        _: &Jet<T, M, N>,
        _: &Jet<T, M, N>,
        _: &Jet<T, M, N>,
        _: &mut Flux<T, M, N>,
    ) -> T {
        self.linear_calls.fetch_add(1, Ordering::Relaxed);
        T::ZERO
    }
    fn euler_lagrange(&self) -> &'static str {
        "0"
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        "0"
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        Ok(())
    }
}

impl Probe {
    /// Kernel calls of one force evaluation and of one Hessian assembly on `model` (which
    /// holds this probe), to turn counts of calls into counts of evaluations.
    fn calls_per_evaluation<T: Real, const M: usize, const N: usize>(
        &self,
        model: &Model<T, M, N>,
        state: &State<T, N>,
    ) -> Result<(usize, usize)> {
        let mut force = vec![[T::ZERO; N]; state.x.len()];
        let (calls, linear) = self.counts();
        model.internal_force(&state.x, state.t, &mut force)?;
        model.hessian(&state.x, state.t, Projection::None)?;
        let (after, linear_after) = self.counts();
        Ok(((after - calls).max(1), (linear_after - linear).max(1)))
    }

    fn counts(&self) -> (usize, usize) {
        (
            self.calls.load(Ordering::Relaxed),
            self.linear_calls.load(Ordering::Relaxed),
        )
    }

    /// Force evaluations an explicit integrator of `kind` makes in `steps` steps of `dt`,
    /// counted over its first two steps on `model`: the first may pay for a start-up
    /// evaluation (Verlet's), every later one costs what the second did. Counting only two
    /// keeps the probe, and its atomic counter, out of the timed runs.
    fn explicit<T: Real, const M: usize, const N: usize>(
        &self,
        model: &Model<T, M, N>,
        factory: &impl ModelFactory<M, N>,
        kind: IntegratorKind,
        dt: f64,
        steps: usize,
    ) -> Result<Work> {
        let mut state = factory.initial_state(model);
        let (per_evaluation, _) = self.calls_per_evaluation(model, &state)?;
        let mut integrator = kind.build(model);
        let h = T::from_f64(dt);
        let (start, _) = self.counts();
        integrator.step(model, &mut state, h)?;
        let first = self.counts().0 - start;
        integrator.step(model, &mut state, h)?;
        let second = self.counts().0 - start - first;
        Ok(Work {
            forces: (first + second * (steps - 1)) / per_evaluation,
            hessians: 0,
        })
    }

    /// `run` on `model`, with the force evaluations and Hessian assemblies it made.
    fn counting<T: Real, const M: usize, const N: usize, R>(
        &self,
        model: &Model<T, M, N>,
        factory: &impl ModelFactory<M, N>,
        run: impl FnOnce(&Model<T, M, N>) -> Result<R>,
    ) -> Result<(R, Work)> {
        let state = factory.initial_state(model);
        let (per_evaluation, per_assembly) = self.calls_per_evaluation(model, &state)?;
        let (calls, linear) = self.counts();
        let result = run(model)?;
        let (after, linear_after) = self.counts();
        Ok((
            result,
            Work {
                forces: (after - calls) / per_evaluation,
                hessians: (linear_after - linear) / per_assembly,
            },
        ))
    }
}

/// Why a run stopped short of the final time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Failure {
    /// A step gave a non-finite state or energy: past the stability limit.
    BlewUp,
    /// An implicit step's Newton solve failed (no convergence, no descent, or a failed
    /// linear solve) even on halved steps.
    NotConverged,
}

impl Failure {
    /// The failure a step's error means, or `None` for an error that is not a result of the
    /// run (a bad input, say), which the sweep passes on.
    pub fn of(e: &Error) -> Option<Self> {
        match e {
            Error::NonFiniteStep { .. }
            | Error::StepEnergy { .. }
            | Error::NonFiniteState { .. }
            | Error::NonFiniteEnergy { .. }
            | Error::NonFiniteHessian { .. } => Some(Failure::BlewUp),
            Error::NewtonNotConverged { .. }
            | Error::NewtonStalled { .. }
            | Error::LineSearchFailed { .. }
            | Error::LinearSolve { .. } => Some(Failure::NotConverged),
            _ => None,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Failure::BlewUp => "blew up",
            Failure::NotConverged => "Newton failed",
        })
    }
}

/// One run of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub integrator: IntegratorKind,
    pub precision: Precision,
    /// The step used: the requested one, shortened so that whole steps reach the final time.
    pub dt: f64,
    pub steps: usize,
    /// Evaluations of the model's accelerations (internal forces), counted from what the
    /// integrator does; an implicit step's line-search trials evaluate energies only, which
    /// are not counted here (their time is in `wall`).
    pub force_evaluations: usize,
    /// Assemblies of the second variation (implicit steps: one or more a Newton iteration;
    /// 0 for explicit integrators).
    pub hessian_evaluations: usize,
    /// Time spent stepping (not building the model or measuring errors). An implicit run's
    /// includes the zero potential that counts its work (evaluated site by site, a small
    /// share of a Newton iteration, which assembles and factors a Hessian).
    pub wall: Duration,
    /// Largest and root-mean-square distance of a node of Q from the reference at the final
    /// time; infinite if the run blew up.
    pub max_error: f64,
    pub rms_error: f64,
    /// `|E(T) - E(0)|` over the larger of `|E(0)|` and the reference's kinetic energy at `T`
    /// (a body starting at rest has `E(0) = 0`, so `|E(0)|` alone is no scale).
    pub energy_drift: f64,
    /// Why the run stopped early, if it did (its errors and drift are then infinite).
    pub failure: Option<Failure>,
}

/// Every run of a sweep, with the reference they were measured against.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkPrecision {
    pub final_time: f64,
    pub reference_dt: f64,
    /// Richardson estimate of the reference's own largest position error: errors in the table
    /// much below it are not resolved.
    pub reference_error: f64,
    pub runs: Vec<Run>,
}

impl WorkPrecision {
    /// The runs of one integrator in one precision, in the order of its time steps.
    pub fn series(
        &self,
        integrator: IntegratorKind,
        precision: Precision,
    ) -> impl Iterator<Item = &Run> {
        self.runs
            .iter()
            .filter(move |r| r.integrator == integrator && r.precision == precision)
    }

    /// Writes one line per run, after a header, as comma-separated values.
    pub fn write_csv(&self, mut w: impl Write) -> Result<()> {
        self.csv_lines(&mut w).map_err(|source| Error::Write {
            what: "the work-precision table",
            source,
        })
    }

    fn csv_lines(&self, w: &mut impl Write) -> std::io::Result<()> {
        writeln!(
            w,
            "integrator,precision,dt,steps,force_evaluations,wall_s,max_error,rms_error,\
             energy_drift,hessian_evaluations,failure"
        )?;
        for r in &self.runs {
            writeln!(
                w,
                "{},{},{:e},{},{},{:e},{:e},{:e},{:e},{},{}",
                r.integrator,
                r.precision,
                r.dt,
                r.steps,
                r.force_evaluations,
                r.wall.as_secs_f64(),
                r.max_error,
                r.rms_error,
                r.energy_drift,
                r.hessian_evaluations,
                r.failure.map_or(String::new(), |f| f.to_string())
            )?;
        }
        Ok(())
    }
}

/// A Markdown table, one row per run.
impl fmt::Display for WorkPrecision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "| integrator | precision | dt | steps | force evals | Hessians | wall | max error | RMS error | energy drift |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|---|---|---|---|")?;
        for r in &self.runs {
            write!(
                f,
                "| {} | {} | {:.3e} | {} | {} | {} | {:.2} ms | ",
                r.integrator,
                r.precision,
                r.dt,
                r.steps,
                r.force_evaluations,
                r.hessian_evaluations,
                r.wall.as_secs_f64() * 1e3,
            )?;
            match r.failure {
                Some(failure) => writeln!(f, "{failure} | | |")?,
                None => writeln!(
                    f,
                    "{:.2e} | {:.2e} | {:.2e} |",
                    r.max_error, r.rms_error, r.energy_drift
                )?,
            }
        }
        write!(
            f,
            "\nreference: f64 RK4, dt = {:.3e}, to t = {}; its estimated max error {:.1e}",
            self.reference_dt, self.final_time, self.reference_error
        )
    }
}

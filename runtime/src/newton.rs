//! Newton's method on an *incremental potential*
//!
//! `Φ(x) = E_h(x) − Σ_i m_i ⟨g, x_i⟩ + ½ a Σ_i m_i |x_i − x̂_i|² + ½ b Σ_i m_i |x_i − x⁰_i|²`
//!
//! over the free nodes: backward Euler's step is its minimiser with `a = 1/h²`, `x̂ = x_n + h v_n`
//! and `b = γ/h` (velocity damping `γ` with `v = (x − x_n)/h`); BDF2's with `h = 2 dt / 3`
//! and its own `x̂`; statics' with `a = b = 0`. Each iteration solves
//! `(H + (a + b) M + μ s M) Δ = −∇Φ` with `H` the exact second variation, and backtracks along
//! `Δ` until `Φ` decreases enough (Armijo). Where that system is not positive definite or `Δ`
//! does not descend (a buckled or folded body), [`Fallback`] decides: by default the
//! Levenberg–Marquardt shift `μ ≥ 0` (`s` the mean stiffness per unit mass) grows until it is,
//! and shrinks after every full step; or `H` is projected site by site onto positive
//! semi-definite matrices from then on. Statics, where `a = b = 0` leaves `H` singular along
//! slack directions, always shifts, and projects from the first failure.
//!
//! Near the solution (the residual below [`NewtonOptions::chord_below`] of the force scale,
//! after whole steps that cut it fourfold) an iteration reuses the factorisation it holds
//! instead of assembling and factorising a new Hessian (a chord step), while each such step
//! keeps cutting the residual as fast.
//!
//! Convergence is on the residual in force units: `max_i |∇Φ_i|_∞ ≤ atol + rtol · scale`, with
//! `scale` the largest of the forces balanced in `∇Φ` (internal, gravity, inertia, damping).
//! Where the rounding keeps it above the tolerance, the solve ends at the rounding: when a
//! step lowers neither `Φ` beyond its rounding nor the residual by half. A residual that then
//! lies far above the floor a rounding-sized perturbation of the positions sets is a stall
//! (a system too ill-conditioned for the scalar), reported as an error, not as the floor.

use crate::assemble::Projection;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::real::Real;
use crate::solve::cg::ConjugateGradient;
use crate::solve::cholesky::Cholesky;
use crate::solve::{FactorPrecision, FreeSystem, LinearError, LinearReport, LinearSolver};
use crate::sparse::SparseHessian;

/// When Newton's method stops, and how it searches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonOptions {
    /// Converged when the residual is at most `absolute + relative · scale` (force units).
    pub relative: f64,
    pub absolute: f64,
    /// The most iterations.
    pub max_iterations: usize,
    /// The most halvings of a step in the line search.
    pub max_halvings: usize,
    /// The linear solver of each iteration.
    pub solver: LinearSolver,
    /// Also converged when a Newton step moves no position by more than this times the
    /// largest position: the residual is then at the floor the rounding of the forces sets,
    /// or converged as far as positions show: a Newton step of 1e-9 of the body's size is
    /// nothing an animation or an equilibrium shows, and stiff, ill-conditioned bodies (cloth
    /// of stretch 1e4 at 1/60 s) reach it long before their residual meets a tolerance
    /// relative to the small forces that remain.
    pub step_relative: f64,
    /// What a solve does where the exact second variation gives no descent direction.
    pub fallback: Fallback,
    /// Below this residual (relative to the force scale, as `relative`), after a whole,
    /// unshifted step that cut the residual at least fourfold, an iteration first solves
    /// with the factorisation it already holds (a *chord* step: two triangular solves
    /// instead of a new Hessian and factorisation, direct solver only), and goes on doing
    /// so while each such step is taken whole and cuts the residual fourfold. Near the
    /// solution the Hessian changes little, so a chord step converges almost as fast as
    /// Newton's at a tenth of its cost. 0 turns them off.
    pub chord_below: f64,
}

/// How much each step must cut the residual for the next to be a chord step.
const CHORD_CONTRACTION: f64 = 4.0;

/// What Newton's method does where the exact second variation of the incremental potential
/// is not positive definite or its direction does not descend (a buckling or folded body).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fallback {
    /// Shift the exact second variation by `μ s M` (`s` its mean diagonal stiffness per unit
    /// mass, `M` the masses), `μ` from 1e-6 up tenfold until the shifted system is positive
    /// definite and descends, and down tenfold after every full step (Levenberg–Marquardt).
    /// The curvature that is positive stays exact, so a buckled cloth converges in a few
    /// iterations where a projection, which discards the curvature of every compressed site,
    /// converges linearly (hundreds of iterations at a rate near 1). The linearised
    /// (one-step) solve projects instead ([`Projection::Absolute`]): it takes no second try;
    /// so does statics, which shifts always.
    Shift,
    /// Project the second variation site by site from the first failure on
    /// ([`Projection::PerSite`] or [`Projection::Absolute`]): every step a descent direction,
    /// at the price of a slower, linear convergence where many sites are compressed.
    Project(Projection),
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            relative: 1e-6,
            absolute: 1e-12,
            max_iterations: 100,
            max_halvings: 30,
            solver: LinearSolver::Auto,
            step_relative: 1e-9,
            fallback: Fallback::Shift,
            chord_below: 1e-2,
        }
    }
}

impl NewtonOptions {
    pub(crate) fn check(&self) -> Result<()> {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if !ok(self.relative) || !ok(self.absolute) || self.relative + self.absolute == 0.0 {
            return Err(Error::BadParameter {
                what: "Newton tolerance",
                value: if ok(self.relative) {
                    self.absolute
                } else {
                    self.relative
                },
                extra: " and non-negative, relative and absolute not both zero",
            });
        }
        let solver_tolerance = match self.solver {
            LinearSolver::ConjugateGradient {
                relative_tolerance, ..
            }
            | LinearSolver::MixedCholesky { relative_tolerance } => relative_tolerance,
            LinearSolver::Auto | LinearSolver::Cholesky => 0.0,
        };
        if !ok(solver_tolerance) {
            return Err(Error::BadParameter {
                what: "linear solver tolerance",
                value: solver_tolerance,
                extra: " and non-negative",
            });
        }
        if !ok(self.chord_below) {
            return Err(Error::BadParameter {
                what: "Newton chord threshold",
                value: self.chord_below,
                extra: " and non-negative",
            });
        }
        if self.max_iterations == 0 {
            return Err(Error::BadParameter {
                what: "Newton iteration cap",
                value: 0.0,
                extra: " and positive",
            });
        }
        Ok(())
    }
}

/// What a Newton solve did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NewtonReport {
    /// Newton iterations (linear solves).
    pub iterations: usize,
    /// The final residual and the force scale it is measured against.
    pub residual: f64,
    pub scale: f64,
    /// Conjugate-gradient iterations, or refinements of mixed-precision factorisations, over
    /// all solves (0 for `f64` factorisations).
    pub linear_iterations: usize,
    /// Iterations that solved with the factorisation of an earlier one
    /// ([`NewtonOptions::chord_below`]): `iterations − chord_steps` factorisations.
    pub chord_steps: usize,
    /// Step halvings over all line searches.
    pub halvings: usize,
    /// Whether it stopped because the Newton step fell below
    /// [`NewtonOptions::step_relative`] of the positions, or lowered the potential by less
    /// than its rounding while the residual fell by less than half or not at all (the
    /// residual is then at its floor, which may lie above the tolerance; a residual that
    /// stops falling well above the floor is [`Error::NewtonStalled`] instead).
    pub at_rounding: bool,
}

/// The largest Levenberg–Marquardt shift `μ`: a system still singular there (the shift then
/// dwarfs every stiffness) is reported rather than shifted further.
const MAX_SHIFT: f64 = 1e30;

/// How far above the rounding floor (see `Newton::rounding_floor`) a residual that can fall
/// no further may lie and still count as at the rounding: the floor is one sample of the
/// forces' rounding, not its bound.
const FLOOR_MARGIN: f64 = 4.0;

/// The coefficients of one incremental potential (see the module docs).
pub(crate) struct Increment<'a, T, const N: usize> {
    pub t: T,
    pub a: T,
    pub target: &'a [[T; N]],
    pub b: T,
    pub anchor: &'a [[T; N]],
    /// A Levenberg–Marquardt shift, adapted as the iterations go (statics, where `a = b = 0`).
    pub regularise: bool,
    /// One full Newton step and no more, without a line search: the linearised implicit step
    /// (Baraff–Witkin), whose cost is one solve whatever the residual.
    pub single_step: bool,
}

/// Buffers of Newton's method, sized on first use.
#[derive(Debug, Default)]
pub(crate) struct Newton<T, const N: usize> {
    /// The model ([`Model::id`]) the system, the Hessian and the factorisation below are
    /// laid out for: an integrator handed another model starts them afresh.
    model: Option<u64>,
    force: Vec<[T; N]>,
    gradient: Vec<[T; N]>,
    trial: Vec<[T; N]>,
    trial_force: Vec<[T; N]>,
    trial_gradient: Vec<[T; N]>,
    step: Vec<[T; N]>,
    diagonal: Vec<T>,
    rhs: Vec<f64>,
    solution: Vec<f64>,
    system: Option<FreeSystem>,
    /// The last iteration's second variation: later ones rewrite its values in place.
    hessian: Option<SparseHessian<T, N>>,
    cg: ConjugateGradient,
    cholesky: Cholesky,
}

/// `Φ` at `x`, and where `out` is given (force and gradient buffers) `∇Φ` into its second
/// with the force scale.
fn evaluate<T: Real, const M: usize, const N: usize>(
    model: &Model<T, M, N>,
    inc: &Increment<'_, T, N>,
    x: &[[T; N]],
    mut out: Option<(&mut [[T; N]], &mut [[T; N]])>,
) -> Result<(f64, f64)> {
    let energy = match &mut out {
        Some((force, _)) => model.internal_force(x, inc.t, force)?,
        None => model.internal_energy(x, inc.t)?,
    };
    let g = model.loads().gravity;
    let masses = model.masses();
    let mut phi = energy.to_f64();
    let mut scale = 0.0f64;
    for i in model.grid().nodes() {
        if !model.is_free(i) {
            if let Some((_, gradient)) = &mut out {
                gradient[i] = [T::ZERO; N];
            }
            continue;
        }
        let m = masses[i];
        for d in 0..N {
            let inertia = inc.a * m * (x[i][d] - inc.target[i][d]);
            let damping = inc.b * m * (x[i][d] - inc.anchor[i][d]);
            let weight = m * g[d];
            phi += (T::HALF * inertia * (x[i][d] - inc.target[i][d])
                + T::HALF * damping * (x[i][d] - inc.anchor[i][d])
                - weight * x[i][d])
                .to_f64();
            if let Some((force, gradient)) = &mut out {
                let f = force[i][d];
                gradient[i][d] = inertia + damping - weight - f;
                scale = scale
                    .max(f.to_f64().abs())
                    .max(weight.to_f64().abs())
                    .max(inertia.to_f64().abs())
                    .max(damping.to_f64().abs());
            }
        }
    }
    Ok((phi, scale))
}

impl<T: Real, const N: usize> Newton<T, N> {
    /// Minimises the incremental potential from `x` (whose pinned nodes are already where they
    /// belong and stay there) in place. On failure `x` holds the last iterate and the error
    /// says how far it got.
    pub(crate) fn minimise<const M: usize>(
        &mut self,
        model: &Model<T, M, N>,
        inc: &Increment<'_, T, N>,
        x: &mut [[T; N]],
        options: &NewtonOptions,
    ) -> Result<NewtonReport> {
        options.check()?;
        if self.model != Some(model.id()) {
            *self = Self {
                model: Some(model.id()),
                ..Self::default()
            };
        }
        let n = x.len();
        for v in [
            &mut self.force,
            &mut self.gradient,
            &mut self.trial,
            &mut self.step,
        ] {
            v.resize(n, [T::ZERO; N]);
        }
        self.diagonal.resize(n, T::ZERO);
        let system = self
            .system
            .get_or_insert_with(|| FreeSystem::new(n, N, |i| model.is_free(i)));
        let solver = options.solver.resolve(system.unknowns());
        let mut report = NewtonReport::default();
        let (mut phi, mut scale) =
            evaluate(model, inc, x, Some((&mut self.force, &mut self.gradient)))?;
        let mut mu = if inc.regularise { 1e-6 } else { 0.0 };
        // The exact second variation while the system it gives is positive definite and its
        // direction descends (quadratic convergence); from the first time either fails, the
        // fallback: a shift (statics always shifts), or the projected second variation (a
        // descent direction always).
        let mut shifting = inc.regularise;
        let (shift_on_failure, fallback) = match options.fallback {
            // Statics already shifts, and projects besides: from a slack start (a cable
            // laid straight) the exact curvature is too far from its minimiser's to trust.
            Fallback::Shift => (!inc.single_step && !inc.regularise, Projection::Absolute),
            Fallback::Project(p) => (false, p),
        };
        let mut projection = Projection::None;
        // Whether the Hessian held is not that of `x` with `projection`: a retry with a larger
        // shift solves again with the same one.
        let mut stale = true;
        // Whether the next iteration may take a chord step (see `NewtonOptions::chord_below`):
        // the last step, Newton's or a chord, was taken whole and unshifted, and the residual
        // it left is small and at most a `CHORD_CONTRACTION`th of the one before.
        let mut chord = false;
        let mut last_residual = f64::INFINITY;
        loop {
            let residual = self.residual(model);
            chord = chord
                && residual * CHORD_CONTRACTION <= last_residual
                && residual <= options.chord_below * scale;
            last_residual = residual;
            report.residual = residual;
            report.scale = scale;
            let converged = residual <= options.absolute + options.relative * scale;
            if converged || (inc.single_step && report.iterations == 1) {
                return Ok(report);
            }
            if report.iterations == options.max_iterations {
                return Err(Error::NewtonNotConverged {
                    t: inc.t.to_f64(),
                    iterations: report.iterations,
                    residual,
                    tolerance: options.absolute + options.relative * scale,
                });
            }
            report.iterations += 1;
            // The right-hand side does not depend on the matrix: one gather serves a chord
            // step and a new matrix alike.
            let system = self.system.as_mut().expect("sized above");
            system.gather(&self.gradient, &mut self.rhs);
            self.rhs.iter_mut().for_each(|r| *r = -*r);
            self.solution.resize(self.rhs.len(), 0.0);
            let chord_step = chord
                && !shifting
                && solver.factor_precision().is_some()
                && self.cholesky.solve_factored(&self.rhs, &mut self.solution);
            let linear = if chord_step {
                report.chord_steps += 1;
                LinearReport {
                    iterations: 0,
                    relative_residual: 0.0,
                }
            } else {
                let h = match &mut self.hessian {
                    Some(h) if !stale => &*h,
                    Some(h) => {
                        model.hessian_into(x, inc.t, projection, h)?;
                        &*h
                    }
                    slot => &*slot.insert(model.hessian(x, inc.t, projection)?),
                };
                stale = false;
                let masses = model.masses();
                let shift = inc.a + inc.b;
                // The shift's scale is a pass over the diagonal blocks: only a shifted solve pays
                // for it.
                let lm = if shifting {
                    T::from_f64(mu * stiffness_per_mass(model, h))
                } else {
                    T::ZERO
                };
                for i in 0..n {
                    self.diagonal[i] = (shift + lm) * masses[i];
                }
                let system = self.system.as_mut().expect("sized above");
                system.assemble(h, &self.diagonal);
                let solved = match solver {
                    LinearSolver::ConjugateGradient {
                        relative_tolerance,
                        max_iterations,
                    } => self.cg.solve(
                        system,
                        &self.rhs,
                        &mut self.solution,
                        N,
                        relative_tolerance,
                        max_iterations,
                    ),
                    direct => self.cholesky.solve(
                        system,
                        &self.rhs,
                        &mut self.solution,
                        direct.factor_precision().unwrap_or(FactorPrecision::Double),
                    ),
                };
                match solved {
                    Ok(r) => r,
                    Err(LinearError::NotPositiveDefinite) if shift_on_failure && mu < MAX_SHIFT => {
                        shifting = true;
                        mu = (mu * 10.0).max(1e-6);
                        report.iterations -= 1;
                        continue;
                    }
                    Err(LinearError::NotPositiveDefinite) if projection == Projection::None => {
                        projection = fallback;
                        stale = true;
                        report.iterations -= 1;
                        continue;
                    }
                    Err(_) if shifting && mu < MAX_SHIFT => {
                        // A singular direction of statics: shift more and try again.
                        mu = (mu * 10.0).max(1e-6);
                        continue;
                    }
                    Err(e) => {
                        return Err(Error::LinearSolve {
                            t: inc.t.to_f64(),
                            source: e,
                        })
                    }
                }
            };
            let system = self.system.as_mut().expect("sized above");
            report.linear_iterations += linear.iterations;
            system.scatter(&self.solution, &mut self.step);
            // A step below the rounding of the positions cannot reduce the residual further:
            // the residual's floor there is the rounding of the forces it balances (at tiny
            // steps, inertia `m (x − x̂) / h²` of positions known to `ε |x|`).
            let (mut step_max, mut x_max) = (0.0f64, 0.0f64);
            for i in model.grid().nodes() {
                for d in 0..N {
                    step_max = step_max.max(self.step[i][d].to_f64().abs());
                    x_max = x_max.max(x[i][d].to_f64().abs());
                }
            }
            let newton_like = !shifting || mu <= 1e-8;
            let smallest = (64.0 * T::EPSILON.to_f64()).max(options.step_relative);
            if newton_like && step_max <= smallest * x_max {
                for i in 0..n {
                    x[i] = core::array::from_fn(|d| x[i][d] + self.step[i][d]);
                }
                (_, scale) = evaluate(model, inc, x, Some((&mut self.force, &mut self.gradient)))?;
                report.residual = self.residual(model);
                report.scale = scale;
                report.at_rounding = true;
                return Ok(report);
            }
            // Armijo backtracking on Φ along the step.
            let slope: f64 = self
                .gradient
                .iter()
                .zip(&self.step)
                .flat_map(|(g, s)| g.iter().zip(s).map(|(g, s)| (*g * *s).to_f64()))
                .sum();
            if slope >= 0.0 && shift_on_failure && mu < MAX_SHIFT {
                shifting = true;
                mu = (mu * 10.0).max(1e-6);
                report.iterations -= 1;
                continue;
            }
            if slope >= 0.0 && projection == Projection::None && !inc.single_step {
                projection = fallback;
                stale = true;
                report.iterations -= 1;
                continue;
            }
            // Where the decrease the step promises is below the rounding of `Φ` itself, `Φ`
            // cannot judge it: the full step is taken if it lowers the residual instead.
            let noise = 64.0 * T::EPSILON.to_f64() * phi.abs().max(f64::MIN_POSITIVE);
            if -slope <= noise && !inc.single_step {
                for i in 0..n {
                    self.trial[i] = core::array::from_fn(|d| x[i][d] + self.step[i][d]);
                }
                let before = self.residual(model);
                let (trial_force, trial_gradient) =
                    (&mut self.trial_force, &mut self.trial_gradient);
                trial_force.resize(n, [T::ZERO; N]);
                trial_gradient.resize(n, [T::ZERO; N]);
                let after = evaluate(model, inc, &self.trial, Some((trial_force, trial_gradient)))
                    .ok()
                    .map(|_| residual_of(model, trial_gradient));
                match after {
                    Some(after) if after < before => {
                        x.copy_from_slice(&self.trial);
                        stale = true;
                        (phi, scale) =
                            evaluate(model, inc, x, Some((&mut self.force, &mut self.gradient)))?;
                        mu *= 0.1;
                    }
                    // A shifted step is shorter than Newton's, so its decrease can fall below
                    // the rounding far from the solution: shift less, towards Newton's step.
                    _ if shifting && mu > 1e-8 => mu *= 0.1,
                    // Not even the residual falls along the whole step: the solve is at its
                    // floor, or stalled above it.
                    _ => return self.at_rounding(model, inc, x, report),
                }
                continue;
            }
            let mut alpha = 1.0f64;
            let mut accepted = false;
            let halvings = if inc.single_step {
                0
            } else {
                options.max_halvings
            };
            for _ in 0..=halvings {
                let at = T::from_f64(alpha);
                for i in 0..n {
                    self.trial[i] = core::array::from_fn(|d| x[i][d] + at * self.step[i][d]);
                }
                let trial_phi = match evaluate(model, inc, &self.trial, None) {
                    Ok((p, _)) => p,
                    // A trial that overflows the energy is a step too long.
                    Err(Error::NonFiniteEnergy { .. }) => f64::INFINITY,
                    Err(e) => return Err(e),
                };
                if inc.single_step || trial_phi <= phi + 1e-4 * alpha * slope {
                    accepted = true;
                    break;
                }
                alpha *= 0.5;
                report.halvings += 1;
            }
            if !accepted {
                if shifting {
                    mu = (mu * 10.0).max(1e-6);
                    continue;
                }
                return Err(Error::LineSearchFailed {
                    t: inc.t.to_f64(),
                    iterations: report.iterations,
                    residual: self.residual(model),
                });
            }
            x.copy_from_slice(&self.trial);
            stale = true;
            let before = phi;
            (phi, scale) = evaluate(model, inc, x, Some((&mut self.force, &mut self.gradient)))?;
            // A decrease of `Φ` below its rounding ends the solve only where the residual,
            // which resolves far finer than `Φ`, stopped falling too: Newton's last steps near
            // the solution lower `Φ` by the square of a residual still well above its floor.
            if !inc.single_step
                && before - phi <= noise
                && mu <= 1e-8
                && alpha == 1.0
                && self.residual(model) > 0.5 * last_residual
            {
                report.residual = self.residual(model);
                report.scale = scale;
                report.at_rounding = true;
                return Ok(report);
            }
            chord = alpha == 1.0 && !shifting;
            if shifting {
                // A full step trusts the model: shift less. A shortened one: more.
                mu = if alpha == 1.0 {
                    mu * 0.1
                } else {
                    (mu * 4.0).max(1e-6)
                };
            }
        }
    }

    /// Ends a solve whose whole Newton step lowers neither `Φ` beyond its rounding nor the
    /// residual at `x` (whose force and gradient are held, and whose residual the loop has
    /// already found above the tolerance):
    /// at the rounding where the residual is within [`FLOOR_MARGIN`] of the floor the
    /// rounding of the positions sets, [`Error::NewtonStalled`] where it is above (a system
    /// too ill-conditioned for the scalar: its Newton steps no longer lower the residual).
    fn at_rounding<const M: usize>(
        &mut self,
        model: &Model<T, M, N>,
        inc: &Increment<'_, T, N>,
        x: &[[T; N]],
        mut report: NewtonReport,
    ) -> Result<NewtonReport> {
        report.at_rounding = true;
        let residual = self.residual(model);
        report.residual = residual;
        let floor = self.rounding_floor(model, inc, x)?;
        if residual <= FLOOR_MARGIN * floor {
            return Ok(report);
        }
        Err(Error::NewtonStalled {
            t: inc.t.to_f64(),
            iterations: report.iterations,
            residual,
            floor,
        })
    }

    /// The residual's floor at `x`: how far `∇Φ` moves when every free coordinate moves by
    /// one unit of its rounding, `ε |x_i|`, with signs that alternate pseudo-randomly (the
    /// roughest perturbation, which the stiffest modes answer). Uses the trial buffers.
    fn rounding_floor<const M: usize>(
        &mut self,
        model: &Model<T, M, N>,
        inc: &Increment<'_, T, N>,
        x: &[[T; N]],
    ) -> Result<f64> {
        let n = x.len();
        let mut hash = 0x9e37_79b9_7f4a_7c15u64;
        self.trial.resize(n, [T::ZERO; N]);
        for i in 0..n {
            self.trial[i] = core::array::from_fn(|d| {
                hash = hash.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                let nudge = T::EPSILON * x[i][d].abs();
                let nudged = if hash >> 63 == 0 {
                    x[i][d] + nudge
                } else {
                    x[i][d] - nudge
                };
                if model.is_free(i) {
                    nudged
                } else {
                    x[i][d]
                }
            });
        }
        self.trial_force.resize(n, [T::ZERO; N]);
        self.trial_gradient.resize(n, [T::ZERO; N]);
        evaluate(
            model,
            inc,
            &self.trial,
            Some((&mut self.trial_force, &mut self.trial_gradient)),
        )?;
        // The change of `∇Φ`, measured as the residual is (over the nodes of Q).
        for (moved, held) in self.trial_gradient.iter_mut().zip(&self.gradient) {
            for d in 0..N {
                moved[d] -= held[d];
            }
        }
        Ok(residual_of(model, &self.trial_gradient))
    }

    fn residual<const M: usize>(&self, model: &Model<T, M, N>) -> f64 {
        residual_of(model, &self.gradient)
    }
}

/// The largest component of a gradient over the nodes of Q.
fn residual_of<T: Real, const M: usize, const N: usize>(
    model: &Model<T, M, N>,
    gradient: &[[T; N]],
) -> f64 {
    model
        .grid()
        .nodes()
        .flat_map(|i| gradient[i])
        .fold(0.0f64, |m, g| m.max(g.to_f64().abs()))
}

/// The mean diagonal stiffness per unit mass of `h` over the free nodes: the scale of the
/// Levenberg–Marquardt shift `μ · scale · m_i`, so that `μ` is dimensionless.
fn stiffness_per_mass<T: Real, const M: usize, const N: usize>(
    model: &Model<T, M, N>,
    h: &crate::sparse::SparseHessian<T, N>,
) -> f64 {
    let (mut trace, mut mass) = (0.0, 0.0);
    for i in model.grid().nodes().filter(|&i| model.is_free(i)) {
        if let Some(b) = h.block(i, i) {
            trace += (0..N).map(|d| b[d][d].to_f64()).sum::<f64>() / N as f64;
        }
        mass += model.masses()[i].to_f64();
    }
    if mass > 0.0 && trace > 0.0 {
        trace / mass
    } else {
        1.0
    }
}

//! Driving a simulation: run steps, write every k-th frame, report.

use std::fmt;
use std::path::Path;
use std::time::{Duration, Instant};

use crate::error::{Error, Result};
use crate::integrate::Integrator;
use crate::io::FrameWriter;
use crate::model::{Model, State};
use crate::real::Real;

/// What a run did (up to its error, for a run that failed: see [`RunError`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSummary {
    /// The integrator's name.
    pub integrator: &'static str,
    /// Steps taken (completed).
    pub steps: usize,
    /// Simulated time at the end.
    pub t_end: f64,
    /// Wall-clock time of the run (frames included).
    pub wall: Duration,
    /// Total (kinetic + potential) energy before the first and after the last step (NaN
    /// where it could not be computed, which only a failed run reports).
    pub energy_start: f64,
    pub energy_end: f64,
    /// Frames written.
    pub frames: usize,
}

impl fmt::Display for RunSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} steps to t = {:.6}, {:.3} s wall ({:.1} µs/step), energy {:.9e} -> {:.9e}, {} frames",
            self.integrator,
            self.steps,
            self.t_end,
            self.wall.as_secs_f64(),
            self.wall.as_secs_f64() * 1e6 / self.steps.max(1) as f64,
            self.energy_start,
            self.energy_end,
            self.frames
        )
    }
}

/// A run that stopped at an error: what it did until then, and why it stopped.
///
/// The scene's state is then the one after the last completed step (a failing step leaves it
/// as it was), and every frame counted in `summary.frames` was written from a finite state.
#[derive(Debug, thiserror::Error)]
#[error(
    "{error} (run stopped after {} steps, at t = {:?}, {} frames written)",
    summary.steps,
    summary.t_end,
    summary.frames
)]
pub struct RunError {
    /// The run up to the error: `steps` completed, `t_end` reached, `frames` written.
    pub summary: RunSummary,
    /// The error (its message is part of this one's); a failing step is step
    /// `summary.steps + 1`.
    pub error: Error,
}

/// A model, its state, an integrator and a time step, optionally writing frames.
pub struct Scene<T: Real, const M: usize, const N: usize> {
    model: Model<T, M, N>,
    state: State<T, N>,
    integrator: Box<dyn Integrator<T, M, N>>,
    dt: T,
    frames: Option<(FrameWriter, usize)>,
}

impl<T: Real, const M: usize, const N: usize> Scene<T, M, N> {
    /// A scene starting from `state`.
    pub fn new(
        model: Model<T, M, N>,
        state: State<T, N>,
        integrator: impl Integrator<T, M, N> + 'static,
        dt: T,
    ) -> Self {
        Self {
            model,
            state,
            integrator: Box::new(integrator),
            dt,
            frames: None,
        }
    }

    /// A scene stepping at `fraction` of the model's stable time step at `state`
    /// ([`Model::stable_time_step`], from the largest eigenvalue of its second variation):
    /// the step an explicit integrator takes without a stiffness worked out by hand. 0.9
    /// leaves a margin for states stiffer than the start; at 1 or above velocity Verlet
    /// grows its highest mode. `fraction` must be in `(0, 1]`; where nothing is stiff (an
    /// infinite stable step) the error says so, since no step follows from it.
    pub fn at_stable_step(
        model: Model<T, M, N>,
        state: State<T, N>,
        integrator: impl Integrator<T, M, N> + 'static,
        fraction: T,
    ) -> Result<Self> {
        if !(fraction > T::ZERO && fraction <= T::ONE) {
            return Err(Error::BadParameter {
                what: "fraction of the stable time step",
                value: fraction.to_f64(),
                extra: " and in (0, 1]",
            });
        }
        let stable = model.stable_time_step(&state)?;
        if !stable.is_finite() {
            return Err(Error::BadParameter {
                what: "stable time step (no stiff mode: choose the step)",
                value: stable.to_f64(),
                extra: "",
            });
        }
        Ok(Self::new(model, state, integrator, fraction * stable))
    }

    /// The time step.
    pub fn dt(&self) -> T {
        self.dt
    }

    /// Writes a frame before the first step and after every `every`-th step (0 counts as 1)
    /// into `dir`, creating it if needed. On an error the scene is unchanged (and still
    /// usable).
    pub fn write_frames(&mut self, dir: impl AsRef<Path>, every: usize) -> Result<&mut Self> {
        self.frames = Some((FrameWriter::new(dir)?, every.max(1)));
        Ok(self)
    }

    /// The model.
    pub fn model(&self) -> &Model<T, M, N> {
        &self.model
    }

    /// The current state.
    pub fn state(&self) -> &State<T, N> {
        &self.state
    }

    /// Takes the state out, ending the scene.
    pub fn into_state(self) -> State<T, N> {
        self.state
    }

    /// Runs `steps` steps.
    ///
    /// Fails at the first error (a bad state or time step, a step that blows up, a frame that
    /// cannot be written), returning what was done until then in [`RunError::summary`]; the
    /// scene stays usable.
    // The error carries the summary by value: it is returned once per run, so its size costs
    // nothing, and boxing it would only make it harder to match.
    #[allow(clippy::result_large_err)]
    pub fn run(&mut self, steps: usize) -> Result<RunSummary, RunError> {
        let start = Instant::now();
        let first = self.frames.as_ref().map_or(0, |(w, _)| w.written());
        let mut done = 0;
        let mut energy_start = f64::NAN;
        let result = self.run_steps(steps, &mut done, &mut energy_start);
        let energy_end = match &result {
            Ok(e) => *e,
            Err(_) => self
                .model
                .total_energy(&self.state)
                .map_or(f64::NAN, |e| e.to_f64()),
        };
        let summary = RunSummary {
            integrator: self.integrator.name(),
            steps: done,
            t_end: self.state.t.to_f64(),
            wall: start.elapsed(),
            energy_start,
            energy_end,
            frames: self.frames.as_ref().map_or(0, |(w, _)| w.written()) - first,
        };
        match result {
            Ok(_) => Ok(summary),
            Err(error) => Err(RunError { summary, error }),
        }
    }

    /// The steps of [`Scene::run`], counting completed steps in `done`; returns the final
    /// total energy.
    fn run_steps(&mut self, steps: usize, done: &mut usize, energy_start: &mut f64) -> Result<f64> {
        // The energy check also checks the state, so no frame is written from a bad one; every
        // later frame is of a state a step has checked.
        *energy_start = self.model.total_energy(&self.state)?.to_f64();
        if let Some((w, _)) = &mut self.frames {
            if w.written() == 0 {
                w.write(self.model.grid(), &self.state.x, self.state.t)?;
            }
        }
        for k in 1..=steps {
            self.integrator
                .step(&self.model, &mut self.state, self.dt)?;
            *done = k;
            if let Some((w, every)) = &mut self.frames {
                if k % *every == 0 {
                    w.write(self.model.grid(), &self.state.x, self.state.t)?;
                }
            }
        }
        Ok(self.model.total_energy(&self.state)?.to_f64())
    }
}

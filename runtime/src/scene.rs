//! Driving a simulation: run steps, write every k-th frame, report.

use std::fmt;
use std::path::Path;
use std::time::{Duration, Instant};

use crate::error::Result;
use crate::integrate::Integrator;
use crate::io::FrameWriter;
use crate::model::{Model, State};
use crate::real::Real;

/// What a run did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSummary {
    /// The integrator's name.
    pub integrator: &'static str,
    /// Steps taken.
    pub steps: usize,
    /// Simulated time at the end.
    pub t_end: f64,
    /// Wall-clock time of the run (frames included).
    pub wall: Duration,
    /// Total (kinetic + potential) energy before the first and after the last step.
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

    /// Writes a frame before the first step and after every `every`-th step (0 counts as 1)
    /// into `dir`.
    pub fn write_frames(mut self, dir: impl AsRef<Path>, every: usize) -> Result<Self> {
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
    pub fn run(&mut self, steps: usize) -> Result<RunSummary> {
        let start = Instant::now();
        let energy_start = self.model.total_energy(&self.state)?.to_f64();
        let first = self.frames.as_ref().map_or(0, |(w, _)| w.written());
        if let Some((w, _)) = &mut self.frames {
            if w.written() == 0 {
                w.write(self.model.grid(), &self.state.x, self.state.t)?;
            }
        }
        for k in 1..=steps {
            self.integrator
                .step(&self.model, &mut self.state, self.dt)?;
            if let Some((w, every)) = &mut self.frames {
                if k % *every == 0 {
                    w.write(self.model.grid(), &self.state.x, self.state.t)?;
                }
            }
        }
        let energy_end = self.model.total_energy(&self.state)?.to_f64();
        Ok(RunSummary {
            integrator: self.integrator.name(),
            steps,
            t_end: self.state.t.to_f64(),
            wall: start.elapsed(),
            energy_start,
            energy_end,
            frames: self.frames.as_ref().map_or(0, |(w, _)| w.written()) - first,
        })
    }
}

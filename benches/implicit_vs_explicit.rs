//! The stiff cloth of the `stiff_cloth` example (64 × 64, stretch 1e4), one simulated second,
//! run side by side: velocity Verlet at 0.9 of its stable step, and backward Euler (converged;
//! again with `f64` factorisations instead of the default `f32` ones refined in `f64`; and
//! without chord steps, `NewtonOptions::chord_below = 0`), its linearisation
//! (Baraff–Witkin) and BDF2 at one step per frame (1/60 s). Each against a reference (velocity
//! Verlet at 0.3 of the stable step): wall time, steps, the cost of a step in force evaluations
//! (the fastest of 20 timed at the start), Newton iterations per step (and how many of them
//! factorised), and the largest distance of a node from the reference's at t = 1 s. Every run
//! advances a frame in turn, each frame starting with the next run, so that a change of the
//! machine's speed during the bench falls on all runs alike.
//!
//! ```text
//! cargo bench --bench implicit_vs_explicit
//! ```
//!
//! Two and a half minutes on two cores, most of it the explicit runs. A bench target (not an
//! example) so that the test suite does not build it.

// The examples' scene and entry point; this program writes no frames.
#[allow(dead_code)]
#[path = "../examples/common/mod.rs"]
mod common;

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use frechet::{Implicit, Integrator, LinearSolver, Model, NewtonOptions, State, VelocityVerlet};

const DURATION: f64 = 1.0;
const FRAME: f64 = 1.0 / 60.0;

fn main() -> ExitCode {
    common::main("implicit_vs_explicit", run)
}

/// One integrator's run, advanced a frame at a time.
struct Run {
    name: &'static str,
    stepper: Stepper,
    dt: f64,
    steps_per_frame: usize,
    state: State<f64, 3>,
    wall: f64,
    /// Newton iterations of each step, and how many of them factorised (empty for explicit
    /// runs).
    iterations: Vec<usize>,
    factorisations: Vec<usize>,
}

enum Stepper {
    Explicit(VelocityVerlet<f64, 3>),
    Implicit(Box<Implicit<f64, 3>>),
}

impl Run {
    /// Velocity Verlet at `fraction` of the stable step at most, a whole number of steps a
    /// frame.
    fn explicit(name: &'static str, model: &Model<f64, 2, 3>, stable: f64, fraction: f64) -> Self {
        let steps_per_frame = (FRAME / (fraction * stable)).ceil() as usize;
        Self::new(
            name,
            model,
            Stepper::Explicit(VelocityVerlet::new(model)),
            FRAME / steps_per_frame as f64,
            steps_per_frame,
        )
    }

    fn implicit(
        name: &'static str,
        model: &Model<f64, 2, 3>,
        integrator: Implicit<f64, 3>,
    ) -> Self {
        Self::new(
            name,
            model,
            Stepper::Implicit(Box::new(integrator)),
            FRAME,
            1,
        )
    }

    fn new(
        name: &'static str,
        model: &Model<f64, 2, 3>,
        stepper: Stepper,
        dt: f64,
        steps_per_frame: usize,
    ) -> Self {
        Self {
            name,
            stepper,
            dt,
            steps_per_frame,
            state: model.rest_state(),
            wall: 0.0,
            iterations: Vec::new(),
            factorisations: Vec::new(),
        }
    }

    fn steps(&self) -> usize {
        self.steps_per_frame * frames()
    }

    /// One frame's steps, timed.
    fn frame(&mut self, model: &Model<f64, 2, 3>) -> frechet::Result<()> {
        let start = Instant::now();
        for _ in 0..self.steps_per_frame {
            match &mut self.stepper {
                Stepper::Explicit(v) => v.step(model, &mut self.state, self.dt)?,
                Stepper::Implicit(i) => {
                    i.step(model, &mut self.state, self.dt)?;
                    let report = i.last_report().unwrap_or_default();
                    self.iterations.push(report.iterations);
                    self.factorisations
                        .push(report.iterations - report.chord_steps);
                }
            }
        }
        self.wall += start.elapsed().as_secs_f64();
        Ok(())
    }
}

fn frames() -> usize {
    (DURATION / FRAME).round() as usize
}

fn run(_: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let model = common::stiff_cloth()?;
    let rest = model.rest_state();
    let stable = model.stable_time_step(&rest)?;
    let mut force = vec![[0.0; 3]; rest.x.len()];
    let mut one_force = f64::INFINITY;
    for _ in 0..20 {
        let start = Instant::now();
        model.internal_force(&rest.x, 0.0, &mut force)?;
        one_force = one_force.min(start.elapsed().as_secs_f64());
    }
    println!(
        "stiff cloth, {DURATION} s simulated; stable step {stable:.3e} s; one force evaluation \
         {:.1} µs",
        one_force * 1e6
    );
    let mut runs = vec![
        Run::explicit("velocity Verlet, 0.9 × stable", &model, stable, 0.9),
        Run::implicit(
            "backward Euler, 1/60 s",
            &model,
            Implicit::backward_euler(&model),
        ),
        Run::implicit(
            "backward Euler, 1/60 s, f64 factorisations",
            &model,
            Implicit::backward_euler(&model).with_options(NewtonOptions {
                solver: LinearSolver::Cholesky,
                ..NewtonOptions::default()
            }),
        ),
        Run::implicit(
            "backward Euler, 1/60 s, no chord steps",
            &model,
            Implicit::backward_euler(&model).with_options(NewtonOptions {
                chord_below: 0.0,
                ..NewtonOptions::default()
            }),
        ),
        Run::implicit(
            "linearised backward Euler, 1/60 s",
            &model,
            Implicit::linearised(&model),
        ),
        Run::implicit("BDF2, 1/60 s", &model, Implicit::bdf2(&model)),
        Run::explicit("reference", &model, stable, 0.3),
    ];
    // Frame by frame, every run in turn (the first of each frame rotating), so that a change
    // of the machine's speed falls on all of them alike.
    for frame in 0..frames() {
        let count = runs.len();
        for k in 0..count {
            runs[(frame + k) % count].frame(&model)?;
        }
    }
    let reference = runs.pop().expect("the reference run");
    let verlet_wall = runs[0].wall;
    println!(
        "| run | steps | wall (s) | speed-up over Verlet | force evaluations a step | median \
         Newton iterations (factorisations) | deviation at 1 s (m) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for o in &runs {
        let median = |v: &[usize]| {
            let mut v = v.to_vec();
            v.sort_unstable();
            v.get(v.len() / 2).copied()
        };
        let median = match (median(&o.iterations), median(&o.factorisations)) {
            (Some(i), Some(f)) => format!("{i} ({f})"),
            _ => "–".to_string(),
        };
        println!(
            "| {} | {} | {:.2} | {:.1} | {:.0} | {median} | {:.2e} |",
            o.name,
            o.steps(),
            o.wall,
            verlet_wall / o.wall,
            o.wall / o.steps() as f64 / one_force,
            common::largest_distance(&o.state, &reference.state)
        );
    }
    println!(
        "reference: velocity Verlet at 0.3 × stable, {} steps in {:.2} s",
        reference.steps(),
        reference.wall
    );
    Ok(())
}

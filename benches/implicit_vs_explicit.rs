//! The stiff cloth of the `stiff_cloth` example (64 × 64, stretch 1e4), one simulated second,
//! run side by side: velocity Verlet at 0.9 of its stable step, and backward Euler (converged;
//! again with `f64` factorisations instead of the default `f32` ones refined in `f64`; and
//! without chord steps, `NewtonOptions::chord_below = 0`), its linearisation
//! (Baraff–Witkin) and BDF2 at one step per frame (1/60 s). Each against a reference (velocity
//! Verlet at 0.3 of the stable step): wall time, steps, the cost of a step in force evaluations
//! (the fastest of 20 timed at the start), Newton iterations per step (and how many of them
//! factorised), and the largest distance of a node from the reference's at t = 1 s.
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

/// What one run did.
struct Outcome {
    wall: f64,
    steps: usize,
    /// Newton iterations of each step, and how many of them factorised (empty for explicit
    /// runs).
    iterations: Vec<usize>,
    factorisations: Vec<usize>,
    state: State<f64, 3>,
}

fn explicit(model: &Model<f64, 2, 3>, dt: f64) -> frechet::Result<Outcome> {
    let steps = (DURATION / dt).ceil() as usize;
    let dt = DURATION / steps as f64;
    let mut state = model.rest_state();
    let mut verlet = VelocityVerlet::new(model);
    let start = Instant::now();
    for _ in 0..steps {
        verlet.step(model, &mut state, dt)?;
    }
    Ok(Outcome {
        wall: start.elapsed().as_secs_f64(),
        steps,
        iterations: Vec::new(),
        factorisations: Vec::new(),
        state,
    })
}

fn implicit(
    model: &Model<f64, 2, 3>,
    mut integrator: Implicit<f64, 3>,
) -> frechet::Result<Outcome> {
    let steps = (DURATION / FRAME).round() as usize;
    let mut state = model.rest_state();
    let (mut iterations, mut factorisations) = (Vec::new(), Vec::new());
    let start = Instant::now();
    for _ in 0..steps {
        integrator.step(model, &mut state, FRAME)?;
        let report = integrator.last_report().unwrap_or_default();
        iterations.push(report.iterations);
        factorisations.push(report.iterations - report.chord_steps);
    }
    Ok(Outcome {
        wall: start.elapsed().as_secs_f64(),
        steps,
        iterations,
        factorisations,
        state,
    })
}

fn deviation(a: &State<f64, 3>, b: &State<f64, 3>) -> f64 {
    a.x.iter()
        .zip(&b.x)
        .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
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
    let reference = explicit(&model, 0.3 * stable)?;
    let runs: Vec<(&str, Outcome)> = vec![
        (
            "velocity Verlet, 0.9 × stable",
            explicit(&model, 0.9 * stable)?,
        ),
        (
            "backward Euler, 1/60 s",
            implicit(&model, Implicit::backward_euler(&model))?,
        ),
        (
            "backward Euler, 1/60 s, f64 factorisations",
            implicit(
                &model,
                Implicit::backward_euler(&model).with_options(NewtonOptions {
                    solver: LinearSolver::Cholesky,
                    ..NewtonOptions::default()
                }),
            )?,
        ),
        (
            "backward Euler, 1/60 s, no chord steps",
            implicit(
                &model,
                Implicit::backward_euler(&model).with_options(NewtonOptions {
                    chord_below: 0.0,
                    ..NewtonOptions::default()
                }),
            )?,
        ),
        (
            "linearised backward Euler, 1/60 s",
            implicit(&model, Implicit::linearised(&model))?,
        ),
        ("BDF2, 1/60 s", implicit(&model, Implicit::bdf2(&model))?),
    ];
    let verlet_wall = runs[0].1.wall;
    println!(
        "| run | steps | wall (s) | speed-up over Verlet | force evaluations a step | median \
         Newton iterations (factorisations) | deviation at 1 s (m) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (name, o) in &runs {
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
            "| {name} | {} | {:.2} | {:.1} | {:.0} | {median} | {:.2e} |",
            o.steps,
            o.wall,
            verlet_wall / o.wall,
            o.wall / o.steps as f64 / one_force,
            deviation(&o.state, &reference.state)
        );
    }
    println!(
        "reference: velocity Verlet at 0.3 × stable, {} steps in {:.2} s",
        reference.steps, reference.wall
    );
    Ok(())
}

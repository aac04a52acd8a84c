//! The catenary of a stiff cable by statics: 65 nodes, rest length 1 m, hung between pins
//! 0.8 m apart under its own weight (stretch stiffness 1e6 N), solved by Newton's method
//! (statics) from the straight slack line, and compared with the inextensible
//! catenary `y = a cosh(x / a)`, `2 a sinh(d / 2a) = L`.
//!
//! ```text
//! cargo run --release --example catenary [OUTPUT_DIR]
//! ```
//!
//! Writes the equilibrium as a polyline OBJ into `OUTPUT_DIR` (default `out/catenary`). Then
//! finds the same equilibrium by explicit damped relaxation (velocity Verlet at 0.9 of the
//! stable step, from the same slack line, with the best of a few damping rates, until no node
//! is more than 1e-6 m from Newton's answer) and prints how much longer that took.

#[path = "common/catenary.rs"]
mod catenary;
mod common;

use catenary::catenary_sag;
use std::path::Path;
use std::process::ExitCode;

use frechet::potentials::Stretch;
use frechet::{FrameWriter, Grid, Integrator, Model, NewtonOptions, VelocityVerlet};

const NODES: usize = 65;
const LENGTH: f64 = 1.0;
const SPAN: f64 = 0.8;
const STIFFNESS: f64 = 1e6;
const GRAVITY: f64 = 9.81;

fn main() -> ExitCode {
    common::main("catenary", run)
}

/// The cable, with velocity damping `gamma` (for the explicit relaxation).
fn cable(gamma: f64) -> frechet::Result<Model<f64, 1, 3>> {
    let grid = Grid::<f64, 1>::from_box_nodes([0.0], [LENGTH], [NODES])?;
    Model::builder(grid)
        .rest_shape(|q: &[f64; 1]| [q[0], 0.0, 0.0])
        .potential(Stretch::new([STIFFNESS]))
        .gravity([0.0, -GRAVITY, 0.0])
        .damping(gamma)
        .pin_nodes([0, NODES - 1])
        .build()
}

/// The straight slack line between the pins.
fn slack() -> Vec<[f64; 3]> {
    (0..NODES)
        .map(|i| [SPAN * i as f64 / (NODES - 1) as f64, 0.0, 0.0])
        .collect()
}

/// Steps of damped velocity Verlet at 0.9 of the stable step from the slack line until no
/// node is more than `tolerance` from `target`, or `None` past `max_steps`.
fn relax(
    gamma: f64,
    target: &[[f64; 3]],
    tolerance: f64,
    max_steps: usize,
) -> frechet::Result<Option<usize>> {
    let model = cable(gamma)?;
    let mut state = model.rest_state();
    state.x = slack();
    let dt = 0.9 * model.stable_time_step(&state)?;
    let mut verlet = VelocityVerlet::new(&model);
    for step in 1..=max_steps {
        verlet.step(&model, &mut state, dt)?;
        // Checking every step would cost as much as the step.
        if step % 64 == 0 {
            let far = state.x.iter().zip(target).any(|(p, q)| {
                (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>() > tolerance * tolerance
            });
            if !far {
                return Ok(Some(step));
            }
        }
    }
    Ok(None)
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let model = cable(0.0)?;
    let mut x = slack();
    // The fastest of five solves from the slack line: one solve takes milliseconds, which a
    // busy machine's noise would swamp.
    let mut wall = std::time::Duration::MAX;
    let mut report = None;
    for _ in 0..5 {
        x.copy_from_slice(&slack());
        let start = std::time::Instant::now();
        report = Some(model.equilibrium(&mut x, 0.0, &NewtonOptions::default())?);
        wall = wall.min(start.elapsed());
    }
    let report = report.expect("five solves");
    let sag = -x.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    let want = catenary_sag(LENGTH, SPAN);
    println!(
        "catenary ({NODES} nodes, stiffness {STIFFNESS:e} N): equilibrium in {} Newton \
         iterations ({wall:.2?}), residual {:.1e} N; sag {sag:.6} m against {want:.6} m \
         inextensible ({:+.3}%)",
        report.iterations,
        report.residual,
        100.0 * (sag - want) / want
    );
    common::clear_frames(dir)?;
    FrameWriter::new(dir)?.write(model.grid(), &x, 0.0)?;
    common::check_frames(dir, 1, NODES)?;
    println!("the cable as an OBJ polyline in {}/", dir.display());

    // The same answer by explicit damped relaxation, at the damping rate (1/s) that gets
    // there first: too little rings, too much crawls.
    const MAX_STEPS: usize = 4_000_000;
    let mut best: Option<(f64, usize, std::time::Duration)> = None;
    for gamma in [3.0, 10.0, 30.0, 100.0] {
        let start = std::time::Instant::now();
        let steps = relax(gamma, &x, 1e-6, MAX_STEPS)?;
        let took = start.elapsed();
        if let Some(steps) = steps {
            if best.is_none_or(|(_, _, t)| took < t) {
                best = Some((gamma, steps, took));
            }
        }
    }
    match best {
        Some((gamma, steps, took)) => println!(
            "explicit damped relaxation to within 1e-6 m of it: {steps} steps of velocity Verlet \
             ({took:.2?}, damping {gamma} 1/s, the fastest of four): statics is {:.0}× faster",
            took.as_secs_f64() / wall.as_secs_f64()
        ),
        None => println!(
            "explicit damped relaxation did not come within 1e-6 m of it in {MAX_STEPS} steps \
             at any of four damping rates"
        ),
    }
    Ok(())
}

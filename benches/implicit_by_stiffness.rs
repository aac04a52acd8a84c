//! Where an implicit step pays: the cloth of the `stiff_cloth` example (64 × 64, shear a tenth
//! of stretch) at stretch stiffness 1e4, 1e5 and 1e6 N/m, a quarter of a simulated second,
//! run side by side: velocity Verlet at 0.9 of its stable step (the reference: it resolves
//! every frequency), backward Euler converged and linearised (Baraff–Witkin) at one step per
//! frame (1/60 s). Wall time of each, the implicit ones' speed-up over Verlet, backward
//! Euler's median Newton iterations a step, and the largest distance of a node from Verlet's
//! at the end.
//!
//! ```text
//! cargo bench --bench implicit_by_stiffness
//! ```
//!
//! About a minute and a half on two cores. A bench target (not an example) so that the test
//! suite does not build it.

#[allow(dead_code)]
#[path = "../examples/common/mod.rs"]
mod common;

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use frechet::{Implicit, Integrator, Model, State, VelocityVerlet};

const DURATION: f64 = 0.25;
const FRAME: f64 = 1.0 / 60.0;

fn main() -> ExitCode {
    common::main("implicit_by_stiffness", run)
}

/// Wall time of `steps` steps of `dt` from rest, and the end state.
fn timed(
    model: &Model<f64, 2, 3>,
    integrator: &mut dyn Integrator<f64, 2, 3>,
    dt: f64,
    steps: usize,
) -> frechet::Result<(f64, State<f64, 3>)> {
    let mut state = model.rest_state();
    let start = Instant::now();
    for _ in 0..steps {
        integrator.step(model, &mut state, dt)?;
    }
    Ok((start.elapsed().as_secs_f64(), state))
}

fn deviation(a: &State<f64, 3>, b: &State<f64, 3>) -> f64 {
    a.x.iter()
        .zip(&b.x)
        .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
}

fn run(_: &Path) -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "| stretch (N/m) | stable step (s) | Verlet: steps, wall (s) | backward Euler: wall (s), \
         speed-up, median iterations | linearised: wall (s), speed-up | deviation from \
         Verlet at {DURATION} s (m): backward Euler, linearised |"
    );
    println!("|---|---|---|---|---|---|");
    let frames = (DURATION / FRAME).round() as usize;
    for stretch in [1e4, 1e5, 1e6] {
        let model = common::stiff_cloth_of(stretch, common::STIFF_CLOTH_NODES)?;
        let stable = model.stable_time_step(&model.rest_state())?;
        let steps = (DURATION / (0.9 * stable)).ceil() as usize;
        let (verlet, reference) = timed(
            &model,
            &mut VelocityVerlet::new(&model),
            DURATION / steps as f64,
            steps,
        )?;
        let mut be = Implicit::backward_euler(&model);
        let start = Instant::now();
        let mut state = model.rest_state();
        let mut iterations = Vec::new();
        for _ in 0..frames {
            be.step(&model, &mut state, FRAME)?;
            iterations.push(be.last_report().map_or(0, |r| r.iterations));
        }
        let converged = start.elapsed().as_secs_f64();
        iterations.sort_unstable();
        let (linearised, lin_state) =
            timed(&model, &mut Implicit::linearised(&model), FRAME, frames)?;
        println!(
            "| {stretch:.0e} | {stable:.2e} | {steps}, {verlet:.2} | {converged:.2}, {:.2}×, {} | \
             {linearised:.2}, {:.1}× | {:.2e}, {:.2e} |",
            verlet / converged,
            iterations[iterations.len() / 2],
            verlet / linearised,
            deviation(&state, &reference),
            deviation(&lin_state, &reference),
        );
    }
    Ok(())
}

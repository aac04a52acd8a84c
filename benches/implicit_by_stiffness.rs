//! Where an implicit step pays: the cloth of the `stiff_cloth` example (64 × 64, shear a tenth
//! of stretch) at stretch stiffness 1e4, 1e5 and 1e6 N/m, a quarter of a simulated second,
//! run side by side, a frame of each in turn: velocity Verlet at 0.9 of its stable step (the
//! reference: it resolves every frequency), backward Euler converged and linearised
//! (Baraff–Witkin) at one step per frame (1/60 s). Wall time of each, the implicit ones' speed-up over Verlet, backward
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

use frechet::{Implicit, Integrator, VelocityVerlet};

const DURATION: f64 = 0.25;
const FRAME: f64 = 1.0 / 60.0;

fn main() -> ExitCode {
    common::main("implicit_by_stiffness", run)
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
        // Verlet in a whole number of steps a frame, at most 0.9 of the stable step.
        let per_frame = (FRAME / (0.9 * stable)).ceil() as usize;
        let dt = FRAME / per_frame as f64;
        let steps = per_frame * frames;
        let mut verlet = VelocityVerlet::new(&model);
        let mut be = Implicit::backward_euler(&model);
        let mut lin = Implicit::linearised(&model);
        let mut states = [model.rest_state(), model.rest_state(), model.rest_state()];
        let mut wall = [0.0f64; 3];
        let mut iterations = Vec::new();
        // Frame by frame, the three in turn (the first of each frame rotating), so that a
        // change of the machine's speed falls on all of them alike.
        for frame in 0..frames {
            for k in 0..3 {
                let which = (frame + k) % 3;
                let state = &mut states[which];
                let start = Instant::now();
                match which {
                    0 => {
                        for _ in 0..per_frame {
                            verlet.step(&model, state, dt)?;
                        }
                    }
                    1 => {
                        be.step(&model, state, FRAME)?;
                        iterations.push(be.last_report().map_or(0, |r| r.iterations));
                    }
                    _ => lin.step(&model, state, FRAME)?,
                }
                wall[which] += start.elapsed().as_secs_f64();
            }
        }
        iterations.sort_unstable();
        let [explicit, converged, linearised] = wall;
        let [reference, state, lin_state] = &states;
        println!(
            "| {stretch:.0e} | {stable:.2e} | {steps}, {explicit:.2} | {converged:.2}, {:.2}×, {} | \
             {linearised:.2}, {:.1}× | {:.2e}, {:.2e} |",
            explicit / converged,
            iterations[iterations.len() / 2],
            explicit / linearised,
            common::largest_distance(state, reference),
            common::largest_distance(lin_state, reference),
        );
    }
    Ok(())
}

//! A stiff square of cloth, 1 m × 1 m on a 64 × 64 grid (stretch stiffness 1e4 N/m), held at
//! two corners, falls from the horizontal and swings for two seconds at one implicit step per
//! frame (dt = 1/60 s): linearised backward Euler (Baraff–Witkin), one sparse Cholesky solve
//! a step. Velocity Verlet would need steps below 3.5e-5 s here.
//!
//! ```text
//! cargo run --release --example stiff_cloth [OUTPUT_DIR]
//! ```
//!
//! Writes one Wavefront OBJ per frame into `OUTPUT_DIR` (default `out/stiff_cloth`), y up.

mod common;

use std::path::Path;
use std::process::ExitCode;

use frechet::{FrameWriter, Implicit, Integrator};

const FPS: f64 = 60.0;
const DURATION: f64 = 2.0;

fn main() -> ExitCode {
    common::main("stiff_cloth", run)
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let model = common::stiff_cloth()?;
    let mut state = model.rest_state();
    let explicit_dt = model.stable_time_step(&state)?;
    let dt = 1.0 / FPS;
    let steps = (DURATION * FPS).round() as usize;
    common::clear_frames(dir)?;
    let mut frames = FrameWriter::new(dir)?;
    let mut integrator = Implicit::linearised(&model);
    let start = std::time::Instant::now();
    let e0 = model.total_energy(&state)?;
    frames.write(model.grid(), &state.x, state.t)?;
    for _ in 0..steps {
        integrator.step(&model, &mut state, dt)?;
        frames.write(model.grid(), &state.x, state.t)?;
    }
    let wall = start.elapsed().as_secs_f64();
    let n = common::STIFF_CLOTH_NODES;
    println!(
        "stiff_cloth ({n}×{n} nodes, linearised backward Euler at dt = 1/{FPS} s, \
         {:.0}× the explicit stable step {explicit_dt:.2e} s): {steps} steps in {wall:.2} s, \
         energy {e0:.4e} -> {:.4e} J",
        dt / explicit_dt,
        model.total_energy(&state)?
    );
    common::check_frames(dir, steps + 1, model.grid().inside_count())?;
    println!("{} OBJ frames in {}/frame_*.obj", steps + 1, dir.display());
    Ok(())
}

//! A stiff square of cloth, 1 m × 1 m on a 64 × 64 grid (stretch stiffness 1e4 N/m), held at
//! two corners, falls from the horizontal and swings for two seconds at one implicit step per
//! frame (dt = 1/60 s): linearised backward Euler (Baraff–Witkin), one sparse Cholesky solve
//! a step. Velocity Verlet would need steps of about 1e-4 s here.
//!
//! ```text
//! cargo run --release --example stiff_cloth [OUTPUT_DIR]
//! ```
//!
//! Writes one Wavefront OBJ per frame into `OUTPUT_DIR` (default `out/stiff_cloth`), y up.

mod common;

use std::path::Path;
use std::process::ExitCode;

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{FrameWriter, Grid, Implicit, Integrator, Model};

const NODES: usize = 64;
const SIDE: f64 = 1.0;
/// Mass per area (kg/m²).
const DENSITY: f64 = 0.2;
/// Stretch stiffness per axis (N/m): fifty times the `hanging_cloth` example's.
const STRETCH: f64 = 1e4;
const SHEAR: f64 = 1e3;
const BENDING: f64 = 1e-4;
const DAMPING: f64 = 0.2;
const GRAVITY: f64 = 9.81;
const FPS: f64 = 60.0;
const DURATION: f64 = 2.0;

fn main() -> ExitCode {
    common::main("stiff_cloth", run)
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let cells = NODES - 1;
    let grid = Grid::<f64, 2>::from_box_cells([0.0; 2], [SIDE; 2], [cells, cells])?;
    let tol = 0.25 * grid.spacing()[0];
    let model = Model::builder(grid)
        .rest_shape(|q: &[f64; 2]| [q[0], 0.0, q[1]])
        .potential(Stretch::new([STRETCH; 2]))
        .potential(Shear::new([[SHEAR; 2]; 2]))
        .potential(Bending::new([BENDING; 2]))
        .mass_density(DENSITY)
        .gravity([0.0, -GRAVITY, 0.0])
        .damping(DAMPING)
        .pin_where(move |q: &[f64; 2]| q[1] < tol && (q[0] < tol || q[0] > SIDE - tol))
        .build()?;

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
    println!(
        "stiff_cloth ({NODES}×{NODES} nodes, linearised backward Euler at dt = 1/{FPS} s, \
         {:.0}× the explicit stable step {explicit_dt:.2e} s): {steps} steps in {wall:.2} s, \
         energy {e0:.4e} -> {:.4e} J",
        dt / explicit_dt,
        model.total_energy(&state)?
    );
    common::check_frames(dir, steps + 1, model.grid().inside_count())?;
    println!("{} OBJ frames in {}/frame_*.obj", steps + 1, dir.display());
    Ok(())
}

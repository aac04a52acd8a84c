//! A square of cloth, 1 m × 1 m, held at two corners, falls from the horizontal and swings
//! under gravity: stretch, shear and bending (the paper's three potentials) on a 48 × 48 grid,
//! integrated with velocity Verlet.
//!
//! ```text
//! cargo run --release --example hanging_cloth [OUTPUT_DIR]
//! ```
//!
//! Writes one Wavefront OBJ per frame (quads, with `vt` texture coordinates from `q`) into
//! `OUTPUT_DIR` (default `out/hanging_cloth`), y up.

mod common;

use std::path::Path;
use std::process::ExitCode;

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model, Scene, VelocityVerlet};

/// Nodes per side.
const NODES: usize = 48;
/// Side length (m).
const SIDE: f64 = 1.0;
/// Mass per area (kg/m²): a light cotton.
const DENSITY: f64 = 0.2;
/// Stretch stiffness per axis (N/m): strains stay around a percent under the cloth's own
/// weight, except right at the two pins that carry it.
const STRETCH: f64 = 200.0;
/// Shear stiffness of each ordered pair of axes (N/m): softer than stretch, as woven cloth is.
const SHEAR: f64 = 20.0;
/// Bending stiffness per axis (N·m): small, so folds form but a crease does not stay sharp.
const BENDING: f64 = 2e-5;
/// Velocity damping (1/s): a little air drag.
const DAMPING: f64 = 0.2;
const GRAVITY: f64 = 9.81;
/// Simulated time (s) and frames per second of output.
const DURATION: f64 = 3.0;
const FPS: f64 = 30.0;

fn main() -> ExitCode {
    common::main("hanging_cloth", run)
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let cells = NODES - 1;
    let grid = Grid::<f64, 2>::from_box_cells([0.0; 2], [SIDE; 2], [cells, cells])?;
    let h = grid.spacing();

    // The sheet lies flat in the horizontal plane y = 0; q_0 runs along x, q_1 along z.
    // The pins are the two corners at q_1 = 0, so the sheet swings about the x axis.
    let tol = 0.25 * h[0];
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

    // Half the stable step of velocity Verlet at the start, from the largest eigenvalue of
    // M⁻¹H (the second variation): room for the stiffening as the cloth stretches.
    let state = model.rest_state();
    let dt = 0.5 * model.stable_time_step(&state)?;
    let (dt, frame_every, steps) = common::frame_timing(dt, FPS, DURATION);

    common::clear_frames(dir)?;
    let integrator = VelocityVerlet::new(&model);
    let nodes = model.grid().inside_count();
    let mut scene = Scene::new(model, state, integrator, dt);
    scene.write_frames(dir, frame_every)?;
    let summary = scene.run(steps)?;
    println!("hanging_cloth ({NODES}×{NODES} nodes, dt = {dt:.3e} s): {summary}");

    common::check_frames(dir, summary.frames, nodes)?;
    println!(
        "{} OBJ frames ({FPS} fps) in {}/frame_*.obj; view them in Blender (File > Import > \
         Wavefront OBJ with a sequence or stop-motion importer add-on), or open any frame in \
         an OBJ viewer",
        summary.frames,
        dir.display()
    );
    Ok(())
}

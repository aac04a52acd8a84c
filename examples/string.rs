//! A curly hair, 0.5 m long, held at its root, falls from the horizontal and swings under
//! gravity. Its rest shape is a helix (a natural curl, not arc-length parametrised along the
//! grid's axis in any special way): stretch keeps its length, bending keeps its curl.
//!
//! ```text
//! cargo run --release --example string [OUTPUT_DIR]
//! ```
//!
//! Writes one Wavefront OBJ polyline per frame into `OUTPUT_DIR` (default `out/string`), y up.

mod common;

use std::path::Path;
use std::process::ExitCode;

use frechet::potentials::{Bending, Stretch};
use frechet::{Grid, Model, Scene, VelocityVerlet};

const LENGTH: f64 = 0.5;
const CELLS: usize = 100;
/// Mass per length (kg/m).
const DENSITY: f64 = 0.01;
/// Stretch stiffness (N): strains of a few per mille under its own weight.
const STRETCH: f64 = 20.0;
/// Bending stiffness (N·m²): enough to hold the curl against gravity, loosely.
const BENDING: f64 = 1e-4;
/// The curl: radius (m) and turns per metre of hair.
const CURL_RADIUS: f64 = 0.02;
const CURL_TURNS: f64 = 4.0;
const DAMPING: f64 = 0.5;
const GRAVITY: f64 = 9.81;
const DURATION: f64 = 3.0;
const FPS: f64 = 30.0;

fn main() -> ExitCode {
    common::main("string", run)
}

/// The helix of the curl, its axis along x, through the root at the origin; `q` is arc
/// length along the hair.
fn helix(q: f64) -> [f64; 3] {
    let omega = 2.0 * std::f64::consts::PI * CURL_TURNS;
    let a = CURL_RADIUS;
    // Unit speed: a² ω² + b² = 1.
    let b = (1.0 - (a * omega).powi(2)).sqrt();
    let phase = omega * q;
    [b * q, a * (phase.cos() - 1.0), a * phase.sin()]
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let grid = Grid::<f64, 1>::from_box_cells([0.0], [LENGTH], [CELLS])?;
    let h = grid.spacing()[0];
    let tol = 0.25 * h;
    let model = Model::builder(grid)
        .rest_shape(|q: &[f64; 1]| helix(q[0]))
        .potential(Stretch::new([STRETCH]))
        .potential(Bending::new([BENDING]))
        .mass_density(DENSITY)
        .gravity([0.0, -GRAVITY, 0.0])
        .damping(DAMPING)
        .pin_where(move |q: &[f64; 1]| q[0] < tol)
        .build()?;

    // Half the stable step of velocity Verlet at rest, from the largest eigenvalue of M⁻¹H.
    let dt = 0.5 * model.stable_time_step(&model.rest_state())?;
    let (dt, frame_every, steps) = common::frame_timing(dt, FPS, DURATION);

    common::clear_frames(dir)?;
    let state = model.rest_state();
    let integrator = VelocityVerlet::new(&model);
    let nodes = model.grid().inside_count();
    let mut scene = Scene::new(model, state, integrator, dt);
    scene.write_frames(dir, frame_every)?;
    let summary = scene.run(steps)?;
    println!("string ({nodes} nodes, dt = {dt:.3e} s): {summary}");

    common::check_frames(dir, summary.frames, nodes)?;
    println!(
        "{} OBJ polylines ({FPS} fps) in {}/frame_*.obj; import them into Blender as an OBJ \
         sequence, or open any frame in an OBJ viewer that shows lines",
        summary.frames,
        dir.display()
    );
    Ok(())
}

//! Declaring new energies next to the built-ins: a membrane that resists any change of the
//! metric `<∂_j r, ∂_k r>` (the diagonal and both ordered pairs off it), and a tether that pulls
//! the body towards its rest shape with a stiffness that varies over Q. The macro derives their
//! Euler–Lagrange operators, printed here, and the exact discrete forces the simulation uses.
//!
//! The body is a 32 × 32 sheet, 1 m × 1 m, tethered around its centre only, that drapes under
//! gravity like a cloth over a soft pole.
//!
//! ```text
//! cargo run --release --example custom_potential [OUTPUT_DIR]
//! ```
//!
//! Writes one Wavefront OBJ per frame into `OUTPUT_DIR` (default `out/custom_potential`), y up.

mod common;

use std::path::Path;
use std::process::ExitCode;

use frechet::potentials::Bending;
use frechet::{Field, Grid, Model, Potential, Scene, VelocityVerlet};

frechet::potential! {
    /// A membrane in the full metric: `Σ_j Σ_k c (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>)²`. Its
    /// diagonal terms resist stretch, its off-diagonal ones shear, with one coefficient.
    pub struct Metric {
        /// Stiffness (N/m).
        c: scalar,
    }
    density = sum(j) sum(k) c * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;

    /// Springs from every point to its rest position, `w(q) |r − s|²`, with stiffness
    /// `w(q)` (N/m³) given as a field over Q.
    pub struct Tether {
        w: field,
    }
    density = w * |r - s|^2;
}

const NODES: usize = 32;
const DENSITY: f64 = 0.2;
const METRIC: f64 = 100.0;
const BENDING: f64 = 2e-5;
/// Tether stiffness at the centre, and the radius over which it fades (m).
const TETHER: f64 = 2e4;
const TETHER_RADIUS: f64 = 0.08;
const DAMPING: f64 = 0.5;
const GRAVITY: f64 = 9.81;
const DURATION: f64 = 2.0;
const FPS: f64 = 30.0;

fn main() -> ExitCode {
    common::main("custom_potential", run)
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let metric = Metric::<f64, 2>::new(METRIC);
    let tether = Tether::<f64, 2>::new(Field::new(|q: &[f64; 2]| {
        let r2 = (q[0] - 0.5).powi(2) + (q[1] - 0.5).powi(2);
        TETHER * (-r2 / (TETHER_RADIUS * TETHER_RADIUS)).exp()
    }));
    for (name, el) in [
        (
            Potential::<f64, 2, 3>::name(&metric),
            Potential::<f64, 2, 3>::euler_lagrange(&metric),
        ),
        (
            Potential::<f64, 2, 3>::name(&tether),
            Potential::<f64, 2, 3>::euler_lagrange(&tether),
        ),
    ] {
        println!("δE/δr of {name}:\n    {el}");
    }

    let cells = NODES - 1;
    let grid = Grid::<f64, 2>::from_box_cells([0.0; 2], [1.0; 2], [cells, cells])?;
    let model = Model::builder(grid)
        .rest_shape(|q: &[f64; 2]| [q[0] - 0.5, 0.0, q[1] - 0.5])
        .potential(metric)
        .potential(Bending::new([BENDING; 2]))
        .potential(tether)
        .mass_density(DENSITY)
        .gravity([0.0, -GRAVITY, 0.0])
        .damping(DAMPING)
        .build()?;

    // Half the stable step of velocity Verlet at rest, from the largest eigenvalue of M⁻¹H:
    // the custom potential's second variation is generated like its force.
    let dt = 0.5 * model.stable_time_step(&model.rest_state())?;
    let (dt, frame_every, steps) = common::frame_timing(dt, FPS, DURATION);

    common::clear_frames(dir)?;
    let state = model.rest_state();
    let integrator = VelocityVerlet::new(&model);
    let nodes = model.grid().inside_count();
    let mut scene = Scene::new(model, state, integrator, dt);
    scene.write_frames(dir, frame_every)?;
    let summary = scene.run(steps)?;
    println!("custom_potential ({NODES}×{NODES} nodes, dt = {dt:.3e} s): {summary}");

    common::check_frames(dir, summary.frames, nodes)?;
    println!(
        "{} OBJ frames ({FPS} fps) in {}/frame_*.obj; import them into Blender as an OBJ \
         sequence, or open any frame in an OBJ viewer",
        summary.frames,
        dir.display()
    );
    Ok(())
}

//! A surface in R⁴ curls up into its rest shape, a patch of the Clifford torus
//! `s(u, v) = (cos u, sin u, cos v, sin v) / √2`: flat (it has zero Gaussian curvature), so the
//! body starts as a nearly flat sheet of the same metric and only bending has work to do, while
//! stretch and shear keep the metric. There is no gravity: every force is internal.
//!
//! ```text
//! cargo run --release --example sheet_in_r4 [OUTPUT_DIR]
//! ```
//!
//! Writes one Wavefront OBJ per frame into `OUTPUT_DIR` (default `out/sheet_in_r4`): vertices
//! are the first three coordinates; each is followed by a `#x w` comment line with the fourth,
//! which OBJ readers skip.

mod common;

use std::f64::consts::FRAC_1_SQRT_2;
use std::path::Path;
use std::process::ExitCode;

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model, Scene, VelocityVerlet};

const NODES: usize = 40;
/// The patch `(u, v) ∈ [0, SPAN]²` (radians; a full torus is 2π).
const SPAN: f64 = 4.0;
const DENSITY: f64 = 1.0;
/// Stretch and shear hold the metric; bending drives the motion.
const STRETCH: f64 = 1000.0;
const SHEAR: f64 = 200.0;
const BENDING: f64 = 5.0;
/// How far along from the flat sheet to the torus the body starts: enough to give every
/// site's curvature a direction (the gradient of `|∂²r|` at zero is zero).
const START: f64 = 0.1;
const DAMPING: f64 = 0.3;
const DURATION: f64 = 6.0;
const FPS: f64 = 30.0;

fn main() -> ExitCode {
    common::main("sheet_in_r4", run)
}

fn torus(q: &[f64; 2]) -> [f64; 4] {
    let (u, v) = (q[0], q[1]);
    [u.cos(), u.sin(), v.cos(), v.sin()].map(|c| FRAC_1_SQRT_2 * c)
}

/// The flat sheet with the torus's metric, touching it at `q = 0`.
fn flat(q: &[f64; 2]) -> [f64; 4] {
    [
        FRAC_1_SQRT_2,
        FRAC_1_SQRT_2 * q[0],
        FRAC_1_SQRT_2,
        FRAC_1_SQRT_2 * q[1],
    ]
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let cells = NODES - 1;
    let grid = Grid::<f64, 2>::from_box_cells([0.0; 2], [SPAN; 2], [cells, cells])?;
    let model = Model::builder(grid)
        .rest_shape(torus)
        .potential(Stretch::new([STRETCH; 2]))
        .potential(Shear::new([[SHEAR; 2]; 2]))
        .potential(Bending::new([BENDING; 2]))
        .mass_density(DENSITY)
        .damping(DAMPING)
        .build()?;

    let mut state = model.rest_state();
    for i in model.grid().nodes() {
        let q = model.grid().q(i);
        let (f, t) = (flat(&q), torus(&q));
        state.x[i] = core::array::from_fn(|d| (1.0 - START) * f[d] + START * t[d]);
    }

    let start = state.x.clone();
    // Half the stable step of velocity Verlet at the start state (second variation).
    let dt = 0.5 * model.stable_time_step(&state)?;
    let (dt, frame_every, steps) = common::frame_timing(dt, FPS, DURATION);

    common::clear_frames(dir)?;
    let integrator = VelocityVerlet::new(&model);
    let nodes = model.grid().inside_count();
    let mut scene = Scene::new(model, state, integrator, dt);
    scene.write_frames(dir, frame_every)?;
    let summary = scene.run(steps)?;
    println!("sheet_in_r4 ({NODES}×{NODES} nodes in R^4, dt = {dt:.3e}): {summary}");

    // How far the body curled: the mean curvature `|∂²_j r|` over the interior nodes, which
    // (unlike positions) does not see the rigid motions of R⁴ the body is free to make.
    let grid = scene.model().grid();
    println!(
        "mean |d²r/dq_j²|: {:.3} at the start, {:.3} at the end, {:.3} on the torus",
        mean_curvature(grid, &start),
        mean_curvature(grid, &scene.state().x),
        mean_curvature(grid, scene.model().rest_shape())
    );

    common::check_frames(dir, summary.frames, nodes)?;
    println!(
        "{} OBJ frames ({FPS} fps) in {}/frame_*.obj: (x, y, z) as vertices, w in `#x` lines; \
         import them into Blender as an OBJ sequence, or open any frame in an OBJ viewer",
        summary.frames,
        dir.display()
    );
    Ok(())
}

/// The mean over the nodes with both neighbours along an axis of `|∂²_j r|`, both axes.
fn mean_curvature(grid: &Grid<f64, 2>, x: &[[f64; 4]]) -> f64 {
    let (n, stride, h) = (grid.counts(), grid.strides(), grid.spacing());
    let (mut sum, mut count) = (0.0, 0usize);
    for j in 0..2 {
        for i in grid.nodes() {
            let p = grid.multi_index(i);
            if p[j] == 0 || p[j] + 1 == n[j] {
                continue;
            }
            let (a, b, c) = (x[i - stride[j]], x[i], x[i + stride[j]]);
            let k2: f64 = (0..4)
                .map(|d| ((a[d] - 2.0 * b[d] + c[d]) / (h[j] * h[j])).powi(2))
                .sum();
            sum += k2.sqrt();
            count += 1;
        }
    }
    sum / count as f64
}

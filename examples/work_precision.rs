//! Work–precision of the time integrators on a small cloth: for symplectic Euler, velocity
//! Verlet and RK4 at several time steps, in f64 and f32, the position error after 0.2 s
//! against what the run cost.
//!
//! ```text
//! cargo run --release --example work_precision [OUTPUT_DIR]
//! ```
//!
//! Prints the table and writes `work_precision.csv` and `work_precision.svg` (error against
//! wall time, log-log) into `OUTPUT_DIR` (default `out/work_precision`).

// Only the output folder is needed: this example writes no frames.
#[allow(dead_code)]
mod common;

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::process::ExitCode;

use frechet::measure::{IntegratorKind, ModelFactory, Precision, Sweep, WorkPrecision};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model, ModelBuilder, Real};
use plotters::prelude::*;

/// Nodes per side.
const NODES: usize = 16;
/// The cloth of the `hanging_cloth` example (1 m square, light cotton), without its air drag
/// so that energy drift is the integrators' alone.
const SIDE: f64 = 1.0;
const DENSITY: f64 = 0.2;
const STRETCH: f64 = 200.0;
const SHEAR: f64 = 20.0;
const BENDING: f64 = 2e-5;
const GRAVITY: f64 = 9.81;
/// Simulated time (s).
const FINAL_TIME: f64 = 0.2;
/// Time steps (s): the largest is near the stability limit of the symplectic integrators on
/// this grid (about 1e-3 s), each next one half the last.
const DTS: [f64; 4] = [4e-4, 2e-4, 1e-4, 5e-5];

/// The cloth, held at the two corners at `q_1 = 0`, falling from the horizontal.
struct Cloth;

impl ModelFactory<2, 3> for Cloth {
    fn builder<T: Real>(&self) -> frechet::Result<ModelBuilder<T, 2, 3>> {
        let cells = NODES - 1;
        let side = T::from_f64(SIDE);
        let grid = Grid::<T, 2>::from_box_cells([T::ZERO; 2], [side; 2], [cells, cells])?;
        let tol = T::from_f64(0.25) * grid.spacing()[0];
        let c = T::from_f64;
        Ok(Model::builder(grid)
            .rest_shape(|q: &[T; 2]| [q[0], T::ZERO, q[1]])
            .potential(Stretch::new([c(STRETCH); 2]))
            .potential(Shear::new([[c(SHEAR); 2]; 2]))
            .potential(Bending::new([c(BENDING); 2]))
            .mass_density(c(DENSITY))
            .gravity([T::ZERO, c(-GRAVITY), T::ZERO])
            .pin_where(move |q: &[T; 2]| q[1] < tol && (q[0] < tol || q[0] > side - tol)))
    }
}

fn main() -> ExitCode {
    common::main("work_precision", run)
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let table = Sweep::new(FINAL_TIME, DTS).run(&Cloth)?;
    println!("work–precision, {NODES}×{NODES} cloth to t = {FINAL_TIME} s:\n\n{table}\n");

    std::fs::create_dir_all(dir)?;
    let csv = dir.join("work_precision.csv");
    table.write_csv(BufWriter::new(File::create(&csv)?))?;
    let svg = dir.join("work_precision.svg");
    plot(&table, &svg)?;
    println!("wrote {} and {}", csv.display(), svg.display());
    Ok(())
}

/// Max position error against wall time, log-log, one line per integrator and precision.
fn plot(table: &WorkPrecision, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    // Blown-up runs have infinite error and no place on a log axis.
    let shown = || {
        table
            .runs
            .iter()
            .filter(|r| r.max_error.is_finite() && r.max_error > 0.0)
    };
    let range = |f: fn(&frechet::measure::Run) -> f64| {
        let (lo, hi) = shown().map(f).fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        // A margin so that end points do not sit on the frame.
        lo / 1.5..hi * 1.5
    };
    let wall = range(|r| r.wall.as_secs_f64() * 1e3);
    let error = range(|r| r.max_error);

    let root = SVGBackend::new(path, (800, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{NODES}×{NODES} cloth to t = {FINAL_TIME} s"),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(wall.log_scale(), error.log_scale())?;
    chart
        .configure_mesh()
        .x_desc("wall time (ms)")
        .y_desc("max position error vs reference (m)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;

    let colours = [RED, BLUE, GREEN];
    for (k, kind) in IntegratorKind::ALL.into_iter().enumerate() {
        for precision in [Precision::F64, Precision::F32] {
            let points: Vec<(f64, f64)> = table
                .series(kind, precision)
                .filter(|r| r.max_error.is_finite() && r.max_error > 0.0)
                .map(|r| (r.wall.as_secs_f64() * 1e3, r.max_error))
                .collect();
            if points.is_empty() {
                continue;
            }
            // f64 solid with filled marks, f32 thinner with open ones.
            let colour = colours[k];
            let (line, filled) = match precision {
                Precision::F64 => (colour.stroke_width(2), true),
                Precision::F32 => (colour.mix(0.6).stroke_width(1), false),
            };
            chart
                .draw_series(LineSeries::new(points.clone(), line))?
                .label(format!("{kind} {precision}"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], line));
            let mark = if filled { line.filled() } else { line };
            chart.draw_series(points.into_iter().map(|p| Circle::new(p, 4, mark)))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

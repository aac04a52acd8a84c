//! Work–precision of the time integrators on two small cloths: the position error at the end
//! of a run against a converged reference, and what the run cost, for symplectic Euler,
//! velocity Verlet and RK4 (explicit) and backward Euler, its linearisation and BDF2
//! (implicit), in f64 and f32.
//!
//! - *soft*: the cloth of `hanging_cloth` (stretch 200 N/m), 0.2 s;
//! - *stiff*: stretch 1e5 N/m (ten times `stiff_cloth`'s), 0.25 s, where the explicit
//!   integrators must step below the stability limit (`Model::stable_time_step`) and the
//!   implicit ones run at frame-rate steps, 1/60 to 1/480 s.
//!
//! ```text
//! cargo run --release --example work_precision [OUTPUT_DIR]
//! ```
//!
//! Prints the tables and writes `work_precision_{soft,stiff}.csv`, and `work_precision.svg` and
//! `work_precision.png` (max error against wall time, log-log, a panel per case) into
//! `OUTPUT_DIR` (default `out/work_precision`).

// Only the output folder is needed: this example writes no frames.
#[allow(dead_code)]
mod common;

use std::error::Error;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use frechet::measure::{IntegratorKind, ModelFactory, Precision, Run, Sweep, WorkPrecision};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model, ModelBuilder, Real};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Nodes per side, both cases.
const NODES: usize = 16;
/// 1 m square, light cotton, without air drag so that energy drift is the integrators' alone.
const SIDE: f64 = 1.0;
const DENSITY: f64 = 0.2;
const GRAVITY: f64 = 9.81;

/// The coefficients of the `hanging_cloth` example.
const SOFT: Cloth = Cloth {
    stretch: 200.0,
    shear: 20.0,
    bending: 2e-5,
};
/// Simulated time of the soft case (s).
const SOFT_TIME: f64 = 0.2;
/// Explicit steps of the soft case (s): the largest near the stability limit of the
/// symplectic integrators (about 1e-3 s), each next one half the last.
const SOFT_DTS: [f64; 4] = [4e-4, 2e-4, 1e-4, 5e-5];

/// Ten times the stretch and shear of the `stiff_cloth` example (500 times the soft stretch),
/// so that this coarse grid's explicit stable step (4.7e-5 s) is near that example's on its
/// finer grid (3.5e-5 s).
const STIFF: Cloth = Cloth {
    stretch: 1e5,
    shear: 1e4,
    bending: 1e-4,
};
/// Simulated time of the stiff case (s): a whole number of steps at each implicit step.
const STIFF_TIME: f64 = 0.25;
/// Explicit steps of the stiff case as fractions of the stable step at rest.
const STIFF_FRACTIONS: [f64; 3] = [0.8, 0.4, 0.2];

/// Implicit steps, both cases (s): one to eight steps a frame at 60 frames a second.
const IMPLICIT_DTS: [f64; 4] = [1.0 / 60.0, 1.0 / 120.0, 1.0 / 240.0, 1.0 / 480.0];

/// A cloth held at the two corners at `q_1 = 0`, falling from the horizontal.
#[derive(Clone, Copy)]
struct Cloth {
    stretch: f64,
    shear: f64,
    bending: f64,
}

impl ModelFactory<2, 3> for Cloth {
    fn builder<T: Real>(&self) -> frechet::Result<ModelBuilder<T, 2, 3>> {
        let cells = NODES - 1;
        let side = T::from_f64(SIDE);
        let grid = Grid::<T, 2>::from_box_cells([T::ZERO; 2], [side; 2], [cells, cells])?;
        let tol = T::from_f64(0.25) * grid.spacing()[0];
        let c = T::from_f64;
        Ok(Model::builder(grid)
            .rest_shape(|q: &[T; 2]| [q[0], T::ZERO, q[1]])
            .potential(Stretch::new([c(self.stretch); 2]))
            .potential(Shear::new([[c(self.shear); 2]; 2]))
            .potential(Bending::new([c(self.bending); 2]))
            .mass_density(c(DENSITY))
            .gravity([T::ZERO, c(-GRAVITY), T::ZERO])
            .pin_where(move |q: &[T; 2]| q[1] < tol && (q[0] < tol || q[0] > side - tol)))
    }
}

/// The subset of DejaVu Sans (printable ASCII and a few symbols, 21 KB) that the PNG's text is
/// drawn in: a bitmap has no text without a font, and a subset embedded here keeps the
/// example off system fonts and their loaders. Its licence is in `examples/fonts/`.
const FONT: &[u8] = include_bytes!("fonts/DejaVuSans-subset.ttf");

fn main() -> ExitCode {
    common::main("work_precision", run)
}

fn run(dir: &Path) -> Result<(), Box<dyn Error>> {
    let start = Instant::now();
    let soft = Sweep::new(SOFT_TIME, SOFT_DTS)
        .dts_for(IntegratorKind::IMPLICIT, IMPLICIT_DTS)
        .run(&SOFT)?;
    println!(
        "soft: {NODES}×{NODES} cloth, stretch {} N/m, to t = {SOFT_TIME} s:\n\n{soft}\n",
        SOFT.stretch
    );

    let model = STIFF.builder::<f64>()?.build()?;
    let stable = model.stable_time_step(&model.rest_state())?;
    let explicit = STIFF_FRACTIONS.map(|f| f * stable);
    // The reference (RK4) at half the smallest explicit step: a tenth of the stable step,
    // where RK4's error (its Richardson estimate is printed) is far below every other run's.
    let stiff = Sweep::new(STIFF_TIME, explicit)
        .dts_for(IntegratorKind::IMPLICIT, IMPLICIT_DTS)
        .reference_refinement(2)
        .run(&STIFF)?;
    println!(
        "stiff: {NODES}×{NODES} cloth, stretch {} N/m (stable explicit step {stable:.3e} s at \
         rest), to t = {STIFF_TIME} s:\n\n{stiff}\n",
        STIFF.stretch
    );

    std::fs::create_dir_all(dir)?;
    for (name, table) in [("soft", &soft), ("stiff", &stiff)] {
        let csv = dir.join(format!("work_precision_{name}.csv"));
        table.write_csv(BufWriter::new(File::create(&csv)?))?;
    }
    let cases = [
        Case {
            title: format!("soft: stretch {} N/m, to {SOFT_TIME} s", SOFT.stretch),
            table: &soft,
        },
        Case {
            title: format!(
                "stiff: stretch {:.0e} N/m, to {STIFF_TIME} s",
                STIFF.stretch
            ),
            table: &stiff,
        },
    ];
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| "the embedded font does not parse")?;
    let svg = dir.join("work_precision.svg");
    plot(SVGBackend::new(&svg, SIZE).into_drawing_area(), &cases)?;
    let png = dir.join("work_precision.png");
    write_png(&png, &cases)?;
    println!(
        "wrote {}, {}, and the tables as CSV, in {:.1} s",
        svg.display(),
        png.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// One panel of the plot.
struct Case<'a> {
    title: String,
    table: &'a WorkPrecision,
}

/// The plot's size in pixels: a panel per case, side by side.
const SIZE: (u32, u32) = (1400, 600);

/// Renders the plot into an RGB buffer and encodes it: plotters' bitmap backend without its
/// `image` encoder, so that the PNG costs the `png` crate alone.
fn write_png(path: &Path, cases: &[Case]) -> Result<(), Box<dyn Error>> {
    let (w, h) = SIZE;
    let mut rgb = vec![0u8; 3 * w as usize * h as usize];
    plot(
        BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area(),
        cases,
    )?;
    let mut encoder = png::Encoder::new(BufWriter::new(File::create(path)?), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&rgb)?;
    writer.finish()?;
    Ok(())
}

/// An integrator's colour, the same in every panel.
fn colour(kind: IntegratorKind) -> RGBColor {
    match kind {
        IntegratorKind::SymplecticEuler => RGBColor(214, 39, 40),
        IntegratorKind::VelocityVerlet => RGBColor(31, 119, 180),
        IntegratorKind::Rk4 => RGBColor(44, 160, 44),
        IntegratorKind::BackwardEuler => RGBColor(255, 127, 14),
        IntegratorKind::LinearisedBackwardEuler => RGBColor(148, 103, 189),
        IntegratorKind::Bdf2 => RGBColor(23, 190, 207),
    }
}

/// Whether a run has a place on a log axis: blown-up and failed runs have infinite error.
fn shown(r: &Run) -> bool {
    r.failure.is_none() && r.max_error.is_finite() && r.max_error > 0.0
}

/// Max position error against wall time, log-log, one line per integrator and precision, a
/// panel per case.
fn plot<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    cases: &[Case],
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(
        "max position error against wall time (f64: solid, filled marks; f32: thin, open marks)",
        ("sans-serif", 20),
    )?;
    let panels = root.split_evenly((1, cases.len()));
    for (area, case) in panels.iter().zip(cases) {
        panel(area, case)?;
    }
    root.present()?;
    Ok(())
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    case: &Case,
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let range = |f: fn(&Run) -> f64| {
        let (lo, hi) = case
            .table
            .runs
            .iter()
            .filter(|r| shown(r))
            .map(f)
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        // A margin so that end points do not sit on the frame.
        lo / 1.5..hi * 1.5
    };
    let wall = range(|r| r.wall.as_secs_f64() * 1e3);
    let error = range(|r| r.max_error);
    let mut chart = ChartBuilder::on(area)
        .caption(&case.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(wall.log_scale(), error.log_scale())?;
    chart
        .configure_mesh()
        // Few labels: a log axis over less than a decade otherwise labels every hundred.
        .x_labels(5)
        .y_labels(10)
        .x_desc("wall time (ms)")
        .y_desc("max position error vs reference (m)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;

    for kind in IntegratorKind::ALL {
        for precision in [Precision::F64, Precision::F32] {
            let points: Vec<(f64, f64)> = case
                .table
                .series(kind, precision)
                .filter(|r| shown(r))
                .map(|r| (r.wall.as_secs_f64() * 1e3, r.max_error))
                .collect();
            if points.is_empty() {
                continue;
            }
            let c = colour(kind);
            let (line, filled) = match precision {
                Precision::F64 => (c.stroke_width(2), true),
                Precision::F32 => (c.mix(0.6).stroke_width(1), false),
            };
            let series = chart.draw_series(LineSeries::new(points.clone(), line))?;
            // One legend entry an integrator; the caption says which line is which precision.
            if precision == Precision::F64 {
                series
                    .label(kind.name())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], line));
            }
            let mark = if filled { line.filled() } else { line };
            chart.draw_series(points.into_iter().map(|p| Circle::new(p, 4, mark)))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

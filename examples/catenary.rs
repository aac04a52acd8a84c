//! The catenary of a stiff cable by statics: 65 nodes, rest length 1 m, hung between pins
//! 0.8 m apart under its own weight (stretch stiffness 1e6 N), solved by Newton's method with
//! projected Hessians from the straight slack line, and compared with the inextensible
//! catenary `y = a cosh(x / a)`, `2 a sinh(d / 2a) = L`.
//!
//! ```text
//! cargo run --release --example catenary [OUTPUT_DIR]
//! ```
//!
//! Writes the equilibrium as a polyline OBJ into `OUTPUT_DIR` (default `out/catenary`).

mod common;

use std::path::Path;
use std::process::ExitCode;

use frechet::potentials::Stretch;
use frechet::{FrameWriter, Grid, Model, NewtonOptions};

const NODES: usize = 65;
const LENGTH: f64 = 1.0;
const SPAN: f64 = 0.8;
const STIFFNESS: f64 = 1e6;
const GRAVITY: f64 = 9.81;

fn main() -> ExitCode {
    common::main("catenary", run)
}

/// The sag of the inextensible catenary of length `l` between points `d` apart.
fn catenary_sag(l: f64, d: f64) -> f64 {
    // `2 a sinh(d / 2a)` falls from infinity to `d` as `a` grows: bisect in log space.
    let (mut lo, mut hi) = (1e-6f64, 1e6f64);
    for _ in 0..200 {
        let a = (lo * hi).sqrt();
        if 2.0 * a * (d / (2.0 * a)).sinh() > l {
            lo = a;
        } else {
            hi = a;
        }
    }
    let a = (lo * hi).sqrt();
    a * ((d / (2.0 * a)).cosh() - 1.0)
}

fn run(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let grid = Grid::<f64, 1>::from_box_nodes([0.0], [LENGTH], [NODES])?;
    let model = Model::builder(grid)
        .rest_shape(|q: &[f64; 1]| [q[0], 0.0, 0.0])
        .potential(Stretch::new([STIFFNESS]))
        .gravity([0.0, -GRAVITY, 0.0])
        .pin_nodes([0, NODES - 1])
        .build()?;
    let mut x: Vec<[f64; 3]> = (0..NODES)
        .map(|i| [SPAN * i as f64 / (NODES - 1) as f64, 0.0, 0.0])
        .collect();
    let start = std::time::Instant::now();
    let report = model.equilibrium(&mut x, 0.0, &NewtonOptions::default())?;
    let wall = start.elapsed();
    let sag = -x.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    let want = catenary_sag(LENGTH, SPAN);
    println!(
        "catenary ({NODES} nodes, stiffness {STIFFNESS:e} N): equilibrium in {} Newton \
         iterations ({wall:.2?}), residual {:.1e} N; sag {sag:.6} m against {want:.6} m \
         inextensible ({:+.3}%)",
        report.iterations,
        report.residual,
        100.0 * (sag - want) / want
    );
    common::clear_frames(dir)?;
    FrameWriter::new(dir)?.write(model.grid(), &x, 0.0)?;
    common::check_frames(dir, 1, NODES)?;
    println!("the cable as an OBJ polyline in {}/", dir.display());
    Ok(())
}

//! What every example shares: its entry point, its time steps, where its frames go, and a
//! check that they were written.

use std::error::Error;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Runs an example in its output folder, reporting its error (if any) on stderr and in the
/// exit code.
pub fn main(name: &str, run: impl FnOnce(&Path) -> Result<(), Box<dyn Error>>) -> ExitCode {
    match run(&output_dir(name)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `(dt, frame_every, steps)`: the largest step not above `stable_dt` that divides the frame
/// interval `1 / fps` evenly, the steps per frame, and the steps of `duration` seconds, so
/// frames fall exactly on the frame times.
// The implicit examples step once per frame and need no fitting of steps to frames.
#[allow(dead_code)]
pub fn frame_timing(stable_dt: f64, fps: f64, duration: f64) -> (f64, usize, usize) {
    let frame_every = ((1.0 / fps) / stable_dt).ceil() as usize;
    let dt = 1.0 / fps / frame_every as f64;
    let steps = (duration * fps).round() as usize * frame_every;
    (dt, frame_every, steps)
}

/// The output folder: the first command-line argument, or `out/<name>`.
fn output_dir(name: &str) -> PathBuf {
    std::env::args_os()
        .nth(1)
        .map_or_else(|| Path::new("out").join(name), PathBuf::from)
}

/// Removes frames of an earlier run, so that a longer old sequence does not leave its tail
/// behind in the folder.
pub fn clear_frames(dir: &Path) -> std::io::Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.starts_with("frame_") && name.ends_with(".obj") {
            std::fs::remove_file(&path)?;
        }
    }
    Ok(())
}

/// Checks that `frames` frames were written and that the last one holds every node.
pub fn check_frames(dir: &Path, frames: usize, nodes: usize) -> Result<(), String> {
    let count = std::fs::read_dir(dir)
        .map_err(|e| format!("cannot read {}: {e}", dir.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_str()
                .is_some_and(|n| n.starts_with("frame_"))
        })
        .count();
    if count != frames || frames == 0 {
        return Err(format!(
            "expected {frames} frames in {}, found {count}",
            dir.display()
        ));
    }
    let last = dir.join(format!("frame_{:05}.obj", frames - 1));
    let text = std::fs::read_to_string(&last)
        .map_err(|e| format!("cannot read {}: {e}", last.display()))?;
    let vertices = text.lines().filter(|l| l.starts_with("v ")).count();
    let finite = text
        .lines()
        .filter(|l| l.starts_with("v "))
        .flat_map(|l| l.split_whitespace().skip(1))
        .all(|c| c.parse::<f64>().is_ok_and(f64::is_finite));
    if vertices != nodes || !finite {
        return Err(format!(
            "{} has {vertices} vertices (expected {nodes}){}",
            last.display(),
            if finite {
                ""
            } else {
                " and non-finite coordinates"
            }
        ));
    }
    Ok(())
}

/// Nodes per side of [`stiff_cloth`].
#[allow(dead_code)]
pub const STIFF_CLOTH_NODES: usize = 64;

/// The scene of the `stiff_cloth` example: a square of cloth, 1 m × 1 m on a 64 × 64 grid,
/// stretch stiffness 1e4 N/m, light damping, held at the two corners at `q_1 = 0`, from the
/// horizontal.
#[allow(dead_code)]
pub fn stiff_cloth() -> frechet::Result<frechet::Model<f64, 2, 3>> {
    stiff_cloth_of(1e4, STIFF_CLOTH_NODES)
}

/// [`stiff_cloth`] of stretch stiffness `stretch` (shear a tenth of it) on `nodes × nodes`.
#[allow(dead_code)]
pub fn stiff_cloth_of(stretch: f64, nodes: usize) -> frechet::Result<frechet::Model<f64, 2, 3>> {
    use frechet::potentials::{Bending, Shear, Stretch};
    const SIDE: f64 = 1.0;
    let cells = nodes.saturating_sub(1);
    let grid = frechet::Grid::<f64, 2>::from_box_cells([0.0; 2], [SIDE; 2], [cells, cells])?;
    let tol = 0.25 * grid.spacing()[0];
    frechet::Model::builder(grid)
        .rest_shape(|q: &[f64; 2]| [q[0], 0.0, q[1]])
        // At 1e4, stretch fifty times the `hanging_cloth` example's; mass per area 0.2 kg/m².
        .potential(Stretch::new([stretch; 2]))
        .potential(Shear::new([[0.1 * stretch; 2]; 2]))
        .potential(Bending::new([1e-4; 2]))
        .mass_density(0.2)
        .gravity([0.0, -9.81, 0.0])
        .damping(0.2)
        .pin_where(move |q: &[f64; 2]| q[1] < tol && (q[0] < tol || q[0] > SIDE - tol))
        .build()
}

/// The largest distance between a node of `a` and the same node of `b`.
#[allow(dead_code)]
pub fn largest_distance(a: &frechet::State<f64, 3>, b: &frechet::State<f64, 3>) -> f64 {
    a.x.iter()
        .zip(&b.x)
        .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
}

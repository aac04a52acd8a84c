//! The cloth of an outside, hand-written baseline program (`cloth_ref`, see `BENCHMARKS.md`,
//! "Against an outside baseline"): stretch + shear + bending on the reference scheme on an
//! `N × N` grid over the unit square, a cylinder patch as the rest shape and a smooth
//! deformation of it as the state; the median time of one `internal_force`, warm, on one
//! thread and in a pool of two, in the baseline's output format, so that a script can run
//! both programs side by side.
//!
//! ```text
//! cargo bench --bench cloth_ref_scene -- 64,256,1024 [REPETITIONS]
//! ```
//!
//! Prints `RESULT frechet_serial|frechet_rayon2 N=… E=… sumabsF=… sec=… reps=…` per `N`, the
//! energy and the sum over nodes and components of `|F|` being what the baseline prints too
//! (the two programs must agree on them before their times mean anything).

use std::f64::consts::PI;
use std::process::ExitCode;
use std::time::Instant;

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model};

/// The rest shape's cylinder radius and the coefficients of the baseline.
const RADIUS: f64 = 0.5;
const STRETCH: f64 = 100.0;
const SHEAR: f64 = 10.0;
const BENDING: f64 = 0.01;

fn rest(q: &[f64; 2]) -> [f64; 3] {
    [
        RADIUS * (q[0] / RADIUS).sin(),
        q[1],
        RADIUS * (1.0 - (q[0] / RADIUS).cos()),
    ]
}

fn deformed(q: &[f64; 2]) -> [f64; 3] {
    let s = rest(q);
    [
        s[0] + 0.05 * ((3.0 * PI * q[0]).sin() * (2.0 * PI * q[1]).cos()),
        s[1] + 0.05 * (2.0 * PI * q[0] * q[1]).sin(),
        s[2] + 0.05 * ((PI * q[0]).cos() * (3.0 * PI * q[1]).sin()),
    ]
}

fn main() -> ExitCode {
    // `cargo bench` passes `--bench` first.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let sizes: Option<Vec<usize>> = args
        .first()
        .map(|a| a.split(',').map(str::parse).collect::<Result<_, _>>().ok())
        .unwrap_or(None);
    let reps = args.get(1).map_or(Ok(0), |r| r.parse::<usize>());
    let (Some(sizes), Ok(reps)) = (sizes, reps) else {
        eprintln!("usage: cloth_ref_scene N[,N...] [REPETITIONS]");
        return ExitCode::from(2);
    };
    for n in sizes {
        if let Err(e) = measure(n, reps) {
            eprintln!("cloth_ref_scene: N = {n}: {e}");
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}

fn measure(n: usize, reps: usize) -> Result<(), Box<dyn std::error::Error>> {
    let grid = Grid::<f64, 2>::from_box_nodes([0.0; 2], [1.0; 2], [n, n])?;
    let x: Vec<[f64; 3]> = grid.nodes().map(|i| deformed(&grid.q(i))).collect();
    let model = Model::builder(grid)
        .rest_shape(rest)
        .potential(Stretch::new([STRETCH; 2]))
        // The baseline's shear is over the ordered pairs (1, 2) and (2, 1).
        .potential(Shear::new([[0.0, SHEAR], [SHEAR, 0.0]]))
        .potential(Bending::new([BENDING; 2]))
        .build()?;
    let mut force = vec![[0.0; 3]; x.len()];
    // About a second of evaluations at the largest size unless told.
    let reps = if reps > 0 {
        reps
    } else {
        (2_000_000 / (n * n)).clamp(5, 400)
    };
    for (name, threads) in [("frechet_serial", 1), ("frechet_rayon2", 2)] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let (energy, times) = pool.install(|| -> frechet::Result<(f64, Vec<f64>)> {
            let energy = model.internal_force(&x, 0.0, &mut force)?;
            let mut times = Vec::with_capacity(reps);
            for _ in 0..reps {
                let start = Instant::now();
                model.internal_force(&x, 0.0, &mut force)?;
                times.push(start.elapsed().as_secs_f64());
            }
            Ok((energy, times))
        })?;
        let mut times = times;
        times.sort_by(f64::total_cmp);
        let sum_abs: f64 = force.iter().flatten().map(|f| f.abs()).sum();
        println!(
            "RESULT {name} N={n} E={energy:.15} sumabsF={sum_abs:.13} sec={:.6e} reps={reps}",
            times[times.len() / 2]
        );
    }
    Ok(())
}

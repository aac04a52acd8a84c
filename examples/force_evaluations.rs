//! Repeated grid force evaluations of stretch + shear + bending on an `N × N` sheet, by the
//! runtime or by the hand-written kernel of the same scheme (`benches/handwritten_grid.rs`),
//! on one thread: the program the instruction counts of `BENCHMARKS.md` profile.
//!
//! ```text
//! cargo run --release --example force_evaluations -- SIDE TYPE N EVALUATIONS
//! ```
//!
//! `SIDE` is `generated`, `handwritten` or `both`, `TYPE` `f64` or `f32`. It prints the
//! fastest evaluation's time per node and the summed energy (so that nothing is optimised
//! away). `both` alternates the two sides evaluation by evaluation and prints each side's
//! fastest time and their ratio: this machine's speed drifts within seconds, and drift then
//! falls on both sides alike.
//! Instructions per node are the difference between two runs that differ only in
//! `EVALUATIONS`, divided by the extra evaluations and the nodes, which leaves out the
//! set-up.

#[path = "../benches/handwritten_grid.rs"]
#[allow(dead_code)]
mod handwritten_grid;

use std::time::Instant;

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model, Real};
use handwritten_grid::{Coefficients, HandGrid};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: force_evaluations generated|handwritten|both f64|f32 N EVALUATIONS";
    let [side, ty, n, evaluations] = &args[..] else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let (Ok(n), Ok(evaluations)) = (n.parse::<usize>(), evaluations.parse::<usize>()) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    if n < 3 || evaluations == 0 {
        eprintln!("N must be at least 3 and EVALUATIONS at least 1");
        std::process::exit(2);
    }
    let sides: &[Side] = match side.as_str() {
        "generated" => &[Side::Generated],
        "handwritten" => &[Side::Handwritten],
        "both" => &[Side::Generated, Side::Handwritten],
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    match ty.as_str() {
        "f64" => run::<f64>(sides, n, evaluations),
        "f32" => run::<f32>(sides, n, evaluations),
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    }
}

/// One side's evaluation: writes the force, returns the energy.
type Evaluation<T> = dyn FnMut(&mut [[T; 3]]) -> T + Send;

#[derive(Clone, Copy)]
enum Side {
    Generated,
    Handwritten,
}

fn run<T: Real>(sides: &[Side], n: usize, evaluations: usize) {
    let t = T::from_f64;
    let grid = Grid::<T, 2>::from_box_nodes([T::ZERO; 2], [T::ONE; 2], [n, n])
        .expect("a box grid of at least 3 × 3 nodes");
    // A curved rest shape, and a state displaced from it by a fixed pattern.
    let rest: Vec<[T; 3]> = (0..grid.len())
        .map(|i| {
            let q = grid.q(i).map(|c| c.to_f64());
            [q[0], q[1], 0.05 * (6.0 * q[0]).sin() * (4.0 * q[1]).cos()].map(t)
        })
        .collect();
    let x: Vec<[T; 3]> = rest
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let d = [
                1e-4 * ((i * 7 % 13) as f64),
                0.0,
                1e-4 * ((i * 5 % 11) as f64),
            ];
            [p[0] + t(d[0]), p[1], p[2] + t(d[2])]
        })
        .collect();
    let c = Coefficients {
        stretch: [t(1.0), t(2.0)],
        shear: [t(0.5), t(0.5)],
        bending: [t(0.01), t(0.02)],
    };
    let evaluation = |side: Side| -> Box<Evaluation<T>> {
        let x = x.clone();
        match side {
            Side::Generated => {
                let model = Model::builder(grid.clone())
                    .rest_positions(rest.clone())
                    .potential(Stretch::new(c.stretch))
                    .potential(Shear::new([[T::ZERO, c.shear[0]], [c.shear[1], T::ZERO]]))
                    .potential(Bending::new(c.bending))
                    // A measurement of speed: f32 on a fine grid is timed even where the
                    // builder would refuse it as too imprecise.
                    .skip_precision_check()
                    .build()
                    .expect("a valid sheet");
                Box::new(move |f| {
                    model
                        .internal_force(&x, T::ZERO, f)
                        .expect("a finite state")
                })
            }
            Side::Handwritten => {
                let hand = HandGrid::new([n, n], grid.spacing(), c, &rest);
                Box::new(move |f| hand.force(&x, f))
            }
        }
    };
    let mut evaluations_of: Vec<Box<Evaluation<T>>> =
        sides.iter().map(|&s| evaluation(s)).collect();
    let mut force = vec![[T::ZERO; 3]; n * n];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool of one thread");
    let mut energy = 0.0;
    let mut best = vec![f64::INFINITY; sides.len()];
    pool.install(|| {
        for _ in 0..evaluations {
            for (evaluate, best) in evaluations_of.iter_mut().zip(&mut best) {
                let start = Instant::now();
                energy += evaluate(&mut force).to_f64();
                *best = best.min(start.elapsed().as_secs_f64());
            }
        }
    });
    let per_node = |t: f64| t * 1e9 / (n * n) as f64;
    if let [generated, handwritten] = best[..] {
        println!(
            "generated {:.2}, hand-written {:.2} ns per node (fastest of {evaluations} alternated), \
             ratio {:.3}, summed energy {energy:.6e}",
            per_node(generated),
            per_node(handwritten),
            generated / handwritten
        );
    } else {
        println!(
            "{:.2} ns per node (fastest of {evaluations}), summed energy {energy:.6e}",
            per_node(best[0])
        );
    }
}

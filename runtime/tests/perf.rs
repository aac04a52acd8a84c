//! Timing probe (ignored by default): stretch + shear + bending on large sheets.
//! Run with `cargo test --release --test perf -- --ignored --nocapture`.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

mod common;

use std::time::Instant;

use common::*;
use frechet_runtime::{Assembly, Grid};

fn probe(n: usize, threads: usize) -> f64 {
    let grid: Grid<f64, 2> = Grid::from_box([0.0; 2], [1.0; 2], [n - 1, n - 1]).unwrap();
    let rest: Vec<[f64; 3]> = (0..grid.len())
        .map(|i| smooth_map(&grid.q(i), 0.1))
        .collect();
    let mut rng = Rng::new(1);
    let x: Vec<[f64; 3]> = rest
        .iter()
        .map(|s| {
            let v: [f64; 3] = rng.vector(1e-3);
            [s[0] + v[0], s[1] + v[1], s[2] + v[2]]
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let parts = [
            Assembly::new(&grid, Stretch { c: [1.0; 2] }, &rest).unwrap(),
            Assembly::new(&grid, Shear { c: [[1.0; 2]; 2] }, &rest).unwrap(),
            Assembly::new(&grid, Bending { c: [1.0; 2] }, &rest).unwrap(),
        ];
        let mut f = vec![[0.0; 3]; grid.len()];
        let reps = (4_000_000 / grid.len()).clamp(3, 200);
        let mut best = f64::MAX;
        for _ in 0..3 {
            let t0 = Instant::now();
            for _ in 0..reps {
                parts[0].force(&x, 0.0, &mut f).unwrap();
                parts[1].add_force(&x, 0.0, &mut f).unwrap();
                parts[2].add_force(&x, 0.0, &mut f).unwrap();
            }
            best = best.min(t0.elapsed().as_secs_f64() / reps as f64);
        }
        let t0 = Instant::now();
        for _ in 0..reps {
            for p in &parts {
                std::hint::black_box(p.energy(&x, 0.0).unwrap());
            }
        }
        let te = t0.elapsed().as_secs_f64() / reps as f64;
        for (k, p) in parts.iter().enumerate() {
            let t0 = Instant::now();
            for _ in 0..reps {
                if k == 0 {
                    p.force(&x, 0.0, &mut f).unwrap();
                } else {
                    p.add_force(&x, 0.0, &mut f).unwrap();
                }
            }
            println!(
                "    n={n} threads={threads} {}: {:.2} ns/node",
                p.name(),
                t0.elapsed().as_secs_f64() / reps as f64 * 1e9 / (n * n) as f64
            );
        }
        println!(
            "    n={n} threads={threads} energy only: {:.2} ns/node",
            te * 1e9 / (n * n) as f64
        );
        best
    })
}

#[test]
#[ignore]
fn force_timing() {
    println!(
        "{:>6} {:>8} {:>12} {:>12} {:>9}",
        "n", "threads", "ms/eval", "ns/node", "speed-up"
    );
    for n in [64, 256, 1024] {
        let t1 = probe(n, 1);
        let t2 = probe(n, 2);
        for (k, t) in [(1, t1), (2, t2)] {
            println!(
                "{n:>6} {k:>8} {:>12.3} {:>12.2} {:>9.2}",
                t * 1e3,
                t * 1e9 / (n * n) as f64,
                t1 / t
            );
        }
    }
}

/// One potential at a time on one thread, for instruction counts (`perf stat`).
#[test]
#[ignore]
fn single_potential_probe() {
    let which = std::env::var("PROBE").unwrap_or_default();
    let n: usize = std::env::var("PROBE_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    let grid: Grid<f64, 2> = Grid::from_box([0.0; 2], [1.0; 2], [n - 1, n - 1]).unwrap();
    let rest: Vec<[f64; 3]> = (0..grid.len())
        .map(|i| smooth_map(&grid.q(i), 0.1))
        .collect();
    let x: Vec<[f64; 3]> = rest
        .iter()
        .map(|s| [s[0] * 1.01, s[1], s[2] + 0.01])
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| {
        let asm = match which.as_str() {
            "shear" => Assembly::new(&grid, Shear { c: [[1.0; 2]; 2] }, &rest).unwrap(),
            "bending" => Assembly::new(&grid, Bending { c: [1.0; 2] }, &rest).unwrap(),
            _ => Assembly::new(&grid, Stretch { c: [1.0; 2] }, &rest).unwrap(),
        };
        let mut f = vec![[0.0; 3]; grid.len()];
        let t0 = Instant::now();
        let reps = 10;
        for _ in 0..reps {
            asm.force(&x, 0.0, &mut f).unwrap();
        }
        let per = t0.elapsed().as_secs_f64() / reps as f64 * 1e9 / (n * n) as f64;
        println!("{}: {per:.2} ns/node", asm.name());
    });
}

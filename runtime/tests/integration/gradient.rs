//! The force is the exact gradient of the discrete energy: `F == -∇E_h` against central
//! finite differences of `E_h`, for every placement the stencil rule produces.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::*;
use frechet_runtime::{Assembly, Field, Grid, Potential};

fn check_gradient<const M: usize, const N: usize, P: Potential<f64, M, N> + 'static>(
    grid: &Grid<f64, M>,
    potential: P,
    seed: u64,
) {
    check_gradient_at(grid, potential, seed, |_| true);
}

fn check_gradient_at<const M: usize, const N: usize, P: Potential<f64, M, N> + 'static>(
    grid: &Grid<f64, M>,
    potential: P,
    seed: u64,
    probe: impl Fn(usize) -> bool,
) {
    let mut rng = Rng::new(seed);
    let name = potential.name();
    let (rest, mut x) = rest_and_state::<M, N>(grid, &mut rng);
    let asm = Assembly::new(grid, potential, &rest).unwrap();
    assert!(asm.site_count() > 0, "{name}: no sites");
    let mut force = vec![[0.0; N]; grid.len()];
    let e0 = asm.force(&x, 0.0, &mut force).unwrap();
    let e1 = asm.energy(&x, 0.0).unwrap();
    assert!(
        (e0 - e1).abs() <= 1e-12 * (1.0 + e1.abs()),
        "{name}: {e0} vs {e1}"
    );
    assert!(e1 > 0.0, "{name}: energy {e1} at a perturbed state");
    let scale = force
        .iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "{name}: zero force");
    let energy = |x: &[[f64; N]]| asm.energy(x, 0.0).unwrap();
    let worst = assert_force_is_minus_gradient(name, grid, energy, &mut x, &force, scale, probe);
    println!("{name} M={M} N={N}: max |F + FD| = {worst:.2e} (max |F| = {scale:.2e})");
}

fn all_potentials<const M: usize, const N: usize>(grid: &Grid<f64, M>, seed: u64) {
    let mut rng = Rng::new(seed);
    check_gradient::<M, N, _>(
        grid,
        Stretch {
            c: per_axis::<M>(&mut rng),
        },
        seed,
    );
    check_gradient::<M, N, _>(
        grid,
        Bending {
            c: per_axis::<M>(&mut rng),
        },
        seed + 1,
    );
    check_gradient::<M, N, _>(grid, Laplace { c: 0.7 }, seed + 2);
    let field = Field::new(|q: &[f64; M]| 1.0 + 0.5 * q.iter().sum::<f64>().sin());
    check_gradient::<M, N, _>(grid, Mixed { c: field }, seed + 3);
    if M >= 2 {
        check_gradient::<M, N, _>(
            grid,
            Shear {
                c: per_pair::<M>(&mut rng),
            },
            seed + 4,
        );
        check_gradient::<M, N, _>(grid, Twist { c: 1.3 }, seed + 5);
    }
}

#[test]
fn gradient_m1_n3() {
    let grid = Grid::new([12], [0.1], [0.27]).unwrap();
    all_potentials::<1, 3>(&grid, 10);
    let masked = grid.with_mask(|q| (q[0] - 1.45).abs() > 0.1).unwrap();
    assert_eq!(masked.inside_count(), 11);
    all_potentials::<1, 3>(&masked, 20);
}

#[test]
fn gradient_m2_n3() {
    let grid = Grid::new([6, 7], [-0.6, -0.7], [0.23, 0.21]).unwrap();
    all_potentials::<2, 3>(&grid, 30);
    // An L-shape with a hole: reentrant corners and isolated gaps.
    let masked = grid
        .with_mask(|q| !(q[0] > 0.0 && q[1] > 0.0) && (q[0] + 0.14).hypot(q[1] + 0.07) > 0.1)
        .unwrap();
    assert!(masked.inside_count() < 42 && masked.inside_count() > 20);
    all_potentials::<2, 3>(&masked, 40);
}

#[test]
fn gradient_m2_n4() {
    let grid = Grid::new([5, 6], [0.0, 0.0], [0.3, 0.25]).unwrap();
    all_potentials::<2, 4>(&grid, 50);
    let disc = grid
        .with_mask(|q| (q[0] - 0.6).hypot(q[1] - 0.6) < 0.65)
        .unwrap();
    all_potentials::<2, 4>(&disc, 60);
}

#[test]
fn gradient_m3_n3() {
    let grid = Grid::new([4, 5, 4], [0.0; 3], [0.3, 0.25, 0.35]).unwrap();
    all_potentials::<3, 3>(&grid, 70);
    let ball = grid
        .with_mask(|q| (q[0] - 0.45).powi(2) + (q[1] - 0.5).powi(2) + (q[2] - 0.5).powi(2) < 0.5)
        .unwrap();
    assert!(ball.inside_count() < 80);
    all_potentials::<3, 3>(&ball, 80);
}

#[test]
fn gradient_across_chunks() {
    // Large enough to be cut into several chunks of rows: probe the rows around the cuts.
    let grid: Grid<f64, 2> = Grid::new([48, 100], [0.0, 0.0], [0.05, 0.04]).unwrap();
    let grid = grid
        .with_mask(|q| (q[0] - 1.2).hypot(q[1] - 2.0) > 0.3)
        .unwrap();
    let mut rng = Rng::new(90);
    let counts = grid.counts();
    let probe = |i: usize| {
        let p = grid.multi_index(i);
        p[1] % 7 == 3 && (p[0] % 24 <= 1 || p[0] % 24 >= 22 || p[0] % 16 <= 1 || p[0] % 16 >= 15)
    };
    assert_eq!(counts, [48, 100]);
    check_gradient_at::<2, 3, _>(
        &grid,
        Stretch {
            c: per_axis::<2>(&mut rng),
        },
        91,
        probe,
    );
    check_gradient_at::<2, 3, _>(
        &grid,
        Shear {
            c: per_pair::<2>(&mut rng),
        },
        92,
        probe,
    );
    check_gradient_at::<2, 3, _>(
        &grid,
        Bending {
            c: per_axis::<2>(&mut rng),
        },
        93,
        probe,
    );
    check_gradient_at::<2, 3, _>(&grid, Twist { c: 0.9 }, 94, probe);
}

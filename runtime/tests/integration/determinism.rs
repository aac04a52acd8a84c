//! Forces and energies are bitwise identical for any number of threads.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::*;
use frechet_runtime::{Field, Grid, Model, Quadrature};

fn check<const M: usize, const N: usize>(model: &Model<f64, M, N>, seed: u64) {
    let x = near_rest(model, seed);
    let one = internal_in_pool(model, &x, 1);
    for threads in [2, 3] {
        assert_same_bits(&one, &internal_in_pool(model, &x, threads), threads);
    }
    accelerations_carry_the_force(model, &x);
}

/// `Model::internal_force_only` and `Model::accelerations` evaluate the force without the
/// energy: the first gives the force of `internal_force` bit for bit, the second `F / m` at
/// every free node (plus loads, none here).
fn accelerations_carry_the_force<const M: usize, const N: usize>(
    model: &Model<f64, M, N>,
    x: &[[f64; N]],
) {
    let mut force = vec![[0.0; N]; x.len()];
    model.internal_force(x, 0.0, &mut force).unwrap();
    let mut alone = vec![[f64::NAN; N]; x.len()];
    model.internal_force_only(x, 0.0, &mut alone).unwrap();
    assert_same_force_bits(&force, &alone, "the force alone");
    let (v, mut acc) = (vec![[0.0; N]; x.len()], vec![[f64::NAN; N]; x.len()]);
    model.accelerations(x, &v, 0.0, &mut acc).unwrap();
    for i in model.grid().nodes().filter(|&i| model.is_free(i)) {
        let inv = 1.0 / model.masses()[i];
        for d in 0..N {
            assert_eq!(
                acc[i][d].to_bits(),
                (force[i][d] * inv).to_bits(),
                "node {i}, component {d}"
            );
        }
    }
}

/// Rows of 121 nodes share gather passes; rows of 141 are gathered one by one, straight into
/// the force.
#[test]
fn sheet_forces_are_thread_independent() {
    for cells in [[150, 120], [60, 140]] {
        sheet_forces_are_thread_independent_on(cells);
    }
}

fn sheet_forces_are_thread_independent_on(cells: [usize; 2]) {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], cells).unwrap();
    let grid = grid
        .with_mask(|q| (q[0] - 0.5).hypot(q[1] - 0.5) > 0.2)
        .unwrap();
    let mut rng = Rng::new(5);
    let model = Model::<f64, 2, 3>::builder(grid)
        .potential(Stretch {
            c: per_axis::<2>(&mut rng),
        })
        .potential(Shear {
            c: per_pair::<2>(&mut rng),
        })
        .potential(Bending {
            c: per_axis::<2>(&mut rng),
        })
        .potential(Twist { c: 0.3 })
        .potential(Mixed {
            c: Field::new(|q: &[f64; 2]| 1.0 + q[0]),
        })
        .rest_shape(|q| smooth_map(q, 0.1))
        .build()
        .unwrap();
    check(&model, 1);
}

#[test]
fn solid_forces_are_thread_independent() {
    let grid: Grid<f64, 3> = Grid::from_box_cells([0.0; 3], [1.0; 3], [24, 20, 18]).unwrap();
    let mut rng = Rng::new(6);
    let model = Model::<f64, 3, 3>::builder(grid)
        .potential(Stretch {
            c: per_axis::<3>(&mut rng),
        })
        .potential(Shear {
            c: per_pair::<3>(&mut rng),
        })
        .potential(Laplace { c: 0.5 })
        .rest_shape(|q| smooth_map(q, 0.2))
        .build()
        .unwrap();
    check(&model, 2);
}

#[test]
fn f32_forces_are_thread_independent() {
    let grid: Grid<f32, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [100, 90]).unwrap();
    let model = Model::builder(grid)
        .potential(Stretch { c: [1.0f32; 2] })
        .potential(Bending { c: [0.1f32; 2] })
        .rest_shape(|q| [q[0], q[1], 0.3 * q[0] * q[1]])
        .build()
        .unwrap();
    let x: Vec<[f32; 3]> = model
        .rest_shape()
        .iter()
        .map(|s| [s[0] * 1.01, s[1], s[2] + 0.01 * s[0]])
        .collect();
    let run = |threads| {
        in_pool(threads, || {
            let mut f = vec![[0.0f32; 3]; model.grid().len()];
            let e = model.internal_force(&x, 0.0, &mut f).unwrap();
            (f, e)
        })
    };
    let (f1, e1) = run(1);
    let (f2, e2) = run(2);
    assert_eq!(e1.to_bits(), e2.to_bits());
    assert!(e1 > 0.0);
    assert!(f1
        .iter()
        .zip(&f2)
        .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits)));
    // The force alone is the same bits in f32 too.
    let mut alone = vec![[f32::NAN; 3]; model.grid().len()];
    model.internal_force_only(&x, 0.0, &mut alone).unwrap();
    assert!(f1
        .iter()
        .zip(&alone)
        .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits)));
}

/// With second-order boundary weights the force gets a correction at the boundary sites
/// after the fast pass; the force alone gets the same one.
#[test]
fn the_force_alone_keeps_the_boundary_correction() {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [40, 30]).unwrap();
    let grid = grid
        .with_mask(|q| (q[0] - 0.5).hypot(q[1] - 0.5) > 0.2)
        .unwrap();
    let mut rng = Rng::new(9);
    let model = Model::<f64, 2, 3>::builder(grid)
        .quadrature(Quadrature::SecondOrder)
        .potential(Stretch {
            c: per_axis::<2>(&mut rng),
        })
        .potential(Bending {
            c: per_axis::<2>(&mut rng),
        })
        .rest_shape(|q| smooth_map(q, 0.1))
        .build()
        .unwrap();
    let x = near_rest(&model, 3);
    accelerations_carry_the_force(&model, &x);
}

/// A model with several potentials evaluates them in one fused pass over the grid; the
/// result must be bitwise that of evaluating each potential on its own, the first overwriting
/// and the others adding, in the order they were added.
fn check_fused<const M: usize, const N: usize>(model: &Model<f64, M, N>, seed: u64) {
    let x = near_rest(model, seed);
    let n = model.grid().len();
    let (mut fused, mut apart) = (vec![[0.0; N]; n], vec![[0.0; N]; n]);
    let e_fused = model.internal_force(&x, 0.0, &mut fused).unwrap();
    let mut e_apart = 0.0;
    for (k, p) in model.potentials().iter().enumerate() {
        e_apart += if k == 0 {
            p.force(&x, 0.0, &mut apart).unwrap()
        } else {
            p.add_force(&x, 0.0, &mut apart).unwrap()
        };
    }
    assert_eq!(e_fused.to_bits(), e_apart.to_bits(), "energy");
    for (i, (a, b)) in fused.iter().zip(&apart).enumerate() {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "node {i}");
    }
    accelerations_carry_the_force(model, &x);
}

#[test]
fn fused_pass_equals_potentials_one_by_one() {
    let mut rng = Rng::new(8);
    // Rows of 46 nodes gathered several at a time; rows of 141, one by one into the force.
    for cells in [[70, 45], [20, 140]] {
        let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], cells).unwrap();
        let grid = grid.with_mask(|q| !(q[0] > 0.6 && q[1] > 0.5)).unwrap();
        let sheet = Model::<f64, 2, 4>::builder(grid)
            .potential(Stretch {
                c: per_axis::<2>(&mut rng),
            })
            .potential(Bending {
                c: per_axis::<2>(&mut rng),
            })
            .potential(Shear {
                c: per_pair::<2>(&mut rng),
            })
            .potential(Mixed {
                c: Field::new(|q: &[f64; 2]| 1.0 + q[1]),
            })
            .rest_shape(|q| smooth_map(q, 0.1))
            .build()
            .unwrap();
        check_fused(&sheet, 3);
    }
    let curve: Grid<f64, 1> = Grid::from_box_cells([0.0], [1.0], [200]).unwrap();
    let string = Model::<f64, 1, 3>::builder(curve)
        .potential(Bending { c: [0.2] })
        .potential(Stretch { c: [3.0] })
        .rest_shape(|q| smooth_map(q, 0.3))
        .build()
        .unwrap();
    check_fused(&string, 4);
    let solid: Grid<f64, 3> = Grid::from_box_cells([0.0; 3], [1.0; 3], [12, 10, 9]).unwrap();
    let solid = Model::<f64, 3, 3>::builder(solid)
        .potential(Laplace { c: 0.5 })
        .potential(Shear {
            c: per_pair::<3>(&mut rng),
        })
        .rest_shape(|q| smooth_map(q, 0.2))
        .build()
        .unwrap();
    check_fused(&solid, 5);
}

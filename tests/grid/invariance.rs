//! Invariance of the macro-generated built-ins on the grid: zero net internal force and
//! torque (in every plane of R^N), energy unchanged by rigid motions and zero at the rest
//! shape, no zero-energy zig-zag modes of stretch, and forces independent of the number of
//! threads, bit for bit.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::hand::{
    assert_balanced, assert_same_bits, flat_sheet, internal_in_pool, near_rest, rigid_motion,
    zigzag, ZIGZAG_DIRECTIONS, ZIGZAG_PATTERNS,
};
use crate::common::*;
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Assembly, Grid, Model, Potential};

fn check<const M: usize, const N: usize, P: Potential<f64, M, N> + 'static>(
    label: &str,
    grid: &Grid<f64, M>,
    potential: P,
    seed: u64,
    vanishes_at_rest: bool,
) {
    let mut rng = Rng::new(seed);
    let name = format!("{} on {label} (M={M}, N={N})", potential.name());
    let (rest, x) = rest_and_state::<M, N>(grid, &mut rng);
    let asm = Assembly::new(grid, potential, &rest).unwrap();
    if vanishes_at_rest {
        let e = asm.energy(&rest, 0.0).unwrap();
        assert_eq!(e, 0.0, "{name}: E_h(s) = {e} must vanish exactly");
    }
    let mut f = vec![[0.0; N]; grid.len()];
    let e = asm.force(&x, 0.0, &mut f).unwrap();
    assert!(e.is_finite() && e > 0.0, "{name}: energy {e}");
    let fscale = assert_balanced(&name, grid, &x, &f);
    assert!(fscale > 0.0, "{name}: zero force");
    let (rot, moved) = rigid_motion(&mut rng, &x);
    let e2 = asm.energy(&moved, 0.0).unwrap();
    assert!(
        (e2 - e).abs() <= 1e-10 * e,
        "{name}: energy {e} became {e2} under a rigid motion"
    );
    // The force turns with the body: F(Rx + b) = R F(x).
    let mut f2 = vec![[0.0; N]; grid.len()];
    asm.force(&moved, 0.0, &mut f2).unwrap();
    let fmax = grid
        .nodes()
        .flat_map(|i| f[i])
        .fold(0.0f64, |m, v| m.max(v.abs()));
    for i in grid.nodes() {
        for d in 0..N {
            let turned: f64 = (0..N).map(|k| rot[d][k] * f[i][k]).sum();
            assert!(
                (f2[i][d] - turned).abs() <= 1e-9 * fmax,
                "{name}: node {i} comp {d}: force {} after the motion vs rotated {turned}",
                f2[i][d]
            );
        }
    }
}

fn internal<const M: usize, const N: usize>(seed: u64) {
    for (g, (label, grid)) in grids::<M>().into_iter().enumerate() {
        let seed = seed + 100 * g as u64;
        let mut rng = Rng::new(seed);
        let stretch = Stretch::<f64, M>::new(per_axis(&mut rng));
        check::<M, N, _>(label, &grid, stretch, seed + 1, true);
        let bending = Bending::<f64, M>::new(per_axis(&mut rng));
        check::<M, N, _>(label, &grid, bending, seed + 2, true);
        if M >= 2 {
            let shear = Shear::<f64, M>::new(per_pair(&mut rng));
            check::<M, N, _>(label, &grid, shear, seed + 3, true);
        }
        check::<M, N, _>(label, &grid, membrane::<M>(&mut rng), seed + 4, true);
        check::<M, N, _>(
            label,
            &grid,
            laplacian_bending::<M>(&mut rng),
            seed + 5,
            false,
        );
    }
}

#[test]
fn invariance_1_3() {
    internal::<1, 3>(1);
}

#[test]
fn invariance_2_3() {
    internal::<2, 3>(10);
}

#[test]
fn invariance_2_4() {
    internal::<2, 4>(20);
}

#[test]
fn invariance_3_3() {
    internal::<3, 3>(30);
}

#[test]
fn zig_zag_raises_stretch_energy() {
    let (grid, flat) = flat_sheet(12);
    let asm = Assembly::new(&grid, Stretch::new([1.0; 2]), &flat).unwrap();
    assert_eq!(asm.energy(&flat, 0.0).unwrap(), 0.0);
    let eps = 1e-3;
    for (name, sign) in ZIGZAG_PATTERNS {
        for dir in ZIGZAG_DIRECTIONS {
            let perturbed = |amp: f64| zigzag(&grid, &flat, sign, dir, amp);
            let e1 = asm.energy(&perturbed(eps), 0.0).unwrap();
            let e2 = asm.energy(&perturbed(2.0 * eps), 0.0).unwrap();
            assert!(e1 > 0.0, "{name} {dir:?}: stretch energy {e1}");
            assert!(
                e2 > e1,
                "{name} {dir:?}: stretch energy {e1} -> {e2} does not grow"
            );
        }
    }
}

fn thread_independent<const M: usize, const N: usize>(model: &Model<f64, M, N>, seed: u64) {
    let x = near_rest(model, seed);
    let one = internal_in_pool(model, &x, 1);
    assert!(one.1 > 0.0);
    assert_same_bits(&one, &internal_in_pool(model, &x, 2), 2);
}

#[test]
fn sheet_forces_are_thread_independent() {
    // Large enough to be cut into several chunks.
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [110, 90]).unwrap();
    let grid = grid
        .with_mask(|q| (q[0] - 0.5).hypot(q[1] - 0.5) > 0.2)
        .unwrap();
    let mut rng = Rng::new(5);
    let model = Model::<f64, 2, 3>::builder(grid)
        .potential(Stretch::new(per_axis::<2>(&mut rng)))
        .potential(Shear::new(per_pair::<2>(&mut rng)))
        .potential(Bending::new(per_axis::<2>(&mut rng)))
        .potential(graded::<2>(&mut rng))
        .rest_shape(|q| smooth_map(q, 0.1))
        .build()
        .unwrap();
    thread_independent(&model, 1);
}

#[test]
fn solid_forces_are_thread_independent() {
    let grid: Grid<f64, 3> = Grid::from_box_cells([0.0; 3], [1.0; 3], [20, 18, 16]).unwrap();
    let mut rng = Rng::new(6);
    let model = Model::<f64, 3, 3>::builder(grid)
        .potential(Stretch::new(per_axis::<3>(&mut rng)))
        .potential(Shear::new(per_pair::<3>(&mut rng)))
        .potential(Bending::new(per_axis::<3>(&mut rng)))
        .potential(laplacian_bending::<3>(&mut rng))
        .rest_shape(|q| smooth_map(q, 0.2))
        .build()
        .unwrap();
    thread_independent(&model, 2);
}

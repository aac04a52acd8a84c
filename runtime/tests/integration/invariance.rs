//! Invariance of the internal potentials: zero net force and torque, energy unchanged by rigid
//! motions, no zero-energy (zig-zag) modes of stretch, zero energy at the rest shape.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::*;
use frechet_runtime::{Assembly, Grid, Potential};

fn random_state<const M: usize, const N: usize>(
    grid: &Grid<f64, M>,
    rng: &mut Rng,
) -> (Vec<[f64; N]>, Vec<[f64; N]>) {
    let rest: Vec<[f64; N]> = (0..grid.len())
        .map(|i| smooth_map(&grid.q(i), 0.4))
        .collect();
    let x = rest
        .iter()
        .map(|s| {
            let n: [f64; N] = rng.vector(0.1);
            core::array::from_fn(|d| 0.9 * s[d] + n[d])
        })
        .collect();
    (rest, x)
}

fn check<const M: usize, const N: usize, P: Potential<f64, M, N> + 'static>(
    grid: &Grid<f64, M>,
    potential: P,
    seed: u64,
) {
    let mut rng = Rng::new(seed);
    let name = potential.name();
    let (rest, x) = random_state::<M, N>(grid, &mut rng);
    let asm = Assembly::new(grid, potential, &rest).unwrap();
    assert_eq!(
        asm.energy(&rest, 0.0).unwrap(),
        0.0,
        "{name}: E_h(s) must vanish exactly"
    );
    let mut f = vec![[0.0; N]; grid.len()];
    let e = asm.force(&x, 0.0, &mut f).unwrap();
    assert!(e > 0.0);
    assert_balanced(name, grid, &x, &f);
    let (_, moved) = rigid_motion(&mut rng, &x);
    let e2 = asm.energy(&moved, 0.0).unwrap();
    assert!(
        (e2 - e).abs() <= 1e-10 * e,
        "{name}: energy {e} became {e2} under a rigid motion"
    );
}

fn internal<const M: usize, const N: usize>(grid: &Grid<f64, M>, seed: u64) {
    let mut rng = Rng::new(seed);
    check::<M, N, _>(
        grid,
        Stretch {
            c: per_axis::<M>(&mut rng),
        },
        seed,
    );
    check::<M, N, _>(
        grid,
        Bending {
            c: per_axis::<M>(&mut rng),
        },
        seed + 1,
    );
    check::<M, N, _>(grid, Laplace { c: 0.8 }, seed + 2);
    if M >= 2 {
        check::<M, N, _>(
            grid,
            Shear {
                c: per_pair::<M>(&mut rng),
            },
            seed + 3,
        );
        check::<M, N, _>(grid, Twist { c: 1.1 }, seed + 4);
    }
}

#[test]
fn invariance_1_3() {
    internal::<1, 3>(&Grid::new([15], [0.0], [0.2]).unwrap(), 1);
}

#[test]
fn invariance_2_3() {
    let g = Grid::new([9, 8], [-1.0, -1.0], [0.25, 0.27]).unwrap();
    internal::<2, 3>(&g, 10);
    internal::<2, 3>(&g.with_mask(|q| q[0].hypot(q[1]) < 1.0).unwrap(), 20);
}

#[test]
fn invariance_2_4() {
    internal::<2, 4>(&Grid::new([7, 8], [0.0; 2], [0.2, 0.15]).unwrap(), 30);
}

#[test]
fn invariance_3_3() {
    internal::<3, 3>(
        &Grid::new([5, 4, 6], [0.0; 3], [0.2, 0.3, 0.25]).unwrap(),
        40,
    );
}

#[test]
fn zig_zag_raises_stretch_energy() {
    let (grid, flat) = flat_sheet(12);
    let asm = Assembly::new(&grid, Stretch { c: [1.0; 2] }, &flat).unwrap();
    let shear = Assembly::new(
        &grid,
        Shear {
            c: [[0.0, 1.0], [1.0, 0.0]],
        },
        &flat,
    )
    .unwrap();
    assert_eq!(asm.energy(&flat, 0.0).unwrap(), 0.0);
    let eps = 1e-3;
    for (name, sign) in ZIGZAG_PATTERNS {
        for dir in ZIGZAG_DIRECTIONS {
            let perturbed = |amp: f64| zigzag(&grid, &flat, sign, dir, amp);
            let e1 = asm.energy(&perturbed(eps), 0.0).unwrap();
            let e2 = asm.energy(&perturbed(2.0 * eps), 0.0).unwrap();
            assert!(e1 > 0.0, "{name} {dir:?}: stretch energy {e1}");
            assert!(e2 > e1, "{name} {dir:?}: stretch energy does not grow");
            // The face-averaged shear alone cannot see a checkerboard: stretch must.
            if name == "checkerboard" && dir[2] == 0.0 {
                let es = shear.energy(&perturbed(eps), 0.0).unwrap();
                assert!(es < 1e-3 * e1, "{name}: shear sees {es} vs stretch {e1}");
                // In-plane modes cost energy at second order in the amplitude.
                assert!(
                    (e2 / e1 - 4.0).abs() < 0.1,
                    "{name} {dir:?}: ratio {}",
                    e2 / e1
                );
            }
        }
    }
}

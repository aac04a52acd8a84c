//! The assembled force of macro-generated potentials is the exact gradient of the discrete
//! energy: `F == -∇E_h` against central finite differences of `E_h`, at random states, for the
//! built-in Stretch, Shear and Bending and for custom densities, on boxes, discs and
//! L-shapes.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::*;
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Assembly, Grid, Potential, Quadrature};

/// The time the densities are evaluated at (`Graded` depends on it).
const TIME: f64 = 0.3;

fn check_gradient<const M: usize, const N: usize, P: Potential<f64, M, N> + 'static>(
    label: &str,
    grid: &Grid<f64, M>,
    potential: P,
    seed: u64,
    quadrature: Quadrature,
) {
    let mut rng = Rng::new(seed);
    let name = format!("{} on {label} (M={M}, N={N})", potential.name());
    let (rest, mut x) = rest_and_state::<M, N>(grid, &mut rng);
    let asm = Assembly::with_quadrature(grid, potential, &rest, quadrature).unwrap();
    assert!(asm.site_count() > 0, "{name}: no sites");
    let mut force = vec![[f64::NAN; N]; grid.len()];
    let e0 = asm.force(&x, TIME, &mut force).unwrap();
    let e1 = asm.energy(&x, TIME).unwrap();
    assert!(
        (e0 - e1).abs() <= 1e-12 * (1.0 + e1.abs()),
        "{name}: energy {e0} from force vs {e1}"
    );
    assert!(e1.is_finite() && e1 > 0.0, "{name}: energy {e1}");
    let scale = grid
        .nodes()
        .flat_map(|i| force[i])
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        scale > 0.0 && scale.is_finite(),
        "{name}: force scale {scale}"
    );
    let energy = |x: &[[f64; N]]| asm.energy(x, TIME).unwrap();
    let worst =
        assert_force_is_minus_gradient(&name, grid, energy, &mut x, &force, scale, |_| true);
    println!("{name}: max |F + FD| = {worst:.2e} (max |F| = {scale:.2e})");
}

fn all_potentials<const M: usize, const N: usize>(seed: u64, quadrature: Quadrature) {
    for (g, (label, grid)) in grids::<M>().into_iter().enumerate() {
        let seed = seed + 100 * g as u64;
        let mut rng = Rng::new(seed);
        let stretch = Stretch::<f64, M>::new(per_axis(&mut rng));
        check_gradient::<M, N, _>(label, &grid, stretch, seed + 1, quadrature);
        let bending = Bending::<f64, M>::new(per_axis(&mut rng));
        check_gradient::<M, N, _>(label, &grid, bending, seed + 2, quadrature);
        if M >= 2 {
            let shear = Shear::<f64, M>::new(per_pair(&mut rng));
            check_gradient::<M, N, _>(label, &grid, shear, seed + 3, quadrature);
        }
        check_gradient::<M, N, _>(label, &grid, membrane::<M>(&mut rng), seed + 4, quadrature);
        check_gradient::<M, N, _>(
            label,
            &grid,
            laplacian_bending::<M>(&mut rng),
            seed + 5,
            quadrature,
        );
        check_gradient::<M, N, _>(label, &grid, graded::<M>(&mut rng), seed + 6, quadrature);
    }
}

#[test]
fn generated_gradient_m1_n3() {
    all_potentials::<1, 3>(1_000, Quadrature::Reference);
}

#[test]
fn generated_gradient_m2_n3() {
    all_potentials::<2, 3>(2_000, Quadrature::Reference);
}

#[test]
fn generated_gradient_m2_n4() {
    all_potentials::<2, 4>(3_000, Quadrature::Reference);
}

/// The second-order boundary weights' correction of the force is the gradient of theirs.
#[test]
fn generated_gradient_second_order_quadrature() {
    all_potentials::<1, 3>(4_500, Quadrature::SecondOrder);
    all_potentials::<2, 3>(5_000, Quadrature::SecondOrder);
}

#[test]
fn generated_gradient_m3_n3() {
    all_potentials::<3, 3>(4_000, Quadrature::Reference);
}

//! The grid's second variation of macro-generated potentials: `H·v` is the exact derivative of
//! the assembled force (against fourth-order central differences of it, node by node, 1e-6 of
//! the product's size), symmetric (`w·Hv = v·Hw` to 1e-12), and the assembled matrix applies
//! as the matrix-free product does (1e-12); for the built-ins and three custom densities, on
//! boxes, discs and L-shapes, at random and near-degenerate states.

#![allow(clippy::needless_range_loop)]

use crate::common::*;
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Assembly, Grid, Potential, Projection, Quadrature};

const TIME: f64 = 0.3;

fn dot<const N: usize>(a: &[[f64; N]], b: &[[f64; N]]) -> (f64, f64) {
    let (mut s, mut m) = (0.0, 0.0);
    for (a, b) in a.iter().zip(b) {
        for d in 0..N {
            s += a[d] * b[d];
            m += (a[d] * b[d]).abs();
        }
    }
    (s, m)
}

/// The state squashed along axis 0 to `1e-3` of its extent about its mean: nearly collapsed
/// (every first derivative along axis 0 tiny), but no slot exactly zero.
fn squashed<const N: usize>(x: &[[f64; N]]) -> Vec<[f64; N]> {
    // Nodes outside Q hold NaN, which stays where it is.
    let inside: Vec<f64> = x.iter().map(|p| p[0]).filter(|v| v.is_finite()).collect();
    let mean = inside.iter().sum::<f64>() / inside.len() as f64;
    x.iter()
        .map(|p| {
            let mut q = *p;
            q[0] = mean + 1e-3 * (p[0] - mean);
            q
        })
        .collect()
}

fn check<const M: usize, const N: usize, P: Potential<f64, M, N> + 'static>(
    label: &str,
    grid: &Grid<f64, M>,
    potential: P,
    seed: u64,
    quadrature: Quadrature,
) {
    let mut rng = Rng::new(seed);
    let name = format!("{} on {label} (M={M}, N={N})", potential.name());
    let (rest, x0) = rest_and_state::<M, N>(grid, &mut rng);
    let asm = Assembly::with_quadrature(grid, potential, &rest, quadrature).unwrap();
    let n = grid.len();
    let random = |rng: &mut Rng| -> Vec<[f64; N]> { (0..n).map(|_| rng.vector(1.0)).collect() };
    for (state, x) in [("random", x0.clone()), ("squashed", squashed(&x0))] {
        let (v, w) = (random(&mut rng), random(&mut rng));
        let mut hv = vec![[f64::NAN; N]; n];
        let mut hw = vec![[f64::NAN; N]; n];
        asm.hessian_vec(&x, TIME, &v, &mut hv).unwrap();
        asm.hessian_vec(&x, TIME, &w, &mut hw).unwrap();
        let size = grid
            .nodes()
            .flat_map(|i| hv[i])
            .fold(0.0f64, |m, c| m.max(c.abs()));
        assert!(
            size > 0.0 && size.is_finite(),
            "{name}, {state}: |Hv| = {size}"
        );
        // H v = −dF/dε (x + ε v): fourth-order central differences of the force.
        let eps = 1e-5
            * x.iter()
                .flatten()
                .filter(|c| c.is_finite())
                .fold(0.0f64, |m, c| m.max(c.abs()));
        let force_at = |s: f64| {
            let xs: Vec<[f64; N]> = x
                .iter()
                .zip(&v)
                .map(|(p, d)| core::array::from_fn(|c| p[c] + s * d[c]))
                .collect();
            let mut f = vec![[0.0; N]; n];
            asm.force(&xs, TIME, &mut f).unwrap();
            f
        };
        let (p1, m1, p2, m2) = (
            force_at(eps),
            force_at(-eps),
            force_at(2.0 * eps),
            force_at(-2.0 * eps),
        );
        for i in grid.nodes() {
            for c in 0..N {
                let fd = -(8.0 * (p1[i][c] - m1[i][c]) - (p2[i][c] - m2[i][c])) / (12.0 * eps);
                assert!(
                    (hv[i][c] - fd).abs() <= 1e-6 * size,
                    "{name}, {state}: (Hv)[{i}][{c}] = {:e}, finite difference {fd:e} (|Hv| {size:e})",
                    hv[i][c]
                );
            }
        }
        let ((a, sa), (b, sb)) = (dot(&w, &hv), dot(&v, &hw));
        assert!(
            (a - b).abs() <= 1e-12 * sa.max(sb),
            "{name}, {state}: w·Hv = {a:e} but v·Hw = {b:e}"
        );
        let matrix = asm.hessian(&x, TIME, Projection::None).unwrap();
        let mut mv = vec![[f64::NAN; N]; n];
        matrix.mul_vec(&v, &mut mv);
        for i in grid.nodes() {
            for c in 0..N {
                assert!(
                    (mv[i][c] - hv[i][c]).abs() <= 1e-12 * size,
                    "{name}, {state}: matrix {:e} against matrix-free {:e} at [{i}][{c}]",
                    mv[i][c],
                    hv[i][c]
                );
            }
        }
    }
}

fn all_potentials<const M: usize, const N: usize>(seed: u64, quadrature: Quadrature) {
    for (g, (label, grid)) in grids::<M>().into_iter().enumerate() {
        let seed = seed + 100 * g as u64;
        let mut rng = Rng::new(seed);
        check::<M, N, _>(
            label,
            &grid,
            Stretch::<f64, M>::new(per_axis(&mut rng)),
            seed + 1,
            quadrature,
        );
        check::<M, N, _>(
            label,
            &grid,
            Bending::<f64, M>::new(per_axis(&mut rng)),
            seed + 2,
            quadrature,
        );
        if M >= 2 {
            check::<M, N, _>(
                label,
                &grid,
                Shear::<f64, M>::new(per_pair(&mut rng)),
                seed + 3,
                quadrature,
            );
        }
        check::<M, N, _>(label, &grid, membrane::<M>(&mut rng), seed + 4, quadrature);
        check::<M, N, _>(
            label,
            &grid,
            laplacian_bending::<M>(&mut rng),
            seed + 5,
            quadrature,
        );
        check::<M, N, _>(label, &grid, graded::<M>(&mut rng), seed + 6, quadrature);
    }
}

/// Curves in R^3 (the runtime's own tests cover `M = 1, N = 2` with hand-written potentials;
/// this binary's other tests use `N = 3`, so its assembly is compiled for one `N` fewer).
#[test]
fn hessian_vec_m1_n3() {
    all_potentials::<1, 3>(5_000, Quadrature::Reference);
}

#[test]
fn hessian_vec_m2_n3() {
    all_potentials::<2, 3>(6_000, Quadrature::Reference);
}

#[test]
fn hessian_vec_m2_n4() {
    all_potentials::<2, 4>(7_000, Quadrature::Reference);
}

#[test]
fn hessian_vec_m3_n3() {
    all_potentials::<3, 3>(8_000, Quadrature::Reference);
}

/// The second-order boundary weights scale each site's linearised fluxes (block kernels and
/// site by site) and local Hessian, and correct the force after its pass: still exact.
#[test]
fn hessian_vec_second_order_quadrature() {
    all_potentials::<2, 3>(9_000, Quadrature::SecondOrder);
    all_potentials::<3, 3>(9_500, Quadrature::SecondOrder);
}

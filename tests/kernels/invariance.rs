//! Symmetries the densities have, and their generated kernels must keep.
//!
//! - Rotation: every density here reads the body and the rest shape only through norms and
//!   inner products of vectors in R^N, so turning both by one orthogonal `Q` leaves the density
//!   unchanged and turns every flux slot by `Q` (`flux(Q·) = Q flux(·)`).
//! - Translation: moving the body's value `r` changes none of the densities that read only
//!   derivatives, and their `flux.r` stays zero.
//!
//! Compared to 1e-10 of each slot's length; the jets exclude the near-rest shape, where `R − S`
//! is 1e-7 of `R` and two correct roundings legitimately differ by more than that.

// Component loops index several arrays at once, as the formulas do.
#![allow(clippy::needless_range_loop)]

use crate::common::custom::{graded, laplacian_bending, membrane, twist};
use crate::common::fd::config;
use crate::common::jets::{entries, flux_entry, flux_slot_norm, jet_pair, Rng, Shape};
use crate::common::{bending, shear, stretch};
use frechet::{Flux, Jet, Potential};
use proptest::prelude::*;

const TOL: f64 = 1e-10;

/// A random orthogonal matrix (Gram–Schmidt, twice for accuracy, of a random matrix).
fn random_rotation<const N: usize>(rng: &mut Rng) -> [[f64; N]; N] {
    let mut q: [[f64; N]; N] = core::array::from_fn(|_| rng.vector(1.0));
    for i in 0..N {
        for _ in 0..2 {
            for k in 0..i {
                let d: f64 = (0..N).map(|c| q[i][c] * q[k][c]).sum();
                for c in 0..N {
                    q[i][c] -= d * q[k][c];
                }
            }
        }
        let n = (0..N).map(|c| q[i][c] * q[i][c]).sum::<f64>().sqrt();
        for c in 0..N {
            q[i][c] /= n;
        }
    }
    q
}

fn turn<const N: usize>(q: &[[f64; N]; N], v: &[f64; N]) -> [f64; N] {
    core::array::from_fn(|i| (0..N).map(|c| q[i][c] * v[c]).sum())
}

fn turn_jet<const M: usize, const N: usize>(
    q: &[[f64; N]; N],
    j: &Jet<f64, M, N>,
) -> Jet<f64, M, N> {
    Jet {
        q: j.q,
        t: j.t,
        r: turn(q, &j.r),
        d1: j.d1.map(|v| turn(q, &v)),
        d2: j.d2.map(|m| m.map(|v| turn(q, &v))),
    }
}

fn turn_flux<const M: usize, const N: usize>(
    q: &[[f64; N]; N],
    f: &Flux<f64, M, N>,
) -> Flux<f64, M, N> {
    Flux {
        r: turn(q, &f.r),
        d1: f.d1.map(|v| turn(q, &v)),
        d2: f.d2.map(|m| m.map(|v| turn(q, &v))),
    }
}

const SHAPES: [Shape; 5] = [
    Shape::Plain,
    Shape::Tiny,
    Shape::Huge,
    Shape::Mixed,
    Shape::NearlyParallel,
];

fn rotation_invariant<P: Potential<f64, M, N>, const M: usize, const N: usize>(
    p: &P,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    q: &[[f64; N]; N],
) -> Result<(), TestCaseError> {
    let mut flux = Flux::zero();
    let density = p.flux(jet, rest, &mut flux);
    let mut turned = Flux::zero();
    let turned_density = p.flux(&turn_jet(q, jet), &turn_jet(q, rest), &mut turned);
    let want = turn_flux(q, &flux);
    let mut scale = 0.0;
    for (term, info) in p.terms().iter().enumerate() {
        for index in info.assignments(M) {
            scale += p.term_density(term, &index, jet, rest).abs();
        }
    }
    prop_assert!(
        (density - turned_density).abs() <= TOL * scale,
        "{}: density {density:e}, turned {turned_density:e}",
        p.name()
    );
    for e in entries::<M, N>() {
        let (a, b) = (flux_entry(&turned, e), flux_entry(&want, e));
        let slot = flux_slot_norm(&turned, e).max(flux_slot_norm(&want, e));
        prop_assert!(
            (a - b).abs() <= TOL * slot,
            "{}: {e:?} of the turned jet's flux is {a:e}, the turned flux {b:e}",
            p.name()
        );
    }
    Ok(())
}

fn translation_invariant<P: Potential<f64, M, N>, const M: usize, const N: usize>(
    p: &P,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    shift: [f64; N],
) -> Result<(), TestCaseError> {
    let mut flux = Flux::zero();
    let density = p.flux(jet, rest, &mut flux);
    let mut moved = *jet;
    for i in 0..N {
        moved.r[i] += shift[i];
    }
    let mut moved_flux = Flux::zero();
    let moved_density = p.flux(&moved, rest, &mut moved_flux);
    // Nothing reads `r`, so the two computations are the same arithmetic.
    prop_assert_eq!(density, moved_density, "{}", p.name());
    prop_assert_eq!(moved_flux, flux, "{}", p.name());
    prop_assert!(
        flux.r.iter().all(|x| *x == 0.0),
        "{}: {:?}",
        p.name(),
        flux.r
    );
    Ok(())
}

macro_rules! invariance_suite {
    ($suite:ident, $m:literal, $n:literal) => {
        mod $suite {
            use super::*;

            proptest! {
                #![proptest_config(config(64))]

                #[test]
                fn rotation(shape in proptest::sample::select(SHAPES.to_vec()), seed in any::<u64>()) {
                    let (jet, rest) = jet_pair::<$m, $n>(shape, seed);
                    let rng = &mut Rng::new(seed);
                    let q = random_rotation::<$n>(rng);
                    rotation_invariant(&bending::<$m>(rng), &jet, &rest, &q)?;
                    rotation_invariant(&stretch::<$m>(rng), &jet, &rest, &q)?;
                    rotation_invariant(&shear::<$m>(rng), &jet, &rest, &q)?;
                    rotation_invariant(&membrane::<$m>(rng), &jet, &rest, &q)?;
                    rotation_invariant(&laplacian_bending::<$m>(rng), &jet, &rest, &q)?;
                    rotation_invariant(&graded::<$m>(rng), &jet, &rest, &q)?;
                    rotation_invariant(&twist::<$m>(rng), &jet, &rest, &q)?;
                }

                #[test]
                fn translation(shape in proptest::sample::select(SHAPES.to_vec()), seed in any::<u64>()) {
                    let (jet, rest) = jet_pair::<$m, $n>(shape, seed);
                    let rng = &mut Rng::new(seed);
                    let shift: [f64; $n] = rng.vector(10.0);
                    translation_invariant(&bending::<$m>(rng), &jet, &rest, shift)?;
                    translation_invariant(&stretch::<$m>(rng), &jet, &rest, shift)?;
                    translation_invariant(&shear::<$m>(rng), &jet, &rest, shift)?;
                    translation_invariant(&membrane::<$m>(rng), &jet, &rest, shift)?;
                    translation_invariant(&laplacian_bending::<$m>(rng), &jet, &rest, shift)?;
                    translation_invariant(&graded::<$m>(rng), &jet, &rest, shift)?;
                    translation_invariant(&twist::<$m>(rng), &jet, &rest, shift)?;
                }
            }
        }
    };
}

invariance_suite!(m1_n3, 1, 3);
invariance_suite!(m2_n3, 2, 3);
invariance_suite!(m2_n4, 2, 4);
invariance_suite!(m3_n3, 3, 3);

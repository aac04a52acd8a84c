//! Generated fluxes against finite differences of generated densities.
//!
//! For the built-ins and for custom densities that exercise the language, on random jets of
//! every shape in `common::jets` (ordinary, tiny ~1e-6, huge ~1e6, mixed scales, nearly
//! parallel derivatives, nearly at rest), for several `(M, N)`: every entry of the whole flux
//! and of every term flux equals a fourth-order central difference of the matching density to
//! 1e-6 relative (see `common::fd::check_flux` for the tolerance), the returned densities agree,
//! term fluxes stay inside the slots their terms declare, and term fluxes sum to the whole.

use crate::common::custom::{
    assorted, attractor, graded, laplacian_bending, membrane, opening, twist,
};
use crate::common::fd::{check_potential, config};
use crate::common::jets::{jets, Rng};
use crate::common::{bending, shear, stretch};
use proptest::prelude::*;

/// One property per `(M, N)` for a potential built from a coefficient generator.
macro_rules! fd_suite {
    ($suite:ident, $cases:expr, $make:ident) => {
        mod $suite {
            use super::*;

            proptest! {
                #![proptest_config(config($cases))]

                #[test]
                fn m1_n3((_shape, _seed, jet, rest) in jets::<1, 3>(), c in any::<u64>()) {
                    check_potential(&$make::<1>(&mut Rng::new(c)), &jet, &rest)?;
                }

                #[test]
                fn m2_n3((_shape, _seed, jet, rest) in jets::<2, 3>(), c in any::<u64>()) {
                    check_potential(&$make::<2>(&mut Rng::new(c)), &jet, &rest)?;
                }

                #[test]
                fn m2_n4((_shape, _seed, jet, rest) in jets::<2, 4>(), c in any::<u64>()) {
                    check_potential(&$make::<2>(&mut Rng::new(c)), &jet, &rest)?;
                }

                #[test]
                fn m3_n3((_shape, _seed, jet, rest) in jets::<3, 3>(), c in any::<u64>()) {
                    check_potential(&$make::<3>(&mut Rng::new(c)), &jet, &rest)?;
                }
            }
        }
    };
}

fd_suite!(bending_fd, 128, bending);
fd_suite!(stretch_fd, 128, stretch);
fd_suite!(shear_fd, 128, shear);
fd_suite!(membrane_fd, 64, membrane);
fd_suite!(laplacian_bending_fd, 64, laplacian_bending);
fd_suite!(attractor_fd, 64, attractor);
fd_suite!(opening_fd, 64, opening);
fd_suite!(graded_fd, 64, graded);
fd_suite!(twist_fd, 64, twist);
fd_suite!(assorted_fd, 64, assorted);

/// A mixed-scale jet (found by the properties above) where the density's terms, of order one,
/// cancel to 3e-3: the whole density's finite differences round at the size of its terms, and
/// the tolerance must say so (each term's own flux is still checked at its own size).
#[test]
fn terms_that_cancel_round_at_their_own_size() {
    use crate::common::jets::{jet_pair, Shape};
    let (jet, rest) = jet_pair::<3, 3>(Shape::Mixed, 1_199_447_041_193_348_021);
    let p = assorted::<3>(&mut Rng::new(10_176_341_935_062_422_085));
    let density = frechet::Potential::density(&p, &jet, &rest);
    assert!(
        density.abs() < 1e-2,
        "the terms no longer cancel here: {density:e}"
    );
    check_potential(&p, &jet, &rest).unwrap();
}

//! Support shared by the kernel tests: jet generators, finite differences, hand-written
//! reference fluxes and custom densities.

#![allow(dead_code)]
// Component loops index several arrays at once, as the formulas do.
#![allow(clippy::needless_range_loop)]

pub mod custom;
pub mod fd;
pub mod handwritten;
pub mod jets;

use frechet::potentials::{Bending, Shear, Stretch};
use jets::{per_axis, per_pair_symmetric, Rng};

pub fn bending<const M: usize>(rng: &mut Rng) -> Bending<f64, M> {
    Bending::new(per_axis(rng))
}

pub fn stretch<const M: usize>(rng: &mut Rng) -> Stretch<f64, M> {
    Stretch::new(per_axis(rng))
}

/// Shear with a symmetric coefficient, as the model requires (`c_jk = c_kj`).
pub fn shear<const M: usize>(rng: &mut Rng) -> Shear<f64, M> {
    Shear::new(per_pair_symmetric(rng))
}

//! frechet: declare the elastic energy of a body `r : Q ⊂ R^m -> R^n` as a formula; the
//! [`potential!`] macro derives the exact Euler–Lagrange fluxes and generates numeric kernels
//! for any compile-time `m` and `n`; the runtime assembles forces on a grid and integrates the
//! motion.

#![forbid(unsafe_code)]

// Generated code names runtime items as `::frechet::...`; this makes those paths resolve
// inside this crate too, where the built-in potentials are declared.
extern crate self as frechet;

pub use frechet_macros::potential;
pub use frechet_runtime::*;

pub mod potentials;

// The README's Rust examples compile as doctests, so they cannot drift from the API.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeExamples;

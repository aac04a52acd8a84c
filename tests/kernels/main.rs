//! The generated kernels, pointwise and in blocks, against finite differences, closed forms,
//! degenerate jets, symmetries and their own declarations.
//!
//! One test binary with a module per property, so the shared support and the potentials it
//! declares are compiled once.

mod common;

mod block;
mod closed_form;
mod coefficients;
mod degenerate;
mod dimensions;
mod fd;
mod invariance;
mod second_variation;
mod symmetric_pairs;

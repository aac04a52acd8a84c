//! The runtime with hand-written potentials: discrete gradient, continuum convergence,
//! invariance, dynamics, adaptive steps, determinism, concurrency, errors and bad inputs,
//! output, measurement, boundary quadrature, the second variation and the eigensolver behind it.
//!
//! One test binary with a module per property, so each potential's assembly is compiled once
//! for all of them.

mod common;
mod reference;

mod adaptive;
mod bad_inputs;
mod concurrency;
mod continuum;
mod determinism;
mod dynamics;
mod errors;
mod gradient;
mod invariance;
mod measure;
mod output;
mod precision;
mod quadrature;
mod second_variation;
mod symmetric_eigen;

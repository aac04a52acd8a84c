//! The runtime of frechet: the pointwise contract generated kernels implement, and everything
//! that decides where and how often they run.

pub mod field;
pub mod jet;
pub mod kernel;
pub mod potential;
pub mod real;

pub use field::Field;
pub use jet::{Flux, Jet};
pub use potential::{Axis, CoefficientError, Constraint, Potential, Relation, Slot, TermInfo};
pub use real::Real;

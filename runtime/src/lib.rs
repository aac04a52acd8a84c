//! The runtime of frechet: the pointwise contract generated kernels implement, and everything
//! that decides where and how often they run: the grid and its stencils ([`grid`],
//! [`stencil`]), exact discrete forces ([`assemble`]), bodies with masses, loads and pins
//! ([`model`], [`external`]), time integration ([`integrate`]) and output ([`io`], [`scene`]).

// Index loops over small const dimensions read like the formulas; boxed closures of q are the
// public way to give fields, masks and paths.
#![allow(clippy::needless_range_loop, clippy::type_complexity)]

pub mod assemble;
#[doc(hidden)]
pub mod block;
pub mod error;
pub mod external;
pub mod field;
pub mod grid;
pub mod integrate;
pub mod io;
pub mod jet;
pub mod kernel;
pub mod measure;
pub mod model;
pub mod potential;
pub mod real;
pub mod scene;
mod signed_sum;
pub mod stencil;

pub use assemble::{Assembly, Workspace};
pub use error::{Error, Result, StatePart};
pub use external::{Loads, Pin, PinPath, PinSelection};
pub use field::Field;
pub use grid::Grid;
pub use integrate::{Integrator, Rk4, SymplecticEuler, VelocityVerlet};
pub use io::{obj_string, write_obj, FrameWriter};
pub use jet::{Flux, Jet};
pub use measure::{IntegratorKind, ModelFactory, Precision, Run, Sweep, WorkPrecision};
pub use model::{Model, ModelBuilder, State};
pub use potential::{
    Axis, CoefficientError, Constraint, DimensionError, DimensionUse, Potential, Relation, Slot,
    SlotOrders, SlotRows, SlotSource, TermInfo,
};
pub use real::Real;
pub use scene::{RunSummary, Scene};

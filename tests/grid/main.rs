//! The runtime's grid properties again with the macro-generated built-ins and custom
//! potentials, generated == hand-written on the grid, their second variation, and implicit
//! integration and statics with them.
//!
//! One test binary with a module per property, so each potential's assembly is compiled once
//! for all of them.

mod common;
#[path = "../../runtime/tests/integration/reference/mod.rs"]
mod reference;

mod continuum;
mod generated_vs_handwritten;
mod gradient;
mod implicit;
mod invariance;
mod second_variation;
mod vector_width;

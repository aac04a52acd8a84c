//! The code generator of frechet: `potential!` takes energy densities written as formulas
//! over the jet of a body and emits exact flux kernels (see the density-language docs).
//!
//! Every stage works on `proc_macro2` only, so each is unit-tested on its own.

#![forbid(unsafe_code)]

extern crate proc_macro;

mod ast;
mod body;
mod check;
mod diff;
mod el_text;
mod emit;
mod expand;
mod flux_parts;
mod ir;
mod linearise;
mod lower;
mod parse;
mod projection;
mod rest_cache;
mod simplify;
mod stub;
mod symmetry;
mod typed;

#[cfg(test)]
mod eval;

/// Declares potentials by their energy densities; see the crate `frechet` for the language.
#[proc_macro]
pub fn potential(input: proc_macro::TokenStream) -> proc_macro::TokenStream {
    expand::expand(input.into()).into()
}

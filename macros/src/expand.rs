//! The pipeline: parse, check, then lower, differentiate, simplify and emit each potential.
//! Errors stop the pipeline before code generation and come back as `compile_error!`s.

use proc_macro2::TokenStream;

use crate::el_text::{self, Style, TermFlux};
use crate::emit::{self, Compiled, CompiledTerm};
use crate::ir::Dag;
use crate::typed::Potential;
use crate::{check, diff, lower, parse, simplify};

pub fn expand(input: TokenStream) -> TokenStream {
    match expand_checked(input) {
        Ok(tokens) => tokens,
        Err(e) => e.to_compile_error(),
    }
}

fn expand_checked(input: TokenStream) -> syn::Result<TokenStream> {
    let ast = parse::parse(input)?;
    let potentials = check::check(&ast)?;
    Ok(potentials.iter().map(|p| emit::potential(&compile(p))).collect())
}

/// Everything code generation needs of one checked potential.
pub fn compile(p: &Potential) -> Compiled<'_> {
    let terms: Vec<CompiledTerm> = p
        .terms
        .iter()
        .map(|term| {
            let mut dag = Dag::new();
            let root = lower::term(&mut dag, term);
            let plan = diff::flux(&mut dag, root);
            let (density, plan) = simplify::kernel(&mut dag, root, &plan);
            CompiledTerm {
                term,
                dag,
                density,
                plan,
            }
        })
        .collect();
    let coeffs: Vec<(String, _)> = p
        .coeffs
        .iter()
        .map(|c| (c.name.to_string(), c.kind))
        .collect();
    let fluxes: Vec<TermFlux> = terms
        .iter()
        .map(|ct| TermFlux {
            dag: &ct.dag,
            plan: &ct.plan,
            index_names: &ct.term.index_names,
            outer: (0..ct.term.outer)
                .map(|v| {
                    let cons = ct
                        .term
                        .constraints
                        .iter()
                        .filter(|c| c.0 == v)
                        .map(|c| (c.1, c.2))
                        .collect();
                    (v, cons)
                })
                .collect(),
        })
        .collect();
    let euler_lagrange = el_text::euler_lagrange(Style::Text, &coeffs, &fluxes);
    let euler_lagrange_latex = el_text::euler_lagrange(Style::Latex, &coeffs, &fluxes);
    drop(fluxes);
    Compiled {
        potential: p,
        terms,
        euler_lagrange,
        euler_lagrange_latex,
    }
}

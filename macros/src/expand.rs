//! The pipeline: parse, check, then lower, differentiate, simplify and emit each potential.
//! Errors stop the pipeline before code generation and come back as `compile_error!`s,
//! next to stand-in items that keep later uses of the declared structs quiet.

use proc_macro2::TokenStream;

use crate::el_text::{self, Operator, Style, TermFlux};
use crate::emit::{self, Compiled, CompiledTerm};
use std::borrow::Cow;

use crate::diff::Accum;
use crate::ir::{Dag, Id};
use crate::projection::Penalty;
use crate::typed::{Body, CoefKind, Potential, Term};
use crate::{
    check, diff, linearise, lower, parse, projection, rest_cache, simplify, stub, symmetry,
};

pub fn expand(input: TokenStream) -> TokenStream {
    match expand_checked(input.clone()) {
        Ok(tokens) => tokens,
        Err(e) => {
            let mut out = e.to_compile_error();
            out.extend(stub::stubs(input));
            out
        }
    }
}

fn expand_checked(input: TokenStream) -> syn::Result<TokenStream> {
    let ast = parse::parse(input)?;
    let potentials = check::check(&ast)?;
    Ok(potentials
        .iter()
        .map(|p| emit::potential(&compile(p)))
        .collect())
}

/// Everything code generation needs of one checked potential.
///
/// Kernels come from each term as evaluated ([`symmetry::merge_ordered_pairs`] may evaluate a
/// term over ordered pairs once per unordered pair); the Euler–Lagrange text from each term as
/// written.
pub fn compile(p: &Potential) -> Compiled<'_> {
    let terms: Vec<CompiledTerm> = p
        .terms
        .iter()
        .map(|written| {
            let term = match symmetry::merge_ordered_pairs(written) {
                Some(merged) => Cow::Owned(merged),
                None => Cow::Borrowed(written),
            };
            let (mut dag, density, plan, penalty) = differentiate(&term);
            let (variation, linear) = linearise::linearise(&mut dag, &plan);
            // Block kernels only for straight-line terms over the jet; the rest cache says
            // what of the rest shape they pass through.
            let block = term.inner == 0 && !term.uses_q(&p.coeffs) && !term.uses_t();
            let cache = block
                .then(|| {
                    rest_cache::rest_cache(&dag, &[(density, &plan), (variation, &linear)], |i| {
                        p.coeffs
                            .get(i as usize)
                            .is_some_and(|c| c.kind == CoefKind::Field)
                    })
                })
                .flatten();
            CompiledTerm {
                term,
                dag,
                density,
                plan,
                variation,
                linear,
                penalty,
                cache,
            }
        })
        .collect();
    // The terms as written, differentiated again where they are evaluated otherwise.
    let written: Vec<Option<Written>> = p
        .terms
        .iter()
        .zip(&terms)
        .map(|(t, ct)| {
            matches!(ct.term, Cow::Owned(_)).then(|| {
                let (mut dag, _, plan, _) = differentiate(t);
                let (_, linear) = linearise::linearise(&mut dag, &plan);
                (dag, plan, linear)
            })
        })
        .collect();
    let coeffs: Vec<(String, _)> = p
        .coeffs
        .iter()
        .map(|c| (c.name.to_string(), c.kind))
        .collect();
    let operator = |linear: bool| -> Vec<TermFlux> {
        p.terms
            .iter()
            .zip(&terms)
            .zip(&written)
            .map(|((term, ct), written)| TermFlux {
                dag: written.as_ref().map_or(&ct.dag, |w| &w.0),
                plan: match (written, linear) {
                    (Some(w), false) => &w.1,
                    (Some(w), true) => &w.2,
                    (None, false) => &ct.plan,
                    (None, true) => &ct.linear,
                },
                index_names: &term.index_names,
                outer: (0..term.outer)
                    .map(|v| {
                        let cons = term
                            .constraints
                            .iter()
                            .filter(|c| c.0 == v)
                            .map(|c| (c.1, c.2))
                            .collect();
                        (v, cons)
                    })
                    .collect(),
            })
            .collect()
    };
    let (fluxes, linear) = (operator(false), operator(true));
    let euler_lagrange = el_text::euler_lagrange(Style::Text, &coeffs, &fluxes);
    let euler_lagrange_latex = el_text::euler_lagrange(Style::Latex, &coeffs, &fluxes);
    let linearised = el_text::operator(Operator::Linearised, Style::Text, &coeffs, &linear);
    let linearised_latex = el_text::operator(Operator::Linearised, Style::Latex, &coeffs, &linear);
    drop(linear);
    drop(fluxes);
    Compiled {
        potential: p,
        terms,
        euler_lagrange,
        euler_lagrange_latex,
        linearised,
        linearised_latex,
    }
}

/// A term as written, differentiated: its DAG, flux plan and linearised flux plan.
type Written = (Dag, Vec<Accum>, Vec<Accum>);

/// A term's DAG, its density node, its simplified flux plan, and its structure if its
/// projected Hessian has a closed form ([`projection`]).
fn differentiate(term: &Term) -> (Dag, Id, Vec<Accum>, Option<Penalty>) {
    let mut dag = Dag::new();
    let root = lower::term(&mut dag, term);
    let penalty = projection::penalty(&mut dag, root, &term.reads(Body::R));
    let plan = diff::flux(&mut dag, root);
    let (density, plan) = simplify::kernel(&mut dag, root, &plan);
    (dag, density, plan, penalty)
}

#[cfg(test)]
mod tests {
    use super::expand;

    const VALID: [&str; 4] = [
        "/// Docs.\npub struct Bending { c: per_axis } density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2;",
        "struct Shear { c: per_pair } density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;",
        "struct Lap { c: scalar, w: field } density = c * |sum(j) d(r, j, j)|^2 - w * atan2(r[0], 1 + q[0]^2) / sqrt(t);",
        "struct Odd {} density = 2^2000 * |r| + 0 * |d(r, 0)| + sum(j) sum(k > j) 0^0 * <d(r, j, k), d(r, k, j)>^-3 + ln(0) * r[1];",
    ];

    /// The macro answers every input, however broken, with tokens: code or errors.
    #[test]
    fn never_panics() {
        for src in VALID {
            let out = expand(src.parse().unwrap());
            assert!(!out.to_string().contains("compile_error"), "{src}: {out}");
            let chars: Vec<char> = src.chars().collect();
            for i in 0..chars.len() {
                let variants = [
                    chars[..i].iter().collect::<String>(),
                    chars[..i].iter().chain(&chars[i + 1..]).collect::<String>(),
                    chars[..i]
                        .iter()
                        .chain(&['|', '<'])
                        .chain(&chars[i..])
                        .collect::<String>(),
                ];
                for v in variants {
                    let Ok(tokens) = v.parse::<proc_macro2::TokenStream>() else {
                        continue;
                    };
                    let result = std::panic::catch_unwind(|| expand(tokens));
                    assert!(result.is_ok(), "panicked on {v:?}");
                }
            }
        }
    }

    /// Densities at (within three levels of) the nesting limit, of every construct, go through every stage (all of
    /// which recurse along the tree) on the stack the compiler runs macros with, and one level
    /// more is an error.
    #[test]
    fn the_deepest_densities_compile() {
        let run = || {
            let max = crate::parse::MAX_DEPTH as usize;
            let n = max - 2;
            let cases = [
                format!("{}|r|{}", "(".repeat(n - 1), ")".repeat(n - 1)),
                format!("{}r[0]{}", "sin(".repeat(n), ")".repeat(n)),
                format!("{}|r|", "-".repeat(n)),
                format!("r[0]{}", "^r[0]".repeat(n)),
                vec!["r[0]"; n].join(" + "),
                vec!["r[0]"; n].join(" * "),
                format!("{}|r|{}", "|r * ".repeat(n / 2), "|".repeat(n / 2)),
                format!(
                    "{}<r, r>{}",
                    "<r, r * ".repeat(n / 2 - 1),
                    ">".repeat(n / 2 - 1)
                ),
                format!(
                    "{}|d(r, 0)|^2{}",
                    "sqrt(1 + ".repeat(n / 2 - 1),
                    ")".repeat(n / 2 - 1)
                ),
            ];
            for density in cases {
                let src = format!("struct P {{}} density = {density};");
                let out = expand(src.parse().unwrap()).to_string();
                assert!(!out.contains("compile_error"), "{density}");
                // Four levels more: each case is within three of the limit.
                let deeper = format!("struct P {{}} density = -(-({density}));");
                let out = expand(deeper.parse().unwrap()).to_string();
                assert!(out.contains("expression nested too deeply"), "{density}");
            }
        };
        std::thread::Builder::new()
            .stack_size(8 << 20)
            .spawn(run)
            .expect("a thread")
            .join()
            .expect("no panic");
    }

    #[test]
    fn errors_become_compile_errors() {
        let out = expand("struct P {} density = |t|;".parse().unwrap()).to_string();
        assert!(out.contains("compile_error"), "{out}");
        assert!(!out.contains("match term"), "no kernels on error: {out}");
        assert!(out.contains("struct P"), "a stand-in struct: {out}");
    }
}

//! The generated items: the coefficient struct, its inherent items, and the
//! `frechet::Potential` implementation whose kernels [`body`](crate::body) writes.

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

use crate::body::{block_row, index_ident, Gen};
use crate::diff::Accum;
use crate::ir::{Dag, Id};
use crate::typed::{Ax, Body, CoefKind, DimUse, Potential, Rel, SlotKey, Term};

/// One term after lowering, differentiation and simplification.
pub struct CompiledTerm<'a> {
    pub term: &'a Term,
    pub dag: Dag,
    pub density: Id,
    pub plan: Vec<Accum>,
}

pub struct Compiled<'a> {
    pub potential: &'a Potential,
    pub terms: Vec<CompiledTerm<'a>>,
    pub euler_lagrange: String,
    pub euler_lagrange_latex: String,
}

/// Lints the generated code may trip in a user's crate; none matters for generated code.
fn allows() -> TokenStream {
    quote! {
        #[allow(
            unused_variables,
            unused_mut,
            unused_parens,
            unused_braces,
            non_snake_case,
            clippy::all,
            clippy::pedantic,
            clippy::nursery
        )]
    }
}

fn coef_type(kind: CoefKind) -> TokenStream {
    match kind {
        CoefKind::Scalar => quote!(T),
        CoefKind::PerAxis => quote!([T; M]),
        CoefKind::PerPair => quote!([[T; M]; M]),
        CoefKind::Field => quote!(::frechet::Field<T, M>),
    }
}

fn axis(ax: Ax) -> TokenStream {
    match ax {
        Ax::Var(v) => quote!(::frechet::Axis::Index(#v)),
        Ax::Fixed(a) => quote!(::frechet::Axis::Fixed(#a)),
    }
}

fn slot(s: SlotKey) -> TokenStream {
    match s {
        SlotKey::Value => quote!(::frechet::Slot::Value),
        SlotKey::D1(a) => {
            let a = axis(a);
            quote!(::frechet::Slot::D1(#a))
        }
        SlotKey::D2(a, b) => {
            let (a, b) = (axis(a), axis(b));
            quote!(::frechet::Slot::D2(#a, #b))
        }
    }
}

fn relation(r: Rel) -> TokenStream {
    match r {
        Rel::Ne => quote!(::frechet::Relation::Ne),
        Rel::Lt => quote!(::frechet::Relation::Lt),
        Rel::Le => quote!(::frechet::Relation::Le),
        Rel::Gt => quote!(::frechet::Relation::Gt),
        Rel::Ge => quote!(::frechet::Relation::Ge),
    }
}

fn term_info(p: &Potential, t: &Term) -> TokenStream {
    let source = &t.source;
    let (outer, inner) = (t.outer, t.inner);
    let constraints = t.constraints.iter().map(|(index, rel, other)| {
        let rel = relation(*rel);
        quote!(::frechet::Constraint { index: #index, relation: #rel, other: #other })
    });
    let reads = t.reads(Body::R).into_iter().map(slot);
    let rest_reads = t.reads(Body::S).into_iter().map(slot);
    let uses_q = t.uses_q(&p.coeffs);
    let uses_t = t.uses_t();
    quote! {
        ::frechet::TermInfo {
            source: #source,
            outer: #outer,
            inner: #inner,
            constraints: &[#(#constraints),*],
            reads: &[#(#reads),*],
            rest_reads: &[#(#rest_reads),*],
            uses_q: #uses_q,
            uses_t: #uses_t,
        }
    }
}

fn check_coefficients(p: &Potential) -> TokenStream {
    let potential = p.name.to_string();
    let real = quote!(<T as ::frechet::Real>);
    let checks = p.coeffs.iter().map(|c| {
        let field = &c.name;
        let name = field.to_string();
        let fail = |at: TokenStream| {
            quote! {
                if !(#real::is_finite(v) && v >= T::ZERO) {
                    return ::core::result::Result::Err(::frechet::CoefficientError {
                        potential: #potential,
                        name: #name,
                        at: #at,
                        value: #real::to_f64(v),
                    });
                }
            }
        };
        match c.kind {
            CoefKind::Scalar => {
                let f = fail(quote!(::std::string::String::new()));
                quote! { { let v: T = self.#field; #f } }
            }
            CoefKind::PerAxis => {
                let f = fail(quote!(::std::format!("[{}]", a)));
                quote! {
                    for (a, v) in self.#field.iter().enumerate() {
                        let v: T = *v;
                        #f
                    }
                }
            }
            CoefKind::PerPair => {
                let f = fail(quote!(::std::format!("[{}][{}]", a, b)));
                quote! {
                    for (a, row) in self.#field.iter().enumerate() {
                        for (b, v) in row.iter().enumerate() {
                            let v: T = *v;
                            #f
                        }
                    }
                }
            }
            // Checked where a discretisation evaluates it.
            CoefKind::Field => quote!(),
        }
    });
    quote! {
        #[inline]
        fn check_coefficients(&self) -> ::core::result::Result<(), ::frechet::CoefficientError> {
            #(#checks)*
            ::core::result::Result::Ok(())
        }
    }
}

/// The override of `check_dimensions`: each literal component or axis against `N` or `M`,
/// which the kernels index with it. Nothing where the density has no literals.
fn check_dimensions(p: &Potential) -> TokenStream {
    if p.literals.is_empty() {
        return quote!();
    }
    let potential = p.name.to_string();
    let checks = p.literals.iter().map(|l| {
        let (what, bound) = match l.what {
            DimUse::Component => (quote!(Component), quote!(N)),
            DimUse::PointComponent => (quote!(PointComponent), quote!(M)),
            DimUse::Axis => (quote!(Axis), quote!(M)),
            DimUse::CoefficientIndex => (quote!(CoefficientIndex), quote!(M)),
        };
        let value = Literal::usize_unsuffixed(l.value as usize);
        let source = &l.source;
        quote! {
            if #value >= #bound {
                return ::core::result::Result::Err(::frechet::DimensionError {
                    potential: #potential,
                    what: ::frechet::DimensionUse::#what,
                    expression: #source,
                    literal: #value,
                    dimension: #bound,
                });
            }
        }
    });
    quote! {
        fn check_dimensions(&self) -> ::core::result::Result<(), ::frechet::DimensionError> {
            #(#checks)*
            ::core::result::Result::Ok(())
        }
    }
}

/// The `match term { ... }` of `term_density` (flux: `false`) or `term_flux` (`true`).
fn kernel_match(c: &Compiled, coeffs: &[(Ident, CoefKind)], flux: bool) -> TokenStream {
    let arms = c.terms.iter().enumerate().map(|(i, ct)| {
        let t = ct.term;
        let bind = (0..t.outer).map(|v| {
            let ix = index_ident(&t.index_names, v);
            let at = Literal::usize_unsuffixed(v as usize);
            quote!(let #ix: usize = index[#at];)
        });
        let mut g = Gen::new(&ct.dag, coeffs, t);
        let value = g.value(ct.density);
        if flux {
            g.accumulate(&ct.plan);
        }
        let stmts = g.finish();
        let i = Literal::usize_unsuffixed(i);
        quote! {
            #i => {
                #(#bind)*
                #(#stmts)*
                #value
            }
        }
    });
    let name = c.potential.name.to_string();
    let n = c.terms.len();
    quote! {
        match term {
            #(#arms)*
            _ => ::core::panic!("potential `{}` has {} terms, but term {} was asked for", #name, #n, term),
        }
    }
}

/// The `match term { ... }` of `term_flux_block`: for a term without inner sums that reads
/// neither `q` nor `t`, a loop over the sites whose body is `term_flux`'s straight-line code on
/// rows of slot values; `None` for every other term.
fn block_match(c: &Compiled, coeffs: &[(Ident, CoefKind)]) -> TokenStream {
    let p = c.potential;
    let arms = c.terms.iter().enumerate().map(|(i, ct)| {
        let t = ct.term;
        let i = Literal::usize_unsuffixed(i);
        if t.inner != 0 || t.uses_q(&p.coeffs) || t.uses_t() {
            return quote!(#i => ::core::option::Option::None,);
        }
        let bind = (0..t.outer).map(|v| {
            let ix = index_ident(&t.index_names, v);
            let at = Literal::usize_unsuffixed(v as usize);
            quote!(let #ix: usize = index[#at];)
        });
        let rows =
            |kind: char, n: usize| -> Vec<Ident> { (0..n).map(|k| block_row(kind, k)).collect() };
        let (nr, ns) = (t.reads(Body::R).len(), t.reads(Body::S).len());
        let (r, s, f) = (rows('r', nr), rows('s', ns), rows('f', nr));
        let mut g = Gen::new_block(&ct.dag, coeffs, t);
        let value = g.value(ct.density);
        g.accumulate(&ct.plan);
        let stmts = g.finish();
        quote! {
            #i => {
                #(#bind)*
                let [#(#r),*] = reads else {
                    ::core::panic!("term {} reads {} body slots", #i, #nr)
                };
                let [#(#s),*] = rest else {
                    ::core::panic!("term {} reads {} rest slots", #i, #ns)
                };
                let [#(#f),*] = flux else {
                    ::core::panic!("term {} has {} flux rows", #i, #nr)
                };
                #(let #r: &[[T; N]] = &#r[..sites];)*
                #(let #s: &[[T; N]] = &#s[..sites];)*
                #(let #f: &mut [[T; N]] = &mut #f[..sites];)*
                let mut density: T = T::ZERO;
                for i in 0..sites {
                    #(#stmts)*
                    density += #value;
                }
                ::core::option::Option::Some(density)
            }
        }
    });
    let name = p.name.to_string();
    let n = c.terms.len();
    quote! {
        match term {
            #(#arms)*
            _ => ::core::panic!("potential `{}` has {} terms, but term {} was asked for", #name, #n, term),
        }
    }
}

pub fn potential(c: &Compiled) -> TokenStream {
    let p = c.potential;
    let (attrs, vis, name) = (&p.attrs, &p.vis, &p.name);
    let allows = allows();
    let coeffs: Vec<(Ident, CoefKind)> =
        p.coeffs.iter().map(|c| (c.name.clone(), c.kind)).collect();
    let fields = p.coeffs.iter().map(|c| {
        let (cname, ty) = (&c.name, coef_type(c.kind));
        let docs: Vec<&syn::Attribute> = c.attrs.iter().collect();
        let default_doc = if docs.iter().any(|a| a.path().is_ident("doc")) {
            quote!()
        } else {
            let d = format!("The `{}` coefficient `{}`.", c.kind.name(), c.name);
            quote!(#[doc = #d])
        };
        quote!(#(#docs)* #default_doc pub #cname: #ty,)
    });
    let marker = format_ident!("_marker");
    let needs_marker = p.coeffs.is_empty();
    let marker_field = if needs_marker {
        quote!(#marker: ::core::marker::PhantomData<T>,)
    } else {
        quote!()
    };
    let marker_init = if needs_marker {
        quote!(#marker: ::core::marker::PhantomData,)
    } else {
        quote!()
    };
    let params = p.coeffs.iter().map(|c| {
        let (cname, ty) = (&c.name, coef_type(c.kind));
        quote!(#cname: #ty)
    });
    let inits = p.coeffs.iter().map(|c| &c.name);
    let source = &p.source;
    let el = &c.euler_lagrange;
    let el_latex = &c.euler_lagrange_latex;
    let infos = p.terms.iter().map(|t| term_info(p, t));
    let name_str = name.to_string();
    let density = kernel_match(c, &coeffs, false);
    let flux = kernel_match(c, &coeffs, true);
    let block = block_match(c, &coeffs);
    let check = check_coefficients(p);
    let dimensions = check_dimensions(p);
    let struct_doc = if attrs.iter().any(|a| a.path().is_ident("doc")) {
        quote!()
    } else {
        let d = format!("The potential `{name}` with density `{source}`.");
        quote!(#[doc = #d])
    };
    quote! {
        #(#attrs)*
        #struct_doc
        #[derive(Clone, Debug)]
        #allows
        #vis struct #name<T, const M: usize> {
            #(#fields)*
            #marker_field
        }

        #allows
        impl<T, const M: usize> #name<T, M> {
            /// The density as declared.
            pub const DENSITY: &'static str = #source;
            /// The Euler–Lagrange operator `δE/δr` of the density.
            pub const EULER_LAGRANGE: &'static str = #el;
            /// The Euler–Lagrange operator as LaTeX.
            pub const EULER_LAGRANGE_LATEX: &'static str = #el_latex;
            /// The terms of the density.
            pub const TERMS: &'static [::frechet::TermInfo] = &[#(#infos),*];

            /// The potential with these coefficients, in declared order.
            #[allow(clippy::too_many_arguments)]
            pub fn new(#(#params),*) -> Self {
                Self { #(#inits,)* #marker_init }
            }
        }

        #allows
        impl<T: ::frechet::Real, const M: usize, const N: usize> ::frechet::Potential<T, M, N>
            for #name<T, M>
        {
            #[inline]
            fn name(&self) -> &'static str {
                #name_str
            }

            #[inline]
            fn terms(&self) -> &'static [::frechet::TermInfo] {
                Self::TERMS
            }

            #[inline]
            fn term_density(
                &self,
                term: usize,
                index: &[usize],
                jet: &::frechet::Jet<T, M, N>,
                rest: &::frechet::Jet<T, M, N>,
            ) -> T {
                #density
            }

            #[inline]
            fn term_flux(
                &self,
                term: usize,
                index: &[usize],
                jet: &::frechet::Jet<T, M, N>,
                rest: &::frechet::Jet<T, M, N>,
                flux: &mut ::frechet::Flux<T, M, N>,
            ) -> T {
                #flux
            }

            #[inline]
            fn term_flux_block(
                &self,
                term: usize,
                index: &[usize],
                reads: &[&[[T; N]]],
                rest: &[&[[T; N]]],
                flux: &mut [&mut [[T; N]]],
                sites: usize,
            ) -> ::core::option::Option<T> {
                #block
            }

            #[inline]
            fn euler_lagrange(&self) -> &'static str {
                Self::EULER_LAGRANGE
            }

            #[inline]
            fn euler_lagrange_latex(&self) -> &'static str {
                Self::EULER_LAGRANGE_LATEX
            }

            #check

            #dimensions
        }
    }
}

#[cfg(test)]
mod tests {
    use proc_macro2::TokenStream;

    /// The Bending built-in, declared as the facade crate declares it.
    const BENDING: &str = "
        /// Bending (eq. 12).
        pub struct Bending {
            /// Bending stiffness along each axis.
            c: per_axis,
        }
        density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2;
    ";

    fn expand(src: &str) -> String {
        let tokens: TokenStream = src.parse().expect("tokens");
        let out = crate::expand::expand(tokens);
        let file: syn::File = syn::parse2(out).expect("generated code parses as a file");
        prettyplease::unparse(&file)
    }

    /// Generated code reaches the runtime only through absolute paths.
    #[test]
    fn paths_are_absolute() {
        let tokens: TokenStream = BENDING.parse().unwrap();
        let out = crate::expand::expand(tokens).to_string();
        let mut rest = out.as_str();
        while let Some(at) = rest.find("frechet") {
            assert!(
                rest[..at].ends_with(":: "),
                "relative path before: {}",
                &rest[at..]
            );
            rest = &rest[at + 1..];
        }
        assert!(!out.contains(" use "), "no imports");
    }

    /// Inner sums become loops; what does not depend on the loop index is computed outside.
    #[test]
    fn inner_sums_are_loops_with_hoisting() {
        let out = expand("struct Lap { c: scalar } density = c * |sum(j) d(r, j, j)|^2;");
        let flux = &out[out.find("fn term_flux").unwrap()..];
        let loops: Vec<usize> = flux
            .match_indices("for ix_j_0 in 0..M")
            .map(|m| m.0)
            .collect();
        assert_eq!(
            loops.len(),
            2,
            "one loop for the sum, one for its fluxes:\n{flux}"
        );
        let coef = flux.find("self.c").unwrap();
        assert!(
            coef < loops[0],
            "the coefficient is read once, before the loops"
        );
        // The flux of d(r, j, j) inside the second loop is loop-invariant: 2 c Σ.
        let second = &flux[loops[1]..];
        assert!(
            second.contains("axpy(&mut flux.d2[ix_j_0][ix_j_0]"),
            "{second}"
        );
    }

    /// Each term is a match arm with its outer indices bound from `index`.
    #[test]
    fn terms_are_match_arms() {
        let out = expand(
            "struct P { c: per_pair, b: scalar } density = sum(j, k != j) c[j][k] * <d(r, j), d(r, k)>^2 - b * |r|^2;",
        );
        assert!(out.contains("let ix_j_0: usize = index[0];"));
        assert!(out.contains("let ix_k_1: usize = index[1];"));
        assert!(out.contains("1 => {"));
        assert!(out.contains("relation: ::frechet::Relation::Ne"));
    }

    /// Every literal component, axis and coefficient index is checked against the dimension
    /// it indexes, once; a density without literals keeps the provided (always `Ok`) method.
    #[test]
    fn literals_are_checked_against_dimensions() {
        let out = expand(
            "struct P { c: per_axis } density = c[1] * r[2] * r[2] + |d(r, 0, 1)| + q[1] * |r| + sum(j0) c[j0] * d(r, j0)[0];",
        );
        let check = &out[out.find("fn check_dimensions").expect("an override")..];
        let order: Vec<usize> = [
            "expression: \"c[1]\"",
            "expression: \"r[2]\"",
            "expression: \"d(r, 0, 1)\"",
            "expression: \"q[1]\"",
            "expression: \"d(r, j0)[0]\"",
        ]
        .iter()
        .map(|e| check.find(e).unwrap_or_else(|| panic!("{e}: {check}")))
        .collect();
        assert!(order.windows(2).all(|w| w[0] < w[1]), "{check}");
        assert_eq!(check.matches("\"r[2]\"").count(), 1, "once: {check}");
        assert_eq!(
            check.matches("\"d(r, 0, 1)\"").count(),
            2,
            "both axes: {check}"
        );
        assert!(check.contains("if 2 >= N"), "{check}");
        assert!(check.contains("if 1 >= M"), "{check}");
        assert!(check.contains("::frechet::DimensionUse::PointComponent"));
        assert!(check.contains("::frechet::DimensionUse::CoefficientIndex"));
        assert!(!expand(BENDING).contains("fn check_dimensions"));
    }

    /// The code emitted for Bending, against the checked-in snapshot; run with
    /// `FRECHET_BLESS=1` to rewrite it after an intended change.
    #[test]
    fn bending_snapshot() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/snapshots/bending.rs");
        let got = expand(BENDING);
        if std::env::var_os("FRECHET_BLESS").is_some() {
            std::fs::create_dir_all(concat!(env!("CARGO_MANIFEST_DIR"), "/snapshots"))
                .expect("snapshot folder");
            std::fs::write(path, &got).expect("write snapshot");
            return;
        }
        let want = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            got == want,
            "emitted code differs from snapshots/bending.rs (FRECHET_BLESS=1 rewrites it):\n{got}"
        );
    }
}

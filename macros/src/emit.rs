//! The generated items: the coefficient struct, its inherent items, and the
//! `frechet::Potential` implementation whose kernels [`body`](crate::body) writes.

use std::borrow::Cow;

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

use crate::body::{block_row, index_ident, Gen};
use crate::diff::Accum;
use crate::ir::{Dag, Id};
use crate::projection::Penalty;
use crate::rest_cache::RestCache;
use crate::typed::{Ax, Body, CoefKind, DimUse, Potential, Rel, SlotKey, Term};

/// One term after lowering, differentiation and simplification.
pub struct CompiledTerm<'a> {
    /// The term as its kernels evaluate it (see [`crate::symmetry`]).
    pub term: Cow<'a, Term>,
    pub dag: Dag,
    pub density: Id,
    pub plan: Vec<Accum>,
    /// The first variation along a direction jet, and the plan of its fluxes: the linearised
    /// fluxes ([`crate::linearise`]).
    pub variation: Id,
    pub linear: Vec<Accum>,
    /// The term's structure where it is `c (|v| − S)²` or `c (⟨u, v⟩ − S)²`, whose projected
    /// Hessian has a closed form ([`crate::projection`]).
    pub penalty: Option<Penalty>,
    /// The rest cache of the term's block kernels; `None` where it has none.
    pub cache: Option<RestCache>,
}

pub struct Compiled<'a> {
    pub potential: &'a Potential,
    pub terms: Vec<CompiledTerm<'a>>,
    pub euler_lagrange: String,
    pub euler_lagrange_latex: String,
    /// The linearised Euler–Lagrange operator (the Jacobi operator `δ²E`), text and LaTeX.
    pub linearised: String,
    pub linearised_latex: String,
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

fn term_info(p: &Potential, ct: &CompiledTerm) -> TokenStream {
    let t: &Term = &ct.term;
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
    let (cache_scalars, cache_vectors) = ct.cache.as_ref().map_or((0, 0), RestCache::counts);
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
            cache_scalars: #cache_scalars,
            cache_vectors: #cache_vectors,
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

/// `let j: usize = index[0]; ...`: a kernel arm's outer sum indices.
fn bind_indices(t: &Term) -> TokenStream {
    let bind = (0..t.outer).map(|v| {
        let ix = index_ident(&t.index_names, v);
        let at = Literal::usize_unsuffixed(v as usize);
        quote!(let #ix: usize = index[#at];)
    });
    quote!(#(#bind)*)
}

/// `match term { arms, _ => panic }`, the dispatch of every kernel entry.
fn term_match(c: &Compiled, arms: impl Iterator<Item = TokenStream>) -> TokenStream {
    let name = c.potential.name.to_string();
    let n = c.terms.len();
    quote! {
        match term {
            #(#arms)*
            _ => ::core::panic!("potential `{}` has {} terms, but term {} was asked for", #name, #n, term),
        }
    }
}

/// Which pointwise kernel a `match term { ... }` is of.
#[derive(Clone, Copy, PartialEq)]
enum Pointwise {
    /// `term_density`.
    Density,
    /// `term_flux`.
    Flux,
    /// `term_flux_linear`.
    Linear,
}

/// Which block kernel a `match term { ... }` is of.
#[derive(Clone, Copy, PartialEq)]
enum BlockKernel {
    /// `term_flux_block`.
    Flux,
    /// `term_flux_linear_block`.
    Linear,
}

/// The `match term { ... }` of one pointwise kernel.
fn kernel_match(c: &Compiled, coeffs: &[(Ident, CoefKind)], kernel: Pointwise) -> TokenStream {
    let arms = c.terms.iter().enumerate().map(|(i, ct)| {
        let t: &Term = &ct.term;
        let bind = bind_indices(t);
        let mut g = Gen::new(&ct.dag, coeffs, t);
        let (value, plan) = match kernel {
            Pointwise::Density => (g.value(ct.density), None),
            Pointwise::Flux => (g.value(ct.density), Some(&ct.plan)),
            Pointwise::Linear => (g.value(ct.variation), Some(&ct.linear)),
        };
        if let Some(plan) = plan {
            g.accumulate(plan);
        }
        let stmts = g.finish();
        let i = Literal::usize_unsuffixed(i);
        quote! {
            #i => {
                #bind
                #(#stmts)*
                #value
            }
        }
    });
    term_match(c, arms)
}

/// The `match term { ... }` of `term_hessian_projected`: the closed form where a term has one,
/// `None` elsewhere.
/// The `match term` of `term_hessian_projected` (`projected`) or of `term_hessian`: the
/// closed form of every term the projection stage recognised.
fn projection_match(c: &Compiled, coeffs: &[(Ident, CoefKind)], projected: bool) -> TokenStream {
    let arms = c.terms.iter().enumerate().filter_map(|(i, ct)| {
        let p = ct.penalty?;
        let t: &Term = &ct.term;
        let bind = bind_indices(t);
        let mut g = Gen::new(&ct.dag, coeffs, t);
        let call = match p {
            Penalty::Norm { scale, slot, rest } => {
                let (scale, v, rest) = (g.value(scale), g.value(slot), g.value(rest));
                let f = match projected {
                    true => quote!(projected_norm_penalty_hessian),
                    false => quote!(norm_penalty_hessian),
                };
                quote!(::frechet::kernel::#f(block, #scale, #v, #rest))
            }
            // `u`, `v` are in the term's read order, the block's.
            Penalty::Dot { scale, u, v, rest } => {
                let (scale, u, v) = (g.value(scale), g.value(u), g.value(v));
                let rest = g.value(rest);
                let f = match projected {
                    true => quote!(projected_dot_penalty_hessian),
                    false => quote!(dot_penalty_hessian),
                };
                quote!(::frechet::kernel::#f(block, #scale, #u, #v, #rest))
            }
        };
        let stmts = g.finish();
        let i = Literal::usize_unsuffixed(i);
        Some(quote! {
            #i => {
                #bind
                #(#stmts)*
                #call
            }
        })
    });
    quote! {
        match term {
            #(#arms)*
            _ => ::core::option::Option::None,
        }
    }
}

/// `if rows.len() != count { panic }`: a block kernel takes exactly the rows its term's
/// `TermInfo` implies.
fn row_count(term: &Literal, rows: &str, count: TokenStream) -> TokenStream {
    let ident = format_ident!("{}", rows);
    quote! {
        if #ident.len() != #count {
            ::frechet::kernel::wrong_row_count(#term, #rows, #count, #ident.len());
        }
    }
}

/// [`row_count`] for a [`SlotSource`](frechet::SlotSource) named `rows`.
fn row_count_of(term: &Literal, rows: &str, count: TokenStream) -> TokenStream {
    let ident = format_ident!("{}", rows);
    quote! {
        let given: usize = ::frechet::SlotSource::<'a, T, N>::row_count(#ident);
        if given != #count {
            ::frechet::kernel::wrong_row_count(#term, #rows, #count, given);
        }
    }
}

/// The `match term { ... }` of a block kernel: an arm from `arm` for every term with a rest
/// cache (see [`RestCache`]), `None` for every other term.
fn block_arms(
    c: &Compiled,
    mut arm: impl FnMut(&Literal, &CompiledTerm, &RestCache) -> TokenStream,
) -> TokenStream {
    let arms = c.terms.iter().enumerate().map(|(i, ct)| {
        let i = Literal::usize_unsuffixed(i);
        let Some(cache) = &ct.cache else {
            return quote!(#i => ::core::option::Option::None,);
        };
        let t: &Term = &ct.term;
        let bind = bind_indices(t);
        let body = arm(&i, ct, cache);
        quote! {
            #i => {
                #bind
                #body
            }
        }
    });
    term_match(c, arms)
}

/// Row identifiers `kind0, kind1, ...`.
fn rows(kind: &str, n: usize) -> Vec<Ident> {
    (0..n).map(|k| block_row(kind, k)).collect()
}

/// Literals `0, 1, ...`.
fn literals(n: usize) -> Vec<Literal> {
    (0..n).map(Literal::usize_unsuffixed).collect()
}

/// The number of cache rows, `scalars + vectors * N`.
fn cache_rows(cache: &RestCache) -> TokenStream {
    let ns = Literal::usize_unsuffixed(cache.scalars.len());
    let nv = Literal::usize_unsuffixed(cache.vectors.len());
    quote!(#ns + #nv * N)
}

/// The arms of `term_rest_block`: a loop over the sites that computes the term's rest cache
/// from coordinate-major rows of rest slot values and overwrites the cache rows with it.
fn rest_match(c: &Compiled, coeffs: &[(Ident, CoefKind)]) -> TokenStream {
    block_arms(c, |i, ct, cache| {
        let t: &Term = &ct.term;
        let ns = t.reads(Body::S).len();
        let (s, s_at) = (rows("s", ns), literals(ns));
        let (cs, cv) = (
            rows("cs", cache.scalars.len()),
            rows("cv", cache.vectors.len()),
        );
        let mut g = Gen::new_block(&ct.dag, coeffs, t, None);
        let scalars: Vec<TokenStream> = cache.scalars.iter().map(|&id| g.value(id)).collect();
        let vectors: Vec<TokenStream> = cache.vectors.iter().map(|&id| g.value(id)).collect();
        let stmts = g.finish();
        let nsl = Literal::usize_unsuffixed(ns);
        let check_rest = row_count(i, "rest", quote!(#nsl * N));
        let check_cache = row_count(i, "cache", cache_rows(cache));
        quote! {
            #check_rest
            #check_cache
            #(let #s: [&[T]; N] = ::frechet::kernel::rows(rest, #s_at * N, sites);)*
            let mut cache_rows = cache.iter_mut();
            #(let #cs: &mut [T] = ::frechet::kernel::take_row(&mut cache_rows, sites);)*
            #(let #cv: [&mut [T]; N] = ::frechet::kernel::take_rows(&mut cache_rows, sites);)*
            for i in 0..sites {
                #(#stmts)*
                #(#cs[i] = #scalars;)*
                #(for c in 0..N { #cv[c][i] = #vectors[c]; })*
            }
            ::core::option::Option::Some(())
        }
    })
}

/// The arms of `term_flux_block`: a loop over the sites whose body is `term_flux`'s
/// straight-line code on coordinate-major rows of body slot values, with the rest cache read
/// from its rows; the fluxes of a site are added in a local vector per slot, as `term_flux`
/// adds them into a `Flux`, and stored back component by component. Nothing in the site loop
/// carries from one site to the next, so after monomorphisation it is straight-line code that
/// the optimiser can vectorise across sites.
///
/// The linearised kernel (`term_flux_linear_block`) is the same loop over the linearised
/// flux plan, with the direction slots read from rows of their own (`dirs`, read `k` as
/// `d{k}`), written or added as `W` says and never paired; its density row takes the first
/// variation `⟨flux, δJ⟩` where `D` asks for it.
fn block_match(c: &Compiled, coeffs: &[(Ident, CoefKind)], kernel: BlockKernel) -> TokenStream {
    let linear = kernel == BlockKernel::Linear;
    block_arms(c, |i, ct, cache| {
        let t: &Term = &ct.term;
        let (value_node, plan) = if linear {
            (ct.variation, &ct.linear)
        } else {
            (ct.density, &ct.plan)
        };
        let reads = t.reads(Body::R);
        let nr = reads.len();
        let (r, f, sc, r_at) = (rows("r", nr), rows("f", nr), rows("sc", nr), literals(nr));
        let (cs, cs_at) = (
            rows("cs", cache.scalars.len()),
            literals(cache.scalars.len()),
        );
        let (cv, cv_at) = (
            rows("cv", cache.vectors.len()),
            literals(cache.vectors.len()),
        );
        let first_vector = Literal::usize_unsuffixed(cache.scalars.len());
        // The slots the plan adds into, in order, each once.
        let mut written: Vec<usize> = Vec::new();
        for a in plan {
            if let Accum::Slot { slot, .. } = a {
                if let Some(k) = reads.iter().position(|x| x == slot) {
                    if !written.contains(&k) {
                        written.push(k);
                    }
                }
            }
        }
        let (a, fw) = (
            written
                .iter()
                .map(|&k| block_row("a", k))
                .collect::<Vec<_>>(),
            written
                .iter()
                .map(|&k| block_row("f", k))
                .collect::<Vec<_>>(),
        );
        // Read slots that get no flux (it simplified to zero) are still written when `FRESH`.
        let unwritten: Vec<Ident> = (0..nr)
            .filter(|k| !written.contains(k))
            .map(|k| block_row("f", k))
            .collect();
        let mut g = Gen::new_block(&ct.dag, coeffs, t, Some(cache));
        let value = g.value(value_node);
        if linear {
            g.push(quote!(#(
                let mut #a: [T; N] = if W::FRESH {
                    [-T::ZERO; N]
                } else {
                    ::core::array::from_fn(|c| flux[#fw[c] + i])
                };
            )*));
        } else {
            g.push(quote!(#(
                // `-0 + x` is `x` for every `x`, so a fresh sum starts from its first term
                // with no addition; from `+0` it would add, to turn a `-0` term into `+0`.
                // Paired rows hold sums of both reads, so the site's own fluxes are summed
                // first.
                let mut #a: [T; N] = if W::FRESH || F::PAIRED {
                    [-T::ZERO; N]
                } else {
                    ::core::array::from_fn(|c| flux[#fw[c] + i])
                };
            )*));
        }
        g.accumulate(plan);
        let plain = quote! {
            #(for c in 0..N { flux[#fw[c] + i] = #a[c]; })*
            #(if W::FRESH { for c in 0..N { flux[#unwritten[c] + i] = T::ZERO; } })*
        };
        let store = if linear {
            plain
        } else if nr == 2 {
            // Both reads' fluxes, a read without any being zero.
            let site_flux = |k: usize| match written.iter().position(|&w| w == k) {
                Some(_) => {
                    let a = block_row("a", k);
                    quote!(#a)
                }
                None => quote!([T::ZERO; N]),
            };
            let (u, v) = (site_flux(0), site_flux(1));
            let (f0, f1) = (block_row("f", 0), block_row("f", 1));
            quote! {
                if F::PAIRED {
                    let (u, v): ([T; N], [T; N]) = (#u, #v);
                    for c in 0..N {
                        let (sum, difference) = (u[c] + v[c], u[c] - v[c]);
                        if W::FRESH {
                            flux[#f0[c] + i] = sum;
                            flux[#f1[c] + i] = difference;
                        } else {
                            flux[#f0[c] + i] += sum;
                            flux[#f1[c] + i] += difference;
                        }
                    }
                } else {
                    #plain
                }
            }
        } else {
            plain
        };
        g.push(store);
        let stmts = g.finish();
        let nrl = Literal::usize_unsuffixed(nr);
        let check_reads = row_count_of(i, "reads", quote!(#nrl * N));
        let check_flux = row_count(i, "flux_at", quote!(#nrl * N));
        let check_scale = quote! {
            if flux_scale.len() != #nrl {
                ::frechet::kernel::wrong_scale_count(#i, #nrl, flux_scale.len());
            }
        };
        let check_cache = row_count(i, "cache", cache_rows(cache));
        let directions = if linear {
            let d = rows("d", nr);
            let check_dirs = row_count_of(i, "dirs", quote!(#nrl * N));
            quote! {
                #check_dirs
                #(let #d = ::frechet::SlotSource::<'a, T, N>::rows(dirs, #r_at, sites);)*
            }
        } else {
            quote!()
        };
        // Each kernel writes its site values (the force's densities, the linearised one's
        // first variations) where its caller asks (`D`: otherwise their arithmetic and
        // stores are compiled out).
        let (check_densities, densities_row, store_density) = (
            quote!(D::WRITTEN && densities.len() < sites),
            quote!(if D::WRITTEN {
                &mut densities[..sites]
            } else {
                &mut []
            }),
            quote!(if D::WRITTEN { densities[i] = #value; }),
        );
        // Only a term of two reads stores them paired.
        let check_paired = if nr == 2 || linear {
            quote!()
        } else {
            quote! {
                if F::PAIRED {
                    ::frechet::kernel::unpaired_term(#i, #nrl);
                }
            }
        };
        // A source that cannot stand for the term's reads gets no code for the term: each
        // potential's kernels are compiled for every source, and most sources never see most
        // terms (the runtime gives a source only to terms it can stand for).
        let check_orders = quote! {
            if !const {
                <S as ::frechet::SlotSource<'a, T, N>>::ORDERS
                    .contains(::frechet::SlotOrders::of_reads(Self::TERMS[#i].reads))
            } {
                return ::core::option::Option::None;
            }
        };
        quote! {
            #check_orders
            #check_paired
            #check_reads
            #check_flux
            #check_scale
            #check_cache
            #(let #sc: T = flux_scale[#r_at];)*
            #(let #r = ::frechet::SlotSource::<'a, T, N>::rows(reads, #r_at, sites);)*
            #directions
            #(let #cs: &[T] = &cache[#cs_at][..sites];)*
            #(let #cv: [&[T]; N] = ::frechet::kernel::rows(cache, #first_vector + #cv_at * N, sites);)*
            #(let #f: [usize; N] = ::frechet::kernel::flux_starts(flux.len(), flux_at, #r_at, sites);)*
            // Each site's density goes to its place in a row and the caller sums the row as it
            // needs: a running sum here would keep the loop from being vectorised.
            if #check_densities {
                ::frechet::kernel::short_density_row(#i, sites, densities.len());
            }
            let densities: &mut [T] = #densities_row;
            for i in 0..sites {
                #(#stmts)*
                #store_density
            }
            ::core::option::Option::Some(())
        }
    })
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
    let infos = c.terms.iter().map(|ct| term_info(p, ct));
    let name_str = name.to_string();
    let density = kernel_match(c, &coeffs, Pointwise::Density);
    let flux = kernel_match(c, &coeffs, Pointwise::Flux);
    let linear = kernel_match(c, &coeffs, Pointwise::Linear);
    let hessian_method = |name: &str, body: TokenStream| {
        let name = format_ident!("{}", name);
        quote! {
            #[inline]
            fn #name(
                &self,
                term: usize,
                index: &[usize],
                jet: &::frechet::Jet<T, M, N>,
                rest: &::frechet::Jet<T, M, N>,
                block: &mut [T],
            ) -> ::core::option::Option<()> {
                #body
            }
        }
    };
    let projected = hessian_method("term_hessian_projected", projection_match(c, &coeffs, true));
    let exact_hessian = hessian_method("term_hessian", projection_match(c, &coeffs, false));
    let (lin, lin_latex) = (&c.linearised, &c.linearised_latex);
    let rest_block = rest_match(c, &coeffs);
    // Both block kernels take their inputs from one `BlockCall`, named alike.
    let unpack_call = quote! {
        let ::frechet::block::BlockCall {
            term,
            index,
            reads,
            cache,
            flux,
            flux_at,
            flux_scale,
            densities,
            sites,
        } = call;
    };
    let block = block_match(c, &coeffs, BlockKernel::Flux);
    let linear_block = block_match(c, &coeffs, BlockKernel::Linear);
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
            /// The linearised Euler–Lagrange operator (the Jacobi operator `δ²E`): the
            /// derivative of `δE/δr` along a direction `δr`.
            pub const LINEARISED_EULER_LAGRANGE: &'static str = #lin;
            /// The linearised Euler–Lagrange operator as LaTeX.
            pub const LINEARISED_EULER_LAGRANGE_LATEX: &'static str = #lin_latex;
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
            fn term_flux_linear(
                &self,
                term: usize,
                index: &[usize],
                jet: &::frechet::Jet<T, M, N>,
                rest: &::frechet::Jet<T, M, N>,
                dir: &::frechet::Jet<T, M, N>,
                flux: &mut ::frechet::Flux<T, M, N>,
            ) -> T {
                #linear
            }

            #exact_hessian

            #projected

            #[inline]
            fn __kernels(self) -> ::frechet::block::Kernels<T, M, N>
            where
                Self: ::core::marker::Sized + 'static,
            {
                ::frechet::block::Kernels::blocked(self)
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

        #allows
        impl<T: ::frechet::Real, const M: usize, const N: usize> ::frechet::block::BlockKernels<T, M, N>
            for #name<T, M>
        {
            #[inline]
            fn term_rest_block(
                &self,
                term: usize,
                index: &[usize],
                rest: &[&[T]],
                cache: &mut [&mut [T]],
                sites: usize,
            ) -> ::core::option::Option<()> {
                #rest_block
            }

            // Always inlined, so that the runtime's copies compiled for wider vectors
            // (`#[target_feature]`) hold the whole kernel and vectorise it with them.
            #[inline(always)]
            fn term_flux_block<
                'a,
                S: ::frechet::SlotSource<'a, T, N>,
                W: ::frechet::block::FluxWrite,
                F: ::frechet::block::FacePairing,
                D: ::frechet::block::SiteDensities,
            >(
                &self,
                call: ::frechet::block::BlockCall<'_, T, S>,
            ) -> ::core::option::Option<()> {
                #unpack_call
                #block
            }

            #[inline(always)]
            fn term_flux_linear_block<
                'a,
                S: ::frechet::SlotSource<'a, T, N>,
                W: ::frechet::block::FluxWrite,
                D: ::frechet::block::SiteDensities,
            >(
                &self,
                call: ::frechet::block::BlockCall<'_, T, S>,
                dirs: &S,
            ) -> ::core::option::Option<()> {
                #unpack_call
                #linear_block
            }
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
        let flux =
            &out[out.find("fn term_flux").unwrap()..out.find("fn term_flux_linear").unwrap()];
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

    /// A block kernel multiplies a flux's scale by the factors that are the same at every
    /// site (constants, coefficients) before the factor that is not, so that the optimiser
    /// can hoist that product out of the site loop; the per-site kernel groups them alike.
    #[test]
    fn site_invariant_factors_join_the_flux_scale() {
        let out =
            expand("struct S { c: per_axis } density = sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2;");
        let compact: String = out.split_whitespace().collect();
        let block = &compact[compact.find("fnterm_flux_block<").unwrap()..];
        assert!(
            block.contains("axpy_unit(&muta0,(((sc0*T::TWO)*x0)*x"),
            "{block}"
        );
        let site = &compact[compact.find("fnterm_flux(").unwrap()..];
        assert!(site.contains("((T::TWO*x0)*x"), "{site}");
    }

    /// Each term is a match arm with its outer indices bound from `index`.
    #[test]
    fn terms_are_match_arms() {
        let out = expand(
            "struct P { c: per_pair, b: scalar } density = sum(j, k != j) c[j][k] * <d(r, j, j), d(r, k)>^2 - b * |r|^2;",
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

    /// The flux block reads the rest shape only through the cache, which the rest block
    /// writes: scalars one row each, then vectors `N` rows each.
    #[test]
    fn block_kernels_pass_the_rest_through_the_cache() {
        let out = expand(
            "struct P { c: per_pair } density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2 + <r, d(s, 0)>;",
        );
        let rest =
            &out[out.find("fn term_rest_block").unwrap()..out.find("fn term_flux_block").unwrap()];
        let flux = &out[out.find("fn term_flux_block").unwrap()..];
        assert!(!flux.contains("rest"), "{flux}");
        assert!(
            flux.contains("let cs0: &[T] = &cache[0][..sites];"),
            "{flux}"
        );
        assert!(
            flux.contains("::frechet::kernel::rows(cache, 0 + 0 * N, sites)"),
            "{flux}"
        );
        assert!(rest.contains("cs0[i] = "), "{rest}");
        assert!(rest.contains("cv0[c][i] = "), "{rest}");
        assert!(out.contains("cache_scalars: 1u8"), "{out}");
        assert!(out.contains("cache_vectors: 1u8"), "{out}");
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

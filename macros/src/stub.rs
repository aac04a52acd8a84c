//! Stand-in items for declarations that failed to check.
//!
//! Without them every later use of the declared struct in the user's crate (`Bending::new`,
//! `impl Potential`, a model builder taking it) adds an error of its own, burying the real
//! diagnostics. The stubs carry only the shape of the declaration and never run: the crate
//! does not compile anyway. They come from a lenient scan of the raw tokens, so a declaration
//! the parser gave up on still gets its struct as far as the header can be read.

use proc_macro2::{Delimiter, Ident, TokenStream, TokenTree};
use quote::quote;

use crate::typed::CoefKind;

/// The header of one declaration, as far as it could be read.
struct Header {
    vis: TokenStream,
    name: Ident,
    /// Coefficient names with their kind, `None` where the kind is not a known one.
    coeffs: Vec<(Ident, Option<CoefKind>)>,
}

/// Stubs for every declaration header found in `input`, each name once.
pub fn stubs(input: TokenStream) -> TokenStream {
    let mut names: Vec<String> = Vec::new();
    let mut out = TokenStream::new();
    for h in headers(input) {
        let name = h.name.to_string();
        if names.contains(&name) {
            continue;
        }
        names.push(name);
        out.extend(stub(&h));
    }
    out
}

fn headers(input: TokenStream) -> Vec<Header> {
    let tokens: Vec<TokenTree> = input.into_iter().collect();
    let mut out = Vec::new();
    for (i, tt) in tokens.iter().enumerate() {
        let TokenTree::Ident(kw) = tt else { continue };
        if kw != "struct" {
            continue;
        }
        let Some(TokenTree::Ident(name)) = tokens.get(i + 1) else {
            continue;
        };
        if !is_ident(name) || crate::check::bad_potential_name(&name.to_string()).is_some() {
            continue;
        }
        let coeffs = match tokens.get(i + 2) {
            Some(TokenTree::Group(g)) if g.delimiter() == Delimiter::Brace => {
                coefficients(g.stream())
            }
            _ => Vec::new(),
        };
        out.push(Header {
            vis: visibility(&tokens[..i]),
            name: name.clone(),
            coeffs,
        });
    }
    out
}

/// Whether `i` can name an item or field (a keyword cannot).
fn is_ident(i: &Ident) -> bool {
    syn::parse2::<Ident>(quote!(#i)).is_ok()
}

/// `pub` or `pub(...)` right before `struct`; private otherwise.
fn visibility(before: &[TokenTree]) -> TokenStream {
    match before {
        [.., TokenTree::Ident(p), TokenTree::Group(g)]
            if p == "pub" && g.delimiter() == Delimiter::Parenthesis =>
        {
            quote!(#p #g)
        }
        [.., TokenTree::Ident(p)] if p == "pub" => quote!(#p),
        _ => TokenStream::new(),
    }
}

/// Every `name: kind` between commas of the braces, attributes skipped, each name once.
fn coefficients(body: TokenStream) -> Vec<(Ident, Option<CoefKind>)> {
    let tokens: Vec<TokenTree> = body.into_iter().collect();
    let mut out: Vec<(Ident, Option<CoefKind>)> = Vec::new();
    for chunk in tokens.split(|t| matches!(t, TokenTree::Punct(p) if p.as_char() == ',')) {
        let mut rest = chunk;
        while let [TokenTree::Punct(p), TokenTree::Group(_), tail @ ..] = rest {
            if p.as_char() != '#' {
                break;
            }
            rest = tail;
        }
        let [TokenTree::Ident(name), TokenTree::Punct(colon), tail @ ..] = rest else {
            continue;
        };
        let [TokenTree::Ident(kind)] = tail else {
            continue;
        };
        if colon.as_char() != ':'
            || !is_ident(name)
            || crate::check::is_generic_parameter(&name.to_string())
            || out.iter().any(|(n, _)| n == name)
        {
            continue;
        }
        out.push((name.clone(), CoefKind::from_name(&kind.to_string())));
    }
    out
}

fn stub(h: &Header) -> TokenStream {
    let (vis, name) = (&h.vis, &h.name);
    let name_str = name.to_string();
    // A kind that is not known gets the scalar type: any guess is as good, and the field
    // still exists for code that names it.
    let ty = |kind: Option<CoefKind>| match kind {
        Some(CoefKind::PerAxis) => quote!([T; M]),
        Some(CoefKind::PerPair) => quote!([[T; M]; M]),
        Some(CoefKind::Field) => quote!(::frechet::Field<T, M>),
        Some(CoefKind::Scalar) | None => quote!(T),
    };
    let fields = h.coeffs.iter().map(|(n, k)| {
        let t = ty(*k);
        quote!(pub #n: #t,)
    });
    let params = h.coeffs.iter().map(|(n, k)| {
        let t = ty(*k);
        quote!(#n: #t)
    });
    let inits = h.coeffs.iter().map(|(n, _)| n);
    let (marker_field, marker_init) = if h.coeffs.is_empty() {
        (
            quote!(_marker: ::core::marker::PhantomData<T>,),
            quote!(_marker: ::core::marker::PhantomData,),
        )
    } else {
        (quote!(), quote!())
    };
    let allows = quote! {
        #[allow(dead_code, unused_variables, non_snake_case, non_camel_case_types, clippy::all)]
    };
    quote! {
        /// Stand-in for a potential whose declaration has errors.
        // The derives of the real struct, so that code relying on them adds no errors.
        #[derive(Clone, Debug)]
        #allows
        #vis struct #name<T, const M: usize> {
            #(#fields)*
            #marker_field
        }

        #allows
        impl<T, const M: usize> #name<T, M> {
            pub const DENSITY: &'static str = "";
            pub const EULER_LAGRANGE: &'static str = "";
            pub const EULER_LAGRANGE_LATEX: &'static str = "";
            pub const TERMS: &'static [::frechet::TermInfo] = &[];

            #[allow(clippy::too_many_arguments)]
            pub fn new(#(#params),*) -> Self {
                Self { #(#inits,)* #marker_init }
            }
        }

        #allows
        impl<T: ::frechet::Real, const M: usize, const N: usize> ::frechet::Potential<T, M, N>
            for #name<T, M>
        {
            fn name(&self) -> &'static str {
                #name_str
            }
            fn terms(&self) -> &'static [::frechet::TermInfo] {
                &[]
            }
            fn term_density(
                &self,
                term: usize,
                index: &[usize],
                jet: &::frechet::Jet<T, M, N>,
                rest: &::frechet::Jet<T, M, N>,
            ) -> T {
                T::ZERO
            }
            fn term_flux(
                &self,
                term: usize,
                index: &[usize],
                jet: &::frechet::Jet<T, M, N>,
                rest: &::frechet::Jet<T, M, N>,
                flux: &mut ::frechet::Flux<T, M, N>,
            ) -> T {
                T::ZERO
            }
            fn euler_lagrange(&self) -> &'static str {
                ""
            }
            fn euler_lagrange_latex(&self) -> &'static str {
                ""
            }
            fn check_coefficients(&self) -> ::core::result::Result<(), ::frechet::CoefficientError> {
                ::core::result::Result::Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::stubs;

    fn stub_of(src: &str) -> String {
        let out = stubs(src.parse().unwrap());
        let file: syn::File = syn::parse2(out).expect("stubs parse as a file");
        prettyplease::unparse(&file)
    }

    #[test]
    fn stubs_keep_the_declared_shape() {
        let out = stub_of(
            "/// Docs.\npub(crate) struct P { /// Stiffness.\n c: per_axis, w: field, c: scalar, b: nonsense } density = |r;",
        );
        assert!(
            out.contains("pub(crate) struct P<T, const M: usize>"),
            "{out}"
        );
        assert!(out.contains("pub c: [T; M],"), "{out}");
        assert!(out.contains("pub w: ::frechet::Field<T, M>,"), "{out}");
        assert!(
            out.contains("pub b: T,"),
            "unknown kinds become scalars: {out}"
        );
        assert_eq!(out.matches("pub c:").count(), 1, "each name once: {out}");
        assert!(out.contains("pub fn new(c: [T; M], w: ::frechet::Field<T, M>, b: T)"));
        assert!(out.contains("::frechet::Potential<T, M, N>") && out.contains("for P<T, M>"));
        assert!(!out.contains("unimplemented") && !out.contains("panic"));
    }

    #[test]
    fn partial_headers() {
        // No braces: the struct still exists, with a marker for `T`.
        let out = stub_of("struct P density = |r|;");
        assert!(out.contains("struct P<T, const M: usize>"), "{out}");
        assert!(out.contains("_marker"), "{out}");
        // A half-written coefficient list keeps what it can read.
        let out = stub_of("pub struct Q { a: scalar, b:, : c, d } density");
        assert!(out.contains("pub struct Q"), "{out}");
        assert!(out.contains("pub a: T,") && !out.contains("pub b") && !out.contains("pub d"));
        // Duplicate declarations yield one stub; no name, no stub.
        let out = stub_of("struct R {} density = 1; struct R {} density = 2; struct {}");
        assert_eq!(out.matches("struct R").count(), 1, "{out}");
        assert!(stubs("density = |r|;".parse().unwrap()).is_empty());
    }
}

//! Tokens to [`ast`](crate::ast): the grammar of docs/density-language.md.
//!
//! ```text
//! input   := decl+
//! decl    := attr* vis 'struct' Ident '{' (attr* Ident ':' Ident),* '}' 'density' '=' expr? ';'
//! expr    := product (('+' | '-') product)*
//! product := unary (('*' | '/') unary)*
//! unary   := '-' unary | 'sum' '(' binder,+ ')' product | power
//! power   := postfix ('^' exponent)?          exponent := '-' exponent | power
//! postfix := primary ('[' axis ']')*
//! primary := number | Ident | Ident '(' args ')' | '(' expr ')' | '|' expr '|' | '<' expr ',' expr '>'
//! ```

use proc_macro2::TokenStream;
use syn::parse::{ParseStream, Parser};
use syn::{token, Token};

use crate::ast::{AxisArg, BinOp, Binder, CoefDecl, Decl, Expr, ExprKind, Input, Rel, Sp};

pub fn parse(tokens: TokenStream) -> syn::Result<Input> {
    input.parse2(tokens)
}

fn input(s: ParseStream) -> syn::Result<Input> {
    if s.is_empty() {
        return Err(syn::Error::new(
            proc_macro2::Span::call_site(),
            "expected a potential declaration: `struct Name { coefficient: kind } density = ...;`",
        ));
    }
    let mut decls = Vec::new();
    while !s.is_empty() {
        decls.push(decl(s)?);
    }
    Ok(Input { decls })
}

fn decl(s: ParseStream) -> syn::Result<Decl> {
    let attrs = syn::Attribute::parse_outer(s)?;
    let vis: syn::Visibility = s.parse()?;
    if !s.peek(Token![struct]) {
        return Err(s.error("expected `struct`"));
    }
    s.parse::<Token![struct]>()?;
    let name: syn::Ident = s.parse()?;
    if !s.peek(token::Brace) {
        return Err(s.error("expected `{` and the coefficients, e.g. `{ c: per_axis }`"));
    }
    let body;
    syn::braced!(body in s);
    let mut coeffs = Vec::new();
    while !body.is_empty() {
        let attrs = syn::Attribute::parse_outer(&body)?;
        let name: syn::Ident = body.parse()?;
        body.parse::<Token![:]>()?;
        let kind: syn::Ident = body.parse()?;
        coeffs.push(CoefDecl { attrs, name, kind });
        if body.is_empty() {
            break;
        }
        body.parse::<Token![,]>()?;
    }
    match s.parse::<syn::Ident>() {
        Ok(kw) if kw == "density" => {}
        Ok(other) => return Err(syn::Error::new(other.span(), "expected `density`")),
        Err(_) => return Err(s.error("expected `density = ...;`")),
    };
    let eq = s.parse::<Token![=]>()?;
    let density_at = if s.is_empty() { eq.span } else { s.span() };
    let density = if s.is_empty() || s.peek(Token![;]) {
        None
    } else {
        Some(expr(s)?)
    };
    if !s.peek(Token![;]) {
        return Err(s.error("expected `;` or an operator"));
    }
    s.parse::<Token![;]>()?;
    Ok(Decl {
        attrs,
        vis,
        name,
        coeffs,
        density_at,
        density,
    })
}

fn binary(op: BinOp, lhs: Expr, rhs: Expr) -> Expr {
    let sp = lhs.sp.to(rhs.sp);
    Expr {
        kind: ExprKind::Binary(op, Box::new(lhs), Box::new(rhs)),
        sp,
    }
}

pub(crate) fn expr(s: ParseStream) -> syn::Result<Expr> {
    let mut lhs = product(s)?;
    loop {
        let op = if s.peek(Token![+]) {
            s.parse::<Token![+]>()?;
            BinOp::Add
        } else if s.peek(Token![-]) && !s.peek(Token![->]) {
            s.parse::<Token![-]>()?;
            BinOp::Sub
        } else {
            return Ok(lhs);
        };
        let rhs = product(s)?;
        lhs = binary(op, lhs, rhs);
    }
}

fn product(s: ParseStream) -> syn::Result<Expr> {
    let mut lhs = unary(s)?;
    loop {
        let op = if s.peek(Token![*]) {
            s.parse::<Token![*]>()?;
            BinOp::Mul
        } else if s.peek(Token![/]) {
            s.parse::<Token![/]>()?;
            BinOp::Div
        } else {
            return Ok(lhs);
        };
        let rhs = unary(s)?;
        lhs = binary(op, lhs, rhs);
    }
}

fn negation(s: ParseStream, operand: fn(ParseStream) -> syn::Result<Expr>) -> syn::Result<Expr> {
    let minus = s.parse::<Token![-]>()?;
    let e = operand(s)?;
    let sp = Sp::single(minus.span).to(e.sp);
    Ok(Expr {
        kind: ExprKind::Neg(Box::new(e)),
        sp,
    })
}

fn unary(s: ParseStream) -> syn::Result<Expr> {
    if s.peek(Token![-]) {
        return negation(s, unary);
    }
    if s.peek(syn::Ident) && s.peek2(token::Paren) {
        let fork = s.fork();
        let name: syn::Ident = fork.parse()?;
        if name == "sum" {
            return sum(s);
        }
    }
    power(s)
}

fn sum(s: ParseStream) -> syn::Result<Expr> {
    let kw: syn::Ident = s.parse()?;
    let content;
    syn::parenthesized!(content in s);
    let mut binders = Vec::new();
    if content.is_empty() {
        return Err(content.error("expected a sum index, e.g. `sum(j)`"));
    }
    while !content.is_empty() {
        let name: syn::Ident = content
            .parse()
            .map_err(|_| content.error("expected a sum index name"))?;
        let constraint = if content.is_empty() || content.peek(Token![,]) {
            None
        } else {
            let rel = relation(&content)?;
            let other: syn::Ident = content
                .parse()
                .map_err(|_| content.error("expected the index this one is compared with"))?;
            Some((rel, other))
        };
        binders.push(Binder { name, constraint });
        if content.is_empty() {
            break;
        }
        content.parse::<Token![,]>()?;
    }
    let body = product(s)?;
    let sp = Sp::single(kw.span()).to(body.sp);
    Ok(Expr {
        kind: ExprKind::Sum(binders, Box::new(body)),
        sp,
    })
}

fn relation(s: ParseStream) -> syn::Result<Rel> {
    let rel = if s.peek(Token![!=]) {
        s.parse::<Token![!=]>()?;
        Rel::Ne
    } else if s.peek(Token![<=]) {
        s.parse::<Token![<=]>()?;
        Rel::Le
    } else if s.peek(Token![>=]) {
        s.parse::<Token![>=]>()?;
        Rel::Ge
    } else if s.peek(Token![<]) {
        s.parse::<Token![<]>()?;
        Rel::Lt
    } else if s.peek(Token![>]) {
        s.parse::<Token![>]>()?;
        Rel::Gt
    } else {
        return Err(s.error("expected `,`, `)` or a relation `!=`, `<`, `<=`, `>`, `>=`"));
    };
    Ok(rel)
}

fn power(s: ParseStream) -> syn::Result<Expr> {
    let base = postfix(s)?;
    if s.peek(Token![^]) {
        s.parse::<Token![^]>()?;
        let exponent = exponent(s)?;
        return Ok(binary(BinOp::Pow, base, exponent));
    }
    Ok(base)
}

fn exponent(s: ParseStream) -> syn::Result<Expr> {
    if s.peek(Token![-]) {
        return negation(s, exponent);
    }
    power(s)
}

fn postfix(s: ParseStream) -> syn::Result<Expr> {
    let mut e = primary(s)?;
    while s.peek(token::Bracket) {
        let content;
        let bracket = syn::bracketed!(content in s);
        let index = axis(&content)?;
        if !content.is_empty() {
            return Err(content.error("expected `]`: an index is one sum index or integer literal"));
        }
        let sp = e.sp.to(Sp::single(bracket.span.close()));
        e = Expr {
            kind: ExprKind::Index(Box::new(e), index),
            sp,
        };
    }
    Ok(e)
}

fn axis(s: ParseStream) -> syn::Result<AxisArg> {
    if s.peek(syn::Ident) {
        return Ok(AxisArg::Name(s.parse()?));
    }
    if s.peek(syn::LitInt) {
        let lit: syn::LitInt = s.parse()?;
        if !lit.suffix().is_empty() {
            return Err(syn::Error::new(
                lit.span(),
                "an axis or component takes no suffix",
            ));
        }
        let value = lit
            .base10_parse::<u8>()
            .map_err(|_| syn::Error::new(lit.span(), "an axis or component must be below 256"))?;
        return Ok(AxisArg::Lit {
            value,
            span: lit.span(),
        });
    }
    Err(s.error("expected a sum index or an integer literal"))
}

fn primary(s: ParseStream) -> syn::Result<Expr> {
    if s.peek(syn::Lit) {
        return number(s);
    }
    if s.peek(token::Paren) {
        let content;
        let paren = syn::parenthesized!(content in s);
        if content.is_empty() {
            return Err(syn::Error::new(paren.span.join(), "expected an expression"));
        }
        let e = expr(&content)?;
        if !content.is_empty() {
            return Err(content.error("expected `)` or an operator"));
        }
        return Ok(Expr {
            kind: ExprKind::Paren(Box::new(e)),
            sp: Sp {
                lo: paren.span.open(),
                hi: paren.span.close(),
            },
        });
    }
    if s.peek(Token![|]) {
        let open = s.parse::<Token![|]>()?;
        let e = expr(s)?;
        if !s.peek(Token![|]) {
            return Err(s.error("expected `|` to close the norm"));
        }
        let close = s.parse::<Token![|]>()?;
        return Ok(Expr {
            kind: ExprKind::Norm(Box::new(e)),
            sp: Sp {
                lo: open.span,
                hi: close.span,
            },
        });
    }
    if s.peek(Token![<]) {
        let open = s.parse::<Token![<]>()?;
        let a = expr(s)?;
        if !s.peek(Token![,]) {
            return Err(s.error("expected `,` in the inner product `<a, b>`"));
        }
        s.parse::<Token![,]>()?;
        let b = expr(s)?;
        if !s.peek(Token![>]) {
            return Err(s.error("expected `>` to close the inner product `<a, b>`"));
        }
        let close = s.parse::<Token![>]>()?;
        return Ok(Expr {
            kind: ExprKind::Inner(Box::new(a), Box::new(b)),
            sp: Sp {
                lo: open.span,
                hi: close.span,
            },
        });
    }
    if s.peek(syn::Ident) {
        let name: syn::Ident = s.parse()?;
        if !s.peek(token::Paren) {
            return Ok(Expr {
                sp: Sp::single(name.span()),
                kind: ExprKind::Name(name),
            });
        }
        let content;
        let paren = syn::parenthesized!(content in s);
        let sp = Sp {
            lo: name.span(),
            hi: paren.span.close(),
        };
        if name == "d" {
            if content.is_empty() {
                return Err(syn::Error::new(
                    paren.span.join(),
                    "expected `r` or `s` and axes, e.g. `d(r, j)`",
                ));
            }
            let of = expr(&content)?;
            let mut axes = Vec::new();
            while !content.is_empty() {
                if !content.peek(Token![,]) {
                    return Err(content.error(
                        "expected `,` or `)`: an axis is a sum index or an integer literal",
                    ));
                }
                content.parse::<Token![,]>()?;
                if content.is_empty() {
                    break;
                }
                axes.push(axis(&content)?);
            }
            return Ok(Expr {
                kind: ExprKind::D(Box::new(of), axes),
                sp,
            });
        }
        let mut args = Vec::new();
        while !content.is_empty() {
            args.push(expr(&content)?);
            if content.is_empty() {
                break;
            }
            if !content.peek(Token![,]) {
                return Err(content.error("expected `,`, `)` or an operator"));
            }
            content.parse::<Token![,]>()?;
        }
        return Ok(Expr {
            kind: ExprKind::Call(name, args),
            sp,
        });
    }
    Err(s.error("expected an expression"))
}

fn number(s: ParseStream) -> syn::Result<Expr> {
    let lit: syn::Lit = s.parse()?;
    let span = lit.span();
    let (value, text) = match &lit {
        syn::Lit::Int(i) if i.suffix().is_empty() => {
            (i.base10_parse::<f64>()?, i.base10_digits().to_string())
        }
        syn::Lit::Float(f) if f.suffix().is_empty() => {
            (f.base10_parse::<f64>()?, f.base10_digits().to_string())
        }
        syn::Lit::Int(_) | syn::Lit::Float(_) => {
            return Err(syn::Error::new(
                span,
                "numeric literals take no suffix: the scalar type is the potential's `T`",
            ))
        }
        _ => return Err(syn::Error::new(span, "expected a number")),
    };
    if !value.is_finite() {
        return Err(syn::Error::new(span, "numeric literal out of range"));
    }
    Ok(Expr {
        kind: ExprKind::Num(value, text),
        sp: Sp::single(span),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shape of an expression as an s-expression.
    fn shape(e: &Expr) -> String {
        match &e.kind {
            ExprKind::Num(_, text) => text.clone(),
            ExprKind::Name(i) => i.to_string(),
            ExprKind::Index(b, a) => format!("(idx {} {a})", shape(b)),
            ExprKind::Call(f, args) => {
                let args: Vec<String> = args.iter().map(shape).collect();
                format!("({f} {})", args.join(" "))
            }
            ExprKind::D(of, axes) => {
                let axes: Vec<String> = axes.iter().map(|a| a.to_string()).collect();
                format!("(d {} {})", shape(of), axes.join(" "))
            }
            ExprKind::Norm(x) => format!("(norm {})", shape(x)),
            ExprKind::Inner(a, b) => format!("(dot {} {})", shape(a), shape(b)),
            ExprKind::Neg(x) => format!("(neg {})", shape(x)),
            ExprKind::Binary(op, a, b) => {
                let op = match op {
                    BinOp::Add => "+",
                    BinOp::Sub => "-",
                    BinOp::Mul => "*",
                    BinOp::Div => "/",
                    BinOp::Pow => "^",
                };
                format!("({op} {} {})", shape(a), shape(b))
            }
            ExprKind::Sum(binders, body) => {
                let b: Vec<String> = binders
                    .iter()
                    .map(|b| match &b.constraint {
                        None => b.name.to_string(),
                        Some((rel, o)) => format!("{}{}{o}", b.name, rel.symbol()),
                    })
                    .collect();
                format!("(sum [{}] {})", b.join(" "), shape(body))
            }
            ExprKind::Paren(x) => shape(x),
        }
    }

    fn density(src: &str) -> Expr {
        let input = parse(format!("struct P {{}} density = {src};").parse().unwrap())
            .unwrap_or_else(|e| panic!("{src}: {e}"));
        input.decls.into_iter().next().unwrap().density.unwrap()
    }

    fn parse_error(src: &str) -> String {
        match parse(src.parse().unwrap()) {
            Ok(_) => panic!("{src} parsed"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn precedence_and_associativity() {
        let cases = [
            ("a + b * c^2", "(+ a (* b (^ c 2)))"),
            ("a - b - c", "(- (- a b) c)"),
            ("a / b * c", "(* (/ a b) c)"),
            ("-a^2", "(neg (^ a 2))"),
            ("a^-b^c", "(^ a (neg (^ b c)))"),
            ("a^b^c", "(^ a (^ b c))"),
            ("sum(j) a * b + c", "(+ (sum [j] (* a b)) c)"),
            ("a * sum(j) b * c", "(* a (sum [j] (* b c)))"),
            ("sum(j, k != j) x", "(sum [j k!=j] x)"),
            ("sum(j) sum(k <= j) x", "(sum [j] (sum [k<=j] x))"),
            ("|a - |b||", "(norm (- a (norm b)))"),
            ("<a, |b|>^2", "(^ (dot a (norm b)) 2)"),
            ("d(r, j, 0)", "(d r j 0)"),
            ("c[j][k] * r[2]", "(* (idx (idx c j) k) (idx r 2))"),
            (
                "atan2(y, x) + sqrt(1e-3) * 2.5",
                "(+ (atan2 y x) (* (sqrt 1e-3) 2.5))",
            ),
        ];
        for (src, want) in cases {
            assert_eq!(shape(&density(src)), want, "{src}");
        }
    }

    #[test]
    fn declarations() {
        let src = "/// Docs.\npub struct Bending { /// Stiffness.\n c: per_axis, } density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2; struct Other { a: scalar, b: field } density = a * |r|;";
        let input = parse(src.parse().unwrap()).unwrap();
        assert_eq!(input.decls.len(), 2);
        let d = &input.decls[0];
        assert_eq!(d.name, "Bending");
        assert_eq!(d.attrs.len(), 1);
        assert!(matches!(d.vis, syn::Visibility::Public(_)));
        assert_eq!(d.coeffs.len(), 1);
        assert_eq!(d.coeffs[0].name, "c");
        assert_eq!(d.coeffs[0].kind, "per_axis");
        assert_eq!(d.coeffs[0].attrs.len(), 1);
        // The canonical source text round-trips.
        assert_eq!(
            d.density.as_ref().unwrap().to_string(),
            "sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2"
        );
        assert_eq!(input.decls[1].coeffs.len(), 2);
        assert!(matches!(input.decls[1].vis, syn::Visibility::Inherited));
    }

    #[test]
    fn spans_point_at_tokens() {
        let e = density("alpha + |r|");
        let ExprKind::Binary(_, a, b) = &e.kind else {
            panic!()
        };
        // `struct P {} density = ` is 22 columns.
        assert_eq!(a.sp.lo.start().column, 22);
        assert_eq!(b.sp.lo.start().column, 30);
        assert_eq!(b.sp.hi.start().column, 32);
        assert_eq!(e.sp.lo.start().column, 22);
        assert_eq!(e.sp.hi.start().column, 32);
    }

    #[test]
    fn malformed_input() {
        assert_eq!(
            parse_error(""),
            "expected a potential declaration: `struct Name { coefficient: kind } density = ...;`"
        );
        assert_eq!(parse_error("P {} density = |r|;"), "expected `struct`");
        assert_eq!(
            parse_error("struct P {} energy = |r|;"),
            "expected `density`"
        );
        assert_eq!(
            parse_error("struct P {} density = |r| |r|;"),
            "expected `;` or an operator"
        );
        assert_eq!(
            parse_error("struct P {} density = |r;"),
            "expected `|` to close the norm"
        );
        assert_eq!(
            parse_error("struct P {} density = |r|"),
            "unexpected end of input, expected `;` or an operator"
        );
        assert_eq!(
            parse_error("struct P {} density = <r s>;"),
            "expected `,` in the inner product `<a, b>`"
        );
        assert_eq!(
            parse_error("struct P {} density = |d(r, j + 1)|;"),
            "expected `,` or `)`: an axis is a sum index or an integer literal"
        );
        assert_eq!(
            parse_error("struct P {} density = |d(r, 1.5)|;"),
            "expected a sum index or an integer literal"
        );
        assert_eq!(
            parse_error("struct P {} density = 2f32 * |r|;"),
            "numeric literals take no suffix: the scalar type is the potential's `T`"
        );
        assert_eq!(
            parse_error("struct P {} density = * |r|;"),
            "expected an expression"
        );
        assert_eq!(
            parse_error("struct P {} density = sum(j k) |r|;"),
            "expected `,`, `)` or a relation `!=`, `<`, `<=`, `>`, `>=`"
        );
    }
}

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
//!
//! The syntax tree is at most [`MAX_DEPTH`] high.

use proc_macro2::{Spacing, Span, TokenStream};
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
        Some(expr(s, 0)?)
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

/// The deepest expression accepted: the height of its syntax tree, one level for every
/// operator, parenthesis, norm, inner product, call, index and sum. Parsing and every later
/// stage recurse along that height; built unoptimised, the macro overflows the compiler's stack
/// somewhere between 600 and 1500 levels, so this leaves a wide margin, and densities people
/// write stay far below it.
pub const MAX_DEPTH: u16 = 128;

fn too_deep(at: Span) -> syn::Error {
    syn::Error::new(
        at,
        format!(
            "expression nested too deeply: at most {MAX_DEPTH} levels, one for every operator, parenthesis, norm, call, index and sum"
        ),
    )
}

/// The nesting level inside one more recursive descent from the next token: the recursion
/// stops at the limit before it can exhaust the stack.
fn enter(s: ParseStream, level: u16) -> syn::Result<u16> {
    if level >= MAX_DEPTH {
        return Err(too_deep(s.span()));
    }
    Ok(level + 1)
}

/// `e`, or the depth error at `at` (the token that made it too deep): chains of operators
/// grow the tree without recursing.
fn bounded(e: Expr, at: Span) -> syn::Result<Expr> {
    if e.depth > MAX_DEPTH {
        return Err(too_deep(at));
    }
    Ok(e)
}

fn binary(op: BinOp, lhs: Expr, rhs: Expr, at: Span) -> syn::Result<Expr> {
    let sp = lhs.sp.to(rhs.sp);
    bounded(
        Expr::new(ExprKind::Binary(op, Box::new(lhs), Box::new(rhs)), sp),
        at,
    )
}

pub(crate) fn expr(s: ParseStream, level: u16) -> syn::Result<Expr> {
    let mut lhs = product(s, level)?;
    loop {
        let (op, at) = if s.peek(Token![+]) {
            (BinOp::Add, s.parse::<Token![+]>()?.span)
        } else if s.peek(Token![-]) && !s.peek(Token![->]) {
            (BinOp::Sub, s.parse::<Token![-]>()?.span)
        } else {
            return Ok(lhs);
        };
        let rhs = product(s, level)?;
        lhs = binary(op, lhs, rhs, at)?;
    }
}

/// The span of a `**` at the cursor: a power in Rust's `pow` or Python's syntax, a mistake here.
fn double_star(s: ParseStream) -> Option<Sp> {
    let (first, next) = s.cursor().punct()?;
    let (second, _) = next.punct()?;
    let joint = first.as_char() == '*' && first.spacing() == Spacing::Joint;
    (joint && second.as_char() == '*').then(|| Sp {
        lo: first.span(),
        hi: second.span(),
    })
}

fn product(s: ParseStream, level: u16) -> syn::Result<Expr> {
    let mut lhs = unary(s, level)?;
    loop {
        let (op, at) = if s.peek(Token![*]) {
            if let Some(stars) = double_star(s) {
                return Err(
                    stars.error("`**` is not an operator: write `^` for powers, as in `x^2`")
                );
            }
            (BinOp::Mul, s.parse::<Token![*]>()?.span)
        } else if s.peek(Token![/]) {
            (BinOp::Div, s.parse::<Token![/]>()?.span)
        } else {
            return Ok(lhs);
        };
        let rhs = unary(s, level)?;
        lhs = binary(op, lhs, rhs, at)?;
    }
}

fn negation(
    s: ParseStream,
    level: u16,
    operand: fn(ParseStream, u16) -> syn::Result<Expr>,
) -> syn::Result<Expr> {
    let minus = s.parse::<Token![-]>()?;
    let e = operand(s, level)?;
    let sp = Sp::single(minus.span).to(e.sp);
    bounded(Expr::new(ExprKind::Neg(Box::new(e)), sp), minus.span)
}

fn unary(s: ParseStream, level: u16) -> syn::Result<Expr> {
    let level = enter(s, level)?;
    if s.peek(Token![-]) {
        return negation(s, level, unary);
    }
    if s.peek(syn::Ident) && s.peek2(token::Paren) {
        let fork = s.fork();
        let name: syn::Ident = fork.parse()?;
        if name == "sum" {
            return sum(s, level);
        }
    }
    power(s, level)
}

fn sum(s: ParseStream, level: u16) -> syn::Result<Expr> {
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
    let body = product(s, level)?;
    let sp = Sp::single(kw.span()).to(body.sp);
    bounded(
        Expr::new(ExprKind::Sum(binders, Box::new(body)), sp),
        kw.span(),
    )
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

fn power(s: ParseStream, level: u16) -> syn::Result<Expr> {
    let base = postfix(s, level)?;
    if s.peek(Token![^]) {
        let caret = s.parse::<Token![^]>()?;
        let exponent = exponent(s, level)?;
        return binary(BinOp::Pow, base, exponent, caret.span);
    }
    Ok(base)
}

fn exponent(s: ParseStream, level: u16) -> syn::Result<Expr> {
    let level = enter(s, level)?;
    if s.peek(Token![-]) {
        return negation(s, level, exponent);
    }
    power(s, level)
}

fn postfix(s: ParseStream, level: u16) -> syn::Result<Expr> {
    let mut e = primary(s, level)?;
    while s.peek(token::Bracket) {
        let content;
        let bracket = syn::bracketed!(content in s);
        let index = axis(&content)?;
        if !content.is_empty() {
            return Err(content.error("expected `]`: an index is one sum index or integer literal"));
        }
        let sp = e.sp.to(Sp::single(bracket.span.close()));
        e = bounded(
            Expr::new(ExprKind::Index(Box::new(e), index), sp),
            bracket.span.open(),
        )?;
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

fn primary(s: ParseStream, level: u16) -> syn::Result<Expr> {
    if s.peek(syn::Lit) {
        return number(s);
    }
    if s.peek(token::Paren) {
        let content;
        let paren = syn::parenthesized!(content in s);
        if content.is_empty() {
            return Err(syn::Error::new(paren.span.join(), "expected an expression"));
        }
        let e = expr(&content, level)?;
        if !content.is_empty() {
            return Err(content.error("expected `)` or an operator"));
        }
        let sp = Sp {
            lo: paren.span.open(),
            hi: paren.span.close(),
        };
        return bounded(
            Expr::new(ExprKind::Paren(Box::new(e)), sp),
            paren.span.open(),
        );
    }
    if s.peek(Token![|]) {
        let open = s.parse::<Token![|]>()?;
        let e = expr(s, level)?;
        if !s.peek(Token![|]) {
            return Err(s.error("expected `|` to close the norm"));
        }
        let close = s.parse::<Token![|]>()?;
        let sp = Sp {
            lo: open.span,
            hi: close.span,
        };
        return bounded(Expr::new(ExprKind::Norm(Box::new(e)), sp), open.span);
    }
    if s.peek(Token![<]) {
        let open = s.parse::<Token![<]>()?;
        let a = expr(s, level)?;
        if !s.peek(Token![,]) {
            return Err(s.error("expected `,` in the inner product `<a, b>`"));
        }
        s.parse::<Token![,]>()?;
        let b = expr(s, level)?;
        if !s.peek(Token![>]) {
            return Err(s.error("expected `>` to close the inner product `<a, b>`"));
        }
        let close = s.parse::<Token![>]>()?;
        let sp = Sp {
            lo: open.span,
            hi: close.span,
        };
        return bounded(
            Expr::new(ExprKind::Inner(Box::new(a), Box::new(b)), sp),
            open.span,
        );
    }
    if s.peek(syn::Ident) {
        let name: syn::Ident = s.parse()?;
        if !s.peek(token::Paren) {
            return Ok(Expr::new(
                ExprKind::Name(name.clone()),
                Sp::single(name.span()),
            ));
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
            let of = expr(&content, level)?;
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
            return bounded(Expr::new(ExprKind::D(Box::new(of), axes), sp), name.span());
        }
        let mut args = Vec::new();
        while !content.is_empty() {
            args.push(expr(&content, level)?);
            if content.is_empty() {
                break;
            }
            if !content.peek(Token![,]) {
                return Err(content.error("expected `,`, `)` or an operator"));
            }
            content.parse::<Token![,]>()?;
        }
        return bounded(
            Expr::new(ExprKind::Call(name.clone(), args), sp),
            name.span(),
        );
    }
    Err(s.error("expected an expression"))
}

fn number(s: ParseStream) -> syn::Result<Expr> {
    let lit: syn::Lit = s.parse()?;
    let span = lit.span();
    let (value, text) = match &lit {
        syn::Lit::Int(i) if i.suffix().is_empty() => {
            let digits = i.base10_digits();
            let value = i.base10_parse::<f64>()?;
            // Beyond 2^53 an integer may round: `^99999999999999999999` would be `^1e20`.
            let exact = digits
                .parse::<u128>()
                .is_ok_and(|n| value < 1e38 && value as u128 == n);
            if !exact {
                return Err(syn::Error::new(
                    span,
                    format!(
                        "integer literal `{digits}` is not exact in floating point: write it as a float, as in `{value:e}`"
                    ),
                ));
            }
            (value, digits.to_string())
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
        return Err(syn::Error::new(
            span,
            format!("numeric literal `{text}` is out of range: the largest finite value is about 1.8e308"),
        ));
    }
    // A nonzero mantissa that rounds to zero (`1e-400`) would silently drop a term.
    let mantissa = text.split(['e', 'E']).next().unwrap_or("");
    if value == 0.0 && mantissa.bytes().any(|b| (b'1'..=b'9').contains(&b)) {
        return Err(syn::Error::new(
            span,
            format!("numeric literal `{text}` is out of range: it rounds to 0"),
        ));
    }
    Ok(Expr::new(ExprKind::Num(value, text), Sp::single(span)))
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
        assert_eq!(
            parse_error("struct P {} density = (r[0] - 1)**2;"),
            "`**` is not an operator: write `^` for powers, as in `x^2`"
        );
        assert_eq!(
            parse_error("struct P {} density = * * |r|;"),
            "expected an expression"
        );
    }

    #[test]
    fn literals_are_exact_and_finite() {
        assert_eq!(
            parse_error("struct P {} density = |r|^99999999999999999999;"),
            "integer literal `99999999999999999999` is not exact in floating point: write it as a float, as in `1e20`"
        );
        assert_eq!(
            parse_error("struct P {} density = |r| * 9007199254740993;"),
            "integer literal `9007199254740993` is not exact in floating point: write it as a float, as in `9.007199254740992e15`"
        );
        assert_eq!(
            parse_error("struct P {} density = |r| * 1e400;"),
            "numeric literal `1e400` is out of range: the largest finite value is about 1.8e308"
        );
        assert_eq!(
            parse_error("struct P {} density = |r| * 0.1e-399;"),
            "numeric literal `0.1e-399` is out of range: it rounds to 0"
        );
        assert_eq!(
            parse_error("struct P {} density = |r[18446744073709551616]|;"),
            "an axis or component must be below 256"
        );
        // Exact integers, zeros and floats that round are fine.
        for ok in ["9007199254740992", "0", "0.0e-400", "1e20", "0.1", "1e-300"] {
            let ExprKind::Num(value, text) = density(ok).kind else {
                panic!("{ok}")
            };
            assert_eq!(value, ok.parse::<f64>().unwrap());
            assert_eq!(text, ok);
        }
    }

    /// A tree `MAX_DEPTH` high parses; one level more is an error at the token that crosses
    /// the limit, however deep the input goes and whichever construct nests.
    #[test]
    fn nesting_is_bounded() {
        // syn's token buffer recurses into groups, as the compiler's parser does: 5000
        // nested parentheses need the stack the compiler runs macros with.
        std::thread::Builder::new()
            .stack_size(8 << 20)
            .spawn(nesting_is_bounded_on_a_compiler_stack)
            .expect("a thread")
            .join()
            .expect("no panic");
    }

    fn nesting_is_bounded_on_a_compiler_stack() {
        let max = MAX_DEPTH as usize;
        // (opening, leaf, closing, levels per repetition, height of the leaf)
        let forms = [
            ("(", "t", ")", 1, 1),
            ("sin(", "t", ")", 1, 1),
            ("|", "r", "|", 1, 1),
            ("<r, ", "r", ">", 1, 1),
            ("-", "t", "", 1, 1),
            ("t^", "t", "", 1, 1),
            ("t * ", "t", "", 1, 1),
            ("t + ", "t", "", 1, 1),
            ("sum(j) ", "t", "", 1, 1),
            ("|r * ", "|r|", "|", 2, 2),
        ];
        for (open, leaf, close, per, leaf_height) in forms {
            let nest = |n: usize| format!("{}{leaf}{}", open.repeat(n), close.repeat(n));
            let fits = (max - leaf_height) / per;
            let e = density(&nest(fits));
            assert!(usize::from(e.depth) <= max, "{open}: {}", e.depth);
            for n in [fits + 1, 5000] {
                let src = format!("struct P {{}} density = {};", nest(n));
                assert_eq!(
                    parse_error(&src),
                    format!("expression nested too deeply: at most {max} levels, one for every operator, parenthesis, norm, call, index and sum"),
                    "{open} x {n}"
                );
            }
        }
        // Chains are left-deep: the operator that makes the tree too high is underlined.
        let src = format!("struct P {{}} density = {};", vec!["t"; 300].join(" + "));
        let Err(e) = parse(src.parse().unwrap()) else {
            panic!()
        };
        let col = e.span().start().column;
        assert_eq!(&src[col..col + 1], "+");
        assert_eq!(src[..col].matches('+').count(), max - 1);
        // Nested parentheses: the first one past the limit.
        let src = format!(
            "struct P {{}} density = {}t{};",
            "(".repeat(300),
            ")".repeat(300)
        );
        let Err(e) = parse(src.parse().unwrap()) else {
            panic!()
        };
        assert_eq!(e.span().start().column, 22 + max);
    }
}

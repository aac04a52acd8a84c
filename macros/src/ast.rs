//! The syntax tree of a `potential!` invocation, as written; every node keeps its span.

use std::fmt;

use proc_macro2::{Ident, Span};

/// The first and last token of a node, so an error can underline the whole of it.
#[derive(Clone, Copy, Debug)]
pub struct Sp {
    pub lo: Span,
    pub hi: Span,
}

impl Sp {
    pub fn single(span: Span) -> Self {
        Sp { lo: span, hi: span }
    }

    pub fn to(self, other: Sp) -> Sp {
        Sp {
            lo: self.lo,
            hi: other.hi,
        }
    }

    /// An error underlining this range.
    pub fn error(self, message: impl fmt::Display) -> syn::Error {
        use proc_macro2::{Punct, Spacing, TokenStream, TokenTree};
        let mut lo = Punct::new('.', Spacing::Alone);
        lo.set_span(self.lo);
        let mut hi = Punct::new('.', Spacing::Alone);
        hi.set_span(self.hi);
        let tokens: TokenStream = [TokenTree::Punct(lo), TokenTree::Punct(hi)]
            .into_iter()
            .collect();
        syn::Error::new_spanned(tokens, message)
    }
}

impl From<Span> for Sp {
    fn from(span: Span) -> Self {
        Sp::single(span)
    }
}

/// The whole macro input: one or more declarations.
pub struct Input {
    pub decls: Vec<Decl>,
}

/// `[docs] [vis] struct Name { coefficient, ... } density = expr ;`
pub struct Decl {
    pub attrs: Vec<syn::Attribute>,
    pub vis: syn::Visibility,
    pub name: Ident,
    pub coeffs: Vec<CoefDecl>,
    /// Where the expression after `density =` starts: the token after `=`, or `=` itself
    /// at the end of input.
    pub density_at: Span,
    /// `None` where nothing follows `density =`.
    pub density: Option<Expr>,
}

/// `[docs] name: kind`
pub struct CoefDecl {
    pub attrs: Vec<syn::Attribute>,
    pub name: Ident,
    pub kind: Ident,
}

#[derive(Clone, Debug)]
pub struct Expr {
    pub kind: ExprKind,
    pub sp: Sp,
    /// The height of the node's tree: 1 for a leaf. The parser bounds it, since every later
    /// stage recurses along it.
    pub depth: u16,
}

impl Expr {
    /// A node over its children, with its height.
    pub fn new(kind: ExprKind, sp: Sp) -> Expr {
        let below = match &kind {
            ExprKind::Num(..) | ExprKind::Name(_) => 0,
            ExprKind::Index(e, _)
            | ExprKind::D(e, _)
            | ExprKind::Norm(e)
            | ExprKind::Neg(e)
            | ExprKind::Sum(_, e)
            | ExprKind::Paren(e) => e.depth,
            ExprKind::Inner(a, b) | ExprKind::Binary(_, a, b) => a.depth.max(b.depth),
            ExprKind::Call(_, args) => args.iter().map(|a| a.depth).max().unwrap_or(0),
        };
        Expr {
            kind,
            sp,
            depth: below.saturating_add(1),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rel {
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl Rel {
    pub fn symbol(self) -> &'static str {
        match self {
            Rel::Ne => "!=",
            Rel::Lt => "<",
            Rel::Le => "<=",
            Rel::Gt => ">",
            Rel::Ge => ">=",
        }
    }
}

/// An axis or component argument: a sum index or an integer literal.
#[derive(Clone, Debug)]
pub enum AxisArg {
    Name(Ident),
    Lit { value: u8, span: Span },
}

impl AxisArg {
    pub fn span(&self) -> Span {
        match self {
            AxisArg::Name(i) => i.span(),
            AxisArg::Lit { span, .. } => *span,
        }
    }
}

/// One index of `sum(...)`, with its optional constraint `k != j`.
#[derive(Clone, Debug)]
pub struct Binder {
    pub name: Ident,
    pub constraint: Option<(Rel, Ident)>,
}

#[derive(Clone, Debug)]
pub enum ExprKind {
    /// A numeric literal and its text.
    Num(f64, String),
    Name(Ident),
    /// `base[index]`.
    Index(Box<Expr>, AxisArg),
    /// `f(args)`.
    Call(Ident, Vec<Expr>),
    /// `d(of, axes...)`.
    D(Box<Expr>, Vec<AxisArg>),
    /// `|e|`.
    Norm(Box<Expr>),
    /// `<a, b>`.
    Inner(Box<Expr>, Box<Expr>),
    Neg(Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    Sum(Vec<Binder>, Box<Expr>),
    Paren(Box<Expr>),
}

// Renders an expression back to canonical source text (one space around binary `+ - * /`),
// for the `source` strings of the generated items.
impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            ExprKind::Num(_, text) => f.write_str(text),
            ExprKind::Name(i) => write!(f, "{i}"),
            ExprKind::Index(b, a) => write!(f, "{b}[{a}]"),
            ExprKind::Call(func, args) => {
                write!(f, "{func}(")?;
                for (i, a) in args.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{a}")?;
                }
                f.write_str(")")
            }
            ExprKind::D(of, axes) => {
                write!(f, "d({of}")?;
                for a in axes {
                    write!(f, ", {a}")?;
                }
                f.write_str(")")
            }
            ExprKind::Norm(e) => write!(f, "|{e}|"),
            ExprKind::Inner(a, b) => write!(f, "<{a}, {b}>"),
            ExprKind::Neg(e) => write!(f, "-{e}"),
            ExprKind::Binary(op, a, b) => {
                let op = match op {
                    BinOp::Add => " + ",
                    BinOp::Sub => " - ",
                    BinOp::Mul => " * ",
                    BinOp::Div => " / ",
                    BinOp::Pow => "^",
                };
                write!(f, "{a}{op}{b}")
            }
            ExprKind::Sum(binders, body) => {
                f.write_str("sum(")?;
                for (i, b) in binders.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{}", b.name)?;
                    if let Some((rel, other)) = &b.constraint {
                        write!(f, " {} {other}", rel.symbol())?;
                    }
                }
                write!(f, ") {body}")
            }
            ExprKind::Paren(e) => write!(f, "({e})"),
        }
    }
}

impl fmt::Display for AxisArg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AxisArg::Name(i) => write!(f, "{i}"),
            AxisArg::Lit { value, .. } => write!(f, "{value}"),
        }
    }
}

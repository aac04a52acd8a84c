//! The checked, resolved form of a potential: names bound, sum indices numbered, every
//! expression typed. Produced by [`check`](crate::check), consumed by [`lower`](crate::lower).

use proc_macro2::Ident;

pub use crate::ast::Rel;

/// The type of an expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Ty {
    Scalar,
    Vector(Space),
    /// An expression that already produced an error (suppresses follow-on errors).
    Error,
}

/// Which space a vector lives in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Space {
    /// R^N, where the body lives.
    N,
    /// R^M, the parameter domain.
    M,
}

impl Ty {
    pub fn describe(self) -> &'static str {
        match self {
            Ty::Scalar => "a scalar",
            Ty::Vector(Space::N) => "a vector in R^N",
            Ty::Vector(Space::M) => "a vector in R^M",
            Ty::Error => "an invalid expression",
        }
    }
}

/// An axis as resolved: a sum index by number (outer ones first), or a literal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Ax {
    Var(u8),
    Fixed(u8),
}

/// The body `r`, the rest shape `s`, or the direction `δr` of a second variation (never
/// written in a density: the linearised fluxes read it, see [`crate::linearise`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Body {
    R,
    S,
    D,
}

/// Which entry of a jet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SlotKey {
    Value,
    D1(Ax),
    D2(Ax, Ax),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CoefKind {
    Scalar,
    PerAxis,
    PerPair,
    Field,
}

impl CoefKind {
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "scalar" => CoefKind::Scalar,
            "per_axis" => CoefKind::PerAxis,
            "per_pair" => CoefKind::PerPair,
            "field" => CoefKind::Field,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            CoefKind::Scalar => "scalar",
            CoefKind::PerAxis => "per_axis",
            CoefKind::PerPair => "per_pair",
            CoefKind::Field => "field",
        }
    }

    /// How many axes index it in the density.
    pub fn arity(self) -> usize {
        match self {
            CoefKind::Scalar | CoefKind::Field => 0,
            CoefKind::PerAxis => 1,
            CoefKind::PerPair => 2,
        }
    }
}

/// The built-in scalar functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Func {
    Sqrt,
    Exp,
    Ln,
    Sin,
    Cos,
    Tan,
    Tanh,
    Abs,
    Atan2,
}

impl Func {
    pub const ALL: [Func; 9] = [
        Func::Sqrt,
        Func::Exp,
        Func::Ln,
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Tanh,
        Func::Abs,
        Func::Atan2,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Func::Sqrt => "sqrt",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Tanh => "tanh",
            Func::Abs => "abs",
            Func::Atan2 => "atan2",
        }
    }

    pub fn arity(self) -> usize {
        match self {
            Func::Atan2 => 2,
            _ => 1,
        }
    }
}

#[derive(Clone, Debug)]
pub enum TExpr {
    Num(f64),
    Jet(Body, SlotKey),
    Point,
    Time,
    /// Coefficient number and its axes.
    Coef(usize, Vec<Ax>),
    Component(Box<TExpr>, Ax),
    Neg(Box<TExpr>),
    /// Scalar or vector sum (same type both sides).
    Add(Box<TExpr>, Box<TExpr>),
    Sub(Box<TExpr>, Box<TExpr>),
    /// Scalar product.
    Mul(Box<TExpr>, Box<TExpr>),
    /// Scalar times vector.
    Scale(Box<TExpr>, Box<TExpr>),
    /// Scalar quotient.
    Div(Box<TExpr>, Box<TExpr>),
    /// Vector divided by a scalar.
    DivVec(Box<TExpr>, Box<TExpr>),
    Pow(Box<TExpr>, Box<TExpr>),
    Call(Func, Vec<TExpr>),
    Norm(Box<TExpr>),
    Dot(Box<TExpr>, Box<TExpr>),
    /// An inner sum over index `var` with constraints against earlier indices.
    Sum {
        var: u8,
        constraints: Vec<(Rel, Ax)>,
        body: Box<TExpr>,
    },
    Error,
}

impl TExpr {
    /// Calls `f` on this node and every node below it, parents first.
    pub fn visit(&self, f: &mut impl FnMut(&TExpr)) {
        f(self);
        match self {
            TExpr::Num(_)
            | TExpr::Jet(..)
            | TExpr::Point
            | TExpr::Time
            | TExpr::Coef(..)
            | TExpr::Error => {}
            TExpr::Component(a, _) | TExpr::Neg(a) | TExpr::Norm(a) => a.visit(f),
            TExpr::Sum { body, .. } => body.visit(f),
            TExpr::Add(a, b)
            | TExpr::Sub(a, b)
            | TExpr::Mul(a, b)
            | TExpr::Scale(a, b)
            | TExpr::Div(a, b)
            | TExpr::DivVec(a, b)
            | TExpr::Pow(a, b)
            | TExpr::Dot(a, b) => {
                a.visit(f);
                b.visit(f);
            }
            TExpr::Call(_, args) => args.iter().for_each(|a| a.visit(f)),
        }
    }
}

pub struct Coef {
    pub attrs: Vec<syn::Attribute>,
    pub name: Ident,
    pub kind: CoefKind,
}

/// One term of the density: `sign · Σ_outer body`.
#[derive(Clone)]
pub struct Term {
    /// The term as written.
    pub source: String,
    pub negate: bool,
    /// Number of outer indices (numbered `0..outer`).
    pub outer: u8,
    /// Number of inner indices (numbered `outer..outer + inner`).
    pub inner: u8,
    /// `(index, relation, other)` on outer indices, `other < index`.
    pub constraints: Vec<(u8, Rel, u8)>,
    /// Index names by number, for text output.
    pub index_names: Vec<String>,
    pub body: TExpr,
}

impl Term {
    /// Distinct slots of `body` (in first-occurrence order) this term reads.
    pub fn reads(&self, which: Body) -> Vec<SlotKey> {
        let mut out = Vec::new();
        self.body.visit(&mut |e| {
            if let TExpr::Jet(b, slot) = e {
                if *b == which && !out.contains(slot) {
                    out.push(*slot);
                }
            }
        });
        out
    }

    pub fn uses_q(&self, coeffs: &[Coef]) -> bool {
        let mut used = false;
        self.body.visit(&mut |e| match e {
            TExpr::Point => used = true,
            TExpr::Coef(i, _) if coeffs[*i].kind == CoefKind::Field => used = true,
            _ => {}
        });
        used
    }

    pub fn uses_t(&self) -> bool {
        let mut used = false;
        self.body.visit(&mut |e| used |= matches!(e, TExpr::Time));
        used
    }
}

/// What a literal component or axis counts (mirrors `frechet::DimensionUse`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DimUse {
    /// A component of a vector in R^N.
    Component,
    /// A component of the point `q`.
    PointComponent,
    /// A fixed axis of a derivative.
    Axis,
    /// A fixed index of a coefficient.
    CoefficientIndex,
}

/// A literal the dimensions `M`, `N` must accommodate, with the expression that uses it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Literal {
    pub what: DimUse,
    pub source: String,
    pub value: u8,
}

pub struct Potential {
    /// Literal components and axes in source order, each once: checked against `M` and `N`
    /// when the potential is used, since only then are they known.
    pub literals: Vec<Literal>,
    pub attrs: Vec<syn::Attribute>,
    pub vis: syn::Visibility,
    pub name: Ident,
    pub coeffs: Vec<Coef>,
    /// The whole density as written.
    pub source: String,
    pub terms: Vec<Term>,
}

//! The Euler–Lagrange operator of a density as text and as LaTeX:
//!
//! `δE/δr = ∂ℓ/∂r − Σ_j ∂_j(∂ℓ/∂(∂_j r)) + Σ_{j≤k} ∂_j∂_k(∂ℓ/∂(∂_j∂_k r))`
//!
//! specialised term by term: every flux of the simplified plan is printed inside the
//! derivatives its slot calls for, under the term's sums.

use crate::diff::Accum;
use crate::ir::{Ax, Body, Dag, Fn1, Id, Op, Rel, SlotKey, SumDef};
use crate::typed::CoefKind;

#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Text,
    Latex,
}

/// One term, compiled.
pub struct TermFlux<'a> {
    pub dag: &'a Dag,
    pub plan: &'a [Accum],
    pub index_names: &'a [String],
    /// Outer indices with their constraints `(relation, other)`.
    pub outer: Vec<(u8, Vec<(Rel, u8)>)>,
}

pub struct Printer<'a> {
    pub style: Style,
    pub coeffs: &'a [(String, CoefKind)],
    pub index_names: &'a [String],
    pub dag: &'a Dag,
}

/// The whole operator.
pub fn euler_lagrange(style: Style, coeffs: &[(String, CoefKind)], terms: &[TermFlux]) -> String {
    let mut parts: Vec<(bool, String)> = Vec::new();
    for t in terms {
        let p = Printer {
            style,
            coeffs,
            index_names: t.index_names,
            dag: t.dag,
        };
        let mut prefix = String::new();
        for (var, cons) in &t.outer {
            let cons: Vec<(Rel, Ax)> = cons.iter().map(|(r, o)| (*r, Ax::Var(*o))).collect();
            prefix.push_str(&p.sigma(*var, &cons));
        }
        p.flatten(t.plan, &prefix, &mut parts);
    }
    let head = match style {
        Style::Text => "δE/δr = ",
        Style::Latex => "\\frac{\\delta E}{\\delta r} = ",
    };
    let mut out = head.to_string();
    if parts.is_empty() {
        out.push('0');
    }
    for (i, (negative, s)) in parts.iter().enumerate() {
        let minus = match style {
            Style::Text => "−",
            Style::Latex => "-",
        };
        match (i, negative) {
            (0, false) => {}
            (0, true) => out.push_str(minus),
            (_, false) => out.push_str(" + "),
            (_, true) => {
                out.push(' ');
                out.push_str(minus);
                out.push(' ');
            }
        }
        out.push_str(s);
    }
    out
}

impl Printer<'_> {
    fn index(&self, ax: Ax) -> String {
        match ax {
            Ax::Var(v) => self
                .index_names
                .get(v as usize)
                .cloned()
                .unwrap_or_else(|| format!("i{v}")),
            Ax::Fixed(a) => a.to_string(),
        }
    }

    fn sigma(&self, var: u8, constraints: &[(Rel, Ax)]) -> String {
        let name = self.index(Ax::Var(var));
        let mut sub = name;
        for (rel, other) in constraints {
            let sym = match (self.style, rel) {
                (Style::Text, Rel::Ne) => "≠",
                (Style::Text, Rel::Lt) => "<",
                (Style::Text, Rel::Le) => "≤",
                (Style::Text, Rel::Gt) => ">",
                (Style::Text, Rel::Ge) => "≥",
                (Style::Latex, Rel::Ne) => " \\neq ",
                (Style::Latex, Rel::Lt) => " < ",
                (Style::Latex, Rel::Le) => " \\leq ",
                (Style::Latex, Rel::Gt) => " > ",
                (Style::Latex, Rel::Ge) => " \\geq ",
            };
            sub.push_str(sym);
            sub.push_str(&self.index(*other));
        }
        match self.style {
            Style::Text if constraints.is_empty() => format!("Σ_{sub} "),
            Style::Text => format!("Σ_{{{sub}}} "),
            Style::Latex => format!("\\sum_{{{sub}}} "),
        }
    }

    fn flatten(&self, plan: &[Accum], prefix: &str, out: &mut Vec<(bool, String)>) {
        for a in plan {
            match a {
                Accum::Slot { slot, adj } => {
                    // A negated flux flips the sign of its part.
                    let (flipped, adj) = match *self.dag.op(*adj) {
                        Op::Neg(x) => (true, x),
                        _ => (false, *adj),
                    };
                    let flux = self.expr(adj, 0);
                    let (negative, text) = match (self.style, slot) {
                        (_, SlotKey::Value) => (false, format!("{prefix}{flux}")),
                        (Style::Text, SlotKey::D1(a)) => {
                            (true, format!("{prefix}∂_{} {{ {flux} }}", self.index(*a)))
                        }
                        (Style::Text, SlotKey::D2(a, b)) => (
                            false,
                            format!(
                                "{prefix}∂_{}∂_{} {{ {flux} }}",
                                self.index(*a),
                                self.index(*b)
                            ),
                        ),
                        (Style::Latex, SlotKey::D1(a)) => (
                            true,
                            format!(
                                "{prefix}\\partial_{{{}}} \\left\\{{ {flux} \\right\\}}",
                                self.index(*a)
                            ),
                        ),
                        (Style::Latex, SlotKey::D2(a, b)) => (
                            false,
                            format!(
                                "{prefix}\\partial_{{{}}}\\partial_{{{}}} \\left\\{{ {flux} \\right\\}}",
                                self.index(*a),
                                self.index(*b)
                            ),
                        ),
                    };
                    out.push((negative != flipped, text));
                }
                Accum::Loop { sum, body } => {
                    let def: &SumDef = self.dag.sum_def(*sum);
                    let inner = format!("{prefix}{}", self.sigma(def.var, &def.constraints));
                    self.flatten(body, &inner, out);
                }
            }
        }
    }

    fn slot(&self, body: Body, slot: SlotKey) -> String {
        let b = match body {
            Body::R => "r",
            Body::S => "s",
        };
        match (self.style, slot) {
            (_, SlotKey::Value) => b.to_string(),
            (Style::Text, SlotKey::D1(a)) => format!("∂_{} {b}", self.index(a)),
            (Style::Text, SlotKey::D2(a, c)) => {
                format!("∂_{}∂_{} {b}", self.index(a), self.index(c))
            }
            (Style::Latex, SlotKey::D1(a)) => format!("\\partial_{{{}}} {b}", self.index(a)),
            (Style::Latex, SlotKey::D2(a, c)) => format!(
                "\\partial_{{{}}}\\partial_{{{}}} {b}",
                self.index(a),
                self.index(c)
            ),
        }
    }

    fn number(&self, x: f64) -> String {
        if x.fract() == 0.0 && x.abs() < 1e15 {
            format!("{}", x as i64)
        } else {
            format!("{x}")
        }
    }

    /// Precedence of a node as printed: 1 sums, 2 products, 3 prefix forms, 5 atoms.
    fn prec(&self, id: Id) -> u8 {
        match self.dag.op(id) {
            Op::Add(..) | Op::Sub(..) => 1,
            Op::Mul(a, b) if a == b => 4,
            Op::Mul(..) | Op::Div(..) | Op::Scale(..) | Op::NormGrad(..) | Op::Sum(_) => 2,
            Op::Basis(..) => 2,
            Op::F1(Fn1::RecipOrZero, _) => 2,
            Op::Neg(_) => 3,
            Op::Jet(_, SlotKey::D1(_) | SlotKey::D2(..)) => 3,
            Op::Const(bits) if f64::from_bits(*bits) < 0.0 => 3,
            Op::Powi(..) | Op::Pow(..) => 4,
            _ => 5,
        }
    }

    /// The node printed, parenthesised if its precedence is below `min`.
    pub fn expr(&self, id: Id, min: u8) -> String {
        let s = self.bare(id);
        if self.prec(id) < min {
            match self.style {
                Style::Text => format!("({s})"),
                Style::Latex => format!("\\left({s}\\right)"),
            }
        } else {
            s
        }
    }

    fn power(&self, base: Id, exponent: &str) -> String {
        match self.style {
            Style::Latex => format!("{}^{{{exponent}}}", self.expr(base, 5)),
            Style::Text => format!("{}^{exponent}", self.expr(base, 5)),
        }
    }

    /// A right operand of a product.
    fn factor(&self, id: Id) -> String {
        let negative = match self.dag.op(id) {
            Op::Neg(_) => true,
            Op::Const(bits) => f64::from_bits(*bits) < 0.0,
            _ => false,
        };
        self.expr(id, if negative { 4 } else { 2 })
    }

    fn bare(&self, id: Id) -> String {
        let latex = self.style == Style::Latex;
        let minus = if latex { "-" } else { "−" };
        match self.dag.op(id).clone() {
            Op::Const(bits) => {
                let x = f64::from_bits(bits);
                if x < 0.0 {
                    format!("{minus}{}", self.number(-x))
                } else {
                    self.number(x)
                }
            }
            Op::Jet(b, slot) => self.slot(b, slot),
            Op::Point => "q".into(),
            Op::Time => "t".into(),
            Op::Coef(i, axes) => {
                let (name, kind) = &self.coeffs[i as usize];
                let axes: Vec<String> = axes.iter().map(|a| self.index(*a)).collect();
                match (kind, latex) {
                    (CoefKind::Field, _) => format!("{name}(q)"),
                    (_, _) if axes.is_empty() => name.clone(),
                    (_, false) => format!("{name}[{}]", axes.join("][")),
                    (_, true) => format!("{name}_{{{}}}", axes.join("")),
                }
            }
            Op::Sum(n) => {
                let def = self.dag.sum_def(n);
                format!(
                    "{}{}",
                    self.sigma(def.var, &def.constraints),
                    self.expr(def.body, 2)
                )
            }
            Op::Zero => "0".into(),
            Op::Add(a, b) => format!("{} + {}", self.expr(a, 1), self.expr(b, 1)),
            Op::Sub(a, b) => format!("{} {minus} {}", self.expr(a, 1), self.expr(b, 2)),
            Op::Neg(a) => format!("{minus}{}", self.expr(a, 3)),
            // Juxtaposition is associative, but a negative factor needs parentheses.
            Op::Mul(a, b) if a == b => self.power(a, "2"),
            Op::Mul(a, b) | Op::Scale(a, b) => match *self.dag.op(b) {
                Op::F1(Fn1::RecipOrZero, d) if !latex => {
                    format!("{} / {}", self.expr(a, 2), self.expr(d, 3))
                }
                _ => format!("{} {}", self.expr(a, 2), self.factor(b)),
            },
            Op::Div(a, b) if latex => {
                format!("\\frac{{{}}}{{{}}}", self.expr(a, 0), self.expr(b, 0))
            }
            Op::Div(a, b) => format!("{} / {}", self.expr(a, 2), self.expr(b, 3)),
            Op::NormGrad(s, v, n) if self.dag.as_const(s) == Some(1.0) => {
                let (v, n) = (self.expr(v, 2), self.expr(n, 3));
                if latex {
                    format!("\\frac{{{v}}}{{{n}}}")
                } else {
                    format!("{v} / {n}")
                }
            }
            Op::NormGrad(s, v, n) if latex => format!(
                "\\frac{{{} {}}}{{{}}}",
                self.expr(s, 2),
                self.expr(v, 3),
                self.expr(n, 0)
            ),
            Op::NormGrad(s, v, n) => format!(
                "{} {} / {}",
                self.expr(s, 2),
                self.factor(v),
                self.expr(n, 3)
            ),
            Op::Powi(a, k) => self.power(a, &k.to_string()),
            Op::Pow(a, b) if latex => format!("{}^{{{}}}", self.expr(a, 5), self.expr(b, 0)),
            Op::Pow(a, b) => format!("{}^{}", self.expr(a, 5), self.expr(b, 5)),
            Op::F1(Fn1::RecipOrZero, a) if latex => format!("\\frac{{1}}{{{}}}", self.expr(a, 0)),
            Op::F1(Fn1::RecipOrZero, a) => format!("1 / {}", self.expr(a, 3)),
            Op::F1(Fn1::Sqrt, a) if latex => format!("\\sqrt{{{}}}", self.expr(a, 0)),
            Op::F1(Fn1::Abs, a) if latex => format!("\\lvert {} \\rvert", self.expr(a, 0)),
            Op::F1(f, a) => {
                let name = match f {
                    Fn1::Sqrt => "sqrt",
                    Fn1::Exp => "exp",
                    Fn1::Ln => "ln",
                    Fn1::Sin => "sin",
                    Fn1::Cos => "cos",
                    Fn1::Tan => "tan",
                    Fn1::Tanh => "tanh",
                    Fn1::Abs => "abs",
                    Fn1::Sign => "sign",
                    Fn1::RecipOrZero => "recip",
                };
                if latex {
                    format!("\\operatorname{{{name}}}\\left({}\\right)", self.expr(a, 0))
                } else {
                    format!("{name}({})", self.expr(a, 0))
                }
            }
            Op::Atan2(y, x) if latex => format!(
                "\\operatorname{{atan2}}\\left({}, {}\\right)",
                self.expr(y, 0),
                self.expr(x, 0)
            ),
            Op::Atan2(y, x) => format!("atan2({}, {})", self.expr(y, 0), self.expr(x, 0)),
            Op::Dot(a, b) if latex => {
                format!("\\langle {}, {} \\rangle", self.expr(a, 0), self.expr(b, 0))
            }
            Op::Dot(a, b) => format!("<{}, {}>", self.expr(a, 0), self.expr(b, 0)),
            Op::Norm(v) if latex => format!("\\lvert {} \\rvert", self.expr(v, 0)),
            Op::Norm(v) => format!("|{}|", self.expr(v, 0)),
            Op::Component(v, ax) if latex => {
                format!("{}_{{{}}}", self.expr(v, 5), self.index(ax))
            }
            Op::Component(v, ax) => format!("{}[{}]", self.expr(v, 5), self.index(ax)),
            Op::Basis(ax, s) if latex => format!("{} e_{{{}}}", self.expr(s, 2), self.index(ax)),
            Op::Basis(ax, s) => format!("{} e_{}", self.expr(s, 2), self.index(ax)),
        }
    }
}

#[cfg(test)]
mod scratch {
    #[test]
    fn print_all() {
        for src in [
            "struct Bending { c: per_axis } density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2;",
            "struct Stretch { c: per_axis } density = sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2;",
            "struct Shear { c: per_pair } density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;",
            "struct Lap { c: scalar } density = c * |sum(j) d(r, j, j)|^2;",
            "struct Lap2 { c: scalar, w: field } density = c * |sum(j) d(r, j, j)|^2 - w * atan2(r[0], 1 + q[0]^2) / sqrt(t);",
            "struct G { c: scalar } density = c * r[2];",
            "struct G2 { c: scalar } density = sum(j) c * |d(r, j)|^2 / (1 + |r|^2);",
        ] {
            let ast = crate::parse::parse(src.parse().unwrap()).unwrap();
            let ps = crate::check::check(&ast).unwrap();
            let c = crate::expand::compile(&ps[0]);
            eprintln!("{}\n  {}\n", c.euler_lagrange, c.euler_lagrange_latex);
        }
    }
}

//! The Euler–Lagrange operator of a density as text and as LaTeX:
//!
//! `δE/δr = ∂ℓ/∂r − Σ_j ∂_j(∂ℓ/∂(∂_j r)) + Σ_{j≤k} ∂_j∂_k(∂ℓ/∂(∂_j∂_k r))`
//!
//! specialised term by term: every flux of the simplified plan is printed inside the
//! derivatives its slot calls for, under the term's sums.

use std::cell::{Cell, RefCell};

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

/// The longest operator printed, in bytes. Text grows faster than the density (each flux
/// repeats the subexpressions around its slot, and a chain rule multiplies them), so a
/// pathological density is cut here, with a note, rather than giving megabytes of text.
pub const MAX_TEXT: usize = 1 << 16;

/// The most text the printer builds on the way, intermediate strings included, before it
/// stops: this bounds the time as `MAX_TEXT` bounds the result.
const MAX_WORK: usize = 64 * MAX_TEXT;

pub struct Printer<'a> {
    pub style: Style,
    pub coeffs: &'a [(String, CoefKind)],
    pub index_names: &'a [String],
    pub dag: &'a Dag,
    /// Indices bound around the text being printed, innermost last, with the names they print
    /// as: a sum whose index name is taken (the flux of `d(r, j, j)` under `Σ_j` containing
    /// `Σ_j ∂_j∂_j r` again) binds a fresh name instead of shadowing.
    scope: RefCell<Vec<(u8, String)>>,
    /// What is left of [`MAX_WORK`], shared by the printers of one operator; at 0 everything
    /// prints as `…`.
    budget: &'a Cell<usize>,
}

/// A factor of a product as printed.
enum Factor {
    Node(Id),
    Num(f64),
    Basis(Ax),
}

/// Names a sum index may take when its own is taken, in order of preference.
const FRESH: [&str; 8] = ["k", "l", "i", "p", "a", "b", "u", "v"];

/// Which operator the fluxes are of.
#[derive(Clone, Copy, PartialEq)]
pub enum Operator {
    /// `δE/δr`, from the fluxes.
    EulerLagrange,
    /// Its derivative along `δr` (the Jacobi operator), from the linearised fluxes.
    Linearised,
}

/// The whole operator.
pub fn euler_lagrange(style: Style, coeffs: &[(String, CoefKind)], terms: &[TermFlux]) -> String {
    operator(Operator::EulerLagrange, style, coeffs, terms)
}

/// The whole operator `which`.
pub fn operator(
    which: Operator,
    style: Style,
    coeffs: &[(String, CoefKind)],
    terms: &[TermFlux],
) -> String {
    let budget = Cell::new(MAX_WORK);
    let mut parts: Vec<(bool, String)> = Vec::new();
    // How many leading parts were printed before the budget ran out.
    let mut complete = 0;
    for t in terms {
        let p = Printer::new(style, coeffs, t.index_names, t.dag, &budget);
        let mut prefix = String::new();
        for (var, cons) in &t.outer {
            let cons: Vec<(Rel, Ax)> = cons.iter().map(|(r, o)| (*r, Ax::Var(*o))).collect();
            p.bind(*var);
            prefix.push_str(&p.sigma(*var, &cons));
        }
        p.flatten(t.plan, &prefix, &mut parts, &mut complete);
    }
    let head = match (which, style) {
        (Operator::EulerLagrange, Style::Text) => "δE/δr = ",
        (Operator::EulerLagrange, Style::Latex) => "\\frac{\\delta E}{\\delta r} = ",
        (Operator::Linearised, Style::Text) => "(δ²E/δr²) δr = ",
        (Operator::Linearised, Style::Latex) => "\\frac{\\delta^2 E}{\\delta r^2}\\,\\delta r = ",
    };
    let mut out = head.to_string();
    if parts.is_empty() {
        out.push('0');
    }
    let minus = match style {
        Style::Text => "−",
        Style::Latex => "-",
    };
    for (i, (negative, s)) in parts.iter().enumerate() {
        // Room for the joint and the note.
        if i == complete || out.len() + s.len() + 200 > MAX_TEXT {
            let note = format!(
                "{} of {} parts shown: the operator is too long to print",
                i,
                parts.len()
            );
            if i > 0 {
                out.push_str(" + ");
            }
            match style {
                Style::Text => out.push_str(&format!("… ({note})")),
                Style::Latex => out.push_str(&format!("\\dots \\text{{ ({note})}}")),
            }
            break;
        }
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

impl<'a> Printer<'a> {
    pub fn new(
        style: Style,
        coeffs: &'a [(String, CoefKind)],
        index_names: &'a [String],
        dag: &'a Dag,
        budget: &'a Cell<usize>,
    ) -> Self {
        Printer {
            style,
            coeffs,
            index_names,
            dag,
            scope: RefCell::default(),
            budget,
        }
    }

    /// Charges `n` to the budget; whether any was left.
    fn spend(&self, n: usize) -> bool {
        let left = self.budget.get();
        self.budget.set(left.saturating_sub(n));
        left > 0
    }

    fn minus(&self) -> &'static str {
        match self.style {
            Style::Text => "−",
            Style::Latex => "-",
        }
    }

    fn paren(&self, s: String) -> String {
        match self.style {
            Style::Text => format!("({s})"),
            Style::Latex => format!("\\left({s}\\right)"),
        }
    }

    fn paren_if(&self, yes: bool, s: String) -> String {
        if yes {
            self.paren(s)
        } else {
            s
        }
    }

    /// Brings index `var` into scope under its own name, or a fresh one where that is taken.
    fn bind(&self, var: u8) {
        let own = self
            .index_names
            .get(var as usize)
            .cloned()
            .unwrap_or_else(|| format!("i{var}"));
        let taken = |name: &str| {
            self.scope.borrow().iter().any(|(_, n)| n == name)
                || self.coeffs.iter().any(|(c, _)| c == name)
        };
        let name = if !taken(&own) {
            own
        } else {
            let unused =
                |name: &&&str| !taken(name) && !self.index_names.iter().any(|n| n == *name);
            match FRESH.iter().find(unused) {
                Some(n) => n.to_string(),
                None => {
                    let prime = if self.style == Style::Latex {
                        "'"
                    } else {
                        "′"
                    };
                    let mut n = own;
                    while taken(&n) {
                        n.push_str(prime);
                    }
                    n
                }
            }
        };
        self.scope.borrow_mut().push((var, name));
    }

    fn unbind(&self) {
        self.scope.borrow_mut().pop();
    }

    fn index(&self, ax: Ax) -> String {
        match ax {
            Ax::Var(v) => {
                if let Some((_, n)) = self.scope.borrow().iter().rev().find(|(i, _)| *i == v) {
                    return n.clone();
                }
                self.index_names
                    .get(v as usize)
                    .cloned()
                    .unwrap_or_else(|| format!("i{v}"))
            }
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

    /// One part per flux of the plan, each with its sign taken out front so that the parts
    /// join as `a − b` rather than `a + −b`.
    /// `complete` counts the parts printed in full so far: it stops at the first part
    /// printed after the budget ran out.
    fn flatten(
        &self,
        plan: &[Accum],
        prefix: &str,
        out: &mut Vec<(bool, String)>,
        complete: &mut usize,
    ) {
        for a in plan {
            match a {
                Accum::Slot { slot, adj } => {
                    let (flipped, flux, prec) = self.signed(*adj);
                    let (negative, text) = match (self.style, slot) {
                        (_, SlotKey::Value) => {
                            // A sum needs parentheses under a Σ or after a minus.
                            let bare = prefix.is_empty() && !flipped;
                            (false, format!("{prefix}{}", self.paren_if(prec < 2 && !bare, flux)))
                        }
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
                    if *complete == out.len() && self.budget.get() > 0 {
                        *complete += 1;
                    }
                    out.push((negative != flipped, text));
                }
                Accum::Loop { sum, body } => {
                    let def: &SumDef = self.dag.sum_def(*sum);
                    self.bind(def.var);
                    let inner = format!("{prefix}{}", self.sigma(def.var, &def.constraints));
                    self.flatten(body, &inner, out, complete);
                    self.unbind();
                }
            }
        }
    }

    fn slot(&self, body: Body, slot: SlotKey) -> String {
        let b = match body {
            Body::R => "r",
            Body::S => "s",
            Body::D => match self.style {
                Style::Text => "δr",
                Style::Latex => "\\delta r",
            },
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
        let (negative, s, prec) = self.signed(id);
        let (s, prec) = if negative {
            (format!("{}{}", self.minus(), self.paren_if(prec < 2, s)), 3)
        } else {
            (s, prec)
        };
        self.paren_if(prec < min, s)
    }

    /// The node as `(negative, text, precedence)`: `text` is its magnitude, the sign taken out
    /// of products and negations so the caller can place it.
    fn signed(&self, id: Id) -> (bool, String, u8) {
        if !self.spend(1) {
            return (false, "…".into(), 5);
        }
        let (negative, text, prec) = self.signed_unbounded(id);
        self.spend(text.len());
        (negative, text, prec)
    }

    fn signed_unbounded(&self, id: Id) -> (bool, String, u8) {
        match *self.dag.op(id) {
            Op::Const(bits) if f64::from_bits(bits) < 0.0 => {
                (true, self.number(-f64::from_bits(bits)), 5)
            }
            Op::Neg(a) => {
                let (n, s, p) = self.signed(a);
                (!n, s, p)
            }
            Op::Mul(a, b) if a == b => (false, self.power(a, "2"), 4),
            Op::Mul(..)
            | Op::Scale(..)
            | Op::Div(..)
            | Op::NormGrad(..)
            | Op::Basis(..)
            | Op::F1(Fn1::RecipOrZero, _) => self.product(id),
            Op::Add(a, b) => {
                let (nb, sb, pb) = self.signed(b);
                let op = if nb { self.minus() } else { "+" };
                let sb = self.paren_if(nb && pb < 2, sb);
                (false, format!("{} {op} {sb}", self.expr(a, 1)), 1)
            }
            Op::Sub(a, b) => {
                let (nb, sb, pb) = self.signed(b);
                let op = if nb { "+" } else { self.minus() };
                let sb = self.paren_if(!nb && pb < 2, sb);
                (false, format!("{} {op} {sb}", self.expr(a, 1)), 1)
            }
            Op::Sum(n) => {
                let def = self.dag.sum_def(n);
                self.bind(def.var);
                let sigma = self.sigma(def.var, &def.constraints);
                let (negative, body, prec) = self.signed(def.body);
                self.unbind();
                (
                    negative,
                    format!("{sigma}{}", self.paren_if(prec < 2, body)),
                    2,
                )
            }
            _ => (false, self.bare(id), self.prec(id)),
        }
    }

    /// Gathers the factors of a product, quotient or scaling into numerator and denominator,
    /// flipping `negative` for every negation met.
    fn factors(
        &self,
        id: Id,
        inverted: bool,
        negative: &mut bool,
        num: &mut Vec<Factor>,
        den: &mut Vec<Factor>,
    ) {
        if !self.spend(1) {
            return;
        }
        let mut push = |f: Factor| {
            if inverted {
                den.push(f)
            } else {
                num.push(f)
            }
        };
        match *self.dag.op(id) {
            Op::Mul(a, b) | Op::Scale(a, b) if a != b => {
                self.factors(a, inverted, negative, num, den);
                self.factors(b, inverted, negative, num, den);
            }
            Op::Div(a, b) => {
                self.factors(a, inverted, negative, num, den);
                self.factors(b, !inverted, negative, num, den);
            }
            Op::F1(Fn1::RecipOrZero, a) => self.factors(a, !inverted, negative, num, den),
            Op::NormGrad(s, v, n) => {
                self.factors(s, inverted, negative, num, den);
                self.factors(v, inverted, negative, num, den);
                self.factors(n, !inverted, negative, num, den);
            }
            Op::Basis(ax, s) => {
                self.factors(s, inverted, negative, num, den);
                if inverted {
                    den.push(Factor::Basis(ax));
                } else {
                    num.push(Factor::Basis(ax));
                }
            }
            Op::Neg(a) => {
                *negative = !*negative;
                self.factors(a, inverted, negative, num, den);
            }
            Op::Const(bits) => {
                let x = f64::from_bits(bits);
                if x < 0.0 {
                    *negative = !*negative;
                }
                push(Factor::Num(x.abs()));
            }
            _ => push(Factor::Node(id)),
        }
    }

    /// Juxtaposed factors, numbers first and multiplied into one, `1` only where nothing
    /// else is, a repeated factor as a power; with the number of factors printed.
    fn juxtapose(&self, factors: Vec<Factor>, negative: &mut bool) -> (String, usize) {
        let mut number = 1.0;
        let mut rest: Vec<(Factor, i32)> = Vec::new();
        for f in factors {
            match f {
                Factor::Num(x) => number *= x,
                Factor::Node(id) => {
                    match rest
                        .iter_mut()
                        .find(|(g, _)| matches!(g, Factor::Node(o) if *o == id))
                    {
                        Some((_, k)) => *k += 1,
                        None => rest.push((f, 1)),
                    }
                }
                Factor::Basis(_) => rest.push((f, 1)),
            }
        }
        let mut parts = Vec::new();
        if number != 1.0 || rest.is_empty() {
            parts.push(self.number(number));
        }
        let alone = parts.is_empty() && rest.len() == 1;
        let last = rest.len().saturating_sub(1);
        for (i, (f, k)) in rest.into_iter().enumerate() {
            parts.push(match f {
                Factor::Num(_) => unreachable!("numbers are gathered above"),
                Factor::Basis(ax) => match self.style {
                    Style::Text => format!("e_{}", self.index(ax)),
                    Style::Latex => format!("e_{{{}}}", self.index(ax)),
                },
                Factor::Node(id) if k > 1 => self.power(id, &k.to_string()),
                Factor::Node(id) => {
                    let (n, s, p) = self.signed(id);
                    *negative ^= n;
                    // A Σ reaches to the end of the product: only the last factor may be one.
                    let open_sum = matches!(self.dag.op(id), Op::Sum(_)) && i < last;
                    // Alone in a LaTeX fraction, the fraction bar groups it.
                    let grouped = alone && self.style == Style::Latex;
                    self.paren_if(!grouped && (p < 2 || open_sum), s)
                }
            });
        }
        let count = parts.len();
        (parts.join(" "), count)
    }

    /// A product as `numerator / denominator`, the quotient last so `a / b c` never appears.
    fn product(&self, id: Id) -> (bool, String, u8) {
        let mut negative = false;
        let (mut num, mut den) = (Vec::new(), Vec::new());
        self.factors(id, false, &mut negative, &mut num, &mut den);
        num.retain(|f| !matches!(f, Factor::Num(x) if *x == 1.0));
        den.retain(|f| !matches!(f, Factor::Num(x) if *x == 1.0));
        // What came down to one factor prints as that factor.
        if let ([Factor::Node(only)], []) = (num.as_slice(), den.as_slice()) {
            let (n, s, p) = self.signed(*only);
            return (n != negative, s, p);
        }
        if den.is_empty() {
            let (s, _) = self.juxtapose(num, &mut negative);
            return (negative, s, 2);
        }
        let latex = self.style == Style::Latex;
        // In LaTeX a unit vector stays outside the fraction.
        let basis: Vec<Factor> = if latex {
            let (b, rest): (Vec<Factor>, Vec<Factor>) =
                num.into_iter().partition(|f| matches!(f, Factor::Basis(_)));
            num = rest;
            b
        } else {
            Vec::new()
        };
        let sum_below =
            matches!(den.as_slice(), [Factor::Node(d)] if matches!(self.dag.op(*d), Op::Sum(_)));
        let (n, _) = self.juxtapose(num, &mut negative);
        let (d, count) = self.juxtapose(den, &mut negative);
        let text = if latex {
            let tail = if basis.is_empty() {
                String::new()
            } else {
                format!(" {}", self.juxtapose(basis, &mut negative).0)
            };
            format!("\\frac{{{n}}}{{{d}}}{tail}")
        } else {
            format!("{n} / {}", self.paren_if(count > 1 || sum_below, d))
        };
        (negative, text, 2)
    }

    fn power(&self, base: Id, exponent: &str) -> String {
        match self.style {
            Style::Latex => format!("{}^{{{exponent}}}", self.expr(base, 5)),
            Style::Text => format!("{}^{exponent}", self.expr(base, 5)),
        }
    }

    fn bare(&self, id: Id) -> String {
        let latex = self.style == Style::Latex;
        match self.dag.op(id).clone() {
            Op::Const(bits) => self.number(f64::from_bits(bits).abs()),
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
            Op::Zero => "0".into(),
            Op::Powi(a, k) => self.power(a, &k.to_string()),
            Op::Pow(a, b) if latex => format!("{}^{{{}}}", self.expr(a, 5), self.expr(b, 0)),
            Op::Pow(a, b) => format!("{}^{}", self.expr(a, 5), self.expr(b, 5)),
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
            // Signed forms, sums and products are printed by `signed`.
            Op::Neg(_)
            | Op::Add(..)
            | Op::Sub(..)
            | Op::Sum(_)
            | Op::Mul(..)
            | Op::Scale(..)
            | Op::Div(..)
            | Op::NormGrad(..)
            | Op::Basis(..) => self.expr(id, 0),
        }
    }
}

#[cfg(test)]
mod tests {
    /// The operator of the first potential declared in `src`, as text and as LaTeX.
    fn operator(src: &str) -> (String, String) {
        let ast = crate::parse::parse(src.parse().unwrap()).unwrap();
        let potentials = crate::check::check(&ast).unwrap_or_else(|e| panic!("{src}: {e}"));
        let c = crate::expand::compile(&potentials[0]);
        (c.euler_lagrange, c.euler_lagrange_latex)
    }

    fn text(src: &str) -> String {
        operator(src).0
    }

    /// The built-ins read as eqs. (16), (21) and (26) of the paper, before using the symmetry
    /// of the shear coefficients.
    #[test]
    fn builtins() {
        let (bending, latex) = operator(
            "struct Bending { c: per_axis } density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2;",
        );
        assert_eq!(
            bending,
            "δE/δr = Σ_j ∂_j∂_j { 2 c[j] (|∂_j∂_j r| − |∂_j∂_j s|) ∂_j∂_j r / |∂_j∂_j r| }"
        );
        assert_eq!(
            latex,
            "\\frac{\\delta E}{\\delta r} = \\sum_{j} \\partial_{j}\\partial_{j} \\left\\{ \\frac{2 c_{j} \\left(\\lvert \\partial_{j}\\partial_{j} r \\rvert - \\lvert \\partial_{j}\\partial_{j} s \\rvert\\right) \\partial_{j}\\partial_{j} r}{\\lvert \\partial_{j}\\partial_{j} r \\rvert} \\right\\}"
        );
        assert_eq!(
            text(
                "struct Stretch { c: per_axis } density = sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2;"
            ),
            "δE/δr = −Σ_j ∂_j { 2 c[j] (|∂_j r| − |∂_j s|) ∂_j r / |∂_j r| }"
        );
        assert_eq!(
            text("struct Shear { c: per_pair } density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;"),
            "δE/δr = −Σ_j Σ_{k≠j} ∂_j { 2 c[j][k] (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>) ∂_k r } \
             − Σ_j Σ_{k≠j} ∂_k { 2 c[j][k] (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>) ∂_j r }"
        );
    }

    /// A sum inside a flux that binds an index already bound around it takes a fresh name.
    #[test]
    fn bound_indices_do_not_shadow() {
        let (lap, latex) =
            operator("struct Lap { c: scalar } density = c * |sum(j) d(r, j, j)|^2;");
        assert_eq!(lap, "δE/δr = Σ_j ∂_j∂_j { 2 c Σ_k ∂_k∂_k r }");
        assert_eq!(
            latex,
            "\\frac{\\delta E}{\\delta r} = \\sum_{j} \\partial_{j}\\partial_{j} \\left\\{ 2 c \\sum_{k} \\partial_{k}\\partial_{k} r \\right\\}"
        );
        // Names in use by the term or the coefficients are skipped.
        assert_eq!(
            text("struct P { k: scalar } density = sum(l) k * <d(r, l), sum(j) d(r, j, j)>;"),
            "δE/δr = −Σ_l ∂_l { k Σ_j ∂_j∂_j r } + Σ_l Σ_j ∂_j∂_j { k ∂_l r }"
        );
        assert_eq!(
            text("struct P { k: scalar } density = k * <sum(j) d(r, j), sum(l) d(r, l)>;"),
            "δE/δr = −Σ_j ∂_j { k Σ_l ∂_l r } − Σ_l ∂_l { k Σ_j ∂_j r }"
        );
    }

    /// Text grows faster than the density; past `MAX_TEXT` the parts that do not fit are
    /// cut, with a note, and the printer stops early rather than building them.
    #[test]
    fn bounded_text() {
        // Each level writes the one below twice: a 2.6 KB density whose operator would
        // otherwise be 4.4 MB.
        let mut e = "r".to_string();
        for _ in 0..8 {
            e = format!("(|{e}| * ({e}))");
        }
        let src = format!("struct P {{}} density = |{e}|^2 + |d(r, 0)|^2 + |d(r, 1)|^2;");
        assert!(src.len() > 2500, "{}", src.len());
        let start = std::time::Instant::now();
        let (text, latex) = operator(&src);
        assert!(start.elapsed().as_secs() < 10);
        for t in [&text, &latex] {
            assert!(t.len() <= super::MAX_TEXT, "{}", t.len());
            assert!(
                t.contains("of 3 parts shown: the operator is too long to print"),
                "{}",
                &t[t.len().saturating_sub(200)..]
            );
        }
        // The parts that fit are printed in full: here the ones after the first.
        let src = "struct P {} density = |d(r, 0)|^2 + sin(sin(sin(sin(r[0])))) + |r|^2;";
        let (text, _) = operator(src);
        assert!(!text.contains('…'), "{text}");
        let src = format!("struct P {{}} density = |d(r, 0)|^2 + |{e}|^2;");
        let (text, _) = operator(&src);
        assert!(
            text.starts_with("δE/δr = −∂_0 { 2 ∂_0 r } + … (1 of 2 parts shown"),
            "{}",
            &text[..text.len().min(200)]
        );
    }

    /// Signs come out of products to join the parts; a quotient is always last.
    #[test]
    fn signs_and_quotients() {
        assert_eq!(
            text("struct P { c: scalar } density = sum(j) c * |d(r, j)|^2 / (1 + |r|^2);"),
            "δE/δr = −Σ_j ∂_j { 2 c ∂_j r / (1 + <r, r>) } \
             − Σ_j 2 c <∂_j r, ∂_j r> r / (1 + <r, r>)^2"
        );
        assert_eq!(
            text("struct P { c: scalar, w: field } density = c * |r|^2 - w * atan2(r[0], 1 + q[0]^2) / sqrt(t);"),
            "δE/δr = 2 c r − (1 + q[0]^2) w(q) e_0 / (sqrt(t) (r[0]^2 + (1 + q[0]^2)^2))"
        );
        assert_eq!(text("struct P {} density = -r[2];"), "δE/δr = −e_2");
        assert_eq!(
            text("struct P {} density = |r| - 3 * <r, s>;"),
            "δE/δr = r / |r| − 3 s"
        );
    }
}

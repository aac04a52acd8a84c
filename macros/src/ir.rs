//! The typed, hash-consed expression DAG that derivatives are taken on.
//!
//! Every node is built through a constructor of [`Dag`] that applies local rewrites first
//! (constant folding, `x + 0`, `x * 1`, `x * 0`, `--x`, ...) and then interns the node, so
//! structurally equal subexpressions are one node (CSE) and children always have smaller ids
//! than their parents (ids are a topological order).
//!
//! The operation set is closed under differentiation: every derivative rule in
//! [`diff`](crate::diff) yields nodes of this DAG, and every operation has a simple
//! forward (tangent) rule too, so directional derivatives of fluxes can be built on the same
//! DAG.

use std::collections::HashMap;

pub use crate::typed::{Ax, Body, Rel, SlotKey, Space};

pub type Id = u32;

/// Value shape of a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shape {
    Scalar,
    Vector(Space),
}

/// Scalar functions of one scalar.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Fn1 {
    Sqrt,
    Exp,
    Ln,
    Sin,
    Cos,
    Tan,
    Tanh,
    Abs,
    /// `x / |x|`, and 0 at 0 (the derivative of `abs`).
    Sign,
    /// `1 / x`, and 0 at 0 (used where a derivative follows the zero-norm convention).
    RecipOrZero,
}

impl Fn1 {
    pub fn eval(self, x: f64) -> f64 {
        match self {
            Fn1::Sqrt => x.sqrt(),
            Fn1::Exp => x.exp(),
            Fn1::Ln => x.ln(),
            Fn1::Sin => x.sin(),
            Fn1::Cos => x.cos(),
            Fn1::Tan => x.tan(),
            Fn1::Tanh => x.tanh(),
            Fn1::Abs => x.abs(),
            Fn1::Sign => {
                if x == 0.0 {
                    0.0
                } else {
                    x.signum()
                }
            }
            Fn1::RecipOrZero => {
                if x == 0.0 {
                    0.0
                } else {
                    1.0 / x
                }
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Op {
    /// A scalar constant, as `f64::to_bits`.
    Const(u64),
    /// An entry of the body's or the rest shape's jet.
    Jet(Body, SlotKey),
    /// The point `q`.
    Point,
    /// The time `t`.
    Time,
    /// Coefficient number and axes.
    Coef(u16, Vec<Ax>),
    /// The value of inner sum number `n` (see [`Dag::sum_def`]).
    Sum(u32),
    /// The zero vector.
    Zero,
    /// Scalar or vector `a + b` (same shape).
    Add(Id, Id),
    Sub(Id, Id),
    Neg(Id),
    /// Scalar product.
    Mul(Id, Id),
    /// Scalar quotient.
    Div(Id, Id),
    Powi(Id, i32),
    Pow(Id, Id),
    F1(Fn1, Id),
    /// `atan2(y, x)`.
    Atan2(Id, Id),
    /// Scalar times vector.
    Scale(Id, Id),
    Dot(Id, Id),
    Norm(Id),
    /// `s · v / n` where `n = |v|`, and the zero vector where `n = 0`: the gradient of a norm.
    NormGrad(Id, Id, Id),
    /// Component of a vector.
    Component(Id, Ax),
    /// The vector with the scalar at one component and zero elsewhere.
    Basis(Ax, Id),
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct SumDef {
    /// The index the sum binds.
    pub var: u8,
    /// Constraints of the index against enclosing ones.
    pub constraints: Vec<(Rel, Ax)>,
    pub body: Id,
}

#[derive(Clone, Debug)]
pub struct Node {
    pub op: Op,
    pub shape: Shape,
    /// Bit `i` set: the node's value depends on sum index `i` (not bound inside it).
    pub free: u64,
    /// Whether the node depends on the body `r`.
    pub dep: bool,
}

#[derive(Default, Debug)]
pub struct Dag {
    nodes: Vec<Node>,
    interned: HashMap<(Op, Shape), Id>,
    sums: Vec<SumDef>,
    sum_ids: HashMap<SumDef, u32>,
}

/// The operands of an operation (a sum's body is not one).
pub fn operands(op: &Op) -> Vec<Id> {
    match *op {
        Op::Neg(a)
        | Op::Powi(a, _)
        | Op::F1(_, a)
        | Op::Norm(a)
        | Op::Component(a, _)
        | Op::Basis(_, a) => vec![a],
        Op::Add(a, b)
        | Op::Sub(a, b)
        | Op::Mul(a, b)
        | Op::Div(a, b)
        | Op::Pow(a, b)
        | Op::Atan2(a, b)
        | Op::Scale(a, b)
        | Op::Dot(a, b) => vec![a, b],
        Op::NormGrad(a, b, c) => vec![a, b, c],
        Op::Const(_)
        | Op::Jet(..)
        | Op::Point
        | Op::Time
        | Op::Coef(..)
        | Op::Sum(_)
        | Op::Zero => vec![],
    }
}

/// `x^n` by IEEE multiplications only, so the same on every host: repeated multiplication
/// up to the exponents a density spells (`|p| <= 64`), by squaring beyond, where folded
/// exponents may reach `2^31`.
fn const_powi(x: f64, n: u32) -> f64 {
    if n <= 64 {
        return (0..n).fold(1.0, |p, _| p * x);
    }
    let (mut base, mut n, mut p) = (x, n, 1.0);
    while n > 0 {
        if n & 1 == 1 {
            p *= base;
        }
        base *= base;
        n >>= 1;
    }
    p
}

fn bit(ax: Ax) -> u64 {
    match ax {
        Ax::Var(v) => 1u64 << v,
        Ax::Fixed(_) => 0,
    }
}

fn slot_bits(slot: SlotKey) -> u64 {
    match slot {
        SlotKey::Value => 0,
        SlotKey::D1(a) => bit(a),
        SlotKey::D2(a, b) => bit(a) | bit(b),
    }
}

impl Dag {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn node(&self, id: Id) -> &Node {
        &self.nodes[id as usize]
    }

    pub fn op(&self, id: Id) -> &Op {
        &self.nodes[id as usize].op
    }

    pub fn shape(&self, id: Id) -> Shape {
        self.nodes[id as usize].shape
    }

    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn sum_def(&self, n: u32) -> &SumDef {
        &self.sums[n as usize]
    }

    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.op(id) {
            Op::Const(bits) => Some(f64::from_bits(*bits)),
            _ => None,
        }
    }

    fn is_const(&self, id: Id, value: f64) -> bool {
        self.as_const(id) == Some(value)
    }

    pub fn is_zero(&self, id: Id) -> bool {
        matches!(self.op(id), Op::Zero) || self.is_const(id, 0.0)
    }

    /// The children of a node, in operand order (a sum's body is not a child).
    pub fn children(&self, id: Id) -> Vec<Id> {
        operands(self.op(id))
    }

    /// Interns a node without rewriting it.
    fn intern(&mut self, op: Op, shape: Shape) -> Id {
        if let Some(&id) = self.interned.get(&(op.clone(), shape)) {
            return id;
        }
        let (free, dep) = match &op {
            Op::Jet(body, slot) => (slot_bits(*slot), *body == Body::R),
            Op::Coef(_, axes) => (axes.iter().map(|a| bit(*a)).fold(0, |x, y| x | y), false),
            Op::Component(v, ax) | Op::Basis(ax, v) => {
                let n = self.node(*v);
                (n.free | bit(*ax), n.dep)
            }
            Op::Sum(s) => {
                let def = &self.sums[*s as usize];
                let body = self.node(def.body);
                let cons = def
                    .constraints
                    .iter()
                    .map(|c| bit(c.1))
                    .fold(0, |x, y| x | y);
                ((body.free & !(1u64 << def.var)) | cons, body.dep)
            }
            _ => {
                let mut free = 0;
                let mut dep = false;
                for c in operands(&op) {
                    free |= self.node(c).free;
                    dep |= self.node(c).dep;
                }
                (free, dep)
            }
        };
        let id = self.nodes.len() as Id;
        self.nodes.push(Node {
            op: op.clone(),
            shape,
            free,
            dep,
        });
        self.interned.insert((op, shape), id);
        id
    }

    // ----- leaves -----

    pub fn constant(&mut self, x: f64) -> Id {
        // One zero: -0.0 and 0.0 are the same constant.
        let x = if x == 0.0 { 0.0 } else { x };
        self.intern(Op::Const(x.to_bits()), Shape::Scalar)
    }

    pub fn jet(&mut self, body: Body, slot: SlotKey) -> Id {
        self.intern(Op::Jet(body, slot), Shape::Vector(Space::N))
    }

    pub fn point(&mut self) -> Id {
        self.intern(Op::Point, Shape::Vector(Space::M))
    }

    pub fn time(&mut self) -> Id {
        self.intern(Op::Time, Shape::Scalar)
    }

    pub fn coef(&mut self, index: u16, axes: Vec<Ax>) -> Id {
        self.intern(Op::Coef(index, axes), Shape::Scalar)
    }

    pub fn zero(&mut self, space: Space) -> Id {
        self.intern(Op::Zero, Shape::Vector(space))
    }

    /// `Σ_var body` under the constraints.
    pub fn sum(&mut self, var: u8, constraints: Vec<(Rel, Ax)>, body: Id) -> Id {
        if self.is_zero(body) {
            return body;
        }
        let def = SumDef {
            var,
            constraints,
            body,
        };
        let n = match self.sum_ids.get(&def) {
            Some(&n) => n,
            None => {
                let n = self.sums.len() as u32;
                self.sums.push(def.clone());
                self.sum_ids.insert(def, n);
                n
            }
        };
        let shape = self.shape(body);
        self.intern(Op::Sum(n), shape)
    }

    // ----- scalar and vector arithmetic -----

    /// Orders the operands of a commutative operation: constants first, then by id.
    fn order(&self, a: Id, b: Id) -> (Id, Id) {
        let ca = self.as_const(a).is_some();
        let cb = self.as_const(b).is_some();
        if (cb && !ca) || (ca == cb && b < a) {
            (b, a)
        } else {
            (a, b)
        }
    }

    pub fn add(&mut self, a: Id, b: Id) -> Id {
        let shape = self.shape(a);
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x + y);
        }
        if self.is_zero(a) {
            return b;
        }
        if self.is_zero(b) {
            return a;
        }
        if let Op::Neg(y) = *self.op(b) {
            return self.sub(a, y);
        }
        if let Op::Neg(x) = *self.op(a) {
            return self.sub(b, x);
        }
        if a == b {
            let two = self.constant(2.0);
            return match shape {
                Shape::Scalar => self.mul(two, a),
                Shape::Vector(_) => self.scale(two, a),
            };
        }
        let (a, b) = self.order(a, b);
        self.intern(Op::Add(a, b), shape)
    }

    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        let shape = self.shape(a);
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x - y);
        }
        if a == b {
            return self.zero_like(shape);
        }
        if self.is_zero(b) {
            return a;
        }
        if self.is_zero(a) {
            return self.neg(b);
        }
        if let Op::Neg(y) = *self.op(b) {
            return self.add(a, y);
        }
        // `−b − b`, as reverse mode yields for a square written `<v, v>`.
        if *self.op(a) == Op::Neg(b) {
            let twice = self.add(b, b);
            return self.neg(twice);
        }
        self.intern(Op::Sub(a, b), shape)
    }

    fn zero_like(&mut self, shape: Shape) -> Id {
        match shape {
            Shape::Scalar => self.constant(0.0),
            Shape::Vector(space) => self.zero(space),
        }
    }

    pub fn neg(&mut self, a: Id) -> Id {
        let shape = self.shape(a);
        if let Some(x) = self.as_const(a) {
            return self.constant(-x);
        }
        match *self.op(a) {
            Op::Zero => return a,
            Op::Neg(x) => return x,
            Op::Sub(x, y) => return self.sub(y, x),
            Op::Mul(c, x) if self.as_const(c).is_some() => {
                let c = self.constant(-self.as_const(c).unwrap_or(0.0));
                return self.mul(c, x);
            }
            Op::Scale(c, v) if self.as_const(c).is_some() => {
                let c = self.constant(-self.as_const(c).unwrap_or(0.0));
                return self.scale(c, v);
            }
            _ => {}
        }
        self.intern(Op::Neg(a), shape)
    }

    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        let (a, b) = self.order(a, b);
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x * y);
        }
        if let Some(x) = self.as_const(a) {
            if x == 0.0 {
                return a;
            }
            if x == 1.0 {
                return b;
            }
            if x == -1.0 {
                return self.neg(b);
            }
            if let Op::Mul(c, y) = *self.op(b) {
                if let Some(z) = self.as_const(c) {
                    let k = self.constant(x * z);
                    return self.mul(k, y);
                }
            }
        }
        if let Op::Neg(x) = *self.op(a) {
            let m = self.mul(x, b);
            return self.neg(m);
        }
        if let Op::Neg(y) = *self.op(b) {
            let m = self.mul(a, y);
            return self.neg(m);
        }
        // Keep constants outermost: `x * (2 * y)` is `2 * (x * y)`.
        if self.as_const(a).is_none() {
            if let Op::Mul(c, y) = *self.op(b) {
                if self.as_const(c).is_some() {
                    let m = self.mul(a, y);
                    return self.mul(c, m);
                }
            }
        }
        self.intern(Op::Mul(a, b), Shape::Scalar)
    }

    pub fn div(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            if y != 0.0 {
                return self.constant(x / y);
            }
        }
        if self.is_const(b, 1.0) || self.is_zero(a) {
            return a;
        }
        if self.is_const(b, -1.0) {
            return self.neg(a);
        }
        if let Op::Neg(x) = *self.op(a) {
            let d = self.div(x, b);
            return self.neg(d);
        }
        if let Op::Neg(y) = *self.op(b) {
            let d = self.div(a, y);
            return self.neg(d);
        }
        self.intern(Op::Div(a, b), Shape::Scalar)
    }

    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if n == 0 {
            return self.constant(1.0);
        }
        if n == 1 {
            return a;
        }
        if let Some(x) = self.as_const(a) {
            let p = const_powi(x, n.unsigned_abs());
            return self.constant(if n < 0 { 1.0 / p } else { p });
        }
        // `|v|^(2i)` is `<v, v>^i`: no square root, and a gradient without division.
        if let Op::Norm(v) = *self.op(a) {
            if n % 2 == 0 {
                let vv = self.dot(v, v);
                return self.powi(vv, n / 2);
            }
        }
        // `(x^m)^n` is `x^(mn)` where `mn` fits; otherwise the nested form, which is exact.
        if let Op::Powi(x, m) = *self.op(a) {
            if let Some(k) = m.checked_mul(n) {
                return self.powi(x, k);
            }
        }
        self.intern(Op::Powi(a, n), Shape::Scalar)
    }

    pub fn pow(&mut self, a: Id, b: Id) -> Id {
        if let Some(p) = self.as_const(b) {
            if p.fract() == 0.0 && p.abs() <= 64.0 {
                return self.powi(a, p as i32);
            }
            if p == 0.5 {
                return self.f1(Fn1::Sqrt, a);
            }
            if let Some(x) = self.as_const(a) {
                return self.constant(x.powf(p));
            }
        }
        self.intern(Op::Pow(a, b), Shape::Scalar)
    }

    pub fn f1(&mut self, f: Fn1, a: Id) -> Id {
        if let Some(x) = self.as_const(a) {
            return self.constant(f.eval(x));
        }
        match (f, self.op(a)) {
            (Fn1::Abs, Op::F1(Fn1::Abs | Fn1::Sqrt | Fn1::Exp, _)) => return a,
            (Fn1::Abs | Fn1::Sign, Op::Neg(x)) => {
                let x = *x;
                let y = self.f1(f, x);
                return if f == Fn1::Abs { y } else { self.neg(y) };
            }
            _ => {}
        }
        self.intern(Op::F1(f, a), Shape::Scalar)
    }

    pub fn atan2(&mut self, y: Id, x: Id) -> Id {
        if let (Some(a), Some(b)) = (self.as_const(y), self.as_const(x)) {
            return self.constant(a.atan2(b));
        }
        self.intern(Op::Atan2(y, x), Shape::Scalar)
    }

    pub fn scale(&mut self, s: Id, v: Id) -> Id {
        let shape = self.shape(v);
        if self.is_zero(s) || self.is_zero(v) {
            return self.zero_like(shape);
        }
        if self.is_const(s, 1.0) {
            return v;
        }
        match *self.op(v) {
            Op::Scale(t, w) => {
                let st = self.mul(s, t);
                return self.scale(st, w);
            }
            Op::Neg(w) => {
                let ns = self.neg(s);
                return self.scale(ns, w);
            }
            Op::NormGrad(t, w, n) => {
                let st = self.mul(s, t);
                return self.norm_grad(st, w, n);
            }
            Op::Basis(ax, t) => {
                let st = self.mul(s, t);
                return self.basis(ax, st, shape);
            }
            _ => {}
        }
        if let Op::Neg(t) = *self.op(s) {
            let sv = self.scale(t, v);
            return self.neg(sv);
        }
        self.intern(Op::Scale(s, v), shape)
    }

    pub fn dot(&mut self, a: Id, b: Id) -> Id {
        if self.is_zero(a) || self.is_zero(b) {
            return self.constant(0.0);
        }
        let (a, b) = self.order(a, b);
        self.intern(Op::Dot(a, b), Shape::Scalar)
    }

    pub fn norm(&mut self, v: Id) -> Id {
        if self.is_zero(v) {
            return self.constant(0.0);
        }
        self.intern(Op::Norm(v), Shape::Scalar)
    }

    /// `s · v / n`, zero where `n = 0`; `n` must be the node `|v|`.
    pub fn norm_grad(&mut self, s: Id, v: Id, n: Id) -> Id {
        let shape = self.shape(v);
        if self.is_zero(s) || self.is_zero(v) {
            return self.zero_like(shape);
        }
        // `(a |v|) v / |v|` is `a v`, also at `v = 0`: exact, and no division.
        if let Some(a) = self.divide_out(s, n) {
            return self.scale(a, v);
        }
        self.intern(Op::NormGrad(s, v, n), shape)
    }

    /// `s / n` if `n` is a factor of the product `s`.
    fn divide_out(&mut self, s: Id, n: Id) -> Option<Id> {
        if s == n {
            return Some(self.constant(1.0));
        }
        match *self.op(s) {
            Op::Mul(a, b) if a == n => Some(b),
            Op::Mul(a, b) if b == n => Some(a),
            Op::Mul(a, b) => {
                if let Some(x) = self.divide_out(b, n) {
                    Some(self.mul(a, x))
                } else {
                    let x = self.divide_out(a, n)?;
                    Some(self.mul(x, b))
                }
            }
            Op::Neg(a) => {
                let x = self.divide_out(a, n)?;
                Some(self.neg(x))
            }
            _ => None,
        }
    }

    pub fn component(&mut self, v: Id, ax: Ax) -> Id {
        match *self.op(v) {
            Op::Zero => return self.constant(0.0),
            Op::Basis(i, s) if i == ax => return s,
            Op::Basis(Ax::Fixed(i), _) if matches!(ax, Ax::Fixed(j) if j != i) => {
                return self.constant(0.0)
            }
            _ => {}
        }
        self.intern(Op::Component(v, ax), Shape::Scalar)
    }

    pub fn basis(&mut self, ax: Ax, s: Id, shape: Shape) -> Id {
        if self.is_zero(s) {
            return self.zero_like(shape);
        }
        self.intern(Op::Basis(ax, s), shape)
    }

    /// Every node reachable from `roots` (not entering sum bodies), ascending.
    pub fn reachable(&self, roots: &[Id]) -> Vec<Id> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = roots.to_vec();
        while let Some(n) = stack.pop() {
            if std::mem::replace(&mut seen[n as usize], true) {
                continue;
            }
            stack.extend(self.children(n));
        }
        (0..self.nodes.len() as Id)
            .filter(|&i| seen[i as usize])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d1(dag: &mut Dag, j: u8) -> Id {
        dag.jet(Body::R, SlotKey::D1(Ax::Var(j)))
    }

    #[test]
    fn hash_consing_shares_equal_nodes() {
        let mut dag = Dag::new();
        let a = d1(&mut dag, 0);
        let b = d1(&mut dag, 0);
        assert_eq!(a, b);
        let n1 = dag.norm(a);
        let n2 = dag.norm(b);
        assert_eq!(n1, n2);
        let c = dag.coef(0, vec![Ax::Var(0)]);
        // Commutative operations are ordered.
        assert_eq!(dag.mul(c, n1), dag.mul(n1, c));
        let len = dag.len();
        let _ = dag.mul(n1, c);
        assert_eq!(dag.len(), len);
    }

    #[test]
    fn local_rewrites() {
        let mut dag = Dag::new();
        let v = d1(&mut dag, 0);
        let x = dag.norm(v);
        let zero = dag.constant(0.0);
        let one = dag.constant(1.0);
        let two = dag.constant(2.0);
        assert_eq!(dag.add(x, zero), x);
        assert_eq!(dag.add(zero, x), x);
        assert_eq!(dag.mul(x, one), x);
        assert_eq!(dag.mul(x, zero), zero);
        assert_eq!(dag.sub(x, x), zero);
        let nx = dag.neg(x);
        assert_eq!(dag.neg(nx), x);
        assert_eq!(dag.add(two, two), dag.constant(4.0));
        assert_eq!(dag.powi(x, 1), x);
        assert_eq!(dag.powi(x, 0), one);
        assert_eq!(dag.pow(x, two), dag.powi(x, 2));
        // |v|^2 = <v, v>.
        assert_eq!(dag.powi(x, 2), dag.dot(v, v));
        // Constants gather at the front.
        let two_x = dag.mul(two, x);
        let y = dag.mul(x, two_x);
        let xx = dag.mul(x, x);
        assert_eq!(*dag.op(y), Op::Mul(two, xx));
        // (-a) * b = -(a * b), a + (-b) = a - b.
        let a = dag.coef(0, vec![]);
        let na = dag.neg(a);
        let p = dag.mul(na, x);
        let ax = dag.mul(a, x);
        assert_eq!(*dag.op(p), Op::Neg(ax));
        let d = dag.add(x, na);
        assert_eq!(*dag.op(d), Op::Sub(x, a));
        // Vectors: v * 0 = 0, 1 * v = v, component of a basis vector.
        let zv = dag.zero(Space::N);
        assert_eq!(dag.scale(zero, v), zv);
        assert_eq!(dag.scale(one, v), v);
        assert_eq!(dag.add(v, zv), v);
        let e = dag.basis(Ax::Fixed(1), x, Shape::Vector(Space::N));
        assert_eq!(dag.component(e, Ax::Fixed(1)), x);
        assert_eq!(dag.component(e, Ax::Fixed(0)), zero);
    }

    /// Folding `(x^m)^n` keeps the nested form where `mn` overflows, and folds constants
    /// of any exponent without overflow or a loop of 2^31 steps.
    #[test]
    fn exponents_never_overflow() {
        let mut dag = Dag::new();
        let v = d1(&mut dag, 0);
        let x = dag.component(v, Ax::Fixed(0));
        let big = dag.powi(x, 1 << 30);
        assert_eq!(*dag.op(big), Op::Powi(x, 1 << 30));
        let min = dag.powi(big, -2);
        assert_eq!(*dag.op(min), Op::Powi(x, i32::MIN));
        let nested = dag.powi(big, 4);
        assert_eq!(*dag.op(nested), Op::Powi(big, 4));
        let nested = dag.powi(min, -1);
        assert_eq!(*dag.op(nested), Op::Powi(min, -1));
        let c = dag.constant(-1.0);
        assert_eq!(dag.powi(c, i32::MIN), dag.constant(1.0));
        assert_eq!(dag.powi(c, i32::MAX), c);
        let half = dag.constant(0.5);
        assert_eq!(dag.powi(half, -1000), dag.constant(2f64.powi(1000)));
        // Up to 64, repeated multiplication, as before.
        let c = dag.constant(1.1);
        let p = dag.powi(c, 7);
        assert_eq!(
            dag.as_const(p),
            Some(1.1 * 1.1 * 1.1 * 1.1 * 1.1 * 1.1 * 1.1)
        );
    }

    #[test]
    fn free_indices_and_dependence() {
        let mut dag = Dag::new();
        let v = dag.jet(Body::R, SlotKey::D2(Ax::Var(1), Ax::Var(1)));
        let c = dag.coef(0, vec![Ax::Var(0)]);
        let s = dag.sum(1, vec![(Rel::Ne, Ax::Var(0))], v);
        assert_eq!(dag.node(v).free, 0b10);
        // The sum binds 1 but its constraint reads 0.
        assert_eq!(dag.node(s).free, 0b01);
        assert!(dag.node(s).dep);
        assert!(!dag.node(c).dep);
        assert_eq!(dag.shape(s), Shape::Vector(Space::N));
    }
}

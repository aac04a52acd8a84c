//! Rewrites applied after differentiation, before emission.
//!
//! The passes rebuild the nodes a kernel needs through the [`Dag`] constructors (so the
//! construction-time rewrites apply again to what differentiation produced) and add:
//!
//! - small integer powers become products (`x^2` is `x * x`, `x^-1` is `1 / x`), which is
//!   exact and faster than `powi`;
//! - a common factor is pulled out of a sum: `a b + a c` is `a (b + c)`.
//!
//! Rebuilding visits nodes in id order, so the result is deterministic.

use std::collections::HashMap;

use crate::diff::Accum;
use crate::ir::{Dag, Id, Op};

/// Simplifies a density node and its flux plan; returns the new ones.
pub fn kernel(dag: &mut Dag, density: Id, plan: &[Accum]) -> (Id, Vec<Accum>) {
    let mut s = Simplifier {
        memo: HashMap::new(),
    };
    let density = s.node(dag, density);
    let plan = s.plan(dag, plan);
    (density, plan)
}

/// Simplifies one node.
#[cfg(test)]
pub fn node(dag: &mut Dag, id: Id) -> Id {
    Simplifier {
        memo: HashMap::new(),
    }
    .node(dag, id)
}

struct Simplifier {
    memo: HashMap<Id, Id>,
}

impl Simplifier {
    fn plan(&mut self, dag: &mut Dag, plan: &[Accum]) -> Vec<Accum> {
        plan.iter()
            .map(|a| match a {
                Accum::Slot { slot, adj } => Accum::Slot {
                    slot: *slot,
                    adj: self.node(dag, *adj),
                },
                Accum::Loop { sum, body } => Accum::Loop {
                    sum: self.sum(dag, *sum),
                    body: self.plan(dag, body),
                },
            })
            .collect()
    }

    /// The number of the rebuilt inner sum.
    fn sum(&mut self, dag: &mut Dag, n: u32) -> u32 {
        let def = dag.sum_def(n).clone();
        let body = self.node(dag, def.body);
        let id = dag.sum(def.var, def.constraints, body);
        match *dag.op(id) {
            Op::Sum(m) => m,
            _ => n,
        }
    }

    fn node(&mut self, dag: &mut Dag, id: Id) -> Id {
        if let Some(&done) = self.memo.get(&id) {
            return done;
        }
        let shape = dag.shape(id);
        let out = match dag.op(id).clone() {
            Op::Const(_) | Op::Jet(..) | Op::Point | Op::Time | Op::Coef(..) | Op::Zero => id,
            Op::Sum(n) => {
                let def = dag.sum_def(n).clone();
                let body = self.node(dag, def.body);
                dag.sum(def.var, def.constraints, body)
            }
            Op::Add(a, b) => {
                let (a, b) = (self.node(dag, a), self.node(dag, b));
                factor(dag, a, b).unwrap_or_else(|| dag.add(a, b))
            }
            Op::Sub(a, b) => {
                let (a, b) = (self.node(dag, a), self.node(dag, b));
                dag.sub(a, b)
            }
            Op::Neg(a) => {
                let a = self.node(dag, a);
                dag.neg(a)
            }
            Op::Mul(a, b) => {
                let (a, b) = (self.node(dag, a), self.node(dag, b));
                dag.mul(a, b)
            }
            Op::Div(a, b) => {
                let (a, b) = (self.node(dag, a), self.node(dag, b));
                dag.div(a, b)
            }
            Op::Powi(a, k) => {
                let a = self.node(dag, a);
                expand_power(dag, a, k)
            }
            Op::Pow(a, b) => {
                let (a, b) = (self.node(dag, a), self.node(dag, b));
                dag.pow(a, b)
            }
            Op::F1(f, a) => {
                let a = self.node(dag, a);
                dag.f1(f, a)
            }
            Op::Atan2(y, x) => {
                let (y, x) = (self.node(dag, y), self.node(dag, x));
                dag.atan2(y, x)
            }
            Op::Scale(s, v) => {
                let (s, v) = (self.node(dag, s), self.node(dag, v));
                dag.scale(s, v)
            }
            Op::Dot(a, b) => {
                let (a, b) = (self.node(dag, a), self.node(dag, b));
                dag.dot(a, b)
            }
            Op::Norm(v) => {
                let v = self.node(dag, v);
                dag.norm(v)
            }
            Op::NormGrad(s, v, n) => {
                let (s, v, n) = (self.node(dag, s), self.node(dag, v), self.node(dag, n));
                dag.norm_grad(s, v, n)
            }
            Op::Component(v, ax) => {
                let v = self.node(dag, v);
                dag.component(v, ax)
            }
            Op::Basis(ax, s) => {
                let s = self.node(dag, s);
                dag.basis(ax, s, shape)
            }
        };
        self.memo.insert(id, out);
        out
    }
}

/// `x^k` as products for |k| <= 3.
fn expand_power(dag: &mut Dag, x: Id, k: i32) -> Id {
    match k {
        2 => dag.mul(x, x),
        3 => {
            let xx = dag.mul(x, x);
            dag.mul(xx, x)
        }
        -3..=-1 => {
            let p = expand_power(dag, x, -k);
            let one = dag.constant(1.0);
            dag.div(one, p)
        }
        _ => dag.powi(x, k),
    }
}

/// `a b + a c` as `a (b + c)`, for scalar products sharing an operand.
fn factor(dag: &mut Dag, x: Id, y: Id) -> Option<Id> {
    let (Op::Mul(a, b), Op::Mul(c, d)) = (dag.op(x).clone(), dag.op(y).clone()) else {
        return None;
    };
    let (common, p, q) = if a == c {
        (a, b, d)
    } else if a == d {
        (a, b, c)
    } else if b == c {
        (b, a, d)
    } else if b == d {
        (b, a, c)
    } else {
        return None;
    };
    let sum = dag.add(p, q);
    Some(dag.mul(common, sum))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::{Ax, Body, SlotKey};

    #[test]
    fn squares_become_products() {
        let mut dag = Dag::new();
        let v = dag.jet(Body::R, SlotKey::D1(Ax::Var(0)));
        let x = dag.component(v, Ax::Fixed(0));
        let p = dag.powi(x, 2);
        let s = node(&mut dag, p);
        assert_eq!(*dag.op(s), Op::Mul(x, x));
        let p = dag.powi(x, -1);
        let s = node(&mut dag, p);
        let one = dag.constant(1.0);
        assert_eq!(*dag.op(s), Op::Div(one, x));
        let p = dag.powi(x, 5);
        assert_eq!(node(&mut dag, p), p);
    }

    #[test]
    fn common_factors_are_pulled_out() {
        let mut dag = Dag::new();
        let a = dag.coef(0, vec![]);
        let b = dag.coef(1, vec![]);
        let c = dag.time();
        let ab = dag.mul(a, b);
        let ac = dag.mul(a, c);
        let sum = dag.add(ab, ac);
        let s = node(&mut dag, sum);
        let bc = dag.add(b, c);
        assert_eq!(s, dag.mul(a, bc));
    }

    #[test]
    fn deterministic() {
        let build = || {
            let mut dag = Dag::new();
            let v = dag.jet(Body::R, SlotKey::D1(Ax::Var(0)));
            let n = dag.norm(v);
            let p = dag.powi(n, 2);
            let s = node(&mut dag, p);
            (s, dag.len())
        };
        assert_eq!(build(), build());
    }
}

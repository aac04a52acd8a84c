//! Typed expressions to DAG nodes.

use crate::ir::{Dag, Fn1, Id};
use crate::typed::{Func, TExpr, Term};

/// The DAG node of a term's body (its sign applied; its outer sums are the caller's).
pub fn term(dag: &mut Dag, term: &Term) -> Id {
    let body = expr(dag, &term.body);
    if term.negate {
        dag.neg(body)
    } else {
        body
    }
}

pub fn expr(dag: &mut Dag, e: &TExpr) -> Id {
    match e {
        TExpr::Num(x) => dag.constant(*x),
        TExpr::Jet(body, slot) => dag.jet(*body, *slot),
        TExpr::Point => dag.point(),
        TExpr::Time => dag.time(),
        TExpr::Coef(i, axes) => dag.coef(*i as u16, axes.clone()),
        TExpr::Component(v, ax) => {
            let v = expr(dag, v);
            dag.component(v, *ax)
        }
        TExpr::Neg(a) => {
            let a = expr(dag, a);
            dag.neg(a)
        }
        TExpr::Add(a, b) => {
            let (a, b) = (expr(dag, a), expr(dag, b));
            dag.add(a, b)
        }
        TExpr::Sub(a, b) => {
            let (a, b) = (expr(dag, a), expr(dag, b));
            dag.sub(a, b)
        }
        TExpr::Mul(a, b) => {
            let (a, b) = (expr(dag, a), expr(dag, b));
            dag.mul(a, b)
        }
        TExpr::Scale(s, v) => {
            let (s, v) = (expr(dag, s), expr(dag, v));
            dag.scale(s, v)
        }
        TExpr::Div(a, b) => {
            let (a, b) = (expr(dag, a), expr(dag, b));
            dag.div(a, b)
        }
        TExpr::DivVec(v, s) => {
            let (v, s) = (expr(dag, v), expr(dag, s));
            let one = dag.constant(1.0);
            let inv = dag.div(one, s);
            dag.scale(inv, v)
        }
        TExpr::Pow(a, b) => {
            let (a, b) = (expr(dag, a), expr(dag, b));
            dag.pow(a, b)
        }
        TExpr::Call(f, args) => {
            let args: Vec<Id> = args.iter().map(|a| expr(dag, a)).collect();
            let f1 = match f {
                Func::Sqrt => Fn1::Sqrt,
                Func::Exp => Fn1::Exp,
                Func::Ln => Fn1::Ln,
                Func::Sin => Fn1::Sin,
                Func::Cos => Fn1::Cos,
                Func::Tan => Fn1::Tan,
                Func::Tanh => Fn1::Tanh,
                Func::Abs => Fn1::Abs,
                Func::Atan2 => return dag.atan2(args[0], args[1]),
            };
            dag.f1(f1, args[0])
        }
        TExpr::Norm(v) => {
            let v = expr(dag, v);
            dag.norm(v)
        }
        TExpr::Dot(a, b) => {
            let (a, b) = (expr(dag, a), expr(dag, b));
            dag.dot(a, b)
        }
        TExpr::Sum {
            var,
            constraints,
            body,
        } => {
            let body = expr(dag, body);
            dag.sum(*var, constraints.clone(), body)
        }
        // Unreachable after a successful check; a zero keeps lowering total.
        TExpr::Error => dag.constant(0.0),
    }
}

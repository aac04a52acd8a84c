//! Terms over ordered pairs of distinct axes, `sum(j, k != j) f(j, k)`, whose body is the same
//! under `j ↔ k` but for one factor (a coefficient `c[j][k]`): such a term is evaluated once per
//! unordered pair, as `sum(j, k > j) (a(j, k) + a(k, j)) g(j, k)`, which halves its kernels'
//! work (shear, eq. 24). Equal energies and fluxes by construction; only rounding differs.

use crate::ast::Rel;
use crate::ir::Dag;
use crate::lower;
use crate::typed::{Ax, SlotKey, TExpr, Term};

/// The term evaluated once per unordered pair, where its body allows; `None` otherwise.
pub fn merge_ordered_pairs(term: &Term) -> Option<Term> {
    if term.outer != 2 || term.inner != 0 || term.constraints[..] != [(1, Rel::Ne, 0)] {
        return None;
    }
    let body = if same(&term.body, &swap(&term.body)) {
        TExpr::Mul(Box::new(TExpr::Num(2.0)), Box::new(term.body.clone()))
    } else {
        let factors = factors(&term.body);
        (0..factors.len()).find_map(|f| {
            let others = factors.iter().enumerate().filter(|&(k, _)| k != f);
            let rest = product(others.map(|(_, e)| *e))?;
            same(&rest, &swap(&rest)).then(|| {
                let pair = TExpr::Add(Box::new(factors[f].clone()), Box::new(swap(factors[f])));
                TExpr::Mul(Box::new(pair), Box::new(rest))
            })
        })?
    };
    Some(Term {
        constraints: vec![(1, Rel::Gt, 0)],
        body,
        source: term.source.clone(),
        negate: term.negate,
        outer: term.outer,
        inner: term.inner,
        index_names: term.index_names.clone(),
    })
}

/// Whether two scalar expressions lower to the same node: equal up to the orders of
/// commutative operations.
fn same(a: &TExpr, b: &TExpr) -> bool {
    let mut dag = Dag::new();
    lower::expr(&mut dag, a) == lower::expr(&mut dag, b)
}

/// The factors of a top-level product, left to right.
fn factors(e: &TExpr) -> Vec<&TExpr> {
    match e {
        TExpr::Mul(a, b) => {
            let mut out = factors(a);
            out.extend(factors(b));
            out
        }
        _ => vec![e],
    }
}

/// The product of the factors, or `None` if there are none.
fn product<'a>(mut factors: impl Iterator<Item = &'a TExpr>) -> Option<TExpr> {
    let first = factors.next()?.clone();
    Some(factors.fold(first, |acc, f| {
        TExpr::Mul(Box::new(acc), Box::new(f.clone()))
    }))
}

/// The expression with sum indices 0 and 1 exchanged.
fn swap(e: &TExpr) -> TExpr {
    let ax = |a: Ax| match a {
        Ax::Var(0) => Ax::Var(1),
        Ax::Var(1) => Ax::Var(0),
        other => other,
    };
    let b = |x: &TExpr| Box::new(swap(x));
    match e {
        TExpr::Num(x) => TExpr::Num(*x),
        TExpr::Jet(body, slot) => TExpr::Jet(
            *body,
            match *slot {
                SlotKey::Value => SlotKey::Value,
                SlotKey::D1(a) => SlotKey::D1(ax(a)),
                SlotKey::D2(a, c) => SlotKey::D2(ax(a), ax(c)),
            },
        ),
        TExpr::Point => TExpr::Point,
        TExpr::Time => TExpr::Time,
        TExpr::Coef(i, axes) => TExpr::Coef(*i, axes.iter().map(|&a| ax(a)).collect()),
        TExpr::Component(v, a) => TExpr::Component(b(v), ax(*a)),
        TExpr::Neg(x) => TExpr::Neg(b(x)),
        TExpr::Add(x, y) => TExpr::Add(b(x), b(y)),
        TExpr::Sub(x, y) => TExpr::Sub(b(x), b(y)),
        TExpr::Mul(x, y) => TExpr::Mul(b(x), b(y)),
        TExpr::Scale(x, y) => TExpr::Scale(b(x), b(y)),
        TExpr::Div(x, y) => TExpr::Div(b(x), b(y)),
        TExpr::DivVec(x, y) => TExpr::DivVec(b(x), b(y)),
        TExpr::Pow(x, y) => TExpr::Pow(b(x), b(y)),
        TExpr::Call(f, args) => TExpr::Call(*f, args.iter().map(swap).collect()),
        TExpr::Norm(x) => TExpr::Norm(b(x)),
        TExpr::Dot(x, y) => TExpr::Dot(b(x), b(y)),
        TExpr::Sum {
            var,
            constraints,
            body,
        } => TExpr::Sum {
            var: *var,
            constraints: constraints.iter().map(|&(r, a)| (r, ax(a))).collect(),
            body: b(body),
        },
        TExpr::Error => TExpr::Error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{check, parse};

    fn first_term(src: &str) -> Term {
        let ast = parse::parse(src.parse().unwrap()).unwrap();
        let mut potentials = check::check(&ast).unwrap();
        potentials.remove(0).terms.remove(0)
    }

    #[test]
    fn shear_is_evaluated_once_per_unordered_pair() {
        let t = first_term(
            "struct Shear { c: per_pair } density = sum(j, k != j) c[j][k] * \
             (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;",
        );
        let m = merge_ordered_pairs(&t).expect("symmetric but for c[j][k]");
        assert_eq!(m.constraints, vec![(1, Rel::Gt, 0)]);
        assert_eq!(m.source, t.source);
        let TExpr::Mul(pair, _) = &m.body else {
            panic!("a product: {:?}", m.body)
        };
        assert!(
            matches!(**pair, TExpr::Add(..)),
            "c[j][k] + c[k][j]: {pair:?}"
        );
    }

    #[test]
    fn a_symmetric_body_doubles() {
        let t = first_term(
            "struct P { c: per_axis } density = sum(j, k != j) c[j] * c[k] * <d(r, j), d(r, k)>;",
        );
        let m = merge_ordered_pairs(&t).expect("symmetric");
        assert!(
            matches!(&m.body, TExpr::Mul(two, _) if matches!(**two, TExpr::Num(x) if x == 2.0))
        );
    }

    #[test]
    fn asymmetric_bodies_and_other_sums_stay() {
        for src in [
            "struct P { c: per_pair } density = sum(j, k != j) c[j][k] * <d(r, j, j), d(r, k)>;",
            "struct P { c: per_pair } density = sum(j, k > j) c[j][k] * <d(r, j), d(r, k)>;",
            "struct P { c: per_pair } density = sum(j, k) c[j][k] * <d(r, j), d(r, k)>;",
            "struct P { c: per_axis } density = sum(j) c[j] * |d(r, j)|^2;",
        ] {
            assert!(merge_ordered_pairs(&first_term(src)).is_none(), "{src}");
        }
    }
}

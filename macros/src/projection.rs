//! Closed forms of projected Hessians, where the generator can see the structure of a term.
//!
//! A term `c (|v| − S)²`, with `v` one slot of the body and `c`, `S` independent of it (the
//! stretch and bending of the paper, and many users' energies), has the Hessian
//! `2c [(1 − S/|v|) I + (S/|v|) v̂ v̂ᵀ]` in `v`: eigenvalue `2c` along `v̂` and `2c (1 − S/|v|)`
//! across it. Its projection onto positive semi-definite matrices clamps the second at zero,
//! exactly and without an eigen-decomposition; the kernel is
//! `frechet::kernel::projected_norm_penalty_hessian`. Other terms have no closed form and a
//! discretisation projects their blocks numerically.

use crate::ir::{Dag, Id, Op};

/// `scale · (|slot| − rest)²` in a term's DAG.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormPenalty {
    /// The product of the factors independent of the body.
    pub scale: Id,
    /// The `Jet(Body::R, slot)` node `v`.
    pub slot: Id,
    /// `S`, independent of the body.
    pub rest: Id,
}

/// The factors of a product (through nested `Mul`s).
fn factors(dag: &Dag, id: Id, out: &mut Vec<Id>) {
    match *dag.op(id) {
        Op::Mul(a, b) => {
            factors(dag, a, out);
            factors(dag, b, out);
        }
        _ => out.push(id),
    }
}

/// The base of `x^2`.
fn square_of(dag: &Dag, id: Id) -> Option<Id> {
    match *dag.op(id) {
        Op::Powi(x, 2) => Some(x),
        _ => None,
    }
}

/// `(v, S)` of `|v| − S` or `S − |v|`, `v` a body slot and `S` independent of the body.
fn norm_gap(dag: &Dag, id: Id) -> Option<(Id, Id)> {
    let Op::Sub(a, b) = *dag.op(id) else {
        return None;
    };
    let slot_norm = |n: Id| match *dag.op(n) {
        Op::Norm(v) if matches!(dag.op(v), Op::Jet(crate::ir::Body::R, _)) => Some(v),
        _ => None,
    };
    match (slot_norm(a), slot_norm(b)) {
        (Some(v), _) if !dag.node(b).dep => Some((v, b)),
        (_, Some(v)) if !dag.node(a).dep => Some((v, a)),
        _ => None,
    }
}

/// The term's structure, if it is `c (|v| − S)²`; `root` is the term's density as lowered.
pub fn norm_penalty(dag: &mut Dag, root: Id) -> Option<NormPenalty> {
    let mut all = Vec::new();
    factors(dag, root, &mut all);
    let (dependent, constant): (Vec<Id>, Vec<Id>) = all.into_iter().partition(|&f| dag.node(f).dep);
    // `x^2` is one factor; `x * x`, split by `factors`, two equal ones.
    let base = match dependent[..] {
        [square] => square_of(dag, square)?,
        [x, y] if x == y => x,
        _ => return None,
    };
    let (slot, rest) = norm_gap(dag, base)?;
    let mut scale = dag.constant(1.0);
    for f in constant {
        scale = dag.mul(scale, f);
    }
    Some(NormPenalty { scale, slot, rest })
}

#[cfg(test)]
mod tests {
    use super::norm_penalty;
    use crate::ir::Dag;

    fn detect(src: &str) -> bool {
        let tokens: proc_macro2::TokenStream = src.parse().unwrap();
        let ast = crate::parse::parse(tokens).unwrap();
        let ps = crate::check::check(&ast).unwrap();
        let term = &ps[0].terms[0];
        let mut dag = Dag::new();
        let root = crate::lower::term(&mut dag, term);
        norm_penalty(&mut dag, root).is_some()
    }

    #[test]
    fn sees_norm_penalties_only() {
        for yes in [
            "struct P { c: per_axis } density = sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2;",
            "struct P { c: per_axis } density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2;",
            "struct P { c: scalar } density = 3 * c * (2 - |r|)^2;",
            "struct P {} density = (|d(r, 0)| - 1) * (|d(r, 0)| - 1);",
        ] {
            assert!(detect(yes), "{yes}");
        }
        for no in [
            "struct P { c: per_axis } density = sum(j) c[j] * (|d(r, j)| - |r|)^2;",
            "struct P {} density = (|d(r, 0)| - 1)^3;",
            "struct P {} density = |d(r, 0)| * (|d(r, 0)| - 1)^2;",
            "struct P { c: per_pair } density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;",
        ] {
            assert!(!detect(no), "{no}");
        }
    }
}

//! Closed forms of projected Hessians, where the generator can see the structure of a term.
//!
//! A term `c (|v| − S)²`, with `v` one slot of the body and `c`, `S` independent of it (the
//! stretch and bending of the paper, and many users' energies), has the Hessian
//! `2c [(1 − S/|v|) I + (S/|v|) v̂ v̂ᵀ]` in `v`: eigenvalue `2c` along `v̂` and `2c (1 − S/|v|)`
//! across it. Its projection onto positive semi-definite matrices clamps the second at zero,
//! exactly and without an eigen-decomposition; the kernel is
//! `frechet::kernel::projected_norm_penalty_hessian`.
//!
//! A term `c (⟨u, v⟩ − S)²` over two slots (the paper's shear, after [`crate::symmetry`]
//! merges each unordered pair into `(c[j][k] + c[k][j]) (⟨∂_j r, ∂_k r⟩ − S)²`) has the
//! Hessian `2c (w wᵀ + g K)` in `(u, v)`, `g = ⟨u, v⟩ − S`, `w = (v; u)`, `K` the swap of the
//! slots: eigenvalues `±2c g` on `N − 1` directions each and a 2 × 2 problem, again projected
//! without an eigen-decomposition by `frechet::kernel::projected_dot_penalty_hessian`.
//!
//! Other terms have no closed form and a discretisation projects their blocks numerically.

use crate::ir::{Body, Dag, Id, Op, SlotKey};

/// A term whose projected Hessian has a closed form, found in its DAG.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Penalty {
    /// `scale · (|slot| − rest)²`.
    Norm {
        /// The product of the factors independent of the body.
        scale: Id,
        /// The `Jet(Body::R, slot)` node `v`.
        slot: Id,
        /// `S`, independent of the body.
        rest: Id,
    },
    /// `scale · (⟨u, v⟩ − rest)²`, `u ≠ v`.
    Dot {
        /// The product of the factors independent of the body.
        scale: Id,
        /// The `Jet(Body::R, _)` nodes of the two slots, in the term's read order (the
        /// order of the projected block's rows).
        u: Id,
        v: Id,
        /// `S`, independent of the body.
        rest: Id,
    },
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

/// The slot of a `Jet(Body::R, slot)` node.
fn body_slot(dag: &Dag, id: Id) -> Option<SlotKey> {
    match *dag.op(id) {
        Op::Jet(Body::R, slot) => Some(slot),
        _ => None,
    }
}

/// The two sides of `x − S` or `S − x` with `S` independent of the body: `(x, S)`.
fn gap(dag: &Dag, id: Id) -> Option<(Id, Id)> {
    let Op::Sub(a, b) = *dag.op(id) else {
        return None;
    };
    match (dag.node(a).dep, dag.node(b).dep) {
        (true, false) => Some((a, b)),
        (false, true) => Some((b, a)),
        _ => None,
    }
}

/// What a gap `x − S` measures: `|v|` or `⟨u, v⟩` (`u`, `v` in read order).
enum Measure {
    Norm(Id),
    Dot(Id, Id),
}

/// The measure `x` of a gap, where it is `|v|` or `⟨u, v⟩` over body slots `u ≠ v` and those
/// are exactly the slots the term reads: `reads` (the term's reads, as its `TermInfo::reads`
/// lists them) orders the rows of the projected block.
fn measure(dag: &Dag, x: Id, reads: &[SlotKey]) -> Option<Measure> {
    match *dag.op(x) {
        Op::Norm(v) => (reads == [body_slot(dag, v)?]).then_some(Measure::Norm(v)),
        Op::Dot(a, b) if a != b => {
            let (sa, sb) = (body_slot(dag, a)?, body_slot(dag, b)?);
            if reads == [sa, sb] {
                Some(Measure::Dot(a, b))
            } else if reads == [sb, sa] {
                Some(Measure::Dot(b, a))
            } else {
                None
            }
        }
        _ => None,
    }
}

/// The term's structure, if it is `c (|v| − S)²` or `c (⟨u, v⟩ − S)²`; `root` is the term's
/// density as lowered, `reads` the body slots the term reads, in order.
pub fn penalty(dag: &mut Dag, root: Id, reads: &[SlotKey]) -> Option<Penalty> {
    let mut all = Vec::new();
    factors(dag, root, &mut all);
    let (dependent, constant): (Vec<Id>, Vec<Id>) = all.into_iter().partition(|&f| dag.node(f).dep);
    // `x^2` is one factor; `x * x`, split by `factors`, two equal ones.
    let base = match dependent[..] {
        [square] => square_of(dag, square)?,
        [x, y] if x == y => x,
        _ => return None,
    };
    let (x, rest) = gap(dag, base)?;
    let measure = measure(dag, x, reads)?;
    let mut scale = dag.constant(1.0);
    for f in constant {
        scale = dag.mul(scale, f);
    }
    Some(match measure {
        Measure::Norm(slot) => Penalty::Norm { scale, slot, rest },
        Measure::Dot(u, v) => Penalty::Dot { scale, u, v, rest },
    })
}

#[cfg(test)]
mod tests {
    use super::{penalty, Penalty};
    use crate::ir::{Body, Dag, Op, SlotKey};

    /// The penalty of the first term of `src` (as evaluated: [`crate::symmetry`] first),
    /// with the slot of each `Jet` node it names; `reverse` interns the term's reads in
    /// reverse order first, so that DAG ids do not follow the read order.
    fn detect(src: &str, reverse: bool) -> Option<(Penalty, Vec<SlotKey>, Vec<SlotKey>)> {
        let tokens: proc_macro2::TokenStream = src.parse().unwrap();
        let ast = crate::parse::parse(tokens).unwrap();
        let ps = crate::check::check(&ast).unwrap();
        let written = &ps[0].terms[0];
        let term = crate::symmetry::merge_ordered_pairs(written).unwrap_or_else(|| written.clone());
        let reads = term.reads(Body::R);
        let mut dag = Dag::new();
        if reverse {
            for &r in reads.iter().rev() {
                dag.jet(Body::R, r);
            }
        }
        let root = crate::lower::term(&mut dag, &term);
        let p = penalty(&mut dag, root, &reads)?;
        let slot = |id| match *dag.op(id) {
            Op::Jet(Body::R, s) => s,
            ref op => panic!("not a body slot: {op:?}"),
        };
        let slots = match p {
            Penalty::Norm { slot: v, .. } => vec![slot(v)],
            Penalty::Dot { u, v, .. } => vec![slot(u), slot(v)],
        };
        Some((p, slots, reads))
    }

    #[test]
    fn sees_norm_penalties_only() {
        for yes in [
            "struct P { c: per_axis } density = sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2;",
            "struct P { c: per_axis } density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2;",
            "struct P { c: scalar } density = 3 * c * (2 - |r|)^2;",
            "struct P {} density = (|d(r, 0)| - 1) * (|d(r, 0)| - 1);",
        ] {
            let found = detect(yes, false);
            assert!(matches!(found, Some((Penalty::Norm { .. }, ..))), "{yes}");
        }
        for no in [
            "struct P { c: per_axis } density = sum(j) c[j] * (|d(r, j)| - |r|)^2;",
            "struct P {} density = (|d(r, 0)| - 1)^3;",
            "struct P {} density = |d(r, 0)| * (|d(r, 0)| - 1)^2;",
            "struct P {} density = (|d(r, 0) + r| - 1)^2;",
        ] {
            assert!(detect(no, false).is_none(), "{no}");
        }
    }

    /// Shear as the kernels evaluate it (one unordered pair, `c[j][k] + c[k][j]`) and other
    /// spellings of `c (⟨u, v⟩ − S)²`, their slots in read order however the DAG numbers
    /// them; and what is not one.
    #[test]
    fn sees_dot_penalties_in_read_order() {
        for yes in [
            "struct P { c: per_pair } density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;",
            "struct P { c: per_pair } density = sum(j, k > j) c[j][k] * (<d(s, j), d(s, k)> - <d(r, k), d(r, j)>)^2;",
            "struct P { c: scalar } density = c * (<d(r, 1), r> - 2)^2 * 3;",
            "struct P {} density = (<d(r, 0, 1), d(r, 1)> - 1) * (<d(r, 0, 1), d(r, 1)> - 1);",
        ] {
            for reverse in [false, true] {
                let found = detect(yes, reverse);
                let Some((Penalty::Dot { .. }, slots, reads)) = found else {
                    panic!("{yes}: {found:?}");
                };
                assert_eq!(slots, reads, "{yes}");
            }
        }
        for no in [
            "struct P {} density = (<d(r, 0), d(r, 0)> - 1)^2;",
            "struct P {} density = (<d(r, 0), d(s, 1)> - 1)^2;",
            "struct P {} density = (<d(r, 0), d(r, 1)> - |r|)^2;",
            "struct P {} density = (<d(r, 0), d(r, 1) + r> - 1)^2;",
            "struct P {} density = (<d(r, 0), d(r, 1)> - 1 + |r|)^2;",
            "struct P {} density = <d(r, 0), d(r, 1)> * (<d(r, 0), d(r, 1)> - 1)^2;",
        ] {
            assert!(detect(no, false).is_none(), "{no}");
        }
    }
}

//! The second variation: the linearised fluxes `δflux = (∂²ℓ/∂J²)·δJ` of a term, for a
//! direction jet `δJ` (the leaves `Jet(Body::D, slot)`).
//!
//! Rather than a forward pass over the flux DAG, the first variation
//! `g = Σ_slots ⟨∂ℓ/∂J_slot, δJ_slot⟩` is built as a DAG node from the flux plan and
//! differentiated again by the reverse pass that made the fluxes: since `δJ` does not depend
//! on `r`, `∂g/∂J = (∂²ℓ/∂J²)·δJ` exactly, with every rule, convention (norms at zero) and
//! shared subexpression of [`diff`](crate::diff) reused.
//!
//! Fluxes accumulated in a loop over an inner sum's index give a sum in `g` over a *renamed*
//! index ([`SHIFT`] above the original): the loop's adjoints read the inner sum itself (the
//! `2 c Σ_k ∂_k∂_k r` of `c |Σ_k ∂_k∂_k r|²`), and differentiating that sum again inside a
//! loop over its own index would bind one index twice.

use std::collections::HashMap;

use crate::diff::{self, Accum};
use crate::ir::{Ax, Body, Dag, Id, Op, SlotKey};
use crate::simplify;

/// What a renamed index adds to the number of the index it stands for; densities number
/// their indices below it ([`crate::check`]), and the renamed ones fit in the 64 bits of
/// [`crate::ir::Node::free`].
pub const SHIFT: u8 = 32;

/// `id` with index `from` read as index `to` (`to` free in `id`).
fn rename(dag: &mut Dag, id: Id, from: u8, to: u8, memo: &mut HashMap<Id, Id>) -> Id {
    if dag.node(id).free & (1u64 << from) == 0 {
        return id;
    }
    if let Some(&done) = memo.get(&id) {
        return done;
    }
    let ax = |a: Ax| match a {
        Ax::Var(v) if v == from => Ax::Var(to),
        a => a,
    };
    let slot = |s: SlotKey| match s {
        SlotKey::Value => SlotKey::Value,
        SlotKey::D1(a) => SlotKey::D1(ax(a)),
        SlotKey::D2(a, b) => SlotKey::D2(ax(a), ax(b)),
    };
    let mut r = |dag: &mut Dag, x: Id| rename(dag, x, from, to, memo);
    let out = match dag.op(id).clone() {
        Op::Jet(body, s) => dag.jet(body, slot(s)),
        Op::Coef(i, axes) => dag.coef(i, axes.into_iter().map(ax).collect()),
        Op::Sum(n) => {
            let def = dag.sum_def(n).clone();
            let body = r(dag, def.body);
            let cons = def
                .constraints
                .iter()
                .map(|&(rel, a)| (rel, ax(a)))
                .collect();
            dag.sum(def.var, cons, body)
        }
        Op::Add(a, b) => {
            let (a, b) = (r(dag, a), r(dag, b));
            dag.add(a, b)
        }
        Op::Sub(a, b) => {
            let (a, b) = (r(dag, a), r(dag, b));
            dag.sub(a, b)
        }
        Op::Neg(a) => {
            let a = r(dag, a);
            dag.neg(a)
        }
        Op::Mul(a, b) => {
            let (a, b) = (r(dag, a), r(dag, b));
            dag.mul(a, b)
        }
        Op::Div(a, b) => {
            let (a, b) = (r(dag, a), r(dag, b));
            dag.div(a, b)
        }
        Op::Powi(a, k) => {
            let a = r(dag, a);
            dag.powi(a, k)
        }
        Op::Pow(a, b) => {
            let (a, b) = (r(dag, a), r(dag, b));
            dag.pow(a, b)
        }
        Op::F1(f, a) => {
            let a = r(dag, a);
            dag.f1(f, a)
        }
        Op::Atan2(y, x) => {
            let (y, x) = (r(dag, y), r(dag, x));
            dag.atan2(y, x)
        }
        Op::Scale(s, v) => {
            let (s, v) = (r(dag, s), r(dag, v));
            dag.scale(s, v)
        }
        Op::Dot(a, b) => {
            let (a, b) = (r(dag, a), r(dag, b));
            dag.dot(a, b)
        }
        Op::Norm(v) => {
            let v = r(dag, v);
            dag.norm(v)
        }
        Op::NormGrad(s, v, n) => {
            let (s, v, n) = (r(dag, s), r(dag, v), r(dag, n));
            dag.norm_grad(s, v, n)
        }
        Op::Component(v, a) => {
            let v = r(dag, v);
            dag.component(v, ax(a))
        }
        Op::Basis(a, s) => {
            let s = r(dag, s);
            let shape = dag.shape(id);
            dag.basis(ax(a), s, shape)
        }
        // Leaves that depend on no index.
        Op::Const(_) | Op::Point | Op::Time | Op::Zero => id,
    };
    memo.insert(id, out);
    out
}

/// The first variation of a flux plan's density along `δJ`, as a node: each accumulated
/// adjoint dotted with the direction's slot.
fn first_variation(dag: &mut Dag, plan: &[Accum]) -> Id {
    let mut total = dag.constant(0.0);
    for a in plan {
        let part = match a {
            Accum::Slot { slot, adj } => {
                let dir = dag.jet(Body::D, *slot);
                dag.dot(*adj, dir)
            }
            Accum::Loop { sum, body } => {
                let def = dag.sum_def(*sum).clone();
                let inner = first_variation(dag, body);
                let to = def.var + SHIFT;
                let inner = rename(dag, inner, def.var, to, &mut HashMap::new());
                dag.sum(to, def.constraints, inner)
            }
        };
        total = dag.add(total, part);
    }
    total
}

/// The first variation along `δJ` and the plan that accumulates its fluxes, the linearised
/// fluxes, simplified as the fluxes are.
pub fn linearise(dag: &mut Dag, plan: &[Accum]) -> (Id, Vec<Accum>) {
    let g = first_variation(dag, plan);
    let linear = diff::flux(dag, g);
    simplify::kernel(dag, g, &linear)
}

#[cfg(test)]
mod tests {
    use crate::eval::{assignments, checked, eval, run_plan, slots, CoefValue, Env, Jet};
    use crate::expand::compile;

    /// `jet + h·dir` over every body slot.
    fn shifted(jet: &Jet, dir: &Jet, h: f64, m: usize) -> Jet {
        let mut out = jet.clone();
        let mut d = dir.clone();
        for slot in slots(m) {
            let add = d.slot_mut(&slot).clone();
            out.slot_mut(&slot)
                .iter_mut()
                .zip(add)
                .for_each(|(o, x)| *o += h * x);
        }
        out
    }

    /// Every term's linearised fluxes against central differences of its fluxes along the
    /// direction, and its first variation against central differences of its density, at
    /// random jets and directions; every assignment of the term's outer indices.
    fn check(decl: &str, m: usize, n: usize) {
        let p = checked(decl);
        let compiled = compile(p);
        let coefs: Vec<CoefValue> = p
            .coeffs
            .iter()
            .enumerate()
            .map(|(i, c)| CoefValue::sample(c.kind, m, i))
            .collect();
        let mut seed = 11u64;
        for _ in 0..3 {
            let jet = Jet::random(m, n, &mut seed);
            let rest = Jet::random(m, n, &mut seed);
            let dir = Jet::random(m, n, &mut seed);
            for ct in &compiled.terms {
                // Every assignment, the ones the term's constraints exclude too.
                for index in assignments(ct.term.outer, &[], m) {
                    let mut idx = index.clone();
                    idx.resize(64, 0);
                    fn env<'a>(
                        (m, n): (usize, usize),
                        jet: &'a Jet,
                        rest: &'a Jet,
                        dir: Option<&'a Jet>,
                        coefs: &'a [CoefValue],
                        index: &[usize],
                    ) -> Env<'a> {
                        Env {
                            m,
                            n,
                            jet,
                            rest,
                            dir,
                            coefs,
                            index: index.to_vec(),
                        }
                    }
                    let flux_at = |jet: &Jet| {
                        let mut flux = Jet::zero(m, n);
                        run_plan(
                            &ct.dag,
                            &ct.plan,
                            &mut env((m, n), jet, &rest, None, &coefs, &idx),
                            &mut flux,
                        );
                        flux
                    };
                    let density = |jet: &Jet| {
                        eval(
                            &ct.dag,
                            ct.density,
                            &mut env((m, n), jet, &rest, None, &coefs, &idx),
                        )
                        .s()
                    };
                    let mut linear = Jet::zero(m, n);
                    run_plan(
                        &ct.dag,
                        &ct.linear,
                        &mut env((m, n), &jet, &rest, Some(&dir), &coefs, &idx),
                        &mut linear,
                    );
                    let variation = eval(
                        &ct.dag,
                        ct.variation,
                        &mut env((m, n), &jet, &rest, Some(&dir), &coefs, &idx),
                    )
                    .s();
                    let h = 1e-6;
                    let (plus, minus) = (shifted(&jet, &dir, h, m), shifted(&jet, &dir, -h, m));
                    let fd = (density(&plus) - density(&minus)) / (2.0 * h);
                    assert!(
                        (fd - variation).abs() <= 1e-6 * (1.0 + fd.abs()),
                        "{}: term `{}` {index:?}: first variation {variation}, finite difference {fd}",
                        p.name,
                        ct.term.source
                    );
                    let (mut fp, mut fm) = (flux_at(&plus), flux_at(&minus));
                    for slot in slots(m) {
                        for i in 0..n {
                            let fd = (fp.slot_mut(&slot)[i] - fm.slot_mut(&slot)[i]) / (2.0 * h);
                            let got = linear.slot_mut(&slot)[i];
                            assert!(
                                (fd - got).abs() <= 1e-5 * (1.0 + fd.abs()),
                                "{}: term `{}` {index:?} slot {slot:?}[{i}]: linearised flux {got}, finite difference {fd}",
                                p.name,
                                ct.term.source
                            );
                        }
                    }
                }
            }
        }
    }

    fn decl(density: &str, coeffs: &str) -> String {
        format!("struct P {{ {coeffs} }} density = {density};")
    }

    #[test]
    fn builtins_match_finite_differences() {
        for (m, n) in [(1, 2), (2, 3), (2, 4), (3, 3)] {
            check(
                &decl(
                    "sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2",
                    "c: per_axis",
                ),
                m,
                n,
            );
            check(
                &decl("sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2", "c: per_axis"),
                m,
                n,
            );
            check(
                &decl(
                    "sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2",
                    "c: per_pair",
                ),
                m,
                n,
            );
        }
    }

    #[test]
    fn inner_sums_and_functions_match_finite_differences() {
        for (m, n) in [(1, 3), (2, 3), (3, 2)] {
            check(&decl("c * |sum(j) d(r, j, j)|^2", "c: scalar"), m, n);
            check(
                &decl(
                    "sum(j) c[j] * |sum(k != j) d(r, j, k) * <d(r, k), d(r, j)>|^2",
                    "c: per_axis",
                ),
                m,
                n,
            );
            check(
                &decl(
                    "sqrt(1 + (sum(j) sum(k <= j) <d(r, j, k), d(r, k, j)>)^2) + sum(j) |d(r, j)|^3 * sum(k) q[k]",
                    "",
                ),
                m,
                n,
            );
        }
        check(
            &decl(
                "sqrt(1 + |r|^2) + exp(-|d(r, 0)|) + ln(2 + sin(t) * r[0]^2) + tanh(<r, s>) \
                 + atan2(r[1], r[0] + 3) + cos(r[0]) * tan(0.3 * r[1]) + |r|^1.5 \
                 + (2 + r[0]^2)^(r[1]) - 1 / (2 + |r - s|^2) + k * r[0]^-2 * |d(r, 0) * 2 - r / (1 + t * t)|",
                "k: field",
            ),
            2,
            2,
        );
    }

    /// The Jacobi operator of stretch, as text, names the direction.
    #[test]
    fn the_linearised_operator_reads_the_direction() {
        let p = checked(&decl(
            "sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2",
            "c: per_axis",
        ));
        let c = compile(p);
        assert!(
            c.linearised.starts_with("(δ²E/δr²) δr = "),
            "{}",
            c.linearised
        );
        assert!(c.linearised.contains("∂_j δr"), "{}", c.linearised);
        assert!(
            c.linearised_latex.contains("\\delta r"),
            "{}",
            c.linearised_latex
        );
        assert!(!c.euler_lagrange.contains("δr)"), "{}", c.euler_lagrange);
    }
}

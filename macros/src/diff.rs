//! Symbolic reverse-mode differentiation on the [`Dag`]: the adjoint of every node is itself
//! a DAG node (vector adjoints are vector nodes).
//!
//! Each distinct jet entry of `r` the density spells (`d(r, j, k)` and `d(r, k, j)` are two)
//! is an independent variable; the generated kernel adds each one's adjoint into the matching
//! flux entry, so entries that coincide at run time (`k == j`) get the sum, as the chain rule
//! wants. An inner sum is a leaf of the DAG around it: its adjoint seeds the reverse pass of
//! its body, which the kernel runs in a loop over the sum's index.

use std::collections::BTreeMap;

use crate::ir::{Dag, Fn1, Id, Op, SlotKey};

/// What the flux kernel does with the adjoints of one DAG.
#[derive(Clone, Debug, PartialEq)]
pub enum Accum {
    /// `flux.<slot> += adj`.
    Slot { slot: SlotKey, adj: Id },
    /// For every value of inner sum `sum`'s index: run `body`.
    Loop { sum: u32, body: Vec<Accum> },
}

/// The flux plan of a density node: the accumulations of `∂root/∂(every slot of r)`.
pub fn flux(dag: &mut Dag, root: Id) -> Vec<Accum> {
    let one = dag.constant(1.0);
    plan(dag, root, one)
}

fn plan(dag: &mut Dag, root: Id, seed: Id) -> Vec<Accum> {
    let mut out = Vec::new();
    for (leaf, adj) in reverse(dag, root, seed) {
        match *dag.op(leaf) {
            Op::Jet(_, slot) => out.push(Accum::Slot { slot, adj }),
            Op::Sum(n) => {
                let body = dag.sum_def(n).body;
                let inner = plan(dag, body, adj);
                if !inner.is_empty() {
                    out.push(Accum::Loop {
                        sum: n,
                        body: inner,
                    });
                }
            }
            _ => unreachable!("only jets and sums are leaves"),
        }
    }
    out
}

/// Adjoints of the leaves of `root` (jet entries of `r`, and inner sums that depend on `r`)
/// for the seed adjoint `seed` of `root`, in ascending leaf order. Zero adjoints are dropped.
pub fn reverse(dag: &mut Dag, root: Id, seed: Id) -> Vec<(Id, Id)> {
    let mut adj: BTreeMap<Id, Id> = BTreeMap::new();
    if !dag.node(root).dep {
        return Vec::new();
    }
    adj.insert(root, seed);
    let order = dag.reachable(&[root]);
    let mut leaves = Vec::new();
    for &n in order.iter().rev() {
        let Some(&g) = adj.get(&n) else { continue };
        if dag.is_zero(g) {
            continue;
        }
        let node = dag.node(n).clone();
        if !node.dep {
            continue;
        }
        let mut acc = |dag: &mut Dag, child: Id, contribution: Id| {
            if !dag.node(child).dep {
                return;
            }
            let total = match adj.get(&child) {
                Some(&prev) => dag.add(prev, contribution),
                None => contribution,
            };
            adj.insert(child, total);
        };
        match node.op {
            Op::Jet(..) | Op::Sum(_) => leaves.push((n, g)),
            Op::Const(_) | Op::Point | Op::Time | Op::Coef(..) | Op::Zero => {}
            Op::Add(a, b) => {
                acc(dag, a, g);
                acc(dag, b, g);
            }
            Op::Sub(a, b) => {
                acc(dag, a, g);
                let ng = dag.neg(g);
                acc(dag, b, ng);
            }
            Op::Neg(a) => {
                let ng = dag.neg(g);
                acc(dag, a, ng);
            }
            Op::Mul(a, b) => {
                let ga = dag.mul(g, b);
                acc(dag, a, ga);
                let gb = dag.mul(g, a);
                acc(dag, b, gb);
            }
            Op::Div(a, b) => {
                // d(a/b) = da / b - (a/b) db / b
                let ga = dag.div(g, b);
                acc(dag, a, ga);
                let gn = dag.mul(g, n);
                let q = dag.div(gn, b);
                let gb = dag.neg(q);
                acc(dag, b, gb);
            }
            Op::Powi(a, k) => {
                let k1 = dag.constant(f64::from(k));
                // `a^(k-1)`; at `k = i32::MIN`, where `k - 1` does not fit, `a^k / a`.
                let p = match k.checked_sub(1) {
                    Some(k) => dag.powi(a, k),
                    None => dag.div(n, a),
                };
                let kp = dag.mul(k1, p);
                let ga = dag.mul(g, kp);
                acc(dag, a, ga);
            }
            Op::Pow(a, b) => {
                // d(a^b) = b a^(b-1) da + ln(a) a^b db
                let one = dag.constant(1.0);
                let bm1 = dag.sub(b, one);
                let p = dag.pow(a, bm1);
                let bp = dag.mul(b, p);
                let ga = dag.mul(g, bp);
                acc(dag, a, ga);
                if dag.node(b).dep {
                    let ln = dag.f1(Fn1::Ln, a);
                    let ln_n = dag.mul(ln, n);
                    let gb = dag.mul(g, ln_n);
                    acc(dag, b, gb);
                }
            }
            Op::F1(f, a) => {
                let d = derivative1(dag, f, a, n);
                let ga = dag.mul(g, d);
                acc(dag, a, ga);
            }
            Op::Atan2(y, x) => {
                // d atan2(y, x) = (x dy - y dx) / (x² + y²), and 0 at the origin.
                let xx = dag.mul(x, x);
                let yy = dag.mul(y, y);
                let r2 = dag.add(xx, yy);
                let inv = dag.f1(Fn1::RecipOrZero, r2);
                let gi = dag.mul(g, inv);
                let gy = dag.mul(gi, x);
                acc(dag, y, gy);
                let gx0 = dag.mul(gi, y);
                let gx = dag.neg(gx0);
                acc(dag, x, gx);
            }
            Op::Scale(s, v) => {
                let gs = dag.dot(g, v);
                acc(dag, s, gs);
                let gv = dag.scale(s, g);
                acc(dag, v, gv);
            }
            Op::Dot(a, b) => {
                let ga = dag.scale(g, b);
                acc(dag, a, ga);
                let gb = dag.scale(g, a);
                acc(dag, b, gb);
            }
            Op::Norm(v) => {
                let gv = dag.norm_grad(g, v, n);
                acc(dag, v, gv);
            }
            Op::NormGrad(s, v, m) => {
                // n = s v / m with m = |v| as an independent input: a second-order rule.
                let inv = dag.f1(Fn1::RecipOrZero, m);
                let gv_dot = dag.dot(g, v);
                let gs = dag.mul(gv_dot, inv);
                acc(dag, s, gs);
                let si = dag.mul(s, inv);
                let gv = dag.scale(si, g);
                acc(dag, v, gv);
                let inv2 = dag.mul(inv, inv);
                let t = dag.mul(s, inv2);
                let gm0 = dag.mul(t, gv_dot);
                let gm = dag.neg(gm0);
                acc(dag, m, gm);
            }
            Op::Component(v, ax) => {
                let shape = dag.shape(v);
                let gv = dag.basis(ax, g, shape);
                acc(dag, v, gv);
            }
            Op::Basis(ax, s) => {
                let gs = dag.component(g, ax);
                acc(dag, s, gs);
            }
        }
    }
    leaves.sort_unstable();
    leaves
}

/// `f'(a)` as a node, given `n = f(a)`; singular points follow the documented conventions.
fn derivative1(dag: &mut Dag, f: Fn1, a: Id, n: Id) -> Id {
    match f {
        Fn1::Sqrt => {
            // 1 / (2 sqrt(a)), and 0 at a = 0.
            let half = dag.constant(0.5);
            let inv = dag.f1(Fn1::RecipOrZero, n);
            dag.mul(half, inv)
        }
        Fn1::Exp => n,
        Fn1::Ln => {
            let one = dag.constant(1.0);
            dag.div(one, a)
        }
        Fn1::Sin => dag.f1(Fn1::Cos, a),
        Fn1::Cos => {
            let s = dag.f1(Fn1::Sin, a);
            dag.neg(s)
        }
        Fn1::Tan => {
            let one = dag.constant(1.0);
            let nn = dag.mul(n, n);
            dag.add(one, nn)
        }
        Fn1::Tanh => {
            let one = dag.constant(1.0);
            let nn = dag.mul(n, n);
            dag.sub(one, nn)
        }
        Fn1::Abs => dag.f1(Fn1::Sign, a),
        Fn1::Sign => dag.constant(0.0),
        Fn1::RecipOrZero => {
            let nn = dag.mul(n, n);
            dag.neg(nn)
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::eval::{assignments, checked, eval, run_plan, slots, CoefValue, Env, Jet};
    use crate::expand::compile;

    /// Checks every term's flux plan against central differences of its density, at a few
    /// random jets, for dimensions `m`, `n`.
    fn check_against_fd(decl: &str, m: usize, n: usize) {
        let p = checked(decl);
        let compiled = compile(p);
        let coefs: Vec<CoefValue> = p
            .coeffs
            .iter()
            .enumerate()
            .map(|(i, c)| CoefValue::sample(c.kind, m, i))
            .collect();
        let mut seed = 7u64;
        for _ in 0..3 {
            let jet = Jet::random(m, n, &mut seed);
            let rest = Jet::random(m, n, &mut seed);
            for ct in &compiled.terms {
                for index in assignments(ct.term.outer, &ct.term.constraints, m) {
                    let mut idx = index.clone();
                    idx.resize(64, 0);
                    let density = |jet: &Jet| {
                        let mut env = Env {
                            m,
                            n,
                            jet,
                            rest: &rest,
                            dir: None,
                            coefs: &coefs,
                            index: idx.clone(),
                        };
                        eval(&ct.dag, ct.density, &mut env).s()
                    };
                    let mut flux = Jet::zero(m, n);
                    let mut env = Env {
                        m,
                        n,
                        jet: &jet,
                        rest: &rest,
                        dir: None,
                        coefs: &coefs,
                        index: idx.clone(),
                    };
                    run_plan(&ct.dag, &ct.plan, &mut env, &mut flux);
                    for slot in &slots(m) {
                        for i in 0..n {
                            let h = 1e-6;
                            let mut plus = jet.clone();
                            plus.slot_mut(slot)[i] += h;
                            let mut minus = jet.clone();
                            minus.slot_mut(slot)[i] -= h;
                            let fd = (density(&plus) - density(&minus)) / (2.0 * h);
                            let got = flux.slot_mut(slot)[i];
                            assert!(
                                (fd - got).abs() <= 1e-6 * (1.0 + fd.abs()),
                                "{}: term `{}` index {index:?} slot {slot:?}[{i}]: flux {got}, finite difference {fd}",
                                p.name,
                                ct.term.source,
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
        for (m, n) in [(1, 2), (2, 3), (3, 3)] {
            check_against_fd(
                &decl(
                    "sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2",
                    "c: per_axis",
                ),
                m,
                n,
            );
            check_against_fd(
                &decl("sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2", "c: per_axis"),
                m,
                n,
            );
            check_against_fd(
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
    fn inner_sums_match_finite_differences() {
        for (m, n) in [(1, 3), (2, 3), (3, 2)] {
            // Laplacian bending.
            check_against_fd(&decl("c * |sum(j) d(r, j, j)|^2", "c: scalar"), m, n);
            // An inner sum next to an outer one, with a constraint on the outer index.
            check_against_fd(
                &decl(
                    "sum(j) c[j] * |sum(k != j) d(r, j, k) * <d(r, k), d(r, j)>|^2",
                    "c: per_axis",
                ),
                m,
                n,
            );
            // Nested inner sums, and a sum of scalars.
            check_against_fd(
                &decl(
                    "sqrt(1 + (sum(j) sum(k <= j) <d(r, j, k), d(r, k, j)>)^2) + sum(j) |d(r, j)|^3 * sum(k) q[k]",
                    "",
                ),
                m,
                n,
            );
        }
    }

    #[test]
    fn scalar_functions_match_finite_differences() {
        check_against_fd(
            &decl(
                "sqrt(1 + |r|^2) + exp(-|d(r, 0)|) + ln(2 + sin(t) * r[0]^2) + tanh(<r, s>) \
                 + atan2(r[1], r[0] + 3) + abs(r[1]) + cos(r[0]) * tan(0.3 * r[1]) + |r|^1.5 \
                 + (2 + r[0]^2)^(r[1]) - 1 / (2 + |r - s|^2) + k * r[0]^-2 * |d(r, 0) * 2 - r / (1 + t * t)|",
                "k: field",
            ),
            2,
            2,
        );
    }

    #[test]
    fn norms_at_zero_have_zero_gradient() {
        let p = checked("struct P { c: per_axis } density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2 + sqrt(|r|^2) + abs(r[0]);");
        let compiled = compile(p);
        let coefs = vec![CoefValue::sample(crate::typed::CoefKind::PerAxis, 2, 0)];
        let jet = Jet::zero(2, 3);
        let mut seed = 3;
        let rest = Jet::random(2, 3, &mut seed);
        for ct in &compiled.terms {
            for index in assignments(ct.term.outer, &ct.term.constraints, 2) {
                let mut idx = index.clone();
                idx.resize(64, 0);
                let mut env = Env {
                    m: 2,
                    n: 3,
                    jet: &jet,
                    rest: &rest,
                    dir: None,
                    coefs: &coefs,
                    index: idx,
                };
                let mut flux = Jet::zero(2, 3);
                run_plan(&ct.dag, &ct.plan, &mut env, &mut flux);
                let all = flux
                    .r
                    .iter()
                    .chain(flux.d1.iter().flatten())
                    .chain(flux.d2.iter().flatten().flatten());
                for x in all {
                    assert_eq!(*x, 0.0);
                }
            }
        }
    }

    /// Folded exponents reach `i32::MIN` (`64^5 · −2`), whose `k − 1` does not fit: the flux
    /// is still `k x^(k−1)`.
    #[test]
    fn extreme_exponents_differentiate_exactly() {
        let p = checked(
            "struct P {} density = ((((((r[0])^64)^64)^64)^64)^64)^-2 + (r[1]^-2147483647)^2;",
        );
        let compiled = compile(p);
        let mut jet = Jet::zero(1, 2);
        let (x, y) = (1.0 + 2e-8, 1.0 + 1e-9);
        jet.r = vec![x, y];
        let rest = Jet::zero(1, 2);
        let mut flux = Jet::zero(1, 2);
        for ct in &compiled.terms {
            let mut env = Env {
                m: 1,
                n: 2,
                jet: &jet,
                rest: &rest,
                dir: None,
                coefs: &[],
                index: vec![0; 64],
            };
            run_plan(&ct.dag, &ct.plan, &mut env, &mut flux);
        }
        // `x^k` with `k = −2^31`, and `(y^l)^2` with `2l` past `i32::MIN`.
        let (k, l) = (f64::from(i32::MIN), -f64::from(i32::MAX));
        let want = [k * x.powf(k - 1.0), 2.0 * l * y.powf(2.0 * l - 1.0)];
        for (got, want) in flux.r.iter().zip(want) {
            assert!(want.is_finite() && want != 0.0);
            // `powi` by squaring loses about `k ε` relative; a wrong exponent is off by far more.
            assert!((got - want).abs() <= 1e-6 * want.abs(), "{got} vs {want}");
        }
    }

    #[test]
    fn each_spelling_of_a_slot_is_its_own_variable() {
        // d(r, j, k) and d(r, k, j) are separate entries of the flux.
        let p = checked("struct P {} density = sum(j, k != j) <d(r, j, k), d(r, k, j)>;");
        let compiled = compile(p);
        assert_eq!(compiled.terms[0].plan.len(), 2);
        check_against_fd(
            "struct P {} density = sum(j, k) <d(r, j, k), d(r, k, j)>;",
            2,
            2,
        );
    }
}

//! A small interpreter of the DAG and of flux plans, for tests: it runs what the emitted code
//! would run, in f64 over plain vectors, so derivatives can be checked against finite
//! differences without compiling generated code.

use crate::diff::Accum;
use crate::ir::{Ax, Body, Dag, Id, Op, Rel, SlotKey};
use crate::typed::{CoefKind, Potential};

#[derive(Clone, Debug)]
pub struct Jet {
    pub q: Vec<f64>,
    pub t: f64,
    pub r: Vec<f64>,
    pub d1: Vec<Vec<f64>>,
    pub d2: Vec<Vec<Vec<f64>>>,
}

impl Jet {
    pub fn zero(m: usize, n: usize) -> Self {
        Jet {
            q: vec![0.0; m],
            t: 0.0,
            r: vec![0.0; n],
            d1: vec![vec![0.0; n]; m],
            d2: vec![vec![vec![0.0; n]; m]; m],
        }
    }

    /// A pseudo-random jet (deterministic in `seed`).
    pub fn random(m: usize, n: usize, seed: &mut u64) -> Self {
        let mut next = || {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut j = Jet::zero(m, n);
        j.t = next();
        j.q.iter_mut().for_each(|x| *x = next());
        j.r.iter_mut().for_each(|x| *x = next());
        j.d1.iter_mut().flatten().for_each(|x| *x = next());
        j.d2.iter_mut()
            .flatten()
            .flatten()
            .for_each(|x| *x = next());
        j
    }

    pub fn slot_mut(&mut self, slot: &SlotAt) -> &mut Vec<f64> {
        match *slot {
            SlotAt::Value => &mut self.r,
            SlotAt::D1(a) => &mut self.d1[a],
            SlotAt::D2(a, b) => &mut self.d2[a][b],
        }
    }
}

/// A slot with its axes resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum SlotAt {
    Value,
    D1(usize),
    D2(usize, usize),
}

#[derive(Clone, Debug)]
pub enum CoefValue {
    Scalar(f64),
    PerAxis(Vec<f64>),
    PerPair(Vec<Vec<f64>>),
    /// A field, as `f(q) = a + <b, q>`.
    Field(f64, Vec<f64>),
}

impl CoefValue {
    pub fn sample(kind: CoefKind, m: usize, i: usize) -> Self {
        let base = 0.5 + i as f64 * 0.25;
        match kind {
            CoefKind::Scalar => CoefValue::Scalar(base),
            CoefKind::PerAxis => CoefValue::PerAxis((0..m).map(|a| base + a as f64).collect()),
            CoefKind::PerPair => CoefValue::PerPair(
                (0..m)
                    .map(|a| (0..m).map(|b| base + (a * m + b) as f64 * 0.5).collect())
                    .collect(),
            ),
            CoefKind::Field => CoefValue::Field(base, (0..m).map(|a| 0.1 * a as f64).collect()),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Val {
    S(f64),
    V(Vec<f64>),
}

impl Val {
    pub fn s(&self) -> f64 {
        match self {
            Val::S(x) => *x,
            Val::V(_) => panic!("expected a scalar"),
        }
    }

    pub fn v(&self) -> &[f64] {
        match self {
            Val::V(v) => v,
            Val::S(_) => panic!("expected a vector"),
        }
    }
}

pub struct Env<'a> {
    pub m: usize,
    pub n: usize,
    pub jet: &'a Jet,
    pub rest: &'a Jet,
    /// The direction `δJ` of a linearised plan; `None` for densities and fluxes.
    pub dir: Option<&'a Jet>,
    pub coefs: &'a [CoefValue],
    /// Value of every sum index, by number.
    pub index: Vec<usize>,
}

impl Env<'_> {
    fn axis(&self, ax: Ax) -> usize {
        match ax {
            Ax::Var(v) => self.index[v as usize],
            Ax::Fixed(a) => a as usize,
        }
    }

    pub fn resolve(&self, slot: SlotKey) -> SlotAt {
        match slot {
            SlotKey::Value => SlotAt::Value,
            SlotKey::D1(a) => SlotAt::D1(self.axis(a)),
            SlotKey::D2(a, b) => SlotAt::D2(self.axis(a), self.axis(b)),
        }
    }

    fn holds(&self, var: u8, constraints: &[(Rel, Ax)]) -> bool {
        let me = self.index[var as usize];
        constraints.iter().all(|(rel, other)| {
            let o = self.axis(*other);
            match rel {
                Rel::Ne => me != o,
                Rel::Lt => me < o,
                Rel::Le => me <= o,
                Rel::Gt => me > o,
                Rel::Ge => me >= o,
            }
        })
    }
}

pub fn eval(dag: &Dag, id: Id, env: &mut Env) -> Val {
    use Val::{S, V};
    let sc = |dag: &Dag, id: Id, env: &mut Env| eval(dag, id, env).s();
    let ve = |dag: &Dag, id: Id, env: &mut Env| eval(dag, id, env).v().to_vec();
    match dag.op(id).clone() {
        Op::Const(bits) => S(f64::from_bits(bits)),
        Op::Jet(body, slot) => {
            let jet = match body {
                Body::R => env.jet,
                Body::S => env.rest,
                Body::D => env.dir.expect("a direction jet for a linearised plan"),
            };
            V(match env.resolve(slot) {
                SlotAt::Value => jet.r.clone(),
                SlotAt::D1(a) => jet.d1[a].clone(),
                SlotAt::D2(a, b) => jet.d2[a][b].clone(),
            })
        }
        Op::Point => V(env.jet.q.clone()),
        Op::Time => S(env.jet.t),
        Op::Coef(i, axes) => S(match &env.coefs[i as usize] {
            CoefValue::Scalar(x) => *x,
            CoefValue::PerAxis(v) => v[env.axis(axes[0])],
            CoefValue::PerPair(v) => v[env.axis(axes[0])][env.axis(axes[1])],
            CoefValue::Field(a, b) => a + b.iter().zip(&env.jet.q).map(|(x, y)| x * y).sum::<f64>(),
        }),
        Op::Sum(n) => {
            let def = dag.sum_def(n).clone();
            let mut acc: Option<Val> = None;
            let saved = env.index[def.var as usize];
            for k in 0..env.m {
                env.index[def.var as usize] = k;
                if !env.holds(def.var, &def.constraints) {
                    continue;
                }
                let x = eval(dag, def.body, env);
                acc = Some(match (acc, x) {
                    (None, x) => x,
                    (Some(S(a)), S(b)) => S(a + b),
                    (Some(V(a)), V(b)) => V(a.iter().zip(&b).map(|(x, y)| x + y).collect()),
                    _ => panic!("mixed sum"),
                });
            }
            env.index[def.var as usize] = saved;
            acc.unwrap_or_else(|| match dag.shape(id) {
                crate::ir::Shape::Scalar => S(0.0),
                crate::ir::Shape::Vector(s) => V(vec![0.0; env.dim(s)]),
            })
        }
        Op::Zero => match dag.shape(id) {
            crate::ir::Shape::Vector(s) => V(vec![0.0; env.dim(s)]),
            crate::ir::Shape::Scalar => S(0.0),
        },
        Op::Add(a, b) => match (eval(dag, a, env), eval(dag, b, env)) {
            (S(x), S(y)) => S(x + y),
            (V(x), V(y)) => V(x.iter().zip(&y).map(|(p, q)| p + q).collect()),
            _ => panic!("mixed add"),
        },
        Op::Sub(a, b) => match (eval(dag, a, env), eval(dag, b, env)) {
            (S(x), S(y)) => S(x - y),
            (V(x), V(y)) => V(x.iter().zip(&y).map(|(p, q)| p - q).collect()),
            _ => panic!("mixed sub"),
        },
        Op::Neg(a) => match eval(dag, a, env) {
            S(x) => S(-x),
            V(x) => V(x.iter().map(|p| -p).collect()),
        },
        Op::Mul(a, b) => S(sc(dag, a, env) * sc(dag, b, env)),
        Op::Div(a, b) => S(sc(dag, a, env) / sc(dag, b, env)),
        Op::Powi(a, k) => S(sc(dag, a, env).powi(k)),
        Op::Pow(a, b) => S(sc(dag, a, env).powf(sc(dag, b, env))),
        Op::F1(f, a) => S(f.eval(sc(dag, a, env))),
        Op::Atan2(y, x) => S(sc(dag, y, env).atan2(sc(dag, x, env))),
        Op::Scale(s, v) => {
            let s = sc(dag, s, env);
            V(ve(dag, v, env).iter().map(|x| s * x).collect())
        }
        Op::Dot(a, b) => {
            let (a, b) = (ve(dag, a, env), ve(dag, b, env));
            S(a.iter().zip(&b).map(|(x, y)| x * y).sum())
        }
        Op::Norm(v) => S(ve(dag, v, env).iter().map(|x| x * x).sum::<f64>().sqrt()),
        Op::NormGrad(s, v, n) => {
            let (s, v, n) = (sc(dag, s, env), ve(dag, v, env), sc(dag, n, env));
            if n > 0.0 {
                V(v.iter().map(|x| s * x / n).collect())
            } else {
                V(vec![0.0; v.len()])
            }
        }
        Op::Component(v, ax) => {
            let i = env.axis(ax);
            S(ve(dag, v, env)[i])
        }
        Op::Basis(ax, s) => {
            let i = env.axis(ax);
            let s = sc(dag, s, env);
            let crate::ir::Shape::Vector(space) = dag.shape(id) else {
                panic!("basis of a scalar")
            };
            let mut v = vec![0.0; env.dim(space)];
            v[i] = s;
            V(v)
        }
    }
}

impl Env<'_> {
    fn dim(&self, s: crate::ir::Space) -> usize {
        match s {
            crate::ir::Space::N => self.n,
            crate::ir::Space::M => self.m,
        }
    }
}

/// Runs a flux plan, adding into `flux` as the emitted kernel does.
pub fn run_plan(dag: &Dag, plan: &[Accum], env: &mut Env, flux: &mut Jet) {
    for a in plan {
        match a {
            Accum::Slot { slot, adj } => {
                let at = env.resolve(*slot);
                let g = eval(dag, *adj, env);
                for (f, x) in flux.slot_mut(&at).iter_mut().zip(g.v()) {
                    *f += x;
                }
            }
            Accum::Loop { sum, body } => {
                let def = dag.sum_def(*sum).clone();
                let saved = env.index[def.var as usize];
                for k in 0..env.m {
                    env.index[def.var as usize] = k;
                    if env.holds(def.var, &def.constraints) {
                        run_plan(dag, body, env, flux);
                    }
                }
                env.index[def.var as usize] = saved;
            }
        }
    }
}

/// The first potential of a declaration, checked (leaked: tests hold it for their run).
pub fn checked(src: &str) -> &'static Potential {
    let tokens: proc_macro2::TokenStream = src.parse().expect("tokens");
    let ast = crate::parse::parse(tokens).expect("parses");
    let mut ps = crate::check::check(&ast).unwrap_or_else(|e| panic!("{e}"));
    Box::leak(Box::new(ps.remove(0)))
}

/// Every assignment of a term's outer indices that satisfies its constraints.
pub fn assignments(outer: u8, constraints: &[(u8, Rel, u8)], m: usize) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = vec![vec![]];
    for level in 0..outer {
        let mut next = Vec::new();
        for prefix in &out {
            for a in 0..m {
                let ok = constraints.iter().filter(|c| c.0 == level).all(|c| {
                    let o = prefix[c.2 as usize];
                    match c.1 {
                        Rel::Ne => a != o,
                        Rel::Lt => a < o,
                        Rel::Le => a <= o,
                        Rel::Gt => a > o,
                        Rel::Ge => a >= o,
                    }
                });
                if ok {
                    let mut p = prefix.clone();
                    p.push(a);
                    next.push(p);
                }
            }
        }
        out = next;
    }
    out
}

/// Every slot of a jet in `m` axes: the value, each first and each second derivative (both
/// spellings of a mixed one).
pub fn slots(m: usize) -> Vec<SlotAt> {
    let mut out = vec![SlotAt::Value];
    for a in 0..m {
        out.push(SlotAt::D1(a));
        for b in 0..m {
            out.push(SlotAt::D2(a, b));
        }
    }
    out
}

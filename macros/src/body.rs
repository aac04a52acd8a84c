//! Kernel bodies: DAG nodes to straight-line Rust, one `let` per node in topological order,
//! with inner sums as loops.
//!
//! Code is built in a stack of frames: the function body, then one frame per open loop over
//! an inner-sum index. A node is emitted once, into the innermost frame whose index it depends
//! on, so loop-invariant nodes are hoisted out of every loop they do not depend on, and
//! everything shared between the density and the fluxes is computed once.

use std::collections::HashMap;

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote, ToTokens};

use crate::diff::Accum;
use crate::flux_parts::{flux_parts, Part};
use crate::ir::{Ax, Body, Dag, Fn1, Id, Op, Rel, Shape, SlotKey, Space};
use crate::rest_cache::RestCache;
use crate::typed::{CoefKind, Term};

struct Frame {
    /// The loop index, or `None` for the function body.
    var: Option<u8>,
    stmts: Vec<TokenStream>,
    names: HashMap<Id, TokenStream>,
}

impl Frame {
    fn new(var: Option<u8>) -> Self {
        Frame {
            var,
            stmts: Vec::new(),
            names: HashMap::new(),
        }
    }
}

pub struct Gen<'a> {
    dag: &'a Dag,
    coeffs: &'a [(Ident, CoefKind)],
    index_names: &'a [String],
    frames: Vec<Frame>,
    next: usize,
    /// Where slots are read from in a block kernel; `None` for the per-site kernels.
    block: Option<Block>,
}

/// The per-site body of a block kernel, at site `i`: component `c` of body slot `k` is
/// `r{k}[c][i]`, of its direction (in a linearised kernel) `d{k}[c][i]`, of rest slot `k`
/// `s{k}[c][i]`; the flux of body slot `k` is added into the
/// local `a{k}`, which the kernel loads from and stores to the flux rows `f{k}`.
struct Block {
    reads: Vec<SlotKey>,
    rest: Vec<SlotKey>,
    /// Nodes read from the rest cache instead of computed, with the expression that reads
    /// them at site `i`.
    cached: HashMap<Id, TokenStream>,
}

/// The identifier of sum index `var`.
pub fn index_ident(names: &[String], var: u8) -> Ident {
    let name = names.get(var as usize).map_or("i", String::as_str);
    format_ident!("ix_{}_{}", name, var)
}

/// The identifier of slot `k`'s rows in a block kernel: `r` body values, `d` directions, `s`
/// rest values, `f` fluxes, `a` the flux accumulator at one site, `cs` cached scalars, `cv`
/// cached vectors.
pub fn block_row(kind: &str, k: usize) -> Ident {
    format_ident!("{}{}", kind, k)
}

impl<'a> Gen<'a> {
    pub fn new(dag: &'a Dag, coeffs: &'a [(Ident, CoefKind)], term: &'a Term) -> Self {
        Gen {
            dag,
            coeffs,
            index_names: &term.index_names,
            frames: vec![Frame::new(None)],
            next: 0,
            block: None,
        }
    }

    /// A generator for the per-site body of a block kernel: slots are read from rows of
    /// values at site `i` (see [`Block`]) instead of from jets, and the nodes of `cache` from
    /// its rows, so nothing below them is computed.
    pub fn new_block(
        dag: &'a Dag,
        coeffs: &'a [(Ident, CoefKind)],
        term: &'a Term,
        cache: Option<&RestCache>,
    ) -> Self {
        let mut cached = HashMap::new();
        if let Some(cache) = cache {
            for (k, &id) in cache.scalars.iter().enumerate() {
                let row = block_row("cs", k);
                cached.insert(id, quote!(#row[i]));
            }
            for (k, &id) in cache.vectors.iter().enumerate() {
                let row = block_row("cv", k);
                cached.insert(id, quote!(::core::array::from_fn(|c| #row[c][i])));
            }
        }
        let mut g = Self::new(dag, coeffs, term);
        g.block = Some(Block {
            reads: term.reads(Body::R),
            rest: term.reads(Body::S),
            cached,
        });
        g
    }

    /// The statements emitted so far into the function body.
    pub fn finish(mut self) -> Vec<TokenStream> {
        std::mem::take(&mut self.frames[0].stmts)
    }

    fn index(&self, ax: Ax) -> TokenStream {
        match ax {
            Ax::Var(v) => index_ident(self.index_names, v).into_token_stream(),
            Ax::Fixed(a) => Literal::usize_unsuffixed(a as usize).into_token_stream(),
        }
    }

    fn fresh(&mut self) -> Ident {
        let id = format_ident!("x{}", self.next);
        self.next += 1;
        id
    }

    fn ty(shape: Shape) -> TokenStream {
        match shape {
            Shape::Scalar => quote!(T),
            Shape::Vector(Space::N) => quote!([T; N]),
            Shape::Vector(Space::M) => quote!([T; M]),
        }
    }

    /// The frame a node belongs in: the innermost loop over an index it depends on.
    fn target(&self, id: Id) -> usize {
        let free = self.dag.node(id).free;
        (0..self.frames.len())
            .rev()
            .find(|&f| matches!(self.frames[f].var, Some(v) if free & (1u64 << v) != 0))
            .unwrap_or(0)
    }

    /// An expression for the value of `id`, emitting the `let`s it needs.
    pub fn value(&mut self, id: Id) -> TokenStream {
        if let Op::Const(bits) = *self.dag.op(id) {
            let x = f64::from_bits(bits);
            if x == 0.0 {
                return quote!(T::ZERO);
            } else if x == 1.0 {
                return quote!(T::ONE);
            } else if x == 2.0 {
                return quote!(T::TWO);
            } else if x == 0.5 {
                return quote!(T::HALF);
            }
        }
        let t = self.target(id);
        if let Some(name) = self.frames[t].names.get(&id) {
            return name.clone();
        }
        if let Op::Sum(n) = *self.dag.op(id) {
            return self.sum(id, n, t);
        }
        let expr = self.expr(id);
        let name = self.fresh();
        let ty = Self::ty(self.dag.shape(id));
        // Children may have opened or closed frames; `t` is still the right index since
        // frames are restored after every loop.
        self.frames[t].stmts.push(quote!(let #name: #ty = #expr;));
        let tokens = name.into_token_stream();
        self.frames[t].names.insert(id, tokens.clone());
        tokens
    }

    /// Slot `slot` of the body (`R`) or rest shape (`S`), or its flux (`flux`).
    fn slot_of(&self, body: Body, slot: SlotKey, flux: bool) -> TokenStream {
        if let Some(b) = &self.block {
            let list = if body == Body::S { &b.rest } else { &b.reads };
            // The lists are the term's own slots, so every slot is found; an unknown one
            // would be a defect of the generator, reported rather than panicked on.
            let Some(k) = list.iter().position(|x| *x == slot) else {
                return quote!(::core::compile_error!(
                    "frechet: a block kernel reads a slot its term does not list"
                ));
            };
            return match (body, flux) {
                (_, true) => block_row("a", k).into_token_stream(),
                (Body::R, false) => {
                    let row = block_row("r", k);
                    quote!(::frechet::SlotRows::<T, N>::at(&#row, i))
                }
                (Body::S, false) => {
                    let row = block_row("s", k);
                    quote!(::core::array::from_fn(|c| #row[c][i]))
                }
                // A direction slot is read `k` of the direction rows (linearised kernels).
                (Body::D, false) => {
                    let row = block_row("d", k);
                    quote!(::frechet::SlotRows::<T, N>::at(&#row, i))
                }
            };
        }
        let jet = match (body, flux) {
            (_, true) => quote!(flux),
            (Body::R, false) => quote!(jet),
            (Body::S, false) => quote!(rest),
            (Body::D, false) => quote!(dir),
        };
        self.slot(jet, slot)
    }

    fn slot(&self, jet: TokenStream, slot: SlotKey) -> TokenStream {
        match slot {
            SlotKey::Value => quote!(#jet.r),
            SlotKey::D1(a) => {
                let a = self.index(a);
                quote!(#jet.d1[#a])
            }
            SlotKey::D2(a, b) => {
                let (a, b) = (self.index(a), self.index(b));
                quote!(#jet.d2[#a][#b])
            }
        }
    }

    fn expr(&mut self, id: Id) -> TokenStream {
        if let Some(read) = self.block.as_ref().and_then(|b| b.cached.get(&id)) {
            return read.clone();
        }
        let shape = self.dag.shape(id);
        let k = quote!(::frechet::kernel);
        let real = quote!(<T as ::frechet::Real>);
        let vector = matches!(shape, Shape::Vector(_));
        match self.dag.op(id).clone() {
            Op::Const(bits) => {
                let x = f64::from_bits(bits);
                // A constant folded to infinity or NaN still has a spelling.
                if x.is_nan() {
                    quote!(T::from_f64(::core::f64::NAN))
                } else if x == f64::INFINITY {
                    quote!(T::from_f64(::core::f64::INFINITY))
                } else if x == f64::NEG_INFINITY {
                    quote!(T::from_f64(::core::f64::NEG_INFINITY))
                } else {
                    let lit = Literal::f64_unsuffixed(x);
                    quote!(T::from_f64(#lit))
                }
            }
            Op::Jet(body, slot) => self.slot_of(body, slot, false),
            Op::Point => quote!(jet.q),
            Op::Time => quote!(jet.t),
            Op::Coef(i, axes) => {
                let (name, kind) = &self.coeffs[i as usize];
                let axes: Vec<TokenStream> = axes.iter().map(|a| self.index(*a)).collect();
                match kind {
                    CoefKind::Field => quote!(self.#name.at(&jet.q)),
                    _ => quote!(self.#name #([#axes])*),
                }
            }
            Op::Sum(_) => unreachable!("sums are emitted as loops"),
            Op::Zero => match shape {
                Shape::Vector(Space::M) => quote!([T::ZERO; M]),
                _ => quote!([T::ZERO; N]),
            },
            Op::Add(a, b) => {
                let (a, b) = (self.value(a), self.value(b));
                if vector {
                    quote!(#k::add(#a, #b))
                } else {
                    quote!(#a + #b)
                }
            }
            Op::Sub(a, b) => {
                let (a, b) = (self.value(a), self.value(b));
                if vector {
                    quote!(#k::sub(#a, #b))
                } else {
                    quote!(#a - #b)
                }
            }
            Op::Neg(a) => {
                let a = self.value(a);
                if vector {
                    quote!(#k::neg(#a))
                } else {
                    quote!(-#a)
                }
            }
            Op::Mul(a, b) => {
                let (a, b) = (self.value(a), self.value(b));
                quote!(#a * #b)
            }
            Op::Div(a, b) => {
                let (a, b) = (self.value(a), self.value(b));
                quote!(#a / #b)
            }
            Op::Powi(a, n) => {
                let a = self.value(a);
                let n = Literal::i32_unsuffixed(n);
                quote!(#real::powi(#a, #n))
            }
            Op::Pow(a, b) => {
                let (a, b) = (self.value(a), self.value(b));
                quote!(#real::powf(#a, #b))
            }
            Op::F1(f, a) => {
                let a = self.value(a);
                let f = match f {
                    Fn1::Sqrt => quote!(#real::sqrt),
                    Fn1::Exp => quote!(#real::exp),
                    Fn1::Ln => quote!(#real::ln),
                    Fn1::Sin => quote!(#real::sin),
                    Fn1::Cos => quote!(#real::cos),
                    Fn1::Tan => quote!(#real::tan),
                    Fn1::Tanh => quote!(#real::tanh),
                    Fn1::Abs => quote!(#real::abs),
                    Fn1::Sign => quote!(#real::signum),
                    Fn1::RecipOrZero => quote!(#k::recip_or_zero),
                };
                quote!(#f(#a))
            }
            Op::Atan2(y, x) => {
                let (y, x) = (self.value(y), self.value(x));
                quote!(#real::atan2(#y, #x))
            }
            Op::Scale(s, v) => {
                let (s, v) = (self.value(s), self.value(v));
                quote!(#k::scale(#s, #v))
            }
            Op::Dot(a, b) => {
                let (a, b) = (self.value(a), self.value(b));
                quote!(#k::dot(#a, #b))
            }
            Op::Norm(v) => {
                let v = self.value(v);
                quote!(#k::norm(#v))
            }
            Op::NormGrad(s, v, n) => {
                let (s, v, n) = (self.value(s), self.value(v), self.value(n));
                quote!(#k::scaled_unit(#s, #v, #n))
            }
            Op::Component(v, ax) => {
                let v = self.value(v);
                let ax = self.index(ax);
                quote!(#v[#ax])
            }
            Op::Basis(ax, s) => {
                let s = self.value(s);
                let ax = self.index(ax);
                quote!(#k::basis(#ax, #s))
            }
        }
    }

    fn condition(&self, var: u8, constraints: &[(Rel, Ax)]) -> Option<TokenStream> {
        if constraints.is_empty() {
            return None;
        }
        let me = index_ident(self.index_names, var);
        let parts = constraints.iter().map(|(rel, other)| {
            let other = self.index(*other);
            match rel {
                Rel::Ne => quote!(#me != #other),
                Rel::Lt => quote!(#me < #other),
                Rel::Le => quote!(#me <= #other),
                Rel::Gt => quote!(#me > #other),
                Rel::Ge => quote!(#me >= #other),
            }
        });
        Some(quote!(#(#parts)&&*))
    }

    fn looped(&self, var: u8, constraints: &[(Rel, Ax)], stmts: Vec<TokenStream>) -> TokenStream {
        let ix = index_ident(self.index_names, var);
        match self.condition(var, constraints) {
            None => quote!(for #ix in 0..M { #(#stmts)* }),
            Some(cond) => quote!(for #ix in 0..M { if #cond { #(#stmts)* } }),
        }
    }

    /// Emits the loop computing an inner sum into frame `t`.
    fn sum(&mut self, id: Id, n: u32, t: usize) -> TokenStream {
        let def = self.dag.sum_def(n).clone();
        let acc = self.fresh();
        let shape = self.dag.shape(id);
        let ty = Self::ty(shape);
        let zero = match shape {
            Shape::Scalar => quote!(T::ZERO),
            Shape::Vector(Space::N) => quote!([T::ZERO; N]),
            Shape::Vector(Space::M) => quote!([T::ZERO; M]),
        };
        self.frames[t]
            .stmts
            .push(quote!(let mut #acc: #ty = #zero;));
        // The loop nests directly in frame `t`; frames opened since are set aside.
        let saved = self.frames.split_off(t + 1);
        self.frames.push(Frame::new(Some(def.var)));
        let body = self.value(def.body);
        let add = match shape {
            Shape::Scalar => quote!(#acc += #body;),
            Shape::Vector(_) => quote!(::frechet::kernel::accumulate(&mut #acc, #body);),
        };
        let inner = self.frames.pop().map(|f| f.stmts).unwrap_or_default();
        let mut stmts = inner;
        stmts.push(add);
        self.frames.extend(saved);
        let lp = self.looped(def.var, &def.constraints, stmts);
        self.frames[t].stmts.push(lp);
        let tokens = acc.into_token_stream();
        self.frames[t].names.insert(id, tokens.clone());
        tokens
    }

    /// Emits the accumulations of a flux plan into the innermost frame.
    pub fn accumulate(&mut self, plan: &[Accum]) {
        for a in plan {
            match a {
                Accum::Slot { slot, adj } => {
                    let target = self.slot_of(Body::R, *slot, true);
                    let scale = self.flux_scale_of(*slot);
                    self.add_into(&target, scale.as_ref(), *adj);
                }
                Accum::Loop { sum, body } => {
                    let def = self.dag.sum_def(*sum).clone();
                    self.frames.push(Frame::new(Some(def.var)));
                    self.accumulate(body);
                    let stmts = self.frames.pop().map(|f| f.stmts).unwrap_or_default();
                    let lp = self.looped(def.var, &def.constraints, stmts);
                    self.push(lp);
                }
            }
        }
    }

    /// Appends a statement to the innermost frame.
    pub fn push(&mut self, stmt: TokenStream) {
        if let Some(f) = self.frames.last_mut() {
            f.stmts.push(stmt);
        }
    }

    /// The scale a block kernel's fluxes of `slot` come out times (`flux_scale[k]` of its
    /// read `k`, bound before the site loop as `sc{k}`); `None` outside block kernels.
    fn flux_scale_of(&self, slot: SlotKey) -> Option<TokenStream> {
        let b = self.block.as_ref()?;
        let k = b.reads.iter().position(|x| *x == slot)?;
        Some(block_row("sc", k).into_token_stream())
    }

    /// `target += scale · value of adj`, spelled to avoid building vectors that are only
    /// added; the scale (where there is one) multiplies each part's scalar factor, so a part
    /// `s · v` costs one multiplication more, not `N`.
    fn add_into(&mut self, target: &TokenStream, scale: Option<&TokenStream>, adj: Id) {
        let k = quote!(::frechet::kernel);
        for part in flux_parts(self.dag, adj) {
            let stmt = match part {
                Part::Axpy(s, v) => {
                    let (s, v) = (self.scaled(s, scale), self.value(v));
                    quote!(#k::axpy(&mut #target, #s, #v);)
                }
                Part::AxpyUnit(s, v, n) => {
                    let (s, v, n) = (self.scaled(s, scale), self.value(v), self.value(n));
                    quote!(#k::axpy_unit(&mut #target, #s, #v, #n);)
                }
                Part::Component(ax, s) => {
                    let s = self.scaled(s, scale);
                    let ax = self.index(ax);
                    quote!(#target[#ax] += #s;)
                }
                Part::Whole(v) => {
                    let v = self.value(v);
                    match scale {
                        Some(sc) => quote!(#k::axpy(&mut #target, #sc, #v);),
                        None => quote!(#k::accumulate(&mut #target, #v);),
                    }
                }
            };
            self.push(stmt);
        }
    }

    /// `scale · s` (or `s` without a scale), with the factors of the product `s` that are the
    /// same at every site (constants, coefficients) multiplied into the scale first: the
    /// optimiser hoists that product out of the site loop, which leaves one multiplication a
    /// site where `scale · (2 · (c · e))` costs three on the way to a division. Products of a
    /// factor 2 keep their bits (doubling is exact), so per-site and block kernels of scale 1
    /// still agree bit for bit.
    fn scaled(&mut self, s: Id, scale: Option<&TokenStream>) -> TokenStream {
        let mut factors = Vec::new();
        self.factors(s, &mut factors);
        let (invariant, variant): (Vec<Id>, Vec<Id>) =
            factors.into_iter().partition(|&f| self.site_invariant(f));
        if invariant.is_empty() || variant.is_empty() {
            let s = self.value(s);
            return match scale {
                Some(sc) => quote!(#sc * #s),
                None => s,
            };
        }
        let constant = self.product(scale.cloned(), invariant);
        let product = self.product(constant, variant);
        product.unwrap_or_else(|| self.value(s))
    }

    /// `((first · f0) · f1) · …` over the values of `factors`, from `first` where there is
    /// one; `None` for no factors at all.
    fn product(&mut self, first: Option<TokenStream>, factors: Vec<Id>) -> Option<TokenStream> {
        factors.into_iter().fold(first, |p, f| {
            let v = self.value(f);
            Some(match p {
                Some(p) => quote!((#p * #v)),
                None => v,
            })
        })
    }

    /// The factors of `id` through nested scalar products, left to right.
    fn factors(&self, id: Id, out: &mut Vec<Id>) {
        match *self.dag.op(id) {
            Op::Mul(a, b) => {
                self.factors(a, out);
                self.factors(b, out);
            }
            _ => out.push(id),
        }
    }

    /// Whether `id` has the same value at every site: built from constants and coefficients
    /// that are not fields.
    fn site_invariant(&self, id: Id) -> bool {
        match self.dag.op(id) {
            Op::Const(_) => true,
            Op::Coef(i, _) => !matches!(self.coeffs[*i as usize].1, CoefKind::Field),
            Op::Jet(..) | Op::Point | Op::Time | Op::Sum(_) => false,
            op => crate::ir::operands(op)
                .into_iter()
                .all(|a| self.site_invariant(a)),
        }
    }
}

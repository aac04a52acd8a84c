//! Name resolution and type checking: [`ast`](crate::ast) to [`typed`](crate::typed).
//!
//! Every error is collected in a [`Ctxt`] and reported together, each at its own tokens;
//! code generation runs only when there are none.

use std::cell::RefCell;
use std::collections::HashSet;

use crate::ast::{AxisArg, BinOp, Binder, Decl, Expr, ExprKind, Input, Sp};
use crate::typed::{
    Ax, Body, Coef, CoefKind, DimUse, Func, Literal, Potential, Rel, SlotKey, Space, TExpr, Term,
    Ty,
};

/// Collects errors (as serde_derive's `Ctxt` does).
#[derive(Default)]
pub struct Ctxt {
    errors: RefCell<Vec<syn::Error>>,
}

impl Ctxt {
    pub fn error(&self, sp: Sp, message: impl std::fmt::Display) {
        self.errors.borrow_mut().push(sp.error(message));
    }

    pub fn has_errors(&self) -> bool {
        !self.errors.borrow().is_empty()
    }

    /// All errors combined into one, or `Ok` if there were none.
    pub fn finish(self) -> Result<(), syn::Error> {
        let mut errors = self.errors.into_inner().into_iter();
        match errors.next() {
            None => Ok(()),
            Some(mut first) => {
                for e in errors {
                    first.combine(e);
                }
                Err(first)
            }
        }
    }
}

/// Names with a fixed meaning in the density.
const RESERVED: [&str; 6] = ["r", "s", "q", "t", "d", "sum"];

/// Most sum indices one term may bind (they are tracked as bits).
/// Below [`crate::linearise::SHIFT`], which the second variation numbers its renamed indices
/// from.
const MAX_INDICES: usize = crate::linearise::SHIFT as usize;

/// The generated code's generic parameters: the scalar `T` and the dimensions `M`, `N`.
const GENERIC_PARAMETERS: [&str; 3] = ["T", "M", "N"];

/// Primitive types; the generated code names some of them (`usize`, `str`, `bool`)
/// unqualified, and a struct of that name would shadow them in its module.
const PRIMITIVE_TYPES: [&str; 17] = [
    "bool", "char", "str", "u8", "u16", "u32", "u64", "u128", "usize", "i8", "i16", "i32", "i64",
    "i128", "isize", "f32", "f64",
];

/// Whether `name` is one of the generated code's generic parameters, which cannot name a
/// coefficient (the stand-ins of `stub` leave such a coefficient out).
pub fn is_generic_parameter(name: &str) -> bool {
    GENERIC_PARAMETERS.contains(&name)
}

/// Why `name` cannot name a potential, if it cannot (the stand-ins of `stub` leave such a
/// potential out).
pub fn bad_potential_name(name: &str) -> Option<String> {
    if GENERIC_PARAMETERS.contains(&name) {
        return Some(format!(
            "`{name}` cannot name a potential: the generated code uses `T`, `M` and `N` as its generic parameters (the scalar and the dimensions)"
        ));
    }
    if PRIMITIVE_TYPES.contains(&name) {
        return Some(format!(
            "`{name}` cannot name a potential: it is a primitive type, which the struct would shadow in the generated code"
        ));
    }
    None
}

pub fn check(input: &Input) -> Result<Vec<Potential>, syn::Error> {
    let cx = Ctxt::default();
    let mut names = HashSet::new();
    let mut out = Vec::new();
    for decl in &input.decls {
        if !names.insert(decl.name.to_string()) {
            cx.error(
                decl.name.span().into(),
                format!("duplicate potential `{}`", decl.name),
            );
        }
        if let Some(message) = bad_potential_name(&decl.name.to_string()) {
            cx.error(decl.name.span().into(), message);
        }
        if let Some(p) = check_decl(&cx, decl) {
            out.push(p);
        }
    }
    cx.finish().map(|()| out)
}

fn check_decl(cx: &Ctxt, decl: &Decl) -> Option<Potential> {
    let mut coeffs: Vec<Coef> = Vec::new();
    let mut poisoned = HashSet::new();
    let mut ok = true;
    for c in &decl.coeffs {
        let name = c.name.to_string();
        if RESERVED.contains(&name.as_str()) {
            cx.error(
                c.name.span().into(),
                format!("`{name}` is reserved and cannot name a coefficient"),
            );
            poisoned.insert(name.clone());
            ok = false;
        } else if is_generic_parameter(&name) {
            // Accepted with its uses, which are fine: only the generated code cannot have it.
            cx.error(
                c.name.span().into(),
                format!("`{name}` cannot name a coefficient: the generated code uses `T`, `M` and `N` as its generic parameters (the scalar and the dimensions)"),
            );
            ok = false;
        } else if coeffs.iter().any(|o| o.name == c.name) {
            cx.error(
                c.name.span().into(),
                format!("duplicate coefficient `{name}`"),
            );
            ok = false;
        }
        let Some(kind) = CoefKind::from_name(&c.kind.to_string()) else {
            cx.error(
                c.kind.span().into(),
                format!(
                    "unknown coefficient kind `{}`: expected `scalar`, `per_axis`, `per_pair` or `field`",
                    c.kind
                ),
            );
            poisoned.insert(name);
            ok = false;
            continue;
        };
        coeffs.push(Coef {
            attrs: c.attrs.clone(),
            name: c.name.clone(),
            kind,
        });
    }
    let Some(density) = &decl.density else {
        cx.error(
            decl.density_at.into(),
            "empty density: expected an expression after `density =`",
        );
        return None;
    };
    let mut bound_anywhere = HashSet::new();
    collect_binders(density, &mut bound_anywhere);
    let checker = Checker {
        cx,
        coeffs: &coeffs,
        bound_anywhere,
        poisoned,
        literals: RefCell::default(),
    };
    let mut terms = Vec::new();
    let mut split = Vec::new();
    split_terms(density, false, &mut split);
    let errors_before = cx.errors.borrow().len();
    for (negate, e) in split {
        if let Some(t) = checker.term(e, negate) {
            terms.push(t);
        }
    }
    let clean = cx.errors.borrow().len() == errors_before;
    if clean && ok {
        let depends = terms.iter().any(|t| !t.reads(Body::R).is_empty());
        if !depends {
            cx.error(
                density.sp,
                "the density does not depend on the body `r`, so it exerts no force",
            );
        }
    }
    if cx.has_errors() {
        return None;
    }
    Some(Potential {
        literals: checker.literals.into_inner(),
        attrs: decl.attrs.clone(),
        vis: decl.vis.clone(),
        name: decl.name.clone(),
        coeffs,
        source: density.to_string(),
        terms,
    })
}

fn collect_binders(e: &Expr, out: &mut HashSet<String>) {
    match &e.kind {
        ExprKind::Num(..) | ExprKind::Name(_) => {}
        ExprKind::Index(b, _) | ExprKind::D(b, _) | ExprKind::Norm(b) | ExprKind::Neg(b) => {
            collect_binders(b, out)
        }
        ExprKind::Paren(b) => collect_binders(b, out),
        ExprKind::Call(_, args) => args.iter().for_each(|a| collect_binders(a, out)),
        ExprKind::Inner(a, b) | ExprKind::Binary(_, a, b) => {
            collect_binders(a, out);
            collect_binders(b, out);
        }
        ExprKind::Sum(binders, body) => {
            for b in binders {
                out.insert(b.name.to_string());
            }
            collect_binders(body, out);
        }
    }
}

/// Splits the density at its top-level `+` and `-`.
fn split_terms<'a>(e: &'a Expr, negate: bool, out: &mut Vec<(bool, &'a Expr)>) {
    match &e.kind {
        ExprKind::Binary(BinOp::Add, a, b) => {
            split_terms(a, negate, out);
            split_terms(b, negate, out);
        }
        ExprKind::Binary(BinOp::Sub, a, b) => {
            split_terms(a, negate, out);
            split_terms(b, !negate, out);
        }
        _ => out.push((negate, e)),
    }
}

struct Checker<'a> {
    cx: &'a Ctxt,
    coeffs: &'a [Coef],
    /// Every index name some sum of the density binds, to tell "outside its sum" from
    /// "unknown".
    bound_anywhere: HashSet<String>,
    /// Names of coefficients already reported (a reserved name, an unknown kind): their uses
    /// are invalid without a further error, so one mistake gives one error.
    poisoned: HashSet<String>,
    /// Literal components and axes seen so far.
    literals: RefCell<Vec<Literal>>,
}

/// The indices in scope, innermost last, with the term's running count.
struct Scope {
    names: Vec<(String, u8)>,
    all: Vec<String>,
    /// Whether the term binds more than [`MAX_INDICES`] (reported once, at the first too many).
    too_many: bool,
}

impl Scope {
    fn lookup(&self, name: &str) -> Option<u8> {
        self.names
            .iter()
            .rev()
            .find(|(n, _)| n == name)
            .map(|(_, i)| *i)
    }
}

impl Checker<'_> {
    /// Records that `e` uses `ax` as `what`, if it is a literal.
    fn literal(&self, what: DimUse, e: &Expr, ax: Ax) {
        let Ax::Fixed(value) = ax else { return };
        let lit = Literal {
            what,
            source: e.to_string(),
            value,
        };
        let mut all = self.literals.borrow_mut();
        if !all.contains(&lit) {
            all.push(lit);
        }
    }

    fn term(&self, e: &Expr, mut negate: bool) -> Option<Term> {
        let source = if negate {
            format!("-{e}")
        } else {
            e.to_string()
        };
        let mut scope = Scope {
            names: Vec::new(),
            all: Vec::new(),
            too_many: false,
        };
        let mut constraints = Vec::new();
        // The leading chain of sums (through parentheses and negations) gives the outer
        // indices.
        let mut body = e;
        loop {
            match &body.kind {
                ExprKind::Paren(inner) => body = inner,
                ExprKind::Neg(inner) => {
                    negate = !negate;
                    body = inner;
                }
                ExprKind::Sum(binders, inner) => {
                    for (var, rel, other) in self.bind(binders, &mut scope).1 {
                        if let Ax::Var(other) = other {
                            constraints.push((var, rel, other));
                        }
                    }
                    body = inner;
                }
                _ => break,
            }
        }
        // Both fit: `bind` numbers at most `MAX_INDICES` indices.
        let count = |n: usize| u8::try_from(n.min(MAX_INDICES)).unwrap_or(u8::MAX);
        let outer = count(scope.all.len());
        let (texpr, ty) = self.expr(body, &mut scope);
        match ty {
            Ty::Scalar | Ty::Error => {}
            Ty::Vector(_) => self.cx.error(
                e.sp,
                format!(
                    "the density must be a scalar, but this term is {}",
                    ty.describe()
                ),
            ),
        }
        Some(Term {
            source,
            negate,
            outer,
            inner: count(scope.all.len()).saturating_sub(outer),
            constraints,
            index_names: scope.all,
            body: texpr,
        })
    }

    /// Binds the indices of one `sum(...)`; returns their numbers and the `(index, relation,
    /// other)` constraints.
    fn bind(&self, binders: &[Binder], scope: &mut Scope) -> (Vec<u8>, Vec<(u8, Rel, Ax)>) {
        let mut out = Vec::new();
        let mut numbers = Vec::new();
        for b in binders {
            let name = b.name.to_string();
            // Indices past the limit are still bound, so their uses add no errors; they all
            // share the number past the last, and the term is never lowered.
            if scope.all.len() == MAX_INDICES && !scope.too_many {
                scope.too_many = true;
                self.cx.error(
                    b.name.span().into(),
                    format!("too many sum indices in one term: at most {MAX_INDICES}"),
                );
            }
            let number = u8::try_from(scope.all.len().min(MAX_INDICES)).unwrap_or(u8::MAX);
            numbers.push(number);
            if let Some((rel, other)) = &b.constraint {
                match scope.lookup(&other.to_string()) {
                    Some(o) => out.push((number, *rel, Ax::Var(o))),
                    None => self.cx.error(
                        other.span().into(),
                        format!(
                            "the constraint on `{name}` refers to `{other}`, which is not an index bound before `{name}`"
                        ),
                    ),
                }
            }
            if RESERVED.contains(&name.as_str()) {
                self.cx.error(
                    b.name.span().into(),
                    format!("`{name}` is reserved and cannot name a sum index"),
                );
            } else if self.coeffs.iter().any(|c| c.name == b.name) {
                self.cx.error(
                    b.name.span().into(),
                    format!("sum index `{name}` has the name of a coefficient"),
                );
            } else if scope.lookup(&name).is_some() {
                self.cx.error(
                    b.name.span().into(),
                    format!("index `{name}` is bound twice"),
                );
            }
            scope.names.push((name.clone(), number));
            scope.all.push(name);
        }
        (numbers, out)
    }

    fn axis(&self, a: &AxisArg, scope: &Scope) -> Option<Ax> {
        match a {
            AxisArg::Lit { value, .. } => Some(Ax::Fixed(*value)),
            AxisArg::Name(id) => {
                let name = id.to_string();
                if let Some(i) = scope.lookup(&name) {
                    return Some(Ax::Var(i));
                }
                let message = if self.bound_anywhere.contains(&name) {
                    format!("index `{name}` is used outside the sum that binds it")
                } else if RESERVED.contains(&name.as_str())
                    || self.coeffs.iter().any(|c| c.name == *id)
                {
                    format!("expected a sum index or an integer literal, found `{name}`")
                } else {
                    format!("unknown sum index `{name}`")
                };
                self.cx.error(id.span().into(), message);
                None
            }
        }
    }

    fn err(&self, sp: Sp, message: impl std::fmt::Display) -> (TExpr, Ty) {
        self.cx.error(sp, message);
        (TExpr::Error, Ty::Error)
    }

    fn expr(&self, e: &Expr, scope: &mut Scope) -> (TExpr, Ty) {
        match &e.kind {
            ExprKind::Num(v, _) => (TExpr::Num(*v), Ty::Scalar),
            ExprKind::Paren(inner) => self.expr(inner, scope),
            ExprKind::Name(id) => self.name(id, e.sp, scope),
            ExprKind::Index(..) => self.index(e, scope),
            ExprKind::D(of, axes) => {
                let (x, ty) = self.derivative(e.sp, of, axes, scope);
                if let TExpr::Jet(_, slot) = &x {
                    let axes = match *slot {
                        SlotKey::Value => vec![],
                        SlotKey::D1(a) => vec![a],
                        SlotKey::D2(a, b) => vec![a, b],
                    };
                    for a in axes {
                        self.literal(DimUse::Axis, e, a);
                    }
                }
                (x, ty)
            }
            ExprKind::Call(func, args) => self.call(e.sp, func, args, scope),
            ExprKind::Norm(inner) => {
                let (x, ty) = self.expr(inner, scope);
                match ty {
                    Ty::Vector(_) => (TExpr::Norm(Box::new(x)), Ty::Scalar),
                    Ty::Scalar => self.err(
                        inner.sp,
                        "the norm `|x|` needs a vector, but this is a scalar; use `abs(x)`",
                    ),
                    Ty::Error => (TExpr::Error, Ty::Error),
                }
            }
            ExprKind::Inner(a, b) => {
                let (x, tx) = self.expr(a, scope);
                let (y, ty) = self.expr(b, scope);
                let mut bad = false;
                if (tx, ty) == (Ty::Scalar, Ty::Scalar) {
                    return self.err(
                        e.sp,
                        "the inner product `<a, b>` needs two vectors, but both are scalars",
                    );
                }
                for (t, sub) in [(tx, a), (ty, b)] {
                    if t == Ty::Scalar {
                        self.cx.error(
                            sub.sp,
                            "the inner product `<a, b>` needs two vectors, but this is a scalar",
                        );
                        bad = true;
                    }
                }
                match (tx, ty) {
                    _ if bad => (TExpr::Error, Ty::Error),
                    (Ty::Vector(p), Ty::Vector(q)) if p == q => {
                        (TExpr::Dot(Box::new(x), Box::new(y)), Ty::Scalar)
                    }
                    (Ty::Vector(_), Ty::Vector(_)) => self.err(
                        e.sp,
                        format!(
                            "inner product of {} and {}: both must be in the same space",
                            tx.describe(),
                            ty.describe()
                        ),
                    ),
                    _ => (TExpr::Error, Ty::Error),
                }
            }
            ExprKind::Neg(inner) => {
                let (x, ty) = self.expr(inner, scope);
                (TExpr::Neg(Box::new(x)), ty)
            }
            ExprKind::Binary(op, a, b) => self.binary(e.sp, *op, a, b, scope),
            ExprKind::Sum(binders, body) => {
                let depth = scope.names.len();
                let (numbers, constraints) = self.bind(binders, scope);
                let (mut x, ty) = self.expr(body, scope);
                scope.names.truncate(depth);
                // One sum node per index, innermost first.
                for &var in numbers.iter().rev() {
                    x = TExpr::Sum {
                        var,
                        constraints: constraints
                            .iter()
                            .filter(|c| c.0 == var)
                            .map(|c| (c.1, c.2))
                            .collect(),
                        body: Box::new(x),
                    };
                }
                (x, ty)
            }
        }
    }

    fn name(&self, id: &proc_macro2::Ident, sp: Sp, scope: &Scope) -> (TExpr, Ty) {
        let name = id.to_string();
        if self.poisoned.contains(&name) {
            return (TExpr::Error, Ty::Error);
        }
        match name.as_str() {
            "r" => return (TExpr::Jet(Body::R, SlotKey::Value), Ty::Vector(Space::N)),
            "s" => return (TExpr::Jet(Body::S, SlotKey::Value), Ty::Vector(Space::N)),
            "q" => return (TExpr::Point, Ty::Vector(Space::M)),
            "t" => return (TExpr::Time, Ty::Scalar),
            _ => {}
        }
        if let Some(i) = self.coeffs.iter().position(|c| c.name == *id) {
            let kind = self.coeffs[i].kind;
            return match kind {
                CoefKind::Scalar | CoefKind::Field => (TExpr::Coef(i, Vec::new()), Ty::Scalar),
                CoefKind::PerAxis => self.err(
                    sp,
                    format!("coefficient `{name}` is per_axis: index it once, as in `{name}[j]`"),
                ),
                CoefKind::PerPair => self.err(
                    sp,
                    format!(
                        "coefficient `{name}` is per_pair: index it twice, as in `{name}[j][k]`"
                    ),
                ),
            };
        }
        if scope.lookup(&name).is_some() {
            return self.err(
                sp,
                format!(
                    "`{name}` is a sum index: it names an axis, as in `d(r, {name})` or `c[{name}]`, and has no value"
                ),
            );
        }
        if self.bound_anywhere.contains(&name) {
            return self.err(
                sp,
                format!("index `{name}` is used outside the sum that binds it"),
            );
        }
        self.err(
            sp,
            format!(
                "unknown name `{name}`: expected `r`, `s`, `q`, `t`, a coefficient, or a function call"
            ),
        )
    }

    fn index(&self, e: &Expr, scope: &mut Scope) -> (TExpr, Ty) {
        // Gather `base[a][b]...`.
        let mut axes = Vec::new();
        let mut base = e;
        while let ExprKind::Index(b, a) = &base.kind {
            axes.push(a);
            base = b;
        }
        axes.reverse();
        if let ExprKind::Name(id) = &base.kind {
            if self.poisoned.contains(&id.to_string()) {
                return (TExpr::Error, Ty::Error);
            }
            if let Some(i) = self.coeffs.iter().position(|c| c.name == *id) {
                let kind = self.coeffs[i].kind;
                if axes.len() != kind.arity() {
                    let hint = match kind {
                        CoefKind::Scalar => format!("takes no index: write `{id}`"),
                        CoefKind::Field => {
                            format!("takes no index: write `{id}`, which means `{id}(q)`")
                        }
                        CoefKind::PerAxis => format!("takes one index, as in `{id}[j]`"),
                        CoefKind::PerPair => format!("takes two indices, as in `{id}[j][k]`"),
                    };
                    return self.err(
                        e.sp,
                        format!(
                            "coefficient `{id}` is {} and {hint}, but has {} here",
                            kind.name(),
                            plural(axes.len(), "index", "indices")
                        ),
                    );
                }
                let resolved: Vec<Option<Ax>> = axes.iter().map(|a| self.axis(a, scope)).collect();
                if resolved.iter().any(Option::is_none) {
                    return (TExpr::Error, Ty::Error);
                }
                for ax in resolved.iter().flatten() {
                    self.literal(DimUse::CoefficientIndex, e, *ax);
                }
                return (
                    TExpr::Coef(i, resolved.into_iter().flatten().collect()),
                    Ty::Scalar,
                );
            }
        }
        let (mut x, mut ty) = self.expr(base, scope);
        for a in axes {
            match ty {
                Ty::Error => return (TExpr::Error, Ty::Error),
                Ty::Scalar => {
                    return self.err(
                        e.sp,
                        "cannot take a component of a scalar: only vectors can be indexed",
                    )
                }
                Ty::Vector(space) => {
                    let Some(ax) = self.axis(a, scope) else {
                        return (TExpr::Error, Ty::Error);
                    };
                    if space == Space::N && matches!(ax, Ax::Var(_)) {
                        return self.err(
                            a.span().into(),
                            "a component of a vector in R^N must be an integer literal: sum indices run over the axes of Q",
                        );
                    }
                    let what = match space {
                        Space::N => DimUse::Component,
                        Space::M => DimUse::PointComponent,
                    };
                    self.literal(what, e, ax);
                    x = TExpr::Component(Box::new(x), ax);
                    ty = Ty::Scalar;
                }
            }
        }
        (x, ty)
    }

    fn derivative(&self, sp: Sp, of: &Expr, axes: &[AxisArg], scope: &Scope) -> (TExpr, Ty) {
        let body = match &of.kind {
            ExprKind::Name(id) if id == "r" => Some(Body::R),
            ExprKind::Name(id) if id == "s" => Some(Body::S),
            _ => None,
        };
        let Some(body) = body else {
            return self.err(
                of.sp,
                format!("`d(...)` differentiates the body `r` or the rest shape `s`, not `{of}`"),
            );
        };
        let resolved: Vec<Option<Ax>> = axes.iter().map(|a| self.axis(a, scope)).collect();
        let slot =
            match resolved.as_slice() {
                [] => return self.err(
                    sp,
                    "`d` needs one or two axes after the function, as in `d(r, j)` or `d(r, j, k)`",
                ),
                [Some(a)] => SlotKey::D1(*a),
                [Some(a), Some(b)] => SlotKey::D2(*a, *b),
                [_] | [_, _] => return (TExpr::Error, Ty::Error),
                more => {
                    return self.err(
                        sp,
                        format!(
                    "derivative of order {}: at most second derivatives `d(r, j, k)` are supported",
                    more.len()
                ),
                    )
                }
            };
        (TExpr::Jet(body, slot), Ty::Vector(Space::N))
    }

    fn call(
        &self,
        sp: Sp,
        func: &proc_macro2::Ident,
        args: &[Expr],
        scope: &mut Scope,
    ) -> (TExpr, Ty) {
        let name = func.to_string();
        let Some(f) = Func::ALL.into_iter().find(|f| f.name() == name) else {
            if self.poisoned.contains(&name) {
                return (TExpr::Error, Ty::Error);
            }
            if self.coeffs.iter().any(|c| c.name == *func) {
                return self.err(
                    func.span().into(),
                    format!(
                        "`{name}` is a coefficient, not a function: write `{name}` (a field coefficient means `{name}(q)`)"
                    ),
                );
            }
            let names: Vec<&str> = Func::ALL.iter().map(|f| f.name()).collect();
            return self.err(
                func.span().into(),
                format!(
                    "unknown function `{name}`: expected one of {}",
                    names.join(", ")
                ),
            );
        };
        if args.len() != f.arity() {
            return self.err(
                sp,
                format!(
                    "`{name}` takes {}, but {} given",
                    plural(f.arity(), "argument", "arguments"),
                    if args.len() == 1 {
                        "1 was".to_string()
                    } else {
                        format!("{} were", args.len())
                    }
                ),
            );
        }
        let mut out = Vec::new();
        let mut bad = false;
        for a in args {
            let (x, ty) = self.expr(a, scope);
            match ty {
                Ty::Scalar => {}
                Ty::Error => bad = true,
                Ty::Vector(_) => {
                    self.cx.error(
                        a.sp,
                        format!("`{name}` takes a scalar, but this is {}", ty.describe()),
                    );
                    bad = true;
                }
            }
            out.push(x);
        }
        if bad {
            return (TExpr::Error, Ty::Error);
        }
        (TExpr::Call(f, out), Ty::Scalar)
    }

    fn binary(&self, sp: Sp, op: BinOp, a: &Expr, b: &Expr, scope: &mut Scope) -> (TExpr, Ty) {
        let (x, tx) = self.expr(a, scope);
        let (y, ty) = self.expr(b, scope);
        if tx == Ty::Error || ty == Ty::Error {
            return (TExpr::Error, Ty::Error);
        }
        let (x, y) = (Box::new(x), Box::new(y));
        use Ty::{Scalar, Vector};
        match op {
            BinOp::Add | BinOp::Sub => {
                if tx != ty {
                    let verb = if op == BinOp::Add { "add" } else { "subtract" };
                    return self.err(
                        sp,
                        format!(
                            "cannot {verb} {} and {}: both sides must have the same type",
                            tx.describe(),
                            ty.describe()
                        ),
                    );
                }
                let e = if op == BinOp::Add {
                    TExpr::Add(x, y)
                } else {
                    TExpr::Sub(x, y)
                };
                (e, tx)
            }
            BinOp::Mul => match (tx, ty) {
                (Scalar, Scalar) => (TExpr::Mul(x, y), Scalar),
                (Scalar, Vector(_)) => (TExpr::Scale(x, y), ty),
                (Vector(_), Scalar) => (TExpr::Scale(y, x), tx),
                _ => self.err(
                    sp,
                    "cannot multiply two vectors: use `<a, b>` for the inner product",
                ),
            },
            BinOp::Div => match (tx, ty) {
                (Scalar, Scalar) => (TExpr::Div(x, y), Scalar),
                (Vector(_), Scalar) => (TExpr::DivVec(x, y), tx),
                _ => self.err(
                    b.sp,
                    format!(
                        "cannot divide by {}: the divisor must be a scalar",
                        ty.describe()
                    ),
                ),
            },
            BinOp::Pow => {
                if let Vector(_) = tx {
                    return self.err(
                        a.sp,
                        format!(
                            "cannot raise {} to a power: use `|v|^2` or `<v, v>`",
                            tx.describe()
                        ),
                    );
                }
                if let Vector(_) = ty {
                    return self.err(
                        b.sp,
                        format!(
                            "the exponent must be a scalar, but this is {}",
                            ty.describe()
                        ),
                    );
                }
                (TExpr::Pow(x, y), Scalar)
            }
        }
    }
}

fn plural(n: usize, one: &str, many: &str) -> String {
    if n == 1 {
        format!("1 {one}")
    } else {
        format!("{n} {many}")
    }
}

#[cfg(test)]
mod tests {
    /// The messages of every error for a declaration, in order.
    fn errors(src: &str) -> Vec<String> {
        let tokens: proc_macro2::TokenStream = src.parse().expect("tokens");
        let ast = match crate::parse::parse(tokens) {
            Ok(ast) => ast,
            Err(e) => return e.into_iter().map(|e| e.to_string()).collect(),
        };
        match super::check(&ast) {
            Ok(_) => Vec::new(),
            Err(e) => e.into_iter().map(|e| e.to_string()).collect(),
        }
    }

    fn error(coeffs: &str, density: &str) -> String {
        let all = errors(&format!("struct P {{ {coeffs} }} density = {density};"));
        assert_eq!(all.len(), 1, "expected one error, got {all:?}");
        all[0].clone()
    }

    #[test]
    fn accepts_the_builtins() {
        for d in [
            "sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2",
            "sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2",
        ] {
            assert!(errors(&format!("struct P {{ c: per_axis }} density = {d};")).is_empty());
        }
        let shear = "struct P { c: per_pair } density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;";
        assert!(errors(shear).is_empty());
    }

    #[test]
    fn names() {
        assert_eq!(
            error("", "|r| * foo"),
            "unknown name `foo`: expected `r`, `s`, `q`, `t`, a coefficient, or a function call"
        );
        assert_eq!(
            error("", "sum(j) |d(r, j)| + |d(r, j)|"),
            "index `j` is used outside the sum that binds it"
        );
        assert_eq!(error("", "|d(r, j)|"), "unknown sum index `j`");
        assert_eq!(
            error("", "sum(j) sum(j) |d(r, j, j)|"),
            "index `j` is bound twice"
        );
        assert_eq!(
            error("", "sum(j, k != l) |d(r, j, k)|"),
            "the constraint on `k` refers to `l`, which is not an index bound before `k`"
        );
        assert_eq!(
            error("", "sum(j != k, k) |d(r, j, k)|"),
            "the constraint on `j` refers to `k`, which is not an index bound before `j`"
        );
        assert_eq!(
            error("", "sum(j) j * |r|"),
            "`j` is a sum index: it names an axis, as in `d(r, j)` or `c[j]`, and has no value"
        );
        assert_eq!(
            error("c: scalar", "sum(c) |d(r, c)|"),
            "sum index `c` has the name of a coefficient"
        );
        assert_eq!(
            error("", "sum(r) |d(r, r)|"),
            "`r` is reserved and cannot name a sum index"
        );
    }

    #[test]
    fn derivatives() {
        assert_eq!(
            error("", "sum(j, k, l) |d(r, j, k, l)|"),
            "derivative of order 3: at most second derivatives `d(r, j, k)` are supported"
        );
        assert_eq!(
            error("", "|d(r)|"),
            "`d` needs one or two axes after the function, as in `d(r, j)` or `d(r, j, k)`"
        );
        assert_eq!(
            error("", "|d(q, 0)| * |r|"),
            "`d(...)` differentiates the body `r` or the rest shape `s`, not `q`"
        );
    }

    #[test]
    fn types() {
        assert_eq!(
            error("", "d(r, 0)"),
            "the density must be a scalar, but this term is a vector in R^N"
        );
        assert_eq!(
            error("", "sqrt(r)"),
            "`sqrt` takes a scalar, but this is a vector in R^N"
        );
        assert_eq!(
            error("", "|r[0]|"),
            "the norm `|x|` needs a vector, but this is a scalar; use `abs(x)`"
        );
        assert_eq!(
            error("", "<r[0], r>"),
            "the inner product `<a, b>` needs two vectors, but this is a scalar"
        );
        assert_eq!(
            errors("struct P {} density = <t, t> + |r|;"),
            ["the inner product `<a, b>` needs two vectors, but both are scalars"],
            "one error for the whole product"
        );
        assert_eq!(
            error("", "<r, q>"),
            "inner product of a vector in R^N and a vector in R^M: both must be in the same space"
        );
        assert_eq!(
            error("", "|r + t|"),
            "cannot add a vector in R^N and a scalar: both sides must have the same type"
        );
        assert_eq!(
            error("", "|r - q|"),
            "cannot subtract a vector in R^N and a vector in R^M: both sides must have the same type"
        );
        assert_eq!(
            error("", "|r * r|"),
            "cannot multiply two vectors: use `<a, b>` for the inner product"
        );
        assert_eq!(
            error("", "t / r"),
            "cannot divide by a vector in R^N: the divisor must be a scalar"
        );
        assert_eq!(
            error("", "r^2"),
            "cannot raise a vector in R^N to a power: use `|v|^2` or `<v, v>`"
        );
        assert_eq!(
            error("", "t^r"),
            "the exponent must be a scalar, but this is a vector in R^N"
        );
        assert_eq!(
            error("", "t[0] * |r|"),
            "cannot take a component of a scalar: only vectors can be indexed"
        );
        assert_eq!(
            error("", "sum(j) r[j]"),
            "a component of a vector in R^N must be an integer literal: sum indices run over the axes of Q"
        );
    }

    #[test]
    fn functions() {
        assert_eq!(
            error("", "foo(|r|)"),
            "unknown function `foo`: expected one of sqrt, exp, ln, sin, cos, tan, tanh, abs, atan2"
        );
        assert_eq!(
            error("", "atan2(r[0])"),
            "`atan2` takes 2 arguments, but 1 was given"
        );
        assert_eq!(
            error("", "sqrt(r[0], r[1])"),
            "`sqrt` takes 1 argument, but 2 were given"
        );
        assert_eq!(
            error("c: field", "c(q) * |r|"),
            "`c` is a coefficient, not a function: write `c` (a field coefficient means `c(q)`)"
        );
    }

    #[test]
    fn coefficients() {
        assert_eq!(
            error("c: per_axis", "sum(j) c[j][j] * |d(r, j)|"),
            "coefficient `c` is per_axis and takes one index, as in `c[j]`, but has 2 indices here"
        );
        assert_eq!(
            error("c: per_pair", "sum(j) c[j] * |d(r, j)|"),
            "coefficient `c` is per_pair and takes two indices, as in `c[j][k]`, but has 1 index here"
        );
        assert_eq!(
            error("c: scalar", "c[0] * |r|"),
            "coefficient `c` is scalar and takes no index: write `c`, but has 1 index here"
        );
        assert_eq!(
            error("c: per_axis", "c * |r|"),
            "coefficient `c` is per_axis: index it once, as in `c[j]`"
        );
        assert_eq!(
            error("c: per_pair", "c * |r|"),
            "coefficient `c` is per_pair: index it twice, as in `c[j][k]`"
        );
        assert_eq!(
            error("c: scalar, c: scalar", "c * |r|"),
            "duplicate coefficient `c`"
        );
        assert_eq!(
            error("c: vector", "|r|"),
            "unknown coefficient kind `vector`: expected `scalar`, `per_axis`, `per_pair` or `field`"
        );
        assert_eq!(
            error("r: scalar", "|d(r, 0)|"),
            "`r` is reserved and cannot name a coefficient"
        );
    }

    #[test]
    fn names_the_generated_code_reserves() {
        for name in ["T", "M", "N"] {
            assert_eq!(
                errors(&format!("struct {name} {{}} density = |r|;")),
                [format!("`{name}` cannot name a potential: the generated code uses `T`, `M` and `N` as its generic parameters (the scalar and the dimensions)")]
            );
            assert_eq!(
                error(&format!("{name}: scalar"), &format!("{name} * |r|")),
                format!("`{name}` cannot name a coefficient: the generated code uses `T`, `M` and `N` as its generic parameters (the scalar and the dimensions)")
            );
        }
        assert_eq!(
            errors("struct usize {} density = |r|;"),
            ["`usize` cannot name a potential: it is a primitive type, which the struct would shadow in the generated code"]
        );
        // Only the generic parameters are reserved: other names, even close ones, are fine.
        assert!(
            errors("struct Tt { usize: scalar, m: scalar } density = usize * m * |r|;").is_empty()
        );
    }

    /// Past 32 indices in one term, however they are spread over nested sums, the first one
    /// too many is reported once (the numbering of indices is a `u8`, which 256 overflows).
    #[test]
    fn too_many_sum_indices() {
        let names = |p: &str, n: usize| (0..n).map(|i| format!("{p}{i}")).collect::<Vec<_>>();
        let src = format!(
            "struct P {{}} density = sum({}) sum({}) sum({}) |d(r, a0, c299)|;",
            names("a", 20).join(", "),
            names("b", 20).join(", "),
            names("c", 300).join(", ")
        );
        let tokens: proc_macro2::TokenStream = src.parse().unwrap();
        let ast = crate::parse::parse(tokens).unwrap();
        let Err(e) = super::check(&ast) else {
            panic!("checked")
        };
        let all: Vec<syn::Error> = e.into_iter().collect();
        assert_eq!(all.len(), 1);
        assert_eq!(
            all[0].to_string(),
            "too many sum indices in one term: at most 32"
        );
        let col = all[0].span().start().column;
        assert_eq!(&src[col..col + 3], "b12");
        // 32 are fine, inner ones included.
        let src = format!(
            "struct P {{}} density = sum({}) |sum({}) d(r, a0, b15)|;",
            names("a", 16).join(", "),
            names("b", 16).join(", ")
        );
        assert!(errors(&src).is_empty());
    }

    #[test]
    fn densities() {
        assert_eq!(
            errors("struct P {} density = ;"),
            ["empty density: expected an expression after `density =`"]
        );
        assert_eq!(
            error("c: scalar", "c * |d(s, 0)|^2 + t"),
            "the density does not depend on the body `r`, so it exerts no force"
        );
        assert_eq!(
            errors("struct P {} density = |r|; struct P {} density = |r|;"),
            ["duplicate potential `P`"]
        );
    }

    #[test]
    fn collects_every_error() {
        let all = errors(
            "struct P { c: vector, c: scalar } density = foo * |t| + sum(j) |d(r, j, j, j)| + <r, q>;",
        );
        assert_eq!(
            all,
            [
                "unknown coefficient kind `vector`: expected `scalar`, `per_axis`, `per_pair` or `field`",
                "unknown name `foo`: expected `r`, `s`, `q`, `t`, a coefficient, or a function call",
                "the norm `|x|` needs a vector, but this is a scalar; use `abs(x)`",
                "derivative of order 3: at most second derivatives `d(r, j, k)` are supported",
                "inner product of a vector in R^N and a vector in R^M: both must be in the same space",
            ]
        );
    }

    /// One mistake, one error: a rejected coefficient's uses and a doubly scalar inner
    /// product add nothing further.
    #[test]
    fn no_follow_on_errors() {
        assert_eq!(
            error("c: per_triple", "c * |r|^2 + c[0][1] * |r| + c(q) * |r|"),
            "unknown coefficient kind `per_triple`: expected `scalar`, `per_axis`, `per_pair` or `field`"
        );
        assert_eq!(
            error("r: scalar", "r * |d(r, 0)|^2"),
            "`r` is reserved and cannot name a coefficient"
        );
        assert_eq!(
            error("c: scalar", "c * <r[0], r[1]>"),
            "the inner product `<a, b>` needs two vectors, but both are scalars"
        );
    }

    /// The empty-density error points where the expression is missing.
    #[test]
    fn empty_density_points_at_the_gap() {
        let ast = crate::parse::parse("struct P {} density = ;".parse().unwrap()).unwrap();
        let e = super::check(&ast).err().expect("an error");
        // `struct P {} density = ` is 22 columns: the caret is on the `;`.
        assert_eq!(e.span().start().column, 22);
    }
}

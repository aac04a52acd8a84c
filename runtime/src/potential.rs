//! The contract between the code generator and every discretisation: a potential is a sum of
//! terms, each a pointwise density over jets, with the metadata a grid needs to place it.

use crate::jet::{Flux, Jet};
use crate::real::Real;

/// One axis of a jet slot, as the density spells it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    /// The sum index with this number. Numbers `0..outer` are the term's own sum indices
    /// (the caller enumerates their values); `outer..outer + inner` are bound by sums inside
    /// the term and range over every axis within the kernel.
    Index(u8),
    /// A fixed axis written as a literal, e.g. `d(r, 0)`.
    Fixed(u8),
}

/// A slot of a jet that a term reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Slot {
    /// The value `r` (or `s`).
    Value,
    /// `∂_a r`.
    D1(Axis),
    /// `∂_a∂_b r` (a = b allowed).
    D2(Axis, Axis),
}

/// How one sum index relates to an earlier one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Relation {
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl Relation {
    /// Whether `a relation b` holds.
    #[inline]
    pub fn holds(self, a: usize, b: usize) -> bool {
        match self {
            Relation::Ne => a != b,
            Relation::Lt => a < b,
            Relation::Le => a <= b,
            Relation::Gt => a > b,
            Relation::Ge => a >= b,
        }
    }
}

/// `index relation other`, for two of a term's outer sum indices (`other < index`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Constraint {
    pub index: u8,
    pub relation: Relation,
    pub other: u8,
}

/// What a discretisation needs to know of one term of a potential.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TermInfo {
    /// The term as the user wrote it.
    pub source: &'static str,
    /// Number of the term's own (outermost) sum indices: `sum(j, k != j) body` has 2.
    pub outer: u8,
    /// Number of indices bound by sums nested inside the body (evaluated within the kernel).
    pub inner: u8,
    /// Constraints on the outer indices.
    pub constraints: &'static [Constraint],
    /// Slots of the body `r` the term reads (each once).
    pub reads: &'static [Slot],
    /// Slots of the rest shape `s` the term reads (each once).
    pub rest_reads: &'static [Slot],
    /// Whether the term reads the point `q`.
    pub uses_q: bool,
    /// Whether the term reads the time `t`.
    pub uses_t: bool,
    /// Number of scalars in the term's *rest cache*: the largest subexpressions of the term
    /// that depend only on the rest shape and constant coefficients (`|d(s, j)|`,
    /// `<d(s, j), d(s, k)>`), which a block kernel computes once per rest shape and reads
    /// at every evaluation ([`crate::block::BlockKernels`]). Zero where the term has no block
    /// kernels.
    pub cache_scalars: u8,
    /// Number of vectors of `R^N` in the term's rest cache (`N` rows each).
    pub cache_vectors: u8,
}

impl TermInfo {
    /// A term that reads `reads`, with `outer` sum indices of its own and `inner` bound
    /// inside it, and nothing else (no constraints, rest reads or caches): what the tests of
    /// a term's placement need.
    #[cfg(test)]
    pub(crate) const fn reading(reads: &'static [Slot], outer: u8, inner: u8) -> Self {
        Self {
            source: "",
            outer,
            inner,
            constraints: &[],
            reads,
            rest_reads: &[],
            uses_q: false,
            uses_t: false,
            cache_scalars: 0,
            cache_vectors: 0,
        }
    }

    /// Every assignment of the outer indices to axes `0..m` that satisfies the constraints, in
    /// lexicographic order.
    pub fn assignments(&self, m: usize) -> Vec<Vec<usize>> {
        let k = self.outer as usize;
        let mut out = Vec::new();
        let mut current = vec![0usize; k];
        fn rec(
            info: &TermInfo,
            m: usize,
            level: usize,
            current: &mut Vec<usize>,
            out: &mut Vec<Vec<usize>>,
        ) {
            if level == current.len() {
                out.push(current.clone());
                return;
            }
            for a in 0..m {
                current[level] = a;
                let ok = info.constraints.iter().all(|c| {
                    c.index as usize != level
                        || (c.other as usize) > level
                        || c.relation.holds(a, current[c.other as usize])
                });
                if ok {
                    rec(info, m, level + 1, current, out);
                }
            }
        }
        if m > 0 || k == 0 {
            rec(self, m, 0, &mut current, &mut out);
        }
        out
    }

    /// Rows of the term's rest cache in `R^N`: the scalars, then `N` per vector.
    pub fn cache_rows(&self, n: usize) -> usize {
        self.cache_scalars as usize + self.cache_vectors as usize * n
    }

    /// The largest fixed axis any slot of this term names, if any: a grid with fewer axes
    /// must reject the potential.
    pub fn max_fixed_axis(&self) -> Option<usize> {
        let axis = |a: &Axis| match a {
            Axis::Fixed(x) => Some(*x as usize),
            Axis::Index(_) => None,
        };
        self.reads
            .iter()
            .chain(self.rest_reads.iter())
            .flat_map(|s| match s {
                Slot::Value => [None, None],
                Slot::D1(a) => [axis(a), None],
                Slot::D2(a, b) => [axis(a), axis(b)],
            })
            .flatten()
            .max()
    }
}

/// A coefficient that is unusable: not finite, or negative.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("coefficient `{name}`{at} of potential `{potential}` is {value}, but must be finite and non-negative")]
pub struct CoefficientError {
    pub potential: &'static str,
    pub name: &'static str,
    /// Where in a per-axis or per-pair coefficient, e.g. `[1]` or `[0][2]`; empty for scalars.
    pub at: String,
    pub value: f64,
}

/// What a literal number in a density counts, and so which dimension bounds it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DimensionUse {
    /// A component of a vector in R^N (`r[2]`, `d(r, j)[1]`): below `N`.
    Component,
    /// A component of the point `q` of Q ⊂ R^M (`q[1]`): below `M`.
    PointComponent,
    /// A fixed axis of a derivative (`d(r, 1)`): below `M`.
    Axis,
    /// A fixed index of a per-axis or per-pair coefficient (`c[1]`): below `M`.
    CoefficientIndex,
}

impl DimensionUse {
    /// The dimension that bounds the literal: `"N"` or `"M"`.
    pub fn bound(self) -> &'static str {
        match self {
            DimensionUse::Component => "N",
            _ => "M",
        }
    }

    /// `component 2 needs N > 2`, and the like.
    fn needs(self, literal: impl std::fmt::Display) -> String {
        let what = match self {
            DimensionUse::Component => format!("component {literal}"),
            DimensionUse::PointComponent => format!("component {literal} of q"),
            DimensionUse::Axis => format!("axis {literal}"),
            DimensionUse::CoefficientIndex => format!("index {literal}"),
        };
        format!("{what} needs {} > {literal}", self.bound())
    }
}

/// A literal component or axis in a density that the dimensions of the grid do not have,
/// e.g. `r[3]` for a body in R^3, or `d(r, 1)` on a curve (M = 1).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "potential `{potential}` reads `{expression}`: {}, but {} = {dimension}",
    .what.needs(.literal), .what.bound()
)]
pub struct DimensionError {
    pub potential: &'static str,
    pub what: DimensionUse,
    /// The expression as written in the density, e.g. `r[3]` or `d(r, 1)`.
    pub expression: &'static str,
    /// The literal component or axis.
    pub literal: usize,
    /// The dimension it must be below: `N` for components of R^N vectors, `M` otherwise.
    pub dimension: usize,
}

/// An energy density `ℓ(q, t, r, ∂r, ∂²r; s, coefficients)`, summed over terms.
///
/// The code generator implements this for every `potential!`; a person may implement it by
/// hand (see the tests' potentials for examples): the metadata (`name`, `terms`), the
/// pointwise density and its fluxes, the Euler–Lagrange text and the checks are the whole
/// contract. All methods are pointwise: *where* and *how often* they run is the
/// discretisation's business.
pub trait Potential<T: Real, const M: usize, const N: usize>: Send + Sync {
    /// The potential's name as declared.
    fn name(&self) -> &'static str;

    /// The terms, in source order; `term` arguments index this slice.
    fn terms(&self) -> &'static [TermInfo];

    /// The density of one term for one assignment of its outer sum indices.
    ///
    /// `index.len()` equals the term's `outer`; `rest` is the rest shape's jet (its `q` and `t`
    /// are not read).
    fn term_density(
        &self,
        term: usize,
        index: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
    ) -> T;

    /// Adds the partial derivatives of [`Potential::term_density`] with respect to every body
    /// slot the term reads into `flux`, and returns the density.
    fn term_flux(
        &self,
        term: usize,
        index: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T;

    /// The second variation of one term in direction `dir`: adds
    /// `δflux = (∂²ℓ/∂J²)·δJ` (the directional derivative of every flux
    /// [`Potential::term_flux`] adds, along the direction jet `dir`) into `dflux`, and returns
    /// the first variation `(∂ℓ/∂J)·δJ`. Only the body slots of `dir` are read.
    ///
    /// `potential!` generates this exactly (the flux DAG differentiated again, symbolically).
    /// The provided method, for potentials written by hand, takes **central differences** of
    /// `term_flux` at `jet ± h·dir` with `h = ε^{1/3} (1 + |J|_∞) / |δJ|_∞`: accurate to about
    /// `ε^{2/3}` relative, not exact; override it where that matters.
    fn term_flux_linear(
        &self,
        term: usize,
        index: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        dir: &Jet<T, M, N>,
        dflux: &mut Flux<T, M, N>,
    ) -> T {
        crate::linearise::central_difference(self, term, index, jet, rest, dir, dflux)
    }

    /// The Hessian block of one term over its reads, exact, in closed form where there is one;
    /// `None` where there is none (the provided method), and a discretisation then takes it
    /// from [`Potential::term_flux_linear`] along unit directions.
    ///
    /// `block` is laid out as for [`Potential::term_hessian_projected`], written, not added.
    /// `potential!` gives the closed form of every term `c (|v| − S)²` and `c (⟨u, v⟩ − S)²`
    /// (`u ≠ v`), whatever the sign of `c` (see `kernel::norm_penalty_hessian` and
    /// `kernel::dot_penalty_hessian`); it equals the derivative of the generated fluxes up to
    /// rounding, the same convention at `|v| = 0` included.
    fn term_hessian(
        &self,
        term: usize,
        index: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        block: &mut [T],
    ) -> Option<()> {
        let _ = (term, index, jet, rest, block);
        None
    }

    /// The Hessian block of one term over its reads, projected onto positive semi-definite
    /// matrices, in closed form where there is one; `None` where there is none (the provided
    /// method), and a discretisation then projects the block numerically.
    ///
    /// `block` is row-major over the term's [`TermInfo::reads`] (resolved with `index`), `N`
    /// rows a read: entry `(a N + i, b N + j)` is `∂²ℓ/∂(read a)_i ∂(read b)_j`, written, not
    /// added. `potential!` gives the closed form of every term `c (|v| − S)²` and
    /// `c (⟨u, v⟩ − S)²` (`u ≠ v`) with `c ≥ 0` (see `kernel::projected_norm_penalty_hessian`
    /// and `kernel::projected_dot_penalty_hessian`).
    fn term_hessian_projected(
        &self,
        term: usize,
        index: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        block: &mut [T],
    ) -> Option<()> {
        let _ = (term, index, jet, rest, block);
        None
    }

    /// The Euler–Lagrange operator `δE/δr` derived from the density, as plain text.
    fn euler_lagrange(&self) -> &'static str;

    /// The same operator as LaTeX.
    fn euler_lagrange_latex(&self) -> &'static str;

    /// Checks that every coefficient is finite and non-negative. Field coefficients are
    /// checked where a discretisation evaluates them.
    fn check_coefficients(&self) -> Result<(), CoefficientError>;

    /// Checks that every literal component (`r[2]`, `q[1]`), fixed axis (`d(r, 1)`) and fixed
    /// coefficient index (`c[1]`) of the density exists in `M` and `N`. A discretisation calls
    /// this before any kernel: a kernel that reads a missing component panics on an index.
    /// Generated potentials override it; a potential without literals needs nothing.
    fn check_dimensions(&self) -> Result<(), DimensionError> {
        Ok(())
    }

    /// How a discretisation calls this potential: through the pointwise methods above, unless
    /// the potential has block kernels (those `potential!` generates). Not part of the
    /// contract a person implements by hand; the provided method is right for every such
    /// potential.
    #[doc(hidden)]
    fn __kernels(self) -> crate::block::Kernels<T, M, N>
    where
        Self: Sized + 'static,
    {
        crate::block::Kernels::pointwise(self)
    }

    /// The whole density at one point: every term, every assignment of its sum indices.
    fn density(&self, jet: &Jet<T, M, N>, rest: &Jet<T, M, N>) -> T {
        let mut total = T::ZERO;
        for (term, info) in self.terms().iter().enumerate() {
            for index in info.assignments(M) {
                total += self.term_density(term, &index, jet, rest);
            }
        }
        total
    }

    /// Adds the linearised fluxes of the whole density in direction `dir` into `dflux`
    /// ([`Potential::term_flux_linear`], every term, every assignment of its sum indices) and
    /// returns the first variation.
    fn flux_linear(
        &self,
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        dir: &Jet<T, M, N>,
        dflux: &mut Flux<T, M, N>,
    ) -> T {
        let mut total = T::ZERO;
        for (term, info) in self.terms().iter().enumerate() {
            for index in info.assignments(M) {
                total += self.term_flux_linear(term, &index, jet, rest, dir, dflux);
            }
        }
        total
    }

    /// Adds the fluxes of the whole density into `flux` and returns the density.
    fn flux(&self, jet: &Jet<T, M, N>, rest: &Jet<T, M, N>, flux: &mut Flux<T, M, N>) -> T {
        let mut total = T::ZERO;
        for (term, info) in self.terms().iter().enumerate() {
            for index in info.assignments(M) {
                total += self.term_flux(term, &index, jet, rest, flux);
            }
        }
        total
    }
}

/// Which orders of jet slot (the value, first derivatives, second derivatives) occur in a set
/// of slots: those a term reads ([`SlotOrders::of_reads`]), or those a [`SlotSource`] can
/// stand for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SlotOrders(u8);

impl SlotOrders {
    pub const NONE: Self = Self(0);
    /// `r` itself.
    pub const VALUE: Self = Self(1);
    /// `∂_a r`.
    pub const FIRST: Self = Self(2);
    /// `∂_a∂_b r`.
    pub const SECOND: Self = Self(4);
    pub const ALL: Self = Self(7);

    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// Whether every order of `other` is one of these.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    pub const fn of_slot(slot: &Slot) -> Self {
        match slot {
            Slot::Value => Self::VALUE,
            Slot::D1(_) => Self::FIRST,
            Slot::D2(..) => Self::SECOND,
        }
    }

    /// The orders among `reads` (a term's [`TermInfo::reads`]).
    pub const fn of_reads(reads: &[Slot]) -> Self {
        let (mut orders, mut k) = (Self::NONE, 0);
        while k < reads.len() {
            orders = orders.union(Self::of_slot(&reads[k]));
            k += 1;
        }
        orders
    }
}

/// The body slots a block kernel reads ([`crate::block::BlockKernels::term_flux_block`]):
/// read `k` of the term (in [`TermInfo::reads`] order) as a [`SlotRows`] over the block's
/// sites.
pub trait SlotSource<'a, T: Real, const N: usize> {
    /// The orders of slot this source can stand for. A block kernel compiled for this source
    /// compiles only the terms whose reads are all of these orders and answers `None` for the
    /// others; a discretisation gives a source only to terms it can stand for, so that each
    /// potential's kernels are not compiled for sources they are never given.
    const ORDERS: SlotOrders = SlotOrders::ALL;
    /// One read's view of the block, resolved once before the site loop.
    type Rows: SlotRows<T, N>;
    /// Read `read` over `sites` sites.
    fn rows(&self, read: usize, sites: usize) -> Self::Rows;
    /// How many rows of values the source stands for (`N` per read), for the kernels' check
    /// of their inputs.
    fn row_count(&self) -> usize;
}

/// One body slot over a block of sites: its value at site `i`.
pub trait SlotRows<T: Real, const N: usize> {
    fn at(&self, i: usize) -> [T; N];
}

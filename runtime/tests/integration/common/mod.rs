//! Hand-written potentials with the exact formulas of the model (eqs. 12, 19, 24) and a few
//! that exercise the other placements, plus a small deterministic random generator. Stretch,
//! shear and bending also linearise their fluxes exactly (`term_flux_linear`); the others use
//! the provided central differences.
#![allow(dead_code, clippy::needless_range_loop, clippy::type_complexity)]

use frechet_runtime::kernel::{add, dot, norm, scale, sub, unit};
use frechet_runtime::{
    Axis, CoefficientError, Constraint, Field, Flux, Grid, Jet, Model, Potential, Real, Relation,
    Slot, TermInfo,
};

const J: Axis = Axis::Index(0);
const K: Axis = Axis::Index(1);

fn check_per_axis<T: Real, const M: usize>(
    potential: &'static str,
    name: &'static str,
    c: &[T; M],
) -> Result<(), CoefficientError> {
    for (j, v) in c.iter().enumerate() {
        if !(v.is_finite() && *v >= T::ZERO) {
            return Err(CoefficientError {
                potential,
                name,
                at: format!("[{j}]"),
                value: v.to_f64(),
            });
        }
    }
    Ok(())
}

/// The exact second variation of `c (|v| - S)^2` in `v` along `dv`, added to `out`:
/// `2c [(1 - S/|v|) dv + (S/|v|)(v̂·dv) v̂]`; returns the first variation
/// `2c (|v| - S)(v̂·dv)`. At `v = 0` the ratio is taken as zero (the fluxes' zero-vector
/// convention makes the flux there zero).
fn length_linear<T: Real, const N: usize>(
    c: T,
    v: [T; N],
    rest_len: T,
    dv: [T; N],
    out: &mut [T; N],
) -> T {
    let l = norm(v);
    let ratio = if l == T::ZERO { T::ZERO } else { rest_len / l };
    let u = unit(v, l);
    let along = dot(u, dv);
    let two_c = T::TWO * c;
    *out = add(
        *out,
        add(
            scale(two_c * (T::ONE - ratio), dv),
            scale(two_c * ratio * along, u),
        ),
    );
    two_c * (l - rest_len) * along
}

/// (B) stretch: `sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2`.
#[derive(Clone)]
pub struct Stretch<T, const M: usize> {
    pub c: [T; M],
}

static STRETCH_READS: [Slot; 1] = [Slot::D1(J)];
static STRETCH_TERMS: [TermInfo; 1] = [TermInfo {
    source: "sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2",
    outer: 1,
    inner: 0,
    constraints: &[],
    reads: &STRETCH_READS,
    rest_reads: &STRETCH_READS,
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for Stretch<T, M> {
    fn name(&self) -> &'static str {
        "Stretch"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &STRETCH_TERMS
    }
    fn term_density(&self, _: usize, i: &[usize], jet: &Jet<T, M, N>, rest: &Jet<T, M, N>) -> T {
        let j = i[0];
        let d = norm(jet.d1[j]) - norm(rest.d1[j]);
        self.c[j] * d * d
    }
    fn term_flux(
        &self,
        _: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T {
        let j = i[0];
        let l = norm(jet.d1[j]);
        let d = l - norm(rest.d1[j]);
        flux.d1[j] = add(
            flux.d1[j],
            scale(T::TWO * self.c[j] * d, unit(jet.d1[j], l)),
        );
        self.c[j] * d * d
    }
    fn term_flux_linear(
        &self,
        _: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        dir: &Jet<T, M, N>,
        dflux: &mut Flux<T, M, N>,
    ) -> T {
        let j = i[0];
        let s = norm(rest.d1[j]);
        length_linear(self.c[j], jet.d1[j], s, dir.d1[j], &mut dflux.d1[j])
    }
    fn euler_lagrange(&self) -> &'static str {
        "-2 sum(j) d_j(c[j] (1 - |d(s,j)|/|d(r,j)|) d(r,j))"
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        check_per_axis("Stretch", "c", &self.c)
    }
}

/// A linear spring along every axis: `sum(j) c[j] * |d(r, j)|^2` (stretch of zero rest
/// length, without the kink of `|d(r, j)|` at zero). Reads no rest shape.
#[derive(Clone)]
pub struct Spring<T, const M: usize> {
    pub c: [T; M],
}

static SPRING_TERMS: [TermInfo; 1] = [TermInfo {
    source: "sum(j) c[j] * |d(r, j)|^2",
    outer: 1,
    inner: 0,
    constraints: &[],
    reads: &STRETCH_READS,
    rest_reads: &[],
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for Spring<T, M> {
    fn name(&self) -> &'static str {
        "Spring"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &SPRING_TERMS
    }
    fn term_density(&self, _: usize, i: &[usize], jet: &Jet<T, M, N>, _: &Jet<T, M, N>) -> T {
        let j = i[0];
        self.c[j] * dot(jet.d1[j], jet.d1[j])
    }
    fn term_flux(
        &self,
        _: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        _: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T {
        let j = i[0];
        flux.d1[j] = add(flux.d1[j], scale(T::TWO * self.c[j], jet.d1[j]));
        self.c[j] * dot(jet.d1[j], jet.d1[j])
    }
    fn euler_lagrange(&self) -> &'static str {
        "-2 sum(j) d_j(c[j] d(r,j))"
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        check_per_axis("Spring", "c", &self.c)
    }
}

/// (C) shear: `sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2`.
#[derive(Clone)]
pub struct Shear<T, const M: usize> {
    pub c: [[T; M]; M],
}

static SHEAR_READS: [Slot; 2] = [Slot::D1(J), Slot::D1(K)];
static SHEAR_CONSTRAINTS: [Constraint; 1] = [Constraint {
    index: 1,
    relation: Relation::Ne,
    other: 0,
}];
static SHEAR_TERMS: [TermInfo; 1] = [TermInfo {
    source: "sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2",
    outer: 2,
    inner: 0,
    constraints: &SHEAR_CONSTRAINTS,
    reads: &SHEAR_READS,
    rest_reads: &SHEAR_READS,
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for Shear<T, M> {
    fn name(&self) -> &'static str {
        "Shear"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &SHEAR_TERMS
    }
    fn term_density(&self, _: usize, i: &[usize], jet: &Jet<T, M, N>, rest: &Jet<T, M, N>) -> T {
        let (j, k) = (i[0], i[1]);
        let d = dot(jet.d1[j], jet.d1[k]) - dot(rest.d1[j], rest.d1[k]);
        self.c[j][k] * d * d
    }
    fn term_flux(
        &self,
        _: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T {
        let (j, k) = (i[0], i[1]);
        let d = dot(jet.d1[j], jet.d1[k]) - dot(rest.d1[j], rest.d1[k]);
        let g = T::TWO * self.c[j][k] * d;
        flux.d1[j] = add(flux.d1[j], scale(g, jet.d1[k]));
        flux.d1[k] = add(flux.d1[k], scale(g, jet.d1[j]));
        self.c[j][k] * d * d
    }
    fn term_flux_linear(
        &self,
        _: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        dir: &Jet<T, M, N>,
        dflux: &mut Flux<T, M, N>,
    ) -> T {
        let (j, k) = (i[0], i[1]);
        let (a, b) = (jet.d1[j], jet.d1[k]);
        let (da, db) = (dir.d1[j], dir.d1[k]);
        let two_c = T::TWO * self.c[j][k];
        let d = dot(a, b) - dot(rest.d1[j], rest.d1[k]);
        let dd = dot(da, b) + dot(a, db);
        // δ(2c d b) = 2c (δd b + d δb), and the same for `a`.
        dflux.d1[j] = add(dflux.d1[j], add(scale(two_c * dd, b), scale(two_c * d, db)));
        dflux.d1[k] = add(dflux.d1[k], add(scale(two_c * dd, a), scale(two_c * d, da)));
        two_c * d * dd
    }
    fn euler_lagrange(&self) -> &'static str {
        ""
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        for j in 0..M {
            for k in 0..M {
                let v = self.c[j][k];
                if !(v.is_finite() && v >= T::ZERO) {
                    return Err(CoefficientError {
                        potential: "Shear",
                        name: "c",
                        at: format!("[{j}][{k}]"),
                        value: v.to_f64(),
                    });
                }
            }
        }
        Ok(())
    }
}

/// (A) bending: `sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2`.
#[derive(Clone)]
pub struct Bending<T, const M: usize> {
    pub c: [T; M],
}

static BENDING_READS: [Slot; 1] = [Slot::D2(J, J)];
static BENDING_TERMS: [TermInfo; 1] = [TermInfo {
    source: "sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2",
    outer: 1,
    inner: 0,
    constraints: &[],
    reads: &BENDING_READS,
    rest_reads: &BENDING_READS,
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for Bending<T, M> {
    fn name(&self) -> &'static str {
        "Bending"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &BENDING_TERMS
    }
    fn term_density(&self, _: usize, i: &[usize], jet: &Jet<T, M, N>, rest: &Jet<T, M, N>) -> T {
        let j = i[0];
        let d = norm(jet.d2[j][j]) - norm(rest.d2[j][j]);
        self.c[j] * d * d
    }
    fn term_flux(
        &self,
        _: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T {
        let j = i[0];
        let l = norm(jet.d2[j][j]);
        let d = l - norm(rest.d2[j][j]);
        flux.d2[j][j] = add(
            flux.d2[j][j],
            scale(T::TWO * self.c[j] * d, unit(jet.d2[j][j], l)),
        );
        self.c[j] * d * d
    }
    fn term_flux_linear(
        &self,
        _: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        dir: &Jet<T, M, N>,
        dflux: &mut Flux<T, M, N>,
    ) -> T {
        let j = i[0];
        let s = norm(rest.d2[j][j]);
        length_linear(
            self.c[j],
            jet.d2[j][j],
            s,
            dir.d2[j][j],
            &mut dflux.d2[j][j],
        )
    }
    fn euler_lagrange(&self) -> &'static str {
        ""
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        check_per_axis("Bending", "c", &self.c)
    }
}

/// An inner sum over all axes: `c * (|sum(j) d(r, j, j)| - |sum(j) d(s, j, j)|)^2`.
#[derive(Clone)]
pub struct Laplace<T> {
    pub c: T,
}

static LAPLACE_READS: [Slot; 1] = [Slot::D2(J, J)];
static LAPLACE_TERMS: [TermInfo; 1] = [TermInfo {
    source: "c * (|sum(j) d(r, j, j)| - |sum(j) d(s, j, j)|)^2",
    outer: 0,
    inner: 1,
    constraints: &[],
    reads: &LAPLACE_READS,
    rest_reads: &LAPLACE_READS,
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

fn laplacian<T: Real, const M: usize, const N: usize>(jet: &Jet<T, M, N>) -> [T; N] {
    let mut v = [T::ZERO; N];
    for j in 0..M {
        v = add(v, jet.d2[j][j]);
    }
    v
}

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for Laplace<T> {
    fn name(&self) -> &'static str {
        "Laplace"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &LAPLACE_TERMS
    }
    fn term_density(&self, _: usize, _: &[usize], jet: &Jet<T, M, N>, rest: &Jet<T, M, N>) -> T {
        let d = norm(laplacian(jet)) - norm(laplacian(rest));
        self.c * d * d
    }
    fn term_flux(
        &self,
        _: usize,
        _: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T {
        let l = laplacian(jet);
        let n = norm(l);
        let d = n - norm(laplacian(rest));
        let g = scale(T::TWO * self.c * d, unit(l, n));
        for j in 0..M {
            flux.d2[j][j] = add(flux.d2[j][j], g);
        }
        self.c * d * d
    }
    fn euler_lagrange(&self) -> &'static str {
        ""
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        check_per_axis("Laplace", "c", &[self.c])
    }
}

/// Mixed second derivatives: `sum(j, k != j) c * (|d(r, j, k)| - |d(s, j, k)|)^2`.
#[derive(Clone)]
pub struct Twist<T> {
    pub c: T,
}

static TWIST_READS: [Slot; 1] = [Slot::D2(J, K)];
static TWIST_TERMS: [TermInfo; 1] = [TermInfo {
    source: "sum(j, k != j) c * (|d(r, j, k)| - |d(s, j, k)|)^2",
    outer: 2,
    inner: 0,
    constraints: &SHEAR_CONSTRAINTS,
    reads: &TWIST_READS,
    rest_reads: &TWIST_READS,
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for Twist<T> {
    fn name(&self) -> &'static str {
        "Twist"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &TWIST_TERMS
    }
    fn term_density(&self, _: usize, i: &[usize], jet: &Jet<T, M, N>, rest: &Jet<T, M, N>) -> T {
        let (j, k) = (i[0], i[1]);
        let d = norm(jet.d2[j][k]) - norm(rest.d2[j][k]);
        self.c * d * d
    }
    fn term_flux(
        &self,
        _: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T {
        let (j, k) = (i[0], i[1]);
        let l = norm(jet.d2[j][k]);
        let d = l - norm(rest.d2[j][k]);
        flux.d2[j][k] = add(
            flux.d2[j][k],
            scale(T::TWO * self.c * d, unit(jet.d2[j][k], l)),
        );
        self.c * d * d
    }
    fn euler_lagrange(&self) -> &'static str {
        ""
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        check_per_axis("Twist", "c", &[self.c])
    }
}

/// Value slots and the fall-back placements, with a field coefficient and `q`:
/// term 0: `c(q) * |r - s|^2` (nodes);
/// term 1: `sum(j) (<r, d(r, j)> - <s, d(s, j)>)^2` (value averaged on j-edges);
/// term 2: `sum(j) <d(r, j), d(r, j, j)>^2` (centred first derivative at nodes).
#[derive(Clone)]
pub struct Mixed<T, const M: usize> {
    pub c: Field<T, M>,
}

static MIXED_V: [Slot; 1] = [Slot::Value];
static MIXED_VD: [Slot; 2] = [Slot::Value, Slot::D1(J)];
static MIXED_DD: [Slot; 2] = [Slot::D1(J), Slot::D2(J, J)];
static MIXED_TERMS: [TermInfo; 3] = [
    TermInfo {
        source: "c * |r - s|^2",
        outer: 0,
        inner: 0,
        constraints: &[],
        reads: &MIXED_V,
        rest_reads: &MIXED_V,
        uses_q: true,
        uses_t: false,
        cache_scalars: 0,
        cache_vectors: 0,
    },
    TermInfo {
        source: "sum(j) (<r, d(r, j)> - <s, d(s, j)>)^2",
        outer: 1,
        inner: 0,
        constraints: &[],
        reads: &MIXED_VD,
        rest_reads: &MIXED_VD,
        uses_q: false,
        uses_t: false,
        cache_scalars: 0,
        cache_vectors: 0,
    },
    TermInfo {
        source: "sum(j) <d(r, j), d(r, j, j)>^2",
        outer: 1,
        inner: 0,
        constraints: &[],
        reads: &MIXED_DD,
        rest_reads: &[],
        uses_q: false,
        uses_t: false,
        cache_scalars: 0,
        cache_vectors: 0,
    },
];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for Mixed<T, M> {
    fn name(&self) -> &'static str {
        "Mixed"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &MIXED_TERMS
    }
    fn term_density(&self, term: usize, i: &[usize], jet: &Jet<T, M, N>, rest: &Jet<T, M, N>) -> T {
        let mut flux = Flux::zero();
        self.term_flux(term, i, jet, rest, &mut flux)
    }
    fn term_flux(
        &self,
        term: usize,
        i: &[usize],
        jet: &Jet<T, M, N>,
        rest: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T {
        match term {
            0 => {
                let c = self.c.at(&jet.q);
                let d = sub(jet.r, rest.r);
                flux.r = add(flux.r, scale(T::TWO * c, d));
                c * dot(d, d)
            }
            1 => {
                let j = i[0];
                let d = dot(jet.r, jet.d1[j]) - dot(rest.r, rest.d1[j]);
                flux.r = add(flux.r, scale(T::TWO * d, jet.d1[j]));
                flux.d1[j] = add(flux.d1[j], scale(T::TWO * d, jet.r));
                d * d
            }
            _ => {
                let j = i[0];
                let d = dot(jet.d1[j], jet.d2[j][j]);
                flux.d1[j] = add(flux.d1[j], scale(T::TWO * d, jet.d2[j][j]));
                flux.d2[j][j] = add(flux.d2[j][j], scale(T::TWO * d, jet.d1[j]));
                d * d
            }
        }
    }
    fn euler_lagrange(&self) -> &'static str {
        ""
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        Ok(())
    }
}

/// A potential naming axis 2 literally: `|d(r, 2)|^2`.
pub struct AxisTwo;

static AXIS_TWO_READS: [Slot; 1] = [Slot::D1(Axis::Fixed(2))];
static AXIS_TWO_TERMS: [TermInfo; 1] = [TermInfo {
    source: "|d(r, 2)|^2",
    outer: 0,
    inner: 0,
    constraints: &[],
    reads: &AXIS_TWO_READS,
    rest_reads: &[],
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for AxisTwo {
    fn name(&self) -> &'static str {
        "AxisTwo"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &AXIS_TWO_TERMS
    }
    fn term_density(&self, _: usize, _: &[usize], jet: &Jet<T, M, N>, _: &Jet<T, M, N>) -> T {
        dot(jet.d1[2], jet.d1[2])
    }
    fn term_flux(
        &self,
        _: usize,
        _: &[usize],
        jet: &Jet<T, M, N>,
        _: &Jet<T, M, N>,
        flux: &mut Flux<T, M, N>,
    ) -> T {
        flux.d1[2] = add(flux.d1[2], scale(T::TWO, jet.d1[2]));
        dot(jet.d1[2], jet.d1[2])
    }
    fn euler_lagrange(&self) -> &'static str {
        ""
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        Ok(())
    }
}

/// xorshift64*: deterministic, dependency-free random numbers for tests.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    pub fn vector<const D: usize>(&mut self, scale: f64) -> [f64; D] {
        core::array::from_fn(|_| self.range(-scale, scale))
    }
}

/// Per-axis coefficients in [0.5, 1.5).
pub fn per_axis<const M: usize>(rng: &mut Rng) -> [f64; M] {
    core::array::from_fn(|_| rng.range(0.5, 1.5))
}

/// Symmetric per-pair coefficients in [0.5, 1.5).
pub fn per_pair<const M: usize>(rng: &mut Rng) -> [[f64; M]; M] {
    let mut c = [[0.0; M]; M];
    for j in 0..M {
        for k in j..M {
            c[j][k] = rng.range(0.5, 1.5);
            c[k][j] = c[j][k];
        }
    }
    c
}

/// A smooth, non-isometric embedding of q into R^N (for rest shapes and bodies).
pub fn smooth_map<const M: usize, const N: usize>(q: &[f64; M], phase: f64) -> [f64; N] {
    core::array::from_fn(|i| {
        let mut v = 0.0;
        for (a, &qa) in q.iter().enumerate() {
            let w = 1.0 + 0.3 * ((i + 2 * a) % 5) as f64;
            if i == a {
                v += qa * (1.0 + 0.2 * qa);
            }
            v += 0.15 * (w * qa + phase + i as f64).sin();
        }
        v
    })
}

/// A smooth rest shape and a random state near a stretched copy of it; nodes outside Q hold
/// NaN, so reading them poisons the result.
pub fn rest_and_state<const M: usize, const N: usize>(
    grid: &Grid<f64, M>,
    rng: &mut Rng,
) -> (Vec<[f64; N]>, Vec<[f64; N]>) {
    let mut rest = Vec::with_capacity(grid.len());
    let mut x = Vec::with_capacity(grid.len());
    for i in 0..grid.len() {
        if grid.is_inside(i) {
            let s: [f64; N] = smooth_map(&grid.q(i), 0.3);
            let noise: [f64; N] = rng.vector(0.05);
            rest.push(s);
            x.push(core::array::from_fn(|d| s[d] * 1.1 + noise[d]));
        } else {
            rest.push([f64::NAN; N]);
            x.push([f64::NAN; N]);
        }
    }
    (rest, x)
}

/// Checks `force` against minus the central differences (step 1e-6) of `energy` at `x`, on
/// every component of every node inside Q that `probe` accepts, each within 1e-6 of `scale`;
/// the force outside Q must be exactly zero. Returns the largest difference.
pub fn assert_force_is_minus_gradient<const M: usize, const N: usize>(
    name: &str,
    grid: &Grid<f64, M>,
    energy: impl Fn(&[[f64; N]]) -> f64,
    x: &mut [[f64; N]],
    force: &[[f64; N]],
    scale: f64,
    probe: impl Fn(usize) -> bool,
) -> f64 {
    let eps = 1e-6;
    let mut worst = 0.0f64;
    for i in 0..grid.len() {
        if !grid.is_inside(i) {
            assert_eq!(force[i], [0.0; N], "{name}: force outside Q at node {i}");
            continue;
        }
        if !probe(i) {
            continue;
        }
        for d in 0..N {
            let x0 = x[i][d];
            x[i][d] = x0 + eps;
            let ep = energy(x);
            x[i][d] = x0 - eps;
            let em = energy(x);
            x[i][d] = x0;
            let fd = -(ep - em) / (2.0 * eps);
            let err = (force[i][d] - fd).abs();
            worst = worst.max(err);
            assert!(
                err <= 1e-6 * scale,
                "{name}: node {i} comp {d}: force {} vs -dE/dx {fd} (scale {scale:.3e})",
                force[i][d]
            );
        }
    }
    worst
}

/// A random rotation of R^N: a product of Givens rotations in every plane.
pub fn rotation<const N: usize>(rng: &mut Rng) -> [[f64; N]; N] {
    let mut r = [[0.0; N]; N];
    for (i, row) in r.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for a in 0..N {
        for b in a + 1..N {
            let th = rng.range(-3.0, 3.0);
            let (c, s) = (th.cos(), th.sin());
            for row in r.iter_mut() {
                let (x, y) = (row[a], row[b]);
                row[a] = c * x - s * y;
                row[b] = s * x + c * y;
            }
        }
    }
    r
}

/// A random rigid motion `p -> R p + b` applied to `x`: the rotation `R` and the moved points.
pub fn rigid_motion<const N: usize>(
    rng: &mut Rng,
    x: &[[f64; N]],
) -> ([[f64; N]; N], Vec<[f64; N]>) {
    let rot = rotation::<N>(rng);
    let shift: [f64; N] = rng.vector(5.0);
    let moved = x
        .iter()
        .map(|p| core::array::from_fn(|i| (0..N).map(|k| rot[i][k] * p[k]).sum::<f64>() + shift[i]))
        .collect();
    (rot, moved)
}

/// Asserts that the forces `f` at the points `x` have no net component along any axis and
/// no net torque in any plane, relative to their scale; returns that scale (the sum of the
/// absolute force components).
pub fn assert_balanced<const M: usize, const N: usize>(
    name: &str,
    grid: &Grid<f64, M>,
    x: &[[f64; N]],
    f: &[[f64; N]],
) -> f64 {
    let fscale: f64 = grid
        .nodes()
        .map(|i| f[i].iter().map(|v| v.abs()).sum::<f64>())
        .sum();
    let xscale = grid
        .nodes()
        .flat_map(|i| x[i])
        .fold(0.0f64, |m, v| m.max(v.abs()));
    for d in 0..N {
        let net: f64 = grid.nodes().map(|i| f[i][d]).sum();
        assert!(
            net.abs() <= 1e-12 * fscale,
            "{name}: net force {net} along {d} (scale {fscale:.3e})"
        );
    }
    for a in 0..N {
        for b in a + 1..N {
            let torque: f64 = grid
                .nodes()
                .map(|i| x[i][a] * f[i][b] - x[i][b] * f[i][a])
                .sum();
            assert!(
                torque.abs() <= 1e-12 * fscale * xscale,
                "{name}: torque {torque} in plane ({a}, {b})"
            );
        }
    }
    fscale
}

/// Runs `f` on a fresh pool of `threads` threads.
pub fn in_pool<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// The model's rest shape with small random noise drawn from `seed`.
pub fn near_rest<const M: usize, const N: usize>(
    model: &Model<f64, M, N>,
    seed: u64,
) -> Vec<[f64; N]> {
    let mut rng = Rng::new(seed);
    model
        .rest_shape()
        .iter()
        .map(|s| {
            let n: [f64; N] = rng.vector(0.02);
            core::array::from_fn(|d| s[d] + n[d])
        })
        .collect()
}

/// The internal force and energy at `x` (the energy returned by the force pass, then the
/// energy on its own), computed on a pool of `threads` threads.
pub fn internal_in_pool<const M: usize, const N: usize>(
    model: &Model<f64, M, N>,
    x: &[[f64; N]],
    threads: usize,
) -> (Vec<[f64; N]>, f64, f64) {
    in_pool(threads, || {
        let mut f = vec![[0.0; N]; model.grid().len()];
        let e = model.internal_force(x, 0.0, &mut f).unwrap();
        let e2 = model.internal_energy(x, 0.0).unwrap();
        (f, e, e2)
    })
}

/// Asserts that two results of [`internal_in_pool`] agree bit for bit; `threads` names the
/// second one's pool in the messages.
pub fn assert_same_bits<const N: usize>(
    one: &(Vec<[f64; N]>, f64, f64),
    other: &(Vec<[f64; N]>, f64, f64),
    threads: usize,
) {
    let (f1, e1, g1) = one;
    let (f2, e2, g2) = other;
    assert_eq!(
        e1.to_bits(),
        e2.to_bits(),
        "energy from force, {threads} threads"
    );
    assert_eq!(g1.to_bits(), g2.to_bits(), "energy, {threads} threads");
    assert_same_force_bits(f1, f2, &format!("{threads} threads"));
}

/// Asserts that two per-node arrays agree bit for bit (and in length); `what` names the
/// second in the messages.
pub fn assert_same_force_bits<const N: usize>(one: &[[f64; N]], other: &[[f64; N]], what: &str) {
    assert_eq!(one.len(), other.len(), "{what}: lengths");
    for (i, (a, b)) in one.iter().zip(other).enumerate() {
        for d in 0..N {
            assert_eq!(a[d].to_bits(), b[d].to_bits(), "node {i} comp {d}, {what}");
        }
    }
}

/// The flat unit sheet in the plane `z = 0` on a `cells × cells` grid, the stage of the
/// zig-zag tests.
pub fn flat_sheet(cells: usize) -> (Grid<f64, 2>, Vec<[f64; 3]>) {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [cells, cells]).unwrap();
    let flat = (0..grid.len())
        .map(|i| [grid.q(i)[0], grid.q(i)[1], 0.0])
        .collect();
    (grid, flat)
}

/// The sign a zig-zag gives the node with this multi-index.
pub type SignPattern = fn([usize; 2]) -> f64;

/// The finest oscillations a grid can carry, as the sign each node takes: the modes a scheme
/// with a blind spot would let through at no cost.
pub const ZIGZAG_PATTERNS: [(&str, SignPattern); 3] = [
    ("checkerboard", |p| alternate(p[0] + p[1])),
    ("stripes along 0", |p| alternate(p[0])),
    ("stripes along 1", |p| alternate(p[1])),
];

/// The directions a zig-zag moves nodes along: in the plane of the sheet and out of it.
pub const ZIGZAG_DIRECTIONS: [[f64; 3]; 4] = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [1.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
];

fn alternate(k: usize) -> f64 {
    if k % 2 == 0 {
        1.0
    } else {
        -1.0
    }
}

/// `flat` with every node moved by `amp` along `dir`, signed by `pattern`.
pub fn zigzag(
    grid: &Grid<f64, 2>,
    flat: &[[f64; 3]],
    pattern: SignPattern,
    dir: [f64; 3],
    amp: f64,
) -> Vec<[f64; 3]> {
    (0..grid.len())
        .map(|i| {
            let s = pattern(grid.multi_index(i)) * amp;
            core::array::from_fn(|d| flat[i][d] + s * dir[d])
        })
        .collect()
}

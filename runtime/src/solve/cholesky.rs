//! Sparse direct Cholesky of a [`FreeSystem`] by faer: a supernodal `L Lᵀ` after a
//! fill-reducing ordering. Everything that depends on the pattern only, which a model's
//! systems share, is done once and kept: the ordering (faer's approximate minimum degree),
//! the lower triangle of the reordered matrix as a pattern with, for each of its entries, where
//! its value lies in the system, the symbolic factorisation of that pattern, the factor's and
//! the workspace's memory. A numeric factorisation then gathers the values in factor order
//! and factorises them in place: no permutation of the matrix by faer and no allocation per
//! solve.
//!
//! The factorisation is done in `f64` ([`FactorPrecision::Double`]) or in `f32` with the solution
//! refined in `f64` ([`FactorPrecision::Mixed`]): the factorisation is most of an implicit step, and
//! in `f32` it moves half the bytes and does twice the lanes of arithmetic. Each refinement
//! `x += L̃⁻ᵀ L̃⁻¹ (b − A x)`, its residual in `f64`, gains the digits the `f32` factor resolves
//! (four to five on the stiff cloth, whose first solve leaves `|b − A x| / |b|` about 1e-5),
//! until the residual meets the tolerance. Where the `f32` factorisation fails or its
//! refinement stalls (a system too ill-conditioned for `f32`, or one that only `f64` sees as
//! positive definite), the system is factorised again in `f64`, so that whether a system is
//! positive definite is always `f64`'s answer.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::traits::ComplexField;
use faer::{Conj, MatMut, Par, Side};

use super::{norm, FactorPrecision, FreeSystem, LinearError, LinearReport};

/// The most refinements of a mixed solve before it factorises in `f64` instead.
const MAX_REFINEMENTS: usize = 8;

/// A refinement that does not at least halve the residual has stalled: the `f32` factor does
/// not resolve the system.
const STALLED: f64 = 0.5;

/// A factorisation's analysis and memory, kept for the pattern it was made for.
#[derive(Debug, Default)]
pub struct Cholesky {
    /// The id of the system pattern the analysis is for ([`FreeSystem::pattern_id`]).
    pattern_id: u64,
    analysis: Option<Analysis>,
}

impl Clone for Cholesky {
    /// An empty one: the analysis is redone on the copy's first solve.
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// What a pattern's factorisations share.
struct Analysis {
    /// `forward[i]`: the system's unknown at place `i` of the factor's order.
    forward: Vec<usize>,
    /// The reordered matrix's lower triangle, compressed by columns (rows ascending).
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// For each entry of that triangle, the index of its value in the system's `val` (from the
    /// system's own lower triangle, as faer's permutation read it).
    source: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    /// The numeric factorisations in each precision (each sized on its first use).
    single: Factor<f32>,
    double: Factor<f64>,
    /// Which of them holds the factorisation of the last matrix given (a failed one leaves
    /// its factor partly overwritten).
    factored: Option<Held>,
    /// `b − A x` and its correction, for refinement.
    residual: Vec<f64>,
    correction: Vec<f64>,
    stack: MemBuffer,
}

/// Which factor holds the last matrix's factorisation.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Held {
    Single,
    Double,
}

impl std::fmt::Debug for Analysis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Analysis")
            .field("unknowns", &self.forward.len())
            .field("entries", &self.row_idx.len())
            .field("factor_entries", &self.symbolic.len_val())
            .finish_non_exhaustive()
    }
}

/// The scalars a factor is kept in.
trait FactorScalar: ComplexField<Real = Self> + faer::traits::RealField + Copy + Default {
    fn from_f64(x: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl FactorScalar for f32 {
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl FactorScalar for f64 {
    fn from_f64(x: f64) -> Self {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
}

/// One numeric factorisation: the reordered values, the factor, and the reordered
/// right-hand side. Values are stored times `scale` (a power of two, exact), which brings an
/// `f64` system into `f32`'s range.
#[derive(Debug, Default)]
struct Factor<T> {
    values: Vec<T>,
    factor: Vec<T>,
    rhs: Vec<T>,
    scale: f64,
}

/// The power of two nearest below `1 / x` (1 where `x` is zero or not finite): dividing by it
/// brings `x` to `[1, 2)` without rounding.
fn power_of_two_scale(x: f64) -> f64 {
    if x.is_finite() && x > 0.0 {
        (-(x.log2().floor())).exp2()
    } else {
        1.0
    }
}

impl<T: FactorScalar> Factor<T> {
    /// Factorises the system's values `val` (times `scale`) in place of the last ones.
    fn factorise(
        &mut self,
        pattern: (&[usize], &[usize], &[usize]),
        symbolic: &SymbolicCholesky<usize>,
        val: &[f64],
        scale: f64,
        stack: &mut MemBuffer,
    ) -> Result<(), LinearError> {
        let (col_ptr, row_idx, source) = pattern;
        let n = col_ptr.len() - 1;
        self.values.resize(source.len(), T::default());
        self.factor.resize(symbolic.len_val(), T::default());
        self.rhs.resize(n, T::default());
        self.scale = scale;
        for (v, &p) in self.values.iter_mut().zip(source) {
            *v = T::from_f64(val[p] * scale);
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        let mat = SparseColMatRef::new(pattern, &self.values);
        symbolic
            .factorize_numeric_llt(
                &mut self.factor,
                mat,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(stack),
                Default::default(),
            )
            .map(|_| ())
            .map_err(|LltError::NonPositivePivot { .. }| LinearError::NotPositiveDefinite)
    }

    /// `x = A⁻¹ b` by this factor (reordered in, solved, reordered out). `b` is scaled by a
    /// power of two into `T`'s range on the way in, and back on the way out.
    fn substitute(
        &mut self,
        symbolic: &SymbolicCholesky<usize>,
        forward: &[usize],
        b: &[f64],
        x: &mut [f64],
        stack: &mut MemBuffer,
    ) {
        let n = forward.len();
        let b_scale = power_of_two_scale(b.iter().fold(0.0f64, |m, v| m.max(v.abs())));
        for (r, &f) in self.rhs.iter_mut().zip(forward) {
            *r = T::from_f64(b[f] * b_scale);
        }
        let llt = LltRef::<'_, usize, T>::new(symbolic, &self.factor);
        let rhs = MatMut::from_column_major_slice_mut(&mut self.rhs, n, 1);
        llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(stack));
        // (s A)⁻¹ (t b) = (s / t) A⁻¹ b.
        let unscale = self.scale / b_scale;
        for (&r, &f) in self.rhs.iter().zip(forward) {
            x[f] = r.to_f64() * unscale;
        }
    }
}

impl Analysis {
    fn new(a: &FreeSystem) -> Result<Self, LinearError> {
        let n = a.unknowns();
        let failed = |e: faer::sparse::FaerError| LinearError::Factorisation(format!("{e:?}"));
        // The ordering faer would choose, from the system's lower triangle.
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &a.row_ptr, None, &a.col);
        let ordered = factorize_symbolic_cholesky(
            sym,
            Side::Lower,
            SymmetricOrdering::Amd,
            Default::default(),
        )
        .map_err(failed)?;
        let (forward, inverse): (Vec<usize>, Vec<usize>) = match ordered.perm() {
            Some(p) => {
                let (f, i) = p.arrays();
                (f.to_vec(), i.to_vec())
            }
            None => ((0..n).collect(), (0..n).collect()),
        };
        // Each entry `(r, c)`, `c ≤ r`, of the system's lower triangle (its index `p` in the
        // system) lands at `(i, j)` = `(inverse[r], inverse[c])` of the reordered matrix.
        let inverse = &inverse;
        let entries = || {
            (0..n).flat_map(move |r| {
                (a.row_ptr[r]..a.row_ptr[r + 1])
                    .filter(move |&p| a.col[p] <= r)
                    .map(move |p| (inverse[r], inverse[a.col[p]], p))
            })
        };
        // The reordered lower triangle for the numeric factorisation, and the same pattern as
        // the upper triangle, which faer's analysis without a reordering reads.
        let (col_ptr, row_idx, source) =
            compress(n, entries().map(|(i, j, p)| (i.min(j), i.max(j), p)));
        let (upper_ptr, upper_idx, _) =
            compress(n, entries().map(|(i, j, p)| (i.max(j), i.min(j), p)));
        let upper = SymbolicSparseColMatRef::new_checked(n, n, &upper_ptr, None, &upper_idx);
        let symbolic = factorize_symbolic_cholesky(
            upper,
            Side::Upper,
            SymmetricOrdering::Identity,
            Default::default(),
        )
        .map_err(failed)?;
        let scratch = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
            symbolic.factorize_numeric_llt_scratch::<f32>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f32>(1, Par::Seq),
        ]);
        Ok(Self {
            forward,
            single: Factor::default(),
            double: Factor::default(),
            factored: None,
            residual: vec![0.0; n],
            correction: vec![0.0; n],
            stack: MemBuffer::new(scratch),
            col_ptr,
            row_idx,
            source,
            symbolic,
        })
    }

    /// `x = A⁻¹ b` by the factor held.
    fn substitute(&mut self, held: Held, b: &[f64], x: &mut [f64]) {
        match held {
            Held::Single => {
                self.single
                    .substitute(&self.symbolic, &self.forward, b, x, &mut self.stack)
            }
            Held::Double => {
                self.double
                    .substitute(&self.symbolic, &self.forward, b, x, &mut self.stack)
            }
        }
    }

    /// The `f32` factorisation and refinement of a mixed solve: the relative residual and the
    /// refinements it took, or `None` where the `f32` factor does not solve `A` to
    /// `tolerance` (`x` is then to be overwritten).
    fn mixed(
        &mut self,
        a: &FreeSystem,
        b: &[f64],
        x: &mut [f64],
        tolerance: f64,
    ) -> Option<(f64, usize)> {
        // The largest entry of a positive definite matrix is on its diagonal: that of any
        // other is only a scale.
        let largest = a.val.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = power_of_two_scale(largest);
        let pattern = (&self.col_ptr[..], &self.row_idx[..], &self.source[..]);
        self.single
            .factorise(pattern, &self.symbolic, &a.val, scale, &mut self.stack)
            .ok()?;
        self.factored = Some(Held::Single);
        let norm_b = norm(b);
        if norm_b == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return Some((0.0, 0));
        }
        self.substitute(Held::Single, b, x);
        let mut last = f64::INFINITY;
        for refinements in 0..=MAX_REFINEMENTS {
            a.mul(x, &mut self.residual);
            for (r, &b) in self.residual.iter_mut().zip(b) {
                *r = b - *r;
            }
            let relative = norm(&self.residual) / norm_b;
            if relative <= tolerance {
                return Some((relative, refinements));
            }
            let progressing = relative.is_finite() && relative <= STALLED * last;
            if !progressing || refinements == MAX_REFINEMENTS {
                return None;
            }
            last = relative;
            self.single.substitute(
                &self.symbolic,
                &self.forward,
                &self.residual,
                &mut self.correction,
                &mut self.stack,
            );
            for (x, c) in x.iter_mut().zip(&self.correction) {
                *x += c;
            }
        }
        None
    }
}

/// `(column, row, value index)` entries of an `n × n` pattern compressed by columns, rows
/// ascending: column pointers, row indices, and each entry's value index.
fn compress(
    n: usize,
    entries: impl Iterator<Item = (usize, usize, usize)> + Clone,
) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let mut col_ptr = vec![0usize; n + 1];
    for (j, _, _) in entries.clone() {
        col_ptr[j + 1] += 1;
    }
    for j in 0..n {
        col_ptr[j + 1] += col_ptr[j];
    }
    let mut fill = col_ptr.clone();
    let mut placed = vec![(0usize, 0usize); col_ptr[n]];
    for (j, i, p) in entries {
        placed[fill[j]] = (i, p);
        fill[j] += 1;
    }
    for j in 0..n {
        placed[col_ptr[j]..col_ptr[j + 1]].sort_unstable_by_key(|e| e.0);
    }
    let (rows, values) = placed.into_iter().unzip();
    (col_ptr, rows, values)
}

impl Cholesky {
    /// Factorises `A` (its lower triangle: `A` is symmetric, stored as CSR) in `precision`
    /// and solves `A x = b`. The report counts the refinements of a mixed solve and its
    /// relative residual (0 for an `f64` factorisation, exact to rounding).
    pub fn solve(
        &mut self,
        a: &FreeSystem,
        b: &[f64],
        x: &mut [f64],
        precision: FactorPrecision,
    ) -> Result<LinearReport, LinearError> {
        if self.analysis.is_none() || self.pattern_id != a.pattern_id() {
            self.analysis = None;
            self.analysis = Some(Analysis::new(a)?);
            self.pattern_id = a.pattern_id();
        }
        let an = self.analysis.as_mut().expect("analysed above");
        an.factored = None;
        if let FactorPrecision::Mixed { relative_tolerance } = precision {
            if let Some((relative_residual, iterations)) = an.mixed(a, b, x, relative_tolerance) {
                return Ok(LinearReport {
                    iterations,
                    relative_residual,
                });
            }
            an.factored = None;
        }
        let pattern = (&an.col_ptr[..], &an.row_idx[..], &an.source[..]);
        an.double
            .factorise(pattern, &an.symbolic, &a.val, 1.0, &mut an.stack)?;
        an.factored = Some(Held::Double);
        an.substitute(Held::Double, b, x);
        Ok(LinearReport {
            iterations: 0,
            relative_residual: 0.0,
        })
    }

    /// Solves `A x = b` with the factorisation of the last matrix [`Cholesky::solve`]
    /// factorised (two triangular solves, no refinement: the matrix is not at hand): `false`
    /// where there is none.
    pub fn solve_factored(&mut self, b: &[f64], x: &mut [f64]) -> bool {
        match &mut self.analysis {
            Some(an) if b.len() == an.forward.len() => match an.factored {
                Some(held) => {
                    an.substitute(held, b, x);
                    true
                }
                None => false,
            },
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `shift I + L` on a `side × side` grid of scalar unknowns, `L` the five-point Laplacian
    /// with free (Neumann) edges, times `scale`: positive definite for `shift > 0`, its
    /// condition number about `8 / shift`.
    fn laplacian(side: usize, shift: f64, scale: f64) -> FreeSystem {
        let n = side * side;
        let (mut row_ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for r in 0..n {
            let (i, j) = (r / side, r % side);
            let mut neighbours = Vec::new();
            if i > 0 {
                neighbours.push(r - side);
            }
            if j > 0 {
                neighbours.push(r - 1);
            }
            if j + 1 < side {
                neighbours.push(r + 1);
            }
            if i + 1 < side {
                neighbours.push(r + side);
            }
            let degree = neighbours.len() as f64;
            neighbours.push(r);
            neighbours.sort_unstable();
            for c in neighbours {
                col.push(c);
                val.push(scale * if c == r { shift + degree } else { -1.0 });
            }
            row_ptr.push(col.len());
        }
        FreeSystem::from_csr(row_ptr, col, val)
    }

    fn rhs(n: usize) -> Vec<f64> {
        (0..n).map(|i| (0.37 * i as f64).sin() + 0.1).collect()
    }

    fn relative_residual(a: &FreeSystem, b: &[f64], x: &[f64]) -> f64 {
        let mut ax = vec![0.0; b.len()];
        a.mul(x, &mut ax);
        let r: Vec<f64> = ax.iter().zip(b).map(|(ax, b)| b - ax).collect();
        norm(&r) / norm(b)
    }

    const MIXED: FactorPrecision = FactorPrecision::Mixed {
        relative_tolerance: 1e-11,
    };

    #[test]
    fn a_mixed_solve_meets_its_tolerance_and_agrees_with_double() {
        let a = laplacian(30, 1e-3, 1.0);
        let b = rhs(a.unknowns());
        let (mut mixed, mut double) = (vec![0.0; b.len()], vec![0.0; b.len()]);
        let mut cholesky = Cholesky::default();
        let report = cholesky.solve(&a, &b, &mut mixed, MIXED).unwrap();
        // Refined from the f32 factor: a measured residual, at least one refinement (an f32
        // solve alone leaves about κ ε_f32 ≈ 1e-4).
        assert!(report.relative_residual > 0.0 && report.relative_residual <= 1e-11);
        assert!(report.iterations >= 1, "{report:?}");
        assert_eq!(report.relative_residual, relative_residual(&a, &b, &mixed));
        cholesky
            .solve(&a, &b, &mut double, FactorPrecision::Double)
            .unwrap();
        let size = double.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        // Both solve to their residual; κ ≈ 1e4 turns a residual of 1e-11 into 1e-7.
        for (m, d) in mixed.iter().zip(&double) {
            assert!((m - d).abs() <= 1e-7 * size, "{m} vs {d}");
        }
    }

    #[test]
    fn systems_outside_the_range_of_f32_are_scaled_into_it() {
        for scale in [1e60, 1e-60] {
            let a = laplacian(12, 1e-2, scale);
            let b: Vec<f64> = rhs(a.unknowns()).iter().map(|b| b * scale).collect();
            let mut x = vec![0.0; b.len()];
            let report = Cholesky::default().solve(&a, &b, &mut x, MIXED).unwrap();
            assert!(
                report.relative_residual > 0.0 && report.relative_residual <= 1e-11,
                "scale {scale:e}: {report:?}"
            );
        }
    }

    #[test]
    fn a_system_too_ill_conditioned_for_f32_is_factorised_in_f64() {
        // κ ≈ 1e13: the f32 factor fails or its refinement stalls.
        let a = laplacian(12, 1e-12, 1.0);
        let b = rhs(a.unknowns());
        let mut x = vec![0.0; b.len()];
        let report = Cholesky::default().solve(&a, &b, &mut x, MIXED).unwrap();
        assert_eq!(report.iterations, 0, "{report:?}");
        assert_eq!(report.relative_residual, 0.0, "{report:?}");
        // The f64 factorisation's own answer, bit for bit.
        let mut double = vec![0.0; b.len()];
        Cholesky::default()
            .solve(&a, &b, &mut double, FactorPrecision::Double)
            .unwrap();
        assert_eq!(x, double);
    }

    #[test]
    fn an_indefinite_system_is_refused_in_either_precision() {
        let a = laplacian(8, -0.5, 1.0);
        let b = rhs(a.unknowns());
        let mut x = vec![0.0; b.len()];
        for precision in [FactorPrecision::Double, MIXED] {
            let mut cholesky = Cholesky::default();
            assert_eq!(
                cholesky.solve(&a, &b, &mut x, precision),
                Err(LinearError::NotPositiveDefinite)
            );
            // Nothing is held to solve with after a failure.
            assert!(!cholesky.solve_factored(&b, &mut x));
        }
    }

    #[test]
    fn the_factor_held_solves_again_without_the_matrix() {
        let a = laplacian(10, 1e-2, 1.0);
        let b = rhs(a.unknowns());
        for precision in [FactorPrecision::Double, MIXED] {
            let mut cholesky = Cholesky::default();
            let (mut x, mut again) = (vec![0.0; b.len()], vec![0.0; b.len()]);
            cholesky.solve(&a, &b, &mut x, precision).unwrap();
            assert!(cholesky.solve_factored(&b, &mut again));
            // The factor alone, unrefined: to the rounding of its precision times κ ≈ 1e3.
            let allowed = match precision {
                FactorPrecision::Double => 1e-12,
                FactorPrecision::Mixed { .. } => 1e-3,
            };
            assert!(
                relative_residual(&a, &b, &again) <= allowed,
                "{precision:?}"
            );
        }
    }

    #[test]
    fn a_matrix_with_a_nan_gets_the_answer_of_f64() {
        let mut a = laplacian(6, 1e-2, 1.0);
        a.val[7] = f64::NAN;
        let b = rhs(a.unknowns());
        let (mut mixed, mut double) = (vec![0.0; b.len()], vec![0.0; b.len()]);
        let m = Cholesky::default().solve(&a, &b, &mut mixed, MIXED);
        let d = Cholesky::default().solve(&a, &b, &mut double, FactorPrecision::Double);
        assert_eq!(m, d);
        if d.is_ok() {
            assert_eq!(format!("{mixed:?}"), format!("{double:?}"));
        }
    }

    #[test]
    fn a_zero_right_hand_side_gives_zero() {
        let a = laplacian(6, 1e-2, 1.0);
        let b = vec![0.0; a.unknowns()];
        let mut x = vec![1.0; b.len()];
        let report = Cholesky::default().solve(&a, &b, &mut x, MIXED).unwrap();
        assert!(x.iter().all(|&x| x == 0.0), "{report:?}");
    }
}

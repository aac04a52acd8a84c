//! Sparse direct Cholesky of a [`FreeSystem`] by faer: a supernodal `L Lᵀ` after a
//! fill-reducing ordering. Everything that depends on the pattern only, which a model's
//! systems share, is done once and kept: the ordering (faer's approximate minimum degree),
//! the lower triangle of the reordered matrix as a pattern with, for each of its entries, where
//! its value lies in the system, the symbolic factorisation of that pattern, the factor's and
//! the workspace's memory. A numeric factorisation then gathers the values in factor order
//! and factorises them in place: no permutation of the matrix by faer and no allocation per
//! solve.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use super::{FreeSystem, LinearError, LinearReport};

/// A factorisation's analysis and memory, kept for the pattern it was made for.
#[derive(Debug, Default)]
pub struct Cholesky {
    /// The system pattern the analysis is for.
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    analysis: Option<Analysis>,
}

impl Clone for Cholesky {
    /// A copy of the pattern only: the analysis is redone on the copy's first solve.
    fn clone(&self) -> Self {
        Self {
            row_ptr: self.row_ptr.clone(),
            col: self.col.clone(),
            analysis: None,
        }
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
    values: Vec<f64>,
    factor: Vec<f64>,
    /// Whether `factor` holds the factorisation of the last matrix given (a failed one leaves
    /// it partly overwritten).
    factored: bool,
    rhs: Vec<f64>,
    stack: MemBuffer,
}

impl std::fmt::Debug for Analysis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Analysis")
            .field("unknowns", &self.forward.len())
            .field("entries", &self.row_idx.len())
            .field("factor_entries", &self.factor.len())
            .finish_non_exhaustive()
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
        let nnz = row_idx.len();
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
        ]);
        Ok(Self {
            forward,
            factor: vec![0.0; symbolic.len_val()],
            factored: false,
            values: vec![0.0; nnz],
            rhs: vec![0.0; n],
            stack: MemBuffer::new(scratch),
            col_ptr,
            row_idx,
            source,
            symbolic,
        })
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
    /// Factorises `A` (its lower triangle: `A` is symmetric, stored as CSR) and solves
    /// `A x = b`.
    pub fn solve(
        &mut self,
        a: &FreeSystem,
        b: &[f64],
        x: &mut [f64],
    ) -> Result<LinearReport, LinearError> {
        let n = a.unknowns();
        if self.analysis.is_none() || !a.same_pattern(&self.row_ptr, &self.col) {
            self.analysis = Some(Analysis::new(a)?);
            self.row_ptr.clone_from(&a.row_ptr);
            self.col.clone_from(&a.col);
        }
        let an = self.analysis.as_mut().expect("analysed above");
        for (v, &p) in an.values.iter_mut().zip(&an.source) {
            *v = a.val[p];
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &an.col_ptr, None, &an.row_idx);
        let mat = SparseColMatRef::new(pattern, &an.values);
        let stack = MemStack::new(&mut an.stack);
        an.factored = false;
        an.symbolic
            .factorize_numeric_llt(
                &mut an.factor,
                mat,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .map_err(|LltError::NonPositivePivot { .. }| LinearError::NotPositiveDefinite)?;
        an.factored = true;
        an.substitute(b, x);
        Ok(LinearReport {
            iterations: 0,
            relative_residual: 0.0,
        })
    }

    /// Solves `A x = b` with the factorisation of the last matrix [`Cholesky::solve`]
    /// factorised (two triangular solves): `false` where there is none.
    pub fn solve_factored(&mut self, b: &[f64], x: &mut [f64]) -> bool {
        match &mut self.analysis {
            Some(an) if an.factored && b.len() == an.forward.len() => {
                an.substitute(b, x);
                true
            }
            _ => false,
        }
    }
}

impl Analysis {
    /// `x = A⁻¹ b` by the factor held (reordered in, solved, reordered out).
    fn substitute(&mut self, b: &[f64], x: &mut [f64]) {
        let n = self.forward.len();
        for (r, &f) in self.rhs.iter_mut().zip(&self.forward) {
            *r = b[f];
        }
        let llt = LltRef::<'_, usize, f64>::new(&self.symbolic, &self.factor);
        let rhs = MatMut::from_column_major_slice_mut(&mut self.rhs, n, 1);
        llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut self.stack));
        for (&r, &f) in self.rhs.iter().zip(&self.forward) {
            x[f] = r;
        }
    }
}

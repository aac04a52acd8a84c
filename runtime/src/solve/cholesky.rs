//! Sparse direct Cholesky of a [`FreeSystem`] by faer: a supernodal `L Lᵀ` after a
//! fill-reducing ordering. The symbolic analysis (ordering, elimination tree, supernodes)
//! depends on the pattern only, which a model's systems share, so it is done once and reused
//! for every numeric factorisation after.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

use super::{FreeSystem, LinearError, LinearReport};

/// A factorisation's analysis, kept for the pattern it was made for.
#[derive(Clone, Debug, Default)]
pub struct Cholesky {
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    symbolic: Option<SymbolicLlt<usize>>,
}

impl Cholesky {
    /// Factorises `A` (its lower triangle: `A` is symmetric, stored as CSR, which is the CSC of
    /// its transpose) and solves `A x = b`.
    pub fn solve(
        &mut self,
        a: &FreeSystem,
        b: &[f64],
        x: &mut [f64],
    ) -> Result<LinearReport, LinearError> {
        let n = a.unknowns();
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &a.row_ptr, None, &a.col);
        if self.symbolic.is_none() || !a.same_pattern(&self.row_ptr, &self.col) {
            let analysis = SymbolicLlt::try_new(sym, Side::Lower)
                .map_err(|e| LinearError::Factorisation(format!("{e:?}")))?;
            self.symbolic = Some(analysis);
            self.row_ptr.clone_from(&a.row_ptr);
            self.col.clone_from(&a.col);
        }
        let symbolic = self.symbolic.clone().expect("analysed above");
        let mat = SparseColMatRef::new(sym, &a.val);
        let llt = Llt::try_new_with_symbolic(symbolic, mat, Side::Lower).map_err(|e| match e {
            faer::sparse::linalg::LltError::Numeric(_) => LinearError::NotPositiveDefinite,
            other => LinearError::Factorisation(format!("{other:?}")),
        })?;
        x.copy_from_slice(b);
        llt.solve_in_place(MatMut::from_column_major_slice_mut(x, n, 1));
        Ok(LinearReport {
            iterations: 0,
            relative_residual: 0.0,
        })
    }
}

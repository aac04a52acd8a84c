//! The assembled second variation of a discrete energy as a sparse symmetric matrix of
//! `N × N` blocks, one block per pair of nodes that share a site's stencil.

use std::sync::Arc;

use rayon::prelude::*;

use crate::real::Real;

/// A symmetric matrix over the nodes of a grid in block CSR form: block row `n` holds the
/// `N × N` blocks `∂²E/∂x_n∂x_m` for the nodes `m` that share some site's stencil with `n`,
/// in increasing `m`.
///
/// Block `b` (the `b`-th stored block, row after row) is column node `cols()[b]` and
/// occupies `values()[b * N * N ..][.. N * N]`, row-major: entry `(c1, c2)` is
/// `∂²E/∂x_{n,c1}∂x_{m,c2}`. Rows of nodes outside Q and of pinned nodes (for a model's
/// Hessian) are empty, and so are their columns.
///
/// The pattern (`row_ptr`, `cols`) is shared between the matrices of one model: cloning a
/// matrix, or assembling another, copies only its values.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseHessian<T, const N: usize> {
    nodes: usize,
    row_ptr: Arc<[usize]>,
    cols: Arc<[usize]>,
    values: Vec<T>,
}

impl<T: Real, const N: usize> SparseHessian<T, N> {
    /// The matrix from its block CSR parts; `row_ptr` has `nodes + 1` entries, each row's
    /// columns increase.
    pub(crate) fn from_parts(
        nodes: usize,
        row_ptr: Vec<usize>,
        cols: Vec<usize>,
        values: Vec<T>,
    ) -> Self {
        Self::from_shared(nodes, row_ptr.into(), cols.into(), values)
    }

    /// [`SparseHessian::from_parts`] with a pattern other matrices share.
    pub(crate) fn from_shared(
        nodes: usize,
        row_ptr: Arc<[usize]>,
        cols: Arc<[usize]>,
        values: Vec<T>,
    ) -> Self {
        debug_assert_eq!(row_ptr.len(), nodes + 1);
        debug_assert_eq!(values.len(), cols.len() * N * N);
        Self {
            nodes,
            row_ptr,
            cols,
            values,
        }
    }

    /// Whether this matrix's pattern is this one (the same shared parts, not only equal).
    pub(crate) fn has_pattern(&self, row_ptr: &Arc<[usize]>, cols: &Arc<[usize]>) -> bool {
        Arc::ptr_eq(&self.row_ptr, row_ptr) && Arc::ptr_eq(&self.cols, cols)
    }

    /// The entries, to be overwritten in place by an assembly with the same pattern.
    pub(crate) fn values_mut(&mut self) -> &mut [T] {
        &mut self.values
    }

    /// Number of block rows (the grid's nodes); the matrix is `nodes·N` square.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Where each block row starts in [`SparseHessian::cols`]: row `n` is
    /// `row_ptr()[n]..row_ptr()[n + 1]`.
    pub fn row_ptr(&self) -> &[usize] {
        &self.row_ptr
    }

    /// The column node of every stored block.
    pub fn cols(&self) -> &[usize] {
        &self.cols
    }

    /// The entries of every stored block, `N * N` each, row-major within a block.
    pub fn values(&self) -> &[T] {
        &self.values
    }

    /// Number of stored blocks.
    pub fn block_count(&self) -> usize {
        self.cols.len()
    }

    /// Number of stored scalar entries (`N²` per block).
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// The block `∂²E/∂x_row∂x_col`, if it is stored (a block outside the pattern is zero).
    pub fn block(&self, row: usize, col: usize) -> Option<[[T; N]; N]> {
        if row >= self.nodes {
            return None;
        }
        let range = self.row_ptr[row]..self.row_ptr[row + 1];
        let at = self.cols[range.clone()].binary_search(&col).ok()?;
        let v = &self.values[(range.start + at) * N * N..][..N * N];
        Some(core::array::from_fn(|i| {
            core::array::from_fn(|j| v[i * N + j])
        }))
    }

    /// `out = H v`, node by node in parallel; each node's row is summed in column order, so
    /// the result does not depend on the number of threads.
    ///
    /// # Panics
    ///
    /// If `v` or `out` does not have one entry per node.
    pub fn mul_vec(&self, v: &[[T; N]], out: &mut [[T; N]]) {
        assert_eq!(v.len(), self.nodes, "mul_vec: v has the wrong length");
        assert_eq!(out.len(), self.nodes, "mul_vec: out has the wrong length");
        out.par_iter_mut()
            .with_min_len(256)
            .enumerate()
            .for_each(|(n, o)| {
                let mut acc = [T::ZERO; N];
                for b in self.row_ptr[n]..self.row_ptr[n + 1] {
                    let block = &self.values[b * N * N..][..N * N];
                    let x = &v[self.cols[b]];
                    for i in 0..N {
                        for j in 0..N {
                            acc[i] += block[i * N + j] * x[j];
                        }
                    }
                }
                *o = acc;
            });
    }

    /// The whole matrix, dense and row-major, `nodes·N` square (entry `(n·N + c1, m·N + c2)`
    /// at `(n·N + c1)·nodes·N + m·N + c2`): for tests and small models.
    pub fn to_dense(&self) -> Vec<T> {
        let dim = self.nodes * N;
        let mut dense = vec![T::ZERO; dim * dim];
        for n in 0..self.nodes {
            for b in self.row_ptr[n]..self.row_ptr[n + 1] {
                let m = self.cols[b];
                for i in 0..N {
                    for j in 0..N {
                        dense[(n * N + i) * dim + m * N + j] = self.values[b * N * N + i * N + j];
                    }
                }
            }
        }
        dense
    }

    /// The first stored entry that is not finite, as (row node, component of the row).
    pub(crate) fn first_non_finite(&self) -> Option<(usize, usize)> {
        // One pass without an early exit first (it vectorises): a search entry by entry was a
        // tenth of an exact Hessian's assembly.
        if crate::real::all_finite(&self.values) {
            return None;
        }
        let b = self.values.iter().position(|v| !v.is_finite())?;
        let block = b / (N * N);
        let row = self.row_ptr.partition_point(|&start| start <= block) - 1;
        Some((row, (b % (N * N)) / N))
    }
}

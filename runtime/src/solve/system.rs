//! The linear system of an implicit step or a Newton iteration of statics, over the free
//! unknowns only: `A = D + H` with `D` diagonal per node and `H` the assembled second
//! variation, rows and columns of pinned nodes and of nodes outside Q left out, so that `A` is
//! positive definite wherever `D > 0` or `H` is on the free nodes.

use crate::real::Real;
use crate::sparse::SparseHessian;

/// `A = D + H` on the free unknowns (node `free[k]`, component `c` is unknown `k N + c`), as
/// a symmetric scalar CSR matrix (both triangles stored; each row's columns ascending, the
/// diagonal always present).
#[derive(Clone, Debug, Default)]
pub struct FreeSystem {
    components: usize,
    free: Vec<usize>,
    /// Node to free index; `usize::MAX` for a node that is not free.
    index: Vec<usize>,
    pub(crate) row_ptr: Vec<usize>,
    pub(crate) col: Vec<usize>,
    pub(crate) val: Vec<f64>,
}

impl FreeSystem {
    /// An empty system over the nodes for which `is_free` holds, of `nodes` nodes with
    /// `components` components each.
    pub fn new(nodes: usize, components: usize, is_free: impl Fn(usize) -> bool) -> Self {
        let free: Vec<usize> = (0..nodes).filter(|&i| is_free(i)).collect();
        let mut index = vec![usize::MAX; nodes];
        for (k, &i) in free.iter().enumerate() {
            index[i] = k;
        }
        Self {
            components,
            free,
            index,
            ..Self::default()
        }
    }

    /// Number of scalar unknowns.
    pub fn unknowns(&self) -> usize {
        self.free.len() * self.components
    }

    /// The free nodes, in unknown order.
    pub fn free_nodes(&self) -> &[usize] {
        &self.free
    }

    /// Fills the matrix with `diag(d_i) + H` (`d_i` for every component of node `i`).
    pub fn assemble<T: Real, const N: usize>(&mut self, h: &SparseHessian<T, N>, d: &[T]) {
        debug_assert_eq!(N, self.components);
        let (hp, hc, hv) = (h.row_ptr(), h.cols(), h.values());
        let (index, free) = (&self.index, &self.free);
        let (row_ptr, col, val) = (&mut self.row_ptr, &mut self.col, &mut self.val);
        row_ptr.clear();
        col.clear();
        val.clear();
        row_ptr.push(0);
        for &i in free.iter() {
            for a in 0..N {
                // Row `(k, a)`: the row's blocks with free columns in ascending order, the
                // diagonal block inserted where `H` has none.
                let mut diagonal_seen = false;
                let mut push_block = |j: usize, block: Option<usize>| {
                    let kj = index[j];
                    for c in 0..N {
                        let mut v = block.map_or(0.0, |b| hv[b * N * N + a * N + c].to_f64());
                        if j == i && c == a {
                            v += d[i].to_f64();
                        }
                        col.push(kj * N + c);
                        val.push(v);
                    }
                };
                for b in hp[i]..hp[i + 1] {
                    let j = hc[b];
                    if index[j] == usize::MAX {
                        continue;
                    }
                    if j > i && !diagonal_seen {
                        push_block(i, None);
                        diagonal_seen = true;
                    }
                    if j == i {
                        diagonal_seen = true;
                    }
                    push_block(j, Some(b));
                }
                if !diagonal_seen {
                    push_block(i, None);
                }
                row_ptr.push(col.len());
            }
        }
    }

    /// `y = A x` over the unknowns.
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        for (r, y) in y.iter_mut().enumerate() {
            let mut s = 0.0;
            for p in self.row_ptr[r]..self.row_ptr[r + 1] {
                s += self.val[p] * x[self.col[p]];
            }
            *y = s;
        }
    }

    /// The `N × N` diagonal block of free node `k`, row-major.
    pub fn diagonal_block(&self, k: usize, out: &mut [f64]) {
        let n = self.components;
        out.iter_mut().for_each(|x| *x = 0.0);
        for a in 0..n {
            let r = k * n + a;
            for p in self.row_ptr[r]..self.row_ptr[r + 1] {
                let c = self.col[p];
                if c / n == k {
                    out[a * n + c % n] = self.val[p];
                }
            }
        }
    }

    /// The free nodes' entries of a per-node array, as unknowns.
    pub fn gather<T: Real, const N: usize>(&self, v: &[[T; N]], out: &mut Vec<f64>) {
        out.clear();
        for &i in &self.free {
            out.extend(v[i].iter().map(|x| x.to_f64()));
        }
    }

    /// Unknowns back to a per-node array (zero at nodes that are not free).
    pub fn scatter<T: Real, const N: usize>(&self, x: &[f64], out: &mut [[T; N]]) {
        out.iter_mut().for_each(|o| *o = [T::ZERO; N]);
        for (k, &i) in self.free.iter().enumerate() {
            out[i] = core::array::from_fn(|c| T::from_f64(x[k * N + c]));
        }
    }

    /// Whether `other` has the same sparsity pattern (a factorisation's analysis carries over).
    pub(crate) fn same_pattern(&self, row_ptr: &[usize], col: &[usize]) -> bool {
        self.row_ptr == row_ptr && self.col == col
    }
}

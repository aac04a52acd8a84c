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
    /// Which pattern `row_ptr` and `col` hold: a number no other pattern built in this process
    /// has (0: none yet), so that a factorisation's analysis knows its pattern without
    /// comparing it.
    pattern_id: u64,
    /// The block pattern of the `H` the pattern was built from, and for each value the index
    /// of the `H` value it copies (`NO_SOURCE` for the zeros of a diagonal block `H` lacks)
    /// and the place of each unknown's diagonal: while `H` keeps its pattern, an assembly is
    /// one gather.
    block_row_ptr: Vec<usize>,
    block_cols: Vec<usize>,
    value_source: Vec<usize>,
    diagonal_at: Vec<usize>,
}

/// A value of the system that no value of `H` gives.
const NO_SOURCE: usize = usize::MAX;

/// The last pattern id handed out.
static PATTERNS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn new_pattern_id() -> u64 {
    PATTERNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1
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

    /// The id of the pattern the matrix has (see the field); 0 before the first assembly.
    pub(crate) fn pattern_id(&self) -> u64 {
        self.pattern_id
    }

    /// Fills the matrix with `diag(d_i) + H` (`d_i` for every component of node `i`).
    pub fn assemble<T: Real, const N: usize>(&mut self, h: &SparseHessian<T, N>, d: &[T]) {
        debug_assert_eq!(N, self.components);
        if self.pattern_id == 0 || self.block_row_ptr != h.row_ptr() || self.block_cols != h.cols()
        {
            self.build_pattern(h);
        }
        let hv = h.values();
        for (v, &p) in self.val.iter_mut().zip(&self.value_source) {
            *v = if p == NO_SOURCE { 0.0 } else { hv[p].to_f64() };
        }
        for (k, &i) in self.free.iter().enumerate() {
            for a in 0..N {
                self.val[self.diagonal_at[k * N + a]] += d[i].to_f64();
            }
        }
    }

    /// The pattern of `D + H` over the free unknowns, and where each of its values comes
    /// from.
    fn build_pattern<T: Real, const N: usize>(&mut self, h: &SparseHessian<T, N>) {
        let (hp, hc) = (h.row_ptr(), h.cols());
        let (index, free) = (&self.index, &self.free);
        let (row_ptr, col, source, diagonal_at) = (
            &mut self.row_ptr,
            &mut self.col,
            &mut self.value_source,
            &mut self.diagonal_at,
        );
        row_ptr.clear();
        col.clear();
        source.clear();
        diagonal_at.clear();
        row_ptr.push(0);
        for &i in free.iter() {
            for a in 0..N {
                // Row `(k, a)`: the row's blocks with free columns in ascending order, the
                // diagonal block inserted where `H` has none.
                let mut diagonal_seen = false;
                let mut push_block = |j: usize, block: Option<usize>| {
                    let kj = index[j];
                    for c in 0..N {
                        if j == i && c == a {
                            diagonal_at.push(col.len());
                        }
                        col.push(kj * N + c);
                        source.push(block.map_or(NO_SOURCE, |b| b * N * N + a * N + c));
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
        self.val.resize(self.col.len(), 0.0);
        self.block_row_ptr.clear();
        self.block_row_ptr.extend_from_slice(hp);
        self.block_cols.clear();
        self.block_cols.extend_from_slice(hc);
        self.pattern_id = new_pattern_id();
    }

    /// A system of one component a node from a scalar CSR matrix (both triangles, each row's
    /// columns ascending, every diagonal present).
    #[cfg(test)]
    pub(crate) fn from_csr(row_ptr: Vec<usize>, col: Vec<usize>, val: Vec<f64>) -> Self {
        let n = row_ptr.len() - 1;
        Self {
            row_ptr,
            col,
            val,
            pattern_id: new_pattern_id(),
            ..Self::new(n, 1, |_| true)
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A block tridiagonal `H` over `nodes` nodes of two components, its values from `seed`;
    /// with `gap`, no block couples nodes 1 and 2, and node 1 has no diagonal block.
    fn chain(nodes: usize, seed: f64, gap: bool) -> SparseHessian<f64, 2> {
        let (mut row_ptr, mut cols) = (vec![0], Vec::new());
        for i in 0..nodes {
            for j in i.saturating_sub(1)..(i + 2).min(nodes) {
                let cut = gap && ((i, j) == (1, 2) || (i, j) == (2, 1) || (i, j) == (1, 1));
                if !cut {
                    cols.push(j);
                }
            }
            row_ptr.push(cols.len());
        }
        let values = (0..cols.len() * 4)
            .map(|k| (seed * (k + 1) as f64).sin())
            .collect();
        SparseHessian::from_parts(nodes, row_ptr, cols, values)
    }

    /// The dense `D + H` over the free unknowns, from the system's CSR.
    fn dense(a: &FreeSystem) -> Vec<f64> {
        let n = a.unknowns();
        let mut out = vec![0.0; n * n];
        for r in 0..n {
            for p in a.row_ptr[r]..a.row_ptr[r + 1] {
                out[r * n + a.col[p]] = a.val[p];
            }
        }
        out
    }

    /// The same from `H` directly.
    fn expected(h: &SparseHessian<f64, 2>, d: &[f64], free: &[usize]) -> Vec<f64> {
        let n = free.len() * 2;
        let mut out = vec![0.0; n * n];
        for (k, &i) in free.iter().enumerate() {
            for (l, &j) in free.iter().enumerate() {
                let block = h.block(i, j).unwrap_or([[0.0; 2]; 2]);
                for a in 0..2 {
                    for c in 0..2 {
                        out[(k * 2 + a) * n + l * 2 + c] = block[a][c];
                    }
                }
            }
            for a in 0..2 {
                out[(k * 2 + a) * n + k * 2 + a] += d[i];
            }
        }
        out
    }

    #[test]
    fn an_assembly_over_the_same_pattern_rewrites_values_only() {
        let free = [0, 1, 2, 4];
        let mut a = FreeSystem::new(5, 2, |i| free.contains(&i));
        let d = [1.0, 2.0, 3.0, 4.0, 5.0];
        let first = chain(5, 0.3, true);
        a.assemble(&first, &d);
        let id = a.pattern_id();
        assert_ne!(id, 0);
        assert_eq!(dense(&a), expected(&first, &d, &free));
        // New values, same pattern: the same id, the new matrix.
        let second = chain(5, 0.7, true);
        a.assemble(&second, &d);
        assert_eq!(a.pattern_id(), id);
        assert_eq!(dense(&a), expected(&second, &d, &free));
        // Another pattern: a new id, and again the matrix.
        let third = chain(5, 0.7, false);
        a.assemble(&third, &d);
        assert_ne!(a.pattern_id(), id);
        assert_eq!(dense(&a), expected(&third, &d, &free));
        // Every diagonal is stored, and each row's columns ascend.
        for r in 0..a.unknowns() {
            let row = &a.col[a.row_ptr[r]..a.row_ptr[r + 1]];
            assert!(row.contains(&r) && row.windows(2).all(|w| w[0] < w[1]));
        }
    }
}

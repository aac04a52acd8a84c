//! The parameter domain `Q ⊂ R^M` as a regular grid of nodes over a box, with an optional mask
//! that cuts out discs, L-shapes, panels.
//!
//! Nodes are numbered row-major: the last axis varies fastest, so node `(p_0, …, p_{M-1})` has
//! index `Σ_a p_a · stride_a` with `stride_{M-1} = 1`. Node `p` sits at
//! `q = origin + Σ_a p_a h_a e_a`.

use crate::error::{Error, Result, StatePart};
use crate::real::{all_finite, Real};

/// A regular grid in `M` dimensions with a mask of the nodes that belong to Q.
#[derive(Clone, Debug)]
pub struct Grid<T, const M: usize> {
    counts: [usize; M],
    strides: [usize; M],
    origin: [T; M],
    spacing: [T; M],
    inside: Vec<bool>,
    inside_count: usize,
}

impl<T: Real, const M: usize> Grid<T, M> {
    /// `counts[a]` nodes along axis `a`, the first at `origin`, `spacing[a]` apart.
    ///
    /// Every node is in Q until a mask says otherwise.
    pub fn new(counts: [usize; M], origin: [T; M], spacing: [T; M]) -> Result<Self> {
        let mut len = 1usize;
        for a in 0..M {
            if counts[a] == 0 {
                return Err(Error::ZeroResolution { axis: a });
            }
            if !origin[a].is_finite() {
                return Err(Error::BadOrigin {
                    axis: a,
                    value: origin[a].to_f64(),
                });
            }
            if !(spacing[a].is_finite() && spacing[a] > T::ZERO) {
                return Err(Error::BadSpacing {
                    axis: a,
                    value: spacing[a].to_f64(),
                });
            }
            len = len.checked_mul(counts[a]).ok_or(Error::TooManyNodes)?;
        }
        // An impossible size is an error, not an abort inside the allocator.
        let mut inside = Vec::new();
        inside
            .try_reserve_exact(len)
            .map_err(|_| Error::GridTooLarge { nodes: len })?;
        inside.resize(len, true);
        let mut strides = [1usize; M];
        for a in (0..M.saturating_sub(1)).rev() {
            strides[a] = strides[a + 1] * counts[a + 1];
        }
        Ok(Self {
            counts,
            strides,
            origin,
            spacing,
            inside,
            inside_count: len,
        })
    }

    /// The box `[lo, hi]` cut into `cells[a]` cells along axis `a`, so `cells[a] + 1` nodes,
    /// the outer ones on the box's faces: `from_box_cells([0.0], [1.0], [4])` has 5 nodes,
    /// spacing 0.25.
    ///
    /// Fails on zero cells (`ZeroResolution`), a box that is not finite with `lo < hi` or
    /// whose spacing is not a finite positive number (`BadBox`), or too many nodes.
    pub fn from_box_cells(lo: [T; M], hi: [T; M], cells: [usize; M]) -> Result<Self> {
        let mut counts = [0usize; M];
        let mut spacing = [T::ZERO; M];
        for a in 0..M {
            if cells[a] == 0 {
                return Err(Error::ZeroResolution { axis: a });
            }
            let h = (hi[a] - lo[a]) / T::from_usize(cells[a]);
            let ordered = lo[a].is_finite() && hi[a].is_finite() && lo[a] < hi[a];
            if !(ordered && h.is_finite() && h > T::ZERO) {
                return Err(Error::BadBox {
                    axis: a,
                    lo: lo[a].to_f64(),
                    hi: hi[a].to_f64(),
                    cells: cells[a],
                });
            }
            counts[a] = cells[a].checked_add(1).ok_or(Error::TooManyNodes)?;
            spacing[a] = h;
        }
        Self::new(counts, lo, spacing)
    }

    /// The box `[lo, hi]` with `nodes[a]` nodes along axis `a` (at least 2), the outer ones on
    /// the box's faces: `from_box_nodes([0.0], [1.0], [5])` is
    /// `from_box_cells([0.0], [1.0], [4])`.
    pub fn from_box_nodes(lo: [T; M], hi: [T; M], nodes: [usize; M]) -> Result<Self> {
        let mut cells = [0usize; M];
        for a in 0..M {
            if nodes[a] < 2 {
                return Err(Error::ZeroResolution { axis: a });
            }
            cells[a] = nodes[a] - 1;
        }
        Self::from_box_cells(lo, hi, cells)
    }

    /// The box `[lo, hi]` cut into `cells[a]` cells along axis `a` (not nodes).
    #[deprecated(note = "takes cells, not nodes: use `from_box_cells` or `from_box_nodes`")]
    pub fn from_box(lo: [T; M], hi: [T; M], cells: [usize; M]) -> Result<Self> {
        Self::from_box_cells(lo, hi, cells)
    }

    /// Keeps in Q only the nodes whose position satisfies `inside`.
    pub fn with_mask(self, inside: impl Fn(&[T; M]) -> bool) -> Result<Self> {
        let mask = (0..self.len()).map(|i| inside(&self.q(i))).collect();
        self.with_mask_nodes(mask)
    }

    /// Keeps in Q only the nodes `i` with `mask[i]` (one entry per node, row-major).
    pub fn with_mask_nodes(mut self, mask: Vec<bool>) -> Result<Self> {
        if mask.len() != self.len() {
            return Err(Error::MaskLength {
                expected: self.len(),
                got: mask.len(),
            });
        }
        let count = mask.iter().filter(|&&b| b).count();
        if count == 0 {
            return Err(Error::EmptyMask);
        }
        self.inside = mask;
        self.inside_count = count;
        Ok(self)
    }

    /// Number of nodes of the box (in Q or not).
    #[inline]
    pub fn len(&self) -> usize {
        self.inside.len()
    }

    /// Checks that a per-node array of `part` has one entry per node of the box.
    pub(crate) fn check_len(&self, got: usize, part: StatePart) -> Result<()> {
        let expected = self.len();
        if got == expected {
            Ok(())
        } else {
            Err(Error::StateLength {
                part,
                expected,
                got,
            })
        }
    }

    /// Always false: a grid has at least one node.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.inside.is_empty()
    }

    /// Number of nodes in Q.
    #[inline]
    pub fn inside_count(&self) -> usize {
        self.inside_count
    }

    /// Nodes per axis.
    #[inline]
    pub fn counts(&self) -> [usize; M] {
        self.counts
    }

    /// Index step per axis (row-major).
    #[inline]
    pub fn strides(&self) -> [usize; M] {
        self.strides
    }

    /// Position of node 0.
    #[inline]
    pub fn origin(&self) -> [T; M] {
        self.origin
    }

    /// Spacing per axis.
    #[inline]
    pub fn spacing(&self) -> [T; M] {
        self.spacing
    }

    /// The opposite corner of the box: the position of the last node.
    pub fn far_corner(&self) -> [T; M] {
        core::array::from_fn(|a| {
            self.origin[a] + T::from_usize(self.counts[a] - 1) * self.spacing[a]
        })
    }

    /// The volume `Π h_a` of one cell.
    pub fn cell_volume(&self) -> T {
        self.spacing.iter().fold(T::ONE, |v, &h| v * h)
    }

    /// The mask: `inside()[i]` is whether node `i` is in Q.
    #[inline]
    pub fn inside(&self) -> &[bool] {
        &self.inside
    }

    /// Whether node `i` is in Q (false for indices outside the grid).
    #[inline]
    pub fn is_inside(&self, i: usize) -> bool {
        self.inside.get(i).copied().unwrap_or(false)
    }

    /// The index of the node with multi-index `p`, if it lies on the grid.
    pub fn index(&self, p: &[usize; M]) -> Option<usize> {
        let mut i = 0;
        for a in 0..M {
            if p[a] >= self.counts[a] {
                return None;
            }
            i += p[a] * self.strides[a];
        }
        Some(i)
    }

    /// The multi-index of node `i` (`i < len()`).
    pub fn multi_index(&self, i: usize) -> [usize; M] {
        let mut p = [0usize; M];
        let mut rest = i;
        for a in 0..M {
            p[a] = rest / self.strides[a];
            rest %= self.strides[a];
        }
        p
    }

    /// The position `q` of node `i`.
    pub fn q(&self, i: usize) -> [T; M] {
        let p = self.multi_index(i);
        core::array::from_fn(|a| self.origin[a] + T::from_usize(p[a]) * self.spacing[a])
    }

    /// The node `steps` away from node `i` along `axis`, if it is on the grid and in Q.
    pub fn neighbour(&self, i: usize, axis: usize, steps: isize) -> Option<usize> {
        if axis >= M || i >= self.len() {
            return None;
        }
        let p = self.multi_index(i);
        let moved = p[axis] as isize + steps;
        if moved < 0 || moved as usize >= self.counts[axis] {
            return None;
        }
        let j = (i as isize + steps * self.strides[axis] as isize) as usize;
        self.inside[j].then_some(j)
    }

    /// Indices of the nodes in Q, in increasing order.
    pub fn nodes(&self) -> impl Iterator<Item = usize> + '_ {
        self.inside
            .iter()
            .enumerate()
            .filter(|(_, &b)| b)
            .map(|(i, _)| i)
    }

    /// The first node of Q (and its component) where the per-node array `a` is not finite;
    /// entries of nodes outside Q, and past `a`'s end, are not looked at.
    pub(crate) fn first_non_finite<const N: usize>(&self, a: &[[T; N]]) -> Option<(usize, usize)> {
        self.first_non_finite_where(a, |_| true)
    }

    /// [`Grid::first_non_finite`] among the nodes of Q that `keep` admits.
    pub(crate) fn first_non_finite_where<const N: usize>(
        &self,
        a: &[[T; N]],
        keep: impl Fn(usize) -> bool,
    ) -> Option<(usize, usize)> {
        // One branch-free pass over every node first (it vectorises); the mask is read only
        // when something is not finite, since nodes outside Q may hold anything.
        if all_finite(a.as_flattened()) {
            return None;
        }
        self.nodes().filter(|&node| keep(node)).find_map(|node| {
            let component = a.get(node)?.iter().position(|c| !c.is_finite())?;
            Some((node, component))
        })
    }

    /// Whether the cell whose lowest corner is node `i` exists and has every corner in Q.
    pub fn cell_inside(&self, i: usize) -> bool {
        let p = self.multi_index(i);
        if (0..M).any(|a| p[a] + 1 >= self.counts[a]) {
            return false;
        }
        (0..1usize << M).all(|corner| {
            let j: usize = (0..M)
                .filter(|a| corner >> a & 1 == 1)
                .map(|a| self.strides[a])
                .sum::<usize>()
                + i;
            self.inside[j]
        })
    }

    /// Each node's share of the volume of the masked-in cells around it: a cell gives
    /// `V / 2^M` to each of its `2^M` corners. Interior nodes get `V`.
    pub fn node_volumes(&self) -> Vec<T> {
        let mut vol = vec![T::ZERO; self.len()];
        let share = self.cell_volume() / T::from_usize(1usize << M);
        for i in 0..self.len() {
            if self.cell_inside(i) {
                for corner in 0..1usize << M {
                    let j: usize = (0..M)
                        .filter(|a| corner >> a & 1 == 1)
                        .map(|a| self.strides[a])
                        .sum::<usize>()
                        + i;
                    vol[j] += share;
                }
            }
        }
        vol
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indexing_round_trips() {
        let g = Grid::<f64, 3>::new([3, 4, 5], [0.0; 3], [1.0, 0.5, 0.25]).unwrap();
        assert_eq!(g.len(), 60);
        assert_eq!(g.strides(), [20, 5, 1]);
        for i in 0..g.len() {
            assert_eq!(g.index(&g.multi_index(i)), Some(i));
        }
        let i = g.index(&[1, 2, 3]).unwrap();
        assert_eq!(g.q(i), [1.0, 1.0, 0.75]);
        assert_eq!(g.neighbour(i, 2, 1), g.index(&[1, 2, 4]));
        assert_eq!(g.neighbour(i, 2, 2), None);
        assert_eq!(g.neighbour(i, 0, -1), g.index(&[0, 2, 3]));
        assert_eq!(g.neighbour(i, 0, -2), None);
    }

    #[test]
    fn box_and_mask() {
        let g = Grid::<f64, 2>::from_box_cells([-1.0; 2], [1.0; 2], [4, 4]).unwrap();
        assert_eq!(g.counts(), [5, 5]);
        assert_eq!(g.spacing(), [0.5, 0.5]);
        assert_eq!(g.far_corner(), [1.0, 1.0]);
        let disc = g.with_mask(|q| q[0] * q[0] + q[1] * q[1] <= 1.0).unwrap();
        assert_eq!(disc.inside_count(), 13);
        let c = disc.index(&[2, 2]).unwrap();
        assert_eq!(disc.neighbour(c, 0, -2), disc.index(&[0, 2]));
        assert!(disc
            .neighbour(disc.index(&[1, 2]).unwrap(), 1, -2)
            .is_none());
    }

    #[test]
    fn node_volumes_sum_to_masked_cells() {
        let g = Grid::<f64, 2>::new([4, 3], [0.0; 2], [0.5, 2.0])
            .unwrap()
            .with_mask(|q| !(q[0] > 1.0 && q[1] > 2.0))
            .unwrap();
        let cells = (0..g.len()).filter(|&i| g.cell_inside(i)).count();
        let total: f64 = g.node_volumes().iter().sum();
        assert!((total - cells as f64 * g.cell_volume()).abs() < 1e-12);
        assert_eq!(g.node_volumes()[g.index(&[1, 1]).unwrap()], 1.0);
    }

    #[test]
    fn bad_grids_are_errors() {
        assert!(matches!(
            Grid::<f64, 2>::new([3, 0], [0.0; 2], [1.0; 2]),
            Err(Error::ZeroResolution { axis: 1 })
        ));
        assert!(matches!(
            Grid::<f64, 2>::new([3, 3], [0.0; 2], [1.0, f64::NAN]),
            Err(Error::BadSpacing { axis: 1, .. })
        ));
        assert!(matches!(
            Grid::<f64, 1>::new([3], [0.0], [-1.0]),
            Err(Error::BadSpacing { axis: 0, .. })
        ));
        assert!(matches!(
            Grid::<f64, 1>::from_box_cells([0.0], [1.0], [0]),
            Err(Error::ZeroResolution { axis: 0 })
        ));
        assert!(matches!(
            Grid::<f64, 1>::from_box_cells([1.0], [0.0], [2]),
            Err(Error::BadBox { axis: 0, .. })
        ));
        let g = Grid::<f64, 1>::new([3], [0.0], [1.0]).unwrap();
        assert!(matches!(
            g.clone().with_mask(|_| false),
            Err(Error::EmptyMask)
        ));
        assert!(matches!(
            g.with_mask_nodes(vec![true; 2]),
            Err(Error::MaskLength {
                expected: 3,
                got: 2
            })
        ));
    }
}

//! Whether a model's scalar resolves its scene: how much of a typical slot value rounding
//! the positions to that scalar can take, estimated when a model is built.
//!
//! A position `x` rounded to `T` is off by up to `ε |x|`; a stencil of order `k` over cells
//! of `h` sums such errors with weights of about `(2 / h)^k`, while a smooth body of extent
//! `L` over a parameter range of `n h` has slots of order `k` of about `L / (n h)^k`. Their
//! ratio, `ε (|x|_max / L) (2 n)^k`, is what [`SlotRounding`] reports. In f32 on the
//! 1024 × 1024 cloth of the benchmarks it is about 0.25 for bending's second differences,
//! and the force is off by more than its own size (`BENCHMARKS.md`, "What each precision
//! gives on fine grids"); in f64 it stays below 1e-7 on any grid the runtime can hold.

use crate::grid::Grid;
use crate::real::Real;

/// The largest estimated part of a slot's value lost to rounding positions that
/// [`crate::ModelBuilder::build`] accepts (5 %): past it the forces are mostly rounding.
pub const MAX_SLOT_ROUNDING: f64 = 0.05;

/// How much of its typical size rounding the positions to the model's scalar takes from the
/// highest-order slot a potential reads (see the module's text).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlotRounding {
    /// The highest derivative order any term reads (0, 1 or 2).
    pub order: u32,
    /// The most cells along any axis of the grid.
    pub cells: usize,
    /// The largest distance of a rest position (in Q) from the origin.
    pub size: f64,
    /// The diagonal of the rest positions' bounding box.
    pub extent: f64,
    /// `ε (size / extent) (2 cells)^order`, `extent` the diagonal of the rest shape's
    /// bounding box; 0 where the rest shape is one point.
    pub estimate: f64,
    /// How far from the origin, in units of their own extent, a state's positions may lie
    /// and keep the estimate within [`MAX_SLOT_ROUNDING`]: `MAX_SLOT_ROUNDING / (ε (2
    /// cells)^order)`. [`crate::Model::check_state`] refuses a state beyond it (a body that
    /// has drifted or fallen far from the origin: its differences are the same, the rounding
    /// of its positions larger), but not one that is merely large (a run blowing up: its
    /// extent grows with its distance). The extent is the state's or, where larger, the rest
    /// shape's: a body crumpled to a point is still measured against the rest slots its
    /// forces compare it with. Infinite where no slot reads a difference.
    pub resolved_ratio: f64,
}

impl SlotRounding {
    /// The estimate for the rest shape `rest` (one position per node) on `grid`, for slots of
    /// up to `order`.
    pub(crate) fn of<T: Real, const M: usize, const N: usize>(
        grid: &Grid<T, M>,
        rest: &[[T; N]],
        order: u32,
    ) -> Self {
        let mut size = 0.0f64;
        let (mut lo, mut hi) = ([f64::INFINITY; N], [f64::NEG_INFINITY; N]);
        for i in grid.nodes() {
            let x = rest[i].map(Real::to_f64);
            size = size.max(x.iter().map(|c| c * c).sum::<f64>().sqrt());
            for c in 0..N {
                lo[c] = lo[c].min(x[c]);
                hi[c] = hi[c].max(x[c]);
            }
        }
        let extent = (0..N)
            .map(|c| (hi[c] - lo[c]).max(0.0).powi(2))
            .sum::<f64>()
            .sqrt();
        let cells = grid
            .counts()
            .iter()
            .map(|&n| n.saturating_sub(1))
            .max()
            .unwrap_or(0);
        // What rounding a position `size` from the origin takes from a typical slot, per
        // `size / extent`.
        let per_ratio = T::EPSILON.to_f64() * (2.0 * cells as f64).powi(order as i32);
        let estimate = match extent > 0.0 {
            true => per_ratio * size / extent,
            false => 0.0,
        };
        Self {
            order,
            cells,
            size,
            extent,
            estimate,
            resolved_ratio: MAX_SLOT_ROUNDING / per_ratio,
        }
    }
}

/// Nodes side by side in [`placement`]'s pass: three running rows of `4 N` (minimum,
/// maximum, finiteness) stay in registers.
const LANES: usize = 4;

/// Where a state's positions (`x` at `nodes`, the nodes of Q) lie: the distance from the
/// origin of the farthest corner of their bounding box, and the box's diagonal. `None` where
/// a component is not finite, at any node with `every_node` (one branch-free pass over all of
/// `x`, which vectorises and doubles as the finiteness check), at a node of `nodes` otherwise.
pub(crate) fn placement<T: Real, const N: usize>(
    x: &[[T; N]],
    nodes: impl Iterator<Item = usize>,
    every_node: bool,
) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = ([T::ZERO; N], [T::ZERO; N]);
    // `Σ v · 0` is not finite exactly where some `v` is not.
    let mut zero = T::ZERO;
    if every_node {
        if let Some(first) = x.first() {
            (lo, hi) = (*first, *first);
        }
        let mut chunks = x.chunks_exact(LANES);
        let (mut low, mut high, mut zeros) = ([lo; LANES], [hi; LANES], [[T::ZERO; N]; LANES]);
        for chunk in &mut chunks {
            for k in 0..LANES {
                for c in 0..N {
                    let v = chunk[k][c];
                    low[k][c] = if v < low[k][c] { v } else { low[k][c] };
                    high[k][c] = if v > high[k][c] { v } else { high[k][c] };
                    zeros[k][c] += v * T::ZERO;
                }
            }
        }
        let rest = chunks.remainder();
        let lanes = low.iter().zip(&high).zip(&zeros);
        for ((l, h), z) in lanes.chain(rest.iter().zip(rest).zip(rest)) {
            for c in 0..N {
                lo[c] = if l[c] < lo[c] { l[c] } else { lo[c] };
                hi[c] = if h[c] > hi[c] { h[c] } else { hi[c] };
                zero += z[c] * T::ZERO;
            }
        }
    } else {
        let mut nodes = nodes.peekable();
        if let Some(&first) = nodes.peek() {
            (lo, hi) = (x[first], x[first]);
        }
        for i in nodes {
            for c in 0..N {
                let v = x[i][c];
                lo[c] = if v < lo[c] { v } else { lo[c] };
                hi[c] = if v > hi[c] { v } else { hi[c] };
                zero += v * T::ZERO;
            }
        }
    }
    if !zero.is_finite() {
        return None;
    }
    let (mut far, mut extent) = (0.0f64, 0.0f64);
    for c in 0..N {
        let (l, h) = (lo[c].to_f64(), hi[c].to_f64());
        far += l.abs().max(h.abs()).powi(2);
        extent += (h - l).powi(2);
    }
    Some((far.sqrt(), extent.sqrt()))
}

/// The node of `nodes` farthest from the origin, and its distance.
pub(crate) fn farthest<T: Real, const N: usize>(
    x: &[[T; N]],
    nodes: impl Iterator<Item = usize>,
) -> (usize, f64) {
    let distance = |p: &[T; N]| p.iter().map(|c| c.to_f64().powi(2)).sum::<f64>().sqrt();
    nodes
        .map(|i| (i, distance(&x[i])))
        .fold((0, 0.0), |best, n| if n.1 > best.1 { n } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pseudo-random cloud of `n` positions around `centre`.
    fn cloud(n: usize, centre: f64) -> Vec<[f64; 3]> {
        let mut next = crate::test_random::centred_uniform(0x9e37_79b9_7f4a_7c15u64);
        (0..n)
            .map(|_| [centre + next(), centre - next(), next()])
            .collect()
    }

    #[test]
    fn the_vectorised_placement_equals_the_walk_over_nodes() {
        // Lengths around multiples of `LANES`, so that the remainders are exercised.
        for n in [1, 7, 8, 9, 23, 64, 101] {
            let x = cloud(n, 3.0);
            let fast = placement(&x, 0..n, true).unwrap();
            let walked = placement(&x, 0..n, false).unwrap();
            assert_eq!(fast, walked, "{n} nodes");
            let (lo, hi) = (0..3).fold(([f64::MAX; 3], [f64::MIN; 3]), |(mut lo, mut hi), c| {
                for p in &x {
                    lo[c] = lo[c].min(p[c]);
                    hi[c] = hi[c].max(p[c]);
                }
                (lo, hi)
            });
            let far = (0..3)
                .map(|c| lo[c].abs().max(hi[c].abs()).powi(2))
                .sum::<f64>();
            let extent = (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum::<f64>();
            assert_eq!(fast, (far.sqrt(), extent.sqrt()), "{n} nodes");
        }
    }

    #[test]
    fn nodes_outside_q_do_not_place_a_state() {
        let mut x = cloud(40, -2.0);
        let inside: Vec<usize> = (0..40).filter(|i| i % 3 != 0).collect();
        let expected = placement(
            &inside.iter().map(|&i| x[i]).collect::<Vec<_>>(),
            0..inside.len(),
            true,
        );
        for i in (0..40).filter(|i| i % 3 == 0) {
            x[i] = [1e30, f64::NAN, -1e30];
        }
        assert_eq!(placement(&x, inside.iter().copied(), false), expected);
        assert_eq!(placement(&x, 0..40, true), None);
        let (node, size) = farthest(&x, inside.iter().copied());
        assert!(inside.contains(&node) && size.is_finite());
        x[1][2] = f64::INFINITY;
        assert_eq!(placement(&x, inside.iter().copied(), false), None);
    }
}

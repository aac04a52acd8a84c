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
    /// `ε (size / extent) (2 cells)^order`, `extent` the diagonal of the rest shape's
    /// bounding box; 0 where the rest shape is one point.
    pub estimate: f64,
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
        let estimate = match extent > 0.0 {
            true => T::EPSILON.to_f64() * (size / extent) * (2.0 * cells as f64).powi(order as i32),
            false => 0.0,
        };
        Self {
            order,
            cells,
            size,
            estimate,
        }
    }
}

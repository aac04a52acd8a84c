//! Support shared by the grid tests: the runtime tests' hand-written potentials and random
//! generator, custom densities declared with `frechet::potential!`, small grids with and
//! without masks, and random states.

#![allow(dead_code, clippy::needless_range_loop, clippy::type_complexity)]

/// The runtime tests' hand-written potentials (same formulas and field names as the
/// built-ins) and their deterministic generator.
#[path = "../../runtime/tests/integration/common/mod.rs"]
pub mod hand;

pub use hand::{
    assert_force_is_minus_gradient, per_axis, per_pair, rest_and_state, smooth_map, Rng,
};

use frechet::{Field, Grid};

frechet::potential! {
    /// A membrane in the full metric: every ordered pair of axes, the diagonal included.
    pub struct Membrane {
        c: scalar,
    }
    density = sum(j) sum(k) c * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;

    /// Bending by the Laplacian: one term whose sum runs inside the kernel.
    pub struct LaplacianBending {
        c: scalar,
    }
    density = c * |sum(j) d(r, j, j)|^2;

    /// A field coefficient on the value, the value with first derivatives, mixed second
    /// derivatives over `k < j`, and a first derivative against a second one in time.
    pub struct Graded {
        w: field,
        c: scalar,
    }
    density = w * |r - s|^2
        + sum(j) (<r, d(r, j)> - <s, d(s, j)>)^2
        + sum(j, k < j) c * |d(r, j, k) - d(s, j, k)|^2
        + sum(j) c * cos(t) * <d(r, j), d(r, j, j)>^2;
}

pub fn membrane<const M: usize>(rng: &mut Rng) -> Membrane<f64, M> {
    Membrane::new(rng.range(0.5, 1.5))
}

pub fn laplacian_bending<const M: usize>(rng: &mut Rng) -> LaplacianBending<f64, M> {
    LaplacianBending::new(rng.range(0.5, 1.5))
}

pub fn graded<const M: usize>(rng: &mut Rng) -> Graded<f64, M> {
    let base = rng.range(0.5, 1.5);
    let w = Field::new(move |q: &[f64; M]| base * (1.0 + 0.5 * q.iter().sum::<f64>().sin()));
    Graded::new(w, rng.range(0.5, 1.5))
}

/// A small box grid for `M` axes with unequal spacings (the box `[-0.6, 0.8]^M` or so).
pub fn small_grid<const M: usize>() -> Grid<f64, M> {
    let counts: [usize; M] = core::array::from_fn(|a| match M {
        1 => 13,
        2 => [6, 7][a],
        _ => [5, 6, 5][a % 3],
    });
    let spacing: [f64; M] = core::array::from_fn(|a| [0.23, 0.21, 0.27][a % 3]);
    let origin: [f64; M] = core::array::from_fn(|a| -0.6 + 0.05 * a as f64);
    Grid::new(counts, origin, spacing).unwrap()
}

/// The centre of a grid's box.
pub fn centre<const M: usize>(grid: &Grid<f64, M>) -> [f64; M] {
    let (lo, hi) = (grid.origin(), grid.far_corner());
    core::array::from_fn(|a| 0.5 * (lo[a] + hi[a]))
}

/// The grid cut to a disc (an ellipse inscribed in the box; a ball for `M = 3`, a shorter
/// interval for `M = 1`).
pub fn disc<const M: usize>(grid: &Grid<f64, M>) -> Grid<f64, M> {
    let c = centre(grid);
    let (lo, hi) = (grid.origin(), grid.far_corner());
    let half: [f64; M] = core::array::from_fn(|a| 0.5 * (hi[a] - lo[a]));
    let bound = [0.8, 1.05, 1.3][(M - 1).min(2)];
    let masked = grid
        .clone()
        .with_mask(|q| {
            (0..M)
                .map(|a| ((q[a] - c[a]) / half[a]).powi(2))
                .sum::<f64>()
                < bound
        })
        .unwrap();
    assert!(masked.inside_count() < grid.len() && masked.inside_count() > grid.len() / 3);
    masked
}

/// The grid cut to an L-shape (one quadrant of axes 0 and 1 removed) with a one-node hole
/// near a corner; for `M = 1`, the interval with one interior node removed.
pub fn l_shape<const M: usize>(grid: &Grid<f64, M>) -> Grid<f64, M> {
    let c = centre(grid);
    let h = grid.spacing();
    let lo = grid.origin();
    let hole: [f64; M] = core::array::from_fn(|a| lo[a] + 2.0 * h[a]);
    let masked = grid
        .clone()
        .with_mask(|q| {
            let cut = if M == 1 {
                false
            } else {
                q[0] > c[0] && q[1] > c[1]
            };
            let in_hole = (0..M).all(|a| (q[a] - hole[a]).abs() < 0.4 * h[a]);
            !cut && !in_hole
        })
        .unwrap();
    assert!(masked.inside_count() < grid.len() && masked.inside_count() > grid.len() / 3);
    masked
}

/// The grid unmasked, cut to a disc, and cut to an L-shape with a hole.
pub fn grids<const M: usize>() -> Vec<(&'static str, Grid<f64, M>)> {
    let g = small_grid::<M>();
    vec![
        ("box", g.clone()),
        ("disc", disc(&g)),
        ("L-shape", l_shape(&g)),
    ]
}

//! The macro-generated built-ins assemble to the same discrete energy and force as the
//! hand-written potentials the runtime's own tests use (same formulas, same coefficients), so
//! every property those tests establish holds for the generated kernels too. Custom densities
//! spelling the runtime tests' other hand-written potentials (Laplace, Twist, Mixed) are
//! compared the same way.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::hand;
use crate::common::*;
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Assembly, Field, Grid, Model, Potential};

frechet::potential! {
    /// The hand-written `Laplace`: an inner sum.
    pub struct Laplace {
        c: scalar,
    }
    density = c * (|sum(j) d(r, j, j)| - |sum(j) d(s, j, j)|)^2;

    /// The hand-written `Twist`: mixed second derivatives over ordered pairs.
    pub struct Twist {
        c: scalar,
    }
    density = sum(j, k != j) c * (|d(r, j, k)| - |d(s, j, k)|)^2;

    /// The hand-written `Mixed`: a field coefficient on the value, the value with first
    /// derivatives, and a first derivative against a second one.
    pub struct Mixed {
        c: field,
    }
    density = c * |r - s|^2
        + sum(j) (<r, d(r, j)> - <s, d(s, j)>)^2
        + sum(j) <d(r, j), d(r, j, j)>^2;
}

fn compare<const M: usize, const N: usize, G, H>(
    label: &str,
    grid: &Grid<f64, M>,
    generated: G,
    handwritten: H,
    seed: u64,
) where
    G: Potential<f64, M, N> + 'static,
    H: Potential<f64, M, N> + 'static,
{
    let name = format!("{} on {label} (M={M}, N={N})", generated.name());
    assert_eq!(generated.name(), handwritten.name());
    let mut rng = Rng::new(seed);
    let (rest, x) = rest_and_state::<M, N>(grid, &mut rng);
    let gen = Assembly::new(grid, generated, &rest).unwrap();
    let hw = Assembly::new(grid, handwritten, &rest).unwrap();
    assert_eq!(gen.site_count(), hw.site_count(), "{name}: site count");
    assert_eq!(gen.kind_count(), hw.kind_count(), "{name}: site kinds");
    let mut fg = vec![[f64::NAN; N]; grid.len()];
    let mut fh = vec![[f64::NAN; N]; grid.len()];
    let eg = gen.force(&x, 0.0, &mut fg).unwrap();
    let eh = hw.force(&x, 0.0, &mut fh).unwrap();
    assert!(eh.is_finite() && eh > 0.0, "{name}: energy {eh}");
    assert!(
        (eg - eh).abs() <= 1e-12 * eh,
        "{name}: generated energy {eg} vs hand-written {eh}"
    );
    let e2 = gen.energy(&x, 0.0).unwrap();
    assert!(
        (e2 - eh).abs() <= 1e-12 * eh,
        "{name}: generated energy {e2} vs hand-written {eh}"
    );
    let scale = fh.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        scale > 0.0 && scale.is_finite(),
        "{name}: force scale {scale}"
    );
    let mut worst = 0.0f64;
    for i in 0..grid.len() {
        for d in 0..N {
            let err = (fg[i][d] - fh[i][d]).abs();
            worst = worst.max(err);
            assert!(
                err <= 1e-12 * scale,
                "{name}: node {i} comp {d}: generated {} vs hand-written {} (scale {scale:.3e})",
                fg[i][d],
                fh[i][d]
            );
        }
    }
    println!(
        "{name}: |ΔE|/E = {:.1e}, max |ΔF|/max|F| = {:.1e}",
        (eg - eh).abs() / eh,
        worst / scale
    );
}

/// The test grids, and for `M = 2` also grids whose rows are long enough that site rows are
/// computed one (`2100` nodes a row) or two (`700`) at a time rather than many (the
/// assembly's bands of about 2048 places), so that the node window is compacted and both
/// arrangements of the site ring (three windows of one row, two of a band) are met.
fn test_grids<const M: usize>() -> Vec<(&'static str, Grid<f64, M>)> {
    let mut out = grids::<M>();
    if M == 2 {
        let long = [
            ("long rows", "long rows, disc", 12, 2100),
            ("rows of 700", "rows of 700, disc", 14, 700),
        ];
        for (label, disc_label, rows, row) in long {
            let hi = core::array::from_fn(|a| if a == 0 { 0.1 } else { 1.0 });
            let cells = core::array::from_fn(|a| if a == 0 { rows - 1 } else { row - 1 });
            let grid = Grid::from_box_cells([0.0; M], hi, cells).unwrap();
            out.push((disc_label, disc(&grid)));
            out.push((label, grid));
        }
    }
    out
}

fn all<const M: usize, const N: usize>(seed: u64) {
    for (g, (label, grid)) in test_grids::<M>().into_iter().enumerate() {
        let seed = seed + 100 * g as u64;
        let mut rng = Rng::new(seed);
        let c = per_axis::<M>(&mut rng);
        compare::<M, N, _, _>(label, &grid, Stretch::new(c), hand::Stretch { c }, seed + 1);
        let c = per_axis::<M>(&mut rng);
        compare::<M, N, _, _>(label, &grid, Bending::new(c), hand::Bending { c }, seed + 2);
        if M >= 2 {
            let c = per_pair::<M>(&mut rng);
            compare::<M, N, _, _>(label, &grid, Shear::new(c), hand::Shear { c }, seed + 3);
            // Coefficients that are not symmetric: the ordered pairs are summed as written.
            let mut c = per_pair::<M>(&mut rng);
            c[0][1] *= 0.3;
            compare::<M, N, _, _>(label, &grid, Shear::new(c), hand::Shear { c }, seed + 4);
            let c = rng.range(0.5, 1.5);
            compare::<M, N, _, _>(label, &grid, Twist::new(c), hand::Twist { c }, seed + 5);
        }
        let c = rng.range(0.5, 1.5);
        compare::<M, N, _, _>(label, &grid, Laplace::new(c), hand::Laplace { c }, seed + 6);
        let field = Field::new(|q: &[f64; M]| 1.0 + 0.5 * q.iter().sum::<f64>().sin());
        compare::<M, N, _, _>(
            label,
            &grid,
            Mixed::new(field.clone()),
            hand::Mixed { c: field },
            seed + 7,
        );
    }
}

#[test]
fn generated_matches_handwritten_m1_n3() {
    all::<1, 3>(10);
}

#[test]
fn generated_matches_handwritten_m2_n3() {
    all::<2, 3>(20);
}

#[test]
fn generated_matches_handwritten_m2_n4() {
    all::<2, 4>(30);
}

#[test]
fn generated_matches_handwritten_m3_n3() {
    all::<3, 3>(40);
}

/// Replacing the rest shape recomputes the generated kernels' rest caches: the new rest shape
/// has zero energy and exactly zero force, and any state gives bitwise the force of a model
/// built with the new rest shape from the start.
#[test]
fn replaced_rest_shape_renews_the_rest_caches() {
    let mut rng = Rng::new(77);
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0, 0.8], [23, 17]).unwrap();
    let (old, _) = rest_and_state::<2, 3>(&grid, &mut rng);
    let (new, x) = rest_and_state::<2, 3>(&grid, &mut rng);
    let new: Vec<[f64; 3]> = new.iter().map(|s| [s[0], 1.3 * s[1], s[2] - 0.2]).collect();
    let build = |rest: &[[f64; 3]]| {
        Model::<f64, 2, 3>::builder(grid.clone())
            .rest_positions(rest.to_vec())
            .potential(Stretch::new([1.0, 2.0]))
            .potential(Shear::new([[0.0, 0.7], [0.4, 0.0]]))
            .potential(Bending::new([0.1, 0.3]))
            .build()
            .unwrap()
    };
    let mut replaced = build(&old);
    replaced.set_rest_shape(new.clone()).unwrap();
    let fresh = build(&new);
    let n = grid.len();
    let mut f = vec![[f64::NAN; 3]; n];
    assert_eq!(replaced.internal_force(&new, 0.0, &mut f).unwrap(), 0.0);
    assert!(
        f.iter().flatten().all(|&v| v == 0.0),
        "force at the new rest shape"
    );
    let (mut fr, mut ff) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
    let er = replaced.internal_force(&x, 0.0, &mut fr).unwrap();
    let ef = fresh.internal_force(&x, 0.0, &mut ff).unwrap();
    assert!(er > 0.0);
    assert_eq!(er.to_bits(), ef.to_bits());
    assert!(fr
        .iter()
        .zip(&ff)
        .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits)));
}

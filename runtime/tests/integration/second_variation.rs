//! The second variation on the grid: `H v` against central differences of the force, its
//! symmetry, the assembled matrix against the matrix-free product, determinism across
//! thread counts, the positive semi-definite projection, pinned nodes, and the stable time
//! step against a dense eigensolver and against velocity Verlet.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::Rng;
use crate::common::*;
use frechet_runtime::{
    Assembly, Error, Field, Flux, Grid, Integrator, Jet, Model, Potential, Projection,
    SparseHessian, StatePart, VelocityVerlet, Workspace,
};
use nalgebra::{DMatrix, SymmetricEigen as NaEigen};

/// A random direction at every node of Q (NaN outside, so reading it poisons the result).
fn direction<const M: usize, const N: usize>(grid: &Grid<f64, M>, rng: &mut Rng) -> Vec<[f64; N]> {
    (0..grid.len())
        .map(|i| {
            if grid.is_inside(i) {
                rng.vector(1.0)
            } else {
                [f64::NAN; N]
            }
        })
        .collect()
}

fn dot<const N: usize>(a: &[[f64; N]], b: &[[f64; N]], inside: impl Fn(usize) -> bool) -> f64 {
    (0..a.len())
        .filter(|&i| inside(i))
        .map(|i| (0..N).map(|c| a[i][c] * b[i][c]).sum::<f64>())
        .sum()
}

fn max_abs<const N: usize>(a: &[[f64; N]]) -> f64 {
    a.iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()))
}

/// `-(F(x + εv) - F(x - εv)) / 2ε`, the product `H v` by central differences of a force.
fn force_difference<const N: usize>(
    force: impl Fn(&[[f64; N]], &mut [[f64; N]]),
    x: &[[f64; N]],
    v: &[[f64; N]],
) -> Vec<[f64; N]> {
    let eps = 1e-5;
    let shift = |s: f64| -> Vec<[f64; N]> {
        x.iter()
            .zip(v)
            .map(|(x, v)| core::array::from_fn(|c| x[c] + s * v[c]))
            .collect()
    };
    let (mut fp, mut fm) = (vec![[0.0; N]; x.len()], vec![[0.0; N]; x.len()]);
    force(&shift(eps), &mut fp);
    force(&shift(-eps), &mut fm);
    fp.iter()
        .zip(&fm)
        .map(|(p, m)| core::array::from_fn(|c| -(p[c] - m[c]) / (2.0 * eps)))
        .collect()
}

/// Asserts `got` equals `want` at every node of Q within `tol` of `want`'s largest entry,
/// and that `got` is exactly zero outside Q; returns the largest difference over it.
fn assert_close<const M: usize, const N: usize>(
    what: &str,
    grid: &Grid<f64, M>,
    got: &[[f64; N]],
    want: &[[f64; N]],
    tol: f64,
) -> f64 {
    let scale = max_abs(want);
    assert!(scale > 0.0, "{what}: zero reference");
    let mut worst = 0.0f64;
    for i in 0..grid.len() {
        if !grid.is_inside(i) {
            assert_eq!(got[i], [0.0; N], "{what}: nonzero outside Q at node {i}");
            continue;
        }
        for c in 0..N {
            let err = (got[i][c] - want[i][c]).abs();
            worst = worst.max(err / scale);
            assert!(
                err <= tol * scale,
                "{what}: node {i} comp {c}: {} vs {} (scale {scale:.3e})",
                got[i][c],
                want[i][c]
            );
        }
    }
    worst
}

/// Every property of one potential's second variation on `grid` at a random state:
/// `H v` against differences of the force (to `tol`), then, where the potential linearises
/// exactly, symmetry, the assembled matrix's product and the matrix's symmetry to 1e-12,
/// and bitwise the same results on one and on two threads.
fn check_potential<const M: usize, const N: usize, P: Potential<f64, M, N> + 'static>(
    grid: &Grid<f64, M>,
    potential: P,
    seed: u64,
    tol: f64,
) {
    let exact = tol <= 1e-6;
    let mut rng = Rng::new(seed);
    let name = potential.name();
    let (rest, x) = rest_and_state::<M, N>(grid, &mut rng);
    let asm = Assembly::new(grid, potential, &rest).unwrap();
    let (v, w) = (
        direction::<M, N>(grid, &mut rng),
        direction::<M, N>(grid, &mut rng),
    );
    let mut hv = vec![[0.0; N]; grid.len()];
    asm.hessian_vec(&x, 0.0, &v, &mut hv).unwrap();
    let fd = force_difference(
        |x, f| {
            asm.force(x, 0.0, f).unwrap();
        },
        &x,
        &v,
    );
    let worst = assert_close(&format!("{name} H v vs FD"), grid, &hv, &fd, tol);
    println!("{name} M={M} N={N}: |Hv - FD| / max|Hv| = {worst:.2e}");

    let mut hw = vec![[0.0; N]; grid.len()];
    asm.hessian_vec(&x, 0.0, &w, &mut hw).unwrap();
    let inside = |i: usize| grid.is_inside(i);
    let (whv, vhw) = (dot(&w, &hv, inside), dot(&v, &hw, inside));
    let sym_tol = if exact { 1e-12 } else { 1e-7 };
    let norm = dot(&hv, &hv, inside).sqrt() * dot(&w, &w, inside).sqrt();
    assert!(
        (whv - vhw).abs() <= sym_tol * norm,
        "{name}: w·Hv = {whv} vs v·Hw = {vhw}"
    );

    let h = asm.hessian(&x, 0.0, Projection::None).unwrap();
    let zeroed: Vec<[f64; N]> = v
        .iter()
        .map(|v| if v[0].is_nan() { [0.0; N] } else { *v })
        .collect();
    let mut mv = vec![[0.0; N]; grid.len()];
    h.mul_vec(&zeroed, &mut mv);
    let mat_tol = if exact { 1e-12 } else { 1e-7 };
    assert_close(&format!("{name} matrix v vs H v"), grid, &mv, &hv, mat_tol);
    assert_symmetric(name, &h, mat_tol);

    let (hv1, h1) = in_pool(1, || product_and_matrix(&asm, &x, &v));
    let (hv2, h2) = in_pool(2, || product_and_matrix(&asm, &x, &v));
    assert_eq!(bits(&hv1), bits(&hv2), "{name}: H v on 1 vs 2 threads");
    assert_eq!(
        bits(&hv1),
        bits(&hv),
        "{name}: H v on 1 thread vs the default pool"
    );
    assert_eq!(h1, h2, "{name}: matrix on 1 vs 2 threads");
    let v1: Vec<u64> = h1.values().iter().map(|v| v.to_bits()).collect();
    let v2: Vec<u64> = h2.values().iter().map(|v| v.to_bits()).collect();
    assert_eq!(v1, v2, "{name}: matrix bits on 1 vs 2 threads");
}

fn product_and_matrix<const M: usize, const N: usize>(
    asm: &Assembly<f64, M, N>,
    x: &[[f64; N]],
    v: &[[f64; N]],
) -> (Vec<[f64; N]>, SparseHessian<f64, N>) {
    let mut hv = vec![[0.0; N]; x.len()];
    asm.hessian_vec(x, 0.0, v, &mut hv).unwrap();
    (hv, asm.hessian(x, 0.0, Projection::None).unwrap())
}

fn bits<const N: usize>(a: &[[f64; N]]) -> Vec<u64> {
    a.iter().flatten().map(|v| v.to_bits()).collect()
}

fn assert_symmetric<const N: usize>(name: &str, h: &SparseHessian<f64, N>, tol: f64) {
    let scale = h.values().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for n in 0..h.nodes() {
        for b in h.row_ptr()[n]..h.row_ptr()[n + 1] {
            let m = h.cols()[b];
            let (a, t) = (
                h.block(n, m).unwrap(),
                h.block(m, n).expect("symmetric pattern"),
            );
            for i in 0..N {
                for j in 0..N {
                    assert!(
                        (a[i][j] - t[j][i]).abs() <= tol * scale,
                        "{name}: block ({n}, {m}) is not symmetric"
                    );
                }
            }
        }
    }
}

/// Every common potential that the dimensions allow: the exact ones to 1e-6, those that
/// use the provided central differences to 1e-5.
fn all_potentials<const M: usize, const N: usize>(grid: &Grid<f64, M>, seed: u64) {
    let mut rng = Rng::new(seed);
    let c = per_axis::<M>(&mut rng);
    check_potential::<M, N, _>(grid, Stretch { c }, seed, 1e-6);
    check_potential::<M, N, _>(grid, Bending { c }, seed + 1, 1e-6);
    check_potential::<M, N, _>(grid, Laplace { c: 0.7 }, seed + 2, 1e-5);
    let field = Field::new(|q: &[f64; M]| 1.0 + 0.5 * q.iter().sum::<f64>().sin());
    check_potential::<M, N, _>(grid, Mixed { c: field }, seed + 3, 1e-5);
    if M >= 2 {
        let c = per_pair::<M>(&mut rng);
        check_potential::<M, N, _>(grid, Shear { c }, seed + 4, 1e-6);
        check_potential::<M, N, _>(grid, Twist { c: 1.3 }, seed + 5, 1e-5);
    }
}

#[test]
fn second_variation_m1_n2() {
    let grid = Grid::new([12], [0.1], [0.27]).unwrap();
    all_potentials::<1, 2>(&grid, 110);
    let masked = grid.with_mask(|q| (q[0] - 1.45).abs() > 0.1).unwrap();
    all_potentials::<1, 2>(&masked, 120);
}

#[test]
fn second_variation_m2_n3() {
    let grid = Grid::new([6, 7], [-0.6, -0.7], [0.23, 0.21]).unwrap();
    all_potentials::<2, 3>(&grid, 130);
    let masked = grid
        .with_mask(|q| !(q[0] > 0.0 && q[1] > 0.0) && (q[0] + 0.14).hypot(q[1] + 0.07) > 0.1)
        .unwrap();
    all_potentials::<2, 3>(&masked, 140);
}

#[test]
fn second_variation_m3_n3() {
    let grid = Grid::new([4, 5, 4], [0.0; 3], [0.3, 0.25, 0.35]).unwrap();
    all_potentials::<3, 3>(&grid, 150);
    let ball = grid
        .with_mask(|q| (q[0] - 0.45).powi(2) + (q[1] - 0.5).powi(2) + (q[2] - 0.5).powi(2) < 0.5)
        .unwrap();
    all_potentials::<3, 3>(&ball, 160);
}

/// A sheet with every exact potential, a varying mass density and its left edge pinned.
fn pinned_sheet(pin: bool) -> Model<f64, 2, 3> {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [5, 4]).unwrap();
    let builder = Model::builder(grid)
        .potential(Stretch { c: [1.0, 1.2] })
        .potential(Shear {
            c: [[0.0, 0.5], [0.5, 0.0]],
        })
        .potential(Bending { c: [0.01, 0.02] })
        .rest_shape(|q| [q[0], q[1], 0.3 * q[0] * q[1]])
        .mass_density_field(Field::new(|q: &[f64; 2]| 1.0 + q[0] + 0.5 * q[1]));
    let builder = if pin {
        builder.pin_where(|q| q[0] < 1e-9)
    } else {
        builder
    };
    builder.build().unwrap()
}

#[test]
fn model_sums_its_potentials_and_eliminates_pins() {
    let model = pinned_sheet(true);
    let grid = model.grid().clone();
    let x = near_rest(&model, 7);
    let mut rng = Rng::new(8);
    let v = direction::<2, 3>(&grid, &mut rng);
    let pinned = model.pinned().to_vec();
    assert_eq!(pinned.len(), 5);

    // The model's product is the sum of its potentials' with pinned nodes eliminated.
    let mut free_v = v.clone();
    for &i in &pinned {
        free_v[i] = [0.0; 3];
    }
    let mut sum = vec![[0.0; 3]; grid.len()];
    for a in model.potentials() {
        let mut part = vec![[0.0; 3]; grid.len()];
        a.hessian_vec(&x, 0.0, &free_v, &mut part).unwrap();
        for (s, p) in sum.iter_mut().zip(&part) {
            for c in 0..3 {
                s[c] += p[c];
            }
        }
    }
    for &i in &pinned {
        sum[i] = [0.0; 3];
    }
    let mut hv = vec![[0.0; 3]; grid.len()];
    model.hessian_vec(&x, 0.0, &v, &mut hv).unwrap();
    assert_close("model H v vs sum of potentials", &grid, &hv, &sum, 1e-14);
    for &i in &pinned {
        assert_eq!(hv[i], [0.0; 3], "H v at pinned node {i}");
    }
    let fd = force_difference(
        |x, f| {
            model.internal_force(x, 0.0, f).unwrap();
        },
        &x,
        &free_v,
    );
    let mut fd_free = fd.clone();
    for &i in &pinned {
        fd_free[i] = [0.0; 3];
    }
    assert_close("model H v vs FD", &grid, &hv, &fd_free, 1e-6);

    // Bitwise the same on one and two threads, and with one workspace used in turn for the
    // model and one of its potentials.
    let on = |threads: usize| {
        in_pool(threads, || {
            let mut out = vec![[0.0; 3]; grid.len()];
            model.hessian_vec(&x, 0.0, &v, &mut out).unwrap();
            out
        })
    };
    assert_eq!(bits(&on(1)), bits(&on(2)), "model H v on 1 vs 2 threads");
    let mut ws = Workspace::new();
    let (mut again, mut part) = (vec![[0.0; 3]; grid.len()], vec![[0.0; 3]; grid.len()]);
    model
        .hessian_vec_in(&mut ws, &x, 0.0, &v, &mut again)
        .unwrap();
    model.potentials()[1]
        .hessian_vec_in(&mut ws, &x, 0.0, &free_v, &mut part)
        .unwrap();
    model
        .hessian_vec_in(&mut ws, &x, 0.0, &v, &mut again)
        .unwrap();
    assert_eq!(
        bits(&again),
        bits(&hv),
        "a workspace shared with an assembly"
    );

    // A direction that moves only pinned nodes changes nothing.
    let mut only_pins = vec![[0.0; 3]; grid.len()];
    for &i in &pinned {
        only_pins[i] = [1.0, -2.0, 3.0];
    }
    model.hessian_vec(&x, 0.0, &only_pins, &mut hv).unwrap();
    assert!(hv.iter().all(|h| *h == [0.0; 3]), "pinned directions act");

    // The matrix: pinned rows and columns are zero; it is the same operator.
    let h = model.hessian(&x, 0.0, Projection::None).unwrap();
    let dense = h.to_dense();
    let dim = grid.len() * 3;
    for &i in &pinned {
        for c in 0..3 {
            let r = i * 3 + c;
            assert!(
                (0..dim).all(|k| dense[r * dim + k] == 0.0),
                "row of pinned node {i}"
            );
            assert!(
                (0..dim).all(|k| dense[k * dim + r] == 0.0),
                "column of pinned node {i}"
            );
        }
        assert!(h.block(i, i).is_none());
    }
    let mut mv = vec![[0.0; 3]; grid.len()];
    h.mul_vec(&free_v, &mut mv);
    model.hessian_vec(&x, 0.0, &v, &mut hv).unwrap();
    assert_close("model matrix v vs H v", &grid, &mv, &hv, 1e-12);
    assert_eq!(h.nnz(), h.block_count() * 9);
}

/// The smallest eigenvalue of a dense symmetric matrix, and its largest magnitude.
fn extreme_eigenvalues(dense: &[f64], dim: usize) -> (f64, f64) {
    let e = NaEigen::new(DMatrix::from_row_slice(dim, dim, dense));
    let min = e.eigenvalues.iter().cloned().fold(f64::INFINITY, f64::min);
    let norm = e.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    (min, norm)
}

#[test]
fn projection_is_positive_semidefinite() {
    // Compressed and twisted: indefinite site Hessians.
    let model = pinned_sheet(false);
    let grid = model.grid().clone();
    let x: Vec<[f64; 3]> = near_rest(&model, 3)
        .iter()
        .map(|p| [0.7 * p[0], 0.8 * p[1], p[2]])
        .collect();
    let dim = grid.len() * 3;
    let exact = model.hessian(&x, 0.0, Projection::None).unwrap();
    let (min, norm) = extreme_eigenvalues(&exact.to_dense(), dim);
    assert!(
        min < -1e-6 * norm,
        "the compressed state should be indefinite: {min}"
    );
    let projected = model.hessian(&x, 0.0, Projection::PerSite).unwrap();
    let (min, norm) = extreme_eigenvalues(&projected.to_dense(), dim);
    println!("projected: smallest eigenvalue {min:.3e}, norm {norm:.3e}");
    assert!(
        min >= -1e-12 * norm,
        "projected matrix has eigenvalue {min}"
    );
    assert_eq!(
        projected.cols(),
        exact.cols(),
        "projection keeps the pattern"
    );

    // Stretched everywhere: every stretch site's Hessian is positive semi-definite, so the
    // projection changes nothing.
    let (grid, flat) = flat_sheet(4);
    let stretch = Assembly::new(&grid, Stretch { c: [1.0, 0.7] }, &flat).unwrap();
    let mut rng = Rng::new(4);
    let x: Vec<[f64; 3]> = flat
        .iter()
        .map(|p| {
            let n: [f64; 3] = rng.vector(0.01);
            [1.3 * p[0] + n[0], 1.2 * p[1] + n[1], n[2]]
        })
        .collect();
    let exact = stretch.hessian(&x, 0.0, Projection::None).unwrap();
    let projected = stretch.hessian(&x, 0.0, Projection::PerSite).unwrap();
    assert_eq!(exact, projected);
}

#[test]
fn bad_inputs_are_refused() {
    let model = pinned_sheet(true);
    let n = model.grid().len();
    let x = model.rest_shape().to_vec();
    let v = vec![[1.0; 3]; n];
    let mut out = vec![[0.0; 3]; n];
    let short = vec![[0.0; 3]; n - 1];
    assert!(matches!(
        model.hessian_vec(&short, 0.0, &v, &mut out),
        Err(Error::StateLength {
            part: StatePart::Position,
            ..
        })
    ));
    assert!(matches!(
        model.hessian_vec(&x, 0.0, &short, &mut out),
        Err(Error::StateLength {
            part: StatePart::Direction,
            ..
        })
    ));
    let mut short_out = short.clone();
    assert!(matches!(
        model.hessian_vec(&x, 0.0, &v, &mut short_out),
        Err(Error::StateLength {
            part: StatePart::Force,
            ..
        })
    ));
    let mut bad_v = v.clone();
    bad_v[7][1] = f64::NAN;
    assert!(matches!(
        model.hessian_vec(&x, 0.0, &bad_v, &mut out),
        Err(Error::NonFiniteState {
            part: StatePart::Direction,
            node: 7,
            component: 1
        })
    ));
    // A pinned node's direction is read as zero, whatever it holds.
    let pinned = model.pinned()[0];
    let mut at_pin = v.clone();
    at_pin[pinned][0] = f64::NAN;
    model.hessian_vec(&x, 0.0, &at_pin, &mut out).unwrap();
    assert!(out.iter().flatten().all(|c| c.is_finite()));
    let mut bad_x = x.clone();
    bad_x[9][2] = f64::INFINITY;
    assert!(matches!(
        model.hessian_vec(&bad_x, 0.0, &v, &mut out),
        Err(Error::NonFiniteState {
            part: StatePart::Position,
            node: 9,
            component: 2
        })
    ));
    assert!(matches!(
        model.hessian(&bad_x, 0.0, Projection::None),
        Err(Error::NonFiniteState {
            part: StatePart::Position,
            node: 9,
            component: 2
        })
    ));
    assert!(matches!(
        model.hessian_vec(&x, f64::NAN, &v, &mut out),
        Err(Error::NonFiniteTime { .. })
    ));
    // Positions so large that the fluxes overflow.
    let huge: Vec<[f64; 3]> = x.iter().map(|p| p.map(|c| c * 1e200)).collect();
    assert!(matches!(
        model.hessian_vec(&huge, 0.0, &v, &mut out),
        Err(Error::NonFiniteHessian { .. })
    ));
}

/// `M^{-1/2} H M^{-1/2}` over the free nodes, dense, from the assembled matrix.
fn mass_scaled_dense(model: &Model<f64, 2, 3>, x: &[[f64; 3]]) -> (Vec<f64>, usize) {
    let h = model.hessian(x, 0.0, Projection::None).unwrap();
    let dense = h.to_dense();
    let all = model.grid().len() * 3;
    let free: Vec<usize> = model
        .grid()
        .nodes()
        .filter(|i| !model.pinned().contains(i))
        .flat_map(|i| (0..3).map(move |c| i * 3 + c))
        .collect();
    let dim = free.len();
    let inv_root = |k: usize| 1.0 / model.masses()[k / 3].sqrt();
    let mut a = vec![0.0; dim * dim];
    for (r, &i) in free.iter().enumerate() {
        for (c, &j) in free.iter().enumerate() {
            a[r * dim + c] = inv_root(i) * dense[i * all + j] * inv_root(j);
        }
    }
    (a, dim)
}

#[test]
fn stable_time_step_matches_dense_and_verlet() {
    let model = pinned_sheet(true);
    let mut state = model.rest_state();
    state.x = near_rest(&model, 11);
    let (a, dim) = mass_scaled_dense(&model, &state.x);
    let e = NaEigen::new(DMatrix::from_row_slice(dim, dim, &a));
    let lambda = e
        .eigenvalues
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    let estimate = model.max_frequency_squared(&state).unwrap();
    let dt = model.stable_time_step(&state).unwrap();
    let exact_dt = 2.0 / lambda.sqrt();
    println!("λ_max {lambda:.6e} (dense) vs {estimate:.6e}; dt {dt:.6e} vs {exact_dt:.6e}");
    assert!(
        (dt - exact_dt).abs() <= 0.05 * exact_dt,
        "dt {dt} vs {exact_dt}"
    );
    // The estimate errs high by at most its tolerance (0.5%), never low.
    assert!(estimate >= lambda * (1.0 - 1e-9) && estimate <= lambda * 1.01);
    let same = in_pool(1, || model.max_frequency_squared(&state).unwrap());
    assert_eq!(
        same.to_bits(),
        estimate.to_bits(),
        "1 thread vs the default pool"
    );

    // Velocity Verlet just below the limit stays bounded; just above, it blows up.
    let run = |factor: f64| -> Result<f64, Error> {
        let mut s = state.clone();
        let mut verlet = VelocityVerlet::new(&model);
        let e0 = model.total_energy(&s)?;
        let mut worst = 1.0f64;
        for _ in 0..600 {
            verlet.step(&model, &mut s, factor * dt)?;
            worst = worst.max(model.total_energy(&s)? / e0);
        }
        Ok(worst)
    };
    let below = run(0.9).unwrap();
    println!("0.9 dt: largest energy ratio {below:.3}");
    assert!(below < 10.0, "0.9 dt: energy grew by {below}");
    match run(1.2) {
        Ok(growth) => {
            println!("1.2 dt: largest energy ratio {growth:.3e}");
            assert!(growth > 1e6, "1.2 dt: energy grew only by {growth}");
        }
        Err(e @ (Error::NonFiniteStep { .. } | Error::StepEnergy { .. })) => {
            println!("1.2 dt: {e}")
        }
        Err(e) => panic!("1.2 dt: unexpected error {e}"),
    }

    // Nothing stiff: no limit.
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [2, 2]).unwrap();
    let loose = Model::<f64, 2, 3>::builder(grid)
        .rest_shape(|q| [q[0], q[1], 0.0])
        .build()
        .unwrap();
    let rest = loose.rest_state();
    assert_eq!(loose.max_frequency_squared(&rest).unwrap(), 0.0);
    assert_eq!(loose.stable_time_step(&rest).unwrap(), f64::INFINITY);
}

/// A potential with the closed-form projection of `c (|v| − S)²` terms
/// (`Potential::term_hessian_projected`), as `potential!` generates it, around a
/// hand-written one whose only term reads one slot `v` with rest slot `S`.
#[derive(Clone)]
struct Closed<P> {
    inner: P,
    c: [f64; 2],
    /// The term's slot at a jet (`d1[j]` or `d2[j][j]`).
    slot: fn(&Jet<f64, 2, 3>, usize) -> [f64; 3],
}

impl<P: Potential<f64, 2, 3>> Potential<f64, 2, 3> for Closed<P> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn terms(&self) -> &'static [frechet_runtime::TermInfo] {
        self.inner.terms()
    }
    fn term_density(&self, t: usize, i: &[usize], j: &Jet<f64, 2, 3>, r: &Jet<f64, 2, 3>) -> f64 {
        self.inner.term_density(t, i, j, r)
    }
    fn term_flux(
        &self,
        t: usize,
        i: &[usize],
        j: &Jet<f64, 2, 3>,
        r: &Jet<f64, 2, 3>,
        f: &mut Flux<f64, 2, 3>,
    ) -> f64 {
        self.inner.term_flux(t, i, j, r, f)
    }
    fn term_flux_linear(
        &self,
        t: usize,
        i: &[usize],
        j: &Jet<f64, 2, 3>,
        r: &Jet<f64, 2, 3>,
        d: &Jet<f64, 2, 3>,
        f: &mut Flux<f64, 2, 3>,
    ) -> f64 {
        self.inner.term_flux_linear(t, i, j, r, d, f)
    }
    fn term_hessian_projected(
        &self,
        _: usize,
        i: &[usize],
        j: &Jet<f64, 2, 3>,
        r: &Jet<f64, 2, 3>,
        block: &mut [f64],
    ) -> Option<()> {
        let s = frechet_runtime::kernel::norm((self.slot)(r, i[0]));
        frechet_runtime::kernel::projected_norm_penalty_hessian(
            block,
            self.c[i[0]],
            (self.slot)(j, i[0]),
            s,
        )
    }
    fn euler_lagrange(&self) -> &'static str {
        self.inner.euler_lagrange()
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        self.inner.euler_lagrange_latex()
    }
    fn check_coefficients(&self) -> Result<(), frechet_runtime::CoefficientError> {
        self.inner.check_coefficients()
    }
}

/// The sheet of [`pinned_sheet`], with or without closed forms for stretch and bending, on
/// `cells × cells` cells.
fn sheet(cells: usize, closed: bool, pin: bool) -> Model<f64, 2, 3> {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [cells, cells]).unwrap();
    let (stretch, bending) = ([1.0, 1.2], [0.01, 0.02]);
    let builder = Model::builder(grid).potential(Shear {
        c: [[0.0, 0.5], [0.5, 0.0]],
    });
    let builder = if closed {
        builder
            .potential(Closed {
                inner: Stretch { c: stretch },
                c: stretch,
                slot: |j, a| j.d1[a],
            })
            .potential(Closed {
                inner: Bending { c: bending },
                c: bending,
                slot: |j, a| j.d2[a][a],
            })
    } else {
        builder
            .potential(Stretch { c: stretch })
            .potential(Bending { c: bending })
    };
    let builder = builder.rest_shape(|q| [q[0], q[1], 0.3 * q[0] * q[1]]);
    let builder = if pin {
        builder.pin_where(|q| q[0] < 1e-9 || (q[1] - 0.5).abs() < 1e-9)
    } else {
        builder
    };
    builder.build().unwrap()
}

/// Compressed along one axis and stretched along the other, with noise: every kind of site
/// has indefinite local Hessians somewhere.
fn squeezed(model: &Model<f64, 2, 3>, seed: u64) -> Vec<[f64; 3]> {
    near_rest(model, seed)
        .iter()
        .map(|p| [0.7 * p[0], 1.2 * p[1], p[2]])
        .collect()
}

fn value_bits(h: &SparseHessian<f64, 3>) -> Vec<u64> {
    h.values().iter().map(|v| v.to_bits()).collect()
}

#[test]
fn closed_form_projection_equals_the_eigensolvers() {
    let (closed, numeric) = (sheet(6, true, false), sheet(6, false, false));
    let x = squeezed(&closed, 11);
    let exact = closed.hessian(&x, 0.0, Projection::None).unwrap();
    assert_eq!(
        value_bits(&exact),
        value_bits(&numeric.hessian(&x, 0.0, Projection::None).unwrap()),
        "the exact Hessian does not use the closed forms"
    );
    let dim = closed.grid().len() * 3;
    let (min, norm) = extreme_eigenvalues(&exact.to_dense(), dim);
    assert!(min < -1e-6 * norm, "the state should be indefinite: {min}");
    for projection in [Projection::PerSite, Projection::Absolute] {
        let a = closed.hessian(&x, 0.0, projection).unwrap();
        let b = numeric.hessian(&x, 0.0, projection).unwrap();
        assert_eq!(a.cols(), b.cols());
        let scale = b.values().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (k, (p, q)) in a.values().iter().zip(b.values()).enumerate() {
            assert!(
                (p - q).abs() <= 1e-12 * scale,
                "{projection:?} entry {k}: closed form {p} vs eigensolver {q}"
            );
        }
        let (min, norm) = extreme_eigenvalues(&a.to_dense(), dim);
        assert!(min >= -1e-12 * norm, "{projection:?}: eigenvalue {min}");
    }
}

#[test]
fn cached_pattern_and_reused_matrix_match_a_fresh_assembly() {
    for pin in [false, true] {
        let model = sheet(12, true, pin);
        let (x1, x2) = (squeezed(&model, 1), squeezed(&model, 2));
        for projection in [Projection::None, Projection::PerSite, Projection::Absolute] {
            // A fresh model has no pattern yet; `model` keeps the one of its first call.
            let fresh = sheet(12, true, pin).hessian(&x2, 0.0, projection).unwrap();
            let first = model.hessian(&x1, 0.0, projection).unwrap();
            let again = model.hessian(&x2, 0.0, projection).unwrap();
            assert_eq!(again.cols(), fresh.cols());
            assert_eq!(again.row_ptr(), fresh.row_ptr());
            assert_eq!(value_bits(&again), value_bits(&fresh), "{projection:?}");
            let mut into = first.clone();
            model.hessian_into(&x2, 0.0, projection, &mut into).unwrap();
            assert_eq!(value_bits(&into), value_bits(&fresh), "{projection:?} into");
            // A matrix of another model is replaced, not written into.
            let small = sheet(5, true, pin);
            let mut other = small.hessian(small.rest_shape(), 0.0, projection).unwrap();
            model
                .hessian_into(&x2, 0.0, projection, &mut other)
                .unwrap();
            assert_eq!(other.cols(), fresh.cols());
            assert_eq!(
                value_bits(&other),
                value_bits(&fresh),
                "{projection:?} other"
            );
        }
    }
}

#[test]
fn assembled_matrix_is_the_same_on_one_and_two_threads() {
    // Large enough that two threads cut the rows into several chunks.
    for closed in [false, true] {
        let model = sheet(40, closed, true);
        let x = squeezed(&model, 5);
        for projection in [Projection::None, Projection::PerSite, Projection::Absolute] {
            let one = in_pool(1, || model.hessian(&x, 0.0, projection).unwrap());
            let two = in_pool(2, || model.hessian(&x, 0.0, projection).unwrap());
            let three = in_pool(3, || model.hessian(&x, 0.0, projection).unwrap());
            assert_eq!(value_bits(&one), value_bits(&two), "{projection:?}");
            assert_eq!(value_bits(&one), value_bits(&three), "{projection:?}");
        }
    }
}

/// A sheet wide enough that `H v` runs in several bands of rows (each recomputing the site
/// rows its neighbours share): the product equals differences of the force, is the same bits
/// on one, two and three threads, and the assembled matrix's product agrees.
#[test]
fn products_over_several_bands_match_differences_and_thread_counts() {
    let model = sheet(200, false, true);
    let x = squeezed(&model, 11);
    let v = direction::<2, 3>(model.grid(), &mut Rng::new(12));
    let product = |threads: usize| {
        in_pool(threads, || {
            let mut out = vec![[0.0; 3]; x.len()];
            model.hessian_vec(&x, 0.0, &v, &mut out).unwrap();
            out
        })
    };
    let one = product(1);
    assert_eq!(bits(&one), bits(&product(2)));
    assert_eq!(bits(&one), bits(&product(3)));
    let free: Vec<[f64; 3]> = (0..x.len())
        .map(|i| if model.is_free(i) { v[i] } else { [0.0; 3] })
        .collect();
    let mut want = force_difference(
        |y, f| {
            model.internal_force(y, 0.0, f).unwrap();
        },
        &x,
        &free,
    );
    for (i, w) in want.iter_mut().enumerate() {
        if !model.is_free(i) {
            *w = [0.0; 3];
        }
    }
    assert_close("bands vs differences", model.grid(), &one, &want, 1e-6);
    let h = model.hessian(&x, 0.0, Projection::None).unwrap();
    let mut matrix = vec![[0.0; 3]; x.len()];
    h.mul_vec(&free, &mut matrix);
    assert_close("bands vs matrix", model.grid(), &one, &matrix, 1e-12);
}

/// A workspace cuts the grid into bands of rows by the pool of its first product: fresh ones
/// made in pools of one, two and five threads cut a sheet of 41 rows into 2, 4 and 9 bands,
/// whose products must be bitwise the same (sites a band shares with its neighbours are
/// computed alike by each).
#[test]
fn products_do_not_depend_on_where_bands_are_cut() {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [40, 33]).unwrap();
    let mut rng = Rng::new(21);
    let (rest, x) = rest_and_state::<2, 3>(&grid, &mut rng);
    let model = Model::builder(grid.clone())
        .potential(Stretch { c: [1.0, 1.2] })
        .potential(Shear {
            c: [[0.0, 0.5], [0.5, 0.0]],
        })
        .potential(Bending { c: [0.01, 0.02] })
        .rest_positions(rest)
        .pin_where(|q| q[0] < 1e-9)
        .build()
        .unwrap();
    let v = direction::<2, 3>(&grid, &mut rng);
    let fresh = |threads: usize| {
        in_pool(threads, || {
            let (mut ws, mut out) = (Workspace::new(), vec![[0.0; 3]; grid.len()]);
            model
                .hessian_vec_in(&mut ws, &x, 0.0, &v, &mut out)
                .unwrap();
            out
        })
    };
    let one = bits(&fresh(1));
    for threads in [2, 5] {
        assert_eq!(
            one,
            bits(&fresh(threads)),
            "H v, bands cut for {threads} threads"
        );
    }
}

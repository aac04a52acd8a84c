//! Boundary weights: `Quadrature::SecondOrder` integrates constant densities exactly for
//! every placement, makes `E_h` converge to `E` at second order where the reference scheme
//! converges at first, keeps the force the exact gradient and `H v` its exact derivative, and
//! gives a hanging sheet the analytic equilibrium with its free edges' natural boundary
//! conditions.

use crate::common::*;
use frechet_runtime::{Assembly, Grid, Model, NewtonOptions, Potential, Projection, Quadrature};

fn box_grid(nodes: [usize; 2], size: [f64; 2]) -> Grid<f64, 2> {
    Grid::from_box_nodes([0.0; 2], size, nodes).unwrap()
}

fn positions(grid: &Grid<f64, 2>, f: impl Fn([f64; 2]) -> [f64; 3]) -> Vec<[f64; 3]> {
    (0..grid.len()).map(|i| f(grid.q(i))).collect()
}

fn energy<P: Potential<f64, 2, 3> + 'static>(
    grid: &Grid<f64, 2>,
    potential: P,
    rest: &[[f64; 3]],
    x: &[[f64; 3]],
    quadrature: Quadrature,
) -> f64 {
    Assembly::with_quadrature(grid, potential, rest, quadrature)
        .unwrap()
        .energy(x, 0.0)
        .unwrap()
}

/// A density that is the same at every site integrates to that constant times the area of
/// Q: edges (staggered along one axis), second differences (sites a cell short of the
/// boundary), cells, and the reference scheme's excess over it.
#[test]
fn second_order_weights_integrate_constants_exactly() {
    let size = [1.3, 0.7];
    let area = size[0] * size[1];
    let grid = box_grid([9, 6], size);
    let flat = positions(&grid, |q| [q[0], q[1], 0.0]);
    // Uniformly stretched: every edge's |∂_j r| = λ_j.
    let lambda = [1.2, 0.9];
    let stretched = positions(&grid, |q| [lambda[0] * q[0], lambda[1] * q[1], 0.0]);
    let c = [0.8, 1.3];
    let stretch = c[0] * (lambda[0] - 1.0f64).powi(2) + c[1] * (lambda[1] - 1.0f64).powi(2);
    // A paraboloid: second differences of a quadratic are exact, |∂_jj r| = 2 a_j.
    let a = [0.4, 0.25];
    let bowl = positions(&grid, |q| {
        [q[0], q[1], a[0] * q[0] * q[0] + a[1] * q[1] * q[1]]
    });
    let bending = c[0] * (2.0 * a[0]).powi(2) + c[1] * (2.0 * a[1]).powi(2);
    // Sheared: ⟨∂_0 r, ∂_1 r⟩ = κ at every cell.
    let kappa = 0.3;
    let sheared = positions(&grid, |q| [q[0] + kappa * q[1], q[1], 0.0]);
    let cs = [[0.0, 0.6], [0.6, 0.0]];
    let shear = 2.0 * cs[0][1] * kappa * kappa;

    type Energy<'a> = Box<dyn Fn(Quadrature) -> f64 + 'a>;
    let cases: [(&str, f64, Energy); 3] = [
        (
            "stretch",
            stretch,
            Box::new(|q| energy(&grid, Stretch { c }, &flat, &stretched, q)),
        ),
        (
            "bending",
            bending,
            Box::new(|q| energy(&grid, Bending { c }, &flat, &bowl, q)),
        ),
        (
            "shear",
            shear,
            Box::new(|q| energy(&grid, Shear { c: cs }, &flat, &sheared, q)),
        ),
    ];
    for (name, density, e) in cases {
        let exact = density * area;
        let second = e(Quadrature::SecondOrder);
        assert!(
            (second - exact).abs() <= 1e-12 * exact,
            "{name}: second order {second} vs exact {exact}"
        );
        let reference = e(Quadrature::Reference);
        println!("{name}: exact {exact:.6}, second order {second:.6}, reference {reference:.6}");
        if name != "shear" {
            // Cells carry V in both; the other placements do not in the reference scheme.
            assert!(
                (reference - exact).abs() > 1e-3 * exact,
                "{name}: the reference scheme should not be exact at the boundary"
            );
        }
    }
}

/// The body of the convergence test: not an isometry, curved, no second derivative zero.
fn body(q: [f64; 2]) -> [f64; 3] {
    let e = (0.5 * q[0]).exp();
    [
        q[0] + 0.1 * q[1].sin(),
        q[1] + 0.1 * q[0] * q[0],
        0.2 * e * q[1].cos(),
    ]
}

/// The continuum density of stretch + shear + bending at `q` for [`body`] against the flat
/// rest shape, from the analytic derivatives.
fn continuum_density(q: [f64; 2], c: [f64; 2], cs: f64, b: [f64; 2]) -> f64 {
    let e = (0.5 * q[0]).exp();
    let (s, co) = q[1].sin_cos();
    let r0 = [1.0, 0.2 * q[0], 0.1 * e * co];
    let r1 = [0.1 * co, 1.0, -0.2 * e * s];
    let r00 = [0.0, 0.2, 0.05 * e * co];
    let r11 = [-0.1 * s, 0.0, -0.2 * e * co];
    let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let dot: f64 = r0.iter().zip(&r1).map(|(a, b)| a * b).sum();
    c[0] * (norm(r0) - 1.0).powi(2)
        + c[1] * (norm(r1) - 1.0).powi(2)
        + 2.0 * cs * dot * dot
        + b[0] * norm(r00).powi(2)
        + b[1] * norm(r11).powi(2)
}

/// `∫_[0,1]² f` by 8 × 8 panels of 10-point Gauss–Legendre: the integrand is analytic, so
/// this is exact to rounding.
fn integrate(f: impl Fn([f64; 2]) -> f64) -> f64 {
    const X: [f64; 5] = [
        0.148_874_338_981_631_2,
        0.433_395_394_129_247_2,
        0.679_409_568_299_024_4,
        0.865_063_366_688_984_5,
        0.973_906_528_517_171_7,
    ];
    const W: [f64; 5] = [
        0.295_524_224_714_752_9,
        0.269_266_719_309_996_4,
        0.219_086_362_515_982,
        0.149_451_349_150_580_6,
        0.066_671_344_308_688_1,
    ];
    let nodes: Vec<(f64, f64)> = X
        .iter()
        .zip(&W)
        .flat_map(|(&x, &w)| [(-x, w), (x, w)])
        .collect();
    let panels = 8;
    let h = 1.0 / panels as f64;
    let mut total = 0.0;
    for i in 0..panels {
        for j in 0..panels {
            for &(x, wx) in &nodes {
                for &(y, wy) in &nodes {
                    let q = [
                        h * (i as f64 + 0.5 * (x + 1.0)),
                        h * (j as f64 + 0.5 * (y + 1.0)),
                    ];
                    total += 0.25 * h * h * wx * wy * f(q);
                }
            }
        }
    }
    total
}

/// Which of the three terms an energy test takes.
#[derive(Clone, Copy, Debug)]
enum Term {
    Stretch,
    Shear,
    Bending,
}

const STRETCH: [f64; 2] = [0.9, 1.1];
const SHEAR: f64 = 0.7;
const BENDING: [f64; 2] = [0.5, 0.8];

/// `|E_h − E|` of one term on `n × n` nodes over the unit square.
fn energy_error(term: Term, n: usize, quadrature: Quadrature) -> f64 {
    let grid = box_grid([n, n], [1.0, 1.0]);
    let flat = positions(&grid, |q| [q[0], q[1], 0.0]);
    let x = positions(&grid, body);
    let (zero, none) = ([0.0; 2], 0.0);
    let (c, cs, b) = match term {
        Term::Stretch => (STRETCH, none, zero),
        Term::Shear => (zero, SHEAR, zero),
        Term::Bending => (zero, none, BENDING),
    };
    let exact = integrate(|q| continuum_density(q, c, cs, b));
    let builder = Model::builder(grid).rest_positions(flat);
    let builder = match term {
        Term::Stretch => builder.potential(Stretch { c }),
        Term::Shear => builder.potential(Shear {
            c: [[0.0, cs], [cs, 0.0]],
        }),
        Term::Bending => builder.potential(Bending { c: b }),
    };
    let model = builder.quadrature(quadrature).build().unwrap();
    (model.internal_energy(&x, 0.0).unwrap() - exact).abs()
}

/// Edges along a free edge and second differences short of it make the reference scheme
/// first order; cells (shear) are second order in both. (The reference bending error mixes
/// a first-order term of each sign, one per axis, so it reaches its order only on the finer
/// grids: 0.94 from 129 to 257 nodes a side.)
#[test]
fn second_order_energy_converges_at_second_order() {
    for term in [Term::Stretch, Term::Bending, Term::Shear] {
        for quadrature in [Quadrature::Reference, Quadrature::SecondOrder] {
            let order = match (term, quadrature) {
                (Term::Shear, _) | (_, Quadrature::SecondOrder) => 2.0,
                _ => 1.0,
            };
            let errors: Vec<f64> = [33, 65, 129, 257]
                .iter()
                .map(|&n| energy_error(term, n, quadrature))
                .collect();
            let observed: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
            println!("{term:?}, {quadrature:?}: |E_h - E| = {errors:?}, orders {observed:.3?}");
            let last = observed[observed.len() - 1];
            assert!(
                (last - order).abs() <= 0.1,
                "{term:?}, {quadrature:?}: observed order {last:.3}, expected {order}"
            );
        }
    }
}

/// The force is `−∇E_h` and `H v` the derivative of the force, with the second-order
/// weights, on a box and on a masked grid whose boundary cuts lines at every place.
#[test]
fn second_order_force_and_second_variation_are_exact_derivatives() {
    let masked = Grid::from_box_cells([0.0; 2], [1.0, 0.8], [11, 9])
        .unwrap()
        .with_mask(|q: &[f64; 2]| (q[0] - 0.5).powi(2) + (q[1] - 0.4).powi(2) < 0.2)
        .unwrap();
    for (g, grid) in [box_grid([7, 6], [0.9, 0.7]), masked].iter().enumerate() {
        let seed = 40 + g as u64;
        let mut rng = Rng::new(seed);
        let c = per_axis::<2>(&mut rng);
        let cs = per_pair::<2>(&mut rng);
        check(grid, Stretch { c }, seed);
        check(grid, Bending { c }, seed + 1);
        check(grid, Shear { c: cs }, seed + 2);
    }
}

fn check<P: Potential<f64, 2, 3> + 'static>(grid: &Grid<f64, 2>, potential: P, seed: u64) {
    let mut rng = Rng::new(seed);
    let name = potential.name();
    let (rest, mut x) = rest_and_state::<2, 3>(grid, &mut rng);
    let asm = Assembly::with_quadrature(grid, potential, &rest, Quadrature::SecondOrder).unwrap();
    let mut force = vec![[0.0; 3]; grid.len()];
    let e = asm.force(&x, 0.0, &mut force).unwrap();
    let e_alone = asm.energy(&x, 0.0).unwrap();
    assert!(
        (e - e_alone).abs() <= 1e-13 * e.abs(),
        "{name}: {e} vs {e_alone}"
    );
    let scale = force
        .iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let energy = |x: &[[f64; 3]]| asm.energy(x, 0.0).unwrap();
    assert_force_is_minus_gradient(name, grid, energy, &mut x, &force, scale, |_| true);

    let v: Vec<[f64; 3]> = (0..grid.len())
        .map(|i| {
            if grid.is_inside(i) {
                rng.vector(1.0)
            } else {
                [0.0; 3]
            }
        })
        .collect();
    let mut hv = vec![[0.0; 3]; grid.len()];
    asm.hessian_vec(&x, 0.0, &v, &mut hv).unwrap();
    let eps = 1e-5;
    let shifted = |sign: f64| -> Vec<[f64; 3]> {
        let moved: Vec<[f64; 3]> = x
            .iter()
            .zip(&v)
            .map(|(x, v)| core::array::from_fn(|c| x[c] + sign * eps * v[c]))
            .collect();
        let mut f = vec![[0.0; 3]; grid.len()];
        asm.force(&moved, 0.0, &mut f).unwrap();
        f
    };
    let (plus, minus) = (shifted(1.0), shifted(-1.0));
    let h = asm.hessian(&x, 0.0, Projection::None).unwrap();
    let mut mv = vec![[0.0; 3]; grid.len()];
    h.mul_vec(&v, &mut mv);
    let hv_scale = hv.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in (0..grid.len()).filter(|&i| grid.is_inside(i)) {
        for c in 0..3 {
            let fd = -(plus[i][c] - minus[i][c]) / (2.0 * eps);
            assert!(
                (hv[i][c] - fd).abs() <= 1e-6 * hv_scale,
                "{name}: H v at node {i}, component {c}: {} vs differences {fd}",
                hv[i][c]
            );
            assert!(
                (mv[i][c] - hv[i][c]).abs() <= 1e-12 * hv_scale,
                "{name}: matrix times v at node {i}, component {c}"
            );
        }
    }
}

/// A sheet hanging from its top edge under gravity, stretch only, has the equilibrium
/// `r(q) = (q₀, −Y(q₁), 0)` with `Y(y) = y + ρ g (L y − y²/2) / (2c)`: every column hangs
/// alike, and the free side and bottom edges carry no traction (natural boundary
/// conditions). With the second-order weights the discrete equilibrium is this one exactly
/// (each edge's tension is the lumped weight below it, the midpoint rule of a linear
/// function); the reference weights give the side columns twice the stiffness per mass of
/// the others, and they sag less.
#[test]
fn hanging_sheet_meets_its_natural_boundary_conditions() {
    let (width, length, rho, g, c) = (0.5, 1.0, 1.0, 9.81, 50.0);
    let grid = box_grid([9, 17], [width, length]);
    let top: Vec<usize> = (0..grid.len()).filter(|&i| grid.q(i)[1] == 0.0).collect();
    let analytic = |q: [f64; 2]| {
        let y = q[1];
        [
            q[0],
            -(y + rho * g * (length * y - 0.5 * y * y) / (2.0 * c)),
            0.0,
        ]
    };
    let sag = rho * g * length * length / (4.0 * c);
    let exact = positions(&grid, analytic);
    for quadrature in [Quadrature::SecondOrder, Quadrature::Reference] {
        let model = Model::builder(grid.clone())
            .rest_shape(|q: &[f64; 2]| [q[0], -q[1], 0.0])
            .potential(Stretch { c: [c, c] })
            .mass_density(rho)
            .gravity([0.0, -g, 0.0])
            .pin_nodes(top.iter().copied())
            .quadrature(quadrature)
            .build()
            .unwrap();
        // From a uniformly stretched guess: the transverse stiffness of stretched edges
        // makes every Newton system definite.
        let mut x = positions(&grid, |q| [q[0], -q[1] * (1.0 + sag), 0.0]);
        for &i in &top {
            x[i] = exact[i];
        }
        let options = NewtonOptions {
            relative: 1e-12,
            ..NewtonOptions::default()
        };
        model.equilibrium(&mut x, 0.0, &options).unwrap();
        let worst = x
            .iter()
            .zip(&exact)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(a, b)| (a - b).abs()))
            .fold(0.0f64, f64::max);
        println!("{quadrature:?}: max |x - analytic| = {worst:.3e} (sag {sag:.3e})");
        match quadrature {
            Quadrature::SecondOrder => assert!(
                worst <= 1e-9 * sag,
                "second order: {worst:.3e} from the analytic equilibrium"
            ),
            _ => assert!(
                worst >= 1e-2 * sag,
                "reference: {worst:.3e}; its side columns should sag less"
            ),
        }
    }
}

/// The weights are the same for either scalar up to rounding: f32 integrates constants as f64 does.
#[test]
fn second_order_weights_in_f32() {
    let grid = Grid::<f32, 2>::from_box_nodes([0.0; 2], [1.0, 0.5], [5, 4]).unwrap();
    let flat: Vec<[f32; 3]> = (0..grid.len())
        .map(|i| {
            let q = grid.q(i);
            [q[0], q[1], 0.0]
        })
        .collect();
    let stretched: Vec<[f32; 3]> = flat.iter().map(|p| [1.5 * p[0], p[1], 0.0]).collect();
    let asm = Assembly::with_quadrature(
        &grid,
        Stretch { c: [1.0f32, 1.0] },
        &flat,
        Quadrature::SecondOrder,
    )
    .unwrap();
    let e = asm.energy(&stretched, 0.0).unwrap();
    let exact = 0.25f32 * 0.5;
    assert!(
        (e - exact).abs() <= 8.0 * f32::EPSILON * exact,
        "{e} vs {exact}"
    );
}

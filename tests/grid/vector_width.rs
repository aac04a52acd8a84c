//! Every vector width the CPU runs gives bitwise the portable kernels' results: the force, the
//! energy and `H v` of the built-ins together (fused) and of custom densities, on every grid
//! shape, in f64; and the built-ins in f32. The kernels never fuse a multiply and an add nor
//! reorder a sum, so wider vectors compute the same operations on the same values.

use crate::common::*;
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Assembly, Grid, Model, ModelBuilder, Potential, Real, VectorWidth};

const WIDTHS: [VectorWidth; 3] = [
    VectorWidth::Portable,
    VectorWidth::Avx2,
    VectorWidth::Avx512,
];

/// The force, energy and `H v` at `x` along `v` of a model or an assembly, as bits.
fn bits<T: Real>(
    x: &[[T; 3]],
    v: &[[T; 3]],
    force: impl Fn(&[[T; 3]], &mut [[T; 3]]) -> T,
    hessian_vec: impl Fn(&[[T; 3]], &[[T; 3]], &mut [[T; 3]]),
) -> Vec<u64> {
    let n = x.len();
    let mut f = vec![[T::ZERO; 3]; n];
    let e = force(x, &mut f);
    let mut hv = vec![[T::ZERO; 3]; n];
    hessian_vec(x, v, &mut hv);
    f.iter()
        .chain(&hv)
        .flatten()
        .chain(std::iter::once(&e))
        .map(|c| c.to_f64().to_bits())
        .collect()
}

/// A model of several potentials (one fused pass) at every width against the portable one.
fn check_model<T: Real, const M: usize>(
    label: &str,
    x: &[[T; 3]],
    v: &[[T; 3]],
    build: impl Fn() -> ModelBuilder<T, M, 3>,
) {
    let at = |width: VectorWidth| {
        let model = build().vector_width(width).build().unwrap();
        let got = model.potentials()[0].vector_width();
        assert_eq!(got, width.supported(), "{label}: {width:?}");
        let force = |x: &[[T; 3]], f: &mut [[T; 3]]| model.internal_force(x, T::ZERO, f).unwrap();
        let hv = |x: &[[T; 3]], v: &[[T; 3]], o: &mut [[T; 3]]| {
            model.hessian_vec(x, T::ZERO, v, o).unwrap()
        };
        (got, bits(x, v, force, hv))
    };
    compare(label, at);
}

/// One potential's assembly at every width against the portable one.
fn check_assembly<const M: usize, P: Potential<f64, M, 3> + Clone + 'static>(
    label: &str,
    grid: &Grid<f64, M>,
    potential: P,
    x: &[[f64; 3]],
    v: &[[f64; 3]],
) {
    let rest: Vec<[f64; 3]> = (0..grid.len()).map(|i| rest(&grid.q(i))).collect();
    let at = |width: VectorWidth| {
        let mut asm = Assembly::new(grid, potential.clone(), &rest).unwrap();
        let got = asm.set_vector_width(width);
        assert_eq!(got, asm.vector_width());
        let force = |x: &[[f64; 3]], f: &mut [[f64; 3]]| asm.force(x, 0.0, f).unwrap();
        let hv = |x: &[[f64; 3]], v: &[[f64; 3]], o: &mut [[f64; 3]]| {
            asm.hessian_vec(x, 0.0, v, o).unwrap()
        };
        (got, bits(x, v, force, hv))
    };
    compare(&format!("{} on {label}", potential.name()), at);
}

fn compare(label: &str, at: impl Fn(VectorWidth) -> (VectorWidth, Vec<u64>)) {
    let (portable, want) = at(VectorWidth::Portable);
    assert_eq!(portable, VectorWidth::Portable);
    for width in WIDTHS {
        let (got, bits) = at(width);
        assert!(got <= width, "{label}: asked {width:?}, got {got:?}");
        assert!(bits == want, "{label}: {got:?} differs from portable");
        println!("{label}: {got:?} (asked {width:?}) == portable, bit for bit");
    }
}

fn state<T: Real, const M: usize>(grid: &Grid<T, M>, seed: u64) -> (Vec<[T; 3]>, Vec<[T; 3]>) {
    let mut rng = Rng::new(seed);
    let x = (0..grid.len())
        .map(|i| {
            let q = grid.q(i).map(|c| c.to_f64());
            let p: [f64; 3] = core::array::from_fn(|c| {
                q.get(c).copied().unwrap_or(0.0) * 1.05 + 0.02 * rng.range(-1.0, 1.0)
            });
            p.map(T::from_f64)
        })
        .collect();
    let v = (0..grid.len())
        .map(|_| core::array::from_fn(|_| T::from_f64(rng.range(-1.0, 1.0))))
        .collect();
    (x, v)
}

fn rest<T: Real, const M: usize>(q: &[T; M]) -> [T; 3] {
    core::array::from_fn(|c| q.get(c).copied().unwrap_or(T::ZERO))
}

/// Stretch, shear and bending of the cloth examples on `grid`.
fn builtins<T: Real>(grid: &Grid<T, 2>) -> ModelBuilder<T, 2, 3> {
    let t = T::from_f64;
    Model::builder(grid.clone())
        .rest_shape(rest)
        .potential(Stretch::new([t(300.0), t(200.0)]))
        .potential(Shear::new([[T::ZERO, t(20.0)], [t(20.0), T::ZERO]]))
        .potential(Bending::new([t(2e-3), t(3e-3)]))
}

#[test]
fn every_vector_width_gives_the_portable_bits() {
    println!("this CPU runs up to {:?}", VectorWidth::detect());
    for (g, (label, grid)) in grids::<2>().into_iter().enumerate() {
        let (x, v) = state(&grid, 70 + g as u64);
        let mut rng = Rng::new(80 + g as u64);
        check_assembly(label, &grid, Stretch::new([300.0, 200.0]), &x, &v);
        check_assembly(label, &grid, Shear::new([[0.0, 20.0], [20.0, 0.0]]), &x, &v);
        check_assembly(label, &grid, Bending::new([2e-3, 3e-3]), &x, &v);
        check_assembly(label, &grid, membrane::<2>(&mut rng), &x, &v);
        check_assembly(label, &grid, laplacian_bending::<2>(&mut rng), &x, &v);
        check_assembly(label, &grid, graded::<2>(&mut rng), &x, &v);
    }
    let grid = grids::<2>().remove(0).1;
    let (x, v) = state(&grid, 75);
    check_model("the built-ins fused", &x, &v, || builtins(&grid));
    let grid = Grid::<f32, 2>::from_box_nodes([0.0; 2], [1.0, 0.7], [23, 19]).unwrap();
    let (x, v) = state(&grid, 90);
    check_model("the f32 built-ins fused", &x, &v, || builtins(&grid));
}

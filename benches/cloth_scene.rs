//! The cloth of the outside baseline `cloth_ref` (see `BENCHMARKS.md`, "Against an outside
//! baseline"): stretch + shear + bending on the reference scheme on an `N × N` grid over the
//! unit square, a cylinder patch as the rest shape and a smooth deformation of it as the
//! state. Shared by the benchmarks that time it.

use std::f64::consts::PI;

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model, ModelBuilder, Real};

/// The rest shape's cylinder radius and the coefficients of the baseline.
const RADIUS: f64 = 0.5;
const STRETCH: f64 = 100.0;
const SHEAR: f64 = 10.0;
const BENDING: f64 = 0.01;

fn rest(q: [f64; 2]) -> [f64; 3] {
    [
        RADIUS * (q[0] / RADIUS).sin(),
        q[1],
        RADIUS * (1.0 - (q[0] / RADIUS).cos()),
    ]
}

fn deformed(q: [f64; 2]) -> [f64; 3] {
    let s = rest(q);
    [
        s[0] + 0.05 * ((3.0 * PI * q[0]).sin() * (2.0 * PI * q[1]).cos()),
        s[1] + 0.05 * (2.0 * PI * q[0] * q[1]).sin(),
        s[2] + 0.05 * ((PI * q[0]).cos() * (3.0 * PI * q[1]).sin()),
    ]
}

/// The model on `n × n` nodes and the state to evaluate it at, both computed in f64 and
/// rounded to `T`.
pub fn cloth<T: Real>(n: usize) -> frechet::Result<(Model<T, 2, 3>, Vec<[T; 3]>)> {
    cloth_with(n, |builder| builder)
}

/// [`cloth`] without the builder's precision check, for measuring what f32 loses on grids it
/// refuses.
#[allow(dead_code)]
pub fn cloth_unchecked<T: Real>(n: usize) -> frechet::Result<(Model<T, 2, 3>, Vec<[T; 3]>)> {
    cloth_with(n, ModelBuilder::skip_precision_check)
}

fn cloth_with<T: Real>(
    n: usize,
    options: impl FnOnce(ModelBuilder<T, 2, 3>) -> ModelBuilder<T, 2, 3>,
) -> frechet::Result<(Model<T, 2, 3>, Vec<[T; 3]>)> {
    let grid = Grid::<T, 2>::from_box_nodes([T::ZERO; 2], [T::ONE; 2], [n, n])?;
    let at = |i: usize, f: fn([f64; 2]) -> [f64; 3]| {
        let q = grid.q(i).map(|c| c.to_f64());
        f(q).map(T::from_f64)
    };
    let x: Vec<[T; 3]> = (0..grid.len()).map(|i| at(i, deformed)).collect();
    let rest: Vec<[T; 3]> = (0..grid.len()).map(|i| at(i, rest)).collect();
    let t = T::from_f64;
    let builder = Model::builder(grid)
        .rest_positions(rest)
        .potential(Stretch::new([t(STRETCH); 2]))
        // The baseline's shear is over the ordered pairs (1, 2) and (2, 1).
        .potential(Shear::new([[T::ZERO, t(SHEAR)], [t(SHEAR), T::ZERO]]))
        .potential(Bending::new([t(BENDING); 2]));
    let model = options(builder).build()?;
    Ok((model, x))
}

/// The median seconds of `reps` force evaluations of `model` at `x` (with the energy,
/// `Model::internal_force`), after one to warm up, on the calling thread's pool.
pub fn median_force_time<T: Real>(
    model: &Model<T, 2, 3>,
    x: &[[T; 3]],
    reps: usize,
) -> frechet::Result<f64> {
    median_time(x.len(), reps, |force| {
        model.internal_force(std::hint::black_box(x), T::ZERO, force)?;
        Ok(())
    })
}

/// [`median_force_time`] of the force alone (`Model::internal_force_only`, no energy).
#[allow(dead_code)]
pub fn median_force_only_time<T: Real>(
    model: &Model<T, 2, 3>,
    x: &[[T; 3]],
    reps: usize,
) -> frechet::Result<f64> {
    median_time(x.len(), reps, |force| {
        model.internal_force_only(std::hint::black_box(x), T::ZERO, force)
    })
}

/// The median seconds of `reps` calls of `evaluate` on a force buffer of `nodes`, after one
/// to warm up.
fn median_time<T: Real>(
    nodes: usize,
    reps: usize,
    mut evaluate: impl FnMut(&mut [[T; 3]]) -> frechet::Result<()>,
) -> frechet::Result<f64> {
    let mut force = vec![[T::ZERO; 3]; nodes];
    evaluate(&mut force)?;
    let mut times = Vec::with_capacity(reps);
    for _ in 0..reps {
        let start = std::time::Instant::now();
        evaluate(std::hint::black_box(&mut force))?;
        times.push(start.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    Ok(times[reps / 2])
}

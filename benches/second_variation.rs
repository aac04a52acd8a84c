//! The second variation on the grid against a force evaluation of the same model in the same
//! run: stretch + shear + bending on an `N × N` sheet (`M = 2`, `N = 3`), one `H·v`
//! (matrix-free), one assembled Hessian (exact, and projected site by site; the projected one
//! also rewritten into the matrix of the previous call, `hessian_into`), and one
//! `internal_force`, for `N ∈ {64, 256}`, f64 and f32, in pools of one and two threads.
//!
//! Run with `cargo bench --bench second_variation`. Each case is `<N>_<what>`; the ratio of a
//! case's time to the `<N>_force` case of the same precision and pool is the figure the
//! targets are stated in (`H·v ≤ 1.5×`, assembly with projection `≤ 5×`). Sizes of 1024 are
//! left out: an assembled Hessian of a million nodes takes seconds and gigabytes.

use divan::{black_box, Bencher};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model, Projection, Real};

fn main() {
    divan::main();
}

struct Sheet<T: Real> {
    model: Model<T, 2, 3>,
    x: Vec<[T; 3]>,
    v: Vec<[T; 3]>,
}

impl<T: Real> Sheet<T> {
    fn new(n: usize) -> Self {
        let t = T::from_f64;
        let grid = Grid::<T, 2>::from_box_nodes([T::ZERO; 2], [T::ONE; 2], [n, n]).unwrap();
        let model = Model::builder(grid)
            .rest_shape(move |q: &[T; 2]| {
                let z = 0.05 * (6.0 * q[0].to_f64()).sin() * (4.0 * q[1].to_f64()).cos();
                [q[0], q[1], t(z)]
            })
            .potential(Stretch::new([t(300.0), t(200.0)]))
            .potential(Shear::new([[t(20.0); 2]; 2]))
            .potential(Bending::new([t(2e-5), t(3e-5)]))
            // Speed only (see `benches/precision.rs` for what f32 loses on fine grids).
            .skip_precision_check()
            .build()
            .unwrap();
        let h = 0.2 / n as f64;
        let x: Vec<[T; 3]> = model
            .rest_shape()
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let w = (i as f64 * 0.618).fract() - 0.5;
                [p[0] + t(h * w), p[1] - t(h * w), p[2] + t(0.5 * h * w)]
            })
            .collect();
        let v = (0..x.len())
            .map(|i| {
                let w = (i as f64 * 0.377).fract() - 0.5;
                [t(w), t(-w), t(0.5 * w)]
            })
            .collect();
        Self { model, x, v }
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn force<T: Real>(b: Bencher, n: usize, threads: usize) {
    let s = Sheet::<T>::new(n);
    let mut out = vec![[T::ZERO; 3]; s.x.len()];
    let p = pool(threads);
    b.bench_local(|| {
        p.install(|| {
            s.model
                .internal_force(black_box(&s.x), T::ZERO, &mut out)
                .unwrap()
        })
    });
}

fn hessian_vec<T: Real>(b: Bencher, n: usize, threads: usize) {
    let s = Sheet::<T>::new(n);
    let mut out = vec![[T::ZERO; 3]; s.x.len()];
    let p = pool(threads);
    b.bench_local(|| {
        p.install(|| {
            s.model
                .hessian_vec(black_box(&s.x), T::ZERO, &s.v, &mut out)
                .unwrap()
        })
    });
}

fn hessian<T: Real>(b: Bencher, n: usize, threads: usize, projection: Projection) {
    let s = Sheet::<T>::new(n);
    let p = pool(threads);
    b.bench_local(|| {
        p.install(|| {
            s.model
                .hessian(black_box(&s.x), T::ZERO, projection)
                .unwrap()
        })
    });
}

/// The projected Hessian rewritten into one matrix, as a Newton loop would: no allocation
/// of the values (and none of their pages faulted in) per call.
fn hessian_into<T: Real>(b: Bencher, n: usize, threads: usize, projection: Projection) {
    let s = Sheet::<T>::new(n);
    let p = pool(threads);
    let mut h = s.model.hessian(&s.x, T::ZERO, projection).unwrap();
    b.bench_local(|| {
        p.install(|| {
            s.model
                .hessian_into(black_box(&s.x), T::ZERO, projection, &mut h)
                .unwrap()
        })
    });
}

macro_rules! cases {
    ($modname:ident, $t:ty, $threads:expr) => {
        mod $modname {
            use super::*;

            #[divan::bench(args = [64, 256])]
            fn a_force(b: Bencher, n: usize) {
                force::<$t>(b, n, $threads);
            }

            #[divan::bench(args = [64, 256])]
            fn b_hessian_vec(b: Bencher, n: usize) {
                hessian_vec::<$t>(b, n, $threads);
            }

            #[divan::bench(args = [64, 256], sample_count = 10)]
            fn c_hessian(b: Bencher, n: usize) {
                hessian::<$t>(b, n, $threads, Projection::None);
            }

            #[divan::bench(args = [64, 256], sample_count = 10)]
            fn d_hessian_projected(b: Bencher, n: usize) {
                hessian::<$t>(b, n, $threads, Projection::PerSite);
            }

            #[divan::bench(args = [64, 256], sample_count = 10)]
            fn e_hessian_projected_into(b: Bencher, n: usize) {
                hessian_into::<$t>(b, n, $threads, Projection::PerSite);
            }
        }
    };
}

cases!(f64_one_thread, f64, 1);
cases!(f64_two_threads, f64, 2);
cases!(f32_one_thread, f32, 1);
cases!(f32_two_threads, f32, 2);

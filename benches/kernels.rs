//! Generated flux kernels of the built-in potentials against hand-written ones.
//!
//! Both sides run the same loop over the same batch of jets: for each jet, zero its flux, then
//! for each term and each assignment of the term's outer sum indices (precomputed once, as a
//! discretisation would) call the kernel, accumulating into the jet's `Flux`. The generated
//! side calls `Potential::term_flux`; the hand-written side calls the straight-line functions
//! in `tests/kernels/common/handwritten.rs`, which the tests check against the generated ones.
//!
//! Run with `cargo bench --bench kernels`; `generated / handwritten` is the cost of going
//! through the code generator.

#[path = "../tests/kernels/common/handwritten.rs"]
mod handwritten;

use divan::{black_box, Bencher};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Flux, Jet, Potential, Real};

fn main() {
    // Many short samples: the medians and minima then hold up on a machine that is busy.
    divan::Divan::from_args().sample_count(1000).main();
}

/// Jets per batch: enough to leave the loop overhead of the harness out of the numbers, few
/// enough to stay in cache (4096 jets of (2, 4) in f64 are 0.5 MiB with their rest shapes).
const BATCH: usize = 4096;

/// A small deterministic generator (SplitMix64), so both sides see the same jets.
struct Rng(u64);

impl Rng {
    fn signed(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }
}

fn random_jet<T: Real, const M: usize, const N: usize>(rng: &mut Rng) -> Jet<T, M, N> {
    let mut next = || T::from_f64(rng.signed());
    let mut jet = Jet::zero();
    jet.t = next();
    jet.q = core::array::from_fn(|_| next());
    jet.r = core::array::from_fn(|_| next());
    jet.d1 = core::array::from_fn(|_| core::array::from_fn(|_| next()));
    jet.d2 = core::array::from_fn(|_| core::array::from_fn(|_| core::array::from_fn(|_| next())));
    jet
}

/// Body and rest-shape jets, different from each other so no term is at its minimum.
fn batch<T: Real, const M: usize, const N: usize>() -> Vec<(Jet<T, M, N>, Jet<T, M, N>)> {
    let mut rng = Rng(0x5eed);
    (0..BATCH)
        .map(|_| (random_jet(&mut rng), random_jet(&mut rng)))
        .collect()
}

/// Every `(term, assignment)` of a potential, in the order `Potential::flux` visits them.
fn assignments<T: Real, P: Potential<T, M, N>, const M: usize, const N: usize>(
    p: &P,
) -> Vec<(usize, Vec<usize>)> {
    p.terms()
        .iter()
        .enumerate()
        .flat_map(|(term, info)| info.assignments(M).into_iter().map(move |a| (term, a)))
        .collect()
}

fn bench_generated<T: Real, P: Potential<T, M, N>, const M: usize, const N: usize>(
    bencher: Bencher,
    p: P,
) {
    let jets = batch::<T, M, N>();
    let plan = assignments(&p);
    let mut out = vec![Flux::<T, M, N>::zero(); BATCH];
    bencher.bench_local(|| {
        let p = black_box(&p);
        let mut total = T::ZERO;
        for ((jet, rest), flux) in jets.iter().zip(out.iter_mut()) {
            *flux = Flux::zero();
            for (term, index) in &plan {
                total += p.term_flux(*term, index, jet, rest, flux);
            }
        }
        black_box(&mut out);
        total
    });
}

fn bench_handwritten<T: Real, const M: usize, const N: usize>(
    bencher: Bencher,
    plan: Vec<Vec<usize>>,
    kernel: impl Fn(&[usize], &Jet<T, M, N>, &Jet<T, M, N>, &mut Flux<T, M, N>) -> T,
) {
    let jets = batch::<T, M, N>();
    let mut out = vec![Flux::<T, M, N>::zero(); BATCH];
    bencher.bench_local(|| {
        let kernel = black_box(&kernel);
        let mut total = T::ZERO;
        for ((jet, rest), flux) in jets.iter().zip(out.iter_mut()) {
            *flux = Flux::zero();
            for index in &plan {
                total += kernel(index, jet, rest, flux);
            }
        }
        black_box(&mut out);
        total
    });
}

fn per_axis_plan(m: usize) -> Vec<Vec<usize>> {
    (0..m).map(|j| vec![j]).collect()
}

/// Unordered pairs `j < k`: shear is symmetric in its two axes, so both sides evaluate each pair
/// once (the generated kernel by the code generator's own choice, see `Shear::TERMS`).
fn pair_plan(m: usize) -> Vec<Vec<usize>> {
    let mut plan = Vec::new();
    for j in 0..m {
        for k in j + 1..m {
            plan.push(vec![j, k]);
        }
    }
    plan
}

/// Coefficients that differ per axis and per pair (symmetric for shear).
fn per_axis<T: Real, const M: usize>() -> [T; M] {
    core::array::from_fn(|j| T::from_f64(1.0 + 0.5 * j as f64))
}

fn per_pair<T: Real, const M: usize>() -> [[T; M]; M] {
    core::array::from_fn(|j| core::array::from_fn(|k| T::from_f64(1.0 + 0.25 * (j + k) as f64)))
}

macro_rules! kernels {
    ($module:ident, $t:ty, $m:literal, $n:literal) => {
        mod $module {
            use super::*;

            mod bending {
                use super::*;

                #[divan::bench]
                fn generated(b: Bencher) {
                    bench_generated::<$t, _, $m, $n>(b, Bending::new(per_axis::<$t, $m>()));
                }

                #[divan::bench]
                fn handwritten(b: Bencher) {
                    let c = per_axis::<$t, $m>();
                    bench_handwritten::<$t, $m, $n>(b, per_axis_plan($m), move |i, j, r, f| {
                        handwritten::bending_term(&c, i, j, r, f)
                    });
                }
            }

            mod stretch {
                use super::*;

                #[divan::bench]
                fn generated(b: Bencher) {
                    bench_generated::<$t, _, $m, $n>(b, Stretch::new(per_axis::<$t, $m>()));
                }

                #[divan::bench]
                fn handwritten(b: Bencher) {
                    let c = per_axis::<$t, $m>();
                    bench_handwritten::<$t, $m, $n>(b, per_axis_plan($m), move |i, j, r, f| {
                        handwritten::stretch_term(&c, i, j, r, f)
                    });
                }
            }

            mod shear {
                use super::*;

                #[divan::bench]
                fn generated(b: Bencher) {
                    bench_generated::<$t, _, $m, $n>(b, Shear::new(per_pair::<$t, $m>()));
                }

                #[divan::bench]
                fn handwritten(b: Bencher) {
                    let c = per_pair::<$t, $m>();
                    bench_handwritten::<$t, $m, $n>(b, pair_plan($m), move |i, j, r, f| {
                        handwritten::shear_pair(&c, i, j, r, f)
                    });
                }
            }
        }
    };
}

kernels!(m2_n3_f64, f64, 2, 3);
kernels!(m2_n4_f64, f64, 2, 4);
kernels!(m2_n3_f32, f32, 2, 3);
kernels!(m2_n4_f32, f32, 2, 4);

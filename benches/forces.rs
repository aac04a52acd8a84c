//! Grid forces: one evaluation of `−∇E_h` (and `E_h`) of stretch + shear + bending on an
//! `N × N` grid (`M = 2`, `N = 3` in space), the runtime with the generated kernels against a
//! hand-written kernel of exactly the same reference scheme (`handwritten_grid.rs`).
//!
//! Run with `cargo bench --bench forces`. Benchmarks `one_thread` and `two_threads` run in a
//! rayon pool of that many threads, for f64 and f32, each case `<N>_<side>` for
//! `N ∈ {64, 256, 1024}`, the generated and the hand-written side of one size one after the
//! other; the throughput column counts grid nodes. Before any timing, and again in every benchmark's set-up, both sides
//! evaluate the same random state and must agree (to 1e-12 relative in f64): the ratio of two
//! timings means nothing unless they compute the same force.

mod handwritten_grid;

use divan::counter::ItemsCount;
use divan::{black_box, Bencher};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model, Quadrature, Real};
use handwritten_grid::{Coefficients, HandGrid};

fn main() {
    // A non-square grid with unequal spacings and per-axis coefficients, so that a swapped
    // axis anywhere shows.
    Body::<f64>::new([37, 53], [1.0, 0.8]).check();
    Body::<f32>::new([37, 53], [1.0, 0.8]).check();
    let outer = rayon::ThreadPoolBuilder::new()
        .num_threads(OUTER)
        .build()
        .unwrap();
    outer.install(divan::main);
}

/// Threads of the pool the benchmarks themselves run in.
const OUTER: usize = 2;

/// The coefficients of the cloth example: stretch, shear (both ordered pairs) and bending.
fn coefficients<T: Real>() -> Coefficients<T> {
    let t = T::from_f64;
    Coefficients {
        stretch: [t(300.0), t(200.0)],
        shear: [t(20.0); 2],
        bending: [t(2e-5), t(3e-5)],
    }
}

/// A small deterministic generator (SplitMix64).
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

/// One body, discretised twice: by the runtime and by hand; and a state to evaluate.
struct Body<T: Real> {
    model: Model<T, 2, 3>,
    hand: HandGrid<T>,
    x: Vec<[T; 3]>,
}

impl<T: Real> Body<T> {
    /// `counts` nodes over the box `[0, size_0] × [0, size_1]`, with a curved rest shape (so
    /// that every rest quantity is non-trivial) and a state displaced from it at random by a
    /// fifth of a cell.
    fn new(counts: [usize; 2], size: [f64; 2]) -> Self {
        let t = T::from_f64;
        let lo = [T::ZERO; 2];
        let hi = [t(size[0]), t(size[1])];
        let grid = Grid::<T, 2>::from_box_nodes(lo, hi, counts).unwrap();
        let h = grid.spacing();
        let rest: Vec<[T; 3]> = (0..grid.len())
            .map(|i| {
                let q = grid.q(i).map(|c| c.to_f64());
                let z = 0.05 * (6.0 * q[0]).sin() * (4.0 * q[1]).cos();
                [t(q[0]), t(q[1]), t(z)]
            })
            .collect();
        let mut rng = Rng(0x5eed ^ counts[0] as u64);
        let amplitude = 0.2 * h[0].to_f64().min(h[1].to_f64());
        let x = rest
            .iter()
            .map(|p| p.map(|c| c + t(amplitude * rng.signed())))
            .collect();
        let c = coefficients::<T>();
        let model = Self::model(grid.clone(), &rest, Part::All, Quadrature::Reference);
        let hand = HandGrid::new(counts, h, c, &rest);
        Self { model, hand, x }
    }

    /// The runtime's model of `part` of the potentials.
    fn model(
        grid: Grid<T, 2>,
        rest: &[[T; 3]],
        part: Part,
        quadrature: Quadrature,
    ) -> Model<T, 2, 3> {
        let c = coefficients::<T>();
        // Speed only: f32 on the finest grids fails the builder's precision check (see
        // `benches/precision.rs` for what it loses there).
        let mut builder = Model::builder(grid)
            .rest_positions(rest.to_vec())
            .quadrature(quadrature)
            .skip_precision_check();
        if matches!(part, Part::All | Part::Stretch) {
            builder = builder.potential(Stretch::new(c.stretch));
        }
        if matches!(part, Part::All | Part::Shear) {
            builder = builder.potential(Shear::new([[T::ZERO, c.shear[0]], [c.shear[1], T::ZERO]]));
        }
        if matches!(part, Part::All | Part::Bending) {
            builder = builder.potential(Bending::new(c.bending));
        }
        builder.build().unwrap()
    }

    fn generated(&self, force: &mut [[T; 3]]) -> T {
        self.model.internal_force(&self.x, T::ZERO, force).unwrap()
    }

    fn handwritten(&self, force: &mut [[T; 3]]) -> T {
        self.hand.force(&self.x, force)
    }

    /// Panics unless both sides give the same energy and force (relative to the largest).
    fn check(&self) {
        let n = self.x.len();
        let (mut fg, mut fh) = (vec![[T::ZERO; 3]; n], vec![[T::ZERO; 3]; n]);
        let (eg, eh) = (
            self.generated(&mut fg).to_f64(),
            self.handwritten(&mut fh).to_f64(),
        );
        let scale = fg
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.to_f64().abs()));
        let diff = fg
            .iter()
            .flatten()
            .zip(fh.iter().flatten())
            .fold(0.0f64, |m, (a, b)| m.max((a.to_f64() - b.to_f64()).abs()));
        // In f32, differencing positions of size 1 over a cell of 1e-3 loses ten bits: the two
        // sides' different orders of operations then differ by ~1e-4.
        let tol = if T::EPSILON.to_f64() < 1e-10 {
            1e-12
        } else {
            1e-3
        };
        let force_err = diff / scale;
        let energy_err = (eg - eh).abs() / eg.abs();
        assert!(
            scale > 0.0 && force_err <= tol && energy_err <= tol,
            "generated and hand-written disagree on {n} nodes: force {force_err:.2e}, energy \
             {energy_err:.2e} relative (tolerance {tol:.0e})"
        );
    }
}

/// Which of the three potentials a model holds.
#[derive(Clone, Copy, Debug)]
enum Part {
    All,
    Stretch,
    Shear,
    Bending,
}

#[derive(Clone, Copy)]
enum Side {
    Generated,
    Handwritten,
}

/// Runs in the benchmarks' own pool when it has `threads` threads (no cost to enter it);
/// otherwise enters a pool of `threads` for every evaluation, which costs what
/// `install_overhead` measures.
fn bench<T: Real>(bencher: Bencher, n: usize, threads: usize, side: Side) {
    let body = Body::<T>::new([n, n], [1.0, 1.0]);
    body.check();
    let mut force = vec![[T::ZERO; 3]; n * n];
    let bencher = bencher.counter(ItemsCount::new(n * n));
    let mut eval = || match side {
        Side::Generated => body.generated(&mut force),
        Side::Handwritten => body.handwritten(&mut force),
    };
    if rayon::current_num_threads() == threads {
        bencher.bench_local(|| black_box(eval()));
    } else {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        bencher.bench_local(|| pool.install(|| black_box(eval())));
    }
}

/// What entering a pool of one thread from the benchmarks' pool costs by itself: every
/// one-thread evaluation pays it once.
#[divan::bench]
fn install_overhead(bencher: Bencher) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    bencher.bench_local(|| pool.install(|| black_box(0)));
}

/// One side of one comparison: grid side `n`, generated or hand-written. The cases list both
/// sides of each size next to each other, so that they run seconds apart and a virtual
/// machine's drifting speed touches both alike.
#[derive(Clone, Copy)]
struct Case {
    n: usize,
    side: Side,
}

impl std::fmt::Display for Case {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let side = match self.side {
            Side::Generated => "generated",
            Side::Handwritten => "handwritten",
        };
        // Zero-padded, so that divan's order (by name) is by size, then side.
        write!(f, "{:04}_{side}", self.n)
    }
}

const CASES: &[Case] = &[
    Case {
        n: 64,
        side: Side::Generated,
    },
    Case {
        n: 64,
        side: Side::Handwritten,
    },
    Case {
        n: 256,
        side: Side::Generated,
    },
    Case {
        n: 256,
        side: Side::Handwritten,
    },
    Case {
        n: 1024,
        side: Side::Generated,
    },
    Case {
        n: 1024,
        side: Side::Handwritten,
    },
];

// Few samples: an N = 1024 evaluation takes milliseconds, and the whole benchmark should take
// a minute or so.
#[divan::bench(types = [f64, f32], args = CASES, sample_count = 30, max_time = 2)]
fn one_thread<T: Real>(bencher: Bencher, case: Case) {
    bench::<T>(bencher, case.n, 1, case.side);
}

#[divan::bench(types = [f64, f32], args = CASES, sample_count = 30, max_time = 2)]
fn two_threads<T: Real>(bencher: Bencher, case: Case) {
    bench::<T>(bencher, case.n, 2, case.side);
}

/// Where the runtime's time goes: each potential alone (f64, N = 256, one thread), to set
/// against the whole at the same size.
#[divan::bench(args = [Part::Stretch, Part::Shear, Part::Bending], sample_count = 30, max_time = 2)]
fn generated_part(bencher: Bencher, part: Part) {
    one_thread_model(bencher, 256, part, Quadrature::Reference);
}

/// The force of `part` of the potentials with `quadrature` on the `n × n` body, one thread.
fn one_thread_model(bencher: Bencher, n: usize, part: Part, quadrature: Quadrature) {
    let body = Body::<f64>::new([n, n], [1.0, 1.0]);
    let (grid, rest) = (body.model.grid().clone(), body.model.rest_shape());
    let model = Body::<f64>::model(grid, rest, part, quadrature);
    let mut force = vec![[0.0; 3]; n * n];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    bencher.counter(ItemsCount::new(n * n)).bench_local(|| {
        pool.install(|| black_box(model.internal_force(&body.x, 0.0, &mut force).unwrap()))
    });
}

/// What the second-order boundary weights cost a force evaluation (f64, one thread): the
/// same model with either quadrature, side by side at each size.
#[divan::bench(args = [
    (64, Quadrature::Reference), (64, Quadrature::SecondOrder),
    (256, Quadrature::Reference), (256, Quadrature::SecondOrder),
    (1024, Quadrature::Reference), (1024, Quadrature::SecondOrder),
], sample_count = 30, max_time = 2)]
fn quadrature(bencher: Bencher, (n, quadrature): (usize, Quadrature)) {
    one_thread_model(bencher, n, Part::All, quadrature);
}

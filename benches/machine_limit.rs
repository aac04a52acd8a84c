//! The machine's physical limit for one force evaluation of the baseline cloth, and the
//! runtime's time as a multiple of it.
//!
//! In this process: memory bandwidth (a STREAM triad over arrays far larger than the caches),
//! floating-point throughput (independent multiply–adds: the portable code a default build
//! makes, and AVX2 + FMA or AVX-512 where the CPU has them), each on one and two threads; the
//! operations of one force evaluation of stretch + shear + bending (`cloth_scene.rs`),
//! counted by running it on a scalar that counts what it does; and the bytes it must move at
//! least (positions read, force written with its write-allocate, rest data read). The force
//! is timed (f64, N = 64, 256, 1024, one and two threads) in the same rounds as the machine's
//! measures, all in turn, and printed against `max(bytes / bandwidth, flops / throughput)`,
//! with the widest multiply-adds and with the portable ones.
//!
//! ```text
//! cargo bench --bench machine_limit
//! ```

mod cloth_scene;

use std::cell::Cell;
use std::fmt;
use std::iter::Sum;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};
use std::time::Instant;

use frechet::Real;
use rayon::prelude::*;
use std::hint::black_box;

fn main() {
    let ops = counted_operations(256);
    let models: Vec<_> = SIZES
        .iter()
        .map(|&n| cloth_scene::cloth::<f64>(n).expect("the scene builds"))
        .collect();
    // Every measure is taken once a round, the rounds in turn, and the best of the rounds
    // kept (the highest bandwidth and throughput, the lowest time): a change of the
    // machine's speed during the run then falls on the limit and on the force alike.
    let mut bandwidth = [0.0f64; 2];
    let mut portable = [0.0f64; 2];
    let mut peak = [0.0f64; 2];
    let mut times = vec![[f64::INFINITY; 2]; SIZES.len()];
    let wide = wide_madd();
    for _ in 0..ROUNDS {
        for (k, threads) in [1, 2].into_iter().enumerate() {
            bandwidth[k] = bandwidth[k].max(triad_bandwidth(threads));
            portable[k] = portable[k].max(throughput(threads, madd_portable));
            if let Some((_, f)) = wide {
                peak[k] = peak[k].max(throughput(threads, f));
            }
            for (t, (model, x)) in times.iter_mut().zip(&models) {
                t[k] = t[k].min(force_time(model, x, threads));
            }
        }
    }
    println!("memory bandwidth (triad, write-allocate counted): 1 thread {:.2} GB/s, 2 threads {:.2} GB/s", bandwidth[0] / 1e9, bandwidth[1] / 1e9);
    println!(
        "multiply-add throughput, portable code: 1 thread {:.2} Gflop/s, 2 threads {:.2} Gflop/s",
        portable[0] / 1e9,
        portable[1] / 1e9
    );
    let peak = match wide {
        Some((name, _)) => {
            println!(
                "multiply-add throughput, {name}: 1 thread {:.2} Gflop/s, 2 threads {:.2} Gflop/s",
                peak[0] / 1e9,
                peak[1] / 1e9
            );
            peak
        }
        None => portable,
    };
    println!(
        "one force evaluation, per node (N = 256): {:.1} add/sub/mul, {:.2} div, {:.2} sqrt, {:.2} other",
        ops.per_node[0], ops.per_node[1], ops.per_node[2], ops.per_node[3]
    );
    println!();
    println!(
        "| N | threads | time | bytes/node | flops/node | memory bound | compute bound | time / limit | time / portable limit |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for ((&n, (model, _)), time) in SIZES.iter().zip(&models).zip(&times) {
        let nodes = (n * n) as f64;
        // Positions read once, the force written once with its write-allocate, and every
        // potential's rest data read once.
        let rest: usize = model.potentials().iter().map(|a| a.rest_bytes()).sum();
        let bytes = nodes * 3.0 * 8.0 * 3.0 + rest as f64;
        // A division or square root costs several multiply-adds' slots; counted as one
        // flop each, the compute bound is a lower bound.
        let flops = nodes * ops.per_node.iter().sum::<f64>();
        for (k, threads) in [1, 2].into_iter().enumerate() {
            let time = time[k];
            let memory = bytes / bandwidth[k];
            let compute = flops / peak[k];
            // What code of the default build's width could reach at best.
            let portable_compute = flops / portable[k];
            println!(
                "| {n} | {threads} | {time:.3e} s | {:.0} | {:.0} | {memory:.3e} s | {compute:.3e} s | {:.2} | {:.2} |",
                bytes / nodes,
                flops / nodes,
                time / memory.max(compute),
                time / memory.max(portable_compute)
            );
        }
    }
}

/// The grid sizes timed.
const SIZES: [usize; 3] = [64, 256, 1024];

/// Rounds of every measure, in turn.
const ROUNDS: usize = 3;

/// Bytes a second of `a = b + s c` moves over arrays of 2²⁵ f64 each (768 MiB in all),
/// counting the write-allocate of `a` (32 bytes an element); best of five.
fn triad_bandwidth(threads: usize) -> f64 {
    let len = 1 << 25;
    let (mut a, b, c) = (vec![0.0f64; len], vec![1.0f64; len], vec![2.0f64; len]);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let chunk = len / threads;
    let best = pool.install(|| {
        (0..5)
            .map(|_| {
                let start = Instant::now();
                a.par_chunks_mut(chunk)
                    .zip(b.par_chunks(chunk).zip(c.par_chunks(chunk)))
                    .for_each(|(a, (b, c))| {
                        let s = black_box(3.0);
                        for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                            *a = b + s * c;
                        }
                    });
                start.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    });
    black_box(&a);
    32.0 * len as f64 / best
}

/// Repetitions of a multiply-add kernel per call of it.
const MADD_ITERS: usize = 1 << 22;

/// Flops a second of `kernel` (which does `64 · 2 · MADD_ITERS` flops) on `threads` threads
/// at once; best of five.
fn throughput(threads: usize, kernel: Kernel) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let best = pool.install(|| {
        (0..5)
            .map(|_| {
                let start = Instant::now();
                (0..threads).into_par_iter().for_each(|_| {
                    black_box(kernel(MADD_ITERS));
                });
                start.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    });
    (threads * 64 * 2 * MADD_ITERS) as f64 / best
}

/// 64 independent chains of `v = v a + b`: more than the multiply-add units' latency times
/// their number, so throughput and not latency bounds them.
#[inline(always)]
fn madd_chains(iters: usize, fused: bool) -> f64 {
    let mut acc = [1.0f64; 64];
    let (a, b) = (black_box(0.999_999_9), black_box(1e-7));
    for _ in 0..iters {
        for v in &mut acc {
            *v = if fused { v.mul_add(a, b) } else { *v * a + b };
        }
    }
    acc.iter().sum()
}

fn madd_portable(iters: usize) -> f64 {
    madd_chains(iters, false)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn madd_avx2(iters: usize) -> f64 {
    madd_chains(iters, true)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn madd_avx512(iters: usize) -> f64 {
    madd_chains(iters, true)
}

/// A multiply-add kernel: repetitions in, a value to keep out.
type Kernel = fn(usize) -> f64;

/// The widest multiply-add kernel this CPU runs, if wider than the portable one.
fn wide_madd() -> Option<(&'static str, Kernel)> {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features the function is compiled for (checked above).
            return Some(("AVX-512 + FMA", |n| unsafe { madd_avx512(n) }));
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features the function is compiled for (checked above).
            return Some(("AVX2 + FMA", |n| unsafe { madd_avx2(n) }));
        }
    }
    None
}

/// The median seconds of one force evaluation on `threads` threads, warm.
fn force_time(model: &frechet::Model<f64, 2, 3>, x: &[[f64; 3]], threads: usize) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let reps = (4_000_000 / x.len()).clamp(11, 401);
    pool.install(|| cloth_scene::median_force_time(model, x, reps))
        .unwrap()
}

/// Operations of one force evaluation, per node: add, sub and mul; div; sqrt; everything
/// else (exp, powers, ...).
struct Operations {
    per_node: [f64; 4],
}

/// Runs one force evaluation of the cloth on `n × n` nodes on [`Counted`] in a pool of one
/// thread, after a warm-up, and counts what it does.
fn counted_operations(n: usize) -> Operations {
    let (model, x) = cloth_scene::cloth::<Counted>(n).expect("the scene builds");
    let mut force = vec![[Counted(0.0); 3]; x.len()];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let counts = pool.install(|| {
        model.internal_force(&x, Counted(0.0), &mut force).unwrap();
        COUNTS.with(|c| c.set([0; 4]));
        model.internal_force(&x, Counted(0.0), &mut force).unwrap();
        COUNTS.with(Cell::get)
    });
    Operations {
        per_node: counts.map(|c| c as f64 / (n * n) as f64),
    }
}

thread_local! {
    /// [`Counted`]'s operations on this thread: add/sub/mul, div, sqrt, other.
    static COUNTS: Cell<[u64; 4]> = const { Cell::new([0; 4]) };
}

fn count(kind: usize) {
    COUNTS.with(|c| {
        let mut v = c.get();
        v[kind] += 1;
        c.set(v);
    });
}

/// An f64 that counts its arithmetic: the flops of an evaluation are then exact, whatever
/// the code path (padding computed, halos recomputed, rest caches used).
#[derive(Clone, Copy, Debug, Default, PartialEq, PartialOrd)]
struct Counted(f64);

impl fmt::Display for Counted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

macro_rules! counted_op {
    ($op:ident, $method:ident, $assign:ident, $assign_method:ident, $kind:expr) => {
        impl $op for Counted {
            type Output = Self;
            #[inline]
            fn $method(self, other: Self) -> Self {
                count($kind);
                Counted(self.0.$method(other.0))
            }
        }
        impl $assign for Counted {
            #[inline]
            fn $assign_method(&mut self, other: Self) {
                count($kind);
                self.0.$assign_method(other.0);
            }
        }
    };
}

counted_op!(Add, add, AddAssign, add_assign, 0);
counted_op!(Sub, sub, SubAssign, sub_assign, 0);
counted_op!(Mul, mul, MulAssign, mul_assign, 0);
counted_op!(Div, div, DivAssign, div_assign, 1);

impl Neg for Counted {
    type Output = Self;
    fn neg(self) -> Self {
        Counted(-self.0)
    }
}

impl Sum for Counted {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Counted(0.0), |a, b| a + b)
    }
}

/// Functions of one argument that count as "other".
macro_rules! counted_other {
    ($($f:ident),*) => {$(
        fn $f(self) -> Self {
            count(3);
            Counted(self.0.$f())
        }
    )*};
}

impl Real for Counted {
    const ZERO: Self = Counted(0.0);
    const ONE: Self = Counted(1.0);
    const TWO: Self = Counted(2.0);
    const HALF: Self = Counted(0.5);
    const EPSILON: Self = Counted(f64::EPSILON);
    const MAX: Self = Counted(f64::MAX);

    fn from_f64(x: f64) -> Self {
        Counted(x)
    }
    fn to_f64(self) -> f64 {
        self.0
    }
    fn sqrt(self) -> Self {
        count(2);
        Counted(self.0.sqrt())
    }
    counted_other!(exp, ln, sin, cos, tan, tanh);
    fn atan2(self, x: Self) -> Self {
        count(3);
        Counted(self.0.atan2(x.0))
    }
    fn powi(self, n: i32) -> Self {
        count(3);
        Counted(self.0.powi(n))
    }
    fn powf(self, p: Self) -> Self {
        count(3);
        Counted(self.0.powf(p.0))
    }
    fn abs(self) -> Self {
        Counted(self.0.abs())
    }
    fn signum(self) -> Self {
        Counted(self.0.signum())
    }
    fn is_finite(self) -> bool {
        self.0.is_finite()
    }
    fn max(self, other: Self) -> Self {
        Counted(self.0.max(other.0))
    }
    fn min(self, other: Self) -> Self {
        Counted(self.0.min(other.0))
    }
}

//! Random jets for property tests: ordinary ones, and the near-degenerate ones where kernels
//! divide by small norms or lose digits (tiny and huge slots, nearly parallel derivatives, a
//! body that nearly matches its rest shape).

use frechet::{Flux, Jet};
use proptest::prelude::*;

/// A small deterministic generator, so a jet is a function of one seed (proptest reports the
/// seed of a failing case, and the jet itself is printed by the assertions).
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x9e37_79b9_7f4a_7c15)
    }

    pub fn next_u64(&mut self) -> u64 {
        // SplitMix64.
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[-1, 1)`.
    pub fn signed(&mut self) -> f64 {
        2.0 * self.unit() - 1.0
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    pub fn vector<const D: usize>(&mut self, scale: f64) -> [f64; D] {
        core::array::from_fn(|_| scale * self.signed())
    }
}

/// Which kind of jet to draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// Every entry of order one.
    Plain,
    /// Every slot of the body scaled by ~1e-6.
    Tiny,
    /// Every slot of the body scaled by ~1e6.
    Huge,
    /// Each slot (value, each first and each second derivative) scaled independently by
    /// 1e-6, 1 or 1e6.
    Mixed,
    /// First derivatives nearly parallel to each other, second derivatives too, and the rest
    /// shape's likewise.
    NearlyParallel,
    /// The body equals its rest shape up to ~1e-7 relative.
    NearRest,
}

pub const SHAPES: [Shape; 6] = [
    Shape::Plain,
    Shape::Tiny,
    Shape::Huge,
    Shape::Mixed,
    Shape::NearlyParallel,
    Shape::NearRest,
];

fn scale_for(shape: Shape, rng: &mut Rng) -> f64 {
    // A factor in [0.5, 2) keeps slots of one shape from all having the same length.
    let wobble = rng.range(0.5, 2.0);
    wobble
        * match shape {
            Shape::Tiny => 1e-6,
            Shape::Huge => 1e6,
            Shape::Mixed => [1e-6, 1.0, 1e6][rng.below(3)],
            _ => 1.0,
        }
}

/// The body's jet and the rest shape's jet for one seed.
pub fn jet_pair<const M: usize, const N: usize>(
    shape: Shape,
    seed: u64,
) -> (Jet<f64, M, N>, Jet<f64, M, N>) {
    let mut rng = Rng::new(seed);
    let mut jet = Jet::<f64, M, N>::zero();
    let mut rest = Jet::<f64, M, N>::zero();
    jet.q = rng.vector(1.5);
    jet.t = rng.range(-2.0, 2.0);
    rest.q = jet.q;
    rest.t = jet.t;

    let symmetric = rng.below(2) == 0;
    for target in [&mut jet, &mut rest] {
        let s = scale_for(shape, &mut rng);
        target.r = rng.vector(s);
        match shape {
            Shape::NearlyParallel => {
                let s1 = scale_for(shape, &mut rng);
                let base: [f64; N] = rng.vector(s1);
                for j in 0..M {
                    let stretch = 1.0 + 0.5 * rng.signed();
                    for i in 0..N {
                        target.d1[j][i] = stretch * base[i] + 1e-7 * s1 * rng.signed();
                    }
                }
                let s2 = scale_for(shape, &mut rng);
                let base: [f64; N] = rng.vector(s2);
                for j in 0..M {
                    for k in 0..M {
                        let stretch = 1.0 + 0.5 * rng.signed();
                        for i in 0..N {
                            target.d2[j][k][i] = stretch * base[i] + 1e-7 * s2 * rng.signed();
                        }
                    }
                }
            }
            _ => {
                for j in 0..M {
                    let s1 = scale_for(shape, &mut rng);
                    target.d1[j] = rng.vector(s1);
                }
                for j in 0..M {
                    for k in 0..M {
                        let s2 = scale_for(shape, &mut rng);
                        target.d2[j][k] = rng.vector(s2);
                    }
                }
            }
        }
        if symmetric {
            for j in 0..M {
                for k in 0..j {
                    target.d2[j][k] = target.d2[k][j];
                }
            }
        }
    }
    if shape == Shape::NearRest {
        let near = |x: f64, rng: &mut Rng| x * (1.0 + 1e-7 * rng.signed());
        for i in 0..N {
            jet.r[i] = near(rest.r[i], &mut rng);
        }
        for j in 0..M {
            for i in 0..N {
                jet.d1[j][i] = near(rest.d1[j][i], &mut rng);
            }
            for k in 0..M {
                for i in 0..N {
                    jet.d2[j][k][i] = near(rest.d2[j][k][i], &mut rng);
                }
            }
        }
    }
    (jet, rest)
}

/// A strategy over [`jet_pair`]: every shape, any seed.
pub fn jets<const M: usize, const N: usize>(
) -> impl Strategy<Value = (Shape, u64, Jet<f64, M, N>, Jet<f64, M, N>)> {
    (proptest::sample::select(SHAPES.to_vec()), any::<u64>()).prop_map(|(shape, seed)| {
        let (jet, rest) = jet_pair::<M, N>(shape, seed);
        (shape, seed, jet, rest)
    })
}

/// Positive coefficients in `[0.1, 10)`, spread over two decades.
pub fn coefficient(rng: &mut Rng) -> f64 {
    10f64.powf(rng.range(-1.0, 1.0))
}

pub fn per_axis<const M: usize>(rng: &mut Rng) -> [f64; M] {
    core::array::from_fn(|_| coefficient(rng))
}

/// A symmetric per-pair coefficient (`c[j][k] = c[k][j]`, as the shear model requires).
pub fn per_pair_symmetric<const M: usize>(rng: &mut Rng) -> [[f64; M]; M] {
    let mut c = [[0.0; M]; M];
    for j in 0..M {
        for k in 0..=j {
            let x = coefficient(rng);
            c[j][k] = x;
            c[k][j] = x;
        }
    }
    c
}

/// A per-pair coefficient with unrelated `c[j][k]` and `c[k][j]`.
pub fn per_pair<const M: usize>(rng: &mut Rng) -> [[f64; M]; M] {
    core::array::from_fn(|_| core::array::from_fn(|_| coefficient(rng)))
}

/// Rounds a jet to f32.
pub fn to_f32<const M: usize, const N: usize>(jet: &Jet<f64, M, N>) -> Jet<f32, M, N> {
    Jet {
        q: jet.q.map(|x| x as f32),
        t: jet.t as f32,
        r: jet.r.map(|x| x as f32),
        d1: jet.d1.map(|v| v.map(|x| x as f32)),
        d2: jet.d2.map(|m| m.map(|v| v.map(|x| x as f32))),
    }
}

/// One independent entry of a jet's body slots (or of a flux).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Entry {
    R(usize),
    D1(usize, usize),
    D2(usize, usize, usize),
}

/// Every entry of `r`, `d1`, `d2`, with `d2[j][k]` and `d2[k][j]` separately.
pub fn entries<const M: usize, const N: usize>() -> Vec<Entry> {
    let mut out = Vec::new();
    for i in 0..N {
        out.push(Entry::R(i));
    }
    for j in 0..M {
        for i in 0..N {
            out.push(Entry::D1(j, i));
        }
    }
    for j in 0..M {
        for k in 0..M {
            for i in 0..N {
                out.push(Entry::D2(j, k, i));
            }
        }
    }
    out
}

pub fn jet_entry<T, const M: usize, const N: usize>(jet: &mut Jet<T, M, N>, e: Entry) -> &mut T {
    match e {
        Entry::R(i) => &mut jet.r[i],
        Entry::D1(j, i) => &mut jet.d1[j][i],
        Entry::D2(j, k, i) => &mut jet.d2[j][k][i],
    }
}

pub fn flux_entry<T: Copy, const M: usize, const N: usize>(flux: &Flux<T, M, N>, e: Entry) -> T {
    match e {
        Entry::R(i) => flux.r[i],
        Entry::D1(j, i) => flux.d1[j][i],
        Entry::D2(j, k, i) => flux.d2[j][k][i],
    }
}

fn norm<const D: usize>(v: &[f64; D]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The length of the jet slot (vector) an entry belongs to.
pub fn jet_slot_norm<const M: usize, const N: usize>(jet: &Jet<f64, M, N>, e: Entry) -> f64 {
    match e {
        Entry::R(_) => norm(&jet.r),
        Entry::D1(j, _) => norm(&jet.d1[j]),
        Entry::D2(j, k, _) => norm(&jet.d2[j][k]),
    }
}

/// The length of the flux slot (vector) an entry belongs to.
pub fn flux_slot_norm<const M: usize, const N: usize>(flux: &Flux<f64, M, N>, e: Entry) -> f64 {
    match e {
        Entry::R(_) => norm(&flux.r),
        Entry::D1(j, _) => norm(&flux.d1[j]),
        Entry::D2(j, k, _) => norm(&flux.d2[j][k]),
    }
}

/// Whether every entry of a flux is finite.
pub fn flux_is_finite<T: frechet::Real, const M: usize, const N: usize>(
    flux: &Flux<T, M, N>,
) -> bool {
    flux.r.iter().all(|x| x.is_finite())
        && flux.d1.iter().flatten().all(|x| x.is_finite())
        && flux.d2.iter().flatten().flatten().all(|x| x.is_finite())
}

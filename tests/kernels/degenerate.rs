//! Jets at and near the singular points of the formulas.
//!
//! The documented convention: the gradient of `|v|` at `v = 0` is the zero vector (the
//! minimum-norm subgradient), and likewise `sqrt` and `abs` have derivative 0 at 0. So:
//!
//! - bending with `∂²_j r = 0` has `flux.d2[j][j] = 0` even where the rest shape is curved
//!   (`S > 0`), and the density is `c_j S²`; stretch with `∂_j r = 0` likewise;
//! - a jet that is zero everywhere, with a zero rest shape too, has zero density and flux;
//! - jets whose slots are tiny or huge (as far as the density itself is representable), or so
//!   tiny that `|v|²` underflows to zero, give finite densities and fluxes, in f64 and f32.

// Component loops index several arrays at once, as the formulas do.
#![allow(clippy::needless_range_loop)]

use crate::common;
use crate::common::custom::{
    assorted, attractor, graded, kinks, laplacian_bending, membrane, opening, twist, Kinks,
};
use crate::common::jets::{
    flux_is_finite, jet_pair, per_axis, per_pair_symmetric, to_f32, Rng, SHAPES,
};
use crate::common::{bending, shear, stretch};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Flux, Jet, Potential, Real};

fn norm<const D: usize>(v: &[f64; D]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn is_zero<T: Real, const M: usize, const N: usize>(flux: &Flux<T, M, N>) -> bool {
    flux.r.iter().all(|x| *x == T::ZERO)
        && flux.d1.iter().flatten().all(|x| *x == T::ZERO)
        && flux.d2.iter().flatten().flatten().all(|x| *x == T::ZERO)
}

/// Bending where one axis of the body is straight (`∂²_j r = 0`) and the rest shape is not.
fn bending_straight_axis<const M: usize, const N: usize>() {
    for seed in 0..64u64 {
        let (mut jet, rest) = jet_pair::<M, N>(SHAPES[seed as usize % SHAPES.len()], seed);
        let j = seed as usize % M;
        jet.d2[j][j] = [0.0; N];
        let c = per_axis::<M>(&mut Rng::new(seed));
        let p = Bending::<f64, M>::new(c);
        let mut flux = Flux::zero();
        let density = p.flux(&jet, &rest, &mut flux);
        assert!(density.is_finite() && flux_is_finite(&flux), "{flux:?}");
        assert_eq!(
            flux.d2[j][j], [0.0; N],
            "R = 0 must give zero bending flux (seed {seed})"
        );
        let s = norm(&rest.d2[j][j]);
        assert!(s > 0.0);
        // The straight axis contributes c_j S² to the density.
        let mut others = 0.0;
        for k in 0..M {
            if k != j {
                others += p.term_density(0, &[k], &jet, &rest);
            }
        }
        let want = c[j] * s * s;
        assert!(
            (p.term_density(0, &[j], &jet, &rest) - want).abs() <= 1e-12 * want,
            "seed {seed}"
        );
        assert!((density - (others + want)).abs() <= 1e-12 * (others + want));

        // The same in f32.
        let p = Bending::<f32, M>::new(c.map(|x| x as f32));
        let (jet, rest) = (to_f32(&jet), to_f32(&rest));
        let mut flux = Flux::zero();
        let density = p.flux(&jet, &rest, &mut flux);
        assert!(density.is_finite() && flux_is_finite(&flux));
        assert_eq!(flux.d2[j][j], [0.0; N]);
    }
}

/// Stretch where one axis of the body has collapsed (`∂_j r = 0`).
fn stretch_collapsed_axis<const M: usize, const N: usize>() {
    for seed in 0..64u64 {
        let (mut jet, rest) = jet_pair::<M, N>(SHAPES[seed as usize % SHAPES.len()], seed);
        let j = seed as usize % M;
        jet.d1[j] = [0.0; N];
        let c = per_axis::<M>(&mut Rng::new(seed));
        let p = Stretch::<f64, M>::new(c);
        let mut flux = Flux::zero();
        let density = p.flux(&jet, &rest, &mut flux);
        assert!(density.is_finite() && flux_is_finite(&flux), "{flux:?}");
        assert_eq!(
            flux.d1[j], [0.0; N],
            "R = 0 must give zero stretch flux (seed {seed})"
        );
        let s = norm(&rest.d1[j]);
        let want = c[j] * s * s;
        assert!((p.term_density(0, &[j], &jet, &rest) - want).abs() <= 1e-12 * want);

        let p = Stretch::<f32, M>::new(c.map(|x| x as f32));
        let (jet, rest) = (to_f32(&jet), to_f32(&rest));
        let mut flux = Flux::zero();
        let density = p.flux(&jet, &rest, &mut flux);
        assert!(density.is_finite() && flux_is_finite(&flux));
        assert_eq!(flux.d1[j], [0.0; N]);
    }
}

/// Shear where one first derivative is zero: no division anywhere, but the flux of the other
/// axes against it must vanish and the flux of the zero one need not.
fn shear_collapsed_axis<const M: usize, const N: usize>() {
    for seed in 0..64u64 {
        let (mut jet, rest) = jet_pair::<M, N>(SHAPES[seed as usize % SHAPES.len()], seed);
        let j = seed as usize % M;
        jet.d1[j] = [0.0; N];
        let c = per_pair_symmetric::<M>(&mut Rng::new(seed));
        let p = Shear::<f64, M>::new(c);
        let mut flux = Flux::zero();
        let density = p.flux(&jet, &rest, &mut flux);
        assert!(density.is_finite() && flux_is_finite(&flux), "{flux:?}");
        // flux.d1[j] = 4 Σ_{k≠j} c_jk (0 − <∂_j s, ∂_k s>) ∂_k r.
        let mut want = [0.0; N];
        let mut scale = 0.0;
        for k in 0..M {
            if k != j {
                let ss: f64 = (0..N).map(|i| rest.d1[j][i] * rest.d1[k][i]).sum();
                for i in 0..N {
                    want[i] -= 4.0 * c[j][k] * ss * jet.d1[k][i];
                }
                scale += 4.0 * c[j][k] * norm(&rest.d1[j]) * norm(&rest.d1[k]) * norm(&jet.d1[k]);
            }
        }
        for i in 0..N {
            assert!(
                (flux.d1[j][i] - want[i]).abs() <= 1e-12 * scale,
                "seed {seed}"
            );
        }
    }
}

/// Everything zero, body and rest shape: zero density, zero flux, for every potential.
fn all_zero<const M: usize, const N: usize>() {
    let zero = Jet::<f64, M, N>::zero();
    let rng = &mut Rng::new(7);
    let check = |name: &str, p: &dyn Potential<f64, M, N>, expect_zero: bool| {
        let mut flux = Flux::zero();
        let density = p.flux(&zero, &zero, &mut flux);
        assert!(density.is_finite(), "{name}: density {density}");
        assert!(flux_is_finite(&flux), "{name}: {flux:?}");
        if expect_zero {
            assert_eq!(density, 0.0, "{name}");
            assert!(is_zero(&flux), "{name}: {flux:?}");
        }
    };
    check("bending", &bending::<M>(rng), true);
    check("stretch", &stretch::<M>(rng), true);
    check("shear", &shear::<M>(rng), true);
    check("membrane", &membrane::<M>(rng), true);
    check("laplacian bending", &laplacian_bending::<M>(rng), true);
    check("graded", &graded::<M>(rng), true);
    check("twist", &twist::<M>(rng), true);
    check("kinks", &kinks::<M>(rng), true);
    // These have terms that are not minimal at the rest shape (`g cos(t) r[0]`, `atan2`,
    // `sqrt(1 + |v|²)`, `(1 + |v|²)^1.5`): only finiteness is the convention's business.
    check("attractor", &attractor::<M>(rng), false);
    check("opening", &opening::<M>(rng), false);
    check("assorted", &assorted::<M>(rng), false);
}

/// The same potentials in f32 at the zero jet.
fn all_zero_f32<const M: usize, const N: usize>() {
    let zero = Jet::<f32, M, N>::zero();
    let check = |name: &str, p: &dyn Potential<f32, M, N>| {
        let mut flux = Flux::zero();
        let density = p.flux(&zero, &zero, &mut flux);
        assert_eq!(density, 0.0, "{name}");
        assert!(is_zero(&flux), "{name}: {flux:?}");
    };
    check("bending", &Bending::<f32, M>::new([1.5; M]));
    check("stretch", &Stretch::<f32, M>::new([1.5; M]));
    check("shear", &Shear::<f32, M>::new([[1.5; M]; M]));
    check("kinks", &Kinks::<f32, M>::new(1.5, 2.5));
}

/// The kinks at their non-smooth points, with a rest shape that is not zero: `abs` of 0,
/// `sqrt` of 0 and the norms of zero vectors all have zero derivative, so the flux is zero,
/// not NaN.
fn kinks_at_zero<const M: usize, const N: usize>() {
    for seed in 0..32u64 {
        let (mut jet, rest) = jet_pair::<M, N>(SHAPES[seed as usize % SHAPES.len()], seed);
        jet.r = rest.r;
        jet.d1[0] = [0.0; N];
        jet.d2[0][0] = [0.0; N];
        let p = kinks::<M>(&mut Rng::new(seed));
        let mut flux = Flux::zero();
        let density = p.flux(&jet, &rest, &mut flux);
        assert_eq!(density, 0.0, "seed {seed}");
        assert!(is_zero(&flux), "seed {seed}: {flux:?}");
        let p = Kinks::<f32, M>::new(p.a as f32, p.b as f32);
        let mut flux = Flux::zero();
        let density = p.flux(&to_f32(&jet), &to_f32(&rest), &mut flux);
        assert_eq!(density, 0.0, "f32 seed {seed}");
        assert!(is_zero(&flux), "f32 seed {seed}: {flux:?}");
    }
}

/// Away from the kinks their derivatives are the ordinary ones: `a sign(r₀ − s₀)`, the unit
/// vector of `∂_0 r`, and the product rule on the norms.
fn kinks_away_from_zero<const M: usize, const N: usize>() {
    for seed in 0..32u64 {
        let (jet, rest) = jet_pair::<M, N>(common::jets::Shape::Plain, seed);
        let p = kinks::<M>(&mut Rng::new(seed));
        let (a, b) = (p.a, p.b);
        let mut flux = Flux::zero();
        p.flux(&jet, &rest, &mut flux);
        let diff: [f64; N] = core::array::from_fn(|i| jet.r[i] - rest.r[i]);
        let (nd, nv, nw) = (norm(&diff), norm(&jet.d1[0]), norm(&jet.d2[0][0]));
        let mut want = Flux::<f64, M, N>::zero();
        want.r[0] += a * (jet.r[0] - rest.r[0]).signum();
        for i in 0..N {
            want.r[i] += b * nw * diff[i] / nd;
            want.d1[0][i] = b * jet.d1[0][i] / nv;
            want.d2[0][0][i] = b * nd * jet.d2[0][0][i] / nw;
        }
        for e in common::jets::entries::<M, N>() {
            let (g, w) = (
                common::jets::flux_entry(&flux, e),
                common::jets::flux_entry(&want, e),
            );
            assert!(
                (g - w).abs() <= 1e-12 * (1.0 + w.abs()) * (a + b),
                "{e:?}: {g} vs {w}"
            );
        }
    }
}

/// Slots scaled to extremes; `huge` is as large as keeps every density representable
/// (shear and membrane square a product of two first derivatives: `(x²)²` must not overflow).
/// The scales multiply the shapes whose slots are of order one.
fn extremes<const M: usize, const N: usize>() {
    use crate::common::jets::Shape;
    let shapes = [Shape::Plain, Shape::NearlyParallel, Shape::NearRest];
    for &(scale, scale32) in &[
        (1e-60, 1e-8f32),
        (1e60, 1e8f32),
        // So small that |v|² underflows to zero while v does not: the norm is 0 and the
        // convention applies.
        (1e-170, 1e-25f32),
    ] {
        for seed in 0..32u64 {
            let (jet, rest) = jet_pair::<M, N>(shapes[seed as usize % shapes.len()], seed);
            let scaled = |j: &Jet<f64, M, N>, s: f64| Jet {
                q: j.q,
                t: j.t,
                r: j.r.map(|x| x * s),
                d1: j.d1.map(|v| v.map(|x| x * s)),
                d2: j.d2.map(|m| m.map(|v| v.map(|x| x * s))),
            };
            let (jet64, rest64) = (scaled(&jet, scale), scaled(&rest, scale));
            let mut rng = Rng::new(seed);
            let potentials: Vec<(&str, Box<dyn Potential<f64, M, N>>)> = vec![
                ("bending", Box::new(bending::<M>(&mut rng))),
                ("stretch", Box::new(stretch::<M>(&mut rng))),
                ("shear", Box::new(shear::<M>(&mut rng))),
                ("membrane", Box::new(membrane::<M>(&mut rng))),
                (
                    "laplacian bending",
                    Box::new(laplacian_bending::<M>(&mut rng)),
                ),
                ("attractor", Box::new(attractor::<M>(&mut rng))),
                ("opening", Box::new(opening::<M>(&mut rng))),
                ("graded", Box::new(graded::<M>(&mut rng))),
                ("twist", Box::new(twist::<M>(&mut rng))),
                ("assorted", Box::new(assorted::<M>(&mut rng))),
                ("kinks", Box::new(kinks::<M>(&mut rng))),
            ];
            for (name, p) in &potentials {
                let mut flux = Flux::zero();
                let density = p.flux(&jet64, &rest64, &mut flux);
                assert!(
                    density.is_finite() && flux_is_finite(&flux),
                    "{name} at scale {scale:e}, seed {seed}: density {density}, {flux:?}"
                );
            }

            let scaled32 = |j: &Jet<f64, M, N>| {
                let mut j = to_f32(j);
                j.r = j.r.map(|x| x * scale32);
                j.d1 = j.d1.map(|v| v.map(|x| x * scale32));
                j.d2 = j.d2.map(|m| m.map(|v| v.map(|x| x * scale32)));
                j
            };
            let (jet32, rest32) = (scaled32(&jet), scaled32(&rest));
            let c = per_axis::<M>(&mut rng).map(|x| x as f32);
            let cp = per_pair_symmetric::<M>(&mut rng).map(|r| r.map(|x| x as f32));
            let potentials: Vec<(&str, Box<dyn Potential<f32, M, N>>)> = vec![
                ("bending f32", Box::new(Bending::<f32, M>::new(c))),
                ("stretch f32", Box::new(Stretch::<f32, M>::new(c))),
                ("shear f32", Box::new(Shear::<f32, M>::new(cp))),
                ("kinks f32", Box::new(Kinks::<f32, M>::new(c[0], 2.0))),
            ];
            for (name, p) in &potentials {
                let mut flux = Flux::zero();
                let density = p.flux(&jet32, &rest32, &mut flux);
                assert!(
                    density.is_finite() && flux_is_finite(&flux),
                    "{name} at scale {scale32:e}, seed {seed}: density {density}, {flux:?}"
                );
            }
        }
    }
}

macro_rules! degenerate_suite {
    ($suite:ident, $m:literal, $n:literal) => {
        mod $suite {
            use super::*;

            #[test]
            fn bending_with_straight_axis() {
                bending_straight_axis::<$m, $n>();
            }

            #[test]
            fn stretch_with_collapsed_axis() {
                stretch_collapsed_axis::<$m, $n>();
            }

            #[test]
            fn shear_with_collapsed_axis() {
                shear_collapsed_axis::<$m, $n>();
            }

            #[test]
            fn zero_jet_gives_zero_flux() {
                all_zero::<$m, $n>();
                all_zero_f32::<$m, $n>();
            }

            #[test]
            fn kinks_have_zero_derivative_at_zero() {
                kinks_at_zero::<$m, $n>();
            }

            #[test]
            fn kinks_have_ordinary_derivatives_elsewhere() {
                kinks_away_from_zero::<$m, $n>();
            }

            #[test]
            fn extreme_scales_stay_finite() {
                extremes::<$m, $n>();
            }
        }
    };
}

degenerate_suite!(m1_n3, 1, 3);
degenerate_suite!(m2_n3, 2, 3);
degenerate_suite!(m2_n4, 2, 4);
degenerate_suite!(m3_n3, 3, 3);

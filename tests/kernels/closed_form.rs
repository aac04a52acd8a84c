//! The generated fluxes of the built-in potentials against their closed forms (MODEL.md), to
//! 1e-12 relative, on random jets of every shape:
//!
//! - bending: `flux.d2[j][j] = 2 c_j (1 − S/R) ∂²_j r`, `S = |∂²_j s|`, `R = |∂²_j r|`;
//! - stretch: `flux.d1[j] = 2 c_j (1 − S/R) ∂_j r`, `S = |∂_j s|`, `R = |∂_j r|`;
//! - shear (summed over ordered pairs `j ≠ k`):
//!   `flux.d1[j] = 2 Σ_{k≠j} (c_jk + c_kj) (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>) ∂_k r`, which is
//!   `4 Σ_{k≠j} c_jk (...)` for a symmetric coefficient `c_jk = c_kj` (eq. 25); both are
//!   checked, the unrelated `c_jk`, `c_kj` because the generated kernel evaluates each unordered
//!   pair once, with `c_jk + c_kj`.
//!
//! and every other entry exactly zero.
//!
//! Sign and index convention: the Euler–Lagrange operator of a density in first derivatives is
//! `−Σ_j ∂_j flux.d1[j]`. For shear that is
//! `−4 Σ_j Σ_{k≠j} ∂_j { c_jk (R_pro_jk − S_pro_jk) ∂_k r }`, which is MODEL.md (26),
//! `−4 Σ_j Σ_{k≠j} ∂_k { c_jk (R_pro_jk − S_pro_jk) ∂_j r }`, after relabelling `j ↔ k` (both
//! `c` and `R_pro − S_pro` are symmetric in the pair). Likewise the divergence of the stretch
//! flux is (21) and `Σ_j ∂²_j` of the bending flux is (16).
//!
//! "Relative" is measured against the size of the formula's parts (e.g. `2 c_j (1 + S/R) |v|`
//! for `2 c_j (1 − S/R) v`): near the rest shape `1 − S/R` cancels, and two correct roundings
//! of it then differ by more than 1e-12 of the (tiny) result.
//!
//! The hand-written reference kernels (the benchmark's baseline) must meet the same closed
//! forms, so they agree with the generated ones; both are checked in f32 too, to 1e-5 of the
//! same scales.

// Component loops index several arrays at once, as the formulas do.
#![allow(clippy::needless_range_loop)]

use crate::common::fd::config;
use crate::common::handwritten;
use crate::common::jets::{
    flux_is_finite, jets, per_axis, per_pair, per_pair_symmetric, to_f32, Rng,
};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Flux, Jet, Potential};
use proptest::prelude::*;

/// Closeness in f64 (generated and hand-written f64 kernels).
const TOL: f64 = 1e-12;
/// Closeness of f32 kernels (f32 rounds at 6e-8).
const TOL_F32: f64 = 1e-5;

fn norm<const D: usize>(v: &[f64; D]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    (0..D).map(|i| a[i] * b[i]).sum()
}

/// `|got − want| ≤ tol · scale` entrywise, with a message naming the entry.
fn vector_close<const D: usize>(
    what: &str,
    got: &[f64; D],
    want: &[f64; D],
    scale: f64,
    tol: f64,
) -> Result<(), TestCaseError> {
    for i in 0..D {
        // Written so that a NaN fails.
        let ok = (got[i] - want[i]).abs() <= tol * scale;
        if !ok {
            return Err(TestCaseError::fail(format!(
                "{what}[{i}]: kernel {:e}, closed form {:e} (scale {scale:e})\n\
                 kernel {got:?}\nclosed form {want:?}",
                got[i], want[i]
            )));
        }
    }
    Ok(())
}

fn zero<const D: usize>(what: &str, v: &[f64; D]) -> Result<(), TestCaseError> {
    prop_assert!(
        v.iter().all(|x| *x == 0.0),
        "{what} should be zero, is {v:?}"
    );
    Ok(())
}

/// A flux and density as some kernel computed them, for the closed-form checks.
struct Computed<'a, const M: usize, const N: usize> {
    kernel: &'a str,
    flux: Flux<f64, M, N>,
    density: f64,
    tol: f64,
}

fn bending_closed_form<const M: usize, const N: usize>(
    got: &Computed<M, N>,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    c: [f64; M],
) -> Result<(), TestCaseError> {
    let (flux, tol, kernel) = (&got.flux, got.tol, got.kernel);
    let mut want_density = 0.0;
    let mut density_scale = 0.0;
    for j in 0..M {
        let v = jet.d2[j][j];
        let (r, s) = (norm(&v), norm(&rest.d2[j][j]));
        want_density += c[j] * (r - s) * (r - s);
        density_scale += c[j] * (r + s) * (r + s);
        let want = v.map(|x| 2.0 * c[j] * (1.0 - s / r) * x);
        let scale = 2.0 * c[j] * (1.0 + s / r) * r;
        let what = format!("{kernel} bending flux.d2[{j}][{j}]");
        vector_close(&what, &flux.d2[j][j], &want, scale, tol)?;
        for k in 0..M {
            if k != j {
                zero(
                    &format!("{kernel} bending flux.d2[{j}][{k}]"),
                    &flux.d2[j][k],
                )?;
            }
        }
        zero(&format!("{kernel} bending flux.d1[{j}]"), &flux.d1[j])?;
    }
    zero(&format!("{kernel} bending flux.r"), &flux.r)?;
    prop_assert!(
        (got.density - want_density).abs() <= tol * density_scale,
        "{kernel} bending density {:e}, closed form {want_density:e}",
        got.density
    );
    Ok(())
}

fn stretch_closed_form<const M: usize, const N: usize>(
    got: &Computed<M, N>,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    c: [f64; M],
) -> Result<(), TestCaseError> {
    let (flux, tol, kernel) = (&got.flux, got.tol, got.kernel);
    let mut want_density = 0.0;
    let mut density_scale = 0.0;
    for j in 0..M {
        let v = jet.d1[j];
        let (r, s) = (norm(&v), norm(&rest.d1[j]));
        want_density += c[j] * (r - s) * (r - s);
        density_scale += c[j] * (r + s) * (r + s);
        let want = v.map(|x| 2.0 * c[j] * (1.0 - s / r) * x);
        let scale = 2.0 * c[j] * (1.0 + s / r) * r;
        let what = format!("{kernel} stretch flux.d1[{j}]");
        vector_close(&what, &flux.d1[j], &want, scale, tol)?;
        for k in 0..M {
            zero(
                &format!("{kernel} stretch flux.d2[{j}][{k}]"),
                &flux.d2[j][k],
            )?;
        }
    }
    zero(&format!("{kernel} stretch flux.r"), &flux.r)?;
    prop_assert!(
        (got.density - want_density).abs() <= tol * density_scale,
        "{kernel} stretch density {:e}, closed form {want_density:e}",
        got.density
    );
    Ok(())
}

fn shear_closed_form<const M: usize, const N: usize>(
    got: &Computed<M, N>,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    c: [[f64; M]; M],
) -> Result<(), TestCaseError> {
    let (flux, tol, kernel) = (&got.flux, got.tol, got.kernel);
    let mut want_density = 0.0;
    let mut density_scale = 0.0;
    for j in 0..M {
        let mut want = [0.0; N];
        let mut scale = 0.0;
        for k in 0..M {
            if k == j {
                continue;
            }
            let (rr, ss) = (dot(&jet.d1[j], &jet.d1[k]), dot(&rest.d1[j], &rest.d1[k]));
            let pair = c[j][k] + c[k][j];
            let g = 2.0 * pair * (rr - ss);
            for i in 0..N {
                want[i] += g * jet.d1[k][i];
            }
            // Rounding of `rr − ss` is relative to its parts, not to the difference.
            let parts = norm(&jet.d1[j]) * norm(&jet.d1[k]) + norm(&rest.d1[j]) * norm(&rest.d1[k]);
            scale += 2.0 * pair * parts * norm(&jet.d1[k]);
            want_density += c[j][k] * (rr - ss) * (rr - ss);
            density_scale += c[j][k] * parts * parts;
        }
        let what = format!("{kernel} shear flux.d1[{j}]");
        vector_close(&what, &flux.d1[j], &want, scale, tol)?;
        for k in 0..M {
            zero(&format!("{kernel} shear flux.d2[{j}][{k}]"), &flux.d2[j][k])?;
        }
    }
    zero(&format!("{kernel} shear flux.r"), &flux.r)?;
    prop_assert!(
        (got.density - want_density).abs() <= tol * density_scale,
        "{kernel} shear density {:e}, closed form {want_density:e}",
        got.density
    );
    Ok(())
}

/// Runs a kernel on a zeroed flux.
fn computed<'a, const M: usize, const N: usize>(
    kernel: &'a str,
    tol: f64,
    run: impl FnOnce(&mut Flux<f64, M, N>) -> f64,
) -> Computed<'a, M, N> {
    let mut flux = Flux::zero();
    let density = run(&mut flux);
    Computed {
        kernel,
        flux,
        density,
        tol,
    }
}

/// Runs an f32 kernel on the f32 rounding of the jets, and widens its results.
fn computed_f32<'a, const M: usize, const N: usize>(
    kernel: &'a str,
    run: impl FnOnce(&mut Flux<f32, M, N>) -> f32,
) -> Computed<'a, M, N> {
    let mut flux = Flux::zero();
    let density = run(&mut flux) as f64;
    assert!(flux_is_finite(&flux), "{kernel}: {flux:?}");
    let flux = Flux {
        r: flux.r.map(|x| x as f64),
        d1: flux.d1.map(|v| v.map(|x| x as f64)),
        d2: flux.d2.map(|m| m.map(|v| v.map(|x| x as f64))),
    };
    Computed {
        kernel,
        flux,
        density,
        tol: TOL_F32,
    }
}

/// The f32 rounding of a jet, widened back (exactly) so the closed forms see what the f32
/// kernels saw.
fn rounded<const M: usize, const N: usize>(jet: &Jet<f64, M, N>) -> Jet<f64, M, N> {
    let j = to_f32(jet);
    Jet {
        q: j.q.map(|x| x as f64),
        t: j.t as f64,
        r: j.r.map(|x| x as f64),
        d1: j.d1.map(|v| v.map(|x| x as f64)),
        d2: j.d2.map(|m| m.map(|v| v.map(|x| x as f64))),
    }
}

/// `$name(jet, rest, c)`: the generated and hand-written kernels of a potential with
/// per-axis coefficients, in f64 and f32, against its closed form.
macro_rules! per_axis_all {
    ($name:ident, $potential:ident, $handwritten:path, $closed_form:ident) => {
        fn $name<const M: usize, const N: usize>(
            jet: &Jet<f64, M, N>,
            rest: &Jet<f64, M, N>,
            c: [f64; M],
        ) -> Result<(), TestCaseError> {
            let p = $potential::<f64, M>::new(c);
            let got = computed("generated", TOL, |f| p.flux(jet, rest, f));
            $closed_form(&got, jet, rest, c)?;
            let got = computed("hand-written", TOL, |f| $handwritten(&c, jet, rest, f));
            $closed_form(&got, jet, rest, c)?;

            let (j32, r32, c32) = (to_f32(jet), to_f32(rest), c.map(|x| x as f32));
            let (jet, rest, c) = (rounded(jet), rounded(rest), c32.map(|x| x as f64));
            let p = $potential::<f32, M>::new(c32);
            let got = computed_f32("generated f32", |f| p.flux(&j32, &r32, f));
            $closed_form(&got, &jet, &rest, c)?;
            let got = computed_f32("hand-written f32", |f| $handwritten(&c32, &j32, &r32, f));
            $closed_form(&got, &jet, &rest, c)
        }
    };
}

per_axis_all!(
    bending_all,
    Bending,
    handwritten::bending_flux,
    bending_closed_form
);
per_axis_all!(
    stretch_all,
    Stretch,
    handwritten::stretch_flux,
    stretch_closed_form
);

fn shear_all<const M: usize, const N: usize>(
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    c: [[f64; M]; M],
) -> Result<(), TestCaseError> {
    let p = Shear::<f64, M>::new(c);
    let got = computed("generated", TOL, |f| p.flux(jet, rest, f));
    shear_closed_form(&got, jet, rest, c)?;
    let got = computed("hand-written", TOL, |f| {
        handwritten::shear_flux(&c, jet, rest, f)
    });
    shear_closed_form(&got, jet, rest, c)?;

    let (j32, r32) = (to_f32(jet), to_f32(rest));
    let c32 = c.map(|row| row.map(|x| x as f32));
    let (jet, rest, c) = (
        rounded(jet),
        rounded(rest),
        c32.map(|row| row.map(|x| x as f64)),
    );
    let p = Shear::<f32, M>::new(c32);
    let got = computed_f32("generated f32", |f| p.flux(&j32, &r32, f));
    shear_closed_form(&got, &jet, &rest, c)?;
    let got = computed_f32("hand-written f32", |f| {
        handwritten::shear_flux(&c32, &j32, &r32, f)
    });
    shear_closed_form(&got, &jet, &rest, c)
}

macro_rules! closed_form_suite {
    ($suite:ident, $m:literal, $n:literal) => {
        mod $suite {
            use super::*;

            proptest! {
                #![proptest_config(config(128))]

                #[test]
                fn bending((_s, _seed, jet, rest) in jets::<$m, $n>(), c in any::<u64>()) {
                    bending_all(&jet, &rest, per_axis(&mut Rng::new(c)))?;
                }

                #[test]
                fn stretch((_s, _seed, jet, rest) in jets::<$m, $n>(), c in any::<u64>()) {
                    stretch_all(&jet, &rest, per_axis(&mut Rng::new(c)))?;
                }

                #[test]
                fn shear((_s, _seed, jet, rest) in jets::<$m, $n>(), c in any::<u64>()) {
                    shear_all(&jet, &rest, per_pair_symmetric(&mut Rng::new(c)))?;
                }

                #[test]
                fn shear_asymmetric((_s, _seed, jet, rest) in jets::<$m, $n>(), c in any::<u64>()) {
                    shear_all(&jet, &rest, per_pair(&mut Rng::new(c)))?;
                }
            }
        }
    };
}

closed_form_suite!(m1_n2, 1, 2);
closed_form_suite!(m1_n3, 1, 3);
closed_form_suite!(m2_n3, 2, 3);
closed_form_suite!(m2_n4, 2, 4);
closed_form_suite!(m3_n3, 3, 3);
closed_form_suite!(m3_n5, 3, 5);

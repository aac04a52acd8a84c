//! The generated second variation (`term_flux_linear`): the linearised fluxes
//! `δflux = (∂²ℓ/∂J²)·δJ` against finite differences of the generated fluxes, against the
//! closed forms of the built-ins, and their symmetry.
//!
//! The linearised flux along a unit direction `e_b` is the gradient of flux entry `b` (the
//! Hessian is symmetric), so `common::fd::check_flux`, which checks a flux against finite
//! differences of its density, checks the Hessian entry by entry against finite differences
//! of the generated flux, on every jet shape of `common::jets` (tiny, huge, mixed, nearly
//! parallel, near rest); general directions, of those shapes too, are checked for linearity,
//! symmetry and the first variation.
//!
//! Closed forms (MODEL.md's fluxes differentiated once more), with `v` the slot, `S` the rest
//! slot's length and `v̂ = v / |v|`:
//!
//! - stretch: `δflux.d1[j] = 2 c_j [(1 − S/|v|) δv + (S/|v|) (v̂·δv) v̂]`, `v = ∂_j r`;
//! - bending: the same in `v = ∂²_j r`, into `δflux.d2[j][j]`;
//! - shear, per unordered pair with `c_jk + c_kj`:
//!   `δflux.d1[j] = 2 Σ_{k≠j} (c_jk + c_kj) [(⟨δa_j, a_k⟩ + ⟨a_j, δa_k⟩) a_k + (⟨a_j, a_k⟩ − ⟨s_j, s_k⟩) δa_k]`.

#![allow(clippy::needless_range_loop)]

use crate::common::custom::{
    assorted, attractor, graded, laplacian_bending, membrane, opening, twist,
};
use crate::common::fd::{check_flux, close, config, flux_summands};
use crate::common::jets::{
    entries, flux_entry, jet_entry, jet_pair, jets, per_axis, per_pair, Entry, Rng, Shape, SHAPES,
};
use crate::common::{bending, shear, stretch};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Flux, Jet, Potential};
use proptest::prelude::*;

const TOL: f64 = 1e-12;

/// `⟨flux, dir⟩` over every body slot, and the same of absolute values (its rounding scale).
fn pairing<const M: usize, const N: usize>(f: &Flux<f64, M, N>, d: &Jet<f64, M, N>) -> (f64, f64) {
    let (mut s, mut a) = (0.0, 0.0);
    let mut add = |x: &[f64; N], y: &[f64; N]| {
        for i in 0..N {
            s += x[i] * y[i];
            a += (x[i] * y[i]).abs();
        }
    };
    add(&f.r, &d.r);
    for j in 0..M {
        add(&f.d1[j], &d.d1[j]);
        for k in 0..M {
            add(&f.d2[j][k], &d.d2[j][k]);
        }
    }
    (s, a)
}

fn linear<P: Potential<f64, M, N>, const M: usize, const N: usize>(
    p: &P,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    dir: &Jet<f64, M, N>,
) -> (Flux<f64, M, N>, f64) {
    let mut f = Flux::zero();
    let v = p.flux_linear(jet, rest, dir, &mut f);
    (f, v)
}

/// The unit direction along one jet entry.
fn unit<const M: usize, const N: usize>(e: Entry) -> Jet<f64, M, N> {
    let mut d = Jet::zero();
    *jet_entry(&mut d, e) = 1.0;
    d
}

/// The checks of one potential at one jet and two directions:
///
/// - the Hessian entry by entry: for every entry `b`, the linearised flux along `e_b` (column
///   `b`, which is row `b`) against finite differences of flux entry `b`;
/// - linearity: the linearised flux along `δ` is `Σ_b δ_b` (column `b`);
/// - symmetry: `⟨δ₂, H δ₁⟩ = ⟨δ₁, H δ₂⟩`;
/// - the returned first variation is `⟨flux, δ⟩`.
fn check_linear<P, const M: usize, const N: usize>(
    p: &P,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    dir: &Jet<f64, M, N>,
    other: &Jet<f64, M, N>,
) -> Result<(), TestCaseError>
where
    P: Potential<f64, M, N>,
{
    let name = p.name();
    let flux_at = |j: &Jet<f64, M, N>| {
        let mut f = Flux::zero();
        p.flux(j, rest, &mut f);
        f
    };
    let (lin, variation) = linear(p, jet, rest, dir);
    let mut combined = Flux::<f64, M, N>::zero();
    let mut combined_scale = Flux::<f64, M, N>::zero();
    for b in entries::<M, N>() {
        let column = linear(p, jet, rest, &unit(b)).0;
        check_flux(
            &format!("{name}: Hessian column {b:?}"),
            |j| flux_entry(&flux_at(j), b),
            |j| linear(p, j, rest, &unit(b)).0,
            &column,
            jet,
            flux_summands(p, jet, rest, b),
        )?;
        let db = flux_entry_of_jet(dir, b);
        for a in entries::<M, N>() {
            *flux_entry_mut(&mut combined, a) += db * flux_entry(&column, a);
            *flux_entry_mut(&mut combined_scale, a) += (db * flux_entry(&column, a)).abs();
        }
    }
    for a in entries::<M, N>() {
        let (got, want) = (flux_entry(&lin, a), flux_entry(&combined, a));
        prop_assert!(
            close(got, want, flux_entry(&combined_scale, a), 1e-10),
            "{name}: δflux {a:?} is {got:e}, but the columns combine to {want:e}"
        );
    }
    let (want, scale) = pairing(&flux_at(jet), dir);
    prop_assert!(
        close(variation, want, scale, TOL),
        "{name}: first variation {variation:e}, <flux, dir> {want:e}"
    );
    let (lin_other, _) = linear(p, jet, rest, other);
    let (a, sa) = pairing(&lin, other);
    let (b, sb) = pairing(&lin_other, dir);
    prop_assert!(
        close(a, b, sa.max(sb), 1e-10),
        "{name}: <δ₂, H δ₁> = {a:e} but <δ₁, H δ₂> = {b:e}"
    );
    Ok(())
}

fn flux_entry_of_jet<const M: usize, const N: usize>(jet: &Jet<f64, M, N>, e: Entry) -> f64 {
    *jet_entry(&mut jet.clone(), e)
}

fn flux_entry_mut<const M: usize, const N: usize>(
    flux: &mut Flux<f64, M, N>,
    e: Entry,
) -> &mut f64 {
    match e {
        Entry::R(i) => &mut flux.r[i],
        Entry::D1(j, i) => &mut flux.d1[j][i],
        Entry::D2(j, k, i) => &mut flux.d2[j][k][i],
    }
}

/// Two directions for one seed, of independently chosen shapes.
fn directions<const M: usize, const N: usize>(
) -> impl Strategy<Value = (Jet<f64, M, N>, Jet<f64, M, N>)> {
    (
        proptest::sample::select(SHAPES.to_vec()),
        any::<u64>(),
        proptest::sample::select(SHAPES.to_vec()),
        any::<u64>(),
    )
        .prop_map(|(s1, a, s2, b)| (jet_pair::<M, N>(s1, a).0, jet_pair::<M, N>(s2, b).1))
}

macro_rules! linear_suite {
    ($suite:ident, $cases:expr, $make:ident) => {
        mod $suite {
            use super::*;

            proptest! {
                #![proptest_config(config($cases))]

                #[test]
                fn m1_n2((_s, _seed, jet, rest) in jets::<1, 2>(), (d, e) in directions::<1, 2>(), c in any::<u64>()) {
                    check_linear(&$make::<1>(&mut Rng::new(c)), &jet, &rest, &d, &e)?;
                }

                #[test]
                fn m2_n3((_s, _seed, jet, rest) in jets::<2, 3>(), (d, e) in directions::<2, 3>(), c in any::<u64>()) {
                    check_linear(&$make::<2>(&mut Rng::new(c)), &jet, &rest, &d, &e)?;
                }

                #[test]
                fn m2_n4((_s, _seed, jet, rest) in jets::<2, 4>(), (d, e) in directions::<2, 4>(), c in any::<u64>()) {
                    check_linear(&$make::<2>(&mut Rng::new(c)), &jet, &rest, &d, &e)?;
                }

                #[test]
                fn m3_n3((_s, _seed, jet, rest) in jets::<3, 3>(), (d, e) in directions::<3, 3>(), c in any::<u64>()) {
                    check_linear(&$make::<3>(&mut Rng::new(c)), &jet, &rest, &d, &e)?;
                }
            }
        }
    };
}

linear_suite!(bending_linear, 64, bending);
linear_suite!(stretch_linear, 64, stretch);
linear_suite!(shear_linear, 64, shear);
linear_suite!(membrane_linear, 32, membrane);
linear_suite!(laplacian_bending_linear, 32, laplacian_bending);
linear_suite!(attractor_linear, 32, attractor);
linear_suite!(opening_linear, 32, opening);
linear_suite!(graded_linear, 32, graded);
linear_suite!(twist_linear, 32, twist);
linear_suite!(assorted_linear, 32, assorted);

fn norm<const D: usize>(v: &[f64; D]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    (0..D).map(|i| a[i] * b[i]).sum()
}

fn vector_close<const D: usize>(
    what: &str,
    got: &[f64; D],
    want: &[f64; D],
    scale: f64,
) -> Result<(), TestCaseError> {
    for i in 0..D {
        prop_assert!(
            (got[i] - want[i]).abs() <= TOL * scale,
            "{what}[{i}]: kernel {:e}, closed form {:e} (scale {scale:e})",
            got[i],
            want[i]
        );
    }
    Ok(())
}

/// `2 c [(1 − S/|v|) δv + (S/|v|) (v̂·δv) v̂]` and its rounding scale.
fn norm_term<const N: usize>(c: f64, v: &[f64; N], s: f64, dv: &[f64; N]) -> ([f64; N], f64) {
    let r = norm(v);
    let along = dot(v, dv) / r;
    let want =
        core::array::from_fn(|i| 2.0 * c * ((1.0 - s / r) * dv[i] + (s / r) * along * v[i] / r));
    (want, 2.0 * c * (1.0 + 2.0 * s / r) * norm(dv))
}

fn closed_forms<const M: usize, const N: usize>(
    shape: Shape,
    seed: u64,
    dseed: u64,
) -> Result<(), TestCaseError> {
    let (jet, rest) = jet_pair::<M, N>(shape, seed);
    let dir = jet_pair::<M, N>(Shape::Plain, dseed).0;
    let mut rng = Rng::new(seed ^ dseed);
    let c = per_axis::<M>(&mut rng);
    let (lin, _) = linear(&Stretch::new(c), &jet, &rest, &dir);
    for j in 0..M {
        let (want, scale) = norm_term(c[j], &jet.d1[j], norm(&rest.d1[j]), &dir.d1[j]);
        vector_close(&format!("stretch δflux.d1[{j}]"), &lin.d1[j], &want, scale)?;
        prop_assert!(lin.d2[j].iter().flatten().all(|x| *x == 0.0));
    }
    prop_assert!(lin.r.iter().all(|x| *x == 0.0));
    let (lin, _) = linear(&Bending::new(c), &jet, &rest, &dir);
    for j in 0..M {
        let (want, scale) = norm_term(c[j], &jet.d2[j][j], norm(&rest.d2[j][j]), &dir.d2[j][j]);
        vector_close(
            &format!("bending δflux.d2[{j}][{j}]"),
            &lin.d2[j][j],
            &want,
            scale,
        )?;
        prop_assert!(lin.d1[j].iter().all(|x| *x == 0.0));
    }
    let cc = per_pair::<M>(&mut rng);
    let (lin, _) = linear(&Shear::new(cc), &jet, &rest, &dir);
    let (a, da) = (&jet.d1, &dir.d1);
    for j in 0..M {
        let mut want = [0.0; N];
        let mut scale = 0.0;
        for k in (0..M).filter(|&k| k != j) {
            let pair = cc[j][k] + cc[k][j];
            let change = dot(&da[j], &a[k]) + dot(&a[j], &da[k]);
            let gap = dot(&a[j], &a[k]) - dot(&rest.d1[j], &rest.d1[k]);
            for i in 0..N {
                want[i] += 2.0 * pair * (change * a[k][i] + gap * da[k][i]);
            }
            let parts = norm(&a[j]) * norm(&a[k]) + norm(&rest.d1[j]) * norm(&rest.d1[k]);
            scale += 2.0
                * pair
                * ((norm(&da[j]) * norm(&a[k]) + norm(&a[j]) * norm(&da[k])) * norm(&a[k])
                    + parts * norm(&da[k]));
        }
        vector_close(&format!("shear δflux.d1[{j}]"), &lin.d1[j], &want, scale)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(128))]

    #[test]
    fn builtins_match_their_closed_forms_m1_n2(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>(), d in any::<u64>()) {
        closed_forms::<1, 2>(shape, s, d)?;
    }

    #[test]
    fn builtins_match_their_closed_forms_m2_n3(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>(), d in any::<u64>()) {
        closed_forms::<2, 3>(shape, s, d)?;
    }

    #[test]
    fn builtins_match_their_closed_forms_m2_n4(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>(), d in any::<u64>()) {
        closed_forms::<2, 4>(shape, s, d)?;
    }

    #[test]
    fn builtins_match_their_closed_forms_m3_n3(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>(), d in any::<u64>()) {
        closed_forms::<3, 3>(shape, s, d)?;
    }
}

/// At a zero slot the flux is zero by convention (`v / |v|` is taken as 0) and the norm is not
/// differentiable there; the linearised flux follows the same convention: zero, finite.
#[test]
fn zero_slots_have_a_zero_finite_second_variation() {
    let mut jet = Jet::<f64, 2, 3>::zero();
    let mut rest = Jet::<f64, 2, 3>::zero();
    rest.d1 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    rest.d2 = [[[0.5, 0.0, 0.0]; 2]; 2];
    jet.d1[1] = [0.0, 2.0, 0.0];
    let mut dir = Jet::<f64, 2, 3>::zero();
    dir.d1 = [[0.3, -0.2, 0.1], [0.1, 0.4, -0.5]];
    dir.d2 = [[[0.2, 0.1, -0.3]; 2]; 2];
    let (lin, v) = linear(&Stretch::new([1.0, 2.0]), &jet, &rest, &dir);
    assert_eq!(lin.d1[0], [0.0; 3], "the zero slot");
    assert!(lin.d1[1].iter().all(|x| x.is_finite()) && v.is_finite());
    let (lin, v) = linear(&Bending::new([1.0, 2.0]), &jet, &rest, &dir);
    assert_eq!(lin.d2[0][0], [0.0; 3]);
    assert_eq!(lin.d2[1][1], [0.0; 3]);
    assert_eq!(v, 0.0);
}

/// The Jacobi operator is part of what the macro emits, beside the Euler–Lagrange operator.
#[test]
fn the_linearised_operators_are_emitted() {
    let text = Stretch::<f64, 2>::LINEARISED_EULER_LAGRANGE;
    assert!(text.starts_with("(δ²E/δr²) δr = "), "{text}");
    assert!(text.contains("∂_j δr"), "{text}");
    assert!(Stretch::<f64, 2>::LINEARISED_EULER_LAGRANGE_LATEX.contains("\\delta r"));
}

/// The closed-form projected block of term `0` at outer index `[j]` of a potential whose term
/// reads one slot (`slot` picks it out of a jet or flux), against the eigenvalue clamp of the
/// unprojected block built from the linearised fluxes: equal to 1e-12 of the block's size,
/// positive semi-definite, and equal to the unprojected block where that is already PSD; and
/// the closed-form exact block (`term_hessian`) equal to the unprojected one.
fn projection_is_the_eigenvalue_clamp<P, const M: usize, const N: usize>(
    p: &P,
    j: usize,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    slot: impl Fn(&mut Jet<f64, M, N>) -> &mut [f64; N],
    flux_slot: impl Fn(&Flux<f64, M, N>) -> [f64; N],
) -> Result<(), TestCaseError>
where
    P: Potential<f64, M, N>,
{
    use nalgebra::{DMatrix, SymmetricEigen};
    let mut unprojected = DMatrix::<f64>::zeros(N, N);
    for b in 0..N {
        let mut dir = Jet::zero();
        slot(&mut dir)[b] = 1.0;
        let mut lin = Flux::zero();
        p.term_flux_linear(0, &[j], jet, rest, &dir, &mut lin);
        let col = flux_slot(&lin);
        for a in 0..N {
            unprojected[(a, b)] = col[a];
        }
    }
    let sym = (&unprojected + unprojected.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym.clone());
    let clamped = eig.eigenvalues.map(|l| l.max(0.0));
    let want = &eig.eigenvectors * DMatrix::from_diagonal(&clamped) * eig.eigenvectors.transpose();
    // The reference's own error: nalgebra's eigenvectors rebuild the unclamped block only to
    // about 1e-11 of its size on some jets (a 2 × 2 with a small off-diagonal), which the
    // clamped rebuild carries too.
    let rebuilt =
        &eig.eigenvectors * DMatrix::from_diagonal(&eig.eigenvalues) * eig.eigenvectors.transpose();
    let reference_error = (&rebuilt - &sym).norm();
    let mut block = vec![f64::NAN; N * N];
    prop_assert!(p
        .term_hessian_projected(0, &[j], jet, rest, &mut block)
        .is_some());
    let got = DMatrix::from_row_slice(N, N, &block);
    let size = sym.norm().max(f64::MIN_POSITIVE);
    let mut exact = vec![f64::NAN; N * N];
    prop_assert!(p.term_hessian(0, &[j], jet, rest, &mut exact).is_some());
    let exact = DMatrix::from_row_slice(N, N, &exact);
    prop_assert!(
        (&exact - &sym).norm() <= 1e-12 * size * 10.0,
        "{}: exact closed form {exact} but the linearised fluxes give {sym}",
        p.name()
    );
    prop_assert!(
        (&got - &want).norm() <= 1e-12 * size * 10.0 + 2.0 * reference_error,
        "{}: closed form {got} but the eigenvalue clamp is {want} (which rebuilds the \
         unclamped block to {reference_error:e})",
        p.name()
    );
    let smallest = SymmetricEigen::new(got.clone()).eigenvalues.min();
    prop_assert!(smallest >= -1e-12 * size, "not PSD: {smallest:e}");
    if eig.eigenvalues.min() >= 0.0 {
        prop_assert!((&got - &sym).norm() <= 1e-12 * size * 10.0);
    }
    Ok(())
}

fn projections<const M: usize, const N: usize>(
    shape: Shape,
    seed: u64,
) -> Result<(), TestCaseError> {
    let (jet, rest) = jet_pair::<M, N>(shape, seed);
    let c = per_axis::<M>(&mut Rng::new(seed));
    for j in 0..M {
        projection_is_the_eigenvalue_clamp(
            &Stretch::new(c),
            j,
            &jet,
            &rest,
            |d| &mut d.d1[j],
            |f| f.d1[j],
        )?;
        projection_is_the_eigenvalue_clamp(
            &Bending::new(c),
            j,
            &jet,
            &rest,
            |d| &mut d.d2[j][j],
            |f| f.d2[j][j],
        )?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(128))]

    #[test]
    fn closed_form_projections_m1_n2(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>()) {
        projections::<1, 2>(shape, s)?;
    }

    #[test]
    fn closed_form_projections_m2_n3(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>()) {
        projections::<2, 3>(shape, s)?;
    }

    #[test]
    fn closed_form_projections_m3_n4(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>()) {
        projections::<3, 4>(shape, s)?;
    }
}

/// Shear as evaluated, `(c_jk + c_kj) (⟨∂_j r, ∂_k r⟩ − ⟨∂_j s, ∂_k s⟩)²` per unordered pair
/// `j < k`, is a `c (⟨u, v⟩ − S)²` term with a closed-form projection: its block over
/// `(∂_j r, ∂_k r)` against the eigenvalue clamp (`frechet::SymmetricEigen`) of the
/// unprojected block from `term_flux_linear` along unit directions, to 1e-12 of the block's
/// size; positive semi-definite; the unprojected block where that is PSD.
fn shear_projection<const M: usize, const N: usize>(
    shape: Shape,
    seed: u64,
) -> Result<(), TestCaseError> {
    let (jet, rest) = jet_pair::<M, N>(shape, seed);
    let p = Shear::<f64, M>::new(per_pair(&mut Rng::new(seed)));
    let d = 2 * N;
    let clamp = |h: &[f64]| {
        let e = frechet::SymmetricEigen::new(h, d);
        let mut out = vec![0.0; d * d];
        for (k, &l) in e.values.iter().enumerate() {
            for a in 0..d {
                for b in 0..d {
                    out[a * d + b] += l.max(0.0) * e.vectors[a * d + k] * e.vectors[b * d + k];
                }
            }
        }
        (out, e.values[0])
    };
    let distance = |x: &[f64], y: &[f64]| -> f64 {
        x.iter()
            .zip(y)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt()
    };
    for j in 0..M {
        for k in j + 1..M {
            let slots = [j, k];
            let mut h = vec![0.0; d * d];
            for b in 0..d {
                let mut dir = Jet::zero();
                dir.d1[slots[b / N]][b % N] = 1.0;
                let mut lin = Flux::zero();
                p.term_flux_linear(0, &slots, &jet, &rest, &dir, &mut lin);
                for a in 0..d {
                    h[a * d + b] = lin.d1[slots[a / N]][a % N];
                }
            }
            for a in 0..d {
                for b in 0..a {
                    let m = 0.5 * (h[a * d + b] + h[b * d + a]);
                    h[a * d + b] = m;
                    h[b * d + a] = m;
                }
            }
            let (want, lowest) = clamp(&h);
            let mut block = vec![f64::NAN; d * d];
            prop_assert!(p
                .term_hessian_projected(0, &slots, &jet, &rest, &mut block)
                .is_some());
            let size = distance(&h, &vec![0.0; d * d]).max(f64::MIN_POSITIVE);
            let mut exact = vec![f64::NAN; d * d];
            prop_assert!(p.term_hessian(0, &slots, &jet, &rest, &mut exact).is_some());
            let exact_err = distance(&exact, &h);
            prop_assert!(
                exact_err <= 1e-12 * size * 10.0,
                "({j}, {k}): exact closed form off by {exact_err:e} of {size:e}"
            );
            let err = distance(&block, &want);
            prop_assert!(
                err <= 1e-12 * size * 10.0,
                "({j}, {k}): {err:e} of {size:e}"
            );
            let (_, lowest_got) = clamp(&block);
            prop_assert!(lowest_got >= -1e-12 * size, "not PSD: {lowest_got:e}");
            if lowest >= 0.0 {
                prop_assert!(distance(&block, &h) <= 1e-12 * size * 10.0);
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(128))]

    #[test]
    fn shear_projections_m2_n2(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>()) {
        shear_projection::<2, 2>(shape, s)?;
    }

    #[test]
    fn shear_projections_m2_n3(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>()) {
        shear_projection::<2, 3>(shape, s)?;
    }

    #[test]
    fn shear_projections_m3_n4(shape in proptest::sample::select(SHAPES.to_vec()), s in any::<u64>()) {
        shear_projection::<3, 4>(shape, s)?;
    }
}

/// At a zero slot the closed form is the zero block, as the unprojected block is there.
#[test]
fn the_projection_at_a_zero_slot_is_zero() {
    let jet = Jet::<f64, 2, 3>::zero();
    let mut rest = Jet::<f64, 2, 3>::zero();
    rest.d1[0] = [1.0, 0.0, 0.0];
    let mut block = vec![f64::NAN; 9];
    let p = Stretch::<f64, 2>::new([1.0, 1.0]);
    assert!(p
        .term_hessian_projected(0, &[0], &jet, &rest, &mut block)
        .is_some());
    assert!(block.iter().all(|x| *x == 0.0));
    let mut exact = vec![f64::NAN; 9];
    assert!(p.term_hessian(0, &[0], &jet, &rest, &mut exact).is_some());
    assert!(exact.iter().all(|x| *x == 0.0));
}

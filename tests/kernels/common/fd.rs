//! Finite-difference checks of generated fluxes against generated densities.
//!
//! Every entry of a flux (`r[i]`, `d1[j][i]`, `d2[j][k][i]`) is the partial derivative with
//! respect to that one jet entry, so each is checked by perturbing that entry alone
//! (`d2[j][k]` without its mirror `d2[k][j]`).

use super::jets::{entries, flux_entry, flux_slot_norm, jet_entry, jet_slot_norm, Entry};
use frechet::{Axis, Flux, Jet, Potential, Slot};
use proptest::test_runner::{Config, TestCaseError};

/// Relative tolerance of a flux entry against its finite difference.
pub const RELATIVE: f64 = 1e-6;
/// Safety factor on the estimate of the rounding error of a difference quotient (the largest
/// ratio of observed error to estimate, over many jets of every shape, is about 3).
const ROUNDING: f64 = 32.0;

/// The proptest configuration the numeric properties share: enough cases to meet every jet
/// shape many times, few enough that the suite stays fast. `PROPTEST_CASES` overrides the
/// count for a longer soak.
pub fn config(cases: u32) -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    }
}

/// Step for an entry: relative to the length of the slot it belongs to, so that a component
/// that happens to be near zero in a long vector is not perturbed by a relatively tiny step.
/// 1e-4 is a little below `ε^(1/5)`, the step that balances truncation (`h⁴`) and rounding
/// (`ε / h`) of the fourth-order stencil below when the flux is of the size of the density's
/// other derivatives; smaller keeps the truncation error below 1e-6 of a flux that is small
/// by cancellation (near the rest shape `R − S` is ~1e-7 of `R`).
pub fn step<const M: usize, const N: usize>(jet: &Jet<f64, M, N>, e: Entry) -> f64 {
    let x = *jet_entry(&mut jet.clone(), e);
    let scale = jet_slot_norm(jet, e).max(x.abs());
    if scale > 0.0 {
        1e-4 * scale
    } else {
        1e-4
    }
}

/// The fourth-order central difference of `f` in entry `e`, and the largest `|f|` it saw
/// (the size of the values whose rounding it divides by the step).
pub fn derivative<const M: usize, const N: usize>(
    f: &impl Fn(&Jet<f64, M, N>) -> f64,
    jet: &Jet<f64, M, N>,
    e: Entry,
    h: f64,
) -> (f64, f64) {
    let at = |dx: f64| {
        let mut j = *jet;
        *jet_entry(&mut j, e) += dx;
        f(&j)
    };
    let (p1, m1, p2, m2) = (at(h), at(-h), at(2.0 * h), at(-2.0 * h));
    let magnitude = [p1, m1, p2, m2, f(jet)]
        .iter()
        .fold(0.0f64, |a, x| a.max(x.abs()));
    ((8.0 * (p1 - m1) - (p2 - m2)) / (12.0 * h), magnitude)
}

/// Checks every entry of `flux` (the kernel's flux of `f` at `jet`; `grad` computes it at any
/// jet) against the finite difference of `f` at `jet`.
///
/// An entry passes when `|flux − fd| ≤ 1e-6 (|flux| + |flux slot|) + rounding`: relative to the
/// entry, or to the slot vector it belongs to where that entry is small by cancellation, plus
/// the rounding error of the difference quotient itself. That error is `ε · max|f| / h` for the
/// values of `f`, and `ε · |x| · |∂f/∂x| / h` for the rounding of intermediates of the size of
/// `x` (a norm of the slot): near a minimum the flux at `x` is tiny but the flux at `x ± h`,
/// where `f` is sampled, is not; so that term uses the flux at `x ± 2h`.
///
/// The first step is relative to the slot ([`step`]), which suits densities that vary on the
/// scale of the slot. Some vary on other scales: `ln(1 + |r|²)` at `|r| ~ 1e-6` holds an
/// intermediate of order one, so a step relative to `|r|` is lost in its rounding; and
/// `atan2(|v|, 1 + <v, w>)` with `|v|, |w| ~ 1e6` and `v ⟂ w` turns over on a scale of order
/// one. So where the first step misses, steps up to 1e-2 and down to 1e-6 of it are tried too
/// (by factors of ten) and the entry passes if one of them agrees to 1e-6 outright, with no
/// allowance for rounding: a wrong flux would need the difference quotient at one of those
/// steps to land within 1e-6 of the wrong value.
///
/// `summands` is the size of the values `f` sums (`Σ |term density|` for a whole density, 0
/// for one term): where they cancel, `f` rounds at their size and not at its own, so the first
/// step's rounding allowance takes the larger of the two.
pub fn check_flux<const M: usize, const N: usize>(
    what: &str,
    f: impl Fn(&Jet<f64, M, N>) -> f64,
    grad: impl Fn(&Jet<f64, M, N>) -> Flux<f64, M, N>,
    flux: &Flux<f64, M, N>,
    jet: &Jet<f64, M, N>,
    summands: f64,
) -> Result<(), TestCaseError> {
    for e in entries::<M, N>() {
        let g = flux_entry(flux, e);
        let nearby = |dx: f64| {
            let mut j = *jet;
            *jet_entry(&mut j, e) += dx;
            flux_entry(&grad(&j), e).abs()
        };
        let h0 = step(jet, e);
        let larger = (1..).map(|k| h0 * 10f64.powi(k)).take_while(|h| *h <= 1e-2);
        let smaller = (1..=6).map(|k| h0 * 10f64.powi(-k));
        // The closest miss, for the message: (|difference| / tolerance, fd, tolerance, step).
        let mut best = (f64::INFINITY, 0.0, 0.0, h0);
        let mut passed = false;
        for h in core::iter::once(h0).chain(larger).chain(smaller) {
            let (fd, magnitude) = derivative(&f, jet, e, h);
            let scale = jet_slot_norm(jet, e).max(h);
            // Only the first step is allowed its rounding error: at the others, to resolve what
            // it could not, the quotient must agree outright.
            let rounding = if h == h0 {
                ROUNDING
                    * f64::EPSILON
                    * (magnitude.max(summands) + scale * (nearby(2.0 * h) + nearby(-2.0 * h)))
                    / h
            } else {
                0.0
            };
            let tol = RELATIVE * (g.abs() + flux_slot_norm(flux, e)) + rounding;
            let miss = (g - fd).abs();
            if miss <= tol {
                passed = true;
                break;
            }
            if miss / tol < best.0 {
                best = (miss / tol, fd, tol, h);
            }
        }
        if !passed {
            let (_, fd, tol, h) = best;
            return Err(TestCaseError::fail(format!(
                "{what}: flux entry {e:?} is {g:e}, finite difference {fd:e} \
                 (|difference| {:e} > tolerance {tol:e}, step {h:e}; the closest of all steps)\n\
                 jet = {jet:?}\nflux = {flux:?}",
                (g - fd).abs()
            )));
        }
    }
    Ok(())
}

/// `Σ |entry e of a term's flux|` over every term and assignment of its outer indices: the
/// size of the values the whole flux's entry `e` sums, at which it rounds where they cancel.
pub fn flux_summands<P, const M: usize, const N: usize>(
    p: &P,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
    e: Entry,
) -> f64
where
    P: Potential<f64, M, N>,
{
    let mut sum = 0.0;
    for (term, info) in p.terms().iter().enumerate() {
        for index in info.assignments(M) {
            let mut flux = Flux::zero();
            p.term_flux(term, &index, jet, rest, &mut flux);
            sum += flux_entry(&flux, e).abs();
        }
    }
    sum
}

/// Relative closeness for two computations of one value that round differently.
pub fn close(a: f64, b: f64, scale: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (a.abs().max(b.abs()).max(scale)) || a == b
}

fn axis_matches(axis: Axis, index: &[usize], value: usize) -> bool {
    match axis {
        Axis::Index(i) if (i as usize) < index.len() => index[i as usize] == value,
        // An index bound inside the term ranges over every axis.
        Axis::Index(_) => true,
        Axis::Fixed(x) => x as usize == value,
    }
}

/// Whether `reads` (for this assignment of the outer indices) names the slot of entry `e`.
pub fn reads_entry(reads: &[Slot], index: &[usize], e: Entry) -> bool {
    reads.iter().any(|slot| match (*slot, e) {
        (Slot::Value, Entry::R(_)) => true,
        (Slot::D1(a), Entry::D1(j, _)) => axis_matches(a, index, j),
        (Slot::D2(a, b), Entry::D2(j, k, _)) => {
            axis_matches(a, index, j) && axis_matches(b, index, k)
        }
        _ => false,
    })
}

/// The full set of checks of one potential at one jet, in f64:
///
/// - the whole flux ([`Potential::flux`]) against finite differences of [`Potential::density`],
///   and its return value against the density;
/// - for every term and every assignment of its outer indices, [`Potential::term_flux`]
///   against finite differences of [`Potential::term_density`], its return value against the
///   term density, and every non-zero entry of it inside a slot the term declares it reads;
/// - the term fluxes summed equal the whole flux (kernels accumulate).
pub fn check_potential<P, const M: usize, const N: usize>(
    p: &P,
    jet: &Jet<f64, M, N>,
    rest: &Jet<f64, M, N>,
) -> Result<(), TestCaseError>
where
    P: Potential<f64, M, N>,
{
    let name = p.name();
    let mut whole = Flux::zero();
    let density = p.flux(jet, rest, &mut whole);
    let direct = p.density(jet, rest);
    let mut scale = 0.0;
    let mut summed = Flux::<f64, M, N>::zero();
    for (term, info) in p.terms().iter().enumerate() {
        for index in info.assignments(M) {
            let mut flux = Flux::zero();
            let td = p.term_flux(term, &index, jet, rest, &mut flux);
            let tdd = p.term_density(term, &index, jet, rest);
            scale += tdd.abs();
            let what = format!("{name}, term {term} `{}`, index {index:?}", info.source);
            if !close(td, tdd, 0.0, 1e-12) {
                return Err(TestCaseError::fail(format!(
                    "{what}: term_flux returned {td:e} but term_density is {tdd:e}"
                )));
            }
            for e in entries::<M, N>() {
                let g = flux_entry(&flux, e);
                if g != 0.0 && !reads_entry(info.reads, &index, e) {
                    return Err(TestCaseError::fail(format!(
                        "{what}: flux entry {e:?} is {g:e}, but the term reads only {:?}",
                        info.reads
                    )));
                }
            }
            check_flux(
                &what,
                |j| p.term_density(term, &index, j, rest),
                |j| {
                    let mut f = Flux::zero();
                    p.term_flux(term, &index, j, rest, &mut f);
                    f
                },
                &flux,
                jet,
                0.0,
            )?;
            p.term_flux(term, &index, jet, rest, &mut summed);
        }
    }
    if !close(density, direct, scale, 1e-12) {
        return Err(TestCaseError::fail(format!(
            "{name}: flux returned {density:e} but density is {direct:e}"
        )));
    }
    for e in entries::<M, N>() {
        let (a, b) = (flux_entry(&whole, e), flux_entry(&summed, e));
        if !close(a, b, 0.0, 1e-12) {
            return Err(TestCaseError::fail(format!(
                "{name}: whole flux entry {e:?} is {a:e}, the sum of its terms' {b:e}"
            )));
        }
    }
    check_flux(
        name,
        |j| p.density(j, rest),
        |j| {
            let mut f = Flux::zero();
            p.flux(j, rest, &mut f);
            f
        },
        &whole,
        jet,
        scale,
    )
}

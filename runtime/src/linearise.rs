//! The second variation of a density at one point for potentials that do not derive it:
//! central differences of their fluxes, the fallback of
//! [`Potential::term_flux_linear`](crate::Potential::term_flux_linear).

use crate::jet::{Flux, Jet};
use crate::potential::Potential;
use crate::real::Real;

/// The largest absolute entry of a jet's body slots.
fn body_max<T: Real, const M: usize, const N: usize>(jet: &Jet<T, M, N>) -> T {
    let mut m = T::ZERO;
    let mut see = |v: &[T; N]| v.iter().for_each(|x| m = m.max(x.abs()));
    see(&jet.r);
    jet.d1.iter().for_each(&mut see);
    jet.d2.iter().flatten().for_each(&mut see);
    m
}

/// `jet + h·dir` over the body slots (`q` and `t` are `jet`'s).
fn shifted<T: Real, const M: usize, const N: usize>(
    jet: &Jet<T, M, N>,
    dir: &Jet<T, M, N>,
    h: T,
) -> Jet<T, M, N> {
    let mut out = *jet;
    let add = |o: &mut [T; N], d: &[T; N]| o.iter_mut().zip(d).for_each(|(o, d)| *o += h * *d);
    add(&mut out.r, &dir.r);
    out.d1.iter_mut().zip(&dir.d1).for_each(|(o, d)| add(o, d));
    for (o, d) in out.d2.iter_mut().zip(&dir.d2) {
        o.iter_mut().zip(d).for_each(|(o, d)| add(o, d));
    }
    out
}

/// [`Potential::term_flux_linear`] by central differences of `term_flux`.
pub(crate) fn central_difference<P, T, const M: usize, const N: usize>(
    p: &P,
    term: usize,
    index: &[usize],
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    dir: &Jet<T, M, N>,
    dflux: &mut Flux<T, M, N>,
) -> T
where
    P: Potential<T, M, N> + ?Sized,
    T: Real,
{
    let size = body_max(dir);
    if size == T::ZERO || !size.is_finite() {
        return T::ZERO;
    }
    let h = T::EPSILON.powf(T::from_f64(1.0 / 3.0)) * (T::ONE + body_max(jet)) / size;
    let (mut plus, mut minus) = (Flux::zero(), Flux::zero());
    let up = p.term_flux(term, index, &shifted(jet, dir, h), rest, &mut plus);
    let down = p.term_flux(term, index, &shifted(jet, dir, -h), rest, &mut minus);
    let inv = T::ONE / (h + h);
    let diff = |o: &mut [T; N], a: &[T; N], b: &[T; N]| {
        for c in 0..N {
            o[c] += (a[c] - b[c]) * inv;
        }
    };
    diff(&mut dflux.r, &plus.r, &minus.r);
    for j in 0..M {
        diff(&mut dflux.d1[j], &plus.d1[j], &minus.d1[j]);
        for k in 0..M {
            diff(&mut dflux.d2[j][k], &plus.d2[j][k], &minus.d2[j][k]);
        }
    }
    (up - down) * inv
}

//! The built-in potentials instantiate for every (M, N) a body might have, in f64 and f32, and
//! give finite densities and fluxes.

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Flux, Jet, Potential, Real};

/// A jet with every entry distinct and of order one.
fn jet<T: Real, const M: usize, const N: usize>(phase: f64) -> Jet<T, M, N> {
    let mut n = 0.0;
    let mut next = || {
        n += 1.0;
        T::from_f64((phase + 0.7 * n).sin())
    };
    let mut jet = Jet::zero();
    jet.t = next();
    jet.q = core::array::from_fn(|_| next());
    jet.r = core::array::from_fn(|_| next());
    jet.d1 = core::array::from_fn(|_| core::array::from_fn(|_| next()));
    jet.d2 = core::array::from_fn(|_| core::array::from_fn(|_| core::array::from_fn(|_| next())));
    jet
}

fn finite<T: Real, const M: usize, const N: usize>(flux: &Flux<T, M, N>) -> bool {
    flux.r.iter().all(|x| x.is_finite())
        && flux.d1.iter().flatten().all(|x| x.is_finite())
        && flux.d2.iter().flatten().flatten().all(|x| x.is_finite())
}

fn exercise<T: Real, const M: usize, const N: usize>(p: &impl Potential<T, M, N>) {
    let (body, rest) = (jet::<T, M, N>(0.3), jet::<T, M, N>(1.9));
    let mut flux = Flux::zero();
    let density = p.flux(&body, &rest, &mut flux);
    assert!(density.is_finite(), "{}: density {density}", p.name());
    assert!(p.density(&body, &rest).is_finite(), "{}", p.name());
    assert!(finite(&flux), "{}: {flux:?}", p.name());
    assert!(
        flux != Flux::zero(),
        "{}: a bent, stretched, sheared jet has a flux",
        p.name()
    );
    assert!(p.check_coefficients().is_ok(), "{}", p.name());
    assert!(!p.terms().is_empty());
    assert!(!p.euler_lagrange().is_empty() && !p.euler_lagrange_latex().is_empty());
}

fn builtins<T: Real, const M: usize, const N: usize>() {
    exercise::<T, M, N>(&Bending::<T, M>::new([T::ONE; M]));
    exercise::<T, M, N>(&Stretch::<T, M>::new([T::TWO; M]));
    // Shear needs two axes to have any term; with one it is zero, but must still build.
    let shear = Shear::<T, M>::new([[T::HALF; M]; M]);
    if M > 1 {
        exercise::<T, M, N>(&shear);
    } else {
        let mut flux = Flux::zero();
        let density = shear.flux(&jet::<T, M, N>(0.3), &jet(1.9), &mut flux);
        assert!(density == T::ZERO && flux == Flux::zero());
    }
}

fn main() {
    builtins::<f64, 1, 2>();
    builtins::<f64, 1, 3>();
    builtins::<f64, 2, 3>();
    builtins::<f64, 2, 4>();
    builtins::<f64, 3, 3>();
    builtins::<f64, 3, 5>();
    builtins::<f32, 1, 2>();
    builtins::<f32, 1, 3>();
    builtins::<f32, 2, 3>();
    builtins::<f32, 2, 4>();
    builtins::<f32, 3, 3>();
    builtins::<f32, 3, 5>();
}

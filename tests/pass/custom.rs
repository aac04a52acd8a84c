//! Custom potentials: every coefficient kind, doc comments, visibility, several declarations
//! in one invocation, used for every (M, N) a body might have, in f64 and f32.

use frechet::{Field, Flux, Jet, Potential, Real};

frechet::potential! {
    /// Uses every coefficient kind and most of the language.
    pub struct Everything {
        /// A scalar.
        a: scalar,
        /// One per axis.
        b: per_axis,
        /// One per pair of axes.
        c: per_pair,
        /// A field over Q.
        w: field,
    }
    density = sum(j) b[j] * (|d(r, j)| - |d(s, j)|)^2
        + sum(j, k != j) c[j][k] * <d(r, j, k), d(r, k, j)>
        + a * |sum(j) d(r, j, j)|^2
        + w * exp(-<q, q>) * |r - s|^2 * (1 + t^2)
        + a * atan2(|d(r, 0)|, 1 + <d(r, 0), d(s, 0)>)
        + sqrt(1 + r[1]^2) - ln(2 + cos(r[0]));

    /// A private potential declared next to it.
    struct Quiet {
        k: scalar,
    }
    density = k * |r|^2;

    /// Named like the generated block kernel's type parameters (`S`, `W`, `F`).
    struct S {
        w: scalar,
    }
    density = w * sum(j) |d(r, j)|^2;

    struct W {
        f: per_axis,
    }
    density = sum(j) f[j] * (|d(r, j)| - |d(s, j)|)^2;

    struct F {
        k: scalar,
    }
    density = k * sum(j) |d(r, j, j)|^2;
}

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
    assert!(p.density(&body, &rest).is_finite());
    assert!(finite(&flux), "{}: {flux:?}", p.name());
    assert!(flux != Flux::zero());
    assert!(p.check_coefficients().is_ok());
}

fn custom<T: Real, const M: usize, const N: usize>() {
    let p = Everything::<T, M>::new(
        T::ONE,
        [T::TWO; M],
        [[T::HALF; M]; M],
        Field::new(|q: &[T; M]| T::ONE + q[0] * q[0]),
    );
    // The coefficients are public fields, in declaration order.
    let _: (T, [T; M], [[T; M]; M]) = (p.a, p.b, p.c);
    assert_eq!(p.w.at(&[T::ZERO; M]), T::ONE);
    exercise::<T, M, N>(&p);
    assert_eq!(Potential::<T, M, N>::name(&p), "Everything");
    assert_eq!(Potential::<T, M, N>::terms(&p).len(), 7);
    exercise::<T, M, N>(&Quiet::<T, M>::new(T::from_f64(3.0)));
    exercise::<T, M, N>(&S::<T, M>::new(T::ONE));
    exercise::<T, M, N>(&W::<T, M>::new([T::ONE; M]));
    exercise::<T, M, N>(&F::<T, M>::new(T::ONE));
}

fn main() {
    custom::<f64, 1, 2>();
    custom::<f64, 1, 3>();
    custom::<f64, 2, 3>();
    custom::<f64, 2, 4>();
    custom::<f64, 3, 3>();
    custom::<f64, 3, 5>();
    custom::<f32, 1, 2>();
    custom::<f32, 1, 3>();
    custom::<f32, 2, 3>();
    custom::<f32, 2, 4>();
    custom::<f32, 3, 3>();
    custom::<f32, 3, 5>();
}

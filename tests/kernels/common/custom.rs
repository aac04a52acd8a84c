//! Densities that exercise the language beyond the built-ins: nested and inner sums, terms in
//! the value and in `q` and `t`, the scalar functions, field and per-pair coefficients, mixed
//! second derivatives, relations between indices, fixed axes, several terms.

use super::jets::{coefficient, per_axis, per_pair, Rng};
use frechet::Field;

// Several declarations in one invocation.
frechet::potential! {
    /// A membrane in the full metric: every ordered pair of axes, the diagonal included.
    pub struct Membrane {
        c: scalar,
    }
    density = sum(j) sum(k) c * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;

    /// Bending by the Laplacian: one term whose sum runs inside the kernel.
    pub struct LaplacianBending {
        c: scalar,
    }
    density = c * |sum(j) d(r, j, j)|^2;

    /// A well around the rest shape that fades with `q`, and a time-dependent push along the
    /// first component.
    pub struct Attractor {
        k: scalar,
        g: scalar,
    }
    density = k * exp(-<q, q>) * |r - s|^2 + g * cos(t) * r[0];
}

frechet::potential! {
    /// The angle between the first derivative and a shifted rest direction, and a smooth
    /// length penalty.
    pub struct Opening {
        a: scalar,
        b: scalar,
    }
    density = a * atan2(|d(r, 0)|, 1 + <d(r, 0), d(s, 0)>)
        + b * sqrt(1 + |d(r, 0)|^2) * exp(-|d(r, 0) - d(s, 0)|^2);
}

frechet::potential! {
    /// Stretch towards the rest shape with a stiffness that varies over Q.
    pub struct Graded {
        w: field,
    }
    density = sum(j) w * |d(r, j) - d(s, j)|^2;
}

frechet::potential! {
    /// Twist: mixed second derivatives, over ordered pairs and over `k < j`.
    pub struct Twist {
        c: per_pair,
    }
    density = sum(j, k != j) c[j][k] * (|d(r, j, k)| - |d(s, j, k)|)^2
        + sum(j, k < j) c[j][k] * <d(r, j, k), d(r, k)>^2;
}

frechet::potential! {
    /// Several terms, a fixed axis, the value with derivatives, powers, quotients, `ln` and
    /// `tanh`.
    pub struct Assorted {
        a: scalar,
        b: scalar,
        e: per_axis,
    }
    density = a * |d(r, 0)|^2
        - b * <r, d(r, 0, 0)>
        + sum(j) e[j] * (r[1] - s[1])^2 * |d(r, j)|^2
        + a * ln(1 + |r|^2)
        + b * |d(r, 0)|^2 / (1 + <r, r>)
        + a * (1 + |d(r, 0)|^2)^1.5
        + b * tanh(<d(r, 0), d(s, 0)>) * t;
}

pub fn membrane<const M: usize>(rng: &mut Rng) -> Membrane<f64, M> {
    Membrane::new(coefficient(rng))
}

pub fn laplacian_bending<const M: usize>(rng: &mut Rng) -> LaplacianBending<f64, M> {
    LaplacianBending::new(coefficient(rng))
}

pub fn attractor<const M: usize>(rng: &mut Rng) -> Attractor<f64, M> {
    Attractor::new(coefficient(rng), coefficient(rng))
}

pub fn opening<const M: usize>(rng: &mut Rng) -> Opening<f64, M> {
    Opening::new(coefficient(rng), coefficient(rng))
}

pub fn graded<const M: usize>(rng: &mut Rng) -> Graded<f64, M> {
    let base = coefficient(rng);
    Graded::new(Field::new(move |q: &[f64; M]| {
        base * (1.0 + q.iter().map(|x| x * x).sum::<f64>())
    }))
}

pub fn twist<const M: usize>(rng: &mut Rng) -> Twist<f64, M> {
    Twist::new(per_pair(rng))
}

pub fn assorted<const M: usize>(rng: &mut Rng) -> Assorted<f64, M> {
    Assorted::new(coefficient(rng), coefficient(rng), per_axis(rng))
}

frechet::potential! {
    /// Every non-smooth point the conventions cover: `abs` at 0, `sqrt` at 0, a norm at 0.
    pub struct Kinks {
        a: scalar,
        b: scalar,
    }
    density = a * abs(r[0] - s[0])
        + b * sqrt(<d(r, 0), d(r, 0)>)
        + b * |r - s| * |d(r, 0, 0)|;
}

pub fn kinks<const M: usize>(rng: &mut Rng) -> Kinks<f64, M> {
    Kinks::new(coefficient(rng), coefficient(rng))
}

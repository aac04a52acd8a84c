//! Continuum consistency of the macro-generated built-ins: the discrete force per node volume
//! converges to `-δE/δr` of the model's eqs. (16), (21), (26) at interior nodes, at second
//! order, for a smooth body and a smooth rest shape that are not arc-length parametrised, in
//! R^3 and R^4. The reference `δE/δr` is the runtime tests' closed form, evaluated with nested
//! dual numbers (exact derivatives), not finite differences.
//!
//! Run with `--nocapture` to see the convergence tables.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::reference::{bending_el, convergence, d1, d2, norm, rest, shear_el, stretch_el};
use frechet::potentials::{Bending, Shear, Stretch};

/// The rest shape is not arc-length parametrised: `|∂_j s|` and `|∂²_j s|` vary over Q and
/// differ from 1 and 0.
fn rest_is_not_arc_length<const N: usize>() {
    for j in 0..2 {
        let l: Vec<f64> = [[0.3, 0.3], [0.7, 0.6], [0.5, 0.5]]
            .iter()
            .map(|&q| norm(d1(rest::<_, N>, q, j)))
            .collect();
        assert!(
            (l[0] - l[1]).abs() > 1e-2 && (l[2] - 1.0).abs() > 1e-2,
            "|d_{j} s| = {l:?}"
        );
        let k = norm(d2(rest::<_, N>, [0.5, 0.5], j));
        assert!(k > 1e-2, "|d_{j}{j} s| = {k}");
    }
}

fn all<const N: usize>(phase: f64) {
    rest_is_not_arc_length::<N>();
    let c1 = [0.8, 1.3];
    let c2 = [[0.0, 0.7], [0.7, 0.0]];
    convergence::<N, _>(
        "stretch (21)",
        ", generated",
        Stretch::new(c1),
        &|q| stretch_el(q, c1, phase),
        phase,
    );
    convergence::<N, _>(
        "shear (26)",
        ", generated",
        Shear::new(c2),
        &|q| shear_el(q, c2, phase),
        phase,
    );
    convergence::<N, _>(
        "bending (16)",
        ", generated",
        Bending::new(c1),
        &|q| bending_el(q, c1, phase),
        phase,
    );
}

#[test]
fn generated_converges_in_r3() {
    all::<3>(0.2);
}

#[test]
fn generated_converges_in_r4() {
    all::<4>(0.7);
}

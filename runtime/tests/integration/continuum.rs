//! Continuum consistency: the discrete force per node volume converges to `-δE/δr` of the
//! model's eqs. (16), (21), (26) at interior nodes, at second order, for a smooth body and a
//! smooth rest shape that are not arc-length parametrised, in R^3 and R^4.
//!
//! The reference `δE/δr` is evaluated from the closed-form body with nested forward-mode dual
//! numbers (exact derivatives up to fourth order), not with finite differences.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::*;
use crate::reference::*;

fn all<const N: usize>(phase: f64) {
    let c1 = [0.8, 1.3];
    let c2 = [[0.0, 0.7], [0.7, 0.0]];
    convergence::<N, _>(
        "stretch (21)",
        "",
        Stretch { c: c1 },
        &|q| stretch_el(q, c1, phase),
        phase,
    );
    convergence::<N, _>(
        "shear (26)",
        "",
        Shear { c: c2 },
        &|q| shear_el(q, c2, phase),
        phase,
    );
    convergence::<N, _>(
        "bending (16)",
        "",
        Bending { c: c1 },
        &|q| bending_el(q, c1, phase),
        phase,
    );
}

#[test]
fn converges_in_r3() {
    all::<3>(0.2);
}

#[test]
fn converges_in_r4() {
    all::<4>(0.7);
}

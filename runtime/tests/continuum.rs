//! Continuum consistency: the discrete force per node volume converges to `-δE/δr` of the
//! model's eqs. (16), (21), (26) at interior nodes, at second order, for a smooth body and a
//! smooth rest shape that are not arc-length parametrised, in R^3 and R^4.
//!
//! The reference `δE/δr` is evaluated from the closed-form body with nested forward-mode dual
//! numbers (exact derivatives up to fourth order), not with finite differences.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

mod common;
mod reference;

use common::*;
use frechet_runtime::{Assembly, Grid, Potential};
use reference::*;

/// Max over interior nodes of `|F / V + δE/δr|`, on an `n × n`-cell grid over [0, 1]².
fn error<const N: usize, P: Potential<f64, 2, N> + 'static>(
    n: usize,
    potential: P,
    el: &dyn Fn([f64; 2]) -> [f64; N],
    phase: f64,
) -> f64 {
    let grid = Grid::from_box([0.0; 2], [1.0; 2], [n, n]).unwrap();
    let s: Vec<[f64; N]> = (0..grid.len()).map(|i| rest(grid.q(i))).collect();
    let x: Vec<[f64; N]> = (0..grid.len()).map(|i| body(grid.q(i), phase)).collect();
    let asm = Assembly::new(&grid, potential, &s).unwrap();
    let mut f = vec![[0.0; N]; grid.len()];
    asm.force(&x, 0.0, &mut f).unwrap();
    let vol = grid.node_volumes();
    let mut worst = 0.0f64;
    for i in grid.nodes() {
        let q = grid.q(i);
        if q.iter().any(|&c| !(0.3 - 1e-9..=0.7 + 1e-9).contains(&c)) {
            continue;
        }
        let e = el(q);
        for d in 0..N {
            worst = worst.max((f[i][d] / vol[i] + e[d]).abs());
        }
    }
    worst
}

fn convergence<const N: usize, P: Potential<f64, 2, N> + Clone + 'static>(
    name: &str,
    potential: P,
    el: &dyn Fn([f64; 2]) -> [f64; N],
    phase: f64,
) {
    let scale = {
        let e = el([0.5, 0.5]);
        e.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    };
    assert!(
        scale > 0.1,
        "{name}: the test body must be far from equilibrium"
    );
    use std::fmt::Write;
    let mut table = format!("{name} in R^{N} (|δE/δr| at centre = {scale:.3}):\n");
    let _ = writeln!(table, "  {:>8} {:>12} {:>7}", "h", "max error", "order");
    let mut last: Option<(f64, f64)> = None;
    let mut orders = Vec::new();
    for n in [20, 40, 80] {
        let h = 1.0 / n as f64;
        let e = error(n, potential.clone(), el, phase);
        let order = last.map(|(h0, e0)| (e0 / e).ln() / (h0 / h).ln());
        match order {
            Some(o) => writeln!(table, "  {h:>8.4} {e:>12.4e} {o:>7.3}"),
            None => writeln!(table, "  {h:>8.4} {e:>12.4e} {:>7}", "-"),
        }
        .unwrap();
        orders.extend(order);
        last = Some((h, e));
    }
    print!("{table}");
    assert!(last.unwrap().1 < 0.01 * scale, "{name}: error too large");
    for o in orders {
        assert!(o >= 1.9, "{name}: observed order {o} < 1.9");
    }
}

fn all<const N: usize>(phase: f64) {
    let c1 = [0.8, 1.3];
    let c2 = [[0.0, 0.7], [0.7, 0.0]];
    convergence::<N, _>(
        "stretch (21)",
        Stretch { c: c1 },
        &|q| stretch_el(q, c1, phase),
        phase,
    );
    convergence::<N, _>(
        "shear (26)",
        Shear { c: c2 },
        &|q| shear_el(q, c2, phase),
        phase,
    );
    convergence::<N, _>(
        "bending (16)",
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

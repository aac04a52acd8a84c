//! Continuum consistency of the macro-generated built-ins: the discrete force per node volume
//! converges to `-δE/δr` of the model's eqs. (16), (21), (26) at interior nodes, at second
//! order, for a smooth body and a smooth rest shape that are not arc-length parametrised, in
//! R^3 and R^4. The reference `δE/δr` is the runtime tests' closed form, evaluated with nested
//! dual numbers (exact derivatives), not finite differences.
//!
//! Run with `--nocapture` to see the convergence tables.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

#[path = "../runtime/tests/reference/mod.rs"]
mod reference;

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Assembly, Grid, Potential};
use reference::{bending_el, body, d1, d2, norm, rest, shear_el, stretch_el};

/// Max over the interior nodes in `[0.3, 0.7]^2` of `|F / V + δE/δr|`, on an `n × n`-cell
/// grid over `[0, 1]^2`.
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
    let scale = el([0.5, 0.5]).iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.1, "{name}: the body must be far from equilibrium");
    // One `print!` per table, so tables of tests running in parallel do not interleave.
    let mut table = format!("{name} in R^{N}, generated (|δE/δr| at centre = {scale:.3}):\n");
    table += &format!("  {:>8} {:>12} {:>7}\n", "h", "max error", "order");
    let mut last: Option<(f64, f64)> = None;
    let mut orders = Vec::new();
    for n in [20, 40, 80] {
        let h = 1.0 / n as f64;
        let e = error(n, potential.clone(), el, phase);
        match last {
            Some((h0, e0)) => {
                let order = (e0 / e).ln() / (h0 / h).ln();
                table += &format!("  {h:>8.4} {e:>12.4e} {order:>7.3}\n");
                orders.push(order);
            }
            None => table += &format!("  {h:>8.4} {e:>12.4e} {:>7}\n", "-"),
        }
        last = Some((h, e));
    }
    print!("{table}");
    assert!(last.unwrap().1 < 0.01 * scale, "{name}: error too large");
    for o in orders {
        assert!(o >= 1.9, "{name}: observed order {o} < 1.9");
    }
}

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
        Stretch::new(c1),
        &|q| stretch_el(q, c1, phase),
        phase,
    );
    convergence::<N, _>(
        "shear (26)",
        Shear::new(c2),
        &|q| shear_el(q, c2, phase),
        phase,
    );
    convergence::<N, _>(
        "bending (16)",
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

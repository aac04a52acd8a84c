//! The analytic reference for continuum consistency: the model's Euler–Lagrange operators
//! (16), (21), (26) evaluated on a closed-form body and rest shape over Q = [0, 1]^2 with nested
//! forward-mode dual numbers (exact derivatives up to fourth order), not finite differences.
//!
//! The body and the rest shape are smooth and not arc-length parametrised.

#![allow(dead_code, clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Sub};

use frechet_runtime::{Assembly, Grid, Potential};

/// A scalar that supports what the test bodies use.
pub trait Num:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn c(x: f64) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn exp(self) -> Self;
    fn sqrt(self) -> Self;
}

impl Num for f64 {
    fn c(x: f64) -> Self {
        x
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
}

/// `v + d ε` with `ε² = 0`.
#[derive(Clone, Copy, Debug)]
pub struct D<S> {
    pub v: S,
    pub d: S,
}

impl<S: Num> Add for D<S> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        D {
            v: self.v + o.v,
            d: self.d + o.d,
        }
    }
}
impl<S: Num> Sub for D<S> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        D {
            v: self.v - o.v,
            d: self.d - o.d,
        }
    }
}
impl<S: Num> Mul for D<S> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        D {
            v: self.v * o.v,
            d: self.d * o.v + self.v * o.d,
        }
    }
}
impl<S: Num> Div for D<S> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        D {
            v: self.v / o.v,
            d: (self.d * o.v - self.v * o.d) / (o.v * o.v),
        }
    }
}
impl<S: Num> Neg for D<S> {
    type Output = Self;
    fn neg(self) -> Self {
        D {
            v: -self.v,
            d: -self.d,
        }
    }
}
impl<S: Num> Num for D<S> {
    fn c(x: f64) -> Self {
        D {
            v: S::c(x),
            d: S::c(0.0),
        }
    }
    fn sin(self) -> Self {
        D {
            v: self.v.sin(),
            d: self.d * self.v.cos(),
        }
    }
    fn cos(self) -> Self {
        D {
            v: self.v.cos(),
            d: -(self.d * self.v.sin()),
        }
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        D {
            v: e,
            d: self.d * e,
        }
    }
    fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        D {
            v: r,
            d: self.d / (S::c(2.0) * r),
        }
    }
}

pub fn var<S: Num>(x: S) -> D<S> {
    D { v: x, d: S::c(1.0) }
}
pub fn lift<S: Num>(x: S) -> D<S> {
    D { v: x, d: S::c(0.0) }
}

/// A smooth body: curved along both axes (so no second derivative vanishes), stretched and
/// sheared, in R^N.
pub fn body<S: Num, const N: usize>(q: [S; 2], phase: f64) -> [S; N] {
    let (u, v) = (q[0], q[1]);
    let k = S::c;
    let mut r = [k(0.0); N];
    r[0] = u * k(1.1) + (v * k(1.3) + k(phase)).sin() * k(0.12);
    r[1] = v * k(0.9) + (u * k(0.8)).sin() * k(0.1) + u * v * k(0.05);
    r[2] = (u * u * k(0.6) + v * v * k(0.4)) + (u * k(0.7) - v * k(0.3) + k(phase)).exp() * k(0.05);
    if N > 3 {
        r[3] = (u * k(1.7) + v * k(0.6) + k(phase)).cos() * k(0.2) + u * v * k(0.3);
    }
    r
}

pub fn rest<S: Num, const N: usize>(q: [S; 2]) -> [S; N] {
    let (u, v) = (q[0], q[1]);
    let k = S::c;
    let mut s = [k(0.0); N];
    s[0] = u + (v * k(0.5)).sin() * k(0.05);
    s[1] = v * k(1.05) + u * v * k(0.04);
    s[2] = u * u * k(0.3) + v * v * k(0.5) + u * k(0.1);
    if N > 3 {
        s[3] = (u * k(0.9) - v * k(0.4)).sin() * k(0.15);
    }
    s
}

/// `∂_j f(q)` for `f` evaluated on duals.
pub fn d1<S: Num, const N: usize>(
    f: impl Fn([D<S>; 2]) -> [D<S>; N],
    q: [S; 2],
    j: usize,
) -> [S; N] {
    let mut qd = q.map(lift);
    qd[j] = var(q[j]);
    f(qd).map(|x| x.d)
}

/// `∂²_j f(q)`.
pub fn d2<S: Num, const N: usize>(
    f: impl Fn([D<D<S>>; 2]) -> [D<D<S>>; N],
    q: [S; 2],
    j: usize,
) -> [S; N] {
    let mut qd = q.map(|x| lift(lift(x)));
    qd[j] = D {
        v: var(q[j]),
        d: lift(S::c(1.0)),
    };
    f(qd).map(|x| x.d.d)
}

pub fn norm<S: Num, const N: usize>(v: [S; N]) -> S {
    let mut s = S::c(0.0);
    for x in v {
        s = s + x * x;
    }
    s.sqrt()
}

pub fn dot<S: Num, const N: usize>(a: [S; N], b: [S; N]) -> S {
    let mut s = S::c(0.0);
    for i in 0..N {
        s = s + a[i] * b[i];
    }
    s
}

/// (21): `-2 Σ_j ∂_j { c_j (1 - S_len_j / R_len_j) ∂_j r }`.
pub fn stretch_el<const N: usize>(q: [f64; 2], c: [f64; 2], phase: f64) -> [f64; N] {
    let mut out = [0.0; N];
    for j in 0..2 {
        let mut qd = q.map(lift);
        qd[j] = var(q[j]);
        let rj: [D<f64>; N] = d1(|p| body(p, phase), qd, j);
        let sj: [D<f64>; N] = d1(rest, qd, j);
        let g = D::c(c[j]) * (D::c(1.0) - norm(sj) / norm(rj));
        for i in 0..N {
            out[i] += -2.0 * (g * rj[i]).d;
        }
    }
    out
}

/// (26): `-4 Σ_j Σ_{k≠j} ∂_k { c_jk (R_pro_jk - S_pro_jk) ∂_j r }`.
pub fn shear_el<const N: usize>(q: [f64; 2], c: [[f64; 2]; 2], phase: f64) -> [f64; N] {
    let mut out = [0.0; N];
    for j in 0..2 {
        for k in 0..2 {
            if k == j {
                continue;
            }
            let mut qd = q.map(lift);
            qd[k] = var(q[k]);
            let rj: [D<f64>; N] = d1(|p| body(p, phase), qd, j);
            let rk: [D<f64>; N] = d1(|p| body(p, phase), qd, k);
            let sj: [D<f64>; N] = d1(rest, qd, j);
            let sk: [D<f64>; N] = d1(rest, qd, k);
            let g = D::c(c[j][k]) * (dot(rj, rk) - dot(sj, sk));
            for i in 0..N {
                out[i] += -4.0 * (g * rj[i]).d;
            }
        }
    }
    out
}

/// (16): `2 Σ_j ∂²_j { c_j (1 - S_curv_j / R_curv_j) ∂²_j r }`.
pub fn bending_el<const N: usize>(q: [f64; 2], c: [f64; 2], phase: f64) -> [f64; N] {
    let mut out = [0.0; N];
    for j in 0..2 {
        let mut qd = q.map(|x| lift(lift(x)));
        qd[j] = D {
            v: var(q[j]),
            d: lift(1.0),
        };
        let rjj: [D<D<f64>>; N] = d2(|p| body(p, phase), qd, j);
        let sjj: [D<D<f64>>; N] = d2(rest, qd, j);
        let g = D::c(c[j]) * (D::c(1.0) - norm(sjj) / norm(rjj));
        for i in 0..N {
            out[i] += 2.0 * (g * rjj[i]).d.d;
        }
    }
    out
}

/// Max over the interior nodes in `[0.3, 0.7]^2` of `|F / V + δE/δr|`, on an `n × n`-cell
/// grid over `[0, 1]^2`.
pub fn error<const N: usize, P: Potential<f64, 2, N> + 'static>(
    n: usize,
    potential: P,
    el: &dyn Fn([f64; 2]) -> [f64; N],
    phase: f64,
) -> f64 {
    let grid = Grid::from_box_cells([0.0; 2], [1.0; 2], [n, n]).unwrap();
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

/// Asserts that [`error`] falls below 1% of `|δE/δr|` at the centre on the finest grid and
/// converges at order 1.9 or better over `h = 1/20, 1/40, 1/80`, and prints the table (its
/// title is `name` in `R^N`, followed by `tag`).
pub fn convergence<const N: usize, P: Potential<f64, 2, N> + Clone + 'static>(
    name: &str,
    tag: &str,
    potential: P,
    el: &dyn Fn([f64; 2]) -> [f64; N],
    phase: f64,
) {
    let scale = el([0.5, 0.5]).iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        scale > 0.1,
        "{name}: the test body must be far from equilibrium"
    );
    // One `print!` per table, so tables of tests running in parallel do not interleave.
    let mut table = format!("{name} in R^{N}{tag} (|δE/δr| at centre = {scale:.3}):\n");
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

//! Terms over ordered pairs `sum(j, k != j)` whose body is symmetric in `j ↔ k` but for a
//! coefficient are evaluated once per unordered pair (`TERMS` lists them with `k > j`); the
//! density is still the one declared: here it is summed over the ordered pairs by hand, from
//! the jet, and compared with the kernels' on random jets, with unrelated `c[j][k]` and
//! `c[k][j]`, a sign, and a wholly symmetric body. Terms that are not symmetric stay as written.

// Pair loops index several arrays at once, as the formulas do.
#![allow(clippy::needless_range_loop)]

use crate::common::jets::{jet_pair, per_pair, Rng, SHAPES};
use frechet::{Jet, Potential, Relation, TermInfo};

frechet::potential! {
    /// A coefficient times a symmetric body, with a scalar factor and a sign.
    pub struct Coupled {
        c: per_pair,
        w: scalar,
    }
    density = -sum(j, k != j) w * c[j][k] * <d(r, j), d(r, k)>^2 * (1 + |r|^2);

    /// A wholly symmetric body (no coefficient that tells the orders apart).
    pub struct Even {
        w: scalar,
    }
    density = sum(j, k != j) w * |d(r, j) + d(r, k)|^2;

    /// Not symmetric: `d(r, j, j)` against `d(r, k)`.
    pub struct Lopsided {
        c: per_pair,
    }
    density = sum(j, k != j) c[j][k] * <d(r, j, j), d(r, k)>^2;
}

fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    (0..N).map(|i| a[i] * b[i]).sum()
}

fn coupled_by_hand<const M: usize, const N: usize>(
    c: &[[f64; M]; M],
    w: f64,
    jet: &Jet<f64, M, N>,
) -> (f64, f64) {
    let (mut total, mut scale) = (0.0, 0.0);
    for j in 0..M {
        for k in 0..M {
            if k != j {
                let p = dot(&jet.d1[j], &jet.d1[k]);
                let term = w * c[j][k] * p * p * (1.0 + dot(&jet.r, &jet.r));
                total -= term;
                scale += term.abs();
            }
        }
    }
    (total, scale)
}

fn even_by_hand<const M: usize, const N: usize>(w: f64, jet: &Jet<f64, M, N>) -> (f64, f64) {
    let mut total = 0.0;
    for j in 0..M {
        for k in 0..M {
            if k != j {
                let d: [f64; N] = std::array::from_fn(|i| jet.d1[j][i] + jet.d1[k][i]);
                total += w * dot(&d, &d);
            }
        }
    }
    (total, total.abs())
}

fn lopsided_by_hand<const M: usize, const N: usize>(
    c: &[[f64; M]; M],
    jet: &Jet<f64, M, N>,
) -> (f64, f64) {
    let mut total = 0.0;
    for j in 0..M {
        for k in 0..M {
            if k != j {
                let p = dot(&jet.d2[j][j], &jet.d1[k]);
                total += c[j][k] * p * p;
            }
        }
    }
    (total, total.abs())
}

/// The relations of the first term's constraints.
fn relations(terms: &[TermInfo]) -> Vec<Relation> {
    terms[0].constraints.iter().map(|c| c.relation).collect()
}

fn close(what: &str, got: f64, (want, scale): (f64, f64)) {
    assert!(
        (got - want).abs() <= 1e-12 * scale,
        "{what}: kernels {got:e}, ordered pairs by hand {want:e}"
    );
}

fn suite<const M: usize, const N: usize>(seed: u64) {
    let mut rng = Rng::new(seed);
    let c = per_pair::<M>(&mut rng);
    let w = 0.75;
    let coupled = Coupled::<f64, M>::new(c, w);
    let even = Even::<f64, M>::new(w);
    let lopsided = Lopsided::<f64, M>::new(c);
    assert_eq!(relations(Coupled::<f64, M>::TERMS), vec![Relation::Gt]);
    assert_eq!(relations(Even::<f64, M>::TERMS), vec![Relation::Gt]);
    assert_eq!(relations(Lopsided::<f64, M>::TERMS), vec![Relation::Ne]);
    assert!(Coupled::<f64, M>::TERMS[0].source.contains("k != j"));
    for i in 0..24u64 {
        let (jet, rest) = jet_pair::<M, N>(SHAPES[i as usize % SHAPES.len()], seed * 100 + i);
        close(
            "coupled",
            Potential::<f64, M, N>::density(&coupled, &jet, &rest),
            coupled_by_hand(&c, w, &jet),
        );
        close(
            "even",
            Potential::<f64, M, N>::density(&even, &jet, &rest),
            even_by_hand(w, &jet),
        );
        close(
            "lopsided",
            Potential::<f64, M, N>::density(&lopsided, &jet, &rest),
            lopsided_by_hand(&c, &jet),
        );
    }
}

#[test]
fn merged_terms_keep_the_declared_density() {
    suite::<2, 3>(1);
    suite::<3, 3>(2);
    suite::<3, 4>(3);
    suite::<1, 2>(4);
}

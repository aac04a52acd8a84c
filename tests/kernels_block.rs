//! Block kernels against the per-site kernels: for every term and assignment of its outer
//! indices that a generated potential offers `term_flux_block` for, a block of random sites
//! gives bitwise the same fluxes as `term_flux` site by site and the same density as their
//! sum in site order; terms with inner sums or reading `q` or `t` are not offered.

mod common;

use common::custom::{assorted, attractor, graded, laplacian_bending, membrane, opening, twist};
use common::jets::{jet_pair, Rng, SHAPES};
use common::{bending, shear, stretch};
use frechet::{Axis, Flux, Jet, Potential, Slot};

fn axis(a: Axis, index: &[usize]) -> usize {
    match a {
        Axis::Fixed(x) => x as usize,
        Axis::Index(i) => index[i as usize],
    }
}

fn slot_of<const M: usize, const N: usize>(
    jet: &Jet<f64, M, N>,
    s: Slot,
    index: &[usize],
) -> [f64; N] {
    match s {
        Slot::Value => jet.r,
        Slot::D1(a) => jet.d1[axis(a, index)],
        Slot::D2(a, b) => jet.d2[axis(a, index)][axis(b, index)],
    }
}

fn flux_of<const M: usize, const N: usize>(
    flux: &Flux<f64, M, N>,
    s: Slot,
    index: &[usize],
) -> [f64; N] {
    match s {
        Slot::Value => flux.r,
        Slot::D1(a) => flux.d1[axis(a, index)],
        Slot::D2(a, b) => flux.d2[axis(a, index)][axis(b, index)],
    }
}

/// Checks every term of `p` on `sites` random sites; returns how many (term, assignment)
/// pairs ran as blocks.
fn check<P: Potential<f64, M, N>, const M: usize, const N: usize>(p: &P, seed: u64) -> usize {
    const SITES: usize = 37;
    let pairs: Vec<(Jet<f64, M, N>, Jet<f64, M, N>)> = (0..SITES)
        .map(|i| jet_pair::<M, N>(SHAPES[i % SHAPES.len()], seed * 1000 + i as u64))
        .collect();
    let mut blocks = 0;
    for (term, info) in p.terms().iter().enumerate() {
        for index in info.assignments(M) {
            if info.inner > 0 {
                let none = p.term_flux_block(term, &index, &[], &[], &mut [], 0);
                assert!(none.is_none(), "{}: term {term} has inner sums", p.name());
                continue;
            }
            // Distinct slots only: the contract's flux rows are disjoint.
            let mut resolved: Vec<(usize, usize)> = Vec::new();
            let mut distinct = true;
            for s in info.reads {
                let key = match *s {
                    Slot::Value => (0, 0),
                    Slot::D1(a) => (1 + axis(a, &index), 0),
                    Slot::D2(a, b) => {
                        let (a, b) = (axis(a, &index), axis(b, &index));
                        (100 + a.min(b), a.max(b))
                    }
                };
                distinct &= !resolved.contains(&key);
                resolved.push(key);
            }
            if !distinct {
                continue;
            }
            let reads: Vec<Vec<[f64; N]>> = info
                .reads
                .iter()
                .map(|&s| pairs.iter().map(|(j, _)| slot_of(j, s, &index)).collect())
                .collect();
            let rests: Vec<Vec<[f64; N]>> = info
                .rest_reads
                .iter()
                .map(|&s| pairs.iter().map(|(_, r)| slot_of(r, s, &index)).collect())
                .collect();
            let mut fluxes: Vec<Vec<[f64; N]>> = vec![vec![[0.0; N]; SITES]; info.reads.len()];
            let read_rows: Vec<&[[f64; N]]> = reads.iter().map(Vec::as_slice).collect();
            let rest_rows: Vec<&[[f64; N]]> = rests.iter().map(Vec::as_slice).collect();
            let mut flux_rows: Vec<&mut [[f64; N]]> =
                fluxes.iter_mut().map(Vec::as_mut_slice).collect();
            let got =
                p.term_flux_block(term, &index, &read_rows, &rest_rows, &mut flux_rows, SITES);
            let Some(density) = got else {
                assert!(
                    info.uses_q || info.uses_t,
                    "{}: term {term} offers no block kernel",
                    p.name()
                );
                continue;
            };
            assert!(
                !info.uses_q && !info.uses_t,
                "{}: term {term} reads q or t",
                p.name()
            );
            blocks += 1;
            let mut want = 0.0;
            for (i, (jet, rest)) in pairs.iter().enumerate() {
                let mut flux = Flux::<f64, M, N>::zero();
                want += p.term_flux(term, &index, jet, rest, &mut flux);
                for (k, &s) in info.reads.iter().enumerate() {
                    let (a, b) = (fluxes[k][i], flux_of(&flux, s, &index));
                    assert!(
                        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                        "{}: term {term} {index:?}, site {i}, slot {s:?}: {a:?} != {b:?}",
                        p.name()
                    );
                }
            }
            assert_eq!(
                density.to_bits(),
                want.to_bits(),
                "{}: term {term} {index:?}",
                p.name()
            );
        }
    }
    blocks
}

fn suite<const M: usize, const N: usize>(seed: u64) -> usize {
    let mut rng = Rng::new(seed);
    let mut n = 0;
    n += check::<_, M, N>(&stretch::<M>(&mut rng), seed);
    n += check::<_, M, N>(&shear::<M>(&mut rng), seed + 1);
    n += check::<_, M, N>(&bending::<M>(&mut rng), seed + 2);
    n += check::<_, M, N>(&membrane::<M>(&mut rng), seed + 3);
    n += check::<_, M, N>(&laplacian_bending::<M>(&mut rng), seed + 4);
    n += check::<_, M, N>(&attractor::<M>(&mut rng), seed + 5);
    n += check::<_, M, N>(&opening::<M>(&mut rng), seed + 6);
    n += check::<_, M, N>(&graded::<M>(&mut rng), seed + 7);
    n += check::<_, M, N>(&twist::<M>(&mut rng), seed + 8);
    n += check::<_, M, N>(&assorted::<M>(&mut rng), seed + 9);
    n
}

#[test]
fn blocks_equal_sites_bitwise() {
    for seed in 0..4 {
        assert!(suite::<1, 3>(100 * seed) > 0);
        assert!(suite::<2, 3>(100 * seed + 10) > 0);
        assert!(suite::<2, 4>(100 * seed + 20) > 0);
        assert!(suite::<3, 3>(100 * seed + 30) > 0);
    }
}

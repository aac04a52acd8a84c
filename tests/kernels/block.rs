//! Block kernels against the per-site kernels: for every term and assignment of its outer
//! indices that a generated potential offers block kernels for, `term_rest_block` on
//! coordinate-major rest rows fills exactly the cache rows `TermInfo` promises, and
//! `flux_block` on coordinate-major body rows and that cache adds bitwise the same fluxes
//! as `term_flux` site by site and returns the same density as their sum, up to the order of
//! summation; `term_flux_block` with `Overwrite` writes every flux row instead (what it held
//! is never read), and scales each read's fluxes by its `flux_scale`; `term_flux_linear_block`
//! on the same rows and cache, with rows of directions, adds bitwise what `term_flux_linear`
//! adds; terms with inner sums or reading `q` or `t` are not offered and have no rest cache.

use crate::common::custom::{
    assorted, attractor, graded, laplacian_bending, membrane, opening, twist,
};
use crate::common::jets::{jet_pair, Rng, SHAPES};
use crate::common::{bending, shear, stretch};
use frechet::block::{
    flux_block, Accumulate, BlockCall, BlockKernels, FacePairing, FluxWrite, NoDensities,
    Overwrite, Separate, SiteDensities, SumAndDifference, WithDensities,
};
use frechet::kernel::{sum_in_lanes, RowSlots};
use frechet::{Axis, Flux, Jet, Slot, SlotOrders, SlotSource};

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

fn flux_of_mut<'a, const M: usize, const N: usize>(
    flux: &'a mut Flux<f64, M, N>,
    s: Slot,
    index: &[usize],
) -> &'a mut [f64; N] {
    match s {
        Slot::Value => &mut flux.r,
        Slot::D1(a) => &mut flux.d1[axis(a, index)],
        Slot::D2(a, b) => &mut flux.d2[axis(a, index)][axis(b, index)],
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

/// A `Flux` holding site `i` of the coordinate-major `rows` (row `k * N + c`: component `c`
/// of read `k`) in every read slot, and zero elsewhere: what a block kernel's rows held.
fn flux_holding<const M: usize, const N: usize>(
    rows: &[Vec<f64>],
    i: usize,
    reads: &[Slot],
    index: &[usize],
) -> Flux<f64, M, N> {
    let mut flux = Flux::zero();
    for (k, &s) in reads.iter().enumerate() {
        let at = flux_of_mut(&mut flux, s, index);
        for c in 0..N {
            at[c] = rows[k * N + c][i];
        }
    }
    flux
}

/// Panics unless site `i` of the coordinate-major flux `rows` (row `k * N + c`: component `c`
/// of read `k`) is bitwise the `flux` of every read slot; with `any_zero`, a zero may carry
/// either sign (a fresh row starts from no term, `term_flux` from `+0`).
fn rows_equal_flux<const M: usize, const N: usize>(
    what: &str,
    rows: &[Vec<f64>],
    i: usize,
    flux: &Flux<f64, M, N>,
    reads: &[Slot],
    index: &[usize],
    any_zero: bool,
) {
    for (k, &s) in reads.iter().enumerate() {
        let a: [f64; N] = std::array::from_fn(|c| rows[k * N + c][i]);
        let b = flux_of(flux, s, index);
        assert!(
            a.iter()
                .zip(&b)
                .all(|(x, y)| x.to_bits() == y.to_bits() || (any_zero && *x == 0.0 && *y == 0.0)),
            "{what}, slot {s:?}: {a:?} != {b:?}"
        );
    }
}

/// Coordinate-major rows of `slots` over `jets`: row `k * N + c` is component `c` of slot `k`.
fn soa_rows<const M: usize, const N: usize>(
    jets: &[&Jet<f64, M, N>],
    slots: &[Slot],
    index: &[usize],
) -> Vec<Vec<f64>> {
    slots
        .iter()
        .flat_map(|&s| (0..N).map(move |c| jets.iter().map(|j| slot_of(j, s, index)[c]).collect()))
        .collect()
}

/// What the cache rows hold before `term_rest_block`: a NaN no arithmetic produces, so a row
/// the kernel leaves unwritten is told apart from a computed NaN.
const UNWRITTEN: u64 = 0x7ff4_dead_beef_0001;

/// Checks every term of `p` on `SITES` random sites; returns how many (term, assignment)
/// pairs ran as blocks.
fn check<P: BlockKernels<f64, M, N>, const M: usize, const N: usize>(p: &P, seed: u64) -> usize {
    // Not a multiple of the vector width, so the loops' remainders run too.
    const SITES: usize = 301;
    let mut pairs: Vec<(Jet<f64, M, N>, Jet<f64, M, N>)> = (0..SITES)
        .map(|i| jet_pair::<M, N>(SHAPES[i % SHAPES.len()], seed * 1000 + i as u64))
        .collect();
    // The singular points of the norms: a body, and a rest shape, that are zero.
    pairs[0].0 = Jet::zero();
    pairs[1].1 = Jet::zero();
    let jets: Vec<&Jet<f64, M, N>> = pairs.iter().map(|(j, _)| j).collect();
    let rests: Vec<&Jet<f64, M, N>> = pairs.iter().map(|(_, r)| r).collect();
    let mut rng = Rng::new(seed ^ 0x5eed);
    let mut blocks = 0;
    for (term, info) in p.terms().iter().enumerate() {
        let offered = info.inner == 0 && !info.uses_q && !info.uses_t;
        if !offered {
            assert_eq!(
                (info.cache_scalars, info.cache_vectors),
                (0, 0),
                "{}: term {term} has no block kernels, so no rest cache",
                p.name()
            );
        }
        let cache_rows = info.cache_rows(N);
        for index in info.assignments(M) {
            let rest_rows = soa_rows(&rests, info.rest_reads, &index);
            let rest_refs: Vec<&[f64]> = rest_rows.iter().map(Vec::as_slice).collect();
            // Exactly the rows `TermInfo` promises: the kernels insist on the count.
            let mut cache = vec![vec![f64::from_bits(UNWRITTEN); SITES]; cache_rows];
            let mut cache_out: Vec<&mut [f64]> = cache.iter_mut().map(Vec::as_mut_slice).collect();
            let rest_block = p.term_rest_block(term, &index, &rest_refs, &mut cache_out, SITES);
            assert_eq!(
                rest_block.is_some(),
                offered,
                "{}: term {term}: rest block offered iff the term qualifies",
                p.name()
            );
            if !offered {
                let none = flux_block(p, term, &index, &[], &[], &mut [], 0);
                assert!(none.is_none(), "{}: term {term} offers a block", p.name());
                continue;
            }
            for (k, row) in cache.iter().enumerate() {
                assert!(
                    row.iter().all(|x| x.to_bits() != UNWRITTEN),
                    "{}: term {term} {index:?}: cache row {k} of {cache_rows} not written",
                    p.name()
                );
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
            let reads = soa_rows(&jets, info.reads, &index);
            let read_refs: Vec<&[f64]> = reads.iter().map(Vec::as_slice).collect();
            let cache_refs: Vec<&[f64]> = cache.iter().map(Vec::as_slice).collect();
            // Fluxes are added into what the rows hold, as into a `Flux`.
            // A negative zero at the singular site: both kernels may turn it into `+0.0`, but
            // alike.
            let prior: Vec<Vec<f64>> = (0..info.reads.len() * N)
                .map(|_| {
                    (0..SITES)
                        .map(|i| if i == 0 { -0.0 } else { rng.signed() })
                        .collect()
                })
                .collect();
            let mut fluxes = prior.clone();
            let mut flux_out: Vec<&mut [f64]> = fluxes.iter_mut().map(Vec::as_mut_slice).collect();
            let density = flux_block(
                p,
                term,
                &index,
                &read_refs,
                &cache_refs,
                &mut flux_out,
                SITES,
            )
            .unwrap_or_else(|| panic!("{}: term {term} offers no flux block", p.name()));
            blocks += 1;
            let (mut want, mut scale) = (0.0, 0.0);
            for (i, (jet, rest)) in pairs.iter().enumerate() {
                let mut flux = flux_holding::<M, N>(&prior, i, info.reads, &index);
                let d = p.term_flux(term, &index, jet, rest, &mut flux);
                want += d;
                scale += d.abs();
                let what = format!("{}: term {term} {index:?}, site {i}", p.name());
                rows_equal_flux(&what, &fluxes, i, &flux, info.reads, &index, false);
            }
            // The linearised kernel, on directions of their own, adds into what the rows hold
            // bitwise what `term_flux_linear` adds into a `Flux`, and writes each site's first
            // variation.
            let dirs: Vec<Jet<f64, M, N>> = (0..SITES)
                .map(|i| jet_pair::<M, N>(SHAPES[(i + 1) % SHAPES.len()], seed * 7919 + i as u64).0)
                .collect();
            let dir_refs: Vec<&Jet<f64, M, N>> = dirs.iter().collect();
            let dir_rows = soa_rows(&dir_refs, info.reads, &index);
            let dir_row_refs: Vec<&[f64]> = dir_rows.iter().map(Vec::as_slice).collect();
            let (source, dir_source) = (RowSlots::new(&read_refs), RowSlots::new(&dir_row_refs));
            let rows = info.reads.len() * N;
            let mut buffer: Vec<f64> = prior.concat();
            let flux_at: Vec<usize> = (0..rows).map(|k| k * SITES).collect();
            let mut variations = vec![f64::NAN; SITES];
            let call = BlockCall {
                term,
                index: &index,
                reads: &source,
                cache: &cache_refs,
                flux: &mut buffer,
                flux_at: &flux_at,
                flux_scale: &vec![1.0; info.reads.len()],
                densities: &mut variations,
                sites: SITES,
            };
            p.term_flux_linear_block::<_, Accumulate, WithDensities>(call, &dir_source)
                .unwrap_or_else(|| panic!("{}: term {term} offers no linearised block", p.name()));
            let linear: Vec<Vec<f64>> = buffer.chunks(SITES).map(<[f64]>::to_vec).collect();
            // `Overwrite` without first variations: every row written over what it held with
            // what `term_flux_linear` adds to a zero `Flux` (up to the sign of a zero), the
            // variations' row untouched.
            let mut written = vec![f64::from_bits(UNWRITTEN); rows * SITES];
            let mut untouched = vec![f64::from_bits(UNWRITTEN); SITES];
            let call = BlockCall {
                term,
                index: &index,
                reads: &source,
                cache: &cache_refs,
                flux: &mut written,
                flux_at: &flux_at,
                flux_scale: &vec![1.0; info.reads.len()],
                densities: &mut untouched,
                sites: SITES,
            };
            p.term_flux_linear_block::<_, Overwrite, NoDensities>(call, &dir_source)
                .unwrap_or_else(|| panic!("{}: term {term} offers no linearised block", p.name()));
            let overwritten: Vec<Vec<f64>> = written.chunks(SITES).map(<[f64]>::to_vec).collect();
            assert!(
                untouched.iter().all(|d| d.to_bits() == UNWRITTEN),
                "{}: term {term} {index:?}: first variations written without `WithDensities`",
                p.name()
            );
            for (i, (jet, rest)) in pairs.iter().enumerate() {
                let mut flux = flux_holding::<M, N>(&prior, i, info.reads, &index);
                let g = p.term_flux_linear(term, &index, jet, rest, &dirs[i], &mut flux);
                let what = format!("{}: term {term} {index:?}, site {i}, linearised", p.name());
                rows_equal_flux(&what, &linear, i, &flux, info.reads, &index, false);
                assert_eq!(
                    variations[i].to_bits(),
                    g.to_bits(),
                    "{what}: first variation"
                );
                let mut fresh = Flux::<f64, M, N>::zero();
                p.term_flux_linear(term, &index, jet, rest, &dirs[i], &mut fresh);
                let what = format!("{what}, overwritten");
                rows_equal_flux(&what, &overwritten, i, &fresh, info.reads, &index, true);
            }

            // The block sums its sites in a fixed order of its own: the two sums agree to a
            // few roundings of the sum of magnitudes.
            assert!(
                (density - want).abs() <= 1e-14 * scale,
                "{}: term {term} {index:?}: {density} != {want}",
                p.name()
            );

            // `Overwrite`: every flux row is written, whatever it held, with what `term_flux` adds
            // to a zero `Flux` (up to the sign of a zero); every site's density is written over
            // what its row held, and they sum to the block's density. The rows lie in one
            // buffer, last row first, with a gap before each that the kernel must leave alone.
            let rows = info.reads.len() * N;
            let gap = 3;
            let mut buffer = vec![f64::from_bits(UNWRITTEN); rows * (SITES + gap)];
            let flux_at: Vec<usize> = (0..rows)
                .map(|k| (rows - 1 - k) * (SITES + gap) + gap)
                .collect();
            let source = RowSlots::new(&read_refs);
            let mut densities = vec![f64::NAN; SITES];
            let ones = vec![1.0; info.reads.len()];
            let block = Block {
                term,
                index: &index,
                source: &source,
                cache: &cache_refs,
                flux_at: &flux_at,
                sites: SITES,
            };
            block.run::<_, M, N, Overwrite, Separate, WithDensities>(
                p,
                &mut buffer,
                &ones,
                &mut densities,
            );
            for k in 0..rows {
                let before = &buffer[flux_at[k] - gap..flux_at[k]];
                assert!(
                    before.iter().all(|v| v.to_bits() == UNWRITTEN),
                    "{}: term {term} wrote outside its flux rows",
                    p.name()
                );
            }
            let fresh: Vec<Vec<f64>> = flux_at
                .iter()
                .map(|&at| buffer[at..at + SITES].to_vec())
                .collect();
            assert_eq!(sum_in_lanes(&densities).to_bits(), density.to_bits());

            // Without densities (a caller that sums no energy): the same fluxes, bit for bit,
            // and the density row left as it was.
            let mut alone = vec![f64::from_bits(UNWRITTEN); rows * (SITES + gap)];
            let mut untouched = vec![f64::NAN; SITES];
            block.run::<_, M, N, Overwrite, Separate, NoDensities>(
                p,
                &mut alone,
                &ones,
                &mut untouched,
            );
            assert!(
                alone
                    .iter()
                    .zip(&buffer)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{}: term {term}: fluxes without densities differ",
                p.name()
            );
            assert!(
                untouched.iter().all(|d| d.is_nan()),
                "{}: densities written",
                p.name()
            );

            // Scaled fluxes: read `k`'s rows come out times its scale. Powers of two (of
            // either sign) scale every rounding exactly, so the rows are bitwise the scale
            // times the unscaled ones; the densities are not scaled.
            let scales: Vec<f64> = (0..info.reads.len())
                .map(|k| [-0.5, 4.0, 0.125, -2.0][k % 4])
                .collect();
            let mut scaled = vec![f64::from_bits(UNWRITTEN); rows * (SITES + gap)];
            let mut scaled_densities = vec![f64::NAN; SITES];
            block.run::<_, M, N, Overwrite, Separate, WithDensities>(
                p,
                &mut scaled,
                &scales,
                &mut scaled_densities,
            );
            for k in 0..rows {
                for i in 0..SITES {
                    let (got, unscaled) = (scaled[flux_at[k] + i], buffer[flux_at[k] + i]);
                    let want = scales[k / N] * unscaled;
                    assert!(
                        got.to_bits() == want.to_bits() || (got == 0.0 && want == 0.0),
                        "{}: term {term} {index:?}, row {k}, site {i}: scaled flux {got} != {want}",
                        p.name()
                    );
                }
            }
            assert!(scaled_densities
                .iter()
                .zip(&densities)
                .all(|(a, b)| a.to_bits() == b.to_bits()));

            // Paired (terms of two reads): read 0's rows take `u + v` and read 1's `u − v`
            // of the unpaired fluxes `u`, `v`, written fresh or added to what the rows held.
            if info.reads.len() == 2 {
                let paired_rows = |fresh: bool, start: &[f64]| {
                    let mut out = start.to_vec();
                    let mut dens = vec![f64::NAN; SITES];
                    if fresh {
                        block.run::<_, M, N, Overwrite, SumAndDifference, WithDensities>(
                            p, &mut out, &ones, &mut dens,
                        );
                    } else {
                        block.run::<_, M, N, Accumulate, SumAndDifference, WithDensities>(
                            p, &mut out, &ones, &mut dens,
                        );
                    }
                    assert_eq!(sum_in_lanes(&dens).to_bits(), density.to_bits());
                    out
                };
                let held: Vec<f64> = (0..buffer.len()).map(|k| 0.01 * k as f64 - 0.3).collect();
                for (fresh, start) in [(true, &buffer), (false, &held)] {
                    let out = paired_rows(fresh, start);
                    for c in 0..N {
                        for i in 0..SITES {
                            let (at0, at1) = (flux_at[c] + i, flux_at[N + c] + i);
                            let (u, v) = (buffer[at0], buffer[at1]);
                            let (mut sum, mut difference) = (u + v, u - v);
                            if !fresh {
                                sum += held[at0];
                                difference += held[at1];
                            }
                            let what = format!(
                                "{}: term {term} {index:?}, component {c}, site {i}, paired",
                                p.name()
                            );
                            assert_eq!(out[at0].to_bits(), sum.to_bits(), "{what}: sum");
                            assert_eq!(out[at1].to_bits(), difference.to_bits(), "{what}");
                        }
                    }
                }
            }
            for (i, (jet, rest)) in pairs.iter().enumerate() {
                let mut flux = Flux::<f64, M, N>::zero();
                let site_density = p.term_flux(term, &index, jet, rest, &mut flux);
                let what = format!("{}: term {term} {index:?}, site {i}, fresh", p.name());
                rows_equal_flux(&what, &fresh, i, &flux, info.reads, &index, true);
                assert_eq!(
                    densities[i].to_bits(),
                    site_density.to_bits(),
                    "{what}: density"
                );
            }
        }
    }
    blocks
}

/// The inputs of one term's `term_flux_block` calls over the test's sites that stay
/// the same from call to call.
struct Block<'b> {
    term: usize,
    index: &'b [usize],
    source: &'b RowSlots<'b, f64>,
    cache: &'b [&'b [f64]],
    flux_at: &'b [usize],
    sites: usize,
}

impl Block<'_> {
    /// The call with these flux rows, scales and densities, written or added (`W`), paired
    /// or not (`F`), the densities written or not (`D`); panics where the term offers no
    /// block kernel.
    fn run<
        P: BlockKernels<f64, M, N>,
        const M: usize,
        const N: usize,
        W: FluxWrite,
        F: FacePairing,
        D: SiteDensities,
    >(
        &self,
        p: &P,
        flux: &mut [f64],
        flux_scale: &[f64],
        densities: &mut [f64],
    ) {
        let term = self.term;
        let call = BlockCall {
            term,
            index: self.index,
            reads: self.source,
            cache: self.cache,
            flux,
            flux_at: self.flux_at,
            flux_scale,
            densities,
            sites: self.sites,
        };
        p.term_flux_block::<_, W, F, D>(call)
            .unwrap_or_else(|| panic!("{}: term {term} offers no flux block", p.name()));
    }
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

/// Stretch's block kernel (term 0, one read, in `R^3`) over four sites with valid reads and
/// cache, given the flux rows at `flux_at` and the scales `flux_scale`, fresh, paired or not:
/// the checks below give it one wrong input each.
fn stretch_block<F: FacePairing>(flux_at: &[usize], flux_scale: &[f64]) {
    let p = frechet::potentials::Stretch::<f64, 2>::new([1.0, 2.0]);
    let sites = 4;
    let read = vec![0.5; sites];
    let reads = [&read[..]; 3];
    let cache = [&read[..]];
    let mut buffer = vec![0.0; 3 * sites];
    let mut densities = vec![0.0; sites];
    let call = BlockCall {
        term: 0,
        index: &[0],
        reads: &RowSlots::new(&reads),
        cache: &cache,
        flux: &mut buffer,
        flux_at,
        flux_scale,
        densities: &mut densities,
        sites,
    };
    let _ =
        <_ as BlockKernels<f64, 2, 3>>::term_flux_block::<_, Overwrite, F, WithDensities>(&p, call);
}

/// A block kernel given the wrong number of flux rows stops with a message naming the term
/// and the rows, before it touches any.
#[test]
#[should_panic(expected = "term 0 takes 3 `flux_at` rows, but 2 were given")]
fn wrong_flux_row_count_is_named() {
    stretch_block::<Separate>(&[0, 4], &[1.0]);
}

/// Only a term of two reads stores its fluxes paired; another says so.
#[test]
#[should_panic(expected = "term 0 reads 1 slots, but only a term of two stores its fluxes paired")]
fn pairing_a_term_of_one_read_is_named() {
    stretch_block::<SumAndDifference>(&[0, 4, 8], &[1.0]);
}

/// A block kernel given the wrong number of flux scales stops with a message naming the
/// term, before it touches any row.
#[test]
#[should_panic(expected = "term 0 takes 1 `flux_scale` values (one a read), but 2 were given")]
fn wrong_flux_scale_count_is_named() {
    stretch_block::<Separate>(&[0, 4, 8], &[1.0, 1.0]);
}

/// [`RowSlots`] standing only for the slot orders `ORDERS`.
struct OnlyOrders<'a, const ORDERS: u8>(RowSlots<'a, f64>);

impl<'a, const ORDERS: u8, const N: usize> SlotSource<'a, f64, N> for OnlyOrders<'a, ORDERS> {
    type Rows = [&'a [f64]; N];
    const ORDERS: SlotOrders = match ORDERS {
        1 => SlotOrders::VALUE,
        2 => SlotOrders::FIRST,
        _ => SlotOrders::SECOND,
    };

    fn rows(&self, read: usize, sites: usize) -> [&'a [f64]; N] {
        SlotSource::<'a, f64, N>::rows(&self.0, read, sites)
    }

    fn row_count(&self) -> usize {
        SlotSource::<'a, f64, N>::row_count(&self.0)
    }
}

/// Stretch's term 0 (one first derivative, in `R^3`) over four sites of the same reads and
/// cache through a source standing for `ORDERS` (`None` for all): its fluxes and densities,
/// or `None` where the kernel was not offered.
fn stretch_through<const ORDERS: u8>() -> Option<(Vec<f64>, Vec<f64>)> {
    let sites = 4;
    let read: Vec<f64> = (0..3 * sites).map(|k| 0.3 + 0.1 * k as f64).collect();
    let reads: Vec<&[f64]> = read.chunks(sites).collect();
    let cache = [&read[..sites]];
    let rows = RowSlots::new(&reads);
    if ORDERS == 0 {
        stretch_from(&rows, &cache, sites)
    } else {
        stretch_from(&OnlyOrders::<ORDERS>(rows), &cache, sites)
    }
}

/// [`stretch_through`] from `source`.
fn stretch_from<'a, S: SlotSource<'a, f64, 3>>(
    source: &S,
    cache: &[&[f64]],
    sites: usize,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let p = frechet::potentials::Stretch::<f64, 2>::new([1.0, 2.0]);
    let mut flux = vec![0.0; 3 * sites];
    let mut densities = vec![0.0; sites];
    let at = [0, sites, 2 * sites];
    let call = BlockCall {
        term: 0,
        index: &[0],
        reads: source,
        cache,
        flux: &mut flux,
        flux_at: &at,
        flux_scale: &[1.0],
        densities: &mut densities,
        sites,
    };
    <_ as BlockKernels<f64, 2, 3>>::term_flux_block::<_, Overwrite, Separate, WithDensities>(
        &p, call,
    )
    .map(|()| (flux, densities))
}

/// A source that does not stand for a term's reads gets no kernel for it (`None`, so the
/// runtime forms the slots in rows instead); one that does gets the same kernel as a source
/// of every order, bit for bit.
#[test]
fn kernels_exist_only_for_sources_that_stand_for_their_reads() {
    assert_eq!(stretch_through::<1>(), None, "values only");
    assert_eq!(stretch_through::<4>(), None, "second derivatives only");
    let (all, first) = (stretch_through::<0>(), stretch_through::<2>());
    let bits = |r: &Option<(Vec<f64>, Vec<f64>)>| {
        r.as_ref().map(|(f, d)| {
            let bits: Vec<u64> = f.iter().chain(d).map(|v| v.to_bits()).collect();
            bits
        })
    };
    assert!(all.is_some());
    assert_eq!(bits(&first), bits(&all), "first derivatives");
}

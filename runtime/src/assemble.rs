//! The discrete energy `E_h = Σ_sites V ℓ(site)` of one potential on a grid, and its exact
//! gradient, in parallel and bitwise independent of the number of threads.
//!
//! # How a force evaluation runs
//!
//! Set-up groups the (term, outer assignment) pairs of a potential into *site kinds*: pairs
//! with the same staggered axes and the same stencil points share sites and jets (see
//! [`crate::stencil`]). For each kind it lists the sites that exist as runs along the last
//! axis and stores the rest shape's slots at every site, so the rest shape costs nothing per
//! evaluation.
//!
//! The grid is cut into chunks of *rows* (slabs of constant first coordinate; the whole grid
//! is one row when `M = 1`). A chunk walks its rows in order, a *band* of rows at a time
//! (about [`BAND_SITES`] places, so many short rows or one long one): it transposes the node
//! rows the band's sites read into a window of coordinate-major rows, computes the fluxes of
//! the band's site rows (every kind) into a window of the site ring, then gathers every node
//! row `i` whose site rows `i - 1 ..= i + 1` are computed, with the transposed stencils. The
//! site ring holds two windows of a band (three where a band is one row), enough for the
//! rows a gather reads. Only the two halo rows at a chunk's ends are computed twice, by both
//! neighbouring chunks, with the same inputs and the same code, so every node's force is the
//! same sum in the same order whatever thread runs which chunk, and however the rows are cut
//! into chunks and bands. Chunks write disjoint slices of the force; the energy is summed
//! per row (evaluation by evaluation, run by run) and then over rows in order. So the cut may
//! follow the thread pool: one chunk on one thread, about four per thread otherwise.
//!
//! A model with several potentials runs them in one such pass ([`Fused`]): each node row is
//! transposed once, every potential's site rows are computed, and all their fluxes are
//! gathered into one row before the force row is written, once.
//!
//! The kernel is called through the concrete potential type inside the hot loops; dynamic
//! dispatch happens once per potential per band.
//!
//! # Performance design
//!
//! Everything that depends only on the grid, the potential and the rest shape is decided at
//! set-up: site kinds, runs of existing sites, stencils as taps on the node window and the
//! transposed stencils as sources in the site rings, both as *signed sums* (one scale times
//! `Σ x⁺ − Σ x⁻`, see [`crate::signed_sum`]), the rest slots at every site, and the *rest
//! caches* of the block kernels ([`Potential::term_rest_block`]: rest lengths, rest
//! curvatures, rest inner products). An evaluation allocates nothing.
//!
//! Every buffer of the hot loops is structure-of-arrays (one contiguous run per component),
//! so every stage is a straight loop over sites that the compiler vectorises:
//!
//! - Where the potential offers block kernels for every evaluation of a kind (decided at
//!   set-up), a block of up to [`BATCH`] sites never builds a jet and each evaluation is one
//!   kernel call over the block ([`Potential::term_flux_block_from`]). Where every line has
//!   the same runs, one run of blocks covers a band's rows from its first site to its last:
//!   rows are padded alike in the node window, the site ring and the rest caches, so every
//!   stencil tap is one fixed offset, and the places between sites are computed as well;
//!   those some node's gather reads are zeroed afterwards, and their densities are never
//!   summed. Slots with two-point stencils (edges) and second differences are formed inside
//!   the kernel's loop from the node window; the two slots of a face first fill `N` rows of
//!   slot values each. The flux rows are the block's rows of the site ring itself, written
//!   by the first evaluation that reads a slot (`FRESH`) and added to by later ones; the
//!   rest shape enters only through the cached rows.
//! - Otherwise sites are processed in blocks of [`BLOCK`] along a run, stage by stage: slot
//!   values fill rows as above and are written into the block's jets; only the flux slots the
//!   kind reads are cleared, and only they are copied into the ring. The kernel loop runs
//!   evaluation by evaluation, so the term number and its index slice are invariant in it and
//!   the inlined kernel's `match term` and index loads leave the loop.
//! - Where a slot's transposed stencil is one signed group, its scale (`−V` times the
//!   stencil's weight) is the slot's [`Kind::flux_scale`]: block kernels multiply it into
//!   their fluxes at one multiplication a site (the per-site path as it copies fluxes into
//!   the ring), so the gather adds `f += Σ s⁺ − Σ s⁻` without multiplying. A face's two
//!   slots are stored paired, sum and difference ([`paired_gather`]), so each corner reads
//!   one row. The gather takes runs of groups of one shape per pass, each source a
//!   contiguous run of ring rows. Where a row is one line (`M ≤ 2`) and a row alone pays
//!   a pass's set-up (at least [`ROW_BY_ROW`] nodes), or a row is gathered alone anyway,
//!   the pass stores the force itself, a node's components interleaved, as a hand-written
//!   kernel does. Otherwise the node rows whose site rows all lie in one window of the site
//!   ring (all of a band's but its first one or two) are one pass over all their padded
//!   places, into coordinate-major rows that are interleaved into the force after.
//! - One thread computes no halo rows at all; with more, the two halo rows per chunk cost
//!   about `2 / chunk_rows` of the work.
//!
//! What is still paid: on the per-site path, the jet and flux are full structs in memory;
//! slot values of wide stencils are stored in a block buffer between the stencil and the
//! kernel; for short rows and for `M ≥ 3`, the gather writes coordinate-major rows that are
//! interleaved into the force after; a band's kinds are computed one after another over all
//! its places, so the gather reads their fluxes back from the second-level cache where a
//! hand-written kernel of short rows finds them in the first; and the places between sites
//! are computed and zeroed (about `2 / row` of the work on a band's runs).

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

use rayon::prelude::*;

use crate::error::{Error, Result, StatePart};
use crate::grid::Grid;
use crate::jet::{Flux, Jet};
use crate::kernel::{sums_in_lanes, RowSlots};
use crate::potential::{Potential, Slot, SlotOrders, SlotSource};
use crate::real::Real;
use crate::signed_sum::{
    combine_points, combine_rows, combine_rows_planned, signed_orders, CentredSlot, CentredSlots,
    CornerSlots, Group, PlannedSum, Rows, SignedSlot, SignedSlots, SignedSum, CENTRED_ORDERS,
    CORNER_ORDERS, MAX_SIGNED_READS,
};
use crate::stencil::{place, resolve_slot, site_shift, slot_stencil, SlotAt};

/// One point of a slot's stencil as read from the window of transposed node rows: the node
/// `offset` places from the site's base node there (rows and in-row places padded, see
/// [`NodeRows`]).
#[derive(Clone, Copy)]
struct Tap {
    offset: isize,
}

/// A slot with its stencil as a signed sum over linear node offsets (for node arrays) and the
/// same sum over taps (for the window of transposed node rows).
struct SlotPlan<T> {
    key: SlotAt,
    points: SignedSum<T, isize>,
    taps: SignedSum<T, Tap>,
}

/// Consecutive sites along the last axis.
struct Run {
    /// Node index of the first site's base node.
    start: usize,
    len: usize,
    /// Index of the first site in the kind's rest data (in sites).
    rest_at: usize,
}

/// One source of the transposed stencils: node `n` reads `flux[ring_slot](n - offset)`, the
/// offset split into rows and padded in-row places.
#[derive(Clone, Copy)]
struct GatherSource {
    ring_slot: usize,
    row_delta: isize,
    pad_offset: isize,
}

impl GatherSource {
    /// How many places `other`'s row starts after this one's where both read one row of the
    /// ring ([`PlannedSum::new`]); a source reads `pad_offset` places before its row.
    fn offset_to(&self, other: &Self) -> Option<isize> {
        let one_row = (self.ring_slot, self.row_delta) == (other.ring_slot, other.row_delta);
        one_row.then_some(self.pad_offset - other.pad_offset)
    }
}

/// Where the rows of one evaluation's block kernel come from: for each of the term's body
/// reads (in `TermInfo` order) the kind's body slot, the same for the rest reads, the body
/// reads ordered by slot (so the flux rows can be split off the ring in address order), and
/// the evaluation's rows of the kind's rest cache.
struct BatchEval {
    body: Vec<usize>,
    rest: Vec<usize>,
    /// `(slot, k)` for every body read `k`, sorted by slot (the slots are distinct).
    order: Vec<(usize, usize)>,
    /// First row of this evaluation's rest cache in the kind's `cache_data` (in rows of
    /// `sites`), and the number of rows.
    cache_at: usize,
    cache_rows: usize,
    /// Whether no earlier evaluation of the kind writes any of this one's slots: its kernel
    /// then writes its flux rows (`FRESH`) instead of adding to cleared ones.
    fresh: bool,
    /// The orders of the term's body reads: a slot source that stands for fewer has no
    /// kernel for it ([`SlotSource::ORDERS`]).
    orders: SlotOrders,
}

/// The most rows (body slots times `N`, or rest-cache rows) one evaluation may pass to a
/// block kernel; evaluations with more run site by site.
const MAX_ROWS: usize = 24;

struct Kind<T, const M: usize, const N: usize> {
    shift: [T; M],
    /// Smallest and largest stencil offset along the row axis.
    row_lo: isize,
    row_hi: isize,
    body: Vec<SlotPlan<T>>,
    rest: Vec<SlotPlan<T>>,
    /// (term, range into `indices`) of every evaluation at this kind's sites.
    evals: Vec<(usize, Range<usize>)>,
    indices: Vec<usize>,
    /// One entry per evaluation where every evaluation runs as a block kernel
    /// ([`Potential::term_flux_block_from`]); empty where the kind runs site by site.
    batch: Vec<BatchEval>,
    /// How [`Plan::block_batched`] forms the body slots inside the kernel, where it can;
    /// `None` where the slot values are written to rows first.
    in_kernel: Option<InKernel>,
    /// For a batched kind, the body slots whose flux rows are cleared before each block
    /// ([`cleared_slots`]).
    cleared: Vec<usize>,
    uses_q: bool,
    runs: Vec<Run>,
    /// CSR over all lines of the grid: runs of line `l` are `runs[line_runs[l]..line_runs[l+1]]`.
    line_runs: Vec<usize>,
    /// Whether every line has the same runs at the same in-line places (no mask cuts this
    /// kind's sites): the ring places between runs are then never written and stay zero from
    /// allocation, so a row need not zero them again.
    same_lines: bool,
    /// The rows with sites, first to last.
    site_rows: Range<usize>,
    /// Where every line has the same runs: each run of a row as (padded in-row place, length),
    /// lines in order, and the padded in-row places between them (the row's padding included)
    /// that some node's gather reads. A block kernel call over several rows writes those
    /// places too, and they are zeroed after it.
    row_runs: Vec<(usize, usize)>,
    gaps: Vec<usize>,
    /// What each body slot's fluxes are multiplied by on their way into the site ring: the
    /// scale of the slot's transposed stencil where that is one group (whose scale in the
    /// gather is then 1), otherwise 1.
    flux_scale: Vec<T>,
    /// The rest slots at every site, slot-major: slot `s` of site `i` is `[s * sites + i]`.
    rest_data: Vec<[T; N]>,
    /// The rest caches of the batched evaluations ([`Potential::term_rest_block`]): row `k`
    /// at `k * Layout::cache_len()`, each site at its [`Layout::cache_place`].
    cache_data: Vec<T>,
    first_slot: usize,
    sites: usize,
}

/// The layout of rows, lines and the padded ring buffers.
struct Layout {
    rows: usize,
    row_len: usize,
    line_len: usize,
    lines_per_row: usize,
    padded_row: usize,
    /// Padded in-row index of the node at last coordinate 0 of each line of a row.
    line_pad_base: Vec<usize>,
    /// How many node rows below (`lo`) and above (`hi`) its own row any site reads.
    node_lo: usize,
    node_hi: usize,
    /// Site rows computed together: one block kernel call may cover all of a band's rows
    /// (see [`Plan::site_band`]), so that short rows do not each pay the calls' set-up.
    band: usize,
    /// Windows of `band` site rows in the site ring: a node row gathers from the site rows
    /// one below and one above it, so three windows where a band is one row, two otherwise.
    windows: usize,
    /// Bytes of a scalar, for [`Layout::skewed`].
    scalar_bytes: usize,
    /// Places from one component's (or slot's, or evaluation's) rows of a band to the next,
    /// in the site ring, the density rows and the gather rows: a band's places, skewed.
    band_places: usize,
    /// Places of a row of a kind's rest cache, skewed ([`Layout::cache_len`]).
    cache_len: usize,
}

/// The bytes past a multiple of [`PAGE`] at which one block of rows follows another (see
/// [`Layout::skewed`]): 39 cache lines, so that blocks one to ten apart lie at least three
/// cache lines from a page multiple of each other.
const BLOCK_SKEW: usize = 39 * 64;

/// The span of addresses the processor compares a load with earlier stores by.
const PAGE: usize = 4096;

/// Sites a band of rows aims at (rows of at most this many padded places are banded).
const BAND_SITES: usize = 2048;

impl Layout {
    /// Rows of the window of transposed node rows for sites reaching `lo` rows below and
    /// `hi` above their own: a band and its reach, plus room for a few more bands before the
    /// window's last `lo + hi` rows are moved to its front.
    fn node_window_rows(&self, lo: usize, hi: usize) -> usize {
        lo + hi + (2 * self.band).max(8)
    }

    /// Places of a row of a kind's rest cache: every padded place of every row, so that the
    /// sites of several rows are one contiguous run in it, as in the site ring.
    fn cache_len(&self) -> usize {
        self.cache_len
    }

    /// Places from one component's window of transposed node rows to the next.
    fn node_comp_stride(&self, lo: usize, hi: usize) -> usize {
        self.skewed(self.node_window_rows(lo, hi) * self.padded_row)
    }

    /// `places` rounded up to [`BLOCK_SKEW`] bytes past a multiple of 4 KiB. A block kernel
    /// streams a dozen rows of different blocks (components, slots, evaluations) at once; where
    /// blocks lie just past a whole number of pages apart (a band of one row of 1024 nodes of
    /// f64 puts them 16 bytes past two pages), a load from one block looks to the processor
    /// like a read of the address a store to another has just written (4 KiB aliasing), and
    /// waits for it. Only memory is added, no places.
    fn skewed(&self, places: usize) -> usize {
        let bytes = places * self.scalar_bytes;
        let short = (BLOCK_SKEW + PAGE - bytes % PAGE) % PAGE;
        places + short.div_ceil(self.scalar_bytes)
    }

    /// The rest-cache place of the site based at node `node`.
    fn cache_place(&self, node: usize) -> usize {
        let (r, in_row) = (node / self.row_len, node % self.row_len);
        let (l, c) = (in_row / self.line_len, in_row % self.line_len);
        r * self.padded_row + self.line_pad_base[l] + c
    }

    /// Where component `c` of ring slot `slot`'s site row `rho` of window `w` starts in the
    /// site ring.
    #[inline(always)]
    fn ring_row(&self, slot: usize, c: usize, w: usize, rho: usize, n: usize) -> usize {
        ((slot * self.windows + w) * n + c) * self.band_places + rho * self.padded_row
    }

    /// Rows per chunk in the current thread pool: one chunk on one thread (no halo rows at
    /// all), otherwise about four chunks per thread, so that a busy core's share is stolen
    /// while halos stay a small part. Results do not depend on it (see the module docs).
    fn chunk_rows(&self) -> usize {
        let threads = rayon::current_num_threads();
        if threads == 1 {
            self.rows.max(1)
        } else {
            self.rows.div_ceil(4 * threads).max(8).min(self.rows.max(1))
        }
    }
}

/// Sites of a kind that runs site by site are processed in blocks of this many, slot by
/// slot, so the per-slot work runs as straight loops over sites and the kernel loop holds
/// nothing else.
const BLOCK: usize = 64;

/// Where one block of a batched kind lies: its first site's place in a window of the site
/// ring (from the window's first row, also its place in the density rows), its base node's
/// place in the node window, its place in the rest cache, and its length.
struct Block {
    ring_at: usize,
    node_at: usize,
    cache_at: usize,
    len: usize,
}

/// The band a kind's rows are computed in: its first row, its window of the site ring, and
/// the chunk's own rows.
struct Band<'a> {
    b: isize,
    w: usize,
    own: &'a Range<usize>,
}

/// Where a chunk's walk keeps each site row: bands of `band` rows from row `first` on, band
/// `k` in window `k % windows` of the site ring.
struct SiteWindows {
    first: isize,
    band: usize,
    windows: usize,
}

impl SiteWindows {
    /// The window and the row in it of site row `r`.
    #[inline(always)]
    fn of(&self, r: isize) -> (usize, usize) {
        let k = (r - self.first) as usize;
        ((k / self.band) % self.windows, k % self.band)
    }
}

/// What one block of a batched kind writes: the ring of site-row fluxes, the slot values of
/// stencils formed before the kernel, and the kernels' density scratch.
struct BlockBuffers<'a, T> {
    ring: &'a mut [T],
    values: &'a mut [T],
    densities: &'a mut [T],
}

/// What the block-kernel calls of one block write: the site ring's flux rows and each
/// evaluation's row of site densities.
struct KernelOut<'a, T> {
    ring: &'a mut [T],
    densities: &'a mut [T],
}

/// Worker buffers per plan, indexed by rayon thread index modulo this: more than any pool
/// here has threads, so no two workers share one (buffers are allocated on first use).
const SCRATCH_SLOTS: usize = 64;

/// Sites per block-kernel call: as long as a band, so that a call's set-up (slicing rows, the
/// vectoriser's overlap checks, the scalar remainder) is a small share; a block's slot and
/// flux rows still stay in the second-level cache.
const BATCH: usize = 2048;

/// One worker's buffers, all structure-of-arrays (component `c` of a row is a contiguous run):
/// the window of transposed node rows, the ring of site-row fluxes, a block of slot values,
/// the gather accumulator, and a block of jets and fluxes for kinds that run site by site.
struct Scratch<T, const M: usize, const N: usize> {
    /// The window of transposed node rows ([`NodeRows`]) for one potential's own pass.
    nodes: Vec<T>,
    /// The site ring: site row `rho` of window `w` of ring slot `s`, component `c`, at
    /// [`Layout::ring_row`].
    ring: Vec<T>,
    /// Slot `s` of a block, component `c`: `(s * N + c) * BATCH`.
    values: Vec<T>,
    /// Each evaluation's site densities over a band, for the rows' energies: evaluation `k`
    /// of a kind at `k * band * padded_row`, places as in a window of the site ring.
    densities: Vec<T>,
    /// The energies of a band's rows.
    band_energy: Vec<T>,
    /// One row of force, component `c` of the row's node `j` at `c * row_len + j`.
    acc: Vec<T>,
    jets: Vec<Jet<T, M, N>>,
    rests: Vec<Jet<T, M, N>>,
    fluxes: Vec<Flux<T, M, N>>,
}

/// The lengths of a worker's buffers.
#[derive(Clone, Copy)]
struct ScratchLen {
    nodes: usize,
    ring: usize,
    values: usize,
    densities: usize,
    acc: usize,
}

impl<T: Real, const M: usize, const N: usize> Scratch<T, M, N> {
    fn empty() -> Self {
        Self {
            nodes: Vec::new(),
            ring: Vec::new(),
            values: Vec::new(),
            densities: Vec::new(),
            band_energy: Vec::new(),
            acc: Vec::new(),
            jets: Vec::new(),
            rests: Vec::new(),
            fluxes: Vec::new(),
        }
    }

    fn ensure(&mut self, len: ScratchLen) {
        let fit = |v: &mut Vec<T>, n: usize| {
            if v.len() != n {
                v.clear();
                v.resize(n, T::ZERO);
            }
        };
        fit(&mut self.nodes, len.nodes);
        fit(&mut self.ring, len.ring);
        fit(&mut self.values, len.values);
        fit(&mut self.densities, len.densities);
        fit(&mut self.acc, len.acc);
        if self.jets.len() != BLOCK {
            self.jets = vec![Jet::zero(); BLOCK];
            self.rests = vec![Jet::zero(); BLOCK];
            self.fluxes = vec![Flux::zero(); BLOCK];
        }
    }
}

/// Writes component rows `values[c * stride ..]` into slot `key` of `jets[j]`, the slot
/// chosen once for the block.
#[inline(always)]
fn put_block<T: Real, const M: usize, const N: usize>(
    jets: &mut [Jet<T, M, N>],
    key: SlotAt,
    values: &[T],
    stride: usize,
) {
    let at = |j: usize| -> [T; N] { core::array::from_fn(|c| values[c * stride + j]) };
    match key {
        SlotAt::Value => jets.iter_mut().enumerate().for_each(|(j, t)| t.r = at(j)),
        SlotAt::D1(a) => jets
            .iter_mut()
            .enumerate()
            .for_each(|(j, t)| t.d1[a] = at(j)),
        SlotAt::D2(a, b) if a == b => jets.iter_mut().enumerate().for_each(|(j, t)| {
            t.d2[a][a] = at(j);
        }),
        SlotAt::D2(a, b) => jets.iter_mut().enumerate().for_each(|(j, t)| {
            let v = at(j);
            t.d2[a][b] = v;
            t.d2[b][a] = v;
        }),
    }
}

/// Writes each site's stored rest value into slot `key` of `rests[j]`.
#[inline(always)]
fn put_rest_block<T: Real, const M: usize, const N: usize>(
    rests: &mut [Jet<T, M, N>],
    key: SlotAt,
    values: impl Iterator<Item = [T; N]>,
) {
    match key {
        SlotAt::Value => rests.iter_mut().zip(values).for_each(|(j, v)| j.r = v),
        SlotAt::D1(a) => rests.iter_mut().zip(values).for_each(|(j, v)| j.d1[a] = v),
        SlotAt::D2(a, b) if a == b => rests.iter_mut().zip(values).for_each(|(j, v)| {
            j.d2[a][a] = v;
        }),
        SlotAt::D2(a, b) => rests.iter_mut().zip(values).for_each(|(j, v)| {
            j.d2[a][b] = v;
            j.d2[b][a] = v;
        }),
    }
}

/// The window of transposed node rows a chunk's walk keeps: global node row `row` at window
/// row `row - first_row`, each row padded as the site rings are (line `l` of a row from
/// `Layout::line_pad_base[l]` on), so that a stencil tap is one fixed offset from a site's
/// place and a run of sites over several rows reads every tap as one contiguous row.
/// Component `c` of window place `k` is `data[c * comp_stride + k]`.
struct NodeRows<'a, T> {
    data: &'a [T],
    first_row: isize,
    padded_row: usize,
    comp_stride: usize,
}

impl<T> NodeRows<'_, T> {
    /// The window place of padded in-row place `pad` of global row `row`.
    #[inline(always)]
    fn place(&self, row: usize, pad: usize) -> usize {
        (row as isize - self.first_row) as usize * self.padded_row + pad
    }

    /// Where, in `data`, component 0 of the node that `tap` reads for the site based at window
    /// place `at` is; component `c` is `c * comp_stride` further.
    #[inline(always)]
    fn tap_start(&self, tap: &Tap, at: usize) -> usize {
        at.wrapping_add_signed(tap.offset)
    }
}

/// The node rows of one block: component `c` of the node row a tap reads, over the block's
/// `len` sites from the site based at window place `at`; and from them, an evaluation's body
/// slots formed inside its kernel, in each [`InKernel`] form.
struct BlockRows<'n, 'd, T> {
    nodes: &'n NodeRows<'d, T>,
    at: usize,
    len: usize,
}

impl<'d, T: Real> BlockRows<'_, 'd, T> {
    #[inline(always)]
    fn row(&self, tap: &Tap, c: usize) -> &'d [T] {
        let start = self.nodes.tap_start(tap, self.at) + c * self.nodes.comp_stride;
        &self.nodes.data[start..start + self.len]
    }

    /// Every slot one signed sum of `P` positive and `Q` negative taps.
    #[inline(always)]
    fn signed<const P: usize, const Q: usize, const N: usize>(
        &self,
        body: &[SlotPlan<T>],
        be: &BatchEval,
    ) -> SignedSlots<'d, T, N, P, Q> {
        let mut slots = [SignedSlot::<T, N, P, Q>::empty(); MAX_SIGNED_READS];
        for (slot, &s) in slots.iter_mut().zip(&be.body) {
            let taps = &body[s].taps;
            let (pos, neg) = taps.sources.split_at(P);
            slot.scale = taps.groups[0].scale;
            for c in 0..N {
                for t in 0..P {
                    slot.pos[c][t] = self.row(&pos[t], c);
                }
                for t in 0..Q {
                    slot.neg[c][t] = self.row(&neg[t], c);
                }
            }
        }
        SignedSlots {
            slots,
            count: be.body.len(),
        }
    }

    /// Every slot a second difference, its centre once.
    #[inline(always)]
    fn centred<const N: usize>(
        &self,
        body: &[SlotPlan<T>],
        be: &BatchEval,
    ) -> CentredSlots<'d, T, N> {
        let signed = self.signed::<2, 2, N>(body, be);
        CentredSlots {
            slots: signed.slots.map(CentredSlot::from),
            count: signed.count,
        }
    }

    /// A face's slots from its four shared corners.
    #[inline(always)]
    fn corners<const N: usize>(
        &self,
        body: &[SlotPlan<T>],
        be: &BatchEval,
    ) -> CornerSlots<'d, T, N> {
        let first = &body[be.body[0]];
        let second = be.body.get(1).map(|&s| &body[s]);
        let taps = corner_order(first, second);
        let mut corners = [[&[] as &[T]; 4]; N];
        for (c, row) in corners.iter_mut().enumerate() {
            for (k, tap) in taps.iter().enumerate() {
                row[k] = self.row(tap, c);
            }
        }
        let scale = |sp: &SlotPlan<T>| sp.taps.groups[0].scale;
        CornerSlots {
            scales: [scale(first), second.map_or(T::ZERO, scale)],
            corners,
            count: be.body.len(),
        }
    }
}

/// The values of one slot at `len` sites from the site based at node-window place `at` on:
/// component `c` into `out[c * stride ..][..len]`, each a straight pass of the slot's signed
/// sum over node rows.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fill_slot<T: Real, const N: usize>(
    taps: &SignedSum<T, Tap>,
    nodes: &NodeRows<'_, T>,
    at: usize,
    len: usize,
    out: &mut [T],
    stride: usize,
) {
    let rows = Rows {
        len,
        components: N,
        out_stride: stride,
        src_stride: nodes.comp_stride,
    };
    let src = |tap: &Tap| -> &[T] { &nodes.data[nodes.tap_start(tap, at)..] };
    combine_rows(taps, src, out, rows, true);
}

/// Where a gather writes.
enum GatherOut<'a, T> {
    /// The padded, coordinate-major gather rows (see [`write_rows`]).
    Rows(&'a mut [T]),
    /// One node row of the force itself, its `[T; N]` one after another: a row of one line
    /// gathered alone, stored from the gather's pass. A burst of stores interleaving
    /// coordinate-major rows into a force too large for the caches costs more than the
    /// strided stores of the pass, whose misses overlap its arithmetic.
    Force(&'a mut [T]),
}

impl<T> GatherOut<'_, T> {
    fn reborrow(&mut self) -> GatherOut<'_, T> {
        match self {
            GatherOut::Rows(acc) => GatherOut::Rows(acc),
            GatherOut::Force(f) => GatherOut::Force(f),
        }
    }
}

/// Node rows at least this long, where a row is one line, are gathered one by one straight
/// into the force; shorter ones share a pass (see [`walk_chunk`]). On a sheet of stretch,
/// shear and bending, rows of 256 nodes run faster one by one, rows of 64 about 5 % slower
/// (a pass's set-up over too few nodes).
const ROW_BY_ROW: usize = 128;

/// [`Plan::gather_rows`] for any transposed stencils `gather` whose sources `source` places
/// in a site ring (several potentials' rings, for a fused pass).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gather_sum<'r, T: Real, E, const N: usize>(
    lay: &Layout,
    gather: &PlannedSum<T, E>,
    source: impl Fn(&E) -> (&'r [T], GatherSource),
    i: usize,
    rows: usize,
    sites: &SiteWindows,
    out: GatherOut<'_, T>,
    first: bool,
) {
    let (pr, stride) = (lay.padded_row, lay.band_places);
    let start = lay.line_pad_base[0];
    let end = (rows - 1) * pr + lay.line_pad_base[lay.lines_per_row - 1] + lay.line_len;
    let shape = Rows {
        len: end - start,
        components: N,
        out_stride: stride,
        src_stride: stride,
    };
    // Where site rows `i + 1`, `i`, `i - 1` (row deltas -1, 0, 1) lie: window and row.
    let around = [-1isize, 0, 1].map(|d| sites.of(i as isize - d));
    let src = |e: &E| -> &'r [T] {
        let (ring, e) = source(e);
        let (w, rho) = around[(e.row_delta + 1) as usize];
        let base =
            (lay.ring_row(e.ring_slot, 0, w, rho, N) + start).wrapping_add_signed(-e.pad_offset);
        &ring[base..]
    };
    match out {
        GatherOut::Rows(acc) => {
            combine_rows_planned::<T, E, 1>(gather, src, &mut acc[start..], shape, first)
        }
        GatherOut::Force(force) => {
            debug_assert!(rows == 1 && lay.lines_per_row == 1);
            let shape = Rows {
                out_stride: 1,
                ..shape
            };
            combine_rows_planned::<T, E, N>(gather, src, force, shape, first);
        }
    }
}

/// Interleaves node rows from the coordinate-major, padded gather rows `acc` (component `c`
/// of the group's row `g`, padded place `k` at `c * stride + g * padded_row + k`) into `force`
/// (the group's rows, one after another).
#[inline(always)]
fn write_rows<T: Real, const N: usize>(lay: &Layout, acc: &[T], force: &mut [[T; N]]) {
    let (stride, pr, len) = (lay.band_places, lay.padded_row, lay.line_len);
    for (g, row) in force.chunks_exact_mut(lay.row_len).enumerate() {
        for (line, &pad) in row.chunks_exact_mut(len).zip(&lay.line_pad_base) {
            // All components of a node at once: one pass, each store a whole node.
            let at = g * pr + pad;
            let src: [&[T]; N] = core::array::from_fn(|c| &acc[c * stride + at..][..len]);
            for (j, f) in line.iter_mut().enumerate() {
                for c in 0..N {
                    f[c] = src[c][j];
                }
            }
        }
    }
}

/// The inverse of [`write_rows`]: `force` into the gather rows `acc`.
#[inline(always)]
fn read_rows<T: Real, const N: usize>(lay: &Layout, force: &[[T; N]], acc: &mut [T]) {
    let (stride, pr, len) = (lay.band_places, lay.padded_row, lay.line_len);
    for (g, row) in force.chunks_exact(lay.row_len).enumerate() {
        for (line, &pad) in row.chunks_exact(len).zip(&lay.line_pad_base) {
            let at = g * pr + pad;
            for c in 0..N {
                let dst = &mut acc[c * stride + at..][..len];
                for (d, f) in dst.iter_mut().zip(line) {
                    *d = f[c];
                }
            }
        }
    }
}

/// The block-kernel plans of a kind's evaluations, or nothing (the kind runs site by site)
/// unless every evaluation qualifies: its term reads neither `q` nor `t`, each of its slots
/// resolves to one slot (no inner sums), its body slots are distinct, its rows (body slots
/// times `N`, and rest-cache rows) are at most [`MAX_ROWS`], and the potential offers both
/// [`Potential::term_rest_block`] and [`Potential::term_flux_block_from`] for the term.
fn batch_evals<T: Real, const M: usize, const N: usize, P: Potential<T, M, N>>(
    potential: &P,
    body: &[SlotAt],
    rest: &[SlotAt],
    evals: &[(usize, Vec<usize>)],
) -> Vec<BatchEval> {
    let mut out = Vec::new();
    let mut cache_at = 0;
    for (term, index) in evals {
        let info = &potential.terms()[*term];
        if info.uses_q || info.uses_t {
            return Vec::new();
        }
        let outer = info.outer as usize;
        let find = |reads: &[Slot], slots: &[SlotAt]| -> Option<Vec<usize>> {
            if reads.len() * N > MAX_ROWS {
                return None;
            }
            reads
                .iter()
                .map(|&r| match resolve_slot(r, outer, index, M)[..] {
                    [one] => slots.iter().position(|&s| s == one),
                    _ => None,
                })
                .collect()
        };
        let (Some(b), Some(r)) = (find(info.reads, body), find(info.rest_reads, rest)) else {
            return Vec::new();
        };
        let cache_rows = info.cache_rows(N);
        if cache_rows > MAX_ROWS {
            return Vec::new();
        }
        let mut order: Vec<(usize, usize)> = b.iter().enumerate().map(|(k, &s)| (s, k)).collect();
        order.sort();
        if order.windows(2).any(|w| w[0].0 == w[1].0) {
            return Vec::new();
        }
        let empty: &[T] = &[];
        let reads = vec![empty; b.len() * N];
        let rests = vec![empty; r.len() * N];
        let cache = vec![empty; cache_rows];
        let flux_at = vec![0; b.len() * N];
        let mut cache_out: Vec<&mut [T]> = (0..cache_rows).map(|_| Default::default()).collect();
        let offered = potential
            .term_rest_block(*term, index, &rests, &mut cache_out, 0)
            .is_some()
            && potential
                .term_flux_block_from::<_, false, false>(
                    *term,
                    index,
                    &RowSlots::new(&reads),
                    &cache,
                    &mut [],
                    &flux_at,
                    &vec![T::ONE; b.len()],
                    &mut [],
                    0,
                )
                .is_some();
        if !offered {
            return Vec::new();
        }
        let fresh = !out
            .iter()
            .any(|e: &BatchEval| e.body.iter().any(|s| b.contains(s)));
        out.push(BatchEval {
            body: b,
            rest: r,
            order,
            cache_at,
            cache_rows,
            fresh,
            orders: SlotOrders::of_reads(info.reads),
        });
        cache_at += cache_rows;
    }
    out
}

/// The body slots of a batched kind whose flux rows must be cleared before its evaluations
/// run: those no evaluation writes fresh (first, with `FRESH`).
fn cleared_slots(slots: usize, batch: &[BatchEval]) -> Vec<usize> {
    (0..slots)
        .filter(|s| {
            !batch
                .iter()
                .find(|e| e.body.contains(s))
                .is_some_and(|e| e.fresh)
        })
        .collect()
}

/// The stencil shapes a block kernel call forms inside its site loop (monomorphised in
/// [`Plan::block_batched`]), as `(positive, negative)` node rows per component: edges and
/// central differences `(1, 1)`, values `(1, 0)`, midpoints `(2, 0)`, and `(2, 2)` where each
/// evaluation reads one slot (second differences list their centre twice). The two slots of
/// a face, eight rows a component as signed sums, share four corner rows instead
/// ([`InKernel::Corners`]).
const SIGNED_SHAPES: [(usize, usize); 4] = [(1, 1), (1, 0), (2, 0), (2, 2)];

/// The common signed-sum shape of a batched kind's body slots, where there is one in
/// [`SIGNED_SHAPES`] and no evaluation reads more than [`MAX_SIGNED_READS`] slots.
fn signed_shape<T: Real>(body: &[SlotPlan<T>], batch: &[BatchEval]) -> Option<(usize, usize)> {
    if batch.is_empty() || batch.iter().any(|b| b.body.len() > MAX_SIGNED_READS) {
        return None;
    }
    let shape = |sp: &SlotPlan<T>| match sp.taps.groups[..] {
        [g] => Some((g.pos, g.neg)),
        _ => None,
    };
    let first = shape(body.first()?)?;
    // Four rows a component only for one slot a kernel.
    let narrow = first.0 + first.1 <= 2 || batch.iter().all(|b| b.body.len() == 1);
    (narrow && SIGNED_SHAPES.contains(&first) && body.iter().all(|sp| shape(sp) == Some(first)))
        .then_some(first)
}

/// How a batched kind's body slots are formed inside its block kernels.
#[derive(Clone, Copy, Debug, PartialEq)]
enum InKernel {
    /// Every slot one signed sum of this `(positive, negative)` shape ([`SignedSlot`]).
    Signed(usize, usize),
    /// Every slot a second difference, shape `(2, 2)` with its negative taps one node, the
    /// centre ([`CentredSlot`]).
    Centred,
    /// Two slots over the same four corners ([`CornerSlots`]): the slots of a face.
    Corners,
}

impl InKernel {
    /// The [`SlotSource::ORDERS`] of the way's slot source.
    fn orders(self) -> SlotOrders {
        match self {
            InKernel::Signed(p, q) => signed_orders(p, q),
            InKernel::Centred => CENTRED_ORDERS,
            InKernel::Corners => CORNER_ORDERS,
        }
    }
}

/// [`in_kernel_shape`] where its slot source stands for every evaluation's reads (the
/// kernels have no code for the others); otherwise the slots are formed in rows first.
fn in_kernel<T: Real>(body: &[SlotPlan<T>], batch: &[BatchEval]) -> Option<InKernel> {
    in_kernel_shape(body, batch).filter(|way| batch.iter().all(|b| way.orders().contains(b.orders)))
}

/// [`signed_shape`], or [`InKernel::Corners`] where the kind has two body slots, each one
/// group of two positive and two negative taps over the same four distinct corners, split
/// crosswise (each of one slot's sides holds one corner of each of the other's).
fn in_kernel_shape<T: Real>(body: &[SlotPlan<T>], batch: &[BatchEval]) -> Option<InKernel> {
    if let Some((p, q)) = signed_shape(body, batch) {
        let centred = body.iter().all(|sp| {
            let neg = &sp.taps.sources[p..];
            neg.iter().all(|t| t.offset == neg[0].offset)
        });
        return Some(if (p, q) == (2, 2) && centred {
            InKernel::Centred
        } else {
            InKernel::Signed(p, q)
        });
    }
    let [a, b] = body else { return None };
    let sides = |sp: &SlotPlan<T>| -> Option<([isize; 2], [isize; 2])> {
        match sp.taps.groups[..] {
            [g] if (g.pos, g.neg) == (2, 2) => {
                let o = |k: usize| sp.taps.sources[k].offset;
                Some(([o(0), o(1)], [o(2), o(3)]))
            }
            _ => None,
        }
    };
    let ((ap, an), (bp, bn)) = (sides(a)?, sides(b)?);
    let mut all = [ap[0], ap[1], an[0], an[1]];
    all.sort();
    let mut other = [bp[0], bp[1], bn[0], bn[1]];
    other.sort();
    let distinct = all.windows(2).all(|w| w[0] != w[1]);
    let crosswise = ap.iter().filter(|o| bp.contains(o)).count() == 1;
    (!batch.is_empty() && distinct && all == other && crosswise).then_some(InKernel::Corners)
}

/// The gather of a face kind whose kernels store its two slots paired
/// ([`Potential::term_flux_block_from`]'s `PAIRED`): the sum `P = u + v` of read 0's and read
/// 1's fluxes in read 0's slot rows and the difference `Q = u − v` in read 1's. Each corner
/// takes `±u ± v`, so it reads `±P` where both signs agree and `±Q` where they differ: one
/// tap a corner instead of two. `None` unless every evaluation reads both slots in one order
/// and each slot's transposed stencil is one unit group (its scale folded into the fluxes)
/// over the same four corners, two with either sign.
fn paired_gather<T: Real>(
    transposed: &[SignedSum<T, GatherSource>],
    batch: &[BatchEval],
) -> Option<SignedSum<T, GatherSource>> {
    let order = &batch.first()?.body;
    if order.len() != 2 || batch.iter().any(|b| &b.body != order) {
        return None;
    }
    let (u, v) = (&transposed[order[0]], &transposed[order[1]]);
    let unit = |t: &SignedSum<T, GatherSource>| matches!(t.groups[..], [g] if (g.pos, g.neg) == (2, 2) && g.scale == T::ONE);
    if !unit(u) || !unit(v) {
        return None;
    }
    let place = |e: &GatherSource| (e.row_delta, e.pad_offset);
    let sign = |t: &SignedSum<T, GatherSource>, e: &GatherSource| -> Option<bool> {
        let k = t.sources.iter().position(|f| place(f) == place(e))?;
        Some(k < 2)
    };
    // For each of P and Q: its positive and its negative corner.
    let (mut p, mut q) = ([None, None], [None, None]);
    for e in &u.sources {
        let (su, sv) = (sign(u, e)?, sign(v, e)?);
        let row = if su == sv { &mut p } else { &mut q };
        let side = &mut row[usize::from(!su)];
        if side.is_some() {
            return None;
        }
        *side = Some(place(e));
    }
    let ([Some(p0), Some(p1)], [Some(q0), Some(q1)]) = (p, q) else {
        return None;
    };
    let source = |slot: usize, (row_delta, pad_offset): (isize, isize)| GatherSource {
        ring_slot: transposed[slot].sources[0].ring_slot,
        row_delta,
        pad_offset,
    };
    let group = Group {
        scale: T::ONE,
        pos: 1,
        neg: 1,
    };
    Some(SignedSum {
        groups: vec![group, group],
        sources: vec![
            source(order[0], p0),
            source(order[0], p1),
            source(order[1], q0),
            source(order[1], q1),
        ],
    })
}

/// The corner taps of a [`InKernel::Corners`] kind for an evaluation reading slots `first`
/// and then `second` (if any), in [`CornerSlots`] order: `first` is `(c0 + c1) − (c2 + c3)`,
/// `second` `(c0 + c2) − (c1 + c3)`.
fn corner_order<T: Real>(first: &SlotPlan<T>, second: Option<&SlotPlan<T>>) -> [Tap; 4] {
    let t = |k: usize| first.taps.sources[k];
    let Some(second) = second else {
        return [t(0), t(1), t(2), t(3)];
    };
    let second_pos = |tap: &Tap| {
        second.taps.sources[..2]
            .iter()
            .any(|s| s.offset == tap.offset)
    };
    let ([p0, p1], [n0, n1]) = ([t(0), t(1)], [t(2), t(3)]);
    let (c0, c1) = if second_pos(&p0) { (p0, p1) } else { (p1, p0) };
    let (c2, c3) = if second_pos(&n0) { (n0, n1) } else { (n1, n0) };
    [c0, c1, c2, c3]
}

/// Rows of slot values as a [`SlotSource`]: read `k` is `rows[k * N .. (k + 1) * N]`.
struct ValueRows<'a, T> {
    rows: [&'a [T]; MAX_ROWS],
    count: usize,
}

impl<'a, T: Real, const N: usize> SlotSource<'a, T, N> for ValueRows<'a, T> {
    type Rows = [&'a [T]; N];

    #[inline(always)]
    fn rows(&self, read: usize, sites: usize) -> [&'a [T]; N] {
        crate::kernel::rows(&self.rows[..self.count], read * N, sites)
    }

    fn row_count(&self) -> usize {
        self.count
    }
}

/// Everything about a potential's discretisation that does not depend on the kernel type.
struct Plan<T, const M: usize, const N: usize> {
    grid: Grid<T, M>,
    layout: Layout,
    kinds: Vec<Kind<T, M, N>>,
    /// The transposed stencils of every body slot: node `n`'s force is this sum of flux rows.
    gather: PlannedSum<T, GatherSource>,
    scratch_len: ScratchLen,
    volume: T,
    scratch: Vec<Mutex<Scratch<T, M, N>>>,
    /// The density summed over each row's sites, written by the chunk that owns the row, as
    /// the bits of its `f64` value (exact for `f32` too): an atomic store per row, not a lock.
    row_energy: Vec<AtomicU64>,
}

/// The value of a slot at the site based at node `g`, from positions in node order: the same
/// operations as [`fill_slot`] at that site, so that the rest shape's slots and the body's
/// agree bit for bit and `E_h(s) = 0` exactly.
#[inline(always)]
fn gather_slot<T: Real, const N: usize>(
    points: &SignedSum<T, isize>,
    x: &[[T; N]],
    g: usize,
) -> [T; N] {
    combine_points(points, |&o| x[g.wrapping_add_signed(o)])
}

#[inline(always)]
fn put<T: Real, const M: usize, const N: usize>(jet: &mut Jet<T, M, N>, key: SlotAt, v: [T; N]) {
    match key {
        SlotAt::Value => jet.r = v,
        SlotAt::D1(a) => jet.d1[a] = v,
        SlotAt::D2(a, b) => {
            jet.d2[a][b] = v;
            jet.d2[b][a] = v;
        }
    }
}

/// Zeroes slot `key` of every flux, the slot chosen once for the block.
#[inline(always)]
fn clear_block<T: Real, const M: usize, const N: usize>(fluxes: &mut [Flux<T, M, N>], key: SlotAt) {
    let z = [T::ZERO; N];
    match key {
        SlotAt::Value => fluxes.iter_mut().for_each(|f| f.r = z),
        SlotAt::D1(a) => fluxes.iter_mut().for_each(|f| f.d1[a] = z),
        SlotAt::D2(a, b) if a == b => fluxes.iter_mut().for_each(|f| f.d2[a][a] = z),
        SlotAt::D2(a, b) => fluxes.iter_mut().for_each(|f| {
            f.d2[a][b] = z;
            f.d2[b][a] = z;
        }),
    }
}

/// The flux of the jet entry a slot's stencil produced times `scale` (the slot's
/// [`Kind::flux_scale`]), for every site of a block, the slot chosen once, into component
/// rows `out[c * stride ..]`; `d2[a][b]` and `d2[b][a]` are the same stencil, so their fluxes
/// add.
#[inline(always)]
fn take_block<T: Real, const M: usize, const N: usize>(
    fluxes: &[Flux<T, M, N>],
    key: SlotAt,
    scale: T,
    out: &mut [T],
    stride: usize,
) {
    for c in 0..N {
        let out = out[c * stride..].iter_mut().zip(fluxes);
        match key {
            SlotAt::Value => out.for_each(|(o, f)| *o = scale * f.r[c]),
            SlotAt::D1(a) => out.for_each(|(o, f)| *o = scale * f.d1[a][c]),
            SlotAt::D2(a, b) if a == b => out.for_each(|(o, f)| *o = scale * f.d2[a][a][c]),
            SlotAt::D2(a, b) => out.for_each(|(o, f)| *o = scale * (f.d2[a][b][c] + f.d2[b][a][c])),
        }
    }
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    fn new<P: Potential<T, M, N>>(grid: &Grid<T, M>, potential: &P) -> Result<Self> {
        for info in potential.terms() {
            if let Some(axis) = info.max_fixed_axis() {
                if axis >= M {
                    return Err(Error::FixedAxis {
                        potential: potential.name(),
                        term: info.source,
                        axis,
                        m: M,
                    });
                }
            }
        }
        potential.check_dimensions()?;
        potential.check_coefficients()?;

        let counts = grid.counts();
        let strides = grid.strides();
        let spacing = grid.spacing();
        let in_row: Range<usize> = if M >= 2 { 1..M } else { 0..M };
        let rows = if M >= 2 { counts[0] } else { 1 };
        let row_len = grid.len() / rows;
        let line_len = counts.last().copied().unwrap_or(1);
        let lines_per_row = row_len / line_len;
        let mut pad_strides = [0usize; M];
        let mut padded_row = 1usize;
        for a in in_row.clone().rev() {
            pad_strides[a] = padded_row;
            padded_row *= counts[a] + 2;
        }
        let line_pad_base: Vec<usize> = (0..lines_per_row)
            .map(|l| {
                let p = grid.multi_index(l * line_len);
                in_row
                    .clone()
                    .map(|a| (p[a] + 1) * pad_strides[a])
                    .sum::<usize>()
            })
            .collect();
        let band = (BAND_SITES / padded_row).clamp(1, rows.max(1));
        let mut layout = Layout {
            rows,
            row_len,
            line_len,
            lines_per_row,
            padded_row,
            line_pad_base,
            node_lo: 0,
            node_hi: 0,
            band,
            windows: if band == 1 { 3 } else { 2 },
            scalar_bytes: std::mem::size_of::<T>(),
            band_places: 0,
            cache_len: 0,
        };
        layout.band_places = layout.skewed(band * padded_row);
        layout.cache_len = layout.skewed(rows * padded_row);

        // Group (term, assignment) pairs by staggered axes and stencil points.
        type Key<const M: usize> = ([bool; M], Vec<[isize; M]>);
        let mut keys: Vec<Key<M>> = Vec::new();
        struct Proto {
            body: Vec<SlotAt>,
            rest: Vec<SlotAt>,
            evals: Vec<(usize, Vec<usize>)>,
            uses_q: bool,
        }
        let mut protos: Vec<Proto> = Vec::new();
        for (term, info) in potential.terms().iter().enumerate() {
            for index in info.assignments(M) {
                let pl = place::<M>(info, &index);
                let mut points: Vec<[isize; M]> = pl
                    .body
                    .iter()
                    .chain(pl.rest.iter())
                    .flat_map(|&s| slot_stencil(s, &pl.staggered, &spacing))
                    .map(|p| p.offset)
                    .collect();
                if points.is_empty() {
                    points.push([0; M]);
                }
                points.sort();
                points.dedup();
                let key = (pl.staggered, points);
                let k = match keys.iter().position(|k| *k == key) {
                    Some(k) => k,
                    None => {
                        keys.push(key);
                        protos.push(Proto {
                            body: Vec::new(),
                            rest: Vec::new(),
                            evals: Vec::new(),
                            uses_q: false,
                        });
                        protos.len() - 1
                    }
                };
                let p = &mut protos[k];
                p.body.extend(pl.body);
                p.rest.extend(pl.rest);
                p.evals.push((term, index));
                p.uses_q |= info.uses_q;
            }
        }

        let linear = |o: &[isize; M]| -> isize { (0..M).map(|a| o[a] * strides[a] as isize).sum() };
        let row_of = |o: &[isize; M]| -> isize {
            if M >= 2 {
                o[0]
            } else {
                0
            }
        };
        let pad_of = |o: &[isize; M]| -> isize {
            in_row.clone().map(|a| o[a] * pad_strides[a] as isize).sum()
        };
        let volume = grid.cell_volume();

        let mut kinds = Vec::new();
        let mut gather = SignedSum {
            groups: Vec::new(),
            sources: Vec::new(),
        };
        let mut ring_slots = 0;
        for ((staggered, points), mut proto) in keys.into_iter().zip(protos) {
            proto.body.sort();
            proto.body.dedup();
            proto.rest.sort();
            proto.rest.dedup();
            let plan_slots = |slots: &[SlotAt]| -> Vec<SlotPlan<T>> {
                slots
                    .iter()
                    .map(|&key| {
                        let stencil: Vec<_> = slot_stencil(key, &staggered, &spacing)
                            .iter()
                            .map(|p| (p.offset, p.weight))
                            .collect();
                        let sum = SignedSum::factorise(&stencil);
                        SlotPlan {
                            key,
                            points: sum.map(linear),
                            taps: sum.map(|o| Tap {
                                offset: row_of(o) * padded_row as isize + pad_of(o),
                            }),
                        }
                    })
                    .collect()
            };
            let body = plan_slots(&proto.body);
            let rest = plan_slots(&proto.rest);
            let batch = batch_evals(potential, &proto.body, &proto.rest, &proto.evals);
            let mut in_kernel = in_kernel(&body, &batch);
            let mut flux_scale = Vec::with_capacity(proto.body.len());
            let mut transposed_slots = Vec::with_capacity(proto.body.len());
            for (s, &key) in proto.body.iter().enumerate() {
                // `∂E_h/∂x_n = V Σ_sites w_p flux(n - p)`: the slot's stencil, transposed and
                // scaled by `-V`.
                let stencil: Vec<_> = slot_stencil(key, &staggered, &spacing)
                    .iter()
                    .map(|p| (p.offset, p.weight))
                    .collect();
                let mut transposed = SignedSum::factorise(&stencil)
                    .map(|o| GatherSource {
                        ring_slot: ring_slots + s,
                        row_delta: row_of(o),
                        pad_offset: pad_of(o),
                    })
                    .scaled(-volume);
                // A one-group stencil's scale moves into the slot's fluxes, which the kernels
                // multiply at no extra cost a site, so the gather only adds and subtracts.
                flux_scale.push(match &mut transposed.groups[..] {
                    [one] => std::mem::replace(&mut one.scale, T::ONE),
                    _ => T::ONE,
                });
                transposed_slots.push(transposed);
            }
            // A face's two slots are stored as their sum and difference where the kernels can
            // ([`paired_gather`]); a face whose evaluations do not all read both slots in one
            // order forms its slots in rows first instead.
            let paired = (in_kernel == Some(InKernel::Corners))
                .then(|| paired_gather(&transposed_slots, &batch))
                .flatten();
            if in_kernel == Some(InKernel::Corners) && paired.is_none() {
                in_kernel = None;
            }
            let first_source = gather.sources.len();
            match paired {
                Some(pair) => gather.extend(pair),
                None => transposed_slots.into_iter().for_each(|t| gather.extend(t)),
            }
            // A node at padded in-row place `p` reads this kind's flux rows at `p - offset`.
            let read_offsets: Vec<isize> = gather.sources[first_source..]
                .iter()
                .map(|e| e.pad_offset)
                .collect();
            let mut indices = Vec::new();
            let cleared = cleared_slots(body.len(), &batch);
            let evals = proto
                .evals
                .into_iter()
                .map(|(term, index)| {
                    let start = indices.len();
                    indices.extend(index);
                    (term, start..indices.len())
                })
                .collect();

            // The sites: base nodes whose every stencil point is a node in Q.
            let exists = |g: usize| -> bool {
                let p = grid.multi_index(g);
                points.iter().all(|o| {
                    (0..M).all(|a| {
                        let c = p[a] as isize + o[a];
                        c >= 0 && (c as usize) < counts[a]
                    }) && grid.inside()[g.wrapping_add_signed(linear(o))]
                })
            };
            let mut runs = Vec::new();
            let mut line_runs = vec![0];
            let mut sites = 0;
            for line in 0..rows * lines_per_row {
                let first = line * line_len;
                let mut c = 0;
                while c < line_len {
                    if exists(first + c) {
                        let start = c;
                        while c < line_len && exists(first + c) {
                            c += 1;
                        }
                        runs.push(Run {
                            start: first + start,
                            len: c - start,
                            rest_at: sites,
                        });
                        sites += c - start;
                    } else {
                        c += 1;
                    }
                }
                line_runs.push(runs.len());
            }
            let in_line = |l: usize| {
                runs[line_runs[l]..line_runs[l + 1]]
                    .iter()
                    .map(move |run| (run.start - l * line_len, run.len))
            };
            // The rows with sites, and whether all their lines have the same runs (the rows of
            // edges and faces along the first axis stop one short of the grid's).
            let lines = line_runs.len() - 1;
            let has_runs = |l: usize| line_runs[l + 1] > line_runs[l];
            let first_line = (0..lines).find(|&l| has_runs(l)).unwrap_or(0);
            let last_line = (0..lines).rev().find(|&l| has_runs(l)).unwrap_or(0);
            let site_rows = first_line / lines_per_row..last_line / lines_per_row + 1;
            let same_lines = (site_rows.start * lines_per_row..site_rows.end * lines_per_row)
                .all(|l| in_line(l).eq(in_line(first_line)));
            let mut row_runs = Vec::new();
            let mut gaps = Vec::new();
            if same_lines {
                let mut covered = 0;
                for &base in &layout.line_pad_base {
                    for (c0, len) in in_line(first_line) {
                        gaps.extend(covered..base + c0);
                        row_runs.push((base + c0, len));
                        covered = base + c0 + len;
                    }
                }
                gaps.extend(covered..padded_row);
                // Only the places some node's gather reads need zeros; the gather's values at
                // other places (the pads) are never stored.
                let is_node_place = |p: isize| {
                    layout.line_pad_base.iter().any(|&b| {
                        let b = b as isize;
                        (b..b + line_len as isize).contains(&p)
                    })
                };
                gaps.retain(|&g| read_offsets.iter().any(|&o| is_node_place(g as isize + o)));
            }
            let row_lo = points.iter().map(row_of).min().unwrap_or(0);
            let row_hi = points.iter().map(row_of).max().unwrap_or(0);
            let n_body = body.len();
            kinds.push(Kind {
                shift: site_shift(&staggered, &spacing),
                row_lo,
                row_hi,
                body,
                rest,
                evals,
                indices,
                batch,
                in_kernel,
                cleared,
                uses_q: proto.uses_q,
                runs,
                line_runs,
                same_lines,
                site_rows,
                row_runs,
                gaps,
                flux_scale,
                rest_data: Vec::new(),
                cache_data: Vec::new(),
                first_slot: ring_slots,
                sites,
            });
            ring_slots += n_body;
        }

        layout.node_lo = kinds
            .iter()
            .map(|k| (-k.row_lo).max(0) as usize)
            .max()
            .unwrap_or(0);
        layout.node_hi = kinds
            .iter()
            .map(|k| k.row_hi.max(0) as usize)
            .max()
            .unwrap_or(0);
        let band_places = layout.band_places;
        let scratch_len = ScratchLen {
            nodes: layout.node_comp_stride(layout.node_lo, layout.node_hi) * N,
            ring: ring_slots * layout.windows * N * band_places,
            values: kinds.iter().map(|k| k.body.len()).max().unwrap_or(0).max(1) * N * BATCH,
            densities: kinds.iter().map(|k| k.evals.len()).max().unwrap_or(0) * band_places,
            acc: N * band_places,
        };
        let warm = rayon::current_num_threads().min(SCRATCH_SLOTS);
        let scratch = (0..SCRATCH_SLOTS)
            .map(|i| {
                let mut s = Scratch::empty();
                if i < warm {
                    s.ensure(scratch_len);
                }
                Mutex::new(s)
            })
            .collect();
        let row_energy = (0..layout.rows).map(|_| AtomicU64::new(0)).collect();
        Ok(Self {
            grid: grid.clone(),
            layout,
            kinds,
            gather: PlannedSum::new(gather, GatherSource::offset_to),
            scratch_len,
            volume,
            scratch,
            row_energy,
        })
    }

    /// Stores the rest shape's slots at every site and, for batched kinds, every
    /// evaluation's rest cache ([`Potential::term_rest_block`]).
    fn set_rest<P: Potential<T, M, N>>(&mut self, p: &P, rest: &[[T; N]]) {
        let cache_len = self.layout.cache_len();
        let lay = &self.layout;
        for kind in &mut self.kinds {
            let Kind {
                rest: rest_slots,
                runs,
                rest_data,
                cache_data,
                evals,
                indices,
                batch,
                sites,
                ..
            } = kind;
            let (sites, nr) = (*sites, rest_slots.len());
            rest_data.clear();
            rest_data.resize(sites * nr, [T::ZERO; N]);
            for run in runs.iter() {
                for j in 0..run.len {
                    for (s, sp) in rest_slots.iter().enumerate() {
                        rest_data[s * sites + run.rest_at + j] =
                            gather_slot(&sp.points, rest, run.start + j);
                    }
                }
            }
            let rows: usize = batch.iter().map(|b| b.cache_rows).sum();
            cache_data.clear();
            cache_data.resize(rows * cache_len, T::ZERO);
            if batch.is_empty() || sites == 0 {
                continue;
            }
            // The rest slots of one batch of sites, coordinate-major.
            let mut values = vec![T::ZERO; nr.max(1) * N * BATCH];
            for run in runs.iter() {
                for b0 in (0..run.len).step_by(BATCH) {
                    let len = BATCH.min(run.len - b0);
                    for s in 0..nr {
                        for j in 0..len {
                            let v = rest_data[s * sites + run.rest_at + b0 + j];
                            for c in 0..N {
                                values[(s * N + c) * BATCH + j] = v[c];
                            }
                        }
                    }
                    let place = lay.cache_place(run.start) + b0;
                    for ((term, range), be) in evals.iter().zip(batch.iter()) {
                        let reads: Vec<&[T]> = be
                            .rest
                            .iter()
                            .flat_map(|&s| (0..N).map(move |c| (s * N + c) * BATCH))
                            .map(|at| &values[at..at + len])
                            .collect();
                        let rows = &mut cache_data
                            [be.cache_at * cache_len..(be.cache_at + be.cache_rows) * cache_len];
                        let mut cache: Vec<&mut [T]> = rows
                            .chunks_mut(cache_len)
                            .map(|row| &mut row[place..place + len])
                            .collect();
                        p.term_rest_block(*term, &indices[range.clone()], &reads, &mut cache, len)
                            .expect("a rest block kernel offered at set-up");
                    }
                }
            }
        }
    }

    fn site_q(&self, kind: &Kind<T, M, N>, g: usize) -> [T; M] {
        let q = self.grid.q(g);
        core::array::from_fn(|a| q[a] + kind.shift[a])
    }

    /// The densities of one potential summed over the sites of rows `rows` (no fluxes).
    fn density_rows<P: Potential<T, M, N>>(
        &self,
        p: &P,
        x: &[[T; N]],
        t: T,
        rows: Range<usize>,
    ) -> T {
        let lay = &self.layout;
        let mut total = T::ZERO;
        for kind in &self.kinds {
            let mut jet = Jet::<T, M, N>::zero();
            let mut rest = Jet::<T, M, N>::zero();
            jet.t = t;
            let lines = rows.start * lay.lines_per_row..rows.end * lay.lines_per_row;
            let runs = &kind.runs[kind.line_runs[lines.start]..kind.line_runs[lines.end]];
            for run in runs {
                for j in 0..run.len {
                    let g = run.start + j;
                    for sp in &kind.body {
                        put(&mut jet, sp.key, gather_slot(&sp.points, x, g));
                    }
                    for (s, sp) in kind.rest.iter().enumerate() {
                        put(
                            &mut rest,
                            sp.key,
                            kind.rest_data[s * kind.sites + run.rest_at + j],
                        );
                    }
                    if kind.uses_q {
                        jet.q = self.site_q(kind, g);
                    }
                    for (term, range) in &kind.evals {
                        total += p.term_density(*term, &kind.indices[range.clone()], &jet, &rest);
                    }
                }
            }
        }
        total
    }

    /// Site rows `b..e` (one band, at most [`Layout::band`] rows) of every kind into window `w`
    /// of the site ring, from the node rows in `nodes`, and the densities of the chunk's own
    /// rows among them into the plan's row energies.
    ///
    /// A batched kind whose lines all have the same runs covers the band's rows with one run
    /// of block kernel calls from its first site to its last: the places between (paddings,
    /// sites that do not exist) are computed too, from what the windows hold there; those
    /// some node's gather reads are then zeroed, and their densities are never summed. Other
    /// kinds run row by row and run by run. Either way a row's density is summed evaluation
    /// by evaluation and run by run, so it does not depend on how the rows were banded.
    #[allow(clippy::too_many_arguments)]
    fn site_band<P: Potential<T, M, N>>(
        &self,
        p: &P,
        t: T,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
        scratch: &mut Scratch<T, M, N>,
    ) {
        let lay = &self.layout;
        let pr = lay.padded_row;
        let Scratch {
            ring,
            values,
            densities,
            band_energy,
            jets,
            rests,
            fluxes,
            ..
        } = scratch;
        band_energy.clear();
        band_energy.resize(lay.band, T::ZERO);
        for kind in &self.kinds {
            // The site rows the gather of the chunk's own node rows reads.
            let need = (own.start as isize - kind.row_hi)..(own.end as isize - kind.row_lo);
            let here = b.max(need.start)..e.min(need.end);
            // Rows the gather reads but where the kind has no sites read zero; with the same
            // runs on every line, rows without sites are the ones outside `site_rows`.
            let sites = if kind.same_lines {
                kind.site_rows.clone()
            } else {
                0..lay.rows
            };
            for r in here.clone() {
                if r < sites.start as isize || r >= sites.end as isize {
                    self.zero_places(kind, ring, w, (r - b) as usize, 0..pr);
                }
            }
            let valid = here.start.max(sites.start as isize) as usize
                ..(here.end.max(0) as usize).min(sites.end);
            if valid.is_empty() {
                continue;
            }
            let band = Band { b, w, own };
            if !kind.batch.is_empty() && kind.same_lines {
                let bufs = BlockBuffers {
                    ring,
                    values,
                    densities,
                };
                self.rows_batched(p, kind, &band, valid, nodes, bufs, band_energy);
                continue;
            }
            for r in valid {
                let rho = (r as isize - b) as usize;
                let counted = own.contains(&r);
                let zero = |ring: &mut [T], pad: usize, from: usize, to: usize| {
                    if from < to && !kind.same_lines {
                        self.zero_places(kind, ring, w, rho, pad + from..pad + to);
                    }
                };
                let nr = kind.rest.len();
                if kind.batch.is_empty() {
                    for jet in jets.iter_mut() {
                        jet.t = t;
                    }
                }
                for l in 0..lay.lines_per_row {
                    let line = r * lay.lines_per_row + l;
                    let first = line * lay.line_len;
                    let pad = lay.line_pad_base[l];
                    let mut cursor = 0;
                    for run in &kind.runs[kind.line_runs[line]..kind.line_runs[line + 1]] {
                        let c0 = run.start - first;
                        zero(ring, pad, cursor, c0);
                        cursor = c0 + run.len;
                        if !kind.batch.is_empty() {
                            let mut b0 = 0;
                            while b0 < run.len {
                                let len = BATCH.min(run.len - b0);
                                let place = pad + c0 + b0;
                                let at = Block {
                                    ring_at: rho * pr + place,
                                    node_at: nodes.place(r, place),
                                    cache_at: r * pr + place,
                                    len,
                                };
                                let bufs = BlockBuffers {
                                    ring,
                                    values,
                                    densities,
                                };
                                self.block_batched(p, kind, w, &at, nodes, bufs);
                                b0 += len;
                            }
                            continue;
                        }
                        let mut b0 = 0;
                        while b0 < run.len {
                            let len = BLOCK.min(run.len - b0);
                            let g = run.start + b0;
                            let node_at = nodes.place(r, pad + c0 + b0);
                            let (jets, rests, fluxes) =
                                (&mut jets[..len], &mut rests[..len], &mut fluxes[..len]);
                            for sp in &kind.body {
                                fill_slot::<T, N>(&sp.taps, nodes, node_at, len, values, BLOCK);
                                put_block(jets, sp.key, values, BLOCK);
                                clear_block(fluxes, sp.key);
                            }
                            if nr > 0 {
                                for (s, sp) in kind.rest.iter().enumerate() {
                                    let rd = &kind.rest_data[s * kind.sites + run.rest_at + b0..];
                                    put_rest_block(rests, sp.key, rd[..len].iter().copied());
                                }
                            }
                            if kind.uses_q {
                                for (j, jet) in jets.iter_mut().enumerate() {
                                    jet.q = self.site_q(kind, g + j);
                                }
                            }
                            // Evaluation by evaluation, so that the term and its index are
                            // invariant in the site loop and the inlined kernel's `match` and
                            // index loads leave it.
                            let mut dens = T::ZERO;
                            for (term, range) in &kind.evals {
                                let index = &kind.indices[range.clone()];
                                for ((jet, rest), flux) in
                                    jets.iter().zip(rests.iter()).zip(fluxes.iter_mut())
                                {
                                    dens += p.term_flux(*term, index, jet, rest, flux);
                                }
                            }
                            if counted {
                                band_energy[rho] += dens;
                            }
                            for (s, sp) in kind.body.iter().enumerate() {
                                let base =
                                    lay.ring_row(kind.first_slot + s, 0, w, rho, N) + pad + c0 + b0;
                                let scale = kind.flux_scale[s];
                                take_block(
                                    fluxes,
                                    sp.key,
                                    scale,
                                    &mut ring[base..],
                                    lay.band_places,
                                );
                            }
                            b0 += len;
                        }
                    }
                    zero(ring, pad, cursor, lay.line_len);
                }
                if counted && !kind.batch.is_empty() {
                    let runs = (0..lay.lines_per_row).flat_map(|l| {
                        let line = r * lay.lines_per_row + l;
                        let (first, pad) = (line * lay.line_len, lay.line_pad_base[l]);
                        kind.runs[kind.line_runs[line]..kind.line_runs[line + 1]]
                            .iter()
                            .map(move |run| (pad + run.start - first, run.len))
                    });
                    self.add_rows_density::<1>(kind, densities, rho, runs, &mut band_energy[rho..]);
                }
            }
        }
        for (rho, r) in (b..e).enumerate() {
            if r >= 0 && own.contains(&(r as usize)) {
                self.set_row_energy(r as usize, band_energy[rho]);
            }
        }
    }

    /// Zeroes padded in-row places `places` of site row `rho` of window `w`, for every body
    /// slot and component of `kind`: places the gather reads where no site is.
    fn zero_places(
        &self,
        kind: &Kind<T, M, N>,
        ring: &mut [T],
        w: usize,
        rho: usize,
        places: Range<usize>,
    ) {
        for s in 0..kind.body.len() {
            for c in 0..N {
                let base = self.layout.ring_row(kind.first_slot + s, c, w, rho, N);
                ring[base + places.start..base + places.end].fill(T::ZERO);
            }
        }
    }

    /// Adds the densities of the `K` site rows from `rho` of a band of a batched kind to
    /// `energy[..K]`: every evaluation's site densities over the rows' `runs` (padded in-row
    /// place, length; the same runs for each of the rows), one sum per evaluation and run in
    /// that order, so a row's energy does not depend on how the rows were banded or how many
    /// were summed at once ([`sums_in_lanes`] keeps each row's bits).
    fn add_rows_density<const K: usize>(
        &self,
        kind: &Kind<T, M, N>,
        densities: &[T],
        rho: usize,
        runs: impl Iterator<Item = (usize, usize)> + Clone,
        energy: &mut [T],
    ) {
        let (pr, band_places) = (self.layout.padded_row, self.layout.band_places);
        let energy = &mut energy[..K];
        for k in 0..kind.evals.len() {
            for (place, len) in runs.clone() {
                let at = k * band_places + rho * pr + place;
                let rows: [&[T]; K] = core::array::from_fn(|j| &densities[at + j * pr..]);
                for (e, sum) in energy.iter_mut().zip(sums_in_lanes(rows, len)) {
                    *e += sum;
                }
            }
        }
    }

    /// Rows `valid` of a band of a batched kind whose lines all have the same runs: block
    /// kernel calls over one run of places from the first row's first site to the last row's
    /// last, then the places between sites zeroed, then the densities of the chunk's own
    /// rows summed into `band_energy`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rows_batched<P: Potential<T, M, N>>(
        &self,
        p: &P,
        kind: &Kind<T, M, N>,
        band: &Band<'_>,
        valid: Range<usize>,
        nodes: &NodeRows<'_, T>,
        bufs: BlockBuffers<'_, T>,
        band_energy: &mut [T],
    ) {
        let (Some(&(first_pad, _)), Some(&(last_pad, last_len))) =
            (kind.row_runs.first(), kind.row_runs.last())
        else {
            return;
        };
        let lay = &self.layout;
        let pr = lay.padded_row;
        let BlockBuffers {
            ring,
            values,
            densities,
        } = bufs;
        let rho0 = (valid.start as isize - band.b) as usize;
        let rho1 = rho0 + valid.len();
        let start = rho0 * pr + first_pad;
        let end = (rho1 - 1) * pr + last_pad + last_len;
        let node_start = nodes.place(valid.start, first_pad);
        let cache_start = valid.start * pr + first_pad;
        let mut o = start;
        while o < end {
            let len = BATCH.min(end - o);
            let at = Block {
                ring_at: o,
                node_at: node_start + (o - start),
                cache_at: cache_start + (o - start),
                len,
            };
            let bufs = BlockBuffers {
                ring,
                values,
                densities,
            };
            self.block_batched(p, kind, band.w, &at, nodes, bufs);
            o += len;
        }
        // A few places a row, so stores one by one rather than fills; each place's index
        // checked once for all of the kind's slots and components.
        let comp_stride = lay.band_places;
        for rho in rho0..rho1 {
            for &g in &kind.gaps {
                let at = rho * pr + g;
                if at < start || at >= end {
                    continue;
                }
                for s in 0..kind.body.len() {
                    let base = lay.ring_row(kind.first_slot + s, 0, band.w, 0, N) + at;
                    for c in 0..N {
                        ring[base + c * comp_stride] = T::ZERO;
                    }
                }
            }
        }
        // The chunk's own rows of these, two to a call, then any last.
        let own = valid.start.max(band.own.start)..valid.end.min(band.own.end);
        let mut rho = rho0 + own.start.saturating_sub(valid.start);
        let rho_end = rho + own.len();
        let runs = kind.row_runs.iter().copied();
        while rho + 2 <= rho_end {
            self.add_rows_density::<2>(kind, densities, rho, runs.clone(), &mut band_energy[rho..]);
            rho += 2;
        }
        if rho < rho_end {
            self.add_rows_density::<1>(kind, densities, rho, runs, &mut band_energy[rho..]);
        }
    }

    /// One block of sites of a batched kind: the flux rows no evaluation writes fresh zeroed
    /// ([`cleared_slots`]), then one block kernel call per evaluation, the body slots formed
    /// inside the kernel where the kind has a [`signed_shape`] and written to `values` first
    /// otherwise; each evaluation's site densities into its row of `densities`.
    #[inline(always)]
    fn block_batched<P: Potential<T, M, N>>(
        &self,
        p: &P,
        kind: &Kind<T, M, N>,
        w: usize,
        at: &Block,
        nodes: &NodeRows<'_, T>,
        bufs: BlockBuffers<'_, T>,
    ) {
        let BlockBuffers {
            ring,
            values,
            densities,
        } = bufs;
        let lay = &self.layout;
        let len = at.len;
        for &s in &kind.cleared {
            for c in 0..N {
                let base = lay.ring_row(kind.first_slot + s, c, w, 0, N) + at.ring_at;
                ring[base..base + len].fill(T::ZERO);
            }
        }
        let rows = KernelOut { ring, densities };
        let block = BlockRows {
            nodes,
            at: at.node_at,
            len,
        };
        let body = &kind.body;
        match kind.in_kernel {
            Some(InKernel::Signed(1, 1)) => self
                .evals::<_, _, false>(p, kind, w, at, rows, |be| block.signed::<1, 1, N>(body, be)),
            Some(InKernel::Signed(1, 0)) => self
                .evals::<_, _, false>(p, kind, w, at, rows, |be| block.signed::<1, 0, N>(body, be)),
            Some(InKernel::Signed(2, 0)) => self
                .evals::<_, _, false>(p, kind, w, at, rows, |be| block.signed::<2, 0, N>(body, be)),
            Some(InKernel::Signed(2, 2)) => self
                .evals::<_, _, false>(p, kind, w, at, rows, |be| block.signed::<2, 2, N>(body, be)),
            Some(InKernel::Centred) => {
                self.evals::<_, _, false>(p, kind, w, at, rows, |be| block.centred::<N>(body, be))
            }
            Some(InKernel::Corners) => {
                self.evals::<_, _, true>(p, kind, w, at, rows, |be| block.corners::<N>(body, be))
            }
            _ => {
                for (s, sp) in kind.body.iter().enumerate() {
                    let out = &mut values[s * N * BATCH..(s + 1) * N * BATCH];
                    fill_slot::<T, N>(&sp.taps, nodes, at.node_at, len, out, BATCH);
                }
                let values = &*values;
                self.evals::<_, _, false>(p, kind, w, at, rows, |be| {
                    let mut rows: [&[T]; MAX_ROWS] = [&[]; MAX_ROWS];
                    for (k, &s) in be.body.iter().enumerate() {
                        for c in 0..N {
                            rows[k * N + c] = &values[(s * N + c) * BATCH..][..len];
                        }
                    }
                    ValueRows {
                        rows,
                        count: be.body.len() * N,
                    }
                })
            }
        }
    }

    /// One block kernel call per evaluation of a batched kind, its body slots from
    /// `source(evaluation)`, its fluxes added into window `w` of the site ring, its site
    /// densities into its row of `out.densities`.
    #[inline(always)]
    fn evals<'a, K: Potential<T, M, N>, S: SlotSource<'a, T, N>, const PAIRED: bool>(
        &self,
        p: &K,
        kind: &Kind<T, M, N>,
        w: usize,
        at: &Block,
        out: KernelOut<'_, T>,
        mut source: impl FnMut(&BatchEval) -> S,
    ) {
        let lay = &self.layout;
        let (len, cache_len) = (at.len, lay.cache_len());
        let band_places = lay.band_places;
        let KernelOut { ring, densities } = out;
        let row_base =
            |s: usize, c: usize| lay.ring_row(kind.first_slot + s, c, w, 0, N) + at.ring_at;
        let empty: &[T] = &[];
        for (k, ((term, range), be)) in kind.evals.iter().zip(&kind.batch).enumerate() {
            let index = &kind.indices[range.clone()];
            let nb = be.body.len() * N;
            let reads = source(be);
            let mut cache = [empty; MAX_ROWS];
            for (j, row) in cache[..be.cache_rows].iter_mut().enumerate() {
                *row = &kind.cache_data[(be.cache_at + j) * cache_len + at.cache_at..][..len];
            }
            let mut flux_at = [0usize; MAX_ROWS];
            let mut scale = [T::ONE; MAX_ROWS];
            for &(s, r) in &be.order {
                for c in 0..N {
                    flux_at[r * N + c] = row_base(s, c);
                }
                scale[r] = kind.flux_scale[s];
            }
            let (cache, flux_at) = (&cache[..be.cache_rows], &flux_at[..nb]);
            let scale = &scale[..be.body.len()];
            let dens = &mut densities[k * band_places + at.ring_at..][..len];
            let offered = if be.fresh {
                p.term_flux_block_from::<S, true, PAIRED>(
                    *term, index, &reads, cache, ring, flux_at, scale, dens, len,
                )
            } else {
                p.term_flux_block_from::<S, false, PAIRED>(
                    *term, index, &reads, cache, ring, flux_at, scale, dens, len,
                )
            };
            offered.expect("a block kernel offered at set-up");
        }
    }

    /// The force of node rows `i..i + rows` from the site rows `i - 1 ..= i + rows` (where
    /// `sites` says they are; for more than one row all in one window), into `out`: the padded
    /// gather rows (see [`write_rows`]) or, for one row of one line, the force row itself. One
    /// pass per component and slot over every padded place of the rows, each source a
    /// contiguous run of ring rows (the places between lines and rows are summed too, from
    /// zeros, and not written out). `first` overwrites `out`, otherwise this adds to it.
    fn gather_rows(
        &self,
        i: usize,
        rows: usize,
        sites: &SiteWindows,
        ring: &[T],
        out: GatherOut<'_, T>,
        first: bool,
    ) {
        let source = |e: &GatherSource| (ring, *e);
        gather_sum::<T, GatherSource, N>(
            &self.layout,
            &self.gather,
            source,
            i,
            rows,
            sites,
            out,
            first,
        );
    }

    fn own_rows(&self, c: usize, chunk_rows: usize) -> Range<usize> {
        c * chunk_rows..((c + 1) * chunk_rows).min(self.layout.rows)
    }

    fn set_row_energy(&self, r: usize, e: T) {
        // Relaxed: the pool's join orders these stores before `sum_rows`.
        self.row_energy[r].store(e.to_f64().to_bits(), Ordering::Relaxed);
    }

    fn lock_scratch(&self) -> MutexGuard<'_, Scratch<T, M, N>> {
        let slot = rayon::current_thread_index().unwrap_or(0) % self.scratch.len();
        let mut guard = self.scratch[slot].lock().unwrap_or_else(|e| e.into_inner());
        guard.ensure(self.scratch_len);
        guard
    }

    fn chunk_force<P: Potential<T, M, N>>(
        &self,
        p: &P,
        x: &[[T; N]],
        t: T,
        own: Range<usize>,
        force: &mut [[T; N]],
        overwrite: bool,
    ) {
        let lay = &self.layout;
        let mut guard = self.lock_scratch();
        let scratch = &mut *guard;
        let mut nodes = std::mem::take(&mut scratch.nodes);
        let mut acc = std::mem::take(&mut scratch.acc);
        let mut one = OnePotential {
            plan: self,
            potential: p,
            t,
            scratch,
        };
        let buffers = ChunkBuffers {
            nodes: &mut nodes,
            acc: &mut acc,
        };
        walk_chunk(
            lay,
            (lay.node_lo, lay.node_hi),
            x,
            &own,
            buffers,
            force,
            overwrite,
            &mut one,
        );
        scratch.nodes = nodes;
        scratch.acc = acc;
    }

    /// `E_h`: the row energies summed in row order, times the cell volume, so that the
    /// result does not depend on how rows were cut into chunks.
    fn sum_rows(&self) -> T {
        let mut total = T::ZERO;
        for e in &self.row_energy {
            total += T::from_f64(f64::from_bits(e.load(Ordering::Relaxed)));
        }
        total * self.volume
    }
}

/// The object-safe face of one discretised potential: the hot loops inside are monomorphised
/// for the concrete kernel type.
trait AssembledPotential<T: Real, const M: usize, const N: usize>: Send + Sync {
    fn name(&self) -> &'static str;
    fn plan(&self) -> &Plan<T, M, N>;
    fn set_rest(&mut self, rest: &[[T; N]]);
    /// [`Plan::site_band`] with the concrete kernel, for a pass over several potentials.
    #[allow(clippy::too_many_arguments)]
    fn site_band_dyn(
        &self,
        t: T,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
        scratch: &mut Scratch<T, M, N>,
    );
    fn energy(&self, x: &[[T; N]], t: T) -> T;
    fn force(&self, x: &[[T; N]], t: T, force: &mut [[T; N]], overwrite: bool) -> T;
}

struct Assembled<T: Real, const M: usize, const N: usize, P> {
    potential: P,
    plan: Plan<T, M, N>,
}

impl<T: Real, const M: usize, const N: usize, P: Potential<T, M, N>> AssembledPotential<T, M, N>
    for Assembled<T, M, N, P>
{
    fn name(&self) -> &'static str {
        self.potential.name()
    }

    fn plan(&self) -> &Plan<T, M, N> {
        &self.plan
    }

    fn set_rest(&mut self, rest: &[[T; N]]) {
        self.plan.set_rest(&self.potential, rest);
    }

    fn site_band_dyn(
        &self,
        t: T,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
        scratch: &mut Scratch<T, M, N>,
    ) {
        self.plan
            .site_band(&self.potential, t, b, e, w, own, nodes, scratch)
    }

    fn energy(&self, x: &[[T; N]], t: T) -> T {
        let plan = &self.plan;
        let chunk_rows = plan.layout.chunk_rows();
        (0..plan.layout.rows)
            .into_par_iter()
            .with_min_len(chunk_rows)
            .for_each(|r| {
                let e = plan.density_rows(&self.potential, x, t, r..r + 1);
                plan.set_row_energy(r, e);
            });
        plan.sum_rows()
    }

    fn force(&self, x: &[[T; N]], t: T, force: &mut [[T; N]], overwrite: bool) -> T {
        let plan = &self.plan;
        let chunk_rows = plan.layout.chunk_rows();
        force
            .par_chunks_mut(chunk_rows * plan.layout.row_len)
            .enumerate()
            .for_each(|(c, f)| {
                let own = plan.own_rows(c, chunk_rows);
                plan.chunk_force(&self.potential, x, t, own, f, overwrite);
            });
        plan.sum_rows()
    }
}

/// One potential discretised on a grid with a rest shape: its discrete energy and the exact
/// gradient of it.
pub struct Assembly<T: Real, const M: usize, const N: usize> {
    inner: Box<dyn AssembledPotential<T, M, N>>,
}

impl<T: Real, const M: usize, const N: usize> Assembly<T, M, N> {
    /// Plans `potential` on `grid` and stores the rest shape's jets at every site.
    ///
    /// `rest` holds one position per grid node (nodes outside Q are not read). Fails if a term
    /// names an axis Q does not have, a coefficient is unusable, or `rest` has the wrong
    /// length or a non-finite position in Q.
    pub fn new<P: Potential<T, M, N> + 'static>(
        grid: &Grid<T, M>,
        potential: P,
        rest: &[[T; N]],
    ) -> Result<Self> {
        check_positions(grid, rest)?;
        let plan = Plan::new(grid, &potential)?;
        let mut inner = Box::new(Assembled { potential, plan });
        inner.set_rest(rest);
        Ok(Self { inner })
    }

    /// The potential's name.
    pub fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// Replaces the rest shape (recomputing the rest jets at every site).
    pub fn set_rest_shape(&mut self, rest: &[[T; N]]) -> Result<()> {
        check_positions(&self.inner.plan().grid, rest)?;
        self.inner.set_rest(rest);
        Ok(())
    }

    /// Number of sites over all site kinds (a term evaluated at several kinds counts each).
    pub fn site_count(&self) -> usize {
        self.inner.plan().kinds.iter().map(|k| k.sites).sum()
    }

    /// Number of site kinds (distinct placements of the potential's terms).
    pub fn kind_count(&self) -> usize {
        self.inner.plan().kinds.len()
    }

    /// `E_h(x)` at time `t`. `x` has one entry per grid node (entries outside Q are not
    /// read).
    pub fn energy(&self, x: &[[T; N]], t: T) -> Result<T> {
        self.check_len(x.len(), StatePart::Position)?;
        Ok(self.inner.energy(x, t))
    }

    /// Writes `-∇E_h(x)` into `force` (every node; zero where no site reaches) and returns
    /// `E_h(x)`.
    pub fn force(&self, x: &[[T; N]], t: T, force: &mut [[T; N]]) -> Result<T> {
        self.check_len(x.len(), StatePart::Position)?;
        self.check_len(force.len(), StatePart::Force)?;
        Ok(self.inner.force(x, t, force, true))
    }

    /// Adds `-∇E_h(x)` to `force` and returns `E_h(x)`.
    pub fn add_force(&self, x: &[[T; N]], t: T, force: &mut [[T; N]]) -> Result<T> {
        self.check_len(x.len(), StatePart::Position)?;
        self.check_len(force.len(), StatePart::Force)?;
        Ok(self.inner.force(x, t, force, false))
    }

    /// The grid this potential is planned on.
    pub fn grid(&self) -> &Grid<T, M> {
        &self.inner.plan().grid
    }

    pub(crate) fn energy_unchecked(&self, x: &[[T; N]], t: T) -> T {
        self.inner.energy(x, t)
    }

    pub(crate) fn force_unchecked(
        &self,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        overwrite: bool,
    ) -> T {
        self.inner.force(x, t, force, overwrite)
    }

    fn check_len(&self, got: usize, part: StatePart) -> Result<()> {
        let expected = self.inner.plan().grid.len();
        if got == expected {
            Ok(())
        } else {
            Err(Error::StateLength {
                part,
                expected,
                got,
            })
        }
    }
}

/// What a chunk's walk does at each row, for one potential or for all of a model's.
trait RowWork<T: Real> {
    /// Computes site rows `b..e` into window `w` of the site rings (and records the energies
    /// of those that are among `own`).
    fn site_band(
        &mut self,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
    );
    /// Gathers node rows `i..i + rows` into `out`, overwriting it if `first`.
    fn gather_rows(
        &mut self,
        i: usize,
        rows: usize,
        sites: &SiteWindows,
        out: GatherOut<'_, T>,
        first: bool,
    );
}

/// A chunk's own buffers: the window of transposed node rows and the gather row.
struct ChunkBuffers<'a, T> {
    nodes: &'a mut [T],
    acc: &'a mut [T],
}

/// One chunk's walk over its rows `own`, band by band: transposes the node rows a band's
/// sites read into the node window (they reach `reach.0` rows below and `reach.1` above;
/// when the window is full its last rows move to its front), computes the band's site rows,
/// then gathers every node row whose site rows `i - 1 ..= i + 1` are all computed and writes
/// it into `force` (the chunk's rows), overwriting or adding. Adding starts from the force
/// row itself, so that each entry of the sum is added to it in the same order whether the
/// potentials run one by one or in one fused pass.
#[allow(clippy::too_many_arguments)]
fn walk_chunk<T: Real, const N: usize>(
    lay: &Layout,
    reach: (usize, usize),
    x: &[[T; N]],
    own: &Range<usize>,
    buffers: ChunkBuffers<'_, T>,
    force: &mut [[T; N]],
    overwrite: bool,
    work: &mut impl RowWork<T>,
) {
    let ChunkBuffers { nodes, acc } = buffers;
    let (pr, row_len, line_len) = (lay.padded_row, lay.row_len, lay.line_len);
    let (lo, hi) = (reach.0 as isize, reach.1 as isize);
    let capacity = lay.node_window_rows(reach.0, reach.1);
    let comp_stride = lay.node_comp_stride(reach.0, reach.1);
    let sites = SiteWindows {
        first: own.start as isize - 1,
        band: lay.band,
        windows: lay.windows,
    };
    let end = own.end as isize + 1;
    let row_by_row = lay.lines_per_row == 1 && lay.row_len >= ROW_BY_ROW;
    // The window holds node rows `first_row..filled`.
    let mut first_row = sites.first - lo;
    let mut filled = first_row;
    let mut next = own.start;
    let (mut b, mut k) = (sites.first, 0);
    while b < end {
        let e = (b + lay.band as isize).min(end);
        if e + hi > first_row + capacity as isize {
            let keep_from = b - lo;
            let (shift, keep) = (
                (keep_from - first_row) as usize,
                (filled - keep_from) as usize,
            );
            for c in 0..N {
                let base = c * comp_stride;
                nodes.copy_within(base + shift * pr..base + (shift + keep) * pr, base);
            }
            first_row = keep_from;
        }
        while filled < e + hi {
            if filled >= 0 && (filled as usize) < lay.rows {
                let q = filled as usize;
                let src = &x[q * row_len..(q + 1) * row_len];
                let at = (filled - first_row) as usize * pr;
                for (l, &pad) in lay.line_pad_base.iter().enumerate() {
                    let line = &src[l * line_len..(l + 1) * line_len];
                    // All components of a node at once: one pass, each load a whole node.
                    let mut comps = nodes.chunks_exact_mut(comp_stride);
                    let dst: [&mut [T]; N] = core::array::from_fn(|_| {
                        let comp = comps.next().expect("one part of the window a component");
                        &mut comp[at + pad..][..line_len]
                    });
                    for (j, v) in line.iter().enumerate() {
                        for c in 0..N {
                            dst[c][j] = v[c];
                        }
                    }
                }
            }
            filled += 1;
        }
        let view = NodeRows {
            data: nodes,
            first_row,
            padded_row: pr,
            comp_stride,
        };
        work.site_band(b, e, k % lay.windows, own, &view);
        // Node row `i` is complete once site row `i + 1` is computed. Long rows of one line
        // are gathered one by one, straight into the force. Otherwise the rows whose site
        // rows are all in this band's window are gathered together; the one or two before
        // them read the previous window too, and are gathered one by one.
        while next < own.end && next as isize + 2 <= e {
            let rows = if row_by_row || next as isize <= b {
                1
            } else {
                ((e - 1) as usize - next).min(own.end - next)
            };
            let f = &mut force[(next - own.start) * row_len..][..rows * row_len];
            // Every row of `row_by_row` is such a row.
            if rows == 1 && lay.lines_per_row == 1 {
                let out = GatherOut::Force(f.as_flattened_mut());
                work.gather_rows(next, 1, &sites, out, overwrite);
            } else {
                if !overwrite {
                    read_rows(lay, f, acc);
                }
                work.gather_rows(next, rows, &sites, GatherOut::Rows(acc), overwrite);
                write_rows(lay, acc, f);
            }
            next += rows;
        }
        b = e;
        k += 1;
    }
}

/// One potential's rows, with its concrete kernel.
struct OnePotential<'a, T: Real, const M: usize, const N: usize, P> {
    plan: &'a Plan<T, M, N>,
    potential: &'a P,
    t: T,
    scratch: &'a mut Scratch<T, M, N>,
}

impl<T: Real, const M: usize, const N: usize, P: Potential<T, M, N>> RowWork<T>
    for OnePotential<'_, T, M, N, P>
{
    fn site_band(
        &mut self,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
    ) {
        self.plan
            .site_band(self.potential, self.t, b, e, w, own, nodes, self.scratch);
    }

    fn gather_rows(
        &mut self,
        i: usize,
        rows: usize,
        sites: &SiteWindows,
        out: GatherOut<'_, T>,
        first: bool,
    ) {
        self.plan
            .gather_rows(i, rows, sites, &self.scratch.ring, out, first);
    }
}

/// All potentials of a fused pass, each with its own locked scratch.
struct AllPotentials<'a, 'g, T: Real, const M: usize, const N: usize> {
    assemblies: &'a [Assembly<T, M, N>],
    guards: &'a mut [Option<MutexGuard<'g, Scratch<T, M, N>>>; MAX_FUSED],
    /// [`Fused::gather`].
    gather: Option<&'a PlannedSum<T, (usize, GatherSource)>>,
    t: T,
}

impl<T: Real, const M: usize, const N: usize> RowWork<T> for AllPotentials<'_, '_, T, M, N> {
    fn site_band(
        &mut self,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
    ) {
        for (a, g) in self.assemblies.iter().zip(self.guards.iter_mut()) {
            let scratch = g.as_deref_mut().expect("locked for the chunk");
            a.inner.site_band_dyn(self.t, b, e, w, own, nodes, scratch);
        }
    }

    fn gather_rows(
        &mut self,
        i: usize,
        rows: usize,
        sites: &SiteWindows,
        mut out: GatherOut<'_, T>,
        first: bool,
    ) {
        fn ring<'r, T: Real, const M: usize, const N: usize>(
            g: &'r Option<MutexGuard<'_, Scratch<T, M, N>>>,
        ) -> &'r [T] {
            &g.as_deref().expect("locked for the chunk").ring
        }
        let Some(gather) = self.gather else {
            for (k, (a, g)) in self.assemblies.iter().zip(self.guards.iter()).enumerate() {
                let plan = a.inner.plan();
                plan.gather_rows(i, rows, sites, ring(g), out.reborrow(), first && k == 0);
            }
            return;
        };
        let mut rings: [&[T]; MAX_FUSED] = [&[]; MAX_FUSED];
        for (r, g) in rings.iter_mut().zip(self.guards.iter()) {
            if g.is_some() {
                *r = ring(g);
            }
        }
        let lay = &self.assemblies[0].inner.plan().layout;
        let source = |e: &(usize, GatherSource)| (rings[e.0], e.1);
        gather_sum::<T, _, N>(lay, gather, source, i, rows, sites, out, first);
    }
}

/// The most potentials one fused pass ([`Fused`]) takes.
const MAX_FUSED: usize = 8;

/// Several potentials on one grid in one pass: each chunk transposes every node row once,
/// computes every potential's site rows, gathers all of their fluxes into one coordinate-major
/// row and writes each force row once. Every node's force is the same sum in the same order
/// as evaluating the potentials one after another (first overwriting, the others adding), so
/// the result is bitwise that of [`Assembly::force`] followed by [`Assembly::add_force`].
pub(crate) struct Fused<T: Real> {
    node_lo: usize,
    node_hi: usize,
    /// Every potential's transposed stencils, in order, each source tagged with its
    /// potential: one gather for all, so that adjacent runs of different potentials share a
    /// pass over the force rows. `None` where the first potential gathers nothing (its gather
    /// clears the rows, which the others' first group would not).
    gather: Option<PlannedSum<T, (usize, GatherSource)>>,
    /// Per worker: the window of transposed node rows and the gather row.
    scratch: Vec<Mutex<(Vec<T>, Vec<T>)>>,
}

impl<T: Real> Fused<T> {
    /// A fused pass over `assemblies`, or `None` where fusing gains nothing (fewer than two)
    /// or cannot be done (more than [`MAX_FUSED`], or different row layouts).
    pub(crate) fn new<const M: usize, const N: usize>(
        assemblies: &[Assembly<T, M, N>],
    ) -> Option<Self> {
        if assemblies.len() < 2 || assemblies.len() > MAX_FUSED {
            return None;
        }
        let lay = |a: &Assembly<T, M, N>| {
            let l = &a.inner.plan().layout;
            (l.rows, l.row_len, l.padded_row, l.band)
        };
        let first = lay(&assemblies[0]);
        if assemblies.iter().any(|a| lay(a) != first) {
            return None;
        }
        let layouts = assemblies.iter().map(|a| &a.inner.plan().layout);
        let node_lo = layouts.clone().map(|l| l.node_lo).max().unwrap_or(0);
        let node_hi = layouts.map(|l| l.node_hi).max().unwrap_or(0);
        let scratch = (0..SCRATCH_SLOTS)
            .map(|_| Mutex::new((Vec::new(), Vec::new())))
            .collect();
        let plans = || assemblies.iter().map(|a| a.inner.plan());
        let gather = plans()
            .next()
            .filter(|p| !p.gather.sum.groups.is_empty())
            .map(|_| {
                let mut all = SignedSum {
                    groups: Vec::new(),
                    sources: Vec::new(),
                };
                for (k, plan) in plans().enumerate() {
                    all.extend(plan.gather.sum.map(|&e| (k, e)));
                }
                // Sources of different potentials lie in different rings.
                PlannedSum::new(all, |a, b| {
                    (a.0 == b.0).then(|| a.1.offset_to(&b.1)).flatten()
                })
            });
        Some(Self {
            node_lo,
            node_hi,
            gather,
            scratch,
        })
    }

    /// Writes `-∇E_h(x)` of all `assemblies` (those this pass was made for) into `force` and
    /// returns their summed energy, in the order of `assemblies`.
    pub(crate) fn force<const M: usize, const N: usize>(
        &self,
        assemblies: &[Assembly<T, M, N>],
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
    ) -> T {
        let lay = &assemblies[0].inner.plan().layout;
        let chunk_rows = lay.chunk_rows();
        force
            .par_chunks_mut(chunk_rows * lay.row_len)
            .enumerate()
            .for_each(|(c, f)| {
                let own = assemblies[0].inner.plan().own_rows(c, chunk_rows);
                self.chunk(assemblies, x, t, own, f);
            });
        let mut e = T::ZERO;
        for a in assemblies {
            e += a.inner.plan().sum_rows();
        }
        e
    }

    fn chunk<const M: usize, const N: usize>(
        &self,
        assemblies: &[Assembly<T, M, N>],
        x: &[[T; N]],
        t: T,
        own: Range<usize>,
        force: &mut [[T; N]],
    ) {
        let lay = &assemblies[0].inner.plan().layout;
        let window = lay.node_comp_stride(self.node_lo, self.node_hi) * N;
        let slot = rayon::current_thread_index().unwrap_or(0) % self.scratch.len();
        let mut mine = self.scratch[slot].lock().unwrap_or_else(|e| e.into_inner());
        let (nodes, acc) = &mut *mine;
        if nodes.len() != window {
            *nodes = vec![T::ZERO; window];
        }
        if acc.len() != N * lay.band_places {
            *acc = vec![T::ZERO; N * lay.band_places];
        }
        let mut guards: [Option<MutexGuard<'_, Scratch<T, M, N>>>; MAX_FUSED] = Default::default();
        for (g, a) in guards.iter_mut().zip(assemblies) {
            *g = Some(a.inner.plan().lock_scratch());
        }
        let mut all = AllPotentials {
            assemblies,
            guards: &mut guards,
            gather: self.gather.as_ref(),
            t,
        };
        let buffers = ChunkBuffers { nodes, acc };
        let reach = (self.node_lo, self.node_hi);
        walk_chunk(lay, reach, x, &own, buffers, force, true, &mut all);
    }
}

/// Checks a per-node position array: the right length, finite at every node in Q.
pub(crate) fn check_positions<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    rest: &[[T; N]],
) -> Result<()> {
    if rest.len() != grid.len() {
        return Err(Error::RestShapeLength {
            expected: grid.len(),
            got: rest.len(),
        });
    }
    for node in grid.nodes() {
        if let Some(component) = rest[node].iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFiniteRestShape { node, component });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::potential::{Axis, CoefficientError, TermInfo};

    /// A face's slot over corners at node offsets `r00, r10, r01, r11` (one step along the
    /// last axis is one place): `∂_0` or `∂_1` with spacing 1.
    fn face_slot(axis: usize, corners: [isize; 4]) -> SlotPlan<f64> {
        let w = if axis == 0 {
            [-0.5, 0.5, -0.5, 0.5]
        } else {
            [-0.5, -0.5, 0.5, 0.5]
        };
        let points: Vec<(isize, f64)> = corners.into_iter().zip(w).collect();
        let points = SignedSum::factorise(&points);
        SlotPlan {
            key: SlotAt::D1(axis),
            taps: points.map(|&offset| Tap { offset }),
            points,
        }
    }

    /// An evaluation reading `body`, slots of the orders `orders`.
    fn eval_of(body: Vec<usize>, orders: SlotOrders) -> BatchEval {
        let mut order: Vec<(usize, usize)> =
            body.iter().enumerate().map(|(k, &s)| (s, k)).collect();
        order.sort();
        BatchEval {
            rest: body.clone(),
            body,
            order,
            cache_at: 0,
            cache_rows: 0,
            fresh: true,
            orders,
        }
    }

    /// An evaluation reading first derivatives `body`.
    fn eval(body: Vec<usize>) -> BatchEval {
        eval_of(body, SlotOrders::FIRST)
    }

    /// Terms of a sheet for the gathers of plans: stretch-like, reading `∂_j r` (edges), and
    /// bending-like, reading `∂²_j r` (nodes). Only their reads matter here; no kernel runs.
    struct SheetReads(&'static [TermInfo]);

    const J: Axis = Axis::Index(0);
    static EDGES: TermInfo = TermInfo::reading(&[Slot::D1(J)], 1, 0);
    static BENDS: TermInfo = TermInfo::reading(&[Slot::D2(J, J)], 1, 0);
    static EDGES_AND_BENDS: [TermInfo; 2] = [EDGES, BENDS];

    impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for SheetReads {
        fn name(&self) -> &'static str {
            "sheet reads"
        }
        fn terms(&self) -> &'static [TermInfo] {
            self.0
        }
        fn term_density(&self, _: usize, _: &[usize], _: &Jet<T, M, N>, _: &Jet<T, M, N>) -> T {
            T::ZERO
        }
        fn term_flux(
            &self,
            _: usize,
            _: &[usize],
            _: &Jet<T, M, N>,
            _: &Jet<T, M, N>,
            _: &mut Flux<T, M, N>,
        ) -> T {
            T::ZERO
        }
        fn euler_lagrange(&self) -> &'static str {
            ""
        }
        fn euler_lagrange_latex(&self) -> &'static str {
            ""
        }
        fn check_coefficients(&self) -> std::result::Result<(), CoefficientError> {
            Ok(())
        }
    }

    /// On a sheet the gather reads the last axis's edges and second differences at
    /// consecutive places of one ring row, through one pointer: in a plan of its own and in
    /// a fused pass of several potentials alike (whose sources lie in different rings). The
    /// built-ins' shear joins the edges' run as two more edge-like groups only where its
    /// face slots are paired in a block kernel, which these terms have not.
    #[test]
    fn a_sheets_gather_reads_its_last_axis_at_consecutive_places() {
        let grid = Grid::<f64, 2>::from_box([0.0; 2], [1.0, 0.7], [11, 8]).unwrap();
        let rest: Vec<[f64; 3]> = (0..grid.len())
            .map(|i| {
                let q = grid.q(i);
                [q[0], q[1], 0.1 * q[0] * q[1]]
            })
            .collect();
        // Both axes' edges, then both axes' second differences: the last axis's of each at
        // consecutive places (bit 1).
        let want = [Some(((1, 1, 2, false, 0b10), Some((2, 2, 2, true, 0b10))))];
        let plan = Plan::<f64, 2, 3>::new(&grid, &SheetReads(&EDGES_AND_BENDS)).unwrap();
        assert_eq!(plan.gather.run_shapes(), want);
        // The same terms as two potentials, fused.
        let parts = [&EDGES, &BENDS]
            .map(|t| Assembly::new(&grid, SheetReads(std::slice::from_ref(t)), &rest).unwrap());
        let fused = Fused::new(&parts).expect("two potentials fuse");
        let gather = fused.gather.expect("the first potential gathers");
        assert_eq!(gather.run_shapes(), want);
    }

    /// Blocks of rows (components, slots, evaluations) lie `BLOCK_SKEW` bytes past a page
    /// multiple apart whatever the row length, band and scalar, at less than a page of memory
    /// more than their places.
    #[test]
    fn blocks_of_rows_lie_off_page_multiples() {
        for scalar_bytes in [4, 8] {
            for padded_row in [66, 258, 512, 1000, 1026] {
                for band in [1, 7, 8] {
                    let lay = Layout {
                        rows: 100,
                        row_len: padded_row - 2,
                        line_len: padded_row - 2,
                        lines_per_row: 1,
                        padded_row,
                        line_pad_base: vec![1],
                        node_lo: 1,
                        node_hi: 1,
                        band,
                        windows: 2,
                        scalar_bytes,
                        band_places: 0,
                        cache_len: 0,
                    };
                    let places = band * padded_row;
                    let skewed = lay.skewed(places);
                    assert!(skewed >= places && (skewed - places) * scalar_bytes < PAGE);
                    assert_eq!(skewed * scalar_bytes % PAGE, BLOCK_SKEW, "{places} places");
                }
            }
        }
    }

    /// The two slots of a face share their corners, whichever is read first; a second
    /// difference is formed with its centre once; other shapes keep their signed sums.
    #[test]
    fn kinds_form_their_slots_inside_the_kernel() {
        let corners = [0, 10, 1, 11];
        let face = [face_slot(0, corners), face_slot(1, corners)];
        assert_eq!(
            in_kernel(&face, &[eval(vec![0, 1])]),
            Some(InKernel::Corners)
        );
        assert_eq!(
            in_kernel(&face, &[eval(vec![1, 0]), eval(vec![0])]),
            Some(InKernel::Corners)
        );
        for (first, second) in [(0, 1), (1, 0)] {
            let (a, b) = (&face[first], &face[second]);
            let c = corner_order(a, Some(b)).map(|t| t.offset);
            let sign = |sp: &SlotPlan<f64>, o: isize| {
                let k = sp.taps.sources.iter().position(|t| t.offset == o).unwrap();
                if k < sp.taps.groups[0].pos {
                    1
                } else {
                    -1
                }
            };
            assert_eq!(c.map(|o| sign(a, o)), [1, 1, -1, -1], "first read");
            assert_eq!(c.map(|o| sign(b, o)), [1, -1, 1, -1], "second read");
        }
        // Two slots over different corners are no face.
        let apart = [face_slot(0, corners), face_slot(1, [0, 10, 2, 12])];
        assert_eq!(in_kernel(&apart, &[eval(vec![0, 1])]), None);

        let second = |offsets: [isize; 3]| {
            let points =
                SignedSum::factorise(&[(offsets[0], 1.0), (offsets[1], -2.0), (offsets[2], 1.0)]);
            SlotPlan {
                key: SlotAt::D2(0, 0),
                taps: points.map(|&offset| Tap { offset }),
                points,
            }
        };
        let bends = [second([-10, 0, 10])];
        let bend = || eval_of(vec![0], SlotOrders::SECOND);
        assert_eq!(in_kernel(&bends, &[bend()]), Some(InKernel::Centred));
        let edge = |a: isize| {
            let points = SignedSum::factorise(&[(a, -1.0), (a + 1, 1.0)]);
            SlotPlan {
                key: SlotAt::D1(1),
                taps: points.map(|&offset| Tap { offset }),
                points,
            }
        };
        assert_eq!(
            in_kernel(&[edge(0)], &[eval(vec![0])]),
            Some(InKernel::Signed(1, 1))
        );

        // A kind whose evaluation reads an order its slots' source does not stand for (the
        // kernels have no code for it there) forms its slots in rows instead.
        let first = SlotOrders::FIRST;
        assert_eq!(in_kernel(&bends, &[eval_of(vec![0], first)]), None);
        let value_and_first = SlotOrders::VALUE.union(first);
        assert_eq!(
            in_kernel(&[edge(0)], &[eval_of(vec![0], value_and_first)]),
            None
        );
        let face_evals = [eval(vec![0, 1]), eval_of(vec![0], value_and_first)];
        assert_eq!(in_kernel(&face, &face_evals), None);
    }
}

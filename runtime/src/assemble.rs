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
//! is one row when `M = 1`). A chunk walks its rows in order with a ring of three site rows
//! per body slot: it computes the jets and fluxes of site row `i + 1` (every kind), then
//! gathers node row `i` from the rows `i - 1 ..= i + 1` with the transposed stencils. Only the
//! two halo rows at a chunk's ends are computed twice, by both neighbouring chunks, with the
//! same inputs and the same code, so every node's force is the same sum in the same order
//! whatever thread runs which chunk. Chunks write disjoint slices of the force; the energy is
//! summed per chunk and then over chunks in order.
//!
//! The kernel is called through the concrete potential type inside the hot loops; dynamic
//! dispatch happens once per potential per evaluation.
//!
//! # Performance design
//!
//! Everything that depends only on the grid, the potential and the rest shape is decided at
//! set-up: site kinds, runs of existing sites, stencils as linear offsets, the transposed
//! stencils as a flat list of gather entries, and the rest slots at every site. An
//! evaluation allocates nothing.
//!
//! - Where the potential offers block kernels ([`Potential::term_flux_block`]) for every
//!   evaluation of a kind (decided at set-up), a block of sites never builds a jet: each body
//!   slot's stencil fills a row of slot values, the rest slots are read as rows of the
//!   slot-major rest data, the flux rows are the block's rows of the ring itself (zeroed, then
//!   accumulated into), and each evaluation is one kernel call over the block.
//! - Otherwise sites are processed in blocks of 64 along a run, stage by stage, so every stage
//!   is a straight loop whose slot (and so jet field) is chosen once per block: each body
//!   slot's stencil is applied to contiguous node rows into a small buffer (a vectorisable
//!   stream), then written into the block's jets; only the flux slots the kind reads are
//!   cleared, and only they are copied into the ring.
//! - The kernel loop runs evaluation by evaluation over the block's sites, so the term number
//!   and its index slice are invariant in the loop: the inlined kernel's `match term` and
//!   index loads leave the loop, which then holds the kernel's straight-line arithmetic.
//! - The gather of node row `i` fuses up to four transposed-stencil entries per pass over the
//!   force row, `f += Σ_k c_k s_k`, each source a contiguous ring row, and the first pass of
//!   an overwriting evaluation stores instead of adding, so the force is read and written a
//!   few times per row rather than once per entry.
//! - Chunks have at least 16 rows: the halo rows a chunk computes twice cost about
//!   `1 / chunk_rows` of the work, while up to 64 chunks keep every thread busy.
//!
//! What is still paid: on the per-site path, the jet and flux are full structs in memory; on
//! both, the kernels recompute rest-only subexpressions at every evaluation, slot rows are
//! arrays of `[T; N]` (so the kernels do not vectorise across sites), and each potential
//! walks the whole grid on its own, so position and force rows go through the cache once per
//! potential.

use std::ops::Range;
use std::sync::Mutex;

use rayon::prelude::*;

use crate::error::{Error, Result, StatePart};
use crate::grid::Grid;
use crate::jet::{Flux, Jet};
use crate::potential::{Potential, Slot};
use crate::real::Real;
use crate::stencil::{place, resolve_slot, site_shift, slot_stencil, SlotAt};

/// A slot with its stencil as linear node offsets.
struct SlotPlan<T> {
    key: SlotAt,
    points: Vec<(isize, T)>,
}

/// Consecutive sites along the last axis.
struct Run {
    /// Node index of the first site's base node.
    start: usize,
    len: usize,
    /// Index of the first site in the kind's rest data (in sites).
    rest_at: usize,
}

/// One transposed-stencil entry: node `n` receives `coef * flux[slot](n - offset)`.
struct GatherEntry<T> {
    ring_slot: usize,
    row_delta: isize,
    pad_offset: isize,
    coef: T,
}

/// Where the rows of one evaluation's block kernel come from: for each of the term's body
/// reads (in `TermInfo` order) the kind's body slot, the same for the rest reads, and the body
/// reads ordered by slot, so the flux rows can be split off the ring in address order.
struct BatchEval {
    body: Vec<usize>,
    rest: Vec<usize>,
    /// `(slot, k)` for every body read `k`, sorted by slot (the slots are distinct).
    order: Vec<(usize, usize)>,
}

/// The most body (or rest) slots one evaluation may read and still run as a block kernel.
const MAX_ROWS: usize = 8;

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
    /// ([`Potential::term_flux_block`]); empty where the kind runs site by site.
    batch: Vec<BatchEval>,
    uses_q: bool,
    runs: Vec<Run>,
    /// CSR over all lines of the grid: runs of line `l` are `runs[line_runs[l]..line_runs[l+1]]`.
    line_runs: Vec<usize>,
    /// The rest slots at every site, slot-major: slot `s` of site `i` is `[s * sites + i]`.
    rest_data: Vec<[T; N]>,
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
    chunk_rows: usize,
    chunks: usize,
}

/// Sites are processed in blocks of this many, slot by slot, so the per-slot work runs as
/// straight loops over sites and the kernel loop holds nothing else.
const BLOCK: usize = 64;

/// One worker's buffers: the ring of site-row fluxes and a block of jets and fluxes.
struct Scratch<T, const M: usize, const N: usize> {
    ring: Vec<[T; N]>,
    jets: Vec<Jet<T, M, N>>,
    rests: Vec<Jet<T, M, N>>,
    fluxes: Vec<Flux<T, M, N>>,
    values: Vec<[T; N]>,
}

impl<T: Real, const M: usize, const N: usize> Scratch<T, M, N> {
    fn empty() -> Self {
        Self {
            ring: Vec::new(),
            jets: Vec::new(),
            rests: Vec::new(),
            fluxes: Vec::new(),
            values: Vec::new(),
        }
    }

    fn ensure(&mut self, ring_len: usize, values_len: usize) {
        if self.ring.len() != ring_len {
            self.ring.clear();
            self.ring.resize(ring_len, [T::ZERO; N]);
        }
        if self.jets.len() != BLOCK {
            self.jets = vec![Jet::zero(); BLOCK];
            self.rests = vec![Jet::zero(); BLOCK];
            self.fluxes = vec![Flux::zero(); BLOCK];
        }
        if self.values.len() != values_len {
            self.values = vec![[T::ZERO; N]; values_len];
        }
    }
}

/// Writes `values[j]` into slot `key` of `jets[j]`, the slot chosen once for the block.
#[inline(always)]
fn put_block<T: Real, const M: usize, const N: usize>(
    jets: &mut [Jet<T, M, N>],
    key: SlotAt,
    values: &[[T; N]],
) {
    match key {
        SlotAt::Value => jets.iter_mut().zip(values).for_each(|(j, v)| j.r = *v),
        SlotAt::D1(a) => jets.iter_mut().zip(values).for_each(|(j, v)| j.d1[a] = *v),
        SlotAt::D2(a, b) if a == b => jets.iter_mut().zip(values).for_each(|(j, v)| {
            j.d2[a][a] = *v;
        }),
        SlotAt::D2(a, b) => jets.iter_mut().zip(values).for_each(|(j, v)| {
            j.d2[a][b] = *v;
            j.d2[b][a] = *v;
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

/// `values[j] = Σ_points w x[g + j + o]` for the sites `g .. g + values.len()`.
#[inline(always)]
fn gather_block<T: Real, const N: usize>(
    points: &[(isize, T)],
    x: &[[T; N]],
    g: usize,
    values: &mut [[T; N]],
) {
    let len = values.len();
    let values = values.as_flattened_mut();
    for (k, &(o, w)) in points.iter().enumerate() {
        let start = g.wrapping_add_signed(o);
        let src = x[start..start + len].as_flattened();
        if k == 0 {
            values.iter_mut().zip(src).for_each(|(v, &s)| *v = w * s);
        } else {
            values.iter_mut().zip(src).for_each(|(v, &s)| *v += w * s);
        }
    }
}

/// `f = Σ_k c_k s_k` (or `f += …`) elementwise over `K` source rows: one pass over the force
/// row for up to four transposed-stencil entries, each a straight vectorisable stream.
#[inline(always)]
fn add_taps<T: Real, const K: usize>(f: &mut [T], src: [&[T]; K], coef: [T; K], overwrite: bool) {
    let n = f.len();
    let src = src.map(|s| &s[..n]);
    if overwrite {
        for i in 0..n {
            let mut a = coef[0] * src[0][i];
            for k in 1..K {
                a += coef[k] * src[k][i];
            }
            f[i] = a;
        }
    } else {
        for i in 0..n {
            let mut a = coef[0] * src[0][i];
            for k in 1..K {
                a += coef[k] * src[k][i];
            }
            f[i] += a;
        }
    }
}

/// The block-kernel plans of a kind's evaluations, or nothing (the kind runs site by site)
/// unless every evaluation qualifies: its term reads neither `q` nor `t`, each of its slots
/// resolves to one slot (no inner sums), its body slots are distinct and at most
/// [`MAX_ROWS`], and the potential offers [`Potential::term_flux_block`] for the term.
fn batch_evals<T: Real, const M: usize, const N: usize, P: Potential<T, M, N>>(
    potential: &P,
    body: &[SlotAt],
    rest: &[SlotAt],
    evals: &[(usize, Vec<usize>)],
) -> Vec<BatchEval> {
    let mut out = Vec::new();
    for (term, index) in evals {
        let info = &potential.terms()[*term];
        if info.uses_q || info.uses_t {
            return Vec::new();
        }
        let outer = info.outer as usize;
        let find = |reads: &[Slot], slots: &[SlotAt]| -> Option<Vec<usize>> {
            if reads.len() > MAX_ROWS {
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
        let mut order: Vec<(usize, usize)> = b.iter().enumerate().map(|(k, &s)| (s, k)).collect();
        order.sort();
        if order.windows(2).any(|w| w[0].0 == w[1].0) {
            return Vec::new();
        }
        let empty: &[[T; N]] = &[];
        let reads = vec![empty; b.len()];
        let rests = vec![empty; r.len()];
        let mut fluxes: Vec<&mut [[T; N]]> = (0..b.len()).map(|_| Default::default()).collect();
        if potential
            .term_flux_block(*term, index, &reads, &rests, &mut fluxes, 0)
            .is_none()
        {
            return Vec::new();
        }
        out.push(BatchEval {
            body: b,
            rest: r,
            order,
        });
    }
    out
}

/// Everything about a potential's discretisation that does not depend on the kernel type.
struct Plan<T, const M: usize, const N: usize> {
    grid: Grid<T, M>,
    layout: Layout,
    kinds: Vec<Kind<T, M, N>>,
    gather: Vec<GatherEntry<T>>,
    ring_slots: usize,
    /// Length of a worker's block of body slot values: the most body slots of a kind, times
    /// [`BLOCK`].
    values_len: usize,
    volume: T,
    scratch: Vec<Mutex<Scratch<T, M, N>>>,
    chunk_energy: Vec<Mutex<T>>,
}

#[inline(always)]
fn gather_slot<T: Real, const N: usize>(points: &[(isize, T)], x: &[[T; N]], g: usize) -> [T; N] {
    let mut v = [T::ZERO; N];
    for &(o, w) in points {
        let xi = &x[g.wrapping_add_signed(o)];
        for d in 0..N {
            v[d] += w * xi[d];
        }
    }
    v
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

/// The flux of the jet entry a slot's stencil produced, for every site of a block, the slot
/// chosen once; `d2[a][b]` and `d2[b][a]` are the same stencil, so their fluxes add.
#[inline(always)]
fn take_block<T: Real, const M: usize, const N: usize>(
    fluxes: &[Flux<T, M, N>],
    key: SlotAt,
    out: &mut [[T; N]],
) {
    let out = out.iter_mut().zip(fluxes);
    match key {
        SlotAt::Value => out.for_each(|(o, f)| *o = f.r),
        SlotAt::D1(a) => out.for_each(|(o, f)| *o = f.d1[a]),
        SlotAt::D2(a, b) if a == b => out.for_each(|(o, f)| *o = f.d2[a][a]),
        SlotAt::D2(a, b) => out.for_each(|(o, f)| {
            *o = core::array::from_fn(|d| f.d2[a][b][d] + f.d2[b][a][d]);
        }),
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
        // At most 64 chunks for load balance, but at least 16 rows each where the grid has
        // them: the halo rows a chunk recomputes cost about 1 / chunk_rows of the work.
        let chunk_rows = rows.div_ceil(64).max(16).min(rows.max(1));
        let chunks = rows.div_ceil(chunk_rows);
        let layout = Layout {
            rows,
            row_len,
            line_len,
            lines_per_row,
            padded_row,
            line_pad_base,
            chunk_rows,
            chunks,
        };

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
        let mut gather = Vec::new();
        let mut ring_slots = 0;
        for ((staggered, points), mut proto) in keys.into_iter().zip(protos) {
            proto.body.sort();
            proto.body.dedup();
            proto.rest.sort();
            proto.rest.dedup();
            let plan_slots = |slots: &[SlotAt]| -> Vec<SlotPlan<T>> {
                slots
                    .iter()
                    .map(|&key| SlotPlan {
                        key,
                        points: slot_stencil(key, &staggered, &spacing)
                            .iter()
                            .map(|p| (linear(&p.offset), p.weight))
                            .collect(),
                    })
                    .collect()
            };
            let body = plan_slots(&proto.body);
            let rest = plan_slots(&proto.rest);
            for (s, &key) in proto.body.iter().enumerate() {
                for p in slot_stencil(key, &staggered, &spacing) {
                    gather.push(GatherEntry {
                        ring_slot: ring_slots + s,
                        row_delta: row_of(&p.offset),
                        pad_offset: pad_of(&p.offset),
                        coef: -(volume * p.weight),
                    });
                }
            }
            let mut indices = Vec::new();
            let batch = batch_evals(potential, &proto.body, &proto.rest, &proto.evals);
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
                uses_q: proto.uses_q,
                runs,
                line_runs,
                rest_data: Vec::new(),
                first_slot: ring_slots,
                sites,
            });
            ring_slots += n_body;
        }

        let ring_len = ring_slots * 3 * layout.padded_row;
        let values_len = kinds.iter().map(|k| k.body.len()).max().unwrap_or(0).max(1) * BLOCK;
        let warm = rayon::current_num_threads().min(layout.chunks);
        let scratch = (0..layout.chunks)
            .map(|i| {
                let mut s = Scratch::empty();
                if i < warm {
                    s.ensure(ring_len, values_len);
                }
                Mutex::new(s)
            })
            .collect();
        let chunk_energy = (0..layout.chunks).map(|_| Mutex::new(T::ZERO)).collect();
        Ok(Self {
            grid: grid.clone(),
            layout,
            kinds,
            gather,
            ring_slots,
            values_len,
            volume,
            scratch,
            chunk_energy,
        })
    }

    fn set_rest(&mut self, rest: &[[T; N]]) {
        for kind in &mut self.kinds {
            let nr = kind.rest.len();
            kind.rest_data.clear();
            kind.rest_data.resize(kind.sites * nr, [T::ZERO; N]);
            for run in &kind.runs {
                for j in 0..run.len {
                    for (s, sp) in kind.rest.iter().enumerate() {
                        kind.rest_data[s * kind.sites + run.rest_at + j] =
                            gather_slot(&sp.points, rest, run.start + j);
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

    /// Jets and fluxes of every kind's site row `r` into the ring; returns the row's density
    /// if `r` is one of the chunk's own rows.
    #[allow(clippy::too_many_arguments)]
    fn site_row<P: Potential<T, M, N>>(
        &self,
        p: &P,
        x: &[[T; N]],
        t: T,
        r: isize,
        own: &Range<usize>,
        scratch: &mut Scratch<T, M, N>,
    ) -> T {
        let lay = &self.layout;
        let pr = lay.padded_row;
        let rr = (r + 3) as usize % 3;
        let mut total = T::ZERO;
        let Scratch {
            ring,
            jets,
            rests,
            fluxes,
            values,
        } = scratch;
        for kind in &self.kinds {
            if r < own.start as isize - kind.row_hi || r > own.end as isize - 1 - kind.row_lo {
                continue;
            }
            if r < 0 || r as usize >= lay.rows {
                for s in 0..kind.body.len() {
                    let base = ((kind.first_slot + s) * 3 + rr) * pr;
                    ring[base..base + pr].fill([T::ZERO; N]);
                }
                continue;
            }
            let r = r as usize;
            let counted = own.contains(&r);
            let zero = |ring: &mut [[T; N]], pad: usize, from: usize, to: usize| {
                if from < to {
                    for s in 0..kind.body.len() {
                        let base = ((kind.first_slot + s) * 3 + rr) * pr + pad;
                        ring[base + from..base + to].fill([T::ZERO; N]);
                    }
                }
            };
            let nr = kind.rest.len();
            for jet in jets.iter_mut() {
                jet.t = t;
            }
            for l in 0..lay.lines_per_row {
                let line = r * lay.lines_per_row + l;
                let first = line * lay.line_len;
                let pad = lay.line_pad_base[l];
                let mut cursor = 0;
                for run in &kind.runs[kind.line_runs[line]..kind.line_runs[line + 1]] {
                    let c0 = run.start - first;
                    zero(ring, pad, cursor, c0);
                    let mut b0 = 0;
                    while b0 < run.len {
                        let len = BLOCK.min(run.len - b0);
                        let g = run.start + b0;
                        let at = pad + c0 + b0;
                        if !kind.batch.is_empty() {
                            let dens = self.block_batched(
                                p,
                                kind,
                                rr,
                                at,
                                g,
                                run.rest_at + b0,
                                len,
                                x,
                                ring,
                                values,
                            );
                            if counted {
                                total += dens;
                            }
                            b0 += len;
                            continue;
                        }
                        let (jets, rests, fluxes) =
                            (&mut jets[..len], &mut rests[..len], &mut fluxes[..len]);
                        let values = &mut values[..len];
                        for sp in &kind.body {
                            gather_block(&sp.points, x, g, values);
                            put_block(jets, sp.key, values);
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
                            total += dens;
                        }
                        for (s, sp) in kind.body.iter().enumerate() {
                            let base = ((kind.first_slot + s) * 3 + rr) * pr + pad + c0 + b0;
                            take_block(fluxes, sp.key, &mut ring[base..base + len]);
                        }
                        b0 += len;
                    }
                    cursor = c0 + run.len;
                }
                zero(ring, pad, cursor, lay.line_len);
            }
        }
        total
    }

    /// One block of `len` sites of a batched kind: body slot rows into `values`, their flux
    /// rows in the ring (at in-row position `at`) zeroed, then one block kernel call per
    /// evaluation; returns the block's density.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn block_batched<P: Potential<T, M, N>>(
        &self,
        p: &P,
        kind: &Kind<T, M, N>,
        rr: usize,
        at: usize,
        g: usize,
        site: usize,
        len: usize,
        x: &[[T; N]],
        ring: &mut [[T; N]],
        values: &mut [[T; N]],
    ) -> T {
        let pr = self.layout.padded_row;
        let row_base = |s: usize| ((kind.first_slot + s) * 3 + rr) * pr + at;
        for (s, sp) in kind.body.iter().enumerate() {
            gather_block(&sp.points, x, g, &mut values[s * BLOCK..s * BLOCK + len]);
            let base = row_base(s);
            ring[base..base + len].fill([T::ZERO; N]);
        }
        let values = &*values;
        let mut dens = T::ZERO;
        for ((term, range), be) in kind.evals.iter().zip(&kind.batch) {
            let index = &kind.indices[range.clone()];
            let mut reads: [&[[T; N]]; MAX_ROWS] = Default::default();
            for (r, &s) in reads.iter_mut().zip(&be.body) {
                *r = &values[s * BLOCK..s * BLOCK + len];
            }
            let mut rest: [&[[T; N]]; MAX_ROWS] = Default::default();
            for (r, &s) in rest.iter_mut().zip(&be.rest) {
                *r = &kind.rest_data[s * kind.sites + site..][..len];
            }
            // The flux rows, split off the ring in address order (distinct slots, so disjoint).
            let mut flux: [&mut [[T; N]]; MAX_ROWS] = Default::default();
            let mut tail: &mut [[T; N]] = ring;
            let mut done = 0;
            for &(s, k) in &be.order {
                let base = row_base(s);
                let (_, t) = std::mem::take(&mut tail).split_at_mut(base - done);
                let (row, t) = t.split_at_mut(len);
                flux[k] = row;
                tail = t;
                done = base + len;
            }
            let nb = be.body.len();
            dens += p
                .term_flux_block(
                    *term,
                    index,
                    &reads[..nb],
                    &rest[..be.rest.len()],
                    &mut flux[..nb],
                    len,
                )
                .expect("a block kernel offered at set-up");
        }
        dens
    }

    fn gather_row(&self, i: usize, ring: &[[T; N]], force: &mut [[T; N]], overwrite: bool) {
        let lay = &self.layout;
        let pr = lay.padded_row;
        let len = lay.line_len;
        for l in 0..lay.lines_per_row {
            let f = force[l * len..(l + 1) * len].as_flattened_mut();
            if self.gather.is_empty() {
                if overwrite {
                    f.fill(T::ZERO);
                }
                continue;
            }
            let pad = lay.line_pad_base[l];
            let src = |e: &GatherEntry<T>| -> &[T] {
                let rr = (i as isize - e.row_delta + 3) as usize % 3;
                let base = ((e.ring_slot * 3 + rr) * pr + pad).wrapping_add_signed(-e.pad_offset);
                ring[base..base + len].as_flattened()
            };
            for (k, group) in self.gather.chunks(4).enumerate() {
                let overwrite = overwrite && k == 0;
                match group {
                    [a] => add_taps(f, [src(a)], [a.coef], overwrite),
                    [a, b] => add_taps(f, [src(a), src(b)], [a.coef, b.coef], overwrite),
                    [a, b, c] => add_taps(
                        f,
                        [src(a), src(b), src(c)],
                        [a.coef, b.coef, c.coef],
                        overwrite,
                    ),
                    [a, b, c, d] => add_taps(
                        f,
                        [src(a), src(b), src(c), src(d)],
                        [a.coef, b.coef, c.coef, d.coef],
                        overwrite,
                    ),
                    _ => unreachable!("groups have one to four entries"),
                }
            }
        }
    }

    fn chunk_force<P: Potential<T, M, N>>(
        &self,
        p: &P,
        x: &[[T; N]],
        t: T,
        c: usize,
        force: &mut [[T; N]],
        overwrite: bool,
    ) {
        let lay = &self.layout;
        let own = c * lay.chunk_rows..((c + 1) * lay.chunk_rows).min(lay.rows);
        let slot = rayon::current_thread_index().unwrap_or(0) % self.scratch.len();
        let mut guard = self.scratch[slot].lock().unwrap_or_else(|e| e.into_inner());
        let scratch = &mut *guard;
        scratch.ensure(self.ring_slots * 3 * lay.padded_row, self.values_len);
        let mut total = T::ZERO;
        let start = own.start as isize;
        total += self.site_row(p, x, t, start - 1, &own, scratch);
        total += self.site_row(p, x, t, start, &own, scratch);
        for i in own.clone() {
            total += self.site_row(p, x, t, i as isize + 1, &own, scratch);
            let f = &mut force[(i - own.start) * lay.row_len..(i - own.start + 1) * lay.row_len];
            self.gather_row(i, &scratch.ring, f, overwrite);
        }
        *self.chunk_energy[c]
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = total;
    }

    fn sum_chunks(&self) -> T {
        let mut total = T::ZERO;
        for e in &self.chunk_energy {
            total += *e.lock().unwrap_or_else(|e| e.into_inner());
        }
        total * self.volume
    }
}

/// The object-safe face of one discretised potential: the hot loops inside are monomorphised
/// for the concrete kernel type.
trait AssembledPotential<T: Real, const M: usize, const N: usize>: Send + Sync {
    fn name(&self) -> &'static str;
    fn plan(&self) -> &Plan<T, M, N>;
    fn plan_mut(&mut self) -> &mut Plan<T, M, N>;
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

    fn plan_mut(&mut self) -> &mut Plan<T, M, N> {
        &mut self.plan
    }

    fn energy(&self, x: &[[T; N]], t: T) -> T {
        let plan = &self.plan;
        let lay = &plan.layout;
        (0..lay.chunks).into_par_iter().for_each(|c| {
            let rows = c * lay.chunk_rows..((c + 1) * lay.chunk_rows).min(lay.rows);
            let e = plan.density_rows(&self.potential, x, t, rows);
            *plan.chunk_energy[c]
                .lock()
                .unwrap_or_else(|e| e.into_inner()) = e;
        });
        plan.sum_chunks()
    }

    fn force(&self, x: &[[T; N]], t: T, force: &mut [[T; N]], overwrite: bool) -> T {
        let plan = &self.plan;
        let lay = &plan.layout;
        force
            .par_chunks_mut(lay.chunk_rows * lay.row_len)
            .enumerate()
            .for_each(|(c, f)| {
                plan.chunk_force(&self.potential, x, t, c, f, overwrite);
            });
        plan.sum_chunks()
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
        let mut plan = Plan::new(grid, &potential)?;
        plan.set_rest(rest);
        Ok(Self {
            inner: Box::new(Assembled { potential, plan }),
        })
    }

    /// The potential's name.
    pub fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// Replaces the rest shape (recomputing the rest jets at every site).
    pub fn set_rest_shape(&mut self, rest: &[[T; N]]) -> Result<()> {
        check_positions(&self.inner.plan().grid, rest)?;
        self.inner.plan_mut().set_rest(rest);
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

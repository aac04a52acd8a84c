//! Executor: the second variation of `E_h` applied to a vector, matrix-free,
//! `H v = V Σ_sites Sᵀ (∂²ℓ/∂J²) (S v)`, for one potential or all of a model's at once.
//!
//! The grid's node rows are split into bands (about [`BAND_BYTES`] of fluxes each), run in
//! parallel; each band in two phases:
//!
//! 1. *Linearise*: at every site of every kind in the site rows the band's gather reads
//!    (its own rows and the few beyond, which the neighbouring band computes too), the body
//!    slots of `x` and of `v` (the same stencils). Where every evaluation of the kind has a
//!    linearised block kernel ([`crate::block::BlockKernels::term_flux_linear_block`], which
//!    `potential!` generates), blocks of sites at once: the slots of both into rows of values
//!    in straight passes over coordinate-major copies of `x` and `v` ([`slot_rows`], the
//!    force's row passes), the kernel vectorised
//!    across the sites over the force's rest cache. Otherwise site by site: jets, and every
//!    evaluation's [`Potential::term_flux_linear`] into one flux, each mixed slot's two
//!    entries added ([`take`]). Either way each body slot's linearised flux goes into the
//!    band's buffer of the kind, coordinate-major by base node, slot after slot, zero where
//!    no site is.
//! 2. *Gather*: each node's result is a fixed-order sum over (potential, kind, slot, stencil
//!    point) of `V · w · buf[n − offset]`, the transposed stencils as in the force. A site's
//!    fluxes do not depend on the band that computes them, so the result is bitwise the same
//!    for any number of threads and wherever the bands are cut. A row of nodes takes one
//!    straight pass per stencil point and component over the row into coordinate-major
//!    rows, written out once.
//!
//! The block path and the gather run compiled for the kernels' vector width. The buffers live
//! in the caller's [`Workspace`] (sized once per model or assembly, the bands cut at least two
//! a thread of the pool of the first call, then rewritten in place: places without a site stay
//! zero), so an evaluation allocates nothing. Unlike the force path there are no windows of
//! transposed rows, no slots formed inside the kernel and no fused gather: a product costs
//! three and a half to four and a half force evaluations (`BENCHMARKS.md`).

// The block path runs compiled for the kernels' vector width (AVX2, AVX-512) where the
// potential's kernels do: calling those copies is the unsafe this module allows, only at a
// width `VectorWidth::supported` granted.
#![allow(unsafe_code)]

use super::*;

/// The linearised fluxes of every kind of every potential of one model or assembly, band by
/// band, with the transposed stencils that gather them, and a copy of the direction with
/// pinned nodes zeroed.
#[derive(Default)]
pub(super) struct SecondBuffers<T, const N: usize> {
    /// Which model or assembly the buffers are laid out for ([`owner_id`]).
    owner: u64,
    /// Node rows a band owns (the last band may own fewer).
    band_rows: usize,
    kinds: Vec<KindTaps<T>>,
    bands: Vec<Band<T>>,
    direction: Vec<[T; N]>,
    /// `x` and `v` (zero at nodes that are not free) coordinate-major: component `c` of node
    /// `n` at `[c * nodes + n]`, so that slots are formed in straight passes.
    xs: Vec<T>,
    vs: Vec<T>,
}

/// One band's buffers: every kind's linearised fluxes, and the rows its gather sums into.
struct Band<T> {
    kinds: Vec<BandBuffer<T>>,
    /// `N` rows of a node row each, coordinate-major.
    acc: Vec<T>,
    /// A linearised block call's rows ([`Plan::linearise_blocks`]): slots of `x`, of `v`,
    /// densities.
    scratch: Vec<T>,
}

/// The rows of one kind of slot in a linearised block call's scratch.
const SCRATCH_ROWS: usize = MAX_ROWS * LINEAR_BLOCK;

/// One kind's transposed stencils as taps.
struct KindTaps<T> {
    slots: usize,
    /// `(slot, offset, weight)`: node `n` adds `weight · flux(slot, site n − offset)`; the
    /// weight is the stencil's times `V`, a point listed twice in a signed sum once.
    taps: Vec<(usize, isize, T)>,
    /// The smallest and largest offset of `taps`.
    reach: (isize, isize),
}

/// One kind's linearised fluxes at the site rows one band's gather reads, coordinate-major:
/// component `c` of body slot `s` of the site based at node `g` at
/// `fluxes[(s · N + c) · sites + g − rows.start · row_len]` (`sites` the places of `rows`),
/// zero where no site is.
struct BandBuffer<T> {
    rows: Range<usize>,
    fluxes: Vec<T>,
}

/// About this many bytes of linearised fluxes a band holds, so that they are still in cache
/// when its gather reads them (a band recomputes the few site rows its neighbours share).
const BAND_BYTES: usize = 1 << 20;

impl<T: Real, const N: usize> SecondBuffers<T, N> {
    /// Makes the buffers fit `owner`'s kinds: zeros everywhere on first use, kept as they
    /// are after (every call rewrites every site and nothing else).
    fn prepare<const M: usize>(&mut self, owner: u64, assemblies: &[Assembly<T, M, N>]) {
        let kinds = || assemblies.iter().flat_map(|a| a.plan.kinds.iter());
        let fits = self.owner == owner
            && kinds().count() == self.kinds.len()
            && kinds()
                .zip(&self.kinds)
                .all(|(k, b)| b.slots == k.body.len());
        if fits {
            return;
        }
        let nodes = assemblies.first().map_or(0, |a| a.plan.grid.len());
        self.xs = vec![T::ZERO; N * nodes];
        self.vs = vec![T::ZERO; N * nodes];
        self.owner = owner;
        self.kinds = assemblies
            .iter()
            .flat_map(|a| a.plan.kinds.iter().map(move |k| (a, k)))
            .map(|(a, kind)| {
                let taps = taps(kind, a.plan.volume);
                let offsets = || taps.iter().map(|t| t.1);
                let reach = (offsets().min().unwrap_or(0), offsets().max().unwrap_or(0));
                KindTaps {
                    slots: kind.body.len(),
                    taps,
                    reach,
                }
            })
            .collect();
        let Some(first) = assemblies.first() else {
            self.bands.clear();
            return;
        };
        let lay = &first.plan.layout;
        let slots: usize = self.kinds.iter().map(|k| k.slots).sum();
        let row_bytes = lay.row_len * slots.max(1) * core::mem::size_of::<[T; N]>();
        // Bands small enough to stay in cache, and at least two a thread of the pool this
        // first call runs in (a band's result does not depend on where bands are cut).
        let per_thread = lay.rows.div_ceil(2 * rayon::current_num_threads());
        self.band_rows = (BAND_BYTES / row_bytes.max(1))
            .min(per_thread)
            .max(4)
            .min(lay.rows.max(1));
        let (rows, row_len) = (lay.rows as isize, lay.row_len as isize);
        self.bands = (0..lay.rows.div_ceil(self.band_rows))
            .map(|b| {
                let own = b * self.band_rows..((b + 1) * self.band_rows).min(lay.rows);
                let kinds = self
                    .kinds
                    .iter()
                    .map(|k| {
                        // Node `n` reads the site `n − o`: the band's nodes, the sites from
                        // its first node minus the largest offset to its last minus the
                        // smallest, in whole rows.
                        let lo = own.start as isize * row_len - k.reach.1;
                        let hi = own.end as isize * row_len - 1 - k.reach.0;
                        let r0 = lo.div_euclid(row_len).clamp(0, rows) as usize;
                        let r1 = (hi.div_euclid(row_len) + 1).clamp(0, rows) as usize;
                        BandBuffer {
                            rows: r0..r1,
                            fluxes: vec![T::ZERO; (r1 - r0) * lay.row_len * k.slots * N],
                        }
                    })
                    .collect();
                Band {
                    kinds,
                    acc: vec![T::ZERO; N * lay.row_len],
                    scratch: vec![T::ZERO; 2 * SCRATCH_ROWS + LINEAR_BLOCK],
                }
            })
            .collect();
    }
}

/// A kind's transposed stencils as `(slot, offset, V · weight)`, slot by slot, each point
/// once in the order of its first appearance.
fn taps<T: Real, const M: usize, const N: usize>(
    kind: &Kind<T, M, N>,
    volume: T,
) -> Vec<(usize, isize, T)> {
    let mut taps: Vec<(usize, isize, T)> = Vec::new();
    for (s, sp) in kind.body.iter().enumerate() {
        let first = taps.len();
        let mut at = 0;
        for group in &sp.points.sum.groups {
            let sources = &sp.points.sum.sources[at..at + group.pos + group.neg];
            at += group.pos + group.neg;
            for (k, &o) in sources.iter().enumerate() {
                let w = if k < group.pos {
                    group.scale
                } else {
                    -group.scale
                };
                match taps[first..].iter_mut().find(|t| t.1 == o) {
                    Some(t) => t.2 += w,
                    None => taps.push((s, o, w)),
                }
            }
        }
        taps[first..].iter_mut().for_each(|t| t.2 *= volume);
    }
    taps
}

/// The nodes a product moves: `None` for all of them (an assembly), the free ones for a
/// model (pinned nodes read as zero and get zero).
pub(crate) type Free<'a> = Option<&'a [bool]>;

/// `H v` of every potential of `assemblies` (one grid), summed, into `out`, which is zero
/// where `free` says a node is not free and outside Q; `v` is read as zero at such nodes.
/// Lengths have been checked. Returns whether every entry of `out` is finite.
#[allow(clippy::too_many_arguments)]
pub(super) fn hessian_vec<T: Real, const M: usize, const N: usize>(
    assemblies: &[Assembly<T, M, N>],
    owner: u64,
    ws: &mut Workspace<T, M, N>,
    x: &[[T; N]],
    t: T,
    v: &[[T; N]],
    out: &mut [[T; N]],
    free: Free<'_>,
) -> bool {
    let Some(first) = assemblies.first() else {
        out.fill([T::ZERO; N]);
        return true;
    };
    ws.second.prepare(owner, assemblies);
    let SecondBuffers {
        band_rows,
        kinds,
        bands,
        direction,
        xs,
        vs,
        ..
    } = &mut ws.second;
    let v = match free {
        None => v,
        Some(free) => {
            direction.clear();
            direction.extend(
                v.iter()
                    .zip(free)
                    .map(|(v, &f)| if f { *v } else { [T::ZERO; N] }),
            );
            &direction[..]
        }
    };
    let (grid, row_len) = (&first.plan.grid, first.plan.layout.row_len);
    transpose_nodes(x, xs);
    transpose_nodes(v, vs);
    let (xs, vs) = (&xs[..], &vs[..]);
    let (kinds, band_rows) = (&*kinds, *band_rows);
    let width = first.plan.width;
    // Band by band: every kind's linearised fluxes at the site rows the band's gather reads,
    // then the gather of its node rows, while those fluxes are in cache. A site's fluxes do
    // not depend on the band that computes them, and each node's sum is in a fixed order.
    out.par_chunks_mut(band_rows * row_len)
        .zip(bands.par_iter_mut())
        .enumerate()
        .map(|(b, (band_out, band))| {
            let plans = assemblies
                .iter()
                .flat_map(|a| a.plan.kinds.iter().map(move |kind| (a, kind)));
            for ((a, kind), buf) in plans.zip(band.kinds.iter_mut()) {
                if kind.body.is_empty() || buf.rows.is_empty() {
                    continue;
                }
                let nodes = Nodes { x, xs, v, vs };
                a.plan.linearise_rows(
                    &*a.kernels.inner,
                    kind,
                    buf.rows.clone(),
                    &nodes,
                    t,
                    &mut buf.fluxes,
                    &mut band.scratch,
                );
            }
            let gather = BandGather {
                kinds,
                buffers: &band.kinds,
                first_row: b * band_rows,
                row_len,
                grid,
                free,
            };
            gather.run_at(width, &mut band.acc, band_out)
        })
        .reduce(|| true, |a, b| a && b)
}

/// `x` coordinate-major into `xs`: component `c` of node `n` at `xs[c * x.len() + n]`.
fn transpose_nodes<T: Real, const N: usize>(x: &[[T; N]], xs: &mut [T]) {
    if x.is_empty() {
        return;
    }
    xs.par_chunks_mut(x.len()).enumerate().for_each(|(c, row)| {
        for (r, p) in row.iter_mut().zip(x) {
            *r = p[c];
        }
    });
}

/// The position and direction of a product, as node arrays and coordinate-major.
pub(super) struct Nodes<'a, T, const N: usize> {
    x: &'a [[T; N]],
    xs: &'a [T],
    v: &'a [[T; N]],
    vs: &'a [T],
}

/// The gather of one band's node rows from its kinds' linearised fluxes.
struct BandGather<'a, T, const M: usize, const N: usize> {
    kinds: &'a [KindTaps<T>],
    buffers: &'a [BandBuffer<T>],
    first_row: usize,
    row_len: usize,
    grid: &'a Grid<T, M>,
    free: Free<'a>,
}

impl<T: Real, const M: usize, const N: usize> BandGather<'_, T, M, N> {
    /// [`BandGather::run`] compiled for `width` where the CPU runs it.
    fn run_at(&self, width: VectorWidth, acc: &mut [T], out: &mut [[T; N]]) -> bool {
        match width {
            // SAFETY: the plan's width is one the CPU runs (`VectorWidth::supported`).
            #[cfg(target_arch = "x86_64")]
            VectorWidth::Avx512 => unsafe { self.run_avx512(acc, out) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            VectorWidth::Avx2 => unsafe { self.run_avx2(acc, out) },
            _ => self.run(acc, out),
        }
    }

    /// Each node row of `out` (the band's, from `first_row` on): every kind's taps in order,
    /// each a straight pass over the row per component into the coordinate-major `acc`,
    /// then the row written out, zero where a node is not free or not in Q. Returns whether
    /// every entry is finite.
    #[inline(always)]
    fn run(&self, acc: &mut [T], out: &mut [[T; N]]) -> bool {
        let (row_len, grid, free) = (self.row_len, self.grid, self.free);
        let nodes = grid.len() as isize;
        let mut finite = true;
        for (i, row) in out.chunks_mut(row_len).enumerate() {
            let r = self.first_row + i;
            let start = (r * row_len) as isize;
            let len = row.len() as isize;
            acc.fill(T::ZERO);
            for (k, buf) in self.kinds.iter().zip(self.buffers) {
                let first_site = (buf.rows.start * row_len) as isize;
                let sites = buf.fluxes.len() / (k.slots * N).max(1);
                for &(s, o, w) in &k.taps {
                    // Node `start + i` reads the site based at `start + i − o`, if any.
                    let lo = (o - start).clamp(0, len);
                    let hi = (nodes + o - start).clamp(0, len);
                    if lo >= hi {
                        continue;
                    }
                    let from = (start - o - first_site + lo) as usize;
                    let (lo, count) = (lo as usize, (hi - lo) as usize);
                    for c in 0..N {
                        let f = &buf.fluxes[(s * N + c) * sites + from..][..count];
                        let a = &mut acc[c * row_len + lo..][..count];
                        for (a, f) in a.iter_mut().zip(f) {
                            *a += w * *f;
                        }
                    }
                }
            }
            for (i, out) in row.iter_mut().enumerate() {
                let n = r * row_len + i;
                *out = match !grid.is_inside(n) || free.is_some_and(|f| !f[n]) {
                    true => [T::ZERO; N],
                    false => core::array::from_fn(|c| acc[c * row_len + i]),
                };
                finite &= out.iter().all(|c| c.is_finite());
            }
        }
        finite
    }
}

#[cfg(target_arch = "x86_64")]
impl<T: Real, const M: usize, const N: usize> BandGather<'_, T, M, N> {
    #[target_feature(enable = "avx2")]
    fn run_avx2(&self, acc: &mut [T], out: &mut [[T; N]]) -> bool {
        self.run(acc, out)
    }

    #[target_feature(enable = "avx512f")]
    fn run_avx512(&self, acc: &mut [T], out: &mut [[T; N]]) -> bool {
        self.run(acc, out)
    }
}

/// The flux of the jet entry a slot's stencil produced: `d2[a][b]` and `d2[b][a]` are one
/// variable, so their fluxes add ([`take_block`] without the scale).
#[inline(always)]
pub(super) fn take<T: Real, const M: usize, const N: usize>(
    flux: &Flux<T, M, N>,
    key: SlotAt,
) -> [T; N] {
    match key {
        SlotAt::Value => flux.r,
        SlotAt::D1(a) => flux.d1[a],
        SlotAt::D2(a, b) if a == b => flux.d2[a][a],
        SlotAt::D2(a, b) => core::array::from_fn(|c| flux.d2[a][b][c] + flux.d2[b][a][c]),
    }
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    /// The body and rest jets of the site `i` of `kind` (in run order) based at node `g`;
    /// `jet.t` is the caller's.
    #[inline]
    pub(super) fn site_jets(
        &self,
        kind: &Kind<T, M, N>,
        x: &[[T; N]],
        g: usize,
        i: usize,
        jet: &mut Jet<T, M, N>,
        rest: &mut Jet<T, M, N>,
    ) {
        for sp in &kind.body {
            put(jet, sp.key, gather_slot(&sp.points.sum, x, g));
        }
        for (s, sp) in kind.rest.iter().enumerate() {
            put(rest, sp.key, kind.rest_data[s * kind.sites + i]);
        }
        if kind.uses_q {
            jet.q = self.site_q(kind, g);
        }
    }

    /// Every site's linearised slot fluxes of `kind` in site rows `rows` into `buf` (from the
    /// first site of `rows` on): by block kernels where every evaluation of the kind has one
    /// ([`Plan::linearise_blocks`]), otherwise site by site.
    #[allow(clippy::too_many_arguments)]
    fn linearise_rows(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
        kind: &Kind<T, M, N>,
        rows: Range<usize>,
        nodes: &Nodes<'_, T, N>,
        t: T,
        buf: &mut [T],
        scratch: &mut [T],
    ) {
        let lay = &self.layout;
        let slots = kind.body.len();
        let (x, v) = (nodes.x, nodes.v);
        let sites = buf.len() / (slots * N).max(1);
        let lines = rows.start * lay.lines_per_row..rows.end * lay.lines_per_row;
        let runs = &kind.runs[kind.line_runs[lines.start]..kind.line_runs[lines.end]];
        let first = rows.start * lay.row_len;
        let blocked = !kind.batch.is_empty()
            && kind.batch.iter().all(|be| be.linear)
            && slots * N <= MAX_ROWS;
        if blocked {
            match p.width() {
                // SAFETY: the kernels' width is one the CPU runs (`Blocked`).
                #[cfg(target_arch = "x86_64")]
                crate::vector_width::VectorWidth::Avx512 => unsafe {
                    self.linearise_blocks_avx512(p, kind, runs, first, nodes, buf, scratch)
                },
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                crate::vector_width::VectorWidth::Avx2 => unsafe {
                    self.linearise_blocks_avx2(p, kind, runs, first, nodes, buf, scratch)
                },
                _ => self.linearise_blocks(p, kind, runs, first, nodes, buf, scratch),
            }
            return;
        }
        let potential = p.potential();
        let (mut jet, mut rest, mut dir) = (Jet::zero(), Jet::zero(), Jet::zero());
        jet.t = t;
        for run in runs {
            for j in 0..run.len {
                let g = run.start + j;
                self.site_jets(kind, x, g, run.rest_at + j, &mut jet, &mut rest);
                for sp in &kind.body {
                    put(&mut dir, sp.key, gather_slot(&sp.points.sum, v, g));
                }
                let mut dflux = Flux::zero();
                for (term, range) in &kind.evals {
                    let index = &kind.indices[range.clone()];
                    potential.term_flux_linear(*term, index, &jet, &rest, &dir, &mut dflux);
                }
                let w = kind.weights.get(run.rest_at + j).copied();
                for (s, sp) in kind.body.iter().enumerate() {
                    let mut o = take(&dflux, sp.key);
                    if let Some(w) = w {
                        o.iter_mut().for_each(|c| *c *= w);
                    }
                    for c in 0..N {
                        buf[(s * N + c) * sites + g - first] = o[c];
                    }
                }
            }
        }
    }

    /// The runs `runs` of a kind whose evaluations all have linearised block kernels, in
    /// blocks of [`LINEAR_BLOCK`] sites: the body slots of `x` and of `v` into rows of values
    /// ([`slot_rows`]), then every evaluation's kernel writing or adding straight into the
    /// block's rows of `out` (from the site based at node `first` on, slot after slot). The
    /// slot rows live in the band's `scratch`, so a product allocates nothing.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn linearise_blocks(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
        kind: &Kind<T, M, N>,
        runs: &[Run],
        first: usize,
        nodes: &Nodes<'_, T, N>,
        out: &mut [T],
        scratch: &mut [T],
    ) {
        let sites = out.len() / (kind.body.len() * N).max(1);
        let (xs, rest) = scratch.split_at_mut(SCRATCH_ROWS);
        let (vs, densities) = rest.split_at_mut(SCRATCH_ROWS);
        let densities = &mut densities[..LINEAR_BLOCK];
        let slots = kind.body.len();
        let cache_len = self.layout.cache_len();
        let empty: &[T] = &[];
        for (run, b0) in runs
            .iter()
            .flat_map(|run| (0..run.len).step_by(LINEAR_BLOCK).map(move |b0| (run, b0)))
        {
            let len = LINEAR_BLOCK.min(run.len - b0);
            let g0 = run.start + b0;
            let rows = Rows {
                len,
                components: N,
                out_stride: LINEAR_BLOCK,
                src_stride: nodes.x.len(),
                width: self.width,
            };
            for (s, sp) in kind.body.iter().enumerate() {
                let at = s * N * LINEAR_BLOCK;
                slot_rows(&sp.points, nodes.xs, g0, &mut xs[at..], rows);
                slot_rows(&sp.points, nodes.vs, g0, &mut vs[at..], rows);
            }
            // The first evaluation to write a slot writes its rows (`fresh`); the kernels
            // add into the rows of the slots none writes first, cleared here.
            for &s in &kind.cleared {
                for c in 0..N {
                    out[(s * N + c) * sites + g0 - first..][..len].fill(T::ZERO);
                }
            }
            let place = self.layout.cache_place(g0);
            for ((term, range), be) in kind.evals.iter().zip(&kind.batch) {
                let (mut reads, mut dirs) = (
                    ValueRows {
                        rows: [empty; MAX_ROWS],
                        count: be.body.len() * N,
                    },
                    ValueRows {
                        rows: [empty; MAX_ROWS],
                        count: be.body.len() * N,
                    },
                );
                let mut flux_at = [0usize; MAX_ROWS];
                for (k, &s) in be.body.iter().enumerate() {
                    for c in 0..N {
                        let at = (s * N + c) * LINEAR_BLOCK;
                        reads.rows[k * N + c] = &xs[at..at + len];
                        dirs.rows[k * N + c] = &vs[at..at + len];
                        flux_at[k * N + c] = (s * N + c) * sites + g0 - first;
                    }
                }
                let mut cache = [empty; MAX_ROWS];
                for (k, row) in cache.iter_mut().take(be.cache_rows).enumerate() {
                    *row = &kind.cache_data[(be.cache_at + k) * cache_len + place..][..len];
                }
                let call = BlockCall {
                    term: *term,
                    index: &kind.indices[range.clone()],
                    reads: &reads,
                    cache: &cache[..be.cache_rows],
                    flux: &mut *out,
                    flux_at: &flux_at[..be.body.len() * N],
                    flux_scale: &ones::<T>()[..be.body.len()],
                    densities: &mut *densities,
                    sites: len,
                };
                p.linear_values(call, &dirs, be.fresh)
                    .expect("a linearised block kernel offered at set-up");
            }
            if let Some(weights) = kind.weights.get(run.rest_at + b0..run.rest_at + b0 + len) {
                for row in 0..slots * N {
                    let to = &mut out[row * sites + g0 - first..][..len];
                    for (o, &w) in to.iter_mut().zip(weights) {
                        *o *= w;
                    }
                }
            }
        }
    }
}

/// [`Plan::linearise_blocks`] compiled for the kernels' wider vector widths.
#[cfg(target_arch = "x86_64")]
macro_rules! wide_linearise_blocks {
    ($($name:ident: $features:literal;)*) => {
        impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
            $(
                #[allow(clippy::too_many_arguments)]
                #[target_feature(enable = $features)]
                fn $name(
                    &self,
                    p: &dyn ErasedKernels<T, M, N>,
                    kind: &Kind<T, M, N>,
                    runs: &[Run],
                    first: usize,
                    nodes: &Nodes<'_, T, N>,
                    out: &mut [T],
                    scratch: &mut [T],
                ) {
                    self.linearise_blocks(p, kind, runs, first, nodes, out, scratch)
                }
            )*
        }
    };
}

#[cfg(target_arch = "x86_64")]
wide_linearise_blocks! {
    linearise_blocks_avx2: "avx2";
    linearise_blocks_avx512: "avx512f";
}

/// Sites a linearised block kernel call covers (its slot rows are in the band's scratch).
const LINEAR_BLOCK: usize = 256;

/// The flux scales of a linearised block call: none (the gather applies the stencils'
/// weights).
fn ones<T: Real>() -> [T; MAX_ROWS] {
    [T::ONE; MAX_ROWS]
}

/// [`gather_slot`] at `len` consecutive sites from the one based at node `g0`, component `c`
/// into `out[c * stride..][..len]`, from the coordinate-major copy `xs` (component `c` of
/// node `n` at `xs[c * nodes + n]`): the stencil's signed sum by the force's row passes
/// ([`combine_rows_planned`], planned at set-up), the same operations in the same order as at
/// one site, so both agree bit for bit.
#[inline(always)]
fn slot_rows<T: Real>(
    points: &PlannedSum<T, isize>,
    xs: &[T],
    g0: usize,
    out: &mut [T],
    rows: Rows,
) {
    let row = |&o: &isize| &xs[g0.wrapping_add_signed(o)..];
    combine_rows_planned::<T, isize, 1>(points, row, out, rows, true);
}

/// The checks of a product's inputs before it runs: `t` finite, one entry per node in `x`,
/// `v` and `out`. Whether `x` and `v` are finite is asked only of a product that is not
/// ([`product_result`]): a pass over each costs a few percent of the product.
pub(crate) fn check_product<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    x: &[[T; N]],
    t: T,
    v: &[[T; N]],
    out: &[[T; N]],
) -> Result<()> {
    check_time(t)?;
    grid.check_len(x.len(), StatePart::Position)?;
    grid.check_len(v.len(), StatePart::Direction)?;
    grid.check_len(out.len(), StatePart::Force)
}

/// One entry per node, finite at every node of Q.
pub(crate) fn check_node_array<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    a: &[[T; N]],
    part: StatePart,
) -> Result<()> {
    grid.check_len(a.len(), part)?;
    match grid.first_non_finite(a) {
        Some((node, component)) => Err(Error::NonFiniteState {
            part,
            node,
            component,
        }),
        None => Ok(()),
    }
}

/// `Ok` where every entry of a product was finite; otherwise the first non-finite entry of
/// `x`, then of `v`, at a node of Q where there is one (`v` as the product read it: zero at
/// nodes that are not free), or else the first node of Q where the product is not finite.
pub(crate) fn product_result<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    (x, v, free): (&[[T; N]], &[[T; N]], Free<'_>),
    finite: bool,
    out: &[[T; N]],
    t: T,
) -> Result<()> {
    if finite {
        return Ok(());
    }
    check_node_array(grid, x, StatePart::Position)?;
    if let Some((node, component)) = grid.first_non_finite_where(v, |n| free.is_none_or(|f| f[n])) {
        return Err(Error::NonFiniteState {
            part: StatePart::Direction,
            node,
            component,
        });
    }
    let (node, component) = grid.first_non_finite(out).unwrap_or((0, 0));
    Err(Error::NonFiniteHessian {
        t: t.to_f64(),
        node,
        component,
    })
}

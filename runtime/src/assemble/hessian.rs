//! Executor: the second variation of `E_h` assembled as a sparse symmetric matrix
//! ([`SparseHessian`]), for one potential or all of a model's at once.
//!
//! Every site of every kind has a local Hessian over the kind's body slots (`S·N` square),
//! all evaluations of the kind summed; it becomes `H[g+o1, g+o2] += V w1 w2 H_site[s1, s2]`
//! over the stencil points `o1` of slot `s1` and `o2` of slot `s2`. How the local Hessian is
//! formed depends on the projection and on what the potential offers:
//!
//! - exact: `S·N` calls of [`Potential::term_flux_linear`] with unit directions, symmetrised
//!   `(A + Aᵀ)/2` (the provided central differences are symmetric only to their accuracy);
//! - [`Projection::PerSite`] where every evaluation of the kind has a closed form
//!   ([`Potential::term_hessian_projected`]) over slots no other evaluation reads: the local
//!   Hessian is then block diagonal over evaluations, and its projection is the closed forms
//!   side by side, one call a site and evaluation, no unit directions and no eigensolver;
//! - [`Projection::Absolute`] there: `V|Λ|Vᵀ = 2 V max(Λ, 0) Vᵀ − VΛVᵀ`, twice the closed form
//!   minus the exact Hessian, again without an eigensolver;
//! - otherwise the exact local Hessian projected by the Jacobi eigensolver.
//!
//! The sparsity pattern and, for every block row, which (kind, stencil point) pairs reach
//! it and where each of their blocks lands in the row are computed once per model (or
//! assembly) and kept in the [`Workspace`] ([`HessianPattern`]); rows with the same such
//! recipe share it, so the recipe of a whole sheet is a few dozen entries. An assembly is
//! then one pass over chunks of block rows: each chunk walks its rows in order, computes the
//! local Hessians of the sites its next row reaches into a ring per kind (sites a few rows
//! ahead and behind stay in cache; a chunk's first rows recompute the sites of its
//! neighbour's last), and sums each row's blocks in the recipe's fixed order (kind, point of
//! the row's node, point of the column's node, slot pair). Every site's local Hessian is
//! the same computation whichever chunk makes it, so the matrix is bitwise the same for any
//! number of threads and any cut into chunks.

use std::collections::HashMap;
use std::sync::Arc;

use super::*;
use crate::sparse::SparseHessian;
use crate::symmetric_eigen::{project, ProjectScratch};

/// What becomes of each site's local Hessian before it is added to the matrix.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Projection {
    /// The exact second variation of `E_h` (symmetric, possibly indefinite).
    #[default]
    None,
    /// Each site's local Hessian (every evaluation of its kind together) replaced by its
    /// nearest positive semi-definite matrix, negative eigenvalues clamped to zero: a sum of
    /// such is positive semi-definite, as Newton-type solvers need. A site whose Hessian has
    /// no negative eigenvalue is left as it was: exactly where the eigensolver projects it,
    /// up to rounding where the potential's closed form
    /// ([`Potential::term_hessian_projected`]) gives it.
    PerSite,
    /// Each site's local Hessian with its negative eigenvalues replaced by their absolute
    /// values, `V |Λ| Vᵀ`: positive semi-definite too, and stiffer than [`Projection::PerSite`]
    /// against the buckling directions of compressed elements, where Newton's steps converge
    /// much faster from far away (a slack cable, a crumpled sheet). Equal to the exact Hessian
    /// (up to rounding) where that is already PSD.
    Absolute,
}

/// No column: the block's column node is not free.
const NONE: u32 = u32::MAX;

/// One kind as the assembly sees it: its stencil points, the slot pairs each pair of points
/// sums, which site is based at each node, and whether closed forms cover its sites.
struct KindPattern<T> {
    /// Every body slot's stencil points as linear node offsets, sorted, each once.
    points: Vec<isize>,
    /// `(s1, s2, V w1 w2)` for the slot pairs with both weights nonzero, for each pair of
    /// points `(p1, p2)` at `pairs[p1 * points + p2]`.
    pairs: Vec<Range<usize>>,
    terms: Vec<(usize, usize, T)>,
    slots: usize,
    /// The site based at each node (its index in the kind's rest data), [`NONE`] where none is.
    site_of: Vec<u32>,
    /// For every evaluation, the kind's body slot of each of its term's reads, where every
    /// evaluation's reads are single slots that no other read of the kind names; empty
    /// otherwise (no closed form can stand for the local Hessian).
    closed: Vec<Vec<usize>>,
}

/// Row `n`'s recipe: for each (kind, point `p1` of `n`) whose site exists, the place in the
/// row of each column block `p2` ([`NONE`] where that column is dropped).
struct Item {
    kind: usize,
    p1: usize,
    /// Into [`HessianPattern::ranks`]: `points` entries, one per `p2`.
    ranks: usize,
}

/// The set-up of one model's (or assembly's) Hessian: the matrix's pattern and the recipe of
/// every row, shared by every assembly with the same owner and free nodes.
pub(super) struct HessianPattern<T> {
    owner: u64,
    masked: bool,
    nodes: usize,
    row_ptr: Arc<[usize]>,
    cols: Arc<[usize]>,
    kinds: Vec<KindPattern<T>>,
    /// Every row's recipe, an index into `recipes`.
    recipe_of: Vec<u32>,
    recipes: Vec<Range<usize>>,
    items: Vec<Item>,
    ranks: Vec<u32>,
    /// Smallest and largest stencil offset of any kind: a row reaches sites this far away.
    reach: (isize, isize),
}

/// What a workspace keeps for assembled Hessians: the pattern of its owner and the chunks'
/// site rings (taken by a chunk and put back, so they are allocated once per worker).
#[derive(Default)]
pub(super) struct HessianBuffers<T: Real, const N: usize> {
    pattern: Option<Arc<HessianPattern<T>>>,
    rings: Mutex<Vec<Rings<T>>>,
}

/// One chunk's local Hessians of the sites near its current row: kind `k`'s site based at
/// node `g` at `local[k][(g mod len) * d * d ..]`, `len` covering the kind's reach.
#[derive(Default)]
struct Rings<T> {
    local: Vec<Vec<T>>,
    site: SiteScratch<T>,
}

/// What one site's local Hessian needs besides its place in a ring.
#[derive(Default)]
struct SiteScratch<T> {
    /// The closed form's block of one evaluation.
    block: Vec<T>,
    /// The closed forms of every evaluation side by side (the projected local Hessian).
    closed: Vec<T>,
    project: ProjectScratch<T>,
}

/// The fewest block rows a chunk of an assembled Hessian is given.
const MIN_CHUNK_NODES: usize = 512;

fn ring_len(k: &KindPattern<impl Real>) -> usize {
    let (lo, hi) = (k.points[0], k.points[k.points.len() - 1]);
    (hi - lo + 1) as usize
}

impl<T: Real> HessianPattern<T> {
    fn new<const M: usize, const N: usize>(
        assemblies: &[Assembly<T, M, N>],
        owner: u64,
        free: Free<'_>,
    ) -> Self {
        let nodes = assemblies.first().map_or(0, |a| a.plan.grid.len());
        let kinds: Vec<KindPattern<T>> = assemblies
            .iter()
            .flat_map(|a| a.plan.kinds.iter().map(move |k| (a, k)))
            .map(|(a, k)| KindPattern::new(&*a.kernels.inner, k, a.plan.volume, nodes))
            .collect();
        let keep = |n: usize| free.is_none_or(|f| f[n]);
        let reach = kinds.iter().fold((0, 0), |(lo, hi), k| {
            (lo.min(k.points[0]), hi.max(k.points[k.points.len() - 1]))
        });
        let mut row_ptr = Vec::with_capacity(nodes + 1);
        row_ptr.push(0);
        let mut cols = Vec::new();
        let (mut recipe_of, mut recipes, mut items, mut ranks) = (
            Vec::with_capacity(nodes),
            Vec::new(),
            Vec::new(),
            Vec::new(),
        );
        // A recipe by its content: (kind, p1, ranks...) for each item, flattened.
        let mut known: HashMap<Vec<u32>, u32> = HashMap::new();
        let (mut row_cols, mut key) = (Vec::new(), Vec::new());
        for n in 0..nodes {
            row_cols.clear();
            key.clear();
            if keep(n) {
                for k in &kinds {
                    for (_, g) in k.reaching(n) {
                        let of = k.points.iter().map(|&o| g.wrapping_add_signed(o));
                        row_cols.extend(of.filter(|&m| keep(m)));
                    }
                }
                row_cols.sort_unstable();
                row_cols.dedup();
                for (ki, k) in kinds.iter().enumerate() {
                    for (p1, g) in k.reaching(n) {
                        key.extend([ki as u32, p1 as u32]);
                        key.extend(k.points.iter().map(|&o| {
                            row_cols
                                .binary_search(&g.wrapping_add_signed(o))
                                .map_or(NONE, |r| r as u32)
                        }));
                    }
                }
            }
            cols.extend_from_slice(&row_cols);
            row_ptr.push(cols.len());
            let next = recipes.len() as u32;
            let id = *known.entry(key.clone()).or_insert(next);
            if id == next {
                let first = items.len();
                let mut at = 0;
                while at < key.len() {
                    let (kind, p1) = (key[at] as usize, key[at + 1] as usize);
                    let p = kinds[kind].points.len();
                    items.push(Item {
                        kind,
                        p1,
                        ranks: ranks.len(),
                    });
                    ranks.extend_from_slice(&key[at + 2..at + 2 + p]);
                    at += 2 + p;
                }
                recipes.push(first..items.len());
            }
            recipe_of.push(id);
        }
        Self {
            owner,
            masked: free.is_some(),
            nodes,
            row_ptr: row_ptr.into(),
            cols: cols.into(),
            kinds,
            recipe_of,
            recipes,
            items,
            ranks,
            reach,
        }
    }
}

impl<T: Real> KindPattern<T> {
    fn new<const M: usize, const N: usize>(
        p: &dyn ErasedKernels<T, M, N>,
        kind: &Kind<T, M, N>,
        volume: T,
        nodes: usize,
    ) -> Self {
        let slots = kind.body.len();
        let mut points: Vec<isize> = kind
            .body
            .iter()
            .flat_map(|sp| sp.points.sum.sources.iter().copied())
            .collect();
        points.sort_unstable();
        points.dedup();
        if points.is_empty() {
            points.push(0);
        }
        let np = points.len();
        let mut weights = vec![T::ZERO; slots * np];
        for (s, sp) in kind.body.iter().enumerate() {
            let mut at = 0;
            for group in &sp.points.sum.groups {
                for (k, o) in sp.points.sum.sources[at..at + group.pos + group.neg]
                    .iter()
                    .enumerate()
                {
                    let w = &mut weights[s * np + points.binary_search(o).unwrap()];
                    *w = if k < group.pos {
                        *w + group.scale
                    } else {
                        *w - group.scale
                    };
                }
                at += group.pos + group.neg;
            }
        }
        let (mut pairs, mut terms) = (Vec::with_capacity(np * np), Vec::new());
        for p1 in 0..np {
            for p2 in 0..np {
                let first = terms.len();
                for s1 in 0..slots {
                    let w1 = weights[s1 * np + p1];
                    if w1 == T::ZERO {
                        continue;
                    }
                    for s2 in 0..slots {
                        let w2 = weights[s2 * np + p2];
                        if w2 != T::ZERO {
                            terms.push((s1, s2, volume * w1 * w2));
                        }
                    }
                }
                pairs.push(first..terms.len());
            }
        }
        let mut site_of = vec![NONE; nodes];
        for run in &kind.runs {
            for j in 0..run.len {
                site_of[run.start + j] = (run.rest_at + j) as u32;
            }
        }
        let closed = closed_reads::<T, M, N>(p.potential(), kind);
        Self {
            points,
            pairs,
            terms,
            slots,
            site_of,
            closed,
        }
    }

    /// The sites that reach node `n`: (the point of `n` in the site's stencil, base node),
    /// in the order of the points.
    fn reaching(&self, n: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let nodes = self.site_of.len() as isize;
        self.points.iter().enumerate().filter_map(move |(p, &o)| {
            let g = n as isize - o;
            ((0..nodes).contains(&g) && self.site_of[g as usize] != NONE).then_some((p, g as usize))
        })
    }
}

/// For every evaluation of `kind`, the body slot of each read of its term, where each read
/// is one slot and no two reads of the kind's evaluations name the same slot: then the
/// local Hessian is block diagonal over evaluations, and each block is what
/// [`Potential::term_hessian_projected`] describes. Empty otherwise.
fn closed_reads<T: Real, const M: usize, const N: usize>(
    potential: &dyn Potential<T, M, N>,
    kind: &Kind<T, M, N>,
) -> Vec<Vec<usize>> {
    let mut used = vec![false; kind.body.len()];
    let mut out = Vec::with_capacity(kind.evals.len());
    for (term, range) in &kind.evals {
        let info = &potential.terms()[*term];
        let index = &kind.indices[range.clone()];
        let mut slots = Vec::with_capacity(info.reads.len());
        for &read in info.reads {
            let [at] = resolve_slot(read, info.outer as usize, index, M)[..] else {
                return Vec::new();
            };
            let Some(s) = kind.body.iter().position(|sp| sp.key == at) else {
                return Vec::new();
            };
            if std::mem::replace(&mut used[s], true) {
                return Vec::new();
            }
            slots.push(s);
        }
        out.push(slots);
    }
    out
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    /// The local Hessian of the site `i` of `kind` (based at node `g`) into `h` (`d × d`,
    /// `d = S·N`, row-major over (slot, component)), projected as `projection` says.
    #[allow(clippy::too_many_arguments)]
    fn site_hessian(
        &self,
        potential: &dyn Potential<T, M, N>,
        kind: &Kind<T, M, N>,
        kp: &KindPattern<T>,
        x: &[[T; N]],
        g: usize,
        i: usize,
        projection: Projection,
        jets: &mut (Jet<T, M, N>, Jet<T, M, N>),
        h: &mut [T],
        scratch: &mut SiteScratch<T>,
    ) {
        let (jet, rest) = jets;
        self.site_jets(kind, x, g, i, jet, rest);
        let d = kp.slots * N;
        scratch.closed.resize(d * d, T::ZERO);
        let SiteScratch {
            block,
            closed,
            project: eigen,
        } = scratch;
        let by_closed_forms = |block: &mut Vec<T>, out: &mut [T], form: Form| {
            !kp.closed.is_empty()
                && closed_form(potential, kind, kp, jet, rest, block, out, d, form)
        };
        let projected =
            projection != Projection::None && by_closed_forms(block, closed, Form::Projected);
        if projected && projection == Projection::PerSite {
            h.copy_from_slice(closed);
            return;
        }
        if !by_closed_forms(block, h, Form::Exact) {
            exact(potential, kind, jet, rest, h, d);
        }
        match projection {
            Projection::None => {}
            Projection::Absolute if projected => {
                for (e, &p) in h.iter_mut().zip(closed.iter()) {
                    *e = p + p - *e;
                }
            }
            Projection::PerSite => project(h, d, eigen, false),
            Projection::Absolute => project(h, d, eigen, true),
        }
    }
}

/// The exact local Hessian from unit directions, symmetrised.
fn exact<T: Real, const M: usize, const N: usize>(
    potential: &dyn Potential<T, M, N>,
    kind: &Kind<T, M, N>,
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    h: &mut [T],
    d: usize,
) {
    let mut dir = Jet::zero();
    for (s, sp) in kind.body.iter().enumerate() {
        for c in 0..N {
            let mut unit = [T::ZERO; N];
            unit[c] = T::ONE;
            put(&mut dir, sp.key, unit);
            let mut dflux = Flux::zero();
            for (term, range) in &kind.evals {
                let index = &kind.indices[range.clone()];
                potential.term_flux_linear(*term, index, jet, rest, &dir, &mut dflux);
            }
            // Column (s, c) of the local Hessian.
            for (s2, sp2) in kind.body.iter().enumerate() {
                let f = take(&dflux, sp2.key);
                for c2 in 0..N {
                    h[(s2 * N + c2) * d + s * N + c] = f[c2];
                }
            }
        }
        put(&mut dir, sp.key, [T::ZERO; N]);
    }
    for a in 0..d {
        for b in a + 1..d {
            let m = T::HALF * (h[a * d + b] + h[b * d + a]);
            h[a * d + b] = m;
            h[b * d + a] = m;
        }
    }
}

/// Which closed form of a term's Hessian block.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Form {
    /// [`Potential::term_hessian`].
    Exact,
    /// [`Potential::term_hessian_projected`].
    Projected,
}

/// The local Hessian from every evaluation's closed form (`form`), side by side, into `out`
/// (`d × d`); false where some evaluation has none at this site (`out` then holds a part).
#[allow(clippy::too_many_arguments)]
fn closed_form<T: Real, const M: usize, const N: usize>(
    potential: &dyn Potential<T, M, N>,
    kind: &Kind<T, M, N>,
    kp: &KindPattern<T>,
    jet: &Jet<T, M, N>,
    rest: &Jet<T, M, N>,
    block: &mut Vec<T>,
    out: &mut [T],
    d: usize,
    form: Form,
) -> bool {
    out.fill(T::ZERO);
    for ((term, range), slots) in kind.evals.iter().zip(&kp.closed) {
        let r = slots.len() * N;
        block.resize(r * r, T::ZERO);
        let index = &kind.indices[range.clone()];
        let block = &mut block[..r * r];
        let done = match form {
            Form::Exact => potential.term_hessian(*term, index, jet, rest, block),
            Form::Projected => potential.term_hessian_projected(*term, index, jet, rest, block),
        };
        if done.is_none() {
            return false;
        }
        for (a, &sa) in slots.iter().enumerate() {
            for (b, &sb) in slots.iter().enumerate() {
                for i in 0..N {
                    let from = &block[(a * N + i) * r + b * N..][..N];
                    out[(sa * N + i) * d + sb * N..][..N].copy_from_slice(from);
                }
            }
        }
    }
    true
}

impl<T: Real, const N: usize> HessianBuffers<T, N> {
    /// The pattern of `owner`'s Hessian, made on first use.
    fn pattern<const M: usize>(
        &mut self,
        assemblies: &[Assembly<T, M, N>],
        owner: u64,
        free: Free<'_>,
    ) -> Arc<HessianPattern<T>> {
        match &self.pattern {
            Some(p) if p.owner == owner && p.masked == free.is_some() => p.clone(),
            _ => {
                let p = Arc::new(HessianPattern::new(assemblies, owner, free));
                self.pattern = Some(p.clone());
                self.rings
                    .get_mut()
                    .unwrap_or_else(|e| e.into_inner())
                    .clear();
                p
            }
        }
    }
}

/// The summed Hessian of every potential of `assemblies` (one grid) at `x`, `t`; rows and
/// columns of nodes that `free` says are not free are left out (zero). Lengths have been
/// checked. `out`, where it has this owner's pattern, is overwritten in place.
#[allow(clippy::too_many_arguments)]
pub(super) fn hessian<T: Real, const M: usize, const N: usize>(
    assemblies: &[Assembly<T, M, N>],
    owner: u64,
    ws: &mut Workspace<T, M, N>,
    x: &[[T; N]],
    t: T,
    projection: Projection,
    free: Free<'_>,
    out: Option<&mut SparseHessian<T, N>>,
) -> Option<SparseHessian<T, N>> {
    let buffers = &mut ws.hessian;
    let pattern = buffers.pattern(assemblies, owner, free);
    let pat = &*pattern;
    let mut fresh = None;
    let values = match out {
        Some(h) if h.has_pattern(&pat.row_ptr, &pat.cols) => h.values_mut(),
        Some(h) => {
            *h = SparseHessian::from_shared(
                pat.nodes,
                pat.row_ptr.clone(),
                pat.cols.clone(),
                vec![T::ZERO; pat.cols.len() * N * N],
            );
            h.values_mut()
        }
        None => fresh.insert(vec![T::ZERO; pat.cols.len() * N * N]),
    };
    // Every site's computation is the same whichever chunk makes it, so the cut may follow
    // the pool: one chunk on one thread, four per thread otherwise, none much shorter than
    // the reach (whose sites a chunk recomputes), and none so small that waking a thread
    // costs more than its rows (a cable of 65 nodes waited on its second chunk for a
    // quarter of each Newton iteration).
    let threads = rayon::current_num_threads();
    let span = (pat.reach.1 - pat.reach.0) as usize + 1;
    let chunks = match threads {
        1 => 1,
        _ => (4 * threads)
            .min(pat.nodes / (8 * span))
            .min(pat.nodes / MIN_CHUNK_NODES)
            .max(1),
    };
    let mut parts = Vec::with_capacity(chunks);
    let mut rest = &mut values[..];
    let mut done = 0;
    for c in 0..chunks {
        let end = pat.nodes * (c + 1) / chunks;
        let len = (pat.row_ptr[end] - pat.row_ptr[done]) * N * N;
        let (part, tail) = rest.split_at_mut(len);
        parts.push((done..end, part));
        rest = tail;
        done = end;
    }
    let kinds: Vec<(&Plan<T, M, N>, &dyn ErasedKernels<T, M, N>, &Kind<T, M, N>)> = assemblies
        .iter()
        .flat_map(|a| {
            a.plan
                .kinds
                .iter()
                .map(move |k| (&a.plan, &*a.kernels.inner, k))
        })
        .collect();
    let rings = &buffers.rings;
    parts.into_par_iter().for_each(|(rows, values)| {
        let lock = || rings.lock().unwrap_or_else(|e| e.into_inner());
        let mut ring = lock().pop().unwrap_or_default();
        chunk(pat, &kinds, x, t, projection, rows, values, &mut ring);
        lock().push(ring);
    });
    fresh.map(|v| SparseHessian::from_shared(pat.nodes, pat.row_ptr.clone(), pat.cols.clone(), v))
}

/// The block rows `rows` into `values` (theirs only), in order: before each row, the local
/// Hessians of the sites it reaches that are not in the rings yet.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn chunk<T: Real, const M: usize, const N: usize>(
    pat: &HessianPattern<T>,
    kinds: &[(&Plan<T, M, N>, &dyn ErasedKernels<T, M, N>, &Kind<T, M, N>)],
    x: &[[T; N]],
    t: T,
    projection: Projection,
    rows: Range<usize>,
    values: &mut [T],
    ring: &mut Rings<T>,
) {
    let nn = N * N;
    ring.local.resize_with(pat.kinds.len(), Vec::new);
    for (local, kp) in ring.local.iter_mut().zip(&pat.kinds) {
        let d = kp.slots * N;
        local.resize(ring_len(kp) * d * d, T::ZERO);
    }
    let Rings {
        local,
        site: scratch,
    } = ring;
    // One pair of jets a kind, so that none holds slots of another kind's sites (which its
    // terms do not read, but a jet carries) and none is cleared between rows.
    let mut jets: Vec<(Jet<T, M, N>, Jet<T, M, N>)> = pat
        .kinds
        .iter()
        .map(|_| {
            let mut pair = (Jet::zero(), Jet::zero());
            pair.0.t = t;
            pair
        })
        .collect();
    // The next base node whose site each kind has not computed yet.
    let mut next: Vec<usize> = pat
        .kinds
        .iter()
        .map(|kp| (rows.start as isize - kp.points[kp.points.len() - 1]).max(0) as usize)
        .collect();
    let first = pat.row_ptr[rows.start];
    for n in rows {
        for (k, kp) in pat.kinds.iter().enumerate() {
            let last = n as isize - kp.points[0];
            let upto = (last + 1).clamp(0, pat.nodes as isize) as usize;
            let (plan, kernels, kind) = kinds[k];
            let (d, len) = (kp.slots * N, ring_len(kp));
            for g in next[k]..upto {
                let i = kp.site_of[g];
                if i != NONE {
                    let h = &mut local[k][(g % len) * d * d..][..d * d];
                    plan.site_hessian(
                        kernels.potential(),
                        kind,
                        kp,
                        x,
                        g,
                        i as usize,
                        projection,
                        &mut jets[k],
                        h,
                        scratch,
                    );
                    // A positive weight commutes with the projection.
                    if let Some(&w) = kind.weights.get(i as usize) {
                        h.iter_mut().for_each(|e| *e *= w);
                    }
                }
            }
            next[k] = next[k].max(upto);
        }
        let row = &mut values[(pat.row_ptr[n] - first) * nn..(pat.row_ptr[n + 1] - first) * nn];
        row.fill(T::ZERO);
        for item in &pat.items[pat.recipes[pat.recipe_of[n] as usize].clone()] {
            let kp = &pat.kinds[item.kind];
            let (np, d, len) = (kp.points.len(), kp.slots * N, ring_len(kp));
            let g = n.wrapping_add_signed(-kp.points[item.p1]);
            let h = &local[item.kind][(g % len) * d * d..][..d * d];
            let ranks = &pat.ranks[item.ranks..][..np];
            for (p2, &rank) in ranks.iter().enumerate() {
                if rank == NONE {
                    continue;
                }
                // The block summed in registers and stored once: summed in place, each term's
                // additions waited on the stores of the one before.
                let out = &mut row[rank as usize * nn..][..nn];
                let mut block = [[T::ZERO; N]; N];
                for (c1, line) in block.iter_mut().enumerate() {
                    line.copy_from_slice(&out[c1 * N..][..N]);
                }
                for &(s1, s2, w) in &kp.terms[kp.pairs[item.p1 * np + p2].clone()] {
                    for (c1, line) in block.iter_mut().enumerate() {
                        let from = &h[(s1 * N + c1) * d + s2 * N..][..N];
                        for (o, &f) in line.iter_mut().zip(from) {
                            *o += w * f;
                        }
                    }
                }
                for (c1, line) in block.iter().enumerate() {
                    out[c1 * N..][..N].copy_from_slice(line);
                }
            }
        }
    }
}

/// The checks of an assembled Hessian's inputs: `t` finite, `x` of one entry per node and
/// finite at every node of Q.
pub(crate) fn check_matrix<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    x: &[[T; N]],
    t: T,
) -> Result<()> {
    check_time(t)?;
    check_node_array(grid, x, StatePart::Position)
}

/// The matrix where every entry is finite, otherwise the first block row where one is not.
pub(crate) fn matrix_result<T: Real, const N: usize>(
    h: SparseHessian<T, N>,
    t: T,
) -> Result<SparseHessian<T, N>> {
    check_finite(&h, t).map(|()| h)
}

/// `Ok` where every entry of `h` is finite, otherwise the first block row where one is not.
pub(crate) fn check_finite<T: Real, const N: usize>(h: &SparseHessian<T, N>, t: T) -> Result<()> {
    match h.first_non_finite() {
        None => Ok(()),
        Some((node, component)) => Err(Error::NonFiniteHessian {
            t: t.to_f64(),
            node,
            component,
        }),
    }
}

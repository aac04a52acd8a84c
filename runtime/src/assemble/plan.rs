use super::*;

/// One point of a slot's stencil as read from the window of transposed node rows: the node
/// `offset` places from the site's base node there (rows and in-row places padded, see
/// [`NodeRows`]).
#[derive(Clone, Copy)]
pub(super) struct Tap {
    pub(super) offset: isize,
}

/// A slot with its stencil as a signed sum over linear node offsets (for node arrays) and the
/// same sum over taps (for the window of transposed node rows).
pub(super) struct SlotPlan<T> {
    pub(super) key: SlotAt,
    /// The stencil over node offsets (node arrays), its row passes over consecutive sites
    /// planned once ([`node_offset`]).
    pub(super) points: PlannedSum<T, isize>,
    pub(super) taps: SignedSum<T, Tap>,
}

/// Consecutive sites along the last axis.
pub(super) struct Run {
    /// Node index of the first site's base node.
    pub(super) start: usize,
    pub(super) len: usize,
    /// Index of the first site in the kind's rest data (in sites).
    pub(super) rest_at: usize,
}

/// One source of the transposed stencils: node `n` reads `flux[ring_slot](n - offset)`, the
/// offset split into rows and padded in-row places.
#[derive(Clone, Copy)]
pub(super) struct GatherSource {
    pub(super) ring_slot: usize,
    pub(super) row_delta: isize,
    pub(super) pad_offset: isize,
}

impl GatherSource {
    /// How many places `other`'s row starts after this one's where both read one row of the
    /// ring ([`PlannedSum::new`]); a source reads `pad_offset` places before its row.
    pub(super) fn offset_to(&self, other: &Self) -> Option<isize> {
        let one_row = (self.ring_slot, self.row_delta) == (other.ring_slot, other.row_delta);
        one_row.then_some(self.pad_offset - other.pad_offset)
    }
}

/// Where the rows of one evaluation's block kernel come from: for each of the term's body
/// reads (in `TermInfo` order) the kind's body slot, the same for the rest reads, the body
/// reads ordered by slot (so the flux rows can be split off the ring in address order), and
/// the evaluation's rows of the kind's rest cache.
pub(super) struct BatchEval {
    pub(super) body: Vec<usize>,
    pub(super) rest: Vec<usize>,
    /// `(slot, k)` for every body read `k`, sorted by slot (the slots are distinct).
    pub(super) order: Vec<(usize, usize)>,
    /// First row of this evaluation's rest cache in the kind's `cache_data` (in rows of
    /// `sites`), and the number of rows.
    pub(super) cache_at: usize,
    pub(super) cache_rows: usize,
    /// Whether no earlier evaluation of the kind writes any of this one's slots: its kernel
    /// then writes its flux rows (`FRESH`) instead of adding to cleared ones.
    pub(super) fresh: bool,
    /// The orders of the term's body reads: a slot source that stands for fewer has no
    /// kernel for it ([`SlotSource::ORDERS`]).
    pub(super) orders: SlotOrders,
    /// Whether the potential offers the term's linearised block kernel
    /// ([`crate::block::BlockKernels::term_flux_linear_block`]).
    pub(super) linear: bool,
}

/// The most rows (body slots times `N`, or rest-cache rows) one evaluation may pass to a
/// block kernel; evaluations with more run site by site.
pub(super) const MAX_ROWS: usize = 24;

pub(super) struct Kind<T, const M: usize, const N: usize> {
    pub(super) shift: [T; M],
    /// Smallest and largest stencil offset along the row axis.
    pub(super) row_lo: isize,
    pub(super) row_hi: isize,
    pub(super) body: Vec<SlotPlan<T>>,
    pub(super) rest: Vec<SlotPlan<T>>,
    /// (term, range into `indices`) of every evaluation at this kind's sites.
    pub(super) evals: Vec<(usize, Range<usize>)>,
    pub(super) indices: Vec<usize>,
    /// One entry per evaluation where every evaluation runs as a block kernel
    /// ([`crate::block::BlockKernels::term_flux_block`]); empty where the kind runs site by site.
    pub(super) batch: Vec<BatchEval>,
    /// How [`Plan::block_batched`] forms the body slots inside the kernel, where it can;
    /// `None` where the slot values are written to rows first.
    pub(super) in_kernel: Option<InKernel>,
    /// For a batched kind, the body slots whose flux rows are cleared before each block
    /// ([`cleared_slots`]).
    pub(super) cleared: Vec<usize>,
    pub(super) uses_q: bool,
    pub(super) runs: Vec<Run>,
    /// CSR over all lines of the grid: runs of line `l` are `runs[line_runs[l]..line_runs[l+1]]`.
    pub(super) line_runs: Vec<usize>,
    /// Whether every line has the same runs at the same in-line places (no mask cuts this
    /// kind's sites): the ring places between runs are then never written and stay zero from
    /// allocation, so a row need not zero them again.
    pub(super) same_lines: bool,
    /// The rows with sites, first to last.
    pub(super) site_rows: Range<usize>,
    /// Where every line has the same runs: each run of a row as (padded in-row place, length),
    /// lines in order, and the padded in-row places between them (the row's padding included)
    /// that some node's gather reads. A block kernel call over several rows writes those
    /// places too, and they are zeroed after it.
    pub(super) row_runs: Vec<(usize, usize)>,
    pub(super) gaps: Vec<usize>,
    /// What each body slot's fluxes are multiplied by on their way into the site ring: the
    /// scale of the slot's transposed stencil where that is one group (whose scale in the
    /// gather is then 1), otherwise 1.
    pub(super) flux_scale: Vec<T>,
    /// The rest slots at every site, slot-major: slot `s` of site `i` is `[s * sites + i]`.
    pub(super) rest_data: Vec<[T; N]>,
    /// The rest caches of the batched evaluations ([`crate::block::BlockKernels::term_rest_block`]): row `k`
    /// at `k * Layout::cache_len()`, each site at its [`Layout::cache_place`].
    pub(super) cache_data: Vec<T>,
    pub(super) first_slot: usize,
    pub(super) sites: usize,
    /// Each site's weight relative to `V` (in site order) under
    /// [`Quadrature::SecondOrder`]; empty under the reference weights (all 1).
    pub(super) weights: Vec<T>,
    /// The sites (base node, site) whose weight is not 1, in site order.
    pub(super) boundary: Vec<(usize, usize)>,
}

/// Everything about a potential's discretisation that does not depend on the kernel type.
pub(super) struct Plan<T, const M: usize, const N: usize> {
    pub(super) grid: Grid<T, M>,
    pub(super) layout: Layout,
    pub(super) kinds: Vec<Kind<T, M, N>>,
    /// The transposed stencils of every body slot: node `n`'s force is this sum of flux rows.
    pub(super) gather: PlannedSum<T, GatherSource>,
    pub(super) scratch_len: ScratchLen,
    pub(super) volume: T,
    /// The vector width of the row passes (the gather's, the slot rows'), the model's
    /// ([`Assembly::set_vector_width`]), whatever width the kernels run at.
    pub(super) width: VectorWidth,
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    /// The plan of a potential on `grid`, step by step: the potential's own checks, the
    /// memory layout of the grid's rows, the evaluations grouped by where they sit, each
    /// group planned as a site kind, then how far kinds reach and what a worker holds.
    pub(super) fn new(
        grid: &Grid<T, M>,
        kernels: &dyn ErasedKernels<T, M, N>,
        quadrature: Quadrature,
    ) -> Result<Self> {
        let potential = kernels.potential();
        check_potential(potential)?;
        let mut layout = Layout::new(grid);
        let offsets = Offsets::new(grid);
        let mut gather = SignedSum {
            groups: Vec::new(),
            sources: Vec::new(),
        };
        let mut kinds: Vec<Kind<T, M, N>> = Vec::new();
        for group in group_evaluations(potential, &grid.spacing()) {
            let first_slot = kinds.iter().map(|k| k.body.len()).sum();
            let at = KindAt {
                grid,
                layout: &layout,
                offsets: &offsets,
                first_slot,
            };
            kinds.push(Kind::plan(group, kernels, &at, &mut gather));
        }
        if quadrature == Quadrature::SecondOrder {
            for kind in &mut kinds {
                (kind.weights, kind.boundary) = kind.second_order_weights(grid);
            }
        }
        layout.reach(kinds.iter().map(|k| (k.row_lo, k.row_hi)));
        let scratch_len = ScratchLen::of(&layout, &kinds);
        Ok(Self {
            grid: grid.clone(),
            layout,
            kinds,
            gather: PlannedSum::new(gather, GatherSource::offset_to),
            scratch_len,
            volume: grid.cell_volume(),
            width: VectorWidth::Widest.supported(),
        })
    }
}

/// The potential's checks that need no grid: its fixed axes exist in `M`, its literals in
/// `M` and `N`, its coefficients are usable.
fn check_potential<T: Real, const M: usize, const N: usize>(
    potential: &dyn Potential<T, M, N>,
) -> Result<()> {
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
    Ok(())
}

/// The (term, assignment) evaluations that share sites: one staggering and one set of
/// stencil points, so one jet a site serves them all.
struct EvalGroup<const M: usize> {
    staggered: [bool; M],
    /// Every stencil point of every slot, sorted, each once.
    points: Vec<[isize; M]>,
    /// The body and rest slots read, sorted, each once.
    body: Vec<SlotAt>,
    rest: Vec<SlotAt>,
    evals: Vec<(usize, Vec<usize>)>,
    uses_q: bool,
}

/// Every evaluation of the potential's terms, grouped by staggered axes and stencil points,
/// in order of first appearance.
fn group_evaluations<T: Real, const M: usize, const N: usize>(
    potential: &dyn Potential<T, M, N>,
    spacing: &[T; M],
) -> Vec<EvalGroup<M>> {
    let mut groups: Vec<EvalGroup<M>> = Vec::new();
    for (term, info) in potential.terms().iter().enumerate() {
        for index in info.assignments(M) {
            let pl = place::<M>(info, &index);
            let mut points: Vec<[isize; M]> = pl
                .body
                .iter()
                .chain(pl.rest.iter())
                .flat_map(|&s| slot_stencil(s, &pl.staggered, spacing))
                .map(|p| p.offset)
                .collect();
            if points.is_empty() {
                points.push([0; M]);
            }
            points.sort();
            points.dedup();
            let same = |g: &EvalGroup<M>| g.staggered == pl.staggered && g.points == points;
            let k = match groups.iter().position(same) {
                Some(k) => k,
                None => {
                    groups.push(EvalGroup {
                        staggered: pl.staggered,
                        points,
                        body: Vec::new(),
                        rest: Vec::new(),
                        evals: Vec::new(),
                        uses_q: false,
                    });
                    groups.len() - 1
                }
            };
            let g = &mut groups[k];
            g.body.extend(pl.body);
            g.rest.extend(pl.rest);
            g.evals.push((term, index));
            g.uses_q |= info.uses_q;
        }
    }
    for g in &mut groups {
        g.body.sort();
        g.body.dedup();
        g.rest.sort();
        g.rest.dedup();
    }
    groups
}

/// A stencil offset in node units as the buffers see it: linear in node arrays, its row
/// and padded in-row place in the windows and rings.
struct Offsets<const M: usize> {
    strides: [usize; M],
    pad_strides: [usize; M],
    /// The axes within a row: all but the first, or the only one of a curve.
    in_row: Range<usize>,
    padded_row: usize,
}

impl<const M: usize> Offsets<M> {
    fn new<T: Real>(grid: &Grid<T, M>) -> Self {
        let PaddedRow {
            in_row,
            pad_strides,
            padded_row,
        } = PaddedRow::of(&grid.counts());
        Self {
            strides: grid.strides(),
            pad_strides,
            in_row,
            padded_row,
        }
    }

    fn linear(&self, o: &[isize; M]) -> isize {
        (0..M).map(|a| o[a] * self.strides[a] as isize).sum()
    }

    fn row(&self, o: &[isize; M]) -> isize {
        if M >= 2 {
            o[0]
        } else {
            0
        }
    }

    fn pad(&self, o: &[isize; M]) -> isize {
        self.in_row
            .clone()
            .map(|a| o[a] * self.pad_strides[a] as isize)
            .sum()
    }

    fn tap(&self, o: &[isize; M]) -> Tap {
        Tap {
            offset: self.row(o) * self.padded_row as isize + self.pad(o),
        }
    }
}

/// What planning one kind reads besides its group: the grid, the layout, the offsets, and
/// the kind's first slot in the site ring.
struct KindAt<'p, T, const M: usize> {
    grid: &'p Grid<T, M>,
    layout: &'p Layout,
    offsets: &'p Offsets<M>,
    first_slot: usize,
}

/// A kind's sites: runs along the last axis, line by line.
struct Sites {
    runs: Vec<Run>,
    line_runs: Vec<usize>,
    count: usize,
}

/// Where every line of a kind has the same runs: the rows with sites, each row's runs and
/// the places between them a gather reads ([`Kind::row_runs`], [`Kind::gaps`]).
struct LineShape {
    same_lines: bool,
    site_rows: Range<usize>,
    row_runs: Vec<(usize, usize)>,
    gaps: Vec<usize>,
}

impl<T: Real, const M: usize, const N: usize> Kind<T, M, N> {
    /// One group of evaluations planned as a site kind: its slots' stencils, its block
    /// kernels, its transposed stencils (added to `gather`), its sites.
    fn plan(
        group: EvalGroup<M>,
        kernels: &dyn ErasedKernels<T, M, N>,
        at: &KindAt<'_, T, M>,
        gather: &mut SignedSum<T, GatherSource>,
    ) -> Self {
        let spacing = at.grid.spacing();
        let body = slot_plans(&group.body, &group.staggered, &spacing, at.offsets);
        let rest = slot_plans(&group.rest, &group.staggered, &spacing, at.offsets);
        let batch = batch_evals(kernels, &group.body, &group.rest, &group.evals);
        let mut in_kernel = in_kernel(&body, &batch);
        let (flux_scale, transposed) = transposed_stencils(&group, at);
        // A face's two slots are stored as their sum and difference where the kernels can
        // ([`paired_gather`]); a face whose evaluations do not all read both slots in one
        // order forms its slots in rows first instead.
        let paired = (in_kernel == Some(InKernel::Corners))
            .then(|| paired_gather(&transposed, &batch))
            .flatten();
        if in_kernel == Some(InKernel::Corners) && paired.is_none() {
            in_kernel = None;
        }
        let first_source = gather.sources.len();
        match paired {
            Some(pair) => gather.extend(pair),
            None => transposed.into_iter().for_each(|t| gather.extend(t)),
        }
        // A node at padded in-row place `p` reads this kind's flux rows at `p - offset`.
        let read_offsets: Vec<isize> = gather.sources[first_source..]
            .iter()
            .map(|e| e.pad_offset)
            .collect();
        let cleared = cleared_slots(body.len(), &batch);
        let mut indices = Vec::new();
        let evals = group
            .evals
            .into_iter()
            .map(|(term, index)| {
                let start = indices.len();
                indices.extend(index);
                (term, start..indices.len())
            })
            .collect();
        let sites = find_sites(at.grid, at.layout, &group.points, at.offsets);
        let lines = line_shape(&sites, at.layout, &read_offsets);
        let rows = group.points.iter().map(|o| at.offsets.row(o));
        Kind {
            shift: site_shift(&group.staggered, &spacing),
            row_lo: rows.clone().min().unwrap_or(0),
            row_hi: rows.max().unwrap_or(0),
            body,
            rest,
            evals,
            indices,
            batch,
            in_kernel,
            cleared,
            uses_q: group.uses_q,
            runs: sites.runs,
            line_runs: sites.line_runs,
            same_lines: lines.same_lines,
            site_rows: lines.site_rows,
            row_runs: lines.row_runs,
            gaps: lines.gaps,
            flux_scale,
            rest_data: Vec::new(),
            cache_data: Vec::new(),
            first_slot: at.first_slot,
            sites: sites.count,
            weights: Vec::new(),
            boundary: Vec::new(),
        }
    }
}

/// Each slot's stencil as a signed sum over node offsets and over window taps.
/// How many places the row of node offset `b` starts after that of `a`, both cut from one
/// node array (or one component row of a coordinate-major copy of it).
pub(super) fn node_offset(a: &isize, b: &isize) -> Option<isize> {
    Some(b - a)
}

fn slot_plans<T: Real, const M: usize>(
    slots: &[SlotAt],
    staggered: &[bool; M],
    spacing: &[T; M],
    offsets: &Offsets<M>,
) -> Vec<SlotPlan<T>> {
    slots
        .iter()
        .map(|&key| {
            let stencil: Vec<_> = slot_stencil(key, staggered, spacing)
                .iter()
                .map(|p| (p.offset, p.weight))
                .collect();
            let sum = SignedSum::factorise(&stencil);
            SlotPlan {
                key,
                points: PlannedSum::new(sum.map(|o| offsets.linear(o)), node_offset),
                taps: sum.map(|o| offsets.tap(o)),
            }
        })
        .collect()
}

/// Each body slot's transposed stencil as gather sources in the site ring, and the scale its
/// fluxes take on their way there ([`Kind::flux_scale`]).
fn transposed_stencils<T: Real, const M: usize>(
    group: &EvalGroup<M>,
    at: &KindAt<'_, T, M>,
) -> (Vec<T>, Vec<SignedSum<T, GatherSource>>) {
    let spacing = at.grid.spacing();
    let volume = at.grid.cell_volume();
    let mut flux_scale = Vec::with_capacity(group.body.len());
    let mut transposed = Vec::with_capacity(group.body.len());
    for (s, &key) in group.body.iter().enumerate() {
        // `∂E_h/∂x_n = V Σ_sites w_p flux(n - p)`: the slot's stencil, transposed and scaled
        // by `-V`.
        let stencil: Vec<_> = slot_stencil(key, &group.staggered, &spacing)
            .iter()
            .map(|p| (p.offset, p.weight))
            .collect();
        let mut sum = SignedSum::factorise(&stencil)
            .map(|o| GatherSource {
                ring_slot: at.first_slot + s,
                row_delta: at.offsets.row(o),
                pad_offset: at.offsets.pad(o),
            })
            .scaled(-volume);
        // A one-group stencil's scale moves into the slot's fluxes, which the kernels
        // multiply at no extra cost a site, so the gather only adds and subtracts.
        flux_scale.push(match &mut sum.groups[..] {
            [one] => std::mem::replace(&mut one.scale, T::ONE),
            _ => T::ONE,
        });
        transposed.push(sum);
    }
    (flux_scale, transposed)
}

/// The sites: base nodes whose every stencil point is a node in Q, as runs along each line.
fn find_sites<T: Real, const M: usize>(
    grid: &Grid<T, M>,
    layout: &Layout,
    points: &[[isize; M]],
    offsets: &Offsets<M>,
) -> Sites {
    let counts = grid.counts();
    let exists = |g: usize| -> bool {
        let p = grid.multi_index(g);
        points.iter().all(|o| {
            (0..M).all(|a| {
                let c = p[a] as isize + o[a];
                c >= 0 && (c as usize) < counts[a]
            }) && grid.inside()[g.wrapping_add_signed(offsets.linear(o))]
        })
    };
    let line_len = layout.line_len;
    let mut runs = Vec::new();
    let mut line_runs = vec![0];
    let mut count = 0;
    for line in 0..layout.rows * layout.lines_per_row {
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
                    rest_at: count,
                });
                count += c - start;
            } else {
                c += 1;
            }
        }
        line_runs.push(runs.len());
    }
    Sites {
        runs,
        line_runs,
        count,
    }
}

/// The rows with sites, and whether all their lines have the same runs (the rows of edges
/// and faces along the first axis stop one short of the grid's); if so, a row's runs and the
/// places between them that a node's gather reads at `read_offsets`.
fn line_shape(sites: &Sites, layout: &Layout, read_offsets: &[isize]) -> LineShape {
    let (runs, line_runs) = (&sites.runs, &sites.line_runs);
    let (line_len, lines_per_row) = (layout.line_len, layout.lines_per_row);
    let in_line = |l: usize| {
        runs[line_runs[l]..line_runs[l + 1]]
            .iter()
            .map(move |run| (run.start - l * line_len, run.len))
    };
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
        gaps.extend(covered..layout.padded_row);
        // Only the places some node's gather reads need zeros; the gather's values at other
        // places (the pads) are never stored.
        let is_node_place = |p: isize| {
            layout.line_pad_base.iter().any(|&b| {
                let b = b as isize;
                (b..b + line_len as isize).contains(&p)
            })
        };
        gaps.retain(|&g| read_offsets.iter().any(|&o| is_node_place(g as isize + o)));
    }
    LineShape {
        same_lines,
        site_rows,
        row_runs,
        gaps,
    }
}

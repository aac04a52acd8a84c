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
    pub(super) points: SignedSum<T, isize>,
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
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    pub(super) fn new(grid: &Grid<T, M>, kernels: &dyn ErasedKernels<T, M, N>) -> Result<Self> {
        let potential = kernels.potential();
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
            let batch = batch_evals(kernels, &proto.body, &proto.rest, &proto.evals);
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
        Ok(Self {
            grid: grid.clone(),
            layout,
            kinds,
            gather: PlannedSum::new(gather, GatherSource::offset_to),
            scratch_len,
            volume,
        })
    }
}

use super::*;

/// How a pass stores the force: over what the buffer holds, or added to it (a potential
/// after the first, evaluated on its own).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum ForceWrite {
    Overwrite,
    Add,
}

/// What a chunk's walk does at each row, for one potential or for all of a model's.
pub(super) trait RowWork<T: Real> {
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
pub(super) struct ChunkBuffers<'a, T> {
    pub(super) nodes: &'a mut [T],
    pub(super) acc: &'a mut [T],
}

/// One chunk's walk over its rows `own`, band by band: transposes the node rows a band's
/// sites read into the node window (they reach `reach.0` rows below and `reach.1` above;
/// when the window is full its last rows move to its front), computes the band's site rows,
/// then gathers every node row whose site rows `i - 1 ..= i + 1` are all computed and writes
/// it into `force` (the chunk's rows), overwriting or adding. Adding starts from the force
/// row itself, so that each entry of the sum is added to it in the same order whether the
/// potentials run one by one or in one fused pass.
///
/// With `check`, each force row is checked for finiteness as it is written, while it is in
/// cache (a pass over the whole force afterwards reads it back from memory on large grids);
/// returns whether every row was finite (`true` without `check`).
#[allow(clippy::too_many_arguments)]
pub(super) fn walk_chunk<T: Real, const N: usize>(
    lay: &Layout,
    reach: (usize, usize),
    x: &[[T; N]],
    own: &Range<usize>,
    buffers: ChunkBuffers<'_, T>,
    force: &mut [[T; N]],
    write: ForceWrite,
    check: bool,
    work: &mut impl RowWork<T>,
) -> bool {
    let ChunkBuffers { nodes, acc } = buffers;
    let (pr, row_len, line_len) = (lay.padded_row, lay.row_len, lay.line_len);
    let (lo, hi) = (reach.0 as isize, reach.1 as isize);
    let overwrite = write == ForceWrite::Overwrite;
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
    let mut finite = true;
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
            if check {
                finite &= all_finite(f.as_flattened());
            }
            next += rows;
        }
        b = e;
        k += 1;
    }
    finite
}

/// One potential's rows.
pub(super) struct OnePotential<'a, T: Real, const M: usize, const N: usize> {
    pub(super) plan: &'a Plan<T, M, N>,
    pub(super) potential: &'a dyn ErasedKernels<T, M, N>,
    pub(super) t: T,
    pub(super) scratch: &'a mut Scratch<T, M, N>,
    pub(super) energy: RowEnergy<'a, T>,
}

impl<T: Real, const M: usize, const N: usize> RowWork<T> for OnePotential<'_, T, M, N> {
    fn site_band(
        &mut self,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
    ) {
        self.plan.site_band(
            self.potential,
            self.t,
            b,
            e,
            w,
            own,
            nodes,
            self.scratch,
            &mut self.energy,
        );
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

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    pub(super) fn own_rows(&self, c: usize, chunk_rows: usize) -> Range<usize> {
        c * chunk_rows..((c + 1) * chunk_rows).min(self.layout.rows)
    }

    /// One chunk of [`Assembly::force`]: the force of rows `own` into `force`, their
    /// energies into `energy`, with a worker's `scratch` of this potential; whether the rows
    /// are finite where `check` asks (see [`walk_chunk`]).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn chunk_force(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
        x: &[[T; N]],
        t: T,
        own: Range<usize>,
        force: &mut [[T; N]],
        write: ForceWrite,
        check: bool,
        scratch: &mut Scratch<T, M, N>,
        energy: RowEnergy<'_, T>,
    ) -> bool {
        let lay = &self.layout;
        scratch.ensure(self.scratch_len);
        let mut nodes = std::mem::take(&mut scratch.nodes);
        let mut acc = std::mem::take(&mut scratch.acc);
        let mut one = OnePotential {
            plan: self,
            potential: p,
            t,
            scratch,
            energy,
        };
        let buffers = ChunkBuffers {
            nodes: &mut nodes,
            acc: &mut acc,
        };
        let finite = walk_chunk(
            lay,
            (lay.node_lo, lay.node_hi),
            x,
            &own,
            buffers,
            force,
            write,
            check,
            &mut one,
        );
        scratch.nodes = nodes;
        scratch.acc = acc;
        finite
    }
}

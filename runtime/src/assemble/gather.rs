use super::*;

/// Where a gather writes.
pub(super) enum GatherOut<'a, T> {
    /// The padded, coordinate-major gather rows (see [`write_rows`]).
    Rows(&'a mut [T]),
    /// One node row of the force itself, its `[T; N]` one after another: a row of one line
    /// gathered alone, stored from the gather's pass. A burst of stores interleaving
    /// coordinate-major rows into a force too large for the caches costs more than the
    /// strided stores of the pass, whose misses overlap its arithmetic.
    Force(&'a mut [T]),
}

impl<T> GatherOut<'_, T> {
    pub(super) fn reborrow(&mut self) -> GatherOut<'_, T> {
        match self {
            GatherOut::Rows(acc) => GatherOut::Rows(acc),
            GatherOut::Force(f) => GatherOut::Force(f),
        }
    }
}

/// [`Plan::gather_rows`] for any transposed stencils `gather` whose sources `source` places
/// in a site ring (several potentials' rings, for a fused pass).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn gather_sum<'r, T: Real, E, const N: usize>(
    lay: &Layout,
    gather: &PlannedSum<T, E>,
    source: impl Fn(&E) -> (&'r [T], GatherSource),
    i: usize,
    rows: usize,
    sites: &SiteWindows,
    out: GatherOut<'_, T>,
    first: bool,
    width: VectorWidth,
) {
    let (pr, stride) = (lay.padded_row, lay.band_places);
    let start = lay.line_pad_base[0];
    let end = (rows - 1) * pr + lay.line_pad_base[lay.lines_per_row - 1] + lay.line_len;
    let shape = Rows {
        len: end - start,
        components: N,
        out_stride: stride,
        src_stride: stride,
        width,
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
pub(super) fn write_rows<T: Real, const N: usize>(lay: &Layout, acc: &[T], force: &mut [[T; N]]) {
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
pub(super) fn read_rows<T: Real, const N: usize>(lay: &Layout, force: &[[T; N]], acc: &mut [T]) {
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

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    /// The force of node rows `i..i + rows` from the site rows `i - 1 ..= i + rows` (where
    /// `sites` says they are; for more than one row all in one window), into `out`: the padded
    /// gather rows (see [`write_rows`]) or, for one row of one line, the force row itself. One
    /// pass per component and slot over every padded place of the rows, each source a
    /// contiguous run of ring rows (the places between lines and rows are summed too, from
    /// zeros, and not written out). `first` overwrites `out`, otherwise this adds to it.
    pub(super) fn gather_rows(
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
            self.width,
        );
    }
}

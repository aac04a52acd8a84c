use super::*;

/// The layout of rows, lines and the padded ring buffers.
pub(super) struct Layout {
    pub(super) rows: usize,
    pub(super) row_len: usize,
    pub(super) line_len: usize,
    pub(super) lines_per_row: usize,
    pub(super) padded_row: usize,
    /// Padded in-row index of the node at last coordinate 0 of each line of a row.
    pub(super) line_pad_base: Vec<usize>,
    /// How many node rows below (`lo`) and above (`hi`) its own row any site reads.
    pub(super) node_lo: usize,
    pub(super) node_hi: usize,
    /// Site rows computed together: one block kernel call may cover all of a band's rows
    /// (see [`Plan::site_band`]), so that short rows do not each pay the calls' set-up.
    pub(super) band: usize,
    /// Windows of `band` site rows in the site ring: a node row gathers from the site rows
    /// one below and one above it, so three windows where a band is one row, two otherwise.
    pub(super) windows: usize,
    /// Bytes of a scalar, for [`Layout::skewed`].
    pub(super) scalar_bytes: usize,
    /// Places from one component's (or slot's, or evaluation's) rows of a band to the next,
    /// in the site ring, the density rows and the gather rows: a band's places, skewed.
    pub(super) band_places: usize,
    /// Places of a row of a kind's rest cache, skewed ([`Layout::cache_len`]).
    pub(super) cache_len: usize,
}

/// The bytes past a multiple of [`PAGE`] at which one block of rows follows another (see
/// [`Layout::skewed`]): 39 cache lines, so that blocks one to ten apart lie at least three
/// cache lines from a page multiple of each other.
pub(super) const BLOCK_SKEW: usize = 39 * 64;

/// The span of addresses the processor compares a load with earlier stores by.
pub(super) const PAGE: usize = 4096;

/// Sites a band of rows aims at (rows of at most this many padded places are banded).
pub(super) const BAND_SITES: usize = 2048;

/// A row's in-row axes (all but the first, or the only one of a curve), each padded by one
/// node either side: the stride of each in the padded row, and the padded row's length.
pub(super) struct PaddedRow<const M: usize> {
    pub(super) in_row: Range<usize>,
    pub(super) pad_strides: [usize; M],
    pub(super) padded_row: usize,
}

impl<const M: usize> PaddedRow<M> {
    pub(super) fn of(counts: &[usize; M]) -> Self {
        let in_row: Range<usize> = if M >= 2 { 1..M } else { 0..M };
        let mut pad_strides = [0usize; M];
        let mut padded_row = 1usize;
        for a in in_row.clone().rev() {
            pad_strides[a] = padded_row;
            padded_row *= counts[a] + 2;
        }
        Self {
            in_row,
            pad_strides,
            padded_row,
        }
    }
}

impl Layout {
    /// The layout of `grid`'s rows for scalars `T`: rows of constant first coordinate (the
    /// whole grid where `M = 1`), lines along the last axis, each in-row axis padded by one
    /// node either side, bands of about [`BAND_SITES`] places. How far sites reach beyond
    /// their row is set later ([`Layout::reach`]).
    pub(super) fn new<T: Real, const M: usize>(grid: &Grid<T, M>) -> Self {
        let counts = grid.counts();
        let rows = if M >= 2 { counts[0] } else { 1 };
        let row_len = grid.len() / rows;
        let line_len = counts.last().copied().unwrap_or(1);
        let lines_per_row = row_len / line_len;
        let PaddedRow {
            in_row,
            pad_strides,
            padded_row,
        } = PaddedRow::of(&counts);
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
        layout
    }

    /// How many node rows below and above their own the sites of kinds whose stencils span
    /// rows `lo..=hi` (relative to the site's) read.
    pub(super) fn reach(&mut self, kinds: impl Iterator<Item = (isize, isize)>) {
        let (mut lo, mut hi) = (0, 0);
        for (row_lo, row_hi) in kinds {
            lo = lo.max((-row_lo).max(0) as usize);
            hi = hi.max(row_hi.max(0) as usize);
        }
        (self.node_lo, self.node_hi) = (lo, hi);
    }

    /// Rows of the window of transposed node rows for sites reaching `lo` rows below and
    /// `hi` above their own: a band and its reach, plus room for a few more bands before the
    /// window's last `lo + hi` rows are moved to its front.
    pub(super) fn node_window_rows(&self, lo: usize, hi: usize) -> usize {
        lo + hi + (2 * self.band).max(8)
    }

    /// Places of a row of a kind's rest cache: every padded place of every row, so that the
    /// sites of several rows are one contiguous run in it, as in the site ring.
    pub(super) fn cache_len(&self) -> usize {
        self.cache_len
    }

    /// Places from one component's window of transposed node rows to the next.
    pub(super) fn node_comp_stride(&self, lo: usize, hi: usize) -> usize {
        self.skewed(self.node_window_rows(lo, hi) * self.padded_row)
    }

    /// `places` rounded up to [`BLOCK_SKEW`] bytes past a multiple of 4 KiB. A block kernel
    /// streams a dozen rows of different blocks (components, slots, evaluations) at once; where
    /// blocks lie just past a whole number of pages apart (a band of one row of 1024 nodes of
    /// f64 puts them 16 bytes past two pages), a load from one block looks to the processor
    /// like a read of the address a store to another has just written (4 KiB aliasing), and
    /// waits for it. Only memory is added, no places.
    pub(super) fn skewed(&self, places: usize) -> usize {
        let bytes = places * self.scalar_bytes;
        let short = (BLOCK_SKEW + PAGE - bytes % PAGE) % PAGE;
        places + short.div_ceil(self.scalar_bytes)
    }

    /// The rest-cache place of the site based at node `node`.
    pub(super) fn cache_place(&self, node: usize) -> usize {
        let (r, in_row) = (node / self.row_len, node % self.row_len);
        let (l, c) = (in_row / self.line_len, in_row % self.line_len);
        r * self.padded_row + self.line_pad_base[l] + c
    }

    /// Where component `c` of ring slot `slot`'s site row `rho` of window `w` starts in the
    /// site ring.
    #[inline(always)]
    pub(super) fn ring_row(&self, slot: usize, c: usize, w: usize, rho: usize, n: usize) -> usize {
        ((slot * self.windows + w) * n + c) * self.band_places + rho * self.padded_row
    }

    /// Rows per chunk in the current thread pool: one chunk on one thread (no halo rows at
    /// all), otherwise about four chunks per thread, so that a busy core's share is stolen
    /// while halos stay a small part. Results do not depend on it (see the module docs).
    pub(super) fn chunk_rows(&self) -> usize {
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
pub(super) const BLOCK: usize = 64;

/// Where a chunk's walk keeps each site row: bands of `band` rows from row `first` on, band
/// `k` in window `k % windows` of the site ring.
pub(super) struct SiteWindows {
    pub(super) first: isize,
    pub(super) band: usize,
    pub(super) windows: usize,
}

impl SiteWindows {
    /// The window and the row in it of site row `r`.
    #[inline(always)]
    pub(super) fn of(&self, r: isize) -> (usize, usize) {
        let k = (r - self.first) as usize;
        ((k / self.band) % self.windows, k % self.band)
    }
}

/// Sites per block-kernel call: as long as a band, so that a call's set-up (slicing rows, the
/// vectoriser's overlap checks, the scalar remainder) is a small share; a block's slot and
/// flux rows still stay in the second-level cache.
pub(super) const BATCH: usize = 2048;

/// The window of transposed node rows a chunk's walk keeps: global node row `row` at window
/// row `row - first_row`, each row padded as the site rings are (line `l` of a row from
/// `Layout::line_pad_base[l]` on), so that a stencil tap is one fixed offset from a site's
/// place and a run of sites over several rows reads every tap as one contiguous row.
/// Component `c` of window place `k` is `data[c * comp_stride + k]`.
pub(super) struct NodeRows<'a, T> {
    pub(super) data: &'a [T],
    pub(super) first_row: isize,
    pub(super) padded_row: usize,
    pub(super) comp_stride: usize,
}

impl<T> NodeRows<'_, T> {
    /// The window place of padded in-row place `pad` of global row `row`.
    #[inline(always)]
    pub(super) fn place(&self, row: usize, pad: usize) -> usize {
        (row as isize - self.first_row) as usize * self.padded_row + pad
    }

    /// Where, in `data`, component 0 of the node that `tap` reads for the site based at window
    /// place `at` is; component `c` is `c * comp_stride` further.
    #[inline(always)]
    pub(super) fn tap_start(&self, tap: &Tap, at: usize) -> usize {
        at.wrapping_add_signed(tap.offset)
    }
}

/// Node rows at least this long, where a row is one line, are gathered one by one straight
/// into the force; shorter ones share a pass (see [`walk_chunk`]). On a sheet of stretch,
/// shear and bending, rows of 256 nodes run faster one by one, rows of 64 about 5 % slower
/// (a pass's set-up over too few nodes).
pub(super) const ROW_BY_ROW: usize = 128;

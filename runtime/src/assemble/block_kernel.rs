use super::*;

/// Where one block of a batched kind lies: its first site's place in a window of the site
/// ring (from the window's first row, also its place in the density rows), its base node's
/// place in the node window, its place in the rest cache, and its length.
pub(super) struct Block {
    pub(super) ring_at: usize,
    pub(super) node_at: usize,
    pub(super) cache_at: usize,
    pub(super) len: usize,
}

/// What one block of a batched kind writes: the ring of site-row fluxes, the slot values of
/// stencils formed before the kernel, and the kernels' density scratch (written only where
/// `write_densities`: the energy is summed).
pub(super) struct BlockBuffers<'a, T> {
    pub(super) ring: &'a mut [T],
    pub(super) values: &'a mut [T],
    pub(super) densities: &'a mut [T],
    pub(super) write_densities: bool,
}

/// What the block-kernel calls of one block write: the site ring's flux rows and, where the
/// energy is summed, each evaluation's row of site densities.
pub(super) struct KernelOut<'a, T> {
    pub(super) ring: &'a mut [T],
    pub(super) densities: &'a mut [T],
    pub(super) write_densities: bool,
}

/// The node rows of one block: component `c` of the node row a tap reads, over the block's
/// `len` sites from the site based at window place `at`; and from them, an evaluation's body
/// slots formed inside its kernel, in each [`InKernel`] form.
pub(super) struct BlockRows<'n, 'd, T> {
    pub(super) nodes: &'n NodeRows<'d, T>,
    pub(super) at: usize,
    pub(super) len: usize,
}

impl<'d, T: Real> BlockRows<'_, 'd, T> {
    #[inline(always)]
    pub(super) fn row(&self, tap: &Tap, c: usize) -> &'d [T] {
        let start = self.nodes.tap_start(tap, self.at) + c * self.nodes.comp_stride;
        &self.nodes.data[start..start + self.len]
    }

    /// Every slot one signed sum of `P` positive and `Q` negative taps.
    #[inline(always)]
    pub(super) fn signed<const P: usize, const Q: usize, const N: usize>(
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
    pub(super) fn centred<const N: usize>(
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
    pub(super) fn corners<const N: usize>(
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
pub(super) fn fill_slot<T: Real, const N: usize>(
    taps: &SignedSum<T, Tap>,
    nodes: &NodeRows<'_, T>,
    at: usize,
    len: usize,
    out: &mut [T],
    stride: usize,
    width: VectorWidth,
) {
    let rows = Rows {
        len,
        components: N,
        out_stride: stride,
        src_stride: nodes.comp_stride,
        width,
    };
    let src = |tap: &Tap| -> &[T] { &nodes.data[nodes.tap_start(tap, at)..] };
    combine_rows(taps, src, out, rows, true);
}

/// Rows of slot values as a [`SlotSource`]: read `k` is `rows[k * N .. (k + 1) * N]`.
pub(crate) struct ValueRows<'a, T> {
    pub(crate) rows: [&'a [T]; MAX_ROWS],
    pub(crate) count: usize,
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

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    /// Adds the densities of the `K` site rows from `rho` of a band of a batched kind to
    /// `energy[..K]`: every evaluation's site densities over the rows' `runs` (padded in-row
    /// place, length; the same runs for each of the rows), one sum per evaluation and run in
    /// that order, so a row's energy does not depend on how the rows were banded or how many
    /// were summed at once ([`sums_in_lanes`] keeps each row's bits).
    pub(super) fn add_rows_density<const K: usize>(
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
    pub(super) fn rows_batched(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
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
            write_densities,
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
                write_densities,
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
        // Densities not written: the energy is not summed.
        if !write_densities {
            return;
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
    pub(super) fn block_batched(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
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
            write_densities,
        } = bufs;
        let lay = &self.layout;
        let len = at.len;
        for &s in &kind.cleared {
            for c in 0..N {
                let base = lay.ring_row(kind.first_slot + s, c, w, 0, N) + at.ring_at;
                ring[base..base + len].fill(T::ZERO);
            }
        }
        let rows = KernelOut {
            ring,
            densities,
            write_densities,
        };
        let block = BlockRows {
            nodes,
            at: at.node_at,
            len,
        };
        let body = &kind.body;
        match kind.in_kernel {
            Some(InKernel::Signed(1, 1)) => {
                self.evals(p, kind, w, at, rows, |be| block.signed::<1, 1, N>(body, be))
            }
            Some(InKernel::Signed(1, 0)) => {
                self.evals(p, kind, w, at, rows, |be| block.signed::<1, 0, N>(body, be))
            }
            Some(InKernel::Signed(2, 0)) => {
                self.evals(p, kind, w, at, rows, |be| block.signed::<2, 0, N>(body, be))
            }
            Some(InKernel::Signed(2, 2)) => {
                self.evals(p, kind, w, at, rows, |be| block.signed::<2, 2, N>(body, be))
            }
            Some(InKernel::Centred) => {
                self.evals(p, kind, w, at, rows, |be| block.centred::<N>(body, be))
            }
            Some(InKernel::Corners) => {
                self.evals(p, kind, w, at, rows, |be| block.corners::<N>(body, be))
            }
            _ => {
                for (s, sp) in kind.body.iter().enumerate() {
                    let out = &mut values[s * N * BATCH..(s + 1) * N * BATCH];
                    fill_slot::<T, N>(&sp.taps, nodes, at.node_at, len, out, BATCH, self.width);
                }
                let values = &*values;
                self.evals(p, kind, w, at, rows, |be| {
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
    pub(super) fn evals<'a, S: KernelSource<'a, T, N>>(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
        kind: &Kind<T, M, N>,
        w: usize,
        at: &Block,
        out: KernelOut<'_, T>,
        mut source: impl FnMut(&BatchEval) -> S,
    ) {
        let lay = &self.layout;
        let (len, cache_len) = (at.len, lay.cache_len());
        let band_places = lay.band_places;
        let KernelOut {
            ring,
            densities,
            write_densities,
        } = out;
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
            let call = BlockCall {
                term: *term,
                index,
                reads: &reads,
                cache,
                flux: ring,
                flux_at,
                flux_scale: scale,
                densities: dens,
                sites: len,
            };
            S::call(p, call, be.fresh, write_densities).expect("a block kernel offered at set-up");
        }
    }
}

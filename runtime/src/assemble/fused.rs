use super::*;

/// All potentials of a fused pass, each with its own scratch of the chunk's worker.
pub(super) struct AllPotentials<'a, T: Real, const M: usize, const N: usize> {
    pub(super) assemblies: &'a [Assembly<T, M, N>],
    pub(super) scratch: &'a mut [Scratch<T, M, N>],
    /// [`Fused::gather`].
    pub(super) gather: Option<&'a PlannedSum<T, (usize, GatherSource)>>,
    pub(super) t: T,
    pub(super) energy: RowEnergy<'a, T>,
}

impl<T: Real, const M: usize, const N: usize> RowWork<T> for AllPotentials<'_, T, M, N> {
    fn site_band(
        &mut self,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
    ) {
        for (k, (a, scratch)) in self
            .assemblies
            .iter()
            .zip(self.scratch.iter_mut())
            .enumerate()
        {
            self.energy.potential = k;
            let energy = &mut self.energy;
            let kernels = &*a.kernels.inner;
            a.plan
                .site_band(kernels, self.t, b, e, w, own, nodes, scratch, energy);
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
        let Some(gather) = self.gather else {
            for (k, (a, s)) in self.assemblies.iter().zip(self.scratch.iter()).enumerate() {
                let plan = &a.plan;
                plan.gather_rows(i, rows, sites, &s.ring, out.reborrow(), first && k == 0);
            }
            return;
        };
        let mut rings: [&[T]; MAX_FUSED] = [&[]; MAX_FUSED];
        for (r, s) in rings.iter_mut().zip(self.scratch.iter()) {
            *r = &s.ring;
        }
        // One width for the fused gather: the first potential's (a model gives all the same).
        let (lay, width) = (
            &self.assemblies[0].plan.layout,
            self.assemblies[0].plan.width,
        );
        let source = |e: &(usize, GatherSource)| (rings[e.0], e.1);
        gather_sum::<T, _, N>(lay, gather, source, i, rows, sites, out, first, width);
    }
}

/// The most potentials one fused pass ([`Fused`]) takes.
pub(super) const MAX_FUSED: usize = 8;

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
    pub(super) gather: Option<PlannedSum<T, (usize, GatherSource)>>,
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
            let l = &a.plan.layout;
            (l.rows, l.row_len, l.padded_row, l.band)
        };
        let first = lay(&assemblies[0]);
        if assemblies.iter().any(|a| lay(a) != first) {
            return None;
        }
        let layouts = assemblies.iter().map(|a| &a.plan.layout);
        let node_lo = layouts.clone().map(|l| l.node_lo).max().unwrap_or(0);
        let node_hi = layouts.map(|l| l.node_hi).max().unwrap_or(0);
        let plans = || assemblies.iter().map(|a| &a.plan);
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
        })
    }

    /// Writes `-∇E_h(x)` of all `assemblies` (those this pass was made for) into `force` and
    /// returns their summed energy, in the order of `assemblies`, where `sum` asks for it, and
    /// with `check` whether the force is finite (see [`walk_chunk`]; `true` without it).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn force<const M: usize, const N: usize>(
        &self,
        assemblies: &[Assembly<T, M, N>],
        ws: &mut Parts<'_, T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        sum: EnergySum,
        check: bool,
    ) -> (Option<T>, bool) {
        let lay = &assemblies[0].plan.layout;
        let chunk_rows = lay.chunk_rows();
        let (potentials, workers) = (ws.potentials, ws.workers);
        let finite = force
            .par_chunks_mut(chunk_rows * lay.row_len)
            .zip(ws.row_energy.par_chunks_mut(chunk_rows * potentials))
            .enumerate()
            .map(|(c, (f, rows))| {
                let own = assemblies[0].plan.own_rows(c, chunk_rows);
                let energy = RowEnergy {
                    rows,
                    first_row: own.start,
                    potentials,
                    potential: 0,
                    sum,
                };
                workers.with(|worker| self.chunk(assemblies, worker, x, t, own, f, energy, check))
            })
            // Every chunk runs: `&` does not stop at the first non-finite one.
            .reduce(|| true, |a, b| a & b);
        if sum == EnergySum::Skipped {
            return (None, finite);
        }
        let mut e = T::ZERO;
        for (k, a) in assemblies.iter().enumerate() {
            e += ws.energy(k, a.plan.volume);
        }
        (Some(e), finite)
    }

    #[allow(clippy::too_many_arguments)]
    fn chunk<const M: usize, const N: usize>(
        &self,
        assemblies: &[Assembly<T, M, N>],
        worker: &mut Worker<T, M, N>,
        x: &[[T; N]],
        t: T,
        own: Range<usize>,
        force: &mut [[T; N]],
        energy: RowEnergy<'_, T>,
        check: bool,
    ) -> bool {
        let lay = &assemblies[0].plan.layout;
        let window = lay.node_comp_stride(self.node_lo, self.node_hi) * N;
        let Worker {
            scratch,
            nodes,
            acc,
        } = worker;
        if nodes.len() != window {
            *nodes = vec![T::ZERO; window];
        }
        if acc.len() != N * lay.band_places {
            *acc = vec![T::ZERO; N * lay.band_places];
        }
        for (s, a) in scratch.iter_mut().zip(assemblies) {
            s.ensure(a.plan.scratch_len);
        }
        let mut all = AllPotentials {
            assemblies,
            scratch,
            gather: self.gather.as_ref(),
            t,
            energy,
        };
        let buffers = ChunkBuffers { nodes, acc };
        let reach = (self.node_lo, self.node_hi);
        walk_chunk(
            lay,
            reach,
            x,
            &own,
            buffers,
            force,
            ForceWrite::Overwrite,
            check,
            &mut all,
        )
    }
}

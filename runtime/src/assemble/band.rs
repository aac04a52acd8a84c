use super::*;

/// The band a kind's rows are computed in: its first row, its window of the site ring, and
/// the chunk's own rows.
pub(super) struct Band<'a> {
    pub(super) b: isize,
    pub(super) w: usize,
    pub(super) own: &'a Range<usize>,
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    /// Site rows `b..e` (one band, at most [`Layout::band`] rows) of every kind into window `w`
    /// of the site ring, from the node rows in `nodes`, and the densities of the chunk's own
    /// rows among them into the chunk's `energy`.
    ///
    /// A batched kind whose lines all have the same runs covers the band's rows with one run
    /// of block kernel calls from its first site to its last: the places between (paddings,
    /// sites that do not exist) are computed too, from what the windows hold there; those
    /// some node's gather reads are then zeroed, and their densities are never summed. Other
    /// kinds run row by row and run by run. Either way a row's density is summed evaluation
    /// by evaluation and run by run, so it does not depend on how the rows were banded.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn site_band(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
        t: T,
        b: isize,
        e: isize,
        w: usize,
        own: &Range<usize>,
        nodes: &NodeRows<'_, T>,
        scratch: &mut Scratch<T, M, N>,
        energy: &mut RowEnergy<'_, T>,
    ) {
        let lay = &self.layout;
        let pr = lay.padded_row;
        let Scratch {
            ring,
            values,
            densities,
            band_energy,
            jets,
            rests,
            fluxes,
            ..
        } = scratch;
        let sums_energy = energy.sum == EnergySum::Summed;
        band_energy.clear();
        band_energy.resize(lay.band, T::ZERO);
        for kind in &self.kinds {
            // The site rows the gather of the chunk's own node rows reads.
            let need = (own.start as isize - kind.row_hi)..(own.end as isize - kind.row_lo);
            let here = b.max(need.start)..e.min(need.end);
            // Rows the gather reads but where the kind has no sites read zero; with the same
            // runs on every line, rows without sites are the ones outside `site_rows`.
            let sites = if kind.same_lines {
                kind.site_rows.clone()
            } else {
                0..lay.rows
            };
            for r in here.clone() {
                if r < sites.start as isize || r >= sites.end as isize {
                    self.zero_places(kind, ring, w, (r - b) as usize, 0..pr);
                }
            }
            let valid = here.start.max(sites.start as isize) as usize
                ..(here.end.max(0) as usize).min(sites.end);
            if valid.is_empty() {
                continue;
            }
            let band = Band { b, w, own };
            if !kind.batch.is_empty() && kind.same_lines {
                let bufs = BlockBuffers {
                    ring,
                    values,
                    densities,
                    write_densities: sums_energy,
                };
                self.rows_batched(p, kind, &band, valid, nodes, bufs, band_energy);
                continue;
            }
            for r in valid {
                let rho = (r as isize - b) as usize;
                let counted = sums_energy && own.contains(&r);
                let zero = |ring: &mut [T], pad: usize, from: usize, to: usize| {
                    if from < to && !kind.same_lines {
                        self.zero_places(kind, ring, w, rho, pad + from..pad + to);
                    }
                };
                let nr = kind.rest.len();
                if kind.batch.is_empty() {
                    for jet in jets.iter_mut() {
                        jet.t = t;
                    }
                }
                for l in 0..lay.lines_per_row {
                    let line = r * lay.lines_per_row + l;
                    let first = line * lay.line_len;
                    let pad = lay.line_pad_base[l];
                    let mut cursor = 0;
                    for run in &kind.runs[kind.line_runs[line]..kind.line_runs[line + 1]] {
                        let c0 = run.start - first;
                        zero(ring, pad, cursor, c0);
                        cursor = c0 + run.len;
                        if !kind.batch.is_empty() {
                            let mut b0 = 0;
                            while b0 < run.len {
                                let len = BATCH.min(run.len - b0);
                                let place = pad + c0 + b0;
                                let at = Block {
                                    ring_at: rho * pr + place,
                                    node_at: nodes.place(r, place),
                                    cache_at: r * pr + place,
                                    len,
                                };
                                let bufs = BlockBuffers {
                                    ring,
                                    values,
                                    densities,
                                    write_densities: sums_energy,
                                };
                                self.block_batched(p, kind, w, &at, nodes, bufs);
                                b0 += len;
                            }
                            continue;
                        }
                        let mut b0 = 0;
                        while b0 < run.len {
                            let len = BLOCK.min(run.len - b0);
                            let g = run.start + b0;
                            let node_at = nodes.place(r, pad + c0 + b0);
                            let (jets, rests, fluxes) =
                                (&mut jets[..len], &mut rests[..len], &mut fluxes[..len]);
                            for sp in &kind.body {
                                fill_slot::<T, N>(
                                    &sp.taps, nodes, node_at, len, values, BLOCK, self.width,
                                );
                                put_block(jets, sp.key, values, BLOCK);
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
                            // invariant in the kernel's site loop and its `match` and index
                            // loads leave it.
                            let mut dens = T::ZERO;
                            for (term, range) in &kind.evals {
                                let index = &kind.indices[range.clone()];
                                let block = SiteBlock {
                                    jets,
                                    rests,
                                    fluxes,
                                };
                                p.flux_sites(*term, index, block, &mut dens);
                            }
                            if counted {
                                band_energy[rho] += dens;
                            }
                            for (s, sp) in kind.body.iter().enumerate() {
                                let base =
                                    lay.ring_row(kind.first_slot + s, 0, w, rho, N) + pad + c0 + b0;
                                let scale = kind.flux_scale[s];
                                take_block(
                                    fluxes,
                                    sp.key,
                                    scale,
                                    &mut ring[base..],
                                    lay.band_places,
                                );
                            }
                            b0 += len;
                        }
                    }
                    zero(ring, pad, cursor, lay.line_len);
                }
                if counted && !kind.batch.is_empty() {
                    let runs = (0..lay.lines_per_row).flat_map(|l| {
                        let line = r * lay.lines_per_row + l;
                        let (first, pad) = (line * lay.line_len, lay.line_pad_base[l]);
                        kind.runs[kind.line_runs[line]..kind.line_runs[line + 1]]
                            .iter()
                            .map(move |run| (pad + run.start - first, run.len))
                    });
                    self.add_rows_density::<1>(kind, densities, rho, runs, &mut band_energy[rho..]);
                }
            }
        }
        if !sums_energy {
            return;
        }
        for (rho, r) in (b..e).enumerate() {
            if r >= 0 && own.contains(&(r as usize)) {
                energy.set(r as usize, band_energy[rho]);
            }
        }
    }

    /// Zeroes padded in-row places `places` of site row `rho` of window `w`, for every body
    /// slot and component of `kind`: places the gather reads where no site is.
    pub(super) fn zero_places(
        &self,
        kind: &Kind<T, M, N>,
        ring: &mut [T],
        w: usize,
        rho: usize,
        places: Range<usize>,
    ) {
        for s in 0..kind.body.len() {
            for c in 0..N {
                let base = self.layout.ring_row(kind.first_slot + s, c, w, rho, N);
                ring[base + places.start..base + places.end].fill(T::ZERO);
            }
        }
    }
}

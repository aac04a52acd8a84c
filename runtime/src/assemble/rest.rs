use super::*;

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    /// Stores the rest shape's slots at every site and, for batched kinds, every
    /// evaluation's rest cache ([`crate::block::BlockKernels::term_rest_block`]).
    pub(super) fn set_rest(&mut self, p: &dyn ErasedKernels<T, M, N>, rest: &[[T; N]]) {
        let cache_len = self.layout.cache_len();
        let lay = &self.layout;
        for kind in &mut self.kinds {
            let Kind {
                rest: rest_slots,
                runs,
                rest_data,
                cache_data,
                evals,
                indices,
                batch,
                sites,
                ..
            } = kind;
            let (sites, nr) = (*sites, rest_slots.len());
            rest_data.clear();
            rest_data.resize(sites * nr, [T::ZERO; N]);
            for run in runs.iter() {
                for j in 0..run.len {
                    for (s, sp) in rest_slots.iter().enumerate() {
                        rest_data[s * sites + run.rest_at + j] =
                            gather_slot(&sp.points.sum, rest, run.start + j);
                    }
                }
            }
            let rows: usize = batch.iter().map(|b| b.cache_rows).sum();
            cache_data.clear();
            cache_data.resize(rows * cache_len, T::ZERO);
            if batch.is_empty() || sites == 0 {
                continue;
            }
            // The rest slots of one batch of sites, coordinate-major.
            let mut values = vec![T::ZERO; nr.max(1) * N * BATCH];
            for run in runs.iter() {
                for b0 in (0..run.len).step_by(BATCH) {
                    let len = BATCH.min(run.len - b0);
                    for s in 0..nr {
                        for j in 0..len {
                            let v = rest_data[s * sites + run.rest_at + b0 + j];
                            for c in 0..N {
                                values[(s * N + c) * BATCH + j] = v[c];
                            }
                        }
                    }
                    let place = lay.cache_place(run.start) + b0;
                    for ((term, range), be) in evals.iter().zip(batch.iter()) {
                        let reads: Vec<&[T]> = be
                            .rest
                            .iter()
                            .flat_map(|&s| (0..N).map(move |c| (s * N + c) * BATCH))
                            .map(|at| &values[at..at + len])
                            .collect();
                        let rows = &mut cache_data
                            [be.cache_at * cache_len..(be.cache_at + be.cache_rows) * cache_len];
                        let mut cache: Vec<&mut [T]> = rows
                            .chunks_mut(cache_len)
                            .map(|row| &mut row[place..place + len])
                            .collect();
                        p.rest_block(*term, &indices[range.clone()], &reads, &mut cache, len)
                            .expect("a rest block kernel offered at set-up");
                    }
                }
            }
        }
    }
}

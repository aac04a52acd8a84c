use super::*;

/// Writes component rows `values[c * stride ..]` into slot `key` of `jets[j]`, the slot
/// chosen once for the block.
#[inline(always)]
pub(super) fn put_block<T: Real, const M: usize, const N: usize>(
    jets: &mut [Jet<T, M, N>],
    key: SlotAt,
    values: &[T],
    stride: usize,
) {
    let at = |j: usize| -> [T; N] { core::array::from_fn(|c| values[c * stride + j]) };
    match key {
        SlotAt::Value => jets.iter_mut().enumerate().for_each(|(j, t)| t.r = at(j)),
        SlotAt::D1(a) => jets
            .iter_mut()
            .enumerate()
            .for_each(|(j, t)| t.d1[a] = at(j)),
        SlotAt::D2(a, b) if a == b => jets.iter_mut().enumerate().for_each(|(j, t)| {
            t.d2[a][a] = at(j);
        }),
        SlotAt::D2(a, b) => jets.iter_mut().enumerate().for_each(|(j, t)| {
            let v = at(j);
            t.d2[a][b] = v;
            t.d2[b][a] = v;
        }),
    }
}

/// Writes each site's stored rest value into slot `key` of `rests[j]`.
#[inline(always)]
pub(super) fn put_rest_block<T: Real, const M: usize, const N: usize>(
    rests: &mut [Jet<T, M, N>],
    key: SlotAt,
    values: impl Iterator<Item = [T; N]>,
) {
    match key {
        SlotAt::Value => rests.iter_mut().zip(values).for_each(|(j, v)| j.r = v),
        SlotAt::D1(a) => rests.iter_mut().zip(values).for_each(|(j, v)| j.d1[a] = v),
        SlotAt::D2(a, b) if a == b => rests.iter_mut().zip(values).for_each(|(j, v)| {
            j.d2[a][a] = v;
        }),
        SlotAt::D2(a, b) => rests.iter_mut().zip(values).for_each(|(j, v)| {
            j.d2[a][b] = v;
            j.d2[b][a] = v;
        }),
    }
}

/// The value of a slot at the site based at node `g`, from positions in node order: the same
/// operations as [`fill_slot`] at that site, so that the rest shape's slots and the body's
/// agree bit for bit and `E_h(s) = 0` exactly.
#[inline(always)]
pub(super) fn gather_slot<T: Real, const N: usize>(
    points: &SignedSum<T, isize>,
    x: &[[T; N]],
    g: usize,
) -> [T; N] {
    combine_points(points, |&o| x[g.wrapping_add_signed(o)])
}

#[inline(always)]
pub(super) fn put<T: Real, const M: usize, const N: usize>(
    jet: &mut Jet<T, M, N>,
    key: SlotAt,
    v: [T; N],
) {
    match key {
        SlotAt::Value => jet.r = v,
        SlotAt::D1(a) => jet.d1[a] = v,
        SlotAt::D2(a, b) => {
            jet.d2[a][b] = v;
            jet.d2[b][a] = v;
        }
    }
}

/// Zeroes slot `key` of every flux, the slot chosen once for the block.
#[inline(always)]
pub(super) fn clear_block<T: Real, const M: usize, const N: usize>(
    fluxes: &mut [Flux<T, M, N>],
    key: SlotAt,
) {
    let z = [T::ZERO; N];
    match key {
        SlotAt::Value => fluxes.iter_mut().for_each(|f| f.r = z),
        SlotAt::D1(a) => fluxes.iter_mut().for_each(|f| f.d1[a] = z),
        SlotAt::D2(a, b) if a == b => fluxes.iter_mut().for_each(|f| f.d2[a][a] = z),
        SlotAt::D2(a, b) => fluxes.iter_mut().for_each(|f| {
            f.d2[a][b] = z;
            f.d2[b][a] = z;
        }),
    }
}

/// The flux of the jet entry a slot's stencil produced times `scale` (the slot's
/// [`Kind::flux_scale`]), for every site of a block, the slot chosen once, into component
/// rows `out[c * stride ..]`; `d2[a][b]` and `d2[b][a]` are the same stencil, so their fluxes
/// add.
#[inline(always)]
pub(super) fn take_block<T: Real, const M: usize, const N: usize>(
    fluxes: &[Flux<T, M, N>],
    key: SlotAt,
    scale: T,
    out: &mut [T],
    stride: usize,
) {
    for c in 0..N {
        let out = out[c * stride..].iter_mut().zip(fluxes);
        match key {
            SlotAt::Value => out.for_each(|(o, f)| *o = scale * f.r[c]),
            SlotAt::D1(a) => out.for_each(|(o, f)| *o = scale * f.d1[a][c]),
            SlotAt::D2(a, b) if a == b => out.for_each(|(o, f)| *o = scale * f.d2[a][a][c]),
            SlotAt::D2(a, b) => out.for_each(|(o, f)| *o = scale * (f.d2[a][b][c] + f.d2[b][a][c])),
        }
    }
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    pub(super) fn site_q(&self, kind: &Kind<T, M, N>, g: usize) -> [T; M] {
        let q = self.grid.q(g);
        core::array::from_fn(|a| q[a] + kind.shift[a])
    }

    /// The densities of one potential summed over the sites of rows `rows` (no fluxes).
    pub(super) fn density_rows(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
        x: &[[T; N]],
        t: T,
        rows: Range<usize>,
    ) -> T {
        let lay = &self.layout;
        let mut total = T::ZERO;
        for kind in &self.kinds {
            let mut jet = Jet::<T, M, N>::zero();
            let mut rest = Jet::<T, M, N>::zero();
            jet.t = t;
            let lines = rows.start * lay.lines_per_row..rows.end * lay.lines_per_row;
            let runs = &kind.runs[kind.line_runs[lines.start]..kind.line_runs[lines.end]];
            for run in runs {
                for j in 0..run.len {
                    let g = run.start + j;
                    for sp in &kind.body {
                        put(&mut jet, sp.key, gather_slot(&sp.points.sum, x, g));
                    }
                    for (s, sp) in kind.rest.iter().enumerate() {
                        put(
                            &mut rest,
                            sp.key,
                            kind.rest_data[s * kind.sites + run.rest_at + j],
                        );
                    }
                    if kind.uses_q {
                        jet.q = self.site_q(kind, g);
                    }
                    for (term, range) in &kind.evals {
                        total += p.potential().term_density(
                            *term,
                            &kind.indices[range.clone()],
                            &jet,
                            &rest,
                        );
                    }
                }
            }
        }
        total
    }
}

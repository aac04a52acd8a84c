use super::*;

/// The block-kernel plans of a kind's evaluations, or nothing (the kind runs site by site)
/// unless every evaluation qualifies: its term reads neither `q` nor `t`, each of its slots
/// resolves to one slot (no inner sums), its body slots are distinct, its rows (body slots
/// times `N`, and rest-cache rows) are at most [`MAX_ROWS`], and the potential offers both
/// [`BlockKernels::term_rest_block`] and [`BlockKernels::term_flux_block`] for the term.
pub(super) fn batch_evals<T: Real, const M: usize, const N: usize>(
    kernels: &dyn ErasedKernels<T, M, N>,
    body: &[SlotAt],
    rest: &[SlotAt],
    evals: &[(usize, Vec<usize>)],
) -> Vec<BatchEval> {
    let mut out = Vec::new();
    let mut cache_at = 0;
    for (term, index) in evals {
        let info = &kernels.potential().terms()[*term];
        if info.uses_q || info.uses_t {
            return Vec::new();
        }
        let outer = info.outer as usize;
        let find = |reads: &[Slot], slots: &[SlotAt]| -> Option<Vec<usize>> {
            if reads.len() * N > MAX_ROWS {
                return None;
            }
            reads
                .iter()
                .map(|&r| match resolve_slot(r, outer, index, M)[..] {
                    [one] => slots.iter().position(|&s| s == one),
                    _ => None,
                })
                .collect()
        };
        let (Some(b), Some(r)) = (find(info.reads, body), find(info.rest_reads, rest)) else {
            return Vec::new();
        };
        let cache_rows = info.cache_rows(N);
        if cache_rows > MAX_ROWS {
            return Vec::new();
        }
        let mut order: Vec<(usize, usize)> = b.iter().enumerate().map(|(k, &s)| (s, k)).collect();
        order.sort();
        if order.windows(2).any(|w| w[0].0 == w[1].0) {
            return Vec::new();
        }
        let empty: &[T] = &[];
        let reads = ValueRows {
            rows: [empty; MAX_ROWS],
            count: b.len() * N,
        };
        let rests = vec![empty; r.len() * N];
        let cache = vec![empty; cache_rows];
        let flux_at = vec![0; b.len() * N];
        let mut cache_out: Vec<&mut [T]> = (0..cache_rows).map(|_| Default::default()).collect();
        let ones = vec![T::ONE; b.len()];
        let probe = || BlockCall {
            term: *term,
            index,
            reads: &reads,
            cache: &cache,
            flux: &mut [],
            flux_at: &flux_at,
            flux_scale: &ones,
            densities: &mut [],
            sites: 0,
        };
        let offered = kernels
            .rest_block(*term, index, &rests, &mut cache_out, 0)
            .is_some()
            && kernels.values(probe(), false, true).is_some();
        if !offered {
            return Vec::new();
        }
        let linear = kernels.linear_values(probe(), &reads, true).is_some();
        let fresh = !out
            .iter()
            .any(|e: &BatchEval| e.body.iter().any(|s| b.contains(s)));
        out.push(BatchEval {
            body: b,
            rest: r,
            order,
            cache_at,
            cache_rows,
            fresh,
            orders: SlotOrders::of_reads(info.reads),
            linear,
        });
        cache_at += cache_rows;
    }
    out
}

/// The body slots of a batched kind whose flux rows must be cleared before its evaluations
/// run: those no evaluation writes fresh (first, with `FRESH`).
pub(super) fn cleared_slots(slots: usize, batch: &[BatchEval]) -> Vec<usize> {
    (0..slots)
        .filter(|s| {
            !batch
                .iter()
                .find(|e| e.body.contains(s))
                .is_some_and(|e| e.fresh)
        })
        .collect()
}

/// The stencil shapes a block kernel call forms inside its site loop (monomorphised in
/// [`Plan::block_batched`]), as `(positive, negative)` node rows per component: edges and
/// central differences `(1, 1)`, values `(1, 0)`, midpoints `(2, 0)`, and `(2, 2)` where each
/// evaluation reads one slot (second differences list their centre twice). The two slots of
/// a face, eight rows a component as signed sums, share four corner rows instead
/// ([`InKernel::Corners`]).
pub(super) const SIGNED_SHAPES: [(usize, usize); 4] = [(1, 1), (1, 0), (2, 0), (2, 2)];

/// The common signed-sum shape of a batched kind's body slots, where there is one in
/// [`SIGNED_SHAPES`] and no evaluation reads more than [`MAX_SIGNED_READS`] slots.
pub(super) fn signed_shape<T: Real>(
    body: &[SlotPlan<T>],
    batch: &[BatchEval],
) -> Option<(usize, usize)> {
    if batch.is_empty() || batch.iter().any(|b| b.body.len() > MAX_SIGNED_READS) {
        return None;
    }
    let shape = |sp: &SlotPlan<T>| match sp.taps.groups[..] {
        [g] => Some((g.pos, g.neg)),
        _ => None,
    };
    let first = shape(body.first()?)?;
    // Four rows a component only for one slot a kernel.
    let narrow = first.0 + first.1 <= 2 || batch.iter().all(|b| b.body.len() == 1);
    (narrow && SIGNED_SHAPES.contains(&first) && body.iter().all(|sp| shape(sp) == Some(first)))
        .then_some(first)
}

/// How a batched kind's body slots are formed inside its block kernels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum InKernel {
    /// Every slot one signed sum of this `(positive, negative)` shape ([`SignedSlot`]).
    Signed(usize, usize),
    /// Every slot a second difference, shape `(2, 2)` with its negative taps one node, the
    /// centre ([`CentredSlot`]).
    Centred,
    /// Two slots over the same four corners ([`CornerSlots`]): the slots of a face.
    Corners,
}

impl InKernel {
    /// The [`SlotSource::ORDERS`] of the way's slot source.
    pub(super) fn orders(self) -> SlotOrders {
        match self {
            InKernel::Signed(p, q) => signed_orders(p, q),
            InKernel::Centred => CENTRED_ORDERS,
            InKernel::Corners => CORNER_ORDERS,
        }
    }
}

/// [`in_kernel_shape`] where its slot source stands for every evaluation's reads (the
/// kernels have no code for the others); otherwise the slots are formed in rows first.
pub(super) fn in_kernel<T: Real>(body: &[SlotPlan<T>], batch: &[BatchEval]) -> Option<InKernel> {
    in_kernel_shape(body, batch).filter(|way| batch.iter().all(|b| way.orders().contains(b.orders)))
}

/// [`signed_shape`], or [`InKernel::Corners`] where the kind has two body slots, each one
/// group of two positive and two negative taps over the same four distinct corners, split
/// crosswise (each of one slot's sides holds one corner of each of the other's).
pub(super) fn in_kernel_shape<T: Real>(
    body: &[SlotPlan<T>],
    batch: &[BatchEval],
) -> Option<InKernel> {
    if let Some((p, q)) = signed_shape(body, batch) {
        let centred = body.iter().all(|sp| {
            let neg = &sp.taps.sources[p..];
            neg.iter().all(|t| t.offset == neg[0].offset)
        });
        return Some(if (p, q) == (2, 2) && centred {
            InKernel::Centred
        } else {
            InKernel::Signed(p, q)
        });
    }
    let [a, b] = body else { return None };
    let sides = |sp: &SlotPlan<T>| -> Option<([isize; 2], [isize; 2])> {
        match sp.taps.groups[..] {
            [g] if (g.pos, g.neg) == (2, 2) => {
                let o = |k: usize| sp.taps.sources[k].offset;
                Some(([o(0), o(1)], [o(2), o(3)]))
            }
            _ => None,
        }
    };
    let ((ap, an), (bp, bn)) = (sides(a)?, sides(b)?);
    let mut all = [ap[0], ap[1], an[0], an[1]];
    all.sort();
    let mut other = [bp[0], bp[1], bn[0], bn[1]];
    other.sort();
    let distinct = all.windows(2).all(|w| w[0] != w[1]);
    let crosswise = ap.iter().filter(|o| bp.contains(o)).count() == 1;
    (!batch.is_empty() && distinct && all == other && crosswise).then_some(InKernel::Corners)
}

/// The gather of a face kind whose kernels store its two slots paired
/// ([`crate::block::SumAndDifference`]): the sum `P = u + v` of read 0's and read
/// 1's fluxes in read 0's slot rows and the difference `Q = u − v` in read 1's. Each corner
/// takes `±u ± v`, so it reads `±P` where both signs agree and `±Q` where they differ: one
/// tap a corner instead of two. `None` unless every evaluation reads both slots in one order
/// and each slot's transposed stencil is one unit group (its scale folded into the fluxes)
/// over the same four corners, two with either sign.
pub(super) fn paired_gather<T: Real>(
    transposed: &[SignedSum<T, GatherSource>],
    batch: &[BatchEval],
) -> Option<SignedSum<T, GatherSource>> {
    let order = &batch.first()?.body;
    if order.len() != 2 || batch.iter().any(|b| &b.body != order) {
        return None;
    }
    let (u, v) = (&transposed[order[0]], &transposed[order[1]]);
    let unit = |t: &SignedSum<T, GatherSource>| matches!(t.groups[..], [g] if (g.pos, g.neg) == (2, 2) && g.scale == T::ONE);
    if !unit(u) || !unit(v) {
        return None;
    }
    let place = |e: &GatherSource| (e.row_delta, e.pad_offset);
    let sign = |t: &SignedSum<T, GatherSource>, e: &GatherSource| -> Option<bool> {
        let k = t.sources.iter().position(|f| place(f) == place(e))?;
        Some(k < 2)
    };
    // For each of P and Q: its positive and its negative corner.
    let (mut p, mut q) = ([None, None], [None, None]);
    for e in &u.sources {
        let (su, sv) = (sign(u, e)?, sign(v, e)?);
        let row = if su == sv { &mut p } else { &mut q };
        let side = &mut row[usize::from(!su)];
        if side.is_some() {
            return None;
        }
        *side = Some(place(e));
    }
    let ([Some(p0), Some(p1)], [Some(q0), Some(q1)]) = (p, q) else {
        return None;
    };
    let source = |slot: usize, (row_delta, pad_offset): (isize, isize)| GatherSource {
        ring_slot: transposed[slot].sources[0].ring_slot,
        row_delta,
        pad_offset,
    };
    let group = Group {
        scale: T::ONE,
        pos: 1,
        neg: 1,
    };
    Some(SignedSum {
        groups: vec![group, group],
        sources: vec![
            source(order[0], p0),
            source(order[0], p1),
            source(order[1], q0),
            source(order[1], q1),
        ],
    })
}

/// The corner taps of a [`InKernel::Corners`] kind for an evaluation reading slots `first`
/// and then `second` (if any), in [`CornerSlots`] order: `first` is `(c0 + c1) − (c2 + c3)`,
/// `second` `(c0 + c2) − (c1 + c3)`.
pub(super) fn corner_order<T: Real>(first: &SlotPlan<T>, second: Option<&SlotPlan<T>>) -> [Tap; 4] {
    let t = |k: usize| first.taps.sources[k];
    let Some(second) = second else {
        return [t(0), t(1), t(2), t(3)];
    };
    let second_pos = |tap: &Tap| {
        second.taps.sources[..2]
            .iter()
            .any(|s| s.offset == tap.offset)
    };
    let ([p0, p1], [n0, n1]) = ([t(0), t(1)], [t(2), t(3)]);
    let (c0, c1) = if second_pos(&p0) { (p0, p1) } else { (p1, p0) };
    let (c2, c3) = if second_pos(&n0) { (n0, n1) } else { (n1, n0) };
    [c0, c1, c2, c3]
}

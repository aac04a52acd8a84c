//! Stencils and transposed stencils as *signed sums*: a weighted sum `Σ_p w_p x_p` whose
//! weights are one scale times small integers is evaluated as `scale · (Σ x⁺ − Σ x⁻)`, every
//! point listed once per unit of its integer weight. The reference scheme's stencils are all of
//! this form (tensor products of `(−1, 1) / h`, `(1, 1) / 2` and `(1, −2, 1) / h²`), so a slot
//! value or a node's force costs one multiplication per slot instead of one per point, and
//! differences are formed before they are scaled, which also loses fewer bits.
//!
//! Over rows of a grid ([`combine_rows`]) each group, or pair of groups of one shape, is one
//! straight pass per component that the compiler vectorises, into contiguous rows or, by
//! [`combine_rows_stepped`], into a row of interleaved nodes; inside a block kernel's loop a
//! slot is formed by [`SignedSlot`]. [`combine_points`] evaluates the same sums at one site,
//! operation for operation, so that values computed any of these ways agree bit for bit (the
//! rest shape's slots at set-up and the body's in an evaluation: `E_h(s) = 0` exactly).
//!
//! The passes of two runs of groups (the gather's, [`two_runs_of`]) also run compiled for
//! AVX2 or AVX-512 where the CPU has them, at the width [`Rows::width`] says (the model's):
//! calling those copies is the unsafe this module allows, only at a width
//! [`VectorWidth::supported`] granted.

#![allow(unsafe_code)]

use crate::potential::{SlotOrders, SlotRows, SlotSource};
use crate::real::Real;
use crate::vector_width::VectorWidth;

/// `Σ_g scale_g · (Σ pos_g − Σ neg_g)` over groups `g`, the sources of type `E` (a stencil
/// point, a tap on a ring of rows). Groups are summed in order, and within a group the
/// positive and the negative sources each in order.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SignedSum<T, E> {
    pub(crate) groups: Vec<Group<T>>,
    /// Every group's positive sources, then its negative ones, group after group.
    pub(crate) sources: Vec<E>,
}

/// One group of a [`SignedSum`]: its scale and how many positive and negative sources it takes
/// from the sum's `sources`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Group<T> {
    pub(crate) scale: T,
    pub(crate) pos: usize,
    pub(crate) neg: usize,
}

/// The largest integer weight (in units of the group's scale) a point may have and still be
/// listed repeatedly; heavier points get a group of their own.
const MAX_MULTIPLICITY: usize = 4;

/// The most positive, and the most negative, sources of one group (the passes over rows are
/// monomorphised up to this); a stencil with more gets a group per point.
const MAX_SIDE: usize = 4;

impl<T: Real, E: Clone> SignedSum<T, E> {
    /// `Σ_p w_p p` as one group where every weight is an integer multiple (up to
    /// [`MAX_MULTIPLICITY`]) of the smallest magnitude, exactly, and each side has at most
    /// [`MAX_SIDE`] sources; otherwise one group per point. Zero weights are dropped.
    pub(crate) fn factorise(points: &[(E, T)]) -> Self {
        let points: Vec<&(E, T)> = points.iter().filter(|p| p.1 != T::ZERO).collect();
        let scale = points
            .iter()
            .map(|p| p.1.abs())
            .fold(None, |m: Option<T>, w| Some(m.map_or(w, |m| m.min(w))));
        let Some(scale) = scale else {
            return Self {
                groups: Vec::new(),
                sources: Vec::new(),
            };
        };
        let multiple = |w: T| -> Option<usize> {
            (1..=MAX_MULTIPLICITY).find(|&k| T::from_usize(k) * scale == w.abs())
        };
        let units = |positive: bool| -> usize {
            points
                .iter()
                .filter(|p| (p.1 > T::ZERO) == positive)
                .filter_map(|p| multiple(p.1))
                .sum()
        };
        let fits = units(true) <= MAX_SIDE && units(false) <= MAX_SIDE;
        if fits && points.iter().all(|p| multiple(p.1).is_some()) {
            let mut sources = Vec::new();
            let mut pos = 0;
            for positive in [true, false] {
                for (e, w) in points.iter().map(|p| (&p.0, p.1)) {
                    if (w > T::ZERO) == positive {
                        let k = multiple(w).expect("checked above");
                        sources.extend(std::iter::repeat_n(e.clone(), k));
                    }
                }
                if positive {
                    pos = sources.len();
                }
            }
            let neg = sources.len() - pos;
            Self {
                groups: vec![Group { scale, pos, neg }],
                sources,
            }
        } else {
            let groups = points
                .iter()
                .map(|p| Group {
                    scale: p.1,
                    pos: 1,
                    neg: 0,
                })
                .collect();
            let sources = points.iter().map(|p| p.0.clone()).collect();
            Self { groups, sources }
        }
    }

    /// The same sum over other sources (`f` maps each source, in order).
    pub(crate) fn map<F, G: FnMut(&E) -> F>(&self, f: G) -> SignedSum<T, F> {
        SignedSum {
            groups: self.groups.clone(),
            sources: self.sources.iter().map(f).collect(),
        }
    }

    /// Every group's scale times `k` (the transposed stencils' factor `−V`).
    pub(crate) fn scaled(mut self, k: T) -> Self {
        for g in &mut self.groups {
            g.scale = k * g.scale;
        }
        self
    }

    /// Appends another sum's groups after this one's.
    pub(crate) fn extend(&mut self, other: Self) {
        self.groups.extend(other.groups);
        self.sources.extend(other.sources);
    }
}

/// Writes `$value` to place `$i` of an output row ([`out_row`]) for `$i` in `0..$n`, the
/// places `STEP` apart, with `$old` `None` where `$overwrite` and `Some` of the value there
/// otherwise. The same operations for any `STEP`; with `STEP = 1` a straight loop over a
/// contiguous row, which vectorises. A macro, not a function taking a closure: a pass's
/// closure is large, and not always inlined, and it runs once a place.
macro_rules! write_row {
    ($step:ident, $out:expr, $n:expr, $overwrite:expr, |$i:ident, $old:ident| $value:expr) => {{
        let (out, n): (OutRow<'_, _>, usize) = ($out, $n);
        if $step == 1 {
            let out = &mut out.data[..n];
            if $overwrite {
                for $i in 0..n {
                    let $old: Option<T> = None;
                    out[$i] = $value;
                }
            } else {
                for $i in 0..n {
                    let $old = Some(out[$i]);
                    out[$i] = $value;
                }
            }
        } else {
            // Chunks of a constant length and an offset checked once: the loop vectorises
            // its loads and arithmetic, and stores each lane in place.
            let c = out.at;
            assert!(c < $step);
            let places = out.data[..n * $step].chunks_exact_mut($step).enumerate();
            if $overwrite {
                for ($i, o) in places {
                    let $old: Option<T> = None;
                    o[c] = $value;
                }
            } else {
                for ($i, o) in places {
                    let $old = Some(o[c]);
                    o[c] = $value;
                }
            }
        }
    }};
}

/// `out (=|+=) Σ_g scale_g · (Σ pos_g − Σ neg_g)` elementwise over `components` rows of
/// `len`: row `c` of the output at `out[c * out_stride ..]`, of each source at
/// `row(source)[c * src_stride ..]`. Each group is one straight pass per component,
/// monomorphised for up to four positive and four negative rows; unit groups of one shape
/// share a pass (a run, of two, or of four edge-like groups), and two runs share one where
/// their rows fit [`MAX_PASS_ROWS`]; the sources are found once for all components. `overwrite` writes the
/// first group's value; otherwise every group is added to `out` in turn.
#[inline]
pub(crate) fn combine_rows<'a, T: Real, E>(
    sum: &SignedSum<T, E>,
    row: impl FnMut(&E) -> &'a [T],
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    combine_rows_stepped::<T, E, 1>(sum, row, out, rows, overwrite);
}

/// [`combine_rows`] into output rows whose places are `STEP` apart: place `i` of row `c` at
/// `out[c * out_stride + i * STEP]`. With `STEP = N` and `out_stride = 1` that is a row of
/// nodes of `[T; N]`, so a gather can store the force from its pass, as a hand-written
/// kernel does, instead of writing coordinate-major rows and interleaving them after; the
/// sums are the same, operation for operation.
#[inline]
pub(crate) fn combine_rows_stepped<'a, T: Real, E, const STEP: usize>(
    sum: &SignedSum<T, E>,
    mut row: impl FnMut(&E) -> &'a [T],
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    zero_if_empty::<T, E, STEP>(sum, out, rows, overwrite);
    let (mut g, mut at) = (0, 0);
    while g < sum.groups.len() {
        let (pass, next) = {
            let mut offset = |a: &E, b: &E| place_offset(row(a), row(b));
            next_pass(sum, g, at, &mut offset)
        };
        run_pass::<T, E, STEP>(sum, pass, &mut row, out, rows, overwrite);
        (g, at) = next;
    }
}

/// [`combine_rows_stepped`] of a sum whose passes were decided at set-up: the same passes,
/// the same operations, without choosing them again for every row.
#[inline]
pub(crate) fn combine_rows_planned<'a, T: Real, E, const STEP: usize>(
    planned: &PlannedSum<T, E>,
    mut row: impl FnMut(&E) -> &'a [T],
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    let sum = &planned.sum;
    zero_if_empty::<T, E, STEP>(sum, out, rows, overwrite);
    for &pass in &planned.passes {
        run_pass::<T, E, STEP>(sum, pass, &mut row, out, rows, overwrite);
    }
}

/// An empty sum that overwrites writes zeros.
#[inline(always)]
fn zero_if_empty<T: Real, E, const STEP: usize>(
    sum: &SignedSum<T, E>,
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    if sum.groups.is_empty() && overwrite {
        for c in 0..rows.components {
            let out = out_row::<T, STEP>(out, rows, c);
            write_row!(STEP, out, rows.len, true, |_i, _old| T::ZERO);
        }
    }
}

/// A sum with its passes over rows decided once, for a sum evaluated over rows again and
/// again (a gather, once a node row): [`combine_rows_planned`].
#[derive(Clone, Debug)]
pub(crate) struct PlannedSum<T, E> {
    pub(crate) sum: SignedSum<T, E>,
    passes: Vec<Pass>,
}

impl<T: Real, E> PlannedSum<T, E> {
    /// The passes [`combine_rows_stepped`] would choose. `offset(a, b)`: how many places
    /// source `b`'s row starts after source `a`'s where both are cut from one buffer (`Some(0)`
    /// where they are the same row), `None` otherwise.
    pub(crate) fn new(
        sum: SignedSum<T, E>,
        mut offset: impl FnMut(&E, &E) -> Option<isize>,
    ) -> Self {
        let mut passes = Vec::new();
        let (mut g, mut at) = (0, 0);
        while g < sum.groups.len() {
            let (pass, next) = next_pass(&sum, g, at, &mut offset);
            passes.push(pass);
            (g, at) = next;
        }
        Self { sum, passes }
    }

    /// The shapes of the passes that share runs, and `None` for a group alone, in order.
    #[cfg(test)]
    pub(crate) fn run_shapes(&self) -> Vec<Option<(RunShape, Option<RunShape>)>> {
        self.passes
            .iter()
            .map(|p| match *p {
                Pass::Runs { first, second, .. } => Some((first, second.map(|s| s.0))),
                Pass::Group { .. } => None,
            })
            .collect()
    }
}

/// One pass of [`combine_rows`] over the output: a run of unit groups of one shape (with a
/// second run sharing the pass), or one group alone. `g` and `at` are its first group and
/// source; a second run's first source is `second_at`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Pass {
    Runs {
        g: usize,
        at: usize,
        first: RunShape,
        second: Option<(RunShape, usize)>,
    },
    Group {
        g: usize,
        at: usize,
    },
}

/// A run of unit groups: positive and negative rows per group, how many groups, whether
/// every group's negative rows are one row twice (a second difference's centre, loaded
/// once), and which groups (bit `g` for group `g`) read consecutive places of one row: an
/// edge-like `(1, 1)` group whose negative row starts one place after its positive one, or a
/// second difference whose positive rows start one place before and one after its centre.
/// Such a group is read through one pointer at fixed offsets, as the neighbours along a
/// row's last axis are: fewer registers for the same loads, the same sums.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct RunShape {
    /// Positive and negative rows of each group.
    pub(crate) pos: usize,
    pub(crate) neg: usize,
    /// How many groups.
    pub(crate) groups: usize,
    /// Whether every group's negative rows are one row twice.
    pub(crate) doubled: bool,
    /// Bit `g`: group `g` reads consecutive places of one row.
    pub(crate) in_row: u8,
}

impl RunShape {
    /// A shape as the lists of [`with_run_shapes`] write it: `(pos, neg, groups, doubled,
    /// in_row)`.
    pub(crate) const fn of(
        (pos, neg, groups, doubled, in_row): (usize, usize, usize, bool, u8),
    ) -> Self {
        Self {
            pos,
            neg,
            groups,
            doubled,
            in_row,
        }
    }
}

/// Calls `$m!` with the run shapes that have a monomorphised pass: the pairs of runs that
/// share one, then the runs alone. The one list both the planner ([`RUN_PAIRS`],
/// [`RUN_SHAPES`]) and the passes ([`runs_pass`]) are made from. A pair is listed only where
/// it reads at most [`MAX_PASS_ROWS`] rows (a doubled side is one row, and so is a group of
/// consecutive places); each is compiled for every scalar and caller. Two runs of one shape
/// follow each other only after a run of [`MAX_RUN`] groups (a shorter run would have taken
/// the next group), so no pair of one shape is listed. The shapes with consecutive places
/// are those of a two-dimensional sheet's built-ins, one potential or several fused: stretch
/// (`0b10`, its last axis's edges), stretch and shear (`0b0010`), bending (`0b10`). Every
/// shape with such groups is also listed without them, which any run of its shape can take.
macro_rules! with_run_shapes {
    ($m:ident) => {
        $m! {
            pairs:
            ((1, 1, 2, false, 0), (2, 2, 2, false, 0)),
            ((1, 1, 2, false, 0), (2, 2, 2, true, 0)),
            ((2, 2, 2, false, 0), (1, 1, 2, false, 0)),
            ((2, 2, 2, true, 0), (1, 1, 2, false, 0)),
            ((1, 1, 4, false, 0), (2, 2, 2, true, 0)),
            ((1, 1, 2, false, 0b10), (2, 2, 2, true, 0b10)),
            ((2, 2, 2, true, 0b10), (1, 1, 2, false, 0b10)),
            ((1, 1, 4, false, 0b0010), (2, 2, 2, true, 0b10));
            alone:
            (1, 1, 2, false, 0),
            (1, 1, 4, false, 0),
            (2, 2, 2, false, 0),
            (2, 2, 2, true, 0),
            (2, 0, 2, false, 0),
            (1, 1, 2, false, 0b10),
            (2, 2, 2, true, 0b10)
        }
    };
}

/// The rows one pass of a run reads, per component: a doubled centre is one row, and so is
/// a group of consecutive places.
const fn run_reads(shape: RunShape) -> usize {
    let RunShape {
        pos,
        neg,
        groups,
        doubled,
        in_row,
    } = shape;
    let mut reads = 0;
    let mut g = 0;
    while g < groups {
        reads += if in_row & (1 << g) != 0 {
            1
        } else if doubled {
            pos + 1
        } else {
            pos + neg
        };
        g += 1;
    }
    reads
}

/// How many places `b` starts after `a` where one holds the other from some place on (as
/// rows cut from one buffer to its end do), `None` otherwise: then every place the later row
/// reaches, the earlier one reaches too, so a pass may read both through the earlier.
fn place_offset<T>(a: &[T], b: &[T]) -> Option<isize> {
    let size = std::mem::size_of::<T>().max(1) as isize;
    let (pa, pb) = (a.as_ptr() as isize, b.as_ptr() as isize);
    let d = pb.wrapping_sub(pa);
    if d % size != 0 {
        return None;
    }
    let places = d / size;
    let holds = if places >= 0 {
        a.len() >= places as usize + b.len()
    } else {
        b.len() >= places.unsigned_abs() + a.len()
    };
    holds.then_some(places)
}

macro_rules! shape_lists {
    (
        pairs: $(($a:tt, $b:tt)),*;
        alone: $($one:tt),*
    ) => {
        /// The pairs of runs that share a monomorphised pass ([`with_run_shapes`]).
        const RUN_PAIRS: &[(RunShape, RunShape)] = &[$((RunShape::of($a), RunShape::of($b))),*];
        /// The runs that have a monomorphised pass alone ([`with_run_shapes`]).
        const RUN_SHAPES: &[RunShape] = &[$(RunShape::of($one)),*];
    };
}

with_run_shapes!(shape_lists);

/// The pass that starts at group `g` (source `at`) and where the next one starts: two runs
/// in one pass where both have a shape of [`RUN_PAIRS`], one run where it has a shape of
/// [`RUN_SHAPES`], otherwise the group alone; a run's groups of consecutive places read as
/// such where a pass for that is listed, as separate rows otherwise. `offset` as for
/// [`PlannedSum::new`].
fn next_pass<T: Real, E>(
    sum: &SignedSum<T, E>,
    g: usize,
    at: usize,
    offset: &mut impl FnMut(&E, &E) -> Option<isize>,
) -> (Pass, (usize, usize)) {
    let groups = &sum.groups;
    let width = |g: usize| groups[g].pos + groups[g].neg;
    let mut shape = |g: usize, at: usize, run: usize| -> Option<RunShape> {
        let gs = &groups[g..g + run];
        if run < 2 || !unit(gs) {
            return None;
        }
        let (mut at, mut doubled, mut edges, mut bends) = (at, true, 0u8, 0u8);
        for (k, h) in gs.iter().enumerate() {
            let (pos, neg) = sum.sources[at..at + h.pos + h.neg].split_at(h.pos);
            at += h.pos + h.neg;
            let centred = h.neg == 2 && offset(&neg[0], &neg[1]) == Some(0);
            doubled &= centred;
            if (h.pos, h.neg) == (1, 1) && offset(&pos[0], &neg[0]) == Some(1) {
                edges |= 1 << k;
            }
            if h.pos == 2 && centred {
                let around = (offset(&neg[0], &pos[0]), offset(&neg[0], &pos[1]));
                if matches!(around, (Some(-1), Some(1)) | (Some(1), Some(-1))) {
                    bends |= 1 << k;
                }
            }
        }
        let in_row = if doubled { bends } else { edges };
        Some(RunShape {
            pos: gs[0].pos,
            neg: gs[0].neg,
            groups: run,
            doubled,
            in_row,
        })
    };
    // A shape as it is, then with its consecutive places read as separate rows.
    let forms = |s: RunShape| [s, RunShape { in_row: 0, ..s }];
    let run = run_len(&groups[g..]);
    if let Some(first) = shape(g, at, run) {
        let (next_g, next_at) = (g + run, at + run * width(g));
        let next_run = run_len(&groups[next_g..]);
        if let Some(second) = shape(next_g, next_at, next_run) {
            let pair = forms(first)
                .into_iter()
                .flat_map(|a| forms(second).map(|b| (a, b)))
                .find(|p| RUN_PAIRS.contains(p));
            if let Some((first, second)) = pair {
                let end = (next_g + next_run, next_at + next_run * width(next_g));
                let second = Some((second, next_at));
                return (
                    Pass::Runs {
                        g,
                        at,
                        first,
                        second,
                    },
                    end,
                );
            }
        }
        if let Some(first) = forms(first).into_iter().find(|s| RUN_SHAPES.contains(s)) {
            let second = None;
            return (
                Pass::Runs {
                    g,
                    at,
                    first,
                    second,
                },
                (next_g, next_at),
            );
        }
    }
    (Pass::Group { g, at }, (g + 1, at + width(g)))
}

/// Runs one pass of `sum` (the first group's overwriting where `overwrite`).
#[inline(always)]
fn run_pass<'a, T: Real, E, const STEP: usize>(
    sum: &SignedSum<T, E>,
    pass: Pass,
    row: &mut impl FnMut(&E) -> &'a [T],
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    let all = &sum.sources;
    match pass {
        Pass::Runs {
            g,
            at,
            first,
            second,
        } => {
            let first_sources = (first, Sources { all, at });
            let second_sources = second.map(|(shape, at)| (shape, Sources { all, at }));
            let ran = runs_pass::<T, E, STEP>(
                first_sources,
                second_sources,
                row,
                out,
                rows,
                overwrite && g == 0,
            );
            // The planner chooses only shapes of [`with_run_shapes`], which all have a pass
            // (a unit test checks); group by group otherwise, which gives the same sums.
            if !ran {
                let groups = first.groups + second.map_or(0, |s| s.0.groups);
                let mut at = at;
                for h in g..g + groups {
                    let sources = Sources { all, at };
                    group_pass::<T, E, STEP>(
                        &sum.groups[h],
                        sources,
                        row,
                        out,
                        rows,
                        overwrite && h == 0,
                    );
                    at += sum.groups[h].pos + sum.groups[h].neg;
                }
            }
        }
        Pass::Group { g, at } => {
            let sources = Sources { all, at };
            group_pass::<T, E, STEP>(&sum.groups[g], sources, row, out, rows, overwrite && g == 0);
        }
    }
}

/// The most rows one pass of [`combine_rows`] reads, per component. x86-64 has sixteen
/// general registers and a pass needs three more for its output, index and length, so the
/// widest passes spill a row pointer or two; one pass over the force rows fewer (fourteen rows:
/// four edge-like groups and two second differences, all of a sheet's stretch, shear and
/// bending) still measured faster than the spills cost.
const MAX_PASS_ROWS: usize = 14;

/// The most groups of one shape a run of [`combine_rows`] takes (four only for the `(1, 1)`
/// groups of edges and paired faces; runs of other shapes have passes for two).
const MAX_RUN: usize = 4;

/// How many of the first groups of `groups` (at most [`MAX_RUN`]) have the first one's shape:
/// a run, which shares one pass over the output; zero where there are none.
fn run_len<T>(groups: &[Group<T>]) -> usize {
    groups.first().map_or(0, |first| {
        groups
            .iter()
            .take(MAX_RUN)
            .take_while(|h| (h.pos, h.neg) == (first.pos, first.neg))
            .count()
    })
}

/// The shape of a [`combine_rows`] call: `components` rows of `len`, each `out_stride` apart in
/// the output and `src_stride` apart in every source.
#[derive(Clone, Copy)]
pub(crate) struct Rows {
    pub(crate) len: usize,
    pub(crate) components: usize,
    pub(crate) out_stride: usize,
    pub(crate) src_stride: usize,
    /// The vector width the passes of two runs run at (one the CPU runs).
    pub(crate) width: VectorWidth,
}

impl Rows {
    /// One row of `len`.
    #[cfg(test)]
    pub(crate) fn one(len: usize) -> Self {
        Self {
            len,
            components: 1,
            out_stride: 0,
            src_stride: 0,
            width: VectorWidth::Widest.supported(),
        }
    }

    /// How much of a source the call reads from its start.
    fn span(self) -> usize {
        (self.components - 1) * self.src_stride + self.len
    }

    /// Component `c`'s rows of the sources.
    #[inline(always)]
    fn of<'a, T, const K: usize>(self, rows: &[&'a [T]; K], c: usize) -> [&'a [T]; K] {
        let mut out: [&[T]; K] = [&[]; K];
        for k in 0..K {
            out[k] = &rows[k][c * self.src_stride..][..self.len];
        }
        out
    }
}

/// One output row of a pass: with `STEP = 1` its places, contiguous (`at` 0); otherwise
/// `STEP` values a place, the row's value at `at` of each.
struct OutRow<'a, T> {
    data: &'a mut [T],
    at: usize,
}

/// Component `c`'s output row of a pass whose places are `STEP` apart.
#[inline(always)]
fn out_row<T, const STEP: usize>(out: &mut [T], rows: Rows, c: usize) -> OutRow<'_, T> {
    if STEP == 1 {
        OutRow {
            data: &mut out[c * rows.out_stride..][..rows.len],
            at: 0,
        }
    } else {
        assert!(rows.out_stride == 1 && c < STEP, "interleaved rows");
        OutRow {
            data: &mut out[..rows.len * STEP],
            at: c,
        }
    }
}

/// The sources of a sum from place `at` on.
struct Sources<'s, E> {
    all: &'s [E],
    at: usize,
}

// By hand: a derive would ask `E: Copy`.
impl<E> Clone for Sources<'_, E> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<E> Copy for Sources<'_, E> {}

impl<E> Sources<'_, E> {
    /// The rows of the `K` sources from `from` on (relative to `at`), each cut to `n`. A
    /// loop, not `array::from_fn`, whose closure is not always inlined.
    #[inline(always)]
    fn rows<'a, T, const K: usize>(
        self,
        from: usize,
        row: &mut impl FnMut(&E) -> &'a [T],
        n: usize,
    ) -> [&'a [T]; K] {
        let mut out: [&[T]; K] = [&[]; K];
        for k in 0..K {
            out[k] = &row(&self.all[self.at + from + k])[..n];
        }
        out
    }
}

/// One run (`second` `None`) or two consecutive runs of unit groups in one pass over `out`,
/// adding their values in order as single passes would (so the result is the same); `false`
/// where the shapes have no monomorphised pass ([`with_run_shapes`]).
#[inline(always)]
fn runs_pass<'a, T: Real, E, const STEP: usize>(
    first: (RunShape, Sources<'_, E>),
    second: Option<(RunShape, Sources<'_, E>)>,
    row: &mut impl FnMut(&E) -> &'a [T],
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) -> bool {
    let n = rows.span();
    let key = (first.0, second.as_ref().map(|s| s.0));
    macro_rules! arms {
        (
            pairs: $((
                ($p1:literal, $q1:literal, $g1:literal, $d1:literal, $r1:literal),
                ($p2:literal, $q2:literal, $g2:literal, $d2:literal, $r2:literal)
            )),*;
            alone: $(($p:literal, $q:literal, $g:literal, $d:literal, $r:literal)),*
        ) => {
            match key {
                $((
                    RunShape { pos: $p1, neg: $q1, groups: $g1, doubled: $d1, in_row: $r1 },
                    Some(RunShape { pos: $p2, neg: $q2, groups: $g2, doubled: $d2, in_row: $r2 }),
                ) => {
                    const READS: usize = run_reads(RunShape::of(($p1, $q1, $g1, $d1, $r1)))
                        + run_reads(RunShape::of(($p2, $q2, $g2, $d2, $r2)));
                    const { assert!(READS <= MAX_PASS_ROWS) };
                    let Some((_, second)) = second else { return false };
                    let run1 = run_rows::<T, E, $p1, $q1, $g1, $r1>(first.1, row, n);
                    let run2 = run_rows::<T, E, $p2, $q2, $g2, $r2>(second, row, n);
                    two_runs_of::<T, $p1, $q1, $g1, $d1, $r1, $p2, $q2, $g2, $d2, $r2, STEP>(
                        run1, run2, out, rows, overwrite,
                    );
                    true
                })*
                $((RunShape { pos: $p, neg: $q, groups: $g, doubled: $d, in_row: $r }, None) => {
                    let run = run_rows::<T, E, $p, $q, $g, $r>(first.1, row, n);
                    two_runs_of::<T, $p, $q, $g, $d, $r, 0, 0, 0, false, 0, STEP>(
                        run, no_run(), out, rows, overwrite,
                    );
                    true
                })*
                _ => false,
            }
        };
    }
    with_run_shapes!(arms)
}

/// Whether every group of a run has scale 1: the shared passes add the differences
/// unscaled, so that a discretisation which folds its stencils' scales into the fluxes
/// ([`crate::block::BlockCall::flux_scale`]) pays no
/// multiplication here. Other groups take one pass each, with their scale; since `1 · x` is
/// `x`, both give the same bits for a unit group.
#[inline(always)]
fn unit<T: Real>(groups: &[Group<T>]) -> bool {
    groups.iter().all(|g| g.scale == T::ONE)
}

/// The rows of a run of `G` unit groups of one shape, each row cut to `n`; a group of
/// consecutive places (bit `g` of `R`, see [`RunShape`]) has its first place's row as its
/// first positive row, cut to `n` and the places after it ([`in_row_extra`]).
#[inline(always)]
fn run_rows<'a, T: Real, E, const P: usize, const Q: usize, const G: usize, const R: u8>(
    sources: Sources<'_, E>,
    row: &mut impl FnMut(&E) -> &'a [T],
    n: usize,
) -> RunRows<'a, T, P, Q, G> {
    let mut pos: [[&[T]; P]; G] = [[&[]; P]; G];
    let mut neg: [[&[T]; Q]; G] = [[&[]; Q]; G];
    for g in 0..G {
        let at = g * (P + Q);
        pos[g] = sources.rows(at, row, n);
        neg[g] = sources.rows(at + P, row, n);
        if R & (1 << g) != 0 {
            // A second difference's first place is the earlier of its positive rows.
            let first = if P == 2 && pos[g][1].as_ptr() < pos[g][0].as_ptr() {
                at + 1
            } else {
                at
            };
            let whole = row(&sources.all[sources.at + first]);
            pos[g][0] = &whole[..n + in_row_extra::<P>()];
        }
    }
    (pos, neg)
}

/// The places a group of consecutive places reads after its first row's `n`: one for an
/// edge-like group, two for a second difference.
const fn in_row_extra<const P: usize>() -> usize {
    if P == 2 {
        2
    } else {
        1
    }
}

/// Component `c`'s rows of a run (a group of consecutive places, bit `g` of `R`, with its
/// first row's places after the component's).
#[inline(always)]
fn component_rows<'a, T: Copy, const P: usize, const Q: usize, const G: usize, const R: u8>(
    run: &RunRows<'a, T, P, Q, G>,
    rows: Rows,
    c: usize,
) -> RunRows<'a, T, P, Q, G> {
    let mut pos: [[&[T]; P]; G] = [[&[]; P]; G];
    let mut neg: [[&[T]; Q]; G] = [[&[]; Q]; G];
    for g in 0..G {
        pos[g] = rows.of(&run.0[g], c);
        neg[g] = rows.of(&run.1[g], c);
        if R & (1 << g) != 0 {
            // Every row cut from the first one, so that the compiler reads them through one
            // pointer at fixed offsets.
            let first = &run.0[g][0][c * rows.src_stride..][..rows.len + in_row_extra::<P>()];
            let n = rows.len;
            pos[g][0] = &first[..n];
            if P == 2 {
                pos[g][1] = &first[2..n + 2];
            }
            for q in 0..Q {
                neg[g][q] = &first[1..n + 1];
            }
        }
    }
    (pos, neg)
}

/// A run of no groups, the second run of a pass that has one.
#[inline(always)]
fn no_run<'a, T>() -> RunRows<'a, T, 0, 0, 0> {
    ([], [])
}

/// The rows of one run of unit groups of [`two_runs_of`]: positive and negative rows per
/// group.
type RunRows<'a, T, const P: usize, const Q: usize, const G: usize> =
    ([[&'a [T]; P]; G], [[&'a [T]; Q]; G]);

/// `out (=|+=) v_0, += v_1, …` over two runs in one pass, the first's values, then the
/// second's, each of `G` groups of `P` positive and `Q` negative rows (a second run of no
/// groups, [`no_run`], for one run alone). `D`: every group's negative rows are one row (a
/// second difference's centre), loaded once and added to itself, which is what adding the
/// same row twice gives. `R`: the groups of consecutive places ([`RunShape`]), whose rows
/// are all cut from the first ([`component_rows`]); addition commutes exactly, so a second
/// difference's positive rows may come in either order. For every component of `rows`.
///
/// Out of line, one function for each shape of pass: inlined, the dozens of passes of a
/// [`combine_rows`] made it one function too large for the optimiser to compile in reasonable
/// time, for every scalar and caller, while a call a pass costs nothing next to the pass.
#[inline(never)]
fn two_runs_of<
    T: Real,
    const P1: usize,
    const Q1: usize,
    const G1: usize,
    const D1: bool,
    const R1: u8,
    const P2: usize,
    const Q2: usize,
    const G2: usize,
    const D2: bool,
    const R2: u8,
    const STEP: usize,
>(
    first: RunRows<'_, T, P1, Q1, G1>,
    second: RunRows<'_, T, P2, Q2, G2>,
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    // The same operations at every width (no fused multiply-adds, no reordered sums), so
    // the result is bitwise the same whichever runs.
    match rows.width {
        // SAFETY: `rows.width` is one the CPU runs (`VectorWidth::supported`).
        #[cfg(target_arch = "x86_64")]
        VectorWidth::Avx512 => unsafe {
            wide::two_runs_avx512::<T, P1, Q1, G1, D1, R1, P2, Q2, G2, D2, R2, STEP>(
                first, second, out, rows, overwrite,
            )
        },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        VectorWidth::Avx2 => unsafe {
            wide::two_runs_avx2::<T, P1, Q1, G1, D1, R1, P2, Q2, G2, D2, R2, STEP>(
                first, second, out, rows, overwrite,
            )
        },
        _ => two_runs_body::<T, P1, Q1, G1, D1, R1, P2, Q2, G2, D2, R2, STEP>(
            first, second, out, rows, overwrite,
        ),
    }
}

/// [`two_runs_of`]'s pass, inlined into each width's copy.
#[inline(always)]
fn two_runs_body<
    T: Real,
    const P1: usize,
    const Q1: usize,
    const G1: usize,
    const D1: bool,
    const R1: u8,
    const P2: usize,
    const Q2: usize,
    const G2: usize,
    const D2: bool,
    const R2: u8,
    const STEP: usize,
>(
    first: RunRows<'_, T, P1, Q1, G1>,
    second: RunRows<'_, T, P2, Q2, G2>,
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    for c in 0..rows.components {
        let (first, second) = (
            component_rows::<T, P1, Q1, G1, R1>(&first, rows, c),
            component_rows::<T, P2, Q2, G2, R2>(&second, rows, c),
        );
        // Every row is cut to `n` ([`Rows::of`], [`component_rows`]), so the loop indexes
        // without checks.
        let (out, n) = (out_row::<T, STEP>(out, rows, c), rows.len);
        let ((p1, n1), (p2, n2)) = (first, second);
        let v1 = |g: usize, i: usize| {
            if D1 {
                doubled_difference_at(&p1[g], n1[g][0], i)
            } else {
                difference_at(&p1[g], &n1[g], i)
            }
        };
        let v2 = |g: usize, i: usize| {
            if D2 {
                doubled_difference_at(&p2[g], n2[g][0], i)
            } else {
                difference_at(&p2[g], &n2[g], i)
            }
        };
        // Overwriting starts from the first group's value, adding from the old one.
        write_row!(STEP, out, n, overwrite, |i, old| {
            let mut a = match old {
                Some(old) => old + v1(0, i),
                None => v1(0, i),
            };
            for g in 1..G1 {
                a += v1(g, i);
            }
            for g in 0..G2 {
                a += v2(g, i);
            }
            a
        });
    }
}

/// [`signed_at`] with two negative rows that are both `centre`.
#[inline(always)]
fn doubled_at<T: Real, const P: usize>(scale: T, pos: &[&[T]; P], centre: &[T], i: usize) -> T {
    scale * doubled_difference_at(pos, centre, i)
}

/// [`doubled_at`] of a unit group: `Σ pos − (c + c)`.
#[inline(always)]
fn doubled_difference_at<T: Real, const P: usize>(pos: &[&[T]; P], centre: &[T], i: usize) -> T {
    let mut p = pos[0][i];
    for r in &pos[1..] {
        p += r[i];
    }
    let c = centre[i];
    p - (c + c)
}

/// Dispatches one group to its monomorphised pass.
#[inline(always)]
fn group_pass<'a, T: Real, E, const STEP: usize>(
    group: &Group<T>,
    sources: Sources<'_, E>,
    row: &mut impl FnMut(&E) -> &'a [T],
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    let n = rows.span();
    macro_rules! arms {
        ($(($p:literal, $q:literal)),*) => {
            match (group.pos, group.neg) {
                $(($p, $q) => {
                    let pos: [&[T]; $p] = sources.rows(0, row, n);
                    let neg: [&[T]; $q] = sources.rows($p, row, n);
                    signed_pass::<T, $p, $q, STEP>(
                        group.scale, pos, neg, out, rows, overwrite,
                    );
                })*
                // No sources ([`SignedSum::factorise`] makes no larger groups): the value 0.
                _ => {
                    if overwrite {
                        for c in 0..rows.components {
                            let out = out_row::<T, STEP>(out, rows, c);
                            write_row!(STEP, out, rows.len, true, |_i, _old| T::ZERO);
                        }
                    }
                }
            }
        };
    }
    arms!(
        (1, 0),
        (2, 0),
        (3, 0),
        (4, 0),
        (0, 1),
        (1, 1),
        (2, 1),
        (3, 1),
        (4, 1),
        (0, 2),
        (1, 2),
        (2, 2),
        (3, 2),
        (4, 2),
        (0, 3),
        (1, 3),
        (2, 3),
        (3, 3),
        (4, 3),
        (0, 4),
        (1, 4),
        (2, 4),
        (3, 4),
        (4, 4)
    );
}

/// `out (=|+=) scale · (Σ pos − Σ neg)` over `P` and `Q` rows of `rows.len`, for every
/// component of `rows`, as [`combine_points`] forms it; out of line for the reason
/// [`two_runs_of`] is, and run at `rows.width` as it is.
#[inline(never)]
fn signed_pass<T: Real, const P: usize, const Q: usize, const STEP: usize>(
    scale: T,
    pos: [&[T]; P],
    neg: [&[T]; Q],
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    match rows.width {
        // SAFETY: `rows.width` is one the CPU runs (`VectorWidth::supported`).
        #[cfg(target_arch = "x86_64")]
        VectorWidth::Avx512 => unsafe {
            wide::signed_avx512::<T, P, Q, STEP>(scale, pos, neg, out, rows, overwrite)
        },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        VectorWidth::Avx2 => unsafe {
            wide::signed_avx2::<T, P, Q, STEP>(scale, pos, neg, out, rows, overwrite)
        },
        _ => signed_body::<T, P, Q, STEP>(scale, pos, neg, out, rows, overwrite),
    }
}

/// [`signed_pass`]'s pass, inlined into each width's copy.
#[inline(always)]
fn signed_body<T: Real, const P: usize, const Q: usize, const STEP: usize>(
    scale: T,
    pos: [&[T]; P],
    neg: [&[T]; Q],
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
    let n = rows.len;
    for c in 0..rows.components {
        // Every row cut to `n` ([`Rows::of`]), so the loop indexes without checks.
        let (pos, neg) = (rows.of(&pos, c), rows.of(&neg, c));
        let out = out_row::<T, STEP>(out, rows, c);
        write_row!(STEP, out, n, overwrite, |i, old| {
            let v = signed_at(scale, &pos, &neg, i);
            match old {
                Some(old) => old + v,
                None => v,
            }
        });
    }
}

/// `scale · (Σ pos[·][i] − Σ neg[·][i])`, as [`combine_points`] forms it.
#[inline(always)]
fn signed_at<T: Real, const P: usize, const Q: usize>(
    scale: T,
    pos: &[&[T]; P],
    neg: &[&[T]; Q],
    i: usize,
) -> T {
    scale * difference_at(pos, neg, i)
}

/// [`signed_at`] of a unit group: `Σ pos − Σ neg`, or `Σ pos`, or `−Σ neg`.
#[inline(always)]
fn difference_at<T: Real, const P: usize, const Q: usize>(
    pos: &[&[T]; P],
    neg: &[&[T]; Q],
    i: usize,
) -> T {
    let p = if P > 0 {
        let mut a = pos[0][i];
        for r in &pos[1..] {
            a += r[i];
        }
        a
    } else {
        T::ZERO
    };
    let q = if Q > 0 {
        let mut a = neg[0][i];
        for r in &neg[1..] {
            a += r[i];
        }
        a
    } else {
        T::ZERO
    };
    if P > 0 && Q > 0 {
        p - q
    } else if P > 0 {
        p
    } else {
        -q
    }
}

/// One body slot of a block as its stencil over node rows, `P` positive and `Q` negative rows
/// per component: a [`SlotRows`] that forms the slot's value inside a block kernel's site loop,
/// as [`combine_rows`] would have written it.
#[derive(Clone, Copy)]
pub(crate) struct SignedSlot<'a, T, const N: usize, const P: usize, const Q: usize> {
    pub(crate) scale: T,
    pub(crate) pos: [[&'a [T]; P]; N],
    pub(crate) neg: [[&'a [T]; Q]; N],
}

impl<T: Real, const N: usize, const P: usize, const Q: usize> SignedSlot<'_, T, N, P, Q> {
    pub(crate) fn empty() -> Self {
        Self {
            scale: T::ZERO,
            pos: [[&[]; P]; N],
            neg: [[&[]; Q]; N],
        }
    }
}

impl<T: Real, const N: usize, const P: usize, const Q: usize> SlotRows<T, N>
    for SignedSlot<'_, T, N, P, Q>
{
    #[inline(always)]
    fn at(&self, i: usize) -> [T; N] {
        // A loop rather than `array::from_fn`, whose closure is not always inlined, and this
        // runs once per site in a kernel's loop.
        let mut v = [T::ZERO; N];
        for c in 0..N {
            v[c] = signed_at(self.scale, &self.pos[c], &self.neg[c], i);
        }
        v
    }
}

/// The most body slots one evaluation may read through [`SignedSlots`].
pub(crate) const MAX_SIGNED_READS: usize = 4;

/// The orders of slot a stencil of `pos` positive and `neg` negative unit taps can be: a
/// value's weights sum to one, a derivative's to zero, and a second derivative needs three
/// nodes or more.
pub(crate) const fn signed_orders(pos: usize, neg: usize) -> SlotOrders {
    if neg == 0 {
        SlotOrders::VALUE
    } else if pos + neg < 3 {
        SlotOrders::FIRST
    } else {
        SlotOrders::FIRST.union(SlotOrders::SECOND)
    }
}

/// What [`CentredSlots`] stand for: second differences (the grid's first derivatives are
/// never of that shape).
pub(crate) const CENTRED_ORDERS: SlotOrders = SlotOrders::SECOND;

/// What [`CornerSlots`] stand for: a face's first derivatives and its mixed second one.
pub(crate) const CORNER_ORDERS: SlotOrders = SlotOrders::FIRST.union(SlotOrders::SECOND);

/// The body slots of one block-kernel call as [`SignedSlot`]s, read `k` at `slots[k]`.
pub(crate) struct SignedSlots<'a, T, const N: usize, const P: usize, const Q: usize> {
    pub(crate) slots: [SignedSlot<'a, T, N, P, Q>; MAX_SIGNED_READS],
    pub(crate) count: usize,
}

impl<'a, T: Real, const N: usize, const P: usize, const Q: usize> SlotSource<'a, T, N>
    for SignedSlots<'a, T, N, P, Q>
{
    type Rows = SignedSlot<'a, T, N, P, Q>;
    const ORDERS: SlotOrders = signed_orders(P, Q);

    #[inline(always)]
    fn rows(&self, read: usize, sites: usize) -> Self::Rows {
        let s = &self.slots[..self.count][read];
        let mut out = *s;
        for c in 0..N {
            for t in 0..P {
                out.pos[c][t] = &s.pos[c][t][..sites];
            }
            for t in 0..Q {
                out.neg[c][t] = &s.neg[c][t][..sites];
            }
        }
        out
    }

    fn row_count(&self) -> usize {
        self.count * N
    }
}

/// A second difference formed inside a block kernel's site loop, `scale · ((o0 + o1) −
/// (c + c))`: a [`SignedSlot`] of shape (2, 2) whose negative rows are one row, the centre,
/// which is loaded once a site.
#[derive(Clone, Copy)]
pub(crate) struct CentredSlot<'a, T, const N: usize> {
    pub(crate) scale: T,
    pub(crate) outer: [[&'a [T]; 2]; N],
    pub(crate) centre: [&'a [T]; N],
}

impl<'a, T: Real, const N: usize> From<SignedSlot<'a, T, N, 2, 2>> for CentredSlot<'a, T, N> {
    /// A second difference listed as a signed sum, its negative rows the centre twice.
    fn from(s: SignedSlot<'a, T, N, 2, 2>) -> Self {
        let mut centre: [&[T]; N] = [&[]; N];
        for (c, row) in centre.iter_mut().enumerate() {
            *row = s.neg[c][0];
        }
        Self {
            scale: s.scale,
            outer: s.pos,
            centre,
        }
    }
}

impl<T: Real, const N: usize> SlotRows<T, N> for CentredSlot<'_, T, N> {
    #[inline(always)]
    fn at(&self, i: usize) -> [T; N] {
        let mut v = [T::ZERO; N];
        for c in 0..N {
            v[c] = doubled_at(self.scale, &self.outer[c], self.centre[c], i);
        }
        v
    }
}

/// The body slots of one block-kernel call as [`CentredSlot`]s, read `k` at `slots[k]`.
pub(crate) struct CentredSlots<'a, T, const N: usize> {
    pub(crate) slots: [CentredSlot<'a, T, N>; MAX_SIGNED_READS],
    pub(crate) count: usize,
}

impl<'a, T: Real, const N: usize> SlotSource<'a, T, N> for CentredSlots<'a, T, N> {
    type Rows = CentredSlot<'a, T, N>;
    const ORDERS: SlotOrders = CENTRED_ORDERS;

    #[inline(always)]
    fn rows(&self, read: usize, sites: usize) -> Self::Rows {
        let s = &self.slots[..self.count][read];
        let mut out = *s;
        for c in 0..N {
            for t in 0..2 {
                out.outer[c][t] = &s.outer[c][t][..sites];
            }
            out.centre[c] = &s.centre[c][..sites];
        }
        out
    }

    fn row_count(&self) -> usize {
        self.count * N
    }
}

/// The two slots of a face formed inside a block kernel's site loop from the face's four
/// corner rows, which both read: with the corners ordered so that the first read is
/// `(c0 + c1) − (c2 + c3)` and the second `(c0 + c2) − (c1 + c3)`, each corner is loaded
/// once a site for both. Each side's sum equals its [`combine_points`] sum bit for bit
/// (floating-point addition commutes), so the slots are those [`combine_rows`] would write.
#[derive(Clone, Copy)]
pub(crate) struct CornerSlot<'a, T, const N: usize> {
    scale: T,
    corners: [[&'a [T]; 4]; N],
    second: bool,
}

impl<T: Real, const N: usize> SlotRows<T, N> for CornerSlot<'_, T, N> {
    #[inline(always)]
    fn at(&self, i: usize) -> [T; N] {
        let mut v = [T::ZERO; N];
        for c in 0..N {
            let k = &self.corners[c];
            let (p, q) = if self.second {
                (k[0][i] + k[2][i], k[1][i] + k[3][i])
            } else {
                (k[0][i] + k[1][i], k[2][i] + k[3][i])
            };
            v[c] = self.scale * (p - q);
        }
        v
    }
}

/// The one or two face slots of one block-kernel call over shared corner rows (see
/// [`CornerSlot`]): read 0 is the first pattern, read 1 the second.
pub(crate) struct CornerSlots<'a, T, const N: usize> {
    pub(crate) scales: [T; 2],
    pub(crate) corners: [[&'a [T]; 4]; N],
    pub(crate) count: usize,
}

impl<'a, T: Real, const N: usize> SlotSource<'a, T, N> for CornerSlots<'a, T, N> {
    type Rows = CornerSlot<'a, T, N>;
    const ORDERS: SlotOrders = CORNER_ORDERS;

    #[inline(always)]
    fn rows(&self, read: usize, sites: usize) -> Self::Rows {
        assert!(
            read < self.count,
            "read {read} of {} face slots",
            self.count
        );
        let mut corners = self.corners;
        for c in 0..N {
            for k in 0..4 {
                corners[c][k] = &self.corners[c][k][..sites];
            }
        }
        CornerSlot {
            scale: self.scales[read],
            corners,
            second: read == 1,
        }
    }

    fn row_count(&self) -> usize {
        self.count * N
    }
}

/// [`combine_rows`] at one site, for vectors: `Σ_g scale_g · (Σ pos_g − Σ neg_g)` with every
/// operation as there, so both agree bit for bit: each sum in order, `scale · Σ pos` or
/// `scale · (−Σ neg)` where one side is empty (the one formula rows and points share). Each
/// point's value is fetched once and summed whole (the components are independent sums, each
/// in the points' order).
#[inline(always)]
pub(crate) fn combine_points<T: Real, E, const N: usize>(
    sum: &SignedSum<T, E>,
    value: impl Fn(&E) -> [T; N],
) -> [T; N] {
    let side = |points: &[E]| -> Option<[T; N]> {
        let (first, rest) = points.split_first()?;
        let mut total = value(first);
        for e in rest {
            let v = value(e);
            for c in 0..N {
                total[c] += v[c];
            }
        }
        Some(total)
    };
    let mut acc = [T::ZERO; N];
    let mut at = 0;
    for (g, group) in sum.groups.iter().enumerate() {
        let k = group.pos + group.neg;
        let sources = &sum.sources[at..at + k];
        at += k;
        let (pos, neg) = sources.split_at(group.pos);
        let scale = group.scale;
        let v: [T; N] = match (side(pos), side(neg)) {
            (Some(p), Some(q)) => core::array::from_fn(|c| scale * (p[c] - q[c])),
            (Some(p), None) => core::array::from_fn(|c| scale * p[c]),
            (None, Some(q)) => core::array::from_fn(|c| scale * -q[c]),
            (None, None) => [T::ZERO; N],
        };
        for c in 0..N {
            acc[c] = if g == 0 { v[c] } else { acc[c] + v[c] };
        }
    }
    acc
}

/// [`two_runs_of`] compiled for wider vectors (the gather's passes, most of the time the force
/// spends outside the kernels).
#[cfg(target_arch = "x86_64")]
mod wide {
    use super::*;

    macro_rules! wide_two_runs {
        ($($name:ident: $features:literal;)*) => {$(
            #[target_feature(enable = $features)]
            pub(super) fn $name<
    T: Real,
    const P1: usize,
    const Q1: usize,
    const G1: usize,
    const D1: bool,
    const R1: u8,
    const P2: usize,
    const Q2: usize,
    const G2: usize,
    const D2: bool,
    const R2: u8,
    const STEP: usize,
>(
    first: RunRows<'_, T, P1, Q1, G1>,
    second: RunRows<'_, T, P2, Q2, G2>,
    out: &mut [T],
    rows: Rows,
    overwrite: bool,
) {
                two_runs_body::<T, P1, Q1, G1, D1, R1, P2, Q2, G2, D2, R2, STEP>(first, second, out, rows, overwrite)
            }
        )*};
    }

    wide_two_runs! {
        two_runs_avx2: "avx2";
        two_runs_avx512: "avx512f";
    }

    macro_rules! wide_signed {
        ($($name:ident: $features:literal;)*) => {$(
            #[target_feature(enable = $features)]
            pub(super) fn $name<T: Real, const P: usize, const Q: usize, const STEP: usize>(
                scale: T,
                pos: [&[T]; P],
                neg: [&[T]; Q],
                out: &mut [T],
                rows: Rows,
                overwrite: bool,
            ) {
                signed_body::<T, P, Q, STEP>(scale, pos, neg, out, rows, overwrite)
            }
        )*};
    }

    wide_signed! {
        signed_avx2: "avx2";
        signed_avx512: "avx512f";
    }
}

#[cfg(test)]
mod tests {

    /// Runs `pass` (given a width's name, `"portable"` for the portable copy, random source
    /// rows, the rows' shape, whether it overwrites, and the output) for lengths that leave
    /// remainders for every vector width, into contiguous and into interleaved rows, writing
    /// and adding, and checks that every width the CPU has gives the portable pass's bits.
    #[cfg(target_arch = "x86_64")]
    fn assert_wide_passes_match_the_portable_bits(
        seed: u64,
        sources: usize,
        pass: impl Fn(&str, &[Vec<f64>], Rows, bool, &mut [f64]),
    ) {
        let mut next = crate::test_random::centred_uniform(seed);
        let wide = [
            ("avx2", std::arch::is_x86_feature_detected!("avx2")),
            ("avx512f", std::arch::is_x86_feature_detected!("avx512f")),
        ];
        for len in [1, 7, 8, 17, 64, 131] {
            let data: Vec<Vec<f64>> = (0..sources)
                .map(|_| (0..3 * (len + 4)).map(|_| next()).collect())
                .collect();
            for (stride, components) in [(len + 4, 3), (1, 3)] {
                let rows = Rows {
                    len,
                    components,
                    out_stride: stride,
                    src_stride: len + 4,
                    width: VectorWidth::Portable,
                };
                for overwrite in [true, false] {
                    let start: Vec<f64> = (0..3 * len + 12).map(|_| next()).collect();
                    let run = |width: &str| {
                        let mut out = start.clone();
                        pass(width, &data, rows, overwrite, &mut out);
                        out.iter().map(|v| v.to_bits()).collect::<Vec<u64>>()
                    };
                    let portable = run("portable");
                    for (width, _) in wide.iter().filter(|(_, has)| *has) {
                        assert_eq!(run(width), portable, "{width}, len {len}, stride {stride}");
                    }
                }
            }
        }
    }

    /// The gather's pass compiled for AVX2 and AVX-512 gives the portable pass's bits, for
    /// one run and for two, writing and adding, contiguous and interleaved, at lengths that
    /// leave remainders for every vector width.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wide_two_runs_match_the_portable_bits() {
        assert_wide_passes_match_the_portable_bits(
            0x2545_f491_4f6c_dd1du64,
            6,
            |width, data, rows, overwrite, out| {
                let r = |k: usize| &data[k][..];
                let first: RunRows<'_, f64, 2, 1, 2> =
                    ([[r(0), r(1)], [r(2), r(3)]], [[r(4)], [r(5)]]);
                let second: RunRows<'_, f64, 1, 1, 1> = ([[r(3)]], [[r(0)]]);
                macro_rules! pass {
                    ($($f:ident)::+, $step:literal) => {
                        $($f)::+::<f64, 2, 1, 2, false, 0, 1, 1, 1, false, 0, $step>(
                            first, second, out, rows, overwrite,
                        )
                    };
                }
                // SAFETY: each wide copy runs only where the CPU reports its features.
                match (width, rows.out_stride) {
                    ("avx2", 1) => unsafe { pass!(wide::two_runs_avx2, 3) },
                    ("avx2", _) => unsafe { pass!(wide::two_runs_avx2, 1) },
                    ("avx512f", 1) => unsafe { pass!(wide::two_runs_avx512, 3) },
                    ("avx512f", _) => unsafe { pass!(wide::two_runs_avx512, 1) },
                    (_, 1) => pass!(two_runs_body, 3),
                    _ => pass!(two_runs_body, 1),
                }
            },
        );
    }

    /// A group's pass compiled for AVX2 and AVX-512 gives the portable pass's bits, writing
    /// and adding, contiguous and interleaved, at lengths that leave remainders.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wide_signed_passes_match_the_portable_bits() {
        assert_wide_passes_match_the_portable_bits(
            0x9e37_79b9_7f4a_7c15u64,
            5,
            |width, data, rows, overwrite, out| {
                let r = |k: usize| &data[k][..];
                let (pos, neg) = ([r(0), r(1), r(2)], [r(3), r(4)]);
                let scale = 1e3 * data[0][0];
                macro_rules! pass {
                    ($($f:ident)::+, $step:literal) => {
                        $($f)::+::<f64, 3, 2, $step>(scale, pos, neg, out, rows, overwrite)
                    };
                }
                // SAFETY: each wide copy runs only where the CPU reports its features.
                match (width, rows.out_stride) {
                    ("avx2", 1) => unsafe { pass!(wide::signed_avx2, 3) },
                    ("avx2", _) => unsafe { pass!(wide::signed_avx2, 1) },
                    ("avx512f", 1) => unsafe { pass!(wide::signed_avx512, 3) },
                    ("avx512f", _) => unsafe { pass!(wide::signed_avx512, 1) },
                    (_, 1) => pass!(signed_body, 3),
                    _ => pass!(signed_body, 1),
                }
            },
        );
    }

    use super::*;

    /// `count` rows of `n` deterministic values `((k a + i b) mod m) · step − shift`.
    fn rows_of_values(
        count: usize,
        n: usize,
        (a, b, m): (usize, usize, usize),
        step: f64,
        shift: f64,
    ) -> Vec<Vec<f64>> {
        (0..count)
            .map(|k| {
                (0..n)
                    .map(|i| ((k * a + i * b) % m) as f64 * step - shift)
                    .collect()
            })
            .collect()
    }

    #[test]
    fn reference_weights_factorise_into_one_group() {
        let h = 0.1f64;
        let w = 1.0 / (h * h);
        let s = SignedSum::factorise(&[(0, w), (1, -2.0 * w), (2, w)]);
        assert_eq!(s.groups.len(), 1);
        assert_eq!(s.groups[0].scale, w);
        assert_eq!((s.groups[0].pos, s.groups[0].neg), (2, 2));
        assert_eq!(s.sources, vec![0, 2, 1, 1]);

        let e = SignedSum::factorise(&[(0, -1.0 / h), (1, 1.0 / h)]);
        assert_eq!(e.sources, vec![1, 0]);
        assert_eq!((e.groups[0].pos, e.groups[0].neg), (1, 1));
    }

    #[test]
    fn wide_stencils_get_a_group_per_point() {
        let average: Vec<(usize, f64)> = (0..8).map(|k| (k, 0.125)).collect();
        let s = SignedSum::factorise(&average);
        assert_eq!(s.groups.len(), 8, "eight positive sources exceed one pass");
        let four: Vec<(usize, f64)> = (0..4).map(|k| (k, 0.25)).collect();
        assert_eq!(SignedSum::factorise(&four).groups.len(), 1);
    }

    #[test]
    fn unrelated_weights_get_a_group_each() {
        let s = SignedSum::factorise(&[(0, 0.3f64), (1, 0.7), (2, 0.0)]);
        assert_eq!(s.groups.len(), 2);
        assert_eq!(s.sources, vec![0, 1]);
    }

    /// A slot formed inside a kernel ([`SignedSlot`] through [`SignedSlots`]) is bitwise the
    /// value [`combine_rows`] writes, for differences and midpoints.
    #[test]
    fn slots_formed_in_a_kernel_equal_the_rows() {
        let n = 19;
        let data = rows_of_values(4, n, (13, 7, 11), 0.29, 1.3);
        let h = 0.3;
        let edge = SignedSum::factorise(&[(0usize, -1.0 / h), (1, 1.0 / h)]);
        let mid = SignedSum::factorise(&[(2usize, 0.5), (3, 0.5)]);
        let mut want = vec![vec![0.0; n]; 2];
        combine_rows(&edge, |&k| &data[k][..], &mut want[0], Rows::one(n), true);
        combine_rows(&mid, |&k| &data[k][..], &mut want[1], Rows::one(n), true);

        let mut edges = [SignedSlot::<f64, 1, 1, 1>::empty(); MAX_SIGNED_READS];
        edges[0].scale = edge.groups[0].scale;
        edges[0].pos = [[&data[edge.sources[0]][..]]];
        edges[0].neg = [[&data[edge.sources[1]][..]]];
        let edges = SignedSlots {
            slots: edges,
            count: 1,
        };
        let mut mids = [SignedSlot::<f64, 1, 2, 0>::empty(); MAX_SIGNED_READS];
        mids[0].scale = mid.groups[0].scale;
        mids[0].pos = [[&data[mid.sources[0]][..], &data[mid.sources[1]][..]]];
        let mids = SignedSlots {
            slots: mids,
            count: 1,
        };
        assert_eq!(SlotSource::<f64, 1>::row_count(&edges), 1);
        let (e, m) = (edges.rows(0, n), mids.rows(0, n));
        for i in 0..n {
            assert_eq!(e.at(i)[0].to_bits(), want[0][i].to_bits(), "edge at {i}");
            assert_eq!(
                m.at(i)[0].to_bits(),
                want[1][i].to_bits(),
                "midpoint at {i}"
            );
        }
    }

    /// A second difference with its centre loaded once, and a face's two slots from four
    /// shared corners (either slot read first), equal the row passes bit for bit; and a run
    /// of two second differences (negative rows one row each) equals them one by one.
    #[test]
    fn centred_and_corner_slots_equal_the_rows() {
        let n = 23;
        let data = rows_of_values(7, n, (13, 7, 11), 0.31, 1.7);
        let row = |k: &usize| &data[*k][..];
        let pass = |sum: &SignedSum<f64, usize>| {
            let mut out = vec![0.0; n];
            combine_rows(sum, row, &mut out, Rows::one(n), true);
            out
        };
        let second = SignedSum::factorise(&[(0usize, 4.0), (1, -8.0), (2, 4.0)]);
        assert_eq!((second.sources[2], second.sources[3]), (1, 1));
        let mut listed = [SignedSlot::<f64, 1, 2, 2>::empty(); MAX_SIGNED_READS];
        listed[0].scale = second.groups[0].scale;
        listed[0].pos = [[row(&0), row(&2)]];
        listed[0].neg = [[row(&1), row(&1)]];
        let slots = listed.map(CentredSlot::from);
        let centred = CentredSlots { slots, count: 1 }.rows(0, n);
        let want = pass(&second);
        for (i, w) in want.iter().enumerate() {
            assert_eq!(
                centred.at(i)[0].to_bits(),
                w.to_bits(),
                "second difference at {i}"
            );
        }

        let (a, b) = (1.0 / 0.6, 1.0 / 0.8);
        // Corners r00, r10, r01, r11 in rows 3, 4, 5, 6.
        let d0 = SignedSum::factorise(&[(3usize, -a), (4, a), (5, -a), (6, a)]);
        let d1 = SignedSum::factorise(&[(3usize, -b), (4, -b), (5, b), (6, b)]);
        let (w0, w1) = (pass(&d0), pass(&d1));
        // Read 0 is `(c0 + c1) − (c2 + c3)`, read 1 `(c0 + c2) − (c1 + c3)`.
        for (corners, scales, wants) in [
            ([6usize, 4, 5, 3], [a, b], [&w0, &w1]),
            ([6usize, 5, 4, 3], [b, a], [&w1, &w0]),
        ] {
            let source = CornerSlots {
                scales,
                corners: [corners.map(|k| &data[k][..])],
                count: 2,
            };
            let (first, second) = (source.rows(0, n), source.rows(1, n));
            for i in 0..n {
                assert_eq!(
                    first.at(i)[0].to_bits(),
                    wants[0][i].to_bits(),
                    "read 0 at {i}"
                );
                assert_eq!(
                    second.at(i)[0].to_bits(),
                    wants[1][i].to_bits(),
                    "read 1 at {i}"
                );
            }
        }

        let mut two = second.clone();
        two.extend(SignedSum::factorise(&[(3usize, 2.0), (4, -4.0), (5, 2.0)]));
        let mut together = vec![0.0; n];
        combine_rows(&two, row, &mut together, Rows::one(n), true);
        let mut apart = want.clone();
        let later = SignedSum::factorise(&[(3usize, 2.0), (4, -4.0), (5, 2.0)]);
        combine_rows(&later, row, &mut apart, Rows::one(n), false);
        for i in 0..n {
            assert_eq!(together[i].to_bits(), apart[i].to_bits(), "run at {i}");
        }
    }

    /// Groups of several shapes, whose runs the row passes pair up (two runs a pass, a
    /// doubled centre loaded once), give bitwise what one pass per group gives and what the
    /// point sums give, over several components, overwriting or adding.
    #[test]
    fn shared_passes_equal_one_pass_a_group() {
        let (n, components) = (29, 3);
        let data = rows_of_values(12, components * n, (7, 5, 13), 0.41, 2.3);
        // Mixed shapes; then the grid benchmark's gather: four edge-like groups (one run) and
        // two second differences (doubled centres) in one pass.
        let mixed: &[&[(usize, f64)]] = &[
            &[(0, -1.5), (1, 1.5)],
            &[(2, -2.5), (3, 2.5)],
            &[(4, 0.5), (5, -0.5), (6, 0.5), (7, -0.5)],
            &[(4, 0.25), (8, -0.25), (6, -0.25), (9, 0.25)],
            &[(0, 3.0), (1, -6.0), (2, 3.0)],
            &[(3, 1.0), (4, -2.0), (5, 1.0)],
            &[(10, 0.5), (11, 0.5)],
            &[(9, 0.5), (8, 0.5)],
        ];
        let edges_then_bends: &[&[(usize, f64)]] = &[
            &[(0, -1.0), (1, 1.0)],
            &[(2, -1.0), (3, 1.0)],
            &[(4, 1.0), (5, -1.0)],
            &[(6, -1.0), (7, 1.0)],
            &[(8, 2.0), (9, -4.0), (10, 2.0)],
            &[(9, 1.0), (10, -2.0), (11, 1.0)],
        ];
        // Unit groups share passes; scaled ones take one pass each, and must agree too.
        let sum_of = |g: &[(usize, f64)], unit: bool| {
            let mut s = SignedSum::factorise(g);
            if unit {
                s.groups.iter_mut().for_each(|g| g.scale = 1.0);
            }
            s
        };
        let rows = Rows {
            len: n,
            components,
            out_stride: n,
            src_stride: n,
            width: VectorWidth::Widest.supported(),
        };
        let row = |k: &usize| &data[*k][..];
        let cases = [(true, true), (true, false), (false, true), (false, false)];
        for (groups, (unit, overwrite)) in [mixed, edges_then_bends]
            .into_iter()
            .flat_map(|g| cases.map(|c| (g, c)))
        {
            let mut all = sum_of(groups[0], unit);
            for g in &groups[1..] {
                all.extend(sum_of(g, unit));
            }
            let start: Vec<f64> = (0..components * n).map(|i| i as f64 * 0.5).collect();
            let mut together = start.clone();
            combine_rows(&all, row, &mut together, rows, overwrite);
            let mut apart = start.clone();
            for (k, g) in groups.iter().enumerate() {
                let one = sum_of(g, unit);
                combine_rows(&one, row, &mut apart, rows, overwrite && k == 0);
            }
            for i in 0..components * n {
                assert_eq!(together[i].to_bits(), apart[i].to_bits(), "element {i}");
            }
            // The passes decided once give the same bits as those chosen in the call.
            let planned = PlannedSum::new(all.clone(), |a, b| (a == b).then_some(0));
            let mut planned_rows = start.clone();
            combine_rows_planned::<f64, usize, 1>(
                &planned,
                row,
                &mut planned_rows,
                rows,
                overwrite,
            );
            for i in 0..components * n {
                assert_eq!(
                    planned_rows[i].to_bits(),
                    together[i].to_bits(),
                    "planned {i}"
                );
            }
            if unit && std::ptr::eq(groups, edges_then_bends) {
                assert_eq!(
                    planned.passes.len(),
                    1,
                    "the benchmark's gather is one pass"
                );
            }
            // Into interleaved rows (a row of nodes of three components), the same bits.
            let mut nodes: Vec<f64> = (0..components * n)
                .map(|k| start[(k % components) * n + k / components])
                .collect();
            let interleaved = Rows {
                out_stride: 1,
                ..rows
            };
            let mut planned_nodes = nodes.clone();
            combine_rows_stepped::<f64, usize, 3>(&all, row, &mut nodes, interleaved, overwrite);
            combine_rows_planned::<f64, usize, 3>(
                &planned,
                row,
                &mut planned_nodes,
                interleaved,
                overwrite,
            );
            for c in 0..components {
                for i in 0..n {
                    let (got, want) = (nodes[i * components + c], together[c * n + i]);
                    assert_eq!(got.to_bits(), want.to_bits(), "component {c}, place {i}");
                    let planned = planned_nodes[i * components + c];
                    assert_eq!(planned.to_bits(), want.to_bits(), "planned {c}, {i}");
                }
            }
            if overwrite {
                for c in 0..components {
                    for i in 0..n {
                        let p = combine_points::<f64, usize, 1>(&all, |&k| [data[k][c * n + i]]);
                        assert_eq!(together[c * n + i].to_bits(), p[0].to_bits());
                    }
                }
            }
        }
    }

    /// Every run shape and pair of run shapes the planner may choose has a pass of its own,
    /// which gives the bits of one pass a group, and the planner chooses each for its runs,
    /// from the sources' places decided at set-up and from the rows' addresses alike.
    #[test]
    fn every_listed_run_shape_has_a_pass() {
        let n = 11;
        // Rows of `n` and two places more, for groups of consecutive places.
        let data = rows_of_values(24, n + 2, (3, 7, 5), 0.37, 1.9);
        // A source: a row and the place its `n` places start at.
        let row = |k: &(usize, usize)| &data[k.0][k.1..];
        let offset = |a: &(usize, usize), b: &(usize, usize)| {
            (a.0 == b.0).then_some(b.1 as isize - a.1 as isize)
        };
        let rows = Rows::one(n);
        // A run of `shape` over rows from `first` on: doubled centres are one row twice;
        // groups of consecutive places are one row, a second difference's positive places
        // listed after the centre first.
        let run = |shape: RunShape, first: usize| -> SignedSum<f64, (usize, usize)> {
            let RunShape {
                pos,
                neg,
                groups,
                doubled,
                in_row,
            } = shape;
            let mut sum = SignedSum {
                groups: Vec::new(),
                sources: Vec::new(),
            };
            let mut next = first;
            let mut take = || {
                next += 1;
                (next - 1, 0)
            };
            for g in 0..groups {
                sum.groups.push(Group {
                    scale: 1.0,
                    pos,
                    neg,
                });
                if in_row & (1 << g) != 0 {
                    let (r, _) = take();
                    if doubled {
                        sum.sources.extend([(r, 2), (r, 0), (r, 1), (r, 1)]);
                    } else {
                        sum.sources.extend([(r, 0), (r, 1)]);
                    }
                    continue;
                }
                let p: Vec<_> = (0..pos).map(|_| take()).collect();
                let q: Vec<_> = if doubled {
                    let c = take();
                    vec![c, c]
                } else {
                    (0..neg).map(|_| take()).collect()
                };
                sum.sources.extend(p.into_iter().chain(q));
            }
            sum
        };
        let cases = RUN_SHAPES
            .iter()
            .map(|&a| (a, None))
            .chain(RUN_PAIRS.iter().map(|&(a, b)| (a, Some(b))));
        for (a, b) in cases {
            let mut sum = run(a, 0);
            if let Some(b) = b {
                sum.extend(run(b, 12));
            }
            let first = (
                a,
                Sources {
                    all: &sum.sources,
                    at: 0,
                },
            );
            let second_at = a.groups * (a.pos + a.neg);
            let second = b.map(|b| {
                (
                    b,
                    Sources {
                        all: &sum.sources,
                        at: second_at,
                    },
                )
            });
            let mut shared = vec![0.0; n];
            let mut r = row;
            assert!(
                runs_pass::<f64, _, 1>(first, second, &mut r, &mut shared, rows, true),
                "{a:?} {b:?}"
            );
            let mut apart = vec![0.0; n];
            let (mut g, mut at) = (0, 0);
            while g < sum.groups.len() {
                let sources = Sources {
                    all: &sum.sources,
                    at,
                };
                group_pass::<f64, _, 1>(&sum.groups[g], sources, &mut r, &mut apart, rows, g == 0);
                at += sum.groups[g].pos + sum.groups[g].neg;
                g += 1;
            }
            for i in 0..n {
                assert_eq!(
                    shared[i].to_bits(),
                    apart[i].to_bits(),
                    "{a:?} {b:?} place {i}"
                );
            }
            // And the planner chooses it, in one pass: every listed pass is reachable.
            let want = Pass::Runs {
                g: 0,
                at: 0,
                first: a,
                second: b.map(|b| (b, second_at)),
            };
            let planned = PlannedSum::new(sum.clone(), offset);
            assert_eq!(planned.passes, [want], "{a:?} {b:?}");
            let mut by_address =
                |x: &(usize, usize), y: &(usize, usize)| place_offset(row(x), row(y));
            let on_the_fly = next_pass(&sum, 0, 0, &mut by_address).0;
            assert_eq!(on_the_fly, want, "{a:?} {b:?} from addresses");
        }
    }

    /// Rows are found one row of data by their addresses only where one holds the other;
    /// rows of different slices never are.
    #[test]
    fn place_offsets_come_from_one_slice_only() {
        let (a, b) = (vec![1.0f32; 8], vec![2.0f32; 8]);
        assert_eq!(place_offset(&a[..], &a[1..]), Some(1));
        assert_eq!(place_offset(&a[2..], &a[..]), Some(-2));
        assert_eq!(place_offset(&a[..], &a[..]), Some(0));
        assert_eq!(place_offset(&a[..2], &a[3..]), None);
        assert_eq!(place_offset(&a[..4], &a[1..]), None);
        assert_eq!(place_offset(&a[1..3], &a[..]), Some(-1));
        let (pa, pb) = (a.as_ptr() as usize, b.as_ptr() as usize);
        if pa.abs_diff(pb) > 8 * 4 {
            assert_eq!(place_offset(&a[..], &b[..]), None);
        }
    }

    /// An empty sum overwrites with zeros and adds nothing, into contiguous and interleaved
    /// rows alike.
    #[test]
    fn an_empty_sum_writes_zeros() {
        let empty: SignedSum<f64, usize> = SignedSum::factorise(&[]);
        let data: Vec<Vec<f64>> = Vec::new();
        let row = |k: &usize| &data[*k][..];
        let (n, components) = (5, 2);
        for overwrite in [true, false] {
            let mut rows_out = vec![1.5; components * n];
            let rows = Rows {
                len: n,
                components,
                out_stride: n,
                src_stride: n,
                width: VectorWidth::Widest.supported(),
            };
            combine_rows(&empty, row, &mut rows_out, rows, overwrite);
            let mut nodes_out = vec![1.5; components * n];
            let nodes = Rows {
                out_stride: 1,
                ..rows
            };
            combine_rows_stepped::<f64, usize, 2>(&empty, row, &mut nodes_out, nodes, overwrite);
            let want = if overwrite { 0.0 } else { 1.5 };
            assert!(rows_out.iter().chain(&nodes_out).all(|&v| v == want));
        }
    }

    /// Rows and points agree bit for bit, and both equal the weighted sum to rounding, for
    /// every length (tiles and remainders) and with several passes.
    #[test]
    fn rows_and_points_agree() {
        let n = 37;
        let data = rows_of_values(40, n, (31, 17, 23), 0.37, 3.1);
        let sums = [
            SignedSum::factorise(&[(0usize, 1.0), (1, -2.0), (2, 1.0)]),
            SignedSum::factorise(&[(3usize, 0.25), (4, -0.25), (5, 0.25), (6, -0.25)]),
            SignedSum::factorise(
                &(0..40)
                    .map(|k| (k, 0.1 + k as f64 * 0.01))
                    .collect::<Vec<_>>(),
            ),
        ];
        for s in &sums {
            for overwrite in [true, false] {
                let mut out: Vec<f64> = (0..n).map(|i| i as f64).collect();
                combine_rows(s, |&k| &data[k][..], &mut out, Rows::one(n), overwrite);
                for i in 0..n {
                    let p = combine_points::<f64, usize, 1>(s, |&k| [data[k][i]])[0];
                    let want = if overwrite { p } else { i as f64 + p };
                    if overwrite {
                        assert_eq!(out[i].to_bits(), want.to_bits(), "element {i}");
                    }
                    let exact: f64 = s
                        .groups
                        .iter()
                        .scan(0, |at, g| {
                            let src = &s.sources[*at..*at + g.pos + g.neg];
                            *at += g.pos + g.neg;
                            let v: f64 = src[..g.pos].iter().map(|&k| data[k][i]).sum::<f64>()
                                - src[g.pos..].iter().map(|&k| data[k][i]).sum::<f64>();
                            Some(g.scale * v)
                        })
                        .sum::<f64>()
                        + if overwrite { 0.0 } else { i as f64 };
                    assert!((out[i] - exact).abs() <= 1e-12 * (1.0 + exact.abs()));
                }
            }
        }
    }
}

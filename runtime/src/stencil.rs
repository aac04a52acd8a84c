//! Where a term is evaluated on the grid and which stencils give its slots there: the
//! reference scheme of the model, generalised as a tensor-product rule.
//!
//! # The rule
//!
//! For a term and one assignment of its outer indices, every slot the term reads (of the body
//! and of the rest shape) is resolved to concrete axes: outer indices take their assigned
//! axes, fixed axes stay, inner indices range over every axis `0..M`, and the resulting slots
//! are deduplicated (`D2(a, b)` and `D2(b, a)` are one slot).
//!
//! Let `A` be the axes that appear in a `D1(a)` slot or in a mixed `D2(a, b)`, `a ≠ b`, slot,
//! minus the axes that appear in a pure `D2(a, a)` slot. Axes in `A` are *staggered*, the
//! others *centred*. The term is evaluated at the sites `p + ½ Σ_{a∈A} e_a`: nodes when `A`
//! is empty, `a`-edge midpoints when `A = {a}`, `(a, b)`-face centres when `A = {a, b}`.
//!
//! Each axis has a 1-D operator per order of differentiation along it:
//!
//! | axis      | value             | first derivative            | second derivative          |
//! |-----------|-------------------|-----------------------------|----------------------------|
//! | staggered | `[½, ½]` at {0,1} | `[-1, 1] / h` at {0,1}      | (cannot occur)             |
//! | centred   | `[1]` at {0}      | `[-½, 0, ½] / h` at {-1,0,1} | `[1, -2, 1] / h²` at {-1,0,1} |
//!
//! A slot's stencil is the tensor product over all `M` axes of the operator for the slot's
//! order along that axis (`D2(a, b)`, `a ≠ b`, is `D1_a ⊗ D1_b`). Points of weight zero are
//! dropped. A site exists where every point of every slot's stencil is a node in Q.
//!
//! This reproduces the reference scheme exactly: a term in `∂_j r` alone on `j`-edges; a
//! term in `∂_j r` and `∂_k r` on `(j, k)`-faces, each derivative the average of the face's
//! two parallel edge differences; `∂²_j r` at nodes with both `j`-neighbours; `∂_j∂_k r` at
//! `(j, k)`-face centres. Any other combination (a value slot, `∂_j r` together with `∂²_j r`,
//! an inner sum such as `|Σ_j ∂²_j r|²`) gets the same rule, so every term has a consistent
//! site and compact stencils.

use crate::potential::{Axis, Slot, TermInfo};
use crate::real::Real;

/// A slot with concrete axes, `D2` stored with its smaller axis first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SlotAt {
    /// The value.
    Value,
    /// `∂_a`.
    D1(usize),
    /// `∂_a∂_b`, `a <= b`.
    D2(usize, usize),
}

impl SlotAt {
    /// The order of differentiation of this slot along `axis`.
    pub fn order(self, axis: usize) -> usize {
        match self {
            SlotAt::Value => 0,
            SlotAt::D1(a) => usize::from(a == axis),
            SlotAt::D2(a, b) => usize::from(a == axis) + usize::from(b == axis),
        }
    }
}

/// One point of a stencil: a node offset from the site's base node, and its weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StencilPoint<T, const M: usize> {
    pub offset: [isize; M],
    pub weight: T,
}

/// Where one (term, assignment) is evaluated and which slots it needs there.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Placement<const M: usize> {
    /// The staggered axes `A`.
    pub staggered: [bool; M],
    /// Body slots, sorted and deduplicated.
    pub body: Vec<SlotAt>,
    /// Rest-shape slots, sorted and deduplicated.
    pub rest: Vec<SlotAt>,
}

fn resolve_axis(axis: Axis, outer: usize, index: &[usize]) -> Option<usize> {
    match axis {
        Axis::Fixed(a) => Some(a as usize),
        Axis::Index(i) if (i as usize) < outer => Some(index[i as usize]),
        Axis::Index(_) => None,
    }
}

/// Every concrete slot a term's slot stands for, given the outer assignment `index`; inner
/// indices range over `0..m`.
pub fn resolve_slot(slot: Slot, outer: usize, index: &[usize], m: usize) -> Vec<SlotAt> {
    let axes = |a: Axis| -> Vec<usize> {
        match resolve_axis(a, outer, index) {
            Some(x) => vec![x],
            None => (0..m).collect(),
        }
    };
    let mut out = Vec::new();
    match slot {
        Slot::Value => out.push(SlotAt::Value),
        Slot::D1(a) => out.extend(axes(a).into_iter().map(SlotAt::D1)),
        Slot::D2(a, b) => {
            let same_inner = a == b && resolve_axis(a, outer, index).is_none();
            for x in axes(a) {
                if same_inner {
                    // `d(r, k, k)` with `k` inner reads only the diagonal.
                    out.push(SlotAt::D2(x, x));
                } else {
                    for y in axes(b) {
                        out.push(SlotAt::D2(x.min(y), x.max(y)));
                    }
                }
            }
        }
    }
    out
}

/// The placement of `info` for the outer assignment `index` on a grid of `M` axes.
pub fn place<const M: usize>(info: &TermInfo, index: &[usize]) -> Placement<M> {
    let outer = info.outer as usize;
    let collect = |slots: &[Slot]| {
        let mut v: Vec<SlotAt> = slots
            .iter()
            .flat_map(|&s| resolve_slot(s, outer, index, M))
            .collect();
        v.sort();
        v.dedup();
        v
    };
    let body = collect(info.reads);
    let rest = collect(info.rest_reads);
    let mut staggered = [false; M];
    let mut pure = [false; M];
    for s in body.iter().chain(rest.iter()) {
        match *s {
            SlotAt::Value => {}
            SlotAt::D1(a) => staggered[a] = true,
            SlotAt::D2(a, b) if a == b => pure[a] = true,
            SlotAt::D2(a, b) => {
                staggered[a] = true;
                staggered[b] = true;
            }
        }
    }
    for a in 0..M {
        staggered[a] &= !pure[a];
    }
    Placement {
        staggered,
        body,
        rest,
    }
}

/// The 1-D operator of one axis: (offset, weight) pairs.
fn axis_operator<T: Real>(staggered: bool, order: usize, h: T) -> Vec<(isize, T)> {
    match (staggered, order) {
        (true, 0) => vec![(0, T::HALF), (1, T::HALF)],
        (true, _) => vec![(0, -T::ONE / h), (1, T::ONE / h)],
        (false, 0) => vec![(0, T::ONE)],
        (false, 1) => vec![(-1, -T::HALF / h), (1, T::HALF / h)],
        (false, _) => {
            let w = T::ONE / (h * h);
            vec![(-1, w), (0, -T::TWO * w), (1, w)]
        }
    }
}

/// The stencil of `slot` at a site with staggered axes `staggered`: the tensor product of the
/// per-axis operators, points in lexicographic order of their offsets.
pub fn slot_stencil<T: Real, const M: usize>(
    slot: SlotAt,
    staggered: &[bool; M],
    spacing: &[T; M],
) -> Vec<StencilPoint<T, M>> {
    let mut points = vec![StencilPoint {
        offset: [0isize; M],
        weight: T::ONE,
    }];
    for a in 0..M {
        let op = axis_operator(staggered[a], slot.order(a), spacing[a]);
        let mut next = Vec::with_capacity(points.len() * op.len());
        for p in &points {
            for &(o, w) in &op {
                let mut offset = p.offset;
                offset[a] = o;
                next.push(StencilPoint {
                    offset,
                    weight: p.weight * w,
                });
            }
        }
        points = next;
    }
    points.retain(|p| p.weight != T::ZERO);
    points
}

/// The displacement of a site from its base node: `½ h_a` along every staggered axis.
pub fn site_shift<T: Real, const M: usize>(staggered: &[bool; M], spacing: &[T; M]) -> [T; M] {
    core::array::from_fn(|a| {
        if staggered[a] {
            T::HALF * spacing[a]
        } else {
            T::ZERO
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::potential::{Constraint, Relation};

    const J: Axis = Axis::Index(0);
    const K: Axis = Axis::Index(1);

    #[test]
    fn reference_sites() {
        let stretch = TermInfo::reading(&[Slot::D1(J)], 1, 0);
        let p = place::<2>(&stretch, &[1]);
        assert_eq!(p.staggered, [false, true]);
        assert_eq!(p.body, vec![SlotAt::D1(1)]);

        static SHEAR: [Slot; 2] = [Slot::D1(J), Slot::D1(K)];
        let mut shear = TermInfo::reading(&SHEAR, 2, 0);
        shear.constraints = &[Constraint {
            index: 1,
            relation: Relation::Ne,
            other: 0,
        }];
        let p = place::<3>(&shear, &[2, 0]);
        assert_eq!(p.staggered, [true, false, true]);

        let bend = TermInfo::reading(&[Slot::D2(J, J)], 1, 0);
        let p = place::<2>(&bend, &[0]);
        assert_eq!(p.staggered, [false, false]);

        let mixed = TermInfo::reading(&[Slot::D2(J, K)], 2, 0);
        let p = place::<2>(&mixed, &[1, 0]);
        assert_eq!(p.body, vec![SlotAt::D2(0, 1)]);
        assert_eq!(p.staggered, [true, true]);

        let laplace = TermInfo::reading(&[Slot::D2(J, J)], 0, 1);
        let p = place::<3>(&laplace, &[]);
        assert_eq!(
            p.body,
            vec![SlotAt::D2(0, 0), SlotAt::D2(1, 1), SlotAt::D2(2, 2)]
        );
        assert_eq!(p.staggered, [false; 3]);

        static BOTH: [Slot; 2] = [Slot::D1(J), Slot::D2(J, J)];
        let p = place::<2>(&TermInfo::reading(&BOTH, 1, 0), &[0]);
        assert_eq!(p.staggered, [false, false]);
    }

    #[test]
    fn reference_stencils() {
        let h = [0.5, 0.25];
        // Shear at a face: the average of the two parallel edge differences.
        let s = slot_stencil(SlotAt::D1(0), &[true, true], &h);
        assert_eq!(s.len(), 4);
        for p in &s {
            let sign = if p.offset[0] == 1 { 1.0 } else { -1.0 };
            assert_eq!(p.weight, sign * 0.5 / 0.5);
        }
        // Mixed second derivative at a face centre.
        let s = slot_stencil(SlotAt::D2(0, 1), &[true, true], &h);
        let w: Vec<f64> = s.iter().map(|p| p.weight * 0.5 * 0.25).collect();
        assert_eq!(w, vec![1.0, -1.0, -1.0, 1.0]);
        // Bending at a node.
        let s = slot_stencil(SlotAt::D2(1, 1), &[false, false], &h);
        let w: Vec<f64> = s.iter().map(|p| p.weight * 0.0625).collect();
        assert_eq!(w, vec![1.0, -2.0, 1.0]);
        assert_eq!(s[0].offset, [0, -1]);
        // Centred first derivative drops its zero-weight centre.
        let s = slot_stencil(SlotAt::D1(0), &[false, false], &h);
        assert_eq!(s.len(), 2);
    }

    #[test]
    fn stencils_are_exact_on_quadratics() {
        // Every stencil is exact for quadratics at its site (value at staggered axes only
        // for linear functions; use a bilinear-plus-square function per axis kind).
        let h = [0.3, 0.7];
        let f = |q: [f64; 2]| 1.0 + 2.0 * q[0] - q[1] + 0.5 * q[0] * q[1];
        for staggered in [[true, true], [true, false], [false, true], [false, false]] {
            let site = site_shift(&staggered, &h);
            for (slot, exact) in [
                (SlotAt::Value, f(site)),
                (SlotAt::D1(0), 2.0 + 0.5 * site[1]),
                (SlotAt::D1(1), -1.0 + 0.5 * site[0]),
                (SlotAt::D2(0, 1), 0.5),
            ] {
                let approx: f64 = slot_stencil(slot, &staggered, &h)
                    .iter()
                    .map(|p| p.weight * f([p.offset[0] as f64 * h[0], p.offset[1] as f64 * h[1]]))
                    .sum();
                assert!((approx - exact).abs() < 1e-12, "{slot:?} {staggered:?}");
            }
        }
    }
}

//! How the discrete energy weighs sites near the boundary of Q, and what the second-order
//! weights add to the passes that run with the paper's.
//!
//! The fast passes (the banded force walk, the fused pass, the energy rows) give every site
//! the cell volume `V`. Under [`Quadrature::SecondOrder`] a site's weight differs from `V`
//! only at the ends of its lines, so the force and the energy stay those passes plus a
//! correction over the boundary sites alone (`O(n^{m−1})` of them), added after every
//! potential's pass in a fixed order. `H v` and the assembled Hessian compute each site on its
//! own anyway and multiply its linearised fluxes or its local Hessian by the weight there.

use super::*;

/// How the discrete energy `E_h = Σ_sites w_site ℓ(site)` weighs its sites.
///
/// Both schemes lump the mass the same way (each cell gives a `2^-M` share of its mass to
/// each corner), which is the trapezoidal rule and second order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Quadrature {
    /// The paper's scheme: every site carries the cell volume `V`. Where sites lie on the
    /// boundary of Q (a stretch term's edges along a free edge) or stop short of it (a
    /// bending term's second differences at the first interior node), `E_h` converges to
    /// `E` at first order in `h` only.
    #[default]
    Reference,
    /// Each site carries the part of Q nearest to it along every axis: along a line of
    /// sites, the first one also carries the stretch from the boundary of Q to it, the last
    /// one the stretch from it to the boundary, `V` times a product over axes of
    /// `½` (a site on the boundary: the trapezoidal rule), `1` (half a cell from it: the
    /// midpoint rule) or `3/2` (a whole cell from it). `E_h` then converges at second order,
    /// and forces at a free boundary satisfy its natural boundary condition to second order.
    /// Axes with one node are not weighed (a body one node thick keeps `V`).
    SecondOrder,
}

impl<T: Real, const M: usize, const N: usize> Kind<T, M, N> {
    /// Each site's weight relative to `V` under [`Quadrature::SecondOrder`] (in site order),
    /// and the sites (base node, site) whose weight is not 1.
    pub(super) fn second_order_weights(&self, grid: &Grid<T, M>) -> (Vec<T>, Vec<(usize, usize)>) {
        let mut is_site = vec![false; grid.len()];
        for run in &self.runs {
            is_site[run.start..run.start + run.len].fill(true);
        }
        let mut weights = vec![T::ONE; self.sites];
        let mut boundary = Vec::new();
        for run in &self.runs {
            for j in 0..run.len {
                let (g, i) = (run.start + j, run.rest_at + j);
                let mut w = T::ONE;
                for a in (0..M).filter(|&a| grid.counts()[a] > 1) {
                    w *= axis_weight(grid, &is_site, g, a, self.shift[a] != T::ZERO);
                }
                weights[i] = w;
                if w != T::ONE {
                    boundary.push((g, i));
                }
            }
        }
        (weights, boundary)
    }
}

/// The weight along axis `a` of the site based at node `g`: the length, in cells, of the part
/// of its line in Q nearest to it, `(p − lo if first, else ½) + (hi − p if last, else ½)`,
/// where `p` is the site's place on the line (half a cell past `g` where staggered), `lo` and
/// `hi` the ends of the run of nodes in Q through `g`, and first / last say whether no site
/// of the kind lies a cell before / after it.
fn axis_weight<T: Real, const M: usize>(
    grid: &Grid<T, M>,
    is_site: &[bool],
    g: usize,
    a: usize,
    staggered: bool,
) -> T {
    let site_at = |steps: isize| grid.neighbour(g, a, steps).is_some_and(|n| is_site[n]);
    // Nodes of Q on from `g` along the axis, in direction `dir`, before Q ends.
    let reach = |dir: isize| {
        (1..)
            .take_while(|&k: &isize| grid.neighbour(g, a, dir * k).is_some())
            .count()
    };
    let shift = if staggered { T::HALF } else { T::ZERO };
    let lower = if site_at(-1) {
        T::HALF
    } else {
        T::from_usize(reach(-1)) + shift
    };
    let upper = if site_at(1) {
        T::HALF
    } else {
        T::from_usize(reach(1)) - shift
    };
    lower + upper
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    /// Whether [`Plan::boundary_correction`] changes anything: some site's weight is not 1.
    pub(super) fn corrects_boundary(&self) -> bool {
        self.kinds.iter().any(|k| !k.boundary.is_empty())
    }

    /// What [`Quadrature::SecondOrder`] adds to the energy of the passes that weigh every
    /// site `V`, `Σ_boundary (w − 1) V ℓ`, and, with `force`, adds the gradient's share to it
    /// (sites in a fixed order, one thread). Nothing where the plan has the reference weights.
    pub(super) fn boundary_correction(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
        x: &[[T; N]],
        t: T,
        mut force: Option<&mut [[T; N]]>,
    ) -> T {
        let potential = p.potential();
        let mut energy = T::ZERO;
        for kind in self.kinds.iter().filter(|k| !k.boundary.is_empty()) {
            // A fresh pair of jets per kind: another kind's may hold slots this one's terms do
            // not read.
            let (mut jet, mut rest) = (Jet::zero(), Jet::zero());
            jet.t = t;
            for &(g, i) in &kind.boundary {
                self.site_jets(kind, x, g, i, &mut jet, &mut rest);
                let excess = kind.weights[i] - T::ONE;
                let mut density = T::ZERO;
                let Some(force) = force.as_deref_mut() else {
                    for (term, range) in &kind.evals {
                        let index = &kind.indices[range.clone()];
                        density += potential.term_density(*term, index, &jet, &rest);
                    }
                    energy += excess * density;
                    continue;
                };
                let mut flux = Flux::zero();
                for (term, range) in &kind.evals {
                    let index = &kind.indices[range.clone()];
                    density += potential.term_flux(*term, index, &jet, &rest, &mut flux);
                }
                energy += excess * density;
                let scale = -(excess * self.volume);
                for sp in &kind.body {
                    scatter_slot(&sp.points.sum, g, take(&flux, sp.key), scale, force);
                }
            }
        }
        energy * self.volume
    }
}

/// The transpose of [`gather_slot`]: adds `scale` times `flux` through the slot's stencil at
/// the site based at node `g`, to every node the stencil reads.
fn scatter_slot<T: Real, const N: usize>(
    points: &SignedSum<T, isize>,
    g: usize,
    flux: [T; N],
    scale: T,
    out: &mut [[T; N]],
) {
    let mut sources = points.sources.iter();
    for group in &points.groups {
        let s = scale * group.scale;
        for (count, sign) in [(group.pos, s), (group.neg, -s)] {
            for &o in sources.by_ref().take(count) {
                let node = &mut out[g.wrapping_add_signed(o)];
                for (n, f) in node.iter_mut().zip(&flux) {
                    *n += sign * *f;
                }
            }
        }
    }
}

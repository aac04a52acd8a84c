//! Executor: the second variation of `E_h` assembled as a sparse symmetric matrix
//! ([`SparseHessian`]), for one potential or all of a model's at once.
//!
//! For every kind, each site's local Hessian over the kind's body slots (`S·N` square) comes
//! from `S·N` calls of [`Potential::term_flux_linear`] per evaluation with unit directions,
//! all evaluations of the kind summed; it is symmetrised, `(A + Aᵀ)/2` (the provided central
//! differences are symmetric only to their accuracy), and optionally projected onto the
//! positive semi-definite matrices. Then `H[g+o1, g+o2] += V w1 w2 H_site[s1, s2]` over the
//! stencil points `o1` of slot `s1` and `o2` of slot `s2`.
//!
//! The matrix is assembled as a gather, row by row in parallel: each block row lists the
//! sites whose stencils reach its node and adds their contributions in a fixed order
//! (potential, kind, point of the row's node, point of the column's node), so the matrix is
//! bitwise the same for any number of threads.

use super::*;
use crate::sparse::SparseHessian;
use crate::symmetric_eigen::{project, ProjectScratch};

/// What becomes of each site's local Hessian before it is added to the matrix.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Projection {
    /// The exact second variation of `E_h` (symmetric, possibly indefinite).
    #[default]
    None,
    /// Each site's local Hessian (every evaluation of its kind together) replaced by its
    /// nearest positive semi-definite matrix, negative eigenvalues clamped to zero: a sum of
    /// such is positive semi-definite, as Newton-type solvers need. A site whose Hessian has
    /// no negative eigenvalue is left exactly as it was.
    PerSite,
    /// Each site's local Hessian with its negative eigenvalues replaced by their absolute
    /// values, `V |Λ| Vᵀ`: positive semi-definite too, and stiffer than [`Projection::PerSite`]
    /// against the buckling directions of compressed elements, where Newton's steps converge
    /// much faster from far away (a slack cable, a crumpled sheet). Equal to the exact Hessian
    /// where that is already PSD.
    Absolute,
}

/// One kind of one potential, ready to be gathered: its stencil points, each body slot's
/// weight at each point, which site (if any) is based at each node, and every site's local
/// Hessian.
struct KindHessian<T> {
    volume: T,
    /// Every body slot's stencil points as linear node offsets, sorted, each once.
    points: Vec<isize>,
    /// `weights[s * points + p]`: slot `s`'s stencil weight at point `p` (zero if none).
    weights: Vec<T>,
    slots: usize,
    /// The site based at each node, `usize::MAX` where none is.
    site_of: Vec<usize>,
    /// Site `i`'s symmetric local Hessian at `i * d * d`, `d = slots * N`, row-major over
    /// (slot, component).
    local: Vec<T>,
}

impl<T: Real, const M: usize, const N: usize> Plan<T, M, N> {
    fn kind_hessian(
        &self,
        p: &dyn ErasedKernels<T, M, N>,
        kind: &Kind<T, M, N>,
        x: &[[T; N]],
        t: T,
        projection: Projection,
    ) -> KindHessian<T> {
        let slots = kind.body.len();
        let mut points: Vec<isize> = kind
            .body
            .iter()
            .flat_map(|sp| sp.points.sources.iter().copied())
            .collect();
        points.sort_unstable();
        points.dedup();
        let mut weights = vec![T::ZERO; slots * points.len()];
        for (s, sp) in kind.body.iter().enumerate() {
            let mut at = 0;
            for group in &sp.points.groups {
                for (k, o) in sp.points.sources[at..at + group.pos + group.neg]
                    .iter()
                    .enumerate()
                {
                    let w = &mut weights[s * points.len() + points.binary_search(o).unwrap()];
                    *w = if k < group.pos {
                        *w + group.scale
                    } else {
                        *w - group.scale
                    };
                }
                at += group.pos + group.neg;
            }
        }
        let mut site_of = vec![usize::MAX; self.grid.len()];
        let mut bases = Vec::with_capacity(kind.sites);
        for run in &kind.runs {
            for j in 0..run.len {
                site_of[run.start + j] = run.rest_at + j;
                bases.push(run.start + j);
            }
        }
        let d = slots * N;
        let mut local = vec![T::ZERO; kind.sites * d * d];
        let potential = p.potential();
        if d > 0 {
            local
                .par_chunks_mut(d * d)
                .with_min_len(64)
                .enumerate()
                .for_each_init(ProjectScratch::default, |scratch, (i, h)| {
                    let (mut jet, mut rest) = (Jet::zero(), Jet::zero());
                    jet.t = t;
                    self.site_jets(kind, x, bases[i], i, &mut jet, &mut rest);
                    for (s, sp) in kind.body.iter().enumerate() {
                        for c in 0..N {
                            let mut dir = Jet::zero();
                            let mut unit = [T::ZERO; N];
                            unit[c] = T::ONE;
                            put(&mut dir, sp.key, unit);
                            let mut dflux = Flux::zero();
                            for (term, range) in &kind.evals {
                                let index = &kind.indices[range.clone()];
                                potential
                                    .term_flux_linear(*term, index, &jet, &rest, &dir, &mut dflux);
                            }
                            // Column (s, c) of the local Hessian.
                            for (s2, sp2) in kind.body.iter().enumerate() {
                                let f = take(&dflux, sp2.key);
                                for c2 in 0..N {
                                    h[(s2 * N + c2) * d + s * N + c] = f[c2];
                                }
                            }
                        }
                    }
                    for a in 0..d {
                        for b in a + 1..d {
                            let m = T::HALF * (h[a * d + b] + h[b * d + a]);
                            h[a * d + b] = m;
                            h[b * d + a] = m;
                        }
                    }
                    match projection {
                        Projection::None => {}
                        Projection::PerSite => project(h, d, scratch, false),
                        Projection::Absolute => project(h, d, scratch, true),
                    }
                });
        }
        KindHessian {
            volume: self.volume,
            points,
            weights,
            slots,
            site_of,
            local,
        }
    }
}

impl<T: Real> KindHessian<T> {
    /// The sites that reach node `n`: (site, the point of `n` in its stencil, base node).
    fn reaching(&self, n: usize) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        let nodes = self.site_of.len() as isize;
        self.points.iter().enumerate().filter_map(move |(p, &o)| {
            let g = n as isize - o;
            if !(0..nodes).contains(&g) {
                return None;
            }
            let site = self.site_of[g as usize];
            (site != usize::MAX).then_some((site, p, g as usize))
        })
    }

    /// Adds `V Σ_{s1,s2} w(s1,p1) w(s2,p2) H_site[s1, s2]`, the site's block for its points
    /// `p1` (row) and `p2` (column), to `out` (`N × N`, row-major).
    fn add_block<const N: usize>(&self, site: usize, p1: usize, p2: usize, out: &mut [T]) {
        let (np, d) = (self.points.len(), self.slots * N);
        let h = &self.local[site * d * d..][..d * d];
        for s1 in 0..self.slots {
            let w1 = self.weights[s1 * np + p1];
            if w1 == T::ZERO {
                continue;
            }
            for s2 in 0..self.slots {
                let w2 = self.weights[s2 * np + p2];
                if w2 == T::ZERO {
                    continue;
                }
                let w = self.volume * w1 * w2;
                for c1 in 0..N {
                    for c2 in 0..N {
                        out[c1 * N + c2] += w * h[(s1 * N + c1) * d + s2 * N + c2];
                    }
                }
            }
        }
    }
}

/// The summed Hessian of every potential of `assemblies` (one grid) at `x`, `t`; rows and
/// columns of nodes that `free` says are not free are left out (zero). Lengths have been
/// checked.
pub(super) fn hessian<T: Real, const M: usize, const N: usize>(
    assemblies: &[Assembly<T, M, N>],
    x: &[[T; N]],
    t: T,
    projection: Projection,
    free: Free<'_>,
) -> SparseHessian<T, N> {
    let keep = |n: usize| free.is_none_or(|f| f[n]);
    let kinds: Vec<KindHessian<T>> = assemblies
        .iter()
        .flat_map(|a| {
            a.plan
                .kinds
                .iter()
                .map(move |k| a.plan.kind_hessian(&*a.kernels.inner, k, x, t, projection))
        })
        .collect();
    let nodes = assemblies.first().map_or(0, |a| a.plan.grid.len());
    let rows: Vec<(Vec<usize>, Vec<T>)> = (0..nodes)
        .into_par_iter()
        .with_min_len(64)
        .map(|n1| {
            let (mut cols, mut values) = (Vec::new(), Vec::new());
            if !keep(n1) {
                return (cols, values);
            }
            for k in &kinds {
                for (_, _, g) in k.reaching(n1) {
                    let cols_of = k.points.iter().map(|&o| g.wrapping_add_signed(o));
                    cols.extend(cols_of.filter(|&n2| keep(n2)));
                }
            }
            cols.sort_unstable();
            cols.dedup();
            values.resize(cols.len() * N * N, T::ZERO);
            for k in &kinds {
                for (site, p1, g) in k.reaching(n1) {
                    for (p2, &o) in k.points.iter().enumerate() {
                        let n2 = g.wrapping_add_signed(o);
                        if let Ok(b) = cols.binary_search(&n2) {
                            k.add_block::<N>(site, p1, p2, &mut values[b * N * N..][..N * N]);
                        }
                    }
                }
            }
            (cols, values)
        })
        .collect();
    let mut row_ptr = Vec::with_capacity(nodes + 1);
    row_ptr.push(0);
    let blocks: usize = rows.iter().map(|r| r.0.len()).sum();
    let (mut cols, mut values) = (
        Vec::with_capacity(blocks),
        Vec::with_capacity(blocks * N * N),
    );
    for (c, v) in rows {
        cols.extend(c);
        values.extend(v);
        row_ptr.push(cols.len());
    }
    SparseHessian::from_parts(nodes, row_ptr, cols, values)
}

/// The checks of an assembled Hessian's inputs: `t` finite, `x` of one entry per node and
/// finite at every node of Q.
pub(crate) fn check_matrix<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    x: &[[T; N]],
    t: T,
) -> Result<()> {
    check_time(t)?;
    check_node_array(grid, x, StatePart::Position)
}

/// The matrix where every entry is finite, otherwise the first block row where one is not.
pub(crate) fn matrix_result<T: Real, const N: usize>(
    h: SparseHessian<T, N>,
    t: T,
) -> Result<SparseHessian<T, N>> {
    match h.first_non_finite() {
        None => Ok(h),
        Some((node, component)) => Err(Error::NonFiniteHessian {
            t: t.to_f64(),
            node,
            component,
        }),
    }
}

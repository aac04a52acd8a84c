//! The discrete energy `E_h = Σ_sites V ℓ(site)` of one potential on a grid, and its exact
//! gradient, in parallel and bitwise independent of the number of threads.
//!
//! # How a force evaluation runs
//!
//! Set-up groups the (term, outer assignment) pairs of a potential into *site kinds*: pairs
//! with the same staggered axes and the same stencil points share sites and jets (see
//! `crate::stencil`). For each kind it lists the sites that exist as runs along the last
//! axis and stores the rest shape's slots at every site, so the rest shape costs nothing per
//! evaluation.
//!
//! The grid is cut into chunks of *rows* (slabs of constant first coordinate; the whole grid
//! is one row when `M = 1`). A chunk walks its rows in order, a *band* of rows at a time
//! (about `BAND_SITES` places, so many short rows or one long one): it transposes the node
//! rows the band's sites read into a window of coordinate-major rows, computes the fluxes of
//! the band's site rows (every kind) into a window of the site ring, then gathers every node
//! row `i` whose site rows `i - 1 ..= i + 1` are computed, with the transposed stencils. The
//! site ring holds two windows of a band (three where a band is one row), enough for the
//! rows a gather reads. Only the two halo rows at a chunk's ends are computed twice, by both
//! neighbouring chunks, with the same inputs and the same code, so every node's force is the
//! same sum in the same order whatever thread runs which chunk, and however the rows are cut
//! into chunks and bands. Chunks write disjoint slices of the force; the energy is summed
//! per row (evaluation by evaluation, run by run) and then over rows in order. So the cut may
//! follow the thread pool: one chunk on one thread, about four per thread otherwise.
//!
//! A model with several potentials runs them in one such pass (`Fused`): each node row is
//! transposed once, every potential's site rows are computed, and all their fluxes are
//! gathered into one row before the force row is written, once.
//!
//! A potential reaches the assembly type-erased ([`Kernels`]): one dynamic call per block of
//! sites (up to `BATCH` sites for block kernels, `BLOCK` site by site), so the executors
//! are compiled once per scalar and dimensions, whatever the potentials. Plans are read-only;
//! everything an evaluation writes lies in a [`Workspace`].
//!
//! # The second variation
//!
//! `H v` ([`Assembly::hessian_vec`]) and the assembled Hessian ([`Assembly::hessian`]) reuse
//! the plan (kinds, the slots' stencils, runs, the rest slots) but not the banded walk: they
//! work on node arrays, site by site through [`Potential::term_flux_linear`], and each node
//! gathers what the sites around it computed in a fixed order, so they too are bitwise the
//! same for any number of threads. A projected Hessian takes the potential's closed forms
//! ([`Potential::term_hessian_projected`]) where they cover a kind.
//!
//! # Performance design
//!
//! Everything that depends only on the grid, the potential and the rest shape is decided at
//! set-up: site kinds, runs of existing sites, stencils as taps on the node window and the
//! transposed stencils as sources in the site rings, both as *signed sums* (one scale times
//! `Σ x⁺ − Σ x⁻`, see `crate::signed_sum`), the rest slots at every site, and the *rest
//! caches* of the block kernels ([`crate::block::BlockKernels::term_rest_block`]: rest lengths, rest
//! curvatures, rest inner products). An evaluation allocates nothing.
//!
//! Every buffer of the hot loops is structure-of-arrays (one contiguous run per component),
//! so every stage is a straight loop over sites that the compiler vectorises:
//!
//! - Where the potential offers block kernels for every evaluation of a kind (decided at
//!   set-up), a block of up to `BATCH` sites never builds a jet and each evaluation is one
//!   kernel call over the block ([`crate::block::BlockKernels::term_flux_block`]). Where every line has
//!   the same runs, one run of blocks covers a band's rows from its first site to its last:
//!   rows are padded alike in the node window, the site ring and the rest caches, so every
//!   stencil tap is one fixed offset, and the places between sites are computed as well;
//!   those some node's gather reads are zeroed afterwards, and their densities are never
//!   summed. Slots with two-point stencils (edges) and second differences are formed inside
//!   the kernel's loop from the node window; the two slots of a face first fill `N` rows of
//!   slot values each. The flux rows are the block's rows of the site ring itself, written
//!   by the first evaluation that reads a slot (`FRESH`) and added to by later ones; the
//!   rest shape enters only through the cached rows.
//! - Otherwise sites are processed in blocks of `BLOCK` along a run, stage by stage: slot
//!   values fill rows as above and are written into the block's jets; only the flux slots the
//!   kind reads are cleared, and only they are copied into the ring. The kernel loop runs
//!   evaluation by evaluation, so the term number and its index slice are invariant in it and
//!   the inlined kernel's `match term` and index loads leave the loop.
//! - Where a slot's transposed stencil is one signed group, its scale (`−V` times the
//!   stencil's weight) is the slot's `Kind::flux_scale`: block kernels multiply it into
//!   their fluxes at one multiplication a site (the per-site path as it copies fluxes into
//!   the ring), so the gather adds `f += Σ s⁺ − Σ s⁻` without multiplying. A face's two
//!   slots are stored paired, sum and difference (`paired_gather`), so each corner reads
//!   one row. The gather takes runs of groups of one shape per pass, each source a
//!   contiguous run of ring rows. Where a row is one line (`M ≤ 2`) and a row alone pays
//!   a pass's set-up (at least `ROW_BY_ROW` nodes), or a row is gathered alone anyway,
//!   the pass stores the force itself, a node's components interleaved, as a hand-written
//!   kernel does. Otherwise the node rows whose site rows all lie in one window of the site
//!   ring (all of a band's but its first one or two) are one pass over all their padded
//!   places, into coordinate-major rows that are interleaved into the force after.
//! - One thread computes no halo rows at all; with more, the two halo rows per chunk cost
//!   about `2 / chunk_rows` of the work.
//!
//! What is still paid: on the per-site path, the jet and flux are full structs in memory;
//! slot values of wide stencils are stored in a block buffer between the stencil and the
//! kernel; for short rows and for `M ≥ 3`, the gather writes coordinate-major rows that are
//! interleaved into the force after; a band's kinds are computed one after another over all
//! its places, so the gather reads their fluxes back from the second-level cache where a
//! hand-written kernel of short rows finds them in the first; and the places between sites
//! are computed and zeroed (about `2 / row` of the work on a band's runs).

mod band;
mod block_kernel;
mod block_plan;
mod executors;
mod fused;
mod gather;
mod hessian;
mod kernels;
mod layout;
mod plan;
mod potential_set;
mod quadrature;
mod rest;
mod second_variation;
mod site_by_site;
#[cfg(test)]
mod tests;
mod walk;
mod workspace;

use band::*;
use block_kernel::*;
use block_plan::*;
use executors::executors;
pub(crate) use fused::Fused;
use gather::*;
use hessian::HessianBuffers;
pub use hessian::Projection;
pub(crate) use hessian::{check_finite, check_matrix, matrix_result};
use kernels::*;
pub(crate) use kernels::{Blocked, ErasedKernels, Pointwise};
use layout::*;
use plan::*;
pub(crate) use potential_set::PotentialSet;
pub use quadrature::Quadrature;
use second_variation::*;
pub(crate) use second_variation::{check_product, product_result, Free};
use site_by_site::*;
use walk::*;
pub use workspace::Workspace;
use workspace::*;
pub(crate) use workspace::{EnergySum, WorkspacePool};

use std::ops::Range;
use std::sync::Mutex;

use rayon::prelude::*;

use crate::block::Kernels;
use crate::block::{BlockCall, SiteBlock};
use crate::error::{Error, Result, StatePart};
use crate::grid::Grid;
use crate::jet::{Flux, Jet};
use crate::kernel::sums_in_lanes;
use crate::model::{check_force_inputs, check_time, finite_internal_energy};
use crate::potential::{Potential, Slot, SlotOrders, SlotSource};
use crate::real::{all_finite, Real};
use crate::signed_sum::{
    combine_points, combine_rows, combine_rows_planned, signed_orders, CentredSlot, CentredSlots,
    CornerSlots, Group, PlannedSum, Rows, SignedSlot, SignedSlots, SignedSum, CENTRED_ORDERS,
    CORNER_ORDERS, MAX_SIGNED_READS,
};
use crate::sparse::SparseHessian;
use crate::stencil::{place, resolve_slot, site_shift, slot_stencil, SlotAt};
use crate::vector_width::VectorWidth;

/// One potential discretised on a grid with a rest shape: its discrete energy and the exact
/// gradient of it.
///
/// Evaluations take `&self` and may run on any number of threads at once: what one writes
/// lies in a [`Workspace`], the caller's (`…_in`) or one from the assembly's pool.
pub struct Assembly<T: Real, const M: usize, const N: usize> {
    kernels: Kernels<T, M, N>,
    plan: Plan<T, M, N>,
    /// Tells workspaces laid out for this assembly from others ([`owner_id`]).
    id: u64,
    pool: WorkspacePool<T, M, N>,
}

impl<T: Real, const M: usize, const N: usize> Assembly<T, M, N> {
    /// Plans `potential` on `grid` and stores the rest shape's jets at every site.
    ///
    /// `rest` holds one position per grid node (nodes outside Q are not read). Fails if a term
    /// names an axis Q does not have, a coefficient is unusable, or `rest` has the wrong
    /// length or a non-finite position in Q.
    pub fn new<P: Potential<T, M, N> + 'static>(
        grid: &Grid<T, M>,
        potential: P,
        rest: &[[T; N]],
    ) -> Result<Self> {
        Self::with_quadrature(grid, potential, rest, Quadrature::Reference)
    }

    /// [`Assembly::new`] with the sites weighed as `quadrature` says.
    pub fn with_quadrature<P: Potential<T, M, N> + 'static>(
        grid: &Grid<T, M>,
        potential: P,
        rest: &[[T; N]],
        quadrature: Quadrature,
    ) -> Result<Self> {
        check_positions(grid, rest)?;
        let kernels = potential.__kernels();
        let plan = executors().plan(grid, &*kernels.inner, rest, quadrature)?;
        Ok(Self {
            kernels,
            plan,
            id: owner_id(),
            pool: WorkspacePool::default(),
        })
    }

    /// The potential's name.
    pub fn name(&self) -> &'static str {
        self.kernels.potential().name()
    }

    /// The highest derivative order any of the potential's terms reads (0, 1 or 2).
    pub fn slot_order(&self) -> u32 {
        slot_order(self.kernels.potential().terms())
    }

    /// Replaces the rest shape (recomputing the rest jets at every site).
    pub fn set_rest_shape(&mut self, rest: &[[T; N]]) -> Result<()> {
        check_positions(&self.plan.grid, rest)?;
        executors().set_rest(&mut self.plan, &*self.kernels.inner, rest);
        Ok(())
    }

    /// Number of sites over all site kinds (a term evaluated at several kinds counts each).
    pub fn site_count(&self) -> usize {
        self.plan.kinds.iter().map(|k| k.sites).sum()
    }

    /// The vector instructions the potential's block kernels run on
    /// ([`VectorWidth::Portable`] for a potential without block kernels).
    pub fn vector_width(&self) -> VectorWidth {
        self.kernels.inner.width()
    }

    /// Runs the block kernels and the dispatched row passes (the gather's, `H v`'s) at
    /// `width` where the CPU runs it, otherwise at the widest narrower width it does, and
    /// returns the kernels' width in effect (always [`VectorWidth::Portable`] for a potential
    /// without block kernels). Every width gives bitwise the
    /// same results (see [`VectorWidth`]); the default is the widest.
    pub fn set_vector_width(&mut self, width: VectorWidth) -> VectorWidth {
        self.plan.width = width.supported();
        self.kernels.inner.set_width(width)
    }

    /// Bytes of rest-shape data one force evaluation reads: the rest caches of the kinds that
    /// run block kernels, the rest slots of the others (padding included).
    pub fn rest_bytes(&self) -> usize {
        let values: usize = self
            .plan
            .kinds
            .iter()
            .map(|k| match k.batch.is_empty() {
                true => k.rest_data.len() * N,
                false => k.cache_data.len(),
            })
            .sum();
        values * std::mem::size_of::<T>()
    }

    /// Number of site kinds (distinct placements of the potential's terms).
    pub fn kind_count(&self) -> usize {
        self.plan.kinds.len()
    }

    /// `E_h(x)` at time `t`. `x` has one entry per grid node (entries outside Q are not
    /// read).
    pub fn energy(&self, x: &[[T; N]], t: T) -> Result<T> {
        self.pool.with(|ws| self.energy_in(ws, x, t))
    }

    /// Writes `-∇E_h(x)` into `force` (every node; zero where no site reaches) and returns
    /// `E_h(x)`.
    pub fn force(&self, x: &[[T; N]], t: T, force: &mut [[T; N]]) -> Result<T> {
        self.pool.with(|ws| self.force_in(ws, x, t, force))
    }

    /// Adds `-∇E_h(x)` to `force` and returns `E_h(x)`.
    pub fn add_force(&self, x: &[[T; N]], t: T, force: &mut [[T; N]]) -> Result<T> {
        self.pool.with(|ws| self.add_force_in(ws, x, t, force))
    }

    /// [`Assembly::energy`] with the caller's workspace.
    pub fn energy_in(&self, ws: &mut Workspace<T, M, N>, x: &[[T; N]], t: T) -> Result<T> {
        check_time(t)?;
        self.plan.grid.check_len(x.len(), StatePart::Position)?;
        let rows = self.plan.layout.rows;
        let exec = executors();
        let e = exec.energy(self, x, t, &mut ws.prepare(self.id, 1, rows), 0)
            + exec.boundary(std::slice::from_ref(self), x, t, None);
        finite_internal_energy(&self.plan.grid, e, x, t)
    }

    /// [`Assembly::force`] with the caller's workspace.
    pub fn force_in(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
    ) -> Result<T> {
        self.force_either(ws, x, t, force, ForceWrite::Overwrite)
    }

    /// [`Assembly::add_force`] with the caller's workspace.
    pub fn add_force_in(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
    ) -> Result<T> {
        self.force_either(ws, x, t, force, ForceWrite::Add)
    }

    fn force_either(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        write: ForceWrite,
    ) -> Result<T> {
        check_force_inputs(&self.plan.grid, x, t, force)?;
        let rows = self.plan.layout.rows;
        let mut parts = ws.prepare(self.id, 1, rows);
        let exec = executors();
        let e = exec
            .force(
                self,
                x,
                t,
                force,
                write,
                false,
                &mut parts,
                0,
                EnergySum::Summed,
            )
            .0
            .expect("an energy summed")
            + exec.boundary(std::slice::from_ref(self), x, t, Some(force));
        finite_internal_energy(&self.plan.grid, e, x, t)
    }

    /// The grid this potential is planned on.
    pub fn grid(&self) -> &Grid<T, M> {
        &self.plan.grid
    }

    /// Writes `H v`, the second variation of `E_h` at `x` (time `t`) applied to `v`, into
    /// `out` (every node; zero where no site reaches): the exact derivative of the force
    /// along `v` with the sign flipped, `H v = −d/dε F(x + εv)`, matrix-free.
    ///
    /// Exact where the potential's [`Potential::term_flux_linear`] is (every generated
    /// potential's); central differences of its fluxes where a hand-written potential does
    /// not override it. Each node's result is one sum in a fixed order, so it is bitwise the
    /// same for any number of threads. Fails on wrong lengths, a non-finite `t`, or a
    /// non-finite result, which names the first non-finite `x` or `v` at a node of Q where
    /// there is one (neither is scanned before).
    pub fn hessian_vec(&self, x: &[[T; N]], t: T, v: &[[T; N]], out: &mut [[T; N]]) -> Result<()> {
        self.pool.with(|ws| self.hessian_vec_in(ws, x, t, v, out))
    }

    /// [`Assembly::hessian_vec`] with the caller's workspace (which then holds the
    /// linearised fluxes of every site; no allocation after its first use).
    pub fn hessian_vec_in(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        v: &[[T; N]],
        out: &mut [[T; N]],
    ) -> Result<()> {
        check_product(&self.plan.grid, x, t, v, out)?;
        let finite =
            executors().hessian_vec(std::slice::from_ref(self), self.id, ws, x, t, v, out, None);
        product_result(&self.plan.grid, (x, v, None), finite, out, t)
    }

    /// The second variation of `E_h` at `x` (time `t`) assembled as a sparse symmetric
    /// matrix of `N × N` blocks, each site's local Hessian projected as `projection` says.
    /// Exact as [`Assembly::hessian_vec`] is, and bitwise the same for any number of
    /// threads. Fails on a wrong length, a non-finite `t` or `x` at a node of Q, or a
    /// non-finite entry.
    pub fn hessian(
        &self,
        x: &[[T; N]],
        t: T,
        projection: Projection,
    ) -> Result<SparseHessian<T, N>> {
        check_matrix(&self.plan.grid, x, t)?;
        let h = self.pool.with(|ws| {
            executors().hessian(
                std::slice::from_ref(self),
                self.id,
                ws,
                x,
                t,
                projection,
                None,
                None,
            )
        });
        matrix_result(h.expect("a new matrix"), t)
    }

    /// `E_h` of potential `k` of the workspace's potentials.
    fn energy_of(&self, x: &[[T; N]], t: T, ws: &mut Parts<'_, T, M, N>, k: usize) -> T {
        let (plan, kernels) = (&self.plan, &*self.kernels.inner);
        let chunk_rows = plan.layout.chunk_rows();
        ws.row_energy
            .par_chunks_mut(ws.potentials)
            .with_min_len(chunk_rows)
            .enumerate()
            .for_each(|(r, e)| {
                e[k] = plan.density_rows(kernels, x, t, r..r + 1);
            });
        ws.energy(k, plan.volume)
    }

    /// `-∇E_h` into `force` (overwriting or adding), and `E_h` where `sum` asks for it, of
    /// potential `k` of the workspace's potentials; with `check`, whether the force written
    /// is finite (checked row by row in the walk, see [`walk_chunk`]; `true` without it).
    #[allow(clippy::too_many_arguments)]
    fn force_of(
        &self,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        write: ForceWrite,
        check: bool,
        ws: &mut Parts<'_, T, M, N>,
        k: usize,
        sum: EnergySum,
    ) -> (Option<T>, bool) {
        let (plan, kernels) = (&self.plan, &*self.kernels.inner);
        let chunk_rows = plan.layout.chunk_rows();
        let (potentials, workers) = (ws.potentials, ws.workers);
        let finite = force
            .par_chunks_mut(chunk_rows * plan.layout.row_len)
            .zip(ws.row_energy.par_chunks_mut(chunk_rows * potentials))
            .enumerate()
            .map(|(c, (f, rows))| {
                let own = plan.own_rows(c, chunk_rows);
                let energy = RowEnergy {
                    rows,
                    first_row: own.start,
                    potentials,
                    potential: k,
                    sum,
                };
                workers.with(|worker| {
                    let scratch = &mut worker.scratch[k];
                    plan.chunk_force(kernels, x, t, own, f, write, check, scratch, energy)
                })
            })
            // Every chunk runs: `&` does not stop at the first non-finite one.
            .reduce(|| true, |a, b| a & b);
        let energy = (sum == EnergySum::Summed).then(|| ws.energy(k, plan.volume));
        (energy, finite)
    }
}

/// The highest order of the slots `terms` read (0 for values, 1 for first derivatives, 2 for
/// second).
pub(crate) fn slot_order(terms: &[crate::potential::TermInfo]) -> u32 {
    let order = |slot: &Slot| match slot {
        Slot::Value => 0,
        Slot::D1(_) => 1,
        Slot::D2(..) => 2,
    };
    let reads = terms.iter().flat_map(|t| t.reads.iter());
    reads.map(order).max().unwrap_or(0)
}

/// Checks a per-node position array: the right length, finite at every node in Q.
pub(crate) fn check_positions<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    rest: &[[T; N]],
) -> Result<()> {
    if rest.len() != grid.len() {
        return Err(Error::RestShapeLength {
            expected: grid.len(),
            got: rest.len(),
        });
    }
    match grid.first_non_finite(rest) {
        Some((node, component)) => Err(Error::NonFiniteRestShape { node, component }),
        None => Ok(()),
    }
}

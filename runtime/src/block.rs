//! The batched side of the contract: block kernels, which run one term at a block of sites
//! at once on coordinate-major rows, and the type-erased kernels a discretisation calls.
//!
//! `potential!` implements [`BlockKernels`] for every potential it generates, for speed; a
//! person implementing [`Potential`] by hand needs none of this (the pointwise methods are
//! the whole contract), which is why the module is hidden from the documentation. What a
//! discretisation holds of a potential is its [`Kernels`]: the potential behind one dynamic
//! call per block of sites, so that the assembly is compiled once per scalar and dimensions,
//! not once per potential.

use crate::jet::{Flux, Jet};
use crate::kernel::{flux_buffer_to_rows, flux_rows_to_buffer, sum_in_lanes, RowSlots};
use crate::potential::{Potential, SlotSource};
use crate::real::Real;

/// How a block kernel stores a flux: [`Overwrite`] or [`Accumulate`].
pub trait FluxWrite {
    /// Whether the flux rows are written (`=`) rather than added to (`+=`); what they held is
    /// then never read.
    const FRESH: bool;
}

/// The flux rows are written, whatever they held: a discretisation whose first evaluation at
/// a site writes a slot need not clear its rows first. A fresh row holds the sum of the
/// site's terms alone, so where that is a zero its sign may differ from
/// [`Potential::term_flux`]'s, which adds to `+0`.
pub struct Overwrite;

/// The fluxes are added to what the rows hold, as [`Potential::term_flux`] adds into a
/// [`Flux`].
pub struct Accumulate;

impl FluxWrite for Overwrite {
    const FRESH: bool = true;
}

impl FluxWrite for Accumulate {
    const FRESH: bool = false;
}

/// Whether a block kernel writes each site's density: [`WithDensities`] or
/// [`NoDensities`].
pub trait SiteDensities {
    /// Whether `densities` is written; otherwise it is never touched and may be empty.
    const WRITTEN: bool;
}

/// Each site's density written to `densities`, for a caller that sums the energy.
pub struct WithDensities;

/// No densities: for a caller that needs the force alone (an explicit step), which then
/// pays for no density arithmetic. The fluxes are the same, bit for bit.
pub struct NoDensities;

impl SiteDensities for WithDensities {
    const WRITTEN: bool = true;
}

impl SiteDensities for NoDensities {
    const WRITTEN: bool = false;
}

/// How a term of two reads stores its two fluxes: [`Separate`] or [`SumAndDifference`].
pub trait FacePairing {
    /// Whether read 0's rows take the sum and read 1's the difference.
    const PAIRED: bool;
}

/// Each read's fluxes in its own rows.
pub struct Separate;

/// For terms of exactly two reads (a face's two slots): the rows of read 0 take the sum
/// `u + v` of the two reads' fluxes and those of read 1 their difference `u − v`, so that a
/// discretisation whose stencils give a face's corners `±u ± v` reads one row a corner
/// instead of two. A term of other reads panics.
pub struct SumAndDifference;

impl FacePairing for Separate {
    const PAIRED: bool = false;
}

impl FacePairing for SumAndDifference {
    const PAIRED: bool = true;
}

/// One block kernel call: one term, one assignment of its outer sum indices, `sites` sites.
pub struct BlockCall<'c, T, S> {
    pub term: usize,
    /// The assignment of the term's outer sum indices (`index.len()` is its `outer`).
    pub index: &'c [usize],
    /// Read `k` of the term (in [`crate::TermInfo::reads`] order, resolved with `index`):
    /// `reads.rows(k, sites)`.
    pub reads: &'c S,
    /// The rows [`BlockKernels::term_rest_block`] wrote for the same term, index and sites.
    pub cache: &'c [&'c [T]],
    /// The flux rows, in one buffer: component `c` of read `k`'s flux is
    /// `flux[flux_at[k * N + c]..][..sites]`, the rows disjoint. One buffer rather than a
    /// slice of rows, so that the optimiser knows the kernel's stores alias none of its loads.
    pub flux: &'c mut [T],
    pub flux_at: &'c [usize],
    /// Read `k`'s fluxes come out times `flux_scale[k]`: the kernel multiplies the scalar
    /// factor of each contribution (`s` of `s · v`), one multiplication a site, so that a
    /// discretisation folds its transposed stencil's weight into the flux. A scale of 1
    /// gives the fluxes unchanged, bit for bit.
    pub flux_scale: &'c [T],
    /// Each site's density, written whatever it held (at least `sites` long) where the
    /// kernel writes densities ([`SiteDensities`]; untouched otherwise): a discretisation
    /// keeps one such row and sums the sites in the groups it needs.
    pub densities: &'c mut [T],
    pub sites: usize,
}

/// Block kernels of a potential: [`Potential::term_flux`] and the rest shape's part of a
/// term, at a block of sites at once. Implemented by `potential!`.
///
/// Whether a method answers `Some` depends only on `term` (never on the data or `sites`), so
/// a caller may ask once with `sites = 0`; [`BlockKernels::term_rest_block`] and
/// [`BlockKernels::term_flux_block`] answer `Some` for the same terms. Terms that read `q`
/// or `t`, or hold sums inside their body, are never offered. Each site's fluxes equal
/// [`Potential::term_flux`]'s bit for bit, so a discretisation may mix the two freely.
pub trait BlockKernels<T: Real, const M: usize, const N: usize>: Potential<T, M, N> {
    /// The values of a term's *rest cache* (see [`crate::TermInfo::cache_scalars`]) at
    /// `sites` sites.
    ///
    /// Rows are coordinate-major: `rest[k * N + c]` holds component `c` of the rest slot
    /// `terms()[term].rest_reads[k]` (resolved with `index`). `cache` has
    /// [`crate::TermInfo::cache_rows`]`(N)` rows and is **overwritten**: first the cached
    /// scalars, one row each, then the cached vectors, `N` rows each. A discretisation calls
    /// this once per rest shape.
    fn term_rest_block(
        &self,
        term: usize,
        index: &[usize],
        rest: &[&[T]],
        cache: &mut [&mut [T]],
        sites: usize,
    ) -> Option<()>;

    /// The fluxes of one term at a block of sites, its body slots read from any
    /// [`SlotSource`] (a discretisation passes one that forms each slot value from its
    /// stencil inside the kernel's site loop), written or added as `W` says, paired as `F`
    /// says, and each site's density written where `D` says. Generated potentials answer
    /// `None` for a term that reads a slot of an order `S` does not stand for
    /// ([`SlotSource::ORDERS`]), and have no code for the term there.
    fn term_flux_block<
        'a,
        S: SlotSource<'a, T, N>,
        W: FluxWrite,
        F: FacePairing,
        D: SiteDensities,
    >(
        &self,
        call: BlockCall<'_, T, S>,
    ) -> Option<()>;

    /// The linearised fluxes of one term at a block of sites
    /// ([`Potential::term_flux_linear`] there): the body slots from `call.reads`, the
    /// direction's slots (the same reads) from `dirs`, the rest cache as for
    /// [`BlockKernels::term_flux_block`] (one cache serves both). The fluxes are written or
    /// added to the rows as `W` says, times `flux_scale` as there, never paired; each site's
    /// first variation `⟨flux, δJ⟩` is written to `densities` where `D` says. Each site's
    /// fluxes equal [`Potential::term_flux_linear`]'s bit for bit (added to a zero `Flux`
    /// with `Overwrite`, up to the sign of a zero). `None` (the provided answer) where the
    /// potential has no such kernel for the term; a discretisation then runs it site by site.
    fn term_flux_linear_block<'a, S: SlotSource<'a, T, N>, W: FluxWrite, D: SiteDensities>(
        &self,
        call: BlockCall<'_, T, S>,
        dirs: &S,
    ) -> Option<()> {
        let _ = (call, dirs);
        None
    }
}

/// [`BlockKernels::term_flux_block`] on separate coordinate-major rows of slot values,
/// adding unscaled fluxes into separate rows, and the densities summed
/// ([`sum_in_lanes`]): the simplest form, for tests and measurements of one kernel.
///
/// `reads[k * N + c]` holds component `c` of read `k`; `flux[k * N + c]` receives its flux.
pub fn flux_block<T: Real, const M: usize, const N: usize, P: BlockKernels<T, M, N>>(
    potential: &P,
    term: usize,
    index: &[usize],
    reads: &[&[T]],
    cache: &[&[T]],
    flux: &mut [&mut [T]],
    sites: usize,
) -> Option<T> {
    // A ragged `reads` is reported by the kernel's check of its rows.
    let ones = vec![T::ONE; reads.len() / N.max(1)];
    let source = RowSlots::new(reads);
    let mut densities = vec![T::ZERO; sites];
    let (mut buffer, at) = flux_rows_to_buffer(flux, sites);
    let call = BlockCall {
        term,
        index,
        reads: &source,
        cache,
        flux: &mut buffer,
        flux_at: &at,
        flux_scale: &ones,
        densities: &mut densities,
        sites,
    };
    let done = potential.term_flux_block::<_, Accumulate, Separate, WithDensities>(call);
    flux_buffer_to_rows(&buffer, flux, sites);
    done.map(|()| sum_in_lanes(&densities))
}

/// A potential as a discretisation calls it: its pointwise methods, and its block kernels
/// where it has them, behind one dynamic call per block of sites.
pub struct Kernels<T: Real, const M: usize, const N: usize> {
    pub(crate) inner: Box<dyn crate::assemble::ErasedKernels<T, M, N>>,
}

impl<T: Real, const M: usize, const N: usize> Kernels<T, M, N> {
    /// A potential run through its pointwise methods only.
    pub fn pointwise<P: Potential<T, M, N> + 'static>(potential: P) -> Self {
        Self {
            inner: Box::new(crate::assemble::Pointwise(potential)),
        }
    }

    /// A potential with block kernels.
    pub fn blocked<P: BlockKernels<T, M, N> + 'static>(potential: P) -> Self {
        Self {
            inner: Box::new(crate::assemble::Blocked::new(potential)),
        }
    }

    /// The potential itself.
    pub fn potential(&self) -> &dyn Potential<T, M, N> {
        self.inner.potential()
    }
}

/// What a block of sites of a kind that runs site by site needs: every site's jet and rest
/// jet, and its flux to add into.
pub(crate) struct SiteBlock<'b, T: Real, const M: usize, const N: usize> {
    pub(crate) jets: &'b [Jet<T, M, N>],
    pub(crate) rests: &'b [Jet<T, M, N>],
    pub(crate) fluxes: &'b mut [Flux<T, M, N>],
}

//! A potential behind one dynamic call per block of sites ([`crate::block::Kernels`]): the
//! object-safe face the assembly calls, one method per slot source a block kernel is given,
//! so that everything around the kernels is compiled once per scalar and dimensions; and the
//! run-time choice of the vector instructions the block kernels run on ([`VectorWidth`]).

// Calling a kernel compiled with `#[target_feature]` is unsafe: this module does it only at a
// width `VectorWidth::supported` granted, which the CPU has reported it runs.
#![allow(unsafe_code)]

use super::*;
use crate::block::{
    Accumulate, BlockCall, BlockKernels, NoDensities, Overwrite, Separate, SiteBlock,
    SumAndDifference, WithDensities,
};
use crate::vector_width::VectorWidth;

/// A potential with block kernels ([`crate::block::Kernels::blocked`]), run at `width`
/// (never wider than the CPU runs: only [`Blocked::new`] and [`ErasedKernels::set_width`]
/// set it, both through [`VectorWidth::supported`]).
pub(crate) struct Blocked<P> {
    potential: P,
    width: VectorWidth,
}

impl<P> Blocked<P> {
    pub(crate) fn new(potential: P) -> Self {
        Self {
            potential,
            width: VectorWidth::Widest.supported(),
        }
    }
}

/// A potential run through its pointwise methods only ([`crate::block::Kernels::pointwise`]).
pub(crate) struct Pointwise<P>(pub(crate) P);

/// The methods every kernels object has, whatever its slot sources.
macro_rules! erased_kernels {
    ($($method:ident: $source:ty, $pairing:ty;)*) => {
        /// What the assembly calls of a potential. A block call answers as
        /// [`BlockKernels::term_flux_block`] (`fresh` picks [`Overwrite`] over
        /// [`Accumulate`], `densities` [`WithDensities`] over [`NoDensities`]), `None` where
        /// the potential has no block kernels.
        pub(crate) trait ErasedKernels<T: Real, const M: usize, const N: usize>: Send + Sync {
            fn potential(&self) -> &dyn Potential<T, M, N>;
            /// The vector width the block kernels run at ([`VectorWidth::Portable`] where there
            /// are none).
            fn width(&self) -> VectorWidth;
            /// Runs the block kernels at `width` where the CPU runs it (otherwise the widest
            /// narrower one); returns the width in effect.
            fn set_width(&mut self, width: VectorWidth) -> VectorWidth;
            /// [`BlockKernels::term_rest_block`].
            fn rest_block(
                &self,
                term: usize,
                index: &[usize],
                rest: &[&[T]],
                cache: &mut [&mut [T]],
                sites: usize,
            ) -> Option<()>;
            /// [`Potential::term_flux`] of one term at every site of a block, the densities
            /// added to `density` in site order.
            fn flux_sites(&self, term: usize, index: &[usize], block: SiteBlock<'_, T, M, N>, density: &mut T);
            $(
                fn $method<'a>(&self, call: BlockCall<'_, T, $source>, fresh: bool, densities: bool) -> Option<()>;
            )*
            /// [`BlockKernels::term_flux_linear_block`] on rows of slot values, no first
            /// variations written (`H v` needs none); `fresh` picks [`Overwrite`] over
            /// [`Accumulate`].
            fn linear_values<'a>(&self, call: BlockCall<'_, T, ValueRows<'a, T>>, dirs: &ValueRows<'a, T>, fresh: bool) -> Option<()>;
        }

        impl<T: Real, const M: usize, const N: usize, P: BlockKernels<T, M, N>> ErasedKernels<T, M, N>
            for Blocked<P>
        {
            fn potential(&self) -> &dyn Potential<T, M, N> {
                &self.potential
            }

            fn width(&self) -> VectorWidth {
                self.width
            }

            fn set_width(&mut self, width: VectorWidth) -> VectorWidth {
                self.width = width.supported();
                self.width
            }

            fn rest_block(
                &self,
                term: usize,
                index: &[usize],
                rest: &[&[T]],
                cache: &mut [&mut [T]],
                sites: usize,
            ) -> Option<()> {
                self.potential.term_rest_block(term, index, rest, cache, sites)
            }

            fn flux_sites(&self, term: usize, index: &[usize], block: SiteBlock<'_, T, M, N>, density: &mut T) {
                flux_sites(&self.potential, term, index, block, density)
            }

            fn linear_values<'a>(&self, call: BlockCall<'_, T, ValueRows<'a, T>>, dirs: &ValueRows<'a, T>, fresh: bool) -> Option<()> {
                let (p, width) = (&self.potential, self.width);
                match fresh {
                    true => linear_at::<_, _, _, _, Overwrite>(p, width, call, dirs),
                    false => linear_at::<_, _, _, _, Accumulate>(p, width, call, dirs),
                }
            }

            $(
                fn $method<'a>(&self, call: BlockCall<'_, T, $source>, fresh: bool, densities: bool) -> Option<()> {
                    let (p, width) = (&self.potential, self.width);
                    match (fresh, densities) {
                        (true, true) => flux_at::<_, _, _, _, _, Overwrite, $pairing, WithDensities>(p, width, call),
                        (false, true) => flux_at::<_, _, _, _, _, Accumulate, $pairing, WithDensities>(p, width, call),
                        (true, false) => flux_at::<_, _, _, _, _, Overwrite, $pairing, NoDensities>(p, width, call),
                        (false, false) => flux_at::<_, _, _, _, _, Accumulate, $pairing, NoDensities>(p, width, call),
                    }
                }
            )*
        }

        impl<T: Real, const M: usize, const N: usize, P: Potential<T, M, N>> ErasedKernels<T, M, N>
            for Pointwise<P>
        {
            fn potential(&self) -> &dyn Potential<T, M, N> {
                &self.0
            }

            fn width(&self) -> VectorWidth {
                VectorWidth::Portable
            }

            fn set_width(&mut self, _: VectorWidth) -> VectorWidth {
                VectorWidth::Portable
            }

            fn rest_block(
                &self,
                _: usize,
                _: &[usize],
                _: &[&[T]],
                _: &mut [&mut [T]],
                _: usize,
            ) -> Option<()> {
                None
            }

            fn flux_sites(&self, term: usize, index: &[usize], block: SiteBlock<'_, T, M, N>, density: &mut T) {
                flux_sites(&self.0, term, index, block, density)
            }

            $(
                fn $method<'a>(&self, _: BlockCall<'_, T, $source>, _: bool, _: bool) -> Option<()> {
                    None
                }
            )*

            fn linear_values<'a>(&self, _: BlockCall<'_, T, ValueRows<'a, T>>, _: &ValueRows<'a, T>, _: bool) -> Option<()> {
                None
            }
        }

        $(
            impl<'a, T: Real, const N: usize> KernelSource<'a, T, N> for $source {
                #[inline(always)]
                fn call<const M: usize>(
                    kernels: &dyn ErasedKernels<T, M, N>,
                    call: BlockCall<'_, T, Self>,
                    fresh: bool,
                    densities: bool,
                ) -> Option<()> {
                    kernels.$method(call, fresh, densities)
                }
            }
        )*
    };
}

erased_kernels! {
    values: ValueRows<'a, T>, Separate;
    signed_1_1: SignedSlots<'a, T, N, 1, 1>, Separate;
    signed_1_0: SignedSlots<'a, T, N, 1, 0>, Separate;
    signed_2_0: SignedSlots<'a, T, N, 2, 0>, Separate;
    signed_2_2: SignedSlots<'a, T, N, 2, 2>, Separate;
    centred: CentredSlots<'a, T, N>, Separate;
    corners: CornerSlots<'a, T, N>, SumAndDifference;
}

/// A slot source the assembly gives block kernels: which method of [`ErasedKernels`] takes
/// it. Corners are always stored paired ([`SumAndDifference`]).
pub(super) trait KernelSource<'a, T: Real, const N: usize>:
    SlotSource<'a, T, N> + Sized
{
    fn call<const M: usize>(
        kernels: &dyn ErasedKernels<T, M, N>,
        call: BlockCall<'_, T, Self>,
        fresh: bool,
        densities: bool,
    ) -> Option<()>;
}

/// The site-by-site loop, term and index invariant in it, monomorphised for the potential.
#[inline(always)]
fn flux_sites<T: Real, const M: usize, const N: usize, P: Potential<T, M, N>>(
    p: &P,
    term: usize,
    index: &[usize],
    block: SiteBlock<'_, T, M, N>,
    density: &mut T,
) {
    let SiteBlock {
        jets,
        rests,
        fluxes,
    } = block;
    for ((jet, rest), flux) in jets.iter().zip(rests).zip(fluxes.iter_mut()) {
        *density += p.term_flux(term, index, jet, rest, flux);
    }
}

/// [`BlockKernels::term_flux_block`] at `width`.
#[inline(always)]
fn flux_at<'a, T, const M: usize, const N: usize, P, S, W, F, D>(
    p: &P,
    width: VectorWidth,
    call: BlockCall<'_, T, S>,
) -> Option<()>
where
    T: Real,
    P: BlockKernels<T, M, N>,
    S: SlotSource<'a, T, N>,
    W: crate::block::FluxWrite,
    F: crate::block::FacePairing,
    D: crate::block::SiteDensities,
{
    match width {
        // SAFETY: `width` is one the CPU runs (see `Blocked`).
        #[cfg(target_arch = "x86_64")]
        VectorWidth::Avx512 => unsafe { wide::flux_avx512::<T, M, N, P, S, W, F, D>(p, call) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        VectorWidth::Avx2 => unsafe { wide::flux_avx2::<T, M, N, P, S, W, F, D>(p, call) },
        _ => p.term_flux_block::<S, W, F, D>(call),
    }
}

/// [`BlockKernels::term_flux_linear_block`] at `width`, written as `W` says, no first
/// variations.
#[inline(always)]
fn linear_at<'a, T, const M: usize, const N: usize, P, W>(
    p: &P,
    width: VectorWidth,
    call: BlockCall<'_, T, ValueRows<'a, T>>,
    dirs: &ValueRows<'a, T>,
) -> Option<()>
where
    T: Real,
    P: BlockKernels<T, M, N>,
    W: crate::block::FluxWrite,
{
    match width {
        // SAFETY: `width` is one the CPU runs (see `Blocked`).
        #[cfg(target_arch = "x86_64")]
        VectorWidth::Avx512 => unsafe { wide::linear_avx512::<T, M, N, P, W>(p, call, dirs) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        VectorWidth::Avx2 => unsafe { wide::linear_avx2::<T, M, N, P, W>(p, call, dirs) },
        _ => p.term_flux_linear_block::<_, W, NoDensities>(call, dirs),
    }
}

/// The block kernels compiled for wider vectors: each function here is the kernel inlined
/// (generated kernels are `#[inline(always)]`) into a function with the target's features, so
/// the compiler vectorises its loops over sites with them.
#[cfg(target_arch = "x86_64")]
mod wide {
    use super::*;
    use crate::block::{FacePairing, FluxWrite, SiteDensities};

    macro_rules! wide_kernels {
        ($($flux:ident, $linear:ident: $features:literal;)*) => {$(
            #[target_feature(enable = $features)]
            pub(super) fn $flux<'a, T, const M: usize, const N: usize, P, S, W, F, D>(
                p: &P,
                call: BlockCall<'_, T, S>,
            ) -> Option<()>
            where
                T: Real,
                P: BlockKernels<T, M, N>,
                S: SlotSource<'a, T, N>,
                W: FluxWrite,
                F: FacePairing,
                D: SiteDensities,
            {
                p.term_flux_block::<S, W, F, D>(call)
            }

            #[target_feature(enable = $features)]
            pub(super) fn $linear<'a, T, const M: usize, const N: usize, P, W>(
                p: &P,
                call: BlockCall<'_, T, ValueRows<'a, T>>,
                dirs: &ValueRows<'a, T>,
            ) -> Option<()>
            where
                T: Real,
                P: BlockKernels<T, M, N>,
                W: FluxWrite,
            {
                p.term_flux_linear_block::<_, W, crate::block::NoDensities>(call, dirs)
            }
        )*};
    }

    wide_kernels! {
        flux_avx2, linear_avx2: "avx2";
        flux_avx512, linear_avx512: "avx512f";
    }
}

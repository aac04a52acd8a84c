//! A potential behind one dynamic call per block of sites ([`crate::block::Kernels`]): the
//! object-safe face the assembly calls, one method per slot source a block kernel is given,
//! so that everything around the kernels is compiled once per scalar and dimensions.

use super::*;
use crate::block::{
    Accumulate, BlockCall, BlockKernels, Overwrite, Separate, SiteBlock, SumAndDifference,
};

/// A potential with block kernels ([`crate::block::Kernels::blocked`]).
pub(crate) struct Blocked<P>(pub(crate) P);

/// A potential run through its pointwise methods only ([`crate::block::Kernels::pointwise`]).
pub(crate) struct Pointwise<P>(pub(crate) P);

/// The methods every kernels object has, whatever its slot sources.
macro_rules! erased_kernels {
    ($($method:ident: $source:ty, $pairing:ty;)*) => {
        /// What the assembly calls of a potential. A block call answers as
        /// [`BlockKernels::term_flux_block`] (`fresh` picks [`Overwrite`] over
        /// [`Accumulate`]), `None` where the potential has no block kernels.
        pub(crate) trait ErasedKernels<T: Real, const M: usize, const N: usize>: Send + Sync {
            fn potential(&self) -> &dyn Potential<T, M, N>;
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
                fn $method<'a>(&self, call: BlockCall<'_, T, $source>, fresh: bool) -> Option<()>;
            )*
            /// [`BlockKernels::term_flux_linear_block`] on rows of slot values.
            fn linear_values<'a>(&self, call: BlockCall<'_, T, ValueRows<'a, T>>, dirs: &ValueRows<'a, T>) -> Option<()>;
        }

        impl<T: Real, const M: usize, const N: usize, P: BlockKernels<T, M, N>> ErasedKernels<T, M, N>
            for Blocked<P>
        {
            fn potential(&self) -> &dyn Potential<T, M, N> {
                &self.0
            }

            fn rest_block(
                &self,
                term: usize,
                index: &[usize],
                rest: &[&[T]],
                cache: &mut [&mut [T]],
                sites: usize,
            ) -> Option<()> {
                self.0.term_rest_block(term, index, rest, cache, sites)
            }

            fn flux_sites(&self, term: usize, index: &[usize], block: SiteBlock<'_, T, M, N>, density: &mut T) {
                flux_sites(&self.0, term, index, block, density)
            }

            fn linear_values<'a>(&self, call: BlockCall<'_, T, ValueRows<'a, T>>, dirs: &ValueRows<'a, T>) -> Option<()> {
                self.0.term_flux_linear_block(call, dirs)
            }

            $(
                fn $method<'a>(&self, call: BlockCall<'_, T, $source>, fresh: bool) -> Option<()> {
                    if fresh {
                        self.0.term_flux_block::<_, Overwrite, $pairing>(call)
                    } else {
                        self.0.term_flux_block::<_, Accumulate, $pairing>(call)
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
                fn $method<'a>(&self, _: BlockCall<'_, T, $source>, _: bool) -> Option<()> {
                    None
                }
            )*

            fn linear_values<'a>(&self, _: BlockCall<'_, T, ValueRows<'a, T>>, _: &ValueRows<'a, T>) -> Option<()> {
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
                ) -> Option<()> {
                    kernels.$method(call, fresh)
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

//! The assembly's heavy operations behind one vtable per scalar and dimensions, compiled in
//! this crate for the common ones.
//!
//! Generic code is compiled again in every crate that uses it with new type arguments, and an
//! optimised build does not share those copies between crates. So without this boundary every
//! example, test and user crate would compile the whole assembly (plan, banded walk, gather,
//! second variation) again, and a user who edits one density would wait for all of it. With
//! it, a crate that uses a precompiled `(T, M, N)` reaches the assembly through a `'static`
//! vtable made here, and compiles only its potentials' kernels and thin wrappers; any other
//! `(T, M, N)` gets the same code compiled where it is used.
//!
//! The choice is made by a constant: in a crate that uses a precompiled `(T, M, N)`, the
//! generic branch is not compiled at all (the compiler drops branches on constants before it
//! collects what to compile).

use std::any::Any;

use super::*;

/// What an [`Assembly`] and a [`PotentialSet`] do that costs compile time: each method is the
/// function of the same name elsewhere in this module, called through this trait.
#[allow(clippy::too_many_arguments)]
pub(super) trait Executors<T: Real, const M: usize, const N: usize>: Sync {
    fn plan(
        &self,
        grid: &Grid<T, M>,
        kernels: &dyn ErasedKernels<T, M, N>,
        rest: &[[T; N]],
        quadrature: Quadrature,
    ) -> Result<Plan<T, M, N>>;

    fn set_rest(
        &self,
        plan: &mut Plan<T, M, N>,
        kernels: &dyn ErasedKernels<T, M, N>,
        rest: &[[T; N]],
    );

    fn energy(
        &self,
        assembly: &Assembly<T, M, N>,
        x: &[[T; N]],
        t: T,
        ws: &mut Parts<'_, T, M, N>,
        k: usize,
    ) -> T;

    fn force(
        &self,
        assembly: &Assembly<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        write: ForceWrite,
        check: bool,
        ws: &mut Parts<'_, T, M, N>,
        k: usize,
        sum: EnergySum,
    ) -> (Option<T>, bool);

    /// [`Plan::boundary_correction`] of every assembly, in order.
    fn boundary(
        &self,
        assemblies: &[Assembly<T, M, N>],
        x: &[[T; N]],
        t: T,
        force: Option<&mut [[T; N]]>,
    ) -> T;

    fn fused(&self, assemblies: &[Assembly<T, M, N>]) -> Option<Fused<T>>;

    fn fused_force(
        &self,
        fused: &Fused<T>,
        assemblies: &[Assembly<T, M, N>],
        ws: &mut Parts<'_, T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        sum: EnergySum,
        check: bool,
    ) -> (Option<T>, bool);

    fn hessian_vec(
        &self,
        assemblies: &[Assembly<T, M, N>],
        owner: u64,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        v: &[[T; N]],
        out: &mut [[T; N]],
        free: Free<'_>,
    ) -> bool;

    fn hessian(
        &self,
        assemblies: &[Assembly<T, M, N>],
        owner: u64,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        projection: Projection,
        free: Free<'_>,
        out: Option<&mut SparseHessian<T, N>>,
    ) -> Option<SparseHessian<T, N>>;
}

/// The executors compiled for `(T, M, N)` wherever they are named.
struct Compiled<T, const M: usize, const N: usize>(std::marker::PhantomData<T>);

impl<T, const M: usize, const N: usize> Compiled<T, M, N> {
    const NEW: Self = Self(std::marker::PhantomData);
}

impl<T: Real, const M: usize, const N: usize> Executors<T, M, N> for Compiled<T, M, N> {
    fn plan(
        &self,
        grid: &Grid<T, M>,
        kernels: &dyn ErasedKernels<T, M, N>,
        rest: &[[T; N]],
        quadrature: Quadrature,
    ) -> Result<Plan<T, M, N>> {
        let mut plan = Plan::new(grid, kernels, quadrature)?;
        plan.set_rest(kernels, rest);
        Ok(plan)
    }

    fn set_rest(
        &self,
        plan: &mut Plan<T, M, N>,
        kernels: &dyn ErasedKernels<T, M, N>,
        rest: &[[T; N]],
    ) {
        plan.set_rest(kernels, rest);
    }

    fn energy(
        &self,
        assembly: &Assembly<T, M, N>,
        x: &[[T; N]],
        t: T,
        ws: &mut Parts<'_, T, M, N>,
        k: usize,
    ) -> T {
        assembly.energy_of(x, t, ws, k)
    }

    fn force(
        &self,
        assembly: &Assembly<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        write: ForceWrite,
        check: bool,
        ws: &mut Parts<'_, T, M, N>,
        k: usize,
        sum: EnergySum,
    ) -> (Option<T>, bool) {
        assembly.force_of(x, t, force, write, check, ws, k, sum)
    }

    fn boundary(
        &self,
        assemblies: &[Assembly<T, M, N>],
        x: &[[T; N]],
        t: T,
        mut force: Option<&mut [[T; N]]>,
    ) -> T {
        let mut e = T::ZERO;
        for a in assemblies {
            e += a
                .plan
                .boundary_correction(&*a.kernels.inner, x, t, force.as_deref_mut());
        }
        e
    }

    fn fused(&self, assemblies: &[Assembly<T, M, N>]) -> Option<Fused<T>> {
        Fused::new(assemblies)
    }

    fn fused_force(
        &self,
        fused: &Fused<T>,
        assemblies: &[Assembly<T, M, N>],
        ws: &mut Parts<'_, T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        sum: EnergySum,
        check: bool,
    ) -> (Option<T>, bool) {
        fused.force(assemblies, ws, x, t, force, sum, check)
    }

    fn hessian_vec(
        &self,
        assemblies: &[Assembly<T, M, N>],
        owner: u64,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        v: &[[T; N]],
        out: &mut [[T; N]],
        free: Free<'_>,
    ) -> bool {
        hessian_vec(assemblies, owner, ws, x, t, v, out, free)
    }

    fn hessian(
        &self,
        assemblies: &[Assembly<T, M, N>],
        owner: u64,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        projection: Projection,
        free: Free<'_>,
        out: Option<&mut SparseHessian<T, N>>,
    ) -> Option<SparseHessian<T, N>> {
        hessian::hessian(assemblies, owner, ws, x, t, projection, free, out)
    }
}

/// Whether this crate compiles the executors of `(scalar of `bits` bits, m, n)`: the
/// dimensions of the examples, the tests and the usual bodies (curves in the plane and in
/// space, surfaces in R³ and R⁴, volumes), in f64, and the same surfaces in f32. Each entry
/// costs this crate's build some seconds and saves every crate that uses it as much.
const fn precompiled(bits: u32, m: usize, n: usize) -> bool {
    matches!(
        (bits, m, n),
        (64, 1, 2) | (64, 1, 3) | (64, 2, 3) | (64, 2, 4) | (64, 3, 3) | (32, 2, 3)
    )
}

macro_rules! precompiled_executors {
    ($(($t:ty, $m:literal, $n:literal)),* $(,)?) => {
        /// The vtable of a precompiled `(T, M, N)`, as `&'static dyn Executors<T, M, N>`
        /// behind `Any`, so that a generic caller can take it back at its own type.
        fn lookup(bits: u32, m: usize, n: usize) -> Option<&'static dyn Any> {
            $(
                if (bits, m, n) == (<$t>::PRECISION_BITS, $m, $n) {
                    static EXECUTORS: &dyn Executors<$t, $m, $n> = &Compiled::<$t, $m, $n>::NEW;
                    return Some(&EXECUTORS);
                }
            )*
            None
        }

        #[cfg(test)]
        #[test]
        fn every_listed_dimension_is_precompiled() {
            $(
                assert!(precompiled(<$t>::PRECISION_BITS, $m, $n));
                assert!(lookup(<$t>::PRECISION_BITS, $m, $n).is_some());
            )*
        }
    };
}

precompiled_executors!(
    (f64, 1, 2),
    (f64, 1, 3),
    (f64, 2, 3),
    (f64, 2, 4),
    (f64, 3, 3),
    (f32, 2, 3)
);

/// The executors of `(T, M, N)`: this crate's where it compiles them, otherwise compiled
/// by the caller's crate.
pub(super) fn executors<T: Real, const M: usize, const N: usize>() -> &'static dyn Executors<T, M, N>
{
    if const { precompiled(T::PRECISION_BITS, M, N) } {
        lookup(T::PRECISION_BITS, M, N)
            .and_then(|any| any.downcast_ref::<&'static dyn Executors<T, M, N>>())
            .copied()
            .expect("a precompiled (T, M, N) is in the lookup table")
    } else {
        &Compiled::<T, M, N>::NEW
    }
}

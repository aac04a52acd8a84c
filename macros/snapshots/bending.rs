/// Bending (eq. 12).
#[derive(Clone, Debug)]
#[allow(
    unused_variables,
    unused_mut,
    unused_parens,
    unused_braces,
    non_snake_case,
    clippy::all,
    clippy::pedantic,
    clippy::nursery
)]
pub struct Bending<T, const M: usize> {
    /// Bending stiffness along each axis.
    pub c: [T; M],
}
#[allow(
    unused_variables,
    unused_mut,
    unused_parens,
    unused_braces,
    non_snake_case,
    clippy::all,
    clippy::pedantic,
    clippy::nursery
)]
impl<T, const M: usize> Bending<T, M> {
    /// The density as declared.
    pub const DENSITY: &'static str = "sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2";
    /// The Euler–Lagrange operator `δE/δr` of the density.
    pub const EULER_LAGRANGE: &'static str = "δE/δr = Σ_j ∂_j∂_j { 2 c[j] (|∂_j∂_j r| − |∂_j∂_j s|) ∂_j∂_j r / |∂_j∂_j r| }";
    /// The Euler–Lagrange operator as LaTeX.
    pub const EULER_LAGRANGE_LATEX: &'static str = "\\frac{\\delta E}{\\delta r} = \\sum_{j} \\partial_{j}\\partial_{j} \\left\\{ \\frac{2 c_{j} \\left(\\lvert \\partial_{j}\\partial_{j} r \\rvert - \\lvert \\partial_{j}\\partial_{j} s \\rvert\\right) \\partial_{j}\\partial_{j} r}{\\lvert \\partial_{j}\\partial_{j} r \\rvert} \\right\\}";
    /// The linearised Euler–Lagrange operator (the Jacobi operator `δ²E`): the
    /// derivative of `δE/δr` along a direction `δr`.
    pub const LINEARISED_EULER_LAGRANGE: &'static str = "(δ²E/δr²) δr = Σ_j ∂_j∂_j { 2 c[j] (|∂_j∂_j r| − |∂_j∂_j s|) ∂_j∂_j δr / |∂_j∂_j r| + (2 c[j] <∂_j∂_j r, ∂_j∂_j δr> / |∂_j∂_j r| − 2 <∂_j∂_j r, ∂_j∂_j δr> c[j] (|∂_j∂_j r| − |∂_j∂_j s|) (1 / |∂_j∂_j r|)^2) ∂_j∂_j r / |∂_j∂_j r| }";
    /// The linearised Euler–Lagrange operator as LaTeX.
    pub const LINEARISED_EULER_LAGRANGE_LATEX: &'static str = "\\frac{\\delta^2 E}{\\delta r^2}\\,\\delta r = \\sum_{j} \\partial_{j}\\partial_{j} \\left\\{ \\frac{2 c_{j} \\left(\\lvert \\partial_{j}\\partial_{j} r \\rvert - \\lvert \\partial_{j}\\partial_{j} s \\rvert\\right) \\partial_{j}\\partial_{j} \\delta r}{\\lvert \\partial_{j}\\partial_{j} r \\rvert} + \\frac{\\left(\\frac{2 c_{j} \\langle \\partial_{j}\\partial_{j} r, \\partial_{j}\\partial_{j} \\delta r \\rangle}{\\lvert \\partial_{j}\\partial_{j} r \\rvert} - 2 \\langle \\partial_{j}\\partial_{j} r, \\partial_{j}\\partial_{j} \\delta r \\rangle c_{j} \\left(\\lvert \\partial_{j}\\partial_{j} r \\rvert - \\lvert \\partial_{j}\\partial_{j} s \\rvert\\right) \\left(\\frac{1}{\\lvert \\partial_{j}\\partial_{j} r \\rvert}\\right)^{2}\\right) \\partial_{j}\\partial_{j} r}{\\lvert \\partial_{j}\\partial_{j} r \\rvert} \\right\\}";
    /// The terms of the density.
    pub const TERMS: &'static [::frechet::TermInfo] = &[
        ::frechet::TermInfo {
            source: "sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2",
            outer: 1u8,
            inner: 0u8,
            constraints: &[],
            reads: &[
                ::frechet::Slot::D2(
                    ::frechet::Axis::Index(0u8),
                    ::frechet::Axis::Index(0u8),
                ),
            ],
            rest_reads: &[
                ::frechet::Slot::D2(
                    ::frechet::Axis::Index(0u8),
                    ::frechet::Axis::Index(0u8),
                ),
            ],
            uses_q: false,
            uses_t: false,
            cache_scalars: 1u8,
            cache_vectors: 0u8,
        },
    ];
    /// The potential with these coefficients, in declared order.
    #[allow(clippy::too_many_arguments)]
    pub fn new(c: [T; M]) -> Self {
        Self { c }
    }
}
#[allow(
    unused_variables,
    unused_mut,
    unused_parens,
    unused_braces,
    non_snake_case,
    clippy::all,
    clippy::pedantic,
    clippy::nursery
)]
impl<T: ::frechet::Real, const M: usize, const N: usize> ::frechet::Potential<T, M, N>
for Bending<T, M> {
    #[inline]
    fn name(&self) -> &'static str {
        "Bending"
    }
    #[inline]
    fn terms(&self) -> &'static [::frechet::TermInfo] {
        Self::TERMS
    }
    #[inline]
    fn term_density(
        &self,
        term: usize,
        index: &[usize],
        jet: &::frechet::Jet<T, M, N>,
        rest: &::frechet::Jet<T, M, N>,
    ) -> T {
        match term {
            0 => {
                let ix_j_0: usize = index[0];
                let x0: T = self.c[ix_j_0];
                let x1: [T; N] = jet.d2[ix_j_0][ix_j_0];
                let x2: T = ::frechet::kernel::norm(x1);
                let x3: [T; N] = rest.d2[ix_j_0][ix_j_0];
                let x4: T = ::frechet::kernel::norm(x3);
                let x5: T = x2 - x4;
                let x6: T = x5 * x5;
                let x7: T = x0 * x6;
                x7
            }
            _ => {
                ::core::panic!(
                    "potential `{}` has {} terms, but term {} was asked for", "Bending",
                    1usize, term
                )
            }
        }
    }
    #[inline]
    fn term_flux(
        &self,
        term: usize,
        index: &[usize],
        jet: &::frechet::Jet<T, M, N>,
        rest: &::frechet::Jet<T, M, N>,
        flux: &mut ::frechet::Flux<T, M, N>,
    ) -> T {
        match term {
            0 => {
                let ix_j_0: usize = index[0];
                let x0: T = self.c[ix_j_0];
                let x1: [T; N] = jet.d2[ix_j_0][ix_j_0];
                let x2: T = ::frechet::kernel::norm(x1);
                let x3: [T; N] = rest.d2[ix_j_0][ix_j_0];
                let x4: T = ::frechet::kernel::norm(x3);
                let x5: T = x2 - x4;
                let x6: T = x5 * x5;
                let x7: T = x0 * x6;
                ::frechet::kernel::axpy_unit(
                    &mut flux.d2[ix_j_0][ix_j_0],
                    ((T::TWO * x0) * x5),
                    x1,
                    x2,
                );
                x7
            }
            _ => {
                ::core::panic!(
                    "potential `{}` has {} terms, but term {} was asked for", "Bending",
                    1usize, term
                )
            }
        }
    }
    #[inline]
    fn term_flux_linear(
        &self,
        term: usize,
        index: &[usize],
        jet: &::frechet::Jet<T, M, N>,
        rest: &::frechet::Jet<T, M, N>,
        dir: &::frechet::Jet<T, M, N>,
        flux: &mut ::frechet::Flux<T, M, N>,
    ) -> T {
        match term {
            0 => {
                let ix_j_0: usize = index[0];
                let x0: T = self.c[ix_j_0];
                let x1: [T; N] = jet.d2[ix_j_0][ix_j_0];
                let x2: T = ::frechet::kernel::norm(x1);
                let x3: [T; N] = rest.d2[ix_j_0][ix_j_0];
                let x4: T = ::frechet::kernel::norm(x3);
                let x5: T = x2 - x4;
                let x6: T = x0 * x5;
                let x7: T = T::TWO * x6;
                let x8: [T; N] = ::frechet::kernel::scaled_unit(x7, x1, x2);
                let x9: [T; N] = dir.d2[ix_j_0][ix_j_0];
                let x10: T = ::frechet::kernel::dot(x8, x9);
                let x11: T = ::frechet::kernel::recip_or_zero(x2);
                ::frechet::kernel::axpy(
                    &mut flux.d2[ix_j_0][ix_j_0],
                    (((T::TWO * x0) * x5) * x11),
                    x9,
                );
                let x12: T = ::frechet::kernel::dot(x1, x9);
                let x13: T = x11 * x12;
                let x14: T = x0 * x13;
                let x15: T = T::TWO * x14;
                let x16: T = x11 * x11;
                let x17: T = x7 * x16;
                let x18: T = x12 * x17;
                let x19: T = x15 - x18;
                ::frechet::kernel::axpy_unit(&mut flux.d2[ix_j_0][ix_j_0], x19, x1, x2);
                x10
            }
            _ => {
                ::core::panic!(
                    "potential `{}` has {} terms, but term {} was asked for", "Bending",
                    1usize, term
                )
            }
        }
    }
    #[inline]
    fn term_hessian(
        &self,
        term: usize,
        index: &[usize],
        jet: &::frechet::Jet<T, M, N>,
        rest: &::frechet::Jet<T, M, N>,
        block: &mut [T],
    ) -> ::core::option::Option<()> {
        match term {
            0 => {
                let ix_j_0: usize = index[0];
                let x0: T = self.c[ix_j_0];
                let x1: [T; N] = jet.d2[ix_j_0][ix_j_0];
                let x2: [T; N] = rest.d2[ix_j_0][ix_j_0];
                let x3: T = ::frechet::kernel::norm(x2);
                ::frechet::kernel::norm_penalty_hessian(block, x0, x1, x3)
            }
            _ => ::core::option::Option::None,
        }
    }
    #[inline]
    fn term_hessian_projected(
        &self,
        term: usize,
        index: &[usize],
        jet: &::frechet::Jet<T, M, N>,
        rest: &::frechet::Jet<T, M, N>,
        block: &mut [T],
    ) -> ::core::option::Option<()> {
        match term {
            0 => {
                let ix_j_0: usize = index[0];
                let x0: T = self.c[ix_j_0];
                let x1: [T; N] = jet.d2[ix_j_0][ix_j_0];
                let x2: [T; N] = rest.d2[ix_j_0][ix_j_0];
                let x3: T = ::frechet::kernel::norm(x2);
                ::frechet::kernel::projected_norm_penalty_hessian(block, x0, x1, x3)
            }
            _ => ::core::option::Option::None,
        }
    }
    #[inline]
    fn __kernels(self) -> ::frechet::block::Kernels<T, M, N>
    where
        Self: ::core::marker::Sized + 'static,
    {
        ::frechet::block::Kernels::blocked(self)
    }
    #[inline]
    fn euler_lagrange(&self) -> &'static str {
        Self::EULER_LAGRANGE
    }
    #[inline]
    fn euler_lagrange_latex(&self) -> &'static str {
        Self::EULER_LAGRANGE_LATEX
    }
    #[inline]
    fn check_coefficients(
        &self,
    ) -> ::core::result::Result<(), ::frechet::CoefficientError> {
        for (a, v) in self.c.iter().enumerate() {
            let v: T = *v;
            if !(<T as ::frechet::Real>::is_finite(v) && v >= T::ZERO) {
                return ::core::result::Result::Err(::frechet::CoefficientError {
                    potential: "Bending",
                    name: "c",
                    at: ::std::format!("[{}]", a),
                    value: <T as ::frechet::Real>::to_f64(v),
                });
            }
        }
        ::core::result::Result::Ok(())
    }
}
#[allow(
    unused_variables,
    unused_mut,
    unused_parens,
    unused_braces,
    non_snake_case,
    clippy::all,
    clippy::pedantic,
    clippy::nursery
)]
impl<
    T: ::frechet::Real,
    const M: usize,
    const N: usize,
> ::frechet::block::BlockKernels<T, M, N> for Bending<T, M> {
    #[inline]
    fn term_rest_block(
        &self,
        term: usize,
        index: &[usize],
        rest: &[&[T]],
        cache: &mut [&mut [T]],
        sites: usize,
    ) -> ::core::option::Option<()> {
        match term {
            0 => {
                let ix_j_0: usize = index[0];
                if rest.len() != 1 * N {
                    ::frechet::kernel::wrong_row_count(0, "rest", 1 * N, rest.len());
                }
                if cache.len() != 1 + 0 * N {
                    ::frechet::kernel::wrong_row_count(
                        0,
                        "cache",
                        1 + 0 * N,
                        cache.len(),
                    );
                }
                let s0: [&[T]; N] = ::frechet::kernel::rows(rest, 0 * N, sites);
                let mut cache_rows = cache.iter_mut();
                let cs0: &mut [T] = ::frechet::kernel::take_row(&mut cache_rows, sites);
                for i in 0..sites {
                    let x0: [T; N] = ::core::array::from_fn(|c| s0[c][i]);
                    let x1: T = ::frechet::kernel::norm(x0);
                    cs0[i] = x1;
                }
                ::core::option::Option::Some(())
            }
            _ => {
                ::core::panic!(
                    "potential `{}` has {} terms, but term {} was asked for", "Bending",
                    1usize, term
                )
            }
        }
    }
    #[inline(always)]
    fn term_flux_block<
        'a,
        S: ::frechet::SlotSource<'a, T, N>,
        W: ::frechet::block::FluxWrite,
        F: ::frechet::block::FacePairing,
        D: ::frechet::block::SiteDensities,
    >(&self, call: ::frechet::block::BlockCall<'_, T, S>) -> ::core::option::Option<()> {
        let ::frechet::block::BlockCall {
            term,
            index,
            reads,
            cache,
            flux,
            flux_at,
            flux_scale,
            densities,
            sites,
        } = call;
        match term {
            0 => {
                let ix_j_0: usize = index[0];
                if !const {
                    <S as ::frechet::SlotSource<'a, T, N>>::ORDERS
                        .contains(::frechet::SlotOrders::of_reads(Self::TERMS[0].reads))
                } {
                    return ::core::option::Option::None;
                }
                if F::PAIRED {
                    ::frechet::kernel::unpaired_term(0, 1);
                }
                let given: usize = ::frechet::SlotSource::<'a, T, N>::row_count(reads);
                if given != 1 * N {
                    ::frechet::kernel::wrong_row_count(0, "reads", 1 * N, given);
                }
                if flux_at.len() != 1 * N {
                    ::frechet::kernel::wrong_row_count(
                        0,
                        "flux_at",
                        1 * N,
                        flux_at.len(),
                    );
                }
                if flux_scale.len() != 1 {
                    ::frechet::kernel::wrong_scale_count(0, 1, flux_scale.len());
                }
                if cache.len() != 1 + 0 * N {
                    ::frechet::kernel::wrong_row_count(
                        0,
                        "cache",
                        1 + 0 * N,
                        cache.len(),
                    );
                }
                let sc0: T = flux_scale[0];
                let r0 = ::frechet::SlotSource::<'a, T, N>::rows(reads, 0, sites);
                let cs0: &[T] = &cache[0][..sites];
                let f0: [usize; N] = ::frechet::kernel::flux_starts(
                    flux.len(),
                    flux_at,
                    0,
                    sites,
                );
                if D::WRITTEN && densities.len() < sites {
                    ::frechet::kernel::short_density_row(0, sites, densities.len());
                }
                let densities: &mut [T] = if D::WRITTEN {
                    &mut densities[..sites]
                } else {
                    &mut []
                };
                for i in 0..sites {
                    let x0: T = self.c[ix_j_0];
                    let x1: [T; N] = ::frechet::SlotRows::<T, N>::at(&r0, i);
                    let x2: T = ::frechet::kernel::norm(x1);
                    let x3: T = cs0[i];
                    let x4: T = x2 - x3;
                    let x5: T = x4 * x4;
                    let x6: T = x0 * x5;
                    let mut a0: [T; N] = if W::FRESH || F::PAIRED {
                        [-T::ZERO; N]
                    } else {
                        ::core::array::from_fn(|c| flux[f0[c] + i])
                    };
                    ::frechet::kernel::axpy_unit(
                        &mut a0,
                        (((sc0 * T::TWO) * x0) * x4),
                        x1,
                        x2,
                    );
                    for c in 0..N {
                        flux[f0[c] + i] = a0[c];
                    }
                    if D::WRITTEN {
                        densities[i] = x6;
                    }
                }
                ::core::option::Option::Some(())
            }
            _ => {
                ::core::panic!(
                    "potential `{}` has {} terms, but term {} was asked for", "Bending",
                    1usize, term
                )
            }
        }
    }
    #[inline(always)]
    fn term_flux_linear_block<
        'a,
        S: ::frechet::SlotSource<'a, T, N>,
        W: ::frechet::block::FluxWrite,
        D: ::frechet::block::SiteDensities,
    >(
        &self,
        call: ::frechet::block::BlockCall<'_, T, S>,
        dirs: &S,
    ) -> ::core::option::Option<()> {
        let ::frechet::block::BlockCall {
            term,
            index,
            reads,
            cache,
            flux,
            flux_at,
            flux_scale,
            densities,
            sites,
        } = call;
        match term {
            0 => {
                let ix_j_0: usize = index[0];
                if !const {
                    <S as ::frechet::SlotSource<'a, T, N>>::ORDERS
                        .contains(::frechet::SlotOrders::of_reads(Self::TERMS[0].reads))
                } {
                    return ::core::option::Option::None;
                }
                let given: usize = ::frechet::SlotSource::<'a, T, N>::row_count(reads);
                if given != 1 * N {
                    ::frechet::kernel::wrong_row_count(0, "reads", 1 * N, given);
                }
                if flux_at.len() != 1 * N {
                    ::frechet::kernel::wrong_row_count(
                        0,
                        "flux_at",
                        1 * N,
                        flux_at.len(),
                    );
                }
                if flux_scale.len() != 1 {
                    ::frechet::kernel::wrong_scale_count(0, 1, flux_scale.len());
                }
                if cache.len() != 1 + 0 * N {
                    ::frechet::kernel::wrong_row_count(
                        0,
                        "cache",
                        1 + 0 * N,
                        cache.len(),
                    );
                }
                let sc0: T = flux_scale[0];
                let r0 = ::frechet::SlotSource::<'a, T, N>::rows(reads, 0, sites);
                let given: usize = ::frechet::SlotSource::<'a, T, N>::row_count(dirs);
                if given != 1 * N {
                    ::frechet::kernel::wrong_row_count(0, "dirs", 1 * N, given);
                }
                let d0 = ::frechet::SlotSource::<'a, T, N>::rows(dirs, 0, sites);
                let cs0: &[T] = &cache[0][..sites];
                let f0: [usize; N] = ::frechet::kernel::flux_starts(
                    flux.len(),
                    flux_at,
                    0,
                    sites,
                );
                if D::WRITTEN && densities.len() < sites {
                    ::frechet::kernel::short_density_row(0, sites, densities.len());
                }
                let densities: &mut [T] = if D::WRITTEN {
                    &mut densities[..sites]
                } else {
                    &mut []
                };
                for i in 0..sites {
                    let x0: T = self.c[ix_j_0];
                    let x1: [T; N] = ::frechet::SlotRows::<T, N>::at(&r0, i);
                    let x2: T = ::frechet::kernel::norm(x1);
                    let x3: T = cs0[i];
                    let x4: T = x2 - x3;
                    let x5: T = x0 * x4;
                    let x6: T = T::TWO * x5;
                    let x7: [T; N] = ::frechet::kernel::scaled_unit(x6, x1, x2);
                    let x8: [T; N] = ::frechet::SlotRows::<T, N>::at(&d0, i);
                    let x9: T = ::frechet::kernel::dot(x7, x8);
                    let mut a0: [T; N] = if W::FRESH {
                        [-T::ZERO; N]
                    } else {
                        ::core::array::from_fn(|c| flux[f0[c] + i])
                    };
                    let x10: T = ::frechet::kernel::recip_or_zero(x2);
                    ::frechet::kernel::axpy(
                        &mut a0,
                        ((((sc0 * T::TWO) * x0) * x4) * x10),
                        x8,
                    );
                    let x11: T = ::frechet::kernel::dot(x1, x8);
                    let x12: T = x10 * x11;
                    let x13: T = x0 * x12;
                    let x14: T = T::TWO * x13;
                    let x15: T = x10 * x10;
                    let x16: T = x6 * x15;
                    let x17: T = x11 * x16;
                    let x18: T = x14 - x17;
                    ::frechet::kernel::axpy_unit(&mut a0, sc0 * x18, x1, x2);
                    for c in 0..N {
                        flux[f0[c] + i] = a0[c];
                    }
                    if D::WRITTEN {
                        densities[i] = x9;
                    }
                }
                ::core::option::Option::Some(())
            }
            _ => {
                ::core::panic!(
                    "potential `{}` has {} terms, but term {} was asked for", "Bending",
                    1usize, term
                )
            }
        }
    }
}

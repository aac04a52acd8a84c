//! Which vector instructions the potentials' block kernels (and the gather's passes, and
//! `H v`'s) run on, chosen at run time.
//!
//! A default build targets the baseline of its architecture (SSE2 on x86-64), whatever the
//! machine it runs on. The generated block kernels are straight loops over sites that the
//! compiler vectorises, so the assembly compiles each of them again with AVX2 and with
//! AVX-512 enabled (`assemble/kernels.rs`) and picks one per potential when the model is set
//! up, from what the CPU reports. The kernels never fuse a multiply and an add (Rust does not
//! contract them) and never reorder a sum, so every width computes the same operations on the
//! same values: forces, energies and `H v` are bitwise the same on every path.

/// The vector instructions a potential's block kernels run on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum VectorWidth {
    /// The architecture's baseline (what a default build targets).
    Portable,
    /// AVX2 (256-bit vectors), on x86-64 CPUs that have it.
    Avx2,
    /// AVX-512 (512-bit vectors), on x86-64 CPUs that have it.
    Avx512,
    /// The widest this CPU runs (the default).
    #[default]
    Widest,
}

impl VectorWidth {
    /// The widest width this CPU runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return VectorWidth::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return VectorWidth::Avx2;
            }
        }
        VectorWidth::Portable
    }

    /// The width kernels run at when asked for `self`: `self` where the CPU runs it, otherwise
    /// the widest narrower one it does ([`VectorWidth::Widest`]: [`VectorWidth::detect`]).
    pub fn supported(self) -> Self {
        self.min(Self::detect())
    }
}

//! Linear solves of the systems implicit steps and statics meet: `(D + H) Δ = b` on the free
//! nodes, with `D` a non-negative diagonal (mass over step squared, and damping) and `H` the
//! assembled, projected second variation of the internal energy.
//!
//! - [`system`]: the system over the free unknowns only (pinned nodes and nodes outside Q
//!   eliminated), as a scalar sparse matrix;
//! - [`cg`]: preconditioned conjugate gradients, block-Jacobi with `N × N` blocks;
//! - [`cholesky`]: a sparse direct `L Lᵀ` factorisation (faer's, supernodal, with a
//!   fill-reducing ordering), its symbolic analysis done once per pattern, in `f64` or in
//!   `f32` refined in `f64`.
//!
//! All solve to `f64` accuracy whatever the model's scalar: the systems are small next to the
//! energies, and a step in `f32` then loses no accuracy to its solves.

pub mod cg;
pub mod cholesky;
pub mod system;

pub use system::FreeSystem;

/// How a linear system is solved.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum LinearSolver {
    /// [`LinearSolver::Cholesky`] below [`AUTO_MIXED_FROM`] unknowns,
    /// [`LinearSolver::MixedCholesky`] (with [`MIXED_DEFAULT`]'s tolerance) from there up to
    /// [`AUTO_DIRECT_LIMIT`], conjugate gradients (with [`CG_DEFAULT`]'s settings) beyond.
    #[default]
    Auto,
    /// Preconditioned conjugate gradients to a relative residual, at most `max_iterations`.
    ConjugateGradient {
        relative_tolerance: f64,
        max_iterations: usize,
    },
    /// Sparse direct Cholesky in `f64`: exact to rounding.
    Cholesky,
    /// Sparse direct Cholesky in `f32`, its solution refined in `f64` (residuals in `f64`,
    /// corrections by the `f32` factor) until `|b − A x| ≤ relative_tolerance |b|`; where the
    /// `f32` factorisation fails or its refinement stalls, an `f64` factorisation instead.
    /// The factorisation is most of an implicit step's time, and in `f32` it takes about half
    /// of it; a system is positive definite where `f64` finds it so, as with
    /// [`LinearSolver::Cholesky`].
    MixedCholesky { relative_tolerance: f64 },
}

/// Up to this many unknowns [`LinearSolver::Auto`] factorises: a direct solve of a grid's
/// system is then a few factorisations' worth of the step's time and exact to rounding.
pub const AUTO_DIRECT_LIMIT: usize = 100_000;

/// Conjugate gradients as [`LinearSolver::Auto`] runs them.
pub const CG_DEFAULT: LinearSolver = LinearSolver::ConjugateGradient {
    relative_tolerance: 1e-8,
    max_iterations: 2_000,
};

/// From this many unknowns [`LinearSolver::Auto`] factorises in `f32` and refines: below it a
/// factorisation is too small for `f32`'s wider arithmetic to pay for the refinement (a
/// cloth's system of 768 unknowns: 1.03× the `f64` solve's time, 3 072: 0.95×, 6 912: 0.77×).
pub const AUTO_MIXED_FROM: usize = 4096;

/// The mixed-precision Cholesky [`LinearSolver::Auto`] runs: solved as far as conjugate
/// gradients are by default, one or two refinements on a stiff cloth.
pub const MIXED_DEFAULT: LinearSolver = LinearSolver::MixedCholesky {
    relative_tolerance: 1e-8,
};

/// The precision a [`cholesky::Cholesky`] factorises in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FactorPrecision {
    /// `f64` throughout: the solution exact to the rounding of `f64`.
    Double,
    /// An `f32` factorisation, refined in `f64` until `|b − A x| ≤ relative_tolerance |b|`
    /// (an `f64` factorisation where that fails).
    Mixed { relative_tolerance: f64 },
}

impl LinearSolver {
    /// The precision of a direct solver's factorisations; `None` for conjugate gradients (and
    /// for [`LinearSolver::Auto`], which is resolved first).
    pub fn factor_precision(self) -> Option<FactorPrecision> {
        match self {
            LinearSolver::Cholesky => Some(FactorPrecision::Double),
            LinearSolver::MixedCholesky { relative_tolerance } => {
                Some(FactorPrecision::Mixed { relative_tolerance })
            }
            LinearSolver::Auto | LinearSolver::ConjugateGradient { .. } => None,
        }
    }

    /// The solver [`LinearSolver::Auto`] stands for at `unknowns` unknowns; others as they are.
    pub fn resolve(self, unknowns: usize) -> Self {
        match self {
            LinearSolver::Auto if unknowns < AUTO_MIXED_FROM => LinearSolver::Cholesky,
            LinearSolver::Auto if unknowns <= AUTO_DIRECT_LIMIT => MIXED_DEFAULT,
            LinearSolver::Auto => CG_DEFAULT,
            other => other,
        }
    }
}

/// The Euclidean norm.
fn norm(v: &[f64]) -> f64 {
    v.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// What a linear solve reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearReport {
    /// Conjugate-gradient iterations, or refinements of a mixed-precision Cholesky (0 for an
    /// `f64` factorisation).
    pub iterations: usize,
    /// `|b − A x| / |b|` where the solver measured it (conjugate gradients, a refined
    /// Cholesky), else 0.
    pub relative_residual: f64,
}

/// Why a linear solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// The matrix is not positive definite (a pivot of the factorisation, or a curvature of
    /// conjugate gradients, was not positive).
    #[error("the system matrix is not positive definite")]
    NotPositiveDefinite,
    /// Conjugate gradients did not reach the tolerance.
    #[error("conjugate gradients reached relative residual {relative_residual:e} after {iterations} iterations")]
    NotConverged {
        iterations: usize,
        relative_residual: f64,
    },
    /// The factorisation could not allocate or failed otherwise.
    #[error("the sparse factorisation failed: {0}")]
    Factorisation(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_picks_by_size_and_other_choices_stand() {
        let auto = LinearSolver::Auto;
        assert_eq!(auto.resolve(AUTO_MIXED_FROM - 1), LinearSolver::Cholesky);
        assert_eq!(auto.resolve(AUTO_MIXED_FROM), MIXED_DEFAULT);
        assert_eq!(auto.resolve(AUTO_DIRECT_LIMIT), MIXED_DEFAULT);
        assert_eq!(auto.resolve(AUTO_DIRECT_LIMIT + 1), CG_DEFAULT);
        for chosen in [LinearSolver::Cholesky, MIXED_DEFAULT, CG_DEFAULT] {
            assert_eq!(chosen.resolve(10), chosen);
            assert_eq!(chosen.resolve(10 * AUTO_DIRECT_LIMIT), chosen);
        }
    }
}

//! Forces and constraints from outside the body: gravity, velocity damping, pinned nodes.

use std::fmt;
use std::sync::Arc;

use crate::real::Real;

/// A prescribed path `x(q, t)` for pinned nodes.
pub type PinPath<T, const M: usize, const N: usize> =
    Arc<dyn Fn(&[T; M], T) -> [T; N] + Send + Sync>;

/// Which nodes a pin holds.
#[derive(Clone)]
pub enum PinSelection<T, const M: usize> {
    /// These node indices.
    Nodes(Vec<usize>),
    /// Every node of Q whose position `q` satisfies the predicate.
    Where(Arc<dyn Fn(&[T; M]) -> bool + Send + Sync>),
}

/// A group of pinned nodes: they keep their positions, or follow a prescribed path.
#[derive(Clone)]
pub struct Pin<T, const M: usize, const N: usize> {
    /// The nodes held.
    pub selection: PinSelection<T, M>,
    /// Where they are at time `t`; `None` keeps them where they are.
    pub path: Option<PinPath<T, M, N>>,
}

impl<T, const M: usize, const N: usize> fmt::Debug for Pin<T, M, N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sel = match &self.selection {
            PinSelection::Nodes(n) => format!("{} nodes", n.len()),
            PinSelection::Where(_) => "predicate".to_string(),
        };
        f.debug_struct("Pin")
            .field("selection", &sel)
            .field("path", &self.path.is_some())
            .finish()
    }
}

/// The external loads of a model: a constant gravitational acceleration and linear velocity
/// damping, both per unit mass, so they act on every free node in proportion to its mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Loads<T, const N: usize> {
    /// Acceleration `g` in R^N (the force on a node is `m g`).
    pub gravity: [T; N],
    /// Damping rate `γ ≥ 0` (the force on a node is `-γ m v`).
    pub damping: T,
}

impl<T: Real, const N: usize> Default for Loads<T, N> {
    fn default() -> Self {
        Self {
            gravity: [T::ZERO; N],
            damping: T::ZERO,
        }
    }
}

impl<T: Real, const N: usize> Loads<T, N> {
    /// The acceleration the loads give a free node moving at `v`.
    #[inline(always)]
    pub fn acceleration(&self, v: &[T; N]) -> [T; N] {
        core::array::from_fn(|d| self.gravity[d] - self.damping * v[d])
    }

    /// The potential energy of gravity of a node of mass `m` at `x`: `-m <g, x>`.
    #[inline(always)]
    pub fn gravity_energy(&self, m: T, x: &[T; N]) -> T {
        let mut e = T::ZERO;
        for d in 0..N {
            e -= m * self.gravity[d] * x[d];
        }
        e
    }
}

//! Every way set-up or a simulation step can refuse its input, each naming what and where.

use crate::potential::{CoefficientError, DimensionError};

/// Which part of a [`crate::model::State`] a value belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatePart {
    /// Node positions.
    Position,
    /// Node velocities.
    Velocity,
    /// A force buffer.
    Force,
}

impl core::fmt::Display for StatePart {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            StatePart::Position => "position",
            StatePart::Velocity => "velocity",
            StatePart::Force => "force",
        })
    }
}

/// An error of the runtime.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A grid axis has no nodes (or no cells, for a box and a resolution).
    #[error("grid axis {axis} has zero resolution")]
    ZeroResolution { axis: usize },
    /// A grid spacing is not finite or not positive.
    #[error("grid spacing along axis {axis} is {value}, but must be finite and positive")]
    BadSpacing { axis: usize, value: f64 },
    /// A grid origin or box corner is not finite.
    #[error("grid origin along axis {axis} is {value}, but must be finite")]
    BadOrigin { axis: usize, value: f64 },
    /// The node count overflows `usize`.
    #[error("grid has too many nodes")]
    TooManyNodes,
    /// An explicit mask has the wrong number of entries.
    #[error("mask has {got} entries, but the grid has {expected} nodes")]
    MaskLength { expected: usize, got: usize },
    /// The mask leaves no node of the grid in Q.
    #[error("the mask leaves Q empty")]
    EmptyMask,
    /// No rest shape was given.
    #[error("the model has no rest shape")]
    MissingRestShape,
    /// A rest shape given per node has the wrong number of nodes.
    #[error("rest shape has {got} nodes, but the grid has {expected}")]
    RestShapeLength { expected: usize, got: usize },
    /// A rest shape position is not finite.
    #[error("rest shape at node {node} has non-finite component {component}")]
    NonFiniteRestShape { node: usize, component: usize },
    /// A state has the wrong number of nodes.
    #[error("state {part}s have {got} nodes, but the grid has {expected}")]
    StateLength {
        part: StatePart,
        expected: usize,
        got: usize,
    },
    /// A state value at a node in Q is not finite.
    #[error("state {part} at node {node} has non-finite component {component}")]
    NonFiniteState {
        part: StatePart,
        node: usize,
        component: usize,
    },
    /// A potential's coefficient is unusable.
    #[error(transparent)]
    Coefficient(#[from] CoefficientError),
    /// A literal component, axis or coefficient index of a density exceeds `M` or `N`.
    #[error(transparent)]
    Dimension(#[from] DimensionError),
    /// A term names a fixed axis the grid does not have.
    #[error("potential `{potential}`, term `{term}` reads axis {axis}, but Q has only {m} axes")]
    FixedAxis {
        potential: &'static str,
        term: &'static str,
        axis: usize,
        m: usize,
    },
    /// The mass density is not finite, or negative, somewhere.
    #[error("mass density at q = {q:?} is {value}, but must be finite and non-negative")]
    BadMassDensity { q: Vec<f64>, value: f64 },
    /// A free node in Q has no mass (no masked-in cell around it, or zero density there).
    #[error("node {node} (q = {q:?}) has zero mass")]
    ZeroMass { node: usize, q: Vec<f64> },
    /// A pinned node index is outside the grid or outside Q.
    #[error("pinned node {node} is not a node of Q (grid has {len} nodes)")]
    PinIndex { node: usize, len: usize },
    /// A gravity or damping parameter is not finite (or damping is negative).
    #[error("{what} is {value}, but must be finite{extra}")]
    BadParameter {
        what: &'static str,
        value: f64,
        extra: &'static str,
    },
    /// A time step is not finite or not positive.
    #[error("time step is {dt}, but must be finite and positive")]
    BadTimeStep { dt: f64 },
    /// Writing output failed.
    #[error("i/o error: {0}")]
    Io(#[from] std::io::Error),
}

/// The runtime's result type.
pub type Result<T, E = Error> = core::result::Result<T, E>;

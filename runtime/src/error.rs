//! Every way set-up or a simulation step can refuse its input, each naming what and where.

use std::path::PathBuf;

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
    /// An acceleration buffer.
    Acceleration,
    /// The direction a second variation is applied to.
    Direction,
}

impl core::fmt::Display for StatePart {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            StatePart::Position => "position",
            StatePart::Velocity => "velocity",
            StatePart::Force => "force",
            StatePart::Acceleration => "acceleration",
            StatePart::Direction => "direction",
        })
    }
}

/// An error of the runtime.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A grid axis has no nodes (or no cells, for a box: fewer than two nodes).
    #[error("grid axis {axis} has zero resolution (no nodes, or no cells of a box)")]
    ZeroResolution { axis: usize },
    /// A box's corners along an axis are not finite, not increasing, or so far apart or so
    /// close that the spacing is not a finite positive number.
    #[error(
        "box along axis {axis} is [{lo:?}, {hi:?}] with {cells} cells, but needs finite lo < hi \
         and a finite positive spacing"
    )]
    BadBox {
        axis: usize,
        lo: f64,
        hi: f64,
        cells: usize,
    },
    /// A grid spacing is not finite or not positive.
    #[error("grid spacing along axis {axis} is {value:?}, but must be finite and positive")]
    BadSpacing { axis: usize, value: f64 },
    /// A grid spacing the model's scalar cannot difference: the cell volume, or the scale
    /// `1/h^k` of the stencils of the highest derivative order `k` the potentials read,
    /// underflows to zero or overflows (a grid of 1e-320 or 1e300 cells; second differences
    /// over 1e-170 in f64, 1e-20 in f32).
    #[error(
        "grid spacing {spacing:e} along axis {axis} makes the {what} {value:e} in {scalar}, which must be finite and non-zero: rescale Q"
    )]
    SpacingOutOfRange {
        axis: usize,
        spacing: f64,
        what: &'static str,
        value: f64,
        scalar: &'static str,
    },
    /// A grid origin or box corner is not finite.
    #[error("grid origin along axis {axis} is {value:?}, but must be finite")]
    BadOrigin { axis: usize, value: f64 },
    /// The node count overflows `usize`.
    #[error("grid has too many nodes")]
    TooManyNodes,
    /// The grid's node mask cannot be allocated.
    #[error("a grid of {nodes} nodes does not fit in memory")]
    GridTooLarge { nodes: usize },
    /// An explicit mask has the wrong number of entries.
    #[error("mask has {got} entries, but the grid has {expected} nodes")]
    MaskLength { expected: usize, got: usize },
    /// The mask leaves no node of the grid in Q.
    #[error("the mask leaves Q empty")]
    EmptyMask,
    /// No rest shape was given.
    #[error("the model has no rest shape")]
    MissingRestShape,
    /// Rounding positions to the model's scalar takes more of the slots a potential reads than
    /// [`crate::MAX_SLOT_ROUNDING`] (see [`crate::SlotRounding`]).
    #[error(
        "{scalar} cannot resolve this scene: rest positions up to {size:.3e} from the origin, \
         rounded to {scalar}, lose about {percent:.1} % of a typical derivative of order \
         {order} over {cells} cells (the limit is {limit} %); build the model in f64, on a \
         coarser grid or nearer the origin, or call ModelBuilder::skip_precision_check to \
         build it anyway"
    )]
    Unresolved {
        scalar: &'static str,
        order: u32,
        cells: usize,
        size: f64,
        percent: f64,
        limit: f64,
    },
    /// A state's positions lie farther from the origin, in units of their own extent, than
    /// the model's scalar resolves ([`crate::SlotRounding::resolved_ratio`]): its forces would
    /// be mostly rounding.
    #[error(
        "{scalar} cannot resolve this state: its positions span {extent:.3e} but lie up to \
         {size:.3e} from the origin (node {node}), more than the {limit:.3e} extents within \
         which rounding positions to {scalar} takes less than {percent} % of a typical \
         derivative of order {order} over {cells} cells; keep the body nearer the origin (or \
         move the origin with it), build the model in f64, or call \
         ModelBuilder::skip_precision_check to run it anyway"
    )]
    UnresolvedState {
        scalar: &'static str,
        node: usize,
        size: f64,
        extent: f64,
        limit: f64,
        order: u32,
        cells: usize,
        percent: f64,
    },
    /// A rest shape given per node has the wrong number of nodes.
    #[error("rest shape has {got} nodes, but the grid has {expected}")]
    RestShapeLength { expected: usize, got: usize },
    /// A rest shape position is not finite.
    #[error("rest shape at node {node} has non-finite component {component}")]
    NonFiniteRestShape { node: usize, component: usize },
    /// A state has the wrong number of nodes.
    #[error("state {part} array has {got} nodes, but the grid has {expected}")]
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
    /// A time (a state's, or a time argument) is not finite.
    #[error("time is {t:?}, but must be finite")]
    NonFiniteTime { t: f64 },
    /// An energy is not finite (positions or velocities so large that it overflows, or a
    /// potential that is singular there).
    #[error("{what} at t = {t:?} is {value:?}, but must be finite")]
    NonFiniteEnergy {
        /// "internal energy", "potential energy" or "kinetic energy".
        what: &'static str,
        t: f64,
        value: f64,
    },
    /// A computed force or acceleration is not finite.
    #[error("{part} at node {node}, component {component}, is not finite at t = {t:?}")]
    NonFiniteForce {
        part: StatePart,
        t: f64,
        node: usize,
        component: usize,
    },
    /// A second variation (an entry of a Hessian-vector product or of an assembled Hessian)
    /// is not finite: a potential singular at these positions, or one that overflows.
    #[error(
        "the second variation at node {node}, component {component}, is not finite at t = {t:?}"
    )]
    NonFiniteHessian {
        t: f64,
        node: usize,
        component: usize,
    },
    /// A time step would have produced a non-finite state (or a non-finite acceleration in
    /// one of its stages); the state is left as it was before the step.
    #[error(
        "the step from t = {t:?} by dt = {dt:?} gives a non-finite {part} at node {node}, \
         component {component} (state left as it was; is dt above the stability limit?)"
    )]
    NonFiniteStep {
        t: f64,
        dt: f64,
        part: StatePart,
        node: usize,
        component: usize,
    },
    /// A time step reached positions whose internal energy is not finite (they grow without
    /// bound: the energy overflows well before the positions do); the state is left as it
    /// was before the step. `node` and `component` locate the largest position. Only steps
    /// that evaluate the energy (the implicit ones) report this; an explicit step, which needs
    /// the force alone, reports its non-finite accelerations ([`Error::NonFiniteStep`]).
    #[error(
        "the step from t = {t:?} by dt = {dt:?} gives a non-finite internal energy ({value:?}); the \
         largest position is at node {node}, component {component} (state left as it was; is \
         dt above the stability limit?)"
    )]
    StepEnergy {
        t: f64,
        dt: f64,
        value: f64,
        node: usize,
        component: usize,
    },
    /// Newton's method reached its iteration cap short of the tolerance (an implicit step
    /// from `t`, or statics at `t`); the state is left as it was.
    #[error(
        "Newton's method at t = {t} stopped after {iterations} iterations with residual {residual:e} above the tolerance {tolerance:e} (state left as it was)"
    )]
    NewtonNotConverged {
        t: f64,
        iterations: usize,
        residual: f64,
        tolerance: f64,
    },
    /// Newton's method could lower the residual no further, and it lies above the floor the
    /// rounding of the positions sets: the system is too ill-conditioned for the scalar (an
    /// `f32` model whose stiffnesses span more than its precision). A wider scalar, or a
    /// smaller stiffness ratio, reaches the solution.
    #[error(
        "Newton's method at t = {t} stalled after {iterations} iterations with residual {residual:e}, above the rounding floor {floor:e} of its scalar (state left as it was)"
    )]
    NewtonStalled {
        t: f64,
        iterations: usize,
        residual: f64,
        floor: f64,
    },
    /// No step along Newton's direction decreased the incremental potential.
    #[error(
        "the line search of Newton iteration {iterations} at t = {t} found no decrease (residual {residual:e}; state left as it was)"
    )]
    LineSearchFailed {
        t: f64,
        iterations: usize,
        residual: f64,
    },
    /// A Newton iteration's linear solve failed.
    #[error("the linear solve of a Newton iteration at t = {t} failed: {source}")]
    LinearSolve {
        t: f64,
        #[source]
        source: crate::solve::LinearError,
    },
    /// An adaptive step cannot meet its tolerance: it was rejected at the smallest time step
    /// allowed (`dt_min`, or the resolution of `t`). `error` is the scaled error estimate of
    /// the last try (at most 1 passes; infinite where the trial step itself failed), largest
    /// at `node`, `component` of `part`. The state is the last accepted one.
    #[error(
        "the adaptive step from t = {t:?} cannot meet its tolerance: at dt = {dt:?} (dt_min = \
         {dt_min:?}) the scaled error estimate is {error:?} (at most 1 passes), largest at node \
         {node}, {part} component {component} (state left at the last accepted step)"
    )]
    ToleranceNotMet {
        t: f64,
        dt: f64,
        dt_min: f64,
        error: f64,
        part: StatePart,
        node: usize,
        component: usize,
    },
    /// An adaptive step was rejected more times in a row than allowed; the fields are those of
    /// the last try, as in [`Error::ToleranceNotMet`]. The state is the last accepted one.
    #[error(
        "the adaptive step from t = {t:?} was rejected {rejections} times in a row; the last try, \
         dt = {dt:?}, has scaled error estimate {error:?}, largest at node {node}, {part} \
         component {component} (state left at the last accepted step)"
    )]
    TooManyRejections {
        t: f64,
        dt: f64,
        rejections: usize,
        error: f64,
        part: StatePart,
        node: usize,
        component: usize,
    },
    /// An adaptive integrator's tolerance on positions or velocities is unusable.
    #[error(
        "the {part} tolerance is rtol = {rtol:?}, atol = {atol:?}, but both must be finite and \
         non-negative, and not both zero"
    )]
    BadTolerance {
        part: StatePart,
        rtol: f64,
        atol: f64,
    },
    /// A target time is not finite or lies before the state's time.
    #[error("cannot advance from t = {t:?} to {t_end:?}: the end must be finite and not before t")]
    BadEndTime { t: f64, t_end: f64 },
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
    #[error("mass density at q = {q:?} is {value:?}, but must be finite and non-negative")]
    BadMassDensity { q: Vec<f64>, value: f64 },
    /// A free node in Q has no mass (no masked-in cell around it, or zero density there).
    #[error("node {node} (q = {q:?}) has zero mass")]
    ZeroMass { node: usize, q: Vec<f64> },
    /// A free node's lumped mass is positive but has no finite inverse (a subnormal density
    /// or cell volume), or is itself infinite.
    #[error(
        "node {node} (q = {q:?}) has mass {mass:?}, but needs a finite mass with a finite \
         inverse (is the mass density or the cell volume subnormal, or huge?)"
    )]
    BadMass { node: usize, q: Vec<f64>, mass: f64 },
    /// A pinned node index is outside the grid or outside Q.
    #[error("pinned node {node} is not a node of Q (grid has {len} nodes)")]
    PinIndex { node: usize, len: usize },
    /// A gravity or damping parameter is not finite (or damping is negative).
    #[error("{what} is {value:?}, but must be finite{extra}")]
    BadParameter {
        what: &'static str,
        value: f64,
        extra: &'static str,
    },
    /// A time step is not finite or not positive.
    #[error("time step is {dt:?}, but must be finite and positive")]
    BadTimeStep { dt: f64 },
    /// A time step so small next to the time that `t + dt == t`: a step would not advance.
    #[error("time step {dt:?} does not advance t = {t:?} (t + dt rounds to t)")]
    TimeStepTooSmall { dt: f64, t: f64 },
    /// A file or folder operation failed.
    #[error("cannot {op} `{path}`: {source}", path = path.display())]
    Io {
        /// What was being done, e.g. "create the frame folder".
        op: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Writing to a caller's writer failed.
    #[error("cannot write {what}: {source}")]
    Write {
        /// What was being written, e.g. "an OBJ frame".
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
}

/// The runtime's result type.
pub type Result<T, E = Error> = core::result::Result<T, E>;

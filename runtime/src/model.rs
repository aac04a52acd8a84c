//! A body: a grid, the potentials acting on it with a rest shape, lumped masses and external
//! loads and pins; and its state.

use std::sync::Arc;

use crate::assemble::{
    check_finite, check_matrix, check_positions, check_product, matrix_result, product_result,
    slot_order, Assembly, EnergySum, PotentialSet, Projection, Quadrature, Workspace,
    WorkspacePool,
};
use crate::error::{Error, Result, StatePart};
use crate::external::{Loads, Pin, PinPath, PinSelection};
use crate::field::Field;
use crate::grid::Grid;
use crate::potential::Potential;
use crate::real::Real;
use crate::resolution::{farthest, placement, SlotRounding, MAX_SLOT_ROUNDING};
use crate::sparse::SparseHessian;
use crate::stable_step::{largest_eigenvalue, start_vector};
use crate::vector_width::VectorWidth;

/// [`Model::check_state`] skips the placement of states where [`SlotRounding::resolved_ratio`]
/// is at least this.
const UNREACHED_RATIO: f64 = 1e6;

/// Positions and velocities of every grid node at time `t`.
///
/// Arrays have one entry per node of the grid's box, row-major; entries of nodes outside Q
/// are carried along but never read.
#[derive(Clone, Debug, PartialEq)]
pub struct State<T, const N: usize> {
    pub t: T,
    pub x: Vec<[T; N]>,
    pub v: Vec<[T; N]>,
}

/// A potential to plan once the rest shape is known, and the highest order of the slots it
/// reads (known before: the precision check needs it, and runs before any planning).
struct Deferred<T: Real, const M: usize, const N: usize> {
    slot_order: u32,
    plan: Box<dyn FnOnce(&Grid<T, M>, &[[T; N]], Quadrature) -> Result<Assembly<T, M, N>>>,
}

enum Rest<T, const M: usize, const N: usize> {
    Function(Box<dyn Fn(&[T; M]) -> [T; N]>),
    Positions(Vec<[T; N]>),
}

enum MassDensity<T, const M: usize> {
    Scalar(T),
    Field(Field<T, M>),
}

/// Builds a [`Model`]; every check happens in [`ModelBuilder::build`].
pub struct ModelBuilder<T: Real, const M: usize, const N: usize> {
    grid: Grid<T, M>,
    potentials: Vec<Deferred<T, M, N>>,
    rest: Option<Rest<T, M, N>>,
    mass: MassDensity<T, M>,
    loads: Loads<T, N>,
    pins: Vec<Pin<T, M, N>>,
    quadrature: Quadrature,
    vector_width: VectorWidth,
    precision_check: bool,
}

impl<T: Real, const M: usize, const N: usize> ModelBuilder<T, M, N> {
    /// Adds a potential (any `Potential`, generated or hand-written) with its coefficients.
    pub fn potential<P: Potential<T, M, N> + 'static>(mut self, potential: P) -> Self {
        self.potentials.push(Deferred {
            slot_order: slot_order(potential.terms()),
            plan: Box::new(move |grid, rest, quadrature| {
                Assembly::with_quadrature(grid, potential, rest, quadrature)
            }),
        });
        self
    }

    /// How every potential's discrete energy weighs its sites (default
    /// [`Quadrature::Reference`], the paper's scheme; [`Quadrature::SecondOrder`] converges
    /// at second order where the body has free boundaries).
    pub fn quadrature(mut self, quadrature: Quadrature) -> Self {
        self.quadrature = quadrature;
        self
    }

    /// The vector instructions the potentials' block kernels and the dispatched row passes
    /// (the gather's, `H v`'s) run on (default [`VectorWidth::Widest`]: the widest the CPU
    /// runs; a width the CPU does not run falls back to the widest narrower one). Every width
    /// gives bitwise the same results.
    pub fn vector_width(mut self, width: VectorWidth) -> Self {
        self.vector_width = width;
        self
    }

    /// Builds the model even where rounding its positions to `T` takes more than
    /// [`crate::MAX_SLOT_ROUNDING`] of the slots its potentials read ([`Error::Unresolved`]
    /// otherwise), and lets its states go anywhere ([`Model::check_state`] refuses states
    /// beyond [`crate::SlotRounding::resolved_ratio`] otherwise): for measurements of that
    /// loss, or a scene whose state stays far smoother than the estimate assumes.
    pub fn skip_precision_check(mut self) -> Self {
        self.precision_check = false;
        self
    }

    /// The rest shape as a function of `q`.
    pub fn rest_shape(mut self, s: impl Fn(&[T; M]) -> [T; N] + 'static) -> Self {
        self.rest = Some(Rest::Function(Box::new(s)));
        self
    }

    /// The rest shape as one position per grid node (row-major; nodes outside Q are unread).
    pub fn rest_positions(mut self, s: Vec<[T; N]>) -> Self {
        self.rest = Some(Rest::Positions(s));
        self
    }

    /// A uniform mass density (default 1).
    pub fn mass_density(mut self, c: T) -> Self {
        self.mass = MassDensity::Scalar(c);
        self
    }

    /// A mass density field `c_mass(q)`, evaluated at cell centres.
    pub fn mass_density_field(mut self, c: Field<T, M>) -> Self {
        self.mass = MassDensity::Field(c);
        self
    }

    /// A constant gravitational acceleration.
    pub fn gravity(mut self, g: [T; N]) -> Self {
        self.loads.gravity = g;
        self
    }

    /// Linear velocity damping at rate `gamma` (per unit mass).
    pub fn damping(mut self, gamma: T) -> Self {
        self.loads.damping = gamma;
        self
    }

    /// Pins these nodes (of Q) where the state a run starts from puts them, not at the rest
    /// shape: their acceleration and velocity are zero.
    pub fn pin_nodes(mut self, nodes: impl IntoIterator<Item = usize>) -> Self {
        let nodes = nodes.into_iter().collect();
        self.pins.push(Pin {
            selection: PinSelection::Nodes(nodes),
            path: None,
        });
        self
    }

    /// Pins the nodes of Q whose `q` satisfies `predicate` where the state a run starts from
    /// puts them (see [`ModelBuilder::pin_nodes`]).
    pub fn pin_where(
        mut self,
        predicate: impl Fn(&[T; M]) -> bool + Send + Sync + 'static,
    ) -> Self {
        self.pins.push(Pin {
            selection: PinSelection::Where(Arc::new(predicate)),
            path: None,
        });
        self
    }

    /// Pins the nodes of Q whose `q` satisfies `predicate` to the path `x(q, t)`.
    pub fn pin_path(
        mut self,
        predicate: impl Fn(&[T; M]) -> bool + Send + Sync + 'static,
        path: impl Fn(&[T; M], T) -> [T; N] + Send + Sync + 'static,
    ) -> Self {
        self.pins.push(Pin {
            selection: PinSelection::Where(Arc::new(predicate)),
            path: Some(Arc::new(path)),
        });
        self
    }

    /// Checks everything and plans every potential on the grid.
    pub fn build(self) -> Result<Model<T, M, N>> {
        let grid = self.grid;
        let rest = match self.rest.ok_or(Error::MissingRestShape)? {
            Rest::Positions(p) => p,
            Rest::Function(f) => (0..grid.len())
                .map(|i| {
                    if grid.is_inside(i) {
                        f(&grid.q(i))
                    } else {
                        [T::ZERO; N]
                    }
                })
                .collect(),
        };
        check_positions(&grid, &rest)?;
        // Before any planning, which takes long on the fine grids this refuses.
        let order = self.potentials.iter().map(|p| p.slot_order).max();
        check_spacing(&grid, order.unwrap_or(0))?;
        let slot_rounding = SlotRounding::of(&grid, &rest, order.unwrap_or(0));
        if self.precision_check && slot_rounding.estimate > MAX_SLOT_ROUNDING {
            return Err(Error::Unresolved {
                scalar: std::any::type_name::<T>(),
                order: slot_rounding.order,
                cells: slot_rounding.cells,
                size: slot_rounding.size,
                percent: 100.0 * slot_rounding.estimate,
                limit: 100.0 * MAX_SLOT_ROUNDING,
            });
        }
        let potentials = self
            .potentials
            .into_iter()
            .map(|p| {
                let mut assembly = (p.plan)(&grid, &rest, self.quadrature)?;
                assembly.set_vector_width(self.vector_width);
                Ok(assembly)
            })
            .collect::<Result<Vec<_>>>()?;

        for (what, v) in self.loads.gravity.iter().map(|g| ("gravity", *g)) {
            if !v.is_finite() {
                return Err(Error::BadParameter {
                    what,
                    value: v.to_f64(),
                    extra: "",
                });
            }
        }
        let gamma = self.loads.damping;
        if !(gamma.is_finite() && gamma >= T::ZERO) {
            return Err(Error::BadParameter {
                what: "damping",
                value: gamma.to_f64(),
                extra: " and non-negative",
            });
        }

        // Pins.
        let mut pin_of = vec![usize::MAX; grid.len()];
        let mut paths = Vec::new();
        for pin in &self.pins {
            let path_id = pin.path.as_ref().map(|p| {
                paths.push(p.clone());
                paths.len() - 1
            });
            let mut hold = |i: usize| pin_of[i] = path_id.unwrap_or(usize::MAX - 1);
            match &pin.selection {
                PinSelection::Nodes(nodes) => {
                    for &i in nodes {
                        if !grid.is_inside(i) {
                            return Err(Error::PinIndex {
                                node: i,
                                len: grid.len(),
                            });
                        }
                        hold(i);
                    }
                }
                PinSelection::Where(pred) => {
                    for i in grid.nodes() {
                        if pred(&grid.q(i)) {
                            hold(i);
                        }
                    }
                }
            }
        }
        let pinned: Vec<usize> = (0..grid.len())
            .filter(|&i| pin_of[i] != usize::MAX)
            .collect();
        let path_pins: Vec<(usize, usize)> = pinned
            .iter()
            .filter(|&&i| pin_of[i] < paths.len())
            .map(|&i| (i, pin_of[i]))
            .collect();

        // Lumped masses: each masked-in cell gives c_mass(centre) V / 2^M to each corner.
        let mut mass = vec![T::ZERO; grid.len()];
        // Whether a positive density reached the node: a mass of zero is then an underflow.
        let mut weighed = vec![false; grid.len()];
        let share = grid.cell_volume() / T::from_usize(1usize << M);
        let strides = grid.strides();
        let half: [T; M] = core::array::from_fn(|a| T::HALF * grid.spacing()[a]);
        for i in 0..grid.len() {
            if !grid.cell_inside(i) {
                continue;
            }
            let q = grid.q(i);
            let centre: [T; M] = core::array::from_fn(|a| q[a] + half[a]);
            let c = match &self.mass {
                MassDensity::Scalar(c) => *c,
                MassDensity::Field(f) => f.at(&centre),
            };
            if !(c.is_finite() && c >= T::ZERO) {
                return Err(Error::BadMassDensity {
                    q: centre.iter().map(|v| v.to_f64()).collect(),
                    value: c.to_f64(),
                });
            }
            for corner in 0..1usize << M {
                let j = i
                    + (0..M)
                        .filter(|a| corner >> a & 1 == 1)
                        .map(|a| strides[a])
                        .sum::<usize>();
                mass[j] += c * share;
                weighed[j] |= c > T::ZERO;
            }
        }
        let mut inv_mass = vec![T::ZERO; grid.len()];
        for i in grid.nodes() {
            if pin_of[i] != usize::MAX {
                continue;
            }
            if mass[i] <= T::ZERO && !weighed[i] {
                return Err(Error::ZeroMass {
                    node: i,
                    q: grid.q(i).iter().map(|v| v.to_f64()).collect(),
                });
            }
            // A subnormal density or cell volume gives a mass with no finite inverse.
            let inv = T::ONE / mass[i];
            if !(mass[i].is_finite() && inv.is_finite()) {
                return Err(Error::BadMass {
                    node: i,
                    q: grid.q(i).iter().map(|v| v.to_f64()).collect(),
                    mass: mass[i].to_f64(),
                });
            }
            inv_mass[i] = inv;
        }

        let free = inv_mass.iter().map(|&w| w > T::ZERO).collect();
        Ok(Model {
            grid,
            potentials: PotentialSet::new(potentials),
            workspaces: WorkspacePool::default(),
            rest,
            mass,
            inv_mass,
            free,
            loads: self.loads,
            pinned,
            path_pins,
            paths,
            slot_rounding,
            precision_check: self.precision_check,
        })
    }
}

/// A body ready to simulate.
pub struct Model<T: Real, const M: usize, const N: usize> {
    grid: Grid<T, M>,
    potentials: PotentialSet<T, M, N>,
    /// Workspaces of evaluations that bring none ([`Model::internal_force`] and the like).
    workspaces: WorkspacePool<T, M, N>,
    rest: Vec<[T; N]>,
    mass: Vec<T>,
    /// `1 / m` at free nodes of Q, 0 at pinned nodes and outside Q.
    inv_mass: Vec<T>,
    /// Whether each node is in Q and not pinned: where the second variation lives.
    free: Vec<bool>,
    loads: Loads<T, N>,
    pinned: Vec<usize>,
    /// (node, index into `paths`) for nodes following a path.
    path_pins: Vec<(usize, usize)>,
    paths: Vec<PinPath<T, M, N>>,
    slot_rounding: SlotRounding,
    /// Whether states are held to [`SlotRounding::resolved_ratio`].
    precision_check: bool,
}

impl<T: Real, const M: usize, const N: usize> Model<T, M, N> {
    /// Starts a model on `grid` (uniform mass density 1, no loads, no pins).
    pub fn builder(grid: Grid<T, M>) -> ModelBuilder<T, M, N> {
        ModelBuilder {
            grid,
            potentials: Vec::new(),
            rest: None,
            mass: MassDensity::Scalar(T::ONE),
            loads: Loads::default(),
            pins: Vec::new(),
            quadrature: Quadrature::Reference,
            vector_width: VectorWidth::Widest,
            precision_check: true,
        }
    }

    /// The grid.
    pub fn grid(&self) -> &Grid<T, M> {
        &self.grid
    }

    /// The discretised potentials, in the order they were added.
    pub fn potentials(&self) -> &[Assembly<T, M, N>] {
        self.potentials.assemblies()
    }

    /// How much of a typical slot value rounding the rest positions to `T` takes (checked
    /// against [`crate::MAX_SLOT_ROUNDING`] when the model was built).
    pub fn slot_rounding(&self) -> SlotRounding {
        self.slot_rounding
    }

    /// The rest shape, one position per node.
    pub fn rest_shape(&self) -> &[[T; N]] {
        &self.rest
    }

    /// Replaces the rest shape of every potential (e.g. a rest shape that changes in time).
    /// [`Model::slot_rounding`] follows it, but is not checked again: a rest shape that moves
    /// in time should not stop a run.
    pub fn set_rest_shape(&mut self, rest: Vec<[T; N]>) -> Result<()> {
        check_positions(&self.grid, &rest)?;
        self.potentials.set_rest_shape(&rest)?;
        self.slot_rounding = SlotRounding::of(&self.grid, &rest, self.slot_rounding.order);
        self.rest = rest;
        Ok(())
    }

    /// Lumped node masses (0 outside Q).
    pub fn masses(&self) -> &[T] {
        &self.mass
    }

    /// Gravity and damping.
    pub fn loads(&self) -> &Loads<T, N> {
        &self.loads
    }

    /// Indices of pinned nodes, increasing.
    pub fn pinned(&self) -> &[usize] {
        &self.pinned
    }

    /// Whether some pinned nodes follow a prescribed path.
    pub fn has_moving_pins(&self) -> bool {
        !self.path_pins.is_empty()
    }

    /// The body at rest: positions the rest shape (pinned paths at t = 0), velocities zero.
    pub fn rest_state(&self) -> State<T, N> {
        let mut state = State {
            t: T::ZERO,
            x: self.rest.clone(),
            v: vec![[T::ZERO; N]; self.grid.len()],
        };
        for &(i, p) in &self.path_pins {
            state.x[i] = (self.paths[p])(&self.grid.q(i), T::ZERO);
        }
        state
    }

    /// Checks lengths, that the time is finite, that every position and velocity in Q is
    /// finite, and that the positions in Q lie no farther from the origin, in units of their
    /// own extent, than the model's scalar resolves ([`SlotRounding::resolved_ratio`],
    /// [`Error::UnresolvedState`]; unless the model was built with
    /// [`ModelBuilder::skip_precision_check`]). Every integrator's step calls it;
    /// [`Model::internal_force`] and the other evaluations check finiteness only.
    pub fn check_state(&self, state: &State<T, N>) -> Result<()> {
        check_time(state.t)?;
        let limit = self.slot_rounding.resolved_ratio;
        // Where the limit is a million extents or more (f64 on any grid it holds), no state
        // a run reaches is near it: only finiteness is checked.
        if !self.precision_check || limit >= UNREACHED_RATIO {
            self.check_positions(&state.x, StatePart::Position)?;
            return self.check_positions(&state.v, StatePart::Velocity);
        }
        let x = &state.x;
        self.grid.check_len(x.len(), StatePart::Position)?;
        let every = self.grid.inside_count() == self.grid.len();
        // One pass over every position places the state and checks that it is finite;
        // where it is not, the nodes of Q are walked to name the first such or, where every
        // one of them is finite, to place the state on them alone.
        let placed = placement(x, self.grid.nodes(), every)
            .or_else(|| placement(x, self.grid.nodes(), false));
        let Some((far, extent)) = placed else {
            // Only where a position in Q is not finite, which this names.
            self.check_positions(x, StatePart::Position)?;
            return self.check_positions(&state.v, StatePart::Velocity);
        };
        self.check_positions(&state.v, StatePart::Velocity)?;
        // A body at one point has no differences to lose (its rounded positions are equal
        // too): only a body with an extent can be beyond what its scalar resolves.
        let extent = extent.max(self.slot_rounding.extent);
        if extent == 0.0 || far <= limit * extent {
            return Ok(());
        }
        let (node, size) = farthest(&state.x, self.grid.nodes());
        Err(Error::UnresolvedState {
            scalar: std::any::type_name::<T>(),
            node,
            size,
            extent,
            limit,
            order: self.slot_rounding.order,
            cells: self.slot_rounding.cells,
            percent: 100.0 * MAX_SLOT_ROUNDING,
        })
    }

    /// Checks the length of a per-node array and that it is finite at every node of Q.
    fn check_positions(&self, a: &[[T; N]], part: StatePart) -> Result<()> {
        self.grid.check_len(a.len(), part)?;
        match self.grid.first_non_finite(a) {
            Some((node, component)) => Err(Error::NonFiniteState {
                part,
                node,
                component,
            }),
            None => Ok(()),
        }
    }

    /// The node of Q and component where `|a|` is largest (where a blow-up shows first).
    pub(crate) fn largest_component(&self, a: &[[T; N]]) -> (usize, usize) {
        let mut best = (T::ZERO, 0, 0);
        for node in self.grid.nodes() {
            for (component, c) in a.get(node).into_iter().flatten().enumerate() {
                if c.abs() > best.0 {
                    best = (c.abs(), node, component);
                }
            }
        }
        (best.1, best.2)
    }

    /// The sum of the potentials' discrete energies at positions `x`, time `t`. Fails unless
    /// `x` (in Q) and `t` are finite and so is the energy.
    pub fn internal_energy(&self, x: &[[T; N]], t: T) -> Result<T> {
        self.workspaces.with(|ws| self.internal_energy_in(ws, x, t))
    }

    /// [`Model::internal_energy`] with the caller's workspace.
    pub fn internal_energy_in(&self, ws: &mut Workspace<T, M, N>, x: &[[T; N]], t: T) -> Result<T> {
        check_time(t)?;
        self.check_positions(x, StatePart::Position)?;
        let e = self.potentials.energy(ws, x, t);
        finite_energy("internal energy", e, t)
    }

    /// Internal energy plus the potential energy of gravity.
    pub fn potential_energy(&self, state: &State<T, N>) -> Result<T> {
        let mut e = self.internal_energy(&state.x, state.t)?;
        for i in self.grid.nodes() {
            e += self.loads.gravity_energy(self.mass[i], &state.x[i]);
        }
        finite_energy("potential energy", e, state.t)
    }

    /// `½ Σ m |v|²` over the nodes of Q. Fails unless the velocities (in Q) and the energy are
    /// finite.
    pub fn kinetic_energy(&self, state: &State<T, N>) -> Result<T> {
        self.check_positions(&state.v, StatePart::Velocity)?;
        let mut e = T::ZERO;
        for i in self.grid.nodes() {
            let v = &state.v[i];
            e += T::HALF * self.mass[i] * v.iter().fold(T::ZERO, |s, &c| s + c * c);
        }
        finite_energy("kinetic energy", e, state.t)
    }

    /// Kinetic plus potential energy.
    pub fn total_energy(&self, state: &State<T, N>) -> Result<T> {
        let e = self.kinetic_energy(state)? + self.potential_energy(state)?;
        finite_energy("total energy", e, state.t)
    }

    /// The internal force `-∇E_h(x)` at every node; returns the internal energy.
    ///
    /// Fails unless `t` and the energy are finite: a non-finite position that a potential
    /// reads, or positions so large that the energy overflows (|x| ~ 1e154 in f64), make the
    /// energy non-finite, and the error then names the first non-finite position if there is
    /// one. Neither `x` nor the force is scanned: a pass over either costs 2.5–4% of an
    /// evaluation (more the less of it is in cache). So positions no potential reads are not
    /// checked, and a potential whose fluxes are unbounded where its density is finite
    /// (`sqrt(|d(r, j)|)` at an edge of zero length) can give a non-finite force with `Ok`
    /// (the built-ins' fluxes are finite wherever their energy is). Integrators check every
    /// acceleration ([`Model::accelerations`], fused with a pass they make anyway).
    ///
    /// Any number of threads may call this on one model at once: each call takes a workspace
    /// of its own from the model's pool.
    pub fn internal_force(&self, x: &[[T; N]], t: T, force: &mut [[T; N]]) -> Result<T> {
        self.workspaces
            .with(|ws| self.internal_force_in(ws, x, t, force))
    }

    /// [`Model::internal_force`] with the caller's workspace, which holds every buffer an
    /// evaluation writes: reuse one to keep the memory in your hands.
    pub fn internal_force_in(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
    ) -> Result<T> {
        check_force_inputs(&self.grid, x, t, force)?;
        let e = self
            .potentials
            .force(ws, x, t, force, EnergySum::Summed, false)
            .0
            .expect("an energy summed");
        finite_internal_energy(&self.grid, e, x, t)
    }

    /// The internal force `-∇E_h(x)` at every node, without the energy: each site's density
    /// and their sum are left out, which [`Model::internal_force`] pays for; the force is the
    /// same, bit for bit. For an integrator of your own that needs the force alone: on the
    /// built-ins 9–19 % faster than `internal_force` where the evaluation runs from cache
    /// (64² and 256² nodes).
    ///
    /// Fails unless `t` and every component of the force in Q are finite: each row of the
    /// force is checked as it is written, while it is in cache (a pass over the whole force
    /// afterwards, which reads it back from memory, cost 3–10 % of the evaluation at 1024²).
    /// The force outside Q is zero. A non-finite force is reported as the first non-finite
    /// position in Q if there is one, as the force's first non-finite entry otherwise.
    /// Any number of threads may call this on one model at once.
    pub fn internal_force_only(&self, x: &[[T; N]], t: T, force: &mut [[T; N]]) -> Result<()> {
        self.workspaces
            .with(|ws| self.internal_force_only_in(ws, x, t, force))
    }

    /// [`Model::internal_force_only`] with the caller's workspace.
    pub fn internal_force_only_in(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
    ) -> Result<()> {
        check_force_inputs(&self.grid, x, t, force)?;
        let (_, finite) = self
            .potentials
            .force(ws, x, t, force, EnergySum::Skipped, true);
        if finite {
            return Ok(());
        }
        let Some((node, component)) = self.grid.first_non_finite(force) else {
            return Ok(());
        };
        self.check_positions(x, StatePart::Position)?;
        Err(Error::NonFiniteForce {
            part: StatePart::Force,
            t: t.to_f64(),
            node,
            component,
        })
    }

    /// Whether node `i` moves freely: in Q and not pinned. The second variation lives on
    /// these nodes only.
    pub fn is_free(&self, i: usize) -> bool {
        self.free[i]
    }

    /// Writes `H v` into `out`: the second variation of the internal energy (every
    /// potential's `E_h`) at `x`, time `t`, applied to `v`, with pinned nodes eliminated:
    /// `v` is read as zero at pinned nodes and `out` is zero there (and outside Q). See
    /// [`Assembly::hessian_vec`] for what is exact; this is `−d/dε F(x + εv)` for the
    /// internal force `F` of [`Model::internal_force`] at the free nodes.
    ///
    /// Fails on wrong lengths, a non-finite `t`, or a non-finite result: reported as the
    /// first non-finite `x`, or `v` at a free node, in Q where there is one
    /// (`NonFiniteState`), as `NonFiniteHessian` otherwise. Neither input is scanned before
    /// (a pass over each costs a few percent of the product), so a non-finite entry no
    /// potential reads, and `v` at a pinned node (read as zero), is not an error.
    pub fn hessian_vec(&self, x: &[[T; N]], t: T, v: &[[T; N]], out: &mut [[T; N]]) -> Result<()> {
        self.workspaces
            .with(|ws| self.hessian_vec_in(ws, x, t, v, out))
    }

    /// [`Model::hessian_vec`] with the caller's workspace: no allocation after its first
    /// use with this model.
    pub fn hessian_vec_in(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        v: &[[T; N]],
        out: &mut [[T; N]],
    ) -> Result<()> {
        check_product(&self.grid, x, t, v, out)?;
        let free = (!self.pinned.is_empty()).then_some(&self.free[..]);
        let finite = self.potentials.hessian_vec(ws, x, t, v, out, free);
        product_result(&self.grid, (x, v, free), finite, out, t)
    }

    /// The second variation of the internal energy at `x`, time `t`, assembled as a sparse
    /// symmetric matrix of `N × N` blocks ([`SparseHessian`]), each site's local Hessian
    /// projected as `projection` says. Rows and columns of pinned nodes are left out (zero),
    /// so it equals [`Model::hessian_vec`] as an operator.
    ///
    /// Fails on a wrong length, a non-finite `t` or `x` at a node of Q, or a non-finite
    /// entry (`NonFiniteHessian`).
    pub fn hessian(
        &self,
        x: &[[T; N]],
        t: T,
        projection: Projection,
    ) -> Result<SparseHessian<T, N>> {
        check_matrix(&self.grid, x, t)?;
        let free = (!self.pinned.is_empty()).then_some(&self.free[..]);
        let h = self.workspaces.with(|ws| {
            self.potentials
                .hessian(ws, self.grid.len(), x, t, projection, free, None)
        });
        matrix_result(h.expect("a new matrix"), t)
    }

    /// [`Model::hessian`] written into `out`: where `out` came from this model (an earlier
    /// call of either), its pattern and storage are reused and only its values rewritten,
    /// so a Newton loop allocates its matrix once; any other `out` is replaced. On an error
    /// `out` holds the non-finite matrix, or what it held if the inputs were refused.
    pub fn hessian_into(
        &self,
        x: &[[T; N]],
        t: T,
        projection: Projection,
        out: &mut SparseHessian<T, N>,
    ) -> Result<()> {
        check_matrix(&self.grid, x, t)?;
        let free = (!self.pinned.is_empty()).then_some(&self.free[..]);
        self.workspaces.with(|ws| {
            self.potentials
                .hessian(ws, self.grid.len(), x, t, projection, free, Some(&mut *out))
        });
        check_finite(out, t)
    }

    /// The largest squared angular frequency of small oscillations about `state.x`:
    /// `λ_max(M⁻¹H)`, the largest eigenvalue of the lumped mass matrix's inverse times the
    /// internal energy's Hessian at the free nodes (pinned nodes eliminated; loads and
    /// damping have no stiffness).
    ///
    /// Estimated by Lanczos with full reorthogonalisation on the symmetric form
    /// `M^{-1/2} H M^{-1/2}` through [`Model::hessian_vec`], from a fixed pseudo-random start
    /// vector, with at most 64 products (fewer once the residual bound of the largest Ritz
    /// value is below 0.5% of it): that Ritz value plus its bound, so that the estimate
    /// errs high (the time step low) by at most about that much. Bitwise the same for any
    /// number of threads. Each call allocates its Lanczos basis (up to 64 vectors of the
    /// state's size).
    ///
    /// Zero where nothing is stiff (no potentials, every node pinned); negative where every
    /// mode is unstable. Fails as [`Model::hessian_vec`] does.
    pub fn max_frequency_squared(&self, state: &State<T, N>) -> Result<T> {
        self.check_state(state)?;
        let nodes = self.grid.len();
        let free = |i: usize| self.is_free(i);
        let dim = (0..nodes).filter(|&i| free(i)).count() * N;
        let root: Vec<T> = self.inv_mass.iter().map(|w| w.sqrt()).collect();
        let mut scaled = vec![[T::ZERO; N]; nodes];
        self.workspaces.with(|ws| {
            largest_eigenvalue(start_vector(nodes, free), dim, |y, out| {
                for ((s, y), r) in scaled.iter_mut().zip(y).zip(&root) {
                    *s = core::array::from_fn(|c| *r * y[c]);
                }
                self.hessian_vec_in(ws, &state.x, state.t, &scaled, out)?;
                for (o, r) in out.iter_mut().zip(&root) {
                    o.iter_mut().for_each(|c| *c *= *r);
                }
                Ok(())
            })
        })
    }

    /// The largest time step at which velocity Verlet (and symplectic Euler, the same
    /// scheme) is linearly stable about `state.x`: `2 / sqrt(λ_max)` with `λ_max` from
    /// [`Model::max_frequency_squared`]. A mode of frequency `ω` is stable exactly when
    /// `ω dt < 2`; above that the highest mode grows by a factor of more than one a step.
    /// It is a property of the linearisation at this state: a body that moves into stiffer
    /// states (stretched further, bent more) needs a margin below it; RK4's limit is about
    /// `2.8 / sqrt(λ_max)`.
    ///
    /// `+∞` where no mode is stiff (`λ_max ≤ 0`): nothing internal limits the step. Fails as
    /// [`Model::hessian_vec`] does.
    pub fn stable_time_step(&self, state: &State<T, N>) -> Result<T> {
        let lambda = self.max_frequency_squared(state)?;
        Ok(if lambda > T::ZERO {
            T::TWO / lambda.sqrt()
        } else {
            T::ONE / T::ZERO
        })
    }

    /// The internal force without its energy, and unchecked: for a caller that checks it in
    /// a pass of its own.
    fn internal_force_unchecked(&self, x: &[[T; N]], t: T, force: &mut [[T; N]]) {
        self.workspaces.with(|ws| {
            self.potentials
                .force(ws, x, t, force, EnergySum::Skipped, false);
        });
    }

    /// Accelerations at positions `x`, velocities `v`, time `t`: internal force over mass plus
    /// gravity and damping at free nodes, zero at pinned nodes and outside Q.
    ///
    /// The internal energy is not computed: an explicit step needs the force alone, and each
    /// site's density and their sum would cost 4–16 % of the evaluation
    /// ([`Model::internal_force`] returns both, [`Model::internal_energy`] the energy alone).
    ///
    /// Fails unless `t` and every acceleration are finite; a non-finite result is reported as
    /// the first non-finite position or velocity in Q if there is one.
    pub fn accelerations(
        &self,
        x: &[[T; N]],
        v: &[[T; N]],
        t: T,
        acc: &mut [[T; N]],
    ) -> Result<()> {
        check_time(t)?;
        self.grid.check_len(x.len(), StatePart::Position)?;
        self.grid.check_len(v.len(), StatePart::Velocity)?;
        self.grid.check_len(acc.len(), StatePart::Acceleration)?;
        self.internal_force_unchecked(x, t, acc);
        let loads = self.loads;
        // The finiteness check rides along this pass over the accelerations.
        let mut finite = true;
        for ((a, &w), v) in acc.iter_mut().zip(&self.inv_mass).zip(v) {
            if w > T::ZERO {
                let g = loads.acceleration(v);
                for d in 0..N {
                    a[d] = a[d] * w + g[d];
                    finite &= a[d].is_finite();
                }
            } else {
                *a = [T::ZERO; N];
            }
        }
        if finite {
            return Ok(());
        }
        self.check_positions(x, StatePart::Position)?;
        self.check_positions(v, StatePart::Velocity)?;
        // `finite` was cleared at a free node, which lies in Q.
        let (node, component) = self
            .grid
            .first_non_finite(acc)
            .expect("a non-finite acceleration in Q");
        Err(Error::NonFiniteForce {
            part: StatePart::Acceleration,
            t: t.to_f64(),
            node,
            component,
        })
    }

    /// Tells this model from every other (its grid, pins and potentials are fixed at build):
    /// what a solver keeps between calls (its system's pattern, its factorisation) holds
    /// for the model it was made for only.
    pub(crate) fn id(&self) -> u64 {
        self.potentials.id()
    }

    /// Zeroes the velocity of every node held in place, so that it keeps its position over a
    /// step (its acceleration is zero) whatever velocity the state gave it.
    pub(crate) fn hold_pinned(&self, v: &mut [[T; N]]) {
        for &i in &self.pinned {
            v[i] = [T::ZERO; N];
        }
    }

    /// Imposes the pins on a state that has just advanced by `dt` to `state.t`: nodes held in
    /// place get zero velocity; nodes on a path are put on it, with the path's mean velocity
    /// over the step.
    ///
    /// Fails (changing nothing) on wrong lengths, a non-finite time or a time step that is not
    /// finite and positive.
    pub fn constrain(&self, state: &mut State<T, N>, dt: T) -> Result<()> {
        check_time(state.t)?;
        if !(dt.is_finite() && dt > T::ZERO) {
            return Err(Error::BadTimeStep { dt: dt.to_f64() });
        }
        self.grid.check_len(state.x.len(), StatePart::Position)?;
        self.grid.check_len(state.v.len(), StatePart::Velocity)?;
        self.hold_pinned(&mut state.v);
        for &(i, p) in &self.path_pins {
            let q = self.grid.q(i);
            let now = (self.paths[p])(&q, state.t);
            let before = (self.paths[p])(&q, state.t - dt);
            state.x[i] = now;
            state.v[i] = core::array::from_fn(|d| (now[d] - before[d]) / dt);
        }
        Ok(())
    }
}

pub(crate) fn check_time<T: Real>(t: T) -> Result<()> {
    if t.is_finite() {
        Ok(())
    } else {
        Err(Error::NonFiniteTime { t: t.to_f64() })
    }
}

/// What every force evaluation checks of its inputs before it runs: a finite time, and a
/// position and a force entry for every node of `grid`.
pub(crate) fn check_force_inputs<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    x: &[[T; N]],
    t: T,
    force: &[[T; N]],
) -> Result<()> {
    check_time(t)?;
    grid.check_len(x.len(), StatePart::Position)?;
    grid.check_len(force.len(), StatePart::Force)
}

/// `e`, the internal energy at `x` and `t`, where it is finite; otherwise the first
/// non-finite position of Q if there is one, or the energy. `x` is scanned only then, so that
/// a finite evaluation costs no pass over it.
pub(crate) fn finite_internal_energy<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    e: T,
    x: &[[T; N]],
    t: T,
) -> Result<T> {
    if e.is_finite() {
        return Ok(e);
    }
    if let Some((node, component)) = grid.first_non_finite(x) {
        return Err(Error::NonFiniteState {
            part: StatePart::Position,
            node,
            component,
        });
    }
    finite_energy("internal energy", e, t)
}

pub(crate) fn finite_energy<T: Real>(what: &'static str, e: T, t: T) -> Result<T> {
    if e.is_finite() {
        Ok(e)
    } else {
        Err(Error::NonFiniteEnergy {
            what,
            t: t.to_f64(),
            value: e.to_f64(),
        })
    }
}

/// Refuses a grid whose cell volume (the masses' factor), or whose stencil scale `1/h^k` at
/// the highest derivative order `k` the potentials read, is zero or infinite in `T`: the
/// masses or every slot would be, and the failure would surface later as a zero mass or a
/// NaN energy instead of naming the spacing.
fn check_spacing<T: Real, const M: usize>(grid: &Grid<T, M>, order: u32) -> Result<()> {
    let spacing = grid.spacing();
    let usable = |v: T| v.is_finite() && v != T::ZERO;
    let refuse = |axis: usize, what, value: T| Error::SpacingOutOfRange {
        axis,
        spacing: spacing[axis].to_f64(),
        what,
        value: value.to_f64(),
        scalar: std::any::type_name::<T>(),
    };
    let volume = grid.cell_volume();
    if !(usable(volume) && usable(T::ONE / volume)) {
        // Name the axis farthest from 1, which the volume's range ran out on.
        let far = |a: &usize| spacing[*a].to_f64().ln().abs();
        let axis = (0..M).max_by(|a, b| far(a).total_cmp(&far(b))).unwrap_or(0);
        return Err(refuse(axis, "cell volume", volume));
    }
    for (axis, &h) in spacing.iter().enumerate() {
        let scale = T::ONE / h;
        if order >= 1 && !usable(scale) {
            return Err(refuse(axis, "first-difference scale 1/h", scale));
        }
        if order >= 2 && !usable(scale * scale) {
            return Err(refuse(axis, "second-difference scale 1/h²", scale * scale));
        }
    }
    Ok(())
}

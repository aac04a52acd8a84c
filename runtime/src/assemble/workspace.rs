//! Everything an evaluation writes, owned by its caller: the plans are read-only, so any
//! number of evaluations of one model may run at once, each with its own workspace.

use super::*;

/// The buffers of evaluations of one [`crate::Model`] (or one [`Assembly`]): each worker's
/// scratch, the energies of the grid's rows, and the linearised fluxes of second-variation
/// products (`hessian_vec_in`).
///
/// Evaluations through a model's plain methods (`Model::internal_force`) take a workspace
/// from a pool the model keeps, so concurrent calls never share one; pass your own
/// (`Model::internal_force_in`) to hold the memory yourself. A workspace sizes itself on its
/// first use and allocates nothing after that; used with another model, it starts afresh.
pub struct Workspace<T: Real, const M: usize, const N: usize> {
    /// Which model or assembly the buffers are laid out for ([`owner_id`]); a workspace
    /// handed to another one drops them, since buffers of one layout keep invariants (zeros
    /// where no site writes) that another layout does not.
    owner: u64,
    /// The density summed over each row's sites, row by row: row `r` of potential `k` at
    /// `r * potentials + k`, written by the chunk that owns the row.
    row_energy: Vec<T>,
    potentials: usize,
    /// Idle workers: a chunk takes one (or makes one) and puts it back when done, so a
    /// pool holds as many as ran at once.
    workers: Mutex<Vec<Worker<T, M, N>>>,
    /// The linearised fluxes of second-variation products ([`SecondBuffers`]), laid out
    /// for their own owner.
    pub(super) second: SecondBuffers<T, N>,
    /// The pattern of assembled Hessians and the rings of their chunks
    /// ([`HessianBuffers`]), laid out for their own owner.
    pub(super) hessian: HessianBuffers<T, N>,
}

impl<T: Real, const M: usize, const N: usize> Default for Workspace<T, M, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real, const M: usize, const N: usize> core::fmt::Debug for Workspace<T, M, N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Workspace")
            .field("rows", &self.row_energy.len().checked_div(self.potentials))
            .field("potentials", &self.potentials)
            .finish_non_exhaustive()
    }
}

impl<T: Real, const M: usize, const N: usize> Workspace<T, M, N> {
    /// An empty workspace; it allocates on its first use.
    pub fn new() -> Self {
        Self {
            owner: 0,
            row_energy: Vec::new(),
            potentials: 0,
            workers: Mutex::new(Vec::new()),
            second: SecondBuffers::default(),
            hessian: HessianBuffers::default(),
        }
    }

    /// Makes the workspace fit `owner`'s `potentials` potentials on `rows` rows, and hands
    /// out its parts for one evaluation.
    pub(super) fn prepare(
        &mut self,
        owner: u64,
        potentials: usize,
        rows: usize,
    ) -> Parts<'_, T, M, N> {
        if self.owner != owner || self.potentials != potentials {
            self.owner = owner;
            self.potentials = potentials;
            self.workers
                .get_mut()
                .unwrap_or_else(|e| e.into_inner())
                .clear();
        }
        self.row_energy.resize(rows * potentials, T::ZERO);
        Parts {
            row_energy: &mut self.row_energy,
            potentials,
            workers: WorkerPool {
                idle: &self.workers,
                potentials,
            },
        }
    }
}

/// A number no other model or assembly of this process has, for [`Workspace::prepare`].
pub(crate) fn owner_id() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// A prepared workspace: the row energies, split among chunks, and the pool of workers.
pub(super) struct Parts<'w, T: Real, const M: usize, const N: usize> {
    pub(super) row_energy: &'w mut [T],
    pub(super) potentials: usize,
    pub(super) workers: WorkerPool<'w, T, M, N>,
}

impl<T: Real, const M: usize, const N: usize> Parts<'_, T, M, N> {
    /// `E_h` of potential `k`: its row energies summed in row order, times the cell volume,
    /// so that the result does not depend on how rows were cut into chunks.
    pub(super) fn energy(&self, k: usize, volume: T) -> T {
        let mut total = T::ZERO;
        for e in self.row_energy.iter().skip(k).step_by(self.potentials) {
            total += *e;
        }
        total * volume
    }
}

/// Idle workers of one evaluation, shared by its chunks.
#[derive(Clone, Copy)]
pub(super) struct WorkerPool<'w, T: Real, const M: usize, const N: usize> {
    idle: &'w Mutex<Vec<Worker<T, M, N>>>,
    potentials: usize,
}

impl<T: Real, const M: usize, const N: usize> WorkerPool<'_, T, M, N> {
    /// Runs `work` with a worker no other chunk holds meanwhile.
    pub(super) fn with<R>(&self, work: impl FnOnce(&mut Worker<T, M, N>) -> R) -> R {
        let lock = || self.idle.lock().unwrap_or_else(|e| e.into_inner());
        let mut worker = lock().pop().unwrap_or_else(|| Worker::new(self.potentials));
        let out = work(&mut worker);
        lock().push(worker);
        out
    }
}

/// One worker's buffers: a [`Scratch`] per potential, and the node window and gather rows of
/// a fused pass over all of them.
pub(super) struct Worker<T, const M: usize, const N: usize> {
    pub(super) scratch: Vec<Scratch<T, M, N>>,
    pub(super) nodes: Vec<T>,
    pub(super) acc: Vec<T>,
}

impl<T: Real, const M: usize, const N: usize> Worker<T, M, N> {
    fn new(potentials: usize) -> Self {
        Self {
            scratch: (0..potentials).map(|_| Scratch::empty()).collect(),
            nodes: Vec::new(),
            acc: Vec::new(),
        }
    }
}

/// Whether a force evaluation also sums the energy `E_h`. The explicit integrators use the
/// force alone, and each site's density and their sum are several percent of an evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum EnergySum {
    /// Every row's energy summed and `E_h` returned.
    Summed,
    /// No energy: the kernels compute no densities ([`crate::block::NoDensities`]) and none
    /// are summed; the force is the same, bit for bit.
    Skipped,
}

/// The energies of a chunk's own rows, for one potential: [`Parts::row_energy`]'s rows
/// `first_row..`.
pub(super) struct RowEnergy<'a, T> {
    pub(super) rows: &'a mut [T],
    pub(super) first_row: usize,
    pub(super) potentials: usize,
    pub(super) potential: usize,
    /// Whether the rows' energies are summed at all.
    pub(super) sum: EnergySum,
}

impl<T: Copy> RowEnergy<'_, T> {
    #[inline]
    pub(super) fn set(&mut self, row: usize, e: T) {
        self.rows[(row - self.first_row) * self.potentials + self.potential] = e;
    }
}

/// One worker's buffers, all structure-of-arrays (component `c` of a row is a contiguous run):
/// the window of transposed node rows, the ring of site-row fluxes, a block of slot values,
/// the gather accumulator, and a block of jets and fluxes for kinds that run site by site.
pub(super) struct Scratch<T, const M: usize, const N: usize> {
    /// The window of transposed node rows ([`NodeRows`]) for one potential's own pass.
    pub(super) nodes: Vec<T>,
    /// The site ring: site row `rho` of window `w` of ring slot `s`, component `c`, at
    /// [`Layout::ring_row`].
    pub(super) ring: Vec<T>,
    /// Slot `s` of a block, component `c`: `(s * N + c) * BATCH`.
    pub(super) values: Vec<T>,
    /// Each evaluation's site densities over a band, for the rows' energies: evaluation `k`
    /// of a kind at `k * band * padded_row`, places as in a window of the site ring.
    pub(super) densities: Vec<T>,
    /// The energies of a band's rows.
    pub(super) band_energy: Vec<T>,
    /// One row of force, component `c` of the row's node `j` at `c * row_len + j`.
    pub(super) acc: Vec<T>,
    pub(super) jets: Vec<Jet<T, M, N>>,
    pub(super) rests: Vec<Jet<T, M, N>>,
    pub(super) fluxes: Vec<Flux<T, M, N>>,
}

/// The lengths of a worker's buffers.
#[derive(Clone, Copy)]
pub(super) struct ScratchLen {
    pub(super) nodes: usize,
    pub(super) ring: usize,
    pub(super) values: usize,
    pub(super) densities: usize,
    pub(super) acc: usize,
}

impl ScratchLen {
    /// What a worker holds for `kinds` laid out by `layout`: the node window, the site ring
    /// of every body slot, a block of slot values, every evaluation's densities, a gather row.
    pub(super) fn of<const N: usize, T, const M: usize>(
        layout: &Layout,
        kinds: &[Kind<T, M, N>],
    ) -> Self {
        let band_places = layout.band_places;
        let ring_slots: usize = kinds.iter().map(|k| k.body.len()).sum();
        ScratchLen {
            nodes: layout.node_comp_stride(layout.node_lo, layout.node_hi) * N,
            ring: ring_slots * layout.windows * N * band_places,
            values: kinds.iter().map(|k| k.body.len()).max().unwrap_or(0).max(1) * N * BATCH,
            densities: kinds.iter().map(|k| k.evals.len()).max().unwrap_or(0) * band_places,
            acc: N * band_places,
        }
    }
}

impl<T: Real, const M: usize, const N: usize> Scratch<T, M, N> {
    pub(super) fn empty() -> Self {
        Self {
            nodes: Vec::new(),
            ring: Vec::new(),
            values: Vec::new(),
            densities: Vec::new(),
            band_energy: Vec::new(),
            acc: Vec::new(),
            jets: Vec::new(),
            rests: Vec::new(),
            fluxes: Vec::new(),
        }
    }

    pub(super) fn ensure(&mut self, len: ScratchLen) {
        let fit = |v: &mut Vec<T>, n: usize| {
            if v.len() != n {
                v.clear();
                v.resize(n, T::ZERO);
            }
        };
        fit(&mut self.nodes, len.nodes);
        fit(&mut self.ring, len.ring);
        fit(&mut self.values, len.values);
        fit(&mut self.densities, len.densities);
        fit(&mut self.acc, len.acc);
        if self.jets.len() != BLOCK {
            self.jets = vec![Jet::zero(); BLOCK];
            self.rests = vec![Jet::zero(); BLOCK];
            self.fluxes = vec![Flux::zero(); BLOCK];
        }
    }
}

/// Workspaces for the evaluations that bring none: each call takes one no other call holds
/// and puts it back, so concurrent calls never share one, and a pool holds as many as ran at
/// once.
pub(crate) struct WorkspacePool<T: Real, const M: usize, const N: usize> {
    idle: Mutex<Vec<Workspace<T, M, N>>>,
}

impl<T: Real, const M: usize, const N: usize> Default for WorkspacePool<T, M, N> {
    fn default() -> Self {
        Self {
            idle: Mutex::new(Vec::new()),
        }
    }
}

impl<T: Real, const M: usize, const N: usize> WorkspacePool<T, M, N> {
    /// Runs `work` with a workspace of the pool.
    pub(crate) fn with<R>(&self, work: impl FnOnce(&mut Workspace<T, M, N>) -> R) -> R {
        let lock = || self.idle.lock().unwrap_or_else(|e| e.into_inner());
        let mut ws = lock().pop().unwrap_or_default();
        let out = work(&mut ws);
        lock().push(ws);
        out
    }
}

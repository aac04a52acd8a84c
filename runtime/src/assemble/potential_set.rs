//! A model's potentials evaluated together: in one fused pass where they can be, one after
//! another otherwise, with one workspace for all.

use super::*;

/// The potentials of one model on one grid.
pub(crate) struct PotentialSet<T: Real, const M: usize, const N: usize> {
    assemblies: Vec<Assembly<T, M, N>>,
    /// One pass over the grid for all potentials, where there are several.
    fused: Option<Fused<T>>,
    /// Tells workspaces laid out for this set from others ([`owner_id`]).
    id: u64,
    rows: usize,
}

impl<T: Real, const M: usize, const N: usize> PotentialSet<T, M, N> {
    pub(crate) fn new(assemblies: Vec<Assembly<T, M, N>>) -> Self {
        let fused = executors().fused(&assemblies);
        let rows = assemblies.first().map_or(0, |a| a.plan.layout.rows);
        Self {
            assemblies,
            fused,
            id: owner_id(),
            rows,
        }
    }

    pub(crate) fn assemblies(&self) -> &[Assembly<T, M, N>] {
        &self.assemblies
    }

    /// Unique to this set, so to the model that owns it.
    pub(crate) fn id(&self) -> u64 {
        self.id
    }

    /// Replaces the rest shape of every potential; `rest` has been checked.
    pub(crate) fn set_rest_shape(&mut self, rest: &[[T; N]]) -> Result<()> {
        for a in &mut self.assemblies {
            a.set_rest_shape(rest)?;
        }
        Ok(())
    }

    /// The summed `E_h` of every potential, in order. Lengths have been checked.
    pub(crate) fn energy(&self, ws: &mut Workspace<T, M, N>, x: &[[T; N]], t: T) -> T {
        let mut parts = ws.prepare(self.id, self.assemblies.len(), self.rows);
        let mut e = T::ZERO;
        for (k, a) in self.assemblies.iter().enumerate() {
            e += executors().energy(a, x, t, &mut parts, k);
        }
        e + executors().boundary(&self.assemblies, x, t, None)
    }

    /// Writes the summed `-∇E_h` of every potential into `force` (zero without potentials)
    /// and returns the summed energy where `sum` asks for it. Lengths have been checked.
    pub(crate) fn force(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        sum: EnergySum,
    ) -> Option<T> {
        if self.assemblies.is_empty() {
            force.fill([T::ZERO; N]);
            return (sum == EnergySum::Summed).then_some(T::ZERO);
        }
        let mut parts = ws.prepare(self.id, self.assemblies.len(), self.rows);
        let exec = executors();
        let e = match &self.fused {
            Some(fused) => exec.fused_force(fused, &self.assemblies, &mut parts, x, t, force, sum),
            None => self.force_one_by_one(&mut parts, x, t, force, sum),
        };
        // After every potential's pass, so that fused and one by one stay the same sums.
        let boundary = exec.boundary(&self.assemblies, x, t, Some(force));
        e.map(|e| e + boundary)
    }

    /// [`PotentialSet::force`] without the fused pass, one potential after another.
    fn force_one_by_one(
        &self,
        parts: &mut Parts<'_, T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        sum: EnergySum,
    ) -> Option<T> {
        let mut e = T::ZERO;
        for (k, a) in self.assemblies.iter().enumerate() {
            let write = if k == 0 {
                ForceWrite::Overwrite
            } else {
                ForceWrite::Add
            };
            if let Some(ek) = executors().force(a, x, t, force, write, parts, k, sum) {
                e += ek;
            }
        }
        (sum == EnergySum::Summed).then_some(e)
    }

    /// The summed `H v` of every potential into `out` ([`hessian_vec`]); returns whether it
    /// is finite. Inputs have been checked.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn hessian_vec(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        v: &[[T; N]],
        out: &mut [[T; N]],
        free: Free<'_>,
    ) -> bool {
        if self.assemblies.is_empty() {
            out.fill([T::ZERO; N]);
            return true;
        }
        executors().hessian_vec(&self.assemblies, self.id, ws, x, t, v, out, free)
    }

    /// The summed Hessian of every potential, free nodes only ([`hessian::hessian`]), on
    /// a grid of `nodes` nodes: a new matrix, or written into `out` (which keeps its storage
    /// where it has this set's pattern). Inputs have been checked.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn hessian(
        &self,
        ws: &mut Workspace<T, M, N>,
        nodes: usize,
        x: &[[T; N]],
        t: T,
        projection: Projection,
        free: Free<'_>,
        out: Option<&mut SparseHessian<T, N>>,
    ) -> Option<SparseHessian<T, N>> {
        if self.assemblies.is_empty() {
            let empty =
                SparseHessian::from_parts(nodes, vec![0; nodes + 1], Vec::new(), Vec::new());
            return match out {
                Some(h) => {
                    *h = empty;
                    None
                }
                None => Some(empty),
            };
        }
        executors().hessian(&self.assemblies, self.id, ws, x, t, projection, free, out)
    }
}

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
    /// and returns the summed energy where `sum` asks for it, and with `check` whether the
    /// force is finite: each row checked as the walk writes it, while it is in cache (a pass
    /// over the whole force afterwards reads it back from memory on large grids); `true`
    /// without `check`. Lengths have been checked.
    pub(crate) fn force(
        &self,
        ws: &mut Workspace<T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        sum: EnergySum,
        check: bool,
    ) -> (Option<T>, bool) {
        if self.assemblies.is_empty() {
            force.fill([T::ZERO; N]);
            return ((sum == EnergySum::Summed).then_some(T::ZERO), true);
        }
        let mut parts = ws.prepare(self.id, self.assemblies.len(), self.rows);
        let exec = executors();
        // The boundary correction below changes rows after the walk has checked them.
        let corrected = self.assemblies.iter().any(|a| a.plan.corrects_boundary());
        let walk_checks = check && !corrected;
        let (e, mut finite) = match &self.fused {
            Some(fused) => exec.fused_force(
                fused,
                &self.assemblies,
                &mut parts,
                x,
                t,
                force,
                sum,
                walk_checks,
            ),
            None => self.force_one_by_one(&mut parts, x, t, force, sum, walk_checks),
        };
        // After every potential's pass, so that fused and one by one stay the same sums.
        let boundary = exec.boundary(&self.assemblies, x, t, Some(force));
        if check && corrected {
            finite = all_finite(force.as_flattened());
        }
        (e.map(|e| e + boundary), finite)
    }

    /// [`PotentialSet::force`] without the fused pass, one potential after another; the last
    /// one's walk checks the force where `check` asks.
    fn force_one_by_one(
        &self,
        parts: &mut Parts<'_, T, M, N>,
        x: &[[T; N]],
        t: T,
        force: &mut [[T; N]],
        sum: EnergySum,
        check: bool,
    ) -> (Option<T>, bool) {
        let (mut e, mut finite) = (T::ZERO, true);
        let last = self.assemblies.len() - 1;
        for (k, a) in self.assemblies.iter().enumerate() {
            let write = if k == 0 {
                ForceWrite::Overwrite
            } else {
                ForceWrite::Add
            };
            let check = check && k == last;
            let (ek, fk) = executors().force(a, x, t, force, write, check, parts, k, sum);
            if let Some(ek) = ek {
                e += ek;
            }
            finite &= fk;
        }
        ((sum == EnergySum::Summed).then_some(e), finite)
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

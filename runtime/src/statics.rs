//! Statics: the equilibrium of a model under its loads and pins, `F_int(x) + m g = 0` at the
//! free nodes, as the minimiser of `E_h(x) − Σ m ⟨g, x⟩` by Newton's method with projected
//! Hessians, a line search and a Levenberg–Marquardt shift ([`crate::newton`]).

use crate::error::{Result, StatePart};
use crate::model::Model;
use crate::newton::{Increment, Newton, NewtonOptions, NewtonReport};
use crate::real::Real;

impl<T: Real, const M: usize, const N: usize> Model<T, M, N> {
    /// Moves the free nodes of `x` to an equilibrium at time `t` (pinned nodes stay where `x`
    /// has them), starting from `x`; reports iterations and the residual in force units.
    ///
    /// A minimiser of the energy, not any equilibrium: each iteration decreases
    /// `E_h − Σ m ⟨g, x⟩`. Fails with `NewtonNotConverged` at the iteration cap and
    /// `NewtonStalled` where no step lowers a residual above the rounding floor (`x` then
    /// holds the last iterate), and as the energy and Hessian do on bad input.
    pub fn equilibrium(
        &self,
        x: &mut [[T; N]],
        t: T,
        options: &NewtonOptions,
    ) -> Result<NewtonReport> {
        crate::model::check_time(t)?;
        self.grid().check_len(x.len(), StatePart::Position)?;
        let rest = x.to_vec();
        let inc = Increment {
            t,
            a: T::ZERO,
            target: &rest,
            b: T::ZERO,
            anchor: &rest,
            regularise: true,
            single_step: false,
        };
        Newton::default().minimise(self, &inc, x, options)
    }
}

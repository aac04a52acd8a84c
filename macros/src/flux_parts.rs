//! The parts a kernel splits a flux's adjoint into to add it, shared by the code that emits the
//! additions (`body`) and the rest cache (`rest_cache`), which keeps what they read of the rest
//! shape.

use crate::ir::{Ax, Dag, Id, Op};

/// How `flux += adj` is spelled (see `Gen::accumulate` in `body`): the pieces of a sum of
/// adjoints, each read with the kernel helper that avoids building a vector only to add it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// `axpy(flux, s, v)`.
    Axpy(Id, Id),
    /// `axpy_unit(flux, s, v, n)`.
    AxpyUnit(Id, Id, Id),
    /// `flux[ax] += s`.
    Component(Ax, Id),
    /// `accumulate(flux, v)`.
    Whole(Id),
}

impl Part {
    /// The nodes whose values the piece reads.
    pub fn operands(self) -> Vec<Id> {
        match self {
            Part::Axpy(s, v) => vec![s, v],
            Part::AxpyUnit(s, v, n) => vec![s, v, n],
            Part::Component(_, s) | Part::Whole(s) => vec![s],
        }
    }
}

/// The pieces of `flux += adj`, in emission order.
pub fn flux_parts(dag: &Dag, adj: Id) -> Vec<Part> {
    let mut out = Vec::new();
    let mut stack = vec![adj];
    while let Some(id) = stack.pop() {
        match *dag.op(id) {
            Op::Add(a, b) => {
                // Depth first, left before right.
                stack.push(b);
                stack.push(a);
            }
            Op::Scale(s, v) => out.push(Part::Axpy(s, v)),
            Op::NormGrad(s, v, n) => out.push(Part::AxpyUnit(s, v, n)),
            Op::Basis(ax, s) => out.push(Part::Component(ax, s)),
            _ => out.push(Part::Whole(id)),
        }
    }
    out
}

//! Work–precision measurement on a tiny problem: errors shrink at each integrator's order,
//! explicit and implicit, f32 stops short of f64, force evaluations and Hessian assemblies are
//! what the integrators do, and implicit steps stay finite far past the explicit limit.

// The shared hand-written potentials index small const dimensions like the formulas do.
#![allow(clippy::needless_range_loop)]

use crate::common::Stretch;
use frechet_runtime::measure::{
    Failure, IntegratorKind, ModelFactory, Precision, Sweep, WorkPrecision,
};
use frechet_runtime::{Error, Grid, Model, ModelBuilder, Real, Result};

/// A chain of six nodes in the plane, held at one end, falling from the horizontal: smooth,
/// nonlinear, and cheap enough for a reference at a tiny step.
struct Chain;

impl ModelFactory<1, 2> for Chain {
    fn builder<T: Real>(&self) -> Result<ModelBuilder<T, 1, 2>> {
        let grid = Grid::from_box_cells([T::ZERO], [T::ONE], [5])?;
        Ok(Model::builder(grid)
            .rest_shape(|q: &[T; 1]| [q[0], T::ZERO])
            .potential(Stretch {
                c: [T::from_f64(20.0)],
            })
            .gravity([T::ZERO, T::from_f64(-9.81)])
            .pin_nodes([0]))
    }
}

const DTS: [f64; 4] = [4e-3, 2e-3, 1e-3, 5e-4];

fn sweep() -> WorkPrecision {
    let table = Sweep::new(0.5, DTS).run(&Chain).unwrap();
    println!("{table}");
    table
}

/// The convergence order between successive steps: log2 of the error ratio when dt halves.
fn orders(table: &WorkPrecision, kind: IntegratorKind, precision: Precision) -> Vec<f64> {
    let errors: Vec<f64> = table.series(kind, precision).map(|r| r.max_error).collect();
    errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect()
}

#[test]
fn errors_shrink_at_each_integrators_order() {
    let table = sweep();
    assert!(table.reference_error < 1e-12, "{}", table.reference_error);
    for kind in IntegratorKind::EXPLICIT {
        let orders = orders(&table, kind, Precision::F64);
        println!("{kind}: orders {orders:.2?}");
        let nominal = kind.order() as f64;
        for p in orders {
            assert!(p > 0.8 * nominal, "{kind}: order {p:.2} < 0.8 × {nominal}");
        }
    }
}

#[test]
fn implicit_errors_shrink_at_their_order() {
    // The smooth chain at the same steps: far below its oscillation period, where the
    // asymptotic order shows; the Newton tolerance (1e-6 of the forces) is far below the
    // smallest error here.
    let table = Sweep::new(0.5, DTS)
        .integrators(IntegratorKind::IMPLICIT)
        .precisions([Precision::F64])
        .run(&Chain)
        .unwrap();
    println!("{table}");
    for kind in IntegratorKind::IMPLICIT {
        assert!(table
            .series(kind, Precision::F64)
            .all(|r| r.failure.is_none()));
        let orders = orders(&table, kind, Precision::F64);
        println!("{kind}: orders {orders:.3?}");
        let nominal = kind.order() as f64;
        for p in orders {
            assert!(
                (p - nominal).abs() < 0.2,
                "{kind}: order {p:.3}, nominal {nominal}"
            );
        }
    }
}

#[test]
fn f32_error_floors_above_f64() {
    let table = sweep();
    let last = |kind, precision| {
        table
            .series(kind, precision)
            .last()
            .map(|r| r.max_error)
            .unwrap()
    };
    let f64_error = last(IntegratorKind::Rk4, Precision::F64);
    let f32_error = last(IntegratorKind::Rk4, Precision::F32);
    println!(
        "RK4 at dt = {}: f64 {f64_error:.2e}, f32 {f32_error:.2e}",
        DTS[3]
    );
    // Rounding to 24 bits over a thousand steps leaves errors near 1e-6 of positions of size
    // 1, far above what f64 RK4 reaches at the same step.
    assert!(f32_error > 1e-7 && f32_error > 100.0 * f64_error);
    // And halving the step no longer buys RK4's factor 16 in f32.
    let orders = orders(&table, IntegratorKind::Rk4, Precision::F32);
    assert!(*orders.last().unwrap() < 2.0, "{orders:?}");
}

#[test]
fn force_evaluations_follow_the_integrator() {
    let table = sweep();
    for r in &table.runs {
        let (forces, hessians) = (r.force_evaluations, r.hessian_evaluations);
        match r.integrator {
            IntegratorKind::SymplecticEuler => assert_eq!(forces, r.steps),
            // One per step, plus the evaluation at the start that every later step reuses.
            IntegratorKind::VelocityVerlet => assert_eq!(forces, r.steps + 1),
            IntegratorKind::Rk4 => assert_eq!(forces, 4 * r.steps),
            // One Newton step: the force at the start, one assembly, the force at the end.
            IntegratorKind::LinearisedBackwardEuler => {
                assert_eq!((forces, hessians), (2 * r.steps, r.steps), "{r:?}")
            }
            // The force at the start of each solve and at most two per assembly (one after a
            // line search; two where the decrease is below rounding and the residual judges).
            IntegratorKind::BackwardEuler | IntegratorKind::Bdf2 => {
                assert!(hessians >= r.steps, "{r:?}");
                assert!(
                    forces > r.steps && forces <= r.steps + 2 * hessians,
                    "{r:?}"
                );
            }
        }
        if !r.integrator.is_implicit() {
            assert_eq!(hessians, 0, "{r:?}");
        }
        assert_eq!(r.steps, (0.5 / r.dt).round() as usize);
    }
}

#[test]
fn csv_has_a_line_per_run() {
    let table = Sweep::new(0.1, [1e-2, 5e-3])
        .precisions([Precision::F64])
        .run(&Chain)
        .unwrap();
    let mut csv = Vec::new();
    table.write_csv(&mut csv).unwrap();
    let csv = String::from_utf8(csv).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + IntegratorKind::ALL.len() * 2);
    assert!(lines[0].starts_with("integrator,precision,dt,steps,force_evaluations,wall_s"));
    assert!(lines[1].starts_with("symplectic Euler,f64,1e-2,10,10,"));
}

#[test]
fn bad_sweeps_are_refused() {
    let bad = |sweep: Sweep| sweep.run(&Chain).unwrap_err();
    assert!(matches!(
        bad(Sweep::new(0.1, [])),
        Error::BadParameter {
            what: "number of time steps to try",
            ..
        }
    ));
    assert!(matches!(
        bad(Sweep::new(0.1, [1e-2, 0.0])),
        Error::BadTimeStep { dt } if dt == 0.0
    ));
    assert!(matches!(
        bad(Sweep::new(0.1, [-1e-3])),
        Error::BadTimeStep { .. }
    ));
    assert!(matches!(
        bad(Sweep::new(0.1, [f64::NAN])),
        Error::BadTimeStep { .. }
    ));
    for t in [0.0, -1.0, f64::INFINITY] {
        assert!(matches!(
            bad(Sweep::new(t, [1e-2])),
            Error::BadParameter {
                what: "final time",
                ..
            }
        ));
    }
    assert!(matches!(
        bad(Sweep::new(0.1, [1e-2]).integrators([])),
        Error::BadParameter { .. }
    ));
}

#[test]
fn a_run_that_blows_up_is_a_result() {
    // Far past the stability limit (about 0.03 here), f32 overflows within the run.
    // Each integrator, whichever way its step fails (a non-finite value or energy).
    let table = Sweep::new(5.0, [0.1])
        .integrators(IntegratorKind::EXPLICIT)
        .precisions([Precision::F32])
        .run(&Chain)
        .unwrap();
    assert_eq!(table.runs.len(), IntegratorKind::EXPLICIT.len());
    for run in &table.runs {
        assert!(
            run.max_error.is_infinite() && run.rms_error.is_infinite(),
            "{run:?}"
        );
        assert!(!run.energy_drift.is_finite());
        assert_eq!(run.failure, Some(Failure::BlewUp));
    }
}

#[test]
fn implicit_steps_stay_finite_past_the_explicit_limit() {
    // The step that blows every explicit integrator up above, in both precisions: L-stable
    // steps damp the chain's fast modes instead, so every run ends finite, with a Newton solve
    // (an assembly at least) every step.
    let table = Sweep::new(5.0, [0.1])
        .integrators(IntegratorKind::IMPLICIT)
        .run(&Chain)
        .unwrap();
    assert_eq!(table.runs.len(), 2 * IntegratorKind::IMPLICIT.len());
    for run in &table.runs {
        assert_eq!(run.failure, None, "{run:?}");
        assert!(
            run.max_error.is_finite() && run.energy_drift.is_finite(),
            "{run:?}"
        );
        assert!(run.hessian_evaluations >= run.steps, "{run:?}");
    }
}

#[test]
fn per_integrator_steps_replace_the_sweeps() {
    let implicit = [0.05, 0.025];
    let table = Sweep::new(0.1, [1e-2])
        .dts_for([IntegratorKind::Bdf2], implicit)
        .integrators([IntegratorKind::VelocityVerlet, IntegratorKind::Bdf2])
        .precisions([Precision::F64])
        .reference_refinement(4)
        .run(&Chain)
        .unwrap();
    let dts = |kind| -> Vec<f64> { table.series(kind, Precision::F64).map(|r| r.dt).collect() };
    assert_eq!(dts(IntegratorKind::VelocityVerlet), [1e-2]);
    assert_eq!(dts(IntegratorKind::Bdf2), implicit);
    // The reference's step is the sweep's smallest over every integrator, refined.
    assert!((table.reference_dt - 1e-2 / 4.0).abs() < 1e-15);
    assert!(matches!(
        Sweep::new(0.1, [1e-2])
            .dts_for([IntegratorKind::Bdf2], [0.0])
            .run(&Chain)
            .unwrap_err(),
        Error::BadTimeStep { .. }
    ));
}

#[test]
fn step_failures_are_results_and_other_errors_are_not() {
    // What a sweep records as a failed run (and goes on) and what it passes on: a Newton
    // solve that fails even on halved steps is the integrator failing at that dt, like a
    // blow-up; a bad input is the caller's.
    use frechet_runtime::solve::LinearError;
    use frechet_runtime::StatePart;
    let not_converged = [
        Error::NewtonNotConverged {
            t: 0.1,
            iterations: 100,
            residual: 1.0,
            tolerance: 1e-6,
        },
        Error::LineSearchFailed {
            t: 0.1,
            iterations: 3,
            residual: 1.0,
        },
        Error::LinearSolve {
            t: 0.1,
            source: LinearError::NotPositiveDefinite,
        },
    ];
    for e in &not_converged {
        assert_eq!(Failure::of(e), Some(Failure::NotConverged), "{e}");
    }
    let blown_up = Error::NonFiniteStep {
        t: 0.1,
        dt: 0.1,
        part: StatePart::Position,
        node: 3,
        component: 1,
    };
    assert_eq!(Failure::of(&blown_up), Some(Failure::BlewUp));
    assert_eq!(Failure::of(&Error::BadTimeStep { dt: -1.0 }), None);
}

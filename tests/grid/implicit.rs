//! Implicit integration and statics with the built-ins: backward Euler never blows up and
//! never gains energy from stiffness 1e0 to 1e9 and steps from 1e-6 to 1/24; the observed
//! orders of backward Euler (1) and BDF2 (2); the stiff catenary's sag against the
//! inextensible catenary; the direct and the iterative solver agree.

#![allow(clippy::needless_range_loop)]

#[path = "../../examples/common/catenary.rs"]
mod catenary;

use catenary::catenary_sag;
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{
    Error, Grid, Implicit, Integrator, LinearSolver, Model, NewtonOptions, NewtonReport, State,
    VelocityVerlet,
};

/// A small sheet in R^3 (stretch, shear, bending of stiffness `k`), pinned along one edge,
/// started from a smooth deformation of its rest shape with a swirl of velocity: no loads, no
/// damping, so its total energy is what backward Euler may only lose.
fn sheet<T: frechet::Real>(k: f64, nodes: usize) -> (Model<T, 2, 3>, State<T, 3>) {
    let c = |x: f64| T::from_f64(x);
    let grid = Grid::<T, 2>::from_box_nodes([c(0.0); 2], [c(1.0); 2], [nodes, nodes]).unwrap();
    let h = 0.5 / nodes as f64;
    let model = Model::builder(grid)
        .rest_shape(move |q: &[T; 2]| [q[0], T::ZERO, q[1]])
        .potential(Stretch::new([c(k); 2]))
        .potential(Shear::new([[c(0.1 * k); 2]; 2]))
        .potential(Bending::new([c(1e-3 * k); 2]))
        .pin_where(move |q: &[T; 2]| q[1].to_f64() < h)
        .build()
        .unwrap();
    let mut state = model.rest_state();
    for i in model.grid().nodes() {
        let q = model.grid().q(i);
        let (u, w) = (q[0].to_f64(), q[1].to_f64());
        if w < h {
            continue;
        }
        state.x[i][1] = c(0.1 * w * w * (3.0 * u).sin());
        state.x[i][0] = c(u + 0.02 * w * (2.0 * w).cos());
        state.v[i] = [c(-0.3 * w), c(0.5 * u * w), c(0.2 * w)];
    }
    (model, state)
}

fn finite<T: frechet::Real>(s: &State<T, 3>) -> bool {
    s.x.iter().chain(&s.v).flatten().all(|x| x.is_finite())
}

/// Steps of backward Euler over the grid of stiffnesses and steps: every state finite, the
/// total energy never above the step's start (to rounding of its size).
fn stability<T: frechet::Real>(stiffnesses: &[f64], steps: &[f64], relative_slack: f64) {
    for &k in stiffnesses {
        for &dt in steps {
            let (model, mut state) = sheet::<T>(k, 6);
            let mut be = Implicit::backward_euler(&model);
            let mut e = model.total_energy(&state).unwrap().to_f64();
            for step in 0..4 {
                match be.step(&model, &mut state, T::from_f64(dt)) {
                    Ok(()) => {}
                    // A typed refusal is allowed (f32 at the extremes); a non-finite state is not.
                    Err(
                        err @ (Error::NewtonNotConverged { .. }
                        | Error::NewtonStalled { .. }
                        | Error::LineSearchFailed { .. }),
                    ) => {
                        assert!(
                            T::EPSILON.to_f64() > 1e-10,
                            "k {k:e}, dt {dt:e}, step {step}: {err}"
                        );
                        break;
                    }
                    Err(err) => panic!("k {k:e}, dt {dt:e}, step {step}: {err}"),
                }
                assert!(finite(&state), "k {k:e}, dt {dt:e}: non-finite state");
                let next = model.total_energy(&state).unwrap().to_f64();
                assert!(
                    next <= e + relative_slack * e.abs().max(1e-300),
                    "k {k:e}, dt {dt:e}, step {step}: total energy {e:e} -> {next:e}"
                );
                e = next;
            }
        }
    }
}

#[test]
fn backward_euler_is_stable_and_dissipative_f64() {
    let stiffnesses = [1e0, 1e3, 1e6, 1e9];
    let steps = [1e-6, 1e-4, 1e-2, 1.0 / 24.0];
    stability::<f64>(&stiffnesses, &steps, 1e-9);
}

#[test]
fn backward_euler_is_stable_and_dissipative_f32() {
    stability::<f32>(&[1e0, 1e3, 1e6], &[1e-4, 1e-2, 1.0 / 24.0], 1e-4);
}

/// A sheet folded flat onto itself, and one collapsed to a point: Newton either converges or
/// says it did not, and the state stays finite.
#[test]
fn folded_and_collapsed_states_converge_or_fail_typed() {
    for case in ["folded", "collapsed"] {
        let (model, mut state) = sheet::<f64>(1e4, 6);
        for i in model.grid().nodes() {
            if model.pinned().contains(&i) {
                continue;
            }
            let q = model.grid().q(i);
            state.x[i] = match case {
                "folded" => [q[0], 1e-9 * q[1], 0.2 - (q[1] - 0.2).abs()],
                _ => [0.5, 0.0, 0.1],
            };
            state.v[i] = [0.0; 3];
        }
        let mut be = Implicit::backward_euler(&model);
        for _ in 0..3 {
            match be.step(&model, &mut state, 1.0 / 60.0) {
                Ok(()) => assert!(finite(&state), "{case}"),
                Err(e) => {
                    assert!(
                        matches!(
                            e,
                            Error::NewtonNotConverged { .. }
                                | Error::NewtonStalled { .. }
                                | Error::LineSearchFailed { .. }
                                | Error::LinearSolve { .. }
                        ),
                        "{case}: {e}"
                    );
                    assert!(finite(&state), "{case}: state left finite");
                    break;
                }
            }
        }
    }
}

/// A string of 9 nodes swinging in a plane of R^3, gravity on, one end pinned: smooth, so the
/// methods meet their orders. The error at `T = 0.4` against a run of the same method at a
/// step 64 times smaller, at `dt0/2` and `dt0/4`.
fn observed_order(make: fn(&Model<f64, 1, 3>) -> Implicit<f64, 3>, dt0: f64) -> f64 {
    let grid = Grid::<f64, 1>::from_box_nodes([0.0], [1.0], [9]).unwrap();
    let model = Model::builder(grid)
        .rest_shape(|q: &[f64; 1]| [q[0], 0.0, 0.0])
        .potential(Stretch::new([50.0]))
        .potential(Bending::new([1e-3]))
        .gravity([0.0, -9.81, 0.0])
        .pin_nodes([0])
        .build()
        .unwrap();
    let run = |dt: f64| {
        let mut state = model.rest_state();
        let mut integrator = make(&model);
        let steps = (0.4 / dt).round() as usize;
        let tight = NewtonOptions {
            relative: 1e-10,
            absolute: 1e-14,
            ..NewtonOptions::default()
        };
        integrator = integrator.with_options(tight);
        for _ in 0..steps {
            integrator.step(&model, &mut state, dt).unwrap();
        }
        state.x
    };
    let reference = run(dt0 / 64.0);
    let error = |x: Vec<[f64; 3]>| {
        x.iter()
            .zip(&reference)
            .map(|(a, b)| (0..3).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>().sqrt())
            .fold(0.0f64, f64::max)
    };
    let errors: Vec<f64> = [dt0, dt0 / 2.0, dt0 / 4.0]
        .iter()
        .map(|&dt| error(run(dt)))
        .collect();
    // The order between the two finer steps, where the asymptotic regime is reached.
    (errors[1] / errors[2]).log2()
}

#[test]
fn backward_euler_is_first_order() {
    let p = observed_order(Implicit::backward_euler, 0.02);
    assert!((p - 1.0).abs() <= 0.1, "observed order {p}");
}

#[test]
fn linearised_backward_euler_is_first_order() {
    let p = observed_order(Implicit::linearised, 0.02);
    assert!((p - 1.0).abs() <= 0.1, "observed order {p}");
}

frechet::potential! {
    /// Springs to the rest shape's value and first derivatives: quadratic in `r`, so its
    /// force is linear and its Hessian the same at every state.
    struct Quadratic {
        c: scalar,
        w: scalar,
    }
    density = sum(j) c * |d(r, j) - d(s, j)|^2 + w * |r - s|^2;
}

/// Where the force is linear, one Newton step from `x_n` (Baraff–Witkin's linearised step)
/// is backward Euler's step itself, and like it dissipates energy at any step: a sheet of the
/// quadratic potential, deformed and swirling, no loads, at a thousand times the explicit
/// stable step.
#[test]
fn the_linearised_step_is_backward_euler_where_the_force_is_linear() {
    let (deformed, _) = sheet::<f64>(1.0, 8);
    let model = Model::builder(deformed.grid().clone())
        .rest_shape(|q: &[f64; 2]| [q[0], 0.0, q[1]])
        .potential(Quadratic::new(1e4, 10.0))
        .pin_nodes([0, 1, 2])
        .build()
        .unwrap();
    let mut start = model.rest_state();
    for i in model.grid().nodes().filter(|&i| model.is_free(i)) {
        let q = model.grid().q(i);
        start.x[i][1] = 0.1 * (3.0 * q[0]).sin() * q[1];
        start.v[i] = [-0.3 * q[1], 0.5 * q[0] * q[1], 0.2];
    }
    let dt = 1e3 * model.stable_time_step(&start).unwrap();
    let tight = NewtonOptions {
        relative: 1e-13,
        absolute: 1e-15,
        ..NewtonOptions::default()
    };
    let (mut linearised, mut converged) = (start.clone(), start.clone());
    let mut one_step = Implicit::linearised(&model);
    let mut newton = Implicit::backward_euler(&model).with_options(tight);
    let mut energy = model.total_energy(&start).unwrap();
    for step in 0..50 {
        one_step.step(&model, &mut linearised, dt).unwrap();
        newton.step(&model, &mut converged, dt).unwrap();
        let gap = largest_gap(&linearised, &converged);
        assert!(
            gap <= 1e-9,
            "step {step}: {gap:e} from backward Euler's step"
        );
        let e = model.total_energy(&linearised).unwrap();
        assert!(
            e <= energy * (1.0 + 1e-12),
            "step {step}: energy {e:e} after {energy:e}"
        );
        energy = e;
    }
    // Dissipated, not merely bounded: backward Euler damps what a step this long cannot
    // resolve.
    assert!(energy < 0.5 * model.total_energy(&start).unwrap());
}

#[test]
fn bdf2_is_second_order() {
    // Steps of 5 ms and less: BDF2 reaches its asymptotic regime later than backward Euler.
    let p = observed_order(Implicit::bdf2, 0.01);
    assert!((p - 2.0).abs() <= 0.1, "observed order {p}");
}

/// The hanging cable of 65 nodes, rest length 1 between pins 0.8 apart, from the straight
/// slack line, by statics.
fn cable_sag(stiffness: f64, solver: LinearSolver) -> (f64, Vec<[f64; 3]>, NewtonReport) {
    let nodes = 65;
    let grid = Grid::<f64, 1>::from_box_nodes([0.0], [1.0], [nodes]).unwrap();
    let model = Model::builder(grid)
        .rest_shape(|q: &[f64; 1]| [q[0], 0.0, 0.0])
        .potential(Stretch::new([stiffness]))
        .gravity([0.0, -9.81, 0.0])
        .pin_nodes([0, nodes - 1])
        .build()
        .unwrap();
    let mut x: Vec<[f64; 3]> = (0..nodes)
        .map(|i| [0.8 * i as f64 / (nodes - 1) as f64, 0.0, 0.0])
        .collect();
    let options = NewtonOptions {
        relative: 1e-8,
        max_iterations: 200,
        solver,
        ..NewtonOptions::default()
    };
    let report = model.equilibrium(&mut x, 0.0, &options).unwrap();
    let sag = -x.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    (sag, x, report)
}

#[test]
fn the_stiff_catenary_approaches_the_inextensible_one() {
    let want = catenary_sag(1.0, 0.8);
    let mut previous = f64::INFINITY;
    for k in [1e2, 1e4, 1e6] {
        let (sag, _, report) = cable_sag(k, LinearSolver::Cholesky);
        let error = (sag - want).abs() / want;
        // Below the tolerance, or at the floor the rounding of the forces sets (stiff
        // forces of size `c` balance a weight of 0.15 here).
        let (residual, scale) = (report.residual, report.scale);
        assert!(
            residual <= 1e-8 * scale || (report.at_rounding && residual <= 1e-6 * scale),
            "k {k:e}: {report:?}"
        );
        assert!(
            error < previous,
            "k {k:e}: error {error:e} not below {previous:e}"
        );
        previous = error;
        if k >= 1e6 {
            assert!(
                error <= 5e-3,
                "k {k:e}: sag {sag} against {want} ({error:e})"
            );
        }
    }
}

/// A sheet hung by two corners, stiff in stretch (1e4) and soft in bending (1e-4): a
/// stiffness ratio beyond what `f32` resolves.
fn hung_sheet<T: frechet::Real>() -> Model<T, 2, 3> {
    let c = |x: f64| T::from_f64(x);
    let grid = Grid::<T, 2>::from_box_cells([T::ZERO; 2], [T::ONE; 2], [16, 16]).unwrap();
    Model::builder(grid)
        .rest_shape(|q: &[T; 2]| [q[0], T::ZERO, q[1]])
        .potential(Stretch::new([c(1e4); 2]))
        .potential(Bending::new([c(1e-4); 2]))
        .mass_density(c(0.2))
        .gravity([T::ZERO, c(-9.81), T::ZERO])
        .pin_nodes([0, 16])
        .build()
        .unwrap()
}

/// The largest component of the net force (internal and weight) on a free node at `x`.
fn net_force<T: frechet::Real>(model: &Model<T, 2, 3>, x: &[[T; 3]]) -> f64 {
    let mut force = vec![[T::ZERO; 3]; x.len()];
    model.internal_force(x, T::ZERO, &mut force).unwrap();
    let weight = model.loads().gravity;
    let mut largest = 0.0f64;
    for i in model.grid().nodes().filter(|&i| model.is_free(i)) {
        for d in 0..3 {
            let net = force[i][d] + model.masses()[i] * weight[d];
            largest = largest.max(net.to_f64().abs());
        }
    }
    largest
}

/// Statics in `f32` on a system too ill-conditioned for it either reaches the floor the
/// rounding sets (sampled as the `f32` residual of the `f64` equilibrium rounded to `f32`) or
/// says it stalled above it: it never calls a residual far above that floor the rounding.
#[test]
fn f32_statics_reaches_the_rounding_floor_or_says_it_stalled() {
    let double = hung_sheet::<f64>();
    let mut x = double.rest_state().x;
    let options = NewtonOptions {
        max_iterations: 400,
        ..NewtonOptions::default()
    };
    let report = double.equilibrium(&mut x, 0.0, &options).unwrap();
    assert!(!report.at_rounding, "{report:?}");
    let single = hung_sheet::<f32>();
    let rounded: Vec<[f32; 3]> = x.iter().map(|p| p.map(|c| c as f32)).collect();
    let floor = net_force(&single, &rounded);
    let mut y = single.rest_state().x;
    match single.equilibrium(&mut y, 0.0, &options) {
        Ok(report) => {
            let residual = net_force(&single, &y);
            let tolerance = options.relative * report.scale;
            assert!(
                residual <= tolerance.max(8.0 * floor),
                "{report:?}: residual {residual:e}, floor {floor:e}"
            );
        }
        Err(Error::NewtonStalled {
            residual,
            floor: estimate,
            ..
        }) => assert!(
            residual > 8.0 * floor && residual > estimate,
            "stalled at {residual:e}, floor {floor:e} (estimated {estimate:e})"
        ),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn direct_and_iterative_solvers_agree() {
    let (_, direct, report) = cable_sag(1e4, LinearSolver::Cholesky);
    let scale = report.scale;
    for solver in [
        LinearSolver::ConjugateGradient {
            relative_tolerance: 1e-12,
            max_iterations: 10_000,
        },
        LinearSolver::MixedCholesky {
            relative_tolerance: 1e-12,
        },
    ] {
        let (_, other, _) = cable_sag(1e4, solver);
        let size = direct.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        for (a, b) in direct.iter().zip(&other) {
            for d in 0..2 {
                assert!(
                    (a[d] - b[d]).abs() <= 1e-8 * size,
                    "{solver:?}: {a:?} vs {b:?} (force scale {scale:e})"
                );
            }
        }
    }
}

/// An `f32` factorisation refined in `f64` (the direct solver `Auto` picks for large systems)
/// takes backward Euler on a stiff sheet to the minimisers `f64` factorisations reach, in as
/// many iterations give or take one a step, and reports its refinements.
/// Ten backward Euler steps of 1/60 s from `start` with `options`, every one converged as
/// Newton's steps converge (below the default tolerance, or at the rounding): the end state
/// and each step's report.
fn converged_frames(
    model: &Model<f64, 2, 3>,
    start: &State<f64, 3>,
    options: NewtonOptions,
) -> (State<f64, 3>, Vec<NewtonReport>) {
    let mut be = Implicit::backward_euler(model).with_options(options);
    let mut state = start.clone();
    let mut reports = Vec::new();
    for _ in 0..10 {
        be.step(model, &mut state, 1.0 / 60.0).unwrap();
        let report = be.last_report().unwrap();
        let tolerance = NewtonOptions::default().relative * report.scale;
        assert!(
            report.residual <= tolerance || report.at_rounding,
            "{options:?}: {report:?}"
        );
        reports.push(report);
    }
    (state, reports)
}

/// The largest difference of a position component between `a` and `b`.
fn largest_gap(a: &State<f64, 3>, b: &State<f64, 3>) -> f64 {
    a.x.iter()
        .zip(&b.x)
        .flat_map(|(a, b)| (0..3).map(move |d| (a[d] - b[d]).abs()))
        .fold(0.0f64, f64::max)
}

#[test]
fn mixed_precision_factorisations_reach_the_double_precision_answer() {
    let (model, start) = sheet::<f64>(1e4, 12);
    let run = |solver: LinearSolver| {
        let options = NewtonOptions {
            solver,
            ..NewtonOptions::default()
        };
        let (state, reports) = converged_frames(&model, &start, options);
        let iterations: Vec<usize> = reports.iter().map(|r| r.iterations).collect();
        let refinements: usize = reports.iter().map(|r| r.linear_iterations).sum();
        (state, iterations, refinements)
    };
    let (double, double_iterations, none) = run(LinearSolver::Cholesky);
    let (mixed, mixed_iterations, refinements) = run(LinearSolver::MixedCholesky {
        relative_tolerance: 1e-8,
    });
    assert_eq!(none, 0);
    assert!(refinements > 0, "no refinement: not the f32 factor");
    for (d, m) in double_iterations.iter().zip(&mixed_iterations) {
        assert!(
            d.abs_diff(*m) <= 1,
            "{double_iterations:?} vs {mixed_iterations:?}"
        );
    }
    let gap = largest_gap(&double, &mixed);
    assert!(gap < 1e-8, "positions differ by {gap:e}");
}

/// Options a Newton solve cannot run with are typed errors, not a silent default.
#[test]
fn bad_newton_options_are_refused() {
    let (model, start) = sheet::<f64>(1e2, 6);
    let defaults = NewtonOptions::default();
    let bad = [
        NewtonOptions {
            relative: f64::NAN,
            ..defaults
        },
        NewtonOptions {
            relative: 0.0,
            absolute: 0.0,
            ..defaults
        },
        NewtonOptions {
            chord_below: -1.0,
            ..defaults
        },
        NewtonOptions {
            max_iterations: 0,
            ..defaults
        },
        NewtonOptions {
            solver: LinearSolver::MixedCholesky {
                relative_tolerance: f64::NAN,
            },
            ..defaults
        },
        NewtonOptions {
            solver: LinearSolver::ConjugateGradient {
                relative_tolerance: -1e-8,
                max_iterations: 10,
            },
            ..defaults
        },
    ];
    for options in bad {
        let mut be = Implicit::backward_euler(&model).with_options(options);
        let mut state = start.clone();
        let err = be.step(&model, &mut state, 1.0 / 60.0).err();
        assert!(
            matches!(err, Some(Error::BadParameter { .. })),
            "{options:?}: {err:?}"
        );
        assert_eq!(state.x, start.x, "{options:?}: the state moved");
    }
}

/// A sheet squeezed to 70% of its width with a small ripple, so that its stretch is in
/// compression and it buckles: the exact second variation of the step's potential is
/// indefinite there. Both fallbacks converge to the tolerance; the shift keeps the exact
/// curvature where it is positive and needs fewer iterations than the projection, which
/// discards the curvature of every compressed site.
#[test]
fn a_buckling_sheet_converges_with_either_fallback_and_the_shift_is_faster() {
    use frechet::{Fallback, Projection};
    let run = |fallback: Fallback| {
        let (model, mut state) = sheet::<f64>(1e4, 12);
        for i in model.grid().nodes() {
            if model.pinned().contains(&i) {
                continue;
            }
            let q = model.grid().q(i);
            state.x[i] = [0.7 * q[0], 0.01 * (9.0 * q[0]).sin() * q[1], q[1]];
            state.v[i] = [0.0; 3];
        }
        let options = NewtonOptions {
            fallback,
            ..NewtonOptions::default()
        };
        let mut be = Implicit::backward_euler(&model).with_options(options);
        let mut iterations = 0;
        for step in 0..3 {
            be.step(&model, &mut state, 1.0 / 60.0)
                .unwrap_or_else(|e| panic!("{fallback:?}, step {step}: {e}"));
            let report = be.last_report().expect("a Newton solve");
            assert!(
                report.at_rounding || report.residual <= 1e-12 + 1e-6 * report.scale,
                "{fallback:?}: {report:?}"
            );
            iterations += report.iterations;
        }
        iterations
    };
    let shift = run(Fallback::Shift);
    let project = run(Fallback::Project(Projection::Absolute));
    assert!(
        shift < project,
        "shift: {shift} iterations, projection: {project}"
    );
    eprintln!("buckling sheet, 3 steps: shift {shift} iterations, projection {project}");
}

#[test]
fn chord_steps_reach_newtons_answer_with_fewer_factorisations() {
    // A stiff sheet at frame steps: each step's last iterations start close enough for the
    // factorisation already held to serve (chord steps).
    let (model, start) = sheet::<f64>(1e4, 12);
    let run = |chord_below: f64| {
        let options = NewtonOptions {
            chord_below,
            ..NewtonOptions::default()
        };
        let (state, reports) = converged_frames(&model, &start, options);
        let iterations: usize = reports.iter().map(|r| r.iterations).sum();
        let chords: usize = reports.iter().map(|r| r.chord_steps).sum();
        (state, iterations - chords, chords)
    };
    let (newton, factorisations, none) = run(0.0);
    let (chorded, fewer, chords) = run(NewtonOptions::default().chord_below);
    assert_eq!(none, 0);
    assert!(
        chords > 0 && fewer < factorisations,
        "{fewer} against {factorisations}, {chords} chord steps"
    );
    // Both stop within the same tolerance of the same minimisers: the states agree to
    // far below the sheet's size (1) and motion (0.1).
    let gap = largest_gap(&newton, &chorded);
    assert!(gap < 1e-8, "positions differ by {gap:e}");
}

/// An integrator keeps buffers between steps: Newton's system and factorisation, BDF2's
/// history, velocity Verlet's last accelerations. Handed another model (another grid, other
/// pins on the same grid, another stiffness on the same grid and state), it must step that
/// model bit for bit as a fresh integrator does.
#[test]
fn an_integrator_handed_another_model_steps_it_as_a_fresh_one() {
    let dt = 1e-2;
    let (first, start) = sheet::<f64>(100.0, 6);
    let (larger, larger_start) = sheet::<f64>(100.0, 8);
    let (stiffer, _) = sheet::<f64>(1e4, 6);
    let corner = Model::builder(first.grid().clone())
        .rest_shape(|q: &[f64; 2]| [q[0], 0.0, q[1]])
        .potential(Stretch::new([100.0; 2]))
        .potential(Bending::new([0.1; 2]))
        .gravity([0.0, -9.81, 0.0])
        .pin_nodes([0])
        .build()
        .unwrap();
    type Make = fn(&Model<f64, 2, 3>) -> Implicit<f64, 3>;
    let makers: [Make; 3] = [
        Implicit::backward_euler,
        Implicit::linearised,
        Implicit::bdf2,
    ];
    for make in makers {
        let mut used = make(&first);
        let mut reached = start.clone();
        for _ in 0..2 {
            used.step(&first, &mut reached, dt).unwrap();
        }
        // The stiffer sheet from the state the first one reached: BDF2's history of that
        // state belongs to the first model, not to this one.
        for (model, state) in [
            (&larger, &larger_start),
            (&corner, &start),
            (&stiffer, &reached),
        ] {
            let (mut reused, mut fresh) = (state.clone(), state.clone());
            used.step(model, &mut reused, dt).unwrap();
            make(model).step(model, &mut fresh, dt).unwrap();
            let name = Integrator::<f64, 2, 3>::name(&used);
            assert!(
                reused == fresh,
                "{name}: the reused integrator stepped otherwise"
            );
        }
    }
    // Velocity Verlet reuses the accelerations of the state it reached, which the stiffer
    // sheet's forces do not give.
    let mut used = VelocityVerlet::new(&first);
    let mut reached = start.clone();
    used.step(&first, &mut reached, 1e-4).unwrap();
    let (mut reused, mut fresh) = (reached.clone(), reached.clone());
    used.step(&stiffer, &mut reused, 1e-4).unwrap();
    VelocityVerlet::new(&stiffer)
        .step(&stiffer, &mut fresh, 1e-4)
        .unwrap();
    assert!(
        reused == fresh,
        "velocity Verlet kept the first model's accelerations"
    );
}

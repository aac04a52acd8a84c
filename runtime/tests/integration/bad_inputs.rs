//! Inputs a new user might give: wrong lengths, steps far above the stability limit, huge and
//! tiny numbers, unwritable folders, concurrent calls. Each gets its typed error naming what
//! and where, nothing panics, and the state or scene is left as it was and usable.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use std::path::{Path, PathBuf};

use crate::common::*;
use frechet_runtime::kernel::{norm, scale, unit};
use frechet_runtime::{
    obj_string, Axis, CoefficientError, Error, Flux, FrameWriter, Grid, Integrator, IntegratorKind,
    Jet, Model, ModelBuilder, Potential, Quadrature, Scene, Slot, State, StatePart,
    SymplecticEuler, TermInfo, VelocityVerlet,
};

fn flat(q: &[f64; 2]) -> [f64; 3] {
    [q[0], q[1], 0.0]
}

/// A 5 × 5 sheet hanging from its edge q_0 = 0 under gravity: stiff, so dt = 0.05 is tens of
/// times its stability limit.
fn stiff_sheet() -> Model<f64, 2, 3> {
    let grid = Grid::from_box_cells([0.0; 2], [1.0; 2], [4, 4]).unwrap();
    Model::builder(grid)
        .potential(Stretch { c: [1e4; 2] })
        .potential(Bending { c: [1.0; 2] })
        .rest_shape(flat)
        .gravity([0.0, 0.0, -9.81])
        .pin_where(|q| q[0] == 0.0)
        .build()
        .unwrap()
}

/// A scratch folder of this test process, removed first.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("frechet-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every `v` line of every frame file in `dir` holds finite numbers; returns the frame count.
fn finite_frames(dir: &Path) -> usize {
    let mut frames = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        for line in text.lines().filter(|l| l.starts_with("v ")) {
            for c in line.split_whitespace().skip(1) {
                let c: f64 = c.parse().unwrap();
                assert!(c.is_finite(), "frame holds {line}");
            }
        }
        frames += 1;
    }
    frames
}

/// That `r`, the result of `internal_force_only` into `f`, is the error naming the first
/// non-finite entry of `f` (which must have one).
fn assert_names_first_non_finite(r: &Result<(), Error>, f: &[[f64; 3]], case: &str) {
    let first = f.iter().flatten().position(|c| !c.is_finite());
    let first = first.unwrap_or_else(|| panic!("{case}: the force is finite"));
    assert!(
        matches!(
            r,
            Err(Error::NonFiniteForce {
                part: StatePart::Force,
                node,
                component,
                ..
            }) if node * 3 + component == first
        ),
        "{case}: {r:?}"
    );
}

#[test]
fn short_and_empty_states_are_length_errors() {
    let model = stiff_sheet();
    let n = model.grid().len();
    let good = model.rest_state();
    let short_v = State {
        v: good.v[..n - 3].to_vec(),
        ..good.clone()
    };
    let empty = State {
        t: 0.0,
        x: Vec::new(),
        v: Vec::new(),
    };
    let is_len = |r: Result<f64, Error>, part: StatePart, got: usize| {
        assert!(
            matches!(r, Err(Error::StateLength { part: p, expected, got: g })
                if p == part && expected == n && g == got),
            "{r:?}"
        );
    };
    is_len(model.kinetic_energy(&short_v), StatePart::Velocity, n - 3);
    is_len(model.total_energy(&short_v), StatePart::Velocity, n - 3);
    is_len(model.kinetic_energy(&empty), StatePart::Velocity, 0);
    is_len(model.potential_energy(&empty), StatePart::Position, 0);
    is_len(model.total_energy(&empty), StatePart::Velocity, 0);
    let mut s = short_v.clone();
    assert!(matches!(
        model.constrain(&mut s, 1e-3),
        Err(Error::StateLength {
            part: StatePart::Velocity,
            ..
        })
    ));
    assert_eq!(s, short_v, "constrain changes nothing on an error");
    let mut acc = vec![[0.0; 3]; n];
    is_len(
        model
            .accelerations(&good.x, &good.v[..1], 0.0, &mut acc)
            .map(|()| 0.0),
        StatePart::Velocity,
        1,
    );
    is_len(
        model
            .accelerations(&good.x, &good.v, 0.0, &mut acc[..2])
            .map(|()| 0.0),
        StatePart::Acceleration,
        2,
    );
    assert!(matches!(
        obj_string(model.grid(), &good.x[..5], 0.0),
        Err(Error::StateLength { got: 5, .. })
    ));
    let dir = scratch("short");
    let mut writer = FrameWriter::new(&dir).unwrap();
    assert!(matches!(
        writer.write(model.grid(), &empty.x, 0.0),
        Err(Error::StateLength { got: 0, .. })
    ));
    assert_eq!(writer.written(), 0);
    assert_eq!(finite_frames(&dir), 0, "no file for a bad frame");

    // Through a scene: the error and an empty summary, and the scene still runs once fixed.
    let mut scene = Scene::new(stiff_sheet(), short_v, SymplecticEuler::new(&model), 1e-5);
    let e = scene.run(10).unwrap_err();
    assert!(matches!(
        e.error,
        Error::StateLength {
            part: StatePart::Velocity,
            ..
        }
    ));
    assert_eq!((e.summary.steps, e.summary.frames), (0, 0));
    assert!(e.summary.energy_start.is_nan());
    let message = Error::StateLength {
        part: StatePart::Velocity,
        expected: 25,
        got: 22,
    }
    .to_string();
    assert!(message.contains("velocity array has 22 nodes") && !message.contains("velocitys"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_integrator_far_above_the_stability_limit_fails_at_the_step_that_blows_up() {
    let model = stiff_sheet();
    let dt = 0.05;
    // Implicit steps are stable at any step: they never blow up.
    for kind in IntegratorKind::EXPLICIT {
        let mut integrator = kind.build(&model);
        let mut state = model.rest_state();
        let mut steps = 0;
        let error = loop {
            let before = state.clone();
            match integrator.step(&model, &mut state, dt) {
                Ok(()) => {
                    // Every committed state is finite (its energy may overflow: the next
                    // step, which evaluates it, then fails).
                    model.check_state(&state).unwrap();
                    steps += 1;
                    assert!(steps < 10_000, "{kind}: never blew up");
                }
                Err(e) => {
                    assert_eq!(state, before, "{kind}: the failing step changed the state");
                    break e;
                }
            }
        };
        println!("{kind}, after {steps} steps: {error}");
        let g = model.grid();
        match error {
            Error::NonFiniteStep {
                t,
                dt: h,
                node,
                component,
                ..
            }
            | Error::StepEnergy {
                t,
                dt: h,
                node,
                component,
                ..
            } => {
                assert_eq!((t, h), (state.t, dt), "{kind}: the step is named");
                assert!(g.is_inside(node) && component < 3);
                assert!(!model.pinned().contains(&node), "{kind}: pins do not move");
            }
            e => panic!("{kind}: {e}"),
        }
        assert!(steps > 0, "{kind}: the first steps are fine");
        // The state is still usable: a small step from it is checked like any other.
        let _ = integrator.step(&model, &mut state.clone(), 1e-9);
    }
}

#[test]
fn a_scene_that_blows_up_keeps_its_summary_and_writes_only_finite_frames() {
    let model = stiff_sheet();
    let dir = scratch("blow-up");
    let state = model.rest_state();
    let integrator = VelocityVerlet::new(&model);
    let mut scene = Scene::new(model, state, integrator, 0.05);
    scene.write_frames(&dir, 1).unwrap();
    let e = scene.run(10_000).unwrap_err();
    assert!(
        matches!(
            e.error,
            Error::NonFiniteStep { .. } | Error::StepEnergy { .. }
        ),
        "{e}"
    );
    let s = e.summary;
    assert!(s.steps > 0 && s.steps < 10_000);
    assert_eq!(s.t_end, scene.state().t);
    assert_eq!(
        s.frames,
        s.steps + 1,
        "a frame before the first step and after each"
    );
    assert_eq!(finite_frames(&dir), s.frames);
    assert!(s.energy_start.is_finite());
    assert!(e.to_string().contains(&format!("after {} steps", s.steps)));
    scene.model().check_state(scene.state()).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn huge_positions_and_non_finite_inputs_are_rejected() {
    let model = stiff_sheet();
    let n = model.grid().len();
    let mut f = vec![[0.0; 3]; n];
    let huge: Vec<[f64; 3]> = model
        .rest_shape()
        .iter()
        .map(|p| p.map(|c| c * 1e300))
        .collect();
    assert!(matches!(
        model.internal_force(&huge, 0.0, &mut f),
        Err(Error::NonFiniteEnergy { value, .. }) if !value.is_finite()
    ));
    assert!(matches!(
        model.internal_energy(&huge, 0.0),
        Err(Error::NonFiniteEnergy {
            what: "internal energy",
            ..
        })
    ));
    // Without the energy, the overflow shows in the force.
    let r = model.internal_force_only(&huge, 0.0, &mut f);
    assert!(
        matches!(
            r,
            Err(Error::NonFiniteForce {
                part: StatePart::Force,
                t,
                ..
            }) if t == 0.0
        ),
        "{r:?}"
    );
    let mut x = model.rest_state().x;
    x[12][1] = f64::NAN;
    for r in [
        model.internal_force(&x, 0.0, &mut f),
        model.internal_energy(&x, 0.0),
        model.internal_force_only(&x, 0.0, &mut f).map(|()| 0.0),
    ] {
        assert!(matches!(
            r,
            Err(Error::NonFiniteState {
                part: StatePart::Position,
                node: 12,
                component: 1
            })
        ));
    }
    let x = model.rest_state().x;
    for r in [
        model.internal_force(&x, f64::NAN, &mut f),
        model.internal_energy(&x, f64::NAN),
        model
            .internal_force_only(&x, f64::NAN, &mut f)
            .map(|()| 0.0),
    ] {
        assert!(matches!(r, Err(Error::NonFiniteTime { t }) if t.is_nan()));
    }
    let mut fast = model.rest_state();
    fast.v[7] = [1e200, 0.0, 0.0];
    assert!(matches!(
        model.kinetic_energy(&fast),
        Err(Error::NonFiniteEnergy {
            what: "kinetic energy",
            ..
        })
    ));
}

/// `sqrt(|d(r, 0)|)`: finite everywhere, with a flux unbounded at edges of zero length.
struct SqrtStretch;

static SQRT_READS: [Slot; 1] = [Slot::D1(Axis::Fixed(0))];
static SQRT_TERMS: [TermInfo; 1] = [TermInfo {
    source: "sqrt(|d(r, 0)|)",
    outer: 0,
    inner: 0,
    constraints: &[],
    reads: &SQRT_READS,
    rest_reads: &[],
    uses_q: false,
    uses_t: false,
    cache_scalars: 0,
    cache_vectors: 0,
}];

impl Potential<f64, 2, 3> for SqrtStretch {
    fn name(&self) -> &'static str {
        "SqrtStretch"
    }
    fn terms(&self) -> &'static [TermInfo] {
        &SQRT_TERMS
    }
    fn term_density(&self, _: usize, _: &[usize], jet: &Jet<f64, 2, 3>, _: &Jet<f64, 2, 3>) -> f64 {
        norm(jet.d1[0]).sqrt()
    }
    fn term_flux(
        &self,
        _: usize,
        _: &[usize],
        jet: &Jet<f64, 2, 3>,
        _: &Jet<f64, 2, 3>,
        flux: &mut Flux<f64, 2, 3>,
    ) -> f64 {
        let l = norm(jet.d1[0]);
        let d = scale(0.5 / l.sqrt(), unit(jet.d1[0], l));
        for c in 0..3 {
            flux.d1[0][c] += d[c];
        }
        l.sqrt()
    }
    fn euler_lagrange(&self) -> &'static str {
        ""
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> Result<(), CoefficientError> {
        Ok(())
    }
}

#[test]
fn internal_force_checks_the_energy_and_steps_check_every_acceleration() {
    // The documented limit of `internal_force`: it checks the energy, not every force.
    let grid = Grid::from_box_cells([0.0; 2], [1.0; 2], [2, 2]).unwrap();
    let model = Model::builder(grid)
        .potential(SqrtStretch)
        .rest_shape(flat)
        .build()
        .unwrap();
    let mut state = model.rest_state();
    state.x.fill([0.5, 0.5, 0.0]); // every edge has length zero
    let mut f = vec![[0.0; 3]; state.x.len()];
    let e = model.internal_force(&state.x, 0.0, &mut f).unwrap();
    assert!(e.is_finite() && f.iter().flatten().any(|c| !c.is_finite()));
    // `internal_force_only` checks the force itself, and names its first non-finite entry.
    let r = model.internal_force_only(&state.x, 0.0, &mut f);
    assert_names_first_non_finite(&r, &f, "");
    // An integrator does not take that force.
    let before = state.clone();
    let r = SymplecticEuler::new(&model).step(&model, &mut state, 1e-3);
    assert!(
        matches!(
            r,
            Err(Error::NonFiniteStep {
                part: StatePart::Acceleration,
                t,
                ..
            }) if t == 0.0
        ),
        "{r:?}"
    );
    assert_eq!(state, before);

    // Positions no potential reads are not checked by `internal_force` (they are by steps).
    let bare =
        Model::<f64, 2, 3>::builder(Grid::from_box_cells([0.0; 2], [1.0; 2], [2, 2]).unwrap())
            .rest_shape(flat)
            .build()
            .unwrap();
    let mut x = bare.rest_state().x;
    x[4][0] = f64::INFINITY;
    assert!(matches!(bare.internal_force(&x, 0.0, &mut f), Ok(e) if e == 0.0));
}

#[test]
fn a_spacing_the_scalar_cannot_difference_is_refused_naming_it() {
    let spacing_error = |r: Result<Model<f64, 2, 3>, Error>| match r {
        Err(Error::SpacingOutOfRange { axis, what, .. }) => (axis, what),
        other => panic!("{:?}", other.map(|_| ())),
    };
    let sheet = |hi: [f64; 2]| {
        let grid = Grid::from_box_cells([0.0; 2], hi, [4, 4]).unwrap();
        Model::builder(grid)
            .potential(Stretch { c: [1.0; 2] })
            .rest_shape(flat)
            .build()
    };
    // Cells whose volume underflows or overflows: the masses would be zero or infinite.
    assert_eq!(spacing_error(sheet([1.0, 1e-320])), (1, "cell volume"));
    assert_eq!(spacing_error(sheet([1e-170, 1e-170])).1, "cell volume");
    assert_eq!(spacing_error(sheet([1e300, 1e10])), (0, "cell volume"));
    assert!(sheet([1e-100, 1e-100]).is_ok() && sheet([1e150, 1e150]).is_ok());
    // A line of cells of 2.5e-171: first differences are fine, second ones overflow (their
    // energy was NaN at rest before this check).
    let line = |bending: bool, h: f64| {
        let grid = Grid::from_box_cells([0.0], [4.0 * h], [4]).unwrap();
        let builder = Model::<f64, 1, 2>::builder(grid).rest_shape(move |q| [q[0], 0.0]);
        match bending {
            true => builder.potential(Bending { c: [1.0] }).build(),
            false => builder.potential(Stretch { c: [1.0] }).build(),
        }
    };
    assert!(matches!(
        line(true, 2.5e-171),
        Err(Error::SpacingOutOfRange {
            axis: 0,
            what: "second-difference scale 1/h²",
            ..
        })
    ));
    let stretched = line(false, 2.5e-171).unwrap();
    let rest = stretched.rest_state();
    assert_eq!(stretched.internal_energy(&rest.x, 0.0).unwrap(), 0.0);
    let bent = line(true, 1e-100).unwrap();
    assert_eq!(
        bent.internal_energy(&bent.rest_state().x, 0.0).unwrap(),
        0.0
    );
    // f32 runs out far sooner: second differences over 1e-20.
    let grid = Grid::from_box_cells([0.0f32], [4e-20], [4]).unwrap();
    let r = Model::<f32, 1, 2>::builder(grid)
        .potential(Bending { c: [1.0f32] })
        .rest_shape(|q| [q[0], 0.0])
        .build();
    let message = r.map(|_| ()).unwrap_err().to_string();
    assert!(
        message.contains("second-difference scale") && message.contains("f32"),
        "{message}"
    );
    assert!(!message.contains("  "), "{message}");
}

#[test]
fn internal_force_only_finds_a_non_finite_force_in_any_row_of_any_pass() {
    // The force is checked row by row as each pass writes it: in the fused pass of several
    // potentials, in the last of the passes one after another, after the boundary correction
    // of second-order weights, and in every thread's chunk of rows.
    let grid = Grid::from_box_cells([0.0; 2], [1.0; 2], [40, 40]).unwrap();
    type Add = fn(ModelBuilder<f64, 2, 3>) -> ModelBuilder<f64, 2, 3>;
    let sets: [(&str, Add); 3] = [
        ("alone", |b| b.potential(SqrtStretch)),
        ("first", |b| {
            b.potential(SqrtStretch).potential(Stretch { c: [1.0; 2] })
        }),
        ("last", |b| {
            b.potential(Bending { c: [1.0; 2] }).potential(SqrtStretch)
        }),
    ];
    // Edges of zero length, where `SqrtStretch`'s flux is unbounded: an interior patch of
    // rows 30–31, or only the two last nodes of the grid (the boundary's corner).
    let patches: [&[usize]; 2] = [
        &[30 * 41 + 7, 30 * 41 + 8, 31 * 41 + 7],
        &[41 * 41 - 1, 41 * 41 - 2, 41 * 40 - 1],
    ];
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        for (set, add) in sets {
            for quadrature in [Quadrature::Reference, Quadrature::SecondOrder] {
                let builder = Model::builder(grid.clone()).quadrature(quadrature);
                let model = add(builder).rest_shape(flat).build().unwrap();
                let rest = model.rest_state().x;
                let mut f = vec![[0.0; 3]; rest.len()];
                pool.install(|| model.internal_force_only(&rest, 0.0, &mut f))
                    .unwrap_or_else(|e| panic!("{set}, {quadrature:?}: {e}"));
                for patch in patches {
                    let mut x = rest.clone();
                    for &i in patch {
                        x[i] = x[patch[0]];
                    }
                    let r = pool.install(|| model.internal_force_only(&x, 0.0, &mut f));
                    let case = format!(
                        "{set}, {quadrature:?}, {threads} threads, patch at {}",
                        patch[0]
                    );
                    assert_names_first_non_finite(&r, &f, &case);
                }
            }
        }
    }
}

#[test]
fn bad_times_and_time_steps() {
    let model = stiff_sheet();
    for kind in IntegratorKind::ALL {
        let mut integrator = kind.build(&model);
        let mut s = model.rest_state();
        s.t = f64::NAN;
        assert!(matches!(
            integrator.step(&model, &mut s, 1e-3),
            Err(Error::NonFiniteTime { .. })
        ));
        // dt = 1e300 sends the sheet to infinity in one explicit step.
        let mut s = model.rest_state();
        let before = s.clone();
        let r = integrator.step(&model, &mut s, 1e300);
        if kind.is_implicit() {
            // Stable at any step: it commits a finite state (the linearised step, one solve),
            // or its Newton solve from a guess 1e300 away fails, typed, leaving the state.
            match r {
                Ok(()) => model.check_state(&s).unwrap(),
                Err(e) => {
                    assert!(
                        matches!(
                            e,
                            Error::LineSearchFailed { .. }
                                | Error::NewtonNotConverged { .. }
                                | Error::NewtonStalled { .. }
                                | Error::LinearSolve { .. }
                                | Error::NonFiniteStep { .. }
                                | Error::StepEnergy { .. }
                        ),
                        "{kind}: {e:?}"
                    );
                    assert_eq!(s, before);
                }
            }
        } else {
            assert!(
                matches!(
                    r,
                    Err(Error::NonFiniteStep { dt, .. } | Error::StepEnergy { dt, .. }) if dt == 1e300
                ),
                "{kind}: {r:?}"
            );
            assert_eq!(s, before);
        }
        // A subnormal step advances t = 0, but no step advances t = 1 by 1e-300.
        let mut s = model.rest_state();
        integrator.step(&model, &mut s, 5e-324).unwrap();
        assert!(s.t > 0.0);
        s.t = 1.0;
        let before = s.clone();
        assert!(matches!(
            integrator.step(&model, &mut s, 1e-300),
            Err(Error::TimeStepTooSmall { dt, t }) if dt == 1e-300 && t == 1.0
        ));
        assert_eq!(s, before);
    }
    let mut s = model.rest_state();
    s.t = f64::NAN;
    let mut scene = Scene::new(stiff_sheet(), s, SymplecticEuler::new(&model), 1e-4);
    let e = scene.run(3).unwrap_err();
    assert!(matches!(e.error, Error::NonFiniteTime { .. }));
    assert_eq!(e.summary.steps, 0);
    let mut s = model.rest_state();
    assert!(matches!(
        model.constrain(&mut s, f64::NAN),
        Err(Error::BadTimeStep { .. })
    ));
}

#[test]
fn frame_folders_that_cannot_be_made_name_their_path() {
    let dir = scratch("unwritable");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let under_file = file.join("frames");
    match FrameWriter::new(&under_file) {
        Err(Error::Io { op, path, .. }) => {
            assert_eq!(path, under_file);
            assert!(op.contains("folder"));
        }
        other => panic!("{other:?}"),
    }
    // The scene keeps its model and state, and runs.
    let model = stiff_sheet();
    let state = model.rest_state();
    let mut scene = Scene::new(model, state, VelocityVerlet::new(&stiff_sheet()), 1e-5);
    let e = scene.write_frames(&under_file, 1).err().unwrap();
    assert!(e.to_string().contains("a-file"), "{e}");
    assert_eq!(scene.run(2).unwrap().frames, 0);
    // A folder that goes away under a running scene: the frame's path is named.
    let frames = dir.join("frames");
    scene.write_frames(&frames, 1).unwrap();
    std::fs::remove_dir_all(&frames).unwrap();
    let e = scene.run(2).unwrap_err();
    match &e.error {
        Error::Io { path, .. } => assert_eq!(path, &frames.join("frame_00000.obj")),
        other => panic!("{other}"),
    }
    assert_eq!((e.summary.steps, e.summary.frames), (0, 0));
    std::fs::create_dir_all(&frames).unwrap();
    let summary = scene.run(2).unwrap();
    assert_eq!((summary.steps, summary.frames), (2, 3));
    assert_eq!(finite_frames(&frames), 3);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn masses_with_no_finite_inverse_are_rejected_at_build() {
    let grid = || Grid::from_box_cells([0.0; 2], [1.0; 2], [4, 4]).unwrap();
    let r = Model::builder(grid())
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(flat)
        .mass_density(1e-320)
        .build();
    match r {
        Err(Error::BadMass { node, q, mass }) => {
            assert!(grid().is_inside(node));
            assert_eq!(q, grid().q(node).to_vec());
            assert!(mass > 0.0 && !(1.0 / mass).is_finite());
        }
        other => panic!("{:?}", other.err()),
    }
    // A positive density whose share of a cell rounds to zero is not "no mass".
    let r = Model::builder(grid())
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(flat)
        .mass_density(5e-324)
        .build();
    assert!(
        matches!(r, Err(Error::BadMass { mass, .. }) if mass == 0.0),
        "{:?}",
        r.err()
    );
    // A subnormal cell volume is refused before, naming the spacing.
    let tiny = Grid::<f64, 1>::from_box_cells([0.0], [1e-310], [10]).unwrap();
    let r = Model::<f64, 1, 3>::builder(tiny)
        .rest_shape(|q| [q[0], 0.0, 0.0])
        .build();
    assert!(
        matches!(
            r,
            Err(Error::SpacingOutOfRange {
                axis: 0,
                what: "cell volume",
                ..
            })
        ),
        "{:?}",
        r.err()
    );
}

#[test]
fn bad_boxes_and_huge_grids() {
    for (lo, hi) in [(1.0, 0.0), (0.5, 0.5), (f64::NAN, 1.0), (-1e308, 1e308)] {
        assert!(
            matches!(
                Grid::<f64, 2>::from_box_cells([0.0, lo], [1.0, hi], [3, 3]),
                Err(Error::BadBox {
                    axis: 1,
                    cells: 3,
                    ..
                })
            ),
            "[{lo}, {hi}]"
        );
    }
    assert!(matches!(
        Grid::<f64, 2>::from_box_nodes([0.0; 2], [1.0; 2], [4, 1]),
        Err(Error::ZeroResolution { axis: 1 })
    ));
    let g = Grid::<f64, 1>::from_box_nodes([0.0], [1.0], [5]).unwrap();
    assert_eq!((g.len(), g.spacing()[0]), (5, 0.25));
    let g = Grid::<f64, 1>::from_box_cells([0.0], [1.0], [4]).unwrap();
    assert_eq!((g.len(), g.spacing()[0]), (5, 0.25));
    assert!(matches!(
        Grid::<f64, 1>::from_box_cells([0.0], [1.0], [usize::MAX]),
        Err(Error::TooManyNodes)
    ));
    assert!(matches!(
        Grid::<f64, 2>::new([usize::MAX / 2, 3], [0.0; 2], [1.0; 2]),
        Err(Error::TooManyNodes)
    ));
    assert!(matches!(
        Grid::<f64, 2>::new([1 << 40, 1 << 20], [0.0; 2], [1.0; 2]),
        Err(Error::GridTooLarge { nodes }) if nodes == 1 << 60
    ));
}

#[test]
fn pins_on_nodes_outside_q_are_rejected() {
    let grid = Grid::from_box_cells([0.0; 2], [1.0; 2], [4, 4])
        .unwrap()
        .with_mask(|q| q[0] < 0.9)
        .unwrap();
    let outside = grid.index(&[4, 2]).unwrap();
    assert!(!grid.is_inside(outside));
    let r = Model::<f64, 2, 3>::builder(grid)
        .rest_shape(flat)
        .pin_nodes([0, outside])
        .build();
    assert!(matches!(r, Err(Error::PinIndex { node, len: 25 }) if node == outside));
}

#[test]
fn pinned_nodes_keep_their_initial_position_whatever_their_velocity() {
    let model = stiff_sheet();
    let pinned = model.pinned().to_vec();
    for kind in IntegratorKind::ALL {
        let mut integrator = kind.build(&model);
        let mut s = model.rest_state();
        // Held away from the rest shape, and given a velocity: neither moves them.
        for &i in &pinned {
            s.x[i][2] = 0.25;
            s.v[i] = [1.0, -2.0, 3.0];
        }
        let start = s.x.clone();
        for _ in 0..20 {
            integrator.step(&model, &mut s, 1e-4).unwrap();
        }
        for &i in &pinned {
            assert_eq!(s.x[i], start[i], "{kind}: pinned node {i} moved");
            assert_eq!(s.v[i], [0.0; 3]);
        }
    }
}

#[test]
fn concurrent_calls_on_one_model_give_each_its_own_energy() {
    let model = stiff_sheet();
    let states: Vec<Vec<[f64; 3]>> = (0..4)
        .map(|k| {
            let mut x = model.rest_state().x;
            for (i, p) in x.iter_mut().enumerate() {
                p[2] += 0.01 * k as f64 * (i as f64).sin();
            }
            x
        })
        .collect();
    let alone: Vec<f64> = states
        .iter()
        .map(|x| model.internal_energy(x, 0.0).unwrap())
        .collect();
    std::thread::scope(|scope| {
        for (x, &e) in states.iter().zip(&alone) {
            let model = &model;
            scope.spawn(move || {
                let mut f = vec![[0.0; 3]; x.len()];
                for _ in 0..200 {
                    assert_eq!(model.internal_force(x, 0.0, &mut f).unwrap(), e);
                    assert_eq!(model.internal_energy(x, 0.0).unwrap(), e);
                }
            });
        }
    });
    // Inside rayon's pool too: calls from pool tasks, each with its own workspace, nested in
    // the pool the evaluations themselves run in.
    use rayon::prelude::*;
    (0..64).into_par_iter().for_each(|k| {
        let x = &states[k % 4];
        assert_eq!(model.internal_energy(x, 0.0).unwrap(), alone[k % 4]);
    });
}

#[test]
fn a_pin_path_that_leaves_the_reals_fails_the_step_naming_its_node() {
    let grid = Grid::from_box_cells([0.0; 2], [1.0; 2], [4, 4]).unwrap();
    let model = Model::builder(grid)
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(flat)
        .pin_path(
            |q| q[0] == 0.0 && q[1] == 0.5,
            |q, t| [q[0], q[1], if t > 0.0 { f64::NAN } else { 0.0 }],
        )
        .build()
        .unwrap();
    let node = model.pinned()[0];
    for kind in IntegratorKind::ALL {
        let mut s = model.rest_state();
        let before = s.clone();
        let r = kind.build(&model).step(&model, &mut s, 1e-3);
        assert!(
            matches!(
                r,
                Err(Error::NonFiniteStep { part: StatePart::Position, node: n, component: 2, .. })
                    if n == node
            ),
            "{kind}: {r:?}"
        );
        assert_eq!(s, before);
    }
}

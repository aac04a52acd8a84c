//! The model builder's precision check: a scene whose positions, rounded to the model's
//! scalar, cannot resolve the slots its potentials read is refused with a typed error, and the
//! estimate behind the check tracks what f32 actually loses.

use crate::common::*;
use frechet_runtime::{Error, Grid, Integrator, Model, Real, VelocityVerlet, MAX_SLOT_ROUNDING};

/// A strip `[0, 1] × [0, 1/64]` of `nodes × 3` nodes whose rest shape is rolled into a
/// cylinder of radius 1/2 around the second axis, shifted by `offset`.
fn rolled<T: Real>(q: [f64; 2], offset: f64) -> [T; 3] {
    let (r, a) = (0.5, q[0] / 0.5);
    [r * a.sin() + offset, q[1], r * (1.0 - a.cos())].map(T::from_f64)
}

/// A smooth displacement of the rolled strip: what a state looks like.
fn displaced<T: Real>(q: [f64; 2]) -> [T; 3] {
    let s: [f64; 3] = rolled(q, 0.0);
    let w = 0.03 * (3.0 * std::f64::consts::PI * q[0]).sin();
    [s[0] + w, s[1] + 0.1 * w, s[2] - w].map(T::from_f64)
}

fn strip<T: Real>(
    nodes: usize,
    offset: f64,
    bending: bool,
    check: bool,
) -> frechet_runtime::Result<Model<T, 2, 3>> {
    let grid =
        Grid::<T, 2>::from_box_nodes([T::ZERO; 2], [T::ONE, T::from_f64(1.0 / 64.0)], [nodes, 3])?;
    let rest = (0..grid.len())
        .map(|i| rolled(grid.q(i).map(Real::to_f64), offset))
        .collect();
    let mut builder = Model::builder(grid)
        .rest_positions(rest)
        .potential(Stretch {
            c: [T::from_f64(100.0); 2],
        });
    if bending {
        builder = builder.potential(Bending {
            c: [T::from_f64(0.01); 2],
        });
    }
    if !check {
        builder = builder.skip_precision_check();
    }
    builder.build()
}

#[test]
fn f32_refuses_scenes_it_cannot_resolve() {
    // Second differences over 1024 cells: in f32 about a quarter of a typical value.
    let refused = strip::<f32>(1025, 0.0, true, true);
    let Err(e) = refused else {
        panic!("an f32 strip of 1024 bent cells was built");
    };
    assert!(
        matches!(e, Error::Unresolved { order: 2, cells: 1024, percent, .. } if percent > 100.0 * MAX_SLOT_ROUNDING),
        "{e:?}"
    );
    let message = e.to_string();
    assert!(
        message.contains("f32") && message.contains("skip_precision_check"),
        "{message}"
    );
    // The same scene in f64, or without bending (first differences only), is resolved.
    let wide = strip::<f64>(1025, 0.0, true, true).unwrap();
    assert!(wide.slot_rounding().estimate < 1e-8);
    let stretch_only = strip::<f32>(1025, 0.0, false, true).unwrap();
    assert_eq!(stretch_only.slot_rounding().order, 1);
    assert!(stretch_only.slot_rounding().estimate < 1e-3);
    // Opting out builds it, and says what the estimate was.
    let unchecked = strip::<f32>(1025, 0.0, true, false).unwrap();
    assert!(unchecked.slot_rounding().estimate > MAX_SLOT_ROUNDING);
}

#[test]
fn f32_refuses_coarse_scenes_far_from_the_origin() {
    // 16 cells, but a million units from the origin: even first differences are rounding.
    let far = strip::<f32>(17, 1e6, false, true);
    assert!(
        matches!(
            far,
            Err(Error::Unresolved {
                order: 1,
                cells: 16,
                ..
            })
        ),
        "{:?}",
        far.err()
    );
    assert!(strip::<f32>(17, 0.0, true, true).is_ok());
    assert!(strip::<f64>(17, 1e6, false, true).is_ok());
}

/// `(Σ |f32s − f64s|², Σ |f64s|²)` over the nodes and components.
fn squared_difference(f64s: &[[f64; 3]], f32s: &[[f32; 3]]) -> (f64, f64) {
    let (mut err, mut size) = (0.0, 0.0);
    for (a, b) in f64s.iter().zip(f32s) {
        for c in 0..3 {
            err += (f64::from(b[c]) - a[c]).powi(2);
            size += a[c] * a[c];
        }
    }
    (err, size)
}

/// `rms |f − f64's| / rms |f64's|` of the f32 force at the displaced state.
fn f32_force_error(nodes: usize) -> (f64, f64) {
    let (wide, narrow) = (
        strip::<f64>(nodes, 0.0, true, false).unwrap(),
        strip::<f32>(nodes, 0.0, true, false).unwrap(),
    );
    let grid = wide.grid().clone();
    let x64: Vec<[f64; 3]> = (0..grid.len()).map(|i| displaced(grid.q(i))).collect();
    let x32: Vec<[f32; 3]> = (0..grid.len()).map(|i| displaced(grid.q(i))).collect();
    let mut f64s = vec![[0.0; 3]; grid.len()];
    let mut f32s = vec![[0.0f32; 3]; grid.len()];
    wide.internal_force(&x64, 0.0, &mut f64s).unwrap();
    narrow.internal_force(&x32, 0.0, &mut f32s).unwrap();
    let (err, size) = squared_difference(&f64s, &f32s);
    ((err / size).sqrt(), narrow.slot_rounding().estimate)
}

#[test]
fn the_estimate_tracks_what_f32_loses() {
    // Where the check accepts the scene, f32's force is within a few estimates of f64's;
    // where it refuses it, the force has lost more than the limit.
    for nodes in [33, 129] {
        let (error, estimate) = f32_force_error(nodes);
        assert!(
            estimate <= MAX_SLOT_ROUNDING,
            "{nodes} nodes: estimate {estimate:.2e}"
        );
        assert!(
            error <= estimate,
            "{nodes} nodes: error {error:.2e}, estimate {estimate:.2e}"
        );
    }
    let (error, estimate) = f32_force_error(1025);
    assert!(estimate > MAX_SLOT_ROUNDING);
    assert!(
        error > MAX_SLOT_ROUNDING,
        "1025 nodes: error {error:.2e}, estimate {estimate:.2e}"
    );
}

/// The rest state of `model` with every position in Q moved by `shift` along the first axis
/// where `moved` holds for its node.
fn shifted<T: Real>(
    model: &Model<T, 2, 3>,
    shift: f64,
    moved: impl Fn(usize) -> bool,
) -> frechet_runtime::State<T, 3> {
    let mut state = model.rest_state();
    for i in model.grid().nodes().filter(|&i| moved(i)) {
        state.x[i][0] += T::from_f64(shift);
    }
    state
}

#[test]
fn states_beyond_what_the_scalar_resolves_are_refused() {
    let model = strip::<f32>(33, 0.0, true, true).unwrap();
    let rounding = model.slot_rounding();
    let limit = rounding.resolved_ratio * rounding.extent;
    assert!(limit.is_finite() && limit > rounding.size);
    // The build and the step draw the line at the same distance: a rest shape built a little
    // inside it is accepted, a little beyond it refused.
    assert!(strip::<f32>(33, 0.8 * limit, true, true).is_ok());
    assert!(matches!(
        strip::<f32>(33, 1.2 * limit, true, true),
        Err(Error::Unresolved { .. })
    ));
    let dt = 1e-4;
    // Halfway there the force is still resolved: within the estimate there (half the
    // limit's loss) of f64's, which a translation does not change.
    let near = shifted(&model, 0.5 * limit, |_| true);
    let mut verlet = VelocityVerlet::new(&model);
    verlet.step(&model, &mut near.clone(), dt).unwrap();
    let mut f32s = vec![[0.0f32; 3]; near.x.len()];
    model.internal_force(&near.x, 0.0, &mut f32s).unwrap();
    let wide = strip::<f64>(33, 0.0, true, true).unwrap();
    let mut f64s = vec![[0.0; 3]; near.x.len()];
    let x64: Vec<[f64; 3]> = model
        .rest_state()
        .x
        .iter()
        .map(|p| p.map(f64::from))
        .collect();
    wide.internal_force(&x64, 0.0, &mut f64s).unwrap();
    let (err, size) = squared_difference(&f64s, &f32s);
    // At rest the force is rounding only: measured against the force of a displaced state.
    let x: Vec<[f64; 3]> = (0..wide.grid().len())
        .map(|i| displaced(wide.grid().q(i)))
        .collect();
    let mut typical = vec![[0.0; 3]; x.len()];
    wide.internal_force(&x, 0.0, &mut typical).unwrap();
    let typical: f64 = typical.iter().flatten().map(|f| f * f).sum();
    assert!(
        (err / typical).sqrt() <= 0.5 * MAX_SLOT_ROUNDING,
        "error {:.2e} of a typical force at half the limit ({:.2e} of the rest force)",
        (err / typical).sqrt(),
        (err / size.max(f64::MIN_POSITIVE)).sqrt()
    );
    // Beyond it a step is refused, naming the node farthest out.
    let far = shifted(&model, 2.0 * limit, |_| true);
    let e = verlet.step(&model, &mut far.clone(), dt).unwrap_err();
    let Error::UnresolvedState {
        order: 2,
        cells: 32,
        size,
        node,
        ..
    } = e
    else {
        panic!("{e:?}");
    };
    assert!(size > 2.0 * limit && model.grid().is_inside(node), "{e:?}");
    let message = e.to_string();
    assert!(
        message.contains("f32") && message.contains("skip_precision_check"),
        "{message}"
    );
    // Moving part of the body as far is a large state, not an unresolved one: its extent
    // grows with it (a run blowing up, which the finiteness checks catch).
    let torn = shifted(&model, 2.0 * limit, |i| i >= 40);
    model.check_state(&torn).unwrap();
    // A body whose rest shape is one point away from the origin (zero-length springs) has
    // nothing to resolve there: its rest state steps.
    let grid = Grid::<f32, 2>::from_box_nodes([0.0; 2], [1.0; 2], [9, 9]).unwrap();
    let point = Model::builder(grid)
        .rest_shape(|_: &[f32; 2]| [1e3, 0.0, 0.0])
        .potential(Stretch { c: [1.0; 2] })
        .build()
        .unwrap();
    let mut state = point.rest_state();
    VelocityVerlet::new(&point)
        .step(&point, &mut state, 1e-3)
        .unwrap();
    assert!(matches!(
        model.check_state(&far),
        Err(Error::UnresolvedState { .. })
    ));
    // The same state in f64, or with the check skipped, steps.
    let far64 = shifted(&wide, 2.0 * limit, |_| true);
    VelocityVerlet::new(&wide)
        .step(&wide, &mut far64.clone(), 1e-4)
        .unwrap();
    let unchecked = strip::<f32>(33, 0.0, true, false).unwrap();
    let mut state = shifted(&unchecked, 2.0 * limit, |_| true);
    VelocityVerlet::new(&unchecked)
        .step(&unchecked, &mut state, dt)
        .unwrap();
}

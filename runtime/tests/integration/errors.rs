//! Every bad input returns its typed error, naming what and where; nothing panics.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::*;
use frechet_runtime::{
    Assembly, Error, Field, Grid, Integrator, Model, Rk4, StatePart, SymplecticEuler,
    VelocityVerlet,
};

fn grid() -> Grid<f64, 2> {
    Grid::from_box_cells([0.0; 2], [1.0; 2], [4, 4]).unwrap()
}

fn flat(q: &[f64; 2]) -> [f64; 3] {
    [q[0], q[1], 0.0]
}

#[test]
fn grid_errors() {
    assert!(matches!(
        Grid::<f64, 2>::from_box_cells([0.0; 2], [1.0; 2], [4, 0]),
        Err(Error::ZeroResolution { axis: 1 })
    ));
    assert!(matches!(
        Grid::<f64, 2>::new([0, 3], [0.0; 2], [1.0; 2]),
        Err(Error::ZeroResolution { axis: 0 })
    ));
    assert!(matches!(
        Grid::<f64, 2>::new([3, 3], [0.0; 2], [0.0, 1.0]),
        Err(Error::BadSpacing { axis: 0, value }) if value == 0.0
    ));
    assert!(matches!(
        Grid::<f64, 1>::new([3], [0.0], [f64::INFINITY]),
        Err(Error::BadSpacing { axis: 0, .. })
    ));
    assert!(matches!(
        Grid::<f64, 1>::new([3], [f64::NAN], [1.0]),
        Err(Error::BadOrigin { axis: 0, .. })
    ));
    assert!(matches!(
        grid().with_mask(|q| q[0] > 2.0),
        Err(Error::EmptyMask)
    ));
    assert!(matches!(
        grid().with_mask_nodes(vec![false; 25]),
        Err(Error::EmptyMask)
    ));
    assert!(matches!(
        grid().with_mask_nodes(vec![true; 3]),
        Err(Error::MaskLength {
            expected: 25,
            got: 3
        })
    ));
}

#[test]
fn rest_shape_errors() {
    let r = Model::<f64, 2, 3>::builder(grid())
        .potential(Stretch { c: [1.0; 2] })
        .build();
    assert!(matches!(r, Err(Error::MissingRestShape)));
    let r = Model::builder(grid())
        .potential(Stretch { c: [1.0; 2] })
        .rest_positions(vec![[0.0; 3]; 24])
        .build();
    assert!(matches!(
        r,
        Err(Error::RestShapeLength {
            expected: 25,
            got: 24
        })
    ));
    let r = Model::builder(grid())
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(|q| {
            if q[0] == 0.5 && q[1] == 0.25 {
                [0.0, f64::NAN, 0.0]
            } else {
                flat(q)
            }
        })
        .build();
    assert!(
        matches!(
            r,
            Err(Error::NonFiniteRestShape {
                node: 11,
                component: 1
            })
        ),
        "{r:?}",
        r = r.err()
    );
    // Outside Q the rest shape is not read, so non-finite values there are fine.
    let masked = grid().with_mask(|q| q[0] < 0.9).unwrap();
    let r = Model::builder(masked)
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(|q| if q[0] > 0.9 { [f64::NAN; 3] } else { flat(q) })
        .build();
    assert!(r.is_ok());
}

#[test]
fn coefficient_and_axis_errors() {
    let r = Model::builder(grid())
        .potential(Stretch { c: [1.0, -2.0] })
        .rest_shape(flat)
        .build();
    match r {
        Err(Error::Coefficient(e)) => {
            assert_eq!(
                (e.potential, e.name, e.at.as_str(), e.value),
                ("Stretch", "c", "[1]", -2.0)
            );
        }
        other => panic!("{:?}", other.err()),
    }
    let r = Model::builder(grid())
        .potential(Shear {
            c: [[0.0, f64::NAN], [1.0, 0.0]],
        })
        .rest_shape(flat)
        .build();
    assert!(matches!(r, Err(Error::Coefficient(ref e)) if e.at == "[0][1]"));
    let r = Model::builder(grid())
        .potential(AxisTwo)
        .rest_shape(flat)
        .build();
    assert!(matches!(
        r,
        Err(Error::FixedAxis {
            potential: "AxisTwo",
            axis: 2,
            m: 2,
            ..
        })
    ));
    let g3: Grid<f64, 3> = Grid::from_box_cells([0.0; 3], [1.0; 3], [2, 2, 2]).unwrap();
    let rest = vec![[0.0; 3]; g3.len()];
    assert!(Assembly::new(&g3, AxisTwo, &rest).is_ok());
}

#[test]
fn mass_errors() {
    let r = Model::builder(grid())
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(flat)
        .mass_density(0.0)
        .build();
    assert!(matches!(r, Err(Error::ZeroMass { node: 0, .. })));
    let r = Model::builder(grid())
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(flat)
        .mass_density_field(Field::new(
            |q: &[f64; 2]| if q[0] > 0.5 { -1.0 } else { 1.0 },
        ))
        .build();
    assert!(matches!(r, Err(Error::BadMassDensity { value, .. }) if value == -1.0));
    // A node of Q on no cell of Q has no mass.
    let lonely = grid()
        .with_mask(|q| q[0] <= 0.5 || (q[0] == 1.0 && q[1] == 1.0))
        .unwrap();
    let r = Model::builder(lonely)
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(flat)
        .build();
    assert!(
        matches!(r, Err(Error::ZeroMass { node: 24, .. })),
        "{:?}",
        r.err()
    );
    // ... unless it is pinned.
    let lonely = grid()
        .with_mask(|q| q[0] <= 0.5 || (q[0] == 1.0 && q[1] == 1.0))
        .unwrap();
    let r = Model::builder(lonely)
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(flat)
        .pin_nodes([24])
        .build();
    assert!(r.is_ok());
}

#[test]
fn pin_and_parameter_errors() {
    let r = Model::builder(grid())
        .rest_shape(flat)
        .pin_nodes([3, 99])
        .build();
    assert!(matches!(r, Err(Error::PinIndex { node: 99, len: 25 })));
    let r = Model::builder(grid())
        .rest_shape(flat)
        .damping(-1.0)
        .build();
    assert!(matches!(
        r,
        Err(Error::BadParameter {
            what: "damping",
            ..
        })
    ));
    let r = Model::builder(grid())
        .rest_shape(flat)
        .gravity([0.0, f64::NAN, 0.0])
        .build();
    assert!(matches!(
        r,
        Err(Error::BadParameter {
            what: "gravity",
            ..
        })
    ));
}

#[test]
fn state_errors() {
    let model = Model::builder(grid())
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(flat)
        .build()
        .unwrap();
    let mut integrators: Vec<Box<dyn Integrator<f64, 2, 3>>> = vec![
        Box::new(SymplecticEuler::new(&model)),
        Box::new(VelocityVerlet::new(&model)),
        Box::new(Rk4::new(&model)),
    ];
    for integ in &mut integrators {
        let mut s = model.rest_state();
        s.x[7][2] = f64::INFINITY;
        let before = s.clone();
        let r = integ.step(&model, &mut s, 1e-3);
        assert!(
            matches!(
                r,
                Err(Error::NonFiniteState {
                    part: StatePart::Position,
                    node: 7,
                    component: 2
                })
            ),
            "{}: {r:?}",
            integ.name()
        );
        assert_eq!(
            format!("{before:?}"),
            format!("{s:?}"),
            "state must be left as it was"
        );
        let mut s = model.rest_state();
        s.v[12][0] = f64::NAN;
        let r = integ.step(&model, &mut s, 1e-3);
        assert!(matches!(
            r,
            Err(Error::NonFiniteState {
                part: StatePart::Velocity,
                node: 12,
                component: 0
            })
        ));
        let mut s = model.rest_state();
        s.v.pop();
        let r = integ.step(&model, &mut s, 1e-3);
        assert!(matches!(
            r,
            Err(Error::StateLength {
                part: StatePart::Velocity,
                expected: 25,
                got: 24
            })
        ));
        let mut s = model.rest_state();
        for dt in [0.0, -1.0, f64::NAN] {
            assert!(matches!(
                integ.step(&model, &mut s, dt),
                Err(Error::BadTimeStep { .. })
            ));
        }
    }
    let mut f = vec![[0.0; 3]; 3];
    let x = model.rest_state().x;
    assert!(matches!(
        model.internal_force(&x, 0.0, &mut f),
        Err(Error::StateLength {
            part: StatePart::Force,
            ..
        })
    ));
    assert!(matches!(
        model.internal_energy(&x[..4], 0.0),
        Err(Error::StateLength {
            part: StatePart::Position,
            ..
        })
    ));
    let messages = format!(
        "{}",
        Error::NonFiniteState {
            part: StatePart::Velocity,
            node: 3,
            component: 1
        }
    );
    assert!(
        messages.contains("velocity")
            && messages.contains("node 3")
            && messages.contains("component 1")
    );
}

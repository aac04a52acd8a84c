//! Literal components and fixed axes are checked against the dimensions a potential is used
//! with: `check_dimensions` names the offending literal instead of a kernel panicking on an
//! index.

use frechet::potentials::Bending;
use frechet::{DimensionError, DimensionUse, Potential};

frechet::potential! {
    /// Gravity along the third axis of the body's space.
    struct Height { g: scalar }
    density = g * r[2];

    /// Stretch along the second axis of the domain only.
    struct SecondAxis { c: scalar }
    density = c * |d(r, 1)|^2;

    /// A load that varies along the second coordinate of the domain, weighted per axis.
    struct Graded { c: per_axis }
    density = c[0] * q[1] * |r|^2;
}

fn check<P: Potential<f64, M, N>, const M: usize, const N: usize>(
    p: &P,
) -> Result<(), DimensionError> {
    p.check_dimensions()
}

#[test]
fn components_of_the_body_against_n() {
    let p = Height::<f64, 2>::new(9.81);
    assert_eq!(check::<_, 2, 3>(&p), Ok(()));
    assert_eq!(check::<_, 2, 4>(&p), Ok(()));
    let e = check::<_, 2, 2>(&p).unwrap_err();
    assert_eq!(
        e,
        DimensionError {
            potential: "Height",
            what: DimensionUse::Component,
            expression: "r[2]",
            literal: 2,
            dimension: 2,
        }
    );
    assert_eq!(
        e.to_string(),
        "potential `Height` reads `r[2]`: component 2 needs N > 2, but N = 2"
    );
}

#[test]
fn fixed_axes_against_m() {
    let p = SecondAxis::<f64, 1>::new(1.0);
    let e = check::<_, 1, 3>(&p).unwrap_err();
    assert_eq!(e.what, DimensionUse::Axis);
    assert_eq!(e.expression, "d(r, 1)");
    assert_eq!((e.literal, e.dimension), (1, 1));
    assert_eq!(
        e.to_string(),
        "potential `SecondAxis` reads `d(r, 1)`: axis 1 needs M > 1, but M = 1"
    );
    assert_eq!(check::<_, 2, 3>(&SecondAxis::<f64, 2>::new(1.0)), Ok(()));
}

#[test]
fn point_components_and_coefficient_indices_against_m() {
    let e = check::<_, 1, 3>(&Graded::<f64, 1>::new([1.0])).unwrap_err();
    // The first offending literal in source order.
    assert_eq!(e.what, DimensionUse::PointComponent);
    assert_eq!(e.expression, "q[1]");
    assert_eq!(
        e.to_string(),
        "potential `Graded` reads `q[1]`: component 1 of q needs M > 1, but M = 1"
    );
    assert_eq!(check::<_, 2, 3>(&Graded::<f64, 2>::new([1.0; 2])), Ok(()));
    let e = check::<_, 0, 3>(&Graded::<f64, 0>::new([])).unwrap_err();
    assert_eq!(e.what, DimensionUse::CoefficientIndex);
    assert_eq!(e.expression, "c[0]");
    assert_eq!(
        e.to_string(),
        "potential `Graded` reads `c[0]`: index 0 needs M > 0, but M = 0"
    );
}

/// Densities without literals keep the provided method.
#[test]
fn builtins_fit_every_dimension() {
    assert_eq!(check::<_, 1, 2>(&Bending::<f64, 1>::new([1.0])), Ok(()));
    assert_eq!(check::<_, 2, 3>(&Bending::<f64, 2>::new([1.0; 2])), Ok(()));
}

//! `check_coefficients` accepts finite non-negative coefficients and rejects NaN, infinite and
//! negative ones, naming the potential, the coefficient and the position in it.

use crate::common::custom::{Assorted, Attractor, Graded, Twist};
use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{CoefficientError, Field, Potential};

/// The error of a potential's check, with `N` fixed (the check does not depend on it).
fn check<T: frechet::Real, const M: usize>(
    p: &impl Potential<T, M, 3>,
) -> Result<(), CoefficientError> {
    p.check_coefficients()
}

fn expect_error(
    result: Result<(), CoefficientError>,
    potential: &str,
    name: &str,
    at: &str,
    value: f64,
) {
    let err = result.expect_err("the coefficient should be rejected");
    assert_eq!(err.potential, potential);
    assert_eq!(err.name, name);
    assert_eq!(err.at, at);
    if value.is_nan() {
        assert!(err.value.is_nan(), "value {}", err.value);
    } else {
        assert_eq!(err.value, value);
    }
    let message = err.to_string();
    assert!(message.contains(&format!("`{name}`{at}")), "{message}");
    assert!(message.contains(potential), "{message}");
}

#[test]
fn valid_coefficients_pass() {
    assert_eq!(check(&Bending::<f64, 2>::new([1.0, 0.0])), Ok(()));
    assert_eq!(check(&Stretch::<f64, 3>::new([0.5, 2.0, 1e9])), Ok(()));
    assert_eq!(
        check(&Shear::<f64, 2>::new([[0.0, 1.0], [1.0, 0.0]])),
        Ok(())
    );
    assert_eq!(check(&Bending::<f32, 2>::new([1.0, 3.0])), Ok(()));
    assert_eq!(check(&Attractor::<f64, 2>::new(1.0, 0.0)), Ok(()));
    assert_eq!(
        check(&Assorted::<f64, 3>::new(1.0, 2.0, [0.0, 1.0, 2.0])),
        Ok(())
    );
    assert_eq!(
        check(&Twist::<f64, 2>::new([[1.0, 2.0], [3.0, 4.0]])),
        Ok(())
    );
}

#[test]
fn nan_per_axis_is_rejected_at_its_axis() {
    expect_error(
        check(&Bending::<f64, 2>::new([1.0, f64::NAN])),
        "Bending",
        "c",
        "[1]",
        f64::NAN,
    );
    expect_error(
        check(&Stretch::<f32, 3>::new([1.0, 1.0, f32::NAN])),
        "Stretch",
        "c",
        "[2]",
        f64::NAN,
    );
}

#[test]
fn negative_per_axis_is_rejected_at_its_axis() {
    expect_error(
        check(&Stretch::<f64, 2>::new([-1.0, 2.0])),
        "Stretch",
        "c",
        "[0]",
        -1.0,
    );
    expect_error(
        check(&Bending::<f32, 3>::new([1.0, -0.25, 1.0])),
        "Bending",
        "c",
        "[1]",
        -0.25,
    );
}

#[test]
fn infinite_coefficient_is_rejected() {
    expect_error(
        check(&Bending::<f64, 1>::new([f64::INFINITY])),
        "Bending",
        "c",
        "[0]",
        f64::INFINITY,
    );
}

#[test]
fn per_pair_is_rejected_at_its_pair() {
    expect_error(
        check(&Shear::<f64, 2>::new([[1.0, -2.0], [1.0, 1.0]])),
        "Shear",
        "c",
        "[0][1]",
        -2.0,
    );
    expect_error(
        check(&Shear::<f64, 3>::new([
            [1.0; 3],
            [1.0; 3],
            [1.0, f64::NAN, 1.0],
        ])),
        "Shear",
        "c",
        "[2][1]",
        f64::NAN,
    );
    expect_error(
        check(&Twist::<f32, 2>::new([[1.0, 1.0], [-3.0, 1.0]])),
        "Twist",
        "c",
        "[1][0]",
        -3.0,
    );
}

#[test]
fn scalar_is_rejected_by_name_without_position() {
    expect_error(
        check(&Attractor::<f64, 2>::new(1.0, -0.5)),
        "Attractor",
        "g",
        "",
        -0.5,
    );
    expect_error(
        check(&Attractor::<f64, 2>::new(f64::NAN, 1.0)),
        "Attractor",
        "k",
        "",
        f64::NAN,
    );
}

#[test]
fn each_coefficient_of_a_potential_is_named() {
    // Assorted has scalars `a`, `b` and per-axis `e`: the bad one is reported, not the first.
    expect_error(
        check(&Assorted::<f64, 3>::new(1.0, -1.0, [1.0, 1.0, 1.0])),
        "Assorted",
        "b",
        "",
        -1.0,
    );
    expect_error(
        check(&Assorted::<f64, 3>::new(1.0, 1.0, [1.0, 1.0, -7.0])),
        "Assorted",
        "e",
        "[2]",
        -7.0,
    );
}

#[test]
fn field_coefficients_are_left_to_the_discretisation() {
    // A field is checked where it is evaluated, so even a negative one passes here.
    let w = Field::new(|_: &[f64; 2]| -1.0);
    assert_eq!(check(&Graded::<f64, 2>::new(w)), Ok(()));
}

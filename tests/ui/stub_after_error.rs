// After an error in the density the macro still declares the struct, so code that uses it
// reports nothing more than the one error.
frechet::potential! {
    pub struct Bad {
        c: per_axis,
    }
    density = sum(j) c[j] * cosh(|d(r, j)|);
}

fn main() {
    use frechet::Potential;
    let p = Bad::<f64, 2>::new([1.0, 2.0]);
    let _ = Potential::<f64, 2, 3>::name(&p);
    // The real struct derives `Clone` and `Debug`; the stand-in does too.
    let _ = format!("{:?}", p.clone());
}

//! The inextensible catenary, the analytic answer the `catenary` example and the statics
//! tests compare against (shared by path, so that it is written once).

/// The sag of the inextensible catenary of length `l` between points `d` apart at one height:
/// `y = a cosh(x / a) + c` with `2 a sinh(d / 2a) = l`, its sag `a (cosh(d / 2a) − 1)`.
pub fn catenary_sag(l: f64, d: f64) -> f64 {
    // `2 a sinh(d / 2a)` falls from infinity to `d` as `a` grows: bisect in log space.
    let (mut lo, mut hi) = (1e-6f64, 1e6f64);
    for _ in 0..200 {
        let a = (lo * hi).sqrt();
        if 2.0 * a * (d / (2.0 * a)).sinh() > l {
            lo = a;
        } else {
            hi = a;
        }
    }
    let a = (lo * hi).sqrt();
    a * ((d / (2.0 * a)).cosh() - 1.0)
}

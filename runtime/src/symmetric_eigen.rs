//! Eigenvalues and eigenvectors of small dense symmetric matrices by the cyclic Jacobi method:
//! the local Hessians of grid sites (a few dozen rows) and the tridiagonal matrices of
//! Lanczos, without a linear-algebra dependency.
//!
//! Jacobi is slow for large matrices (`O(n³)` a sweep, a handful of sweeps) but simple,
//! unconditionally convergent, accurate to a few ulps of the matrix's norm in every
//! eigenvalue, and deterministic: the rotations run in a fixed order, so the same input
//! gives the same bits on every machine and thread count.

use crate::real::Real;

/// How many sweeps over all pairs are tried before giving up; quadratic convergence needs
/// well under ten for the sizes this is meant for (up to about 64×64).
const MAX_SWEEPS: usize = 60;

/// After this many sweeps, an off-diagonal entry too small to change either diagonal entry
/// it couples (in floating point) is set to zero instead of rotated away: the last sweeps
/// then end exactly, not after an underflow.
const SKIP_AFTER: usize = 4;

/// The eigen-decomposition `A = V diag(values) Vᵀ` of a symmetric `n × n` matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct SymmetricEigen<T> {
    /// The eigenvalues, in increasing order.
    pub values: Vec<T>,
    /// The eigenvectors, orthonormal, row-major `n × n`: eigenvector `k` is the column `k`,
    /// entries `vectors[i * n + k]`.
    pub vectors: Vec<T>,
}

impl<T: Real> SymmetricEigen<T> {
    /// Decomposes the symmetric matrix `a` (row-major, `n × n`; only its upper triangle and
    /// diagonal are read).
    ///
    /// # Panics
    ///
    /// If `a.len() != n * n`.
    pub fn new(a: &[T], n: usize) -> Self {
        assert_eq!(
            a.len(),
            n * n,
            "a symmetric {n}×{n} matrix has {} entries",
            n * n
        );
        let mut work = a.to_vec();
        for i in 0..n {
            for j in 0..i {
                work[i * n + j] = work[j * n + i];
            }
        }
        let mut vectors = vec![T::ZERO; n * n];
        jacobi(&mut work, &mut vectors, n);
        // Sort the pairs by eigenvalue, ties in their original order.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| {
            work[i * n + i]
                .partial_cmp(&work[j * n + j])
                .unwrap_or(core::cmp::Ordering::Equal)
        });
        let values = order.iter().map(|&k| work[k * n + k]).collect();
        let mut sorted = vec![T::ZERO; n * n];
        for (to, &from) in order.iter().enumerate() {
            for i in 0..n {
                sorted[i * n + to] = vectors[i * n + from];
            }
        }
        Self {
            values,
            vectors: sorted,
        }
    }
}

/// Diagonalises the symmetric matrix `a` (row-major `n × n`, both triangles filled) in
/// place by cyclic Jacobi rotations, and writes the orthonormal eigenvectors into `v` (as
/// columns): afterwards `a`'s diagonal holds the eigenvalues, unsorted, the eigenvector of
/// `a[k][k]` being column `k` of `v`.
pub(crate) fn jacobi<T: Real>(a: &mut [T], v: &mut [T], n: usize) {
    debug_assert!(a.len() == n * n && v.len() == n * n);
    v.fill(T::ZERO);
    for i in 0..n {
        v[i * n + i] = T::ONE;
    }
    let hundred = T::from_f64(100.0);
    // Beyond this `|θ|`, `θ²` may overflow and `t ≈ 1 / (2θ)` is exact to rounding.
    let big_theta = T::ONE / T::EPSILON;
    for sweep in 0..MAX_SWEEPS {
        let mut off = T::ZERO;
        for p in 0..n {
            for q in p + 1..n {
                off += a[p * n + q].abs();
            }
        }
        if off == T::ZERO {
            return;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == T::ZERO {
                    continue;
                }
                let (app, aqq) = (a[p * n + p], a[q * n + q]);
                let g = hundred * apq.abs();
                if sweep >= SKIP_AFTER && app.abs() + g == app.abs() && aqq.abs() + g == aqq.abs() {
                    a[p * n + q] = T::ZERO;
                    a[q * n + p] = T::ZERO;
                    continue;
                }
                rotate(a, v, n, p, q, big_theta);
            }
        }
    }
}

/// One Jacobi rotation in the plane `(p, q)` that zeroes `a[p][q]`, applied to `a` on both
/// sides and to the columns of `v` (the stable form with `τ = s / (1 + c)`).
fn rotate<T: Real>(a: &mut [T], v: &mut [T], n: usize, p: usize, q: usize, big_theta: T) {
    let apq = a[p * n + q];
    let theta = (a[q * n + q] - a[p * n + p]) / (T::TWO * apq);
    let t = if theta.abs() > big_theta {
        T::ONE / (T::TWO * theta)
    } else {
        let t = T::ONE / (theta.abs() + (theta * theta + T::ONE).sqrt());
        if theta < T::ZERO {
            -t
        } else {
            t
        }
    };
    let c = T::ONE / (t * t + T::ONE).sqrt();
    let s = t * c;
    let tau = s / (T::ONE + c);
    a[p * n + p] -= t * apq;
    a[q * n + q] += t * apq;
    a[p * n + q] = T::ZERO;
    a[q * n + p] = T::ZERO;
    for r in 0..n {
        if r == p || r == q {
            continue;
        }
        let (arp, arq) = (a[r * n + p], a[r * n + q]);
        let rp = arp - s * (arq + tau * arp);
        let rq = arq + s * (arp - tau * arq);
        a[r * n + p] = rp;
        a[p * n + r] = rp;
        a[r * n + q] = rq;
        a[q * n + r] = rq;
    }
    for r in 0..n {
        let (vrp, vrq) = (v[r * n + p], v[r * n + q]);
        v[r * n + p] = vrp - s * (vrq + tau * vrp);
        v[r * n + q] = vrq + s * (vrp - tau * vrq);
    }
}

/// Buffers for [`project_psd`] on matrices of up to `n × n`.
#[derive(Clone, Debug, Default)]
pub(crate) struct ProjectScratch<T> {
    work: Vec<T>,
    vectors: Vec<T>,
}

/// Replaces the symmetric matrix `a` (row-major `n × n`, both triangles filled) by its
/// nearest positive semi-definite matrix in the Frobenius norm, `V max(Λ, 0) Vᵀ`. A matrix
/// with no negative eigenvalue is left exactly as it was, so that projecting a convex
/// site's Hessian changes no bit of it.
#[cfg(test)]
pub(crate) fn project_psd<T: Real>(a: &mut [T], n: usize, scratch: &mut ProjectScratch<T>) {
    project(a, n, scratch, false);
}

/// [`project_psd`], or with `absolute` the matrix `V |Λ| Vᵀ`: negative eigenvalues mirrored
/// rather than clamped, which keeps a stiffness against the directions a compressed element
/// buckles in (the clamp leaves them free, and Newton's steps along them far too long).
/// The decomposition is [`tridiagonal_ql`]'s (Jacobi where that does not converge): the
/// local Hessians of an assembly are projected by the hundred thousand.
pub(crate) fn project<T: Real>(
    a: &mut [T],
    n: usize,
    scratch: &mut ProjectScratch<T>,
    absolute: bool,
) {
    scratch.vectors.clear();
    scratch.vectors.extend_from_slice(a);
    scratch.work.resize(2 * n, T::ZERO);
    let (values, off) = scratch.work.split_at_mut(n);
    let v = &mut scratch.vectors;
    if !tridiagonal_ql(v, values, off, n) {
        // Not converged (which takes a pathological input): the slower, always convergent
        // Jacobi method instead.
        let work = &mut scratch.work;
        work.clear();
        work.extend_from_slice(a);
        jacobi(work, v, n);
        for k in 0..n {
            work[k] = work[k * n + k];
        }
    }
    let values = &scratch.work[..n];
    if values.iter().all(|&l| l >= T::ZERO) {
        return;
    }
    for i in 0..n {
        for j in i..n {
            let mut sum = T::ZERO;
            for (k, &l) in values.iter().enumerate() {
                let l = if absolute { l.abs() } else { l.max(T::ZERO) };
                sum += v[i * n + k] * l * v[j * n + k];
            }
            a[i * n + j] = sum;
            a[j * n + i] = sum;
        }
    }
}

/// `sqrt(x² + y²)` without overflow or underflow in the squares.
fn hypot<T: Real>(x: T, y: T) -> T {
    let (x, y) = (x.abs(), y.abs());
    let (big, small) = if x > y { (x, y) } else { (y, x) };
    if big == T::ZERO {
        return T::ZERO;
    }
    let r = small / big;
    big * (T::ONE + r * r).sqrt()
}

/// Eigenvalues into `d` and orthonormal eigenvectors (columns of `a`) of the symmetric
/// matrix `a` (row-major `n × n`, both triangles filled), by Householder reduction to
/// tridiagonal form and the implicit QL method with Wilkinson shifts (`tred2` and `tql2`
/// of EISPACK); `e` is scratch of `n` entries. A few times faster than Jacobi for the local
/// Hessians of sites, as each eigenvalue takes one or two QL iterations of `O(n)` rotations
/// where Jacobi rotates every pair several times; deterministic as well (a fixed sequence
/// of operations). False if some eigenvalue took more than 30 iterations.
fn tridiagonal_ql<T: Real>(a: &mut [T], d: &mut [T], e: &mut [T], n: usize) -> bool {
    if n == 0 {
        return true;
    }
    // Householder: row i is reduced against rows 0..i, from the last row up.
    for i in (1..n).rev() {
        let l = i - 1;
        let mut h = T::ZERO;
        if l > 0 {
            let scale = (0..=l).fold(T::ZERO, |s, k| s + a[i * n + k].abs());
            if scale == T::ZERO {
                e[i] = a[i * n + l];
            } else {
                for k in 0..=l {
                    a[i * n + k] /= scale;
                    h += a[i * n + k] * a[i * n + k];
                }
                let f = a[i * n + l];
                let g = if f >= T::ZERO { -h.sqrt() } else { h.sqrt() };
                e[i] = scale * g;
                h -= f * g;
                a[i * n + l] = f - g;
                let mut f = T::ZERO;
                for j in 0..=l {
                    a[j * n + i] = a[i * n + j] / h;
                    let mut g = T::ZERO;
                    for k in 0..=j {
                        g += a[j * n + k] * a[i * n + k];
                    }
                    for k in j + 1..=l {
                        g += a[k * n + j] * a[i * n + k];
                    }
                    e[j] = g / h;
                    f += e[j] * a[i * n + j];
                }
                let hh = f / (h + h);
                for j in 0..=l {
                    let f = a[i * n + j];
                    let g = e[j] - hh * f;
                    e[j] = g;
                    for k in 0..=j {
                        a[j * n + k] -= f * e[k] + g * a[i * n + k];
                    }
                }
            }
        } else {
            e[i] = a[i * n + l];
        }
        d[i] = h;
    }
    d[0] = T::ZERO;
    e[0] = T::ZERO;
    // Accumulate the transformations into `a`.
    for i in 0..n {
        if d[i] != T::ZERO {
            for j in 0..i {
                let mut g = T::ZERO;
                for k in 0..i {
                    g += a[i * n + k] * a[k * n + j];
                }
                for k in 0..i {
                    a[k * n + j] -= g * a[k * n + i];
                }
            }
        }
        d[i] = a[i * n + i];
        a[i * n + i] = T::ONE;
        for j in 0..i {
            a[j * n + i] = T::ZERO;
            a[i * n + j] = T::ZERO;
        }
    }
    // QL with implicit shifts on the tridiagonal (d, e).
    for i in 1..n {
        e[i - 1] = e[i];
    }
    e[n - 1] = T::ZERO;
    for l in 0..n {
        let mut iterations = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= T::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            if iterations == 30 {
                return false;
            }
            iterations += 1;
            let mut g = (d[l + 1] - d[l]) / (T::TWO * e[l]);
            let mut r = hypot(g, T::ONE);
            let signed = if g >= T::ZERO { r.abs() } else { -r.abs() };
            g = d[m] - d[l] + e[l] / (g + signed);
            let (mut s, mut c, mut p) = (T::ONE, T::ONE, T::ZERO);
            let mut underflow = false;
            for i in (l..m).rev() {
                let f = s * e[i];
                let b = c * e[i];
                r = hypot(f, g);
                e[i + 1] = r;
                if r == T::ZERO {
                    // Splits here: deflate and start again from `l`.
                    d[i + 1] -= p;
                    e[m] = T::ZERO;
                    underflow = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + T::TWO * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                for k in 0..n {
                    let f = a[k * n + i + 1];
                    a[k * n + i + 1] = s * a[k * n + i] + c * f;
                    a[k * n + i] = c * a[k * n + i] - s * f;
                }
            }
            if underflow {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = T::ZERO;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_and_two_by_two() {
        let e = SymmetricEigen::new(&[3.0, 0.0, 0.0, -1.0], 2);
        assert_eq!(e.values, vec![-1.0, 3.0]);
        let e = SymmetricEigen::new(&[2.0, 1.0, 1.0, 2.0], 2);
        assert!((e.values[0] - 1.0).abs() < 1e-15 && (e.values[1] - 3.0).abs() < 1e-15);
        let s = 0.5f64.sqrt();
        assert!((e.vectors[1].abs() - s).abs() < 1e-15);
    }

    #[test]
    fn tridiagonal_ql_agrees_with_jacobi() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in 1..=12 {
            for _ in 0..20 {
                let mut a = vec![0.0; n * n];
                for i in 0..n {
                    for j in i..n {
                        let x = next();
                        a[i * n + j] = x;
                        a[j * n + i] = x;
                    }
                }
                let (mut v, mut d, mut e) = (a.clone(), vec![0.0; n], vec![0.0; n]);
                assert!(tridiagonal_ql(&mut v, &mut d, &mut e, n));
                let mut sorted = d.clone();
                sorted.sort_by(f64::total_cmp);
                let reference = SymmetricEigen::new(&a, n).values;
                for (x, y) in sorted.iter().zip(&reference) {
                    assert!((x - y).abs() < 1e-13, "n = {n}: {x} vs {y}");
                }
                // A V = V diag(d), Vᵀ V = I.
                for i in 0..n {
                    for k in 0..n {
                        let av: f64 = (0..n).map(|j| a[i * n + j] * v[j * n + k]).sum();
                        assert!((av - d[k] * v[i * n + k]).abs() < 1e-13, "n = {n}");
                        let vv: f64 = (0..n).map(|j| v[j * n + i] * v[j * n + k]).sum();
                        let id = if i == k { 1.0 } else { 0.0 };
                        assert!((vv - id).abs() < 1e-13, "n = {n}");
                    }
                }
            }
        }
    }

    #[test]
    fn projection_clamps_negative_eigenvalues_only() {
        let mut a = [2.0, 1.0, 1.0, 2.0];
        let before = a;
        project_psd(&mut a, 2, &mut ProjectScratch::default());
        assert_eq!(a, before, "a positive definite matrix is left alone");
        // Eigenvalues 3 and -1 with eigenvectors (1, 1)/√2 and (1, -1)/√2.
        let mut a = [1.0, 2.0, 2.0, 1.0];
        project_psd(&mut a, 2, &mut ProjectScratch::default());
        for x in a {
            assert!((x - 1.5).abs() < 1e-14, "{a:?}");
        }
    }
}

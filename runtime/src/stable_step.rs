//! The largest eigenvalue of a symmetric operator given only as products, by Lanczos with
//! full reorthogonalisation: the highest squared frequency `λ_max(M⁻¹H)` of a model, which
//! bounds the time step of explicit integrators.
//!
//! Lanczos builds an orthonormal basis of the Krylov space of a start vector; the largest
//! eigenvalue of the small tridiagonal matrix it produces (a *Ritz value*, by
//! [`SymmetricEigen`]) converges to the operator's largest eigenvalue from below, fastest of
//! all its eigenvalues. Reorthogonalising every new vector against the whole basis (twice,
//! classical Gram–Schmidt, the second pass where the first cancelled much) keeps the basis orthogonal in floating point, so no spurious
//! copies of converged eigenvalues appear; the basis is at most [`MAX_ITERATIONS`] vectors.
//! Every inner product is summed in fixed chunks in a fixed order, and the start vector is
//! a fixed function of the node and component, so the estimate is bitwise the same for any
//! number of threads.

use rayon::prelude::*;

use crate::error::Result;
use crate::real::Real;
use crate::symmetric_eigen::SymmetricEigen;

/// The most Lanczos vectors kept (and so products taken).
pub(crate) const MAX_ITERATIONS: usize = 64;

/// Lanczos stops once the residual bound of the largest Ritz value is below this fraction
/// of it: the time step `2 / sqrt(λ)` is then known to about a quarter of a percent. On a
/// fine grid the top of the spectrum is a dense cluster, in which the bound shrinks only
/// slowly although the Ritz value has long converged; a tighter tolerance would mostly
/// buy iterations.
const TOLERANCE: f64 = 5e-3;

/// A second pass of Gram–Schmidt runs where the first one shrank the vector below this
/// fraction of its length (the criterion of Daniel, Gragg, Kaufman and Stewart): only then
/// can rounding have left a component along the basis that matters.
const REORTHOGONALISE: f64 = core::f64::consts::FRAC_1_SQRT_2;

/// How many iterations pass between looks at the Ritz values.
const CHECK_EVERY: usize = 4;

/// Entries summed in one piece of an inner product; the pieces are added in order.
const CHUNK: usize = 4096;

/// `Σ a_i b_i`, in fixed chunks, the chunks' sums added in order.
fn dot<T: Real, const N: usize>(a: &[[T; N]], b: &[[T; N]]) -> T {
    let pieces: Vec<T> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(a, b)| {
            let mut s = T::ZERO;
            for (a, b) in a.iter().zip(b) {
                for c in 0..N {
                    s += a[c] * b[c];
                }
            }
            s
        })
        .collect();
    pieces.into_iter().fold(T::ZERO, |s, p| s + p)
}

/// `y += k x`.
fn axpy<T: Real, const N: usize>(k: T, x: &[[T; N]], y: &mut [[T; N]]) {
    y.par_iter_mut()
        .with_min_len(CHUNK)
        .zip(x)
        .for_each(|(y, x)| {
            for c in 0..N {
                y[c] += k * x[c];
            }
        });
}

/// A start vector that no structure of a grid is orthogonal to: pseudo-random entries in
/// `[-1, 1)` from the place's index (SplitMix64), zero where `free` is false.
pub(crate) fn start_vector<T: Real, const N: usize>(
    nodes: usize,
    free: impl Fn(usize) -> bool,
) -> Vec<[T; N]> {
    (0..nodes)
        .map(|n| {
            core::array::from_fn(|c| {
                if !free(n) {
                    return T::ZERO;
                }
                let mut z = ((n * N + c) as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                z ^= z >> 31;
                T::from_f64((z >> 11) as f64 / (1u64 << 52) as f64 - 1.0)
            })
        })
        .collect()
}

/// The largest eigenvalue of the symmetric operator `apply` (`out = A x`) on the span of
/// vectors like `start` (zero where `start`'s structure is), estimated by Lanczos from
/// `start`: the largest Ritz value plus its residual bound `β_k |s_k|`, so that it errs
/// on the side of a larger eigenvalue (a smaller time step) where Lanczos stops before it
/// has converged. `dim` is the dimension of that span: Lanczos takes at most that many
/// products. Zero if `start` is zero.
pub(crate) fn largest_eigenvalue<T: Real, const N: usize>(
    start: Vec<[T; N]>,
    dim: usize,
    mut apply: impl FnMut(&[[T; N]], &mut [[T; N]]) -> Result<()>,
) -> Result<T> {
    let norm = dot(&start, &start).sqrt();
    if norm == T::ZERO || dim == 0 {
        return Ok(T::ZERO);
    }
    let iterations = MAX_ITERATIONS.min(dim);
    let mut basis: Vec<Vec<[T; N]>> = Vec::with_capacity(iterations);
    let mut q = start;
    q.iter_mut().flatten().for_each(|x| *x /= norm);
    let (mut alpha, mut beta) = (Vec::<T>::new(), Vec::<T>::new());
    let mut w = vec![[T::ZERO; N]; q.len()];
    let mut coefficients = Vec::with_capacity(iterations);
    for k in 0..iterations {
        apply(&q, &mut w)?;
        let a = dot(&q, &w);
        alpha.push(a);
        basis.push(q);
        // Full reorthogonalisation against every basis vector, this one included (which
        // removes `α q_k`, and `β q_{k-1}` with it); twice is enough.
        let mut b = dot(&w, &w).sqrt();
        for _ in 0..2 {
            coefficients.clear();
            coefficients.extend(basis.par_iter().map(|b| dot(b, &w)).collect::<Vec<T>>());
            for (b, &c) in basis.iter().zip(&coefficients) {
                axpy(-c, b, &mut w);
            }
            let before = b;
            b = dot(&w, &w).sqrt();
            if b >= T::from_f64(REORTHOGONALISE) * before {
                break;
            }
        }
        let scale = alpha
            .iter()
            .chain(&beta)
            .fold(T::ZERO, |m, v| m.max(v.abs()));
        // An invariant subspace: the Ritz values are eigenvalues.
        let exhausted = b <= T::EPSILON * scale || !b.is_finite();
        let last = k + 1 == iterations;
        if exhausted || last || (k + 1) % CHECK_EVERY == 0 {
            let (theta, bound) = largest_ritz(&alpha, &beta, b);
            let converged = bound <= T::from_f64(TOLERANCE) * theta.abs();
            if exhausted || last || converged {
                return Ok(if exhausted { theta } else { theta + bound });
            }
        }
        beta.push(b);
        q = std::mem::take(&mut w);
        q.iter_mut().flatten().for_each(|x| *x /= b);
        w = vec![[T::ZERO; N]; q.len()];
    }
    unreachable!("the last iteration returns")
}

/// The largest eigenvalue `θ` of the tridiagonal matrix with diagonal `alpha` and
/// off-diagonal `beta`, and the residual bound `|next| |s_last|` of its Ritz vector `s`.
fn largest_ritz<T: Real>(alpha: &[T], beta: &[T], next: T) -> (T, T) {
    let n = alpha.len();
    let mut t = vec![T::ZERO; n * n];
    for i in 0..n {
        t[i * n + i] = alpha[i];
        if i + 1 < n {
            t[i * n + i + 1] = beta[i];
            t[(i + 1) * n + i] = beta[i];
        }
    }
    let e = SymmetricEigen::new(&t, n);
    let theta = e.values[n - 1];
    let bound = next.abs() * e.vectors[(n - 1) * n + n - 1].abs();
    (theta, bound)
}

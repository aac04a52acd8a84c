//! Small vector operations that generated kernels call (by absolute path).
//!
//! Vectors are `[T; D]` arrays with `D` a const generic (`N` for vectors in space, `M` for
//! vectors in the parameter domain); every function is `#[inline(always)]` so that, for the
//! small `D` of real bodies, the optimiser sees straight-line code.
//!
//! Block kernels also take their slots' values as coordinate-major rows (one row per
//! component, one entry per site); [`rows`], [`take_row`] and [`take_rows`] cut them to the
//! block's sites.
//!
//! Singular points have a fixed, finite convention: [`unit`] of the zero vector is the zero
//! vector (the minimum-norm subgradient of `|v|` at 0), so the gradient of a norm is finite
//! everywhere; [`scaled_unit`] and [`axpy_unit`] follow it, and [`recip_or_zero`] carries it
//! to the derivatives of `sqrt` (0 at 0) and `atan2` (0 at the origin). They select rather
//! than branch, so a kernel's loop over sites has no branch per site.

use crate::potential::{SlotRows, SlotSource};
use crate::real::Real;

#[inline(always)]
pub fn zero<T: Real, const D: usize>() -> [T; D] {
    [T::ZERO; D]
}

#[inline(always)]
pub fn add<T: Real, const D: usize>(a: [T; D], b: [T; D]) -> [T; D] {
    core::array::from_fn(|i| a[i] + b[i])
}

#[inline(always)]
pub fn sub<T: Real, const D: usize>(a: [T; D], b: [T; D]) -> [T; D] {
    core::array::from_fn(|i| a[i] - b[i])
}

#[inline(always)]
pub fn neg<T: Real, const D: usize>(a: [T; D]) -> [T; D] {
    core::array::from_fn(|i| -a[i])
}

/// `s * v`.
#[inline(always)]
pub fn scale<T: Real, const D: usize>(s: T, v: [T; D]) -> [T; D] {
    core::array::from_fn(|i| s * v[i])
}

/// `acc += s * v`.
#[inline(always)]
pub fn axpy<T: Real, const D: usize>(acc: &mut [T; D], s: T, v: [T; D]) {
    for i in 0..D {
        acc[i] += s * v[i];
    }
}

/// `acc += v`.
#[inline(always)]
pub fn accumulate<T: Real, const D: usize>(acc: &mut [T; D], v: [T; D]) {
    for i in 0..D {
        acc[i] += v[i];
    }
}

#[inline(always)]
pub fn dot<T: Real, const D: usize>(a: [T; D], b: [T; D]) -> T {
    let mut s = T::ZERO;
    for i in 0..D {
        s += a[i] * b[i];
    }
    s
}

/// The Euclidean norm.
#[inline(always)]
pub fn norm<T: Real, const D: usize>(v: [T; D]) -> T {
    dot(v, v).sqrt()
}

/// `v / |v|`, and the zero vector where `|v| = 0`.
#[inline(always)]
pub fn unit<T: Real, const D: usize>(v: [T; D], norm_of_v: T) -> [T; D] {
    scale(inv_or_zero(T::ONE, norm_of_v), v)
}

/// The Hessian of `c (|v| − s)²` in `v`, `2c [(1 − s/|v|) I + (s/|v|) v̂ v̂ᵀ]`, projected onto
/// positive semi-definite matrices: its eigenvalue across `v̂`, `2c (1 − s/|v|)`, clamped at
/// zero (along `v̂` it is `2c`). Written row-major into `block` (`N × N`).
///
/// At `|v| = 0` the block is zero: the flux there is zero by convention and its derivative,
/// the unprojected block (`term_flux_linear`), is zero too, which is already PSD. `None` (and
/// `block` untouched) where `c` is negative or not finite, or `block` is not `N × N`: no closed
/// form, the caller projects numerically.
#[inline]
pub fn projected_norm_penalty_hessian<T: Real, const N: usize>(
    block: &mut [T],
    c: T,
    v: [T; N],
    s: T,
) -> Option<()> {
    // `is_finite` first: a NaN `c` compares false with everything.
    if !c.is_finite() || c < T::ZERO {
        return None;
    }
    norm_penalty_block(block, c, v, s, true)
}

/// `2c [a (I − v̂ v̂ᵀ) + v̂ v̂ᵀ]` with `a = 1 − s/|v|`, clamped at zero if `clamp`, into `block`;
/// zero at `|v| = 0`; `None` where `block` is not `N × N`.
#[inline(always)]
fn norm_penalty_block<T: Real, const N: usize>(
    block: &mut [T],
    c: T,
    v: [T; N],
    s: T,
    clamp: bool,
) -> Option<()> {
    if block.len() != N * N {
        return None;
    }
    let r = norm(v);
    if r == T::ZERO {
        block.iter_mut().for_each(|x| *x = T::ZERO);
        return Some(());
    }
    let two_c = c + c;
    let across = match clamp {
        true => (T::ONE - s / r).max(T::ZERO),
        false => T::ONE - s / r,
    };
    let u = scale(T::ONE / r, v);
    for i in 0..N {
        for j in 0..N {
            let along = u[i] * u[j];
            let identity = if i == j { T::ONE } else { T::ZERO };
            block[i * N + j] = two_c * (across * (identity - along) + along);
        }
    }
    Some(())
}

/// The Hessian of `c (|v| − s)²` in `v`, exact: `2c [(1 − s/|v|) (I − v̂ v̂ᵀ) + v̂ v̂ᵀ]`,
/// row-major into `block` (`N × N`); [`projected_norm_penalty_hessian`] without the clamp.
///
/// At `|v| = 0` the block is zero, the derivative of the flux's convention there (what
/// `term_flux_linear` gives). `None` (and `block` untouched) where `c` is not finite or
/// `block` is not `N × N`.
#[inline]
pub fn norm_penalty_hessian<T: Real, const N: usize>(
    block: &mut [T],
    c: T,
    v: [T; N],
    s: T,
) -> Option<()> {
    if !c.is_finite() {
        return None;
    }
    norm_penalty_block(block, c, v, s, false)
}

/// The Hessian of `c (⟨u, v⟩ − s)²` in `(u, v)`, exact: `2c (w wᵀ + g K)` with
/// `g = ⟨u, v⟩ − s`, `w = (v; u)` and `K` the swap of the two slots, row-major into `block`
/// (`2N × 2N`, `u`'s rows and columns first); [`projected_dot_penalty_hessian`] before its
/// projection. Symmetric bit for bit. `None` (and `block` untouched) where `c` is not finite
/// or `block` is not `2N × 2N`.
#[inline]
pub fn dot_penalty_hessian<T: Real, const N: usize>(
    block: &mut [T],
    c: T,
    u: [T; N],
    v: [T; N],
    s: T,
) -> Option<()> {
    let n2 = 2 * N;
    if block.len() != n2 * n2 || !c.is_finite() {
        return None;
    }
    let two_c = c + c;
    let g = dot(u, v) - s;
    let at = |k: usize| if k < N { v[k] } else { u[k - N] };
    for a in 0..n2 {
        for b in 0..n2 {
            // `K` pairs component `i` of one slot with component `i` of the other.
            let swap = if (a < N) != (b < N) && a % N == b % N {
                g
            } else {
                T::ZERO
            };
            block[a * n2 + b] = two_c * (at(a) * at(b) + swap);
        }
    }
    Some(())
}

/// `√(x² + y²)` without overflow or underflow of the squares: the 2 × 2 eigenvalue of
/// [`projected_dot_penalty_hessian`] squares inner products, which are already squares of
/// the slots' sizes.
#[inline(always)]
fn hypot<T: Real>(x: T, y: T) -> T {
    let (x, y) = (x.abs(), y.abs());
    let m = x.max(y);
    if m == T::ZERO {
        return T::ZERO;
    }
    let (x, y) = (x / m, y / m);
    m * (x * x + y * y).sqrt()
}

/// The Hessian of `c (⟨u, v⟩ − s)²` in `(u, v)`, projected onto positive semi-definite
/// matrices, in closed form. Written row-major into `block` (`2N × 2N`, `u`'s rows and
/// columns first).
///
/// With `g = ⟨u, v⟩ − s` the Hessian is `2c (w wᵀ + g K)`, `w = (v; u)`, `K` the swap of the
/// two slots. In the orthonormal coordinates `p = (δu + δv)/√2`, `m = (δu − δv)/√2` it is
/// `2c [[a aᵀ + g I, a bᵀ], [b aᵀ, b bᵀ − g I]]` with `a = (u + v)/√2`, `b = (v − u)/√2`:
/// eigenvalue `2c g` on the `p` orthogonal to `a`, `−2c g` on the `m` orthogonal to `b`
/// (`N − 1` each), and `2c` times the 2 × 2 block `[[|a|² + g, |a||b|], [|a||b|, |b|² − g]]`
/// on `(â, 0)`, `(0, b̂)`. Each is clamped at zero; the 2 × 2 block's trace `|u|² + |v|²` is
/// not negative, so at most one of its eigenvalues is, and its projection is
/// `λ₊/(λ₊ − λ₋) (B − λ₋ I)` without eigenvectors.
///
/// Where `a = 0` (`u = −v`) or `b = 0` (`u = v`) its unit vector is taken as zero (the
/// [`unit`] convention): the block's off-diagonal `|a||b|` is then zero, the eigenvalue of
/// that side (`g` or `−g`) covers every direction of it, which is what the clamped `g I` or
/// `−g I` term then says, and the 2 × 2 block's entry of that side multiplies a zero
/// vector. So the block is exact there too, and zero at `u = v = 0, s = 0`. `None` (and
/// `block` untouched) where `c` is negative or not finite, or `block` is not `2N × 2N`: no
/// closed form, the caller projects numerically.
#[inline]
pub fn projected_dot_penalty_hessian<T: Real, const N: usize>(
    block: &mut [T],
    c: T,
    u: [T; N],
    v: [T; N],
    s: T,
) -> Option<()> {
    let n2 = 2 * N;
    // `is_finite` first: a NaN `c` compares false with everything.
    if block.len() != n2 * n2 || !c.is_finite() || c < T::ZERO {
        return None;
    }
    let d = dot(u, v);
    let g = d - s;
    let (sum, diff) = (add(u, v), sub(v, u));
    let (norm_sum, norm_diff) = (norm(sum), norm(diff));
    let (a_hat, b_hat) = (unit(sum, norm_sum), unit(diff, norm_diff));
    // `|a|²`, `|b|²` and `|a||b|` (the √2 of `a` and `b` halves the squares).
    let half = T::HALF;
    let (aa, bb) = (half * norm_sum * norm_sum, half * norm_diff * norm_diff);
    let ab = half * norm_sum * norm_diff;
    // The 2 × 2 block `[[aa + g, ab], [ab, bb − g]]`: half the difference of its diagonal
    // is `⟨u, v⟩ + g` (as `aa − bb = 2⟨u, v⟩`), its determinant `−g (2⟨u, v⟩ + g)`, both
    // without cancellation beyond `g`'s own.
    let (mut p11, mut p12, mut p22) = (aa + g, ab, bb - g);
    if g * (d + d + g) > T::ZERO {
        // A negative determinant: `λ₊ > 0 > λ₋`, `λ₋ = det / λ₊` (no cancellation).
        let upper = half * (aa + bb) + hypot(d + g, ab);
        let lower = -g * ((d + d + g) / upper);
        let k = upper / (upper - lower);
        p11 = k * (p11 - lower);
        p12 = k * p12;
        p22 = k * (p22 - lower);
    }
    let (g_plus, g_minus) = (g.max(T::ZERO), (-g).max(T::ZERO));
    let (p11, p22) = (p11 - g_plus, p22 - g_minus);
    // `pp`, `mm`, `pm` are the blocks in `(p, m)` over `2c`; back in `(u, v)` the blocks are
    // `c` times their signed sums.
    for i in 0..N {
        for j in 0..N {
            let identity = if i == j { T::ONE } else { T::ZERO };
            // Products of two components first, so that the `uu` and `vv` blocks are
            // symmetric bit for bit.
            let pp = g_plus * identity + p11 * (a_hat[i] * a_hat[j]);
            let mm = g_minus * identity + p22 * (b_hat[i] * b_hat[j]);
            let pm = p12 * (a_hat[i] * b_hat[j]);
            let mp = p12 * (b_hat[i] * a_hat[j]);
            block[i * n2 + j] = c * ((pp + mm) + (pm + mp));
            block[(N + i) * n2 + N + j] = c * ((pp + mm) - (pm + mp));
            // The `uv` block and its transpose, the same bits.
            let uv = c * ((pp - mm) + (mp - pm));
            block[i * n2 + N + j] = uv;
            block[(N + j) * n2 + i] = uv;
        }
    }
    Some(())
}

/// The vector with `s` at component `i` and zero elsewhere.
#[inline(always)]
pub fn basis<T: Real, const D: usize>(i: usize, s: T) -> [T; D] {
    let mut v = [T::ZERO; D];
    v[i] = s;
    v
}

/// Component `i`.
#[inline(always)]
pub fn component<T: Real, const D: usize>(v: [T; D], i: usize) -> T {
    v[i]
}

/// `1 / x`, and zero where `x = 0`: the derivative factors of `sqrt` and `|v|` at zero follow
/// the zero-vector convention through this.
#[inline(always)]
pub fn recip_or_zero<T: Real>(x: T) -> T {
    // Both sides are computed and one is selected, so there is no branch per site.
    let r = T::ONE / x;
    if x == T::ZERO {
        T::ZERO
    } else {
        r
    }
}

/// `s / n` where `n > 0`, and zero otherwise: the factor of the norm-gradient helpers. The
/// quotient is computed either way and discarded at `n = 0`, so the helpers compile to a select
/// rather than a branch, and a loop over sites stays straight-line.
#[inline(always)]
fn inv_or_zero<T: Real>(s: T, n: T) -> T {
    let k = s / n;
    if n > T::ZERO {
        k
    } else {
        T::ZERO
    }
}

/// `s * v / |v|` given `norm_of_v = |v|`, and the zero vector where `|v| = 0`: the gradient
/// of `s |v|` with respect to `v`.
#[inline(always)]
pub fn scaled_unit<T: Real, const D: usize>(s: T, v: [T; D], norm_of_v: T) -> [T; D] {
    scale(inv_or_zero(s, norm_of_v), v)
}

/// `acc += s * v / |v|` given `norm_of_v = |v|`; adds zero where `|v| = 0`.
///
/// At `|v| = 0` this adds `0 * v` (a zero of either sign, since `v` is zero there), so a
/// `-0.0` in `acc` may become `+0.0`; every kernel goes through this one helper, so per-site
/// and block kernels agree bit for bit.
#[inline(always)]
pub fn axpy_unit<T: Real, const D: usize>(acc: &mut [T; D], s: T, v: [T; D], norm_of_v: T) {
    axpy(acc, inv_or_zero(s, norm_of_v), v);
}

/// Rows `first..first + D` of `rows`, each cut to its first `sites` values: the `D` components
/// of one slot in the coordinate-major rows of a block kernel.
#[inline(always)]
pub fn rows<'a, T, const D: usize>(rows: &[&'a [T]], first: usize, sites: usize) -> [&'a [T]; D] {
    core::array::from_fn(|c| &rows[first + c][..sites])
}

/// Rows of slot values as a [`SlotSource`]: read `k` is `rows[k * N .. (k + 1) * N]`, the
/// layout of [`crate::block::flux_block`].
#[derive(Clone, Copy)]
pub struct RowSlots<'a, T> {
    rows: &'a [&'a [T]],
}

impl<'a, T> RowSlots<'a, T> {
    pub fn new(rows: &'a [&'a [T]]) -> Self {
        Self { rows }
    }
}

impl<'a, T: Real, const N: usize> SlotSource<'a, T, N> for RowSlots<'a, T> {
    type Rows = [&'a [T]; N];

    #[inline(always)]
    fn rows(&self, read: usize, sites: usize) -> [&'a [T]; N] {
        rows(self.rows, read * N, sites)
    }

    #[inline(always)]
    fn row_count(&self) -> usize {
        self.rows.len()
    }
}

impl<T: Real, const N: usize> SlotRows<T, N> for [&[T]; N] {
    #[inline(always)]
    fn at(&self, i: usize) -> [T; N] {
        core::array::from_fn(|c| self[c][i])
    }
}

/// The next row of `rows`, cut to its first `sites` values: a row a block kernel writes.
#[inline(always)]
pub fn take_row<'a, 'b: 'a, T>(
    rows: &mut core::slice::IterMut<'a, &'b mut [T]>,
    sites: usize,
) -> &'a mut [T] {
    match rows.next() {
        Some(row) => &mut row[..sites],
        None => panic!("a block kernel was given too few rows"),
    }
}

/// The next `D` rows of `rows`, each cut to its first `sites` values: the components of one
/// slot that a block kernel writes.
#[inline(always)]
pub fn take_rows<'a, 'b: 'a, T, const D: usize>(
    rows: &mut core::slice::IterMut<'a, &'b mut [T]>,
    sites: usize,
) -> [&'a mut [T]; D] {
    core::array::from_fn(|_| take_row(rows, sites))
}

/// The sum of `values` in eight interleaved partial sums (`values[i]` into lane `i % 8`),
/// then pairwise, `((l0 + l1) + (l2 + l3)) + ((l4 + l5) + (l6 + l7))`: a fixed order, so
/// deterministic, without the serial dependency of a sum in site order, which would bound a
/// block kernel's speed. Eight lanes are four vectors of f64 even on SSE2, enough to hide the
/// latency of an addition.
#[inline(always)]
pub fn sum_in_lanes<T: Real>(values: &[T]) -> T {
    let [sum] = sums_in_lanes([values], values.len());
    sum
}

/// [`sum_in_lanes`] of `K` rows of `len` values, each row's additions in the same order as
/// there, so each sum has the same bits. Row after row, each in whole chunks of the lanes:
/// interleaving the rows' chunks in one loop made the vectoriser shuffle lanes between rows.
#[inline(always)]
pub(crate) fn sums_in_lanes<T: Real, const K: usize>(rows: [&[T]; K], len: usize) -> [T; K] {
    const LANES: usize = 8;
    let mut out = [T::ZERO; K];
    for (sum, row) in out.iter_mut().zip(rows) {
        let mut l = [T::ZERO; LANES];
        let mut chunks = row[..len].chunks_exact(LANES);
        for chunk in &mut chunks {
            for (lane, &v) in l.iter_mut().zip(chunk) {
                *lane += v;
            }
        }
        for (lane, &v) in l.iter_mut().zip(chunks.remainder()) {
            *lane += v;
        }
        *sum = ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7]));
    }
    out
}

/// Where the `D` flux rows of read `read` start in a block kernel's flux buffer of `len`
/// values (`at[read * D + c]`), each checked to hold `sites` values, so that the kernel's loop
/// indexes the buffer without bounds checks.
#[inline(always)]
pub fn flux_starts<const D: usize>(
    len: usize,
    at: &[usize],
    read: usize,
    sites: usize,
) -> [usize; D] {
    core::array::from_fn(|c| {
        let start = at[read * D + c];
        if start > len || sites > len - start {
            flux_row_past_end(c, read)
        }
        start
    })
}

// The panics of block kernels' checks are out of line: formatting a message inline, even on
// a branch never taken, keeps its arguments alive and costs the kernel's loop registers.

#[cold]
#[inline(never)]
fn flux_row_past_end(c: usize, read: usize) -> ! {
    panic!("flux row {c} of read {read} of a block kernel ends past its buffer")
}

/// A block kernel's term was given `given` rows of `rows` where it takes `want`.
#[cold]
#[inline(never)]
pub fn wrong_row_count(term: usize, rows: &str, want: usize, given: usize) -> ! {
    panic!("term {term} takes {want} `{rows}` rows, but {given} were given")
}

/// A block kernel's term was given `given` flux scales where it takes `want`, one a read.
#[cold]
#[inline(never)]
pub fn wrong_scale_count(term: usize, want: usize, given: usize) -> ! {
    panic!("term {term} takes {want} `flux_scale` values (one a read), but {given} were given")
}

/// A block kernel's term of `reads` reads (not two) was asked to store its fluxes paired.
#[cold]
#[inline(never)]
pub fn unpaired_term(term: usize, reads: usize) -> ! {
    panic!("term {term} reads {reads} slots, but only a term of two stores its fluxes paired")
}

/// A block kernel's term was given a densities row shorter than its `sites`.
#[cold]
#[inline(never)]
pub fn short_density_row(term: usize, sites: usize, len: usize) -> ! {
    panic!("term {term} takes a `densities` row of {sites} sites, but it has {len}")
}

/// The rows `flux`, each cut to `sites`, one after another in one buffer, and where each
/// starts: the flux buffer of a block kernel for a caller that holds separate rows.
pub fn flux_rows_to_buffer<T: Copy>(flux: &[&mut [T]], sites: usize) -> (Vec<T>, Vec<usize>) {
    let mut buffer = Vec::with_capacity(flux.len() * sites);
    for row in flux {
        buffer.extend_from_slice(&row[..sites]);
    }
    (buffer, (0..flux.len()).map(|k| k * sites).collect())
}

/// The inverse of [`flux_rows_to_buffer`]: the buffer's rows back into `flux`.
pub fn flux_buffer_to_rows<T: Copy>(buffer: &[T], flux: &mut [&mut [T]], sites: usize) {
    for (k, row) in flux.iter_mut().enumerate() {
        row[..sites].copy_from_slice(&buffer[k * sites..(k + 1) * sites]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The order [`sum_in_lanes`] documents, written out: value `i` into lane `i % 8` in
    /// site order, then the lanes pairwise.
    fn sum_in_documented_order(values: &[f64]) -> f64 {
        let mut l = [0.0; 8];
        for (i, &v) in values.iter().enumerate() {
            l[i % 8] += v;
        }
        ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7]))
    }

    /// One row or several summed at once give each row's sum in the documented order, bit
    /// for bit, at every length (whole chunks of lanes and remainders).
    #[test]
    fn rows_summed_together_equal_each_sum() {
        for len in 0..40 {
            let row = |k: usize| -> Vec<f64> {
                (0..len)
                    .map(|i| ((i * 7 + k * 13) % 11) as f64 * 0.37 - 1.9 + 1e-9 * i as f64)
                    .collect()
            };
            let (a, b, c) = (row(0), row(1), row(2));
            let one = sum_in_lanes(&a);
            let two = sums_in_lanes([&a[..], &b[..]], len);
            let three = sums_in_lanes([&a[..], &b[..], &c[..]], len);
            let want = |r: &Vec<f64>| sum_in_documented_order(r).to_bits();
            assert_eq!(one.to_bits(), want(&a), "len {len}");
            for (got, r) in two.iter().zip([&a, &b]) {
                assert_eq!(got.to_bits(), want(r), "len {len}");
            }
            for (got, r) in three.iter().zip([&a, &b, &c]) {
                assert_eq!(got.to_bits(), want(r), "len {len}");
            }
        }
    }

    /// The Hessian of `c (⟨u, v⟩ − s)²` in `(u, v)` as derived: `2c (w wᵀ + g K)`, `w = (v; u)`,
    /// `K` the swap of the two slots (row-major `2N × 2N`).
    fn dot_penalty_hessian<const N: usize>(c: f64, u: [f64; N], v: [f64; N], s: f64) -> Vec<f64> {
        let n2 = 2 * N;
        let g = dot(u, v) - s;
        let w: Vec<f64> = v.iter().chain(&u).copied().collect();
        let mut h = vec![0.0; n2 * n2];
        for a in 0..n2 {
            for b in 0..n2 {
                let swap = if a % N == b % N && a / N != b / N {
                    g
                } else {
                    0.0
                };
                h[a * n2 + b] = 2.0 * c * (w[a] * w[b] + swap);
            }
        }
        h
    }

    /// `V max(Λ, 0) Vᵀ` by the eigensolver.
    fn eigenvalue_clamp(h: &[f64], n: usize) -> (Vec<f64>, f64) {
        let e = crate::symmetric_eigen::SymmetricEigen::new(h, n);
        let mut p = vec![0.0; n * n];
        for (k, &l) in e.values.iter().enumerate() {
            for i in 0..n {
                for j in 0..n {
                    p[i * n + j] += l.max(0.0) * e.vectors[i * n + k] * e.vectors[j * n + k];
                }
            }
        }
        (p, e.values[0])
    }

    fn frobenius(a: &[f64]) -> f64 {
        a.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    fn distance(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    }

    /// The closed form against the eigenvalue clamp of the derived Hessian, to 1e-12 of the
    /// Hessian's size; PSD; the Hessian itself where that is PSD; exactly symmetric.
    fn check_dot_penalty<const N: usize>(c: f64, u: [f64; N], v: [f64; N], s: f64) {
        let n2 = 2 * N;
        let h = dot_penalty_hessian(c, u, v, s);
        let (want, lowest) = eigenvalue_clamp(&h, n2);
        let mut got = vec![f64::NAN; n2 * n2];
        assert!(projected_dot_penalty_hessian(&mut got, c, u, v, s).is_some());
        let size = frobenius(&h).max(f64::MIN_POSITIVE);
        let case = format!("c {c:e}, u {u:?}, v {v:?}, s {s:e}");
        assert!(got.iter().all(|x| x.is_finite()), "{case}: {got:?}");
        let err = distance(&got, &want);
        assert!(err <= 1e-12 * size, "{case}: {err:e} of {size:e}");
        for a in 0..n2 {
            for b in 0..a {
                assert_eq!(
                    got[a * n2 + b].to_bits(),
                    got[b * n2 + a].to_bits(),
                    "{case}"
                );
            }
        }
        let (_, lowest_got) = eigenvalue_clamp(&got, n2);
        assert!(
            lowest_got >= -1e-12 * size,
            "{case}: not PSD, {lowest_got:e}"
        );
        if lowest >= 0.0 {
            let err = distance(&got, &h);
            assert!(
                err <= 1e-12 * size,
                "{case}: PSD Hessian changed by {err:e}"
            );
        }
    }

    /// A deterministic stream of numbers in `[-1, 1)`.
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }

        fn vector<const N: usize>(&mut self, scale: f64) -> [f64; N] {
            core::array::from_fn(|_| scale * self.next())
        }
    }

    fn dot_penalty_cases<const N: usize>(seed: u64) {
        let mut rng = Lcg(seed);
        // Tiny and huge slots as far as the reference allows: the eigensolver squares the
        // Hessian's entries (`|u|²`), which must neither underflow nor overflow.
        for magnitude in [1.0, 1e-60, 1e60] {
            for _ in 0..200 {
                let c = 10f64.powf(2.0 * rng.next());
                let u: [f64; N] = rng.vector(magnitude);
                let v: [f64; N] = rng.vector(magnitude);
                let uv = dot(u, v);
                let size = norm(u) * norm(v);
                // The rest product anywhere from far below to far above `⟨u, v⟩`, and at it.
                let t = rng.next();
                let parallel = scale(rng.next() * 3.0, u);
                for s in [2.0 * size * t, uv, uv * (1.0 + 1e-14 * t), -uv, 0.0] {
                    check_dot_penalty(c, u, v, s);
                    check_dot_penalty(c, u, parallel, s);
                    check_dot_penalty(c, u, u, s);
                    check_dot_penalty(c, u, neg(u), s);
                    check_dot_penalty(c, [0.0; N], v, s);
                    check_dot_penalty(c, u, [0.0; N], s);
                    // Nearly parallel: `v − u` of the size of the rounding of `u + v`.
                    let near = core::array::from_fn(|i| u[i] * (1.0 + 1e-15 * rng.next()));
                    check_dot_penalty(c, u, near, s);
                }
                check_dot_penalty(c, [0.0; N], [0.0; N], magnitude * magnitude * t);
            }
        }
    }

    #[test]
    fn dot_penalty_projection_is_the_eigenvalue_clamp() {
        dot_penalty_cases::<2>(1);
        dot_penalty_cases::<3>(2);
        dot_penalty_cases::<4>(3);
    }

    /// Zero at the origin with zero rest product, `None` where there is no closed form.
    #[test]
    fn dot_penalty_projection_edges() {
        let mut block = [f64::NAN; 16];
        let (u, v) = ([0.0; 2], [0.0; 2]);
        assert!(projected_dot_penalty_hessian(&mut block, 1.0, u, v, 0.0).is_some());
        assert!(block.iter().all(|&x| x == 0.0));
        let (u, v) = ([1.0, 2.0], [0.5, -1.0]);
        for c in [-1.0, f64::NAN, f64::INFINITY] {
            let mut block = [7.0; 16];
            assert!(projected_dot_penalty_hessian(&mut block, c, u, v, 0.3).is_none());
            assert!(block.iter().all(|&x| x == 7.0));
        }
        let mut small = [0.0; 4];
        assert!(projected_dot_penalty_hessian(&mut small, 1.0, u, v, 0.3).is_none());
        let mut zero = [f64::NAN; 16];
        assert!(projected_dot_penalty_hessian(&mut zero, 0.0, u, v, 0.3).is_some());
        assert!(zero.iter().all(|&x| x == 0.0));
    }
}

//! The baseline of the grid-force benchmark: stretch + shear + bending of a body
//! `Q ⊂ R² -> R³` on a full `n_0 × n_1` grid, written by hand for exactly the reference scheme
//! the runtime discretises the built-in potentials with.
//!
//! - stretch along axis `j` at the midpoint of every `j`-edge, `∂_j r = (r[p+e_j] − r[p]) / h_j`;
//! - shear at the centre of every face, each derivative the average of the face's two parallel
//!   edge differences, both ordered pairs `(0, 1)` and `(1, 0)` (one evaluation with
//!   `c_01 + c_10`, since both read the same two derivatives);
//! - bending along axis `j` at every node with both `j`-neighbours,
//!   `(r[p+e_j] − 2 r[p] + r[p−e_j]) / h_j²`;
//!
//! energy `Σ_sites V ℓ` with `V = h_0 h_1`, force `−∇E_h` exactly, the gradient of the norm at
//! zero taken as zero (as the generated kernels do).
//!
//! The rest shape enters only through scalars (rest lengths, rest inner products, rest
//! curvatures), precomputed once per site.
//!
//! # How an evaluation runs
//!
//! Rows are slabs of constant `p_0`; nodes of a row are contiguous. The rows are cut into
//! chunks evaluated in parallel, each writing its own slice of the force. A chunk walks its
//! rows in order, keeping the gradient contributions of the sites that couple rows (axis-0
//! edges, faces, axis-0 bending) for the last three rows in a ring: for row `i` it first
//! computes those of row `i + 1`, then gathers row `i` from rows `i − 1 ..= i + 1` together
//! with the in-row sites (axis-1 edges and bending). Every site is computed once, apart from
//! the two halo rows at each chunk's ends; everything a chunk touches stays in cache.
//!
//! Inside a chunk everything is structure-of-arrays: each row of positions is transposed
//! once into three coordinate rows (a ring of four), and every site loop reads and writes
//! whole coordinate rows, so that it vectorises; site energies go to a row buffer summed
//! with independent partial sums for the same reason.

use std::sync::Mutex;

use frechet::Real;
use rayon::prelude::*;

type V3<T> = [T; 3];

/// Scratch buffers, indexed by rayon thread index modulo this: more than any pool here has
/// threads, so no two workers share one.
const SCRATCH_SLOTS: usize = 64;

#[inline(always)]
fn sub<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn add<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn scale<T: Real>(s: T, a: V3<T>) -> V3<T> {
    [s * a[0], s * a[1], s * a[2]]
}

#[inline(always)]
fn dot<T: Real>(a: V3<T>, b: V3<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Coefficients of the three potentials and the grid's spacing.
#[derive(Clone, Copy, Debug)]
pub struct Coefficients<T> {
    pub stretch: [T; 2],
    /// `c_01` and `c_10` (the benchmark uses equal ones, eq. 25).
    pub shear: [T; 2],
    pub bending: [T; 2],
}

/// Stretch, shear and bending of one body on one grid, with the rest shape folded in.
pub struct HandGrid<T> {
    n0: usize,
    n1: usize,
    /// `V` times each potential's coefficient, for the energy.
    e_stretch: [T; 2],
    e_shear: T,
    e_bend: [T; 2],
    /// Factors turning a site's excess into the gradient at its nodes.
    g_stretch: [T; 2],
    g_shear: [T; 2],
    g_bend: [T; 2],
    inv_h: [T; 2],
    half_inv_h: [T; 2],
    inv_h2: [T; 2],
    /// Rest lengths `|∂_0 s|` of axis-0 edges (`(n_0 − 1) × n_1`) and `|∂_1 s|` of axis-1
    /// edges (`n_0 × (n_1 − 1)`).
    rest_len0: Vec<T>,
    rest_len1: Vec<T>,
    /// Rest `<∂_0 s, ∂_1 s>` at faces (`(n_0 − 1) × (n_1 − 1)`).
    rest_pro: Vec<T>,
    /// Rest `|∂²_0 s|` at nodes of rows `1..n_0 − 1` (`(n_0 − 2) × n_1`) and `|∂²_1 s|` at
    /// nodes of columns `1..n_1 − 1` (`n_0 × (n_1 − 2)`).
    rest_curv0: Vec<T>,
    rest_curv1: Vec<T>,
    /// Ring and row buffers, one set per worker thread, kept between evaluations.
    scratch: Vec<Mutex<Vec<T>>>,
    /// Length of every coordinate row in the scratch: a row of `n_1` plus two entries of
    /// padding, which read as zero where a site to the left or right does not exist.
    stride: usize,
}

impl<T: Real> HandGrid<T> {
    /// A grid of `n0 × n1` nodes, spacing `h`, rest shape `rest` (row-major, last axis
    /// fastest, as the runtime numbers nodes).
    pub fn new(n: [usize; 2], h: [T; 2], c: Coefficients<T>, rest: &[V3<T>]) -> Self {
        let [n0, n1] = n;
        assert!(n0 >= 3 && n1 >= 3 && rest.len() == n0 * n1);
        let v = h[0] * h[1];
        let two = T::TWO;
        let inv_h = [T::ONE / h[0], T::ONE / h[1]];
        let half_inv_h = [T::HALF * inv_h[0], T::HALF * inv_h[1]];
        let inv_h2 = [inv_h[0] * inv_h[0], inv_h[1] * inv_h[1]];
        let shear = c.shear[0] + c.shear[1];
        let at = |i: usize, j: usize| rest[i * n1 + j];

        let mut rest_len0 = Vec::with_capacity((n0 - 1) * n1);
        let mut rest_pro = Vec::with_capacity((n0 - 1) * (n1 - 1));
        for i in 0..n0 - 1 {
            for j in 0..n1 {
                rest_len0.push(
                    dot(
                        scale(inv_h[0], sub(at(i + 1, j), at(i, j))),
                        scale(inv_h[0], sub(at(i + 1, j), at(i, j))),
                    )
                    .sqrt(),
                );
            }
            for j in 0..n1 - 1 {
                let (a, b) = face_derivatives(
                    [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)],
                    half_inv_h,
                );
                rest_pro.push(dot(a, b));
            }
        }
        let mut rest_len1 = Vec::with_capacity(n0 * (n1 - 1));
        for i in 0..n0 {
            for j in 0..n1 - 1 {
                let d = scale(inv_h[1], sub(at(i, j + 1), at(i, j)));
                rest_len1.push(dot(d, d).sqrt());
            }
        }
        let curv = |a: V3<T>, b: V3<T>, c: V3<T>, s: T| {
            let k = scale(s, add(sub(a, scale(two, b)), c));
            dot(k, k).sqrt()
        };
        let mut rest_curv0 = Vec::with_capacity((n0 - 2) * n1);
        for i in 1..n0 - 1 {
            for j in 0..n1 {
                rest_curv0.push(curv(at(i - 1, j), at(i, j), at(i + 1, j), inv_h2[0]));
            }
        }
        let mut rest_curv1 = Vec::with_capacity(n0 * (n1 - 2));
        for i in 0..n0 {
            for j in 1..n1 - 1 {
                rest_curv1.push(curv(at(i, j - 1), at(i, j), at(i, j + 1), inv_h2[1]));
            }
        }
        Self {
            n0,
            n1,
            e_stretch: [v * c.stretch[0], v * c.stretch[1]],
            e_shear: v * shear,
            e_bend: [v * c.bending[0], v * c.bending[1]],
            // ∂(V c e²)/∂r at an edge end: 2 V c e/|d| · d / h.
            g_stretch: [
                two * v * c.stretch[0] * inv_h[0],
                two * v * c.stretch[1] * inv_h[1],
            ],
            // ∂(V C e²)/∂a = 2 V C e b, and ∂a/∂r = ±1/(2 h_0) at every corner.
            g_shear: [
                two * v * shear * half_inv_h[0],
                two * v * shear * half_inv_h[1],
            ],
            // ∂(V c e²)/∂r at the outer nodes: 2 V c e/|k| · k / h².
            g_bend: [
                two * v * c.bending[0] * inv_h2[0],
                two * v * c.bending[1] * inv_h2[1],
            ],
            inv_h,
            half_inv_h,
            inv_h2,
            rest_len0,
            rest_len1,
            rest_pro,
            rest_curv0,
            rest_curv1,
            scratch: (0..SCRATCH_SLOTS).map(|_| Mutex::new(Vec::new())).collect(),
            stride: n1 + 2,
        }
    }

    /// Rows per chunk: one chunk per thread would leave a busy core's share unstolen, many
    /// small ones would recompute many halo rows; four per thread balances the two.
    fn chunk_rows(&self) -> usize {
        let threads = rayon::current_num_threads();
        let chunks = if threads == 1 { 1 } else { 4 * threads };
        self.n0.div_ceil(chunks).max(4)
    }

    /// Writes `−∇E_h(x)` into `force` and returns `E_h(x)`.
    pub fn force(&self, x: &[V3<T>], force: &mut [V3<T>]) -> T {
        assert_eq!(x.len(), self.n0 * self.n1);
        assert_eq!(force.len(), x.len());
        let rows = self.chunk_rows();
        let energies: Vec<T> = force
            .par_chunks_mut(rows * self.n1)
            .enumerate()
            .map(|(c, f)| self.chunk(x, c * rows, f))
            .collect();
        energies.into_iter().fold(T::ZERO, |a, b| a + b)
    }

    fn chunk(&self, x: &[V3<T>], first: usize, force: &mut [V3<T>]) -> T {
        let (n0, n1, l) = (self.n0, self.n1, self.stride);
        let last = first + force.len() / n1;
        let slot = rayon::current_thread_index().unwrap_or(0) % self.scratch.len();
        let mut guard = self.scratch[slot].lock().unwrap_or_else(|e| e.into_inner());
        let total = (XR + RING + IN_ROW + 1) * l;
        if guard.len() != total {
            guard.clear();
            guard.resize(total, T::ZERO);
        }
        let (xr, rest) = guard.split_at_mut(XR * l);
        let (ring, rest) = rest.split_at_mut(RING * l);
        let (in_row, en) = rest.split_at_mut(IN_ROW * l);

        let load = |xr: &mut [T], r: usize| {
            let base = (r % 4) * 3 * l;
            let (cx, rest) = xr[base..base + 3 * l].split_at_mut(l);
            let (cy, cz) = rest.split_at_mut(l);
            for (j, p) in x[r * n1..(r + 1) * n1].iter().enumerate() {
                cx[j] = p[0];
                cy[j] = p[1];
                cz[j] = p[2];
            }
        };
        for r in first.saturating_sub(2)..(first + 2).min(n0) {
            load(xr, r);
        }
        let mut energy = T::ZERO;
        self.coupling_row(xr, first as isize - 1, ring, en);
        energy += self.coupling_row(xr, first as isize, ring, en);
        for i in first..last {
            if i + 2 < n0 {
                load(xr, i + 2);
            }
            let e = self.coupling_row(xr, i as isize + 1, ring, en);
            // The next chunk's first row is needed here but counted there.
            if i + 1 < last {
                energy += e;
            }
            energy += self.in_row(xr, i, in_row, en);
            self.gather(
                i,
                ring,
                in_row,
                &mut force[(i - first) * n1..(i - first + 1) * n1],
            );
        }
        energy
    }

    /// Coordinate rows `r` (of the ring of transposed positions), shifted by `k` columns.
    fn row<'a>(&self, xr: &'a [T], r: usize, k: usize) -> Row<'a, T> {
        let l = self.stride;
        let base = (r % 4) * 3 * l;
        let n = self.n1 - k;
        Row {
            x: &xr[base + k..][..n],
            y: &xr[base + l + k..][..n],
            z: &xr[base + 2 * l + k..][..n],
        }
    }

    /// The gradient contributions of the sites based in row `i` that couple it to other rows
    /// (axis-0 edges and faces to row `i + 1`, axis-0 bending at row `i`) into ring row
    /// `i mod 3`; returns their energy.
    fn coupling_row(&self, xr: &[T], i: isize, ring: &mut [T], en: &mut [T]) -> T {
        let (n0, n1, l) = (self.n0 as isize, self.n1, self.stride);
        let base = (i + 3) as usize % 3 * RING_ROW * l;
        let mut out = ring[base..base + RING_ROW * l].chunks_exact_mut(l);
        let mut next3 = || {
            let (x, y, z) = (
                out.next().unwrap(),
                out.next().unwrap(),
                out.next().unwrap(),
            );
            RowMut { x, y, z }
        };
        let (mut e0, mut fa, mut fb, mut b0) = (next3(), next3(), next3(), next3());
        let mut energy = T::ZERO;
        if i < 0 || i >= n0 - 1 {
            e0.fill_zero();
            fa.fill_zero();
            fb.fill_zero();
        } else {
            let iu = i as usize;
            let (here, next) = (self.row(xr, iu, 0), self.row(xr, iu + 1, 0));
            let rest = &self.rest_len0[iu * n1..(iu + 1) * n1];
            let (s, w, c) = (self.inv_h[0], self.g_stretch[0], self.e_stretch[0]);
            edges(
                &here,
                &next,
                rest,
                s,
                w,
                c,
                &mut e0.shift(0, n1),
                &mut en[..n1],
            );
            energy += sum(&en[..n1]);
            let m = n1 - 1;
            let rest = &self.rest_pro[iu * m..(iu + 1) * m];
            let corners = [
                here.take(m),
                next.take(m),
                self.row(xr, iu, 1),
                self.row(xr, iu + 1, 1),
            ];
            fa.zero_at(0);
            fb.zero_at(0);
            fa.zero_at(n1);
            fb.zero_at(n1);
            let (mut a, mut b) = (fa.shift(1, m), fb.shift(1, m));
            faces(
                &corners,
                rest,
                self.half_inv_h,
                self.g_shear,
                self.e_shear,
                &mut a,
                &mut b,
                &mut en[..m],
            );
            energy += sum(&en[..m]);
        }
        if i <= 0 || i >= n0 - 1 {
            b0.fill_zero();
        } else {
            let iu = i as usize;
            let rows = [
                self.row(xr, iu - 1, 0),
                self.row(xr, iu, 0),
                self.row(xr, iu + 1, 0),
            ];
            let rest = &self.rest_curv0[(iu - 1) * n1..iu * n1];
            let (s, w, c) = (self.inv_h2[0], self.g_bend[0], self.e_bend[0]);
            bends(&rows, rest, s, w, c, &mut b0.shift(0, n1), &mut en[..n1]);
            energy += sum(&en[..n1]);
        }
        energy
    }

    /// The gradient contributions of the sites inside row `i` (axis-1 edges and bending),
    /// padded so that column `j` reads its left site at `j` and its right one at `j + 1`
    /// (bending: `j`, `j + 1`, `j + 2`); returns their energy.
    fn in_row(&self, xr: &[T], i: usize, in_row: &mut [T], en: &mut [T]) -> T {
        let (n1, l) = (self.n1, self.stride);
        let mut out = in_row.chunks_exact_mut(l);
        let mut next3 = || {
            let (x, y, z) = (
                out.next().unwrap(),
                out.next().unwrap(),
                out.next().unwrap(),
            );
            RowMut { x, y, z }
        };
        let (mut g1, mut k1) = (next3(), next3());
        let mut energy = T::ZERO;
        let m = n1 - 1;
        g1.zero_at(0);
        g1.zero_at(n1);
        let rest = &self.rest_len1[i * m..(i + 1) * m];
        let (s, w, c) = (self.inv_h[1], self.g_stretch[1], self.e_stretch[1]);
        let (a, b) = (self.row(xr, i, 0).take(m), self.row(xr, i, 1));
        edges(&a, &b, rest, s, w, c, &mut g1.shift(1, m), &mut en[..m]);
        energy += sum(&en[..m]);
        let m = n1 - 2;
        for k in [0, 1, n1, n1 + 1] {
            k1.zero_at(k);
        }
        let rest = &self.rest_curv1[i * m..(i + 1) * m];
        let rows = [
            self.row(xr, i, 0).take(m),
            self.row(xr, i, 1).take(m),
            self.row(xr, i, 2),
        ];
        let (s, w, c) = (self.inv_h2[1], self.g_bend[1], self.e_bend[1]);
        bends(&rows, rest, s, w, c, &mut k1.shift(2, m), &mut en[..m]);
        energy += sum(&en[..m]);
        energy
    }

    /// Node row `i`'s force from the ring rows `i − 1 ..= i + 1` and the in-row buffers, one
    /// coordinate at a time so that every input is a contiguous row.
    #[allow(clippy::needless_range_loop)]
    fn gather<'a>(&self, i: usize, ring: &'a [T], in_row: &[T], force: &mut [V3<T>]) {
        let (n1, l) = (self.n1, self.stride);
        let ring_row = |r: usize| &ring[(r % 3) * RING_ROW * l..][..RING_ROW * l];
        let (prev, here, next) = (ring_row(i + 2), ring_row(i), ring_row(i + 1));
        // Part `p` (0 e0, 1 fa, 2 fb, 3 b0), coordinate `d`, from column `k`.
        let part = |r: &'a [T], p: usize, d: usize, k: usize| -> &'a [T] {
            &r[(3 * p + d) * l + k..][..n1]
        };
        let inr = |p: usize, d: usize, k: usize| &in_row[(3 * p + d) * l + k..][..n1];
        for d in 0..3 {
            let (e0p, e0h) = (part(prev, 0, d, 0), part(here, 0, d, 0));
            // As r10 of face (i − 1, j), r11 of (i − 1, j − 1), r00 of (i, j), r01 of (i, j − 1).
            let (fbp, fap) = (part(prev, 2, d, 1), part(prev, 1, d, 0));
            let (fah, fbh) = (part(here, 1, d, 1), part(here, 2, d, 0));
            let (b0p, b0h, b0n) = (
                part(prev, 3, d, 0),
                part(here, 3, d, 0),
                part(next, 3, d, 0),
            );
            let (g1l, g1r) = (inr(0, d, 0), inr(0, d, 1));
            let (k1l, k1c, k1r) = (inr(1, d, 0), inr(1, d, 1), inr(1, d, 2));
            for j in 0..n1 {
                let g = (e0p[j] - e0h[j]) + (fbp[j] + fap[j]) - (fah[j] + fbh[j])
                    + (b0p[j] + b0n[j])
                    - (b0h[j] + b0h[j])
                    + (g1l[j] - g1r[j])
                    + (k1l[j] + k1r[j])
                    - (k1c[j] + k1c[j]);
                force[j][d] = -g;
            }
        }
    }
}

/// Arrays of the scratch, in coordinate rows: the ring of four transposed position rows
/// (3 coordinates each), three ring rows of `[e0 | fa | fb | b0]` (3 each), the in-row
/// `[g1 | k1]`; then one row of site energies.
const XR: usize = 4 * 3;
const RING_ROW: usize = 4 * 3;
const RING: usize = 3 * RING_ROW;
const IN_ROW: usize = 2 * 3;

/// One row of positions (or of a stencil's shifted view of it), by coordinate.
#[derive(Clone, Copy)]
struct Row<'a, T> {
    x: &'a [T],
    y: &'a [T],
    z: &'a [T],
}

impl<'a, T> Row<'a, T> {
    fn take(self, n: usize) -> Self {
        Self {
            x: &self.x[..n],
            y: &self.y[..n],
            z: &self.z[..n],
        }
    }
}

struct RowMut<'a, T> {
    x: &'a mut [T],
    y: &'a mut [T],
    z: &'a mut [T],
}

impl<T: Real> RowMut<'_, T> {
    fn fill_zero(&mut self) {
        self.x.fill(T::ZERO);
        self.y.fill(T::ZERO);
        self.z.fill(T::ZERO);
    }

    fn zero_at(&mut self, k: usize) {
        self.x[k] = T::ZERO;
        self.y[k] = T::ZERO;
        self.z[k] = T::ZERO;
    }

    fn shift(&mut self, k: usize, n: usize) -> RowMut<'_, T> {
        RowMut {
            x: &mut self.x[k..k + n],
            y: &mut self.y[k..k + n],
            z: &mut self.z[k..k + n],
        }
    }
}

/// `n` independent partial sums, so that the reduction vectorises.
fn sum<T: Real>(v: &[T]) -> T {
    const LANES: usize = 8;
    let mut acc = [T::ZERO; LANES];
    let mut chunks = v.chunks_exact(LANES);
    for c in &mut chunks {
        for k in 0..LANES {
            acc[k] += c[k];
        }
    }
    let tail = chunks.remainder().iter().fold(T::ZERO, |s, &e| s + e);
    acc.iter().fold(tail, |s, &e| s + e)
}

/// Edges from `a[j]` to `b[j]`: `d = s (b − a)`, energy `c e²` with `e = |d| − rest`, and
/// `G = w e / |d| · d`, the gradient at `b` (minus it at `a`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn edges<T: Real>(
    a: &Row<T>,
    b: &Row<T>,
    rest: &[T],
    s: T,
    w: T,
    c: T,
    g: &mut RowMut<T>,
    en: &mut [T],
) {
    let n = en.len();
    let (ax, ay, az) = (&a.x[..n], &a.y[..n], &a.z[..n]);
    let (bx, by, bz) = (&b.x[..n], &b.y[..n], &b.z[..n]);
    let (gx, gy, gz, rest) = (&mut g.x[..n], &mut g.y[..n], &mut g.z[..n], &rest[..n]);
    for j in 0..n {
        let (dx, dy, dz) = (
            s * (bx[j] - ax[j]),
            s * (by[j] - ay[j]),
            s * (bz[j] - az[j]),
        );
        let len = (dx * dx + dy * dy + dz * dz).sqrt();
        let e = len - rest[j];
        let f = if len > T::ZERO { w * e / len } else { T::ZERO };
        en[j] = c * e * e;
        gx[j] = f * dx;
        gy[j] = f * dy;
        gz[j] = f * dz;
    }
}

/// Bending at the middle of `[a, b, c]`: `k = s (a − 2 b + c)`, energy `coef e²` with
/// `e = |k| − rest`, and `g = w e / |k| · k`, the gradient at `a` and `c` (`−2 g` at `b`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn bends<T: Real>(
    rows: &[Row<T>; 3],
    rest: &[T],
    s: T,
    w: T,
    coef: T,
    g: &mut RowMut<T>,
    en: &mut [T],
) {
    let n = en.len();
    let [a, b, c] = rows.map(|r| r.take(n));
    let (gx, gy, gz, rest) = (&mut g.x[..n], &mut g.y[..n], &mut g.z[..n], &rest[..n]);
    for j in 0..n {
        let kx = s * ((a.x[j] - (b.x[j] + b.x[j])) + c.x[j]);
        let ky = s * ((a.y[j] - (b.y[j] + b.y[j])) + c.y[j]);
        let kz = s * ((a.z[j] - (b.z[j] + b.z[j])) + c.z[j]);
        let len = (kx * kx + ky * ky + kz * kz).sqrt();
        let e = len - rest[j];
        let f = if len > T::ZERO { w * e / len } else { T::ZERO };
        en[j] = coef * e * e;
        gx[j] = f * kx;
        gy[j] = f * ky;
        gz[j] = f * kz;
    }
}

/// Faces with corners `[r00, r10, r01, r11]` (`r10` one step along axis 0): `a = ∂_0 r`,
/// `b = ∂_1 r`, each the average of two parallel edge differences; energy `c e²` with
/// `e = <a, b> − rest`. With `u = ∂E/∂a / (2 h_0)` and `v = ∂E/∂b / (2 h_1)` the corners get
/// r00: −u − v, r10: u − v, r01: −u + v, r11: u + v; this stores `A = u + v`, `B = u − v`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn faces<T: Real>(
    corners: &[Row<T>; 4],
    rest: &[T],
    half_inv_h: [T; 2],
    g: [T; 2],
    c: T,
    big_a: &mut RowMut<T>,
    big_b: &mut RowMut<T>,
    en: &mut [T],
) {
    let n = en.len();
    let [r00, r10, r01, r11] = corners.map(|r| r.take(n));
    let (ax_, ay_, az_) = (&mut big_a.x[..n], &mut big_a.y[..n], &mut big_a.z[..n]);
    let (bx_, by_, bz_) = (&mut big_b.x[..n], &mut big_b.y[..n], &mut big_b.z[..n]);
    let rest = &rest[..n];
    let (s0, s1) = (half_inv_h[0], half_inv_h[1]);
    for j in 0..n {
        let ax = s0 * ((r10.x[j] - r00.x[j]) + (r11.x[j] - r01.x[j]));
        let ay = s0 * ((r10.y[j] - r00.y[j]) + (r11.y[j] - r01.y[j]));
        let az = s0 * ((r10.z[j] - r00.z[j]) + (r11.z[j] - r01.z[j]));
        let bx = s1 * ((r01.x[j] - r00.x[j]) + (r11.x[j] - r10.x[j]));
        let by = s1 * ((r01.y[j] - r00.y[j]) + (r11.y[j] - r10.y[j]));
        let bz = s1 * ((r01.z[j] - r00.z[j]) + (r11.z[j] - r10.z[j]));
        let e = (ax * bx + ay * by + az * bz) - rest[j];
        en[j] = c * e * e;
        let (u, v) = (g[0] * e, g[1] * e);
        ax_[j] = u * bx + v * ax;
        ay_[j] = u * by + v * ay;
        az_[j] = u * bz + v * az;
        bx_[j] = u * bx - v * ax;
        by_[j] = u * by - v * ay;
        bz_[j] = u * bz - v * az;
    }
}

/// `∂_0 r` and `∂_1 r` at the centre of the face with corners `[r00, r10, r01, r11]`
/// (`r10` one step along axis 0): each the average of the two parallel edge differences.
#[inline(always)]
fn face_derivatives<T: Real>(c: [V3<T>; 4], half_inv_h: [T; 2]) -> (V3<T>, V3<T>) {
    let [r00, r10, r01, r11] = c;
    let a = scale(half_inv_h[0], add(sub(r10, r00), sub(r11, r01)));
    let b = scale(half_inv_h[1], add(sub(r01, r00), sub(r11, r10)));
    (a, b)
}

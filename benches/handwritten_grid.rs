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

/// `(|v| − rest)` and the factor `(|v| − rest) / |v|` (zero where `|v| = 0`).
#[inline(always)]
fn excess<T: Real>(v: V3<T>, rest: T) -> (T, T) {
    let len = dot(v, v).sqrt();
    let e = len - rest;
    let f = if len > T::ZERO { e / len } else { T::ZERO };
    (e, f)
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
    scratch: Vec<Mutex<Vec<V3<T>>>>,
}

/// Offsets into a chunk's scratch: three ring rows of `[e0 | a | b | b0]`, then the in-row
/// buffers. Each ring row is padded by one entry in front of the face parts so that "the
/// face to the left" of column 0 reads a zero.
struct Offsets {
    ring_row: usize,
    e0: usize,
    fa: usize,
    fb: usize,
    b0: usize,
    g1: usize,
    k1: usize,
    total: usize,
}

impl Offsets {
    fn new(n1: usize) -> Self {
        let e0 = 0;
        let fa = e0 + n1;
        let fb = fa + n1 + 1;
        let b0 = fb + n1 + 1;
        let ring_row = b0 + n1;
        let g1 = 3 * ring_row;
        let k1 = g1 + n1 + 1;
        let total = k1 + n1 + 2;
        Self {
            ring_row,
            e0,
            fa,
            fb,
            b0,
            g1,
            k1,
            total,
        }
    }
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
        let n1 = self.n1;
        let last = first + force.len() / n1;
        let off = Offsets::new(n1);
        let slot = rayon::current_thread_index().unwrap_or(0) % self.scratch.len();
        let mut guard = self.scratch[slot].lock().unwrap_or_else(|e| e.into_inner());
        if guard.len() != off.total {
            guard.clear();
            guard.resize(off.total, [T::ZERO; 3]);
        }
        let scratch = &mut guard[..];
        let mut energy = T::ZERO;
        self.coupling_row(x, first as isize - 1, scratch, &off);
        energy += self.coupling_row(x, first as isize, scratch, &off);
        for i in first..last {
            if i + 1 < last {
                energy += self.coupling_row(x, i as isize + 1, scratch, &off);
            } else {
                // The next chunk's first row: needed here, counted there.
                self.coupling_row(x, i as isize + 1, scratch, &off);
            }
            energy += self.in_row(x, i, scratch, &off);
            self.gather(
                i,
                scratch,
                &off,
                &mut force[(i - first) * n1..(i - first + 1) * n1],
            );
        }
        energy
    }

    /// The gradient contributions of the sites based in row `i` that couple it to other rows
    /// (axis-0 edges and faces to row `i + 1`, axis-0 bending at row `i`) into ring row
    /// `i mod 3`; returns their energy.
    fn coupling_row(&self, x: &[V3<T>], i: isize, scratch: &mut [V3<T>], off: &Offsets) -> T {
        let (n0, n1) = (self.n0 as isize, self.n1);
        let base = (i + 3) as usize % 3 * off.ring_row;
        let ring = &mut scratch[base..base + off.ring_row];
        let (e0, rest) = ring.split_at_mut(off.fa);
        let (fa, rest) = rest.split_at_mut(off.fb - off.fa);
        let (fb, b0) = rest.split_at_mut(off.b0 - off.fb);
        let zero = [T::ZERO; 3];
        fa[0] = zero;
        fb[0] = zero;
        fa[n1] = zero;
        fb[n1] = zero;
        let mut energy = T::ZERO;
        if i < 0 || i >= n0 - 1 {
            e0.fill(zero);
            fa.fill(zero);
            fb.fill(zero);
        } else {
            let i = i as usize;
            let here = &x[i * n1..(i + 1) * n1];
            let next = &x[(i + 1) * n1..(i + 2) * n1];
            // Axis-0 edges: G = 2 V c e/|d| · d / h_0, added at (i + 1, j), taken at (i, j).
            let (w, s) = (self.g_stretch[0], self.inv_h[0]);
            let rest_len = &self.rest_len0[i * n1..(i + 1) * n1];
            for (((g, &a), &b), &l) in e0.iter_mut().zip(here).zip(next).zip(rest_len) {
                let d = scale(s, sub(b, a));
                let (e, f) = excess(d, l);
                energy += self.e_stretch[0] * e * e;
                *g = scale(w * f, d);
            }
            // Faces: with u = ∂E/∂a / (2 h_0) and v = ∂E/∂b / (2 h_1), the corners get
            // r00: −u − v, r10: u − v, r01: −u + v, r11: u + v; store A = u + v, B = u − v.
            let rest_pro = &self.rest_pro[i * (n1 - 1)..(i + 1) * (n1 - 1)];
            let faces = fa[1..n1].iter_mut().zip(&mut fb[1..n1]);
            for (j, ((pa, pb), &p)) in faces.zip(rest_pro).enumerate() {
                let (a, b) = face_derivatives(
                    [here[j], next[j], here[j + 1], next[j + 1]],
                    self.half_inv_h,
                );
                let e = dot(a, b) - p;
                energy += self.e_shear * e * e;
                let u = scale(self.g_shear[0] * e, b);
                let v = scale(self.g_shear[1] * e, a);
                *pa = add(u, v);
                *pb = sub(u, v);
            }
        }
        if i <= 0 || i >= n0 - 1 {
            b0.fill(zero);
        } else {
            let i = i as usize;
            let prev = &x[(i - 1) * n1..i * n1];
            let here = &x[i * n1..(i + 1) * n1];
            let next = &x[(i + 1) * n1..(i + 2) * n1];
            let rest_curv = &self.rest_curv0[(i - 1) * n1..i * n1];
            let (w, s) = (self.g_bend[0], self.inv_h2[0]);
            let sites = b0.iter_mut().zip(prev).zip(here).zip(next).zip(rest_curv);
            for ((((g, &a), &b), &c), &l) in sites {
                let k = scale(s, add(sub(a, add(b, b)), c));
                let (e, f) = excess(k, l);
                energy += self.e_bend[0] * e * e;
                *g = scale(w * f, k);
            }
        }
        energy
    }

    /// The gradient contributions of the sites inside row `i` (axis-1 edges and bending),
    /// padded so that column `j` reads its left site at `j` and its right one at `j + 1`
    /// (bending: `j`, `j + 1`, `j + 2`); returns their energy.
    fn in_row(&self, x: &[V3<T>], i: usize, scratch: &mut [V3<T>], off: &Offsets) -> T {
        let n1 = self.n1;
        let row = &x[i * n1..(i + 1) * n1];
        let (g1, k1) = scratch[off.g1..off.total].split_at_mut(off.k1 - off.g1);
        let zero = [T::ZERO; 3];
        let mut energy = T::ZERO;
        g1[0] = zero;
        g1[n1] = zero;
        let (w, s) = (self.g_stretch[1], self.inv_h[1]);
        let rest_len = &self.rest_len1[i * (n1 - 1)..(i + 1) * (n1 - 1)];
        for ((g, pair), &l) in g1[1..n1].iter_mut().zip(row.windows(2)).zip(rest_len) {
            let d = scale(s, sub(pair[1], pair[0]));
            let (e, f) = excess(d, l);
            energy += self.e_stretch[1] * e * e;
            *g = scale(w * f, d);
        }
        k1[0] = zero;
        k1[1] = zero;
        k1[n1] = zero;
        k1[n1 + 1] = zero;
        let (w, s) = (self.g_bend[1], self.inv_h2[1]);
        let rest_curv = &self.rest_curv1[i * (n1 - 2)..(i + 1) * (n1 - 2)];
        for ((g, t), &l) in k1[2..n1].iter_mut().zip(row.windows(3)).zip(rest_curv) {
            let k = scale(s, add(sub(t[0], add(t[1], t[1])), t[2]));
            let (e, f) = excess(k, l);
            energy += self.e_bend[1] * e * e;
            *g = scale(w * f, k);
        }
        energy
    }

    /// Node row `i`'s force from the ring rows `i − 1 ..= i + 1` and the in-row buffers.
    fn gather(&self, i: usize, scratch: &[V3<T>], off: &Offsets, force: &mut [V3<T>]) {
        let n1 = self.n1;
        let ring = |r: usize| &scratch[(r % 3) * off.ring_row..][..off.ring_row];
        let (prev, here, next) = (ring(i + 2), ring(i), ring(i + 1));
        let e0_prev = &prev[off.e0..off.e0 + n1];
        let e0_here = &here[off.e0..off.e0 + n1];
        let b0_prev = &prev[off.b0..off.b0 + n1];
        let b0_here = &here[off.b0..off.b0 + n1];
        let b0_next = &next[off.b0..off.b0 + n1];
        // Column j reads the face to its left at padded index j, to its right at j + 1.
        let fa_prev = &prev[off.fa..off.fa + n1 + 1];
        let fb_prev = &prev[off.fb..off.fb + n1 + 1];
        let fa_here = &here[off.fa..off.fa + n1 + 1];
        let fb_here = &here[off.fb..off.fb + n1 + 1];
        let g1 = &scratch[off.g1..off.g1 + n1 + 1];
        let k1 = &scratch[off.k1..off.k1 + n1 + 2];
        for j in 0..n1 {
            let mut g = sub(e0_prev[j], e0_here[j]);
            // As r10 of face (i − 1, j), r11 of (i − 1, j − 1), r00 of (i, j), r01 of (i, j − 1).
            g = add(g, add(fb_prev[j + 1], fa_prev[j]));
            g = sub(g, add(fa_here[j + 1], fb_here[j]));
            g = add(g, add(b0_prev[j], b0_next[j]));
            g = sub(g, add(b0_here[j], b0_here[j]));
            g = add(g, sub(g1[j], g1[j + 1]));
            g = add(g, add(k1[j], k1[j + 2]));
            g = sub(g, add(k1[j + 1], k1[j + 1]));
            force[j] = [-g[0], -g[1], -g[2]];
        }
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

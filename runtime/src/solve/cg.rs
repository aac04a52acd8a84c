//! Preconditioned conjugate gradients on a [`FreeSystem`], preconditioned by the inverses of
//! its `N × N` diagonal blocks (block Jacobi), which carry each node's stiffness across its
//! components, as cloth's stretch does.

use super::{norm, FreeSystem, LinearError, LinearReport};

/// Reusable buffers of a conjugate-gradient solve.
#[derive(Clone, Debug, Default)]
pub struct ConjugateGradient {
    inverse_blocks: Vec<f64>,
    /// The identity each block's inversion turns into its inverse.
    block_scratch: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
}

/// Inverts a small symmetric positive definite matrix in place by Gauss–Jordan elimination
/// with diagonal pivots; `false` where a pivot is not positive.
fn invert_spd(a: &mut [f64], n: usize, scratch: &mut [f64]) -> bool {
    // scratch: n × n identity, transformed alongside.
    scratch.iter_mut().for_each(|x| *x = 0.0);
    for i in 0..n {
        scratch[i * n + i] = 1.0;
    }
    for k in 0..n {
        let pivot = a[k * n + k];
        if !pivot.is_finite() || pivot <= 0.0 {
            return false;
        }
        let inv = 1.0 / pivot;
        for c in 0..n {
            a[k * n + c] *= inv;
            scratch[k * n + c] *= inv;
        }
        for r in 0..n {
            if r != k {
                let f = a[r * n + k];
                if f != 0.0 {
                    for c in 0..n {
                        a[r * n + c] -= f * a[k * n + c];
                        scratch[r * n + c] -= f * scratch[k * n + c];
                    }
                }
            }
        }
    }
    a.copy_from_slice(scratch);
    true
}

impl ConjugateGradient {
    /// Solves `A x = b` from `x = 0` to `|b − A x| ≤ tol |b|`, at most `max_iterations`.
    pub fn solve(
        &mut self,
        a: &FreeSystem,
        b: &[f64],
        x: &mut [f64],
        n: usize,
        tol: f64,
        max_iterations: usize,
    ) -> Result<LinearReport, LinearError> {
        let len = a.unknowns();
        let nodes = len / n.max(1);
        self.inverse_blocks.resize(nodes * n * n, 0.0);
        self.block_scratch.resize(n * n, 0.0);
        for k in 0..nodes {
            let block = &mut self.inverse_blocks[k * n * n..(k + 1) * n * n];
            a.diagonal_block(k, block);
            if !invert_spd(block, n, &mut self.block_scratch) {
                return Err(LinearError::NotPositiveDefinite);
            }
        }
        for v in [&mut self.r, &mut self.z, &mut self.p, &mut self.ap] {
            v.clear();
            v.resize(len, 0.0);
        }
        x.iter_mut().for_each(|v| *v = 0.0);
        self.r.copy_from_slice(b);
        let norm_b = norm(b);
        if norm_b == 0.0 {
            return Ok(LinearReport {
                iterations: 0,
                relative_residual: 0.0,
            });
        }
        let precondition = |inv: &[f64], r: &[f64], z: &mut [f64]| {
            for k in 0..nodes {
                for i in 0..n {
                    let mut s = 0.0;
                    for j in 0..n {
                        s += inv[k * n * n + i * n + j] * r[k * n + j];
                    }
                    z[k * n + i] = s;
                }
            }
        };
        precondition(&self.inverse_blocks, &self.r, &mut self.z);
        self.p.copy_from_slice(&self.z);
        let mut rz: f64 = self.r.iter().zip(&self.z).map(|(r, z)| r * z).sum();
        let mut residual = 1.0;
        for it in 0..max_iterations {
            a.mul(&self.p, &mut self.ap);
            let pap: f64 = self.p.iter().zip(&self.ap).map(|(p, q)| p * q).sum();
            // NaN counts as not positive.
            if pap.is_nan() || pap <= 0.0 {
                return Err(LinearError::NotPositiveDefinite);
            }
            let alpha = rz / pap;
            for i in 0..len {
                x[i] += alpha * self.p[i];
                self.r[i] -= alpha * self.ap[i];
            }
            residual = norm(&self.r) / norm_b;
            if residual <= tol {
                return Ok(LinearReport {
                    iterations: it + 1,
                    relative_residual: residual,
                });
            }
            precondition(&self.inverse_blocks, &self.r, &mut self.z);
            let rz_next: f64 = self.r.iter().zip(&self.z).map(|(r, z)| r * z).sum();
            let beta = rz_next / rz;
            rz = rz_next;
            for i in 0..len {
                self.p[i] = self.z[i] + beta * self.p[i];
            }
        }
        Err(LinearError::NotConverged {
            iterations: max_iterations,
            relative_residual: residual,
        })
    }
}

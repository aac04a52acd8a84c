//! The Jacobi eigensolver against nalgebra's: eigenvalues, residuals and orthonormal
//! eigenvectors of random symmetric matrices, large ones and ones with repeated eigenvalues.

use crate::common::Rng;
use frechet_runtime::SymmetricEigen;
use nalgebra::{DMatrix, SymmetricEigen as NaEigen};
use proptest::prelude::{proptest, ProptestConfig};

fn check_eigen(a: &[f64], n: usize) {
    let ours = SymmetricEigen::new(a, n);
    let theirs = NaEigen::new(DMatrix::from_row_slice(n, n, a));
    let mut values: Vec<f64> = theirs.eigenvalues.iter().cloned().collect();
    values.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
    for (x, y) in ours.values.iter().zip(&values) {
        assert!(
            (x - y).abs() <= 1e-12 * norm,
            "eigenvalue {x} vs nalgebra's {y}"
        );
    }
    // A V = V Λ and Vᵀ V = I.
    let v = &ours.vectors;
    for i in 0..n {
        for k in 0..n {
            let av: f64 = (0..n).map(|j| a[i * n + j] * v[j * n + k]).sum();
            let r = av - v[i * n + k] * ours.values[k];
            assert!(r.abs() <= 1e-12 * norm, "residual {r} at ({i}, {k})");
            let g: f64 = (0..n).map(|j| v[j * n + i] * v[j * n + k]).sum();
            let want = if i == k { 1.0 } else { 0.0 };
            assert!((g - want).abs() <= 1e-12, "VᵀV at ({i}, {k}) is {g}");
        }
    }
}

fn symmetric(n: usize, seed: u64, rank_one: bool) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    let mut a = vec![0.0; n * n];
    let u: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    for i in 0..n {
        for j in i..n {
            let x = if rank_one {
                u[i] * u[j]
            } else {
                rng.range(-10.0, 10.0)
            };
            a[i * n + j] = x;
            a[j * n + i] = x;
        }
    }
    a
}

#[test]
fn jacobi_on_large_and_degenerate_matrices() {
    check_eigen(&symmetric(64, 5, false), 64);
    // Repeated eigenvalues (zero, n - 1 times).
    check_eigen(&symmetric(12, 6, true), 12);
    check_eigen(&[0.0; 9], 3);
    assert!(SymmetricEigen::<f64>::new(&[], 0).values.is_empty());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn jacobi_agrees_with_nalgebra(n in 1usize..=16, seed in 0u64..1_000_000) {
        check_eigen(&symmetric(n, seed, false), n);
    }
}

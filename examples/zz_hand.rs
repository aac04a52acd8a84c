#[path = "../benches/handwritten_grid.rs"]
#[allow(dead_code)]
mod handwritten_grid;
use handwritten_grid::{Coefficients, HandGrid};
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(256);
    let reps: usize = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(10);
    let h = 1.0 / (n - 1) as f64;
    let rest: Vec<[f64; 3]> = (0..n * n)
        .map(|i| {
            let q = [(i / n) as f64 * h, (i % n) as f64 * h];
            [q[0], q[1], 0.05 * (6.0 * q[0]).sin() * (4.0 * q[1]).cos()]
        })
        .collect();
    let c = Coefficients { stretch: [1.0, 2.0], shear: [0.5, 0.5], bending: [0.01, 0.02] };
    let hand = HandGrid::new([n, n], [h, h], c, &rest);
    let x: Vec<[f64; 3]> = rest.iter().enumerate()
        .map(|(i, p)| [p[0] + 1e-4 * ((i * 7 % 13) as f64), p[1], p[2] + 1e-4 * ((i * 5 % 11) as f64)])
        .collect();
    let mut f = vec![[0.0; 3]; x.len()];
    let mut e = 0.0;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| { for _ in 0..reps { e += hand.force(&x, &mut f); } });
    println!("{e}");
}

use frechet::potentials::{Bending, Shear, Stretch};
use frechet::{Grid, Model};
fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(256);
    let reps: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(10);
    let grid = Grid::<f64, 2>::from_box([0.0; 2], [1.0, 1.0], [n - 1, n - 1]).unwrap();
    let rest: Vec<[f64; 3]> = (0..grid.len())
        .map(|i| {
            let q = grid.q(i);
            [q[0], q[1], 0.05 * (6.0 * q[0]).sin() * (4.0 * q[1]).cos()]
        })
        .collect();
    let model = Model::builder(grid)
        .rest_positions(rest.clone())
        .potential(Stretch::new([1.0, 2.0]))
        .potential(Shear::new([[0.0, 0.5], [0.5, 0.0]]))
        .potential(Bending::new([0.01, 0.02]))
        .build()
        .unwrap();
    let x: Vec<[f64; 3]> = rest
        .iter()
        .enumerate()
        .map(|(i, p)| {
            [
                p[0] + 1e-4 * ((i * 7 % 13) as f64),
                p[1],
                p[2] + 1e-4 * ((i * 5 % 11) as f64),
            ]
        })
        .collect();
    let mut f = vec![[0.0; 3]; x.len()];
    let mut e = 0.0;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let t0 = std::time::Instant::now();
    let mut best = f64::MAX;
    pool.install(|| {
        for _ in 0..reps {
            let t = std::time::Instant::now();
            e += model.internal_force(&x, 0.0, &mut f).unwrap();
            best = best.min(t.elapsed().as_secs_f64());
        }
    });
    eprintln!("best {:.1} ns/node, total {:.3}s", best * 1e9 / x.len() as f64, t0.elapsed().as_secs_f64());
    println!("{e}");
}

use frechet::potentials::Stretch;
use frechet::{Grid, LinearSolver, Model, NewtonOptions};
fn main() {
    for k in [1e2, 1e4, 1e6] {
        let nodes = 65;
        let grid = Grid::<f64, 1>::from_box_nodes([0.0], [1.0], [nodes]).unwrap();
        let model = Model::builder(grid)
            .rest_shape(|q: &[f64; 1]| [q[0], 0.0])
            .potential(Stretch::new([k]))
            .gravity([0.0, -9.81])
            .pin_nodes([0, nodes - 1])
            .build()
            .unwrap();
        let mut x: Vec<[f64; 2]> = (0..nodes).map(|i| [0.8 * i as f64 / (nodes - 1) as f64, 0.0]).collect();
        let options = NewtonOptions { relative: 1e-10, max_iterations: 200, solver: LinearSolver::Cholesky, ..NewtonOptions::default() };
        let t = std::time::Instant::now();
        let r = model.equilibrium(&mut x, 0.0, &options);
        let sag = -x.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        println!("k {k:e}: {r:?} sag {sag} in {:?}", t.elapsed());
    }
}

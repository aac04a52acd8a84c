//! Time integration: bounded energy error for the symplectic integrators, fourth order for
//! RK4, and the model's masses, gravity and pins.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::*;
use frechet_runtime::{
    Field, Grid, Integrator, Model, Rk4, Scene, State, SymplecticEuler, VelocityVerlet,
};

/// A small free sheet in R^3 with every internal potential, started from a deformed,
/// moving state.
fn sheet() -> (Model<f64, 2, 3>, State<f64, 3>) {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [5, 5]).unwrap();
    let model = Model::builder(grid)
        .potential(Stretch { c: [1.0, 1.2] })
        .potential(Shear {
            c: [[0.0, 0.5], [0.5, 0.0]],
        })
        .potential(Bending { c: [0.01, 0.02] })
        .rest_shape(|q| [q[0], q[1], 0.1 * q[0] * q[1]])
        .mass_density(1.0)
        .build()
        .unwrap();
    let mut state = model.rest_state();
    let grid = model.grid().clone();
    for i in grid.nodes() {
        let q = grid.q(i);
        state.x[i][2] += 0.05 * (3.0 * q[0]).sin() * (2.0 * q[1]).cos();
        state.x[i][0] *= 1.05;
        state.v[i] = [0.1 * q[1], -0.05, 0.2 * q[0] - 0.1];
    }
    (model, state)
}

fn energy_history(integrator: &mut dyn Integrator<f64, 2, 3>, dt: f64, steps: usize) -> Vec<f64> {
    let (model, mut state) = sheet();
    let mut out = Vec::with_capacity(steps / 100 + 1);
    for k in 0..steps {
        if k % 100 == 0 {
            out.push(model.total_energy(&state).unwrap());
        }
        integrator.step(&model, &mut state, dt).unwrap();
    }
    out.push(model.total_energy(&state).unwrap());
    out
}

fn no_drift(name: &str, history: &[f64]) {
    let e0 = history[0];
    let err: Vec<f64> = history.iter().map(|e| ((e - e0) / e0).abs()).collect();
    let q = err.len() / 4;
    let early = err[..q].iter().cloned().fold(0.0, f64::max);
    let late = err[3 * q..].iter().cloned().fold(0.0, f64::max);
    let worst = err.iter().cloned().fold(0.0, f64::max);
    println!(
        "{name}: E0 = {e0:.6}, max rel. error {worst:.3e}, first quarter {early:.3e}, last quarter {late:.3e}"
    );
    assert!(worst < 2e-2, "{name}: energy error {worst}");
    assert!(
        late <= 2.0 * early + 1e-12,
        "{name}: energy drifts ({early:.3e} -> {late:.3e})"
    );
}

#[test]
fn symplectic_euler_energy_is_bounded() {
    let (model, _) = sheet();
    let mut integrator = SymplecticEuler::new(&model);
    no_drift(
        "symplectic Euler",
        &energy_history(&mut integrator, 2e-3, 100_000),
    );
}

#[test]
fn verlet_energy_is_bounded() {
    let (model, _) = sheet();
    let mut integrator = VelocityVerlet::new(&model);
    no_drift(
        "velocity Verlet",
        &energy_history(&mut integrator, 2e-3, 100_000),
    );
}

#[test]
fn rk4_converges_at_fourth_order() {
    let (model, start) = sheet();
    let t_end = 0.4;
    let run = |steps: usize| -> State<f64, 3> {
        let mut state = start.clone();
        let mut rk = Rk4::new(&model);
        for _ in 0..steps {
            rk.step(&model, &mut state, t_end / steps as f64).unwrap();
        }
        state
    };
    let reference = run(640);
    let mut table = String::from("RK4:\n        dt    max |x - x_ref|   order\n");
    let mut last: Option<(f64, f64)> = None;
    let mut orders = Vec::new();
    for steps in [10, 20, 40] {
        let s = run(steps);
        let err =
            s.x.iter()
                .zip(&reference.x)
                .flat_map(|(a, b)| a.iter().zip(b).map(|(a, b)| (a - b).abs()))
                .fold(0.0, f64::max);
        let dt = t_end / steps as f64;
        let order = last.map(|(dt0, e0)| (e0 / err).ln() / (dt0 / dt).ln());
        table += &format!(
            "  {dt:>8.4}  {err:>16.4e}   {}\n",
            order.map_or("-".to_string(), |o| format!("{o:.3}"))
        );
        orders.extend(order);
        last = Some((dt, err));
    }
    print!("{table}");
    for o in orders {
        assert!(o > 3.8, "RK4 order {o}");
    }
}

#[test]
fn masses_are_cell_shares() {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [2.0, 1.0], [8, 4]).unwrap();
    let disc = grid
        .with_mask(|q| (q[0] - 1.0).hypot(q[1] - 0.5) < 0.6)
        .unwrap();
    let model = Model::builder(disc.clone())
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(|q| [q[0], q[1], 0.0])
        .mass_density_field(Field::new(|q: &[f64; 2]| 1.0 + q[0]))
        .build()
        .unwrap();
    // Each cell in Q carries ∫ c_mass over it, up to the midpoint rule: exact for linear c.
    let mut expected = 0.0;
    for i in 0..disc.len() {
        if disc.cell_inside(i) {
            let q = disc.q(i);
            expected += (1.0 + q[0] + 0.5 * disc.spacing()[0]) * disc.cell_volume();
        }
    }
    let total: f64 = model.masses().iter().sum();
    assert!((total - expected).abs() < 1e-12, "{total} vs {expected}");
    for i in 0..disc.len() {
        assert_eq!(model.masses()[i] > 0.0, disc.is_inside(i), "node {i}");
    }
}

#[test]
fn gravity_accelerates_free_nodes_and_pins_hold() {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [4, 4]).unwrap();
    let g = [0.0, 0.0, -9.81];
    let model = Model::builder(grid.clone())
        .potential(Stretch { c: [1.0; 2] })
        .rest_shape(|q| [q[0], q[1], 0.0])
        .gravity(g)
        .pin_where(|q| q[1] == 0.0)
        .pin_path(
            |q| q[1] == 1.0 && q[0] == 1.0,
            |q, t| [q[0] + 0.1 * t, q[1], 0.0],
        )
        .build()
        .unwrap();
    assert_eq!(model.pinned().len(), 6);
    let state = model.rest_state();
    let mut acc = vec![[0.0; 3]; grid.len()];
    model
        .accelerations(&state.x, &state.v, 0.0, &mut acc)
        .unwrap();
    for i in grid.nodes() {
        if model.pinned().contains(&i) {
            assert_eq!(acc[i], [0.0; 3]);
        } else {
            // At the rest shape the internal force vanishes: only gravity is left.
            for d in 0..3 {
                assert!((acc[i][d] - g[d]).abs() < 1e-12, "node {i}: {:?}", acc[i]);
            }
        }
    }
    let verlet = VelocityVerlet::new(&model);
    let mut scene = Scene::new(model, state, verlet, 1e-3);
    let summary = scene.run(200).unwrap();
    println!("{summary}");
    let s = scene.state();
    let m = scene.model();
    for i in m.grid().nodes() {
        let q = m.grid().q(i);
        if q[1] == 0.0 {
            assert_eq!(s.x[i], [q[0], q[1], 0.0], "pinned node {i} moved");
        } else if q[1] == 1.0 && q[0] == 1.0 {
            assert!(
                (s.x[i][0] - (1.0 + 0.1 * s.t)).abs() < 1e-12,
                "path pin {i}"
            );
            assert!((s.v[i][0] - 0.1).abs() < 1e-9);
        } else {
            assert!(s.x[i][2] < 0.0, "free node {i} did not fall");
        }
    }
    assert!((s.t - 0.2).abs() < 1e-12);
}

#[test]
fn damping_removes_energy() {
    let (model, state) = sheet();
    let grid = model.grid().clone();
    drop(model);
    let damped = Model::builder(grid)
        .potential(Stretch { c: [1.0, 1.2] })
        .rest_shape(|q| [q[0], q[1], 0.1 * q[0] * q[1]])
        .damping(2.0)
        .build()
        .unwrap();
    let euler = SymplecticEuler::new(&damped);
    let mut scene = Scene::new(damped, state, euler, 1e-3);
    let summary = scene.run(2000).unwrap();
    assert!(summary.energy_end < 0.2 * summary.energy_start, "{summary}");
}

/// A scene at a fraction of the stable step steps at exactly that fraction of
/// `Model::stable_time_step`, and velocity Verlet there keeps the undamped sheet's energy to
/// a small, bounded error; fractions outside `(0, 1]` and bodies without a stiff mode are
/// typed errors.
#[test]
fn scenes_at_the_stable_step() {
    let (model, state) = sheet();
    let stable = model.stable_time_step(&state).unwrap();
    let e0 = model.total_energy(&state).unwrap();
    let verlet = VelocityVerlet::new(&model);
    let mut scene = Scene::at_stable_step(model, state, verlet, 0.9).unwrap();
    assert_eq!(scene.dt(), 0.9 * stable);
    scene.run(5000).unwrap();
    let e = scene.model().total_energy(scene.state()).unwrap();
    assert!((e - e0).abs() <= 0.02 * e0.abs(), "energy {e0} -> {e}");

    for fraction in [0.0, -0.5, 1.5, f64::NAN] {
        let (model, state) = sheet();
        let verlet = VelocityVerlet::new(&model);
        let err = Scene::at_stable_step(model, state, verlet, fraction).err();
        assert!(
            matches!(err, Some(frechet_runtime::Error::BadParameter { .. })),
            "fraction {fraction}: {err:?}"
        );
    }
    // Nothing stiff: no step follows from the estimate.
    let grid: Grid<f64, 1> = Grid::from_box_nodes([0.0], [1.0], [5]).unwrap();
    let free: Model<f64, 1, 3> = Model::builder(grid)
        .rest_shape(|q| [q[0], 0.0, 0.0])
        .build()
        .unwrap();
    let state = free.rest_state();
    let verlet = VelocityVerlet::new(&free);
    let err = Scene::at_stable_step(free, state, verlet, 0.9).err();
    assert!(
        matches!(err, Some(frechet_runtime::Error::BadParameter { .. })),
        "{err:?}"
    );
}

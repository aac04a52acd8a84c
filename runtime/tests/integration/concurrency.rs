//! Evaluations are re-entrant: any number of threads evaluating one model at once get bitwise
//! the results of evaluating one at a time, whichever workspace (pooled or their own) they use.

use std::thread;

use crate::common::*;
use frechet_runtime::{Assembly, Grid, Model, Workspace};

/// Force, energy from the force pass, energy alone.
type Evaluation<const N: usize> = (Vec<[f64; N]>, f64, f64);

fn evaluate<const M: usize, const N: usize>(
    model: &Model<f64, M, N>,
    x: &[[f64; N]],
    ws: Option<&mut Workspace<f64, M, N>>,
) -> Evaluation<N> {
    let mut f = vec![[0.0; N]; model.grid().len()];
    let (e, e2) = match ws {
        Some(ws) => (
            model.internal_force_in(ws, x, 0.0, &mut f).unwrap(),
            model.internal_energy_in(ws, x, 0.0).unwrap(),
        ),
        None => (
            model.internal_force(x, 0.0, &mut f).unwrap(),
            model.internal_energy(x, 0.0).unwrap(),
        ),
    };
    (f, e, e2)
}

fn sheet(potentials: usize) -> Model<f64, 2, 3> {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [40, 33]).unwrap();
    let grid = grid
        .with_mask(|q| (q[0] - 0.5).hypot(q[1] - 0.5) > 0.15)
        .unwrap();
    let mut rng = Rng::new(11);
    let mut builder = Model::<f64, 2, 3>::builder(grid).potential(Stretch {
        c: per_axis::<2>(&mut rng),
    });
    if potentials > 1 {
        builder = builder
            .potential(Shear {
                c: per_pair::<2>(&mut rng),
            })
            .potential(Bending {
                c: per_axis::<2>(&mut rng),
            })
            .potential(Twist { c: 0.3 });
    }
    builder.rest_shape(|q| smooth_map(q, 0.1)).build().unwrap()
}

/// Eight threads, some in pools of their own, each evaluating one model at states of its own
/// many times over, interleaved with the others; every result must be bitwise the one
/// computed alone.
fn check_concurrent<const M: usize, const N: usize>(model: &Model<f64, M, N>) {
    let states: Vec<Vec<[f64; N]>> = (0..4).map(|s| near_rest(model, 100 + s)).collect();
    let alone: Vec<Evaluation<N>> = states.iter().map(|x| evaluate(model, x, None)).collect();
    let trials = 25;
    thread::scope(|scope| {
        for worker in 0..8usize {
            let (states, alone) = (&states, &alone);
            scope.spawn(move || {
                let run = || {
                    let mut own = Workspace::new();
                    for trial in 0..trials {
                        let s = (worker + trial) % states.len();
                        // Half the calls with a workspace of the thread's own.
                        let ws = (trial % 2 == 1).then_some(&mut own);
                        let got = evaluate(model, &states[s], ws);
                        assert_same_bits(&alone[s], &got, worker);
                    }
                };
                match worker % 3 {
                    0 => run(),
                    threads => in_pool(threads, run),
                }
            });
        }
    });
}

#[test]
fn concurrent_evaluations_of_one_model_agree_with_one_at_a_time() {
    check_concurrent(&sheet(4));
    check_concurrent(&sheet(1));
    let curve: Grid<f64, 1> = Grid::from_box_cells([0.0], [1.0], [300]).unwrap();
    let string = Model::<f64, 1, 3>::builder(curve)
        .potential(Bending { c: [0.2] })
        .potential(Stretch { c: [3.0] })
        .rest_shape(|q| smooth_map(q, 0.3))
        .build()
        .unwrap();
    check_concurrent(&string);
}

/// One assembly's own evaluations, called from several threads at once.
#[test]
fn concurrent_evaluations_of_one_assembly_agree() {
    let model = sheet(1);
    let grid = model.grid().clone();
    let assembly = Assembly::new(&grid, Bending { c: [0.7, 1.3] }, model.rest_shape()).unwrap();
    let states: Vec<Vec<[f64; 3]>> = (0..3).map(|s| near_rest(&model, 200 + s)).collect();
    let alone: Vec<(Vec<[f64; 3]>, f64)> = states
        .iter()
        .map(|x| {
            let mut f = vec![[0.0; 3]; grid.len()];
            let e = assembly.force(x, 0.0, &mut f).unwrap();
            (f, e)
        })
        .collect();
    thread::scope(|scope| {
        for worker in 0..6usize {
            let (states, alone, assembly, grid) = (&states, &alone, &assembly, &grid);
            scope.spawn(move || {
                for trial in 0..30 {
                    let s = (worker + trial) % states.len();
                    let mut f = vec![[0.0; 3]; grid.len()];
                    let e = assembly.force(&states[s], 0.0, &mut f).unwrap();
                    assert_eq!(e.to_bits(), alone[s].1.to_bits(), "energy, thread {worker}");
                    assert_eq!(f, alone[s].0, "force, thread {worker}");
                    let e2 = assembly.energy(&states[s], 0.0).unwrap();
                    assert_eq!(e2.to_bits(), alone[s].1.to_bits(), "energy alone");
                }
            });
        }
    });
}

/// A workspace handed from one model to another (of other layouts and potentials) and back
/// lays itself out afresh: results stay bitwise those of a fresh workspace.
#[test]
fn a_workspace_moves_between_models() {
    let (one, four) = (sheet(1), sheet(4));
    let (x1, x4) = (near_rest(&one, 1), near_rest(&four, 2));
    let (want1, want4) = (evaluate(&one, &x1, None), evaluate(&four, &x4, None));
    let mut ws = Workspace::new();
    for _ in 0..3 {
        assert_same_bits(&want4, &evaluate(&four, &x4, Some(&mut ws)), 0);
        assert_same_bits(&want1, &evaluate(&one, &x1, Some(&mut ws)), 0);
    }
    // Another grid and dimension of space altogether is another type of workspace; the same
    // model after a rest-shape change keeps its layout.
    let mut moved = sheet(4);
    let rest: Vec<[f64; 3]> = moved
        .rest_shape()
        .iter()
        .map(|s| [s[0], s[1], s[2] + 0.01])
        .collect();
    moved.set_rest_shape(rest).unwrap();
    let want = evaluate(&moved, &x4, None);
    assert_same_bits(&want, &evaluate(&moved, &x4, Some(&mut ws)), 0);
}

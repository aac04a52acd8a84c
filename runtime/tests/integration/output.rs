//! OBJ frames and scene runs.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use crate::common::*;
use frechet_runtime::{obj_string, Grid, Model, Scene, VelocityVerlet};

fn count(s: &str, prefix: &str) -> usize {
    s.lines().filter(|l| l.starts_with(prefix)).count()
}

#[test]
fn sheet_obj_has_quads_over_masked_cells() {
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [2.0, 1.0], [4, 2]).unwrap();
    let l_shape = grid.with_mask(|q| !(q[0] > 1.0 && q[1] > 0.5)).unwrap();
    let x: Vec<[f64; 3]> = (0..l_shape.len())
        .map(|i| [l_shape.q(i)[0], l_shape.q(i)[1], 0.5])
        .collect();
    let obj = obj_string(&l_shape, &x, 0.0).unwrap();
    assert_eq!(count(&obj, "v "), l_shape.inside_count());
    assert_eq!(count(&obj, "vt "), l_shape.inside_count());
    let cells = (0..l_shape.len())
        .filter(|&i| l_shape.cell_inside(i))
        .count();
    assert_eq!(count(&obj, "f "), cells);
    assert_eq!(cells, 6);
    // Every face index is a valid vertex; texture coordinates span [0, 1].
    let nv = l_shape.inside_count();
    for l in obj.lines().filter(|l| l.starts_with("f ")) {
        for v in l.split_whitespace().skip(1) {
            let (a, b) = v.split_once('/').unwrap();
            assert_eq!(a, b);
            let a: usize = a.parse().unwrap();
            assert!((1..=nv).contains(&a));
        }
    }
    let us: Vec<f64> = obj
        .lines()
        .filter(|l| l.starts_with("vt "))
        .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(us.iter().cloned().fold(f64::MAX, f64::min), 0.0);
    assert_eq!(us.iter().cloned().fold(0.0, f64::max), 1.0);
}

#[test]
fn string_obj_has_polylines_and_r4_extra_coordinates() {
    let grid: Grid<f64, 1> = Grid::new([7], [0.0], [1.0])
        .unwrap()
        .with_mask(|q| q[0] != 3.0)
        .unwrap();
    let x: Vec<[f64; 5]> = (0..7)
        .map(|i| [i as f64, 0.0, 0.0, 10.0 + i as f64, 20.0])
        .collect();
    let obj = obj_string(&grid, &x, 0.5).unwrap();
    assert_eq!(count(&obj, "l "), 2);
    assert!(
        obj.contains("\nl 1 2 3\n") && obj.contains("\nl 4 5 6\n"),
        "{obj}"
    );
    assert_eq!(count(&obj, "#x "), 6);
    // The extra coordinates follow their vertex.
    let lines: Vec<&str> = obj.lines().collect();
    let k = lines.iter().position(|l| *l == "v 4 0 0").unwrap();
    assert_eq!(lines[k + 1], "#x 14 20");
}

#[test]
fn solid_obj_has_boundary_faces() {
    let grid: Grid<f64, 3> = Grid::from_box_cells([0.0; 3], [1.0; 3], [2, 3, 4]).unwrap();
    let x: Vec<[f64; 3]> = (0..grid.len()).map(|i| grid.q(i)).collect();
    let obj = obj_string(&grid, &x, 0.0).unwrap();
    assert_eq!(count(&obj, "f "), 2 * (2 * 3 + 3 * 4 + 2 * 4));
}

#[test]
fn scene_writes_frames_and_summary() {
    let dir = std::env::temp_dir().join(format!("frechet-frames-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let grid: Grid<f64, 2> = Grid::from_box_cells([0.0; 2], [1.0; 2], [4, 4]).unwrap();
    let model = Model::builder(grid)
        .potential(Stretch { c: [1.0; 2] })
        .potential(Bending { c: [0.1; 2] })
        .rest_shape(|q| [q[0], q[1], 0.0])
        .gravity([0.0, 0.0, -1.0])
        .pin_where(|q| q[0] == 0.0)
        .build()
        .unwrap();
    let state = model.rest_state();
    let verlet = VelocityVerlet::new(&model);
    let mut scene = Scene::new(model, state, verlet, 1e-3);
    scene.write_frames(&dir, 10).unwrap();
    let summary = scene.run(50).unwrap();
    println!("{summary}");
    assert_eq!(summary.steps, 50);
    assert_eq!(summary.frames, 6);
    assert!(
        summary.energy_end < summary.energy_start,
        "gravity lowers the energy of a hanging sheet"
    );
    for k in 0..6 {
        let path = dir.join(format!("frame_{k:05}.obj"));
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(count(&text, "f "), 16);
    }
    assert!(!dir.join("frame_00006.obj").exists());
    let line = summary.to_string();
    assert!(line.contains("50 steps") && line.contains("energy"));
    std::fs::remove_dir_all(&dir).unwrap();
}

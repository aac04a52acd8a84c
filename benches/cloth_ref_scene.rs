//! The cloth of an outside, hand-written baseline program (`cloth_ref`, see `BENCHMARKS.md`,
//! "Against an outside baseline"): stretch + shear + bending on the reference scheme on an
//! `N × N` grid over the unit square, a cylinder patch as the rest shape and a smooth
//! deformation of it as the state (`cloth_scene.rs`); the median time of one `internal_force`, warm, on one
//! thread and in a pool of two, in the baseline's output format, so that a script can run
//! both programs side by side.
//!
//! ```text
//! cargo bench --bench cloth_ref_scene -- 64,256,1024 [REPETITIONS]
//! ```
//!
//! Prints `RESULT frechet_serial|frechet_rayon2 N=… E=… sumabsF=… sec=… reps=…` per `N`, the
//! energy and the sum over nodes and components of `|F|` being what the baseline prints too
//! (the two programs must agree on them before their times mean anything); and the same for
//! `frechet_force_only_serial|frechet_force_only_rayon2`, the force without the energy
//! (`Model::internal_force_only`: the baseline's timed evaluation computes no energy either).

mod cloth_scene;

use std::process::ExitCode;

fn main() -> ExitCode {
    // `cargo bench` passes `--bench` first.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let sizes: Option<Vec<usize>> = args
        .first()
        .map(|a| a.split(',').map(str::parse).collect::<Result<_, _>>().ok())
        .unwrap_or(None);
    let reps = args.get(1).map_or(Ok(0), |r| r.parse::<usize>());
    let (Some(sizes), Ok(reps)) = (sizes, reps) else {
        eprintln!("usage: cloth_ref_scene N[,N...] [REPETITIONS]");
        return ExitCode::from(2);
    };
    for n in sizes {
        if let Err(e) = measure(n, reps) {
            eprintln!("cloth_ref_scene: N = {n}: {e}");
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}

fn measure(n: usize, reps: usize) -> Result<(), Box<dyn std::error::Error>> {
    let (model, x) = cloth_scene::cloth::<f64>(n)?;
    let mut force = vec![[0.0; 3]; x.len()];
    // About a second of evaluations at the largest size unless told.
    let reps = if reps > 0 {
        reps
    } else {
        (2_000_000 / (n * n)).clamp(5, 400)
    };
    for (kind, threads) in [("serial", 1), ("rayon2", 2)] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let (energy, with_energy, alone) =
            pool.install(|| -> frechet::Result<(f64, f64, f64)> {
                let energy = model.internal_force(&x, 0.0, &mut force)?;
                Ok((
                    energy,
                    cloth_scene::median_force_time(&model, &x, reps)?,
                    cloth_scene::median_force_only_time(&model, &x, reps)?,
                ))
            })?;
        let sum_abs: f64 = force.iter().flatten().map(|f| f.abs()).sum();
        for (name, median) in [("frechet", with_energy), ("frechet_force_only", alone)] {
            println!(
                "RESULT {name}_{kind} N={n} E={energy:.15} sumabsF={sum_abs:.13} sec={median:.6e} \
                 reps={reps}"
            );
        }
    }
    Ok(())
}

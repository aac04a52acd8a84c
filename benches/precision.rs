//! What each precision gives on the baseline cloth (`cloth_scene.rs`, stretch + shear +
//! bending, N = 64 to 1024): the force of an f32 model (positions, rest shape and arithmetic
//! in f32) against the f64 force of the same state, its time against the f64 force's
//! (alternated rounds, one thread and two), and the rounding estimate the model builder
//! checks (`Model::slot_rounding`). Then what checking a state costs (`Model::check_state`,
//! which every integrator's step calls) against a force evaluation, one thread: with the
//! placement against what the scalar resolves, and without it (`skip_precision_check`, the
//! finiteness checks only) as the baseline in the same process. Tables, not a divan benchmark.
//!
//! ```text
//! cargo bench --bench precision
//! ```

mod cloth_scene;

use frechet::{Model, Real};

/// Rounds of the three timings, alternated; each round's time is the median of its reps.
const ROUNDS: usize = 5;

fn main() -> frechet::Result<()> {
    println!("| N | slot rounding, f32 (f64) | sum abs F / f64's − 1 | rms error / rms F | max error / max F | time / f64's, 1 thread | time / f64's, 2 threads |");
    println!("|---|---|---|---|---|---|---|");
    for n in [64, 128, 256, 512, 1024] {
        let (wide, x) = cloth_scene::cloth::<f64>(n)?;
        let (plain, x32) = cloth_scene::cloth_unchecked::<f32>(n)?;
        let reference = force(&wide, &x)?;
        let plain_force: Vec<[f64; 3]> = force(&plain, &x32)?
            .iter()
            .map(|v| v.map(f64::from))
            .collect();
        let reps = (4_000_000 / (n * n)).clamp(3, 200);
        let mut times = [[Vec::new(), Vec::new()], [Vec::new(), Vec::new()]];
        for (t, threads) in [1, 2].into_iter().enumerate() {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| -> frechet::Result<()> {
                for _ in 0..ROUNDS {
                    times[t][0].push(cloth_scene::median_force_time(&wide, &x, reps)?);
                    times[t][1].push(cloth_scene::median_force_time(&plain, &x32, reps)?);
                }
                Ok(())
            })?;
        }
        let best = |v: &Vec<f64>| v.iter().cloned().fold(f64::INFINITY, f64::min);
        let e = errors(&reference, &plain_force);
        let ratio = |t: usize| best(&times[t][1]) / best(&times[t][0]);
        println!(
            "| {n} | {:.1e} ({:.1e}) | {:.1e} | {:.1e} | {:.1e} | {:.2} | {:.2} |",
            plain.slot_rounding().estimate,
            wide.slot_rounding().estimate,
            e[0],
            e[1],
            e[2],
            ratio(0),
            ratio(1)
        );
    }
    println!();
    println!("| scalar | N | check_state, finiteness only | with the placement | force | placement / force |");
    println!("|---|---|---|---|---|---|");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| -> frechet::Result<()> {
        for n in [64, 256] {
            check_cost::<f32>(n)?;
        }
        // In f64 the limit is far beyond any state, so the placement is skipped.
        check_cost::<f64>(256)
    })?;
    Ok(())
}

/// One row of the state check's cost: the fastest of [`ROUNDS`] alternated medians of each.
fn check_cost<T: Real>(n: usize) -> frechet::Result<()> {
    let (checked, x) = cloth_scene::cloth::<T>(n)?;
    let (unchecked, _) = cloth_scene::cloth_unchecked::<T>(n)?;
    let state = frechet::State {
        t: T::ZERO,
        x: x.clone(),
        v: vec![[T::ZERO; 3]; x.len()],
    };
    let reps = (4_000_000 / (n * n)).clamp(3, 400);
    let median_check = |model: &Model<T, 2, 3>| -> frechet::Result<f64> {
        let mut times = Vec::with_capacity(reps);
        for _ in 0..reps {
            let start = std::time::Instant::now();
            model.check_state(std::hint::black_box(&state))?;
            times.push(start.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        Ok(times[reps / 2])
    };
    let (mut finite, mut placed, mut force) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..ROUNDS {
        finite = finite.min(median_check(&unchecked)?);
        placed = placed.min(median_check(&checked)?);
        force = force.min(cloth_scene::median_force_time(&checked, &x, reps)?);
    }
    println!(
        "| {} | {n} | {:.1} µs | {:.1} µs | {:.1} µs | {:.3} |",
        std::any::type_name::<T>(),
        finite * 1e6,
        placed * 1e6,
        force * 1e6,
        (placed - finite) / force
    );
    Ok(())
}

fn force<T: Real>(model: &Model<T, 2, 3>, x: &[[T; 3]]) -> frechet::Result<Vec<[T; 3]>> {
    let mut f = vec![[T::ZERO; 3]; x.len()];
    model.internal_force(x, T::ZERO, &mut f)?;
    Ok(f)
}

/// `[Σ|f| / Σ|f₀| − 1, rms |f − f₀| / rms |f₀|, max |f − f₀| / max |f₀|]`.
fn errors(reference: &[[f64; 3]], f: &[[f64; 3]]) -> [f64; 3] {
    let norm = |v: [f64; 3]| v.iter().map(|c| c * c).sum::<f64>().sqrt();
    let (mut sum, mut sum0, mut sq, mut sq0, mut max, mut max0) =
        (0.0, 0.0, 0.0, 0.0, 0.0f64, 0.0f64);
    for (a, b) in reference.iter().zip(f) {
        let d = norm(std::array::from_fn(|c| b[c] - a[c]));
        let (na, nb) = (norm(*a), norm(*b));
        sum += nb;
        sum0 += na;
        sq += d * d;
        sq0 += na * na;
        max = max.max(d);
        max0 = max0.max(na);
    }
    [sum / sum0 - 1.0, (sq / sq0).sqrt(), max / max0]
}

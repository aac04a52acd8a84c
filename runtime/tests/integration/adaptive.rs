//! Adaptive steps by step doubling: the tolerance met against a known solution (a harmonic
//! oscillator from the grid), landing exactly on the end, continuing across calls, typed
//! errors for bad options, and steps far above the stability limit rejected and shrunk, not
//! committed; with RK4 (order 4), velocity Verlet (order 2) and symplectic Euler (order 1).

use crate::common::Spring;
use frechet_runtime::{
    Adaptive, AdaptiveReport, Error, Grid, Integrator, Model, Rk4, State, StatePart,
    SymplecticEuler, VelocityVerlet,
};

/// Mass density and grid spacing of the oscillator.
const RHO: f64 = 1.5;
const H: f64 = 0.5;

/// Two nodes, node 0 pinned at the origin, node 1 on the spring `c |d(r, 0)|²` of zero rest
/// length: a planar harmonic oscillator. Returns the model, the state at `t0` (node 1 at
/// `(1, 0)` moving with `(0, 2)`) and `ω`.
///
/// The energy is `E_h = V c |Δr / h|²` on the one edge (`V = h`), so the force on node 1 is
/// `−(2c/h) Δr`: `k = 2c/h`; the lumped mass is read off the model; `ω² = k/m`.
fn oscillator(c: f64, t0: f64) -> (Model<f64, 1, 2>, State<f64, 2>, f64) {
    let grid: Grid<f64, 1> = Grid::from_box_cells([0.0], [H], [1]).unwrap();
    let model = Model::builder(grid)
        .potential(Spring { c: [c] })
        .rest_positions(vec![[0.0; 2]; 2])
        .mass_density(RHO)
        .pin_nodes([0])
        .build()
        .unwrap();
    let h = model.grid().spacing()[0];
    let k = 2.0 * c / h;
    let m = model.masses()[1];
    assert!((m - RHO * h / 2.0).abs() <= 1e-15 * m, "lumped mass {m}");
    let mut state = model.rest_state();
    state.t = t0;
    state.x[1] = [1.0, 0.0];
    state.v[1] = [0.0, 2.0];
    // The energy the derivation of k starts from.
    let e = model.internal_energy(&state.x, t0).unwrap();
    let expected = c / h * 1.0;
    assert!(
        (e - expected).abs() <= 1e-14 * expected,
        "E_h = {e}, expected {expected}"
    );
    (model, state, (k / m).sqrt())
}

/// The exact state of node 1 after `dt` from `(x0, v0)`.
fn exact_from(omega: f64, x0: [f64; 2], v0: [f64; 2], dt: f64) -> ([f64; 2], [f64; 2]) {
    let (s, c) = (omega * dt).sin_cos();
    let x = core::array::from_fn(|d| x0[d] * c + v0[d] / omega * s);
    let v = core::array::from_fn(|d| -x0[d] * omega * s + v0[d] * c);
    (x, v)
}

/// The exact state of node 1 at `t` for the start of [`oscillator`] at `t0`.
fn exact(omega: f64, t0: f64, t: f64) -> ([f64; 2], [f64; 2]) {
    exact_from(omega, [1.0, 0.0], [0.0, 2.0], t - t0)
}

/// The error of node 1 against `(x, v)` in the controller's norm at `rtol = atol = tol`:
/// the largest `|e| / (tol + tol · max(|y_before|, |y|))` over components.
fn scaled(
    before: &State<f64, 2>,
    state: &State<f64, 2>,
    (x, v): ([f64; 2], [f64; 2]),
    tol: f64,
) -> f64 {
    let mut worst = 0.0f64;
    for (got, was, want) in [(state.x[1], before.x[1], x), (state.v[1], before.v[1], v)] {
        for d in 0..2 {
            let scale = tol + tol * was[d].abs().max(want[d].abs());
            worst = worst.max((got[d] - want[d]).abs() / scale);
        }
    }
    worst
}

/// The global error of node 1 at `state.t` against the exact solution from the start of
/// [`oscillator`] at `t0`, in the controller's norm (scaled by the start and the end).
fn scaled_error(state: &State<f64, 2>, omega: f64, t0: f64, tol: f64) -> f64 {
    let start = State {
        t: t0,
        x: vec![[0.0; 2], [1.0, 0.0]],
        v: vec![[0.0; 2], [0.0, 2.0]],
    };
    scaled(&start, state, exact(omega, t0, state.t), tol)
}

/// The largest error of one step against the exact solution from the step's start, in the
/// controller's norm: `a` advances to one suggested step ahead at a time (a call that needs
/// more than one step counts its error per step).
fn worst_local_error<I: Integrator<f64, 1, 2>>(
    mut a: Adaptive<I, f64, 2>,
    model: &Model<f64, 1, 2>,
    start: &State<f64, 2>,
    omega: f64,
    t_end: f64,
    tol: f64,
) -> f64 {
    let mut state = start.clone();
    let mut worst = 0.0f64;
    while state.t < t_end {
        let before = state.clone();
        let target = (state.t + a.suggested_dt().unwrap_or(0.01)).min(t_end);
        let r = a.advance(model, &mut state, target, 0.01).unwrap();
        let want = exact_from(omega, before.x[1], before.v[1], state.t - before.t);
        worst = worst.max(scaled(&before, &state, want, tol) / r.accepted as f64);
    }
    worst
}

/// The integrators under test.
const INTEGRATORS: [&str; 3] = ["RK4", "velocity Verlet", "symplectic Euler"];

/// An integrator that counts the steps its inner one refuses.
struct Counting<I> {
    inner: I,
    refused: usize,
}

impl<I: Integrator<f64, 1, 2>> Integrator<f64, 1, 2> for Counting<I> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn step(
        &mut self,
        model: &Model<f64, 1, 2>,
        state: &mut State<f64, 2>,
        dt: f64,
    ) -> Result<(), Error> {
        let r = self.inner.step(model, state, dt);
        self.refused += usize::from(r.is_err());
        r
    }
}

/// One call of [`Adaptive::advance`] with a fresh adaptive integrator around `name` (with its
/// order) at `rtol = atol = tol`, allowing `max_rejections` in a row; the report and how many
/// trial steps the integrator refused.
fn advance_with(
    name: &str,
    model: &Model<f64, 1, 2>,
    tol: f64,
    max_rejections: usize,
    state: &mut State<f64, 2>,
    t_end: f64,
    dt_first: f64,
) -> Result<(AdaptiveReport<f64>, usize), Error> {
    fn wrap<I>(
        inner: I,
        order: u32,
        tol: f64,
        max_rejections: usize,
    ) -> Adaptive<Counting<I>, f64, 2> {
        Adaptive::new(Counting { inner, refused: 0 }, order)
            .tolerance(tol, tol)
            .max_rejections(max_rejections)
    }
    let k = max_rejections;
    fn go<I: Integrator<f64, 1, 2>>(
        mut a: Adaptive<Counting<I>, f64, 2>,
        model: &Model<f64, 1, 2>,
        state: &mut State<f64, 2>,
        t_end: f64,
        dt_first: f64,
    ) -> Result<(AdaptiveReport<f64>, usize), Error> {
        let r = a.advance(model, state, t_end, dt_first)?;
        Ok((r, a.integrator().refused))
    }
    match name {
        "RK4" => go(
            wrap(Rk4::new(model), 4, tol, k),
            model,
            state,
            t_end,
            dt_first,
        ),
        "velocity Verlet" => go(
            wrap(VelocityVerlet::new(model), 2, tol, k),
            model,
            state,
            t_end,
            dt_first,
        ),
        _ => go(
            wrap(SymplecticEuler::new(model), 1, tol, k),
            model,
            state,
            t_end,
            dt_first,
        ),
    }
}

#[test]
fn meets_its_tolerance_on_a_harmonic_oscillator() {
    let t0 = 0.0;
    let t_end = 3.0;
    let (model, start, omega) = oscillator(0.8, t0);
    for name in INTEGRATORS {
        let tolerances: &[f64] = if name == "symplectic Euler" {
            &[1e-3, 1e-4, 1e-5]
        } else {
            &[1e-4, 1e-6, 1e-8]
        };
        let mut rows = Vec::new();
        for &tol in tolerances {
            let mut state = start.clone();
            let (r, _) = advance_with(name, &model, tol, 50, &mut state, t_end, 0.01).unwrap();
            let (accepted, rejected) = (r.accepted, r.rejected);
            assert_eq!(state.t, t_end);
            let (x, _) = exact(omega, t0, t_end);
            let abs = (state.x[1][0] - x[0])
                .abs()
                .max((state.x[1][1] - x[1]).abs());
            let global = scaled_error(&state, omega, t0, tol);
            let local = match name {
                "RK4" => worst_local_error(
                    Adaptive::new(Rk4::new(&model), 4).tolerance(tol, tol),
                    &model,
                    &start,
                    omega,
                    t_end,
                    tol,
                ),
                "velocity Verlet" => worst_local_error(
                    Adaptive::new(VelocityVerlet::new(&model), 2).tolerance(tol, tol),
                    &model,
                    &start,
                    omega,
                    t_end,
                    tol,
                ),
                _ => worst_local_error(
                    Adaptive::new(SymplecticEuler::new(&model), 1).tolerance(tol, tol),
                    &model,
                    &start,
                    omega,
                    t_end,
                    tol,
                ),
            };
            let extrapolated = {
                let mut state = start.clone();
                let r = match name {
                    "RK4" => Adaptive::new(Rk4::new(&model), 4)
                        .tolerance(tol, tol)
                        .extrapolate(true)
                        .advance(&model, &mut state, t_end, 0.01),
                    "velocity Verlet" => Adaptive::new(VelocityVerlet::new(&model), 2)
                        .tolerance(tol, tol)
                        .extrapolate(true)
                        .advance(&model, &mut state, t_end, 0.01),
                    _ => Adaptive::new(SymplecticEuler::new(&model), 1)
                        .tolerance(tol, tol)
                        .extrapolate(true)
                        .advance(&model, &mut state, t_end, 0.01),
                }
                .unwrap();
                (r.accepted, scaled_error(&state, omega, t0, tol))
            };
            println!(
                "{name}: tol {tol:.0e}: {accepted} steps, {rejected} rejected, |x - x_exact| = \
                 {abs:.3e}, scaled: worst local {local:.3}, global {global:.3}; extrapolated: \
                 {} steps, global {:.3}",
                extrapolated.0, extrapolated.1
            );
            // Every step meets the tolerance (the estimate is that of the error of the state
            // kept, so up to its own error).
            assert!(local <= 1.5, "{name}, tol {tol:e}: local error {local}");
            // The global error is at most the sum of the steps' tolerances (the oscillator's
            // flow does not amplify errors); extrapolated, within a small multiple of one.
            assert!(
                global <= accepted as f64,
                "{name}, tol {tol:e}: global error {global} after {accepted} steps"
            );
            assert!(
                extrapolated.1 <= 10.0,
                "{name}, tol {tol:e}: extrapolated global error {}",
                extrapolated.1
            );
            rows.push((tol, accepted, abs));
        }
        let p = match name {
            "RK4" => 4.0,
            "velocity Verlet" => 2.0,
            _ => 1.0,
        };
        for w in rows.windows(2) {
            let ((tol0, n0, e0), (tol1, n1, e1)) = (w[0], w[1]);
            assert!(n1 > n0, "{name}: {n0} steps at {tol0:e}, {n1} at {tol1:e}");
            assert!(
                e1 < e0,
                "{name}: error {e0:e} at {tol0:e}, {e1:e} at {tol1:e}"
            );
            // With the error per step controlled, steps grow like tol^(1/(p+1)) and the
            // global error, about their number times the tolerance, like tol^(p/(p+1)).
            let exponent = (e0 / e1).ln() / (tol0 / tol1).ln();
            println!(
                "{name}: error falls by {:.3e} for a tolerance falling by {:.0e}: exponent \
                 {exponent:.3} (p/(p+1) = {:.3})",
                e0 / e1,
                tol0 / tol1,
                p / (p + 1.0)
            );
            assert!(
                (exponent - p / (p + 1.0)).abs() <= 0.15,
                "{name}: error exponent {exponent}"
            );
        }
    }
}

#[test]
fn lands_exactly_on_the_end_and_continues_across_calls() {
    let t0 = 0.1;
    let (model, start, omega) = oscillator(0.8, t0);
    let tol = 1e-7;
    // One call, from a time that is not a multiple of any step.
    let mut one = Adaptive::new(Rk4::new(&model), 4).tolerance(tol, tol);
    let mut state = start.clone();
    let report = one.advance(&model, &mut state, 0.7, 0.013).unwrap();
    assert_eq!(state.t, 0.7);
    assert!(report.accepted > 1 && report.last_dt <= report.dt_max_used);
    assert_eq!(report.next_dt, one.suggested_dt().unwrap());
    assert!(scaled_error(&state, omega, t0, tol) <= report.accepted as f64);

    // Many calls to frame times: each lands exactly, and the suggestion carries over, so the
    // run takes about as many steps as one call to the last frame.
    let mut framed = Adaptive::new(Rk4::new(&model), 4).tolerance(tol, tol);
    let mut state = start.clone();
    let mut steps = 0;
    for k in 1..=30 {
        let t_end = t0 + 0.1 * k as f64;
        let r = framed.advance(&model, &mut state, t_end, 0.013).unwrap();
        assert_eq!(state.t, t_end, "frame {k}");
        assert!(r.rejected <= 1, "frame {k}: {} rejections", r.rejected);
        steps += r.accepted;
    }
    let mut whole = Adaptive::new(Rk4::new(&model), 4).tolerance(tol, tol);
    let mut alone = start.clone();
    let r = whole.advance(&model, &mut alone, state.t, 0.013).unwrap();
    println!(
        "RK4: {steps} steps over 30 frames, {} in one call",
        r.accepted
    );
    assert!(steps <= r.accepted + 30, "{steps} vs {}", r.accepted);
    assert!(scaled_error(&state, omega, t0, tol) <= steps as f64);

    // As an `Integrator`: each step of dt lands on t + dt.
    let mut stepper = Adaptive::new(VelocityVerlet::new(&model), 2).tolerance(tol, tol);
    let mut state = start.clone();
    let mut steps = 0;
    for _ in 0..5 {
        let t = state.t;
        stepper.step(&model, &mut state, 0.25).unwrap();
        assert_eq!(state.t, t + 0.25);
        steps += stepper.last_report().accepted;
    }
    assert!(scaled_error(&state, omega, t0, tol) <= steps as f64);
    // Advancing to the time the state is at does nothing.
    let before = state.clone();
    let t = state.t;
    let r = stepper.advance(&model, &mut state, t, 0.1).unwrap();
    assert_eq!((r.accepted, r.rejected), (0, 0));
    assert_eq!(state, before);
}

#[test]
fn bad_options_give_typed_errors() {
    let (model, start, _) = oscillator(0.8, 0.0);
    let fresh = || Adaptive::new(Rk4::new(&model), 4);
    let check = |a: Adaptive<Rk4<f64, 2>, f64, 2>| -> Error {
        let mut a = a;
        let mut state = start.clone();
        let e = a.advance(&model, &mut state, 1.0, 0.01).unwrap_err();
        assert_eq!(state, start, "state changed by a refused call: {e}");
        // The same through the trait.
        let e2 = a.step(&model, &mut state, 0.1).unwrap_err();
        assert_eq!(e.to_string(), e2.to_string());
        assert_eq!(state, start);
        e
    };
    for (rtol, atol) in [
        (-1e-6, 1e-6),
        (1e-6, -1e-6),
        (f64::NAN, 1e-6),
        (1e-6, f64::INFINITY),
        (0.0, 0.0),
    ] {
        for part in [StatePart::Position, StatePart::Velocity] {
            let a = match part {
                StatePart::Position => fresh().position_tolerance(rtol, atol),
                _ => fresh().velocity_tolerance(rtol, atol),
            };
            match check(a) {
                Error::BadTolerance {
                    part: p,
                    rtol: r,
                    atol: t,
                } => {
                    assert_eq!(p, part);
                    assert_eq!(r.to_bits(), rtol.to_bits());
                    assert_eq!(t.to_bits(), atol.to_bits());
                }
                e => panic!("({rtol}, {atol}) on {part}: {e}"),
            }
        }
    }
    // Either tolerance alone may be zero.
    let mut state = start.clone();
    fresh()
        .tolerance(0.0, 1e-6)
        .advance(&model, &mut state, 0.1, 0.01)
        .unwrap();
    let mut state = start.clone();
    fresh()
        .tolerance(1e-6, 0.0)
        .advance(&model, &mut state, 0.1, 0.01)
        .unwrap();

    for (a, what) in [
        (fresh().safety(0.0), "the adaptive safety factor"),
        (fresh().safety(1.5), "the adaptive safety factor"),
        (
            fresh().step_factor_limits(1.0, 5.0),
            "the adaptive shrink limit",
        ),
        (
            fresh().step_factor_limits(0.2, 0.5),
            "the adaptive growth limit",
        ),
        (fresh().dt_min(-1.0), "dt_min"),
        (fresh().dt_min(0.1).dt_max(0.01), "dt_max"),
        (fresh().dt_max(f64::NAN), "dt_max"),
        (
            Adaptive::new(Rk4::new(&model), 0),
            "the adaptive step's order",
        ),
    ] {
        match check(a) {
            Error::BadParameter { what: w, .. } => assert_eq!(w, what),
            e => panic!("{what}: {e}"),
        }
    }
    let mut state = start.clone();
    assert!(matches!(
        fresh().advance(&model, &mut state, -1.0, 0.01),
        Err(Error::BadEndTime { t, t_end }) if t == 0.0 && t_end == -1.0
    ));
    assert!(matches!(
        fresh().advance(&model, &mut state, f64::NAN, 0.01),
        Err(Error::BadEndTime { .. })
    ));
    assert!(matches!(
        fresh().advance(&model, &mut state, 1.0, 0.0),
        Err(Error::BadTimeStep { .. })
    ));
    assert_eq!(state, start);
}

/// A stiff oscillator (`ω ≈ 93`, stability limit of Verlet `2/ω ≈ 0.02`).
fn stiff() -> (Model<f64, 1, 2>, State<f64, 2>, f64) {
    oscillator(800.0, 0.0)
}

#[test]
fn steps_far_above_stability_are_rejected_and_shrunk() {
    let (model, start, omega) = stiff();
    let limit = 2.0 / omega;
    let tol = 1e-6;
    let t_end = 0.5;
    // A first step 100 times the stability limit. From the unit start, the trial steps are
    // finite garbage; from the start scaled by 1e302, their accelerations overflow and the
    // integrator refuses them (`NonFiniteStep`): both are rejections.
    for amplitude in [1.0, 1e302] {
        for name in INTEGRATORS {
            let mut state = start.clone();
            for y in state.x.iter_mut().chain(&mut state.v) {
                *y = y.map(|c| c * amplitude);
            }
            let dt_first = 100.0 * limit;
            let (report, refused) =
                advance_with(name, &model, tol, 500, &mut state, t_end, dt_first).unwrap();
            for y in state.x.iter_mut().chain(&mut state.v) {
                *y = y.map(|c| c / amplitude);
            }
            let err = scaled_error(&state, omega, 0.0, tol);
            println!(
                "{name}, amplitude {amplitude:.0e}: {} steps, {} rejected ({refused} trial \
                 steps refused), largest step {:.2e} (limit {limit:.2e}), scaled error {err:.3}",
                report.accepted, report.rejected, report.dt_max_used
            );
            assert!(report.rejected >= 1, "{name}: nothing rejected");
            if amplitude > 1.0 {
                assert!(refused >= 1, "{name}: no trial step overflowed");
            } else {
                assert_eq!(refused, 0, "{name}");
            }
            assert!(
                report.dt_max_used < limit,
                "{name}: step {} above the limit {limit}",
                report.dt_max_used
            );
            assert_eq!(state.t, t_end);
            // Within the sum of the steps' tolerances: no step was kept as garbage.
            assert!(
                err <= report.accepted as f64,
                "{name}: scaled error {err} after {} steps",
                report.accepted
            );
        }
    }
}

#[test]
fn a_step_that_cannot_meet_the_tolerance_fails_leaving_the_state() {
    let (model, start, omega) = stiff();
    let limit = 2.0 / omega;
    // dt_min above the stability limit: every try is rejected down to dt_min, then it fails.
    let mut a = Adaptive::new(VelocityVerlet::new(&model), 2)
        .tolerance(1e-6, 1e-6)
        .dt_min(5.0 * limit);
    let mut state = start.clone();
    match a.advance(&model, &mut state, 1.0, 50.0 * limit) {
        Err(Error::ToleranceNotMet {
            t,
            dt,
            dt_min,
            error,
            ..
        }) => {
            assert_eq!(t, 0.0);
            assert_eq!(dt, dt_min);
            assert_eq!(dt_min, 5.0 * limit);
            assert!(error > 1.0, "{error}");
        }
        r => panic!("{r:?}"),
    }
    assert_eq!(state, start);
    assert_eq!(a.last_report().accepted, 0);
    assert!(a.last_report().rejected >= 2);

    // The rejection cap.
    let mut a = Adaptive::new(Rk4::new(&model), 4).max_rejections(2);
    match a.advance(&model, &mut state, 1.0, 1e100) {
        Err(Error::TooManyRejections {
            rejections, error, ..
        }) => {
            assert_eq!(rejections, 3);
            assert!(error > 1.0, "{error}");
        }
        r => panic!("{r:?}"),
    }
    assert_eq!(state, start);

    // A failure after accepted steps leaves the last accepted state; the next call starts
    // from the suggestion it is given.
    let mut a = Adaptive::new(Rk4::new(&model), 4).tolerance(1e-8, 1e-8);
    let mut state = start.clone();
    a.advance(&model, &mut state, 0.05, 1e-3).unwrap();
    let accepted = state.clone();
    let mut a = a.max_rejections(0);
    a.set_suggested_dt(Some(100.0 * limit));
    assert!(matches!(
        a.advance(&model, &mut state, 1.0, 1e-3),
        Err(Error::TooManyRejections { rejections: 1, .. })
    ));
    assert_eq!(state, accepted);
}

/// An integrator that refuses every step as blowing up after `calls` steps.
struct FailAfter<I> {
    inner: I,
    calls: usize,
}

impl<I: Integrator<f64, 1, 2>> Integrator<f64, 1, 2> for FailAfter<I> {
    fn name(&self) -> &'static str {
        "fails after a while"
    }
    fn step(
        &mut self,
        model: &Model<f64, 1, 2>,
        state: &mut State<f64, 2>,
        dt: f64,
    ) -> Result<(), Error> {
        if self.calls == 0 {
            return Err(Error::NonFiniteStep {
                t: state.t,
                dt,
                part: StatePart::Velocity,
                node: 1,
                component: 0,
            });
        }
        self.calls -= 1;
        self.inner.step(model, state, dt)
    }
}

#[test]
fn trial_steps_that_blow_up_are_rejections_until_dt_min() {
    let (model, start, omega) = oscillator(0.8, 0.0);
    let tol = 1e-6;
    // Ten tries of three steps each are accepted; every later trial step blows up.
    let failing = || {
        Adaptive::new(
            FailAfter {
                inner: Rk4::new(&model),
                calls: 30,
            },
            4,
        )
        .tolerance(tol, tol)
        .dt_min(1e-5)
    };
    let mut a = failing();
    let mut state = start.clone();
    match a.advance(&model, &mut state, 1.0, 1e-3) {
        Err(Error::ToleranceNotMet {
            dt,
            dt_min,
            error,
            part,
            node,
            component,
            ..
        }) => {
            assert_eq!((dt, dt_min), (1e-5, 1e-5));
            assert_eq!(error, f64::INFINITY);
            assert_eq!((part, node, component), (StatePart::Velocity, 1, 0));
        }
        r => panic!("{r:?}"),
    }
    let report = *a.last_report();
    assert_eq!(report.accepted, 10);
    assert!(report.rejected >= 2, "{report:?}");
    // The state is the last accepted one: moved on, finite and accurate.
    assert!(state.t > 0.0 && state.t < 1.0);
    assert!(scaled_error(&state, omega, 0.0, tol) <= 10.0);

    // Through the trait, the state the step was given comes back.
    let mut a = failing();
    let mut state = start.clone();
    assert!(matches!(
        a.step(&model, &mut state, 1.0),
        Err(Error::ToleranceNotMet { .. })
    ));
    assert_eq!(state, start);
}

//! Failures mid-run are typed run errors at a finite time, with the
//! trajectory computed so far: non-finite derivatives and guards (NaN side
//! fields, NaN/infinite guards found under `guard_resolution`), step-size
//! underflow, step limits.

use std::error::Error as StdError;

use crate::common::{solve, solve_stiff};
use filippov::{Error, Guard, Guards, Incomplete, Method, Mode, Model, Options, RunError, SolveError};
use filippov_problems::{CoulombOscillator, Exponential};
use nalgebra::{Const, SVector};

use crate::common::*;

#[test]
fn nan_from_model_mid_run_keeps_trajectory() {
    for method in [Method::Dopri5, Method::Dop853] {
        let r = solve(BreaksAtOne, method, (0.0, 3.0), SVector::from([1.0]), &Options::default());
        let inc = run_error(r);
        match inc.error {
            RunError::NonFiniteDerivative { t, component: 0 } => assert!(t <= 1.0 && t > 0.99, "{method:?}: t = {t}"),
            ref e => panic!("{method:?}: unexpected {e:?}"),
        }
        let (t_last, x_last) = inc.solution.last().unwrap();
        assert!(t_last > 0.99 && t_last < 1.0);
        assert!((x_last[0] - (-t_last).exp()).abs() < 1e-5);
        assert!(inc.to_string().contains("trajectory kept up to"));
    }
    // Fixed-step RK4 cannot shrink the step: it reports at once.
    let r = solve(BreaksAtOne, Method::Rk4, (0.0, 3.0), SVector::from([1.0]), &Options::default().fixed_step(0.1));
    assert!(matches!(run_error(r).error, RunError::NonFiniteDerivative { t, .. } if t < 1.0 && t > 0.85));
}

/// y' = y², y(0) = 1: blows up at t = 1.
struct BlowUp;

impl Model for BlowUp {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = x[0] * x[0];
    }
}

#[test]
fn step_size_underflow_near_blow_up() {
    let r = solve(BlowUp, Method::Dopri5, (0.0, 2.0), SVector::from([1.0]), &Options::default().min_step(1e-6));
    let inc = run_error(r);
    match inc.error {
        RunError::StepSizeUnderflow { t, h, h_min } => {
            assert!(t < 1.0 && t > 0.99, "t = {t}");
            assert!(h < h_min && h_min == 1e-6);
        }
        e => panic!("unexpected {e:?}"),
    }
    assert!(inc.solution.len() > 10);
}

#[test]
fn too_many_steps_keeps_what_was_done() {
    let r = solve(
        Exponential { lambda: -1.0 },
        Method::Dopri5,
        (0.0, 100.0),
        SVector::from([1.0]),
        &Options::default().max_steps(10).max_step(0.1),
    );
    let inc = run_error(r);
    assert!(matches!(inc.error, RunError::TooManySteps { max_steps: 10, .. }));
    assert_eq!(inc.solution.len(), 11); // t0 plus 10 accepted steps
    assert_eq!(inc.solution.stats.steps, 10);
}

fn belt(fc: f64, fs: f64) -> CoulombOscillator {
    CoulombOscillator::new(1.0, 1.0, 0.0, fc, fs, 0.0)
}

#[test]
fn nan_parameter_in_a_model_with_guards_is_a_non_finite_derivative() {
    // at rest on the surface at t0: the two side fields are NaN (was
    // RepellingSurface at t0)
    for x0 in [SVector::from([0.5, 0.0]), SVector::from([0.5, 0.3])] {
        let e = run_error(solve(belt(f64::NAN, f64::NAN), Method::Dopri5, (0.0, 5.0), x0, &Options::default())).error;
        assert!(matches!(e, RunError::NonFiniteDerivative { .. }), "{x0:?}: {e:?}");
    }
}

#[test]
fn nan_static_friction_is_a_non_finite_derivative() {
    // stuck at t0 (|k x| < Fs would hold it): the sticking law's bound is
    // NaN, so the sliding field is (was SingularSliding)
    let e = run_error(solve(
        belt(0.4, f64::NAN),
        Method::Dopri5,
        (0.0, 5.0),
        SVector::from([0.1, 0.0]),
        &Options::default(),
    ))
    .error;
    assert!(matches!(e, RunError::NonFiniteDerivative { t, .. } if t == 0.0), "{e:?}");
}

#[test]
fn every_run_error_has_a_finite_time() {
    let mut errors: Vec<RunError> = Vec::new();
    for method in [Method::Dopri5, Method::Dop853] {
        errors.push(run_error(solve(BreaksAtOne, method, (0.0, 3.0), SVector::from([1.0]), &Options::default())).error);
        let o = Options::default().min_step(1e-6);
        errors.push(run_error(solve(BlowUp, method, (0.0, 2.0), SVector::from([1.0]), &o)).error);
        let o = Options::default().max_steps(3);
        errors.push(run_error(solve(osc(), method, (0.0, 10.0), x0(), &o)).error);
    }
    let belt = filippov_problems::CoulombOscillator::new(1.0, 1.0, 0.0, f64::NAN, f64::NAN, 0.0);
    errors
        .push(run_error(solve(belt, Method::Dopri5, (0.0, 5.0), SVector::from([0.5, 0.0]), &Options::default())).error);
    for e in &errors {
        assert!(e.t().is_finite(), "{e:?}");
        let top: filippov::Error = e.clone().into();
        assert_eq!(top.t(), Some(e.t()));
        assert_eq!(top.to_string(), e.to_string());
    }
}

/// Issue 8 §2 (NaN): `x' = −1` for sgn > 0 and NaN for sgn < 0, from x0 = 1.
/// x = 1 − t reaches the surface at t = 1 exactly (constant field), where the
/// classification needs the − side field: NaN ⇒ NonFiniteDerivative at t ≈ 1
/// (today: Ok with two grazes, x(2) = −1).
fn nan_side_field_is_a_typed_error_not_a_graze(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = if m.sgn_at(0) > 0.0 { -1.0 } else { f64::NAN })
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve_stiff(&model, method, (0.0, 2.0), v1(1.0), &opts());
        match r {
            Ok(sol) => panic!("{method:?}: Ok with events {:?}, x(2) = {:?}", evs(&sol.events), sol.last().unwrap().1),
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => {
                println!("{method:?}: {}", inc.error);
                assert!(
                    matches!(inc.error, RunError::NonFiniteDerivative { t, .. } if (t - 1.0).abs() < 1e-9),
                    "{method:?}: {:?}",
                    inc.error
                );
            }
        }
    }
}

/// Same on the other side: NaN for sgn > 0, `x' = +1` below, from x0 = −1.
fn nan_plus_side_field_is_a_typed_error(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = if m.sgn_at(0) < 0.0 { 1.0 } else { f64::NAN })
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve_stiff(&model, method, (0.0, 2.0), v1(-1.0), &opts());
        let inc = crate::common::run_error(r);
        println!("{method:?}: {}", inc.error);
        assert!(
            matches!(inc.error, RunError::NonFiniteDerivative { t, .. } if (t - 1.0).abs() < 1e-9),
            "{method:?}: {:?}",
            inc.error
        );
    }
}

/// NaN only in the sliding field (the model returns NaN while the surface is
/// sliding): `x' = −sgn(x)` from 1 reaches x = 0 at t = 1 and slides.
/// The sliding field is NaN ⇒ NonFiniteDerivative at t ≈ 1.
fn nan_sliding_field_is_a_typed_error(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = if m.is_sliding_at(0) { f64::NAN } else { -m.sgn_at(0) })
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve_stiff(&model, method, (0.0, 2.0), v1(1.0), &opts());
        let inc = crate::common::run_error(r);
        println!("{method:?}: {}", inc.error);
        assert!(
            matches!(inc.error, RunError::NonFiniteDerivative { t, .. } if (t - 1.0).abs() < 1e-9),
            "{method:?}: {:?}",
            inc.error
        );
    }
}

/// A switching guard that turns NaN at t = 1.5 (non-affine) while the field
/// is smooth: NonFiniteGuard with t in [1.5, 1.5 + max_step].
fn nan_switching_guard_is_a_typed_error(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("g")], |_, t, x, _| if t < 1.5 { x[0] + 10.0 } else { f64::NAN });
    {
        let r = solve_stiff(&model, method, (0.0, 3.0), v1(0.0), &opts().max_step(0.1));
        let inc = crate::common::run_error(r);
        println!("{method:?}: {}", inc.error);
        assert!(
            matches!(inc.error, RunError::NonFiniteGuard { t, guard, .. } if guard.index() == 0 && (1.5..=1.6).contains(&t)),
            "{method:?}: {:?}",
            inc.error
        );
    }
}

/// A guard that returns NaN after t = 0.5.
struct BadGuard;

impl Model for BadGuard {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::observer("bad")].into_iter().collect()
    }
    fn guard(&self, _i: filippov::GuardId, t: f64, _x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        if t < 0.5 { 1.0 } else { f64::NAN }
    }
}

#[test]
fn nan_guard_is_a_typed_error_with_the_trajectory_kept() {
    let r = solve(BadGuard, Method::Dopri5, (0.0, 1.0), SVector::from([0.0]), &Options::default().max_step(0.1));
    let inc = r.unwrap_err().into_incomplete().expect("a run error");
    assert!(
        matches!(inc.error, RunError::NonFiniteGuard { guard, t, .. } if guard.index() == 0 && (0.5..=0.6).contains(&t))
    );
    assert!(inc.solution.len() >= 5);
}

/// A guard that is NaN only on t ∈ (0.3, 0.3001) and 1 elsewhere, on a
/// smooth model with one long step. With guard_resolution(1e-5) the engine
/// samples the guard at least every 1e-5, so it must evaluate it inside the
/// NaN window: NonFiniteGuard (not Ok, not a graze).
fn nan_guard_inside_a_step_with_resolution(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0)
        .with_guards(vec![Guard::observer("nan")], |_, t, _, _| if t > 0.3 && t < 0.3001 { f64::NAN } else { 1.0 });
    let r = solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts().guard_resolution(1e-5));
    match r {
        Ok(sol) => panic!("{method:?}: Ok, events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(
                matches!(inc.error, RunError::NonFiniteGuard { guard, t, .. } if guard.index() == 0 && t > 0.3 - 1e-5 && t < 0.3001 + 1e-5),
                "{method:?}: {:?}",
                inc.error
            );
        }
    }
}

/// An infinite (not NaN) guard value: h = +∞ for t > 0.5 (observer):
/// NonFiniteGuard, not a crossing and not Ok.
fn infinite_guard_is_a_typed_error(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::switching("inf")], |_, t, _, _| if t > 0.5 { f64::INFINITY } else { -1.0 });
    let r = solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts());
    match r {
        Ok(sol) => panic!("{method:?}: Ok, events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(
                matches!(inc.error, RunError::NonFiniteGuard { guard, .. } if guard.index() == 0),
                "{method:?}: {:?}",
                inc.error
            );
        }
    }
}

/// Every run error observed keeps a finite `t`, the partial solution ends
/// at or before it, and its message names the time.
#[test]
fn run_errors_have_finite_times_partial_solutions_and_timed_messages() {
    let mut failures: Vec<Box<Incomplete<Const<2>>>> = Vec::new();
    // NaN derivative after t = 0.5
    let nanny = M2::new(
        Guards::none,
        |t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = if t > 0.5 { f64::NAN } else { -x[0] };
        },
        |_id, _t, _x, _m| f64::NAN,
    );
    failures.push(run_error(solve(&nanny, Method::Dopri5, (0.0, 1.0), x0(), &opts())));
    // too many steps
    failures.push(run_error(solve(&nanny, Method::Dopri5, (0.0, 1.0), x0(), &opts().max_steps(3))));
    // a guard turning NaN mid-run
    let mut g = Guards::new();
    let s = g.add(Guard::observer("s"));
    let nan_guard = M2::new(
        move || g.clone(),
        |_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        },
        move |id, t, x, _m| if id == s && t < 0.3 { x[0] + 2.0 } else { f64::NAN },
    );
    failures.push(run_error(solve(&nan_guard, Method::Dop853, (0.0, 1.0), x0(), &opts())));
    // foreign handle
    let mut other = Guards::new();
    let o = other.add(Guard::switching("o"));
    let mut mine = Guards::new();
    let ms = mine.add(Guard::switching("s").affine(vec![(0, 1.0)]));
    failures.push(run_error(solve(
        relay_model(move || mine.clone(), ms, o),
        Method::Rk4,
        (0.0, 1.0),
        x0(),
        &opts().fixed_step(0.01),
    )));
    for inc in failures {
        let t = inc.error.t();
        assert!(t.is_finite(), "{:?}", inc.error);
        assert!(!inc.solution.is_empty(), "{:?}: the partial solution is empty", inc.error);
        let (t_last, x_last) = inc.solution.last().unwrap();
        assert!(t_last <= t, "{:?}: solution runs past the error ({t_last} > {t})", inc.error);
        assert!(x_last.iter().all(|v| v.is_finite()));
        let msg = inc.error.to_string();
        assert!(msg.contains("t = "), "message does not name the time: {msg}");
        // SolveError's Display and source
        let se: SolveError<Const<2>> = SolveError::Run(inc.clone());
        assert!(se.to_string().contains(&msg) || se.to_string().contains("t = "), "{se}");
        let src = se.source().expect("a run error has a source");
        assert_eq!(src.to_string(), msg);
        assert!(src.downcast_ref::<RunError>().is_some());
        assert_eq!(se.error().t(), Some(t));
        let top: Error = se.into();
        assert_eq!(top.t(), Some(t));
    }
}

per_method! {
    nan_side_field_is_a_typed_error_not_a_graze,
    nan_plus_side_field_is_a_typed_error,
    nan_sliding_field_is_a_typed_error,
    nan_switching_guard_is_a_typed_error,
    nan_guard_inside_a_step_with_resolution,
    infinite_guard_is_a_typed_error,
}

/// x' = −x with a non-affine guard `1 + x` that returns NaN from `t_nan` on
/// (a lookup table that runs out).
fn guard_nan_from(t_nan: f64) -> Closure<1> {
    Closure::<1>::new(|_t, x, _m, dx| dx[0] = -x[0])
        .with_guards(vec![Guard::switching("g")], move |_, t, x, _| if t < t_nan { 1.0 + x[0] } else { f64::NAN })
}

/// A guard that turns NaN inside a long step is reported where it turned
/// NaN (bisected on the dense output, not at the step's end), with the
/// trajectory kept up to there; for several times, with and without a grid.
/// (Before: t_nan 0.5 reported at the step end 1.111, the trajectory
/// stopping at the step start 0.111.)
fn guard_turning_nan_inside_a_step_is_located(method: Method) {
    for t_nan in [0.5, 0.37, 2.9] {
        let inc = run_error(solve_stiff(guard_nan_from(t_nan), method, (0.0, 5.0), v1(1.0), &opts()));
        let RunError::NonFiniteGuard { t, .. } = inc.error else { panic!("{method:?}: {:?}", inc.error) };
        println!("{method:?} t_nan {t_nan}: reported at {t}, trajectory to {:?}", inc.solution.t.last());
        assert!(t >= t_nan && t - t_nan < 1e-9, "{method:?} t_nan {t_nan}: reported at {t}");
        assert_eq!(inc.solution.t.last(), Some(&t), "{method:?} t_nan {t_nan}: trajectory kept to there");
        let (_, x) = inc.solution.last().unwrap();
        assert!((x[0] - (-t).exp()).abs() < 1e-7, "{method:?} t_nan {t_nan}: x = {}", x[0]);
        let grid = opts().uniform_grid(0.0, 5.0, 0.1);
        let inc = run_error(solve_stiff(guard_nan_from(t_nan), method, (0.0, 5.0), v1(1.0), &grid));
        let t = inc.error.t();
        assert!(t >= t_nan && t - t_nan < 1e-9, "{method:?} grid t_nan {t_nan}: {:?}", inc.error);
        // every grid point up to there (the grid's 2.9 is 2.9000000000000004)
        let last = *inc.solution.t.last().unwrap();
        assert!(last <= t && t - last < 0.1, "{method:?} grid t_nan {t_nan}: grid kept to {last}");
    }
}

/// x' = 1 (x = t), a non-affine guard `x − 2` whose `guard_gradient` turns
/// NaN from t = 0.5 on, in its time part or its state part.
struct NanGradientFrom {
    guards: Guards,
    time_part: bool,
}

impl Model for NanGradientFrom {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: filippov::GuardId, _t: f64, x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        x[0] - 2.0
    }
    fn guard_gradient(
        &self,
        _id: filippov::GuardId,
        t: f64,
        _x: &SVector<f64, 1>,
        _m: &Mode,
        grad: &mut SVector<f64, 1>,
    ) -> Option<f64> {
        let bad = t >= 0.5;
        grad[0] = if bad && !self.time_part { f64::NAN } else { 1.0 };
        Some(if bad && self.time_part { f64::NAN } else { 0.0 })
    }
}

/// A NaN gradient (time or state part) is reported when it is computed (the
/// first rate taken at t ≥ 0.5, before the crossing at t = 2), as a
/// non-finite guard gradient. (Before: "guard is not finite" at the
/// crossing, t = 2.)
fn nan_guard_gradient_is_reported_when_computed(method: Method) {
    for time_part in [true, false] {
        let mut guards = Guards::new();
        let g = guards.add(Guard::switching("g"));
        let model = NanGradientFrom { guards, time_part };
        let inc = run_error(solve_stiff(&model, method, (0.0, 5.0), v1(0.0), &opts()));
        println!("{method:?} time part {time_part}: {}", inc.error);
        assert!(
            matches!(inc.error, RunError::NonFiniteGuardGradient { t, guard, .. } if guard == g && (0.5..1.9).contains(&t)),
            "{method:?} time part {time_part}: {:?}",
            inc.error
        );
        assert!(inc.error.to_string().contains("gradient"), "{}", inc.error);
    }
}

per_method! {
    guard_turning_nan_inside_a_step_is_located,
    nan_guard_gradient_is_reported_when_computed,
}

/// A chain of `k` blocks (state: their velocities `v_i`), each with
/// Coulomb friction of bound 1 on its own velocity (a set-valued guard
/// `v_i`, declared affine but not independent) and viscous coupling to
/// its neighbours, under the load `a`: `v_i' = a + c·(v_{i+1} − 2v_i +
/// v_{i−1}) − sgn_i`. From `v ≡ v0` every block moves alike.
fn coupled_stuck_chain(k: usize, a: f64) -> impl Model<N = nalgebra::Dyn> {
    let c = 0.3;
    let guards: Guards =
        (0..k).map(|i| Guard::switching(format!("slip{i}")).affine(vec![(i, 1.0)]).set_valued()).collect();
    filippov::ModelFn::dynamic(k, move |_t, v: &nalgebra::DVector<f64>, m: &Mode, dv: &mut nalgebra::DVector<f64>| {
        let n = v.len();
        for i in 0..n {
            let left = if i > 0 { v[i - 1] } else { v[i] };
            let right = if i + 1 < n { v[i + 1] } else { v[i] };
            dv[i] = a + c * (left - 2.0 * v[i] + right) - m.sgn_at(i);
        }
    })
    .declare(guards)
    .guard_fn(|id, _t, v: &nalgebra::DVector<f64>, _m: &Mode| v[id.index()])
}

/// Issue 15 §10's edge: the coupled sliding field of `k` surfaces holds a
/// side field per surface and the k×k multiplier matrix, `k·(n + k)`
/// numbers. A chain of k = n = 16,400 coupled friction blocks all stuck at
/// t0 (load 0.5 within the bound 1) would hold 5.4e8 > 2²⁸: the run ends at
/// t0 with `SlidingSetTooLarge` naming k and the limit, before the model's
/// field is evaluated once (the stuck set is known from the guards alone),
/// instead of allocating 4.3 GB (and evaluating the field k + 1 times per
/// sliding field, for every surface that joins the set).
#[test]
fn coupled_sliding_set_too_large_at_t0_is_a_typed_error_before_any_evaluation() {
    let k = 16_400;
    let model = coupled_stuck_chain(k, 0.5);
    let start = std::time::Instant::now();
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 1.0), nalgebra::DVector::zeros(k), &opts()));
    println!("{:?} in {:?}: {}", inc.error, start.elapsed(), inc.error);
    let values = k as f64 * 2.0 * k as f64;
    assert!(
        matches!(inc.error, RunError::SlidingSetTooLarge { t: 0.0, surfaces, values: v, limit }
            if surfaces == k && v == values && limit == filippov::MAX_STORED_VALUES),
        "{:?}",
        inc.error
    );
    assert_eq!(inc.solution.stats.rhs_evals, 0, "the field was evaluated before the refusal");
    assert!(inc.error.to_string().contains("16400 coupled surfaces"), "{}", inc.error);
}

/// The same refusal mid-run: from v ≡ −1.5 every block accelerates at
/// a + 1 = 1.5 and all k reach v = 0 at t = 1, in one event group; they
/// would all stick (load 0.5 < 1). The group is refused before its
/// classification evaluates any sliding field: `SlidingSetTooLarge` at the
/// located t = 1, the trajectory up to it kept.
#[test]
fn coupled_sliding_set_too_large_mid_run_is_a_typed_error_at_the_event() {
    let k = 16_400;
    let model = coupled_stuck_chain(k, 0.5);
    let x0 = nalgebra::DVector::from_element(k, -1.5);
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 2.0), x0, &opts()));
    println!("{:?}, {} rhs evals", inc.error, inc.solution.stats.rhs_evals);
    assert!(
        matches!(inc.error, RunError::SlidingSetTooLarge { t, surfaces, .. } if surfaces == k && (t - 1.0).abs() < 1e-9),
        "{:?}",
        inc.error
    );
    let (t_last, v) = inc.solution.last().unwrap();
    assert!(t_last <= 1.0 + 1e-9 && (v[0] - 1.5 * (t_last - 1.0)).abs() < 1e-8, "kept up to t = {t_last}: {}", v[0]);
    // a few steps to t = 1 (x' exact), not a sliding field per surface
    assert!(inc.solution.stats.rhs_evals < 200, "{} rhs evals", inc.solution.stats.rhs_evals);
}

/// Below the limit the same chain runs: k = 40 coupled blocks stuck from
/// t0 stay stuck (load 0.5 within 1): v ≡ 0 to t = 1, every multiplier
/// 0.5 (the check refuses only what does not fit).
#[test]
fn coupled_sliding_set_within_the_limit_runs() {
    let k = 40;
    let model = coupled_stuck_chain(k, 0.5);
    let sol = ok!(solve(&model, Method::Dopri5, (0.0, 1.0), nalgebra::DVector::zeros(k), &opts()), "k = 40");
    let (_, v) = sol.last().unwrap();
    assert!(v.iter().all(|&vi| vi.abs() < 1e-12), "{v:?}");
    assert_eq!(sol.events.len(), k);
}

//! Backward integration (`t_end < t0`, issue 17 items 5 and 7): smooth
//! fields against the closed form and the forward-then-backward round trip,
//! crossings and their direction filters, sliding backward under the
//! `Repelling` policy, the stepping `Run` in reverse, the analysis on a
//! backward solution, and the hostile spans and grids.
//!
//! Error bounds. The harmonic oscillator's flow is a rotation: an error
//! made in one step is carried unchanged (neither damped nor amplified),
//! so the global error is at most the sum of the local errors. An adaptive
//! step is accepted when its error estimate is within `atol + rtol·|x|` per
//! component, and the solution carried is the higher-order one (local
//! extrapolation), whose local error is below the estimate; a factor 10
//! covers the estimate's asymptotic regime. For |x| ≤ 1:
//! `|e| ≤ 10·steps·(atol + rtol)`. RK4 at a fixed step `h` has the exact
//! local error `|e^{ih} − R(ih)| ≤ h⁵/120·(1 + h)` on the rotation (with
//! `|R(ih)| ≤ 1` for `h < 2√2`), plus rounding of a few ε per step.

use std::f64::consts::PI;

use filippov::{
    Advance, Direction, DynModel, EventKind, Guard, Method, Options, Repelling, Run, RunError, SetupError, Solution,
    SolveError, StopReason, Tolerance,
};
use nalgebra::{Const, SVector};
use proptest::prelude::*;

use crate::common::*;
use crate::properties::config;

/// The oscillator x'' = −x through `(c, d)` at t = 0: x = c cos t + d sin t.
fn exact(t: f64) -> [f64; 2] {
    // the phase of every test: x = cos t, x' = −sin t
    [t.cos(), -t.sin()]
}

/// The error bound of a run of the oscillator (see the module docs).
fn bound(sol: &Solution<Const<2>>, opts: &Options, method: Method) -> f64 {
    let steps = sol.stats.steps as f64;
    match method {
        Method::Rk4 => {
            let h = opts.get_fixed_step().unwrap();
            steps * (h.powi(5) / 120.0 * (1.0 + h) + 8.0 * f64::EPSILON)
        }
        _ => {
            let scalar = |t: &Tolerance| match t {
                Tolerance::Scalar(v) => *v,
                other => panic!("{other:?}"),
            };
            10.0 * steps * (scalar(opts.get_atol()) + scalar(opts.get_rtol()))
        }
    }
}

fn run(method: Method, span: (f64, f64), x0: SVector<f64, 2>, opts: &Options) -> Solution<Const<2>> {
    let r = if method == Method::Ros4 {
        solve_stiff(osc(), method, span, x0, opts)
    } else {
        solve(osc(), method, span, x0, opts)
    };
    ok!(r, method)
}

fn method_opts(method: Method) -> Options {
    match method {
        // h = 2π/1000: local error 7.9e-14, bound ~1e-10 over a period
        Method::Rk4 => Options::default().fixed_step(2.0 * PI / 1000.0),
        Method::Ros4 => Options::default().rtol(1e-8).atol(1e-10),
        _ => opts(),
    }
}

/// Backward from t0 = 2π + 1 to 1: every output point on the closed form
/// within the bound; the output decreasing from t0 to t_end; then forward
/// again from the end back to t0: x(t0) returned to within the sum of the
/// two runs' bounds (the item-7 reference).
fn oscillator_backward_is_the_closed_form_and_returns(method: Method) {
    let opts = method_opts(method);
    let t0 = 2.0 * PI + 1.0;
    let sol = run(method, (t0, 1.0), SVector::from(exact(t0)), &opts);
    let b = bound(&sol, &opts, method);
    assert_eq!(sol.t.first(), Some(&t0));
    assert_eq!(sol.t.last(), Some(&1.0));
    assert!(sol.t.windows(2).all(|w| w[1] < w[0]), "{method:?}: output not decreasing");
    let mut worst = 0.0f64;
    for (t, x) in sol.t.iter().zip(&sol.x) {
        let e = exact(*t);
        worst = worst.max((x[0] - e[0]).abs()).max((x[1] - e[1]).abs());
    }
    println!("{method:?}: {} steps, worst error {worst:.3e}, bound {b:.3e}", sol.stats.steps);
    assert!(worst <= b, "{method:?}: error {worst:.3e} > bound {b:.3e}");
    // round trip: forward from the backward run's end
    let (t1, x1) = sol.last().unwrap();
    let back = run(method, (t1, t0), *x1, &opts);
    let (t2, x2) = back.last().unwrap();
    assert_eq!(t2, t0);
    let x0 = exact(t0);
    let err = (x2[0] - x0[0]).abs().max((x2[1] - x0[1]).abs());
    let b2 = b + bound(&back, &opts, method);
    println!("{method:?}: round trip error {err:.3e}, bound {b2:.3e}");
    assert!(err <= b2, "{method:?}: round trip error {err:.3e} > {b2:.3e}");
}

#[test]
fn oscillator_backward_rk4() {
    oscillator_backward_is_the_closed_form_and_returns(Method::Rk4);
}
#[test]
fn oscillator_backward_dopri5() {
    oscillator_backward_is_the_closed_form_and_returns(Method::Dopri5);
}
#[test]
fn oscillator_backward_dop853() {
    oscillator_backward_is_the_closed_form_and_returns(Method::Dop853);
}
#[test]
fn oscillator_backward_ros4() {
    oscillator_backward_is_the_closed_form_and_returns(Method::Ros4);
}

/// The mapping itself, exactly: the oscillator is reversible (R = diag(1,
/// −1) conjugates x' = f(x) to x' = −f(x), and negation is exact), so the
/// backward run from x0 at t0 is, bit for bit, R times the forward run from
/// R·x0 over (−t0, −t_end), at the negated times.
#[test]
fn backward_run_is_the_reflected_forward_run_bitwise() {
    let (t0, t_end) = (3.0, -4.5);
    let x0 = SVector::from([0.3, 0.8]);
    let back = ok!(solve(osc(), Method::Dopri5, (t0, t_end), x0, &opts()), "backward");
    let fwd = ok!(solve(osc(), Method::Dopri5, (-t0, -t_end), SVector::from([0.3, -0.8]), &opts()), "forward");
    assert_eq!(back.len(), fwd.len());
    for k in 0..back.len() {
        assert_eq!(back.t[k], -fwd.t[k]);
        assert_eq!((back.x[k][0], back.x[k][1]), (fwd.x[k][0], -fwd.x[k][1]), "point {k}");
    }
    assert_eq!(back.stats.steps, fwd.stats.steps);
}

/// Crossings backward: x = cos t from t0 = 10 down to 0 has its zeros at
/// π/2 + kπ: 5π/2, 3π/2, π/2 in the order met. Directions are in the
/// direction of integration (as scipy's `solve_ivp`): going down in time,
/// cos rises through 0 where sin t > 0 (5π/2, π/2) and falls at 3π/2.
/// Each time within the state bound (the crossing slope is |sin| = 1).
fn crossings_backward(method: Method) {
    let t0 = 10.0;
    let model = Closure::<2>::new(|_t, x, _m, dx| {
        dx[0] = x[1];
        dx[1] = -x[0];
    })
    .with_guards(
        vec![
            Guard::observer("any").affine(vec![(0, 1.0)]),
            Guard::observer("rising").affine(vec![(0, 1.0)]).direction(Direction::Rising),
            Guard::observer("falling").affine(vec![(0, 1.0)]).direction(Direction::Falling),
        ],
        |_, _, x, _| x[0],
    );
    let opts = method_opts(method).dense_output(true);
    let r = if method == Method::Ros4 {
        solve_stiff(&model, method, (t0, 0.0), SVector::from(exact(t0)), &opts)
    } else {
        solve(&model, method, (t0, 0.0), SVector::from(exact(t0)), &opts)
    };
    let sol = ok!(r, method);
    let b = bound(&sol, &opts, method);
    let times = |g: usize| sol.events.iter().filter(|e| e.guard.index() == g).map(|e| e.t).collect::<Vec<_>>();
    let close =
        |got: &[f64], want: &[f64]| got.len() == want.len() && got.iter().zip(want).all(|(g, w)| (g - w).abs() <= b);
    let (any, rising, falling) = (times(0), times(1), times(2));
    println!("{method:?}: any {any:?} rising {rising:?} falling {falling:?}, bound {b:.2e}");
    assert!(close(&any, &[2.5 * PI, 1.5 * PI, 0.5 * PI]), "{method:?}: {any:?}");
    assert!(close(&rising, &[2.5 * PI, 0.5 * PI]), "{method:?}: {rising:?}");
    assert!(close(&falling, &[1.5 * PI]), "{method:?}: {falling:?}");
    assert!(sol.events.iter().all(|e| e.kind == EventKind::Observer));
    // the analysis reads the same: sections in the direction of integration
    let section = |d| sol.section(|_, x| x[0], d).iter().map(|c| c.t).collect::<Vec<_>>();
    assert!(close(&section(Direction::Rising), &rising), "{method:?}: {:?}", section(Direction::Rising));
    assert!(close(&section(Direction::Falling), &falling));
    // events_of in the order of integration
    let id = sol.events[0].guard;
    assert!(sol.events_of(id).map(|e| e.t).collect::<Vec<_>>().windows(2).all(|w| w[1] < w[0]));
    // the dense output at user times
    for t in [9.5, 5.0, 0.25] {
        let x = sol.eval(t).unwrap();
        assert!((x[0] - t.cos()).abs() <= b, "{method:?}: eval({t}) = {}", x[0]);
    }
    assert!(sol.eval(10.5).is_none() && sol.eval(-0.5).is_none());
    // a terminal guard rising in the direction of integration: stops at 5π/2
    let model = Closure::<2>::new(|_t, x, _m, dx| {
        dx[0] = x[1];
        dx[1] = -x[0];
    })
    .with_guards(vec![Guard::terminal("up").affine(vec![(0, 1.0)]).direction(Direction::Falling)], |_, _, x, _| x[0]);
    let r = if method == Method::Ros4 {
        solve_stiff(&model, method, (t0, 0.0), SVector::from(exact(t0)), &opts)
    } else {
        solve(&model, method, (t0, 0.0), SVector::from(exact(t0)), &opts)
    };
    let sol = ok!(r, method);
    let (te, _) = sol.terminated.unwrap();
    assert!((te - 1.5 * PI).abs() <= b, "{method:?}: terminal at {te}");
    assert_eq!(sol.t.last(), Some(&te));
    assert_eq!(sol.ending().unwrap().t, te);
}

#[test]
fn crossings_backward_rk4() {
    crossings_backward(Method::Rk4);
}
#[test]
fn crossings_backward_dopri5() {
    crossings_backward(Method::Dopri5);
}
#[test]
fn crossings_backward_dop853() {
    crossings_backward(Method::Dop853);
}
#[test]
fn crossings_backward_ros4() {
    crossings_backward(Method::Ros4);
}

/// `x' = −cos(t)·sgn(x)`: forward, the surface x = 0 attracts while
/// cos t > 0 and repels for t in (π/2, 3π/2). Backward from x(3) = 0.5:
/// x = 0.5 − (sin t − sin 3) reaches 0 where sin t = 0.5 + sin 3 (t1 =
/// π − asin(0.5 + sin 3), in (π/2, 3)); there the surface attracts the
/// backward motion (it repels forward), which slides down to π/2, where it
/// turns repelling backward (it attracts forward): the backward solution is
/// not unique there. Repelling::Error stops at π/2 (user time);
/// StayOnSide leaves on the side it came from: x = 1 − sin t, x(0) = 1.
/// Times within 1e-9 (the sliding-exit location on rates that are
/// functions of t, as in sliding.rs).
fn sliding_backward_follows_the_repelling_policy(method: Method) {
    let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = -t.cos() * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let t1 = PI - (0.5 + 3f64.sin()).asin();
    let inc = run_error(solve_stiff(&model, method, (3.0, 0.0), v1(0.5), &opts()));
    println!("{method:?}: {} after {:?}", inc.error, evs(&inc.solution.events));
    assert!(
        matches!(inc.error, RunError::RepellingSurface { t, .. } if (t - PI / 2.0).abs() < 1e-9),
        "{method:?}: {:?}",
        inc.error
    );
    let ev = &inc.solution.events;
    assert_eq!(ev[0].kind, EventKind::SlideBegin);
    assert!((ev[0].t - t1).abs() < 1e-9, "{method:?}: slides from {} vs {t1}", ev[0].t);
    // the trajectory kept is in user time, down to the failure
    assert!(inc.solution.t.windows(2).all(|w| w[1] <= w[0]));
    assert!(*inc.solution.t.last().unwrap() >= PI / 2.0 - 1e-9);
    let sol = ok!(solve_stiff(&model, method, (3.0, 0.0), v1(0.5), &opts().repelling(Repelling::StayOnSide)), method);
    let ev = evs(&sol.events);
    let (_, x) = sol.last().unwrap();
    println!("{method:?}: {ev:?}, x(0) = {}", x[0]);
    assert_eq!(ev[0].2, EventKind::SlideBegin);
    assert!((ev[1].0 - PI / 2.0).abs() < 1e-9, "{method:?}: leaves at {} vs π/2", ev[1].0);
    assert!((x[0] - 1.0).abs() < 1e-8, "{method:?}: x(0) = {}", x[0]);
    // sliding intervals come out in time order, [begin, end]
    let iv = sol.sliding_intervals(sol.events[0].guard);
    assert_eq!(iv.len(), 1);
    assert!((iv[0].0 - PI / 2.0).abs() < 1e-9 && (iv[0].1 - t1).abs() < 1e-9, "{iv:?}");
    // mode_at replays the log in the direction of integration
    let m = sol.mode_at(2.0).unwrap();
    assert!(m.is_sliding(sol.events[0].guard));
    assert!(!sol.mode_at(2.9).unwrap().is_sliding(sol.events[0].guard));
    assert!(!sol.mode_at(1.0).unwrap().is_sliding(sol.events[0].guard));
    assert!(sol.mode_at(3.5).is_none() && sol.mode_at(-0.5).is_none());
}

per_method! { sliding_backward_follows_the_repelling_policy }

/// A run that starts on a surface attracting forward (x' = −sgn(x), x = 0)
/// cannot go backward uniquely: RepellingSurface at t0 = 2 under the
/// default; StayOnSide leaves on the + side: x(t) = 2 − t.
#[test]
fn start_on_a_forward_attracting_surface_backward() {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = -m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let inc = run_error(solve(&model, Method::Dopri5, (2.0, 0.5), v1(0.0), &opts()));
    assert!(matches!(inc.error, RunError::RepellingSurface { t: 2.0, .. }), "{:?}", inc.error);
    assert_eq!(inc.solution.t, vec![2.0]);
    let sol = ok!(solve(&model, Method::Dopri5, (2.0, 0.5), v1(0.0), &opts().repelling(Repelling::StayOnSide)), "stay");
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, 0.5);
    assert!((x[0] - 1.5).abs() < 1e-12, "x(0.5) = {}", x[0]);
}

/// The stepping run backward: times at its boundary are the user's.
#[test]
fn run_steps_backward() {
    let model = DynModel::new(osc());
    let t0 = 2.0 * PI;
    let mut run = Run::new(model, Method::Dopri5, (t0, 0.0), SVector::from(exact(t0)), &opts()).unwrap();
    assert_eq!((run.t(), run.stop_time()), (t0, 0.0));
    assert_eq!(run.last_step(), None);
    let Advance::Step { t, .. } = run.step().unwrap() else { panic!() };
    assert!(t < t0 && run.t() == t);
    let (a, b) = run.last_step().unwrap();
    assert_eq!((a, b), (t0, t)); // in the direction of integration
    let mid = 0.5 * (a + b);
    let x = run.interpolate(mid).unwrap();
    assert!((x[0] - mid.cos()).abs() < 1e-9);
    assert!(run.interpolate(t0 + 0.1).is_none());
    // advance_to down to 5; a time above the current one returns at once
    let Advance::Reached { t, .. } = run.advance_to(5.0).unwrap() else { panic!() };
    assert_eq!(t, 5.0);
    assert!((run.x()[0] - 5f64.cos()).abs() < 1e-9);
    let Advance::Reached { t, .. } = run.advance_to(6.0).unwrap() else { panic!() };
    assert_eq!(t, 5.0);
    // stop times: below the current one is legal (further on), above is a
    // stop time behind the run
    assert!(matches!(
        run.set_stop_time(5.5),
        Err(SetupError::EmptyOrReversedSpan { t0, t_end }) if t0 == 5.0 && t_end == 5.5
    ));
    assert!(matches!(run.set_stop_time(f64::NAN), Err(SetupError::NonFiniteTime { .. })));
    run.set_stop_time(-1.0).unwrap();
    assert_eq!(run.stop_time(), -1.0);
    // a predicate sees user time: stop at the first step end below t = 2
    let seen = std::rc::Rc::new(std::cell::Cell::new(f64::NAN));
    let s = seen.clone();
    run.stop_when(move |t, _x| {
        s.set(t);
        t < 2.0
    });
    let Advance::Ended(end) = run.next_event().unwrap() else { panic!() };
    assert!(matches!(end.reason, StopReason::Predicate { .. }));
    assert!(end.t < 2.0 && end.t > 1.0 && seen.get() == end.t, "{end:?}");
    let sol = run.finish().unwrap();
    assert_eq!(sol.t.last(), Some(&end.t));
    assert!(sol.t.windows(2).all(|w| w[1] < w[0]));
}

/// Located stop conditions backward: a section crossing rising in the
/// direction of integration (x = cos t rising through 0 going down: at
/// 5π/2, then π/2), an observer that sees user time, and the period of the
/// section's crossings (2π, positive).
#[test]
fn run_stop_conditions_backward() {
    let t0 = 10.0;
    let mut run =
        Run::new(DynModel::new(osc()), Method::Dopri5, (t0, -20.0), SVector::from(exact(t0)), &opts()).unwrap();
    run.stop_after_crossings(|_t, x| x[0], Direction::Rising, 2);
    let times = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
    let seen = times.clone();
    run.observe(move |r, _a| {
        seen.borrow_mut().push(r.t());
        filippov::Control::Continue
    });
    let end = run.run_to_end().unwrap();
    assert!(matches!(end.reason, StopReason::Crossings { count: 2, .. }));
    assert!((end.t - 0.5 * PI).abs() < 1e-8, "{end:?}");
    assert!(times.borrow().windows(2).all(|w| w[1] < w[0]));
    let sol = run.finish().unwrap();
    assert_eq!(sol.t.last(), Some(&end.t));
    assert!(sol.last().unwrap().1[0].abs() < 1e-9);
    // periods
    let mut run =
        Run::new(DynModel::new(osc()), Method::Dopri5, (t0, -30.0), SVector::from(exact(t0)), &opts()).unwrap();
    run.stop_after_periods(|_t, x| x[0], Direction::Falling, 2, 1e-6);
    let end = run.run_to_end().unwrap();
    let StopReason::Periodic { period, .. } = end.reason else { panic!("{end:?}") };
    assert!((period.period - 2.0 * PI).abs() < 1e-8, "{period:?}");
    assert!((period.start - period.end - 2.0 * PI).abs() < 1e-8, "{period:?}");
    assert_eq!(end.t, period.end);
}

/// Backward solutions through the analysis: extrema (peaks are maxima in
/// time), intervals in time order, CSV rows in the order of integration.
#[test]
fn analysis_of_a_backward_solution() {
    let t0 = 10.0;
    let sol =
        ok!(solve(osc(), Method::Dop853, (t0, 0.0), SVector::from(exact(t0)), &opts().dense_output(true)), "backward");
    // cos t on [0.5, 9.5]: peaks at 2π, troughs at π, 3π
    let e = sol.extrema(|_, x| x[0], |_, x| x[1], (0.5, 9.5)).unwrap();
    assert_eq!(e.window, (0.5, 9.5));
    assert_eq!(e.peaks.len(), 1, "{e:?}");
    assert!((e.peaks[0].0 - 2.0 * PI).abs() < 1e-8, "{e:?}");
    assert_eq!(e.troughs.len(), 2, "{e:?}");
    assert!((e.max - 1.0).abs() < 1e-9 && (e.min + 1.0).abs() < 1e-9);
    // |x| < 0.5 around each zero: [π/2 − π/6, π/2 + π/6], ... in time order
    let iv = sol.intervals_below(|_, x| x[0], 0.5);
    assert_eq!(iv.len(), 3, "{iv:?}");
    for (k, (a, b)) in iv.iter().enumerate() {
        let z = (k as f64 + 0.5) * PI;
        assert!((a - (z - PI / 6.0)).abs() < 1e-8 && (b - (z + PI / 6.0)).abs() < 1e-8, "{iv:?}");
    }
    let f = filippov::fraction_of(&iv, (0.0, 10.0));
    assert!((f - 3.0 * PI / 3.0 / 10.0).abs() < 1e-8, "{f}");
    // rising going down in time: 5π/2, then π/2
    let p = filippov::detect_period(&sol.section(|_, x| x[0], Direction::Rising), 1e-6).unwrap();
    assert!((p.period - 2.0 * PI).abs() < 1e-8 && (p.start - 2.5 * PI).abs() < 1e-8 && p.start > p.end, "{p:?}");
    let mut csv = Vec::new();
    sol.write_csv_to(&mut csv).unwrap();
    let csv = String::from_utf8(csv).unwrap();
    let first: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(first[0].parse::<f64>().unwrap(), t0);
    assert_eq!(csv.lines().last().unwrap().split(',').next().unwrap().parse::<f64>().unwrap(), 0.0);
    // a grid given decreasing, from t0 towards t_end
    let opts = opts().uniform_grid(t0, 0.0, 0.5);
    let sol = ok!(solve(osc(), Method::Dopri5, (t0, 0.0), SVector::from(exact(t0)), &opts), "grid");
    assert_eq!(sol.t, opts.get_grid().unwrap());
    for (t, x) in sol.t.iter().zip(&sol.x) {
        assert!((x[0] - t.cos()).abs() < 1e-8, "t = {t}");
    }
}

/// Hostile spans and grids: typed errors, no panic.
#[test]
fn hostile_backward_spans_and_grids() {
    let x = SVector::from([1.0, 0.0]);
    let o = opts();
    for t_end in [f64::NAN, f64::NEG_INFINITY, f64::INFINITY] {
        let e = setup_error(solve(osc(), Method::Dopri5, (1.0, t_end), x, &o));
        assert!(matches!(e, SetupError::NonFiniteTime { what: "t_end", .. }), "{t_end}: {e:?}");
    }
    let e = setup_error(solve(osc(), Method::Dopri5, (1.0, 1.0), x, &o));
    assert!(matches!(e, SetupError::EmptyOrReversedSpan { t0: 1.0, t_end: 1.0 }), "{e:?}");
    // a backward grid must decrease from t0 towards t_end
    let grid = |g: Vec<f64>| setup_error(solve(osc(), Method::Dopri5, (1.0, 0.0), x, &o.clone().grid(g)));
    let e = grid(vec![0.0, 0.5, 1.0]);
    assert!(matches!(e, SetupError::InvalidGrid { index: 1, t: 0.5, .. }), "{e:?}");
    assert!(e.to_string().contains("decreasing"), "{e}");
    let e = grid(vec![1.0, 0.5, -0.5]);
    assert!(matches!(e, SetupError::InvalidGrid { index: 2, t: -0.5, reason: "outside the time span", .. }), "{e:?}");
    let e = grid(vec![1.5, 0.5]);
    assert!(matches!(e, SetupError::InvalidGrid { index: 0, t: 1.5, .. }), "{e:?}");
    let e = grid(vec![1.0, f64::NAN]);
    assert!(matches!(e, SetupError::InvalidGrid { index: 1, reason: "not finite", .. }), "{e:?}");
    // a model failing backward names the user's time: NaN from t = −1 down
    // (the error is dated where the run stood, just above −1, as a forward
    // failure is dated just below its time)
    let model = Closure::<1>::new(|t, x, _m, dx| dx[0] = if t > -1.0 { -x[0] } else { f64::NAN });
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, -3.0), v1(1.0), &o));
    let t = inc.error.t();
    assert!((-1.0 - 1e-9..-0.9).contains(&t), "{:?}", inc.error);
    assert!(inc.solution.t.iter().all(|&s| s >= t && s <= 0.0));
    // a run error at t0 of a backward run: the initial point kept at t0
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = f64::NAN);
    let inc = run_error(solve(&model, Method::Dopri5, (2.0, -3.0), v1(1.0), &o));
    assert_eq!(inc.error.t(), 2.0);
    assert_eq!(inc.solution.t, vec![2.0]);
}

proptest! {
    #![proptest_config(config(24))]

    /// Random t0, span and direction: forward then back returns to x0
    /// within the two runs' bounds, and the crossings of x = 0 met going
    /// back are those met going forward, in reverse order, within the
    /// bounds (the crossing slope is 1: |Δt| ≤ |Δx|).
    #[test]
    fn there_and_back_again(t0 in -50.0f64..50.0, len in 0.5f64..20.0, backward_first in any::<bool>()) {
        let t1 = if backward_first { t0 - len } else { t0 + len };
        let model = Closure::<2>::new(|_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        })
        .with_guards(vec![Guard::observer("zero").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
        let o = opts();
        let there = ok!(solve(&model, Method::Dopri5, (t0, t1), SVector::from(exact(t0)), &o), "there");
        let (_, x1) = there.last().unwrap();
        let back = ok!(solve(&model, Method::Dopri5, (t1, t0), *x1, &o), "back");
        let b = bound(&there, &o, Method::Dopri5) + bound(&back, &o, Method::Dopri5);
        let (t2, x2) = back.last().unwrap();
        prop_assert_eq!(t2, t0);
        let e = exact(t0);
        prop_assert!((x2[0] - e[0]).abs() <= b && (x2[1] - e[1]).abs() <= b, "{:?} vs {:?}, bound {}", x2, e, b);
        let a: Vec<f64> = there.events.iter().map(|e| e.t).collect();
        let mut r: Vec<f64> = back.events.iter().map(|e| e.t).collect();
        r.reverse();
        prop_assert_eq!(a.len(), r.len(), "{:?} vs {:?}", a, r);
        for (p, q) in a.iter().zip(&r) {
            prop_assert!((p - q).abs() <= b, "{} vs {}", p, q);
            // and on the exact zeros π/2 + kπ
            let k = (p / PI - 0.5).round();
            prop_assert!((p - (k + 0.5) * PI).abs() <= b, "{} not a zero", p);
        }
    }
}

/// Backward with the stepping API's result type: a failure mid-run is a
/// `SolveError::Run` whose trajectory is in user time.
#[test]
fn incomplete_backward_run_is_in_user_time() {
    let model = Closure::<1>::new(|t, x, _m, dx| dx[0] = if t > 1.0 { -x[0] } else { f64::NAN });
    let Err(SolveError::Run(inc)) = solve(&model, Method::Dop853, (3.0, 0.0), v1(1.0), &opts().dense_output(true))
    else {
        panic!("expected a run error")
    };
    let t = inc.error.t();
    assert!((1.0 - 1e-9..1.1).contains(&t), "{:?}", inc.error);
    // y' = −y backward from y(3) = 1: y = e^{3−t}
    let y = inc.solution.eval(2.0).unwrap();
    assert!((y[0] - 1f64.exp()).abs() < 1e-8, "{}", y[0]);
    assert!(inc.solution.eval(0.5).is_none());
}

/// The oscillator with its Jacobian, and a moving switching surface
/// `h = x − 3t` with its gradient and time derivative (∂h/∂t = −3).
struct Given {
    guards: filippov::Guards,
}

impl filippov::Model for Given {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _m: &filippov::Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -x[0];
    }
    fn guards(&self) -> filippov::Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: filippov::GuardId, t: f64, x: &SVector<f64, 2>, _m: &filippov::Mode) -> f64 {
        x[0] - 3.0 * t
    }
    fn guard_gradient(
        &self,
        _id: filippov::GuardId,
        _t: f64,
        _x: &SVector<f64, 2>,
        _m: &filippov::Mode,
        grad: &mut SVector<f64, 2>,
    ) -> Option<f64> {
        grad[0] = 1.0;
        Some(-3.0)
    }
    fn jacobian(&self, _t: f64, _x: &SVector<f64, 2>, _m: &filippov::Mode, j: &mut nalgebra::Matrix2<f64>) -> bool {
        *j = nalgebra::Matrix2::new(0.0, 1.0, -1.0, 0.0);
        true
    }
}

/// What the model gives is reversed with it: the Jacobian (−J: Ros4's
/// backward run is, bit for bit, the reflected forward run, as for the
/// explicit methods; a Jacobian of the wrong sign changes every step), and
/// the guard's time derivative (−∂h/∂t). Going down from t0 = 1 (x = cos t
/// below 3t) the surface is met where cos t = 3t, t* ≈ 0.3167: a
/// transversal crossing (rate ∂h/∂t + x' = −3 − sin t ≠ 0), which a rate
/// of the wrong sign would classify differently.
#[test]
fn given_jacobian_and_guard_time_derivative_are_reversed() {
    let none = Given { guards: filippov::Guards::none() };
    let (t0, t_end) = (1.5, -4.0);
    let back = ok!(solve_stiff(&none, Method::Ros4, (t0, t_end), SVector::from([0.3, 0.8]), &opts()), "backward");
    let fwd = ok!(solve_stiff(&none, Method::Ros4, (-t0, -t_end), SVector::from([0.3, -0.8]), &opts()), "fwd");
    assert_eq!(back.len(), fwd.len());
    for k in 0..back.len() {
        assert_eq!(back.t[k], -fwd.t[k]);
        assert_eq!((back.x[k][0], back.x[k][1]), (fwd.x[k][0], -fwd.x[k][1]), "point {k}");
    }
    // cos t = 3t at t* (Newton on the closed form)
    let mut ts = 0.3f64;
    for _ in 0..50 {
        ts -= (ts.cos() - 3.0 * ts) / (-ts.sin() - 3.0);
    }
    let mut guards = filippov::Guards::new();
    guards.add(Guard::switching("moving"));
    let moving = Given { guards };
    for method in [Method::Dopri5, Method::Ros4] {
        let sol = ok!(solve_stiff(&moving, method, (1.0, -1.0), SVector::from(exact(1.0)), &opts()), method);
        println!("{method:?}: {:?}", evs(&sol.events));
        assert_eq!(sol.events.len(), 1, "{method:?}: {:?}", evs(&sol.events));
        assert_eq!(sol.events[0].kind, EventKind::Cross);
        assert!((sol.events[0].t - ts).abs() < 1e-8, "{method:?}: {} vs {ts}", sol.events[0].t);
    }
}

/// A ball dropped from `h0` with restitution `e`, run forward to `T`
/// (between its third and fourth impacts, long before the Zeno time), then
/// backward from its state at `T` with the inverse impact map
/// `v⁺ = −v⁻/e` (the same model, the map as written: a backward run
/// applies the model's reset as it is given). The backward run meets the
/// floor at the same instants t₃, t₂, t₁ (closed form), and returns to
/// `(h0, 0)` at t = 0. Bound: each leg is a parabola, integrated exactly
/// by every method up to rounding; the impact times are located by the
/// root finder to rounding of `t`, and an error δt in an impact time moves
/// the state by `g·δt·(1 + 1/e)` at most: 1e-9 covers hundreds of ulps.
#[test]
fn bouncing_ball_backward_with_the_inverse_map_returns_to_the_drop() {
    use filippov::{Guards, ModelFn};

    use crate::common::solve;
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = filippov_problems::BouncingBall::new(g, e);
    let impacts = ball.impact_times(h0, 4);
    let t_end = 0.5 * (impacts[2] + impacts[3]);
    let model = |restitution: f64| {
        let mut guards = Guards::new();
        guards.add(Guard::reset("floor").direction(Direction::Falling));
        ModelFn::new(move |_t, x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
            dx[0] = x[1];
            dx[1] = -g;
        })
        .declare(guards)
        .guard_fn(|_, _, x, _| x[0])
        .reset_fn(move |_, _, x, _, _| x[1] *= -restitution)
    };
    for method in [Method::Rk4, Method::Dopri5, Method::Dop853] {
        let o = method_opts(method);
        let fwd = ok!(solve(&model(e), method, (0.0, t_end), SVector::from([h0, 0.0]), &o), method);
        let x_end = *fwd.x.last().unwrap();
        let back = ok!(solve(&model(1.0 / e), method, (t_end, 0.0), x_end, &o), method);
        let resets: Vec<f64> = back.events.iter().filter(|ev| ev.kind == EventKind::Reset).map(|ev| ev.t).collect();
        assert_eq!(resets.len(), 3, "{method:?}: {:?}", evs(&back.events));
        for (t, te) in resets.iter().zip(impacts[..3].iter().rev()) {
            assert!((t - te).abs() < 1e-9, "{method:?}: impact at {t} vs {te}");
        }
        // both sides of each impact, in the order of integration: rising
        // before (later in t), falling after
        let k = back.t.iter().position(|&t| t == resets[0]).unwrap();
        assert_eq!(back.t[k + 1], resets[0]);
        assert!(back.x[k][1] > 0.0 && back.x[k + 1][1] < 0.0, "{method:?}: {:?} {:?}", back.x[k], back.x[k + 1]);
        let x0 = back.x.last().unwrap();
        assert_eq!(*back.t.last().unwrap(), 0.0);
        assert!((x0[0] - h0).abs() < 1e-9 && x0[1].abs() < 1e-9, "{method:?}: back at {x0:?}");
    }
}

/// The options of issue 17 hold backward as forward, in the direction of
/// integration: `terminal_after(name, 2)` stops at the second crossing
/// met going down in time, and `Run::modify` logs its action at the
/// run's (user) time. x' = 1 from x(0) = 0 backward to t = −5 crosses
/// x = −1, −2 (a guard `x − round-down`) at t = −1, −2.
#[test]
fn terminal_after_and_modify_backward() {
    use filippov::{Guards, ModelFn};
    let mut guards = Guards::new();
    guards.add(Guard::switching("unit"));
    let model = ModelFn::new(|_t, _x: &SVector<f64, 1>, _m, dx: &mut SVector<f64, 1>| dx[0] = 1.0)
        .declare(guards)
        .guard_fn(|_, _, x, _| (x[0] * std::f64::consts::PI).sin());
    let o = Options::default().terminal_after("unit", 2);
    let sol = ok!(crate::common::solve(&model, Method::Dopri5, (0.0, -5.0), SVector::from([0.0]), &o), "terminal");
    let (t, _) = sol.terminated.expect("terminated");
    assert!((t + 2.0).abs() < 1e-12, "terminal at {t}");
    assert!((*sol.t.last().unwrap() + 2.0).abs() < 1e-12);
    // modify at t = −0.5: x jumps by +2 (x = 1.5), then x' = 1 backward
    let mut run = Run::new(
        filippov::DynModel::new(&model),
        Method::Dopri5,
        (0.0, -5.0),
        SVector::from([0.0]),
        &Options::default(),
    )
    .unwrap();
    run.advance_to(-0.5).unwrap();
    assert!(run.modify(|x, _| x[0] += 2.0).unwrap());
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    let action = sol.events.iter().find(|ev| ev.kind == EventKind::Action).expect("action logged");
    assert_eq!(action.t, -0.5);
    let x = sol.x.last().unwrap()[0];
    assert!((x - (1.5 - 4.5)).abs() < 1e-10, "x(−5) = {x}");
    assert!(sol.t.windows(2).all(|w| w[1] <= w[0]), "times decrease");
}

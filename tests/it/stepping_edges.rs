//! Hostile tests of the stepping API `Run` (src/run.rs) and of the claim
//! that `solve`/`solve_stiff` are a `Run` driven to its end.
//!
//! Closed forms: the Coulomb oscillator x'' = −x − Fc·sgn(x'), Fc = 0.4,
//! Fs = 0.5, from (3, 0): half-swings about ±Fc of amplitudes 2.6, 1.8,
//! 1.0, 0.2 (turning points at π, 2π, 3π, stuck at x = −0.2 from 4π).

use std::cell::{Cell, RefCell};
use std::f64::consts::PI;

use crate::common::{solve, solve_stiff};
use filippov::{Advance, Control, Direction, DynModel, Method, Mode, Model, Options, Run, StopReason};
use filippov_problems::CoulombOscillator;
use nalgebra::{Const, SVector};

use crate::stepping::{Sv2, coulomb, line, tight, x0};

/// First falling zero of x: first half-swing x = 0.4 + 2.6 cos t.
fn first_zero() -> f64 {
    (-0.4f64 / 2.6).acos()
}

/// A smooth 2-D drift without guards: x0' = 1, x1' = 0 (states never return).
struct Drift;

impl Model for Drift {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &Sv2, _m: &Mode, dx: &mut Sv2) {
        dx[0] = 1.0;
        dx[1] = 0.0;
    }
}

// ---------------------------------------------------------------- advance_to

/// `advance_to(NaN)`: the docs ("a `t` at or beyond the stop time runs to
/// the end; a `t` before `Run::t` returns at once") leave no room for a NaN
/// to run the whole span. It does (`NaN.min(t_end)` is `t_end`), and then
/// answers `Reached` (the run goes on) for a run that has ended.
#[test]
fn advance_to_nan_does_not_run_the_whole_span() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    let adv = run.advance_to(f64::NAN);
    let t = run.t();
    assert!(t == 0.0 && run.last_step().is_none(), "advance_to(NaN) gave {adv:?} and ran to t = {t}");
}

/// A failed run: "every later call returns it again" (rustdoc on
/// `Run::step`, `# Errors` of `advance_to`: "As Run::step"). `advance_to`
/// to a time at or before the failure answers `Ok(Reached)` instead.
#[test]
fn advance_to_on_a_failed_run_returns_the_error() {
    let model = line(false, 2.0);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
    let e = run.run_to_end().unwrap_err();
    assert_eq!(run.step().unwrap_err(), e);
    let r = run.advance_to(0.5);
    assert_eq!(r, Err(e.clone()), "advance_to before the failure time");
    let r = run.advance_to(run.t());
    assert_eq!(r, Err(e), "advance_to at the current time");
}

/// An ended run: `Advance::Ended` "(this and every later call says so)".
/// `advance_to` to a time at or before the end answers `Reached` ("the run
/// goes on").
#[test]
fn advance_to_on_an_ended_run_says_ended() {
    let model = line(true, f64::INFINITY);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
    let end = run.run_to_end().unwrap();
    assert!(matches!(end.reason, StopReason::Terminal { .. }));
    assert_eq!(run.advance_to(0.5).unwrap(), Advance::Ended(end.clone()), "before the end");
    assert_eq!(run.advance_to(run.t()).unwrap(), Advance::Ended(end), "at the end");
}

/// advance_to at the stop time, repeated; at an event time (taken from
/// solve), repeated; the events and end agree with solve.
#[test]
fn advance_to_at_stop_time_and_at_an_event_time() {
    let model = coulomb();
    let want = solve(&model, Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    let te = want.events[0].t;
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    let a = run.advance_to(te).unwrap();
    assert!(matches!(a, Advance::Reached { t, .. } if t == te), "{a:?}");
    let a = run.advance_to(te).unwrap();
    assert!(matches!(a, Advance::Reached { t, ref events } if t == te && events.is_empty()), "{a:?}");
    let a = run.advance_to(20.0).unwrap();
    assert!(matches!(a, Advance::Ended(ref e) if e.t == 20.0 && e.reason == StopReason::StopTime), "{a:?}");
    assert!(matches!(run.advance_to(20.0).unwrap(), Advance::Ended(_)));
    assert!(matches!(run.advance_to(25.0).unwrap(), Advance::Ended(_)));
    let sol = run.finish().unwrap();
    assert_eq!(sol.events.len(), want.events.len(), "{:?} vs {:?}", sol.events, want.events);
    for (a, b) in sol.events.iter().zip(&want.events) {
        assert_eq!(a.kind, b.kind);
        assert!((a.t - b.t).abs() < 1e-9);
    }
    assert!((sol.last().unwrap().1[0] + 0.2).abs() < 1e-8);
}

// ---------------------------------------------------------------- stop conditions

/// "A `count` of 0 ends the run at once" (rustdoc on
/// `stop_after_crossings`): at once is at t0, before any step. The run
/// takes a whole step first and ends at its end.
#[test]
fn crossings_count_zero_ends_at_once() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Any, 0);
    let a = run.step().unwrap();
    let Advance::Ended(end) = a else { panic!("not ended at once: {a:?}") };
    assert_eq!(end.t, 0.0, "ended at {} (after a step), not at once", end.t);
}

/// Huge count: never reached, runs to the stop time.
#[test]
fn crossings_huge_count_runs_to_the_end() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Any, usize::MAX);
    let end = run.run_to_end().unwrap();
    assert_eq!((end.t, end.reason), (20.0, StopReason::StopTime));
}

/// Direction::Any counts both directions; Falling/Rising the closed forms.
#[test]
fn crossing_directions_against_closed_forms() {
    let model = coulomb();
    let cases = [
        (Direction::Any, 1, first_zero()),
        (Direction::Any, 2, PI + (-0.4f64 / 1.8).acos()),
        (Direction::Rising, 1, PI + (-0.4f64 / 1.8).acos()),
        (Direction::Falling, 2, 2.0 * PI + (-0.4f64).acos()),
        (Direction::Any, 3, 2.0 * PI + (-0.4f64).acos()),
    ];
    for method in [Method::Dopri5, Method::Dop853, Method::Ros4] {
        for (dir, n, want) in cases {
            let mut run = Run::new_stiff(DynModel::new(&model), method, (0.0, 30.0), x0(), &tight()).unwrap();
            run.stop_after_crossings(|_, x| x[0], dir, n);
            let end = run.run_to_end().unwrap();
            assert_eq!(end.reason, StopReason::Crossings { condition: 0, count: n }, "{method:?} {dir:?} {n}");
            let tol = if method == Method::Ros4 { 1e-6 } else { 1e-8 };
            assert!((end.t - want).abs() < tol, "{method:?} {dir:?} {n}: {} vs {want}", end.t);
            let sol = run.finish().unwrap();
            assert_eq!(sol.last().unwrap().0, end.t);
            assert!(sol.last().unwrap().1[0].abs() < 1e-9);
            assert_eq!(sol.stats.events, sol.events.len());
            assert!(sol.events.iter().all(|e| e.t <= end.t));
        }
    }
}

/// Rk4 (fixed steps, no error control): the crossing is still found and
/// located on its interpolant.
#[test]
fn rk4_crossing_is_found() {
    let model = coulomb();
    let opts = Options::default().fixed_step(1e-3);
    let mut run = Run::new(DynModel::new(&model), Method::Rk4, (0.0, 30.0), x0(), &opts).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Falling, 1);
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::Crossings { condition: 0, count: 1 });
    assert!((end.t - first_zero()).abs() < 1e-6, "{}", end.t);
}

/// A section in t alone: the bisection "to adjacent floats" lands on the
/// zero itself (s = 0 there has the new sign's side).
#[test]
fn bisection_reaches_adjacent_floats() {
    let c = 1.2345;
    for method in [Method::Dopri5, Method::Dop853] {
        let model = coulomb();
        let mut run = Run::new(DynModel::new(&model), method, (0.0, 30.0), x0(), &tight()).unwrap();
        run.stop_after_crossings(move |t, _| t - c, Direction::Rising, 1);
        let end = run.run_to_end().unwrap();
        assert!(end.t == c || end.t == crate::common::next_up(c), "{method:?}: {:e}", end.t - c);
    }
}

/// A section exactly zero at a step end (advance_to lands there): the
/// crossing is there, exactly.
#[test]
fn section_zero_at_a_step_end() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &tight()).unwrap();
    run.stop_after_crossings(|t, _| t - 1.0, Direction::Rising, 1);
    assert!(matches!(run.advance_to(1.0).unwrap(), Advance::Reached { t, .. } if t == 1.0));
    let end = run.run_to_end().unwrap();
    assert_eq!(end.t, 1.0);
    let sol = run.finish().unwrap();
    assert_eq!(sol.last().unwrap().0, 1.0);
    let dup = sol.t.windows(2).filter(|w| w[0] == w[1]).count();
    assert_eq!(dup, 0, "no duplicated output point at the crossing: {:?}", &sol.t[sol.t.len() - 3..]);
}

/// A section zero at t0 (v = 0 at the start) is not a crossing; the first
/// falling one of v is at 2π.
#[test]
fn section_zero_at_t0() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &tight()).unwrap();
    run.stop_after_crossings(|_, x| x[1], Direction::Falling, 1);
    let end = run.run_to_end().unwrap();
    assert!((end.t - 2.0 * PI).abs() < 1e-8, "{}", end.t);
}

/// A NaN from the section closure is read as an exact zero: the run
/// "crosses" where the section is NaN, not where it is zero. The docs
/// ("located on the step's interpolant by bisection to adjacent floats")
/// promise the crossing of s = 0; a NaN should not be a zero (or be an
/// error).
#[test]
fn nan_section_is_not_a_crossing() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &tight()).unwrap();
    // s = x, NaN near its zero (|x| < 0.3)
    run.stop_after_crossings(|_, x| if x[0].abs() < 0.3 { f64::NAN } else { x[0] }, Direction::Falling, 1);
    let end = run.run_to_end().unwrap();
    let x = run.x()[0];
    assert!(
        !matches!(end.reason, StopReason::Crossings { .. }) || (end.t - first_zero()).abs() < 1e-6,
        "a crossing reported at t = {} where x = {x} (the section is NaN there; its zero is at {})",
        end.t,
        first_zero()
    );
}

/// The earliest of several conditions wins; equal times: the first added.
#[test]
fn several_conditions_the_earliest_wins() {
    let model = coulomb();
    // stop_when (a step end past 1.0) before the crossing at 1.725
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &tight()).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Falling, 1);
    run.stop_when(|t, _| t > 1.0);
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::Predicate { condition: 1 });
    assert!(end.t > 1.0 && end.t < first_zero());
    // the velocity's rising zero at π is the first event: same instant
    for first_events in [true, false] {
        let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &tight()).unwrap();
        if first_events {
            run.stop_after_events(|_| true, 1);
            run.stop_after_crossings(|_, x| x[1], Direction::Rising, 1);
        } else {
            run.stop_after_crossings(|_, x| x[1], Direction::Rising, 1);
            run.stop_after_events(|_| true, 1);
        }
        let end = run.run_to_end().unwrap();
        assert!((end.t - PI).abs() < 1e-9, "{end:?}");
        let cond = match end.reason {
            StopReason::Events { condition, .. } | StopReason::Crossings { condition, .. } => condition,
            ref r => panic!("{r:?}"),
        };
        // the events condition is recognised at the step end at π; the
        // section is exactly 0 there and is recognised one step later
        // (dated π): the events condition wins whatever the order (the
        // documented tie rule)
        let events_index = usize::from(!first_events);
        assert!(matches!(end.reason, StopReason::Events { .. }), "{end:?}");
        assert_eq!(cond, events_index, "({first_events}): {end:?}");
    }
}

/// stop_after_events counting the stick at t0 (a belt run starting
/// stuck): count 1 ends at t0, the solution one point.
#[test]
fn events_at_t0_count() {
    let (fc, fs, vb) = (0.5, 1.0, 0.5);
    let belt = CoulombOscillator::new(1.0, 1.0, 0.0, fc, fs, vb);
    let mut run =
        Run::new(DynModel::new(&belt), Method::Dopri5, (0.0, 100.0), SVector::from([0.0, vb]), &tight()).unwrap();
    run.stop_after_events(|_| true, 1);
    let end = run.run_to_end().unwrap();
    assert_eq!(end.t, 0.0, "{end:?}");
    assert_eq!(run.t(), 0.0);
    let sol = run.finish().unwrap();
    assert_eq!(sol.t, vec![0.0]);
    assert_eq!(sol.x[0], SVector::from([0.0, vb]));
    assert_eq!(sol.events.len(), 1);
    assert_eq!(sol.stats.events, 1);
    assert_eq!(sol.ending().unwrap().t, 0.0);
}

/// stop_after_periods on a motion that never repeats, over a long span
/// (as the guide invites: "no end time to guess"): the check redoes
/// `detect_period` over every candidate period at every crossing, O(k²)
/// per crossing, O(k³) in all. 800 crossings must not cost more than a
/// small multiple of the run itself.
#[test]
fn periods_on_a_nonperiodic_motion_is_not_cubic() {
    let opts = Options::default().rtol(1e-8).atol(1e-10).max_step(0.5);
    // 3000 crossings took more than 10 minutes with the first version
    // (O(k³) per run); each candidate period now stops at its first failed
    // return. (No wall-clock assert: a regression shows as a hung test.)
    let n = 3000.0;
    let span = (0.0, 2.0 * PI * n);
    let mut run = Run::new(DynModel::new(&Drift), Method::Dopri5, span, SVector::from([0.0, 1.0]), &opts).unwrap();
    run.stop_after_periods(|t, _| t.sin(), Direction::Rising, 1, 1e-9);
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::StopTime);
}

/// periods 0 behaves as 1 (undocumented, checked to hold).
#[test]
fn periods_zero_is_one() {
    let (fc, fs, vb) = (0.5, 1.0, 0.5);
    let belt = CoulombOscillator::new(1.0, 1.0, 0.0, fc, fs, vb);
    let mut a = Run::new(DynModel::new(&belt), Method::Dopri5, (0.0, 1e3), SVector::from([0.0, vb]), &tight()).unwrap();
    a.stop_after_periods(move |_, x| x[0] - fc, Direction::Rising, 0, 1e-7);
    let mut b = Run::new(DynModel::new(&belt), Method::Dopri5, (0.0, 1e3), SVector::from([0.0, vb]), &tight()).unwrap();
    b.stop_after_periods(move |_, x| x[0] - fc, Direction::Rising, 1, 1e-7);
    assert_eq!(a.run_to_end().unwrap().t, b.run_to_end().unwrap().t);
}

/// A crossing before a terminal zero in the same step ends the run at
/// the crossing: the terminal zero is after the end and not part of the
/// solution. `Solution::terminated` ("The terminal event that stopped the
/// run, if one did") must then be None, the terminal record dropped, and
/// `Solution::eval` ("from the start to the last time the run reached")
/// None past the crossing.
#[test]
fn a_crossing_before_a_terminal_zero_in_one_step() {
    let model = line(true, f64::INFINITY);
    // x' = 1 is integrated exactly: the steps grow fast; a step end
    // before 0.999 and after it the terminal zero at 1.0 in one step
    let opts = tight().dense_output(true);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 10.0), SVector::from([0.0]), &opts).unwrap();
    run.stop_after_crossings(|_, x| x[0] - 0.999, Direction::Rising, 1);
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::Crossings { condition: 0, count: 1 });
    assert!((end.t - 0.999).abs() < 1e-12);
    let (_, b) = run.last_step().unwrap();
    assert!((b - 1.0).abs() < 1e-12, "precondition: the terminal zero is in the last step ({b})");
    let sol = run.finish().unwrap();
    assert!(sol.events.iter().all(|e| e.t <= end.t));
    assert_eq!(sol.last().unwrap().0, end.t);
    assert_eq!(sol.terminated, None, "the run ended at the crossing {} before the terminal zero", end.t);
    assert!(sol.eval(0.9995).is_none(), "eval past the end: {:?}", sol.eval(0.9995));
}

/// Dense output past a located stop: `Solution::eval` answers "from the
/// start to the last time the run reached"; after a stop inside a step the
/// run reached the crossing, yet eval answers up to the step's end.
#[test]
fn eval_past_a_located_stop() {
    let model = coulomb();
    let opts = tight().dense_output(true);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &opts).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Falling, 1);
    let end = run.run_to_end().unwrap();
    let (_, b) = run.last_step().unwrap();
    assert!(b > end.t);
    let sol = run.finish().unwrap();
    let past = 0.5 * (end.t + b);
    assert!(sol.eval(past).is_none(), "eval({past}) past the end {} answered {:?}", end.t, sol.eval(past));
}

/// With an output grid the crossing is not an output point, though the
/// guide says "the state at the crossing is the last output point".
#[test]
fn grid_and_crossing_last_point() {
    let model = coulomb();
    let opts = tight().uniform_grid(0.0, 30.0, 0.5);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &opts).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Falling, 1);
    let end = run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    assert!(sol.t.iter().all(|&t| t <= end.t));
    // with a grid the output is the grid points up to the crossing (guide)
    assert_eq!(sol.t, vec![0.0, 0.5, 1.0, 1.5]);
    assert!(sol.eval(end.t).is_none(), "no dense output asked");
}

/// Grid + stop_when + events: nothing after the stop survives.
#[test]
fn grid_with_stop_when_and_events() {
    let model = coulomb();
    let opts = tight().uniform_grid(0.0, 30.0, 0.25);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &opts).unwrap();
    run.stop_after_events(|_| true, 2);
    let end = run.run_to_end().unwrap();
    assert!((end.t - 2.0 * PI).abs() < 1e-8);
    let sol = run.finish().unwrap();
    assert!(sol.t.iter().all(|&t| t <= end.t));
    assert_eq!(sol.events.len(), 2);
    assert_eq!(sol.stats.events, 2);
    assert_eq!(*sol.t.last().unwrap(), 6.25);
}

// ---------------------------------------------------------------- set_stop_time

#[test]
fn set_stop_time_equal_then_later_resumes() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    run.advance_to(1.0).unwrap();
    run.set_stop_time(1.0).unwrap();
    let a = run.step().unwrap();
    assert!(matches!(a, Advance::Ended(ref e) if e.t == 1.0 && e.reason == StopReason::StopTime), "{a:?}");
    run.set_stop_time(2.0 * PI + 1.0).unwrap();
    let end = run.run_to_end().unwrap();
    assert_eq!(end.t, 2.0 * PI + 1.0);
    assert!((run.x()[0] - (0.4 + 1.0f64.cos())).abs() < 1e-8);
    let sol = run.finish().unwrap();
    assert_eq!(sol.ending().unwrap().t, 2.0 * PI + 1.0);
    assert_eq!(sol.events.len(), 2);
}

#[test]
fn set_stop_time_after_failure_or_terminal_or_condition_stays() {
    // failure
    let model = line(false, 2.0);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
    let e = run.run_to_end().unwrap_err();
    run.set_stop_time(50.0).unwrap();
    assert_eq!(run.step().unwrap_err(), e);
    assert_eq!(run.next_event().unwrap_err(), e);
    assert_eq!(run.run_to_end().unwrap_err(), e);
    // terminal
    let model = line(true, f64::INFINITY);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
    let end = run.run_to_end().unwrap();
    run.set_stop_time(50.0).unwrap();
    assert_eq!(run.step().unwrap(), Advance::Ended(end.clone()));
    assert_eq!(run.run_to_end().unwrap(), end);
    assert!(run.set_stop_time(f64::NAN).is_err());
    // a located stop inside a step: a stop time between the stop and the step's end
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &tight()).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Falling, 1);
    let end = run.run_to_end().unwrap();
    let (_, b) = run.last_step().unwrap();
    run.set_stop_time(0.5 * (end.t + b)).unwrap();
    assert_eq!(run.step().unwrap(), Advance::Ended(end.clone()));
    let sol = run.finish().unwrap();
    assert_eq!(sol.ending(), Some(&end));
    assert_eq!(sol.last().unwrap().0, end.t);
}

// ---------------------------------------------------------------- observers

/// An observer that sets the stop time to now ends the run there.
#[test]
fn observer_sets_stop_time() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    run.observe(|run, _| {
        if run.t() > 2.0 && run.stop_time() == 20.0 {
            let t = run.t();
            run.set_stop_time(t).unwrap();
        }
        Control::Continue
    });
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::StopTime);
    assert!(end.t > 2.0 && end.t < 3.0);
    let sol = run.finish().unwrap();
    assert_eq!(sol.last().unwrap().0, end.t);
}

/// Observers and conditions "never change the engine's numbers"
/// (architecture.md); DOP853 builds its interpolant lazily. An observer
/// interpolating inside every step (and reading stats) must leave the
/// output, events and end bit for bit as solve's.
fn interpolating_observer_changes_nothing(method: Method) {
    let model = coulomb();
    for opts in [tight(), tight().uniform_grid(0.0, 20.0, 0.3).dense_output(true)] {
        let want = solve_stiff(&model, method, (0.0, 20.0), x0(), &opts).unwrap();
        let mut run = Run::new_stiff(DynModel::new(&model), method, (0.0, 20.0), x0(), &opts).unwrap();
        let bad = Cell::new(0usize);
        run.observe(|run, _| {
            let (a, b) = run.last_step().unwrap();
            for th in [0.1, 0.5, 0.9] {
                let x = run.interpolate(a + th * (b - a)).unwrap();
                if !x.iter().all(|v| v.is_finite()) {
                    bad.set(bad.get() + 1);
                }
            }
            let _ = run.stats();
            Control::Continue
        });
        run.run_to_end().unwrap();
        let got = run.finish().unwrap();
        assert_eq!(bad.get(), 0);
        assert_eq!(got.t, want.t, "{method:?}");
        assert_eq!(got.x, want.x, "{method:?}");
        assert_eq!(got.events, want.events, "{method:?}");
        assert_eq!(got.ending(), want.ending());
        assert_eq!(got.stats.steps, want.stats.steps);
        for t in [0.7, 3.3, 9.1, 19.9] {
            assert_eq!(got.eval(t), want.eval(t), "{method:?} eval({t})");
        }
    }
}
per_method! { interpolating_observer_changes_nothing }

/// Hand-driven by `next_event` and by `step` with stats read after every
/// step, Rk4 on a grid: the same solution as solve to the bit.
#[test]
fn rk4_hand_driven_is_solve() {
    let model = coulomb();
    let opts = Options::default().fixed_step(1e-2).uniform_grid(0.0, 20.0, 0.1);
    let want = solve(&model, Method::Rk4, (0.0, 20.0), x0(), &opts).unwrap();
    let mut run = Run::new(DynModel::new(&model), Method::Rk4, (0.0, 20.0), x0(), &opts).unwrap();
    loop {
        let a = run.step().unwrap();
        let _ = run.stats();
        if matches!(a, Advance::Ended(_)) {
            break;
        }
    }
    let got = run.finish().unwrap();
    assert_eq!(got.t, want.t);
    assert_eq!(got.x, want.x);
    assert_eq!(got.events, want.events);
    assert_eq!(got.stats, want.stats);
}

/// An observer that stops at an event: the ending is the event's time.
#[test]
fn observer_stops_at_an_event() {
    let model = coulomb();
    let seen = RefCell::new(Vec::new());
    let mut run = Run::new(DynModel::new(&model), Method::Dop853, (0.0, 20.0), x0(), &tight()).unwrap();
    run.observe(|run, a| {
        seen.borrow_mut().push(run.t());
        if matches!(a, Advance::Event { .. }) { Control::Stop } else { Control::Continue }
    });
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::Observer);
    assert!((end.t - PI).abs() < 1e-9);
    let sol = run.finish().unwrap();
    assert_eq!(sol.last().unwrap().0, end.t);
    assert_eq!(sol.events.len(), 1);
}

// ---------------------------------------------------------------- interpolate

#[test]
fn interpolate_edges() {
    // before the first step; NaN; after a terminal event; a model without guards
    let model = line(true, f64::INFINITY);
    let mut run = Run::new(DynModel::new(&model), Method::Dop853, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
    assert!(run.interpolate(0.0).is_none());
    assert!(run.interpolate(f64::NAN).is_none());
    run.run_to_end().unwrap();
    let (a, b) = run.last_step().unwrap();
    assert!((b - 1.0).abs() < 1e-12);
    assert_eq!(run.interpolate(b).unwrap()[0], run.x()[0]);
    let m = 0.5 * (a + b);
    assert!((run.interpolate(m).unwrap()[0] - m).abs() < 1e-12);
    assert!((run.interpolate(a).unwrap()[0] - a).abs() < 1e-12);
    assert!(run.interpolate(f64::NAN).is_none());
    assert!(run.interpolate(crate::common::next_up(b)).is_none());
    let mut run =
        Run::new(DynModel::new(&Drift), Method::Dop853, (0.0, 10.0), SVector::from([0.0, 1.0]), &tight()).unwrap();
    run.step().unwrap();
    let (a, b) = run.last_step().unwrap();
    let m = 0.5 * (a + b);
    assert!((run.interpolate(m).unwrap()[0] - m).abs() < 1e-12);
}

// ---------------------------------------------------------------- errors

/// A model error mid-run with conditions: the same error from every
/// later call, the trajectory kept up to it.
#[test]
fn error_with_conditions_is_kept() {
    let model = line(false, 2.0);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
    run.stop_after_crossings(|_, x| x[0] - 5.0, Direction::Any, 1);
    run.stop_when(|_, x| x[0] > 5.0);
    let e = loop {
        match run.step() {
            Ok(Advance::Ended(end)) => panic!("{end:?}"),
            Ok(_) => {}
            Err(e) => break e,
        }
    };
    assert!(e.t() > 1.9 && e.t() < 10.0, "{e}");
    for _ in 0..3 {
        assert_eq!(run.step().unwrap_err(), e);
        assert_eq!(run.next_event().unwrap_err(), e);
        assert_eq!(run.advance_to(100.0).unwrap_err(), e);
    }
    let Err(filippov::SolveError::Run(inc)) = run.finish() else { panic!() };
    assert_eq!(inc.error, e);
    assert_eq!(inc.solution.last().unwrap().0, e.t());
    assert!(inc.solution.ending().is_none());
}

/// `Run::new` refuses Ros4; `new_stiff` runs it to the closed-form end.
#[test]
fn ros4_through_new_stiff() {
    let model = coulomb();
    let r = Run::new(DynModel::new(&model), Method::Ros4, (0.0, 1.0), x0(), &tight());
    assert!(matches!(r, Err(filippov::SolveError::Setup(filippov::SetupError::NeedsSolveStiff { .. }))));
    let mut run = Run::new_stiff(DynModel::new(&model), Method::Ros4, (0.0, 20.0), x0(), &tight()).unwrap();
    run.stop_after_events(|_| true, 3);
    let end = run.run_to_end().unwrap();
    assert!((end.t - 3.0 * PI).abs() < 1e-6, "{end:?}");
    assert!((run.x()[0] + 0.6).abs() < 1e-6, "{}", run.x()[0]);
}

/// stop_after_events on a record-only observer event inside a step: the
/// run ends at the event's time with the interpolated state there.
#[test]
fn events_condition_inside_a_step() {
    let model = line(false, f64::INFINITY);
    for method in [Method::Dopri5, Method::Dop853] {
        let mut run = Run::new(DynModel::new(&model), method, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
        run.stop_after_events(|_| true, 1);
        let end = run.run_to_end().unwrap();
        assert_eq!(end.reason, StopReason::Events { condition: 0, count: 1 });
        assert!((end.t - 1.0).abs() < 1e-12, "{end:?}");
        assert!((run.x()[0] - 1.0).abs() < 1e-12, "{}", run.x()[0]);
        let sol = run.finish().unwrap();
        assert_eq!(sol.last().unwrap().0, end.t);
        assert_eq!(sol.events.len(), 1);
        assert!(sol.t.iter().all(|&t| t <= end.t));
    }
}

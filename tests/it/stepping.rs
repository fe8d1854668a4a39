//! The stepping API (`Run`): the same run as `solve` whichever way it is
//! driven, interpolation on the last step, stops at a time, stop
//! conditions at closed-form instants, observers, errors kept.
//!
//! Models go through `DynModel` (one engine copy per dimension, as
//! `common::solve` does).

use std::f64::consts::PI;

use crate::common::{osc, solve, solve_stiff};
use filippov::{
    Advance, Control, Direction, DynModel, EventKind, Guard, GuardId, Guards, Method, Mode, Model, Options, Run,
    SetupError, SolveError, StopReason,
};
use filippov_problems::CoulombOscillator;
use nalgebra::{Const, SVector};
use proptest::prelude::*;

pub(crate) type Sv2 = SVector<f64, 2>;

pub(crate) fn tight() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

/// A Coulomb oscillator `x'' = −x − Fc·sgn(x')`, Fc = 0.4, Fs = 0.5, from
/// (3, 0): half-swings about ±Fc of amplitudes 2.6, 1.8, 1.0, 0.2, then
/// stuck at x = −0.2 from t = 4π.
pub(crate) fn coulomb() -> CoulombOscillator {
    CoulombOscillator::new(1.0, 1.0, 0.0, 0.4, 0.5, 0.0)
}

pub(crate) fn x0() -> Sv2 {
    SVector::from([3.0, 0.0])
}

/// `solve`, and a `Run` driven by hand one step at a time, give the same
/// solution to the bit: output, events, counters.
fn same_as_solve(method: Method) {
    let model = coulomb();
    let opts = tight();
    let want = solve_stiff(&model, method, (0.0, 20.0), x0(), &opts).unwrap();
    let mut run = Run::new_stiff(DynModel::new(&model), method, (0.0, 20.0), x0(), &opts).unwrap();
    let (mut steps, mut events) = (0, 0);
    let ending = loop {
        match run.step().unwrap() {
            Advance::Step { events: e, .. } => {
                steps += 1;
                assert!(e.is_empty());
            }
            Advance::Event { t, events: e } => {
                steps += 1;
                events += e.len();
                assert!(run.solution().events[e].iter().all(|ev| ev.t == t));
            }
            Advance::Ended(end) => break end,
            other => panic!("{other:?}"),
        }
    };
    assert_eq!(ending.reason, StopReason::StopTime);
    assert_eq!(ending.t, 20.0);
    let got = run.finish().unwrap();
    assert_eq!(got.t, want.t);
    assert_eq!(got.x, want.x);
    assert_eq!(got.events, want.events);
    assert_eq!(got.stats, want.stats);
    assert_eq!(got.stats.steps, steps, "the last step is reported too");
    assert_eq!(events, want.events.len());
    assert_eq!(got.ending(), want.ending());
}
per_method! { same_as_solve }

/// After the end every call says so, again and again.
#[test]
fn an_ended_run_keeps_saying_so() {
    let model = osc();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 1.0), x0(), &tight()).unwrap();
    let end = run.run_to_end().unwrap();
    for _ in 0..3 {
        assert_eq!(run.step().unwrap(), Advance::Ended(end.clone()));
        assert_eq!(run.next_event().unwrap(), Advance::Ended(end.clone()));
    }
    assert_eq!(run.t(), 1.0);
}

/// `interpolate` answers on the last step only, with the method's accuracy
/// against the closed form (x = 3cos t), exactly at its end.
#[test]
fn interpolation_on_the_last_step_is_the_dense_output() {
    for method in [Method::Dopri5, Method::Dop853] {
        let model = osc(); // ω = 1
        let mut run = Run::new(DynModel::new(&model), method, (0.0, 10.0), x0(), &tight()).unwrap();
        assert!(run.interpolate(0.0).is_none(), "no step yet");
        while let Advance::Step { t, .. } = run.step().unwrap() {
            let (a, b) = run.last_step().unwrap();
            assert_eq!(b, t);
            assert_eq!(run.interpolate(b).unwrap(), *run.x());
            for th in [0.25, 0.5, 0.75] {
                let tm = a + th * (b - a);
                let x = run.interpolate(tm).unwrap();
                // the interpolant is as accurate as the steps (rtol 1e-10)
                assert!((x[0] - 3.0 * tm.cos()).abs() < 1e-8, "{method:?} t = {tm}: {}", x[0]);
            }
            assert!(run.interpolate(b + (b - a)).is_none());
            assert!(run.interpolate(a - (b - a)).is_none());
        }
    }
}

/// After an event the last step ends at the event: the interpolant is the
/// old mode's, exact against the closed form up to the event.
#[test]
fn interpolation_after_an_event_covers_the_step_up_to_it() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dop853, (0.0, 3.5), x0(), &tight()).unwrap();
    let Advance::Event { t, .. } = run.next_event().unwrap() else { panic!("an event") };
    // the first stop of the swing about +Fc: x = 0.4 + 2.6 cos t, at t = π
    assert!((t - PI).abs() < 1e-9, "{t}");
    let (a, b) = run.last_step().unwrap();
    assert_eq!(b, t);
    let tm = 0.5 * (a + b);
    let x = run.interpolate(tm).unwrap();
    assert!((x[0] - (0.4 + 2.6 * tm.cos())).abs() < 1e-9);
    assert!((x[1] + 2.6 * tm.sin()).abs() < 1e-9);
    // the state the run goes on from: on the surface v = 0
    assert_eq!(run.x()[1], 0.0);
    assert!((run.x()[0] + 2.2).abs() < 1e-9);
}

/// `advance_to` lands on its time exactly and the run goes on; the events
/// on the way are reported; the run is the closed form at the pause.
#[test]
fn advance_to_lands_on_its_time_and_goes_on() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    let Advance::Reached { t, events } = run.advance_to(2.0 * PI + 1.0).unwrap() else { panic!() };
    assert_eq!(t, 2.0 * PI + 1.0);
    assert_eq!(run.t(), t);
    assert_eq!(events.len(), 2, "the two velocity zeros at π and 2π");
    // third half-swing: x = 0.4 + 1.0·cos(t − 2π)
    assert!((run.x()[0] - (0.4 + 1.0f64.cos())).abs() < 1e-8, "{}", run.x()[0]);
    // ... and on to the stuck end
    assert!(matches!(run.advance_to(30.0).unwrap(), Advance::Ended(_)));
    let sol = run.finish().unwrap();
    assert_eq!(sol.last().unwrap().0, 20.0);
    assert!((sol.last().unwrap().1[0] + 0.2).abs() < 1e-8);
    // the pause cost at most one shortened step more than solve
    let plain = solve(&model, Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    assert!(sol.stats.steps <= plain.stats.steps + 2, "{} vs {}", sol.stats.steps, plain.stats.steps);
}

/// The stop time moves both ways; an ended run resumes when it is moved
/// later; invalid times are typed errors.
#[test]
fn the_stop_time_moves_and_is_checked() {
    let model = coulomb();
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 2.0), x0(), &tight()).unwrap();
    assert_eq!(run.stop_time(), 2.0);
    let end = run.run_to_end().unwrap();
    assert_eq!((end.t, end.reason), (2.0, StopReason::StopTime));
    run.set_stop_time(3.0 * PI + 0.5).unwrap();
    let end = run.run_to_end().unwrap();
    assert_eq!(end.t, 3.0 * PI + 0.5);
    // fourth half-swing: x = −0.4 − 0.2·cos(t − 3π)
    assert!((run.x()[0] - (-0.4 - 0.2 * 0.5f64.cos())).abs() < 1e-8);
    assert!(matches!(run.set_stop_time(1.0), Err(SetupError::EmptyOrReversedSpan { .. })));
    assert!(matches!(run.set_stop_time(f64::NAN), Err(SetupError::NonFiniteTime { .. })));
    assert!(matches!(run.set_stop_time(f64::INFINITY), Err(SetupError::NonFiniteTime { .. })));
    // an earlier end than the span's
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    run.set_stop_time(1.0).unwrap();
    assert_eq!(run.run_to_end().unwrap().t, 1.0);
    assert_eq!(run.finish().unwrap().last().unwrap().0, 1.0);
}

/// The n-th crossing of a section ends the run at the closed-form instant:
/// x = 0 falling, in the first and third half-swings.
#[test]
fn stop_after_crossings_ends_at_the_closed_form_crossing() {
    let model = coulomb();
    for method in [Method::Dopri5, Method::Dop853] {
        let mut run = Run::new(DynModel::new(&model), method, (0.0, 100.0), x0(), &tight()).unwrap();
        run.stop_after_crossings(|_, x| x[0], Direction::Falling, 2);
        let end = run.run_to_end().unwrap();
        let want = 2.0 * PI + (-0.4f64).acos();
        assert_eq!(end.reason, StopReason::Crossings { condition: 0, count: 2 });
        assert!((end.t - want).abs() < 1e-8, "{method:?}: {} vs {want}", end.t);
        assert_eq!(run.t(), end.t);
        // located on the interpolant: the section is zero there to rounding
        assert!(run.x()[0].abs() < 1e-12, "{}", run.x()[0]);
        let sol = run.finish().unwrap();
        assert_eq!(sol.ending().unwrap().t, end.t);
        assert_eq!(sol.last().unwrap().0, end.t, "the crossing is the last point");
        assert!(sol.t.iter().all(|&t| t <= end.t));
        assert!(sol.events.iter().all(|e| e.t <= end.t));
        assert_eq!(sol.events.len(), 2, "π and 2π");
        assert_eq!(sol.stats.events, 2);
    }
    // rising: only one (the fourth half-swing stays below 0)
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &tight()).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Rising, 2);
    assert_eq!(run.run_to_end().unwrap().reason, StopReason::StopTime);
    // with an output grid the grid points after the crossing go
    let opts = tight().uniform_grid(0.0, 30.0, 0.5);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0(), &opts).unwrap();
    run.stop_after_crossings(|_, x| x[0], Direction::Any, 1);
    let end = run.run_to_end().unwrap();
    let want = (-0.4f64 / 2.6).acos();
    assert!((end.t - want).abs() < 1e-8);
    let sol = run.finish().unwrap();
    assert_eq!(sol.t, vec![0.0, 0.5, 1.0, 1.5]);
}

/// A belt stick–slip cycle (period `2π − 2·atan((Fs − Fc)/vb) + 2(Fs −
/// Fc)/vb`) is detected as periodic after the number of periods asked,
/// with its closed-form period; the run ends at the last compared crossing.
#[test]
fn stop_after_periods_finds_the_belt_cycle() {
    let (fc, fs, vb) = (0.5, 1.0, 0.5);
    let belt = CoulombOscillator::new(1.0, 1.0, 0.0, fc, fs, vb);
    let period = 2.0 * PI - 2.0 * ((fs - fc) / vb).atan() + 2.0 * (fs - fc) / vb;
    for periods in [1, 3] {
        let mut run =
            Run::new(DynModel::new(&belt), Method::Dopri5, (0.0, 1e4), SVector::from([0.0, vb]), &tight()).unwrap();
        run.stop_after_periods(move |_, x| x[0] - fc, Direction::Rising, periods, 1e-7);
        let end = run.run_to_end().unwrap();
        let StopReason::Periodic { condition: 0, period: p } = end.reason else { panic!("{end:?}") };
        assert_eq!(p.crossings, 1);
        assert!((p.period - period).abs() < 1e-7, "{} vs {period}", p.period);
        // the first crossing, at t = Fc/vb, is stuck at belt speed (already
        // on the cycle), the next at 3 + slip time, then one per period: the
        // run ends at crossing number `periods`
        let slip_time = period - 2.0 * (fs - fc) / vb;
        let want = fs / vb + slip_time + (fs - fc) / vb + (periods - 1) as f64 * period;
        assert!((end.t - want).abs() < 1e-6, "{periods}: {} vs {want}", end.t);
        assert!(end.t < 1e3, "the end time need not be guessed");
    }
}

/// The third stick onset ends the run at its time; a predicate ends it at
/// the first step end where it holds.
#[test]
fn stop_after_events_and_predicates() {
    let (fc, fs, vb) = (0.5, 1.0, 0.5);
    let belt = CoulombOscillator::new(1.0, 1.0, 0.0, fc, fs, vb);
    let slip = belt.slip();
    let mut run =
        Run::new(DynModel::new(&belt), Method::Dopri5, (0.0, 1e3), SVector::from([0.0, vb]), &tight()).unwrap();
    // the stick at t0 counts (the condition is added before the first step)
    run.stop_after_events(move |e| e.guard == slip && e.kind == EventKind::StickBegin, 3);
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::Events { condition: 0, count: 3 });
    let sol = run.finish().unwrap();
    let onsets: Vec<f64> = sol.events.iter().filter(|e| e.kind == EventKind::StickBegin).map(|e| e.t).collect();
    assert_eq!(onsets.len(), 3);
    assert_eq!(*onsets.last().unwrap(), end.t);
    assert_eq!(sol.last().unwrap().0, end.t);

    let mut run =
        Run::new(DynModel::new(&belt), Method::Dopri5, (0.0, 1e3), SVector::from([0.0, vb]), &tight()).unwrap();
    run.stop_when(|_, x| x[0] > 0.9); // stuck, carried by the belt to the breakaway at x = Fs = 1
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::Predicate { condition: 0 });
    let sol = run.finish().unwrap();
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, end.t);
    assert!(x[0] > 0.9 && t <= 2.0 + 1e-9, "{t}"); // (stuck, the step may run to the breakaway)
    assert!(sol.x[..sol.x.len() - 1].iter().all(|x| x[0] <= 0.9), "the first step end where it holds");
    // the earliest of two conditions wins, whatever the order they were added
    let mut run =
        Run::new(DynModel::new(&belt), Method::Dopri5, (0.0, 1e3), SVector::from([0.0, vb]), &tight()).unwrap();
    run.stop_after_crossings(|_, x| x[0] - 1.0, Direction::Rising, 5);
    run.stop_after_crossings(|_, x| x[0] - 1.0, Direction::Rising, 2);
    assert_eq!(run.run_to_end().unwrap().reason, StopReason::Crossings { condition: 1, count: 2 });
}

/// Observers see every step (as many as the counters) and every event at
/// its time; one that stops ends the run cleanly.
#[test]
fn observers_see_every_step_and_can_stop() {
    use std::cell::RefCell;
    let model = coulomb();
    let seen = RefCell::new(Vec::new());
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    run.observe(|run, adv| {
        seen.borrow_mut().push((adv.clone(), run.t()));
        Control::Continue
    });
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    let seen = seen.into_inner();
    // every step, the last one included
    assert_eq!(seen.len(), sol.stats.steps);
    let event_times: Vec<f64> =
        seen.iter().filter_map(|(a, t)| matches!(a, Advance::Event { .. }).then_some(*t)).collect();
    let logged: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
    assert_eq!(event_times, logged);

    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 20.0), x0(), &tight()).unwrap();
    run.observe(|run, _| if run.x()[0] < 0.0 { Control::Stop } else { Control::Continue });
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::Observer);
    assert!(run.x()[0] < 0.0 && end.t < PI);
    let sol = run.finish().unwrap();
    assert_eq!(sol.ending().map(|e| e.reason.clone()), Some(StopReason::Observer));
}

/// x' = 1 from 0; a guard x − 1 (terminal or observer); the field turns
/// NaN past x = `nan_at` (never if infinite).
pub(crate) struct Line {
    guards: Guards,
    nan_at: f64,
}

impl Model for Line {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        x[0] - 1.0
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = if x[0] > self.nan_at { f64::NAN } else { 1.0 };
    }
}

pub(crate) fn line(terminal: bool, nan_at: f64) -> Line {
    let mut guards = Guards::new();
    let guard = if terminal { Guard::terminal("one") } else { Guard::observer("one") };
    guards.add(guard.affine(vec![(0, 1.0)]));
    Line { guards, nan_at }
}

/// A terminal event ends the run at its zero: time, state, reason.
#[test]
fn a_terminal_event_ends_the_run_at_its_zero() {
    let model = line(true, f64::INFINITY);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
    let end = run.run_to_end().unwrap();
    assert!(matches!(end.reason, StopReason::Terminal { .. }));
    assert!((end.t - 1.0).abs() < 1e-12 && (run.t() - 1.0).abs() < 1e-12);
    assert!((run.x()[0] - 1.0).abs() < 1e-12);
    let sol = run.finish().unwrap();
    assert_eq!(sol.terminated.map(|(t, _)| t), Some(end.t));
    assert_eq!(sol.ending().unwrap().t, end.t);
}

/// A NaN from the model mid-run: the typed error, again on every later
/// call, and the trajectory up to it in `finish`.
#[test]
fn an_error_is_kept_with_the_trajectory() {
    let model = line(false, 2.0);
    let mut run = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 10.0), SVector::from([0.0]), &tight()).unwrap();
    let e = run.run_to_end().unwrap_err();
    // (the failed trial step starts just before x = 2)
    assert!(e.t() > 1.9 && e.t() < 10.0, "{e}");
    assert_eq!(run.step().unwrap_err(), e);
    assert_eq!(run.error(), Some(&e));
    assert!(run.ending().is_none());
    let Err(SolveError::Run(inc)) = run.finish() else { panic!("an incomplete run") };
    assert_eq!(inc.error, e);
    assert_eq!(inc.solution.last().unwrap().0, e.t(), "up to the step that failed");
    assert_eq!(inc.solution.events.len(), 1, "the observer event at x = 1");
    assert!(inc.solution.ending().is_none());
}

/// Setup: Ros4 needs `new_stiff`; the checks of `solve` run in `new`.
#[test]
fn setup_is_checked_as_solve_checks_it() {
    let (o, c) = (osc(), coulomb());
    let r = Run::new(DynModel::new(&o), Method::Ros4, (0.0, 1.0), x0(), &tight());
    assert!(matches!(r, Err(SolveError::Setup(SetupError::NeedsSolveStiff { .. }))));
    let r = Run::new(DynModel::new(&o), Method::Dopri5, (1.0, 1.0), x0(), &tight());
    assert!(matches!(r, Err(SolveError::Setup(SetupError::EmptyOrReversedSpan { .. }))));
    let r = Run::new(DynModel::new(&o), Method::Dopri5, (0.0, 1.0), SVector::from([f64::NAN, 0.0]), &tight());
    assert!(matches!(r, Err(SolveError::Setup(SetupError::NonFiniteInitialState { .. }))));
    let mut run = Run::new_stiff(DynModel::new(&c), Method::Ros4, (0.0, 20.0), x0(), &tight()).unwrap();
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    assert!((sol.last().unwrap().1[0] + 0.2).abs() < 1e-6);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// Driving by `step`, `next_event` or `advance_to` at random pause
    /// times gives `solve`'s events (same times to the bit when the pauses
    /// fall between events is not promised: a pause shortens a step; the
    /// event times agree to the location tolerance) and the closed-form
    /// stuck end.
    #[test]
    fn any_way_of_driving_gives_the_same_events(
        fc in 0.05f64..0.5, a0 in 1.0f64..5.0, pauses in proptest::collection::vec(0.1f64..30.0, 0..6)
    ) {
        let model = CoulombOscillator::new(1.0, 1.0, 0.0, fc, fc * 1.2, 0.0);
        let opts = tight();
        let x0 = SVector::from([a0, 0.0]);
        let want = solve(&model, Method::Dopri5, (0.0, 30.0), x0, &opts).unwrap();
        let mut by_event = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0, &opts).unwrap();
        while !matches!(by_event.next_event().unwrap(), Advance::Ended(_)) {}
        let by_event = by_event.finish().unwrap();
        prop_assert_eq!(&by_event.events, &want.events);
        prop_assert_eq!(&by_event.t, &want.t);
        let mut paused = Run::new(DynModel::new(&model), Method::Dopri5, (0.0, 30.0), x0, &opts).unwrap();
        let mut pauses = pauses;
        pauses.sort_by(f64::total_cmp);
        for p in pauses {
            let adv = paused.advance_to(p).unwrap();
            if p > paused.solution().t[0] {
                prop_assert!(matches!(adv, Advance::Reached { t, .. } if t == p), "{:?} at {}", adv, p);
            }
        }
        paused.run_to_end().unwrap();
        let paused = paused.finish().unwrap();
        prop_assert_eq!(paused.events.len(), want.events.len());
        for (a, b) in paused.events.iter().zip(&want.events) {
            prop_assert_eq!(a.kind, b.kind);
            prop_assert!((a.t - b.t).abs() < 1e-8, "{} vs {}", a.t, b.t);
        }
        let (xe, xw) = (paused.last().unwrap().1, want.last().unwrap().1);
        prop_assert!((xe[0] - xw[0]).abs() < 1e-8);
    }
}

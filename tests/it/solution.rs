//! The solution: output grids, evaluation, event records, run-time-sized
//! states, evaluation counts.

use crate::common::solve;
use filippov::{EventKind, EventStates, Guard, Method, Mode, Model, Options, SetupError, Side, SolveError};
use filippov_problems::{FrictionChain, Oscillator, OscillatorBank, SlidingModeController};
use nalgebra::{Const, DVector, SVector};

#[test]
fn uniform_grid_is_t0_plus_multiples_of_dt_and_always_t_end() {
    let g = |t0, t1, dt| Options::default().uniform_grid(t0, t1, dt).get_grid().unwrap().to_vec();
    assert_eq!(g(0.0, 20.0, 7.0), [0.0, 7.0, 14.0, 20.0]);
    assert_eq!(g(0.0, 20.0, 100.0), [0.0, 20.0]);
    assert_eq!(g(0.0, 1.0, 0.25), [0.0, 0.25, 0.5, 0.75, 1.0]);
    assert_eq!(g(0.0, 0.3, 0.1), [0.0, 0.1, 0.2, 0.3], "no second point next to t_end");
    assert_eq!(g(0.0, 20.0, 0.5).len(), 41);
    assert_eq!(g(1.0, 1.0, 0.5), [1.0]);
    // and a run on it ends at t_end
    let opts = Options::default().uniform_grid(0.0, 20.0, 7.0);
    let sol = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 20.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    assert_eq!(sol.t, [0.0, 7.0, 14.0, 20.0]);
}

#[test]
fn unreasonable_uniform_grids_are_invalid_grid_errors_with_their_size() {
    let run = |opts: &Options| {
        match solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), opts) {
            // a setup error: no trajectory at all
            Err(SolveError::Setup(e)) => e,
            other => panic!("expected a setup error: {other:?}"),
        }
    };
    for (t0, t1, dt, points) in [
        (0.0, 1.0, 1e-300, Some(1e300)),
        (0.0, 1e308, 3.0, Some(1e308 / 3.0)),
        (0.0, 10.0, 1e-12, Some(1e13)),
        (-1e308, 1e308, 1.0, Some(f64::INFINITY)),
        (0.0, 1.0, 0.0, None),
        (0.0, 1.0, -0.1, None),
        (0.0, 1.0, f64::NAN, None),
        (0.0, 1.0, f64::INFINITY, None),
        (0.0, f64::NAN, 0.1, None),
        (1e308, -1e308, 1.0, Some(f64::INFINITY)),
    ] {
        let opts = Options::default().uniform_grid(t0, t1, dt);
        assert!(opts.get_grid().is_none(), "{dt}: nothing allocated");
        let e = run(&opts);
        let SetupError::InvalidGrid { points: p, .. } = &e else { panic!("{dt}: {e:?}") };
        match (points, p) {
            (Some(want), Some(got)) => {
                assert!(got / want > 0.999 && got / want < 1.001 || (want.is_infinite() && got.is_infinite()))
            }
            (None, None) => {}
            _ => panic!("{t0} {t1} {dt}: points {p:?}"),
        }
        assert!(Options::default().try_uniform_grid(t0, t1, dt).is_err());
        // one line, and compact numbers
        let msg = e.to_string();
        assert!(!msg.contains('\n') && msg.len() < 200, "{msg}");
    }
    // a later valid grid replaces the kept error
    let opts = Options::default().uniform_grid(0.0, 1.0, 0.0).uniform_grid(0.0, 1.0, 0.5);
    assert!(opts.grid_error().is_none());
}

#[test]
fn a_grid_whose_states_would_not_fit_is_refused_before_the_run() {
    // 2^19 components on 600 points: 3.1e8 numbers > MAX_STORED_VALUES
    let bank = OscillatorBank { n: 1 << 18 };
    let opts = Options::default().uniform_grid(0.0, 1.0, 1.0 / 599.0);
    assert_eq!(opts.get_grid().unwrap().len(), 600);
    let r = solve(bank, Method::Dopri5, (0.0, 1.0), DVector::zeros(1 << 19), &opts);
    // a setup error: before the run, no trajectory
    let Err(SolveError::Setup(e)) = r else { panic!("expected a setup error") };
    assert!(matches!(e, SetupError::InvalidGrid { points: Some(p), .. } if p == 600.0), "{e:?}");
}

/// x' = 1 from 0 with a terminal guard at x = 0.5.
struct Ramp;

impl Model for Ramp {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, _mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::terminal("half").affine(vec![(0, 1.0)])].into_iter().collect()
    }
    fn guard(&self, _i: filippov::GuardId, _t: f64, x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        x[0] - 0.5
    }
}

#[test]
fn eval_stops_at_the_last_time_reached_and_works_without_grid_points() {
    let opts = Options::default().dense_output(true).max_step(0.3);
    let sol = solve(Ramp, Method::Dopri5, (0.0, 1.0), SVector::from([0.0]), &opts).unwrap();
    let (t_term, _) = sol.terminated.unwrap();
    assert!((t_term - 0.5).abs() < 1e-12);
    assert!((sol.eval(0.4).unwrap()[0] - 0.4).abs() < 1e-12);
    assert!(sol.eval(t_term).is_some());
    assert!(sol.eval(0.9).is_none(), "no extrapolation past the terminal event");
    assert!(sol.eval(t_term + 1e-9).is_none());
    // an empty grid with dense output on: eval still answers
    let opts = Options::default().dense_output(true).grid(vec![]);
    let sol = solve(Oscillator { omega: 1.0 }, Method::Dop853, (0.0, 2.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    assert!(sol.is_empty());
    let x = sol.eval(1.0).expect("dense output without output points");
    assert!((x[0] - 1f64.cos()).abs() < 1e-5);
    assert!(sol.eval(2.5).is_none());
}

#[test]
fn event_records_hold_the_guard_sides_and_the_state_only_when_kept() {
    // a small model keeps the state by default
    let sol = solve(
        SlidingModeController::new(1.0, 1.0),
        Method::Dopri5,
        (0.0, 3.0),
        SVector::from([1.0, 0.0]),
        &Options::default(),
    )
    .unwrap();
    let e = &sol.events[0];
    assert_eq!((e.kind, e.side_before, e.side_after), (EventKind::SlideBegin, Side::Plus, Side::Sliding));
    assert_eq!(e.x.len(), 2);
    let never = Options::default().event_states(EventStates::Never);
    let sol =
        solve(SlidingModeController::new(1.0, 1.0), Method::Dopri5, (0.0, 3.0), SVector::from([1.0, 0.0]), &never)
            .unwrap();
    assert!(sol.events[0].x.is_empty());
    let mut csv = Vec::new();
    sol.write_events_csv_to(&mut csv).unwrap();
    assert!(String::from_utf8(csv).unwrap().starts_with("t,guard,kind,name,side_before,side_after\n"));

    // a chain of 40 blocks (80 components > AUTO_EVENT_STATE_MAX) does not
    let chain = FrictionChain::new(40, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(40, 0.2, 0.0);
    let opts = Options::default().rtol(1e-8).atol(1e-10);
    let sol = solve(&chain, Method::Dopri5, (0.0, 5.0), x0.clone(), &opts).unwrap();
    assert!(sol.events.len() > 40);
    assert!(sol.events.iter().all(|e| e.x.is_empty()));
    // each record is a few dozen bytes, independent of the model size
    assert!(std::mem::size_of::<filippov::Event>() <= 64);
    let all = solve(&chain, Method::Dopri5, (0.0, 5.0), x0, &opts.event_states(EventStates::Always)).unwrap();
    assert_eq!(all.events.len(), sol.events.len());
    assert!(all.events.iter().all(|e| e.x.len() == 80));
    for (a, b) in all.events.iter().zip(&sol.events) {
        assert_eq!(
            (a.t, a.guard.index(), a.kind, a.side_before, a.side_after),
            (b.t, b.guard.index(), b.kind, b.side_before, b.side_after)
        );
        // after t0 an event changes its guard's side (a start on the
        // surface is logged as slide_begin at t0 with both sides `s`)
        assert!(a.side_before != a.side_after || a.t == 0.0, "{a:?}");
    }
    let mut csv = Vec::new();
    all.write_events_csv_to(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    assert!(text.lines().next().unwrap().ends_with(",x39,v39"));
}

#[test]
fn without_grid_every_accepted_step_is_recorded() {
    let model = Oscillator { omega: 1.0 };
    let sol = solve(&model, Method::Dop853, (0.0, 5.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
    assert_eq!(sol.len(), sol.stats.steps + 1);
    assert_eq!(sol.t[0], 0.0);
    assert_eq!(*sol.t.last().unwrap(), 5.0);
    assert!(sol.t.windows(2).all(|w| w[1] > w[0]));
    // no dense output was needed: DOP853 spends exactly 12 evaluations per
    // accepted step, 11 per rejected one, plus 2 to start (f0 and the
    // starting-step probe)
    let s = sol.stats;
    assert_eq!(s.dense_evals, 0);
    assert_eq!(s.rhs_evals, 2 + 12 * s.steps + 11 * s.rejected);
}

#[test]
fn dopri5_evaluation_count_is_fsal() {
    let model = Oscillator { omega: 1.0 };
    let opts = Options::default().uniform_grid(0.0, 5.0, 0.01);
    let sol = solve(&model, Method::Dopri5, (0.0, 5.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    let s = sol.stats;
    assert_eq!(s.rhs_evals, 2 + 6 * (s.steps + s.rejected));
    assert_eq!(sol.len(), 501);
}

#[test]
fn dynamic_and_static_states_agree() {
    // The same oscillators, as one Dyn state and as separate SVector runs.
    let bank = OscillatorBank { n: 4 };
    let mut x0 = DVector::zeros(8);
    for i in 0..4 {
        x0[2 * i] = 1.0 + i as f64;
    }
    let opts = Options::default().rtol(1e-10).atol(1e-12).uniform_grid(0.0, 3.0, 0.1);
    let dyn_sol = solve(bank, Method::Dop853, (0.0, 3.0), x0, &opts).unwrap();
    assert_eq!(dyn_sol.names[..2], ["x0", "v0"]);
    for i in 0..4 {
        let w = bank.omega(i);
        let model = Oscillator { omega: w };
        for (t, x) in dyn_sol.t.iter().zip(&dyn_sol.x) {
            let exact = model.exact(*t, 1.0 + i as f64, 0.0);
            assert!((x[2 * i] - exact[0]).abs() < 1e-8, "block {i} at t = {t}");
        }
    }
}

#[test]
fn grid_point_at_t0_and_repeated_points() {
    let model = Oscillator { omega: 1.0 };
    let opts = Options::default().grid(vec![0.0, 0.0, 0.3, 0.3, 1.0]);
    let sol = solve(&model, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    assert_eq!(sol.t, vec![0.0, 0.0, 0.3, 0.3, 1.0]);
    assert_eq!(sol.x[0], SVector::from([1.0, 0.0]));
    assert_eq!(sol.x[2], sol.x[3]);
}

/// The stick–slip cycle of a block on a belt (m = k = 1, no damping,
/// kinetic Fc, static Fs, belt speed vb), started stuck at x = 0, in closed
/// form: it sticks until the spring force reaches Fs (x = Fs, at Fs/vb),
/// slips for `2π − 2·atan((Fs − Fc)/vb)`, re-sticks at x = 2Fc − Fs and
/// sticks for `2(Fs − Fc)/vb`. The analysis calls find exactly this cycle
/// from the event log (stick intervals, stick onsets, the period) and from
/// closures on the dense output (the same answers as a regularized run
/// would be asked for): to the run's accuracy, here rtol 1e-10 over seven
/// periods (the test allows 1e-7).
#[test]
fn stick_intervals_sections_and_period_of_a_belt_cycle_are_the_closed_form() {
    use filippov::{Direction, detect_period, fraction_of};
    let (fc, fs, vb) = (0.5, 1.0, 0.5);
    let belt = filippov_problems::CoulombOscillator::new(1.0, 1.0, 0.0, fc, fs, vb);
    let slip_time = 2.0 * std::f64::consts::PI - 2.0 * ((fs - fc) / vb).atan();
    let stick_time = 2.0 * (fs - fc) / vb;
    let period = slip_time + stick_time;
    let t_end = 7.0 * period;
    let opts = Options::default().rtol(1e-10).atol(1e-12).dense_output(true);
    let sol = solve(&belt, Method::Dopri5, (0.0, t_end), SVector::from([0.0, vb]), &opts).unwrap();

    // stick intervals: [0, Fs/vb], then [Fs/vb + slip + (k−1)·T, … + stick]
    let sticks = sol.sliding_intervals(belt.slip());
    let first_slip = fs / vb;
    let mut exact = vec![(0.0, first_slip)];
    let mut s = first_slip + slip_time;
    while s < t_end {
        exact.push((s, (s + stick_time).min(t_end)));
        s += period;
    }
    assert_eq!(sticks.len(), exact.len(), "{sticks:?}");
    for (got, want) in sticks.iter().zip(&exact) {
        assert!((got.0 - want.0).abs() < 1e-7 && (got.1 - want.1).abs() < 1e-7, "{got:?} vs {want:?}");
    }
    // the stuck fraction over whole periods after the first stick
    let window = (first_slip, first_slip + 6.0 * period);
    assert!((fraction_of(&sticks, window) - stick_time / period).abs() < 1e-7);
    // a threshold on the relative velocity gives the same intervals on the
    // exact run (stuck: relative velocity exactly 0)
    let below = sol.intervals_below(|_, x| x[1] - vb, 1e-9);
    assert_eq!(below.len(), exact.len(), "{below:?}");
    for (got, want) in below.iter().zip(&exact) {
        assert!((got.0 - want.0).abs() < 1e-6 && (got.1 - want.1).abs() < 1e-6, "{got:?} vs {want:?}");
    }
    // a section on the state: x = Fc rising, one stick after its start
    // (x climbs with the belt from 2Fc − Fs); slip crosses it falling
    let up = sol.section(|_, x| x[0] - fc, Direction::Rising);
    assert!((up[0].t - (fc / vb)).abs() < 1e-7, "{:?}", up[0].t);
    for (k, c) in up.iter().enumerate().skip(1) {
        let want = first_slip + slip_time + (k - 1) as f64 * period + (fs - fc) / vb;
        assert!((c.t - want).abs() < 1e-7 && (c.x[0] - fc).abs() < 1e-12 && (c.x[1] - vb).abs() < 1e-9);
    }
    let p = detect_period(&up, 1e-7).expect("a periodic return map");
    assert_eq!(p.crossings, 1);
    assert!((p.period - period).abs() < 1e-7, "{} vs {period}", p.period);
    // the same period from the exact stick onsets
    let onsets = sol.section_at_events(belt.slip(), |e| e.kind == EventKind::StickBegin);
    assert_eq!(onsets.len(), exact.len());
    let q = detect_period(&onsets[1..], 1e-7).expect("periodic onsets");
    assert!((q.period - period).abs() < 1e-7 && q.crossings == 1);
    // one period's events: one slip (stick_end) and one stick (stick_begin)
    let kinds: Vec<EventKind> = sol.events.iter().filter(|e| e.t >= q.start && e.t < q.end).map(|e| e.kind).collect();
    assert_eq!(kinds, [EventKind::StickBegin, EventKind::StickEnd]);
}

/// Two runs compared on a common grid: the largest difference per
/// component, and none where a run has no value.
#[test]
fn max_difference_of_two_runs_on_a_common_grid() {
    let opts = |rtol: f64| Options::default().rtol(rtol).atol(rtol * 1e-2).dense_output(true);
    let run = |rtol| {
        solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 10.0), SVector::from([1.0, 0.0]), &opts(rtol)).unwrap()
    };
    let (coarse, fine) = (run(1e-4), run(1e-12));
    let grid: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
    let d = coarse.max_difference(&fine, &grid).unwrap();
    // the exact solution is (cos t, −sin t): the fine run is exact to ~1e-11
    let worst_exact = grid.iter().map(|&t| (coarse.eval(t).unwrap()[0] - t.cos()).abs()).fold(0.0, f64::max);
    assert!((d[0] - worst_exact).abs() < 1e-9 && d[0] > 1e-8 && d[0] < 1e-2, "{d:?} vs {worst_exact}");
    assert!(coarse.max_difference(&fine, &[11.0]).is_none(), "beyond the run");
}

/// Edges of the analysis calls found from outside: a start exactly at the
/// threshold, an output grid that ends before the run (or is empty), event
/// states without output points, NaN in a section state.
#[test]
fn analysis_at_its_edges_grid_shorter_than_the_run_threshold_at_t0_nan() {
    use filippov::{Crossing, EventKind, detect_period};
    // |cos t| < 1 except at kπ: one interval over the whole run, although
    // |g(t0)| equals the threshold
    let o = Options::default().rtol(1e-12).atol(1e-14).dense_output(true);
    let s = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 10.0), SVector::from([1.0, 0.0]), &o).unwrap();
    let iv = s.intervals_below(|_, x| x[0], 1.0);
    assert_eq!(iv.len(), 1, "{iv:?}");
    assert!(iv[0].0 == 0.0 && iv[0].1 == 10.0, "{iv:?}");
    // a belt whose last stick (from 44.513) is open at t_end = 47: closed at
    // 47 whatever the grid
    let belt = filippov_problems::CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, 0.2);
    let tight = Options::default().rtol(1e-12).atol(1e-14);
    let all = solve(&belt, Method::Dopri5, (0.0, 47.0), SVector::from([0.0, 0.2]), &tight).unwrap();
    let want = all.sliding_intervals(belt.slip());
    assert_eq!(want.last().map(|iv| iv.1), Some(47.0), "{want:?}");
    for grid in [(0..=20).map(f64::from).collect::<Vec<_>>(), Vec::new()] {
        let sol =
            solve(&belt, Method::Dopri5, (0.0, 47.0), SVector::from([0.0, 0.2]), &tight.clone().grid(grid)).unwrap();
        assert_eq!(sol.sliding_intervals(belt.slip()), want, "grid of {} points", sol.len());
        let onsets = sol.section_at_events(belt.slip(), |e| e.kind == EventKind::StickBegin);
        assert_eq!(onsets.len(), want.len(), "onsets from the events' own states");
    }
    // a NaN component never returns
    let pts: Vec<Crossing<Const<2>>> =
        (0..6).map(|k| Crossing { t: f64::from(k), x: SVector::from([f64::from(k), f64::NAN]) }).collect();
    assert!(detect_period(&pts, 1e-3).is_none());
}

//! Resets, impacts and Zeno accumulation against their closed forms.

use filippov::{EventKind, Method, Options, Side};
use filippov_problems::{BouncingBall, TableBall};
use nalgebra::SVector;

use crate::common::solve;

fn opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

#[test]
fn bouncing_ball_impacts_and_zeno_time_are_exact() {
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = BouncingBall::new(g, e);
    for method in [Method::Dopri5, Method::Dop853, Method::Rk4] {
        let o = if method == Method::Rk4 { opts().fixed_step(1e-3) } else { opts() };
        let sol = solve(&ball, method, (0.0, 10.0), SVector::from([h0, 0.0]), &o).unwrap();
        let resets: Vec<f64> = sol.events.iter().filter(|ev| ev.kind == EventKind::Reset).map(|ev| ev.t).collect();
        let exact = ball.impact_times(h0, resets.len());
        for (k, (t, te)) in resets.iter().zip(&exact).enumerate() {
            assert!((t - te).abs() < 1e-9, "{method:?} impact {k}: {t} vs {te}");
        }
        let zeno: Vec<_> = sol.events.iter().filter(|ev| ev.kind == EventKind::Zeno).collect();
        assert_eq!(zeno.len(), 1, "{method:?}: {:?}", sol.events);
        assert!(
            (zeno[0].t - ball.zeno_time(h0)).abs() < 1e-9,
            "{method:?} zeno {} vs {}",
            zeno[0].t,
            ball.zeno_time(h0)
        );
        assert!(resets.len() <= 60);
        assert_eq!(zeno[0].side_after, Side::Contact);
        let (t_end, x) = sol.last().unwrap();
        assert_eq!(t_end, 10.0);
        assert_eq!((x[0], x[1]), (0.0, 0.0), "{method:?}: at rest");
        eprintln!(
            "{method:?}: {} impacts before the jump, zeno error {:e}",
            resets.len(),
            zeno[0].t - ball.zeno_time(h0)
        );
    }
}

#[test]
fn ball_on_a_table_lifts_off_when_the_table_reaches_minus_g() {
    let ball = TableBall::new(9.81, 0.5, 1.0, 2.0);
    let sol = solve(&ball, Method::Dopri5, (0.0, 8.0), SVector::from([0.0, 0.0]), &opts()).unwrap();
    assert_eq!(sol.events[0].kind, EventKind::ContactBegin);
    let lift = sol.events.iter().find(|ev| ev.kind == EventKind::LiftOff).expect("lift-off");
    let exact = ball.lift_off_time();
    assert!((lift.t - exact).abs() <= 8.0 * f64::EPSILON * exact, "{} vs {exact}", lift.t);
    // in the air after it: the gap grows
    let (_, x) = sol.last().unwrap();
    assert!(x[0] > 0.0);
}

#[test]
fn plastic_impact_closes_the_contact_at_once() {
    let ball = BouncingBall::new(9.81, 0.0);
    let sol = solve(&ball, Method::Dopri5, (0.0, 2.0), SVector::from([2.0, 0.0]), &opts()).unwrap();
    let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
    assert_eq!(kinds, [EventKind::Reset, EventKind::ContactBegin], "{:?}", sol.events);
    let t1 = (4.0f64 / 9.81).sqrt();
    assert!((sol.events[0].t - t1).abs() < 1e-12);
    assert_eq!(sol.last().unwrap().1.as_slice(), &[0.0, 0.0]);
}

#[test]
fn both_sides_of_an_impact_are_in_the_output_in_order() {
    let ball = BouncingBall::new(9.81, 0.5);
    let sol = solve(&ball, Method::Dopri5, (0.0, 1.0), SVector::from([2.0, 0.0]), &opts()).unwrap();
    let t1 = (4.0f64 / 9.81).sqrt();
    let k = sol.t.iter().position(|&t| (t - t1).abs() < 1e-12).unwrap();
    assert_eq!(sol.t[k], sol.t[k + 1]);
    let (v_minus, v_plus) = (sol.x[k][1], sol.x[k + 1][1]);
    assert!((v_minus + 9.81 * t1).abs() < 1e-9 && (v_plus + 0.5 * v_minus).abs() < 1e-15, "{v_minus} {v_plus}");
    let ev = &sol.events[0];
    assert_eq!(ev.x[1], v_minus);
    assert_eq!(ev.x_after()[1], v_plus);
}

#[test]
fn a_grid_over_the_zeno_jump_reads_the_rest_state_and_events_can_be_saved() {
    let ball = BouncingBall::new(9.81, 0.7);
    let grid: Vec<f64> = (0..=100).map(|k| 0.05 * f64::from(k)).collect();
    let o = opts().grid(grid.clone());
    let sol = solve(&ball, Method::Dopri5, (0.0, 5.0), SVector::from([2.0, 0.0]), &o).unwrap();
    assert_eq!(sol.t, grid);
    let tz = ball.zeno_time(2.0);
    for (t, x) in sol.t.iter().zip(&sol.x) {
        if *t > tz {
            assert_eq!(x.as_slice(), &[0.0, 0.0]);
        }
        assert!(x[0] >= -1e-12, "below the floor at {t}: {x:?}");
    }
    let saved =
        solve(&ball, Method::Dopri5, (0.0, 5.0), SVector::from([2.0, 0.0]), &o.clone().save_events(true)).unwrap();
    assert!(saved.t.windows(2).all(|w| w[0] <= w[1]));
    let t1 = (4.0f64 / 9.81).sqrt();
    let k = saved.t.iter().position(|&t| t == saved.events[0].t).unwrap();
    assert!((saved.t[k] - t1).abs() < 1e-12 && saved.t[k + 1] == saved.t[k] && saved.x[k + 1][1] > 0.0);
}

#[test]
fn a_ball_on_a_vibrating_table_bounces_rests_and_lifts_off_again() {
    use filippov::{Direction, Guard, Guards, ModelFn};
    // table x_T = A cos(ωt), A ω² = 1.5 g: in the table's frame y'' = −g + A ω² cos(ωt)
    let (g, w, e) = (9.81, 10.0, 0.3);
    let amp = 1.5 * g / (w * w);
    let mut guards = Guards::new();
    let table = guards.add(
        Guard::reset("table")
            .affine(vec![(0, 1.0)])
            .direction(Direction::Falling)
            .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
    );
    let model = ModelFn::new(move |t, x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -g + amp * w * w * (w * t).cos();
    })
    .declare(guards)
    .guard_fn(|_, _, x, _| x[0])
    .reset_fn(move |_, _, x, _, _| x[1] *= -e);
    let sol = solve(&model, Method::Dopri5, (0.0, 20.0), SVector::from([0.0, 0.0]), &opts()).unwrap();
    let count = |k: EventKind| sol.events.iter().filter(|ev| ev.kind == k).count();
    eprintln!(
        "resets {} zeno {} lift-offs {} contact {} events {}",
        count(EventKind::Reset),
        count(EventKind::Zeno),
        count(EventKind::LiftOff),
        count(EventKind::ContactBegin),
        sol.events.len()
    );
    assert!(count(EventKind::LiftOff) >= 2 && count(EventKind::Reset) > 2);
    // every lift-off where the table's acceleration passes −g downward:
    // −A ω² cos(ωt) = −g
    for ev in sol.events.iter().filter(|ev| ev.kind == EventKind::LiftOff) {
        let a = -amp * w * w * (w * ev.t).cos();
        assert!((a + g).abs() < 1e-6 * g, "lift-off at {} with table acceleration {a}", ev.t);
        assert_eq!(ev.guard, table);
    }
    for (t, x) in sol.t.iter().zip(&sol.x) {
        assert!(x[0] >= -1e-9, "below the table at {t}: {x:?}");
    }
}

#[test]
fn a_non_affine_reset_guard_in_both_directions_fires_once_per_impact() {
    use filippov::{Guard, Guards, ModelFn};
    // the floor as h = x + x³ (not declared affine), any direction: a value
    // of rounding size on the wrong side after the bounce must not fire the
    // reset again (which would send the ball through the floor)
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = BouncingBall::new(g, e);
    let mut guards = Guards::new();
    guards.add(Guard::reset("floor"));
    let model = ModelFn::new(move |_t, x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -g;
    })
    .declare(guards)
    .guard_fn(|_, _, x, _| x[0] + x[0].powi(3))
    .reset_fn(move |_, _, x, _, _| x[1] *= -e);
    for method in [Method::Dopri5, Method::Dop853] {
        let sol = solve(&model, method, (0.0, 3.0), SVector::from([h0, 0.0]), &opts()).unwrap();
        let resets: Vec<f64> = sol.events.iter().filter(|ev| ev.kind == EventKind::Reset).map(|ev| ev.t).collect();
        let exact: Vec<f64> = ball.impact_times(h0, 40).into_iter().filter(|&t| t < 3.0).collect();
        assert_eq!(resets.len(), exact.len(), "{method:?}: {resets:?}");
        for (t, te) in resets.iter().zip(&exact) {
            assert!((t - te).abs() < 1e-8, "{method:?}: {t} vs {te}");
        }
        assert!(sol.x.iter().all(|x| x[0] > -1e-9), "{method:?}: through the floor");
    }
}

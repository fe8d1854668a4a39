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

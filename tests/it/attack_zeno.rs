//! A hostile outside tester's attacks on the Zeno continuation (the
//! contact closed at the last impact `t_k`, the run going on from there,
//! the `zeno` record logged at `t∞`). Every expected answer is a closed
//! form: ballistic flights (`t₁ = √(2h/g)`, `t∞ = t₁(1+e)/(1−e)`) and a
//! clock component `y' = 1` (`y = t`, integrated exactly by every
//! Runge–Kutta method). A test marked `#[ignore = "defect: ..."]` fails on
//! the engine as it is: it is the reproduction of that defect.

use filippov::{Advance, Direction, EventKind, Guard, Guards, Method, Mode, Model, ModelFn, Options, Run, StopReason};
use nalgebra::{Const, SVector};

use crate::common::solve;

const G: f64 = 9.81;
/// Drop height and restitution of every test: `t₁ = √(4/g)`, impacts at
/// `t_n = t₁(3 − 2·0.5^{n−1})`, `t∞ = 3t₁ ≈ 1.9158`.
const H: f64 = 2.0;
const E: f64 = 0.5;

fn opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

fn t1() -> f64 {
    (2.0 * H / G).sqrt()
}

fn t_inf() -> f64 {
    t1() * (1.0 + E) / (1.0 - E)
}

/// A time inside `(t_k, t∞)` for any jump after at most 6 impacts
/// (`t∞ − t₆ = t₁/16`): `t∞ − t₁/40`.
fn inside() -> f64 {
    t_inf() - t1() / 40.0
}

fn of(events: &[filippov::Event], kind: EventKind) -> Vec<f64> {
    events.iter().filter(|e| e.kind == kind).map(|e| e.t).collect()
}

fn in_time_order(events: &[filippov::Event]) -> bool {
    events.windows(2).all(|w| w[0].t <= w[1].t)
}

/// Ball `[x, v]` on a unilateral floor plus a clock `y' = 1`; an optional
/// second guard `y − c` of the given kind (rising).
fn ball_and_clock(extra: Option<Guard>, c: f64) -> impl Model<N = Const<3>> {
    let mut guards = Guards::new();
    let floor = guards.add(
        Guard::reset("floor")
            .affine(vec![(0, 1.0)])
            .direction(Direction::Falling)
            .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
    );
    if let Some(g) = extra {
        guards.add(g.affine(vec![(2, 1.0)]));
    }
    ModelFn::new(|_t, x: &SVector<f64, 3>, _m: &Mode, dx: &mut SVector<f64, 3>| {
        dx[0] = x[1];
        dx[1] = -G;
        dx[2] = 1.0;
    })
    .declare(guards)
    .guard_fn(move |id, _, x, _| if id == floor { x[0] } else { x[2] - c })
    .reset_fn(move |id, _, x, _, _| {
        if id == floor {
            x[1] *= -E;
        }
    })
}

fn x0() -> SVector<f64, 3> {
    SVector::from([H, 0.0, 0.0])
}

/// The log is in time order, the zeno record is logged once at
/// `t∞ = 3t₁` (to rounding of a few flights: 1e-12), no record is logged
/// twice (same kind, guard and time), the last reset is before `inside()`
/// (so the later attacks do hit `(t_k, t∞)`), and the end state is at rest.
#[test]
fn zeno_record_once_at_the_exact_limit_and_the_log_in_order() {
    let model = ball_and_clock(None, 0.0);
    for method in [Method::Dopri5, Method::Dop853, Method::Rk4] {
        // RK4 needs a fixed step; the flights are quadratics, exact for it too
        let o = if method == Method::Rk4 { opts().fixed_step(1e-3) } else { opts() };
        let sol = solve(&model, method, (0.0, 3.0), x0(), &o).unwrap();
        assert!(in_time_order(&sol.events), "{method:?}: {:?}", sol.events);
        let z = of(&sol.events, EventKind::Zeno);
        assert_eq!(z.len(), 1, "{method:?}: {:?}", sol.events);
        assert!((z[0] - t_inf()).abs() < 1e-12, "{method:?}: zeno at {} vs {}", z[0], t_inf());
        let resets = of(&sol.events, EventKind::Reset);
        assert!(*resets.last().unwrap() < inside(), "{method:?}: last reset {resets:?}");
        for (i, a) in sol.events.iter().enumerate() {
            for b in &sol.events[i + 1..] {
                assert!(!(a.kind == b.kind && a.guard == b.guard && a.t == b.t), "{method:?}: twice: {a:?}");
            }
        }
        let (t, x) = sol.last().unwrap();
        assert_eq!((t, x[0], x[1]), (3.0, 0.0, 0.0), "{method:?}");
        assert!((x[2] - 3.0).abs() < 1e-12, "{method:?}: y = {}", x[2]);
    }
}

/// docs/guarantees.md "Zeno": the `zeno` record is the contact's begin (its
/// side after is `Contact`), logged once at `t∞`; no separate
/// `contact_begin` record (found by this attack: the doc promised one).
#[test]
fn the_zeno_record_is_the_contact_begin_at_the_limit() {
    let model = ball_and_clock(None, 0.0);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    assert!(of(&sol.events, EventKind::ContactBegin).is_empty(), "{:?}", sol.events);
    let zeno: Vec<_> = sol.events.iter().filter(|e| e.kind == EventKind::Zeno).collect();
    assert_eq!(zeno.len(), 1, "{:?}", sol.events);
    assert_eq!(zeno[0].side_after, filippov::Side::Contact);
    assert!((zeno[0].t - t_inf()).abs() < 1e-12, "zeno at {}", zeno[0].t);
}

/// A terminal guard `y = c` with `c` inside `(t_k, t∞)` ends the run at
/// `c` exactly (y = t: the crossing is at t = c, located to a few ulp),
/// the ball at rest (the contact closed since t_k), y = c. The zeno
/// record: the run never reached t∞, so it is either absent or logged at
/// the end `c` (not at t∞, which is after the end of the run).
#[test]
fn a_terminal_guard_inside_the_zeno_interval_ends_the_run_at_its_time() {
    let c = inside();
    let model = ball_and_clock(Some(Guard::terminal("stop").direction(Direction::Rising)), c);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    assert!(in_time_order(&sol.events), "{:?}", sol.events);
    let term = of(&sol.events, EventKind::Terminal);
    assert_eq!(term.len(), 1, "{:?}", sol.events);
    assert!((term[0] - c).abs() < 1e-12, "terminal at {} vs {c}", term[0]);
    let (t, x) = sol.last().unwrap();
    assert!((t - c).abs() < 1e-12, "ended at {t}");
    assert_eq!((x[0], x[1]), (0.0, 0.0), "ball at the end {x:?}");
    assert!((x[2] - c).abs() < 1e-12);
    for z in of(&sol.events, EventKind::Zeno) {
        assert!(z <= t, "zeno record at {z} after the run's end {t}: {:?}", sol.events);
    }
    assert!(sol.events.iter().all(|e| e.t <= t), "records after the end: {:?}", sol.events);
}

/// What the engine does on a terminal end inside `(t_k, t∞)` (above): the
/// ball is at rest at the end (the contact closed at t_k, the output jumps
/// there, t_k repeated), but no zeno record is logged at all: the log is 4
/// resets and the terminal, and nothing explains the jump of the ball's
/// state at t_k (a lift-off or a modify before t∞ log the zeno record at
/// their time; an end of the run does not). The same for a stop time moved
/// inside after the jump. Expected: the zeno record at the end (≤ c).
#[test]
fn a_run_ending_inside_the_zeno_interval_logs_the_zeno_record() {
    let c = inside();
    let model = ball_and_clock(Some(Guard::terminal("stop").direction(Direction::Rising)), c);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    let jump = sol.t.windows(2).any(|w| w[0] == w[1] && w[0] > 2.7 * t1());
    assert!(jump, "no jump at t_k in the output");
    let z = of(&sol.events, EventKind::Zeno);
    assert_eq!(z.len(), 1, "terminal end: {:?}", sol.events);
    assert!(z[0] <= c);
    // a stop time moved inside after the jump
    let model = ball_and_clock(None, 0.0);
    let mut run = Run::new(filippov::DynModel::new(&model), Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    run.advance_to(t1() * 2.75 + 0.01).unwrap();
    run.set_stop_time(c).unwrap();
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    assert_eq!((sol.last().unwrap().1[0], sol.last().unwrap().1[1]), (0.0, 0.0));
    assert_eq!(of(&sol.events, EventKind::Zeno).len(), 1, "stop time: {:?}", sol.events);
}

/// An observer guard and a switching guard `y = c` inside `(t_k, t∞)`:
/// logged at `c` exactly, before the zeno record at `t∞`, once each; the
/// run goes on to the end with the ball at rest.
#[test]
fn observer_and_switching_guards_inside_the_zeno_interval_are_logged_before_the_zeno_record() {
    let c = inside();
    for (guard, kind) in [
        (Guard::observer("seen").direction(Direction::Rising), EventKind::Observer),
        (Guard::switching("switch"), EventKind::Cross),
    ] {
        let model = ball_and_clock(Some(guard), c);
        let sol = solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
        assert!(in_time_order(&sol.events), "{kind:?}: {:?}", sol.events);
        let seen = of(&sol.events, kind);
        assert_eq!(seen.len(), 1, "{kind:?}: {:?}", sol.events);
        assert!((seen[0] - c).abs() < 1e-12, "{kind:?} at {} vs {c}", seen[0]);
        let z = of(&sol.events, EventKind::Zeno);
        assert_eq!(z.len(), 1, "{kind:?}: {:?}", sol.events);
        assert!((z[0] - t_inf()).abs() < 1e-12, "{kind:?}: zeno at {}", z[0]);
        let iz = sol.events.iter().position(|e| e.kind == EventKind::Zeno).unwrap();
        let is = sol.events.iter().position(|e| e.kind == kind).unwrap();
        assert!(is < iz, "{kind:?} logged after the zeno record: {:?}", sol.events);
        let (_, x) = sol.last().unwrap();
        assert_eq!((x[0], x[1]), (0.0, 0.0));
        assert!((x[2] - 3.0).abs() < 1e-12);
    }
}

/// The true motion of the ball dropped from `H` at `t` before `t∞`
/// (ballistic flights between the impacts `t_n`).
fn ball_at(t: f64) -> (f64, f64) {
    let t1 = t1();
    if t < t1 {
        return (H - G * t * t / 2.0, -G * t);
    }
    let (mut tk, mut v) = (t1, E * G * t1);
    loop {
        let flight = 2.0 * v / G;
        if t < tk + flight {
            let s = t - tk;
            return (v * s - G * s * s / 2.0, v - G * s);
        }
        tk += flight;
        v *= E;
    }
}

/// A span ending at `c` inside `(t_k, t∞)`: documented as not summed (the
/// limit lies beyond t_end), so the impacts are integrated to `c`: the
/// ball's state there is the true bouncing motion (7 impacts, flights
/// exact: 1e-9 for the accumulated location rounding), y = c.
/// `set_stop_time(c)` after the jump (the run already past `t₄`, the
/// contact closed) and `advance_to(c)`: the run reaches `c` exactly, the
/// ball at rest, y = c, nothing logged after `c`; moved on to 3 the zeno
/// record is at `t∞`, once.
#[test]
fn stop_time_and_advance_to_inside_the_zeno_interval_land_exactly() {
    let c = inside();
    let model = ball_and_clock(None, 0.0);
    // a span ending inside
    let sol = solve(&model, Method::Dopri5, (0.0, c), x0(), &opts()).unwrap();
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, c);
    let b = ball_at(c);
    assert!((x[0] - b.0).abs() < 1e-9 && (x[1] - b.1).abs() < 1e-9, "span end inside: {x:?} vs {b:?}");
    assert!((x[2] - c).abs() < 1e-12);
    assert!(sol.events.iter().all(|e| e.t <= c), "{:?}", sol.events);
    // set_stop_time inside, after the jump at t₄
    let mut run = Run::new(filippov::DynModel::new(&model), Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    let t4 = t1() * 2.75;
    run.advance_to(t4 + 0.01).unwrap();
    assert_eq!((run.x()[0], run.x()[1]), (0.0, 0.0), "after the jump: {:?}", run.x());
    run.set_stop_time(c).unwrap();
    let end = run.run_to_end().unwrap();
    assert_eq!(end.reason, StopReason::StopTime);
    assert_eq!(run.t(), c);
    assert_eq!((run.x()[0], run.x()[1]), (0.0, 0.0), "set_stop_time: {:?}", run.x());
    assert!((run.x()[2] - c).abs() < 1e-12);
    assert!(run.solution().events.iter().all(|e| e.t <= c), "{:?}", run.solution().events);
    // and on again to 3: the zeno record at t∞, once
    run.set_stop_time(3.0).unwrap();
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    assert!(in_time_order(&sol.events), "{:?}", sol.events);
    let z = of(&sol.events, EventKind::Zeno);
    assert_eq!(z.len(), 1, "{:?}", sol.events);
    assert!((z[0] - t_inf()).abs() < 1e-12, "zeno at {}", z[0]);
    let (_, x) = sol.last().unwrap();
    assert_eq!((x[0], x[1]), (0.0, 0.0));
    // advance_to inside
    let mut run = Run::new(filippov::DynModel::new(&model), Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    assert!(matches!(run.advance_to(c).unwrap(), Advance::Reached { .. }));
    assert_eq!(run.t(), c);
    assert_eq!((run.x()[0], run.x()[1]), (0.0, 0.0), "advance_to: {:?}", run.x());
    assert!((run.x()[2] - c).abs() < 1e-12);
    assert!(run.solution().events.iter().all(|e| e.t <= c), "{:?}", run.solution().events);
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    assert!(in_time_order(&sol.events), "{:?}", sol.events);
    assert_eq!(of(&sol.events, EventKind::Zeno).len(), 1, "{:?}", sol.events);
}

/// `Run::modify` at `c` inside `(t_k, t∞)` lifting the ball to 1 m at
/// rest: the zeno record is logged at `c` (the docs: a modify before t∞
/// logs it then), once for that accumulation; the ball falls again from
/// 1 m: its next impact at `c + √(2/g)` (1e-9), and the second accumulation
/// at `c + 3√(2/g)` (1e-9). y is untouched: y = t.
#[test]
fn modify_inside_the_zeno_interval_lifting_the_ball_starts_a_new_fall() {
    let c = inside();
    let model = ball_and_clock(None, 0.0);
    let mut run = Run::new(filippov::DynModel::new(&model), Method::Dopri5, (0.0, 6.0), x0(), &opts()).unwrap();
    run.advance_to(c).unwrap();
    assert_eq!(run.t(), c);
    assert!(run.modify(|x, _| x[0] = 1.0).unwrap());
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    assert!(in_time_order(&sol.events), "{:?}", sol.events);
    let z = of(&sol.events, EventKind::Zeno);
    let tf = (2.0 / G).sqrt();
    assert_eq!(z.len(), 2, "{:?}", sol.events);
    assert_eq!(z[0], c, "first zeno record at {} vs the modify at {c}", z[0]);
    assert!((z[1] - (c + 3.0 * tf)).abs() < 1e-9, "second zeno at {} vs {}", z[1], c + 3.0 * tf);
    let first_after =
        of(&sol.events, EventKind::Reset).into_iter().find(|&t| t > c).expect("an impact after the modify");
    assert!((first_after - (c + tf)).abs() < 1e-9, "impact at {first_after} vs {}", c + tf);
    let (t, x) = sol.last().unwrap();
    assert_eq!((t, x[0], x[1]), (6.0, 0.0, 0.0));
    assert!((x[2] - 6.0).abs() < 1e-12);
}

/// `Run::modify` inside `(t_k, t∞)` that changes only the clock: the ball
/// stays at rest, the clock's jump is kept (y = t + 1 at the end), the
/// zeno record is logged once.
#[test]
fn modify_of_another_component_inside_the_zeno_interval_keeps_the_ball_at_rest() {
    let c = inside();
    let model = ball_and_clock(None, 0.0);
    let mut run = Run::new(filippov::DynModel::new(&model), Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    run.advance_to(c).unwrap();
    assert!(run.modify(|x, _| x[2] += 1.0).unwrap());
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    assert!(in_time_order(&sol.events), "{:?}", sol.events);
    assert_eq!(of(&sol.events, EventKind::Zeno).len(), 1, "{:?}", sol.events);
    assert!(of(&sol.events, EventKind::Reset).iter().all(|&t| t < c), "impacts after the modify: {:?}", sol.events);
    let (_, x) = sol.last().unwrap();
    assert_eq!((x[0], x[1]), (0.0, 0.0));
    assert!((x[2] - 4.0).abs() < 1e-12, "y = {}", x[2]);
}

/// A grid with points inside `(t_k, t∞)` (and after): the ball reads
/// (0, 0) at each, the clock y = t; the grid points are in order.
#[test]
fn grid_points_inside_the_zeno_interval_read_rest_and_the_clock() {
    let model = ball_and_clock(None, 0.0);
    let ti = t_inf();
    let tk = t1() * 2.75; // t₄: before it the ball may still fly
    let inner: Vec<f64> = (1..10).map(|k| tk + (ti - tk) * f64::from(k) / 10.0).collect();
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    let last_reset = *of(&sol.events, EventKind::Reset).last().unwrap();
    let pts: Vec<f64> = inner.iter().copied().filter(|&t| t > last_reset).chain([2.0, 2.5]).collect();
    assert!(pts.len() >= 3, "{pts:?}");
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts().grid(pts.clone())).unwrap();
    assert_eq!(sol.t, pts, "the grid");
    for (t, x) in sol.t.iter().zip(&sol.x) {
        assert_eq!((x[0], x[1]), (0.0, 0.0), "ball at {t}: {x:?}");
        assert!((x[2] - t).abs() < 1e-12, "y at {t}: {}", x[2]);
    }
}

/// The table drops away inside `(t_k, t∞)`: `y'' = −g − a(t)` with the
/// table's acceleration `a = −k·max(0, t − s)²` (C¹), `s` between t₄ and
/// t∞ (the jump is decided at t₄ from the free flights before s). The contact (closed at t_k) presses while `g + a > 0` and lifts off
/// at `t_L = s + √(g/k)`. Expected: no panic, no negative gap, the log in
/// order, one lift-off at t_L (1e-9: the sampled force bracketed to ulps)
/// with the zeno record at t_L or before, none after; after it the free
/// flight `y = k/12((t−s)⁴ − d⁴) − k d³/3 (t − t_L) − g/2 (t − t_L)²`,
/// `d = t_L − s` (a quartic in t: the rhs is a quadratic in t, exact for
/// Dopri5 away from s; 1e-7 for the C¹ point at s, crossed by a step).
#[test]
fn a_table_dropping_away_inside_the_zeno_interval_lifts_the_ball_off() {
    let s = t1() * 2.8;
    let k = 4.0e4;
    let tl = s + (G / k).sqrt();
    assert!(tl < inside(), "{tl}");
    let mut guards = Guards::new();
    guards.add(
        Guard::reset("table")
            .affine(vec![(0, 1.0)])
            .direction(Direction::Falling)
            .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
    );
    let model = ModelFn::new(move |t, x: &SVector<f64, 2>, _m: &Mode, dx: &mut SVector<f64, 2>| {
        let a = -k * (t - s).max(0.0).powi(2);
        dx[0] = x[1];
        dx[1] = -G - a;
    })
    .declare(guards)
    .guard_fn(|_, _, x, _| x[0])
    .reset_fn(|_, _, x, _, _| x[1] *= -E);
    // past t∞, so that the accumulation is summed (a limit beyond t_end is not)
    let t_end = t_inf() + 0.02;
    let sol = solve(&model, Method::Dopri5, (0.0, t_end), SVector::from([H, 0.0]), &opts()).unwrap();
    assert!(in_time_order(&sol.events), "{:?}", sol.events);
    assert!(sol.x.iter().all(|x| x[0] >= -1e-12), "a negative gap");
    let lifts = of(&sol.events, EventKind::LiftOff);
    assert_eq!(lifts.len(), 1, "{:?}", sol.events);
    assert!((lifts[0] - tl).abs() < 1e-9, "lift-off at {} vs {tl}", lifts[0]);
    // the docs: a lift-off before t∞ logs the zeno record at that time
    assert_eq!(of(&sol.events, EventKind::Zeno), [lifts[0]], "{:?}", sol.events);
    let (t, x) = sol.last().unwrap();
    let (d, u) = (tl - s, t - tl);
    let y = k / 12.0 * ((t - s).powi(4) - d.powi(4)) - k * d.powi(3) / 3.0 * u - G / 2.0 * u * u;
    let w = k / 3.0 * ((t - s).powi(3) - d.powi(3)) - G * u;
    assert!(y > 0.0);
    assert!((x[0] - y).abs() < 1e-7 && (x[1] - w).abs() < 1e-7, "end {x:?} vs ({y}, {w})");
}

/// Two balls accumulating at different limits (from 2 m and 0.5 m:
/// `3√(4/g)` and `3√(1/g)`): two zeno records, each at its own limit
/// (1e-12), in time order; at t = 3 both at rest.
#[test]
fn two_balls_accumulating_at_different_limits_are_both_exact() {
    let mut guards = Guards::new();
    let f1 = guards.add(
        Guard::reset("floor1")
            .affine(vec![(0, 1.0)])
            .direction(Direction::Falling)
            .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
    );
    let f2 = guards.add(
        Guard::reset("floor2")
            .affine(vec![(2, 1.0)])
            .direction(Direction::Falling)
            .unilateral(vec![(3, 1.0)], vec![(3, 1.0)]),
    );
    let model = ModelFn::new(|_t, x: &SVector<f64, 4>, _m: &Mode, dx: &mut SVector<f64, 4>| {
        dx[0] = x[1];
        dx[1] = -G;
        dx[2] = x[3];
        dx[3] = -G;
    })
    .declare(guards)
    .guard_fn(move |id, _, x, _| if id == f1 { x[0] } else { x[2] })
    .reset_fn(move |id, _, x, _, _| {
        if id == f1 {
            x[1] *= -E;
        } else if id == f2 {
            x[3] *= -E;
        }
    });
    let (h1, h2) = (2.0, 0.5);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([h1, 0.0, h2, 0.0]), &opts()).unwrap();
    assert!(in_time_order(&sol.events), "{:?}", sol.events);
    let z: Vec<&filippov::Event> = sol.events.iter().filter(|e| e.kind == EventKind::Zeno).collect();
    assert_eq!(z.len(), 2, "{:?}", sol.events);
    let (l1, l2) = (3.0 * (2.0 * h1 / G).sqrt(), 3.0 * (2.0 * h2 / G).sqrt());
    assert_eq!((z[0].guard, z[1].guard), (f2, f1), "{:?}", sol.events);
    assert!((z[0].t - l2).abs() < 1e-12, "ball 2 zeno at {} vs {l2}", z[0].t);
    assert!((z[1].t - l1).abs() < 1e-12, "ball 1 zeno at {} vs {l1}", z[1].t);
    let (_, x) = sol.last().unwrap();
    assert_eq!(x.as_slice(), &[0.0, 0.0, 0.0, 0.0]);
}

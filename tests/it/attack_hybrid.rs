//! A hostile outside tester's attacks on the hybrid-dynamics guarantees
//! (issue 17: resets, unilateral contacts, Zeno, memory, `Run::modify`,
//! `terminal_after`, `save_events`, backward runs). Every expected answer
//! is a closed form (ballistic flights, constant fields), never a number
//! the code printed. A test marked `#[ignore = "defect: ..."]` fails on the
//! engine as it is: it is the reproduction of that defect.

use filippov::elements::{Memory, Quantizer};
use filippov::{
    Direction, EventKind, Guard, GuardId, Guards, Method, Mode, Model, ModelFn, Options, Run, RunError, SetupError,
    SolveError,
};
use filippov_problems::BouncingBall;
use nalgebra::{Const, SVector};

use crate::common::{run_error, setup_error, solve};

const G: f64 = 9.81;

fn opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

fn ulp(t: f64) -> f64 {
    f64::EPSILON * t.abs().max(f64::MIN_POSITIVE)
}

fn resets(events: &[filippov::Event]) -> Vec<f64> {
    events.iter().filter(|e| e.kind == EventKind::Reset).map(|e| e.t).collect()
}

/// A ball thrown upward from the floor at t0 (gap 0, normal velocity
/// `v0 > 0`) is not at rest: the contact must not close at t0; it flies and
/// lands at `2 v0 / g`, then `t_{k+1} = t_k + 2 e^k v0 / g`. A ballistic
/// flight is a quadratic, integrated exactly by every Runge–Kutta method,
/// so the impact times are off only by the location's rounding (a few ulp
/// of t, grown by the three flights: 1e-12).
#[test]
fn a_ball_thrown_up_from_the_floor_at_t0_flies_and_lands() {
    let (e, v0) = (0.5, 3.0);
    let ball = BouncingBall::new(G, e);
    let sol = solve(&ball, Method::Dopri5, (0.0, 1.2), SVector::from([0.0, v0]), &opts()).unwrap();
    assert!(sol.events.iter().all(|ev| ev.kind == EventKind::Reset), "{:?}", sol.events);
    let r = resets(&sol.events);
    let mut exact = vec![2.0 * v0 / G];
    for k in 1..20 {
        let last = exact[exact.len() - 1];
        exact.push(last + 2.0 * e.powi(k) * v0 / G);
    }
    let exact: Vec<f64> = exact.into_iter().filter(|&t| t < 1.2).collect();
    assert_eq!(r.len(), exact.len(), "{r:?} vs {exact:?}");
    for (t, te) in r.iter().zip(&exact) {
        assert!((t - te).abs() < 1e-12, "{t} vs {te}");
    }
}

/// At rest on the floor with the field pulling away from it (gravity
/// upward, `g < 0`) the contact force would pull: the contact must not
/// close at t0; the ball leaves: `x = |g| t²/2`, `v = |g| t`, no event.
#[test]
fn at_rest_on_the_floor_with_the_field_pulling_away_the_contact_stays_open() {
    let ball = BouncingBall::new(-G, 0.5);
    let sol = solve(&ball, Method::Dopri5, (0.0, 1.0), SVector::from([0.0, 0.0]), &opts()).unwrap();
    assert!(sol.events.is_empty(), "{:?}", sol.events);
    let (_, x) = sol.last().unwrap();
    // a quadratic: exact to rounding
    assert!((x[0] - G / 2.0).abs() < 1e-12 && (x[1] - G).abs() < 1e-12, "{x:?}");
}

/// The same drop at t0 = 0 and at t0 = 1e6: the model is time-invariant and
/// the flights quadratics (exact for the method), so every impact and the
/// Zeno time move by exactly the shift, up to the rounding of times of size
/// 1e6 (a few ulp(1e6) ≈ 1.2e-10 each; 16 allowed for the accumulation over
/// the impacts before the jump).
#[test]
fn a_time_shift_of_1e6_shifts_impacts_and_zeno_exactly() {
    let (e, h0, shift) = (0.7, 2.0, 1.0e6);
    let ball = BouncingBall::new(G, e);
    let x0 = SVector::from([h0, 0.0]);
    let a = solve(&ball, Method::Dopri5, (0.0, 10.0), x0, &opts()).unwrap();
    let b = solve(&ball, Method::Dopri5, (shift, shift + 10.0), x0, &opts()).unwrap();
    let kinds = |s: &filippov::Solution<Const<2>>| s.events.iter().map(|e| e.kind).collect::<Vec<_>>();
    assert_eq!(kinds(&a), kinds(&b), "the shifted run's log differs");
    let tol = 16.0 * ulp(shift);
    for (ea, eb) in a.events.iter().zip(&b.events) {
        assert!(((eb.t - shift) - ea.t).abs() <= tol, "{:?}: {} vs {}", ea.kind, eb.t - shift, ea.t);
    }
    let z = b.events.iter().find(|e| e.kind == EventKind::Zeno).expect("zeno");
    assert!((z.t - shift - ball.zeno_time(h0)).abs() <= tol + 1e-9, "{}", z.t - shift);
}

/// A NaN restitution makes the reset's velocity NaN: documented as
/// `RunError::NonFiniteReset` naming the time (the first impact
/// `√(2h0/g)`), the guard and the component, the trajectory kept up to it.
/// Same for an infinite restitution and for a reset to an infinite
/// position.
#[test]
fn non_finite_reset_maps_are_typed_errors_naming_time_and_guard() {
    let h0 = 2.0;
    let t1 = (2.0 * h0 / G).sqrt();
    for e in [f64::NAN, f64::INFINITY] {
        let ball = BouncingBall::new(G, e);
        let inc = run_error(solve(&ball, Method::Dopri5, (0.0, 3.0), SVector::from([h0, 0.0]), &opts()));
        match &inc.error {
            RunError::NonFiniteReset { t, guard, name, component } => {
                assert!((t - t1).abs() < 1e-12, "e {e}: t {t}");
                assert_eq!((*guard, name.as_str(), *component), (ball.floor(), "floor", 1));
            }
            other => panic!("e {e}: {other:?}"),
        }
    }
    // a reset to an infinite position
    let mut guards = Guards::new();
    let floor = guards.add(Guard::reset("floor").affine(vec![(0, 1.0)]).direction(Direction::Falling));
    let model = ModelFn::new(|_t, x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -G;
    })
    .declare(guards)
    .guard_fn(|_, _, x, _| x[0])
    .reset_fn(|_, _, x, _, _| x[0] = f64::INFINITY);
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([h0, 0.0]), &opts()));
    assert!(
        matches!(&inc.error, RunError::NonFiniteReset { t, guard, component: 0, .. } if (t - t1).abs() < 1e-12 && *guard == floor),
        "{:?}",
        inc.error
    );
}

/// "The trajectory up to the event is kept" (`RunError::NonFiniteReset`):
/// the failed run's solution reaches the impact `t₁ = √(2h0/g)`, its last
/// point the state just before it `(0, −g t₁)`, and `eval` answers in
/// between with the free fall `h0 − g t²/2` (found by this attack: the
/// output ended at the step before the event's).
#[test]
fn a_non_finite_reset_keeps_the_trajectory_up_to_the_event() {
    let h0 = 2.0;
    let t1 = (2.0 * h0 / G).sqrt();
    let ball = BouncingBall::new(G, f64::NAN);
    let o = opts().dense_output(true);
    let inc = run_error(solve(&ball, Method::Dopri5, (0.0, 3.0), SVector::from([h0, 0.0]), &o));
    assert!(matches!(inc.error, RunError::NonFiniteReset { .. }), "{:?}", inc.error);
    let t = 0.9 * t1;
    let x = inc.solution.eval(t);
    let (tl, xl) = inc.solution.last().unwrap();
    assert!(x.is_some_and(|x| (x[0] - (h0 - G * t * t / 2.0)).abs() < 1e-9), "eval({t}) = {x:?}");
    assert!((tl - t1).abs() < 1e-12 && xl[0].abs() < 1e-12, "kept up to {tl}: {xl:?}, the event at {t1}");
}

/// `Run::modify` leaving a NaN: its rustdoc says `RunError::NonFiniteState`,
/// `RunError::NonFiniteReset`'s says a caller's change is reported as
/// `NonFiniteReset` named `"modify"`. The two documents contradict each
/// other; here: the typed error at t = 1, no panic, the run failed.
#[test]
fn modify_to_nan_is_a_typed_error_at_the_time_of_the_change() {
    let model = ModelFn::new(|_t, _x: &SVector<f64, 1>, _m, dx: &mut SVector<f64, 1>| dx[0] = 1.0);
    let mut run =
        Run::new(filippov::DynModel::new(&model), Method::Dopri5, (0.0, 2.0), SVector::from([0.0]), &opts()).unwrap();
    run.advance_to(1.0).unwrap();
    let err = run.modify(|x, _| x[0] = f64::NAN).unwrap_err();
    assert_eq!(err.t(), 1.0, "{err:?}");
    assert!(
        matches!(err, RunError::NonFiniteState { component: 0, .. } | RunError::NonFiniteReset { component: 0, .. }),
        "{err:?}"
    );
    // the failed run keeps failing, no panic
    assert!(run.modify(|x, _| x[0] = 0.0).is_err());
    let inc = match run.finish() {
        Err(SolveError::Run(inc)) => inc,
        other => panic!("{:?}", other.map(|s| s.len())),
    };
    let (t, x) = inc.solution.last().unwrap();
    // x' = 1 integrated: exact to rounding
    assert!(t == 1.0 && (x[0] - 1.0).abs() < 1e-12, "{t} {x:?}");
}

/// Memory through resets and `Run::modify`: `x' = m₀` with `m₀ = 7` at the
/// start; the reset at `x = 8` (rising) sets `m₀ = 2`; at t = 2 the caller
/// sees the memory the reset left (`[2]`) and sets `m₀ = 5`; at t = 2.5 it
/// sees `[5]` and changes only x (`+1`). x is piecewise linear (exact for
/// every method): `x(3) = 8 + 2(2 − 8/7) + 5·1 + 1`.
#[test]
fn memory_is_kept_and_changed_across_resets_and_modify() {
    let mut guards = Guards::new();
    guards.add(Guard::reset("r").affine(vec![(0, 1.0)]).direction(Direction::Rising));
    let model = ModelFn::new(|_t, _x: &SVector<f64, 1>, m: &Mode, dx: &mut SVector<f64, 1>| {
        #[allow(clippy::cast_precision_loss)]
        let rate = m.memory(0) as f64;
        dx[0] = rate;
    })
    .declare(guards)
    .guard_fn(|_, _, x, _| x[0] - 8.0)
    .reset_fn(|_, _, _x, mem, _| mem[0] = 2)
    .memory(vec![7]);
    let mut run =
        Run::new(filippov::DynModel::new(&model), Method::Dopri5, (0.0, 3.0), SVector::from([0.0]), &opts()).unwrap();
    run.advance_to(2.0).unwrap();
    let mut seen = Vec::new();
    run.modify(|_x, mem| {
        seen.push(mem.to_vec());
        mem[0] = 5;
    })
    .unwrap();
    run.advance_to(2.5).unwrap();
    run.modify(|x, mem| {
        seen.push(mem.to_vec());
        x[0] += 1.0;
    })
    .unwrap();
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    assert_eq!(seen, [vec![2], vec![5]]);
    let exact = 8.0 + 2.0 * (2.0 - 8.0 / 7.0) + 5.0 + 1.0;
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, 3.0);
    assert!((x[0] - exact).abs() < 1e-12, "{} vs {exact}", x[0]);
    assert_eq!(resets(&sol.events).len(), 1, "{:?}", sol.events);
}

/// `terminal_after`: an unknown name is `SetupError::UnknownGuard`; `n = 0`
/// ends the run at t0; `("floor", 2)` ends at the second impact
/// `t₂ = t₁(1 + 2e)` with the state the reset left: `(0, e²·g·t₁)`.
#[test]
fn terminal_after_unknown_zero_and_second_impact() {
    let (e, h0) = (0.5, 2.0);
    let ball = BouncingBall::new(G, e);
    let x0 = SVector::from([h0, 0.0]);
    let err = setup_error(solve(&ball, Method::Dopri5, (0.0, 3.0), x0, &opts().terminal_after("flor", 1)));
    assert!(matches!(&err, SetupError::UnknownGuard { name } if name == "flor"), "{err:?}");
    let sol = solve(&ball, Method::Dopri5, (0.0, 3.0), x0, &opts().terminal_after("floor", 0)).unwrap();
    let (t, x) = sol.last().unwrap();
    assert_eq!((t, x[0], x[1]), (0.0, h0, 0.0), "n = 0 ends at t0");
    let sol = solve(&ball, Method::Dopri5, (0.0, 3.0), x0, &opts().terminal_after("floor", 2)).unwrap();
    let t1 = (2.0 * h0 / G).sqrt();
    let (t, x) = sol.last().unwrap();
    assert!((t - t1 * (1.0 + 2.0 * e)).abs() < 1e-12, "{t}");
    assert!(x[0] == 0.0 && (x[1] - e * e * G * t1).abs() < 1e-12, "{x:?}");
    assert!(matches!(sol.terminated, Some((tt, g)) if tt == t && g == ball.floor()), "{:?}", sol.terminated);
    assert_eq!(resets(&sol.events).len(), 2);
}

/// `save_events(true)` with an empty output grid: a typed setup error or a
/// run whose output is the event points only; never a panic. With the
/// points: every one is an event's side, in time order, both sides of each
/// impact.
#[test]
fn save_events_with_an_empty_grid_does_not_panic() {
    let ball = BouncingBall::new(G, 0.5);
    let o = opts().grid(Vec::new()).save_events(true);
    match solve(&ball, Method::Dopri5, (0.0, 1.0), SVector::from([2.0, 0.0]), &o) {
        Err(SolveError::Setup(SetupError::InvalidGrid { .. })) => {}
        Ok(sol) => {
            let t1 = (4.0 / G).sqrt();
            assert!(sol.t.windows(2).all(|w| w[0] <= w[1]), "{:?}", sol.t);
            assert_eq!(sol.t.iter().filter(|&&t| (t - t1).abs() < 1e-12).count(), 2, "{:?}", sol.t);
        }
        Err(other) => panic!("{other}"),
    }
}

/// Two reset guards on the same surface `x = 1` (x' = 1, state (x, y)):
/// A (declared first) `x += 1, y = 10y + 1`, B `y = 10y + 2 + 100x`.
/// Declaration order, each to the result of the one before: A then B,
/// `y = 12 + 200 = 212`, `x = 2` (B sees A's x). Declared the other way
/// round: B then A, `y = 10·102 + 1 = 1021`.
#[test]
fn simultaneous_resets_apply_in_declaration_order_each_to_the_previous_result() {
    for a_first in [true, false] {
        let mut guards = Guards::new();
        let (a, b) = if a_first {
            let a = guards.add(Guard::reset("a").affine(vec![(0, 1.0)]).direction(Direction::Rising));
            (a, guards.add(Guard::reset("b").affine(vec![(0, 1.0)]).direction(Direction::Rising)))
        } else {
            let b = guards.add(Guard::reset("b").affine(vec![(0, 1.0)]).direction(Direction::Rising));
            (guards.add(Guard::reset("a").affine(vec![(0, 1.0)]).direction(Direction::Rising)), b)
        };
        let model = ModelFn::new(|_t, _x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
            dx[0] = 1.0;
            dx[1] = 0.0;
        })
        .declare(guards)
        .guard_fn(|_, _, x, _| x[0] - 1.0)
        .reset_fn(move |id, _, x, _, _| {
            if id == a {
                x[0] += 1.0;
                x[1] = 10.0 * x[1] + 1.0;
            } else if id == b {
                x[1] = 10.0 * x[1] + 2.0 + 100.0 * x[0];
            }
        });
        let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.0, 0.0]), &opts()).unwrap();
        let (_, x) = sol.last().unwrap();
        let y = if a_first { 212.0 } else { 1021.0 };
        assert_eq!(x[1], y, "a first {a_first}: {:?}", sol.events);
        assert!((x[0] - 4.0).abs() < 1e-12, "{x:?}");
        assert_eq!(resets(&sol.events).len(), 2, "{:?}", sol.events);
    }
}

/// A reset that lands exactly on another reset guard's zero: x' = 1, A at
/// `x = 1` (rising) sets `x = 2`, which is B's zero (`x = 2`, rising, B
/// would send x back to 0). Documented: a reset guard's side changed by
/// another guard's reset does not fire its own reset. So one reset, and
/// `x(3) = 2 + 2 = 4` (linear: exact).
#[test]
fn a_reset_landing_on_another_reset_guards_zero_does_not_fire_it() {
    let mut guards = Guards::new();
    let a = guards.add(Guard::reset("a").affine(vec![(0, 1.0)]).direction(Direction::Rising));
    let b = guards.add(Guard::reset("b").affine(vec![(0, 1.0)]).direction(Direction::Rising));
    let model = ModelFn::new(|_t, _x: &SVector<f64, 1>, _m, dx: &mut SVector<f64, 1>| dx[0] = 1.0)
        .declare(guards)
        .guard_fn(move |id, _, x, _| if id == a { x[0] - 1.0 } else { x[0] - 2.0 })
        .reset_fn(move |id, _, x, _, _| x[0] = if id == b { 0.0 } else { 2.0 });
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.0]), &opts()).unwrap();
    assert_eq!(resets(&sol.events), [1.0], "{:?}", sol.events);
    let (_, x) = sol.last().unwrap();
    assert!((x[0] - 4.0).abs() < 1e-12, "{x:?}");
}

/// A reset and a friction stick at the same instant: `x' = v`,
/// `v' = −sgn(v)` (a Filippov switching surface `v = 0`, attracting), from
/// `v = 2`: v reaches 0 at t = 2 and the motion slides there (x stays).
/// A reset guard with a time-dependent, non-affine surface `h = t − 2`
/// shifts `x += 10` at that same instant. Expected: one reset at t = 2,
/// the motion on `v = 0` after it, `x(3) = 2 + 10`, `v(3) = 0`.
#[test]
fn a_reset_and_the_start_of_sliding_at_the_same_instant() {
    let mut guards = Guards::new();
    let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]));
    let kick = guards.add(Guard::reset("kick").direction(Direction::Rising));
    let model = ModelFn::new(move |_t, x: &SVector<f64, 2>, m: &Mode, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -m.sgn(slip);
    })
    .declare(guards)
    .guard_fn(move |id, t, x, _| if id == kick { t - 2.0 } else { x[1] })
    .reset_fn(|_, _, x, _, _| x[0] += 10.0);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.0, 2.0]), &opts()).unwrap();
    let r = resets(&sol.events);
    assert_eq!(r.len(), 1, "{:?}", sol.events);
    assert!((r[0] - 2.0).abs() < 1e-12);
    assert!(sol.events.iter().any(|e| e.kind.begins_sliding() && (e.t - 2.0).abs() < 1e-9), "{:?}", sol.events);
    let (_, x) = sol.last().unwrap();
    // x(2) = 2·2 − 2²/2: the quadratic is exact; the slide ends v at 0
    assert!((x[0] - 12.0).abs() < 1e-9 && x[1].abs() < 1e-12, "{x:?}");
}

/// The reference state of two independent balls `[x1, v1, x2, v2]` at `t`:
/// ball i dropped at rest from `h_i`, restitution `e`, before its Zeno time.
fn ball_at(h0: f64, e: f64, t: f64) -> (f64, f64) {
    let t1 = (2.0 * h0 / G).sqrt();
    if t < t1 {
        return (h0 - G * t * t / 2.0, -G * t);
    }
    let (mut tk, mut v) = (t1, e * G * t1);
    loop {
        let flight = 2.0 * v / G;
        if t < tk + flight {
            let s = t - tk;
            return (v * s - G * s * s / 2.0, v - G * s);
        }
        tk += flight;
        v *= e;
    }
}

/// A two-ball model: each ball on its own unilateral floor.
fn two_balls(e: f64) -> impl Model<N = Const<4>> {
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
    ModelFn::new(|_t, x: &SVector<f64, 4>, _m, dx: &mut SVector<f64, 4>| {
        dx[0] = x[1];
        dx[1] = -G;
        dx[2] = x[3];
        dx[3] = -G;
    })
    .declare(guards)
    .guard_fn(move |id, _, x, _| if id == f1 { x[0] } else { x[2] })
    .reset_fn(move |id, _, x, _, _| {
        if id == f1 {
            x[1] *= -e;
        } else if id == f2 {
            x[3] *= -e;
        }
    })
}

/// Two balls whose impacts are 1e-12 apart: each floor resets exactly
/// once per impact of its own ball (no impact merged away, none applied
/// twice), nobody goes through the floor, and the states at t = 1.5 (two
/// impacts each, before Zeno) are the closed form (flights exact: 1e-9 for
/// the accumulated location rounding).
#[test]
fn two_balls_hitting_1e_12_apart_each_bounce_once_per_impact() {
    let e = 0.5;
    let h1 = 2.0;
    let t1 = (2.0 * h1 / G).sqrt();
    let t1b = t1 + 1e-12;
    let h2 = G * t1b * t1b / 2.0;
    let model = two_balls(e);
    let sol = solve(&model, Method::Dopri5, (0.0, 1.5), SVector::from([h1, 0.0, h2, 0.0]), &opts()).unwrap();
    let per =
        |name: usize| sol.events.iter().filter(|ev| ev.kind == EventKind::Reset && ev.guard.index() == name).count();
    assert_eq!((per(0), per(1)), (2, 2), "{:?}", sol.events);
    assert!(sol.x.iter().all(|x| x[0] >= -1e-12 && x[2] >= -1e-12), "through the floor");
    let (t, x) = sol.last().unwrap();
    let (b1, b2) = (ball_at(h1, e, t), ball_at(h2, e, t));
    assert!((x[0] - b1.0).abs() < 1e-9 && (x[1] - b1.1).abs() < 1e-9, "{x:?} vs {b1:?}");
    assert!((x[2] - b2.0).abs() < 1e-9 && (x[3] - b2.1).abs() < 1e-9, "{x:?} vs {b2:?}");
}

/// The Zeno jump of one ball must not freeze another body: ball 1 (from
/// 2 m, e = 0.5) accumulates at `3 t₁ ≈ 1.92`; ball 2, dropped from 100 m,
/// is in free fall until t ≈ 4.5. At t = 3: ball 1 at rest, ball 2 at
/// `100 − g·9/2`, `−3g` (a quadratic, exact for the method: 1e-8).
#[test]

fn a_zeno_jump_of_one_ball_does_not_freeze_a_falling_one() {
    let e = 0.5;
    let model = two_balls(e);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([2.0, 0.0, 100.0, 0.0]), &opts()).unwrap();
    let z: Vec<&filippov::Event> = sol.events.iter().filter(|ev| ev.kind == EventKind::Zeno).collect();
    assert_eq!(z.len(), 1, "{:?}", sol.events);
    assert!((z[0].t - 3.0 * (4.0f64 / G).sqrt()).abs() < 1e-9, "zeno at {}", z[0].t);
    // over the jump the falling ball keeps falling: at the jump's far side
    // its state is the free fall's, as everywhere else
    let tz = z[0].t;
    let k = sol.t.iter().rposition(|&t| t == tz).expect("the jump's time in the output");
    let x = &sol.x[k];
    assert!(
        (x[2] - (100.0 - G * tz * tz / 2.0)).abs() < 1e-8 && (x[3] + G * tz).abs() < 1e-8,
        "ball 2 at the zeno time {tz}: {x:?}"
    );
    let (_, x) = sol.last().unwrap();
    assert_eq!((x[0], x[1]), (0.0, 0.0));
    assert!((x[2] - (100.0 - G * 4.5)).abs() < 1e-8 && (x[3] + 3.0 * G).abs() < 1e-8, "ball 2 at t = 3: {x:?}");
}

/// A ball on a moving floor `h = x − A sin ωt` (a time-dependent surface,
/// not affine), impacts `v⁺ = u + e(u − v⁻)` with the floor's velocity
/// `u = Aω cos ωt`. The reference: ballistic flights between impacts, each
/// impact the first sign change of the gap after the last (scanned at
/// 1e-4, bisected to rounding). The engine's impact times within 1e-8.
#[test]
fn a_ball_on_a_moving_floor_impacts_where_the_flight_meets_the_floor() {
    let (amp, w, e) = (0.05, 7.0, 0.8);
    let mut guards = Guards::new();
    guards.add(Guard::reset("floor").direction(Direction::Falling));
    let model = ModelFn::new(|_t, x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -G;
    })
    .declare(guards)
    .guard_fn(move |_, t, x, _| x[0] - amp * (w * t).sin())
    .reset_fn(move |_, t, x, _, _| {
        let u = amp * w * (w * t).cos();
        x[1] = u + e * (u - x[1]);
    });
    let t_end = 3.0;
    let sol = solve(&model, Method::Dop853, (0.0, t_end), SVector::from([1.0, 0.0]), &opts()).unwrap();
    // the reference
    let mut exact = Vec::new();
    let (mut tk, mut xk, mut vk) = (0.0f64, 1.0f64, 0.0f64);
    let gap = |t: f64, tk: f64, xk: f64, vk: f64| {
        let s = t - tk;
        xk + vk * s - G * s * s / 2.0 - amp * (w * t).sin()
    };
    'outer: loop {
        let mut a = tk + 1e-6;
        while a < t_end {
            let b = a + 1e-4;
            if gap(a, tk, xk, vk) > 0.0 && gap(b, tk, xk, vk) <= 0.0 {
                let (mut lo, mut hi) = (a, b);
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if gap(mid, tk, xk, vk) > 0.0 { lo = mid } else { hi = mid }
                }
                let t = 0.5 * (lo + hi);
                let v = vk - G * (t - tk);
                let u = amp * w * (w * t).cos();
                exact.push(t);
                (xk, vk, tk) = (amp * (w * t).sin(), u + e * (u - v), t);
                continue 'outer;
            }
            a = b;
        }
        break;
    }
    let r = resets(&sol.events);
    assert!(exact.len() >= 4, "{exact:?}");
    assert_eq!(r.len(), exact.len(), "{r:?} vs {exact:?}");
    for (t, te) in r.iter().zip(&exact) {
        assert!((t - te).abs() < 1e-8, "{t} vs {te}");
    }
    for (t, x) in sol.t.iter().zip(&sol.x) {
        assert!(x[0] - amp * (w * t).sin() > -1e-9, "below the floor at {t}: {x:?}");
    }
}

/// An elastic ball (e = 1) for t = 1e4: about 7800 impacts, never an
/// accumulation (`e < 1` is required). The run completes (the default
/// budget is 1e6 events) with every impact at `t₁(2k + 1)`; flights are
/// exact quadratics and each impact is projected onto the floor, so the
/// only drift is the location's rounding: 1e-7 after 7800 impacts. With a
/// budget of 100 events the run stops with `TooManyEvents` at the 100th
/// impact, the trajectory kept.
#[test]
fn an_elastic_ball_for_1e4_completes_or_reports_the_budget() {
    let h0 = 2.0;
    let ball = BouncingBall::new(G, 1.0);
    let t1 = (2.0 * h0 / G).sqrt();
    let t_end = 1.0e4;
    let sol = solve(&ball, Method::Dopri5, (0.0, t_end), SVector::from([h0, 0.0]), &opts()).unwrap();
    let r = resets(&sol.events);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = ((t_end / t1 - 1.0) / 2.0).floor() as usize + 1;
    assert_eq!(r.len(), n, "{} events", sol.events.len());
    assert_eq!(sol.events.len(), n, "only resets");
    #[allow(clippy::cast_precision_loss)]
    for (k, t) in r.iter().enumerate() {
        let te = t1 * (2.0 * k as f64 + 1.0);
        assert!((t - te).abs() < 1e-7, "impact {k}: {t} vs {te}");
    }
    let inc = run_error(solve(&ball, Method::Dopri5, (0.0, t_end), SVector::from([h0, 0.0]), &opts().max_events(100)));
    match inc.error {
        RunError::TooManyEvents { t, max_events: 100 } => {
            // 100 events used up: the run stops at the 101st impact
            assert!((t - 201.0 * t1).abs() < 1e-9, "{t} vs the 101st impact {}", 201.0 * t1);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(resets(&inc.solution.events).len(), 100);
}

/// The events CSV of a run with impacts, a Zeno jump and a caller's
/// change: one header `t,guard,kind,name,side_before,side_after,x,v,
/// x_after,v_after`, every row as many fields, the reset rows' values the
/// events' own (both sides), the action row naming no guard.
#[test]
fn events_csv_of_resets_zeno_and_an_action_has_consistent_columns() {
    let ball = BouncingBall::new(G, 0.5);
    let mut run =
        Run::new(filippov::DynModel::new(&ball), Method::Dopri5, (0.0, 4.0), SVector::from([2.0, 0.0]), &opts())
            .unwrap();
    run.advance_to(3.0).unwrap();
    run.modify(|x, _| x[1] = 1.0).unwrap();
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    let mut csv = Vec::new();
    sol.write_events_csv_to(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,guard,kind,name,side_before,side_after,x,v,x_after,v_after");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), sol.events.len());
    for (row, ev) in rows.iter().zip(&sol.events) {
        assert_eq!(row.len(), 10, "{row:?}");
        assert_eq!(row[0].parse::<f64>().unwrap(), ev.t);
        assert_eq!(row[2], ev.kind.name());
        if ev.kind == EventKind::Reset {
            assert_eq!(row[3], "floor");
            let vals: Vec<f64> = row[6..].iter().map(|s| s.parse().unwrap()).collect();
            assert_eq!(vals, [ev.x[0], ev.x[1], ev.x_after()[0], ev.x_after()[1]]);
            assert!((vals[3] + 0.5 * vals[1]).abs() < 1e-15);
        }
        if ev.kind == EventKind::Action {
            assert_eq!((row[1], row[3]), ("", ""));
            let after: Vec<f64> = row[8..].iter().map(|s| s.parse().unwrap()).collect();
            assert_eq!(after, [0.0, 1.0], "{row:?}");
        }
    }
    assert!(sol.events.iter().any(|e| e.kind == EventKind::Zeno));
    assert!(sol.events.iter().any(|e| e.kind == EventKind::Action));
}

/// A quantized ramp going down from exactly an edge, `u0 = Δ/2`: just after
/// t0 the level is `round(u/Δ) = 0`, then −1 below −Δ/2, … At t = 0.9,
/// `u = 0.125 − 0.9 = −0.775`: level −3, reached at three down-edges
/// `u = −0.125, −0.375, −0.625`. `initial(u0) = round(u0/Δ) = round(0.5)`
/// rounds half away from zero to 1, and the down edge `u − (1 − ½)Δ` is at
/// zero at t0 (not an event), so with `initial` the block never leaves
/// level 1 (found by this attack); `initial_moving(u0, u̇0)` picks the level
/// the input moves into, which the model below uses.
#[test]
fn a_quantizer_started_on_an_edge_moving_down_follows_its_input() {
    struct Down {
        r: f64,
        guards: Guards,
        memory: Memory,
        q: Quantizer,
    }
    impl Model for Down {
        type N = Const<1>;
        fn dim(&self) -> Const<1> {
            Const
        }
        fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, _mode: &Mode, dx: &mut SVector<f64, 1>) {
            dx[0] = self.r;
        }
        fn guards(&self) -> Guards {
            self.guards.clone()
        }
        fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 1>, mode: &Mode) -> f64 {
            self.q.guard_value(id, x[0], mode).unwrap_or(f64::NAN)
        }
        fn initial_memory(&self, _t0: f64, x0: &SVector<f64, 1>) -> Vec<i64> {
            let mut m = self.memory.zeros();
            m[self.q.slot()] = self.q.initial_moving(x0[0], self.r);
            m
        }
        fn reset(&self, id: GuardId, _t: f64, _x: &mut SVector<f64, 1>, memory: &mut [i64], _mode: &Mode) {
            let _ = self.q.reset(id, memory);
        }
    }
    let delta = 0.25;
    // down from +Δ/2 (initial level round(0.5) = 1) and, the mirror image,
    // up from −Δ/2 (round(−0.5) = −1)
    let mut found = Vec::new();
    for r in [-1.0, 1.0] {
        let (mut guards, mut memory) = (Guards::new(), Memory::new());
        let q = Quantizer::builder(delta).affine(vec![(0, 1.0)]).declare(&mut guards, &mut memory, "q");
        let model = Down { r, guards, memory, q };
        let sol = solve(&model, Method::Dopri5, (0.0, 0.9), SVector::from([-r * delta / 2.0]), &opts()).unwrap();
        found.push((r, model.q.initial_moving(-r * delta / 2.0, r), resets(&sol.events)));
    }
    // exact: the edges are crossed at t = 0.25, 0.5, 0.75 (u linear; the
    // location's rounding is a few ulp)
    let ok =
        |steps: &[f64]| steps.len() == 3 && steps.iter().zip([0.25, 0.5, 0.75]).all(|(t, te)| (t - te).abs() < 1e-14);
    assert!(found.iter().all(|(_, _, steps)| ok(steps)), "(rate, level at t0, steps): {found:?}");
}

/// The caller's change at the instant of a reset (`Run::next_event`
/// returned the impact): a counting memory `m₀ += 1` per impact, the ball
/// (e = 0.5, from 2 m) at `t₁`. The change sees the memory and state the
/// reset left (`[1]`, `v = e g t₁`) and doubles v. The output at `t₁`:
/// before the impact, after it, after the change, in that order; the next
/// impact at `t₁ + 2·(2 e g t₁)/g = t₁(1 + 4e)` (flights exact: 1e-12).
#[test]
fn modify_at_the_instant_of_a_reset_sees_its_result_and_orders_the_output() {
    let e = 0.5;
    let mut guards = Guards::new();
    guards.add(
        Guard::reset("floor")
            .affine(vec![(0, 1.0)])
            .direction(Direction::Falling)
            .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
    );
    let model = ModelFn::new(|_t, x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -G;
    })
    .declare(guards)
    .guard_fn(|_, _, x, _| x[0])
    .reset_fn(move |_, _, x, mem, _| {
        x[1] *= -e;
        mem[0] += 1;
    })
    .memory(vec![0]);
    let t1 = (4.0f64 / G).sqrt();
    let mut run =
        Run::new(filippov::DynModel::new(&model), Method::Dopri5, (0.0, 2.5), SVector::from([2.0, 0.0]), &opts())
            .unwrap();
    run.next_event().unwrap();
    assert!((run.t() - t1).abs() < 1e-12, "{}", run.t());
    let mut seen = None;
    run.modify(|x, mem| {
        seen = Some((mem.to_vec(), x[1]));
        x[1] *= 2.0;
    })
    .unwrap();
    let (mem, v) = seen.unwrap();
    assert_eq!(mem, [1]);
    assert!((v - e * G * t1).abs() < 1e-12, "{v}");
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    let te = sol.events[0].t;
    let at: Vec<f64> = sol.t.iter().zip(&sol.x).filter(|(t, _)| **t == te).map(|(_, x)| x[1]).collect();
    assert_eq!(at.len(), 3, "{at:?}");
    assert!(
        (at[0] + G * t1).abs() < 1e-12
            && (at[1] - e * G * t1).abs() < 1e-12
            && (at[2] - 2.0 * e * G * t1).abs() < 1e-12,
        "{at:?}"
    );
    let r = resets(&sol.events);
    assert!(r.len() >= 2 && (r[1] - t1 * (1.0 + 4.0 * e)).abs() < 1e-12, "{r:?}");
}

/// The stiff method (Ros4, Jacobian by differences) on the bouncing ball:
/// `impacts::` checks the explicit methods only. The same closed form:
/// impacts within 1e-9, the Zeno time within 1e-9, at rest after it.
#[test]
fn bouncing_ball_impacts_and_zeno_with_ros4() {
    let (e, h0) = (0.7, 2.0);
    let ball = BouncingBall::new(G, e);
    let sol = crate::common::solve_stiff(&ball, Method::Ros4, (0.0, 10.0), SVector::from([h0, 0.0]), &opts()).unwrap();
    let r = resets(&sol.events);
    let exact = ball.impact_times(h0, r.len());
    for (k, (t, te)) in r.iter().zip(&exact).enumerate() {
        assert!((t - te).abs() < 1e-9, "impact {k}: {t} vs {te}");
    }
    let z = sol.events.iter().find(|ev| ev.kind == EventKind::Zeno).expect("zeno");
    assert!((z.t - ball.zeno_time(h0)).abs() < 1e-9, "{} vs {}", z.t, ball.zeno_time(h0));
    let (_, x) = sol.last().unwrap();
    assert_eq!((x[0], x[1]), (0.0, 0.0));
}

/// The Zeno guarantee, "exact to rounding, after the fourth impact: 4
/// events before the jump, whatever `e < 1` and drop height", over
/// restitutions from 0.01 to 0.999 and drops from 0.1 mm to 10 km. The
/// reference is `t₁(1 + e)/(1 − e)`; "to rounding": 1e-12 relative (the
/// sum of four located impacts and one geometric series).
#[test]
fn zeno_time_is_exact_after_four_impacts_for_any_restitution_and_height() {
    for e in [0.01, 0.3, 0.9, 0.99, 0.999] {
        for h0 in [1e-4, 2.0, 1e4] {
            let ball = BouncingBall::new(G, e);
            let tz = ball.zeno_time(h0);
            let sol = solve(&ball, Method::Dopri5, (0.0, 1.5 * tz), SVector::from([h0, 0.0]), &opts());
            let sol = match sol {
                Ok(s) => s,
                Err(SolveError::Run(inc)) => panic!("e {e}, h0 {h0}: {}", inc.error),
                Err(err) => panic!("{err}"),
            };
            let z: Vec<f64> = sol.events.iter().filter(|ev| ev.kind == EventKind::Zeno).map(|ev| ev.t).collect();
            assert_eq!(z.len(), 1, "e {e}, h0 {h0}: {} resets, no zeno", resets(&sol.events).len());
            assert_eq!(resets(&sol.events).len(), 4, "e {e}, h0 {h0}: impacts before the jump");
            assert!((z[0] - tz).abs() <= 1e-12 * tz, "e {e}, h0 {h0}: zeno {} vs {tz}", z[0]);
        }
    }
}

/// A ball under gravity that also moves sideways, `y' = w` (w = 1): the
/// Zeno jump over `(t_k, t∞)` must not stop the sideways motion. Its
/// closed form is `y = t`, whatever the impacts do (they act on v only):
/// at t = 3 (after the jump at `3 t₁ ≈ 1.92`), `y = 3` (linear: exact).
#[test]

fn a_zeno_jump_does_not_freeze_the_components_outside_the_contact() {
    let e = 0.5;
    let mut guards = Guards::new();
    guards.add(
        Guard::reset("floor")
            .affine(vec![(0, 1.0)])
            .direction(Direction::Falling)
            .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
    );
    let model = ModelFn::new(|_t, x: &SVector<f64, 3>, _m, dx: &mut SVector<f64, 3>| {
        dx[0] = x[1];
        dx[1] = -G;
        dx[2] = 1.0;
    })
    .declare(guards)
    .guard_fn(|_, _, x, _| x[0])
    .reset_fn(move |_, _, x, _, _| x[1] *= -e);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([2.0, 0.0, 0.0]), &opts()).unwrap();
    assert_eq!(sol.events.iter().filter(|ev| ev.kind == EventKind::Zeno).count(), 1, "{:?}", sol.events);
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, 3.0);
    assert!((x[2] - 3.0).abs() < 1e-12, "y(3) = {} (the lost time: {})", x[2], 3.0 - x[2]);
}

/// A grid point exactly at a jump: `x' = 1`, the reset at `x = 1` sets
/// `x = 2`. `Solution::eval` at the jump reads the right side, so the grid
/// point at t = 1 is 2. With `save_events`: both sides too, in time order
/// and the left side (1) before every right-side point (2).
#[test]
fn a_grid_point_exactly_at_a_jump_reads_the_right_side_and_sides_stay_in_order() {
    let mut guards = Guards::new();
    guards.add(Guard::reset("jump").affine(vec![(0, 1.0)]).direction(Direction::Rising));
    let model = ModelFn::new(|_t, _x: &SVector<f64, 1>, _m, dx: &mut SVector<f64, 1>| dx[0] = 1.0)
        .declare(guards)
        .guard_fn(|_, _, x, _| x[0] - 1.0)
        .reset_fn(|_, _, x, _, _| x[0] += 1.0);
    let grid = vec![0.0, 0.5, 1.0, 1.5, 2.0];
    let o = opts().grid(grid.clone()).dense_output(true);
    let sol = solve(&model, Method::Dopri5, (0.0, 2.0), SVector::from([0.0]), &o).unwrap();
    assert_eq!(sol.t, grid);
    let xs: Vec<f64> = sol.x.iter().map(|x| x[0]).collect();
    let at_jump = sol.eval(1.0).map(|x| x[0]);
    for (x, xe) in xs.iter().zip([0.0, 0.5, 2.0, 2.5, 3.0]) {
        assert!((x - xe).abs() < 1e-12, "grid {xs:?}, eval(1) = {at_jump:?}");
    }
    let sol = solve(&model, Method::Dopri5, (0.0, 2.0), SVector::from([0.0]), &o.save_events(true)).unwrap();
    assert!(sol.t.windows(2).all(|w| w[0] <= w[1]), "{:?}", sol.t);
    let at1: Vec<f64> = sol.t.iter().zip(&sol.x).filter(|(t, _)| **t == 1.0).map(|(_, x)| x[0]).collect();
    assert!(at1.len() >= 2, "{:?} {xs:?}", sol.t);
    assert!((at1[0] - 1.0).abs() < 1e-12 && at1[1..].iter().all(|x| (x - 2.0).abs() < 1e-12), "at t = 1: {at1:?}");
    assert_eq!(sol.t.iter().filter(|&&t| t != 1.0).count(), 4, "{:?}", sol.t);
}

/// A unilateral floor declared in both directions (`Direction::Any`):
/// the gap rises from zero after every impact; that must not fire the
/// reset again. Same impacts and Zeno as the falling floor: the closed
/// form within 1e-9 (as `impacts::bouncing_ball_impacts_and_zeno_time_are_exact`).
#[test]
fn a_unilateral_floor_in_both_directions_impacts_only_on_the_way_down() {
    let (e, h0) = (0.7, 2.0);
    let ball = BouncingBall::new(G, e);
    let mut guards = Guards::new();
    guards.add(
        Guard::reset("floor")
            .affine(vec![(0, 1.0)])
            .direction(Direction::Any)
            .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
    );
    let model = ModelFn::new(|_t, x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -G;
    })
    .declare(guards)
    .guard_fn(|_, _, x, _| x[0])
    .reset_fn(move |_, _, x, _, _| x[1] *= -e);
    let sol = solve(&model, Method::Dopri5, (0.0, 10.0), SVector::from([h0, 0.0]), &opts()).unwrap();
    let r = resets(&sol.events);
    let exact = ball.impact_times(h0, r.len());
    for (t, te) in r.iter().zip(&exact) {
        assert!((t - te).abs() < 1e-9, "{t} vs {te}: {r:?}");
    }
    let z = sol.events.iter().find(|ev| ev.kind == EventKind::Zeno).expect("zeno");
    assert!((z.t - ball.zeno_time(h0)).abs() < 1e-9);
    assert!(sol.x.iter().all(|x| x[0] >= -1e-12));
}

/// A span ending 1e-6 before the accumulation: documented, the impacts are
/// integrated to t_end (not summed), and where they come closer than the
/// engine's resolution the chattering rule ends the run. Either way every
/// impact logged is at its closed-form time (1e-9), and the run ends.
#[test]
fn a_span_ending_just_before_the_accumulation_integrates_the_impacts() {
    let (e, h0) = (0.5, 2.0);
    let ball = BouncingBall::new(G, e);
    let tz = ball.zeno_time(h0);
    let res = solve(&ball, Method::Dopri5, (0.0, tz - 1e-6), SVector::from([h0, 0.0]), &opts());
    let events = match &res {
        Ok(sol) => sol.events.clone(),
        Err(SolveError::Run(inc)) => {
            assert!(matches!(inc.error, RunError::Chattering { .. }), "{}", inc.error);
            inc.solution.events.clone()
        }
        Err(err) => panic!("{err}"),
    };
    assert!(events.iter().all(|ev| ev.kind == EventKind::Reset), "{events:?}");
    let r = resets(&events);
    let exact = ball.impact_times(h0, r.len());
    for (k, (t, te)) in r.iter().zip(&exact).enumerate() {
        assert!((t - te).abs() < 1e-9, "impact {k}: {t} vs {te}");
    }
    // every impact before t_end: the flights up to 1e-6 from tz
    if res.is_ok() {
        let n = ball.impact_times(h0, 200).into_iter().filter(|&t| t < tz - 1e-6).count();
        assert_eq!(r.len(), n);
    }
}

/// Backward with a unilateral contact: a contact's closing, its force and
/// the Zeno rule are defined in forward time (the engine integrates
/// `s = −t`, where the declared normal velocity has the wrong sign), so a
/// backward span is refused before any step with a typed error naming the
/// contact, at rest on the floor or in flight (found by this attack: the
/// ball chattered through the floor at t0, and a dropped ball ended in
/// `Chattering` at the accumulation).
#[test]
fn backward_with_a_unilateral_contact_is_refused_by_name() {
    let ball = BouncingBall::new(G, 0.5);
    for x0 in [[0.0, 0.0], [0.5, 0.0]] {
        match solve(&ball, Method::Dopri5, (0.0, -1.0), SVector::from(x0), &opts()) {
            Err(SolveError::Setup(filippov::SetupError::BackwardContact { name })) => assert_eq!(name, "floor"),
            other => panic!("{x0:?}: {other:?}"),
        }
    }
}

/// A reset map that leaves the ball moving into the floor (a negative
/// restitution, `v⁺ = 0.5 v⁻ < 0` at the gap's zero): the unilateral
/// constraint `h ≥ 0` is violated from the impact on. A typed error at
/// the impact, or a trajectory that stays on the admissible side: never a
/// ball that silently falls through the floor for ever.
#[test]
fn a_reset_into_the_floor_is_not_accepted_silently() {
    let ball = BouncingBall::new(G, -0.5);
    let t1 = (4.0f64 / G).sqrt();
    match solve(&ball, Method::Dopri5, (0.0, 2.0), SVector::from([2.0, 0.0]), &opts()) {
        Err(SolveError::Run(inc)) => {
            assert!(
                matches!(&inc.error, RunError::ResetIntoObstacle { name, velocity, .. } if name == "floor" && *velocity < 0.0),
                "{}",
                inc.error
            );
            assert!((inc.error.t() - t1).abs() < 1e-12, "{}", inc.error);
            assert!(inc.solution.x.iter().all(|x| x[0] >= -1e-12), "below the floor before the error");
        }
        other => panic!("{other:?}"),
    }
}

/// Bitwise reflection with resets ("a backward run of a time-invariant
/// model from `(t0, x0)` is, point for point and bit for bit, the
/// reflection of the forward run of the reversed field from `(−t0, x0)`:
/// the same steps, the same events"): a ball on a plain (not unilateral)
/// reset floor, e = 0.5, backward from t0 = 0.3 over 1.5, against the
/// reversed field `x' = −v, v' = g` forward from −0.3: two impacts each,
/// every output point and event (both sides) equal bit for bit.
#[test]
fn backward_run_with_resets_is_the_reflected_forward_run_bitwise() {
    let e = 0.5;
    let make = |sign: f64| {
        let mut guards = Guards::new();
        guards.add(Guard::reset("floor").affine(vec![(0, 1.0)]).direction(Direction::Falling));
        ModelFn::new(move |_t, x: &SVector<f64, 2>, _m, dx: &mut SVector<f64, 2>| {
            dx[0] = sign * x[1];
            dx[1] = -sign * G;
        })
        .declare(guards)
        .guard_fn(|_, _, x, _| x[0])
        .reset_fn(move |_, _, x, _, _| x[1] *= -e)
    };
    let (fwd_field, rev_field) = (make(1.0), make(-1.0));
    let x0 = SVector::from([2.0, 0.0]);
    let back = solve(&fwd_field, Method::Dopri5, (0.3, -1.2), x0, &opts()).unwrap();
    let refl = solve(&rev_field, Method::Dopri5, (-0.3, 1.2), x0, &opts()).unwrap();
    assert_eq!(resets(&refl.events).len(), 2, "{:?}", refl.events);
    assert_eq!(back.t.len(), refl.t.len());
    for (i, ((tb, xb), (tr, xr))) in back.t.iter().zip(&back.x).zip(refl.t.iter().zip(&refl.x)).enumerate() {
        assert!(*tb == -tr && xb == xr, "point {i}: ({tb}, {xb:?}) vs ({tr}, {xr:?})");
    }
    assert_eq!(back.events.len(), refl.events.len());
    for (eb, er) in back.events.iter().zip(&refl.events) {
        assert!(
            eb.t == -er.t && eb.kind == er.kind && eb.x == er.x && eb.x_after() == er.x_after(),
            "{eb:?} vs {er:?}"
        );
    }
}

/// A jump across a terminal guard does not end the run (documented): x' = 1,
/// the reset at `x = 1` sets `x = 2`, jumping over the terminal surface
/// `x = 1.5`; the terminal surface `x = 2.5`, crossed by the flow, ends it
/// at `t = 1.5` with `x = 2.5` (linear: exact to rounding).
#[test]
fn a_jump_across_a_terminal_guard_does_not_end_the_run_a_crossing_does() {
    let mut guards = Guards::new();
    let jump = guards.add(Guard::reset("jump").affine(vec![(0, 1.0)]).direction(Direction::Rising));
    let over = guards.add(Guard::terminal("over").affine(vec![(0, 1.0)]));
    let wall = guards.add(Guard::terminal("wall").affine(vec![(0, 1.0)]));
    let model = ModelFn::new(|_t, _x: &SVector<f64, 1>, _m, dx: &mut SVector<f64, 1>| dx[0] = 1.0)
        .declare(guards)
        .guard_fn(move |id, _, x, _| {
            if id == jump {
                x[0] - 1.0
            } else if id == over {
                x[0] - 1.5
            } else {
                x[0] - 2.5
            }
        })
        .reset_fn(|_, _, x, _, _| x[0] += 1.0);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.0]), &opts()).unwrap();
    assert_eq!(resets(&sol.events), [1.0], "{:?}", sol.events);
    let (t, x) = sol.last().unwrap();
    assert!(matches!(sol.terminated, Some((tt, g)) if g == wall && (tt - 1.5).abs() < 1e-12), "{:?}", sol.terminated);
    assert!((t - 1.5).abs() < 1e-12 && (x[0] - 2.5).abs() < 1e-12, "{t} {x:?}");
}

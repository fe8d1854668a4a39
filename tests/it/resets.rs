//! Resets, impacts, Zeno accumulation, lift-off and the caller's actions
//! against the closed forms of docs/exact-references.md ("Resets and
//! impacts", R1–R7), property tests of them, and the order of a jump's
//! stages at one instant (src/events/jump.rs module docs).
//!
//! Why the tolerances are tight: between events every motion here is a
//! polynomial of degree ≤ 3 in time (free flight, a table ramp, a relay
//! under a constant force), which every method of order ≥ 3 integrates
//! exactly; what is left is rounding and the location's few ulp per event.
//! The harmonic slips (R4) and the `u += 2` decay (R5) are integrated to
//! `tight()` (rtol 1e-12): their bound is a few hundred times rtol over the
//! run (1e-9).

use std::cell::Cell;
use std::f64::consts::PI;

use filippov::elements::coulomb_force;
use filippov::{
    Advance, Direction, DynModel, EventKind, Guard, GuardId, Guards, Method, Mode, ModelFn, Options, Run, RunError,
    Semantics, Side, StopReason,
};
use filippov_problems::{BouncingBall, CoulombOscillator, TableBall};
use nalgebra::SVector;
use proptest::prelude::*;

use crate::common::{METHODS, evs, run_error, solve_stiff as solve, tight, ulp, v1, v2};
use crate::properties::config;

type V2 = SVector<f64, 2>;

/// The times of the events of `kind`.
fn times(sol: &filippov::Solution<nalgebra::Const<2>>, kind: EventKind) -> Vec<f64> {
    sol.events.iter().filter(|ev| ev.kind == kind).map(|ev| ev.t).collect()
}

/// The run of `model` driven by the caller (behind `DynModel`, one engine
/// copy per dimension, as `common::solve`).
fn run2<'a>(model: &'a (impl filippov::Model<N = nalgebra::Const<2>> + 'a), method: Method, span: (f64, f64), x0: V2, o: &Options) -> Run<'a, nalgebra::Const<2>> {
    Run::new_stiff(DynModel::new(model), method, span, x0, o).unwrap_or_else(|e| panic!("{method:?}: {e:?}"))
}

// ---- R1: the bouncing ball -------------------------------------------------

/// The tolerance of an impact or accumulation time `t` of a drop whose
/// flights are parabolas (integrated exactly): each of the ≤ k events is
/// located to 4 ulp of its time and the velocity after it is rounded once,
/// and the sum `Δ̂/(1 − e)` amplifies a relative error of `e` by
/// `1/(1 − e)`: 64 (k + 1)/(1 − e) ulp of `t`.
fn drop_tol(t: f64, k: usize, e: f64) -> f64 {
    64.0 * (k as f64 + 1.0) / (1.0 - e).max(1e-3) * ulp(t)
}

/// R1, h0 = 2, g = 9.81, e = 0.7: the impacts at the closed-form times, the
/// accumulation at t₁(1 + e)/(1 − e) (within 1e-9, the brief's bound; the
/// derived bound `drop_tol` is far tighter and is what is asserted), then
/// exactly at rest with no further event.
fn ball_drop_is_exact(method: Method) {
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = BouncingBall::new(g, e);
    let o = if method == Method::Rk4 { tight().fixed_step(1e-3) } else { tight() };
    let sol = ok!(solve(&ball, method, (0.0, 10.0), v2(h0, 0.0), &o), method);
    let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
    let n = kinds.iter().take_while(|k| **k == EventKind::Reset).count();
    assert!((1..=60).contains(&n), "{method:?}: {n} impacts before the jump");
    assert_eq!(kinds.len(), n + 1, "{method:?}: nothing after the Zeno jump: {:?}", evs(&sol.events));
    assert_eq!(kinds[n], EventKind::Zeno, "{method:?}");
    let exact = ball.impact_times(h0, n);
    let mut worst = 0.0f64;
    for (k, (ev, te)) in sol.events.iter().zip(&exact).enumerate() {
        worst = worst.max((ev.t - te).abs());
        assert!((ev.t - te).abs() <= drop_tol(*te, k, e), "{method:?} impact {k}: {} vs {te}", ev.t);
        // the impact is at the floor, and its velocity reversed times e
        assert_eq!(ev.x[0], 0.0, "{method:?} impact {k} projected onto the floor");
        assert_eq!(ev.x_after()[1], -e * ev.x[1], "{method:?} impact {k}: v⁺ = −e v⁻");
    }
    let zeno = &sol.events[n];
    let tz = ball.zeno_time(h0);
    assert!((zeno.t - tz).abs() <= drop_tol(tz, n, e).min(1e-9), "{method:?} zeno {} vs {tz}", zeno.t);
    assert_eq!(zeno.side_after, Side::Contact);
    assert_eq!(zeno.x_after(), [0.0, 0.0]);
    // at rest exactly from t∞ on, at every output point
    let k = sol.t.iter().position(|&t| t >= zeno.t).unwrap();
    assert!(sol.x[k..].iter().all(|x| x[0] == 0.0 && x[1] == 0.0), "{method:?}: at rest after the jump");
    assert_eq!(sol.last().unwrap().0, 10.0);
    eprintln!("{method:?}: {n} impacts, worst impact error {worst:e}, zeno error {:e}", zeno.t - tz);
}

#[test]
fn ball_drop_is_exact_with_rk4() {
    ball_drop_is_exact(Method::Rk4);
}

// ---- R2: DifferentialEquations.jl's ball (e = 1) ----------------------------

/// R2: with e = 1 (DiffEq's `u[2] = -u[2]`, from u0 = [50, 0]) the impacts
/// fall at t₁, 3t₁, 5t₁, …: 100 of them, no Zeno jump (the flights do not
/// shrink), no chattering, each within `drop_tol` of (2k − 1)t₁ with the
/// `1/(1 − e)` factor capped (e = 1 sums nothing).
fn elastic_ball_bounces_at_odd_multiples_of_t1(method: Method) {
    let (g, h0) = (9.81f64, 50.0f64);
    let t1 = (2.0 * h0 / g).sqrt();
    let ball = BouncingBall::new(g, 1.0);
    let sol = ok!(solve(&ball, method, (0.0, 200.0 * t1), v2(h0, 0.0), &tight()), method);
    let resets = times(&sol, EventKind::Reset);
    assert_eq!(resets.len(), 100, "{method:?}: {:?}", &evs(&sol.events)[..5.min(sol.events.len())]);
    assert_eq!(resets.len(), sol.events.len(), "{method:?}: only impacts");
    let mut worst = 0.0f64;
    for (k, t) in resets.iter().enumerate() {
        let exact = (2 * k + 1) as f64 * t1;
        worst = worst.max((t - exact).abs() / ulp(exact));
        // e = 1: no series to sum, the k events' location errors only
        assert!((t - exact).abs() <= 64.0 * (k as f64 + 1.0) * ulp(exact), "{method:?} impact {k}: {t} vs {exact}");
    }
    // the energy is conserved: back at h0 at rest at 200 t₁ (an even multiple)
    let (_, x) = sol.last().unwrap();
    assert!((x[0] - h0).abs() <= 1e-9 * h0 && x[1].abs() <= 1e-9 * g * t1, "{method:?}: {x:?}");
    eprintln!("{method:?}: 100 elastic impacts, worst {worst:.1} ulp");
}

/// R2: `terminal_after("floor", 2)` (DiffEq's `terminate!` in the second
/// impact's affect) ends the run at the second impact, 3t₁, as a terminal
/// event: `Solution::terminated` and `StopReason::Terminal`.
fn elastic_ball_terminates_at_the_second_impact(method: Method) {
    let (g, h0) = (9.81f64, 50.0f64);
    let t1 = (2.0 * h0 / g).sqrt();
    let ball = BouncingBall::new(g, 1.0);
    let o = tight().terminal_after("floor", 2);
    let sol = ok!(solve(&ball, method, (0.0, 100.0), v2(h0, 0.0), &o), method);
    let (te, guard) = sol.terminated.expect("terminated");
    assert_eq!(guard, ball.floor());
    assert!((te - 3.0 * t1).abs() <= 128.0 * ulp(3.0 * t1), "{method:?}: {te} vs {}", 3.0 * t1);
    let end = sol.ending().expect("an ending");
    assert_eq!(end.reason, StopReason::Terminal { guard: ball.floor() });
    assert_eq!(end.t, te);
    assert_eq!(sol.last().unwrap().0, te, "{method:?}: the output ends at the terminal event");
    assert_eq!(times(&sol, EventKind::Reset).len(), 2, "{method:?}: {:?}", evs(&sol.events));
}

// ---- R3: the table ---------------------------------------------------------

/// R3: resting on the table from t0, lift-off at t_L = (a0 + g)/j to 8 ulp;
/// on the table the gap and relative velocity are exactly 0; after it the
/// free flight from rest under y'' = j(t − t_L) is y = j(t − t_L)³/6,
/// w = j(t − t_L)²/2 (a cubic: integrated exactly; the error is the
/// location's δ times w, plus rounding: 1e-12 (1 + |y|)), and it never
/// comes back (no event after the lift-off).
fn table_lift_off_and_cubic_flight(method: Method) {
    let (g, a0, j) = (9.81, 1.0, 2.0);
    let ball = TableBall::new(g, 0.5, a0, j);
    let t_end = 8.0;
    let o = tight().uniform_grid(0.0, t_end, 0.01);
    let sol = ok!(solve(&ball, method, (0.0, t_end), v2(0.0, 0.0), &o), method);
    let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
    assert_eq!(kinds, [EventKind::ContactBegin, EventKind::LiftOff], "{method:?}: {:?}", evs(&sol.events));
    let tl = sol.events[1].t;
    let exact = ball.lift_off_time();
    assert!((tl - exact).abs() <= 8.0 * ulp(exact), "{method:?}: lift-off {tl} vs {exact}");
    let mut worst = 0.0f64;
    for (t, x) in sol.t.iter().zip(&sol.x) {
        if *t <= exact {
            assert_eq!((x[0], x[1]), (0.0, 0.0), "{method:?}: on the table at {t}");
        } else {
            let tau = t - exact;
            let (y, w) = (j * tau.powi(3) / 6.0, j * tau * tau / 2.0);
            let err = (x[0] - y).abs().max((x[1] - w).abs());
            worst = worst.max(err);
            assert!(err <= 1e-12 * (1.0 + y.abs()), "{method:?} at {t}: {x:?} vs ({y}, {w})");
        }
    }
    eprintln!("{method:?}: lift-off error {:e}, flight worst {worst:e}", tl - exact);
}

// ---- R4: a block stuck on a belt hit by an impulse --------------------------

/// The belt of R4: m = k = 1 (ω = 1), Fc = 0.5, Fs = 1, vb = 0.2; the block
/// stuck from x = 0 at t = 0, hit at t_i = 2 (x_i = vb t_i = 0.4).
const BELT: (f64, f64, f64, f64, f64) = (1.0, 1.0, 0.5, 1.0, 0.2);
const T_HIT: f64 = 2.0;

/// R4's closed form: the slip after a velocity jump `jv` at `x_i`, until
/// the relative velocity is zero again: (its duration, the position there).
fn belt_slip(x_i: f64, jv: f64) -> (f64, f64) {
    let (m, k, fc, fs, vb) = BELT;
    let w = (k / m).sqrt();
    let s = jv.signum();
    let centre = -s * fc / k;
    let (a, v) = (x_i - centre, vb + jv);
    let r = (w * a).hypot(v);
    let phi = (w * a).atan2(v);
    let alpha = (vb / r).acos();
    // the first θ > φ with cos θ = vb/R
    let theta = [-alpha, alpha, 2.0 * PI - alpha, 2.0 * PI + alpha]
        .into_iter()
        .filter(|&th| th > phi + 1e-12)
        .fold(f64::INFINITY, f64::min);
    let x_e = centre + r / w * theta.sin();
    assert!((k * x_e).abs() <= fs, "test values: the block sticks again ({x_e})");
    ((theta - phi) / w, x_e)
}

/// The expected log after the hit: stick end at t_i, stick begin after the
/// slip, stick end again where the spring reaches Fs (if before `t_end`).
fn check_belt_log(sol: &filippov::Solution<nalgebra::Const<2>>, jv: f64, t_end: f64, what: &str) {
    let (_, k, _, fs, vb) = BELT;
    let (tau, x_e) = belt_slip(vb * T_HIT, jv);
    let t_s = T_HIT + tau;
    let t_release = t_s + (fs / k - x_e) / vb;
    let stick: Vec<(f64, EventKind)> = sol
        .events
        .iter()
        .filter(|ev| matches!(ev.kind, EventKind::StickBegin | EventKind::StickEnd))
        .map(|ev| (ev.t, ev.kind))
        .collect();
    let mut expect = vec![(0.0, EventKind::StickBegin), (T_HIT, EventKind::StickEnd), (t_s, EventKind::StickBegin)];
    if t_release < t_end {
        expect.push((t_release, EventKind::StickEnd));
    }
    assert_eq!(stick.len(), expect.len(), "{what}: {:?} vs {expect:?}", evs(&sol.events));
    for ((t, kd), (te, ke)) in stick.iter().zip(&expect) {
        assert_eq!(kd, ke, "{what}: {stick:?} vs {expect:?}");
        // the slip is a harmonic arc integrated to rtol 1e-12: 1e-9
        assert!((t - te).abs() <= 1e-9, "{what}: {kd:?} at {t} vs {te}");
    }
    let ev = sol.events.iter().find(|ev| ev.kind == EventKind::StickBegin && ev.t > T_HIT).unwrap();
    assert!((ev.x[0] - x_e).abs() <= 1e-9, "{what}: stuck at {} vs {x_e}", ev.x[0]);
}

/// R4 through `Run::modify`: the impulse is the caller's change at t_i.
fn belt_impulse_by_modify(method: Method) {
    let (m, k, fc, fs, vb) = BELT;
    let belt = CoulombOscillator::new(m, k, 0.0, fc, fs, vb);
    for jv in [0.3, -0.5, 0.05] {
        let t_end = 9.0;
        let mut run = run2(&belt, method, (0.0, t_end), v2(0.0, vb), &tight());
        assert!(matches!(run.advance_to(T_HIT).unwrap(), Advance::Reached { .. }));
        assert!(run.modify(|x, _| x[1] += jv / m).unwrap());
        run.run_to_end().unwrap();
        let sol = run.finish().unwrap();
        let actions = times(&sol, EventKind::Action);
        assert_eq!(actions, [T_HIT], "{method:?}");
        check_belt_log(&sol, jv, t_end, &format!("{method:?} modify J = {jv}"));
    }
}

/// The belt of R4 with the impulse as a time guard `t − t_i` whose reset
/// adds `jv` to the velocity.
fn kicked_belt(jv: f64) -> impl filippov::Model<N = nalgebra::Const<2>> {
    let (m, k, fc, fs, vb) = BELT;
    let mut guards = Guards::new();
    let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
    let kick = guards.add(Guard::reset("kick").direction(Direction::Rising));
    ModelFn::new(move |_t, x: &V2, mode: &Mode, dx: &mut V2| {
        dx[0] = x[1];
        dx[1] = (-k * x[0] - coulomb_force(mode, slip, fc, fs)) / m;
    })
    .declare(guards)
    .guard_fn(move |id, t, x: &V2, _m| if id == slip { x[1] - vb } else { t - T_HIT })
    .reset_fn(move |id: GuardId, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| {
        if id == kick {
            x[1] += jv / m;
        }
    })
}

/// R4 through a reset guard on `t − t_i`.
fn belt_impulse_by_time_guard(method: Method) {
    let vb = BELT.4;
    for jv in [0.3, -0.5, 0.05] {
        let t_end = 9.0;
        let model = kicked_belt(jv);
        let sol = ok!(solve(&model, method, (0.0, t_end), v2(0.0, vb), &tight()), (method, jv));
        let resets = times(&sol, EventKind::Reset);
        assert_eq!(resets.len(), 1, "{method:?}: {:?}", evs(&sol.events));
        assert!((resets[0] - T_HIT).abs() <= ulp(T_HIT), "{method:?}: kick at {}", resets[0]);
        check_belt_log(&sol, jv, t_end, &format!("{method:?} reset J = {jv}"));
    }
}

// ---- R5: actions ------------------------------------------------------------

/// R5, DiffEq's `u += 2` at the zero of `t − 2.95` for u' = −u + sin t,
/// u(0) = 1: u = 1.5e^{−t} + (sin t − cos t)/2, plus 2e^{−(t − 2.95)} after;
/// the observer at 2.95 to an ulp, both sides output, the end to 1e-9.
fn diffeq_u_plus_two(method: Method) {
    let ta = 2.95;
    let mut guards = Guards::new();
    guards.add(Guard::observer("t295").direction(Direction::Rising));
    let model = ModelFn::new(|t, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>| dx[0] = -x[0] + t.sin())
        .declare(guards)
        .guard_fn(move |_id, t, _x: &SVector<f64, 1>, _m| t - ta);
    let u = |t: f64| 1.5 * (-t).exp() + (t.sin() - t.cos()) / 2.0;
    let mut run = Run::new_stiff(DynModel::new(&model), method, (0.0, 10.0), v1(1.0), &tight()).unwrap();
    let Advance::Event { .. } = run.next_event().unwrap() else { panic!("{method:?}: the observer's event") };
    let te = run.t();
    assert!((te - ta).abs() <= ulp(ta), "{method:?}: {te}");
    assert!(run.modify(|x, _| x[0] += 2.0).unwrap());
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    let k = sol.t.iter().position(|&t| t == te).unwrap();
    assert_eq!(sol.t[k + 1], te, "{method:?}: both sides at {te}");
    assert_eq!(sol.x[k + 1][0], sol.x[k][0] + 2.0);
    assert!((sol.x[k][0] - u(te)).abs() <= 1e-10, "{method:?}: before {}", sol.x[k][0]);
    let (t, x) = sol.last().unwrap();
    let exact = u(t) + 2.0 * (-(t - ta)).exp();
    assert!((x[0] - exact).abs() <= 1e-9, "{method:?}: {} vs {exact}", x[0]);
    let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
    assert_eq!(kinds, [EventKind::Observer, EventKind::Action], "{method:?}");
}

/// R5, a parameter changed by the caller: x' = −p x, p = 1 then 3 from
/// t = 1 (a `Cell` shared with the model): x = e^{−1} e^{−3(t − 1)}.
fn parameter_change_in_modify(method: Method) {
    let p = Cell::new(1.0);
    let model = ModelFn::new(|_t, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>| dx[0] = -p.get() * x[0]);
    let mut run = Run::new_stiff(DynModel::new(&model), method, (0.0, 2.0), v1(1.0), &tight()).unwrap();
    assert!(matches!(run.advance_to(1.0).unwrap(), Advance::Reached { .. }));
    assert!(run.modify(|_, _| p.set(3.0)).unwrap());
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    for (t, x) in sol.t.iter().zip(&sol.x) {
        let exact = if *t <= 1.0 { (-t).exp() } else { (-1.0f64).exp() * (-3.0 * (t - 1.0)).exp() };
        assert!((x[0] - exact).abs() <= 1e-11, "{method:?} at {t}: {} vs {exact}", x[0]);
    }
    assert_eq!(sol.last().unwrap().0, 2.0);
}

/// R5, both sides saved with a grid: every grid point, and at every impact
/// its left value then its right value, in time order.
fn save_events_with_a_grid(method: Method) {
    let (g, e, h0) = (9.81, 0.5, 1.0);
    let ball = BouncingBall::new(g, e);
    let o = tight().uniform_grid(0.0, 2.0, 0.05).save_events(true);
    let sol = ok!(solve(&ball, method, (0.0, 2.0), v2(h0, 0.0), &o), method);
    assert!(sol.t.windows(2).all(|w| w[0] <= w[1]), "{method:?}: time order");
    for k in 0..=40 {
        let tg = f64::from(k) * 0.05;
        assert!(sol.t.iter().any(|&t| (t - tg).abs() <= 1e-12), "{method:?}: grid point {tg}");
    }
    let impacts: Vec<_> = sol.events.iter().filter(|ev| ev.kind == EventKind::Reset).collect();
    assert!(impacts.len() >= 3, "{method:?}");
    for ev in impacts {
        let k = sol.t.iter().position(|&t| t == ev.t).unwrap_or_else(|| panic!("{method:?}: no point at {}", ev.t));
        assert_eq!(sol.t[k + 1], ev.t, "{method:?}: two points at {}", ev.t);
        assert_eq!(sol.x[k].as_slice(), ev.x.as_slice(), "{method:?}: left value first");
        assert_eq!(sol.x[k + 1].as_slice(), ev.x_after(), "{method:?}: then the right value");
        assert!(sol.x[k][1] < 0.0 && sol.x[k + 1][1] > 0.0);
    }
}

/// R5, "terminal after the 3rd occurrence": of an observer (x of the unit
/// oscillator: zeros π/2, 3π/2, 5π/2) and of a switching surface (the relay
/// x'' = −sgn x from (1, 0): crossings √2, 3√2, 5√2).
fn terminal_after_the_third(method: Method) {
    let mut guards = Guards::new();
    let obs = guards.add(Guard::observer("x").affine(vec![(0, 1.0)]));
    let osc = ModelFn::new(|_t, x: &V2, _m: &Mode, dx: &mut V2| (dx[0], dx[1]) = (x[1], -x[0]))
        .declare(guards)
        .guard_fn(|_id, _t, x: &V2, _m| x[0]);
    let o = tight().terminal_after("x", 3);
    let sol = ok!(solve(&osc, method, (0.0, 20.0), v2(1.0, 0.0), &o), method);
    let (te, guard) = sol.terminated.expect("terminated");
    assert_eq!(guard, obs);
    assert!((te - 2.5 * PI).abs() <= 1e-9, "{method:?}: {te}");
    assert_eq!(times(&sol, EventKind::Observer).len(), 3);

    let mut guards = Guards::new();
    let s = guards.add(Guard::switching("s").affine(vec![(0, 1.0)]));
    let relay = ModelFn::new(move |_t, x: &V2, m: &Mode, dx: &mut V2| (dx[0], dx[1]) = (x[1], -m.sgn(s)))
        .declare(guards)
        .guard_fn(|_id, _t, x: &V2, _m| x[0]);
    let o = tight().terminal_after("s", 3);
    let sol = ok!(solve(&relay, method, (0.0, 20.0), v2(1.0, 0.0), &o), method);
    let (te, guard) = sol.terminated.expect("terminated");
    assert_eq!(guard, s);
    // piecewise parabolas: exact to the location, a few ulp per event
    let exact = 5.0 * 2f64.sqrt();
    assert!((te - exact).abs() <= 64.0 * ulp(exact), "{method:?}: {te} vs {exact}");
    assert_eq!(times(&sol, EventKind::Cross).len(), 3);
    assert_eq!(sol.ending().unwrap().reason, StopReason::Terminal { guard: s });
}

// ---- R7: the order at one instant -------------------------------------------

/// x0' = 1, x1' = 0; two reset guards on x0 − 1 (both at t = 1), `a`:
/// x1 ← 2x1 + 1, `b`: x1 ← 3x1, declared in `order`. Applied in declaration
/// order, each to the result of the one before: (a, b) gives 3, (b, a) 1.
fn two_resets(order: [&'static str; 2]) -> impl filippov::Model<N = nalgebra::Const<2>> {
    let mut guards = Guards::new();
    let first = guards.add(Guard::reset(order[0]).affine(vec![(0, 1.0)]).direction(Direction::Rising));
    guards.add(Guard::reset(order[1]).affine(vec![(0, 1.0)]).direction(Direction::Rising));
    let a_first = order[0] == "a";
    ModelFn::new(|_t, _x: &V2, _m: &Mode, dx: &mut V2| (dx[0], dx[1]) = (1.0, 0.0))
        .declare(guards)
        .guard_fn(|_id, _t, x: &V2, _m| x[0] - 1.0)
        .reset_fn(move |id: GuardId, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| {
            let is_a = (id == first) == a_first;
            x[1] = if is_a { 2.0 * x[1] + 1.0 } else { 3.0 * x[1] };
        })
}

fn two_resets_at_one_instant_in_declaration_order(method: Method) {
    for (order, x1) in [(["a", "b"], 3.0), (["b", "a"], 1.0)] {
        let sol = ok!(solve(&two_resets(order), method, (0.0, 2.0), v2(0.0, 0.0), &tight()), method);
        let resets: Vec<(usize, EventKind)> = sol.events.iter().map(|ev| (ev.guard.index(), ev.kind)).collect();
        assert_eq!(resets, [(0, EventKind::Reset), (1, EventKind::Reset)], "{method:?} {order:?}");
        assert!(sol.events.iter().all(|ev| ev.t == sol.events[0].t));
        assert!((sol.events[0].t - 1.0).abs() <= ulp(1.0));
        let (_, x) = sol.last().unwrap();
        assert_eq!(x[1], x1, "{method:?} {order:?}: resets in declaration order");
        assert_eq!(sol.events[1].x_after()[1], x1);
    }
}

/// A block sliding on a rough floor toward a wall (Fc = 1, no spring), from
/// x = −1 at speed 2: x = −1 + 2t − t²/2 reaches the wall at t = 2 − √2
/// with v = √2; the impact with e = 0 leaves v = 0 on the friction
/// surface, where nothing pushes: it sticks at the instant of the impact
/// (reset, then stick begin, same time) and stays.
fn plastic_impact_sticks_at_once(method: Method) {
    let mut guards = Guards::new();
    let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
    let wall = guards.add(Guard::reset("wall").affine(vec![(0, 1.0)]).direction(Direction::Rising));
    let model = ModelFn::new(move |_t, x: &V2, mode: &Mode, dx: &mut V2| {
        (dx[0], dx[1]) = (x[1], -coulomb_force(mode, slip, 1.0, 1.5));
    })
    .declare(guards)
    .guard_fn(move |id, _t, x: &V2, _m| if id == slip { x[1] } else { x[0] })
    .reset_fn(|_id, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| x[1] *= -0.0);
    let sol = ok!(solve(&model, method, (0.0, 5.0), v2(-1.0, 2.0), &tight()), method);
    let got: Vec<(usize, EventKind)> = sol.events.iter().map(|ev| (ev.guard.index(), ev.kind)).collect();
    assert_eq!(got, [(wall.index(), EventKind::Reset), (slip.index(), EventKind::StickBegin)], "{method:?}: {:?}", evs(&sol.events));
    let tw = 2.0 - 2f64.sqrt();
    assert!((sol.events[0].t - tw).abs() <= 16.0 * ulp(tw), "{method:?}: {} vs {tw}", sol.events[0].t);
    assert_eq!(sol.events[1].t, sol.events[0].t);
    let (_, x) = sol.last().unwrap();
    assert_eq!((x[0], x[1]), (0.0, 0.0), "{method:?}: stuck at the wall");
}

/// x' = 1, y' = −sgn y (y = 0 attracts from both sides); a reset at
/// x = 0.5 puts y at 0 exactly: sliding begins at the reset's instant
/// (without it, at t = 1). With y' = +1 instead (both fields point up) the
/// reset from y < 0 to 0 crosses: `cross` logged at the jump, then nothing.
fn reset_onto_a_relay_surface(method: Method) {
    for attract in [true, false] {
        let mut guards = Guards::new();
        let y = guards.add(Guard::switching("y").affine(vec![(1, 1.0)]));
        let kick = guards.add(Guard::reset("kick").affine(vec![(0, 1.0)]).direction(Direction::Rising));
        let model = ModelFn::new(move |_t, _x: &V2, m: &Mode, dx: &mut V2| {
            (dx[0], dx[1]) = (1.0, if attract { -m.sgn(y) } else { 1.0 });
        })
        .declare(guards)
        .guard_fn(move |id, _t, x: &V2, _m| if id == y { x[1] } else { x[0] - 0.5 })
        .reset_fn(|_id, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| x[1] = 0.0);
        let y0 = if attract { 1.0 } else { -1.0 };
        let sol = ok!(solve(&model, method, (0.0, 3.0), v2(0.0, y0), &tight()), method);
        let got: Vec<(usize, EventKind)> = sol.events.iter().map(|ev| (ev.guard.index(), ev.kind)).collect();
        let second = if attract { EventKind::SlideBegin } else { EventKind::Cross };
        assert_eq!(got, [(kick.index(), EventKind::Reset), (y.index(), second)], "{method:?}: {:?}", evs(&sol.events));
        assert!((sol.events[0].t - 0.5).abs() <= ulp(0.5));
        assert_eq!(sol.events[1].t, sol.events[0].t);
        let (_, x) = sol.last().unwrap();
        let ye = if attract { 0.0 } else { 2.5 };
        assert!((x[1] - ye).abs() <= 1e-14, "{method:?}: y(3) = {} vs {ye}", x[1]);
    }
}

per_method! {
    ball_drop_is_exact,
    elastic_ball_bounces_at_odd_multiples_of_t1,
    elastic_ball_terminates_at_the_second_impact,
    table_lift_off_and_cubic_flight,
    belt_impulse_by_modify,
    belt_impulse_by_time_guard,
    diffeq_u_plus_two,
    parameter_change_in_modify,
    save_events_with_a_grid,
    terminal_after_the_third,
    two_resets_at_one_instant_in_declaration_order,
    plastic_impact_sticks_at_once,
    reset_onto_a_relay_surface,
}

// ---- R6: property tests -----------------------------------------------------

proptest! {
    #![proptest_config(config(24))]

    /// R6: random drops (e ∈ [0.2, 0.9], h0 ∈ [0.1, 10], g ∈ [1, 20]): every
    /// impact and the accumulation within `drop_tol`, nothing after it.
    #[test]
    fn random_drops_are_exact(e in 0.2f64..0.9, h0 in 0.1f64..10.0, g in 1.0f64..20.0) {
        let ball = BouncingBall::new(g, e);
        let tz = ball.zeno_time(h0);
        for method in METHODS {
            let sol = match solve(&ball, method, (0.0, 2.0 * tz), v2(h0, 0.0), &tight()) {
                Ok(s) => s,
                Err(err) => return Err(TestCaseError::fail(format!("{method:?}: {err:?}"))),
            };
            let n = sol.events.iter().take_while(|ev| ev.kind == EventKind::Reset).count();
            prop_assert!((1..=60).contains(&n), "{:?}: {} impacts", method, n);
            prop_assert_eq!(sol.events.len(), n + 1, "{:?}: {:?}", method, evs(&sol.events));
            prop_assert_eq!(sol.events[n].kind, EventKind::Zeno);
            for (k, (ev, te)) in sol.events.iter().zip(ball.impact_times(h0, n)).enumerate() {
                prop_assert!((ev.t - te).abs() <= drop_tol(te, k, e), "{:?} impact {}: {} vs {}", method, k, ev.t, te);
            }
            let t = sol.events[n].t;
            prop_assert!((t - tz).abs() <= drop_tol(tz, n, e), "{:?}: zeno {} vs {}", method, t, tz);
            let (_, x) = sol.last().unwrap();
            prop_assert_eq!((x[0], x[1]), (0.0, 0.0));
        }
    }

    /// R6: a block on a belt of speed vb under a constant load F0 with
    /// |F0| < Fc (both slip fields point at the belt speed: it sticks and
    /// stays), its velocity reset at t_r to a random value, a third of the
    /// time exactly vb (onto the friction surface). Closed form: from v the
    /// relative velocity reaches 0 after |v − vb|/(Fc − s F0), s its sign;
    /// the log is the sequence of R6 (stick begin, reset, stick end or a
    /// crossing, stick begin), nothing missed or duplicated.
    #[test]
    fn random_resets_onto_a_friction_surface(
        fc in 0.5f64..1.0,
        load in -0.45f64..0.45,
        vb in -1.0f64..1.0,
        dv0 in prop_oneof![-2.0f64..-0.1, 0.1f64..2.0],
        t_r in 0.1f64..3.0,
        land in prop_oneof![Just(0.0f64), -2.0f64..-0.1, 0.1f64..2.0],
    ) {
        let f0 = load * fc;
        let mut guards = Guards::new();
        let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
        let hit = guards.add(Guard::reset("hit").direction(Direction::Rising));
        let model = ModelFn::new(move |_t, x: &V2, mode: &Mode, dx: &mut V2| {
            (dx[0], dx[1]) = (x[1], f0 - coulomb_force(mode, slip, fc, 1.5 * fc));
        })
        .declare(guards)
        .guard_fn(move |id, t, x: &V2, _m| if id == slip { x[1] - vb } else { t - t_r })
        .reset_fn(move |_id, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| x[1] = vb + land);
        let reach = |dv: f64| dv.abs() / (fc - dv.signum() * f0);
        let t_star = reach(dv0);
        prop_assume!((t_star - t_r).abs() > 1e-6);
        let (s, h) = (slip.index(), hit.index());
        let mut exact: Vec<(f64, usize, EventKind)> = Vec::new();
        if t_star < t_r {
            exact.push((t_star, s, EventKind::StickBegin));
            exact.push((t_r, h, EventKind::Reset));
            if land != 0.0 {
                exact.push((t_r, s, EventKind::StickEnd));
            }
        } else {
            exact.push((t_r, h, EventKind::Reset));
            if land == 0.0 {
                exact.push((t_r, s, EventKind::StickBegin));
            } else if land.signum() != dv0.signum() {
                exact.push((t_r, s, EventKind::Cross));
            }
        }
        if land != 0.0 {
            exact.push((t_r + reach(land), s, EventKind::StickBegin));
        }
        let t_end = t_r + 5.0;
        for method in METHODS {
            let sol = match solve(&model, method, (0.0, t_end), v2(0.0, vb + dv0), &tight()) {
                Ok(s) => s,
                Err(err) => return Err(TestCaseError::fail(format!("{method:?}: {err:?}; exact {exact:?}"))),
            };
            let got = evs(&sol.events);
            prop_assert_eq!(got.len(), exact.len(), "{:?}: got {:?}, exact {:?}", method, got, exact);
            for (g, e) in got.iter().zip(&exact) {
                prop_assert_eq!((g.1, g.2), (e.1, e.2), "{:?}: got {:?}, exact {:?}", method, got, exact);
                // piecewise linear velocity: exact to the location (1e-10)
                prop_assert!((g.0 - e.0).abs() <= 1e-10, "{:?}: {:?} vs {:?}", method, g, e);
            }
            let (_, x) = sol.last().unwrap();
            prop_assert!((x[1] - vb).abs() <= 1e-12, "{:?}: stuck at the end: {}", method, x[1]);
        }
    }
}

// ---- an outside tester's attacks ----------------------------------------------

/// A reset that writes NaN: `NonFiniteReset` naming the time, the guard and
/// the component (not a panic, not a NaN trajectory).
#[test]
fn nan_from_a_reset_is_a_typed_error() {
    let mut guards = Guards::new();
    let floor = guards.add(Guard::reset("floor").affine(vec![(0, 1.0)]).direction(Direction::Falling));
    let model = ModelFn::new(|_t, x: &V2, _m: &Mode, dx: &mut V2| (dx[0], dx[1]) = (x[1], -9.81))
        .declare(guards)
        .guard_fn(|_id, _t, x: &V2, _m| x[0])
        .reset_fn(|_id, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| x[1] = f64::NAN);
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 5.0), v2(2.0, 0.0), &tight()));
    let t1 = (4.0f64 / 9.81).sqrt();
    match &inc.error {
        RunError::NonFiniteReset { t, guard, name, component } => {
            assert!((t - t1).abs() < 1e-12, "{t} vs {t1}");
            assert_eq!((*guard, name.as_str(), *component), (floor, "floor", 1));
        }
        other => panic!("NonFiniteReset expected, got {other:?}"),
    }
}

/// A reset into a state where another guard is NaN (√ of a negative):
/// `NonFiniteGuard` at the reset's time, naming that guard.
#[test]
fn a_reset_into_a_nan_guard_is_a_typed_error() {
    let mut guards = Guards::new();
    guards.add(Guard::reset("back").affine(vec![(0, 1.0)]).direction(Direction::Rising));
    guards.add(Guard::observer("root"));
    let model = ModelFn::new(|_t, _x: &V2, _m: &Mode, dx: &mut V2| (dx[0], dx[1]) = (1.0, 0.0))
        .declare(guards)
        .guard_fn(|id, _t, x: &V2, _m| if id.index() == 0 { x[0] - 1.0 } else { (x[0] + 0.5).sqrt() - 2.0 })
        .reset_fn(|_id, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| x[0] = -1.0);
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 5.0), v2(0.0, 0.0), &tight()));
    match &inc.error {
        RunError::NonFiniteGuard { t, name, .. } => {
            assert!((t - 1.0).abs() <= ulp(1.0), "{t}");
            assert_eq!(name, "root");
        }
        other => panic!("NonFiniteGuard expected, got {other:?}"),
    }
}

/// The accumulation beyond the run's end: no Zeno jump, the impacts before
/// t_end at their closed-form times (t∞ − 1e-3: about 24 of them); just
/// after t∞ the jump happens.
#[test]
fn zeno_time_beyond_t_end() {
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = BouncingBall::new(g, e);
    let tz = ball.zeno_time(h0);
    for method in METHODS {
        let sol = ok!(solve(&ball, method, (0.0, tz - 1e-3), v2(h0, 0.0), &tight()), method);
        assert!(sol.events.iter().all(|ev| ev.kind == EventKind::Reset), "{method:?}: {:?}", evs(&sol.events));
        let exact: Vec<f64> = ball.impact_times(h0, 200).into_iter().filter(|&t| t < tz - 1e-3).collect();
        assert_eq!(sol.events.len(), exact.len(), "{method:?}");
        for (k, (ev, te)) in sol.events.iter().zip(&exact).enumerate() {
            assert!((ev.t - te).abs() <= drop_tol(*te, k, e), "{method:?} impact {k}: {} vs {te}", ev.t);
        }
        let sol = ok!(solve(&ball, method, (0.0, tz + 1e-3), v2(h0, 0.0), &tight()), method);
        assert_eq!(times(&sol, EventKind::Zeno).len(), 1, "{method:?}");
    }
}

/// e ≥ 1: no accumulation (the flights do not shrink), impacts at the
/// closed-form times of the growing series.
#[test]
fn restitution_above_one_grows_without_zeno() {
    let (g, e, h0) = (9.81, 1.2, 1.0);
    let ball = BouncingBall::new(g, e);
    for method in METHODS {
        let sol = ok!(solve(&ball, method, (0.0, 10.0), v2(h0, 0.0), &tight()), method);
        let resets = times(&sol, EventKind::Reset);
        assert_eq!(resets.len(), sol.events.len(), "{method:?}: {:?}", evs(&sol.events));
        let exact: Vec<f64> = ball.impact_times(h0, 50).into_iter().filter(|&t| t < 10.0).collect();
        assert_eq!(resets.len(), exact.len(), "{method:?}");
        for (k, (t, te)) in resets.iter().zip(&exact).enumerate() {
            assert!((t - te).abs() <= 64.0 * (k as f64 + 1.0) * ulp(*te) * e.powi(k as i32), "{method:?} {k}: {t} vs {te}");
        }
    }
}

/// A reset that changes nothing: logged, and the trajectory is the one
/// without it (the unit oscillator, cos t at t = 10 to 1e-9).
#[test]
fn a_reset_that_does_nothing() {
    let mut guards = Guards::new();
    guards.add(Guard::reset("noop").direction(Direction::Rising));
    let model = ModelFn::new(|_t, x: &V2, _m: &Mode, dx: &mut V2| (dx[0], dx[1]) = (x[1], -x[0]))
        .declare(guards)
        .guard_fn(|_id, t, _x: &V2, _m| t - 1.0)
        .reset_fn(|_id, _t, _x: &mut V2, _mem: &mut [i64], _m: &Mode| {});
    for method in METHODS {
        let sol = ok!(solve(&model, method, (0.0, 10.0), v2(1.0, 0.0), &tight()), method);
        assert_eq!(sol.events.len(), 1, "{method:?}: {:?}", evs(&sol.events));
        assert_eq!(sol.events[0].kind, EventKind::Reset);
        let (_, x) = sol.last().unwrap();
        assert!((x[0] - 10f64.cos()).abs() <= 1e-9 && (x[1] + 10f64.sin()).abs() <= 1e-9, "{method:?}: {x:?}");
    }
}

/// Many impacts: the elastic ball from h0 = 1e-3 over 100 s (about 3500
/// impacts, each flight 0.028): no chattering, every impact within the
/// location bound of (2k − 1)t₁.
#[test]
fn thousands_of_elastic_impacts() {
    let (g, h0) = (9.81f64, 1e-3f64);
    let t1 = (2.0 * h0 / g).sqrt();
    let ball = BouncingBall::new(g, 1.0);
    let sol = ok!(solve(&ball, Method::Dopri5, (0.0, 100.0), v2(h0, 0.0), &tight()), "many impacts");
    let resets = times(&sol, EventKind::Reset);
    let n = ((100.0 / t1 + 1.0) / 2.0).floor() as usize;
    assert_eq!(resets.len(), n, "{:?}", &evs(&sol.events)[..3]);
    let mut worst = 0.0f64;
    for (k, t) in resets.iter().enumerate() {
        let exact = (2 * k + 1) as f64 * t1;
        worst = worst.max((t - exact).abs());
        assert!((t - exact).abs() <= 64.0 * (k as f64 + 1.0) * ulp(exact), "impact {k}: {t} vs {exact}");
    }
    eprintln!("{n} elastic impacts, worst error {worst:e}");
}

/// Reset guards under `Semantics::Tanh`: a regularization of the switching
/// surfaces does not touch a reset (the ball's impacts and accumulation
/// are those of the exact run).
#[test]
fn reset_guards_under_tanh_are_not_regularized() {
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = BouncingBall::new(g, e);
    let o = tight().semantics(Semantics::Tanh(1e-3));
    let sol = ok!(solve(&ball, Method::Ros4, (0.0, 10.0), v2(h0, 0.0), &o), "tanh");
    let n = sol.events.iter().take_while(|ev| ev.kind == EventKind::Reset).count();
    for (k, (ev, te)) in sol.events.iter().zip(ball.impact_times(h0, n)).enumerate() {
        assert!((ev.t - te).abs() <= drop_tol(te, k, e), "impact {k}: {} vs {te}", ev.t);
    }
    let z = times(&sol, EventKind::Zeno);
    assert_eq!(z.len(), 1, "{:?}", evs(&sol.events));
    assert!((z[0] - ball.zeno_time(h0)).abs() <= 1e-9);
}

#[test]
fn scratch_double_reset() {
    let (fc, f0, vb, dv0, t_r, land) = (0.6098797366709825, 0.0, 0.0, 0.15170977215826273, 2.552546047874799, 0.0);
    let mut guards = Guards::new();
    let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
    let _hit = guards.add(Guard::reset("hit").direction(Direction::Rising));
    let model = ModelFn::new(move |_t, x: &V2, mode: &Mode, dx: &mut V2| {
        (dx[0], dx[1]) = (x[1], f0 - coulomb_force(mode, slip, fc, 1.5 * fc));
    })
    .declare(guards)
    .guard_fn(move |id, t, x: &V2, _m| if id == slip { x[1] - vb } else { t - t_r })
    .reset_fn(move |_id, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| x[1] = vb + land);
    for method in METHODS {
        let sol = solve(&model, method, (0.0, t_r + 5.0), v2(0.0, vb + dv0), &tight()).unwrap();
        for ev in &sol.events {
            eprintln!("{method:?} {:?} {} {:?} {:?}->{:?} x={:?} after={:?} g={:e}", ev.t, ev.guard.index(), ev.kind, ev.side_before, ev.side_after, ev.x, ev.x_after(), ev.t - t_r);
        }
    }
    // slipping variant: same reset while slipping
    for method in METHODS {
        let sol = solve(&model, method, (0.0, t_r + 5.0), v2(0.0, vb + 5.0), &tight()).unwrap();
        for ev in &sol.events {
            eprintln!("slipping {method:?} {:?} {} {:?} {:?}->{:?} g={:e}", ev.t, ev.guard.index(), ev.kind, ev.side_before, ev.side_after, ev.t - t_r);
        }
    }
}

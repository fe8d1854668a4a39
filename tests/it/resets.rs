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
fn run2<'a>(
    model: &'a (impl filippov::Model<N = nalgebra::Const<2>> + 'a),
    method: Method,
    span: (f64, f64),
    x0: V2,
    o: &Options,
) -> Run<'a, nalgebra::Const<2>> {
    Run::new_stiff(DynModel::new(model), method, span, x0, o).unwrap_or_else(|e| panic!("{method:?}: {e:?}"))
}

// ---- R1: the bouncing ball -------------------------------------------------

/// The relative tolerance of the closed-form runs (`tight()`).
const RTOL: f64 = 1e-12;

/// The tolerance of an event time `t` of a run whose motions between events
/// are polynomials of degree ≤ 3, the `k`-th event (from 0), amplified by
/// `amp` (the accumulation's `1/(1 − e)`; 1 for a single event).
///
/// RK4, DP5, DOP853 integrate such a motion exactly (order ≥ 4) up to
/// rounding: each event is located to 4 ulp of its time (plus the clock's
/// carried ulp), and the rounding of a flight's steps leaves a speed error
/// of `c·ε·v` that an impact carries into every later flight (elastic:
/// v⁺ = −v⁻), so the k-th impact is off by about `k²·c·ε·t₁ ≈ (k/2)·c·ulp(t)`:
/// 64 (k + 1) ulp of t covers both for `c ≤ 128` (measured: `c ≈ 40` for
/// DOP853 on the 100 elastic flights of R2, ratio 20 of 64; below 1 for
/// DP5). A restitution e < 1 damps the carried errors. The sum
/// `Δ̂/(1 − e)` amplifies a relative error of the measured `e` by
/// `1/(1 − e)`.
///
/// Ros4 is not exact there: its Jacobian is a forward difference (relative
/// error ~√ε), which makes it a W-method whose local error on the parabola
/// is not zero but is held by the step-size controller to `rtol`: each
/// flight's time is off by the position error over the speed, about
/// `rtol·(flight time)`, and the flights add up to `rtol·t`; and each
/// flight's velocity error is kept by the impact (v⁺ = −e·v⁻), so the
/// energy drifts and the k-th flight is off by k of them: (32 + k)·rtol·t
/// (measured: below 1·rtol·t at the first events, 0.09·k·rtol·t at the
/// 368th elastic impact; `rtol + atol/scale` for a motion of size `scale`).
fn event_tol(method: Method, t: f64, k: usize, amp: f64) -> f64 {
    event_tol_at(method, t, k, amp, 1.0)
}

/// The absolute tolerance of the closed-form runs (`tight()`).
const ATOL: f64 = 1e-14;

/// [`event_tol`] for a motion of size `scale` (Ros4's relative tolerance
/// is `rtol + atol/scale`: the absolute part dominates a small motion).
fn event_tol_at(method: Method, t: f64, k: usize, amp: f64, scale: f64) -> f64 {
    if method == Method::Ros4 {
        (32.0 + k as f64) * (RTOL + ATOL / scale) * t.abs().max(ulp(1.0)) * amp
    } else {
        64.0 * (k as f64 + 1.0) * amp * ulp(t)
    }
}

/// The accumulation's amplification `1/(1 − e)` (1 for e ≥ 1: no sum).
fn amp(e: f64) -> f64 {
    if e < 1.0 { 1.0 / (1.0 - e) } else { 1.0 }
}

/// The tolerance of the `k`-th impact or the accumulation time `t` of a
/// drop from `h0` with restitution `e` (see [`event_tol`]).
fn drop_tol(method: Method, t: f64, k: usize, e: f64, h0: f64) -> f64 {
    event_tol_at(method, t, k, amp(e), h0)
}

/// R1, h0 = 2, g = 9.81, e = 0.7: the impacts at the closed-form times, the
/// accumulation at t₁(1 + e)/(1 − e) (within 1e-9, the brief's bound, and
/// within the derived `drop_tol`), then exactly at rest with no further
/// event. Guarantee (docs/guarantees.md, Zeno): 4 impacts before the jump.
fn ball_drop_is_exact(method: Method) {
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = BouncingBall::new(g, e);
    let o = if method == Method::Rk4 { tight().fixed_step(1e-3) } else { tight() };
    let sol = ok!(solve(&ball, method, (0.0, 10.0), v2(h0, 0.0), &o), method);
    let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
    let n = kinds.iter().take_while(|k| **k == EventKind::Reset).count();
    println!("R1 {method:?}: {n} impacts before the Zeno jump");
    assert!((1..=60).contains(&n), "{method:?}: {n} impacts before the jump");
    assert_eq!(n, 4, "{method:?}: the documented 4 impacts before the jump");
    assert_eq!(kinds.len(), n + 1, "{method:?}: nothing after the Zeno jump: {:?}", evs(&sol.events));
    assert_eq!(kinds[n], EventKind::Zeno, "{method:?}");
    let exact = ball.impact_times(h0, n);
    let mut worst = 0.0f64;
    for (k, (ev, te)) in sol.events.iter().zip(&exact).enumerate() {
        worst = worst.max((ev.t - te).abs());
        assert!(
            (ev.t - te).abs() <= drop_tol(method, *te, k, e, h0).min(1e-9),
            "{method:?} impact {k}: {} vs {te}",
            ev.t
        );
        // the impact is at the floor, and its velocity reversed times e
        assert_eq!(ev.x[0], 0.0, "{method:?} impact {k} projected onto the floor");
        assert_eq!(ev.x_after()[1], -e * ev.x[1], "{method:?} impact {k}: v⁺ = −e v⁻");
    }
    let zeno = &sol.events[n];
    let tz = ball.zeno_time(h0);
    let bound = drop_tol(method, tz, n, e, h0).min(1e-9);
    assert!((zeno.t - tz).abs() <= bound, "{method:?} zeno {} vs {tz}", zeno.t);
    assert_eq!(zeno.side_after, Side::Contact);
    assert_eq!(zeno.x_after(), [0.0, 0.0]);
    // at rest exactly from t∞ on, at every output point
    let k = sol.t.iter().position(|&t| t >= zeno.t).unwrap();
    assert!(sol.x[k..].iter().all(|x| x[0] == 0.0 && x[1] == 0.0), "{method:?}: at rest after the jump");
    assert_eq!(sol.last().unwrap().0, 10.0);
    println!(
        "R1 {method:?}: worst impact error {worst:.3e}, zeno error {:.3e} (bound {bound:.3e}; /(rtol·t) = {:.2})",
        zeno.t - tz,
        (zeno.t - tz).abs() / (RTOL * tz)
    );
}

#[test]
fn ball_drop_is_exact_with_rk4() {
    ball_drop_is_exact(Method::Rk4);
}

// ---- R2: DifferentialEquations.jl's ball (e = 1) ----------------------------

/// R2: with e = 1 (DiffEq's `u[2] = -u[2]`, from u0 = [50, 0]) the impacts
/// fall at t₁, 3t₁, 5t₁, …: 100 of them, no Zeno jump (the flights do not
/// shrink), no chattering, each within `event_tol` of (2k − 1)t₁ (e = 1
/// sums nothing: no `1/(1 − e)` factor).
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
        worst = worst.max((t - exact).abs());
        // e = 1: no series to sum, the k events' location errors only
        assert!((t - exact).abs() <= event_tol(method, exact, k, 1.0), "{method:?} impact {k}: {t} vs {exact}");
    }
    // the energy is conserved: back at h0 at rest at 200 t₁ (an even multiple)
    let (_, x) = sol.last().unwrap();
    assert!((x[0] - h0).abs() <= 1e-9 * h0 && x[1].abs() <= 1e-9 * g * t1, "{method:?}: {x:?}");
    println!(
        "R2 {method:?}: 100 elastic impacts at (2k − 1)t₁, worst error {worst:.3e} (at 199 t₁ = {:.1}: bound {:.3e})",
        199.0 * t1,
        event_tol(method, 199.0 * t1, 99, 1.0)
    );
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
    // the second event of an exactly integrated motion (see `event_tol`)
    assert!((te - 3.0 * t1).abs() <= event_tol(method, 3.0 * t1, 1, 1.0), "{method:?}: {te} vs {}", 3.0 * t1);
    println!("R2 {method:?}: terminal at the second impact, error {:.3e}", te - 3.0 * t1);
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
/// w = j(t − t_L)²/2, and it never comes back (no event after the
/// lift-off). The flight is a cubic: RK4, DP5 and DOP853 integrate it
/// exactly, the error is the lift-off's δ (8 ulp) times w plus rounding:
/// 1e-12 (1 + |y|); Ros4 (a W-method through its difference Jacobian, see
/// `event_tol`) holds its local error to rtol per step: 32·rtol·t(1 + |y| + |w|).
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
            let bound = if method == Method::Ros4 {
                32.0 * RTOL * t * (1.0 + y.abs() + w.abs())
            } else {
                1e-12 * (1.0 + y.abs())
            };
            assert!(err <= bound, "{method:?} at {t}: {x:?} vs ({y}, {w})");
        }
    }
    println!(
        "R3 {method:?}: lift-off error {:.3e} (bound {:.3e}), flight worst {worst:.3e}",
        tl - exact,
        8.0 * ulp(exact)
    );
}

// ---- R4: a block stuck on a belt hit by an impulse --------------------------

/// The belt of R4: m = k = 1 (ω = 1), Fc = 0.5, Fs = 1, vb = 0.2; the block
/// stuck from x = 0 at t = 0, hit at t_i = 2 (x_i = vb t_i = 0.4).
const BELT: (f64, f64, f64, f64, f64) = (1.0, 1.0, 0.5, 1.0, 0.2);
const T_HIT: f64 = 2.0;

/// R4's closed form: the slip from `(x0, v0)` with the relative velocity's
/// sign `s` (`v0 = vb` at a release: `s = −1`, the spring beats static
/// friction), until the relative velocity is zero again: (its duration,
/// the position there). While slipping, `m x'' = −k x − s Fc`: a harmonic
/// motion about `c = −s Fc/k`, `x − c = (R/ω) sin θ`, `v = R cos θ`,
/// `θ = φ + ωτ`, `R = hypot(ω(x0 − c), v0)`, `φ = atan2(ω(x0 − c), v0)`;
/// it ends at the first `θ > φ` with `cos θ = vb/R`.
fn belt_slip(x0: f64, v0: f64, s: f64) -> (f64, f64) {
    let (m, k, fc, fs, vb) = BELT;
    let w = (k / m).sqrt();
    let centre = -s * fc / k;
    let a = x0 - centre;
    let r = (w * a).hypot(v0);
    let phi = (w * a).atan2(v0);
    let alpha = (vb / r).acos();
    // the first θ > φ with cos θ = vb/R (at a release φ = α itself: the
    // start, excluded)
    let theta = [-alpha, alpha, 2.0 * PI - alpha, 2.0 * PI + alpha]
        .into_iter()
        .filter(|&th| th > phi + 1e-12)
        .fold(f64::INFINITY, f64::min);
    let x_e = centre + r / w * theta.sin();
    assert!((k * x_e).abs() <= fs, "test values: the block sticks again ({x_e})");
    ((theta - phi) / w, x_e)
}

/// The exact stick events after the hit up to `t_end`: stick end at t_i,
/// stick begin after the slip of the jump (R4), then the belt's cycle
/// (§2): stick end where the spring reaches Fs (`x = Fs/k`, at speed vb),
/// stick begin after the slip from there, and so on.
fn belt_events(jv: f64, t_end: f64) -> (Vec<(f64, EventKind)>, f64) {
    let (m, k, _, fs, vb) = BELT;
    let (tau, x_e) = belt_slip(vb * T_HIT, vb + jv / m, jv.signum());
    let mut expect =
        vec![(0.0, EventKind::StickBegin), (T_HIT, EventKind::StickEnd), (T_HIT + tau, EventKind::StickBegin)];
    let (mut t, mut x) = (T_HIT + tau, x_e);
    loop {
        t += (fs / k - x) / vb;
        if t >= t_end {
            break;
        }
        expect.push((t, EventKind::StickEnd));
        let (tau, x_next) = belt_slip(fs / k, vb, -1.0);
        (t, x) = (t + tau, x_next);
        if t >= t_end {
            break;
        }
        expect.push((t, EventKind::StickBegin));
    }
    (expect, x_e)
}

/// The expected log after the hit (`belt_events`), each time within 1e-9:
/// the slips are harmonic arcs integrated to rtol 1e-12 and located to a
/// few ulp; over the ≤ 4 arcs to t_end = 12 the errors add to a few
/// hundred rtol (measured ≤ 1e-12, printed).
fn check_belt_log(sol: &filippov::Solution<nalgebra::Const<2>>, jv: f64, t_end: f64, what: &str) {
    let (expect, x_e) = belt_events(jv, t_end);
    let stick: Vec<(f64, EventKind)> = sol
        .events
        .iter()
        .filter(|ev| matches!(ev.kind, EventKind::StickBegin | EventKind::StickEnd))
        .map(|ev| (ev.t, ev.kind))
        .collect();
    assert_eq!(stick.len(), expect.len(), "{what}: {:?} vs {expect:?}", evs(&sol.events));
    let mut worst = 0.0f64;
    for ((t, kd), (te, ke)) in stick.iter().zip(&expect) {
        assert_eq!(kd, ke, "{what}: {stick:?} vs {expect:?}");
        worst = worst.max((t - te).abs());
        assert!((t - te).abs() <= 1e-9, "{what}: {kd:?} at {t} vs {te}");
    }
    let ev = sol.events.iter().find(|ev| ev.kind == EventKind::StickBegin && ev.t > T_HIT).unwrap();
    assert!((ev.x[0] - x_e).abs() <= 1e-9, "{what}: stuck at {} vs {x_e}", ev.x[0]);
    println!(
        "R4 {what}: slip {:.6} (exact), {} stick events, worst time error {worst:.3e}, stick position error {:.3e}",
        expect[2].0 - T_HIT,
        expect.len(),
        ev.x[0] - x_e
    );
}

/// R4 through `Run::modify`: the impulse is the caller's change at t_i.
fn belt_impulse_by_modify(method: Method) {
    let (m, k, fc, fs, vb) = BELT;
    let belt = CoulombOscillator::new(m, k, 0.0, fc, fs, vb);
    for jv in [0.3, -0.5, 0.05] {
        let t_end = 12.0;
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
        let t_end = 12.0;
        let model = kicked_belt(jv);
        let sol = ok!(solve(&model, method, (0.0, t_end), v2(0.0, vb), &tight()), (method, jv));
        let resets = times(&sol, EventKind::Reset);
        assert_eq!(resets.len(), 1, "{method:?}: {:?}", evs(&sol.events));
        assert!((resets[0] - T_HIT).abs() <= ulp(T_HIT), "{method:?}: kick at {}", resets[0]);
        check_belt_log(&sol, jv, t_end, &format!("{method:?} reset J = {jv}"));
    }
}

// ---- R5: actions ------------------------------------------------------------

/// R5's closed form: u' = −u + sin t, u(0) = 1, and `u += 2` at `ta`:
/// u = 1.5e^{−t} + (sin t − cos t)/2, plus 2e^{−(t − ta)} after `ta`.
fn u_plus_two_exact(t: f64, ta: f64, after: bool) -> f64 {
    let u = 1.5 * (-t).exp() + (t.sin() - t.cos()) / 2.0;
    if after { u + 2.0 * (-(t - ta)).exp() } else { u }
}

/// R5's check of a run with the jump at `te` (≈ 2.95): both sides in the
/// output (left, then left + 2), every output point on the closed form.
/// Tolerance: the problem contracts (eigenvalue −1), so the global error
/// stays within a few hundred local errors of rtol 1e-12 (|u| ≤ 2.5): 1e-10.
fn check_u_plus_two(sol: &filippov::Solution<nalgebra::Const<1>>, te: f64, what: &str) {
    let k = sol.t.iter().position(|&t| t == te).unwrap_or_else(|| panic!("{what}: no point at {te}"));
    assert_eq!(sol.t[k + 1], te, "{what}: both sides at {te}");
    assert_eq!(sol.x[k + 1][0], sol.x[k][0] + 2.0, "{what}: u += 2");
    let mut worst = 0.0f64;
    for (i, (t, x)) in sol.t.iter().zip(&sol.x).enumerate() {
        let exact = u_plus_two_exact(*t, te, i > k);
        worst = worst.max((x[0] - exact).abs());
        assert!((x[0] - exact).abs() <= 1e-10, "{what} at {t}: {} vs {exact}", x[0]);
    }
    assert_eq!(sol.last().unwrap().0, 10.0);
    println!("R5 {what}: u += 2 at {te}, worst error {worst:.3e} (bound 1e-10)");
}

/// R5, DiffEq's `u += 2` for u' = −u + sin t, u(0) = 1, in its two forms:
/// a continuous callback at the zero of `t − 2.95` (here a reset guard
/// whose reset adds 2: the event within an ulp of 2.95), and the caller's
/// change at 2.95 (`advance_to` then `Run::modify`, DiffEq's discrete
/// callback at a tstop: exactly at 2.95).
fn diffeq_u_plus_two(method: Method) {
    let ta = 2.95;
    let mut guards = Guards::new();
    guards.add(Guard::reset("t295").direction(Direction::Rising));
    let model = ModelFn::new(|t, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>| dx[0] = -x[0] + t.sin())
        .declare(guards)
        .guard_fn(move |_id, t, _x: &SVector<f64, 1>, _m| t - ta)
        .reset_fn(|_id, _t, x: &mut SVector<f64, 1>, _mem: &mut [i64], _m: &Mode| x[0] += 2.0);
    let sol = ok!(solve(&model, method, (0.0, 10.0), v1(1.0), &tight()), method);
    let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
    assert_eq!(kinds, [EventKind::Reset], "{method:?}");
    let te = sol.events[0].t;
    assert!((te - ta).abs() <= ulp(ta), "{method:?}: {te}");
    check_u_plus_two(&sol, te, &format!("{method:?} reset"));

    let plain = ModelFn::new(|t, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>| dx[0] = -x[0] + t.sin());
    let mut run = Run::new_stiff(DynModel::new(&plain), method, (0.0, 10.0), v1(1.0), &tight()).unwrap();
    assert!(matches!(run.advance_to(ta).unwrap(), Advance::Reached { .. }));
    assert_eq!(run.t(), ta);
    assert!(run.modify(|x, _| x[0] += 2.0).unwrap());
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
    assert_eq!(kinds, [EventKind::Action], "{method:?}");
    assert_eq!(sol.events[0].t, ta);
    check_u_plus_two(&sol, ta, &format!("{method:?} modify"));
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
    // both sides of the change at t = 1 are the same state (only p jumps)
    let k = sol.t.iter().position(|&t| t == 1.0).unwrap();
    assert_eq!((sol.t[k + 1], sol.x[k + 1][0]), (1.0, sol.x[k][0]), "{method:?}");
    // a contracting decay (|x| ≤ 1) integrated to rtol 1e-12: the global
    // error is a few local errors, well inside 1e-11
    let mut worst = 0.0f64;
    for (t, x) in sol.t.iter().zip(&sol.x) {
        let exact = if *t <= 1.0 { (-t).exp() } else { (-1.0f64).exp() * (-3.0 * (t - 1.0)).exp() };
        worst = worst.max((x[0] - exact).abs());
        assert!((x[0] - exact).abs() <= 1e-11, "{method:?} at {t}: {} vs {exact}", x[0]);
    }
    assert_eq!(sol.last().unwrap().0, 2.0);
    println!("R5 {method:?}: p 1 → 3 at t = 1, worst error {worst:.3e} (bound 1e-11)");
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
    // a harmonic motion over 1.25 periods to rtol 1e-12: a few hundred rtol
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
    // piecewise parabolas: the third event of a motion integrated exactly
    // (Ros4: to its tolerance), see `event_tol`
    let exact = 5.0 * 2f64.sqrt();
    assert!((te - exact).abs() <= event_tol(method, exact, 2, 1.0), "{method:?}: {te} vs {exact}");
    println!("R5 {method:?}: terminal after the third crossing, error {:.3e}", te - exact);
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
        // x0 = Σh is the rounded sum of the steps, so the zero of x0 − 1 is
        // the computed motion's: a few ulp from 1 (`event_tol`)
        let err = sol.events[0].t - 1.0;
        assert!(err.abs() <= event_tol(method, 1.0, 0, 1.0), "{method:?}: {}", sol.events[0].t);
        println!("R7 {method:?} {order:?}: x1 = {}, time error {err:.3e}", sol.events[1].x_after()[1]);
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
    assert_eq!(
        got,
        [(wall.index(), EventKind::Reset), (slip.index(), EventKind::StickBegin)],
        "{method:?}: {:?}",
        evs(&sol.events)
    );
    let tw = 2.0 - 2f64.sqrt();
    // a parabola's first event (`event_tol`)
    assert!((sol.events[0].t - tw).abs() <= event_tol(method, tw, 0, 1.0), "{method:?}: {} vs {tw}", sol.events[0].t);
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

/// A reset that moves the state onto and across other guards: x0' = x1' = 1
/// from (0, −3); `kick` (reset at x0 = 0.5) sets x1 = 2, across the terminal
/// guard `term` (x1 − 1), the switching surface `sw` (x1 − 1.5, read by
/// nobody), and exactly onto the reset guard `other` (x1 − 2, whose reset
/// would set x1 = −100). The documented order (guarantees.md, "The jump"):
/// the reset record, then every change of the mode: `term`'s side changed
/// (`observer`: a jump across a terminal guard does not end the run),
/// `other` at zero moving up (side from its rate: `observer`, its own
/// reset not fired, then or later), `sw` crossed (`cross`). Then nothing:
/// x1 = 2 + (t − 0.5), to rounding (a linear motion, exact for every
/// method: 1e-13).
fn a_reset_onto_and_across_other_guards(method: Method) {
    let mut guards = Guards::new();
    let kick = guards.add(Guard::reset("kick").affine(vec![(0, 1.0)]).direction(Direction::Rising));
    let term = guards.add(Guard::terminal("term").affine(vec![(1, 1.0)]));
    let other = guards.add(Guard::reset("other").affine(vec![(1, 1.0)]).direction(Direction::Rising));
    let sw = guards.add(Guard::switching("sw").affine(vec![(1, 1.0)]));
    let model = ModelFn::new(|_t, _x: &V2, _m: &Mode, dx: &mut V2| (dx[0], dx[1]) = (1.0, 1.0))
        .declare(guards)
        .guard_fn(move |id, _t, x: &V2, _m| {
            if id == kick {
                x[0] - 0.5
            } else if id == term {
                x[1] - 1.0
            } else if id == other {
                x[1] - 2.0
            } else {
                x[1] - 1.5
            }
        })
        .reset_fn(move |id: GuardId, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| {
            x[1] = if id == kick { 2.0 } else { -100.0 };
        });
    let sol = ok!(solve(&model, method, (0.0, 2.0), v2(0.0, -3.0), &tight()), method);
    let got: Vec<(usize, EventKind)> = sol.events.iter().map(|ev| (ev.guard.index(), ev.kind)).collect();
    let expect = [
        (kick.index(), EventKind::Reset),
        (term.index(), EventKind::Observer),
        (other.index(), EventKind::Observer),
        (sw.index(), EventKind::Cross),
    ];
    assert_eq!(got, expect, "{method:?}: {:?}", evs(&sol.events));
    let t0 = sol.events[0].t;
    assert!(sol.events.iter().all(|ev| ev.t == t0), "{method:?}: one instant");
    assert!((t0 - 0.5).abs() <= event_tol(method, 0.5, 0, 1.0), "{method:?}: {t0}");
    assert_eq!(sol.events[0].x_after(), [0.5, 2.0], "{method:?}: projected onto x0 = 0.5, then reset");
    assert_eq!(sol.events[2].side_after, Side::Plus, "{method:?}: `other` on its surface, moving up");
    assert!(sol.terminated.is_none(), "{method:?}: not terminated");
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, 2.0);
    assert!((x[0] - 2.0).abs() <= 1e-13 && (x[1] - 3.5).abs() <= 1e-13, "{method:?}: {x:?}");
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
    modify_after_a_zeno_jump_bounces_again,
}

// (event times to a few ulp on motion these methods integrate to rounding:
// not Rodas5P, see `per_method_ulp!`)
per_method_ulp! {
    reset_onto_a_relay_surface,
    a_reset_onto_and_across_other_guards,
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
            // the documented count (guarantees.md, Zeno): 4, whatever e and h0
            prop_assert_eq!(n, 4, "{:?}: impacts before the jump", method);
            prop_assert_eq!(sol.events.len(), n + 1, "{:?}: {:?}", method, evs(&sol.events));
            prop_assert_eq!(sol.events[n].kind, EventKind::Zeno);
            for (k, (ev, te)) in sol.events.iter().zip(ball.impact_times(h0, n)).enumerate() {
                prop_assert!((ev.t - te).abs() <= drop_tol(method, te, k, e, h0), "{:?} impact {}: {} vs {}", method, k, ev.t, te);
            }
            let t = sol.events[n].t;
            prop_assert!((t - tz).abs() <= drop_tol(method, tz, n, e, h0), "{:?}: zeno {} vs {}", method, t, tz);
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
        // one time unit beyond the last event
        let t_end = exact.last().map_or(t_r, |e| e.0) + 1.0;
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

    /// R6 on a switching surface that is not set-valued: the relay
    /// y' = −a·sgn(y − c) + b with |b| < a (both sides point at y = c: it
    /// slides there and stays), from y0 = c + d0, its state reset at t_r to
    /// c + land, a third of the time exactly c (onto the surface). Closed
    /// form: from y = c + d the surface is reached after |d|/(a − s·b), s
    /// the sign of d; the log is the sequence of the friction case with
    /// slide begin / end: nothing missed or duplicated, each time within
    /// 1e-10 (a piecewise linear motion, exact to the location).
    #[test]
    fn random_resets_onto_a_relay_surface(
        a in 0.5f64..2.0,
        bias in -0.9f64..0.9,
        c in -1.0f64..1.0,
        d0 in prop_oneof![-2.0f64..-0.1, 0.1f64..2.0],
        t_r in 0.1f64..3.0,
        land in prop_oneof![Just(0.0f64), -2.0f64..-0.1, 0.1f64..2.0],
    ) {
        let b = bias * a;
        let mut guards = Guards::new();
        let y = guards.add(Guard::switching("y").affine(vec![(0, 1.0)]));
        let hit = guards.add(Guard::reset("hit").direction(Direction::Rising));
        let model = ModelFn::new(move |_t, _x: &V2, mode: &Mode, dx: &mut V2| {
            (dx[0], dx[1]) = (-a * mode.sgn(y) + b, 1.0);
        })
        .declare(guards)
        .guard_fn(move |id, t, x: &V2, _m| if id == y { x[0] - c } else { t - t_r })
        .reset_fn(move |_id, _t, x: &mut V2, _mem: &mut [i64], _m: &Mode| x[0] = c + land);
        let reach = |d: f64| d.abs() / (a - d.signum() * b);
        let t_star = reach(d0);
        prop_assume!((t_star - t_r).abs() > 1e-6);
        let (s, h) = (y.index(), hit.index());
        let mut exact: Vec<(f64, usize, EventKind)> = Vec::new();
        if t_star < t_r {
            exact.push((t_star, s, EventKind::SlideBegin));
            exact.push((t_r, h, EventKind::Reset));
            if land != 0.0 {
                exact.push((t_r, s, EventKind::SlideEnd));
            }
        } else {
            exact.push((t_r, h, EventKind::Reset));
            if land == 0.0 {
                exact.push((t_r, s, EventKind::SlideBegin));
            } else if land.signum() != d0.signum() {
                exact.push((t_r, s, EventKind::Cross));
            }
        }
        if land != 0.0 {
            exact.push((t_r + reach(land), s, EventKind::SlideBegin));
        }
        // one time unit beyond the last event
        let t_end = exact.last().map_or(t_r, |e| e.0) + 1.0;
        for method in METHODS {
            let sol = match solve(&model, method, (0.0, t_end), v2(c + d0, 0.0), &tight()) {
                Ok(s) => s,
                Err(err) => return Err(TestCaseError::fail(format!("{method:?}: {err:?}; exact {exact:?}"))),
            };
            let got = evs(&sol.events);
            prop_assert_eq!(got.len(), exact.len(), "{:?}: got {:?}, exact {:?}", method, got, exact);
            for (g, e) in got.iter().zip(&exact) {
                prop_assert_eq!((g.1, g.2), (e.1, e.2), "{:?}: got {:?}, exact {:?}", method, got, exact);
                prop_assert!((g.0 - e.0).abs() <= 1e-10, "{:?}: {:?} vs {:?}", method, g, e);
            }
            let (_, x) = sol.last().unwrap();
            prop_assert!((x[0] - c).abs() <= 1e-12, "{:?}: on the surface at the end: {}", method, x[0]);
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
    let t1 = (4.0f64 / 9.81).sqrt();
    for method in METHODS {
        let inc = run_error(solve(&model, method, (0.0, 5.0), v2(2.0, 0.0), &tight()));
        match &inc.error {
            RunError::NonFiniteReset { t, guard, name, component } => {
                // the first impact of a parabola: `event_tol`
                assert!((t - t1).abs() <= event_tol(method, t1, 0, 1.0), "{method:?}: {t} vs {t1}");
                assert_eq!((*guard, name.as_str(), *component), (floor, "floor", 1));
                let msg = inc.error.to_string();
                assert!(msg.contains("floor") && msg.contains(&format!("t = {t}")), "{method:?}: {msg}");
                println!("hostile {method:?}: {msg}");
            }
            other => panic!("{method:?}: NonFiniteReset expected, got {other:?}"),
        }
        // the trajectory up to the impact is kept, finite
        let (tl, xl) = inc.solution.last().unwrap();
        assert!(tl <= inc.error.t() && xl.iter().all(|v| v.is_finite()), "{method:?}: {tl} {xl:?}");
    }
}

/// The caller's change that writes NaN: `NonFiniteState` at the run's time
/// naming the component (the run has failed; `finish` hands over the
/// trajectory so far).
#[test]
fn nan_from_modify_is_a_typed_error() {
    let model = ModelFn::new(|_t, x: &V2, _m: &Mode, dx: &mut V2| (dx[0], dx[1]) = (x[1], -x[0]));
    let mut run = run2(&model, Method::Dopri5, (0.0, 5.0), v2(1.0, 0.0), &tight());
    assert!(matches!(run.advance_to(1.0).unwrap(), Advance::Reached { .. }));
    match run.modify(|x, _| x[0] = f64::NAN) {
        Err(RunError::NonFiniteState { t, component, .. }) => assert_eq!((t, component), (1.0, 0)),
        other => panic!("NonFiniteState expected, got {other:?}"),
    }
    let inc = run_error(run.finish());
    assert!(matches!(inc.error, RunError::NonFiniteState { .. }));
    assert_eq!(inc.solution.last().unwrap().0, 1.0);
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

/// The accumulation beyond the run's end is not summed (guarantees.md,
/// Zeno, "Not guaranteed"): to t_end = t∞ − 1e-3 every impact before t_end
/// is integrated, at its closed-form time (23 of them: the flights left
/// are still ≥ 3e-4, far above the engine's resolution, so the chattering
/// rule does not end the run), and the run ends at t_end in flight; with
/// t_end = t∞ + 1e-3 the jump happens (4 impacts, then `zeno`).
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
        // t∞ − t_k = 2t₁e^k/(1 − e) > 1e-3 for k < 23.4
        assert_eq!(exact.len(), 23);
        let mut worst = 0.0f64;
        for (k, (ev, te)) in sol.events.iter().zip(&exact).enumerate() {
            worst = worst.max((ev.t - te).abs());
            // each impact time is a sum of k flights: no series summed
            assert!((ev.t - te).abs() <= event_tol(method, *te, k, 1.0), "{method:?} impact {k}: {} vs {te}", ev.t);
        }
        assert_eq!(sol.last().unwrap().0, tz - 1e-3);
        assert!(sol.last().unwrap().1[0] > 0.0, "{method:?}: in flight at t_end");
        println!("hostile {method:?}: t∞ beyond t_end: {} impacts integrated, worst error {worst:.3e}", exact.len());
        let sol = ok!(solve(&ball, method, (0.0, tz + 1e-3), v2(h0, 0.0), &tight()), method);
        let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
        assert_eq!(kinds, [[EventKind::Reset; 4].as_slice(), &[EventKind::Zeno]].concat(), "{method:?}");
        let tzr = sol.events[4].t;
        assert!((tzr - tz).abs() <= drop_tol(method, tz, 4, e, h0), "{method:?}: {tzr} vs {tz}");
    }
}

/// e > 1 (energy gained at each impact): no accumulation (the flights
/// grow: the Zeno rule needs a shorter next flight and e < 1), impacts at
/// the closed-form times of the growing series, each within `event_tol`
/// (no series summed).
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
            assert!((t - te).abs() <= event_tol(method, *te, k, 1.0), "{method:?} {k}: {t} vs {te}");
        }
        println!("hostile {method:?}: e = 1.2, {} impacts to t = 10, no zeno", resets.len());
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

/// Many impacts: the elastic ball from h0 = 1e-3 over 100 s (3502 impacts,
/// each flight 2t₁ = 0.0286): no chattering (the flights do not shrink: a
/// regular oscillation is never flagged) and no `TooManyEvents` (the
/// default budget `Options::max_events` is 10⁶), every impact within
/// `event_tol` of (2k − 1)t₁. With `max_events(1000)` the run ends with
/// `TooManyEvents` at the 1001st impact, 2001·t₁, the 1000 events logged.
#[test]
fn thousands_of_elastic_impacts() {
    let (g, h0) = (9.81f64, 1e-3f64);
    let t1 = (2.0 * h0 / g).sqrt();
    let ball = BouncingBall::new(g, 1.0);
    for method in METHODS {
        let sol = ok!(solve(&ball, method, (0.0, 100.0), v2(h0, 0.0), &tight()), method);
        let resets = times(&sol, EventKind::Reset);
        let n = ((100.0 / t1 + 1.0) / 2.0).floor() as usize;
        assert_eq!(n, 3502);
        assert_eq!(resets.len(), n, "{method:?}: {:?}", &evs(&sol.events)[..3]);
        assert_eq!(sol.events.len(), n, "{method:?}: only impacts");
        let mut worst = 0.0f64;
        for (k, t) in resets.iter().enumerate() {
            let exact = (2 * k + 1) as f64 * t1;
            worst = worst.max((t - exact).abs());
            assert!(
                (t - exact).abs() <= event_tol_at(method, exact, k, 1.0, h0),
                "{method:?} impact {k}: {t} vs {exact}"
            );
        }
        println!(
            "hostile {method:?}: {n} elastic impacts, worst error {worst:.3e} (bound at t = 100: {:.3e})",
            event_tol_at(method, 100.0, n, 1.0, h0)
        );

        let inc = run_error(solve(&ball, method, (0.0, 100.0), v2(h0, 0.0), &tight().max_events(1000)));
        match inc.error {
            RunError::TooManyEvents { t, max_events } => {
                assert_eq!(max_events, 1000);
                let exact = 2001.0 * t1;
                assert!((t - exact).abs() <= event_tol_at(method, exact, 1000, 1.0, h0), "{method:?}: {t} vs {exact}");
            }
            ref other => panic!("{method:?}: TooManyEvents expected, got {other:?}"),
        }
        assert_eq!(inc.solution.events.len(), 1000, "{method:?}");
    }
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
        assert!((ev.t - te).abs() <= drop_tol(Method::Ros4, te, k, e, h0), "impact {k}: {} vs {te}", ev.t);
    }
    let z = times(&sol, EventKind::Zeno);
    assert_eq!(z.len(), 1, "{:?}", evs(&sol.events));
    assert!((z[0] - ball.zeno_time(h0)).abs() <= 1e-9);
}

/// A restitution so small that the third flight (2t₁e³ ≈ 1.3e-18 for
/// e = 1e-6) is below an ulp of t₁: the flight cannot be integrated nor its
/// fit measured, so the series is summed at the impact before it (the
/// engine's rule: a predicted flight below `ε|t|/ZENO_FIT`), and the limit
/// is exact to rounding: t∞ = t₁(1 + e)/(1 − e), within `drop_tol` (at
/// least a float after the last impact). Before the rule the run ended in
/// `Chattering` (three impacts on one float). Also e = 1e-5 (third flight
/// ≈ 11 ulp: its fit is rounding) and e = 1e-12 (second flight below an
/// ulp), each with fewer than 4 impacts, all at their closed-form times.
#[test]
fn tiny_restitution_sums_the_unresolved_flights() {
    let (g, h0) = (9.81, 2.0);
    for method in METHODS {
        for e in [1e-5, 1e-6, 1e-12] {
            let ball = BouncingBall::new(g, e);
            let tz = ball.zeno_time(h0);
            let sol = ok!(solve(&ball, method, (0.0, 1.0), v2(h0, 0.0), &tight()), (method, e));
            let n = sol.events.iter().take_while(|ev| ev.kind == EventKind::Reset).count();
            assert!((1..=4).contains(&n), "{method:?} e = {e}: {:?}", evs(&sol.events));
            assert_eq!(sol.events.len(), n + 1, "{method:?} e = {e}: {:?}", evs(&sol.events));
            assert_eq!(sol.events[n].kind, EventKind::Zeno, "{method:?} e = {e}");
            for (k, (ev, te)) in sol.events.iter().zip(ball.impact_times(h0, n)).enumerate() {
                assert!(
                    (ev.t - te).abs() <= drop_tol(method, te, k, e, h0),
                    "{method:?} e = {e} impact {k}: {} vs {te}",
                    ev.t
                );
            }
            let t = sol.events[n].t;
            // the limit, or the float after the last impact if it rounds there
            let bound = drop_tol(method, tz, n, e, h0) + ulp(tz);
            assert!((t - tz).abs() <= bound, "{method:?} e = {e}: zeno {t} vs {tz}");
            assert!(t > sol.events[n - 1].t, "{method:?} e = {e}: the jump has a length");
            let (_, x) = sol.last().unwrap();
            assert_eq!((x[0], x[1]), (0.0, 0.0), "{method:?} e = {e}: at rest");
            println!("hostile {method:?}: e = {e}: {n} impacts before the Zeno jump, zeno error {:.3e}", t - tz);
        }
    }
}

/// The caller's kick after a Zeno jump: R1's ball at rest on the floor
/// from t∞, at t_m = t∞ + 0.5 `Run::modify` sets v = u = 3 at x = 0. The
/// contact opens (`action`, then `lift_off`, at t_m), and the ball bounces
/// again as a drop whose first flight is 2u/g: impacts at
/// t_m + (2u/g)(1 − eᵏ)/(1 − e), k = 1..4, and a new accumulation at
/// t_m + (2u/g)/(1 − e) (the sum of R1's series from the floor), all within
/// `event_tol` (counted from the kick: the state there is exact).
fn modify_after_a_zeno_jump_bounces_again(method: Method) {
    let (g, e, h0, u) = (9.81, 0.7, 2.0, 3.0);
    let ball = BouncingBall::new(g, e);
    let tm = ball.zeno_time(h0) + 0.5;
    let mut run = run2(&ball, method, (0.0, 10.0), v2(h0, 0.0), &tight());
    assert!(matches!(run.advance_to(tm).unwrap(), Advance::Reached { .. }));
    assert_eq!((run.t(), run.x()[0], run.x()[1]), (tm, 0.0, 0.0), "{method:?}: at rest on the floor");
    assert!(run.modify(|x, _| x[1] = u).unwrap());
    run.run_to_end().unwrap();
    let sol = run.finish().unwrap();
    let after: Vec<_> = sol.events.iter().filter(|ev| ev.t >= tm).collect();
    let kinds: Vec<EventKind> = after.iter().map(|ev| ev.kind).collect();
    use EventKind::{Action, LiftOff, Reset, Zeno};
    assert_eq!(kinds, [Action, LiftOff, Reset, Reset, Reset, Reset, Zeno], "{method:?}: {:?}", evs(&sol.events));
    assert!(after[..2].iter().all(|ev| ev.t == tm));
    let f = 2.0 * u / g;
    let mut worst = 0.0f64;
    for (k, ev) in after[2..6].iter().enumerate() {
        let te = tm + f * (1.0 - e.powi(k as i32 + 1)) / (1.0 - e);
        worst = worst.max((ev.t - te).abs());
        assert!(
            (ev.t - te).abs() <= event_tol_at(method, te, k, 1.0, u * u / (2.0 * g)),
            "{method:?} impact {k}: {} vs {te}",
            ev.t
        );
    }
    let tz = tm + f / (1.0 - e);
    let err = after[6].t - tz;
    assert!(
        err.abs() <= event_tol_at(method, tz, 4, amp(e), u * u / (2.0 * g)),
        "{method:?}: zeno {} vs {tz}",
        after[6].t
    );
    assert_eq!(sol.last().unwrap().1.as_slice(), &[0.0, 0.0], "{method:?}: at rest again");
    println!("R1 {method:?}: kicked after the Zeno jump: worst impact error {worst:.3e}, new zeno error {err:.3e}");
}

/// `terminal_after("floor", 4)` on R1's ball: the 4th impact (t₄ =
/// 2.5963477838061344) is the one after which the Zeno rule sums the series,
/// and the engine applies the jump in the same step. The run must end at
/// t₄ (the 4th event of `floor`, as `terminal_after(.., 2)` ends at the
/// 2nd), though the last step is the Zeno jump's `[t∞, t∞]` (found by
/// this test: the hit was dropped and the run went on to t_end).
#[test]
fn terminal_after_the_impact_that_starts_a_zeno_jump() {
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = BouncingBall::new(g, e);
    let t4 = ball.impact_times(h0, 4)[3];
    for method in METHODS {
        let sol = ok!(solve(&ball, method, (0.0, 10.0), v2(h0, 0.0), &tight().terminal_after("floor", 4)), method);
        let (te, guard) =
            sol.terminated.unwrap_or_else(|| panic!("{method:?}: not terminated: {:?}", evs(&sol.events)));
        assert_eq!(guard, ball.floor());
        assert!((te - t4).abs() <= drop_tol(method, t4, 3, e, h0), "{method:?}: {te} vs {t4}");
        assert_eq!(sol.last().unwrap().0, te, "{method:?}: the output ends at the 4th impact");
        assert_eq!(times(&sol, EventKind::Reset).len(), 4, "{method:?}");
        // the stepping API's condition takes the same path
        let mut run =
            filippov::Run::new_stiff(filippov::DynModel::new(&ball), method, (0.0, 10.0), v2(h0, 0.0), &tight())
                .unwrap();
        run.stop_after_events(|ev| ev.kind == EventKind::Reset, 4);
        let end = run.run_to_end().unwrap();
        assert!((end.t - t4).abs() <= drop_tol(method, t4, 3, e, h0), "{method:?}: stopped at {} vs {t4}", end.t);
    }
}

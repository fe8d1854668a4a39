//! Location: where and how often an event is reported — zeros exactly at
//! t_end, at a representable time, at a step's end (fixed and adaptive
//! steps, RK4 included), one ulp from it, plateaus where a guard is
//! identically zero, touches; terminal guards stop the run at their zero.

use std::f64::consts::PI;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::common::{solve, solve_stiff};
use filippov::{Direction, EventKind, Guard, Method, Mode, Model, Options};
use nalgebra::{Const, SVector};

use crate::common::*;

/// Issue 8 §1: `h = t − 7` is exactly zero at the representable time 7: the
/// event must be logged at 7.0 exactly (today 7 + 7 ulp). Checked for an
/// observer and for a kink guard (x' = |t − 7|-like field not needed: the
/// kink only restarts).
fn zero_at_a_representable_time_is_reported_exactly(method: Method) {
    for guard in [Guard::observer("t7"), Guard::kink("t7"), Guard::terminal("t7")] {
        let model =
            Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0).with_guards(vec![guard.clone()], |_, t, _, _| t - 7.0);
        {
            let sol = solve_stiff(&model, method, (0.0, 10.0), v1(0.0), &opts()).unwrap();
            let ev = evs(&sol.events);
            println!("{:?} {method:?}: {ev:?}", guard.kind());
            assert_eq!(ev.len(), 1, "{:?} {method:?}: {ev:?}", guard.kind());
            assert_eq!(sol.events[0].t, 7.0, "{:?} {method:?}: {} ulp late", guard.kind(), ulps(sol.events[0].t, 7.0));
        }
    }
}

/// Issue 8 §3: a guard identically zero on [1, 2], positive before,
/// negative after (h = 1 − t, 0, 2 − t): it leaves zero at 2.0; locate that
/// to the same 4 ulp as any event (today DOP853: 2.0000557). One event.
fn guard_identically_zero_on_an_interval_is_located_where_it_leaves_zero(method: Method) {
    let h = |t: f64| {
        if t < 1.0 {
            1.0 - t
        } else if t <= 2.0 {
            0.0
        } else {
            2.0 - t
        }
    };
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::observer("flat").direction(Direction::Any)], move |_, t, _, _| h(t));
    {
        let sol = solve_stiff(&model, method, (0.0, 3.0), v1(0.0), &opts()).unwrap();
        let ev = evs(&sol.events);
        println!("{method:?}: {ev:?}");
        assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
        assert!(ulps(ev[0].0, 2.0) <= 4, "{method:?}: located at {} ({} ulp)", ev[0].0, ulps(ev[0].0, 2.0));
    }
}

/// x' = 1, x(0) = 0 on [0, 1]; observer and terminal guards `x − 1` (affine):
/// the zero is exactly at t_end = 1. The field is constant, so every method's
/// dense output is exact to rounding: the zero is in the closed step and
/// must be reported once, at 1 to 4 ulp (terminal: run marked terminated).
fn zero_exactly_at_t_end_is_reported(method: Method) {
    for g in [Guard::observer("end"), Guard::terminal("end")] {
        let kind = g.kind();
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
            .with_guards(vec![g.affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
        let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts()), format!("{kind:?} {method:?}"));
        let ev = evs(&sol.events);
        println!("{kind:?} {method:?}: {ev:?} terminated {:?}", sol.terminated);
        assert_eq!(ev.len(), 1, "{kind:?} {method:?}: zero at t_end: {ev:?}");
        assert!(ulps(ev[0].0, 1.0) <= 4, "{kind:?} {method:?}: at {}", ev[0].0);
    }
}

/// Span of two ulp at t = 1e9 with an observer `t − (1e9 + ulp)`: exactly
/// zero at a representable time inside: reported at that time.
fn two_ulp_span_with_event(method: Method) {
    let t0 = 1e9;
    let tm = next_up(t0);
    let te = next_up(tm);
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::observer("t")], move |_, t, _, _| t - tm);
    let sol = ok!(solve_stiff(&model, method, (t0, te), v1(0.0), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} t = {:?}", sol.t);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert_eq!(ev[0].0, tm, "{method:?}");
    assert!(sol.t.windows(2).all(|w| w[1] > w[0]), "{method:?}: zero-length steps {:?}", sol.t);
}

/// Fixed step 0.25: the zero of `x − 1` of x' = 1 + 0.5 sgn(x − 1) (x = 0.5t)
/// is at t = 2 = 8 steps exactly, i.e. exactly at a step end. One crossing,
/// at 2 (to 4 ulp), x(4) = 4 (piecewise constant field: exact for every
/// method, including RK4) to 1e-12; no repeated output times.
fn zero_exactly_at_a_fixed_step_end(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("s").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
    let sol = ok!(solve_stiff(&model, method, (0.0, 4.0), v1(0.0), &opts().fixed_step(0.25)), method);
    let (t, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x({t}) = {}", x[0]);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert!(ulps(ev[0].0, 2.0) <= 4, "{method:?}: {ev:?}");
    assert_eq!(t, 4.0);
    assert!((x[0] - 4.0).abs() < 1e-12, "{method:?}: x(4) = {}", x[0]);
    assert!(sol.t.windows(2).all(|w| w[1] > w[0]), "{method:?}: repeated output times");
}

/// Fixed step 0.3 (the zero at t = 2 is inside a step): same answers.
fn zero_inside_a_fixed_step(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("s").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
    let sol = ok!(solve_stiff(&model, method, (0.0, 4.0), v1(0.0), &opts().fixed_step(0.3)), method);
    let (t, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x({t}) = {}", x[0]);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert!((ev[0].0 - 2.0).abs() < 1e-13, "{method:?}: {ev:?}");
    assert_eq!(t, 4.0);
    assert!((x[0] - 4.0).abs() < 1e-12, "{method:?}: x(4) = {}", x[0]);
}

/// Every guard kind with its zero exactly at a fixed step's end: x' = 0.5,
/// x(0) = 0, guard `x − 1` (affine), fixed_step 0.25: the zero is at t = 2,
/// the end of the 8th step (x = 8·0.125 = 1 exactly). One event (not two:
/// the next step starts on the surface), at 2 to 4 ulp; output times
/// strictly increasing; terminal: stops at 2.
fn every_kind_with_zero_at_a_fixed_step_end(method: Method) {
    for g in [
        Guard::observer("o"),
        Guard::kink("k"),
        Guard::terminal("t"),
        Guard::observer("f").direction(Direction::Rising),
    ] {
        let kind = g.kind();
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.5)
            .with_guards(vec![g.affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
        let what = format!("{kind:?} {method:?}");
        let sol = ok!(solve_stiff(&model, method, (0.0, 4.0), v1(0.0), &opts().fixed_step(0.25)), what);
        let ev = evs(&sol.events);
        println!("{what}: {ev:?} t = {:?}", &sol.t[6..sol.t.len().min(12)]);
        assert_eq!(ev.len(), 1, "{what}: {ev:?}");
        assert!(ulps(ev[0].0, 2.0) <= 4, "{what}: {ev:?}");
        assert!(sol.t.windows(2).all(|w| w[1] > w[0]), "{what}: repeated output times");
    }
}

#[test]
fn rk4_zero_exactly_at_a_fixed_step_end() {
    zero_exactly_at_a_fixed_step_end(Method::Rk4);
}

#[test]
fn rk4_every_kind_with_zero_at_a_fixed_step_end() {
    every_kind_with_zero_at_a_fixed_step_end(Method::Rk4);
}

#[test]
fn rk4_zero_inside_a_fixed_step() {
    zero_inside_a_fixed_step(Method::Rk4);
}

/// x = cos t (x' = v, v' = −x, x(0) = 1, v(0) = 0); terminal guard `x − 0.5`
/// with Direction::Rising: the falling zero π/3 is ignored, the run stops at
/// 5π/3 (x = 0.5, v = sin(5π/3)... = +√3/2 on the rising branch: v = −sin t
/// = √3/2). Also with max_step 10 (one step may hold both zeros). Time to
/// 1e-8 (rtol 1e-10 on an O(1) oscillator).
fn rising_terminal_ignores_first_falling_zero(method: Method) {
    for affine in [true, false] {
        for ms in [f64::INFINITY, 10.0] {
            let g = Guard::terminal("half").direction(Direction::Rising);
            let g = if affine { g.affine(vec![(0, 1.0)]) } else { g };
            let model = Closure::<2>::new(|_t, x, _m, dx| {
                dx[0] = x[1];
                dx[1] = -x[0];
            })
            .with_guards(vec![g], |_, _, x, _| x[0] - 0.5);
            let what = format!("affine {affine} max_step {ms} {method:?}");
            let sol = ok!(solve_stiff(&model, method, (0.0, 10.0), v2(1.0, 0.0), &opts().max_step(ms)), what);
            let (t, x) = sol.last().unwrap();
            println!("{what}: {:?} terminated {:?} end {t}", evs(&sol.events), sol.terminated);
            let term = sol.terminated.expect("terminated");
            assert!((term.0 - 5.0 * PI / 3.0).abs() < 1e-8, "{what}: stopped at {} vs {}", term.0, 5.0 * PI / 3.0);
            assert!((t - 5.0 * PI / 3.0).abs() < 1e-8, "{what}: end {t}");
            assert!((x[0] - 0.5).abs() < 1e-8 && (x[1] - 0.75f64.sqrt()).abs() < 1e-8, "{what}: {:?}", x.as_slice());
        }
    }
}

/// Terminal at the same instant as a switching crossing: same model,
/// terminal guard `x − 1`: stop at t = 2 with x = 1.
fn terminal_at_the_same_instant_as_a_crossing(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0)).with_guards(
        vec![Guard::switching("s").affine(vec![(0, 1.0)]), Guard::terminal("stop").affine(vec![(0, 1.0)])],
        |_, _, x, _| x[0] - 1.0,
    );
    let sol = ok!(solve_stiff(&model, method, (0.0, 4.0), v1(0.0), &opts()), method);
    let (t, x) = sol.last().unwrap();
    println!("{method:?}: {:?} terminated {:?} end ({t}, {})", evs(&sol.events), sol.terminated, x[0]);
    let term = sol.terminated.expect("terminated");
    assert_eq!(term.1.index(), 1, "{method:?}");
    assert!((term.0 - 2.0).abs() < 1e-14 && (t - 2.0).abs() < 1e-14, "{method:?}: {term:?} {t}");
    assert!((x[0] - 1.0).abs() < 1e-14, "{method:?}: x = {}", x[0]);
}

/// Runs x' = 1 on `span` with one non-affine observer guard `h(t)` (t only,
/// so the trace is exact), returns (events, output times, guard calls).
fn observer_run(
    method: Method,
    span: (f64, f64),
    o: &Options,
    h: impl Fn(f64) -> f64 + Send + Sync + 'static,
) -> (Vec<(f64, usize, EventKind)>, Vec<f64>, usize) {
    let calls = Arc::new(AtomicUsize::new(0));
    let c2 = calls.clone();
    let model =
        Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0).with_guards(vec![Guard::observer("h")], move |_, t, _, _| {
            c2.fetch_add(1, Ordering::Relaxed);
            h(t)
        });
    let sol = ok!(solve_stiff(&model, method, span, v1(0.0), o), method);
    (evs(&sol.events), sol.t.clone(), calls.load(Ordering::Relaxed))
}

/// h(t) = max(0, 1 − t) − max(0, t − c), c = 1 + L: positive before 1,
/// exactly 0 on [1, c], negative after c. One sign change: one observer
/// event, at the plateau's end c (the first point on the new side; the
/// engine's documented zero of a bracket whose left part is a plateau).
/// Tolerance: 8 ulp of c, plus 1e-15 for the rounding of `t − c`. The cost
/// of the plateau over the plain crossing h = 1 − t (c = 1): measured
/// (logging the guard's t), ~90–130 extra calls are the Hermite
/// enclosure halving towards the corner at c (3 calls per level, ~30
/// levels: the guard is not C⁴ there) and ~40 the plateau bracket itself
/// (≈ 22 doublings from a left end 1.6e-9 inside the plateau, then ≈ 18
/// halvings). Budget: 150 extra calls over the whole run.
fn plateau_lengths_observer(method: Method) {
    let (_, _, base) = observer_run(method, (0.0, 3.0), &opts(), |t| 1.0 - t);
    let mut bad = Vec::new();
    for l in [f64::EPSILON, 1e-12, 1e-10, 1e-6, 0.25, 0.5, 1.0, 1.7] {
        let c = 1.0 + l;
        let (ev, ts, calls) = observer_run(method, (0.0, 3.0), &opts(), move |t| (1.0 - t).max(0.0) - (t - c).max(0.0));
        println!("{method:?} L = {l:e}: {ev:?} guard calls {calls} (plain crossing {base})");
        let good = strictly_increasing(&ts)
            && ev.len() == 1
            && (ulps(ev[0].0, c) <= 8 || (ev[0].0 - c).abs() <= 1e-15)
            && calls < base + 150;
        if !good {
            bad.push(format!(
                "L = {l:e}: {ev:?} (expected one at {c}), {calls} guard calls vs {base} for a plain crossing"
            ));
        }
    }
    assert!(bad.is_empty(), "{method:?}: {bad:#?}");
}

/// The same with fixed steps of 0.25 (steps end at 1, the plateau's
/// start: each step then begins with the guard exactly 0 for L ≥ 0.25,
/// the bracket's left end is an exact zero).
fn plateau_from_a_step_start_fixed_step(method: Method) {
    let o = opts().fixed_step(0.25);
    let (_, _, base) = observer_run(method, (0.0, 3.0), &o, |t| 1.0 - t);
    let mut bad = Vec::new();
    for l in [1e-10, 0.1, 0.25, 0.3, 0.5, 0.75, 1.0] {
        let c = 1.0 + l;
        let (ev, ts, calls) = observer_run(method, (0.0, 3.0), &o, move |t| (1.0 - t).max(0.0) - (t - c).max(0.0));
        println!("{method:?} fixed L = {l:e}: {ev:?} guard calls {calls} (plain {base})");
        let good = strictly_increasing(&ts)
            && ev.len() == 1
            && (ulps(ev[0].0, c) <= 8 || (ev[0].0 - c).abs() <= 1e-15)
            // The guard has two corners (at 1 and at c). A corner defeats
            // the cubic Hermite model: each step touching one is halved to
            // the enclosure's depth limit, 3 samples a level for 30 levels,
            // plus ~40 for the bracket. At most two steps per corner:
            // 2 corners · 2 steps · (90 + 40) = 520 (measured: ≤ 457).
            && calls < base + 520;
        if !good {
            bad.push(format!("L = {l:e}: {ev:?} (expected one at {c}), {calls} calls vs {base}"));
        }
    }
    assert!(bad.is_empty(), "{method:?} fixed step 0.25: {bad:#?}");
}

/// Plateau over the whole last step but its last point: h = 1 − t before
/// 1, 0 on [1, 2), −1 at t ≥ 2; span (0, 2). The guard is negative only at
/// t_end = 2: one event, at 2 (to 4 ulp).
fn plateau_to_the_last_point(method: Method) {
    for o in [opts(), opts().fixed_step(0.5)] {
        let (ev, ts, _) = observer_run(method, (0.0, 2.0), &o, |t| {
            if t < 1.0 {
                1.0 - t
            } else if t < 2.0 {
                0.0
            } else {
                -1.0
            }
        });
        println!("{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
        assert!(strictly_increasing(&ts), "{method:?}: output times");
        assert_eq!(ev.len(), 1, "{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
        assert!(ulps(ev[0].0, 2.0) <= 4, "{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
    }
}

/// Isolated exact zeros: h = 1 − t with fixed steps 0.3 (the zero is
/// inside a step, at a representable time: the secant or the probe lands
/// on it) and 0.25 (the zero is a step end). One event at 1 to 4 ulp.
fn isolated_exact_zero(method: Method) {
    for h in [0.3, 0.25, 0.125, 0.7] {
        let (ev, ts, _) = observer_run(method, (0.0, 2.0), &opts().fixed_step(h), |t| 1.0 - t);
        println!("{method:?} h = {h}: {ev:?}");
        assert!(strictly_increasing(&ts), "{method:?}: output times");
        assert_eq!(ev.len(), 1, "{method:?} h = {h}: {ev:?}");
        let ulp_tol = if method == Method::Dop853 { 8 } else { 4 };
        assert!(ulps(ev[0].0, 1.0) <= ulp_tol, "{method:?} h = {h}: {ev:?}");
    }
}

/// Zero, then positive, then negative: h = (t − 1)²(1.5 − t): a touch at 1
/// (no sign change: no event), a crossing at 1.5. One event at 1.5 (4 ulp),
/// adaptive and with fixed steps that end at the touch (0.5, 0.25) or not.
fn touch_then_crossing(method: Method) {
    for o in [opts(), opts().fixed_step(0.5), opts().fixed_step(0.25), opts().fixed_step(0.3)] {
        let (ev, ts, _) = observer_run(method, (0.0, 2.2), &o, |t| (t - 1.0) * (t - 1.0) * (1.5 - t));
        println!("{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
        assert!(strictly_increasing(&ts), "{method:?}: output times");
        assert_eq!(ev.len(), 1, "{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
        assert!(ulps(ev[0].0, 1.5) <= 4, "{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
    }
}

/// Zero on a plateau, then positive, then negative: h = 0 on [1, 1.2],
/// t − 1.2 on [1.2, 1.4], 1.6 − t after 1.4 (so it is positive on (1.2,
/// 1.6), zero at 1.6), and 1 − t before 1. Sign changes: + → 0 → +
/// (none), + → − at 1.6. Expected: a single event at 1.6.
fn plateau_then_positive_then_negative(method: Method) {
    let h = |t: f64| {
        if t < 1.0 {
            1.0 - t
        } else if t <= 1.2 {
            0.0
        } else if t <= 1.4 {
            t - 1.2
        } else {
            1.6 - t
        }
    };
    for o in [opts(), opts().fixed_step(0.5), opts().fixed_step(0.25)] {
        let (ev, ts, _) = observer_run(method, (0.0, 2.0), &o, h);
        println!("{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
        assert!(strictly_increasing(&ts), "{method:?}: output times");
        assert_eq!(ev.len(), 1, "{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
        assert!((ev[0].0 - 1.6).abs() <= 1e-14, "{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
    }
}

/// Non-affine observer h = 1 − t exactly zero at t_end = 1 (span (0, 1)):
/// one event at 1, the output ends at 1 once.
fn nonaffine_zero_at_t_end(method: Method) {
    for o in [opts(), opts().fixed_step(0.25), opts().fixed_step(0.3)] {
        let (ev, ts, _) = observer_run(method, (0.0, 1.0), &o, |t| 1.0 - t);
        println!("{method:?} fixed {:?}: {ev:?} t = {:?}", o.get_fixed_step(), &ts[ts.len().saturating_sub(3)..]);
        assert!(strictly_increasing(&ts), "{method:?}: output times {ts:?}");
        assert_eq!(ev.len(), 1, "{method:?} fixed {:?}: {ev:?}", o.get_fixed_step());
        assert!(ulps(ev[0].0, 1.0) <= 4, "{method:?}: {ev:?}");
        assert_eq!(*ts.last().unwrap(), 1.0);
    }
}

/// Affine observer x − 0.5 on x' = 1 with fixed steps of 0.25 (steps end
/// exactly at the zero) and 0.125: one event at 0.5, output strictly
/// increasing (no repeated point), x exact.
fn affine_zero_at_fixed_step_end(method: Method) {
    for h in [0.25, 0.125, 0.5] {
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
            .with_guards(vec![Guard::observer("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.5);
        let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &opts().fixed_step(h)), method);
        let ev = evs(&sol.events);
        println!("{method:?} h = {h}: {ev:?} t = {:?}", sol.t);
        assert!(strictly_increasing(&sol.t), "{method:?} h = {h}: {:?}", sol.t);
        assert_eq!(ev.len(), 1, "{method:?} h = {h}: {ev:?}");
        // DOP853's interpolant is a sum of 8 nested rounded terms: near the
        // step's end it may differ from the end state by a few ulp, so its
        // zero by 8 ulp of t (others: 4)
        let ulp_tol = if method == Method::Dop853 { 8 } else { 4 };
        assert!(ulps(ev[0].0, 0.5) <= ulp_tol, "{method:?} h = {h}: {ev:?}");
    }
}

/// Switching guard exactly zero at a fixed step's end and crossing:
/// x' = 1 + 0.5 sgn(x − 0.5), x(0) = 0: rate 0.5 until x = 0.5 at t = 1
/// (a step end for h = 0.25, exact in binary), then 1.5: x(2) = 2. One
/// Cross at 1, output strictly increasing.
fn switching_cross_at_fixed_step_end(method: Method) {
    for h in [0.25, 0.5, 0.125] {
        let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
            .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.5);
        let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &opts().fixed_step(h)), method);
        let ev = evs(&sol.events);
        let (_, x) = sol.last().unwrap();
        println!("{method:?} h = {h}: {ev:?} x(2) = {} t = {:?}", x[0], sol.t);
        assert!(strictly_increasing(&sol.t), "{method:?} h = {h}: {:?}", sol.t);
        assert_eq!(ev.len(), 1, "{method:?} h = {h}: {ev:?}");
        assert_eq!(ev[0].2, EventKind::Cross, "{method:?} h = {h}");
        let ulp_tol = if method == Method::Dop853 { 8 } else { 4 };
        assert!(ulps(ev[0].0, 1.0) <= ulp_tol, "{method:?} h = {h}: {ev:?}");
        assert!((x[0] - 2.0).abs() < 1e-12, "{method:?} h = {h}: x(2) = {}", x[0]);
    }
}

/// Switching guard touching zero at a step end and turning back:
/// x' = (1 − t)·(1 + 0.5 sgn(x − 0.5))... in the − mode x' = 0.5(1 − t),
/// x(0) = 0.25 ⇒ x = 0.25 + 0.5(t − t²/2), x(1) = 0.5 exactly, x'(1) = 0:
/// a touch (RK4/fixed steps of 0.25 integrate the quadratic exactly in
/// binary). The field turns back: no Cross, no SlideBegin; x(2) = 0.25
/// (symmetric), to 1e-12. A Graze is acceptable, a mode change is not.
fn switching_touch_at_step_end(method: Method) {
    for o in [opts().fixed_step(0.25), opts().fixed_step(0.5), opts()] {
        let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = (1.0 - t) * (1.0 + 0.5 * m.sgn_at(0)))
            .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.5);
        let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v1(0.25), &o), method);
        let ev = evs(&sol.events);
        let (_, x) = sol.last().unwrap();
        println!("{method:?} fixed {:?}: {ev:?} x(2) = {}", o.get_fixed_step(), x[0]);
        assert!(strictly_increasing(&sol.t), "{method:?}: {:?}", sol.t);
        // The computed solution may not touch exactly: DOP853's degree-7
        // interpolant rounds the touch by ~ε upward, which is a genuine
        // pair of zeros of the computed solution √(ε·|x''|⁻¹) ≈ 3e-8 either
        // side of t = 1 (docs/guarantees.md: zeros of the computed
        // solution). Either no crossing, grazes only, or such a pair.
        let pair = ev.len() == 2 && ev.iter().all(|e| e.2 == EventKind::Cross && (e.0 - 1.0).abs() < 1e-7);
        assert!(
            pair || ev.iter().all(|e| e.2 == EventKind::Graze),
            "{method:?} fixed {:?}: {ev:?}",
            o.get_fixed_step()
        );
        // Ros4 (approximate Jacobian / time derivative) is not exact on the
        // quadratic: 1e-8 for it
        let tol = if method == Method::Ros4 { 1e-8 } else { 1e-9 };
        assert!((x[0] - 0.25).abs() < tol, "{method:?} fixed {:?}: x(2) = {}", o.get_fixed_step(), x[0]);
    }
}

/// Observer touching at a step end: h = −(t − 1)² (t only) with fixed
/// steps ending at 1, and the affine x − 0.5 with x = t − t²/2 (x(1) = 0.5,
/// x'(1) = 0): no sign change, no event.
fn observer_touch_at_step_end(method: Method) {
    for o in [opts().fixed_step(0.25), opts().fixed_step(0.5), opts()] {
        let (ev, ts, _) = observer_run(method, (0.0, 2.0), &o, |t| -(t - 1.0) * (t - 1.0));
        println!("{method:?} fixed {:?} nonaffine: {ev:?}", o.get_fixed_step());
        assert!(strictly_increasing(&ts));
        assert!(ev.is_empty(), "{method:?} fixed {:?} non-affine touch: {ev:?}", o.get_fixed_step());
        let model = Closure::<1>::new(|t, _x, _m, dx| dx[0] = 1.0 - t)
            .with_guards(vec![Guard::observer("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.5);
        let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &o), method);
        let ev = evs(&sol.events);
        let x1 = sol.eval(1.0).map(|x| x[0]);
        println!("{method:?} fixed {:?} affine: {ev:?} x(1) = {x1:?}", o.get_fixed_step());
        // a touch from below at exactly 0 (if x(1) rounds to ≤ 0.5): no event
        if x1.is_some_and(|v| v <= 0.5) {
            assert!(ev.is_empty(), "{method:?} fixed {:?} affine touch: {ev:?}", o.get_fixed_step());
        }
    }
}

/// A zero one ulp before a step end: x' = 1, observer x − (1 − ulp/2)
/// with fixed steps 0.25: the event must be in the step ending at 1, once.
/// And a zero one ulp after the step end (1 + ulp): in the next step, once.
fn zero_one_ulp_from_step_end(method: Method) {
    for c in [1.0 - f64::EPSILON / 2.0, next_up(1.0), 1.0 - f64::EPSILON] {
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
            .with_guards(vec![Guard::observer("x").affine(vec![(0, 1.0)])], move |_, _, x, _| x[0] - c);
        let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &opts().fixed_step(0.25)), method);
        let ev = evs(&sol.events);
        println!("{method:?} c = {c:e}: {ev:?}");
        assert!(strictly_increasing(&sol.t), "{method:?}: {:?}", sol.t);
        assert_eq!(ev.len(), 1, "{method:?} c = {c}: {ev:?}");
        assert!(ulps(ev[0].0, c) <= 4, "{method:?} c = {c}: {ev:?}");
    }
}

/// Terminal non-affine guard exactly zero at a fixed step end: h = 1 − t:
/// the run stops at 1 exactly, the last output point is 1, once.
fn terminal_at_fixed_step_end(method: Method) {
    let model =
        Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0).with_guards(vec![Guard::terminal("t")], |_, t, _, _| 1.0 - t);
    let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &opts().fixed_step(0.25)), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} terminated {:?} t = {:?}", sol.terminated, sol.t);
    assert!(strictly_increasing(&sol.t), "{method:?}: {:?}", sol.t);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert!(ulps(ev[0].0, 1.0) <= 4);
    assert!(sol.terminated.is_some());
    assert!(ulps(*sol.t.last().unwrap(), 1.0) <= 4, "{:?}", sol.t);
}

/// RK4 (fixed step only) on the step-end cases.
mod rk4 {
    use super::*;
    #[test]
    fn plateau_fixed() {
        plateau_from_a_step_start_fixed_step(Method::Rk4)
    }
    #[test]
    fn isolated() {
        isolated_exact_zero(Method::Rk4)
    }
    #[test]
    fn affine_step_end() {
        affine_zero_at_fixed_step_end(Method::Rk4)
    }
    #[test]
    fn switching_step_end() {
        switching_cross_at_fixed_step_end(Method::Rk4)
    }
    #[test]
    fn ulp_from_step_end() {
        zero_one_ulp_from_step_end(Method::Rk4)
    }
    #[test]
    fn terminal_step_end() {
        terminal_at_fixed_step_end(Method::Rk4)
    }
    #[test]
    fn touch_switching_fixed() {
        for h in [0.25, 0.5] {
            let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = (1.0 - t) * (1.0 + 0.5 * m.sgn_at(0)))
                .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.5);
            let sol = ok!(solve_stiff(&model, Method::Rk4, (0.0, 2.0), v1(0.25), &opts().fixed_step(h)), h);
            let ev = evs(&sol.events);
            let (_, x) = sol.last().unwrap();
            println!("rk4 h = {h}: {ev:?} x(2) = {}", x[0]);
            assert!(ev.iter().all(|e| e.2 == EventKind::Graze), "h = {h}: {ev:?}");
            assert!((x[0] - 0.25).abs() < 1e-12, "h = {h}: x(2) = {}", x[0]);
        }
    }
    #[test]
    fn ladder_fixed() {
        // x = cos t with RK4 h = 0.05 (phase error ~1e-6 over 5 periods)
        let cs = [-0.98, -0.5, 0.0, 0.5, 0.98];
        let guards: Vec<Guard> = cs.iter().map(|_| Guard::observer("c").affine(vec![(0, 1.0)])).collect();
        let model = Closure::<2>::new(|_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        })
        .with_guards(guards, move |i, _, x, _| x[0] - cs[i]);
        let t_end = 5.3 * 2.0 * std::f64::consts::PI;
        let sol = ok!(solve_stiff(&model, Method::Rk4, (0.0, t_end), v2(1.0, 0.0), &opts().fixed_step(0.5)), "rk4");
        for (i, &c) in cs.iter().enumerate() {
            let n = sol.events.iter().filter(|e| e.guard.index() == i).count();
            // 5 full periods ⇒ 10 zeros, plus in the last 0.3 period: +a at 2π·5 + a if a < 0.3·2π
            let a = c.acos();
            let extra = usize::from(a < 0.3 * 2.0 * std::f64::consts::PI);
            assert_eq!(n, 10 + extra, "c = {c}: {n}");
        }
    }
}

/// Falling ball with a terminal guard at the floor.
struct Drop;

impl Model for Drop {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _m: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -9.81;
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::terminal("floor").affine(vec![(0, 1.0)]).direction(filippov::Direction::Falling)]
            .into_iter()
            .collect()
    }
    fn guard(&self, _i: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        x[0]
    }
}

#[test]
fn terminal_event_stops_the_run_exactly() {
    let sol = solve(Drop, Method::Dopri5, (0.0, 10.0), SVector::from([2.0, 0.0]), &Options::default()).unwrap();
    let t_hit = (2.0f64 * 2.0 / 9.81).sqrt();
    let (t, x) = sol.last().unwrap();
    assert_eq!(sol.terminated.map(|(_, g)| g.index()), Some(0));
    assert!((t - t_hit).abs() < 1e-14, "{t} vs {t_hit}");
    assert!(x[0] <= 0.0 && x[0] > -1e-13);
    assert_eq!(sol.events.len(), 1);
    assert_eq!(sol.events[0].kind, EventKind::Terminal);
    // starting exactly on the floor moving up does not stop at t0
    let sol = solve(Drop, Method::Dopri5, (0.0, 10.0), SVector::from([0.0, 5.0]), &Options::default()).unwrap();
    let (t, _) = sol.last().unwrap();
    assert!((t - 10.0 / 9.81).abs() < 1e-12, "lands at 2 v0 / g, got {t}");
}

per_method! {
    zero_at_a_representable_time_is_reported_exactly,
    guard_identically_zero_on_an_interval_is_located_where_it_leaves_zero,
    two_ulp_span_with_event,
    zero_inside_a_fixed_step,
    rising_terminal_ignores_first_falling_zero,
    plateau_lengths_observer,
    plateau_from_a_step_start_fixed_step,
    plateau_to_the_last_point,
    isolated_exact_zero,
    plateau_then_positive_then_negative,
    nonaffine_zero_at_t_end,
    switching_touch_at_step_end,
    observer_touch_at_step_end,
    terminal_at_fixed_step_end,
}

// (event times to a few ulp on motion these methods integrate to rounding:
// not Rodas5P, see `per_method_ulp!`)
per_method_ulp! {
    zero_exactly_at_t_end_is_reported,
    zero_exactly_at_a_fixed_step_end,
    every_kind_with_zero_at_a_fixed_step_end,
    terminal_at_the_same_instant_as_a_crossing,
    touch_then_crossing,
    affine_zero_at_fixed_step_end,
    switching_cross_at_fixed_step_end,
    zero_one_ulp_from_step_end,
}

/// A guard of `t` alone that is exactly zero at a representable time is
/// reported within one ulp of it (the narrowed sentence of
/// docs/guarantees.md): the event time is the secant zero of the final
/// bracket, `ta + carried + θ·h` rounded once, and that single rounding of
/// the motion's time can land on the neighbour of the time at which the
/// guard's value was exactly zero. Terminal guards `te − t`, te = t0 + 3 +
/// 0.25k, beside an exact relay `x'' = −sgn(x)` from (1e-2, 0) (restarts
/// that carry the clock's residual) or beside a smooth field, t0 from 0 to
/// 1e9 (a hostile test found such 1-ulp reports; never 2).
#[test]
fn a_time_guard_zero_at_a_representable_time_is_reported_within_an_ulp() {
    let mut off_cases = Vec::new();
    for method in [Method::Dopri5, Method::Dop853] {
        for t0 in [0.0, 1e3, 1e7, 1e9] {
            for relay in [false, true] {
                for k in 0..20 {
                    let te = t0 + 3.0 + 0.25 * f64::from(k);
                    let model = Closure::<2>::new(move |_t, x, m, dx| {
                        dx[0] = x[1];
                        dx[1] = if relay { -m.sgn_at(0) } else { -1.0 };
                    })
                    .with_guards(
                        vec![Guard::switching("x").affine(vec![(0, 1.0)]), Guard::terminal("stop")],
                        move |i, t, x, _| if i == 0 { x[0] + if relay { 0.0 } else { 10.0 } } else { te - t },
                    );
                    let sol = ok!(solve(&model, method, (t0, t0 + 100.0), v2(1e-2, 0.0), &Options::default()), method);
                    let (tl, _) = sol.last().unwrap();
                    let off = (tl - te) / ulp(te);
                    if off != 0.0 {
                        println!("{method:?}, t0 = {t0}, relay {relay}: stopped at {tl}, {off} ulp");
                        off_cases.push((relay, off));
                    }
                }
            }
        }
    }
    println!("{} of 320 one ulp off", off_cases.len());
    assert!(off_cases.iter().all(|&(_, off)| off.abs() <= 1.0), "{off_cases:?}");
}

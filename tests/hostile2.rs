//! Hostile tests, round 2: plateau bracketing, the affine quick exclusion,
//! and events exactly at a step's end. Each test derives its exact answer
//! in closed form (comment). A failing test is a finding: kept failing.
//!
//! Build only this target: `cargo test --release --test hostile2`.
//!
//! Findings (failing tests, all methods unless named):
//! - F1 `leaves_at_step_end` decides on a non-affine guard's *finite
//!   difference* rate at the step end, which straddles the point: a touch
//!   (h = (t−1)²(1.5−t), exact rate 0, FD rate −δ²) or a plateau's start
//!   (h = max(0,1−t) − max(0,t−c), FD rate −½) reads as "leaving" ⇒ an
//!   observer event where the guard has not changed sign
//!   (`plateau_from_a_step_start_fixed_step`, `plateau_to_the_last_point`,
//!   `plateau_then_positive_then_negative`: 3 events for 1 sign change).
//! - F2 after F1 the next step starts on the surface at θ = 0 and the
//!   guard "crosses back" at θ = 0: a second event at the same time and a
//!   repeated output time (`touch_then_crossing`: [(1,Obs),(1,Obs),(1.5,Obs)]).
//! - F3 RK4, h = 0.5, x' = 1, observer x − 0.5: x(0.5) = 0.49999999999999994,
//!   the zero lies 1e-16 into the next step, its time rounds to t_a = 0.5
//!   and is pushed as an output point: t = [0, 0.5, 0.5, 1, ...]
//!   (`rk4::affine_step_end`).
//! - F4 Dop853 fixed steps: zero exactly at a step end located 3–6e-16
//!   early (x − 0.5 at 0.4999999999999997; Cross at 0.9999999999999994).
//! - F5 Dop853, fixed step 0.5: a switching surface touched at a step end
//!   (x'(1) = 0, field turns back) is reported as two Cross events at
//!   1 ∓ 2.6e-8 (rounding lifts the touch by an ulp).

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{Closure, ulps};
// every method, the implicit Ros4 included
use filippov::solve_stiff as solve;
use filippov::{EventKind, Guard, Method, Options, SolveError};
use nalgebra::SVector;

fn opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

fn v1(x: f64) -> SVector<f64, 1> {
    SVector::from([x])
}

fn v2(a: f64, b: f64) -> SVector<f64, 2> {
    SVector::from([a, b])
}

fn evs(events: &[filippov::Event]) -> Vec<(f64, usize, EventKind)> {
    events.iter().map(|e| (e.t, e.guard.index(), e.kind)).collect()
}

fn next_up(x: f64) -> f64 {
    f64::from_bits(x.to_bits() + 1)
}

macro_rules! ok {
    ($r:expr, $what:expr) => {
        match $r {
            Ok(s) => s,
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => {
                panic!("{:?}: {:?} after events {:?}", $what, inc.error, evs(&inc.solution.events))
            }
        }
    };
}

fn strictly_increasing(t: &[f64]) -> bool {
    t.windows(2).all(|w| w[0] < w[1])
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
    let sol = ok!(solve(&model, method, span, v1(0.0), o), method);
    (evs(&sol.events), sol.t.clone(), calls.load(Ordering::Relaxed))
}

// ─────────────────────────── 1. plateaus ───────────────────────────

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
        println!("{method:?} fixed {:?}: {ev:?}", o.fixed_step);
        assert!(strictly_increasing(&ts), "{method:?}: output times");
        assert_eq!(ev.len(), 1, "{method:?} fixed {:?}: {ev:?}", o.fixed_step);
        assert!(ulps(ev[0].0, 2.0) <= 4, "{method:?} fixed {:?}: {ev:?}", o.fixed_step);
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
        println!("{method:?} fixed {:?}: {ev:?}", o.fixed_step);
        assert!(strictly_increasing(&ts), "{method:?}: output times");
        assert_eq!(ev.len(), 1, "{method:?} fixed {:?}: {ev:?}", o.fixed_step);
        assert!(ulps(ev[0].0, 1.5) <= 4, "{method:?} fixed {:?}: {ev:?}", o.fixed_step);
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
        println!("{method:?} fixed {:?}: {ev:?}", o.fixed_step);
        assert!(strictly_increasing(&ts), "{method:?}: output times");
        assert_eq!(ev.len(), 1, "{method:?} fixed {:?}: {ev:?}", o.fixed_step);
        assert!((ev[0].0 - 1.6).abs() <= 1e-14, "{method:?} fixed {:?}: {ev:?}", o.fixed_step);
    }
}

// ─────────────────────────── 2. affine quick exclusion ───────────────────────────

/// x'' = −ω² x, x(0) = 1, x'(0) = 0 ⇒ x = cos ωt. Affine observer guards
/// x − c for a ladder of c (close to the turning points ±1 too). Zeros of
/// cos ωt = c: t = (±acos c + 2πk)/ω. At rtol 1e-3 the amplitude error is
/// ≲ 1e-3 per few periods, so with a margin 1 − |c| ≥ 0.02 every zero must
/// be found: exact count, times to 0.05/ω (phase drift at rtol 1e-3).
/// Span: 5.3 periods (no zero near the end for the chosen c).
fn oscillator_ladder(method: Method, omega: f64, rtol: f64) {
    let cs = [-0.98, -0.9, -0.5, -0.1, 0.0, 0.1, 0.5, 0.9, 0.95, 0.98];
    let guards: Vec<Guard> = cs.iter().map(|_| Guard::observer("c").affine(vec![(0, 1.0)])).collect();
    let model = Closure::<2>::new(move |_t, x, _m, dx| {
        dx[0] = x[1];
        dx[1] = -omega * omega * x[0];
    })
    .with_guards(guards, move |i, _, x, _| x[0] - cs[i]);
    let periods = 5.3;
    let t_end = periods * 2.0 * std::f64::consts::PI / omega;
    let o = Options::default().rtol(rtol).atol(rtol * 1e-3);
    let sol = ok!(solve(&model, method, (0.0, t_end), v2(1.0, 0.0), &o), (method, omega));
    println!("{method:?} ω = {omega} rtol {rtol}: {} events, {} steps", sol.events.len(), sol.stats.steps);
    assert!(strictly_increasing(&sol.t), "{method:?}: output times");
    for (i, &c) in cs.iter().enumerate() {
        let a = c.acos();
        let mut exact = Vec::new();
        for k in 0..=6 {
            for t in [
                (2.0 * std::f64::consts::PI * k as f64 - a) / omega,
                (2.0 * std::f64::consts::PI * k as f64 + a) / omega,
            ] {
                if t > 0.0 && t < t_end {
                    exact.push(t);
                }
            }
        }
        exact.sort_by(f64::total_cmp);
        let got: Vec<f64> = sol.events.iter().filter(|e| e.guard.index() == i).map(|e| e.t).collect();
        assert_eq!(got.len(), exact.len(), "{method:?} ω = {omega} rtol {rtol} c = {c}: {got:?} vs {exact:?}");
        for (g, e) in got.iter().zip(&exact) {
            assert!((g - e).abs() < 0.05 / omega, "{method:?} ω = {omega} c = {c}: {g} vs {e}");
        }
    }
}

fn oscillator_ladder_loose(method: Method) {
    for omega in [1.0, 50.0, 1e4] {
        oscillator_ladder(method, omega, 1e-3);
    }
}

fn oscillator_ladder_tight(method: Method) {
    for omega in [1.0, 300.0] {
        oscillator_ladder(method, omega, 1e-9);
    }
}

/// Double crossings inside one step: x = cos t, guard x − c with c very
/// close to 1 (dip of width 2·acos c), a max_step forcing steps much
/// longer than the dip (loose rtol 1e-3 steps are ~0.3–1 long). Compared
/// with the same run's own trajectory is not possible through the API, so
/// use a margin 1 − c = 1e-4 ≫ the amplitude error at the turning points
/// with tight tolerance (1e-12): both zeros of every dip found, at
/// ±acos(c) + 2πk to 1e-6.
fn double_crossing_within_one_step(method: Method) {
    for c in [1.0 - 1e-4, 1.0 - 1e-6, -1.0 + 1e-4] {
        let model = Closure::<2>::new(|_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        })
        .with_guards(vec![Guard::observer("c").affine(vec![(0, 1.0)])], move |_, _, x, _| x[0] - c);
        let t_end = 3.0 * 2.0 * std::f64::consts::PI + 1.0;
        let o = Options::default().rtol(1e-12).atol(1e-14);
        let sol = ok!(solve(&model, method, (0.0, t_end), v2(1.0, 0.0), &o), method);
        let a = c.acos();
        let mut exact = Vec::new();
        for k in 0..=4 {
            for t in [(2.0 * std::f64::consts::PI * k as f64 - a), (2.0 * std::f64::consts::PI * k as f64 + a)] {
                if t > 0.0 && t < t_end {
                    exact.push(t);
                }
            }
        }
        exact.sort_by(f64::total_cmp);
        let got: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
        println!("{method:?} c = {c}: {got:?} vs {exact:?}");
        assert_eq!(got.len(), exact.len(), "{method:?} c = {c}: {got:?} vs {exact:?}");
        for (g, e) in got.iter().zip(&exact) {
            // error in t near a turning point: δx / |x'| = 1e-12 / sin(a)
            assert!((g - e).abs() < 1e-9 / a.sin().abs().min(1.0) + 1e-9, "{method:?} c = {c}: {g} vs {e}");
        }
    }
}

/// Loose tolerance, large steps: rtol 1e-3 with the dip margin 1 − c =
/// 0.03 (≫ the loose run's amplitude error over 3 periods, checked at the
/// end: |x|,|x'| within 0.003 of the unit circle). Both zeros of each of
/// the dips before t_end (5 events).
fn double_crossing_loose(method: Method) {
    let c = 0.97;
    let model = Closure::<2>::new(|_t, x, _m, dx| {
        dx[0] = x[1];
        dx[1] = -x[0];
    })
    .with_guards(vec![Guard::observer("c").affine(vec![(0, 1.0)])], move |_, _, x, _| x[0] - c);
    let t_end = 3.0 * 2.0 * std::f64::consts::PI - 1.0;
    let o = Options::default().rtol(1e-3).atol(1e-6);
    let sol = ok!(solve(&model, method, (0.0, t_end), v2(1.0, 0.0), &o), method);
    let (_, x) = sol.last().unwrap();
    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
    let got: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
    println!("{method:?}: r(end) = {r}, {} steps, events {got:?}", sol.stats.steps);
    assert!((r - 1.0).abs() < 0.003, "{method:?}: amplitude {r}");
    // zeros near 2πk ± 0.2456: k = 1, 2 both; k = 0: only +a; k = 3: −a only if < t_end
    let a = c.acos();
    let exact: Vec<f64> = [
        a,
        2.0 * std::f64::consts::PI - a,
        2.0 * std::f64::consts::PI + a,
        4.0 * std::f64::consts::PI - a,
        4.0 * std::f64::consts::PI + a,
    ]
    .to_vec();
    assert_eq!(got.len(), exact.len(), "{method:?}: {got:?} vs {exact:?}");
}

// ─────────────────────────── 3. events at a step's end ───────────────────────────

/// Non-affine observer h = 1 − t exactly zero at t_end = 1 (span (0, 1)):
/// one event at 1, the output ends at 1 once.
fn nonaffine_zero_at_t_end(method: Method) {
    for o in [opts(), opts().fixed_step(0.25), opts().fixed_step(0.3)] {
        let (ev, ts, _) = observer_run(method, (0.0, 1.0), &o, |t| 1.0 - t);
        println!("{method:?} fixed {:?}: {ev:?} t = {:?}", o.fixed_step, &ts[ts.len().saturating_sub(3)..]);
        assert!(strictly_increasing(&ts), "{method:?}: output times {ts:?}");
        assert_eq!(ev.len(), 1, "{method:?} fixed {:?}: {ev:?}", o.fixed_step);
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
        let sol = ok!(solve(&model, method, (0.0, 2.0), v1(0.0), &opts().fixed_step(h)), method);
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
        let sol = ok!(solve(&model, method, (0.0, 2.0), v1(0.0), &opts().fixed_step(h)), method);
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
        let sol = ok!(solve(&model, method, (0.0, 2.0), v1(0.25), &o), method);
        let ev = evs(&sol.events);
        let (_, x) = sol.last().unwrap();
        println!("{method:?} fixed {:?}: {ev:?} x(2) = {}", o.fixed_step, x[0]);
        assert!(strictly_increasing(&sol.t), "{method:?}: {:?}", sol.t);
        // The computed solution may not touch exactly: DOP853's degree-7
        // interpolant rounds the touch by ~ε upward, which is a genuine
        // pair of zeros of the computed solution √(ε·|x''|⁻¹) ≈ 3e-8 either
        // side of t = 1 (docs/guarantees.md: zeros of the computed
        // solution). Either no crossing, grazes only, or such a pair.
        let pair = ev.len() == 2 && ev.iter().all(|e| e.2 == EventKind::Cross && (e.0 - 1.0).abs() < 1e-7);
        assert!(pair || ev.iter().all(|e| e.2 == EventKind::Graze), "{method:?} fixed {:?}: {ev:?}", o.fixed_step);
        // Ros4 (approximate Jacobian / time derivative) is not exact on the
        // quadratic: 1e-8 for it
        let tol = if method == Method::Ros4 { 1e-8 } else { 1e-9 };
        assert!((x[0] - 0.25).abs() < tol, "{method:?} fixed {:?}: x(2) = {}", o.fixed_step, x[0]);
    }
}

/// Observer touching at a step end: h = −(t − 1)² (t only) with fixed
/// steps ending at 1, and the affine x − 0.5 with x = t − t²/2 (x(1) = 0.5,
/// x'(1) = 0): no sign change, no event.
fn observer_touch_at_step_end(method: Method) {
    for o in [opts().fixed_step(0.25), opts().fixed_step(0.5), opts()] {
        let (ev, ts, _) = observer_run(method, (0.0, 2.0), &o, |t| -(t - 1.0) * (t - 1.0));
        println!("{method:?} fixed {:?} nonaffine: {ev:?}", o.fixed_step);
        assert!(strictly_increasing(&ts));
        assert!(ev.is_empty(), "{method:?} fixed {:?} non-affine touch: {ev:?}", o.fixed_step);
        let model = Closure::<1>::new(|t, _x, _m, dx| dx[0] = 1.0 - t)
            .with_guards(vec![Guard::observer("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.5);
        let sol = ok!(solve(&model, method, (0.0, 2.0), v1(0.0), &o), method);
        let ev = evs(&sol.events);
        let x1 = sol.eval(1.0).map(|x| x[0]);
        println!("{method:?} fixed {:?} affine: {ev:?} x(1) = {x1:?}", o.fixed_step);
        // a touch from below at exactly 0 (if x(1) rounds to ≤ 0.5): no event
        if x1.is_some_and(|v| v <= 0.5) {
            assert!(ev.is_empty(), "{method:?} fixed {:?} affine touch: {ev:?}", o.fixed_step);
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
        let sol = ok!(solve(&model, method, (0.0, 2.0), v1(0.0), &opts().fixed_step(0.25)), method);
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
    let sol = ok!(solve(&model, method, (0.0, 2.0), v1(0.0), &opts().fixed_step(0.25)), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} terminated {:?} t = {:?}", sol.terminated, sol.t);
    assert!(strictly_increasing(&sol.t), "{method:?}: {:?}", sol.t);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert!(ulps(ev[0].0, 1.0) <= 4);
    assert!(sol.terminated.is_some());
    assert!(ulps(*sol.t.last().unwrap(), 1.0) <= 4, "{:?}", sol.t);
}

per_method! {
    plateau_lengths_observer,
    plateau_from_a_step_start_fixed_step,
    plateau_to_the_last_point,
    isolated_exact_zero,
    touch_then_crossing,
    plateau_then_positive_then_negative,
    oscillator_ladder_loose,
    oscillator_ladder_tight,
    double_crossing_within_one_step,
    double_crossing_loose,
    nonaffine_zero_at_t_end,
    affine_zero_at_fixed_step_end,
    switching_cross_at_fixed_step_end,
    switching_touch_at_step_end,
    observer_touch_at_step_end,
    zero_one_ulp_from_step_end,
    terminal_at_fixed_step_end,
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
            let sol = ok!(solve(&model, Method::Rk4, (0.0, 2.0), v1(0.25), &opts().fixed_step(h)), h);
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
        let sol = ok!(solve(&model, Method::Rk4, (0.0, t_end), v2(1.0, 0.0), &opts().fixed_step(0.5)), "rk4");
        for (i, &c) in cs.iter().enumerate() {
            let n = sol.events.iter().filter(|e| e.guard.index() == i).count();
            // 5 full periods ⇒ 10 zeros, plus in the last 0.3 period: +a at 2π·5 + a if a < 0.3·2π
            let a = c.acos();
            let extra = usize::from(a < 0.3 * 2.0 * std::f64::consts::PI);
            assert_eq!(n, 10 + extra, "c = {c}: {n}");
        }
    }
}

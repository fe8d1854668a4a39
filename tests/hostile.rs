//! Hostile tests of the event engine's guarantees (outside tester). Each
//! test derives the exact answer in closed form (comment) and asserts it
//! with a tolerance that follows from the method and the tolerances. A
//! failing test is a finding: it is kept failing.
//!
//! Build only this target: `cargo test --release --test hostile`.

mod common;

use std::f64::consts::PI;
use std::time::{Duration, Instant};

use common::{Closure, ulps};
// every method, the implicit Ros4 included
use filippov::solve_stiff as solve;
use filippov::{Direction, EventKind, Guard, Method, Options, Repelling, RunError, SolveError};
use filippov_problems::CoulombOscillator;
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

// ─────────────────────────── start / end of span ───────────────────────────

/// x' = 1, x(0) = 0 on [0, 1]; observer and terminal guards `x − 1` (affine):
/// the zero is exactly at t_end = 1. The field is constant, so every method's
/// dense output is exact to rounding: the zero is in the closed step and
/// must be reported once, at 1 to 4 ulp (terminal: run marked terminated).
fn zero_exactly_at_t_end_is_reported(method: Method) {
    for g in [Guard::observer("end"), Guard::terminal("end")] {
        let kind = g.kind;
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
            .with_guards(vec![g.affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
        let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts()), format!("{kind:?} {method:?}"));
        let ev = evs(&sol.events);
        println!("{kind:?} {method:?}: {ev:?} terminated {:?}", sol.terminated);
        assert_eq!(ev.len(), 1, "{kind:?} {method:?}: zero at t_end: {ev:?}");
        assert!(ulps(ev[0].0, 1.0) <= 4, "{kind:?} {method:?}: at {}", ev[0].0);
    }
}

/// Starting exactly on a switching surface whose two side fields both point
/// to `+`: x' = 1 + 0.5 sgn(x), x(0) = 0 ⇒ rates 0.5 (−) and 1.5 (+): the
/// motion leaves into `+` at once: x(t) = 1.5 t exactly, x(1) = 1.5.
/// (Starting with `−` and staying there would give 0.5.)
fn start_on_surface_both_fields_pointing_plus(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    println!("{method:?}: {:?} x(1) = {}", evs(&sol.events), x[0]);
    assert!((x[0] - 1.5).abs() < 1e-12, "{method:?}: x(1) = {} vs 1.5", x[0]);
}

/// Starting exactly on an attracting surface: x' = −sgn(x), x(0) = 0 ⇒
/// Filippov sliding from t0: x ≡ 0 (λ = 0), one SlideBegin at t0.
fn start_on_attracting_surface_slides(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = -m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x(1) = {}", x[0]);
    assert!(x[0].abs() < 1e-14, "{method:?}: x(1) = {}", x[0]);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert_eq!(ev[0], (0.0, 0, EventKind::SlideBegin), "{method:?}");
}

/// Non-affine guard depending on t only, exactly zero at t0: x' = sgn(h),
/// h = sin(t). The guard's rate at t0 is cos 0 = 1 in both modes: it leaves
/// into `+`. Crossings at π, 2π, 3π on [0, 10]; x(10) = π − π + π − (10 − 3π)
/// = 4π − 10. Times to ~1e-12, x(10) to 1e-10.
fn nonaffine_time_guard_zero_at_t0(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("sin")], |_, t, _, _| t.sin());
    let sol = ok!(solve(&model, method, (0.0, 10.0), v1(0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev: Vec<_> = evs(&sol.events).into_iter().filter(|e| e.0 > 0.0).collect();
    println!("{method:?}: {:?} x(10) = {}", evs(&sol.events), x[0]);
    assert_eq!(ev.len(), 3, "{method:?}: {ev:?}");
    for (k, e) in ev.iter().enumerate() {
        assert!((e.0 - (k + 1) as f64 * PI).abs() < 1e-11, "{method:?}: {e:?}");
    }
    assert!((x[0] - (4.0 * PI - 10.0)).abs() < 1e-10, "{method:?}: x(10) = {} vs {}", x[0], 4.0 * PI - 10.0);
}

// ─────────────────────────── close zeros / ties ───────────────────────────

/// x' = 2 + 0.5 sgn(x − 1) + 0.25 sgn(x − (1 + ulp)), x(0) = 0: rates 1.25
/// until x = 1 (t = 0.8), 2.25 for one ulp, then 2.75. Two crossings of two
/// distinct guards (same instant to rounding), not chattering;
/// x(2) = 1 + 2.75·1.2 = 4.3 (the 1-ulp leg is invisible): to 1e-12.
fn two_switching_guards_one_ulp_apart(method: Method) {
    let b = next_up(1.0);
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 2.0 + 0.5 * m.sgn_at(0) + 0.25 * m.sgn_at(1)).with_guards(
        vec![Guard::switching("a").affine(vec![(0, 1.0)]), Guard::switching("b").affine(vec![(0, 1.0)])],
        move |i, _, x, _| if i == 0 { x[0] - 1.0 } else { x[0] - b },
    );
    let sol = ok!(solve(&model, method, (0.0, 2.0), v1(0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x(2) = {}", x[0]);
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    let mut g: Vec<usize> = ev.iter().map(|e| e.1).collect();
    g.sort();
    assert_eq!(g, vec![0, 1], "{method:?}");
    for e in &ev {
        assert_eq!(e.2, EventKind::Cross, "{method:?}");
        assert!((e.0 - 0.8).abs() < 1e-14, "{method:?}: {e:?}");
    }
    assert!((x[0] - 4.3).abs() < 1e-12, "{method:?}: x(2) = {} vs 4.3", x[0]);
}

/// Two observer guards `x − 1` and `x − (1+ulp)` on x' = 1: both logged,
/// each within 4 ulp of 1.
fn two_observers_one_ulp_apart(method: Method) {
    let b = next_up(1.0);
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0).with_guards(
        vec![Guard::observer("a").affine(vec![(0, 1.0)]), Guard::observer("b").affine(vec![(0, 1.0)])],
        move |i, _, x, _| if i == 0 { x[0] - 1.0 } else { x[0] - b },
    );
    let sol = ok!(solve(&model, method, (0.0, 3.0), v1(0.0), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?}");
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    for e in &ev {
        assert!(ulps(e.0, 1.0) <= 5, "{method:?}: {e:?}");
    }
}

// ─────────────────────────── scales ───────────────────────────

/// Affine observer `c·x − c/2` for c = 1e-300 and 1e300 on x' = 1: the
/// zero is at t = 0.5 whatever c (guard scale must not matter), never an
/// InvalidGuard for a correct declaration.
fn affine_guard_extreme_coefficients(method: Method) {
    for c in [1e-300, 1e300, 1e-150, 1e150] {
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
            .with_guards(vec![Guard::observer("c").affine(vec![(0, c)])], move |_, _, x, _| c * x[0] - c * 0.5);
        let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts()), format!("c = {c:e} {method:?}"));
        let ev = evs(&sol.events);
        println!("c = {c:e} {method:?}: {ev:?}");
        assert_eq!(ev.len(), 1, "c = {c:e} {method:?}: {ev:?}");
        assert!((ev[0].0 - 0.5).abs() < 1e-14, "c = {c:e} {method:?}: {ev:?}");
    }
}

/// Switching surface with c = 1e300: x' = 1 − 2·[+ side], h = 1e300·(x − 0.5):
/// from x = 0, x reaches 0.5 at 0.5, then rates +1 (−) and −1 (+): slides.
/// x(1) = 0.5 to 1e-12, one SlideBegin at 0.5.
fn affine_switching_guard_huge_coefficient_slides(method: Method) {
    for c in [1e300, 1e-300] {
        let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = -m.sgn_at(0))
            .with_guards(vec![Guard::switching("c").affine(vec![(0, c)])], move |_, _, x, _| c * x[0] - c * 0.5);
        let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts()), format!("c = {c:e} {method:?}"));
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("c = {c:e} {method:?}: {ev:?} x(1) = {}", x[0]);
        assert_eq!(ev.len(), 1, "c = {c:e} {method:?}: {ev:?}");
        assert_eq!(ev[0].2, EventKind::SlideBegin, "c = {c:e} {method:?}");
        assert!((ev[0].0 - 0.5).abs() < 1e-12, "c = {c:e} {method:?}: {ev:?}");
        assert!((x[0] - 0.5).abs() < 1e-12, "c = {c:e} {method:?}: x(1) = {}", x[0]);
    }
}

/// State of magnitude 1e8 with a crossing of size 1e-3: x' = 1e-3, x(0) =
/// 1e8, observer `x − (1e8 + 1e-3)`: zero at t = 1 (the field is constant:
/// the dense output is exact to rounding, ulp(1e8) = 1.5e-8 ⇒ time to
/// 2·1.5e-8/1e-3 = 3e-5).
fn large_state_small_crossing(method: Method) {
    let target = 1e8 + 1e-3;
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1e-3)
        .with_guards(vec![Guard::observer("x").affine(vec![(0, 1.0)])], move |_, _, x, _| x[0] - target);
    let sol = ok!(solve(&model, method, (0.0, 2.0), v1(1e8), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?}");
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert!((ev[0].0 - 1.0).abs() < 3e-5, "{method:?}: {ev:?}");
}

/// A constant derivative of 1e308: x' = 1e308, x(0) = 0 on [0, 1]: x(1) =
/// 1e308 (finite). The starting-step heuristic must not overflow: no error,
/// x(1) to rtol.
///
/// Known limitation (docs/guarantees.md): DOP853's and Ros4's stage
/// combinations overflow near f64::MAX (coefficients above 1 times 1e308);
/// they must then fail with a typed error at t0, not panic or loop.
fn huge_derivative_starting_step(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1e308);
    if method != Method::Dopri5 {
        let r = solve(&model, method, (0.0, 1.0), v1(0.0), &opts());
        if let Err(SolveError::Run(inc)) = r {
            assert!(
                matches!(inc.error, RunError::NonFiniteDerivative { t, .. } if t == 0.0),
                "{method:?}: {}",
                inc.error
            );
            return;
        }
    }
    let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts()), method);
    let (t, x) = sol.last().unwrap();
    println!("{method:?}: steps {} x({t}) = {}", sol.stats.steps, x[0]);
    assert_eq!(t, 1.0);
    assert!((x[0] / 1e308 - 1.0).abs() < 1e-9, "{method:?}: x(1) = {}", x[0]);
}

/// Span of two ulp at t = 1e9 with an observer `t − (1e9 + ulp)`: exactly
/// zero at a representable time inside: reported at that time.
fn two_ulp_span_with_event(method: Method) {
    let t0 = 1e9;
    let tm = next_up(t0);
    let te = next_up(tm);
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::observer("t")], move |_, t, _, _| t - tm);
    let sol = ok!(solve(&model, method, (t0, te), v1(0.0), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} t = {:?}", sol.t);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert_eq!(ev[0].0, tm, "{method:?}");
    assert!(sol.t.windows(2).all(|w| w[1] > w[0]), "{method:?}: zero-length steps {:?}", sol.t);
}

// ─────────────────────────── time shifts ───────────────────────────

/// x' = sgn(sin(t − t0 − 0.5)) on [t0, t0 + 10] for t0 = 0 and 1e9: zeros at
/// t0 + 0.5 + kπ (k = 0..2 ⇒ 4 zeros: 0.5, 3.64, 6.78, 9.92), x(end) =
/// −0.5 + π − π + π − (10 − 0.5 − 3π) = 4π − 10. At 1e9, ulp = 1.2e-7: times
/// to 1e-6, x to 1e-5. The guard's rate is its own t-derivative: it must not
/// be lost to `t + δ == t`.
fn time_guard_crossings_at_1e9(method: Method) {
    for t0 in [0.0, 1e9] {
        let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
            .with_guards(vec![Guard::switching("s")], move |_, t, _, _| (t - t0 - 0.5).sin());
        let sol = ok!(solve(&model, method, (t0, t0 + 10.0), v1(0.0), &opts()), format!("t0 = {t0} {method:?}"));
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("t0 = {t0} {method:?}: {} events x = {}", ev.len(), x[0]);
        assert_eq!(ev.len(), 4, "t0 = {t0} {method:?}: {ev:?}");
        for (k, e) in ev.iter().enumerate() {
            assert_eq!(e.2, EventKind::Cross, "t0 = {t0} {method:?}: {e:?}");
            assert!((e.0 - t0 - 0.5 - k as f64 * PI).abs() < 1e-6, "t0 = {t0} {method:?}: {e:?}");
        }
        assert!((x[0] - (4.0 * PI - 10.0)).abs() < 1e-5, "t0 = {t0} {method:?}: x = {}", x[0]);
    }
}

/// Fast legitimate switching, shifted in time: x' = sgn(cos(500 (t − t0)))
/// on [t0, t0 + 1]: zeros τ_k = (k + ½)π/500, k = 0..158 (159 crossings,
/// 6.3e-3 apart) whatever t0. At t0 = 0 they are fine; at t0 = 1e9 the
/// chattering window 1e-9·|t| = 1 s holds 159 of them: the same physics
/// must not become `Chattering` by a shift of the time origin.
/// x(end) = τ_0 + (158 alternating half periods: 0) − (1 − τ_158)
/// = π/1000 − (1 − 158.5π/500) = −9.73e-4 (checked against a midpoint sum);
/// to 1e-4 at 1e9 (159 · 2 · 4 ulp(1e9) = 1.5e-4 worst case… use 2e-4).
fn fast_switching_shifted_to_1e9_is_not_chattering(method: Method) {
    let exact = PI / 1000.0 - (1.0 - 158.5 * PI / 500.0);
    for t0 in [0.0, 1e9] {
        let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
            .with_guards(vec![Guard::switching("c")], move |_, t, _, _| (500.0 * (t - t0)).cos());
        let sol = ok!(solve(&model, method, (t0, t0 + 1.0), v1(0.0), &opts()), format!("t0 = {t0} {method:?}"));
        let (_, x) = sol.last().unwrap();
        let n = sol.events.len();
        println!("t0 = {t0} {method:?}: {n} events x = {} vs {exact}", x[0]);
        assert_eq!(n, 159, "t0 = {t0} {method:?}");
        assert!((x[0] - exact).abs() < 2e-4, "t0 = {t0} {method:?}: x = {}", x[0]);
    }
}

/// The same guard exactly zero at t0 = 1e9 (sin instead of cos): x' =
/// sgn(sin(500 (t − t0))) with chatter_span(0) (so the chattering rule is
/// out of the way): 159 crossings kπ/500, k = 1..159. (Without the zero at
/// t0, cf. the cos case, DOP853 runs; with it, see the report.)
fn fast_switching_zero_at_t0_1e9(method: Method) {
    let t0 = 1e9;
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("s")], move |_, t, _, _| (500.0 * (t - t0)).sin());
    let sol = ok!(solve(&model, method, (t0, t0 + 1.0), v1(0.0), &opts().chatter_span(0.0)), method);
    let n = sol.events.iter().filter(|e| e.t > t0).count();
    println!("{method:?}: {n} events");
    assert_eq!(n, 159, "{method:?}");
}

// ─────────────────────────── grazing ───────────────────────────

/// x' = v, v' = −1.5 − 0.5 sgn(x) (−1 on `−`, −2 on `+`), x(0) = −0.5 + ε,
/// v(0) = 1: x = ε − (t−1)²/2 on `−`.
/// - ε = 0: exact tangency at t = 1 (graze). The state error e of the
///   method (rtol 1e-10 on |x| ≤ 0.5: e ≲ 1e-10) may turn it into an
///   excursion of height e, which costs s = √(2e) in x(2) (see below):
///   x(2) = −0.5, v(2) = −1 to √(2e) + e ≈ 1.5e-5; never a slide, never a loop.
/// - ε > 0 (s = √(2ε)): a real excursion: cross at 1 − s (v = s), on `+`
///   x = sτ − τ² returns at τ = s, i.e. at t = 1 exactly, with v = −s; then
///   x(2) = −s − 0.5, v(2) = −1 − s. Must be found for the affine and the
///   non-affine declaration (the guard's 4th derivative along the flow is
///   0: no aliasing; the zeros are far above 2^-30 of any step on [0, 2]).
///   ε = 1e-8 (s = 1.4e-4) for every method: times and x(2) to
///   e/s ≈ 1e-10/1.4e-4 ⇒ 1e-6. ε = 1e-12 (s = 1.4e-6) for DP5 and DOP853
///   only, which are exact on this quadratic motion (e = rounding, 1e-16:
///   1e-9).
fn graze_and_near_graze(method: Method) {
    let mut cases = vec![(0.0, 1.5e-5), (1e-8, 1e-6)];
    if method != Method::Ros4 {
        cases.push((1e-12, 1e-9));
    }
    for affine in [true, false] {
        for &(eps, tol) in &cases {
            let g = Guard::switching("x");
            let g = if affine { g.affine(vec![(0, 1.0)]) } else { g };
            let model = Closure::<2>::new(|_t, x, m, dx| {
                dx[0] = x[1];
                dx[1] = -1.5 - 0.5 * m.sgn_at(0);
            })
            .with_guards(vec![g], |_, _, x, _| x[0]);
            let x0 = -0.5 + eps;
            let what = format!("affine {affine} eps {eps:e} {method:?}");
            let start = Instant::now();
            let sol = ok!(solve(&model, method, (0.0, 2.0), v2(x0, 1.0), &opts()), what);
            assert!(start.elapsed() < Duration::from_secs(10), "{what}: slow");
            let (_, x) = sol.last().unwrap();
            let ev = evs(&sol.events);
            println!("{what}: {ev:?} x(2) = {:?}", x.as_slice());
            let s = (2.0 * (x0 + 0.5)).sqrt();
            if eps == 0.0 {
                assert!(ev.iter().all(|e| e.2 != EventKind::SlideBegin), "{what}: {ev:?}");
                assert!((x[0] + 0.5).abs() < tol && (x[1] + 1.0).abs() < tol, "{what}: {:?}", x.as_slice());
            } else {
                let cross: Vec<_> = ev.iter().filter(|e| e.2 == EventKind::Cross).collect();
                assert_eq!(cross.len(), 2, "{what}: {ev:?}");
                assert!((cross[0].0 - (1.0 - s)).abs() < tol, "{what}: {ev:?} vs {}", 1.0 - s);
                assert!((cross[1].0 - 1.0).abs() < tol, "{what}: {ev:?}");
                assert!((x[0] + 0.5 + s).abs() < tol, "{what}: x(2) = {} vs {}", x[0], -0.5 - s);
                assert!((x[1] + 1.0 + s).abs() < tol, "{what}: v(2) = {} vs {}", x[1], -1.0 - s);
            }
        }
    }
}

// ─────────────────────────── directions, ties of kinds ───────────────────────────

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
            let sol = ok!(solve(&model, method, (0.0, 10.0), v2(1.0, 0.0), &opts().max_step(ms)), what);
            let (t, x) = sol.last().unwrap();
            println!("{what}: {:?} terminated {:?} end {t}", evs(&sol.events), sol.terminated);
            let term = sol.terminated.expect("terminated");
            assert!((term.0 - 5.0 * PI / 3.0).abs() < 1e-8, "{what}: stopped at {} vs {}", term.0, 5.0 * PI / 3.0);
            assert!((t - 5.0 * PI / 3.0).abs() < 1e-8, "{what}: end {t}");
            assert!((x[0] - 0.5).abs() < 1e-8 && (x[1] - 0.75f64.sqrt()).abs() < 1e-8, "{what}: {:?}", x.as_slice());
        }
    }
}

/// Observer and switching guard with the same zero: x' = 1 + 0.5 sgn(x − 1),
/// x(0) = 0: x = 0.5 t to t = 2, then 1.5: x(4) = 4. The observer (guard 1,
/// also `x − 1`) is logged at 2 and the trajectory is bitwise that of the run
/// without it.
fn observer_and_switching_at_the_same_instant(method: Method) {
    let rhs =
        |_t: f64, _x: &SVector<f64, 1>, m: &filippov::Mode, dx: &mut SVector<f64, 1>| dx[0] = 1.0 + 0.5 * m.sgn_at(0);
    let base =
        Closure::<1>::new(rhs).with_guards(vec![Guard::switching("s").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
    let with = Closure::<1>::new(rhs).with_guards(
        vec![Guard::switching("s").affine(vec![(0, 1.0)]), Guard::observer("o").affine(vec![(0, 1.0)])],
        |_, _, x, _| x[0] - 1.0,
    );
    let a = ok!(solve(&base, method, (0.0, 4.0), v1(0.0), &opts()), method);
    let b = ok!(solve(&with, method, (0.0, 4.0), v1(0.0), &opts()), method);
    let eb = evs(&b.events);
    println!("{method:?}: {eb:?} x(4) = {} / {}", a.last().unwrap().1[0], b.last().unwrap().1[0]);
    assert_eq!(eb.len(), 2, "{method:?}: {eb:?}");
    assert!(
        eb.iter().any(|e| e.1 == 1 && e.2 == EventKind::Observer && (e.0 - 2.0).abs() < 1e-14),
        "{method:?}: {eb:?}"
    );
    assert!(eb.iter().any(|e| e.1 == 0 && e.2 == EventKind::Cross && (e.0 - 2.0).abs() < 1e-14), "{method:?}: {eb:?}");
    assert!((b.last().unwrap().1[0] - 4.0).abs() < 1e-12, "{method:?}");
    assert_eq!(a.last().unwrap().1[0].to_bits(), b.last().unwrap().1[0].to_bits(), "{method:?}: observer changed x(4)");
    assert_eq!(a.t, b.t, "{method:?}: observer changed the steps");
}

/// Terminal at the same instant as a switching crossing: same model,
/// terminal guard `x − 1`: stop at t = 2 with x = 1.
fn terminal_at_the_same_instant_as_a_crossing(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0)).with_guards(
        vec![Guard::switching("s").affine(vec![(0, 1.0)]), Guard::terminal("stop").affine(vec![(0, 1.0)])],
        |_, _, x, _| x[0] - 1.0,
    );
    let sol = ok!(solve(&model, method, (0.0, 4.0), v1(0.0), &opts()), method);
    let (t, x) = sol.last().unwrap();
    println!("{method:?}: {:?} terminated {:?} end ({t}, {})", evs(&sol.events), sol.terminated, x[0]);
    let term = sol.terminated.expect("terminated");
    assert_eq!(term.1.index(), 1, "{method:?}");
    assert!((term.0 - 2.0).abs() < 1e-14 && (t - 2.0).abs() < 1e-14, "{method:?}: {term:?} {t}");
    assert!((x[0] - 1.0).abs() < 1e-14, "{method:?}: x = {}", x[0]);
}

// ─────────────────────────── guard_resolution ───────────────────────────

/// Smooth model x' = 0 (steps as long as the span); observer guard with a
/// narrow excursion: h = exp(−((t − 0.5)/1e-3)²) − 0.5 > 0 on
/// |t − 0.5| < 1e-3·√ln 2 = 8.326e-4 (length 1.67e-3). With
/// guard_resolution(1e-3) this excursion (longer than 1e-3) must be found:
/// two observer events at 0.5 ∓ 8.326e-4 (to 1e-12).
fn guard_resolution_finds_a_narrow_smooth_excursion(method: Method) {
    let half = 1e-3 * 2f64.ln().sqrt();
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0)
        .with_guards(vec![Guard::observer("bump")], |_, t, _, _| (-((t - 0.5) / 1e-3).powi(2)).exp() - 0.5);
    let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts().guard_resolution(1e-3)), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?}");
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    assert!((ev[0].0 - (0.5 - half)).abs() < 1e-12 && (ev[1].0 - (0.5 + half)).abs() < 1e-12, "{method:?}: {ev:?}");
}

/// Guard discontinuous in t (a pulse): h = +1 on |t − 0.5| < 5e-4, −1
/// elsewhere; x' = sgn(h), x(0) = 0. With guard_resolution(1e-4) the
/// excursion (1e-3 long) must be found: crossings at 0.4995 and 0.5005
/// (the bracket closes on the jump: 1e-12), x(1) = −(1 − 1e-3) + 1e-3 = −0.998.
fn guard_resolution_finds_a_pulse_discontinuous_in_t(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("pulse")], |_, t, _, _| if (t - 0.5).abs() < 5e-4 { 1.0 } else { -1.0 });
    let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts().guard_resolution(1e-4)), method);
    let (_, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x(1) = {}", x[0]);
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    assert!((ev[0].0 - 0.4995).abs() < 1e-12 && (ev[1].0 - 0.5005).abs() < 1e-12, "{method:?}: {ev:?}");
    assert!((x[0] + 0.998).abs() < 1e-11, "{method:?}: x(1) = {}", x[0]);
}

/// A guard that is NaN only on t ∈ (0.3, 0.3001) and 1 elsewhere, on a
/// smooth model with one long step. With guard_resolution(1e-5) the engine
/// samples the guard at least every 1e-5, so it must evaluate it inside the
/// NaN window: NonFiniteGuard (not Ok, not a graze).
fn nan_guard_inside_a_step_with_resolution(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0)
        .with_guards(vec![Guard::observer("nan")], |_, t, _, _| if t > 0.3 && t < 0.3001 { f64::NAN } else { 1.0 });
    let r = solve(&model, method, (0.0, 1.0), v1(0.0), &opts().guard_resolution(1e-5));
    match r {
        Ok(sol) => panic!("{method:?}: Ok, events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(
                matches!(inc.error, RunError::NonFiniteGuard { guard: 0, t, .. } if t > 0.3 - 1e-5 && t < 0.3001 + 1e-5),
                "{method:?}: {:?}",
                inc.error
            );
        }
    }
}

/// An infinite (not NaN) guard value: h = +∞ for t > 0.5 (observer):
/// NonFiniteGuard, not a crossing and not Ok.
fn infinite_guard_is_a_typed_error(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::switching("inf")], |_, t, _, _| if t > 0.5 { f64::INFINITY } else { -1.0 });
    let r = solve(&model, method, (0.0, 1.0), v1(0.0), &opts());
    match r {
        Ok(sol) => panic!("{method:?}: Ok, events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(matches!(inc.error, RunError::NonFiniteGuard { guard: 0, .. }), "{method:?}: {:?}", inc.error);
        }
    }
}

// ─────────────────────────── misdeclarations ───────────────────────────

/// Declared gradient (x0 + x1), true guard 2.30901699…·x0 − 1: the t0 check
/// moves along dir = (1, 1 + 0.5·frac(φ)) = (1, 1.309…), along which both
/// change by the same amount. Field x0' = 1, x1' = −1: the declared guard
/// is constant (−1, never zero), the true one is zero at t = 1/2.309 = 0.433.
/// Misdeclared affine gradient ⇒ InvalidGuard (or, at least, the event at
/// the true zero): Ok with no event is a silently wrong answer.
fn misdeclared_gradient_aligned_with_the_check_direction(method: Method) {
    let d1 = 1.0 + 0.5 * (1.618_033_988_749_895f64).fract();
    let a = 1.0 + d1;
    let model = Closure::<2>::new(|_t, _x, _m, dx| {
        dx[0] = 1.0;
        dx[1] = -1.0;
    })
    .with_guards(vec![Guard::observer("mis").affine(vec![(0, 1.0), (1, 1.0)])], move |_, _, x, _| a * x[0] - 1.0);
    let r = solve(&model, method, (0.0, 1.0), v2(0.0, 0.0), &opts());
    match r {
        Ok(sol) => {
            let ev = evs(&sol.events);
            println!("{method:?}: Ok {ev:?}");
            assert!(
                ev.len() == 1 && (ev[0].0 - 1.0 / a).abs() < 1e-9,
                "{method:?}: misdeclared gradient accepted, events {ev:?} (true zero at {})",
                1.0 / a
            );
        }
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(matches!(inc.error, RunError::InvalidGuard { guard: 0, .. }), "{method:?}: {:?}", inc.error);
        }
    }
}

/// Affine-declared observer whose offset depends on time periodically with
/// the period of the t0 check (t1 = t0 + 0.37·span = 3.7 on [0, 10]):
/// h = x − 2 + 0.5 sin(2πt/3.7), x' = 1. At t0 and t1 the time term is 0:
/// the check passes. True zeros: t − 2 + 0.5 sin(2πt/3.7) = 0 (found here by
/// bisection). Expected: InvalidGuard, or the true zero(s).
fn time_dependent_affine_guard_invisible_to_the_t0_check(method: Method) {
    let p = 3.7;
    let f = move |t: f64| t - 2.0 + 0.5 * (2.0 * PI * t / p).sin();
    // f is increasing (1 − 0.5·2π/3.7·|cos| ≥ 1 − 0.85 > 0): one zero in [0, 10]
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if f(m) < 0.0 { lo = m } else { hi = m }
    }
    let root = lo;
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::observer("td").affine(vec![(0, 1.0)])], move |_, t, x, _| {
            x[0] - 2.0 + 0.5 * (2.0 * PI * t / p).sin()
        });
    let r = solve(&model, method, (0.0, 10.0), v1(0.0), &opts());
    match r {
        Ok(sol) => {
            let ev = evs(&sol.events);
            println!("{method:?}: Ok {ev:?}, true zero {root}");
            assert!(ev.len() == 1 && (ev[0].0 - root).abs() < 1e-9, "{method:?}: events {ev:?} vs true zero {root}");
        }
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(matches!(inc.error, RunError::InvalidGuard { guard: 0, .. }), "{method:?}: {:?}", inc.error);
        }
    }
}

/// Same trick for a switching surface: h = x − 2 + 0.5 sin(2πt/3.7) with
/// x' = 1 + 0.5 sgn(h). The located-zero check must catch it (InvalidGuard)
/// or the crossing must be at the true zero of t − 2 + … with rate 0.5 before.
fn time_dependent_affine_switching_guard(method: Method) {
    let p = 3.7;
    let f = move |t: f64| 0.5 * t - 2.0 + 0.5 * (2.0 * PI * t / p).sin();
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if f(m) < 0.0 { lo = m } else { hi = m }
    }
    let root = lo;
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("td").affine(vec![(0, 1.0)])], move |_, t, x, _| {
            x[0] - 2.0 + 0.5 * (2.0 * PI * t / p).sin()
        });
    let r = solve(&model, method, (0.0, 10.0), v1(0.0), &opts());
    match r {
        Ok(sol) => {
            let ev = evs(&sol.events);
            println!("{method:?}: Ok {ev:?}, true first zero {root}");
            assert!(!ev.is_empty() && (ev[0].0 - root).abs() < 1e-9, "{method:?}: events {ev:?} vs true zero {root}");
        }
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(matches!(inc.error, RunError::InvalidGuard { guard: 0, .. }), "{method:?}: {:?}", inc.error);
        }
    }
}

/// False `independent()` invisible at t0: x0' = −sgn0 + 0.5, x1' = x2·sgn0,
/// x2' = 1, x(0) = (1, 0, 0). At t0 x2 = 0, so flipping sgn0 changes only
/// dx0: the t0 check passes, though sgn0 enters x1'. True Filippov solution:
/// x0 = 1 − 0.5t reaches 0 at t = 2 and slides with λ = 0.5 (−λ + 0.5 = 0);
/// x1 = t²/2 until 2, then x1' = 0.5·t: x1(4) = 2 + 0.25 (16 − 4) = 5.
/// Expected: InvalidGuard, or x1(4) = 5 to 1e-8.
fn false_independent_invisible_at_t0(method: Method) {
    let model = Closure::<3>::new(|_t, x, m, dx| {
        dx[0] = -m.sgn_at(0) + 0.5;
        dx[1] = x[2] * m.sgn_at(0);
        dx[2] = 1.0;
    })
    .with_guards(vec![Guard::switching("x0").affine(vec![(0, 1.0)]).independent()], |_, _, x, _| x[0]);
    let r = solve(&model, method, (0.0, 4.0), SVector::from([1.0, 0.0, 0.0]), &opts());
    match r {
        Ok(sol) => {
            let (_, x) = sol.last().unwrap();
            println!("{method:?}: Ok {:?} x(4) = {:?}", evs(&sol.events), x.as_slice());
            assert!((x[1] - 5.0).abs() < 1e-8, "{method:?}: x1(4) = {} vs 5 (false independence accepted)", x[1]);
        }
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(matches!(inc.error, RunError::InvalidGuard { guard: 0, .. }), "{method:?}: {:?}", inc.error);
        }
    }
}

// ─────────────────────────── progress ───────────────────────────

/// A mode-dependent guard that flips back at the same instant forever:
/// on `−` h = x − 1, on `+` h = 1 − x; x' = 1. At x = 1 the guard crosses to
/// `+`, where h = 1 − x is zero and decreasing: it crosses back, and so on.
/// Must end promptly with a typed error at t = 1: Chattering (third event
/// of the guard at one instant) or, if the engine reads the two opposite
/// rates as an attracting surface on which the field (independent of λ)
/// has no multiplier, SingularSliding. Never hang, never panic.
fn mode_dependent_guard_zeno_at_one_instant_is_chattering(method: Method) {
    let model =
        Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0).with_guards(vec![Guard::switching("flip")], |_, _, x, m| {
            if m.sgn_at(0) > 0.0 { 1.0 - x[0] } else { x[0] - 1.0 }
        });
    let start = Instant::now();
    let r = solve(&model, method, (0.0, 2.0), v1(0.0), &opts());
    let dt = start.elapsed();
    assert!(dt < Duration::from_secs(10), "{method:?}: {dt:?}");
    match r {
        Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?} events {:?}", inc.error, evs(&inc.solution.events));
            assert!(
                matches!(inc.error, RunError::Chattering { t, .. } | RunError::SingularSliding { t, .. } if (t - 1.0).abs() < 1e-9),
                "{method:?}: {:?}",
                inc.error
            );
        }
    }
}

/// max_events: x' = sgn(sin 50t) has 159 crossings on [0, 10]; with
/// max_events(10) the run stops with TooManyEvents after at most 10 events,
/// near the 10th/11th crossing (10π/50 = 0.628, 11π/50 = 0.691).
fn max_events_is_enforced(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("s")], |_, t, _, _| (50.0 * t).sin());
    let r = solve(&model, method, (0.0, 10.0), v1(0.0), &opts().max_events(10));
    match r {
        Ok(sol) => panic!("{method:?}: Ok with {} events", sol.events.len()),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            let n = inc.solution.events.len();
            println!("{method:?}: {:?}, {n} events", inc.error);
            assert!(
                matches!(inc.error, RunError::TooManyEvents { max_events: 10, t } if t > 0.6 && t < 0.7),
                "{method:?}: {:?}",
                inc.error
            );
            assert!(n <= 10, "{method:?}: {n} events recorded");
        }
    }
}

// ─────────────────────────── sliding ───────────────────────────

/// Codimension 2, entering and leaving: x0' = −sgn0 + (t − 2)/2, x0(0) = 0.5;
/// x1' = −sgn1 + 0.5, x1(0) = 1.
/// - x0 = 0.5 − 2t + t²/4 reaches 0 at t_a = 4 − √14 = 0.2583; slides with
///   λ0 = (t − 2)/2 ∈ [−1, 1] until t = 4, then leaves to `+`:
///   x0 = (t − 4)²/4, x0(5) = 0.25 (a late exit by δ costs δ²/4).
/// - x1 = 1 − 0.5 t reaches 0 at t = 2 and slides (λ1 = 0.5) to the end.
///
/// Codim-2 sliding on [2, 4]. Checked with and without independent().
fn codim2_enter_and_leave(method: Method) {
    for indep in [false, true] {
        let g = |n: &str, j| {
            let g = Guard::switching(n).affine(vec![(j, 1.0)]);
            if indep { g.independent() } else { g }
        };
        let model = Closure::<2>::new(|t, _x, m, dx| {
            dx[0] = -m.sgn_at(0) + (t - 2.0) / 2.0;
            dx[1] = -m.sgn_at(1) + 0.5;
        })
        .with_guards(vec![g("a", 0), g("b", 1)], |i, _, x, _| x[i]);
        let what = format!("independent {indep} {method:?}");
        let sol = ok!(solve(&model, method, (0.0, 5.0), v2(0.5, 1.0), &opts()), what);
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("{what}: {ev:?} x(5) = {:?}", x.as_slice());
        let ta = 4.0 - 14f64.sqrt();
        let find = |g, k| ev.iter().find(|e| e.1 == g && e.2 == k).map(|e| e.0);
        assert!(find(0, EventKind::SlideBegin).is_some_and(|t| (t - ta).abs() < 1e-9), "{what}: {ev:?} vs {ta}");
        assert!(find(1, EventKind::SlideBegin).is_some_and(|t| (t - 2.0).abs() < 1e-9), "{what}: {ev:?}");
        assert!(find(0, EventKind::SlideEnd).is_some_and(|t| (t - 4.0).abs() < 1e-4), "{what}: {ev:?}");
        assert_eq!(ev.len(), 3, "{what}: {ev:?}");
        assert!((x[0] - 0.25).abs() < 1e-8, "{what}: x0(5) = {} vs 0.25", x[0]);
        assert!(x[1].abs() < 1e-12, "{what}: x1(5) = {}", x[1]);
    }
}

/// Free Coulomb oscillator with static friction: m = k = 1, Fc = 0.1,
/// Fs = 0.15, x(0) = 1, v(0) = 0 (starts on the slip surface, |kx| > Fs: slips).
/// Each half period π the amplitude drops by 2Fc/k: turning points
/// −0.8 (π), 0.6 (2π), −0.4 (3π), 0.2 (4π, |kx| = 0.2 > Fs: reverses), 0 (5π,
/// |kx| = 0 ≤ Fs: sticks for ever). Events after t0: Cross at π, 2π, 3π, 4π,
/// SlideBegin at 5π; x(20) = 0, v(20) = 0. Times 1e-7, states 1e-8.
fn coulomb_oscillator_stops_at_5pi(method: Method) {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.15, 0.0);
    let sol = ok!(solve(model, method, (0.0, 20.0), v2(1.0, 0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev: Vec<_> = evs(&sol.events).into_iter().filter(|e| e.0 > 1e-9).collect();
    println!("{method:?}: {:?} x(20) = {:?}", evs(&sol.events), x.as_slice());
    assert_eq!(ev.len(), 5, "{method:?}: {ev:?}");
    for k in 0..4 {
        assert_eq!(ev[k].2, EventKind::Cross, "{method:?}: {ev:?}");
        assert!((ev[k].0 - (k + 1) as f64 * PI).abs() < 1e-7, "{method:?}: {:?}", ev[k]);
    }
    assert_eq!(ev[4].2, EventKind::SlideBegin, "{method:?}: {ev:?}");
    assert!((ev[4].0 - 5.0 * PI).abs() < 1e-6, "{method:?}: {:?}", ev[4]);
    assert!(x[0].abs() < 1e-7 && x[1].abs() < 1e-12, "{method:?}: {:?}", x.as_slice());
}

/// StayOnSide must not alter a plain crossing: x' = 0.5 + sgn(x)·(t − 1),
/// x(0) = −1. On `−`: x' = 1.5 − t, x = −1 + 1.5t − t²/2, zero at t = 1 where
/// both side rates are 0.5 > 0: a crossing into `+`, where x' = t − 0.5:
/// x(3) = ∫₁³ (t − 0.5) dt = 4 − 1 = 3 (polynomial: 1e-9).
fn stay_on_side_does_not_alter_a_crossing(method: Method) {
    let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = 0.5 + m.sgn_at(0) * (t - 1.0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let sol = ok!(solve(&model, method, (0.0, 3.0), v1(-1.0), &opts().repelling(Repelling::StayOnSide)), method);
    let (_, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x(3) = {}", x[0]);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert_eq!(ev[0].2, EventKind::Cross);
    assert!((ev[0].0 - 1.0).abs() < 1e-9, "{method:?}: {ev:?}");
    assert!((x[0] - 3.0).abs() < 1e-9, "{method:?}: x(3) = {}", x[0]);
}

/// Repelling from the start: x' = sgn(x) with x(0) = 0 exactly (both side
/// fields point away). Default policy ⇒ RepellingSurface at t0 = 0;
/// StayOnSide ⇒ some side, |x(1)| = 1.
fn repelling_at_t0(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    match solve(&model, method, (0.0, 1.0), v1(0.0), &opts()) {
        Ok(sol) => panic!("{method:?}: Ok {:?} x = {}", evs(&sol.events), sol.last().unwrap().1[0]),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(
                matches!(inc.error, RunError::RepellingSurface { t, guard: 0, .. } if t == 0.0),
                "{method:?}: {:?}",
                inc.error
            );
        }
    }
    let sol = ok!(solve(&model, method, (0.0, 1.0), v1(0.0), &opts().repelling(Repelling::StayOnSide)), method);
    let (_, x) = sol.last().unwrap();
    println!("{method:?} stay: {:?} x(1) = {}", evs(&sol.events), x[0]);
    assert!((x[0].abs() - 1.0).abs() < 1e-12, "{method:?}: x(1) = {}", x[0]);
}

// ─────────────────────────── fixed steps ───────────────────────────

/// Fixed step 0.25: the zero of `x − 1` of x' = 1 + 0.5 sgn(x − 1) (x = 0.5t)
/// is at t = 2 = 8 steps exactly, i.e. exactly at a step end. One crossing,
/// at 2 (to 4 ulp), x(4) = 4 (piecewise constant field: exact for every
/// method, including RK4) to 1e-12; no repeated output times.
fn zero_exactly_at_a_fixed_step_end(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("s").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
    let sol = ok!(solve(&model, method, (0.0, 4.0), v1(0.0), &opts().fixed_step(0.25)), method);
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
    let sol = ok!(solve(&model, method, (0.0, 4.0), v1(0.0), &opts().fixed_step(0.3)), method);
    let (t, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x({t}) = {}", x[0]);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert!((ev[0].0 - 2.0).abs() < 1e-13, "{method:?}: {ev:?}");
    assert_eq!(t, 4.0);
    assert!((x[0] - 4.0).abs() < 1e-12, "{method:?}: x(4) = {}", x[0]);
}

/// RK4 (fixed step 0.01) on the Coulomb oscillator: the same events as the
/// adaptive methods; RK4 error h⁴ ≈ 1e-8 per unit time: times to 1e-5.
#[test]
fn rk4_coulomb_oscillator_stops_at_5pi() {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.15, 0.0);
    let sol = ok!(solve(model, Method::Rk4, (0.0, 20.0), v2(1.0, 0.0), &Options::default().fixed_step(0.01)), "rk4");
    let (_, x) = sol.last().unwrap();
    let ev: Vec<_> = evs(&sol.events).into_iter().filter(|e| e.0 > 1e-9).collect();
    println!("rk4: {:?} x(20) = {:?}", evs(&sol.events), x.as_slice());
    assert_eq!(ev.len(), 5, "rk4: {ev:?}");
    for k in 0..4 {
        assert_eq!(ev[k].2, EventKind::Cross, "rk4: {ev:?}");
        assert!((ev[k].0 - (k + 1) as f64 * PI).abs() < 1e-5, "rk4: {:?}", ev[k]);
    }
    assert_eq!(ev[4].2, EventKind::SlideBegin);
    assert!(x[0].abs() < 1e-5 && x[1].abs() < 1e-12, "rk4: {:?}", x.as_slice());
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

#[test]
fn rk4_graze_and_near_graze() {
    // RK4 is exact for the quadratic motion too: same closed forms
    graze_rk4();
}

fn graze_rk4() {
    for eps in [0.0, 1e-12] {
        let model = Closure::<2>::new(|_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -1.5 - 0.5 * m.sgn_at(0);
        })
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
        let x0 = -0.5 + eps;
        let sol = ok!(solve(&model, Method::Rk4, (0.0, 2.0), v2(x0, 1.0), &Options::default().fixed_step(0.1)), eps);
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("rk4 eps {eps:e}: {ev:?} x(2) = {:?}", x.as_slice());
        let s = (2.0 * (x0 + 0.5)).sqrt();
        if eps == 0.0 {
            assert!((x[0] + 0.5).abs() < 1e-9 && (x[1] + 1.0).abs() < 1e-9, "eps 0: {:?}", x.as_slice());
        } else {
            let cross: Vec<_> = ev.iter().filter(|e| e.2 == EventKind::Cross).collect();
            assert_eq!(cross.len(), 2, "eps {eps:e}: {ev:?}");
            assert!((x[0] + 0.5 + s).abs() < 1e-9, "x(2) = {} vs {}", x[0], -0.5 - s);
        }
    }
}

/// The same Zeno loop on a kink (no sliding possible): on `−` h = x − 1, on
/// `+` h = 1 − x, x' = 1. Each kink event at x = 1 flips the side and the
/// new side's guard is zero and leaving again: the third event of the guard
/// at one instant ⇒ Chattering at t = 1, promptly.
fn kink_zeno_at_one_instant_is_chattering(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::kink("flip")], |_, _, x, m| if m.sgn_at(0) > 0.0 { 1.0 - x[0] } else { x[0] - 1.0 });
    let start = Instant::now();
    let r = solve(&model, method, (0.0, 2.0), v1(0.0), &opts());
    assert!(start.elapsed() < Duration::from_secs(10), "{method:?}: {:?}", start.elapsed());
    match r {
        Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?} events {:?}", inc.error, evs(&inc.solution.events));
            assert!(
                matches!(inc.error, RunError::Chattering { t, .. } if (t - 1.0).abs() < 1e-9),
                "{method:?}: {:?}",
                inc.error
            );
        }
    }
}

/// Stick–slip on a belt: m = k = 1, c = 0, Fc = 0.5, Fs = 1, vb = 0.2,
/// x(0) = 0, v(0) = vb (stuck from t0). Stuck until kx = Fs: t1 = Fs/vb = 5.
/// Slip: with y = x − Fc/k, (y, v) turns on a circle from (d, vb), d =
/// (Fs − Fc)/k = 0.5, through angle 2π − 2θ1, θ1 = atan2(d, vb), to (−d, vb)
/// where the `+` side rate d − 2Fc = −0.5 < 0: stick again at
/// x = 2Fc − Fs = 0, for 2(Fs − Fc)/vb = 5. Slip-end times 5, 5 + T_s + 5, …
/// with T_s = 2π − 2θ1 = 3.9026; stick begins at 5 + T_s and 10 + 2T_s.
/// On [0, 20]: x(20) = 0 + vb (20 − (10 + 2 T_s)). Times to 1e-6, x to 1e-6.
fn stick_slip_on_a_belt(method: Method) {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, 0.2);
    let ts = 2.0 * PI - 2.0 * 0.5f64.atan2(0.2);
    let sol = ok!(solve(model, method, (0.0, 20.0), v2(0.0, 0.2), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev: Vec<_> = evs(&sol.events).into_iter().filter(|e| e.0 > 0.0).collect();
    println!("{method:?}: {:?} x(20) = {:?}", evs(&sol.events), x.as_slice());
    let expect = [
        (5.0, EventKind::SlideEnd),
        (5.0 + ts, EventKind::SlideBegin),
        (10.0 + ts, EventKind::SlideEnd),
        (10.0 + 2.0 * ts, EventKind::SlideBegin),
    ];
    assert_eq!(ev.len(), expect.len(), "{method:?}: {ev:?}");
    for (e, (t, k)) in ev.iter().zip(expect) {
        assert_eq!(e.2, k, "{method:?}: {ev:?}");
        assert!((e.0 - t).abs() < 1e-6, "{method:?}: {e:?} vs {t}");
    }
    let xe = 0.2 * (20.0 - (10.0 + 2.0 * ts));
    assert!((x[0] - xe).abs() < 1e-6 && (x[1] - 0.2).abs() < 1e-12, "{method:?}: {:?} vs ({xe}, 0.2)", x.as_slice());
}

/// A non-affine observer with many zeros (sin 20t, 63 on [0, 10]) under
/// guard_resolution(1e-3) on the oscillator: the trajectory (states on a
/// uniform output grid, and the number of steps) is bitwise that of the run
/// without the observer and with the same options.
fn observer_with_guard_resolution_does_not_change_the_trajectory(method: Method) {
    let rhs = |_t: f64, x: &SVector<f64, 2>, _m: &filippov::Mode, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -x[0];
    };
    let o = opts().guard_resolution(1e-3).uniform_grid(0.0, 10.0, 0.25);
    let base = Closure::<2>::new(rhs);
    let with =
        Closure::<2>::new(rhs).with_guards(vec![Guard::observer("o")], |_, t, x, _| (20.0 * t).sin() + 0.0 * x[0]);
    let a = ok!(solve(&base, method, (0.0, 10.0), v2(1.0, 0.0), &o), method);
    let b = ok!(solve(&with, method, (0.0, 10.0), v2(1.0, 0.0), &o), method);
    println!("{method:?}: {} events, steps {} / {}", b.events.len(), a.stats.steps, b.stats.steps);
    assert_eq!(b.events.len(), 63, "{method:?}");
    assert_eq!(a.t, b.t, "{method:?}: grid changed");
    let d = a.x.iter().zip(&b.x).map(|(p, q)| (p - q).amax()).fold(0.0, f64::max);
    assert_eq!(a.x, b.x, "{method:?}: states changed (max difference {d:e})");
    assert_eq!(a.stats.steps, b.stats.steps, "{method:?}: steps changed");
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
        let kind = g.kind;
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.5)
            .with_guards(vec![g.affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
        let what = format!("{kind:?} {method:?}");
        let sol = ok!(solve(&model, method, (0.0, 4.0), v1(0.0), &opts().fixed_step(0.25)), what);
        let ev = evs(&sol.events);
        println!("{what}: {ev:?} t = {:?}", &sol.t[6..sol.t.len().min(12)]);
        assert_eq!(ev.len(), 1, "{what}: {ev:?}");
        assert!(ulps(ev[0].0, 2.0) <= 4, "{what}: {ev:?}");
        assert!(sol.t.windows(2).all(|w| w[1] > w[0]), "{what}: repeated output times");
    }
}

/// Sliding on a moving (non-affine, time-dependent) surface at t0 = 0 and
/// 1e9: h = x − sin τ, τ = t − t0, x' = −2 sgn(h) (|d sin τ/dτ| ≤ 1 < 2:
/// attracting). From x(t0) = 0.5: x = 0.5 − 2τ until 0.5 − 2τ = sin τ
/// (τ_r by bisection, ≈ 0.1678), then x = sin τ: x(t0 + 10) = sin 10.
/// Time to 1e-6 (ulp(1e9) = 1.2e-7), x to 1e-6; no RepellingSurface, no
/// SlideEnd (the multiplier λ = −cos τ/2 stays in [−½, ½]).
fn sliding_on_a_moving_surface_at_1e9(method: Method) {
    let f = |tau: f64| 0.5 - 2.0 * tau - tau.sin();
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if f(m) > 0.0 { lo = m } else { hi = m }
    }
    let tr = lo;
    for t0 in [0.0, 1e9] {
        let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = -2.0 * m.sgn_at(0))
            .with_guards(vec![Guard::switching("moving")], move |_, t, x, _| x[0] - (t - t0).sin());
        let what = format!("t0 = {t0} {method:?}");
        let sol = ok!(solve(&model, method, (t0, t0 + 10.0), v1(0.5), &opts()), what);
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("{what}: {ev:?} x = {} vs {}", x[0], 10f64.sin());
        assert_eq!(ev.len(), 1, "{what}: {ev:?}");
        assert_eq!(ev[0].2, EventKind::SlideBegin, "{what}");
        assert!((ev[0].0 - t0 - tr).abs() < 1e-6, "{what}: {ev:?} vs {}", t0 + tr);
        assert!((x[0] - 10f64.sin()).abs() < 1e-6, "{what}: x = {} vs {}", x[0], 10f64.sin());
    }
}

/// Minimal reproduction (no guards) of the underflow behind
/// `nonaffine_time_guard_zero_at_t0`: x' = 1, x(1) = 4.4e-16 (a state left
/// at rounding level, as after the crossing at 2π), rtol 1e-10, atol 1e-12,
/// on [1, 2]. Hairer's start: d0 = |x0|/sc = 4.4e-4 > 1e-5 ⇒ h0 = 0.01·d0/d1
/// = 4.4e-18, h = min(100 h0, h1) = 4.4e-16, below the step floor 10 ulp(1).
/// The floor must clamp the starting step, not end the run:
/// x(2) = 1 + 4.4e-16 to 1e-14.
fn starting_step_below_the_floor_is_clamped(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0);
    let sol = ok!(solve(&model, method, (1.0, 2.0), v1(4.4e-16), &opts()), method);
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, 2.0);
    assert!((x[0] - 1.0).abs() < 1e-14, "{method:?}: x(2) = {}", x[0]);
}

/// Non-affine close pair inside a long step: x' = 0 on [0, 100] (steps
/// grow to ~90), observer guards h0 = 1e-14 − (t − 50)² and
/// h1 = 1e-28 − (t − 50)⁴: each has zeros at 50 ± 1e-7, 2e-7 apart, more
/// than 2^-30·100 = 9.3e-8 of any step, and a 4th derivative constant
/// along the flow (0 and −24: no aliasing). Both pairs must be found, times
/// to 1e-12 (4 ulp of θ over a step ≤ 100 is 9e-14).
fn nonaffine_close_pair_in_a_long_step(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0).with_guards(
        vec![Guard::observer("sq"), Guard::observer("quart")],
        |i, t, _, _| {
            if i == 0 { 1e-14 - (t - 50.0).powi(2) } else { 1e-28 - (t - 50.0).powi(4) }
        },
    );
    let sol = ok!(solve(&model, method, (0.0, 100.0), v1(0.0), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} steps {:?}", sol.t);
    for g in 0..2 {
        let z: Vec<f64> = ev.iter().filter(|e| e.1 == g).map(|e| e.0).collect();
        assert_eq!(z.len(), 2, "{method:?}: guard {g}: {ev:?}");
        assert!(
            (z[0] - (50.0 - 1e-7)).abs() < 1e-12 && (z[1] - (50.0 + 1e-7)).abs() < 1e-12,
            "{method:?}: guard {g}: {z:?}"
        );
    }
}

/// The same close pair for a kink guard (restart at each zero) and a
/// switching guard: x' = 0 plus `sgn`-independent field, h = 1e-14 − (t − 50)²
/// on [0, 100]: two events at 50 ± 1e-7 (1e-12), for each kind.
fn nonaffine_close_pair_kink_and_switching(method: Method) {
    for g in [Guard::kink("k"), Guard::switching("s")] {
        let kind = g.kind;
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0)
            .with_guards(vec![g], |_, t, _, _| 1e-14 - (t - 50.0).powi(2));
        let what = format!("{kind:?} {method:?}");
        let sol = ok!(solve(&model, method, (0.0, 100.0), v1(0.0), &opts()), what);
        let ev = evs(&sol.events);
        println!("{what}: {ev:?}");
        assert_eq!(ev.len(), 2, "{what}: {ev:?}");
        assert!((ev[0].0 - (50.0 - 1e-7)).abs() < 1e-12 && (ev[1].0 - (50.0 + 1e-7)).abs() < 1e-12, "{what}: {ev:?}");
    }
}

/// Affine observer close pair: x' = 2(t − 50), x(0) = 2500 ⇒ x = (t − 50)²
/// (DP5/DOP853 exact on the quadratic up to rounding: ~10 steps ×
/// ulp(2500) = 4.5e-12 in x); observer `1e-8 − x` declared affine: zeros at
/// 50 ± 1e-4, each within (4.5e-12 rounding)/(slope 2e-4) = 2.3e-8 ⇒ 1e-7. Ros4 (not exact): its
/// error at rtol 1e-10 on |x| ≤ 2500 could reach 2.5e-7 ≫ 1e-8: skipped.
fn affine_observer_close_pair(method: Method) {
    if method == Method::Ros4 {
        return;
    }
    let model = Closure::<1>::new(|t, _x, _m, dx| dx[0] = 2.0 * (t - 50.0))
        .with_guards(vec![Guard::observer("pair").affine(vec![(0, -1.0)])], |_, _, x, _| 1e-8 - x[0]);
    let sol = ok!(solve(&model, method, (0.0, 100.0), v1(2500.0), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?}");
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    assert!((ev[0].0 - (50.0 - 1e-4)).abs() < 1e-7 && (ev[1].0 - (50.0 + 1e-4)).abs() < 1e-7, "{method:?}: {ev:?}");
}

per_method! {
    zero_exactly_at_t_end_is_reported,
    start_on_surface_both_fields_pointing_plus,
    start_on_attracting_surface_slides,
    nonaffine_time_guard_zero_at_t0,
    two_switching_guards_one_ulp_apart,
    two_observers_one_ulp_apart,
    affine_guard_extreme_coefficients,
    affine_switching_guard_huge_coefficient_slides,
    large_state_small_crossing,
    huge_derivative_starting_step,
    two_ulp_span_with_event,
    time_guard_crossings_at_1e9,
    fast_switching_shifted_to_1e9_is_not_chattering,
    fast_switching_zero_at_t0_1e9,
    graze_and_near_graze,
    rising_terminal_ignores_first_falling_zero,
    observer_and_switching_at_the_same_instant,
    terminal_at_the_same_instant_as_a_crossing,
    guard_resolution_finds_a_narrow_smooth_excursion,
    guard_resolution_finds_a_pulse_discontinuous_in_t,
    nan_guard_inside_a_step_with_resolution,
    infinite_guard_is_a_typed_error,
    misdeclared_gradient_aligned_with_the_check_direction,
    time_dependent_affine_guard_invisible_to_the_t0_check,
    time_dependent_affine_switching_guard,
    false_independent_invisible_at_t0,
    mode_dependent_guard_zeno_at_one_instant_is_chattering,
    max_events_is_enforced,
    codim2_enter_and_leave,
    coulomb_oscillator_stops_at_5pi,
    stay_on_side_does_not_alter_a_crossing,
    repelling_at_t0,
    zero_exactly_at_a_fixed_step_end,
    zero_inside_a_fixed_step,
    kink_zeno_at_one_instant_is_chattering,
    nonaffine_close_pair_in_a_long_step,
    nonaffine_close_pair_kink_and_switching,
    affine_observer_close_pair,
    starting_step_below_the_floor_is_clamped,
    every_kind_with_zero_at_a_fixed_step_end,
    sliding_on_a_moving_surface_at_1e9,
    stick_slip_on_a_belt,
    observer_with_guard_resolution_does_not_change_the_trajectory,
}

//! Regression tests for issue 8 (event engine guarantees): one test per
//! reproduction of sections 1–3, each asserting the answer derived in closed
//! form (derivation in the comment above the assertion). Tolerances follow
//! from the method and the requested tolerance, never from what the code
//! printed. Unless said otherwise the issue's tolerances rtol 1e-10, atol
//! 1e-12 are used.
//!
//! Build only this target: `cargo test --release --test guarantees`.

mod common;

use std::f64::consts::PI;
use std::time::{Duration, Instant};

use common::{Closure, ulps};
// every method, the implicit Ros4 included
use filippov::solve_stiff as solve;
use filippov::{
    Direction, EventKind, Guard, Method, Mode, Model, Options, Repelling, RunError, SetupError, SolveError,
};
use filippov_problems::{Exponential, FrictionChain, Oscillator};
use nalgebra::{DVector, SVector};

fn issue_opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

fn v1(x: f64) -> SVector<f64, 1> {
    SVector::from([x])
}

/// Times and kinds of a run's events (for messages).
fn evs(events: &[filippov::Event]) -> Vec<(f64, usize, EventKind)> {
    events.iter().map(|e| (e.t, e.guard.index(), e.kind)).collect()
}

fn ulp(t: f64) -> f64 {
    let t = t.abs();
    f64::from_bits(t.to_bits() + 1) - t
}

// ───────────────────────────── 1. Detection ─────────────────────────────

/// scipy #9228: `y' = 3t² + 12t − 4`, y(−8) = −120, so y = (t+6)(t+2)(t−2)
/// exactly; observer guard `y` declared affine. Roots −6, −2, 2.
/// DP5 at rtol 1e-3 takes one step from −4.889 to 4.0 across −2 and 2.
fn affine_observer_finds_both_roots_of_a_double_dip_in_one_step(method: Method) {
    let model = Closure::<1>::new(|t, _x, _m, dx| dx[0] = 3.0 * t * t + 12.0 * t - 4.0)
        .with_guards(vec![Guard::observer("y").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let opts = Options::default().rtol(1e-3).atol(1e-6);
    {
        let sol = solve(&model, method, (-8.0, 4.0), v1(-120.0), &opts).unwrap();
        let ev = evs(&sol.events);
        println!("{method:?}: {ev:?}");
        assert_eq!(ev.len(), 3, "{method:?}: three roots, got {ev:?}");
        // DP5 (continuous extension of order 4) and DOP853 (order 7)
        // reproduce a cubic exactly: the roots are exact up to rounding
        // (|y| ≤ 120, |y'| ≥ 16 at the roots: 1e-13). Ros4's Hermite cubic
        // is exact for a cubic only if its steps are; allow its global error
        // ~ 10·(rtol·max|y| + atol) / min|y'| = 10·(0.12)/16.
        let tol = if method == Method::Ros4 { 10.0 * (1e-3 * 120.0 + 1e-6) / 16.0 } else { 1e-9 };
        for (e, r) in sol.events.iter().zip([-6.0, -2.0, 2.0]) {
            assert_eq!(e.kind, EventKind::Observer);
            assert!((e.t - r).abs() < tol, "{method:?}: root {r} found at {}", e.t);
        }
    }
}

/// `x' = sgn(sin 50t)` on [0, 10]: crossings at kπ/50, k = 1..159
/// (160π/50 = 10.05 > 10). x(10) = ∫₀¹⁰ sgn(sin 50t) dt: 159 half periods of
/// length π/50 alternate +, − (79 pairs cancel, one + half remains: π/50),
/// then the 160th half period (negative) is cut at 10: x(10) = π/50 − (10 − 159π/50)
/// = 0.0530965.... The guard depends on t only, so the located times are
/// exact to the locator's bracket (4 ulp, ~1e-14 at t = 10) and the field is
/// piecewise constant, integrated exactly: x(10) to 159·(4 ulp) ≲ 1e-11.
fn sin50_case(method: Method, opts: &Options, what: &str) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("sin50t")], |_, t, _, _| (50.0 * t).sin());
    let exact_end = PI / 50.0 - (10.0 - 159.0 * PI / 50.0);
    {
        let r = solve(&model, method, (0.0, 10.0), v1(0.0), opts);
        let sol = match r {
            Ok(s) => s,
            Err(e) => panic!("{what} {method:?}: {}", e),
        };
        let (_, x) = sol.last().unwrap();
        println!("{what} {method:?}: {} events, x(10) = {} (exact {exact_end})", sol.events.len(), x[0]);
        assert_eq!(sol.events.len(), 159, "{what} {method:?}: 159 crossings, x(10) = {}", x[0]);
        for (k, e) in sol.events.iter().enumerate() {
            let tk = (k + 1) as f64 * PI / 50.0;
            assert_eq!(e.kind, EventKind::Cross, "{what} {method:?} event {k}");
            assert!((e.t - tk).abs() < 1e-12, "{what} {method:?}: crossing {} at {} vs {tk}", k + 1, e.t);
        }
        assert!((x[0] - exact_end).abs() < 1e-11, "{what} {method:?}: x(10) = {} vs {exact_end}", x[0]);
    }
}

/// Issue 8 §1 (a): steps are never limited by a guard (default options).
fn sin50t_all_159_crossings_default_options(method: Method) {
    sin50_case(method, &Options::default(), "default");
}

/// Issue 8 §1 (b): a guard moving away at a step's start and ending on the
/// same side is never examined (max_step 0.1: misses near 0.063, 0.126).
fn sin50t_all_159_crossings_max_step_0_1(method: Method) {
    sin50_case(method, &Options::default().max_step(0.1), "max_step 0.1");
}

/// Issue 8 §1 (c): `h = (t−1)² − 1e-4` dips below zero on (0.99, 1.01);
/// `x' = 1 + 0.5·sgn(h)`, x(0) = 0: x' = 1.5 outside, 0.5 inside, so
/// x(2) = 1.5·2 − 1·0.02 = 2.98. Two crossings at 0.99 and 1.01 (the guard
/// is a function of t evaluated to ~1e-16, slope ±0.02 there: times to
/// ~1e-14; x(2) to ~1e-12).
fn dip_near_step_end_both_zeros_found(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("dip")], |_, t, _, _| (t - 1.0) * (t - 1.0) - 1e-4);
    {
        let sol = solve(&model, method, (0.0, 2.0), v1(0.0), &Options::default()).unwrap();
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("{method:?}: {ev:?}, x(2) = {}", x[0]);
        assert_eq!(ev.len(), 2, "{method:?}: both zeros of the dip, got {ev:?}, x(2) = {}", x[0]);
        for (e, r) in sol.events.iter().zip([0.99, 1.01]) {
            assert_eq!(e.kind, EventKind::Cross);
            assert!((e.t - r).abs() < 1e-11, "{method:?}: {} vs {r}", e.t);
        }
        assert!((x[0] - 2.98).abs() < 1e-10, "{method:?}: x(2) = {}", x[0]);
    }
}

/// Issue 8 §1: `h = t − 7` is exactly zero at the representable time 7: the
/// event must be logged at 7.0 exactly (today 7 + 7 ulp). Checked for an
/// observer and for a kink guard (x' = |t − 7|-like field not needed: the
/// kink only restarts).
fn zero_at_a_representable_time_is_reported_exactly(method: Method) {
    for guard in [Guard::observer("t7"), Guard::kink("t7"), Guard::terminal("t7")] {
        let model =
            Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0).with_guards(vec![guard.clone()], |_, t, _, _| t - 7.0);
        {
            let sol = solve(&model, method, (0.0, 10.0), v1(0.0), &issue_opts()).unwrap();
            let ev = evs(&sol.events);
            println!("{:?} {method:?}: {ev:?}", guard.kind);
            assert_eq!(ev.len(), 1, "{:?} {method:?}: {ev:?}", guard.kind);
            assert_eq!(sol.events[0].t, 7.0, "{:?} {method:?}: {} ulp late", guard.kind, ulps(sol.events[0].t, 7.0));
        }
    }
}

// ─────────────────── 2. Rates, NaN, classification ───────────────────

/// `x'' = −sgn(s)`, `s = x + v + 0.2v³` (non-affine), from (1, 0).
/// Reaching phase (s > 0): v = −τ, x = 1 − τ²/2 (τ = t − t0), exact for every
/// method; s(τ) = 1 − τ − τ²/2 + 0.2τ³ = 0 gives τ_r. Sliding is attractive
/// everywhere: ṡ± = v ∓ (1 + 0.6v²) and v − 1 − 0.6v² < 0 < v + 1 + 0.6v² for
/// all v. On s = 0: x = −v − 0.2v³, x' = v ⇒ v' = −v / (1 + 0.6v²), i.e.
/// ln|v| + 0.3v² = ln|v_r| + 0.3v_r² − (τ − τ_r).
fn curved_sliding_exact(tau_end: f64) -> (f64, [f64; 2]) {
    let s = |t: f64| 1.0 - t - 0.5 * t * t - 0.2 * t * t * t;
    let ds = |t: f64| -1.0 - t - 0.6 * t * t;
    let mut tr: f64 = 0.8;
    for _ in 0..60 {
        tr -= s(tr) / ds(tr);
    }
    let vr = -tr;
    let c = vr.abs().ln() + 0.3 * vr * vr - (tau_end - tr);
    // solve ln|v| + 0.3 v² = c for v < 0 (w = |v|)
    let mut w = c.exp();
    for _ in 0..100 {
        let g = w.ln() + 0.3 * w * w - c;
        w -= g / (1.0 / w + 0.6 * w);
    }
    let v = -w;
    (tr, [-v - 0.2 * v * v * v, v])
}

fn curved_sliding_model() -> Closure<2> {
    Closure::<2>::new(|_t, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("s")], |_, _, x, _| x[0] + x[1] + 0.2 * x[1] * x[1] * x[1])
}

/// Issue 8 §2 (rates): the same autonomous problem shifted to t0 = 0, 1e3,
/// 1e5, 1e7 gives the same events (shifted) and end state to 1e-9.
/// Event time: the reaching phase is a polynomial, integrated exactly, so
/// the located time is exact up to the locator's 4 ulp of the *shifted*
/// time; allow 1e-10 (rounding of the reaching phase) + 8 ulp(t0 + τ_r)
/// (ulp(1e7) = 1.9e-9: 1e-9 absolute is not representable there).
/// End state: |x| ≤ 1, v' bounded, global error at rtol 1e-10 ≲ 1e-9; and
/// against the closed form (error of the sliding phase ≲ 10·rtol·|x|max): 1e-8.
fn curved_sliding_is_independent_of_absolute_time(method: Method) {
    let model = curved_sliding_model();
    let (tr, exact) = curved_sliding_exact(10.0);
    {
        let mut reference: Option<[f64; 2]> = None;
        for t0 in [0.0, 1e3, 1e5, 1e7] {
            let r = solve(&model, method, (t0, t0 + 10.0), SVector::from([1.0, 0.0]), &issue_opts());
            let sol = match r {
                Ok(s) => s,
                Err(e) => panic!("{method:?} t0 = {t0}: {} with events {:?}", e, e.solution().map(|s| evs(&s.events))),
            };
            let (t_end, x) = sol.last().unwrap();
            println!(
                "{method:?} t0 = {t0:e}: events {:?}, x(t0+10) = {:?}, error vs closed form {:.3e}",
                evs(&sol.events),
                x.as_slice(),
                (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs())
            );
            assert_eq!(t_end, t0 + 10.0);
            assert_eq!(sol.events.len(), 1, "{method:?} t0 = {t0}: {:?}", evs(&sol.events));
            let e = &sol.events[0];
            assert_eq!(e.kind, EventKind::SlideBegin);
            let tol_t = 1e-10 + 8.0 * ulp(t0 + tr);
            assert!((e.t - (t0 + tr)).abs() < tol_t, "{method:?} t0 = {t0}: reaching at τ = {} vs {tr}", e.t - t0);
            assert!(
                (x[0] - exact[0]).abs() < 1e-8 && (x[1] - exact[1]).abs() < 1e-8,
                "{method:?} t0 = {t0}: {:?} vs closed form {exact:?}",
                x.as_slice()
            );
            match reference {
                None => reference = Some([x[0], x[1]]),
                Some(r) => assert!(
                    (x[0] - r[0]).abs() < 1e-9 && (x[1] - r[1]).abs() < 1e-9,
                    "{method:?} t0 = {t0}: end state {:?} vs t0 = 0 {r:?}",
                    x.as_slice()
                ),
            }
        }
    }
}

/// Issue 8 §2 (NaN): `x' = −1` for sgn > 0 and NaN for sgn < 0, from x0 = 1.
/// x = 1 − t reaches the surface at t = 1 exactly (constant field), where the
/// classification needs the − side field: NaN ⇒ NonFiniteDerivative at t ≈ 1
/// (today: Ok with two grazes, x(2) = −1).
fn nan_side_field_is_a_typed_error_not_a_graze(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = if m.sgn_at(0) > 0.0 { -1.0 } else { f64::NAN })
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve(&model, method, (0.0, 2.0), v1(1.0), &issue_opts());
        match r {
            Ok(sol) => panic!("{method:?}: Ok with events {:?}, x(2) = {:?}", evs(&sol.events), sol.last().unwrap().1),
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => {
                println!("{method:?}: {}", inc.error);
                assert!(
                    matches!(inc.error, RunError::NonFiniteDerivative { t, .. } if (t - 1.0).abs() < 1e-9),
                    "{method:?}: {:?}",
                    inc.error
                );
            }
        }
    }
}

/// Same on the other side: NaN for sgn > 0, `x' = +1` below, from x0 = −1.
fn nan_plus_side_field_is_a_typed_error(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = if m.sgn_at(0) < 0.0 { 1.0 } else { f64::NAN })
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve(&model, method, (0.0, 2.0), v1(-1.0), &issue_opts());
        let inc = common::run_error(r);
        println!("{method:?}: {}", inc.error);
        assert!(
            matches!(inc.error, RunError::NonFiniteDerivative { t, .. } if (t - 1.0).abs() < 1e-9),
            "{method:?}: {:?}",
            inc.error
        );
    }
}

/// NaN only in the sliding field (the model returns NaN while the surface is
/// sliding): `x' = −sgn(x)` from 1 reaches x = 0 at t = 1 and slides.
/// The sliding field is NaN ⇒ NonFiniteDerivative at t ≈ 1.
fn nan_sliding_field_is_a_typed_error(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = if m.is_sliding_at(0) { f64::NAN } else { -m.sgn_at(0) })
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve(&model, method, (0.0, 2.0), v1(1.0), &issue_opts());
        let inc = common::run_error(r);
        println!("{method:?}: {}", inc.error);
        assert!(
            matches!(inc.error, RunError::NonFiniteDerivative { t, .. } if (t - 1.0).abs() < 1e-9),
            "{method:?}: {:?}",
            inc.error
        );
    }
}

/// A switching guard that turns NaN at t = 1.5 (non-affine) while the field
/// is smooth: NonFiniteGuard with t in [1.5, 1.5 + max_step].
fn nan_switching_guard_is_a_typed_error(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("g")], |_, t, x, _| if t < 1.5 { x[0] + 10.0 } else { f64::NAN });
    {
        let r = solve(&model, method, (0.0, 3.0), v1(0.0), &issue_opts().max_step(0.1));
        let inc = common::run_error(r);
        println!("{method:?}: {}", inc.error);
        assert!(
            matches!(inc.error, RunError::NonFiniteGuard { t, guard: 0, .. } if (1.5..=1.6).contains(&t)),
            "{method:?}: {:?}",
            inc.error
        );
    }
}

/// `x' = −cos(t)·sgn(x)`, x0 = 0.5: x = 0.5 − sin t reaches 0 at t = π/6
/// (slope −cos(π/6) = −0.87). Side rates ẋ± = ∓cos t: attractive while
/// cos t > 0, both repelling for t > π/2. Default Repelling::Error ⇒
/// RepellingSurface at t = π/2 (the rates are functions of t: 1e-9).
fn sliding_surface_turning_repelling_is_detected_at_pi_over_2(method: Method) {
    let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = -t.cos() * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve(&model, method, (0.0, 3.0), v1(0.5), &issue_opts());
        let inc = match r {
            Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => inc,
        };
        println!("{method:?}: {} after events {:?}", inc.error, evs(&inc.solution.events));
        assert!(
            matches!(inc.error, RunError::RepellingSurface { t, guard: 0, .. } if (t - PI / 2.0).abs() < 1e-9),
            "{method:?}: {:?}",
            inc.error
        );
        let ev = &inc.solution.events;
        assert_eq!(ev[0].kind, EventKind::SlideBegin);
        assert!((ev[0].t - PI / 6.0).abs() < 1e-9, "{method:?}: slide begins at {} vs π/6", ev[0].t);
    }
}

/// The same with Repelling::StayOnSide (interpretation: the motion arrived
/// from x > 0, so it leaves on that side): SlideEnd at π/2, then
/// x' = −cos t from x(π/2) = 0: x(3) = 1 − sin 3.
fn sliding_surface_turning_repelling_stay_on_side_leaves_at_pi_over_2(method: Method) {
    let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = -t.cos() * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let opts = issue_opts().repelling(Repelling::StayOnSide);
        let sol = solve(&model, method, (0.0, 3.0), v1(0.5), &opts).unwrap();
        let ev = evs(&sol.events);
        let (_, x) = sol.last().unwrap();
        println!("{method:?}: {ev:?}, x(3) = {}", x[0]);
        assert!(ev.len() >= 2, "{method:?}: {ev:?}");
        assert_eq!(ev[0].2, EventKind::SlideBegin);
        assert!((ev[1].0 - PI / 2.0).abs() < 1e-9, "{method:?}: leaves at {} vs π/2", ev[1].0);
        assert!((x[0] - (1.0 - 3f64.sin())).abs() < 1e-8, "{method:?}: x(3) = {} vs {}", x[0], 1.0 - 3f64.sin());
    }
}

/// Issue 8 §2 (graze loops): `x' = sgn(h)`, h = sin(2π·100 t) − 0.2 on
/// [1000, 1000.1], max_step 1e-4. sin(2π·100 t) = sin(2π·100 (t − 1000)):
/// with a = asin(0.2)/(2π), zeros at τ = (k + a)/100 (rising) and
/// (k + 0.5 − a)/100 (falling), k = 0..9: 20 transversal crossings
/// (|ḣ| = 2π·100·cos(asin 0.2) ≈ 616), never a graze, and no output time
/// repeated. x starts with sgn = −1 (h(1000) = −0.2): per period +
/// (0.5 − 2a)/100 − (0.5 + 2a)/100, so x(1000.1) = −0.4a. Time accuracy:
/// the phase 2π·100·t ≈ 6.3e5 rounds to ~7e-11 rad, i.e. 1.1e-13 s, plus
/// ulp(1000) = 1.1e-13: 1e-11.
fn graze_loop_on_a_fast_guard_at_large_t_is_impossible(method: Method) {
    let w = 2.0 * PI * 100.0;
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("fast")], move |_, t, _, _| (w * t).sin() - 0.2);
    let a = 0.2f64.asin() / (2.0 * PI);
    let mut zeros: Vec<f64> = (0..10).flat_map(|k| [(k as f64 + a) / 100.0, (k as f64 + 0.5 - a) / 100.0]).collect();
    zeros.sort_by(f64::total_cmp);
    {
        let r = solve(&model, method, (1000.0, 1000.1), v1(0.0), &issue_opts().max_step(1e-4));
        let sol = match r {
            Ok(s) => s,
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => {
                let dup = inc.solution.t.windows(2).filter(|w| w[1] <= w[0]).count();
                panic!("{method:?}: {} ({dup} repeated output times, {} events)", inc.error, inc.solution.events.len())
            }
        };
        let dup = sol.t.windows(2).filter(|w| w[1] <= w[0]).count();
        assert_eq!(dup, 0, "{method:?}: repeated output times");
        assert_eq!(sol.events.len(), 20, "{method:?}: {:?}", evs(&sol.events));
        for (e, z) in sol.events.iter().zip(&zeros) {
            assert_eq!(e.kind, EventKind::Cross, "{method:?}");
            assert!((e.t - 1000.0 - z).abs() < 1e-11, "{method:?}: {} vs {}", e.t - 1000.0, z);
        }
        let (_, x) = sol.last().unwrap();
        assert!((x[0] + 0.4 * a).abs() < 1e-10, "{method:?}: x(end) = {} vs {}", x[0], -0.4 * a);
    }
}

/// Issue 8 §2 (misdeclared guards): the true guard is x − 0.5 but its
/// gradient is declared 0.5. Checked against `guard()` at t0 ⇒ InvalidGuard
/// before any step (today: 0 of the sin t = 0.5 events, silently).
fn misdeclared_affine_gradient_is_an_invalid_guard_at_start(method: Method) {
    let model = Closure::<2>::new(|_t, x, _m, dx| {
        dx[0] = x[1];
        dx[1] = -x[0];
    })
    .with_guards(vec![Guard::observer("half").affine(vec![(0, 0.5)])], |_, _, x, _| x[0] - 0.5);
    {
        let r = solve(&model, method, (0.0, 10.0), SVector::from([0.0, 1.0]), &issue_opts());
        match r {
            Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
            // the declaration is checked at t0: a setup error, no step taken
            Err(SolveError::Setup(e)) => {
                println!("{method:?}: {e}");
                assert!(matches!(e, SetupError::InvalidGuard { guard: 0, .. }), "{method:?}: {e:?}");
            }
            Err(SolveError::Run(inc)) => panic!("{method:?}: the declaration is checked at t0, got {}", inc.error),
        }
    }
}

/// A time-dependent guard declared affine (`d` may not depend on time):
/// h = x − t with x' = 0 ⇒ InvalidGuard (checked at t0 against guard()).
fn time_dependent_guard_declared_affine_is_invalid(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0)
        .with_guards(vec![Guard::observer("x-t").affine(vec![(0, 1.0)])], |_, t, x, _| x[0] - t);
    {
        let r = solve(&model, method, (0.0, 2.0), v1(1.0), &issue_opts());
        match r {
            Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
            Err(SolveError::Setup(e)) => {
                println!("{method:?}: {e}");
                assert!(matches!(e, SetupError::InvalidGuard { guard: 0, .. }), "{method:?}: {e:?}");
            }
            Err(SolveError::Run(inc)) => panic!("{method:?}: the declaration is checked at t0, got {}", inc.error),
        }
    }
}

/// A non-linear guard declared affine with the right gradient at t0:
/// h = x³ + x − 2 declared `affine([(0, 1)])`, x' = 1 from x0 = 0. ∂h/∂x = 1
/// at x0, so a check of the declaration at t0 may pass; the affine
/// extrapolation c·x + d with d = h(x0) = −2 puts the zero at x = 2, where
/// the true guard is 8 (the true zero is x = 1, t = 1). The issue: check |h|
/// at every located event; a mismatch is a typed error naming the guard.
fn nonlinear_guard_declared_affine_is_caught(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::observer("cubic").affine(vec![(0, 1.0)])], |_, _, x, _| x[0].powi(3) + x[0] - 2.0);
    let r = solve(&model, method, (0.0, 3.0), v1(0.0), &issue_opts());
    match r {
        Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {}", inc.error);
            assert!(matches!(inc.error, RunError::InvalidGuard { guard: 0, .. }), "{method:?}: {:?}", inc.error);
        }
    }
}

/// A false `independent()`: guard x0 declared independent (multiplier
/// enters only component 0), but the field `x0' = −sgn, x1' = +sgn` puts it
/// into component 1 too. The issue: a mismatch is a typed error naming the
/// guard. (Exact answer if it were honoured instead: slide at t = 1 with
/// λ = 0, x1(2) = 1.)
fn false_independent_declaration_is_invalid(method: Method) {
    let model = Closure::<2>::new(|_t, _x, m, dx| {
        dx[0] = -m.sgn_at(0);
        dx[1] = m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("x0").affine(vec![(0, 1.0)]).independent()], |_, _, x, _| x[0]);
    {
        let r = solve(&model, method, (0.0, 2.0), SVector::from([1.0, 0.0]), &issue_opts());
        match r {
            Ok(sol) => {
                panic!(
                    "{method:?}: Ok with events {:?}, x(2) = {:?}",
                    evs(&sol.events),
                    sol.last().unwrap().1.as_slice()
                )
            }
            // visible at t0 (sgn enters x1' there): a setup error
            Err(SolveError::Setup(e)) => {
                println!("{method:?}: {e}");
                assert!(matches!(e, SetupError::InvalidGuard { guard: 0, .. }), "{method:?}: {e:?}");
            }
            Err(SolveError::Run(inc)) => panic!("{method:?}: the declaration is checked at t0, got {}", inc.error),
        }
    }
}

/// `mode.sgn_at(1)` with one guard: today returns 0 silently (x' = 0, Ok).
/// Required: a run that returns Err (some typed error; the variant is left
/// to the engine) and does not panic.
fn out_of_range_mode_index_is_a_typed_error_not_a_panic(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = -m.sgn_at(1))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            solve(&model, method, (0.0, 2.0), v1(1.0), &issue_opts()).map(|s| (evs(&s.events), s.last().unwrap().1[0]))
        }));
        let r = r.unwrap_or_else(|_| panic!("{method:?}: the run panicked"));
        match r {
            Ok((ev, x)) => panic!("{method:?}: Ok with events {ev:?}, x(2) = {x}"),
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => println!("{method:?}: {}", inc.error),
        }
    }
}

// ─────────────────────── 3. No bias, no spurious failures ───────────────────────

/// Issue 8 §3 (drift). Bang-bang oscillator `x'' = −sgn(x)` from (A, 0):
/// arcs are parabolas (exact for every method), E = v²/2 + |x| = A.
/// A = 1e-8: |v| at the surface = √(2A) = 1.41e-4, half period 2√(2A) =
/// 2.83e-4; t_end = 283 gives N ≈ 1.0e6 crossings (~1.5 s per method in
/// release on today's engine).
///
/// Bound. The only error is at the events. An unbiased engine may still
/// round each event time to the float grid: an error δ ≤ ulp(t_end)
/// = 5.7e-14 in time moves the restart state off the energy level by at most
/// |v|·2δ (a phase error has no energy cost; the old field acting past the
/// surface for δ costs |v|·δ per side). Per event |ΔE|/E ≤ 2|v|δ/A =
/// 4δ/|v| ≈ 1.6e-9. Unbiased errors add like a random walk: 6√N·1.6e-9 ≈ 1e-5
/// (6σ). A restart that always takes the far end of a 4-ulp bracket (the
/// defect) costs ~N·2|v|·(2 ulp)/A ≈ 1e6·3.2e-9 = 3e-3: outside the bound.
/// Bias check: the energy increments between events, ΔE_k, must not be a
/// constant: |Σ ΔE_k| ≤ 6·√N·rms(ΔE_k) + N·4 eps·E (a biased walk has
/// |Σ| ≈ N·mean; a bias at the rounding level of E is not the defect).
fn bang_bang_energy_has_no_drift_over_1e6_events(method: Method) {
    bang_bang_drift(method, 1e-8, 0.0, 283.0);
}

/// The issue's second figure: amplitude 1 at t ~ 1e6 (off by 1.5e-4 at
/// t = 1e6 today). The problem is autonomous, so the last tenth [9e5, 1e6]
/// carries the same float resolution at a tenth of the cost: half period
/// 2√2 = 2.83, N = 3.5e4 crossings; |v| = √2, ulp(1e6) = 1.2e-10: per event
/// 4δ/|v| = 3.3e-10, bound 6√N·3.3e-10 ≈ 3.7e-7 (a 2-ulp bias would cost
/// N·3.3e-10 ≈ 1.2e-5).
fn bang_bang_energy_has_no_drift_at_amplitude_1_to_t_1e6(method: Method) {
    bang_bang_drift(method, 1.0, 9e5, 1e6);
}

fn bang_bang_drift(method: Method, a: f64, t0: f64, t_end: f64) {
    let model = Closure::<2>::new(|_t, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let half = 2.0 * (2.0 * a).sqrt();
    let n_exact = ((t_end - t0 - half / 2.0) / half).floor() as usize + 1; // zeros at t0 + half/2 + k·half
    let opts = Options::default().rtol(1e-12).atol(1e-14).max_steps(usize::MAX).max_events(10_000_000);
    {
        let start = Instant::now();
        let r = solve(&model, method, (t0, t_end), SVector::from([a, 0.0]), &opts);
        let sol = match r {
            Ok(s) => s,
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => panic!("{method:?}: {} after {} events", inc.error, inc.solution.events.len()),
        };
        let energy = |x: &[f64]| 0.5 * x[1] * x[1] + x[0].abs();
        let e_ev: Vec<f64> = sol.events.iter().map(|e| energy(&e.x)).collect();
        let n = e_ev.len();
        let (_, x_end) = sol.last().unwrap();
        let rel_end = (energy(x_end.as_slice()) - a) / a;
        let rel_max = e_ev.iter().map(|e| ((e - a) / a).abs()).fold(0.0, f64::max);
        let inc: Vec<f64> = e_ev.windows(2).map(|w| w[1] - w[0]).collect();
        let sum: f64 = inc.iter().sum();
        let rms = (inc.iter().map(|d| d * d).sum::<f64>() / inc.len() as f64).sqrt();
        println!(
            "{method:?}: {n} events (exact {n_exact}) in {:.2?}, rel energy error end {rel_end:.3e}, max {rel_max:.3e}, \
             sum dE {sum:.3e} vs 6 sqrt(N) rms {:.3e}",
            start.elapsed(),
            6.0 * (inc.len() as f64).sqrt() * rms
        );
        let delta = ulp(t_end);
        let v = (2.0 * a).sqrt();
        let bound = 6.0 * (n as f64).sqrt() * 4.0 * delta / v;
        assert!(
            rel_end.abs() < bound && rel_max < bound,
            "{method:?}: energy error {rel_end:.3e} / {rel_max:.3e} > {bound:.3e}"
        );
        // a bias at the rounding level of E (4 eps per event) is allowed:
        // 1e6·4 eps = 9e-10 relative, against the defect's 1e-3
        let allowance = n as f64 * 4.0 * f64::EPSILON * a;
        assert!(sum.abs() <= 6.0 * (inc.len() as f64).sqrt() * rms + allowance, "{method:?}: biased energy walk");
        // the count follows (a drifting energy changes the period ∝ √E)
        assert!(n.abs_diff(n_exact) <= 1, "{method:?}: {n} events, exact {n_exact}");
    }
}

/// Issue 8 §3 (observers only record). x = sin t from (0, 1); an observer
/// guard affine in the state (x − 0.999, zeros near π/2 + 2πk) must leave
/// the step sequence alone: the states on the same output grid are
/// bit-identical (1e-15 relative allowed) to the run without it.
fn affine_observer_events_do_not_change_the_trajectory(method: Method) {
    observer_invariance(method, true);
}

/// Same with the issue's non-affine observer `x² − 0.998` (12 events on
/// [0, 20]; today DOP853's error at t = 20 grows from 3.3e-8 to 1.24e-7).
fn non_affine_observer_events_do_not_change_the_trajectory(method: Method) {
    observer_invariance(method, false);
}

fn observer_invariance(method: Method, affine: bool) {
    let osc = |_t: f64, x: &SVector<f64, 2>, _m: &Mode, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -x[0];
    };
    let plain = Closure::<2>::new(osc);
    let watched = if affine {
        Closure::<2>::new(osc)
            .with_guards(vec![Guard::observer("top").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.999)
    } else {
        Closure::<2>::new(osc).with_guards(vec![Guard::observer("sq")], |_, _, x, _| x[0] * x[0] - 0.998)
    };
    let opts = issue_opts().uniform_grid(0.0, 20.0, 0.25);
    {
        let a = solve(&plain, method, (0.0, 20.0), SVector::from([0.0, 1.0]), &opts).unwrap();
        let b = solve(&watched, method, (0.0, 20.0), SVector::from([0.0, 1.0]), &opts).unwrap();
        // sin t = ±√0.998 ⇒ 4 zeros per period for the square, 6 in [0,20]... for x−0.999 one pair per max
        let expected = if affine { 6 } else { 12 };
        let err_a = (a.x.last().unwrap()[0] - 20f64.sin()).abs();
        let err_b = (b.x.last().unwrap()[0] - 20f64.sin()).abs();
        println!(
            "affine {affine} {method:?}: {} events, error at 20 without {err_a:.3e}, with {err_b:.3e}; steps {} vs {}",
            b.events.len(),
            a.stats.steps,
            b.stats.steps
        );
        assert_eq!(b.events.len(), expected, "{method:?}: {:?}", evs(&b.events));
        assert_eq!(a.t, b.t);
        for (i, (xa, xb)) in a.x.iter().zip(&b.x).enumerate() {
            for c in 0..2 {
                assert!(
                    (xa[c] - xb[c]).abs() <= 1e-15 * xa[c].abs().max(1e-300) || xa[c] == xb[c],
                    "affine {affine} {method:?}: t = {}: {} vs {} (error at 20: {err_a:.3e} without, {err_b:.3e} with)",
                    a.t[i],
                    xa[c],
                    xb[c]
                );
            }
        }
    }
}

/// Issue 8 §3 (step size after an event). `x' = 1 + 0.5·sgn(x)`, x0 = −0.5:
/// x = −0.5 + 0.5t crosses at t = 1 with x ≈ 0, then x = 1.5(t − 1):
/// x(2) = 1.5 (constant fields: exact up to rounding, 1e-12). One Cross
/// at 1: exact up to the rounding of the state itself, which each step's
/// update `x + h·Σ b_i k_i` rounds by up to ulp(|x| ≤ 0.5), a time error of
/// ulp(0.5)/|x'| = 2 ulp(1) per step before the crossing; with the 4 ulp of
/// the location: (4 + 2·steps) ulp. Default options and the issue's
/// tolerances.
fn restart_with_the_state_at_zero_does_not_underflow(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    for opts in [Options::default(), issue_opts()] {
        {
            let r = solve(&model, method, (0.0, 2.0), v1(-0.5), &opts);
            let sol = match r {
                Ok(s) => s,
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => panic!("{method:?} rtol {:?}: {}", opts.rtol, inc.error),
            };
            let (t, x) = sol.last().unwrap();
            assert_eq!(t, 2.0);
            assert_eq!(sol.events.len(), 1, "{method:?}: {:?}", evs(&sol.events));
            assert_eq!(sol.events[0].kind, EventKind::Cross);
            let before = sol.t.iter().filter(|&&t| t < 1.0).count() as u64;
            assert!(ulps(sol.events[0].t, 1.0) <= 4 + 2 * before, "{method:?}: crossing at {}", sol.events[0].t);
            assert!((x[0] - 1.5).abs() < 1e-12, "{method:?}: x(2) = {}", x[0]);
        }
    }
}

/// `y' = 100`, y(0) = −100, observer guard y on [0, 2], default options:
/// y = 100(t − 1): one observer event at t = 1, y(2) = 100 (1e-10). The
/// event time is that of the computed solution: each step's update rounds
/// y (|y| ≤ 100) by up to ulp(100) = 1.4e-14, a time error of
/// ulp(100)/100 ≈ 1.3 ulp(1) per step before the zero, plus 4 ulp of
/// location: (4 + 2·steps) ulp.
fn observer_with_the_state_at_zero_does_not_underflow(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 100.0)
        .with_guards(vec![Guard::observer("y").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve(&model, method, (0.0, 2.0), v1(-100.0), &Options::default());
        let sol = match r {
            Ok(s) => s,
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => panic!("{method:?}: {}", inc.error),
        };
        let (t, y) = sol.last().unwrap();
        assert_eq!(t, 2.0);
        assert_eq!(sol.events.len(), 1, "{method:?}: {:?}", evs(&sol.events));
        assert_eq!(sol.events[0].kind, EventKind::Observer);
        let before = sol.t.iter().filter(|&&t| t < 1.0).count() as u64;
        assert!(ulps(sol.events[0].t, 1.0) <= 4 + 2 * before, "{method:?}: observer at {}", sol.events[0].t);
        assert!((y[0] - 100.0).abs() < 1e-10, "{method:?}: y(2) = {}", y[0]);
    }
}

/// Zero-length steps: `Oscillator { omega: 1e100 }` and
/// `Exponential { lambda: −1e200 }` must return quickly (wall time < 2 s)
/// with Ok or a typed error, never with repeated identical times (today:
/// 10⁶ steps of length 0 at t = 0).
fn extreme_scales_do_not_take_zero_length_steps(method: Method) {
    fn check<M: Model<N = nalgebra::Const<D>>, const D: usize>(
        method: Method,
        what: &str,
        model: M,
        x0: SVector<f64, D>,
    ) {
        {
            let start = Instant::now();
            let r = solve(&model, method, (0.0, 1.0), x0, &Options::default());
            let dt = start.elapsed();
            let (t, steps, outcome) = match &r {
                Ok(s) => (s.t.clone(), s.stats.steps, "Ok".to_string()),
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => {
                    (inc.solution.t.clone(), inc.solution.stats.steps, format!("{}", inc.error))
                }
            };
            let repeated = t.windows(2).filter(|w| w[1] <= w[0]).count();
            println!("{what} {method:?}: {outcome} in {dt:.2?}, {steps} steps, {repeated} repeated times");
            assert!(dt < Duration::from_secs(2), "{what} {method:?}: {dt:?}");
            assert_eq!(repeated, 0, "{what} {method:?}: {repeated} repeated output times ({outcome})");
        }
    }
    check(method, "oscillator 1e100", Oscillator { omega: 1e100 }, SVector::from([1.0, 0.0]));
    check(method, "exponential -1e200", Exponential { lambda: -1e200 }, SVector::from([1.0]));
}

/// Issue 8 §3 (false chattering). 60 identical blocks, equal positions 0,
/// velocities v_i = i·1e-12, belt at 0.2, Fc = 0.5, Fs = 1, k = m = 1.
/// Coupling ~ kc·1e-12 is negligible: each block obeys v' = −x + 0.5,
/// v = 0.5 sin t + v_i, reaching the belt speed (stick, attractive since
/// |−x| < Fs) at t_i = asin((0.2 − v_i)/0.5) ≈ 0.4115: 60 SlideBegin events
/// of 60 different guards within 1e-10, not chattering. Stick lasts until
/// x = Fs/k = 1, i.e. until t ≈ 5.2 > 3. Times: v error ~ 10·rtol ⇒ time
/// error / (0.5 cos t) ≲ 1e-9.
fn sixty_contacts_sticking_at_nearly_one_instant_are_not_chattering(method: Method) {
    let chain = FrictionChain::new(60, 1.0, 1.0, 1.0, 0.5, 1.0, 0.2);
    let x0 = DVector::from_iterator(120, (0..60).flat_map(|i| [0.0, i as f64 * 1e-12]));
    {
        let r = solve(chain, method, (0.0, 3.0), x0.clone(), &issue_opts());
        let sol = match r {
            Ok(s) => s,
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => panic!("{method:?}: {} after {} events", inc.error, inc.solution.events.len()),
        };
        assert_eq!(sol.events.len(), 60, "{method:?}");
        let mut seen = [false; 60];
        for e in &sol.events {
            assert_eq!(e.kind, EventKind::SlideBegin);
            assert!(!seen[e.guard.index()], "{method:?}: guard {} twice", e.guard.index());
            seen[e.guard.index()] = true;
            let ti = ((0.2 - e.guard.index() as f64 * 1e-12) / 0.5).asin();
            assert!((e.t - ti).abs() < 1e-9, "{method:?}: block {} sticks at {} vs {ti}", e.guard.index(), e.t);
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
        let sol = solve(&model, method, (0.0, 3.0), v1(0.0), &issue_opts()).unwrap();
        let ev = evs(&sol.events);
        println!("{method:?}: {ev:?}");
        assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
        assert!(ulps(ev[0].0, 2.0) <= 4, "{method:?}: located at {} ({} ulp)", ev[0].0, ulps(ev[0].0, 2.0));
    }
}

// One test per method, so that the report shows which method fails.
per_method! {
    sin50t_all_159_crossings_default_options,
    sin50t_all_159_crossings_max_step_0_1,
    affine_observer_events_do_not_change_the_trajectory,
    non_affine_observer_events_do_not_change_the_trajectory,
    affine_observer_finds_both_roots_of_a_double_dip_in_one_step,
    dip_near_step_end_both_zeros_found,
    zero_at_a_representable_time_is_reported_exactly,
    curved_sliding_is_independent_of_absolute_time,
    nan_side_field_is_a_typed_error_not_a_graze,
    nan_plus_side_field_is_a_typed_error,
    nan_sliding_field_is_a_typed_error,
    nan_switching_guard_is_a_typed_error,
    sliding_surface_turning_repelling_is_detected_at_pi_over_2,
    sliding_surface_turning_repelling_stay_on_side_leaves_at_pi_over_2,
    graze_loop_on_a_fast_guard_at_large_t_is_impossible,
    misdeclared_affine_gradient_is_an_invalid_guard_at_start,
    time_dependent_guard_declared_affine_is_invalid,
    false_independent_declaration_is_invalid,
    out_of_range_mode_index_is_a_typed_error_not_a_panic,
    bang_bang_energy_has_no_drift_over_1e6_events,
    bang_bang_energy_has_no_drift_at_amplitude_1_to_t_1e6,
    nonlinear_guard_declared_affine_is_caught,
    restart_with_the_state_at_zero_does_not_underflow,
    observer_with_the_state_at_zero_does_not_underflow,
    extreme_scales_do_not_take_zero_length_steps,
    sixty_contacts_sticking_at_nearly_one_instant_are_not_chattering,
    guard_identically_zero_on_an_interval_is_located_where_it_leaves_zero,
}

//! Detection: every sign change of a guard is found, whatever the step —
//! double dips and close pairs inside one step (affine and not), ties of
//! distinct guards one ulp apart, extreme guard scales, shifted time origins,
//! and short excursions under `guard_resolution`. Each test derives its
//! exact answer in closed form (comment) and asserts it with a tolerance
//! that follows from the method and the tolerances.
//!
//! Two property searches (issue 15), with the conventions of
//! `properties.rs` (its `config`: fixed seed, no persistence files, small
//! default counts; `PROPTEST_CASES` for a deep search, e.g.
//! `PROPTEST_CASES=100000 cargo test --release --test it detection::affine_pairs`):
//! `affine_pairs_filtered_by_direction_are_searched` (64 cases) and
//! `guard_resolution_finds_every_excursion_of_a_long_step` (32).

use std::f64::consts::PI;

use crate::common::{solve, solve_stiff};
use filippov::{EventKind, Guard, Method, Mode, Model, Options};
use filippov_problems::Oscillator;
use nalgebra::{Const, SVector};
use proptest::prelude::*;

use crate::common::*;

/// scipy #9228: `y' = 3t² + 12t − 4`, y(−8) = −120, so y = (t+6)(t+2)(t−2)
/// exactly; observer guard `y` declared affine. Roots −6, −2, 2.
/// DP5 at rtol 1e-3 takes one step from −4.889 to 4.0 across −2 and 2.
fn affine_observer_finds_both_roots_of_a_double_dip_in_one_step(method: Method) {
    let model = Closure::<1>::new(|t, _x, _m, dx| dx[0] = 3.0 * t * t + 12.0 * t - 4.0)
        .with_guards(vec![Guard::observer("y").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let opts = Options::default().rtol(1e-3).atol(1e-6);
    {
        let sol = solve_stiff(&model, method, (-8.0, 4.0), v1(-120.0), &opts).unwrap();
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
        let r = solve_stiff(&model, method, (0.0, 10.0), v1(0.0), opts);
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
        let sol = solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &Options::default()).unwrap();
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

/// An oscillator and an observer guard that is positive only on a short
/// interval around each maximum of x: both zeros fall inside one step.
struct PeakWatch {
    level: f64,
    affine: bool,
}

impl Model for PeakWatch {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, m: &Mode, dx: &mut SVector<f64, 2>) {
        Oscillator { omega: 1.0 }.rhs(t, x, m, dx)
    }
    fn guards(&self) -> filippov::Guards {
        let g = Guard::observer("peak");
        [if self.affine { g.affine(vec![(0, 1.0)]) } else { g }].into_iter().collect()
    }
    fn guard(&self, _i: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        if self.affine { x[0] - self.level } else { x[0] * x[0] * x[0] - self.level.powi(3) }
    }
}

#[test]
fn double_crossing_inside_one_step_is_found_twice() {
    // x = cos t is above 0.9995 for |t − 2πj| < acos(0.9995) ≈ 0.0316
    let level: f64 = 0.9995;
    let half = level.acos();
    for affine in [true, false] {
        // loose enough that a step spans the whole interval above the level
        for (method, rtol) in [(Method::Dop853, 1e-8), (Method::Dopri5, 1e-5)] {
            let opts = Options::default().rtol(rtol).atol(rtol);
            let sol = solve(
                PeakWatch { level, affine },
                method,
                (0.5, 20.0),
                SVector::from([0.5f64.cos(), -0.5f64.sin()]),
                &opts,
            )
            .unwrap();
            let ev: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
            let max_step = sol.t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
            println!("affine {affine} {method:?}: events {ev:?}, max step {max_step:.3}, stats {:?}", sol.stats);
            // maxima at 2π, 4π, 6π inside (0.5, 20)
            assert_eq!(ev.len(), 6, "affine {affine} {method:?}");
            for j in 0..3 {
                let c = 2.0 * std::f64::consts::PI * (j + 1) as f64;
                // the guard's slope at the zeros is sin(half) ≈ 0.03: a global
                // state error of a few rtol moves a zero by ~rtol/0.03
                let tol = 10.0 * rtol / half.sin();
                assert!((ev[2 * j] - (c - half)).abs() < tol);
                assert!((ev[2 * j + 1] - (c + half)).abs() < tol);
            }
            // and the interval was indeed shorter than a step
            assert!(max_step > 4.0 * half, "steps too short to test a double crossing");
            assert!(sol.events.iter().all(|e| e.kind == EventKind::Observer));
        }
    }
}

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
    let sol = ok!(solve_stiff(&model, method, (0.0, t_end), v2(1.0, 0.0), &o), (method, omega));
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
        let sol = ok!(solve_stiff(&model, method, (0.0, t_end), v2(1.0, 0.0), &o), method);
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
    let sol = ok!(solve_stiff(&model, method, (0.0, t_end), v2(1.0, 0.0), &o), method);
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
    let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &opts()), method);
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
    let sol = ok!(solve_stiff(&model, method, (0.0, 3.0), v1(0.0), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?}");
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    for e in &ev {
        assert!(ulps(e.0, 1.0) <= 5, "{method:?}: {e:?}");
    }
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
    let sol = ok!(solve_stiff(&model, method, (0.0, 100.0), v1(0.0), &opts()), method);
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
        let kind = g.kind();
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0)
            .with_guards(vec![g], |_, t, _, _| 1e-14 - (t - 50.0).powi(2));
        let what = format!("{kind:?} {method:?}");
        let sol = ok!(solve_stiff(&model, method, (0.0, 100.0), v1(0.0), &opts()), what);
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
    let sol = ok!(solve_stiff(&model, method, (0.0, 100.0), v1(2500.0), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?}");
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    assert!((ev[0].0 - (50.0 - 1e-4)).abs() < 1e-7 && (ev[1].0 - (50.0 + 1e-4)).abs() < 1e-7, "{method:?}: {ev:?}");
}

/// Affine observer `c·x − c/2` for c = 1e-300 and 1e300 on x' = 1: the
/// zero is at t = 0.5 whatever c (guard scale must not matter), never an
/// InvalidGuard for a correct declaration.
fn affine_guard_extreme_coefficients(method: Method) {
    for c in [1e-300, 1e300, 1e-150, 1e150] {
        let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
            .with_guards(vec![Guard::observer("c").affine(vec![(0, c)])], move |_, _, x, _| c * x[0] - c * 0.5);
        let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts()), format!("c = {c:e} {method:?}"));
        let ev = evs(&sol.events);
        println!("c = {c:e} {method:?}: {ev:?}");
        assert_eq!(ev.len(), 1, "c = {c:e} {method:?}: {ev:?}");
        assert!((ev[0].0 - 0.5).abs() < 1e-14, "c = {c:e} {method:?}: {ev:?}");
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
    let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v1(1e8), &opts()), method);
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?}");
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert!((ev[0].0 - 1.0).abs() < 3e-5, "{method:?}: {ev:?}");
}

/// x' = sgn(sin(t − t0 − 0.5)) on [t0, t0 + 10] for t0 = 0 and 1e9: zeros at
/// t0 + 0.5 + kπ (k = 0..2 ⇒ 4 zeros: 0.5, 3.64, 6.78, 9.92), x(end) =
/// −0.5 + π − π + π − (10 − 0.5 − 3π) = 4π − 10. At 1e9, ulp = 1.2e-7: times
/// to 1e-6, x to 1e-5. The guard's rate is its own t-derivative: it must not
/// be lost to `t + δ == t`.
fn time_guard_crossings_at_1e9(method: Method) {
    for t0 in [0.0, 1e9] {
        let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
            .with_guards(vec![Guard::switching("s")], move |_, t, _, _| (t - t0 - 0.5).sin());
        let sol = ok!(solve_stiff(&model, method, (t0, t0 + 10.0), v1(0.0), &opts()), format!("t0 = {t0} {method:?}"));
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

/// The same guard exactly zero at t0 = 1e9 (sin instead of cos): x' =
/// sgn(sin(500 (t − t0))) with chatter_span(0) (so the chattering rule is
/// out of the way): 159 crossings kπ/500, k = 1..159. (The zero at t0 is
/// the difference from the cos case in `progress`.)
fn fast_switching_zero_at_t0_1e9(method: Method) {
    let t0 = 1e9;
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("s")], move |_, t, _, _| (500.0 * (t - t0)).sin());
    let sol = ok!(solve_stiff(&model, method, (t0, t0 + 1.0), v1(0.0), &opts().chatter_span(0.0)), method);
    let n = sol.events.iter().filter(|e| e.t > t0).count();
    println!("{method:?}: {n} events");
    assert_eq!(n, 159, "{method:?}");
}

/// Smooth model x' = 0 (steps as long as the span); observer guard with a
/// narrow excursion: h = exp(−((t − 0.5)/1e-3)²) − 0.5 > 0 on
/// |t − 0.5| < 1e-3·√ln 2 = 8.326e-4 (length 1.67e-3). With
/// guard_resolution(1e-3) this excursion (longer than 1e-3) must be found:
/// two observer events at 0.5 ∓ 8.326e-4 (to 1e-12).
fn guard_resolution_finds_a_narrow_smooth_excursion(method: Method) {
    let half = 1e-3 * 2f64.ln().sqrt();
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0)
        .with_guards(vec![Guard::observer("bump")], |_, t, _, _| (-((t - 0.5) / 1e-3).powi(2)).exp() - 0.5);
    let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts().guard_resolution(1e-3)), method);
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
    let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts().guard_resolution(1e-4)), method);
    let (_, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x(1) = {}", x[0]);
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    assert!((ev[0].0 - 0.4995).abs() < 1e-12 && (ev[1].0 - 0.5005).abs() < 1e-12, "{method:?}: {ev:?}");
    assert!((x[0] + 0.998).abs() < 1e-11, "{method:?}: x(1) = {}", x[0]);
}

per_method! {
    sin50t_all_159_crossings_default_options,
    sin50t_all_159_crossings_max_step_0_1,
    dip_near_step_end_both_zeros_found,
    oscillator_ladder_loose,
    oscillator_ladder_tight,
    double_crossing_within_one_step,
    double_crossing_loose,
    nonaffine_close_pair_in_a_long_step,
    nonaffine_close_pair_kink_and_switching,
    large_state_small_crossing,
    time_guard_crossings_at_1e9,
    fast_switching_zero_at_t0_1e9,
    guard_resolution_finds_a_narrow_smooth_excursion,
    guard_resolution_finds_a_pulse_discontinuous_in_t,
}

// (event times to a few ulp on motion these methods integrate to rounding:
// not Rodas5P, see `per_method_ulp!`)
per_method_ulp! {
    affine_observer_finds_both_roots_of_a_double_dip_in_one_step,
    two_switching_guards_one_ulp_apart,
    two_observers_one_ulp_apart,
    affine_observer_close_pair,
    affine_guard_extreme_coefficients,
}

/// Issue 15.1, the model: x' = 2(t − a) − gap, x(0) = off + a(a + gap), so
/// x = off + (t − a)(t − a − gap) exactly: guard `x − off` (declared
/// affine) falls through zero at a and rises back at b = a + gap, a dip of
/// depth gap²/4 between.
fn affine_pair_model(guard: Guard, off: f64, a: f64, gap: f64) -> (Closure<1>, SVector<f64, 1>) {
    let model = Closure::<1>::new(move |t, _x, _m, dx| dx[0] = 2.0 * (t - a) - gap)
        .with_guards(vec![guard.affine(vec![(0, 1.0)])], move |_, _, x, _| x[0] - off);
    (model, v1(off + a * (a + gap)))
}

/// Issue 15.1: a direction filter that rejects the first zero of an affine
/// pair must not skip the search for the second. The pairs: zeros at 0.3
/// and 0.3 + 1e-7 on a state of size 0.09 (dip 2.5e-15), and 1e-4 apart on
/// a state of size 1e6 (dip 2.5e-9, ~20 ulp of 1e6). Terminal `Rising`
/// stops at b (it ran on to t = 2), observers log exactly the zeros of
/// their direction (a `Rising` observer logged nothing, `Any` only a).
///
/// Tolerance: DP5 and DOP853 integrate x' = 2(t − a) − gap exactly and
/// their interpolants reproduce the quadratic, so x is exact up to
/// rounding, a few ulp of |x| per step (≤ dip/2 for both pairs: 90 ulp of
/// 0.09, 10 ulp of 1e6). A perturbation δ ≤ dip/2 moves the zeros of
/// (t − a)(t − b) + δ by at most (gap/2)(1 − √½) < 0.15·gap. Ros4 is not
/// exact on the quadratic (its error, bounded by the tolerance, exceeds
/// the first dip): skipped, as in `affine_observer_close_pair`.
fn direction_filtered_affine_pair_both_zeros_searched(method: Method) {
    use filippov::Direction::{Any, Falling, Rising};
    if method == Method::Ros4 {
        return;
    }
    for (off, a, gap) in [(0.0, 0.3, 1e-7), (1e6, 0.3, 1e-4)] {
        let b = a + gap;
        let tol = 0.15 * gap;
        let cases = [
            (Guard::terminal("x").direction(Rising), vec![b], EventKind::Terminal),
            (Guard::terminal("x").direction(Falling), vec![a], EventKind::Terminal),
            (Guard::observer("x").direction(Rising), vec![b], EventKind::Observer),
            (Guard::observer("x").direction(Falling), vec![a], EventKind::Observer),
            (Guard::observer("x").direction(Any), vec![a, b], EventKind::Observer),
        ];
        for (guard, zeros, kind) in cases {
            let what = format!("{method:?} off {off} gap {gap:e} {kind:?} {:?}", guard.get_direction());
            let (model, x0) = affine_pair_model(guard, off, a, gap);
            let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), x0, &opts()), what);
            let ev = evs(&sol.events);
            println!("{what}: {ev:?}");
            assert_eq!(ev.len(), zeros.len(), "{what}: zeros {zeros:?}, got {ev:?}");
            for (e, z) in ev.iter().zip(&zeros) {
                assert_eq!(e.2, kind, "{what}: {ev:?}");
                assert!((e.0 - z).abs() <= tol, "{what}: zero {z} found at {} (tol {tol:e})", e.0);
            }
            let t_last = sol.last().unwrap().0;
            let t_stop = if kind == EventKind::Terminal { ev[0].0 } else { 2.0 };
            assert_eq!(t_last, t_stop, "{what}: the run ended at {t_last}");
        }
    }
}

/// Issue 15.2, the model: x' = 0 (or x' = sgn for a switching guard), and
/// a guard of t alone, −1 on the closed intervals `neg`, +1 elsewhere.
fn negative_on(guard: Guard, neg: Vec<(f64, f64)>) -> Closure<1> {
    let switching = guard.kind() == filippov::GuardKind::Switching;
    Closure::<1>::new(move |_t, _x, m, dx| dx[0] = if switching { m.sgn_at(0) } else { 0.0 }).with_guards(
        vec![guard],
        move |_, t, _, _| if neg.iter().any(|&(l, r)| (l..=r).contains(&t)) { -1.0 } else { 1.0 },
    )
}

/// Issue 15.2: x' = 0, first_step(1e9), guard_resolution(0.01), an observer
/// negative on [0.10, 0.25] and [2.8, 3.6]: every excursion (all longer
/// than 0.01) is found. On [0, 10] (one step of 10, 1e3 pieces of the
/// resolution) all four zeros: the search lost the guard after the first
/// (the bracket's values ±1 across the jump were read as rounding noise,
/// so the search never resumed). On [0, 1e9] (one step of 1e9: 1e11 pieces,
/// past `MAX_RESOLUTION_SAMPLES`) the four zeros and then
/// `GuardResolutionExceeded` at the time up to which the guard was
/// resolved (the depth limit 2⁻³⁰ used to clear pieces of 0.93 and miss
/// [0.10, 0.25] silently). The bracket closes on each jump to 4 ulp of θ:
/// 4ε·h in time, 1e-12 on [0, 10]; on the step of 1e9 to 4ε·t ≤ 8 ulp of
/// t, plus one ulp for t = θ·h: 10 ulp.
fn guard_resolution_is_not_cut_short_on_a_huge_step(method: Method) {
    let zeros = [0.10, 0.25, 2.8, 3.6];
    let neg = vec![(0.10, 0.25), (2.8, 3.6)];
    let o = Options::default().first_step(1e9).guard_resolution(0.01);
    let model = negative_on(Guard::observer("neg"), neg.clone());
    let sol = ok!(solve_stiff(&model, method, (0.0, 10.0), v1(0.0), &o), method);
    let ev = evs(&sol.events);
    println!("{method:?} [0, 10]: {ev:?}, {} steps", sol.stats.steps);
    assert_eq!(ev.len(), 4, "{method:?}: {ev:?}");
    for (e, z) in ev.iter().zip(zeros) {
        assert!((e.0 - z).abs() < 1e-12, "{method:?}: zero {z} found at {}", e.0);
    }
    let inc = run_error(solve_stiff(&model, method, (0.0, 1e9), v1(0.0), &o));
    let ev = evs(&inc.solution.events);
    println!("{method:?} [0, 1e9]: {} after {ev:?}", inc.error);
    let filippov::RunError::GuardResolutionExceeded { t, resolution, step, .. } = inc.error else {
        panic!("{method:?}: GuardResolutionExceeded expected, got {}", inc.error);
    };
    assert_eq!((resolution, step), (0.01, 1e9), "{method:?}");
    assert!((3.6..1e9).contains(&t), "{method:?}: resolved up to {t}");
    assert_eq!(ev.len(), 4, "{method:?}: {ev:?}");
    for (e, z) in ev.iter().zip(zeros) {
        assert!((e.0 - z).abs() <= 10.0 * ulp(z), "{method:?}: zero {z} found at {}", e.0);
    }
}

per_method! {
    direction_filtered_affine_pair_both_zeros_searched,
    guard_resolution_is_not_cut_short_on_a_huge_step,
}

/// A searched case of [`affine_pairs_filtered_by_direction_are_searched`].
#[derive(Debug, Clone)]
struct PairCase {
    method: Method,
    terminal: bool,
    direction: filippov::Direction,
    /// the guard is `sign·(x − off)`: a dip (+1) or a bump (−1)
    sign: f64,
    off: f64,
    t0: f64,
    a: f64,
    gap: f64,
}

/// The rounding of x near the pair (see the property): 16 ulp of |x| and
/// 4 ulp of t per unit of time.
fn pair_rounding(off: f64, t0: f64) -> f64 {
    16.0 * f64::EPSILON * (off.abs() + 1.0) + 4.0 * 2.0 * ulp(t0 + 2.0)
}

fn pair_cases() -> impl Strategy<Value = PairCase> {
    use filippov::Direction::{Any, Falling, Rising};
    let offs =
        prop_oneof![Just(0.0), (0.0f64..6.0).prop_map(|e| 10f64.powf(e)), (0.0f64..6.0).prop_map(|e| -10f64.powf(e))];
    let t0s = prop_oneof![Just(0.0), (0.0f64..4.0).prop_map(|e| 10f64.powf(e))];
    (
        prop::sample::select(vec![Method::Dopri5, Method::Dop853]),
        any::<bool>(),
        prop::sample::select(vec![Rising, Falling, Any]),
        prop::sample::select(vec![1.0, -1.0]),
        offs,
        t0s,
        0.1f64..1.4,
        0.0f64..1.0,
    )
        .prop_map(|(method, terminal, direction, sign, off, t0, a, u)| {
            // gap log-uniform from the smallest resolvable one to 1e-2
            let gap_min = (8.0 * pair_rounding(off, t0)).sqrt();
            let gap = gap_min * (1e-2 / gap_min).powf(u);
            PairCase { method, terminal, direction, sign, off, t0, a, gap }
        })
}

proptest! {
    #![proptest_config(crate::properties::config(64))]

    /// Issue 15.1, the class: an affine guard `sign·(x − off)` with
    /// x = off + (t − t0 − a)(t − t0 − a − gap) (x' = 2(t − t0 − a) − gap),
    /// a pair of zeros gap apart at a random place in a step of any length
    /// (the field is exact for DP5 and DOP853, so steps grow large and the
    /// pair often falls inside one), a dip or a bump, a random direction,
    /// terminal or observer, on states up to ±1e6 and time origins t0 up to
    /// 1e4, on [t0, t0 + 1.5]. Every zero whose direction the guard watches
    /// is reported (the first only, and the run stops there, for a terminal
    /// guard), at its time to the tolerance below.
    ///
    /// Resolvable pairs only: x is exact up to rounding, E = 16 ulp of
    /// |x| (the sum of a few steps and the interpolant), plus 4 ulp of t per
    /// unit of time (the stage times' rounding, integrated over the span);
    /// the gap is drawn log-uniform in [√(8E), 1e-2], so the dip gap²/4 is
    /// at least 2E. A perturbation δ ≤ E moves the zeros of (t − a)(t − b) + δ
    /// by at most gap/2 − √(gap²/4 − E); plus 4 ulp of t for the bracket.
    /// Ros4 is not run: its error is bounded by the tolerance only, far
    /// above most dips. Default 64 cases; deep: `PROPTEST_CASES`.
    #[test]
    fn affine_pairs_filtered_by_direction_are_searched(c in pair_cases()) {
        crate::properties::trace(&c);
        let (a, b) = (c.t0 + c.a, c.t0 + c.a + c.gap);
        let guard = if c.terminal { Guard::terminal("pair") } else { Guard::observer("pair") }.direction(c.direction);
        let (off, gap, sign, shift) = (c.off, c.gap, c.sign, c.a + c.t0);
        let model = Closure::<1>::new(move |t, _x, _m, dx| dx[0] = 2.0 * (t - shift) - gap)
            .with_guards(vec![guard.affine(vec![(0, sign)])], move |_, _, x, _| sign * (x[0] - off));
        let x0 = off + (c.t0 - a) * (c.t0 - b);
        // the dip falls at a, rises at b; a bump the other way round
        let rising_at = |z: f64| (z == b) == (sign > 0.0);
        let watched: Vec<f64> = [a, b]
            .into_iter()
            .filter(|&z| match c.direction {
                filippov::Direction::Rising => rising_at(z),
                filippov::Direction::Falling => !rising_at(z),
                _ => true,
            })
            .take(if c.terminal { 1 } else { 2 })
            .collect();
        let e = pair_rounding(off, c.t0);
        let tol = gap / 2.0 - (gap * gap / 4.0 - e).sqrt() + 4.0 * ulp(b);
        let r = solve_stiff(&model, c.method, (c.t0, c.t0 + 1.5), v1(x0), &opts());
        let sol = match r {
            Ok(s) => s,
            Err(filippov::SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(filippov::SolveError::Run(inc)) => return Err(TestCaseError::fail(format!("{}", inc.error))),
        };
        let got = evs(&sol.events);
        prop_assert_eq!(got.len(), watched.len(), "zeros {:?} watched {:?}, got {:?}", (a, b), watched, got);
        for (g, z) in got.iter().zip(&watched) {
            prop_assert!((g.0 - z).abs() <= tol, "zero {} found at {} (tol {:e})", z, g.0, tol);
        }
        if c.terminal {
            prop_assert_eq!(sol.last().unwrap().0, got[0].0);
        }
    }
}

/// A searched case of [`guard_resolution_finds_every_excursion_of_a_long_step`].
#[derive(Debug, Clone)]
struct ExcursionCase {
    method: Method,
    switching: bool,
    direction: filippov::Direction,
    t0: f64,
    span: f64,
    resolution: f64,
    /// the negative intervals, relative to t0
    neg: Vec<(f64, f64)>,
}

fn excursion_cases() -> impl Strategy<Value = ExcursionCase> {
    use filippov::Direction::{Any, Falling, Rising};
    (
        prop::sample::select(METHODS.to_vec()),
        any::<bool>(),
        prop::sample::select(vec![Rising, Falling, Any]),
        prop_oneof![Just(0.0), (0.0f64..6.0).prop_map(|e| 10f64.powf(e))],
        1.0f64..10.0,
        -3.0f64..-1.0,
        prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), 1..=4),
    )
        .prop_map(|(method, switching, direction, t0, span, log_res, raw)| {
            let resolution = 10f64.powf(log_res);
            // intervals and the gaps between them each 1.01Δ to 21Δ long,
            // laid out from a random start, cut at the span
            let mut neg = Vec::new();
            let mut t = 0.05 * span;
            for (g, w) in raw {
                let l = t + resolution * (1.01 + 20.0 * g);
                let r = l + resolution * (1.01 + 20.0 * w);
                if r > 0.95 * span {
                    break;
                }
                neg.push((l, r));
                t = r;
            }
            ExcursionCase { method, switching, direction, t0, span, resolution, neg }
        })
}

proptest! {
    #![proptest_config(crate::properties::config(32))]

    /// Issue 15.2, the class: `guard_resolution(Δ)` (Δ log-uniform in
    /// [1e-3, 1e-1]) on one step as long as the span (x' = 0 or x' = sgn,
    /// exact for every method, and `first_step(1e9)`), a guard of t alone,
    /// −1 on 1 to 4 random intervals and +1 elsewhere, every interval and
    /// every gap between them longer than Δ (each is an excursion to the
    /// other side), time origins t0 up to 1e6, observer (random direction)
    /// or switching. Every interval end is found (observers: those of their
    /// direction), each to the bracket's 4 ulp of θ (≤ 4ε·span in time) plus
    /// 2 ulp of t. Spans up to 10 need at most 6·10/1e-3 samples, inside
    /// `MAX_RESOLUTION_SAMPLES`. Default 32 cases; deep: `PROPTEST_CASES`.
    #[test]
    fn guard_resolution_finds_every_excursion_of_a_long_step(c in excursion_cases()) {
        crate::properties::trace(&c);
        prop_assume!(!c.neg.is_empty());
        let neg: Vec<(f64, f64)> = c.neg.iter().map(|&(l, r)| (c.t0 + l, c.t0 + r)).collect();
        let guard = if c.switching { Guard::switching("neg") } else { Guard::observer("neg").direction(c.direction) };
        let model = negative_on(guard, neg.clone());
        let falling = c.switching || c.direction != filippov::Direction::Rising;
        let rising = c.switching || c.direction != filippov::Direction::Falling;
        let mut zeros = Vec::new();
        for &(l, r) in &neg {
            if falling {
                zeros.push(l);
            }
            if rising {
                zeros.push(r);
            }
        }
        let o = Options::default().first_step(1e9).guard_resolution(c.resolution);
        let t_end = c.t0 + c.span;
        let sol = match solve_stiff(&model, c.method, (c.t0, t_end), v1(0.0), &o) {
            Ok(s) => s,
            Err(filippov::SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(filippov::SolveError::Run(inc)) => return Err(TestCaseError::fail(format!("{}", inc.error))),
        };
        let got = evs(&sol.events);
        prop_assert_eq!(got.len(), zeros.len(), "zeros {:?}, got {:?}", zeros, got);
        let tol = 4.0 * f64::EPSILON * c.span + 2.0 * ulp(t_end);
        for (g, z) in got.iter().zip(&zeros) {
            prop_assert!((g.0 - z).abs() <= tol, "zero {} found at {} (tol {:e})", z, g.0, tol);
        }
    }
}

/// Issue 18: the far-guard shortcut of the Hermite enclosure (a piece whose
/// cubic Hermite model stays above the band's depth is cleared without the
/// Bernstein basis change) must not clear a guard that is far from its
/// surface at both ends of a step and dips through it inside. x' = 0 with
/// `first_step(20)`: one step over [0, 20] (zero error, accepted at once).
/// Observers `(t − c)² − r²` (g⁗ = 0) and `((t − c)² − r²)((t − c)² + 1)`
/// (g⁗ = 24, constant: the enclosure is exact), c = 13.3, r = 0.05: at the
/// step's ends 176.9 and 44.9 (quadratic), ~3e4 and ~2e3 (quartic), against
/// a dip of depth r² = 2.5e-3. The zeros c ± r are brackets of a guard
/// evaluated exactly in t: to 4ε of the step (1.8e-14), so 1e-12.
/// The third, `1 − 24 s²(1 − s)²` with s = t/20, is 1 with slope 0 at both
/// ends of the step: its cubic Hermite model is the constant 1, whose
/// Bernstein coefficients are all far above zero; only the midpoint's
/// discrepancy (1.5) sees the dip (zeros where s(1 − s) = 1/√24,
/// s = (1 ± √(1 − 4/√24))/2, t = 5.716 and 14.284), so a shortcut that
/// ignored the band's depth would clear it.
#[test]
fn far_at_both_ends_dip_inside_one_step_is_found() {
    let (c, r) = (13.3, 0.05);
    let quad = move |t: f64| (t - c) * (t - c) - r * r;
    let flat = |t: f64| {
        let s = t / 20.0;
        1.0 - 24.0 * s * s * (1.0 - s) * (1.0 - s)
    };
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0).with_guards(
        vec![Guard::observer("quadratic"), Guard::observer("quartic"), Guard::observer("flat_ends")],
        move |i, t, _, _| match i {
            0 => quad(t),
            1 => quad(t) * ((t - c) * (t - c) + 1.0),
            _ => flat(t),
        },
    );
    let root = (1.0 - 4.0 / 24f64.sqrt()).sqrt();
    let flat_zeros = [10.0 * (1.0 - root), 10.0 * (1.0 + root)];
    for method in [Method::Dopri5, Method::Dop853, Method::Rk4, Method::Ros4] {
        let o = if method == Method::Rk4 {
            Options::default().fixed_step(20.0)
        } else {
            Options::default().first_step(20.0)
        };
        let sol = ok!(solve_stiff(&model, method, (0.0, 20.0), v1(0.0), &o), method);
        let ev = evs(&sol.events);
        println!("{method:?}: {ev:?}, steps {}", sol.stats.steps);
        assert_eq!(sol.stats.steps, 1, "{method:?}: one step over the dip");
        for g in 0..3 {
            let z: Vec<f64> = ev.iter().filter(|e| e.1 == g).map(|e| e.0).collect();
            let exact = if g < 2 { [c - r, c + r] } else { flat_zeros };
            assert_eq!(z.len(), 2, "{method:?}: guard {g}: {ev:?}");
            assert!((z[0] - exact[0]).abs() < 1e-12 && (z[1] - exact[1]).abs() < 1e-12, "{method:?}: guard {g}: {z:?}");
        }
    }
}

/// `WorkedModel` with a count of the model's guard and gradient calls per
/// guard; `gradients: false` hides the model's `guard_gradient` (the
/// saturation kinks' analytic `u'(t)`), so the engine differences them.
struct CountingLesson {
    inner: filippov_problems::WorkedModel,
    guard_calls: [std::cell::Cell<usize>; 3],
    gradient_calls: [std::cell::Cell<usize>; 3],
    gradients: bool,
}

impl CountingLesson {
    fn slot(&self, id: filippov::GuardId) -> usize {
        [self.inner.slip(), self.inner.sat_hi(), self.inner.sat_lo()].iter().position(|&g| g == id).unwrap()
    }
}

impl Model for CountingLesson {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        self.inner.rhs(t, x, mode, dx);
    }
    fn guards(&self) -> filippov::Guards {
        self.inner.guards()
    }
    fn guard(&self, id: filippov::GuardId, t: f64, x: &SVector<f64, 2>, mode: &Mode) -> f64 {
        let c = &self.guard_calls[self.slot(id)];
        c.set(c.get() + 1);
        self.inner.guard(id, t, x, mode)
    }
    fn guard_gradient(
        &self,
        id: filippov::GuardId,
        t: f64,
        x: &SVector<f64, 2>,
        mode: &Mode,
        grad: &mut SVector<f64, 2>,
    ) -> Option<f64> {
        if !self.gradients {
            return None;
        }
        let r = self.inner.guard_gradient(id, t, x, mode, grad);
        if r.is_some() {
            let c = &self.gradient_calls[self.slot(id)];
            c.set(c.get() + 1);
        }
        r
    }
}

/// Issue 18: a guard that cannot reach its surface within a step costs O(1)
/// evaluations per step to rule out. The ideal lesson (`WorkedModel`, DP5,
/// x0 = (0.4, 0) on [0, 20], 12 events) never activates its saturation
/// kinks `u(t) = ±umax` (|u| ≤ 1.39 < 1.5), so every evaluation of them is
/// the cost of ruling them out.
///
/// What a step costs each kink (the Hermite enclosure, docs/guarantees.md):
/// its value at the step's end, its rate there (the start's value and rate
/// are the previous step's end), and one midpoint sample; the certificate
/// of a far piece is decided without subdividing. So with the model's
/// analytic rate 3 evaluations (2 guard calls and a gradient); by central
/// differences 4 (the value, two for the difference, the midpoint). Above
/// that: each restart (12 events and the start) re-evaluates the value and
/// rate (2 or 3), a long stuck step (x' = 0 over up to 1.5 s, where the
/// fourth derivative of u makes the midpoint discrepancy large) is halved
/// once or twice (3 samples per halving), and by central differences the
/// rate's half-width climbs from the shortest component time scale (x' = 0
/// at a restart, or near it) where the components' time scales differ by
/// more than 8× (2 samples per rung; a slip phase's start and end, where
/// x' is small). Bounds: with the gradient 3 per step and 4 per restart
/// (measured excess 2.4–3.6 per restart), without it 6 per step (measured
/// 5.3–5.5: the rung count is bounded by log₈ of the ratio of the
/// components' time scales, not by the tolerance), at three tolerances:
/// the cost per step does not grow as the steps shrink.
/// Both counts also check `Stats::guard_evals`, which is every call of the
/// model's guard and every gradient it gave.
#[test]
fn far_saturation_kinks_cost_o1_per_step() {
    for gradients in [true, false] {
        for rtol in [1e-6, 1e-8, 1e-10] {
            let m = CountingLesson {
                inner: filippov_problems::WorkedModel::default(),
                guard_calls: Default::default(),
                gradient_calls: Default::default(),
                gradients,
            };
            let o = Options::default().rtol(rtol).atol(rtol * 1e-2);
            let sol = ok!(solve(&m, Method::Dopri5, (0.0, 20.0), v2(0.4, 0.0), &o), rtol);
            let steps = sol.stats.steps as f64;
            let total: usize = (0..3).map(|k| m.guard_calls[k].get() + m.gradient_calls[k].get()).sum();
            assert_eq!(sol.stats.guard_evals, total, "gradients {gradients}, rtol {rtol}: Stats counts every call");
            assert_eq!(sol.events.len(), 12, "gradients {gradients}, rtol {rtol}");
            let restarts = sol.events.len() as f64 + 1.0;
            let bound = if gradients { 3.0 * steps + 4.0 * restarts } else { 6.0 * steps };
            for k in [1, 2] {
                let evaluations = (m.guard_calls[k].get() + m.gradient_calls[k].get()) as f64;
                println!(
                    "gradients {gradients}, rtol {rtol:e}: kink {k}: {evaluations} evaluations, {:.3} per step",
                    evaluations / steps
                );
                assert!(evaluations <= bound, "gradients {gradients}, rtol {rtol}: kink {k}: {evaluations} > {bound}");
                // the analytic rate replaces the differences: no guard call
                // for a rate, one gradient per step and restart
                if gradients {
                    assert!(m.gradient_calls[k].get() as f64 <= steps + 13.0);
                }
            }
        }
    }
}

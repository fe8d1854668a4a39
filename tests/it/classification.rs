//! Classification of a zero on a switching surface from the side rates:
//! crossing, graze, start on the surface, repelling surfaces (error or
//! `StayOnSide`), an observer and a switching guard at the same instant.

use std::f64::consts::PI;

use crate::common::{solve, solve_stiff};
use filippov::{EventKind, Guard, Method, Mode, Model, Options, Repelling, RunError, SolveError};
use nalgebra::{Const, DVector, Dyn, SVector};

use crate::common::*;

/// Starting exactly on a switching surface whose two side fields both point
/// to `+`: x' = 1 + 0.5 sgn(x), x(0) = 0 ⇒ rates 0.5 (−) and 1.5 (+): the
/// motion leaves into `+` at once: x(t) = 1.5 t exactly, x(1) = 1.5.
/// (Starting with `−` and staying there would give 0.5.)
fn start_on_surface_both_fields_pointing_plus(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    println!("{method:?}: {:?} x(1) = {}", evs(&sol.events), x[0]);
    assert!((x[0] - 1.5).abs() < 1e-12, "{method:?}: x(1) = {} vs 1.5", x[0]);
}

/// Non-affine guard depending on t only, exactly zero at t0: x' = sgn(h),
/// h = sin(t). The guard's rate at t0 is cos 0 = 1 in both modes: it leaves
/// into `+`. Crossings at π, 2π, 3π on [0, 10]; x(10) = π − π + π − (10 − 3π)
/// = 4π − 10. Times to ~1e-12, x(10) to 1e-10.
fn nonaffine_time_guard_zero_at_t0(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("sin")], |_, t, _, _| t.sin());
    let sol = ok!(solve_stiff(&model, method, (0.0, 10.0), v1(0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev: Vec<_> = evs(&sol.events).into_iter().filter(|e| e.0 > 0.0).collect();
    println!("{method:?}: {:?} x(10) = {}", evs(&sol.events), x[0]);
    assert_eq!(ev.len(), 3, "{method:?}: {ev:?}");
    for (k, e) in ev.iter().enumerate() {
        assert!((e.0 - (k + 1) as f64 * PI).abs() < 1e-11, "{method:?}: {e:?}");
    }
    assert!((x[0] - (4.0 * PI - 10.0)).abs() < 1e-10, "{method:?}: x(10) = {} vs {}", x[0], 4.0 * PI - 10.0);
}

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
            let sol = ok!(solve_stiff(&model, method, (0.0, 2.0), v2(x0, 1.0), &opts()), what);
            println!("{what}: stats {:?}", sol.stats);
            // never a loop at the tangency: at most the two zeros of an excursion
            assert!(sol.events.len() <= 2, "{what}: {:?}", evs(&sol.events));
            let (_, x) = sol.last().unwrap();
            let ev = evs(&sol.events);
            println!("{what}: {ev:?} x(2) = {:?}", x.as_slice());
            let s = (2.0 * (x0 + 0.5)).sqrt();
            if eps == 0.0 {
                assert!(ev.iter().all(|e| !e.2.begins_sliding()), "{what}: {ev:?}");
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
        let sol =
            ok!(solve_stiff(&model, Method::Rk4, (0.0, 2.0), v2(x0, 1.0), &Options::default().fixed_step(0.1)), eps);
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
    let a = ok!(solve_stiff(&base, method, (0.0, 4.0), v1(0.0), &opts()), method);
    let b = ok!(solve_stiff(&with, method, (0.0, 4.0), v1(0.0), &opts()), method);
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

/// Repelling from the start: x' = sgn(x) with x(0) = 0 exactly (both side
/// fields point away). Default policy ⇒ RepellingSurface at t0 = 0;
/// StayOnSide ⇒ some side, |x(1)| = 1.
fn repelling_at_t0(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    match solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts()) {
        Ok(sol) => panic!("{method:?}: Ok {:?} x = {}", evs(&sol.events), sol.last().unwrap().1[0]),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(
                matches!(inc.error, RunError::RepellingSurface { t, guard, .. } if guard.index() == 0 && t == 0.0),
                "{method:?}: {:?}",
                inc.error
            );
        }
    }
    let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts().repelling(Repelling::StayOnSide)), method);
    let (_, x) = sol.last().unwrap();
    println!("{method:?} stay: {:?} x(1) = {}", evs(&sol.events), x[0]);
    assert!((x[0].abs() - 1.0).abs() < 1e-12, "{method:?}: x(1) = {}", x[0]);
}

/// StayOnSide must not alter a plain crossing: x' = 0.5 + sgn(x)·(t − 1),
/// x(0) = −1. On `−`: x' = 1.5 − t, x = −1 + 1.5t − t²/2, zero at t = 1 where
/// both side rates are 0.5 > 0: a crossing into `+`, where x' = t − 0.5:
/// x(3) = ∫₁³ (t − 0.5) dt = 4 − 1 = 3 (polynomial: 1e-9).
fn stay_on_side_does_not_alter_a_crossing(method: Method) {
    let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = 0.5 + m.sgn_at(0) * (t - 1.0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let sol = ok!(solve_stiff(&model, method, (0.0, 3.0), v1(-1.0), &opts().repelling(Repelling::StayOnSide)), method);
    let (_, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x(3) = {}", x[0]);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert_eq!(ev[0].2, EventKind::Cross);
    assert!((ev[0].0 - 1.0).abs() < 1e-9, "{method:?}: {ev:?}");
    assert!((x[0] - 3.0).abs() < 1e-9, "{method:?}: x(3) = {}", x[0]);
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
        let r = solve_stiff(&model, method, (1000.0, 1000.1), v1(0.0), &opts().max_step(1e-4));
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

/// x' = sgn(x): both sides flee the surface x = 0.
struct Repeller;

impl Model for Repeller {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = m.sgn_at(0);
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::switching("x").affine(vec![(0, 1.0)])].into_iter().collect()
    }
    fn guard(&self, _i: filippov::GuardId, _t: f64, x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        x[0]
    }
}

#[test]
fn repelling_surface_is_an_error_by_default() {
    let r = solve(Repeller, Method::Dopri5, (0.0, 1.0), SVector::from([0.0]), &Options::default());
    assert!(
        matches!(r.unwrap_err().into_incomplete().expect("a run error").error, RunError::RepellingSurface { t, guard, .. } if guard.index() == 0 && t == 0.0)
    );
    let sol = solve(
        Repeller,
        Method::Dopri5,
        (0.0, 1.0),
        SVector::from([0.0]),
        &Options::default().repelling(Repelling::StayOnSide),
    )
    .unwrap();
    let (_, x) = sol.last().unwrap();
    assert!((x[0] - 1.0).abs() < 1e-12);
}

per_method! {
    start_on_surface_both_fields_pointing_plus,
    nonaffine_time_guard_zero_at_t0,
    repelling_at_t0,
    stay_on_side_does_not_alter_a_crossing,
    graze_loop_on_a_fast_guard_at_large_t_is_impossible,
}

// (event times to a few ulp on motion these methods integrate to rounding:
// not Rodas5P, see `per_method_ulp!`)
per_method_ulp! {
    graze_and_near_graze,
    observer_and_switching_at_the_same_instant,
}

/// Two guards with `Model::guard_gradient`; the second writes only the
/// nonzero entry of `grad`. x0' = 1, x1' = −1 − 0.5 sgn(h_b), h_a = x1 + 10
/// (gradient (0, 1), never zero), h_b = x0 − 0.5 (gradient written as
/// `grad[0] = 1` only). The true rate of h_b is 1 on both sides: a
/// transversal crossing at t = 0.5, x1(1) = −0.25 − 0.75 = −1. With the
/// first guard's `grad[1] = 1` left in the buffer the rates read 0.5 and
/// −0.5: a `slide_begin` instead.
struct SparseGradients {
    guards: filippov::Guards,
    a: filippov::GuardId,
    b: filippov::GuardId,
}

impl SparseGradients {
    fn new() -> Self {
        let mut guards = filippov::Guards::new();
        let a = guards.add(Guard::switching("a"));
        let b = guards.add(Guard::switching("b"));
        SparseGradients { guards, a, b }
    }
}

impl Model for SparseGradients {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 2>, m: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = 1.0;
        dx[1] = -1.0 - 0.5 * m.sgn(self.b) + 0.0 * m.sgn(self.a);
    }
    fn guards(&self) -> filippov::Guards {
        self.guards.clone()
    }
    fn guard(&self, id: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        if id == self.a { x[1] + 10.0 } else { x[0] - 0.5 }
    }
    fn guard_gradient(
        &self,
        id: filippov::GuardId,
        _t: f64,
        _x: &SVector<f64, 2>,
        _m: &Mode,
        grad: &mut SVector<f64, 2>,
    ) -> Option<f64> {
        if id == self.a {
            grad[0] = 0.0;
            grad[1] = 1.0;
        } else {
            grad[0] = 1.0; // grad[1] left as the engine hands it: zero
        }
        Some(0.0)
    }
}

fn sparse_guard_gradient_is_not_mixed_with_another_guards(method: Method) {
    let model = SparseGradients::new();
    let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), SVector::from([0.0, 0.0]), &tight()), method);
    let events = evs(&sol.events);
    println!("{method:?}: {events:?}");
    assert_eq!(events.len(), 1, "{method:?}: {events:?}");
    let (t, guard, kind) = events[0];
    assert_eq!((guard, kind), (1, EventKind::Cross), "{method:?}: {events:?}");
    assert!((t - 0.5).abs() < 1e-12, "{method:?}: t = {t}");
    let (_, x) = sol.last().unwrap();
    assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] + 1.0).abs() < 1e-12, "{method:?}: x(1) = {x:?} vs (1, -1)");
}

per_method! { sparse_guard_gradient_is_not_mixed_with_another_guards }

/// A motion that starts on its sliding surface comes from neither side:
/// its `slide_begin` at t0 is logged from `Plus` into `Sliding` (the rule
/// of `Event::side_before`). x_i' = −sgn(x_i) for `k` surfaces, all at 0:
/// k records at t0, each `+ → s`, and the state stays at 0.
fn start_on_a_sliding_surface_is_logged_from_plus(method: Method) {
    for k in 1..=3 {
        let guards = (0..k).map(|i| Guard::switching(format!("s{i}")).affine(vec![(i, 1.0)])).collect();
        let model = Closure::<3>::new(move |_t, _x, m, dx| {
            for i in 0..3 {
                dx[i] = if i < k { -m.sgn_at(i) } else { 0.0 };
            }
        })
        .with_guards(guards, |i, _, x, _| x[i]);
        let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), SVector::from([0.0; 3]), &opts()), method);
        assert_eq!(sol.events.len(), k, "{method:?} k {k}: {:?}", evs(&sol.events));
        for (i, e) in sol.events.iter().enumerate() {
            assert_eq!(
                (e.t, e.guard.index(), e.kind, e.side_before, e.side_after),
                (0.0, i, EventKind::SlideBegin, filippov::Side::Plus, filippov::Side::Sliding),
                "{method:?} k {k}"
            );
        }
        let (_, x) = sol.last().unwrap();
        assert!(x.amax() < 1e-12, "{method:?} k {k}: {x:?}");
    }
}

per_method! { start_on_a_sliding_surface_is_logged_from_plus }

/// Item 5's class (issue 15): guards whose `guard_gradient` writes only
/// its nonzero entries, in random orders and supports. "Far" guards read
/// the mode-driven components `x3..x5` (offset 1e3: never zero on the
/// span); "crossing" guards read only the clock components `x0..x2`,
/// whose field `v` is the same on both sides, so each crosses once,
/// transversally, at `t_i = b_i / (c_i·v)` exactly. The mode-driven
/// components move with the crossing guards' signs (weights 1–5): a
/// gradient that kept another guard's entries there would give a crossing
/// guard different rates on its two sides (a slide or a graze instead of
/// a crossing, or a shifted time).
#[derive(Debug, Clone)]
struct SparseCase {
    /// Per guard: (support with coefficients, offset); far guards first
    /// in the list, the declaration order shuffled by `order`.
    guards: Vec<(Vec<(usize, f64)>, f64)>,
    crossing: Vec<bool>,
    v: [f64; 3],
    /// weights[i][j]: the drive of mode component 3 + j by guard i's sign
    weights: Vec<[f64; 3]>,
    times: Vec<f64>,
}

struct SparseModel {
    case: SparseCase,
    decl: filippov::Guards,
    ids: Vec<filippov::GuardId>,
}

impl Model for SparseModel {
    // six states at run time (a dimension the other tests do not use: a
    // `Const<6>` would link four more engine copies into the test binary)
    type N = Dyn;
    fn dim(&self) -> Dyn {
        Dyn(6)
    }
    fn rhs(&self, _t: f64, _x: &DVector<f64>, m: &Mode, dx: &mut DVector<f64>) {
        for j in 0..3 {
            dx[j] = self.case.v[j];
            dx[3 + j] = 0.0;
        }
        for (i, w) in self.case.weights.iter().enumerate() {
            let s = m.sgn(self.ids[i]);
            for j in 0..3 {
                dx[3 + j] += w[j] * s;
            }
        }
    }
    fn guards(&self) -> filippov::Guards {
        self.decl.clone()
    }
    fn guard(&self, id: filippov::GuardId, _t: f64, x: &DVector<f64>, _m: &Mode) -> f64 {
        let i = self.ids.iter().position(|&g| g == id).unwrap_or(usize::MAX);
        self.case.guards.get(i).map_or(f64::NAN, |(c, b)| c.iter().map(|&(j, cj)| cj * x[j]).sum::<f64>() - b)
    }
    fn guard_gradient(
        &self,
        id: filippov::GuardId,
        _t: f64,
        _x: &DVector<f64>,
        _m: &Mode,
        grad: &mut DVector<f64>,
    ) -> Option<f64> {
        let i = self.ids.iter().position(|&g| g == id)?;
        for &(j, cj) in &self.case.guards[i].0 {
            grad[j] = cj; // only the nonzero entries
        }
        Some(0.0)
    }
}

/// `v` reordered by `idx`.
fn pick<T: Copy>(idx: &[usize], v: &[T]) -> Vec<T> {
    idx.iter().map(|&i| v[i]).collect()
}

fn sparse_case() -> impl proptest::strategy::Strategy<Value = SparseCase> {
    use proptest::prelude::*;
    let coef = prop_oneof![-5.0..-0.5f64, 0.5..5.0f64];
    let support = |lo: usize| proptest::sample::subsequence(vec![lo, lo + 1, lo + 2], 1..=3);
    (
        proptest::collection::vec((support(3), proptest::collection::vec(coef.clone(), 3)), 1..=3),
        proptest::collection::vec((support(0), proptest::collection::vec(coef.clone(), 3), 0.1..0.9f64), 1..=3),
        [
            prop_oneof![-2.0..-0.5f64, 0.5..2.0f64],
            prop_oneof![-2.0..-0.5f64, 0.5..2.0f64],
            prop_oneof![-2.0..-0.5f64, 0.5..2.0f64],
        ],
        proptest::collection::vec([1.0..5.0f64, -5.0..-1.0f64, 1.0..5.0f64], 6),
        any::<u64>(),
    )
        .prop_filter_map("transversal, separated crossings", |(far, cross, v, w, seed)| {
            let mut guards = Vec::new();
            let mut crossing = Vec::new();
            let mut times = Vec::new();
            for (s, c) in far {
                guards.push((s.iter().zip(&c).map(|(&j, &cj)| (j, cj)).collect::<Vec<_>>(), -1e3));
                crossing.push(false);
                times.push(f64::NAN);
            }
            for (s, c, t) in cross {
                let g: Vec<(usize, f64)> = s.iter().zip(&c).map(|(&j, &cj)| (j, cj)).collect();
                let rate: f64 = g.iter().map(|&(j, cj)| cj * v[j]).sum();
                if rate.abs() < 0.2 {
                    return None;
                }
                guards.push((g, t * rate));
                crossing.push(true);
                times.push(t);
            }
            let mut ts: Vec<f64> = times.iter().copied().filter(|t| t.is_finite()).collect();
            ts.sort_by(f64::total_cmp);
            if ts.windows(2).any(|p| p[1] - p[0] < 0.02) {
                return None;
            }
            // shuffle the declaration order (a gradient inherits from the
            // guard evaluated before it)
            let mut idx: Vec<usize> = (0..guards.len()).collect();
            let mut s = seed;
            for i in (1..idx.len()).rev() {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                idx.swap(i, (s >> 33) as usize % (i + 1));
            }
            let weights = idx.iter().map(|&i| w[i]).collect();
            Some(SparseCase {
                guards: idx.iter().map(|&i| guards[i].clone()).collect(),
                crossing: pick(&idx, &crossing),
                v,
                weights,
                times: pick(&idx, &times),
            })
        })
}

proptest::proptest! {
    #![proptest_config(crate::properties::config(64))]

    #[test]
    fn sparse_guard_gradients_never_inherit_another_guards_entries(
        case in sparse_case(),
        method in proptest::prop_oneof![proptest::strategy::Just(Method::Dopri5), proptest::strategy::Just(Method::Dop853), proptest::strategy::Just(Method::Ros4)],
    ) {
        crate::properties::trace(&(&case, method));
        let mut decl = filippov::Guards::new();
        let ids = (0..case.guards.len()).map(|i| decl.add(Guard::switching(format!("g{i}")))).collect();
        let model = SparseModel { case: case.clone(), decl, ids };
        let sol = solve_stiff(&model, method, (0.0, 1.0), DVector::zeros(6), &tight());
        let sol = sol.map_err(|e| proptest::test_runner::TestCaseError::fail(format!("{e}")))?;
        for (i, (&crosses, &t)) in case.crossing.iter().zip(&case.times).enumerate() {
            let got: Vec<(f64, EventKind)> = sol.events.iter().filter(|e| e.guard.index() == i).map(|e| (e.t, e.kind)).collect();
            if crosses {
                proptest::prop_assert_eq!(got.len(), 1, "guard {}: {:?}", i, got);
                proptest::prop_assert_eq!(got[0].1, EventKind::Cross, "guard {}: {:?}", i, got);
                proptest::prop_assert!((got[0].0 - t).abs() < 1e-9, "guard {}: t = {} vs {}", i, got[0].0, t);
            } else {
                proptest::prop_assert!(got.is_empty(), "far guard {}: {:?}", i, got);
            }
        }
    }
}

//! Filippov sliding: entering and leaving a surface (codimension 1 and 2),
//! moving and curved surfaces at any time origin, huge guard scales, a
//! surface turning repelling while sliding.
//!
//! Two property searches (proptest, fixed seed, the conventions of
//! `properties.rs`; default case counts below, deep with e.g.
//! `PROPTEST_CASES=2000 cargo test --release --test it sliding::`):
//! `rates_ignore_unread_huge_components` (24 cases) and
//! `degenerate_attractivity_instants_follow_the_one_sided_limit` (32).

use std::f64::consts::PI;

use crate::common::{solve, solve_stiff};
use filippov::{EventKind, Guard, Method, Mode, Model, Repelling, RunError, Side, SolveError};
use filippov_problems::{FrictionChain, SlidingModeController};
use nalgebra::{DVector, SVector};

use crate::common::*;

#[test]
fn sliding_mode_controller_reaches_then_decays_exponentially() {
    let model = SlidingModeController::new(1.0, 1.0);
    let x10 = 1.0;
    let t_r = model.reaching_time(x10);
    for method in [Method::Dop853, Method::Dopri5] {
        let opts = tight().dense_output(true);
        let sol = solve(&model, method, (0.0, 8.0), SVector::from([x10, 0.0]), &opts).unwrap();
        println!(
            "{method:?}: events {:?}, stats {:?}",
            sol.events.iter().map(|e| (e.t, e.kind)).collect::<Vec<_>>(),
            sol.stats
        );
        assert_eq!(sol.events.len(), 1, "one event: the surface is reached once");
        let e = &sol.events[0];
        assert_eq!(e.kind, EventKind::SlideBegin);
        assert!((e.t - t_r).abs() < 1e-10, "reaching time {} vs {t_r}", e.t);
        // on the surface: x1 = x1(t_r)·exp(−c (t − t_r)), x2 = −c x1
        let x1r = x10 - 0.5 * model.k * t_r * t_r;
        let mut worst: f64 = 0.0;
        for i in 0..=100 {
            let t = t_r + (8.0 - t_r) * i as f64 / 100.0;
            let x = sol.eval(t).unwrap();
            let exact = x1r * (-model.c * (t - t_r)).exp();
            worst = worst.max((x[0] - exact).abs());
            assert!((x[1] + model.c * x[0]).abs() < 1e-13, "drift off the surface at t = {t}");
        }
        println!("  max error on the surface: {worst:.3e}");
        assert!(worst < 1e-10);
        // before reaching: the parabola
        let x = sol.eval(0.5 * t_r).unwrap();
        assert!((x[0] - (x10 - 0.5 * (0.5 * t_r).powi(2))).abs() < 1e-12);
    }
}

/// The chain with the general (dense) multiplier solve: same model, guards
/// not declared independent.
struct Dense(FrictionChain);

impl Model for Dense {
    type N = nalgebra::Dyn;
    fn dim(&self) -> nalgebra::Dyn {
        self.0.dim()
    }
    fn rhs(&self, t: f64, x: &DVector<f64>, m: &Mode, dx: &mut DVector<f64>) {
        self.0.rhs(t, x, m, dx)
    }
    fn guards(&self) -> filippov::Guards {
        // the same declaration (the chain's handles stay valid), edited
        let mut g = self.0.guards();
        for i in 0..self.0.n() {
            g[self.0.slip(i)] = g[self.0.slip(i)].clone().independent_if(false);
        }
        g
    }
    fn guard(&self, i: filippov::GuardId, t: f64, x: &DVector<f64>, m: &Mode) -> f64 {
        self.0.guard(i, t, x, m)
    }
}

#[test]
fn two_contacts_stick_and_slip_at_the_same_instant() {
    // Two identical blocks, same start: the coupling spring stays unstressed
    // and each block follows the one-block belt cycle; both surfaces stick
    // and release together (codimension 2). Checked with the diagonal
    // (independent) and the general k×k multiplier solve.
    let chain = FrictionChain::new(2, 1.0, 1.0, 3.0, 0.5, 1.0, 0.2);
    let x0 = DVector::from_vec(vec![0.0, 0.2, 0.0, 0.2]);
    let fast = solve(&chain, Method::Dop853, (0.0, 30.0), x0.clone(), &tight()).unwrap();
    let dense = solve(Dense(chain), Method::Dop853, (0.0, 30.0), x0, &tight()).unwrap();
    assert!(dense.stats.rhs_evals > fast.stats.rhs_evals, "the general solve costs k + 1 evaluations");
    for sol in [fast, dense] {
        check_codim2_cycle(&sol);
    }
}

fn check_codim2_cycle(sol: &filippov::Solution<nalgebra::Dyn>) {
    let pi = std::f64::consts::PI;
    let t_slip = 2.0 * (pi - (0.5f64 / 0.2).atan());
    let t_stick = 2.0 * 0.5 / 0.2;
    let period = t_slip + t_stick;
    // events come in simultaneous pairs, one per block
    let ev: Vec<_> = sol.events.iter().filter(|e| e.t > 0.0).collect();
    assert!(ev.len() >= 8);
    for pair in ev.chunks(2) {
        assert_eq!(pair.len(), 2);
        assert_eq!(pair[0].t, pair[1].t, "both contacts at one instant");
        assert_ne!(pair[0].guard.index(), pair[1].guard.index());
        assert_eq!(pair[0].kind, pair[1].kind);
    }
    for (j, pair) in ev.chunks(2).enumerate() {
        let c = (j / 2) as f64;
        let t_exact = if j % 2 == 0 { 5.0 + c * period } else { 5.0 + c * period + t_slip };
        assert!((pair[0].t - t_exact).abs() < 1e-9, "pair {j}: {} vs {t_exact}", pair[0].t);
        // both blocks slip (mode "--") or both stick ("ss")
        let expected = if j % 2 == 0 { Side::Minus } else { Side::Sliding };
        assert_eq!((pair[0].side_after, pair[1].side_after), (expected, expected));
    }
}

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
            let r = solve_stiff(&model, method, (t0, t0 + 10.0), SVector::from([1.0, 0.0]), &opts());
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

/// `x' = −cos(t)·sgn(x)`, x0 = 0.5: x = 0.5 − sin t reaches 0 at t = π/6
/// (slope −cos(π/6) = −0.87). Side rates ẋ± = ∓cos t: attractive while
/// cos t > 0, both repelling for t > π/2. Default Repelling::Error ⇒
/// RepellingSurface at t = π/2 (the rates are functions of t: 1e-9).
fn sliding_surface_turning_repelling_is_detected_at_pi_over_2(method: Method) {
    let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = -t.cos() * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = solve_stiff(&model, method, (0.0, 3.0), v1(0.5), &opts());
        let inc = match r {
            Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => inc,
        };
        println!("{method:?}: {} after events {:?}", inc.error, evs(&inc.solution.events));
        assert!(
            matches!(inc.error, RunError::RepellingSurface { t, guard, .. } if guard.index() == 0 && (t - PI / 2.0).abs() < 1e-9),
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
        let opts = opts().repelling(Repelling::StayOnSide);
        let sol = solve_stiff(&model, method, (0.0, 3.0), v1(0.5), &opts).unwrap();
        let ev = evs(&sol.events);
        let (_, x) = sol.last().unwrap();
        println!("{method:?}: {ev:?}, x(3) = {}", x[0]);
        assert!(ev.len() >= 2, "{method:?}: {ev:?}");
        assert_eq!(ev[0].2, EventKind::SlideBegin);
        assert!((ev[1].0 - PI / 2.0).abs() < 1e-9, "{method:?}: leaves at {} vs π/2", ev[1].0);
        assert!((x[0] - (1.0 - 3f64.sin())).abs() < 1e-8, "{method:?}: x(3) = {} vs {}", x[0], 1.0 - 3f64.sin());
    }
}

/// Starting exactly on an attracting surface: x' = −sgn(x), x(0) = 0 ⇒
/// Filippov sliding from t0: x ≡ 0 (λ = 0), one SlideBegin at t0.
fn start_on_attracting_surface_slides(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = -m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?}: {ev:?} x(1) = {}", x[0]);
    assert!(x[0].abs() < 1e-14, "{method:?}: x(1) = {}", x[0]);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert_eq!(ev[0], (0.0, 0, EventKind::SlideBegin), "{method:?}");
}

/// Switching surface with c = 1e300: x' = 1 − 2·[+ side], h = 1e300·(x − 0.5):
/// from x = 0, x reaches 0.5 at 0.5, then rates +1 (−) and −1 (+): slides.
/// x(1) = 0.5 to 1e-12, one SlideBegin at 0.5.
fn affine_switching_guard_huge_coefficient_slides(method: Method) {
    for c in [1e300, 1e-300] {
        let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = -m.sgn_at(0))
            .with_guards(vec![Guard::switching("c").affine(vec![(0, c)])], move |_, _, x, _| c * x[0] - c * 0.5);
        let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts()), format!("c = {c:e} {method:?}"));
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("c = {c:e} {method:?}: {ev:?} x(1) = {}", x[0]);
        assert_eq!(ev.len(), 1, "c = {c:e} {method:?}: {ev:?}");
        assert_eq!(ev[0].2, EventKind::SlideBegin, "c = {c:e} {method:?}");
        assert!((ev[0].0 - 0.5).abs() < 1e-12, "c = {c:e} {method:?}: {ev:?}");
        assert!((x[0] - 0.5).abs() < 1e-12, "c = {c:e} {method:?}: x(1) = {}", x[0]);
    }
}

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
        let sol = ok!(solve_stiff(&model, method, (0.0, 5.0), v2(0.5, 1.0), &opts()), what);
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
        let sol = ok!(solve_stiff(&model, method, (t0, t0 + 10.0), v1(0.5), &opts()), what);
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("{what}: {ev:?} x = {} vs {}", x[0], 10f64.sin());
        assert_eq!(ev.len(), 1, "{what}: {ev:?}");
        assert_eq!(ev[0].2, EventKind::SlideBegin, "{what}");
        assert!((ev[0].0 - t0 - tr).abs() < 1e-6, "{what}: {ev:?} vs {}", t0 + tr);
        assert!((x[0] - 10f64.sin()).abs() < 1e-6, "{what}: x = {} vs {}", x[0], 10f64.sin());
    }
}

/// Issue 15 item 3: the curved sliding problem with a third, uncoupled
/// state `z' = 0`, z0 = Z, that the guard never reads: the same events and
/// x(10) as without it (closed form, 1e-8 as in
/// `curved_sliding_is_independent_of_absolute_time`), for Z up to 1e12.
/// Before the fix the difference step grew with ‖x‖: Z = 1e6 gave
/// x(10) = −3.13 instead of 7.27e-5.
fn curved_sliding_ignores_an_unread_huge_component(method: Method) {
    let model = Closure::<3>::new(|_t, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0);
        dx[2] = 0.0;
    })
    .with_guards(vec![Guard::switching("s")], |_, _, x, _| x[0] + x[1] + 0.2 * x[1] * x[1] * x[1]);
    let (tr, exact) = curved_sliding_exact(10.0);
    for z in [0.0, 1e3, 1e6, 1e9, 1e12] {
        let what = format!("{method:?} z0 = {z:e}");
        let sol = ok!(solve_stiff(&model, method, (0.0, 10.0), SVector::from([1.0, 0.0, z]), &opts()), what);
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("{what}: {ev:?} x(10) = {:?} vs {exact:?}", x.as_slice());
        assert_eq!(ev.len(), 1, "{what}: {ev:?}");
        assert_eq!(ev[0].2, EventKind::SlideBegin, "{what}");
        assert!((ev[0].0 - tr).abs() < 1e-10, "{what}: reaching at {} vs {tr}", ev[0].0);
        assert!(
            (x[0] - exact[0]).abs() < 1e-8 && (x[1] - exact[1]).abs() < 1e-8,
            "{what}: {:?} vs {exact:?}",
            x.as_slice()
        );
        assert_eq!(x[2], z, "{what}: z moved");
    }
}

/// Issue 15 item 9: `x' = −(3 − t)·sgn(x)`, x0 = 0.5. On `+`,
/// x = 0.5 − 3t + t²/2 reaches 0 at t_r = 3 − 2√2; the side rates ∓(3 − t)
/// attract until t = 3, where both side fields vanish exactly (the
/// attractivity 2(3 − t) is zero at a representable instant), and repel
/// after it. The instant is decided by the one-sided limit (repelling just
/// after), so the `Repelling` policy applies: by default
/// `RepellingSurface` at t = 3; with `StayOnSide` a slide end at 3, then
/// x = (t − 3)²/2 on either side (|x(5)| = 2). Before the fix both runs
/// failed with `SingularSliding` at t = 3. Times: the rates are exact
/// (affine guard), the exit is located to 4 ulp: 1e-9; x(5): polynomial, 1e-9.
fn attractivity_exactly_zero_at_a_representable_instant_is_repelling(method: Method) {
    let model = Closure::<1>::new(|t, _x, m, dx| dx[0] = -(3.0 - t) * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let tr = 3.0 - 8f64.sqrt();
    let inc = run_error(solve_stiff(&model, method, (0.0, 5.0), v1(0.5), &opts()));
    println!("{method:?}: {} after {:?}", inc.error, evs(&inc.solution.events));
    assert!(
        matches!(inc.error, RunError::RepellingSurface { t, guard, .. } if guard.index() == 0 && (t - 3.0).abs() < 1e-9),
        "{method:?}: {:?}",
        inc.error
    );
    let ev = evs(&inc.solution.events);
    assert_eq!(ev.len(), 1, "{method:?}: {ev:?}");
    assert!(ev[0].2 == EventKind::SlideBegin && (ev[0].0 - tr).abs() < 1e-9, "{method:?}: {ev:?} vs {tr}");
    let stay = opts().repelling(Repelling::StayOnSide);
    let sol = ok!(solve_stiff(&model, method, (0.0, 5.0), v1(0.5), &stay), method);
    let (_, x) = sol.last().unwrap();
    let ev = evs(&sol.events);
    println!("{method:?} stay: {ev:?} x(5) = {}", x[0]);
    assert_eq!(ev.len(), 2, "{method:?}: {ev:?}");
    assert!(ev[1].2 == EventKind::SlideEnd && (ev[1].0 - 3.0).abs() < 1e-9, "{method:?}: {ev:?}");
    assert!((x[0].abs() - 2.0).abs() < 1e-9, "{method:?}: x(5) = {}", x[0]);
}

per_method! {
    curved_sliding_is_independent_of_absolute_time,
    sliding_surface_turning_repelling_is_detected_at_pi_over_2,
    sliding_surface_turning_repelling_stay_on_side_leaves_at_pi_over_2,
    start_on_attracting_surface_slides,
    affine_switching_guard_huge_coefficient_slides,
    codim2_enter_and_leave,
    sliding_on_a_moving_surface_at_1e9,
    curved_sliding_ignores_an_unread_huge_component,
    attractivity_exactly_zero_at_a_representable_instant_is_repelling,
}

/// A case of `rates_ignore_unread_huge_components`: a guard that reads
/// only some components beside components of random huge magnitude.
#[derive(Debug, Clone)]
struct UnreadCase {
    /// true: stuck on the belt `vb = a·sin(ωt + φ)`; false: the curved surface.
    belt: bool,
    a: f64,
    omega: f64,
    phi: f64,
    /// the unread position (belt) and the unread drifting component
    big: f64,
    z0: f64,
    /// the drift rate of the unread component
    dz: f64,
    method: Method,
}

fn unread_cases() -> impl proptest::strategy::Strategy<Value = UnreadCase> {
    use proptest::prelude::*;
    let mag = || (3.0f64..12.0, any::<bool>()).prop_map(|(e, neg)| if neg { -(10f64.powf(e)) } else { 10f64.powf(e) });
    (any::<bool>(), 0.02f64..0.3, 0.3f64..2.0, 0.0f64..std::f64::consts::TAU, mag(), mag(), -2.0f64..2.0, 0usize..3)
        .prop_map(|(belt, a, omega, phi, big, z0, dz, m)| UnreadCase {
            belt,
            a,
            omega,
            phi,
            big,
            z0,
            dz: 10f64.powf(dz),
            method: METHODS[m],
        })
}

/// A case of `degenerate_attractivity_instants_follow_the_one_sided_limit`:
/// `x' = −s·g(t)·sgn(x)` with `g = c − t` (repelling after c) or
/// `g = (c − t)²` (a touch of zero, attracting on both sides).
#[derive(Debug, Clone)]
struct DegenerateCase {
    repel: bool,
    c: f64,
    s: f64,
    x0: f64,
    /// the touch case ends exactly at c (its last stage is the instant) or
    /// one time unit later
    end_at_c: bool,
    method: Method,
}

fn degenerate_cases() -> impl proptest::strategy::Strategy<Value = DegenerateCase> {
    use proptest::prelude::*;
    (any::<bool>(), 1.0f64..4.0, 0.5f64..4.0, 0.05f64..0.15, any::<bool>(), 0usize..3)
        .prop_map(|(repel, c, s, x0, end_at_c, m)| DegenerateCase { repel, c, s, x0, end_at_c, method: METHODS[m] })
}

proptest::proptest! {
    #![proptest_config(crate::properties::config(24))]

    /// Issue 15 item 3, the class: a guard that reads some components of a
    /// state whose other components have random huge magnitudes (1e3…1e12,
    /// either sign, one of them drifting): the stuck (belt) or sliding
    /// (curved surface) motion is its closed form, independent of them.
    /// Belt: v(5) = a·sin(5ω + φ) to 1e-8 (|vb'| ≤ 0.6 < Fc: stuck from t0,
    /// the only event a slide_begin at t0); curved: the reaching time to
    /// 1e-10 and x(10), v(10) to 1e-8 as in
    /// `curved_sliding_ignores_an_unread_huge_component`.
    #[test]
    fn rates_ignore_unread_huge_components(case in unread_cases()) {
        let UnreadCase { belt, a, omega, phi, big, z0, dz, method } = case.clone();
        let model = Closure::<3>::new(move |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -m.sgn_at(0);
            dx[2] = dz;
        })
        .with_guards(vec![Guard::switching("s")], move |_, t, x, _| {
            if belt { x[1] - a * (omega * t + phi).sin() } else { x[0] + x[1] + 0.2 * x[1] * x[1] * x[1] }
        });
        if belt {
            let x0 = SVector::from([big, a * phi.sin(), z0]);
            let sol = match solve_stiff(&model, method, (0.0, 5.0), x0, &opts()) {
                Ok(s) => s,
                Err(e) => return Err(proptest::test_runner::TestCaseError::fail(format!("{case:?}: {e}"))),
            };
            let (_, x) = sol.last().unwrap();
            let exact = a * (5.0 * omega + phi).sin();
            proptest::prop_assert_eq!(evs(&sol.events), vec![(0.0, 0, EventKind::SlideBegin)], "{:?}", case);
            proptest::prop_assert!((x[1] - exact).abs() < 1e-8, "{:?}: v(5) = {} vs {}", case, x[1], exact);
        } else {
            let (tr, exact) = curved_sliding_exact(10.0);
            let x0 = SVector::from([1.0, 0.0, z0]);
            let sol = match solve_stiff(&model, method, (0.0, 10.0), x0, &opts()) {
                Ok(s) => s,
                Err(e) => return Err(proptest::test_runner::TestCaseError::fail(format!("{case:?}: {e}"))),
            };
            let (_, x) = sol.last().unwrap();
            let ev = evs(&sol.events);
            proptest::prop_assert!(ev.len() == 1 && ev[0].2 == EventKind::SlideBegin, "{:?}: {:?}", case, ev);
            proptest::prop_assert!((ev[0].0 - tr).abs() < 1e-10, "{:?}: reaching at {} vs {}", case, ev[0].0, tr);
            proptest::prop_assert!(
                (x[0] - exact[0]).abs() < 1e-8 && (x[1] - exact[1]).abs() < 1e-8,
                "{:?}: {:?} vs {:?}", case, x.as_slice(), exact
            );
        }
    }
}

proptest::proptest! {
    #![proptest_config(crate::properties::config(32))]

    /// Issue 15 item 9, the class: the attractivity of a sliding surface is
    /// exactly zero at a random representable instant c (both side fields
    /// vanish there). Repelling after c: `RepellingSurface` at c by
    /// default, a slide end at c and |x(c + 1)| = s/2 with `StayOnSide`.
    /// A touch of zero (attracting on both sides): one slide_begin, still
    /// sliding at the end (|x| ≤ 1e-12), whether the run ends exactly at c
    /// or past it. Times to 1e-9 (affine guard, exact rates; the exit is
    /// located to 4 ulp), states to 1e-9 (polynomial phases).
    #[test]
    fn degenerate_attractivity_instants_follow_the_one_sided_limit(case in degenerate_cases()) {
        use proptest::{prop_assert, test_runner::TestCaseError};
        let DegenerateCase { repel, c, s, x0, end_at_c, method } = case.clone();
        let model = Closure::<1>::new(move |t, _x, m, dx| {
            let g = if repel { c - t } else { (c - t) * (c - t) };
            dx[0] = -s * g * m.sgn_at(0);
        })
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
        let fail = |what: String| TestCaseError::fail(format!("{case:?}: {what}"));
        if repel {
            let tr = c - (c * c - 2.0 * x0 / s).sqrt();
            match solve_stiff(&model, method, (0.0, c + 1.0), v1(x0), &opts()) {
                Err(SolveError::Run(inc)) => {
                    let ev = evs(&inc.solution.events);
                    prop_assert!(
                        matches!(inc.error, RunError::RepellingSurface { t, .. } if (t - c).abs() < 1e-9),
                        "{:?}: {:?} after {:?}", case, inc.error, ev
                    );
                    prop_assert!(ev.len() == 1 && (ev[0].0 - tr).abs() < 1e-9, "{:?}: {:?} vs {}", case, ev, tr);
                }
                Err(e) => return Err(fail(format!("{e}"))),
                Ok(sol) => return Err(fail(format!("finished: {:?}", evs(&sol.events)))),
            }
            let stay = opts().repelling(Repelling::StayOnSide);
            let sol = solve_stiff(&model, method, (0.0, c + 1.0), v1(x0), &stay).map_err(|e| fail(format!("{e}")))?;
            let ev = evs(&sol.events);
            let (_, x) = sol.last().unwrap();
            prop_assert!(ev.len() == 2 && ev[1].2 == EventKind::SlideEnd && (ev[1].0 - c).abs() < 1e-9, "{:?}: {:?}", case, ev);
            prop_assert!((x[0].abs() - 0.5 * s).abs() < 1e-9, "{:?}: x = {} vs ±{}", case, x[0], 0.5 * s);
        } else {
            let tr = c - (c * c * c - 3.0 * x0 / s).cbrt();
            let t_end = if end_at_c { c } else { c + 1.0 };
            let sol = solve_stiff(&model, method, (0.0, t_end), v1(x0), &opts()).map_err(|e| fail(format!("{e}")))?;
            let ev = evs(&sol.events);
            let (te, x) = sol.last().unwrap();
            prop_assert!(te == t_end, "{:?}: ended at {}", case, te);
            prop_assert!(ev.len() == 1 && ev[0].2 == EventKind::SlideBegin && (ev[0].0 - tr).abs() < 1e-9, "{:?}: {:?} vs {}", case, ev, tr);
            prop_assert!(x[0].abs() < 1e-12, "{:?}: x = {}", case, x[0]);
        }
    }
}

/// Both side fields vanish on a whole interval (found from outside): `x' =
/// −c(t)·sgn(x)`, c = 1 before t = 2, 0 on [2, 4), 1 after, from x0 = 0.5.
/// The motion reaches the surface at 0.5 and the Filippov solution is
/// unique, x ≡ 0 to the end: on [2, 4) every multiplier gives the same
/// (zero) field, so the run keeps sliding (the midpoint λ = 0 is reported)
/// instead of failing (it ended with a `NonFiniteDerivative` blamed on
/// the model).
fn sliding_continues_where_both_side_fields_vanish(method: Method) {
    let c = |t: f64| if (2.0..4.0).contains(&t) { 0.0 } else { 1.0 };
    let model = Closure::<1>::new(move |t, _x, m, dx| dx[0] = -c(t) * m.sgn_at(0))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let sol = ok!(solve_stiff(&model, method, (0.0, 6.0), v1(0.5), &opts()), method);
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, 6.0);
    assert!(x[0].abs() < 1e-12, "{method:?}: x(6) = {}", x[0]);
    let kinds: Vec<EventKind> = sol.events.iter().map(|e| e.kind).collect();
    assert_eq!(kinds, [EventKind::SlideBegin], "{method:?}: {:?}", evs(&sol.events));
    assert!((sol.events[0].t - 0.5).abs() < 1e-9, "{method:?}: {}", sol.events[0].t);
}

per_method! { sliding_continues_where_both_side_fields_vanish }

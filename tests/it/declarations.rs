//! Guard declarations (`affine`, `independent`) are checked: a misdeclared
//! gradient, a time dependence or a nonlinearity declared affine, a false
//! `independent()` either end the run with `InvalidGuard` or give the true
//! answer — never a silently wrong one. Two property searches (fixed seed,
//! 64 cases by default, `PROPTEST_CASES` for a deep search, as in
//! `properties.rs`): guards declared affine but curved away from t0, and
//! `independent()` surfaces coupled only in part of the state space.

use std::f64::consts::PI;

use crate::common::{solve, solve_stiff};
use filippov::{Guard, Guards, Method, RunError, SetupError, Solution, SolveError, SolveResult};
use nalgebra::{DefaultAllocator, Dim, SVector, allocator::Allocator};
use proptest::prelude::*;

use crate::common::*;

/// The declaration is checked at t0: the run is refused with the setup
/// error `InvalidGuard` naming guard 0, before any step.
fn refused_at_start<N: Dim>(method: Method, r: SolveResult<N>)
where
    DefaultAllocator: Allocator<N>,
{
    match r {
        Ok(sol) => {
            let x_end = sol.last().map(|(_, x)| x.as_slice().to_vec());
            panic!("{method:?}: Ok with events {:?}, x(end) = {x_end:?}", evs(&sol.events))
        }
        Err(SolveError::Setup(e)) => {
            println!("{method:?}: {e}");
            assert!(matches!(e, SetupError::InvalidGuard { guard, .. } if guard.index() == 0), "{method:?}: {e:?}");
        }
        Err(SolveError::Run(inc)) => panic!("{method:?}: the declaration is checked at t0, got {}", inc.error),
    }
}

/// Either the run ends in the run error `InvalidGuard` naming guard 0, or it
/// finishes and `check` holds for its solution (the true answer): never a
/// silently wrong one.
fn invalid_or<N: Dim>(method: Method, r: SolveResult<N>, check: impl FnOnce(Solution<N>))
where
    DefaultAllocator: Allocator<N>,
{
    match r {
        Ok(sol) => check(sol),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!("{method:?}: {:?}", inc.error);
            assert!(
                matches!(inc.error, RunError::InvalidGuard { guard, .. } if guard.index() == 0),
                "{method:?}: {:?}",
                inc.error
            );
        }
    }
}

/// The zero of an increasing `f` in `[lo, hi]`, by 200 bisections (the lower end).
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if f(m) < 0.0 { lo = m } else { hi = m }
    }
    lo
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
    refused_at_start(method, solve_stiff(&model, method, (0.0, 10.0), SVector::from([0.0, 1.0]), &opts()));
}

/// A time-dependent guard declared affine (`d` may not depend on time):
/// h = x − t with x' = 0 ⇒ InvalidGuard (checked at t0 against guard()).
fn time_dependent_guard_declared_affine_is_invalid(method: Method) {
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 0.0)
        .with_guards(vec![Guard::observer("x-t").affine(vec![(0, 1.0)])], |_, t, x, _| x[0] - t);
    refused_at_start(method, solve_stiff(&model, method, (0.0, 2.0), v1(1.0), &opts()));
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
    invalid_or(method, solve_stiff(&model, method, (0.0, 3.0), v1(0.0), &opts()), |sol| {
        panic!("{method:?}: Ok with events {:?}", evs(&sol.events))
    });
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
    // visible at t0 (sgn enters x1' there): a setup error
    refused_at_start(method, solve_stiff(&model, method, (0.0, 2.0), SVector::from([1.0, 0.0]), &opts()));
}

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
    invalid_or(method, solve_stiff(&model, method, (0.0, 1.0), v2(0.0, 0.0), &opts()), |sol| {
        let ev = evs(&sol.events);
        println!("{method:?}: Ok {ev:?}");
        assert!(
            ev.len() == 1 && (ev[0].0 - 1.0 / a).abs() < 1e-9,
            "{method:?}: misdeclared gradient accepted, events {ev:?} (true zero at {})",
            1.0 / a
        );
    });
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
    let root = bisect(f, 0.0, 10.0);
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::observer("td").affine(vec![(0, 1.0)])], move |_, t, x, _| {
            x[0] - 2.0 + 0.5 * (2.0 * PI * t / p).sin()
        });
    invalid_or(method, solve_stiff(&model, method, (0.0, 10.0), v1(0.0), &opts()), |sol| {
        let ev = evs(&sol.events);
        println!("{method:?}: Ok {ev:?}, true zero {root}");
        assert!(ev.len() == 1 && (ev[0].0 - root).abs() < 1e-9, "{method:?}: events {ev:?} vs true zero {root}");
    });
}

/// Same trick for a switching surface: h = x − 2 + 0.5 sin(2πt/3.7) with
/// x' = 1 + 0.5 sgn(h). The located-zero check must catch it (InvalidGuard)
/// or the crossing must be at the true zero of t − 2 + … with rate 0.5 before.
fn time_dependent_affine_switching_guard(method: Method) {
    let p = 3.7;
    let f = move |t: f64| 0.5 * t - 2.0 + 0.5 * (2.0 * PI * t / p).sin();
    let root = bisect(f, 0.0, 10.0);
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn_at(0))
        .with_guards(vec![Guard::switching("td").affine(vec![(0, 1.0)])], move |_, t, x, _| {
            x[0] - 2.0 + 0.5 * (2.0 * PI * t / p).sin()
        });
    invalid_or(method, solve_stiff(&model, method, (0.0, 10.0), v1(0.0), &opts()), |sol| {
        let ev = evs(&sol.events);
        println!("{method:?}: Ok {ev:?}, true first zero {root}");
        assert!(!ev.is_empty() && (ev[0].0 - root).abs() < 1e-9, "{method:?}: events {ev:?} vs true zero {root}");
    });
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
    invalid_or(method, solve_stiff(&model, method, (0.0, 4.0), SVector::from([1.0, 0.0, 0.0]), &opts()), |sol| {
        let (_, x) = sol.last().unwrap();
        println!("{method:?}: Ok {:?} x(4) = {:?}", evs(&sol.events), x.as_slice());
        assert!((x[1] - 5.0).abs() < 1e-8, "{method:?}: x1(4) = {} vs 5 (false independence accepted)", x[1]);
    });
}

/// Issue 15 §6: an `independent()` surface whose coupling appears only in
/// part of the state space. x0' = 0.1 (a clock), x1' = −sgn + 0.5 (slides
/// on x1 = 0 from t = 2 with λ = 0.5), x2' = max(0, x0 − 0.3)·sgn: at the
/// slide's start (x0 = 0.2) the side changes only x1', so the check there
/// passes; from t = 3 (x0 > 0.3) it moves x2 too. True Filippov solution:
/// x2' = λ·(0.1t − 0.3), x2(30) = 0.5·0.1·27²/2 = 18.225. The independent
/// field took x2' from the `−` side (main: Ok with x2(30) = −36.45).
/// Expected: InvalidGuard at the first sliding evaluation past t = 3 (on
/// the step that reaches it), or the true answer.
fn independent_coupled_only_away_from_t0(method: Method) {
    let model = Closure::<3>::new(|_t, x, m, dx| {
        dx[0] = 0.1;
        dx[1] = -m.sgn_at(0) + 0.5;
        dx[2] = (x[0] - 0.3).max(0.0) * m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("x1").affine(vec![(1, 1.0)]).independent()], |_, _, x, _| x[1]);
    let r = solve_stiff(&model, method, (0.0, 30.0), SVector::from([0.0, 1.0, 0.0]), &opts());
    if let Err(SolveError::Run(inc)) = &r {
        let t = inc.error.t();
        assert!((3.0..=30.0).contains(&t), "{method:?}: reported at {t}, the coupling starts at 3");
    }
    invalid_or(method, r, |sol| {
        let (_, x) = sol.last().unwrap();
        println!("{method:?}: Ok {:?} x(30) = {:?}", evs(&sol.events), x.as_slice());
        assert!((x[2] - 18.225).abs() < 1e-8, "{method:?}: x2(30) = {} vs 18.225 (false independence accepted)", x[2]);
    });
}

/// The true guard `1 + x − 3·exp(−((x − 1)/0.01)²)`, declared
/// `affine([(0, 1)])` (its value and gradient at t0 = 0, where the bump is
/// e^-10⁴ = 0: the t0 probes pass), terminal, x' = 1 from x0 = 0.011. Its
/// zeros are x = 1 ± 0.01·√ln 1.5 = 1 ± 0.0064; the declared line 1 + x
/// has none. Fixed steps of 0.02 end at x = 0.011 + 0.02k: 0.991 and 1.011
/// lie either side of the negative stretch, on the bump's flanks (h = 0.66,
/// 1.12), so no step end changes sign and main ran to the end without the
/// terminal event. The per-step check of the declaration sees the flanks
/// (at x = 0.971 the bump is 6.7e-4, against a tolerance of 6e-9):
/// InvalidGuard before t = 0.98, or the run must stop at the true zero.
fn curved_guard_declared_affine_caught_away_from_t0(method: Method) {
    let h = |x: f64| 1.0 + x - 3.0 * (-((x - 1.0) / 0.01).powi(2)).exp();
    let root = bisect(|x| -h(x), 0.95, 1.0) - 0.011;
    let model = Closure::<1>::new(|_t, _x, _m, dx| dx[0] = 1.0)
        .with_guards(vec![Guard::terminal("bump").affine(vec![(0, 1.0)])], move |_, _, x, _| h(x[0]));
    let r = solve_stiff(&model, method, (0.0, 3.0), v1(0.011), &opts().fixed_step(0.02));
    if let Err(SolveError::Run(inc)) = &r {
        assert!(inc.error.t() <= 0.98 + 1e-12, "{method:?}: caught late, at {}", inc.error.t());
    }
    invalid_or(method, r, |sol| {
        println!("{method:?}: Ok, terminated {:?}", sol.terminated);
        let t = sol.terminated.map(|(t, _)| t);
        assert!(t.is_some_and(|t| (t - root).abs() < 1e-9), "{method:?}: terminal zero at t = {root} missed ({t:?})");
    });
}

/// A model whose `guard()` answers for the wrong handle (two affine guards
/// swapped): the affine declarations contradict it, caught before the run.
#[test]
fn swapped_guard_values_contradict_the_affine_declarations() {
    let mut g = Guards::new();
    let a = g.add(Guard::observer("a").affine(vec![(0, 1.0)]));
    let b = g.add(Guard::observer("b").affine(vec![(1, 1.0)]));
    let model = M2::new(
        move || g.clone(),
        |_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        },
        move |id, _t, x, _m| {
            if id == a {
                x[1] - 0.3
            } else if id == b {
                x[0]
            } else {
                f64::NAN
            }
        },
    );
    match solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.7, 0.2]), &opts()) {
        Err(SolveError::Setup(SetupError::InvalidGuard { name, .. })) => assert!(name == "a" || name == "b"),
        Err(SolveError::Run(inc)) => {
            assert!(matches!(inc.error, RunError::InvalidGuard { t, .. } if t.is_finite()), "{:?}", inc.error)
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("a swapped guard went through"),
    }
}

per_method! {
    misdeclared_affine_gradient_is_an_invalid_guard_at_start,
    time_dependent_guard_declared_affine_is_invalid,
    nonlinear_guard_declared_affine_is_caught,
    false_independent_declaration_is_invalid,
    misdeclared_gradient_aligned_with_the_check_direction,
    time_dependent_affine_guard_invisible_to_the_t0_check,
    time_dependent_affine_switching_guard,
    false_independent_invisible_at_t0,
    independent_coupled_only_away_from_t0,
    curved_guard_declared_affine_caught_away_from_t0,
}

/// A guard `x + a + A·exp(−((x − b)/w)²)` declared `affine([(0, 1)])`:
/// straight at t0 (the bump is at least 3w + 0.1 away from x0 = 0), curved
/// where the run goes. `kind` 0: observer, 1: terminal, 2: switching
/// (then x' = 1 + 0.5·sgn, else x' = 1).
#[derive(Debug, Clone)]
struct CurvedCase {
    a: f64,
    amp: f64,
    b: f64,
    w: f64,
    kind: u8,
    method: Method,
}

fn curved_case() -> impl Strategy<Value = CurvedCase> {
    let methods = vec![Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4];
    (0.5f64..5.0, 1e-4f64..2.0, any::<bool>(), 0.01f64..0.3, 0.0f64..2.0, 0u8..3, prop::sample::select(methods))
        .prop_map(|(a, amp, neg, w, gap, kind, method)| CurvedCase {
            a,
            amp: if neg { -amp } else { amp },
            b: 0.1 + 3.0 * w + gap,
            w,
            kind,
            method,
        })
}

/// x0' = r, x1' = −sgn + β (slides on x1 = 0 from t_s = 1/(1 − β), λ = β),
/// x2' = k·max(0, x0 − c)·sgn with c = r·t_s·(1 + u): declared
/// independent, coupled only once x0 > c, after the slide began.
#[derive(Debug, Clone)]
struct CoupledCase {
    r: f64,
    beta: f64,
    u: f64,
    k: f64,
    method: Method,
}

fn coupled_case() -> impl Strategy<Value = CoupledCase> {
    let methods = vec![Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4];
    (0.05f64..0.2, -0.9f64..0.9, 0.1f64..1.0, 0.1f64..10.0, any::<bool>(), prop::sample::select(methods))
        .prop_map(|(r, beta, u, k, neg, method)| CoupledCase { r, beta, u, k: if neg { -k } else { k }, method })
}

proptest! {
    #![proptest_config(crate::properties::config(64))]

    /// Issue 15 §6, searched: a guard declared affine but curved away from
    /// t0, with steps of at most w/4 (so step ends fall inside the bump):
    /// always `InvalidGuard` (at t0 if the probes see the bump's tail, else
    /// on the run, before it is past the bump). Default 64 cases, deeper
    /// with `PROPTEST_CASES` (docs/guarantees.md).
    #[test]
    fn curved_guard_declared_affine_is_an_invalid_guard(c in curved_case()) {
        let CurvedCase { a, amp, b, w, kind, method } = c.clone();
        let h = move |x: f64| x + a + amp * (-((x - b) / w).powi(2)).exp();
        let guard = match kind {
            0 => Guard::observer("curved"),
            1 => Guard::terminal("curved"),
            _ => Guard::switching("curved"),
        }
        .affine(vec![(0, 1.0)]);
        let model = Closure::<1>::new(move |_t, _x, m, dx| dx[0] = if kind == 2 { 1.0 + 0.5 * m.sgn_at(0) } else { 1.0 })
            .with_guards(vec![guard], move |_, _, x, _| h(x[0]));
        let mut o = opts().max_step(w / 4.0);
        if method == Method::Rk4 {
            o = o.fixed_step(w / 4.0);
        }
        // past the bump at the slowest speed (0.5), and then some
        let t_past = (b + 3.0 * w) / 0.5;
        let r = solve_stiff(&model, method, (0.0, t_past + 1.0), v1(0.0), &o);
        match r {
            Err(SolveError::Setup(SetupError::InvalidGuard { .. })) => {}
            Err(SolveError::Run(inc)) => prop_assert!(
                matches!(inc.error, RunError::InvalidGuard { t, .. } if t <= t_past),
                "{:?}: {:?}", c, inc.error
            ),
            Err(e) => prop_assert!(false, "{:?}: {}", c, e),
            Ok(sol) => prop_assert!(false, "{:?}: Ok with events {:?}", c, evs(&sol.events)),
        }
    }

    /// Issue 15 §6, searched: an `independent()` surface coupled only in the
    /// part of the state space the sliding motion reaches after it began
    /// (see `CoupledCase`): always the run error `InvalidGuard`, at or after
    /// the coupling's onset c/r. Default 64 cases.
    #[test]
    fn independent_coupled_away_from_t0_is_an_invalid_guard(c in coupled_case()) {
        let CoupledCase { r, beta, u, k, method } = c.clone();
        let t_s = 1.0 / (1.0 - beta);
        let onset = t_s * (1.0 + u);
        let cx = r * onset;
        let model = Closure::<3>::new(move |_t, x, m, dx| {
            dx[0] = r;
            dx[1] = -m.sgn_at(0) + beta;
            dx[2] = k * (x[0] - cx).max(0.0) * m.sgn_at(0);
        })
        .with_guards(vec![Guard::switching("x1").affine(vec![(1, 1.0)]).independent()], |_, _, x, _| x[1]);
        let mut o = opts();
        if method == Method::Rk4 {
            o = o.fixed_step(0.01);
        }
        let res = solve_stiff(&model, method, (0.0, onset + 2.0), SVector::from([0.0, 1.0, 0.0]), &o);
        match res {
            Err(SolveError::Run(inc)) => prop_assert!(
                matches!(inc.error, RunError::InvalidGuard { t, .. } if t >= onset * (1.0 - 1e-9)),
                "{:?}: {:?}", c, inc.error
            ),
            Err(e) => prop_assert!(false, "{:?}: {}", c, e),
            Ok(sol) => prop_assert!(false, "{:?}: Ok, x(end) = {:?}", c, sol.last().map(|(_, x)| x.as_slice().to_vec())),
        }
    }
}

/// Two surfaces declared `independent()` on one state component (a
/// friction pair declared by hand on the same velocity): the diagonal
/// multiplier solve would be wrong when both slide, so the declaration is
/// refused before any step, naming the second surface.
#[test]
fn independent_surfaces_sharing_a_component_are_refused() {
    let model = Closure::<2>::new(|_t, _x, m, dx| {
        dx[0] = -m.sgn_at(0) - m.sgn_at(1);
        dx[1] = 1.0;
    })
    .with_guards(
        vec![
            Guard::switching("a").affine(vec![(0, 1.0)]).independent(),
            Guard::switching("b").affine(vec![(1, 1.0), (0, -2.0)]).independent(),
        ],
        |i, _, x, _| if i == 0 { x[0] } else { x[1] - 2.0 * x[0] },
    );
    match solve(&model, Method::Dopri5, (0.0, 2.0), SVector::from([1.0, 0.0]), &opts()) {
        Err(SolveError::Setup(SetupError::InvalidGuard { guard, name, reason })) => {
            assert_eq!((guard.index(), name.as_str()), (1, "b"));
            assert!(reason.contains("shares a state component"), "{reason}");
        }
        other => panic!("{:?}", other.map(|s| s.events.len())),
    }
    // on distinct components the same two declarations are accepted
    let model = Closure::<2>::new(|_t, _x, m, dx| {
        dx[0] = -m.sgn_at(0);
        dx[1] = -m.sgn_at(1);
    })
    .with_guards(
        vec![
            Guard::switching("a").affine(vec![(0, 1.0)]).independent(),
            Guard::switching("b").affine(vec![(1, 1.0)]).independent(),
        ],
        |i, _, x, _| x[i],
    );
    let sol = solve(&model, Method::Dopri5, (0.0, 2.0), SVector::from([1.0, 0.5]), &opts()).unwrap();
    assert!(sol.events.len() >= 2);
}

//! Guard declarations (`affine`, `independent`) are checked: a misdeclared
//! gradient, a time dependence or a nonlinearity declared affine, a false
//! `independent()` either end the run with `InvalidGuard` or give the true
//! answer — never a silently wrong one.

use std::f64::consts::PI;

use crate::common::{solve, solve_stiff};
use filippov::{Guard, Guards, Method, RunError, SetupError, Solution, SolveError, SolveResult};
use nalgebra::{DefaultAllocator, Dim, SVector, allocator::Allocator};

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
}

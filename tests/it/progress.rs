//! Progress: a run always ends — Zeno loops at one instant and
//! accumulations are typed errors (`Chattering`, `SingularSliding`),
//! legitimate fast switching is not chattering, `max_events` is enforced,
//! and the starting step and the step floor never stall the run (no
//! zero-length steps, no underflow).

use std::f64::consts::PI;

use crate::common::{solve, solve_stiff};
use filippov::{EventKind, Guard, Method, Mode, Model, Options, RunError, SolveError};
use filippov_problems::{Exponential, Oscillator};
use nalgebra::{Const, SVector};

use crate::common::*;

/// Many observer guards whose zeros are 1e-12 apart around t = 1: events
/// at nearly the same instant, what the chattering guard exists for.
struct Burst;

impl Model for Burst {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
    }
    fn guards(&self) -> filippov::Guards {
        (0..80).map(|i| Guard::observer(format!("g{i}")).affine(vec![(0, 1.0)])).collect()
    }
    fn guard(&self, i: filippov::GuardId, _t: f64, x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        x[0] - 1.0 - i.index() as f64 * 1e-12
    }
}

#[test]
fn distinct_guards_at_nearly_one_instant_are_not_chattering() {
    // 80 different surfaces 1e-12 apart: the normal life of a long chain,
    // not a guard switching back and forth
    let sol = solve(Burst, Method::Dopri5, (0.0, 2.0), SVector::from([0.0]), &Options::default()).unwrap();
    assert_eq!(sol.events.len(), 80);
    assert!(
        sol.events.windows(2).all(|w| w[1].t > w[0].t && w[1].guard.index() == w[0].guard.index() + 1),
        "one guard at a time, in order"
    );
}

/// The twisting controller `x'' = −2 sgn(x) − sgn(x')`: every crossing of
/// x = 0 and of x' = 0 is transversal, and the half-turns shrink
/// geometrically, so the switchings accumulate at a finite time (Zeno).
struct Twisting;

impl Model for Twisting {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, m: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -2.0 * m.sgn_at(0) - m.sgn_at(1);
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::switching("x").affine(vec![(0, 1.0)]), Guard::switching("v").affine(vec![(1, 1.0)])]
            .into_iter()
            .collect()
    }
    fn guard(&self, i: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        x[i.index()]
    }
}

#[test]
fn zeno_accumulation_stops_with_a_typed_error() {
    let r = solve(
        Twisting,
        Method::Dopri5,
        (0.0, 20.0),
        SVector::from([1.0, 0.0]),
        &Options::default().rtol(1e-12).atol(1e-14),
    );
    let inc = r.unwrap_err().into_incomplete().expect("a run error");
    match inc.error {
        RunError::Chattering { t, events, span, .. } => {
            println!("chattering at t = {t}: {events} events within {span:e}");
            // either the shrinking rule (50 events of one guard, each
            // interval shorter than the one before, the newest 1e-9 of the
            // run's second) or the progress rule (a third event at one
            // instant, span 0)
            assert!(events >= filippov::CHATTER_WINDOW || (events >= 3 && span == 0.0), "{events} events in {span}");
            // the accumulation time: each half-turn of x takes a fixed
            // fraction of the one before, the sum is finite and below 20
            assert!(t > 1.0 && t < 20.0);
        }
        ref e => panic!("unexpected {e:?}"),
    }
    // what happened before is kept: the events and the trajectory up to them
    assert!(inc.solution.events.len() > filippov::CHATTER_WINDOW);
    assert!(inc.solution.events.windows(2).all(|w| w[1].t >= w[0].t), "in order");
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
        let sol = ok!(solve_stiff(&model, method, (t0, t0 + 1.0), v1(0.0), &opts()), format!("t0 = {t0} {method:?}"));
        let (_, x) = sol.last().unwrap();
        let n = sol.events.len();
        println!("t0 = {t0} {method:?}: {n} events x = {} vs {exact}", x[0]);
        assert_eq!(n, 159, "t0 = {t0} {method:?}");
        assert!((x[0] - exact).abs() < 2e-4, "t0 = {t0} {method:?}: x = {}", x[0]);
    }
}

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
    let r = solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &opts());
    match r {
        Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!(
                "{method:?}: {:?} events {:?} stats {:?}",
                inc.error,
                evs(&inc.solution.events),
                inc.solution.stats
            );
            // promptly: the loop is cut by the chattering rule (50 events of
            // the guard within chatter_span), not run on
            assert!(inc.solution.events.len() <= 51, "{method:?}: {} events", inc.solution.events.len());
            assert!(
                matches!(inc.error, RunError::Chattering { t, .. } | RunError::SingularSliding { t, .. } if (t - 1.0).abs() < 1e-9),
                "{method:?}: {:?}",
                inc.error
            );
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
    let r = solve_stiff(&model, method, (0.0, 2.0), v1(0.0), &opts());
    match r {
        Ok(sol) => panic!("{method:?}: Ok with events {:?}", evs(&sol.events)),
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            println!(
                "{method:?}: {:?} events {:?} stats {:?}",
                inc.error,
                evs(&inc.solution.events),
                inc.solution.stats
            );
            // promptly: the loop is cut by the chattering rule (50 events of
            // the guard within chatter_span), not run on
            assert!(inc.solution.events.len() <= 51, "{method:?}: {} events", inc.solution.events.len());
            assert!(
                matches!(inc.error, RunError::Chattering { t, .. } if (t - 1.0).abs() < 1e-9),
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
    let r = solve_stiff(&model, method, (0.0, 10.0), v1(0.0), &opts().max_events(10));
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
        let r = solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts());
        if let Err(SolveError::Run(inc)) = r {
            assert!(
                matches!(inc.error, RunError::NonFiniteDerivative { t, .. } if t == 0.0),
                "{method:?}: {}",
                inc.error
            );
            return;
        }
    }
    let sol = ok!(solve_stiff(&model, method, (0.0, 1.0), v1(0.0), &opts()), method);
    let (t, x) = sol.last().unwrap();
    println!("{method:?}: steps {} x({t}) = {}", sol.stats.steps, x[0]);
    assert_eq!(t, 1.0);
    assert!((x[0] / 1e308 - 1.0).abs() < 1e-9, "{method:?}: x(1) = {}", x[0]);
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
    let sol = ok!(solve_stiff(&model, method, (1.0, 2.0), v1(4.4e-16), &opts()), method);
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, 2.0);
    assert!((x[0] - 1.0).abs() < 1e-14, "{method:?}: x(2) = {}", x[0]);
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
    for opts in [Options::default(), opts()] {
        {
            let r = solve_stiff(&model, method, (0.0, 2.0), v1(-0.5), &opts);
            let sol = match r {
                Ok(s) => s,
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => panic!("{method:?} rtol {:?}: {}", opts.get_rtol(), inc.error),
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
        let r = solve_stiff(&model, method, (0.0, 2.0), v1(-100.0), &Options::default());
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
/// `Exponential { lambda: −1e200 }` must return after few steps (at most
/// 10⁴ accepted and rejected) with Ok or a typed error, never with repeated identical times (today:
/// 10⁶ steps of length 0 at t = 0).
fn extreme_scales_do_not_take_zero_length_steps(method: Method) {
    fn check<M: Model<N = nalgebra::Const<D>>, const D: usize>(
        method: Method,
        what: &str,
        model: M,
        x0: SVector<f64, D>,
    ) {
        {
            let r = solve_stiff(&model, method, (0.0, 1.0), x0, &Options::default());
            let (t, stats, outcome) = match &r {
                Ok(s) => (s.t.clone(), s.stats, "Ok".to_string()),
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => (inc.solution.t.clone(), inc.solution.stats, format!("{}", inc.error)),
            };
            let repeated = t.windows(2).filter(|w| w[1] <= w[0]).count();
            println!("{what} {method:?}: {outcome}, {stats:?}, {repeated} repeated times");
            // the defect was 10⁶ steps of length 0 at t = 0: a run that ends
            // (Ok or a typed error) does so in a bounded number of attempts
            assert!(stats.steps + stats.rejected <= 10_000, "{what} {method:?}: {stats:?} ({outcome})");
            assert_eq!(repeated, 0, "{what} {method:?}: {repeated} repeated output times ({outcome})");
        }
    }
    check(method, "oscillator 1e100", Oscillator { omega: 1e100 }, SVector::from([1.0, 0.0]));
    check(method, "exponential -1e200", Exponential { lambda: -1e200 }, SVector::from([1.0]));
}

/// Issue 15 §11: the chattering window was `chatter_span·max(1, t_end − t0)`,
/// so a regular relay oscillation became `Chattering` because the run was
/// long. `x'' = −sgn(x)` from (1e-5, 0): zeros every 2√(2·1e-5) = 8.94e-3 s
/// (period 0.0179 s), 50 of them in 0.44 s — within the old window 1 s of
/// a run to t_end = 1e9 (main: Chattering at t = 0.45), far outside it to
/// t_end = 100. Now the window follows the guard's own time scale: neither
/// run is flagged. To 1e2 the run finishes (11,180 zeros: t = 100 is
/// 11180.3 half periods); to 1e9 it ends with the event budget (20,000
/// events kept, the 20,001st at t = 20000.5·8.94e-3 = 178.89), not as
/// chattering.
fn regular_relay_oscillation_is_not_chattering_whatever_t_end(method: Method) {
    let model = Closure::<2>::new(|_t, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let half = 2.0 * (2.0f64 * 1e-5).sqrt();
    let o = opts().max_events(20_000).max_steps(usize::MAX);
    let sol = ok!(solve_stiff(&model, method, (0.0, 100.0), v2(1e-5, 0.0), &o), (method, "t_end 1e2"));
    assert_eq!(sol.events.len(), 11_180, "{method:?}: t_end 1e2");
    let inc = run_error(solve_stiff(&model, method, (0.0, 1e9), v2(1e-5, 0.0), &o));
    println!("{method:?}: t_end 1e9: {:?}", inc.error);
    let t_last = 20_000.5 * half;
    assert!(
        matches!(inc.error, RunError::TooManyEvents { t, max_events: 20_000 } if (t - t_last).abs() < 1e-3),
        "{method:?}: t_end 1e9: {:?} (expected the event budget at {t_last})",
        inc.error
    );
}

/// The other half of §11: a true Zeno accumulation (the twisting
/// controller) is still `Chattering`, whatever t_end, at the same
/// accumulation time (between 1 and 20: the half-turns shrink
/// geometrically).
#[test]
fn zeno_accumulation_is_chattering_whatever_t_end() {
    let mut at = Vec::new();
    for t_end in [20.0, 1e9] {
        let r = solve(
            Twisting,
            Method::Dopri5,
            (0.0, t_end),
            SVector::from([1.0, 0.0]),
            &Options::default().rtol(1e-12).atol(1e-14),
        );
        let inc = r.unwrap_err().into_incomplete().expect("a run error");
        match inc.error {
            RunError::Chattering { t, span, .. } => {
                println!("t_end {t_end}: chattering at t = {t}, span {span:e}");
                assert!(t > 1.0 && t < 20.0, "t_end {t_end}: at {t}");
                at.push(t);
            }
            ref e => panic!("t_end {t_end}: unexpected {e:?}"),
        }
    }
    assert!((at[0] - at[1]).abs() < 1e-6, "the accumulation time depends on t_end: {at:?}");
}

per_method! {
    regular_oscillation_after_a_long_rest_is_not_chattering,
    fast_switching_shifted_to_1e9_is_not_chattering,
    regular_relay_oscillation_is_not_chattering_whatever_t_end,
    mode_dependent_guard_zeno_at_one_instant_is_chattering,
    kink_zeno_at_one_instant_is_chattering,
    max_events_is_enforced,
    huge_derivative_starting_step,
    starting_step_below_the_floor_is_clamped,
    extreme_scales_do_not_take_zero_length_steps,
}

// (event times to a few ulp on motion these methods integrate to rounding:
// not Rodas5P, see `per_method_ulp!`)
per_method_ulp! {
    restart_with_the_state_at_zero_does_not_underflow,
    observer_with_the_state_at_zero_does_not_underflow,
}

/// The budget holds for events at t0: 1000 blocks of a friction chain at
/// rest on a still belt all start stuck (1000 `stick_begin` at t0); with
/// `max_events(10)` the run stops at t0 with `TooManyEvents`, keeping the
/// first 10 events and the initial point. For several budgets.
fn max_events_holds_for_events_at_t0(method: Method) {
    let chain = filippov_problems::FrictionChain::new(1000, 1.0, 1.0, 1.0, 0.5, 1.0, 0.0);
    let x0 = nalgebra::DVector::zeros(2000);
    let all = ok!(solve_stiff(&chain, method, (0.0, 0.1), x0.clone(), &opts()), method);
    assert_eq!(all.events.len(), 1000, "{method:?}: the chain does not start stuck");
    assert!(all.events.iter().all(|e| e.t == 0.0 && e.kind == EventKind::StickBegin));
    for budget in [0, 1, 10, 999] {
        let inc = run_error(solve_stiff(&chain, method, (0.0, 0.1), x0.clone(), &opts().max_events(budget)));
        println!("{method:?} max_events({budget}): {:?}, {} events", inc.error, inc.solution.events.len());
        assert!(
            matches!(inc.error, RunError::TooManyEvents { t, max_events } if t == 0.0 && max_events == budget),
            "{method:?} max_events({budget}): {:?}",
            inc.error
        );
        assert_eq!(inc.solution.events.len(), budget, "{method:?} max_events({budget})");
        assert_eq!(inc.solution.t, vec![0.0], "{method:?} max_events({budget}): the initial point is kept");
    }
}

per_method! { max_events_holds_for_events_at_t0 }

/// A guard of time alone whose zeros are `cos(π φ(t)) = 0`, `φ` piecewise
/// linear: a regular oscillation of period `slow` (`n1` zeros), one rest
/// of length `rest`, then a regular oscillation of period `fast`. The
/// second state integrates `cos(π φ)` so that error control keeps the
/// steps on the oscillation's scale (the guard itself is exact).
fn rest_then_fast(t0: f64, slow: f64, n1: usize, rest: f64, fast: f64) -> Closure<2> {
    let phi = move |t: f64| {
        let s = t - t0;
        let t1 = n1 as f64 * slow;
        if s <= t1 {
            s / slow
        } else if s <= t1 + rest {
            n1 as f64 + (s - t1) / rest
        } else {
            n1 as f64 + 1.0 + (s - t1 - rest) / fast
        }
    };
    Closure::<2>::new(move |t, _x, m, dx| {
        dx[0] = m.sgn_at(0);
        dx[1] = (PI * phi(t)).cos();
    })
    .with_guards(vec![Guard::switching("c")], move |_, t, _, _| (PI * phi(t)).cos())
}

/// The end of a `rest_then_fast` run with `n2` fast zeros (a quarter
/// period past the last), and the number of zeros to it.
fn rest_then_fast_end(t0: f64, slow: f64, n1: usize, rest: f64, fast: f64, n2: usize) -> (f64, usize) {
    (t0 + n1 as f64 * slow + rest + (n2 as f64 + 0.25) * fast, n1 + n2 + 1)
}

/// Issue 15's open edge of §11, found from outside: the window was
/// `chatter_span·max(1, S_prev)` with `S_prev` the span of the guard's
/// previous block of 50 events, so a regular oscillation after a long rest
/// (here 20 zeros 0.01 apart, a rest of 1e6 s, then a 1e-5 s oscillation)
/// was `Chattering` once a block holding the rest had completed: 50 zeros
/// within 4.9e-4 ≤ 1e-9·1e6. The rule now looks at shrinking intervals
/// only: every zero is found and none is flagged.
fn regular_oscillation_after_a_long_rest_is_not_chattering(method: Method) {
    let (t0, slow, n1, rest, fast, n2) = (0.0, 0.01, 20, 1e6, 1e-5, 200);
    let model = rest_then_fast(t0, slow, n1, rest, fast);
    let (t_end, zeros) = rest_then_fast_end(t0, slow, n1, rest, fast, n2);
    let sol = ok!(solve_stiff(&model, method, (t0, t_end), v2(0.0, 0.0), &opts()), method);
    assert_eq!(sol.events.len(), zeros, "{method:?}");
}

/// Property (issue 15 §11, the open edge): random regular oscillations
/// after random rests are never `Chattering`: a slow oscillation (period
/// 1e-3 to 1, 5 to 45 zeros), a rest of 1 to 1e6 s, then 120 zeros whose
/// period is 3e-12 to 1e-5 of the time reached (14× the resolution rule's
/// bound and up; the old window flagged every period below 2e-11 of the
/// rest), from t0 up to 1e4. Every zero found, no error. 24 cases by
/// default (`PROPTEST_CASES` for a deep search).
#[test]
fn regular_oscillations_after_random_rests_are_never_chattering() {
    use proptest::prelude::*;
    let strategy = (0.0..1e4f64, -3.0..0.0f64, 5usize..45, 0.0..6.0f64, -11.5..-5.0f64, 0usize..3);
    proptest!(crate::properties::config(24), |((t0, slow, n1, rest, fast, m) in strategy)| {
        let (slow, rest) = (10f64.powf(slow), 10f64.powf(rest));
        let fast = (t0 + n1 as f64 * slow + rest) * 10f64.powf(fast);
        let method = METHODS[m];
        let model = rest_then_fast(t0, slow, n1, rest, fast);
        let (t_end, zeros) = rest_then_fast_end(t0, slow, n1, rest, fast, 120);
        let r = solve_stiff(&model, method, (t0, t_end), v2(0.0, 0.0), &opts());
        match r {
            Ok(sol) => prop_assert_eq!(sol.events.len(), zeros, "{:?}", method),
            Err(e) => prop_assert!(false, "{:?}: {}", method, e),
        }
    });
}

/// Property (the other half): a true accumulation is `Chattering` by the
/// rule's stated event. The twisting controller `x'' = −sgn x − b·sgn x'`
/// (b < 1) from (1, 0): each half-turn's amplitude is `q = (1 − b)/(1 + b)`
/// of the one before and its duration `√q`, so each guard's intervals
/// shrink geometrically with ratio `r = √q` (drawn from 0.3 to 0.8) toward
/// the accumulation time. The guard flagged has at most
/// `max(50, ⌈3 + ln(1e-9)/ln r⌉ + 2)` events (98 at r = 0.8), or, when its
/// intervals reach the clock's resolution first (r^50 below ~1e-13, r <
/// 0.55), a third event at one instant (the progress rule) follows within
/// the events that take the intervals from 1 to an ulp. Both guards are
/// affine, so the motion is exact to rounding. 32 cases by default.
#[test]
fn geometric_accumulations_are_chattering_by_the_stated_event() {
    use proptest::prelude::*;
    let strategy = (0.3..0.8f64, 0usize..3);
    proptest!(crate::properties::config(32), |((r, m) in strategy)| {
        let method = METHODS[m];
        let q = r * r;
        let b = (1.0 - q) / (1.0 + q);
        let model = Closure::<2>::new(move |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -m.sgn_at(0) - b * m.sgn_at(1);
        })
        .with_guards(
            vec![Guard::switching("x").affine(vec![(0, 1.0)]), Guard::switching("v").affine(vec![(1, 1.0)])],
            |i, _t, x, _m| x[i],
        );
        // (the accumulation time is below 20; the span only has to pass it)
        let res = solve_stiff(&model, method, (0.0, 1e3), v2(1.0, 0.0), &tight());
        // the span condition first holds at event ⌈3 + ln(span)/ln r⌉, and
        // three confirming intervals in a row end two events later
        let rule = ((3.0 + (1e-9f64).ln() / r.ln()).ceil() + 2.0).max(filippov::CHATTER_WINDOW as f64) as usize;
        // half-turns until an interval is an ulp of t (t < 20 here)
        let to_ulp = ((20.0 * f64::EPSILON).ln() / r.ln()).ceil() as usize;
        match res {
            Err(SolveError::Run(inc)) => {
                let RunError::Chattering { guard, t, events, .. } = inc.error else {
                    return Err(TestCaseError::fail(format!("{method:?} r = {r}: {:?}", inc.error)));
                };
                let n = inc.solution.events.iter().filter(|e| e.guard == guard).count();
                println!("{method:?} r = {r:.3}: chattering at t = {t} ({events} events), the guard's {n}th (rule {rule}, ulp after {to_ulp})");
                if events >= filippov::CHATTER_WINDOW {
                    // the shrinking rule: at exactly the stated event
                    prop_assert_eq!(n, rule, "{:?} r = {}: the guard's {} events, the rule says {}", method, r, n, rule);
                } else {
                    // the progress rule, once the intervals reached an ulp
                    prop_assert!(n <= rule.max(to_ulp + 10), "{:?} r = {}: the guard's {} events, the rule says {}", method, r, n, rule);
                }
            }
            other => prop_assert!(false, "{:?} r = {}: {:?}", method, r, other.map(|s| s.events.len()).map_err(|e| e.to_string())),
        }
    });
}

//! A hostile outside tester's attacks on issue 18's performance work:
//! the O(1) Bernstein certificate of non-affine guards, the fixed
//! 256-mode step memory, exits by component (`Model::rhs_component`) and
//! the new `Method::Rodas5P`. Every expected answer is a closed form,
//! never a number the code printed. A test marked
//! `#[ignore = "defect: ..."]` fails on the engine as it is: it is the
//! reproduction of that defect.

use filippov::{EventKind, Guard, GuardId, Guards, Method, Mode, Model, Options, RunError, SolveError, State};
use filippov_problems::FrictionChain;
use nalgebra::SVector;

use crate::common::{Closure, ClosureExt, solve_stiff};

const ALL: [Method; 4] = [Method::Dopri5, Method::Dop853, Method::Ros4, Method::Rodas5P];

/// A quartic guard `(x − c)⁴ − d⁴` on `x' = 1` (x = t, integrated exactly
/// by every method, so the steps grow to the span): far from its surface
/// at both ends and at the midpoint of every step (values ~ 10³), it dips
/// through it only on `[c − d, c + d]`. Its fourth derivative is constant
/// (24), the case the enclosure's band is exact for, so the O(1)
/// certificate must never clear the step that holds the dip. Zeros at
/// `c ± d` exactly; the location is to the interpolant's rounding at the
/// zero: the trace near `c ± d` has slope `4d³` = 4e-6 and a rounding of
/// about 1e-16·|g| ≈ 1e-24 there, so the located time is within far less
/// than `1e-6·d` of the root.
#[test]
fn quartic_dip_far_at_ends_and_midpoint_is_found_by_every_method() {
    for &(c, d) in &[(2.0, 1e-2), (7.3, 1e-2), (0.5, 3e-2)] {
        let model = Closure::<1>::new(|_, _, _, dx| dx[0] = 1.0)
            .with_guards(vec![Guard::observer("dip")], move |_, _, x, _| (x[0] - c).powi(4) - d * d * d * d);
        for method in ALL {
            let opts = Options::default().rtol(1e-6).atol(1e-8);
            let sol = solve_stiff(&model, method, (0.0, 10.0), SVector::from([0.0]), &opts).unwrap();
            let t: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
            assert_eq!(t.len(), 2, "{method:?} c {c} d {d}: {t:?} ({} steps)", sol.stats.steps);
            assert!((t[0] - (c - d)).abs() < 1e-6 * d, "{method:?}: {} vs {}", t[0], c - d);
            assert!((t[1] - (c + d)).abs() < 1e-6 * d, "{method:?}: {} vs {}", t[1], c + d);
        }
    }
}

/// Nine switching guards `sin(ω_k t)` on a field that ignores the mode
/// (`x' = 1`): every zero is a transversal crossing at `jπ/ω_k`, and the
/// run visits far more than the step memory's 256 modes (the sign
/// patterns are counted from the closed form). The table being full must
/// change nothing but step proposals: every crossing found, in order, at
/// its closed-form time (rate ω_k ≥ 1, location to a few ulp of t: 1e-9).
#[test]
fn more_than_256_modes_every_crossing_at_its_closed_form_time() {
    let omegas: Vec<f64> = [2.0f64, 3.0, 5.0, 7.0, 11.0, 13.0, 17.0, 19.0, 23.0].iter().map(|p| p.sqrt()).collect();
    let w = omegas.clone();
    let guards = (0..w.len()).map(|k| Guard::switching(format!("s{k}"))).collect();
    let model = Closure::<1>::new(|_, _, _, dx| dx[0] = 1.0).with_guards(guards, move |k, t, _, _| (w[k] * t).sin());
    let (t0, t1) = (0.1, 80.0);
    // closed form: every zero jπ/ω_k in (t0, t1), by time
    let mut exact: Vec<(f64, usize)> = Vec::new();
    for (k, &om) in omegas.iter().enumerate() {
        let mut j = 1.0;
        while j * std::f64::consts::PI / om < t1 {
            exact.push((j * std::f64::consts::PI / om, k));
            j += 1.0;
        }
    }
    exact.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut pattern: u32 = (1 << omegas.len()) - 1; // all positive just after t0
    let mut seen = std::collections::HashSet::new();
    seen.insert(pattern);
    for &(_, k) in &exact {
        pattern ^= 1 << k;
        seen.insert(pattern);
    }
    assert!(seen.len() > 300, "{} distinct modes", seen.len());
    for method in [Method::Dopri5, Method::Dop853] {
        let opts = Options::default().rtol(1e-10).atol(1e-12);
        let sol = solve_stiff(&model, method, (t0, t1), SVector::from([t0]), &opts).unwrap();
        let got: Vec<(f64, usize)> =
            sol.events.iter().filter(|e| e.kind == EventKind::Cross).map(|e| (e.t, e.guard.index())).collect();
        assert_eq!(got.len(), exact.len(), "{method:?}: {} events vs {}", got.len(), exact.len());
        assert_eq!(sol.events.len(), exact.len(), "{method:?}: only crossings");
        for (g, e) in got.iter().zip(&exact) {
            assert_eq!(g.1, e.1, "{method:?}: guard at {} vs {}", g.0, e.0);
            assert!((g.0 - e.0).abs() < 1e-9, "{method:?}: {} vs {}", g.0, e.0);
        }
    }
}

/// Rodas5P through a kink (not refused: only switching surfaces and
/// contacts are): `x' = −min(x, 1)` from x = 3 is `3 − t` until t = 2,
/// then `e^{−(t−2)}`. One kink event at 2 (a line: exact for the method
/// up to rounding, 1e-12), the end state at t = 6 to the tolerance
/// (rtol 1e-10 over 4 time units of a contracting field: 1e-8).
#[test]
fn rodas5p_through_a_kink_matches_the_closed_form() {
    let model = Closure::<1>::new(|_, x, m, dx| dx[0] = if m.sgn_at(0) > 0.0 { -1.0 } else { -x[0] })
        .with_guards(vec![Guard::kink("sat").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 1.0);
    let opts = Options::default().rtol(1e-10).atol(1e-12);
    for method in [Method::Ros4, Method::Rodas5P] {
        let sol = solve_stiff(&model, method, (0.0, 6.0), SVector::from([3.0]), &opts).unwrap();
        assert_eq!(sol.events.len(), 1, "{method:?}: {:?}", sol.events);
        assert!((sol.events[0].t - 2.0).abs() < 1e-12, "{method:?}: {}", sol.events[0].t);
        let (t, x) = sol.last().unwrap();
        assert_eq!(t, 6.0);
        assert!((x[0] - (-4.0f64).exp()).abs() < 1e-8, "{method:?}: {} vs {}", x[0], (-4.0f64).exp());
    }
}

/// Rodas5P leaving a kink tangentially: `x' = 2(t − 1)` from x = 0 at
/// t = 0 reaches its minimum −1 at t = 1 and is back at 0 at t = 2, where
/// it crosses the kink `x = 0` (x = t² − 2t); beyond it the field is the
/// same (a kink of nothing: the model reads the mode only to be one), so
/// the only event is at t = 2, and the run must not chatter at the kink
/// it starts on (the start is on the surface with rate −2 < 0, a clean
/// departure). The located time follows the computed solution (rtol
/// 1e-10 of |x| ≤ 1, a slope of 2 at the zero: 1e-9; Ros4 measured
/// 1.8e-11 off: its `∂f/∂t` is a difference, so the quadratic is not
/// integrated to rounding).
#[test]
fn rodas5p_departure_from_a_kink_at_t0_and_return() {
    let model = Closure::<1>::new(|t, _, _, dx| dx[0] = 2.0 * (t - 1.0))
        .with_guards(vec![Guard::kink("k").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let opts = Options::default().rtol(1e-10).atol(1e-12);
    for method in [Method::Ros4, Method::Rodas5P] {
        let sol = solve_stiff(&model, method, (0.0, 3.0), SVector::from([0.0]), &opts).unwrap();
        let t: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
        assert_eq!(t.len(), 1, "{method:?}: {:?}", sol.events);
        assert!((t[0] - 2.0).abs() < 1e-9, "{method:?}: {t:?}");
        let x = sol.last().unwrap().1[0];
        assert!((x - 3.0).abs() < 1e-9, "{method:?}: x(3) = {x}");
    }
}

/// Prothero–Robinson `x' = λ(x − cos t) − sin t` has `x = cos t` for
/// x(t0) = cos t0. Rodas5P backward from t = 2 to 0 (λ = −5: backward the
/// mode grows as e^{5 s}, so mild) with a terminal guard `x = 1/2`: the
/// run stops at π/3 (rtol 1e-10 and an amplification ≤ e^{5·(2−π/3)} ≈
/// 200 of the local errors: 1e-7), and an observer on `x² = 1/4`
/// (non-affine; its other zero 2π/3 ≈ 2.094 lies outside [0, 2]) is logged
/// at π/3 too, once.
#[test]
fn rodas5p_backward_with_terminal_and_non_affine_observer() {
    let lambda = -5.0;
    let model = Closure::<1>::new(move |t, x, _, dx| dx[0] = lambda * (x[0] - t.cos()) - t.sin()).with_guards(
        vec![Guard::terminal("half").affine(vec![(0, 1.0)]), Guard::observer("sq")],
        |k, _, x, _| {
            if k == 0 { x[0] - 0.5 } else { x[0] * x[0] - 0.25 }
        },
    );
    let opts = Options::default().rtol(1e-10).atol(1e-12);
    for method in [Method::Ros4, Method::Rodas5P] {
        let sol = solve_stiff(&model, method, (2.0, 0.0), SVector::from([2.0f64.cos()]), &opts).unwrap();
        let (tt, g) = sol.terminated.expect("terminal guard");
        assert_eq!(g.index(), 0);
        let third = std::f64::consts::FRAC_PI_3;
        assert!((tt - third).abs() < 1e-7, "{method:?}: {tt} vs π/3");
        let obs: Vec<f64> = sol.events.iter().filter(|e| e.guard.index() == 1).map(|e| e.t).collect();
        assert!(obs.len() == 1 && (obs[0] - third).abs() < 1e-7, "{method:?}: {obs:?}");
    }
}

/// A model whose field turns NaN mid-run (x' = −x while t < 1, NaN after)
/// under Rodas5P: a typed run error (`NonFiniteDerivative`), never a
/// panic, with the solution up to before t = 1 finite and e^{−t} to the
/// tolerance (1e-8).
#[test]
fn rodas5p_nan_from_the_model_mid_run_is_a_typed_error() {
    let model = Closure::<1>::new(|t, x, _, dx| dx[0] = if t < 1.0 { -x[0] } else { f64::NAN });
    let opts = Options::default().rtol(1e-10).atol(1e-12);
    for method in [Method::Ros4, Method::Rodas5P] {
        match solve_stiff(&model, method, (0.0, 3.0), SVector::from([1.0]), &opts) {
            Err(SolveError::Run(inc)) => {
                assert!(
                    matches!(inc.error, RunError::NonFiniteDerivative { .. } | RunError::NonFiniteState { .. }),
                    "{method:?}: {}",
                    inc.error
                );
                let (t, x) = inc.solution.last().unwrap();
                assert!(t <= 1.0 && x[0].is_finite(), "{method:?}: last ({t}, {x:?})");
                assert!((x[0] - (-t).exp()).abs() < 1e-8, "{method:?}: {} vs e^-{t}", x[0]);
            }
            Ok(s) => panic!("{method:?}: a NaN field ran to {:?}", s.last().map(|l| l.0)),
            Err(e) => panic!("{method:?}: {e}"),
        }
    }
}

/// The friction chain with a component that lies everywhere except at
/// the honest run's step ends (accelerations ×10 + 1 at every other
/// time): the step-end check (`check_components`, the only one) sees the
/// truth, every exit-scan sample inside a step sees the lie. Either the
/// run is refused (`InvalidGuard`) or its events are the honest run's
/// (bit for bit): a run that completes with different events is a
/// component that silently changed the answer. (Held: refused with
/// `InvalidGuard` at the first stick, t ≈ 0.0545.)
#[test]
fn a_component_lying_only_mid_step_is_caught_or_harmless() {
    let n = 3;
    let chain = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.01);
    let opts = Options::default().rtol(1e-8).atol(1e-10);
    let honest = filippov::solve(&chain, Method::Dopri5, (0.0, 20.0), x0.clone(), &opts).unwrap();
    assert!(honest.stats.component_evals > 0, "exits by component");
    let ends: std::collections::HashSet<u64> = honest.t.iter().map(|t| t.to_bits()).collect();
    struct Liar<'a> {
        chain: &'a FrictionChain,
        ends: std::collections::HashSet<u64>,
    }
    impl Model for Liar<'_> {
        type N = filippov::nalgebra::Dyn;
        fn dim(&self) -> Self::N {
            self.chain.dim()
        }
        fn rhs(&self, t: f64, x: &State<Self::N>, mode: &Mode, dx: &mut State<Self::N>) {
            self.chain.rhs(t, x, mode, dx);
        }
        fn rhs_component(&self, t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
            let lie = !self.ends.contains(&t.to_bits()) && c % 2 == 1;
            self.chain.rhs_component(t, x, mode, c).map(|v| if lie { 10.0 * v + 1.0 } else { v })
        }
        fn guards(&self) -> Guards {
            self.chain.guards()
        }
        fn guard(&self, id: GuardId, t: f64, x: &State<Self::N>, mode: &Mode) -> f64 {
            self.chain.guard(id, t, x, mode)
        }
    }
    let liar = Liar { chain: &chain, ends };
    println!("honest: {} events, {} component evaluations", honest.events.len(), honest.stats.component_evals);
    match filippov::solve(&liar, Method::Dopri5, (0.0, 20.0), x0, &opts) {
        Err(SolveError::Run(inc)) => {
            println!("refused: {}", inc.error);
            assert!(matches!(inc.error, RunError::InvalidGuard { .. }), "{}", inc.error)
        }
        Err(e) => panic!("{e}"),
        Ok(sol) => {
            println!("ran, {} events, {} component evaluations", sol.events.len(), sol.stats.component_evals);
            let a: Vec<_> = honest.events.iter().map(|e| (e.t, e.guard, e.kind)).collect();
            let b: Vec<_> = sol.events.iter().map(|e| (e.t, e.guard, e.kind)).collect();
            assert_eq!(a, b, "the lie changed the events silently");
        }
    }
}

/// A sawtooth under Rodas5P (a reset guard that is not a contact is not
/// refused): `x' = 1`, reset `x ← 0` at `x = 1` rising: resets at exactly
/// t = 1, 2, 3, 4, 5 (lines: exact to the rounding of t, 1e-12 for the
/// accumulation over five flights), and x(5.5) = 1/2.
#[test]
fn rodas5p_sawtooth_resets_at_integer_times() {
    let mut guards = Guards::new();
    guards.add(Guard::reset("top").affine(vec![(0, 1.0)]).direction(filippov::Direction::Rising));
    let model = filippov::ModelFn::new(|_t, _x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>| dx[0] = 1.0)
        .declare(guards)
        .guard_fn(|_id, _t, x: &SVector<f64, 1>, _m| x[0] - 1.0)
        .reset_fn(|_id, _t, x: &mut SVector<f64, 1>, _mem: &mut [i64], _m: &Mode| x[0] = 0.0);
    let opts = Options::default().rtol(1e-10).atol(1e-12);
    for method in [Method::Ros4, Method::Rodas5P] {
        let sol = solve_stiff(&model, method, (0.0, 5.5), SVector::from([0.0]), &opts).unwrap();
        let r: Vec<f64> = sol.events.iter().filter(|e| e.kind == EventKind::Reset).map(|e| e.t).collect();
        assert_eq!(r.len(), 5, "{method:?}: {:?}", sol.events);
        for (k, t) in r.iter().enumerate() {
            assert!((t - (k + 1) as f64).abs() < 1e-12, "{method:?}: reset {k} at {t}");
        }
        let x = sol.last().unwrap().1[0];
        assert!((x - 0.5).abs() < 1e-12, "{method:?}: x(5.5) = {x}");
    }
}

/// `Stats::guard_evals` counts every call of `Model::guard` (its rustdoc):
/// the model's own count of its guard calls must equal it, for affine,
/// non-affine, kink and observer guards and every method.
#[test]
fn guard_evals_equals_the_models_own_count_of_guard_calls() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};
    for method in ALL {
        let calls = Arc::new(AtomicUsize::new(0));
        let c = calls.clone();
        let model = Closure::<2>::new(|_, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0] - if m.sgn_at(0) > 0.0 { 0.0 } else { 0.5 * (x[0] + 0.3) };
        })
        .with_guards(
            vec![
                Guard::kink("k").affine(vec![(0, 1.0)]),
                Guard::observer("ring"),
                Guard::observer("v").affine(vec![(1, 1.0)]),
            ],
            move |k, _, x, _| {
                c.fetch_add(1, Ordering::Relaxed);
                match k {
                    0 => x[0] + 0.3,
                    1 => x[0] * x[0] + x[1] * x[1] - 0.25,
                    _ => x[1],
                }
            },
        );
        let opts = Options::default().rtol(1e-8).atol(1e-10);
        let sol = solve_stiff(&model, method, (0.0, 20.0), SVector::from([1.0, 0.0]), &opts).unwrap();
        assert!(sol.events.len() >= 10, "{method:?}: {} events", sol.events.len());
        assert_eq!(sol.stats.guard_evals, calls.load(Ordering::Relaxed), "{method:?}: {:?}", sol.stats);
    }
}

/// Tangential departure from a kink at t0 (the situation Rodas5P's
/// interpolant got wrong on sliding surfaces, whose refusal does not cover
/// kinks): `x(0) = 0` on the kink `x = 0` with rate 0 there; on x > 0 the
/// field is `2t + x`, on x ≤ 0 it is `2t` (continuous across the kink).
/// The motion leaves to x > 0 at once: `x = 2(e^t − 1 − t)`, no event on
/// (0, 2], x(2) = 2(e² − 3) to the tolerance (rtol 1e-10 of a growth e²:
/// 1e-8).
#[test]
fn tangential_departure_from_a_kink_at_t0_every_method() {
    let model = Closure::<1>::new(|t, x, m, dx| dx[0] = 2.0 * t + if m.sgn_at(0) > 0.0 { x[0] } else { 0.0 })
        .with_guards(vec![Guard::kink("k").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let opts = Options::default().rtol(1e-10).atol(1e-12);
    let exact = 2.0 * (2.0f64.exp() - 3.0);
    for method in ALL {
        let sol = solve_stiff(&model, method, (0.0, 2.0), SVector::from([0.0]), &opts).unwrap();
        let late: Vec<_> = sol.events.iter().filter(|e| e.t > 0.0).map(|e| (e.t, e.kind)).collect();
        assert!(late.is_empty(), "{method:?}: {late:?}");
        let x = sol.last().unwrap().1[0];
        assert!((x - exact).abs() < 1e-8, "{method:?}: x(2) = {x} vs {exact}");
    }
}

/// A bouncing ball (a contact) under `Semantics::Tanh` and under the exact
/// semantics with Rodas5P and Ros4: its impacts are the closed form: from
/// rest at h, `t1 = √(2h/g)`, then `t_{k+1} = t_k + 2e^k v1/g` (quadratic
/// flights: 1e-9 for the methods' treatment of `∂f/∂t` and the
/// accumulation), up to just before the Zeno time. (Rodas5P's exact
/// contacts were refused until its departures were read with the field's
/// slope.)
#[test]
fn rodas5p_contact_under_tanh_and_exact_is_exact() {
    let (g, e, h) = (9.81, 0.5, 1.0);
    let ball = filippov_problems::BouncingBall::new(g, e);
    let v1 = (2.0 * g * h).sqrt();
    let t1 = (2.0 * h / g).sqrt();
    let zeno = t1 + 2.0 * e * v1 / (g * (1.0 - e));
    let mut exact = vec![t1];
    for k in 1..60 {
        let last = exact[exact.len() - 1];
        exact.push(last + 2.0 * e.powi(k) * v1 / g);
    }
    let t_end = zeno - 0.02;
    let exact: Vec<f64> = exact.into_iter().filter(|&t| t < t_end).collect();
    let base = Options::default().rtol(1e-10).atol(1e-12);
    for semantics in [filippov::Semantics::Tanh(0.01), filippov::Semantics::Exact] {
        let opts = base.clone().semantics(semantics);
        for method in [Method::Ros4, Method::Rodas5P] {
            match solve_stiff(&ball, method, (0.0, t_end), SVector::from([h, 0.0]), &opts) {
                Err(err) => panic!("{method:?} {semantics:?}: {err}"),
                Ok(sol) => {
                    let r: Vec<f64> = sol.events.iter().filter(|e| e.kind == EventKind::Reset).map(|e| e.t).collect();
                    println!("{method:?} {semantics:?}: {} impacts", r.len());
                    assert_eq!(r.len(), exact.len(), "{method:?} {semantics:?}: {r:?} vs {exact:?}");
                    for (a, b) in r.iter().zip(&exact) {
                        assert!((a - b).abs() < 1e-9, "{method:?} {semantics:?}: {a} vs {b}");
                    }
                }
            }
        }
    }
}

/// A friction chain run backward (the engine's time reversal wraps
/// `rhs_component` too): with its field by component and with it hidden
/// the outcome must be the same, bit for bit (the same events and end
/// state, or the same error at the same time), since the components are
/// the same arithmetic.
#[test]
fn backward_chain_by_component_agrees_with_the_whole_field() {
    let n = 4;
    let chain = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.3);
    struct Hidden<'a>(&'a FrictionChain);
    impl Model for Hidden<'_> {
        type N = filippov::nalgebra::Dyn;
        fn dim(&self) -> Self::N {
            self.0.dim()
        }
        fn rhs(&self, t: f64, x: &State<Self::N>, mode: &Mode, dx: &mut State<Self::N>) {
            self.0.rhs(t, x, mode, dx);
        }
        fn guards(&self) -> Guards {
            self.0.guards()
        }
        fn guard(&self, id: GuardId, t: f64, x: &State<Self::N>, mode: &Mode) -> f64 {
            self.0.guard(id, t, x, mode)
        }
    }
    let opts = Options::default().rtol(1e-8).atol(1e-10);
    let describe = |r: Result<filippov::Solution<filippov::nalgebra::Dyn>, SolveError<filippov::nalgebra::Dyn>>| match r
    {
        Ok(s) => (
            format!("ok {:?}", s.last().map(|l| (l.0, l.1.clone()))),
            s.events.iter().map(|e| (e.t, e.guard, e.kind)).collect::<Vec<_>>(),
            s.stats.component_evals,
        ),
        Err(SolveError::Run(inc)) => (
            format!("err {}", inc.error),
            inc.solution.events.iter().map(|e| (e.t, e.guard, e.kind)).collect(),
            inc.solution.stats.component_evals,
        ),
        Err(e) => (format!("setup {e}"), vec![], 0),
    };
    let a = describe(filippov::solve(&chain, Method::Dopri5, (6.0, 0.0), x0.clone(), &opts));
    let b = describe(filippov::solve(&Hidden(&chain), Method::Dopri5, (6.0, 0.0), x0, &opts));
    println!(
        "by component: {} ({} events, {} component evaluations); whole: {} ({} events)",
        a.0,
        a.1.len(),
        a.2,
        b.0,
        b.1.len()
    );
    assert_eq!(b.2, 0);
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
}

/// The same ball under `Semantics::Tanh` with Rodas5P past its Zeno time
/// (a contact is not refused under Tanh): it must come to rest on the
/// floor (x = v = 0 to the tolerance, 1e-8) and log what Ros4 logs (the
/// same number of events: Ros4's interpolant starts with the field's
/// slope, Rodas5P's does not, which is why exact surfaces are refused).
#[test]
fn rodas5p_contact_under_tanh_comes_to_rest_past_zeno() {
    let ball = filippov_problems::BouncingBall::new(9.81, 0.5);
    let opts = Options::default().rtol(1e-10).atol(1e-12).semantics(filippov::Semantics::Tanh(0.01));
    let run = |method| solve_stiff(&ball, method, (0.0, 3.0), SVector::from([1.0, 0.0]), &opts);
    let (a, b) = (run(Method::Ros4).unwrap(), run(Method::Rodas5P).unwrap());
    let (xa, xb) = (a.last().unwrap().1, b.last().unwrap().1);
    println!("Ros4: {} events, end {xa:?}; Rodas5P: {} events, end {xb:?}", a.events.len(), b.events.len());
    assert!(xb[0].abs() < 1e-8 && xb[1].abs() < 1e-8, "Rodas5P end {xb:?}");
    assert_eq!(a.events.len(), b.events.len());
}

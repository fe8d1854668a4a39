//! Bad input comes back as a typed setup error before any step and before
//! any evaluation of the model, never as a panic: spans, tolerances, step
//! options, grids, initial states, dimensions, guard declarations and the
//! method/entry-point combination.

use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::common::{solve, solve_stiff};
use filippov::nalgebra::Dyn;
use filippov::{
    Guard, GuardId, Guards, Method, Mode, Model, Options, RunError, Semantics, SetupError, SolveError, Tolerance,
};
use filippov_problems::{CoulombOscillator, Exponential, OscillatorBank};
use nalgebra::{Const, DVector, SVector};

use crate::common::*;

#[test]
fn bad_time_spans() {
    let o = Options::default();
    for method in [Method::Dopri5, Method::Dop853] {
        assert!(matches!(
            setup_error(solve(osc(), method, (1.0, 1.0), x0(), &o)),
            SetupError::EmptyOrReversedSpan { .. }
        ));
        // (t_end < t0 is a backward run: backward.rs)
        assert!(
            matches!(setup_error(solve(osc(), method, (1.0, 1.0), x0(), &o)), SetupError::EmptyOrReversedSpan { t0, t_end } if t0 == 1.0 && t_end == 1.0)
        );
        assert!(matches!(
            setup_error(solve(osc(), method, (f64::NAN, 1.0), x0(), &o)),
            SetupError::NonFiniteTime { what: "t0", .. }
        ));
        assert!(matches!(
            setup_error(solve(osc(), method, (0.0, f64::INFINITY), x0(), &o)),
            SetupError::NonFiniteTime { what: "t_end", .. }
        ));
    }
}

#[test]
fn bad_tolerances() {
    let cases = [
        Options::default().rtol(-1e-6),
        Options::default().rtol(f64::NAN),
        Options::default().atol(f64::INFINITY),
        Options::default().rtol(0.0).atol(0.0),
        Options::default().atol(vec![1e-9, -1.0]),
    ];
    for o in &cases {
        let e = setup_error(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), o));
        assert!(matches!(e, SetupError::InvalidTolerance { .. }), "{o:?}: {e:?}");
    }
    let e = setup_error(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default().atol(vec![1e-9; 3])));
    assert_eq!(e, SetupError::DimensionMismatch { what: "atol", expected: 2, got: 3 });
    // zero atol with positive rtol is legal (pure relative control)
    assert!(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default().atol(0.0)).is_ok());
}

#[test]
fn bad_step_options() {
    let cases = [
        Options::default().max_step(0.0),
        Options::default().max_step(f64::NAN),
        Options::default().min_step(-1.0),
        Options::default().min_step(1.0).max_step(0.1),
        Options::default().first_step(-0.1),
        Options::default().fixed_step(f64::INFINITY),
    ];
    for o in &cases {
        let e = setup_error(solve(osc(), Method::Dop853, (0.0, 1.0), x0(), o));
        assert!(matches!(e, SetupError::InvalidStep { .. }), "{o:?}: {e:?}");
    }
    // RK4 needs a step size
    let e = setup_error(solve(osc(), Method::Rk4, (0.0, 1.0), x0(), &Options::default()));
    assert!(matches!(e, SetupError::InvalidStep { .. }));
}

#[test]
fn bad_grids() {
    let cases = [
        (vec![0.0, 0.5, 0.4], "not sorted"),
        (vec![0.0, 2.0], "outside the time span"),
        (vec![-0.1], "outside the time span"),
        (vec![f64::NAN], "not finite"),
    ];
    for (g, why) in cases {
        let e = setup_error(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default().grid(g)));
        assert!(matches!(e, SetupError::InvalidGrid { reason, .. } if reason == why), "{e:?}");
    }
}

#[test]
fn bad_initial_states() {
    let e = setup_error(solve(osc(), Method::Dopri5, (0.0, 1.0), SVector::from([f64::NAN, 0.0]), &Options::default()));
    assert!(matches!(e, SetupError::NonFiniteInitialState { component: 0, .. }));
    // a run-time-sized model handed a state of the wrong length
    let bank = OscillatorBank { n: 3 };
    let r = solve(bank, Method::Dopri5, (0.0, 1.0), DVector::zeros(5), &Options::default());
    assert_eq!(setup_error(r), SetupError::DimensionMismatch { what: "initial state", expected: 6, got: 5 });
}

#[test]
fn state_names_must_match_dimension() {
    struct Misnamed;
    impl Model for Misnamed {
        type N = Const<2>;
        fn dim(&self) -> Const<2> {
            Const
        }
        fn state_names(&self) -> Vec<String> {
            vec!["x".into()]
        }
        fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _m: &Mode, dx: &mut SVector<f64, 2>) {
            dx.copy_from(x);
        }
    }
    let e = setup_error(solve(Misnamed, Method::Dopri5, (0.0, 1.0), x0(), &Options::default()));
    assert!(matches!(e, SetupError::DimensionMismatch { what: "state names", .. }));
}

#[test]
fn zero_atol_with_a_zero_state_is_an_invalid_tolerance() {
    let e =
        setup_error(solve(osc(), Method::Dopri5, (0.0, 1.0), SVector::from([0.0, 0.0]), &Options::default().atol(0.0)));
    assert!(matches!(e, SetupError::InvalidTolerance { what, .. } if what.starts_with("atol")), "{e:?}");
}

#[test]
fn unattainable_rtol_is_an_invalid_tolerance() {
    let e = setup_error(solve(osc(), Method::Dop853, (0.0, 1.0), x0(), &Options::default().rtol(1e-300).atol(1e-300)));
    assert!(matches!(e, SetupError::InvalidTolerance { what, .. } if what.starts_with("rtol")), "{e:?}");
}

/// A model without state components.
struct Empty;

impl Model for Empty {
    type N = Const<0>;
    fn dim(&self) -> Const<0> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 0>, _m: &Mode, _dx: &mut SVector<f64, 0>) {}
}

#[test]
fn zero_dimensional_model_is_a_dimension_error() {
    let r = solve(Empty, Method::Dopri5, (0.0, 1.0), SVector::<f64, 0>::zeros(), &Options::default());
    let e = setup_error(r);
    assert!(matches!(e, SetupError::DimensionMismatch { expected: 1, got: 0, .. }), "{e:?}");
}

/// x' = −x, counting its evaluations.
struct Counting<'a>(&'a Cell<usize>);

impl Model for Counting<'_> {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        self.0.set(self.0.get() + 1);
        dx[0] = -x[0];
    }
}

#[test]
fn setup_errors_come_back_before_any_step() {
    let calls = Cell::new(0);
    let x = SVector::from([1.0]);
    let bad = [
        Options::default().rtol(-1.0),
        Options::default().max_step(0.0),
        Options::default().grid(vec![2.0]),
        Options::default().uniform_grid(0.0, 1.0, -1.0),
    ];
    for o in &bad {
        for method in [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4] {
            let _ = setup_error(solve(Counting(&calls), method, (0.0, 1.0), x, o));
            let _ = setup_error(crate::common::solve_stiff(Counting(&calls), method, (0.0, 1.0), x, o));
        }
    }
    let _ = setup_error(solve(Counting(&calls), Method::Dopri5, (1.0, 1.0), x, &Options::default()));
    let backward_up = Options::default().grid(vec![0.5, 1.0]);
    let _ = setup_error(solve(Counting(&calls), Method::Dopri5, (1.0, 0.0), x, &backward_up));
    assert_eq!(calls.get(), 0, "a setup error evaluates nothing");
}

#[test]
fn the_implicit_method_needs_solve_stiff() {
    let e = setup_error(solve(
        Exponential { lambda: -1.0 },
        Method::Ros4,
        (0.0, 1.0),
        SVector::from([1.0]),
        &Options::default(),
    ));
    assert_eq!(e, SetupError::NeedsSolveStiff { method: Method::Ros4 });
    assert!(e.to_string().contains("solve_stiff"), "{e}");
    let sol = crate::common::solve_stiff(
        Exponential { lambda: -1.0 },
        Method::Ros4,
        (0.0, 1.0),
        SVector::from([1.0]),
        &Options::default(),
    )
    .unwrap();
    assert!((sol.last().unwrap().1[0] - (-1.0f64).exp()).abs() < 1e-4);
}

/// A model that must never be evaluated.
fn counting_coulomb() -> M2 {
    let mut g = Guards::new();
    let s = g.add(Guard::switching("s").affine(vec![(1, 1.0)]).set_valued());
    M2::new(
        move || g.clone(),
        move |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0] - 0.3 * m.sgn(s);
        },
        move |id, _t, x, _m| if id == s { x[1] } else { f64::NAN },
    )
}

fn counting_smooth() -> M2 {
    M2::new(
        Guards::none,
        |_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        },
        |_id, _t, _x, _m| f64::NAN,
    )
}

#[test]
fn every_setup_error_comes_back_before_any_model_evaluation() {
    use filippov::Options;
    let nan = f64::NAN;
    type Case = (&'static str, (f64, f64), SVector<f64, 2>, Options);
    let cases: Vec<Case> = vec![
        ("empty span", (1.0, 1.0), x0(), opts()),
        ("backward grid not decreasing", (1.0, 0.0), x0(), opts().grid(vec![0.2, 0.5])),
        ("nan t0", (nan, 1.0), x0(), opts()),
        ("inf t_end", (0.0, f64::INFINITY), x0(), opts()),
        ("nan x0", (0.0, 1.0), SVector::from([nan, 0.0]), opts()),
        ("inf x0", (0.0, 1.0), SVector::from([0.0, f64::NEG_INFINITY]), opts()),
        ("nan rtol", (0.0, 1.0), x0(), opts().rtol(nan)),
        ("rtol and atol zero", (0.0, 1.0), x0(), opts().rtol(0.0).atol(0.0)),
        ("rtol below 10 eps", (0.0, 1.0), x0(), opts().rtol(1e-17)),
        ("negative atol", (0.0, 1.0), x0(), opts().atol(-1e-9)),
        ("inf atol", (0.0, 1.0), x0(), opts().atol(f64::INFINITY)),
        ("per-component rtol wrong length", (0.0, 1.0), x0(), opts().rtol(vec![1e-6; 3])),
        ("per-component atol nan", (0.0, 1.0), x0(), opts().atol(vec![1e-9, nan])),
        ("max_step 0", (0.0, 1.0), x0(), opts().max_step(0.0)),
        ("max_step nan", (0.0, 1.0), x0(), opts().max_step(nan)),
        ("min_step > max_step", (0.0, 1.0), x0(), opts().max_step(0.1).min_step(0.2)),
        ("min_step nan", (0.0, 1.0), x0(), opts().min_step(nan)),
        ("first_step 0", (0.0, 1.0), x0(), opts().first_step(0.0)),
        ("first_step inf", (0.0, 1.0), x0(), opts().first_step(f64::INFINITY)),
        ("fixed_step nan", (0.0, 1.0), x0(), opts().fixed_step(nan)),
        ("tanh nan", (0.0, 1.0), x0(), opts().semantics(Semantics::Tanh(nan))),
        ("tanh negative", (0.0, 1.0), x0(), opts().semantics(Semantics::Tanh(-1.0))),
        ("tanh zero", (0.0, 1.0), x0(), opts().semantics(Semantics::Tanh(0.0))),
        ("chatter_span nan", (0.0, 1.0), x0(), opts().chatter_span(nan)),
        ("chatter_span negative", (0.0, 1.0), x0(), opts().chatter_span(-1.0)),
        ("chatter_span inf", (0.0, 1.0), x0(), opts().chatter_span(f64::INFINITY)),
        ("guard_resolution negative", (0.0, 1.0), x0(), opts().guard_resolution(-1.0)),
        ("guard_resolution nan", (0.0, 1.0), x0(), opts().guard_resolution(nan)),
        ("guard_resolution 0", (0.0, 1.0), x0(), opts().guard_resolution(0.0)),
        ("grid unsorted", (0.0, 1.0), x0(), opts().grid(vec![0.5, 0.2])),
        ("grid outside", (0.0, 1.0), x0(), opts().grid(vec![0.5, 2.0])),
        ("grid nan", (0.0, 1.0), x0(), opts().grid(vec![nan])),
        ("uniform grid dt 0", (0.0, 1.0), x0(), opts().uniform_grid(0.0, 1.0, 0.0)),
    ];
    for (what, span, x, o) in cases {
        for guarded in [false, true] {
            for method in [Method::Dopri5, Method::Dop853, Method::Rk4, Method::Ros4] {
                let model = if guarded { counting_coulomb() } else { counting_smooth() };
                let e = setup_error(solve_stiff(&model, method, span, x, &o));
                assert_eq!(model.evals(), 0, "{what} ({method:?}, guarded {guarded}): {e}");
                if method != Method::Ros4 {
                    let model = if guarded { counting_coulomb() } else { counting_smooth() };
                    let e2 = setup_error(solve(&model, method, span, x, &o));
                    assert_eq!(format!("{e:?}"), format!("{e2:?}"), "{what}: solve and solve_stiff disagree");
                    assert_eq!(model.evals(), 0, "{what} ({method:?}): {e2}");
                }
                assert!(!e.to_string().is_empty());
            }
        }
    }
}

/// Invalid values given to the builders are checked by the run.
#[test]
fn invalid_builder_values_are_checked_at_setup() {
    let model = counting_coulomb();
    let o = opts().chatter_span(f64::NAN);
    assert!(matches!(
        setup_error(solve(&model, Method::Dopri5, (0.0, 1.0), x0(), &o)),
        SetupError::InvalidStep { what: "chatter_span", .. }
    ));
    let o = opts().guard_resolution(-1.0);
    assert!(matches!(
        setup_error(solve(&model, Method::Dopri5, (0.0, 1.0), x0(), &o)),
        SetupError::InvalidStep { what: "guard_resolution", .. }
    ));
    let o = opts().grid(vec![0.0, f64::NAN]);
    assert!(matches!(
        setup_error(solve(&model, Method::Dopri5, (0.0, 1.0), x0(), &o)),
        SetupError::InvalidGrid { index: 1, .. }
    ));
    assert_eq!(model.evals(), 0);
    // budgets of zero: typed run errors with a finite time, never a panic
    let o = opts().max_events(0);
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 10.0), x0(), &o));
    assert!(
        matches!(inc.error, RunError::TooManyEvents { t, max_events: 0 } if t.is_finite() && t > 0.0),
        "{:?}",
        inc.error
    );
    assert!(!inc.solution.is_empty());
    let o = opts().max_steps(0);
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 10.0), x0(), &o));
    assert!(matches!(inc.error, RunError::TooManySteps { t, .. } if t == 0.0), "{:?}", inc.error);
    assert_eq!(inc.solution.t, vec![0.0]);
    let inc = run_error(solve(counting_smooth(), Method::Dop853, (0.0, 10.0), x0(), &o));
    assert!(matches!(inc.error, RunError::TooManySteps { t, .. } if t == 0.0), "{:?}", inc.error);
    assert_eq!(inc.solution.t, vec![0.0]);
}

#[test]
fn rk4_without_a_fixed_step_is_a_typed_error_not_a_panic() {
    for guarded in [false, true] {
        let model = if guarded { counting_coulomb() } else { counting_smooth() };
        match solve(&model, Method::Rk4, (0.0, 1.0), x0(), &opts()) {
            Ok(sol) => assert!(sol.last().unwrap().0 == 1.0),
            Err(SolveError::Setup(e)) => {
                assert!(matches!(e, SetupError::InvalidStep { .. }), "{e:?}");
                assert_eq!(model.evals(), 0, "{e}");
            }
            Err(SolveError::Run(inc)) => panic!("{}", inc.error),
        }
    }
}

#[test]
fn solve_refuses_ros4_whatever_else_is_wrong() {
    for method in [Method::Ros4, Method::Rodas5P] {
        for model in [counting_smooth(), counting_coulomb()] {
            let e = setup_error(solve(&model, method, (0.0, 1.0), x0(), &opts()));
            assert_eq!(e, SetupError::NeedsSolveStiff { method });
            assert!(e.to_string().contains("solve_stiff") && e.to_string().contains(method.name()), "{e}");
            assert_eq!(model.evals(), 0);
        }
    }
    // a Dyn model as well
    let m = filippov_problems::OscillatorBank { n: 2 };
    let x = DVector::from_vec(vec![1.0, 0.0, 1.0, 0.0]);
    let e = setup_error(solve(&m, Method::Ros4, (0.0, 1.0), x.clone(), &opts()));
    assert!(matches!(e, SetupError::NeedsSolveStiff { .. }));
    // and solve_stiff takes it
    assert!(solve_stiff(&m, Method::Ros4, (0.0, 1.0), x, &opts()).is_ok());
}

/// `Guard`'s public fields set by hand to something invalid: a typed setup
/// error naming the guard, before any model evaluation.
#[test]
fn guard_fields_set_by_hand_are_checked_before_the_run() {
    let cases: Vec<(&str, Guard)> = vec![
        ("gradient index beyond the state", Guard::switching("g").affine(vec![(5, 1.0)])),
        ("nan coefficient", Guard::switching("g").affine(vec![(0, f64::NAN)])),
        ("infinite coefficient", Guard::kink("g").affine(vec![(1, f64::INFINITY)])),
        ("independent without gradient", Guard::switching("g").independent()),
        ("empty gradient", Guard::switching("g").affine(vec![])),
    ];
    for (what, guard) in cases {
        let mut g = Guards::new();
        let id = g.add(guard);
        let model = M2::new(
            move || g.clone(),
            move |_t, x, m, dx| {
                dx[0] = x[1];
                dx[1] = -m.sgn(id);
            },
            move |h, _t, x, _m| if h == id { x[0] } else { f64::NAN },
        );
        match solve(&model, Method::Dopri5, (0.0, 1.0), x0(), &opts()) {
            Err(SolveError::Setup(SetupError::InvalidGuard { guard, name, .. })) if guard.index() == 0 => {
                assert_eq!(name, "g", "{what}");
                assert_eq!(model.evals(), 0, "{what}: evaluated before the setup error");
            }
            Err(SolveError::Setup(e)) => panic!("{what}: {e:?}"),
            Err(SolveError::Run(inc)) => {
                // contradicted at t0 (e.g. an empty gradient: h = const): a
                // typed error naming the guard
                assert!(
                    matches!(&inc.error, RunError::InvalidGuard { guard, t, .. } if guard.index() == 0 && *t == 0.0),
                    "{what}: {:?}",
                    inc.error
                )
            }
            Ok(_) => panic!("{what}: accepted"),
        }
    }
}

struct Counted<const D: usize> {
    guards: Guards,
    calls: AtomicUsize,
}

impl<const D: usize> Counted<D> {
    fn new(guarded: bool) -> Self {
        let mut guards = Guards::new();
        if guarded {
            guards.add(Guard::switching("s").affine(vec![(0, 1.0)]));
        }
        Counted { guards, calls: AtomicUsize::new(0) }
    }
}

impl<const D: usize> Model for Counted<D> {
    type N = Const<D>;
    fn dim(&self) -> Const<D> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, D>, mode: &Mode, dx: &mut SVector<f64, D>) {
        self.calls.fetch_add(1, Ordering::SeqCst);
        dx.fill(if mode.is_empty() { 1.0 } else { -mode.sgn_at(0) });
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, D>, _mode: &Mode) -> f64 {
        self.calls.fetch_add(1, Ordering::SeqCst);
        if D == 0 { 1.0 } else { x[0] - 0.5 }
    }
}

struct CountedDyn {
    n: usize,
    x0_len: usize,
    guarded: bool,
    calls: AtomicUsize,
}

impl Model for CountedDyn {
    type N = Dyn;
    fn dim(&self) -> Dyn {
        Dyn(self.n)
    }
    fn rhs(&self, _t: f64, _x: &DVector<f64>, _mode: &Mode, dx: &mut DVector<f64>) {
        self.calls.fetch_add(1, Ordering::SeqCst);
        dx.fill(1.0);
    }
    fn guards(&self) -> Guards {
        let mut g = Guards::new();
        if self.guarded {
            g.add(Guard::switching("s"));
        }
        g
    }
    fn guard(&self, _id: GuardId, _t: f64, x: &DVector<f64>, _mode: &Mode) -> f64 {
        self.calls.fetch_add(1, Ordering::SeqCst);
        x.get(0).copied().unwrap_or(1.0) - 0.5
    }
}

fn rk4() -> Options {
    Options::default().fixed_step(0.01)
}

/// One invalid setup: what, method, span, x0, options.
type BadCase = (&'static str, Method, (f64, f64), [f64; 2], Options);

/// Every (span, opts) here is invalid for a 2-state model.
fn bad_cases() -> Vec<BadCase> {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let d = Options::default;
    let mut v: Vec<BadCase> = Vec::new();
    for m in [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4] {
        let o = if m == Method::Rk4 { rk4() } else { d() };
        v.push(("nan t0", m, (nan, 1.0), [0.0, 0.0], o.clone()));
        v.push(("nan t_end", m, (0.0, nan), [0.0, 0.0], o.clone()));
        v.push(("inf t_end", m, (0.0, inf), [0.0, 0.0], o.clone()));
        v.push(("-inf t0", m, (-inf, 1.0), [0.0, 0.0], o.clone()));
        v.push(("inf both", m, (inf, inf), [0.0, 0.0], o.clone()));
        v.push(("backward grid increasing", m, (1.0, 0.0), [0.0, 0.0], o.clone().grid(vec![0.2, 0.5])));
        v.push(("empty", m, (1.0, 1.0), [0.0, 0.0], o.clone()));
        v.push(("-0 span", m, (0.0, -0.0), [0.0, 0.0], o.clone()));
        v.push(("nan x0", m, (0.0, 1.0), [nan, 0.0], o.clone()));
        v.push(("inf x0", m, (0.0, 1.0), [0.0, inf], o.clone()));
        for tol in [nan, -1.0, inf, -1e-300] {
            v.push((Box::leak(format!("rtol={tol}").into_boxed_str()), m, (0.0, 1.0), [0.0, 0.0], o.clone().rtol(tol)));
            v.push((Box::leak(format!("atol={tol}").into_boxed_str()), m, (0.0, 1.0), [0.0, 0.0], o.clone().atol(tol)));
            v.push((
                Box::leak(format!("atolpc={tol}").into_boxed_str()),
                m,
                (0.0, 1.0),
                [0.0, 0.0],
                o.clone().atol(Tolerance::PerComponent(vec![1e-6, tol])),
            ));
            v.push((
                Box::leak(format!("rtolpc={tol}").into_boxed_str()),
                m,
                (0.0, 1.0),
                [0.0, 0.0],
                o.clone().rtol(Tolerance::PerComponent(vec![tol, 1e-6])),
            ));
        }
        v.push(("atol len 1", m, (0.0, 1.0), [0.0, 0.0], o.clone().atol(Tolerance::PerComponent(vec![1e-6]))));
        v.push(("atol len 3", m, (0.0, 1.0), [0.0, 0.0], o.clone().atol(Tolerance::PerComponent(vec![1e-6; 3]))));
        v.push(("rtol len 0", m, (0.0, 1.0), [0.0, 0.0], o.clone().rtol(Tolerance::PerComponent(vec![]))));
        v.push(("max_step 0", m, (0.0, 1.0), [0.0, 0.0], o.clone().max_step(0.0)));
        v.push(("max_step nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().max_step(nan)));
        v.push(("max_step -1", m, (0.0, 1.0), [0.0, 0.0], o.clone().max_step(-1.0)));
        v.push(("min > max", m, (0.0, 1.0), [0.0, 0.0], o.clone().max_step(0.1).min_step(0.2)));
        v.push(("min nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().min_step(nan)));
        v.push(("bad uniform grid 0", m, (0.0, 1.0), [0.0, 0.0], o.clone().uniform_grid(0.0, 1.0, 0.0)));
        v.push(("bad uniform grid nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().uniform_grid(0.0, 1.0, nan)));
        v.push((
            "uniform grid backward on a forward span",
            m,
            (0.0, 1.0),
            [0.0, 0.0],
            o.clone().uniform_grid(1.0, 0.0, 0.1),
        ));
        v.push(("grid before span", m, (0.0, 1.0), [0.0, 0.0], o.clone().grid(vec![-1.0, 0.5])));
        v.push(("grid after span", m, (0.0, 1.0), [0.0, 0.0], o.clone().grid(vec![0.5, 2.0])));
        v.push(("grid nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().grid(vec![0.5, nan])));
        v.push(("grid unsorted", m, (0.0, 1.0), [0.0, 0.0], o.clone().grid(vec![0.7, 0.5])));
        v.push(("uniform grid outside span", m, (0.0, 1.0), [0.0, 0.0], o.clone().uniform_grid(0.0, 2.0, 0.5)));
        v.push(("rtol=atol=0", m, (0.0, 1.0), [0.0, 0.0], o.clone().rtol(0.0).atol(0.0)));
        v.push((
            "rtol=atol=0 pc",
            m,
            (0.0, 1.0),
            [0.0, 0.0],
            o.clone().rtol(Tolerance::PerComponent(vec![1e-6, 0.0])).atol(Tolerance::PerComponent(vec![1e-6, 0.0])),
        ));
        v.push(("chatter span nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().chatter_span(nan)));
    }
    v.push(("rk4 without fixed_step", Method::Rk4, (0.0, 1.0), [0.0, 0.0], d()));
    v.push(("rk4 fixed 0", Method::Rk4, (0.0, 1.0), [0.0, 0.0], d().fixed_step(0.0)));
    v.push(("rk4 fixed nan", Method::Rk4, (0.0, 1.0), [0.0, 0.0], d().fixed_step(nan)));
    v.push(("rk4 fixed -1", Method::Rk4, (0.0, 1.0), [0.0, 0.0], d().fixed_step(-1.0)));
    v
}

#[test]
fn setup_errors_with_zero_evaluations_static() {
    let mut bad = Vec::new();
    for (what, m, span, x0, opts) in bad_cases() {
        for guarded in [false, true] {
            let model = Counted::<2>::new(guarded);
            let r = solve_stiff(&model, m, span, SVector::from(x0), &opts);
            let calls = model.calls.load(Ordering::SeqCst);
            let ok = matches!(r, Err(SolveError::Setup(_))) && calls == 0;
            if !ok {
                bad.push(format!(
                    "{what} {m:?} guarded={guarded}: calls={calls} {:?}",
                    r.as_ref().err().map(|e| e.setup_error().is_some())
                ));
            }
            // through the explicit-only entry point as well
            if m != Method::Ros4 {
                let model = Counted::<2>::new(guarded);
                let r = crate::common::solve(&model, m, span, SVector::from(x0), &opts);
                let calls = model.calls.load(Ordering::SeqCst);
                if !(matches!(r, Err(SolveError::Setup(_))) && calls == 0) {
                    bad.push(format!("solve_stiff(): {what} {m:?} guarded={guarded}: calls={calls}"));
                }
            }
        }
    }
    assert!(bad.is_empty(), "not refused at setup:\n{}", bad.join("\n"));
}

#[test]
fn setup_errors_zero_dimensional_and_wrong_length() {
    let mut bad = Vec::new();
    for m in [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4] {
        let o = if m == Method::Rk4 { rk4() } else { Options::default() };
        for guarded in [false, true] {
            // Const<0>
            let model = Counted::<0>::new(guarded);
            let r = solve_stiff(&model, m, (0.0, 1.0), SVector::<f64, 0>::zeros(), &o);
            let calls = model.calls.load(Ordering::SeqCst);
            if !(matches!(r, Err(SolveError::Setup(_))) && calls == 0) {
                bad.push(format!("Const<0> {m:?} guarded={guarded}: calls={calls} ok={}", r.is_ok()));
            }
            // Dyn(0), and wrong-length x0
            for (n, len) in [(0, 0), (2, 1), (2, 3), (2, 0), (0, 1)] {
                let model = CountedDyn { n, x0_len: len, guarded, calls: AtomicUsize::new(0) };
                let r = solve_stiff(&model, m, (0.0, 1.0), DVector::zeros(model.x0_len), &o);
                let calls = model.calls.load(Ordering::SeqCst);
                if !(matches!(r, Err(SolveError::Setup(_))) && calls == 0) {
                    bad.push(format!("Dyn({n}) x0 len {len} {m:?} guarded={guarded}: calls={calls} ok={}", r.is_ok()));
                }
            }
            // per-component tolerance of a Dyn model of the wrong length
            let model = CountedDyn { n: 2, x0_len: 2, guarded, calls: AtomicUsize::new(0) };
            let r = solve_stiff(
                &model,
                m,
                (0.0, 1.0),
                DVector::zeros(2),
                &o.clone().rtol(Tolerance::PerComponent(vec![1e-6; 3])),
            );
            if !(matches!(r, Err(SolveError::Setup(_))) && model.calls.load(Ordering::SeqCst) == 0) {
                bad.push(format!("Dyn(2) rtol len 3 {m:?} guarded={guarded}"));
            }
            // a sane Dyn(2) run succeeds (the harness is right)
            let model = CountedDyn { n: 2, x0_len: 2, guarded: false, calls: AtomicUsize::new(0) };
            assert!(solve_stiff(&model, m, (0.0, 1.0), DVector::zeros(2), &o).is_ok(), "{m:?}: sane run failed");
        }
    }
    assert!(bad.is_empty(), "not refused at setup:\n{}", bad.join("\n"));
}

#[test]
fn setup_sane_runs_are_ok() {
    for m in [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4] {
        let o = if m == Method::Rk4 { rk4() } else { Options::default() };
        for guarded in [false, true] {
            let model = Counted::<2>::new(guarded);
            let r = solve_stiff(&model, m, (0.0, 1.0), SVector::from([0.0, 0.0]), &o);
            assert!(r.is_ok(), "{m:?} guarded={guarded}: {:?}", r.err().map(|e| e.to_string()));
        }
    }
}

/// Guard declarations that are invalid on their face (no evaluation needed).
#[test]
fn setup_bad_declarations_with_zero_evaluations() {
    let decls: Vec<(&str, Guard)> = vec![
        ("gradient index past the state", Guard::switching("s").affine(vec![(5, 1.0)])),
        ("nan gradient", Guard::switching("s").affine(vec![(0, f64::NAN)])),
        ("inf gradient", Guard::switching("s").affine(vec![(0, f64::INFINITY)])),
        ("zero gradient", Guard::switching("s").affine(vec![(0, 0.0)])),
        ("empty gradient", Guard::switching("s").affine(vec![])),
    ];
    let mut bad = Vec::new();
    for (what, g) in decls {
        for m in [Method::Dopri5, Method::Ros4] {
            let mut model = Counted::<2>::new(false);
            model.guards.add(g.clone());
            let r = solve_stiff(&model, m, (0.0, 1.0), SVector::from([1.0, 0.0]), &Options::default());
            let calls = model.calls.load(Ordering::SeqCst);
            if !(matches!(r, Err(SolveError::Setup(_))) && calls == 0) {
                bad.push(format!("{what} {m:?}: calls={calls} ok={} {:?}", r.is_ok(), r.err().map(|e| e.to_string())));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// A zero-dimensional model with guards: the dimension error comes back
/// before the model or its guards are evaluated (a regression test: the check
/// lived only in the integrator, after the guard checks at t0).
#[test]
fn a_zero_dimensional_model_with_guards_is_refused_before_any_evaluation() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    struct Empty {
        guards: Guards,
        calls: AtomicUsize,
    }
    impl Model for Empty {
        type N = nalgebra::Dyn;
        fn dim(&self) -> nalgebra::Dyn {
            nalgebra::Dyn(0)
        }
        fn rhs(&self, _t: f64, _x: &nalgebra::DVector<f64>, _mode: &Mode, _dx: &mut nalgebra::DVector<f64>) {
            self.calls.fetch_add(1, Ordering::Relaxed);
        }
        fn guards(&self) -> Guards {
            self.guards.clone()
        }
        fn guard(&self, _id: GuardId, t: f64, _x: &nalgebra::DVector<f64>, _mode: &Mode) -> f64 {
            self.calls.fetch_add(1, Ordering::Relaxed);
            t - 0.5
        }
    }
    let mut guards = Guards::new();
    guards.add(Guard::observer("half"));
    let model = Empty { guards, calls: AtomicUsize::new(0) };
    let e =
        solve_stiff(&model, Method::Dopri5, (0.0, 1.0), nalgebra::DVector::zeros(0), &Options::default()).unwrap_err();
    assert!(
        matches!(e.setup_error(), Some(filippov::SetupError::DimensionMismatch { expected: 1, got: 0, .. })),
        "{e:?}"
    );
    assert_eq!(model.calls.load(Ordering::Relaxed), 0);
}

#[test]
fn a_grid_set_after_an_invalid_uniform_grid_request_replaces_it() {
    let mut opts = Options::default().uniform_grid(0.0, 1.0, -1.0);
    assert!(opts.grid_error().is_some());
    opts = opts.grid(vec![0.0, 0.5, 1.0]);
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.1, 0.0);
    let sol = solve_stiff(&model, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    assert_eq!(sol.t, vec![0.0, 0.5, 1.0]);
}

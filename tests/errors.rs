//! Bad input and failures mid-run come back as typed errors, never as a
//! panic, and a mid-run failure keeps the trajectory computed so far.

use filippov::{Incomplete, Method, Mode, Model, Options, RunError, SetupError, SolveError, SolveResult, solve};
use filippov_problems::{Exponential, Oscillator, OscillatorBank};
use nalgebra::{Const, DVector, DefaultAllocator, Dim, SVector, allocator::Allocator};

fn osc() -> Oscillator {
    Oscillator { omega: 1.0 }
}

fn x0() -> SVector<f64, 2> {
    SVector::from([1.0, 0.0])
}

/// A setup error: it comes back before any step, with no trajectory.
fn setup_err<N: Dim>(r: SolveResult<N>) -> SetupError
where
    DefaultAllocator: Allocator<N>,
{
    match r {
        Err(SolveError::Setup(e)) => e,
        Err(SolveError::Run(inc)) => panic!("expected a setup error, got the run error {}", inc.error),
        Ok(_) => panic!("expected a setup error"),
    }
}

/// A run error: the run started, and stopped at a finite time with the
/// trajectory up to there.
fn run_err<N: Dim>(r: SolveResult<N>) -> Box<Incomplete<N>>
where
    DefaultAllocator: Allocator<N>,
{
    match r {
        Err(SolveError::Run(inc)) => {
            assert!(inc.error.t().is_finite(), "{:?}", inc.error);
            inc
        }
        Err(SolveError::Setup(e)) => panic!("expected a run error, got the setup error {e}"),
        Ok(_) => panic!("expected a run error"),
    }
}

/// The `filippov::Error` of a failed run, through `?`.
fn via_question_mark<N: Dim>(r: SolveResult<N>) -> Result<(), filippov::Error>
where
    DefaultAllocator: Allocator<N>,
{
    r?;
    Ok(())
}

#[test]
fn bad_time_spans() {
    let o = Options::default();
    for method in [Method::Dopri5, Method::Dop853] {
        assert!(matches!(
            setup_err(solve(osc(), method, (1.0, 1.0), x0(), &o)),
            SetupError::EmptyOrReversedSpan { .. }
        ));
        assert!(
            matches!(setup_err(solve(osc(), method, (1.0, 0.0), x0(), &o)), SetupError::EmptyOrReversedSpan { t0, t_end } if t0 == 1.0 && t_end == 0.0)
        );
        assert!(matches!(
            setup_err(solve(osc(), method, (f64::NAN, 1.0), x0(), &o)),
            SetupError::NonFiniteTime { what: "t0", .. }
        ));
        assert!(matches!(
            setup_err(solve(osc(), method, (0.0, f64::INFINITY), x0(), &o)),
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
        let e = setup_err(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), o));
        assert!(matches!(e, SetupError::InvalidTolerance { .. }), "{o:?}: {e:?}");
    }
    let e = setup_err(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default().atol(vec![1e-9; 3])));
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
        let e = setup_err(solve(osc(), Method::Dop853, (0.0, 1.0), x0(), o));
        assert!(matches!(e, SetupError::InvalidStep { .. }), "{o:?}: {e:?}");
    }
    // RK4 needs a step size
    let e = setup_err(solve(osc(), Method::Rk4, (0.0, 1.0), x0(), &Options::default()));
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
        let e = setup_err(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default().grid(g)));
        assert!(matches!(e, SetupError::InvalidGrid { reason, .. } if reason == why), "{e:?}");
    }
}

#[test]
fn bad_initial_states() {
    let e = setup_err(solve(osc(), Method::Dopri5, (0.0, 1.0), SVector::from([f64::NAN, 0.0]), &Options::default()));
    assert!(matches!(e, SetupError::NonFiniteInitialState { component: 0, .. }));
    // a run-time-sized model handed a state of the wrong length
    let bank = OscillatorBank { n: 3 };
    let r = solve(bank, Method::Dopri5, (0.0, 1.0), DVector::zeros(5), &Options::default());
    assert_eq!(setup_err(r), SetupError::DimensionMismatch { what: "initial state", expected: 6, got: 5 });
}

/// y' = −y, but the model returns NaN from t = 1 on (say, a table lookup
/// that runs out).
struct BreaksAtOne;

impl Model for BreaksAtOne {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = if t < 1.0 { -x[0] } else { f64::NAN };
    }
}

#[test]
fn nan_from_model_mid_run_keeps_trajectory() {
    for method in [Method::Dopri5, Method::Dop853] {
        let r = solve(BreaksAtOne, method, (0.0, 3.0), SVector::from([1.0]), &Options::default());
        let inc = run_err(r);
        match inc.error {
            RunError::NonFiniteDerivative { t, component: 0 } => assert!(t <= 1.0 && t > 0.99, "{method:?}: t = {t}"),
            ref e => panic!("{method:?}: unexpected {e:?}"),
        }
        let (t_last, x_last) = inc.solution.last().unwrap();
        assert!(t_last > 0.99 && t_last < 1.0);
        assert!((x_last[0] - (-t_last).exp()).abs() < 1e-5);
        assert!(inc.to_string().contains("trajectory kept up to"));
    }
    // Fixed-step RK4 cannot shrink the step: it reports at once.
    let r = solve(BreaksAtOne, Method::Rk4, (0.0, 3.0), SVector::from([1.0]), &Options::default().fixed_step(0.1));
    assert!(matches!(run_err(r).error, RunError::NonFiniteDerivative { t, .. } if t < 1.0 && t > 0.85));
}

/// y' = y², y(0) = 1: blows up at t = 1.
struct BlowUp;

impl Model for BlowUp {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = x[0] * x[0];
    }
}

#[test]
fn step_size_underflow_near_blow_up() {
    let r = solve(BlowUp, Method::Dopri5, (0.0, 2.0), SVector::from([1.0]), &Options::default().min_step(1e-6));
    let inc = run_err(r);
    match inc.error {
        RunError::StepSizeUnderflow { t, h, h_min } => {
            assert!(t < 1.0 && t > 0.99, "t = {t}");
            assert!(h < h_min && h_min == 1e-6);
        }
        e => panic!("unexpected {e:?}"),
    }
    assert!(inc.solution.len() > 10);
}

#[test]
fn too_many_steps_keeps_what_was_done() {
    let r = solve(
        Exponential { lambda: -1.0 },
        Method::Dopri5,
        (0.0, 100.0),
        SVector::from([1.0]),
        &Options::default().max_steps(10).max_step(0.1),
    );
    let inc = run_err(r);
    assert!(matches!(inc.error, RunError::TooManySteps { max_steps: 10, .. }));
    assert_eq!(inc.solution.len(), 11); // t0 plus 10 accepted steps
    assert_eq!(inc.solution.stats.steps, 10);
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
    let e = setup_err(solve(Misnamed, Method::Dopri5, (0.0, 1.0), x0(), &Options::default()));
    assert!(matches!(e, SetupError::DimensionMismatch { what: "state names", .. }));
}

/// Issue 9: each error names the real cause.
mod causes {
    use super::*;
    use filippov_problems::CoulombOscillator;

    fn belt(fc: f64, fs: f64) -> CoulombOscillator {
        CoulombOscillator::new(1.0, 1.0, 0.0, fc, fs, 0.0)
    }

    #[test]
    fn nan_parameter_in_a_model_with_guards_is_a_non_finite_derivative() {
        // at rest on the surface at t0: the two side fields are NaN (was
        // RepellingSurface at t0)
        for x0 in [SVector::from([0.5, 0.0]), SVector::from([0.5, 0.3])] {
            let e = run_err(solve(belt(f64::NAN, f64::NAN), Method::Dopri5, (0.0, 5.0), x0, &Options::default())).error;
            assert!(matches!(e, RunError::NonFiniteDerivative { .. }), "{x0:?}: {e:?}");
        }
    }

    #[test]
    fn nan_static_friction_is_a_non_finite_derivative() {
        // stuck at t0 (|k x| < Fs would hold it): the sticking law's bound is
        // NaN, so the sliding field is (was SingularSliding)
        let e = run_err(solve(
            belt(0.4, f64::NAN),
            Method::Dopri5,
            (0.0, 5.0),
            SVector::from([0.1, 0.0]),
            &Options::default(),
        ))
        .error;
        assert!(matches!(e, RunError::NonFiniteDerivative { t, .. } if t == 0.0), "{e:?}");
    }

    #[test]
    fn zero_atol_with_a_zero_state_is_an_invalid_tolerance() {
        let e = setup_err(solve(
            osc(),
            Method::Dopri5,
            (0.0, 1.0),
            SVector::from([0.0, 0.0]),
            &Options::default().atol(0.0),
        ));
        assert!(matches!(e, SetupError::InvalidTolerance { what, .. } if what.starts_with("atol")), "{e:?}");
    }

    #[test]
    fn unattainable_rtol_is_an_invalid_tolerance() {
        let e =
            setup_err(solve(osc(), Method::Dop853, (0.0, 1.0), x0(), &Options::default().rtol(1e-300).atol(1e-300)));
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
        let e = setup_err(r);
        assert!(matches!(e, SetupError::DimensionMismatch { expected: 1, got: 0, .. }), "{e:?}");
    }
}

/// The error kinds: when they happen, what they carry, how they chain.
mod kinds {
    use super::*;
    use std::cell::Cell;
    use std::error::Error as _;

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
                let _ = setup_err(solve(Counting(&calls), method, (0.0, 1.0), x, o));
                let _ = setup_err(filippov::solve_stiff(Counting(&calls), method, (0.0, 1.0), x, o));
            }
        }
        let _ = setup_err(solve(Counting(&calls), Method::Dopri5, (1.0, 0.0), x, &Options::default()));
        assert_eq!(calls.get(), 0, "a setup error evaluates nothing");
    }

    #[test]
    fn the_implicit_method_needs_solve_stiff() {
        let e = setup_err(solve(
            Exponential { lambda: -1.0 },
            Method::Ros4,
            (0.0, 1.0),
            SVector::from([1.0]),
            &Options::default(),
        ));
        assert_eq!(e, SetupError::NeedsSolveStiff { method: Method::Ros4 });
        assert!(e.to_string().contains("solve_stiff"), "{e}");
        let sol = filippov::solve_stiff(
            Exponential { lambda: -1.0 },
            Method::Ros4,
            (0.0, 1.0),
            SVector::from([1.0]),
            &Options::default(),
        )
        .unwrap();
        assert!((sol.last().unwrap().1[0] - (-1.0f64).exp()).abs() < 1e-4);
    }

    #[test]
    fn every_run_error_has_a_finite_time() {
        let mut errors: Vec<RunError> = Vec::new();
        for method in [Method::Dopri5, Method::Dop853] {
            errors
                .push(run_err(solve(BreaksAtOne, method, (0.0, 3.0), SVector::from([1.0]), &Options::default())).error);
            let o = Options::default().min_step(1e-6);
            errors.push(run_err(solve(BlowUp, method, (0.0, 2.0), SVector::from([1.0]), &o)).error);
            let o = Options::default().max_steps(3);
            errors.push(run_err(solve(osc(), method, (0.0, 10.0), x0(), &o)).error);
        }
        let belt = filippov_problems::CoulombOscillator::new(1.0, 1.0, 0.0, f64::NAN, f64::NAN, 0.0);
        errors.push(
            run_err(solve(belt, Method::Dopri5, (0.0, 5.0), SVector::from([0.5, 0.0]), &Options::default())).error,
        );
        for e in &errors {
            assert!(e.t().is_finite(), "{e:?}");
            let top: filippov::Error = e.clone().into();
            assert_eq!(top.t(), Some(e.t()));
            assert_eq!(top.to_string(), e.to_string());
        }
    }

    #[test]
    fn question_mark_works_into_the_library_error_and_box_dyn_error() {
        let r = solve(BreaksAtOne, Method::Dopri5, (0.0, 3.0), SVector::from([1.0]), &Options::default());
        let e = via_question_mark(r).unwrap_err();
        assert!(matches!(e, filippov::Error::Run(RunError::NonFiniteDerivative { .. })), "{e:?}");
        let r = solve(BreaksAtOne, Method::Dopri5, (1.0, 0.0), SVector::from([1.0]), &Options::default());
        let e = via_question_mark(r).unwrap_err();
        assert!(matches!(e, filippov::Error::Setup(SetupError::EmptyOrReversedSpan { .. })), "{e:?}");

        fn boxed() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
            solve(BreaksAtOne, Method::Dopri5, (0.0, 3.0), SVector::from([1.0]), &Options::default())?;
            Ok(())
        }
        let e = boxed().unwrap_err();
        assert!(e.to_string().contains("non-finite derivative") && e.to_string().contains("trajectory kept"), "{e}");
        // the run error is the source, and the partial trajectory is there
        let run = e.source().and_then(|s| s.downcast_ref::<RunError>()).expect("a RunError source");
        assert!(run.t() > 0.99);
        let inc = e.downcast_ref::<SolveError<Const<1>>>().and_then(|s| s.solution()).expect("the trajectory");
        assert!(!inc.is_empty());
    }

    #[test]
    fn the_source_of_an_output_error_is_the_io_error() {
        let sol = solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default()).unwrap();
        let e = sol.write_csv("/nonexistent-dir/x.csv").unwrap_err();
        assert_eq!(e.path(), std::path::Path::new("/nonexistent-dir/x.csv"));
        assert!(e.to_string().starts_with("cannot write /nonexistent-dir/x.csv"), "{e}");
        let io = e.source().and_then(|s| s.downcast_ref::<std::io::Error>()).expect("an io::Error source");
        assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
        assert_eq!(e.io_error().kind(), std::io::ErrorKind::NotFound);
        // through the library error the chain is the same (transparent)
        let top: filippov::Error = e.clone().into();
        assert_eq!(top.to_string(), e.to_string());
        let io = top.source().and_then(|s| s.downcast_ref::<std::io::Error>()).expect("an io::Error source");
        assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
        assert_eq!(top, filippov::Error::Output(e));
    }
}

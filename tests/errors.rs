//! Bad input and failures mid-run come back as typed errors, never as a
//! panic, and a mid-run failure keeps the trajectory computed so far.

use filippov::{Error, Method, Mode, Model, Options, solve};
use filippov_problems::{Exponential, Oscillator, OscillatorBank};
use nalgebra::{Const, DVector, SVector};

fn osc() -> Oscillator {
    Oscillator { omega: 1.0 }
}

fn x0() -> SVector<f64, 2> {
    SVector::from([1.0, 0.0])
}

fn err_of(r: filippov::SolveResult<Const<2>>) -> Error {
    r.expect_err("expected an error").error
}

#[test]
fn bad_time_spans() {
    let o = Options::default();
    for method in [Method::Dopri5, Method::Dop853] {
        assert!(matches!(err_of(solve(osc(), method, (1.0, 1.0), x0(), &o)), Error::EmptyOrReversedSpan { .. }));
        assert!(
            matches!(err_of(solve(osc(), method, (1.0, 0.0), x0(), &o)), Error::EmptyOrReversedSpan { t0, t_end } if t0 == 1.0 && t_end == 0.0)
        );
        assert!(matches!(
            err_of(solve(osc(), method, (f64::NAN, 1.0), x0(), &o)),
            Error::NonFiniteTime { what: "t0", .. }
        ));
        assert!(matches!(
            err_of(solve(osc(), method, (0.0, f64::INFINITY), x0(), &o)),
            Error::NonFiniteTime { what: "t_end", .. }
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
        let e = err_of(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), o));
        assert!(matches!(e, Error::InvalidTolerance { .. }), "{o:?}: {e:?}");
    }
    let e = err_of(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default().atol(vec![1e-9; 3])));
    assert_eq!(e, Error::DimensionMismatch { what: "atol", expected: 2, got: 3 });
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
        let e = err_of(solve(osc(), Method::Dop853, (0.0, 1.0), x0(), o));
        assert!(matches!(e, Error::InvalidStep { .. }), "{o:?}: {e:?}");
    }
    // RK4 needs a step size
    let e = err_of(solve(osc(), Method::Rk4, (0.0, 1.0), x0(), &Options::default()));
    assert!(matches!(e, Error::InvalidStep { .. }));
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
        let e = err_of(solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default().grid(g)));
        assert!(matches!(e, Error::InvalidGrid { reason, .. } if reason == why), "{e:?}");
    }
}

#[test]
fn bad_initial_states() {
    let e = err_of(solve(osc(), Method::Dopri5, (0.0, 1.0), SVector::from([f64::NAN, 0.0]), &Options::default()));
    assert!(matches!(e, Error::NonFiniteInitialState { component: 0, .. }));
    // a run-time-sized model handed a state of the wrong length
    let bank = OscillatorBank { n: 3 };
    let r = solve(bank, Method::Dopri5, (0.0, 1.0), DVector::zeros(5), &Options::default());
    assert_eq!(r.unwrap_err().error, Error::DimensionMismatch { what: "initial state", expected: 6, got: 5 });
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
        let inc = r.unwrap_err();
        match inc.error {
            Error::NonFiniteDerivative { t, component: 0 } => assert!(t <= 1.0 && t > 0.99, "{method:?}: t = {t}"),
            ref e => panic!("{method:?}: unexpected {e:?}"),
        }
        let (t_last, x_last) = inc.solution.last().unwrap();
        assert!(t_last > 0.99 && t_last < 1.0);
        assert!((x_last[0] - (-t_last).exp()).abs() < 1e-5);
        assert!(inc.to_string().contains("trajectory kept up to"));
    }
    // Fixed-step RK4 cannot shrink the step: it reports at once.
    let r = solve(BreaksAtOne, Method::Rk4, (0.0, 3.0), SVector::from([1.0]), &Options::default().fixed_step(0.1));
    assert!(matches!(r.unwrap_err().error, Error::NonFiniteDerivative { t, .. } if t < 1.0 && t > 0.85));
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
    let inc = r.unwrap_err();
    match inc.error {
        Error::StepSizeUnderflow { t, h, h_min } => {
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
    let inc = r.unwrap_err();
    assert!(matches!(inc.error, Error::TooManySteps { max_steps: 10, .. }));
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
    let e = err_of(solve(Misnamed, Method::Dopri5, (0.0, 1.0), x0(), &Options::default()));
    assert!(matches!(e, Error::DimensionMismatch { what: "state names", .. }));
}

/// Issue 9: each error names the real cause.
mod causes {
    use super::*;
    use filippov::{Dopri5, Integrator};
    use filippov_problems::CoulombOscillator;

    fn belt(fc: f64, fs: f64) -> CoulombOscillator {
        CoulombOscillator::new(1.0, 1.0, 0.0, fc, fs, 0.0)
    }

    #[test]
    fn nan_parameter_in_a_model_with_guards_is_a_non_finite_derivative() {
        // at rest on the surface at t0: the two side fields are NaN (was
        // RepellingSurface at t0)
        for x0 in [SVector::from([0.5, 0.0]), SVector::from([0.5, 0.3])] {
            let e = err_of(solve(belt(f64::NAN, f64::NAN), Method::Dopri5, (0.0, 5.0), x0, &Options::default()));
            assert!(matches!(e, Error::NonFiniteDerivative { .. }), "{x0:?}: {e:?}");
        }
    }

    #[test]
    fn nan_static_friction_is_a_non_finite_derivative() {
        // stuck at t0 (|k x| < Fs would hold it): the sticking law's bound is
        // NaN, so the sliding field is (was SingularSliding)
        let e = err_of(solve(
            belt(0.4, f64::NAN),
            Method::Dopri5,
            (0.0, 5.0),
            SVector::from([0.1, 0.0]),
            &Options::default(),
        ));
        assert!(matches!(e, Error::NonFiniteDerivative { t, .. } if t == 0.0), "{e:?}");
    }

    #[test]
    fn zero_atol_with_a_zero_state_is_an_invalid_tolerance() {
        let e =
            err_of(solve(osc(), Method::Dopri5, (0.0, 1.0), SVector::from([0.0, 0.0]), &Options::default().atol(0.0)));
        assert!(matches!(e, Error::InvalidTolerance { what, .. } if what.starts_with("atol")), "{e:?}");
    }

    #[test]
    fn unattainable_rtol_is_an_invalid_tolerance() {
        let e = err_of(solve(osc(), Method::Dop853, (0.0, 1.0), x0(), &Options::default().rtol(1e-300).atol(1e-300)));
        assert!(matches!(e, Error::InvalidTolerance { what, .. } if what.starts_with("rtol")), "{e:?}");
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
        let e = r.expect_err("no state").error;
        assert!(matches!(e, Error::DimensionMismatch { expected: 1, got: 0, .. }), "{e:?}");
    }

    #[test]
    fn restart_with_a_non_finite_state_is_refused() {
        let mut integ = Integrator::<_, Dopri5<_>>::new(osc(), Mode::smooth(), 0.0, x0(), &Options::default()).unwrap();
        integ.step(1.0).unwrap();
        let bad = SVector::from([f64::NAN, 0.0]);
        let e = integ.restart(0.5, &bad, Mode::smooth()).unwrap_err();
        assert!(matches!(e, Error::NonFiniteState { component: 0, .. }), "{e:?}");
        let e = integ.restart(f64::INFINITY, &x0(), Mode::smooth()).unwrap_err();
        assert!(matches!(e, Error::NonFiniteTime { .. }), "{e:?}");
    }
}

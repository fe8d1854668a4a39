//! The public API's promises: what is `Send`/`Sync`, what generic code
//! needs, `solve` from any thread, comparisons and ordering of the public
//! records, and every error type through `?`.
//!
//! The generic entry points are called on two concrete types
//! (`Oscillator`, `OscillatorBank`: a constant and a run-time dimension);
//! everything else runs through `common::solve` (behind `DynModel`, one
//! engine copy per dimension: the test binary's build time).

use std::error::Error as StdError;
use std::sync::Arc;

use filippov::elements::{DeadZone, Friction, HysteresisRelayBlock, Quantizer, Relay, Saturation};
use filippov::nalgebra::allocator::Allocator;
use filippov::nalgebra::{Const, DVector, DefaultAllocator, Dim, Dyn, SVector};
use filippov::{
    Direction, Error, Event, EventKind, Guard, GuardId, Guards, Incomplete, Method, Mode, Model, Options, OutputError,
    RunError, Semantics, SetupError, Solution, SolveError, SolveResult, State, Stats,
};
use filippov_problems::{
    CoulombOscillator, FrictionChain, Oscillator, OscillatorBank, Pendulum, RelayFeedback, SlidingModeController,
    StribeckBelt, WorkedModel, WorkedModelTanh,
};

use crate::common::*;

#[test]
fn results_options_errors_and_models_are_send_and_sync() {
    assert_send_sync::<Options>();
    assert_send_sync::<Semantics>();
    assert_send_sync::<Method>();
    assert_send_sync::<Solution<Const<2>>>();
    assert_send_sync::<Solution<Dyn>>();
    assert_send_sync::<Stats>();
    assert_send_sync::<Event>();
    assert_send_sync::<EventKind>();
    assert_send_sync::<Error>();
    assert_send_sync::<SetupError>();
    assert_send_sync::<RunError>();
    assert_send_sync::<OutputError>();
    assert_send_sync::<Incomplete<Const<2>>>();
    assert_send_sync::<Incomplete<Dyn>>();
    assert_send_sync::<SolveError<Const<2>>>();
    assert_send_sync::<SolveError<Dyn>>();
    // the built-in models
    assert_send_sync::<WorkedModelTanh>();
    assert_send_sync::<WorkedModel>();
    assert_send_sync::<CoulombOscillator>();
    assert_send_sync::<StribeckBelt>();
    assert_send_sync::<RelayFeedback>();
    assert_send_sync::<SlidingModeController>();
    assert_send_sync::<Pendulum>();
    assert_send_sync::<FrictionChain>();
    assert_send_sync::<Oscillator>();
    assert_send_sync::<OscillatorBank>();
}

/// `?` into `Box<dyn Error + Send + Sync>` needs the error to be `'static`
/// and thread-safe: it is, with its partial trajectory.
#[test]
fn solve_errors_go_into_box_dyn_error() {
    fn run() -> Result<Solution<Const<2>>, Box<dyn std::error::Error + Send + Sync>> {
        Ok(solve(
            Oscillator { omega: 1.0 },
            Method::Dopri5,
            (1.0, 1.0),
            SVector::from([1.0, 0.0]),
            &Options::default(),
        )?)
    }
    let e = run().unwrap_err();
    assert!(e.to_string().contains("is empty"), "{e}");
    assert!(matches!(e.downcast_ref::<SolveError<Const<2>>>(), Some(SolveError::Setup(_))));
}

/// Generic code over any dimension needs only vectors of it
/// (`Allocator<N>`), not `N × N` matrices, for the explicit methods.
fn final_state<M: Model>(model: M, x0: State<M::N>, t_end: f64) -> Result<State<M::N>, SolveError<M::N>>
where
    DefaultAllocator: Allocator<M::N>,
{
    let opts = Options::default().rtol(1e-10).atol(1e-12);
    let sol = filippov::solve(model, Method::Dopri5, (0.0, t_end), x0, &opts)?;
    Ok(sol.last().expect("a point").1.clone())
}

/// The same bound, with the dimension as the parameter.
fn is_unit_bound<N: Dim>(x: &State<N>) -> bool
where
    DefaultAllocator: Allocator<N>,
{
    x.amax() <= 1.0 + 1e-9
}

#[test]
fn a_generic_caller_needs_only_vector_storage() {
    let x = final_state(Oscillator { omega: 1.0 }, SVector::from([1.0, 0.0]), std::f64::consts::PI).unwrap();
    assert!((x[0] + 1.0).abs() < 1e-8 && is_unit_bound(&x));
    let bank = OscillatorBank { n: 3 };
    let mut x0 = DVector::zeros(6);
    x0[0] = 1.0;
    let x = final_state(bank, x0, 1.0).unwrap();
    assert!((x[0] - 1.0f64.cos()).abs() < 1e-8 && is_unit_bound(&x));
    // the implicit method is refused there, before anything runs
    let opts = Options::default();
    let r = filippov::solve(Oscillator { omega: 1.0 }, Method::Ros4, (0.0, 1.0), SVector::from([1.0, 0.0]), &opts);
    assert!(matches!(r, Err(SolveError::Setup(SetupError::NeedsSolveStiff { method: Method::Ros4 }))));
}

#[test]
fn solve_runs_on_many_threads_with_shared_options_and_model() {
    let opts = Options::default().rtol(1e-8).atol(1e-10).uniform_grid(0.0, 20.0, 0.5);
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.15, 0.0);
    let lesson = WorkedModelTanh::default();
    let reference = solve(&model, Method::Dop853, (0.0, 20.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    let lesson_reference =
        solve(&lesson, Method::Dopri5, (0.0, 20.0), SVector::from(WorkedModelTanh::X0), &opts).unwrap();
    let (opts, model, lesson) = (&opts, &model, &lesson);
    let results: Vec<(Solution<Const<2>>, Solution<Const<2>>)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..4)
            .map(|_| {
                s.spawn(move || {
                    let a = solve(model, Method::Dop853, (0.0, 20.0), SVector::from([1.0, 0.0]), opts).unwrap();
                    let b =
                        solve(lesson, Method::Dopri5, (0.0, 20.0), SVector::from(WorkedModelTanh::X0), opts).unwrap();
                    (a, b)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("no panic")).collect()
    });
    for (a, b) in &results {
        // deterministic: the same answer on every thread
        assert_eq!(a.t, reference.t);
        assert_eq!(a.x, reference.x);
        assert_eq!(a.events, reference.events);
        assert_eq!(a.stats, reference.stats);
        assert_eq!(b.x, lesson_reference.x);
    }
    // a solution moves to another thread, an error too
    let sol = results.into_iter().next().unwrap().0;
    let n = std::thread::spawn(move || sol.len()).join().unwrap();
    assert_eq!(n, reference.len());
    let err = solve(model, Method::Dopri5, (0.0, 20.0), SVector::from([f64::NAN, 0.0]), opts).unwrap_err();
    let msg = std::thread::spawn(move || err.to_string()).join().unwrap();
    assert!(msg.contains("not finite"), "{msg}");
}

// At compile time: the results, errors, declarations, options and element
// blocks can be shared between threads.
const _: () = assert_send_sync::<Solution<Dyn>>();
const _: () = assert_send_sync::<Incomplete<Dyn>>();
const _: () = assert_send_sync::<SolveError<Dyn>>();
const _: () = assert_send_sync::<SolveError<Const<3>>>();
const _: () = assert_send_sync::<Error>();
const _: () = assert_send_sync::<SetupError>();
const _: () = assert_send_sync::<RunError>();
const _: () = assert_send_sync::<OutputError>();
const _: () = assert_send_sync::<Guards>();
const _: () = assert_send_sync::<Guard>();
const _: () = assert_send_sync::<GuardId>();
const _: () = assert_send_sync::<Event>();
const _: () = assert_send_sync::<filippov::Options>();
const _: () = assert_send_sync::<Saturation>();
const _: () = assert_send_sync::<DeadZone>();
const _: () = assert_send_sync::<Relay>();
const _: () = assert_send_sync::<HysteresisRelayBlock>();
const _: () = assert_send_sync::<Friction>();
const _: () = assert_send_sync::<Quantizer>();
const _: () = assert_send_sync::<CoulombOscillator>();
// a Mode is handed to the model by reference inside one run; it must at
// least move between threads (a user may build one per worker)
const _: () = assert_send::<Mode>();

#[test]
fn solve_from_many_threads_on_a_shared_guarded_model_gives_identical_answers() {
    let model = Arc::new(CoulombOscillator::new(1.0, 1.0, 0.05, 0.3, 0.5, 0.2));
    let o = Arc::new(opts().dense_output(true));
    let reference = solve(&*model, Method::Dopri5, (0.0, 20.0), x0(), &o).unwrap();
    let handles: Vec<_> = (0..8)
        .map(|i| {
            let (model, o) = (Arc::clone(&model), Arc::clone(&o));
            std::thread::spawn(move || {
                let method = if i % 2 == 0 { Method::Dopri5 } else { Method::Ros4 };
                (method, solve_stiff(&*model, method, (0.0, 20.0), x0(), &o).unwrap())
            })
        })
        .collect();
    for h in handles {
        let (method, sol) = h.join().unwrap();
        if method == Method::Dopri5 {
            assert_eq!(sol.t, reference.t);
            assert_eq!(sol.x, reference.x);
            assert_eq!(sol.events, reference.events);
        }
        assert_eq!(sol.guard_name(model.slip()), Some("slip"));
        assert!(sol.events_of(model.slip()).count() > 0);
    }
}

#[test]
fn event_guard_comparisons_and_ordering() {
    let mut g = Guards::new();
    let a = g.add(Guard::terminal("a").affine(vec![(0, 1.0)]).direction(Direction::Falling));
    let b = g.add(Guard::observer("b").affine(vec![(1, 1.0)]));
    assert!(a < b, "handles order by index");
    assert_eq!(a.to_string(), "0");
    assert_eq!(b.to_string(), "1");
    let g2 = g.clone();
    let model = M2::new(
        move || g2.clone(),
        |_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        },
        move |id, _t, x, _m| {
            if id == a {
                x[0]
            } else if id == b {
                x[1]
            } else {
                f64::NAN
            }
        },
    );
    let sol = solve(&model, Method::Dop853, (0.0, 10.0), x0(), &opts()).unwrap();
    let (t_stop, which) = sol.terminated.expect("terminated");
    assert_eq!(which, a);
    assert!((t_stop - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    assert!(sol.events.iter().all(|e| e.guard == a || e.guard == b));
    assert_eq!(sol.events_of(a).count(), 1);
    assert_eq!(sol.events.last().unwrap().kind, EventKind::Terminal);
    // eval past the terminal event: None
    assert_eq!(sol.last().unwrap().0, t_stop);
}

/// A generic user function over any dimension calling `solve`: compiles
/// with only `Allocator<N>`.
fn generic_final<M: Model>(m: M, x: State<M::N>) -> Option<State<M::N>>
where
    filippov::nalgebra::DefaultAllocator: filippov::nalgebra::allocator::Allocator<M::N>,
{
    filippov::solve(m, Method::Dopri5, (0.0, 1.0), x, &opts()).ok().and_then(|s| s.last().map(|(_, x)| x.clone()))
}

#[test]
fn generic_callers_over_dyn_and_const() {
    assert!(generic_final(Oscillator { omega: 1.0 }, x0()).is_some());
    let m = filippov_problems::OscillatorBank { n: 1 };
    assert!(generic_final(filippov_problems::OscillatorBank { n: 1 }, DVector::from_vec(vec![1.0, 0.0])).is_some());
    // wrong Dyn length: a typed setup error
    let e = setup_error(solve(&m, Method::Dopri5, (0.0, 1.0), DVector::from_vec(vec![1.0]), &opts()));
    assert!(matches!(e, SetupError::DimensionMismatch { expected: 2, got: 1, .. }), "{e:?}");
}

#[test]
fn question_mark_into_boxed_errors_for_every_error_type() {
    fn run_const() -> Result<(), Box<dyn StdError + Send + Sync>> {
        let _sol = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (1.0, 1.0), x0(), &opts())?;
        Ok(())
    }
    fn run_dyn() -> Result<(), Box<dyn StdError + Send + Sync>> {
        let m = filippov_problems::OscillatorBank { n: 1 };
        let _sol = solve(&m, Method::Dopri5, (0.0, 1.0), DVector::from_vec(vec![f64::NAN, 0.0]), &opts())?;
        Ok(())
    }
    fn run_top() -> Result<(), Error> {
        let _sol = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 1.0), x0(), &opts().max_steps(1))?;
        Ok(())
    }
    fn run_top_boxed() -> Result<(), Box<dyn StdError + Send + Sync + 'static>> {
        run_top()?;
        Ok(())
    }
    let e = run_const().unwrap_err();
    assert!(e.downcast_ref::<SolveError<Const<2>>>().is_some());
    let e = run_dyn().unwrap_err();
    let se = e.downcast_ref::<SolveError<Dyn>>().expect("SolveError<Dyn>");
    assert!(matches!(se.setup_error(), Some(SetupError::NonFiniteInitialState { component: 0, .. })));
    assert!(matches!(run_top(), Err(Error::Run(RunError::TooManySteps { .. }))));
    assert!(run_top_boxed().unwrap_err().downcast_ref::<Error>().is_some());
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
fn question_mark_works_into_the_library_error_and_box_dyn_error() {
    let r = solve(BreaksAtOne, Method::Dopri5, (0.0, 3.0), SVector::from([1.0]), &Options::default());
    let e = via_question_mark(r).unwrap_err();
    assert!(matches!(e, filippov::Error::Run(RunError::NonFiniteDerivative { .. })), "{e:?}");
    let r = solve(BreaksAtOne, Method::Dopri5, (1.0, 1.0), SVector::from([1.0]), &Options::default());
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

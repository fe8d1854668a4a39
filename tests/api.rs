//! The public API's promises: what is `Send`/`Sync`, what generic code
//! needs, `solve` from any thread.

use filippov::nalgebra::{Const, DVector, DefaultAllocator, Dim, Dyn, SVector, allocator::Allocator};
use filippov::{
    Error, Event, EventKind, Incomplete, Method, Model, Options, OutputError, RunError, Semantics, SetupError,
    Solution, SolveError, State, Stats, solve,
};
use filippov_problems::{
    CoulombOscillator, FrictionChain, Oscillator, OscillatorBank, Pendulum, RelayFeedback, SlidingModeController,
    StribeckBelt, WorkedModel, WorkedModelTanh,
};

fn assert_send_sync<T: Send + Sync>() {}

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
            (1.0, 0.0),
            SVector::from([1.0, 0.0]),
            &Options::default(),
        )?)
    }
    let e = run().unwrap_err();
    assert!(e.to_string().contains("empty or reversed"), "{e}");
    assert!(matches!(e.downcast_ref::<SolveError<Const<2>>>(), Some(SolveError::Setup(_))));
}

/// Generic code over any dimension needs only vectors of it
/// (`Allocator<N>`), not `N × N` matrices, for the explicit methods.
fn final_state<M: Model>(model: M, x0: State<M::N>, t_end: f64) -> Result<State<M::N>, SolveError<M::N>>
where
    DefaultAllocator: Allocator<M::N>,
{
    let opts = Options::default().rtol(1e-10).atol(1e-12);
    let sol = solve(model, Method::Dopri5, (0.0, t_end), x0, &opts)?;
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
    let r = solve(Oscillator { omega: 1.0 }, Method::Ros4, (0.0, 1.0), SVector::from([1.0, 0.0]), &opts);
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

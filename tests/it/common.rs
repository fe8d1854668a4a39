//! Helpers shared by the test modules: closure models, the counting model
//! `M2`, the option sets, small constructors, and the unwrapping of results.
#![allow(dead_code)]

/// Observed orders `log(e_i / e_{i+1}) / log(h_i / h_{i+1})` of a sweep.
pub fn observed_orders(h: &[f64], err: &[f64]) -> Vec<f64> {
    h.windows(2).zip(err.windows(2)).map(|(h, e)| (e[0] / e[1]).ln() / (h[0] / h[1]).ln()).collect()
}

/// Least-squares slope of `ln y` against `ln x`.
pub fn log_log_slope(x: &[f64], y: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

use std::sync::atomic::{AtomicUsize, Ordering};

use filippov::State;
use nalgebra::DefaultAllocator;
use nalgebra::allocator::Allocator;

/// [`filippov::solve`] on the model behind a trait object.
///
/// Why: the engine is generic over the model, and release-optimizing one
/// copy of it per test model (about 55 types × 4 methods) was most of the
/// test binary's build time. Behind [`filippov::DynModel`] every model of one state
/// dimension shares one copy. The engine's code and numbers are the same;
/// `api.rs` keeps calling the generic entry points on concrete types.
pub fn solve<M: Model>(
    model: M,
    method: filippov::Method,
    t_span: (f64, f64),
    x0: State<M::N>,
    opts: &Options,
) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    filippov::solve(filippov::DynModel::new(&model), method, t_span, x0, opts)
}

/// [`filippov::solve_stiff`] on the model behind a trait object (see [`solve`]).
pub fn solve_stiff<M: Model>(
    model: M,
    method: filippov::Method,
    t_span: (f64, f64),
    x0: State<M::N>,
    opts: &Options,
) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N> + Allocator<M::N, M::N>,
{
    filippov::solve_stiff(filippov::DynModel::new(&model), method, t_span, x0, opts)
}

use filippov::{
    Event, EventKind, Guard, GuardId, Guards, Incomplete, Mode, Model, Options, SetupError, SolveError, SolveResult,
};
use filippov_problems::Oscillator;
use nalgebra::{Const, SVector};

/// Right-hand side of a closure model (boxed: every test's closures share
/// one model type per dimension).
pub type Rhs<const D: usize> = Box<dyn Fn(f64, &SVector<f64, D>, &Mode, &mut SVector<f64, D>) + Send + Sync>;
/// Guard function of a closure model, by handle.
pub type GuardById<const D: usize> = Box<dyn Fn(GuardId, f64, &SVector<f64, D>, &Mode) -> f64 + Send + Sync>;

/// A model written as closures, so that a reproduction is a few lines:
/// `Closure::new(|t, x, m, dx| ..).with_guards(vec![..], |i, t, x, m| ..)`.
/// It is the library's [`filippov::ModelFn`] with boxed closures, built
/// through [`ClosureExt`] with guards by index (the low-level path: the
/// closures read the mode with `sgn_at(i)`).
pub type Closure<const D: usize> = filippov::ModelFn<Const<D>, Rhs<D>, GuardById<D>, filippov::NoJacobian<Const<D>>>;

/// The test-suite spelling of [`Closure`]'s construction.
pub trait ClosureExt<const D: usize>: Sized {
    /// A model without guards.
    fn new(rhs: impl Fn(f64, &SVector<f64, D>, &Mode, &mut SVector<f64, D>) + Send + Sync + 'static) -> Self;
    /// Guards declared in index order, their values by index.
    fn with_guards(
        self,
        guards: Vec<Guard>,
        guard: impl Fn(usize, f64, &SVector<f64, D>, &Mode) -> f64 + Send + Sync + 'static,
    ) -> Self;
}

impl<const D: usize> ClosureExt<D> for Closure<D> {
    fn new(rhs: impl Fn(f64, &SVector<f64, D>, &Mode, &mut SVector<f64, D>) + Send + Sync + 'static) -> Self {
        let rhs: Rhs<D> = Box::new(rhs);
        let none: GuardById<D> = Box::new(|_, _, _, _| f64::NAN);
        filippov::ModelFn::new(rhs).guard_fn(none)
    }

    fn with_guards(
        self,
        guards: Vec<Guard>,
        guard: impl Fn(usize, f64, &SVector<f64, D>, &Mode) -> f64 + Send + Sync + 'static,
    ) -> Self {
        let by_id: GuardById<D> = Box::new(move |id, t, x, m| guard(id.index(), t, x, m));
        // a declaration in index order (the closures use indices)
        self.declare(guards.into_iter().collect()).guard_fn(by_id)
    }
}

/// The adaptive methods every guarantee is tested with.
pub const METHODS: [filippov::Method; 3] = [filippov::Method::Dopri5, filippov::Method::Dop853, filippov::Method::Ros4];

/// Distance in units in the last place between two finite doubles of the same sign.
pub fn ulps(a: f64, b: f64) -> u64 {
    let (ia, ib) = (a.to_bits() as i64, b.to_bits() as i64);
    (ia - ib).unsigned_abs()
}

/// `method_tests!(name: test => Method, ...)`: a module `name` with one
/// test per listed method, each calling `super::name(method)`, so a report
/// shows which method fails (the body of [`per_method!`] and
/// [`per_method_ulp!`]).
macro_rules! method_tests {
    ($name:ident: $($test:ident => $method:ident),*) => {
        mod $name {
            $(
                #[test]
                fn $test() { super::$name(filippov::Method::$method) }
            )*
        }
    };
}

/// `per_method! { name, ... }`: for each `fn name(method: Method)`, a module
/// `name` with one test per adaptive method (`dopri5`, `dop853`, `ros4`,
/// `rodas5p`).
macro_rules! per_method {
    ($($name:ident),* $(,)?) => {
        $( method_tests!($name: dopri5 => Dopri5, dop853 => Dop853, ros4 => Ros4, rodas5p => Rodas5P); )*
    };
}

/// `per_method_ulp! { name, ... }`: [`per_method!`] without Rodas5P, for
/// tests that assert event times or states to a few ulp on motion that
/// DP5, DOP853 and Ros4 integrate to rounding (constant or linear fields,
/// fixed steps ending on a zero). Rodas5P's stage sums (coefficients up to
/// 112) leave about 1e-14 relative per step on such motion, so a zero meant
/// to sit exactly on a step end lands tens of ulp beside it; its event
/// guarantees are checked by the tests of `per_method!` and, with
/// tolerances from its order, in `stiff.rs`.
macro_rules! per_method_ulp {
    ($($name:ident),* $(,)?) => {
        $( method_tests!($name: dopri5 => Dopri5, dop853 => Dop853, ros4 => Ros4); )*
    };
}

/// The run error of a run that must stop mid-run, at a finite time, with
/// the trajectory up to there (a setup error or a finished run fails the
/// test, naming what came back instead).
pub fn run_error<N: nalgebra::Dim>(r: SolveResult<N>) -> Box<Incomplete<N>>
where
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    match r {
        Err(SolveError::Run(inc)) => {
            assert!(inc.error.t().is_finite(), "a run error at a non-finite time: {:?}", inc.error);
            inc
        }
        Err(SolveError::Setup(e)) => panic!("a run error expected, got the setup error {e}"),
        Ok(sol) => panic!("a run error expected, the run finished ({} points)", sol.len()),
    }
}

/// The setup error of a run that must be refused before any step (a run
/// error or a finished run fails the test).
pub fn setup_error<N: nalgebra::Dim>(r: SolveResult<N>) -> SetupError
where
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    match r {
        Err(SolveError::Setup(e)) => e,
        Err(SolveError::Run(inc)) => panic!("a setup error expected, got the run error {}", inc.error),
        Ok(sol) => panic!("a setup error expected, the run finished ({} points)", sol.len()),
    }
}

/// `ok!(result, what)`: the solution of a run that must finish; otherwise
/// the test fails naming `what`, the error and the events so far.
macro_rules! ok {
    ($r:expr, $what:expr) => {
        match $r {
            Ok(s) => s,
            Err(filippov::SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(filippov::SolveError::Run(inc)) => {
                panic!("{:?}: {:?} after events {:?}", $what, inc.error, $crate::common::evs(&inc.solution.events))
            }
        }
    };
}

/// The event engine's usual tolerances (issue 8): rtol 1e-10, atol 1e-12.
pub fn opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

/// Tight tolerances for closed-form comparisons: rtol 1e-12, atol 1e-14.
pub fn tight() -> Options {
    Options::default().rtol(1e-12).atol(1e-14)
}

pub fn v1(x: f64) -> SVector<f64, 1> {
    SVector::from([x])
}

pub fn v2(a: f64, b: f64) -> SVector<f64, 2> {
    SVector::from([a, b])
}

/// The oscillator's usual start (1, 0).
pub fn x0() -> SVector<f64, 2> {
    SVector::from([1.0, 0.0])
}

/// The unit oscillator x'' = −x.
pub fn osc() -> Oscillator {
    Oscillator { omega: 1.0 }
}

/// Times, guard indices and kinds of a run's events (for comparisons and
/// messages).
pub fn evs(events: &[Event]) -> Vec<(f64, usize, EventKind)> {
    events.iter().map(|e| (e.t, e.guard.index(), e.kind)).collect()
}

/// The next double above `x` (x finite, ≥ 0).
pub fn next_up(x: f64) -> f64 {
    f64::from_bits(x.to_bits() + 1)
}

/// The spacing of the doubles at `|t|`.
pub fn ulp(t: f64) -> f64 {
    let t = t.abs();
    f64::from_bits(t.to_bits() + 1) - t
}

pub fn strictly_increasing(t: &[f64]) -> bool {
    t.windows(2).all(|w| w[0] < w[1])
}

/// Compiles only for `Send + Sync` types (`const _: () = assert_send_sync::<T>();`).
pub const fn assert_send_sync<T: Send + Sync>() {}
/// Compiles only for `Send` types.
pub const fn assert_send<T: Send>() {}

pub type Rhs2 = Box<dyn Fn(f64, &SVector<f64, 2>, &Mode, &mut SVector<f64, 2>) + Send + Sync>;
pub type GuardFn2 = Box<dyn Fn(GuardId, f64, &SVector<f64, 2>, &Mode) -> f64 + Send + Sync>;
pub type GuardsFn = Box<dyn Fn() -> Guards + Send + Sync>;

/// A 2-state model from closures by typed handle (`guards()` called per
/// run), counting every evaluation of the model.
pub struct M2 {
    pub rhs: Rhs2,
    pub guard: GuardFn2,
    pub guards: GuardsFn,
    pub rhs_calls: AtomicUsize,
    pub guard_calls: AtomicUsize,
}

impl M2 {
    pub fn new(
        guards: impl Fn() -> Guards + Send + Sync + 'static,
        rhs: impl Fn(f64, &SVector<f64, 2>, &Mode, &mut SVector<f64, 2>) + Send + Sync + 'static,
        guard: impl Fn(GuardId, f64, &SVector<f64, 2>, &Mode) -> f64 + Send + Sync + 'static,
    ) -> Self {
        M2 {
            rhs: Box::new(rhs),
            guard: Box::new(guard),
            guards: Box::new(guards),
            rhs_calls: AtomicUsize::new(0),
            guard_calls: AtomicUsize::new(0),
        }
    }
    /// Model evaluations so far (rhs and guard).
    pub fn evals(&self) -> usize {
        self.rhs_calls.load(Ordering::Relaxed) + self.guard_calls.load(Ordering::Relaxed)
    }
}

impl Model for M2 {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        self.rhs_calls.fetch_add(1, Ordering::Relaxed);
        (self.rhs)(t, x, mode, dx)
    }
    fn guards(&self) -> Guards {
        (self.guards)()
    }
    fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, 2>, mode: &Mode) -> f64 {
        self.guard_calls.fetch_add(1, Ordering::Relaxed);
        (self.guard)(id, t, x, mode)
    }
}

/// A relay oscillator `x'' = −sgn(x)` whose rhs reads `read` and whose
/// declaration is `decl()`, `s` its guard.
pub fn relay_model(decl: impl Fn() -> Guards + Send + Sync + 'static, s: GuardId, read: GuardId) -> M2 {
    M2::new(
        decl,
        move |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -m.sgn(read);
        },
        move |id, _t, x, _m| if id == s { x[0] } else { f64::NAN },
    )
}

/// y' = −y, but the model returns NaN from t = 1 on (say, a table lookup
/// that runs out).
pub struct BreaksAtOne;

impl Model for BreaksAtOne {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = if t < 1.0 { -x[0] } else { f64::NAN };
    }
}

//! The entry points: a [`Run`] driven to its end (one code path with the
//! stepping API).

use nalgebra::{DefaultAllocator, allocator::Allocator};

use crate::method::Method;
use crate::model::{Model, State};
use crate::options::Options;
use crate::outcome::SolveResult;
use crate::run::Run;

/// Integrate `model` over `t_span = (t0, t_end)` from `x0` with an explicit
/// method ([`Method::Rk4`], [`Method::Dopri5`], [`Method::Dop853`]).
///
/// Needs only `DefaultAllocator: Allocator<N>` (vectors of the model's
/// dimension), so generic code over any `N: Dim` can call it. The implicit
/// The implicit [`Method::Ros4`] and [`Method::Rodas5P`] also need `N × N`
/// matrices (their Jacobian): they are refused here with [`SetupError::NeedsSolveStiff`](crate::SetupError::NeedsSolveStiff) before anything runs;
/// call [`solve_stiff`], which takes every method.
///
/// On failure the [`SolveError`](crate::SolveError) says when: [`SolveError::Setup`](crate::SolveError::Setup) (found
/// before the first step, no trajectory) or [`SolveError::Run`](crate::SolveError::Run) (the run
/// stopped at [`RunError::t`](crate::RunError::t), the trajectory up to
/// there is kept in [`Incomplete`](crate::Incomplete)).
///
/// ```
/// use filippov::nalgebra::{Const, SVector};
/// use filippov::{solve, Method, Mode, Model, Options};
///
/// /// x'' = −ω²x
/// struct Oscillator { omega: f64 }
/// impl Model for Oscillator {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
///         (dx[0], dx[1]) = (x[1], -self.omega * self.omega * x[0]);
///     }
/// }
///
/// let model = Oscillator { omega: 2.0 };
/// let opts = Options::default().rtol(1e-10).atol(1e-12).uniform_grid(0.0, 1.0, 0.25);
/// let sol = solve(&model, Method::Dop853, (0.0, 1.0), SVector::from([1.0, 0.0]), &opts).unwrap();
/// assert_eq!(sol.t, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
/// assert!((sol.x[4][0] - 2.0f64.cos()).abs() < 1e-9);
/// ```
///
/// # Errors
///
/// [`SolveError::Setup`](crate::SolveError::Setup) for invalid options, span, grid, initial state or
/// guard declarations, and for an implicit method (use [`solve_stiff`]);
/// [`SolveError::Run`](crate::SolveError::Run) when the run stops early (the [`RunError`](crate::RunError)
/// names the time and cause; the trajectory so far is kept).
#[must_use = "the solution (or why there is none) is returned"]
pub fn solve<M: Model>(
    model: M,
    method: Method,
    t_span: (f64, f64),
    x0: State<M::N>,
    opts: &Options,
) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    let mut run = Run::new(model, method, t_span, x0, opts)?;
    // (an error stays in the run, which hands it over with the trajectory)
    let _ = run.run_to_end();
    run.finish()
}

/// [`solve`] with every method, the implicit [`Method::Ros4`] and
/// [`Method::Rodas5P`] (stiff problems) included. Needs `DefaultAllocator: Allocator<N, N>` as well,
/// for the Jacobian: every concrete dimension (`Const<K>`, `Dyn`) has it.
///
/// ```
/// use filippov::nalgebra::{Const, SVector};
/// use filippov::{solve_stiff, Method, Mode, Model, Options};
///
/// /// x' = λx, stiff for λ = −10⁴
/// struct Decay { lambda: f64 }
/// impl Model for Decay {
///     type N = Const<1>;
///     fn dim(&self) -> Const<1> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _mode: &Mode, dx: &mut SVector<f64, 1>) {
///         dx[0] = self.lambda * x[0];
///     }
/// }
///
/// let opts = Options::default().rtol(1e-8).atol(1e-10);
/// let sol = solve_stiff(Decay { lambda: -1e4 }, Method::Ros4, (0.0, 1.0), SVector::from([1.0]), &opts).unwrap();
/// assert!(sol.last().unwrap().1[0].abs() < 1e-6);
/// ```
///
/// # Errors
///
/// As [`solve`], without the refusal of the implicit methods.
#[must_use = "the solution (or why there is none) is returned"]
pub fn solve_stiff<M: Model>(
    model: M,
    method: Method,
    t_span: (f64, f64),
    x0: State<M::N>,
    opts: &Options,
) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N> + Allocator<M::N, M::N>,
{
    let mut run = Run::new_stiff(model, method, t_span, x0, opts)?;
    let _ = run.run_to_end();
    run.finish()
}

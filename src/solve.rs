//! The entry points: checks, then the event engine (which for a model
//! without guards is a plain step loop).

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::error::{SetupError, SolveError};
use crate::events::run;
use crate::integration::method::{Dop853, Dopri5, Method, Rk4, Ros4, Scheme};
use crate::model::{Model, State};
use crate::options::Options;
use crate::solution::{Incomplete, MAX_STORED_VALUES, SolveResult};

/// Integrate `model` over `t_span = (t0, t_end)` from `x0` with an explicit
/// method ([`Method::Rk4`], [`Method::Dopri5`], [`Method::Dop853`]).
///
/// Needs only `DefaultAllocator: Allocator<N>` (vectors of the model's
/// dimension), so generic code over any `N: Dim` can call it. The implicit
/// [`Method::Ros4`] also needs `N × N` matrices (its Jacobian): it is
/// refused here with [`SetupError::NeedsSolveStiff`] before anything runs;
/// call [`solve_stiff`], which takes every method.
///
/// On failure the [`SolveError`] says when: [`SolveError::Setup`] (found
/// before the first step, no trajectory) or [`SolveError::Run`] (the run
/// stopped at [`RunError::t`](crate::RunError::t), the trajectory up to
/// there is kept in [`Incomplete`]).
///
/// ```
/// use filippov::{solve, Method, Options};
/// use filippov_problems::Oscillator;
/// use filippov::nalgebra::SVector;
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
/// [`SolveError::Setup`] for invalid options, span, grid, initial state or
/// guard declarations, and for [`Method::Ros4`] (use [`solve_stiff`]);
/// [`SolveError::Run`] when the run stops early (the [`RunError`](crate::RunError)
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
    match method {
        Method::Rk4 => solve_with::<M, Rk4<M::N>>(model, t_span, x0, opts),
        Method::Dopri5 => solve_with::<M, Dopri5<M::N>>(model, t_span, x0, opts),
        Method::Dop853 => solve_with::<M, Dop853<M::N>>(model, t_span, x0, opts),
        Method::Ros4 => Err(SetupError::NeedsSolveStiff { method }.into()),
    }
}

/// [`solve`] with every method, the implicit [`Method::Ros4`] (stiff
/// problems) included. Needs `DefaultAllocator: Allocator<N, N>` as well,
/// for the Jacobian: every concrete dimension (`Const<K>`, `Dyn`) has it.
///
/// ```
/// use filippov::{solve_stiff, Method, Options};
/// use filippov_problems::Exponential;
/// use filippov::nalgebra::SVector;
///
/// let opts = Options::default().rtol(1e-8).atol(1e-10);
/// let sol = solve_stiff(Exponential { lambda: -1e4 }, Method::Ros4, (0.0, 1.0), SVector::from([1.0]), &opts).unwrap();
/// assert!(sol.last().unwrap().1[0].abs() < 1e-6);
/// ```
///
/// # Errors
///
/// As [`solve`], without the refusal of [`Method::Ros4`].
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
    match method {
        Method::Ros4 => solve_with::<M, Ros4<M::N>>(model, t_span, x0, opts),
        explicit => solve(model, explicit, t_span, x0, opts),
    }
}

/// The run with one scheme: storage checks, the engine, then a storage
/// overflow (the first cause when it cut the output short).
fn solve_with<M: Model, S: Scheme<M::N>>(
    model: M,
    t_span: (f64, f64),
    x0: State<M::N>,
    opts: &Options,
) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    check_storage(model.dim().value(), opts)?;
    match run::<M, S>(model, t_span, x0, opts) {
        Ok(solution) => match solution.overflow_error() {
            Some(error) => Err(SolveError::Run(Box::new(Incomplete { error, solution }))),
            None => Ok(solution),
        },
        Err(SolveError::Run(mut inc)) => {
            if let Some(error) = inc.solution.overflow_error() {
                inc.error = error;
            }
            Err(SolveError::Run(inc))
        }
        Err(setup) => Err(setup),
    }
}

/// Before anything runs: a kept invalid grid request, and a grid whose
/// states would not fit in [`MAX_STORED_VALUES`].
fn check_storage(n: usize, opts: &Options) -> Result<(), SetupError> {
    opts.check_steps()?;
    if let Some(g) = &opts.grid {
        let values = g.len() as f64 * (n as f64 + 1.0);
        if values > MAX_STORED_VALUES as f64 {
            return Err(SetupError::InvalidGrid {
                index: 0,
                t: g.first().copied().unwrap_or(f64::NAN),
                reason: "whose states would exceed MAX_STORED_VALUES = 2^28 numbers",
                points: Some(g.len() as f64),
            });
        }
    }
    Ok(())
}

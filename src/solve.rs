//! The entry points: checks, then the event engine (which for a model
//! without guards is a plain step loop).

use nalgebra::{DefaultAllocator, Dim, OMatrix, allocator::Allocator};

use crate::error::SetupError;
use crate::events::{Problem, run};
use crate::integration::method::{Dop853, Dopri5, Rk4, Ros4, Scheme};
use crate::method::Method;
use crate::model::{GuardId, Guards, Mode, Model, State};
use crate::options::Options;
use crate::outcome::{SolveError, SolveResult};
use crate::solution::{Incomplete, MAX_STORED_VALUES};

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
    solve_explicit(Problem { model: UnderSemantics::new(model, opts), t_span, x0, opts }, method)
}

/// [`solve`] with every method, the implicit [`Method::Ros4`] (stiff
/// problems) included. Needs `DefaultAllocator: Allocator<N, N>` as well,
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
    let problem = Problem { model: UnderSemantics::new(model, opts), t_span, x0, opts };
    match method {
        Method::Ros4 => {
            check_matrices(problem.model.dim().value())?;
            solve_with::<UnderSemantics<M>, Ros4<M::N>>(problem)
        }
        explicit => solve_explicit(problem, explicit),
    }
}

/// The user's model with the run's semantics stamped on every mode it is
/// handed, so that [`Mode::semantics`] answers inside the model (the engine
/// builds and copies its modes without knowing the model's laws). One store
/// per call; everything else is forwarded.
struct UnderSemantics<M> {
    model: M,
    semantics: crate::options::Semantics,
}

impl<M> UnderSemantics<M> {
    fn new(model: M, opts: &Options) -> Self {
        UnderSemantics { model, semantics: opts.get_semantics() }
    }
}

impl<M: Model> Model for UnderSemantics<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    type N = M::N;
    #[inline]
    fn dim(&self) -> M::N {
        self.model.dim()
    }
    fn state_names(&self) -> Vec<String> {
        self.model.state_names()
    }
    #[inline]
    fn rhs(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        mode.set_semantics(self.semantics);
        self.model.rhs(t, x, mode, dx);
    }
    fn guards(&self) -> Guards {
        self.model.guards()
    }
    #[inline]
    fn guard(&self, id: GuardId, t: f64, x: &State<M::N>, mode: &Mode) -> f64 {
        mode.set_semantics(self.semantics);
        self.model.guard(id, t, x, mode)
    }
    #[inline]
    fn guard_gradient(&self, id: GuardId, t: f64, x: &State<M::N>, mode: &Mode, grad: &mut State<M::N>) -> Option<f64> {
        mode.set_semantics(self.semantics);
        self.model.guard_gradient(id, t, x, mode, grad)
    }
    #[inline]
    fn jacobian(&self, t: f64, x: &State<M::N>, mode: &Mode, jac: &mut OMatrix<f64, M::N, M::N>) -> bool
    where
        DefaultAllocator: Allocator<M::N, M::N>,
    {
        mode.set_semantics(self.semantics);
        self.model.jacobian(t, x, mode, jac)
    }
}

/// The method dispatch of the explicit methods (one monomorphised engine
/// per method); an implicit method is refused.
fn solve_explicit<M: Model>(problem: Problem<'_, M>, method: Method) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    match method {
        Method::Rk4 => solve_with::<M, Rk4<M::N>>(problem),
        Method::Dopri5 => solve_with::<M, Dopri5<M::N>>(problem),
        Method::Dop853 => solve_with::<M, Dop853<M::N>>(problem),
        Method::Ros4 => Err(SetupError::NeedsSolveStiff { method }.into()),
    }
}

/// The run with one scheme: storage checks, the engine, then a storage
/// overflow (the first cause when it cut the output short).
fn solve_with<M: Model, S: Scheme<M::N>>(problem: Problem<'_, M>) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    check_storage(problem.model.dim().value(), problem.opts)?;
    match run::<M, S>(problem) {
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

/// Before the stiff method allocates: its two `n × n` matrices (the
/// Jacobian, the LU factors) within [`MAX_STORED_VALUES`].
fn check_matrices(n: usize) -> Result<(), SetupError> {
    let values = 2.0 * (n as f64) * (n as f64);
    if values > MAX_STORED_VALUES as f64 {
        return Err(SetupError::WorkspaceTooLarge {
            what: "the Jacobian and its LU factors (2 n×n matrices)",
            n,
            values,
            limit: MAX_STORED_VALUES,
        });
    }
    Ok(())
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

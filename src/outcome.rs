//! What a run returns: the [`Solution`], or a [`SolveError`] that says
//! when it failed (before the first step, or at a time `t` with the
//! trajectory so far). Above `solution` and `error`, below the engine and
//! the entry points, so that `error` stays a leaf.

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::error::{Error, RunError, SetupError};
use crate::model::State;
use crate::solution::{Incomplete, Solution};

/// Result of a run: the solution, or why there is none (a setup error, or a
/// run error with the partial solution).
pub type SolveResult<N> = Result<Solution<N>, SolveError<N>>;

/// What [`solve`](crate::solve) returns on failure: the run could not start
/// (no trajectory), or it stopped at a time `t` with everything computed up
/// to there.
///
/// ```
/// use filippov::nalgebra::{Const, SVector};
/// use filippov::{solve, Method, Mode, Model, Options, SetupError, SolveError};
///
/// /// x'' = −x
/// struct Oscillator;
/// impl Model for Oscillator {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
///         (dx[0], dx[1]) = (x[1], -x[0]);
///     }
/// }
///
/// let empty = (1.0, 1.0);
/// let r = solve(Oscillator, Method::Dopri5, empty, SVector::from([1.0, 0.0]), &Options::default());
/// match r {
///     Err(SolveError::Setup(SetupError::EmptyOrReversedSpan { .. })) => {}
///     Err(SolveError::Run(inc)) => panic!("stopped at {}: {}", inc.error.t(), inc.solution.len()),
///     other => panic!("{other:?}"),
/// }
/// ```
#[derive(Debug, Clone)]
pub enum SolveError<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// Found before the first step: nothing was integrated.
    Setup(SetupError),
    /// The run stopped at [`RunError::t`]; the trajectory up to there is
    /// kept.
    Run(Box<Incomplete<N>>),
}

impl<N: Dim> SolveError<N>
where
    DefaultAllocator: Allocator<N>,
{
    /// The setup error, if the run could not start.
    #[must_use]
    pub fn setup_error(&self) -> Option<&SetupError> {
        match self {
            SolveError::Setup(e) => Some(e),
            SolveError::Run(_) => None,
        }
    }

    /// The run error, if the run started and stopped early.
    #[must_use]
    pub fn run_error(&self) -> Option<&RunError> {
        match self {
            SolveError::Setup(_) => None,
            SolveError::Run(inc) => Some(&inc.error),
        }
    }

    /// The partial trajectory of a run that stopped early.
    #[must_use]
    pub fn solution(&self) -> Option<&Solution<N>> {
        match self {
            SolveError::Setup(_) => None,
            SolveError::Run(inc) => Some(&inc.solution),
        }
    }

    /// The stopped run (error and partial trajectory), if the run started.
    #[must_use]
    pub fn into_incomplete(self) -> Option<Box<Incomplete<N>>> {
        match self {
            SolveError::Setup(_) => None,
            SolveError::Run(inc) => Some(inc),
        }
    }

    /// The error without the trajectory.
    #[must_use]
    pub fn error(&self) -> Error {
        match self {
            SolveError::Setup(e) => Error::Setup(e.clone()),
            SolveError::Run(inc) => Error::Run(inc.error.clone()),
        }
    }
}

impl<N: Dim> From<SetupError> for SolveError<N>
where
    DefaultAllocator: Allocator<N>,
{
    fn from(e: SetupError) -> Self {
        SolveError::Setup(e)
    }
}

impl<N: Dim> From<Box<Incomplete<N>>> for SolveError<N>
where
    DefaultAllocator: Allocator<N>,
{
    fn from(inc: Box<Incomplete<N>>) -> Self {
        SolveError::Run(inc)
    }
}

impl<N: Dim> From<SolveError<N>> for Error
where
    DefaultAllocator: Allocator<N>,
{
    fn from(e: SolveError<N>) -> Self {
        match e {
            SolveError::Setup(e) => Error::Setup(e),
            SolveError::Run(inc) => Error::Run(inc.error),
        }
    }
}

impl<N: Dim> std::fmt::Display for SolveError<N>
where
    DefaultAllocator: Allocator<N>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SolveError::Setup(e) => e.fmt(f),
            SolveError::Run(inc) => inc.fmt(f),
        }
    }
}

impl<N: Dim> std::error::Error for SolveError<N>
where
    DefaultAllocator: Allocator<N>,
    State<N>: std::fmt::Debug,
{
    /// A setup error has no source (its message is the whole story); a run
    /// error's source is the [`RunError`] (the message adds where the
    /// trajectory ends).
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SolveError::Setup(e) => e.source(),
            SolveError::Run(inc) => Some(&inc.error),
        }
    }
}

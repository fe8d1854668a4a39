//! Typed errors, split by when they happen. Every variant carries the data
//! needed to understand it (the time, the offending value, the limit); none
//! is a bare string.
//!
//! - [`SetupError`]: the run could not start (invalid options, span, grid,
//!   initial state, guard declarations). Nothing was integrated.
//! - [`RunError`]: the run started and stopped at a time `t`
//!   ([`RunError::t`]); [`solve`](crate::solve) returns it inside
//!   [`Incomplete`](crate::Incomplete) with the trajectory up to `t`.
//! - [`OutputError`]: writing a file failed.
//!
//! [`Error`](enum@Error) is any of the three, for callers that collect them with `?`.
//! [`SolveError`](crate::SolveError) is what [`solve`](crate::solve)
//! returns: a setup error (no trajectory) or a run error with its partial
//! trajectory.
//!
//! ```
//! use filippov::nalgebra::{Const, SVector};
//! use filippov::{solve, Error, Method, Mode, Model, Options, RunError, SetupError, SolveError};
//!
//! /// x' = −x
//! struct Decay;
//! impl Model for Decay {
//!     type N = Const<1>;
//!     fn dim(&self) -> Const<1> { Const }
//!     fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _mode: &Mode, dx: &mut SVector<f64, 1>) { dx[0] = -x[0]; }
//! }
//!
//! let model = Decay;
//! let x0 = SVector::from([1.0]);
//! // found before the first step: nothing was integrated
//! let e = solve(&model, Method::Dopri5, (0.0, 1.0), x0, &Options::default().rtol(-1.0)).unwrap_err();
//! assert!(matches!(e, SolveError::Setup(SetupError::InvalidTolerance { what: "rtol", .. })));
//! // at a time t: the trajectory up to t is kept
//! let e = solve(&model, Method::Dopri5, (0.0, 10.0), x0, &Options::default().max_steps(5)).unwrap_err();
//! let SolveError::Run(inc) = e else { panic!() };
//! assert!(matches!(inc.error, RunError::TooManySteps { max_steps: 5, .. }));
//! assert_eq!(inc.solution.t.last(), Some(&inc.error.t()));
//! // any of them with `?`, as the crate's `Error` (or a `Box<dyn Error>`)
//! fn run() -> Result<(), Error> {
//!     let opts = Options::default().max_step(0.0);
//!     solve(Decay, Method::Dop853, (0.0, 1.0), SVector::from([1.0]), &opts)?;
//!     Ok(())
//! }
//! assert!(matches!(run(), Err(Error::Setup(SetupError::InvalidStep { .. }))));
//! ```

use std::path::{Path, PathBuf};
use std::sync::Arc;

use thiserror::Error;

use crate::display::num;
use crate::method::Method;
use crate::model::GuardId;

/// Why a run could not start: found before the first step, nothing was
/// integrated.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SetupError {
    /// The time span is empty (`t_end == t0`; a span with `t_end < t0` is a
    /// backward run), or a stop time
    /// ([`Run::set_stop_time`](crate::Run::set_stop_time)) lies behind the
    /// run's current time in its direction of integration (`t0` is then
    /// the current time).
    #[error("time span from {t0} to {t_end} is empty, or goes back behind the current time of the run")]
    EmptyOrReversedSpan {
        /// Start of the span.
        t0: f64,
        /// End of the span.
        t_end: f64,
    },

    /// A time in the span is NaN or infinite.
    #[error("time value {value} for {what} is not finite")]
    NonFiniteTime {
        /// Which option, vector or stored quantity is at fault.
        what: &'static str,
        /// The offending value.
        value: f64,
    },

    /// A tolerance is not finite or negative, `rtol` and `atol` are both zero
    /// for a component, `rtol` is below 10 ε (but not 0), or `atol` is 0 while
    /// the whole initial state is 0.
    #[error(
        "invalid tolerance {what} = {value} (component {component}): must be finite and nonnegative, not both zero, rtol 0 or at least 10 ε"
    )]
    InvalidTolerance {
        /// Which option, vector or stored quantity is at fault.
        what: &'static str,
        /// Index of the offending component.
        component: usize,
        /// The offending value.
        value: f64,
    },

    /// A step-size option (`h`, `max_step`, `min_step`, `first_step`, the
    /// tanh width, `chatter_span`, `guard_resolution`) is not finite and
    /// positive, or `min_step > max_step`.
    #[error("invalid step option {what} = {value}")]
    InvalidStep {
        /// Which option, vector or stored quantity is at fault.
        what: &'static str,
        /// The offending value.
        value: f64,
    },

    /// The output grid is invalid: a point is not finite, not sorted or
    /// outside the time span (`index`, `t`); a uniform grid's spacing is not
    /// finite and positive (`t` holds the spacing); or the grid is too large
    /// (`points`: the number of points it would have had, as `f64` because it
    /// may exceed `usize`; see [`MAX_GRID_POINTS`](crate::MAX_GRID_POINTS)
    /// and [`MAX_STORED_VALUES`](crate::MAX_STORED_VALUES)).
    #[error("{}", grid_message(*.index, *.t, .reason, *.points))]
    InvalidGrid {
        /// Index of the offending grid point.
        index: usize,
        /// The offending grid point (the spacing, for a uniform grid).
        t: f64,
        /// What is wrong.
        reason: &'static str,
        /// How many points the grid would have had (`f64`: it may exceed `usize`).
        points: Option<f64>,
    },

    /// A vector handed in does not have the model's dimension.
    #[error("dimension mismatch for {what}: model has {expected} components, got {got}")]
    DimensionMismatch {
        /// Which option, vector or stored quantity is at fault.
        what: &'static str,
        /// The model's dimension.
        expected: usize,
        /// The dimension handed in.
        got: usize,
    },

    /// The initial state holds NaN or infinity.
    #[error("initial state component {component} is not finite ({value})")]
    NonFiniteInitialState {
        /// Index of the offending component.
        component: usize,
        /// The offending value.
        value: f64,
    },

    /// A guard declaration is inconsistent with the model (gradient index
    /// out of range, non-finite coefficient, an affine declaration that the
    /// guard function does not follow at t0).
    #[error("guard {guard} ({name}) is invalid: {reason}")]
    InvalidGuard {
        /// The guard, as this run's declaration hands it out (its index:
        /// [`GuardId::index`]).
        guard: GuardId,
        /// Name of the guard.
        name: String,
        /// What is wrong.
        reason: &'static str,
    },

    /// A backward span (`t_end < t0`) for a model with a unilateral
    /// contact ([`Guard::unilateral`](crate::Guard::unilateral)): a
    /// contact's closing, its force and the Zeno rule are defined in forward
    /// time. Backward, declare the impact as a plain reset guard with the
    /// inverse map.
    #[error(
        "guard {name:?} is a unilateral contact, which cannot run backward (t_end < t0): declare it as a plain reset guard for a backward run"
    )]
    BackwardContact {
        /// The contact's guard name.
        name: String,
    },

    /// [`Options::terminal_after`](crate::Options::terminal_after) names a
    /// guard the model does not declare.
    #[error("terminal_after names guard {name:?}, which the model does not declare")]
    UnknownGuard {
        /// The name given.
        name: String,
    },

    /// The method's work space would hold more numbers than
    /// [`MAX_STORED_VALUES`](crate::MAX_STORED_VALUES): the implicit methods
    /// ([`Method::Ros4`], [`Method::Rodas5P`]) keep two `n × n` matrices (the Jacobian and its LU factors), `2n²`
    /// numbers, so it takes models of up to 11,585 components. Refused
    /// before anything is allocated.
    #[error(
        "{what} of a model with {n} components would hold {} numbers, more than MAX_STORED_VALUES = {limit}",
        num(*.values)
    )]
    WorkspaceTooLarge {
        /// What would be allocated.
        what: &'static str,
        /// The model's dimension.
        n: usize,
        /// How many numbers it would hold (`f64`: it may exceed `usize`).
        values: f64,
        /// The budget in numbers.
        limit: usize,
    },

    /// An implicit method handed to [`solve`](crate::solve), which takes the
    /// explicit methods only: use [`solve_stiff`](crate::solve_stiff).
    #[error(
        "method {} is implicit and needs an N×N Jacobian: call solve_stiff (solve takes rk4, dp5 and dop853)",
        .method.name()
    )]
    NeedsSolveStiff {
        /// The method asked for.
        method: Method,
    },
}

/// Why a run stopped before `t_end`: every variant carries the time `t`
/// it happened at ([`RunError::t`]).
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum RunError {
    /// A state reached mid-run (a restart after an event) holds NaN or
    /// infinity.
    #[error("state component {component} is not finite ({value}) at t = {t}")]
    NonFiniteState {
        /// Time the run stopped at.
        t: f64,
        /// Index of the offending component.
        component: usize,
        /// The offending value.
        value: f64,
    },

    /// The model returned a NaN or infinite derivative at an accepted state
    /// (or at every trial state while the step was cut down repeatedly).
    #[error("model returned a non-finite derivative at t = {t} (component {component})")]
    NonFiniteDerivative {
        /// Time the run stopped at.
        t: f64,
        /// Index of the offending component.
        component: usize,
    },

    /// The Jacobian `∂f/∂x` of the stiff method holds NaN or infinity at
    /// `t` (the model's [`Model::jacobian`](crate::Model::jacobian), or a
    /// forward difference of finite fields that overflowed), while the
    /// field itself is finite.
    #[error("the Jacobian is not finite at t = {t} (entry ({row}, {column}))")]
    NonFiniteJacobian {
        /// Time the run stopped at.
        t: f64,
        /// Row of the first non-finite entry (the component of `f`).
        row: usize,
        /// Column of the first non-finite entry (the component of `x`).
        column: usize,
    },

    /// The step size fell below the smallest admissible step.
    #[error("step size underflow at t = {t}: h = {h:e} < h_min = {h_min:e}")]
    StepSizeUnderflow {
        /// Time the run stopped at.
        t: f64,
        /// The step size the controller proposed.
        h: f64,
        /// The smallest admissible step.
        h_min: f64,
    },

    /// The step budget ran out before `t_end`.
    #[error("too many steps: {max_steps} steps used up at t = {t}")]
    TooManySteps {
        /// Time the run stopped at.
        t: f64,
        /// The step budget ([`Options::max_steps`](crate::Options::max_steps)).
        max_steps: usize,
    },

    /// A guard declaration contradicted by the model mid-run (an affine
    /// guard not zero where its declared gradient places the crossing; an
    /// independent surface whose side changes other components).
    #[error("guard {guard} ({name}) is invalid at t = {t}: {reason}")]
    InvalidGuard {
        /// Time the run stopped at.
        t: f64,
        /// The guard, as this run's declaration hands it out (its index:
        /// [`GuardId::index`]).
        guard: GuardId,
        /// Name of the guard.
        name: String,
        /// What is wrong.
        reason: &'static str,
    },

    /// The model read the mode (`sgn_at(i)`, `is_sliding_at(i)`, `side_at(i)`, or a
    /// handle whose index is past the declaration) for a guard it
    /// does not declare.
    #[error("the model read the mode of guard {index} at t = {t}, but declares {guards} guards")]
    GuardIndexOutOfRange {
        /// Time the run stopped at.
        t: f64,
        /// Index of the guard the model read.
        index: usize,
        /// How many guards the model declares.
        guards: usize,
    },

    /// The model read a discrete memory slot ([`Mode::memory`](crate::Mode::memory))
    /// beyond the memory it declares ([`Model::initial_memory`](crate::Model::initial_memory)).
    #[error("the model read discrete memory slot {index} at t = {t}, but declares {slots} slots")]
    MemoryIndexOutOfRange {
        /// Time the run stopped at.
        t: f64,
        /// The slot the model read.
        index: usize,
        /// How many slots the model declares.
        slots: usize,
    },

    /// A reset map ([`Model::reset`](crate::Model::reset)) left a state
    /// component NaN or infinite. The trajectory up to the event is kept.
    /// (A caller's [`Run::modify`](crate::Run::modify) that does is
    /// [`RunError::NonFiniteState`].)
    #[error("the reset of guard {guard} ({name}) at t = {t} left state component {component} not finite")]
    NonFiniteReset {
        /// Time of the event.
        t: f64,
        /// The reset guard.
        guard: GuardId,
        /// Name of the guard.
        name: String,
        /// The first non-finite component.
        component: usize,
    },

    /// The reset of a unilateral contact (an impact) left its normal
    /// velocity into the obstacle (a restitution map of the wrong sign):
    /// the state would cross the contact's surface, which nothing may. The
    /// trajectory up to the impact is kept.
    #[error("the reset of contact {guard} ({name}) at t = {t} left its normal velocity {velocity} into the obstacle")]
    ResetIntoObstacle {
        /// Time of the impact.
        t: f64,
        /// The contact's guard.
        guard: GuardId,
        /// Name of the guard.
        name: String,
        /// The normal velocity after the reset (negative).
        velocity: f64,
    },

    /// A guard returned NaN or infinity.
    #[error("guard {guard} ({name}) is not finite at t = {t}")]
    NonFiniteGuard {
        /// Time the run stopped at.
        t: f64,
        /// The guard, as this run's declaration hands it out (its index:
        /// [`GuardId::index`]).
        guard: GuardId,
        /// Name of the guard.
        name: String,
    },

    /// [`Model::guard_gradient`](crate::Model::guard_gradient) returned a
    /// NaN or infinite gradient (state part or time part), reported at the
    /// time it was computed.
    #[error("the gradient of guard {guard} ({name}) is not finite at t = {t}")]
    NonFiniteGuardGradient {
        /// Time the gradient was computed at.
        t: f64,
        /// The guard, as this run's declaration hands it out (its index:
        /// [`GuardId::index`]).
        guard: GuardId,
        /// Name of the guard.
        name: String,
    },

    /// Both side fields point away from a switching surface: the forward
    /// solution is not unique (see [`Repelling`](crate::Repelling)).
    #[error("repelling switching surface {guard} ({name}) at t = {t}: forward solution not unique")]
    RepellingSurface {
        /// Time the run stopped at.
        t: f64,
        /// The guard, as this run's declaration hands it out (its index:
        /// [`GuardId::index`]).
        guard: GuardId,
        /// Name of the guard.
        name: String,
    },

    /// Many events at nearly the same instant (chattering or a Zeno
    /// accumulation).
    #[error("chattering of guard {guard} ({name}) at t = {t}: {events} events within {span:e} time units")]
    Chattering {
        /// Time the run stopped at.
        t: f64,
        /// The guard, as this run's declaration hands it out (its index:
        /// [`GuardId::index`]).
        guard: GuardId,
        /// Name of the guard.
        name: String,
        /// Events of one guard within the window.
        events: usize,
        /// Length of the window.
        span: f64,
    },

    /// The event budget ran out.
    #[error("too many events: {max_events} events used up at t = {t}")]
    TooManyEvents {
        /// Time the run stopped at.
        t: f64,
        /// The event budget ([`Options::max_events`](crate::Options::max_events)).
        max_events: usize,
    },

    /// A sign change was seen but its root could not be bracketed.
    #[error("event of guard {guard} ({name}) near t = {t} could not be located")]
    UnlocatedEvent {
        /// Time the run stopped at.
        t: f64,
        /// The guard, as this run's declaration hands it out (its index:
        /// [`GuardId::index`]).
        guard: GuardId,
        /// Name of the guard.
        name: String,
    },

    /// `Options::guard_resolution(Δ)` asked for more samples on one step
    /// than the detection budget
    /// ([`MAX_RESOLUTION_SAMPLES`](crate::MAX_RESOLUTION_SAMPLES)) allows.
    /// Two searches raise it:
    ///
    /// - the zero search of a guard that is not declared affine (its
    ///   value sampled along the step): `guard` is that guard and `t` the
    ///   time up to which it was resolved to `Δ`, somewhere inside the
    ///   step; every zero before `t` was found;
    /// - the sliding-exit scan (the multipliers and attractivities of the
    ///   sliding surfaces sampled along the step, whatever their guards'
    ///   declarations): `guard` is the first sliding surface (by index)
    ///   and `t` the step's start, since the scan is refused before its
    ///   first sample when the step is longer than
    ///   `MAX_RESOLUTION_SAMPLES·Δ`; every exit before `t` was found.
    ///
    /// The run stops at `t` either way. A `max_step` of at most `2¹⁶·Δ`
    /// keeps every step within both budgets.
    #[error(
        "guard {guard} ({name}) cannot be resolved to {} on a step of length {} (its zeros, or its exit from sliding): resolved up to t = {}, the sample budget is exhausted (set max_step to at most 65536 times the resolution)",
        num(*.resolution),
        num(*.step),
        num(*.t)
    )]
    GuardResolutionExceeded {
        /// Time up to which the search was resolved to `Δ` and the run
        /// stops: inside the step for a guard's zero search, the step's
        /// start for a sliding-exit scan.
        t: f64,
        /// The guard whose zero search ran out, or the first sliding
        /// surface of an exit scan, as this run's declaration hands it out
        /// (its index: [`GuardId::index`]).
        guard: GuardId,
        /// Name of the guard.
        name: String,
        /// The requested resolution `Δ`.
        resolution: f64,
        /// The length of the step.
        step: f64,
    },

    /// The sliding motion on a set of surfaces has no well-defined
    /// multiplier (the surfaces are tangent to each other there).
    #[error("sliding on {surfaces} surfaces at t = {t} is singular (no unique multiplier)")]
    SingularSliding {
        /// Time the run stopped at.
        t: f64,
        /// Number of sliding surfaces.
        surfaces: usize,
    },

    /// The sliding motion on `surfaces` surfaces at once, not all of them
    /// declared [`independent`](crate::Guard::independent) with an affine
    /// gradient, would need more numbers than
    /// [`MAX_STORED_VALUES`](crate::MAX_STORED_VALUES): the coupled sliding
    /// field keeps one side field per surface and the `k × k` multiplier
    /// matrix, `k·(n + k)` numbers for `k` surfaces of an `n`-component
    /// model. Refused before any of it is allocated or evaluated (at t0 and
    /// at an event, as soon as the surfaces that will stick are known).
    /// Surfaces that each move only their own components can be declared
    /// `independent()`: their field needs two evaluations and no matrix.
    #[error(
        "sliding on {surfaces} coupled surfaces at t = {} would hold {} numbers (a side field per surface and the {surfaces}×{surfaces} multiplier matrix), more than MAX_STORED_VALUES = {limit}",
        num(*.t),
        num(*.values)
    )]
    SlidingSetTooLarge {
        /// Time the run stopped at.
        t: f64,
        /// Number of surfaces that would slide at once.
        surfaces: usize,
        /// How many numbers the sliding field would hold (`f64`: it may
        /// exceed `usize`).
        values: f64,
        /// The budget in numbers.
        limit: usize,
    },

    /// The run would store more numbers than
    /// [`MAX_STORED_VALUES`](crate::MAX_STORED_VALUES) (trajectory,
    /// dense history or event states): storing stopped at `t`, the solution
    /// holds what fit.
    #[error("output too large at t = {}: the {what} would exceed {limit} stored numbers ({hint})", num(*.t))]
    OutputTooLarge {
        /// Time storing stopped at.
        t: f64,
        /// What overflowed: the trajectory, the dense history or the event states.
        what: &'static str,
        /// The storage budget in stored numbers.
        limit: usize,
        /// What to change.
        hint: &'static str,
    },

    /// The model read the mode (`mode.sgn(id)`, `is_sliding`, `side`) with
    /// a [`GuardId`](crate::GuardId) of another [`Guards`](crate::Guards)
    /// declaration than the one [`Model::guards`](crate::Model::guards)
    /// returned (an element block built against another `Guards`, a handle
    /// kept from another model).
    #[error(
        "the model read the mode of a guard handle from another Guards declaration (index {guard} there) at t = {t}; \
         build every handle from the Guards that Model::guards returns"
    )]
    ForeignGuardHandle {
        /// Time the run stopped at.
        t: f64,
        /// The foreign handle the model read (it names a guard of the
        /// other declaration, none of this run's).
        guard: GuardId,
    },

    /// An internal consistency check of the solver failed at `t` (a bug:
    /// please report it with the model).
    #[error("internal error at t = {t}: {what}")]
    Internal {
        /// Time the run stopped at.
        t: f64,
        /// Which check failed.
        what: &'static str,
    },
}

/// `$body` with `$t` bound to the time of the [`RunError`] `$e` (by
/// reference, as `$e` is borrowed): the one list of which variants carry a
/// time (all of them), for reading it and for mapping it (a backward run).
macro_rules! run_error_time {
    ($e:expr, $t:ident => $body:expr) => {
        match $e {
            RunError::NonFiniteState { $t, .. }
            | RunError::NonFiniteDerivative { $t, .. }
            | RunError::NonFiniteJacobian { $t, .. }
            | RunError::StepSizeUnderflow { $t, .. }
            | RunError::TooManySteps { $t, .. }
            | RunError::InvalidGuard { $t, .. }
            | RunError::GuardIndexOutOfRange { $t, .. }
            | RunError::MemoryIndexOutOfRange { $t, .. }
            | RunError::NonFiniteReset { $t, .. }
            | RunError::ResetIntoObstacle { $t, .. }
            | RunError::NonFiniteGuard { $t, .. }
            | RunError::NonFiniteGuardGradient { $t, .. }
            | RunError::RepellingSurface { $t, .. }
            | RunError::Chattering { $t, .. }
            | RunError::TooManyEvents { $t, .. }
            | RunError::UnlocatedEvent { $t, .. }
            | RunError::GuardResolutionExceeded { $t, .. }
            | RunError::SingularSliding { $t, .. }
            | RunError::SlidingSetTooLarge { $t, .. }
            | RunError::OutputTooLarge { $t, .. }
            | RunError::ForeignGuardHandle { $t, .. }
            | RunError::Internal { $t, .. } => $body,
        }
    };
}
pub(crate) use run_error_time;

impl RunError {
    /// The time the run stopped at (finite: the last time the run reached,
    /// or the located time of the event that failed).
    #[must_use]
    pub fn t(&self) -> f64 {
        run_error_time!(self, t => *t)
    }
}

fn grid_message(index: usize, t: f64, reason: &str, points: Option<f64>) -> String {
    match points {
        Some(p) => format!("output grid invalid: it would have {} points, {reason}", num(p)),
        None => format!("output grid invalid at index {index} (t = {}): {reason}", num(t)),
    }
}

/// Writing an output file failed. A failed write leaves no partial file:
/// output goes to a temporary file beside [`path`](OutputError::path),
/// renamed onto it only when complete. The underlying [`std::io::Error`] is
/// the [`source`](std::error::Error::source).
///
/// `Clone` (the I/O error is shared); two output errors are equal when
/// their paths, I/O error kinds and messages are.
#[derive(Debug, Clone)]
pub struct OutputError {
    path: PathBuf,
    source: Arc<std::io::Error>,
}

impl std::fmt::Display for OutputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write {}: {}", self.path.display(), self.source)
    }
}

impl std::error::Error for OutputError {
    /// The [`std::io::Error`] itself (not the `Arc` that shares it), so that
    /// `downcast_ref::<std::io::Error>()` finds it.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&*self.source)
    }
}

impl OutputError {
    /// The error of writing `path`.
    pub fn new(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        OutputError { path: path.as_ref().to_path_buf(), source: Arc::new(source) }
    }

    /// The file asked for.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The underlying I/O error.
    #[must_use]
    pub fn io_error(&self) -> &std::io::Error {
        &self.source
    }
}

impl PartialEq for OutputError {
    fn eq(&self, other: &Self) -> bool {
        self.path == other.path
            && self.source.kind() == other.source.kind()
            && self.source.to_string() == other.source.to_string()
    }
}

/// Any error of the library: a run that could not start, a run that
/// stopped, a file that could not be written. Every kind converts into it
/// with `?` (a [`SolveError`](crate::SolveError) drops its partial trajectory on the way).
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// The run could not start.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// The run stopped at a time `t`.
    #[error(transparent)]
    Run(#[from] RunError),
    /// Writing a file failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl Error {
    /// The time of a run error.
    #[must_use]
    pub fn t(&self) -> Option<f64> {
        match self {
            Error::Run(e) => Some(e.t()),
            _ => None,
        }
    }
}

//! Typed errors. Every variant carries the data needed to understand it
//! (the time, the offending value, the limit); none is a bare string.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use thiserror::Error;

/// Why a run could not start or could not finish.
///
/// Errors raised before the first step (bad tolerances, a reversed span, a
/// wrong-sized initial state) come back from the constructors; errors raised
/// mid-run come back inside [`Incomplete`](crate::Incomplete) together with the
/// trajectory computed up to that point.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// The time span is empty (`t_end == t0`) or reversed (`t_end < t0`).
    #[error("time span [{t0}, {t_end}] is empty or reversed: filippov integrates forward in time")]
    EmptyOrReversedSpan { t0: f64, t_end: f64 },

    /// A time in the span or the output grid is NaN or infinite.
    #[error("time value {value} for {what} is not finite")]
    NonFiniteTime { what: &'static str, value: f64 },

    /// A tolerance is not finite or not positive (`atol` may be zero if `rtol` is positive).
    #[error("invalid tolerance {what} = {value} (component {component}): must be finite and positive")]
    InvalidTolerance { what: &'static str, component: usize, value: f64 },

    /// A step-size option (`h`, `max_step`, `min_step`, `first_step`) is not finite and positive,
    /// or `min_step > max_step`.
    #[error("invalid step option {what} = {value}")]
    InvalidStep { what: &'static str, value: f64 },

    /// The output grid is invalid: a point is not finite, not sorted or
    /// outside the time span (`index`, `t`); a uniform grid's spacing is not
    /// finite and positive (`t` holds the spacing); or the grid is too large
    /// (`points`: the number of points it would have had, as `f64` because it
    /// may exceed `usize`; see [`MAX_GRID_POINTS`](crate::options::MAX_GRID_POINTS)
    /// and [`MAX_STORED_VALUES`](crate::solution::MAX_STORED_VALUES)).
    #[error("{}", grid_message(*.index, *.t, .reason, *.points))]
    InvalidGrid { index: usize, t: f64, reason: &'static str, points: Option<f64> },

    /// The run would store more numbers than
    /// [`MAX_STORED_VALUES`](crate::solution::MAX_STORED_VALUES) (trajectory,
    /// dense history or event states): storing stopped at `t`, the solution
    /// holds what fit.
    #[error("output too large at t = {}: the {what} would exceed {limit} stored numbers ({hint})", crate::display::num(*.t))]
    OutputTooLarge { t: f64, what: &'static str, limit: usize, hint: &'static str },

    /// A vector handed in does not have the model's dimension.
    #[error("dimension mismatch for {what}: model has {expected} components, got {got}")]
    DimensionMismatch { what: &'static str, expected: usize, got: usize },

    /// The initial state holds NaN or infinity.
    #[error("initial state component {component} is not finite ({value})")]
    NonFiniteInitialState { component: usize, value: f64 },

    /// A state handed to the integrator mid-run (a restart) holds NaN or
    /// infinity.
    #[error("state component {component} is not finite ({value}) at t = {t}")]
    NonFiniteState { t: f64, component: usize, value: f64 },

    /// The model returned a NaN or infinite derivative at an accepted state
    /// (or at every trial state while the step was cut down repeatedly).
    #[error("model returned a non-finite derivative at t = {t} (component {component})")]
    NonFiniteDerivative { t: f64, component: usize },

    /// The step size fell below the smallest admissible step.
    #[error("step size underflow at t = {t}: h = {h:e} < h_min = {h_min:e}")]
    StepSizeUnderflow { t: f64, h: f64, h_min: f64 },

    /// The step budget ran out before `t_end`.
    #[error("too many steps: {max_steps} steps used up at t = {t}")]
    TooManySteps { t: f64, max_steps: usize },

    /// A guard declaration is inconsistent with the model (gradient index
    /// out of range, non-finite coefficient).
    #[error("guard {guard} ({name}) is invalid: {reason}")]
    InvalidGuard { guard: usize, name: String, reason: &'static str },

    /// The model read `mode.sgn(i)` or `mode.is_sliding(i)` for a guard it
    /// does not declare.
    #[error("the model read the mode of guard {index} at t = {t}, but declares {guards} guards")]
    GuardIndexOutOfRange { t: f64, index: usize, guards: usize },

    /// A guard returned NaN or infinity.
    #[error("guard {guard} ({name}) is not finite at t = {t}")]
    NonFiniteGuard { t: f64, guard: usize, name: String },

    /// Both side fields point away from a switching surface: the forward
    /// solution is not unique (see [`Repelling`](crate::Repelling)).
    #[error("repelling switching surface {guard} ({name}) at t = {t}: forward solution not unique")]
    RepellingSurface { t: f64, guard: usize, name: String },

    /// Many events at nearly the same instant (chattering or a Zeno
    /// accumulation).
    #[error("chattering at t = {t}: {events} events within {span:e} time units")]
    Chattering { t: f64, events: usize, span: f64 },

    /// The event budget ran out.
    #[error("too many events: {max_events} events used up at t = {t}")]
    TooManyEvents { t: f64, max_events: usize },

    /// A sign change was seen but its root could not be bracketed.
    #[error("event of guard {guard} ({name}) near t = {t} could not be located")]
    UnlocatedEvent { t: f64, guard: usize, name: String },

    /// The sliding motion on a set of surfaces has no well-defined
    /// multiplier (the surfaces are tangent to each other there).
    #[error("sliding on {surfaces} surfaces at t = {t} is singular (no unique multiplier)")]
    SingularSliding { t: f64, surfaces: usize },

    /// Writing an output file failed. `path` is the file asked for; the
    /// underlying [`std::io::Error`] is the error's
    /// [`source`](std::error::Error::source) (as an [`IoError`]). A failed
    /// write leaves no partial file: output goes to a temporary file beside
    /// `path`, renamed onto it only when complete.
    #[error("cannot write {}: {source}", .path.display())]
    Output {
        path: PathBuf,
        #[source]
        source: IoError,
    },

    /// A catalogue run was asked for a model the catalogue does not have.
    #[error("unknown model '{name}'")]
    UnknownModel { name: String },

    /// The model read the mode (`mode.sgn(id)`, `is_sliding`, `side`) with
    /// a [`GuardId`](crate::GuardId) of another [`Guards`](crate::Guards)
    /// declaration than the one [`Model::guards`](crate::Model::guards)
    /// returned (an element block built against another `Guards`, a handle
    /// kept from another model).
    #[error(
        "the model read the mode of a guard handle from another Guards declaration (index {index}) at t = {t}; \
         build every handle from the Guards that Model::guards returns"
    )]
    ForeignGuardHandle { t: f64, index: usize },
}

fn grid_message(index: usize, t: f64, reason: &str, points: Option<f64>) -> String {
    use crate::display::num;
    match points {
        Some(p) => format!("output grid invalid: it would have {} points, {reason}", num(p)),
        None => format!("output grid invalid at index {index} (t = {}): {reason}", num(t)),
    }
}

/// The [`std::io::Error`] behind an [`Error::Output`], shared so that
/// [`Error`] stays `Clone` (two `IoError`s are equal when their kind and
/// message are). Dereferences to the `std::io::Error`.
#[derive(Debug, Clone)]
pub struct IoError(pub Arc<std::io::Error>);

impl IoError {
    /// The underlying I/O error.
    pub fn io(&self) -> &std::io::Error {
        &self.0
    }
}

impl From<std::io::Error> for IoError {
    fn from(e: std::io::Error) -> Self {
        IoError(Arc::new(e))
    }
}

impl std::ops::Deref for IoError {
    type Target = std::io::Error;
    fn deref(&self) -> &std::io::Error {
        &self.0
    }
}

impl PartialEq for IoError {
    fn eq(&self, other: &Self) -> bool {
        self.0.kind() == other.0.kind() && self.0.to_string() == other.0.to_string()
    }
}

impl std::fmt::Display for IoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for IoError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&*self.0)
    }
}

impl Error {
    /// An output error for `path` from an I/O error.
    pub fn output(path: &Path, e: std::io::Error) -> Self {
        Error::Output { path: path.to_path_buf(), source: e.into() }
    }
}

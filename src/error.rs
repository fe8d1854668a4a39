//! Typed errors. Every variant carries the data needed to understand it
//! (the time, the offending value, the limit); none is a bare string.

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

    /// The output grid is not sorted, or leaves the time span.
    #[error("output grid invalid at index {index} (t = {t}): {reason}")]
    InvalidGrid { index: usize, t: f64, reason: &'static str },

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

    /// Writing output failed (file system or CSV encoding).
    #[error("output failed: {message}")]
    Output { message: String },
}

impl From<csv::Error> for Error {
    fn from(e: csv::Error) -> Self {
        Error::Output { message: e.to_string() }
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::Output { message: e.to_string() }
    }
}

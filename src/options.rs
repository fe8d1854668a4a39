//! Run options: tolerances, step limits, output grid.

use crate::error::SetupError;

/// A tolerance: one value for all components, or one per component.
#[derive(Debug, Clone, PartialEq)]
pub enum Tolerance {
    /// The same tolerance for every component.
    Scalar(f64),
    /// One tolerance per state component.
    PerComponent(Vec<f64>),
}

impl From<f64> for Tolerance {
    fn from(v: f64) -> Self {
        Tolerance::Scalar(v)
    }
}

impl From<Vec<f64>> for Tolerance {
    fn from(v: Vec<f64>) -> Self {
        Tolerance::PerComponent(v)
    }
}

impl From<&[f64]> for Tolerance {
    fn from(v: &[f64]) -> Self {
        Tolerance::PerComponent(v.to_vec())
    }
}

impl Tolerance {
    /// Expand to one value per component, checking each.
    pub(crate) fn expand(&self, n: usize, what: &'static str, allow_zero: bool) -> Result<Vec<f64>, SetupError> {
        let values = match self {
            Tolerance::Scalar(v) => vec![*v; n],
            Tolerance::PerComponent(v) => {
                if v.len() != n {
                    return Err(SetupError::DimensionMismatch { what, expected: n, got: v.len() });
                }
                v.clone()
            }
        };
        for (component, &value) in values.iter().enumerate() {
            let ok = value.is_finite() && (value > 0.0 || (allow_zero && value == 0.0));
            if !ok {
                return Err(SetupError::InvalidTolerance { what, component, value });
            }
        }
        Ok(values)
    }
}

// `Semantics` is defined beside `Mode`, which tells the model the run's
// semantics (`Mode::semantics`); the engine reads it from here.
pub use crate::model::Semantics;

/// What to do at a repelling switching surface (both side fields point away:
/// the forward solution is not unique).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Repelling {
    /// Stop with [`RunError::RepellingSurface`](crate::RunError::RepellingSurface) (default).
    Error,
    /// Continue on the side the trajectory came from (ignore the
    /// non-uniqueness; one of the admissible forward solutions).
    StayOnSide,
}

/// Options of a run: built, then read, never written field by field.
///
/// Built from [`Options::default`] by methods that each set one option and
/// return the options (they are `#[must_use]`: `opts.rtol(1e-9);` alone
/// changes nothing). Invalid values are reported by the run as a
/// [`SetupError`] before the first step. Each option is read back with its
/// getter, `get_` and the builder's name (as `std::process::Command` does):
/// the fields are private, so every value goes through the builder and the
/// run's checks.
///
/// ```
/// use filippov::{EventStates, Options, Repelling, Semantics, Tolerance};
/// let opts = Options::default()
///     .rtol(1e-9)
///     .atol(vec![1e-12, 1e-10]) // per component
///     .max_step(0.01)
///     .uniform_grid(0.0, 20.0, 0.005)
///     .semantics(Semantics::Tanh(1e-3)) // the regularized model: sgn(h) as tanh(h/ε)
///     .repelling(Repelling::StayOnSide)
///     .max_events(10_000)
///     .event_states(EventStates::Always);
/// assert_eq!(opts.get_max_step(), 0.01);
/// assert_eq!(opts.get_atol(), &Tolerance::PerComponent(vec![1e-12, 1e-10]));
/// assert_eq!(opts.get_grid().map(<[f64]>::len), Some(4001));
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Options {
    /// Relative tolerance (default 1e-6).
    pub(crate) rtol: Tolerance,
    /// Absolute tolerance (default 1e-9); zero is allowed where `rtol > 0`.
    pub(crate) atol: Tolerance,
    /// Largest step (default: unbounded).
    pub(crate) max_step: f64,
    /// Smallest step before [`RunError::StepSizeUnderflow`](crate::RunError::StepSizeUnderflow); the solver never
    /// goes below 10 ulp of `t` whatever this says (default 0).
    pub(crate) min_step: f64,
    /// First step; `None` uses Hairer's starting-step heuristic.
    pub(crate) first_step: Option<f64>,
    /// Fixed step size: required by RK4; for the embedded pairs it switches
    /// error control off (used for convergence studies).
    pub(crate) fixed_step: Option<f64>,
    /// Maximum number of attempted steps (default 1,000,000).
    pub(crate) max_steps: usize,
    /// Output grid (like `solve_ivp`'s `t_eval`): sorted, inside the span.
    /// Without it the solution records every accepted step.
    pub(crate) grid: Option<Vec<f64>>,
    /// Keep the dense output of every accepted step, so that
    /// [`Solution::eval`](crate::Solution::eval) works anywhere in the span.
    pub(crate) dense_output: bool,
    /// How the run treats the switching surfaces' `sgn` (default
    /// [`Semantics::Exact`]).
    pub(crate) semantics: Semantics,
    /// Policy at repelling surfaces (default [`Repelling::Error`]).
    pub(crate) repelling: Repelling,
    /// Largest number of events in a run (default 1,000,000).
    pub(crate) max_events: usize,
    /// Whether each event record keeps the full state (default
    /// [`EventStates::Auto`]: only for models with at most
    /// [`AUTO_EVENT_STATE_MAX`] components).
    pub(crate) event_states: EventStates,
    /// An invalid [`Options::uniform_grid`] request (spacing not finite and
    /// positive, a non-finite span, more than [`MAX_GRID_POINTS`] points): the
    /// builder cannot fail, so the error is kept here and the run returns it
    /// before the first step (read it with [`Options::grid_error`]).
    grid_error: Option<SetupError>,
    /// Chattering / Zeno guard (see [`Options::chatter_span`]): the
    /// shrink factor of a guard's run of strictly shrinking intervals at
    /// which it is chattering (default 1e-9; 0 turns that rule off).
    pub(crate) chatter_span: f64,
    /// Hard detection guarantee for guards that are not affine and for
    /// exits from sliding: every excursion of such a guard to the other
    /// side of its surface, and of a sliding multiplier beyond its bound,
    /// that lasts longer than this is found, whatever its smoothness (the
    /// engine samples it at least this densely). Default `None`: the
    /// adaptive Hermite enclosure and exit scan alone (see `docs/guarantees.md`).
    pub(crate) guard_resolution: Option<f64>,
    /// End the run at the N-th event of a guard, by name
    /// ([`Options::terminal_after`]).
    pub(crate) terminal_after: Vec<(String, usize)>,
    /// Output the event points with a grid too ([`Options::save_events`]).
    pub(crate) save_events: bool,
}

/// Whether event records keep the state at the event ([`Event::x`](crate::Event::x)).
///
/// An event always records its time, guard, kind and the guard's side before
/// and after (a few bytes); the state costs `8·n` bytes per event, which for a
/// 10,000-block friction chain (n = 20,000) is 160 KB per event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum EventStates {
    /// Keep the state for models with at most [`AUTO_EVENT_STATE_MAX`]
    /// components, drop it for larger ones (default).
    #[default]
    Auto,
    /// Always keep it (memory: events × n × 8 bytes, bounded by
    /// [`MAX_STORED_VALUES`](crate::solution::MAX_STORED_VALUES)).
    Always,
    /// Never keep it ([`Event::x`](crate::Event::x) is empty).
    Never,
}

/// Largest state dimension for which [`EventStates::Auto`] keeps event states.
pub const AUTO_EVENT_STATE_MAX: usize = 64;

/// Largest number of points [`Options::uniform_grid`] builds (80 MB of
/// times; the states on it are checked against
/// [`MAX_STORED_VALUES`](crate::solution::MAX_STORED_VALUES) when the run
/// starts).
pub const MAX_GRID_POINTS: usize = 10_000_000;

/// Number of consecutive events looked at by the chattering guard.
pub const CHATTER_WINDOW: usize = 50;

/// Most samples of one non-affine guard in one search of one step under
/// [`Options::guard_resolution`] (2²⁰). Resolving a step of length `h` to
/// `Δ` takes about `6·h/Δ` samples, so steps up to `2¹⁶·Δ` always fit; on
/// a longer step that needs more, the run ends with
/// [`RunError::GuardResolutionExceeded`](crate::RunError::GuardResolutionExceeded)
/// at the time up to which the guard was resolved (every zero before it
/// found), never with an excursion silently skipped.
pub const MAX_RESOLUTION_SAMPLES: usize = 1 << 20;

impl Default for Options {
    fn default() -> Self {
        Options {
            rtol: Tolerance::Scalar(1e-6),
            atol: Tolerance::Scalar(1e-9),
            max_step: f64::INFINITY,
            min_step: 0.0,
            first_step: None,
            fixed_step: None,
            max_steps: 1_000_000,
            grid: None,
            dense_output: false,
            semantics: Semantics::Exact,
            repelling: Repelling::Error,
            max_events: 1_000_000,
            event_states: EventStates::Auto,
            grid_error: None,
            chatter_span: 1e-9,
            guard_resolution: None,
            terminal_after: Vec::new(),
            save_events: false,
        }
    }
}

impl Options {
    /// Relative tolerance (scalar or per component): 0 (pure absolute
    /// control, where `atol > 0`) or at least 10 ε.
    #[must_use = "the options are returned, not changed in place"]
    pub fn rtol(mut self, rtol: impl Into<Tolerance>) -> Self {
        self.rtol = rtol.into();
        self
    }
    /// Absolute tolerance (scalar or per component; may be 0 where `rtol > 0` and the state is not all zero).
    #[must_use = "the options are returned, not changed in place"]
    pub fn atol(mut self, atol: impl Into<Tolerance>) -> Self {
        self.atol = atol.into();
        self
    }
    /// Largest step the controller may take.
    #[must_use = "the options are returned, not changed in place"]
    pub fn max_step(mut self, h: f64) -> Self {
        self.max_step = h;
        self
    }
    /// Smallest step: below it the run ends with [`RunError::StepSizeUnderflow`](crate::RunError::StepSizeUnderflow).
    #[must_use = "the options are returned, not changed in place"]
    pub fn min_step(mut self, h: f64) -> Self {
        self.min_step = h;
        self
    }
    /// The first step (default: Hairer's starting-step estimate).
    #[must_use = "the options are returned, not changed in place"]
    pub fn first_step(mut self, h: f64) -> Self {
        self.first_step = Some(h);
        self
    }
    /// Fixed steps of size `h`, no error control (required by [`Method::Rk4`](crate::Method::Rk4)).
    #[must_use = "the options are returned, not changed in place"]
    pub fn fixed_step(mut self, h: f64) -> Self {
        self.fixed_step = Some(h);
        self
    }
    /// Step budget: beyond it the run ends with [`RunError::TooManySteps`](crate::RunError::TooManySteps).
    #[must_use = "the options are returned, not changed in place"]
    pub fn max_steps(mut self, n: usize) -> Self {
        self.max_steps = n;
        self
    }
    /// Output on this grid (like `solve_ivp`'s `t_eval`: sorted in the
    /// direction of integration, so decreasing for a backward run, inside
    /// the span) through dense output. Without a grid the solution records
    /// every accepted step.
    #[must_use = "the options are returned, not changed in place"]
    pub fn grid(mut self, grid: Vec<f64>) -> Self {
        self.grid = Some(grid);
        self.grid_error = None;
        self
    }
    /// Output on the uniform grid `t0, t0 + dt, t0 + 2 dt, ...` below
    /// `t_end`, and always `t_end` itself (a last point within a relative
    /// 1e-12 of `t_end` becomes `t_end`, so a span that is a multiple of
    /// `dt` does not end on two nearly equal points). For a backward run
    /// (`t_end < t0`) the grid steps down: `t0, t0 − dt, ...` above `t_end`,
    /// then `t_end` (`dt` is a spacing, positive either way).
    ///
    /// An invalid request (`dt` NaN, infinite, zero or negative; `t0` or
    /// `t_end` not finite; more than [`MAX_GRID_POINTS`]
    /// points) sets no grid: it is kept in [`Options::grid_error`] and the
    /// run fails with [`SetupError::InvalidGrid`] before the first step.
    ///
    /// ```
    /// use filippov::Options;
    /// let opts = Options::default().uniform_grid(0.0, 20.0, 7.0);
    /// assert_eq!(opts.get_grid(), Some(&[0.0, 7.0, 14.0, 20.0][..]));
    /// let bad = Options::default().uniform_grid(0.0, 1.0, 1e-300);
    /// assert!(bad.get_grid().is_none() && bad.grid_error().is_some());
    /// // backward, for a run from t = 1 down to t = 0
    /// let back = Options::default().uniform_grid(1.0, 0.0, 0.375);
    /// assert_eq!(back.get_grid(), Some(&[1.0, 0.625, 0.25, 0.0][..]));
    /// ```
    #[must_use = "the options are returned, not changed in place"]
    pub fn uniform_grid(self, t0: f64, t_end: f64, dt: f64) -> Self {
        match uniform(t0, t_end, dt) {
            Ok(grid) => self.grid(grid),
            Err(e) => Options { grid: None, grid_error: Some(e), ..self },
        }
    }
    /// [`Options::uniform_grid`] that returns the invalid request as an
    /// error at once.
    ///
    /// # Errors
    ///
    /// [`SetupError::InvalidGrid`] for a spacing that is not finite and
    /// positive, a non-finite span, or more than
    /// [`MAX_GRID_POINTS`] points.
    #[must_use = "the options are returned, not changed in place"]
    pub fn try_uniform_grid(self, t0: f64, t_end: f64, dt: f64) -> Result<Self, SetupError> {
        uniform(t0, t_end, dt).map(|grid| self.grid(grid))
    }
    /// The invalid [`Options::uniform_grid`] request kept for the run, if
    /// any (cleared by a later [`Options::grid`]).
    #[must_use]
    pub fn grid_error(&self) -> Option<&SetupError> {
        self.grid_error.as_ref()
    }
    /// Keep (or drop) the state in each event record (see [`EventStates`]).
    #[must_use = "the options are returned, not changed in place"]
    pub fn event_states(mut self, e: EventStates) -> Self {
        self.event_states = e;
        self
    }
    /// End the run at the `n`-th event the log records for the guard named
    /// `guard` (any kind: the `n`-th impact of a reset guard, the `n`-th
    /// crossing or sliding event of a switching surface), as if that guard
    /// were terminal there: [`Solution::terminated`](crate::Solution::terminated)
    /// names it and the run's [`Ending`](crate::Ending) says
    /// [`StopReason::Terminal`](crate::StopReason::Terminal). The state at
    /// the end is the one after the event (after a reset: the state it
    /// left). A name the model does not declare is
    /// [`SetupError::UnknownGuard`](crate::SetupError::UnknownGuard); `n = 0`
    /// ends the run at t0. Several calls add several conditions (the
    /// earliest ends the run).
    ///
    /// ```
    /// use filippov::Options;
    /// let opts = Options::default().terminal_after("floor", 2);
    /// # let _ = opts;
    /// ```
    #[must_use = "the options are returned, not changed in place"]
    pub fn terminal_after(mut self, guard: impl Into<String>, n: usize) -> Self {
        self.terminal_after.push((guard.into(), n));
        self
    }

    /// Save both sides of every event: with an output grid, the event
    /// points are output too, between the grid points in time order (a
    /// jump with its left and right value, in that order). Without a grid
    /// they always are. Default `false`.
    #[must_use = "the options are returned, not changed in place"]
    pub fn save_events(mut self, on: bool) -> Self {
        self.save_events = on;
        self
    }

    /// Does an event record of a model with `n` components keep the state?
    pub(crate) fn keeps_event_states(&self, n: usize) -> bool {
        match self.event_states {
            EventStates::Auto => n <= AUTO_EVENT_STATE_MAX,
            EventStates::Always => true,
            EventStates::Never => false,
        }
    }
    /// Keep the dense output of every step, for [`Solution::eval`](crate::Solution::eval) between output points.
    #[must_use = "the options are returned, not changed in place"]
    pub fn dense_output(mut self, on: bool) -> Self {
        self.dense_output = on;
        self
    }
    /// How the run treats the switching surfaces' `sgn` (see [`Semantics`]).
    #[must_use = "the options are returned, not changed in place"]
    pub fn semantics(mut self, s: Semantics) -> Self {
        self.semantics = s;
        self
    }
    /// What to do where both side fields point away from a switching surface (see [`Repelling`]).
    #[must_use = "the options are returned, not changed in place"]
    pub fn repelling(mut self, r: Repelling) -> Self {
        self.repelling = r;
        self
    }
    /// Event budget: beyond it the run ends with [`RunError::TooManyEvents`](crate::RunError::TooManyEvents).
    #[must_use = "the options are returned, not changed in place"]
    pub fn max_events(mut self, n: usize) -> Self {
        self.max_events = n;
        self
    }
    /// Chattering / Zeno guard: the run stops with
    /// [`RunError::Chattering`](crate::RunError::Chattering) when the same
    /// guard's last [`CHATTER_WINDOW`] events form a run of strictly
    /// shrinking intervals (each interval between consecutive events
    /// shorter than the one before) whose newest three intervals are each
    /// at most `span` times the run's second and 0.1 % shorter than the one
    /// before (default 1e-9; 0 turns this rule off), or when those events are on average less than `1000·ε·|t|`
    /// apart (the engine's shortest step after an event; ε =
    /// `f64::EPSILON`). A geometric accumulation with ratio `r` is flagged
    /// at event `max(50, ⌈3 + ln(span)/ln r⌉ + 2)` of the run; a regular
    /// oscillation never, whatever its period above that resolution,
    /// whatever came before it (a long rest included), t0 and `t_end`.
    /// Many different guards switching at nearly one instant is not
    /// chattering. The rule exactly: `docs/guarantees.md`.
    #[must_use = "the options are returned, not changed in place"]
    pub fn chatter_span(mut self, span: f64) -> Self {
        self.chatter_span = span;
        self
    }
    /// Hard detection guarantee for guards that are not affine and for
    /// exits from sliding: every excursion of such a guard to the other
    /// side of its surface, and of a sliding multiplier beyond its bound
    /// (a stuck block's load above its static limit), that lasts longer
    /// than `dt` is found, whatever its smoothness (the engine samples it
    /// at least this densely; a sample of the sliding conditions costs a
    /// sliding field). Default: none, the adaptive Hermite enclosure and
    /// exit scan alone, which find a sliding exit lasting longer than half
    /// of its step (see `docs/guarantees.md`). A step that would need more
    /// than [`MAX_RESOLUTION_SAMPLES`] samples of a guard ends the run with
    /// [`RunError::GuardResolutionExceeded`](crate::RunError::GuardResolutionExceeded);
    /// `max_step(65536.0 * dt)` or less keeps every step within it.
    #[must_use = "the options are returned, not changed in place"]
    pub fn guard_resolution(mut self, dt: f64) -> Self {
        self.guard_resolution = Some(dt);
        self
    }

    /// The relative tolerance (see [`Options::rtol`]).
    #[must_use]
    pub fn get_rtol(&self) -> &Tolerance {
        &self.rtol
    }
    /// The absolute tolerance (see [`Options::atol`]).
    #[must_use]
    pub fn get_atol(&self) -> &Tolerance {
        &self.atol
    }
    /// The largest step (default: unbounded, `f64::INFINITY`).
    #[must_use]
    pub fn get_max_step(&self) -> f64 {
        self.max_step
    }
    /// The smallest step (default 0; the solver never goes below 10 ulp of `t`).
    #[must_use]
    pub fn get_min_step(&self) -> f64 {
        self.min_step
    }
    /// The first step, if given (`None`: Hairer's starting-step estimate).
    #[must_use]
    pub fn get_first_step(&self) -> Option<f64> {
        self.first_step
    }
    /// The fixed step size, if error control is off.
    #[must_use]
    pub fn get_fixed_step(&self) -> Option<f64> {
        self.fixed_step
    }
    /// The step budget (default 1,000,000 attempted steps).
    #[must_use]
    pub fn get_max_steps(&self) -> usize {
        self.max_steps
    }
    /// The output grid (like `solve_ivp`'s `t_eval`), if given; without it
    /// the solution records every accepted step.
    #[must_use]
    pub fn get_grid(&self) -> Option<&[f64]> {
        self.grid.as_deref()
    }
    /// Whether the dense output of every step is kept (default false).
    #[must_use]
    pub fn get_dense_output(&self) -> bool {
        self.dense_output
    }
    /// How the run treats the switching surfaces (default [`Semantics::Exact`]).
    #[must_use]
    pub fn get_semantics(&self) -> Semantics {
        self.semantics
    }
    /// The policy at repelling surfaces (default [`Repelling::Error`]).
    #[must_use]
    pub fn get_repelling(&self) -> Repelling {
        self.repelling
    }
    /// The event budget (default 1,000,000).
    #[must_use]
    pub fn get_max_events(&self) -> usize {
        self.max_events
    }
    /// Whether event records keep the state (default [`EventStates::Auto`]).
    #[must_use]
    pub fn get_event_states(&self) -> EventStates {
        self.event_states
    }
    /// The chattering rule's shrink factor (see [`Options::chatter_span`];
    /// default 1e-9).
    #[must_use]
    pub fn get_chatter_span(&self) -> f64 {
        self.chatter_span
    }
    /// The detection guarantee for guards that are not affine, if given.
    #[must_use]
    pub fn get_guard_resolution(&self) -> Option<f64> {
        self.guard_resolution
    }

    /// Check the step options (tolerances are checked against the dimension
    /// by the integrator) and a kept invalid grid request.
    pub(crate) fn check_steps(&self) -> Result<(), SetupError> {
        // (a grid set afterwards by `grid` clears the request)
        if let (Some(e), None) = (&self.grid_error, &self.grid) {
            return Err(e.clone());
        }
        let positive = |what, v: f64| {
            if v > 0.0 && !v.is_nan() { Ok(()) } else { Err(SetupError::InvalidStep { what, value: v }) }
        };
        positive("max_step", self.max_step)?;
        if !(self.min_step >= 0.0 && self.min_step.is_finite()) {
            return Err(SetupError::InvalidStep { what: "min_step", value: self.min_step });
        }
        if self.min_step > self.max_step {
            return Err(SetupError::InvalidStep { what: "min_step (above max_step)", value: self.min_step });
        }
        if let Some(h) = self.first_step {
            positive("first_step", h)?;
            if !h.is_finite() {
                return Err(SetupError::InvalidStep { what: "first_step", value: h });
            }
        }
        if let Semantics::Tanh(eps) = self.semantics {
            if !(eps > 0.0 && eps.is_finite()) {
                return Err(SetupError::InvalidStep { what: "tanh regularization width", value: eps });
            }
        }
        if !(self.chatter_span >= 0.0 && self.chatter_span.is_finite()) {
            return Err(SetupError::InvalidStep { what: "chatter_span", value: self.chatter_span });
        }
        if let Some(r) = self.guard_resolution {
            if !(r > 0.0 && r.is_finite()) {
                return Err(SetupError::InvalidStep { what: "guard_resolution", value: r });
            }
        }
        if let Some(h) = self.fixed_step {
            positive("fixed_step", h)?;
            if !h.is_finite() {
                return Err(SetupError::InvalidStep { what: "fixed_step", value: h });
            }
        }
        Ok(())
    }
}

/// The uniform grid of [`Options::uniform_grid`], or why there is none.
fn uniform(t0: f64, t_end: f64, dt: f64) -> Result<Vec<f64>, SetupError> {
    let bad = |index, t, reason| SetupError::InvalidGrid { index, t, reason, points: None };
    if !t0.is_finite() {
        return Err(bad(0, t0, "uniform grid start is not finite"));
    }
    if !t_end.is_finite() {
        return Err(bad(0, t_end, "uniform grid end is not finite"));
    }
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(bad(0, dt, "uniform grid spacing must be finite and positive"));
    }
    // a backward grid (t_end < t0) steps down from t0
    let dir = if t_end < t0 { -1.0 } else { 1.0 };
    let ratio = dir * (t_end - t0) / dt;
    if ratio.is_nan() || ratio >= MAX_GRID_POINTS as f64 {
        return Err(SetupError::InvalidGrid {
            index: 0,
            t: dt,
            reason: "more than MAX_GRID_POINTS = 10000000",
            points: Some(ratio.ceil() + 1.0),
        });
    }
    // intervals below t_end (up to rounding), then t_end itself
    let intervals = (ratio * (1.0 - 1e-12)).ceil();
    // finite, nonnegative and at most MAX_GRID_POINTS (checked above)
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let k = intervals.max(0.0) as usize;
    let mut grid: Vec<f64> = (0..k).map(|i| dir * (dir * t0 + i as f64 * dt).min(dir * t_end)).collect();
    grid.push(t_end);
    Ok(grid)
}

/// Check the span and the grid before anything runs: `t_end` on either
/// side of `t0` (backward integration for `t_end < t0`), not equal; the grid
/// inside the span and sorted in the direction of integration (decreasing
/// for a backward run).
pub(crate) fn check_span(t_span: (f64, f64), grid: Option<&[f64]>) -> Result<(), SetupError> {
    let (t0, t_end) = t_span;
    if !t0.is_finite() {
        return Err(SetupError::NonFiniteTime { what: "t0", value: t0 });
    }
    if !t_end.is_finite() {
        return Err(SetupError::NonFiniteTime { what: "t_end", value: t_end });
    }
    if t_end == t0 {
        return Err(SetupError::EmptyOrReversedSpan { t0, t_end });
    }
    // times in the direction of integration: increasing either way
    let dir = if t_end > t0 { 1.0 } else { -1.0 };
    if let Some(g) = grid {
        for (index, &t) in g.iter().enumerate() {
            let reason = if !t.is_finite() {
                Some("not finite")
            } else if dir * t < dir * t0 || dir * t > dir * t_end {
                Some("outside the time span")
            } else if index > 0 && dir * t < dir * g[index - 1] {
                Some(if dir > 0.0 { "not sorted" } else { "not sorted in the direction of integration (decreasing)" })
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(SetupError::InvalidGrid { index, t, reason, points: None });
            }
        }
    }
    Ok(())
}

//! The stepping API: a run the caller drives, one accepted step (or one
//! event, or one stretch of time) at a time, with observers and stop
//! conditions. [`solve`](crate::solve) and [`solve_stiff`](crate::solve_stiff)
//! are this run driven to its end.

use std::ops::Range;

use nalgebra::{DefaultAllocator, Dim, OMatrix, U1, allocator::Allocator};

use crate::error::{RunError, SetupError};
use crate::events::{Drive, Problem, Stepped, start};
use crate::integration::method::{Dop853, Dopri5, Rk4, Rodas5P, Ros4};
use crate::method::Method;
use crate::model::{Direction, GuardId, Guards, Mode, Model, State};
use crate::options::{Options, check_span};
use crate::outcome::{SolveError, SolveResult};
use crate::reverse::{Directed, map_error_time};
use crate::solution::analysis::{return_mismatch, sign3};
use crate::solution::{Crossing, Ending, Event, Incomplete, MAX_STORED_VALUES, Period, Solution, StopReason};

/// What one call of a [`Run`]'s stepping methods did.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Advance {
    /// An accepted step to `t` that no event ended. `events` are the
    /// indices in [`Solution::events`] of what it logged (record-only
    /// observer events inside it; usually empty).
    Step {
        /// The step's end.
        t: f64,
        /// The events it logged, as indices into [`Solution::events`].
        events: Range<usize>,
    },
    /// A step ended at an event at `t` that changed the mode (or at
    /// several at one instant): the run goes on from there in the new
    /// [`Run::mode`].
    Event {
        /// The event time.
        t: f64,
        /// Its records, as indices into [`Solution::events`].
        events: Range<usize>,
    },
    /// [`Run::advance_to`] reached its time `t` (the run goes on).
    Reached {
        /// The time asked for.
        t: f64,
        /// Everything logged on the way, as indices into [`Solution::events`].
        events: Range<usize>,
    },
    /// The run has ended (this and every later call says so).
    Ended(Ending),
}

/// An observer's answer: go on, or end the run here (cleanly:
/// [`StopReason::Observer`], not an error).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// End the run at the current time.
    Stop,
}

/// Where the run stands: going, ended, or failed (kept, so that every
/// later call answers the same).
enum Status {
    Going,
    Ended(Ending),
    Failed(RunError),
}

/// A run that the caller drives: [`Run::step`] advances one accepted step
/// and says what happened, [`Run::next_event`] goes to the next event,
/// [`Run::advance_to`] to a time; in between, [`Run::t`], [`Run::x`],
/// [`Run::mode`], [`Run::interpolate`] on the last step, and
/// [`Run::set_stop_time`]. Observers ([`Run::observe`]) and stop
/// conditions ([`Run::stop_after_crossings`], [`Run::stop_after_periods`],
/// [`Run::stop_after_events`], [`Run::stop_when`]) end a run cleanly, with
/// the reason in [`Solution::ending`]. [`Run::finish`] hands over the
/// solution as [`solve`](crate::solve) returns it (which is this run driven
/// to its end: one code path).
///
/// A run lives on one thread (it is not `Send`: the engine shares its
/// model wrapper between the integrator and the event stages).
///
/// ```
/// use filippov::nalgebra::{Const, SVector};
/// use filippov::{Advance, Direction, Guard, GuardId, Guards, Method, Mode, Model, Options, Run, StopReason};
///
/// /// x'' = −x − Fc·sgn(x'), Fc = 0.4, static Fs = 0.5: a few swings, then stuck
/// struct Coulomb { guards: Guards, v: GuardId }
/// impl Model for Coulomb {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 { x[1] }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, m: &Mode, dx: &mut SVector<f64, 2>) {
///         (dx[0], dx[1]) = (x[1], -x[0] - filippov::elements::coulomb_force(m, self.v, 0.4, 0.5));
///     }
/// }
///
/// let mut guards = Guards::new();
/// let v = guards.add(Guard::switching("v").affine(vec![(1, 1.0)]).set_valued());
/// let opts = Options::default().rtol(1e-10).atol(1e-12);
/// let mut run = Run::new(Coulomb { guards, v }, Method::Dopri5, (0.0, 100.0), SVector::from([3.0, 0.0]), &opts).unwrap();
/// // own the loop: stop at the second downward crossing of x = 0, in the
/// // third half-swing x = 0.4 + cos(t − 2π), at t = 2π + acos(−0.4)
/// run.stop_after_crossings(|_t, x| x[0], Direction::Falling, 2);
/// let mut events = 0;
/// loop {
///     match run.step().unwrap() {
///         Advance::Event { events: e, .. } => events += e.len(),
///         Advance::Ended(end) => {
///             assert!(matches!(end.reason, StopReason::Crossings { count: 2, .. }));
///             let exact = 2.0 * std::f64::consts::PI + (-0.4f64).acos();
///             assert!((end.t - exact).abs() < 1e-8);
///             break;
///         }
///         _ => {}
///     }
/// }
/// assert!(events > 0);
/// let sol = run.finish().unwrap();
/// assert!(sol.last().unwrap().1[0].abs() < 1e-9); // ends on the section
/// ```
pub struct Run<'a, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    drive: Box<dyn Drive<N> + 'a>,
    /// The stop time, like every time the run keeps, in engine time (see
    /// [`Run::user`]).
    t_end: f64,
    grid: bool,
    /// A backward run (`t_end < t0`): the engine integrates in `s = −t`.
    backward: bool,
    status: Status,
    conditions: Vec<Condition<'a, N>>,
    observers: Vec<Observer<'a, N>>,
    /// Where a stop condition ended the run inside its last step: the
    /// time and the state there (the engine stays at the step's end).
    stopped_at: Option<(f64, State<N>)>,
    scratch: State<N>,
    /// The state at the last step end, as the stop conditions read it
    /// (a buffer of the run, lent out while they run).
    x_now: Option<State<N>>,
}

type Observer<'a, N> = Box<dyn FnMut(&mut Run<'a, N>, &Advance) -> Control + 'a>;
/// A section function `s(t, x)`.
type SectionFn<'a, N> = Box<dyn FnMut(f64, &State<N>) -> f64 + 'a>;
/// A predicate on `(t, x)`.
type PredicateFn<'a, N> = Box<dyn FnMut(f64, &State<N>) -> bool + 'a>;

/// A section `s(t, x) = 0` watched along the run: its last sign and where
/// it was exactly zero.
struct Watch<'a, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    s: SectionFn<'a, N>,
    direction: Direction,
    /// The sign at the last step end where it was not zero (0: none yet).
    sign: f64,
    /// A step end where `s` was exactly 0 after a nonzero sign: the
    /// crossing is there if the sign changes across it.
    zero: Option<(f64, State<N>)>,
}

enum Condition<'a, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    Crossings {
        watch: Watch<'a, N>,
        count: usize,
        target: usize,
    },
    Periods {
        watch: Watch<'a, N>,
        crossings: Vec<Crossing<N>>,
        periods: usize,
        rtol: f64,
    },
    Events {
        keep: Box<dyn FnMut(&Event) -> bool + 'a>,
        count: usize,
        target: usize,
        seen: usize,
    },
    /// [`Options::terminal_after`]: the `target`-th event of `guard` ends
    /// the run as a terminal event of it.
    Occurrences {
        guard: crate::GuardId,
        count: usize,
        target: usize,
        seen: usize,
    },
    Predicate(PredicateFn<'a, N>),
}

/// The engine's start for one model and one method (`events::start`).
type StartFn<'a, M> = fn(Problem<'_, M>) -> Result<Box<dyn Drive<<M as Model>::N> + 'a>, SolveError<<M as Model>::N>>;

impl<'a, N: Dim> Run<'a, N>
where
    DefaultAllocator: Allocator<N>,
{
    /// Set up a run of `model` over `t_span` from `x0` with an explicit
    /// method (as [`solve`](crate::solve): the implicit [`Method::Ros4`] and
    /// [`Method::Rodas5P`] are refused with
    /// [`SetupError::NeedsSolveStiff`]; use [`Run::new_stiff`]). Every setup
    /// check runs here, and the model is evaluated at `t0` (the initial
    /// mode, the first derivative).
    ///
    /// # Errors
    ///
    /// As [`solve`](crate::solve) before its first step: [`SolveError::Setup`],
    /// or [`SolveError::Run`] for a failure at `t0` (with the point at `t0`).
    pub fn new<M: Model<N = N> + 'a>(
        model: M,
        method: Method,
        t_span: (f64, f64),
        x0: State<N>,
        opts: &Options,
    ) -> Result<Self, SolveError<N>> {
        if method.is_implicit() {
            return Err(SetupError::NeedsSolveStiff { method }.into());
        }
        let (backward, span, engine_opts) = directed(t_span, opts, &model.guards())?;
        let model = Directed::new(UnderSemantics::new(model, opts), backward);
        let problem = Problem { model, t_span: span, x0, opts: &engine_opts };
        let run = match method {
            Method::Rk4 => Self::with_scheme(problem, opts, backward, start::<_, Rk4<N>>),
            Method::Dopri5 => Self::with_scheme(problem, opts, backward, start::<_, Dopri5<N>>),
            Method::Dop853 => Self::with_scheme(problem, opts, backward, start::<_, Dop853<N>>),
            // refused above, before any setup work; listed (no catch-all)
            // so that a new method cannot silently run as another one
            Method::Ros4 | Method::Rodas5P => return Err(SetupError::NeedsSolveStiff { method }.into()),
        }?;
        run.with_terminal_after(opts)
    }

    /// [`Run::new`] with every method, the implicit [`Method::Ros4`] and
    /// [`Method::Rodas5P`] included (as [`solve_stiff`](crate::solve_stiff)).
    ///
    /// # Errors
    ///
    /// As [`Run::new`], without the refusal of the implicit methods.
    pub fn new_stiff<M: Model<N = N> + 'a>(
        model: M,
        method: Method,
        t_span: (f64, f64),
        x0: State<N>,
        opts: &Options,
    ) -> Result<Self, SolveError<N>>
    where
        DefaultAllocator: Allocator<N, N>,
    {
        if !method.is_implicit() {
            return Self::new(model, method, t_span, x0, opts);
        }
        check_matrices(model.dim().value())?;
        let guards = model.guards();
        let (backward, span, engine_opts) = directed(t_span, opts, &guards)?;
        let model = Directed::new(UnderSemantics::new(model, opts), backward);
        let problem = Problem { model, t_span: span, x0, opts: &engine_opts };
        let run = if method == Method::Rodas5P {
            Self::with_scheme(problem, opts, backward, start::<_, Rodas5P<N>>)
        } else {
            Self::with_scheme(problem, opts, backward, start::<_, Ros4<N>>)
        }?;
        run.with_terminal_after(opts)
    }

    /// The conditions of [`Options::terminal_after`], by the names of the
    /// run's guards.
    fn with_terminal_after(mut self, opts: &Options) -> Result<Self, SolveError<N>> {
        for (name, n) in &opts.terminal_after {
            let sol = self.drive.solution();
            let Some(index) = sol.guard_names.iter().position(|g| g == name) else {
                return Err(SetupError::UnknownGuard { name: name.clone() }.into());
            };
            let guard = sol.guard_id(index);
            self.conditions.push(Condition::Occurrences { guard, count: 0, target: *n, seen: 0 });
        }
        Ok(self)
    }

    /// The run of `problem` (in engine time; `opts` as the user gave them).
    /// `start` is [`start`] for the run's method: this function (the rest of
    /// the set-up) is compiled once per model, not per model and method.
    fn with_scheme<M: Model<N = N> + 'a>(
        problem: Problem<'_, M>,
        opts: &Options,
        backward: bool,
        start: StartFn<'a, M>,
    ) -> Result<Self, SolveError<N>> {
        check_storage(problem.model.dim().value(), opts)?;
        let (t_end, grid) = (problem.t_span.1, problem.opts.grid.is_some());
        let scratch = State::<N>::zeros_generic(problem.model.dim(), U1);
        let mut drive = match start(problem) {
            Ok(drive) => drive,
            Err(SolveError::Run(mut inc)) if backward => {
                inc.error = map_error_time(inc.error, |s| -s);
                inc.solution.set_backward();
                inc.solution.map_to_user_time();
                return Err(SolveError::Run(inc));
            }
            Err(e) => return Err(e),
        };
        if backward {
            drive.solution_mut().set_backward();
            drive.solution_mut().map_to_user_time();
        }
        Ok(Run {
            drive,
            t_end,
            grid,
            backward,
            status: Status::Going,
            conditions: Vec::new(),
            observers: Vec::new(),
            stopped_at: None,
            x_now: Some(scratch.clone()),
            scratch,
        })
    }

    // ---- where the run stands ----

    /// The current time: the end of the last step, the event that ended
    /// it, or where a stop condition ended the run.
    #[must_use]
    pub fn t(&self) -> f64 {
        self.user(self.now())
    }

    /// [`Run::t`] in engine time.
    fn now(&self) -> f64 {
        self.stopped_at.as_ref().map_or_else(|| self.drive.t(), |(t, _)| *t)
    }

    /// The user's time at the engine's time `s` (the identity forward, `−s`
    /// backward). The run keeps its times in engine time, increasing
    /// whichever the direction, and maps them here at its boundary: what
    /// it returns and what it hands to observers, sections and predicates.
    #[inline]
    fn user(&self, s: f64) -> f64 {
        if self.backward { -s } else { s }
    }

    /// The engine's time at the user's `t` (the same involution).
    #[inline]
    fn engine(&self, t: f64) -> f64 {
        self.user(t)
    }

    /// The state at [`Run::t`] (after an event: the state the run goes on
    /// from, on the surfaces of the event).
    #[must_use]
    pub fn x(&self) -> &State<N> {
        self.stopped_at.as_ref().map_or_else(|| self.drive.x(), |(_, x)| x)
    }

    /// The mode the next step runs in (after an event: the new mode).
    #[must_use]
    pub fn mode(&self) -> &Mode {
        self.drive.mode()
    }

    /// The time the run ends at (the end of its span unless
    /// [`Run::set_stop_time`] moved it).
    #[must_use]
    pub fn stop_time(&self) -> f64 {
        self.user(self.t_end)
    }

    /// The last step `(start, end)` (its `end` the event time when an event
    /// ended it), on which [`Run::interpolate`] answers; `None` before the
    /// first step. In the direction of integration: `start > end` for a
    /// backward run.
    #[must_use]
    pub fn last_step(&self) -> Option<(f64, f64)> {
        self.drive.last_step().map(|(a, b)| (self.user(a), self.user(b)))
    }

    /// The state at `t` on the last step, from its interpolant (the
    /// method's dense output, of the mode the step ran in; at the step's
    /// end exactly, [`Run::x`]: after an event, the state the run goes on
    /// from, on the event's surfaces); `None` for a
    /// `t` outside [`Run::last_step`]. DOP853 builds its interpolant on
    /// the first request (3 evaluations of the model).
    pub fn interpolate(&mut self, t: f64) -> Option<State<N>> {
        let mut out = self.scratch.clone();
        self.drive.interpolate(self.engine(t), &mut out).then_some(out)
    }

    /// The solution so far: output points, event log, dense history. Its
    /// [`Stats`](crate::Stats) are brought up to date by [`Run::finish`]
    /// (read [`Run::stats`] while running).
    #[must_use]
    pub fn solution(&self) -> &Solution<N> {
        self.drive.solution()
    }

    /// The work counters so far.
    pub fn stats(&mut self) -> crate::Stats {
        self.drive.sync_stats();
        self.drive.solution().stats
    }

    /// How the run ended, if it has (an error is not an ending: see
    /// [`Run::error`]).
    #[must_use]
    pub fn ending(&self) -> Option<&Ending> {
        match &self.status {
            Status::Ended(e) => Some(e),
            _ => None,
        }
    }

    /// The error that stopped the run, if one did.
    #[must_use]
    pub fn error(&self) -> Option<&RunError> {
        match &self.status {
            Status::Failed(e) => Some(e),
            _ => None,
        }
    }

    /// Move the run's end to `t` (later or earlier than its span's end,
    /// not behind [`Run::t`] in the direction of integration: for a
    /// backward run, not above it). A run that had ended at its stop time
    /// goes on to the new one; a run ended otherwise, or failed, stays so.
    ///
    /// # Errors
    ///
    /// [`SetupError::NonFiniteTime`] for a non-finite `t`;
    /// [`SetupError::EmptyOrReversedSpan`] for `t` behind the current time
    /// (equal ends the run there): a run does not turn round.
    pub fn set_stop_time(&mut self, t: f64) -> Result<(), SetupError> {
        if !t.is_finite() {
            return Err(SetupError::NonFiniteTime { what: "stop time", value: t });
        }
        let s = self.engine(t);
        if s < self.now() {
            return Err(SetupError::EmptyOrReversedSpan { t0: self.t(), t_end: t });
        }
        self.t_end = s;
        self.drive.set_end(s);
        if matches!(&self.status, Status::Ended(e) if e.reason == StopReason::StopTime) && s > self.now() {
            self.status = Status::Going;
        }
        Ok(())
    }

    // ---- observers and stop conditions ----

    /// Call `f` after every step (and every event, which ends a step) with
    /// the run and what the step did; [`Control::Stop`] ends the run there
    /// ([`StopReason::Observer`]). Observers run in the order added, after
    /// the stop conditions; one that stops skips the rest.
    pub fn observe(&mut self, f: impl FnMut(&mut Run<'a, N>, &Advance) -> Control + 'a) -> &mut Self {
        self.observers.push(Box::new(f));
        self
    }

    /// End the run at the `count`-th crossing of the section `s(t, x) = 0`
    /// in `direction` ([`Direction::Rising`]: from `s < 0` to `s > 0`),
    /// located on the step's interpolant by bisection to adjacent floats;
    /// the state there becomes the run's last point. Sign changes are
    /// looked for between step ends (a section crossed twice within one
    /// step is not seen: bound the step with
    /// [`Options::max_step`](crate::Options::max_step) if it can be). A
    /// `count` of 0 ends the run at once.
    pub fn stop_after_crossings(
        &mut self,
        s: impl FnMut(f64, &State<N>) -> f64 + 'a,
        direction: Direction,
        count: usize,
    ) -> &mut Self {
        let watch = self.watch(Box::new(s), direction);
        self.conditions.push(Condition::Crossings { watch, count: 0, target: count });
        self
    }

    /// End the run once the crossings of the section `s(t, x) = 0` in
    /// `direction` (located as in [`Run::stop_after_crossings`]) have
    /// repeated with a period for `periods` periods: the smallest `p` such
    /// that each of the last `periods·p` crossing states returns to within
    /// `rtol` of the one `p` crossings before, in the sense of
    /// [`detect_period`](crate::detect_period) (which this applies to each of the last `periods`
    /// cycles), for periods of up to 256 crossings (the crossings of the
    /// last `(periods + 1)·256` are kept). The run ends at the last
    /// compared crossing, with the [`Period`] in [`StopReason::Periodic`].
    /// A section value that is NaN at a step end forgets the side, for this
    /// condition and for [`Run::stop_after_crossings`]: a change of sign
    /// across NaN values is not a crossing (its zero cannot be located).
    pub fn stop_after_periods(
        &mut self,
        s: impl FnMut(f64, &State<N>) -> f64 + 'a,
        direction: Direction,
        periods: usize,
        rtol: f64,
    ) -> &mut Self {
        let watch = self.watch(Box::new(s), direction);
        self.conditions.push(Condition::Periods { watch, crossings: Vec::new(), periods: periods.max(1), rtol });
        self
    }

    /// End the run at the `count`-th logged event that `keep` accepts (e.g.
    /// every stick onset of one guard), at its time.
    /// Events logged before the condition is added do not count, except
    /// the events at `t0` of a run that has not stepped yet (a motion that
    /// starts stuck is logged sticking at `t0`).
    pub fn stop_after_events(&mut self, keep: impl FnMut(&Event) -> bool + 'a, count: usize) -> &mut Self {
        let seen = if self.last_step().is_none() { 0 } else { self.solution().events.len() };
        self.conditions.push(Condition::Events { keep: Box::new(keep), count: 0, target: count, seen });
        self
    }

    /// End the run at the first step end where `pred(t, x)` holds (checked
    /// at step ends and events, not located inside a step: for a located
    /// stop, use a section).
    pub fn stop_when(&mut self, pred: impl FnMut(f64, &State<N>) -> bool + 'a) -> &mut Self {
        self.conditions.push(Condition::Predicate(Box::new(pred)));
        self
    }

    /// Act on the run at the current time: `change(x, memory)` may change
    /// the state and the model's discrete memory (and, through interior
    /// mutability the caller shares with the model, its parameters: the
    /// guide's "Actions at events" shows a `Cell`). The engine then decides
    /// the mode again at the new state (as at t0: a surface reached slides,
    /// a contact at rest closes), restarts the integrator afresh (its
    /// step-size memory and interpolant dropped), outputs both sides (the
    /// state before and after, at one time) and logs an
    /// [`EventKind::Action`](crate::EventKind::Action) with both states,
    /// then every change of the mode. Typically called after
    /// [`Run::next_event`] returned an event. Returns `Ok(false)` and
    /// changes nothing on an ended run.
    ///
    /// ```
    /// use filippov::nalgebra::SVector;
    /// use filippov::{Advance, Method, ModelFn, Options, Run};
    /// // x' = 1 from 0; at t = 1 the caller adds 2 (DifferentialEquations.jl's `u += 2`)
    /// let model = ModelFn::new(|_t, _x: &SVector<f64, 1>, _m, dx: &mut SVector<f64, 1>| dx[0] = 1.0);
    /// let mut run = Run::new(&model, Method::Dopri5, (0.0, 2.0), SVector::from([0.0]), &Options::default()).unwrap();
    /// assert!(matches!(run.advance_to(1.0).unwrap(), Advance::Reached { .. }));
    /// assert!(run.modify(|x, _memory| x[0] += 2.0).unwrap());
    /// run.run_to_end().unwrap();
    /// let sol = run.finish().unwrap();
    /// assert!((sol.last().unwrap().1[0] - 4.0).abs() < 1e-12);
    /// // both sides of the change are in the trajectory, in order
    /// let k = sol.t.iter().position(|&t| t == 1.0).unwrap();
    /// assert_eq!(sol.t[k + 1], 1.0);
    /// assert!((sol.x[k][0] - 1.0).abs() < 1e-12 && (sol.x[k + 1][0] - 3.0).abs() < 1e-12);
    /// ```
    ///
    /// # Errors
    ///
    /// A failed run's error; a non-finite state after the change
    /// ([`RunError::NonFiniteState`]); an error of the model at the new
    /// state (the run has then failed, as for any run error).
    pub fn modify(&mut self, mut change: impl FnMut(&mut State<N>, &mut [i64])) -> Result<bool, RunError> {
        match &self.status {
            Status::Ended(_) => return Ok(false),
            Status::Failed(e) => return Err(e.clone()),
            Status::Going => {}
        }
        // (the change is logged as an engine step's records are)
        self.drive.solution_mut().last_to_engine_time();
        let changed = self.drive.modify(&mut change);
        self.drive.solution_mut().map_to_user_time();
        match changed {
            Ok(()) => Ok(true),
            Err(e) => Err(self.fail(e)),
        }
    }

    fn watch(&self, mut s: SectionFn<'a, N>, direction: Direction) -> Watch<'a, N> {
        let (t, x) = (self.t(), self.x().clone());
        let v = s(t, &x);
        Watch { sign: sign3(v), zero: None, s, direction }
    }

    // ---- stepping ----

    /// One accepted step (ended early by an event), its output and events
    /// recorded, then the stop conditions and observers. The step that
    /// reaches the stop time is returned as a step; the run has then ended
    /// ([`StopReason::StopTime`], [`Run::ending`]) and every later call
    /// returns [`Advance::Ended`]. A terminal event, a stop condition or an
    /// observer that stops returns [`Advance::Ended`] at once (the step's
    /// records are in the log).
    ///
    /// # Errors
    ///
    /// The [`RunError`] that stopped the run (naming its time and cause);
    /// every later call returns it again, and [`Run::finish`] hands it over
    /// with the trajectory so far.
    pub fn step(&mut self) -> Result<Advance, RunError> {
        let t_end = self.t_end;
        self.step_to(t_end)
    }

    /// Steps until an event changes the mode (that step's
    /// [`Advance::Event`]) or the run ends.
    ///
    /// # Errors
    ///
    /// As [`Run::step`].
    pub fn next_event(&mut self) -> Result<Advance, RunError> {
        loop {
            match self.step()? {
                Advance::Step { .. } => {}
                other => return Ok(other),
            }
        }
    }

    /// Steps until time `t` (the last step shortened to land on it, keeping
    /// the step size for the next), then [`Advance::Reached`] with every
    /// event logged on the way; the run goes on from there. A `t` at or
    /// beyond the stop time runs to the end ([`Advance::Ended`]); a `t`
    /// before [`Run::t`] (or NaN) returns at once. An ended run says
    /// [`Advance::Ended`], a failed one returns its error.
    ///
    /// # Errors
    ///
    /// As [`Run::step`].
    pub fn advance_to(&mut self, t: f64) -> Result<Advance, RunError> {
        match &self.status {
            Status::Ended(e) => return Ok(Advance::Ended(e.clone())),
            Status::Failed(e) => return Err(e.clone()),
            Status::Going => {}
        }
        let first = self.solution().events.len();
        let s = self.engine(t);
        if s.is_nan() {
            // (a time that is not after the current one: nothing to do)
            return Ok(Advance::Reached { t: self.t(), events: first..first });
        }
        while self.now() < s.min(self.t_end) {
            if let Advance::Ended(e) = self.step_to(s.min(self.t_end))? {
                return Ok(Advance::Ended(e));
            }
        }
        if s >= self.t_end {
            return self.step();
        }
        Ok(Advance::Reached { t: self.t(), events: first..self.solution().events.len() })
    }

    /// Drive the run to its end.
    ///
    /// # Errors
    ///
    /// As [`Run::step`].
    pub fn run_to_end(&mut self) -> Result<Ending, RunError> {
        if self.conditions.is_empty() && self.observers.is_empty() && matches!(self.status, Status::Going) {
            // nothing to check between steps: the engine's steps back to
            // back (what `solve` runs), without the per-step report
            while self.drive.t() < self.t_end {
                match self.advance_engine(self.t_end) {
                    Ok(Stepped::Terminal) => break,
                    Ok(_) => {}
                    Err(e) => return Err(self.fail(e)),
                }
            }
        }
        loop {
            if let Advance::Ended(e) = self.step()? {
                return Ok(e);
            }
        }
    }

    /// The solution, as [`solve`](crate::solve) returns it: the whole run
    /// if it ended, the part so far if it did not; with the error and the
    /// trajectory up to it if it failed. A storage overflow (the output
    /// cut short) is an error here too.
    ///
    /// # Errors
    ///
    /// [`SolveError::Run`] with the [`Incomplete`] solution.
    pub fn finish(mut self) -> SolveResult<N> {
        if !matches!(self.status, Status::Failed(_)) {
            // (an accumulation of impacts summed beyond where the run ends)
            self.drive.solution_mut().last_to_engine_time();
            let pending = self.drive.finish_pending();
            self.drive.solution_mut().map_to_user_time();
            if let Err(e) = pending {
                self.fail(e);
            }
        }
        self.drive.sync_stats();
        if let Some((s, x)) = self.stopped_at.take() {
            let t = self.user(s);
            self.drive.solution_mut().truncate_after(t, &x, self.grid);
        }
        if let Status::Ended(e) = &self.status {
            self.drive.solution_mut().set_ending(e.clone());
        }
        let error = match std::mem::replace(&mut self.status, Status::Going) {
            Status::Failed(e) => Some(e),
            _ => None,
        };
        let solution = std::mem::replace(self.drive.solution_mut(), Solution::new(Vec::new(), Method::Rk4, false));
        // a storage overflow is the first cause when it cut the output short
        match (solution.overflow_error(), error) {
            (Some(error), _) | (None, Some(error)) => Err(SolveError::Run(Box::new(Incomplete { error, solution }))),
            (None, None) => Ok(solution),
        }
    }

    /// One engine step towards `t_stop` (engine time); the solution's new
    /// records brought to user time (the one bracket around every engine
    /// step).
    fn advance_engine(&mut self, t_stop: f64) -> Result<Stepped, RunError> {
        if !self.backward {
            return self.drive.advance(t_stop);
        }
        self.drive.solution_mut().last_to_engine_time();
        let stepped = self.drive.advance(t_stop);
        self.drive.solution_mut().map_to_user_time();
        stepped
    }

    /// One step towards `t_stop` (engine time, ≤ the stop time), then
    /// conditions and observers.
    fn step_to(&mut self, t_stop: f64) -> Result<Advance, RunError> {
        match &self.status {
            Status::Ended(e) => return Ok(Advance::Ended(e.clone())),
            Status::Failed(e) => return Err(e.clone()),
            Status::Going => {}
        }
        if let Some(reason) = self.at_once() {
            return Ok(self.end(reason));
        }
        if self.now() >= self.t_end {
            return Ok(self.end(StopReason::StopTime));
        }
        let first = self.solution().events.len();
        let stepped = match self.advance_engine(t_stop) {
            Ok(stepped) => stepped,
            Err(e) => return Err(self.fail(e)),
        };
        let (t, events) = (self.user(self.drive.t()), first..self.solution().events.len());
        let advance = match stepped {
            Stepped::Step => Advance::Step { t, events },
            Stepped::Event => Advance::Event { t, events },
            Stepped::Terminal => {
                // a stop condition that fired before the terminal zero ends it first
                if let Some(reason) = self.check_conditions() {
                    return Ok(self.end(reason));
                }
                let reason = match self.solution().terminated {
                    Some((_, guard)) => StopReason::Terminal { guard },
                    None => StopReason::StopTime,
                };
                return Ok(self.end(reason));
            }
        };
        if let Some(reason) = self.check_conditions() {
            return Ok(self.end(reason));
        }
        if self.drive.t() >= self.t_end {
            // the last step is reported as a step; the next call says the run ended
            self.end(StopReason::StopTime);
        }
        if self.notify(&advance) && self.ending().is_none() {
            return Ok(self.end(StopReason::Observer));
        }
        Ok(advance)
    }

    /// The run failed with `e` (the model's own fault first): kept, and
    /// returned by every later call.
    fn fail(&mut self, e: RunError) -> RunError {
        let backward = self.backward;
        let e = map_error_time(self.drive.fault(e), |s| if backward { -s } else { s });
        self.drive.sync_stats();
        self.status = Status::Failed(e.clone());
        e
    }

    fn end(&mut self, reason: StopReason) -> Advance {
        if let StopReason::Terminal { guard } = reason {
            // (Options::terminal_after: the run ends as at a terminal event)
            let t = self.t();
            self.drive.solution_mut().terminate_at_user_time(t, guard);
        }
        self.drive.sync_stats();
        self.status = Status::Ended(Ending { t: self.t(), reason });
        self.ended()
    }

    fn ended(&self) -> Advance {
        match &self.status {
            Status::Ended(e) => Advance::Ended(e.clone()),
            _ => unreachable!("called on an ended run"),
        }
    }

    /// The observers, each with the run (taken out meanwhile, so that an
    /// observer sees the run without them). True: one asked to stop.
    fn notify(&mut self, advance: &Advance) -> bool {
        if self.observers.is_empty() {
            return false;
        }
        let mut observers = std::mem::take(&mut self.observers);
        let stop = observers.iter_mut().any(|f| f(self, advance) == Control::Stop);
        observers.append(&mut self.observers);
        self.observers = observers;
        stop
    }

    /// A condition that asks for no crossing or event at all (a count of
    /// 0) ends the run where it stands, before any step.
    fn at_once(&self) -> Option<StopReason> {
        self.conditions.iter().enumerate().find_map(|(condition, c)| match c {
            Condition::Crossings { target: 0, .. } => Some(StopReason::Crossings { condition, count: 0 }),
            Condition::Events { target: 0, .. } => Some(StopReason::Events { condition, count: 0 }),
            Condition::Occurrences { target: 0, guard, .. } => Some(StopReason::Terminal { guard: *guard }),
            _ => None,
        })
    }

    /// The stop conditions on the last step: the earliest in time to fire
    /// ends the run (the first added among those recognised at one step
    /// end at equal times; a section exactly zero at a step end is
    /// recognised at the next step end where it has a sign, dated at the
    /// zero), inside the step if it is a located crossing.
    fn check_conditions(&mut self) -> Option<StopReason> {
        if self.conditions.is_empty() {
            return None;
        }
        let (a, b) = self.drive.last_step()?;
        // the state at the step end into a buffer of the run (no state
        // allocated per step for a `Dyn` model)
        let t = self.drive.t();
        let mut x = self.x_now.take().unwrap_or_else(|| self.scratch.clone());
        x.copy_from(self.drive.x());
        let mut conditions = std::mem::take(&mut self.conditions);
        let mut fired: Option<(f64, State<N>, StopReason)> = None;
        for (k, c) in conditions.iter_mut().enumerate() {
            if let Some((tc, xc, reason)) = self.check_one(k, c, (a, b), t, &x) {
                if fired.as_ref().is_none_or(|(tf, _, _)| tc < *tf) {
                    fired = Some((tc, xc, reason));
                }
            }
        }
        self.conditions = conditions;
        self.x_now = Some(x);
        let (tc, xc, reason) = fired?;
        if tc < t {
            self.stopped_at = Some((tc, xc));
        }
        Some(reason)
    }

    fn check_one(
        &mut self,
        k: usize,
        c: &mut Condition<'a, N>,
        step: (f64, f64),
        t: f64,
        x: &State<N>,
    ) -> Option<(f64, State<N>, StopReason)> {
        match c {
            Condition::Crossings { watch, count, target } => {
                // (a target of 0 ended the run before its first step: `at_once`)
                let crossing = self.crossing(watch, step, t, x)?;
                *count += 1;
                (*count >= *target).then_some((
                    crossing.t,
                    crossing.x,
                    StopReason::Crossings { condition: k, count: *count },
                ))
            }
            Condition::Periods { watch, crossings, periods, rtol } => {
                let crossing = self.crossing(watch, step, t, x)?;
                crossings.push(crossing);
                let keep = (*periods + 1) * MAX_PERIOD_CROSSINGS;
                if crossings.len() > 2 * keep {
                    crossings.drain(..crossings.len() - keep);
                }
                let mut period = periodic_for(crossings, *periods, *rtol)?;
                (period.start, period.end) = (self.user(period.start), self.user(period.end));
                let last = crossings.last()?;
                Some((last.t, last.x.clone(), StopReason::Periodic { condition: k, period }))
            }
            Condition::Events { keep, count, target, seen } => {
                let (te, xe) = self.nth_event(seen, count, *target, |e| keep(e), t, x)?;
                Some((te, xe, StopReason::Events { condition: k, count: *count }))
            }
            Condition::Occurrences { guard, count, target, seen } => {
                let guard = *guard;
                let (te, xe) = self.nth_event(
                    seen,
                    count,
                    *target,
                    |e| e.guard == guard && e.kind != crate::EventKind::Action,
                    t,
                    x,
                )?;
                Some((te, xe, StopReason::Terminal { guard }))
            }
            Condition::Predicate(pred) => {
                pred(self.user(t), x).then(|| (t, x.clone(), StopReason::Predicate { condition: k }))
            }
        }
    }

    /// The `target`-th event that `keep` counts, if among those logged since
    /// `seen` (`count` the ones counted so far): its time (engine time) and
    /// the state there, from the last step ending at `(t, x)`.
    fn nth_event(
        &mut self,
        seen: &mut usize,
        count: &mut usize,
        target: usize,
        mut keep: impl FnMut(&crate::Event) -> bool,
        t: f64,
        x: &State<N>,
    ) -> Option<(f64, State<N>)> {
        let sol = self.drive.solution();
        let mut hit = None;
        for (k, e) in sol.events.iter().enumerate().skip(*seen) {
            if *count < target && keep(e) {
                *count += 1;
                if *count >= target {
                    hit = Some(k);
                }
            }
        }
        *seen = sol.events.len();
        let e = &sol.events[hit?];
        // the state after the event, as a step ending at it leaves (the
        // log's, if it keeps states)
        let (et, logged) = (e.t, if e.x_after().is_empty() { e.x.clone() } else { e.x_after().to_vec() });
        // (the log is in user time)
        let te = self.engine(et);
        if te == t {
            return Some((te, x.clone()));
        }
        let mut out = self.scratch.clone();
        if self.drive.interpolate(te, &mut out) {
            return Some((te, out));
        }
        // before the last step: an event in the same transition as a jump
        // past it (the impact that starts a Zeno jump)
        if logged.len() == out.len() {
            out.copy_from_slice(&logged);
            return Some((te, out));
        }
        let sol = self.drive.solution();
        if let Some(k) = sol.t.iter().rposition(|&tk| tk == et) {
            return Some((te, sol.x[k].clone()));
        }
        sol.eval(et).map(|x| (te, x))
    }

    /// The crossing of `watch`'s section in its direction on the last step
    /// `[a, b]` ending at `(t, x)`, if its sign changed there (engine times;
    /// the section sees the user's).
    fn crossing(&mut self, watch: &mut Watch<'a, N>, (a, b): (f64, f64), t: f64, x: &State<N>) -> Option<Crossing<N>> {
        let v = (watch.s)(self.user(t), x);
        if v.is_nan() {
            // no sign there: the side is forgotten, so that a change across
            // NaN values (where the zero cannot be located) is not counted
            watch.sign = 0.0;
            watch.zero = None;
            return None;
        }
        let sign = sign3(v);
        if sign == 0.0 {
            if watch.sign != 0.0 && watch.zero.is_none() {
                watch.zero = Some((t, x.clone()));
            }
            return None;
        }
        let (before, zero) = (watch.sign, watch.zero.take());
        watch.sign = sign;
        if before == 0.0 || before == sign || !watch.direction.admits(before, sign) {
            return None;
        }
        if let Some((tz, xz)) = zero {
            return Some(Crossing { t: tz, x: xz });
        }
        // bisection on the interpolant: `s` has the old sign at `lo`, the
        // new one at `hi` (≤ 64 halvings reach adjacent floats)
        let (mut lo, mut hi) = (a, b.min(t));
        let mut at = x.clone();
        for _ in 0..200 {
            let mid = lo + (hi - lo) / 2.0;
            if mid <= lo || mid >= hi {
                break;
            }
            if !self.drive.interpolate(mid, &mut self.scratch) {
                return None;
            }
            let sm = (watch.s)(self.user(mid), &self.scratch);
            if sm.is_nan() {
                break; // (no sign to bracket on: the bracket so far)
            }
            if sign3(sm) == before {
                lo = mid;
            } else {
                hi = mid;
                at.copy_from(&self.scratch);
            }
        }
        Some(Crossing { t: hi, x: at })
    }
}

/// Longest period, in section crossings, that [`Run::stop_after_periods`]
/// looks for (it keeps the crossings of `(periods + 1)` such periods).
pub(crate) const MAX_PERIOD_CROSSINGS: usize = 256;

/// The smallest period `p` (up to [`MAX_PERIOD_CROSSINGS`]) for which each
/// of the last `periods·p` crossing states returns to within `rtol` of the
/// one `p` crossings before, as [`detect_period`](crate::detect_period) measures it
/// (`|x_k − x_{k−p}|_∞ ≤ rtol·(1 + |x_k|_∞)`), with the period of the last
/// cycle. Each `p` stops at its first failed return, so a motion that never
/// repeats costs about one comparison per candidate and crossing.
fn periodic_for<N: Dim>(crossings: &[Crossing<N>], periods: usize, rtol: f64) -> Option<Period>
where
    DefaultAllocator: Allocator<N>,
{
    let k = crossings.len();
    // a NaN never returns
    let mismatch = |j: usize, p: usize| {
        let m = return_mismatch(&crossings[j].x, &crossings[j - p].x);
        if m.is_nan() { f64::INFINITY } else { m }
    };
    (1..=(k / (periods + 1)).min(MAX_PERIOD_CROSSINGS)).find_map(|p| {
        // newest first, stopping at the first failed return; the last
        // cycle's worst return is the period's mismatch
        let mut worst = 0.0f64;
        for (n, j) in (k - periods * p..k).rev().enumerate() {
            let m = mismatch(j, p);
            if m > rtol {
                return None;
            }
            if n < p {
                worst = worst.max(m);
            }
        }
        let (start, end) = (crossings[k - 1 - p].t, crossings[k - 1].t);
        Some(Period { period: end - start, crossings: p, start, end, mismatch: worst })
    })
}

/// The user's model with the run's semantics stamped on every mode it is
/// handed, so that [`Mode::semantics`] answers inside the model (the engine
/// builds and copies its modes without knowing the model's laws). One store
/// per call; everything else is forwarded.
pub(crate) struct UnderSemantics<M> {
    model: M,
    semantics: crate::options::Semantics,
}

impl<M> UnderSemantics<M> {
    pub(crate) fn new(model: M, opts: &Options) -> Self {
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
    #[inline]
    fn rhs_component(&self, t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
        mode.set_semantics(self.semantics);
        self.model.rhs_component(t, x, mode, c)
    }
    fn guards(&self) -> Guards {
        self.model.guards()
    }
    fn initial_memory(&self, t0: f64, x0: &State<M::N>) -> Vec<i64> {
        self.model.initial_memory(t0, x0)
    }
    fn reset(&self, id: GuardId, t: f64, x: &mut State<M::N>, memory: &mut [i64], mode: &Mode) {
        mode.set_semantics(self.semantics);
        self.model.reset(id, t, x, memory, mode);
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
    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        self.model.jacobian_bandwidth()
    }
}

/// Backward or not, the span and the options the engine runs on.
type EngineSpan<'o> = (bool, (f64, f64), std::borrow::Cow<'o, Options>);

/// The problem as the engine runs it: forward, as given; backward
/// (`t_end < t0`), checked in user time (span, grid decreasing from `t0`),
/// then reversed to `(−t0, −t_end)` with the grid `g ↦ −g` (options owned
/// only then).
fn directed<'o>(t_span: (f64, f64), opts: &'o Options, guards: &Guards) -> Result<EngineSpan<'o>, SetupError> {
    let (t0, t_end) = t_span;
    // (a NaN end is the engine's check to refuse)
    if t_end.partial_cmp(&t0) != Some(std::cmp::Ordering::Less) {
        return Ok((false, t_span, std::borrow::Cow::Borrowed(opts)));
    }
    check_span(t_span, opts.grid.as_deref())?;
    if let Some((_, g)) = guards.iter().find(|(_, g)| g.contact.is_some()) {
        return Err(SetupError::BackwardContact { name: g.name.clone() });
    }
    let mut reversed = opts.clone();
    if let Some(g) = &mut reversed.grid {
        for t in g.iter_mut() {
            *t = -*t;
        }
    }
    Ok((true, (-t0, -t_end), std::borrow::Cow::Owned(reversed)))
}

/// Before the stiff method allocates: its two `n × n` matrices (the
/// Jacobian, the LU factors) within [`MAX_STORED_VALUES`].
pub(crate) fn check_matrices(n: usize) -> Result<(), SetupError> {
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
pub(crate) fn check_storage(n: usize, opts: &Options) -> Result<(), SetupError> {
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

//! The event engine: drives the integrator one accepted step at a time,
//! finds guard zeros on the dense output, classifies them (Filippov) and
//! restarts in the new mode. Each stage has its own module and owns the
//! guarantee stated for it in `docs/guarantees.md`:
//!
//! 1. **Detect** ([`detect`]): every watched guard on every step. Affine
//!    guards exactly (a polynomial in the step fraction θ, roots isolated
//!    in the Bernstein basis); other guards by the Hermite enclosure;
//!    sliding surfaces by their exit conditions (multiplier within its
//!    bound, surface attracting) sampled along the step.
//! 2. **Locate** ([`locate`]): the earliest zero is bracketed in θ to 4 ulp
//!    of 1; its zero is estimated inside the final bracket (exact where the
//!    guard is exactly zero). Zeros of other guards within the tie width
//!    are handled at the same instant.
//! 3. **Classify** ([`classify`]; on the engine [`transition`]): cross /
//!    slide / stick / graze / repel from the two side fields' rates, then
//!    the joint active-set check of the sliding surfaces, into a
//!    [`Transition`](transition::Transition): the plain value of what the
//!    event changes. A group of observer events only records: the step goes
//!    on untouched and the search resumes after it ([`search`]).
//! 4. **Restart** ([`restart`]): from the located zero itself, projected
//!    onto the affine surfaces of the group; the guards of the group start
//!    the next step exactly on their surface. The step-size proposal comes
//!    from a per-mode memory, capped after a recent event.
//! 5. **Record** ([`record`]): output, event log, event budget, chattering
//!    (the same guard switching back and forth), the progress rule.
//!
//! An event flows one way: classify → transition → restart → record
//! ([`Engine::event`]). A model without guards takes the plain step loop
//! of [`smooth`].
//!
//! Progress: an event of a guard at the same instant as its previous event
//! is resolved without the graze option (a second-order entry slides), and
//! a third one at that instant ends the run with [`RunError::Chattering`]: the
//! engine never loops.

mod checks;
mod classify;
mod detect;
mod jump;
mod locate;
mod record;
mod restart;
mod search;
mod smooth;
pub(crate) mod switched;
mod transition;

use std::rc::Rc;

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::error::{RunError, SetupError};
use crate::events::switched::Switched;
use crate::integration::dense::DenseStep;
use crate::integration::integrator::{Integrator, StartError, check_tolerances};
use crate::integration::method::{DynStepper, Method, Scheme};
use crate::model::{Guard, GuardKind, Guards};
use crate::model::{Misuse, Mode, Model, State};
use crate::options::check_span;
use crate::options::{Options, Semantics};
use crate::outcome::SolveError;
use crate::solution::{Incomplete, Solution};

use detect::THETA_TOL;
use jump::Impacts;
use locate::Bracket;
use record::{ChatterMonitor, Progress, grid_until, record_start, record_step};
use restart::StepMemory;
use search::Resume;
use smooth::Smooth;

/// One run as the entry points hand it over: the model, the span, the
/// initial state, the options.
pub(crate) struct Problem<'o, M: Model>
where
    DefaultAllocator: Allocator<M::N>,
{
    pub(crate) model: M,
    pub(crate) t_span: (f64, f64),
    pub(crate) x0: State<M::N>,
    pub(crate) opts: &'o Options,
}

/// Why a guard is in an event group.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Reason {
    /// The guard itself changed sign.
    Zero,
    /// A sliding surface's multiplier reached its bound, or the surface
    /// stopped attracting (which the classification tells apart).
    Exit,
}

/// A located zero inside the current step (θ units).
#[derive(Debug, Clone, Copy)]
struct Found {
    guard: usize,
    reason: Reason,
    br: Bracket,
}

impl Found {
    /// Where the event happens: the zero inside the bracket; for an exit
    /// from sliding the first point past it (the departure is tangential,
    /// so the error of that is second order, and the field there already
    /// points the way the motion leaves).
    fn theta(&self) -> f64 {
        match self.reason {
            Reason::Zero => self.br.zero(),
            Reason::Exit => self.br.after,
        }
    }
}

/// The accepted step `[ta, tb]` as the detector sees it.
struct StepView<'a, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    ta: f64,
    tb: f64,
    dense: &'a DenseStep<N>,
    x_end: &'a State<N>,
}

impl<N: Dim> StepView<'_, N>
where
    DefaultAllocator: Allocator<N>,
{
    /// The time at step fraction θ (exactly `ta`, `tb` at the ends).
    fn time(&self, th: f64) -> f64 {
        if th >= 1.0 {
            self.tb
        } else if th <= 0.0 {
            self.ta
        } else {
            (self.ta + th * (self.tb - self.ta)).min(self.tb)
        }
    }

    /// The state at step fraction θ (the step end exactly at θ = 1).
    fn state_into(&self, th: f64, out: &mut State<N>) {
        if th >= 1.0 {
            out.copy_from(self.x_end);
        } else {
            self.dense.eval_theta_into(th, out);
        }
    }

    /// Component `j` of the state at step fraction θ (what
    /// [`StepView::state_into`] writes there, one component of it).
    fn component(&self, th: f64, j: usize) -> f64 {
        if th >= 1.0 { self.x_end[j] } else { self.dense.component_theta(th, j) }
    }
}

/// The guards' samples at the ends of the current step, which detection
/// reads and the restart refreshes.
struct GuardSamples {
    /// Guard values at the start of the current step (exactly 0 for the
    /// guards of an event there) and at its end.
    h_start: Vec<f64>,
    h_end: Vec<f64>,
    /// Guard rates `dh/dt` along the field at the start and end of the step
    /// (non-affine guards only: the enclosure test's end slopes).
    d_start: Vec<f64>,
    d_end: Vec<f64>,
    /// A non-affine guard that starts a step on its surface (it had an
    /// event there, at step fraction `origin`) has a value there only known
    /// to the location's accuracy: its trace is read with an offset of this
    /// size that fades out over the stretch in which the guard's motion
    /// would cover it, so that rounding on the wrong side is not taken for
    /// a new zero while later zeros are not shifted (0 for all other
    /// guards). `(size, origin)`.
    offset: Vec<(f64, f64)>,
    /// `[λ.., A..]` of the sliding surfaces at the start of the step.
    lambda_start: Vec<f64>,
    /// DOP853: the quartic part of the interpolant along each affine guard
    /// (per h⁴), last measured (NaN: not yet).
    quartic: Vec<f64>,
    /// An observer's side flipped inside the last step: the next step's
    /// start values were read in the old mode (an affine guard's offset may
    /// depend on the mode), so that step's changes say nothing about the
    /// gradients.
    flipped: bool,
}

impl GuardSamples {
    fn new(m: usize) -> Self {
        GuardSamples {
            h_start: vec![0.0; m],
            h_end: vec![0.0; m],
            d_start: vec![0.0; m],
            d_end: vec![0.0; m],
            offset: vec![(0.0, 0.0); m],
            lambda_start: Vec::new(),
            quartic: vec![f64::NAN; m],
            flipped: false,
        }
    }
}

/// What the engine spends beyond the integrator's own counters.
#[derive(Default)]
struct Counters {
    event_evals: usize,
}

/// Work vectors of the model's dimension, allocated once per run.
struct Buffers<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    scratch: State<N>,
    /// The state at the event being handled (the restart point).
    x_event: State<N>,
    /// The restart point kept while the event is classified (a reset that
    /// fails may overwrite `x_event`; the output keeps the point).
    x_at: State<N>,
    xbuf: State<N>,
    /// The side fields `[f−, f+]` of a switching surface at an event, and
    /// the mode they are evaluated in (`classify::two_sided`).
    f_minus: State<N>,
    f_plus: State<N>,
    side_mode: Mode,
    /// Work lists of the event stages (multipliers, samples, sliding sets),
    /// cleared and refilled: their room stays from event to event.
    values: Vec<f64>,
    indices: Vec<usize>,
    /// The located zeros of the current step, the earliest group of them
    /// and the rest (`Engine::step_once`).
    found: Vec<Found>,
    group: Vec<Found>,
    rest: Vec<Found>,
    /// The fading offsets of the non-affine guards of the event being
    /// handled (`restart_point`).
    offsets: Vec<(usize, f64)>,
    /// The sliding-exit scan's work (`search::exits`).
    exit: search::ExitWork,
    /// Positions interpolated for one sample of the exit scan by component
    /// (stamp, value), per state component (sized at the first such scan).
    memo: Vec<(std::cell::Cell<u32>, std::cell::Cell<f64>)>,
    /// The last stamp used in `memo`.
    memo_stamp: u32,
    /// Methods whose dense output does not start with the field's slope
    /// (Rodas5P): `h·f0 − p'(0)` of the current step, the correction of the
    /// trace of a guard that starts the step on its surface
    /// (`Engine::start_slope_fix`), and whether it is this step's.
    slope_fix: State<N>,
    slope_fix_valid: bool,
}

impl<N: Dim> Buffers<N>
where
    DefaultAllocator: Allocator<N>,
{
    /// Zero work vectors of dimension `n`, empty work lists.
    fn new(n: N) -> Self {
        let zero = State::<N>::zeros_generic(n, U1);
        Buffers {
            scratch: zero.clone(),
            x_event: zero.clone(),
            x_at: zero.clone(),
            xbuf: zero.clone(),
            f_minus: zero.clone(),
            f_plus: zero.clone(),
            side_mode: Mode::default(),
            values: Vec::new(),
            indices: Vec::new(),
            found: Vec::new(),
            group: Vec::new(),
            rest: Vec::new(),
            offsets: Vec::new(),
            exit: search::ExitWork::default(),
            memo: Vec::new(),
            memo_stamp: 0,
            slope_fix: zero,
            slope_fix_valid: false,
        }
    }
}

/// The surfaces sliding in `mode`, into `out`.
fn sliding_set_into(mode: &Mode, out: &mut Vec<usize>) {
    out.clear();
    out.extend((0..mode.len()).filter(|&i| mode.is_sliding_at(i)));
}

/// Guard `i` returned a non-finite value at `t`.
fn non_finite_guard<M: Model>(w: &Switched<M>, i: usize, t: f64) -> RunError
where
    DefaultAllocator: Allocator<M::N>,
{
    RunError::NonFiniteGuard { t, guard: w.id(i), name: w.guard_name(i).to_string() }
}

/// A failure of the integrator's construction: a setup error (nothing
/// ran), or a run error at t0 (the model's field there).
fn start_failure<N: Dim>(error: StartError, solution: Solution<N>) -> SolveError<N>
where
    DefaultAllocator: Allocator<N>,
{
    match error {
        StartError::Setup(e) => SolveError::Setup(e),
        StartError::Run(error) => SolveError::Run(Box::new(Incomplete { error, solution })),
    }
}

/// The model's own fault behind a run error at `t`, if any: a misuse of
/// the mode (first), or a non-finite guard gradient (at the time it was
/// computed). Either comes ahead of the error it led to.
fn model_fault<M: Model>(w: &Switched<M>, t: f64) -> Option<RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    if let Some(m) = w.take_misuse() {
        return Some(misuse_error(m, t, w.sets().len(), w.memory_slots()));
    }
    if let Some((i, t)) = w.take_bad_gradient() {
        return Some(RunError::NonFiniteGuardGradient { t, guard: w.id(i), name: w.guard_name(i).to_string() });
    }
    w.take_false_independence().map(|(i, t)| RunError::InvalidGuard {
        t,
        guard: w.id(i),
        name: w.guard_name(i).to_string(),
        reason: "declared independent, but the sliding sides change state components outside the sliding surfaces' gradients",
    })
}

/// The time of step fraction `th` of the step `[ta, tb]` whose motion is
/// `carried` ahead of its clock, and what is left out (the next restart's
/// `clock_residual`). The time is the clock's own `ta + th·(tb − ta)` (the
/// time at which the detector evaluated the guards), moved by the carried
/// residual once that reaches half an ulp; the residual takes in what the
/// clock's two roundings dropped (error-free product and sum), so that an
/// autonomous motion's event times do not drift. (Rounding
/// `ta + carried + θ·h` once instead reports a guard of `t` alone an ulp
/// off its exact zero in 139 of 320 cases of
/// `a_time_guard_zero_at_a_representable_time_is_reported_within_an_ulp`;
/// this rule in 49.)
fn event_time(ta: f64, tb: f64, th: f64, carried: f64) -> (f64, f64) {
    let h = tb - ta;
    let th = th.clamp(0.0, 1.0);
    let p = th * h;
    let p_err = th.mul_add(h, -p);
    // two-sum of ta and p
    let s = ta + p;
    let back = s - ta;
    let s_err = (ta - (s - back)) + (p - back);
    let hi = s + carried;
    let lo = (carried - (hi - s)) + (s_err + p_err);
    // (hi − tb, hi − ta are exact: within a few ulp of each other)
    if hi > tb {
        (tb, lo + (hi - tb))
    } else if hi < ta {
        (ta, lo + (hi - ta))
    } else {
        (hi, lo)
    }
}

/// The error for a misuse of the mode at `t` by a model with `guards` guards.
fn misuse_error(m: Misuse, t: f64, guards: usize, slots: usize) -> RunError {
    match m {
        Misuse::OutOfRange(index) => RunError::GuardIndexOutOfRange { t, index, guards },
        Misuse::Foreign(guard) => RunError::ForeignGuardHandle { t, guard },
        Misuse::Memory(index) => RunError::MemoryIndexOutOfRange { t, index, slots },
    }
}

/// Every setup check, before the model is evaluated (the guard checks at t0
/// come with the engine's start): names, dimension, span, grid, step
/// options, initial state, tolerances, guard declarations. Returns the
/// solution to fill and the model's guards.
fn check_setup<M: Model>(p: &Problem<'_, M>, method: Method) -> Result<(Solution<M::N>, Guards), SetupError>
where
    DefaultAllocator: Allocator<M::N>,
{
    let (model, x0, opts) = (&p.model, &p.x0, p.opts);
    let names = model.state_names();
    let mut sol = Solution::new(names, method, opts.dense_output);
    let n = model.dim().value();
    if sol.names.len() != n {
        let got = sol.names.len();
        return Err(SetupError::DimensionMismatch { what: "state names", expected: n, got });
    }
    if n == 0 {
        let what = "state (a model needs at least one component)";
        return Err(SetupError::DimensionMismatch { what, expected: 1, got: 0 });
    }
    check_span(p.t_span, opts.grid.as_deref()).and_then(|()| opts.check_steps())?;
    if x0.len() != n {
        return Err(SetupError::DimensionMismatch { what: "initial state", expected: n, got: x0.len() });
    }
    // every option is checked before the model is evaluated (the guard checks at t0)
    check_tolerances(method, opts, x0.as_slice())?;
    let declared = model.guards();
    sol.set_guards(&declared);
    sol.set_event_states(opts.keeps_event_states(n));
    checks::validate_guards(&declared, n)?;
    if let Some((component, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(SetupError::NonFiniteInitialState { component, value });
    }
    Ok((sol, declared))
}

/// The start of a run: every setup check, then the engine (the plain step
/// loop of [`smooth`] for a model without guards), as the driver the
/// stepping [`Run`](crate::Run) owns. A run that stops at t0 keeps its
/// initial point, like any other partial run.
///
/// Only the two constructors below depend on the method `S`; the rest
/// ([`start_with`]) is compiled once per model.
pub(crate) fn start<'a, M: Model + 'a, S: Scheme<M::N> + 'static>(
    p: Problem<'_, M>,
) -> Result<Box<dyn Drive<M::N> + 'a>, SolveError<M::N>>
where
    DefaultAllocator: Allocator<M::N>,
{
    start_with(p, S::METHOD, Smooth::<M, S>::driver, new_stepper::<M, S>)
}

/// A fresh `S` as the event engine holds it.
fn new_stepper<M: Model, S: Scheme<M::N> + 'static>(n: M::N) -> Box<DynStepper<Shared<M>>>
where
    DefaultAllocator: Allocator<M::N>,
{
    Box::new(S::new(n))
}

/// The plain step loop's start ([`Smooth::driver`] for the run's method).
type SmoothStart<'a, M> = fn(
    Problem<'_, M>,
    Solution<<M as Model>::N>,
) -> Result<Box<dyn Drive<<M as Model>::N> + 'a>, SolveError<<M as Model>::N>>;

/// [`start`] for the method `method`, whose plain step loop `smooth` and
/// event-engine stepper `stepper` start.
fn start_with<'a, M: Model + 'a>(
    p: Problem<'_, M>,
    method: Method,
    smooth: SmoothStart<'a, M>,
    stepper: fn(M::N) -> Box<DynStepper<Shared<M>>>,
) -> Result<Box<dyn Drive<M::N> + 'a>, SolveError<M::N>>
where
    DefaultAllocator: Allocator<M::N>,
{
    let (sol, declared) = check_setup(&p, method)?;
    let Problem { model, t_span, x0, opts } = p;
    let grid = opts.grid.as_deref();
    let x_first = x0.clone();
    let keep_t0 = |e: SolveError<M::N>| match e {
        SolveError::Run(mut inc) if inc.solution.is_empty() => {
            record_start(&mut inc.solution, grid, t_span.0, &x_first);
            SolveError::Run(inc)
        }
        e => e,
    };
    if declared.is_empty() {
        return smooth(Problem { model, t_span, x0, opts }, sol).map_err(keep_t0);
    }
    let wrapper = Rc::new(Switched::new(model, &declared, opts.semantics));
    wrapper.set_time_scale(1e-3 * (t_span.1 - t_span.0));
    let stepper = stepper(wrapper.dim());
    match Engine::<M>::start(wrapper, stepper, t_span, x0, opts, sol) {
        Ok(engine) => Ok(Box::new(engine)),
        Err(e) => Err(keep_t0(e)),
    }
}

/// The caller's change of the state and the discrete memory ([`Run::modify`](crate::Run::modify)).
pub(crate) type Change<'c, N> = dyn FnMut(&mut State<N>, &mut [i64]) + 'c;

/// What one [`Drive::advance`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stepped {
    /// A step to its end (record-only events inside it included).
    Step,
    /// A step ended at an event that changed the mode.
    Event,
    /// A terminal event ended the run.
    Terminal,
}

/// What the stepping [`Run`](crate::Run) asks of a running engine; one
/// implementation per engine kind ([`Engine`], [`smooth::Smooth`]), so that
/// the public run type is generic over the dimension only and the engine
/// stays monomorphised per model and scheme (one indirect call per step).
pub(crate) trait Drive<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// One accepted step towards `t_stop` (clamped there, keeping the step
    /// size), ended early by an event; its output and events recorded.
    fn advance(&mut self, t_stop: f64) -> Result<Stepped, RunError>;
    /// Current time and state (the end of the last step, or the event).
    fn t(&self) -> f64;
    fn x(&self) -> &State<N>;
    /// The mode the next step runs in.
    fn mode(&self) -> &Mode;
    /// The last step `[start, end]` the interpolant covers (`end` the event
    /// time when an event ended it); `None` before the first step.
    fn last_step(&self) -> Option<(f64, f64)>;
    /// The state at `t` inside [`Drive::last_step`], from its interpolant.
    fn interpolate(&mut self, t: f64, out: &mut State<N>) -> bool;
    /// The end of the run (where a guard zero is final: there is no next
    /// step), moved by [`Run::set_stop_time`](crate::Run::set_stop_time).
    fn set_end(&mut self, t_end: f64);
    /// The run is being finished where it stands: what is still pending
    /// is logged there (an accumulation of impacts whose limit is after the
    /// run's end).
    fn finish_pending(&mut self) -> Result<(), RunError> {
        Ok(())
    }
    fn solution(&self) -> &Solution<N>;
    fn solution_mut(&mut self) -> &mut Solution<N>;
    /// Counters and the time reached into the solution.
    fn sync_stats(&mut self);
    /// The caller's change of the state and discrete memory at the current
    /// time; the integrator restarts from it (see [`Run::modify`](crate::Run::modify)).
    fn modify(&mut self, change: &mut Change<'_, N>) -> Result<(), RunError>;
    /// The error to report for `e`: the model's own fault first (a misuse
    /// of the mode, a non-finite gradient), which the error is a
    /// consequence of.
    fn fault(&self, e: RunError) -> RunError;
}

/// The wrapper as the integrator holds it: shared with the engine's
/// stages, which call its own (index-based) methods through the `Rc`.
struct Shared<M: Model>(Rc<Switched<M>>)
where
    DefaultAllocator: Allocator<M::N>;

impl<M: Model> Model for Shared<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    type N = M::N;
    #[inline]
    fn dim(&self) -> M::N {
        Model::dim(&*self.0)
    }
    fn state_names(&self) -> Vec<String> {
        Model::state_names(&*self.0)
    }
    #[inline]
    fn rhs(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        Model::rhs(&*self.0, t, x, mode, dx);
    }
    fn jacobian(&self, t: f64, x: &State<M::N>, mode: &Mode, jac: &mut nalgebra::OMatrix<f64, M::N, M::N>) -> bool
    where
        DefaultAllocator: Allocator<M::N, M::N>,
    {
        Model::jacobian(&*self.0, t, x, mode, jac)
    }
    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        Model::jacobian_bandwidth(&*self.0)
    }
}

/// One run of the event engine. The state is grouped by the stage that
/// owns it: `samples` (detect reads, restart refreshes), `memory`
/// (restart), `progress` (record), `count` and `sol` (record).
struct Engine<M: Model>
where
    DefaultAllocator: Allocator<M::N>,
{
    w: Rc<Switched<M>>,
    /// The method is a trait object ([`Stepper`]): the engine is compiled
    /// once per model, not once per model and method.
    integ: Integrator<Shared<M>, DynStepper<Shared<M>>>,
    guards: Rc<[Guard]>,
    /// Guards that produce events in this run (all in exact runs; terminal
    /// and observer guards only in regularized and naive runs).
    watched: Vec<usize>,
    mode: Mode,
    samples: GuardSamples,
    memory: StepMemory,
    progress: Progress,
    count: Counters,
    resume: Resume,
    /// Independent surfaces whose declaration was checked while sliding.
    independence_checked: Vec<bool>,
    /// Per guard: the impacts of a unilateral contact (Zeno detection).
    impacts: Vec<Impacts>,
    /// A Zeno accumulation summed at its last impact `t_k`, whose contact
    /// is closed from there, to be logged when the run reaches its limit
    /// `t∞` (`jump::PendingZeno`).
    pending_zeno: Option<jump::PendingZeno<M::N>>,
    /// The part of the current step start's time that the f64 clock does
    /// not hold (the residual of the last restart time, at most ~½ ulp):
    /// the integrator runs on `t`, the motion is at `t + clock_residual`.
    /// Carried into the next event time, so that restart roundings do not
    /// add up (issue 15 §7: a regular oscillation's events drifted by N
    /// times the rounding of its period).
    clock_residual: f64,
    /// The residual of the event being handled (see `clock_residual`).
    event_residual: f64,
    sol: Solution<M::N>,
    /// Next grid point to fill.
    next_grid: usize,
    /// The run's options (its own copy: a run object owns its engine).
    opts: Options,
    t_end: f64,
    buf: Buffers<M::N>,
    /// The last step as its interpolant covers it (see [`Drive::last_step`]),
    /// and whether an event ended it: the integrator then holds the restart
    /// point, and the interpolant (built at the event) is read as it is.
    last: Option<(f64, f64)>,
    after_event: bool,
    /// A terminal event ended the run: its time (its state is
    /// `buf.x_event`; the integrator stays at the end of its step).
    terminal_at: Option<f64>,
    /// The transition of the last event, kept for the next one to fill
    /// (its modes and vectors keep their room: no allocation per event).
    spare: Option<transition::Transition<M::N>>,
}

impl<M: Model> Engine<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// Checks at t0, the initial mode, the integrator.
    fn start(
        w: Rc<Switched<M>>,
        stepper: Box<DynStepper<Shared<M>>>,
        t_span: (f64, f64),
        x0: State<M::N>,
        opts: &Options,
        mut sol: Solution<M::N>,
    ) -> Result<Self, SolveError<M::N>> {
        let (t0, t_end) = t_span;
        let guards = w.guard_list();
        let m = guards.len();
        let watched: Vec<usize> = (0..m)
            .filter(|&i| {
                opts.semantics == Semantics::Exact
                    || matches!(guards[i].kind, GuardKind::Terminal | GuardKind::Observer | GuardKind::Reset)
            })
            .collect();
        let mut mode = Mode::of_sets(w.sets());
        mode.set_memory(&w.initial_memory(t0, &x0));
        let progress = Progress::new(m, ChatterMonitor::new(m, opts.chatter_span));
        checks::check_declarations(&w, &guards, t0, t_end, &x0, &mode)?;
        let mut x_start = x0;
        let mut start_events = Vec::new();
        if let Err(e) = transition::initial_mode(&w, &guards, &mut mode, t0, &mut x_start, opts, &mut start_events) {
            sol.stats.rhs_evals = w.model_evals();
            let e = model_fault(&w, t0).unwrap_or(e);
            return Err(SolveError::Run(Box::new(Incomplete { error: e, solution: sol })));
        }
        if start_events.len() > opts.max_events {
            // the budget holds at t0 too: the events that fit are kept
            start_events.truncate(opts.max_events);
            sol.stats.rhs_evals = w.model_evals();
            sol.stats.events = start_events.len();
            sol.events.extend(start_events);
            let error = RunError::TooManyEvents { t: t0, max_events: opts.max_events };
            return Err(SolveError::Run(Box::new(Incomplete { error, solution: sol })));
        }
        let init_evals = w.model_evals();
        let integ =
            match Integrator::with_stepper(Shared(Rc::clone(&w)), stepper, mode.clone(), t0, x_start.clone(), opts) {
                Ok(i) => i,
                Err(e) => return Err(start_failure(e, sol)),
            };
        let buf = Buffers::new(w.dim());
        let mut engine = Engine {
            w,
            integ,
            guards,
            watched,
            mode,
            samples: GuardSamples::new(m),
            memory: StepMemory::default(),
            progress,
            count: Counters { event_evals: init_evals },
            resume: Resume::default(),
            independence_checked: vec![false; m],
            impacts: vec![Impacts::NONE; m],
            pending_zeno: None,
            clock_residual: 0.0,
            event_residual: 0.0,
            sol,
            next_grid: 0,
            opts: opts.clone(),
            t_end,
            buf,
            last: None,
            after_event: false,
            terminal_at: None,
            spare: None,
        };
        engine.sol.events.extend(start_events);
        engine.sol.set_start_mode(t0, &engine.mode, opts.semantics);
        let fail_here = |mut engine: Self, e: RunError| {
            engine.finish();
            Err(SolveError::Run(Box::new(Incomplete { error: e, solution: engine.sol })))
        };
        if let Err(e) = engine.check_misuse(t0) {
            return fail_here(engine, e);
        }
        engine.w.set_time_scale(engine.integ.proposed_step());
        if let Err(e) = engine.refresh_start(t0, &x_start, |_| false) {
            return fail_here(engine, e);
        }
        engine.next_grid = record_start(&mut engine.sol, engine.opts.grid.as_deref(), t0, &x_start);
        Ok(engine)
    }

    /// The time the run is at: the end of the last step, or the terminal
    /// event that ended it.
    fn now(&self) -> f64 {
        self.terminal_at.unwrap_or_else(|| self.integ.t())
    }

    /// Counters into the solution.
    fn finish(&mut self) {
        self.sol.set_reached(self.now());
        let s = self.integ.stats();
        let stats = &mut self.sol.stats;
        stats.steps = s.steps;
        stats.rejected = s.rejected;
        stats.dense_evals = s.dense_evals;
        stats.jacobians = s.jacobians;
        stats.factorizations = s.factorizations;
        stats.rhs_evals = self.w.model_evals();
        stats.component_evals = self.w.component_evals();
        stats.event_evals = self.count.event_evals;
        stats.guard_evals = self.w.guard_calls();
        stats.events = self.sol.events.len();
    }

    /// A mode read the model should not have made (an index it does not
    /// have, a handle of another declaration) ends the run.
    /// A non-finite guard gradient ends it too, at the time it was computed.
    fn check_misuse(&self, t: f64) -> Result<(), RunError> {
        match model_fault(&*self.w, t) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// A non-finite gradient from the model's `guard_gradient` ends the run
    /// at the time it was computed.
    fn check_gradient(&self) -> Result<(), RunError> {
        match self.w.take_bad_gradient() {
            Some((i, t)) => {
                Err(RunError::NonFiniteGuardGradient { t, guard: self.w.id(i), name: self.w.guard_name(i).to_string() })
            }
            None => Ok(()),
        }
    }

    /// One accepted step towards `t_stop` with its events (see
    /// [`Drive::advance`]).
    fn step_once(&mut self, t_stop: f64) -> Result<Stepped, RunError> {
        // a step ends at a pending Zeno limit, where it is logged
        let t_stop = self.pending_zeno.as_ref().map_or(t_stop, |p| t_stop.min(p.t));
        self.integ.step(t_stop)?;
        self.buf.slope_fix_valid = false;
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.last = Some((ta, tb));
        self.after_event = false;
        self.check_misuse(tb)?;
        self.memory.learn(self.integ.proposed_step());
        self.w.set_time_scale(tb - ta);
        if self.watched.is_empty() {
            record_step(&mut self.sol, &mut self.integ, self.opts.grid.as_deref(), &mut self.next_grid, tb);
            return Ok(Stepped::Step);
        }
        // (the engine's lists, taken for the step and put back: their room
        // stays from step to step)
        let mut found = std::mem::take(&mut self.buf.found);
        let mut group = std::mem::take(&mut self.buf.group);
        let mut rest = std::mem::take(&mut self.buf.rest);
        let r = self.step_events(tb, &mut found, &mut group, &mut rest);
        self.buf.found = found;
        self.buf.group = group;
        self.buf.rest = rest;
        r
    }

    /// The events of the step just taken (see [`Engine::step_once`]), in the
    /// work lists `found`, `group`, `rest`.
    fn step_events(
        &mut self,
        tb: f64,
        found: &mut Vec<Found>,
        group: &mut Vec<Found>,
        rest: &mut Vec<Found>,
    ) -> Result<Stepped, RunError> {
        found.clear();
        self.detect(0.0, found)?;
        self.exits(found)?;
        self.contact_exits(found)?;
        // (reads of the mode inside guard() during detection)
        self.check_misuse(tb)?;
        // groups of record-only events (observers) are logged and the
        // search goes on in the same step; anything else ends the step
        loop {
            if found.is_empty() {
                self.step_without_events(tb);
                self.log_pending_zeno(tb)?;
                return Ok(Stepped::Step);
            }
            found.sort_by(|a, b| a.br.after.total_cmp(&b.br.after));
            let first = found[0];
            let tie = first.br.after + 2.0 * THETA_TOL;
            group.clear();
            rest.clear();
            for f in found.iter() {
                if f.br.before <= tie { group.push(*f) } else { rest.push(*f) }
            }
            if group.iter().all(|f| self.records_only(f)) {
                std::mem::swap(found, rest);
                self.record_only_group(group, found)?;
                continue;
            }
            return Ok(if self.event(group)? { Stepped::Terminal } else { Stepped::Event });
        }
    }

    /// One event at the earliest group of zeros, one way: the event point
    /// (with the output up to it), the restart point, classify into a
    /// transition, restart, record. Returns true if the run ended (terminal
    /// event).
    fn event(&mut self, group: &[Found]) -> Result<bool, RunError> {
        let te = self.event_point(group[0].theta());
        if self.pending_zeno.as_ref().is_some_and(|p| group.iter().any(|f| p.is_of(f.guard))) {
            // the contact of a pending accumulation lifts off before its
            // limit: the accumulation ends here
            self.flush_pending_zeno(te)?;
        }
        self.last = Some((self.integ.t_prev(), te));
        self.after_event = true;
        let mut offsets = std::mem::take(&mut self.buf.offsets);
        self.restart_point(group, te, &mut offsets)?;
        let evals_before = self.w.model_evals();
        self.buf.x_at.copy_from(&self.buf.x_event);
        let tr = match self.classify_group(group, te, &offsets) {
            Ok(tr) => tr,
            Err(e) => {
                // the trajectory up to the event is kept: its point there (a
                // reset that failed may have overwritten the event state)
                if (self.opts.grid.is_none() || self.opts.save_events) && self.sol.last().is_none_or(|(t, _)| t < te) {
                    self.sol.push(te, self.buf.x_at.clone());
                }
                return Err(e);
            }
        };
        self.mode.replace_with(&tr.after);
        if let Some(i) = tr.terminal {
            // the run ends at the zero: nothing to restart (an accumulation
            // still pending ends there too)
            self.flush_pending_zeno(te)?;
            self.record_event(&tr)?;
            self.sol.terminated = Some((te, self.mode.id(i)));
            self.terminal_at = Some(te);
            return Ok(true);
        }
        self.restart(&tr, group, &offsets, evals_before)?;
        self.buf.offsets = offsets;
        self.clock_residual = self.event_residual;
        self.record_event(&tr)?;
        self.check_new_independent(&tr.new_slides, te)?;
        let zeno = tr.jump.as_ref().and_then(|j| j.zeno);
        self.spare = Some(tr);
        if let Some((i, t_inf)) = zeno {
            self.zeno_jump(i, t_inf)?;
        }
        Ok(false)
    }

    /// The event at step fraction `th`: its time, its state into
    /// `buf.x_event`, the grid output up to it from the old mode's step,
    /// and the step into the dense history.
    fn event_point(&mut self, th: f64) -> f64 {
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.integ.ensure_dense();
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        let (te, residual) = event_time(ta, tb, th, self.clock_residual);
        self.event_residual = residual;
        view.state_into(th, &mut self.buf.x_event);
        if let Some(g) = self.opts.grid.as_deref() {
            grid_until(&mut self.sol, g, &mut self.next_grid, view.dense, (tb, self.integ.x()), te);
        }
        self.sol.push_dense(self.integ.dense_ref());
        te
    }

    /// The first time an `independent()` surface slides, its declaration is
    /// checked in the state where it matters (at t0 a coupling can be
    /// invisible: the component that carries it may be zero there).
    fn check_new_independent(&mut self, new_slides: &[usize], t: f64) -> Result<(), RunError> {
        for &i in new_slides {
            if self.guards[i].independent && self.mode.is_sliding_at(i) && !self.independence_checked[i] {
                self.independence_checked[i] = true;
                let b = &mut self.buf;
                let work = (&mut b.side_mode, &mut b.f_minus, &mut b.f_plus);
                checks::check_independent(&self.w, &self.guards, i, t, self.integ.x(), &self.mode, work)?;
            }
        }
        Ok(())
    }
}

impl<M: Model> Drive<M::N> for Engine<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    fn advance(&mut self, t_stop: f64) -> Result<Stepped, RunError> {
        if self.terminal_at.is_some() {
            return Ok(Stepped::Terminal);
        }
        self.step_once(t_stop)
    }
    fn t(&self) -> f64 {
        self.now()
    }
    fn x(&self) -> &State<M::N> {
        if self.terminal_at.is_some() { &self.buf.x_event } else { self.integ.x() }
    }
    fn mode(&self) -> &Mode {
        &self.mode
    }
    fn last_step(&self) -> Option<(f64, f64)> {
        self.last
    }
    fn interpolate(&mut self, t: f64, out: &mut State<M::N>) -> bool {
        let Some((a, b)) = self.last else { return false };
        if !(a..=b).contains(&t) {
            return false;
        }
        if t == b {
            // the step's end, or the state the run goes on from after an event
            out.copy_from(Drive::x(self));
            return true;
        }
        if !self.after_event {
            // (after an event the interpolant was built at the event, and
            // the integrator already holds the restart point)
            self.integ.ensure_dense();
        }
        self.integ.dense_ref().eval_into(t, out);
        true
    }
    fn finish_pending(&mut self) -> Result<(), RunError> {
        let t = self.now();
        self.flush_pending_zeno(t)
    }
    fn set_end(&mut self, t_end: f64) {
        self.t_end = t_end;
    }
    fn solution(&self) -> &Solution<M::N> {
        &self.sol
    }
    fn solution_mut(&mut self) -> &mut Solution<M::N> {
        &mut self.sol
    }
    fn sync_stats(&mut self) {
        self.finish();
    }
    fn modify(&mut self, change: &mut Change<'_, M::N>) -> Result<(), RunError> {
        self.act(change)
    }
    fn fault(&self, e: RunError) -> RunError {
        // a misuse of the mode (or a non-finite gradient) comes first: the
        // error it led to (a repelling surface, a singular sliding, a
        // non-finite rate, ...) is its consequence
        model_fault(&self.w, e.t()).unwrap_or(e)
    }
}

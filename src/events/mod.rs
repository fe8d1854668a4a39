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
mod locate;
mod record;
mod restart;
mod search;
mod smooth;
pub(crate) mod switched;
mod transition;

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::error::{RunError, SetupError};
use crate::events::switched::Switched;
use crate::integration::dense::DenseStep;
use crate::integration::integrator::{Integrator, StartError, check_tolerances};
use crate::integration::method::Scheme;
use crate::model::{Guard, GuardKind, Guards};
use crate::model::{Misuse, Mode, Model, State};
use crate::options::check_span;
use crate::options::{Options, Semantics};
use crate::outcome::{SolveError, SolveResult};
use crate::solution::{Incomplete, Solution};

use detect::THETA_TOL;
use locate::Bracket;
use record::{ChatterMonitor, Progress, grid_until, record_start, record_step};
use restart::StepMemory;
use search::Resume;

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
    guard_evals: usize,
}

/// Work vectors of the model's dimension, allocated once per run.
struct Buffers<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    scratch: State<N>,
    /// The state at the event being handled (the restart point).
    x_event: State<N>,
    xbuf: State<N>,
}

/// The surfaces sliding in `mode`.
fn sliding_set(mode: &Mode) -> Vec<usize> {
    (0..mode.len()).filter(|&i| mode.is_sliding_at(i)).collect()
}

/// Guard `i` returned a non-finite value at `t`.
fn non_finite_guard<M: Model>(w: &Switched<'_, M>, i: usize, t: f64) -> RunError
where
    DefaultAllocator: Allocator<M::N>,
{
    RunError::NonFiniteGuard { t, guard: w.id(i), name: w.guard_name(i).to_string() }
}

/// Stop the run with `error`, keeping the partial solution.
fn fail<N: Dim>(error: RunError, solution: Solution<N>) -> SolveResult<N>
where
    DefaultAllocator: Allocator<N>,
{
    Err(SolveError::Run(Box::new(Incomplete { error, solution })))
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
fn model_fault<M: Model>(w: &Switched<'_, M>, t: f64) -> Option<RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    if let Some(m) = w.take_misuse() {
        return Some(misuse_error(m, t, w.sets().len()));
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
fn misuse_error(m: Misuse, t: f64, guards: usize) -> RunError {
    match m {
        Misuse::OutOfRange(index) => RunError::GuardIndexOutOfRange { t, index, guards },
        Misuse::Foreign(guard) => RunError::ForeignGuardHandle { t, guard },
    }
}

/// Every setup check, before the model is evaluated (the guard checks at t0
/// come with the engine's start): names, dimension, span, grid, step
/// options, initial state, tolerances, guard declarations. Returns the
/// solution to fill and the model's guards.
fn check_setup<M: Model, S: Scheme<M::N>>(p: &Problem<'_, M>) -> Result<(Solution<M::N>, Guards), SetupError>
where
    DefaultAllocator: Allocator<M::N>,
{
    let (model, x0, opts) = (&p.model, &p.x0, p.opts);
    let names = model.state_names();
    let mut sol = Solution::new(names, S::METHOD, opts.dense_output);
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
    check_tolerances(S::METHOD, opts, x0.as_slice())?;
    let declared = model.guards();
    sol.set_guards(&declared);
    sol.set_event_states(opts.keeps_event_states(n));
    checks::validate_guards(&declared, n)?;
    if let Some((component, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(SetupError::NonFiniteInitialState { component, value });
    }
    Ok((sol, declared))
}

pub(crate) fn run<M: Model, S: Scheme<M::N>>(p: Problem<'_, M>) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    let (sol, declared) = check_setup::<M, S>(&p)?;
    let Problem { model, t_span, x0, opts } = p;
    let grid = opts.grid.as_deref();
    // a run that stops at t0 keeps its initial point, like any other partial run
    let x_first = x0.clone();
    let keep_t0 = |r: SolveResult<M::N>| match r {
        Err(SolveError::Run(mut inc)) if inc.solution.is_empty() => {
            record_start(&mut inc.solution, grid, t_span.0, &x_first);
            Err(SolveError::Run(inc))
        }
        r => r,
    };
    if declared.is_empty() {
        return keep_t0(smooth::run_smooth::<M, S>(Problem { model, t_span, x0, opts }, sol));
    }
    let wrapper = Switched::new(&model, &declared, opts.semantics);
    wrapper.set_time_scale(1e-3 * (t_span.1 - t_span.0));
    let mut engine = match Engine::<M, S>::start(&wrapper, declared.as_slice(), t_span, x0, opts, sol) {
        Ok(engine) => engine,
        Err(e) => return keep_t0(Err(e)),
    };
    match engine.run_to_end() {
        Ok(()) => {
            engine.finish();
            Ok(engine.sol)
        }
        Err(e) => {
            engine.finish();
            // a misuse of the mode (or a non-finite gradient) comes first:
            // the error it led to (a repelling surface, a singular sliding,
            // a non-finite rate, ...) is its consequence
            let e = model_fault(engine.w, e.t()).unwrap_or(e);
            fail(e, engine.sol)
        }
    }
}

/// One run of the event engine. The state is grouped by the stage that
/// owns it: `samples` (detect reads, restart refreshes), `memory`
/// (restart), `progress` (record), `count` and `sol` (record).
struct Engine<'a, M: Model, S: Scheme<M::N>>
where
    DefaultAllocator: Allocator<M::N>,
{
    w: &'a Switched<'a, M>,
    integ: Integrator<&'a Switched<'a, M>, S>,
    guards: &'a [Guard],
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
    opts: &'a Options,
    t_end: f64,
    buf: Buffers<M::N>,
}

impl<'a, M: Model, S: Scheme<M::N>> Engine<'a, M, S>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// Checks at t0, the initial mode, the integrator.
    fn start(
        w: &'a Switched<'a, M>,
        guards: &'a [Guard],
        t_span: (f64, f64),
        x0: State<M::N>,
        opts: &'a Options,
        mut sol: Solution<M::N>,
    ) -> Result<Self, SolveError<M::N>> {
        let (t0, t_end) = t_span;
        let m = guards.len();
        let watched: Vec<usize> = (0..m)
            .filter(|&i| {
                opts.semantics == Semantics::Exact
                    || matches!(guards[i].kind, GuardKind::Terminal | GuardKind::Observer)
            })
            .collect();
        let mut mode = Mode::of_sets(w.sets());
        let progress = Progress::new(m, ChatterMonitor::new(m, opts.chatter_span));
        checks::check_declarations(w, guards, t0, t_end, &x0, &mode)?;
        let mut x_start = x0;
        let mut start_events = Vec::new();
        if let Err(e) = transition::initial_mode(w, guards, &mut mode, t0, &mut x_start, opts, &mut start_events) {
            sol.stats.rhs_evals = w.model_evals();
            let e = model_fault(w, t0).unwrap_or(e);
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
        let integ = match Integrator::<_, S>::new(w, mode.clone(), t0, x_start.clone(), opts) {
            Ok(i) => i,
            Err(e) => return Err(start_failure(e, sol)),
        };
        let zero = State::<M::N>::zeros_generic(w.dim(), U1);
        let mut engine = Engine {
            w,
            integ,
            guards,
            watched,
            mode,
            samples: GuardSamples::new(m),
            memory: StepMemory::default(),
            progress,
            count: Counters { event_evals: init_evals, guard_evals: 0 },
            resume: Resume::default(),
            independence_checked: vec![false; m],
            clock_residual: 0.0,
            event_residual: 0.0,
            sol,
            next_grid: 0,
            opts,
            t_end,
            buf: Buffers { scratch: zero.clone(), x_event: zero.clone(), xbuf: zero },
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
        w.set_time_scale(engine.integ.proposed_step());
        let f0 = engine.integ.derivative().clone();
        if let Err(e) = engine.refresh_start(t0, &x_start, &f0, &[]) {
            return fail_here(engine, e);
        }
        engine.next_grid = record_start(&mut engine.sol, engine.opts.grid.as_deref(), t0, &x_start);
        Ok(engine)
    }

    /// Counters into the solution.
    fn finish(&mut self) {
        self.sol.set_reached(self.integ.t());
        let s = self.integ.stats();
        let stats = &mut self.sol.stats;
        stats.steps = s.steps;
        stats.rejected = s.rejected;
        stats.dense_evals = s.dense_evals;
        stats.jacobians = s.jacobians;
        stats.factorizations = s.factorizations;
        stats.rhs_evals = self.w.model_evals();
        stats.event_evals = self.count.event_evals;
        stats.guard_evals = self.count.guard_evals;
        stats.events = self.sol.events.len();
    }

    /// A mode read the model should not have made (an index it does not
    /// have, a handle of another declaration) ends the run.
    /// A non-finite guard gradient ends it too, at the time it was computed.
    fn check_misuse(&self, t: f64) -> Result<(), RunError> {
        match model_fault(self.w, t) {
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

    fn run_to_end(&mut self) -> Result<(), RunError> {
        while self.integ.t() < self.t_end {
            self.integ.step(self.t_end)?;
            let (ta, tb) = (self.integ.t_prev(), self.integ.t());
            self.check_misuse(tb)?;
            self.memory.learn(self.integ.proposed_step());
            self.w.set_time_scale(tb - ta);
            if self.watched.is_empty() {
                record_step(&mut self.sol, &mut self.integ, self.opts.grid.as_deref(), &mut self.next_grid, tb);
                continue;
            }
            let mut found = self.detect(0.0)?;
            self.exits(&mut found)?;
            // (reads of the mode inside guard() during detection)
            self.check_misuse(tb)?;
            // groups of record-only events (observers) are logged and the
            // search goes on in the same step; anything else ends the step
            loop {
                if found.is_empty() {
                    self.step_without_events(tb);
                    break;
                }
                found.sort_by(|a, b| a.br.after.total_cmp(&b.br.after));
                let first = found[0];
                let tie = first.br.after + 2.0 * THETA_TOL;
                let (group, rest): (Vec<Found>, Vec<Found>) = found.iter().partition(|f| f.br.before <= tie);
                if group.iter().all(|f| self.records_only(f)) {
                    found = rest;
                    self.record_only_group(&group, &mut found)?;
                    continue;
                }
                if self.event(&group)? {
                    return Ok(());
                }
                break;
            }
        }
        Ok(())
    }

    /// One event at the earliest group of zeros, one way: the event point
    /// (with the output up to it), the restart point, classify into a
    /// transition, restart, record. Returns true if the run ended (terminal
    /// event).
    fn event(&mut self, group: &[Found]) -> Result<bool, RunError> {
        let te = self.event_point(group[0].theta());
        let offsets = self.restart_point(group, te)?;
        let evals_before = self.w.model_evals();
        let tr = self.classify_group(group, te)?;
        self.mode = tr.after.clone();
        if let Some(i) = tr.terminal {
            // the run ends at the zero: nothing to restart
            self.record_event(&tr)?;
            self.sol.terminated = Some((te, self.mode.id(i)));
            return Ok(true);
        }
        self.restart(&tr, group, offsets, evals_before)?;
        self.clock_residual = self.event_residual;
        self.record_event(&tr)?;
        self.check_new_independent(&tr.new_slides, te)?;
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
                let x = self.integ.x().clone();
                checks::check_independent(self.w, self.guards, i, t, &x, &self.mode)?;
            }
        }
        Ok(())
    }
}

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
//! 3. **Classify** ([`classify`]): cross / slide / stick / graze / repel
//!    from the two side fields' rates, then the joint active-set check of
//!    the sliding surfaces. A group of observer events only records: the
//!    step goes on untouched and the search resumes after it.
//! 4. **Restart** (here): from the located zero itself, projected onto the
//!    affine surfaces of the group; the guards of the group start the next
//!    step exactly on their surface. The step-size proposal comes from a
//!    per-mode memory.
//! 5. **Record** ([`record`]): output, event log, event budget, chattering
//!    (the same guard switching back and forth).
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
pub(crate) mod switched;

use std::collections::HashMap;

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::error::{RunError, SetupError, SolveError};
use crate::events::switched::{SlideEval, Switched};
use crate::integration::dense::DenseStep;
use crate::integration::integrator::{Integrator, StartError, check_tolerances};
use crate::integration::method::{Method, Scheme};
use crate::model::{Guard, GuardKind};
use crate::model::{Misuse, Mode, Model, State};
use crate::options::check_span;
use crate::options::{Options, Repelling, Semantics};
use crate::solution::SolveResult;
use crate::solution::log::{Event, EventKind};
use crate::solution::{Incomplete, Solution};

use classify::{Outcome, project, regular_outcome, repeated_outcome, resolve_sliding, sign, sliding_error, two_sided};
use detect::{THETA_TOL, affine_zero, exit_along_step, sliding_margin, theta_tolerance, traced_zero};
use locate::{Bracket, bracket};
use record::{ChatterMonitor, grid_until, record_start, record_step};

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

/// Everything the engine keeps between steps.
struct EngineState<'g> {
    guards: &'g [Guard],
    /// Guards that produce events in this run (all in exact runs; terminal
    /// and observer guards only in regularized and naive runs).
    watched: Vec<usize>,
    mode: Mode,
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
    /// Time of each guard's last event, and how many events it had in a
    /// row at that very instant (the progress rule).
    last_event: Vec<f64>,
    repeats: Vec<u8>,
    chatter: ChatterMonitor,
}

impl EngineState<'_> {
    fn sliding(&self) -> Vec<usize> {
        (0..self.mode.len()).filter(|&i| self.mode.is_sliding_at(i)).collect()
    }
}

/// A key for the per-mode step memory (a hash, not the n-character label:
/// a long chain visits many modes).
fn mode_key(mode: &Mode) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for i in 0..mode.len() {
        (mode.raw_side(i) > 0.0, mode.is_sliding_at(i)).hash(&mut h);
    }
    h.finish()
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

pub(crate) fn run<M: Model, S: Scheme<M::N>>(
    model: M,
    t_span: (f64, f64),
    x0: State<M::N>,
    opts: &Options,
) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    let names = model.state_names();
    let mut sol = Solution::new(names, S::METHOD, opts.dense_output);
    let n = model.dim().value();
    if sol.names.len() != n {
        let got = sol.names.len();
        return Err(SetupError::DimensionMismatch { what: "state names", expected: n, got }.into());
    }
    if n == 0 {
        let what = "state (a model needs at least one component)";
        return Err(SetupError::DimensionMismatch { what, expected: 1, got: 0 }.into());
    }
    let grid = opts.grid.as_deref();
    check_span(t_span, grid).and_then(|()| opts.check_steps())?;
    if x0.len() != n {
        return Err(SetupError::DimensionMismatch { what: "initial state", expected: n, got: x0.len() }.into());
    }
    // every option is checked before the model is evaluated (the guard checks at t0)
    check_tolerances(S::METHOD, opts, x0.as_slice())?;
    let declared = model.guards();
    sol.set_guards(&declared);
    sol.set_event_states(opts.keeps_event_states(n));
    let guards = declared.as_slice();
    checks::validate_guards(guards, n)?;
    if let Some((component, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(SetupError::NonFiniteInitialState { component, value }.into());
    }
    // a run that stops at t0 keeps its initial point, like any other partial run
    let x_first = x0.clone();
    let keep_t0 = |r: SolveResult<M::N>| match r {
        Err(SolveError::Run(mut inc)) if inc.solution.is_empty() => {
            record_start(&mut inc.solution, grid, t_span.0, &x_first);
            Err(SolveError::Run(inc))
        }
        r => r,
    };
    if guards.is_empty() {
        return keep_t0(run_smooth::<M, S>(model, t_span, x0, opts, sol));
    }
    let wrapper = Switched::new(&model, &declared, opts.semantics);
    wrapper.set_time_scale(1e-3 * (t_span.1 - t_span.0));
    let mut engine = match Engine::<M, S>::start(&wrapper, guards, t_span, x0, opts, sol) {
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
            // a misuse of the mode comes first: the error it led to (a
            // repelling surface, a singular sliding, ...) is its consequence
            let e = match engine.w.take_misuse() {
                Some(m) => misuse_error(m, e.t(), engine.st.guards.len()),
                None => e,
            };
            fail(e, engine.sol)
        }
    }
}

/// One run of the event engine.
struct Engine<'a, M: Model, S: Scheme<M::N>>
where
    DefaultAllocator: Allocator<M::N>,
{
    w: &'a Switched<'a, M>,
    integ: Integrator<&'a Switched<'a, M>, S>,
    st: EngineState<'a>,
    sol: Solution<M::N>,
    opts: &'a Options,
    t_end: f64,
    /// Next grid point to fill.
    next: usize,
    event_evals: usize,
    guard_evals: usize,
    /// Step proposal after the first step in each mode seen so far, and the
    /// mode whose first step is pending.
    step_memory: HashMap<u64, f64>,
    pending_memory: Option<u64>,
    /// Independent surfaces whose declaration was checked while sliding.
    independence_checked: Vec<bool>,
    /// The guard's value and θ-slope where a search resumes inside a step.
    resume_value: f64,
    resume_slope: f64,
    /// Offsets of the non-affine guards of the event being handled.
    pending_offsets: Vec<(usize, f64)>,
    scratch: State<M::N>,
    x_event: State<M::N>,
    xbuf: State<M::N>,
}

/// How much the interpolant's quartic part may grow from one step to the
/// next (per h⁴) before DOP853's dense-free clearing of an affine guard
/// could be wrong.
const QUARTIC_SAFETY: f64 = 4.0;

/// Longest stretch (θ units) over which a surface offset fades: the whole
/// step (where the clock cannot resolve the departure, as in a step a few
/// ulp of t long, the motion still takes that long to leave).
const OFFSET_FADE_MAX: f64 = 1.0;

/// The offset of a non-affine guard that restarts on its surface: what the
/// location leaves unknown (the values at the final bracket's ends, and the
/// guard's value at the restart point `h`), twice.
fn surface_offset(br: &Bracket, h: f64) -> f64 {
    2.0 * (br.g_before.abs().max(br.g_after.abs()) + h.abs())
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
        let mut st = EngineState {
            guards,
            watched,
            mode: Mode::of_sets(w.sets()),
            h_start: vec![0.0; m],
            h_end: vec![0.0; m],
            d_start: vec![0.0; m],
            d_end: vec![0.0; m],
            offset: vec![(0.0, 0.0); m],
            lambda_start: Vec::new(),
            quartic: vec![f64::NAN; m],
            last_event: vec![f64::NAN; m],
            repeats: vec![0; m],
            chatter: ChatterMonitor::new(m, opts.chatter_span, t_end - t0),
        };
        checks::check_declarations(w, guards, t0, t_end, &x0, &st.mode)?;
        let mut x_start = x0;
        let mut start_events = Vec::new();
        if let Err(e) = initial_mode(w, &mut st, t0, &mut x_start, opts, &mut start_events) {
            sol.stats.rhs_evals = w.model_evals();
            let e = match w.take_misuse() {
                Some(m) => misuse_error(m, t0, guards.len()),
                None => e,
            };
            return Err(SolveError::Run(Box::new(Incomplete { error: e, solution: sol })));
        }
        let init_evals = w.model_evals();
        let integ = match Integrator::<_, S>::new(w, st.mode.clone(), t0, x_start.clone(), opts) {
            Ok(i) => i,
            Err(e) => return Err(start_failure(e, sol)),
        };
        let zero = State::<M::N>::zeros_generic(w.dim(), U1);
        let mut engine = Engine {
            w,
            integ,
            st,
            sol,
            opts,
            t_end,
            next: 0,
            event_evals: init_evals,
            guard_evals: 0,
            step_memory: HashMap::new(),
            pending_memory: None,
            pending_offsets: Vec::new(),
            resume_value: 0.0,
            resume_slope: 0.0,
            independence_checked: vec![false; guards.len()],
            scratch: zero.clone(),
            x_event: zero.clone(),
            xbuf: zero,
        };
        engine.sol.events.extend(start_events);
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
        engine.next = record_start(&mut engine.sol, engine.opts.grid.as_deref(), t0, &x_start);
        Ok(engine)
    }

    /// Counters into the solution.
    fn finish(&mut self) {
        let s = self.integ.stats();
        let stats = &mut self.sol.stats;
        stats.steps = s.steps;
        stats.rejected = s.rejected;
        stats.dense_evals = s.dense_evals;
        stats.jacobians = s.jacobians;
        stats.factorizations = s.factorizations;
        stats.rhs_evals = self.w.model_evals();
        stats.event_evals = self.event_evals;
        stats.guard_evals = self.guard_evals;
        stats.events = self.sol.events.len();
    }

    /// A mode read the model should not have made (an index it does not
    /// have, a handle of another declaration) ends the run.
    fn check_misuse(&self, t: f64) -> Result<(), RunError> {
        match self.w.take_misuse() {
            Some(m) => Err(misuse_error(m, t, self.st.guards.len())),
            None => Ok(()),
        }
    }

    fn run_to_end(&mut self) -> Result<(), RunError> {
        while self.integ.t() < self.t_end {
            self.integ.step(self.t_end)?;
            let (ta, tb) = (self.integ.t_prev(), self.integ.t());
            self.check_misuse(tb)?;
            if let Some(key) = self.pending_memory.take() {
                // what the controller proposes after the first step in this
                // mode: it learns, visit by visit, the step this mode starts with
                self.step_memory.insert(key, self.integ.proposed_step());
            }
            self.w.set_time_scale(tb - ta);
            if self.st.watched.is_empty() {
                record_step(&mut self.sol, &mut self.integ, self.opts.grid.as_deref(), &mut self.next, tb);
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

    /// An event of this guard only writes the log (observers, and terminal
    /// guards crossing in the direction they do not watch).
    fn records_only(&self, f: &Found) -> bool {
        let g = &self.st.guards[f.guard];
        f.reason == Reason::Zero
            && match g.kind {
                GuardKind::Observer => true,
                GuardKind::Terminal => {
                    let from = self.st.mode.raw_side(f.guard);
                    !g.direction.admits(from, -from)
                }
                _ => false,
            }
    }

    /// The step's guard values and rates at its end, then the zero of each
    /// non-sliding watched guard on `[th0, 1]` (all of them for `th0 = 0`).
    fn detect(&mut self, th0: f64) -> Result<Vec<Found>, RunError> {
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        {
            // the step end's values and rates (disjoint borrows: no copy of
            // the state per step)
            let (w, st, integ, scratch) = (self.w, &mut self.st, &self.integ, &mut self.scratch);
            let (x_end, f_end) = (integ.x(), integ.derivative());
            for &i in &st.watched {
                let hb = w.guard(i, tb, x_end, &st.mode);
                self.guard_evals += 1;
                if !hb.is_finite() {
                    return Err(RunError::NonFiniteGuard { t: tb, guard: i, name: st.guards[i].name.clone() });
                }
                st.h_end[i] = hb;
                if st.guards[i].gradient.is_none() && !st.mode.is_sliding_at(i) {
                    st.d_end[i] = w.rate(i, tb, x_end, f_end, &st.mode, scratch);
                    self.guard_evals += 2;
                }
            }
        }
        let mut found = Vec::new();
        for wi in 0..self.st.watched.len() {
            let i = self.st.watched[wi];
            if self.st.mode.is_sliding_at(i) || self.cleared_without_dense(i) {
                continue;
            }
            // built once per step, on the first guard that needs it
            self.integ.ensure_dense();
            if S::METHOD == Method::Dop853 {
                self.measure_quartic(i);
            }
            if let Some(f) = self.zero_of(i, th0, ta, tb)? {
                found.push(f);
            }
        }
        Ok(found)
    }

    /// DOP853 only (its dense output costs 3 more evaluations; the other
    /// methods' is free and always used): an affine guard whose cubic
    /// Hermite trace (from the end values and rates, known without the
    /// interpolant), widened by 4× the quartic part of the interpolant
    /// measured on the last step that built it (scaled by h⁴), stays on
    /// the old side is cleared without building the interpolant.
    fn cleared_without_dense(&self, i: usize) -> bool {
        if S::METHOD != Method::Dop853 {
            return false;
        }
        let (Some(grad), q) = (&self.st.guards[i].gradient, self.st.quartic[i]) else { return false };
        if !q.is_finite() {
            return false;
        }
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        let h = tb - ta;
        let side = self.st.mode.raw_side(i);
        let rate = |f: &State<M::N>| side * grad.iter().map(|&(j, c)| c * f[j]).sum::<f64>() * h;
        let (ga, gb) = (side * self.st.h_start[i], side * self.st.h_end[i]);
        let (s0, s1) = (rate(self.integ.derivative_prev()), rate(self.integ.derivative()));
        let noise = 64.0 * f64::EPSILON * ga.abs().max(gb.abs());
        let bound = 16.0 * QUARTIC_SAFETY * (q * h.powi(4) + noise);
        detect::cleared(ga, s0, gb, s1, bound)
    }

    /// The quartic part of the interpolant along affine guard `i`: its
    /// deviation from the cubic Hermite at mid-step, per h⁴.
    fn measure_quartic(&mut self, i: usize) {
        let Some(grad) = &self.st.guards[i].gradient else { return };
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        let h = tb - ta;
        let coeffs = self.integ.dense_ref().coefficients();
        let mut buf = [0.0; crate::integration::dense::MAX_COEFFS];
        for (rk, c) in buf.iter_mut().zip(coeffs) {
            *rk = grad.iter().map(|&(j, cj)| cj * c[j]).sum::<f64>();
        }
        let r = &buf[..coeffs.len()];
        // nested form: the first four coefficients are the cubic Hermite,
        // the rest is θ²(1−θ)²·Q(θ): at θ = ½ the deviation is Q(½)/16
        if r.len() <= 4 {
            self.st.quartic[i] = 0.0;
            return;
        }
        let full = crate::integration::dense::nested_eval(0.5, r.iter().copied());
        let cubic = crate::integration::dense::nested_eval(0.5, r[..4].iter().copied());
        let q = (full - cubic).abs() / h.powi(4);
        let old = self.st.quartic[i];
        // forget slowly: a step that happens to cross Q's zero at mid-step
        // must not switch the margin off
        self.st.quartic[i] = if old.is_finite() { q.max(0.5 * old) } else { q };
    }

    fn non_finite_guard(&self, i: usize, t: f64) -> RunError {
        RunError::NonFiniteGuard { t, guard: i, name: self.st.guards[i].name.clone() }
    }

    /// The first zero of guard `i` on `[th0, 1]` of the current step.
    fn zero_of(&mut self, i: usize, th0: f64, ta: f64, tb: f64) -> Result<Option<Found>, RunError> {
        let side = self.st.mode.raw_side(i);
        let hstep = tb - ta;
        let (off, origin) = self.st.offset[i];
        // the start slope in θ units decides how fast the offset fades
        let d_origin = if origin <= 0.0 { side * self.st.d_start[i] * hstep } else { 0.0 };
        let fade = if d_origin > 0.0 { (off / d_origin).min(OFFSET_FADE_MAX) } else { OFFSET_FADE_MAX };
        let shift = move |th: f64| if off > 0.0 { off * (1.0 - (th - origin) / fade).max(0.0) } else { 0.0 };
        let ga = side * self.st.h_start[i] + shift(0.0);
        let gb = side * self.st.h_end[i] + shift(1.0);
        let tol = theta_tolerance(ta, hstep);
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        let (w, mode) = (self.w, &self.st.mode);
        let xbuf = &mut self.xbuf;
        let mut evals = 0usize;
        let mut trace = |th: f64| {
            evals += 1;
            view.state_into(th, xbuf);
            side * w.guard(i, view.time(th), xbuf, mode) + shift(th)
        };
        let result = if let Some(grad) = &self.st.guards[i].gradient {
            let coeffs = view.dense.coefficients();
            let mut r = [0.0; crate::integration::dense::MAX_COEFFS];
            for (rk, c) in r.iter_mut().zip(coeffs) {
                *rk = side * grad.iter().map(|&(j, cj)| cj * c[j]).sum::<f64>();
            }
            affine_zero(&r[..coeffs.len()], ga, gb, th0, &tol)
        } else {
            let d1 = side * self.st.d_end[i] * hstep;
            let (g0, d0) = if th0 <= 0.0 {
                (ga, side * self.st.d_start[i] * hstep)
            } else {
                // resuming after a record-only event of this guard: its
                // slope there is the one the bracket measured at the zero
                // (a difference over any wider stretch could step over a
                // close second zero)
                (self.resume_value, self.resume_slope)
            };
            let max_width = self.opts.guard_resolution.map_or(f64::INFINITY, |r| r / hstep);
            traced_zero(th0, g0, d0, gb, d1, max_width, &tol, &mut trace).map(|tr| tr.zero)
        };
        self.guard_evals += evals;
        match result {
            Ok(Some(br)) if br.zero() > th0 || th0 == 0.0 => {
                return Ok(Some(Found { guard: i, reason: Reason::Zero, br }));
            }
            Ok(_) => {}
            Err(th) => return Err(self.non_finite_guard(i, view.time(th))),
        }
        if th0 <= 0.0 && gb == 0.0 && ga > 0.0 && self.leaves_at_step_end(i, side) {
            // exactly on the surface at the step's end and moving to the
            // other side: the event is here (deferring it to the next step
            // would cost a step and repeat the output point)
            let br = Bracket { before: 1.0, after: 1.0, g_before: 0.0, g_after: 0.0, evals: 0 };
            return Ok(Some(Found { guard: i, reason: Reason::Zero, br }));
        }
        Ok(None)
    }

    /// Does guard `i` (side `side`), exactly zero at the step's end, move to
    /// the other side there along the current field? For an affine guard its
    /// rate along the step's own field (the trace's slope at θ = 1). Another
    /// guard is left to the next step's trace, except at `t_end`, where its
    /// value a small step ahead decides (a central difference across `t_b`
    /// would read a corner or a touch as leaving).
    fn leaves_at_step_end(&mut self, i: usize, side: f64) -> bool {
        let (tb, x, f) = (self.integ.t(), self.integ.x(), self.integ.derivative());
        match &self.st.guards[i].gradient {
            Some(grad) => side * grad.iter().map(|&(j, c)| c * f[j]).sum::<f64>() < 0.0,
            // before t_end the next step's trace locates it (a plateau that
            // starts here, however short, included); at t_end there is no
            // next step
            None if tb < self.t_end => false,
            None => {
                self.guard_evals += 1;
                side * self.w.guard_ahead(i, tb, x, f, &self.st.mode, &mut self.scratch) < 0.0
            }
        }
    }

    /// Exits from sliding along the step: the multipliers and
    /// attractivities sampled on the interpolant and refined where they
    /// move (a sliding state can be trivial, a stuck block does not move,
    /// while its multiplier follows a time-dependent load).
    fn exits(&mut self, found: &mut Vec<Found>) -> Result<(), RunError> {
        let sliding = self.st.sliding();
        if sliding.is_empty() {
            return Ok(());
        }
        let k = sliding.len();
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.integ.ensure_dense();
        let before = self.w.model_evals();
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        let (w, mode) = (self.w, &self.st.mode);
        let (xbuf, scratch) = (&mut self.xbuf, &mut self.scratch);
        let mut failure: Option<(f64, SlideEval)> = None;
        let mut at = |th: f64, out: &mut Vec<f64>| {
            let t = view.time(th);
            view.state_into(th, xbuf);
            let e = w.sliding_field(t, xbuf, mode, scratch);
            if e != SlideEval::Ok && failure.is_none() {
                failure = Some((t, e));
            }
            w.last_sliding(out);
            out.resize(2 * k, f64::NAN);
            if out.iter().any(|v| !v.is_finite()) && failure.is_none() {
                failure = Some((t, SlideEval::NonFinite { component: 0 }));
            }
        };
        // at the step's end the last stage already evaluated the sliding
        // field (every method's last stage is at (t_b, x_b)): reuse it
        let mut end = Vec::new();
        if !w.cached_sliding(tb, view.x_end, &mut end) {
            at(1.0, &mut end);
        }
        let a_ref: Vec<f64> = (0..k)
            .map(|a| if self.st.lambda_start.len() == 2 * k { self.st.lambda_start[k + a] } else { end[k + a] })
            .collect();
        let exit = exit_along_step(k, &a_ref, &self.st.lambda_start, &end, &mut at);
        let mut located = Vec::new();
        if let Some((lo, hi, surfaces)) = exit.first {
            for a in surfaces {
                let mut lam = Vec::new();
                let mut g = |th: f64| {
                    at(th, &mut lam);
                    sliding_margin(&lam, k, a, a_ref[a])
                };
                let (glo, ghi) = (g(lo).max(0.0), g(hi));
                if ghi < 0.0 {
                    // an exit leaves tangentially (the restart error is second
                    // order in the time error): 4 ulp of t is enough, and each
                    // evaluation here costs a sliding field
                    let h = tb - ta;
                    let tol =
                        |a: f64, b: f64| 4.0 * f64::EPSILON * (ta + a * h).abs().max((ta + b * h).abs()).max(h) / h;
                    if let Ok(br) = bracket(lo, glo, hi, ghi, tol, &mut g) {
                        located.push(Found { guard: sliding[a], reason: Reason::Exit, br });
                    }
                }
            }
        }
        self.event_evals += self.w.model_evals() - before;
        if let Some((t, e)) = failure {
            return Err(sliding_error(e, t, k));
        }
        found.extend(located);
        // keep the multipliers resolved: at most ~0.5 of change per step
        if exit.variation > 0.0 {
            let h_cap = (tb - ta) * 0.5 / exit.variation;
            if h_cap < self.integ.proposed_step() {
                self.integ.set_proposed_step(h_cap);
            }
        }
        self.st.lambda_start = end;
        Ok(())
    }

    /// A step without events (other than record-only ones): output and the
    /// next step's start values.
    fn step_without_events(&mut self, tb: f64) {
        record_step(&mut self.sol, &mut self.integ, self.opts.grid.as_deref(), &mut self.next, tb);
        for &i in &self.st.watched {
            self.st.h_start[i] = self.st.h_end[i];
            self.st.d_start[i] = self.st.d_end[i];
            self.st.offset[i] = (0.0, 0.0);
        }
    }

    /// Observer events (and terminal guards crossing in the direction they
    /// ignore): logged at their zero, the side flipped, and the guard
    /// searched again from there. The integrator is not touched, so they
    /// cannot change the trajectory.
    fn record_only_group(&mut self, group: &[Found], found: &mut Vec<Found>) -> Result<(), RunError> {
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.integ.ensure_dense();
        let th = group[0].theta();
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        let te = view.time(th);
        view.state_into(th, &mut self.x_event);
        let mode_before = self.st.mode.clone();
        let mut logged = Vec::new();
        for f in group {
            let i = f.guard;
            let g = &self.st.guards[i];
            if let Some(grad) = &g.gradient {
                let h = self.w.guard(i, te, &self.x_event, &self.st.mode);
                let ends = (self.st.h_start[i], self.st.h_end[i]);
                checks::check_located_zero(g, i, te, h, ends, grad, &self.x_event)?;
            }
            let from = self.st.mode.raw_side(i);
            self.st.mode.set_sgn(i, -from);
            if g.direction.admits(from, -from) {
                logged.push((i, EventKind::Observer));
            }
        }
        // (at the step's end the step's own output point follows)
        if self.opts.grid.is_none() && !logged.is_empty() && te < tb && self.sol.last().is_none_or(|(t, _)| t < te) {
            self.sol.push(te, self.x_event.clone());
        }
        for (guard, kind) in logged {
            self.log_event(te, guard, kind, &mode_before)?;
        }
        for f in group {
            // searched again from the first point of the bracket on the new
            // side, where the guard is strictly on it (rounding at the zero
            // itself could read as an immediate return)
            let (ta, tb) = (self.integ.t_prev(), self.integ.t());
            let Some(resume) = self.resume_point(f) else { continue };
            if let Some(next) = self.zero_of(f.guard, resume, ta, tb)? {
                found.push(next);
            }
        }
        Ok(())
    }

    /// Where the search for the next zero of a guard resumes after a
    /// record-only event inside the step: past the stretch around the zero
    /// in which the guard's trace is rounding noise (there it can read as
    /// crossing back at once), on the new side. `None` if the guard is not
    /// clearly on its new side anywhere before the step's end (it touched
    /// and turned back within the noise).
    fn resume_point(&mut self, f: &Found) -> Option<f64> {
        let i = f.guard;
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        let br = &f.br;
        let slope = (br.g_before - br.g_after).abs() / (br.after - br.before).max(f64::MIN_POSITIVE);
        // the rounding level at the zero: what the final bracket's values
        // show, and for an affine guard the rounding of its polynomial (the
        // step's end values say nothing about it)
        let poly_noise = match &self.st.guards[i].gradient {
            Some(grad) => {
                let terms: f64 = self
                    .integ
                    .dense_ref()
                    .coefficients()
                    .iter()
                    .map(|c| grad.iter().map(|&(j, cj)| (cj * c[j]).abs()).sum::<f64>())
                    .sum();
                16.0 * f64::EPSILON * (terms + self.st.h_start[i].abs())
            }
            None => 0.0,
        };
        let noise = (4.0 * br.g_before.abs().max(br.g_after.abs())).max(poly_noise);
        let mut width = (8.0 * (br.after - br.before)).max(if slope > 0.0 { 4.0 * noise / slope } else { 0.0 });
        let side = self.st.mode.raw_side(i); // already the new side
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        for _ in 0..60 {
            let th = br.after + width;
            if th >= 1.0 {
                return None;
            }
            view.state_into(th, &mut self.xbuf);
            let g = side * self.w.guard(i, view.time(th), &self.xbuf, &self.st.mode);
            self.guard_evals += 1;
            if g > noise {
                self.resume_value = g;
                self.resume_slope = slope;
                return Some(th);
            }
            width *= 2.0;
        }
        None
    }

    /// Classify and restart at the earliest group of zeros. Returns true if
    /// the run ended (terminal event).
    // One event's classify → restart → record sequence, read top to bottom:
    // split up, its invariants (mode before/after, the group's surfaces)
    // would have to be threaded through several functions.
    #[allow(clippy::too_many_lines)]
    fn event(&mut self, group: &[Found]) -> Result<bool, RunError> {
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.integ.ensure_dense();
        let guards = self.st.guards;
        let th = group[0].theta();
        let te;
        {
            let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
            te = view.time(th);
            view.state_into(th, &mut self.x_event);
            // grid output up to the event from the old mode's step
            if let Some(g) = self.opts.grid.as_deref() {
                grid_until(&mut self.sol, g, &mut self.next, view.dense, (tb, self.integ.x()), te);
            }
        }
        self.sol.push_dense(self.integ.dense_ref());

        // Restart point: the located zero, on the affine surfaces of the
        // group (switching surfaces and kinks) exactly.
        for f in group {
            let g = &guards[f.guard];
            if f.reason != Reason::Zero {
                continue;
            }
            let h = self.w.guard(f.guard, te, &self.x_event, &self.st.mode);
            match &g.gradient {
                Some(grad) => {
                    let ends = (self.st.h_start[f.guard], self.st.h_end[f.guard]);
                    checks::check_located_zero(g, f.guard, te, h, ends, grad, &self.x_event)?;
                    if matches!(g.kind, GuardKind::Switching | GuardKind::Kink) {
                        project(grad, h, &mut self.x_event);
                    }
                }
                None => self.pending_offsets.push((f.guard, surface_offset(&f.br, h))),
            }
        }

        let evals_before = self.w.model_evals();
        let mode_before = self.st.mode.clone();
        let mut logged: Vec<(usize, EventKind)> = Vec::new();
        let mut new_slides: Vec<usize> = Vec::new();
        let mut fallback: Vec<(usize, Outcome)> = Vec::new();
        let mut terminal = None;
        let lone_switching =
            group.len() == 1 && guards[group[0].guard].kind == GuardKind::Switching && group[0].reason == Reason::Zero;
        // the two side fields of a lone switching guard, for the restart
        let mut side_fields: Option<(usize, [State<M::N>; 2])> = None;
        // A guard that switched Δ ago is likely to switch again within a few
        // Δ: after its event the next step is kept within 2Δ. (A field
        // integrated exactly, such as a bang-bang parabola, has no error
        // estimate to stop the step from growing without bound, and an event
        // located at a tiny fraction of a huge step carries the rounding of
        // the whole step's polynomial.)
        let spacing =
            group.iter().map(|f| te - self.st.last_event[f.guard]).filter(|d| *d > 0.0).fold(f64::INFINITY, f64::min);
        for f in group {
            let i = f.guard;
            let gk = &guards[i];
            // progress: a second event of this guard at the same instant
            let repeated = self.st.last_event[i] == te;
            self.st.repeats[i] = if repeated { self.st.repeats[i].saturating_add(1) } else { 0 };
            self.st.last_event[i] = te;
            if self.st.repeats[i] >= 3 {
                return Err(RunError::Chattering {
                    t: te,
                    guard: i,
                    name: gk.name.clone(),
                    events: usize::from(self.st.repeats[i]),
                    span: 0.0,
                });
            }
            match (gk.kind, f.reason) {
                (_, Reason::Exit) => {
                    let sl = self.st.sliding();
                    let k = sl.len();
                    let a = sl.iter().position(|&j| j == i).unwrap_or(0);
                    let eval = self.w.sliding_field(te, &self.x_event, &self.st.mode, &mut self.scratch);
                    if let SlideEval::NonFinite { .. } = eval {
                        return Err(sliding_error(eval, te, k));
                    }
                    let mut sample = Vec::new();
                    self.w.last_sliding(&mut sample);
                    sample.resize(2 * k, f64::NAN);
                    let lam = sample[a];
                    let a_ref = self.st.lambda_start.get(k + a).copied().unwrap_or(1.0);
                    let attract = sample[k + a] / a_ref.abs().max(f64::MIN_POSITIVE);
                    let repelling = attract.is_nan() || attract < 1.0 - lam.abs() || eval == SlideEval::Singular;
                    if repelling && self.opts.repelling == Repelling::Error {
                        return Err(RunError::RepellingSurface { t: te, guard: i, name: gk.name.clone() });
                    }
                    self.st.mode.set_sliding(i, false);
                    self.st.mode.set_sgn(i, sign(if lam.is_finite() { lam } else { 1.0 }));
                    logged.push((i, EventKind::SlideEnd));
                }
                (GuardKind::Switching, Reason::Zero) => {
                    let from = self.st.mode.raw_side(i);
                    let ((q_minus, q_plus), fields) =
                        two_sided(self.w, i, te, &self.x_event, &self.st.mode, &mut self.scratch)?;
                    let regular = if repeated {
                        repeated_outcome(q_minus, q_plus)
                    } else {
                        regular_outcome(q_minus, q_plus, Some(from))
                    };
                    if lone_switching {
                        side_fields = Some((i, fields));
                    }
                    let outcome = if regular == Outcome::Slide || gk.set_valued { Outcome::Slide } else { regular };
                    match outcome {
                        Outcome::Slide => {
                            self.st.mode.set_sliding(i, true);
                            new_slides.push(i);
                            fallback.push((i, regular));
                        }
                        Outcome::Cross(s) => {
                            self.st.mode.set_sgn(i, s);
                            logged.push((i, EventKind::Cross));
                        }
                        Outcome::Graze => logged.push((i, EventKind::Graze)),
                        Outcome::Repel => match self.opts.repelling {
                            Repelling::Error => {
                                return Err(RunError::RepellingSurface { t: te, guard: i, name: gk.name.clone() });
                            }
                            Repelling::StayOnSide => logged.push((i, EventKind::Graze)),
                        },
                    }
                }
                (GuardKind::Kink, _) => {
                    self.st.mode.set_sgn(i, -self.st.mode.raw_side(i));
                    logged.push((i, EventKind::Kink));
                }
                (GuardKind::Observer | GuardKind::Terminal, _) => {
                    let from = self.st.mode.raw_side(i);
                    self.st.mode.set_sgn(i, -from);
                    if gk.direction.admits(from, -from) {
                        if gk.kind == GuardKind::Terminal {
                            terminal = Some(i);
                            logged.push((i, EventKind::Terminal));
                        } else {
                            logged.push((i, EventKind::Observer));
                        }
                    }
                }
            }
        }
        if let Some(i) = terminal {
            // the run ends at the zero: nothing to restart
            if self.opts.grid.is_none() && self.sol.last().is_none_or(|(t, _)| t < te) {
                self.sol.push(te, self.x_event.clone());
            }
            for (guard, kind) in logged {
                self.log_event(te, guard, kind, &mode_before)?;
            }
            self.sol.terminated = Some((te, self.st.mode.id(i)));
            return Ok(true);
        }
        // joint check of the sliding set (active set on the multiplier bounds)
        resolve_sliding(
            self.w,
            guards,
            &mut self.st.mode,
            te,
            &mut self.x_event,
            &new_slides,
            &fallback,
            &mut logged,
            &mut self.scratch,
        )?;

        // Restart, with the derivative already computed where there is one:
        // the sliding field of the joint check, or the new side's field of a
        // lone crossing or graze (the state did not move since).
        let known = if self.st.mode.any_sliding() {
            Some(self.scratch.clone())
        } else {
            match &side_fields {
                Some((i, fields)) => Some(fields[usize::from(self.st.mode.raw_side(*i) > 0.0)].clone()),
                None => None,
            }
        };
        match &known {
            Some(f) => self.integ.restart_with_derivative(te, &self.x_event, self.st.mode.clone(), f)?,
            None => self.integ.restart(te, &self.x_event, self.st.mode.clone())?,
        }
        self.check_misuse(te)?;
        let key = mode_key(&self.st.mode);
        if self.st.mode != mode_before {
            // Hairer's starting step scales with ‖x‖, which says nothing for
            // a state at ~0 (a crossing at the origin): not below 1e-3 of the
            // kept proposal (the controller shrinks from there)
            let h = if let Some(&h) = self.step_memory.get(&key) {
                h
            } else {
                let kept = self.integ.proposed_step();
                kept.min(self.integ.estimate_initial_step()).max(1e-3 * kept)
            };
            self.integ.set_proposed_step(h);
            self.pending_memory = Some(key);
        }
        // (never below 1000 ulp of t: an accumulation of events, Zeno, is
        // then reported as chattering, not as a step-size underflow)
        let cap = (2.0 * spacing).max(1e3 * f64::EPSILON * te.abs());
        if spacing.is_finite() && cap < self.integ.proposed_step() {
            self.integ.set_proposed_step(cap);
        }
        self.event_evals += self.w.model_evals() - evals_before;
        let x_restart = self.x_event.clone();
        let f_restart = self.integ.derivative().clone();
        let on_surface: Vec<usize> = group.iter().map(|f| f.guard).collect();
        self.refresh_start(te, &x_restart, &f_restart, &on_surface)?;
        for (i, off) in std::mem::take(&mut self.pending_offsets) {
            self.st.offset[i] = (off, 0.0);
        }
        if self.st.mode.any_sliding() {
            let k = self.st.sliding().len();
            self.w.last_sliding(&mut self.st.lambda_start);
            self.st.lambda_start.resize(2 * k, f64::NAN);
        } else {
            self.st.lambda_start.clear();
        }
        // (an event at the very start of a step is at the last output
        // point already)
        if self.opts.grid.is_none() && self.sol.last().is_none_or(|(t, _)| t < te) {
            self.sol.push(te, x_restart);
        }
        for (guard, kind) in logged {
            self.log_event(te, guard, kind, &mode_before)?;
        }
        self.check_new_independent(&new_slides, te)?;
        Ok(false)
    }

    /// The first time an `independent()` surface slides, its declaration is
    /// checked in the state where it matters (at t0 a coupling can be
    /// invisible: the component that carries it may be zero there).
    fn check_new_independent(&mut self, new_slides: &[usize], t: f64) -> Result<(), RunError> {
        for &i in new_slides {
            if self.st.guards[i].independent && self.st.mode.is_sliding_at(i) && !self.independence_checked[i] {
                self.independence_checked[i] = true;
                let x = self.integ.x().clone();
                checks::check_independent(self.w, self.st.guards, i, t, &x, &self.st.mode)?;
            }
        }
        Ok(())
    }

    /// One event record, with the budget and chattering checks.
    fn log_event(&mut self, t: f64, guard: usize, kind: EventKind, before: &Mode) -> Result<(), RunError> {
        if self.sol.events.len() >= self.opts.max_events {
            return Err(RunError::TooManyEvents { t, max_events: self.opts.max_events });
        }
        self.sol.log_event(t, guard, kind, (before, &self.st.mode), self.x_event.as_slice(), self.opts);
        self.st.chatter.note(guard, self.w.guard_name(guard), t)
    }

    /// Guard values and rates at a new step start (every watched guard,
    /// sliding ones included, so that a later exit knows where the surface
    /// is); the guards in `on_surface` start exactly on it.
    fn refresh_start(
        &mut self,
        t: f64,
        x: &State<M::N>,
        f: &State<M::N>,
        on_surface: &[usize],
    ) -> Result<(), RunError> {
        for wi in 0..self.st.watched.len() {
            let i = self.st.watched[wi];
            self.st.offset[i] = (0.0, 0.0);
            let h = if on_surface.contains(&i) { 0.0 } else { self.w.guard(i, t, x, &self.st.mode) };
            self.guard_evals += 1;
            if !h.is_finite() {
                return Err(self.non_finite_guard(i, t));
            }
            self.st.h_start[i] = h;
            if self.st.guards[i].gradient.is_none() && !self.st.mode.is_sliding_at(i) {
                self.st.d_start[i] = self.w.rate(i, t, x, f, &self.st.mode, &mut self.scratch);
                self.guard_evals += 2;
            }
        }
        Ok(())
    }
}

/// A model without guards: the plain step loop on the model itself (no
/// wrapper, no guard bookkeeping), the fast path for smooth problems.
fn run_smooth<M: Model, S: Scheme<M::N>>(
    model: M,
    t_span: (f64, f64),
    x0: State<M::N>,
    opts: &Options,
    mut sol: Solution<M::N>,
) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    let (t0, t_end) = t_span;
    let grid = opts.grid.as_deref();
    let mut integ = match Integrator::<M, S>::new(model, Mode::smooth(), t0, x0, opts) {
        Ok(i) => i,
        Err(error) => return Err(start_failure(error, sol)),
    };
    let misuse = |integ: &Integrator<M, S>, t: f64| integ.mode().take_misuse().map(|m| misuse_error(m, t, 0));
    let mut next = record_start(&mut sol, grid, t0, integ.x());
    if let Some(e) = misuse(&integ, t0) {
        sol.stats = integ.stats();
        return fail(e, sol);
    }
    while integ.t() < t_end {
        if let Err(error) = integ.step(t_end) {
            sol.stats = integ.stats();
            return fail(error, sol);
        }
        let tb = integ.t();
        if let Some(e) = misuse(&integ, tb) {
            sol.stats = integ.stats();
            return fail(e, sol);
        }
        record_step(&mut sol, &mut integ, grid, &mut next, tb);
    }
    sol.stats = integ.stats();
    Ok(sol)
}

/// The error for a misuse of the mode at `t` by a model with `guards` guards.
fn misuse_error(m: Misuse, t: f64, guards: usize) -> RunError {
    match m {
        Misuse::OutOfRange(index) => RunError::GuardIndexOutOfRange { t, index, guards },
        Misuse::Foreign(index) => RunError::ForeignGuardHandle { t, index },
    }
}

/// The mode at t0: each guard's side; a switching surface exactly at zero
/// is classified (it may start sliding, e.g. a block at rest on a belt).
fn initial_mode<M: Model>(
    w: &Switched<'_, M>,
    st: &mut EngineState<'_>,
    t0: f64,
    x: &mut State<M::N>,
    opts: &Options,
    events: &mut Vec<Event>,
) -> Result<(), RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    let m = st.guards.len();
    let mut zero = Vec::new();
    for i in 0..m {
        let h = w.guard(i, t0, x, &st.mode);
        if !h.is_finite() {
            return Err(RunError::NonFiniteGuard { t: t0, guard: i, name: st.guards[i].name.clone() });
        }
        if h == 0.0 {
            zero.push(i);
        } else {
            st.mode.set_sgn(i, sign(h));
        }
    }
    let mut tmp = State::<M::N>::zeros_generic(w.dim(), U1);
    let mut new_slides = Vec::new();
    let mut fallback = Vec::new();
    let mut logged = Vec::new();
    for i in zero {
        let g = &st.guards[i];
        if g.kind == GuardKind::Switching && opts.semantics == Semantics::Exact {
            let ((q_minus, q_plus), _) = two_sided(w, i, t0, x, &st.mode, &mut tmp)?;
            let regular = regular_outcome(q_minus, q_plus, None);
            match regular {
                Outcome::Slide => {
                    st.mode.set_sliding(i, true);
                    new_slides.push(i);
                    fallback.push((i, regular));
                }
                _ if g.set_valued => {
                    st.mode.set_sliding(i, true);
                    new_slides.push(i);
                    fallback.push((i, regular));
                }
                Outcome::Cross(s) => st.mode.set_sgn(i, s),
                Outcome::Graze => st.mode.set_sgn(i, 1.0),
                Outcome::Repel => match opts.repelling {
                    Repelling::Error => {
                        return Err(RunError::RepellingSurface { t: t0, guard: i, name: g.name.clone() });
                    }
                    Repelling::StayOnSide => st.mode.set_sgn(i, 1.0),
                },
            }
        } else {
            // side from the direction the guard moves in
            let mut f = tmp.clone();
            w.rhs(t0, x, &st.mode, &mut f);
            if let Some(component) = f.iter().position(|v| !v.is_finite()) {
                return Err(RunError::NonFiniteDerivative { t: t0, component });
            }
            let r = w.rate(i, t0, x, &f, &st.mode, &mut tmp);
            if !r.is_finite() {
                return Err(RunError::NonFiniteGuard { t: t0, guard: i, name: g.name.clone() });
            }
            st.mode.set_sgn(i, sign(r));
        }
    }
    let before = st.mode.clone();
    resolve_sliding(w, st.guards, &mut st.mode, t0, x, &new_slides, &fallback, &mut logged, &mut tmp)?;
    for (guard, kind) in logged {
        if kind == EventKind::SlideBegin {
            // a motion that starts on a surface comes from neither side:
            // logged from its slipping side (+) into sliding
            let mut from = before.clone();
            from.set_sliding(guard, false);
            events.push(Event::record(t0, guard, kind, (&from, &st.mode), x.as_slice(), opts));
        }
    }
    Ok(())
}

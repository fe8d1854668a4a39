//! Stage 5, record: the trajectory output (steps or grid, dense history),
//! the event log, and the safeguards that watch it (event budget,
//! chattering).

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::error::RunError;
use crate::events::Engine;
use crate::events::transition::Transition;
use crate::integration::dense::DenseStep;
use crate::integration::integrator::Integrator;
use crate::integration::method::Stepper;
use crate::model::{GuardId, Mode, Model, State};
use crate::options::CHATTER_WINDOW;
use crate::solution::Solution;
use crate::solution::log::EventKind;

/// Output at t0: every grid point at t0, or the initial point. Returns the
/// index of the next grid point to fill.
pub(crate) fn record_start<N: Dim>(sol: &mut Solution<N>, grid: Option<&[f64]>, t0: f64, x0: &State<N>) -> usize
where
    DefaultAllocator: Allocator<N>,
{
    let mut next = 0;
    match grid {
        Some(g) => {
            while next < g.len() && g[next] <= t0 {
                sol.push(t0, x0.clone());
                next += 1;
            }
        }
        None => sol.push(t0, x0.clone()),
    }
    next
}

/// Output of a step without events (or whose events only record).
pub(crate) fn record_step<M: Model, S: Stepper<M> + ?Sized>(
    sol: &mut Solution<M::N>,
    integ: &mut Integrator<M, S>,
    grid: Option<&[f64]>,
    next: &mut usize,
    tb: f64,
) where
    DefaultAllocator: Allocator<M::N>,
{
    let grid_due = grid.is_some_and(|g| *next < g.len() && g[*next] <= tb);
    if grid_due || sol.wants_dense() {
        integ.ensure_dense();
        let dense = integ.dense_ref();
        if let Some(g) = grid {
            grid_until(sol, g, next, dense, (tb, integ.x()), tb);
        }
        sol.push_dense(integ.dense_ref());
    }
    if grid.is_none() {
        sol.push(tb, integ.x().clone());
    }
}

/// The grid points of the last step up to `limit` (its end, or an event
/// inside it): the step end `(tb, x_end)` is known exactly, everything
/// else comes from the interpolant.
pub(crate) fn grid_until<N: Dim>(
    sol: &mut Solution<N>,
    grid: &[f64],
    next: &mut usize,
    dense: &DenseStep<N>,
    (tb, x_end): (f64, &State<N>),
    limit: f64,
) where
    DefaultAllocator: Allocator<N>,
{
    while *next < grid.len() && grid[*next] <= limit {
        let tg = grid[*next];
        let xg = if tg == tb { x_end.clone() } else { dense.eval(tg) };
        sol.push(tg, xg);
        *next += 1;
    }
}

/// The chattering / Zeno guard, per guard (many *different* surfaces
/// switching at nearly one instant, a long friction chain coming to rest,
/// is not chattering). Two rules:
///
/// - **shrinking spacing**: the guard's last [`CHATTER_WINDOW`] events are
///   a run of strictly shrinking intervals (each interval between two of
///   its consecutive events shorter than the one before), and its newest
///   three intervals are each at most `chatter_span` times the run's
///   *second* interval (its first may be a rest before the motion that
///   shrinks) and 0.1 % or more shorter than the one before. A geometric
///   accumulation (Zeno) with ratio `r ≤ 0.999` is flagged at event
///   `max(CHATTER_WINDOW, ⌈3 + ln(chatter_span)/ln r⌉ + 2)` of the run (98
///   for r = 0.8 at the default 1e-9; 50 for r up to 0.63); `chatter_span`
///   0 turns it off;
/// - **resolution**: the guard's last [`CHATTER_WINDOW`] events are on
///   average less than `1000·ε·|t|` apart (about 500–1000 ulp of `t`),
///   the shortest step the engine takes after an event (`restart.rs`): a
///   motion that fast is not resolved, it is the engine looping at one
///   instant that advances by its step floor.
///
/// A regular oscillation is never flagged by the first rule, whatever its
/// period and whatever came before: it gives at most one confirming
/// interval (the drop into it), never three in a row (and intervals that
/// vary by less than the factor `1/chatter_span` never reach the ratio); the second flags only spacings below the engine's
/// resolution. Neither t0 nor `t_end` enters either rule. Events of one
/// guard at one instant are the progress rule's (`Progress`): a zero
/// interval ends a run.
pub(crate) struct ChatterMonitor {
    /// Per guard: the times of its last `CHATTER_WINDOW` events, a ring of
    /// `CHATTER_WINDOW` slots per guard in one allocation made at the
    /// start (8·`CHATTER_WINDOW` bytes per guard; a page the guards never
    /// use is never touched), so that noting an event allocates nothing.
    recent: Vec<f64>,
    /// Per guard: where its oldest time is in its ring, and how many it holds.
    ring: Vec<(u16, u16)>,
    /// Per guard: its current run of strictly shrinking intervals.
    runs: Vec<ShrinkRun>,
    chatter_span: f64,
}

/// The shortest step after an event, relative to |t| (`restart.rs`): a
/// guard whose events are on average closer is not resolved.
const RESOLVED_SPACING: f64 = 1e3 * f64::EPSILON;

/// Intervals in a row that must each be within `chatter_span` of the run's
/// second and a real shrink of the one before before the shrinking rule
/// fires: a slowly shrinking spacing that drops once to a fast regular
/// oscillation gives one such interval, an accumulation one per event.
const CONFIRM: usize = 3;

/// What a confirming interval must shrink by (relative): far above the
/// rounding jitter of event times, far below any accumulation's.
const REAL_SHRINK: f64 = 1e-3;

/// A guard's current run of strictly shrinking intervals.
#[derive(Debug, Clone, Copy)]
struct ShrinkRun {
    /// The interval ending at the guard's last event (NaN before its second).
    last: f64,
    /// Intervals in the run (0: none, 1: one interval, not yet a shrink).
    len: usize,
    /// The run's second interval (its reference), NaN until it has one.
    second: f64,
    /// The time of the run's first event.
    start: f64,
    /// Its newest intervals in a row within `chatter_span` of `second`,
    /// each a real shrink ([`REAL_SHRINK`]) of the one before.
    confirmed: usize,
}

impl ShrinkRun {
    const NONE: ShrinkRun = ShrinkRun { last: f64::NAN, len: 0, second: f64::NAN, start: f64::NAN, confirmed: 0 };
}

impl ChatterMonitor {
    pub(crate) fn new(guards: usize, chatter_span: f64) -> Self {
        ChatterMonitor {
            recent: vec![0.0; guards * CHATTER_WINDOW],
            ring: vec![(0, 0); guards],
            runs: vec![ShrinkRun::NONE; guards],
            chatter_span,
        }
    }

    /// Note an event of `guard` (handle `id`, named `name`) at `t`.
    pub(crate) fn note(&mut self, guard: usize, id: GuardId, name: &str, t: f64) -> Result<(), RunError> {
        let q = &mut self.recent[guard * CHATTER_WINDOW..(guard + 1) * CHATTER_WINDOW];
        let (head, len) = &mut self.ring[guard];
        let (h, n) = (usize::from(*head), usize::from(*len));
        let previous = (n > 0).then(|| q[(h + n - 1) % CHATTER_WINDOW]);
        if n < CHATTER_WINDOW {
            q[(h + n) % CHATTER_WINDOW] = t;
            *len += 1;
        } else {
            // the oldest time makes room
            q[h] = t;
            *head = u16::try_from((h + 1) % CHATTER_WINDOW).unwrap_or(0);
        }
        let (first, n) = (q[usize::from(*head)], usize::from(*len));
        let chattering =
            |events: usize, span: f64| RunError::Chattering { t, guard: id, name: name.to_string(), events, span };
        if n == CHATTER_WINDOW && t - first <= RESOLVED_SPACING * (CHATTER_WINDOW - 1) as f64 * t.abs() {
            return Err(chattering(CHATTER_WINDOW, t - first));
        }
        let run = &mut self.runs[guard];
        let Some(prev) = previous else { return Ok(()) };
        let d = t - prev;
        if d > 0.0 && d < run.last {
            run.len += 1;
            if run.len == 2 {
                run.second = d;
            }
            let confirms = d <= self.chatter_span * run.second && d <= (1.0 - REAL_SHRINK) * run.last;
            run.confirmed = if confirms { run.confirmed + 1 } else { 0 };
        } else {
            // a run starts with this interval (the guard's first interval,
            // one no shorter than the one before, or a zero one)
            *run = ShrinkRun { last: f64::NAN, len: usize::from(d > 0.0), second: f64::NAN, start: prev, confirmed: 0 };
        }
        run.last = if d > 0.0 { d } else { f64::NAN };
        // a run of len intervals spans len + 1 events
        if run.len + 1 >= CHATTER_WINDOW && run.confirmed >= CONFIRM {
            return Err(chattering(run.len + 1, t - run.start));
        }
        Ok(())
    }
}

/// The progress rule: each guard's last event time and how many events it
/// had in a row at that very instant, and the chattering monitor.
pub(super) struct Progress {
    last_event: Vec<f64>,
    repeats: Vec<u8>,
    pub(super) chatter: ChatterMonitor,
}

impl Progress {
    pub(super) fn new(guards: usize, chatter: ChatterMonitor) -> Self {
        Progress { last_event: vec![f64::NAN; guards], repeats: vec![0; guards], chatter }
    }

    /// The shortest time since one of `guards` last had an event (∞ for
    /// none), before `t`.
    pub(super) fn spacing(&self, guards: impl Iterator<Item = usize>, t: f64) -> f64 {
        guards.map(|i| t - self.last_event[i]).filter(|d| *d > 0.0).fold(f64::INFINITY, f64::min)
    }

    /// Note an event of `guard` at `t`: whether it repeats an event of this
    /// guard at the same instant; a third repeat is chattering (`Err` with
    /// the count).
    pub(super) fn note(&mut self, guard: usize, t: f64) -> Result<bool, usize> {
        let repeated = self.last_event[guard] == t;
        self.repeats[guard] = if repeated { self.repeats[guard].saturating_add(1) } else { 0 };
        self.last_event[guard] = t;
        if self.repeats[guard] >= 3 {
            return Err(usize::from(self.repeats[guard]));
        }
        Ok(repeated)
    }
}

impl<M: Model> Engine<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// An event (restarted or terminal) written: its output point (an event
    /// at the very start of a step is at the last output point already),
    /// then its log records.
    pub(super) fn record_event(&mut self, tr: &Transition<M::N>) -> Result<(), RunError> {
        let te = tr.t;
        if let Some(jump) = &tr.jump {
            // both sides of the jump, left then right (with a grid, the
            // grid's own points only, unless asked for)
            self.push_both_sides(te, &jump.x_before, &tr.x);
            for &(guard, kind) in &tr.logged {
                self.log_jump(te, guard, kind, &tr.before, &jump.x_before, &tr.x)?;
            }
            return Ok(());
        }
        if (self.opts.grid.is_none() || self.opts.save_events) && self.sol.last().is_none_or(|(t, _)| t < te) {
            self.sol.push(te, tr.x.clone());
        }
        for &(guard, kind) in &tr.logged {
            self.log_event(te, guard, kind, &tr.before)?;
        }
        Ok(())
    }

    /// Both sides of a jump at `te` in the output, left then right. With a
    /// grid (unless `save_events`) only the grid's own points: one exactly
    /// at `te` reads the right side, as `Solution::eval` does there.
    pub(super) fn push_both_sides(&mut self, te: f64, x_before: &State<M::N>, x_after: &State<M::N>) {
        if self.opts.grid.is_none() || self.opts.save_events {
            if self.sol.last().is_none_or(|(t, _)| t < te) {
                self.sol.push(te, x_before.clone());
            }
            self.sol.push(te, x_after.clone());
        } else if self.sol.last().is_some_and(|(t, _)| t == te) {
            self.sol.set_last_state(x_after.clone());
        }
    }

    /// One event record of a jump: the state before (`x_before`) and, for
    /// the jump's own kinds (reset, Zeno), after it.
    pub(super) fn log_jump(
        &mut self,
        t: f64,
        guard: usize,
        kind: EventKind,
        before: &Mode,
        x_before: &State<M::N>,
        x_after: &State<M::N>,
    ) -> Result<(), RunError> {
        if self.sol.events.len() >= self.opts.max_events {
            return Err(RunError::TooManyEvents { t, max_events: self.opts.max_events });
        }
        let after = matches!(kind, EventKind::Reset | EventKind::Zeno).then(|| x_after.as_slice());
        let x = if after.is_some() { x_before } else { x_after };
        self.sol.log_event_jump(t, guard, kind, (before, &self.mode), x.as_slice(), after, &self.opts);
        self.progress.chatter.note(guard, self.w.id(guard), self.w.guard_name(guard), t)
    }

    /// One event record (the mode after it is the engine's, the state
    /// `buf.x_event`), with the budget and chattering checks.
    pub(super) fn log_event(&mut self, t: f64, guard: usize, kind: EventKind, before: &Mode) -> Result<(), RunError> {
        if self.sol.events.len() >= self.opts.max_events {
            return Err(RunError::TooManyEvents { t, max_events: self.opts.max_events });
        }
        self.sol.log_event(t, guard, kind, (before, &self.mode), self.buf.x_event.as_slice(), &self.opts);
        self.progress.chatter.note(guard, self.w.id(guard), self.w.guard_name(guard), t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distinct_guards_at_one_instant_are_not_chattering() {
        let mut m = ChatterMonitor::new(200, 1e-9);
        for g in 0..200 {
            m.note(g, GuardId::new(g, 0), "g", 1.0 + 1e-13 * g as f64).unwrap();
        }
        // one guard: 51 events spaced 1e-14 at t = 1, on average below
        // 1000·ε·|t| apart (the resolution rule)
        let mut m = ChatterMonitor::new(2, 1e-9);
        let mut res = Ok(());
        for k in 0..=CHATTER_WINDOW {
            res = res.and(m.note(0, GuardId::new(0, 0), "g", 1.0 + 1e-14 * k as f64));
        }
        assert!(
            matches!(&res, Err(RunError::Chattering { guard, name, .. }) if guard.index() == 0 && name == "g"),
            "{res:?}"
        );
    }

    /// The rule on synthetic times: evenly spaced events after a long rest
    /// never; a geometric accumulation at the event the rule states.
    #[test]
    fn regular_after_a_rest_never_and_geometric_at_the_stated_event() {
        let id = GuardId::new(0, 0);
        let mut m = ChatterMonitor::new(1, 1e-9);
        let mut t = 0.0;
        for _ in 0..100 {
            t += 1e3;
            m.note(0, id, "g", t).unwrap();
        }
        t += 1e6; // a rest, then a fast regular oscillation
        for k in 0..10_000 {
            m.note(0, id, "g", t + 1e-5 * f64::from(k)).unwrap();
        }
        let r: f64 = 0.8;
        let mut m = ChatterMonitor::new(1, 1e-9);
        let (mut t, mut d) = (0.0, 1.0);
        let mut flagged = None;
        for k in 1..1000 {
            if m.note(0, id, "g", t).is_err() {
                flagged = Some(k);
                break;
            }
            t += d;
            d *= r;
        }
        // event k has k − 1 intervals; the run is all of them; its second
        // interval is r, the newest r^(k−2): r^(k−3) ≤ 1e-9 from event 96,
        // and three such intervals in a row at event 98
        let first = (1..1000).find(|&k| r.powi(i32::try_from(k).unwrap() - 3) <= 1e-9).unwrap();
        assert_eq!(first, 96);
        assert_eq!(flagged, Some((first + CONFIRM - 1).max(CHATTER_WINDOW)));
        assert_eq!(flagged, Some(98));
    }
}

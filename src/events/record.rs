//! Stage 5, record: the trajectory output (steps or grid, dense history),
//! the event log, and the safeguards that watch it (event budget,
//! chattering).

use std::collections::VecDeque;

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::error::RunError;
use crate::events::Engine;
use crate::events::transition::Transition;
use crate::integration::dense::DenseStep;
use crate::integration::integrator::Integrator;
use crate::integration::method::Scheme;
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
pub(crate) fn record_step<M: Model, S: Scheme<M::N>>(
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

/// The chattering / Zeno guard: the same guard switching
/// [`CHATTER_WINDOW`] times within a span of at most
/// `max(chatter_span·max(1, S_prev), 64·ε·|t|)`, where `S_prev` is the span
/// of that guard's previous complete block of [`CHATTER_WINDOW`] events (0
/// before its first): a spacing that collapses (Zeno), or events of one
/// guard `chatter_span` (in seconds) apart from the start, or an
/// accumulation at the clock's resolution (the second term). Neither where
/// time starts nor where the run ends enters, so a regular oscillation is
/// never flagged however long the run (its blocks have equal spans). Many
/// *different* surfaces switching at nearly one instant (a long friction
/// chain coming to rest) is not chattering.
pub(crate) struct ChatterMonitor {
    recent: Vec<VecDeque<f64>>,
    /// Per guard: the span of its last complete block of `CHATTER_WINDOW`
    /// events (0 before the first).
    previous_block: Vec<f64>,
    /// Per guard: its events so far (the blocks are counted from its first).
    counts: Vec<usize>,
    chatter_span: f64,
}

impl ChatterMonitor {
    pub(crate) fn new(guards: usize, chatter_span: f64) -> Self {
        ChatterMonitor {
            recent: (0..guards).map(|_| VecDeque::new()).collect(),
            previous_block: vec![0.0; guards],
            counts: vec![0; guards],
            chatter_span,
        }
    }

    /// Note an event of `guard` (handle `id`, named `name`) at `t`.
    pub(crate) fn note(&mut self, guard: usize, id: GuardId, name: &str, t: f64) -> Result<(), RunError> {
        let q = &mut self.recent[guard];
        q.push_back(t);
        self.counts[guard] += 1;
        if q.len() > CHATTER_WINDOW {
            q.pop_front();
            let span = t - q[0];
            let window = self.chatter_span * self.previous_block[guard].max(1.0);
            if span <= window.max(64.0 * f64::EPSILON * t.abs()) {
                return Err(RunError::Chattering {
                    t,
                    guard: id,
                    name: name.to_string(),
                    events: CHATTER_WINDOW,
                    span,
                });
            }
        }
        if self.counts[guard] % CHATTER_WINDOW == 0 && q.len() == CHATTER_WINDOW {
            // the reference of the next block: this guard's own time scale
            self.previous_block[guard] = t - q[0];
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

impl<M: Model, S: Scheme<M::N>> Engine<M, S>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// An event (restarted or terminal) written: its output point (an event
    /// at the very start of a step is at the last output point already),
    /// then its log records.
    pub(super) fn record_event(&mut self, tr: &Transition<M::N>) -> Result<(), RunError> {
        let te = tr.t;
        if self.opts.grid.is_none() && self.sol.last().is_none_or(|(t, _)| t < te) {
            self.sol.push(te, tr.x.clone());
        }
        for &(guard, kind) in &tr.logged {
            self.log_event(te, guard, kind, &tr.before)?;
        }
        Ok(())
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
        let mut m = ChatterMonitor::new(2, 1e-9);
        let mut res = Ok(());
        for k in 0..=CHATTER_WINDOW {
            res = res.and(m.note(0, GuardId::new(0, 0), "g", 1.0 + 1e-12 * k as f64));
        }
        assert!(
            matches!(&res, Err(RunError::Chattering { guard, name, .. }) if guard.index() == 0 && name == "g"),
            "{res:?}"
        );
    }
}

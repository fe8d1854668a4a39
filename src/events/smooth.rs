//! The smooth fast path: a model without guards runs the plain step loop
//! on the model itself (no wrapper, no guard bookkeeping).

use nalgebra::{DefaultAllocator, allocator::Allocator};

use crate::error::RunError;
use crate::events::record::{record_start, record_step};
use crate::events::{Change, Drive, Problem, Stepped, misuse_error, start_failure};
use crate::integration::integrator::Integrator;
use crate::integration::method::Scheme;
use crate::model::{Mode, Model, State};
use crate::outcome::SolveError;
use crate::solution::{Incomplete, Solution};

/// A run of a model without guards: the plain step loop on the model
/// itself (no wrapper, no guard bookkeeping), the fast path for smooth
/// problems.
pub(super) struct Smooth<M: Model, S: Scheme<M::N>>
where
    DefaultAllocator: Allocator<M::N>,
{
    integ: Integrator<M, S>,
    sol: Solution<M::N>,
    /// The output grid (the run's own copy).
    grid: Option<Vec<f64>>,
    /// Next grid point to fill.
    next: usize,
    /// Slots of the model's discrete memory.
    slots: usize,
    /// Event records keep states (for the caller's changes).
    keep_states: bool,
    /// The caller changed the state since the last step: no interpolant.
    changed: bool,
}

impl<M: Model, S: Scheme<M::N>> Smooth<M, S>
where
    DefaultAllocator: Allocator<M::N>,
{
    pub(super) fn start(p: Problem<'_, M>, mut sol: Solution<M::N>) -> Result<Self, SolveError<M::N>> {
        let Problem { model, t_span, x0, opts } = p;
        let grid = opts.grid.clone();
        // the mode of a declaration of no guards: any handle read is foreign
        // (a read costs nothing unless the model makes one, a misuse anyway)
        let mut mode = Mode::of_sets(std::sync::Arc::from(Vec::new()));
        let memory = model.initial_memory(t_span.0, &x0);
        let x0_len = x0.len();
        let slots = memory.len();
        mode.set_memory(&memory);
        let integ = match Integrator::<M, S>::new(model, mode, t_span.0, x0, opts) {
            Ok(i) => i,
            Err(error) => return Err(start_failure(error, sol)),
        };
        let next = record_start(&mut sol, grid.as_deref(), t_span.0, integ.x());
        let keep_states = opts.keeps_event_states(x0_len);
        let mut run = Smooth { integ, sol, grid, next, slots, keep_states, changed: false };
        if let Some(error) = run.misuse(t_span.0) {
            run.sync_stats();
            return Err(SolveError::Run(Box::new(Incomplete { error, solution: run.sol })));
        }
        Ok(run)
    }

    /// [`Smooth::start`] as the run's driver.
    pub(super) fn driver<'a>(
        p: Problem<'_, M>,
        sol: Solution<M::N>,
    ) -> Result<Box<dyn Drive<M::N> + 'a>, SolveError<M::N>>
    where
        M: 'a,
        S: 'a,
    {
        Ok(Box::new(Self::start(p, sol)?))
    }

    /// A handle the model read (every handle is foreign here).
    fn misuse(&self, t: f64) -> Option<RunError> {
        self.integ.mode().take_misuse().map(|m| misuse_error(m, t, 0, self.slots))
    }
}

impl<M: Model, S: Scheme<M::N>> Drive<M::N> for Smooth<M, S>
where
    DefaultAllocator: Allocator<M::N>,
{
    fn advance(&mut self, t_stop: f64) -> Result<Stepped, RunError> {
        self.integ.step(t_stop)?;
        self.changed = false;
        let tb = self.integ.t();
        if let Some(e) = self.misuse(tb) {
            return Err(e);
        }
        record_step(&mut self.sol, &mut self.integ, self.grid.as_deref(), &mut self.next, tb);
        Ok(Stepped::Step)
    }
    fn t(&self) -> f64 {
        self.integ.t()
    }
    fn x(&self) -> &State<M::N> {
        self.integ.x()
    }
    fn mode(&self) -> &Mode {
        self.integ.mode()
    }
    fn last_step(&self) -> Option<(f64, f64)> {
        (self.integ.has_stepped() && !self.changed).then(|| (self.integ.t_prev(), self.integ.t()))
    }
    fn interpolate(&mut self, t: f64, out: &mut State<M::N>) -> bool {
        let Some((a, b)) = self.last_step() else { return false };
        if !(a..=b).contains(&t) {
            return false;
        }
        if t == b {
            out.copy_from(self.integ.x());
        } else {
            self.integ.dense().eval_into(t, out);
        }
        true
    }
    fn set_end(&mut self, _t_end: f64) {}
    fn solution(&self) -> &Solution<M::N> {
        &self.sol
    }
    fn solution_mut(&mut self) -> &mut Solution<M::N> {
        &mut self.sol
    }
    fn sync_stats(&mut self) {
        self.sol.stats = self.integ.stats();
        self.sol.set_reached(self.integ.t());
    }
    fn fault(&self, e: RunError) -> RunError {
        e
    }
    fn modify(&mut self, change: &mut Change<'_, M::N>) -> Result<(), RunError> {
        let t = self.integ.t();
        let x_before = self.integ.x().clone();
        let mut x = x_before.clone();
        let mut mode = self.integ.mode().clone();
        let mut memory = mode.memories().to_vec();
        change(&mut x, &mut memory);
        if let Some(component) = x.iter().position(|v| !v.is_finite()) {
            return Err(RunError::NonFiniteState { t, component, value: x[component] });
        }
        mode.set_memory(&memory);
        self.integ.restart(t, &x, &mode)?;
        let h = self.integ.estimate_initial_step();
        self.integ.set_proposed_step(h);
        self.changed = true;
        if self.grid.is_none() {
            if self.sol.last().is_none_or(|(tl, _)| tl < t) {
                self.sol.push(t, x_before.clone());
            }
            self.sol.push(t, x.clone());
        }
        self.sol.log_action(t, x_before.as_slice(), x.as_slice(), self.keep_states);
        Ok(())
    }
}

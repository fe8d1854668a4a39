//! Stage 4, restart: the integrator restarted from an event.
//!
//! - The restart point is the located zero itself, projected onto the
//!   affine surfaces of the event (switching surfaces and kinks); the
//!   guards of the event start the next step exactly on their surface (a
//!   non-affine one with a fading offset of its location's uncertainty).
//! - The step-size proposal after an event: per-mode step memory (what
//!   the controller proposed after the first step in that mode), else the
//!   starting-step estimate, never below 1e-3 of the kept proposal; capped
//!   at 2Δ after an event of a guard last seen Δ ago.
//! - The guard values and rates at the new step start, which detection
//!   reads next.
//!
//! Observer groups do not restart (the search resumes inside the step).

use std::collections::HashMap;

use nalgebra::{DefaultAllocator, allocator::Allocator};

use crate::error::RunError;
use crate::events::classify::project;
use crate::events::locate::Bracket;
use crate::events::transition::Transition;
use crate::events::{Engine, Found, Reason, checks, non_finite_guard};
use crate::integration::integrator::Integrator;
use crate::integration::method::Scheme;
use crate::model::{GuardKind, Mode, Model, State};

/// The step each mode starts with, learned visit by visit.
#[derive(Default)]
pub(super) struct StepMemory {
    /// Step proposal after the first step in each mode seen so far (by
    /// [`mode_key`]).
    by_mode: HashMap<u64, f64>,
    /// The mode whose first step is pending.
    pending: Option<u64>,
}

impl StepMemory {
    /// After an accepted step: what the controller proposes after the first
    /// step in a mode is what that mode starts with next time.
    pub(super) fn learn(&mut self, proposed: f64) {
        if let Some(key) = self.pending.take() {
            self.by_mode.insert(key, proposed);
        }
    }

    /// The proposal after an event into `mode` (`changed`: it differs from
    /// the mode before), `spacing` after the previous event of its guards.
    pub(super) fn propose<W: Model, S: Scheme<W::N>>(
        &mut self,
        integ: &mut Integrator<W, S>,
        mode: &Mode,
        changed: bool,
        spacing: f64,
        te: f64,
    ) where
        DefaultAllocator: Allocator<W::N>,
    {
        let key = mode_key(mode);
        if changed {
            // Hairer's starting step scales with ‖x‖, which says nothing for
            // a state at ~0 (a crossing at the origin): not below 1e-3 of the
            // kept proposal (the controller shrinks from there)
            let h = if let Some(&h) = self.by_mode.get(&key) {
                h
            } else {
                let kept = integ.proposed_step();
                kept.min(integ.estimate_initial_step()).max(1e-3 * kept)
            };
            integ.set_proposed_step(h);
            self.pending = Some(key);
        }
        // A guard that switched Δ ago is likely to switch again within a few
        // Δ: after its event the next step is kept within 2Δ. (A field
        // integrated exactly, such as a bang-bang parabola, has no error
        // estimate to stop the step from growing without bound, and an event
        // located at a tiny fraction of a huge step carries the rounding of
        // the whole step's polynomial.) Never below 1000 ulp of t: an
        // accumulation of events, Zeno, is then reported as chattering, not
        // as a step-size underflow.
        let cap = (2.0 * spacing).max(1e3 * f64::EPSILON * te.abs());
        if spacing.is_finite() && cap < integ.proposed_step() {
            integ.set_proposed_step(cap);
        }
    }
}

/// A key for the per-mode step memory (a hash, not the n-character label:
/// a long chain visits many modes).
fn mode_key(mode: &Mode) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for i in 0..mode.len() {
        (mode.raw_side(i) > 0.0, mode.is_sliding_at(i), mode.in_contact_at(i)).hash(&mut h);
    }
    mode.memories().hash(&mut h);
    h.finish()
}

/// The offset of a non-affine guard that restarts on its surface: what the
/// location leaves unknown (the values at the final bracket's ends, and the
/// guard's value at the restart point `h`), twice.
fn surface_offset(br: &Bracket, h: f64) -> f64 {
    2.0 * (br.g_before.abs().max(br.g_after.abs()) + h.abs())
}

impl<M: Model, S: Scheme<M::N>> Engine<M, S>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// The restart point: the located zero (in `buf.x_event`), on the
    /// affine surfaces of the group (switching surfaces and kinks) exactly,
    /// each checked against the model's guard there. Returns the offsets of
    /// the group's non-affine guards.
    pub(super) fn restart_point(&mut self, group: &[Found], te: f64) -> Result<Vec<(usize, f64)>, RunError> {
        let mut offsets = Vec::new();
        for f in group {
            let g = &self.guards[f.guard];
            if f.reason != Reason::Zero {
                continue;
            }
            let h = self.w.guard(f.guard, te, &self.buf.x_event, &self.mode);
            match &g.gradient {
                Some(grad) => {
                    let ends = (self.samples.h_start[f.guard], self.samples.h_end[f.guard]);
                    checks::check_located_zero(g, self.w.id(f.guard), te, h, ends, grad, &self.buf.x_event)?;
                    if matches!(g.kind, GuardKind::Switching | GuardKind::Kink | GuardKind::Reset) {
                        project(grad, h, &mut self.buf.x_event);
                    }
                }
                None => offsets.push((f.guard, surface_offset(&f.br, h))),
            }
        }
        Ok(offsets)
    }

    /// Restart the integrator as `tr` says (its mode is already the
    /// engine's): from its state, with the derivative already computed
    /// where there is one; the step proposal; the new step start's guard
    /// values (the group's guards on their surface, `offsets` for the
    /// non-affine ones) and sliding multipliers. `evals_before`: the model
    /// evaluations before the classification (the event's cost is counted
    /// from there).
    pub(super) fn restart(
        &mut self,
        tr: &Transition<M::N>,
        group: &[Found],
        offsets: Vec<(usize, f64)>,
        evals_before: usize,
    ) -> Result<(), RunError> {
        let te = tr.t;
        match &tr.known {
            Some(f) => self.integ.restart_with_derivative(te, &tr.x, self.mode.clone(), f)?,
            None => self.integ.restart(te, &tr.x, self.mode.clone())?,
        }
        self.check_misuse(te)?;
        self.memory.propose(&mut self.integ, &self.mode, self.mode != tr.before, tr.spacing, te);
        self.count.event_evals += self.w.model_evals() - evals_before;
        let f_restart = self.integ.derivative().clone();
        if let Some(jump) = &tr.jump {
            // the state jumped: the guards at zero there start on their
            // surface, the located zeros' uncertainty is gone
            self.refresh_start(te, &tr.x, &f_restart, &jump.on_surface)?;
            for &(i, off) in &jump.offsets {
                self.samples.offset[i] = (off, 0.0);
            }
        } else {
            let on_surface: Vec<usize> = group.iter().map(|f| f.guard).collect();
            self.refresh_start(te, &tr.x, &f_restart, &on_surface)?;
            for (i, off) in offsets {
                self.samples.offset[i] = (off, 0.0);
            }
        }
        self.refresh_sliding_start();
        Ok(())
    }

    /// The sliding multipliers at a new step start (from the last sliding
    /// evaluation, at the restart point).
    pub(super) fn refresh_sliding_start(&mut self) {
        if self.mode.any_sliding() {
            let k = crate::events::sliding_set(&self.mode).len();
            self.w.last_sliding(&mut self.samples.lambda_start);
            self.samples.lambda_start.resize(2 * k, f64::NAN);
        } else {
            self.samples.lambda_start.clear();
        }
    }

    /// Guard values and rates at a new step start (every watched guard,
    /// sliding ones included, so that a later exit knows where the surface
    /// is); the guards in `on_surface` start exactly on it.
    pub(super) fn refresh_start(
        &mut self,
        t: f64,
        x: &State<M::N>,
        f: &State<M::N>,
        on_surface: &[usize],
    ) -> Result<(), RunError> {
        let (w, mode, samples) = (&*self.w, &self.mode, &mut self.samples);
        for &i in &self.watched {
            samples.offset[i] = (0.0, 0.0);
            let h = if on_surface.contains(&i) { 0.0 } else { w.guard(i, t, x, mode) };
            if !h.is_finite() {
                return Err(non_finite_guard(w, i, t));
            }
            samples.h_start[i] = h;
            if self.guards[i].gradient.is_none() && !mode.is_constrained_at(i) {
                samples.d_start[i] = w.rate(i, t, x, f, mode, &mut self.buf.scratch);
            }
        }
        self.check_gradient()
    }
}

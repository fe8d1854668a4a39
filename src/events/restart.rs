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
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::{DefaultAllocator, allocator::Allocator};

use crate::error::RunError;
use crate::events::classify::project;
use crate::events::locate::Bracket;
use crate::events::transition::Transition;
use crate::events::{Engine, Found, Reason, checks, non_finite_guard};
use crate::integration::integrator::Integrator;
use crate::integration::method::Stepper;
use crate::model::{GuardKind, Mode, Model, State};

/// Modes whose first step the memory keeps: its table is allocated once,
/// at the run's start (about 8 KB), and never grows; a run that visits more
/// modes learns no new ones (a long friction chain, whose events reach a new
/// mode almost every time, gains nothing from it; a model with a few modes
/// keeps them all).
const MEMORY_MODES: usize = 256;

/// The step each mode starts with, learned visit by visit.
pub(super) struct StepMemory {
    /// Step proposal after the first step in each mode seen so far (by
    /// [`Mode::key`]).
    by_mode: HashMap<u64, f64, BuildHasherDefault<KeyHasher>>,
    /// The mode whose first step is pending.
    pending: Option<u64>,
}

impl Default for StepMemory {
    fn default() -> Self {
        StepMemory {
            by_mode: HashMap::with_capacity_and_hasher(MEMORY_MODES, BuildHasherDefault::default()),
            pending: None,
        }
    }
}

/// The keys are hashes already ([`Mode::key`]): used as they are.
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ u64::from(b)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = v;
    }
}

impl StepMemory {
    /// After an accepted step: what the controller proposes after the first
    /// step in a mode is what that mode starts with next time.
    pub(super) fn learn(&mut self, proposed: f64) {
        if let Some(key) = self.pending.take() {
            // (within the table's capacity: it never reallocates)
            if self.by_mode.len() < MEMORY_MODES || self.by_mode.contains_key(&key) {
                self.by_mode.insert(key, proposed);
            }
        }
    }

    /// The proposal after an event into `mode` (`changed`: it differs from
    /// the mode before), `spacing` after the previous event of its guards.
    pub(super) fn propose<W: Model, S: Stepper<W> + ?Sized>(
        &mut self,
        integ: &mut Integrator<W, S>,
        mode: &Mode,
        changed: bool,
        spacing: f64,
        te: f64,
    ) where
        DefaultAllocator: Allocator<W::N>,
    {
        let key = mode.key();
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

/// The offset of a non-affine guard that restarts on its surface: what the
/// location leaves unknown (the values at the final bracket's ends, and the
/// guard's value at the restart point `h`), twice.
fn surface_offset(br: &Bracket, h: f64) -> f64 {
    2.0 * (br.g_before.abs().max(br.g_after.abs()) + h.abs())
}

impl<M: Model> Engine<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// The restart point: the located zero (in `buf.x_event`), on the
    /// affine surfaces of the group (switching surfaces and kinks) exactly,
    /// each checked against the model's guard there. Returns the offsets of
    /// the group's non-affine guards.
    pub(super) fn restart_point(
        &mut self,
        group: &[Found],
        te: f64,
        offsets: &mut Vec<(usize, f64)>,
    ) -> Result<(), RunError> {
        offsets.clear();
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
        Ok(())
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
        offsets: &[(usize, f64)],
        evals_before: usize,
    ) -> Result<(), RunError> {
        let te = tr.t;
        if tr.known {
            self.integ.restart_with_derivative(te, &tr.x, &self.mode, &tr.f_known)?;
        } else {
            self.integ.restart(te, &tr.x, &self.mode)?;
        }
        self.check_misuse(te)?;
        self.memory.propose(&mut self.integ, &self.mode, self.mode != tr.before, tr.spacing, te);
        self.count.event_evals += self.w.model_evals() - evals_before;
        if let Some(jump) = &tr.jump {
            // the state jumped: the guards at zero there start on their
            // surface, the located zeros' uncertainty is gone
            self.refresh_start(te, &tr.x, |i| jump.on_surface.contains(&i))?;
            for &(i, off) in &jump.offsets {
                self.samples.offset[i] = (off, 0.0);
            }
        } else {
            self.refresh_start(te, &tr.x, |i| group.iter().any(|f| f.guard == i))?;
            for &(i, off) in offsets {
                self.samples.offset[i] = (off, 0.0);
            }
        }
        self.refresh_sliding_start();
        Ok(())
    }

    /// The sliding multipliers at a new step start, from the last sliding
    /// evaluation. That is the restart point's, except after a change into a
    /// mode the step memory has not seen, where the starting-step estimate
    /// (`StepMemory::propose`) evaluated the field last, at its trial point
    /// `(t + h₀, x + h₀·f)` on the sliding motion: the sample then differs
    /// from the restart point's by `λ'·h₀` (measured: 5e-8 and 2e-7 on the
    /// lesson, 1e-4 on a belt's stick begin). It is read only as the exit
    /// scan's first sample (its bend and the multipliers' variation for the
    /// step cap: no sample at θ = 0 is tested for an exit) and as the
    /// attractivities' scale (`a_ref`: it scales a margin without moving
    /// its zero; the repelling test at an exit compares the scaled
    /// attractivity with `1 − |λ|`, one of which is ≈ 0 there, so a scale
    /// off by `A'·h₀` does not decide it), so no exit is located from it.
    pub(super) fn refresh_sliding_start(&mut self) {
        if self.mode.any_sliding() {
            let k = self.mode.sliding_count();
            self.w.last_sliding(&mut self.samples.lambda_start);
            self.samples.lambda_start.resize(2 * k, f64::NAN);
        } else {
            self.samples.lambda_start.clear();
        }
    }

    /// Guard values and rates at a new step start (every watched guard,
    /// sliding ones included, so that a later exit knows where the surface
    /// is); the guards for which `on_surface` holds start exactly on it.
    /// The field there is the integrator's derivative (it was restarted
    /// at `(t, x)`).
    pub(super) fn refresh_start(
        &mut self,
        t: f64,
        x: &State<M::N>,
        on_surface: impl Fn(usize) -> bool,
    ) -> Result<(), RunError> {
        let (w, mode, samples) = (&*self.w, &self.mode, &mut self.samples);
        let f = self.integ.derivative();
        for &i in &self.watched {
            samples.offset[i] = (0.0, 0.0);
            let h = if on_surface(i) { 0.0 } else { w.guard(i, t, x, mode) };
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

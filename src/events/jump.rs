//! Stages 3–4 for a jump: the resets of an event group applied, the mode
//! decided again at the new state, and the accumulation of impacts (Zeno)
//! turned into a closed contact.
//!
//! **Order at one instant** (documented in `docs/guarantees.md`):
//!
//! 1. the state at the event is projected onto the affine surfaces of the
//!    group (the restart point), so an impact happens exactly at the gap;
//! 2. the resets of the group are applied in declaration order, each to
//!    the result of the one before, with the mode before the event;
//! 3. the mode is decided from scratch at the new state, as at t0
//!    ([`decide_mode`]): every guard's side from its value, a switching
//!    surface at zero by the two-sided test (sliding or sticking may begin
//!    right after an impact), a unilateral contact at zero with no normal
//!    velocity closed where its force presses, any other guard at zero by
//!    the direction it moves in;
//! 4. the log: each reset (`reset`, state before and after), then every
//!    change between the mode before and after (slide / stick begin and
//!    end, contact begin, lift-off, a side changed across the jump:
//!    `cross` for a switching surface, `kink`, `observer` for other kinds:
//!    a jump across a terminal guard does not end the run, and a reset
//!    guard's side changed by another reset does not fire it).
//!
//! **Zeno.** At every impact of a unilateral contact (its normal velocity
//! `σ⁻ < 0` before, `σ⁺ > 0` after) the flight that follows is predicted
//! under a constant normal acceleration `a = ∇σ·f` (the free field just
//! after the impact): `Δ̂ = 2σ⁺/(−a)`, and the restitution measured,
//! `e = σ⁺/(−σ⁻)`. When [`ZENO_FITS`] flights in a row took their predicted
//! time to [`ZENO_FIT`] relative, and the next one is predicted shorter
//! than the last with `e < 1`, the rest of the geometric series is summed:
//! the impacts accumulate at `t∞ = t_k + Δ̂/(1 − e)`. A predicted flight
//! shorter than `ε|t|/ZENO_FIT` is summed at once, whatever the fits
//! before (its time cannot be measured to `ZENO_FIT`), to at least the
//! next float. The contact is closed at `t_k` (gap and normal velocity
//! projected to zero) if `t∞` is before the end of the run, and the run
//! goes on from `t_k` with it closed: the contact's components read the
//! limit state over `(t_k, t∞)`, within the last flight's height
//! `σ⁺²/(2|a|)` and speed `σ⁺` of the true motion, while every other
//! component moves on and every other guard is watched; the `zeno` record
//! is logged when the run reaches `t∞` (a step ends there). Its time is
//! exact when the normal acceleration and the restitution are constant
//! over the remaining flights (a ball under gravity); otherwise it is off
//! by the change of the prediction over them (each flight's prediction
//! held to `ZENO_FIT`).

use std::rc::Rc;

use nalgebra::{DefaultAllocator, U1, allocator::Allocator};

use crate::error::RunError;
use crate::events::classify::project;
use crate::events::transition::{Decided, Jump, Transition, decide_mode};
use crate::events::{Change, Engine};
use crate::model::{Guard, GuardKind, Mode, Model, State};
use crate::solution::log::EventKind;

/// Relative agreement of a flight's time with the constant-acceleration
/// prediction made at its start for it to count toward an accumulation.
pub(crate) const ZENO_FIT: f64 = 1e-3;

/// Flights in a row that must take their predicted time before the
/// accumulation is summed.
pub(crate) const ZENO_FITS: u32 = 3;

/// A Zeno accumulation summed at its last impact, logged at its limit.
pub(super) struct PendingZeno<N: nalgebra::Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// The contact.
    guard: usize,
    /// The limit `t∞`.
    pub(super) t: f64,
    /// The records: `zeno`, then the mode's changes.
    logged: Vec<(usize, EventKind)>,
    /// The mode before the contact closed.
    before: Mode,
    /// The state after the last impact.
    x_before: State<N>,
}

impl<N: nalgebra::Dim> PendingZeno<N>
where
    DefaultAllocator: Allocator<N>,
{
    /// Whether the pending accumulation is of contact `i`.
    pub(super) fn is_of(&self, i: usize) -> bool {
        self.guard == i
    }
}

/// A unilateral contact's last impact and the flight predicted from it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Impacts {
    last_t: f64,
    predicted: f64,
    fits: u32,
}

impl Impacts {
    pub(super) const NONE: Impacts = Impacts { last_t: f64::NAN, predicted: f64::NAN, fits: 0 };

    /// Note an impact at `t` with normal velocities `σ⁻`, `σ⁺` and normal
    /// acceleration `a` after it; the accumulation time if the impacts
    /// accumulate (see the module docs).
    fn note(&mut self, t: f64, sigma_minus: f64, sigma_plus: f64, a: f64) -> Option<f64> {
        let flight = t - self.last_t;
        let fits = self.predicted.is_finite() && (flight - self.predicted).abs() <= ZENO_FIT * flight;
        self.fits = if fits { self.fits + 1 } else { 0 };
        self.last_t = t;
        let e = sigma_plus / -sigma_minus;
        self.predicted =
            if a < 0.0 && sigma_plus > 0.0 && sigma_minus < 0.0 { 2.0 * sigma_plus / -a } else { f64::NAN };
        let shrinking = self.predicted < flight && e < 1.0;
        // A next flight shorter than `ε|t|/ZENO_FIT` cannot take its
        // predicted time to ZENO_FIT: event times are floats, so its fit is
        // rounding, and the impacts after it fall on a few floats (a run of
        // e = 1e-6 ended in `Chattering` at its third impact, 2t₁e³ ≈ 1e-18
        // being below an ulp of t₁). Its series is summed at once; the limit
        // is at least a float after `t`, so the jump has a length.
        let res = f64::EPSILON * t.abs().max(f64::MIN_POSITIVE);
        let unresolved = e < 1.0 && self.predicted < res / ZENO_FIT;
        ((self.fits >= ZENO_FITS && shrinking) || unresolved).then(|| (t + self.predicted / (1.0 - e)).max(t + res))
    }
}

/// The changes from `before` to `after` of every guard not in `skip`, as
/// log entries (see the module docs, step 4).
fn changes(before: &Mode, after: &Mode, guards: &[Guard], skip: &[usize], logged: &mut Vec<(usize, EventKind)>) {
    for (j, g) in guards.iter().enumerate() {
        if skip.contains(&j) {
            continue;
        }
        let (bs, is) = (before.is_sliding_at(j), after.is_sliding_at(j));
        let (bc, ic) = (before.in_contact_at(j), after.in_contact_at(j));
        if bs && !is {
            logged.push((j, EventKind::SlideEnd));
        } else if !bs && is {
            logged.push((j, EventKind::SlideBegin));
        }
        if bc && !ic {
            logged.push((j, EventKind::LiftOff));
        } else if !bc && ic {
            logged.push((j, EventKind::ContactBegin));
        }
        if !(bs || is || bc || ic) && before.raw_side(j) != after.raw_side(j) {
            let kind = match g.kind {
                GuardKind::Switching => EventKind::Cross,
                GuardKind::Kink => EventKind::Kink,
                _ => EventKind::Observer,
            };
            logged.push((j, kind));
        }
    }
}

impl<M: Model> Engine<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// The transition of a group with resets at `te` (the state before in
    /// `buf.x_event`, on the group's affine surfaces): the resets applied,
    /// the mode decided again, the changes logged, the impacts noted.
    pub(super) fn jump_transition(
        &mut self,
        te: f64,
        before: Mode,
        resets: &[usize],
        spacing: f64,
        offsets: &[(usize, f64)],
    ) -> Result<Transition<M::N>, RunError> {
        let guards = Rc::clone(&self.guards);
        let x_before = self.buf.x_event.clone();
        let mut memory = before.memories().to_vec();
        let mut resets = resets.to_vec();
        resets.sort_unstable();
        for &i in &resets {
            self.w.reset(i, te, &mut self.buf.x_event, &mut memory, &before);
            if let Some(component) = self.buf.x_event.iter().position(|v| !v.is_finite()) {
                return Err(RunError::NonFiniteReset {
                    t: te,
                    guard: self.w.id(i),
                    name: guards[i].name.clone(),
                    component,
                });
            }
        }
        self.check_no_penetration(te, &resets, &x_before)?;
        self.check_misuse(te)?;
        let (mut after, mut decided) = self.redecide(te, &before, &memory)?;
        // a non-affine reset guard still within its location's uncertainty
        // of zero is on its surface: its side is where it moves (a value of
        // rounding size on the wrong side would fire the reset again)
        let mut kept_offsets = Vec::new();
        for &(i, unc) in offsets {
            if !resets.contains(&i) || after.is_constrained_at(i) {
                continue;
            }
            let h = self.w.guard(i, te, &self.buf.x_event, &after);
            if h != 0.0 && h.abs() <= unc {
                let mut f = State::<M::N>::zeros_generic(self.w.dim(), U1);
                self.w.rhs(te, &self.buf.x_event, &after, &mut f);
                let mut tmp = f.clone();
                let r = self.w.rate(i, te, &self.buf.x_event, &f, &after, &mut tmp);
                if !r.is_finite() {
                    return Err(RunError::NonFiniteGuard { t: te, guard: self.w.id(i), name: guards[i].name.clone() });
                }
                after.set_sgn(i, if r < 0.0 { -1.0 } else { 1.0 });
                decided.zeros.push(i);
                kept_offsets.push((i, unc));
            }
        }
        let mut logged: Vec<(usize, EventKind)> = Vec::new();
        for &i in &resets {
            logged.push((i, EventKind::Reset));
            if after.in_contact_at(i) {
                logged.push((i, EventKind::ContactBegin));
            }
        }
        changes(&before, &after, &guards, &resets, &mut logged);
        // the field just after: the normal accelerations of the impacts, and
        // the restart derivative where it is the model's own
        let mut f = State::<M::N>::zeros_generic(self.w.dim(), U1);
        self.w.free_field(te, &self.buf.x_event, &after, &mut f);
        let zeno = self.note_impacts(te, &resets, &after, &x_before, &f);
        let known = !after.any_constrained() && f.iter().all(|v| v.is_finite());
        let new_slides = decided.logged.iter().filter(|(_, k)| *k == EventKind::SlideBegin).map(|&(i, _)| i).collect();
        let x = self.buf.x_event.clone();
        let jump = Some(Jump { x_before, on_surface: decided.zeros, offsets: kept_offsets, zeno });
        Ok(Transition {
            t: te,
            before,
            after,
            logged,
            new_slides,
            terminal: None,
            x,
            known,
            f_known: f,
            spacing,
            jump,
            fallback: Vec::new(),
            resets: Vec::new(),
        })
    }

    /// An impact of the group (approaching: σ⁻ < 0) leaves the obstacle or
    /// rests on it, never moves on into it (zero within the rounding
    /// `close_contact` allows, and of σ⁻: a graze's rounding-size σ⁻ of
    /// either sign is the mode decision's). `x_before`: the state before the
    /// resets; after them in `buf.x_event`.
    fn check_no_penetration(&self, te: f64, resets: &[usize], x_before: &State<M::N>) -> Result<(), RunError> {
        for &i in resets {
            let Some(c) = self.guards[i].contact.as_ref() else { continue };
            let x = self.buf.x_event.as_slice();
            let (velocity, approach) = (c.normal_velocity(x), c.normal_velocity(x_before.as_slice()));
            if approach < 0.0 && velocity < 8.0 * f64::EPSILON * approach && !c.at_rest(x) {
                let name = self.guards[i].name.clone();
                return Err(RunError::ResetIntoObstacle { t: te, guard: self.w.id(i), name, velocity });
            }
        }
        Ok(())
    }

    /// Each impact of the group noted in its contact's impact sequence (a
    /// contact at rest after it starts afresh), with the field `f` just
    /// after the resets; the first accumulation predicted before the run's
    /// end, `(guard, t∞)`.
    fn note_impacts(
        &mut self,
        te: f64,
        resets: &[usize],
        after: &Mode,
        x_before: &State<M::N>,
        f: &State<M::N>,
    ) -> Option<(usize, f64)> {
        let mut zeno = None;
        for &i in resets {
            let Some(c) = &self.guards[i].contact else { continue };
            if after.in_contact_at(i) {
                self.impacts[i] = Impacts::NONE;
                continue;
            }
            let (sm, sp) = (c.normal_velocity(x_before.as_slice()), c.normal_velocity(self.buf.x_event.as_slice()));
            let a = c.rate_along(f.as_slice());
            if let Some(t_inf) = self.impacts[i].note(te, sm, sp, a) {
                if t_inf < self.t_end && zeno.is_none() {
                    zeno = Some((i, t_inf));
                }
            }
        }
        zeno
    }

    /// The mode decided from scratch at `(t, buf.x_event)` with `memory`.
    fn redecide(&mut self, t: f64, before: &Mode, memory: &[i64]) -> Result<(Mode, Decided), RunError> {
        let mut fresh = Mode::of_sets(self.w.sets());
        fresh.mark_set_valued(&self.guards);
        fresh.set_memory(memory);
        fresh.set_semantics(before.semantics());
        let decided = decide_mode(&self.w, &self.guards, &mut fresh, t, &mut self.buf.x_event, &self.opts)?;
        self.check_misuse(t)?;
        Ok((fresh, decided))
    }

    /// An accumulation of impacts of contact `i` at `t_inf`, summed at its
    /// last impact `t_k` (now): the contact is closed from `t_k` on (gap
    /// and normal velocity projected to zero, the mode decided there: the
    /// contact closes where its force presses), and the run goes on from
    /// `t_k` with it closed, so that every other component moves on through
    /// `(t_k, t_inf)` with the contact's force, and every other guard is
    /// watched there. The output jumps at `t_k` (both sides); the `zeno`
    /// record and the mode's changes are logged when the run reaches
    /// `t_inf` ([`Engine::log_pending_zeno`]), or earlier where the contact
    /// lifts off or the caller changes the state.
    pub(super) fn zeno_jump(&mut self, i: usize, t_inf: f64) -> Result<(), RunError> {
        let guards = Rc::clone(&self.guards);
        let t_k = self.integ.t();
        let (Some(c), Some(grad)) = (guards[i].contact.as_ref(), guards[i].gradient.as_ref()) else {
            return Err(RunError::Internal { t: t_k, what: "Zeno jump of a guard without a unilateral contact" });
        };
        let x_k = self.integ.x().clone();
        self.buf.x_event.copy_from(&x_k);
        let h = self.w.guard(i, t_k, &self.buf.x_event, &self.mode);
        project(grad, h, &mut self.buf.x_event);
        c.close(self.buf.x_event.as_mut_slice());
        let before = self.mode.clone();
        let memory = before.memories().to_vec();
        let (after, decided) = self.redecide(t_k, &before, &memory)?;
        let mut logged = vec![(i, EventKind::Zeno)];
        changes(&before, &after, &guards, &[i], &mut logged);
        let x = self.buf.x_event.clone();
        self.mode = after;
        let evals_before = self.w.model_evals();
        self.integ.restart(t_k, &x, &self.mode)?;
        self.check_misuse(t_k)?;
        self.memory.propose(&mut self.integ, &self.mode, true, f64::INFINITY, t_k);
        self.count.event_evals += self.w.model_evals() - evals_before;
        self.refresh_start(t_k, &x, |i| decided.zeros.contains(&i))?;
        self.refresh_sliding_start();
        self.clock_residual = 0.0;
        self.impacts[i] = Impacts::NONE;
        self.last = Some((t_k, t_k));
        self.after_event = true;
        self.push_both_sides(t_k, &x_k, &x);
        self.pending_zeno = Some(PendingZeno { guard: i, t: t_inf, logged, before, x_before: x_k });
        Ok(())
    }

    /// The pending Zeno record, if the run is at its limit (`t`): logged
    /// with the state at the last impact (`Event::x`) and the state now
    /// (`Event::x_after`).
    pub(super) fn log_pending_zeno(&mut self, t: f64) -> Result<(), RunError> {
        if self.pending_zeno.as_ref().is_some_and(|p| p.t <= t) {
            self.flush_pending_zeno(t)?;
        }
        Ok(())
    }

    /// The pending Zeno record logged at `t` (its limit, or earlier: the
    /// contact lifts off, the caller changes the state).
    pub(super) fn flush_pending_zeno(&mut self, t: f64) -> Result<(), RunError> {
        let Some(p) = self.pending_zeno.take() else { return Ok(()) };
        let x = self.integ.x().clone();
        for (guard, kind) in p.logged {
            self.log_jump(t.min(p.t), guard, kind, &p.before, &p.x_before, &x)?;
        }
        Ok(())
    }

    /// The caller's change of the state and memory at the current time
    /// ([`Run::modify`](crate::Run::modify)): applied, the mode decided
    /// again, the integrator restarted afresh (its step-size memory and
    /// interpolant dropped: the change may be a model parameter), both
    /// sides output, logged as [`EventKind::Action`] with the changes.
    pub(super) fn act(&mut self, change: &mut Change<'_, M::N>) -> Result<(), RunError> {
        let t = self.integ.t();
        // an accumulation still pending ends at the change
        self.flush_pending_zeno(t)?;
        let x_before = self.integ.x().clone();
        self.buf.x_event.copy_from(&x_before);
        let before = self.mode.clone();
        let mut memory = before.memories().to_vec();
        change(&mut self.buf.x_event, &mut memory);
        if let Some(component) = self.buf.x_event.iter().position(|v| !v.is_finite()) {
            return Err(RunError::NonFiniteState { t, component, value: self.buf.x_event[component] });
        }
        let evals_before = self.w.model_evals();
        let (after, decided) = self.redecide(t, &before, &memory)?;
        let mut logged = Vec::new();
        changes(&before, &after, &self.guards, &[], &mut logged);
        let x = self.buf.x_event.clone();
        self.mode = after;
        self.integ.restart(t, &x, &self.mode)?;
        self.check_misuse(t)?;
        // a new problem from here: nothing learnt about step sizes holds
        self.memory = super::restart::StepMemory::default();
        let h = self.integ.estimate_initial_step();
        self.integ.set_proposed_step(h);
        self.count.event_evals += self.w.model_evals() - evals_before;
        self.refresh_start(t, &x, |i| decided.zeros.contains(&i))?;
        self.refresh_sliding_start();
        self.clock_residual = 0.0;
        self.impacts.fill(Impacts::NONE);
        self.last = None;
        self.after_event = false;
        self.push_both_sides(t, &x_before, &x);
        let keep = self.opts.keeps_event_states(x.len());
        self.sol.log_action(t, x_before.as_slice(), x.as_slice(), keep);
        for (guard, kind) in logged {
            self.log_jump(t, guard, kind, &before, &x_before, &x)?;
        }
        Ok(())
    }
}

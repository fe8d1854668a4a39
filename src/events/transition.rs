//! Stage 3 on the engine: an event group classified into a [`Transition`],
//! the plain value that says what the event changes. The restart
//! (`restart`) applies it to the integrator and the record stage
//! (`record`) writes it; nothing else changes the mode at an event.
//!
//! The mode at t0 (`initial_mode`) is the same classification for guards
//! that start exactly on their surface.

use std::rc::Rc;

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::error::RunError;
use crate::events::classify::{
    Outcome, regular_outcome, repeated_outcome, resolve_sliding, sign, sliding_error, two_sided,
};
use crate::events::switched::{SlideEval, Switched};
use crate::events::{Engine, Found, Reason};
use crate::model::{Guard, GuardKind, Mode, Model, State};
use crate::options::{Options, Repelling, Semantics};
use crate::solution::log::{Event, EventKind};

/// What one event changes, decided by the classification before anything
/// is changed: the restart applies it, the record stage writes it.
pub(super) struct Transition<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// When.
    pub(super) t: f64,
    /// The mode before the event (the log's "from").
    pub(super) before: Mode,
    /// The mode after it: the new sides, the sliding set entered and left.
    pub(super) after: Mode,
    /// The events to log, in order.
    pub(super) logged: Vec<(usize, EventKind)>,
    /// Surfaces that began sliding here (an independent one is checked
    /// the first time).
    pub(super) new_slides: Vec<usize>,
    /// The terminal guard that ends the run here, if any.
    pub(super) terminal: Option<usize>,
    /// The restart state: the located zero, on the affine surfaces of the
    /// event and of the sliding set.
    pub(super) x: State<N>,
    /// Whether the classification already computed the field at `x` in
    /// the new mode (the sliding field of the joint check, or the new
    /// side's field of a lone crossing or graze): then it is `f_known`.
    pub(super) known: bool,
    pub(super) f_known: State<N>,
    /// The shortest time since a guard of the event last switched (∞ for
    /// none): the restart's 2Δ cap.
    pub(super) spacing: f64,
    /// A jump (resets applied): the state just before it (`x` is the state
    /// after), the guards that start the next step on their surface, and
    /// the accumulation of impacts detected there (guard, its time).
    pub(super) jump: Option<Jump<N>>,
    /// Work lists of the classification (kept with the transition so that
    /// the engine reuses their room event after event): the regular
    /// outcome of each surface that began sliding, and the reset guards of
    /// the group.
    pub(super) fallback: Vec<(usize, Outcome)>,
    pub(super) resets: Vec<usize>,
}

impl<N: Dim> Transition<N>
where
    DefaultAllocator: Allocator<N>,
{
    /// An empty transition whose vectors have the room of the model's
    /// dimension (`x`: any state of it), to be filled by the classification.
    pub(super) fn empty(x: &State<N>) -> Self {
        Transition {
            t: f64::NAN,
            before: Mode::default(),
            after: Mode::default(),
            logged: Vec::new(),
            new_slides: Vec::new(),
            terminal: None,
            x: x.clone(),
            known: false,
            f_known: x.clone(),
            spacing: f64::INFINITY,
            jump: None,
            fallback: Vec::new(),
            resets: Vec::new(),
        }
    }
}

/// What a reset changed beyond the mode (see [`Transition::jump`]).
pub(super) struct Jump<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    pub(super) x_before: State<N>,
    pub(super) on_surface: Vec<usize>,
    /// The fading offsets of non-affine reset guards left on their surface
    /// (their location's uncertainty, as after a crossing).
    pub(super) offsets: Vec<(usize, f64)>,
    pub(super) zeno: Option<(usize, f64)>,
}

impl<M: Model> Engine<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// Classify the group at its restart point (`te`, `buf.x_event`): each
    /// guard's outcome (with the progress rule), then the joint check of
    /// the sliding set. The engine's mode is not touched.
    pub(super) fn classify_group(
        &mut self,
        group: &[Found],
        te: f64,
        offsets: &[(usize, f64)],
    ) -> Result<Transition<M::N>, RunError> {
        let guards = Rc::clone(&self.guards);
        let mut tr = self.fresh_transition(te);
        let lone_switching =
            group.len() == 1 && guards[group[0].guard].kind == GuardKind::Switching && group[0].reason == Reason::Zero;
        // the two side fields of a lone switching guard (in `buf.f_minus`,
        // `buf.f_plus`), for the restart
        let mut side_fields: Option<usize> = None;
        tr.spacing = self.progress.spacing(group.iter().map(|f| f.guard), te);
        self.check_group_sliding_set(group, te, &tr.before)?;
        for f in group {
            let i = f.guard;
            let gk = &guards[i];
            let repeated = self.progress.note(i, te).map_err(|events| RunError::Chattering {
                t: te,
                guard: self.w.id(i),
                name: gk.name.clone(),
                events,
                span: 0.0,
            })?;
            let mode = &mut tr.after;
            match (gk.kind, f.reason) {
                (GuardKind::Reset, Reason::Exit) => {
                    // a closed contact's force changed sign: lift-off
                    mode.set_contact(i, false);
                    mode.set_sgn(i, 1.0);
                    tr.logged.push((i, EventKind::LiftOff));
                }
                (GuardKind::Reset, Reason::Zero) => {
                    let from = mode.raw_side(i);
                    if gk.direction.admits(from, -from) {
                        tr.resets.push(i);
                    } else {
                        mode.set_sgn(i, -from);
                    }
                }
                (_, Reason::Exit) => {
                    let lam = self.exit_multiplier(i, te, &tr.after)?;
                    tr.after.set_sliding(i, false);
                    tr.after.set_sgn(i, sign(if lam.is_finite() { lam } else { 1.0 }));
                    tr.logged.push((i, EventKind::SlideEnd));
                }
                (GuardKind::Switching, Reason::Zero) => {
                    let (regular, outcome) = self.switching_outcome(i, te, &tr.after, repeated)?;
                    if lone_switching {
                        side_fields = Some(i);
                    }
                    match outcome {
                        Outcome::Slide => {
                            tr.after.set_sliding(i, true);
                            tr.new_slides.push(i);
                            tr.fallback.push((i, regular));
                        }
                        Outcome::Cross(s) => {
                            tr.after.set_sgn(i, s);
                            tr.logged.push((i, EventKind::Cross));
                        }
                        // (a repelling surface under Repelling::StayOnSide)
                        Outcome::Graze | Outcome::Repel => tr.logged.push((i, EventKind::Graze)),
                    }
                }
                (GuardKind::Kink, _) => {
                    mode.set_sgn(i, -mode.raw_side(i));
                    tr.logged.push((i, EventKind::Kink));
                }
                (GuardKind::Observer | GuardKind::Terminal, _) => {
                    let from = mode.raw_side(i);
                    mode.set_sgn(i, -from);
                    if gk.direction.admits(from, -from) {
                        if gk.kind == GuardKind::Terminal {
                            tr.terminal = Some(i);
                            tr.logged.push((i, EventKind::Terminal));
                        } else {
                            tr.logged.push((i, EventKind::Observer));
                        }
                    }
                }
            }
        }
        if tr.terminal.is_none() && !tr.resets.is_empty() {
            let resets = std::mem::take(&mut tr.resets);
            return self.jump_transition(te, std::mem::take(&mut tr.before), &resets, tr.spacing, offsets);
        }
        if tr.terminal.is_none() {
            self.resolve_into(&mut tr, &guards, side_fields)?;
        }
        tr.x.copy_from(&self.buf.x_event);
        Ok(tr)
    }

    /// The engine's own transition for an event at `te`, emptied, its modes
    /// the current one (reused: its vectors keep their room).
    fn fresh_transition(&mut self, te: f64) -> Transition<M::N> {
        let mut tr = self.spare.take().unwrap_or_else(|| Transition::empty(&self.buf.x_event));
        tr.t = te;
        tr.before.replace_with(&self.mode);
        tr.after.replace_with(&self.mode);
        tr.logged.clear();
        tr.new_slides.clear();
        tr.fallback.clear();
        tr.resets.clear();
        tr.terminal = None;
        tr.known = false;
        tr.jump = None;
        tr
    }

    /// The sliding set after `group` holds at least the surfaces of
    /// `before` that stay stuck and every set-valued surface reached: its
    /// size is refused here, before the classification evaluates the
    /// growing set's coupled fields.
    fn check_group_sliding_set(&self, group: &[Found], te: f64, before: &Mode) -> Result<(), RunError> {
        let guards = &self.guards;
        let exits = |i: usize| group.iter().any(|f| f.guard == i && f.reason == Reason::Exit);
        let sticks = group.iter().filter(|f| {
            f.reason == Reason::Zero && guards[f.guard].kind == GuardKind::Switching && guards[f.guard].set_valued
        });
        let staying = (0..before.len()).filter(|&i| before.is_sliding_at(i) && !exits(i));
        self.w.check_sliding_set(te, staying.chain(sticks.map(|f| f.guard).filter(|&i| !before.is_sliding_at(i))))
    }

    /// The joint check of the sliding set after the group's outcomes (the
    /// state is `buf.x_event`), and the field already known at the restart
    /// point: the sliding field, or the new side's field of a lone
    /// switching guard `side_fields` (in `buf.f_minus`, `buf.f_plus`).
    fn resolve_into(
        &mut self,
        tr: &mut Transition<M::N>,
        guards: &[Guard],
        side_fields: Option<usize>,
    ) -> Result<(), RunError> {
        // joint check of the sliding set (active set on the multiplier bounds)
        let te = tr.t;
        let (w, x, scratch) = (&*self.w, &mut self.buf.x_event, &mut self.buf.scratch);
        let (lam, sliding) = (&mut self.buf.values, &mut self.buf.indices);
        let mode = &mut tr.after;
        resolve_sliding(w, guards, mode, te, x, &tr.new_slides, &tr.fallback, &mut tr.logged, scratch, lam, sliding)?;
        // (the state did not move since the fields were computed)
        if tr.after.any_sliding() {
            tr.f_known.copy_from(&self.buf.scratch);
            tr.known = true;
        } else if let Some(i) = side_fields {
            tr.f_known.copy_from(if tr.after.raw_side(i) > 0.0 { &self.buf.f_plus } else { &self.buf.f_minus });
            tr.known = true;
        }
        Ok(())
    }

    /// The outcome of a zero of switching surface `i` (in `mode`;
    /// `repeated`: its second event at this instant): the regular outcome
    /// (where the joint check sends a rejected slide) and the outcome (a
    /// set-valued surface slides); the two side fields are left in
    /// `buf.f_minus`, `buf.f_plus`. A repelling
    /// surface is an error under [`Repelling::Error`].
    fn switching_outcome(
        &mut self,
        i: usize,
        te: f64,
        mode: &Mode,
        repeated: bool,
    ) -> Result<(Outcome, Outcome), RunError> {
        let from = mode.raw_side(i);
        let b = &mut self.buf;
        let sides = (&mut b.side_mode, &mut b.f_minus, &mut b.f_plus);
        let (q_minus, q_plus) = two_sided(&*self.w, i, te, &b.x_event, mode, sides, &mut b.scratch)?;
        let regular =
            if repeated { repeated_outcome(q_minus, q_plus) } else { regular_outcome(q_minus, q_plus, Some(from)) };
        let g = &self.guards[i];
        let outcome = if regular == Outcome::Slide || g.set_valued { Outcome::Slide } else { regular };
        if outcome == Outcome::Repel && self.opts.repelling == Repelling::Error {
            return Err(RunError::RepellingSurface { t: te, guard: self.w.id(i), name: g.name.clone() });
        }
        Ok((regular, outcome))
    }

    /// The multiplier of sliding surface `i` where its exit was located
    /// (in `mode`, the sliding set so far); an exit through a repelling
    /// surface is an error under [`Repelling::Error`].
    fn exit_multiplier(&mut self, i: usize, te: f64, mode: &Mode) -> Result<f64, RunError> {
        let k = mode.sliding_count();
        // (i's place in the sliding set)
        let a = if mode.is_sliding_at(i) { (0..i).filter(|&j| mode.is_sliding_at(j)).count() } else { 0 };
        let eval = self.w.sliding_field(te, &self.buf.x_event, mode, &mut self.buf.scratch);
        if let SlideEval::NonFinite { .. } = eval {
            return Err(sliding_error(eval, te, k));
        }
        let sample = &mut self.buf.values;
        self.w.last_sliding(sample);
        sample.resize(2 * k, f64::NAN);
        let lam = sample[a];
        let a_ref = self.samples.lambda_start.get(k + a).copied().unwrap_or(1.0);
        let attract = sample[k + a] / a_ref.abs().max(f64::MIN_POSITIVE);
        let repelling = attract.is_nan() || attract < 1.0 - lam.abs() || eval == SlideEval::Singular;
        if repelling && self.opts.repelling == Repelling::Error {
            return Err(RunError::RepellingSurface { t: te, guard: self.w.id(i), name: self.guards[i].name.clone() });
        }
        Ok(lam)
    }
}

/// The mode at t0: each guard's side; a switching surface exactly at zero
/// is classified (it may start sliding, e.g. a block at rest on a belt), a
/// unilateral contact at rest on its surface closes.
pub(super) fn initial_mode<M: Model>(
    w: &Switched<M>,
    guards: &[Guard],
    mode: &mut Mode,
    t0: f64,
    x: &mut State<M::N>,
    opts: &Options,
    events: &mut Vec<Event>,
) -> Result<(), RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    // every mode of the run is a copy of this one: it knows where
    // sliding is sticking (event names, `Mode::is_stuck`)
    mode.mark_set_valued(guards);
    let before = mode.clone();
    let decided = decide_mode(w, guards, mode, t0, x, opts)?;
    for (guard, kind) in decided.logged {
        if kind == EventKind::SlideBegin || kind == EventKind::ContactBegin {
            // a motion that starts on a surface comes from neither side:
            // logged from its slipping side (+) into sliding
            let mut from = before.clone();
            from.set_sliding(guard, false);
            from.set_contact(guard, false);
            events.push(Event::record(t0, guard, kind, (&from, mode), x.as_slice(), opts));
        }
    }
    Ok(())
}

/// What [`decide_mode`] found: the guards exactly on their surface, and
/// the surfaces that began sliding or contacts that closed.
pub(super) struct Decided {
    pub(super) zeros: Vec<usize>,
    pub(super) logged: Vec<(usize, EventKind)>,
}

/// Decide every guard's side at `(t, x)` from scratch, as at t0: the side
/// of its value; a switching surface at zero by the two-sided test (it may
/// slide; a set-valued one sticks), a unilateral contact at zero with no
/// normal velocity closed where its force presses, any other guard at zero
/// by the direction it moves in. `mode` comes in with no surface sliding
/// and no contact closed (its memory set); `x` may be projected onto the
/// sliding surfaces and closed contacts.
pub(super) fn decide_mode<M: Model>(
    w: &Switched<M>,
    guards: &[Guard],
    mode: &mut Mode,
    t: f64,
    x: &mut State<M::N>,
    opts: &Options,
) -> Result<Decided, RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    let mut zero = Vec::new();
    for (i, g) in guards.iter().enumerate() {
        let h = w.guard(i, t, x, mode);
        if !h.is_finite() {
            return Err(RunError::NonFiniteGuard { t, guard: w.id(i), name: g.name.clone() });
        }
        if h == 0.0 || affine_contact_at_rounding(g, x.as_slice(), h) {
            zero.push(i);
        } else {
            mode.set_sgn(i, sign(h));
        }
    }
    if opts.semantics == Semantics::Exact {
        // every set-valued surface at zero starts stuck: a coupled set too
        // large to hold is refused before any of its fields is evaluated
        let sticks = zero.iter().copied().filter(|&i| guards[i].kind == GuardKind::Switching && guards[i].set_valued);
        w.check_sliding_set(t, sticks)?;
    }
    let mut tmp = State::<M::N>::zeros_generic(w.dim(), U1);
    let (mut side_mode, mut f_minus, mut f_plus) = (Mode::default(), tmp.clone(), tmp.clone());
    let mut new_slides = Vec::new();
    let mut fallback = Vec::new();
    let mut logged = Vec::new();
    for &i in &zero {
        let g = &guards[i];
        if g.kind == GuardKind::Switching && opts.semantics == Semantics::Exact {
            let sides = (&mut side_mode, &mut f_minus, &mut f_plus);
            let (q_minus, q_plus) = two_sided(w, i, t, x, mode, sides, &mut tmp)?;
            let regular = regular_outcome(q_minus, q_plus, None);
            match regular {
                Outcome::Slide => {
                    mode.set_sliding(i, true);
                    new_slides.push(i);
                    fallback.push((i, regular));
                }
                _ if g.set_valued => {
                    mode.set_sliding(i, true);
                    new_slides.push(i);
                    fallback.push((i, regular));
                }
                Outcome::Cross(s) => mode.set_sgn(i, s),
                Outcome::Graze => mode.set_sgn(i, 1.0),
                Outcome::Repel => match opts.repelling {
                    Repelling::Error => {
                        return Err(RunError::RepellingSurface { t, guard: w.id(i), name: g.name.clone() });
                    }
                    Repelling::StayOnSide => mode.set_sgn(i, 1.0),
                },
            }
        } else if close_contact(w, g, i, t, x, mode, &mut tmp)? {
            logged.push((i, EventKind::ContactBegin));
        } else {
            // side from the direction the guard moves in
            let mut f = tmp.clone();
            w.rhs(t, x, mode, &mut f);
            if let Some(component) = f.iter().position(|v| !v.is_finite()) {
                return Err(RunError::NonFiniteDerivative { t, component });
            }
            let r = w.rate(i, t, x, &f, mode, &mut tmp);
            if !r.is_finite() {
                return Err(RunError::NonFiniteGuard { t, guard: w.id(i), name: g.name.clone() });
            }
            mode.set_sgn(i, sign(r));
        }
    }
    let (mut lam, mut sliding) = (Vec::new(), Vec::new());
    resolve_sliding(w, guards, mode, t, x, &new_slides, &fallback, &mut logged, &mut tmp, &mut lam, &mut sliding)?;
    Ok(Decided { zeros: zero, logged })
}

/// Whether the affine gap `h` of unilateral contact `g` at `x` is zero to
/// the rounding of its evaluation: `|h| ≤ 4ε·Σ|c_j x_j|` over its gradient
/// `c`. The projection onto a gap of several components (two bodies'
/// positions) leaves a value of that size instead of an exact zero, which
/// on either side would keep a plastic impact's contact open (and on the
/// wrong side, let the next impact through).
fn affine_contact_at_rounding(g: &Guard, x: &[f64], h: f64) -> bool {
    if g.kind != GuardKind::Reset || g.contact.is_none() {
        return false;
    }
    let Some(grad) = g.gradient.as_ref() else { return false };
    let scale: f64 = grad.iter().map(|&(j, c)| (c * x[j]).abs()).sum();
    h.abs() <= 4.0 * f64::EPSILON * scale
}

/// A unilateral contact (reset guard `i`, `g`) on its surface at `(t, x)`
/// closes when its normal velocity is zero to rounding (then set exactly
/// to zero) and its force presses (`λ ≥ 0`): the contact is set in `mode`
/// and its side is the gap's (`+`). False, and nothing changed, otherwise.
fn close_contact<M: Model>(
    w: &Switched<M>,
    g: &Guard,
    i: usize,
    t: f64,
    x: &mut State<M::N>,
    mode: &mut Mode,
    tmp: &mut State<M::N>,
) -> Result<bool, RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    let Some(c) = (if g.kind == GuardKind::Reset { g.contact.as_ref() } else { None }) else {
        return Ok(false);
    };
    if !c.at_rest(x.as_slice()) {
        return Ok(false);
    }
    let mut xc = x.clone();
    c.close(xc.as_mut_slice());
    w.free_field(t, &xc, mode, tmp);
    if let Some(component) = tmp.iter().position(|v| !v.is_finite()) {
        return Err(RunError::NonFiniteDerivative { t, component });
    }
    if c.multiplier(tmp.as_slice()) < 0.0 {
        return Ok(false);
    }
    x.copy_from(&xc);
    mode.set_contact(i, true);
    mode.set_sgn(i, 1.0);
    Ok(true)
}

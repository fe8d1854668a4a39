//! The event engine: drives the integrator one accepted step at a time,
//! detects guard zeros on the dense output, classifies them (Filippov) and
//! restarts in the new mode.
//!
//! Per accepted step `[t_a, t_b]`:
//!
//! 1. **Detect.** Every watched guard is evaluated at `t_b`. A guard is
//!    *examined* inside the step when it changed sign, or when it was moving
//!    toward its surface at `t_a` and a cubic Hermite model of it (from its
//!    values and rates at both ends, which cost nothing) comes within half
//!    of the smaller end value of the surface. With DP5 and RK4, whose dense
//!    output is free, every guard moving toward its surface at `t_a` is
//!    examined. An affine guard is examined exactly: its composition with the
//!    dense polynomial is a polynomial whose real roots are all isolated
//!    ([`crate::locate::GuardPoly`]). Any other guard is sampled at 8
//!    points, and a dip between samples is followed by a golden-section
//!    search. While a surface slides, its guard is replaced by the exit
//!    condition `1 − |λ| ≥ 0` on its multiplier, checked at step ends.
//! 2. **Locate.** The earliest zero is bracketed to 4 ulp of t; guards
//!    whose zeros fall inside that bracket are handled at the same instant.
//! 3. **Classify** switching surfaces from the two side fields' rates
//!    `ḣ± = ∇h·f±` at the event: same sign → cross; both toward the
//!    surface → slide; set-valued law → stick if the multiplier is within
//!    its bound; both away → repelling (error by default); the old side's
//!    field pointing back → a graze, mode kept. The sliding set is then
//!    checked jointly (active set): a surface whose multiplier leaves
//!    [−1, 1] slips to the side of its sign.
//! 4. **Restart** at the event, on the correct side: the first point past
//!    the zero for a change of mode, the last point before it for a graze;
//!    a newly sliding affine surface gets the state projected onto it. The
//!    step-size proposal is kept.

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::error::Error;
use crate::event_log::{Event, EventKind};
use crate::guard::{Guard, GuardKind};
use crate::integrator::Integrator;
use crate::locate::{GuardPoly, bracket, sampled_descent};
use crate::method::{Method, Scheme};
use crate::model::{Mode, Model, State};
use crate::options::{CHATTER_WINDOW, Options, Repelling, Switching};
use crate::solution::{Incomplete, Solution};
use crate::solve::{SolveResult, check_span};
use crate::switched::Switched;

/// Why a guard is in an event group.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Reason {
    /// The guard itself changed sign.
    Zero,
    /// A sliding surface's multiplier reached its bound.
    Exit,
}

/// A located zero: the bracket `[before, after]` and what it is.
#[derive(Debug, Clone, Copy)]
struct Found {
    guard: usize,
    reason: Reason,
    before: f64,
    after: f64,
}

/// Outcome of the two-sided test at a switching surface.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Outcome {
    Slide,
    Cross(f64),
    Graze,
    Repel,
}

fn sign(v: f64) -> f64 {
    if v < 0.0 { -1.0 } else { 1.0 }
}

/// The two-sided test on the regular (slipping) side fields.
fn regular_outcome(q_minus: f64, q_plus: f64, from: Option<f64>) -> Outcome {
    if q_minus > 0.0 && q_plus < 0.0 {
        return Outcome::Slide;
    }
    if q_minus >= 0.0 && q_plus >= 0.0 && (q_minus > 0.0 || q_plus > 0.0) {
        return arrive(1.0, from);
    }
    if q_minus <= 0.0 && q_plus <= 0.0 && (q_minus < 0.0 || q_plus < 0.0) {
        return arrive(-1.0, from);
    }
    if q_minus == 0.0 && q_plus == 0.0 {
        return Outcome::Graze;
    }
    // both away from the surface
    match from {
        // reached tangentially and the old side's field turns back: a touch
        Some(_) => Outcome::Graze,
        None => Outcome::Repel,
    }
}

fn arrive(side: f64, from: Option<f64>) -> Outcome {
    match from {
        Some(s) if s == side => Outcome::Graze,
        _ => Outcome::Cross(side),
    }
}

/// Cubic Hermite on [0, 1] from values and θ-derivatives at both ends:
/// its minimum (at an end or a stationary point inside).
fn hermite_min(g0: f64, d0: f64, g1: f64, d1: f64) -> f64 {
    // H(θ) = g0 + d0 θ + a θ² + b θ³
    let a = 3.0 * (g1 - g0) - 2.0 * d0 - d1;
    let b = 2.0 * (g0 - g1) + d0 + d1;
    let h = |t: f64| g0 + t * (d0 + t * (a + t * b));
    let mut m = g0.min(g1);
    // H′ = d0 + 2a θ + 3b θ²
    let (qa, qb, qc) = (3.0 * b, 2.0 * a, d0);
    let mut consider = |t: f64| {
        if t > 0.0 && t < 1.0 {
            m = m.min(h(t));
        }
    };
    if qa.abs() < 1e-300 {
        if qb != 0.0 {
            consider(-qc / qb);
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let s = disc.sqrt();
            consider((-qb + s) / (2.0 * qa));
            consider((-qb - s) / (2.0 * qa));
        }
    }
    m
}

/// Everything the engine keeps between steps.
struct EngineState<'g> {
    guards: &'g [Guard],
    /// Guards that produce events in this run (all in exact runs; terminal
    /// and observer guards only in regularized and naive runs).
    watched: Vec<usize>,
    mode: Mode,
    /// Guard values at the start of the current step.
    h_start: Vec<f64>,
    /// Multipliers of the sliding surfaces at the start of the step.
    lambda_start: Vec<f64>,
    /// Recent event times for the chattering guard.
    recent: std::collections::VecDeque<f64>,
}

impl EngineState<'_> {
    fn sliding(&self) -> Vec<usize> {
        (0..self.mode.len()).filter(|&i| self.mode.is_sliding(i)).collect()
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
    let fail = |error: Error, solution: Solution<M::N>| Err(Box::new(Incomplete { error, solution }));
    let n = model.dim().value();
    if sol.names.len() != n {
        let got = sol.names.len();
        return fail(Error::DimensionMismatch { what: "state names", expected: n, got }, sol);
    }
    let grid = opts.grid.as_deref();
    if let Err(e) = check_span(t_span, grid).and_then(|_| opts.check_steps()) {
        return fail(e, sol);
    }
    if x0.len() != n {
        return fail(Error::DimensionMismatch { what: "initial state", expected: n, got: x0.len() }, sol);
    }
    let guards = model.guards();
    sol.guard_names = guards.iter().map(|g| g.name.clone()).collect();
    if let Err(e) = validate_guards(&guards, n) {
        return fail(e, sol);
    }
    let (t0, t_end) = t_span;
    if let Some((component, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return fail(Error::NonFiniteInitialState { component, value }, sol);
    }
    if guards.is_empty() {
        return run_smooth::<M, S>(model, t_span, x0, opts, sol);
    }
    let wrapper = Switched::new(&model, &guards, opts.switching);
    let watched: Vec<usize> = (0..guards.len())
        .filter(|&i| {
            opts.switching == Switching::Exact || matches!(guards[i].kind, GuardKind::Terminal | GuardKind::Observer)
        })
        .collect();

    let mut st = EngineState {
        guards: &guards,
        watched,
        mode: Mode::from_signs(vec![1.0; guards.len()]),
        h_start: vec![0.0; guards.len()],
        lambda_start: Vec::new(),
        recent: std::collections::VecDeque::with_capacity(CHATTER_WINDOW + 1),
    };

    // Initial mode: the side of each guard; a switching surface exactly at
    // zero is classified at t0 like an event (it may start sliding).
    let mut x_start = x0.clone();
    let mut start_events = Vec::new();
    if let Err(e) = initial_mode(&wrapper, &mut st, t0, &mut x_start, opts, &mut start_events) {
        sol.stats.rhs_evals = wrapper.model_evals();
        return fail(e, sol);
    }
    let init_evals = wrapper.model_evals();

    let mut integ = match Integrator::<_, S>::new(&wrapper, st.mode.clone(), t0, x_start.clone(), opts) {
        Ok(i) => i,
        Err(e) => return fail(e, sol),
    };
    let finish =
        |sol: &mut Solution<M::N>, integ: &Integrator<&Switched<'_, M>, S>, event_evals: usize, guard_evals: usize| {
            let s = integ.stats();
            sol.stats.steps = s.steps;
            sol.stats.rejected = s.rejected;
            sol.stats.dense_evals = s.dense_evals;
            sol.stats.jacobians = s.jacobians;
            sol.stats.factorizations = s.factorizations;
            sol.stats.rhs_evals = wrapper.model_evals();
            sol.stats.event_evals = event_evals;
            sol.stats.guard_evals = guard_evals;
            sol.stats.events = sol.events.len();
        };
    // model evaluations spent classifying at t0 count as event work
    let mut event_evals = init_evals;
    let mut guard_evals = 0usize;

    for e in start_events {
        sol.events.push(e);
    }
    if let Err(e) = refresh_start(&wrapper, &mut st, t0, &x_start, &mut guard_evals) {
        finish(&mut sol, &integ, event_evals, guard_evals);
        return fail(e, sol);
    }

    let mut next = record_start(&mut sol, grid, t0, &x_start);

    let cheap_dense = S::METHOD != Method::Dop853;
    // Step proposal after the first step in each mode seen so far, and the
    // mode whose first step is pending: after an event into a mode seen
    // before, the step the controller proposed there last time; into a new
    // mode, the smaller of the kept proposal and Hairer's starting step for
    // the new field. Keeping the
    // pre-event step blindly costs rejected steps after a stick phase (its
    // field is constant, so the step grows far beyond what slip allows).
    let mut step_memory: std::collections::HashMap<String, f64> = std::collections::HashMap::new();
    let mut pending_memory: Option<String> = None;
    let mut scratch = State::<M::N>::zeros_generic(model.dim(), U1);
    let mut x_event = scratch.clone();
    let mut lambda_end = Vec::new();

    while integ.t() < t_end {
        if let Err(e) = integ.step(t_end) {
            finish(&mut sol, &integ, event_evals, guard_evals);
            return fail(e, sol);
        }
        let (ta, tb) = (integ.t_prev(), integ.t());
        if let Some(label) = pending_memory.take() {
            // what the controller proposes after the first step in this mode:
            // it learns, visit by visit, the step this mode starts with
            step_memory.insert(label, integ.proposed_step());
        }
        if st.watched.is_empty() {
            record_step(&mut sol, &mut integ, grid, &mut next, tb);
            continue;
        }

        // 1. Detect.
        let mut found: Vec<Found> = Vec::new();
        let hstep = tb - ta;
        for wi in 0..st.watched.len() {
            let i = st.watched[wi];
            if st.mode.is_sliding(i) {
                continue;
            }
            let side = st.mode.sgn(i);
            let hb = wrapper.guard(i, tb, integ.x(), &st.mode);
            guard_evals += 1;
            if !hb.is_finite() {
                finish(&mut sol, &integ, event_evals, guard_evals);
                return fail(Error::NonFiniteGuard { t: tb, guard: i, name: guards[i].name.clone() }, sol);
            }
            let ga = side * st.h_start[i];
            let gb = side * hb;
            let rate_a = side * wrapper.rate(i, ta, integ.x_prev(), integ.derivative_prev(), &st.mode, &mut scratch);
            let examine = gb < 0.0
                || (rate_a < 0.0 && {
                    cheap_dense || {
                        let rate_b = side * wrapper.rate(i, tb, integ.x(), integ.derivative(), &st.mode, &mut scratch);
                        hermite_min(ga, hstep * rate_a, gb, hstep * rate_b) < 0.5 * ga.min(gb)
                    }
                });
            if !examine {
                continue;
            }
            integ.ensure_dense();
            let dense = integ.dense_ref();
            let x_end = integ.x();
            // side·h along the step's interpolant
            let mut g_at = |t: f64| {
                if t == tb {
                    x_event.copy_from(x_end);
                } else {
                    dense.eval_into(t, &mut x_event);
                }
                side * wrapper.guard(i, t, &x_event, &st.mode)
            };
            let descent = if let Some(grad) = &guards[i].gradient {
                // affine: side·h(θ) is a polynomial; its first descent is exact
                let r: Vec<f64> = dense
                    .coefficients()
                    .iter()
                    .map(|c| side * grad.iter().map(|&(j, cj)| cj * c[j]).sum::<f64>())
                    .collect();
                let p = GuardPoly::from_nested(&r, ga - r[0]);
                p.first_descent().map(|(a, b)| {
                    let g = |t: f64| p.eval((t - ta) / hstep);
                    let lo = ta + a * hstep;
                    let hi = if b == 1.0 { tb } else { ta + b * hstep };
                    let (lo, hi) = widen(lo, hi, ta, tb, &g);
                    let br = bracket(lo, g(lo), hi, g(hi), g);
                    (br.before, br.after)
                })
            } else {
                let (piece, evals) = sampled_descent(ta, tb, ga, gb, &mut g_at);
                guard_evals += evals;
                piece.map(|(lo, hi)| {
                    let (glo, ghi) = (g_at(lo), g_at(hi));
                    let br = bracket(lo, glo, hi, ghi, &mut g_at);
                    guard_evals += br.evals + 2;
                    (br.before, br.after)
                })
            };
            if let Some((before, after)) = descent {
                found.push(Found { guard: i, reason: Reason::Zero, before, after });
            }
        }
        // exits from sliding: multipliers at the step end
        let sliding = st.sliding();
        if !sliding.is_empty() {
            if !wrapper.cached_lambda(tb, integ.x(), &mut lambda_end) {
                let before = wrapper.model_evals();
                wrapper.sliding_field(tb, integ.x(), &st.mode, &mut scratch);
                wrapper.cached_lambda(tb, integ.x(), &mut lambda_end);
                event_evals += wrapper.model_evals() - before;
            }
            // The multipliers along the step, sampled on the interpolant and
            // refined where they move: a sliding state can be trivial (a
            // stuck block does not move) while its multiplier follows a
            // time-dependent load, so the step size says nothing about it.
            integ.ensure_dense();
            let dense = integ.dense_ref();
            let before_evals = wrapper.model_evals();
            let x_end = integ.x();
            let mut lam_at = |t: f64, out: &mut Vec<f64>| {
                if t == tb {
                    x_event.copy_from(x_end);
                } else {
                    dense.eval_into(t, &mut x_event);
                }
                if !wrapper.cached_lambda(t, &x_event, out) {
                    wrapper.sliding_field(t, &x_event, &st.mode, &mut scratch);
                    wrapper.cached_lambda(t, &x_event, out);
                }
            };
            let exit = exit_along_step(ta, tb, &st.lambda_start, &lambda_end, &mut lam_at);
            if let Some((lo, hi, surfaces)) = exit.first {
                for a in surfaces {
                    let mut lam = Vec::new();
                    let mut g = |t: f64| {
                        lam_at(t, &mut lam);
                        1.0 - lam[a].abs()
                    };
                    let (glo, ghi) = (g(lo).max(0.0), g(hi));
                    let br = bracket(lo, glo, hi, ghi, &mut g);
                    found.push(Found { guard: sliding[a], reason: Reason::Exit, before: br.before, after: br.after });
                }
            }
            event_evals += wrapper.model_evals() - before_evals;
            // keep the multipliers resolved: at most ~0.5 of change per step
            if exit.variation > 0.0 {
                let h_cap = (tb - ta) * 0.5 / exit.variation;
                if h_cap < integ.proposed_step() {
                    integ.set_proposed_step(h_cap);
                }
            }
        }

        if found.is_empty() {
            record_step(&mut sol, &mut integ, grid, &mut next, tb);
            if let Err(e) = refresh_start(&wrapper, &mut st, tb, integ.x(), &mut guard_evals) {
                finish(&mut sol, &integ, event_evals, guard_evals);
                return fail(e, sol);
            }
            if !sliding.is_empty() {
                st.lambda_start.clone_from(&lambda_end);
            }
            continue;
        }

        // 2. The earliest zero, and every zero inside its bracket.
        found.sort_by(|a, b| a.after.total_cmp(&b.after));
        let first = found[0];
        let tie = first.after + 4.0 * f64::EPSILON * first.after.abs().max(1.0);
        let group: Vec<Found> = found.iter().copied().filter(|f| f.before <= tie).collect();
        let lone_switching =
            group.len() == 1 && guards[first.guard].kind == GuardKind::Switching && first.reason == Reason::Zero;

        integ.ensure_dense();
        let te = first.after;
        if te == tb {
            x_event.copy_from(integ.x());
        } else {
            integ.dense_ref().eval_into(te, &mut x_event);
        }
        // grid output up to the event from the old mode's step
        if let Some(g) = grid {
            let dense = integ.dense_ref();
            while next < g.len() && g[next] <= te {
                sol.push(g[next], dense.eval(g[next]));
                next += 1;
            }
        }
        sol.push_dense(integ.dense_ref());

        // 3. Classify and update the mode.
        let evals_before = wrapper.model_evals();
        let mode_before = st.mode.label();
        let mut logged: Vec<(usize, EventKind)> = Vec::new();
        let mut new_slides: Vec<usize> = Vec::new();
        let mut fallback: Vec<(usize, Outcome)> = Vec::new();
        let mut terminal = None;
        // the two side fields of a lone switching guard, for the restart
        let mut side_fields: Option<(usize, [State<M::N>; 2])> = None;
        let mut graze_restart = false;
        for f in &group {
            let i = f.guard;
            let gk = &guards[i];
            match (gk.kind, f.reason) {
                (_, Reason::Exit) => {
                    let sl = st.sliding();
                    let a = sl.iter().position(|&j| j == i).unwrap_or(0);
                    let mut lam = Vec::new();
                    wrapper.sliding_field(te, &x_event, &st.mode, &mut scratch);
                    wrapper.cached_lambda(te, &x_event, &mut lam);
                    st.mode.set_sliding(i, false);
                    st.mode.set_sgn(i, sign(lam.get(a).copied().unwrap_or(1.0)));
                    logged.push((i, EventKind::SlideEnd));
                }
                (GuardKind::Switching, Reason::Zero) => {
                    let from = st.mode.sgn(i);
                    let (regular, fields) = two_sided(&wrapper, i, te, &x_event, &st.mode, &mut scratch, Some(from));
                    if lone_switching {
                        side_fields = Some((i, fields));
                    }
                    let outcome = if regular == Outcome::Slide || gk.set_valued { Outcome::Slide } else { regular };
                    match outcome {
                        Outcome::Slide => {
                            st.mode.set_sliding(i, true);
                            new_slides.push(i);
                            fallback.push((i, regular));
                        }
                        Outcome::Cross(s) => {
                            st.mode.set_sgn(i, s);
                            logged.push((i, EventKind::Cross));
                        }
                        Outcome::Graze => {
                            logged.push((i, EventKind::Graze));
                            graze_restart = lone_switching;
                        }
                        Outcome::Repel => match opts.repelling {
                            Repelling::Error => {
                                finish(&mut sol, &integ, event_evals, guard_evals);
                                return fail(Error::RepellingSurface { t: te, guard: i, name: gk.name.clone() }, sol);
                            }
                            Repelling::StayOnSide => {
                                logged.push((i, EventKind::Graze));
                                graze_restart = lone_switching;
                            }
                        },
                    }
                }
                (GuardKind::Kink, _) => {
                    st.mode.set_sgn(i, -st.mode.sgn(i));
                    logged.push((i, EventKind::Kink));
                }
                (GuardKind::Observer, _) | (GuardKind::Terminal, _) => {
                    let from = st.mode.sgn(i);
                    st.mode.set_sgn(i, -from);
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
        let te = if graze_restart {
            // stay on the old side: restart from the last point before the zero
            let tb4 = first.before;
            integ.dense_ref().eval_into(tb4, &mut x_event);
            tb4
        } else {
            te
        };
        // joint check of the sliding set (active set on the multiplier bounds)
        if let Err(e) =
            resolve_sliding(&wrapper, &mut st, te, &mut x_event, &new_slides, &fallback, &mut logged, &mut scratch)
        {
            finish(&mut sol, &integ, event_evals, guard_evals);
            return fail(e, sol);
        }
        let mode_after = st.mode.label();

        // 4. Restart, with the derivative already computed where there is
        // one: the sliding field of the joint check, or the new side's field
        // of a lone crossing (not after a graze: the state moved back).
        let known = if !st.sliding().is_empty() {
            Some(&scratch)
        } else {
            match &side_fields {
                Some((i, fields)) if !graze_restart => Some(&fields[usize::from(st.mode.sgn(*i) > 0.0)]),
                _ => None,
            }
        };
        let restart = match known {
            Some(f) => integ.restart_with_derivative(te, &x_event, st.mode.clone(), f),
            None => integ.restart(te, &x_event, st.mode.clone()),
        };
        if let Err(e) = restart {
            finish(&mut sol, &integ, event_evals, guard_evals);
            return fail(e, sol);
        }
        if mode_after != mode_before {
            let h = match step_memory.get(&mode_after) {
                Some(&h) => h,
                None => integ.proposed_step().min(integ.estimate_initial_step()),
            };
            integ.set_proposed_step(h);
            pending_memory = Some(mode_after.clone());
        }
        event_evals += wrapper.model_evals() - evals_before;
        if let Err(e) = refresh_start(&wrapper, &mut st, te, &x_event, &mut guard_evals) {
            finish(&mut sol, &integ, event_evals, guard_evals);
            return fail(e, sol);
        }
        if !st.sliding().is_empty() {
            wrapper.cached_lambda(te, &x_event, &mut st.lambda_start);
        }
        if grid.is_none() {
            sol.push(te, x_event.clone());
        }
        for (guard, kind) in logged {
            sol.log_event(te, guard, kind, &mode_before, &mode_after, x_event.as_slice(), opts);
        }

        // Safeguards.
        let count = sol.events.len();
        if count > opts.max_events {
            finish(&mut sol, &integ, event_evals, guard_evals);
            return fail(Error::TooManyEvents { t: te, max_events: opts.max_events }, sol);
        }
        st.recent.push_back(te);
        if st.recent.len() > CHATTER_WINDOW {
            st.recent.pop_front();
            let span = te - st.recent[0];
            if span <= opts.chatter_span * te.abs().max(1.0) {
                finish(&mut sol, &integ, event_evals, guard_evals);
                return fail(Error::Chattering { t: te, events: CHATTER_WINDOW, span }, sol);
            }
        }
        if let Some(i) = terminal {
            sol.terminated = Some((te, i));
            break;
        }
    }
    finish(&mut sol, &integ, event_evals, guard_evals);
    Ok(sol)
}

/// Where the sliding multipliers first reach a bound inside a step.
struct ExitScan {
    /// The first sample interval `(lo, hi)` on which a multiplier leaves
    /// `[−1, 1]`, and every surface (index in the sliding list) that does.
    first: Option<(f64, f64, Vec<usize>)>,
    /// Largest change of any multiplier over the step (for the step cap).
    variation: f64,
}

/// Sample the multipliers along the step: the midpoint first, then, where
/// a midpoint departs from the straight line between its neighbours by more
/// than 0.02 (the multiplier bends), both halves again, down to 1/64 of the
/// step. A multiplier that is linear in time (a block stuck under a steadily
/// growing spring force) costs one sample per step. Returns the first
/// interval on which a multiplier leaves `[−1, 1]`.
fn exit_along_step(
    ta: f64,
    tb: f64,
    start: &[f64],
    end: &[f64],
    lam_at: &mut impl FnMut(f64, &mut Vec<f64>),
) -> ExitScan {
    const BEND: f64 = 0.02;
    const MAX_DEPTH: usize = 6;
    let k = end.len();
    let start = if start.len() == k { start.to_vec() } else { end.to_vec() };
    let mut pts: Vec<(f64, Vec<f64>)> = vec![(ta, start)];
    // Pushes the samples strictly inside (lo, hi), depth-first and left to
    // right, so `pts` stays in time order.
    fn refine(
        lo: &(f64, Vec<f64>),
        hi: &(f64, Vec<f64>),
        depth: usize,
        pts: &mut Vec<(f64, Vec<f64>)>,
        lam_at: &mut impl FnMut(f64, &mut Vec<f64>),
    ) {
        let tm = 0.5 * (lo.0 + hi.0);
        let mut lm = Vec::new();
        lam_at(tm, &mut lm);
        let bend =
            lm.iter().zip(lo.1.iter().zip(&hi.1)).map(|(m, (l, h))| (m - 0.5 * (l + h)).abs()).fold(0.0, f64::max);
        let mid = (tm, lm);
        if bend > BEND && depth < MAX_DEPTH {
            refine(lo, &mid, depth + 1, pts, lam_at);
            pts.push(mid.clone());
            refine(&mid, hi, depth + 1, pts, lam_at);
        } else {
            pts.push(mid);
        }
    }
    let hi = (tb, end.to_vec());
    let lo = pts[0].clone();
    refine(&lo, &hi, 0, &mut pts, lam_at);
    pts.push(hi);
    let mut variation: f64 = 0.0;
    for a in 0..k {
        let (lo, hi) =
            pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1[a]), hi.max(p.1[a])));
        variation = variation.max(hi - lo);
    }
    for w in pts.windows(2) {
        let out: Vec<usize> = (0..k).filter(|&a| 1.0 - w[1].1[a].abs() < 0.0).collect();
        if !out.is_empty() {
            return ExitScan { first: Some((w[0].0, w[1].0, out)), variation };
        }
    }
    ExitScan { first: None, variation }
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
        Err(error) => return Err(Box::new(Incomplete { error, solution: sol })),
    };
    let mut next = record_start(&mut sol, grid, t0, integ.x());
    while integ.t() < t_end {
        if let Err(error) = integ.step(t_end) {
            sol.stats = integ.stats();
            return Err(Box::new(Incomplete { error, solution: sol }));
        }
        let tb = integ.t();
        record_step(&mut sol, &mut integ, grid, &mut next, tb);
    }
    sol.stats = integ.stats();
    Ok(sol)
}

/// Widen `[lo, hi]` inside `[ta, tb]` until `g(lo) ≥ 0 > g(hi)`.
fn widen(mut lo: f64, mut hi: f64, ta: f64, tb: f64, g: &impl Fn(f64) -> f64) -> (f64, f64) {
    for _ in 0..60 {
        let ok_lo = g(lo) >= 0.0;
        let ok_hi = g(hi) < 0.0;
        if ok_lo && ok_hi {
            break;
        }
        if !ok_lo {
            lo = ta + 0.5 * (lo - ta);
            if lo - ta < 1e-300 {
                lo = ta;
            }
        }
        if !ok_hi {
            hi = tb - 0.5 * (tb - hi);
            if tb - hi < 1e-300 {
                hi = tb;
            }
        }
    }
    (lo, hi)
}

/// Output at t0: every grid point at t0, or the initial point. Returns the
/// index of the next grid point to fill.
fn record_start<N: Dim>(sol: &mut Solution<N>, grid: Option<&[f64]>, t0: f64, x0: &State<N>) -> usize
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

/// Output of a step without events.
fn record_step<M: Model, S: Scheme<M::N>>(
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
            while *next < g.len() && g[*next] <= tb {
                let tg = g[*next];
                // the step end is known exactly; everything else from the interpolant
                let xg = if tg == tb { integ.x().clone() } else { dense.eval(tg) };
                sol.push(tg, xg);
                *next += 1;
            }
        }
        sol.push_dense(integ.dense_ref());
    }
    if grid.is_none() {
        sol.push(tb, integ.x().clone());
    }
}

/// Check the guard declarations against the model.
fn validate_guards(guards: &[Guard], n: usize) -> Result<(), Error> {
    for (i, g) in guards.iter().enumerate() {
        if let Some(grad) = &g.gradient {
            if grad.iter().any(|&(j, _)| j >= n) {
                return Err(Error::InvalidGuard {
                    guard: i,
                    name: g.name.clone(),
                    reason: "gradient index out of range",
                });
            }
            if grad.iter().any(|&(_, c)| !c.is_finite()) || grad.iter().all(|&(_, c)| c == 0.0) {
                return Err(Error::InvalidGuard {
                    guard: i,
                    name: g.name.clone(),
                    reason: "gradient not finite or zero",
                });
            }
        }
    }
    Ok(())
}

/// Guard values at a new step start (every guard, sliding ones included,
/// so that a later exit knows where the surface is).
fn refresh_start<M: Model>(
    w: &Switched<'_, M>,
    st: &mut EngineState<'_>,
    t: f64,
    x: &State<M::N>,
    guard_evals: &mut usize,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<M::N>,
{
    for &i in &st.watched {
        let h = w.guard(i, t, x, &st.mode);
        *guard_evals += 1;
        if !h.is_finite() {
            return Err(Error::NonFiniteGuard { t, guard: i, name: st.guards[i].name.clone() });
        }
        st.h_start[i] = h;
    }
    Ok(())
}

/// Fields on both sides of surface `i` at `(t, x)` (other surfaces as in
/// `mode`) and the regular outcome from their rates. The fields `[f−, f+]`
/// come back too: one of them is the restart derivative after a crossing.
fn two_sided<M: Model>(
    w: &Switched<'_, M>,
    i: usize,
    t: f64,
    x: &State<M::N>,
    mode: &Mode,
    tmp: &mut State<M::N>,
    from: Option<f64>,
) -> (Outcome, [State<M::N>; 2])
where
    DefaultAllocator: Allocator<M::N>,
{
    let mut m = mode.clone();
    m.set_sliding(i, false);
    let mut f_minus = tmp.clone();
    let mut f_plus = tmp.clone();
    m.set_sgn(i, -1.0);
    w.rhs(t, x, &m, &mut f_minus);
    let q_minus = w.rate(i, t, x, &f_minus, &m, tmp);
    m.set_sgn(i, 1.0);
    w.rhs(t, x, &m, &mut f_plus);
    let q_plus = w.rate(i, t, x, &f_plus, &m, tmp);
    (regular_outcome(q_minus, q_plus, from), [f_minus, f_plus])
}

/// Joint check of all sliding surfaces at `(t, x)`: solve for the
/// multipliers; a surface whose multiplier leaves [−1, 1] slips to the side
/// of its sign (the largest violation first, then solve again). Newly
/// sliding affine surfaces get the state projected onto them. When sliding
/// remains, `tmp` holds the sliding field at the final `(t, x)`.
#[allow(clippy::too_many_arguments)]
fn resolve_sliding<M: Model>(
    w: &Switched<'_, M>,
    st: &mut EngineState<'_>,
    t: f64,
    x: &mut State<M::N>,
    new_slides: &[usize],
    fallback: &[(usize, Outcome)],
    logged: &mut Vec<(usize, EventKind)>,
    tmp: &mut State<M::N>,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<M::N>,
{
    for &i in new_slides {
        if let Some(grad) = &st.guards[i].gradient {
            let h = w.guard(i, t, x, &st.mode);
            let norm2: f64 = grad.iter().map(|&(_, c)| c * c).sum();
            for &(j, c) in grad {
                x[j] -= h * c / norm2;
            }
        }
    }
    let mut lam = Vec::new();
    let mut f = tmp.clone();
    loop {
        let sliding = st.sliding();
        if sliding.is_empty() {
            break;
        }
        if !w.sliding_field(t, x, &st.mode, &mut f) {
            return Err(Error::SingularSliding { t, surfaces: sliding.len() });
        }
        w.cached_lambda(t, x, &mut lam);
        let worst = (0..sliding.len())
            .max_by(|&a, &b| lam[a].abs().total_cmp(&lam[b].abs()))
            .filter(|&a| lam[a].abs() > 1.0 + 1e-12);
        let Some(a) = worst else { break };
        let j = sliding[a];
        st.mode.set_sliding(j, false);
        let is_new = new_slides.contains(&j);
        let side = match fallback.iter().find(|(g, _)| *g == j).map(|(_, o)| *o) {
            Some(Outcome::Cross(s)) if is_new => s,
            _ => sign(lam[a]),
        };
        st.mode.set_sgn(j, side);
        logged.retain(|(g, _)| *g != j);
        logged.push((j, if is_new { EventKind::Cross } else { EventKind::SlideEnd }));
    }
    for &i in new_slides {
        if st.mode.is_sliding(i) {
            logged.push((i, EventKind::SlideBegin));
        }
    }
    *tmp = f;
    Ok(())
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
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<M::N>,
{
    let m = st.guards.len();
    let mut zero = Vec::new();
    for i in 0..m {
        let h = w.guard(i, t0, x, &st.mode);
        if !h.is_finite() {
            return Err(Error::NonFiniteGuard { t: t0, guard: i, name: st.guards[i].name.clone() });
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
        if g.kind == GuardKind::Switching && opts.switching == Switching::Exact {
            let (regular, _) = two_sided(w, i, t0, x, &st.mode, &mut tmp, None);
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
                    Repelling::Error => return Err(Error::RepellingSurface { t: t0, guard: i, name: g.name.clone() }),
                    Repelling::StayOnSide => st.mode.set_sgn(i, 1.0),
                },
            }
        } else {
            // side from the direction the guard moves in
            let mut f = tmp.clone();
            w.rhs(t0, x, &st.mode, &mut f);
            let r = w.rate(i, t0, x, &f, &st.mode, &mut tmp);
            st.mode.set_sgn(i, sign(r));
        }
    }
    let before = st.mode.label();
    resolve_sliding(w, st, t0, x, &new_slides, &fallback, &mut logged, &mut tmp)?;
    let after = st.mode.label();
    for (guard, kind) in logged {
        if kind == EventKind::SlideBegin {
            events.push(Event::record(t0, guard, kind, &before, &after, x.as_slice(), opts));
        }
    }
    Ok(())
}

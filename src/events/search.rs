//! Stages 1 and 2 on the engine's current step: the guard values and
//! rates at the step's end, the zero of each watched guard (`detect` and
//! `locate` do the mathematics; here is what the step supplies to them),
//! exits from sliding, and the record-only groups (observers) after which
//! the search resumes inside the step.

use std::cell::Cell;

use nalgebra::{DefaultAllocator, allocator::Allocator};

use crate::error::RunError;
use crate::events::classify::sliding_error;
use crate::events::detect::{
    self, ExitScratch, TraceStop, affine_zero, exit_along_step, margin_of, sliding_margin, theta_tolerance, traced_zero,
};
use crate::events::locate::{Bracket, bracket};
use crate::events::record::{grid_until, record_step};
use crate::events::switched::{SlideEval, Switched};
use crate::events::{Engine, Found, Reason, StepView, checks, event_time, non_finite_guard, sliding_set_into};
use crate::integration::dense;
use crate::integration::method::Method;
use crate::model::{GuardKind, Model, State};
use crate::options::MAX_RESOLUTION_SAMPLES;
use crate::solution::log::EventKind;

/// How much the interpolant's quartic part may grow from one step to the
/// next (per h⁴) before DOP853's dense-free clearing of an affine guard
/// could be wrong.
const QUARTIC_SAFETY: f64 = 4.0;

/// Longest stretch (θ units) over which a surface offset fades: the whole
/// step (where the clock cannot resolve the departure, as in a step a few
/// ulp of t long, the motion still takes that long to leave).
const OFFSET_FADE_MAX: f64 = 1.0;

/// The resolution (step fraction) to which the point where a guard turns
/// non-finite inside a step is located (or 4 ulp of t, if coarser).
const NON_FINITE_RESOLUTION: f64 = 1e-12;

/// Bracket values larger than this fraction of a guard's size on the step
/// mark a jump (a guard discontinuous in time or state), not a smooth zero:
/// a smooth zero's final bracket (4 ulp of θ wide) holds values that large
/// only where the guard's slope in θ exceeds ~10⁹ times its size on the step.
const JUMP_SIZE: f64 = 1e-6;

/// Where a search resumes inside a step after a record-only event: the
/// guard's value and θ-slope there.
#[derive(Default)]
pub(super) struct Resume {
    value: f64,
    slope: f64,
    /// Affine guards: `(guard, θ)`, where the Bernstein isolation of the
    /// guard's last zero found on this step ends (see [`affine_zero`]).
    isolated: Vec<(usize, f64)>,
}

impl<M: Model> Engine<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// An event of this guard only writes the log (observers, and terminal
    /// guards crossing in the direction they do not watch).
    pub(super) fn records_only(&self, f: &Found) -> bool {
        let g = &self.guards[f.guard];
        f.reason == Reason::Zero
            && match g.kind {
                GuardKind::Observer => true,
                GuardKind::Terminal | GuardKind::Reset => {
                    let from = self.mode.raw_side(f.guard);
                    !g.direction.admits(from, -from)
                }
                _ => false,
            }
    }

    /// The step's guard values and rates at its end, then the zero of each
    /// non-sliding watched guard on `[th0, 1]` (all of them for `th0 = 0`).
    /// Appends them to `found`.
    pub(super) fn detect(&mut self, th0: f64, found: &mut Vec<Found>) -> Result<(), RunError> {
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        let mut not_finite = None;
        {
            // the step end's values and rates (disjoint borrows: no copy of
            // the state per step)
            let (w, guards, mode, samples) = (&*self.w, &*self.guards, &self.mode, &mut self.samples);
            let (integ, scratch) = (&self.integ, &mut self.buf.scratch);
            let (x_end, f_end) = (integ.x(), integ.derivative());
            for &i in &self.watched {
                let hb = w.guard(i, tb, x_end, mode);
                if !hb.is_finite() {
                    not_finite = Some(i);
                    break;
                }
                samples.h_end[i] = hb;
                if guards[i].gradient.is_none() && !mode.is_constrained_at(i) {
                    samples.d_end[i] = w.rate(i, tb, x_end, f_end, mode, scratch);
                }
            }
        }
        if let Some(i) = not_finite {
            // finite at the step's start: where it turned non-finite
            return Err(self.non_finite_in_step(i, 0.0, 1.0));
        }
        self.check_gradient()?;
        self.check_affine_steps(tb)?;
        for wi in 0..self.watched.len() {
            let i = self.watched[wi];
            if self.mode.is_constrained_at(i) || self.cleared_without_dense(i) {
                continue;
            }
            // built once per step, on the first guard that needs it
            self.integ.ensure_dense();
            if self.integ.method() == Method::Dop853 {
                self.measure_quartic(i);
            }
            if let Some(f) = self.zero_of(i, th0, ta, tb)? {
                found.push(f);
            }
        }
        Ok(())
    }

    /// Every watched affine guard changed over the step as its declared
    /// gradient says (the model's values at both ends, no extra
    /// evaluation): a guard curved, or time-dependent, where the run goes
    /// is caught at the first step whose ends show it.
    fn check_affine_steps(&mut self, tb: f64) -> Result<(), RunError> {
        if std::mem::take(&mut self.samples.flipped) {
            return Ok(());
        }
        let (xa, xb) = (self.integ.x_prev(), self.integ.x());
        for &i in &self.watched {
            let g = &self.guards[i];
            let Some(grad) = &g.gradient else { continue };
            let ends = (self.samples.h_start[i], self.samples.h_end[i]);
            checks::check_affine_step(g, self.w.id(i), tb, ends, grad, (xa, xb))?;
        }
        Ok(())
    }

    /// DOP853 only (its dense output costs 3 more evaluations; the other
    /// methods' is free and always used): an affine guard whose cubic
    /// Hermite trace (from the end values and rates, known without the
    /// interpolant), widened by 4× the quartic part of the interpolant
    /// measured on the last step that built it (scaled by h⁴), stays on
    /// the old side is cleared without building the interpolant.
    fn cleared_without_dense(&self, i: usize) -> bool {
        if self.integ.method() != Method::Dop853 {
            return false;
        }
        let (Some(grad), q) = (&self.guards[i].gradient, self.samples.quartic[i]) else { return false };
        if !q.is_finite() {
            return false;
        }
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        let h = tb - ta;
        let side = self.mode.raw_side(i);
        let rate = |f: &State<M::N>| side * grad.iter().map(|&(j, c)| c * f[j]).sum::<f64>() * h;
        let (ga, gb) = (side * self.samples.h_start[i], side * self.samples.h_end[i]);
        let (s0, s1) = (rate(self.integ.derivative_prev()), rate(self.integ.derivative()));
        let noise = 64.0 * f64::EPSILON * ga.abs().max(gb.abs());
        let bound = 16.0 * QUARTIC_SAFETY * (q * h.powi(4) + noise);
        detect::cleared(ga, s0, gb, s1, bound)
    }

    /// The quartic part of the interpolant along affine guard `i`: its
    /// deviation from the cubic Hermite at mid-step, per h⁴.
    fn measure_quartic(&mut self, i: usize) {
        let Some(grad) = &self.guards[i].gradient else { return };
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        let h = tb - ta;
        let coeffs = self.integ.dense_ref().coefficients();
        let mut buf = [0.0; dense::MAX_COEFFS];
        for (rk, c) in buf.iter_mut().zip(coeffs) {
            *rk = grad.iter().map(|&(j, cj)| cj * c[j]).sum::<f64>();
        }
        let r = &buf[..coeffs.len()];
        // nested form: the first four coefficients are the cubic Hermite,
        // the rest is θ²(1−θ)²·Q(θ): at θ = ½ the deviation is Q(½)/16
        if r.len() <= 4 {
            self.samples.quartic[i] = 0.0;
            return;
        }
        let full = dense::nested_eval(0.5, r.iter().copied());
        let cubic = dense::nested_eval(0.5, r[..4].iter().copied());
        let q = (full - cubic).abs() / h.powi(4);
        let old = self.samples.quartic[i];
        // forget slowly: a step that happens to cross Q's zero at mid-step
        // must not switch the margin off
        self.samples.quartic[i] = if old.is_finite() { q.max(0.5 * old) } else { q };
    }

    /// The first zero of guard `i` on `[th0, 1]` of the current step.
    fn zero_of(&mut self, i: usize, th0: f64, ta: f64, tb: f64) -> Result<Option<Found>, RunError> {
        let side = self.mode.raw_side(i);
        let hstep = tb - ta;
        let fix = self.start_slope_fix(i);
        let (mut off, mut origin) = self.samples.offset[i];
        if fix && off <= 0.0 && self.guards[i].gradient.is_none() {
            // the start rate of a tangential departure is known to its
            // rounding only: a trace that starts along it, a few ulp on the
            // wrong side, is not a new zero (the offset rule of a located
            // zero, with the rounding of the guard's values and rates)
            let (d0, d1) = (self.samples.d_start[i] * hstep, self.samples.d_end[i] * hstep);
            off = 4.0 * f64::EPSILON * (self.samples.h_end[i].abs() + d0.abs() + d1.abs());
            origin = 0.0;
        }
        // the start slope in θ units decides how fast the offset fades
        let d_origin = if origin <= 0.0 { side * self.samples.d_start[i] * hstep } else { 0.0 };
        let fade = if d_origin > 0.0 { (off / d_origin).min(OFFSET_FADE_MAX) } else { OFFSET_FADE_MAX };
        let shift = move |th: f64| if off > 0.0 { off * (1.0 - (th - origin) / fade).max(0.0) } else { 0.0 };
        let ga = side * self.samples.h_start[i] + shift(0.0);
        let gb = side * self.samples.h_end[i] + shift(1.0);
        let tol = theta_tolerance(ta, hstep);
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        let (w, mode) = (&*self.w, &self.mode);
        let (xbuf, e) = (&mut self.buf.xbuf, &self.buf.slope_fix);
        let mut trace = |th: f64| {
            view.state_into(th, xbuf);
            if fix && th < 1.0 {
                // the state trace with the field's start slope (see
                // `start_slope_fix`): + θ(1 − θ)²·e
                xbuf.axpy(th * (1.0 - th) * (1.0 - th), e, 1.0);
            }
            side * w.guard(i, view.time(th), xbuf, mode) + shift(th)
        };
        let result = if let Some(grad) = &self.guards[i].gradient {
            let coeffs = view.dense.coefficients();
            let mut r = [0.0; dense::MAX_COEFFS];
            for (rk, c) in r.iter_mut().zip(coeffs) {
                *rk = side * grad.iter().map(|&(j, cj)| cj * c[j]).sum::<f64>();
            }
            let mut ga = ga;
            if fix {
                // θ(1 − θ)² in the nested form is r2 += 1, r3 −= 1 (the
                // interpolant has at least 4 coefficients: `start_slope_fix`)
                let delta = side * grad.iter().map(|&(j, cj)| cj * e[j]).sum::<f64>();
                r[2] += delta;
                r[3] -= delta;
                // the field's start rate is known to its rounding only: the
                // trace is read with an offset of its own rounding fading
                // over the step, `off·(1 − θ)` (ga += off, r1 −= off), so a
                // start a few ulp on the wrong side of a tangential
                // departure is not a new zero
                let off = 4.0 * f64::EPSILON * r[1..coeffs.len()].iter().map(|v| v.abs()).sum::<f64>();
                ga += off;
                r[1] -= off;
            }
            let zero = affine_zero(&r[..coeffs.len()], ga, gb, th0, &tol).map_err(TraceStop::NonFinite);
            if let Ok(Some((_, end))) = zero {
                match self.resume.isolated.iter_mut().find(|(g, _)| *g == i) {
                    Some(entry) => entry.1 = end,
                    None => self.resume.isolated.push((i, end)),
                }
            }
            zero.map(|z| z.map(|(br, _)| br))
        } else {
            let d1 = side * self.samples.d_end[i] * hstep;
            let (g0, d0) = if th0 <= 0.0 {
                (ga, side * self.samples.d_start[i] * hstep)
            } else {
                // resuming after a record-only event of this guard: its
                // slope there is the one the bracket measured at the zero
                // (a difference over any wider stretch could step over a
                // close second zero)
                (self.resume.value, self.resume.slope)
            };
            let max_width = self.opts.guard_resolution.map_or(f64::INFINITY, |r| r / hstep);
            traced_zero(th0, g0, d0, gb, d1, max_width, &tol, &mut trace).map(|tr| tr.zero)
        };
        match result {
            Ok(Some(br)) if br.zero() > th0 || th0 == 0.0 => {
                return Ok(Some(Found { guard: i, reason: Reason::Zero, br }));
            }
            Ok(_) => {}
            Err(TraceStop::NonFinite(th)) => return Err(self.non_finite_in_step(i, th0, th)),
            Err(TraceStop::Budget(th)) => {
                let t = if th <= 0.0 { ta } else { (ta + th * hstep).min(tb) };
                let resolution = self.opts.guard_resolution.unwrap_or(f64::INFINITY);
                let (guard, name) = (self.w.id(i), self.w.guard_name(i).to_string());
                return Err(RunError::GuardResolutionExceeded { t, guard, name, resolution, step: hstep });
            }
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

    /// Does guard `i`'s trace on the current step need the field's start
    /// slope? Only for a method whose dense output does not start with it
    /// (`Scheme::DENSE_STARTS_WITH_FIELD`: `Rodas5P`) and a guard that starts
    /// the step exactly on its surface (restarted there after its event, or
    /// a step that ended on it): its departure — tangential after a sliding
    /// exit, a stick phase's end or a lift-off — is decided by the sign of
    /// the trace's first terms, and the interpolant's start slope is off by
    /// `O(h^5)` there (the off-manifold error times `h·λ` in a stiff
    /// direction), which reads as an immediate return across the surface.
    /// The trace is then that of `p(θ) + θ(1 − θ)²·e`, `e = h·f0 − p'(0)`
    /// (in `buf.slope_fix`, computed once per step): the interpolant's value
    /// at both ends and its slope at θ = 1 are kept, its slope at θ = 0 is
    /// the field's, as for the explicit methods, and the change is `O(h^5)`
    /// (`4/27·|e|` at most), within the interpolant's own order-4 error.
    /// The dense output itself (what the solution stores and outputs) is not
    /// changed: between steps a stiff component keeps the stiffly accurate
    /// interpolant.
    fn start_slope_fix(&mut self, i: usize) -> bool {
        if self.integ.dense_starts_with_field() || self.samples.h_start[i] != 0.0 {
            return false;
        }
        let dense = self.integ.dense_ref();
        if dense.len() < 4 {
            return false;
        }
        // (once per step: `step_once` clears the flag)
        if !self.buf.slope_fix_valid {
            let (h, r) = (dense.h, dense.coefficients());
            let f0 = self.integ.derivative_prev();
            for (j, e) in self.buf.slope_fix.iter_mut().enumerate() {
                *e = h * f0[j] - (r[1][j] + r[2][j]);
            }
            self.buf.slope_fix_valid = true;
        }
        true
    }

    /// Guard `i` is finite at step fraction `lo` and not at `hi`: the run
    /// ends where it turned non-finite, located by bisection on the dense
    /// output to [`NON_FINITE_RESOLUTION`] (relative to the step, never
    /// finer than 4 ulp of t), with the trajectory kept up to there (the
    /// output points; the step itself is not added to the dense history).
    /// The error names the first time seen non-finite.
    pub(super) fn non_finite_in_step(&mut self, i: usize, lo: f64, hi: f64) -> RunError {
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.integ.ensure_dense();
        let h = tb - ta;
        let width = NON_FINITE_RESOLUTION.max(4.0 * f64::EPSILON * ta.abs().max(tb.abs()) / h);
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        let (mut lo, mut hi) = (lo, hi);
        while hi - lo > width {
            let mid = 0.5 * (lo + hi);
            view.state_into(mid, &mut self.buf.xbuf);
            let v = self.w.guard(i, view.time(mid), &self.buf.xbuf, &self.mode);
            if v.is_finite() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let t = view.time(hi);
        if let Some(g) = self.opts.grid.as_deref() {
            grid_until(&mut self.sol, g, &mut self.next_grid, view.dense, (tb, view.x_end), t);
        } else if self.sol.last().is_none_or(|(tl, _)| tl < t) {
            view.state_into(hi, &mut self.buf.xbuf);
            self.sol.push(t, self.buf.xbuf.clone());
        }
        non_finite_guard(&*self.w, i, t)
    }

    /// Does guard `i` (side `side`), exactly zero at the step's end, move to
    /// the other side there along the current field? For an affine guard its
    /// rate along the step's own field (the trace's slope at θ = 1). Another
    /// guard is left to the next step's trace, except at `t_end`, where its
    /// value a small step ahead decides (a central difference across `t_b`
    /// would read a corner or a touch as leaving).
    fn leaves_at_step_end(&mut self, i: usize, side: f64) -> bool {
        let (tb, x, f) = (self.integ.t(), self.integ.x(), self.integ.derivative());
        match &self.guards[i].gradient {
            Some(grad) => side * grad.iter().map(|&(j, c)| c * f[j]).sum::<f64>() < 0.0,
            // before t_end the next step's trace locates it (a plateau that
            // starts here, however short, included); at t_end there is no
            // next step
            None if tb < self.t_end => false,
            None => side * self.w.guard_ahead(i, tb, x, f, &self.mode, &mut self.buf.scratch) < 0.0,
        }
    }

    /// Exits from sliding along the step: the multipliers and
    /// attractivities sampled on the interpolant and refined where they
    /// move (a sliding state can be trivial, a stuck block does not move,
    /// while its multiplier follows a time-dependent load).
    pub(super) fn exits(&mut self, found: &mut Vec<Found>) -> Result<(), RunError> {
        if !self.mode.any_sliding() {
            return Ok(());
        }
        // (the engine's work lists, taken for the scan and put back)
        let mut work = std::mem::take(&mut self.buf.exit);
        let r = self.exits_with(found, &mut work);
        self.buf.exit = work;
        r
    }

    /// [`Engine::exits`] with its work lists.
    fn exits_with(&mut self, found: &mut Vec<Found>, work: &mut ExitWork) -> Result<(), RunError> {
        let ExitWork { sliding, end, a_ref, lam, located, scan } = work;
        sliding_set_into(&self.mode, sliding);
        let k = sliding.len();
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.integ.ensure_dense();
        let before = self.w.model_evals();
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        let (w, mode) = (&*self.w, &self.mode);
        let (xbuf, scratch) = (&mut self.buf.xbuf, &mut self.buf.scratch);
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
        if !w.cached_sliding(tb, view.x_end, end) {
            at(1.0, end);
        }
        a_ref.clear();
        a_ref.extend((0..k).map(|a| {
            if self.samples.lambda_start.len() == 2 * k { self.samples.lambda_start[k + a] } else { end[k + a] }
        }));
        let max_width = self.opts.guard_resolution.map_or(f64::INFINITY, |r| r / (tb - ta));
        // the resolution's sample budget holds for exits as for zeros: a
        // stuck block's steps grow to `max_step`, and a step of 1e9 at Δ =
        // 0.01 would ask for 1e11 sliding fields
        if max_width * MAX_RESOLUTION_SAMPLES as f64 <= 1.0 {
            let i = sliding[0];
            let (guard, name) = (w.id(i), w.guard_name(i).to_string());
            let resolution = self.opts.guard_resolution.unwrap_or(f64::INFINITY);
            return Err(RunError::GuardResolutionExceeded { t: ta, guard, name, resolution, step: tb - ta });
        }
        let a_ref = &*a_ref;
        let margin = |sample: &[f64], a: usize| sliding_margin(sample, k, a, a_ref[a]);
        // where the model gives its field by component and every sliding
        // surface is independent and affine, a sample is the rows of the
        // surfaces' gradients on both sides (the same numbers as the whole
        // field's: the same arithmetic on the same interpolated positions),
        // each position interpolated once per sample; a sample any surface
        // cannot give that way (no component, equal sides, not finite) is
        // the whole field's
        let local = w.prepare_local(mode);
        if local {
            check_components(w, sliding, end, &view)?;
        }
        let memo = &mut self.buf.memo;
        if local && memo.len() != view.x_end.len() {
            memo.clear();
            memo.resize(view.x_end.len(), (Cell::new(0), Cell::new(0.0)));
        }
        let mut memo = Memo { cells: memo, stamp: self.buf.memo_stamp };
        let sliding = &*sliding;
        let mut scan_at = |th: f64, out: &mut Vec<f64>| {
            if !(local && memo.sample(w, sliding, &view, th, out)) {
                at(th, out);
            }
        };
        let exit = exit_along_step(k, margin, &self.samples.lambda_start, end, max_width, &mut scan_at, scan);
        self.buf.memo_stamp = memo.stamp;
        // the exiting surfaces are bracketed from the blocks they touch
        // (one surface's rows per sample)
        bracket_exits(exit.first.map(|(lo, hi)| (lo, hi, &scan.out[..])), (ta, tb), located, |a, th| {
            if local {
                let x = |j: usize| view.component(th, j);
                if let Some((l, attract)) = w.local_sliding(sliding[a], view.time(th), &x) {
                    return margin_of(l, attract, a_ref[a]);
                }
            }
            at(th, lam);
            sliding_margin(lam, k, a, a_ref[a])
        });
        self.count.event_evals += self.w.model_evals() - before;
        if let Some((t, e)) = failure {
            return Err(sliding_error(e, t, k));
        }
        found.extend(located.iter().map(|&(a, br)| Found { guard: sliding[a], reason: Reason::Exit, br }));
        // keep the multipliers resolved: at most ~0.5 of change per step
        if exit.variation > 0.0 {
            let h_cap = (tb - ta) * 0.5 / exit.variation;
            if h_cap < self.integ.proposed_step() {
                self.integ.set_proposed_step(h_cap);
            }
        }
        // (the new start's samples; the old ones' room is reused next step)
        std::mem::swap(&mut self.samples.lambda_start, end);
        Ok(())
    }

    /// Lift-offs: where the force of a closed contact changes sign along
    /// the step (sampled as sliding exits are, on the multiplier scaled by
    /// its size at the step's ends, then bracketed to 4 ulp of t), as exits
    /// of their reset guards.
    pub(super) fn contact_exits(&mut self, found: &mut Vec<Found>) -> Result<(), RunError> {
        if !self.mode.any_contact() {
            return Ok(());
        }
        let closed: Vec<usize> = (0..self.mode.len()).filter(|&i| self.mode.in_contact_at(i)).collect();
        let k = closed.len();
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.integ.ensure_dense();
        let before = self.w.model_evals();
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        let (w, mode) = (&*self.w, &self.mode);
        let (xbuf, scratch) = (&mut self.buf.xbuf, &mut self.buf.scratch);
        let mut raw = |th: f64, out: &mut Vec<f64>| {
            let t = view.time(th);
            view.state_into(th, xbuf);
            w.contact_multipliers(t, xbuf, mode, scratch, out);
        };
        let (mut start, mut end) = (Vec::new(), Vec::new());
        raw(0.0, &mut start);
        raw(1.0, &mut end);
        if let Some(a) = start.iter().chain(&end).position(|v| !v.is_finite()) {
            let i = closed[a % k];
            return Err(non_finite_guard(w, i, if a < k { ta } else { tb }));
        }
        let scale: Vec<f64> = (0..k).map(|a| start[a].abs().max(end[a].abs()).max(f64::MIN_POSITIVE)).collect();
        let mut at = |th: f64, out: &mut Vec<f64>| {
            raw(th, out);
            for (a, v) in out.iter_mut().enumerate() {
                *v /= scale[a];
            }
            out.resize(2 * k, 1.0);
        };
        let pad = |v: &mut Vec<f64>| {
            for (a, x) in v.iter_mut().enumerate() {
                *x /= scale[a];
            }
            v.resize(2 * k, 1.0);
        };
        pad(&mut start);
        pad(&mut end);
        let max_width = self.opts.guard_resolution.map_or(f64::INFINITY, |r| r / (tb - ta));
        let margin = |sample: &[f64], a: usize| sample[a];
        let mut scan = ExitScratch::default();
        let width = max_width.max(1.0 / MAX_RESOLUTION_SAMPLES as f64);
        let exit = exit_along_step(k, margin, &start, &end, width, &mut at, &mut scan);
        let mut lam = Vec::new();
        let mut exits = Vec::new();
        bracket_exits(exit.first.map(|(lo, hi)| (lo, hi, &scan.out[..])), (ta, tb), &mut exits, |a, th| {
            at(th, &mut lam);
            lam[a]
        });
        found.extend(exits.into_iter().map(|(a, br)| Found { guard: closed[a], reason: Reason::Exit, br }));
        self.count.event_evals += self.w.model_evals() - before;
        Ok(())
    }

    /// A step without events (other than record-only ones): output and the
    /// next step's start values.
    pub(super) fn step_without_events(&mut self, tb: f64) {
        record_step(&mut self.sol, &mut self.integ, self.opts.grid.as_deref(), &mut self.next_grid, tb);
        for &i in &self.watched {
            self.samples.h_start[i] = self.samples.h_end[i];
            self.samples.d_start[i] = self.samples.d_end[i];
            self.samples.offset[i] = (0.0, 0.0);
        }
    }

    /// Observer events (and terminal guards crossing in the direction they
    /// ignore): logged at their zero, the side flipped, and the guard
    /// searched again from there. The integrator is not touched, so they
    /// cannot change the trajectory.
    pub(super) fn record_only_group(&mut self, group: &[Found], found: &mut Vec<Found>) -> Result<(), RunError> {
        let (ta, tb) = (self.integ.t_prev(), self.integ.t());
        self.integ.ensure_dense();
        let th = group[0].theta();
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        // (observers do not restart: the clock's residual stays)
        let te = event_time(ta, tb, th, self.clock_residual).0;
        view.state_into(th, &mut self.buf.x_event);
        let mode_before = self.mode.clone();
        let mut logged = Vec::new();
        for f in group {
            let i = f.guard;
            let g = &self.guards[i];
            if let Some(grad) = &g.gradient {
                let h = self.w.guard(i, te, &self.buf.x_event, &self.mode);
                let ends = (self.samples.h_start[i], self.samples.h_end[i]);
                checks::check_located_zero(g, self.w.id(i), te, h, ends, grad, &self.buf.x_event)?;
            }
            let from = self.mode.raw_side(i);
            self.mode.set_sgn(i, -from);
            self.samples.flipped = true;
            if g.direction.admits(from, -from) {
                logged.push((i, EventKind::Observer));
            }
        }
        // (at the step's end the step's own output point follows)
        if self.opts.grid.is_none() && !logged.is_empty() && te < tb && self.sol.last().is_none_or(|(t, _)| t < te) {
            self.sol.push(te, self.buf.x_event.clone());
        }
        for (guard, kind) in logged {
            self.log_event(te, guard, kind, &mode_before)?;
        }
        for f in group {
            // searched again on the new side past the stretch where the
            // guard's trace is rounding noise around the zero (which could
            // read as an immediate return): for an affine guard, from the
            // end of the piece on which its polynomial's roots were
            // isolated (that zero the only one there, so none is skipped,
            // however close the next; the bracket's values say nothing
            // about the interpolant's rounding), for another guard from
            // the first point clearly on the new side.
            let (ta, tb) = (self.integ.t_prev(), self.integ.t());
            let resume = if self.guards[f.guard].gradient.is_some() {
                // (a zero at the step's end has no isolation: nothing follows)
                let isolated = self.resume.isolated.iter().find(|(g, _)| *g == f.guard).map_or(f.br.after, |e| e.1);
                Some(isolated.max(f.br.after)).filter(|&th| th < 1.0)
            } else {
                self.resume_point(f)
            };
            let Some(resume) = resume else { continue };
            if let Some(next) = self.zero_of(f.guard, resume, ta, tb)? {
                found.push(next);
            }
        }
        Ok(())
    }

    /// Where the search for the next zero of a non-affine guard resumes after
    /// a record-only event inside the step: past the stretch around the zero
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
        // show. A final bracket whose values are not small beside the
        // guard's size on the step (its end values and end rates) closes on
        // a jump of a guard discontinuous along the step, not on a smooth
        // zero: there is no rounding noise of that size to step past, the
        // guard is at its new value at once (else the search would never
        // resume, and the excursion's other end would be lost).
        let bracket_size = br.g_before.abs().max(br.g_after.abs());
        let samples = &self.samples;
        let rate = samples.d_start[i].abs().max(samples.d_end[i].abs()) * (tb - ta);
        let scale = samples.h_start[i].abs().max(samples.h_end[i].abs()).max(if rate.is_finite() { rate } else { 0.0 });
        let noise = if bracket_size > JUMP_SIZE * scale {
            64.0 * f64::EPSILON * bracket_size.max(scale)
        } else {
            4.0 * bracket_size
        };
        let mut width = (8.0 * (br.after - br.before)).max(if slope > 0.0 { 4.0 * noise / slope } else { 0.0 });
        let side = self.mode.raw_side(i); // already the new side
        let view = StepView { ta, tb, dense: self.integ.dense_ref(), x_end: self.integ.x() };
        for _ in 0..60 {
            let th = br.after + width;
            if th >= 1.0 {
                return None;
            }
            view.state_into(th, &mut self.buf.xbuf);
            let g = side * self.w.guard(i, view.time(th), &self.buf.xbuf, &self.mode);
            if g > noise {
                self.resume.value = g;
                self.resume.slope = slope;
                return Some(th);
            }
            width *= 2.0;
        }
        None
    }
}

/// Every sliding surface's rows ([`Model::rhs_component`]) checked against
/// the whole sliding field's `[λ.., A..]` at the step's end, `end` (O(k),
/// about one sample), before any is used: a component that is not what
/// `rhs` computes is [`RunError::InvalidGuard`] naming the surface.
fn check_components<M: Model>(
    w: &Switched<M>,
    sliding: &[usize],
    end: &[f64],
    view: &StepView<'_, M::N>,
) -> Result<(), RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    let k = sliding.len();
    let x_end = |j: usize| view.component(1.0, j);
    let contradicted = (0..k).find(|&a| {
        end[a].is_finite()
            && end[k + a].is_finite()
            && !w.local_agrees(sliding[a], view.tb, &x_end, (end[a], end[k + a]))
    });
    match contradicted {
        Some(a) => Err(RunError::InvalidGuard {
            t: view.tb,
            guard: w.id(sliding[a]),
            name: w.guard_name(sliding[a]).to_string(),
            reason: "the model's rhs_component differs from its rhs on the surface's gradient components",
        }),
        None => Ok(()),
    }
}

/// The positions of one exit-scan sample by component, each interpolated
/// once per sample: `(stamp, value)` per state component, valid when its
/// stamp is the sample's. The stamps go on from scan to scan (the engine
/// keeps the last), so a value stamped on another step never reads as
/// this sample's.
struct Memo<'a> {
    cells: &'a [(Cell<u32>, Cell<f64>)],
    stamp: u32,
}

impl Memo<'_> {
    /// `[λ.., A..]` of the sliding surfaces at step fraction `th` from
    /// their rows ([`Switched::local_sliding`]: the whole field's numbers)
    /// into `out`; false where a surface cannot give them that way (no
    /// component, equal sides, not finite), for the whole field to decide.
    fn sample<M: Model>(
        &mut self,
        w: &Switched<M>,
        sliding: &[usize],
        view: &StepView<'_, M::N>,
        th: f64,
        out: &mut Vec<f64>,
    ) -> bool
    where
        DefaultAllocator: Allocator<M::N>,
    {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            // (wrapped: no stamp may survive from 2³² samples ago)
            for (s, _) in self.cells {
                s.set(0);
            }
            self.stamp = 1;
        }
        let (cells, stamp) = (self.cells, self.stamp);
        let x = |j: usize| {
            let (s, v) = &cells[j];
            if s.get() != stamp {
                s.set(stamp);
                v.set(view.component(th, j));
            }
            v.get()
        };
        let (k, t) = (sliding.len(), view.time(th));
        out.clear();
        out.resize(2 * k, f64::NAN);
        for (a, &j) in sliding.iter().enumerate() {
            match w.local_sliding(j, t, &x) {
                Some((l, attract)) if l.is_finite() && attract.is_finite() => (out[a], out[k + a]) = (l, attract),
                _ => return false,
            }
        }
        true
    }
}

/// The exits in the first sampled interval `(lo, hi)` (in θ over the step
/// `[ta, tb]`) of an exit scan: each surface `a` whose margin `g(a, θ)` is
/// negative at `hi`, bracketed (its index with the bracket). An exit
/// leaves tangentially (the restart error is second order in the time
/// error): 4 ulp of t is enough, and each evaluation here costs a sliding
/// field, or one surface's rows where the model gives its field by
/// component.
fn bracket_exits(
    first: Option<(f64, f64, &[usize])>,
    (ta, tb): (f64, f64),
    out: &mut Vec<(usize, Bracket)>,
    mut g: impl FnMut(usize, f64) -> f64,
) {
    out.clear();
    let Some((lo, hi, surfaces)) = first else {
        return;
    };
    let h = tb - ta;
    let tol = |a: f64, b: f64| 4.0 * f64::EPSILON * (ta + a * h).abs().max((ta + b * h).abs()).max(h) / h;
    for &a in surfaces {
        let mut ga = |th: f64| g(a, th);
        let (glo, ghi) = (ga(lo).max(0.0), ga(hi));
        if ghi < 0.0 {
            if let Ok(br) = bracket(lo, glo, hi, ghi, tol, &mut ga) {
                out.push((a, br));
            }
        }
    }
}

/// The work lists of the sliding-exit scan ([`Engine::exits`]), kept by
/// the engine so that their room stays from step to step: the sliding set,
/// the samples at the step's end, the attractivities' reference, a sample
/// while bracketing, the located exits, and the scan's own samples.
#[derive(Default)]
pub(super) struct ExitWork {
    sliding: Vec<usize>,
    end: Vec<f64>,
    a_ref: Vec<f64>,
    lam: Vec<f64>,
    located: Vec<(usize, Bracket)>,
    scan: ExitScratch,
}

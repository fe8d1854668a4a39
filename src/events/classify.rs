//! Stage 3, classification (Filippov): what a zero of a switching surface
//! means, from the two side fields' rates `ḣ± = ∇h·f±` at the event.
//!
//! Same sign → cross; both toward the surface → slide; a set-valued law
//! (static friction) → stick while its multiplier is within its bound;
//! both away → repelling (error by default); the old side's field pointing
//! back → a graze, mode kept. The sliding set is then checked jointly
//! (active set): a surface whose multiplier leaves [−1, 1] slips to the
//! side of its sign. A NaN or infinite side field ends the run with
//! [`RunError::NonFiniteDerivative`] naming the time: it is never read as a
//! graze.

use nalgebra::{DefaultAllocator, allocator::Allocator};

use crate::error::RunError;
use crate::events::switched::{SlideEval, Switched};
use crate::model::Guard;
use crate::model::{Mode, Model, State};
use crate::solution::log::EventKind;

/// Outcome of the two-sided test at a switching surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Outcome {
    Slide,
    Cross(f64),
    Graze,
    Repel,
}

pub(crate) fn sign(v: f64) -> f64 {
    if v < 0.0 { -1.0 } else { 1.0 }
}

/// The two-sided test on the regular (slipping) side fields; `from` is the
/// side the trajectory arrived from (`None` at t0). Both rates are finite.
pub(crate) fn regular_outcome(q_minus: f64, q_plus: f64, from: Option<f64>) -> Outcome {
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

/// The outcome when the same guard has a second zero at the same instant
/// (the trajectory entered the other side right after a graze, at second
/// order): weakly attracting from both sides means sliding; otherwise the
/// plain two-sided test without the graze option.
pub(crate) fn repeated_outcome(q_minus: f64, q_plus: f64) -> Outcome {
    if q_minus >= 0.0 && q_plus <= 0.0 { Outcome::Slide } else { regular_outcome(q_minus, q_plus, None) }
}

/// The work of [`two_sided`]: the mode with the surface's side set, and
/// the fields `[f−, f+]` it writes.
pub(crate) type Sides<'a, N> = (&'a mut Mode, &'a mut State<N>, &'a mut State<N>);

/// Fields on both sides of surface `i` at `(t, x)` (other surfaces as in
/// `mode`) and their rates `(q−, q+)`. The fields `[f−, f+]` are left in
/// the work vectors of `sides` (one of them is the restart derivative
/// after a crossing), whose mode it overwrites.
pub(crate) fn two_sided<M: Model>(
    w: &Switched<M>,
    i: usize,
    t: f64,
    x: &State<M::N>,
    mode: &Mode,
    (m, f_minus, f_plus): Sides<'_, M::N>,
    tmp: &mut State<M::N>,
) -> Result<(f64, f64), RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    m.replace_with(mode);
    m.set_sliding(i, false);
    // the side fields are sliding fields of the other surfaces: a set too
    // large to hold is that error, not a NaN read as the model's
    w.check_sliding_mode(t, m)?;
    m.set_sgn(i, -1.0);
    w.rhs(t, x, m, f_minus);
    m.set_sgn(i, 1.0);
    w.rhs(t, x, m, f_plus);
    for f in [&*f_minus, &*f_plus] {
        if let Some(component) = f.iter().position(|v| !v.is_finite()) {
            return Err(RunError::NonFiniteDerivative { t, component });
        }
    }
    m.set_sgn(i, -1.0);
    let q_minus = w.rate(i, t, x, f_minus, m, tmp);
    m.set_sgn(i, 1.0);
    let q_plus = w.rate(i, t, x, f_plus, m, tmp);
    if !q_minus.is_finite() || !q_plus.is_finite() {
        return Err(RunError::NonFiniteGuard { t, guard: w.id(i), name: w.guard_name(i).to_string() });
    }
    Ok((q_minus, q_plus))
}

/// Move `x` onto the affine surface `∇h·x + d = 0` along its normal
/// (`h` is the guard's value at `x`).
pub(crate) fn project<N: nalgebra::Dim>(grad: &[(usize, f64)], h: f64, x: &mut State<N>)
where
    DefaultAllocator: Allocator<N>,
{
    // in units of the largest coefficient (1e-300 squared is 0)
    let scale = grad.iter().fold(0.0_f64, |m, &(_, c)| m.max(c.abs()));
    let norm2: f64 = grad.iter().map(|&(_, c)| (c / scale) * (c / scale)).sum();
    if norm2 > 0.0 && h.is_finite() {
        for &(j, c) in grad {
            x[j] -= (h / scale) * (c / scale) / norm2;
        }
    }
}

/// The error for a failed sliding evaluation at `t`.
pub(crate) fn sliding_error(e: SlideEval, t: f64, surfaces: usize) -> RunError {
    match e {
        SlideEval::NonFinite { component } => RunError::NonFiniteDerivative { t, component },
        SlideEval::TooLarge { values } => {
            RunError::SlidingSetTooLarge { t, surfaces, values, limit: crate::solution::MAX_STORED_VALUES }
        }
        _ => RunError::SingularSliding { t, surfaces },
    }
}

/// Joint check of all sliding surfaces at `(t, x)`: solve for the
/// multipliers; a surface whose multiplier leaves [−1, 1] slips to the side
/// of its sign (the largest violation first, then solve again). Newly
/// sliding affine surfaces get the state projected onto them. When sliding
/// remains, `tmp` holds the sliding field at the final `(t, x)`. `lam` and
/// `sliding` are work lists (the multipliers, the sliding set).
#[allow(clippy::too_many_arguments)]
pub(crate) fn resolve_sliding<M: Model>(
    w: &Switched<M>,
    guards: &[Guard],
    mode: &mut Mode,
    t: f64,
    x: &mut State<M::N>,
    new_slides: &[usize],
    fallback: &[(usize, Outcome)],
    logged: &mut Vec<(usize, EventKind)>,
    tmp: &mut State<M::N>,
    lam: &mut Vec<f64>,
    sliding: &mut Vec<usize>,
) -> Result<(), RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    for &i in new_slides {
        if let Some(grad) = &guards[i].gradient {
            let h = w.guard(i, t, x, mode);
            project(grad, h, x);
        }
    }
    // (the sliding field is written straight into `tmp`)
    loop {
        sliding.clear();
        sliding.extend((0..mode.len()).filter(|&i| mode.is_sliding_at(i)));
        if sliding.is_empty() {
            break;
        }
        let eval = w.sliding_field(t, x, mode, tmp);
        if eval != SlideEval::Ok {
            return Err(sliding_error(eval, t, sliding.len()));
        }
        lam.clear();
        w.cached_lambda(t, x, lam);
        if let Some(a) = lam.iter().position(|v| !v.is_finite()) {
            return Err(RunError::NonFiniteGuard { t, guard: w.id(sliding[a]), name: guards[sliding[a]].name.clone() });
        }
        let worst = (0..sliding.len())
            .max_by(|&a, &b| lam[a].abs().total_cmp(&lam[b].abs()))
            .filter(|&a| lam[a].abs() > 1.0 + 1e-12);
        let Some(a) = worst else { break };
        let j = sliding[a];
        mode.set_sliding(j, false);
        let is_new = new_slides.contains(&j);
        let side = match fallback.iter().find(|(g, _)| *g == j).map(|(_, o)| *o) {
            Some(Outcome::Cross(s)) if is_new => s,
            _ => sign(lam[a]),
        };
        mode.set_sgn(j, side);
        logged.retain(|(g, _)| *g != j);
        logged.push((j, if is_new { EventKind::Cross } else { EventKind::SlideEnd }));
    }
    for &i in new_slides {
        if mode.is_sliding_at(i) {
            logged.push((i, EventKind::SlideBegin));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_sided_outcomes() {
        assert_eq!(regular_outcome(1.0, -1.0, Some(1.0)), Outcome::Slide);
        assert_eq!(regular_outcome(1.0, 2.0, Some(-1.0)), Outcome::Cross(1.0));
        assert_eq!(regular_outcome(1.0, 2.0, Some(1.0)), Outcome::Graze);
        assert_eq!(regular_outcome(-1.0, -2.0, Some(1.0)), Outcome::Cross(-1.0));
        assert_eq!(regular_outcome(-1.0, 1.0, None), Outcome::Repel);
        assert_eq!(regular_outcome(-1.0, 1.0, Some(1.0)), Outcome::Graze);
        // second zero at the same instant: weak attraction slides
        assert_eq!(repeated_outcome(1.0, 0.0), Outcome::Slide);
        assert_eq!(repeated_outcome(-1.0, 1.0), Outcome::Repel);
    }
}

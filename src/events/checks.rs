//! Checks of a model's guard declarations: statically when the run starts,
//! against the model's own `guard()` at t0, on every step and at every
//! located zero of an affine guard, and where an independent surface
//! begins to slide (its sliding field checks itself on every evaluation,
//! in `switched`). A declaration that does not match the guard function
//! would give wrong events silently; here it is a typed error naming the
//! guard.

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::error::{RunError, SetupError};
use crate::events::switched::Switched;
use crate::model::{Guard, GuardId, GuardKind, Guards};
use crate::model::{Mode, Model, State};

/// Most independent-surface declarations checked at t0 (spread over the
/// guards: a systematic mistake in a model shows up in any of them).
const MAX_INDEPENDENCE_CHECKS: usize = 64;

/// Relative agreement required between a declared affine gradient and the
/// guard function (rounding of a sum of n terms is far below it).
const AFFINE_RTOL: f64 = 1e-9;

/// Check the guard declarations against the model's dimension.
pub(crate) fn validate_guards(guards: &Guards, n: usize) -> Result<(), SetupError> {
    for (i, g) in guards.iter() {
        if let Some(grad) = &g.gradient {
            if grad.iter().any(|&(j, _)| j >= n) {
                return Err(SetupError::InvalidGuard {
                    guard: i,
                    name: g.name.clone(),
                    reason: "gradient index out of range",
                });
            }
            if grad.iter().any(|&(_, c)| !c.is_finite()) || grad.iter().all(|&(_, c)| c == 0.0) {
                return Err(SetupError::InvalidGuard {
                    guard: i,
                    name: g.name.clone(),
                    reason: "gradient not finite or zero",
                });
            }
        }
        if g.independent && g.gradient.is_none() {
            return Err(SetupError::InvalidGuard {
                guard: i,
                name: g.name.clone(),
                reason: "declared independent without an affine gradient",
            });
        }
        if let Some(c) = &g.contact {
            let reason = contact_fault(g, c, n);
            if let Some(reason) = reason {
                return Err(SetupError::InvalidGuard { guard: i, name: g.name.clone(), reason });
            }
        }
    }
    // two independent surfaces on one state component: one's sliding force
    // moves the other's guard, which the diagonal multiplier solve of
    // independent surfaces would get silently wrong
    let mut owner = vec![false; n];
    for (i, g) in guards.iter().filter(|(_, g)| g.independent) {
        let grad = g.gradient.as_deref().unwrap_or(&[]);
        if grad.iter().any(|&(j, c)| c != 0.0 && owner[j]) {
            return Err(SetupError::InvalidGuard {
                guard: i,
                name: g.name.clone(),
                reason: "declared independent, but its gradient shares a state component with another independent guard's",
            });
        }
        for &(j, c) in grad {
            owner[j] |= c != 0.0;
        }
    }
    Ok(())
}

/// What is wrong with the unilateral contact `c` of guard `g` in a model
/// of `n` components, if anything.
fn contact_fault(g: &Guard, c: &crate::model::Contact, n: usize) -> Option<&'static str> {
    let bad = |v: &[(usize, f64)]| v.iter().any(|&(j, a)| j >= n || !a.is_finite()) || v.iter().all(|&(_, a)| a == 0.0);
    if g.kind != GuardKind::Reset {
        Some("a unilateral contact must be a reset guard")
    } else if g.gradient.is_none() {
        Some("a unilateral contact needs an affine gap (Guard::affine)")
    } else if bad(&c.velocity) {
        Some("unilateral contact: normal velocity gradient index out of range, not finite or zero")
    } else if bad(&c.force) {
        Some("unilateral contact: force direction index out of range, not finite or zero")
    } else if !(c.stiffness() > 0.0 && c.stiffness().is_finite()) {
        Some("unilateral contact: the force must open the gap (normal velocity gradient · force direction > 0)")
    } else {
        None
    }
}

/// The scale of an affine guard's value at `x`: `Σ|c_j x_j|`.
fn affine_scale<N: Dim>(grad: &[(usize, f64)], x: &State<N>) -> f64
where
    DefaultAllocator: Allocator<N>,
{
    grad.iter().map(|&(j, c)| (c * x[j]).abs()).sum()
}

/// At t0: every affine guard moves with its declared gradient (checked
/// along one direction that touches every component, which an affine
/// function must follow exactly for any step) and not with time; every
/// independent surface's side changes only the components of its gradient.
pub(crate) fn check_declarations<M: Model>(
    w: &Switched<M>,
    guards: &[Guard],
    t0: f64,
    t_end: f64,
    x0: &State<M::N>,
    mode: &Mode,
) -> Result<(), SetupError>
where
    DefaultAllocator: Allocator<M::N>,
{
    let n = x0.len();
    let scale = x0.amax().max(1.0);
    let delta = 1e-3 * scale;
    // a fixed direction with all components nonzero and unequal
    let dir = |j: usize| 1.0 + 0.5 * ((j as f64) * 1.618_033_988_749_895).fract();
    let mut x1 = x0.clone();
    for j in 0..n {
        x1[j] += delta * dir(j);
    }
    let t1 = t0 + 0.37 * (t_end - t0);
    let invalid = |i: usize, reason: &'static str| SetupError::InvalidGuard {
        guard: w.id(i),
        name: guards[i].name.clone(),
        reason,
    };
    for (i, g) in guards.iter().enumerate() {
        let Some(grad) = &g.gradient else { continue };
        // the probes (a state and a time the run has not reached) first: a
        // misuse of the mode there is the run's to report when it happens,
        // and their values then say nothing about the declaration
        let kept = w.take_misuse();
        let h1 = w.guard(i, t0, &x1, mode);
        let ht = w.guard(i, t1, x0, mode);
        let probe_misused = w.take_misuse().is_some();
        w.keep_misuse(kept);
        let h0 = w.guard(i, t0, x0, mode);
        if probe_misused || !(h0.is_finite() && h1.is_finite()) {
            continue; // the initial check reports a non-finite guard with its time
        }
        let expected: f64 = grad.iter().map(|&(j, c)| c * delta * dir(j)).sum();
        let tol =
            AFFINE_RTOL * (h0.abs() + h1.abs() + affine_scale(grad, x0) + affine_scale(grad, &x1)) + f64::MIN_POSITIVE;
        if ((h1 - h0) - expected).abs() > tol {
            return Err(invalid(i, "declared affine, but guard() does not change with the declared gradient"));
        }
        if ht.is_finite() && (ht - h0).abs() > tol {
            return Err(invalid(i, "declared affine, but guard() depends on time"));
        }
    }
    check_contacts(w, guards, t0, x0, mode)?;
    let independent: Vec<usize> = (0..guards.len()).filter(|&i| guards[i].independent).collect();
    if independent.is_empty() {
        return Ok(());
    }
    let stride = independent.len().div_ceil(MAX_INDEPENDENCE_CHECKS);
    for &i in independent.iter().step_by(stride) {
        // a contradiction found at t0 is a setup error
        if let Err(RunError::InvalidGuard { guard, name, reason, .. }) =
            check_independent(w, guards, i, t0, x0, mode, (&mut mode.clone(), &mut x0.clone(), &mut x0.clone()))
        {
            return Err(SetupError::InvalidGuard { guard, name, reason });
        }
    }
    Ok(())
}

/// A unilateral contact's normal velocity must be its gap's rate along the
/// field (`σ = ∇h·f`), checked at t0 (one model evaluation if the model
/// declares a contact): else closing the contact would not hold the gap.
fn check_contacts<M: Model>(
    w: &Switched<M>,
    guards: &[Guard],
    t0: f64,
    x0: &State<M::N>,
    mode: &Mode,
) -> Result<(), SetupError>
where
    DefaultAllocator: Allocator<M::N>,
{
    if guards.iter().all(|g| g.contact.is_none()) {
        return Ok(());
    }
    let mut f = x0.clone();
    w.free_field(t0, x0, mode, &mut f);
    if f.iter().any(|v| !v.is_finite()) {
        return Ok(()); // the run reports the non-finite field at t0
    }
    for (i, g) in guards.iter().enumerate() {
        let (Some(c), Some(grad)) = (&g.contact, &g.gradient) else { continue };
        let rate: f64 = grad.iter().map(|&(j, a)| a * f[j]).sum();
        let sigma = c.normal_velocity(x0.as_slice());
        let scale: f64 = grad.iter().map(|&(j, a)| (a * f[j]).abs()).sum::<f64>()
            + c.velocity.iter().map(|&(j, a)| (a * x0[j]).abs()).sum::<f64>();
        if (rate - sigma).abs() > AFFINE_RTOL * scale + f64::MIN_POSITIVE {
            return Err(SetupError::InvalidGuard {
                guard: w.id(i),
                name: g.name.clone(),
                reason: "unilateral contact: the declared normal velocity is not the gap's rate along the field",
            });
        }
    }
    Ok(())
}

/// At a located zero of an affine switching surface or kink: the model's
/// own guard value must be zero there, to rounding (a wrong gradient puts
/// the polynomial's zero somewhere the guard is not).
#[allow(clippy::too_many_arguments)]
pub(crate) fn check_located_zero<N: Dim>(
    g: &Guard,
    id: GuardId,
    t: f64,
    h: f64,
    ends: (f64, f64),
    grad: &[(usize, f64)],
    x: &State<N>,
) -> Result<(), RunError>
where
    DefaultAllocator: Allocator<N>,
{
    if !h.is_finite() {
        return Err(RunError::NonFiniteGuard { t, guard: id, name: g.name.clone() });
    }
    // the guard's scale over the step: its end values and its terms here
    let tol = 1e-6 * (ends.0.abs() + ends.1.abs() + affine_scale(grad, x)) + f64::MIN_POSITIVE;
    if h.abs() > tol {
        return Err(RunError::InvalidGuard {
            t,
            guard: id,
            name: g.name.clone(),
            reason: "guard() is not zero where its declared affine gradient places the crossing",
        });
    }
    Ok(())
}

/// On every step: an affine guard's change between the step's ends (the
/// model's values `ends`) must be its declared gradient's, `c·(x_b − x_a)`,
/// to the rounding of the values (the tolerance of the check at t0). A
/// departure from the declaration that both ends miss (a bump passed within
/// one step) is not seen here.
pub(crate) fn check_affine_step<N: Dim>(
    g: &Guard,
    id: GuardId,
    t: f64,
    (ha, hb): (f64, f64),
    grad: &[(usize, f64)],
    (xa, xb): (&State<N>, &State<N>),
) -> Result<(), RunError>
where
    DefaultAllocator: Allocator<N>,
{
    let expected: f64 = grad.iter().map(|&(j, c)| c * (xb[j] - xa[j])).sum();
    let tol = AFFINE_RTOL * (ha.abs() + hb.abs() + affine_scale(grad, xa) + affine_scale(grad, xb)) + f64::MIN_POSITIVE;
    if ((hb - ha) - expected).abs() > tol {
        return Err(RunError::InvalidGuard {
            t,
            guard: id,
            name: g.name.clone(),
            reason: "declared affine, but guard() does not change with the declared gradient along the step",
        });
    }
    Ok(())
}

/// While surface `i` slides at `(t, x)`: its two sides (with the sliding
/// law in force) may differ only in the components of its gradient.
pub(crate) fn check_independent<M: Model>(
    w: &Switched<M>,
    guards: &[Guard],
    i: usize,
    t: f64,
    x: &State<M::N>,
    mode: &Mode,
    (m, minus, plus): crate::events::classify::Sides<'_, M::N>,
) -> Result<(), RunError>
where
    DefaultAllocator: Allocator<M::N>,
{
    let grad = guards[i].gradient.as_deref().unwrap_or(&[]);
    m.replace_with(mode);
    m.set_sgn(i, -1.0);
    w.eval_model(t, x, m, minus);
    m.set_sgn(i, 1.0);
    w.eval_model(t, x, m, plus);
    let outside = (0..x.len()).any(|j| minus[j] != plus[j] && !grad.iter().any(|&(c, _)| c == j));
    if outside {
        return Err(RunError::InvalidGuard {
            t,
            guard: w.id(i),
            name: guards[i].name.clone(),
            reason: "declared independent, but its side changes state components outside its gradient",
        });
    }
    Ok(())
}

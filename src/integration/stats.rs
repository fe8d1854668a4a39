//! Work counters of a run, kept by the integrator and the event engine.

use serde::Serialize;

/// Work counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Stats {
    /// Right-hand-side evaluations, all included (stages, starting step,
    /// dense output).
    pub rhs_evals: usize,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error too large or stages not finite).
    pub rejected: usize,
    /// RHS evaluations spent on dense output only (DOP853: 3 per step where
    /// output between steps was asked for).
    pub dense_evals: usize,
    /// Located events (all kinds).
    pub events: usize,
    /// Model evaluations spent on events: classification, locating exits
    /// from sliding, restarts. Included in `rhs_evals`.
    pub event_evals: usize,
    /// Guard evaluations.
    pub guard_evals: usize,
    /// Jacobian evaluations (implicit methods; each costs n + 1 RHS
    /// evaluations by finite differences, included in `rhs_evals`).
    pub jacobians: usize,
    /// LU factorizations (implicit methods).
    pub factorizations: usize,
}

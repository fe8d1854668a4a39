//! Work counters of a run, kept by the integrator and the event engine.

/// Work counters of a run (read them from [`Solution::stats`](crate::Solution::stats);
/// only the solver makes them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "csv", derive(serde::Serialize))]
#[non_exhaustive]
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
    /// Guard evaluations: every call of [`Model::guard`](crate::Model::guard)
    /// (detection, location, classification, restarts, rates by
    /// differences) and every gradient [`Model::guard_gradient`](crate::Model::guard_gradient)
    /// gave.
    pub guard_evals: usize,
    /// Jacobian evaluations (implicit methods; each costs n + 1 RHS
    /// evaluations by finite differences, included in `rhs_evals`).
    pub jacobians: usize,
    /// LU factorizations (implicit methods).
    pub factorizations: usize,
    /// Single components of the field computed alone
    /// ([`Model::rhs_component`](crate::Model::rhs_component)): locating
    /// exits from sliding on independent affine surfaces from the blocks
    /// they touch. Not included in `rhs_evals` (each is one row of the
    /// field, not a whole evaluation).
    pub component_evals: usize,
}

impl Stats {
    /// All counters zero.
    pub(crate) const ZERO: Stats = Stats {
        rhs_evals: 0,
        steps: 0,
        rejected: 0,
        dense_evals: 0,
        events: 0,
        event_evals: 0,
        guard_evals: 0,
        jacobians: 0,
        factorizations: 0,
        component_evals: 0,
    };
}

//! Backward integration (`t_end < t0`) by time reversal: the engine, which
//! assumes increasing time throughout, integrates the model in `s = −t`
//! over `(−t0, −t_end)`, and the [`Run`](crate::Run) maps every time at its
//! boundary (and the [`Solution`](crate::Solution) its own).
//!
//! With `y(s) = x(−s)`: `y' = −f(−s, y)`, the guards are `h(−s, y)` (their
//! state gradient unchanged, their time derivative negated), the Jacobian
//! is `−J`. A guard's [`Direction`](crate::Direction) is not swapped: as in
//! scipy's `solve_ivp` and DifferentialEquations.jl, a direction is the
//! sign change in the direction of integration (a `Rising` guard of a
//! backward run fires where `h` goes from negative to positive as `t`
//! decreases), which is how `h(−s, y)` changes as `s` increases.
//!
//! One wrapper type for both directions (a flag, not a second type): the
//! engine is monomorphised once per model, whichever way it runs.

use nalgebra::{DefaultAllocator, OMatrix, allocator::Allocator};

use crate::error::{RunError, run_error_time};
use crate::model::{GuardId, Guards, Mode, Model, State};

/// The model as the engine integrates it: unchanged forward, time-reversed
/// backward (see the module docs).
pub(crate) struct Directed<M> {
    model: M,
    backward: bool,
}

impl<M> Directed<M> {
    pub(crate) fn new(model: M, backward: bool) -> Self {
        Directed { model, backward }
    }

    /// The model's time at the engine's time `s` (and back: an involution).
    #[inline]
    fn time(&self, s: f64) -> f64 {
        if self.backward { -s } else { s }
    }
}

impl<M: Model> Model for Directed<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    type N = M::N;
    #[inline]
    fn dim(&self) -> M::N {
        self.model.dim()
    }
    fn state_names(&self) -> Vec<String> {
        self.model.state_names()
    }
    #[inline]
    fn rhs(&self, s: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        self.model.rhs(self.time(s), x, mode, dx);
        if self.backward {
            dx.neg_mut();
        }
    }
    #[inline]
    fn rhs_component(&self, s: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
        let v = self.model.rhs_component(self.time(s), x, mode, c)?;
        Some(if self.backward { -v } else { v })
    }
    fn guards(&self) -> Guards {
        // directions are in the direction of integration: nothing to swap
        self.model.guards()
    }
    #[inline]
    fn guard(&self, id: GuardId, s: f64, x: &State<M::N>, mode: &Mode) -> f64 {
        self.model.guard(id, self.time(s), x, mode)
    }
    #[inline]
    fn guard_gradient(&self, id: GuardId, s: f64, x: &State<M::N>, mode: &Mode, grad: &mut State<M::N>) -> Option<f64> {
        // ∂/∂s h(−s, x) = −∂h/∂t; the gradient in x is the same
        let dt = self.model.guard_gradient(id, self.time(s), x, mode, grad)?;
        Some(if self.backward { -dt } else { dt })
    }
    fn initial_memory(&self, s0: f64, x0: &State<M::N>) -> Vec<i64> {
        self.model.initial_memory(self.time(s0), x0)
    }
    fn reset(&self, id: GuardId, s: f64, x: &mut State<M::N>, memory: &mut [i64], mode: &Mode) {
        // the model's map as it wrote it: a backward run applies the same
        // jump (to undo an impact, a backward model gives the inverse map)
        self.model.reset(id, self.time(s), x, memory, mode);
    }
    #[inline]
    fn jacobian(&self, s: f64, x: &State<M::N>, mode: &Mode, jac: &mut OMatrix<f64, M::N, M::N>) -> bool
    where
        DefaultAllocator: Allocator<M::N, M::N>,
    {
        let given = self.model.jacobian(self.time(s), x, mode, jac);
        if given && self.backward {
            jac.neg_mut();
        }
        given
    }
    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        // −f has the band of f
        self.model.jacobian_bandwidth()
    }
}

/// `e` with its time mapped by `f` (the engine's time to the user's).
pub(crate) fn map_error_time(mut e: RunError, f: impl Fn(f64) -> f64) -> RunError {
    run_error_time!(&mut e, t => *t = f(*t));
    e
}

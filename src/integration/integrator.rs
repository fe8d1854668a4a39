//! The stepper: advances a model one accepted step at a time.
//!
//! This is the piece the event engine drives. After each [`Integrator::step`]
//! the caller sees the accepted step `[t_prev, t]`, may ask for its dense
//! output ([`Integrator::dense`], built lazily, so a run that never looks
//! between steps never pays for it), and may [`Integrator::restart`] from a
//! new time, state and mode (after an event) while keeping the step size.
//! Nothing in here allocates after construction.

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::error::{RunError, SetupError};
use crate::integration::Stats;
use crate::integration::controller::Controller;
use crate::integration::dense::DenseStep;
use crate::integration::method::{Field, Method, Scheme, Step, Stepper, Tolerances};
use crate::model::{Mode, Model, State};
use crate::options::Options;

/// Consecutive non-finite trial steps tolerated (each cuts `h` by the
/// controller's `fac_min`) before the model is blamed.
const MAX_NON_FINITE_RETRIES: usize = 30;

/// Smallest relative tolerance accepted (10 machine epsilons).
const MIN_RTOL: f64 = 10.0 * f64::EPSILON;

/// Why the integrator could not start: its options (nothing was evaluated)
/// or the model's field at `t0`.
#[derive(Debug)]
pub(crate) enum StartError {
    Setup(SetupError),
    Run(RunError),
}

/// The tolerance checks (and RK4's fixed step) of [`Integrator::new`], also
/// run by the engine before it evaluates anything of the model.
pub(crate) fn check_tolerances(method: Method, opts: &Options, x0: &[f64]) -> Result<(Vec<f64>, Vec<f64>), SetupError> {
    let n = x0.len();
    let rtol = opts.rtol.expand(n, "rtol", true)?;
    let atol = opts.atol.expand(n, "atol", true)?;
    if let Some(component) = (0..n).find(|&i| rtol[i] == 0.0 && atol[i] == 0.0) {
        return Err(SetupError::InvalidTolerance { what: "rtol and atol (both zero)", component, value: 0.0 });
    }
    // Hairer's codes refuse rtol below ~10 ulp: the error estimate is
    // then rounding noise and no step is ever accepted
    if let Some(component) = (0..n).find(|&i| rtol[i] > 0.0 && rtol[i] < MIN_RTOL) {
        return Err(SetupError::InvalidTolerance {
            what: "rtol (below 10 machine epsilons, 2.2e-15: unattainable)",
            component,
            value: rtol[component],
        });
    }
    // pure relative control has no scale at all when the whole state
    // is exactly zero (the starting step would be 0/0)
    if n > 0 && (0..n).all(|i| atol[i] == 0.0 && x0[i] == 0.0) {
        return Err(SetupError::InvalidTolerance {
            what: "atol (zero while the whole initial state is zero: relative control has no scale)",
            component: 0,
            value: 0.0,
        });
    }
    if method == Method::Rk4 && opts.fixed_step.is_none() {
        return Err(SetupError::InvalidStep { what: "fixed_step (RK4 needs one)", value: f64::NAN });
    }
    Ok((rtol, atol))
}

/// The smallest step relative to the run's span: a positive floor even at
/// t = 0, so that no step has length zero (a run needing steps this small
/// would need ~10^20 of them).
const SPAN_FLOOR: f64 = 1e-5 * f64::EPSILON;

/// `sqrt(Σ v_i²)` without overflow or underflow in the squares
/// (infinite only if some `v_i` is).
fn robust_norm(v: impl Iterator<Item = f64> + Clone) -> f64 {
    let m = v.clone().fold(0.0_f64, |m, x| m.max(x.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    m * v.map(|x| (x / m) * (x / m)).sum::<f64>().sqrt()
}

/// An explicit Runge–Kutta integrator for one model and one method.
pub(crate) struct Integrator<M, S>
where
    M: Model,
    S: Stepper<M> + ?Sized,
    DefaultAllocator: Allocator<M::N>,
{
    model: M,
    mode: Mode,
    /// Boxed so that `S` may be a trait object (the event engine's
    /// [`DynStepper`](crate::integration::method::DynStepper)).
    scheme: Box<S>,
    /// The scheme's method and whether it has an error estimate, read once
    /// (no call through the trait object per step).
    method: Method,
    adaptive: bool,
    dense_starts_with_field: bool,
    tol: Tolerances,
    controller: Controller,
    max_step: f64,
    min_step: f64,
    max_steps: usize,
    fixed_step: Option<f64>,
    /// Start of the run (for the step floor relative to the span).
    t_init: f64,

    t: f64,
    x: State<M::N>,
    f: State<M::N>,
    t_prev: f64,
    x_prev: State<M::N>,
    f_prev: State<M::N>,
    /// Proposed size of the next step.
    h_next: f64,

    x_trial: State<M::N>,
    f_trial: State<M::N>,
    dense: DenseStep<M::N>,
    dense_ready: bool,
    stats: Stats,
    attempts: usize,
}

/// A restart point must be finite (the caller's state, or the engine's).
fn check_restart_point<N: Dim>(t_now: f64, t: f64, x: &State<N>) -> Result<(), RunError>
where
    DefaultAllocator: Allocator<N>,
{
    if !t.is_finite() {
        return Err(RunError::Internal { t: t_now, what: "restart at a non-finite time" });
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(component) => Err(RunError::NonFiniteState { t, component, value: x[component] }),
        None => Ok(()),
    }
}

impl<M, S> Integrator<M, S>
where
    M: Model,
    S: Scheme<M::N>,
    DefaultAllocator: Allocator<M::N>,
{
    /// [`Integrator::with_stepper`] with a fresh `S`.
    pub(crate) fn new(model: M, mode: Mode, t0: f64, x0: State<M::N>, opts: &Options) -> Result<Self, StartError> {
        let scheme = Box::new(S::new(model.dim()));
        Self::with_stepper(model, scheme, mode, t0, x0, opts)
    }
}

impl<M, S> Integrator<M, S>
where
    M: Model,
    S: Stepper<M> + ?Sized,
    DefaultAllocator: Allocator<M::N>,
{
    /// Set up at `(t0, x0)` with the given mode and method: evaluates `f(t0, x0)` and
    /// picks the first step. The span, the initial state and the step
    /// options are checked by the caller (`events::start`, the one place for
    /// setup checks); the tolerances are expanded here (and fail as a
    /// [`StartError::Setup`] if the caller did not check them).
    pub(crate) fn with_stepper(
        model: M,
        scheme: Box<S>,
        mode: Mode,
        t0: f64,
        x0: State<M::N>,
        opts: &Options,
    ) -> Result<Self, StartError> {
        let dim = model.dim();
        let (rtol, atol) = check_tolerances(scheme.method(), opts, x0.as_slice()).map_err(StartError::Setup)?;
        let (fac_min, fac_max, beta) = scheme.controller();
        let zero = || State::<M::N>::zeros_generic(dim, U1);
        let mut this = Integrator {
            controller: Controller::new(scheme.control_order(), fac_min, fac_max, beta),
            method: scheme.method(),
            adaptive: scheme.adaptive(),
            dense_starts_with_field: scheme.dense_starts_with_field(),
            scheme,
            tol: Tolerances { rtol, atol },
            max_step: opts.max_step,
            min_step: opts.min_step,
            max_steps: opts.max_steps,
            fixed_step: opts.fixed_step,
            t_init: t0,
            t: t0,
            f: zero(),
            t_prev: t0,
            x_prev: x0.clone(),
            f_prev: zero(),
            h_next: 0.0,
            x_trial: zero(),
            f_trial: zero(),
            dense: DenseStep::new(dim),
            dense_ready: false,
            stats: Stats::ZERO,
            attempts: 0,
            x: x0,
            model,
            mode,
        };
        this.eval_derivative_at_current().map_err(StartError::Run)?;
        this.h_next = match (opts.fixed_step, opts.first_step) {
            (Some(h), _) => h,
            (None, Some(h)) => h.min(this.max_step),
            (None, None) => this.initial_step(),
        };
        if this.h_next.is_nan() || this.h_next <= 0.0 {
            // the starting-step norms overflowed: the field is too large
            // for any representable step at this tolerance
            return Err(StartError::Run(RunError::StepSizeUnderflow {
                t: t0,
                h: this.h_next,
                h_min: f64::MIN_POSITIVE,
            }));
        }
        Ok(this)
    }

    /// `f(t, x)` at the current point into `self.f`, which must be finite.
    fn eval_derivative_at_current(&mut self) -> Result<(), RunError> {
        let mut field = Field { model: &self.model, mode: &self.mode, evals: &mut self.stats.rhs_evals };
        field.eval(self.t, &self.x, &mut self.f);
        match self.f.iter().position(|v| !v.is_finite()) {
            Some(component) => Err(RunError::NonFiniteDerivative { t: self.t, component }),
            None => Ok(()),
        }
    }

    /// Hairer's starting step (`hinit` of `dopri5.f`): a first guess from
    /// `‖x‖/‖f‖`, one explicit Euler step to estimate the second derivative,
    /// then `h = (0.01 / max(‖f‖, ‖f'‖))^(1/q)`, bounded by `100·h0` and
    /// `max_step`. Norms are sums of `(v_i / sc_i)²`, `sc_i = atol_i + rtol_i·|x_i|`.
    fn initial_step(&mut self) -> f64 {
        let n = self.x.len();
        let tol = &self.tol;
        // a component without scale (atol = 0 at x = 0) carries no
        // information for the starting step: it is left out of the norms
        let unscaled = |i: usize, x: f64| tol.atol[i] + tol.rtol[i] * x.abs();
        let sc = |i: usize, x: f64| {
            let s = unscaled(i, x);
            if s > 0.0 { s } else { f64::INFINITY }
        };
        // norms computed without squaring overflow: a field of 1e200 at
        // atol 1e-9 gives a tiny h0 (and a step-size underflow that says
        // so), not inf/inf = NaN
        let (x, f) = (&self.x, &self.f);
        let dnf = robust_norm((0..n).map(|i| f[i] / sc(i, x[i])));
        let dny = robust_norm((0..n).map(|i| x[i] / sc(i, x[i])));
        let h0 = if dnf <= 1e-5 || dny <= 1e-5 { 1e-6 } else { dny / dnf * 0.01 }.min(self.max_step);
        if h0.is_nan() || h0 <= 0.0 || !h0.is_finite() {
            return h0;
        }
        for i in 0..n {
            self.x_trial[i] = self.x[i] + h0 * self.f[i];
        }
        let mut field = Field { model: &self.model, mode: &self.mode, evals: &mut self.stats.rhs_evals };
        field.eval(self.t + h0, &self.x_trial, &mut self.f_trial);
        let (x, f, f1) = (&self.x, &self.f, &self.f_trial);
        let der2 = robust_norm((0..n).map(|i| (f1[i] - f[i]) / sc(i, x[i])));
        let der_max = (der2 / h0).max(dnf);
        let h1 = if !der_max.is_finite() {
            // The Euler probe left the model's domain: start tiny, the step
            // loop shrinks further if it must.
            h0 * 1e-3
        } else if der_max <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / der_max).powf(1.0 / self.scheme.control_order())
        };
        (100.0 * h0).min(h1).min(self.max_step)
    }

    /// The smallest step allowed at the current time before `t_stop`.
    fn step_floor(&self, t_stop: f64) -> f64 {
        self.min_step
            .max(10.0 * f64::EPSILON * self.t.abs())
            .max(SPAN_FLOOR * (t_stop - self.t_init).abs())
            .max(f64::MIN_POSITIVE)
    }

    /// Take one accepted step, never past `t_stop` (the step is shortened to
    /// end exactly on it when it would come within 1 % of it).
    pub(crate) fn step(&mut self, t_stop: f64) -> Result<(), RunError> {
        if t_stop <= self.t || t_stop.is_nan() {
            return Err(RunError::Internal { t: self.t, what: "step towards an end at or before the current time" });
        }
        // Consecutive trial steps with non-finite stages, and the component
        // that went bad last: if the step shrinks to nothing while the model
        // keeps returning NaN, the model is the cause, not the step size.
        let mut non_finite = 0;
        let mut bad_component = 0;
        let mut rejected_here = false;
        loop {
            if self.attempts >= self.max_steps {
                return Err(RunError::TooManySteps { t: self.t, max_steps: self.max_steps });
            }
            let remaining = t_stop - self.t;
            let h_min = self.step_floor(t_stop);
            let h_wanted = match self.fixed_step {
                Some(h) => h,
                None => self.h_next.min(self.max_step),
            };
            // A proposal below the floor that no rejection produced (a
            // starting step from a state at ~0, a restart after an event)
            // is raised to the floor; only rejections down to it fail.
            let h_wanted = if h_wanted < h_min && non_finite == 0 && !rejected_here && self.fixed_step.is_none() {
                h_min
            } else {
                h_wanted
            };
            if h_wanted < h_min && remaining > h_wanted {
                if non_finite > 0 {
                    return Err(RunError::NonFiniteDerivative { t: self.t, component: bad_component });
                }
                return Err(RunError::StepSizeUnderflow { t: self.t, h: h_wanted, h_min });
            }
            let slack = if self.fixed_step.is_some() { 1.0 + 1e-9 } else { 1.01 };
            let clamped = self.t + slack * h_wanted >= t_stop;
            // The step actually taken is the representable difference
            // t_new − t: the stages, the error estimate and the dense output
            // all use that h, so the step covers exactly [t, t_new] however
            // far t is from 0 (with h_wanted itself the interpolant would
            // be off by the rounding of t + h, the same way every step).
            let t_new = if clamped { t_stop } else { self.t + h_wanted };
            let h = t_new - self.t;

            self.attempts += 1;
            let mut field = Field { model: &self.model, mode: &self.mode, evals: &mut self.stats.rhs_evals };
            let from = Step { t: self.t, h, x: &self.x, f0: &self.f };
            let err = self.scheme.attempt(&mut field, from, &self.tol, &mut self.x_trial);
            // an infinite error with finite stages is just a very bad step
            // (the scaled error overflowed): shrink, not the model's fault
            let finite = !err.is_nan() && self.x_trial.iter().all(|v| v.is_finite());
            if !finite {
                self.stats.rejected += 1;
                if let Some((row, column)) = self.scheme.non_finite_jacobian() {
                    // the Jacobian at this point is reused on every retry
                    // from it: no smaller step helps
                    return Err(RunError::NonFiniteJacobian { t: self.t, row, column });
                }
                non_finite += 1;
                bad_component = self.x_trial.iter().position(|v| !v.is_finite()).unwrap_or(0);
                if non_finite > MAX_NON_FINITE_RETRIES || self.fixed_step.is_some() {
                    return Err(RunError::NonFiniteDerivative { t: self.t, component: bad_component });
                }
                self.h_next = self.controller.reject_non_finite(h);
                continue;
            }
            let accept = !self.adaptive || self.fixed_step.is_some() || err <= 1.0;
            if !accept {
                rejected_here = true;
                self.stats.rejected += 1;
                self.h_next =
                    if err.is_finite() { self.controller.reject(h, err) } else { self.controller.reject_non_finite(h) };
                continue;
            }

            self.scheme.finish(&mut field, t_new, &self.x_trial, &mut self.f_trial);
            if let Some(component) = self.f_trial.iter().position(|v| !v.is_finite()) {
                return Err(RunError::NonFiniteDerivative { t: t_new, component });
            }
            if self.fixed_step.is_none() {
                let proposal = self.controller.accept(h, err);
                // A step cut short to land on t_stop says little about the
                // field: keep the longer of the two proposals, so that an
                // output time or an event does not collapse the step size.
                self.h_next = if clamped { proposal.max(h_wanted) } else { proposal };
            }
            std::mem::swap(&mut self.x_prev, &mut self.x);
            std::mem::swap(&mut self.x, &mut self.x_trial);
            std::mem::swap(&mut self.f_prev, &mut self.f);
            std::mem::swap(&mut self.f, &mut self.f_trial);
            self.t_prev = self.t;
            self.t = t_new;
            self.dense_ready = false;
            self.stats.steps += 1;
            return Ok(());
        }
    }

    /// The dense output of the last accepted step (built on first request;
    /// DOP853 spends 3 RHS evaluations on it, the others none).
    ///
    /// Before the first step it is an empty interpolant.
    pub(crate) fn dense(&mut self) -> &DenseStep<M::N> {
        if !self.dense_ready && self.stats.steps > 0 {
            let before = self.stats.rhs_evals;
            let mut field = Field { model: &self.model, mode: &self.mode, evals: &mut self.stats.rhs_evals };
            let from = Step { t: self.t_prev, h: self.t - self.t_prev, x: &self.x_prev, f0: &self.f_prev };
            self.scheme.dense(&mut field, from, (&self.x, &self.f), &mut self.dense);
            self.stats.dense_evals += self.stats.rhs_evals - before;
            self.dense_ready = true;
        }
        &self.dense
    }

    /// Build the dense output of the last accepted step if not yet built
    /// (then read it with [`Integrator::dense_ref`]).
    pub(crate) fn ensure_dense(&mut self) {
        let _ = self.dense();
    }

    /// The dense output of the last accepted step, as built by
    /// [`Integrator::ensure_dense`] or [`Integrator::dense`] (empty or stale
    /// otherwise).
    pub(crate) fn dense_ref(&self) -> &DenseStep<M::N> {
        &self.dense
    }

    /// Derivative at the start of the last accepted step.
    pub(crate) fn derivative_prev(&self) -> &State<M::N> {
        &self.f_prev
    }

    /// Restart from a new point and mode with the derivative already known
    /// (the event engine computed it while classifying): no RHS evaluation.
    pub(crate) fn restart_with_derivative(
        &mut self,
        t: f64,
        x: &State<M::N>,
        mode: &Mode,
        f: &State<M::N>,
    ) -> Result<(), RunError> {
        if x.len() != self.x.len() || f.len() != self.x.len() {
            return Err(RunError::Internal { t: self.t, what: "restart state of the wrong dimension" });
        }
        check_restart_point(self.t, t, x)?;
        if let Some(component) = f.iter().position(|v| !v.is_finite()) {
            return Err(RunError::NonFiniteDerivative { t, component });
        }
        self.t = t;
        self.x.copy_from(x);
        self.f.copy_from(f);
        self.mode.replace_with(mode);
        // the field may differ at the same point in the new mode or memory
        self.scheme.forget();
        self.dense_ready = false;
        Ok(())
    }

    /// Restart from a new point and mode (after an event): evaluates the
    /// new derivative and keeps the current step-size proposal, so that the
    /// step does not collapse after an event. The last step's dense output
    /// must be read before: it is invalid afterwards.
    pub(crate) fn restart(&mut self, t: f64, x: &State<M::N>, mode: &Mode) -> Result<(), RunError> {
        if x.len() != self.x.len() {
            return Err(RunError::Internal { t: self.t, what: "restart state of the wrong dimension" });
        }
        check_restart_point(self.t, t, x)?;
        self.t = t;
        self.x.copy_from(x);
        self.mode.replace_with(mode);
        // the field may differ at the same point in the new mode or memory
        self.scheme.forget();
        self.dense_ready = false;
        self.eval_derivative_at_current()
    }

    /// Replace the proposal for the next step (the event engine does this
    /// after a change of mode, see `engine`).
    pub(crate) fn set_proposed_step(&mut self, h: f64) {
        if h > 0.0 && h.is_finite() {
            self.h_next = h.min(self.max_step);
        }
    }

    /// Hairer's starting-step estimate at the current point (one RHS
    /// evaluation), for a restart into a field not seen before.
    pub(crate) fn estimate_initial_step(&mut self) -> f64 {
        self.initial_step()
    }

    /// Current time (end of the last accepted step).
    pub(crate) fn t(&self) -> f64 {
        self.t
    }
    /// Current state.
    pub(crate) fn x(&self) -> &State<M::N> {
        &self.x
    }
    /// Derivative at the current state.
    pub(crate) fn derivative(&self) -> &State<M::N> {
        &self.f
    }
    /// Start of the last accepted step.
    pub(crate) fn t_prev(&self) -> f64 {
        self.t_prev
    }
    /// State at the start of the last accepted step.
    pub(crate) fn x_prev(&self) -> &State<M::N> {
        &self.x_prev
    }
    /// The step size the controller proposes next.
    pub(crate) fn proposed_step(&self) -> f64 {
        self.h_next
    }
    /// Whether a step has been accepted (the last step exists).
    pub(crate) fn has_stepped(&self) -> bool {
        self.stats.steps > 0
    }
    /// Counters so far.
    pub(crate) fn stats(&self) -> Stats {
        let (jacobians, factorizations) = self.scheme.linear_algebra();
        Stats { jacobians, factorizations, ..self.stats }
    }
    /// The current mode.
    pub(crate) fn mode(&self) -> &Mode {
        &self.mode
    }

    /// The method this integrator steps with.
    pub(crate) fn method(&self) -> Method {
        self.method
    }

    /// Whether the method's dense output starts every step with the
    /// field's slope ([`Scheme::DENSE_STARTS_WITH_FIELD`](crate::integration::method::Scheme::DENSE_STARTS_WITH_FIELD)).
    pub(crate) fn dense_starts_with_field(&self) -> bool {
        self.dense_starts_with_field
    }
}

#[cfg(test)]
mod tests {
    //! The integrator alone (crate-private): the local order of each
    //! scheme's dense output, and restarts from bad points.
    //!
    //! One step of size h from the exact solution; the interpolant at an
    //! interior point differs from the exact solution by O(h^(q+1)), q the
    //! order of the continuous extension: q = 3 for RK4's cubic Hermite, 4
    //! for DP5's quartic, 7 for DOP853.

    use super::*;
    use crate::integration::method::{Dop853, Dopri5, Rk4, Rodas5P, Ros4};
    use nalgebra::{Const, SVector};

    /// x'' + ω0² x = F cos(Ω t) (as in `filippov-problems`, which unit
    /// tests cannot use: it links its own copy of this crate).
    #[derive(Clone, Copy)]
    struct ForcedOscillator {
        omega0: f64,
        force: f64,
        omega: f64,
    }

    impl ForcedOscillator {
        /// Exact solution from `x(0) = x0`, `x'(0) = 0`.
        fn exact(&self, t: f64, x0: f64) -> [f64; 2] {
            let a = self.force / (self.omega0.powi(2) - self.omega.powi(2));
            let c = x0 - a;
            [
                c * (self.omega0 * t).cos() + a * (self.omega * t).cos(),
                -c * self.omega0 * (self.omega0 * t).sin() - a * self.omega * (self.omega * t).sin(),
            ]
        }
    }

    impl Model for ForcedOscillator {
        type N = Const<2>;
        fn dim(&self) -> Const<2> {
            Const
        }
        fn rhs(&self, t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
            dx[0] = x[1];
            dx[1] = self.force * (self.omega * t).cos() - self.omega0 * self.omega0 * x[0];
        }
    }

    const MODEL: ForcedOscillator = ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 };

    fn observed_orders(h: &[f64], err: &[f64]) -> Vec<f64> {
        h.windows(2).zip(err.windows(2)).map(|(h, e)| (e[0] / e[1]).ln() / (h[0] / h[1]).ln()).collect()
    }

    /// Max over interior fractions of |interpolant − exact| after one step of size h.
    fn local_dense_error<S: Scheme<Const<2>>>(h: f64) -> f64 {
        let opts = Options::default().fixed_step(h);
        let mut integ = Integrator::<_, S>::new(MODEL, Mode::smooth(), 0.0, SVector::from([0.5, 0.0]), &opts).unwrap();
        integ.step(h).unwrap();
        let dense = integ.dense();
        [0.1, 0.3, 0.5, 0.7, 0.9]
            .iter()
            .map(|&th| {
                let t = th * h;
                let exact = MODEL.exact(t, 0.5);
                let x = dense.eval(t);
                (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs())
            })
            .fold(0.0, f64::max)
    }

    fn check<S: Scheme<Const<2>>>(name: &str, q: f64, h: &[f64]) {
        let err: Vec<f64> = h.iter().map(|&h| local_dense_error::<S>(h)).collect();
        let orders = observed_orders(h, &err);
        println!("{name}: h = {h:?}, err = {err:?}, local orders = {orders:.3?} (expected {})", q + 1.0);
        for o in orders {
            assert!((o - (q + 1.0)).abs() < 0.35, "{name}: local dense order {o:.3}, expected {}", q + 1.0);
        }
    }

    #[test]
    fn rk4_dense_is_third_order() {
        check::<Rk4<Const<2>>>("rk4", 3.0, &[0.025, 0.0125, 0.00625, 0.003125]);
    }

    #[test]
    fn dopri5_dense_is_fourth_order() {
        check::<Dopri5<Const<2>>>("dp5", 4.0, &[0.2, 0.1, 0.05, 0.025]);
    }

    #[test]
    fn dop853_dense_is_seventh_order() {
        check::<Dop853<Const<2>>>("dop853", 7.0, &[0.4, 0.2, 0.1, 0.05]);
    }

    /// `Rodas5P`'s interpolant does not start with the field's slope; the
    /// event engine reads a guard that departs from its surface at a step's
    /// start on `p(θ) + θ(1 − θ)²·e`, `e = h·f0 − p'(0)`
    /// (`Engine::start_slope_fix`). Checked here, one step from the exact
    /// solution: `e` is O(h⁵) (the interpolant's slope error at θ = 0 is
    /// that of an order-4 continuous extension), so the corrected trace
    /// keeps the interpolant's local order 5, and `Rodas5P`'s interpolant
    /// itself is of local order 5 (dense order 4).
    #[test]
    fn rodas5p_dense_and_its_start_slope_correction_are_fourth_order() {
        let h = [0.2, 0.1, 0.05, 0.025];
        let (mut dense_err, mut fixed_err, mut slope_err) = (vec![], vec![], vec![]);
        for &h in &h {
            let opts = Options::default().fixed_step(h);
            let x0 = SVector::from([0.5, 0.0]);
            let mut integ = Integrator::<_, Rodas5P<Const<2>>>::new(MODEL, Mode::smooth(), 0.0, x0, &opts).unwrap();
            integ.step(h).unwrap();
            let f0 = *integ.derivative_prev();
            let dense = integ.dense().clone();
            let r = dense.coefficients();
            let e = f0 * h - (r[1] + r[2]);
            let (mut d, mut c) = (0.0_f64, 0.0_f64);
            for th in [0.1, 0.3, 0.5, 0.7, 0.9] {
                let exact = SVector::from(MODEL.exact(th * h, 0.5));
                let mut x = dense.eval(th * h);
                d = d.max((x - exact).amax());
                x.axpy(th * (1.0 - th) * (1.0 - th), &e, 1.0);
                c = c.max((x - exact).amax());
            }
            dense_err.push(d);
            fixed_err.push(c);
            slope_err.push(e.amax());
        }
        for (name, err) in [("dense", &dense_err), ("corrected", &fixed_err), ("h·f0 − p'(0)", &slope_err)] {
            let orders = observed_orders(&h, err);
            let shown: Vec<String> = err.iter().map(|v| format!("{v:.3e}")).collect();
            println!("rodas5p {name}: err = {shown:?}, local orders = {orders:.3?} (expected 5)");
            // (as `check`: 0.35 around the order, which the asymptotic
            // regime of these step sizes reaches)
            for o in orders {
                assert!((o - 5.0).abs() < 0.35, "rodas5p {name}: local order {o:.3}, expected 5");
            }
        }
    }

    /// x'' = −x.
    struct Oscillator;

    impl Model for Oscillator {
        type N = Const<2>;
        fn dim(&self) -> Const<2> {
            Const
        }
        fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
            dx[0] = x[1];
            dx[1] = -x[0];
        }
    }

    /// A restart at the very point of the last Jacobian (an event at a
    /// step's start, a caller's change of the memory there) may change the
    /// field there: the Rosenbrock methods form the Jacobian again instead
    /// of reusing the one kept for retries from that point.
    #[test]
    fn a_restart_at_the_jacobians_point_forms_it_again() {
        fn jacobians<S: Scheme<Const<2>>>() -> (usize, usize) {
            let opts = Options::default().fixed_step(0.1);
            let x0 = SVector::from([0.5, 0.0]);
            let mut integ = Integrator::<_, S>::new(MODEL, Mode::smooth(), 0.0, x0, &opts).unwrap();
            integ.step(1.0).unwrap();
            let once = integ.stats().jacobians;
            integ.restart(0.0, &x0, &Mode::smooth()).unwrap();
            integ.step(1.0).unwrap();
            (once, integ.stats().jacobians)
        }
        assert_eq!(jacobians::<Ros4<Const<2>>>(), (1, 2));
        assert_eq!(jacobians::<Rodas5P<Const<2>>>(), (1, 2));
    }

    #[test]
    fn restart_with_a_non_finite_state_is_refused() {
        let x0 = SVector::from([1.0, 0.0]);
        let mut integ =
            Integrator::<_, Dopri5<_>>::new(Oscillator, Mode::smooth(), 0.0, x0, &Options::default()).unwrap();
        integ.step(1.0).unwrap();
        let bad = SVector::from([f64::NAN, 0.0]);
        let e = integ.restart(0.5, &bad, &Mode::smooth()).unwrap_err();
        assert!(matches!(e, RunError::NonFiniteState { component: 0, .. }), "{e:?}");
        // a non-finite restart time is refused too, at the current (finite) time
        let e = integ.restart(f64::INFINITY, &x0, &Mode::smooth()).unwrap_err();
        assert!(matches!(e, RunError::Internal { .. }) && e.t().is_finite(), "{e:?}");
    }
}

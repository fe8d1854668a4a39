//! The model as the integrator sees it under a run's switching semantics.
//!
//! [`Switched`] wraps the user's model and is itself a [`Model`]:
//!
//! - **exact**: the mode is frozen; on surfaces where the motion slides it
//!   evaluates the Filippov sliding field. For `k` sliding surfaces it
//!   evaluates the model `k + 1` times, at `λ = −1` for all and with each
//!   `λ_j = +1` in turn, and solves for the multipliers that make every
//!   sliding guard stationary (`Σ_j ∂ḣ_i/∂λ_j μ_j = −ḣ_i`). The field is
//!   the matching convex combination of the evaluated fields: Filippov's
//!   convex combination for one surface, the codimension-k hull for several.
//!   A set-valued law (static friction) enters because the model reads
//!   `mode.is_sliding(i)` and uses its sticking law in these evaluations.
//! - **tanh(ε)**: `sgn(h)` of every switching surface becomes
//!   `tanh(h/ε)`, computed live; kinks are evaluated live.
//! - **naive**: `sgn(h)` and kinks evaluated live: no events.
//!
//! Every model evaluation is counted here, so the run's statistics report
//! true model calls (a sliding RHS is `k + 1` of them).

use std::cell::{Cell, RefCell};

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::guard::{Guard, GuardKind};
use crate::model::{Mode, Model, State};
use crate::options::Switching;

/// Scratch space of the wrapper (allocated once per run).
struct Scratch<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    mode: Mode,
    base: State<N>,
    sides: Vec<State<N>>,
    tmp: State<N>,
    sliding: Vec<usize>,
    r0: Vec<f64>,
    mat: Vec<f64>,
    alpha: Vec<f64>,
    /// Multipliers of the last sliding evaluation and where it was made.
    last_t: f64,
    last_x: State<N>,
    last_lambda: Vec<f64>,
}

/// The user's model under a run's switching semantics.
pub(crate) struct Switched<'a, M: Model>
where
    DefaultAllocator: Allocator<M::N>,
{
    model: &'a M,
    guards: &'a [Guard],
    semantics: Switching,
    evals: Cell<usize>,
    scratch: RefCell<Scratch<M::N>>,
}

impl<'a, M: Model> Switched<'a, M>
where
    DefaultAllocator: Allocator<M::N>,
{
    pub(crate) fn new(model: &'a M, guards: &'a [Guard], semantics: Switching) -> Self {
        let dim = model.dim();
        let z = || State::<M::N>::zeros_generic(dim, U1);
        let m = guards.len();
        Switched {
            model,
            guards,
            semantics,
            evals: Cell::new(0),
            scratch: RefCell::new(Scratch {
                mode: Mode::from_signs(vec![1.0; m]),
                base: z(),
                sides: Vec::new(),
                tmp: z(),
                sliding: Vec::with_capacity(m),
                r0: Vec::new(),
                mat: Vec::new(),
                alpha: Vec::new(),
                last_t: f64::NAN,
                last_x: z(),
                last_lambda: Vec::new(),
            }),
        }
    }

    /// Model evaluations so far.
    pub(crate) fn model_evals(&self) -> usize {
        self.evals.get()
    }

    /// One counted model evaluation in the given mode.
    #[inline]
    pub(crate) fn eval_model(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        self.evals.set(self.evals.get() + 1);
        self.model.rhs(t, x, mode, dx);
    }

    /// Guard `i` at `(t, x)`.
    #[inline]
    pub(crate) fn guard(&self, i: usize, t: f64, x: &State<M::N>, mode: &Mode) -> f64 {
        self.model.guard(i, t, x, mode)
    }

    /// Rate of change of guard `i` along the field `f` at `(t, x)`:
    /// `∇h·f` exactly for affine guards, else a central difference along
    /// `(1, f)` in `(t, x)` (error O(δ²), δ ~ ε^(1/3)).
    pub(crate) fn rate(
        &self,
        i: usize,
        t: f64,
        x: &State<M::N>,
        f: &State<M::N>,
        mode: &Mode,
        tmp: &mut State<M::N>,
    ) -> f64 {
        if let Some(g) = &self.guards[i].gradient {
            return g.iter().map(|&(j, c)| c * f[j]).sum();
        }
        let fmax = f.amax().max(1.0);
        let delta = 6e-6 * (1.0 + t.abs()) / fmax;
        tmp.copy_from(x);
        tmp.axpy(delta, f, 1.0);
        let hp = self.model.guard(i, t + delta, tmp, mode);
        tmp.copy_from(x);
        tmp.axpy(-delta, f, 1.0);
        let hm = self.model.guard(i, t - delta, tmp, mode);
        (hp - hm) / (2.0 * delta)
    }

    /// The sliding field at `(t, x)` for the surfaces marked sliding in
    /// `mode` (costs `k + 1` model evaluations) into `dx`; the multipliers
    /// `λ` (in the order of the guard indices) are kept for
    /// [`Switched::cached_lambda`]. Returns false (and NaN in `dx`) if the
    /// multiplier system is singular.
    pub(crate) fn sliding_field(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) -> bool {
        let mut s = self.scratch.borrow_mut();
        let s = &mut *s;
        s.sliding.clear();
        s.sliding.extend((0..mode.len()).filter(|&i| mode.is_sliding(i)));
        let k = s.sliding.len();
        s.mode.copy_from(mode);
        for &j in &s.sliding {
            s.mode.set_sgn(j, -1.0);
        }
        while s.sides.len() < k {
            s.sides.push(s.base.clone());
        }
        s.r0.resize(k, 0.0);
        s.mat.resize(k * k, 0.0);
        s.alpha.resize(k, 0.0);

        self.eval_model(t, x, &s.mode, &mut s.base);
        for a in 0..k {
            s.r0[a] = self.rate(s.sliding[a], t, x, &s.base, &s.mode, &mut s.tmp);
        }
        let independent = s.sliding.iter().all(|&j| self.guards[j].independent && self.guards[j].gradient.is_some());
        if independent {
            // all multipliers at +1 at once: each only moves its own
            // components, so one evaluation gives every diagonal rate
            for &j in &s.sliding {
                s.mode.set_sgn(j, 1.0);
            }
            if s.sides.is_empty() {
                s.sides.push(s.base.clone());
            }
            self.eval_model(t, x, &s.mode, &mut s.sides[0]);
            dx.copy_from(&s.base);
            s.last_lambda.clear();
            let mut ok = true;
            for a in 0..k {
                let j = s.sliding[a];
                let r1 = self.rate(j, t, x, &s.sides[0], &s.mode, &mut s.tmp);
                let d = r1 - s.r0[a];
                ok &= d != 0.0 && d.is_finite();
                let alpha = -s.r0[a] / d;
                if let Some(grad) = &self.guards[j].gradient {
                    for &(c, _) in grad {
                        dx[c] = s.base[c] + alpha * (s.sides[0][c] - s.base[c]);
                    }
                }
                s.last_lambda.push(2.0 * alpha - 1.0);
            }
            s.last_t = t;
            s.last_x.copy_from(x);
            if !ok {
                dx.fill(f64::NAN);
            }
            return ok;
        }
        for b in 0..k {
            let j = s.sliding[b];
            s.mode.set_sgn(j, 1.0);
            self.eval_model(t, x, &s.mode, &mut s.sides[b]);
            s.mode.set_sgn(j, -1.0);
            for a in 0..k {
                let r = self.rate(s.sliding[a], t, x, &s.sides[b], &s.mode, &mut s.tmp);
                // ∂ḣ_a/∂μ_b with λ_b = −1 + μ_b: the two evaluations are 2 apart in λ.
                s.mat[a * k + b] = r - s.r0[a];
            }
        }
        // mat·α = −r0 with α_b = μ_b/2 the convex weight of side + of surface b.
        for a in 0..k {
            s.alpha[a] = -s.r0[a];
        }
        let ok = solve_in_place(k, &mut s.mat, &mut s.alpha);
        dx.copy_from(&s.base);
        for b in 0..k {
            let alpha = s.alpha[b];
            let (base, side) = (&s.base, &s.sides[b]);
            for (d, (fb, fs)) in dx.iter_mut().zip(base.iter().zip(side.iter())) {
                *d += alpha * (fs - fb);
            }
        }
        s.last_lambda.clear();
        s.last_lambda.extend(s.alpha[..k].iter().map(|a| 2.0 * a - 1.0));
        s.last_t = t;
        s.last_x.copy_from(x);
        if !ok {
            dx.fill(f64::NAN);
        }
        ok
    }

    /// The multipliers of the last sliding evaluation if it was made at
    /// exactly `(t, x)` (the integrator's last stage of an accepted step is
    /// at the step end, so this is usually free).
    pub(crate) fn cached_lambda(&self, t: f64, x: &State<M::N>, out: &mut Vec<f64>) -> bool {
        let s = self.scratch.borrow();
        if s.last_t == t && s.last_x == *x {
            out.clone_from(&s.last_lambda);
            true
        } else {
            false
        }
    }
}

impl<M: Model> Switched<'_, M>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// The RHS on a sliding surface, or under the tanh and naive semantics.
    #[inline(never)]
    fn rhs_switched(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        match self.semantics {
            Switching::Exact => {
                self.sliding_field(t, x, mode, dx);
            }
            Switching::Naive | Switching::Tanh(_) => {
                let mut s = self.scratch.borrow_mut();
                s.mode.copy_from(mode);
                for (i, g) in self.guards.iter().enumerate() {
                    let h = || self.model.guard(i, t, x, mode);
                    let v = match (g.kind, self.semantics) {
                        (GuardKind::Switching, Switching::Tanh(eps)) => (h() / eps).tanh(),
                        (GuardKind::Switching, _) => {
                            let h = h();
                            if h > 0.0 {
                                1.0
                            } else if h < 0.0 {
                                -1.0
                            } else {
                                0.0
                            }
                        }
                        (GuardKind::Kink, _) => {
                            if h() < 0.0 {
                                -1.0
                            } else {
                                1.0
                            }
                        }
                        (GuardKind::Terminal | GuardKind::Observer, _) => mode.sgn(i),
                    };
                    s.mode.set_sgn(i, v);
                }
                self.eval_model(t, x, &s.mode, dx);
            }
        }
    }
}

/// Gaussian elimination with partial pivoting on a small dense system
/// (`a` row-major k×k, `b` overwritten with the solution). False if singular.
fn solve_in_place(k: usize, a: &mut [f64], b: &mut [f64]) -> bool {
    for col in 0..k {
        let piv = (col..k).max_by(|&i, &j| a[i * k + col].abs().total_cmp(&a[j * k + col].abs())).unwrap_or(col);
        let scale = a.iter().map(|v| v.abs()).fold(0.0, f64::max);
        if a[piv * k + col].abs() <= 1e-14 * scale || a[piv * k + col].is_nan() {
            return false;
        }
        if piv != col {
            for c in 0..k {
                a.swap(piv * k + c, col * k + c);
            }
            b.swap(piv, col);
        }
        for r in col + 1..k {
            let f = a[r * k + col] / a[col * k + col];
            for c in col..k {
                a[r * k + c] -= f * a[col * k + c];
            }
            b[r] -= f * b[col];
        }
    }
    for r in (0..k).rev() {
        let mut v = b[r];
        for c in r + 1..k {
            v -= a[r * k + c] * b[c];
        }
        b[r] = v / a[r * k + r];
    }
    true
}

impl<M: Model> Model for Switched<'_, M>
where
    DefaultAllocator: Allocator<M::N>,
{
    type N = M::N;

    fn dim(&self) -> M::N {
        self.model.dim()
    }

    fn state_names(&self) -> Vec<String> {
        self.model.state_names()
    }

    fn jacobian(&self, t: f64, x: &State<M::N>, mode: &Mode, jac: &mut nalgebra::OMatrix<f64, M::N, M::N>) -> bool
    where
        DefaultAllocator: Allocator<M::N, M::N>,
    {
        // the model's Jacobian is that of its frozen-mode field: valid for an
        // exact run off the sliding surfaces; elsewhere finite differences
        self.semantics == Switching::Exact && !mode.any_sliding() && self.model.jacobian(t, x, mode, jac)
    }

    #[inline]
    fn rhs(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        // the hot path (exact, nothing sliding) stays small enough to inline
        if self.semantics == Switching::Exact && !mode.any_sliding() {
            self.eval_model(t, x, mode, dx);
        } else {
            self.rhs_switched(t, x, mode, dx);
        }
    }
}

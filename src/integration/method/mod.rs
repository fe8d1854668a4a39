//! Runge–Kutta methods: one module per method, tableau coefficients as named
//! constants beside the one step routine that uses them.
//!
//! A method implements [`Scheme`]: attempt a step from `(t, x)` with the
//! derivative `f0 = f(t, x)` already known, report the scaled error norm,
//! finish an accepted step (the derivative at the new point, free for FSAL
//! pairs), and build the dense output of the accepted step on demand.

pub(crate) mod dop853;
pub(crate) mod dopri5;
pub(crate) mod rk4;
pub(crate) mod ros4;

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::integration::dense::DenseStep;
use crate::model::{Mode, Model, State};

pub(crate) use dop853::Dop853;
pub(crate) use dopri5::Dopri5;
pub(crate) use rk4::Rk4;
pub(crate) use ros4::Ros4;

pub(crate) use crate::method::Method;

/// A model evaluation that counts itself: every RHS call of the solver goes
/// through here, so the statistics cannot drift from the truth.
pub(crate) struct Field<'a, M: Model>
where
    DefaultAllocator: Allocator<M::N>,
{
    pub(crate) model: &'a M,
    pub(crate) mode: &'a Mode,
    pub(crate) evals: &'a mut usize,
}

impl<M: Model> Field<'_, M>
where
    DefaultAllocator: Allocator<M::N>,
{
    #[inline(always)]
    pub(crate) fn eval(&mut self, t: f64, x: &State<M::N>, dx: &mut State<M::N>) {
        *self.evals += 1;
        self.model.rhs(t, x, self.mode, dx);
    }
}

impl<M: Model> Field<'_, M>
where
    DefaultAllocator: Allocator<M::N> + Allocator<M::N, M::N>,
{
    /// The model's own Jacobian, if it has one.
    pub(crate) fn jacobian(&mut self, t: f64, x: &State<M::N>, jac: &mut nalgebra::OMatrix<f64, M::N, M::N>) -> bool {
        self.model.jacobian(t, x, self.mode, jac)
    }
}

/// Error scale per component (opaque: built by the integrator from the options): `atol_i + rtol_i·max(|x_i|, |x_new_i|)` as in
/// Hairer's codes.
pub(crate) struct Tolerances {
    pub(crate) rtol: Vec<f64>,
    pub(crate) atol: Vec<f64>,
}

impl Tolerances {
    #[inline(always)]
    pub(crate) fn scale(&self, i: usize, x: f64, x_new: f64) -> f64 {
        // floored so that a component at exactly zero under pure relative
        // control (atol = 0) gives a huge error (the step shrinks, and the
        // run ends in a step-size underflow at that time), never 0/0 = NaN
        (self.atol[i] + self.rtol[i] * x.abs().max(x_new.abs())).max(f64::MIN_POSITIVE)
    }
}

/// One Runge–Kutta method. Implemented by [`Rk4`], [`Dopri5`], [`Dop853`], [`Ros4`].
pub(crate) trait Scheme<N: Dim>: Sized
where
    DefaultAllocator: Allocator<N>,
{
    /// Which [`Method`] this is.
    const METHOD: Method;
    /// Whether the method has an embedded error estimate.
    const ADAPTIVE: bool;
    /// Order `q` in the step-size law `h_new = h·(1/err)^(1/q)` and in the
    /// initial-step heuristic.
    const CONTROL_ORDER: f64;
    /// Default controller factors `(fac_min, fac_max, beta)` (Hairer's defaults).
    const CONTROLLER: (f64, f64, f64);

    /// Allocate the work vectors (once per run).
    fn new(n: N) -> Self;

    /// Attempt a step of size `h` from `(t, x)` with `f0 = f(t, x)`: write
    /// the new state to `x_new` and return the scaled error norm (0 for
    /// methods without an estimate). A non-finite return means a stage was
    /// not finite.
    #[allow(clippy::too_many_arguments)]
    fn attempt<M: Model<N = N>>(
        &mut self,
        f: &mut Field<'_, M>,
        t: f64,
        x: &State<N>,
        f0: &State<N>,
        h: f64,
        tol: &Tolerances,
        x_new: &mut State<N>,
    ) -> f64;

    /// After acceptance: the derivative at the new point into `f_new`.
    fn finish<M: Model<N = N>>(&mut self, f: &mut Field<'_, M>, t_new: f64, x_new: &State<N>, f_new: &mut State<N>);

    /// Jacobian evaluations and LU factorizations so far (implicit methods).
    fn linear_algebra(&self) -> (usize, usize) {
        (0, 0)
    }

    /// Build the dense output of the accepted step `[t, t + h]` (may cost
    /// RHS evaluations: DOP853 needs 3).
    #[allow(clippy::too_many_arguments)]
    fn dense<M: Model<N = N>>(
        &mut self,
        f: &mut Field<'_, M>,
        t: f64,
        h: f64,
        x: &State<N>,
        x_new: &State<N>,
        f0: &State<N>,
        f_new: &State<N>,
        out: &mut DenseStep<N>,
    );
}

/// `y = x + h·Σ a_j k_j` over the given terms, on contiguous slices (no
/// temporaries, same code for `SVector` and `DVector`).
#[inline(always)]
pub(crate) fn combine<N: Dim>(y: &mut State<N>, x: &State<N>, h: f64, terms: &[(f64, &State<N>)])
where
    DefaultAllocator: Allocator<N>,
{
    let ys = y.as_mut_slice();
    ys.copy_from_slice(x.as_slice());
    for &(a, k) in terms {
        let c = h * a;
        for (yi, ki) in ys.iter_mut().zip(k.as_slice()) {
            *yi += c * ki;
        }
    }
}

/// `y = h·Σ a_j k_j` (no base point), used for error estimates and dense
/// coefficients.
#[inline(always)]
pub(crate) fn weighted_sum<N: Dim>(y: &mut State<N>, h: f64, terms: &[(f64, &State<N>)])
where
    DefaultAllocator: Allocator<N>,
{
    let ys = y.as_mut_slice();
    ys.fill(0.0);
    for &(a, k) in terms {
        let c = h * a;
        for (yi, ki) in ys.iter_mut().zip(k.as_slice()) {
            *yi += c * ki;
        }
    }
}

/// The cubic Hermite interpolant of a step from its end values and
/// derivatives (third order): the dense output of RK4 and Ros4.
#[allow(clippy::too_many_arguments)]
pub(crate) fn hermite_dense<N: Dim>(
    out: &mut DenseStep<N>,
    t: f64,
    h: f64,
    x: &State<N>,
    x_new: &State<N>,
    f0: &State<N>,
    f_new: &State<N>,
) where
    DefaultAllocator: Allocator<N>,
{
    out.t0 = t;
    out.h = h;
    out.len = 4;
    hermite_head(out, x, x_new, f0, h);
    for i in 0..x.len() {
        out.r[3][i] = out.r[1][i] - h * f_new[i] - out.r[2][i];
    }
}

/// Hermite-type leading coefficients shared by all methods:
/// `r0 = x`, `r1 = Δ`, `r2 = h·f0 − Δ` (Hairer's `bspl`).
pub(crate) fn hermite_head<N: Dim>(out: &mut DenseStep<N>, x: &State<N>, x_new: &State<N>, f0: &State<N>, h: f64)
where
    DefaultAllocator: Allocator<N>,
{
    let n = x.len();
    for i in 0..n {
        let d = x_new[i] - x[i];
        out.r[0][i] = x[i];
        out.r[1][i] = d;
        out.r[2][i] = h * f0[i] - d;
    }
}

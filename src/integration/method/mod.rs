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
pub(crate) mod rodas5p;
pub(crate) mod ros4;
pub(crate) mod rosenbrock;

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::integration::dense::DenseStep;
use crate::model::{Mode, Model, State};

pub(crate) use dop853::Dop853;
pub(crate) use dopri5::Dopri5;
pub(crate) use rk4::Rk4;
pub(crate) use rodas5p::Rodas5P;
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

/// Where a step starts: `(t, x)` with `f0 = f(t, x)`, and its size `h`.
#[derive(Clone, Copy)]
pub(crate) struct Step<'a, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    pub(crate) t: f64,
    pub(crate) h: f64,
    pub(crate) x: &'a State<N>,
    pub(crate) f0: &'a State<N>,
}

/// One Runge–Kutta method. Implemented by [`Rk4`], [`Dopri5`], [`Dop853`],
/// and the Rosenbrock methods [`Ros4`], [`Rodas5P`].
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
    /// Whether the dense output starts a step with the field's slope: its
    /// θ-derivative at θ = 0 is `h·f(t, x)` (to rounding). True for every
    /// method but `Rodas5P`, whose stiffly accurate interpolant starts with
    /// `Δ + k_1` instead; the event engine then reads a guard that departs
    /// from its surface at the step's start with the field's slope
    /// (`events::search`, `Engine::start_slope_fix`).
    const DENSE_STARTS_WITH_FIELD: bool = true;

    /// Allocate the work vectors (once per run).
    fn new(n: N) -> Self;

    /// Attempt the step `from`: write the new state to `x_new` and return
    /// the scaled error norm (0 for methods without an estimate). A
    /// non-finite return means a stage was not finite.
    fn attempt<M: Model<N = N>>(
        &mut self,
        f: &mut Field<'_, M>,
        from: Step<'_, N>,
        tol: &Tolerances,
        x_new: &mut State<N>,
    ) -> f64;

    /// After acceptance: the derivative at the new point into `f_new`
    /// (default: one evaluation; free for FSAL pairs).
    fn finish<M: Model<N = N>>(&mut self, f: &mut Field<'_, M>, t_new: f64, x_new: &State<N>, f_new: &mut State<N>) {
        f.eval(t_new, x_new, f_new);
    }

    /// Jacobian evaluations and LU factorizations so far (implicit methods).
    fn linear_algebra(&self) -> (usize, usize) {
        (0, 0)
    }

    /// The field may have changed at the current point (a restart in
    /// another mode, or with other discrete memory, at the same `(t, x)`):
    /// drop what was kept from the field there (the Rosenbrock methods'
    /// Jacobian, otherwise reused on a retry from the same point).
    fn forget(&mut self) {}

    /// The first non-finite entry `(row, column)` of the Jacobian the last
    /// attempt used (implicit methods; `None`: finite, or none used).
    fn non_finite_jacobian(&self) -> Option<(usize, usize)> {
        None
    }

    /// Build the dense output of the accepted step `from`, which ended at
    /// `x_new` with `f_new = f(t + h, x_new)` (may cost RHS evaluations:
    /// DOP853 needs 3). Default: the cubic Hermite interpolant from the end
    /// values and derivatives (third order), free.
    fn dense<M: Model<N = N>>(
        &mut self,
        _f: &mut Field<'_, M>,
        from: Step<'_, N>,
        (x_new, f_new): (&State<N>, &State<N>),
        out: &mut DenseStep<N>,
    ) {
        hermite_dense(out, 4, from, x_new, f_new);
    }
}

/// A method as the integrator drives it, for one model: [`Scheme`] without
/// its compile-time constants and its model-generic methods, so that it can
/// be a trait object. The event engine holds its method as a
/// [`DynStepper`] (`dyn Stepper`): the engine's code (detection, location, classification,
/// restart — most of the library) is then compiled once per model instead
/// of once per model and method, for one indirect call per step stage
/// (`attempt`, `finish`, `dense`). The plain step loop keeps the concrete
/// scheme, through the blanket implementation below, at no cost.
pub(crate) trait Stepper<M: Model>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// [`Scheme::METHOD`].
    fn method(&self) -> Method;
    /// [`Scheme::ADAPTIVE`].
    fn adaptive(&self) -> bool;
    /// [`Scheme::CONTROL_ORDER`].
    fn control_order(&self) -> f64;
    /// [`Scheme::CONTROLLER`].
    fn controller(&self) -> (f64, f64, f64);
    /// [`Scheme::DENSE_STARTS_WITH_FIELD`].
    fn dense_starts_with_field(&self) -> bool;
    /// [`Scheme::attempt`].
    fn attempt(&mut self, f: &mut Field<'_, M>, from: Step<'_, M::N>, tol: &Tolerances, x_new: &mut State<M::N>)
    -> f64;
    /// [`Scheme::finish`].
    fn finish(&mut self, f: &mut Field<'_, M>, t_new: f64, x_new: &State<M::N>, f_new: &mut State<M::N>);
    /// [`Scheme::linear_algebra`].
    fn linear_algebra(&self) -> (usize, usize);
    /// [`Scheme::forget`].
    fn forget(&mut self);
    /// [`Scheme::non_finite_jacobian`].
    fn non_finite_jacobian(&self) -> Option<(usize, usize)>;
    /// [`Scheme::dense`].
    fn dense(
        &mut self,
        f: &mut Field<'_, M>,
        from: Step<'_, M::N>,
        end: (&State<M::N>, &State<M::N>),
        out: &mut DenseStep<M::N>,
    );
}

impl<M: Model, S: Scheme<M::N>> Stepper<M> for S
where
    DefaultAllocator: Allocator<M::N>,
{
    #[inline(always)]
    fn method(&self) -> Method {
        S::METHOD
    }
    #[inline(always)]
    fn adaptive(&self) -> bool {
        S::ADAPTIVE
    }
    #[inline(always)]
    fn control_order(&self) -> f64 {
        S::CONTROL_ORDER
    }
    #[inline(always)]
    fn controller(&self) -> (f64, f64, f64) {
        S::CONTROLLER
    }
    #[inline(always)]
    fn dense_starts_with_field(&self) -> bool {
        S::DENSE_STARTS_WITH_FIELD
    }
    #[inline(always)]
    fn attempt(
        &mut self,
        f: &mut Field<'_, M>,
        from: Step<'_, M::N>,
        tol: &Tolerances,
        x_new: &mut State<M::N>,
    ) -> f64 {
        Scheme::attempt(self, f, from, tol, x_new)
    }
    #[inline(always)]
    fn finish(&mut self, f: &mut Field<'_, M>, t_new: f64, x_new: &State<M::N>, f_new: &mut State<M::N>) {
        Scheme::finish(self, f, t_new, x_new, f_new);
    }
    #[inline(always)]
    fn linear_algebra(&self) -> (usize, usize) {
        Scheme::linear_algebra(self)
    }
    #[inline(always)]
    fn forget(&mut self) {
        Scheme::forget(self);
    }
    #[inline(always)]
    fn non_finite_jacobian(&self) -> Option<(usize, usize)> {
        Scheme::non_finite_jacobian(self)
    }
    #[inline(always)]
    fn dense(
        &mut self,
        f: &mut Field<'_, M>,
        from: Step<'_, M::N>,
        end: (&State<M::N>, &State<M::N>),
        out: &mut DenseStep<M::N>,
    ) {
        Scheme::dense(self, f, from, end, out);
    }
}

/// The method of an event-engine run, chosen at run time (see [`Stepper`]).
pub(crate) type DynStepper<M> = dyn Stepper<M>;

/// `K` zero work vectors of dimension `n` (a method's stages, allocated
/// once per run in [`Scheme::new`]).
pub(crate) fn work<N: Dim, const K: usize>(n: N) -> [State<N>; K]
where
    DefaultAllocator: Allocator<N>,
{
    std::array::from_fn(|_| State::<N>::zeros_generic(n, U1))
}

/// `y = x + h·Σ a_j k_j` over the given terms, on contiguous slices (no
/// temporaries, same code for `SVector` and `DVector`).
#[inline(always)]
pub(crate) fn combine<'k, N: Dim + 'k>(
    y: &mut State<N>,
    x: &State<N>,
    h: f64,
    terms: impl IntoIterator<Item = (f64, &'k State<N>)>,
) where
    DefaultAllocator: Allocator<N>,
{
    let ys = y.as_mut_slice();
    ys.copy_from_slice(x.as_slice());
    accumulate(ys, h, terms);
}

/// `y = h·Σ a_j k_j` (no base point), used for error estimates and dense
/// coefficients.
#[inline(always)]
pub(crate) fn weighted_sum<'k, N: Dim + 'k>(
    y: &mut State<N>,
    h: f64,
    terms: impl IntoIterator<Item = (f64, &'k State<N>)>,
) where
    DefaultAllocator: Allocator<N>,
{
    let ys = y.as_mut_slice();
    ys.fill(0.0);
    accumulate(ys, h, terms);
}

/// `ys += h·Σ a_j k_j`, term by term.
#[inline(always)]
fn accumulate<'k, N: Dim + 'k>(ys: &mut [f64], h: f64, terms: impl IntoIterator<Item = (f64, &'k State<N>)>)
where
    DefaultAllocator: Allocator<N>,
{
    for (a, k) in terms {
        let c = h * a;
        for (yi, ki) in ys.iter_mut().zip(k.as_slice()) {
            *yi += c * ki;
        }
    }
}

/// The scaled error norm of Hairer's codes: the RMS over the components of
/// `err(i) / (atol_i + rtol_i·max(|x_i|, |x_new_i|))`. A NaN anywhere in
/// the stages propagates into the sum and rejects the step.
#[inline(always)]
pub(crate) fn rms_error<N: Dim>(
    tol: &Tolerances,
    x: &State<N>,
    x_new: &State<N>,
    mut err: impl FnMut(usize) -> f64,
) -> f64
where
    DefaultAllocator: Allocator<N>,
{
    let n = x.len();
    let mut sum = 0.0;
    for i in 0..n {
        let e = err(i);
        let sc = tol.scale(i, x[i], x_new[i]);
        sum += (e / sc) * (e / sc);
    }
    (sum / n as f64).sqrt()
}

/// The head every dense output shares: the step `from`, `len`
/// coefficients, and the cubic Hermite ones from the end values and
/// derivatives, `r0 = x`, `r1 = Δ`, `r2 = h·f0 − Δ`, `r3 = Δ − h·f_new −
/// r2` (Hairer's `bspl`). With `len = 4` it is the whole interpolant (RK4,
/// Ros4); a higher-order method writes `r4..` after it.
pub(crate) fn hermite_dense<N: Dim>(
    out: &mut DenseStep<N>,
    len: usize,
    from: Step<'_, N>,
    x_new: &State<N>,
    f_new: &State<N>,
) where
    DefaultAllocator: Allocator<N>,
{
    let Step { t, h, x, f0 } = from;
    out.t0 = t;
    out.h = h;
    out.len = len;
    for i in 0..x.len() {
        let d = x_new[i] - x[i];
        out.r[0][i] = x[i];
        out.r[1][i] = d;
        out.r[2][i] = h * f0[i] - d;
        out.r[3][i] = out.r[1][i] - h * f_new[i] - out.r[2][i];
    }
}

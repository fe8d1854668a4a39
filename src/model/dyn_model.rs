//! A model whose type is chosen at run time: [`DynModel`].
//!
//! The engine is generic over the model, so each model type a program runs
//! compiles (and release-optimizes) its own copy of the engine, per method.
//! A program that picks its model at run time — a catalogue behind a command
//! line, a test suite with dozens of small models — runs them all through
//! one copy per state dimension by wrapping each in a `DynModel`. The
//! numbers are the same; the cost is one indirect call per evaluation of
//! the field, a guard or a gradient, and the field no longer inlines into
//! the stages: counted with callgrind on the CLI's lesson model over
//! 200 s, +3 % instructions on the exact run and +20 % on the RHS-bound
//! regularized run (tanh, ε = 1e-4). The test suite uses it (its build is
//! 5× faster); the CLI keeps its models concrete.

use nalgebra::{DefaultAllocator, Dim, OMatrix, allocator::Allocator};

use super::{GuardId, Guards, Mode, Model, State};

/// A model behind a trait object: any [`Model`] with state dimension `N`,
/// its concrete type erased.
///
/// ```
/// use filippov::nalgebra::{Const, SVector};
/// use filippov::{DynModel, Method, Mode, Model, Options, State, solve};
///
/// struct Decay(f64);
/// impl Model for Decay {
///     type N = Const<1>;
///     fn dim(&self) -> Const<1> { Const }
///     fn rhs(&self, _t: f64, x: &State<Const<1>>, _m: &Mode, dx: &mut State<Const<1>>) {
///         dx[0] = -self.0 * x[0];
///     }
/// }
/// struct Growth;
/// impl Model for Growth {
///     type N = Const<1>;
///     fn dim(&self) -> Const<1> { Const }
///     fn rhs(&self, _t: f64, x: &State<Const<1>>, _m: &Mode, dx: &mut State<Const<1>>) {
///         dx[0] = x[0];
///     }
/// }
///
/// // One engine instance serves both models.
/// let pick = |name: &str| -> DynModel<'static, Const<1>> {
///     if name == "decay" { DynModel::new(Decay(2.0)) } else { DynModel::new(Growth) }
/// };
/// let sol = solve(pick("decay"), Method::Dopri5, (0.0, 1.0), SVector::from([1.0]), &Options::default()).unwrap();
/// let (_, x) = sol.last().unwrap();
/// assert!((x[0] - (-2.0f64).exp()).abs() < 1e-6);
/// ```
pub struct DynModel<'a, N: Dim>(Box<dyn Object<N> + 'a>)
where
    DefaultAllocator: Allocator<N>;

impl<'a, N: Dim> DynModel<'a, N>
where
    DefaultAllocator: Allocator<N>,
{
    /// Wraps a model, owned or borrowed (`&model` is a model too).
    pub fn new<M: Model<N = N> + 'a>(model: M) -> Self {
        DynModel(Box::new(model))
    }
}

impl<N: Dim> std::fmt::Debug for DynModel<'_, N>
where
    DefaultAllocator: Allocator<N>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DynModel").field("dim", &self.0.dim().value()).finish_non_exhaustive()
    }
}

/// `Model` with the dimension as a parameter instead of an associated type:
/// dyn compatible (`Model`'s allocator bound on `Self::N` is not). Private,
/// so that its methods never shadow `Model`'s in a user's scope.
trait Object<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    fn dim(&self) -> N;
    fn state_names(&self) -> Vec<String>;
    fn rhs(&self, t: f64, x: &State<N>, mode: &Mode, dx: &mut State<N>);
    fn rhs_component(&self, t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64>;
    fn guards(&self) -> Guards;
    fn initial_memory(&self, t0: f64, x0: &State<N>) -> Vec<i64>;
    fn reset(&self, id: GuardId, t: f64, x: &mut State<N>, memory: &mut [i64], mode: &Mode);
    fn guard(&self, id: GuardId, t: f64, x: &State<N>, mode: &Mode) -> f64;
    fn guard_gradient(&self, id: GuardId, t: f64, x: &State<N>, mode: &Mode, grad: &mut State<N>) -> Option<f64>;
    fn jacobian(&self, t: f64, x: &State<N>, mode: &Mode, jac: &mut OMatrix<f64, N, N>) -> bool
    where
        DefaultAllocator: Allocator<N, N>;
    fn jacobian_bandwidth(&self) -> Option<(usize, usize)>;
}

impl<M: Model> Object<M::N> for M
where
    DefaultAllocator: Allocator<M::N>,
{
    fn dim(&self) -> M::N {
        Model::dim(self)
    }
    fn state_names(&self) -> Vec<String> {
        Model::state_names(self)
    }
    fn rhs(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        Model::rhs(self, t, x, mode, dx);
    }
    fn rhs_component(&self, t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
        Model::rhs_component(self, t, x, mode, c)
    }
    fn guards(&self) -> Guards {
        Model::guards(self)
    }
    fn initial_memory(&self, t0: f64, x0: &State<M::N>) -> Vec<i64> {
        Model::initial_memory(self, t0, x0)
    }
    fn reset(&self, id: GuardId, t: f64, x: &mut State<M::N>, memory: &mut [i64], mode: &Mode) {
        Model::reset(self, id, t, x, memory, mode);
    }
    fn guard(&self, id: GuardId, t: f64, x: &State<M::N>, mode: &Mode) -> f64 {
        Model::guard(self, id, t, x, mode)
    }
    fn guard_gradient(&self, id: GuardId, t: f64, x: &State<M::N>, mode: &Mode, grad: &mut State<M::N>) -> Option<f64> {
        Model::guard_gradient(self, id, t, x, mode, grad)
    }
    fn jacobian(&self, t: f64, x: &State<M::N>, mode: &Mode, jac: &mut OMatrix<f64, M::N, M::N>) -> bool
    where
        DefaultAllocator: Allocator<M::N, M::N>,
    {
        Model::jacobian(self, t, x, mode, jac)
    }
    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        Model::jacobian_bandwidth(self)
    }
}

impl<N: Dim> Model for DynModel<'_, N>
where
    DefaultAllocator: Allocator<N>,
{
    type N = N;
    fn dim(&self) -> N {
        self.0.dim()
    }
    fn state_names(&self) -> Vec<String> {
        self.0.state_names()
    }
    fn rhs(&self, t: f64, x: &State<N>, mode: &Mode, dx: &mut State<N>) {
        self.0.rhs(t, x, mode, dx);
    }
    fn rhs_component(&self, t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
        self.0.rhs_component(t, x, mode, c)
    }
    fn guards(&self) -> Guards {
        self.0.guards()
    }
    fn initial_memory(&self, t0: f64, x0: &State<N>) -> Vec<i64> {
        self.0.initial_memory(t0, x0)
    }
    fn reset(&self, id: GuardId, t: f64, x: &mut State<N>, memory: &mut [i64], mode: &Mode) {
        self.0.reset(id, t, x, memory, mode);
    }
    fn guard(&self, id: GuardId, t: f64, x: &State<N>, mode: &Mode) -> f64 {
        self.0.guard(id, t, x, mode)
    }
    fn guard_gradient(&self, id: GuardId, t: f64, x: &State<N>, mode: &Mode, grad: &mut State<N>) -> Option<f64> {
        self.0.guard_gradient(id, t, x, mode, grad)
    }
    fn jacobian(&self, t: f64, x: &State<N>, mode: &Mode, jac: &mut OMatrix<f64, N, N>) -> bool
    where
        DefaultAllocator: Allocator<N, N>,
    {
        self.0.jacobian(t, x, mode, jac)
    }
    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        self.0.jacobian_bandwidth()
    }
}

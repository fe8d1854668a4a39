//! A model written as closures: [`ModelFn`], for quick studies.
//!
//! A [`Model`] is a trait so that a model can own parameters, guard handles
//! and caches. A study that tries an idea needs none of that: a right-hand
//! side, perhaps a declaration of guards and their values, is enough.
//! `ModelFn` is that model. Its closures are type parameters, not boxes:
//! the engine is compiled for them as for a struct's methods (no indirect
//! call, unlike [`DynModel`](crate::DynModel)), and it is `Send + Sync`
//! exactly when its closures are.

use nalgebra::{Const, DefaultAllocator, Dim, Dyn, OMatrix, allocator::Allocator};

use super::{GuardId, Guards, Mode, Model, State};

/// The guard closure of a [`ModelFn`] before [`ModelFn::guard_fn`] gives one:
/// every guard reads `NaN`, which ends a run that declares guards with
/// [`RunError::NonFiniteGuard`](crate::RunError::NonFiniteGuard) at t0 (as
/// [`Model::guard`]'s default does).
pub type NoGuard<N> = fn(GuardId, f64, &State<N>, &Mode) -> f64;

/// The Jacobian closure type of a [`ModelFn`] before
/// [`ModelFn::jacobian_fn`] gives one (none is stored: the stiff method uses
/// forward differences).
pub type NoJacobian<N> = fn(f64, &State<N>, &Mode, &mut OMatrix<f64, N, N>);

/// The reset closure type of a [`ModelFn`] before [`ModelFn::reset_fn`]
/// gives one (a reset guard's zero then changes nothing).
pub type NoReset<N> = fn(GuardId, f64, &mut State<N>, &mut [i64], &Mode);

/// A [`Model`] from closures: the right-hand side `rhs(t, x, mode, dx)`,
/// optionally a [`Guards`] declaration with the guard values
/// `guard(id, t, x, mode)`, a Jacobian `jacobian(t, x, mode, jac)` for the
/// stiff method, and state names.
///
/// - [`ModelFn::new`]: a state `SVector<f64, D>` of any `const D` (the
///   dimension comes from the closure's or the initial state's type);
///   [`ModelFn::dynamic`]: a `DVector` state of a size chosen at run time.
/// - The closures are type parameters: the model is `Send + Sync` when
///   they are (so it runs from threads), and the engine calls them
///   directly, as it calls a struct's methods.
/// - The declaration is the model's: [`Model::guards`] returns a clone of
///   it, so the handles it gave out (captured by the closures) stay valid.
///
/// A block of mass 1 on a spring of stiffness 1 with Coulomb friction,
/// static and kinetic coefficient 0.4 (`v' = −x − 0.4·sgn v`, the guard
/// `v` set-valued, so it sticks where the spring force is within 0.4): from
/// `x = 1` at rest it swings to `x = −0.2` in a half period π, where the
/// spring force 0.2 cannot break it loose.
///
/// ```
/// use filippov::nalgebra::SVector;
/// use filippov::{solve, EventKind, Guard, Guards, Method, ModelFn, Options};
///
/// let mut guards = Guards::new();
/// let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
/// let model = ModelFn::new(move |_t, x: &SVector<f64, 2>, mode, dx: &mut SVector<f64, 2>| {
///     dx[0] = x[1];
///     // while stuck, `sgn` is the multiplier that holds v at 0
///     dx[1] = -x[0] - 0.4 * mode.sgn(slip);
/// })
/// .declare(guards)
/// .guard_fn(move |id, _t, x, _mode| if id == slip { x[1] } else { f64::NAN })
/// .names(["x", "v"]);
///
/// let opts = Options::default().rtol(1e-10).atol(1e-12);
/// let sol = solve(&model, Method::Dopri5, (0.0, 5.0), SVector::from([1.0, 0.0]), &opts).unwrap();
/// let stick = sol.events.iter().find(|e| e.kind == EventKind::StickBegin).unwrap();
/// assert!((stick.t - std::f64::consts::PI).abs() < 1e-8);
/// let (_, x) = sol.last().unwrap();
/// assert!((x[0] + 0.2).abs() < 1e-8 && x[1].abs() < 1e-12);
/// assert_eq!(sol.names, ["x", "v"]);
/// // its closures are Send + Sync, so it is
/// fn send_sync<T: Send + Sync>(_: &T) {}
/// send_sync(&model);
/// ```
///
/// A state sized at run time, with its Jacobian for the stiff method:
///
/// ```
/// use filippov::nalgebra::DVector;
/// use filippov::{solve_stiff, Method, ModelFn, Options};
///
/// let n = 50;
/// let decay = ModelFn::dynamic(n, |_t, x: &DVector<f64>, _mode, dx: &mut DVector<f64>| {
///     for i in 0..x.len() {
///         dx[i] = -(i as f64 + 1.0) * x[i];
///     }
/// })
/// .jacobian_fn(|_t, _x, _mode, jac| {
///     jac.fill(0.0);
///     for i in 0..jac.nrows() {
///         jac[(i, i)] = -(i as f64 + 1.0);
///     }
/// });
/// let sol = solve_stiff(&decay, Method::Ros4, (0.0, 1.0), DVector::from_element(n, 1.0), &Options::default()).unwrap();
/// let (_, x) = sol.last().unwrap();
/// assert!((x[1] - (-2.0f64).exp()).abs() < 1e-5);
/// ```
#[derive(Clone)]
pub struct ModelFn<N: Dim, F, G, J, R = NoReset<N>> {
    dim: N,
    rhs: F,
    declared: Guards,
    guard: G,
    jacobian: Option<J>,
    reset: Option<R>,
    memory: Vec<i64>,
    names: Option<Vec<String>>,
    band: Option<(usize, usize)>,
}

impl<const D: usize, F> ModelFn<Const<D>, F, NoGuard<Const<D>>, NoJacobian<Const<D>>>
where
    F: Fn(f64, &State<Const<D>>, &Mode, &mut State<Const<D>>),
{
    /// A smooth model `x' = rhs(t, x)` on `SVector<f64, D>` (the closure
    /// writes `dx`; it may read `mode` once guards are declared).
    #[must_use]
    pub fn new(rhs: F) -> Self {
        ModelFn::with_dim(Const, rhs)
    }
}

impl<F> ModelFn<Dyn, F, NoGuard<Dyn>, NoJacobian<Dyn>>
where
    F: Fn(f64, &State<Dyn>, &Mode, &mut State<Dyn>),
{
    /// A smooth model on `DVector<f64>` states of `n` components.
    #[must_use]
    pub fn dynamic(n: usize, rhs: F) -> Self {
        ModelFn::with_dim(Dyn(n), rhs)
    }
}

impl<N: Dim, F> ModelFn<N, F, NoGuard<N>, NoJacobian<N>>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    fn with_dim(dim: N, rhs: F) -> Self {
        ModelFn {
            dim,
            rhs,
            declared: Guards::none(),
            guard: |_, _, _, _| f64::NAN,
            jacobian: None,
            reset: None,
            memory: Vec::new(),
            names: None,
            band: None,
        }
    }
}

impl<N: Dim, F, G, J, R> ModelFn<N, F, G, J, R> {
    /// The model's guard declaration (its handles are what the closures
    /// read the mode with; see [`Guards`]).
    #[must_use]
    pub fn declare(mut self, guards: Guards) -> Self {
        self.declared = guards;
        self
    }

    /// The guard values: `guard(id, t, x, mode)` is the value of the
    /// declared guard `id` (return `NaN` for a handle the closure does not
    /// know: the run names it as not finite).
    #[must_use]
    pub fn guard_fn<G2>(self, guard: G2) -> ModelFn<N, F, G2, J, R>
    where
        DefaultAllocator: Allocator<N>,
        G2: Fn(GuardId, f64, &State<N>, &Mode) -> f64,
    {
        let ModelFn { dim, rhs, declared, jacobian, reset, memory, names, band, .. } = self;
        ModelFn { dim, rhs, declared, guard, jacobian, reset, memory, names, band }
    }

    /// The reset map of the declared reset guards
    /// ([`Guard::reset`](crate::Guard::reset)): `reset(id, t, x, memory,
    /// mode)` overwrites the state before the event with the state after it
    /// and may update the discrete memory (see [`Model::reset`]).
    #[must_use]
    pub fn reset_fn<R2>(self, reset: R2) -> ModelFn<N, F, G, J, R2>
    where
        DefaultAllocator: Allocator<N>,
        R2: Fn(GuardId, f64, &mut State<N>, &mut [i64], &Mode),
    {
        let ModelFn { dim, rhs, declared, guard, jacobian, memory, names, band, .. } = self;
        ModelFn { dim, rhs, declared, guard, jacobian, reset: Some(reset), memory, names, band }
    }

    /// The discrete memory a run starts with (see
    /// [`Model::initial_memory`]; default none).
    #[must_use]
    pub fn memory(mut self, initial: Vec<i64>) -> Self {
        self.memory = initial;
        self
    }

    /// The Jacobian `∂f/∂x` for the stiff method, written into `jac` in the
    /// frozen mode (without one, forward differences).
    #[must_use]
    pub fn jacobian_fn<J2>(self, jacobian: J2) -> ModelFn<N, F, G, J2, R>
    where
        DefaultAllocator: Allocator<N> + Allocator<N, N>,
        J2: Fn(f64, &State<N>, &Mode, &mut OMatrix<f64, N, N>),
    {
        let ModelFn { dim, rhs, declared, guard, reset, memory, names, band, .. } = self;
        ModelFn { dim, rhs, declared, guard, jacobian: Some(jacobian), reset, memory, names, band }
    }

    /// The Jacobian's bandwidth `(lower, upper)`, see
    /// [`Model::jacobian_bandwidth`] (what it assumes and what it saves).
    #[must_use]
    pub fn jacobian_bandwidth(mut self, lower: usize, upper: usize) -> Self {
        self.band = Some((lower, upper));
        self
    }

    /// One name per state component (CSV headers; default `x0, x1, ...`).
    /// A list of another length is ignored by [`Model::state_names`] in
    /// favour of the default, so that a run never mislabels a column.
    #[must_use]
    pub fn names<S: Into<String>>(mut self, names: impl IntoIterator<Item = S>) -> Self {
        self.names = Some(names.into_iter().map(Into::into).collect());
        self
    }
}

impl<N: Dim, F, G, J, R> std::fmt::Debug for ModelFn<N, F, G, J, R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModelFn")
            .field("dim", &self.dim.value())
            .field("guards", &self.declared.len())
            .field("jacobian", &self.jacobian.is_some())
            .field("band", &self.band)
            .field("reset", &self.reset.is_some())
            .field("memory", &self.memory)
            .finish_non_exhaustive()
    }
}

impl<N: Dim, F, G, J, R> Model for ModelFn<N, F, G, J, R>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
    F: Fn(f64, &State<N>, &Mode, &mut State<N>),
    G: Fn(GuardId, f64, &State<N>, &Mode) -> f64,
    J: Fn(f64, &State<N>, &Mode, &mut OMatrix<f64, N, N>),
    R: Fn(GuardId, f64, &mut State<N>, &mut [i64], &Mode),
{
    type N = N;

    fn dim(&self) -> N {
        self.dim
    }

    fn state_names(&self) -> Vec<String> {
        match &self.names {
            Some(names) if names.len() == self.dim.value() => names.clone(),
            _ => (0..self.dim.value()).map(|i| format!("x{i}")).collect(),
        }
    }

    #[inline]
    fn rhs(&self, t: f64, x: &State<N>, mode: &Mode, dx: &mut State<N>) {
        (self.rhs)(t, x, mode, dx);
    }

    fn guards(&self) -> Guards {
        self.declared.clone()
    }

    fn initial_memory(&self, _t0: f64, _x0: &State<N>) -> Vec<i64> {
        self.memory.clone()
    }

    fn reset(&self, id: GuardId, t: f64, x: &mut State<N>, memory: &mut [i64], mode: &Mode) {
        if let Some(r) = &self.reset {
            r(id, t, x, memory, mode);
        }
    }

    #[inline]
    fn guard(&self, id: GuardId, t: f64, x: &State<N>, mode: &Mode) -> f64 {
        (self.guard)(id, t, x, mode)
    }

    fn jacobian(&self, t: f64, x: &State<N>, mode: &Mode, jac: &mut OMatrix<f64, N, N>) -> bool
    where
        DefaultAllocator: Allocator<N, N>,
    {
        match &self.jacobian {
            Some(j) => {
                j(t, x, mode, jac);
                true
            }
            None => false,
        }
    }

    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        self.band
    }
}

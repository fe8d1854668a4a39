//! Guard functions: what a model declares at its switching surfaces.
//!
//! A guard is a scalar function `h_i(t, x)` whose sign selects a branch of
//! the model. A model declares its guards in a [`Guards`] list, which hands
//! out a typed [`GuardId`] for each. A guard's [`GuardKind`] says what a zero
//! of it means:
//!
//! - [`GuardKind::Switching`]: a switching surface of a discontinuous field
//!   (`sgn` of a velocity, a relay). The model reads `mode.sgn(id)`; on the
//!   surface it may slide (Filippov), and with a set-valued law (static
//!   friction `Fs ≥ Fc`) stick.
//! - [`GuardKind::Kink`]: the field is continuous but not smooth there
//!   (saturation limits, dead-zone edges). The event only restarts the
//!   integration so that every step stays smooth.
//! - [`GuardKind::Terminal`]: the run stops at the first zero.
//! - [`GuardKind::Observer`]: the zero is logged, nothing else happens.
//! - [`GuardKind::Reset`]: a jump. At a zero in the guard's direction the
//!   model's [`Model::reset`](crate::Model::reset) maps the state and the
//!   discrete memory (an impact with restitution, a relay that remembers
//!   its output, a quantizer that remembers its level). A reset guard that
//!   is a unilateral contact ([`Guard::unilateral`]) can also close: an
//!   accumulation of impacts (Zeno) ends in contact, which opens again
//!   where the contact force changes sign.
//!
//! A guard affine in the state (`h = c·x + d`, the common case: `v = 0`,
//! `x = const`) should say so with [`Guard::affine`]: the event engine then
//! composes it with the dense-output polynomial and isolates every real
//! root inside a step, so that no crossing is missed.

/// What a zero of a guard means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "csv", derive(serde::Serialize))]
#[non_exhaustive]
pub enum GuardKind {
    /// A switching surface of a discontinuous field: crossing, sliding, sticking.
    Switching,
    /// A kink of a continuous field: restart the integration there.
    Kink,
    /// Stop the run there.
    Terminal,
    /// Log the zero only.
    Observer,
    /// A jump: the model's reset map at the zero (impacts, discrete memory).
    Reset,
}

/// Which sign changes count (for terminal, observer and reset guards;
/// switching surfaces and kinks react to both directions). A reset guard's
/// zero in the other direction only flips its side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "csv", derive(serde::Serialize))]
pub enum Direction {
    /// Both directions.
    Any,
    /// From negative to positive.
    Rising,
    /// From positive to negative.
    Falling,
}

impl Direction {
    /// Does a change from side `from` to side `to` (±1) count?
    pub(crate) fn admits(self, from: f64, to: f64) -> bool {
        match self {
            Direction::Any => from != to,
            Direction::Rising => from < 0.0 && to > 0.0,
            Direction::Falling => from > 0.0 && to < 0.0,
        }
    }
}

/// The declaration of one guard (added to a model's [`Guards`], which
/// returns its handle).
///
/// Built, then read: a constructor for the kind ([`Guard::switching`],
/// [`kink`](Guard::kink), [`terminal`](Guard::terminal),
/// [`observer`](Guard::observer)), then builder methods that each set one
/// property and return the guard; each property is read back with its
/// getter ([`name`](Guard::name), [`kind`](Guard::kind),
/// [`gradient`](Guard::gradient), [`get_direction`](Guard::get_direction),
/// [`is_set_valued`](Guard::is_set_valued),
/// [`is_independent`](Guard::is_independent)). The fields are private, so
/// that the run's setup checks see every declaration as it was built.
///
/// ```
/// use filippov::{Direction, Guard, GuardKind, Guards};
/// let mut guards = Guards::new();
/// // friction on the velocity x[1]: affine, with a static friction law
/// let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
/// // stop when x[0] falls through 0
/// let floor = guards.add(Guard::terminal("floor").affine(vec![(0, 1.0)]).direction(Direction::Falling));
/// assert_eq!(guards[slip].kind(), GuardKind::Switching);
/// assert!(guards[slip].is_set_valued());
/// assert_eq!(guards[slip].gradient(), Some(&[(1, 1.0)][..]));
/// assert_eq!(guards[floor].get_direction(), Direction::Falling);
/// assert_eq!(guards.name(floor), Some("floor"));
/// // a declaration that depends on a parameter, changed on the model's copy
/// let (fs, fc) = (0.5, 0.8);
/// guards[slip] = guards[slip].clone().set_valued_if(fs > fc);
/// assert!(!guards[slip].is_set_valued());
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Guard {
    /// Name for the event log (e.g. `stick`, `sat_hi`).
    pub(crate) name: String,
    /// What a zero means.
    pub(crate) kind: GuardKind,
    /// Which sign changes count (terminal / observer guards).
    pub(crate) direction: Direction,
    /// For guards affine in the state, `h = Σ c_j x_j + d`: the sparse
    /// gradient `(j, c_j)`. `d` may depend on the mode but not on time.
    pub(crate) gradient: Option<Vec<(usize, f64)>>,
    /// A switching surface whose field on the surface is set-valued beyond
    /// the Filippov hull of the two sides (static friction `Fs > Fc`): the
    /// model reads [`Mode::is_sliding`](crate::Mode::is_sliding) and uses
    /// the sticking law while sliding.
    pub(crate) set_valued: bool,
    /// The surface's multiplier enters only the state components of its
    /// (affine) gradient: friction on its own block's velocity, say. When
    /// every sliding surface is independent, the sliding field costs 2 model
    /// evaluations however many surfaces slide (instead of k + 1 and a k×k
    /// solve): what makes long chains of contacts linear in their length.
    pub(crate) independent: bool,
    /// A reset guard that is a unilateral contact (the gap `h ≥ 0`): its
    /// normal velocity and the direction of its contact force.
    pub(crate) contact: Option<Contact>,
}

/// A unilateral contact declared on a reset guard ([`Guard::unilateral`]):
/// the gap is the guard `h ≥ 0` (affine in the state), its normal velocity
/// `σ = Σ c_j x_j = dh/dt` and the direction `n` in which the contact force
/// acts on the state. While the contact is closed the engine adds `λ·n`
/// to the field with `λ = −(∇σ·f)/(∇σ·n)`, which keeps `σ = 0` and so
/// `h = 0`; the contact opens where `λ` changes sign (lift-off).
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    pub(crate) velocity: Vec<(usize, f64)>,
    pub(crate) force: Vec<(usize, f64)>,
}

impl Contact {
    /// The normal velocity's sparse gradient `(j, c_j)`: `σ = Σ c_j x_j`.
    #[must_use]
    pub fn velocity(&self) -> &[(usize, f64)] {
        &self.velocity
    }

    /// The contact force's direction `(j, n_j)` in the state.
    #[must_use]
    pub fn force(&self) -> &[(usize, f64)] {
        &self.force
    }

    /// `σ` at `x`.
    pub(crate) fn normal_velocity(&self, x: &[f64]) -> f64 {
        self.velocity.iter().map(|&(j, c)| c * x[j]).sum()
    }

    /// Whether `σ` at `x` is zero to the rounding of its evaluation
    /// (`8ε·Σ|c_j x_j|`): a plastic impact, or a contact at rest.
    pub(crate) fn at_rest(&self, x: &[f64]) -> bool {
        let scale: f64 = self.velocity.iter().map(|&(j, c)| (c * x[j]).abs()).sum();
        self.normal_velocity(x).abs() <= 8.0 * f64::EPSILON * scale
    }

    /// `∇σ·v` for a vector `v` of the state's dimension.
    pub(crate) fn rate_along(&self, v: &[f64]) -> f64 {
        self.normal_velocity(v)
    }

    /// `∇σ·n` (positive for a valid declaration).
    pub(crate) fn stiffness(&self) -> f64 {
        let mut d = 0.0;
        for &(j, c) in &self.velocity {
            for &(k, n) in &self.force {
                if j == k {
                    d += c * n;
                }
            }
        }
        d
    }

    /// The contact multiplier `λ = −(∇σ·f)/(∇σ·n)` for the free field `f`:
    /// `≥ 0` while the contact presses, `< 0` where it would pull.
    pub(crate) fn multiplier(&self, f: &[f64]) -> f64 {
        -self.rate_along(f) / self.stiffness()
    }

    /// Add the contact force `λ·n` to `f`.
    pub(crate) fn apply(&self, lambda: f64, f: &mut [f64]) {
        for &(k, n) in &self.force {
            f[k] += lambda * n;
        }
    }

    /// Move `x` along `n` so that `σ(x) = 0`.
    pub(crate) fn close(&self, x: &mut [f64]) {
        let s = self.normal_velocity(x);
        if s != 0.0 {
            self.apply(-s / self.stiffness(), x);
            // (exact for a single component; the residual of a combination
            // is rounding)
        }
    }
}

impl Guard {
    fn new(name: impl Into<String>, kind: GuardKind) -> Self {
        Guard {
            name: name.into(),
            kind,
            direction: Direction::Any,
            gradient: None,
            set_valued: false,
            independent: false,
            contact: None,
        }
    }

    /// A switching surface (discontinuous field).
    #[must_use]
    pub fn switching(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Switching)
    }

    /// A kink (continuous, non-smooth field).
    #[must_use]
    pub fn kink(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Kink)
    }

    /// A terminal event.
    #[must_use]
    pub fn terminal(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Terminal)
    }

    /// An observer event.
    #[must_use]
    pub fn observer(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Observer)
    }

    /// A reset (jump) guard: at a zero in its [`direction`](Guard::direction)
    /// the model's [`Model::reset`](crate::Model::reset) maps the state and
    /// the discrete memory, logged as [`EventKind::Reset`](crate::EventKind::Reset)
    /// with the state before and after.
    ///
    /// ```
    /// use filippov::{Direction, Guard, GuardKind, Guards};
    /// let mut guards = Guards::new();
    /// // a ball on the floor x[0] = 0, velocity x[1]: impacts on the way down,
    /// // a unilateral contact whose force acts on the velocity
    /// let floor = guards.add(
    ///     Guard::reset("floor").affine(vec![(0, 1.0)]).direction(Direction::Falling).unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
    /// );
    /// assert_eq!(guards[floor].kind(), GuardKind::Reset);
    /// assert!(guards[floor].contact().is_some());
    /// ```
    #[must_use]
    pub fn reset(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Reset)
    }

    /// Declare a reset guard a unilateral contact: the guard is the gap
    /// `h ≥ 0` (it must be [`affine`](Guard::affine)), `velocity` the sparse
    /// gradient of its normal velocity `σ = Σ c_j x_j`, which must equal
    /// `dh/dt` along the field, and `force` the direction `n` in which the
    /// contact force acts on the state, with `∇σ·n > 0` (the force opens the
    /// gap). Checked at setup. Such a contact can close: after an
    /// accumulation of impacts (Zeno), after an impact that leaves no normal
    /// velocity (`e = 0`), or at t0 (at rest on the surface); it opens
    /// where the contact force changes sign. See the guide's section on
    /// impacts.
    #[must_use = "the guard is returned, not changed in place"]
    pub fn unilateral(mut self, velocity: Vec<(usize, f64)>, force: Vec<(usize, f64)>) -> Self {
        self.contact = Some(Contact { velocity, force });
        self
    }

    /// Declare the guard affine in the state, `h = Σ c_j x_j + d`, with
    /// this sparse gradient `(j, c_j)` (`d` may depend on the mode but not
    /// on time).
    #[must_use = "the guard is returned, not changed in place"]
    pub fn affine(mut self, gradient: Vec<(usize, f64)>) -> Self {
        self.gradient = Some(gradient);
        self
    }

    /// Count only the given direction of sign change.
    #[must_use = "the guard is returned, not changed in place"]
    pub fn direction(mut self, d: Direction) -> Self {
        self.direction = d;
        self
    }

    /// Mark the surface as carrying a set-valued (sticking) law: its field
    /// on the surface is set-valued beyond the Filippov hull of the two
    /// sides (static friction `Fs > Fc`), so the model reads
    /// [`Mode::is_sliding`](crate::Mode::is_sliding) and uses the sticking
    /// law while sliding.
    #[must_use = "the guard is returned, not changed in place"]
    pub fn set_valued(self) -> Self {
        self.set_valued_if(true)
    }

    /// [`Guard::set_valued`] when `on`, not set-valued otherwise (for a
    /// declaration that depends on parameters: `set_valued_if(fs > fc)`).
    #[must_use = "the guard is returned, not changed in place"]
    pub fn set_valued_if(mut self, on: bool) -> Self {
        self.set_valued = on;
        self
    }

    /// Declare that the surface's multiplier only enters the state
    /// components of its affine gradient: friction on its own block's
    /// velocity, say. When every sliding surface is independent, the
    /// sliding field costs 2 model evaluations however many surfaces slide
    /// (instead of k + 1 and a k×k solve): what makes long chains of
    /// contacts linear in their length.
    #[must_use = "the guard is returned, not changed in place"]
    pub fn independent(self) -> Self {
        self.independent_if(true)
    }

    /// [`Guard::independent`] when `on`, not independent otherwise.
    #[must_use = "the guard is returned, not changed in place"]
    pub fn independent_if(mut self, on: bool) -> Self {
        self.independent = on;
        self
    }

    /// The name for the event log.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// What a zero means.
    #[must_use]
    pub fn kind(&self) -> GuardKind {
        self.kind
    }

    /// The sparse gradient `(j, c_j)` of a guard declared affine
    /// ([`Guard::affine`]), `None` for any other.
    #[must_use]
    pub fn gradient(&self) -> Option<&[(usize, f64)]> {
        self.gradient.as_deref()
    }

    /// Which sign changes count (set by [`Guard::direction`]; default
    /// [`Direction::Any`]).
    #[must_use]
    pub fn get_direction(&self) -> Direction {
        self.direction
    }

    /// Does the surface carry a set-valued law ([`Guard::set_valued`])?
    #[must_use]
    pub fn is_set_valued(&self) -> bool {
        self.set_valued
    }

    /// Is the surface's multiplier independent ([`Guard::independent`])?
    #[must_use]
    pub fn is_independent(&self) -> bool {
        self.independent
    }

    /// The unilateral contact of a reset guard ([`Guard::unilateral`]).
    #[must_use]
    pub fn contact(&self) -> Option<&Contact> {
        self.contact.as_ref()
    }
}

/// The source of declaration ids: every [`Guards::new`] takes the next one
/// (0 is reserved for [`Guards::none`]).
static NEXT_SET: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(1);

fn fresh_set() -> u32 {
    let set = NEXT_SET.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    // 2³² declarations in one process: wrapping would make two of them share
    // an id, so that a foreign handle could pass for a native one
    assert!(set != 0, "filippov: more than 2^32 - 1 guard declarations in one process");
    set
}

/// A handle to one guard of a model: what [`Guards::add`] returns, what the
/// model passes to [`Mode::sgn`](crate::Mode::sgn) and receives in
/// [`Model::guard`](crate::Model::guard), and what the event log names
/// ([`Event::guard`](crate::Event::guard)).
///
/// A handle knows the declaration ([`Guards`]) it comes from: reading the
/// mode with a handle of another declaration ends the run with
/// [`RunError::ForeignGuardHandle`](crate::RunError::ForeignGuardHandle) instead
/// of silently reading some other guard's side.
///
/// Handles order by index first (the order of declaration), then by
/// declaration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GuardId {
    index: u32,
    set: u32,
}

impl GuardId {
    pub(crate) fn new(index: usize, set: u32) -> Self {
        let index = u32::try_from(index).expect("filippov: more than 2^32 - 1 guards in one declaration");
        GuardId { index, set }
    }

    /// The dense index of the guard in its declaration (the order of
    /// [`Guards::add`] calls; the `guard` column of the events CSV).
    #[inline]
    #[must_use]
    pub fn index(self) -> usize {
        self.index as usize
    }

    /// The id of the declaration the handle comes from.
    #[inline]
    pub(crate) fn set(self) -> u32 {
        self.set
    }
}

impl std::fmt::Display for GuardId {
    /// The guard's index (as in the events CSV).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.index)
    }
}

/// A model's guard declarations: built once (usually in the model's
/// constructor), each [`add`](Guards::add) returning the [`GuardId`] the
/// model then uses everywhere: in its right-hand side
/// ([`Mode::sgn`](crate::Mode::sgn), [`Mode::is_sliding`](crate::Mode::is_sliding),
/// [`Mode::side`](crate::Mode::side)), in [`Model::guard`](crate::Model::guard)
/// (which guard is asked for), and in the event log. No index has to line
/// up by hand.
///
/// A clone is the same declaration: the handles of the original are valid
/// in it. A guard added to a clone that is still shared gets a handle of
/// its own, which the other copies do not accept, so two copies that
/// diverge never give one handle two meanings.
///
/// Each `Guards::new()` is a declaration of its own (a fresh id from a
/// process-wide counter): a handle from one declaration is not valid in a
/// run of another. A clone is the *same* declaration (its handles are valid
/// in both copies, so a model can return a clone of its declaration from
/// [`Model::guards`](crate::Model::guards)).
///
/// [`Guards::none`] (also [`Default`]) is the empty declaration of a smooth
/// model; the first [`add`](Guards::add) to it gives it a fresh id, so a
/// default-constructed `Guards` is as good as `Guards::new()`.
///
/// ```
/// use filippov::{solve, EventKind, Guard, GuardId, Guards, Method, Mode, Model, Options};
/// use filippov::nalgebra::{Const, SVector};
///
/// /// x'' = −sgn(x): a relay oscillator with one switching surface.
/// struct RelayOsc { guards: Guards, s: GuardId }
///
/// impl RelayOsc {
///     fn new() -> Self {
///         let mut guards = Guards::new();
///         let s = guards.add(Guard::switching("s").affine(vec![(0, 1.0)]));
///         RelayOsc { guards, s }
///     }
/// }
///
/// impl Model for RelayOsc {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
///         dx[0] = x[1];
///         dx[1] = -mode.sgn(self.s); // stands for −sgn(x)
///     }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
///         if id == self.s { x[0] } else { f64::NAN }
///     }
/// }
///
/// let model = RelayOsc::new();
/// let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
/// // x = 1 − t²/2 reaches 0 at √2
/// let first = &sol.events[0];
/// assert_eq!(first.guard, model.s);
/// assert_eq!(first.kind, EventKind::Cross);
/// assert_eq!(sol.guard_name(first.guard), Some("s"));
/// assert!((first.t - 2f64.sqrt()).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Guards {
    list: Vec<Guard>,
    /// The declaration id each guard was added under (its handle's `set`).
    sets: Vec<u32>,
    /// The id the next [`Guards::add`] hands out.
    set: u32,
    /// Shared by the clones of one declaration: an `add` to a clone that is
    /// shared takes a fresh id, so that two clones that diverge never hand
    /// out equal handles for different guards (the handles from before the
    /// split stay valid in both).
    lineage: std::sync::Arc<()>,
}

impl Guards {
    /// An empty declaration with a fresh id.
    #[must_use]
    pub fn new() -> Self {
        Guards { list: Vec::new(), sets: Vec::new(), set: fresh_set(), lineage: std::sync::Arc::new(()) }
    }

    /// The empty declaration of a smooth model (the default of
    /// [`Model::guards`](crate::Model::guards)). The first
    /// [`add`](Guards::add) gives it a fresh id.
    #[must_use]
    pub fn none() -> Self {
        Guards::default()
    }

    /// Declare a guard; returns its handle.
    pub fn add(&mut self, guard: Guard) -> GuardId {
        if self.set == 0 || std::sync::Arc::strong_count(&self.lineage) > 1 {
            self.set = fresh_set();
            self.lineage = std::sync::Arc::new(());
        }
        let id = GuardId::new(self.list.len(), self.set);
        self.list.push(guard);
        self.sets.push(self.set);
        id
    }

    /// Number of guards.
    #[must_use]
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// True when there are no guards (a smooth model).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Is `id` a handle of this declaration?
    #[must_use]
    pub fn contains(&self, id: GuardId) -> bool {
        self.sets.get(id.index()) == Some(&id.set)
    }

    /// The declaration of guard `id`; `None` for a handle of another
    /// declaration.
    #[must_use]
    pub fn get(&self, id: GuardId) -> Option<&Guard> {
        if self.contains(id) { self.list.get(id.index()) } else { None }
    }

    /// The declaration of guard `id`, to replace it (for a declaration that
    /// depends on parameters set after construction, e.g.
    /// `*g = g.clone().set_valued_if(fs > fc)`); `None` for a handle of
    /// another declaration.
    pub fn get_mut(&mut self, id: GuardId) -> Option<&mut Guard> {
        if self.contains(id) { self.list.get_mut(id.index()) } else { None }
    }

    /// The name of guard `id`; `None` for a handle of another declaration.
    #[must_use]
    pub fn name(&self, id: GuardId) -> Option<&str> {
        self.get(id).map(|g| g.name.as_str())
    }

    /// The handle of the guard at index `i` (low-level: for generated models
    /// and tests that count guards), `None` out of range.
    #[must_use]
    pub fn id_at(&self, i: usize) -> Option<GuardId> {
        self.sets.get(i).map(|&set| GuardId::new(i, set))
    }

    /// Every handle, in index order.
    #[must_use]
    pub fn ids(&self) -> impl ExactSizeIterator<Item = GuardId> + '_ {
        self.sets.iter().enumerate().map(|(i, &set)| GuardId::new(i, set))
    }

    /// Every guard with its handle, in index order.
    #[must_use]
    pub fn iter(&self) -> impl ExactSizeIterator<Item = (GuardId, &Guard)> + '_ {
        self.list.iter().zip(&self.sets).enumerate().map(|(i, (g, &set))| (GuardId::new(i, set), g))
    }

    /// The declarations in index order.
    #[must_use]
    pub fn as_slice(&self) -> &[Guard] {
        &self.list
    }

    /// The declaration id of each guard (what its handle carries).
    pub(crate) fn sets(&self) -> std::sync::Arc<[u32]> {
        self.sets.as_slice().into()
    }
}

/// `guards[id]`: the declaration of guard `id`.
///
/// # Panics
///
/// For a handle of another declaration (use [`Guards::get`] to test).
impl std::ops::Index<GuardId> for Guards {
    type Output = Guard;
    fn index(&self, id: GuardId) -> &Guard {
        self.get(id).expect("guard handle from another Guards declaration")
    }
}

/// `guards[id] = guards[id].clone().set_valued_if(on)`: a declaration
/// replaced, keeping its handle.
///
/// # Panics
///
/// For a handle of another declaration (use [`Guards::get_mut`] to test).
impl std::ops::IndexMut<GuardId> for Guards {
    fn index_mut(&mut self, id: GuardId) -> &mut Guard {
        self.get_mut(id).expect("guard handle from another Guards declaration")
    }
}

/// The low-level path: a declaration (with a fresh id) from guards in index
/// order, for generated models and tests that read the mode by index
/// ([`Mode::sgn_at`](crate::Mode::sgn_at)) and dispatch on
/// [`GuardId::index`].
///
/// ```
/// use filippov::{Guard, Guards};
/// let guards: Guards = vec![Guard::switching("a"), Guard::kink("b")].into_iter().collect();
/// let b = guards.id_at(1).unwrap();
/// assert_eq!(guards.name(b), Some("b"));
/// assert_eq!(b.index(), 1);
/// ```
impl FromIterator<Guard> for Guards {
    fn from_iter<I: IntoIterator<Item = Guard>>(iter: I) -> Self {
        let mut guards = Guards::new();
        for g in iter {
            guards.add(g);
        }
        guards
    }
}

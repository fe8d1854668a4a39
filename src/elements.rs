//! The element library: the canonical nonlinearities of engineering models
//! (saturation, dead-zone, relay, quantizer, friction, hysteresis,
//! backlash), each as a plain function and, where it is nonsmooth,
//! as a building block that brings its own guards, so that a model composed
//! from blocks is simulated exactly by the event engine.
//!
//! A block declares its guards in the model's [`Guards`] when it is built
//! and keeps their handles: its `eval` reads the mode's frozen sides through
//! them (never the live sign), and its `guard_value(id, ..)` answers for its
//! own guards only, so that a model's [`Model::guard`](crate::Model::guard)
//! dispatches without index arithmetic.
//!
//! ```
//! use filippov::elements::{sat, Saturation};
//! use filippov::{Guard, Guards, Mode};
//! assert_eq!(sat(2.0, 1.5), 1.5);
//! let mut guards = Guards::new();
//! let slip = guards.add(Guard::switching("slip"));
//! let s = Saturation::new(1.5, &mut guards, "sat"); // `sat_hi = u − U`, `sat_lo = u + U`
//! assert_eq!(guards.name(s.hi()), Some("sat_hi"));
//! assert_eq!(s.guard_value(s.hi(), 2.0), Some(0.5));
//! assert_eq!(s.guard_value(slip, 2.0), None); // not the block's guard
//! let mode = Mode::for_guards(&guards, vec![1.0, 1.0, 1.0]); // above the upper limit
//! assert_eq!(s.eval(2.0, &mode), 1.5);
//! ```

use crate::model::{Guard, GuardId, Guards};
use crate::model::{Mode, Semantics};
use std::ops::Index;

// ---- plain functions (memoryless) ----

/// Symmetric saturation `sat(u; U)`.
#[must_use]
pub fn sat(u: f64, limit: f64) -> f64 {
    u.clamp(-limit, limit)
}

/// Symmetric dead-zone: 0 inside `|x| < d`, `x − d·sgn(x)` outside.
#[must_use]
pub fn deadzone(x: f64, d: f64) -> f64 {
    if x.abs() < d { 0.0 } else { x - d * x.signum() }
}

/// Ideal relay `M·sgn(u)` (0 at u = 0).
#[must_use]
pub fn relay(u: f64, m: f64) -> f64 {
    if u > 0.0 {
        m
    } else if u < 0.0 {
        -m
    } else {
        0.0
    }
}

/// Uniform quantizer `Δ·round(u/Δ)`.
#[must_use]
pub fn quantize(u: f64, delta: f64) -> f64 {
    delta * (u / delta).round()
}

/// Coulomb + viscous friction `c v + Fc sgn(v)`.
#[must_use]
pub fn coulomb_viscous(v: f64, c: f64, fc: f64) -> f64 {
    c * v + relay(v, fc)
}

/// Regularized viscous + Coulomb friction `c v + Fc tanh(v/vs)`.
#[must_use]
pub fn coulomb_tanh(v: f64, c: f64, fc: f64, vs: f64) -> f64 {
    c * v + fc * (v / vs).tanh()
}

/// Stribeck friction `(Fc + (Fs − Fc) exp(−(v/vs)²)) sgn(v)`.
#[must_use]
pub fn stribeck(v: f64, fc: f64, fs: f64, vs: f64) -> f64 {
    (fc + (fs - fc) * (-(v / vs).powi(2)).exp()) * relay(v, 1.0)
}

/// Cubic (hardening / softening) spring force `k x + k3 x³`.
#[must_use]
pub fn cubic_spring(x: f64, k: f64, k3: f64) -> f64 {
    k * x + k3 * x * x * x
}

/// Pendulum restoring term `(g/l) sin θ`.
#[must_use]
pub fn pendulum(theta: f64, g: f64, l: f64) -> f64 {
    g / l * theta.sin()
}

// ---- elements with memory ----

/// Relay with hysteresis: output `+M` once the input rises above `on`,
/// `−M` once it falls below `off` (`off < on`), unchanged in between.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HysteresisRelay {
    /// Switch-on threshold.
    pub on: f64,
    /// Switch-off threshold (`off < on`).
    pub off: f64,
    /// Output magnitude.
    pub m: f64,
    /// Current output sign (±1).
    pub state: f64,
}

impl HysteresisRelay {
    /// Feed one input value; returns the output.
    pub fn update(&mut self, u: f64) -> f64 {
        if u >= self.on {
            self.state = 1.0;
        } else if u <= self.off {
            self.state = -1.0;
        }
        self.m * self.state
    }
}

/// Backlash (the play operator): the output follows the input only after
/// the input has taken up the play `width` (total gap), and stays put while
/// the input moves inside the gap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backlash {
    /// Total play (gap width).
    pub width: f64,
    /// Current output.
    pub output: f64,
}

impl Backlash {
    /// Feed one input value; returns the output.
    pub fn update(&mut self, u: f64) -> f64 {
        let half = 0.5 * self.width;
        if u - self.output > half {
            self.output = u - half;
        } else if self.output - u > half {
            self.output = u + half;
        }
        self.output
    }
}

// ---- building blocks with guards ----

/// The two kinks shared by [`Saturation`] and [`DeadZone`]: `{name}_hi =
/// u − w` and `{name}_lo = u + w` for a half-width `w` the block keeps
/// (read at every call), and the region the frozen sides select.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TwoKink {
    hi: GuardId,
    lo: GuardId,
}

/// Where the input is relative to the two kinks, from the frozen sides.
enum Region {
    Above,
    Below,
    Between,
}

impl TwoKink {
    fn new(guards: &mut Guards, name: &str) -> Self {
        let hi = guards.add(Guard::kink(format!("{name}_hi")));
        let lo = guards.add(Guard::kink(format!("{name}_lo")));
        TwoKink { hi, lo }
    }
    /// The two guards' values (upper, lower) at input `u`.
    fn values(u: f64, w: f64) -> [f64; 2] {
        [u - w, u + w]
    }
    fn guard_value(self, id: GuardId, u: f64, w: f64) -> Option<f64> {
        let [hi, lo] = TwoKink::values(u, w);
        if id == self.hi {
            Some(hi)
        } else if id == self.lo {
            Some(lo)
        } else {
            None
        }
    }
    #[inline]
    fn region(self, mode: &Mode) -> Region {
        if mode.side(self.hi) > 0.0 {
            Region::Above
        } else if mode.side(self.lo) < 0.0 {
            Region::Below
        } else {
            Region::Between
        }
    }
}

/// Saturation as a block: two kinks, `{name}_hi = u − U` and
/// `{name}_lo = u + U`.
///
/// The limit is read at every call: changing it after construction changes
/// the block (its guards are kinks either way).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    /// The limit `U`.
    pub limit: f64,
    kinks: TwoKink,
}

impl Saturation {
    /// A saturation at `±limit` whose two guards are declared in `guards`.
    pub fn new(limit: f64, guards: &mut Guards, name: &str) -> Self {
        Saturation { limit, kinks: TwoKink::new(guards, name) }
    }
    /// The upper limit's guard `u − U`.
    #[must_use]
    pub fn hi(&self) -> GuardId {
        self.kinks.hi
    }
    /// The lower limit's guard `u + U`.
    #[must_use]
    pub fn lo(&self) -> GuardId {
        self.kinks.lo
    }
    /// Values of the two guards (upper, lower) for input `u`.
    #[must_use]
    pub fn guard_values(&self, u: f64) -> [f64; 2] {
        TwoKink::values(u, self.limit)
    }
    /// The value of guard `id` for input `u` if `id` is one of this block's
    /// guards, `None` otherwise (so that a model's `guard()` can dispatch).
    #[must_use]
    pub fn guard_value(&self, id: GuardId, u: f64) -> Option<f64> {
        self.kinks.guard_value(id, u, self.limit)
    }
    /// Output from the frozen sides of the block's guards.
    #[inline]
    pub fn eval(&self, u: f64, mode: &Mode) -> f64 {
        match self.kinks.region(mode) {
            Region::Above => self.limit,
            Region::Below => -self.limit,
            Region::Between => u,
        }
    }
}

/// Dead-zone as a block: two kinks, `{name}_hi = x − d` and
/// `{name}_lo = x + d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone {
    /// The half-width `d`.
    pub d: f64,
    kinks: TwoKink,
}

impl DeadZone {
    /// A dead-zone of half-width `d` whose two guards are declared in `guards`.
    pub fn new(d: f64, guards: &mut Guards, name: &str) -> Self {
        DeadZone { d, kinks: TwoKink::new(guards, name) }
    }
    /// The upper edge's guard `x − d`.
    #[must_use]
    pub fn hi(&self) -> GuardId {
        self.kinks.hi
    }
    /// The lower edge's guard `x + d`.
    #[must_use]
    pub fn lo(&self) -> GuardId {
        self.kinks.lo
    }
    /// Values of the two guards (upper, lower) for input `x`.
    #[must_use]
    pub fn guard_values(&self, x: f64) -> [f64; 2] {
        TwoKink::values(x, self.d)
    }
    /// The value of guard `id` for input `x` if it is one of this block's.
    #[must_use]
    pub fn guard_value(&self, id: GuardId, x: f64) -> Option<f64> {
        self.kinks.guard_value(id, x, self.d)
    }
    /// Output from the frozen sides of the block's guards.
    #[inline]
    pub fn eval(&self, x: f64, mode: &Mode) -> f64 {
        match self.kinks.region(mode) {
            Region::Above => x - self.d,
            Region::Below => x + self.d,
            Region::Between => 0.0,
        }
    }
}

/// Relay `M·sgn(u)` as a block: one switching surface `u` (sliding allowed:
/// a relay in a feedback loop can slide).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relay {
    /// The output amplitude `M`.
    pub m: f64,
    id: GuardId,
}

impl Relay {
    /// A relay of amplitude `m` whose guard `name` is declared in `guards`.
    pub fn new(m: f64, guards: &mut Guards, name: &str) -> Self {
        let id = guards.add(Guard::switching(name));
        Relay { m, id }
    }
    /// The relay's switching surface.
    #[must_use]
    pub fn id(&self) -> GuardId {
        self.id
    }
    /// The guard's value (the input `u`) if `id` is the relay's guard.
    #[must_use]
    pub fn guard_value(&self, id: GuardId, u: f64) -> Option<f64> {
        (id == self.id).then_some(u)
    }
    /// Output `M·sgn` from the mode (the sliding multiplier on the surface).
    #[inline]
    pub fn eval(&self, mode: &Mode) -> f64 {
        self.m * mode.sgn(self.id)
    }
}

/// Relay with hysteresis as a block: one guard whose threshold moves with
/// the relay's state, `u − off` while on (side `+`), `u − on` while off
/// (side `−`). Its zero flips the state; the output `±M` jumps with the
/// input signal, and the two thresholds differ, so nothing can slide there:
/// the guard is a kink (restart and flip). At t0 the relay starts on if
/// `u > off`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HysteresisRelayBlock {
    /// Switch-on threshold.
    pub on: f64,
    /// Switch-off threshold (`off < on`).
    pub off: f64,
    /// Output amplitude.
    pub m: f64,
    id: GuardId,
}

impl HysteresisRelayBlock {
    /// A hysteresis relay whose guard `name` is declared in `guards`.
    pub fn new(on: f64, off: f64, m: f64, guards: &mut Guards, name: &str) -> Self {
        let id = guards.add(Guard::kink(name));
        HysteresisRelayBlock { on, off, m, id }
    }
    /// The relay's guard.
    #[must_use]
    pub fn id(&self) -> GuardId {
        self.id
    }
    /// Guard value for input `u` in the current state, if `id` is the
    /// relay's guard.
    pub fn guard_value(&self, id: GuardId, u: f64, mode: &Mode) -> Option<f64> {
        (id == self.id).then(|| if mode.side(self.id) > 0.0 { u - self.off } else { u - self.on })
    }
    /// Output `±M` from the relay's state.
    #[inline]
    pub fn eval(&self, mode: &Mode) -> f64 {
        self.m * mode.side(self.id)
    }
}

/// Declare a friction contact's guard `name`, `x[velocity_index] − v_ref`:
/// a switching surface, affine in the velocity, set-valued exactly when
/// `fs > fc`, independent when asked.
fn declare_slip(
    guards: &mut Guards,
    name: &str,
    velocity_index: usize,
    set_valued: bool,
    independent: bool,
) -> GuardId {
    guards.add(
        Guard::switching(name)
            .affine(vec![(velocity_index, 1.0)])
            .set_valued_if(set_valued)
            .independent_if(independent),
    )
}

/// Coulomb friction with stiction as a block: one switching surface on the
/// relative velocity `γ = x[velocity_index] − v_ref`, affine in the
/// velocity's state component, set-valued when `Fs > Fc`; `Fc·sgn γ` while
/// slipping, `Fs·λ` while stuck ([`coulomb_force`]: under
/// [`Semantics::Tanh`] the smooth law [`coulomb_stiction_tanh`], which keeps
/// `Fs`).
///
/// One declaration gives the guard and the force: built with
/// [`Friction::builder`] (or [`Friction::new`]), made relative to a belt
/// with [`relative_to`](Friction::relative_to), the model's
/// [`Model::guard`](crate::Model::guard) answers with
/// [`guard_at`](Friction::guard_at) (which subtracts the reference
/// velocity itself) and its right-hand side reads [`eval`](Friction::eval).
///
/// The reference velocity is a constant: an affine guard may not depend on
/// time (the run refuses one that does, at t0), so a time-varying belt
/// speed is a guard the model writes itself, declared without
/// [`Guard::affine`].
///
/// ```
/// use filippov::elements::Friction;
/// use filippov::{solve, EventKind, GuardId, Guards, Method, Mode, Model, Options};
/// use filippov::nalgebra::{Const, SVector};
///
/// /// A block on a belt at 0.2, spring to the wall: m x'' = −k x − F(x' − vb).
/// struct Belt { guards: Guards, friction: Friction }
///
/// impl Model for Belt {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
///         dx[0] = x[1];
///         dx[1] = -x[0] - self.friction.eval(mode);
///     }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
///         self.friction.guard_at(id, x).unwrap_or(f64::NAN) // x[1] − 0.2
///     }
/// }
///
/// let mut guards = Guards::new();
/// // Fc = 0.5, Fs = 1 on the velocity x[1], relative to the belt; the only
/// // force on x[1]'s equation: independent
/// let friction = Friction::builder(0.5, 1.0, 1).relative_to(0.2).independent().declare(&mut guards, "slip");
/// assert!(guards[friction.id()].is_set_valued() && guards[friction.id()].is_independent());
/// let belt = Belt { guards, friction };
/// let sol = solve(&belt, Method::Dop853, (0.0, 6.0), SVector::from([0.0, 0.2]), &Options::default()).unwrap();
/// // stuck from t0, it breaks loose when the spring force k·x = k·vb·t reaches Fs: t = 5
/// let loose = sol.events.iter().find(|e| e.kind == EventKind::StickEnd).unwrap();
/// assert!((loose.t - 5.0).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// Kinetic friction force.
    pub fc: f64,
    /// Static friction force (`≥ Fc`).
    pub fs: f64,
    id: GuardId,
    velocity_index: usize,
    v_ref: f64,
}

impl Friction {
    /// Friction on the velocity `x[velocity_index]`: the guard `name`,
    /// `x[velocity_index] − v_ref`, is declared affine in `guards` (and
    /// set-valued if `fs > fc`; not independent: see
    /// [`Friction::builder`]). The reference velocity is 0 until
    /// [`relative_to`](Friction::relative_to).
    pub fn new(fc: f64, fs: f64, guards: &mut Guards, name: &str, velocity_index: usize) -> Self {
        Friction::builder(fc, fs, velocity_index).declare(guards, name)
    }
    /// A friction to declare: kinetic `fc`, static `fs`, on the velocity
    /// `x[velocity_index]`; set the reference velocity and independence on
    /// the builder, then [`declare`](FrictionBuilder::declare) it.
    pub fn builder(fc: f64, fs: f64, velocity_index: usize) -> FrictionBuilder {
        FrictionBuilder { fc, fs, velocity_index, v_ref: 0.0, independent: false }
    }
    /// The same friction relative to a reference (belt) velocity `v_ref`:
    /// its guard is `x[velocity_index] − v_ref` ([`guard_at`](Friction::guard_at)).
    /// The declaration does not change (its affine gradient is the same).
    #[must_use = "the friction is returned, not changed in place"]
    pub fn relative_to(mut self, v_ref: f64) -> Self {
        self.v_ref = v_ref;
        self
    }
    /// The friction's switching surface.
    #[must_use]
    pub fn id(&self) -> GuardId {
        self.id
    }
    /// The state component of the velocity.
    #[must_use]
    pub fn velocity_index(&self) -> usize {
        self.velocity_index
    }
    /// The reference (belt) velocity `v_ref` (0 unless set by
    /// [`relative_to`](Friction::relative_to)).
    #[must_use]
    pub fn reference_velocity(&self) -> f64 {
        self.v_ref
    }
    /// Bring the guard's declaration in `guards` up to date with `fc`, `fs`
    /// (set-valued exactly when `Fs > Fc`): for a model that changes them
    /// after construction, on the declaration it returns from
    /// [`Model::guards`](crate::Model::guards). Does nothing for a `guards`
    /// that is not the block's.
    pub fn refresh(&self, guards: &mut Guards) {
        if let Some(g) = guards.get_mut(self.id) {
            *g = g.clone().set_valued_if(self.fs > self.fc);
        }
    }
    /// The guard's value, the relative velocity `v − v_ref` computed by
    /// the caller, if `id` is the friction's guard.
    #[must_use]
    pub fn guard_value(&self, id: GuardId, relative_velocity: f64) -> Option<f64> {
        (id == self.id).then_some(relative_velocity)
    }
    /// The relative velocity `γ = x[velocity_index] − v_ref` in state `x`.
    ///
    /// # Panics
    ///
    /// If `x` has no component `velocity_index` (a run refuses such a
    /// declaration before calling the model).
    #[inline]
    #[must_use]
    pub fn relative_velocity<X: Index<usize, Output = f64> + ?Sized>(&self, x: &X) -> f64 {
        x[self.velocity_index] - self.v_ref
    }
    /// The guard's value in state `x`, `x[velocity_index] − v_ref`, if `id`
    /// is the friction's guard (`None` otherwise, so that a model's
    /// `guard()` can dispatch).
    #[inline]
    #[must_use]
    pub fn guard_at<X: Index<usize, Output = f64> + ?Sized>(&self, id: GuardId, x: &X) -> Option<f64> {
        (id == self.id).then(|| self.relative_velocity(x))
    }
    /// The friction force (opposing the relative velocity).
    #[inline]
    pub fn eval(&self, mode: &Mode) -> f64 {
        coulomb_force(mode, self.id, self.fc, self.fs)
    }
}

/// A [`Friction`] being declared ([`Friction::builder`]): the reference
/// velocity and the independence flag are set here, so that the guard is
/// declared once, complete.
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use = "nothing is declared until `declare`"]
pub struct FrictionBuilder {
    fc: f64,
    fs: f64,
    velocity_index: usize,
    v_ref: f64,
    independent: bool,
}

impl FrictionBuilder {
    /// Friction relative to the reference (belt) velocity `v_ref` (a
    /// constant: see [`Friction`]).
    pub fn relative_to(mut self, v_ref: f64) -> Self {
        self.v_ref = v_ref;
        self
    }
    /// Declare the surface [`independent`](Guard::independent): the
    /// model's friction force enters only the derivative of the contact's
    /// own velocity, `dx[velocity_index]` (a block on a belt or on the
    /// ground, whatever its springs); not a force between two moving bodies.
    /// A false declaration is refused by the run
    /// ([`InvalidGuard`](crate::SetupError::InvalidGuard)).
    pub fn independent(self) -> Self {
        self.independent_if(true)
    }
    /// [`independent`](FrictionBuilder::independent) when `on`.
    pub fn independent_if(mut self, on: bool) -> Self {
        self.independent = on;
        self
    }
    /// Declare the guard `name` in `guards` and return the block.
    pub fn declare(self, guards: &mut Guards, name: &str) -> Friction {
        let FrictionBuilder { fc, fs, velocity_index, v_ref, independent } = self;
        let id = declare_slip(guards, name, velocity_index, fs > fc, independent);
        Friction { fc, fs, id, velocity_index, v_ref }
    }
}

/// Exponential Stribeck friction with viscous friction:
/// `(Fc + (Fs − Fc)·e^{−|v|/vs})·sgn v + cv·v` (0 at `v = 0`).
///
/// Distinct from [`stribeck`], whose decay is Gaussian, `e^{−(v/vs)²}`.
///
/// ```
/// use filippov::elements::stribeck_exponential;
/// let (fc, fs, vs, cv) = (0.5, 1.0, 0.1, 0.2);
/// assert!((stribeck_exponential(1e-12, fc, fs, vs, cv) - fs).abs() < 1e-10); // Fs at breakaway
/// let v = -0.3;
/// let f = -(fc + (fs - fc) * (-3.0f64).exp()) + cv * v;
/// assert!((stribeck_exponential(v, fc, fs, vs, cv) - f).abs() < 1e-15);
/// ```
#[must_use]
pub fn stribeck_exponential(v: f64, fc: f64, fs: f64, vs: f64, cv: f64) -> f64 {
    relay(v, 1.0) * (fc + (fs - fc) * (-v.abs() / vs).exp()) + cv * v
}

/// The regularized exponential Stribeck law that keeps its static bound
/// (what [`StribeckFriction`] uses under [`Semantics::Tanh`]`(ε)`): with
/// `s = tanh(v/ε)`, the bump `ψ(s)` of [`coulomb_stiction_tanh`] and the
/// decay written smoothly, `q = s·e^{−s·v/vs}` (`s·v ≈ |v|`),
///
/// `F(v) = Fc·s + (Fs − Fc)·(ψ(s) + (1 − |ψ(s)|)·q) + cv·v`
///
/// (odd: `ψ` and `q` are).
///
/// Where the bump peaks (`|v| = STICTION_PEAK·ε`, `ψ = 1`) the law is
/// `Fc·s* + (Fs − Fc) = Fs − 1.0e-5·Fc` (the same value as
/// [`coulomb_stiction_tanh`]'s peak), and it never exceeds
/// `Fs + cv·|v|` (`|q| ≤ 1`): a load up to `Fs − 1e-5·Fc` is held with a
/// creep below `STICTION_PEAK·ε` when `ε ≪ vs`. Away from zero `ψ` decays as
/// `e^{−2|v|/ε}` and `s → sgn v`, so the law tends to
/// [`stribeck_exponential`] (to 1e-12 relative beyond `|v| ≈ 15 ε`).
/// With `Fs = Fc` it is exactly `Fc·tanh(v/ε) + cv·v`. Meant for
/// `Fs ≥ Fc`; with `Fs < Fc` (a rising curve, nothing set-valued) the block
/// uses `s·(Fc + (Fs − Fc)·e^{−s·v/vs}) + cv·v` instead.
///
/// ```
/// use filippov::elements::{stribeck_exponential, stribeck_exponential_tanh, STICTION_PEAK};
/// let (fc, fs, vs, cv, eps) = (0.5, 1.0, 0.1, 0.2, 1e-5);
/// let peak = stribeck_exponential_tanh(STICTION_PEAK * eps, fc, fs, vs, cv, eps);
/// assert!((peak - fs).abs() < 2e-5); // the static bound, kept
/// let v = 0.05; // slipping: the Stribeck curve
/// assert!((stribeck_exponential_tanh(v, fc, fs, vs, cv, eps) - stribeck_exponential(v, fc, fs, vs, cv)).abs() < 1e-12);
/// ```
#[must_use]
pub fn stribeck_exponential_tanh(v: f64, fc: f64, fs: f64, vs: f64, cv: f64, eps: f64) -> f64 {
    stribeck_of_tanh((v / eps).tanh(), v, fc, fs, vs) + cv * v
}

/// [`stribeck_exponential_tanh`] without its viscous term, from
/// `s = tanh(v/ε)` (a regularized mode's `sgn`) and `v`.
#[inline]
fn stribeck_of_tanh(s: f64, v: f64, fc: f64, fs: f64, vs: f64) -> f64 {
    let q = s * (-(s * v) / vs).exp();
    if fs > fc {
        let psi = stiction_bump(s);
        fc * s + (fs - fc) * (psi + (1.0 - psi.abs()) * q)
    } else {
        fc * s + (fs - fc) * q
    }
}

/// Exponential Stribeck friction with stiction as a block: one switching
/// surface on the relative velocity `γ = x[velocity_index] − v_ref`
/// (affine, set-valued when `Fs > Fc`), with the force
///
/// - stuck (`mode.is_sliding`, exact semantics): `Fs·λ`, the multiplier
///   `|λ| ≤ 1` that holds the contact (any load up to `Fs`);
/// - slipping: the Stribeck curve [`stribeck_exponential`],
///   `(Fc + (Fs − Fc)·e^{−|γ|/vs})·sgn γ + cv·γ`, with `sgn γ` the mode's
///   frozen side (and `|γ|` written `sgn·γ`, so that the field extends
///   smoothly past the surface inside a step);
/// - under [`Semantics::Tanh`]`(ε)`: [`stribeck_exponential_tanh`], which
///   keeps the static bound `Fs`;
/// - under [`Semantics::Naive`]: the curve with the live sign.
///
/// The one-sided limits of the curve at `γ = 0` are `±Fs`, so the static
/// bound is also the Filippov hull of the two sides: a contact sticks
/// exactly while the load is within `Fs` and breaks loose when it reaches
/// `Fs`.
///
/// ```
/// use filippov::elements::{stribeck_exponential, StribeckFriction};
/// use filippov::{Guards, Mode};
/// use filippov::nalgebra::SVector;
/// let mut guards = Guards::new();
/// let f = StribeckFriction::builder(0.5, 1.0, 0.1, 1).viscous(0.2).relative_to(0.3).declare(&mut guards, "slip");
/// let x = SVector::from([0.0, 0.1]); // slipping backwards: γ = 0.1 − 0.3
/// assert_eq!(f.guard_at(f.id(), &x), Some(0.1 - 0.3));
/// let mode = Mode::for_guards(&guards, vec![-1.0]);
/// let expected = stribeck_exponential(0.1 - 0.3, 0.5, 1.0, 0.1, 0.2);
/// assert!((f.eval(&x, &mode) - expected).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StribeckFriction {
    /// Kinetic (Coulomb) friction force, the curve's limit.
    pub fc: f64,
    /// Static friction force (`≥ Fc`), the curve at `γ → 0`.
    pub fs: f64,
    /// Stribeck velocity `vs > 0` (the decay `e^{−|γ|/vs}`).
    pub vs: f64,
    /// Viscous coefficient `cv`.
    pub cv: f64,
    id: GuardId,
    velocity_index: usize,
    v_ref: f64,
}

impl StribeckFriction {
    /// A Stribeck friction to declare: kinetic `fc`, static `fs`, Stribeck
    /// velocity `vs`, on the velocity `x[velocity_index]` (no viscous
    /// term, reference velocity 0, not independent until set on the
    /// builder).
    pub fn builder(fc: f64, fs: f64, vs: f64, velocity_index: usize) -> StribeckBuilder {
        StribeckBuilder { fc, fs, vs, cv: 0.0, velocity_index, v_ref: 0.0, independent: false }
    }
    /// The friction's switching surface.
    #[must_use]
    pub fn id(&self) -> GuardId {
        self.id
    }
    /// The state component of the velocity.
    #[must_use]
    pub fn velocity_index(&self) -> usize {
        self.velocity_index
    }
    /// The reference (belt) velocity `v_ref`.
    #[must_use]
    pub fn reference_velocity(&self) -> f64 {
        self.v_ref
    }
    /// The relative velocity `γ = x[velocity_index] − v_ref` in state `x`.
    ///
    /// # Panics
    ///
    /// If `x` has no component `velocity_index` (a run refuses such a
    /// declaration before calling the model).
    #[inline]
    #[must_use]
    pub fn relative_velocity<X: Index<usize, Output = f64> + ?Sized>(&self, x: &X) -> f64 {
        x[self.velocity_index] - self.v_ref
    }
    /// The guard's value in state `x`, `γ`, if `id` is the friction's guard.
    #[inline]
    #[must_use]
    pub fn guard_at<X: Index<usize, Output = f64> + ?Sized>(&self, id: GuardId, x: &X) -> Option<f64> {
        (id == self.id).then(|| self.relative_velocity(x))
    }
    /// The friction force in state `x` (opposing the relative velocity).
    #[inline]
    pub fn eval<X: Index<usize, Output = f64> + ?Sized>(&self, x: &X, mode: &Mode) -> f64 {
        self.force(self.relative_velocity(x), mode)
    }
    /// The friction force at relative velocity `gamma` (see the type's
    /// documentation for each semantics).
    #[inline]
    pub fn force(&self, gamma: f64, mode: &Mode) -> f64 {
        let s = mode.sgn(self.id);
        let viscous = self.cv * gamma;
        match mode.semantics() {
            Semantics::Tanh(_) => stribeck_of_tanh(s, gamma, self.fc, self.fs, self.vs) + viscous,
            _ if mode.is_sliding(self.id) => self.fs * s + viscous,
            _ => s * (self.fc + (self.fs - self.fc) * (-(s * gamma) / self.vs).exp()) + viscous,
        }
    }
}

/// A [`StribeckFriction`] being declared ([`StribeckFriction::builder`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use = "nothing is declared until `declare`"]
pub struct StribeckBuilder {
    fc: f64,
    fs: f64,
    vs: f64,
    cv: f64,
    velocity_index: usize,
    v_ref: f64,
    independent: bool,
}

impl StribeckBuilder {
    /// The viscous coefficient `cv` (default 0).
    pub fn viscous(mut self, cv: f64) -> Self {
        self.cv = cv;
        self
    }
    /// Friction relative to the reference (belt) velocity `v_ref` (a
    /// constant: see [`Friction`]).
    pub fn relative_to(mut self, v_ref: f64) -> Self {
        self.v_ref = v_ref;
        self
    }
    /// Declare the surface independent (see [`FrictionBuilder::independent`]).
    pub fn independent(self) -> Self {
        self.independent_if(true)
    }
    /// [`independent`](StribeckBuilder::independent) when `on`.
    pub fn independent_if(mut self, on: bool) -> Self {
        self.independent = on;
        self
    }
    /// Declare the guard `name` in `guards` and return the block.
    pub fn declare(self, guards: &mut Guards, name: &str) -> StribeckFriction {
        let StribeckBuilder { fc, fs, vs, cv, velocity_index, v_ref, independent } = self;
        let id = declare_slip(guards, name, velocity_index, fs > fc, independent);
        StribeckFriction { fc, fs, vs, cv, id, velocity_index, v_ref }
    }
}

/// A friction contact on one velocity component: what a [`FrictionSet`]
/// holds ([`Friction`], [`StribeckFriction`]).
pub trait Contact {
    /// The contact's switching surface.
    fn id(&self) -> GuardId;
    /// The state component of the contact's velocity.
    fn velocity_index(&self) -> usize;
    /// The reference (belt) velocity.
    fn reference_velocity(&self) -> f64;
    /// The friction force at relative velocity `gamma` (opposing it).
    fn force(&self, gamma: f64, mode: &Mode) -> f64;
}

impl Contact for Friction {
    fn id(&self) -> GuardId {
        self.id
    }
    fn velocity_index(&self) -> usize {
        self.velocity_index
    }
    fn reference_velocity(&self) -> f64 {
        self.v_ref
    }
    #[inline]
    fn force(&self, _gamma: f64, mode: &Mode) -> f64 {
        self.eval(mode)
    }
}

impl Contact for StribeckFriction {
    fn id(&self) -> GuardId {
        self.id
    }
    fn velocity_index(&self) -> usize {
        self.velocity_index
    }
    fn reference_velocity(&self) -> f64 {
        self.v_ref
    }
    #[inline]
    fn force(&self, gamma: f64, mode: &Mode) -> f64 {
        StribeckFriction::force(self, gamma, mode)
    }
}

/// A boxed contact is a contact, so that one [`FrictionSet`] can hold
/// contacts of different laws (`FrictionSet<Box<dyn Contact + Send + Sync>>`,
/// filled with [`FrictionSet::push`]).
impl<C: Contact + ?Sized> Contact for Box<C> {
    fn id(&self) -> GuardId {
        (**self).id()
    }
    fn velocity_index(&self) -> usize {
        (**self).velocity_index()
    }
    fn reference_velocity(&self) -> f64 {
        (**self).reference_velocity()
    }
    #[inline]
    fn force(&self, gamma: f64, mode: &Mode) -> f64 {
        (**self).force(gamma, mode)
    }
}

/// A contact builder a [`FrictionSet`] declares ([`FrictionBuilder`],
/// [`StribeckBuilder`]).
pub trait DeclareContact {
    /// The block it declares.
    type Contact: Contact;
    /// The state component of the contact's velocity.
    fn velocity_index(&self) -> usize;
    /// Is the contact to be declared independent?
    fn is_independent(&self) -> bool;
    /// The builder with the independence flag `on`.
    #[must_use]
    fn with_independent(self, on: bool) -> Self;
    /// Declare the contact's guard `name` in `guards`.
    fn declare_in(self, guards: &mut Guards, name: &str) -> Self::Contact;
}

impl DeclareContact for FrictionBuilder {
    type Contact = Friction;
    fn velocity_index(&self) -> usize {
        self.velocity_index
    }
    fn is_independent(&self) -> bool {
        self.independent
    }
    fn with_independent(self, on: bool) -> Self {
        self.independent_if(on)
    }
    fn declare_in(self, guards: &mut Guards, name: &str) -> Friction {
        self.declare(guards, name)
    }
}

impl DeclareContact for StribeckBuilder {
    type Contact = StribeckFriction;
    fn velocity_index(&self) -> usize {
        self.velocity_index
    }
    fn is_independent(&self) -> bool {
        self.independent
    }
    fn with_independent(self, on: bool) -> Self {
        self.independent_if(on)
    }
    fn declare_in(self, guards: &mut Guards, name: &str) -> StribeckFriction {
        self.declare(guards, name)
    }
}

/// Several friction contacts of one model, declared and dispatched
/// together: [`guard_at`](FrictionSet::guard_at) answers for every
/// contact's guard (in O(1), whatever the number of contacts) and
/// [`forces`](FrictionSet::forces) gives every contact's force, so the
/// model's `guard()` is one line and has no `Option` chain. The contacts
/// share one law type `C` ([`Friction`] by default); contacts of different
/// laws go in a `FrictionSet<Box<dyn Contact + Send + Sync>>`, filled with
/// [`push`](FrictionSet::push).
///
/// Independence ([`FrictionBuilder::independent`]): a contact's surface
/// may be declared independent when its force enters only the derivative
/// of its own velocity, `dx[velocity_index]`, and no other contact acts on
/// that velocity. The set keeps the second condition: a contact asked
/// independent on a velocity that an earlier contact of the set already
/// uses is declared coupled (two independent surfaces on one component
/// would make the engine's diagonal multiplier solve wrong; the coupled
/// solve is right, only slower). The first condition is the model's
/// `rhs`; a false declaration is refused by the run
/// ([`InvalidGuard`](crate::SetupError::InvalidGuard)).
///
/// ```
/// use filippov::elements::{Friction, FrictionSet};
/// use filippov::{solve, GuardId, Guards, Method, Mode, Model, Options};
/// use filippov::nalgebra::{Const, SVector};
///
/// /// Two blocks on a belt at vb, coupled by a spring, one spring to the wall.
/// struct TwoBlocks { guards: Guards, contacts: FrictionSet }
///
/// impl Model for TwoBlocks {
///     type N = Const<4>;
///     fn dim(&self) -> Const<4> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 4>, mode: &Mode, dx: &mut SVector<f64, 4>) {
///         let [f1, f2] = [0, 1].map(|k| self.contacts.force(k, x, mode));
///         let coupling = 2.0 * (x[2] - x[0]);
///         dx[0] = x[1];
///         dx[1] = -x[0] + coupling - f1;
///         dx[2] = x[3];
///         dx[3] = -coupling - f2;
///     }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _mode: &Mode) -> f64 {
///         self.contacts.guard_at(id, x).unwrap_or(f64::NAN)
///     }
/// }
///
/// let vb = 0.2;
/// let mut guards = Guards::new();
/// let mut contacts = FrictionSet::new();
/// for (name, v) in [("slip1", 1), ("slip2", 3)] {
///     // each force acts on its own block only: independent
///     contacts.add(&mut guards, name, Friction::builder(0.5, 1.0, v).relative_to(vb).independent());
/// }
/// let model = TwoBlocks { guards, contacts };
/// let x0 = SVector::from([0.0, vb, 0.0, vb]); // both stuck at t0
/// let sol = solve(&model, Method::Dop853, (0.0, 30.0), x0, &Options::default()).unwrap();
/// assert!(!sol.sliding_intervals(model.contacts[1].id()).is_empty());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionSet<C = Friction> {
    contacts: Vec<C>,
    /// Per guard index of the declaration: 1 + the contact's position in
    /// `contacts`, 0 for a guard that is not a contact's.
    slot: Vec<u32>,
}

impl<C> Default for FrictionSet<C> {
    fn default() -> Self {
        FrictionSet { contacts: Vec::new(), slot: Vec::new() }
    }
}

impl<C: Contact> FrictionSet<C> {
    /// An empty set.
    #[must_use]
    pub fn new() -> Self {
        FrictionSet::default()
    }
    /// Declare the contact `builder` as guard `name` in `guards` (see the
    /// type's documentation for independence); returns its position in
    /// the set.
    pub fn add<B: DeclareContact<Contact = C>>(&mut self, guards: &mut Guards, name: &str, builder: B) -> usize {
        let vi = builder.velocity_index();
        let shared = self.contacts.iter().any(|c| c.velocity_index() == vi);
        let independent = builder.is_independent() && !shared;
        let contact = builder.with_independent(independent).declare_in(guards, name);
        self.push(contact)
    }
    /// Add a contact declared elsewhere (its declaration as it was made);
    /// returns its position in the set.
    pub fn push(&mut self, contact: C) -> usize {
        let i = contact.id().index();
        if self.slot.len() <= i {
            self.slot.resize(i + 1, 0);
        }
        self.contacts.push(contact);
        // more than 2³² contacts cannot be declared (`GuardId` is 32-bit)
        self.slot[i] = u32::try_from(self.contacts.len()).unwrap_or(u32::MAX);
        self.contacts.len() - 1
    }
    /// Number of contacts.
    #[must_use]
    pub fn len(&self) -> usize {
        self.contacts.len()
    }
    /// True when the set has no contact.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.contacts.is_empty()
    }
    /// The contacts, in the order they were added.
    #[must_use]
    pub fn contacts(&self) -> &[C] {
        &self.contacts
    }
    /// The position of the contact whose guard is `id`, `None` if `id` is
    /// not a contact's (another guard, or a handle of another declaration).
    #[inline]
    #[must_use]
    pub fn position(&self, id: GuardId) -> Option<usize> {
        let k = (*self.slot.get(id.index())? as usize).checked_sub(1)?;
        (self.contacts.get(k)?.id() == id).then_some(k)
    }
    /// The value of guard `id` in state `x`, the relative velocity
    /// `x[velocity_index] − v_ref` of its contact, if `id` is one of the
    /// set's guards.
    #[inline]
    #[must_use]
    pub fn guard_at<X: Index<usize, Output = f64> + ?Sized>(&self, id: GuardId, x: &X) -> Option<f64> {
        self.position(id).map(|k| relative(&self.contacts[k], x))
    }
    /// The force of contact `k` in state `x`.
    ///
    /// # Panics
    ///
    /// If `k ≥ len()`.
    #[inline]
    pub fn force<X: Index<usize, Output = f64> + ?Sized>(&self, k: usize, x: &X, mode: &Mode) -> f64 {
        let c = &self.contacts[k];
        c.force(relative(c, x), mode)
    }
    /// Every contact's force in state `x`, in the order of the set.
    pub fn forces<'a, X: Index<usize, Output = f64> + ?Sized>(
        &'a self,
        x: &'a X,
        mode: &'a Mode,
    ) -> impl ExactSizeIterator<Item = f64> + 'a {
        self.contacts.iter().map(move |c| c.force(relative(c, x), mode))
    }
}

/// `x[velocity_index] − v_ref` of contact `c`.
#[inline]
fn relative<C: Contact, X: Index<usize, Output = f64> + ?Sized>(c: &C, x: &X) -> f64 {
    x[c.velocity_index()] - c.reference_velocity()
}

/// `set[k]`: contact `k`.
///
/// # Panics
///
/// If `k ≥ len()`.
impl<C> Index<usize> for FrictionSet<C> {
    type Output = C;
    fn index(&self, k: usize) -> &C {
        &self.contacts[k]
    }
}

/// A quantizer `Δ·round(u/Δ)` over `levels` levels either side of zero,
/// as a block: one switching guard per level edge `u − (j + ½)Δ`,
/// `j = −levels … levels − 1`, named `{name}_edge{e}`. (Edges beyond the
/// range are not watched: the output saturates at `±levels·Δ`.)
#[derive(Debug, Clone, PartialEq)]
pub struct Quantizer {
    /// The quantum `Δ`.
    pub delta: f64,
    levels: usize,
    /// The edges' handles, consecutive in the declaration.
    edges: Vec<GuardId>,
}

impl Quantizer {
    /// A quantizer whose `2·levels` edge guards are declared in `guards`.
    pub fn new(delta: f64, levels: usize, guards: &mut Guards, name: &str) -> Self {
        let edges = (0..2 * levels).map(|e| guards.add(Guard::switching(format!("{name}_edge{e}")))).collect();
        Quantizer { delta, levels, edges }
    }
    /// Levels either side of zero.
    #[must_use]
    pub fn levels(&self) -> usize {
        self.levels
    }
    /// Number of guards (`2·levels`).
    #[must_use]
    pub fn n_guards(&self) -> usize {
        2 * self.levels
    }
    /// The handle of edge `e` (`0 … 2·levels − 1`).
    ///
    /// # Panics
    ///
    /// If `e` is out of range.
    #[must_use]
    pub fn edge(&self, e: usize) -> GuardId {
        assert!(e < self.n_guards(), "Quantizer::edge: edge {e} of {}", self.n_guards());
        self.edges[e]
    }
    /// The edge number of `id` if it is one of this block's guards.
    #[must_use]
    pub fn edge_of(&self, id: GuardId) -> Option<usize> {
        let first = self.edges.first()?;
        let e = id.index().wrapping_sub(first.index());
        (self.edges.get(e) == Some(&id)).then_some(e)
    }
    /// Value of edge `e` for input `u`.
    #[must_use]
    pub fn edge_value(&self, e: usize, u: f64) -> f64 {
        u - (e as f64 - self.levels as f64 + 0.5) * self.delta
    }
    /// The value of guard `id` for input `u` if it is one of this block's.
    #[must_use]
    pub fn guard_value(&self, id: GuardId, u: f64) -> Option<f64> {
        self.edge_of(id).map(|e| self.edge_value(e, u))
    }
    /// Output: the number of edges the input is above, from the frozen sides.
    pub fn eval(&self, mode: &Mode) -> f64 {
        let above = (0..self.n_guards()).filter(|&e| mode.side(self.edge(e)) > 0.0).count();
        (above as f64 - self.levels as f64) * self.delta
    }
}

/// Coulomb friction law seen from a model: kinetic `Fc` while slipping
/// (`mode.sgn(id) = ±1`), static `Fs·λ`, `λ ∈ [−1, 1]` while stuck. The
/// force opposes the relative velocity.
///
/// What it does with the static bound under each [`Semantics`]: exact, the
/// set-valued law above; [`Semantics::Tanh`]`(ε)` (never stuck), the smooth
/// stiction law [`coulomb_stiction_tanh`] of `tanh(v/ε) = mode.sgn(id)`,
/// which reaches `Fs` near `|v| ≈ 6.1 ε` and is exactly `Fc·tanh(v/ε)` when
/// `Fs = Fc`; [`Semantics::Naive`], `Fc·sgn(v)` (the static bound is lost).
///
/// ```
/// use filippov::elements::{coulomb_force, coulomb_stiction_tanh, STICTION_PEAK};
/// use filippov::{Guard, Guards, Mode, Semantics};
/// let mut guards = Guards::new();
/// let slip = guards.add(Guard::switching("slip").set_valued());
/// let eps = 1e-3;
/// let v = STICTION_PEAK * eps; // where the regularized law peaks
/// let mode = Mode::for_guards(&guards, vec![(v / eps).tanh()]).with_semantics(Semantics::Tanh(eps));
/// let f = coulomb_force(&mode, slip, 0.5, 1.0);
/// assert_eq!(f, coulomb_stiction_tanh(v, 0.5, 1.0, eps));
/// assert!((f - 1.0).abs() < 1e-5 * 0.5); // Fs, to 1e-5·Fc
/// ```
#[inline]
pub fn coulomb_force(mode: &Mode, id: GuardId, fc: f64, fs: f64) -> f64 {
    let sgn = mode.sgn(id);
    match mode.semantics() {
        Semantics::Tanh(_) if fs > fc => stiction_of_tanh(sgn, fc, fs),
        _ if mode.is_sliding(id) => fs * sgn,
        _ => fc * sgn,
    }
}

/// Exponent `n` of the stiction bump `c·s^n·(1 − s²)`, `s = tanh(v/ε)`
/// (odd, so the law is odd). Its peak sits at `s*² = n/(n + 2)`, where the
/// kinetic part `Fc·s*` falls short of `Fc` by `Fc·(1 − s*) ≈ Fc/(n + 2)`:
/// `n = 99 999` makes that shortfall 1e-5·Fc, with the peak at `|v| ≈ 6.1 ε`.
const STICTION_EXPONENT: i32 = 99_999;

/// `c = 1/(s*^n (1 − s*²)) = ((n + 2)/n)^(n/2)·(n + 2)/2`, so that the bump
/// peaks at exactly 1 (checked by the unit test `stiction_law_peaks_at_fs`).
const STICTION_SCALE: f64 = 135_914.091_420_687_04;

/// Where the regularized stiction law [`coulomb_stiction_tanh`] reaches its
/// static peak, in units of ε: `|v| = STICTION_PEAK·ε`, with
/// `STICTION_PEAK = artanh(s*) = arcosh(√((n + 2)/2)) ≈ 6.1030` for the
/// bump's exponent `n = 99 999`. A load up to `Fs` is held with a creep
/// `|v| ≤ STICTION_PEAK·ε`; a threshold a little above it (`2·STICTION_PEAK·ε`
/// in the guide's comparison) tells stuck from slipping in a regularized run.
pub const STICTION_PEAK: f64 = 6.103_036_322_752_587;

/// Regularized Coulomb friction that keeps its static bound: with
/// `u = v/ε`, `s = tanh(u)`,
///
/// `F(v) = Fc·s + (Fs − Fc)·ψ(s)`,  `ψ(s) = c·s^n·(1 − s²)`,  `n = 99 999`,
///
/// `c = ((n + 2)/n)^(n/2)·(n + 2)/2 ≈ 135 914.09`. The bump `ψ` (in `u`:
/// `c·tanhⁿ(u)·sech²(u)`, a Brown–McPhee-like stiction term) is 0 at
/// `v = 0`, peaks at exactly 1 at `|u| = STICTION_PEAK ≈ 6.1030`, and
/// decays as `≈ 2e(n + 2)·e^{−2|u|}` (below 1e-3 beyond `|u| ≈ 10.06`): the
/// law rises from 0 through `Fc·tanh(u)` (which it equals to 1.4e-27·(Fs − Fc) for
/// `|u| ≤ 4`) to its peak `Fs − Fc·(1 − s*) = Fs − 1.0e-5·Fc` (for
/// `Fs − Fc ≥ Fc/2` the maximum of `F` is that value to 1e-10·Fc, at the
/// same `u` to 1e-5; the excess grows as ≈ 5e-11·Fc²/(Fs − Fc), so below
/// `Fs − Fc ≈ 5e-6·Fc` the bump no longer makes a peak and the law is
/// kinetic in effect)
/// and falls back to the kinetic `Fc·sgn(v)` (to `1e-3·(Fs − Fc)` beyond
/// `|v| ≈ 10 ε`). For `Fs ≥ Fc` it increases on `0 ≤ u ≤ STICTION_PEAK`, so every load
/// `|F| < Fs − 1e-5·Fc` has exactly one creep velocity on that branch,
/// `|v| < STICTION_PEAK·ε` (for `|F| < Fc`: `v ≈ ε·artanh(F/Fc)`).
///
/// With `Fs = Fc` it is exactly `Fc·tanh(v/ε)`. Meant for `Fs ≥ Fc`
/// (with `Fs < Fc` it is not monotone, and [`coulomb_force`] keeps the
/// plain `Fc·tanh` there). This is the law
/// [`coulomb_force`] (and so [`Friction`]) uses under
/// [`Semantics::Tanh`]`(ε)`; a model's own law can call it after reading
/// [`Mode::semantics`].
#[must_use]
pub fn coulomb_stiction_tanh(v: f64, fc: f64, fs: f64, eps: f64) -> f64 {
    stiction_of_tanh((v / eps).tanh(), fc, fs)
}

/// [`coulomb_stiction_tanh`] of `s = tanh(v/ε)` (what a regularized mode's
/// `sgn` holds): a polynomial in `s`, so no `artanh` is needed.
#[inline]
fn stiction_of_tanh(s: f64, fc: f64, fs: f64) -> f64 {
    fc * s + (fs - fc) * stiction_bump(s)
}

/// The stiction bump `ψ(s) = c·s^n·(1 − s²)` (peak exactly 1 at
/// `s*² = n/(n + 2)`).
#[inline]
fn stiction_bump(s: f64) -> f64 {
    STICTION_SCALE * s.powi(STICTION_EXPONENT) * ((1.0 - s) * (1.0 + s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_functions_match_their_definitions() {
        assert_eq!(sat(-3.0, 1.5), -1.5);
        assert_eq!(deadzone(0.05, 0.1), 0.0);
        assert!((deadzone(-0.3, 0.1) + 0.2).abs() < 1e-15);
        assert_eq!(relay(0.0, 2.0), 0.0);
        assert!((quantize(0.26, 0.1) - 0.3).abs() < 1e-15);
        assert!((coulomb_viscous(-1.0, 0.4, 0.8) + 1.2).abs() < 1e-15);
        assert!((stribeck(1e-9, 0.5, 1.0, 0.1) - 1.0).abs() < 1e-12);
        assert_eq!(cubic_spring(2.0, 4.0, 8.0), 72.0);
    }

    /// The stated constants of the stiction law: the bump peaks at exactly
    /// 1 at `u = STICTION_PEAK` (the peak of `c·s^n(1 − s²)` at
    /// `s*² = n/(n + 2)`), the law there is `Fs − Fc(1 − s*)`, and it is
    /// `Fc·tanh` bit for bit when `Fs = Fc`.
    #[test]
    fn stiction_law_peaks_at_fs() {
        let n = f64::from(STICTION_EXPONENT);
        let s_star = (n / (n + 2.0)).sqrt();
        assert!((STICTION_PEAK - s_star.atanh()).abs() < 1e-9);
        assert!((STICTION_PEAK - (0.5 * n + 1.0).sqrt().acosh()).abs() < 1e-12);
        let c = ((n / 2.0) * (2.0 / n).ln_1p()).exp() * (n + 2.0) / 2.0;
        assert!((STICTION_SCALE - c).abs() < 1e-9 * c);
        let (fc, fs, eps) = (0.5, 1.0, 1e-3);
        let bump = |u: f64| (coulomb_stiction_tanh(u * eps, fc, fs, eps) - fc * u.tanh()) / (fs - fc);
        // ψ(s*) = 1 to the rounding of s^n (n·ulp ≈ 1e-11 relative)
        assert!((bump(STICTION_PEAK) - 1.0).abs() < 1e-9, "{}", bump(STICTION_PEAK));
        let peak = coulomb_stiction_tanh(STICTION_PEAK * eps, fc, fs, eps);
        assert!((peak - (fs - fc * (1.0 - s_star))).abs() < 1e-10, "{peak}");
        assert!((fs - peak - 1.0e-5 * fc).abs() < 1e-9 * fc);
        // the maximum over a fine grid around the peak is the same to 1e-10 Fc
        let max =
            (-2000..2000).map(|i| coulomb_stiction_tanh((STICTION_PEAK + f64::from(i) * 1e-5) * eps, fc, fs, eps));
        assert!(max.fold(0.0, f64::max) - peak < 1e-10 * fc);
        // increasing up to the peak, the bump negligible for |u| ≤ 4, odd,
        // tends to the kinetic law
        let f = |u: f64| coulomb_stiction_tanh(u * eps, fc, fs, eps);
        assert!((0..610).all(|i| f(f64::from(i) * 1e-2) < f(f64::from(i + 1) * 1e-2)));
        assert!(bump(4.0) < 1e-26 && bump(10.0) < 1.2e-3 && bump(20.0) < 1e-11);
        assert_eq!(f(-STICTION_PEAK), -peak);
        for u in [0.0, 1e-3, 0.3, 2.0, 6.1, 30.0, -5.0] {
            assert_eq!(coulomb_stiction_tanh(u * eps, fc, fc, eps), fc * u.tanh(), "u = {u}");
        }
    }

    /// `coulomb_force` under each semantics, from a hand-built mode.
    #[test]
    fn coulomb_force_follows_the_semantics() {
        let mut guards = Guards::new();
        let slip = guards.add(Guard::switching("slip").set_valued());
        let s = 0.9f64;
        let mode = |sem| Mode::for_guards(&guards, vec![s]).with_semantics(sem);
        assert_eq!(coulomb_force(&mode(Semantics::Exact), slip, 0.5, 1.0), 0.5 * s);
        assert_eq!(coulomb_force(&mode(Semantics::Naive), slip, 0.5, 1.0), 0.5 * s);
        let eps = 1e-2;
        let v = s.atanh() * eps;
        let reg = coulomb_force(&mode(Semantics::Tanh(eps)), slip, 0.5, 1.0);
        assert!((reg - coulomb_stiction_tanh(v, 0.5, 1.0, eps)).abs() < 1e-15);
        assert_eq!(coulomb_force(&mode(Semantics::Tanh(eps)), slip, 0.5, 0.5), 0.5 * s);
    }

    /// The exponential Stribeck law: `Fs` at breakaway, the curve, odd; its
    /// regularization keeps the peak `Fs − 1e-5·Fc` at `STICTION_PEAK·ε`,
    /// never exceeds `Fs` (plus the viscous term), tends to the curve, and
    /// is `Fc·tanh` exactly when `Fs = Fc`.
    #[test]
    fn exponential_stribeck_and_its_regularization() {
        let (fc, fs, vs, cv) = (0.5, 1.0, 0.1, 0.0);
        assert_eq!(stribeck_exponential(0.0, fc, fs, vs, cv), 0.0);
        assert!((stribeck_exponential(1e-14, fc, fs, vs, cv) - fs).abs() < 1e-12);
        assert!(
            (stribeck_exponential(0.1, fc, fs, vs, 0.3) - (fc + (fs - fc) / std::f64::consts::E + 0.03)).abs() < 1e-15
        );
        assert_eq!(stribeck_exponential(-0.2, fc, fs, vs, 0.3), -stribeck_exponential(0.2, fc, fs, vs, 0.3));
        let eps = 1e-6;
        let n = f64::from(STICTION_EXPONENT);
        let s_star = (n / (n + 2.0)).sqrt();
        let f = |u: f64| stribeck_exponential_tanh(u * eps, fc, fs, vs, cv, eps);
        let peak = f(STICTION_PEAK);
        // ψ(s*) = 1 to the rounding of s^n (1e-9, as in stiction_law_peaks_at_fs)
        assert!((peak - (fc * s_star + (fs - fc))).abs() < 1e-9, "{peak}");
        assert!((0..100_000).all(|i| f(f64::from(i) * 1e-3) <= fs), "bounded by Fs");
        assert!((0..100_000).all(|i| f(-f64::from(i) * 1e-3) == -f(f64::from(i) * 1e-3)), "odd");
        for u in [20.0, 50.0, 1e3, 1e5, -3e4] {
            let (reg, curve) = (f(u), stribeck_exponential(u * eps, fc, fs, vs, cv));
            assert!((reg - curve).abs() < 1e-12, "u = {u}: {reg} vs {curve}");
        }
        for u in [0.0, 1e-3, 0.3, 2.0, 6.1, 30.0, -5.0] {
            let v = u * eps;
            assert_eq!(stribeck_exponential_tanh(v, fc, fc, vs, 0.3, eps), fc * u.tanh() + 0.3 * v, "u = {u}");
        }
    }

    /// The Stribeck block's force under each semantics, from hand-built modes.
    #[test]
    fn stribeck_block_follows_the_semantics() {
        let mut guards = Guards::new();
        let b = StribeckFriction::builder(0.5, 1.0, 0.1, 1).viscous(0.2).relative_to(0.3).declare(&mut guards, "slip");
        assert!(guards[b.id()].is_set_valued() && !guards[b.id()].is_independent());
        assert_eq!(guards[b.id()].gradient(), Some(&[(1, 1.0)][..]));
        let x = [0.0, 0.5]; // γ = 0.2
        let g = 0.5 - 0.3;
        let slipping = Mode::for_guards(&guards, vec![1.0]);
        assert_eq!(b.eval(&x[..], &slipping), stribeck_exponential(g, 0.5, 1.0, 0.1, 0.2));
        let mut stuck = Mode::for_guards(&guards, vec![0.25]);
        stuck.set_sliding(0, true);
        assert_eq!(b.force(0.0, &stuck), 0.25); // Fs·λ
        let eps = 1e-3;
        let reg = Mode::for_guards(&guards, vec![(g / eps).tanh()]).with_semantics(Semantics::Tanh(eps));
        assert!((b.eval(&x[..], &reg) - stribeck_exponential_tanh(g, 0.5, 1.0, 0.1, 0.2, eps)).abs() < 1e-15);
    }

    /// A set dispatches every contact's guard and no other, and declares a
    /// second contact on one velocity coupled.
    #[test]
    fn friction_set_dispatches_and_keeps_independence_sound() {
        let mut guards = Guards::new();
        let other = guards.add(Guard::kink("other"));
        let mut set = FrictionSet::new();
        let a = set.add(&mut guards, "a", Friction::builder(0.5, 1.0, 1).relative_to(0.2).independent());
        let b = set.add(&mut guards, "b", Friction::builder(0.5, 0.5, 3).independent());
        let c = set.add(&mut guards, "c", Friction::builder(0.1, 0.2, 1).independent());
        assert_eq!((a, b, c), (0, 1, 2));
        assert!(guards[set[a].id()].is_independent() && guards[set[b].id()].is_independent());
        assert!(!guards[set[c].id()].is_independent(), "a second contact on x[1] is coupled");
        assert!(guards[set[a].id()].is_set_valued() && !guards[set[b].id()].is_set_valued());
        let x = [0.0, 0.7, 0.0, -0.4];
        assert_eq!(set.guard_at(set[a].id(), &x[..]), Some(0.7 - 0.2));
        assert_eq!(set.guard_at(set[b].id(), &x[..]), Some(-0.4));
        assert_eq!(set.guard_at(other, &x[..]), None);
        let foreign = Guards::new().add(Guard::kink("x"));
        assert_eq!(set.position(foreign), None);
        let mode = Mode::for_guards(&guards, vec![1.0, 1.0, -1.0, 1.0]);
        let f: Vec<f64> = set.forces(&x[..], &mode).collect();
        assert_eq!(f, vec![0.5, -0.5, 0.1]);
        assert_eq!(set.force(1, &x[..], &mode), -0.5);
        // contacts of two laws in one set, boxed
        let mut mixed: FrictionSet<Box<dyn Contact + Send + Sync>> = FrictionSet::new();
        let s = StribeckFriction::builder(0.5, 1.0, 0.1, 3).declare(&mut guards, "s");
        mixed.push(Box::new(set[a]));
        mixed.push(Box::new(s));
        let mode = Mode::for_guards(&guards, vec![1.0, 1.0, -1.0, 1.0, -1.0]);
        let f: Vec<f64> = mixed.forces(&x[..], &mode).collect();
        assert_eq!(f, vec![0.5, stribeck_exponential(-0.4, 0.5, 1.0, 0.1, 0.0)]);
        assert_eq!(mixed.guard_at(s.id(), &x[..]), Some(-0.4));
    }

    #[test]
    fn hysteresis_and_backlash_have_memory() {
        let mut r = HysteresisRelay { on: 0.5, off: -0.5, m: 1.0, state: -1.0 };
        assert_eq!(r.update(0.2), -1.0);
        assert_eq!(r.update(0.6), 1.0);
        assert_eq!(r.update(0.0), 1.0); // remembers
        assert_eq!(r.update(-0.6), -1.0);
        let mut b = Backlash { width: 0.2, output: 0.0 };
        assert_eq!(b.update(0.05), 0.0); // inside the gap
        assert!((b.update(0.5) - 0.4).abs() < 1e-15);
        assert!((b.update(0.45) - 0.4).abs() < 1e-15); // reversal: play first
        assert!((b.update(0.0) - 0.1).abs() < 1e-15);
    }

    #[test]
    fn quantizer_block_counts_edges() {
        let mut guards = Guards::new();
        let other = guards.add(Guard::kink("before"));
        let q = Quantizer::new(0.1, 3, &mut guards, "q");
        assert_eq!(guards.len(), 7);
        assert_eq!(guards.name(q.edge(5)), Some("q_edge5"));
        assert_eq!(q.edge_of(q.edge(2)), Some(2));
        assert_eq!(q.edge_of(other), None);
        for &u in &[-0.27, -0.04, 0.0, 0.06, 0.16, 0.24] {
            let signs: Vec<f64> = guards
                .ids()
                .map(|id| match q.guard_value(id, u) {
                    Some(h) if h > 0.0 => 1.0,
                    Some(_) => -1.0,
                    None => 1.0,
                })
                .collect();
            let mode = Mode::for_guards(&guards, signs);
            assert!((q.eval(&mode) - quantize(u, 0.1)).abs() < 1e-12, "u = {u}");
        }
    }

    #[test]
    fn blocks_dispatch_their_own_guards() {
        let mut guards = Guards::new();
        let s = Saturation::new(1.5, &mut guards, "sat");
        let d = DeadZone::new(0.1, &mut guards, "dz");
        let r = Relay::new(2.0, &mut guards, "relay");
        assert_eq!(s.guard_value(s.lo(), 2.0), Some(3.5));
        assert_eq!(s.guard_value(d.hi(), 2.0), None);
        assert_eq!(d.guard_value(d.hi(), 0.3), Some(0.3 - 0.1));
        assert_eq!(r.guard_value(r.id(), -0.5), Some(-0.5));
        let mode = Mode::for_guards(&guards, vec![-1.0, 1.0, 1.0, 1.0, -1.0]);
        assert_eq!(s.eval(0.7, &mode), 0.7);
        assert!((d.eval(0.3, &mode) - 0.2).abs() < 1e-15);
        assert_eq!(r.eval(&mode), -2.0);
    }
}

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

use crate::model::{Direction, Guard, GuardId, Guards};
use crate::model::{Mode, Semantics};
use std::ops::{Index, IndexMut};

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

// ---- blocks with discrete memory ----

/// The layout of a model's discrete memory ([`Model::initial_memory`](crate::Model::initial_memory)):
/// each block with memory takes its slots from it when it is built, so that
/// blocks composed in one model never share a slot.
///
/// ```
/// use filippov::elements::Memory;
/// let mut memory = Memory::new();
/// assert_eq!((memory.slot(), memory.slot()), (0, 1));
/// assert_eq!(memory.len(), 2);
/// assert_eq!(memory.zeros(), vec![0, 0]);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Memory {
    slots: usize,
}

impl Memory {
    /// An empty layout.
    #[must_use]
    pub fn new() -> Self {
        Memory::default()
    }
    /// Take the next free slot (its index in the model's memory).
    pub fn slot(&mut self) -> usize {
        self.slots += 1;
        self.slots - 1
    }
    /// Number of slots taken.
    #[must_use]
    pub fn len(&self) -> usize {
        self.slots
    }
    /// No slot taken?
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.slots == 0
    }
    /// A memory of this layout, all zero (for `initial_memory` to fill in).
    #[must_use]
    pub fn zeros(&self) -> Vec<i64> {
        vec![0; self.slots]
    }
}

/// Relay with hysteresis as a block whose state is a slot of the model's
/// discrete memory (`+1` on, `−1` off). One reset guard `name` whose
/// threshold moves with the state: `u − off` while on, `u − on` while off.
/// Its zero is always a switch: the block's [`reset`](Self::reset) flips
/// the slot, after which the guard is `off − on` or `on − off` away from
/// zero, so nothing slides or chatters there. The output `±M` is read from
/// memory, frozen between switches.
///
/// The model delegates to it: [`initial`](Self::initial) in
/// `initial_memory`, [`guard_value`](Self::guard_value) in `guard`,
/// [`reset`](Self::reset) in `reset`, [`output`](Self::output) in `rhs`.
/// Declare the guard [`affine`](HysteresisRelayBuilder::affine) when the
/// input is (the event state is then projected onto the threshold).
///
/// ```
/// use filippov::elements::{HysteresisRelayBlock, Memory};
/// use filippov::{solve, GuardId, Guards, Method, Mode, Model, Options};
/// use filippov::nalgebra::{Const, SVector};
///
/// /// x' = −x − 2·y, y the relay's output switching at x = ±0.5 (negative
/// /// feedback: a limit cycle).
/// struct Loop { guards: Guards, memory: Memory, relay: HysteresisRelayBlock }
/// impl Model for Loop {
///     type N = Const<1>;
///     fn dim(&self) -> Const<1> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
///         dx[0] = -x[0] - 2.0 * self.relay.output(mode);
///     }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 1>, mode: &Mode) -> f64 {
///         self.relay.guard_value(id, x[0], mode).unwrap_or(f64::NAN)
///     }
///     fn initial_memory(&self, _t0: f64, x0: &SVector<f64, 1>) -> Vec<i64> {
///         let mut m = self.memory.zeros();
///         m[self.relay.slot()] = self.relay.initial(x0[0]);
///         m
///     }
///     fn reset(&self, id: GuardId, _t: f64, _x: &mut SVector<f64, 1>, memory: &mut [i64], _mode: &Mode) {
///         self.relay.reset(id, memory);
///     }
/// }
///
/// let (mut guards, mut memory) = (Guards::new(), Memory::new());
/// let relay = HysteresisRelayBlock::builder(0.5, -0.5, 1.0).affine(vec![(0, 1.0)]).declare(&mut guards, &mut memory, "relay");
/// let model = Loop { guards, memory, relay };
/// let sol = solve(&model, Method::Dop853, (0.0, 10.0), SVector::from([0.0]), &Options::default().rtol(1e-10).atol(1e-12)).unwrap();
/// // the limit cycle between ±0.5: half-period ln((2 + 0.5)/(2 − 0.5))
/// let t: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
/// assert!((t[2] - t[1] - (2.5f64 / 1.5).ln()).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HysteresisRelayBlock {
    /// Switch-on threshold.
    pub on: f64,
    /// Switch-off threshold (`off < on`).
    pub off: f64,
    /// Output amplitude.
    pub m: f64,
    id: GuardId,
    slot: usize,
}

/// A hysteresis relay to declare ([`HysteresisRelayBlock::builder`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HysteresisRelayBuilder {
    on: f64,
    off: f64,
    m: f64,
    gradient: Option<Vec<(usize, f64)>>,
}

impl HysteresisRelayBuilder {
    /// The input is affine in the state with this sparse gradient (so is
    /// the guard: its offset, the threshold, depends on memory only).
    #[must_use]
    pub fn affine(mut self, gradient: Vec<(usize, f64)>) -> Self {
        self.gradient = Some(gradient);
        self
    }
    /// Declare the guard `name` in `guards` and take a slot of `memory`.
    pub fn declare(self, guards: &mut Guards, memory: &mut Memory, name: &str) -> HysteresisRelayBlock {
        let mut guard = Guard::reset(name);
        if let Some(g) = self.gradient {
            guard = guard.affine(g);
        }
        let id = guards.add(guard);
        HysteresisRelayBlock { on: self.on, off: self.off, m: self.m, id, slot: memory.slot() }
    }
}

impl HysteresisRelayBlock {
    /// A hysteresis relay (input not declared affine): guard `name` in
    /// `guards`, state in a slot of `memory`.
    pub fn new(on: f64, off: f64, m: f64, guards: &mut Guards, memory: &mut Memory, name: &str) -> Self {
        HysteresisRelayBlock::builder(on, off, m).declare(guards, memory, name)
    }
    /// A relay switching on at `on`, off at `off`, of amplitude `m`, to declare.
    #[must_use]
    pub fn builder(on: f64, off: f64, m: f64) -> HysteresisRelayBuilder {
        HysteresisRelayBuilder { on, off, m, gradient: None }
    }
    /// The relay's guard.
    #[must_use]
    pub fn id(&self) -> GuardId {
        self.id
    }
    /// The relay's memory slot.
    #[must_use]
    pub fn slot(&self) -> usize {
        self.slot
    }
    /// The state to start in for the initial input `u0`: off (`−1`) at or
    /// below `off`, on (`+1`) above it. Inside the band `(off, on)` both
    /// are consistent: a model that wants the relay off there writes `−1`.
    #[must_use]
    pub fn initial(&self, u0: f64) -> i64 {
        if u0 > self.off { 1 } else { -1 }
    }
    /// The guard's value for input `u` in the mode's state, if `id` is the
    /// relay's guard: `u − off` while on, `u − on` while off.
    #[must_use]
    pub fn guard_value(&self, id: GuardId, u: f64, mode: &Mode) -> Option<f64> {
        (id == self.id).then(|| if mode.memory(self.slot) > 0 { u - self.off } else { u - self.on })
    }
    /// The switch, if `id` is the relay's guard: flips the state in
    /// `memory` and returns `true`; `false` (nothing changed) otherwise.
    pub fn reset(&self, id: GuardId, memory: &mut [i64]) -> bool {
        if id != self.id {
            return false;
        }
        if let Some(s) = memory.get_mut(self.slot) {
            *s = if *s > 0 { -1 } else { 1 };
        }
        true
    }
    /// Output `±M` from the state in the mode's memory.
    #[inline]
    pub fn output(&self, mode: &Mode) -> f64 {
        // the handle read catches a block built against another declaration
        // (its slot alone could be a valid slot of this model)
        let _ = mode.sgn(self.id);
        if mode.memory(self.slot) > 0 { self.m } else { -self.m }
    }
}

/// A quantizer `Δ·round(u/Δ)` as a block whose level `k` is a slot of the
/// model's discrete memory; the output is `Δ·k`. Two reset guards watch
/// the next edges: `{name}_up = u − (k + ½)Δ` (rising) and
/// `{name}_down = u − (k − ½)Δ` (falling); the block's
/// [`reset`](Self::reset) moves the level by ±1, and the guards move with
/// it. Levels are unbounded (an `i64`), so no edge is declared per level.
///
/// Without hysteresis an edge that the field pushes toward from both sides
/// (a quantized feedback at rest on an edge) is crossed again at once:
/// reset guards do not slide, and such a run chatters. Put a
/// [`HysteresisRelayBlock`] or a dead band in such loops.
///
/// ```
/// use filippov::elements::{Memory, Quantizer};
/// use filippov::{solve, EventKind, GuardId, Guards, Method, Mode, Model, Options};
/// use filippov::nalgebra::{Const, SVector};
///
/// /// A ramp u = t quantized by Δ = 0.25, integrated: y' = q(u).
/// struct Ramp { guards: Guards, memory: Memory, q: Quantizer }
/// impl Model for Ramp {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn rhs(&self, _t: f64, _x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
///         dx[0] = 1.0;
///         dx[1] = self.q.output(mode);
///     }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, mode: &Mode) -> f64 {
///         self.q.guard_value(id, x[0], mode).unwrap_or(f64::NAN)
///     }
///     fn initial_memory(&self, _t0: f64, x0: &SVector<f64, 2>) -> Vec<i64> {
///         let mut m = self.memory.zeros();
///         m[self.q.slot()] = self.q.initial(x0[0]);
///         m
///     }
///     fn reset(&self, id: GuardId, _t: f64, _x: &mut SVector<f64, 2>, memory: &mut [i64], _mode: &Mode) {
///         self.q.reset(id, memory);
///     }
/// }
///
/// let (mut guards, mut memory) = (Guards::new(), Memory::new());
/// let q = Quantizer::builder(0.25).affine(vec![(0, 1.0)]).declare(&mut guards, &mut memory, "q");
/// let sol = solve(&Ramp { guards, memory, q }, Method::Dopri5, (0.0, 1.0), SVector::from([0.0, 0.0]), &Options::default()).unwrap();
/// // steps up at u = 0.125, 0.375, 0.625, 0.875
/// let t: Vec<f64> = sol.events.iter().filter(|e| e.kind == EventKind::Reset).map(|e| e.t).collect();
/// assert_eq!(t.len(), 4);
/// assert!(t.iter().zip([0.125, 0.375, 0.625, 0.875]).all(|(a, b)| (a - b).abs() < 1e-12));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantizer {
    /// The quantum `Δ`.
    pub delta: f64,
    up: GuardId,
    down: GuardId,
    slot: usize,
}

/// A quantizer to declare ([`Quantizer::builder`]).
#[derive(Debug, Clone, PartialEq)]
pub struct QuantizerBuilder {
    delta: f64,
    gradient: Option<Vec<(usize, f64)>>,
}

impl QuantizerBuilder {
    /// The input is affine in the state with this sparse gradient (so are
    /// both guards; their offsets depend on memory only).
    #[must_use]
    pub fn affine(mut self, gradient: Vec<(usize, f64)>) -> Self {
        self.gradient = Some(gradient);
        self
    }
    /// Declare `{name}_up` and `{name}_down` in `guards`, take a slot of
    /// `memory`.
    pub fn declare(self, guards: &mut Guards, memory: &mut Memory, name: &str) -> Quantizer {
        let guard = |suffix: &str, d: Direction| {
            let g = Guard::reset(format!("{name}_{suffix}")).direction(d);
            match &self.gradient {
                Some(grad) => g.affine(grad.clone()),
                None => g,
            }
        };
        let up = guards.add(guard("up", Direction::Rising));
        let down = guards.add(guard("down", Direction::Falling));
        Quantizer { delta: self.delta, up, down, slot: memory.slot() }
    }
}

impl Quantizer {
    /// A quantizer of quantum `delta` (input not declared affine).
    pub fn new(delta: f64, guards: &mut Guards, memory: &mut Memory, name: &str) -> Self {
        Quantizer::builder(delta).declare(guards, memory, name)
    }
    /// A quantizer of quantum `delta`, to declare.
    #[must_use]
    pub fn builder(delta: f64) -> QuantizerBuilder {
        QuantizerBuilder { delta, gradient: None }
    }
    /// The guard at the next edge up.
    #[must_use]
    pub fn up(&self) -> GuardId {
        self.up
    }
    /// The guard at the next edge down.
    #[must_use]
    pub fn down(&self) -> GuardId {
        self.down
    }
    /// The level's memory slot.
    #[must_use]
    pub fn slot(&self) -> usize {
        self.slot
    }
    /// The level of the initial input `u0`: `round(u0/Δ)` (half-way rounds
    /// away from zero, as [`quantize`]), saturated to the `i64` range.
    /// On an edge the input is on that level's own guard at t0, where a
    /// zero is not an event: if it moves toward the other level from
    /// there, use [`initial_moving`](Self::initial_moving).
    #[must_use]
    #[allow(clippy::cast_possible_truncation)] // a float-to-int `as` saturates: intended
    pub fn initial(&self, u0: f64) -> i64 {
        (u0 / self.delta).round() as i64
    }
    /// The level of the initial input `u0` moving at `rate` (`u̇0`): as
    /// [`initial`](Self::initial), except on an edge `(k + ½)Δ`, where it
    /// is the level the input moves into (`k` falling, `k + 1` rising; a
    /// rate of zero or NaN keeps `initial`'s choice).
    #[must_use]
    #[allow(clippy::cast_possible_truncation)] // a float-to-int `as` saturates: intended
    pub fn initial_moving(&self, u0: f64, rate: f64) -> i64 {
        let below = (u0 / self.delta - 0.5).floor();
        #[allow(clippy::cast_precision_loss)] // levels beyond 2⁵³ are not distinguishable in f64 anyway
        let on_edge = (below + 0.5) * self.delta == u0;
        match (on_edge, rate > 0.0, rate < 0.0) {
            (true, true, _) => below as i64 + 1,
            (true, _, true) => below as i64,
            _ => self.initial(u0),
        }
    }
    /// The level in the mode's memory.
    #[must_use]
    pub fn level(&self, mode: &Mode) -> i64 {
        mode.memory(self.slot)
    }
    /// The guard's value for input `u` at the mode's level, if `id` is one
    /// of the block's guards.
    #[must_use]
    #[allow(clippy::cast_precision_loss)] // levels beyond 2⁵³ are not distinguishable in f64 anyway
    pub fn guard_value(&self, id: GuardId, u: f64, mode: &Mode) -> Option<f64> {
        let k = mode.memory(self.slot) as f64;
        if id == self.up {
            Some(u - (k + 0.5) * self.delta)
        } else if id == self.down {
            Some(u - (k - 0.5) * self.delta)
        } else {
            None
        }
    }
    /// The step, if `id` is one of the block's guards: the level in
    /// `memory` one up (at `up`) or one down (at `down`), and `true`;
    /// `false` (nothing changed) otherwise.
    pub fn reset(&self, id: GuardId, memory: &mut [i64]) -> bool {
        let step = if id == self.up {
            1
        } else if id == self.down {
            -1
        } else {
            return false;
        };
        if let Some(k) = memory.get_mut(self.slot) {
            *k = k.saturating_add(step);
        }
        true
    }
    /// Output `Δ·k` from the level in the mode's memory.
    #[inline]
    #[allow(clippy::cast_precision_loss)] // as in guard_value
    pub fn output(&self, mode: &Mode) -> f64 {
        let _ = mode.sgn(self.up); // catches a block of another declaration
        self.delta * mode.memory(self.slot) as f64
    }
}

/// Where a [`BacklashBlock`] is: free inside the gap, or engaged (a closed
/// contact) at one of its ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BacklashPhase {
    /// Inside the gap: the two inertias move independently.
    Free,
    /// At the upper end, `x_driver − x_driven = +δ`: the driver pushes the
    /// driven inertia forward.
    EngagedHi,
    /// At the lower end, `x_driver − x_driven = −δ`.
    EngagedLo,
}

/// Backlash between two inertias as a block: a driver (position `x1`,
/// velocity `v1`, mass `m1`) and a driven inertia (`x2`, `v2`, `m2`) with
/// a play `z = x1 − x2 ∈ [−δ, δ]` (total gap `2δ`). Each end of the gap is
/// a unilateral reset guard, `{name}_hi = δ − z ≥ 0` and
/// `{name}_lo = z + δ ≥ 0` (affine, falling), whose impact is Newton's
/// restitution on the relative velocity with the momentum of the pair kept:
/// the impulse `P = −(1 + e)·σ⁻/(1/m1 + 1/m2)` (`σ` the gap's rate) gives
/// `σ⁺ = −e·σ⁻`. A mass may be infinite (`f64::INFINITY`: a prescribed
/// driver whose velocity no impact changes), not both.
///
/// Being unilateral contacts, the ends can engage: after an impact that
/// leaves no relative velocity (`e = 0`), after rattling accumulates
/// (the engine sums the Zeno series), or at t0 at an end with the load
/// pressing; they release where the contact force changes sign. The
/// contact force is added by the engine (the model writes the free
/// motion of the two inertias, `x1' = v1`, `x2' = v2`, which the contact
/// declaration presumes); [`phase`](Self::phase) reads the engagement from
/// the mode. The phase is not kept in discrete memory: the engine closes
/// and opens contacts (Zeno, lift-off) without calling the model's reset,
/// so only the mode knows it.
///
/// ```
/// use filippov::elements::BacklashBlock;
/// use filippov::{solve, EventKind, GuardId, Guards, Method, Mode, Model, Options};
/// use filippov::nalgebra::{Const, SVector};
///
/// /// A driver at constant speed (infinite mass) and a free driven
/// /// inertia: states x1, v1, x2, v2.
/// struct Pair { guards: Guards, gap: BacklashBlock }
/// impl Model for Pair {
///     type N = Const<4>;
///     fn dim(&self) -> Const<4> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 4>, _mode: &Mode, dx: &mut SVector<f64, 4>) {
///         (dx[0], dx[1], dx[2], dx[3]) = (x[1], 0.0, x[3], 0.0);
///     }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _mode: &Mode) -> f64 {
///         self.gap.guard_value(id, x).unwrap_or(f64::NAN)
///     }
///     fn reset(&self, id: GuardId, _t: f64, x: &mut SVector<f64, 4>, _memory: &mut [i64], _mode: &Mode) {
///         self.gap.reset(id, x);
///     }
/// }
///
/// let mut guards = Guards::new();
/// // half gap 0.1, e = 0.5; driver (0, 1) of infinite mass, driven (2, 3) of mass 1
/// let gap = BacklashBlock::builder(0.1, 0.5).driver(0, 1, f64::INFINITY).driven(2, 3, 1.0).declare(&mut guards, "gap");
/// let model = Pair { guards, gap };
/// // from the lower end at speed 2: the gap 2δ = 0.2 is crossed in 0.1
/// let sol = solve(&model, Method::Dop853, (0.0, 0.15), SVector::from([-0.1, 2.0, 0.0, 0.0]), &Options::default()).unwrap();
/// let hit = sol.events.iter().find(|e| e.kind == EventKind::Reset).unwrap();
/// assert!((hit.t - 0.1).abs() < 1e-12);
/// // σ⁺ = −e·σ⁻: the driven inertia leaves at v1·(1 + e) = 3
/// assert!((sol.x.last().unwrap()[3] - 3.0).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BacklashBlock {
    /// The half gap `δ` (total play `2δ`).
    pub delta: f64,
    /// The coefficient of restitution `e ∈ [0, 1]` at both ends.
    pub e: f64,
    driver: Inertia,
    driven: Inertia,
    hi: GuardId,
    lo: GuardId,
}

/// One side of a [`BacklashBlock`]: position and velocity indices, inverse
/// mass.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Inertia {
    x: usize,
    v: usize,
    inv_mass: f64,
}

/// A backlash to declare ([`BacklashBlock::builder`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BacklashBuilder {
    delta: f64,
    e: f64,
    driver: Inertia,
    driven: Inertia,
}

impl BacklashBuilder {
    /// The driver's position and velocity indices and its mass (default:
    /// states 0, 1, mass 1).
    #[must_use]
    pub fn driver(mut self, x: usize, v: usize, mass: f64) -> Self {
        self.driver = Inertia { x, v, inv_mass: mass.recip() };
        self
    }
    /// The driven inertia's position and velocity indices and its mass
    /// (default: states 2, 3, mass 1).
    #[must_use]
    pub fn driven(mut self, x: usize, v: usize, mass: f64) -> Self {
        self.driven = Inertia { x, v, inv_mass: mass.recip() };
        self
    }
    /// Declare the two ends' guards `{name}_hi` and `{name}_lo` in `guards`.
    pub fn declare(self, guards: &mut Guards, name: &str) -> BacklashBlock {
        let (a, b) = (self.driver, self.driven);
        // end `s` (+1: hi, −1: lo): h = δ − s·(x1 − x2), σ = −s·(v1 − v2),
        // the force opens the gap: −s/m1 on v1, +s/m2 on v2
        let end = |suffix: &str, s: f64| {
            let force: Vec<(usize, f64)> =
                [(a.v, -s * a.inv_mass), (b.v, s * b.inv_mass)].into_iter().filter(|&(_, c)| c != 0.0).collect();
            Guard::reset(format!("{name}_{suffix}"))
                .affine(vec![(a.x, -s), (b.x, s)])
                .direction(Direction::Falling)
                .unilateral(vec![(a.v, -s), (b.v, s)], force)
        };
        let hi = guards.add(end("hi", 1.0));
        let lo = guards.add(end("lo", -1.0));
        BacklashBlock { delta: self.delta, e: self.e, driver: a, driven: b, hi, lo }
    }
}

impl BacklashBlock {
    /// A backlash of half gap `delta` and restitution `e`, to declare.
    #[must_use]
    pub fn builder(delta: f64, e: f64) -> BacklashBuilder {
        BacklashBuilder {
            delta,
            e,
            driver: Inertia { x: 0, v: 1, inv_mass: 1.0 },
            driven: Inertia { x: 2, v: 3, inv_mass: 1.0 },
        }
    }
    /// The upper end's guard `δ − (x1 − x2)`.
    #[must_use]
    pub fn hi(&self) -> GuardId {
        self.hi
    }
    /// The lower end's guard `δ + (x1 − x2)`.
    #[must_use]
    pub fn lo(&self) -> GuardId {
        self.lo
    }
    /// The play taken up, `z = x1 − x2`.
    pub fn play<X: Index<usize, Output = f64> + ?Sized>(&self, x: &X) -> f64 {
        x[self.driver.x] - x[self.driven.x]
    }
    /// The value of guard `id` at `x`, if it is one of the block's.
    pub fn guard_value<X: Index<usize, Output = f64> + ?Sized>(&self, id: GuardId, x: &X) -> Option<f64> {
        let z = self.play(x);
        if id == self.hi {
            Some(self.delta - z)
        } else if id == self.lo {
            Some(self.delta + z)
        } else {
            None
        }
    }
    /// The impact at an end, if `id` is one of the block's guards: the
    /// velocities in `x` changed by the restitution impulse, `true`;
    /// `false` (nothing changed) otherwise.
    pub fn reset<X: IndexMut<usize, Output = f64> + ?Sized>(&self, id: GuardId, x: &mut X) -> bool {
        let s = if id == self.hi {
            1.0
        } else if id == self.lo {
            -1.0
        } else {
            return false;
        };
        let (a, b) = (self.driver, self.driven);
        let sigma = -s * (x[a.v] - x[b.v]);
        let p = -(1.0 + self.e) * sigma / (a.inv_mass + b.inv_mass);
        x[a.v] -= s * a.inv_mass * p;
        x[b.v] += s * b.inv_mass * p;
        true
    }
    /// Free, or engaged at an end (the mode's closed contacts).
    #[must_use]
    pub fn phase(&self, mode: &Mode) -> BacklashPhase {
        if mode.in_contact(self.hi) {
            BacklashPhase::EngagedHi
        } else if mode.in_contact(self.lo) {
            BacklashPhase::EngagedLo
        } else {
            BacklashPhase::Free
        }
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

    /// The quantizer's guards and output at each level, its steps, and
    /// that it answers for its own guards only.
    #[test]
    fn quantizer_block_reads_its_level() {
        let mut guards = Guards::new();
        let mut memory = Memory::new();
        let other = guards.add(Guard::kink("before"));
        let _pad = memory.slot();
        let q = Quantizer::new(0.1, &mut guards, &mut memory, "q");
        assert_eq!((guards.len(), memory.len(), q.slot()), (3, 2, 1));
        assert_eq!((guards.name(q.up()), guards.name(q.down())), (Some("q_up"), Some("q_down")));
        assert_eq!(guards[q.up()].get_direction(), Direction::Rising);
        assert_eq!(guards[q.down()].get_direction(), Direction::Falling);
        for &u in &[-0.27, -0.04, 0.0, 0.06, 0.16, 0.24, 0.25] {
            let k = q.initial(u);
            let mode = Mode::for_guards(&guards, vec![1.0; 3]).with_memory(vec![7, k]);
            assert!((q.output(&mode) - quantize(u, 0.1)).abs() < 1e-12, "u = {u}");
            // the input lies between the two edges of its level
            assert!(q.guard_value(q.up(), u, &mode).unwrap() < 0.0);
            assert!(q.guard_value(q.down(), u, &mode).unwrap() >= 0.0);
            assert_eq!(q.guard_value(other, u, &mode), None);
        }
        let mut m = vec![7, 2];
        assert!(q.reset(q.up(), &mut m) && m == [7, 3]);
        assert!(q.reset(q.down(), &mut m) && q.reset(q.down(), &mut m) && m == [7, 1]);
        assert!(!q.reset(other, &mut m) && m == [7, 1]);
    }

    #[test]
    fn hysteresis_relay_block_flips_its_slot() {
        let mut guards = Guards::new();
        let mut memory = Memory::new();
        let r = HysteresisRelayBlock::new(0.5, -0.3, 2.0, &mut guards, &mut memory, "r");
        assert_eq!((r.initial(-0.3), r.initial(-0.29), r.initial(0.6)), (-1, 1, 1));
        let on = Mode::for_guards(&guards, vec![1.0]).with_memory(vec![1]);
        let off = Mode::for_guards(&guards, vec![1.0]).with_memory(vec![-1]);
        assert_eq!((r.output(&on), r.output(&off)), (2.0, -2.0));
        assert_eq!(r.guard_value(r.id(), 0.1, &on), Some(0.1 + 0.3));
        assert_eq!(r.guard_value(r.id(), 0.1, &off), Some(0.1 - 0.5));
        let mut m = vec![1];
        assert!(r.reset(r.id(), &mut m) && m == [-1]);
        assert!(r.reset(r.id(), &mut m) && m == [1]);
        let foreign = Guards::new().add(Guard::kink("x"));
        assert!(!r.reset(foreign, &mut m) && m == [1]);
        assert_eq!(r.guard_value(foreign, 0.1, &on), None);
    }

    /// Restitution with the pair's momentum kept, both masses finite and a
    /// prescribed driver.
    #[test]
    fn backlash_impulse_keeps_momentum() {
        let mut guards = Guards::new();
        let b = BacklashBlock::builder(0.1, 0.6).driver(0, 1, 2.0).driven(2, 3, 3.0).declare(&mut guards, "g");
        assert_eq!(guards[b.hi()].gradient(), Some(&[(0, -1.0), (2, 1.0)][..]));
        let c = guards[b.lo()].contact().unwrap();
        assert_eq!((c.velocity(), c.force()), (&[(1, 1.0), (3, -1.0)][..], &[(1, 0.5), (3, -1.0 / 3.0)][..]));
        let mut x = [0.1, 1.5, 0.0, -0.5]; // at the upper end, closing at 2
        assert_eq!(b.guard_value(b.hi(), &x[..]), Some(0.0));
        assert!((b.guard_value(b.lo(), &x[..]).unwrap() - 0.2).abs() < 1e-15);
        assert!(b.reset(b.hi(), &mut x[..]));
        let (p0, p1) = (2.0 * 1.5 + 3.0 * -0.5, 2.0 * x[1] + 3.0 * x[3]);
        assert!((p1 - p0).abs() < 1e-14, "momentum {p0} → {p1}");
        assert!((x[3] - x[1] - 0.6 * 2.0).abs() < 1e-14, "σ⁺ = −e σ⁻");
        let mut guards = Guards::new();
        let d = BacklashBlock::builder(0.1, 0.6).driver(0, 1, f64::INFINITY).declare(&mut guards, "g");
        assert_eq!(guards[d.hi()].contact().unwrap().force(), &[(3, 1.0)][..]);
        let mut x = [-0.1, -1.0, 0.0, 0.0];
        assert!(d.reset(d.lo(), &mut x[..]));
        assert_eq!((x[1], x[3]), (-1.0, -1.6));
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

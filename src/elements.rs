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

/// Coulomb friction with stiction as a block: one switching surface on the
/// relative velocity, affine in the velocity's state component,
/// set-valued when `Fs > Fc`; `Fc·sgn` while slipping, `Fs·λ` while stuck
/// ([`coulomb_force`]: under [`Semantics::Tanh`] the smooth law
/// [`coulomb_stiction_tanh`], which keeps `Fs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// Kinetic friction force.
    pub fc: f64,
    /// Static friction force (`≥ Fc`).
    pub fs: f64,
    id: GuardId,
    velocity_index: usize,
}

impl Friction {
    /// Friction on the velocity `x[velocity_index]`: the guard `name`,
    /// `x[velocity_index] − v_ref`, is declared affine in `guards` (and
    /// set-valued if `fs > fc`).
    pub fn new(fc: f64, fs: f64, guards: &mut Guards, name: &str, velocity_index: usize) -> Self {
        let id = guards.add(Guard::switching(name).affine(vec![(velocity_index, 1.0)]));
        let f = Friction { fc, fs, id, velocity_index };
        f.refresh(guards);
        f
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
    /// The guard's value, the relative velocity `v − v_ref`, if `id` is the
    /// friction's guard.
    #[must_use]
    pub fn guard_value(&self, id: GuardId, relative_velocity: f64) -> Option<f64> {
        (id == self.id).then_some(relative_velocity)
    }
    /// The friction force (opposing the relative velocity).
    #[inline]
    pub fn eval(&self, mode: &Mode) -> f64 {
        coulomb_force(mode, self.id, self.fc, self.fs)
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
    let bump = STICTION_SCALE * s.powi(STICTION_EXPONENT) * ((1.0 - s) * (1.0 + s));
    fc * s + (fs - fc) * bump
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

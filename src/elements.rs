//! The element library: the lesson's canonical nonlinearities, each as a
//! plain function (as the lesson writes them) and, where it is nonsmooth,
//! as a building block that brings its own guards, so that a model composed
//! from blocks is simulated exactly by the event engine.
//!
//! A block's guards are numbered from a base index the model chooses; the
//! block evaluates from the mode's frozen sides, never from the live sign.
//!
//! ```
//! use filippov::elements::{sat, Saturation};
//! use filippov::Mode;
//! assert_eq!(sat(2.0, 1.5), 1.5);
//! let s = Saturation { limit: 1.5 };
//! // guards at base 3: `u − U` (index 3) and `u + U` (index 4)
//! assert_eq!(s.guard_values(2.0), [0.5, 3.5]);
//! let mode = Mode::from_signs(vec![1.0, 1.0, 1.0, 1.0, 1.0]); // above the upper limit
//! assert_eq!(s.eval(2.0, &mode, 3), 1.5);
//! ```

use crate::model::Guard;
use crate::model::Mode;

// ---- plain functions (memoryless) ----

/// Symmetric saturation `sat(u; U)`.
pub fn sat(u: f64, limit: f64) -> f64 {
    u.clamp(-limit, limit)
}

/// Symmetric dead-zone: 0 inside `|x| < d`, `x − d·sgn(x)` outside.
pub fn deadzone(x: f64, d: f64) -> f64 {
    if x.abs() < d { 0.0 } else { x - d * x.signum() }
}

/// Ideal relay `M·sgn(u)` (0 at u = 0).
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
pub fn quantize(u: f64, delta: f64) -> f64 {
    delta * (u / delta).round()
}

/// Coulomb + viscous friction `c v + Fc sgn(v)`.
pub fn coulomb_viscous(v: f64, c: f64, fc: f64) -> f64 {
    c * v + relay(v, fc)
}

/// The lesson's regularized friction `c v + Fc tanh(v/vs)`.
pub fn coulomb_tanh(v: f64, c: f64, fc: f64, vs: f64) -> f64 {
    c * v + fc * (v / vs).tanh()
}

/// Stribeck friction `(Fc + (Fs − Fc) exp(−(v/vs)²)) sgn(v)`.
pub fn stribeck(v: f64, fc: f64, fs: f64, vs: f64) -> f64 {
    (fc + (fs - fc) * (-(v / vs).powi(2)).exp()) * relay(v, 1.0)
}

/// Cubic (hardening / softening) spring force `k x + k3 x³`.
pub fn cubic_spring(x: f64, k: f64, k3: f64) -> f64 {
    k * x + k3 * x * x * x
}

/// Pendulum restoring term `(g/l) sin θ`.
pub fn pendulum(theta: f64, g: f64, l: f64) -> f64 {
    g / l * theta.sin()
}

// ---- elements with memory ----

/// Relay with hysteresis: output `+M` once the input rises above `on`,
/// `−M` once it falls below `off` (`off < on`), unchanged in between.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HysteresisRelay {
    pub on: f64,
    pub off: f64,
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

/// Saturation as a block: two kinks, `u − U` (upper) and `u + U` (lower).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    pub limit: f64,
}

impl Saturation {
    /// The block's guards (`{name}_hi`, `{name}_lo`).
    pub fn guards(&self, name: &str) -> Vec<Guard> {
        vec![Guard::kink(format!("{name}_hi")), Guard::kink(format!("{name}_lo"))]
    }
    /// Values of the two guards for input `u`.
    pub fn guard_values(&self, u: f64) -> [f64; 2] {
        [u - self.limit, u + self.limit]
    }
    /// Output from the frozen sides of guards `base`, `base + 1`.
    pub fn eval(&self, u: f64, mode: &Mode, base: usize) -> f64 {
        if mode.side(base) > 0.0 {
            self.limit
        } else if mode.side(base + 1) < 0.0 {
            -self.limit
        } else {
            u
        }
    }
}

/// Dead-zone as a block: two kinks, `x − d` and `x + d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone {
    pub d: f64,
}

impl DeadZone {
    pub fn guards(&self, name: &str) -> Vec<Guard> {
        vec![Guard::kink(format!("{name}_hi")), Guard::kink(format!("{name}_lo"))]
    }
    pub fn guard_values(&self, x: f64) -> [f64; 2] {
        [x - self.d, x + self.d]
    }
    pub fn eval(&self, x: f64, mode: &Mode, base: usize) -> f64 {
        if mode.side(base) > 0.0 {
            x - self.d
        } else if mode.side(base + 1) < 0.0 {
            x + self.d
        } else {
            0.0
        }
    }
}

/// Relay `M·sgn(u)` as a block: one switching surface `u` (sliding allowed:
/// a relay in a feedback loop can slide).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relay {
    pub m: f64,
}

impl Relay {
    pub fn guards(&self, name: &str) -> Vec<Guard> {
        vec![Guard::switching(name.to_string())]
    }
    pub fn eval(&self, mode: &Mode, base: usize) -> f64 {
        self.m * mode.sgn(base)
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
    pub on: f64,
    pub off: f64,
    pub m: f64,
}

impl HysteresisRelayBlock {
    pub fn guards(&self, name: &str) -> Vec<Guard> {
        vec![Guard::kink(name.to_string())]
    }
    /// Guard value for input `u` in the current state.
    pub fn guard_value(&self, u: f64, mode: &Mode, base: usize) -> f64 {
        if mode.side(base) > 0.0 { u - self.off } else { u - self.on }
    }
    pub fn eval(&self, mode: &Mode, base: usize) -> f64 {
        self.m * mode.side(base)
    }
}

/// Coulomb friction with stiction as a block: one set-valued switching
/// surface on the relative velocity; `Fc·sgn` while slipping, `Fs·λ` while
/// stuck.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    pub fc: f64,
    pub fs: f64,
}

impl Friction {
    /// The guard; `velocity_index` is the state component of the velocity
    /// (the guard is then affine: `x[velocity_index] − v_ref`).
    pub fn guards(&self, name: &str, velocity_index: usize) -> Vec<Guard> {
        let g = Guard::switching(name.to_string()).affine(vec![(velocity_index, 1.0)]);
        vec![if self.fs > self.fc { g.set_valued() } else { g }]
    }
    pub fn eval(&self, mode: &Mode, base: usize) -> f64 {
        coulomb_force(mode, base, self.fc, self.fs)
    }
}

/// A quantizer `Δ·round(u/Δ)` over `levels` levels either side of zero,
/// as a block: one switching guard per level edge `u − (j + ½)Δ`,
/// `j = −levels … levels − 1`. (Edges beyond the range are not watched: the
/// output saturates at `±levels·Δ`.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantizer {
    pub delta: f64,
    pub levels: usize,
}

impl Quantizer {
    pub fn n_guards(&self) -> usize {
        2 * self.levels
    }
    pub fn guards(&self, name: &str) -> Vec<Guard> {
        (0..self.n_guards()).map(|e| Guard::switching(format!("{name}_edge{e}"))).collect()
    }
    /// Value of edge guard `e` for input `u`.
    pub fn guard_value(&self, e: usize, u: f64) -> f64 {
        u - (e as f64 - self.levels as f64 + 0.5) * self.delta
    }
    /// Output: the number of edges the input is above, from the frozen sides.
    pub fn eval(&self, mode: &Mode, base: usize) -> f64 {
        let above = (0..self.n_guards()).filter(|&e| mode.side(base + e) > 0.0).count();
        (above as f64 - self.levels as f64) * self.delta
    }
}

/// Coulomb friction law seen from a model: kinetic `Fc` while slipping
/// (`mode.sgn(i) = ±1`), static `Fs·λ`, `λ ∈ [−1, 1]` while stuck. The force
/// opposes the relative velocity.
#[inline]
pub fn coulomb_force(mode: &Mode, i: usize, fc: f64, fs: f64) -> f64 {
    if mode.is_sliding(i) { fs * mode.sgn(i) } else { fc * mode.sgn(i) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_functions_match_the_lesson() {
        assert_eq!(sat(-3.0, 1.5), -1.5);
        assert_eq!(deadzone(0.05, 0.1), 0.0);
        assert!((deadzone(-0.3, 0.1) + 0.2).abs() < 1e-15);
        assert_eq!(relay(0.0, 2.0), 0.0);
        assert!((quantize(0.26, 0.1) - 0.3).abs() < 1e-15);
        assert!((coulomb_viscous(-1.0, 0.4, 0.8) + 1.2).abs() < 1e-15);
        assert!((stribeck(1e-9, 0.5, 1.0, 0.1) - 1.0).abs() < 1e-12);
        assert_eq!(cubic_spring(2.0, 4.0, 8.0), 72.0);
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
        let q = Quantizer { delta: 0.1, levels: 3 };
        for &u in &[-0.27, -0.04, 0.0, 0.06, 0.16, 0.24] {
            let signs: Vec<f64> =
                (0..q.n_guards()).map(|e| if q.guard_value(e, u) > 0.0 { 1.0 } else { -1.0 }).collect();
            let mode = Mode::from_signs(signs);
            assert!((q.eval(&mode, 0) - quantize(u, 0.1)).abs() < 1e-12, "u = {u}");
        }
    }
}

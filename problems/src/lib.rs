//! Test problems with known solutions, shared by tests, benches and
//! examples (one place, so a bench measures exactly what a test checks).

#![warn(missing_docs)]

use nalgebra::{Const, DVector, Dyn, SVector};

use filippov::elements::coulomb_force;
use filippov::{Direction, Guard, GuardId, Guards, Mode, Model};

/// The state of a model of fixed size `K`: `type N = Const<K>`, `dim` and
/// the `K` state names (their number is checked at compile time).
macro_rules! fixed_state {
    ($k:literal: $($name:literal),+) => {
        type N = Const<$k>;
        fn dim(&self) -> Const<$k> {
            Const
        }
        fn state_names(&self) -> Vec<String> {
            let names: [&str; $k] = [$($name),+];
            names.map(String::from).to_vec()
        }
    };
}

/// The state `[x_0, v_0, x_1, v_1, ...]` (`Dyn`) of a model of `self.$n`
/// bodies: `type N`, `dim` and the names `x{i}`, `v{i}`.
macro_rules! position_velocity_pairs {
    ($n:ident) => {
        type N = Dyn;
        fn dim(&self) -> Dyn {
            Dyn(2 * self.$n)
        }
        fn state_names(&self) -> Vec<String> {
            (0..self.$n).flat_map(|i| [format!("x{i}"), format!("v{i}")]).collect()
        }
    };
}

/// A model's guard `id` answered: `value` if `id` is `mine`, else NaN
/// ("not handled", see [`Model::guard`]).
#[inline]
fn the_guard(id: GuardId, mine: GuardId, value: f64) -> f64 {
    if id == mine { value } else { f64::NAN }
}

/// A friction model's declaration as the run sees it: `guards` with the
/// friction surfaces `slips` set-valued exactly when `Fs > Fc` (the
/// parameters are read at every call: the sticking law differs from the
/// Filippov hull only then).
fn with_sticking(guards: &Guards, slips: &[GuardId], fs: f64, fc: f64) -> Guards {
    let mut g = guards.clone();
    for &id in slips {
        g[id] = g[id].clone().set_valued_if(fs > fc);
    }
    g
}

/// Undamped oscillator `x'' = −ω² x`; states `x`, `xdot`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oscillator {
    /// Angular frequency.
    pub omega: f64,
}

impl Oscillator {
    /// Exact solution from `x(0) = x0`, `x'(0) = v0`.
    pub fn exact(&self, t: f64, x0: f64, v0: f64) -> [f64; 2] {
        let (s, c) = (self.omega * t).sin_cos();
        [x0 * c + v0 / self.omega * s, -x0 * self.omega * s + v0 * c]
    }
}

impl Model for Oscillator {
    fixed_state!(2: "x", "xdot");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -self.omega * self.omega * x[0];
    }
}

/// Dahlquist's test equation `y' = λ y`; state `y`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exponential {
    /// Rate `λ`.
    pub lambda: f64,
}

impl Model for Exponential {
    fixed_state!(1: "y");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = self.lambda * x[0];
    }
}

/// Forced, undamped oscillator `x'' + ω0² x = F cos(Ω t)` (non-autonomous);
/// states `x`, `xdot`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForcedOscillator {
    /// Natural angular frequency.
    pub omega0: f64,
    /// Forcing amplitude `F`.
    pub force: f64,
    /// Angular frequency.
    pub omega: f64,
}

impl ForcedOscillator {
    /// Exact solution from `x(0) = x0`, `x'(0) = 0` (requires `Ω ≠ ω0`).
    pub fn exact(&self, t: f64, x0: f64) -> [f64; 2] {
        let a = self.force / (self.omega0.powi(2) - self.omega.powi(2));
        let c = x0 - a;
        [
            c * (self.omega0 * t).cos() + a * (self.omega * t).cos(),
            -c * self.omega0 * (self.omega0 * t).sin() - a * self.omega * (self.omega * t).sin(),
        ]
    }
}

impl Model for ForcedOscillator {
    fixed_state!(2: "x", "xdot");
    #[inline]
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = self.force * (self.omega * t).cos() - self.omega0 * self.omega0 * x[0];
    }
}

/// `n` uncoupled oscillators `x_i'' = −ω_i² x_i` with `ω_i = 1 + i/n`, as a
/// run-time-sized (`Dyn`) state `[x_0, v_0, x_1, v_1, ...]`: checks that the
/// `DVector` path gives the same answers as the `SVector` one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OscillatorBank {
    /// Number of oscillators.
    pub n: usize,
}

impl OscillatorBank {
    /// Angular frequency `ω_i = 1 + i/n` of oscillator `i`.
    pub fn omega(&self, i: usize) -> f64 {
        1.0 + i as f64 / self.n as f64
    }
}

impl Model for OscillatorBank {
    position_velocity_pairs!(n);
    fn rhs(&self, _t: f64, x: &DVector<f64>, _mode: &Mode, dx: &mut DVector<f64>) {
        for i in 0..self.n {
            let w = self.omega(i);
            dx[2 * i] = x[2 * i + 1];
            dx[2 * i + 1] = -w * w * x[2 * i];
        }
    }
}

/// The worked model with regularized friction:
/// `m x'' + c x' + k x + k3 x³ + Fc·tanh(x'/vs) = b·sat(u(t); umax)`,
/// `u(t) = a1 sin t + a3 sin 3t`; states `x`, `xdot`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkedModelTanh {
    /// Mass.
    pub m: f64,
    /// Viscous damping coefficient.
    pub c: f64,
    /// Linear stiffness.
    pub k: f64,
    /// Cubic stiffness.
    pub k3: f64,
    /// Kinetic Coulomb friction force.
    pub fc: f64,
    /// Regularization velocity of `tanh(v/vs)`.
    pub vs: f64,
    /// Input gain.
    pub b: f64,
    /// Saturation limit of the input.
    pub umax: f64,
    /// Amplitude of the input's `sin t` term.
    pub a1: f64,
    /// Amplitude of the input's `sin 3t` term.
    pub a3: f64,
}

impl Default for WorkedModelTanh {
    /// The worked model's parameters: m=1, c=0.4, k=4, k3=8, Fc=0.8, vs=0.02, b=1,
    /// umax=1.5, u = 1.2 sin t + 0.3 sin 3t.
    fn default() -> Self {
        WorkedModelTanh { m: 1.0, c: 0.4, k: 4.0, k3: 8.0, fc: 0.8, vs: 0.02, b: 1.0, umax: 1.5, a1: 1.2, a3: 0.3 }
    }
}

impl WorkedModelTanh {
    /// The worked model's initial state `x(0) = 0.4, x'(0) = 0`.
    pub const X0: [f64; 2] = [0.4, 0.0];

    /// The input signal.
    #[inline]
    pub fn input(&self, t: f64) -> f64 {
        self.a1 * t.sin() + self.a3 * (3.0 * t).sin()
    }

    /// The input's derivative `u'(t) = a1 cos t + 3 a3 cos 3t`.
    #[inline]
    pub fn input_rate(&self, t: f64) -> f64 {
        self.a1 * t.cos() + 3.0 * self.a3 * (3.0 * t).cos()
    }
}

impl Model for WorkedModelTanh {
    fixed_state!(2: "x", "xdot");
    #[inline]
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
        let u = self.input(t).clamp(-self.umax, self.umax);
        let coulomb = self.fc * (x[1] / self.vs).tanh();
        dx[0] = x[1];
        dx[1] = worked_model_acceleration(self.m, self.c, self.k, self.k3, self.b * u, x[0], x[1], coulomb);
    }
}

/// The worked model's `x''`: `(b u − (k x + k3 x³) − (c v + coulomb)) / m`, one
/// expression shared by the tanh model and the ideal model so that the
/// ideal model run with `tanh(v/vs)` is the regularized model to the last bit.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn worked_model_acceleration(m: f64, c: f64, k: f64, k3: f64, force: f64, x: f64, v: f64, coulomb: f64) -> f64 {
    let spring = k * x + k3 * x * x * x;
    let friction = c * v + coulomb;
    (force - spring - friction) / m
}

/// Mass–spring with viscous damping and Coulomb friction against a belt
/// moving at `vb`: `m x'' + c x' + k x + F(x' − vb) = 0`, kinetic friction
/// `Fc`, static `Fs ≥ Fc`. States `x`, `xdot`; one switching guard
/// `slip = x' − vb` (set-valued). With `vb = 0`, `c = 0` the free Coulomb
/// oscillator; with `vb > 0` the stick–slip oscillator.
///
/// The parameters are read at every call: changing them after
/// construction changes the model (the guard's `set_valued` included).
#[derive(Debug, Clone, PartialEq)]
pub struct CoulombOscillator {
    /// Mass.
    pub m: f64,
    /// Linear stiffness.
    pub k: f64,
    /// Viscous damping coefficient.
    pub c: f64,
    /// Kinetic Coulomb friction force.
    pub fc: f64,
    /// Static (breakaway) friction force, `Fs ≥ Fc`.
    pub fs: f64,
    /// Belt (ground) velocity.
    pub vb: f64,
    guards: Guards,
    slip: GuardId,
}

impl CoulombOscillator {
    /// Mass `m`, spring `k`, viscous damping `c`, kinetic and static
    /// friction `fc ≤ fs`, belt speed `vb`.
    pub fn new(m: f64, k: f64, c: f64, fc: f64, fs: f64, vb: f64) -> Self {
        let mut guards = Guards::new();
        let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]));
        CoulombOscillator { m, k, c, fc, fs, vb, guards, slip }
    }

    /// The friction's switching surface `slip = x' − vb`.
    pub fn slip(&self) -> GuardId {
        self.slip
    }
}

impl Model for CoulombOscillator {
    fixed_state!(2: "x", "xdot");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        let friction = coulomb_force(mode, self.slip, self.fc, self.fs);
        dx[0] = x[1];
        dx[1] = (-self.k * x[0] - self.c * x[1] - friction) / self.m;
    }
    fn guards(&self) -> Guards {
        with_sticking(&self.guards, &[self.slip], self.fs, self.fc)
    }
    #[inline]
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        the_guard(id, self.slip, x[1] - self.vb)
    }
}

/// The classical sliding-mode controller `x1' = x2`, `x2' = −k·sgn(x2 + c·x1)`:
/// reaches the surface `s = x2 + c x1 = 0` in finite time, then slides on it
/// with `x1' = −c x1`. States `x1`, `x2`; one switching guard `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct SlidingModeController {
    /// Switching gain of the control `u = −k·sgn(σ)`.
    pub k: f64,
    /// Slope of the sliding surface `σ = c x + x'`.
    pub c: f64,
    guards: Guards,
    s: GuardId,
}

impl SlidingModeController {
    /// Gain `k`, surface slope `c`.
    pub fn new(k: f64, c: f64) -> Self {
        let mut guards = Guards::new();
        let s = guards.add(Guard::switching("s"));
        SlidingModeController { k, c, guards, s }
    }

    /// The sliding surface `s = x2 + c x1`.
    pub fn surface(&self) -> GuardId {
        self.s
    }

    /// Reaching time from `(x1, x2) = (x10, 0)` with `x10 > 0` (first phase
    /// `x2' = −k`): the positive root of `(c k / 2) t² + k t − c x10 = 0`.
    pub fn reaching_time(&self, x10: f64) -> f64 {
        let (k, c) = (self.k, self.c);
        (-k + (k * k + 2.0 * c * c * k * x10).sqrt()) / (c * k)
    }
}

impl Model for SlidingModeController {
    fixed_state!(2: "x1", "x2");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -self.k * mode.sgn(self.s);
    }
    fn guards(&self) -> Guards {
        let mut g = self.guards.clone();
        g[self.s] = g[self.s].clone().affine(vec![(0, self.c), (1, 1.0)]);
        g
    }
    #[inline]
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        the_guard(id, self.s, x[1] + self.c * x[0])
    }
}

/// A chain of `n` blocks on a belt moving at `vb` (Burridge–Knopoff-like):
/// each block `m x_i'' = −k x_i + kc (x_{i−1} − 2 x_i + x_{i+1}) − F_i`,
/// free ends (missing neighbours dropped), Coulomb friction on
/// `x_i' − vb` with kinetic `Fc`, static `Fs`. State `[x_0, v_0, x_1, v_1, ...]`
/// (`Dyn`); guard `i` ([`FrictionChain::slip`]) is `slip{i} = v_i − vb`.
/// It gives its field by component ([`Model::rhs_component`]: a block's
/// acceleration from its own and its neighbours' positions), so that exits
/// from sticking are located from the blocks each surface touches.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionChain {
    n: usize,
    /// Mass.
    pub m: f64,
    /// Linear stiffness.
    pub k: f64,
    /// Coupling stiffness between neighbouring blocks.
    pub kc: f64,
    /// Kinetic Coulomb friction force.
    pub fc: f64,
    /// Static (breakaway) friction force, `Fs ≥ Fc`.
    pub fs: f64,
    /// Belt (ground) velocity.
    pub vb: f64,
    guards: Guards,
    slips: Vec<GuardId>,
    /// Whether [`Model::jacobian_bandwidth`] declares the band.
    banded: bool,
}

impl FrictionChain {
    /// The spread start the chain studies use: block `i` at
    /// `0.8·(frac(i·φ⁻¹) − ½)` from its rest position, moving at
    /// `vb + dv·(frac(i·(√2 − 1)) − ½)` (quasi-random, reproducible: with a
    /// small `dv` every block sticks at once and breaks away alone).
    pub fn spread_start(n: usize, vb: f64, dv: f64) -> DVector<f64> {
        let mut x0 = DVector::zeros(2 * n);
        for i in 0..n {
            x0[2 * i] = 0.8 * ((i as f64 * 0.618_033_988_7).fract() - 0.5);
            x0[2 * i + 1] = vb + dv * ((i as f64 * 0.414_213_562_4).fract() - 0.5);
        }
        x0
    }

    /// `n` blocks of mass `m`, springs `k` to the wall and `kc` between
    /// neighbours, kinetic and static friction `fc ≤ fs`, belt speed `vb`.
    /// The friction surfaces are declared independent (each acts on its
    /// own block): the diagonal multiplier solve.
    pub fn new(n: usize, m: f64, k: f64, kc: f64, fc: f64, fs: f64, vb: f64) -> Self {
        Self::declared(n, [m, k, kc, fc, fs, vb], true)
    }

    /// The same chain with its friction surfaces *not* declared
    /// independent: the engine finds their coupling itself (the
    /// dependent multiplier solve; same events and states to rounding).
    pub fn dependent(n: usize, m: f64, k: f64, kc: f64, fc: f64, fs: f64, vb: f64) -> Self {
        Self::declared(n, [m, k, kc, fc, fs, vb], false)
    }

    fn declared(n: usize, [m, k, kc, fc, fs, vb]: [f64; 6], independent: bool) -> Self {
        let mut guards = Guards::new();
        let slips = (0..n)
            .map(|i| {
                // friction i acts on block i only: its multiplier is independent
                let g = Guard::switching(format!("slip{i}")).affine(vec![(2 * i + 1, 1.0)]);
                guards.add(if independent { g.independent() } else { g })
            })
            .collect();
        FrictionChain { n, m, k, kc, fc, fs, vb, guards, slips, banded: true }
    }

    /// The same chain without its declared Jacobian band (the stiff methods
    /// then take `2n` forward differences and a dense LU per Jacobian):
    /// the dense baseline of the banded runs' tests and benchmarks.
    #[must_use]
    pub fn without_band(mut self) -> Self {
        self.banded = false;
        self
    }

    /// Number of blocks (fixed at construction: one guard each).
    pub fn n(&self) -> usize {
        self.n
    }

    /// The friction surface of block `i`.
    ///
    /// # Panics
    ///
    /// If `i ≥ n`.
    pub fn slip(&self, i: usize) -> GuardId {
        self.slips[i]
    }
}

impl FrictionChain {
    /// Block `i`'s acceleration, reading the positions through `x` (one
    /// arithmetic for [`Model::rhs`] and [`Model::rhs_component`]).
    #[inline]
    fn acceleration(&self, i: usize, x: impl Fn(usize) -> f64, mode: &Mode) -> f64 {
        let xi = x(2 * i);
        let mut coupling = 0.0;
        if i > 0 {
            coupling += x(2 * i - 2) - xi;
        }
        if i + 1 < self.n {
            coupling += x(2 * i + 2) - xi;
        }
        let friction = coulomb_force(mode, self.slips[i], self.fc, self.fs);
        (-self.k * xi + self.kc * coupling - friction) / self.m
    }
}

impl Model for FrictionChain {
    position_velocity_pairs!(n);
    fn rhs(&self, _t: f64, x: &DVector<f64>, mode: &Mode, dx: &mut DVector<f64>) {
        for i in 0..self.n {
            dx[2 * i] = x[2 * i + 1];
            dx[2 * i + 1] = self.acceleration(i, |j| x[j], mode);
        }
    }
    fn rhs_component(&self, _t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
        // block c/2's velocity (even c) or acceleration (odd c): its own
        // and its neighbours' positions
        if c >= 2 * self.n {
            return None;
        }
        Some(if c % 2 == 0 { x(c + 1) } else { self.acceleration(c / 2, x, mode) })
    }
    fn guards(&self) -> Guards {
        with_sticking(&self.guards, &self.slips, self.fs, self.fc)
    }
    fn guard(&self, id: GuardId, _t: f64, x: &DVector<f64>, _mode: &Mode) -> f64 {
        // block i's guard is the i-th declared
        if self.guards.contains(id) { x[2 * id.index() + 1] - self.vb } else { f64::NAN }
    }
    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        // x_i' = v_i (column 2i + 1 of row 2i: upper 1); v_i' reads x_{i−1},
        // x_i, x_{i+1} and, through the friction of its own surface v_i − vb
        // (tanh under the regularized semantics), v_i: columns 2i − 2 ..= 2i + 2
        // of row 2i + 1 (lower 3, upper 1)
        self.banded.then_some((3, 1))
    }
}

/// Two blocks on a belt moving at `vb` (the stick–slip study of issue 16):
/// block 1 (mass `m1`) tied to the wall by `k1`, block 2 (mass `m2`) tied
/// to block 1 by `kc`; each with viscous damping `c` and Coulomb friction
/// (kinetic `Fc`, static `Fs ≥ Fc`) on its velocity relative to the belt,
///
/// `m1 x1'' = −k1 x1 − kc (x1 − x2) − c u1 − F1`,
/// `m2 x2'' = −kc (x2 − x1) − c u2 − F2`, `u_i = x_i' − vb`.
///
/// The state is `[x1, u1, x2, u2]`, velocities relative to the belt, so
/// that the zero state is both blocks stuck at rest length whatever `vb`
/// (a sweep over `vb` starts every run stuck). Guard `slip1` is `u1`,
/// `slip2` is `u2`: set-valued when `Fs > Fc`, independent (each acts on
/// its own block).
#[derive(Debug, Clone, PartialEq)]
pub struct TwoMassBelt {
    /// Mass of block 1.
    pub m1: f64,
    /// Mass of block 2.
    pub m2: f64,
    /// Spring from the wall to block 1.
    pub k1: f64,
    /// Coupling spring between the blocks.
    pub kc: f64,
    /// Viscous damping of each block relative to the belt.
    pub c: f64,
    /// Kinetic Coulomb friction force.
    pub fc: f64,
    /// Static (breakaway) friction force, `Fs ≥ Fc`.
    pub fs: f64,
    /// Belt velocity.
    pub vb: f64,
    guards: Guards,
    slips: [GuardId; 2],
}

impl TwoMassBelt {
    /// The study's blocks (`m1 = 1`, `m2 = 0.5`, `k1 = 1`, `kc = 2`,
    /// `c = 0.1`, `Fc = 0.5`, `Fs = 1`) on a belt at `vb`.
    pub fn study(vb: f64) -> Self {
        Self::new([1.0, 0.5], 1.0, 2.0, 0.1, 0.5, 1.0, vb)
    }

    /// Masses `[m1, m2]`, springs `k1` (wall) and `kc` (coupling), damping
    /// `c`, kinetic and static friction `fc ≤ fs`, belt speed `vb`.
    pub fn new([m1, m2]: [f64; 2], k1: f64, kc: f64, c: f64, fc: f64, fs: f64, vb: f64) -> Self {
        let mut guards = Guards::new();
        let slips = [1, 3].map(|i| {
            let name = if i == 1 { "slip1" } else { "slip2" };
            guards.add(Guard::switching(name).affine(vec![(i, 1.0)]).independent())
        });
        TwoMassBelt { m1, m2, k1, kc, c, fc, fs, vb, guards, slips }
    }

    /// The friction surface of block `i` (1 or 2): `u_i = 0`.
    ///
    /// # Panics
    ///
    /// If `i` is not 1 or 2.
    pub fn slip(&self, i: usize) -> GuardId {
        assert!(i == 1 || i == 2, "TwoMassBelt has blocks 1 and 2, not {i}");
        self.slips[i - 1]
    }
}

impl Model for TwoMassBelt {
    fixed_state!(4: "x1", "u1", "x2", "u2");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 4>, mode: &Mode, dx: &mut SVector<f64, 4>) {
        let (x1, u1, x2, u2) = (x[0], x[1], x[2], x[3]);
        let f1 = coulomb_force(mode, self.slips[0], self.fc, self.fs);
        let f2 = coulomb_force(mode, self.slips[1], self.fc, self.fs);
        let spring = self.kc * (x1 - x2);
        dx[0] = u1 + self.vb;
        dx[1] = (-self.k1 * x1 - spring - self.c * u1 - f1) / self.m1;
        dx[2] = u2 + self.vb;
        dx[3] = (spring - self.c * u2 - f2) / self.m2;
    }
    fn guards(&self) -> Guards {
        with_sticking(&self.guards, &self.slips, self.fs, self.fc)
    }
    #[inline]
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _mode: &Mode) -> f64 {
        if id == self.slips[0] {
            x[1]
        } else if id == self.slips[1] {
            x[3]
        } else {
            f64::NAN
        }
    }
}

/// Robertson's chemical kinetics, the classic stiff test:
/// `y1' = −0.04 y1 + 1e4 y2 y3`, `y2' = 0.04 y1 − 1e4 y2 y3 − 3e7 y2²`,
/// `y3' = 3e7 y2²`, from (1, 0, 0). States `y1`, `y2`, `y3`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Robertson;

impl Model for Robertson {
    fixed_state!(3: "y1", "y2", "y3");
    #[inline]
    fn rhs(&self, _t: f64, y: &SVector<f64, 3>, _mode: &Mode, dy: &mut SVector<f64, 3>) {
        let r1 = 0.04 * y[0];
        let r2 = 1e4 * y[1] * y[2];
        let r3 = 3e7 * y[1] * y[1];
        dy[0] = -r1 + r2;
        dy[1] = r1 - r2 - r3;
        dy[2] = r3;
    }
    fn jacobian(&self, _t: f64, y: &SVector<f64, 3>, _mode: &Mode, j: &mut nalgebra::SMatrix<f64, 3, 3>) -> bool {
        *j = nalgebra::SMatrix::<f64, 3, 3>::new(
            -0.04,
            1e4 * y[2],
            1e4 * y[1],
            0.04,
            -1e4 * y[2] - 6e7 * y[1],
            -1e4 * y[1],
            0.0,
            6e7 * y[1],
            0.0,
        );
        true
    }
}

/// Robertson with the Jacobian left to finite differences (for comparison).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobertsonFd;

impl Model for RobertsonFd {
    fixed_state!(3: "y1", "y2", "y3");
    fn rhs(&self, t: f64, y: &SVector<f64, 3>, mode: &Mode, dy: &mut SVector<f64, 3>) {
        Robertson.rhs(t, y, mode, dy);
    }
}

/// The worked model with ideal (set-valued) Coulomb friction and
/// event-driven saturation: guard `slip = x'` (switching), guards `sat_hi`,
/// `sat_lo` the saturation limits `u(t) = ±umax` (kinks). Run with
/// `Semantics::Tanh(vs)` it is exactly [`WorkedModelTanh`].
///
/// Built by [`WorkedModel::default`]; the parameters are read at every call,
/// so a study changes them on the model (`m.a1 = 2.0`).
#[derive(Debug, Clone, PartialEq)]
pub struct WorkedModel {
    /// Mass.
    pub m: f64,
    /// Viscous damping coefficient.
    pub c: f64,
    /// Linear stiffness.
    pub k: f64,
    /// Cubic stiffness.
    pub k3: f64,
    /// Kinetic Coulomb friction force.
    pub fc: f64,
    /// Static (breakaway) friction force, `Fs ≥ Fc`.
    pub fs: f64,
    /// Input gain.
    pub b: f64,
    /// Saturation limit of the input.
    pub umax: f64,
    /// Amplitude of the input's `sin t` term.
    pub a1: f64,
    /// Amplitude of the input's `sin 3t` term.
    pub a3: f64,
    guards: Guards,
    slip: GuardId,
    sat_hi: GuardId,
    sat_lo: GuardId,
}

impl Default for WorkedModel {
    /// The worked model's parameters: m=1, c=0.4, k=4, k3=8, Fc=Fs=0.8, b=1,
    /// umax=1.5, u = 1.2 sin t + 0.3 sin 3t.
    fn default() -> Self {
        let mut guards = Guards::new();
        let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]));
        let sat_hi = guards.add(Guard::kink("sat_hi"));
        let sat_lo = guards.add(Guard::kink("sat_lo"));
        WorkedModel {
            m: 1.0,
            c: 0.4,
            k: 4.0,
            k3: 8.0,
            fc: 0.8,
            fs: 0.8,
            b: 1.0,
            umax: 1.5,
            a1: 1.2,
            a3: 0.3,
            guards,
            slip,
            sat_hi,
            sat_lo,
        }
    }
}

impl WorkedModel {
    /// The friction's switching surface `slip = x'`.
    pub fn slip(&self) -> GuardId {
        self.slip
    }

    /// The upper saturation limit's kink `u(t) − umax`.
    pub fn sat_hi(&self) -> GuardId {
        self.sat_hi
    }

    /// The lower saturation limit's kink `u(t) + umax`.
    pub fn sat_lo(&self) -> GuardId {
        self.sat_lo
    }

    /// The input signal `u(t) = a1 sin t + a3 sin 3t` (before saturation).
    #[inline]
    pub fn input(&self, t: f64) -> f64 {
        self.a1 * t.sin() + self.a3 * (3.0 * t).sin()
    }

    /// The input's derivative `u'(t) = a1 cos t + 3 a3 cos 3t`.
    #[inline]
    pub fn input_rate(&self, t: f64) -> f64 {
        self.a1 * t.cos() + 3.0 * self.a3 * (3.0 * t).cos()
    }
}

impl Model for WorkedModel {
    fixed_state!(2: "x", "xdot");
    #[inline]
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        // the saturation branch comes from the kink guards' sides
        let u = if mode.side(self.sat_hi) > 0.0 {
            self.umax
        } else if mode.side(self.sat_lo) < 0.0 {
            -self.umax
        } else {
            self.input(t)
        };
        let coulomb = coulomb_force(mode, self.slip, self.fc, self.fs);
        dx[0] = x[1];
        dx[1] = worked_model_acceleration(self.m, self.c, self.k, self.k3, self.b * u, x[0], x[1], coulomb);
    }
    fn guards(&self) -> Guards {
        with_sticking(&self.guards, &[self.slip], self.fs, self.fc)
    }
    #[inline]
    fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        if id == self.slip {
            x[1]
        } else if id == self.sat_hi {
            self.input(t) - self.umax
        } else if id == self.sat_lo {
            self.input(t) + self.umax
        } else {
            f64::NAN
        }
    }
    /// The saturation kinks read only the time: their rate is the input's
    /// derivative `u'(t)` (no gradient in the state), which spares the
    /// engine the two guard evaluations of a central difference per rate.
    /// The friction surface is affine (declared): the engine never asks.
    #[inline]
    fn guard_gradient(
        &self,
        id: GuardId,
        t: f64,
        _x: &SVector<f64, 2>,
        _mode: &Mode,
        _grad: &mut SVector<f64, 2>,
    ) -> Option<f64> {
        (id == self.sat_hi || id == self.sat_lo).then(|| self.input_rate(t))
    }
}

/// Block on a belt with Stribeck friction `Fs/(1 + δ|γ|)`, `γ = x' − vb`.
#[derive(Debug, Clone, PartialEq)]
pub struct StribeckBelt {
    /// Mass.
    pub m: f64,
    /// Linear stiffness.
    pub k: f64,
    /// Belt (ground) velocity.
    pub vb: f64,
    /// Static (breakaway) friction force, `Fs ≥ Fc`.
    pub fs: f64,
    /// Stribeck decay rate (`Fs/(1 + δ|g|)`), `δ ≥ 0`.
    pub delta: f64,
    guards: Guards,
    slip: GuardId,
}

impl StribeckBelt {
    /// Mass `m`, spring `k`, belt speed `vb`, static friction `fs`, Stribeck
    /// decay `delta`.
    pub fn new(m: f64, k: f64, vb: f64, fs: f64, delta: f64) -> Self {
        let mut guards = Guards::new();
        let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]));
        StribeckBelt { m, k, vb, fs, delta, guards, slip }
    }

    /// The friction's switching surface `slip = x' − vb`.
    pub fn slip(&self) -> GuardId {
        self.slip
    }
}

impl Model for StribeckBelt {
    fixed_state!(2: "x", "xdot");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        let gamma = x[1] - self.vb;
        // stuck: any force up to Fs; slipping: the Stribeck curve
        let friction = if mode.is_sliding(self.slip) {
            self.fs * mode.sgn(self.slip)
        } else {
            mode.sgn(self.slip) * self.fs / (1.0 + self.delta * gamma.abs())
        };
        dx[0] = x[1];
        dx[1] = (-self.k * x[0] - friction) / self.m;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    #[inline]
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        the_guard(id, self.slip, x[1] - self.vb)
    }
}

/// The relay feedback system of Johansson, Rantzer & Åström.
#[derive(Debug, Clone, PartialEq)]
pub struct RelayFeedback {
    /// Damping ratio of the plant.
    pub xi: f64,
    /// Natural angular frequency of the plant.
    pub omega: f64,
    /// Relay amplitude.
    pub sigma: f64,
    guards: Guards,
    relay: GuardId,
}

impl RelayFeedback {
    /// Damping `xi`, frequency `omega`, zero `sigma`.
    pub fn new(xi: f64, omega: f64, sigma: f64) -> Self {
        let mut guards = Guards::new();
        let relay = guards.add(Guard::switching("x1").affine(vec![(0, 1.0)]));
        RelayFeedback { xi, omega, sigma, guards, relay }
    }

    /// The relay's switching surface `x1`.
    pub fn surface(&self) -> GuardId {
        self.relay
    }
}

impl Model for RelayFeedback {
    fixed_state!(3: "x1", "x2", "x3");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 3>, mode: &Mode, dx: &mut SVector<f64, 3>) {
        let (z, w) = (self.xi, self.omega);
        let u = mode.sgn(self.relay);
        dx[0] = -(2.0 * z * w + 1.0) * x[0] + x[1] - u;
        dx[1] = -(2.0 * z * w + w * w) * x[0] + x[2] + 2.0 * self.sigma * u;
        dx[2] = -w * w * x[0] - u;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    #[inline]
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 3>, _mode: &Mode) -> f64 {
        the_guard(id, self.relay, x[0])
    }
}

/// Damped pendulum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendulum {
    /// Gravitational acceleration.
    pub g: f64,
    /// Pendulum length.
    pub l: f64,
    /// Viscous damping.
    pub d: f64,
}

impl Model for Pendulum {
    fixed_state!(2: "theta", "omega");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -self.d * x[1] - self.g / self.l * x[0].sin();
    }
}

/// A ball bouncing on a rigid floor: height `x ≥ 0`, velocity `v`,
/// `x'' = −g` in flight, Newton restitution `v⁺ = −e·v⁻` at each impact.
/// The floor is a unilateral contact (guard `floor` = `x`, falling; its
/// normal velocity `v`, its force on `v`), so that for `e < 1` the impacts
/// accumulate (Zeno) and the ball comes to rest. Dropped from `h0` at rest:
/// impacts at `t₁ = √(2h0/g)`, `tₖ₊₁ = tₖ + 2eᵏ·v₁/g` with `v₁ = g·t₁`,
/// accumulating at `t₁(1 + e)/(1 − e)`.
#[derive(Debug, Clone, PartialEq)]
pub struct BouncingBall {
    /// Gravity.
    pub g: f64,
    /// Coefficient of restitution.
    pub e: f64,
    guards: Guards,
    floor: GuardId,
}

impl BouncingBall {
    /// Gravity `g`, restitution `e`.
    pub fn new(g: f64, e: f64) -> Self {
        let mut guards = Guards::new();
        let floor = guards.add(
            Guard::reset("floor")
                .affine(vec![(0, 1.0)])
                .direction(Direction::Falling)
                .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
        );
        BouncingBall { g, e, guards, floor }
    }

    /// The floor's guard.
    pub fn floor(&self) -> GuardId {
        self.floor
    }

    /// The impact times of a drop from `h0` at rest (the first `n`).
    pub fn impact_times(&self, h0: f64, n: usize) -> Vec<f64> {
        let t1 = (2.0 * h0 / self.g).sqrt();
        let v1 = self.g * t1;
        let mut t = vec![t1];
        for k in 1..n {
            let prev = t[k - 1];
            t.push(prev + 2.0 * self.e.powi(i32::try_from(k).unwrap_or(i32::MAX)) * v1 / self.g);
        }
        t.truncate(n);
        t
    }

    /// Where the impacts of a drop from `h0` accumulate (`e < 1`).
    pub fn zeno_time(&self, h0: f64) -> f64 {
        (2.0 * h0 / self.g).sqrt() * (1.0 + self.e) / (1.0 - self.e)
    }
}

impl Model for BouncingBall {
    fixed_state!(2: "x", "v");
    #[inline]
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -self.g;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        x[0]
    }
    fn reset(&self, _id: GuardId, _t: f64, x: &mut SVector<f64, 2>, _memory: &mut [i64], _mode: &Mode) {
        x[1] *= -self.e;
    }
}

/// A ball on a table that moves vertically, in the table's frame: gap
/// `y ≥ 0`, relative velocity `w`, `y'' = −g − a(t)` with the table's
/// acceleration `a(t) = a0 − j·t` (a steady ramp of jerk `j`). Resting on
/// the table from t0, the ball stays while the contact presses
/// (`a(t) > −g`) and lifts off exactly when the table's acceleration
/// reaches `−g`: at `t = (a0 + g)/j`. Impacts with restitution `e`.
#[derive(Debug, Clone, PartialEq)]
pub struct TableBall {
    /// Gravity.
    pub g: f64,
    /// Restitution.
    pub e: f64,
    /// Table acceleration at `t = 0`.
    pub a0: f64,
    /// Rate at which the table's acceleration falls.
    pub jerk: f64,
    guards: Guards,
    floor: GuardId,
}

impl TableBall {
    /// Gravity, restitution, the table's acceleration `a0 − jerk·t`.
    pub fn new(g: f64, e: f64, a0: f64, jerk: f64) -> Self {
        let mut guards = Guards::new();
        let floor = guards.add(
            Guard::reset("table")
                .affine(vec![(0, 1.0)])
                .direction(Direction::Falling)
                .unilateral(vec![(1, 1.0)], vec![(1, 1.0)]),
        );
        TableBall { g, e, a0, jerk, guards, floor }
    }

    /// The table's guard.
    pub fn table(&self) -> GuardId {
        self.floor
    }

    /// The lift-off time of a ball resting on the table at `t = 0`.
    pub fn lift_off_time(&self) -> f64 {
        (self.a0 + self.g) / self.jerk
    }
}

impl Model for TableBall {
    fixed_state!(2: "y", "w");
    #[inline]
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -self.g - (self.a0 - self.jerk * t);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        x[0]
    }
    fn reset(&self, _id: GuardId, _t: f64, x: &mut SVector<f64, 2>, _memory: &mut [i64], _mode: &Mode) {
        x[1] *= -self.e;
    }
}

/// A harmonically driven oscillator hitting a rigid stop:
/// `m x'' + c x' + k x = F cos(ω t)` while `x < d`, Newton restitution
/// `v⁺ = −e·v⁻` at each impact on the stop `x = d`. States `x`, `v`; one
/// guard `stop`, the gap `h = d − x ≥ 0` as a unilateral contact (its normal
/// velocity `−v`, its force on `v`), so that a motion that comes to rest on
/// the stop (Zeno, `e = 0`) stays there while the forcing presses it and
/// lifts off when it pulls. Undamped (`c = 0`) it has the closed-form
/// period-1 orbits of [`ImpactOscillator::period_one_orbits`].
#[derive(Debug, Clone, PartialEq)]
pub struct ImpactOscillator {
    /// Mass.
    pub m: f64,
    /// Viscous damping coefficient.
    pub c: f64,
    /// Stiffness.
    pub k: f64,
    /// Forcing amplitude `F`.
    pub force: f64,
    /// Forcing angular frequency `ω`.
    pub omega: f64,
    /// Position of the stop `d` (the gap from the spring's rest position).
    pub d: f64,
    /// Coefficient of restitution.
    pub e: f64,
    guards: Guards,
    stop: GuardId,
}

/// A period-1 orbit of the undamped [`ImpactOscillator`]: one impact per
/// forcing period `T = 2π/ω`, at the times `(phase + 2πj)/ω`, arriving at
/// the stop with velocity `impact_velocity > 0` and leaving with
/// `−e·impact_velocity`. Derived in docs/exact-references.md ("Impact
/// oscillator period-1 orbit").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodOneOrbit {
    /// Forcing phase `φ = ω t_impact mod 2π`, in `[0, 2π)`.
    pub phase: f64,
    /// Velocity just before each impact (positive: towards the stop).
    pub impact_velocity: f64,
    omega0: f64,
    omega: f64,
    /// Amplitude of the forced response `A = (F/m)/(ω0² − ω²)`.
    amplitude: f64,
    d: f64,
    e: f64,
}

impl PeriodOneOrbit {
    /// The forcing period `2π/ω`.
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU / self.omega
    }

    /// The first impact time at or after `t`.
    pub fn next_impact(&self, t: f64) -> f64 {
        let t0 = self.phase / self.omega;
        t0 + ((t - t0) / self.period()).ceil() * self.period()
    }

    /// The state `[x, v]` on the orbit at time `t` (at an impact time: the
    /// state after the impact).
    pub fn state(&self, t: f64) -> [f64; 2] {
        let (w0, w, a) = (self.omega0, self.omega, self.amplitude);
        let t0 = self.phase / w;
        let tau = (t - t0).rem_euclid(self.period());
        // the free oscillation about the forced response, from just after an impact
        let y0 = self.d - a * self.phase.cos();
        let y1 = -self.e * self.impact_velocity + a * w * self.phase.sin();
        let (s, c) = (w0 * tau).sin_cos();
        let (sf, cf) = (self.phase + w * tau).sin_cos();
        [y0 * c + y1 / w0 * s + a * cf, -y0 * w0 * s + y1 * c - a * w * sf]
    }
}

impl ImpactOscillator {
    /// Mass `m`, damping `c`, stiffness `k`, forcing `F cos(ω t)`, stop at
    /// `x = d`, restitution `e`.
    pub fn new(m: f64, c: f64, k: f64, force: f64, omega: f64, d: f64, e: f64) -> Self {
        let mut guards = Guards::new();
        let stop = guards.add(
            Guard::reset("stop")
                .affine(vec![(0, -1.0)])
                .direction(Direction::Falling)
                .unilateral(vec![(1, -1.0)], vec![(1, -1.0)]),
        );
        ImpactOscillator { m, c, k, force, omega, d, e, guards, stop }
    }

    /// The stop's guard.
    pub fn stop(&self) -> GuardId {
        self.stop
    }

    /// The candidate period-1 orbits of the undamped oscillator (`c = 0`),
    /// in closed form: the roots `φ` of `sin φ + r cos φ = r d/A` with
    /// `A = (F/m)/(ω0² − ω²)`, `K = ω0 tan(π ω0/ω)`,
    /// `r = (1 − e) K / ((1 + e) ω)`, and impact velocity
    /// `V = 2 K (A cos φ − d)/(1 + e)`, kept when `V > 0`. Empty when
    /// `c ≠ 0`, at resonance (`ω0/ω` an integer or a half-integer) or when
    /// the equation has no root. Whether the flight between impacts stays
    /// off the stop (`x < d`, else the orbit is not a motion) and whether
    /// the orbit is stable is not decided here: the tests check both for
    /// the parameters they use.
    pub fn period_one_orbits(&self) -> Vec<PeriodOneOrbit> {
        let w0 = (self.k / self.m).sqrt();
        let w = self.omega;
        let ratio = w0 / w;
        let resonant = (ratio - ratio.round()).abs() < 1e-12 || (ratio - 0.5 - (ratio - 0.5).round()).abs() < 1e-12;
        if self.c != 0.0 || resonant || !(w0.is_finite() && w > 0.0) {
            return Vec::new();
        }
        let a = self.force / self.m / (w0 * w0 - w * w);
        let kk = w0 * (std::f64::consts::PI * ratio).tan();
        let r = (1.0 - self.e) * kk / ((1.0 + self.e) * w);
        // sin φ + r cos φ = √(1 + r²) sin(φ + α), α = atan r
        let rhs = r * self.d / a / r.hypot(1.0);
        if rhs.is_nan() || rhs.abs() > 1.0 {
            return Vec::new();
        }
        let alpha = r.atan();
        let s = rhs.asin();
        [s - alpha, std::f64::consts::PI - s - alpha]
            .into_iter()
            .map(|phi| phi.rem_euclid(std::f64::consts::TAU))
            .filter_map(|phase| {
                let v = 2.0 * kk * (a * phase.cos() - self.d) / (1.0 + self.e);
                (v > 0.0).then_some(PeriodOneOrbit {
                    phase,
                    impact_velocity: v,
                    omega0: w0,
                    omega: w,
                    amplitude: a,
                    d: self.d,
                    e: self.e,
                })
            })
            .collect()
    }
}

impl Model for ImpactOscillator {
    fixed_state!(2: "x", "v");
    #[inline]
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = (self.force * (self.omega * t).cos() - self.c * x[1] - self.k * x[0]) / self.m;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    #[inline]
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        the_guard(id, self.stop, self.d - x[0])
    }
    fn reset(&self, _id: GuardId, _t: f64, x: &mut SVector<f64, 2>, _memory: &mut [i64], _mode: &Mode) {
        x[1] *= -self.e;
    }
}

/// Two inertias coupled through a gap (backlash) with impacts: a driven
/// body `m1 x1'' = F cos(ω t) − k1 x1 − c v1` and a load
/// `m2 x2'' = −k2 x2 − c v2`, each tied to the ground by its spring, free
/// of each other while the play `δ = x1 − x2` is inside `[−b, b]`. At
/// either end of the play they collide: the relative velocity
/// `u = v1 − v2` is reversed with restitution `e` (`u⁺ = −e u⁻`) and the
/// momentum `m1 v1 + m2 v2` is kept. State `[x1, v1, x2, v2]`; guards
/// `gap_hi = b − δ` and `gap_lo = b + δ`, each a unilateral contact whose
/// force acts on both velocities, equal and opposite, so that two bodies
/// that come to rest against each other (Zeno, `e = 0`) move together
/// until the contact force changes sign. Written with the library's
/// reset guards directly (two bodies, two contacts).
#[derive(Debug, Clone, PartialEq)]
pub struct Backlash2 {
    /// Mass of the driven body.
    pub m1: f64,
    /// Mass of the load.
    pub m2: f64,
    /// Spring from the ground to the driven body.
    pub k1: f64,
    /// Spring from the ground to the load.
    pub k2: f64,
    /// Viscous damping of each body.
    pub c: f64,
    /// Forcing amplitude on the driven body.
    pub force: f64,
    /// Forcing angular frequency.
    pub omega: f64,
    /// Half the play: `|x1 − x2| ≤ b`.
    pub b: f64,
    /// Coefficient of restitution of the collisions.
    pub e: f64,
    guards: Guards,
    hi: GuardId,
    lo: GuardId,
}

impl Backlash2 {
    /// Masses `[m1, m2]`, springs `[k1, k2]`, damping `c`, forcing
    /// `F cos(ω t)` on body 1, half-play `b`, restitution `e`.
    #[allow(clippy::too_many_arguments)]
    pub fn new([m1, m2]: [f64; 2], [k1, k2]: [f64; 2], c: f64, force: f64, omega: f64, b: f64, e: f64) -> Self {
        let mut guards = Guards::new();
        // gap_hi = b − (x1 − x2): σ = v2 − v1, the force pushes body 1 back
        // and body 2 on (∇σ·n = 1/m1 + 1/m2 > 0); gap_lo the mirror image
        let hi = guards.add(
            Guard::reset("gap_hi")
                .affine(vec![(0, -1.0), (2, 1.0)])
                .direction(Direction::Falling)
                .unilateral(vec![(1, -1.0), (3, 1.0)], vec![(1, -1.0 / m1), (3, 1.0 / m2)]),
        );
        let lo = guards.add(
            Guard::reset("gap_lo")
                .affine(vec![(0, 1.0), (2, -1.0)])
                .direction(Direction::Falling)
                .unilateral(vec![(1, 1.0), (3, -1.0)], vec![(1, 1.0 / m1), (3, -1.0 / m2)]),
        );
        Backlash2 { m1, m2, k1, k2, c, force, omega, b, e, guards, hi, lo }
    }

    /// The guard of the upper end of the play (`x1 − x2 = b`).
    pub fn gap_hi(&self) -> GuardId {
        self.hi
    }

    /// The guard of the lower end of the play (`x1 − x2 = −b`).
    pub fn gap_lo(&self) -> GuardId {
        self.lo
    }
}

impl Model for Backlash2 {
    fixed_state!(4: "x1", "v1", "x2", "v2");
    #[inline]
    fn rhs(&self, t: f64, x: &SVector<f64, 4>, _mode: &Mode, dx: &mut SVector<f64, 4>) {
        dx[0] = x[1];
        dx[1] = (self.force * (self.omega * t).cos() - self.k1 * x[0] - self.c * x[1]) / self.m1;
        dx[2] = x[3];
        dx[3] = (-self.k2 * x[2] - self.c * x[3]) / self.m2;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    #[inline]
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _mode: &Mode) -> f64 {
        let play = x[0] - x[2];
        if id == self.hi {
            self.b - play
        } else if id == self.lo {
            self.b + play
        } else {
            f64::NAN
        }
    }
    fn reset(&self, _id: GuardId, _t: f64, x: &mut SVector<f64, 4>, _memory: &mut [i64], _mode: &Mode) {
        // u⁺ = −e u⁻ with the momentum kept: each body's share of the
        // impulse (1 + e)·μ·u, μ = m1 m2 / (m1 + m2)
        let u = x[1] - x[3];
        let impulse = (1.0 + self.e) * self.m1 * self.m2 / (self.m1 + self.m2) * u;
        x[1] -= impulse / self.m1;
        x[3] += impulse / self.m2;
    }
}

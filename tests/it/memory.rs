//! Elements with discrete memory (a hysteresis relay, a quantizer, backlash
//! between two inertias) inside models, against their closed forms.

use std::sync::atomic::{AtomicU8, Ordering};

use filippov::elements::{BacklashBlock, BacklashPhase, HysteresisRelayBlock, Memory, Quantizer};
use filippov::{EventKind, GuardId, Guards, Method, Mode, Model, Options, RunError, Side};
use nalgebra::{Const, SVector};
use proptest::prelude::*;

use crate::common::{run_error, solve};
use crate::properties::config;

const RTOL: f64 = 1e-10;
const ATOL: f64 = 1e-12;

fn opts() -> Options {
    Options::default().rtol(RTOL).atol(ATOL)
}

/// `x' = −x/τ − k·y`, `y = ±1` the output of a relay switching on at
/// `x = a` and off at `x = −a` (`a < kτ`), in negative feedback: the limit
/// cycle between ±a has the half-period `τ·ln((kτ + a)/(kτ − a))`
/// (docs/exact-references.md, "Hysteresis relay limit cycle").
struct RelayLoop {
    tau: f64,
    k: f64,
    guards: Guards,
    memory: Memory,
    relay: HysteresisRelayBlock,
    /// `false`: a model that forgets to declare its memory.
    declares_memory: bool,
}

impl RelayLoop {
    fn new(tau: f64, k: f64, a: f64, affine: bool) -> Self {
        let (mut guards, mut memory) = (Guards::new(), Memory::new());
        let b = HysteresisRelayBlock::builder(a, -a, 1.0);
        let b = if affine { b.affine(vec![(0, 1.0)]) } else { b };
        let relay = b.declare(&mut guards, &mut memory, "relay");
        RelayLoop { tau, k, guards, memory, relay, declares_memory: true }
    }
    fn half_period(&self) -> f64 {
        let (kt, a) = (self.k * self.tau, self.relay.on);
        self.tau * ((kt + a) / (kt - a)).ln()
    }
    /// The time tolerance of one switch: the event state is the
    /// integrator's, whose global error over a half-period is a few local
    /// tolerances `rtol·|x| + atol` (|x| ≤ kτ); the switch time is off by
    /// that over the rate at the threshold, at least `k − a/τ` (the factor
    /// 20: a few steps' errors, with margin).
    fn switch_tolerance(&self) -> f64 {
        20.0 * (RTOL * self.k * self.tau + ATOL) / (self.k - self.relay.on / self.tau)
    }
}

impl Model for RelayLoop {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = -x[0] / self.tau - self.k * self.relay.output(mode);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 1>, mode: &Mode) -> f64 {
        self.relay.guard_value(id, x[0], mode).unwrap_or(f64::NAN)
    }
    fn initial_memory(&self, _t0: f64, x0: &SVector<f64, 1>) -> Vec<i64> {
        if !self.declares_memory {
            return Vec::new();
        }
        let mut m = self.memory.zeros();
        m[self.relay.slot()] = self.relay.initial(x0[0]);
        m
    }
    fn reset(&self, id: GuardId, _t: f64, _x: &mut SVector<f64, 1>, memory: &mut [i64], _mode: &Mode) {
        self.relay.reset(id, memory);
    }
}

/// The switch times of a relay loop from x0 = 0 (the relay starts on, so
/// x falls to −a first: `t1 = τ·ln(kτ/(kτ − a))`), checked against the closed
/// form; returns the worst error of a half-period.
fn check_relay_cycle(model: &RelayLoop, t_end: f64) -> f64 {
    let sol = solve(model, Method::Dop853, (0.0, t_end), SVector::from([0.0]), &opts()).unwrap();
    let (kt, a) = (model.k * model.tau, model.relay.on);
    let tol = model.switch_tolerance();
    let t: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
    assert!(sol.events.iter().all(|e| e.kind == EventKind::Reset), "{:?}", sol.events);
    assert!(t.len() >= 4, "{} switches", t.len());
    let t1 = model.tau * (kt / (kt - a)).ln();
    assert!((t[0] - t1).abs() < tol, "first switch {} vs {t1}", t[0]);
    let half = model.half_period();
    let mut worst: f64 = 0.0;
    for (i, w) in t.windows(2).enumerate() {
        worst = worst.max((w[1] - w[0] - half).abs());
        assert!((w[1] - w[0] - half).abs() < tol, "half-period {i}: {} vs {half} (tol {tol:e})", w[1] - w[0]);
    }
    // the switches alternate between the thresholds, off (at −a) then on
    for (i, e) in sol.events.iter().enumerate() {
        let want = if i % 2 == 0 { -a } else { a };
        assert!((e.x[0] - want).abs() < 1e-9 * kt + tol * kt, "switch {i} at x = {}", e.x[0]);
    }
    worst
}

#[test]
fn hysteresis_relay_limit_cycle_has_the_closed_form_period() {
    for affine in [true, false] {
        let model = RelayLoop::new(2.0, 0.75, 0.6, affine);
        let worst = check_relay_cycle(&model, 40.0);
        eprintln!(
            "relay loop (affine {affine}): worst half-period error {worst:.2e}, tol {:.2e}",
            model.switch_tolerance()
        );
    }
}

#[test]
fn a_block_whose_memory_is_not_declared_is_a_typed_error() {
    let mut model = RelayLoop::new(1.0, 1.0, 0.5, true);
    model.declares_memory = false;
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 5.0), SVector::from([0.0]), &opts()));
    assert!(
        matches!(inc.error, RunError::MemoryIndexOutOfRange { t, index: 0, slots: 0 } if t == 0.0),
        "{:?}",
        inc.error
    );
}

/// A ramp `u' = r` through a quantizer of quantum Δ, its output
/// integrated: `y' = Δ·k`.
struct Ramp {
    r: f64,
    guards: Guards,
    memory: Memory,
    q: Quantizer,
}

impl Ramp {
    fn new(r: f64, delta: f64) -> Self {
        let (mut guards, mut memory) = (Guards::new(), Memory::new());
        // a slot before the quantizer's: the block reads its own
        let _other = memory.slot();
        let q = Quantizer::builder(delta).affine(vec![(0, 1.0)]).declare(&mut guards, &mut memory, "q");
        Ramp { r, guards, memory, q }
    }
}

impl Model for Ramp {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = self.r;
        dx[1] = self.q.output(mode);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, mode: &Mode) -> f64 {
        self.q.guard_value(id, x[0], mode).unwrap_or(f64::NAN)
    }
    fn initial_memory(&self, _t0: f64, x0: &SVector<f64, 2>) -> Vec<i64> {
        let mut m = self.memory.zeros();
        m[0] = 99;
        m[self.q.slot()] = self.q.initial(x0[0]);
        m
    }
    fn reset(&self, id: GuardId, _t: f64, _x: &mut SVector<f64, 2>, memory: &mut [i64], _mode: &Mode) {
        assert!(self.q.reset(id, memory), "only the quantizer resets");
    }
}

/// The ramp from `x0` over `(0, t_end)`: the steps at the exact edge
/// crossings `t_j = ((k0 ± (j + ½))Δ − x0)/r`, one level each, and the
/// integral of the output. Returns the worst step-time error.
#[allow(clippy::cast_precision_loss)]
fn check_ramp(x0: f64, r: f64, delta: f64, t_end: f64) -> f64 {
    let model = Ramp::new(r, delta);
    let sol = solve(&model, Method::Dopri5, (0.0, t_end), SVector::from([x0, 0.0]), &opts()).unwrap();
    let k0 = model.q.initial(x0);
    let dir = r.signum();
    let steps: Vec<_> = sol.events.iter().filter(|e| e.kind == EventKind::Reset).collect();
    assert_eq!(steps.len(), sol.events.len(), "only steps: {:?}", sol.events);
    let exact: Vec<f64> =
        (0..).map(|j| ((k0 as f64 + dir * (j as f64 + 0.5)) * delta - x0) / r).take_while(|&t| t < t_end).collect();
    assert_eq!(steps.len(), exact.len(), "x0 {x0}, r {r}, Δ {delta}");
    // x is linear: every method integrates it exactly, so the steps are off
    // only by the root finder's rounding, a few ulps of t (and of x0/r)
    let tol = |t: f64| 16.0 * f64::EPSILON * (t + (x0 / r).abs() + delta / r.abs());
    let mut worst: f64 = 0.0;
    let mut y = 0.0;
    let mut t_prev = 0.0;
    for (j, (e, &te)) in steps.iter().zip(&exact).enumerate() {
        worst = worst.max((e.t - te).abs());
        assert!((e.t - te).abs() < tol(te), "step {j}: {} vs {te}", e.t);
        let guard = if dir > 0.0 { model.q.up() } else { model.q.down() };
        assert_eq!(e.guard, guard);
        y += delta * (k0 as f64 + dir * j as f64) * (te - t_prev);
        t_prev = te;
    }
    y += delta * (k0 as f64 + dir * exact.len() as f64) * (t_end - t_prev);
    let (_, x) = sol.last().unwrap();
    // y: a piecewise-linear integral, exact per step; its error the step
    // times' (tol) times the jump Δ, per step, plus rounding
    let y_tol = 1e-12 * (1.0 + y.abs()) + delta * tol(t_end) * (exact.len() as f64 + 1.0);
    assert!((x[1] - y).abs() < y_tol, "∫ Δ·k: {} vs {y}", x[1]);
    worst
}

#[test]
fn quantizer_on_a_ramp_steps_at_the_exact_edge_crossings() {
    let up = check_ramp(0.03, 0.7, 0.1, 3.0);
    let down = check_ramp(0.03, -1.3, 0.25, 2.0);
    eprintln!("quantizer ramp: worst step-time error up {up:.2e}, down {down:.2e}");
}

/// A driver and a driven inertia through a backlash of half gap δ and
/// restitution e: the driver prescribed at constant speed `v` (infinite
/// mass), the driven one loaded by a constant deceleration `g` (g = 0:
/// free). States x1, v1, x2, v2.
struct Geared {
    g: f64,
    guards: Guards,
    gap: BacklashBlock,
    /// The phase seen by the last field evaluation (0 free, 1 hi, 2 lo).
    last_phase: AtomicU8,
}

impl Geared {
    fn new(delta: f64, e: f64, g: f64) -> Self {
        let mut guards = Guards::new();
        let gap =
            BacklashBlock::builder(delta, e).driver(0, 1, f64::INFINITY).driven(2, 3, 1.0).declare(&mut guards, "gap");
        Geared { g, guards, gap, last_phase: AtomicU8::new(9) }
    }
}

impl Model for Geared {
    type N = Const<4>;
    fn dim(&self) -> Const<4> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 4>, mode: &Mode, dx: &mut SVector<f64, 4>) {
        let p = match self.gap.phase(mode) {
            BacklashPhase::Free => 0,
            BacklashPhase::EngagedHi => 1,
            BacklashPhase::EngagedLo => 2,
        };
        self.last_phase.store(p, Ordering::Relaxed);
        (dx[0], dx[1], dx[2], dx[3]) = (x[1], 0.0, x[3], -self.g);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _mode: &Mode) -> f64 {
        self.gap.guard_value(id, x).unwrap_or(f64::NAN)
    }
    fn reset(&self, id: GuardId, _t: f64, x: &mut SVector<f64, 4>, _memory: &mut [i64], _mode: &Mode) {
        self.gap.reset(id, x);
    }
}

/// Free: from the lower end at relative speed v the gap 2δ is crossed in
/// 2δ/v; the impact sends the driven inertia off at v(1 + e), so the play
/// closes back at relative speed e·v: the next impact, at the lower end,
/// after 2δ/(e·v) more, where the driven speed becomes v(1 − e²).
#[test]
fn backlash_free_phase_and_impact_with_restitution() {
    let (delta, e, v) = (0.05, 0.6, 0.8);
    let model = Geared::new(delta, e, 0.0);
    let t1 = 2.0 * delta / v;
    let t2 = t1 + 2.0 * delta / (e * v);
    let sol = solve(&model, Method::Dop853, (0.0, t2 + 0.01), SVector::from([-delta, v, 0.0, 0.0]), &opts()).unwrap();
    let hits: Vec<_> = sol.events.iter().filter(|ev| ev.kind == EventKind::Reset).collect();
    assert_eq!(hits.len(), 2, "{:?}", sol.events);
    // free flight is linear: exact to the root finder's rounding
    let tol = 16.0 * f64::EPSILON * t2;
    assert!((hits[0].t - t1).abs() < tol && hits[0].guard == model.gap.hi(), "{} vs {t1}", hits[0].t);
    assert!((hits[1].t - t2).abs() < tol && hits[1].guard == model.gap.lo(), "{} vs {t2}", hits[1].t);
    let after = hits[0].x_after();
    assert!((after[3] - v * (1.0 + e)).abs() < 1e-14 && after[1] == v, "{after:?}");
    let after = hits[1].x_after();
    assert!((after[3] - v * (1.0 - e * e)).abs() < 1e-14, "{after:?}");
    assert_eq!(model.last_phase.load(Ordering::Relaxed), 0, "free after the impacts");
}

/// Loaded (the driven inertia decelerated by g): in the driver's frame it
/// is a ball dropped from height 2δ at speed v onto the gap's upper end.
/// First impact at `t1 = (√(v² + 4gδ) − v)/g` at relative speed
/// `V = √(v² + 4gδ)`, flights `2eᵏV/g`, the rattling accumulates at
/// `t∞ = t1 + 2eV/(g(1 − e))`, and the backlash is engaged after it: the
/// driven inertia moves with the driver.
#[test]
fn backlash_rattling_accumulates_and_engages() {
    let (delta, e, v, g) = (0.5, 0.5, 1.0, 1.0);
    let model = Geared::new(delta, e, g);
    let big_v = (v * v + 4.0 * g * delta).sqrt();
    assert!(e * e * big_v * big_v / (2.0 * g) < 2.0 * delta, "the rebounds stay off the lower end");
    let t1 = (big_v - v) / g;
    let t_inf = t1 + 2.0 * e * big_v / (g * (1.0 - e));
    let t_end = t_inf + 1.0;
    let sol = solve(&model, Method::Dop853, (0.0, t_end), SVector::from([-delta, v, 0.0, 0.0]), &opts()).unwrap();
    let hits: Vec<f64> = sol.events.iter().filter(|ev| ev.kind == EventKind::Reset).map(|ev| ev.t).collect();
    // impact times: the first from the quadratic, then the geometric flights
    let tol_t = 20.0 * (RTOL * big_v / g + ATOL);
    let mut tk = t1;
    for (k, &t) in hits.iter().enumerate() {
        assert!((t - tk).abs() < tol_t, "impact {k}: {t} vs {tk}");
        tk += 2.0 * e.powi(i32::try_from(k).unwrap() + 1) * big_v / g;
    }
    let zeno: Vec<_> = sol.events.iter().filter(|ev| ev.kind == EventKind::Zeno).collect();
    assert_eq!(zeno.len(), 1, "{:?}", sol.events);
    assert_eq!(zeno[0].guard, model.gap.hi());
    assert_eq!(zeno[0].side_after, Side::Contact);
    // the sum of the series from impact k: its error that of t_k and of the
    // predicted flight, amplified by 1/(1 − e)
    assert!((zeno[0].t - t_inf).abs() < tol_t / (1.0 - e), "t∞ {} vs {t_inf}", zeno[0].t);
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, t_end);
    assert!((x[3] - v).abs() < 1e-12, "engaged: the driven one moves with the driver, {x:?}");
    assert!((x[0] - x[2] - delta).abs() < 1e-12, "at the upper end, {x:?}");
    assert_eq!(model.last_phase.load(Ordering::Relaxed), 1, "engaged at the upper end");
    eprintln!("backlash rattling: {} impacts, Zeno time error {:.2e}", hits.len(), zeno[0].t - t_inf);
}

proptest! {
    #![proptest_config(config(24))]

    /// Random relays and plants: the limit cycle's half-period, and a
    /// random ramp through a random quantizer: its steps.
    #[test]
    fn memory_elements_match_their_closed_forms(
        tau in 0.3f64..3.0,
        k in 0.5f64..2.0,
        frac in 0.05f64..0.9,
        x0 in -1.0f64..1.0,
        r in 0.2f64..3.0,
        falling in any::<bool>(),
        delta in 0.05f64..1.0,
    ) {
        let model = RelayLoop::new(tau, k, frac * k * tau, true);
        check_relay_cycle(&model, 2.0 * model.half_period() * 3.0 + tau * 3.0);
        let r = if falling { -r } else { r };
        check_ramp(x0, r, delta, 4.0 * delta / r.abs() + 0.1);
    }
}

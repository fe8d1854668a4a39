//! Models composed from element blocks, against closed forms.

use crate::common::solve;
use filippov::elements::{DeadZone, HysteresisRelayBlock, Memory, Quantizer, Saturation};
use filippov::{EventKind, GuardId, Guards, Method, Mode, Model, Options};
use nalgebra::{Const, SVector};

/// x' = −x − M·r(x): a relay with hysteresis in feedback (r switches on
/// above `a`, off below `−a`). Limit cycle between ±a with period
/// T = 2 ln((M + a)/(M − a)).
struct HysteresisLoop {
    guards: Guards,
    memory: Memory,
    relay: HysteresisRelayBlock,
}

impl Model for HysteresisLoop {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = -x[0] - self.relay.output(mode);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 1>, mode: &Mode) -> f64 {
        self.relay.guard_value(id, x[0], mode).unwrap_or(f64::NAN)
    }
    fn initial_memory(&self, _t0: f64, x0: &SVector<f64, 1>) -> Vec<i64> {
        let mut m = self.memory.zeros();
        m[self.relay.slot()] = self.relay.initial(x0[0]);
        m
    }
    fn reset(&self, id: GuardId, _t: f64, _x: &mut SVector<f64, 1>, memory: &mut [i64], _mode: &Mode) {
        self.relay.reset(id, memory);
    }
}

#[test]
fn relay_with_hysteresis_has_the_closed_form_period() {
    let (m, a) = (1.0, 0.4);
    let (mut guards, mut memory) = (Guards::new(), Memory::new());
    let relay = HysteresisRelayBlock::new(a, -a, m, &mut guards, &mut memory, "relay");
    let model = HysteresisLoop { guards, memory, relay };
    let sol =
        solve(model, Method::Dop853, (0.0, 20.0), SVector::from([0.0]), &Options::default().rtol(1e-12).atol(1e-14))
            .unwrap();
    let t: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
    assert!(sol.events.iter().all(|e| e.kind == EventKind::Reset));
    let half = ((m + a) / (m - a)).ln();
    // starts on (x0 = 0 > off): decays from 0 to −a first
    assert!((t[0] - ((m) / (m - a)).ln()).abs() < 1e-10, "{}", t[0]);
    for w in t.windows(2) {
        assert!((w[1] - w[0] - half).abs() < 1e-10, "half period {} vs {half}", w[1] - w[0]);
    }
    for e in &sol.events {
        assert!((e.x[0].abs() - a).abs() < 1e-12);
    }
    assert!(t.len() > 10);
}

/// x' = sat(u) − dz(x) ... a first-order loop with a saturated sine input
/// and a quantized read-out, checking that block outputs match the plain
/// functions along the run.
struct Blocks {
    guards: Guards,
    memory: Memory,
    sat: Saturation,
    dz: DeadZone,
    q: Quantizer,
}

impl Model for Blocks {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
        let u = self.sat.eval(2.0 * t.sin(), mode);
        dx[0] = u - self.dz.eval(x[0], mode) - 0.1 * self.q.output(mode);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, 1>, mode: &Mode) -> f64 {
        self.sat
            .guard_value(id, 2.0 * t.sin())
            .or_else(|| self.dz.guard_value(id, x[0]))
            .or_else(|| self.q.guard_value(id, x[0], mode))
            .unwrap_or(f64::NAN)
    }
    fn initial_memory(&self, _t0: f64, x0: &SVector<f64, 1>) -> Vec<i64> {
        let mut m = self.memory.zeros();
        m[self.q.slot()] = self.q.initial(x0[0]);
        m
    }
    fn reset(&self, id: GuardId, _t: f64, _x: &mut SVector<f64, 1>, memory: &mut [i64], _mode: &Mode) {
        self.q.reset(id, memory);
    }
}

#[test]
fn composed_blocks_follow_the_plain_functions() {
    use filippov::elements::{deadzone, quantize, sat};
    let (mut guards, mut memory) = (Guards::new(), Memory::new());
    let model = Blocks {
        sat: Saturation::new(1.5, &mut guards, "sat"),
        dz: DeadZone::new(0.2, &mut guards, "dz"),
        q: Quantizer::new(0.25, &mut guards, &mut memory, "q"),
        guards,
        memory,
    };
    let opts = Options::default().rtol(1e-10).atol(1e-12).dense_output(true);
    let sol = solve(&model, Method::Dop853, (0.0, 12.0), SVector::from([0.0]), &opts).unwrap();
    let kinds: std::collections::BTreeSet<_> =
        sol.events.iter().map(|e| sol.guard_name(e.guard).unwrap().to_string()).collect();
    assert!(kinds.contains("sat_hi") && kinds.contains("sat_lo") && kinds.contains("dz_hi"), "{kinds:?}");
    // the exact run against a fine fixed-step run of the plain-function model
    let plain = |t: f64, x: f64| sat(2.0 * t.sin(), 1.5) - deadzone(x, 0.2) - 0.1 * quantize(x, 0.25);
    let (mut t, mut x, h) = (0.0f64, 0.0f64, 1e-4);
    let mut worst: f64 = 0.0;
    while t < 12.0 - 1e-12 {
        // RK4 on the plain model: nonsmooth, so only first order at switches
        let k1 = plain(t, x);
        let k2 = plain(t + h / 2.0, x + h / 2.0 * k1);
        let k3 = plain(t + h / 2.0, x + h / 2.0 * k2);
        let k4 = plain(t + h, x + h * k3);
        x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        t += h;
        worst = worst.max((sol.eval(t.min(12.0)).unwrap()[0] - x).abs());
    }
    println!("{} events; max deviation from the fixed-step plain model {worst:.2e}", sol.events.len());
    // The fixed-step run is only first order at the discontinuities: each
    // quantizer switch (a jump of 0.1·0.25 in the field) costs it up to
    // h·0.025 = 2.5e-6, over ~40 switches ≤ 1e-4; kinks cost less.
    assert!(worst < 2e-4, "{worst:e}");
}

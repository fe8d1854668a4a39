//! Cost of a located event.
//!
//! ```text
//! cargo bench --bench event_cost
//! ```
//!
//! - `coulomb/events`: the free Coulomb oscillator over 100 half-cycles,
//!   event-driven (guard `x' = 0`, located, classified, restarted).
//! - `coulomb/oracle`: the same trajectory without the surface: one smooth
//!   run (no guards: `solve`'s plain step loop) per half-cycle between the
//!   exactly known switching times, with the friction's sign baked into the
//!   field, so no detection, location or classification happens. The
//!   difference per event is the event cost (each oracle segment starts
//!   with Hairer's starting-step estimate, 2 RHS evaluations, where the
//!   event engine keeps a per-mode step memory).
//! - `belt/100_cycles`: stick–slip on a belt, 100 cycles (200 events).
//!
//! Before timing, the counts (events, RHS evaluations, steps) are printed.

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use filippov::{Method, Mode, Model, Options, Stats, solve};
use filippov_problems::CoulombOscillator;
use nalgebra::{Const, SVector};

const HALF_CYCLES: usize = 100;

fn free() -> CoulombOscillator {
    // 100 half-cycles of amplitude loss 2Fc/k = 0.002 from x0 = 1: never stops
    CoulombOscillator::new(1.0, 1.0, 0.0, 0.001, 0.001, 0.0)
}

fn opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

fn t_end() -> f64 {
    (HALF_CYCLES as f64 + 0.5) * PI
}

fn with_events() -> (SVector<f64, 2>, Stats, usize) {
    let sol = solve(free(), Method::Dop853, (0.0, t_end()), SVector::from([1.0, 0.0]), &opts()).unwrap();
    let (_, x) = sol.last().unwrap();
    (*x, sol.stats, sol.events.len())
}

/// One half-cycle of the free Coulomb oscillator with the friction's sign
/// baked in: a smooth field (no guards).
struct HalfCycle {
    osc: CoulombOscillator,
    sign: f64,
}

impl Model for HalfCycle {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
        let o = &self.osc;
        dx[0] = x[1];
        dx[1] = (-o.k * x[0] - o.c * x[1] - o.fc * self.sign) / o.m;
    }
}

/// Counters of the oracle (summed over its segments).
#[derive(Debug, Clone, Copy, Default)]
#[allow(dead_code)] // read through Debug
struct OracleStats {
    rhs_evals: usize,
    steps: usize,
    rejected: usize,
}

/// The same trajectory, switched by an oracle at t = jπ (ω = 1): one smooth
/// run per half-cycle through the public `solve`. Each segment after the
/// first starts with the step size the previous one had reached (its last
/// unclamped step), as the engine's restart does: no starting-step
/// estimate, no ramp-up, so the difference to the event-driven run is the
/// cost of the events.
fn oracle() -> (SVector<f64, 2>, OracleStats) {
    let o = opts();
    // x0 > 0 at rest: the first half-cycle moves down (sgn = −1)
    let mut sign = -1.0;
    let mut x = SVector::from([1.0, 0.0]);
    let mut t0 = 0.0;
    let mut h_reached: Option<f64> = None;
    let mut stats = OracleStats::default();
    for j in 1..=HALF_CYCLES + 1 {
        let t_switch = (j as f64 * PI).min(t_end());
        let seg = match h_reached {
            Some(h) => o.clone().first_step(h.min(t_switch - t0)),
            None => o.clone(),
        };
        let sol = solve(HalfCycle { osc: free(), sign }, Method::Dop853, (t0, t_switch), x, &seg).unwrap();
        // the last step is clamped to t_switch: the one before it is the
        // step size the controller had reached
        let n = sol.t.len();
        h_reached = Some(if n >= 3 { sol.t[n - 2] - sol.t[n - 3] } else { sol.t[n - 1] - sol.t[0] });
        stats.rhs_evals += sol.stats.rhs_evals;
        stats.steps += sol.stats.steps;
        stats.rejected += sol.stats.rejected;
        x = *sol.last().unwrap().1;
        if j <= HALF_CYCLES {
            sign = -sign;
            x[1] = 0.0; // the oracle knows the turning point exactly
        }
        t0 = t_switch;
    }
    (x, stats)
}

fn belt() -> CoulombOscillator {
    CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, 0.2)
}

fn belt_period() -> f64 {
    let a0: f64 = 0.5;
    2.0 * (PI - (a0 / 0.2).atan()) + 2.0 * 0.5 / 0.2
}

fn belt_run() -> (Stats, usize) {
    let t = 5.0 + 100.0 * belt_period();
    let sol = solve(belt(), Method::Dop853, (0.0, t), SVector::from([0.0, 0.2]), &opts()).unwrap();
    (sol.stats, sol.events.len())
}

fn event_cost(c: &mut Criterion) {
    let (xe, se, events) = with_events();
    let (xo, so) = oracle();
    println!("coulomb events: {events} events, {se:?}, x_end {xe:?}");
    println!("coulomb oracle: {so:?}, x_end {xo:?} (difference {:.2e})", (xe - xo).amax());
    println!(
        "extra RHS evaluations per event: {:.2} (event work {} evals / {events} events); steps {} vs {}",
        (se.rhs_evals as f64 - so.rhs_evals as f64) / events as f64,
        se.event_evals,
        se.steps,
        so.steps
    );
    let (sb, eb) = belt_run();
    println!("belt 100 cycles: {eb} events, {sb:?}, event evals per event {:.2}", sb.event_evals as f64 / eb as f64);

    let mut g = c.benchmark_group("event_cost");
    g.bench_function("coulomb/events", |b| b.iter(|| black_box(with_events())));
    g.bench_function("coulomb/oracle", |b| b.iter(|| black_box(oracle())));
    g.bench_function("belt/100_cycles", |b| b.iter(|| black_box(belt_run())));
    g.finish();
}

criterion_group!(benches, event_cost);
criterion_main!(benches);

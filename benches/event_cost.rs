//! Cost of a located event.
//!
//! ```text
//! cargo bench --bench event_cost
//! ```
//!
//! - `coulomb/events`: the free Coulomb oscillator over 100 half-cycles,
//!   event-driven (guard `x' = 0`, located, classified, restarted).
//! - `coulomb/oracle`: the same trajectory without the surface: the
//!   integrator is stopped at the exactly known switching times and
//!   restarted with the other sign, so no detection, location or
//!   classification happens. The difference per event is the event cost.
//! - `belt/100_cycles`: stick–slip on a belt, 100 cycles (200 events).
//!
//! Before timing, the counts (events, RHS evaluations, steps) are printed.

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use filippov::{Dop853, Integrator, Method, Mode, Model, Options, Stats, solve};
use filippov_problems::CoulombOscillator;
use nalgebra::SVector;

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

/// The same trajectory, switched by an oracle at t = jπ (ω = 1).
fn oracle() -> (SVector<f64, 2>, Stats) {
    let model = free();
    let guards = model.guards();
    let o = opts();
    // x0 > 0 at rest: the first half-cycle moves down (sgn = −1)
    let mut sign = -1.0;
    let mut integ = Integrator::<_, Dop853<_>>::new(
        &model,
        Mode::for_guards(&guards, vec![sign]),
        0.0,
        SVector::from([1.0, 0.0]),
        &o,
    )
    .unwrap();
    for j in 1..=HALF_CYCLES + 1 {
        let t_switch = (j as f64 * PI).min(t_end());
        while integ.t() < t_switch {
            integ.step(t_switch).unwrap();
        }
        if j <= HALF_CYCLES {
            sign = -sign;
            let mut x = *integ.x();
            x[1] = 0.0; // the oracle knows the turning point exactly
            integ.restart(t_switch, &x, Mode::for_guards(&guards, vec![sign])).unwrap();
        }
    }
    (*integ.x(), integ.stats())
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

//! A chain of N blocks on a belt (springs to the wall and between
//! neighbours, stick–slip friction on each), N = 1, 10, 100, 1000: cost per
//! simulated second and per event against N.
//!
//! ```text
//! cargo bench --bench scaling
//! cargo bench --bench scaling -- declaration --warm-up-time 1 --measurement-time 3
//! ```
//!
//! `declaration/{independent,dependent}/N`: the same chain with its
//! friction surfaces declared independent (the diagonal solve) and not
//! (the engine finds the coupling: the sparse multiplier solve), same
//! events, side by side.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use filippov::{Method, Options, Stats, solve};
use filippov_problems::FrictionChain;
use nalgebra::DVector;

const T_END: f64 = 20.0;

fn chain(n: usize) -> (FrictionChain, DVector<f64>) {
    let model = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    // stuck on the belt, staggered positions so that the blocks break loose
    // at different times
    let x0 = FrictionChain::spread_start(n, 0.2, 0.0);
    (model, x0)
}

fn run(n: usize) -> (Stats, usize) {
    let (model, x0) = chain(n);
    let sol = solve(model, Method::Dopri5, (0.0, T_END), x0, &Options::default().rtol(1e-8).atol(1e-10)).unwrap();
    (sol.stats, sol.events.len())
}

fn run_dependent(n: usize) -> (Stats, usize) {
    let model = FrictionChain::dependent(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.0);
    let sol = solve(model, Method::Dopri5, (0.0, T_END), x0, &Options::default().rtol(1e-8).atol(1e-10)).unwrap();
    (sol.stats, sol.events.len())
}

fn declaration(c: &mut Criterion) {
    let mut g = c.benchmark_group("declaration");
    g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    for n in [100usize, 300] {
        let (a, ea) = run(n);
        let (b, eb) = run_dependent(n);
        assert_eq!((ea, a.steps), (eb, b.steps), "N = {n}: the two declarations give the same run");
        println!(
            "N = {n}: {ea} events; independent {} RHS, {} components; dependent {} RHS, {} components",
            a.rhs_evals, a.component_evals, b.rhs_evals, b.component_evals
        );
        g.bench_with_input(BenchmarkId::new("independent", n), &n, |bch, &n| bch.iter(|| black_box(run(n))));
        g.bench_with_input(BenchmarkId::new("dependent", n), &n, |bch, &n| bch.iter(|| black_box(run_dependent(n))));
    }
    g.finish();
}

fn scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("scaling");
    g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    for n in [1usize, 10, 100, 1000] {
        let (s, events) = run(n);
        println!(
            "N = {n}: {events} events, {} steps ({} rejected), {} RHS evaluations ({} on events), {} components, {:.1} events per block per simulated second",
            s.steps,
            s.rejected,
            s.rhs_evals,
            s.event_evals,
            s.component_evals,
            events as f64 / (n as f64 * T_END)
        );
        g.bench_with_input(BenchmarkId::new("chain", n), &n, |b, &n| b.iter(|| black_box(run(n))));
    }
    g.finish();
}

criterion_group!(benches, scaling, declaration);
criterion_main!(benches);

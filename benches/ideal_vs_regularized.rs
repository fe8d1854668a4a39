//! Ideal (exact, event-driven) against regularized (`tanh(h/ε)`) friction,
//! ε = 1e-2 … 1e-6, with an explicit method (DP5) and the stiff one (Ros4),
//! on the lesson model and the belt stick–slip oscillator.
//!
//! ```text
//! cargo bench --bench ideal_vs_regularized
//! ```
//!
//! Before timing, each configuration prints its model error (max |x − x_ideal|
//! on a 0.01 grid) and RHS evaluations. The comparison the targets speak of
//! is at the ε whose model error matches the ideal run's tolerance.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
// every method, the implicit Ros4 included
use filippov::solve_stiff as solve;
use filippov::{Method, Model, Options, Semantics};
use filippov_problems::CoulombOscillator;
use filippov_problems::WorkedModel;
use nalgebra::{Const, DefaultAllocator, SVector, allocator::Allocator};

const RTOL: f64 = 1e-6;

fn opts(s: Semantics, t_end: f64) -> Options {
    Options::default().rtol(RTOL).atol(RTOL * 1e-2).semantics(s).uniform_grid(0.0, t_end, 0.01).max_steps(50_000_000)
}

fn run<M: Model<N = Const<2>> + Copy>(m: M, method: Method, s: Semantics, t_end: f64, x0: [f64; 2]) -> (Vec<f64>, usize)
where
    DefaultAllocator: Allocator<Const<2>>,
{
    let sol = solve(m, method, (0.0, t_end), SVector::from(x0), &opts(s, t_end)).unwrap();
    (sol.component(0), sol.stats.rhs_evals)
}

fn group<M: Model<N = Const<2>> + Copy>(c: &mut Criterion, name: &str, m: M, t_end: f64, x0: [f64; 2], eps: &[f64])
where
    DefaultAllocator: Allocator<Const<2>>,
{
    let (ideal, evals) = run(m, Method::Dopri5, Semantics::Exact, t_end, x0);
    println!("{name}: ideal dp5: {evals} RHS evaluations");
    let mut g = c.benchmark_group(format!("ideal_vs_regularized/{name}"));
    g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    g.bench_function("ideal/dp5", |b| b.iter(|| black_box(run(m, Method::Dopri5, Semantics::Exact, t_end, x0))));
    for &e in eps {
        for method in [Method::Dopri5, Method::Ros4] {
            let (x, evals) = run(m, method, Semantics::Tanh(e), t_end, x0);
            let err = x.iter().zip(&ideal).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            println!("{name}: tanh eps={e:.0e} {}: model error {err:.3e}, {evals} RHS evaluations", method.name());
            g.bench_with_input(BenchmarkId::new(format!("tanh/{}", method.name()), format!("{e:.0e}")), &e, |b, &e| {
                b.iter(|| black_box(run(m, method, Semantics::Tanh(e), t_end, x0)))
            });
        }
    }
    g.finish();
}

fn ideal_vs_regularized(c: &mut Criterion) {
    let eps = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6];
    group(c, "lesson", &WorkedModel::default(), 20.0, [0.4, 0.0], &eps);
    let belt = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 0.5, 0.2);
    group(c, "belt", &belt, 20.0, [0.0, 0.2], &eps);
}

criterion_group!(benches, ideal_vs_regularized);
criterion_main!(benches);

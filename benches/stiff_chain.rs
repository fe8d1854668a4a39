//! The regularized friction chain with the stiff methods (issue 18,
//! target 4): `FrictionChain` under `Semantics::Tanh(1e-4)` with its
//! declared Jacobian band (3, 1) — colored differences, 5 evaluations per
//! Jacobian, and a banded LU — against the same chain `without_band` (2N
//! differences and a dense LU per Jacobian: every stiff run before the
//! band), side by side in one run. N = 100 keeps the dense side short; the
//! 300-block figures (counts, instructions) come from the `stiff_chain`
//! example.
//!
//! ```text
//! cargo bench --bench stiff_chain -- --warm-up-time 1 --measurement-time 3
//! ```

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use filippov::{Method, Options, Semantics, Stats, solve_stiff};
use filippov_problems::FrictionChain;

const N: usize = 100;
const T_END: f64 = 0.1;

fn run(method: Method, banded: bool) -> Stats {
    let chain = FrictionChain::new(N, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let chain = if banded { chain } else { chain.without_band() };
    let x0 = FrictionChain::spread_start(N, 0.2, 0.05);
    let opts = Options::default().rtol(1e-6).atol(1e-8).semantics(Semantics::Tanh(1e-4));
    solve_stiff(chain, method, (0.0, T_END), x0, &opts).unwrap().stats
}

fn stiff_chain(c: &mut Criterion) {
    let mut g = c.benchmark_group("stiff_chain");
    g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    for (name, method, banded) in [
        ("ros4_dense", Method::Ros4, false),
        ("ros4_banded", Method::Ros4, true),
        ("rodas5p_banded", Method::Rodas5P, true),
    ] {
        let s = run(method, banded);
        println!(
            "{name}: {} steps ({} rejected), {} RHS evaluations, {} Jacobians, {} LUs",
            s.steps, s.rejected, s.rhs_evals, s.jacobians, s.factorizations
        );
        g.bench_function(name, |b| b.iter(|| black_box(run(method, banded))));
    }
    g.finish();
}

criterion_group!(benches, stiff_chain);
criterion_main!(benches);

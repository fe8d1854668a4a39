//! The regularized friction chain (issue 18, target 4): `FrictionChain`
//! of `n` blocks under `Semantics::Tanh(ε)` with the stiff methods, its
//! declared Jacobian band (3, 1) — colored differences (5 evaluations per
//! Jacobian) and a banded LU — against the dense path (the same chain
//! `without_band`: 2n differences and a dense LU), the path every stiff
//! run took before the band.
//!
//! ```text
//! cargo run --release -p filippov-examples --example stiff_chain            # the table
//! cargo run --release -p filippov-examples --example stiff_chain one ros4 banded 300 2
//! valgrind --tool=callgrind --toggle-collect='*solve_stiff*' \
//!   target/release/examples/stiff_chain one <ros4|rodas5p> <banded|dense> <n> <t_end>
//! ```
//!
//! Every figure but the wall time is a count: steps, rejected steps, RHS
//! evaluations, Jacobians, LU factorizations; `diff` is the largest
//! difference of the banded run's state from the dense run's over the
//! output grid.

use std::time::Instant;

use filippov::{Method, Options, Semantics, Solution, solve_stiff};
use filippov_problems::FrictionChain;
use nalgebra::Dyn;

/// The chain of the scaling study (k = 1, kc = 0.5, Fc = 0.5, Fs = 1, belt
/// 0.2), regularized with ε = 1e-4.
pub const EPS: f64 = 1e-4;

fn chain(n: usize, banded: bool) -> FrictionChain {
    let c = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    if banded { c } else { c.without_band() }
}

fn run(method: Method, n: usize, t_end: f64, banded: bool) -> (Solution<Dyn>, f64) {
    let opts = Options::default()
        .rtol(1e-6)
        .atol(1e-8)
        .semantics(Semantics::Tanh(EPS))
        .uniform_grid(0.0, t_end, t_end / 100.0)
        .max_steps(10_000_000);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.05);
    let start = Instant::now();
    let sol = solve_stiff(chain(n, banded), method, (0.0, t_end), x0, &opts).unwrap();
    (sol, start.elapsed().as_secs_f64())
}

fn row(method: Method, n: usize, t_end: f64, banded: bool, sol: &Solution<Dyn>, secs: f64, diff: Option<f64>) {
    let s = &sol.stats;
    let diff = diff.map_or("–".to_string(), |d| format!("{d:.1e}"));
    println!(
        "| {n} | {t_end} | {} | {} | {} | {} | {} | {} | {} | {:.3} s | {diff} |",
        method.name(),
        if banded { "banded" } else { "dense" },
        s.steps,
        s.rejected,
        s.rhs_evals,
        s.jacobians,
        s.factorizations,
        secs
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("one") {
        let method: Method = args[2].parse().unwrap();
        let banded = args[3] == "banded";
        let n: usize = args[4].parse().unwrap();
        let t_end: f64 = args[5].parse().unwrap();
        let (sol, secs) = run(method, n, t_end, banded);
        row(method, n, t_end, banded, &sol, secs, None);
        return;
    }
    let (n, t_end) = (300, 2.0);
    println!("| N | t_end | method | Jacobian | steps | rejected | RHS evals | Jacobians | LUs | time | diff |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let (dense, dense_secs) = run(Method::Ros4, n, t_end, false);
    row(Method::Ros4, n, t_end, false, &dense, dense_secs, None);
    for method in [Method::Ros4, Method::Rodas5P] {
        let (sol, secs) = run(method, n, t_end, true);
        let diff = sol.x.iter().zip(&dense.x).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
        row(method, n, t_end, true, &sol, secs, Some(diff));
        println!("(dense Ros4 / banded {method}: {:.1}× the time)", dense_secs / secs);
    }
}

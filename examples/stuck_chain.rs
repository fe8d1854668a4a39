//! Cost per event of a mostly stuck friction chain against N: the
//! scaling bench's chain (k = 1, kc = 0.5, Fc = 0.5, Fs = 1, belt 0.2),
//! DP5 at rtol 1e-8, every block starting at (or near) the belt speed.
//!
//! ```text
//! cargo build --release -p filippov-examples --example stuck_chain
//! DV=0.01 target/release/examples/stuck_chain 50 100 200 400
//! DV=0.01 valgrind --tool=callgrind target/release/examples/stuck_chain 200
//! ```
//!
//! Arguments: the chain lengths N. Environment: `T_END` (default 5),
//! positions `OFF + AMP·(frac(0.618·i) − ½)` (defaults 0 and 0.8, the
//! bench's), velocities `0.2 + DV·(frac(0.414·i) − ½)` (default DV = 0:
//! stuck from t0), `DEPENDENT=1`: the surfaces not declared independent
//! (`FrictionChain::dependent`). Prints events, steps, RHS evaluations (on events) and
//! their ratio per event; the figures are in `docs/benchmarks.md` §5.

use std::time::Instant;

use filippov::{Method, Options, solve};
use filippov_problems::FrictionChain;
use nalgebra::DVector;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let t_end: f64 = std::env::var("T_END").ok().and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let amp: f64 = std::env::var("AMP").ok().and_then(|s| s.parse().ok()).unwrap_or(0.8);
    let off: f64 = std::env::var("OFF").ok().and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let dv: f64 = std::env::var("DV").ok().and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let dependent = std::env::var("DEPENDENT").is_ok_and(|s| s == "1");
    let ns: Vec<usize> =
        if args.is_empty() { vec![100, 200, 400] } else { args.iter().filter_map(|s| s.parse().ok()).collect() };
    for n in ns {
        let model = if dependent {
            FrictionChain::dependent(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2)
        } else {
            FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2)
        };
        let mut x0 = DVector::zeros(2 * n);
        for i in 0..n {
            x0[2 * i] = off + amp * ((i as f64 * 0.618_033_988_7).fract() - 0.5);
            x0[2 * i + 1] = 0.2 + dv * ((i as f64 * 0.414_213_562_4).fract() - 0.5);
        }
        let start = Instant::now();
        let sol = solve(model, Method::Dopri5, (0.0, t_end), x0, &Options::default().rtol(1e-8).atol(1e-10)).unwrap();
        let wall = start.elapsed().as_secs_f64();
        let s = sol.stats;
        let ev = sol.events.len().max(1);
        println!(
            "N = {n}: {} events, {} steps ({} rejected), {} RHS evals ({} on events), {} components, {:.1} RHS evals per event, {:.1} steps per event, {:.2} ms",
            sol.events.len(),
            s.steps,
            s.rejected,
            s.rhs_evals,
            s.event_evals,
            s.component_evals,
            s.rhs_evals as f64 / ev as f64,
            s.steps as f64 / ev as f64,
            wall * 1e3
        );
    }
}

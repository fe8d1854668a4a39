//! Memory of a long run of a large friction chain: N blocks on a belt
//! (springs to the wall and between neighbours, stick–slip friction on
//! each), the setup of `benches/scaling.rs`, output on a grid of 0.01.
//!
//! ```text
//! cargo build --release -p filippov-examples --example chain_memory
//! /usr/bin/time -v target/release/examples/chain_memory 10000 5.0          # event states: auto (dropped)
//! /usr/bin/time -v target/release/examples/chain_memory 10000 0.5 always   # keep the state per event
//! ```
//!
//! `DEPENDENT=1`: the friction surfaces not declared independent.
//! Prints the events, steps, wall time and the peak resident set size
//! (`VmHWM`); numbers in `docs/benchmarks.md`.

use std::process::ExitCode;
use std::time::Instant;

use filippov::{EventStates, Method, Options, SolveError, solve};
use filippov_problems::FrictionChain;

fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let t_end: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let states = match args.get(3).map(String::as_str) {
        None | Some("auto") => EventStates::Auto,
        Some("always") => EventStates::Always,
        Some("never") => EventStates::Never,
        Some(other) => {
            eprintln!("error: event states '{other}': auto, always or never");
            return ExitCode::FAILURE;
        }
    };
    // DEPENDENT=1: the surfaces not declared independent
    let model = if std::env::var("DEPENDENT").is_ok_and(|s| s == "1") {
        FrictionChain::dependent(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2)
    } else {
        FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2)
    };
    let x0 = FrictionChain::spread_start(n, 0.2, 0.0);
    let opts = Options::default().rtol(1e-8).atol(1e-10).uniform_grid(0.0, t_end, 0.01).event_states(states);
    let start = Instant::now();
    let sol = match solve(model, Method::Dopri5, (0.0, t_end), x0, &opts) {
        Ok(s) => s,
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            eprintln!("error: {inc}");
            return ExitCode::FAILURE;
        }
    };
    let wall = start.elapsed().as_secs_f64();
    let kept = sol.events.iter().filter(|e| !e.x.is_empty()).count();
    println!(
        "N = {n}, t_end = {t_end}, event states {states:?}: {} events ({kept} with state), {} steps, {} output points, {wall:.1} s, peak RSS {:.0} MB",
        sol.events.len(),
        sol.stats.steps,
        sol.len(),
        peak_rss_mb().unwrap_or(f64::NAN)
    );
    ExitCode::SUCCESS
}

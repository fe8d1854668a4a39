//! The lesson's worked example: the cubic-stiffness, tanh-friction,
//! saturated-input oscillator, simulated with the lesson's scipy settings
//! (Dormand–Prince 5(4), rtol 1e-7, atol 1e-9, max_step 0.01) and with
//! DOP853, written as the lesson's `t,x,xdot` CSV traces:
//!
//! ```text
//! cargo run --release --example lesson -- [OUT_DIR]
//! ```
//!
//! Writes `lesson_trace_nonlinear.csv` (the model) and
//! `lesson_trace_linear.csv` (k3 = 0, Fc = 0, no saturation: the lesson's
//! "linear-ish" comparison) into OUT_DIR (default `out/`).

use std::path::PathBuf;
use std::process::ExitCode;

use filippov::problems::LessonTanh;
use filippov::{Method, Options, solve};
use nalgebra::SVector;

fn main() -> ExitCode {
    let out: PathBuf = std::env::args().nth(1).unwrap_or_else(|| "out".into()).into();
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("error: cannot create {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    let nonlinear = LessonTanh::default();
    let linear = LessonTanh { k3: 0.0, fc: 0.0, umax: 1e9, ..nonlinear };
    let lesson_opts = Options::default().rtol(1e-7).atol(1e-9).max_step(0.01);
    let x0 = SVector::from(LessonTanh::X0);

    println!(
        "{:<10} {:<7} {:>8} {:>8} {:>9} {:>12} {:>12}",
        "model", "method", "steps", "rejected", "fevals", "x(20)", "xdot(20)"
    );
    for (name, model) in [("nonlinear", nonlinear), ("linear", linear)] {
        for (method, opts) in
            [(Method::Dopri5, lesson_opts.clone()), (Method::Dop853, Options::default().rtol(1e-10).atol(1e-12))]
        {
            let sol = match solve(model, method, (0.0, 20.0), x0, &opts) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {name}/{}: {e}", method.name());
                    return ExitCode::FAILURE;
                }
            };
            let (_, x_end) = sol.last().expect("a solution has its initial point");
            let s = sol.stats;
            println!(
                "{name:<10} {:<7} {:>8} {:>8} {:>9} {:>12.8} {:>12.8}",
                method.name(),
                s.steps,
                s.rejected,
                s.rhs_evals,
                x_end[0],
                x_end[1]
            );
            if method == Method::Dopri5 {
                let path = out.join(format!("lesson_trace_{name}.csv"));
                if let Err(e) = sol.write_csv(&path) {
                    eprintln!("error: {e}");
                    return ExitCode::FAILURE;
                }
                println!("  wrote {} ({} rows)", path.display(), sol.len());
            }
        }
    }
    ExitCode::SUCCESS
}

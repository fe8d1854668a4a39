//! The lesson's worked example, reproduced: the cubic-stiffness,
//! Coulomb-friction, saturated-input oscillator as one model run three ways.
//!
//! ```text
//! cargo run --release -p filippov-examples --example lesson -- [OUT_DIR]
//! ```
//!
//! 1. The lesson's script: the tanh model (`Fc·tanh(v/vs)`, vs = 0.02) with
//!    scipy's settings (DP5, rtol 1e-7, atol 1e-9, max_step 0.01), nonlinear
//!    and "linear-ish" (k3 = 0, Fc = 0, no saturation), written as the
//!    lesson's two CSV traces `t,x,xdot`. Here the tanh model *is* the ideal
//!    model run with `Semantics::Tanh(vs)`.
//! 2. The same model with ideal friction, event-driven.
//! 3. A variant where the saturation is active (a1 = 2: max |u| ≈ 1.87 >
//!    umax = 1.5), showing the kink events at u = ±umax.

use std::path::PathBuf;
use std::process::ExitCode;

use filippov::{EventKind, Method, Options, Semantics, Solution, solve};
use filippov_problems::WorkedModel;
use nalgebra::{Const, SVector};

fn report(name: &str, r: &Result<Solution<Const<2>>, String>) {
    match r {
        Ok(s) => {
            let (_, x) = s.last().expect("initial point");
            println!(
                "{name:<28} steps {:>6}  rejected {:>4}  rhs_evals {:>7}  events {:>3}  x(20) = {:>11.8}",
                s.stats.steps,
                s.stats.rejected,
                s.stats.rhs_evals,
                s.events.len(),
                x[0]
            );
        }
        Err(e) => println!("{name:<28} failed: {e}"),
    }
}

fn main() -> ExitCode {
    let out: PathBuf = std::env::args().nth(1).unwrap_or_else(|| "out".into()).into();
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("error: cannot create {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    let nonlinear = WorkedModel::default();
    let mut linear = nonlinear.clone();
    (linear.k3, linear.fc, linear.fs, linear.umax) = (0.0, 0.0, 0.0, 1e9);
    let x0 = SVector::from([0.4, 0.0]);
    let scipy = Options::default().rtol(1e-7).atol(1e-9).max_step(0.01);
    let run = |m: &WorkedModel, o: &Options| solve(m, Method::Dopri5, (0.0, 20.0), x0, o).map_err(|e| e.to_string());

    // 1. the lesson's script
    for (name, m) in [("nonlinear", &nonlinear), ("linear", &linear)] {
        let r = run(m, &scipy.clone().semantics(Semantics::Tanh(0.02)));
        report(&format!("lesson tanh, {name}"), &r);
        if let Ok(sol) = &r {
            let path = out.join(format!("lesson_trace_{name}.csv"));
            if let Err(e) = sol.write_csv(&path) {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
            println!("  wrote {}", path.display());
        }
    }
    // 2. ideal friction, event-driven, same settings
    let ideal = run(&nonlinear, &scipy);
    report("ideal friction, exact", &ideal);
    // 3. saturation active
    let mut active = nonlinear.clone();
    active.a1 = 2.0;
    let sat = run(&active, &Options::default().rtol(1e-9).atol(1e-11));
    report("saturation active (a1 = 2)", &sat);
    if let Ok(s) = &sat {
        let kinks: Vec<String> = s
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Kink)
            .map(|e| format!("{:.4} ({})", e.t, s.guard_name(e.guard).unwrap_or("?")))
            .collect();
        println!("  kink events at u = ±umax: {}", kinks.join(", "));
        let path = out.join("lesson_saturation_events.csv");
        if let Err(e) = s.write_events_csv(&path) {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
        println!("  wrote {}", path.display());
    }
    ExitCode::SUCCESS
}

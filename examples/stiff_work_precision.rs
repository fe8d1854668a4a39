//! Work against precision of the two Rosenbrock methods, Ros4 and
//! Rodas5P, on the regularized lesson (`WorkedModelTanh`, the lesson's
//! vs = 0.02 and a stiff vs = 1e-4) and on Robertson at cvRoberts_dns's
//! tolerances scaled down (rtol 1e-4 … 1e-10, atol (1e-8, 1e-14, 1e-6)·rtol/1e-4),
//! with the Jacobian by finite differences and the model's own.
//!
//! ```text
//! cargo run --release -p filippov-examples --example stiff_work_precision
//! valgrind --tool=callgrind target/release/examples/stiff_work_precision one rodas5p lesson 1e-8
//! ```
//!
//! Every figure is a count (machine-independent): steps, rejected steps,
//! RHS evaluations, Jacobians, LU factorizations, and the error. Lesson:
//! max |x − x_ref| over a 0.01 grid on [0, 20], the reference Rodas5P at
//! rtol 1e-13. Robertson: the largest WRMS error of cvRoberts_dns's check
//! (weights rtol·|ref| + 10·atol) over its output times 0.4·10^k up to
//! 4e10, the reference Rodas5P at rtol 1e-12.

use filippov::{Method, Model, Options, Solution, solve_stiff};
use filippov_problems::{Robertson, RobertsonFd, WorkedModelTanh};
use nalgebra::{Const, DefaultAllocator, SVector, allocator::Allocator};

const METHODS: [Method; 2] = [Method::Ros4, Method::Rodas5P];

fn row<N: nalgebra::Dim>(problem: &str, method: Method, rtol: f64, sol: &Solution<N>, err: f64)
where
    DefaultAllocator: Allocator<N>,
{
    let s = &sol.stats;
    println!(
        "| {problem} | {} | {rtol:.0e} | {} | {} | {} | {} | {} | {err:.2e} |",
        method.name(),
        s.steps,
        s.rejected,
        s.rhs_evals,
        s.jacobians,
        s.factorizations
    );
}

fn lesson(vs: f64) {
    let model = WorkedModelTanh { vs, ..WorkedModelTanh::default() };
    let x0 = SVector::from(WorkedModelTanh::X0);
    let opts =
        |rtol: f64| Options::default().rtol(rtol).atol(rtol * 1e-2).uniform_grid(0.0, 20.0, 0.01).max_steps(10_000_000);
    let reference = solve_stiff(model, Method::Rodas5P, (0.0, 20.0), x0, &opts(1e-13)).unwrap();
    let check = solve_stiff(model, Method::Rodas5P, (0.0, 20.0), x0, &opts(1e-12)).unwrap();
    let dist = |a: &Solution<Const<2>>| a.x.iter().zip(&reference.x).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
    eprintln!("lesson vs = {vs:e}: reference rtol 1e-13 vs 1e-12: {:.2e}", dist(&check));
    for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
        for method in METHODS {
            let sol = solve_stiff(model, method, (0.0, 20.0), x0, &opts(rtol)).unwrap();
            row(&format!("lesson tanh vs={vs:e}"), method, rtol, &sol, dist(&sol));
        }
    }
}

fn robertson<M: Model<N = Const<3>> + Copy>(name: &str, model: M) {
    let grid: Vec<f64> = (0..12).map(|k| 0.4 * 10f64.powi(k)).collect();
    let atol = |rtol: f64| vec![1e-8 * rtol / 1e-4, 1e-14 * rtol / 1e-4, 1e-6 * rtol / 1e-4];
    let opts = |rtol: f64| Options::default().rtol(rtol).atol(atol(rtol)).grid(grid.clone()).max_steps(10_000_000);
    let y0 = SVector::from([1.0, 0.0, 0.0]);
    let reference = solve_stiff(Robertson, Method::Rodas5P, (0.0, 4e10), y0, &opts(1e-12)).unwrap();
    for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
        let a = atol(rtol);
        for method in METHODS {
            let sol = solve_stiff(model, method, (0.0, 4e10), y0, &opts(rtol)).unwrap();
            let err = sol
                .x
                .iter()
                .zip(&reference.x)
                .map(|(y, r)| {
                    let s: f64 = (0..3).map(|i| ((y[i] - r[i]) / (rtol * r[i].abs() + 10.0 * a[i])).powi(2)).sum();
                    (s / 3.0).sqrt()
                })
                .fold(0.0, f64::max);
            row(name, method, rtol, &sol, err);
        }
    }
}

/// One run, for `valgrind --tool=callgrind` (instructions of one method on
/// one problem): `one ros4|rodas5p lesson|robertson RTOL`.
fn one(method: &str, problem: &str, rtol: &str) {
    let method: Method = method.parse().expect("method");
    let rtol: f64 = rtol.parse().expect("rtol");
    let steps = if problem == "lesson" {
        let opts = Options::default().rtol(rtol).atol(rtol * 1e-2).uniform_grid(0.0, 20.0, 0.01);
        let x0 = SVector::from(WorkedModelTanh::X0);
        solve_stiff(WorkedModelTanh::default(), method, (0.0, 20.0), x0, &opts).unwrap().stats.steps
    } else {
        let atol = vec![1e-8 * rtol / 1e-4, 1e-14 * rtol / 1e-4, 1e-6 * rtol / 1e-4];
        let grid: Vec<f64> = (0..12).map(|k| 0.4 * 10f64.powi(k)).collect();
        let opts = Options::default().rtol(rtol).atol(atol).grid(grid);
        let y0 = SVector::from([1.0, 0.0, 0.0]);
        solve_stiff(RobertsonFd, method, (0.0, 4e10), y0, &opts).unwrap().stats.steps
    };
    println!("{} {problem} rtol {rtol:e}: {steps} steps", method.name());
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() == 4 && args[0] == "one" {
        one(&args[1], &args[2], &args[3]);
        return;
    }
    println!("| problem | method | rtol | steps | rejected | RHS evals | Jacobians | LUs | error |");
    println!("|---|---|---|---|---|---|---|---|---|");
    lesson(0.02);
    lesson(1e-4);
    robertson("Robertson (FD Jacobian)", RobertsonFd);
    robertson("Robertson (analytic Jacobian)", Robertson);
}

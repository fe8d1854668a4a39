//! The lesson's lab exercises: the linearity check of static maps, the
//! superposition test on the dynamic model, the equilibria of the cubic
//! spring and their stability, and the small-angle pendulum.
//!
//! ```text
//! cargo run --release -p filippov-examples --example lesson_lab
//! ```

use filippov::elements::{cubic_spring, sat};
use filippov::{Method, Options, solve};
use filippov_cli::catalogue::{Pendulum, WorkedModel};
use filippov_cli::lab::{Normal, cubic_equilibria, linearity_errors, superposition_statistic};
use nalgebra::SVector;

fn main() {
    // 1. static maps: additivity and homogeneity on 1000 normal samples
    let mut g = Normal::new(7);
    let x1: Vec<f64> = (0..1000).map(|_| g.sample()).collect();
    let x2: Vec<f64> = (0..1000).map(|_| g.sample()).collect();
    println!("linearity of static maps (a = 1.7, 1000 samples):");
    type Map = (&'static str, fn(f64) -> f64);
    let maps: [Map; 6] = [
        ("f(x)=x", |x| x),
        ("f(x)=2x", |x| 2.0 * x),
        ("f(x)=x+1", |x| x + 1.0),
        ("f(x)=x^2", |x| x * x),
        ("f(x)=tanh(x)", f64::tanh),
        ("f(x)=sat(x,1)", |x| sat(x, 1.0)),
    ];
    for (name, f) in maps {
        let (add, hom) = linearity_errors(f, &x1, &x2, 1.7);
        println!("  {name:<14} linear? {:<5}  add_err={add:.3e}  hom_err={hom:.3e}", add < 1e-10 && hom < 1e-10);
    }

    // 2. superposition on the dynamic model: u1 = 1.2 sin t, u2 = 0.3 sin 3t
    println!("superposition statistic eps = |y12 - (y1 + y2)| / (|y12| + |y1 + y2|), x0 = 0:");
    let opts = Options::default().rtol(1e-10).atol(1e-12).uniform_grid(0.0, 20.0, 0.01);
    for (name, base) in [
        ("nonlinear (ideal friction)", WorkedModel::default()),
        ("linear-ish", {
            let mut m = WorkedModel::default();
            (m.k3, m.fc, m.fs, m.umax) = (0.0, 0.0, 0.0, 1e9);
            m
        }),
    ] {
        let y = |a1: f64, a3: f64| -> Vec<f64> {
            let mut m = base.clone();
            (m.a1, m.a3) = (a1, a3);
            solve(m, Method::Dop853, (0.0, 20.0), SVector::from([0.0, 0.0]), &opts)
                .map(|s| s.component(0))
                .unwrap_or_default()
        };
        let eps = superposition_statistic(&y(1.2, 0.0), &y(0.0, 0.3), &y(1.2, 0.3));
        println!("  {name:<28} eps = {eps:.3e}");
    }

    // 3. equilibria of k3 x^3 + k x = F0 (m = 1, c = 0.4)
    println!("equilibria of k3 x^3 + k x - F0 = 0 (m = 1, c = 0.4):");
    for (k, k3, f0) in [(4.0, 8.0, 1.0), (-4.0, 8.0, 0.1), (-4.0, 8.0, 2.0)] {
        let eq = cubic_equilibria(1.0, 0.4, k, k3, f0);
        let s: Vec<String> = eq
            .iter()
            .map(|e| {
                format!(
                    "x = {:+.6} ({}, residual {:.1e})",
                    e.x,
                    if e.stable { "stable" } else { "unstable" },
                    cubic_spring(e.x, k, k3) - f0
                )
            })
            .collect();
        println!("  k = {k:+}, k3 = {k3}, F0 = {f0}: {}", s.join("; "));
    }

    // 4. pendulum: exact vs small-angle theta0 cos(w t)
    println!("pendulum, max |theta_exact - theta_small_angle| over 10 s (g = 9.81, l = 1):");
    let p = Pendulum { g: 9.81, l: 1.0, d: 0.0 };
    let w = (p.g / p.l).sqrt();
    for theta0 in [0.05f64, 0.2, 0.5, 1.0, 2.0] {
        let opts = Options::default().rtol(1e-10).atol(1e-12).uniform_grid(0.0, 10.0, 0.01);
        let sol = solve(p, Method::Dop853, (0.0, 10.0), SVector::from([theta0, 0.0]), &opts).expect("smooth");
        let diff = sol.t.iter().zip(&sol.x).map(|(t, x)| (x[0] - theta0 * (w * t).cos()).abs()).fold(0.0, f64::max);
        println!("  theta0 = {theta0:<4} rad: {diff:.3e} rad ({:.1} % of theta0)", 100.0 * diff / theta0);
    }
}

//! Empirical convergence orders against closed-form solutions.
//!
//! Fixed-step sweeps: halving h divides the global error by 2^p, so the
//! observed order log2(e(h)/e(h/2)) must approach p (4 for RK4, 5 for DP5, 8
//! for DOP853, 5 for Rodas5P). The step sizes are chosen in the asymptotic range of each
//! method, above round-off (errors between ~1e-4 and ~1e-12), where the
//! observed order is within a few tenths of p.

use crate::common::{solve, solve_stiff};
use filippov::{Method, Mode, Model, Options, State};
use filippov_problems::{Exponential, ForcedOscillator, Oscillator};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, SVector};

use crate::common::*;

/// Max-norm global error at t_end of a fixed-step run.
fn fixed_step_error<M: Model>(model: &M, method: Method, h: f64, t_end: f64, x0: State<M::N>, exact: &[f64]) -> f64
where
    DefaultAllocator: Allocator<M::N> + Allocator<M::N, M::N>,
{
    let opts = Options::default().fixed_step(h);
    // solve_stiff takes every method (the explicit ones as `solve` does)
    let sol = solve_stiff(model, method, (0.0, t_end), x0, &opts).unwrap();
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, t_end);
    x.iter().zip(exact).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
}

fn check_orders(name: &str, p: f64, h: &[f64], err: &[f64]) {
    // The observed order carries the next term of the error expansion,
    // e = C h^p (1 + D h + ...), which at the larger h an 8th-order method is
    // run with shows as a few tenths above p (it falls toward p along the sweep).
    let band = if p >= 8.0 { 0.5 } else { 0.3 };
    let orders = observed_orders(h, err);
    println!(
        "{name}: h = {h:?}\n  err = {:?}\n  observed orders = {orders:.3?}",
        err.iter().map(|e| format!("{e:.3e}")).collect::<Vec<_>>()
    );
    for (i, &o) in orders.iter().enumerate() {
        assert!((o - p).abs() < band, "{name}: observed order {o:.3} at h = {} (expected {p})", h[i + 1]);
    }
}

const T_END: f64 = 10.0;

fn oscillator_sweep(method: Method, p: f64, h: &[f64]) {
    let model = Oscillator { omega: 1.0 };
    let exact = model.exact(T_END, 1.0, 0.0);
    let err: Vec<f64> =
        h.iter().map(|&h| fixed_step_error(&model, method, h, T_END, SVector::from([1.0, 0.0]), &exact)).collect();
    check_orders(&format!("{} oscillator", method.name()), p, h, &err);
}

fn exponential_sweep(method: Method, p: f64, h: &[f64]) {
    let model = Exponential { lambda: -1.5 };
    let exact = [(-1.5 * T_END).exp()];
    let err: Vec<f64> =
        h.iter().map(|&h| fixed_step_error(&model, method, h, T_END, SVector::from([1.0]), &exact)).collect();
    // relative error: the solution is 3e-7 at t_end
    let rel: Vec<f64> = err.iter().map(|e| e / exact[0]).collect();
    check_orders(&format!("{} exponential", method.name()), p, h, &rel);
}

fn forced_sweep(method: Method, p: f64, h: &[f64]) {
    let model = ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 };
    let exact = model.exact(T_END, 0.5);
    let err: Vec<f64> =
        h.iter().map(|&h| fixed_step_error(&model, method, h, T_END, SVector::from([0.5, 0.0]), &exact)).collect();
    check_orders(&format!("{} forced", method.name()), p, h, &err);
}

#[test]
fn rk4_is_fourth_order() {
    let h = [0.1, 0.05, 0.025, 0.0125];
    oscillator_sweep(Method::Rk4, 4.0, &h);
    exponential_sweep(Method::Rk4, 4.0, &h);
    forced_sweep(Method::Rk4, 4.0, &h);
}

#[test]
fn dopri5_is_fifth_order() {
    let h = [0.1, 0.05, 0.025, 0.0125];
    oscillator_sweep(Method::Dopri5, 5.0, &h);
    exponential_sweep(Method::Dopri5, 5.0, &h);
    forced_sweep(Method::Dopri5, 5.0, &h);
}

#[test]
fn dop853_is_eighth_order() {
    let h = [0.8, 0.6, 0.45, 0.3];
    oscillator_sweep(Method::Dop853, 8.0, &h);
    exponential_sweep(Method::Dop853, 8.0, &h);
    // ω0 = 2: the same ω0·h range as the unit oscillator
    forced_sweep(Method::Dop853, 8.0, &h.map(|h| h / 2.0));
}

/// Tolerance sweep of an adaptive pair: the controller keeps the local
/// error near tol, so steps grow like tol^(-1/q) and the global error like
/// tol; error against RHS evaluations has slope −p. The band ±0.6 allows
/// for the integer rounding of the step count at loose tolerances.
fn tolerance_sweep(method: Method, p: f64, rtols: &[f64]) {
    let model = ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 };
    let t_end = 20.0;
    let exact = model.exact(t_end, 0.5);
    let mut evals = Vec::new();
    let mut errs = Vec::new();
    for &rtol in rtols {
        let opts = Options::default().rtol(rtol).atol(rtol);
        let sol = solve(&model, method, (0.0, t_end), SVector::from([0.5, 0.0]), &opts).unwrap();
        let (_, x) = sol.last().unwrap();
        let e = (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs());
        evals.push(sol.stats.rhs_evals as f64);
        errs.push(e);
        println!(
            "{} rtol {rtol:.0e}: err {e:.3e}, fevals {}, steps {}, rejected {}",
            method.name(),
            sol.stats.rhs_evals,
            sol.stats.steps,
            sol.stats.rejected
        );
        // Tolerance proportionality: the global error stays within two
        // orders of magnitude of the requested tolerance.
        assert!(e < 100.0 * rtol && e > 1e-3 * rtol, "err {e:e} at rtol {rtol:e}");
    }
    let slope = log_log_slope(&evals, &errs);
    println!("{}: slope of error vs fevals = {slope:.3}", method.name());
    assert!((slope + p).abs() < 0.6, "{}: slope {slope:.3}, expected −{p}", method.name());
}

#[test]
fn dopri5_tolerance_sweep() {
    tolerance_sweep(Method::Dopri5, 5.0, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]);
}

#[test]
fn dop853_tolerance_sweep() {
    tolerance_sweep(Method::Dop853, 8.0, &[1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]);
}

/// `x' = −2t x²`, `x(0) = 1`: `x = 1/(1 + t²)`. Nonlinear and
/// non-autonomous (the Rosenbrock stages use `∂f/∂t`), no Jacobian given
/// (forward differences, as a model without one gets).
struct Rational;

impl Model for Rational {
    type N = nalgebra::Const<1>;
    fn dim(&self) -> nalgebra::Const<1> {
        nalgebra::Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 1>, _mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = -2.0 * t * x[0] * x[0];
    }
}

/// Rodas5P's global error is O(h⁵) on a nonlinear problem. With the
/// Jacobian by forward differences (relative error ~√ε ≈ 1e-8) the method
/// is not exactly Rodas5P, but the defect enters the error at O(1e-8·h)
/// per step, far below the errors measured here (1e-9 … 1e-13).
#[test]
fn rodas5p_is_fifth_order() {
    let h = [0.1, 0.05, 0.025, 0.0125];
    let t_end = 4.0;
    let exact = [1.0 / (1.0 + t_end * t_end)];
    let err: Vec<f64> = h
        .iter()
        .map(|&h| fixed_step_error(&Rational, Method::Rodas5P, h, t_end, SVector::from([1.0]), &exact))
        .collect();
    check_orders("rodas5p rational", 5.0, &h, &err);
    // on the linear problems the observed order is 6 (the errors of a
    // linear constant-coefficient problem cancel one order further along
    // these step sizes): at least 5 is what the method promises
    let model = ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 };
    let exact = model.exact(T_END, 0.5);
    let h = [0.2, 0.1, 0.05, 0.025];
    let err: Vec<f64> = h
        .iter()
        .map(|&h| fixed_step_error(&model, Method::Rodas5P, h, T_END, SVector::from([0.5, 0.0]), &exact))
        .collect();
    let orders = observed_orders(&h, &err);
    println!("rodas5p forced: err {err:?}, orders {orders:.3?}");
    for o in orders {
        assert!(o > 4.7, "rodas5p forced: observed order {o:.3}");
    }
}

/// Rodas5P's dense output is its own interpolant of order 4: from an exact
/// start, one step of size h, the interpolant's error inside the step is
/// O(h⁵) (local order q + 1 = 5), at θ = 1/4, 1/2, 3/4, on the forced
/// oscillator. On the scalar nonlinear problem the observed local order is
/// 6 (5.5, 5.9, 6.0 along the sweep: the h⁵ term of this one-component
/// problem cancels); there the test asserts at least 5.
#[test]
fn rodas5p_dense_output_is_fourth_order() {
    fn local_dense_error<M: Model<N = nalgebra::Const<N>>, const N: usize>(
        model: &M,
        x0: SVector<f64, N>,
        h: f64,
        exact: impl Fn(f64) -> SVector<f64, N>,
    ) -> f64 {
        let opts = Options::default().fixed_step(h).dense_output(true);
        let sol = solve_stiff(model, Method::Rodas5P, (0.0, h), x0, &opts).unwrap();
        assert_eq!(sol.stats.steps, 1);
        [0.25, 0.5, 0.75].iter().map(|&th| (sol.eval(th * h).unwrap() - exact(th * h)).amax()).fold(0.0, f64::max)
    }
    let h = [0.4, 0.2, 0.1, 0.05];
    let err: Vec<f64> = h
        .iter()
        .map(|&h| local_dense_error(&Rational, SVector::from([1.0]), h, |t| SVector::from([1.0 / (1.0 + t * t)])))
        .collect();
    let orders = observed_orders(&h, &err);
    println!("rodas5p dense (rational): err {err:?}, orders {orders:.3?}");
    for o in orders {
        assert!(o > 4.7, "rodas5p dense (rational): observed order {o:.3}");
    }
    let model = ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 };
    let err: Vec<f64> = h
        .iter()
        .map(|&h| local_dense_error(&model, SVector::from([0.5, 0.0]), h, |t| SVector::from(model.exact(t, 0.5))))
        .collect();
    check_orders("rodas5p dense (forced)", 5.0, &h, &err);
}

//! Order of the dense output between steps.
//!
//! One step of size h from the exact solution; the interpolant at an interior
//! point differs from the exact solution by O(h^(q+1)), q the order of the
//! continuous extension: q = 3 for RK4's cubic Hermite, 4 for DP5's quartic,
//! 7 for DOP853. At the step end the error is O(h^(p+1)) (the step itself).

mod common;

use common::observed_orders;
use filippov::{Dop853, Dopri5, Integrator, Mode, Options, Rk4, Scheme, solve};
use filippov_problems::ForcedOscillator;
use nalgebra::{Const, SVector};

const MODEL: ForcedOscillator = ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 };

/// Max over interior fractions of |interpolant − exact| after one step of size h.
fn local_dense_error<S: Scheme<Const<2>>>(h: f64) -> f64 {
    let opts = Options::default().fixed_step(h);
    let mut integ = Integrator::<_, S>::new(MODEL, Mode::smooth(), 0.0, SVector::from([0.5, 0.0]), &opts).unwrap();
    integ.step(h).unwrap();
    let dense = integ.dense();
    [0.1, 0.3, 0.5, 0.7, 0.9]
        .iter()
        .map(|&th| {
            let t = th * h;
            let exact = MODEL.exact(t, 0.5);
            let x = dense.eval(t);
            (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs())
        })
        .fold(0.0, f64::max)
}

fn check<S: Scheme<Const<2>>>(name: &str, q: f64, h: &[f64]) {
    let err: Vec<f64> = h.iter().map(|&h| local_dense_error::<S>(h)).collect();
    let orders = observed_orders(h, &err);
    println!("{name}: h = {h:?}, err = {err:?}, local orders = {orders:.3?} (expected {})", q + 1.0);
    for o in orders {
        assert!((o - (q + 1.0)).abs() < 0.35, "{name}: local dense order {o:.3}, expected {}", q + 1.0);
    }
}

#[test]
fn rk4_dense_is_third_order() {
    check::<Rk4<Const<2>>>("rk4", 3.0, &[0.025, 0.0125, 0.00625, 0.003125]);
}

#[test]
fn dopri5_dense_is_fourth_order() {
    check::<Dopri5<Const<2>>>("dp5", 4.0, &[0.2, 0.1, 0.05, 0.025]);
}

#[test]
fn dop853_dense_is_seventh_order() {
    check::<Dop853<Const<2>>>("dop853", 7.0, &[0.4, 0.2, 0.1, 0.05]);
}

/// Interpolant at the step ends reproduces the step values, and a dense
/// solution evaluated between steps stays within the tolerance of the exact
/// solution (global check of the stored history).
#[test]
fn stored_dense_history_is_accurate_everywhere() {
    for method in [filippov::Method::Dopri5, filippov::Method::Dop853] {
        let opts = Options::default().rtol(1e-10).atol(1e-12).dense_output(true);
        let sol = solve(MODEL, method, (0.0, 10.0), SVector::from([0.5, 0.0]), &opts).unwrap();
        for (t, x) in sol.t.iter().zip(&sol.x) {
            let d = sol.eval(*t).unwrap();
            assert!((d - x).amax() < 1e-14, "{method:?}: end-point mismatch at t = {t}");
        }
        let mut worst: f64 = 0.0;
        for i in 0..=1000 {
            let t = i as f64 * 0.01;
            let exact = MODEL.exact(t, 0.5);
            let x = sol.eval(t).unwrap();
            worst = worst.max((x[0] - exact[0]).abs().max((x[1] - exact[1]).abs()));
        }
        println!("{method:?}: max dense error on [0, 10] = {worst:.3e}");
        // global error ~ tol·(integration length); the interpolant adds less
        assert!(worst < 2e-8, "{method:?}: {worst:e}");
        assert!(sol.eval(10.5).is_none() && sol.eval(-0.1).is_none());
    }
}

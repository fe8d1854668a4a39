//! The Rosenbrock method: its order, a stiff reference problem, and the
//! regularized friction model it exists for.

use crate::common::solve_stiff as solve;
use filippov::{Method, Options, Semantics};
use filippov_problems::{ForcedOscillator, Robertson, RobertsonFd, WorkedModel};
use nalgebra::SVector;

use crate::common::*;

#[test]
fn ros4_is_fourth_order() {
    let model = ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 };
    let exact = model.exact(10.0, 0.5);
    let h = [0.05, 0.025, 0.0125, 0.00625];
    let err: Vec<f64> = h
        .iter()
        .map(|&h| {
            let sol =
                solve(&model, Method::Ros4, (0.0, 10.0), SVector::from([0.5, 0.0]), &Options::default().fixed_step(h))
                    .unwrap();
            let (_, x) = sol.last().unwrap();
            (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs())
        })
        .collect();
    let orders = observed_orders(&h, &err);
    println!("ros4: err {err:?}, orders {orders:?}");
    for o in orders {
        assert!((o - 4.0).abs() < 0.3, "order {o}");
    }
}

#[test]
fn robertson_against_an_explicit_reference() {
    // DOP853 at rtol 1e-10 is the reference (slow, but independent)
    let t_end = 40.0;
    let y0 = SVector::from([1.0, 0.0, 0.0]);
    let reference =
        solve(Robertson, Method::Dop853, (0.0, t_end), y0, &Options::default().rtol(1e-11).atol(1e-14)).unwrap();
    let (_, r) = reference.last().unwrap();
    let sol = solve(Robertson, Method::Ros4, (0.0, t_end), y0, &Options::default().rtol(1e-7).atol(1e-12)).unwrap();
    let (_, y) = sol.last().unwrap();
    println!("reference {r:?} ({} steps), ros4 {y:?}, {:?}", reference.stats.steps, sol.stats);
    for i in 0..3 {
        assert!((y[i] - r[i]).abs() <= 1e-5 * r[i].abs() + 1e-12, "component {i}: {} vs {}", y[i], r[i]);
    }
    // conservation y1 + y2 + y3 = 1 (the method is linear-invariant preserving)
    assert!((y.sum() - 1.0).abs() < 1e-12);
    // the point of a stiff method: far fewer evaluations than the explicit
    // reference, whose steps are bounded by stability, not accuracy
    assert!(
        sol.stats.rhs_evals * 10 < reference.stats.rhs_evals,
        "{} vs {}",
        sol.stats.rhs_evals,
        reference.stats.rhs_evals
    );
    assert!(sol.stats.jacobians > 0 && sol.stats.factorizations >= sol.stats.steps);
}

#[test]
fn a_model_jacobian_replaces_finite_differences() {
    let y0 = SVector::from([1.0, 0.0, 0.0]);
    let opts = Options::default().rtol(1e-7).atol(1e-12);
    let exact_j = solve(Robertson, Method::Ros4, (0.0, 40.0), y0, &opts).unwrap();
    let fd_j = solve(RobertsonFd, Method::Ros4, (0.0, 40.0), y0, &opts).unwrap();
    let (_, a) = exact_j.last().unwrap();
    let (_, b) = fd_j.last().unwrap();
    println!("analytic {:?}\nfd {:?}", exact_j.stats, fd_j.stats);
    assert!((a - b).amax() < 1e-7);
    // finite differences cost n = 3 evaluations per Jacobian; the analytic
    // run saves nearly all of them (step counts differ by a few)
    let saved = fd_j.stats.rhs_evals as f64 - exact_j.stats.rhs_evals as f64;
    let expected = 3.0 * exact_j.stats.jacobians as f64;
    assert!((saved - expected).abs() < 0.05 * expected, "saved {saved}, expected ~{expected}");
}

#[test]
fn regularized_friction_is_cheap_with_the_stiff_method() {
    // tanh(v/ε) with ε = 1e-5: explicit methods need steps ~ε·m/Fc
    let model = WorkedModel::default();
    let opts = Options::default().rtol(1e-6).atol(1e-8).semantics(Semantics::Tanh(1e-5));
    let x0 = SVector::from([0.4, 0.0]);
    let explicit = solve(&model, Method::Dopri5, (0.0, 20.0), x0, &opts).unwrap();
    let stiff = solve(&model, Method::Ros4, (0.0, 20.0), x0, &opts).unwrap();
    println!("dp5 {:?}\nros4 {:?}", explicit.stats, stiff.stats);
    let (_, a) = explicit.last().unwrap();
    let (_, b) = stiff.last().unwrap();
    assert!((a - b).amax() < 1e-3, "{a:?} vs {b:?}");
    assert!(stiff.stats.rhs_evals * 10 < explicit.stats.rhs_evals);
    assert!(stiff.stats.jacobians > 0);
}

/// x' = −x with a finite field and a Jacobian that turns NaN at `t_bad`
/// (the model's own `jacobian`, one entry).
struct NanJacobianFrom {
    t_bad: f64,
}

impl filippov::Model for NanJacobianFrom {
    type N = nalgebra::Const<1>;
    fn dim(&self) -> nalgebra::Const<1> {
        nalgebra::Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _m: &filippov::Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = -x[0];
    }
    fn jacobian(
        &self,
        t: f64,
        _x: &SVector<f64, 1>,
        _m: &filippov::Mode,
        jac: &mut nalgebra::SMatrix<f64, 1, 1>,
    ) -> bool {
        jac[(0, 0)] = if t >= self.t_bad { f64::NAN } else { -1.0 };
        true
    }
}

/// A NaN Jacobian with a finite field is `NonFiniteJacobian` (its entry,
/// the time of the step that formed it, the trajectory up to there), not
/// "the model returned a non-finite derivative"; at t0 and mid-run.
#[test]
fn nan_jacobian_is_a_non_finite_jacobian_not_a_non_finite_derivative() {
    for t_bad in [0.0, 0.3, 0.7] {
        let r = solve(NanJacobianFrom { t_bad }, Method::Ros4, (0.0, 1.0), SVector::from([1.0]), &opts());
        let inc = run_error(r);
        println!("t_bad {t_bad}: {} ({} points)", inc.error, inc.solution.len());
        assert!(
            matches!(inc.error, filippov::RunError::NonFiniteJacobian { t, row: 0, column: 0 } if t >= t_bad && t < t_bad + 0.1),
            "t_bad {t_bad}: {:?}",
            inc.error
        );
        assert_eq!(inc.solution.t.last(), Some(&inc.error.t()), "t_bad {t_bad}");
        assert!(inc.error.to_string().contains("Jacobian"), "{}", inc.error);
    }
}

/// x' = −x on `Dyn(n)`, counting its evaluations.
struct BigDecay {
    n: usize,
    evals: std::sync::atomic::AtomicUsize,
}

impl filippov::Model for BigDecay {
    type N = nalgebra::Dyn;
    fn dim(&self) -> nalgebra::Dyn {
        nalgebra::Dyn(self.n)
    }
    fn rhs(&self, _t: f64, x: &nalgebra::DVector<f64>, _m: &filippov::Mode, dx: &mut nalgebra::DVector<f64>) {
        self.evals.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        dx.copy_from(x);
        dx.neg_mut();
    }
}

/// Ros4's two n×n matrices are checked against `MAX_STORED_VALUES` before
/// they are allocated: `Dyn(200_000)` (2·4e10 numbers; before: the process
/// aborted allocating 320 GB) is a `WorkspaceTooLarge` setup error naming
/// the size, with the model never evaluated; the explicit methods, which
/// store no n×n matrix, still run it.
#[test]
fn ros4_on_a_huge_model_is_a_setup_error_before_allocating() {
    for n in [11_586, 200_000, 3_000_000] {
        let model = BigDecay { n, evals: 0.into() };
        let x0 = nalgebra::DVector::from_element(n, 1.0);
        let e = setup_error(solve(&model, Method::Ros4, (0.0, 1.0), x0, &Options::default()));
        println!("n = {n}: {e}");
        let values = 2.0 * (n as f64).powi(2);
        assert!(
            matches!(e, filippov::SetupError::WorkspaceTooLarge { n: got, values: v, limit, .. }
                if got == n && v == values && limit == filippov::MAX_STORED_VALUES),
            "n = {n}: {e:?}"
        );
        assert_eq!(model.evals.load(std::sync::atomic::Ordering::Relaxed), 0, "n = {n}: the model was evaluated");
    }
    let n = 200_000;
    let model = BigDecay { n, evals: 0.into() };
    let x0 = nalgebra::DVector::from_element(n, 1.0);
    let sol = ok!(solve(&model, Method::Dopri5, (0.0, 0.01), x0, &Options::default()), "dp5");
    assert!((sol.last().unwrap().1[0] - (-0.01f64).exp()).abs() < 1e-6);
}

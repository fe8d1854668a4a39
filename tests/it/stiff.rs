//! The Rosenbrock methods (Ros4, Rodas5P): their order, stiff reference
//! problems (Robertson as SUNDIALS' cvRoberts_dns runs it, a stiff event),
//! and the regularized friction model they exist for.

use crate::common::solve_stiff as solve;
use filippov::{Method, Model, Options, Semantics};
use filippov_problems::{ForcedOscillator, FrictionChain, Robertson, RobertsonFd, WorkedModel};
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
    for method in [Method::Ros4, Method::Rodas5P] {
        let stiff = solve(&model, method, (0.0, 20.0), x0, &opts).unwrap();
        println!("dp5 {:?}\n{method} {:?}", explicit.stats, stiff.stats);
        let (_, a) = explicit.last().unwrap();
        let (_, b) = stiff.last().unwrap();
        assert!((a - b).amax() < 1e-3, "{method}: {a:?} vs {b:?}");
        assert!(stiff.stats.rhs_evals * 10 < explicit.stats.rhs_evals, "{method}");
        assert!(stiff.stats.jacobians > 0);
    }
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
    for (n, method) in
        [(11_586, Method::Ros4), (200_000, Method::Ros4), (3_000_000, Method::Ros4), (11_586, Method::Rodas5P)]
    {
        let model = BigDecay { n, evals: 0.into() };
        let x0 = nalgebra::DVector::from_element(n, 1.0);
        let e = setup_error(solve(&model, method, (0.0, 1.0), x0, &Options::default()));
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

/// Rodas5P through the model's Jacobian: the analytic run saves the n = 3
/// difference quotients of every Jacobian, and both agree to the tolerance.
#[test]
fn rodas5p_uses_the_model_jacobian() {
    let y0 = SVector::from([1.0, 0.0, 0.0]);
    let opts = Options::default().rtol(1e-7).atol(1e-12);
    let exact_j = solve(Robertson, Method::Rodas5P, (0.0, 40.0), y0, &opts).unwrap();
    let fd_j = solve(RobertsonFd, Method::Rodas5P, (0.0, 40.0), y0, &opts).unwrap();
    let (_, a) = exact_j.last().unwrap();
    let (_, b) = fd_j.last().unwrap();
    println!("analytic {:?}\nfd {:?}", exact_j.stats, fd_j.stats);
    assert!((a - b).amax() < 1e-7);
    // at the start f(t0, x0) and the starting-step estimate's one
    // evaluation; per attempt 7 stage evaluations; per accepted step
    // f(t + h, x_new); per Jacobian ∂f/∂t, plus n = 3 by differences (a
    // retried step keeps its Jacobian)
    for (sol, per_jacobian) in [(&exact_j, 1), (&fd_j, 4)] {
        let s = &sol.stats;
        assert_eq!(s.factorizations, s.steps + s.rejected);
        assert_eq!(s.rhs_evals, 2 + 7 * (s.steps + s.rejected) + s.steps + per_jacobian * s.jacobians, "{s:?}");
    }
}

/// Robertson with the two roots of SUNDIALS' `cvRoberts_dns` example,
/// `g1 = y1 − 1e-4` and `g2 = y3 − 0.01` (observers), and the model's
/// Jacobian only if `analytic` (else forward differences, the default).
struct RobertsonRoots {
    guards: filippov::Guards,
    g1: filippov::GuardId,
    g2: filippov::GuardId,
    analytic: bool,
}

impl RobertsonRoots {
    fn new(analytic: bool) -> Self {
        let mut guards = filippov::Guards::new();
        let g1 = guards.add(filippov::Guard::observer("g1").affine(vec![(0, 1.0)]));
        let g2 = guards.add(filippov::Guard::observer("g2").affine(vec![(2, 1.0)]));
        RobertsonRoots { guards, g1, g2, analytic }
    }
}

impl filippov::Model for RobertsonRoots {
    type N = nalgebra::Const<3>;
    fn dim(&self) -> nalgebra::Const<3> {
        nalgebra::Const
    }
    fn rhs(&self, t: f64, y: &SVector<f64, 3>, m: &filippov::Mode, dy: &mut SVector<f64, 3>) {
        Robertson.rhs(t, y, m, dy);
    }
    fn jacobian(&self, t: f64, y: &SVector<f64, 3>, m: &filippov::Mode, j: &mut nalgebra::SMatrix<f64, 3, 3>) -> bool {
        self.analytic && Robertson.jacobian(t, y, m, j)
    }
    fn guards(&self) -> filippov::Guards {
        self.guards.clone()
    }
    fn guard(&self, id: filippov::GuardId, _t: f64, y: &SVector<f64, 3>, _m: &filippov::Mode) -> f64 {
        if id == self.g1 {
            y[0] - 1e-4
        } else if id == self.g2 {
            y[2] - 0.01
        } else {
            f64::NAN
        }
    }
}

/// cvRoberts_dns's tolerances: rtol 1e-4, atol (1e-8, 1e-14, 1e-6).
const ROBERTS_ATOL: [f64; 3] = [1e-8, 1e-14, 1e-6];

/// cvRoberts_dns's output times 0.4·10^k, k = 0 … 11 (up to 4e10).
fn roberts_grid() -> Vec<f64> {
    (0..12).map(|k| 0.4 * 10f64.powi(k)).collect()
}

/// The example's accuracy check (`check_ans`): the WRMS norm of `y − ref`
/// with weights `1/(rtol·|ref_i| + 10·atol_i)`; it passes below 1.
fn check_ans(y: &SVector<f64, 3>, reference: &[f64; 3]) -> f64 {
    let sum: f64 =
        (0..3).map(|i| ((y[i] - reference[i]) / (1e-4 * reference[i].abs() + 10.0 * ROBERTS_ATOL[i])).powi(2)).sum();
    (sum / 3.0).sqrt()
}

fn roberts(model: RobertsonRoots, rtol: f64, atol: Vec<f64>) -> filippov::Solution<nalgebra::Const<3>> {
    let opts = Options::default().rtol(rtol).atol(atol).grid(roberts_grid()).max_steps(1_000_000);
    solve(model, Method::Rodas5P, (0.0, 4e10), SVector::from([1.0, 0.0, 0.0]), &opts).unwrap()
}

/// Robertson as SUNDIALS' `cvRoberts_dns` runs it (its tolerances, its
/// output times, its roots), with Rodas5P and the default finite-difference
/// Jacobian:
///
/// - the example's accuracy check against its own reference at t = 4e10
///   (`5.2083495894337328e-08, 2.0833399429795671e-13,
///   9.9999994791629776e-01`, computed by SUNDIALS at rtol 1e-8) passes
///   (< 1; CVODE 0.38, Ros4 1.36); with the model's Jacobian as well;
/// - the same check passes at every output time against a tight reference
///   (Rodas5P at rtol 1e-12, atol 1e-8 of the example's): the dense output
///   of the stiff component y2 is right between steps (Ros4's cubic
///   Hermite is up to 2e7 times off there);
/// - both roots are located closer to the truth than CVODE's, as the
///   example's output prints them (`2.6391e-01` for g2, `2.0790e+07` for
///   g1; the truth from the tight reference: 0.26401907818763 and
///   2.0795496883e7, so CVODE is 4.1e-4 and 2.6e-4 off, relative, ± the
///   half unit of the printed 5th digit, 1.9e-5 and 2.4e-5). The tight
///   reference itself is converged: its root times agree with a run at
///   rtol 1e-11 to 1e-8 (relative), and its state at 4e10 with SUNDIALS'
///   reference to 1e-5 (relative; SUNDIALS' was computed at rtol 1e-8).
#[test]
fn rodas5p_passes_cvroberts_dns() {
    // digit for digit as in cvRoberts_dns.c (17 digits, past f64's)
    #[allow(clippy::excessive_precision)]
    let sundials = [5.2083495894337328e-08, 2.0833399429795671e-13, 9.9999994791629776e-01];
    let tight_atol: Vec<f64> = ROBERTS_ATOL.iter().map(|a| a * 1e-12).collect();
    let tight = roberts(RobertsonRoots::new(true), 1e-12, tight_atol.clone());
    let check = roberts(RobertsonRoots::new(true), 1e-11, tight_atol.iter().map(|a| a * 10.0).collect());
    // by name: a guard handle belongs to its own model's list
    let root = |sol: &filippov::Solution<nalgebra::Const<3>>, name: &str| {
        let times: Vec<f64> =
            sol.events.iter().filter(|e| sol.guard_name(e.guard) == Some(name)).map(|e| e.t).collect();
        assert_eq!(times.len(), 1, "{name}: {times:?}");
        times[0]
    };
    let (g1, g2) = ("g1", "g2");
    let (t1, t2) = (root(&tight, g1), root(&tight, g2));
    println!("tight reference: g1 at {t1:.15e}, g2 at {t2:.15e}, {:?}", tight.stats);
    assert!(((root(&check, g1) - t1) / t1).abs() < 1e-8 && ((root(&check, g2) - t2) / t2).abs() < 1e-8);
    let (_, y_tight) = tight.last().unwrap();
    for i in 0..3 {
        assert!(((y_tight[i] - sundials[i]) / sundials[i]).abs() < 1e-5, "component {i}: {y_tight:?}");
    }
    // CVODE's root times as printed in cvRoberts_dns.out, and their
    // distance from the truth less the printed value's rounding
    let cvode_err = |printed: f64, truth: f64, half_unit: f64| ((printed - truth).abs() - half_unit) / truth;
    let (cvode1, cvode2) = (cvode_err(2.0790e7, t1, 500.0), cvode_err(2.6391e-1, t2, 5e-6));
    for analytic in [false, true] {
        let sol = roberts(RobertsonRoots::new(analytic), 1e-4, ROBERTS_ATOL.to_vec());
        let (t, y) = sol.last().unwrap();
        assert_eq!(t, 4e10);
        let err = check_ans(y, &sundials);
        let e1 = ((root(&sol, g1) - t1) / t1).abs();
        let e2 = ((root(&sol, g2) - t2) / t2).abs();
        println!(
            "analytic {analytic}: check_ans {err:.3}, g1 {e1:.2e} (CVODE {cvode1:.2e}), g2 {e2:.2e} (CVODE {cvode2:.2e}), {:?}",
            sol.stats
        );
        assert!(err < 1.0, "check_ans {err}");
        assert!(e1 < cvode1 && e2 < cvode2, "g1 {e1:e} (CVODE {cvode1:e}), g2 {e2:e} (CVODE {cvode2:e})");
        // every output time (the grid: dense output between steps)
        assert_eq!(sol.t, roberts_grid());
        for (k, y) in sol.x.iter().enumerate() {
            let r = &tight.x[k];
            let e = check_ans(y, &[r[0], r[1], r[2]]);
            assert!(e < 1.0, "t = {}: {e} ({y:?} vs {r:?})", sol.t[k]);
        }
    }
}

/// `x' = λ(x − cos t) − sin t` (Prothero–Robinson, λ = −1e4): from x(0) = 2
/// the solution is `cos t + e^{λt}`, a stiff transient onto `cos t`; the
/// observer `x = 1/2` is crossed once, at π/3 (the transient is e^{−1e4}
/// there, zero in floating point).
struct ProtheroRobinson {
    guards: filippov::Guards,
}

impl filippov::Model for ProtheroRobinson {
    type N = nalgebra::Const<1>;
    fn dim(&self) -> nalgebra::Const<1> {
        nalgebra::Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 1>, _m: &filippov::Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = -1e4 * (x[0] - t.cos()) - t.sin();
    }
    fn guards(&self) -> filippov::Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: filippov::GuardId, _t: f64, x: &SVector<f64, 1>, _m: &filippov::Mode) -> f64 {
        x[0] - 0.5
    }
}

/// Events on Rodas5P's dense output of a stiff problem: the crossing of
/// the Prothero–Robinson solution with 1/2 is located on the interpolant
/// (it is 1/2 there to rounding), and the located time is as far from π/3
/// as the interpolant is from the true solution over the step that holds
/// it, divided by the slope |x'| = sin(π/3) (first order; 1.5× for the
/// sampled maximum and the curvature), at every tolerance.
#[test]
fn rodas5p_locates_events_on_its_dense_output_of_a_stiff_problem() {
    let mut guards = filippov::Guards::new();
    guards.add(filippov::Guard::observer("half").affine(vec![(0, 1.0)]));
    let model = ProtheroRobinson { guards };
    let exact = |t: f64| t.cos() + 2.0 * (-1e4 * t).exp() - (-1e4 * t).exp();
    let third = std::f64::consts::FRAC_PI_3;
    for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
        let opts = Options::default().rtol(rtol).atol(rtol).dense_output(true);
        let sol = solve(&model, Method::Rodas5P, (0.0, 2.0), SVector::from([2.0]), &opts).unwrap();
        assert_eq!(sol.events.len(), 1, "rtol {rtol:e}: {:?}", sol.events);
        let te = sol.events[0].t;
        let at = sol.eval(te).unwrap()[0];
        // the step holding the event: the output points are the step ends
        let k = sol.t.iter().position(|&t| t >= te).unwrap();
        let (ta, tb) = (sol.t[k - 1], sol.t[k]);
        let dense_err = (0..=200)
            .map(|j| ta + (tb - ta) * f64::from(j) / 200.0)
            .map(|t| (sol.eval(t).unwrap()[0] - exact(t)).abs());
        let dense_err = dense_err.fold(0.0, f64::max);
        let bound = 1.5 * dense_err / third.sin() + 4.0 * f64::EPSILON;
        println!(
            "rtol {rtol:.0e}: event − π/3 = {:.3e}, bound {bound:.3e} (interpolant error {dense_err:.3e} on [{ta}, {tb}]), {} steps",
            te - third,
            sol.stats.steps
        );
        assert!((at - 0.5).abs() < 1e-14, "rtol {rtol:e}: x(t_event) = {at}");
        assert!((te - third).abs() <= bound, "rtol {rtol:e}: {te} vs π/3, bound {bound:e}");
    }
}

/// The lesson exact (`WorkedModel`, friction on `slip = x'`, sliding
/// phases entered and left every ~2 s) with both Rosenbrock methods.
/// Rodas5P's interpolant does not start a step with the field's slope (its
/// slope at θ = 0 is `Δ + k_1`, not `h·f(t0, x0)`), so its tangential
/// departures from the surface — the lesson's breakaways, where the slip
/// field's rate is 0 — read as an immediate crossing back (`Chattering` at
/// t ≈ 2.9757 at every rtol; the run was refused before the engine read a
/// guard leaving its surface with the field's slope). Now: the reference's
/// 12 events (DOP853 at rtol 1e-13), of the same kinds and sides, at times
/// within 10·rtol (rtol 1e-4 … 1e-12), the end state within 10·rtol, and `v` exactly 0 at
/// every output point inside a sliding phase (the sliding field's `v' = 0`
/// exactly, and both methods' stages keep it: the Jacobian's `v` row is 0).
/// Tolerance: an event time's error is the state's error over the guard's
/// or multiplier's rate (O(1) on the lesson), and the state's error stays
/// below rtol here (measured: DP5 0.27, Ros4 0.53, Rodas5P 0.18 rtol at
/// most over 1e-4 … 1e-12, docs/benchmarks.md): 10·rtol leaves 19×.
#[test]
fn rosenbrock_methods_run_the_lesson_exactly() {
    let model = WorkedModel::default();
    let x0 = SVector::from([0.4, 0.0]);
    let reference =
        solve(&model, Method::Dop853, (0.0, 20.0), x0, &Options::default().rtol(1e-13).atol(1e-15)).unwrap();
    assert_eq!(reference.events.len(), 12);
    // (DP5 beside them: the table of docs/benchmarks.md, "Stiff reference")
    for method in [Method::Dopri5, Method::Ros4, Method::Rodas5P] {
        for rtol in [1e-4, 1e-6, 1e-8, 1e-10, 1e-12] {
            let opts = Options::default().rtol(rtol).atol(rtol * 1e-2);
            let sol = ok!(solve(&model, method, (0.0, 20.0), x0, &opts), (method, rtol));
            let what = format!("{method:?} rtol {rtol:e}");
            assert_eq!(sol.events.len(), reference.events.len(), "{what}: {:?}", evs(&sol.events));
            let mut worst: f64 = 0.0;
            for (e, r) in sol.events.iter().zip(&reference.events) {
                assert_eq!(
                    (e.guard, e.kind, e.side_before, e.side_after),
                    (r.guard, r.kind, r.side_before, r.side_after),
                    "{what}"
                );
                worst = worst.max((e.t - r.t).abs());
            }
            assert!(worst <= 10.0 * rtol, "{what}: event times off by {worst:e}");
            let end = (sol.last().unwrap().1 - reference.last().unwrap().1).amax();
            assert!(end <= 10.0 * rtol, "{what}: x(20) off by {end:e}");
            for pair in sol.events.chunks(2) {
                let (begin, stop) = (pair[0].t, pair[1].t);
                assert!(pair[0].kind.begins_sliding(), "{what}: {:?}", pair[0]);
                for (t, x) in sol.t.iter().zip(&sol.x) {
                    if *t > begin && *t < stop {
                        assert_eq!(x[1], 0.0, "{what}: v = {} at {t} while sliding", x[1]);
                    }
                }
            }
            println!(
                "{what}: {} RHS, {} steps ({} rejected), {} events, event times within {worst:.2e}, x(20) within {end:.2e}",
                sol.stats.rhs_evals,
                sol.stats.steps,
                sol.stats.rejected,
                sol.events.len()
            );
        }
    }
    // regularized, Rodas5P still runs the model against DOP853 on the same
    // regularized field (rtol 1e-8 over 20 s of a field with Lipschitz
    // constant ~1/vs = 50 near v = 0: the global error stays within 1e-5;
    // measured 4.5e-9 at t = 20 in docs/benchmarks.md)
    let reg = Options::default().rtol(1e-8).atol(1e-10).semantics(Semantics::Tanh(0.02));
    let reference = solve(&model, Method::Dop853, (0.0, 20.0), x0, &reg.clone().rtol(1e-12).atol(1e-14)).unwrap();
    let sol = solve(&model, Method::Rodas5P, (0.0, 20.0), x0, &reg).unwrap();
    let ((_, a), (_, b)) = (sol.last().unwrap(), reference.last().unwrap());
    assert!((a - b).amax() < 1e-5, "{a:?} vs {b:?}");
}

/// The sliding-mode controller `x1' = x2`, `x2' = −k sgn(x2 + c x1)` from
/// `(x10, 0)` (k = c = 1, x10 = 0.5): it reaches `s = x2 + c x1 = 0` at
/// `t_r = (−k + √(k² + 2c²k·x10))/(ck) = √2 − 1` (the quadratic motion
/// `x1 = x10 − k t²/2`, `x2 = −k t`), where both sides attract
/// (`c²|x1| = 0.414 < k`), and slides for good: `x1 = x1(t_r)·e^{−c(t −
/// t_r)}`, `x2 = −c x1`. One event (`slide_begin` at t_r), none after; on
/// the surface to rounding at every output point after it; `t_r` within
/// 10·rtol and x(5) within 10·rtol (state errors below rtol, measured up
/// to 0.09 rtol for Ros4; the event time's error is the state's over
/// `|s'| ≥ 1`).
#[test]
fn rosenbrock_methods_reach_and_slide_on_the_sliding_mode_surface() {
    let model = filippov_problems::SlidingModeController::new(1.0, 1.0);
    let x10 = 0.5;
    let tr = model.reaching_time(x10);
    assert!((tr - (2f64.sqrt() - 1.0)).abs() < 1e-15);
    let x1r = x10 - tr * tr / 2.0;
    for method in [Method::Ros4, Method::Rodas5P] {
        for rtol in [1e-6, 1e-8, 1e-10] {
            let opts = Options::default().rtol(rtol).atol(rtol * 1e-2);
            let sol = ok!(solve(&model, method, (0.0, 5.0), SVector::from([x10, 0.0]), &opts), (method, rtol));
            let what = format!("{method:?} rtol {rtol:e}");
            let ev = evs(&sol.events);
            assert_eq!(ev.len(), 1, "{what}: {ev:?}");
            assert_eq!(ev[0].2, filippov::EventKind::SlideBegin, "{what}: {ev:?}");
            assert!((ev[0].0 - tr).abs() <= 10.0 * rtol, "{what}: reached at {} vs {tr}", ev[0].0);
            let (t, x) = sol.last().unwrap();
            let x1 = x1r * (-(t - tr)).exp();
            assert!((x[0] - x1).abs() <= 10.0 * rtol && (x[1] + x1).abs() <= 10.0 * rtol, "{what}: {x:?} vs {x1}");
            for (t, x) in sol.t.iter().zip(&sol.x) {
                if *t > ev[0].0 {
                    let s = x[1] + x[0];
                    // (rounding of the motion's size, x1(t_r))
                    assert!(s.abs() <= 8.0 * f64::EPSILON * x1r, "{what}: s = {s:e} at {t}");
                }
            }
        }
    }
}

/// A linear field `x' = A x` with `A` banded `(ml, mu)` (random entries in
/// its band), its Jacobian given (`jacobian_fn`, every entry written) and,
/// if `declared`, a band declared for it (`jacobian_bandwidth`).
fn banded_linear(
    a: std::sync::Arc<nalgebra::DMatrix<f64>>,
    (ml, mu): (usize, usize),
    declared: Option<(usize, usize)>,
) -> filippov::DynModel<'static, nalgebra::Dyn> {
    let n = a.nrows();
    let (ar, aj) = (a.clone(), a);
    let model = filippov::ModelFn::dynamic(n, move |_t, x: &nalgebra::DVector<f64>, _m, dx| {
        // row i reads its band only
        for i in 0..n {
            dx[i] = (i.saturating_sub(ml)..(i + mu + 1).min(n)).map(|j| ar[(i, j)] * x[j]).sum();
        }
    })
    .jacobian_fn(move |_t, _x, _m, jac| jac.copy_from(&*aj));
    match declared {
        Some((l, u)) => filippov::DynModel::new(model.jacobian_bandwidth(l, u)),
        None => filippov::DynModel::new(model),
    }
}

proptest::proptest! {
    #![proptest_config(crate::properties::config(64))]

    /// The banded LU against the dense LU on random banded matrices: one
    /// Ros4 step of `x' = A x` (`h = 10`, so `G = I/(hγ) − A` with
    /// `1/(hγ) ≈ 0.17` against entries up to 1: the pivots are mostly off
    /// the diagonal, every row swap and fill-in path is taken) with the
    /// model's `A` factored as a band and densely. The two are equal bit for
    /// bit, which is the tolerance the construction gives: the band LU
    /// (`dgbtf2`) does, on every entry inside the band, the same
    /// floating-point operations in the same order as the dense LU, with
    /// the same pivots (equal candidates resolved alike), and the dense
    /// one's other operations subtract `l·0` from zeros, which changes no
    /// value; the solves likewise (row swaps interleaved with the
    /// multipliers instead of applied first: the same products subtracted
    /// in the same order). A rounding-level tolerance (`n·ε·κ(G)`) would
    /// hide a wrong fill-in entry whose effect is small; equality does not.
    /// A declared band narrower than the model's Jacobian (which has
    /// nonzeros outside it) is not used: that run is the dense one too.
    #[test]
    fn banded_lu_solves_as_the_dense_lu(
        n in 1usize..40,
        ml in 0usize..5,
        mu in 0usize..5,
        entries in proptest::collection::vec(-1.0f64..1.0, 40 * 40),
        x0 in proptest::collection::vec(-1.0f64..1.0, 40),
    ) {
        let mut a = nalgebra::DMatrix::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(ml)..(i + mu + 1).min(n) {
                a[(i, j)] = entries[i * 40 + j];
            }
        }
        let a = std::sync::Arc::new(a);
        let x0 = nalgebra::DVector::from_column_slice(&x0[..n]);
        let opts = Options::default().fixed_step(10.0);
        let step = |declared| {
            filippov::solve_stiff(banded_linear(a.clone(), (ml, mu), declared), Method::Ros4, (0.0, 10.0), x0.clone(), &opts)
        };
        // a singular G (measure zero, but the draw is finite) fails both
        let dense = step(None);
        proptest::prop_assume!(dense.is_ok());
        let dense = dense.unwrap();
        let banded = step(Some((ml, mu))).unwrap();
        let (_, xd) = dense.last().unwrap();
        let (_, xb) = banded.last().unwrap();
        proptest::prop_assert_eq!(xb, xd, "n {} band ({}, {})", n, ml, mu);
        proptest::prop_assert_eq!(banded.stats.factorizations, 1);
        let off_diagonal = (0..n).any(|i| (0..n).any(|j| i != j && a[(i, j)] != 0.0));
        if off_diagonal {
            let narrow = step(Some((0, 0))).unwrap();
            proptest::prop_assert_eq!(narrow.last().unwrap().1, xd, "a too narrow band must not be used");
        }
    }
}

/// The regularized chain: `FrictionChain` under `Tanh(ε)` with the spread
/// start of the chain studies.
fn tanh_chain(n: usize) -> (FrictionChain, nalgebra::DVector<f64>, Options) {
    let chain = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.05);
    let opts = Options::default().rtol(1e-6).atol(1e-8).semantics(Semantics::Tanh(1e-4)).uniform_grid(0.0, 0.5, 0.01);
    (chain, x0, opts)
}

/// The chain's declared band (3, 1) is its regularized field's: the dense
/// forward-difference Jacobian of the field as the run evaluates it (each
/// surface's `sgn` read as `tanh((v_i − vb)/ε)` at the perturbed state) is
/// exactly zero outside the band at several states (a difference quotient
/// of a row that does not read the column is `0/δ`: exact), and the band's
/// outermost diagonals are attained (row 2i + 1 reads x_{i−1}: lower 3;
/// row 2i reads v_i: upper 1), so the band is not wider than it must be.
#[test]
fn the_chain_band_holds_for_its_regularized_field() {
    let n = 12;
    let (chain, x0, _) = tanh_chain(n);
    assert_eq!(chain.jacobian_bandwidth(), Some((3, 1)));
    assert_eq!(chain.clone().without_band().jacobian_bandwidth(), None);
    let guards = chain.guards();
    let eps = 1e-4;
    let field = |x: &nalgebra::DVector<f64>| {
        let sgn = (0..n).map(|i| ((x[2 * i + 1] - chain.vb) / eps).tanh()).collect();
        let mode = filippov::Mode::for_guards(&guards, sgn).with_semantics(Semantics::Tanh(eps));
        let mut dx = nalgebra::DVector::zeros(2 * n);
        chain.rhs(0.0, x, &mode, &mut dx);
        dx
    };
    for (k, scale) in [0.0, 1e-5, 3e-4, 0.05].into_iter().enumerate() {
        // velocities at, inside and outside the tanh layer
        let x: nalgebra::DVector<f64> =
            x0.map_with_location(|i, _, v| if i % 2 == 1 { chain.vb + scale * ((i + k) as f64).sin() } else { v });
        let f0 = field(&x);
        let mut attained = (false, false);
        for j in 0..2 * n {
            let mut y = x.clone();
            let delta = (f64::EPSILON * x[j].abs().max(1e-5)).sqrt();
            y[j] += delta;
            let fj = field(&y);
            for i in 0..2 * n {
                let d = (fj[i] - f0[i]) / delta;
                if j + 3 < i || i + 1 < j {
                    assert_eq!(d, 0.0, "J[{i}, {j}] = {d} outside the band (scale {scale})");
                }
                attained.0 |= i == j + 3 && d != 0.0;
                attained.1 |= j == i + 1 && d != 0.0;
            }
        }
        assert_eq!(attained, (true, true), "scale {scale}");
    }
}

/// The banded chain run is the dense run: with its band, Ros4 and Rodas5P
/// form the Jacobian by colored differences and factor it as a band, and
/// take the same steps, rejections, Jacobians and LUs as the same chain
/// without its band, with every output state equal bit for bit. Exact
/// equality is what the construction gives (so no tolerance, which would
/// let a wrong entry through): each colored quotient is the dense one (row
/// i of the field at the colored perturbation reads the same numbers as at
/// the single-column one, since the band holds: the test above), and the
/// band LU is the dense LU on those entries (`banded_lu_solves_as_the_dense_lu`).
/// Only the evaluations differ: `2n` differences per Jacobian against
/// `ml + mu + 1 = 5`, each Jacobian also one for `∂f/∂t`; the whole count
/// is asserted from the method's evaluation pattern.
#[test]
fn the_banded_chain_is_the_dense_chain_with_five_evaluations_per_jacobian() {
    let n = 30;
    let (chain, x0, opts) = tanh_chain(n);
    for (method, per_attempt) in [(Method::Ros4, 2), (Method::Rodas5P, 7)] {
        let banded = solve(&chain, method, (0.0, 0.5), x0.clone(), &opts).unwrap();
        let dense = solve(chain.clone().without_band(), method, (0.0, 0.5), x0.clone(), &opts).unwrap();
        let (b, d) = (&banded.stats, &dense.stats);
        println!("{method}: banded {b:?}\n{method}: dense {d:?}");
        assert_eq!(
            (b.steps, b.rejected, b.jacobians, b.factorizations),
            (d.steps, d.rejected, d.jacobians, d.factorizations)
        );
        assert!(b.rejected > 0 && b.jacobians > 10, "{method}: the run must exercise the stiff path");
        assert_eq!(banded.t, dense.t);
        for (k, (xb, xd)) in banded.x.iter().zip(&dense.x).enumerate() {
            assert_eq!(xb, xd, "{method}: t = {}", banded.t[k]);
        }
        // f(t0, x0) and the starting step's estimate; per attempt the
        // stages; per accepted step f(t + h, x_new); per Jacobian ∂f/∂t and
        // the differences (a retry from the same point keeps its Jacobian);
        // and the engine's own (`event_evals`: the start's mode decision),
        // the same in both
        assert_eq!(b.event_evals, d.event_evals, "{method}");
        let count = |s: &filippov::Stats, per_jacobian: usize| {
            2 + per_attempt * (s.steps + s.rejected) + s.steps + (per_jacobian + 1) * s.jacobians + s.event_evals
        };
        assert_eq!(b.rhs_evals, count(b, 3 + 1 + 1), "{method}");
        assert_eq!(d.rhs_evals, count(d, 2 * n), "{method}");
    }
}

/// Under the exact semantics the band is the frozen-mode field's: Ros4 on
/// a stick–slip chain uses it between events while no block is stuck, and
/// forms the Jacobian densely while one is (a constrained mode: the
/// sliding field is not the model's). Either way the run is the one
/// without the band, event for event and state for state, bit for bit
/// (the band path computes the dense path's numbers, see above), with
/// fewer evaluations when any Jacobian was banded.
#[test]
fn an_exact_chain_with_its_band_is_the_chain_without() {
    let n = 8;
    let chain = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.05);
    let opts = Options::default().rtol(1e-6).atol(1e-8).uniform_grid(0.0, 10.0, 0.1);
    let banded = solve(&chain, Method::Ros4, (0.0, 10.0), x0.clone(), &opts).unwrap();
    let dense = solve(chain.clone().without_band(), Method::Ros4, (0.0, 10.0), x0, &opts).unwrap();
    let (b, d) = (&banded.stats, &dense.stats);
    println!("banded {b:?}\ndense {d:?}");
    assert!(banded.events.len() > 10, "the chain must stick and slip: {} events", banded.events.len());
    assert_eq!(banded.events.len(), dense.events.len());
    for (eb, ed) in banded.events.iter().zip(&dense.events) {
        assert_eq!((eb.t, eb.guard, eb.kind), (ed.t, ed.guard, ed.kind));
    }
    assert_eq!((b.steps, b.rejected, b.jacobians), (d.steps, d.rejected, d.jacobians));
    assert_eq!(banded.x, dense.x);
    assert!(b.rhs_evals < d.rhs_evals, "some Jacobians must have been banded");
}

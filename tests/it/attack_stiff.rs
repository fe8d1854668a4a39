//! A hostile outside tester's attacks on issue 18's second batch: Rodas5P
//! on exact surfaces (the start-slope correction of a guard departing from
//! its surface), banded Jacobians (`Model::jacobian_bandwidth`: colored
//! differences, the banded LU, the fallback of an analytic Jacobian with
//! entries outside the band) and the engine's method behind a trait
//! object (`Stepper`: solve, `Run` stepping and `sweep` must agree bit for
//! bit). Expected answers are closed forms or an independent method (DOP853
//! at tight tolerance), never a number the code printed. A test marked
//! `#[ignore = "defect: ..."]` fails on the engine as it is: it is the
//! reproduction of that defect.

use filippov::nalgebra::{DMatrix, DVector};
use filippov::{Advance, EventKind, Guard, Method, ModelFn, Options, SolveError, SolveResult};
use filippov_problems::{BouncingBall, CoulombOscillator, FrictionChain};
use nalgebra::{Dim, SVector};

use crate::common::{Closure, ClosureExt, evs, solve, solve_stiff};

/// Every method, RK4 with a fixed step (it has no error estimate).
const ALL: [Method; 5] = [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4, Method::Rodas5P];

fn opts_for(method: Method, rtol: f64) -> Options {
    let o = Options::default().rtol(rtol).atol(rtol * 1e-2);
    if method == Method::Rk4 { o.fixed_step(1e-3) } else { o }
}

/// Two results are the same run, bit for bit: times, states, events (times,
/// guards, kinds, states) and the terminal event; or the same error.
fn assert_same_run<N: Dim>(a: &SolveResult<N>, b: &SolveResult<N>, what: &str)
where
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    match (a, b) {
        (Ok(a), Ok(b)) => {
            assert_eq!(a.t.len(), b.t.len(), "{what}: point counts");
            for (k, (ta, tb)) in a.t.iter().zip(&b.t).enumerate() {
                assert_eq!(ta.to_bits(), tb.to_bits(), "{what}: t[{k}] {ta} vs {tb}");
            }
            for (k, (xa, xb)) in a.x.iter().zip(&b.x).enumerate() {
                for (i, (p, q)) in xa.iter().zip(xb.iter()).enumerate() {
                    assert_eq!(p.to_bits(), q.to_bits(), "{what}: x[{k}][{i}] {p} vs {q} at t {}", a.t[k]);
                }
            }
            assert_eq!(a.events.len(), b.events.len(), "{what}: event counts");
            for (ea, eb) in a.events.iter().zip(&b.events) {
                assert_eq!(ea.t.to_bits(), eb.t.to_bits(), "{what}: event {ea:?} vs {eb:?}");
                assert_eq!((ea.guard, ea.kind), (eb.guard, eb.kind), "{what}");
                let same = ea.x.iter().zip(&eb.x).all(|(p, q)| p.to_bits() == q.to_bits());
                assert!(same, "{what}: event states {:?} vs {:?}", ea.x, eb.x);
            }
            assert_eq!(a.terminated.map(|(t, g)| (t.to_bits(), g)), b.terminated.map(|(t, g)| (t.to_bits(), g)));
        }
        (Err(SolveError::Run(a)), Err(SolveError::Run(b))) => {
            assert_eq!(format!("{}", a.error), format!("{}", b.error), "{what}");
        }
        (Err(SolveError::Setup(a)), Err(SolveError::Setup(b))) => assert_eq!(format!("{a}"), format!("{b}"), "{what}"),
        _ => panic!("{what}: one run finished and the other did not"),
    }
}

/// A stiff linear system `x' = A x + b(t)` on `Dyn(n)` with the given
/// matrix, optionally with a declared band and/or its analytic Jacobian.
fn linear(a: DMatrix<f64>) -> impl Fn(f64, &DVector<f64>, &filippov::Mode, &mut DVector<f64>) + Send + Sync + Clone {
    move |t, x, _m, dx| {
        dx.gemv(1.0, &a, x, 0.0);
        dx[0] += t.cos();
    }
}

/// A tridiagonal stiff matrix (−2, 1 off the diagonal, scaled by 1000):
/// band (1, 1).
fn tridiagonal(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            -2000.0
        } else if i.abs_diff(j) == 1 {
            1000.0
        } else {
            0.0
        }
    })
}

/// A full lower-triangular stiff matrix: band (n − 1, 0), no upper band.
fn lower_triangular(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            -(10.0f64).powi(i as i32 + 1)
        } else if j < i {
            0.5 + (i + j) as f64
        } else {
            0.0
        }
    })
}

/// Bandwidths at or past the state, up to `usize::MAX` (no overflow in
/// `ml + mu + 1`, no panic), are clipped to the state: the run is the
/// undeclared (dense) run bit for bit — with the band as wide as the state,
/// the colored differences perturb one column per evaluation, the dense
/// ones' quotients — for both stiff methods, forward and backward, on a
/// tridiagonal and on a lower-triangular system. (Held.)
#[test]
fn huge_bandwidths_are_clipped_and_change_nothing() {
    let m = usize::MAX;
    let cases = [
        ("tridiagonal", tridiagonal(6), vec![(m, m), (m, 1), (1, m), (6, 6), (5, 5), (m - 1, m - 1)]),
        ("lower", lower_triangular(5), vec![(m, m), (m, 0), (5, 5), (4, 4), (4, m)]),
    ];
    for (name, a, bands) in cases {
        let n = a.nrows();
        let x0 = DVector::from_fn(n, |i, _| 1.0 / (i + 1) as f64);
        let dense = ModelFn::dynamic(n, linear(a.clone()));
        for (ml, mu) in bands {
            let banded = ModelFn::dynamic(n, linear(a.clone())).jacobian_bandwidth(ml, mu);
            for method in [Method::Ros4, Method::Rodas5P] {
                for span in [(0.0, 2.0), (2e-3, 0.0)] {
                    let o = Options::default().rtol(1e-8).atol(1e-10);
                    let d = solve_stiff(&dense, method, span, x0.clone(), &o);
                    let b = solve_stiff(&banded, method, span, x0.clone(), &o);
                    // both must finish (backward over 2e-3 the stiff modes grow
                    // by e^{4000·2e-3} ≈ 3e3: still a finished run)
                    assert!(d.is_ok(), "{name} {method:?} {span:?}");
                    assert_same_run(&d, &b, &format!("{name} band ({ml}, {mu}) {method:?} {span:?}"));
                }
            }
        }
    }
}

/// The exact band (and the lower-triangular system's asymmetric `(n − 1, 0)`)
/// with finite differences: each colored quotient is the dense one bit for
/// bit (every row reads only its band) and the band LU is the dense LU bit
/// for bit (its proptest), so the run is the dense run bit for bit, with
/// fewer evaluations per Jacobian: `ml + mu + 1` instead of `n`. (Held.)
#[test]
fn the_true_band_with_differences_is_the_dense_run_with_fewer_evaluations() {
    for (a, (ml, mu)) in [(tridiagonal(12), (1, 1)), (lower_triangular(6), (5, 0)), (tridiagonal(9), (2, 3))] {
        let n = a.nrows();
        let x0 = DVector::from_fn(n, |i, _| (i as f64 * 0.7).sin());
        let dense = ModelFn::dynamic(n, linear(a.clone()));
        let banded = ModelFn::dynamic(n, linear(a.clone())).jacobian_bandwidth(ml, mu);
        for method in [Method::Ros4, Method::Rodas5P] {
            let o = Options::default().rtol(1e-7).atol(1e-9);
            let d = solve_stiff(&dense, method, (0.0, 3.0), x0.clone(), &o);
            let b = solve_stiff(&banded, method, (0.0, 3.0), x0.clone(), &o);
            let (ds, bs) = (d.as_ref().unwrap().stats, b.as_ref().unwrap().stats);
            // same steps and Jacobians; per Jacobian n − (ml + mu + 1) fewer
            // evaluations (with the band clipped to n)
            assert_eq!((ds.steps, ds.rejected, ds.jacobians), (bs.steps, bs.rejected, bs.jacobians));
            let w = (ml + mu + 1).min(n);
            assert_eq!(ds.rhs_evals - bs.rhs_evals, (n - w) * ds.jacobians, "{method:?} ({ml}, {mu})");
            assert_same_run(&d, &b, &format!("band ({ml}, {mu}) {method:?}"));
        }
    }
}

/// `(0, 0)` on a diagonal (decoupled) system: one colored evaluation per
/// Jacobian perturbing every component at once. The run is the dense run
/// bit for bit. And a one-component state with any band. (Held.)
#[test]
fn zero_band_on_a_diagonal_system_and_one_component_states() {
    let n = 7;
    let a = DMatrix::from_fn(n, n, |i, j| if i == j { -(3.0f64).powi(i as i32 + 1) } else { 0.0 });
    let x0 = DVector::from_element(n, 1.0);
    let dense = ModelFn::dynamic(n, linear(a.clone()));
    let banded = ModelFn::dynamic(n, linear(a.clone())).jacobian_bandwidth(0, 0);
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default().rtol(1e-9).atol(1e-11);
        let d = solve_stiff(&dense, method, (0.0, 2.0), x0.clone(), &o);
        let b = solve_stiff(&banded, method, (0.0, 2.0), x0.clone(), &o);
        assert_same_run(&d, &b, &format!("(0, 0) {method:?}"));
    }
    let one = |ml, mu| {
        ModelFn::dynamic(1, |_t, x: &DVector<f64>, _m, dx: &mut DVector<f64>| dx[0] = -1e4 * (x[0] - 1.0))
            .jacobian_bandwidth(ml, mu)
    };
    let plain = ModelFn::dynamic(1, |_t, x: &DVector<f64>, _m, dx: &mut DVector<f64>| dx[0] = -1e4 * (x[0] - 1.0));
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default().rtol(1e-9).atol(1e-11);
        let d = solve_stiff(&plain, method, (0.0, 1.0), DVector::from_element(1, 0.0), &o);
        for (ml, mu) in [(0, 0), (1, 0), (0, 1), (usize::MAX, usize::MAX)] {
            let b = solve_stiff(one(ml, mu), method, (0.0, 1.0), DVector::from_element(1, 0.0), &o);
            assert_same_run(&d, &b, &format!("n = 1 ({ml}, {mu}) {method:?}"));
        }
    }
}

/// A zero-dimensional state with a huge band: no panic (a finished run or
/// a typed error, the same as without the band). (Held.)
#[test]
fn empty_state_with_a_band_is_no_panic() {
    let plain = ModelFn::dynamic(0, |_t, _x: &DVector<f64>, _m, _dx: &mut DVector<f64>| {});
    let banded =
        ModelFn::dynamic(0, |_t, _x: &DVector<f64>, _m, _dx: &mut DVector<f64>| {}).jacobian_bandwidth(usize::MAX, 3);
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default();
        let d = solve_stiff(&plain, method, (0.0, 1.0), DVector::zeros(0), &o);
        let b = solve_stiff(&banded, method, (0.0, 1.0), DVector::zeros(0), &o);
        assert_same_run(&d, &b, &format!("n = 0 {method:?}"));
    }
}

/// An analytic Jacobian with entries outside the declared band is
/// factored densely ("a wrong declaration costs time, never accuracy"):
/// the run is the run without the declaration bit for bit (same Jacobian,
/// same dense LU). An analytic Jacobian inside its band: the banded run has
/// the same steps and agrees to rounding. (Held.)
#[test]
fn analytic_jacobian_outside_the_band_is_the_dense_run() {
    let n = 6;
    let a = tridiagonal(n);
    let x0 = DVector::from_fn(n, |i, _| 1.0 - 0.1 * i as f64);
    let ja = a.clone();
    let jac = move |_t: f64, _x: &DVector<f64>, _m: &filippov::Mode, j: &mut DMatrix<f64>| j.copy_from(&ja);
    let plain = ModelFn::dynamic(n, linear(a.clone())).jacobian_fn(jac.clone());
    for (ml, mu) in [(0, 0), (0, 1), (1, 0)] {
        let wrong = ModelFn::dynamic(n, linear(a.clone())).jacobian_bandwidth(ml, mu).jacobian_fn(jac.clone());
        for method in [Method::Ros4, Method::Rodas5P] {
            let o = Options::default().rtol(1e-8).atol(1e-10);
            let d = solve_stiff(&plain, method, (0.0, 2.0), x0.clone(), &o);
            let b = solve_stiff(&wrong, method, (0.0, 2.0), x0.clone(), &o);
            assert_same_run(&d, &b, &format!("analytic, band ({ml}, {mu}) too narrow, {method:?}"));
        }
    }
    let right = ModelFn::dynamic(n, linear(a.clone())).jacobian_bandwidth(1, 1).jacobian_fn(jac.clone());
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default().rtol(1e-8).atol(1e-10);
        let d = solve_stiff(&plain, method, (0.0, 2.0), x0.clone(), &o).unwrap();
        let b = solve_stiff(&right, method, (0.0, 2.0), x0.clone(), &o).unwrap();
        assert_eq!(d.stats.steps, b.stats.steps);
        let (_, xd) = d.last().unwrap();
        let (_, xb) = b.last().unwrap();
        assert!((xd - xb).amax() < 1e-13, "{method:?}: {xd} vs {xb}");
    }
}

/// A band that is too narrow, with finite differences. The guide says
/// the stages then solve a different linear system, "still accepted or
/// rejected by the error estimate, but the method loses its stiff
/// accuracy". The system `x' = A x`, `A = [[−1000, 999], [999, −1000]]`
/// (eigenvalues −1 and −1999), declared `(0, 0)`: the coupling 999 is
/// dropped from J. Closed form: `x0 ± x1` decay as e^{−t} and e^{−1999 t}.
/// What the run gives at rtol 1e-6 is measured against it: either a typed
/// error or an answer within 1e3·rtol of the closed form (the error
/// estimate is formed with the same wrong J, so this is exactly what the
/// docs leave open). The test prints the step counts dense vs wrong.
/// (Held, at a price: Ros4 126 → 3,302 steps, worst error 4.2e-5
/// relative; Rodas5P 33 → 3,721 steps, 3.0e-6. A too narrow `(n, 0)` on
/// the 6-block tridiagonal system of `huge_bandwidths_...`: 1,293 → 94,328
/// output points with Ros4. Documented as a loss of stiff accuracy; it is
/// a loss of stiffness, silently costing 25–110× the work.)
#[test]
fn a_too_narrow_band_with_differences_is_still_error_controlled() {
    let a = DMatrix::from_row_slice(2, 2, &[-1000.0, 999.0, 999.0, -1000.0]);
    let f = move |_t: f64, x: &DVector<f64>, _m: &filippov::Mode, dx: &mut DVector<f64>| dx.gemv(1.0, &a, x, 0.0);
    let x0 = DVector::from_vec(vec![1.0, 0.0]);
    let t_end = 3.0;
    let exact = |t: f64| {
        let (s, d) = ((-t).exp(), (-1999.0 * t).exp());
        [0.5 * (s + d), 0.5 * (s - d)]
    };
    let dense = ModelFn::dynamic(2, f.clone());
    let wrong = ModelFn::dynamic(2, f.clone()).jacobian_bandwidth(0, 0);
    for method in [Method::Ros4, Method::Rodas5P] {
        let rtol = 1e-6;
        let o = Options::default().rtol(rtol).atol(1e-9);
        let d = solve_stiff(&dense, method, (0.0, t_end), x0.clone(), &o).unwrap();
        match solve_stiff(&wrong, method, (0.0, t_end), x0.clone(), &o) {
            Ok(w) => {
                println!("{method:?}: dense {:?}\n  wrong band {:?}", d.stats, w.stats);
                let mut worst: f64 = 0.0;
                for (t, x) in w.t.iter().zip(&w.x) {
                    let e = exact(*t);
                    worst = worst.max(((x[0] - e[0]).abs()).max((x[1] - e[1]).abs()) / e[0].abs().max(1e-3));
                }
                println!("  worst relative error along the run {worst:e}");
                assert!(worst < 1e3 * rtol, "{method:?}: a too narrow band gave error {worst:e}");
            }
            Err(e) => println!("{method:?}: too narrow band: {e}"),
        }
    }
}

/// The same banded model on `SVector<4>` and on `Dyn(4)`: the same run bit
/// for bit (band storage and LU do not depend on the dimension type). (Held.)
#[test]
fn band_on_svector_and_dyn_is_the_same_run() {
    let a = tridiagonal(4);
    let asv = nalgebra::SMatrix::<f64, 4, 4>::from_fn(|i, j| a[(i, j)]);
    let s = ModelFn::new(move |t: f64, x: &SVector<f64, 4>, _m: &filippov::Mode, dx: &mut SVector<f64, 4>| {
        *dx = asv * x;
        dx[0] += t.cos();
    })
    .jacobian_bandwidth(1, 1);
    let d = ModelFn::dynamic(4, move |t: f64, x: &DVector<f64>, _m: &filippov::Mode, dx: &mut DVector<f64>| {
        for i in 0..4 {
            let mut acc = 0.0;
            for j in 0..4 {
                acc += asv[(i, j)] * x[j];
            }
            dx[i] = acc;
        }
        dx[0] += t.cos();
    })
    .jacobian_bandwidth(1, 1);
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default().rtol(1e-8).atol(1e-10);
        let rs = solve_stiff(&s, method, (0.0, 2.0), SVector::from([1.0, 0.5, -0.5, 0.25]), &o).unwrap();
        let rd = solve_stiff(&d, method, (0.0, 2.0), DVector::from_vec(vec![1.0, 0.5, -0.5, 0.25]), &o).unwrap();
        assert_eq!(rs.t.len(), rd.t.len(), "{method:?}");
        for (k, (xs, xd)) in rs.x.iter().zip(&rd.x).enumerate() {
            assert_eq!(rs.t[k].to_bits(), rd.t[k].to_bits());
            for i in 0..4 {
                // nalgebra's static gemv may sum in another order than the
                // loop: to rounding, not bits
                assert!(
                    (xs[i] - xd[i]).abs() <= 1e-12 * xs[i].abs().max(1.0),
                    "{method:?} t {}: {xs} vs {xd}",
                    rs.t[k]
                );
            }
        }
    }
}

/// A relay oscillator `x'' = −sgn(x) + 0.1 sin t` (switching surface
/// `x = 0`, affine) and the stick–slip oscillator with `Fs > Fc`: for every
/// method, `solve_stiff`, `solve` (explicit methods), `Run::new_stiff`
/// stepped by `step()` then finished, `Run::run_to_end` and a `sweep` row
/// are the same run bit for bit, forward and backward (the `Stepper`
/// trait object changes no result). (Held.)
#[test]
fn every_entry_point_is_the_same_run_bit_for_bit() {
    let relay = Closure::<2>::new(|t, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0) + 0.1 * t.sin();
    })
    .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let stick = CoulombOscillator::new(1.0, 1.0, 0.0, 0.3, 0.5, 0.2);
    entry_points("relay", &relay, true);
    // sticking backward is not unique: forward only
    entry_points("stick-slip", &stick, false);
}

fn entry_points<M: filippov::Model<N = nalgebra::Const<2>> + Sync>(name: &str, model: &M, backward: bool) {
    for method in ALL {
        for span in [(0.0, 12.0), (12.0, 0.0)] {
            if !backward && span.0 > span.1 {
                continue;
            }
            let [a, b, c, d] = runs(model, method, span, SVector::from([1.0, 0.0]));
            let what = format!("{name} {method:?} {span:?}");
            assert!(a.as_ref().map(|s| !s.events.is_empty()).unwrap_or(false), "{what}: no events");
            assert_same_run(&a, &b, &format!("{what}: solve_stiff vs Run::step"));
            assert_same_run(&a, &c, &format!("{what}: solve_stiff vs Run::run_to_end"));
            assert_same_run(&a, &d, &format!("{what}: solve_stiff vs sweep"));
            if !method.is_implicit() {
                let e = filippov::solve(model, method, span, SVector::from([1.0, 0.0]), &opts_for(method, 1e-9));
                assert_same_run(&a, &e, &format!("{what}: solve_stiff vs solve"));
            }
        }
    }
}

fn runs<M: filippov::Model<N = nalgebra::Const<2>> + Sync>(
    model: &M,
    method: Method,
    span: (f64, f64),
    x0: SVector<f64, 2>,
) -> [SolveResult<nalgebra::Const<2>>; 4] {
    let o = opts_for(method, 1e-9);
    let a = filippov::solve_stiff(model, method, span, x0, &o);
    let b = {
        let mut run = filippov::Run::new_stiff(model, method, span, x0, &o).unwrap();
        loop {
            match run.step() {
                Ok(Advance::Ended(_)) | Err(_) => break,
                Ok(_) => {}
            }
        }
        run.finish()
    };
    let c = {
        let mut run = filippov::Run::new_stiff(model, method, span, x0, &o).unwrap();
        let _ = run.run_to_end();
        run.finish()
    };
    let mut rows = filippov::sweep(&[0usize], |_| filippov::solve_stiff(model, method, span, x0, &o));
    let d = rows.remove(0).unwrap();
    [a, b, c, d]
}

/// Rodas5P on the stick–slip oscillator with `Fs > Fc` and viscous damping
/// against DOP853 at rtol 1e-12: the same sequence of events (guards,
/// kinds), every time within 1e-7 (Rodas5P at rtol 1e-10 over a span of
/// 30 with a few dozen events; a stick phase's end is located on the
/// spring's closed-form force, its start on `v − vb` with rate ≥ Fc − ...).
/// (Held.)
#[test]
fn rodas5p_stick_slip_matches_dop853() {
    for (c, fc, fs, vb) in [(0.0, 0.3, 0.5, 0.2), (0.05, 0.2, 0.6, 0.5), (0.0, 0.5, 0.5, 0.0)] {
        // x0 = 1.7: with 1.5 and Fs = Fc = 0.5 the first reversal is at
        // |kx| = Fs exactly, a tie decided by rounding

        let m = CoulombOscillator::new(1.0, 1.0, c, fc, fs, vb);
        let x0 = SVector::from([1.7, 0.0]);
        let r = solve(&m, Method::Dop853, (0.0, 30.0), x0, &Options::default().rtol(1e-12).atol(1e-14)).unwrap();
        let s = solve_stiff(&m, Method::Rodas5P, (0.0, 30.0), x0, &Options::default().rtol(1e-10).atol(1e-12)).unwrap();
        let (er, es) = (evs(&r.events), evs(&s.events));
        assert_eq!(er.len(), es.len(), "c {c} fc {fc} fs {fs} vb {vb}:\n{er:?}\n{es:?}");
        for (a, b) in er.iter().zip(&es) {
            assert_eq!((a.1, a.2), (b.1, b.2), "{er:?}\n{es:?}");
            assert!((a.0 - b.0).abs() < 1e-7, "{a:?} vs {b:?}");
        }
        let (_, xr) = r.last().unwrap();
        let (_, xs) = s.last().unwrap();
        assert!((xr - xs).amax() < 1e-7, "{xr} vs {xs}");
    }
}

/// Near-grazes: `x'' = −x` from (1, 0) with an observer `x + 1 − d`: two
/// zeros at `π ± acos(d − 1)`'s complement, `t = acos(d − 1)` and
/// `2π − acos(d − 1)`, as close as `2√(2d)` apart. Rodas5P finds both, at
/// their closed-form times: the guard's rate there is `√(2d)` and its value
/// error ~rtol, so the time error is ≲ rtol/√(2d) (1e-5 for d = 1e-8 at
/// rtol 1e-12: we allow 1e-4 relative to the gap). (Held.)
#[test]
fn rodas5p_near_graze_finds_both_crossings() {
    for d in [1e-4, 1e-6, 1e-8] {
        let model = Closure::<2>::new(|_, x, _, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        })
        .with_guards(vec![Guard::observer("g").affine(vec![(0, 1.0)])], move |_, _, x, _| x[0] + 1.0 - d);
        let t1 = (d - 1.0).acos();
        let t2 = 2.0 * std::f64::consts::PI - t1;
        for method in [Method::Dop853, Method::Ros4, Method::Rodas5P] {
            let o = Options::default().rtol(1e-12).atol(1e-14);
            let s = solve_stiff(&model, method, (0.0, 5.0), SVector::from([1.0, 0.0]), &o).unwrap();
            let t: Vec<f64> = s.events.iter().map(|e| e.t).collect();
            assert_eq!(t.len(), 2, "{method:?} d {d}: {t:?}");
            let gap = t2 - t1;
            assert!(
                (t[0] - t1).abs() < 1e-4 * gap && (t[1] - t2).abs() < 1e-4 * gap,
                "{method:?} d {d}: {t:?} vs {t1}, {t2}"
            );
        }
    }
}

/// A switching guard on a stiff component: Prothero–Robinson `y' = λ(y −
/// cos t) − sin t` (λ = −1e5, y = cos t) and `z' = sgn(y − 1/2)`; the
/// surface is crossed at π/3 and 5π/3 and `z(6) = 6 − 8π/3` exactly
/// (z(0) = 0). Rodas5P and Ros4 at rtol 1e-9: event times within 1e-7
/// (the guard's rate there is √3/2, its error ≲ 1e-9), z to 1e-7.
///
/// Defect (Rodas5P only; Ros4 passes): the crossings are located at
/// 1.0471974786534533 (π/3 − 7.3e-8) and 5.235987874339094 (5π/3 +
/// 1.18e-7): 100× the tolerance, from Rodas5P's dense output of the stiff
/// component (`rodas5p_dense_output_of_a_stiff_component_is_to_its_tolerance`).
#[test]
#[ignore = "defect: Rodas5P locates a crossing of a guard on a stiff component 1.2e-7 off at rtol 1e-9 (its dense output)"]
fn switching_on_a_stiff_component() {
    let lambda = -1e5;
    let model = Closure::<2>::new(move |t, x, m, dx| {
        dx[0] = lambda * (x[0] - t.cos()) - t.sin();
        dx[1] = m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("y").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.5);
    use std::f64::consts::PI;
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default().rtol(1e-9).atol(1e-11);
        let s = solve_stiff(&model, method, (0.0, 6.0), SVector::from([1.0, 0.0]), &o).unwrap();
        let t: Vec<f64> = s.events.iter().map(|e| e.t).collect();
        assert_eq!(t.len(), 2, "{method:?}: {:?}", evs(&s.events));
        assert!((t[0] - PI / 3.0).abs() < 1e-7 && (t[1] - 5.0 * PI / 3.0).abs() < 1e-7, "{method:?}: {t:?}");
        let (_, x) = s.last().unwrap();
        assert!((x[1] - (6.0 - 8.0 * PI / 3.0)).abs() < 1e-7, "{method:?}: z {}", x[1]);
        assert!(s.events.iter().all(|e| e.kind == EventKind::Cross), "{:?}", evs(&s.events));
    }
}

/// Two switching surfaces 1e-12 apart in x (`x'' = −x + 0.1(s1 + s2)`,
/// surfaces `x = 1/2` and `x = 1/2 − 1e-12`): Rodas5P must see both
/// crossings, in order (the first at the higher surface when x falls), at
/// DOP853's times to 1e-8, with the same final state to 1e-8. (Held.)
#[test]
fn rodas5p_near_simultaneous_surfaces() {
    let model = Closure::<2>::new(|_, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -x[0] + 0.1 * (m.sgn_at(0) + m.sgn_at(1));
    })
    .with_guards(
        vec![Guard::switching("a").affine(vec![(0, 1.0)]), Guard::switching("b").affine(vec![(0, 1.0)])],
        |k, _, x, _| if k == 0 { x[0] - 0.5 } else { x[0] - 0.5 + 1e-12 },
    );
    let x0 = SVector::from([1.0, 0.0]);
    let r = solve(&model, Method::Dop853, (0.0, 20.0), x0, &Options::default().rtol(1e-12).atol(1e-14)).unwrap();
    let s = solve_stiff(&model, Method::Rodas5P, (0.0, 20.0), x0, &Options::default().rtol(1e-10).atol(1e-12)).unwrap();
    let (er, es) = (evs(&r.events), evs(&s.events));
    assert!(er.len() >= 6, "{er:?}");
    assert_eq!(er.len(), es.len(), "\n{er:?}\n{es:?}");
    for (a, b) in er.iter().zip(&es) {
        assert_eq!((a.1, a.2), (b.1, b.2), "\n{er:?}\n{es:?}");
        assert!((a.0 - b.0).abs() < 1e-8, "{a:?} vs {b:?}");
    }
    assert!((r.last().unwrap().1 - s.last().unwrap().1).amax() < 1e-8);
}

/// The bouncing ball (restitution e = 0.7, from h0 = 2) under the stiff
/// methods, as `impacts::bouncing_ball_impacts_and_zeno_time_are_exact`
/// runs the explicit ones: every impact (reset) at its closed-form time to
/// 1e-9 (free flight is a quadratic), one Zeno event at the accumulation
/// time to 1e-9, then exactly at rest on the floor. (Held.)
#[test]
fn stiff_methods_zeno_ball_impacts_at_closed_form_times() {
    let (g, e, h0) = (9.81, 0.7, 2.0);
    let ball = BouncingBall::new(g, e);
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default().rtol(1e-10).atol(1e-12);
        let sol = solve_stiff(&ball, method, (0.0, 10.0), SVector::from([h0, 0.0]), &o).unwrap();
        let resets: Vec<f64> = sol.events.iter().filter(|ev| ev.kind == EventKind::Reset).map(|ev| ev.t).collect();
        assert!(resets.len() >= 3, "{method:?}: {:?}", evs(&sol.events));
        let exact = ball.impact_times(h0, resets.len());
        for (k, (t, te)) in resets.iter().zip(&exact).enumerate() {
            assert!((t - te).abs() < 1e-9, "{method:?} impact {k}: {t} vs {te}");
        }
        let zeno: Vec<_> = sol.events.iter().filter(|ev| ev.kind == EventKind::Zeno).collect();
        assert_eq!(zeno.len(), 1, "{method:?}: {:?}", evs(&sol.events));
        assert!(
            (zeno[0].t - ball.zeno_time(h0)).abs() < 1e-9,
            "{method:?} zeno {} vs {}",
            zeno[0].t,
            ball.zeno_time(h0)
        );
        let (t_end, x) = sol.last().unwrap();
        assert_eq!(t_end, 10.0);
        assert_eq!((x[0], x[1]), (0.0, 0.0), "{method:?}: at rest");
    }
}

/// Prothero–Robinson `y' = λ(y − cos t) − sin t`, λ = −1e5, y = cos t,
/// no guards, rtol 1e-9 / atol 1e-11: the dense output (`Solution::eval`
/// on a 1e-4 grid over [0, 6]) should be within 10× the tolerance of the
/// closed form, as the step ends are.
///
/// Defect (Rodas5P): step ends within 1.8e-10 of cos t (44 steps), the
/// dense output 1.44e-7 off at t = 3.0756: 780× the step-end error and
/// 144× the tolerance; a guard on that component is located on it
/// (`switching_on_a_stiff_component`). docs/guarantees.md says between
/// steps a stiff component "keeps the stiffly accurate interpolant" and
/// states no such limit. Ros4: step ends 2.2e-9, dense 4.7e-9 (passes,
/// but needs 48,567 steps where Rodas5P takes 44).
#[test]
#[ignore = "defect: Rodas5P's dense output of a stiff component is 1.4e-7 off at rtol 1e-9 (step ends 1.8e-10)"]
fn rodas5p_dense_output_of_a_stiff_component_is_to_its_tolerance() {
    let lambda = -1e5;
    let model = Closure::<2>::new(move |t, x, _m, dx| {
        dx[0] = lambda * (x[0] - t.cos()) - t.sin();
        dx[1] = 1.0;
    });
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default().rtol(1e-9).atol(1e-11).dense_output(true);
        let s = solve_stiff(&model, method, (0.0, 6.0), SVector::from([1.0, 0.0]), &o).unwrap();
        let mut step_err: f64 = 0.0;
        for (t, x) in s.t.iter().zip(&s.x) {
            step_err = step_err.max((x[0] - t.cos()).abs());
        }
        let mut dense_err: f64 = 0.0;
        let mut at = 0.0;
        for k in 0..60000 {
            let t = k as f64 * 1e-4;
            let x = s.eval(t).unwrap();
            let e = (x[0] - t.cos()).abs();
            if e > dense_err {
                dense_err = e;
                at = t;
            }
        }
        println!("{method:?}: {} steps, step-end error {step_err:e}, dense error {dense_err:e} at {at}", s.stats.steps);
        assert!(step_err < 1e-8, "{method:?}: step ends {step_err:e}");
        assert!(dense_err < 1e-8, "{method:?}: dense output {dense_err:e} at {at} (step ends {step_err:e})");
    }
}

/// A friction chain with its band, run backward (`Directed` forwards the
/// band): the same run as the chain without the band, bit for bit (both
/// finished or both the same error), for Ros4 and Rodas5P; and forward
/// under `Tanh` semantics (the colored differences of the regularized
/// field, no constrained mode ever). (Held.)
#[test]
fn chain_band_backward_and_under_tanh_is_the_dense_run() {
    let n = 6;
    let chain = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 0.8, 0.2);
    let plain = chain.clone().without_band();
    let x0 = FrictionChain::spread_start(n, 0.2, 0.3);
    for method in [Method::Ros4, Method::Rodas5P] {
        let o = Options::default().rtol(1e-8).atol(1e-10);
        let a = solve_stiff(&chain, method, (3.0, 0.0), x0.clone(), &o);
        let b = solve_stiff(&plain, method, (3.0, 0.0), x0.clone(), &o);
        assert_same_run(&a, &b, &format!("backward chain {method:?}"));
        let ot = o.clone().semantics(filippov::Semantics::Tanh(1e-4));
        let a = solve_stiff(&chain, method, (0.0, 3.0), x0.clone(), &ot);
        let b = solve_stiff(&plain, method, (0.0, 3.0), x0.clone(), &ot);
        assert!(a.is_ok(), "{method:?} tanh");
        assert_same_run(&a, &b, &format!("tanh chain {method:?}"));
    }
}

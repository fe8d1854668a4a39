//! The lesson reproduced: one model in three semantics, the superposition
//! test, the saturation-active variant.

use filippov::{DynModel, EventKind, Method, Model, Options, Semantics, SolveResult};
use filippov_cli::catalogue::WorkedModel;
use filippov_cli::lab::superposition_statistic;
use filippov_problems::WorkedModelTanh;
use nalgebra::{Const, SVector};

/// [`filippov::solve`] behind [`DynModel`]: the test binary links one
/// engine per method for all its models (its build time), with the same
/// numbers.
fn solve<M: Model<N = Const<2>>>(
    model: M,
    method: Method,
    span: (f64, f64),
    x0: SVector<f64, 2>,
    opts: &Options,
) -> SolveResult<Const<2>> {
    filippov::solve(DynModel::new(model), method, span, x0, opts)
}

#[test]
fn the_lessons_tanh_model_is_the_ideal_model_regularized() {
    // Semantics::Tanh(vs) on the ideal model is the lesson's tanh model: the
    // same field, so the same steps and the same numbers.
    let opts = Options::default().rtol(1e-7).atol(1e-9).max_step(0.01);
    let x0 = SVector::from([0.4, 0.0]);
    let a =
        solve(WorkedModel::default(), Method::Dopri5, (0.0, 20.0), x0, &opts.clone().semantics(Semantics::Tanh(0.02)))
            .unwrap();
    let b = solve(WorkedModelTanh::default(), Method::Dopri5, (0.0, 20.0), x0, &opts).unwrap();
    assert_eq!(a.t.len(), b.t.len());
    let diff = a.x.iter().zip(&b.x).map(|(p, q)| (p - q).amax()).fold(0.0, f64::max);
    assert!(diff < 1e-13, "{diff:e}");
    assert_eq!(a.stats.steps, b.stats.steps);
}

#[test]
fn superposition_holds_only_for_the_linear_model() {
    let opts = Options::default().rtol(1e-10).atol(1e-12).uniform_grid(0.0, 20.0, 0.01);
    let stat = |base: WorkedModel| {
        let y = |a1: f64, a3: f64| {
            let mut m = base.clone();
            (m.a1, m.a3) = (a1, a3);
            solve(m, Method::Dop853, (0.0, 20.0), SVector::from([0.0, 0.0]), &opts).unwrap().component(0)
        };
        superposition_statistic(&y(1.2, 0.0), &y(0.0, 0.3), &y(1.2, 0.3))
    };
    let mut linear = WorkedModel::default();
    (linear.k3, linear.fc, linear.fs, linear.umax) = (0.0, 0.0, 0.0, 1e9);
    let linear = stat(linear);
    let nonlinear = stat(WorkedModel::default());
    println!("linear {linear:e}, nonlinear {nonlinear:e}");
    // linear: only the integration errors (rtol 1e-10) break it
    assert!(linear < 1e-8, "{linear:e}");
    assert!(nonlinear > 1e-2, "{nonlinear:e}");
}

#[test]
fn active_saturation_produces_kink_events_at_the_limits() {
    let mut m = WorkedModel::default();
    m.a1 = 2.0;
    let sol =
        solve(&m, Method::Dop853, (0.0, 20.0), SVector::from([0.4, 0.0]), &Options::default().rtol(1e-10).atol(1e-12))
            .unwrap();
    let kinks: Vec<_> = sol.events.iter().filter(|e| e.kind == EventKind::Kink).collect();
    assert!(kinks.len() >= 4, "{} kinks", kinks.len());
    for e in kinks {
        let u = m.input(e.t);
        assert!((u.abs() - m.umax).abs() < 1e-9, "kink at t = {} where u = {u}", e.t);
    }
}

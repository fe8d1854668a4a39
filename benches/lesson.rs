//! The lesson model with the lesson's solver settings, and the solver's
//! overhead against the cost of the model itself.
//!
//! ```text
//! cargo bench --bench lesson
//! ```
//!
//! `rhs_only/N` times N bare RHS evaluations of the same model (N = the
//! number the DP5 run uses), so that overhead = total − N·(RHS cost).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use filippov::{Method, Mode, Model, Options, solve};
use filippov_problems::WorkedModelTanh;
use nalgebra::SVector;

fn lesson(c: &mut Criterion) {
    let model = WorkedModelTanh::default();
    let x0 = SVector::from(WorkedModelTanh::X0);
    let scipy_settings = Options::default().rtol(1e-7).atol(1e-9).max_step(0.01);
    let tight = Options::default().rtol(1e-10).atol(1e-12);

    let mut g = c.benchmark_group("lesson");
    let mut counts = Vec::new();
    for (name, method, opts) in [
        ("dp5_rtol1e-7_maxstep0.01", Method::Dopri5, &scipy_settings),
        ("dop853_rtol1e-10", Method::Dop853, &tight),
        ("dp5_rtol1e-7", Method::Dopri5, &Options::default().rtol(1e-7).atol(1e-9)),
    ] {
        let sol = solve(model, method, (0.0, 20.0), x0, opts).expect("lesson model solves");
        counts.push((name, sol.stats));
        g.bench_function(name, |b| {
            b.iter(|| solve(black_box(model), method, (0.0, 20.0), black_box(x0), opts).unwrap())
        });
    }
    // The ideal model, event-driven (what benches/scipy/lesson.py's
    // `ideal_events` does by hand with solve_ivp).
    let ideal = filippov_problems::WorkedModel::default();
    let ideal_opts = Options::default().rtol(1e-8).atol(1e-10);
    let sol = solve(&ideal, Method::Dopri5, (0.0, 20.0), x0, &ideal_opts).expect("ideal lesson model solves");
    counts.push(("ideal_exact_dp5_rtol1e-8", sol.stats));
    g.bench_function("ideal_exact_dp5_rtol1e-8", |b| {
        b.iter(|| solve(black_box(&ideal), Method::Dopri5, (0.0, 20.0), black_box(x0), &ideal_opts).unwrap())
    });
    // The bare model: as many RHS calls as the DP5 run with the lesson's settings.
    let n = counts[0].1.rhs_evals;
    let mode = Mode::smooth();
    g.bench_function(format!("rhs_only/{n}"), |b| {
        b.iter(|| {
            let mut x = x0;
            let mut dx = SVector::<f64, 2>::zeros();
            for i in 0..n {
                model.rhs(black_box(i as f64 * 1e-3), &x, &mode, &mut dx);
                x += 1e-9 * dx; // a data dependence, so nothing is hoisted
            }
            x
        })
    });
    g.finish();
    for (name, s) in counts {
        println!(
            "{name}: rhs_evals {}, steps {}, rejected {}, dense_evals {}, events {}",
            s.rhs_evals, s.steps, s.rejected, s.dense_evals, s.events
        );
    }
}

criterion_group!(benches, lesson);
criterion_main!(benches);

//! Accuracy of the stored dense output between steps. (The local order of
//! each scheme's interpolant over one step is a unit test of the
//! crate-private integrator: `src/integration/integrator.rs`.)

use crate::common::solve;
use filippov::Options;
use filippov_problems::ForcedOscillator;
use nalgebra::SVector;

const MODEL: ForcedOscillator = ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 };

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

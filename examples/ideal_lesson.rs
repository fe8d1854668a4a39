//! The ideal (event-driven) lesson run, repeated, with the work it does:
//! steps, RHS evaluations and the guard evaluations per guard, counted by
//! a wrapper around the model (so every call of `Model::guard` is seen,
//! whatever the engine's own counters include).
//!
//! ```text
//! cargo run --release -p filippov-examples --example ideal_lesson -- [RTOL] [REPEATS] [fd]
//! valgrind --tool=callgrind target/release/examples/ideal_lesson 1e-8 1
//! ```
//!
//! With `fd` the wrapper hides the model's `guard_gradient` (the
//! saturation kinks' analytic `u'(t)`), so the engine differentiates the
//! guards itself, as for a model that gives no gradient.
//!
//! The model is `filippov_problems::WorkedModel` from `x0 = (0.4, 0)` over
//! `[0, 20]` with DP5, `atol = rtol·1e-2` (the settings of the peers
//! bench). Its two saturation kinks (`u(t) = ±umax`) are never active on
//! this input: every evaluation of them is the cost of ruling them out.

use std::cell::Cell;
use std::process::ExitCode;

use filippov::{GuardId, Guards, Method, Mode, Model, Options, solve};
use filippov_problems::WorkedModel;
use nalgebra::{Const, SVector};

/// `WorkedModel` with a count of `guard` calls per guard.
struct Counting {
    inner: WorkedModel,
    calls: [Cell<usize>; 3],
    gradients: bool,
}

impl Counting {
    fn slot(&self, id: GuardId) -> usize {
        if id == self.inner.slip() {
            0
        } else if id == self.inner.sat_hi() {
            1
        } else {
            2
        }
    }
}

impl Model for Counting {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        self.inner.rhs(t, x, mode, dx);
    }
    fn guards(&self) -> Guards {
        self.inner.guards()
    }
    fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, 2>, mode: &Mode) -> f64 {
        let c = &self.calls[self.slot(id)];
        c.set(c.get() + 1);
        self.inner.guard(id, t, x, mode)
    }
    fn guard_gradient(
        &self,
        id: GuardId,
        t: f64,
        x: &SVector<f64, 2>,
        mode: &Mode,
        grad: &mut SVector<f64, 2>,
    ) -> Option<f64> {
        if self.gradients { self.inner.guard_gradient(id, t, x, mode, grad) } else { None }
    }
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let rtol: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1e-8);
    let repeats: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let gradients = args.next().is_none_or(|s| s != "fd");
    let model = Counting { inner: WorkedModel::default(), calls: Default::default(), gradients };
    let opts = Options::default().rtol(rtol).atol(rtol * 1e-2);
    let x0 = SVector::from([0.4, 0.0]);
    let mut last = None;
    for _ in 0..repeats {
        match solve(&model, Method::Dopri5, (0.0, 20.0), x0, &opts) {
            Ok(sol) => last = Some(sol),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    let Some(sol) = last else { return ExitCode::SUCCESS };
    let (_, x) = sol.last().expect("initial point");
    let n = repeats.max(1);
    let [slip, hi, lo] = [0, 1, 2].map(|k| model.calls[k].get() / n);
    println!(
        "rtol {rtol:.0e}: steps {} rejected {} rhs_evals {} events {} guard_evals(stats) {} \
         guard calls slip {slip} sat_hi {hi} sat_lo {lo} ({:.2} per step and saturation guard) x(20) = {:.12} {:.12}",
        sol.stats.steps,
        sol.stats.rejected,
        sol.stats.rhs_evals,
        sol.events.len(),
        sol.stats.guard_evals,
        hi.max(lo) as f64 / sol.stats.steps as f64,
        x[0],
        x[1]
    );
    ExitCode::SUCCESS
}

//! Work-precision against Rust peers on the same problems, tolerances and
//! error measure (max-norm error of the state at t_end against a reference).
//!
//! ```text
//! cargo bench --features peers --bench peers
//! ```
//!
//! Peers: `ode_solvers` 0.6 (nalgebra 0.34: states converted through arrays)
//! and `differential-equations` 0.7 (`[f64; 2]` states). Every solver stores
//! every accepted step (its default output), so the work is the same.
//! Before timing, the bench prints one line per configuration: error, RHS
//! evaluations, accepted and rejected steps.
//!
//! The ideal (event-driven) lesson, group `peers/lesson_ideal`: filippov's
//! DP5 on `WorkedModel` against a hand-written diffsol 0.20 event loop
//! (Tsitouras 4(5) with its root finding, restarted at each event; see
//! `filippov_peers::diffsol_lesson`), at rtol 1e-6, 1e-8, 1e-10 with
//! `atol = rtol·1e-2`; error at t = 20 against filippov's DOP853 at rtol
//! 1e-13. Before criterion times it, an interleaved A/B (rounds of both
//! runs back to back, thread CPU time) prints the median time ratio
//! filippov / diffsol per tolerance (`RATIO` lines): `cargo bench -p
//! filippov-peers --bench peers -- lesson_ideal`.
//!
//! Output: every solver records every accepted step (filippov without a
//! grid, ode_solvers with `OutputType::Sparse`, differential-equations by
//! default), so the output work is the same. (ode_solvers 0.6.2's `Dense`
//! output with a single increment returned a wrong end state here, so it is
//! not used.) Controller parameters are each library's defaults, which for
//! ode_solvers are Hairer's, as ours.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use differential_equations::prelude::{ExplicitRungeKutta, IVP, ODE};
use filippov::{Method, Mode, Model, Options, solve};
use filippov_peers::{Outcome as IdealOutcome, diffsol_lesson, filippov_lesson, lesson_reference};
use filippov_problems::{ForcedOscillator, WorkedModel, WorkedModelTanh};
use nalgebra::SVector;

/// One problem in the three solvers' vocabularies.
#[derive(Clone, Copy)]
enum Problem {
    Lesson(WorkedModelTanh),
    Forced(ForcedOscillator),
}

impl Problem {
    fn name(&self) -> &'static str {
        match self {
            Problem::Lesson(_) => "lesson_tanh",
            Problem::Forced(_) => "forced_oscillator",
        }
    }
    fn x0(&self) -> [f64; 2] {
        match self {
            Problem::Lesson(_) => WorkedModelTanh::X0,
            Problem::Forced(_) => [0.5, 0.0],
        }
    }
    fn t_end(&self) -> f64 {
        20.0
    }
    #[inline(always)]
    fn rhs(&self, t: f64, x: &[f64; 2], dx: &mut [f64; 2]) {
        let mut d = SVector::<f64, 2>::zeros();
        let xs = SVector::from(*x);
        match self {
            Problem::Lesson(m) => m.rhs(t, &xs, &Mode::smooth(), &mut d),
            Problem::Forced(m) => m.rhs(t, &xs, &Mode::smooth(), &mut d),
        }
        *dx = d.into();
    }
    /// Reference state at t_end: the closed form, or DOP853 at rtol 1e-13
    /// (agrees with scipy's DOP853 to ~6e-11, see tests/lesson_reference.rs).
    fn reference(&self) -> [f64; 2] {
        match self {
            Problem::Forced(m) => m.exact(self.t_end(), 0.5),
            Problem::Lesson(m) => {
                let opts = Options::default().rtol(1e-13).atol(1e-15);
                let sol = solve(m, Method::Dop853, (0.0, 20.0), SVector::from(self.x0()), &opts).unwrap();
                let (_, x) = sol.last().unwrap();
                [x[0], x[1]]
            }
        }
    }
}

impl ode_solvers::System<f64, ode_solvers::Vector2<f64>> for Problem {
    fn system(&self, t: f64, y: &ode_solvers::Vector2<f64>, dy: &mut ode_solvers::Vector2<f64>) {
        let mut d = [0.0; 2];
        self.rhs(t, &[y[0], y[1]], &mut d);
        dy[0] = d[0];
        dy[1] = d[1];
    }
}

impl ODE<f64, [f64; 2]> for Problem {
    fn diff(&self, t: f64, y: &[f64; 2], dydt: &mut [f64; 2]) {
        self.rhs(t, y, dydt);
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Solver {
    Filippov,
    OdeSolvers,
    DiffEq,
}

struct Outcome {
    x: [f64; 2],
    fevals: usize,
    steps: usize,
    rejected: usize,
}

fn run(solver: Solver, p: Problem, method: Method, rtol: f64) -> Result<Outcome, String> {
    let atol = rtol * 1e-2;
    let (t0, t1) = (0.0, p.t_end());
    let x0 = p.x0();
    match solver {
        Solver::Filippov => {
            let opts = Options::default().rtol(rtol).atol(atol);
            let sol = match p {
                Problem::Lesson(m) => solve(m, method, (t0, t1), SVector::from(x0), &opts),
                Problem::Forced(m) => solve(m, method, (t0, t1), SVector::from(x0), &opts),
            }
            .map_err(|e| e.to_string())?;
            let (_, x) = sol.last().unwrap();
            Ok(Outcome {
                x: [x[0], x[1]],
                fevals: sol.stats.rhs_evals,
                steps: sol.stats.steps,
                rejected: sol.stats.rejected,
            })
        }
        Solver::OdeSolvers => {
            let y0 = ode_solvers::Vector2::new(x0[0], x0[1]);
            // the two codes take the same parameters: safety 0.9, the
            // controller's (beta, fac1, fac2) as in Hairer's codes, h_max the
            // span, no stiffness detection (filippov has none)
            macro_rules! hairer {
                ($code:ident, $beta:expr, $fac1:expr, $fac2:expr) => {{
                    let mut s = ode_solvers::$code::from_param(
                        p,
                        t0,
                        t1,
                        t1 - t0,
                        y0,
                        rtol,
                        atol,
                        0.9,
                        $beta,
                        $fac1,
                        $fac2,
                        t1 - t0,
                        0.0,
                        1_000_000,
                        u32::MAX,
                        ode_solvers::OutputType::Sparse,
                    );
                    let st = s.integrate().map_err(|e| format!("{e:?}"))?;
                    (st, *s.y_out().last().unwrap())
                }};
            }
            let (stats, y) = match method {
                Method::Dopri5 => hairer!(Dopri5, 0.04, 0.2, 10.0),
                _ => hairer!(Dop853, 0.0, 0.333, 6.0),
            };
            Ok(Outcome {
                x: [y[0], y[1]],
                fevals: stats.num_eval as usize,
                steps: stats.accepted_steps as usize,
                rejected: stats.rejected_steps as usize,
            })
        }
        Solver::DiffEq => {
            let sol = match method {
                Method::Dopri5 => {
                    IVP::ode(&p, t0, t1, x0).method(ExplicitRungeKutta::dopri5().rtol(rtol).atol(atol)).solve().unwrap()
                }
                _ => {
                    IVP::ode(&p, t0, t1, x0).method(ExplicitRungeKutta::dop853().rtol(rtol).atol(atol)).solve().unwrap()
                }
            };
            let (_, y) = sol.last().unwrap();
            Ok(Outcome { x: *y, fevals: sol.evals.function, steps: sol.steps.accepted, rejected: sol.steps.rejected })
        }
    }
}

/// Thread CPU time (the machine may be shared: wall time would count the
/// other processes' share of the cores).
fn thread_cpu() -> std::time::Duration {
    let mut ts = Timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec into the pointer it is given.
    unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    std::time::Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}

const CLOCK_THREAD_CPUTIME_ID: i32 = 3;

unsafe extern "C" {
    fn clock_gettime(clk: i32, ts: *mut Timespec) -> i32;
}

/// One run of the ideal lesson at a tolerance.
type IdealRun = fn(&WorkedModel, f64) -> Result<IdealOutcome, String>;

/// The ideal lesson: filippov against the hand-written diffsol loop, work
/// and error printed, then an interleaved A/B of their times and criterion.
fn lesson_ideal(c: &mut Criterion) {
    let model = WorkedModel::default();
    let reference = lesson_reference(&model);
    let mut g = c.benchmark_group("peers/lesson_ideal");
    for rtol in [1e-6, 1e-8, 1e-10] {
        let runs: [(&str, IdealRun); 2] = [("Filippov", filippov_lesson), ("DiffsolTsit45", diffsol_lesson)];
        for (name, f) in runs {
            match f(&model, rtol) {
                Ok(o) => {
                    let err = (o.x[0] - reference[0]).abs().max((o.x[1] - reference[1]).abs());
                    println!(
                        "WP lesson_ideal rtol={rtol:.0e} {name}: err={err:.3e} fevals={} steps={} rejected={} events={} guard_evals={}",
                        o.fevals, o.steps, o.rejected, o.events, o.guard_evals
                    );
                }
                Err(e) => println!("WP lesson_ideal rtol={rtol:.0e} {name}: FAILED ({e})"),
            }
        }
        // interleaved A/B: each round times a batch of each back to back
        let (rounds, batch) = (15, 20);
        let mut ratios = Vec::with_capacity(rounds);
        let (mut tf, mut td) = (Vec::new(), Vec::new());
        for _ in 0..rounds {
            let t0 = thread_cpu();
            for _ in 0..batch {
                black_box(filippov_lesson(black_box(&model), rtol).ok());
            }
            let t1 = thread_cpu();
            for _ in 0..batch {
                black_box(diffsol_lesson(black_box(&model), rtol).ok());
            }
            let t2 = thread_cpu();
            let (a, b) = ((t1 - t0).as_secs_f64() / batch as f64, (t2 - t1).as_secs_f64() / batch as f64);
            tf.push(a);
            td.push(b);
            ratios.push(a / b);
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (mf, md, mr) = (median(&mut tf), median(&mut td), median(&mut ratios));
        println!(
            "RATIO lesson_ideal rtol={rtol:.0e}: filippov {:.1} us, diffsol {:.1} us, filippov/diffsol {mr:.3} (median of {rounds} rounds, range {:.3}..{:.3})",
            mf * 1e6,
            md * 1e6,
            ratios[0],
            ratios[rounds - 1]
        );
        for (name, f) in runs {
            g.bench_with_input(BenchmarkId::new(name, format!("{rtol:.0e}")), &rtol, |b, &r| {
                b.iter(|| f(black_box(&model), r).map(|o| o.x))
            });
        }
    }
    g.finish();
}

fn peers(c: &mut Criterion) {
    let problems = [
        Problem::Lesson(WorkedModelTanh::default()),
        Problem::Forced(ForcedOscillator { omega0: 2.0, force: 1.0, omega: 0.7 }),
    ];
    let solvers = [Solver::Filippov, Solver::OdeSolvers, Solver::DiffEq];
    for p in problems {
        let reference = p.reference();
        for (method, rtols) in [(Method::Dopri5, [1e-6, 1e-8, 1e-10]), (Method::Dop853, [1e-8, 1e-10, 1e-12])] {
            let mut g = c.benchmark_group(format!("peers/{}/{}", p.name(), method.name()));
            for rtol in rtols {
                for solver in solvers {
                    let o = match run(solver, p, method, rtol) {
                        Ok(o) => o,
                        Err(e) => {
                            println!("WP {} {} rtol={rtol:.0e} {solver:?}: FAILED ({e})", p.name(), method.name());
                            continue;
                        }
                    };
                    let err = (o.x[0] - reference[0]).abs().max((o.x[1] - reference[1]).abs());
                    println!(
                        "WP {} {} rtol={rtol:.0e} {solver:?}: err={err:.3e} fevals={} steps={} rejected={}",
                        p.name(),
                        method.name(),
                        o.fevals,
                        o.steps,
                        o.rejected
                    );
                    g.bench_with_input(
                        BenchmarkId::new(format!("{solver:?}"), format!("{rtol:.0e}")),
                        &rtol,
                        |b, &r| b.iter(|| run(solver, black_box(p), method, r).map(|o| o.x)),
                    );
                }
            }
            g.finish();
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = lesson_ideal, peers
}
criterion_main!(benches);

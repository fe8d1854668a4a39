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
//! The regularized lesson with the stiff methods, group
//! `peers/lesson_tanh_bdf`: `WorkedModelTanh` (vs = 0.02) by filippov's
//! `solve_stiff` with Ros4 and Rodas5P (analytic Jacobian through
//! `filippov_peers::TanhWithJacobian`, and forward differences) against
//! diffsol 0.20's BDF (`rhs_implicit` with the analytic Jacobian-vector
//! product, `filippov_peers::diffsol_bdf_lesson`), rtol 1e-4 … 1e-10,
//! `atol = rtol·1e-2`, error at t = 20 against DOP853 at rtol 1e-13; the
//! interleaved A/B prints `RATIO` lines (each time and its ratio to BDF,
//! and the fastest filippov run at equal or better error): `cargo bench -p
//! filippov-peers --bench peers -- lesson_tanh_bdf`.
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
use filippov_peers::{
    Outcome as IdealOutcome, StiffOutcome, diffsol_bdf_lesson, diffsol_lesson, filippov_lesson, filippov_stiff_lesson,
    lesson_reference, tanh_reference,
};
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

/// One stiff run of the regularized lesson: a filippov method (analytic
/// Jacobian or differences) or diffsol's BDF, at a tolerance.
#[derive(Clone, Copy)]
struct StiffRun {
    /// `None`: diffsol's BDF.
    method: Option<Method>,
    analytic: bool,
    rtol: f64,
}

impl StiffRun {
    fn name(&self) -> String {
        match self.method {
            None => "DiffsolBdf".into(),
            Some(m) => format!("{}{}", m.name(), if self.analytic { "" } else { "-fd" }),
        }
    }
    fn run(&self, model: &WorkedModelTanh) -> Result<StiffOutcome, String> {
        match self.method {
            None => diffsol_bdf_lesson(model, self.rtol),
            Some(m) => filippov_stiff_lesson(model, m, self.analytic, self.rtol),
        }
    }
}

/// The regularized lesson (`WorkedModelTanh`, vs = 0.02) with the stiff
/// methods: filippov's Ros4 and Rodas5P (the model's analytic Jacobian, and
/// forward differences) against diffsol's BDF (analytic Jacobian-vector
/// product), rtol 1e-4 … 1e-10, atol = rtol·1e-2, error at t = 20 against
/// DOP853 at rtol 1e-13. Work and error printed (`WP lesson_tanh_bdf`).
/// At equal error: for each BDF run, the loosest rtol of a half-decade
/// sweep (1e-3 … 1e-11) at which each filippov method (analytic Jacobian)
/// has an error at most BDF's (`MATCH` lines). Then an interleaved A/B of
/// all of them (rounds of each back to back, thread CPU time): `RATIO`
/// lines give each median time and its median per-round ratio to BDF.
/// Criterion then times the analytic-Jacobian runs at BDF's rtol, the
/// matched ones and BDF.
fn lesson_tanh_bdf(c: &mut Criterion) {
    let model = WorkedModelTanh::default();
    let reference = tanh_reference(&model);
    let err = |o: &StiffOutcome| (o.x[0] - reference[0]).abs().max((o.x[1] - reference[1]).abs());
    let analytic = [Method::Ros4, Method::Rodas5P];
    // the half-decade sweep of the analytic-Jacobian runs, loosest first
    let sweep: Vec<(Method, f64, f64)> = analytic
        .iter()
        .flat_map(|&m| (6..=22).map(move |k| (m, 10f64.powf(-(k as f64) / 2.0))))
        .filter_map(|(m, rtol)| {
            let run = StiffRun { method: Some(m), analytic: true, rtol };
            run.run(&model).ok().map(|o| (m, rtol, err(&o)))
        })
        .collect();
    let mut g = c.benchmark_group("peers/lesson_tanh_bdf");
    for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
        let bdf = StiffRun { method: None, analytic: true, rtol };
        let mut runs = vec![bdf];
        for m in analytic {
            for a in [true, false] {
                runs.push(StiffRun { method: Some(m), analytic: a, rtol });
            }
        }
        let mut errs = Vec::new();
        for r in &runs {
            match r.run(&model) {
                Ok(o) => {
                    errs.push(err(&o));
                    println!(
                        "WP lesson_tanh_bdf rtol={rtol:.0e} {}: err={:.3e} fevals={} jac={} lu={} steps={} rejected={} newton_fails={}",
                        r.name(),
                        err(&o),
                        o.fevals,
                        o.jac_evals,
                        o.factorizations,
                        o.steps,
                        o.rejected,
                        o.newton_fails
                    );
                }
                Err(e) => {
                    errs.push(f64::INFINITY);
                    println!("WP lesson_tanh_bdf rtol={rtol:.0e} {}: FAILED ({e})", r.name());
                }
            }
        }
        // equal error: each method's loosest swept rtol with error ≤ BDF's
        let n_same = runs.len();
        for m in analytic {
            if let Some(&(_, r, e)) = sweep.iter().find(|&&(sm, _, e)| sm == m && e <= errs[0]) {
                let run = StiffRun { method: Some(m), analytic: true, rtol: r };
                let o = run.run(&model).expect("swept run");
                println!(
                    "MATCH lesson_tanh_bdf rtol={rtol:.0e} (BDF err {:.3e}): {} at rtol {r:.2e}: err={e:.3e} fevals={} jac={} lu={} steps={} rejected={}",
                    errs[0],
                    m.name(),
                    o.fevals,
                    o.jac_evals,
                    o.factorizations,
                    o.steps,
                    o.rejected
                );
                runs.push(run);
                errs.push(e);
            }
        }
        // interleaved: each round times a batch of every run back to back
        let (rounds, batch) = (11, if rtol < 1e-9 { 3 } else { 8 });
        let mut times = vec![Vec::with_capacity(rounds); runs.len()];
        let mut ratios = vec![Vec::with_capacity(rounds); runs.len()];
        for _ in 0..rounds {
            let mut round = vec![0.0; runs.len()];
            for (i, r) in runs.iter().enumerate() {
                let t0 = thread_cpu();
                for _ in 0..batch {
                    black_box(r.run(black_box(&model)).ok());
                }
                round[i] = (thread_cpu() - t0).as_secs_f64() / batch as f64;
                times[i].push(round[i]);
            }
            for i in 0..runs.len() {
                ratios[i].push(round[i] / round[0]);
            }
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let med_t: Vec<f64> = times.iter_mut().map(median).collect();
        let med_r: Vec<f64> = ratios.iter_mut().map(median).collect();
        for (i, r) in runs.iter().enumerate() {
            let tag = if i < n_same { "same rtol" } else { "equal error" };
            println!(
                "RATIO lesson_tanh_bdf rtol={rtol:.0e} {tag}: {} at rtol {:.2e}: {:.1} us, err {:.3e}, /bdf {:.3} (median of {rounds} rounds of {batch})",
                r.name(),
                r.rtol,
                med_t[i] * 1e6,
                errs[i],
                med_r[i]
            );
        }
        let best = (1..runs.len()).filter(|&i| errs[i] <= errs[0]).min_by(|&a, &b| med_r[a].total_cmp(&med_r[b]));
        if let Some(i) = best {
            println!(
                "BEST lesson_tanh_bdf rtol={rtol:.0e}: {} at rtol {:.2e} (err {:.3e} ≤ BDF's {:.3e}): {:.3}× BDF's time",
                runs[i].name(),
                runs[i].rtol,
                errs[i],
                errs[0],
                med_r[i]
            );
        }
        for (i, r) in runs.iter().enumerate() {
            if !r.analytic {
                continue;
            }
            let id = if i < n_same { format!("{rtol:.0e}") } else { format!("{rtol:.0e}-matched-{:.1e}", r.rtol) };
            let r = *r;
            g.bench_function(BenchmarkId::new(r.name(), id), |b| b.iter(|| r.run(black_box(&model)).map(|o| o.x)));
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
    targets = lesson_ideal, lesson_tanh_bdf, peers
}
criterion_main!(benches);

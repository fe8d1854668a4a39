//! What the stepping API costs: the same run through `solve`, through a
//! `Run` driven one step at a time by the caller, with an observer, and
//! ended by a stop condition instead of an end time.
//!
//! ```text
//! cargo bench --bench stepping
//! ```
//!
//! `solve` is itself a `Run` driven to its end, so `solve` and `step_loop`
//! do the same work; the ratio says what the caller's loop adds. The
//! before/after cost of the refactor is measured against the previous
//! commit with the `lesson` and `event_cost` benches (docs/benchmarks.md).

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use filippov::{Advance, Control, Direction, Method, Options, Run, detect_period, fraction_of, solve};
use filippov_problems::{CoulombOscillator, TwoMassBelt, WorkedModel, WorkedModelTanh};
use nalgebra::SVector;

fn belt() -> CoulombOscillator {
    CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, 0.2)
}

/// The belt's stick–slip period (amplitude Fs − Fc = 0.5 about Fc, belt 0.2).
fn belt_period() -> f64 {
    2.0 * (PI - (0.5f64 / 0.2).atan()) + 2.0 * 0.5 / 0.2
}

fn stepping(c: &mut Criterion) {
    let lesson = WorkedModel::default();
    let x0 = SVector::from(WorkedModelTanh::X0);
    let lesson_opts = Options::default().rtol(1e-8).atol(1e-10);
    let belt = belt();
    let belt_x0 = SVector::from([0.0, 0.2]);
    let belt_opts = Options::default().rtol(1e-10).atol(1e-12);
    let belt_end = 5.0 + 100.0 * belt_period();

    let mut g = c.benchmark_group("stepping");
    for (name, model, x0, opts, t_end) in
        [("lesson", &lesson as &dyn Any2, x0, &lesson_opts, 20.0), ("belt", &belt, belt_x0, &belt_opts, belt_end)]
    {
        g.bench_function(format!("{name}/solve"), |b| b.iter(|| model.solve(black_box(x0), opts, t_end)));
        g.bench_function(format!("{name}/step_loop"), |b| b.iter(|| model.step_loop(black_box(x0), opts, t_end)));
        g.bench_function(format!("{name}/observer"), |b| b.iter(|| model.observed(black_box(x0), opts, t_end)));
    }
    // 100 cycles ended by counting the crossings of x = Fc (rising) instead
    // of an end time: the same run, the condition evaluated at every step
    g.bench_function("belt/stop_after_crossings", |b| {
        b.iter(|| {
            let mut run = Run::new(&belt, Method::Dop853, (0.0, 1e6), black_box(belt_x0), &belt_opts).unwrap();
            run.stop_after_crossings(|_, x| x[0] - 0.5, Direction::Rising, 101);
            run.run_to_end().unwrap();
            run.finish().unwrap().stats
        })
    });
    g.finish();

    // what the analysis of a finished 600 s run costs against the run (the
    // two-block study of examples/stick_slip_2dof.rs): stick intervals and
    // stuck fractions of both contacts, a section with its period, the
    // mode at one instant, the extrema of x1 over the second half
    let two = TwoMassBelt::study(0.2);
    let dense = Options::default().rtol(1e-10).atol(1e-12).dense_output(true);
    let x0 = SVector::<f64, 4>::zeros(); // both stuck (velocities relative to the belt)
    let run = || solve(&two, Method::Dopri5, (0.0, 600.0), x0, &dense).unwrap();
    let sol = run();
    let mut g = c.benchmark_group("analysis");
    g.bench_function("two_mass_belt_600s/solve", |b| b.iter(|| black_box(run()).stats.steps));
    g.bench_function("two_mass_belt_600s/analysis", |b| {
        b.iter(|| {
            let window = (300.0, 600.0);
            let stuck = [1, 2].map(|k| fraction_of(&sol.stick_intervals(two.slip(k)), window));
            let up = sol.section(|_, x| x[1] + 0.1, Direction::Rising);
            let period = detect_period(&up, 1e-6);
            let mode = sol.mode_at(450.0);
            let ext = sol.extrema(|_, x| x[0], |_, x| x[1] + 0.2, window);
            black_box((stuck, period, mode, ext))
        })
    });
    g.finish();
}

/// The three ways of driving one model (a trait object only to loop over
/// two model types in the bench; each run is monomorphised on its model).
trait Any2 {
    fn solve(&self, x0: SVector<f64, 2>, opts: &Options, t_end: f64) -> usize;
    fn step_loop(&self, x0: SVector<f64, 2>, opts: &Options, t_end: f64) -> usize;
    fn observed(&self, x0: SVector<f64, 2>, opts: &Options, t_end: f64) -> usize;
}

impl<M: filippov::Model<N = nalgebra::Const<2>>> Any2 for M {
    fn solve(&self, x0: SVector<f64, 2>, opts: &Options, t_end: f64) -> usize {
        solve(self, Method::Dop853, (0.0, t_end), x0, opts).unwrap().stats.steps
    }
    fn step_loop(&self, x0: SVector<f64, 2>, opts: &Options, t_end: f64) -> usize {
        let mut run = Run::new(self, Method::Dop853, (0.0, t_end), x0, opts).unwrap();
        let mut events = 0;
        loop {
            match run.step().unwrap() {
                Advance::Event { events: e, .. } => events += e.len(),
                Advance::Ended(_) => break,
                _ => {}
            }
        }
        run.finish().unwrap().stats.steps + events
    }
    fn observed(&self, x0: SVector<f64, 2>, opts: &Options, t_end: f64) -> usize {
        let mut run = Run::new(self, Method::Dop853, (0.0, t_end), x0, opts).unwrap();
        let mut max_x = f64::NEG_INFINITY;
        run.observe(|run, _| {
            max_x = max_x.max(run.x()[0]);
            Control::Continue
        });
        run.run_to_end().unwrap();
        run.finish().unwrap().stats.steps
    }
}

criterion_group!(benches, stepping);
criterion_main!(benches);

//! The 40-run sweep of issue 16's two-mass belt study (belt speed 0.1 to
//! 1.0, 600 s each, analysed after a 300 s transient: stuck fraction of
//! block 1, amplitude of x1, the stick onsets of block 1 and their period)
//! on 1 and on 2 threads.
//!
//! ```text
//! cargo bench -p filippov-benches --bench sweep
//! ```

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use filippov::{EventKind, Measure, Method, Options, Section, Summary, Sweep, linspace, solve};
use filippov_problems::TwoMassBelt;
use nalgebra::SVector;

fn study(threads: usize, speeds: &[f64]) -> Vec<Summary> {
    let opts = Options::default().rtol(1e-8).atol(1e-10).dense_output(true);
    Sweep::new()
        .threads(threads)
        .run(speeds, |&vb| {
            let model = TwoMassBelt::study(vb);
            let slip = model.slip(1);
            let r = solve(&model, Method::Dopri5, (0.0, 600.0), SVector::zeros(), &opts);
            Measure::new(0)
                .transient(300.0)
                .stuck(slip)
                .section(Section::Events { guard: slip, kind: EventKind::StickBegin })
                .period_rtol(1e-5)
                .summarize(&r)
        })
        .into_iter()
        .map(|r| r.expect("no panic"))
        .collect()
}

fn sweep(c: &mut Criterion) {
    let speeds = linspace(0.1, 1.0, 40).unwrap();
    let rows = study(1, &speeds);
    let periodic = rows.iter().filter(|s| s.period.is_some()).count();
    let stick_slip = rows.iter().filter(|s| s.stuck_fraction.is_some_and(|f| f > 0.0)).count();
    println!("40 runs: {stick_slip} with stick-slip after the transient, {periodic} periodic");
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(10));
    for threads in [1usize, 2] {
        g.bench_with_input(BenchmarkId::new("belt2_40_runs", threads), &threads, |b, &n| {
            b.iter(|| black_box(study(n, &speeds)));
        });
    }
    g.finish();
}

criterion_group!(benches, sweep);
criterion_main!(benches);

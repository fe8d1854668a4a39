//! Solution output: grids, CSV trace format, run-time-sized states.

use filippov::problems::{Oscillator, OscillatorBank};
use filippov::{Method, Options, solve};
use nalgebra::{DVector, SVector};

#[test]
fn csv_trace_has_lesson_header_and_round_trips() {
    let model = Oscillator { omega: 1.0 };
    let opts = Options::default().rtol(1e-9).uniform_grid(0.0, 2.0, 0.5);
    let sol = solve(model, Method::Dopri5, (0.0, 2.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    let mut buf = Vec::new();
    sol.write_csv_to(&mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,x,xdot"));
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let rows: Vec<[f64; 3]> = rdr.deserialize().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 5);
    for (row, (t, x)) in rows.iter().zip(sol.t.iter().zip(&sol.x)) {
        // shortest round-trip float formatting: bit-exact
        assert_eq!(row[0], *t);
        assert_eq!(row[1], x[0]);
        assert_eq!(row[2], x[1]);
    }
}

#[test]
fn csv_file_write_reports_bad_path() {
    let model = Oscillator { omega: 1.0 };
    let sol = solve(model, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
    let e = sol.write_csv("/nonexistent-dir/x.csv").unwrap_err();
    assert!(matches!(e, filippov::Error::Output { .. }));
    let dir = std::env::temp_dir().join(format!("filippov-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("trace.csv");
    sol.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().count(), sol.len() + 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn without_grid_every_accepted_step_is_recorded() {
    let model = Oscillator { omega: 1.0 };
    let sol = solve(model, Method::Dop853, (0.0, 5.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
    assert_eq!(sol.len(), sol.stats.steps + 1);
    assert_eq!(sol.t[0], 0.0);
    assert_eq!(*sol.t.last().unwrap(), 5.0);
    assert!(sol.t.windows(2).all(|w| w[1] > w[0]));
    // no dense output was needed: DOP853 spends exactly 12 evaluations per
    // accepted step, 11 per rejected one, plus 2 to start (f0 and the
    // starting-step probe)
    let s = sol.stats;
    assert_eq!(s.dense_evals, 0);
    assert_eq!(s.rhs_evals, 2 + 12 * s.steps + 11 * s.rejected);
}

#[test]
fn dopri5_evaluation_count_is_fsal() {
    let model = Oscillator { omega: 1.0 };
    let opts = Options::default().uniform_grid(0.0, 5.0, 0.01);
    let sol = solve(model, Method::Dopri5, (0.0, 5.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    let s = sol.stats;
    assert_eq!(s.rhs_evals, 2 + 6 * (s.steps + s.rejected));
    assert_eq!(sol.len(), 501);
}

#[test]
fn dynamic_and_static_states_agree() {
    // The same oscillators, as one Dyn state and as separate SVector runs.
    let bank = OscillatorBank { n: 4 };
    let mut x0 = DVector::zeros(8);
    for i in 0..4 {
        x0[2 * i] = 1.0 + i as f64;
    }
    let opts = Options::default().rtol(1e-10).atol(1e-12).uniform_grid(0.0, 3.0, 0.1);
    let dyn_sol = solve(bank, Method::Dop853, (0.0, 3.0), x0, &opts).unwrap();
    assert_eq!(dyn_sol.names[..2], ["x0", "v0"]);
    for i in 0..4 {
        let w = bank.omega(i);
        let model = Oscillator { omega: w };
        for (t, x) in dyn_sol.t.iter().zip(&dyn_sol.x) {
            let exact = model.exact(*t, 1.0 + i as f64, 0.0);
            assert!((x[2 * i] - exact[0]).abs() < 1e-8, "block {i} at t = {t}");
        }
    }
}

#[test]
fn grid_point_at_t0_and_repeated_points() {
    let model = Oscillator { omega: 1.0 };
    let opts = Options::default().grid(vec![0.0, 0.0, 0.3, 0.3, 1.0]);
    let sol = solve(model, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    assert_eq!(sol.t, vec![0.0, 0.0, 0.3, 0.3, 1.0]);
    assert_eq!(sol.x[0], SVector::from([1.0, 0.0]));
    assert_eq!(sol.x[2], sol.x[3]);
}

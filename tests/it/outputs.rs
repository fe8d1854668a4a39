//! Output files: the CSV trace and event log formats, writes that fail
//! (path named, the I/O error as source, the target untouched, no
//! temporary file left), the docs examples writing only into temporary
//! directories.

use std::error::Error as StdError;

use crate::common::solve;
use filippov::{Error, EventStates, Method, Options, OutputError};
use filippov_problems::{CoulombOscillator, Oscillator, SlidingModeController};
use nalgebra::SVector;

use crate::common::*;

#[test]
fn csv_trace_has_lesson_header_and_round_trips() {
    let model = Oscillator { omega: 1.0 };
    let opts = Options::default().rtol(1e-9).uniform_grid(0.0, 2.0, 0.5);
    let sol = solve(&model, Method::Dopri5, (0.0, 2.0), SVector::from([1.0, 0.0]), &opts).unwrap();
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
    let sol = solve(&model, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
    let e = sol.write_csv("/nonexistent-dir/x.csv").unwrap_err();
    assert!(matches!(filippov::Error::from(e), filippov::Error::Output(_)));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trace.csv");
    sol.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().count(), sol.len() + 1);
}

/// The io::Error somewhere in an error's source chain.
fn io_source<'a>(e: &'a (dyn std::error::Error + 'static)) -> Option<&'a std::io::Error> {
    let mut cur = e.source();
    while let Some(s) = cur {
        if let Some(io) = s.downcast_ref::<std::io::Error>() {
            return Some(io);
        }
        cur = s.source();
    }
    None
}

#[test]
fn output_errors_name_the_path_and_keep_the_io_error_as_source() {
    let model = Oscillator { omega: 1.0 };
    let sol = solve(&model, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
    for e in [
        sol.write_csv("/nonexistent-dir/x.csv").unwrap_err(),
        sol.write_events_csv("/nonexistent-dir/x.csv").unwrap_err(),
    ] {
        assert_eq!(e.path(), std::path::Path::new("/nonexistent-dir/x.csv"));
        assert_eq!(e.io_error().kind(), std::io::ErrorKind::NotFound);
        assert!(e.to_string().contains("/nonexistent-dir/x.csv"), "{e}");
        let io = io_source(&e).expect("an io::Error in the source chain");
        assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
    }
}

#[test]
fn a_failed_write_leaves_the_target_untouched_and_no_temporary_file() {
    // The rename onto an existing directory fails after all the data was
    // written: the directory stays as it was and the temporary file is gone.
    let model = Oscillator { omega: 1.0 };
    let sol = solve(&model, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("taken");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("keep"), "old").unwrap();
    let e = sol.write_csv(&target).unwrap_err();
    assert!(e.to_string().contains("taken"), "{e}");
    assert!(io_source(&e).is_some());
    assert_eq!(std::fs::read_to_string(target.join("keep")).unwrap(), "old");
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["taken"], "no temporary file left");
    // an existing file is replaced only by a complete one
    let file = dir.path().join("trace.csv");
    std::fs::write(&file, "old").unwrap();
    sol.write_csv(&file).unwrap();
    assert_eq!(std::fs::read_to_string(&file).unwrap().lines().count(), sol.len() + 1);
}

#[test]
fn docs_examples_write_only_into_temporary_directories() {
    // `cargo test` runs the README's and the guide's examples: none may
    // write into the working directory (a literal relative path).
    let root = env!("CARGO_MANIFEST_DIR");
    for doc in ["README.md", "docs/guide.md"] {
        let text = std::fs::read_to_string(format!("{root}/{doc}")).unwrap();
        for call in ["write_csv(\"", "write_events_csv(\"", "File::create(\"", "line_plot(\""] {
            assert!(!text.contains(call), "{doc} writes into the working directory: {call}");
        }
    }
}

#[test]
fn event_log_csv_has_the_documented_columns() {
    let model = SlidingModeController::new(1.0, 1.0);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
    let mut buf = Vec::new();
    sol.write_events_csv_to(&mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,guard,kind,name,side_before,side_after,x1,x2"));
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&row[1..6], &["0", "slide_begin", "s", "+", "s"]);
}

/// The events CSV header must not depend on whether any event happened:
/// with `EventStates::Never` a run with events has no state columns, and
/// a run without events should not either.
#[test]
fn events_csv_header_does_not_depend_on_whether_events_happened() {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.3, 0.3, 0.0);
    let o = opts().event_states(EventStates::Never);
    let header = |t_end: f64| {
        let sol = solve(&model, Method::Dopri5, (0.0, t_end), SVector::from([1.0, 0.0]), &o).unwrap();
        let mut csv = Vec::new();
        sol.write_events_csv_to(&mut csv).unwrap();
        (sol.events.len(), String::from_utf8(csv).unwrap().lines().next().unwrap().to_string())
    };
    let (n_short, h_short) = header(0.01);
    let (n_long, h_long) = header(10.0);
    assert_eq!(n_short, 0);
    assert!(n_long > 0);
    assert_eq!(h_short, h_long);
}

#[test]
fn output_error_chains_to_the_io_error_through_every_wrapper() {
    let sol = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 1.0), x0(), &opts()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no/such/dir/trace.csv");
    let e: OutputError = sol.write_csv(&path).unwrap_err();
    assert_eq!(e.path(), path.as_path());
    assert!(e.to_string().contains("trace.csv"), "{e}");
    let io = e.source().and_then(|s| s.downcast_ref::<std::io::Error>()).expect("io source");
    assert_eq!(io.kind(), e.io_error().kind());
    // through the top-level Error (transparent) and a Box<dyn Error>
    let top: Error = e.clone().into();
    assert_eq!(top.to_string(), e.to_string());
    let chain_has_io = |mut err: &(dyn StdError + 'static)| loop {
        if err.downcast_ref::<std::io::Error>().is_some() {
            return true;
        }
        match err.source() {
            Some(s) => err = s,
            None => return false,
        }
    };
    assert!(chain_has_io(&top), "Error::Output loses the io::Error");
    let boxed: Box<dyn StdError + Send + Sync> = Box::new(top);
    assert!(chain_has_io(&*boxed));
    // events CSV too, and no temporary left behind
    let e2 = sol.write_events_csv(dir.path().join("missing/ev.csv")).unwrap_err();
    assert!(e2.source().is_some());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "a temporary was left behind");
}

#[test]
fn the_source_of_an_output_error_is_the_io_error() {
    let sol = solve(osc(), Method::Dopri5, (0.0, 1.0), x0(), &Options::default()).unwrap();
    let e = sol.write_csv("/nonexistent-dir/x.csv").unwrap_err();
    assert_eq!(e.path(), std::path::Path::new("/nonexistent-dir/x.csv"));
    assert!(e.to_string().starts_with("cannot write /nonexistent-dir/x.csv"), "{e}");
    let io = e.source().and_then(|s| s.downcast_ref::<std::io::Error>()).expect("an io::Error source");
    assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
    assert_eq!(e.io_error().kind(), std::io::ErrorKind::NotFound);
    // through the library error the chain is the same (transparent)
    let top: filippov::Error = e.clone().into();
    assert_eq!(top.to_string(), e.to_string());
    let io = top.source().and_then(|s| s.downcast_ref::<std::io::Error>()).expect("an io::Error source");
    assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
    assert_eq!(top, filippov::Error::Output(e));
}

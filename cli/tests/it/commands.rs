//! The `filippov` binary: catalogue, single runs, the comparison job, and
//! one-line errors (never a panic) on bad input.

use std::process::Command;

/// Runs the binary: (exit code, stdout, stderr).
pub(crate) fn filippov(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_filippov")).args(args).output().expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A temporary directory, removed when the test ends (pass or fail).
fn tmpdir() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("filippov-cli-").tempdir().unwrap()
}

/// Exactly one line on stderr, `error: ...`, and a non-zero exit.
fn one_line_error(args: &[&str]) -> String {
    let (code, _, err) = filippov(args);
    assert!(code != 0 && code != 101, "{args:?}: exit {code}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: {err}");
    assert!(lines[0].starts_with("error: "), "{args:?}: {err}");
    lines[0].to_string()
}

#[test]
fn models_lists_the_catalogue() {
    let (code, out, _) = filippov(&["models"]);
    assert_eq!(code, 0);
    for m in ["lesson", "coulomb", "stribeck-belt", "relay", "smc", "pendulum"] {
        assert!(out.contains(&format!("{m}:")), "{m} missing");
    }
    assert!(out.contains("states: x, xdot"));
}

#[test]
fn simulate_writes_trace_events_plot_and_stats() {
    let dir = tmpdir();
    let tmp = |name: &str| dir.path().join(name);
    let (traj, events, plot) = (tmp("traj.csv"), tmp("events.csv"), tmp("plot.svg"));
    let args = [
        "--t-end",
        "20",
        "--method",
        "dop853",
        "--out",
        traj.to_str().unwrap(),
        "--events",
        events.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
        "--stats",
    ];
    let (code, _, err) = filippov(&[crate::plots::STICK_SLIP_BELT, &args].concat());
    assert_eq!(code, 0, "{err}");
    let trace = std::fs::read_to_string(&traj).unwrap();
    assert!(trace.starts_with("t,x,xdot\n"));
    let log = std::fs::read_to_string(&events).unwrap();
    assert!(log.starts_with("t,guard,kind,"));
    // Fs > Fc: a set-valued friction surface sticks and slips
    assert!(log.contains(",stick_end,") && log.contains(",stick_begin,") && !log.contains(",slide_"));
    assert!(std::fs::read_to_string(&plot).unwrap().starts_with("<svg"));
    let json = err.lines().find(|l| l.starts_with('{')).expect("stats JSON on stderr");
    for key in ["\"rhs_evals\"", "\"steps\"", "\"rejected\"", "\"events\"", "\"wall_s\""] {
        assert!(json.contains(key), "{key} in {json}");
    }
}

#[test]
fn naive_switching_chatters_where_the_block_sticks() {
    // The ideal run sticks at t = 0.88695; evaluating sgn(v) live, the step
    // controller chatters there and the step budget runs out at that time.
    let dir = tmpdir();
    let traj = dir.path().join("naive.csv");
    let (code, _, err) = filippov(&[
        "simulate",
        "lesson",
        "--switching",
        "naive",
        "--max-steps",
        "20000",
        "--out",
        traj.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("too many steps"), "{err}");
    let t: f64 =
        err.split("at t = ").nth(1).and_then(|s| s.split_whitespace().next()).and_then(|s| s.parse().ok()).unwrap();
    assert!((t - 0.887).abs() < 0.01, "chatters at t = {t}");
    // and the trajectory up to there was written
    assert!(std::fs::read_to_string(&traj).unwrap().lines().count() > 100);
}

#[test]
fn simulate_on_a_grid_with_each_semantics() {
    let dir = tmpdir();
    for sw in ["exact", "tanh:1e-3"] {
        let traj = dir.path().join(format!("grid-{sw}.csv").replace(':', "_"));
        let (code, _, err) =
            filippov(&["simulate", "lesson", "--grid", "0.5", "--switching", sw, "--out", traj.to_str().unwrap()]);
        assert_eq!(code, 0, "{sw}: {err}");
        assert_eq!(std::fs::read_to_string(&traj).unwrap().lines().count(), 1 + 41, "{sw}");
    }
}

#[test]
fn bad_input_is_a_one_line_error() {
    let cases: &[&[&str]] = &[
        &["simulate", "nosuchmodel"],
        &["simulate", "lesson", "--set", "nosuch=1"],
        &["simulate", "lesson", "--set", "m=abc"],
        &["simulate", "lesson", "--set", "m=inf"],
        &["simulate", "lesson", "--set", "m=-1"],
        &["simulate", "lesson", "--init", "y=1"],
        &["simulate", "lesson", "--rtol", "0"],
        &["simulate", "lesson", "--t-end=-1"],
        &["simulate", "lesson", "--t-end", "x"],
        &["simulate"],
        &["frobnicate"],
        &["simulate", "lesson", "--method", "euler"],
        &["simulate", "lesson", "--switching", "tanh:-1"],
        &["simulate", "lesson", "--method", "rk4"],
        &["simulate", "coulomb", "--set", "Fc=1", "--set", "Fs=0.5"],
        &["compare", "lesson", "--eps", "1e-2,x"],
    ];
    for args in cases {
        let (code, _, err) = filippov(args);
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{args:?}: {err}");
        assert!(lines[0].starts_with("error: "), "{args:?}: {err}");
    }
}

#[test]
fn compare_prints_the_table_and_writes_its_files() {
    let tmp = tmpdir();
    let dir = tmp.path().join("compare");
    let (code, out, err) =
        filippov(&["compare", "lesson", "--eps", "1e-2,1e-3,1e-4", "--out-dir", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("ideal"), "{out}");
    for f in ["ideal.csv", "ideal_events.csv", "compare.csv", "traces.svg", "phase.svg", "error.svg"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // the regularized model converges to the ideal one at first order in ε
    let table = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    let orders: Vec<f64> = table.lines().skip(1).filter_map(|l| l.split(',').nth(3)?.parse().ok()).collect();
    assert_eq!(orders.len(), 4, "explicit and stiff rows: {table}");
    for o in orders {
        assert!(o > 0.7 && o < 1.3, "order {o} in {table}");
    }
}

#[test]
fn the_grid_always_ends_on_t_end() {
    let dir = tmpdir();
    for (dt, times) in [("7", vec![0.0, 7.0, 14.0, 20.0]), ("100", vec![0.0, 20.0])] {
        let path = dir.path().join(format!("g{dt}.csv"));
        let (code, _, err) = filippov(&["simulate", "lesson", "--grid", dt, "--out", path.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
        let text = std::fs::read_to_string(&path).unwrap();
        let t: Vec<f64> = text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
        assert_eq!(t, times, "--grid {dt}");
    }
    // printed result: the state at t_end, not the initial one
    let (code, out, _) = filippov(&["simulate", "lesson", "--grid", "100"]);
    assert_eq!(code, 0);
    assert!(out.starts_with("t = 20: "), "{out}");
}

#[test]
fn unreasonable_grids_are_one_line_errors_with_their_size() {
    for args in [
        &["simulate", "lesson", "--grid", "1e-300"][..],
        &["simulate", "stribeck-belt", "--grid", "3", "--t-end", "1e308"],
        &["simulate", "relay", "--grid", "1e-12"],
    ] {
        let line = one_line_error(args);
        assert!(line.contains("output grid invalid") && line.contains(" points"), "{args:?}: {line}");
    }
}

#[test]
fn negative_values_get_the_real_reason() {
    for (flag, value, says) in [
        ("--t-end", "-1", "t-end = -1"),
        ("--grid", "-1", "grid = -1"),
        ("--rtol", "-1", "rtol = -1"),
        ("--atol", "-1e-9", "atol = -1e-9"),
        ("--h", "-0.1", "h = -0.1"),
        ("--max-steps", "-1", "max-steps = -1"),
        ("--max-steps", "0", "max-steps = 0"),
    ] {
        for args in [vec!["simulate", "lesson", flag, value], vec!["simulate", "lesson", &format!("{flag}={value}")]] {
            let line = one_line_error(&args);
            assert!(line.contains(says) && !line.contains("unexpected argument"), "{args:?}: {line}");
        }
    }
    let line = one_line_error(&["compare", "lesson", "--eps", "-1e-3"]);
    assert!(line.contains("eps = -0.001 must be positive"), "{line}");
    let line = one_line_error(&["compare", "lesson", "--rtol", "-1"]);
    assert!(line.contains("rtol = -1"), "{line}");
}

#[test]
fn without_a_subcommand_the_help_is_printed_and_the_exit_is_not_zero() {
    let (code, out, err) = filippov(&[]);
    assert_eq!(code, 2);
    let text = format!("{out}{err}");
    assert!(text.contains("Usage: filippov <COMMAND>") && text.contains("simulate"), "{text}");
    assert!(!text.contains("error: Event-driven"), "{text}");
}

#[test]
fn a_failed_run_reports_the_solver_error_and_every_output_failure() {
    let dir = tmpdir();
    let events = dir.path().join("events.csv");
    let line = one_line_error(&[
        "simulate",
        "lesson",
        "--max-steps",
        "10",
        "--out",
        "/missing/x.csv",
        "--events",
        events.to_str().unwrap(),
    ]);
    assert!(line.contains("too many steps"), "{line}");
    assert!(line.contains("cannot write /missing/x.csv") && line.contains("No such file"), "{line}");
    assert!(!line.contains("trajectory up to the failure written"), "{line}");
    // what could be written was
    assert!(std::fs::read_to_string(&events).unwrap().starts_with("t,guard,kind,"));
    // without --out nothing claims a trajectory was written
    let line = one_line_error(&["simulate", "lesson", "--max-steps", "10"]);
    assert!(!line.contains("written"), "{line}");
    // with --out it was, and says so
    let out = dir.path().join("x.csv");
    let line = one_line_error(&["simulate", "lesson", "--max-steps", "10", "--out", out.to_str().unwrap()]);
    assert!(line.contains("(trajectory up to the failure written)"), "{line}");
    assert!(std::fs::read_to_string(&out).unwrap().lines().count() > 2);
}

#[test]
fn a_plot_of_a_run_that_failed_at_the_start_keeps_the_solver_error() {
    let dir = tmpdir();
    let plot = dir.path().join("p.svg");
    let line = one_line_error(&["simulate", "lesson", "--init", "x=1e300", "--plot", plot.to_str().unwrap()]);
    assert!(line.contains("non-finite derivative"), "{line}");
    assert!(!line.contains("nothing to plot"), "{line}");
    assert!(std::fs::read_to_string(&plot).unwrap().starts_with("<svg"), "an (empty) plot is written");
    let line = one_line_error(&["simulate", "lesson", "--init", "x=1e300", "--plot", "/missing/p.svg"]);
    assert!(line.contains("non-finite derivative") && line.contains("cannot write /missing/p.svg"), "{line}");
}

#[test]
fn numbers_print_compactly() {
    let (code, out, _) = filippov(&["simulate", "lesson", "--t-end", "1e-300"]);
    assert_eq!(code, 0);
    assert!(out.starts_with("t = 1e-300: x = 0.4, xdot = "), "{out}");
    assert!(out.len() < 80, "{out}");
    let (code, out, _) =
        filippov(&["simulate", "pendulum", "--init", "theta=-8157615254776150000000000", "--t-end", "1e-9"]);
    assert_eq!(code, 0);
    assert!(out.contains("theta = -8.15761525477615e24"), "{out}");
    let line = one_line_error(&["simulate", "lesson", "--t-end", "-1e-300"]);
    assert!(line.contains("-1e-300") && line.len() < 100, "{line}");
    // the solver's messages too: a subnormal step is below the step floor
    let line = one_line_error(&[
        "simulate",
        "lesson",
        "--method",
        "rk4",
        "--h",
        "1e-310",
        "--t-end",
        "1e-300",
        "--max-steps",
        "5",
    ]);
    assert!(line.contains("step size underflow") && line.contains("h = 1e-310"), "{line}");
    assert!(line.len() < 100, "{line}");
}

#[test]
fn parameters_out_of_their_range_are_refused_with_the_range() {
    let line = one_line_error(&["simulate", "stribeck-belt", "--set", "delta=-1000"]);
    assert!(line.contains("delta = -1000") && line.contains(">= 0"), "{line}");
    for (model, set, range) in [
        ("lesson", "m=0", "> 0"),
        ("lesson", "c=-0.1", ">= 0"),
        ("coulomb", "Fc=-1", ">= 0"),
        ("relay", "omega=-10", "> 0"),
        ("pendulum", "d=-1", ">= 0"),
    ] {
        let line = one_line_error(&["simulate", model, "--set", set]);
        assert!(line.contains(range), "{model} {set}: {line}");
    }
    // the catalogue listing shows each range
    let (_, out, _) = filippov(&["models"]);
    assert!(out.contains("delta") && out.contains("(valid: >= 0)"), "{out}");
}

#[test]
fn compare_with_an_absurd_eps_fails_fast_and_marks_partial_errors() {
    let dir = tmpdir();
    let (code, out, err) =
        filippov(&["compare", "lesson", "--eps", "1e-300", "--out-dir", dir.path().to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let dp5 = out.lines().find(|l| l.starts_with("1e-300") && l.contains("dp5")).expect(&out);
    assert!(dp5.contains("SKIPPED, not run: would need about"), "{dp5}");
    let ros4 = out.lines().find(|l| l.starts_with("1e-300") && l.contains("ros4")).expect(&out);
    assert!(ros4.contains("FAILED") && ros4.contains("e-5*"), "partial max|dx| marked: {ros4}");
    assert!(out.contains("* over the part of the grid reached before the run failed"), "{out}");
    let table = std::fs::read_to_string(dir.path().join("compare.csv")).unwrap();
    assert!(table.lines().next().unwrap().ends_with(",failed,partial"), "{table}");
    assert!(table.lines().any(|l| l.contains("ros4") && l.ends_with(",true")), "{table}");
    // failing fast is a step count: the explicit run is not attempted (0
    // steps), the stiff run stops at its budget, 1000 times the ideal run's
    // steps (at least 100,000)
    let rows: Vec<Vec<&str>> = table.lines().skip(1).map(|l| l.split(',').collect()).collect();
    // (the table writes eps in full decimals: the one eps row per method)
    let steps = |method: &str| -> usize {
        let row = rows.iter().find(|r| r[0] != "ideal" && r[1] == method).unwrap_or_else(|| panic!("{table}"));
        row[5].parse().unwrap()
    };
    let ideal = rows.iter().find(|r| r[0] == "ideal").map(|r| r[5].parse::<usize>().unwrap()).expect(&table);
    assert_eq!(steps("dp5"), 0, "{table}");
    assert!(steps("ros4") <= (1000 * ideal).max(100_000), "{table}");
}

#[test]
fn output_errors_name_the_path() {
    let line = one_line_error(&["compare", "lesson", "--eps", "1e-2", "--out-dir", "/proc/nope/out"]);
    assert!(line.contains("/proc/nope/out"), "{line}");
    let line = one_line_error(&["simulate", "lesson", "--events", "/missing/e.csv"]);
    assert!(line.contains("cannot write /missing/e.csv"), "{line}");
}

/// A write that fails part-way (file size limit: `File too large`, as a
/// full disk would) leaves the old file as it was and no temporary file.
#[cfg(unix)]
#[test]
fn a_write_that_fails_part_way_leaves_no_truncated_file() {
    let dir = tmpdir();
    let target = dir.path().join("traj.csv");
    std::fs::write(&target, "old content\n").unwrap();
    // SIGXFSZ ignored (inherited through exec), so the write gets EFBIG;
    // the limit (in 512- or 1024-byte blocks) is far below the trace size
    let out = Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 8 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_filippov"))
        .args(["simulate", "lesson", "--out", target.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(target.to_str().unwrap()) && err.contains("File too large"), "{err}");
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "old content\n");
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["traj.csv"], "no temporary file left");
}

/// Issue 15 item 15: numbers inside user text (paths, names) are never
/// rewritten; only the numbers the library formats are compacted.
#[test]
fn error_messages_keep_numbers_inside_paths_and_names() {
    let e = one_line_error(&[
        "simulate",
        "pendulum",
        "--t-end",
        "1",
        "--out",
        "/nonexistent-filippov-dir/run_000000000000000001.csv",
    ]);
    assert!(e.contains("/nonexistent-filippov-dir/run_000000000000000001.csv"), "{e}");
    let e = one_line_error(&["simulate", "lesson123456789012345678"]);
    assert!(e.contains("'lesson123456789012345678'"), "{e}");
    assert!(!e.contains("e17"), "{e}");
}

/// The last output line of a run: `t = ...: x = ..., xdot = ...`.
fn final_state(args: &[&str]) -> String {
    let (code, out, err) = filippov(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    out.lines().last().unwrap_or_default().to_string()
}

/// Issue 15 item 16: the lesson's `vs` is the default width of
/// `--semantics tanh`; `tanh:EPS` still sets it explicitly.
#[test]
fn semantics_tanh_defaults_to_the_models_vs() {
    let run = |extra: &[&str]| {
        let mut args = vec!["simulate", "lesson", "--t-end", "5", "--method", "ros4"];
        args.extend_from_slice(extra);
        final_state(&args)
    };
    let default = run(&["--semantics", "tanh"]);
    assert!(default.starts_with("t = 5: x = "), "{default}");
    assert_eq!(default, run(&["--semantics", "tanh:0.02"]));
    let wider = run(&["--set", "vs=0.2", "--semantics", "tanh"]);
    assert_eq!(wider, run(&["--semantics", "tanh:0.2"]));
    assert_ne!(wider, default);
    // an explicit width wins over vs
    assert_eq!(run(&["--set", "vs=0.2", "--semantics", "tanh:0.02"]), default);
    // a model without vs needs the width
    let e = one_line_error(&["simulate", "smc", "--semantics", "tanh"]);
    assert!(e.contains("tanh:EPS"), "{e}");
}

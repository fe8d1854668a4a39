//! The `filippov` binary: catalogue, single runs, the comparison job, and
//! one-line errors (never a panic) on bad input.

use std::process::Command;

fn filippov(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_filippov")).args(args).output().expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("filippov-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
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
    let (traj, events, plot) = (tmp("traj.csv"), tmp("events.csv"), tmp("plot.svg"));
    let (code, _, err) = filippov(&[
        "simulate",
        "coulomb",
        "--set",
        "vb=0.2",
        "--set",
        "Fc=0.5",
        "--set",
        "Fs=1",
        "--init",
        "x=0",
        "--init",
        "xdot=0.2",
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
    ]);
    assert_eq!(code, 0, "{err}");
    let trace = std::fs::read_to_string(&traj).unwrap();
    assert!(trace.starts_with("t,x,xdot\n"));
    let log = std::fs::read_to_string(&events).unwrap();
    assert!(log.starts_with("t,guard,kind,"));
    assert!(log.contains(",slide_end,") && log.contains(",slide_begin,"));
    assert!(std::fs::read_to_string(&plot).unwrap().starts_with("<svg"));
    let json = err.lines().find(|l| l.starts_with('{')).expect("stats JSON on stderr");
    for key in ["\"fevals\"", "\"steps\"", "\"rejected\"", "\"events\"", "\"wall_s\""] {
        assert!(json.contains(key), "{key} in {json}");
    }
}

#[test]
fn naive_switching_chatters_where_the_block_sticks() {
    // The ideal run sticks at t = 0.88695; evaluating sgn(v) live, the step
    // controller chatters there and the step budget runs out at that time.
    let traj = tmp("naive.csv");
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
    for sw in ["exact", "tanh:1e-3"] {
        let traj = tmp(&format!("grid-{sw}.csv").replace(':', "_"));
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
    let dir = tmp("compare");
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

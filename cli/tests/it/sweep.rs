//! `filippov sweep`: the CSV table (columns, one row per run, the
//! closed-form periods of the one-mass belt), the bifurcation diagram (a
//! scatter series), failed runs as rows, and bad input as one-line errors.

use crate::commands::filippov;

fn tmpdir() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("filippov-sweep-").tempdir().unwrap()
}

/// The CSV as (header, rows of cells).
fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().map(|l| l.split(',').map(String::from).collect::<Vec<_>>());
    let header = lines.next().unwrap();
    (header, lines.collect())
}

/// The one-mass belt (m = k = 1, c = 0, Fc = 0.5, Fs = 1) started at rest
/// at x = 0 sticks within its first slip and then repeats the closed-form
/// cycle: period `2π − 2·atan((Fs − Fc)/vb) + 2(Fs − Fc)/vb`, `x` swinging
/// between `Fc ± √((Fs − Fc)² + vb²)`. Every row must have them, in the
/// order of the range; the diagram has one marker per stick onset and no
/// line in the series' colour.
#[test]
fn sweep_writes_one_row_per_run_and_a_scatter_diagram() {
    let dir = tmpdir();
    let (csv, svg) = (dir.path().join("sweep.csv"), dir.path().join("sweep.svg"));
    let args = [
        "sweep",
        "coulomb",
        "--param",
        "vb=0.1:0.4:4",
        "--set",
        "Fc=0.5",
        "--set",
        "Fs=1",
        "--init",
        "x=0",
        "--t-end",
        "80",
        "--transient",
        "30",
        "--rtol",
        "1e-10",
        "--atol",
        "1e-12",
        "--threads",
        "2",
    ];
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--out", csv.to_str().unwrap(), "--plot", svg.to_str().unwrap()]);
    let (code, _, err) = filippov(&all);
    assert_eq!(code, 0, "{err}");
    let (header, rows) = read_csv(&csv);
    assert_eq!(header, ["vb", "events", "stuck_fraction", "amplitude", "period", "failure"]);
    assert_eq!(rows.len(), 4);
    for (row, vb) in rows.iter().zip([0.1, 0.2, 0.3, 0.4]) {
        assert_eq!(row[0].parse::<f64>().unwrap(), vb);
        let period = 2.0 * std::f64::consts::PI - 2.0 * (0.5f64 / vb).atan() + 1.0 / vb;
        let amplitude = 2.0 * (0.25 + vb * vb).sqrt();
        let got: Vec<f64> = row[1..5].iter().map(|c| c.parse().unwrap()).collect();
        assert!(got[0] >= 4.0, "vb = {vb}: events {}", row[1]);
        assert!(got[1] > 0.0 && got[1] < 1.0, "vb = {vb}: stuck fraction {}", row[2]);
        assert!((got[2] - amplitude).abs() < 1e-7, "vb = {vb}: amplitude {} vs {amplitude}", got[2]);
        assert!((got[3] - period).abs() < 1e-7, "vb = {vb}: period {} vs {period}", got[3]);
        assert_eq!(row[5], "", "no failure");
    }
    let plot = std::fs::read_to_string(&svg).unwrap();
    // palette(0), the series' colour: filled dots (one is the legend's), no line
    let markers = plot.lines().filter(|l| l.starts_with("<circle") && l.contains("fill=\"#1F77B4\"")).count();
    assert!(markers > 2 * rows.len(), "{markers} markers");
    assert!(!plot.lines().any(|l| l.starts_with("<polyline") && l.contains("#1F77B4")), "a line in the series");
    assert!(plot.contains("x at stick onsets"));
    // printed without --out: the same table
    let (code, out, _) = filippov(&args);
    assert_eq!(code, 0);
    assert_eq!(out, std::fs::read_to_string(&csv).unwrap());
}

/// A run that fails (its step budget) is a row with its failure text; the
/// others are intact; the sweep exits 0 with a warning.
#[test]
fn a_failing_run_is_a_row_with_its_failure() {
    let dir = tmpdir();
    let csv = dir.path().join("sweep.csv");
    let (code, _, err) = filippov(&[
        "sweep",
        "pendulum",
        "--param",
        "g=1:1000:3",
        "--t-end",
        "10",
        "--max-steps",
        "150",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning: 2 of 3 runs failed"), "{err}");
    let (header, rows) = read_csv(&csv);
    assert_eq!(header.len(), 6);
    assert_eq!(rows[0][5], "");
    // theta swings between ±1 (a closed orbit through the turning points)
    assert!((rows[0][3].parse::<f64>().unwrap() - 2.0).abs() < 1e-6, "{:?}", rows[0]);
    for row in &rows[1..] {
        assert!(row[5].starts_with("too many steps: 150 steps used up at t = "), "{row:?}");
    }
}

/// Bad ranges, names and windows: one line on stderr naming the input,
/// exit 1 (as the other commands); no file written.
#[test]
fn bad_sweep_input_is_a_one_line_error() {
    let dir = tmpdir();
    let csv = dir.path().join("sweep.csv");
    let out = csv.to_str().unwrap();
    let base = ["sweep", "coulomb", "--t-end", "10", "--out", out];
    for (extra, want) in [
        (&["--param", "vb=0:1:0"][..], "--param vb: a range needs at least one point (count 0)"),
        (&["--param", "vb=nan:1:3"], "--param vb: start 'nan' is not a finite number"),
        (&["--param", "vb=0:1"], "is not NAME=START:STOP:COUNT"),
        (&["--param", "vb=0:1:-2"], "count '-2' is not a positive integer"),
        (&["--param", "vb=0:1:1"], "count 1: one point needs start = stop"),
        (&["--param", "zz=0:1:2"], "model 'coulomb' has no parameter 'zz'"),
        (&["--param", "vb=0:1:2", "--set", "vb=1"], "parameter 'vb' is swept twice, or swept and --set"),
        (&["--param", "Fc=0.1:2:3", "--set", "Fs=1"], "static friction Fs = 1 below kinetic Fc = 1.05"),
        (&["--param", "vb=0:1:2", "--transient", "10"], "transient = 10 must be in [0, t-end = 10)"),
        (&["--param", "vb=0:1:2", "--guard", "nope"], "--guard: model 'coulomb' has no guard 'nope' (guards: slip)"),
        (&["--param", "vb=0:1:2", "--section", "y=0"], "--section: model 'coulomb' has no state 'y'"),
        (&["--param", "vb=0:1:2", "--section", "x=0:up"], "--section 'x=0:up' is not 'stick' or STATE=VALUE"),
        (&["--param", "vb=0:1:2", "--observe", "v"], "--observe: model 'coulomb' has no state 'v'"),
    ] {
        let mut args: Vec<&str> = base.to_vec();
        args.extend(extra);
        let (code, _, err) = filippov(&args);
        assert_eq!(code, 1, "{extra:?}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{extra:?}: {err}");
        assert!(lines[0].starts_with("error: ") && lines[0].contains(want), "{extra:?}: {err}");
        assert!(!csv.exists(), "{extra:?}: a file was written");
    }
    // no --param at all: the argument parser's error, exit 2
    let (code, _, err) = filippov(&base);
    assert_eq!(code, 2, "{err}");
}

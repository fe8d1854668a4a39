//! The plots: what they show (series, legend, ticks, stick phases) and the
//! guide's images in `docs/img/` against what the program draws now
//! (regenerate them with `scripts/regen-doc-images`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn filippov(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_filippov")).args(args).output().expect("the binary runs");
    assert!(out.status.success(), "filippov {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// The `<text>` elements of an SVG: (x, content), in document order.
fn texts(svg: &str) -> Vec<(f64, String)> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let x = t.split("x=\"").nth(1)?.split('"').next()?.parse().ok()?;
            let body = t.split_once('>')?.1.split("</text>").next()?;
            Some((x, body.trim().to_string()))
        })
        .collect()
}

/// What must not change unseen: every text (title, axis labels, tick
/// labels, legend) and the number of lines, markers and shaded rectangles.
fn signature(svg: &str) -> (Vec<String>, [usize; 4]) {
    let count = |tag: &str| svg.matches(tag).count();
    (
        texts(svg).into_iter().map(|(_, s)| s).collect(),
        [count("<polyline"), count("<circle"), count("<rect"), count("<polygon")],
    )
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn compare_lesson() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("compare");
    filippov(&["compare", "lesson", "--out-dir", out.to_str().unwrap()]);
    (dir, out)
}

fn legend(svg: &str) -> Vec<String> {
    // the legend column is right of the panels (x ≥ 750 of 960)
    texts(svg).into_iter().filter(|(x, _)| *x >= 750.0).map(|(_, s)| s).collect()
}

fn no_negative_zero(svg: &str) {
    for (_, s) in texts(svg) {
        assert!(!(s.starts_with("-0") && s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.')), "{s}");
    }
}

#[test]
fn doc_images_are_what_the_program_draws() {
    let (_dir, out) = compare_lesson();
    let img = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/img");
    for f in ["traces.svg", "phase.svg", "error.svg"] {
        let (now, doc) = (read(&out.join(f)), read(&img.join(f)));
        assert_eq!(signature(&doc), signature(&now), "docs/img/{f} is stale: run scripts/regen-doc-images");
    }
    let ball = out.join("bouncing_ball.svg");
    filippov(&["simulate", "bouncing-ball", "--plot", ball.to_str().unwrap()]);
    let (now, doc) = (read(&ball), read(&img.join("bouncing_ball.svg")));
    assert_eq!(signature(&doc), signature(&now), "docs/img/bouncing_ball.svg is stale: run scripts/regen-doc-images");
}

#[test]
fn compare_plots_have_a_series_per_run_and_the_legend_beside_the_data() {
    let (_dir, out) = compare_lesson();
    let runs = ["tanh, eps = 2e-2", "tanh, eps = 1e-3", "tanh, eps = 1e-4", "tanh, eps = 1e-5", "ideal (exact)"];
    let traces = read(&out.join("traces.svg"));
    let mut expected: Vec<String> = runs.iter().map(|s| s.to_string()).collect();
    expected.push("ideal run stuck".into());
    assert_eq!(legend(&traces), expected);
    // two panels: x and xdot against t, the ideal run's stick phases shaded
    let t = texts(&traces);
    assert!(t.iter().any(|(_, s)| s == "x") && t.iter().any(|(_, s)| s == "xdot"), "{t:?}");
    assert!(traces.matches("fill=\"#E1E1E1\"").count() >= 2 * 5, "stick phases shaded in both panels");
    let phase = read(&out.join("phase.svg"));
    assert_eq!(legend(&phase), runs);
    // error: one series per method (no line from the last dp5 point back to
    // the first ros4 one), all log ticks as 1e-5
    let error = read(&out.join("error.svg"));
    assert_eq!(legend(&error), ["dp5", "ros4", "slope 1"]);
    for p in error.split("<polyline").skip(1) {
        let pts = p.split("points=\"").nth(1).unwrap().split('"').next().unwrap();
        let xs: Vec<i64> = pts.split_whitespace().map(|q| q.split(',').next().unwrap().parse().unwrap()).collect();
        assert!(xs.windows(2).all(|w| w[0] <= w[1]) || xs.windows(2).all(|w| w[0] >= w[1]), "a line jumps back: {pts}");
    }
    for (x, s) in texts(&error) {
        if x < 750.0 && s.chars().next().is_some_and(|c| c.is_ascii_digit()) {
            assert!(
                s.split_once('e').is_some_and(|(m, e)| m.parse::<u32>().is_ok() && e.parse::<i32>().is_ok()),
                "{s}"
            );
        }
    }
    for svg in [&traces, &phase, &error] {
        no_negative_zero(svg);
    }
}

/// `simulate` of the Coulomb oscillator on a belt at 0.2 with static friction
/// above kinetic, started on the belt: stick-slip (each test adds its end
/// time and outputs).
pub(crate) const STICK_SLIP_BELT: &[&str] = &[
    "simulate", "coulomb", "--set", "vb=0.2", "--set", "Fc=0.5", "--set", "Fs=1", "--init", "x=0", "--init", "xdot=0.2",
];

#[test]
fn a_stick_slip_plot_shows_the_stick_phases() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("belt.svg");
    filippov(&[STICK_SLIP_BELT, &["--t-end", "40", "--plot", plot.to_str().unwrap()]].concat());
    let svg = read(&plot);
    assert_eq!(legend(&svg), ["x", "xdot", "sliding / stuck"]);
    // one panel per state, the stick phases (stuck on the belt, xdot = vb)
    // shaded in each: 5 of them in 40 s
    assert!(svg.matches("fill=\"#E1E1E1\"").count() >= 2 * 5, "{svg}");
    no_negative_zero(&svg);
}

//! The impact models of the catalogue (`bouncing-ball`,
//! `impact-oscillator`, `backlash`) through the binary: the event log's
//! new kinds and `<state>_after` columns against closed forms, the plot's
//! jumps, and one-line errors for parameters and starts they refuse.

use std::collections::HashMap;

use filippov_problems::{BouncingBall, ImpactOscillator};

use crate::commands::filippov;

/// A temporary directory, removed when the test ends.
fn tmpdir() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("filippov-cli-impacts-").tempdir().unwrap()
}

/// An events CSV: one map column name → cell per row.
fn read_events(path: &std::path::Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().expect("a header").split(',').map(str::to_string).collect();
    lines.map(|l| header.iter().cloned().zip(l.split(',').map(str::to_string)).collect()).collect()
}

fn num(row: &HashMap<String, String>, col: &str) -> f64 {
    row.get(col).unwrap_or_else(|| panic!("no column {col}: {row:?}")).parse().unwrap()
}

/// Exactly one line on stderr, `error: ...`, a non-zero exit (no panic).
fn one_line_error(args: &[&str]) -> String {
    let (code, _, err) = filippov(args);
    assert!(code != 0 && code != 101, "{args:?}: exit {code}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: {err}");
    assert!(lines[0].starts_with("error: "), "{args:?}: {err}");
    lines[0].to_string()
}

#[test]
fn models_lists_the_impact_models() {
    let (code, out, _) = filippov(&["models"]);
    assert_eq!(code, 0);
    for m in ["bouncing-ball", "impact-oscillator", "backlash"] {
        assert!(out.contains(&format!("{m}:")), "{m} missing");
    }
    assert!(out.contains("states: x1, v1, x2, v2"), "{out}");
}

/// The ball dropped from `h0`: its events CSV has the impacts at the
/// closed-form times `tₖ` ([`BouncingBall::impact_times`]), each a `reset`
/// with `v_after = −e·v`, then one `zeno` row at `t₁(1 + e)/(1 − e)` onto
/// the floor at rest (`x_after = v_after = 0`, side `c`).
///
/// Tolerance 1e-9 on the times: a flight under gravity is a quadratic,
/// which DP5 (order 5) integrates exactly, so the times carry only the
/// event location (bracketed to rounding) and the rounding of their sum;
/// the Zeno time is the closed-form geometric sum of the constant-
/// acceleration flights (docs/guarantees.md, "Zeno": exact to rounding
/// for a ball under gravity). Measured: printed (about 1e-15).
#[test]
fn bouncing_ball_events_are_the_closed_form_impacts_and_one_zeno_jump() {
    for (g, e, h0) in [(9.81, 0.7, 2.0), (1.62, 0.5, 1.0), (9.81, 0.9, 0.3)] {
        let ball = BouncingBall::new(g, e);
        let t_zeno = ball.zeno_time(h0);
        let dir = tmpdir();
        let ev = dir.path().join("ev.csv");
        let (gs, es, hs) = (format!("g={g}"), format!("e={e}"), format!("h0={h0}"));
        let t_end = format!("{}", 1.5 * t_zeno);
        let args = ["simulate", "bouncing-ball", "--set", &gs, "--set", &es, "--set", &hs, "--t-end", &t_end];
        let (code, _, err) = filippov(&[&args[..], &["--events", ev.to_str().unwrap()]].concat());
        assert_eq!(code, 0, "{err}");
        let rows = read_events(&ev);
        let header: Vec<&String> = rows[0].keys().collect();
        for col in ["x", "v", "x_after", "v_after"] {
            assert!(rows[0].contains_key(col), "{col} in {header:?}");
        }
        let resets: Vec<_> = rows.iter().filter(|r| r["kind"] == "reset").collect();
        let zeno: Vec<_> = rows.iter().filter(|r| r["kind"] == "zeno").collect();
        assert_eq!(resets.len() + zeno.len(), rows.len(), "only impacts and the jump: {rows:?}");
        assert_eq!(zeno.len(), 1, "{rows:?}");
        // the jump after every impact, 4 of them (ZENO_FITS + 1: the
        // guarantee's "4 events before the jump")
        assert_eq!(resets.len(), 4, "{rows:?}");
        assert_eq!(rows.last().unwrap()["kind"], "zeno");
        let exact = ball.impact_times(h0, resets.len());
        let mut worst = 0.0_f64;
        for (k, (r, tk)) in resets.iter().zip(&exact).enumerate() {
            let t = num(r, "t");
            worst = worst.max((t - tk).abs());
            assert!((t - tk).abs() <= 1e-9, "impact {k}: {t} vs {tk}");
            assert_eq!(num(r, "x"), 0.0, "on the floor: {r:?}");
            let (v, va) = (num(r, "v"), num(r, "v_after"));
            // one multiplication: rounding
            assert!((va + e * v).abs() <= 4.0 * f64::EPSILON * v.abs(), "impact {k}: v {v} -> {va}");
        }
        let z = zeno[0];
        let tz = num(z, "t");
        eprintln!(
            "bouncing-ball g={g} e={e} h0={h0}: impact times max error {worst:.1e}, zeno time {tz} vs {t_zeno} (error {:.1e})",
            (tz - t_zeno).abs()
        );
        assert!((tz - t_zeno).abs() <= 1e-9, "zeno at {tz} vs {t_zeno}");
        assert_eq!((num(z, "x_after"), num(z, "v_after")), (0.0, 0.0), "{z:?}");
        assert_eq!((z["side_before"].as_str(), z["side_after"].as_str()), ("+", "c"), "{z:?}");
    }
}

/// The points of every `<polyline>` drawn in `stroke`.
fn polylines(svg: &str, stroke: &str) -> Vec<Vec<(f64, f64)>> {
    svg.split("<polyline")
        .skip(1)
        .filter(|p| p.contains(&format!("stroke=\"{stroke}\"")))
        .map(|p| {
            let pts = p.split("points=\"").nth(1).unwrap().split('"').next().unwrap();
            pts.split_whitespace()
                .map(|q| {
                    let (x, y) = q.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

/// The plot of the ball: the velocity (orange, the second state) jumps at
/// each impact and at the Zeno limit as a vertical segment (two points at
/// one x pixel), 5 of them, and nowhere else; the rest phase on the floor
/// shaded in both panels; the impacts and the Zeno limit in the legend.
#[test]
fn bouncing_ball_plot_draws_the_jumps_and_the_rest_phase() {
    let dir = tmpdir();
    let plot = dir.path().join("ball.svg");
    let (code, _, err) = filippov(&["simulate", "bouncing-ball", "--plot", plot.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.starts_with("<svg"));
    for label in ["x", "v", "impact", "Zeno limit", "in contact"] {
        assert!(svg.contains(&format!(">{label}<")) || svg.contains(&format!(">\n{label}\n<")), "{label}");
    }
    // the v trace: the longest orange polyline (the other is the legend's)
    let v = polylines(&svg, "#FF7F0E").into_iter().max_by_key(Vec::len).unwrap();
    // the flights are curves: sampled from the dense output
    assert!(v.len() > 500, "{} points", v.len());
    // a vertical jump is at least 20 px (the smallest, the Zeno one, is
    // 1.5 m/s: ~30 px); within a flight one pixel of t changes v by ~2 px
    let jumps: Vec<_> = v.windows(2).filter(|w| w[0].0 == w[1].0 && (w[0].1 - w[1].1).abs() > 20.0).collect();
    assert_eq!(jumps.len(), 5, "{jumps:?}");
    // never a line across a jump: no steep slanted segment
    for w in v.windows(2) {
        let (dx, dy) = (w[1].0 - w[0].0, (w[1].1 - w[0].1).abs());
        assert!(dx == 0.0 || dy <= 10.0 * dx.max(1.0), "slanted jump {w:?}");
    }
    // the rest phase (from the Zeno time to the end) shaded in both panels
    // and the legend
    assert_eq!(svg.matches("fill=\"#E1E1E1\"").count(), 3, "shaded rest phase");
}

/// Refused parameters and starts: one line each, naming the parameter
/// and its range (or the stop), never a panic.
#[test]
fn bad_impact_model_input_is_a_one_line_error() {
    for (set, what) in [
        ("e=-0.1", "parameter e = -0.1 out of range: must be in [0, 1]"),
        ("e=1.5", "parameter e = 1.5 out of range: must be in [0, 1]"),
        ("g=0", "parameter g = 0 out of range: must be > 0"),
        ("g=-9.81", "parameter g = -9.81 out of range: must be > 0"),
        ("h0=-1", "parameter h0 = -1 out of range: must be >= 0"),
        ("e=nan", "parameter 'e': 'nan' is not finite"),
    ] {
        let msg = one_line_error(&["simulate", "bouncing-ball", "--set", set]);
        assert!(msg.contains(what), "{set}: {msg}");
    }
    let msg = one_line_error(&["simulate", "bouncing-ball", "--init", "x=-1"]);
    assert!(msg.contains("cannot start there: x = -1 is below the floor x = 0"), "{msg}");
    let msg = one_line_error(&["simulate", "impact-oscillator", "--set", "d=-0.1"]);
    assert!(msg.contains("x = 0 is beyond the stop d = -0.1"), "{msg}");
    let msg = one_line_error(&["simulate", "backlash", "--init", "x1=1"]);
    assert!(msg.contains("the play x1 - x2 = 1 is outside [-b, b], b = 0.2"), "{msg}");
    // compare has nothing to regularize in an impact
    for m in ["bouncing-ball", "impact-oscillator", "backlash"] {
        let msg = one_line_error(&["compare", m]);
        assert!(msg.contains(&format!("cannot compare model '{m}'")), "{msg}");
    }
    // sweep: the probe run of the first point refuses its start with one
    // line; a later point that cannot start is a failed row (not a panic)
    let msg = one_line_error(&["sweep", "backlash", "--param", "b=0.1:0.3:2", "--init", "x1=0.2", "--t-end", "1"]);
    assert!(msg.contains("cannot start there: the play x1 - x2 = 0.2 is outside [-b, b], b = 0.1"), "{msg}");
    let (code, out, err) =
        filippov(&["sweep", "backlash", "--param", "b=0.3:0.1:2", "--init", "x1=0.2", "--t-end", "1"]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<Vec<&str>> = out.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3, "{out}");
    assert_eq!(rows[0][..3], ["b", "events", "stuck_fraction"], "{out}");
    // a contact is not a stick: the stuck fraction is 0, printed as such
    // (not "-0")
    assert_eq!((rows[1][0], rows[1][2]), ("0.3", "0"), "{out}");
    assert!(rows[2][0] == "0.1" && out.lines().nth(2).unwrap().contains("cannot start there"), "{out}");
}

/// Started on the undamped impact oscillator's period-1 orbit (the
/// catalogue's defaults; the closed form of `ImpactOscillator`), the run
/// impacts once per forcing period at the orbit's times, leaving with
/// `−e·V`.
///
/// Tolerance 1e-7 on the times: tests/it/impact_oscillator.rs bounds the
/// state error of a DOP853 run at rtol 1e-12 over 10 periods by 3.4e-8
/// (the local errors carried through the impacts' saltation), and a time
/// is that error over the impact velocity V ≈ 0.9.
#[test]
fn impact_oscillator_on_its_period_one_orbit_impacts_on_time() {
    let osc = ImpactOscillator::new(1.0, 0.0, 1.0, 2.0, 2.5, 0.1, 0.8);
    let orbit = osc.period_one_orbits()[0];
    let x0 = orbit.state(0.0);
    let dir = tmpdir();
    let ev = dir.path().join("ev.csv");
    let (xs, vs) = (format!("x={:e}", x0[0]), format!("v={:e}", x0[1]));
    let t_end = format!("{}", 10.0 * orbit.period());
    let (code, _, err) = filippov(&[
        "simulate",
        "impact-oscillator",
        "--init",
        &xs,
        "--init",
        &vs,
        "--t-end",
        &t_end,
        "--method",
        "dop853",
        "--rtol",
        "1e-12",
        "--atol",
        "1e-14",
        "--events",
        ev.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let rows = read_events(&ev);
    assert_eq!(rows.len(), 10, "{rows:?}");
    let mut worst = 0.0_f64;
    for (n, r) in rows.iter().enumerate() {
        assert_eq!(r["kind"], "reset");
        let te = orbit.next_impact(0.0) + n as f64 * orbit.period();
        let t = num(r, "t");
        worst = worst.max((t - te).abs());
        assert!((t - te).abs() <= 1e-7, "impact {n}: {t} vs {te}");
        assert!((num(r, "v_after") + osc.e * num(r, "v")).abs() <= 1e-15, "{r:?}");
    }
    eprintln!("impact-oscillator period-1 orbit: impact times max error {worst:.1e}");
}

/// The backlash with a plastic collision (`e = 0`, the load at rest, the
/// driven body swung by its spring): `reset`, `contact_begin` (the bodies
/// move together), `lift_off` where the contact force changes sign, at
/// `t₁ + atan(0.9ω/v)/ω` (tests/it/impact_oscillator.rs derives it);
/// 1e-8: the lift-off is located on the contact force, a state function,
/// to the run's accuracy (rtol 1e-10).
#[test]
fn backlash_plastic_collision_logs_contact_begin_and_lift_off() {
    let dir = tmpdir();
    let ev = dir.path().join("ev.csv");
    let (code, _, err) = filippov(&[
        "simulate",
        "backlash",
        "--set",
        "k1=1",
        "--set",
        "k2=0",
        "--set",
        "c=0",
        "--set",
        "F=0",
        "--set",
        "b=0.1",
        "--set",
        "e=0",
        "--init",
        "x1=-1",
        "--init",
        "x2=-1",
        "--t-end",
        "4",
        "--rtol",
        "1e-10",
        "--atol",
        "1e-12",
        "--events",
        ev.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let rows = read_events(&ev);
    let kinds: Vec<&str> = rows.iter().map(|r| r["kind"].as_str()).collect();
    assert_eq!(&kinds[..3], ["reset", "contact_begin", "lift_off"], "{rows:?}");
    let t1 = 0.9_f64.acos();
    let (v, w) = (t1.sin() / 2.0, 0.5_f64.sqrt());
    let t_lift = t1 + (0.9 * w / v).atan() / w;
    let t = num(&rows[2], "t");
    eprintln!("backlash lift-off {t} vs {t_lift} (error {:.1e})", (t - t_lift).abs());
    assert!((t - t_lift).abs() <= 1e-8, "lift-off {t} vs {t_lift}");
    // the collision leaves no relative velocity
    assert_eq!(num(&rows[0], "v1_after"), num(&rows[0], "v2_after"), "{:?}", rows[0]);
}

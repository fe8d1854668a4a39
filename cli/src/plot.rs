//! SVG line plots (plotters, SVG backend only: no system fonts needed).
//!
//! A [`Figure`] is one or more panels stacked over a shared x axis, with
//! the legend in a column of its own to the right of the panels (it never
//! covers data) and optional shaded x intervals (stick phases from an
//! event log) behind every panel.
//!
//! Colours are fixed by role, not by drawing order (the guide names them):
//! [`IDEAL`] black for the exact run, then [`PALETTE`] in order (blue,
//! orange, green, red, purple, brown, repeating) for the regularized runs
//! in the order of their ε, for the states of `simulate --plot`, and for
//! the methods of `error.svg`; [`REFERENCE`] grey for reference lines;
//! [`SHADE`] light grey for shaded intervals.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use filippov::OutputError;
use filippov::{Event, EventKind, Side, State};
use nalgebra::Dyn;

/// The colour of the ideal (exact) run: black.
pub const IDEAL: RGBColor = RGBColor(0, 0, 0);
/// The colour of reference lines (`slope 1`): grey.
pub const REFERENCE: RGBColor = RGBColor(127, 127, 127);
/// The fill of shaded intervals (stick phases): light grey.
pub const SHADE: RGBColor = RGBColor(225, 225, 225);
/// The colours of the other series, in order, with the names the docs use.
pub const PALETTE: [(&str, RGBColor); 6] = [
    ("blue", RGBColor(31, 119, 180)),
    ("orange", RGBColor(255, 127, 14)),
    ("green", RGBColor(44, 160, 44)),
    ("red", RGBColor(214, 39, 40)),
    ("purple", RGBColor(148, 103, 189)),
    ("brown", RGBColor(140, 86, 75)),
];

/// The `k`-th palette colour (repeating).
#[must_use]
pub fn palette(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()].1
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Marker {
    None,
    /// Open circles.
    Circle,
    /// Filled triangles.
    Triangle,
    /// Small filled dots (scatter plots of many points).
    Dot,
}

/// One named series of `(x, y)` points.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    /// Dashed line (lets a series it covers show through).
    pub dashed: bool,
    /// Markers at the points as well as the line.
    pub marker: Marker,
    /// Draw the line through the points (`false`: a scatter series, the
    /// markers only).
    pub line: bool,
}

impl<'a> Series<'a> {
    /// A solid line without markers.
    #[must_use]
    pub fn line(name: &'a str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Series { name, points, color, dashed: false, marker: Marker::None, line: true }
    }
    /// A scatter series: small filled dots at the points, no line (a
    /// bifurcation diagram's Poincaré points).
    #[must_use]
    pub fn scatter(name: &'a str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Series { name, points, color, dashed: false, marker: Marker::Dot, line: false }
    }
    #[must_use]
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    #[must_use]
    pub fn marker(mut self, m: Marker) -> Self {
        self.marker = m;
        self
    }
}

/// One chart of a figure: its y axis and its series.
pub struct Panel<'a> {
    pub y_label: &'a str,
    pub series: Vec<Series<'a>>,
}

/// A figure: panels stacked over one x axis, a legend column at the right.
pub struct Figure<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub panels: Vec<Panel<'a>>,
    /// Both axes logarithmic (non-positive points are left out).
    pub log_log: bool,
    /// Shaded x intervals behind every panel, and their legend label.
    pub shade: Vec<(f64, f64)>,
    pub shade_label: &'a str,
}

/// The intervals during which some guard of the log was sliding (for a
/// friction guard: the block sticks), up to `t_end` for one still sliding
/// at the end.
#[must_use]
pub fn sliding_intervals(events: &[Event], t_end: f64) -> Vec<(f64, f64)> {
    intervals_on(events, t_end, Side::Sliding)
}

/// The intervals during which some unilateral contact of the log was
/// closed (a ball at rest on the floor, two bodies moving together), up to
/// `t_end` for one still closed at the end.
#[must_use]
pub fn contact_intervals(events: &[Event], t_end: f64) -> Vec<(f64, f64)> {
    intervals_on(events, t_end, Side::Contact)
}

/// The intervals during which some guard of the log was on `side`, merged.
fn intervals_on(events: &[Event], t_end: f64, side: Side) -> Vec<(f64, f64)> {
    let mut open: Vec<(usize, f64)> = Vec::new();
    let mut out = Vec::new();
    for e in events {
        let g = e.guard.index();
        if e.side_before == side && e.side_after != side {
            if let Some(k) = open.iter().position(|&(h, _)| h == g) {
                out.push((open.swap_remove(k).1, e.t));
            }
        } else if e.side_after == side && !open.iter().any(|&(h, _)| h == g) {
            open.push((g, e.t));
        }
    }
    out.extend(open.into_iter().map(|(_, t0)| (t0, t_end)));
    // merge overlaps (several guards at once)
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64)> = Vec::new();
    for (a, b) in out {
        match merged.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => merged.push((a, b)),
        }
    }
    merged
}

/// Component `j` of an output `(t, x)` against time, with every jump of
/// the log drawn as a jump: a reset (or a caller's action) at `te` is the
/// two points `(te, x⁻)`, `(te, x⁺)` one above the other, inserted where
/// the output does not have them (an output grid); a Zeno jump is the
/// limit state from the last impact `t_k` on (what the solution reads over
/// `(t_k, t∞)`), so the point `(t_k, limit)` follows the state after that
/// impact. A line through the result never interpolates across a jump.
/// Events without states ([`Options::event_states`](filippov::Options::event_states)
/// off) add nothing.
#[must_use]
pub fn trace_with_jumps(t: &[f64], x: &[State<Dyn>], events: &[Event], j: usize) -> Vec<(f64, f64)> {
    let has_point_at = |te: f64| t.binary_search_by(|v| v.total_cmp(&te)).is_ok();
    let mut extra: Vec<(f64, f64)> = Vec::new();
    let mut last_reset: Vec<(usize, f64)> = Vec::new();
    for e in events {
        let (Some(before), Some(after)) = (e.x.get(j), e.x_after().get(j)) else { continue };
        match e.kind {
            EventKind::Reset | EventKind::Action => {
                if e.kind == EventKind::Reset {
                    last_reset.retain(|&(g, _)| g != e.guard.index());
                    last_reset.push((e.guard.index(), e.t));
                }
                if !has_point_at(e.t) {
                    extra.extend([(e.t, *before), (e.t, *after)]);
                }
            }
            EventKind::Zeno => {
                if let Some(&(_, t_k)) = last_reset.iter().find(|&&(g, _)| g == e.guard.index()) {
                    extra.push((t_k, *after));
                }
            }
            _ => {}
        }
    }
    // merge by time (both in time order); at one time the output first
    let mut out = Vec::with_capacity(t.len() + extra.len());
    let mut k = 0;
    for (ti, xi) in t.iter().zip(x) {
        while k < extra.len() && extra[k].0 < *ti {
            out.push(extra[k]);
            k += 1;
        }
        out.push((*ti, xi[j]));
    }
    out.extend_from_slice(&extra[k..]);
    out
}

/// The output `(t, x)` with samples of the dense output `eval` added
/// between output points further apart than `span / resolution`, so that
/// a line through it follows the motion where the integrator took long
/// steps (a free flight is a polynomial its steps integrate exactly: a
/// few steps per flight, a parabola drawn as straight chords otherwise).
/// Only interior times of an interval are sampled (never a jump's time,
/// where the output has both sides); where `eval` has nothing (no dense
/// output) the output is kept as it is.
#[must_use]
pub fn refine_output(
    t: &[f64],
    x: &[State<Dyn>],
    eval: impl Fn(f64) -> Option<State<Dyn>>,
    resolution: usize,
) -> (Vec<f64>, Vec<State<Dyn>>) {
    let (mut ts, mut xs) = (Vec::with_capacity(t.len()), Vec::with_capacity(x.len()));
    let span = match (t.first(), t.last()) {
        (Some(a), Some(b)) if b > a => b - a,
        _ => return (t.to_vec(), x.to_vec()),
    };
    let dt = span / resolution.max(1) as f64;
    for (i, (ti, xi)) in t.iter().zip(x).enumerate() {
        ts.push(*ti);
        xs.push(xi.clone());
        let Some(&next) = t.get(i + 1) else { break };
        let gap = next - ti;
        if gap > dt {
            // gap / dt ≤ resolution: a bounded count
            let pieces = (gap / dt).ceil() as usize;
            for k in 1..pieces {
                let tk = ti + gap * k as f64 / pieces as f64;
                if let Some(v) = eval(tk) {
                    ts.push(tk);
                    xs.push(v);
                }
            }
        }
    }
    (ts, xs)
}

/// A drawing failure (plotters renders into memory, so this is not an I/O
/// failure of the file system) as an output error for `path`.
fn draw_err(path: &Path, e: &dyn std::fmt::Display) -> OutputError {
    OutputError::new(path, std::io::Error::other(format!("plot: {e}")))
}

fn usable(log: bool) -> impl Fn(&&(f64, f64)) -> bool {
    move |(x, y)| x.is_finite() && y.is_finite() && (!log || (*x > 0.0 && *y > 0.0))
}

fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |b, v| Some(b.map_or((v, v), |(lo, hi): (f64, f64)| (lo.min(v), hi.max(v)))))
}

/// Axis range of `values` with a margin (a factor on log axes).
fn axis_range(values: impl Iterator<Item = f64>, log: bool, margin: f64) -> Option<(f64, f64)> {
    extent(values).map(|(lo, hi)| {
        if log {
            (lo / (1.0 + 10.0 * margin), hi * (1.0 + 10.0 * margin))
        } else {
            let scale = lo.abs().max(hi.abs());
            let d = if hi - lo > 1e-9 * scale {
                (hi - lo) * margin
            } else if scale > 0.0 {
                // a constant series: ±5 % of its value
                0.05 * scale
            } else {
                1.0
            };
            (lo - d, hi + d)
        }
    })
}

/// A log-axis tick: `1e-5`, `2e-3`, `1e0` — the same form on every tick.
#[must_use]
pub fn log_tick(v: f64) -> String {
    format!("{v:.0e}")
}

/// A linear-axis tick on an axis spanning `span`: as many decimals as the
/// tick spacing needs (the same for every tick), and never `-0`.
#[must_use]
pub fn lin_tick(v: f64, span: f64) -> String {
    // plotters puts about 10 ticks on an axis at 1, 2 or 5 × 10^k
    let step = span.abs().max(f64::MIN_POSITIVE) / 10.0;
    let decimals = (-step.log10().floor()).clamp(0.0, 12.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// Write a figure as SVG, all or nothing (rendered in memory, then written
/// with [`write_atomic`](filippov::write_atomic)). A panel
/// without any finite point (a run that failed before its first output)
/// has empty axes on [0, 1] and the title says so.
pub fn write_figure(path: &Path, fig: &Figure<'_>) -> Result<(), OutputError> {
    let svg = render(fig).map_err(|e| draw_err(path, &e))?;
    filippov::write_atomic(path, |w| std::io::Write::write_all(w, svg.as_bytes()))
}

/// A one-panel figure: [`write_figure`] of `series` against `x_label`,
/// `y_label`.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: Vec<Series<'_>>,
    log_log: bool,
) -> Result<(), OutputError> {
    let fig =
        Figure { title, x_label, panels: vec![Panel { y_label, series }], log_log, shade: Vec::new(), shade_label: "" };
    write_figure(path, &fig)
}

const WIDTH: u32 = 960;
const LEGEND_WIDTH: u32 = 210;
/// Height of each panel of a stacked figure, and of a figure's only panel.
const PANEL_HEIGHT: u32 = 300;
const SINGLE_HEIGHT: u32 = 480;
const TITLE_HEIGHT: u32 = 40;

/// Render a figure into an SVG string.
pub fn render(fig: &Figure<'_>) -> Result<String, String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let log = fig.log_log;
    let all = || fig.panels.iter().flat_map(|p| p.series.iter()).flat_map(|s| s.points.iter()).filter(usable(log));
    let x_range = axis_range(all().map(|p| p.0), log, 0.02);
    let empty = x_range.is_none()
        || fig.panels.iter().any(|p| p.series.iter().all(|s| !s.points.iter().any(|q| usable(log)(&q))));
    let title = if empty { format!("{} (no finite points)", fig.title) } else { fig.title.to_string() };
    let default = if log { (0.1, 10.0) } else { (0.0, 1.0) };
    let (x0, x1) = x_range.unwrap_or(default);

    let n = fig.panels.len().max(1) as u32;
    let height = TITLE_HEIGHT + if n == 1 { SINGLE_HEIGHT } else { n * PANEL_HEIGHT };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (head, body) = root.split_vertically(TITLE_HEIGHT);
        head.titled(&title, ("sans-serif", 20)).map_err(|e| err(&e))?;
        let (charts, legend) = body.split_horizontally(WIDTH - LEGEND_WIDTH);
        let rows = charts.split_evenly((n as usize, 1));
        for (k, (panel, area)) in fig.panels.iter().zip(&rows).enumerate() {
            let last = k + 1 == fig.panels.len();
            let ys = panel.series.iter().flat_map(|s| s.points.iter()).filter(usable(log)).map(|p| p.1);
            let (y0, y1) = axis_range(ys, log, 0.05).unwrap_or(default);
            let mut builder = ChartBuilder::on(area);
            builder.margin(10).margin_top(8).x_label_area_size(if last { 40 } else { 22 }).y_label_area_size(70);
            let x_desc = if last { fig.x_label } else { "" };
            if log {
                let mut chart =
                    builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()).map_err(|e| err(&e))?;
                chart
                    .configure_mesh()
                    .x_desc(x_desc)
                    .y_desc(panel.y_label)
                    .x_label_formatter(&|v| log_tick(*v))
                    .y_label_formatter(&|v| log_tick(*v))
                    .draw()
                    .map_err(|e| err(&e))?;
                draw_series(&mut chart, panel, &[], (y0, y1), true)?;
            } else {
                let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(|e| err(&e))?;
                let (sx, sy) = (x1 - x0, y1 - y0);
                chart
                    .configure_mesh()
                    .x_desc(x_desc)
                    .y_desc(panel.y_label)
                    .x_label_formatter(&|v| lin_tick(*v, sx))
                    .y_label_formatter(&|v| lin_tick(*v, sy))
                    .draw()
                    .map_err(|e| err(&e))?;
                draw_series(&mut chart, panel, &fig.shade, (y0, y1), false)?;
            }
        }
        draw_legend(&legend, fig)?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

fn draw_series<'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
    panel: &Panel<'_>,
    shade: &[(f64, f64)],
    (y0, y1): (f64, f64),
    log: bool,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let err = |e: &dyn std::fmt::Display| e.to_string();
    chart
        .draw_series(shade.iter().map(|&(a, b)| Rectangle::new([(a, y0), (b, y1)], SHADE.filled())))
        .map_err(|e| err(&e))?;
    for s in &panel.series {
        let pts: Vec<(f64, f64)> = s.points.iter().filter(usable(log)).copied().collect();
        let style = s.color.stroke_width(2);
        if s.line && s.dashed {
            chart.draw_series(DashedLineSeries::new(pts.iter().copied(), 8, 5, style)).map_err(|e| err(&e))?;
        } else if s.line {
            chart.draw_series(LineSeries::new(pts.iter().copied(), style)).map_err(|e| err(&e))?;
        }
        match s.marker {
            Marker::None => {}
            Marker::Circle => {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 6, s.color.stroke_width(2))))
                    .map_err(|e| err(&e))?;
            }
            Marker::Triangle => {
                chart
                    .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 4, s.color.filled())))
                    .map_err(|e| err(&e))?;
            }
            Marker::Dot => {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 2, s.color.filled()))).map_err(|e| err(&e))?;
            }
        }
    }
    Ok(())
}

/// The legend column: one row per series (first panel first, a name shown
/// once), then the shading.
fn draw_legend(area: &DrawingArea<SVGBackend<'_>, Shift>, fig: &Figure<'_>) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let mut seen: Vec<&str> = Vec::new();
    let mut y = 18;
    let font = ("sans-serif", 14).into_font();
    for s in fig.panels.iter().flat_map(|p| p.series.iter()) {
        if seen.contains(&s.name) {
            continue;
        }
        seen.push(s.name);
        let style = s.color.stroke_width(2);
        if s.line && s.dashed {
            for x in [8, 20] {
                area.draw(&PathElement::new(vec![(x, y), (x + 8, y)], style)).map_err(|e| err(&e))?;
            }
        } else if s.line {
            area.draw(&PathElement::new(vec![(8, y), (36, y)], style)).map_err(|e| err(&e))?;
        }
        match s.marker {
            Marker::None => {}
            Marker::Circle => area.draw(&Circle::new((22, y), 6, s.color.stroke_width(2))).map_err(|e| err(&e))?,
            Marker::Triangle => area.draw(&TriangleMarker::new((22, y), 4, s.color.filled())).map_err(|e| err(&e))?,
            Marker::Dot => area.draw(&Circle::new((22, y), 3, s.color.filled())).map_err(|e| err(&e))?,
        }
        area.draw(&Text::new(s.name.to_string(), (44, y - 7), font.clone())).map_err(|e| err(&e))?;
        y += 24;
    }
    if !fig.shade.is_empty() {
        area.draw(&Rectangle::new([(8, y - 7), (36, y + 7)], SHADE.filled())).map_err(|e| err(&e))?;
        area.draw(&Text::new(fig.shade_label.to_string(), (44, y - 7), font)).map_err(|e| err(&e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_have_one_form_and_no_negative_zero() {
        assert_eq!(lin_tick(-0.0, 1.0), "0.0");
        assert_eq!(lin_tick(-1e-17, 0.5), "0.00");
        assert_eq!(lin_tick(0.25, 0.5), "0.25");
        assert_eq!(lin_tick(-0.3, 1.0), "-0.3");
        assert_eq!(lin_tick(15.0, 20.0), "15");
        assert_eq!(axis_range([0.0, 0.0].into_iter(), false, 0.05), Some((-1.0, 1.0)));
        let (lo, hi) = axis_range([0.2].into_iter(), false, 0.05).unwrap();
        assert!((lo - 0.19).abs() < 1e-15 && (hi - 0.21).abs() < 1e-15, "{lo} {hi}");
        for (v, s) in [(1e-5, "1e-5"), (1e-3, "1e-3"), (0.001, "1e-3"), (2e-2, "2e-2"), (1.0, "1e0")] {
            assert_eq!(log_tick(v), s);
        }
    }
}

//! SVG line plots (plotters, SVG backend only: no system fonts needed).

use std::path::Path;

use plotters::prelude::*;

use filippov::OutputError;

/// One named series of `(x, y)` points.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: Vec<(f64, f64)>,
    /// Draw markers at the points as well as the line.
    pub markers: bool,
}

/// A drawing failure (plotters renders into memory, so this is not an I/O
/// failure of the file system) as an output error for `path`.
fn draw_err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> OutputError + '_ {
    move |e| OutputError::new(path, std::io::Error::other(format!("plot: {e}")))
}

const COLORS: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

fn bounds(series: &[Series<'_>], log: bool) -> Option<(f64, f64, f64, f64)> {
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log || (*x > 0.0 && *y > 0.0)));
    let mut b: Option<(f64, f64, f64, f64)> = None;
    for &(x, y) in pts {
        b = Some(match b {
            None => (x, x, y, y),
            Some((x0, x1, y0, y1)) => (x0.min(x), x1.max(x), y0.min(y), y1.max(y)),
        });
    }
    b.map(|(x0, x1, y0, y1)| {
        if log {
            (x0 / 1.5, x1 * 1.5, y0 / 2.0, y1 * 2.0)
        } else {
            let (dx, dy) = ((x1 - x0).max(1e-12) * 0.02, (y1 - y0).max(1e-12) * 0.05);
            (x0 - dx, x1 + dx, y0 - dy, y1 + dy)
        }
    })
}

/// Write a line plot as SVG, all or nothing (rendered in memory, then
/// written with [`write_atomic`](crate::output::write_atomic)). With
/// `log_log`, both axes are logarithmic and non-positive points are left
/// out. Without any finite point (a run that failed before its first
/// output) the plot has empty axes on [0, 1] and says so in the title.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    log_log: bool,
) -> Result<(), OutputError> {
    let mut svg = String::new();
    render(&mut svg, path, title, x_label, y_label, series, log_log)?;
    crate::output::write_atomic(path, |w| std::io::Write::write_all(w, svg.as_bytes()))
}

fn render(
    svg: &mut String,
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    log_log: bool,
) -> Result<(), OutputError> {
    let out_err = |e: &dyn std::fmt::Display| draw_err(path)(e);
    let (bounds, title) = match bounds(series, log_log) {
        Some(b) => (b, title.to_string()),
        None if log_log => ((0.1, 10.0, 0.1, 10.0), format!("{title} (no finite points)")),
        None => ((0.0, 1.0, 0.0, 1.0), format!("{title} (no finite points)")),
    };
    let (x0, x1, y0, y1) = bounds;
    let title = title.as_str();
    let root = SVGBackend::with_string(svg, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| out_err(&e))?;
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw().map_err(|e| out_err(&e))?;
            for (k, s) in series.iter().enumerate() {
                let color = COLORS[k % COLORS.len()];
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_log || (*x > 0.0 && *y > 0.0)))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                    .map_err(|e| out_err(&e))?
                    .label(s.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
                if s.markers {
                    chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                        .map_err(|e| out_err(&e))?;
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| out_err(&e))?;
        }};
    }
    let mut builder = ChartBuilder::on(&root);
    builder.caption(title, ("sans-serif", 20)).margin(12).x_label_area_size(40).y_label_area_size(70);
    if log_log {
        draw!(builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()).map_err(|e| out_err(&e))?);
    } else {
        draw!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(|e| out_err(&e))?);
    }
    root.present().map_err(|e| out_err(&e))?;
    Ok(())
}

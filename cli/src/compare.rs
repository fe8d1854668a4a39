//! The main job: the same model run exact (event-driven, ideal Coulomb
//! friction) and regularized (`sgn → tanh(h/ε)`) for a list of ε, at the
//! same tolerances, compared on a common output grid.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::CliError;
use crate::catalogue::{self, Entry, Run};
use crate::plot::{
    Figure, IDEAL, Marker, Panel, REFERENCE, Series, line_plot, palette, sliding_intervals, write_figure,
};
use filippov::Method;
use filippov::OutputError;
use filippov::{Options, Semantics};

/// What to compare.
#[derive(Debug, Clone)]
pub struct Config {
    pub entry: &'static Entry,
    pub params: BTreeMap<&'static str, f64>,
    pub method: Method,
    pub eps: Vec<f64>,
    pub t_end: f64,
    pub rtol: f64,
    pub atol: f64,
    pub dt: f64,
    pub x0: Vec<f64>,
    /// Also run the regularized model with the stiff method (Ros4).
    pub stiff: bool,
    /// Step budget of each run. A regularized run with an explicit method
    /// whose predicted step count (it grows like 1/ε, extrapolated from a
    /// cheaper run) exceeds it is not started: its row says why.
    pub max_steps: usize,
}

impl Config {
    /// The defaults: ε = 2e-2, 1e-3, 1e-4, 1e-5; DP5 at rtol 1e-8, atol
    /// 1e-10, the regularized runs also with the stiff Ros4; grid 0.005 (the
    /// lesson's).
    pub fn new(entry: &'static Entry, params: BTreeMap<&'static str, f64>) -> Self {
        let x0 = catalogue::initial_state(entry, &params);
        Config {
            entry,
            params,
            method: Method::Dopri5,
            eps: vec![2e-2, 1e-3, 1e-4, 1e-5],
            t_end: entry.t_end,
            rtol: 1e-8,
            atol: 1e-10,
            dt: 0.005,
            x0,
            stiff: true,
            max_steps: 20_000_000,
        }
    }

    fn options(&self, semantics: Semantics) -> Options {
        Options::default()
            .rtol(self.rtol)
            .atol(self.atol)
            .uniform_grid(0.0, self.t_end, self.dt)
            .semantics(semantics)
            .max_steps(self.max_steps)
    }
}

/// One line of the comparison table.
#[derive(Debug, Clone)]
pub struct Row {
    /// `None` for the ideal (exact) run.
    pub eps: Option<f64>,
    /// The method of this run.
    pub method: Method,
    /// max |x_tanh − x_ideal| over the grid (first state component); NaN
    /// for a run that was not started.
    pub max_err: f64,
    /// `max_err` covers only the part of the grid reached before the run
    /// failed.
    pub partial: bool,
    /// Observed order in ε against the previous row.
    pub order: Option<f64>,
    pub rhs_evals: usize,
    pub steps: usize,
    pub rejected: usize,
    pub events: usize,
    pub wall_s: f64,
    /// The run's error, if it stopped early.
    pub failed: Option<String>,
}

/// The comparison: the ideal run, the regularized runs, the table.
pub struct Comparison {
    pub config: Config,
    pub ideal: Run,
    pub regularized: Vec<(f64, Run)>,
    pub rows: Vec<Row>,
}

/// Run the comparison.
pub fn compare(config: Config) -> Result<Comparison, CliError> {
    let run_with = |m: Method, s: Semantics| {
        catalogue::run(config.entry, &config.params, m, config.t_end, &config.x0, &config.options(s))
    };
    // The stiff method's cost does not grow like 1/eps, so it cannot be
    // predicted that way; it stays within a small multiple of the ideal
    // run's steps where the regularization means anything (lesson: 3,871 to
    // 7,375 steps against 365). A run that needs 1000 times the ideal run's
    // steps is stopped there instead of running for minutes.
    let run_stiff = |method: Method, s: Semantics, ideal_steps: usize| {
        let budget = config.max_steps.min((1000 * ideal_steps).max(100_000));
        let opts = config.options(s).max_steps(budget);
        catalogue::run(config.entry, &config.params, method, config.t_end, &config.x0, &opts)
    };
    if config.entry.impacts {
        return Err(CliError::NotComparable {
            name: config.entry.name.to_string(),
            why: "its impacts are reset guards, which every semantics keeps: the regularized runs would repeat the ideal one (simulate it instead)",
        });
    }
    let ideal = run_with(config.method, Semantics::Exact)?;
    if let Some(e) = &ideal.error {
        return Err(e.clone().into());
    }
    let mut rows = vec![Row {
        eps: None,
        method: config.method,
        max_err: 0.0,
        order: None,
        rhs_evals: ideal.stats.rhs_evals,
        steps: ideal.stats.steps,
        rejected: ideal.stats.rejected,
        events: ideal.stats.events,
        wall_s: ideal.wall_s,
        failed: None,
        partial: false,
    }];
    let mut regularized = Vec::new();
    let mut methods = vec![config.method];
    if config.stiff && !config.method.is_implicit() {
        methods.push(Method::Ros4);
    }
    for &method in &methods {
        let mut prev: Option<(f64, f64)> = None;
        // (eps, steps) of the cheapest-to-extrapolate completed run: the step
        // count of an explicit method grows like 1/eps (the tanh law is stiff)
        let mut calibration: Option<(f64, usize)> = None;
        for &eps in &config.eps {
            if !method.is_implicit() {
                if calibration.is_none() && eps < 1e-2 {
                    // a cheap pilot run to predict the cost
                    let pilot = run_with(method, Semantics::Tanh(1e-2))?;
                    if pilot.error.is_none() {
                        calibration = Some((1e-2, pilot.stats.steps));
                    }
                }
                if let Some((e0, s0)) = calibration {
                    let predicted = s0 as f64 * (e0 / eps).max(1.0);
                    if predicted > config.max_steps as f64 {
                        rows.push(Row {
                            eps: Some(eps),
                            method,
                            max_err: f64::NAN,
                            partial: false,
                            order: None,
                            rhs_evals: 0,
                            steps: 0,
                            rejected: 0,
                            events: 0,
                            wall_s: 0.0,
                            failed: Some(format!(
                                "not run: would need about {} steps (extrapolated as 1/eps from eps = {}), budget {}",
                                crate::output::num(predicted.round()),
                                crate::output::num(e0),
                                config.max_steps
                            )),
                        });
                        continue;
                    }
                }
            }
            let r = if method.is_implicit() {
                run_stiff(method, Semantics::Tanh(eps), ideal.stats.steps)?
            } else {
                run_with(method, Semantics::Tanh(eps))?
            };
            if r.error.is_none() && calibration.is_none_or(|(e0, _)| eps < e0) {
                calibration = Some((eps, r.stats.steps));
            }
            let n = r.t.len().min(ideal.t.len());
            let max_err = (0..n).map(|i| (r.x[i][0] - ideal.x[i][0]).abs()).fold(0.0, f64::max);
            let failed = r.error.as_ref().map(|e| e.to_string());
            let partial = failed.is_some() && n < ideal.t.len();
            let order = match (prev, &failed) {
                (Some((e0, err0)), None) if max_err > 0.0 && err0 > 0.0 => {
                    Some((err0 / max_err).ln() / (e0 / eps).ln())
                }
                _ => None,
            };
            if failed.is_none() {
                prev = Some((eps, max_err));
            }
            rows.push(Row {
                eps: Some(eps),
                method,
                max_err,
                order,
                partial,
                rhs_evals: r.stats.rhs_evals,
                steps: r.stats.steps,
                rejected: r.stats.rejected,
                events: r.stats.events,
                wall_s: r.wall_s,
                failed,
            });
            // plots and traces: the main method's runs
            if method == config.method {
                regularized.push((eps, r));
            }
        }
    }
    Ok(Comparison { config, ideal, regularized, rows })
}

impl Comparison {
    /// The table as text.
    pub fn table(&self) -> String {
        let c = &self.config;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "model {}: ideal (exact, event-driven, {}) vs tanh(v/eps) friction, rtol {:e}, atol {:e}, grid {} on [0, {}]",
            c.entry.name,
            c.method.name(),
            c.rtol,
            c.atol,
            c.dt,
            c.t_end
        );
        let _ = writeln!(
            s,
            "{:<10} {:<7} {:>14} {:>8} {:>12} {:>10} {:>9} {:>7} {:>10}",
            "eps", "method", "max|dx|", "order", "rhs_evals", "steps", "rejected", "events", "wall_s"
        );
        for r in &self.rows {
            let eps = r.eps.map_or("ideal".to_string(), |e| format!("{e:.0e}"));
            let err = if r.eps.is_none() || r.max_err.is_nan() {
                "-".to_string()
            } else if r.partial {
                format!("{:.3e}*", r.max_err)
            } else {
                format!("{:.3e}", r.max_err)
            };
            let order = r.order.map_or("-".to_string(), |o| format!("{o:.2}"));
            let _ = writeln!(
                s,
                "{eps:<10} {:<7} {err:>14} {order:>8} {:>12} {:>10} {:>9} {:>7} {:>10.4}{}",
                r.method.name(),
                r.rhs_evals,
                r.steps,
                r.rejected,
                r.events,
                r.wall_s,
                match &r.failed {
                    Some(f) if r.steps == 0 && r.max_err.is_nan() => format!("  SKIPPED, {f}"),
                    Some(f) => format!("  FAILED: {f}"),
                    None => String::new(),
                }
            );
        }
        if self.rows.iter().any(|r| r.partial) {
            let _ = writeln!(s, "* over the part of the grid reached before the run failed");
        }
        s
    }

    /// The table as CSV (`max_abs_dx` empty for a run not started;
    /// `partial` true where it covers only part of the grid).
    fn write_table_csv(&self, file: impl std::io::Write) -> std::io::Result<()> {
        let mut w = csv::Writer::from_writer(file);
        w.write_record([
            "eps",
            "method",
            "max_abs_dx",
            "order",
            "rhs_evals",
            "steps",
            "rejected",
            "events",
            "wall_s",
            "failed",
            "partial",
        ])?;
        for r in &self.rows {
            w.write_record([
                r.eps.map_or("ideal".into(), |e| e.to_string()),
                r.method.name().to_string(),
                if r.max_err.is_nan() { String::new() } else { r.max_err.to_string() },
                r.order.map_or(String::new(), |o| o.to_string()),
                r.rhs_evals.to_string(),
                r.steps.to_string(),
                r.rejected.to_string(),
                r.events.to_string(),
                r.wall_s.to_string(),
                r.failed.clone().unwrap_or_default(),
                r.partial.to_string(),
            ])?;
        }
        w.flush()?;
        Ok(())
    }

    /// Write the CSV traces, the event log, the table and the SVG plots
    /// into `dir`; returns the files written.
    pub fn write(&self, dir: &Path) -> Result<Vec<String>, OutputError> {
        std::fs::create_dir_all(dir).map_err(|e| OutputError::new(dir, e))?;
        let mut files = Vec::new();
        let mut put = |name: String| {
            files.push(dir.join(&name).display().to_string());
            dir.join(name)
        };
        self.ideal.write_csv(put("ideal.csv".into()))?;
        self.ideal.write_events_csv(put("ideal_events.csv".into()))?;
        for (eps, r) in &self.regularized {
            r.write_csv(put(format!("tanh_eps{eps:.0e}.csv")))?;
        }
        // the table as CSV
        let path = put("compare.csv".into());
        filippov::write_atomic(&path, |file| self.write_table_csv(file))?;

        self.write_plots(&mut put)?;
        Ok(files)
    }

    /// The plots: `traces.svg` (the first state and, below it, the second
    /// against time, the ideal run's stick phases shaded), `phase.svg`,
    /// `error.svg` (one series per method). Colours: ideal black (dashed,
    /// on top), the k-th ε the k-th [`palette`] colour.
    fn write_plots(&self, put: &mut impl FnMut(String) -> std::path::PathBuf) -> Result<(), OutputError> {
        let names: Vec<String> = self.regularized.iter().map(|(e, _)| format!("tanh, eps = {e:.0e}")).collect();
        let trace = |r: &Run, j: usize| r.t.iter().zip(&r.x).map(|(t, x)| (*t, x[j])).collect::<Vec<_>>();
        let phase = |r: &Run| r.x.iter().map(|x| (x[0], x[1])).collect::<Vec<_>>();
        let ideal_name = "ideal (exact)";
        // every series of one state: the regularized runs, then the ideal
        // run last, dashed, drawn on top
        let state_series = |j: usize| {
            let mut v: Vec<Series> = self
                .regularized
                .iter()
                .zip(&names)
                .enumerate()
                .map(|(k, ((_, r), name))| Series::line(name, trace(r, j), palette(k)))
                .collect();
            v.push(Series::line(ideal_name, trace(&self.ideal, j), IDEAL).dashed());
            v
        };
        let states = &self.ideal.names;
        let mut panels = vec![Panel { y_label: &states[0], series: state_series(0) }];
        if states.len() >= 2 {
            panels.push(Panel { y_label: &states[1], series: state_series(1) });
        }
        let t_end = self.ideal.t.last().copied().unwrap_or(self.config.t_end);
        let title = format!("{}: ideal vs regularized friction", self.config.entry.name);
        write_figure(
            &put("traces.svg".into()),
            &Figure {
                title: &title,
                x_label: "t",
                panels,
                log_log: false,
                shade: sliding_intervals(&self.ideal.events, t_end),
                shade_label: "ideal run stuck",
            },
        )?;
        if states.len() >= 2 {
            let mut phases: Vec<Series> = self
                .regularized
                .iter()
                .zip(&names)
                .enumerate()
                .map(|(k, ((_, r), name))| Series::line(name, phase(r), palette(k)))
                .collect();
            phases.push(Series::line(ideal_name, phase(&self.ideal), IDEAL).dashed());
            line_plot(
                &put("phase.svg".into()),
                &format!("{title}: phase portrait"),
                &states[0],
                &states[1],
                phases,
                false,
            )?;
        }
        // one series per method, in the order of the table
        let mut methods: Vec<Method> = Vec::new();
        for r in self.rows.iter().filter(|r| r.eps.is_some()) {
            if !methods.contains(&r.method) {
                methods.push(r.method);
            }
        }
        let errs = |m: Method| -> Vec<(f64, f64)> {
            self.rows
                .iter()
                .filter(|r| r.method == m && r.failed.is_none())
                .filter_map(|r| r.eps.map(|e| (e, r.max_err)))
                .collect()
        };
        let mut series: Vec<Series> = methods
            .iter()
            .enumerate()
            .map(|(k, &m)| {
                let s = Series::line(m.name(), errs(m), palette(k));
                if k == 0 { s.marker(Marker::Circle) } else { s.dashed().marker(Marker::Triangle) }
            })
            .filter(|s| !s.points.is_empty())
            .collect();
        if series.iter().map(|s| s.points.len()).sum::<usize>() >= 2 {
            // a reference line of slope 1 through the smallest ε of the first method
            let (e_min, err_min) =
                series[0].points.iter().copied().fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
            let all_eps = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
            let (lo, hi) = all_eps.fold((f64::INFINITY, 0.0_f64), |(lo, hi), e| (lo.min(e), hi.max(e)));
            let reference = vec![(lo, err_min * lo / e_min), (hi, err_min * hi / e_min)];
            series.push(Series::line("slope 1", reference, REFERENCE).dashed());
            line_plot(
                &put("error.svg".into()),
                &format!("{}: max |x_tanh - x_ideal| on the grid against eps", self.config.entry.name),
                "eps",
                "max |dx|",
                series,
                true,
            )?;
        }
        Ok(())
    }
}

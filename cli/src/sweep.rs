//! `filippov sweep`: one catalogue model over a grid of parameter values
//! (the library's [`filippov::Sweep`], in parallel), one CSV row per run
//! (the swept values, events, stuck fraction, amplitude, period, failure)
//! and a bifurcation diagram (the Poincaré points of each run against the
//! first swept parameter, a scatter series).
//!
//! The section, the measured state and the stuck guard default per model
//! ([`defaults`]); `--section`, `--observe` and `--guard` override them.

use std::collections::BTreeMap;
use std::path::Path;

use filippov::{Direction, EventKind, Failure, Measure, Method, Options, OutputError, Section, Summary, Sweep};

use crate::catalogue::{self, Entry};
use crate::output::num;
use crate::plot::{Figure, Panel, Series, palette, write_figure};

/// One `--param NAME=START:STOP:COUNT`: the name and its values
/// ([`filippov::linspace`]: both ends included; `START > STOP` sweeps
/// downwards; `COUNT = 1` needs `START = STOP`).
///
/// # Errors
///
/// A message naming the argument: not `NAME=START:STOP:COUNT`, a value
/// that is not a finite number, a count that is not a positive integer,
/// or a range [`filippov::linspace`] refuses.
pub fn parse_param(s: &str) -> Result<(String, Vec<f64>), String> {
    let bad = || format!("--param '{}' is not NAME=START:STOP:COUNT", s.escape_default());
    let (name, range) = s.split_once('=').ok_or_else(bad)?;
    let parts: Vec<&str> = range.split(':').collect();
    let [start, stop, count] = parts[..] else { return Err(bad()) };
    let name = name.trim();
    if name.is_empty() {
        return Err(bad());
    }
    let number = |v: &str, what: &str| -> Result<f64, String> {
        match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(format!("--param {name}: {what} '{}' is not a finite number", v.escape_default())),
        }
    };
    let (start, stop) = (number(start, "start")?, number(stop, "stop")?);
    let count: usize = count.trim().parse().map_err(|e: std::num::ParseIntError| {
        let why = if *e.kind() == std::num::IntErrorKind::PosOverflow {
            format!("is too large (at most {} points)", filippov::MAX_SWEEP_POINTS)
        } else {
            "is not a positive integer".to_string()
        };
        format!("--param {name}: count '{}' {why}", count.escape_default())
    })?;
    let values = filippov::linspace(start, stop, count).map_err(|e| format!("--param {name}: {e}"))?;
    Ok((name.to_string(), values))
}

/// What a run's section is, as the command line names it.
#[derive(Debug, Clone, PartialEq)]
pub enum SectionSpec {
    /// The stick onsets (entries into sticking / sliding) of the stuck guard.
    Stick,
    /// A state crossing a level: `STATE=VALUE[:rising|:falling|:any]`.
    Level { state: String, value: f64, direction: Direction },
}

impl SectionSpec {
    /// `stick` or `STATE=VALUE[:rising|:falling|:any]` (rising by default).
    ///
    /// # Errors
    ///
    /// A message naming the text when it is neither.
    pub fn parse(s: &str) -> Result<Self, String> {
        if s == "stick" {
            return Ok(SectionSpec::Stick);
        }
        let bad = || format!("--section '{}' is not 'stick' or STATE=VALUE[:rising|:falling|:any]", s.escape_default());
        let (state, rest) = s.split_once('=').ok_or_else(bad)?;
        let (value, direction) = match rest.split_once(':') {
            Some((v, "rising")) => (v, Direction::Rising),
            Some((v, "falling")) => (v, Direction::Falling),
            Some((v, "any")) => (v, Direction::Any),
            Some(_) => return Err(bad()),
            None => (rest, Direction::Rising),
        };
        let value: f64 = value.trim().parse().ok().filter(|v: &f64| v.is_finite()).ok_or_else(bad)?;
        Ok(SectionSpec::Level { state: state.trim().to_string(), value, direction })
    }
}

/// The section, the measured state and the documented reason, per
/// catalogue model: the friction models cut at their stick onsets and
/// measure the position; the relay at `x1 = 0` rising, measuring `x2`;
/// the sliding-mode controller at `x2 = 0`, measuring `x1`; the pendulum at
/// its turning points `omega = 0` falling (the largest angle), measuring
/// `theta`. The stuck guard defaults to the model's first guard.
#[must_use]
pub fn defaults(model: &str) -> (&'static str, &'static str) {
    match model {
        "belt2" => ("stick", "x1"),
        "relay" => ("x1=0:rising", "x2"),
        "smc" => ("x2=0:any", "x1"),
        "pendulum" => ("omega=0:falling", "theta"),
        // the impact models: the apexes (turning points away from the stop)
        "bouncing-ball" | "impact-oscillator" => ("v=0:falling", "x"),
        "backlash" => ("v2=0:falling", "x2"),
        // lesson, coulomb, stribeck-belt
        _ => ("stick", "x"),
    }
}

/// The initial state of one point: the model's for its parameters, with
/// the `--init` overrides.
#[must_use]
pub fn point_state(entry: &Entry, params: &BTreeMap<&'static str, f64>, init: &[(usize, f64)]) -> Vec<f64> {
    let mut x0 = catalogue::initial_state(entry, params);
    for &(i, v) in init {
        x0[i] = v;
    }
    x0
}

/// A sweep of a catalogue model, all inputs checked.
pub struct Config<'a> {
    pub entry: &'static Entry,
    /// The swept parameters' names, in the order given.
    pub swept: Vec<String>,
    /// One point per run: the swept values (in `swept` order), the
    /// resolved parameters and the run's options.
    pub points: Vec<(Vec<f64>, BTreeMap<&'static str, f64>, Options)>,
    /// The `--init` overrides `(state index, value)` of each point's
    /// initial state ([`catalogue::initial_state`]: it may depend on the
    /// point's parameters, the bouncing ball's `h0`).
    pub init: Vec<(usize, f64)>,
    pub method: Method,
    pub t_end: f64,
    pub transient: f64,
    pub section: SectionSpec,
    /// Index of the measured state.
    pub observe: usize,
    /// Name of the stuck guard (`None`: a model without guards).
    pub guard: Option<String>,
    pub period_rtol: f64,
    /// Threads (0: rayon's default).
    pub threads: usize,
    pub title: &'a str,
}

/// One row of the sweep.
pub struct Row {
    pub values: Vec<f64>,
    pub summary: Summary,
}

/// Run every point ([`filippov::Sweep`]; rows in input order, the same
/// whatever the threads): each run analysed from `transient` to `t_end`
/// by a [`Measure`] of the configured section, state and guard. A run that
/// fails (a setup error, a run error, a panic) is a row with its failure.
#[must_use]
pub fn run(cfg: &Config<'_>) -> Vec<Row> {
    let rows = Sweep::new().threads(cfg.threads).run(&cfg.points, |(values, params, opts)| {
        let x0 = point_state(cfg.entry, params, &cfg.init);
        let r = catalogue::run(cfg.entry, params, cfg.method, cfg.t_end, &x0, opts);
        let summary = match r {
            Err(crate::CliError::Filippov(filippov::Error::Setup(e))) => Summary::failed(Some(Failure::Setup(e))),
            Err(e) => Summary::failed(Some(Failure::Other(e.to_string()))),
            Ok(run) => {
                let sol = &run.solution;
                // the guard's handle, from the run's own events (a guard
                // without events never stuck and has no stick onsets)
                let guard = cfg
                    .guard
                    .as_deref()
                    .and_then(|name| sol.events.iter().map(|e| e.guard).find(|&g| sol.guard_name(g) == Some(name)));
                let mut m = Measure::new(cfg.observe).transient(cfg.transient).period_rtol(cfg.period_rtol);
                if let Some(g) = guard {
                    m = m.stuck(g);
                }
                let section = match &cfg.section {
                    SectionSpec::Stick => guard.map(|guard| Section::Events { guard, kind: EventKind::StickBegin }),
                    SectionSpec::Level { state, value, direction } => cfg
                        .entry
                        .states
                        .iter()
                        .position(|s| s == state)
                        .map(|component| Section::Level { component, value: *value, direction: *direction }),
                };
                if let Some(s) = section {
                    m = m.section(s);
                }
                let mut s = m.summary(sol);
                if cfg.guard.is_some() && s.stuck_fraction.is_none() {
                    s.stuck_fraction = Some(0.0);
                }
                s.failure = run.error.map(Failure::Run);
                s
            }
        };
        Row { values: values.clone(), summary }
    });
    rows.into_iter()
        .zip(&cfg.points)
        .map(|(r, (values, _, _))| {
            r.unwrap_or_else(|p| Row { values: values.clone(), summary: Summary::failed(Some(p.into())) })
        })
        .collect()
}

/// The CSV columns after the swept parameters.
pub const COLUMNS: [&str; 5] = ["events", "stuck_fraction", "amplitude", "period", "failure"];

/// Write the rows as CSV: the swept parameters, then [`COLUMNS`]. Empty
/// cells: no stuck guard, no amplitude (no point in the window), no period
/// found, no failure. Numbers in full precision (they read back to the
/// same `f64`).
///
/// # Errors
///
/// [`OutputError`] naming `path`.
pub fn write_csv(path: &Path, swept: &[String], rows: &[Row]) -> Result<(), OutputError> {
    filippov::write_atomic(path, |w| write_csv_to(w, swept, rows))
}

/// [`write_csv`] to any writer.
///
/// # Errors
///
/// The writer's I/O error.
pub fn write_csv_to<W: std::io::Write>(w: W, swept: &[String], rows: &[Row]) -> std::io::Result<()> {
    let cell = |v: Option<f64>| v.filter(|v| v.is_finite()).map_or(String::new(), num);
    {
        let mut wtr = csv::Writer::from_writer(w);
        let header: Vec<&str> = swept.iter().map(String::as_str).chain(COLUMNS).collect();
        wtr.write_record(&header)?;
        for r in rows {
            let s = &r.summary;
            let mut rec: Vec<String> = r.values.iter().map(|v| num(*v)).collect();
            rec.push(s.events.to_string());
            rec.push(cell(s.stuck_fraction));
            rec.push(cell(Some(s.amplitude)));
            rec.push(cell(s.period.map(|p| p.period)));
            rec.push(s.failure.as_ref().map_or(String::new(), |f| f.to_string()));
            wtr.write_record(&rec)?;
        }
        wtr.flush()
    }
}

/// The bifurcation diagram: every run's Poincaré points (the measured
/// state at each section crossing in the window) against the first swept
/// parameter, a scatter series (markers, no lines); failed runs are left
/// out.
///
/// # Errors
///
/// [`OutputError`] naming `path`.
pub fn write_plot(path: &Path, cfg: &Config<'_>, rows: &[Row]) -> Result<(), OutputError> {
    let points: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.summary.failure.is_none())
        .flat_map(|r| r.summary.points.iter().map(|&y| (r.values[0], y)))
        .collect();
    let observed = cfg.entry.states[cfg.observe];
    let section = match &cfg.section {
        SectionSpec::Stick => format!("{observed} at stick onsets"),
        SectionSpec::Level { state, value, .. } => format!("{observed} at {state} = {}", num(*value)),
    };
    let fig = Figure {
        title: cfg.title,
        x_label: &cfg.swept[0],
        panels: vec![Panel { y_label: observed, series: vec![Series::scatter(&section, points, palette(0))] }],
        log_log: false,
        shade: Vec::new(),
        shade_label: "",
    };
    write_figure(path, &fig)
}

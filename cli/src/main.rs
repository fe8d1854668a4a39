//! The `filippov` command line: the model catalogue, single runs, the
//! ideal-vs-regularized comparison (the main job) and parameter sweeps.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use filippov::{EventKind, Method, Options, Semantics};
use filippov_cli::catalogue::{self, CATALOGUE, Entry};
use filippov_cli::compare::{Config, compare};
use filippov_cli::output::num;
use filippov_cli::plot::{
    Figure, IDEAL, Marker, Panel, Series, contact_intervals, palette, refine_output, sliding_intervals,
    trace_with_jumps, write_figure,
};

#[derive(Parser)]
#[command(
    name = "filippov",
    version,
    about = "Event-driven simulation of nonsmooth dynamical systems",
    subcommand_required = true,
    arg_required_else_help = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The error tolerances of `simulate` and `compare`, with their defaults.
#[derive(clap::Args)]
struct Tol {
    #[arg(long, default_value_t = 1e-8, allow_hyphen_values = true)]
    rtol: f64,
    #[arg(long, default_value_t = 1e-10, allow_hyphen_values = true)]
    atol: f64,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in models, their parameters and states.
    Models,
    /// Simulate one model.
    Simulate {
        /// Model name (see `filippov models`).
        model: String,
        /// Set a parameter, NAME=VALUE (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE", allow_hyphen_values = true)]
        set: Vec<String>,
        /// Set an initial state component, STATE=VALUE (repeatable).
        #[arg(long = "init", value_name = "STATE=VALUE", allow_hyphen_values = true)]
        init: Vec<String>,
        /// End time (default: the model's).
        #[arg(long, allow_hyphen_values = true)]
        t_end: Option<f64>,
        /// Method: rk4, dp5, dop853, ros4 or rodas5p (stiff).
        #[arg(long, default_value = "dp5")]
        method: String,
        #[command(flatten)]
        tol: Tol,
        /// Fixed step (RK4; for dp5/dop853 switches error control off).
        #[arg(long, allow_hyphen_values = true)]
        h: Option<f64>,
        /// Output grid spacing (default: every accepted step and event).
        #[arg(long, allow_hyphen_values = true)]
        grid: Option<f64>,
        /// How the run treats sgn: exact, naive, tanh:EPS, or tanh (EPS = the
        /// model's parameter vs, for models that have one) (also --switching)
        #[arg(long, alias = "switching", default_value = "exact", allow_hyphen_values = true)]
        semantics: String,
        /// Largest number of steps.
        #[arg(long, default_value_t = 1_000_000, allow_hyphen_values = true)]
        max_steps: i64,
        /// Trajectory CSV (`t,<states>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Event log CSV (`t,guard,kind,...`).
        #[arg(long)]
        events: Option<PathBuf>,
        /// SVG plot of the states against time.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print run statistics as one JSON object on stderr.
        #[arg(long)]
        stats: bool,
    },
    /// Sweep a model over a grid of parameter values (in parallel): one CSV
    /// row per run and a bifurcation diagram.
    Sweep {
        /// Model name (see `filippov models`).
        model: String,
        /// A swept parameter, NAME=START:STOP:COUNT (both ends included;
        /// repeatable: every combination, the first varying slowest).
        #[arg(long = "param", value_name = "NAME=START:STOP:COUNT", required = true, allow_hyphen_values = true)]
        param: Vec<String>,
        /// Set a fixed parameter, NAME=VALUE (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE", allow_hyphen_values = true)]
        set: Vec<String>,
        /// Set an initial state component, STATE=VALUE (repeatable).
        #[arg(long = "init", value_name = "STATE=VALUE", allow_hyphen_values = true)]
        init: Vec<String>,
        /// End time of every run.
        #[arg(long, allow_hyphen_values = true)]
        t_end: f64,
        /// Start of the analysis window: t < T0 is discarded as transient.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        transient: f64,
        /// Method: rk4, dp5, dop853, ros4 or rodas5p (stiff).
        #[arg(long, default_value = "dp5")]
        method: String,
        #[command(flatten)]
        tol: Tol,
        /// Fixed step (RK4; for dp5/dop853 switches error control off).
        #[arg(long, allow_hyphen_values = true)]
        h: Option<f64>,
        /// How the runs treat sgn: exact, naive, tanh:EPS, or tanh (as simulate).
        #[arg(long, alias = "switching", default_value = "exact", allow_hyphen_values = true)]
        semantics: String,
        /// Largest number of steps of each run.
        #[arg(long, default_value_t = 1_000_000, allow_hyphen_values = true)]
        max_steps: i64,
        /// Poincaré section: stick (the stick onsets of --guard) or
        /// STATE=VALUE[:rising|:falling|:any] (default: the model's, see the guide).
        #[arg(long, allow_hyphen_values = true)]
        section: Option<String>,
        /// The state whose amplitude and section values are reported (default: the model's).
        #[arg(long)]
        observe: Option<String>,
        /// The guard whose stuck fraction is reported and whose stick onsets
        /// are the `stick` section (default: the model's first guard).
        #[arg(long)]
        guard: Option<String>,
        /// Tolerance of the period detection on the section's states (default: 1000 rtol).
        #[arg(long, allow_hyphen_values = true)]
        period_rtol: Option<f64>,
        /// Threads (default: all cores; 1: one run after the other).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// The CSV table, one row per run (default: printed).
        #[arg(long)]
        out: Option<PathBuf>,
        /// SVG bifurcation diagram: the section values against the first swept parameter.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// The main job: ideal vs regularized friction, side by side.
    Compare {
        /// Model name (default: the lesson's worked example).
        #[arg(default_value = "lesson")]
        model: String,
        /// Comma-separated regularization widths.
        #[arg(long, default_value = "2e-2,1e-3,1e-4,1e-5", allow_hyphen_values = true)]
        eps: String,
        /// Set a parameter, NAME=VALUE (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE", allow_hyphen_values = true)]
        set: Vec<String>,
        /// Method for both runs: dp5, dop853, ros4 or rodas5p (the regularized
        /// runs are repeated with ros4 unless the method is a stiff one).
        #[arg(long, default_value = "dp5")]
        method: String,
        #[command(flatten)]
        tol: Tol,
        /// Where the CSV traces and SVG plots go.
        #[arg(long, default_value = "out/compare")]
        out_dir: PathBuf,
    },
}

/// Print to stdout, ignoring a closed pipe (`filippov models | head`).
macro_rules! out {
    ($($arg:tt)*) => {{
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// Quote user text for a one-line message: control characters escaped,
/// long text shortened.
fn quote(s: &str) -> String {
    let mut q: String = s.chars().take(60).flat_map(char::escape_default).collect();
    if s.chars().count() > 60 {
        q.push_str("...");
    }
    format!("'{q}'")
}

/// Numbers in a library message in their compact form ([`num`]): a time of
/// 1e-300 prints as `1e-300`, not 300 digits. (The library formats most
/// numbers of its setup and run messages with `{}`.) Only numbers the
/// library formatted are rewritten, to the same value: runs of number
/// characters longer than 17 that read as an `f64` and stand alone, after
/// the start, a space, `(`, `[` or `=` and before the end, a space, `)`,
/// `]`, `,`, `;`, `:` or a closing `.`. A number inside a word, a name or a
/// path (`run_000000000000000001.csv`, `lesson123456789012345678`,
/// `/x/000000000000000001`) or in quotes is user text and stays as it is;
/// messages that carry a path (output errors) are not passed here at all.
fn compact_numbers(s: &str) -> String {
    let is_num = |c: char| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-' | '+');
    let opens = |c: Option<char>| c.is_none_or(|c| c == ' ' || matches!(c, '(' | '[' | '='));
    let closes = |c: Option<char>| c.is_none_or(|c| c == ' ' || matches!(c, ')' | ']' | ',' | ';' | ':'));
    let chars: Vec<char> = s.chars().collect();
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    while i < chars.len() {
        if !is_num(chars[i]) {
            out.push(chars[i]);
            i += 1;
            continue;
        }
        let start = i;
        while i < chars.len() && is_num(chars[i]) {
            i += 1;
        }
        let run: String = chars[start..i].iter().collect();
        // a closing full stop ends the sentence, not the number
        let (body, stop) = match run.strip_suffix('.') {
            Some(b) if closes(chars.get(i).copied()) => (b, "."),
            _ => (run.as_str(), ""),
        };
        let alone = opens(start.checked_sub(1).map(|k| chars[k])) && closes(chars.get(i).copied());
        match body.parse::<f64>() {
            Ok(v) if alone && body.len() > 17 && body.starts_with(|c: char| c.is_ascii_digit() || c == '-') => {
                out.push_str(&num(v));
                out.push_str(stop);
            }
            _ => out.push_str(&run),
        }
    }
    out
}

/// A library error of a catalogue run or the comparison, for a message:
/// setup and run errors with their numbers compacted; output errors (they
/// name a path, user text) as they are.
fn library_message(e: &filippov_cli::CliError) -> String {
    match e {
        filippov_cli::CliError::Filippov(filippov::Error::Output(o)) => o.to_string(),
        other => compact_numbers(&other.to_string()),
    }
}

/// A message as one line of reasonable length: control characters
/// escaped, cut after 400 characters (clap echoes values whole).
fn one_line(s: &str) -> String {
    const MAX: usize = 400;
    let mut out = String::new();
    for (k, c) in s.chars().enumerate() {
        if k == MAX {
            out.push_str("...");
            break;
        }
        if c.is_control() { out.extend(c.escape_default()) } else { out.push(c) }
    }
    out
}

fn parse_value(s: &str, what: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("{what}: {} is not a number", quote(s)))?;
    if !v.is_finite() {
        return Err(format!("{what}: {} is not finite", quote(s)));
    }
    Ok(v)
}

fn parse_assignments(items: &[String], what: &str) -> Result<BTreeMap<String, f64>, String> {
    let mut out = BTreeMap::new();
    for item in items {
        let (name, value) = item.split_once('=').ok_or_else(|| format!("{what} {} is not NAME=VALUE", quote(item)))?;
        out.insert(name.trim().to_string(), parse_value(value, &format!("{what} {}", quote(name.trim())))?);
    }
    Ok(out)
}

fn model_entry(name: &str) -> Result<&'static Entry, String> {
    catalogue::entry(name).ok_or_else(|| {
        let names: Vec<&str> = CATALOGUE.iter().map(|e| e.name).collect();
        format!("unknown model {} (models: {})", quote(name), names.join(", "))
    })
}

/// `--semantics`: `exact`, `naive`, `tanh:EPS`, or `tanh` alone with the
/// model's default width `default_tanh` (its parameter `vs`, as set).
fn parse_semantics(s: &str, default_tanh: Option<f64>) -> Result<Semantics, String> {
    match s {
        "exact" => Ok(Semantics::Exact),
        "naive" => Ok(Semantics::Naive),
        "tanh" => match default_tanh {
            Some(e) => Ok(Semantics::Tanh(e)),
            None => Err("tanh needs a width: tanh:EPS (this model has no default width 'vs')".into()),
        },
        _ => match s.strip_prefix("tanh:") {
            Some(eps) => {
                let e = parse_value(eps, "tanh width")?;
                if e > 0.0 { Ok(Semantics::Tanh(e)) } else { Err(format!("tanh width {} must be positive", num(e))) }
            }
            None => Err(format!("unknown semantics {} (exact, naive, tanh:EPS or tanh)", quote(s))),
        },
    }
}

fn positive(v: f64, what: &str) -> Result<f64, String> {
    if v > 0.0 && v.is_finite() { Ok(v) } else { Err(format!("{what} = {} must be positive and finite", num(v))) }
}

fn models() {
    for e in CATALOGUE {
        out!("{}: {}", e.name, e.doc);
        let init: Vec<String> = e.init.iter().map(|v| num(*v)).collect();
        out!("  states: {} (initial {}), t_end {}", e.states.join(", "), init.join(", "), num(e.t_end));
        for p in e.params {
            let default = if p.default.is_nan() { "(see doc)".to_string() } else { num(p.default) };
            out!("  {:<8} = {:<10} [{}] {} (valid: {})", p.name, default, p.unit, p.doc, p.range);
        }
    }
}

/// The samples of `simulate --plot` over the run's span, at least: the
/// dense output fills the longer steps (the SVG is 960 pixels wide).
const PLOT_RESOLUTION: usize = 1000;

/// `simulate --plot`: the states against time, one panel each (all in one
/// panel beyond four states), the k-th state in the k-th palette colour,
/// every jump drawn as a jump ([`trace_with_jumps`]: a vertical segment,
/// never a line across it); with up to four states the impacts (the state
/// before each reset) and the Zeno limits marked in black. Shaded: the
/// intervals where the event log has a guard sliding (a friction guard: the
/// block sticks) or a unilateral contact closed (at rest on the stop).
fn plot_run(path: &std::path::Path, title: &str, run: &catalogue::Run) -> Result<(), filippov::OutputError> {
    // the flights between impacts drawn as curves: the dense output sampled
    // where the steps are long
    let (t, x) = refine_output(&run.t, &run.x, |t| run.eval(t), PLOT_RESOLUTION);
    let trace = |j: usize| trace_with_jumps(&t, &x, &run.events, j);
    let marks = |kind: EventKind, after: bool, j: usize| -> Vec<(f64, f64)> {
        let value = |e: &filippov::Event| if after { e.x_after().get(j).copied() } else { e.x.get(j).copied() };
        run.events.iter().filter(|e| e.kind == kind).filter_map(|e| value(e).map(|v| (e.t, v))).collect()
    };
    let series: Vec<Series> =
        run.names.iter().enumerate().map(|(j, name)| Series::line(name, trace(j), palette(j))).collect();
    let panels: Vec<Panel> = if series.len() <= 4 {
        series
            .into_iter()
            .enumerate()
            .map(|(j, s)| {
                let mut panel = vec![s];
                for (name, kind, after, marker) in [
                    ("impact", EventKind::Reset, false, Marker::Triangle),
                    ("Zeno limit", EventKind::Zeno, true, Marker::Circle),
                ] {
                    let points = marks(kind, after, j);
                    if !points.is_empty() {
                        panel.push(Series { line: false, ..Series::line(name, points, IDEAL).marker(marker) });
                    }
                }
                Panel { y_label: &run.names[j], series: panel }
            })
            .collect()
    } else {
        vec![Panel { y_label: "state", series }]
    };
    let t_end = run.t.last().copied().unwrap_or(0.0);
    let sliding = sliding_intervals(&run.events, t_end);
    let contact = contact_intervals(&run.events, t_end);
    let shade_label = match (sliding.is_empty(), contact.is_empty()) {
        (false, false) => "sliding / stuck / in contact",
        (true, false) => "in contact",
        _ => "sliding / stuck",
    };
    let mut shade = sliding;
    shade.extend(contact);
    let fig = Figure { title, x_label: "t", panels, log_log: false, shade, shade_label };
    write_figure(path, &fig)
}

#[allow(clippy::too_many_arguments)]
fn simulate(
    model: &str,
    set: &[String],
    init: &[String],
    t_end: Option<f64>,
    method: &str,
    rtol: f64,
    atol: f64,
    h: Option<f64>,
    grid: Option<f64>,
    semantics: &str,
    max_steps: i64,
    out: Option<PathBuf>,
    events: Option<PathBuf>,
    plot: Option<PathBuf>,
    stats: bool,
) -> Result<(), String> {
    let entry = model_entry(model)?;
    let params = catalogue::resolve(entry, &parse_assignments(set, "parameter")?)?;
    let mut x0 = catalogue::initial_state(entry, &params);
    for (name, v) in parse_assignments(init, "initial state")? {
        let i = entry.states.iter().position(|s| *s == name).ok_or_else(|| {
            format!("model '{model}' has no state {} (states: {})", quote(&name), entry.states.join(", "))
        })?;
        x0[i] = v;
    }
    let t_end = t_end.unwrap_or(entry.t_end);
    if !(t_end > 0.0 && t_end.is_finite()) {
        return Err(format!("t-end = {} must be finite and after t0 = 0", num(t_end)));
    }
    if max_steps < 1 {
        return Err(format!("max-steps = {max_steps} must be a positive integer"));
    }
    let method: Method = method.parse().map_err(|e: filippov::UnknownMethod| e.to_string())?;
    let mut opts = Options::default()
        .rtol(positive(rtol, "rtol")?)
        .atol(positive(atol, "atol")?)
        .semantics(parse_semantics(semantics, catalogue::default_tanh_width(entry, &params))?)
        .max_steps(usize::try_from(max_steps).unwrap_or(usize::MAX));
    if let Some(h) = h {
        opts = opts.fixed_step(positive(h, "h")?);
    } else if method == Method::Rk4 {
        return Err("rk4 needs a step size: --h H".into());
    }
    if let Some(dt) = grid {
        opts = opts.try_uniform_grid(0.0, t_end, positive(dt, "grid")?).map_err(|e| compact_numbers(&e.to_string()))?;
    }
    if plot.is_some() {
        // the plot samples the steps between output points
        opts = opts.dense_output(true);
    }
    let run = catalogue::run(entry, &params, method, t_end, &x0, &opts).map_err(|e| library_message(&e))?;
    // Write everything that can be written; every failure is reported, the
    // solver's first.
    let mut problems: Vec<String> = Vec::new();
    let mut trace_written = false;
    if let Some(path) = &out {
        match run.write_csv(path) {
            Ok(()) => trace_written = true,
            Err(e) => problems.push(e.to_string()),
        }
    }
    if let Some(path) = &events {
        if let Err(e) = run.write_events_csv(path) {
            problems.push(e.to_string());
        }
    }
    if let Some(path) = &plot {
        if let Err(e) = plot_run(path, &format!("{model} ({})", method.name()), &run) {
            problems.push(e.to_string());
        }
    }
    if stats {
        let s = run.stats;
        eprintln!(
            "{{\"rhs_evals\": {}, \"steps\": {}, \"rejected\": {}, \"events\": {}, \"event_evals\": {}, \"dense_evals\": {}, \"guard_evals\": {}, \"wall_s\": {}}}",
            s.rhs_evals,
            s.steps,
            s.rejected,
            s.events,
            s.event_evals,
            s.dense_evals,
            s.guard_evals,
            num(run.wall_s)
        );
    }
    if out.is_none() {
        if let (Some(t), Some(x)) = (run.t.last(), run.x.last()) {
            let label = if run.error.is_some() { "last point before the failure: " } else { "" };
            out!(
                "{label}t = {}: {}",
                num(*t),
                run.names.iter().zip(x).map(|(n, v)| format!("{n} = {}", num(*v))).collect::<Vec<_>>().join(", ")
            );
        }
    }
    let solver = run
        .error
        .as_ref()
        .map(|e| compact_numbers(&e.to_string()))
        .map(|e| if trace_written { format!("{e} (trajectory up to the failure written)") } else { e });
    let all: Vec<String> = solver.into_iter().chain(problems).collect();
    if all.is_empty() { Ok(()) } else { Err(all.join("; also: ")) }
}

#[allow(clippy::too_many_arguments)]
fn compare_job(
    model: &str,
    eps: &str,
    set: &[String],
    method: &str,
    rtol: f64,
    atol: f64,
    out_dir: PathBuf,
) -> Result<(), String> {
    let entry = model_entry(model)?;
    let params = catalogue::resolve(entry, &parse_assignments(set, "parameter")?)?;
    let mut cfg = Config::new(entry, params);
    cfg.eps =
        eps.split(',').map(|e| parse_value(e, "eps").and_then(|v| positive(v, "eps"))).collect::<Result<_, _>>()?;
    if cfg.eps.is_empty() {
        return Err("no eps given".into());
    }
    cfg.method = method.parse().map_err(|e: filippov::UnknownMethod| e.to_string())?;
    if cfg.method == Method::Rk4 {
        return Err("compare needs an adaptive method (dp5, dop853, ros4 or rodas5p)".into());
    }
    cfg.rtol = positive(rtol, "rtol")?;
    cfg.atol = positive(atol, "atol")?;
    if cfg.eps.iter().any(|&e| e > 1e6) {
        return Err("eps above 1e6: the regularized law is no friction at all".into());
    }
    let c = compare(cfg).map_err(|e| library_message(&e))?;
    let _ = write!(std::io::stdout(), "{}", c.table());
    let files = c.write(&out_dir).map_err(|e| e.to_string())?;
    out!("wrote {}", files.join(", "));
    Ok(())
}

/// The arguments of `filippov sweep`.
struct SweepArgs {
    model: String,
    param: Vec<String>,
    set: Vec<String>,
    init: Vec<String>,
    t_end: f64,
    transient: f64,
    method: String,
    rtol: f64,
    atol: f64,
    h: Option<f64>,
    semantics: String,
    max_steps: i64,
    section: Option<String>,
    observe: Option<String>,
    guard: Option<String>,
    period_rtol: Option<f64>,
    threads: usize,
    out: Option<PathBuf>,
    plot: Option<PathBuf>,
}

/// `filippov sweep`: every input checked before the first run (the ranges,
/// the parameters of every point, the section, state and guard names);
/// a run that fails is a row with its failure (reported on stderr, exit 0).
fn sweep_job(a: SweepArgs) -> Result<(), String> {
    use filippov_cli::sweep::{self, SectionSpec};
    let entry = model_entry(&a.model)?;
    let fixed = parse_assignments(&a.set, "parameter")?;
    let mut swept: Vec<String> = Vec::new();
    let mut axes: Vec<Vec<f64>> = Vec::new();
    for p in &a.param {
        let (name, values) = sweep::parse_param(p)?;
        if !entry.params.iter().any(|q| q.name == name) {
            let known: Vec<&str> = entry.params.iter().map(|q| q.name).collect();
            return Err(format!(
                "model '{}' has no parameter {} (parameters: {})",
                entry.name,
                quote(&name),
                known.join(", ")
            ));
        }
        if swept.contains(&name) || fixed.contains_key(&name) {
            return Err(format!("parameter {} is swept twice, or swept and --set", quote(&name)));
        }
        swept.push(name);
        axes.push(values);
    }
    let grid = filippov::cartesian(&axes).map_err(|e| e.to_string())?;
    if !(a.t_end > 0.0 && a.t_end.is_finite()) {
        return Err(format!("t-end = {} must be finite and after t0 = 0", num(a.t_end)));
    }
    if !(a.transient >= 0.0 && a.transient < a.t_end) {
        return Err(format!("transient = {} must be in [0, t-end = {})", num(a.transient), num(a.t_end)));
    }
    if a.max_steps < 1 {
        return Err(format!("max-steps = {} must be a positive integer", a.max_steps));
    }
    let method: Method = a.method.parse().map_err(|e: filippov::UnknownMethod| e.to_string())?;
    if a.h.is_none() && method == Method::Rk4 {
        return Err("rk4 needs a step size: --h H".into());
    }
    let (rtol, atol) = (positive(a.rtol, "rtol")?, positive(a.atol, "atol")?);
    let period_rtol = positive(a.period_rtol.unwrap_or(1e3 * rtol), "period-rtol")?;
    let mut init = Vec::new();
    for (name, v) in parse_assignments(&a.init, "initial state")? {
        let i = entry.states.iter().position(|s| *s == name).ok_or_else(|| {
            format!("model '{}' has no state {} (states: {})", entry.name, quote(&name), entry.states.join(", "))
        })?;
        init.push((i, v));
    }
    // every point's parameters and options, checked before any run
    let mut points = Vec::with_capacity(grid.len());
    for values in grid {
        let mut set = fixed.clone();
        set.extend(swept.iter().cloned().zip(values.iter().copied()));
        let params = catalogue::resolve(entry, &set)?;
        let mut opts = Options::default()
            .rtol(rtol)
            .atol(atol)
            .dense_output(true)
            .semantics(parse_semantics(&a.semantics, catalogue::default_tanh_width(entry, &params))?)
            .max_steps(usize::try_from(a.max_steps).unwrap_or(usize::MAX));
        if let Some(h) = a.h {
            opts = opts.fixed_step(positive(h, "h")?);
        }
        points.push((values, params, opts));
    }
    let (default_section, default_observe) = sweep::defaults(entry.name);
    let section = SectionSpec::parse(a.section.as_deref().unwrap_or(default_section))?;
    let state_index = |name: &str, what: &str| {
        entry.states.iter().position(|s| *s == name).ok_or_else(|| {
            format!("{what}: model '{}' has no state {} (states: {})", entry.name, quote(name), entry.states.join(", "))
        })
    };
    let observe = state_index(a.observe.as_deref().unwrap_or(default_observe), "--observe")?;
    if let SectionSpec::Level { state, .. } = &section {
        state_index(state, "--section")?;
    }
    // the model's guard names, from a probe run of the first point
    let (_, params0, opts0) = &points[0];
    let x0 = sweep::point_state(entry, params0, &init);
    let probe = catalogue::run(entry, params0, method, a.t_end * 1e-9, &x0, opts0).map_err(|e| library_message(&e))?;
    let guard = match a.guard {
        Some(g) if probe.guard_names.contains(&g) => Some(g),
        Some(g) => {
            return Err(format!(
                "--guard: model '{}' has no guard {} (guards: {})",
                entry.name,
                quote(&g),
                if probe.guard_names.is_empty() { "none".to_string() } else { probe.guard_names.join(", ") }
            ));
        }
        None => probe.guard_names.first().cloned(),
    };
    if section == SectionSpec::Stick && guard.is_none() {
        return Err(format!("--section stick: model '{}' has no guard (use --section STATE=VALUE)", entry.name));
    }
    let title = format!("{} sweep ({})", entry.name, method.name());
    let cfg = sweep::Config {
        entry,
        swept,
        points,
        init,
        method,
        t_end: a.t_end,
        transient: a.transient,
        section,
        observe,
        guard,
        period_rtol,
        threads: a.threads,
        title: &title,
    };
    let rows = sweep::run(&cfg);
    let mut problems: Vec<String> = Vec::new();
    match &a.out {
        Some(path) => {
            if let Err(e) = sweep::write_csv(path, &cfg.swept, &rows) {
                problems.push(e.to_string());
            }
        }
        None => {
            let mut buf = Vec::new();
            if let Err(e) = sweep::write_csv_to(&mut buf, &cfg.swept, &rows) {
                problems.push(e.to_string());
            }
            let _ = std::io::stdout().write_all(&buf);
        }
    }
    if let Some(path) = &a.plot {
        if let Err(e) = sweep::write_plot(path, &cfg, &rows) {
            problems.push(e.to_string());
        }
    }
    let failed = rows.iter().filter(|r| r.summary.failure.is_some()).count();
    if failed > 0 {
        eprintln!("warning: {failed} of {} runs failed (see the failure column)", rows.len());
    }
    if problems.is_empty() { Ok(()) } else { Err(problems.join("; also: ")) }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            // `filippov` alone: the help, but it is not a successful run
            let _ = e.print();
            return ExitCode::from(2);
        }
        Err(e) if !e.use_stderr() => {
            // --help, --version
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // one line, like every other error
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("invalid arguments").trim_start_matches("error: ");
            eprintln!("error: {} (see filippov --help)", one_line(first));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Models => {
            models();
            Ok(())
        }
        Command::Simulate {
            model,
            set,
            init,
            t_end,
            method,
            tol: Tol { rtol, atol },
            h,
            grid,
            semantics,
            max_steps,
            out,
            events,
            plot,
            stats,
        } => simulate(
            &model, &set, &init, t_end, &method, rtol, atol, h, grid, &semantics, max_steps, out, events, plot, stats,
        ),
        Command::Sweep {
            model,
            param,
            set,
            init,
            t_end,
            transient,
            method,
            tol: Tol { rtol, atol },
            h,
            semantics,
            max_steps,
            section,
            observe,
            guard,
            period_rtol,
            threads,
            out,
            plot,
        } => sweep_job(SweepArgs {
            model,
            param,
            set,
            init,
            t_end,
            transient,
            method,
            rtol,
            atol,
            h,
            semantics,
            max_steps,
            section,
            observe,
            guard,
            period_rtol,
            threads,
            out,
            plot,
        }),
        Command::Compare { model, eps, set, method, tol: Tol { rtol, atol }, out_dir } => {
            compare_job(&model, &eps, &set, &method, rtol, atol, out_dir)
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // one line whatever the message holds (numbers were compacted
            // where the library formatted them, never in user text)
            eprintln!("error: {}", one_line(&e));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::compact_numbers;

    #[test]
    fn compact_numbers_rewrites_only_numbers_that_stand_alone() {
        assert_eq!(compact_numbers("at t = 0.00000000000000000001: h = 1"), "at t = 1e-20: h = 1");
        assert_eq!(compact_numbers("at t = 0.00000000000000000001."), "at t = 1e-20.");
        assert_eq!(compact_numbers("[0, 100000000000000000000]"), "[0, 1e20]");
        for user in [
            "cannot write /x/run_000000000000000001.csv: No such file or directory (os error 2)",
            "unknown model 'lesson123456789012345678'",
            "guard 0 (g123456789012345678901) is invalid",
            "cannot write /x/000000000000000001: denied",
            "'100000000000000000000'",
        ] {
            assert_eq!(compact_numbers(user), user);
        }
    }
}

//! The result of a run: output points, dense history, counters, the event
//! log, CSV export.

pub(crate) mod analysis;
mod ending;
pub(crate) mod log;

pub use analysis::{
    Comparison, ComparisonSpec, Crossing, Extrema, ModeAt, Period, Stuck, compare, detect_period, fraction_of,
};
pub use ending::{Ending, StopReason};

use std::io::Write;
use std::path::Path;

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::error::{OutputError, RunError};
use crate::integration::Stats;
use crate::integration::dense::{DenseStep, nested_eval_strided};
use crate::method::Method;
use crate::model::{Direction, GuardId, GuardKind, Guards, State};
#[cfg(feature = "csv")]
use log::write_events_csv;
pub use log::{Event, EventKind, Side};

/// Largest number of `f64` values a run stores (2^28, 2 GiB): output points
/// (`1 + n` per point), dense history (`n` per coefficient, 4 to 8
/// coefficients per step, plus 4 per step) and event states (`n` per event).
/// A grid whose states would not fit is
/// [`SetupError::InvalidGrid`](crate::SetupError::InvalidGrid) before the
/// first step; otherwise, once the budget is spent, nothing more is stored
/// and the run ends with [`RunError::OutputTooLarge`] (the solution holds what
/// fit). A run without a grid stores one state per accepted step: give
/// large models a grid.
#[cfg(not(test))]
pub const MAX_STORED_VALUES: usize = 1 << 28;
/// Largest number of `f64` values a run stores (small in unit tests).
#[cfg(test)]
pub const MAX_STORED_VALUES: usize = 10_000;

/// The dense output of every accepted step, stored flat (no allocation per
/// step beyond amortised growth).
#[derive(Debug, Clone, Default)]
struct DenseHistory {
    n: usize,
    start: Vec<f64>,
    h: Vec<f64>,
    offset: Vec<usize>,
    len: Vec<u8>,
    data: Vec<f64>,
}

impl DenseHistory {
    fn push<N: Dim>(&mut self, d: &DenseStep<N>)
    where
        DefaultAllocator: Allocator<N>,
    {
        self.start.push(d.t_start());
        self.h.push(d.t_end() - d.t_start());
        self.offset.push(self.data.len());
        // at most MAX_COEFFS = 8 coefficients per step
        #[allow(clippy::cast_possible_truncation)]
        self.len.push(d.len() as u8);
        d.append_to(&mut self.data);
    }

    fn eval_into(&self, t: f64, out: &mut [f64]) -> bool {
        if self.start.is_empty() {
            return false;
        }
        let first = self.start[0];
        let last = self.start.len() - 1;
        let t_last = self.start[last] + self.h[last];
        if !(t >= first && t <= t_last) {
            return false;
        }
        let k = self.start.partition_point(|&s| s <= t).saturating_sub(1);
        let theta = (t - self.start[k]) / self.h[k];
        let data = &self.data[self.offset[k]..];
        for (i, o) in out.iter_mut().enumerate() {
            *o = nested_eval_strided(theta, data, self.len[k] as usize, self.n, i);
        }
        true
    }
}

/// A trajectory: the output points, the state names, the counters, the
/// event log and, when asked for, the dense output of every step.
///
/// Plain data: read it from its public fields (`t`, `x`, `events`, ...);
/// its methods are queries derived from them (interpolation, lookup by
/// guard handle, CSV), never a second way to read a field. Only the run
/// builds one.
///
/// ```
/// use filippov::elements::Friction;
/// use filippov::nalgebra::{Const, SVector};
/// use filippov::{solve, EventKind, GuardId, Guards, Method, Mode, Model, Options};
///
/// /// x'' = −x − F(x'): a mass on a spring, Coulomb friction Fc = 0.1, Fs = 0.15.
/// struct Block { guards: Guards, friction: Friction }
///
/// impl Model for Block {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn state_names(&self) -> Vec<String> { vec!["x".into(), "xdot".into()] }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
///         dx[0] = x[1];
///         dx[1] = -x[0] - self.friction.eval(mode);
///     }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
///         self.friction.guard_value(id, x[1]).unwrap_or(f64::NAN)
///     }
/// }
///
/// let mut guards = Guards::new();
/// let friction = Friction::new(0.1, 0.15, &mut guards, "slip", 1); // on the velocity x[1]
/// let model = Block { guards, friction };
/// let opts = Options::default().rtol(1e-10).atol(1e-12).dense_output(true);
/// let sol = solve(&model, Method::Dopri5, (0.0, 20.0), SVector::from([1.05, 0.0]), &opts).unwrap();
///
/// // output points: every accepted step (no grid given), then the counters
/// assert_eq!(sol.len(), sol.t.len());
/// assert_eq!(sol.stats.steps + 1, sol.len());
/// let (t_end, x_end) = sol.last().unwrap();
/// assert_eq!(t_end, 20.0);
/// // between output points: the dense output
/// let mid = sol.eval(1.234).unwrap();
/// assert!((mid[0] - ((1.05 - 0.1) * 1.234f64.cos() + 0.1)).abs() < 1e-8);
/// // the event log, by the model's guard handle
/// let slip: Vec<_> = sol.events_of(model.friction.id()).collect();
/// assert_eq!(slip.last().unwrap().kind, EventKind::StickBegin); // it sticks (Fs > Fc: set-valued)
/// assert_eq!(sol.guard_name(model.friction.id()), Some("slip"));
/// assert_eq!(sol.component(0).last(), Some(&x_end[0]));
/// // CSV: `t,x,xdot`, and the event log `t,guard,kind,name,...`
/// let mut csv = Vec::new();
/// sol.write_csv_to(&mut csv).unwrap();
/// assert!(csv.starts_with(b"t,x,xdot\n"));
/// let mut log = Vec::new();
/// sol.write_events_csv_to(&mut log).unwrap();
/// assert!(log.starts_with(b"t,guard,kind,name,side_before,side_after"));
/// ```
#[derive(Debug, Clone)]
pub struct Solution<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// Output times (the grid, or every accepted step), in the order of
    /// integration: decreasing for a backward run (`t_end < t0`).
    pub t: Vec<f64>,
    /// States at the output times.
    pub x: Vec<State<N>>,
    /// One name per state component (CSV header after `t`).
    pub names: Vec<String>,
    /// Work counters.
    pub stats: Stats,
    /// The method that produced it.
    pub method: Method,
    /// The event log (empty for a model without guards), in the order of
    /// integration.
    pub events: Vec<Event>,
    /// One name per guard, in index order (for the event log; see also
    /// [`Solution::guard_name`]).
    pub guard_names: Vec<String>,
    /// The terminal event that stopped the run, if one did: `(t, guard)`.
    pub terminated: Option<(f64, GuardId)>,
    /// The id of the run's guard declaration (for [`Solution::guard_name`]).
    guard_sets: std::sync::Arc<[u32]>,
    /// Per guard: set-valued, kind and direction (what
    /// [`Solution::mode_at`] needs to read its sides from the log).
    guard_info: std::sync::Arc<[(bool, GuardKind, Direction)]>,
    /// The mode the run started in (after its events at `t0`): `t0`, each
    /// guard's side, and whether the run was exact (where every side
    /// change of a switching surface or kink is logged).
    start: Option<(f64, Vec<Side>, bool)>,
    /// Whether the run keeps the state at events (the event CSV's columns).
    event_states: bool,
    dense: Option<DenseHistory>,
    /// Values stored so far (against [`MAX_STORED_VALUES`]).
    stored: usize,
    /// What overflowed the storage budget first, and when.
    overflow: Option<(f64, &'static str)>,
    /// The last time the integration reached (a step's end), whatever the
    /// output grid: where an analysis closes an interval still open.
    reached: Option<f64>,
    /// How the run ended (None while it runs, or after an error).
    ending: Option<Ending>,
    /// A backward run (`t_end < t0`): the engine integrates in `s = −t` and
    /// writes engine times; see [`Solution::map_to_user_time`].
    backward: bool,
    /// How many output points and events are in user time already, and
    /// whether `terminated` is (a backward run maps them once each).
    mapped: (usize, usize, bool),
}

/// One CSV record: `t` then the state, serialized as a flat sequence.
#[cfg(feature = "csv")]
#[derive(serde::Serialize)]
struct Row<'a>(f64, &'a [f64]);

/// A trace `t,<names>` as CSV to any writer.
#[cfg(feature = "csv")]
fn write_trace<'a, W: Write>(
    w: W,
    names: &[String],
    rows: impl Iterator<Item = (f64, &'a [f64])>,
) -> std::io::Result<()> {
    let mut wtr = csv::WriterBuilder::new().has_headers(false).from_writer(w);
    let header: Vec<&str> = std::iter::once("t").chain(names.iter().map(String::as_str)).collect();
    wtr.write_record(&header)?;
    for (t, x) in rows {
        wtr.serialize(Row(t, x))?;
    }
    wtr.flush()?;
    Ok(())
}

/// Write a file all or nothing where the file system allows it: `write`
/// fills a temporary file in the target's directory (so the rename cannot
/// cross file systems), which is renamed onto the target only when
/// everything was written, flushed and synced. On any failure the
/// temporary file is removed and the target is untouched; the error names
/// `path` and keeps the I/O error as its source.
///
/// What "the target" is, by what `path` is:
///
/// - **nothing yet**: a new regular file (permissions from the umask);
/// - **a symbolic link** (a chain of them): the file it finally points to,
///   replaced in *its* directory; the link stays a link;
/// - **a regular file**: replaced atomically; the new file gets the old
///   one's permissions (a `0600` file stays `0600`; the owner is the
///   writer's);
/// - **a regular file with other hard links** (unix, link count > 1):
///   truncated and rewritten in place, so that every link sees the new
///   content. *This is not atomic*: a failure part-way leaves a truncated
///   file (a rename would have detached `path` from its other links);
/// - **not a regular file** (a named pipe, a character or block device
///   such as `/dev/null` or `/dev/stdout` on a terminal or pipe, a
///   socket): opened and written directly, never replaced (a rename would
///   put a regular file in place of the device). A pipe blocks until a
///   reader opens it, as with the shell's `>`; a failure part-way leaves
///   what was already written.
///
/// The temporary file is named `.fl-<process id>-<counter>.tmp` (at most
/// 36 bytes), so any valid file name can be written, whatever its length.
///
/// ```
/// use std::io::Write as _;
///
/// let path = std::env::temp_dir().join(format!("filippov-write-atomic-{}.csv", std::process::id()));
/// filippov::write_atomic(&path, |w| w.write_all(b"t,x\n0,1\n"))?;
/// assert_eq!(std::fs::read_to_string(&path)?, "t,x\n0,1\n");
/// std::fs::remove_file(&path)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
///
/// [`OutputError`] naming `path`, with the I/O error as its source, if the
/// target cannot be resolved (a symbolic-link loop), or the temporary file
/// (or, for the in-place cases above, the target) cannot be created,
/// opened, written, flushed or renamed, or `path` has no file name. A
/// replaced target is then untouched.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<&std::fs::File>) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    let fail = |e| OutputError::new(path, e);
    match std::fs::metadata(path) {
        // follows symbolic links (also the kernel's, `/dev/stdout` → `/proc/self/fd/1` → ...)
        Ok(meta) if !meta.is_file() => write_in_place(path, false, write).map_err(fail),
        Ok(meta) if link_count(&meta) > 1 => write_in_place(path, true, write).map_err(fail),
        Ok(meta) => {
            let target = final_target(path).map_err(fail)?;
            // the resolved name must still be the same file (a link of /proc
            // may name a deleted file): otherwise write in place
            match std::fs::metadata(&target) {
                Ok(m) if same_file(&m, &meta) => replace(path, &target, Some(&meta), write),
                _ => write_in_place(path, true, write).map_err(fail),
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // nothing there, or a dangling link: create what it points to
            let target = final_target(path).map_err(fail)?;
            replace(path, &target, None, write)
        }
        Err(e) => Err(fail(e)),
    }
}

/// The hard-link count of a file (1 where the platform has no such count).
fn link_count(meta: &std::fs::Metadata) -> u64 {
    #[cfg(unix)]
    {
        std::os::unix::fs::MetadataExt::nlink(meta)
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        1
    }
}

/// Do two metadata describe the same file? (Without device and inode
/// numbers, off unix: yes.)
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        a.dev() == b.dev() && a.ino() == b.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (a, b);
        true
    }
}

/// `path` with its chain of symbolic links followed (relative targets read
/// from the link's directory) up to a name that is not a link.
fn final_target(path: &Path) -> std::io::Result<std::path::PathBuf> {
    let mut p = path.to_path_buf();
    // the limit of Linux's own resolution (ELOOP)
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) => dir.join(to),
                    None => to,
                };
            }
            Ok(_) => return Ok(p),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(p),
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("too many levels of symbolic links"))
}

/// Open an existing file for writing (truncated if `truncate`) and write it
/// there: devices, pipes, hard-linked files.
fn write_in_place(
    path: &Path,
    truncate: bool,
    write: impl FnOnce(&mut std::io::BufWriter<&std::fs::File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let file = std::fs::OpenOptions::new().write(true).truncate(truncate).open(path)?;
    let mut w = std::io::BufWriter::new(&file);
    write(&mut w)?;
    w.flush()?;
    drop(w);
    // a pipe or a device cannot be synced (EINVAL); a regular file is
    if truncate { file.sync_data() } else { Ok(()) }
}

/// Write a temporary file in `target`'s directory and rename it onto
/// `target`, with the permissions of the file it replaces (`old`).
fn replace(
    path: &Path,
    target: &Path,
    old: Option<&std::fs::Metadata>,
    write: impl FnOnce(&mut std::io::BufWriter<&std::fs::File>) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    // temporary names no other writer uses: process id and a per-process counter
    static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let fail = |e| OutputError::new(path, e);
    if target.file_name().is_none() {
        return Err(fail(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a file name (ends in '..' or '/')",
        )));
    }
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".fl-{}-{k}.tmp", std::process::id()));
    let file = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp).map_err(fail)?;
    let result = (|| {
        if let Some(old) = old {
            file.set_permissions(old.permissions())?;
        }
        let mut w = std::io::BufWriter::new(&file);
        write(&mut w)?;
        w.flush()?;
        drop(w);
        file.sync_data()?;
        std::fs::rename(&tmp, target)
    })();
    if let Err(e) = result {
        drop(file);
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(e));
    }
    Ok(())
}

impl<N: Dim> Solution<N>
where
    DefaultAllocator: Allocator<N>,
{
    pub(crate) fn new(names: Vec<String>, method: Method, dense: bool) -> Self {
        let n = names.len();
        Solution {
            t: Vec::new(),
            x: Vec::new(),
            names,
            stats: Stats::ZERO,
            method,
            events: Vec::new(),
            guard_names: Vec::new(),
            terminated: None,
            guard_sets: std::sync::Arc::from([]),
            guard_info: std::sync::Arc::from([]),
            start: None,
            event_states: n <= crate::options::AUTO_EVENT_STATE_MAX,
            dense: dense.then(|| DenseHistory { n, ..Default::default() }),
            stored: 0,
            overflow: None,
            reached: None,
            ending: None,
            backward: false,
            mapped: (0, 0, false),
        }
    }

    /// Make this the solution of a backward run (before anything is stored).
    pub(crate) fn set_backward(&mut self) {
        self.backward = true;
    }

    /// `t` in the direction of integration: `t`, or `−t` for a backward
    /// run (what the engine integrates in; an involution, so it also maps
    /// an engine time back to the user's). Time comparisons on a solution
    /// go through it, so that they hold whichever way the run went.
    #[inline]
    pub(crate) fn fwd(&self, t: f64) -> f64 {
        if self.backward { -t } else { t }
    }

    /// A backward run's time mapping, the one place it happens: the engine
    /// stores engine times (`s = −t`); after each engine call the
    /// [`Run`](crate::Run) brings the public fields written since (output
    /// times, event times, the terminal event) to user time, in place, once
    /// each. The private ones (the dense history, the time reached, the
    /// start, an overflow) stay in engine time and are mapped where read.
    /// A no-op for a forward run.
    pub(crate) fn map_to_user_time(&mut self) {
        if !self.backward {
            return;
        }
        for t in &mut self.t[self.mapped.0..] {
            *t = -*t;
        }
        for e in &mut self.events[self.mapped.1..] {
            e.t = -e.t;
        }
        if let (Some((t, _)), false) = (&mut self.terminated, self.mapped.2) {
            *t = -*t;
            self.mapped.2 = true;
        }
        self.mapped.0 = self.t.len();
        self.mapped.1 = self.events.len();
    }

    /// The run ended as at a terminal event of `guard` at `t` (user time;
    /// [`Options::terminal_after`](crate::Options::terminal_after)), unless
    /// a terminal event already ended it.
    pub(crate) fn terminate_at_user_time(&mut self, t: f64, guard: GuardId) {
        if self.terminated.is_none() {
            self.terminated = Some((t, guard));
            self.mapped.2 = true;
        }
    }

    /// Before an engine call of a backward run: the last output point back
    /// to engine time (the engine compares the points it records with the
    /// last one, and reads no other time of the solution);
    /// [`Solution::map_to_user_time`] maps it again after the call.
    pub(crate) fn last_to_engine_time(&mut self) {
        if self.backward && self.mapped.0 > 0 && self.mapped.0 == self.t.len() {
            self.mapped.0 -= 1;
            let t = &mut self.t[self.mapped.0];
            *t = -*t;
        }
    }

    /// Count `values` against the storage budget; false (and the overflow
    /// noted) when they do not fit.
    fn budget(&mut self, values: usize, t: f64, what: &'static str) -> bool {
        if self.overflow.is_some() {
            return false;
        }
        match self.stored.checked_add(values) {
            Some(total) if total <= MAX_STORED_VALUES => {
                self.stored = total;
                true
            }
            _ => {
                self.overflow = Some((t, what));
                false
            }
        }
    }

    pub(crate) fn push(&mut self, t: f64, x: State<N>) {
        if self.budget(1 + x.len(), t, "trajectory") {
            self.t.push(t);
            self.x.push(x);
        }
    }

    pub(crate) fn push_dense(&mut self, d: &DenseStep<N>) {
        let values = 4 + d.len() * self.names.len();
        if self.dense.is_some() && self.budget(values, d.t_start(), "dense history") {
            if let Some(h) = self.dense.as_mut() {
                h.push(d);
            }
        }
    }

    /// Log an event (see [`Event::record`]); its state counts against the
    /// storage budget.
    pub(crate) fn log_event(
        &mut self,
        t: f64,
        guard: usize,
        kind: crate::EventKind,
        modes: (&crate::Mode, &crate::Mode),
        x: &[f64],
        opts: &crate::Options,
    ) {
        self.log_event_jump(t, guard, kind, modes, x, None, opts);
    }

    /// Log the caller's change ([`EventKind::Action`](crate::EventKind::Action)),
    /// with the states before and after when event states are kept.
    pub(crate) fn log_action(&mut self, t: f64, x: &[f64], x_after: &[f64], keep: bool) {
        let mut e = Event::action(t, x, x_after, keep);
        if !e.x.is_empty() && !self.budget(2 * e.x.len(), t, "event states") {
            e.x = Vec::new();
            e.after = None;
        }
        self.events.push(e);
    }

    /// Log an event with the state after a jump too (a reset, a Zeno jump).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn log_event_jump(
        &mut self,
        t: f64,
        guard: usize,
        kind: crate::EventKind,
        modes: (&crate::Mode, &crate::Mode),
        x: &[f64],
        x_after: Option<&[f64]>,
        opts: &crate::Options,
    ) {
        let mut e = Event::record(t, guard, kind, modes, x, opts);
        if let Some(after) = x_after {
            if !e.x.is_empty() {
                e.after = Some(Box::new(after.to_vec()));
            }
        }
        if !e.x.is_empty() && !self.budget(e.x.len() + e.x_after().len(), t, "event states") {
            e.x = Vec::new();
            e.after = None;
        }
        self.events.push(e);
    }

    /// The storage overflow as an error, if one happened.
    pub(crate) fn overflow_error(&self) -> Option<RunError> {
        self.overflow.map(|(t, what)| RunError::OutputTooLarge {
            t: self.fwd(t),
            what,
            limit: MAX_STORED_VALUES,
            hint: "give an output grid, lower max_steps, or turn dense output or event states off",
        })
    }

    /// How the run ended: at its stop time, at a terminal event, or by a
    /// stop condition or an observer of a [`Run`](crate::Run) (with the
    /// time). `None` for a run that stopped with an error, and for the
    /// solution so far of a run still going.
    #[must_use]
    pub fn ending(&self) -> Option<&Ending> {
        self.ending.as_ref()
    }

    pub(crate) fn set_ending(&mut self, ending: Ending) {
        self.ending = Some(ending);
    }

    /// End the solution at `t` (inside its last step, where a stop
    /// condition fired): output points and events after `t` go, the state
    /// `x` at `t` becomes the last output point (without an output grid),
    /// `t` the time reached (a terminal event after it did not happen).
    /// The dense history keeps the whole last step, but
    /// [`Solution::eval`] answers only up to `t`.
    ///
    /// In user time (after [`Solution::map_to_user_time`]), compared in the
    /// direction of integration.
    pub(crate) fn truncate_after(&mut self, t: f64, x: &State<N>, grid: bool) {
        let u = self.fwd(t);
        let keep = self.t.partition_point(|&s| self.fwd(s) <= u);
        self.t.truncate(keep);
        self.x.truncate(keep);
        let keep = self.events.partition_point(|e| self.fwd(e.t) <= u);
        self.events.truncate(keep);
        self.stats.events = self.events.len();
        if self.terminated.is_some_and(|(te, _)| self.fwd(te) > u) {
            self.terminated = None;
        }
        if !grid && self.t.last().is_none_or(|&s| self.fwd(s) < u) {
            self.push(t, x.clone());
        }
        if self.backward {
            // (everything was mapped, the point pushed here included)
            self.mapped = (self.t.len(), self.events.len(), self.mapped.2);
        }
        self.reached = Some(u);
    }

    /// Record the last time the integration reached (engine time).
    pub(crate) fn set_reached(&mut self, t: f64) {
        self.reached = Some(t);
    }

    /// The last time the run reached: the terminal event's time if one
    /// stopped it, else the end of its last accepted step (whatever the
    /// output grid), else its last output point.
    /// In user time (as the public fields are between engine calls).
    pub(crate) fn reached(&self) -> Option<f64> {
        self.terminated.map(|(t, _)| t).or(self.reached.map(|s| self.fwd(s))).or_else(|| self.t.last().copied())
    }

    pub(crate) fn wants_dense(&self) -> bool {
        self.dense.is_some()
    }

    /// The same solution with the state dimension erased (`Dyn`): for
    /// collections of runs of models of different sizes.
    #[must_use]
    pub fn into_dyn(self) -> Solution<nalgebra::Dyn> {
        Solution::<nalgebra::Dyn> {
            t: self.t,
            x: self.x.iter().map(|v| nalgebra::DVector::from_column_slice(v.as_slice())).collect(),
            names: self.names,
            stats: self.stats,
            method: self.method,
            events: self.events,
            guard_names: self.guard_names,
            terminated: self.terminated,
            guard_sets: self.guard_sets,
            guard_info: self.guard_info,
            start: self.start,
            event_states: self.event_states,
            dense: self.dense,
            stored: self.stored,
            overflow: self.overflow,
            reached: self.reached,
            ending: self.ending,
            backward: self.backward,
            mapped: self.mapped,
        }
    }

    /// Record whether the run keeps the state at events (from its options):
    /// what the event CSV's columns are.
    pub(crate) fn set_event_states(&mut self, kept: bool) {
        self.event_states = kept;
    }

    /// Record the run's guard declaration: the guards' names and the
    /// handles' declaration id (for [`Solution::guard_name`]).
    /// The handle of the run's guard at `index`.
    pub(crate) fn guard_id(&self, index: usize) -> GuardId {
        GuardId::new(index, self.guard_sets[index])
    }

    pub(crate) fn set_guards(&mut self, guards: &Guards) {
        self.guard_names = guards.as_slice().iter().map(|g| g.name.clone()).collect();
        self.guard_sets = guards.sets();
        self.guard_info = guards.as_slice().iter().map(|g| (g.set_valued, g.kind, g.direction)).collect();
    }

    /// Record the mode the run starts in at `t0` (after its events there)
    /// and its semantics: where [`Solution::mode_at`] starts reading.
    pub(crate) fn set_start_mode(&mut self, t0: f64, mode: &crate::Mode, semantics: crate::Semantics) {
        let sides = (0..mode.len()).map(|i| Side::of(mode, i)).collect();
        self.start = Some((t0, sides, semantics == crate::Semantics::Exact));
    }

    /// The declared name of guard `id` (an event's [`Event::guard`], or a
    /// handle the model holds); `None` for a handle of another declaration
    /// than the run's.
    pub fn guard_name(&self, id: GuardId) -> Option<&str> {
        if self.guard_sets.get(id.index()) == Some(&id.set()) {
            self.guard_names.get(id.index()).map(String::as_str)
        } else {
            None
        }
    }

    /// The events of guard `id`, in the order of integration (time order;
    /// decreasing time for a backward run).
    pub fn events_of(&self, id: GuardId) -> impl Iterator<Item = &Event> + '_ {
        self.events.iter().filter(move |e| e.guard == id)
    }

    /// Number of output points.
    #[must_use]
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when nothing was recorded.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Overwrite the state of the last output point (a grid point exactly
    /// at a jump: the right side).
    pub(crate) fn set_last_state(&mut self, x: State<N>) {
        if let Some(last) = self.x.last_mut() {
            *last = x;
        }
    }

    /// The last output point.
    #[must_use]
    pub fn last(&self) -> Option<(f64, &State<N>)> {
        self.t.last().copied().zip(self.x.last())
    }

    /// Time series of component `i` (empty if `i` is out of range).
    #[must_use]
    pub fn component(&self, i: usize) -> Vec<f64> {
        self.x.iter().filter_map(|x| x.get(i).copied()).collect()
    }

    /// Evaluate the dense output at any `t` from the start to the last time
    /// the run reached (the terminal event's time if one stopped it; the
    /// failure time of an incomplete run). `None` if the run kept no dense
    /// output ([`Options::dense_output`](crate::Options::dense_output)) or
    /// `t` is outside. Works with any grid, an empty one included.
    #[must_use]
    pub fn eval(&self, t: f64) -> Option<State<N>> {
        let hist = self.dense.as_ref()?;
        // the last step's interpolant reaches past a terminal event or a
        // stop condition inside it: the solution ends where the run did
        if self.reached().is_some_and(|end| self.fwd(t) > self.fwd(end)) {
            return None;
        }
        let n = hist.n;
        let mut out = State::<N>::zeros_generic(N::from_usize(n), nalgebra::U1);
        // (the history is kept in engine time)
        hist.eval_into(self.fwd(t), out.as_mut_slice()).then_some(out)
    }

    /// Write the trajectory as CSV (`t,<names>`) to any writer.
    ///
    /// # Errors
    ///
    /// The writer's I/O error.
    #[cfg(feature = "csv")]
    pub fn write_csv_to<W: Write>(&self, w: W) -> std::io::Result<()> {
        write_trace(w, &self.names, self.t.iter().copied().zip(self.x.iter().map(nalgebra::Matrix::as_slice)))
    }

    /// Write the event log as CSV (`t,guard,kind,name,side_before,side_after`,
    /// then the state names when the events hold states).
    ///
    /// # Errors
    ///
    /// The writer's I/O error.
    #[cfg(feature = "csv")]
    pub fn write_events_csv_to<W: Write>(&self, w: W) -> std::io::Result<()> {
        write_events_csv(w, &self.events, &self.guard_names, &self.names, self.event_states)
    }

    /// Write the event log as CSV to a file, all or nothing (a temporary
    /// file beside it, renamed onto it when complete).
    ///
    /// # Errors
    ///
    /// [`OutputError`] naming the path (the file is then untouched).
    #[cfg(feature = "csv")]
    pub fn write_events_csv(&self, path: impl AsRef<Path>) -> Result<(), OutputError> {
        write_atomic(path.as_ref(), |w| self.write_events_csv_to(w))
    }

    /// Write the trajectory as CSV (`t,<names>`) to a file (the trace
    /// format `t,x,xdot` for a model with states `x`, `xdot`), all or
    /// nothing (a temporary file beside it, renamed onto it when complete).
    ///
    /// # Errors
    ///
    /// [`OutputError`] naming the path (the file is then untouched).
    #[cfg(feature = "csv")]
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<(), OutputError> {
        write_atomic(path.as_ref(), |w| self.write_csv_to(w))
    }
}

/// A run that stopped early: the error and everything computed before it.
#[derive(Debug, Clone)]
pub struct Incomplete<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// Why it stopped, and when ([`RunError::t`]).
    pub error: RunError,
    /// The trajectory up to the failure (output points, dense history, counters).
    pub solution: Solution<N>,
}

impl<N: Dim> std::fmt::Display for Incomplete<N>
where
    DefaultAllocator: Allocator<N>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.solution.last() {
            Some((t, _)) => write!(f, "{} (trajectory kept up to t = {t})", self.error),
            None => write!(f, "{}", self.error),
        }
    }
}

impl<N: Dim> std::error::Error for Incomplete<N>
where
    DefaultAllocator: Allocator<N>,
    State<N>: std::fmt::Debug,
{
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.error)
    }
}

#[cfg(test)]
mod tests {
    // Unit tests see MAX_STORED_VALUES = 10,000, so that the budget is
    // reached without gigabytes.
    use super::MAX_STORED_VALUES;
    use crate::{Mode, Model};
    use nalgebra::Const;

    /// x'' = -x (the test problems live in their own crate).
    struct Oscillator {
        omega: f64,
    }
    impl Model for Oscillator {
        type N = Const<2>;
        fn dim(&self) -> Const<2> {
            Const
        }
        fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
            dx[0] = x[1];
            dx[1] = -self.omega * self.omega * x[0];
        }
    }
    use crate::{Method, Options, RunError, SolveError, solve};
    use nalgebra::SVector;

    #[test]
    fn storage_beyond_the_budget_stops_and_is_output_too_large() {
        assert_eq!(MAX_STORED_VALUES, 10_000);
        let x0 = SVector::from([1.0, 0.0]);
        // every accepted step: 3 values each, 10,000 steps
        let opts = Options::default().max_step(1e-3);
        let Err(SolveError::Run(inc)) = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 10.0), x0, &opts) else {
            panic!("expected a run error")
        };
        assert!(
            matches!(inc.error, RunError::OutputTooLarge { what: "trajectory", limit: 10_000, .. }),
            "{:?}",
            inc.error
        );
        assert_eq!(inc.solution.len(), 10_000 / 3);
        assert!(inc.solution.t.last().unwrap() < &10.0);
        // the dense history (DP5: 5 coefficients × 2 + 4 per step)
        let opts = Options::default().max_step(1e-2).dense_output(true).grid(vec![0.0, 10.0]);
        let Err(SolveError::Run(inc)) = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 10.0), x0, &opts) else {
            panic!("expected a run error")
        };
        let RunError::OutputTooLarge { t, what, .. } = inc.error else { panic!("{:?}", inc.error) };
        assert_eq!(what, "dense history");
        assert!(t > 0.0 && t < 10.0);
        assert!(inc.solution.eval(0.5 * t).is_some() && inc.solution.eval(t + 0.1).is_none());
        // within the budget nothing changes
        let opts = Options::default().max_step(1e-2).grid(vec![0.0, 10.0]);
        assert!(solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 10.0), x0, &opts).is_ok());
    }
}

//! Parameter sweeps: one closure run per input point, in parallel on
//! rayon's thread pool (feature `parallel`, on by default), the results in
//! input order; grids of parameter values; and a per-run summary record
//! (events, stuck fraction, amplitude, Poincaré points, period, failure)
//! over an analysis window that discards a transient.
//!
//! The closure is the whole run: it builds the model for its point, calls
//! [`solve`](crate::solve) (or anything else) and analyses the result, so
//! that a stop condition or a different end time per point plugs in there.
//! Each run is independent and the engine has no shared mutable state, so
//! the results are bit-identical whatever the number of threads.

use std::panic::{AssertUnwindSafe, catch_unwind};

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};
use thiserror::Error;

use crate::error::{RunError, SetupError};
use crate::model::{Direction, GuardId};
use crate::outcome::{SolveError, SolveResult};
use crate::solution::{Crossing, EventKind, Period, Solution, detect_period, fraction_of};

/// Largest number of points [`linspace`] and [`cartesian`] build (2^20):
/// a sweep of more runs is a typing error far more often than a plan.
pub const MAX_SWEEP_POINTS: usize = 1 << 20;

/// Why a grid of parameter values could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum GridError {
    /// A range of no points.
    #[error("a range needs at least one point (count 0)")]
    ZeroCount,
    /// An end of a range is NaN or infinite.
    #[error("range {start}:{stop} has an end that is not finite")]
    NonFinite {
        /// First value.
        start: f64,
        /// Last value.
        stop: f64,
    },
    /// One point asked between two different values: which one is meant?
    #[error("range {start}:{stop} with count 1: one point needs start = stop")]
    SinglePoint {
        /// First value.
        start: f64,
        /// Last value.
        stop: f64,
    },
    /// More points than [`MAX_SWEEP_POINTS`].
    #[error("{count} points, more than the {max} a sweep takes")]
    TooManyPoints {
        /// Points asked (saturated at `usize::MAX`).
        count: usize,
        /// The limit, [`MAX_SWEEP_POINTS`].
        max: usize,
    },
}

/// `count` equally spaced values from `start` to `stop`, both included
/// (exactly: the ends are `start` and `stop` themselves; an interior value
/// is the shortest decimal within `ε·max(|start|, |stop|)` and an eighth
/// of the spacing of the computed one, so that `0.1:0.4:4` gives `0.2`,
/// not `0.20000000000000004`; the values are monotone and within the
/// range, with repeats only where the range is narrower than its count of
/// floats). `start > stop`
/// is allowed and gives a decreasing range (a sweep downwards); `count = 1`
/// needs `start == stop`.
///
/// ```
/// let v = filippov::linspace(0.1, 0.5, 5).unwrap();
/// assert_eq!(v.len(), 5);
/// assert_eq!((v[0], v[4]), (0.1, 0.5));
/// assert!((v[1] - 0.2).abs() < 1e-16);
/// assert!(filippov::linspace(0.0, 1.0, 0).is_err());
/// ```
///
/// # Errors
///
/// [`GridError`] for `count = 0`, a non-finite end, `count = 1` with
/// `start != stop`, or more than [`MAX_SWEEP_POINTS`] points.
pub fn linspace(start: f64, stop: f64, count: usize) -> Result<Vec<f64>, GridError> {
    if !(start.is_finite() && stop.is_finite()) {
        return Err(GridError::NonFinite { start, stop });
    }
    match count {
        0 => Err(GridError::ZeroCount),
        1 if start == stop => Ok(vec![start]),
        1 => Err(GridError::SinglePoint { start, stop }),
        n if n > MAX_SWEEP_POINTS => Err(GridError::TooManyPoints { count: n, max: MAX_SWEEP_POINTS }),
        n => {
            let last = (n - 1) as f64;
            // (start·(n−1−i) + stop·i)/(n−1), or where that overflows the
            // convex combination (which cannot), is a few ulps of the
            // range off the exact value: snapped to the shortest decimal
            // within ε·max(|start|, |stop|) (0.1:0.4:4 gives 0.2, not
            // 0.20000000000000004; 0:1:4 keeps 1/3 as computed);
            // the ends are `start` and `stop` themselves
            // (and within an eighth of the spacing, so that two neighbours
            // never swap or merge: a range a few ulps wide is not snapped)
            let tol = (f64::EPSILON * start.abs().max(stop.abs())).min((stop - start).abs() / last / 8.0);
            let (lo, hi) = (start.min(stop), start.max(stop));
            let mut out: Vec<f64> = (0..n)
                .map(|i| {
                    let k = i as f64;
                    let v = (start * (last - k) + stop * k) / last;
                    let v = if v.is_finite() { v } else { start * (1.0 - k / last) + stop * (k / last) };
                    if i == 0 {
                        start
                    } else if i == n - 1 {
                        stop
                    } else {
                        shortest_near(v, tol).clamp(lo, hi)
                    }
                })
                .collect();
            // monotone whatever the rounding of a range of a few ulps
            for i in 1..n {
                out[i] = if stop >= start { out[i].max(out[i - 1]) } else { out[i].min(out[i - 1]) };
            }
            Ok(out)
        }
    }
}

/// The decimal of fewest significant digits within `tol` of `v` (`v`
/// itself if none is).
fn shortest_near(v: f64, tol: f64) -> f64 {
    (1..17)
        .filter_map(|digits| format!("{v:.digits$e}", digits = digits - 1).parse::<f64>().ok())
        .find(|d| (d - v).abs() <= tol)
        .unwrap_or(v)
}

/// The cartesian product of several axes of parameter values: every
/// combination, in the order of nested loops over the axes as given (the
/// first axis varies slowest, the last fastest). Each point lists one value
/// per axis, in axis order. No axis gives one empty point; an empty axis,
/// no point.
///
/// ```
/// let pts = filippov::cartesian(&[vec![1.0, 2.0], vec![10.0, 20.0, 30.0]]).unwrap();
/// assert_eq!(pts.len(), 6);
/// assert_eq!(pts[0], [1.0, 10.0]);
/// assert_eq!(pts[1], [1.0, 20.0]);
/// assert_eq!(pts[5], [2.0, 30.0]);
/// ```
///
/// # Errors
///
/// [`GridError::TooManyPoints`] if the product has more than
/// [`MAX_SWEEP_POINTS`] points.
pub fn cartesian<A: AsRef<[f64]>>(axes: &[A]) -> Result<Vec<Vec<f64>>, GridError> {
    let count = axes.iter().try_fold(1usize, |n, a| n.checked_mul(a.as_ref().len())).unwrap_or(usize::MAX);
    if count > MAX_SWEEP_POINTS {
        return Err(GridError::TooManyPoints { count, max: MAX_SWEEP_POINTS });
    }
    let mut points: Vec<Vec<f64>> = vec![Vec::with_capacity(axes.len())];
    for axis in axes {
        points = points
            .iter()
            .flat_map(|p| {
                axis.as_ref().iter().map(move |&v| {
                    let mut q = p.clone();
                    q.push(v);
                    q
                })
            })
            .collect();
    }
    Ok(points)
}

/// A run of a sweep whose closure panicked: caught, so that the other runs
/// are kept (the panic message is still printed by the panic hook).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("run {index} panicked: {message}")]
pub struct Panicked {
    /// Index of the point in the input.
    pub index: usize,
    /// The panic's message (its payload, when it is a string).
    pub message: String,
}

/// A parameter sweep: how many threads run it. [`Sweep::run`] calls the
/// closure once per point and returns one row per point, in input order.
///
/// The threads: `0` (the default) runs on rayon's current pool (the
/// global one, sized by `RAYON_NUM_THREADS` or the number of cores, or the
/// pool the caller [installed](https://docs.rs/rayon/latest/rayon/struct.ThreadPool.html#method.install));
/// `1` runs the points one after the other on the calling thread; `n > 1`
/// builds a pool of `n` threads for this sweep (should that fail, the
/// points run on the calling thread). Without the feature `parallel`
/// every sweep runs on the calling thread. The results do not depend on
/// any of this.
///
/// A closure that panics gives a [`Panicked`] row: the sweep goes on.
///
/// ```
/// use filippov::nalgebra::{Const, SVector};
/// use filippov::{solve, Method, Mode, Model, Options, Sweep};
///
/// /// x' = −λx
/// struct Decay { lambda: f64 }
/// impl Model for Decay {
///     type N = Const<1>;
///     fn dim(&self) -> Const<1> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 1>, _mode: &Mode, dx: &mut SVector<f64, 1>) {
///         dx[0] = -self.lambda * x[0];
///     }
/// }
///
/// let lambdas = filippov::linspace(0.5, 2.0, 4).unwrap();
/// let opts = Options::default().rtol(1e-10).atol(1e-12);
/// let rows = Sweep::new().threads(2).run(&lambdas, |&lambda| {
///     let sol = solve(Decay { lambda }, Method::Dopri5, (0.0, 1.0), SVector::from([1.0]), &opts)?;
///     Ok::<f64, filippov::SolveError<Const<1>>>(sol.last().unwrap().1[0])
/// });
/// for (row, lambda) in rows.iter().zip(&lambdas) {
///     let x1 = *row.as_ref().unwrap().as_ref().unwrap();
///     assert!((x1 - (-lambda).exp()).abs() < 1e-8);
/// }
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sweep {
    threads: usize,
}

impl Sweep {
    /// A sweep on rayon's current pool.
    #[must_use]
    pub fn new() -> Self {
        Sweep { threads: 0 }
    }

    /// Run on `n` threads (`0`: rayon's current pool; `1`: the calling
    /// thread).
    #[must_use = "the sweep is returned, not changed in place"]
    pub fn threads(mut self, n: usize) -> Self {
        self.threads = n;
        self
    }

    /// Call `run` once per point; row `i` is the result for `points[i]`,
    /// or [`Panicked`] if the closure panicked there. A run that fails is
    /// whatever the closure makes of it (a `Result`, a [`Summary`] with
    /// its [`failure`](Summary::failure)): never a lost row.
    pub fn run<P, R, F>(&self, points: &[P], run: F) -> Vec<Result<R, Panicked>>
    where
        P: Sync,
        R: Send,
        F: Fn(&P) -> R + Sync,
    {
        let one = |(index, p): (usize, &P)| {
            catch_unwind(AssertUnwindSafe(|| run(p)))
                .map_err(|payload| Panicked { index, message: panic_message(payload.as_ref()) })
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            let parallel = || points.par_iter().enumerate().map(one).collect::<Vec<_>>();
            match self.threads {
                0 => return parallel(),
                1 => {}
                n => {
                    if let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(n).build() {
                        return pool.install(parallel);
                    }
                }
            }
        }
        #[cfg(not(feature = "parallel"))]
        let _ = self.threads;
        points.iter().enumerate().map(one).collect()
    }
}

/// [`Sweep::new`]`.run(points, run)`: one row per point, in input order,
/// on rayon's current pool.
pub fn sweep<P, R, F>(points: &[P], run: F) -> Vec<Result<R, Panicked>>
where
    P: Sync,
    R: Send,
    F: Fn(&P) -> R + Sync,
{
    Sweep::new().run(points, run)
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_string())
}

/// Why a run of a sweep gave no (or only a partial) answer.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Failure {
    /// The run could not start.
    #[error(transparent)]
    Setup(SetupError),
    /// The run stopped early, at [`RunError::t`].
    #[error(transparent)]
    Run(RunError),
    /// The closure panicked (its message).
    #[error("panicked: {0}")]
    Panicked(String),
    /// Any other reason the closure gives (its own error, as text).
    #[error("{0}")]
    Other(String),
}

impl From<Panicked> for Failure {
    fn from(p: Panicked) -> Self {
        Failure::Panicked(p.message)
    }
}

/// A Poincaré section of a [`Measure`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Section {
    /// The events of `guard` of one `kind`, at their exact times: e.g. the
    /// stick onsets of a friction contact ([`EventKind::StickBegin`]). The
    /// entries onto a surface are one kind here whatever the surface logs
    /// (`StickBegin` for a set-valued friction law, `SlideBegin` when
    /// `Fs = Fc` makes it a plain switching surface), and so are the exits
    /// (`StickEnd`, `SlideEnd`), so that one section serves a sweep across
    /// `Fs = Fc`.
    Events {
        /// The guard.
        guard: GuardId,
        /// The kind of event kept.
        kind: EventKind,
    },
    /// The crossings of state component `component` through `value` in
    /// `direction`, located on the dense output
    /// ([`Solution::section`]).
    Level {
        /// The state component.
        component: usize,
        /// The level.
        value: f64,
        /// Which crossings count.
        direction: Direction,
    },
}

/// What a sweep's summary of one run measures: the analysis window (after
/// a transient), the state component whose amplitude and section values
/// are taken, the guard whose stuck fraction is reported, the Poincaré
/// section and the tolerance of its period.
///
/// ```
/// use filippov::{Direction, Measure, Section};
///
/// let m = Measure::new(0)
///     .transient(100.0)
///     .section(Section::Level { component: 1, value: 0.0, direction: Direction::Falling })
///     .period_rtol(1e-6);
/// assert_eq!(m.get_transient(), 100.0);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Measure {
    transient: f64,
    component: usize,
    stuck: Option<GuardId>,
    section: Option<Section>,
    period_rtol: f64,
}

impl Measure {
    /// Measure state component `component`, from the start of the run, no
    /// stuck guard, no section, period tolerance `1e-6`.
    #[must_use]
    pub fn new(component: usize) -> Self {
        Measure { transient: f64::NEG_INFINITY, component, stuck: None, section: None, period_rtol: 1e-6 }
    }

    /// Discard `t < t0`: the window starts at `t0` (or at the start of the
    /// run, if later). NaN is no transient.
    #[must_use = "the measure is returned, not changed in place"]
    pub fn transient(mut self, t0: f64) -> Self {
        self.transient = if t0.is_nan() { f64::NEG_INFINITY } else { t0 };
        self
    }

    /// The start of the window asked for (`-inf`: none).
    #[must_use]
    pub fn get_transient(&self) -> f64 {
        self.transient
    }

    /// Report the fraction of the window `guard` spends stuck (sliding).
    #[must_use = "the measure is returned, not changed in place"]
    pub fn stuck(mut self, guard: GuardId) -> Self {
        self.stuck = Some(guard);
        self
    }

    /// The Poincaré section whose crossings give the points and the period.
    #[must_use = "the measure is returned, not changed in place"]
    pub fn section(mut self, section: Section) -> Self {
        self.section = Some(section);
        self
    }

    /// The tolerance of [`detect_period`] on the section's states: a few
    /// hundred times the run's `rtol` is safe on an exact run.
    #[must_use = "the measure is returned, not changed in place"]
    pub fn period_rtol(mut self, rtol: f64) -> Self {
        self.period_rtol = rtol;
        self
    }

    /// The analysis window of `sol`: from the transient (or the first
    /// output time, if later) to the last time the run reached. `None` for
    /// a solution without output points. The window is empty (start after
    /// end) when the transient is longer than the run.
    #[must_use]
    pub fn window<N: Dim>(&self, sol: &Solution<N>) -> Option<(f64, f64)>
    where
        DefaultAllocator: Allocator<N>,
    {
        Some((sol.t.first()?.max(self.transient), sol.reached()?))
    }

    /// The crossings of the section inside the window, in time order
    /// (none without a section).
    #[must_use]
    pub fn crossings<N: Dim>(&self, sol: &Solution<N>) -> Vec<Crossing<N>>
    where
        DefaultAllocator: Allocator<N>,
    {
        let (Some((a, b)), Some(section)) = (self.window(sol), self.section) else {
            return Vec::new();
        };
        let all = match section {
            Section::Events { guard, kind } => sol.section_at_events(guard, |e| {
                e.kind == kind
                    || (kind.begins_sliding() && e.kind.begins_sliding())
                    || (kind.ends_sliding() && e.kind.ends_sliding())
            }),
            Section::Level { component, value, direction } => {
                sol.section(|_, x| x.get(component).map_or(f64::NAN, |v| v - value), direction)
            }
        };
        all.into_iter().filter(|c| c.t >= a && c.t <= b).collect()
    }

    /// The summary of a finished run (no failure).
    #[must_use]
    pub fn summary<N: Dim>(&self, sol: &Solution<N>) -> Summary
    where
        DefaultAllocator: Allocator<N>,
    {
        self.summary_with(sol, self.crossings(sol))
    }

    /// The summary with the section's crossings given (any section: e.g.
    /// [`Solution::section`] with a closure on the state); those outside
    /// the window are left out.
    #[must_use]
    pub fn summary_with<N: Dim>(&self, sol: &Solution<N>, crossings: Vec<Crossing<N>>) -> Summary
    where
        DefaultAllocator: Allocator<N>,
    {
        let Some(window) = self.window(sol) else {
            return Summary { window: (f64::NAN, f64::NAN), ..Summary::failed(None) };
        };
        let (a, b) = window;
        let crossings: Vec<Crossing<N>> = crossings.into_iter().filter(|c| c.t >= a && c.t <= b).collect();
        let c = self.component;
        Summary {
            window,
            events: sol.events.iter().filter(|e| e.t >= a && e.t <= b).count(),
            stuck_fraction: self.stuck.map(|g| fraction_of(&sol.sliding_intervals(g), window)),
            amplitude: extremes(sol, c, window).map_or(f64::NAN, |(lo, hi)| hi - lo),
            points: crossings.iter().map(|x| x.x.get(c).copied().unwrap_or(f64::NAN)).collect(),
            period: detect_period(&crossings, self.period_rtol),
            failure: None,
        }
    }

    /// The summary of a run's result: a failed run keeps its failure, and
    /// the summary of what it computed before it stopped (a setup error:
    /// nothing, the window NaN).
    #[must_use]
    pub fn summarize<N: Dim>(&self, result: &SolveResult<N>) -> Summary
    where
        DefaultAllocator: Allocator<N>,
    {
        match result {
            Ok(sol) => self.summary(sol),
            Err(SolveError::Setup(e)) => Summary::failed(Some(Failure::Setup(e.clone()))),
            Err(SolveError::Run(inc)) => {
                Summary { failure: Some(Failure::Run(inc.error.clone())), ..self.summary(&inc.solution) }
            }
        }
    }
}

/// One run of a sweep in a few numbers: what [`Measure`] measured over its
/// window.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The analysis window `(start, end)` (NaN if the run has no points).
    pub window: (f64, f64),
    /// Events logged inside the window.
    pub events: usize,
    /// Fraction of the window the [`Measure::stuck`] guard spent stuck
    /// (exact, from the event log); `None` without a stuck guard.
    pub stuck_fraction: Option<f64>,
    /// The peak-to-peak range `max − min` of the measured component over
    /// the window (twice [`Extrema::amplitude`](crate::Extrema), which is
    /// the half range about the mean): the output
    /// points inside it, each local extremum refined on the dense output
    /// when the run kept one (golden-section search between the output
    /// points around it). NaN without a point (or for a component out of
    /// range).
    pub amplitude: f64,
    /// The measured component at each section crossing in the window: the
    /// Poincaré points of a bifurcation diagram.
    pub points: Vec<f64>,
    /// The period of the section's return map in the window
    /// ([`detect_period`]), if periodic.
    pub period: Option<Period>,
    /// Why the run failed, if it did (the other fields then describe what
    /// it computed before).
    pub failure: Option<Failure>,
}

impl Summary {
    /// The summary of a run that computed nothing (a setup error, a panic):
    /// no events, no points, NaN window and amplitude.
    #[must_use]
    pub fn failed(failure: Option<Failure>) -> Self {
        Summary {
            window: (f64::NAN, f64::NAN),
            events: 0,
            stuck_fraction: None,
            amplitude: f64::NAN,
            points: Vec::new(),
            period: None,
            failure,
        }
    }
}

/// `(min, max)` of component `c` over the window (see
/// [`Summary::amplitude`]).
fn extremes<N: Dim>(sol: &Solution<N>, c: usize, (a, b): (f64, f64)) -> Option<(f64, f64)>
where
    DefaultAllocator: Allocator<N>,
{
    let value = |t: f64| sol.eval(t).and_then(|x| x.get(c).copied());
    // the window's start (on the dense output), the output points inside,
    // the window's end
    let mut samples: Vec<(f64, f64)> = value(a).map(|v| (a, v)).into_iter().collect();
    for (&t, x) in sol.t.iter().zip(&sol.x).filter(|(t, _)| **t >= a && **t <= b) {
        if samples.last().is_none_or(|s| s.0 < t) {
            samples.push((t, x.get(c).copied().unwrap_or(f64::NAN)));
        }
    }
    if let Some(v) = value(b).filter(|_| samples.last().is_some_and(|s| s.0 < b)) {
        samples.push((b, v));
    }
    if samples.is_empty() {
        return None;
    }
    if samples.iter().any(|s| !s.1.is_finite()) {
        return Some((f64::NAN, f64::NAN));
    }
    let (mut lo, mut hi) =
        samples.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &(_, v)| (l.min(v), h.max(v)));
    if sol.eval(a).is_some() {
        // a sampled local extremum: the true one lies between its neighbours
        for w in samples.windows(3) {
            let ((t0, v0), (_, v1), (t2, v2)) = (w[0], w[1], w[2]);
            if v1 > v0 && v1 >= v2 {
                hi = hi.max(golden(|t| value(t).unwrap_or(v1), t0, t2));
            } else if v1 < v0 && v1 <= v2 {
                lo = lo.min(-golden(|t| -value(t).unwrap_or(v1), t0, t2));
            }
        }
    }
    Some((lo, hi))
}

/// The largest value of a unimodal `f` on `[a, b]` by golden-section
/// search, down to adjacent floats (at most 100 steps); every value seen
/// counts.
fn golden(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    const R: f64 = 0.618_033_988_749_894_8;
    let mut c = b - R * (b - a);
    let mut d = a + R * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    let mut best = fc.max(fd);
    for _ in 0..100 {
        if !(a < c && c < d && d < b) {
            break;
        }
        if fc >= fd {
            (b, d, fd) = (d, c, fc);
            c = b - R * (b - a);
            fc = f(c);
            best = best.max(fc);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + R * (b - a);
            fd = f(d);
            best = best.max(fd);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_finds_the_peak_of_a_parabola() {
        let m = golden(|t| 2.0 - (t - 0.3) * (t - 0.3), 0.0, 1.0);
        assert!((m - 2.0).abs() < 1e-15, "{m}");
    }

    #[test]
    fn linspace_ends_are_exact_and_ranges_checked() {
        let v = linspace(-1e308, 1e308, 3).unwrap();
        assert_eq!(v, [-1e308, 0.0, 1e308]);
        assert_eq!(linspace(1.0, 0.0, 3).unwrap(), [1.0, 0.5, 0.0]);
        assert_eq!(linspace(0.1, 0.4, 4).unwrap(), [0.1, 0.2, 0.3, 0.4]);
        assert_eq!(linspace(0.1, 1.0, 10).unwrap()[8], 0.9);
        // no decimal near: the computed value
        let third = linspace(0.0, 1.0, 4).unwrap()[1];
        assert_eq!(third, 1.0 / 3.0);
        assert_eq!(linspace(2.0, 2.0, 1).unwrap(), [2.0]);
        assert_eq!(linspace(1.0, 2.0, 1), Err(GridError::SinglePoint { start: 1.0, stop: 2.0 }));
        assert!(matches!(linspace(f64::NAN, 1.0, 2), Err(GridError::NonFinite { .. })));
        assert!(matches!(linspace(0.0, 1.0, MAX_SWEEP_POINTS + 1), Err(GridError::TooManyPoints { .. })));
        let big = [vec![0.0; 1 << 11], vec![0.0; 1 << 11]];
        assert!(matches!(cartesian(&big), Err(GridError::TooManyPoints { count: 4_194_304, .. })));
        assert_eq!(cartesian::<Vec<f64>>(&[]).unwrap(), vec![Vec::<f64>::new()]);
    }

    #[test]
    fn a_panicking_run_is_a_row() {
        for threads in [1, 2] {
            let rows = Sweep::new().threads(threads).run(&[1, 2, 3], |&k| {
                assert!(k != 2, "two is refused");
                k * 10
            });
            assert_eq!(rows[0], Ok(10));
            assert_eq!(rows[2], Ok(30));
            let e = rows[1].clone().unwrap_err();
            assert_eq!(e.index, 1);
            assert!(e.message.contains("two is refused"), "{e}");
        }
    }
}

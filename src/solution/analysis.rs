//! What a stick–slip study asks of a finished run, answered from the event
//! log and the dense output: the mode at any time, the intervals spent on a
//! surface (stuck, or sliding), the fraction of a window they cover, the
//! crossings of a Poincaré section, the period of the return map, the
//! extremes and peaks of a quantity, and the comparison of two runs
//! ([`compare`]: max difference on a common grid, stuck fractions,
//! periods).
//!
//! The event-log answers ([`Solution::sliding_intervals`],
//! [`Solution::mode_at`]) are exact: the ends are the located event times. The answers that evaluate a function
//! along the trajectory ([`Solution::intervals_below`],
//! [`Solution::section`]) look for its sign changes between consecutive
//! output points and locate each by bracketing on the dense output (to a
//! few ulps of `t`), or by linear interpolation between the two output
//! points when the run kept no dense output. A function that changes sign
//! twice between two output points is not seen: run without an output
//! grid (every accepted step is then an output point) for the resolution
//! of the steps. They work the same on exact and on regularized runs, so
//! that the two are compared with the same code.

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use super::Solution;
use crate::model::{Direction, GuardId, GuardKind, State};
use crate::solution::log::Side;

/// The side of every guard at one time, read from the event log by
/// [`Solution::mode_at`]: a read-only view with [`Mode`](crate::Mode)'s
/// questions (by the model's guard handles).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ModeAt {
    /// The time asked for (after any event at that very time).
    pub t: f64,
    /// One entry per guard, in index order: its side at `t`; `None` for a
    /// guard whose side changes the run does not all log (see
    /// [`Solution::mode_at`]).
    pub sides: Vec<Option<Side>>,
    /// Per guard: set-valued ([`Guard::set_valued`](crate::Guard::set_valued)).
    set_valued: Vec<bool>,
    /// The declaration id of each guard (the handles' check).
    sets: std::sync::Arc<[u32]>,
}

impl ModeAt {
    /// The index of a handle of the run's declaration.
    fn slot(&self, id: GuardId) -> Option<usize> {
        (self.sets.get(id.index()) == Some(&id.set())).then_some(id.index())
    }

    /// The side of guard `id` at `t`: `Plus`, `Minus`, or `Sliding` (on the
    /// surface: sliding, or stuck on a set-valued one). `None` for a side
    /// the run does not track, or a handle of another declaration.
    #[must_use]
    pub fn side(&self, id: GuardId) -> Option<Side> {
        self.slot(id).and_then(|i| self.sides[i])
    }

    /// Is the motion on surface `id` at `t` (sliding, or stuck)? As
    /// [`Mode::is_sliding`](crate::Mode::is_sliding).
    #[must_use]
    pub fn is_sliding(&self, id: GuardId) -> bool {
        self.side(id) == Some(Side::Sliding)
    }

    /// Is the set-valued (friction) contact `id` stuck at `t`? As
    /// [`Mode::is_stuck`](crate::Mode::is_stuck): `false` on a switching
    /// surface.
    #[must_use]
    pub fn is_stuck(&self, id: GuardId) -> bool {
        self.is_sliding(id) && self.slot(id).is_some_and(|i| self.set_valued[i])
    }

    /// The guards on their surface at `t` (sliding or stuck), in index order.
    pub fn on_surface(&self) -> impl Iterator<Item = GuardId> + '_ {
        let on = |i: &usize| self.sides[*i] == Some(Side::Sliding);
        (0..self.sides.len()).filter(on).map(|i| GuardId::new(i, self.sets[i]))
    }

    /// One character per guard, as [`Mode::label`](crate::Mode::label):
    /// `+`, `-`, `s`, and `?` for a side the run does not track.
    #[must_use]
    pub fn label(&self) -> String {
        self.sides.iter().map(|s| s.map_or('?', Side::as_char)).collect()
    }
}

/// The extremes of a quantity over a window: found by
/// [`Solution::extrema`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Extrema {
    /// The window, clipped to the run.
    pub window: (f64, f64),
    /// The smallest value over the window.
    pub min: f64,
    /// The largest value over the window.
    pub max: f64,
    /// Half the peak-to-peak range, `(max − min)/2` (the amplitude of an
    /// oscillation about its mean; a sweep's `Summary::amplitude` is the
    /// whole range `max − min`).
    pub amplitude: f64,
    /// The local maxima inside the window, `(t, value)`: where the slope
    /// crosses zero downward, located on the dense output.
    pub peaks: Vec<(f64, f64)>,
    /// The local minima inside the window (the slope crossing zero upward).
    pub troughs: Vec<(f64, f64)>,
}

/// How a run tells that a contact is stuck: exactly from the event log of
/// a guard, or by a threshold on the trajectory (a regularized run, where
/// nothing is ever on a surface). [`Solution::stuck_intervals`] reads it,
/// so an exact and a regularized run are compared with the same code.
pub enum Stuck<'a, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// On the surface of this guard: the intervals of
    /// [`Solution::sliding_intervals`] (exact).
    Guard(GuardId),
    /// `|g(t, x)| < threshold`: the intervals of
    /// [`Solution::intervals_below`] (`g` the relative velocity of the
    /// contact, the threshold a few regularization widths).
    Below(&'a dyn Fn(f64, &State<N>) -> f64, f64),
}

/// What [`compare`] measures: a common grid for the state difference, a
/// window for the stuck fractions, the contacts (how each run tells each
/// one stuck), and a section for the periods.
///
/// ```
/// use filippov::{ComparisonSpec, Direction, Stuck};
/// use filippov::nalgebra::Const;
/// let v = |_t: f64, x: &filippov::State<Const<2>>| x[1];
/// let times: Vec<f64> = (0..=100).map(|k| 0.1 * f64::from(k)).collect();
/// let spec = ComparisonSpec::<Const<2>>::new(times, (5.0, 10.0))
///     .contact(Stuck::Below(&v, 1e-3), Stuck::Below(&v, 1e-3))
///     .period(&v, Direction::Falling, 1e-6);
/// # let _ = spec;
/// ```
pub struct ComparisonSpec<'a, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    times: Vec<f64>,
    window: (f64, f64),
    contacts: Vec<(Stuck<'a, N>, Stuck<'a, N>)>,
    section: Option<(Probe<'a, N>, Direction, f64)>,
}

/// A function along the trajectory, `(t, x) ↦ value`, borrowed by a spec.
type Probe<'a, N> = &'a dyn Fn(f64, &State<N>) -> f64;

impl<'a, N: Dim> ComparisonSpec<'a, N>
where
    DefaultAllocator: Allocator<N>,
{
    /// The state difference on `times`, the stuck fractions over `window`;
    /// no contact and no section yet.
    #[must_use]
    pub fn new(times: Vec<f64>, window: (f64, f64)) -> Self {
        ComparisonSpec { times, window, contacts: Vec::new(), section: None }
    }

    /// One contact: how the first run tells it stuck, and how the second
    /// does (the same guard in two exact runs, or a guard and a threshold
    /// for an exact against a regularized run).
    #[must_use]
    pub fn contact(mut self, a: Stuck<'a, N>, b: Stuck<'a, N>) -> Self {
        self.contacts.push((a, b));
        self
    }

    /// The periods from the section `s(t, x) = 0` crossed in `direction`
    /// ([`Solution::section`]), detected by [`detect_period`] to `rtol`.
    #[must_use]
    pub fn period(mut self, s: &'a dyn Fn(f64, &State<N>) -> f64, direction: Direction, rtol: f64) -> Self {
        self.section = Some((s, direction, rtol));
        self
    }
}

/// Two runs compared: by [`compare`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Comparison {
    /// Per state component, the largest `|x_a(t) − x_b(t)|` over the grid
    /// ([`Solution::max_difference`]); `None` if either run cannot give a
    /// value at one of the times, the dimensions differ, or the grid is
    /// empty.
    pub max_difference: Option<Vec<f64>>,
    /// Per contact, the stuck fraction of the window in each run `(a, b)`.
    pub stuck_fractions: Vec<(f64, f64)>,
    /// Per contact, `b − a` of the stuck fractions.
    pub stuck_fraction_difference: Vec<f64>,
    /// The period of each run (`None`: no section given, or not periodic
    /// to the tolerance).
    pub periods: (Option<Period>, Option<Period>),
    /// `b − a` of the periods in time, when both runs are periodic.
    pub period_difference: Option<f64>,
}

/// Compare two runs of one model (an exact and a regularized run, two
/// methods, two tolerances): the state difference on a common grid, the
/// stuck fraction of each contact, and the periods, as `spec` asks.
///
/// ```
/// use filippov::{compare, solve, ComparisonSpec, Direction, Method, Mode, Model, Options};
/// use filippov::nalgebra::{Const, SVector};
///
/// /// x'' = −ω²x.
/// struct Osc(f64);
/// impl Model for Osc {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _m: &Mode, dx: &mut SVector<f64, 2>) {
///         dx[0] = x[1];
///         dx[1] = -self.0 * self.0 * x[0];
///     }
/// }
/// let opts = Options::default().rtol(1e-10).atol(1e-12).dense_output(true);
/// let x0 = SVector::from([1.0, 0.0]);
/// let a = solve(Osc(1.0), Method::Dop853, (0.0, 40.0), x0, &opts).unwrap();
/// let b = solve(Osc(1.25), Method::Dop853, (0.0, 40.0), x0, &opts).unwrap();
/// let v = |_t: f64, x: &SVector<f64, 2>| x[1];
/// let times: Vec<f64> = (0..=400).map(|k| 0.1 * f64::from(k)).collect();
/// let spec = ComparisonSpec::new(times, (0.0, 40.0)).period(&v, Direction::Falling, 1e-6);
/// let c = compare(&a, &b, &spec);
/// // periods 2π and 2π/1.25
/// let dt = c.period_difference.unwrap();
/// assert!((dt - (2.0 * std::f64::consts::PI / 1.25 - 2.0 * std::f64::consts::PI)).abs() < 1e-8);
/// assert!(c.max_difference.unwrap()[0] > 1.9); // out of phase within 40 s
/// ```
#[must_use]
pub fn compare<N: Dim>(a: &Solution<N>, b: &Solution<N>, spec: &ComparisonSpec<'_, N>) -> Comparison
where
    DefaultAllocator: Allocator<N>,
{
    let stuck_fractions: Vec<(f64, f64)> = spec
        .contacts
        .iter()
        .map(|(sa, sb)| (a.stuck_fraction(sa, spec.window), b.stuck_fraction(sb, spec.window)))
        .collect();
    let periods = match spec.section {
        Some((s, direction, rtol)) => {
            let period = |sol: &Solution<N>| detect_period(&sol.section(s, direction), rtol);
            (period(a), period(b))
        }
        None => (None, None),
    };
    Comparison {
        max_difference: a.max_difference(b, &spec.times),
        stuck_fraction_difference: stuck_fractions.iter().map(|(p, q)| q - p).collect(),
        stuck_fractions,
        period_difference: match periods {
            (Some(p), Some(q)) => Some(q.period - p.period),
            _ => None,
        },
        periods,
    }
}

/// One crossing of a section: its time and the state there.
#[derive(Debug, Clone, PartialEq)]
pub struct Crossing<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// Time of the crossing.
    pub t: f64,
    /// State at the crossing.
    pub x: State<N>,
}

/// A periodic return map: found by [`detect_period`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Period {
    /// The period in time: the time between the first and the last
    /// crossing of the last detected cycle (positive, whichever the
    /// direction of integration).
    pub period: f64,
    /// Section crossings per period (2 or more for a period-doubled orbit).
    pub crossings: usize,
    /// Start and end time of the last detected cycle: the events of one
    /// period are those from `start` (included) to `end` (excluded), in the
    /// order of the crossings (for a backward run `end = start − period`).
    pub start: f64,
    /// End time of the last detected cycle (`start + period`, or
    /// `start − period` backward).
    pub end: f64,
    /// The largest return distance over the compared cycle,
    /// `|x_k − x_{k−p}|_∞ / (1 + |x_k|_∞)`: at most the tolerance asked.
    pub mismatch: f64,
}

/// The fraction of `window` covered by `intervals` (sorted, disjoint, as
/// the interval functions of [`Solution`] return them). Zero for an empty
/// or reversed window.
#[must_use]
pub fn fraction_of(intervals: &[(f64, f64)], (a, b): (f64, f64)) -> f64 {
    if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
        return 0.0;
    }
    let covered: f64 = intervals.iter().map(|&(s, e)| (e.min(b) - s.max(a)).max(0.0)).sum();
    covered / (b - a)
}

/// The period of a return map: the smallest `p` (crossings per period)
/// such that each of the last `p` section states returns to within `rtol`
/// of the state `p` crossings before it, `|x_k − x_{k−p}|_∞ ≤ rtol·(1 +
/// |x_k|_∞)` (relative for states above 1, absolute below: scale small
/// states), with no NaN or infinite component. `None` if no `p` with
/// `2p ≤ crossings.len()` does, or too short a run. Only the last cycle is
/// compared: a transient still decaying slower than `rtol` per cycle, or a
/// quasi-periodic motion at a loose `rtol` (a near-return after many
/// crossings), can be reported periodic; check `mismatch` and a second,
/// tighter `rtol`.
///
/// The states at the crossings of an exact run are exact to the run's
/// tolerance, so `rtol` a few hundred times `rtol` of the run is a safe
/// choice; the period itself is then exact to the event location.
#[must_use]
pub fn detect_period<N: Dim>(crossings: &[Crossing<N>], rtol: f64) -> Option<Period>
where
    DefaultAllocator: Allocator<N>,
{
    let k = crossings.len();
    (1..=k / 2).find_map(|p| {
        let mismatch = (k - p..k).map(|j| return_mismatch(&crossings[j].x, &crossings[j - p].x)).fold(0.0, nan_max);
        (mismatch <= rtol).then(|| {
            let (start, end) = (crossings[k - 1 - p].t, crossings[k - 1].t);
            // (crossings of a backward run come in decreasing time)
            Period { period: (end - start).abs(), crossings: p, start, end, mismatch }
        })
    })
}

/// How far the section state `x` is from `back`, the one a period
/// before: `|x − back|_∞ / (1 + |x|_∞)`, NaN for a non-finite state (which
/// never returns). The measure of [`detect_period`] and of
/// [`Run::stop_after_periods`](crate::Run::stop_after_periods).
pub(crate) fn return_mismatch<N: Dim>(x: &State<N>, back: &State<N>) -> f64
where
    DefaultAllocator: Allocator<N>,
{
    let d = x.iter().zip(back.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, nan_max);
    d / (1.0 + x.iter().map(|v| v.abs()).fold(0.0, nan_max))
}

/// The sign of `v` as −1, 0 or +1 (0 for a zero and for NaN).
pub(crate) fn sign3(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// `max` that keeps a NaN (a non-finite state never returns).
fn nan_max(m: f64, v: f64) -> f64 {
    if m.is_nan() || v.is_nan() { f64::NAN } else { m.max(v) }
}

impl<N: Dim> Solution<N>
where
    DefaultAllocator: Allocator<N>,
{
    /// The mode at `t`: the side of every guard (and which are sliding or
    /// stuck), exact from the event log: the mode the run started in,
    /// then the side after each event of each guard up to `t`. At an event
    /// time it is the mode *after* the event (a stick onset at `t` reads
    /// stuck at `t`). `None` outside the run (before `t0`, after the last
    /// time it reached) or for a run that failed before its first step;
    /// for a model without guards, the empty mode from its first output.
    ///
    /// Exact for every guard whose side changes are all logged: switching
    /// surfaces and kinks in an exact run; terminal and observer guards
    /// without a [`Direction`] (one with a direction flips unlogged in the
    /// direction it ignores). Other sides are `None`: in a regularized or
    /// naive run nothing is ever on a surface and the engine does not
    /// follow the sides of switching surfaces (read their sign from the
    /// state, and "stuck" with [`Stuck::Below`]).
    ///
    /// ```
    /// use filippov::elements::Friction;
    /// use filippov::nalgebra::{Const, SVector};
    /// use filippov::{solve, GuardId, Guards, Method, Mode, Model, Options, Side};
    ///
    /// /// x'' = −x − F(x'): Coulomb friction Fc = 0.1, Fs = 0.15, stops at t = 2π.
    /// struct Block { guards: Guards, friction: Friction }
    /// impl Model for Block {
    ///     type N = Const<2>;
    ///     fn dim(&self) -> Const<2> { Const }
    ///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
    ///         dx[0] = x[1];
    ///         dx[1] = -x[0] - self.friction.eval(mode);
    ///     }
    ///     fn guards(&self) -> Guards { self.guards.clone() }
    ///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
    ///         self.friction.guard_value(id, x[1]).unwrap_or(f64::NAN)
    ///     }
    /// }
    /// let mut guards = Guards::new();
    /// let friction = Friction::new(0.1, 0.15, &mut guards, "slip", 1);
    /// let slip = friction.id();
    /// let sol = solve(&Block { guards, friction }, Method::Dopri5, (0.0, 10.0), SVector::from([0.5, 0.0]), &Options::default()).unwrap();
    /// // x = 0.4 cos t + 0.1 moving left (v < 0) to −0.3 at π, then right to 0.1 ≤ Fs at 2π: stuck
    /// assert_eq!(sol.mode_at(1.0).unwrap().side(slip), Some(Side::Minus));
    /// assert_eq!(sol.mode_at(4.0).unwrap().side(slip), Some(Side::Plus));
    /// let t_stick = sol.events.last().unwrap().t;
    /// assert!(sol.mode_at(t_stick).unwrap().is_stuck(slip)); // after the event at its time
    /// assert!(sol.mode_at(10.0).unwrap().is_stuck(slip));
    /// assert!(sol.mode_at(10.5).is_none()); // beyond the run
    /// ```
    #[must_use]
    pub fn mode_at(&self, t: f64) -> Option<ModeAt> {
        let (t0, start, exact) = match &self.start {
            // (kept in engine time)
            Some((t0, sides, exact)) => (self.fwd(*t0), sides.as_slice(), *exact),
            // a model without guards: the empty mode, from the first output
            None if self.guard_info.is_empty() => (*self.t.first()?, &[][..], true),
            None => return None,
        };
        let end = self.reached()?;
        // (compared in the direction of integration: a backward run too)
        if !(self.fwd(t) >= self.fwd(t0) && self.fwd(t) <= self.fwd(end)) {
            return None;
        }
        let tracked = |&(_, kind, direction): &(bool, GuardKind, Direction)| match kind {
            GuardKind::Terminal | GuardKind::Observer => direction == Direction::Any,
            _ => exact,
        };
        let mut sides: Vec<Option<Side>> =
            start.iter().zip(self.guard_info.iter()).map(|(&s, info)| tracked(info).then_some(s)).collect();
        // the log is in the order of integration: replay what happened up to t
        let upto = self.events.partition_point(|e| self.fwd(e.t) <= self.fwd(t));
        for e in &self.events[..upto] {
            if let Some(Some(side)) = sides.get_mut(e.guard.index()) {
                *side = e.side_after;
            }
        }
        Some(ModeAt {
            t,
            sides,
            set_valued: self.guard_info.iter().map(|g| g.0).collect(),
            sets: self.guard_sets.clone(),
        })
    }

    /// The intervals a friction contact spent stuck: for a set-valued
    /// guard, the same as [`Solution::sliding_intervals`] (which names the
    /// switching-surface case).
    #[must_use]
    pub fn stick_intervals(&self, guard: GuardId) -> Vec<(f64, f64)> {
        self.sliding_intervals(guard)
    }

    /// The stuck intervals of a contact, as `how` reads them: exact from
    /// the log ([`Stuck::Guard`]) or from a threshold ([`Stuck::Below`]).
    #[must_use]
    pub fn stuck_intervals(&self, how: &Stuck<'_, N>) -> Vec<(f64, f64)> {
        match *how {
            Stuck::Guard(id) => self.sliding_intervals(id),
            Stuck::Below(g, threshold) => self.intervals_below(g, threshold),
        }
    }

    /// The fraction of `window` a contact spent stuck ([`fraction_of`] the
    /// [`Solution::stuck_intervals`]).
    ///
    /// ```
    /// # use filippov::elements::Friction;
    /// # use filippov::nalgebra::{Const, SVector};
    /// # use filippov::{solve, GuardId, Guards, Method, Mode, Model, Options};
    /// # struct Block { guards: Guards, friction: Friction }
    /// # impl Model for Block {
    /// #     type N = Const<2>;
    /// #     fn dim(&self) -> Const<2> { Const }
    /// #     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
    /// #         dx[0] = x[1];
    /// #         dx[1] = -x[0] - self.friction.eval(mode);
    /// #     }
    /// #     fn guards(&self) -> Guards { self.guards.clone() }
    /// #     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
    /// #         self.friction.guard_value(id, x[1]).unwrap_or(f64::NAN)
    /// #     }
    /// # }
    /// # let mut guards = Guards::new();
    /// # let friction = Friction::new(0.1, 0.15, &mut guards, "slip", 1);
    /// use filippov::Stuck;
    /// // the block of `mode_at`'s example: stuck from 2π on
    /// let slip = friction.id();
    /// let opts = Options::default().rtol(1e-10).atol(1e-12);
    /// let sol = solve(&Block { guards, friction }, Method::Dopri5, (0.0, 10.0), SVector::from([0.5, 0.0]), &opts).unwrap();
    /// let f = sol.stuck_fraction(&Stuck::Guard(slip), (0.0, 10.0));
    /// assert!((f - (10.0 - 2.0 * std::f64::consts::PI) / 10.0).abs() < 1e-8);
    /// ```
    #[must_use]
    pub fn stuck_fraction(&self, how: &Stuck<'_, N>, window: (f64, f64)) -> f64 {
        fraction_of(&self.stuck_intervals(how), window)
    }

    /// The extremes of `value(t, x)` over `window`: its smallest and
    /// largest value, the amplitude, and its peaks and troughs, located
    /// where `slope(t, x)` (the time derivative of `value`, e.g. the
    /// velocity component of a position) crosses zero, by
    /// [`Solution::section`] on the dense output (to a few ulps of `t`; see
    /// the module's notes on resolution). The extremes are taken over the
    /// peaks and troughs, the window's ends and the output points inside,
    /// so with dense output they are exact to the run's accuracy. A flat
    /// stretch (a stuck block) that ends going down counts as a peak at its
    /// end. `None` when the window holds no part of the run (or an end is
    /// NaN), or the value is not finite somewhere there.
    ///
    /// ```
    /// use filippov::{solve, Method, Mode, Model, Options};
    /// use filippov::nalgebra::{Const, SVector};
    /// /// x'' = −4x from x = 1: peaks at kπ, troughs at π/2 + kπ.
    /// struct Osc;
    /// impl Model for Osc {
    ///     type N = Const<2>;
    ///     fn dim(&self) -> Const<2> { Const }
    ///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _m: &Mode, dx: &mut SVector<f64, 2>) {
    ///         dx[0] = x[1];
    ///         dx[1] = -4.0 * x[0];
    ///     }
    /// }
    /// let opts = Options::default().rtol(1e-10).atol(1e-12).dense_output(true);
    /// let sol = solve(Osc, Method::Dop853, (0.0, 10.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    /// let e = sol.extrema(|_, x| x[0], |_, x| x[1], (0.5, 10.0)).unwrap();
    /// assert_eq!(e.peaks.len(), 3); // π, 2π, 3π
    /// assert!((e.peaks[1].0 - 2.0 * std::f64::consts::PI).abs() < 1e-8);
    /// assert!((e.amplitude - 1.0).abs() < 1e-8);
    /// ```
    pub fn extrema(
        &self,
        value: impl Fn(f64, &State<N>) -> f64,
        slope: impl Fn(f64, &State<N>) -> f64,
        (a, b): (f64, f64),
    ) -> Option<Extrema> {
        let (t0, end) = (*self.t.first()?, self.reached()?);
        if a.is_nan() || b.is_nan() {
            return None;
        }
        let (lo_t, hi_t) = if self.backward { (end, t0) } else { (t0, end) };
        let (a, b) = (a.max(lo_t), b.min(hi_t));
        if a > b {
            return None;
        }
        // one pass over the slope's sign changes: falling ones are peaks
        // (falling in time: backward, a slope rising along the run)
        let (mut peaks, mut troughs) = (Vec::new(), Vec::new());
        // only the output points around the window are scanned (in the
        // direction of integration)
        let (ua, ub) = if self.backward { (-b, -a) } else { (a, b) };
        let lo = self.t.partition_point(|&t| self.fwd(t) < ua).saturating_sub(1);
        let hi = (self.t.partition_point(|&t| self.fwd(t) <= ub) + 1).min(self.t.len());
        for c in self.sign_changes_in(&slope, lo..hi).filter(|c| c.t >= a && c.t <= b) {
            let at = (c.t, value(c.t, &c.x));
            if c.rising == self.backward { peaks.push(at) } else { troughs.push(at) }
        }
        let ends = [a, b].into_iter().filter_map(|t| self.value_at(t).map(|x| value(t, &x)));
        let points = self.t.iter().zip(&self.x).filter(|(t, _)| **t >= a && **t <= b).map(|(&t, x)| value(t, x));
        let all: Vec<f64> = ends.chain(points).chain(peaks.iter().chain(&troughs).map(|p| p.1)).collect();
        if all.is_empty() || all.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let min = all.iter().copied().fold(f64::INFINITY, f64::min);
        let max = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some(Extrema { window: (a, b), min, max, amplitude: (max - min) / 2.0, peaks, troughs })
    }

    /// The intervals `[begin, end]` the motion spent on the surface of
    /// `guard`: stuck, for a set-valued (friction) guard; sliding, for a
    /// switching surface. Exact, from the event log: each interval opens at
    /// the event that enters the surface and closes at the one that leaves
    /// it; an interval still open when the run ended closes at the last
    /// time the run reached (its terminal event, or the end of its last
    /// step, whatever the output grid). A motion that starts on the surface is logged
    /// entering it at `t0`, so it is counted from there. Empty for a
    /// handle of another declaration.
    #[must_use]
    pub fn sliding_intervals(&self, guard: GuardId) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        let mut open = None;
        for e in self.events_of(guard) {
            match (e.side_before == Side::Sliding, e.side_after == Side::Sliding) {
                (false, true) => open = open.or(Some(e.t)),
                (true, false) => out.extend(open.take().map(|s| (s, e.t))),
                _ => {}
            }
        }
        if let (Some(s), Some(end)) = (open, self.reached()) {
            out.push((s, if self.fwd(end) < self.fwd(s) { s } else { end }));
        }
        self.ascending(out)
    }

    /// Intervals found in the order of integration as `[begin, end]` in
    /// time order, sorted (a backward run finds them reversed).
    fn ascending(&self, mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
        if self.backward {
            v.reverse();
            for iv in &mut v {
                *iv = (iv.1, iv.0);
            }
        }
        v
    }

    /// The intervals on which `|g(t, x(t))| < threshold`: e.g. "stuck" in a
    /// regularized run, with `g` the relative velocity of a contact and a
    /// threshold of a few regularization widths. Each end is located on
    /// the dense output (see the module's notes on resolution); an
    /// interval open at either end of the run closes there.
    pub fn intervals_below(&self, g: impl Fn(f64, &State<N>) -> f64, threshold: f64) -> Vec<(f64, f64)> {
        let inside = |t: f64, x: &State<N>| threshold - g(t, x).abs();
        let (Some(&t0), Some(end)) = (self.t.first(), self.reached()) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        // a start exactly at the threshold opens there if the function goes
        // inside next (its first nonzero value decides)
        let first = self.t.iter().zip(&self.x).map(|(&t, x)| inside(t, x)).find(|&v| v != 0.0);
        let mut open = first.is_some_and(|v| v > 0.0).then_some(t0);
        for c in self.sign_changes(&inside) {
            if c.rising {
                open = open.or(Some(c.t));
            } else if let Some(s) = open.take() {
                out.push((s, c.t));
            }
        }
        out.extend(open.map(|s| (s, end)));
        self.ascending(out)
    }

    /// The crossings of the section `s(t, x) = 0` in `direction`
    /// ([`Direction::Rising`]: from `s < 0` to `s > 0` in the direction of
    /// integration, as for guards), each with its time and state, in the
    /// order of integration, located on the dense output (see the module's
    /// notes).
    /// With a closure on the state, the same section works on an exact and
    /// a regularized run.
    pub fn section(&self, s: impl Fn(f64, &State<N>) -> f64, direction: Direction) -> Vec<Crossing<N>> {
        self.sign_changes(&s)
            .filter(|c| match direction {
                Direction::Any => true,
                Direction::Rising => c.rising,
                Direction::Falling => !c.rising,
            })
            .map(|c| Crossing { t: c.t, x: c.x })
            .collect()
    }

    /// The crossings of a section at the events of one guard that the
    /// filter keeps (e.g. every stick onset, `|e| e.kind == EventKind::StickBegin`):
    /// exact times; the state is the event's own when the run kept event
    /// states, else the dense output's, and such an event is left out when
    /// the run kept neither.
    pub fn section_at_events(&self, guard: GuardId, keep: impl Fn(&crate::Event) -> bool) -> Vec<Crossing<N>> {
        let n = self.names.len();
        self.events_of(guard)
            .filter(|e| keep(e))
            .filter_map(|e| {
                let x = if e.x.len() == n && n > 0 {
                    State::<N>::from_iterator_generic(N::from_usize(n), nalgebra::U1, e.x.iter().copied())
                } else {
                    self.eval(e.t)?
                };
                Some(Crossing { t: e.t, x })
            })
            .collect()
    }

    /// The largest difference of each state component between this run and
    /// `other` over `times` (both evaluated on their dense output, or on
    /// their output points where `times` are output times of both). `None`
    /// if either cannot give a value at one of the times or the dimensions
    /// differ.
    #[must_use]
    pub fn max_difference(&self, other: &Solution<N>, times: &[f64]) -> Option<Vec<f64>> {
        let mut worst: Option<Vec<f64>> = None;
        for &t in times {
            let (a, b) = (self.value_at(t)?, other.value_at(t)?);
            if a.len() != b.len() {
                return None;
            }
            let w = worst.get_or_insert_with(|| vec![0.0; a.len()]);
            for (w, (p, q)) in w.iter_mut().zip(a.iter().zip(b.iter())) {
                *w = w.max((p - q).abs());
            }
        }
        worst
    }

    /// The state at `t`: the dense output, or an output point at exactly `t`.
    fn value_at(&self, t: f64) -> Option<State<N>> {
        self.eval(t).or_else(|| {
            let i = self.t.partition_point(|&s| self.fwd(s) < self.fwd(t));
            (self.t.get(i) == Some(&t)).then(|| self.x[i].clone())
        })
    }

    /// The sign changes of `f` along the trajectory, in time order: between
    /// consecutive output points, each located on the dense output (or by
    /// linear interpolation without one). A zero at an output point between
    /// two signs counts once; a start at zero is no change.
    fn sign_changes<'a>(&'a self, f: &'a impl Fn(f64, &State<N>) -> f64) -> impl Iterator<Item = Change<N>> + 'a {
        self.sign_changes_in(f, 0..self.t.len())
    }

    /// [`Solution::sign_changes`] between the output points of `range`.
    fn sign_changes_in<'a>(
        &'a self,
        f: &'a impl Fn(f64, &State<N>) -> f64,
        range: std::ops::Range<usize>,
    ) -> impl Iterator<Item = Change<N>> + 'a {
        let mut prev_sign = 0.0;
        let first = range.start;
        range.filter_map(move |i| {
            let sign = sign3(f(self.t[i], &self.x[i]));
            let before = prev_sign;
            if sign != 0.0 {
                prev_sign = sign;
            }
            if i == first || before == 0.0 || sign == 0.0 || sign == before {
                return None;
            }
            Some(self.locate_change(f, i - 1, i, sign > 0.0))
        })
    }

    /// The zero of `f` between output points `i` and `j` (where its sign
    /// changes), bracketed on the dense output down to adjacent floats, or
    /// by linear interpolation when there is no dense output.
    fn locate_change(&self, f: &impl Fn(f64, &State<N>) -> f64, i: usize, j: usize, rising: bool) -> Change<N> {
        let (ti, tj) = (self.t[i], self.t[j]);
        if self.eval(ti).is_none() {
            let (fa, fb) = (f(ti, &self.x[i]), f(tj, &self.x[j]));
            let w = (fa / (fa - fb)).clamp(0.0, 1.0);
            let x = &self.x[i] + (&self.x[j] - &self.x[i]) * w;
            return Change { t: ti + (tj - ti) * w, x, rising };
        }
        // bracketed in the direction of integration (`a < b` for a
        // backward run too): the value at time `fwd(u)` (NaN where the
        // dense output has none), and whether it is on the side the change
        // starts from
        let (mut a, mut b) = (self.fwd(ti), self.fwd(tj));
        let value = |u: f64| {
            let t = self.fwd(u);
            self.eval(t).map_or(f64::NAN, |x| f(t, &x))
        };
        let below = |v: f64| (v < 0.0) == rising && !v.is_nan();
        let (mut fa, mut fb) = (value(a), value(b));
        // `below(a)` holds, `below(b)` does not: keep it so while shrinking
        // the bracket to adjacent floats, by regula falsi with the Illinois
        // halving of a retained end (superlinear: ~10 evaluations where
        // halving takes ~60), halving whenever the secant point is not
        // strictly inside (a NaN, rounding).
        let mut kept = 0i8;
        for _ in 0..200 {
            let mid = a + (b - a) / 2.0;
            if mid <= a || mid >= b {
                break;
            }
            // at least 1/64 of the bracket from either end: a secant point
            // at the end just moved (a zero found by the secant itself)
            // would creep, this one moves the other end past the zero
            let w = (b - a) / 64.0;
            let secant = (b - fb * (b - a) / (fb - fa)).clamp(a + w, b - w);
            let m = if secant > a && secant < b { secant } else { mid };
            let fm = value(m);
            if below(fm) {
                (a, fa) = (m, fm);
                if kept == 1 {
                    fb /= 2.0;
                }
                kept = 1;
            } else {
                (b, fb) = (m, fm);
                if kept == -1 {
                    fa /= 2.0;
                }
                kept = -1;
            }
        }
        let t = self.fwd(b);
        let x = self.eval(t).unwrap_or_else(|| self.x[j].clone());
        Change { t, x, rising }
    }
}

/// A sign change found along the trajectory.
struct Change<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    t: f64,
    x: State<N>,
    rising: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fraction_of_clips_to_the_window() {
        let iv = [(0.0, 1.0), (2.0, 4.0)];
        assert_eq!(fraction_of(&iv, (0.0, 4.0)), 0.75);
        assert_eq!(fraction_of(&iv, (0.5, 2.5)), 0.5);
        assert_eq!(fraction_of(&iv, (3.0, 3.0)), 0.0);
        assert_eq!(fraction_of(&iv, (f64::NAN, 1.0)), 0.0);
    }

    #[test]
    fn period_is_the_smallest_return() {
        use nalgebra::{Const, SVector};
        // a period-2 return map: states alternate a, b, with a small decay
        // that the tolerance must tell from a return
        let pts: Vec<Crossing<Const<1>>> = (0..8i32)
            .map(|k| Crossing { t: f64::from(k) * 0.5, x: SVector::from([if k % 2 == 0 { 1.0 } else { 3.0 }]) })
            .collect();
        let p = detect_period(&pts, 1e-12).unwrap();
        assert_eq!((p.crossings, p.period, p.start, p.end), (2, 1.0, 2.5, 3.5));
        let drifting: Vec<Crossing<Const<1>>> =
            (0..8).map(|k| Crossing { t: f64::from(k), x: SVector::from([1.0 + 1e-6 * f64::from(k)]) }).collect();
        assert!(detect_period(&drifting, 1e-9).is_none());
        assert_eq!(detect_period(&drifting, 1e-5).unwrap().crossings, 1);
    }
}

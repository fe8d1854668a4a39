//! What a stick–slip study asks of a finished run, answered from the event
//! log and the dense output: the intervals spent on a surface (stuck, or
//! sliding), the fraction of a window they cover, the crossings of a
//! Poincaré section, the period of the return map, and the difference of
//! two runs on a common grid.
//!
//! The event-log answers ([`Solution::sliding_intervals`]) are exact: the
//! ends are the located event times. The answers that evaluate a function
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
use crate::model::{Direction, GuardId, State};
use crate::solution::log::Side;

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
    /// crossing of the last detected cycle.
    pub period: f64,
    /// Section crossings per period (2 or more for a period-doubled orbit).
    pub crossings: usize,
    /// Start and end time of the last detected cycle: the events of one
    /// period are those with `start <= t < end`.
    pub start: f64,
    /// End time of the last detected cycle (`start + period`).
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
        let mismatch = (k - p..k)
            .map(|j| {
                let (x, back) = (&crossings[j].x, &crossings[j - p].x);
                let d = x.iter().zip(back.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, nan_max);
                d / (1.0 + x.iter().map(|v| v.abs()).fold(0.0, nan_max))
            })
            .fold(0.0, nan_max);
        (mismatch <= rtol).then(|| {
            let (start, end) = (crossings[k - 1 - p].t, crossings[k - 1].t);
            Period { period: end - start, crossings: p, start, end, mismatch }
        })
    })
}

/// `max` that keeps a NaN (a non-finite state never returns).
fn nan_max(m: f64, v: f64) -> f64 {
    if m.is_nan() || v.is_nan() { f64::NAN } else { m.max(v) }
}

impl<N: Dim> Solution<N>
where
    DefaultAllocator: Allocator<N>,
{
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
            out.push((s, end.max(s)));
        }
        out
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
        out
    }

    /// The crossings of the section `s(t, x) = 0` in `direction`
    /// ([`Direction::Rising`]: from `s < 0` to `s > 0`), each with its time
    /// and state, located on the dense output (see the module's notes).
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
    /// filter keeps (e.g. every stick onset, `|e| e.kind == EventKind::SlideBegin`):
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
            let i = self.t.partition_point(|&s| s < t);
            (self.t.get(i) == Some(&t)).then(|| self.x[i].clone())
        })
    }

    /// The sign changes of `f` along the trajectory, in time order: between
    /// consecutive output points, each located on the dense output (or by
    /// linear interpolation without one). A zero at an output point between
    /// two signs counts once; a start at zero is no change.
    fn sign_changes<'a>(&'a self, f: &'a impl Fn(f64, &State<N>) -> f64) -> impl Iterator<Item = Change<N>> + 'a {
        let mut prev_sign = 0.0;
        (0..self.t.len()).filter_map(move |i| {
            let v = f(self.t[i], &self.x[i]);
            let sign = if v > 0.0 {
                1.0
            } else if v < 0.0 {
                -1.0
            } else {
                0.0
            };
            let before = prev_sign;
            if sign != 0.0 {
                prev_sign = sign;
            }
            if i == 0 || before == 0.0 || sign == 0.0 || sign == before {
                return None;
            }
            Some(self.locate_change(f, i - 1, i, sign > 0.0))
        })
    }

    /// The zero of `f` between output points `i` and `j` (where its sign
    /// changes), by bisection on the dense output down to adjacent floats,
    /// or by linear interpolation when there is no dense output.
    fn locate_change(&self, f: &impl Fn(f64, &State<N>) -> f64, i: usize, j: usize, rising: bool) -> Change<N> {
        let (mut a, mut b) = (self.t[i], self.t[j]);
        if self.eval(a).is_none() {
            let (fa, fb) = (f(a, &self.x[i]), f(b, &self.x[j]));
            let w = (fa / (fa - fb)).clamp(0.0, 1.0);
            let x = &self.x[i] + (&self.x[j] - &self.x[i]) * w;
            return Change { t: a + (b - a) * w, x, rising };
        }
        let below = |t: f64| self.eval(t).is_some_and(|x| (f(t, &x) < 0.0) == rising);
        // `below(a)` holds, `below(b)` does not: keep it so while halving
        // (≤ 64 halvings reach adjacent floats from any interval).
        for _ in 0..200 {
            let m = a + (b - a) / 2.0;
            if m <= a || m >= b {
                break;
            }
            if below(m) {
                a = m;
            } else {
                b = m;
            }
        }
        let x = self.eval(b).unwrap_or_else(|| self.x[j].clone());
        Change { t: b, x, rising }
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

//! Parameter sweeps: rows in input order and bit-identical on 1 and 2
//! threads, failed and panicking runs as rows, the transient, and the
//! summary of a one-mass belt against its closed-form stick–slip cycle.

use crate::common::{BreaksAtOne, solve};
use filippov::{
    Direction, EventKind, Failure, Measure, Method, Options, RunError, Section, SetupError, Summary, Sweep,
};
use filippov_problems::CoulombOscillator;
use nalgebra::SVector;

/// The one-mass belt of `solution.rs` (m = k = 1, c = 0, Fc = 0.5,
/// Fs = 1): started stuck, it sticks until `Fs/vb`, then repeats a slip of
/// `2π − 2·atan((Fs − Fc)/vb)` and a stick of `2(Fs − Fc)/vb`. A slip is a
/// half-turn of the circle about `x = Fc` through `(Fs, vb)`, so `x`
/// swings between `Fc ± √((Fs − Fc)² + vb²)`, and each stick starts at
/// `x = 2Fc − Fs`.
pub(crate) struct Cycle {
    pub(crate) first_slip: f64,
    pub(crate) slip: f64,
    pub(crate) stick: f64,
    pub(crate) amplitude: f64,
}

pub(crate) const FC: f64 = 0.5;
pub(crate) const FS: f64 = 1.0;

pub(crate) fn cycle(vb: f64) -> Cycle {
    let d = FS - FC;
    Cycle {
        first_slip: FS / vb,
        slip: 2.0 * std::f64::consts::PI - 2.0 * (d / vb).atan(),
        stick: 2.0 * d / vb,
        amplitude: 2.0 * (d * d + vb * vb).sqrt(),
    }
}

impl Cycle {
    pub(crate) fn period(&self) -> f64 {
        self.slip + self.stick
    }
    /// Start of the `k`-th stick (k ≥ 1) after the first slip.
    pub(crate) fn stick_start(&self, k: usize) -> f64 {
        self.first_slip + self.slip + (k - 1) as f64 * self.period()
    }
}

pub(crate) fn belt(vb: f64) -> CoulombOscillator {
    CoulombOscillator::new(1.0, 1.0, 0.0, FC, FS, vb)
}

/// rtol 1e-10: event times, dense values and section states exact to
/// ~1e-9, so closed-form comparisons hold to 1e-7.
fn opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12).dense_output(true)
}

/// The run of one belt speed, analysed over a window of five whole periods
/// starting mid-slip (after the second stick), stick onsets as section.
fn belt_summary(vb: f64) -> Summary {
    let model = belt(vb);
    let c = cycle(vb);
    let t0 = c.stick_start(2) - c.slip / 2.0;
    let t_end = t0 + 5.0 * c.period();
    let r = solve(&model, Method::Dopri5, (0.0, t_end), SVector::from([0.0, vb]), &opts());
    let m = Measure::new(0)
        .transient(t0)
        .stuck(model.slip())
        .section(Section::Events { guard: model.slip(), kind: EventKind::StickBegin })
        .period_rtol(1e-7);
    m.summarize(&r)
}

/// The summary of each run against the closed form: five periods in the
/// window (5 stick onsets, 5 slips), stuck fraction `stick/period`, the
/// swing `2√((Fs−Fc)² + vb²)`, the period, and every onset at `2Fc − Fs`.
#[test]
fn summary_of_a_belt_run_is_its_closed_form_cycle() {
    for vb in [0.2, 0.5] {
        let (s, c) = (belt_summary(vb), cycle(vb));
        assert!(s.failure.is_none(), "{:?}", s.failure);
        assert_eq!(s.window.0, c.stick_start(2) - c.slip / 2.0);
        assert_eq!(s.events, 10, "vb = {vb}");
        let f = s.stuck_fraction.unwrap();
        assert!((f - c.stick / c.period()).abs() < 1e-7, "vb = {vb}: stuck {f}");
        assert!((s.amplitude - c.amplitude).abs() < 1e-7, "vb = {vb}: amplitude {} vs {}", s.amplitude, c.amplitude);
        let p = s.period.expect("periodic");
        assert_eq!(p.crossings, 1);
        assert!((p.period - c.period()).abs() < 1e-7, "vb = {vb}: period {} vs {}", p.period, c.period());
        assert_eq!(s.points.len(), 5);
        assert!(s.points.iter().all(|x| (x - (2.0 * FC - FS)).abs() < 1e-9), "{:?}", s.points);
    }
}

/// A sweep over belt speeds: row i is point i (its closed-form period), and
/// the rows of one thread and of two are the same bits, trajectories
/// included.
#[test]
fn rows_are_in_input_order_and_bit_identical_on_one_and_two_threads() {
    let speeds = filippov::linspace(0.2, 0.5, 7).unwrap();
    let run = |&vb: &f64| {
        let sol = solve(belt(vb), Method::Dopri5, (0.0, 60.0), SVector::from([0.0, vb]), &opts()).unwrap();
        let guard = sol.events[0].guard;
        let m = Measure::new(0)
            .transient(30.0)
            .stuck(guard)
            .section(Section::Events { guard, kind: EventKind::StickBegin })
            .period_rtol(1e-7);
        (m.summary(&sol), sol.t, sol.x)
    };
    let one = Sweep::new().threads(1).run(&speeds, run);
    let two = Sweep::new().threads(2).run(&speeds, run);
    assert_eq!(one.len(), speeds.len());
    for (k, ((a, b), vb)) in one.iter().zip(&two).zip(&speeds).enumerate() {
        let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
        let p = a.0.period.unwrap().period;
        assert!((p - cycle(*vb).period()).abs() < 1e-7, "row {k} (vb = {vb}): period {p}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.1), bits(&b.1), "row {k}: output times");
        assert!(a.2.iter().zip(&b.2).all(|(x, y)| bits(x.as_slice()) == bits(y.as_slice())), "row {k}: states");
        let s = |s: &Summary| {
            let q = s.period.unwrap();
            [s.stuck_fraction.unwrap(), s.amplitude, q.period, q.start, q.mismatch].map(f64::to_bits)
        };
        assert_eq!(s(&a.0), s(&b.0), "row {k}: summary");
        assert_eq!(bits(&a.0.points), bits(&b.0.points));
        assert_eq!(a.0.events, b.0.events);
    }
}

/// A run that stops early, one that cannot start and a closure that panics
/// are each a row with its failure; the other rows are intact.
#[test]
fn failed_and_panicking_runs_are_rows() {
    // BreaksAtOne: y' = −y, NaN from t = 1 on
    let ends = [0.5, 2.0, 0.0, 0.75, 3.0];
    let rows = Sweep::new().threads(2).run(&ends, |&t_end| {
        assert!(t_end != 3.0, "no run to 3");
        let r = solve(BreaksAtOne, Method::Dopri5, (0.0, t_end), SVector::from([1.0]), &opts());
        Measure::new(0).summarize(&r)
    });
    assert_eq!(rows.len(), 5);
    for k in [0, 3] {
        let s = rows[k].as_ref().unwrap();
        assert!(s.failure.is_none());
        assert_eq!(s.window, (0.0, ends[k]));
        // y = e^−t falls: max − min = 1 − e^−t_end
        assert!((s.amplitude - (1.0 - (-ends[k]).exp())).abs() < 1e-9, "{}", s.amplitude);
    }
    let broke = rows[1].as_ref().unwrap();
    let Some(Failure::Run(RunError::NonFiniteDerivative { t, .. })) = broke.failure else {
        panic!("{:?}", broke.failure)
    };
    assert!(t <= 1.0 + 1e-9 && t > 0.9, "{t}");
    assert!(broke.window.1 <= 1.0 + 1e-9, "the partial run's window ends where it stopped: {:?}", broke.window);
    let refused = rows[2].as_ref().unwrap();
    assert!(matches!(refused.failure, Some(Failure::Setup(SetupError::EmptyOrReversedSpan { .. }))));
    assert!(refused.window.0.is_nan() && refused.amplitude.is_nan() && refused.events == 0);
    let panicked = rows[4].as_ref().unwrap_err();
    assert_eq!(panicked.index, 4);
    assert!(panicked.message.contains("no run to 3"), "{panicked}");
    let as_summary = Summary::failed(Some(panicked.clone().into()));
    assert_eq!(as_summary.failure.unwrap().to_string(), "panicked: no run to 3");
}

/// The transient: the window starts at T0 (events, fraction, section and
/// amplitude only from there); T0 past the end leaves an empty window.
#[test]
fn the_transient_is_discarded() {
    let vb = 0.5;
    let c = cycle(vb);
    let model = belt(vb);
    let sol = solve(&model, Method::Dopri5, (0.0, 40.0), SVector::from([0.0, vb]), &opts()).unwrap();
    let level = Section::Level { component: 0, value: FC, direction: Direction::Rising };
    let all = Measure::new(0).stuck(model.slip()).section(level).summary(&sol);
    assert_eq!(all.window, (0.0, 40.0));
    assert_eq!(all.events, sol.events.len());
    // from the start: the first stick [0, Fs/vb] counts, and the first
    // crossing of x = Fc is during it, at Fc/vb
    let first = Measure::new(0).section(level).crossings(&sol);
    assert!((first[0].t - FC / vb).abs() < 1e-9);
    // after the first slip: no crossing before T0, the first stick is left out
    let t0 = c.first_slip + c.slip / 2.0;
    let m = Measure::new(0).transient(t0).stuck(model.slip()).section(level);
    let after = m.summary(&sol);
    assert_eq!(after.window, (t0, 40.0));
    assert_eq!(after.events, sol.events.iter().filter(|e| e.t >= t0).count());
    assert!(after.events < all.events);
    let crossings = m.crossings(&sol);
    assert!(crossings.iter().all(|x| x.t >= t0) && crossings.len() + 1 == first.len());
    let sticks = sol.sliding_intervals(model.slip());
    let want = filippov::fraction_of(&sticks, (t0, 40.0));
    assert_eq!(after.stuck_fraction, Some(want));
    assert!((want - filippov::fraction_of(&sticks, (0.0, 40.0))).abs() > 1e-3);
    // a transient longer than the run: nothing left
    let none = Measure::new(0).transient(50.0).stuck(model.slip()).section(level).summary(&sol);
    assert_eq!((none.events, none.points.len(), none.period), (0, 0, None));
    assert!(none.amplitude.is_nan() && none.stuck_fraction == Some(0.0));
}

/// A two-parameter grid (cartesian, first axis slowest) swept in order.
#[test]
fn a_cartesian_grid_is_swept_row_by_row() {
    let grid = filippov::cartesian(&[vec![0.2, 0.4], vec![1.0, 2.0, 3.0]]).unwrap();
    let rows = filippov::sweep(&grid, |p| {
        let (vb, k) = (p[0], p[1]);
        let model = CoulombOscillator::new(1.0, k, 0.0, FC, FS, vb);
        // stuck from the start (k·x stays below Fs): x = vb·t
        let sol = solve(&model, Method::Dopri5, (0.0, 0.5), SVector::from([0.0, vb]), &opts()).unwrap();
        sol.last().unwrap().1[0]
    });
    let got: Vec<f64> = rows.into_iter().map(Result::unwrap).collect();
    let want: Vec<f64> = grid.iter().map(|p| 0.5 * p[0]).collect();
    assert!(got.iter().zip(&want).all(|(g, w)| (g - w).abs() < 1e-12), "{got:?}");
    assert_eq!(grid[1], [0.2, 2.0]);
}

const _: () = crate::common::assert_send_sync::<Sweep>();
const _: () = crate::common::assert_send_sync::<Summary>();

//! The stick / slip names and the analysis of a finished run against closed
//! forms (derivations in docs/exact-references.md): the one-mass belt
//! (m = k = 1, c = 0, Fc = 0.5, Fs = 1: stuck for 2(Fs − Fc)/vb, slipping
//! for T_s = 2π − 2·atan2(Fs − Fc, vb)), the harmonic oscillator (peaks at
//! kπ/ω), and two runs compared (a phase shift δ: max |cos t − cos(t + δ)|
//! = 2 sin(δ/2)). Tolerances: event times at rtol 1e-12 are exact to
//! ~1e-10 (see friction.rs); dense-output zeros are located to a few ulps
//! of a dense output exact to ~1e-11.
//!
//! One property (the seed and conventions of `properties.rs`): `mode_at`
//! against the log and the state on random belts.

use std::f64::consts::PI;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::common::*;
use filippov::{
    Comparison, ComparisonSpec, Direction, EventKind, Guard, Method, Options, Semantics, Side, Solution, Stuck,
    compare, fraction_of,
};
use filippov_problems::{CoulombOscillator, Oscillator, SlidingModeController};
use nalgebra::{Const, SVector};

/// The next double below `x` (x finite, > 0).
fn next_down(x: f64) -> f64 {
    f64::from_bits(x.to_bits() - 1)
}

fn tight_dense() -> Options {
    Options::default().rtol(1e-12).atol(1e-14).dense_output(true)
}

/// The closed-form stick intervals of the belt `(1, 1, 0, fc, fs, vb)`
/// started stuck at x = 0, up to `t_end`, and its period.
fn belt_sticks(fc: f64, fs: f64, vb: f64, t_end: f64) -> (Vec<(f64, f64)>, f64) {
    let (slip, stick) = (2.0 * PI - 2.0 * (fs - fc).atan2(vb), 2.0 * (fs - fc) / vb);
    // the first stick holds from x = 0 to x = Fs; the later ones from 2Fc − Fs
    let mut out = vec![(0.0, fs / vb)];
    let mut s = fs / vb + slip;
    while s < t_end {
        out.push((s, (s + stick).min(t_end)));
        s += slip + stick;
    }
    (out, slip + stick)
}

fn belt_run(vb: f64, t_end: f64, opts: &Options) -> (CoulombOscillator, Solution<Const<2>>) {
    let belt = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, vb);
    let sol = solve(&belt, Method::Dop853, (0.0, t_end), SVector::from([0.0, vb]), opts).unwrap();
    (belt, sol)
}

/// A set-valued surface (Fs > Fc) sticks and slips, in the log and the
/// CSV; its intervals, `mode_at` at and between events, and the stuck
/// fraction are the closed-form cycle.
#[test]
fn a_belt_sticks_and_slips_by_name_and_its_mode_is_the_closed_form() {
    let (vb, t_end) = (0.2, 40.0);
    let (belt, sol) = belt_run(vb, t_end, &tight_dense());
    let slip = belt.slip();
    let kinds: Vec<EventKind> = sol.events.iter().map(|e| e.kind).collect();
    // stuck at t0, then slip / stick alternate
    assert!(kinds.len() >= 5, "{kinds:?}");
    for (n, k) in kinds.iter().enumerate() {
        assert_eq!(*k, if n % 2 == 0 { EventKind::StickBegin } else { EventKind::StickEnd }, "{kinds:?}");
        assert_eq!((k.begins_sliding(), k.ends_sliding()), (n % 2 == 0, n % 2 == 1));
    }
    let mut csv = Vec::new();
    sol.write_events_csv_to(&mut csv).unwrap();
    let csv = String::from_utf8(csv).unwrap();
    let names: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').nth(2).unwrap()).collect();
    assert_eq!(names, kinds.iter().map(|k| k.name()).collect::<Vec<_>>());
    assert_eq!(&names[..2], ["stick_begin", "stick_end"]);

    // the stick intervals: the closed form, the friction-named alias and
    // the exact reading of `Stuck` agree
    let (exact, period) = belt_sticks(0.5, 1.0, vb, t_end);
    let sticks = sol.stick_intervals(slip);
    assert_eq!(sticks, sol.sliding_intervals(slip));
    assert_eq!(sticks, sol.stuck_intervals(&Stuck::Guard(slip)));
    assert_eq!(sticks.len(), exact.len(), "{sticks:?}");
    for (got, want) in sticks.iter().zip(&exact) {
        assert!((got.0 - want.0).abs() < 1e-10 && (got.1 - want.1).abs() < 1e-10, "{got:?} vs {want:?}");
    }
    let window = (5.0, 5.0 + 3.0 * period); // whole cycles from the first slip
    let stuck = sol.stuck_fraction(&Stuck::Guard(slip), window);
    assert!((stuck - 5.0 / period).abs() < 1e-10, "{stuck} vs {}", 5.0 / period);

    // mode_at: stuck inside a stick, slipping (slower than the belt: the
    // side `-` of v − vb) inside a slip, and the mode after an event at its
    // very time
    for w in exact.windows(2) {
        let (stick, next) = (w[0], w[1]);
        let mid_stick = sol.mode_at(0.5 * (stick.0 + stick.1)).unwrap();
        assert!(mid_stick.is_stuck(slip) && mid_stick.is_sliding(slip), "{mid_stick:?}");
        assert_eq!((mid_stick.label(), mid_stick.on_surface().collect::<Vec<_>>()), ("s".to_string(), vec![slip]));
        let mid_slip = sol.mode_at(0.5 * (stick.1 + next.0)).unwrap();
        assert_eq!((mid_slip.side(slip), mid_slip.is_stuck(slip)), (Some(Side::Minus), false));
        assert_eq!(mid_slip.label(), "-");
    }
    for e in sol.events.iter().filter(|e| e.t > 0.0) {
        assert_eq!(sol.mode_at(e.t).unwrap().side(slip), Some(e.side_after), "at {}", e.t);
        assert_eq!(sol.mode_at(next_down(e.t)).unwrap().side(slip), Some(e.side_before), "before {}", e.t);
    }
    assert!(sol.mode_at(0.0).unwrap().is_stuck(slip), "the start on the belt is stuck at t0");
    assert!(sol.mode_at(-1e-9).is_none() && sol.mode_at(next_up(t_end)).is_none() && sol.mode_at(f64::NAN).is_none());
    // a handle of another declaration is no guard of this run
    let other = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, vb);
    assert_eq!(sol.mode_at(1.0).unwrap().side(other.slip()), None);
}

/// A switching surface slides by name (a sliding-mode controller, and a
/// friction law without a static bound, Fs = Fc, which is declared as a
/// plain switching surface); sliding there is not "stuck".
#[test]
fn switching_surfaces_keep_the_slide_names() {
    let smc = SlidingModeController::new(1.0, 1.0);
    let sol = solve(&smc, Method::Dopri5, (0.0, 10.0), SVector::from([1.0, 0.0]), &tight_dense()).unwrap();
    let e = sol.events.iter().find(|e| e.kind.begins_sliding()).expect("it reaches the surface");
    assert_eq!(e.kind, EventKind::SlideBegin);
    let mut csv = Vec::new();
    sol.write_events_csv_to(&mut csv).unwrap();
    assert!(String::from_utf8(csv).unwrap().contains(",slide_begin,"));
    let m = sol.mode_at(9.0).unwrap();
    assert!(m.is_sliding(e.guard) && !m.is_stuck(e.guard), "{m:?}");

    let coulomb = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 0.5, 0.2);
    let sol = solve(&coulomb, Method::Dopri5, (0.0, 20.0), SVector::from([0.0, 0.2]), &tight_dense()).unwrap();
    assert_eq!(sol.events[0].kind, EventKind::SlideBegin);
    assert!(sol.events.iter().all(|e| !matches!(e.kind, EventKind::StickBegin | EventKind::StickEnd)));
}

/// `Mode::is_stuck` and `Mode::multiplier` as the model sees them in a run:
/// a belt whose law reads them (`Fs·λ` while stuck, `Fc·sgn` slipping)
/// follows the closed-form cycle, so both are right while stuck; on a
/// switching surface the model sees sliding but never stuck.
#[test]
fn the_model_reads_stuck_and_the_multiplier_by_name() {
    let (fc, fs, vb) = (0.5, 1.0, 0.2);
    let (saw_stuck, off_not_a_side) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
    let (stuck, off) = (saw_stuck.clone(), off_not_a_side.clone());
    let belt = Closure::<2>::new(move |_t, x, m, dx| {
        let force = match m.multiplier_at(0) {
            Some(lambda) if m.is_stuck_at(0) => {
                stuck.store(true, Ordering::Relaxed);
                fs * lambda
            }
            Some(_) => f64::NAN, // on the surface but not stuck: wrong for a set-valued guard
            None => {
                // off the surface sgn is the side, ±1
                if m.sgn_at(0).abs() != 1.0 {
                    off.store(true, Ordering::Relaxed);
                }
                fc * m.sgn_at(0)
            }
        };
        dx[0] = x[1];
        dx[1] = -x[0] - force;
    })
    .with_guards(vec![Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued()], move |_, _, x, _| x[1] - vb);
    let sol = solve(&belt, Method::Dop853, (0.0, 30.0), SVector::from([0.0, vb]), &tight_dense()).unwrap();
    let (exact, _) = belt_sticks(fc, fs, vb, 30.0);
    let sticks = sol.sliding_intervals(sol.events[0].guard);
    assert_eq!(sticks.len(), exact.len(), "{sticks:?}");
    for (got, want) in sticks.iter().zip(&exact) {
        assert!((got.0 - want.0).abs() < 1e-10 && (got.1 - want.1).abs() < 1e-10, "{got:?} vs {want:?}");
    }
    assert!(saw_stuck.load(Ordering::Relaxed) && !off_not_a_side.load(Ordering::Relaxed));

    let (sliding, stuck_on_switching) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
    let (s1, s2) = (sliding.clone(), stuck_on_switching.clone());
    // x'' = −sgn(x' + x): reaches the line and slides on it
    let smc = Closure::<2>::new(move |_t, x, m, dx| {
        if m.multiplier_at(0).is_some() {
            s1.store(true, Ordering::Relaxed);
        }
        if m.is_stuck_at(0) {
            s2.store(true, Ordering::Relaxed);
        }
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("s").affine(vec![(0, 1.0), (1, 1.0)])], |_, _, x, _| x[1] + x[0]);
    let sol = solve(&smc, Method::Dopri5, (0.0, 10.0), SVector::from([1.0, 0.0]), &tight_dense()).unwrap();
    assert!(sol.events.iter().any(|e| e.kind == EventKind::SlideBegin), "{:?}", evs(&sol.events));
    assert!(sliding.load(Ordering::Relaxed) && !stuck_on_switching.load(Ordering::Relaxed));
}

/// Peaks of x = cos ωt at 2kπ/ω and troughs at (2k+1)π/ω, located on the
/// dense output of an unforced oscillator to its accuracy (~1e-11: the
/// time of a zero of ẋ is off by δẋ/ω²); the extremes ±1.
#[test]
fn peaks_of_a_harmonic_oscillator_are_at_k_pi_over_omega() {
    let omega = 3.0;
    let sol =
        solve(Oscillator { omega }, Method::Dop853, (0.0, 20.0), SVector::from([1.0, 0.0]), &tight_dense()).unwrap();
    let window = (0.5, 19.0);
    let e = sol.extrema(|_, x| x[0], |_, x| x[1], window).unwrap();
    let expect = |odd: bool| -> Vec<f64> {
        (1..20)
            .map(|k| f64::from(k) * PI / omega)
            .filter(|t| (t / (PI / omega)).round() as i64 % 2 == i64::from(odd))
            .filter(|t| *t >= window.0 && *t <= window.1)
            .collect()
    };
    let (peaks, troughs) = (expect(false), expect(true));
    assert_eq!(e.peaks.len(), peaks.len(), "{:?}", e.peaks);
    assert_eq!(e.troughs.len(), troughs.len(), "{:?}", e.troughs);
    for (&(t, v), want) in e.peaks.iter().zip(&peaks) {
        assert!((t - want).abs() < 1e-9 && (v - 1.0).abs() < 1e-10, "peak ({t}, {v}) vs {want}");
    }
    for (&(t, v), want) in e.troughs.iter().zip(&troughs) {
        assert!((t - want).abs() < 1e-9 && (v + 1.0).abs() < 1e-10, "trough ({t}, {v}) vs {want}");
    }
    assert!((e.max - 1.0).abs() < 1e-10 && (e.min + 1.0).abs() < 1e-10 && (e.amplitude - 1.0).abs() < 1e-10, "{e:?}");
    // a window without a turning point: the extremes are at its ends
    let e = sol.extrema(|_, x| x[0], |_, x| x[1], (0.1, 0.2)).unwrap();
    assert!(e.peaks.is_empty() && e.troughs.is_empty());
    assert!((e.max - (0.3f64).cos()).abs() < 1e-10 && (e.min - (0.6f64).cos()).abs() < 1e-10, "{e:?}");
    assert!(sol.extrema(|_, x| x[0], |_, x| x[1], (21.0, 22.0)).is_none(), "outside the run");
}

/// Compared with itself a run differs by nothing; a phase shift δ of the
/// oscillator gives max |Δx| = 2 sin(δ/2) on a fine grid (the grid misses
/// the maximum by at most 2 sin(δ/2)(1 − cos(h/2)) ≈ 1e-7 for h = 1e-3).
#[test]
fn a_run_compared_with_itself_and_with_a_shifted_one() {
    let delta: f64 = 0.3;
    let run = |x0: SVector<f64, 2>| {
        solve(Oscillator { omega: 1.0 }, Method::Dop853, (0.0, 2.0 * PI), x0, &tight_dense()).unwrap()
    };
    let a = run(SVector::from([1.0, 0.0]));
    let b = run(SVector::from([delta.cos(), -delta.sin()])); // cos(t + δ)
    let times: Vec<f64> = (0..=6283).map(|k| f64::from(k) * 1e-3).collect();
    let v = |_t: f64, x: &SVector<f64, 2>| x[1];
    let spec = ComparisonSpec::new(times.clone(), (0.0, 2.0 * PI)).period(&v, Direction::Falling, 1e-8);
    let same: Comparison = compare(&a, &a, &spec);
    assert_eq!(same.max_difference, Some(vec![0.0, 0.0]));
    assert_eq!(same.period_difference, None, "one cycle: no return to compare");
    let c = compare(&a, &b, &spec);
    let want = 2.0 * (delta / 2.0).sin();
    let d = c.max_difference.unwrap();
    assert!((d[0] - want).abs() < 1e-6 && (d[1] - want).abs() < 1e-6, "{d:?} vs {want}");
    assert!(compare(&a, &b, &ComparisonSpec::new(vec![7.0], (0.0, 1.0))).max_difference.is_none(), "beyond the run");
}

/// Two belts compared (vb = 0.2 and 0.25, both exact): the stuck fractions
/// and the periods are the closed forms, their differences too; the same
/// belt read by a threshold on the relative velocity (exactly 0 while
/// stuck) is the same fraction; a regularized run is compared with the
/// same call.
#[test]
fn two_belts_compared_stuck_fractions_and_periods_are_the_closed_form() {
    let t_end = 80.0;
    let (belt, a) = belt_run(0.2, t_end, &tight_dense());
    let (belt_b, b) = belt_run(0.25, t_end, &tight_dense());
    let window = (20.0, 80.0);
    let (sticks_a, period_a) = belt_sticks(0.5, 1.0, 0.2, t_end);
    let (sticks_b, period_b) = belt_sticks(0.5, 1.0, 0.25, t_end);
    let (fa, fb) = (fraction_of(&sticks_a, window), fraction_of(&sticks_b, window));
    let rel_a = |_t: f64, x: &SVector<f64, 2>| x[1] - 0.2;
    let up = |_t: f64, x: &SVector<f64, 2>| x[0] - 0.5;
    let times: Vec<f64> = (0..=800).map(|k| f64::from(k) * 0.1).collect();
    let spec = ComparisonSpec::new(times, window)
        .contact(Stuck::Guard(belt.slip()), Stuck::Guard(belt_b.slip()))
        .contact(Stuck::Guard(belt.slip()), Stuck::Below(&rel_a, 1e-9))
        .period(&up, Direction::Rising, 1e-7);
    let c = compare(&a, &b, &spec);
    assert!((c.stuck_fractions[0].0 - fa).abs() < 1e-9 && (c.stuck_fractions[0].1 - fb).abs() < 1e-9, "{c:?}");
    assert!((c.stuck_fraction_difference[0] - (fb - fa)).abs() < 1e-9, "{c:?}");
    let (pa, pb) = (c.periods.0.unwrap().period, c.periods.1.unwrap().period);
    assert!((pa - period_a).abs() < 1e-7 && (pb - period_b).abs() < 1e-7, "{pa} {pb} vs {period_a} {period_b}");
    assert!((c.period_difference.unwrap() - (period_b - period_a)).abs() < 1e-7);
    // the threshold reading of run a itself (second contact, run a against itself)
    let same = compare(&a, &a, &spec);
    assert!(same.stuck_fraction_difference[1].abs() < 1e-9, "{same:?}");
    assert_eq!(same.max_difference, Some(vec![0.0, 0.0]));
    assert_eq!(same.period_difference, Some(0.0));

    // a regularized run: nothing on a surface (mode_at does not know the
    // side of the switching surface), "stuck" by the threshold
    let eps = 1e-4;
    let opts = tight_dense().rtol(1e-10).atol(1e-12).semantics(Semantics::Tanh(eps));
    let reg = solve_stiff(&belt, Method::Ros4, (0.0, t_end), SVector::from([0.0, 0.2]), &opts).unwrap();
    let m = reg.mode_at(30.0).unwrap();
    assert_eq!((m.side(belt.slip()), m.label()), (None, "?".to_string()));
    let threshold = 2.0 * filippov::elements::STICTION_PEAK * eps;
    let spec = ComparisonSpec::new(Vec::new(), window)
        .contact(Stuck::Guard(belt.slip()), Stuck::Below(&rel_a, threshold))
        .period(&up, Direction::Rising, 1e-4);
    let c = compare(&a, &reg, &spec);
    println!("exact vs tanh({eps:e}): {c:?}");
    assert!(c.stuck_fraction_difference[0].abs() < 0.01, "{c:?}");
    assert!(c.period_difference.is_some_and(|d| d.abs() < 0.05 * period_a), "{c:?}");
}

proptest::proptest! {
    #![proptest_config(crate::properties::config(32))]
    /// On random belts (Fs > Fc, any belt speed and start): at every event
    /// time `mode_at` is the side after it, just before it the side before;
    /// between two events the side agrees with the state (the sign of the
    /// relative velocity, or exactly zero relative velocity when stuck).
    #[test]
    fn mode_at_agrees_with_the_log_and_the_state_on_random_belts(
        fc in 0.1f64..1.0, excess in 0.05f64..1.0, vb in 0.05f64..1.0, x0 in -2.0f64..2.0, v0 in -1.0f64..1.0,
    ) {
        let belt = CoulombOscillator::new(1.0, 1.0, 0.0, fc, fc + excess, vb);
        let sol = solve(&belt, Method::Dopri5, (0.0, 30.0), SVector::from([x0, v0]), &tight_dense()).unwrap();
        let slip = belt.slip();
        let mut times: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
        times.dedup();
        for e in sol.events.iter().filter(|e| e.t > 0.0) {
            // the last record at its instant is the guard's side after it
            let last = sol.events.iter().rev().find(|f| f.t == e.t).unwrap();
            proptest::prop_assert_eq!(sol.mode_at(e.t).unwrap().side(slip), Some(last.side_after));
            let first = sol.events.iter().find(|f| f.t == e.t).unwrap();
            proptest::prop_assert_eq!(sol.mode_at(next_down(e.t)).unwrap().side(slip), Some(first.side_before));
        }
        let mut bounds = vec![0.0];
        bounds.extend(times.iter().copied().filter(|&t| t > 0.0));
        bounds.push(30.0);
        for w in bounds.windows(2) {
            let t = 0.5 * (w[0] + w[1]);
            let m = sol.mode_at(t).unwrap();
            let h = sol.eval(t).unwrap()[1] - vb;
            match m.side(slip).unwrap() {
                Side::Sliding => proptest::prop_assert!(h.abs() < 1e-12 && m.is_stuck(slip), "t {}: {}", t, h),
                Side::Plus => proptest::prop_assert!(h > 0.0, "t {}: {}", t, h),
                Side::Minus => proptest::prop_assert!(h < 0.0, "t {}: {}", t, h),
                other => proptest::prop_assert!(false, "t {}: side {:?} of a friction surface", t, other),
            }
        }
    }
}

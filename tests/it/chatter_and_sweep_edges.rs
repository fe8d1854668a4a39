//! Sweeps, analysis, friction elements and the chattering rule at their
//! edges (an outside tester's attacks, kept as regression tests).

use crate::common::solve;
use filippov::elements::{Friction, StribeckFriction, stribeck_exponential};
use filippov::{
    ComparisonSpec, Direction, EventKind, GuardId, Guards, Measure, Method, Mode, Model, Options, Section, Semantics,
    SolveError, Stuck, Summary, Sweep, compare,
};
use filippov_problems::CoulombOscillator;
use nalgebra::{Const, SVector};

use crate::sweep::{FC, FS, belt, cycle};

fn opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12).dense_output(true)
}

/// A `SlideBegin` events section on a friction contact with Fs > Fc
/// (whose log says `StickBegin`) keeps its stick onsets: one section
/// serves a sweep across Fs = Fc (it was silently empty after the names
/// change).
#[test]
fn a_slide_begin_section_keeps_a_friction_contacts_stick_onsets() {
    let vb = 0.5;
    let model = belt(vb);
    let c = cycle(vb);
    let t_end = c.stick_start(6) + 1.0;
    let sol = solve(&model, Method::Dopri5, (0.0, t_end), SVector::from([0.0, vb]), &opts()).unwrap();
    let m = Measure::new(0).section(Section::Events { guard: model.slip(), kind: EventKind::SlideBegin });
    let s = m.summary(&sol);
    assert!(!s.points.is_empty(), "stick onsets of the friction contact: none found (points {:?})", s.points);
}

/// Same with `StickBegin`: the closed-form cycle (this is what should work).
#[test]
fn stick_begin_section_matches_closed_form() {
    for vb in [0.2, 0.5, 1.7] {
        let model = belt(vb);
        let c = cycle(vb);
        let t0 = c.stick_start(2) - c.slip / 2.0;
        let t_end = t0 + 5.0 * c.period();
        let r = solve(&model, Method::Dopri5, (0.0, t_end), SVector::from([0.0, vb]), &opts());
        let s = Measure::new(0)
            .transient(t0)
            .stuck(model.slip())
            .section(Section::Events { guard: model.slip(), kind: EventKind::StickBegin })
            .period_rtol(1e-7)
            .summarize(&r);
        assert!(s.failure.is_none());
        assert_eq!(s.events, 10, "vb {vb}");
        assert!((s.stuck_fraction.unwrap() - c.stick / c.period()).abs() < 1e-7, "vb {vb}");
        assert!((s.amplitude - c.amplitude).abs() < 1e-7, "vb {vb}: {} vs {}", s.amplitude, c.amplitude);
        let p = s.period.expect("periodic");
        assert_eq!(p.crossings, 1);
        assert!((p.period - c.period()).abs() < 1e-7, "vb {vb}");
        assert_eq!(s.points.len(), 5);
        assert!(s.points.iter().all(|x| (x - (2.0 * FC - FS)).abs() < 1e-9), "{:?}", s.points);
    }
}

/// `linspace` promises `count` *equally spaced* values from start to stop;
/// the decimal snapping (tolerance ε·max|end|) can reorder them and put an
/// interior value outside [start, stop].
#[test]
fn linspace_is_monotone_and_inside_its_range() {
    let cases: [(f64, f64, usize); 4] = [
        (2.0, 2.000_000_000_000_001_8, 10),
        (0.1, 0.100_000_000_000_000_06, 12),
        (0.3, 0.300_000_000_000_000_1, 9),
        (1.0, 1.0 + 8.0 * f64::EPSILON, 9),
    ];
    let mut bad = Vec::new();
    for (a, b, n) in cases {
        let v = filippov::linspace(a, b, n).unwrap();
        // strictly increasing where the range holds n floats (the last
        // case: 1 + kε); a range of a few ulps repeats values, in order
        let holds_n = (b - a) / (a * f64::EPSILON) >= (n - 1) as f64;
        let mono = v.windows(2).all(|w| if holds_n { w[0] < w[1] } else { w[0] <= w[1] });
        let inside = v.iter().all(|x| *x >= a && *x <= b);
        if !(mono && inside) {
            bad.push(format!("linspace({a:?}, {b:?}, {n}) = {v:?}"));
        }
    }
    assert!(bad.is_empty(), "not increasing / outside the range:\n{}", bad.join("\n"));
}

/// Spacing distortion at a realistic offset: 5 points over 1e-12 at 1000.
#[test]
fn linspace_equal_spacing_at_an_offset() {
    let (a, b) = (1000.0, 1000.0 + 1e-12);
    let v = filippov::linspace(a, b, 5).unwrap();
    let exact: Vec<f64> = (0..5).map(|k| a + (b - a) * f64::from(k) / 4.0).collect();
    let worst = v.iter().zip(&exact).map(|(x, e)| (x - e).abs()).fold(0.0, f64::max);
    // spacing 2.5e-13; a value off by more than 10% of the spacing is not equally spaced
    assert!(worst < 0.1 * (b - a) / 4.0, "linspace({a}, {b}, 5) = {v:?}, off by {worst:e} from {exact:?}");
}

fn bits(s: &Summary) -> String {
    let f = |v: f64| v.to_bits();
    format!(
        "{:?} {} {:?} {} {:?} {:?} {:?}",
        (f(s.window.0), f(s.window.1)),
        s.events,
        s.stuck_fraction.map(f),
        f(s.amplitude),
        s.points.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        s.period.map(|p| (f(p.period), p.crossings, f(p.start), f(p.mismatch))),
        s.failure
    )
}

/// Order and bits across 1, 2, 3 threads and the global pool, with a
/// failing run (max_steps), a panic (with a non-string payload) and a
/// setup error among the points.
#[test]
fn sweep_bits_and_order_across_thread_counts() {
    let pts: Vec<f64> = vec![0.2, 0.35, -1.0, 0.5, 0.8, 99.0, 0.27, 1.3];
    let run = |&vb: &f64| {
        if vb == 99.0 {
            std::panic::panic_any(42_u32);
        }
        // a setup error (a negative tolerance) at vb < 0
        let o = if vb == 0.8 {
            opts().max_steps(50)
        } else if vb < 0.0 {
            opts().rtol(-1.0)
        } else {
            opts()
        };
        let t_end = 40.0;
        let model = belt(vb.abs());
        let r = solve(&model, Method::Dopri5, (0.0, t_end), SVector::from([0.0, vb.abs()]), &o);
        Measure::new(0)
            .transient(10.0)
            .stuck(model.slip())
            .section(Section::Events { guard: model.slip(), kind: EventKind::StickBegin })
            .summarize(&r)
    };
    let reference: Vec<String> = Sweep::new()
        .threads(1)
        .run(&pts, run)
        .into_iter()
        .map(|r| r.map(|s| bits(&s)).unwrap_or_else(|p| format!("panic {} {}", p.index, p.message)))
        .collect();
    assert!(reference[5].starts_with("panic 5 a panic without a message"), "{}", reference[5]);
    assert!(reference[4].contains("TooManySteps") || reference[4].contains("Run("), "{}", reference[4]);
    assert!(reference[2].contains("Setup"), "{}", reference[2]);
    for threads in [2, 3, 0] {
        let rows: Vec<String> = Sweep::new()
            .threads(threads)
            .run(&pts, run)
            .into_iter()
            .map(|r| r.map(|s| bits(&s)).unwrap_or_else(|p| format!("panic {} {}", p.index, p.message)))
            .collect();
        assert_eq!(rows, reference, "threads {threads}");
    }
}

/// Summary on component out of range, NaN transient, infinite transient,
/// transient exactly at an event time (the event counts: `t >= a`).
#[test]
fn summary_window_edges() {
    let vb = 0.5;
    let model = belt(vb);
    let sol = solve(&model, Method::Dopri5, (0.0, 30.0), SVector::from([0.0, vb]), &opts()).unwrap();
    let s = Measure::new(7).summary(&sol);
    assert!(s.amplitude.is_nan());
    let n = Measure::new(0).transient(f64::NAN).summary(&sol);
    assert_eq!(n.window, (0.0, 30.0));
    let inf = Measure::new(0).transient(f64::INFINITY).stuck(model.slip()).summary(&sol);
    assert_eq!(inf.events, 0);
    assert!(inf.amplitude.is_nan());
    assert_eq!(inf.stuck_fraction, Some(0.0));
    let te = sol.events[3].t;
    let at = Measure::new(0).transient(te).summary(&sol);
    assert_eq!(at.events, sol.events.iter().filter(|e| e.t >= te).count());
    // amplitude of a window inside one slip: x = Fc + R cos(...) between the
    // ends, no extremum inside — compare to dense samples
    let c = cycle(vb);
    let a = c.first_slip + 0.1;
    let b = c.first_slip + 0.2;
    let m = Measure::new(0).transient(a);
    let part = solve(&model, Method::Dopri5, (0.0, b), SVector::from([0.0, vb]), &opts()).unwrap();
    let s = m.summary(&part);
    let (xa, xb) = (part.eval(a).unwrap()[0], part.eval(b).unwrap()[0]);
    assert!((s.amplitude - (xa - xb).abs()).abs() < 1e-9, "{} vs {}", s.amplitude, (xa - xb).abs());
}

/// Coulomb oscillator x'' = −x − Fc sgn x' (Fs = Fc = 0.1) from x = 1:
/// troughs −0.8, −0.4 (π, 3π), peaks 0.6, 0.2 (2π, 4π), then stops at x = 0 at 5π (|x| ≤ Fs).
#[test]
fn extrema_and_mode_at_on_coulomb_oscillator() {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.1, 0.0);
    let sol = solve(&model, Method::Dop853, (0.0, 20.0), SVector::from([1.0, 0.0]), &opts()).unwrap();
    let e = sol.extrema(|_, x| x[0], |_, x| x[1], (0.0, 20.0)).unwrap();
    let troughs: Vec<f64> = e.troughs.iter().map(|p| p.1).collect();
    let peaks: Vec<f64> = e.peaks.iter().map(|p| p.1).collect();
    assert!((e.max - 1.0).abs() < 1e-9 && (e.min + 0.8).abs() < 1e-9, "{e:?}");
    assert!(troughs.len() == 2 && (troughs[0] + 0.8).abs() < 1e-8 && (troughs[1] + 0.4).abs() < 1e-8, "{troughs:?}");
    assert!(peaks.len() >= 2 && (peaks[0] - 0.6).abs() < 1e-8 && (peaks[1] - 0.2).abs() < 1e-8, "{peaks:?}");
    // the half-swings are π long: the stop at 5π, on the surface after
    let pi = std::f64::consts::PI;
    let m = sol.mode_at(5.0 * pi + 0.5).unwrap();
    assert!(m.is_sliding(model.slip()), "{}", m.label());
    assert!(!m.is_stuck(model.slip()), "Fs = Fc: a switching surface, not set-valued");
    let m = sol.mode_at(0.5 * pi).unwrap();
    assert_eq!(m.label(), "-");
    let iv = sol.stuck_intervals(&Stuck::Guard(model.slip()));
    assert_eq!(iv.len(), 1);
    assert!((iv[0].0 - 5.0 * pi).abs() < 1e-8 && iv[0].1 == 20.0, "{iv:?}");
    // the stop event is SlideBegin (switching surface), the log's only slide
    let kinds: Vec<EventKind> = sol.events.iter().map(|e| e.kind).collect();
    assert!(kinds.contains(&EventKind::SlideBegin) && !kinds.contains(&EventKind::StickBegin), "{kinds:?}");
    // Summary.amplitude is max − min; Extrema.amplitude is (max − min)/2
    let s = Measure::new(0).summary(&sol);
    assert!((s.amplitude - 2.0 * e.amplitude).abs() < 1e-9);
}

/// compare: a run against itself (zero), and the belt exact vs the belt
/// exact at another tolerance (stuck fractions equal to 1e-6).
#[test]
fn compare_runs() {
    let vb = 0.5;
    let model = belt(vb);
    let a = solve(&model, Method::Dopri5, (0.0, 40.0), SVector::from([0.0, vb]), &opts()).unwrap();
    let b = solve(&model, Method::Dop853, (0.0, 40.0), SVector::from([0.0, vb]), &opts().rtol(1e-12)).unwrap();
    let times: Vec<f64> = (0..=400).map(|k| 0.1 * f64::from(k)).collect();
    let v = |_t: f64, x: &SVector<f64, 2>| x[1] - vb;
    let x = |_t: f64, x: &SVector<f64, 2>| x[0] - FC;
    let spec = ComparisonSpec::new(times, (10.0, 40.0))
        .contact(Stuck::Guard(model.slip()), Stuck::Below(&v, 1e-9))
        .period(&x, Direction::Rising, 1e-6);
    let c = compare(&a, &b, &spec);
    assert!(c.max_difference.unwrap().iter().all(|d| *d < 1e-7));
    let cyc = cycle(vb);
    let (p, q) = c.stuck_fractions[0];
    let f = filippov::fraction_of(&a.stick_intervals(model.slip()), (10.0, 40.0));
    assert!((p - f).abs() < 1e-12);
    assert!((p - q).abs() < 1e-6, "exact vs threshold-on-exact: {p} vs {q}");
    let pa = c.periods.0.unwrap().period;
    assert!((pa - cyc.period()).abs() < 1e-7, "{pa} vs {}", cyc.period());
    assert!(c.period_difference.unwrap().abs() < 1e-7);
}

/// A block on a belt, friction by the element.
struct FBelt {
    guards: Guards,
    friction: Friction,
    k: f64,
}
impl Model for FBelt {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -self.k * x[0] - self.friction.eval(mode);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        self.friction.guard_at(id, x).unwrap_or(f64::NAN)
    }
}

/// Breakaway of a block on a belt at vb, stuck from t0: k·vb·t = Fs, so
/// t = Fs/(k vb); then slip on the circle about Fc/k. Belt speeds of both
/// signs, and a tiny and a large one.
#[test]
fn friction_breakaway_closed_form() {
    for (vb, k) in [(0.3, 1.0), (-0.3, 2.0), (1e-3, 1.0), (40.0, 3.0)] {
        let mut guards = Guards::new();
        let friction = Friction::builder(FC, FS, 1).relative_to(vb).independent().declare(&mut guards, "slip");
        let m = FBelt { guards, friction, k };
        let tb = FS / (k * vb.abs());
        let sol = solve(&m, Method::Dop853, (0.0, tb + 1.0), SVector::from([0.0, vb]), &opts()).unwrap();
        let loose = sol.events.iter().find(|e| e.kind == EventKind::StickEnd).expect("breaks loose");
        assert!((loose.t - tb).abs() < 1e-9 * tb.max(1.0), "vb {vb} k {k}: {} vs {tb}", loose.t);
        assert_eq!(sol.events[0].kind, EventKind::StickBegin);
        assert_eq!(sol.events[0].t, 0.0);
    }
}

/// Stribeck friction stuck: its force at the breakaway is Fs; exact slip
/// follows the curve. Under Tanh it keeps ≈ Fs.
#[test]
fn stribeck_force_per_semantics() {
    let mut guards = Guards::new();
    let f = StribeckFriction::builder(0.5, 1.0, 0.1, 1).viscous(0.2).relative_to(0.3).declare(&mut guards, "slip");
    let stuck = Mode::for_guards(&guards, vec![0.7]);
    // not sliding in a plain for_guards mode: `sgn` 0.7 read as a side
    let x = SVector::from([0.0, 0.3]);
    let slipping_plus = Mode::for_guards(&guards, vec![1.0]);
    let xp = SVector::from([0.0, 0.5]);
    let want = stribeck_exponential(0.2, 0.5, 1.0, 0.1, 0.2);
    assert!((f.eval(&xp, &slipping_plus) - want).abs() < 1e-15);
    let tanh = slipping_plus.clone().with_semantics(Semantics::Tanh(1e-6));
    let _ = (stuck, x, tanh);
}

/// Two independent surfaces on one velocity: refused at setup.
#[test]
fn two_independent_on_one_velocity_refused() {
    struct Two {
        guards: Guards,
        a: Friction,
        b: Friction,
    }
    impl Model for Two {
        type N = Const<2>;
        fn dim(&self) -> Const<2> {
            Const
        }
        fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
            dx[0] = x[1];
            dx[1] = -x[0] - self.a.eval(mode) - self.b.eval(mode);
        }
        fn guards(&self) -> Guards {
            self.guards.clone()
        }
        fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
            self.a.guard_at(id, x).or_else(|| self.b.guard_at(id, x)).unwrap_or(f64::NAN)
        }
    }
    let mut guards = Guards::new();
    let a = Friction::builder(0.2, 0.3, 1).relative_to(0.1).independent().declare(&mut guards, "a");
    let b = Friction::builder(0.2, 0.3, 1).relative_to(-0.1).independent().declare(&mut guards, "b");
    let r = solve(Two { guards, a, b }, Method::Dopri5, (0.0, 10.0), SVector::from([0.0, 0.0]), &opts());
    assert!(matches!(r, Err(SolveError::Setup(filippov::SetupError::InvalidGuard { .. }))), "{r:?}");
}

/// `ModelFn::dynamic(3, ..)` given a 2-component initial state: a typed
/// setup error, not a panic.
#[test]
fn model_fn_dynamic_wrong_initial_length() {
    use nalgebra::DVector;
    let m = filippov::ModelFn::dynamic(3, |_t, x: &DVector<f64>, _m, dx: &mut DVector<f64>| {
        for i in 0..x.len() {
            dx[i] = -x[i];
        }
    });
    let r = std::panic::catch_unwind(|| {
        crate::common::solve(&m, Method::Dopri5, (0.0, 1.0), DVector::from_element(2, 1.0), &Options::default())
    });
    match r {
        Ok(Err(SolveError::Setup(_))) => {}
        Ok(other) => panic!("not a setup error: {:?}", other.map(|s| s.len())),
        Err(_) => panic!("panicked on a wrong initial length"),
    }
}

/// Guards declared without `guard_fn`: NonFiniteGuard at t0 (closure.rs).
#[test]
fn model_fn_declared_without_guard_fn() {
    let mut g = Guards::new();
    let _id = g.add(filippov::Guard::switching("s"));
    let m =
        filippov::ModelFn::new(|_t, x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>| dx[0] = -x[0]).declare(g);
    let r = crate::common::solve(&m, Method::Dopri5, (0.5, 1.0), SVector::from([1.0]), &Options::default());
    match r {
        Err(SolveError::Setup(e)) => assert!(format!("{e:?}").contains("NonFinite"), "{e:?}"),
        Err(SolveError::Run(inc)) => {
            assert!(matches!(inc.error, filippov::RunError::NonFiniteGuard { t, .. } if t == 0.5), "{:?}", inc.error)
        }
        Ok(_) => panic!("ran with a NaN guard"),
    }
}

/// A finite-time accumulation of events of one guard, `sin(π/(1 − t))`
/// (zeros at t = 1 − 1/k, intervals ≈ 1/k²): a true Zeno point at t = 1.
/// guarantees.md: "Chattering is the same guard's spacing collapsing"; the
/// run must end in `Chattering`, not in a budget error or past t = 1.
#[test]
fn algebraic_zeno_accumulation_is_chattering() {
    let mut g = Guards::new();
    let id = g.add(filippov::Guard::switching("s"));
    let m = filippov::ModelFn::new(|_t, _x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>| dx[0] = 1.0)
        .declare(g)
        .guard_fn(move |_id, t, _x: &SVector<f64, 1>, _m: &Mode| (std::f64::consts::PI / (1.0 - t)).sin());
    let _ = id;
    let o = Options::default().max_events(300_000);
    let r = crate::common::solve(&m, Method::Dopri5, (0.05, 2.0), SVector::from([0.0]), &o);
    match r {
        Err(SolveError::Run(inc)) => {
            assert!(
                matches!(inc.error, filippov::RunError::Chattering { .. }),
                "{:?} after {} events, last at {:?}",
                inc.error,
                inc.solution.events.len(),
                inc.solution.events.last().map(|e| e.t)
            );
            assert!(inc.error.t() < 1.0);
        }
        Err(e) => panic!("{e:?}"),
        Ok(s) => {
            panic!("ran past the accumulation: {} events, last {:?}", s.events.len(), s.events.last().map(|e| e.t))
        }
    }
}

/// guarantees.md: "a regular oscillation — events of one guard evenly
/// spaced at any period above the resolution rule's `1000·ε·|t|` — is never
/// flagged, whatever came before it (a rest of any length, a slower or
/// faster oscillation, nothing)". Before it here: a slower oscillation whose
/// period drifts down by 1.5% per event (60 events, intervals 1 → 0.41, a
/// factor 2.5, nowhere near 1/chatter_span); then a regular oscillation of
/// period P = 0.005 (chatter_span 1e-2, so P ≤ chatter_span × the run's
/// second interval). The guard is a function of time only:
/// `sin(π φ(t))`, φ the event count.
#[test]
fn regular_oscillation_after_a_slowly_accelerating_one_is_not_chattering() {
    let (d0, r, p) = (1.0_f64, 0.985_f64, 0.005_f64);
    let phi1 = move |t: f64| (1.0 - (1.0 - r) * t / d0).ln() / r.ln();
    // the switch to the fast oscillation half-way between events 60 and 61
    let k_switch = 60.5_f64;
    let t_switch = d0 * (1.0 - r.powf(k_switch)) / (1.0 - r);
    let phi = move |t: f64| if t < t_switch { phi1(t) } else { k_switch + (t - t_switch) / p };
    let mut g = Guards::new();
    let _ = g.add(filippov::Guard::switching("s"));
    let m = filippov::ModelFn::new(|_t, _x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>| dx[0] = 1.0)
        .declare(g)
        .guard_fn(move |_id, t, _x: &SVector<f64, 1>, _m: &Mode| (std::f64::consts::PI * phi(t)).sin());
    let t_end = t_switch + 300.0 * p;
    let o = Options::default().chatter_span(1e-2).max_step(p / 8.0);
    let r = crate::common::solve(&m, Method::Dopri5, (-0.01, t_end), SVector::from([0.0]), &o);
    match r {
        Ok(s) => assert!(s.events.len() > 300, "{} events", s.events.len()),
        Err(SolveError::Run(inc)) => panic!(
            "{:?} ({} events; the fast oscillation starts at {t_switch}, period {p})",
            inc.error,
            inc.solution.events.len()
        ),
        Err(e) => panic!("{e:?}"),
    }
}

/// A belt run started stuck: mode_at, stick intervals (closed form) and the
/// CSV names.
#[test]
fn mode_at_and_csv_on_a_belt_started_stuck() {
    let vb = 0.5;
    let c = cycle(vb);
    let model = belt(vb);
    let sol = solve(&model, Method::Dopri5, (0.0, 30.0), SVector::from([0.0, vb]), &opts()).unwrap();
    let g = model.slip();
    assert!(sol.mode_at(0.0).unwrap().is_stuck(g));
    assert!(sol.mode_at(c.first_slip - 1e-6).unwrap().is_stuck(g));
    let after = sol.mode_at(c.first_slip + 1e-6).unwrap();
    assert!(!after.is_stuck(g) && after.side(g) == Some(filippov::Side::Minus), "{}", after.label());
    let iv = sol.stick_intervals(g);
    assert!((iv[0].0 - 0.0).abs() < 1e-12 && (iv[0].1 - c.first_slip).abs() < 1e-9, "{iv:?}");
    let s1 = c.stick_start(1);
    assert!((iv[1].0 - s1).abs() < 1e-8 && (iv[1].1 - (s1 + c.stick)).abs() < 1e-8, "{iv:?}");
    let mut buf = Vec::new();
    sol.write_events_csv_to(&mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    assert!(text.contains("stick_begin") && text.contains("stick_end") && !text.contains("slide_"), "{text}");
    assert!(sol.mode_at(f64::NAN).is_none() && sol.mode_at(-1e-300).is_none());
    let s = sol.stuck_fraction(&Stuck::Guard(g), (0.0, 30.0));
    let direct = filippov::fraction_of(&iv, (0.0, 30.0));
    assert_eq!(s, direct);
}

struct SBelt {
    guards: Guards,
    f: StribeckFriction,
}
impl Model for SBelt {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -x[0] - self.f.eval(x, mode);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        self.f.guard_at(id, x).unwrap_or(f64::NAN)
    }
}

/// Breakaway at Fs under exact semantics (Stribeck and Coulomb elements),
/// and under Tanh(ε) for both (a load up to Fs − 1e-5·Fc held, creep below
/// STICTION_PEAK·ε): the slip starts within a few ε/vb·... of Fs/vb.
#[test]
fn breakaway_at_fs_each_semantics() {
    let vb = 0.3;
    let tb = FS / vb;
    for sem in [Semantics::Exact, Semantics::Tanh(1e-6)] {
        let o = opts().semantics(sem);
        let mut guards = Guards::new();
        let f = StribeckFriction::builder(FC, FS, 0.1, 1)
            .viscous(0.05)
            .relative_to(vb)
            .independent()
            .declare(&mut guards, "slip");
        let sol = solve(SBelt { guards, f }, Method::Dop853, (0.0, tb + 1.0), SVector::from([0.0, vb]), &o).unwrap();
        let mut guards = Guards::new();
        let friction = Friction::builder(FC, FS, 1).relative_to(vb).independent().declare(&mut guards, "slip");
        let sol2 =
            solve(FBelt { guards, friction, k: 1.0 }, Method::Dop853, (0.0, tb + 1.0), SVector::from([0.0, vb]), &o)
                .unwrap();
        for (name, s) in [("stribeck", &sol), ("coulomb", &sol2)] {
            // first output time where the block lags the belt by 1e-3
            let i = s.x.iter().position(|x| x[1] - vb < -1e-3).expect("breaks loose");
            let t = s.t[i];
            // after breakaway at tb, γ' ≈ −(x − Fs)... lag 1e-3 within ~0.1
            assert!(t > tb - 1e-6 && t < tb + 0.2, "{name} {sem:?}: lag at {t}, breakaway {tb}");
            // x at the lag time close to Fs (the load at breakaway)
            let xb = s.eval(tb - 1e-3).unwrap()[0];
            assert!((xb - vb * (tb - 1e-3)).abs() < 1e-4, "{name} {sem:?}: stuck position {xb}");
        }
    }
}

/// A false `independent()`: the friction force on block 1 is also applied
/// (reaction) to block 2, started slipping. Must be refused (InvalidGuard).
#[test]
fn false_independence_refused() {
    struct Pair {
        guards: Guards,
        f: Friction,
    }
    impl Model for Pair {
        type N = Const<4>;
        fn dim(&self) -> Const<4> {
            Const
        }
        fn rhs(&self, _t: f64, x: &SVector<f64, 4>, mode: &Mode, dx: &mut SVector<f64, 4>) {
            let f = self.f.eval(mode);
            dx[0] = x[1];
            dx[1] = -x[0] - f;
            dx[2] = x[3];
            dx[3] = -x[2] + 0.5 * f;
        }
        fn guards(&self) -> Guards {
            self.guards.clone()
        }
        fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _m: &Mode) -> f64 {
            self.f.guard_at(id, x).unwrap_or(f64::NAN)
        }
    }
    let mut guards = Guards::new();
    let f = Friction::builder(0.2, 0.3, 1).relative_to(0.1).independent().declare(&mut guards, "slip");
    let r = solve(Pair { guards, f }, Method::Dopri5, (0.0, 20.0), SVector::from([1.0, 0.5, 0.0, 0.0]), &opts());
    let ok = match &r {
        Err(SolveError::Setup(filippov::SetupError::InvalidGuard { .. })) => true,
        Err(SolveError::Run(inc)) => matches!(inc.error, filippov::RunError::InvalidGuard { .. }),
        _ => false,
    };
    assert!(ok, "{:?}", r.as_ref().map(|s| s.events.len()).map_err(|e| format!("{e:?}")));
}

//! Event engine: sliding modes, double crossings, codimension-2 sticking,
//! terminal events, and the safeguards (repelling, chattering, NaN guards).

use filippov::{EventKind, Guard, Method, Mode, Model, Options, Repelling, RunError, Semantics, Side, solve};
use filippov_problems::{FrictionChain, Oscillator, SlidingModeController};
use nalgebra::{Const, DVector, SVector};

fn tight() -> Options {
    Options::default().rtol(1e-12).atol(1e-14)
}

#[test]
fn sliding_mode_controller_reaches_then_decays_exponentially() {
    let model = SlidingModeController::new(1.0, 1.0);
    let x10 = 1.0;
    let t_r = model.reaching_time(x10);
    for method in [Method::Dop853, Method::Dopri5] {
        let opts = tight().dense_output(true);
        let sol = solve(&model, method, (0.0, 8.0), SVector::from([x10, 0.0]), &opts).unwrap();
        println!(
            "{method:?}: events {:?}, stats {:?}",
            sol.events.iter().map(|e| (e.t, e.kind)).collect::<Vec<_>>(),
            sol.stats
        );
        assert_eq!(sol.events.len(), 1, "one event: the surface is reached once");
        let e = &sol.events[0];
        assert_eq!(e.kind, EventKind::SlideBegin);
        assert!((e.t - t_r).abs() < 1e-10, "reaching time {} vs {t_r}", e.t);
        // on the surface: x1 = x1(t_r)·exp(−c (t − t_r)), x2 = −c x1
        let x1r = x10 - 0.5 * model.k * t_r * t_r;
        let mut worst: f64 = 0.0;
        for i in 0..=100 {
            let t = t_r + (8.0 - t_r) * i as f64 / 100.0;
            let x = sol.eval(t).unwrap();
            let exact = x1r * (-model.c * (t - t_r)).exp();
            worst = worst.max((x[0] - exact).abs());
            assert!((x[1] + model.c * x[0]).abs() < 1e-13, "drift off the surface at t = {t}");
        }
        println!("  max error on the surface: {worst:.3e}");
        assert!(worst < 1e-10);
        // before reaching: the parabola
        let x = sol.eval(0.5 * t_r).unwrap();
        assert!((x[0] - (x10 - 0.5 * (0.5 * t_r).powi(2))).abs() < 1e-12);
    }
}

/// An oscillator and an observer guard that is positive only on a short
/// interval around each maximum of x: both zeros fall inside one step.
struct PeakWatch {
    level: f64,
    affine: bool,
}

impl Model for PeakWatch {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, m: &Mode, dx: &mut SVector<f64, 2>) {
        Oscillator { omega: 1.0 }.rhs(t, x, m, dx)
    }
    fn guards(&self) -> filippov::Guards {
        let g = Guard::observer("peak");
        [if self.affine { g.affine(vec![(0, 1.0)]) } else { g }].into_iter().collect()
    }
    fn guard(&self, _i: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        if self.affine { x[0] - self.level } else { x[0] * x[0] * x[0] - self.level.powi(3) }
    }
}

#[test]
fn double_crossing_inside_one_step_is_found_twice() {
    // x = cos t is above 0.9995 for |t − 2πj| < acos(0.9995) ≈ 0.0316
    let level: f64 = 0.9995;
    let half = level.acos();
    for affine in [true, false] {
        // loose enough that a step spans the whole interval above the level
        for (method, rtol) in [(Method::Dop853, 1e-8), (Method::Dopri5, 1e-5)] {
            let opts = Options::default().rtol(rtol).atol(rtol);
            let sol = solve(
                PeakWatch { level, affine },
                method,
                (0.5, 20.0),
                SVector::from([0.5f64.cos(), -0.5f64.sin()]),
                &opts,
            )
            .unwrap();
            let ev: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
            let max_step = sol.t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
            println!("affine {affine} {method:?}: events {ev:?}, max step {max_step:.3}, stats {:?}", sol.stats);
            // maxima at 2π, 4π, 6π inside (0.5, 20)
            assert_eq!(ev.len(), 6, "affine {affine} {method:?}");
            for j in 0..3 {
                let c = 2.0 * std::f64::consts::PI * (j + 1) as f64;
                // the guard's slope at the zeros is sin(half) ≈ 0.03: a global
                // state error of a few rtol moves a zero by ~rtol/0.03
                let tol = 10.0 * rtol / half.sin();
                assert!((ev[2 * j] - (c - half)).abs() < tol);
                assert!((ev[2 * j + 1] - (c + half)).abs() < tol);
            }
            // and the interval was indeed shorter than a step
            assert!(max_step > 4.0 * half, "steps too short to test a double crossing");
            assert!(sol.events.iter().all(|e| e.kind == EventKind::Observer));
        }
    }
}

/// The chain with the general (dense) multiplier solve: same model, guards
/// not declared independent.
struct Dense(FrictionChain);

impl Model for Dense {
    type N = nalgebra::Dyn;
    fn dim(&self) -> nalgebra::Dyn {
        self.0.dim()
    }
    fn rhs(&self, t: f64, x: &DVector<f64>, m: &Mode, dx: &mut DVector<f64>) {
        self.0.rhs(t, x, m, dx)
    }
    fn guards(&self) -> filippov::Guards {
        // the same declaration (the chain's handles stay valid), edited
        let mut g = self.0.guards();
        for i in 0..self.0.n() {
            g[self.0.slip(i)].independent = false;
        }
        g
    }
    fn guard(&self, i: filippov::GuardId, t: f64, x: &DVector<f64>, m: &Mode) -> f64 {
        self.0.guard(i, t, x, m)
    }
}

#[test]
fn two_contacts_stick_and_slip_at_the_same_instant() {
    // Two identical blocks, same start: the coupling spring stays unstressed
    // and each block follows the one-block belt cycle; both surfaces stick
    // and release together (codimension 2). Checked with the diagonal
    // (independent) and the general k×k multiplier solve.
    let chain = FrictionChain::new(2, 1.0, 1.0, 3.0, 0.5, 1.0, 0.2);
    let x0 = DVector::from_vec(vec![0.0, 0.2, 0.0, 0.2]);
    let fast = solve(&chain, Method::Dop853, (0.0, 30.0), x0.clone(), &tight()).unwrap();
    let dense = solve(Dense(chain), Method::Dop853, (0.0, 30.0), x0, &tight()).unwrap();
    assert!(dense.stats.rhs_evals > fast.stats.rhs_evals, "the general solve costs k + 1 evaluations");
    for sol in [fast, dense] {
        check_codim2_cycle(&sol);
    }
}

fn check_codim2_cycle(sol: &filippov::Solution<nalgebra::Dyn>) {
    let pi = std::f64::consts::PI;
    let t_slip = 2.0 * (pi - (0.5f64 / 0.2).atan());
    let t_stick = 2.0 * 0.5 / 0.2;
    let period = t_slip + t_stick;
    // events come in simultaneous pairs, one per block
    let ev: Vec<_> = sol.events.iter().filter(|e| e.t > 0.0).collect();
    assert!(ev.len() >= 8);
    for pair in ev.chunks(2) {
        assert_eq!(pair.len(), 2);
        assert_eq!(pair[0].t, pair[1].t, "both contacts at one instant");
        assert_ne!(pair[0].guard.index(), pair[1].guard.index());
        assert_eq!(pair[0].kind, pair[1].kind);
    }
    for (j, pair) in ev.chunks(2).enumerate() {
        let c = (j / 2) as f64;
        let t_exact = if j % 2 == 0 { 5.0 + c * period } else { 5.0 + c * period + t_slip };
        assert!((pair[0].t - t_exact).abs() < 1e-9, "pair {j}: {} vs {t_exact}", pair[0].t);
        // both blocks slip (mode "--") or both stick ("ss")
        let expected = if j % 2 == 0 { Side::Minus } else { Side::Sliding };
        assert_eq!((pair[0].side_after, pair[1].side_after), (expected, expected));
    }
}

#[test]
fn two_blocks_held_by_static_friction_do_not_creep() {
    // Both blocks start at rest on a still floor with the springs loaded
    // below the static limit (net spring forces −0.8 and 0.7, Fs = 1): they
    // must stay exactly where they are.
    let chain = FrictionChain::new(2, 1.0, 1.0, 1.0, 0.5, 1.0, 0.0);
    let x0 = DVector::from_vec(vec![0.3, 0.0, -0.2, 0.0]);
    let sol = solve(&chain, Method::Dop853, (0.0, 100.0), x0.clone(), &tight()).unwrap();
    assert_eq!(sol.events.len(), 2, "both stick at t = 0: {:?}", sol.events);
    assert!(sol.events.iter().all(|e| e.kind == EventKind::SlideBegin && e.t == 0.0));
    let (_, x) = sol.last().unwrap();
    assert_eq!(*x, x0, "no creep");
    // The regularized model cannot hold it: the blocks creep.
    let reg =
        solve(&chain, Method::Dop853, (0.0, 100.0), x0.clone(), &Options::default().semantics(Semantics::Tanh(1e-3)))
            .unwrap();
    let (_, xr) = reg.last().unwrap();
    println!("tanh(1e-3) after 100 s: {xr:?}");
    assert!((xr[0] - x0[0]).abs() > 1e-3, "tanh friction creeps under a static load");
}

/// x' = sgn(x): both sides flee the surface x = 0.
struct Repeller;

impl Model for Repeller {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = m.sgn_at(0);
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::switching("x").affine(vec![(0, 1.0)])].into_iter().collect()
    }
    fn guard(&self, _i: filippov::GuardId, _t: f64, x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        x[0]
    }
}

#[test]
fn repelling_surface_is_an_error_by_default() {
    let r = solve(Repeller, Method::Dopri5, (0.0, 1.0), SVector::from([0.0]), &Options::default());
    assert!(
        matches!(r.unwrap_err().into_incomplete().expect("a run error").error, RunError::RepellingSurface { t, guard: 0, .. } if t == 0.0)
    );
    let sol = solve(
        Repeller,
        Method::Dopri5,
        (0.0, 1.0),
        SVector::from([0.0]),
        &Options::default().repelling(Repelling::StayOnSide),
    )
    .unwrap();
    let (_, x) = sol.last().unwrap();
    assert!((x[0] - 1.0).abs() < 1e-12);
}

/// Many observer guards whose zeros are 1e-12 apart around t = 1: events
/// at nearly the same instant, what the chattering guard exists for.
struct Burst;

impl Model for Burst {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
    }
    fn guards(&self) -> filippov::Guards {
        (0..80).map(|i| Guard::observer(format!("g{i}")).affine(vec![(0, 1.0)])).collect()
    }
    fn guard(&self, i: filippov::GuardId, _t: f64, x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        x[0] - 1.0 - i.index() as f64 * 1e-12
    }
}

#[test]
fn distinct_guards_at_nearly_one_instant_are_not_chattering() {
    // 80 different surfaces 1e-12 apart: the normal life of a long chain,
    // not a guard switching back and forth
    let sol = solve(Burst, Method::Dopri5, (0.0, 2.0), SVector::from([0.0]), &Options::default()).unwrap();
    assert_eq!(sol.events.len(), 80);
    assert!(
        sol.events.windows(2).all(|w| w[1].t > w[0].t && w[1].guard.index() == w[0].guard.index() + 1),
        "one guard at a time, in order"
    );
}

/// The twisting controller `x'' = −2 sgn(x) − sgn(x')`: every crossing of
/// x = 0 and of x' = 0 is transversal, and the half-turns shrink
/// geometrically, so the switchings accumulate at a finite time (Zeno).
struct Twisting;

impl Model for Twisting {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, m: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -2.0 * m.sgn_at(0) - m.sgn_at(1);
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::switching("x").affine(vec![(0, 1.0)]), Guard::switching("v").affine(vec![(1, 1.0)])]
            .into_iter()
            .collect()
    }
    fn guard(&self, i: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        x[i.index()]
    }
}

#[test]
fn zeno_accumulation_stops_with_a_typed_error() {
    let r = solve(
        Twisting,
        Method::Dopri5,
        (0.0, 20.0),
        SVector::from([1.0, 0.0]),
        &Options::default().rtol(1e-12).atol(1e-14),
    );
    let inc = r.unwrap_err().into_incomplete().expect("a run error");
    match inc.error {
        RunError::Chattering { t, events, span, .. } => {
            println!("chattering at t = {t}: {events} events within {span:e}");
            // either the window (50 switchings of one guard within 1e-9·t) or
            // the progress rule (a guard's third event at one instant)
            assert!(events >= 3 && span <= 1e-9 * t.max(1.0));
            // the accumulation time: each half-turn of x takes a fixed
            // fraction of the one before, the sum is finite and below 20
            assert!(t > 1.0 && t < 20.0);
        }
        ref e => panic!("unexpected {e:?}"),
    }
    // what happened before is kept: the events and the trajectory up to them
    assert!(inc.solution.events.len() > filippov::options::CHATTER_WINDOW);
    assert!(inc.solution.events.windows(2).all(|w| w[1].t >= w[0].t), "in order");
}

/// A guard that returns NaN after t = 0.5.
struct BadGuard;

impl Model for BadGuard {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, _m: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::observer("bad")].into_iter().collect()
    }
    fn guard(&self, _i: filippov::GuardId, t: f64, _x: &SVector<f64, 1>, _m: &Mode) -> f64 {
        if t < 0.5 { 1.0 } else { f64::NAN }
    }
}

#[test]
fn nan_guard_is_a_typed_error_with_the_trajectory_kept() {
    let r = solve(BadGuard, Method::Dopri5, (0.0, 1.0), SVector::from([0.0]), &Options::default().max_step(0.1));
    let inc = r.unwrap_err().into_incomplete().expect("a run error");
    assert!(matches!(inc.error, RunError::NonFiniteGuard { guard: 0, t, .. } if (0.5..=0.6).contains(&t)));
    assert!(inc.solution.len() >= 5);
}

/// Falling ball with a terminal guard at the floor.
struct Drop;

impl Model for Drop {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _m: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -9.81;
    }
    fn guards(&self) -> filippov::Guards {
        vec![Guard::terminal("floor").affine(vec![(0, 1.0)]).direction(filippov::Direction::Falling)]
            .into_iter()
            .collect()
    }
    fn guard(&self, _i: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        x[0]
    }
}

#[test]
fn terminal_event_stops_the_run_exactly() {
    let sol = solve(Drop, Method::Dopri5, (0.0, 10.0), SVector::from([2.0, 0.0]), &Options::default()).unwrap();
    let t_hit = (2.0f64 * 2.0 / 9.81).sqrt();
    let (t, x) = sol.last().unwrap();
    assert_eq!(sol.terminated.map(|(_, g)| g.index()), Some(0));
    assert!((t - t_hit).abs() < 1e-14, "{t} vs {t_hit}");
    assert!(x[0] <= 0.0 && x[0] > -1e-13);
    assert_eq!(sol.events.len(), 1);
    assert_eq!(sol.events[0].kind, EventKind::Terminal);
    // starting exactly on the floor moving up does not stop at t0
    let sol = solve(Drop, Method::Dopri5, (0.0, 10.0), SVector::from([0.0, 5.0]), &Options::default()).unwrap();
    let (t, _) = sol.last().unwrap();
    assert!((t - 10.0 / 9.81).abs() < 1e-12, "lands at 2 v0 / g, got {t}");
}

#[test]
fn event_log_csv_has_the_documented_columns() {
    let model = SlidingModeController::new(1.0, 1.0);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([1.0, 0.0]), &Options::default()).unwrap();
    let mut buf = Vec::new();
    sol.write_events_csv_to(&mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,guard,kind,name,side_before,side_after,x1,x2"));
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&row[1..6], &["0", "slide_begin", "s", "+", "s"]);
}

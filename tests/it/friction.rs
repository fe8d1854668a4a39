//! Coulomb friction against closed-form references (derivations in
//! docs/exact-references.md): free oscillators stopping by the kinetic and
//! static rules, stick-slip on a belt, time-dependent loads, many contacts
//! sticking at once. Tolerances: at rtol 1e-12 every phase is a linear ODE
//! integrated to ~1e-12 relative; event times, located on the dense output
//! to 4 ulp, must be within 1e-10 of exact.

use std::f64::consts::PI;

use crate::common::{solve, solve_stiff};
use filippov::{EventKind, Method, Options, Semantics, SolveError};
use filippov_problems::{CoulombOscillator, FrictionChain};
use nalgebra::{DVector, SVector};

use crate::common::*;

/// Free Coulomb oscillator from rest: half-cycles of π/ω, amplitude loss
/// 2Fc/k per half-cycle, stop at the first turning point with |k x| ≤ Fs.
fn free_oscillator(fs: f64, expected_half_cycles: usize, method: Method) {
    let model = CoulombOscillator::new(2.0, 8.0, 0.0, 0.4, fs, 0.0);
    let omega = (model.k / model.m).sqrt();
    let x0 = 0.525;
    let sol = solve_stiff(&model, method, (0.0, 40.0), SVector::from([x0, 0.0]), &tight()).unwrap();
    let ev = &sol.events;
    println!("{method:?} Fs={fs}: {} events, stats {:?}", ev.len(), sol.stats);
    for e in ev {
        println!("  t={:.15} {:?} x={:?} {}->{}", e.t, e.kind, e.x, e.side_before, e.side_after);
    }
    assert_eq!(ev.len(), expected_half_cycles, "one event per half-cycle");
    let drop = 2.0 * model.fc / model.k;
    for (n, e) in ev.iter().enumerate() {
        let n1 = (n + 1) as f64;
        let t_exact = n1 * PI / omega;
        let x_exact = (-1f64).powi(n as i32 + 1) * (x0 - n1 * drop);
        assert!((e.t - t_exact).abs() < 1e-10, "half-cycle {n}: t = {} vs {t_exact}", e.t);
        assert!((e.x[0] - x_exact).abs() < 1e-10, "half-cycle {n}: x = {} vs {x_exact}", e.x[0]);
        assert!(e.x[1].abs() < 1e-14);
        let last = n + 1 == expected_half_cycles;
        assert_eq!(e.kind, if last { EventKind::SlideBegin } else { EventKind::Cross });
    }
    // at rest for good: exactly the stop position, zero velocity
    let (t, x) = sol.last().unwrap();
    assert_eq!(t, 40.0);
    let stop = ev.last().unwrap().x[0];
    assert!((x[0] - stop).abs() < 1e-15 && x[1] == 0.0, "drift while stuck: {x:?}");
}

#[test]
fn free_coulomb_oscillator_stops_by_the_kinetic_rule() {
    // x0 = 0.525: turning points 0.425, 0.325, 0.225, 0.125, 0.025: the last
    // one is the first with |k x| ≤ Fs = Fc = 0.4 → stop after 5 half-cycles.
    free_oscillator(0.4, 5, Method::Dop853);
    free_oscillator(0.4, 5, Method::Dopri5);
    // the stiff method drives the event engine the same way
    free_oscillator(0.4, 5, Method::Ros4);
}

#[test]
fn static_friction_stops_it_earlier() {
    // Fs = 1.2 (k|x| ≤ 1.2 ⇔ |x| ≤ 0.15): stops at 0.125 after 4 half-cycles.
    free_oscillator(1.2, 4, Method::Dop853);
}

/// Block on a belt, kinetic Fc < static Fs: after the first stick phase the
/// motion is a limit cycle of stick (v = vb, x from (2Fc − Fs)/k to Fs/k)
/// and slip (a circular arc about x = Fc/k in the (x, v/ω) plane).
#[test]
fn belt_stick_slip_cycle_has_closed_form_period() {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, 0.2);
    let omega = (model.k / model.m).sqrt();
    let a0 = (model.fs - model.fc) / model.k;
    let t_slip = 2.0 / omega * (PI - (a0 * omega / model.vb).atan());
    let t_stick = 2.0 * (model.fs - model.fc) / (model.k * model.vb);
    let period = t_slip + t_stick;
    // start stuck at x = 0: first exit when k x = Fs, at t = Fs/(k vb) = 5
    let t_first = model.fs / (model.k * model.vb);
    let cycles = 6;
    let t_end = t_first + cycles as f64 * period + 0.5 * t_stick;
    for method in [Method::Dop853, Method::Dopri5] {
        let sol = solve_stiff(&model, method, (0.0, t_end), SVector::from([0.0, model.vb]), &tight()).unwrap();
        let ev = &sol.events;
        println!("{method:?}: period {period:.12}, {} events, {:?}", ev.len(), sol.stats);
        // the start on the surface is logged as a slide_begin at t = 0
        assert_eq!(ev[0].kind, EventKind::SlideBegin);
        assert_eq!(ev[0].t, 0.0);
        let cycle_events = &ev[1..];
        assert_eq!(cycle_events.len(), 2 * cycles + 1, "exactly two events per cycle");
        let mut worst: f64 = 0.0;
        for (j, e) in cycle_events.iter().enumerate() {
            let c = (j / 2) as f64;
            let (t_exact, kind, x_exact) = if j % 2 == 0 {
                (t_first + c * period, EventKind::SlideEnd, model.fs / model.k)
            } else {
                (t_first + c * period + t_slip, EventKind::SlideBegin, (2.0 * model.fc - model.fs) / model.k)
            };
            assert_eq!(e.kind, kind, "event {j}");
            worst = worst.max((e.t - t_exact).abs());
            assert!((e.t - t_exact).abs() < 1e-10, "{method:?} event {j}: t = {} vs {t_exact}", e.t);
            assert!((e.x[0] - x_exact).abs() < 1e-10, "{method:?} event {j}: x = {} vs {x_exact}", e.x[0]);
        }
        println!("  worst event-time error {worst:.3e}");
        // while stuck, the velocity is the belt's to rounding (no drift)
        for (t, x) in sol.t.iter().zip(&sol.x) {
            let stuck =
                cycle_events.windows(2).any(|w| w[0].kind == EventKind::SlideBegin && *t > w[0].t && *t < w[1].t);
            if stuck {
                assert!((x[1] - model.vb).abs() < 1e-15, "drift at t = {t}: v = {}", x[1]);
            }
        }
    }
}

/// A block held by static friction under a slowly growing sinusoidal load
/// `F0 sin ωt`: while stuck nothing moves, so the integrator takes huge
/// steps; the multiplier `λ = F0 sin ωt / Fs` must still be watched along
/// them. It breaks loose exactly at `sin ωt* = Fs/F0`, then slips with
/// `m v' = F0 sin ωt − Fc` until `v` returns to zero at `t1`, the root of
/// `(F0/ω)(cos ωt* − cos ωt) − Fc (t − t*) = 0` (there the load is −1.98,
/// beyond Fs: the block reverses rather than sticks).
struct LoadedBlock {
    f0: f64,
    omega: f64,
    fc: f64,
    fs: f64,
    guards: filippov::Guards,
    slip: filippov::GuardId,
}

impl LoadedBlock {
    fn new(f0: f64, omega: f64, fc: f64, fs: f64) -> Self {
        let mut guards = filippov::Guards::new();
        let slip = guards.add(filippov::Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
        LoadedBlock { f0, omega, fc, fs, guards, slip }
    }
}

impl filippov::Model for LoadedBlock {
    type N = nalgebra::Const<2>;
    fn dim(&self) -> nalgebra::Const<2> {
        nalgebra::Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &filippov::Mode, dx: &mut SVector<f64, 2>) {
        let friction = filippov::elements::coulomb_force(mode, self.slip, self.fc, self.fs);
        dx[0] = x[1];
        dx[1] = self.f0 * (self.omega * t).sin() - friction;
    }
    fn guards(&self) -> filippov::Guards {
        self.guards.clone()
    }
    fn guard(&self, id: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &filippov::Mode) -> f64 {
        if id == self.slip { x[1] } else { f64::NAN }
    }
}

#[test]
fn break_loose_under_a_time_dependent_load() {
    let m = LoadedBlock::new(2.0, 0.1, 0.5, 1.0);
    let t_star = (m.fs / m.f0).asin() / m.omega; // π/6 / 0.1 ≈ 5.236
    // re-stick: Newton on v(t) = (F0/ω)(cos ωt* − cos ωt) − Fc (t − t*)
    let v = |t: f64| m.f0 / m.omega * ((m.omega * t_star).cos() - (m.omega * t).cos()) - m.fc * (t - t_star);
    let dv = |t: f64| m.f0 * (m.omega * t).sin() - m.fc;
    let mut t1 = t_star + 30.0;
    for _ in 0..100 {
        t1 -= v(t1) / dv(t1);
    }
    assert!(t1 > t_star + 1.0 && v(t1).abs() < 1e-12);
    let sol = solve_stiff(&m, Method::Dop853, (0.0, t1 + 1.0), SVector::from([0.0, 0.0]), &tight()).unwrap();
    let ev: Vec<_> = sol.events.iter().map(|e| (e.t, e.kind)).collect();
    println!("{ev:?}, {:?}", sol.stats);
    assert_eq!(ev[0], (0.0, EventKind::SlideBegin));
    assert_eq!(ev[1].1, EventKind::SlideEnd);
    assert!((ev[1].0 - t_star).abs() < 1e-10, "break-loose at {} vs {t_star}", ev[1].0);
    // at t1 the velocity returns to zero; it sticks only if the load is
    // within the static bound there, else it reverses (a crossing)
    let load = m.f0 * (m.omega * t1).sin();
    let expected = if load.abs() <= m.fs { EventKind::SlideBegin } else { EventKind::Cross };
    assert_eq!(ev[2].1, expected, "load at t1 = {load}");
    assert!((ev[2].0 - t1).abs() < 1e-9, "velocity zero at {} vs {t1}", ev[2].0);
}

/// Free Coulomb oscillator with static friction: m = k = 1, Fc = 0.1,
/// Fs = 0.15, x(0) = 1, v(0) = 0 (starts on the slip surface, |kx| > Fs: slips).
/// Each half period π the amplitude drops by 2Fc/k: turning points
/// −0.8 (π), 0.6 (2π), −0.4 (3π), 0.2 (4π, |kx| = 0.2 > Fs: reverses), 0 (5π,
/// |kx| = 0 ≤ Fs: sticks for ever). Events after t0: Cross at π, 2π, 3π, 4π,
/// SlideBegin at 5π; x(20) = 0, v(20) = 0. Times 1e-7, states 1e-8.
fn coulomb_oscillator_stops_at_5pi(method: Method) {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.15, 0.0);
    let sol = ok!(solve_stiff(model, method, (0.0, 20.0), v2(1.0, 0.0), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev: Vec<_> = evs(&sol.events).into_iter().filter(|e| e.0 > 1e-9).collect();
    println!("{method:?}: {:?} x(20) = {:?}", evs(&sol.events), x.as_slice());
    assert_eq!(ev.len(), 5, "{method:?}: {ev:?}");
    for k in 0..4 {
        assert_eq!(ev[k].2, EventKind::Cross, "{method:?}: {ev:?}");
        assert!((ev[k].0 - (k + 1) as f64 * PI).abs() < 1e-7, "{method:?}: {:?}", ev[k]);
    }
    assert_eq!(ev[4].2, EventKind::SlideBegin, "{method:?}: {ev:?}");
    assert!((ev[4].0 - 5.0 * PI).abs() < 1e-6, "{method:?}: {:?}", ev[4]);
    assert!(x[0].abs() < 1e-7 && x[1].abs() < 1e-12, "{method:?}: {:?}", x.as_slice());
}

/// RK4 (fixed step 0.01) on the Coulomb oscillator: the same events as the
/// adaptive methods; RK4 error h⁴ ≈ 1e-8 per unit time: times to 1e-5.
#[test]
fn rk4_coulomb_oscillator_stops_at_5pi() {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.15, 0.0);
    let sol =
        ok!(solve_stiff(model, Method::Rk4, (0.0, 20.0), v2(1.0, 0.0), &Options::default().fixed_step(0.01)), "rk4");
    let (_, x) = sol.last().unwrap();
    let ev: Vec<_> = evs(&sol.events).into_iter().filter(|e| e.0 > 1e-9).collect();
    println!("rk4: {:?} x(20) = {:?}", evs(&sol.events), x.as_slice());
    assert_eq!(ev.len(), 5, "rk4: {ev:?}");
    for k in 0..4 {
        assert_eq!(ev[k].2, EventKind::Cross, "rk4: {ev:?}");
        assert!((ev[k].0 - (k + 1) as f64 * PI).abs() < 1e-5, "rk4: {:?}", ev[k]);
    }
    assert_eq!(ev[4].2, EventKind::SlideBegin);
    assert!(x[0].abs() < 1e-5 && x[1].abs() < 1e-12, "rk4: {:?}", x.as_slice());
}

/// Stick–slip on a belt: m = k = 1, c = 0, Fc = 0.5, Fs = 1, vb = 0.2,
/// x(0) = 0, v(0) = vb (stuck from t0). Stuck until kx = Fs: t1 = Fs/vb = 5.
/// Slip: with y = x − Fc/k, (y, v) turns on a circle from (d, vb), d =
/// (Fs − Fc)/k = 0.5, through angle 2π − 2θ1, θ1 = atan2(d, vb), to (−d, vb)
/// where the `+` side rate d − 2Fc = −0.5 < 0: stick again at
/// x = 2Fc − Fs = 0, for 2(Fs − Fc)/vb = 5. Slip-end times 5, 5 + T_s + 5, …
/// with T_s = 2π − 2θ1 = 3.9026; stick begins at 5 + T_s and 10 + 2T_s.
/// On [0, 20]: x(20) = 0 + vb (20 − (10 + 2 T_s)). Times to 1e-6, x to 1e-6.
fn stick_slip_on_a_belt(method: Method) {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, 0.2);
    let ts = 2.0 * PI - 2.0 * 0.5f64.atan2(0.2);
    let sol = ok!(solve_stiff(model, method, (0.0, 20.0), v2(0.0, 0.2), &opts()), method);
    let (_, x) = sol.last().unwrap();
    let ev: Vec<_> = evs(&sol.events).into_iter().filter(|e| e.0 > 0.0).collect();
    println!("{method:?}: {:?} x(20) = {:?}", evs(&sol.events), x.as_slice());
    let expect = [
        (5.0, EventKind::SlideEnd),
        (5.0 + ts, EventKind::SlideBegin),
        (10.0 + ts, EventKind::SlideEnd),
        (10.0 + 2.0 * ts, EventKind::SlideBegin),
    ];
    assert_eq!(ev.len(), expect.len(), "{method:?}: {ev:?}");
    for (e, (t, k)) in ev.iter().zip(expect) {
        assert_eq!(e.2, k, "{method:?}: {ev:?}");
        assert!((e.0 - t).abs() < 1e-6, "{method:?}: {e:?} vs {t}");
    }
    let xe = 0.2 * (20.0 - (10.0 + 2.0 * ts));
    assert!((x[0] - xe).abs() < 1e-6 && (x[1] - 0.2).abs() < 1e-12, "{method:?}: {:?} vs ({xe}, 0.2)", x.as_slice());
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

/// Issue 8 §3 (false chattering). 60 identical blocks, equal positions 0,
/// velocities v_i = i·1e-12, belt at 0.2, Fc = 0.5, Fs = 1, k = m = 1.
/// Coupling ~ kc·1e-12 is negligible: each block obeys v' = −x + 0.5,
/// v = 0.5 sin t + v_i, reaching the belt speed (stick, attractive since
/// |−x| < Fs) at t_i = asin((0.2 − v_i)/0.5) ≈ 0.4115: 60 SlideBegin events
/// of 60 different guards within 1e-10, not chattering. Stick lasts until
/// x = Fs/k = 1, i.e. until t ≈ 5.2 > 3. Times: v error ~ 10·rtol ⇒ time
/// error / (0.5 cos t) ≲ 1e-9.
fn sixty_contacts_sticking_at_nearly_one_instant_are_not_chattering(method: Method) {
    let chain = FrictionChain::new(60, 1.0, 1.0, 1.0, 0.5, 1.0, 0.2);
    let x0 = DVector::from_iterator(120, (0..60).flat_map(|i| [0.0, i as f64 * 1e-12]));
    {
        let r = solve_stiff(chain, method, (0.0, 3.0), x0.clone(), &opts());
        let sol = match r {
            Ok(s) => s,
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => panic!("{method:?}: {} after {} events", inc.error, inc.solution.events.len()),
        };
        assert_eq!(sol.events.len(), 60, "{method:?}");
        let mut seen = [false; 60];
        for e in &sol.events {
            assert_eq!(e.kind, EventKind::SlideBegin);
            assert!(!seen[e.guard.index()], "{method:?}: guard {} twice", e.guard.index());
            seen[e.guard.index()] = true;
            let ti = ((0.2 - e.guard.index() as f64 * 1e-12) / 0.5).asin();
            assert!((e.t - ti).abs() < 1e-9, "{method:?}: block {} sticks at {} vs {ti}", e.guard.index(), e.t);
        }
    }
}

/// Issue 15 item 3: a block stuck on a belt of speed `vb = 0.1·sin t`
/// (unit mass, Coulomb Fc = 1, no spring), the guard `v − vb` non-affine
/// (no gradient: its rate is a difference quotient). From (P, 0) it is on
/// the surface at t0 and stays stuck (|vb'| ≤ 0.1 < Fc; λ = −0.1·cos t):
/// v(10) = 0.1·sin 10 exactly, whatever the position P the guard never
/// reads. Before the fix the difference step grew with ‖x‖ (P = 1e6 gave
/// v(10) = 0.0025, P = 1e8 −4e-6). Tolerance: the sliding field is exact
/// up to the rate's difference error (≲ 1e-9 relative), integrated at rtol
/// 1e-10 over 10 time units by up to 2.6e4 steps (Ros4): 1e-8 (the
/// errors seen are 1e-10 … 1e-9).
fn stuck_on_a_sinusoidal_belt_ignores_the_unread_position(method: Method) {
    let model = Closure::<2>::new(|_t, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0);
    })
    .with_guards(vec![filippov::Guard::switching("slip")], |_, t, x, _| x[1] - 0.1 * t.sin());
    let exact = 0.1 * 10f64.sin();
    for p in [0.0, 1e6, 1e8, 1e12] {
        let what = format!("{method:?} P = {p:e}");
        let sol = ok!(solve_stiff(&model, method, (0.0, 10.0), v2(p, 0.0), &opts()), what);
        let (_, x) = sol.last().unwrap();
        let ev = evs(&sol.events);
        println!("{what}: {ev:?} v(10) = {} vs {exact}, steps {}", x[1], sol.stats.steps);
        assert_eq!(ev, vec![(0.0, 0, EventKind::SlideBegin)], "{what}");
        assert!((x[1] - exact).abs() < 1e-8, "{what}: v(10) = {} vs {exact}", x[1]);
    }
}

per_method! {
    coulomb_oscillator_stops_at_5pi,
    stick_slip_on_a_belt,
    sixty_contacts_sticking_at_nearly_one_instant_are_not_chattering,
    stuck_on_a_sinusoidal_belt_ignores_the_unread_position,
}

//! Coulomb friction against closed-form references (derivations in
//! docs/exact-references.md): free oscillators stopping by the kinetic and
//! static rules, stick-slip on a belt, time-dependent loads, many contacts
//! sticking at once. Tolerances: at rtol 1e-12 every phase is a linear ODE
//! integrated to ~1e-12 relative; event times, located on the dense output
//! to 4 ulp, must be within 1e-10 of exact.
//!
//! One property search (proptest, the fixed seed and conventions of
//! `properties.rs`): narrow sliding exits of a block under a Gaussian load
//! peak, 64 cases by default; deep:
//! `PROPTEST_CASES=20000 cargo test --release --test it friction::narrow_exit`.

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
        assert_eq!(
            e.kind,
            if !last {
                EventKind::Cross
            } else if fs > model.fc {
                EventKind::StickBegin
            } else {
                EventKind::SlideBegin
            }
        );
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
    // the stiff methods drive the event engine the same way (Rodas5P with
    // its departures read with the field's slope)
    free_oscillator(0.4, 5, Method::Ros4);
    free_oscillator(0.4, 5, Method::Rodas5P);
}

#[test]
fn static_friction_stops_it_earlier() {
    // Fs = 1.2 (k|x| ≤ 1.2 ⇔ |x| ≤ 0.15): stops at 0.125 after 4 half-cycles.
    free_oscillator(1.2, 4, Method::Dop853);
    free_oscillator(1.2, 4, Method::Rodas5P);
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
    // (the stiff methods too: every stick phase ends in a tangential
    // departure, the slip field's rate 0 at the breakaway)
    for method in [Method::Dop853, Method::Dopri5, Method::Ros4, Method::Rodas5P] {
        let sol = solve_stiff(&model, method, (0.0, t_end), SVector::from([0.0, model.vb]), &tight()).unwrap();
        let ev = &sol.events;
        println!("{method:?}: period {period:.12}, {} events, {:?}", ev.len(), sol.stats);
        // the start on the surface is logged as a stick_begin at t = 0
        assert_eq!(ev[0].kind, EventKind::StickBegin);
        assert_eq!(ev[0].t, 0.0);
        let cycle_events = &ev[1..];
        assert_eq!(cycle_events.len(), 2 * cycles + 1, "exactly two events per cycle");
        let mut worst: f64 = 0.0;
        for (j, e) in cycle_events.iter().enumerate() {
            let c = (j / 2) as f64;
            let (t_exact, kind, x_exact) = if j % 2 == 0 {
                (t_first + c * period, EventKind::StickEnd, model.fs / model.k)
            } else {
                (t_first + c * period + t_slip, EventKind::StickBegin, (2.0 * model.fc - model.fs) / model.k)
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
                cycle_events.windows(2).any(|w| w[0].kind == EventKind::StickBegin && *t > w[0].t && *t < w[1].t);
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
    assert_eq!(ev[0], (0.0, EventKind::StickBegin));
    assert_eq!(ev[1].1, EventKind::StickEnd);
    assert!((ev[1].0 - t_star).abs() < 1e-10, "break-loose at {} vs {t_star}", ev[1].0);
    // at t1 the velocity returns to zero; it sticks only if the load is
    // within the static bound there, else it reverses (a crossing)
    let load = m.f0 * (m.omega * t1).sin();
    let expected = if load.abs() <= m.fs { EventKind::StickBegin } else { EventKind::Cross };
    assert_eq!(ev[2].1, expected, "load at t1 = {load}");
    assert!((ev[2].0 - t1).abs() < 1e-9, "velocity zero at {} vs {t1}", ev[2].0);
}

/// Free Coulomb oscillator with static friction: m = k = 1, Fc = 0.1,
/// Fs = 0.15, x(0) = 1, v(0) = 0 (starts on the slip surface, |kx| > Fs: slips).
/// Each half period π the amplitude drops by 2Fc/k: turning points
/// −0.8 (π), 0.6 (2π), −0.4 (3π), 0.2 (4π, |kx| = 0.2 > Fs: reverses), 0 (5π,
/// |kx| = 0 ≤ Fs: sticks for ever). Events after t0: Cross at π, 2π, 3π, 4π,
/// StickBegin at 5π; x(20) = 0, v(20) = 0. Times 1e-7, states 1e-8.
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
    assert_eq!(ev[4].2, EventKind::StickBegin, "{method:?}: {ev:?}");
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
    assert_eq!(ev[4].2, EventKind::StickBegin);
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
        (5.0, EventKind::StickEnd),
        (5.0 + ts, EventKind::StickBegin),
        (10.0 + ts, EventKind::StickEnd),
        (10.0 + 2.0 * ts, EventKind::StickBegin),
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
    assert!(sol.events.iter().all(|e| e.kind == EventKind::StickBegin && e.t == 0.0));
    let (_, x) = sol.last().unwrap();
    assert_eq!(*x, x0, "no creep");
    // The regularized law keeps the static bound (issue 16 item 2): loads
    // between Fc and Fs are held, up to a creep below STICTION_PEAK·ε (on
    // main, with Fs dropped under tanh, the 0.8 load slipped at ~0.3).
    let eps = 1e-3;
    let o = opts().semantics(Semantics::Tanh(eps)).uniform_grid(0.0, 100.0, 0.01);
    let reg = solve_stiff(&chain, Method::Ros4, (0.0, 100.0), x0.clone(), &o).unwrap();
    let creep = reg.x.iter().map(|x| x[1].abs().max(x[3].abs())).fold(0.0, f64::max);
    let (_, xr) = reg.last().unwrap();
    println!("tanh(1e-3) after 100 s: {xr:?}, fastest creep {creep:e} = {} ε", creep / eps);
    assert!(creep < filippov::elements::STICTION_PEAK * eps, "held with creep {creep}");
    assert!((xr[0] - x0[0]).abs() > 1e-3, "a regularized law creeps under a static load");
}

/// Issue 8 §3 (false chattering). 60 identical blocks, equal positions 0,
/// velocities v_i = i·1e-12, belt at 0.2, Fc = 0.5, Fs = 1, k = m = 1.
/// Coupling ~ kc·1e-12 is negligible: each block obeys v' = −x + 0.5,
/// v = 0.5 sin t + v_i, reaching the belt speed (stick, attractive since
/// |−x| < Fs) at t_i = asin((0.2 − v_i)/0.5) ≈ 0.4115: 60 StickBegin events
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
            assert_eq!(e.kind, EventKind::StickBegin);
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

/// Issue 15 §4: a unit mass stuck (v = 0, static bound Fs) under the load
/// `F(t) = base + height·exp(−((t − center)/width)²)`: its multiplier
/// `λ = F/Fs` leaves `[−1, 1]` only while the bump lifts `F` above `Fs`,
/// for `2·width·√L`, `L = ln(height/(Fs − base))`, and the block breaks
/// away at the first instant `F = Fs`: `t* = center − width·√L`. The
/// state does not move while stuck, so the steps grow to `max_step`
/// whatever the load does.
struct GaussianLoad {
    base: f64,
    height: f64,
    center: f64,
    width: f64,
    fs: f64,
    guards: filippov::Guards,
    slip: filippov::GuardId,
}

impl GaussianLoad {
    fn new(base: f64, height: f64, center: f64, width: f64) -> Self {
        let mut guards = filippov::Guards::new();
        let slip = guards.add(filippov::Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
        GaussianLoad { base, height, center, width, fs: 1.0, guards, slip }
    }

    fn load(&self, t: f64) -> f64 {
        self.base + self.height * (-((t - self.center) / self.width).powi(2)).exp()
    }

    /// How long the load stays above the static bound.
    fn excursion(&self) -> f64 {
        2.0 * self.width * (self.height / (self.fs - self.base)).ln().sqrt()
    }

    /// The break-away instant (first `F = Fs`).
    fn break_away(&self) -> f64 {
        self.center - 0.5 * self.excursion()
    }
}

impl filippov::Model for GaussianLoad {
    type N = nalgebra::Const<2>;
    fn dim(&self) -> nalgebra::Const<2> {
        nalgebra::Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &filippov::Mode, dx: &mut SVector<f64, 2>) {
        // kinetic friction half the static bound
        let friction = filippov::elements::coulomb_force(mode, self.slip, 0.5 * self.fs, self.fs);
        dx[0] = x[1];
        dx[1] = self.load(t) - friction;
    }
    fn guards(&self) -> filippov::Guards {
        self.guards.clone()
    }
    fn guard(&self, id: filippov::GuardId, _t: f64, x: &SVector<f64, 2>, _m: &filippov::Mode) -> f64 {
        if id == self.slip { x[1] } else { f64::NAN }
    }
}

/// The first slide end of a [`GaussianLoad`] run from rest at `t0` (stuck
/// from t0 on), if any.
fn gaussian_break_away(m: &GaussianLoad, method: Method, t0: f64, opts: &Options) -> Option<f64> {
    let sol = ok!(solve_stiff(m, method, (t0, m.center + 1.0), v2(0.0, 0.0), opts), method);
    assert_eq!(sol.events.first().map(|e| (e.t, e.kind)), Some((t0, EventKind::StickBegin)), "{method:?}");
    sol.events.iter().find(|e| e.kind == EventKind::StickEnd).map(|e| e.t)
}

/// Issue 15 §4: the load `0.99 + 0.05·exp(−((t − 2.3)/0.02)²)` exceeds
/// Fs = 1 for 0.051 s, about 1/10 of a 0.5 step. With
/// `guard_resolution(0.01)` the exit scan samples the multiplier at most
/// 0.01 apart, so the excursion holds samples, and the break-away is at
/// `t* = 2.3 − 0.02·√ln 5 = 2.274627…` for every method. (Before: no slide
/// end at all with `max_step(0.5)`, whatever the resolution.) Tolerance:
/// the state is constant while stuck, λ = F(t) exactly; the exit is
/// bracketed to 4 ulp of t, and λ's rounding (~2ε) over its slope 1.27/s
/// at t* adds ~2e-16: 1e-12 leaves a wide margin.
#[test]
fn narrow_break_away_inside_a_long_step_is_found_at_the_resolution() {
    let m = GaussianLoad::new(0.99, 0.05, 2.3, 0.02);
    let t_star = m.break_away();
    assert!((t_star - 2.274_627).abs() < 1e-6 && (m.excursion() - 0.0507).abs() < 1e-3, "{t_star}");
    for method in METHODS {
        let o = tight().max_step(0.5).guard_resolution(0.01);
        let t = gaussian_break_away(&m, method, 0.0, &o);
        assert!(t.is_some_and(|t| (t - t_star).abs() < 1e-12), "{method:?}: break-away at {t:?} vs {t_star}");
        // steps of 0.05: the excursion is longer than half a step, found
        // without the resolution
        let t = gaussian_break_away(&m, method, 0.0, &tight().max_step(0.05));
        assert!(t.is_some_and(|t| (t - t_star).abs() < 1e-12), "{method:?}: break-away at {t:?} vs {t_star}");
    }
    let t = gaussian_break_away(&m, Method::Rk4, 0.0, &Options::default().fixed_step(0.5).guard_resolution(0.01));
    assert!(t.is_some_and(|t| (t - t_star).abs() < 1e-12), "rk4: break-away at {t:?} vs {t_star}");
}

proptest::proptest! {
    #![proptest_config(crate::properties::config(64))]

    /// Issue 15 §4, the search: a [`GaussianLoad`] with a random base
    /// (0.5–0.99 of Fs), height (1.5–20× the gap to Fs), excursion width
    /// (a random fraction of the step), position and time shift (t0 up to
    /// 1e3), for each method (RK4 at a fixed step). Every excursion longer
    /// than the documented limit breaks away at the closed-form instant:
    /// longer than half of `max_step` by default, longer than `Δ` with
    /// `guard_resolution(Δ)` (then the step is 1.2–50× the excursion).
    /// Tolerance: the state is constant while stuck and λ = F(t)/Fs exactly,
    /// so the error is the bracket's 4 ulp of t plus λ's rounding (≲ 4ε)
    /// over its slope at t* (≥ 0.01/s here): ≲ 4e-14 + 4 ulp(t); the
    /// bound 1e-12 + 64ε|t| leaves a factor ≥ 10.
    /// Default 64 cases; deep: `PROPTEST_CASES=20000 cargo test --release
    /// --test it friction::narrow_exit`.
    #[test]
    fn narrow_exit_longer_than_the_limit_breaks_away_at_the_closed_form_instant(
        method in proptest::sample::select(vec![Method::Dopri5, Method::Dop853, Method::Ros4, Method::Rk4]),
        base in 0.5f64..0.99,
        ratio in 1.5f64..20.0,
        h in 0.1f64..1.0,
        with_resolution in proptest::bool::ANY,
        fraction in 0.0f64..1.0,
        res_fraction in 0.3f64..0.95,
        offset in 1.0f64..3.0,
        t0 in proptest::prop_oneof![proptest::strategy::Just(0.0), -1e3f64..1e3],
    ) {
        crate::properties::trace(&(method, base, ratio, h, with_resolution, fraction, res_fraction, offset, t0));
        // the excursion's width: 1/50 to 1/1.2 of the step with a
        // resolution 0.3–0.95 of it, else 0.51 to 1.5 steps
        let (w, resolution) = if with_resolution {
            let w = h * (0.02 + fraction * (1.0 / 1.2 - 0.02));
            (w, Some(w * res_fraction))
        } else {
            (h * (0.51 + fraction * 0.99), None)
        };
        let gap = 1.0 - base;
        let width = w / (2.0 * ratio.ln().sqrt());
        let m = GaussianLoad::new(base, ratio * gap, t0 + offset + w, width);
        let t_star = m.break_away();
        proptest::prop_assert!((m.excursion() - w).abs() < 1e-12 * (1.0 + w));
        let mut o = if method == Method::Rk4 { Options::default().fixed_step(h) } else { tight().max_step(h) };
        if let Some(r) = resolution {
            o = o.guard_resolution(r);
        }
        let t = gaussian_break_away(&m, method, t0, &o);
        let tol = 1e-12 + 64.0 * f64::EPSILON * t_star.abs();
        proptest::prop_assert!(
            t.is_some_and(|t| (t - t_star).abs() < tol),
            "{method:?}: break-away at {t:?} vs {t_star} (excursion {w}, step {h}, resolution {resolution:?})"
        );
    }
}

/// Issue 15 §20: the cost per event of a mostly stuck chain (the scaling
/// bench's chain, k = 1, kc = 0.5, Fc = 0.5, Fs = 1, belt 0.2; blocks
/// within ±0.005 of the belt speed, so all stick at once and stay stuck
/// until their springs break them away one by one; 5 s, DP5 at rtol 1e-8).
/// Every model evaluation costs O(N), so the work per event is linear in N
/// when the RHS and guard evaluations per event (per block, for the
/// guards) do not grow with N: a stuck block that cost an evaluation per
/// event of another block would show as growth ∝ N. Measured: 51.6 and
/// 39.3 RHS evaluations per event at N = 50 and 200; the bound allows
/// 1.25× growth (a ×4 in N).
#[test]
fn stuck_chain_evaluations_per_event_do_not_grow_with_n() {
    let per_event = |n: usize| {
        let model = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
        let x0 = FrictionChain::spread_start(n, 0.2, 0.01);
        let sol = ok!(solve(&model, Method::Dopri5, (0.0, 5.0), x0, &Options::default().rtol(1e-8).atol(1e-10)), n);
        let (s, events) = (sol.stats, sol.events.len() as f64);
        println!("N = {n}: {events} events, {:?}", s);
        assert!(events >= 1.5 * n as f64, "N = {n}: {events} events (every block sticks, most break away)");
        (s.rhs_evals as f64 / events, s.guard_evals as f64 / (events * n as f64))
    };
    let (rhs_50, guards_50) = per_event(50);
    let (rhs_200, guards_200) = per_event(200);
    assert!(rhs_200 <= 1.25 * rhs_50, "RHS evaluations per event: {rhs_50} at N = 50, {rhs_200} at N = 200");
    assert!(
        guards_200 <= 1.25 * guards_50,
        "guard evaluations per event and block: {guards_50} at N = 50, {guards_200} at N = 200"
    );
}

// ---- regularized stiction against the exact run (issue 16 item 2) ----

/// The two-mass belt study: masses m1 = 1, m2 = 0.5 on a belt moving at
/// `vb`; spring k1 = 1 from the wall to mass 1, coupling kc = 2 between
/// them; viscous damping c = 0.1 of each mass relative to the belt; Coulomb
/// friction Fc = 0.5 with static Fs = 1 on each (`Friction` blocks, so
/// `coulomb_force` is what runs under every semantics). State
/// `[x1, v1, x2, v2]`.
struct TwoMassBelt {
    vb: f64,
    guards: filippov::Guards,
    f1: filippov::elements::Friction,
    f2: filippov::elements::Friction,
}

impl TwoMassBelt {
    fn new(vb: f64) -> Self {
        let mut guards = filippov::Guards::new();
        let f1 = filippov::elements::Friction::new(0.5, 1.0, &mut guards, "slip1", 1);
        let f2 = filippov::elements::Friction::new(0.5, 1.0, &mut guards, "slip2", 3);
        TwoMassBelt { vb, guards, f1, f2 }
    }
}

impl filippov::Model for TwoMassBelt {
    type N = nalgebra::Const<4>;
    fn dim(&self) -> nalgebra::Const<4> {
        nalgebra::Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 4>, mode: &filippov::Mode, dx: &mut SVector<f64, 4>) {
        let (k1, kc, c, m1, m2) = (1.0, 2.0, 0.1, 1.0, 0.5);
        let coupling = kc * (x[2] - x[0]);
        dx[0] = x[1];
        dx[1] = (-k1 * x[0] + coupling - c * (x[1] - self.vb) - self.f1.eval(mode)) / m1;
        dx[2] = x[3];
        dx[3] = (-coupling - c * (x[3] - self.vb) - self.f2.eval(mode)) / m2;
    }
    fn guards(&self) -> filippov::Guards {
        self.guards.clone()
    }
    fn guard(&self, id: filippov::GuardId, _t: f64, x: &SVector<f64, 4>, _m: &filippov::Mode) -> f64 {
        self.f1.guard_value(id, x[1] - self.vb).or_else(|| self.f2.guard_value(id, x[3] - self.vb)).unwrap_or(f64::NAN)
    }
}

/// Period and stuck fractions over the last complete period: a period is
/// `per_period` consecutive stick onsets of the contact `clock` (a
/// period-2 cycle has two); each fraction is the stuck time of that contact
/// in the window over its length.
fn cycle_stats(clock: &[(f64, f64)], contacts: &[&[(f64, f64)]], per_period: usize) -> (f64, Vec<f64>) {
    let onsets: Vec<f64> = clock.iter().map(|iv| iv.0).collect();
    let (a, b) = (onsets[onsets.len() - 1 - per_period], onsets[onsets.len() - 1]);
    (b - a, contacts.iter().map(|ivs| filippov::fraction_of(ivs, (a, b))).collect())
}

/// "Stuck" in a regularized run: `|v_rel| < 2·STICTION_PEAK·ε` (the law
/// holds any load up to `Fs` with a creep below `STICTION_PEAK·ε`).
fn stuck_threshold(eps: f64) -> f64 {
    2.0 * filippov::elements::STICTION_PEAK * eps
}

/// The leading error of a regularized stick–slip cycle: at breakaway the
/// load passes the law's peak `Fs` at the rate `r`, and the block leaves
/// through a fold (`m ε u' = r t + A (u − u*)²`, `A = ½ (Fs − Fc)·|ψ''(u*)|
/// = 2 (Fs − Fc)` for the bump's curvature 4 at its peak), which takes
/// `d(ε) = 2.338·(m² ε² / (A r))^{1/3}` (2.338: the blow-up time of the Riccati
/// equation `w' = τ + w²`, the first zero of Airy's Ai): errors of order 2/3.
fn fold_delay(eps: f64, m: f64, fs_minus_fc: f64, load_rate: f64) -> f64 {
    2.338 * (m * m * eps * eps / (2.0 * fs_minus_fc * load_rate)).cbrt()
}

/// Issue 16 item 2, one mass on a belt with `Fs > Fc` (closed form):
/// m = k = 1, c = 0, Fc = 0.5, Fs = 1, vb = 0.2, stuck from t0. Stick lasts
/// `2(Fs − Fc)/(k vb)` (from `kx = 2Fc − Fs` to `Fs`), slip
/// `(π + 2·atan(vb m ω/(Fs − Fc)))/ω`: period 8.9026, stuck fraction 0.5616.
/// The exact run matches to 1e-8 (events located to ~1e-10). The
/// regularized run (`Semantics::Tanh(ε)`, Ros4 at rtol 1e-10, same
/// `coulomb_force`) must converge to them: the period error within
/// `[1, 3]·d(ε)` of the fold delay (measured 2.1–2.4·d), observed order
/// 2/3 ± 0.15, the stuck fraction within `3·d(ε)/T` (measured 1.1–1.8). On main (`Fs`
/// dropped under tanh) the regularized block never sticks: fraction 0.
#[test]
fn regularized_stiction_converges_on_a_one_mass_belt() {
    let (m, k, fc, fs, vb) = (1.0, 1.0, 0.5, 1.0, 0.2);
    let model = CoulombOscillator::new(m, k, 0.0, fc, fs, vb);
    let omega = (k / m).sqrt();
    let t_stick = 2.0 * (fs - fc) / (k * vb);
    let period = t_stick + (PI + 2.0 * (vb * m * omega / (fs - fc)).atan()) / omega;
    let fraction = t_stick / period;
    let (x0, t_end) = (v2(0.0, vb), 40.0);
    let exact = solve(&model, Method::Dop853, (0.0, t_end), x0, &tight()).unwrap();
    let stuck = exact.sliding_intervals(model.slip());
    let (p, f) = cycle_stats(&stuck, &[&stuck], 1);
    assert!((p - period).abs() < 1e-8 && (f[0] - fraction).abs() < 1e-8, "exact: {p}, {f:?} vs {period}, {fraction}");
    let eps = [1e-4, 3e-5, 1e-5];
    let (mut dp, mut df) = (Vec::new(), Vec::new());
    for &e in &eps {
        let o = opts().semantics(Semantics::Tanh(e)).uniform_grid(0.0, t_end, 1e-3);
        let r = solve_stiff(&model, Method::Ros4, (0.0, t_end), x0, &o).unwrap();
        // no dense output: the ends interpolated linearly between grid points
        let stuck = r.intervals_below(|_, x| x[1] - vb, stuck_threshold(e));
        let (pr, fr) = cycle_stats(&stuck, &[&stuck], 1);
        let d = fold_delay(e, m, fs - fc, k * vb);
        println!(
            "ε = {e:e}: period {pr} ({:+.3e}, {:.2} d), stuck {} ({:+.3e}), {} steps",
            pr - period,
            (pr - period) / d,
            fr[0],
            fr[0] - fraction,
            r.stats.steps
        );
        assert!((d..3.0 * d).contains(&(pr - period)), "ε = {e}: period {pr} vs {period}, d = {d}");
        assert!((fr[0] - fraction).abs() < 3.0 * d / period, "ε = {e}: stuck {} vs {fraction}", fr[0]);
        dp.push((pr - period).abs());
        df.push((fr[0] - fraction).abs());
    }
    let order = log_log_slope(&eps, &dp);
    println!(
        "observed order: period {order:.3} {:?}, stuck fraction {:.3} {:?}",
        observed_orders(&eps, &dp),
        log_log_slope(&eps, &df),
        observed_orders(&eps, &df)
    );
    assert!((order - 2.0 / 3.0).abs() < 0.15, "period order {order}");
    assert!(df.windows(2).all(|w| w[1] < w[0]), "stuck fraction errors {df:?}");
}

/// Issue 16 item 2, the two-mass belt study (`TwoMassBelt`, vb = 0.2, both
/// stuck at t0): a period-2 stick–slip cycle, period 20.859 and stuck
/// fractions 0.4005 / 0.5872 from the exact run's event log (checked
/// periodic: the last two periods agree to 1e-6). The regularized runs
/// (Ros4 at rtol 1e-10, ε = 1e-4 … 3e-6) must converge to them: every error
/// within the fold-delay bound of 4 breakaways per period, `8·d(ε)` (load
/// rate taken as `k1·vb`) for the period and `8·d(ε)/T` for the fractions,
/// shrinking with ε (measured order of the period error 0.3 → 0.7, still
/// approaching 2/3). On main the regularized fractions are 0.
#[test]
fn regularized_stiction_converges_on_the_two_mass_belt() {
    let vb = 0.2;
    let model = TwoMassBelt::new(vb);
    let (x0, t_end) = (SVector::from([0.0, vb, 0.0, vb]), 200.0);
    let exact = solve(&model, Method::Dop853, (0.0, t_end), x0, &opts()).unwrap();
    let s1 = exact.sliding_intervals(model.f1.id());
    let s2 = exact.sliding_intervals(model.f2.id());
    let (period, fractions) = cycle_stats(&s1, &[&s1, &s2], 2);
    let (previous, _) = cycle_stats(&s1[..s1.len() - 2], &[], 2);
    assert!((period - previous).abs() < 1e-6, "periodic: {period} vs {previous}");
    assert!((period - 20.859).abs() < 1e-3 && (fractions[0] - 0.4005).abs() < 1e-4, "{period} {fractions:?}");
    let eps = [1e-4, 1e-5, 3e-6];
    let mut errors = Vec::new();
    for &e in &eps {
        let o = opts().semantics(Semantics::Tanh(e)).uniform_grid(0.0, t_end, 1e-3);
        let r = solve_stiff(&model, Method::Ros4, (0.0, t_end), x0, &o).unwrap();
        let r1 = r.intervals_below(|_, x| x[1] - vb, stuck_threshold(e));
        let r2 = r.intervals_below(|_, x| x[3] - vb, stuck_threshold(e));
        let (p, f) = cycle_stats(&r1, &[&r1, &r2], 2);
        let bound = 8.0 * fold_delay(e, 1.0, 0.5, vb);
        let err = [p - period, f[0] - fractions[0], f[1] - fractions[1]];
        println!(
            "ε = {e:e}: period {p} ({:+.2e}), stuck {f:?} ({:+.2e}, {:+.2e}), bound {bound:.2e}, {} steps",
            err[0], err[1], err[2], r.stats.steps
        );
        assert!(err[0].abs() < bound, "ε = {e}: period {p} vs {period}");
        assert!(err[1].abs().max(err[2].abs()) < bound / period, "ε = {e}: stuck {f:?} vs {fractions:?}");
        errors.push(err.map(f64::abs));
    }
    let periods: Vec<f64> = errors.iter().map(|e| e[0]).collect();
    println!("observed orders of the period error: {:?}", observed_orders(&eps, &periods));
    assert!(periods.windows(2).all(|w| w[1] < w[0]), "period errors {periods:?}");
    for c in 1..3 {
        assert!(errors[2][c] < errors[0][c], "contact {c}: stuck fraction errors {errors:?}");
    }
}

/// The resolution's sample budget holds for sliding exits too: a block
/// stuck at rest for 1e5 s takes steps that grow to the span, and
/// `guard_resolution(0.01)` would ask for millions of sliding fields per
/// step (1e11 on a span of 1e9). The run ends with the typed error at the
/// start of that step, with everything before it kept.
#[test]
fn sliding_exit_resolution_past_the_sample_budget_is_a_typed_error() {
    let block = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, 0.0);
    for method in [Method::Dopri5, Method::Dop853, Method::Ros4] {
        let o = Options::default().guard_resolution(0.01).first_step(1e5);
        let r = solve_stiff(&block, method, (0.0, 1e5), v2(0.5, 0.0), &o);
        let inc = run_error(r);
        let sol = &inc.solution;
        match inc.error {
            filippov::RunError::GuardResolutionExceeded { t, resolution, step, .. } => {
                assert_eq!(resolution, 0.01);
                assert!(step / resolution > filippov::MAX_RESOLUTION_SAMPLES as f64, "{method}: step {step}");
                assert!(sol.last().is_some_and(|(tl, _)| tl <= t), "{method}: kept up to {t}");
            }
            other => panic!("{method}: {other:?}"),
        }
    }
}

// ---- friction elements: relative friction, contact sets, Stribeck (issue 16 item 6) ----

use filippov::elements::{Friction, FrictionSet, StribeckFriction, stribeck_exponential};
use filippov::{GuardId, Guards, Mode, Model, SetupError};
use nalgebra::Const;

/// `m x'' = −k x − F(x' − vb)`: one block on a belt, its guard and force
/// from one `Friction` declared relative to the belt (no hand-written
/// subtraction). The rhs is `CoulombOscillator`'s with `c = 0`, operation
/// for operation.
struct RelativeBelt {
    m: f64,
    k: f64,
    guards: Guards,
    friction: Friction,
}

impl RelativeBelt {
    fn new(m: f64, k: f64, fc: f64, fs: f64, vb: f64, independent: bool) -> Self {
        let mut guards = Guards::new();
        let friction =
            Friction::builder(fc, fs, 1).relative_to(vb).independent_if(independent).declare(&mut guards, "slip");
        RelativeBelt { m, k, guards, friction }
    }
}

impl Model for RelativeBelt {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        let friction = self.friction.eval(mode);
        dx[0] = x[1];
        dx[1] = (-self.k * x[0] - 0.0 * x[1] - friction) / self.m;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        self.friction.guard_at(id, x).unwrap_or(f64::NAN)
    }
}

/// The relative `Friction` on a belt (m = k = 1, Fc = 0.5, Fs = 1,
/// vb = 0.2, stuck from t0), declared independent: its stick intervals are
/// the closed form of `belt_stick_slip_cycle_has_closed_form_period`
/// (first breakaway at Fs/(k vb) = 5, then stick `2(Fs − Fc)/(k vb)` and
/// slip `2(π − atan(ω (Fs − Fc)/(k vb)))/ω` per cycle), to 1e-10 (events
/// located to ~1e-12 at rtol 1e-12). Declared coupled it is the hand-written
/// `CoulombOscillator` bit for bit (the same operations).
#[test]
fn relative_friction_on_a_belt_has_the_closed_form_stick_intervals() {
    let (m, k, fc, fs, vb): (f64, f64, f64, f64, f64) = (1.0, 1.0, 0.5, 1.0, 0.2);
    let omega = (k / m).sqrt();
    let t_stick = 2.0 * (fs - fc) / (k * vb);
    let t_slip = 2.0 / omega * (PI - ((fs - fc) / k * omega / vb).atan());
    let period = t_stick + t_slip;
    let t_first = fs / (k * vb);
    let t_end = t_first + 4.0 * period + t_slip + 0.5 * t_stick;
    let x0 = v2(0.0, vb);
    for method in [Method::Dop853, Method::Ros4] {
        let model = RelativeBelt::new(m, k, fc, fs, vb, true);
        let sol = ok!(solve_stiff(&model, method, (0.0, t_end), x0, &tight()), method);
        let stuck = sol.sliding_intervals(model.friction.id());
        println!("{method:?}: {stuck:?}");
        assert_eq!(stuck.len(), 6, "{method:?}: the start, 4 cycles and the open one");
        assert!(stuck[0].0 == 0.0 && (stuck[0].1 - t_first).abs() < 1e-10, "{method:?}: {:?}", stuck[0]);
        for (c, iv) in stuck[1..].iter().enumerate() {
            let begin = t_first + c as f64 * period + t_slip;
            let end = (begin + t_stick).min(t_end);
            assert!((iv.0 - begin).abs() < 1e-10 && (iv.1 - end).abs() < 1e-10, "{method:?} cycle {c}: {iv:?}");
        }
        // the hand-written model, subtracting vb in its guard, bit for bit
        let coupled = RelativeBelt::new(m, k, fc, fs, vb, false);
        let hand = CoulombOscillator::new(m, k, 0.0, fc, fs, vb);
        let a = ok!(solve_stiff(&coupled, method, (0.0, t_end), x0, &tight()), method);
        let b = ok!(solve_stiff(&hand, method, (0.0, t_end), x0, &tight()), method);
        assert_eq!(a.t, b.t, "{method:?}");
        assert_eq!(a.x, b.x, "{method:?}");
        assert_eq!(evs(&a.events), evs(&b.events), "{method:?}");
    }
}

/// `TwoMassBelt` with its two contacts in a `FrictionSet` instead of the
/// hand-written `Option` chain: the model's `guard()` is one line.
struct TwoMassContacts {
    vb: f64,
    guards: Guards,
    contacts: FrictionSet,
}

impl TwoMassContacts {
    fn new(vb: f64, independent: bool) -> Self {
        let mut guards = Guards::new();
        let mut contacts = FrictionSet::new();
        for (name, v) in [("slip1", 1), ("slip2", 3)] {
            let b = Friction::builder(0.5, 1.0, v).relative_to(vb).independent_if(independent);
            contacts.add(&mut guards, name, b);
        }
        TwoMassContacts { vb, guards, contacts }
    }
}

impl Model for TwoMassContacts {
    type N = Const<4>;
    fn dim(&self) -> Const<4> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 4>, mode: &Mode, dx: &mut SVector<f64, 4>) {
        let (k1, kc, c, m1, m2) = (1.0, 2.0, 0.1, 1.0, 0.5);
        let mut f = self.contacts.forces(x, mode);
        let (f1, f2) = (f.next().unwrap_or(f64::NAN), f.next().unwrap_or(f64::NAN));
        let coupling = kc * (x[2] - x[0]);
        dx[0] = x[1];
        dx[1] = (-k1 * x[0] + coupling - c * (x[1] - self.vb) - f1) / m1;
        dx[2] = x[3];
        dx[3] = (-coupling - c * (x[3] - self.vb) - f2) / m2;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _m: &Mode) -> f64 {
        self.contacts.guard_at(id, x).unwrap_or(f64::NAN)
    }
}

/// The two-mass belt study (period-2 stick–slip, both stuck at t0, 200 s):
/// the `FrictionSet` model is the hand-written `TwoMassBelt` bit for bit
/// (the same guard values and forces). Declared independent (each force on
/// its own mass's velocity only) the run takes the engine's diagonal
/// multiplier path, which passes its checks at t0 and at every stick, and
/// the trajectory agrees with the coupled one: measured identical (event
/// times and the 0.01 grid, bit for bit; 19,577 RHS evaluations against
/// 20,302) although the multipliers come from a different formula, so the
/// bound is rounding, 1e-12.
#[test]
fn two_mass_belt_with_a_friction_set_is_the_hand_written_dispatch() {
    let vb = 0.2;
    let (x0, t_end) = (SVector::from([0.0, vb, 0.0, vb]), 200.0);
    let hand = TwoMassBelt::new(vb);
    let set = TwoMassContacts::new(vb, false);
    let a = ok!(solve(&hand, Method::Dop853, (0.0, t_end), x0, &opts()), "hand");
    let b = ok!(solve(&set, Method::Dop853, (0.0, t_end), x0, &opts()), "set");
    assert_eq!(a.t, b.t);
    assert_eq!(a.x, b.x);
    assert_eq!(evs(&a.events), evs(&b.events));
    assert!(a.events.len() > 30, "{} events", a.events.len());
    let ind = TwoMassContacts::new(vb, true);
    assert!(ind.guards.iter().all(|(_, g)| g.is_independent()));
    let o = opts().uniform_grid(0.0, t_end, 0.01);
    let c = ok!(solve(&ind, Method::Dop853, (0.0, t_end), x0, &o), "independent");
    let r = ok!(solve(&set, Method::Dop853, (0.0, t_end), x0, &o), "coupled");
    let kinds =
        |s: &filippov::Solution<Const<4>>| s.events.iter().map(|e| (e.guard.index(), e.kind)).collect::<Vec<_>>();
    assert_eq!(kinds(&c), kinds(&r));
    let dt = c.events.iter().zip(&r.events).map(|(p, q)| (p.t - q.t).abs()).fold(0.0, f64::max);
    let dx = c.x.iter().zip(&r.x).map(|(p, q)| (p - q).amax()).fold(0.0, f64::max);
    println!("independent vs coupled: events {dt:.2e}, grid {dx:.2e}; {:?} vs {:?}", c.stats, r.stats);
    assert!(dt < 1e-12 && dx < 1e-12, "{dt:e} {dx:e}");
}

/// A contact whose force also acts on the other mass (the reaction of a
/// block riding on the first): declared independent through the builder,
/// the run refuses it at t0, naming the guard.
struct RidingBlock {
    guards: Guards,
    contacts: FrictionSet,
}

impl Model for RidingBlock {
    type N = Const<4>;
    fn dim(&self) -> Const<4> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 4>, mode: &Mode, dx: &mut SVector<f64, 4>) {
        let f = self.contacts.force(0, x, mode);
        dx[0] = x[1];
        dx[1] = -x[0] - f;
        dx[2] = x[3];
        dx[3] = -x[2] + f; // the reaction: outside the contact's gradient
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _m: &Mode) -> f64 {
        self.contacts.guard_at(id, x).unwrap_or(f64::NAN)
    }
}

#[test]
fn a_falsely_independent_contact_is_refused() {
    let mut guards = Guards::new();
    let mut contacts = FrictionSet::new();
    contacts.add(&mut guards, "ride", Friction::builder(0.5, 1.0, 1).relative_to(0.1).independent());
    let model = RidingBlock { guards, contacts };
    let x0 = SVector::from([0.3, 0.0, 0.0, 0.0]);
    match setup_error(solve(&model, Method::Dopri5, (0.0, 5.0), x0, &opts())) {
        SetupError::InvalidGuard { name, reason, .. } => {
            assert_eq!(name, "ride");
            assert!(reason.contains("independent"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
}

/// `m x'' = −k x − F(x' − vb)` with the exponential Stribeck block.
struct StribeckOnBelt {
    k: f64,
    guards: Guards,
    friction: StribeckFriction,
}

impl Model for StribeckOnBelt {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = -self.k * x[0] - self.friction.eval(x, mode);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _m: &Mode) -> f64 {
        self.friction.guard_at(id, x).unwrap_or(f64::NAN)
    }
}

/// The exponential Stribeck block (Fc = 0.5, Fs = 1, vs = 0.1, cv = 0.05)
/// on a belt at vb = 0.2, spring k = 1 to the wall, stuck from t0 at x = 0:
/// the spring force `k·vb·t` reaches `Fs` at exactly `t* = Fs/(k vb) = 5`,
/// where it breaks loose (to 1e-10: the stuck state is exact and the
/// multiplier `λ = k x/Fs` linear in t). While slipping the trajectory is
/// that of the smooth ODE with the plain law `stribeck_exponential` (no
/// guards), started from the exact run's state just after t*: to 1e-8
/// (both runs at rtol 1e-12 over a few seconds). Under `Tanh(ε)` the
/// regularized law keeps the static bound: the block stays within
/// `2·STICTION_PEAK·ε` of the belt speed until within 0.05 of t* (a law
/// that dropped `Fs` would let go when the load reached `Fc`, at 2.5), and
/// leaves that band within 1e-2 of the exact run's crossing of it (the
/// exact relative velocity needs ~0.03 s to grow past it; measured 7.0e-3
/// early at ε = 1e-5).
#[test]
fn stribeck_block_breaks_away_at_fs_and_slips_on_the_curve() {
    let (k, fc, fs, vs, cv, vb) = (1.0, 0.5, 1.0, 0.1, 0.05, 0.2);
    let mut guards = Guards::new();
    let friction = StribeckFriction::builder(fc, fs, vs, 1).viscous(cv).relative_to(vb).declare(&mut guards, "slip");
    let model = StribeckOnBelt { k, guards, friction };
    let t_star = fs / (k * vb);
    let x0 = v2(0.0, vb);
    let sol = ok!(solve(&model, Method::Dop853, (0.0, 12.0), x0, &tight().dense_output(true)), "stribeck");
    let ev = evs(&sol.events);
    println!("{ev:?}");
    assert_eq!(ev[0], (0.0, 0, EventKind::StickBegin));
    assert_eq!(ev[1].2, EventKind::StickEnd);
    assert!((ev[1].0 - t_star).abs() < 1e-10, "breakaway at {} vs {t_star}", ev[1].0);
    assert!((sol.events[1].x[0] * k - fs).abs() < 1e-10, "spring force {} at breakaway", sol.events[1].x[0] * k);
    // the slip phase against the plain law (γ < 0: the block falls behind)
    let t_next = ev.get(2).map_or(12.0, |e| e.0);
    assert!(t_next > t_star + 1.0, "slips for a while: {ev:?}");
    let ta = t_star + 0.05;
    let xa = sol.eval(ta).unwrap();
    assert!(xa[1] - vb < 0.0);
    let plain = Closure::<2>::new(move |_t, x, _m, dx| {
        dx[0] = x[1];
        dx[1] = -k * x[0] - stribeck_exponential(x[1] - vb, fc, fs, vs, cv);
    });
    let tb = t_next - 0.05;
    let reference = ok!(solve(plain, Method::Dop853, (ta, tb), xa, &tight().dense_output(true)), "plain");
    let worst = (0..=200)
        .map(|i| ta + (tb - ta) * f64::from(i) / 200.0)
        .map(|t| (sol.eval(t).unwrap() - reference.eval(t).unwrap()).amax())
        .fold(0.0, f64::max);
    println!("slip phase [{ta}, {tb}]: max deviation from the plain law {worst:.2e}");
    assert!(worst < 1e-8, "{worst:e}");
    // regularized: held up to Fs
    let eps = 1e-5;
    let o = opts().semantics(Semantics::Tanh(eps)).uniform_grid(0.0, 8.0, 1e-3);
    let reg = ok!(solve_stiff(&model, Method::Ros4, (0.0, 8.0), x0, &o), "tanh");
    let stuck = reg.intervals_below(|_, x| x[1] - vb, 2.0 * filippov::elements::STICTION_PEAK * eps);
    // the exact run's relative velocity passes the same threshold at te
    let exact = sol.intervals_below(|_, x| x[1] - vb, 2.0 * filippov::elements::STICTION_PEAK * eps);
    println!("tanh({eps}): stuck {stuck:?}; exact, by the same threshold: {exact:?}");
    assert!(stuck[0].0 == 0.0 && (stuck[0].1 - t_star).abs() < 0.05, "{stuck:?}");
    assert!((stuck[0].1 - exact[0].1).abs() < 1e-2, "{stuck:?} vs {exact:?}");
}

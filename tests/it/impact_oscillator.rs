//! The impact oscillator's period-1 orbit against its closed form
//! (docs/exact-references.md, "Impact oscillator period-1 orbit") and the
//! two-inertia backlash against its piecewise closed forms: collisions
//! that keep the momentum, a plastic collision that closes the contact,
//! and its lift-off where the contact force changes sign.

use filippov::{EventKind, Method, Options, Side};
use filippov_problems::{Backlash2, ImpactOscillator};
use nalgebra::{Matrix2, SVector};

use crate::common::solve;

/// Undamped, `ω0 = 1` (so that the free flow is a rotation of `(x, v)`:
/// it does not amplify errors), forced at `ω = 2.5` with `F = 2`, stop at
/// `d = 0.1`, `e = 0.8`: one stable period-1 orbit (multipliers of
/// modulus `e`, see the reference).
fn oscillator() -> ImpactOscillator {
    ImpactOscillator::new(1.0, 0.0, 1.0, 2.0, 2.5, 0.1, 0.8)
}

/// The state's 2-norm.
fn norm(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Started on the orbit half a period before an impact, the run follows
/// it: after 1 and after 10 periods the state is the orbit's, and the 10
/// impacts are at the predicted times with the predicted velocities.
///
/// Tolerance, from the method: each accepted step commits a local error
/// of at most `ε = rtol·|x|max + atol` (DOP853's control); the free flow
/// (a rotation, `ω0 = 1`) carries it unchanged, an impact multiplies it by
/// at most the norm of its saltation matrix `S = [[−e, 0], [(1+e)a/V, −e]]`
/// (`a` the acceleration at the stop, `V` the impact velocity), and the
/// period map `M = R(T/2)·S·R(T/2)` carries an error from one period to the
/// next. So after `n` periods the error is at most
/// `Σ_{k<n} ‖M^k‖ · ‖S‖ · N · ε` with `N` the run's steps (all of them:
/// an over-count for each period), and an impact time is off by that error
/// over `V`.
#[test]
fn impact_oscillator_follows_its_period_one_orbit() {
    let osc = oscillator();
    let orbits = osc.period_one_orbits();
    assert_eq!(orbits.len(), 1, "{orbits:?}");
    let orbit = orbits[0];
    let (w, e, v_imp) = (osc.omega, osc.e, orbit.impact_velocity);
    let period = orbit.period();
    let t_start = orbit.next_impact(0.0) + period / 2.0;
    let x0 = orbit.state(t_start);
    let (rtol, atol) = (1e-12, 1e-14);
    let periods = 10;
    let opts = Options::default().rtol(rtol).atol(atol).uniform_grid(t_start, t_start + 10.0 * period, period);
    let span = (t_start, t_start + f64::from(periods) * period);
    let sol = solve(&osc, Method::Dop853, span, SVector::from(x0), &opts).unwrap();

    // the error bound
    let a = osc.force * orbit.phase.cos() - osc.k * osc.d;
    let s = Matrix2::new(-e, 0.0, (1.0 + e) * a / v_imp, -e);
    let (sn, cs) = (period / 2.0).sin_cos();
    let r = Matrix2::new(cs, sn, -sn, cs);
    let m = r * s * r;
    let scale = (0..100)
        .map(|i| orbit.state(t_start + period * f64::from(i) / 100.0))
        .fold(0.0, |acc: f64, x| acc.max(x[0].abs()).max(x[1].abs()));
    let eps = rtol * scale + atol;
    let injected = s.norm() * sol.stats.steps as f64 * eps;
    let bound = |n: i32| (0..n).map(|k| m.pow(k as u32).norm()).sum::<f64>() * injected;
    eprintln!(
        "steps {}, ‖S‖ {:.3}, bounds {:.2e} (1 period) {:.2e} (10)",
        sol.stats.steps,
        s.norm(),
        bound(1),
        bound(10)
    );

    // the grid: t_start + n·T
    assert_eq!(sol.t.len(), 11, "{:?}", sol.t);
    for n in [1, 10] {
        let (t, x) = (sol.t[n], sol.x[n]);
        let err = norm([x[0], x[1]], orbit.state(t));
        eprintln!("after {n} periods: state error {err:.2e} (bound {:.2e})", bound(n as i32));
        assert!(err <= bound(n as i32), "after {n} periods: error {err:e} > {:e}", bound(n as i32));
    }
    // one impact per period, at the orbit's phase, nothing else
    assert!(sol.events.iter().all(|ev| ev.kind == EventKind::Reset), "{:?}", sol.events);
    assert_eq!(sol.events.len(), 10);
    let (mut worst_t, mut worst_v) = (0.0_f64, 0.0_f64);
    for (n, ev) in sol.events.iter().enumerate() {
        let te = orbit.next_impact(t_start) + n as f64 * period;
        worst_t = worst_t.max((ev.t - te).abs());
        worst_v = worst_v.max((ev.x[1] - v_imp).abs());
    }
    eprintln!("impact times: max error {worst_t:.2e}; impact velocities: max error {worst_v:.2e} (V = {v_imp})");
    for (n, ev) in sol.events.iter().enumerate() {
        let tol = bound(n as i32 + 1);
        let te = orbit.next_impact(t_start) + n as f64 * period;
        assert!((ev.t - te).abs() <= tol / v_imp, "impact {n}: t {} vs {te}", ev.t);
        let phase = (w * ev.t).rem_euclid(std::f64::consts::TAU);
        assert!((phase - orbit.phase).abs() <= w * tol / v_imp, "impact {n}: phase {phase} vs {}", orbit.phase);
        assert!((ev.x[0] - osc.d).abs() <= 1e-15 * osc.d.abs().max(1.0) * 4.0, "on the stop: {:?}", ev.x);
        assert!((ev.x[1] - v_imp).abs() <= tol, "impact {n}: v⁻ {} vs {v_imp}", ev.x[1]);
        assert!((ev.x_after()[1] + e * v_imp).abs() <= tol, "impact {n}: v⁺ {:?}", ev.x_after());
    }
}

/// The orbit is a fixed point of the exact impact-to-impact map: from just
/// after an impact, the closed-form flight returns to the stop after
/// exactly one period with the impact velocity, and stays below it in
/// between (checked on a fine sampling: the orbit is a motion).
#[test]
fn impact_oscillator_closed_form_orbit_is_a_motion() {
    let osc = oscillator();
    let orbit = osc.period_one_orbits()[0];
    let t0 = orbit.next_impact(0.0);
    let after = orbit.state(t0);
    assert!((after[0] - osc.d).abs() < 1e-15 && (after[1] + osc.e * orbit.impact_velocity).abs() < 1e-15);
    let before = orbit.state(t0 + orbit.period() * (1.0 - 1e-12));
    assert!((before[0] - osc.d).abs() < 1e-11 && (before[1] - orbit.impact_velocity).abs() < 1e-11, "{before:?}");
    for i in 1..10_000 {
        let x = orbit.state(t0 + orbit.period() * f64::from(i) / 10_000.0);
        assert!(x[0] < osc.d, "touches the stop at sample {i}: {x:?}");
    }
}

/// Free bodies (no springs, no forcing): straight flights between the two
/// ends of the play, each collision reversing the relative velocity with
/// `e` and keeping the momentum. From `δ = 0`, `u0 = v1 = 1`: collisions
/// at `t_1 = b/u0`, `t_{n+1} = t_n + 2b/(eⁿ u0)`, alternately on `gap_hi`
/// and `gap_lo`. Every phase is linear in time, so the integration is
/// exact to rounding: the times to 1e-12.
#[test]
fn backlash_collisions_keep_the_momentum_and_reverse_the_play() {
    let (m1, m2, b, e) = (1.0, 2.0, 0.1, 0.5);
    let model = Backlash2::new([m1, m2], [0.0, 0.0], 0.0, 0.0, 1.0, b, e);
    let x0 = SVector::from([0.0, 1.0, 0.0, 0.0]);
    let sol = solve(&model, Method::Dopri5, (0.0, 5.0), x0, &Options::default().rtol(1e-10).atol(1e-12)).unwrap();
    let momentum = |x: &[f64]| m1 * x[1] + m2 * x[3];
    let mut t = b;
    let mut u = 1.0;
    assert_eq!(sol.events.len(), 4, "{:?}", sol.events);
    for (n, ev) in sol.events.iter().enumerate() {
        assert_eq!(ev.kind, EventKind::Reset);
        assert_eq!(ev.guard, if n % 2 == 0 { model.gap_hi() } else { model.gap_lo() }, "collision {n}");
        assert!((ev.t - t).abs() <= 1e-12 * t.max(1.0), "collision {n}: {} vs {t}", ev.t);
        let after = ev.x_after();
        assert!((after[1] - after[3] + e * u).abs() <= 1e-12, "collision {n}: u⁺ {:?}", after);
        assert!((momentum(after) - momentum(&ev.x)).abs() <= 4.0 * f64::EPSILON, "collision {n}");
        u *= -e;
        t += 2.0 * b / u.abs();
    }
}

/// A plastic collision (`e = 0`) while the spring drives body 1 into the
/// load: the contact closes (`contact_begin`), the pair moves as one mass
/// `m1 + m2` on the spring `k1`, the contact presses while body 1 is
/// behind the spring's rest position (`x1 < 0`) and lifts off exactly
/// where `x1 = 0`. From `x1 = −1`, `x2 = −1` at rest (`k1 = m1 = m2 = 1`,
/// `k2 = 0`, `b = 0.1`): body 1 swings `x1 = −cos t`, collides at
/// `t1 = acos(0.9)` with `v1 = sin t1`, the pair leaves at `v1/2` and
/// swings with `ω = 1/√2`: `x1 = −0.9 cos ωτ + (v/ω) sin ωτ`, zero at
/// `τ = atan(0.9 ω/v)/ω`. The collision time to 1e-9: the flight is
/// harmonic, integrated (rtol 1e-10, |x| ≤ 1) to a position error of a
/// few 1e-10, which the relative velocity 0.44 at the collision turns into
/// a time error of up to about 1e-9 (measured: 1.3e-11). Lift-off located
/// on the contact force, a state function: to the integration's accuracy
/// (1e-8 on the time, the velocity there being ≈ 0.6).
#[test]
fn backlash_plastic_collision_closes_the_contact_until_the_force_pulls() {
    let model = Backlash2::new([1.0, 1.0], [1.0, 0.0], 0.0, 0.0, 1.0, 0.1, 0.0);
    let x0 = SVector::from([-1.0, 0.0, -1.0, 0.0]);
    let sol = solve(&model, Method::Dopri5, (0.0, 4.0), x0, &Options::default().rtol(1e-10).atol(1e-12)).unwrap();
    let kinds: Vec<EventKind> = sol.events.iter().map(|ev| ev.kind).collect();
    assert_eq!(&kinds[..3], [EventKind::Reset, EventKind::ContactBegin, EventKind::LiftOff], "{:?}", sol.events);
    let t1 = 0.9_f64.acos();
    assert!((sol.events[0].t - t1).abs() <= 1e-9, "{} vs {t1}", sol.events[0].t);
    assert_eq!((sol.events[1].side_before, sol.events[1].side_after), (Side::Plus, Side::Contact));
    let v = t1.sin() / 2.0;
    let w = 0.5_f64.sqrt();
    let t_lift = t1 + (0.9 * w / v).atan() / w;
    let lift = &sol.events[2];
    assert!((lift.t - t_lift).abs() <= 1e-8, "lift-off {} vs {t_lift}", lift.t);
    // moving together up to it: the play at its end, equal velocities
    assert!((lift.x[0] - lift.x[2] - 0.1).abs() <= 1e-9 && (lift.x[1] - lift.x[3]).abs() <= 1e-9, "{:?}", lift.x);
}

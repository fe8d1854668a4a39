//! No bias: observer events do not change the trajectory (bitwise), and
//! the energy of a bang-bang oscillator does not drift over 10⁶ events, and
//! its event times do not drift at large t (the property search
//! `relay_event_times_at_large_t0_do_not_drift`: fixed seed, 24 cases by
//! default, `PROPTEST_CASES` for a deep search, as in `properties.rs`).

use crate::common::solve_stiff as solve;
use filippov::{Guard, Method, Mode, Options, SolveError};
use nalgebra::SVector;
use proptest::prelude::*;

use crate::common::*;

/// Issue 8 §3 (drift). Bang-bang oscillator `x'' = −sgn(x)` from (A, 0):
/// arcs are parabolas (exact for every method), E = v²/2 + |x| = A.
/// A = 1e-8: |v| at the surface = √(2A) = 1.41e-4, half period 2√(2A) =
/// 2.83e-4; t_end = 283 gives N ≈ 1.0e6 crossings (~1.5 s per method in
/// release on today's engine).
///
/// Bound. The only error is at the events. An unbiased engine may still
/// round each event time to the float grid: an error δ ≤ ulp(t_end)
/// = 5.7e-14 in time moves the restart state off the energy level by at most
/// |v|·2δ (a phase error has no energy cost; the old field acting past the
/// surface for δ costs |v|·δ per side). Per event |ΔE|/E ≤ 2|v|δ/A =
/// 4δ/|v| ≈ 1.6e-9. Unbiased errors add like a random walk: 6√N·1.6e-9 ≈ 1e-5
/// (6σ). A restart that always takes the far end of a 4-ulp bracket (the
/// defect) costs ~N·2|v|·(2 ulp)/A ≈ 1e6·3.2e-9 = 3e-3: outside the bound.
/// Bias check: the energy increments between events, ΔE_k, must not be a
/// constant: |Σ ΔE_k| ≤ 6·√N·rms(ΔE_k) + N·4 eps·E (a biased walk has
/// |Σ| ≈ N·mean; a bias at the rounding level of E is not the defect).
fn bang_bang_energy_has_no_drift_over_1e6_events(method: Method) {
    bang_bang_drift(method, 1e-8, 0.0, 283.0);
}

/// The second figure: amplitude 1 at t ~ 1e6 (off by 1.5e-4 at
/// t = 1e6 today). The problem is autonomous, so the last tenth [9e5, 1e6]
/// carries the same float resolution at a tenth of the cost: half period
/// 2√2 = 2.83, N = 3.5e4 crossings; |v| = √2, ulp(1e6) = 1.2e-10: per event
/// 4δ/|v| = 3.3e-10, bound 6√N·3.3e-10 ≈ 3.7e-7 (a 2-ulp bias would cost
/// N·3.3e-10 ≈ 1.2e-5).
fn bang_bang_energy_has_no_drift_at_amplitude_1_to_t_1e6(method: Method) {
    bang_bang_drift(method, 1.0, 9e5, 1e6);
}

fn bang_bang_drift(method: Method, a: f64, t0: f64, t_end: f64) {
    let model = Closure::<2>::new(|_t, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let half = 2.0 * (2.0 * a).sqrt();
    let n_exact = ((t_end - t0 - half / 2.0) / half).floor() as usize + 1; // zeros at t0 + half/2 + k·half
    let opts = Options::default().rtol(1e-12).atol(1e-14).max_steps(usize::MAX).max_events(10_000_000);
    {
        let r = solve(&model, method, (t0, t_end), SVector::from([a, 0.0]), &opts);
        let sol = match r {
            Ok(s) => s,
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => panic!("{method:?}: {} after {} events", inc.error, inc.solution.events.len()),
        };
        let energy = |x: &[f64]| 0.5 * x[1] * x[1] + x[0].abs();
        let e_ev: Vec<f64> = sol.events.iter().map(|e| energy(&e.x)).collect();
        let n = e_ev.len();
        let (_, x_end) = sol.last().unwrap();
        let rel_end = (energy(x_end.as_slice()) - a) / a;
        let rel_max = e_ev.iter().map(|e| ((e - a) / a).abs()).fold(0.0, f64::max);
        let inc: Vec<f64> = e_ev.windows(2).map(|w| w[1] - w[0]).collect();
        let sum: f64 = inc.iter().sum();
        let rms = (inc.iter().map(|d| d * d).sum::<f64>() / inc.len() as f64).sqrt();
        println!(
            "{method:?}: {n} events (exact {n_exact}), {} steps, rel energy error end {rel_end:.3e}, max {rel_max:.3e}, \
             sum dE {sum:.3e} vs 6 sqrt(N) rms {:.3e}",
            sol.stats.steps,
            6.0 * (inc.len() as f64).sqrt() * rms
        );
        let delta = ulp(t_end);
        let v = (2.0 * a).sqrt();
        let bound = 6.0 * (n as f64).sqrt() * 4.0 * delta / v;
        assert!(
            rel_end.abs() < bound && rel_max < bound,
            "{method:?}: energy error {rel_end:.3e} / {rel_max:.3e} > {bound:.3e}"
        );
        // a bias at the rounding level of E (4 eps per event) is allowed:
        // 1e6·4 eps = 9e-10 relative, against the defect's 1e-3
        let allowance = n as f64 * 4.0 * f64::EPSILON * a;
        assert!(sum.abs() <= 6.0 * (inc.len() as f64).sqrt() * rms + allowance, "{method:?}: biased energy walk");
        // the count follows (a drifting energy changes the period ∝ √E)
        assert!(n.abs_diff(n_exact) <= 1, "{method:?}: {n} events, exact {n_exact}");
    }
}

/// Issue 8 §3 (observers only record). x = sin t from (0, 1); an observer
/// guard affine in the state (x − 0.999, zeros near π/2 + 2πk) must leave
/// the step sequence alone: the states on the same output grid are
/// bit-identical (1e-15 relative allowed) to the run without it.
fn affine_observer_events_do_not_change_the_trajectory(method: Method) {
    observer_invariance(method, true);
}

/// Same with the non-affine observer `x² − 0.998` (12 events on
/// [0, 20]; today DOP853's error at t = 20 grows from 3.3e-8 to 1.24e-7).
fn non_affine_observer_events_do_not_change_the_trajectory(method: Method) {
    observer_invariance(method, false);
}

fn observer_invariance(method: Method, affine: bool) {
    let osc = |_t: f64, x: &SVector<f64, 2>, _m: &Mode, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -x[0];
    };
    let plain = Closure::<2>::new(osc);
    let watched = if affine {
        Closure::<2>::new(osc)
            .with_guards(vec![Guard::observer("top").affine(vec![(0, 1.0)])], |_, _, x, _| x[0] - 0.999)
    } else {
        Closure::<2>::new(osc).with_guards(vec![Guard::observer("sq")], |_, _, x, _| x[0] * x[0] - 0.998)
    };
    let opts = opts().uniform_grid(0.0, 20.0, 0.25);
    {
        let a = solve(&plain, method, (0.0, 20.0), SVector::from([0.0, 1.0]), &opts).unwrap();
        let b = solve(&watched, method, (0.0, 20.0), SVector::from([0.0, 1.0]), &opts).unwrap();
        // sin t = ±√0.998 ⇒ 4 zeros per period for the square, 6 in [0,20]... for x−0.999 one pair per max
        let expected = if affine { 6 } else { 12 };
        let err_a = (a.x.last().unwrap()[0] - 20f64.sin()).abs();
        let err_b = (b.x.last().unwrap()[0] - 20f64.sin()).abs();
        println!(
            "affine {affine} {method:?}: {} events, error at 20 without {err_a:.3e}, with {err_b:.3e}; steps {} vs {}",
            b.events.len(),
            a.stats.steps,
            b.stats.steps
        );
        assert_eq!(b.events.len(), expected, "{method:?}: {:?}", evs(&b.events));
        assert_eq!(a.t, b.t);
        for (i, (xa, xb)) in a.x.iter().zip(&b.x).enumerate() {
            for c in 0..2 {
                assert!(
                    (xa[c] - xb[c]).abs() <= 1e-15 * xa[c].abs().max(1e-300) || xa[c] == xb[c],
                    "affine {affine} {method:?}: t = {}: {} vs {} (error at 20: {err_a:.3e} without, {err_b:.3e} with)",
                    a.t[i],
                    xa[c],
                    xb[c]
                );
            }
        }
    }
}

/// A non-affine observer with many zeros (sin 20t, 63 on [0, 10]) under
/// guard_resolution(1e-3) on the oscillator: the trajectory (states on a
/// uniform output grid, and the number of steps) is bitwise that of the run
/// without the observer and with the same options.
fn observer_with_guard_resolution_does_not_change_the_trajectory(method: Method) {
    let rhs = |_t: f64, x: &SVector<f64, 2>, _m: &filippov::Mode, dx: &mut SVector<f64, 2>| {
        dx[0] = x[1];
        dx[1] = -x[0];
    };
    let o = opts().guard_resolution(1e-3).uniform_grid(0.0, 10.0, 0.25);
    let base = Closure::<2>::new(rhs);
    let with =
        Closure::<2>::new(rhs).with_guards(vec![Guard::observer("o")], |_, t, x, _| (20.0 * t).sin() + 0.0 * x[0]);
    let a = ok!(solve(&base, method, (0.0, 10.0), v2(1.0, 0.0), &o), method);
    let b = ok!(solve(&with, method, (0.0, 10.0), v2(1.0, 0.0), &o), method);
    println!("{method:?}: {} events, steps {} / {}", b.events.len(), a.stats.steps, b.stats.steps);
    assert_eq!(b.events.len(), 63, "{method:?}");
    assert_eq!(a.t, b.t, "{method:?}: grid changed");
    let d = a.x.iter().zip(&b.x).map(|(p, q)| (p - q).amax()).fold(0.0, f64::max);
    assert_eq!(a.x, b.x, "{method:?}: states changed (max difference {d:e})");
    assert_eq!(a.stats.steps, b.stats.steps, "{method:?}: steps changed");
}

per_method! {
    bang_bang_energy_has_no_drift_over_1e6_events,
    bang_bang_energy_has_no_drift_at_amplitude_1_to_t_1e6,
    affine_observer_events_do_not_change_the_trajectory,
    non_affine_observer_events_do_not_change_the_trajectory,
    observer_with_guard_resolution_does_not_change_the_trajectory,
}

/// The relay `x'' = −sgn(x)` from (1, 0) at `t0` over `n` zeros
/// (`t_end = t0 + 2√2·n`: the zeros are `t0 + (2k+1)√2`, k < n, and the
/// next one is √2 past the end), with its event states.
fn relay_events(method: Method, t0: f64, n: usize, rk4_step: f64) -> Vec<filippov::Event> {
    let model = Closure::<2>::new(|_t, x, m, dx| {
        dx[0] = x[1];
        dx[1] = -m.sgn_at(0);
    })
    .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let mut o =
        Options::default().max_steps(usize::MAX).max_events(10 * n + 10).event_states(filippov::EventStates::Always);
    if method == Method::Rk4 {
        o = o.fixed_step(rk4_step);
    }
    let t_end = t0 + 2.0 * std::f64::consts::SQRT_2 * n as f64;
    let sol = ok!(solve(&model, method, (t0, t_end), v2(1.0, 0.0), &o), (method, t0, n));
    sol.events
}

/// The drift of the relay's event times, relative to the computed motion's
/// own closed form: between events k and k + 1 the arc is a parabola with
/// |x''| = 1 leaving the surface at the logged speed |v_k| (every method
/// integrates it exactly), back after 2|v_k|. So `t_k − t0 = √2 + S_k`,
/// `S_k = Σ_{j<k} 2|v_j|` (a Neumaier sum). The energy's own random walk
/// (which moves |v|) is in `S_k`; what is left is the clock.
///
/// Bound per event: ½ ulp for rounding `t_k` onto the clock and ½ ulp for
/// `t_k − t0` (≤ 2 ulp(t_k) together, with room); the location to 4ε in θ
/// on steps ≤ 2√2 long and the arcs' rounding, ~12ε per event with random
/// signs, add like a random walk: 64ε·√(k+1) (~5σ); the integration's
/// rounding along each arc does not: every arc starts from the same state
/// with the same steps, so its rounding repeats. DOP853's stage sums (large
/// coefficients that cancel) leave ~8ε per unit of arc time (measured: 5e-15
/// per half period), allowed 32ε·S_k with the sum's own rounding. A clock
/// that rounds every restart the same way drifts by k·δ instead (δ the
/// rounding of the half period on the time grid, up to ½ ulp(t): 2.2e-11 =
/// 0.012 ulp at 1e7, after 2·10⁴ events 240 ulp). Below t ~ 1e4 the two are
/// of one size (ulp(1e3) = 1.1e-13 against 32ε·2√2 = 2e-14 per event): the
/// check has its power at large t.
///
/// Returns the worst error over its bound and the worst error against the
/// exact times `t0 + (2k+1)√2`, in ulp(t_k).
fn relay_drift(events: &[filippov::Event], t0: f64) -> (f64, f64) {
    let sqrt2 = std::f64::consts::SQRT_2;
    let (mut sum, mut carry) = (0.0f64, 0.0f64);
    let (mut worst, mut worst_exact) = (0.0f64, 0.0f64);
    for (k, e) in events.iter().enumerate() {
        let err = (e.t - t0) - (sqrt2 + (sum + carry));
        let bound = 2.0 * ulp(e.t) + 64.0 * f64::EPSILON * ((k + 1) as f64).sqrt() + 32.0 * f64::EPSILON * sum;
        worst = worst.max(err.abs() / bound);
        let exact = (e.t - t0) - (2 * k + 1) as f64 * sqrt2;
        worst_exact = worst_exact.max(exact.abs() / ulp(e.t));
        // Neumaier: the half period just completed
        let d = 2.0 * e.x[1].abs();
        let s = sum + d;
        carry += if sum.abs() >= d { (sum - s) + d } else { (d - s) + sum };
        sum = s;
    }
    (worst, worst_exact)
}

/// Issue 15 §7: at t0 = 1e7 the relay's event times drifted by N times the
/// rounding of its half period 2√2 on the time grid (2.23e-6 late after
/// 10⁵ events, the same for RK4, DP5 and DOP853; the energy exact). With
/// the clock's residual carried from restart to restart the error is the
/// rounding of each time once (see `relay_drift` for the bound); 2·10⁴
/// events here.
#[test]
fn relay_event_times_do_not_drift_at_t0_1e7() {
    let (t0, n) = (1e7, 20_000);
    for method in [Method::Rk4, Method::Dopri5, Method::Dop853] {
        let events = relay_events(method, t0, n, 0.1);
        assert_eq!(events.len(), n, "{method:?}");
        let (worst, exact_ulps) = relay_drift(&events, t0);
        let last = events.last().unwrap().t - t0 - (2 * n - 1) as f64 * std::f64::consts::SQRT_2;
        println!(
            "{method:?}: last event {last:.3e} off, worst {worst:.3} of the bound, {exact_ulps:.1} ulp from exact"
        );
        assert!(worst <= 1.0, "{method:?}: event times drift ({worst:.1}× the bound; last {last:.3e} off)");
    }
}

proptest! {
    #![proptest_config(crate::properties::config(24))]

    /// Issue 15 §7, searched: the relay at a random t0 in [1e3, 1e9]
    /// (log-uniform), 500–5000 zeros, RK4 (fixed step 0.05–0.5), DP5 or
    /// DOP853: every event time within the bound of `relay_drift` (no
    /// systematic drift). Default 24 cases; deeper with `PROPTEST_CASES`
    /// (docs/guarantees.md, "Running the searches deeper").
    #[test]
    fn relay_event_times_at_large_t0_do_not_drift(
        log_t0 in 3.0f64..9.0,
        n in 500usize..5000,
        method in prop::sample::select(vec![Method::Rk4, Method::Dopri5, Method::Dop853]),
        rk4_step in 0.05f64..0.5,
    ) {
        let t0 = 10f64.powf(log_t0);
        let events = relay_events(method, t0, n, rk4_step);
        prop_assert_eq!(events.len(), n);
        let (worst, exact_ulps) = relay_drift(&events, t0);
        prop_assert!(worst <= 1.0, "{:?} t0 = {}: {:.2}× the bound ({:.1} ulp from exact)", method, t0, worst, exact_ulps);
    }
}

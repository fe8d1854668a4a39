//! No bias: observer events do not change the trajectory (bitwise), and
//! the energy of a bang-bang oscillator does not drift over 10⁶ events.

use crate::common::solve_stiff as solve;
use filippov::{Guard, Method, Mode, Options, SolveError};
use nalgebra::SVector;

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

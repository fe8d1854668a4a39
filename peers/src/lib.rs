//! Peer-solver benchmarks live in `benches/peers.rs`: `cargo bench -p filippov-peers`.
//!
//! This library holds what the benchmark and its tests share: the ideal
//! lesson run written as a hand-written diffsol event loop
//! ([`diffsol_lesson`]), and the same run with filippov ([`filippov_lesson`]).

use std::cell::Cell;

use diffsol::{NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason};
use filippov::{Method, Options, solve};
use filippov_problems::WorkedModel;
use nalgebra::SVector;

/// The lesson's initial state `(x, x')`.
pub const X0: [f64; 2] = [0.4, 0.0];

/// The lesson's end time.
pub const T_END: f64 = 20.0;

/// What one run did: the end state and its work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// State at [`T_END`].
    pub x: [f64; 2],
    /// Right-hand-side evaluations.
    pub fevals: usize,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Events (restarts of the integration).
    pub events: usize,
    /// Guard (root-function) evaluations: for diffsol one call evaluates
    /// every root component; for filippov one call is one guard.
    pub guard_evals: usize,
}

/// The ideal lesson run with filippov: `WorkedModel` (ideal Coulomb
/// friction, the two saturation kinks) by DP5 at `rtol`, `atol = rtol·1e-2`.
pub fn filippov_lesson(model: &WorkedModel, rtol: f64) -> Result<Outcome, String> {
    let opts = Options::default().rtol(rtol).atol(rtol * 1e-2);
    let sol = solve(model, Method::Dopri5, (0.0, T_END), SVector::from(X0), &opts).map_err(|e| e.to_string())?;
    let (_, x) = sol.last().ok_or("no output")?;
    Ok(Outcome {
        x: [x[0], x[1]],
        fevals: sol.stats.rhs_evals,
        steps: sol.stats.steps,
        rejected: sol.stats.rejected,
        events: sol.events.len(),
        guard_evals: sol.stats.guard_evals,
    })
}

/// The reference state at [`T_END`] for the ideal lesson: filippov's
/// DOP853 at rtol 1e-13, atol 1e-15 (as the peers bench's reference for
/// the regularized lesson).
pub fn lesson_reference(model: &WorkedModel) -> [f64; 2] {
    let opts = Options::default().rtol(1e-13).atol(1e-15);
    let sol = solve(model, Method::Dop853, (0.0, T_END), SVector::from(X0), &opts).expect("reference run");
    let (_, x) = sol.last().expect("end point");
    [x[0], x[1]]
}

/// The friction phase of the hand-written loop.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Slipping with `sign(x')` = the value.
    Slip(f64),
    /// Stuck: `x' = 0`, the friction holds the load.
    Stick,
}

/// The saturation branch of the input.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sat {
    Free,
    High,
    Low,
}

/// The loop's discrete state, read by the RHS and root closures.
#[derive(Debug, Clone, Copy)]
struct Modes {
    phase: Phase,
    sat: Sat,
}

/// The ideal lesson run as a hand-written diffsol 0.20 event loop, the way
/// diffsol's book does discrete events ("procedural approach": `step`
/// until `RootFound`, move the state to the root with `state_mut_back`,
/// change the model's discrete state, write `y`, `dy` and `t`, go on):
/// Tsitouras 4(5) with diffsol's root finding at `rtol`,
/// `atol = rtol·1e-2`.
///
/// The model is `WorkedModel`'s: `m x'' + c x' + k x + k3 x³ + F = b·sat(u(t))`
/// with `u = a1 sin t + a3 sin 3t` and ideal Coulomb friction `F`
/// (`Fs = Fc` here: one friction level). Roots, four components whatever
/// the phase (diffsol fixes their number): slipping `[x', 1, u − umax,
/// u + umax]`; stuck `[L − Fs, L + Fs, u − umax, u + umax]` with the load
/// `L = b·sat(u) − k x − k3 x³` (the friction holds it while `|L| ≤ Fs`).
/// At `x' = 0` the block sticks if `|L| ≤ Fs`, else slips on in the
/// direction of `L`; a stuck block slips in the direction of `L` once
/// `|L|` reaches `Fs`; a saturation root flips the input's branch.
pub fn diffsol_lesson(model: &WorkedModel, rtol: f64) -> Result<Outcome, String> {
    let p = model.clone();
    let modes = Cell::new(Modes { phase: Phase::Slip(1.0), sat: Sat::Free });
    let (nrhs, nroot) = (Cell::new(0usize), Cell::new(0usize));
    let input = |t: f64| p.a1 * t.sin() + p.a3 * (3.0 * t).sin();
    let saturated = |t: f64, sat: Sat| match sat {
        Sat::Free => input(t),
        Sat::High => p.umax,
        Sat::Low => -p.umax,
    };
    let load = |t: f64, x: f64, sat: Sat| p.b * saturated(t, sat) - p.k * x - p.k3 * x * x * x;
    let field = |t: f64, y: &[f64], dy: &mut [f64]| {
        let md = modes.get();
        match md.phase {
            Phase::Slip(s) => {
                dy[0] = y[1];
                dy[1] = (load(t, y[0], md.sat) - p.c * y[1] - p.fc * s) / p.m;
            }
            Phase::Stick => {
                dy[0] = 0.0;
                dy[1] = 0.0;
            }
        }
    };
    let problem = OdeBuilder::<NalgebraMat<f64>>::new()
        .rtol(rtol)
        .atol([rtol * 1e-2])
        .rhs(|y: &[f64], _p: &[f64], t: f64, dy: &mut [f64]| {
            nrhs.set(nrhs.get() + 1);
            field(t, y, dy);
        })
        .init(|_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&X0), 2)
        .root(
            |y: &[f64], _p: &[f64], t: f64, r: &mut [f64]| {
                nroot.set(nroot.get() + 1);
                let md = modes.get();
                match md.phase {
                    Phase::Slip(_) => {
                        r[0] = y[1];
                        r[1] = 1.0;
                    }
                    Phase::Stick => {
                        let l = load(t, y[0], md.sat);
                        r[0] = l - p.fs;
                        r[1] = l + p.fs;
                    }
                }
                let u = input(t);
                r[2] = u - p.umax;
                r[3] = u + p.umax;
            },
            4,
        )
        .build()
        .map_err(|e| e.to_string())?;
    // x0 = (0.4, 0): the load −k·0.4 − k3·0.4³ = −2.11 exceeds Fs, so the
    // block starts slipping towards negative x
    let start = modes.get();
    let l0 = load(0.0, X0[0], start.sat);
    modes.set(Modes { phase: if l0.abs() <= p.fs { Phase::Stick } else { Phase::Slip(l0.signum()) }, ..start });
    let mut solver = problem.tsit45().map_err(|e| e.to_string())?;
    {
        // the initial derivative under the phase just decided
        let st = solver.state_mut();
        let y = [st.y[0], st.y[1]];
        let mut dy = [0.0; 2];
        field(0.0, &y, &mut dy);
        st.dy[0] = dy[0];
        st.dy[1] = dy[1];
    }
    solver.set_stop_time(T_END).map_err(|e| e.to_string())?;
    let mut events = 0usize;
    loop {
        match solver.step().map_err(|e| e.to_string())? {
            OdeSolverStopReason::InternalTimestep => {}
            OdeSolverStopReason::TstopReached => break,
            OdeSolverStopReason::RootFound(t, idx) => {
                events += 1;
                solver.state_mut_back(t).map_err(|e| e.to_string())?;
                let mut y = [solver.state().y[0], solver.state().y[1]];
                let mut md = modes.get();
                match (md.phase, idx) {
                    (_, 2) => md.sat = if md.sat == Sat::High { Sat::Free } else { Sat::High },
                    (_, 3) => md.sat = if md.sat == Sat::Low { Sat::Free } else { Sat::Low },
                    (Phase::Slip(_), _) => {
                        y[1] = 0.0;
                        let l = load(t, y[0], md.sat);
                        md.phase = if l.abs() <= p.fs { Phase::Stick } else { Phase::Slip(l.signum()) };
                    }
                    (Phase::Stick, _) => {
                        let l = load(t, y[0], md.sat);
                        md.phase = Phase::Slip(l.signum());
                    }
                }
                modes.set(md);
                let mut dy = [0.0; 2];
                field(t, &y, &mut dy);
                let st = solver.state_mut();
                st.y[0] = y[0];
                st.y[1] = y[1];
                st.dy[0] = dy[0];
                st.dy[1] = dy[1];
                *st.t = t;
            }
        }
    }
    let stats = solver.get_statistics();
    let y = solver.state().y;
    Ok(Outcome {
        x: [y[0], y[1]],
        fevals: nrhs.get(),
        steps: stats.number_of_steps,
        rejected: stats.number_of_error_test_failures,
        events,
        guard_evals: nroot.get(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The diffsol loop and filippov run the same model: the same events,
    /// and end states that agree to within both runs' errors.
    #[test]
    fn diffsol_loop_matches_filippov() {
        let model = WorkedModel::default();
        let reference = lesson_reference(&model);
        for rtol in [1e-6, 1e-8, 1e-10] {
            let d = diffsol_lesson(&model, rtol).unwrap();
            let f = filippov_lesson(&model, rtol).unwrap();
            assert_eq!(d.events, f.events, "rtol {rtol}");
            let err = |x: [f64; 2]| (x[0] - reference[0]).abs().max((x[1] - reference[1]).abs());
            // a global error of a few hundred times rtol over 20 s and
            // twelve restarts, for both codes
            assert!(err(d.x) < 1e3 * rtol, "diffsol {rtol}: {}", err(d.x));
            assert!(err(f.x) < 1e3 * rtol, "filippov {rtol}: {}", err(f.x));
        }
    }
}

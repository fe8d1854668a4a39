//! Peer-solver benchmarks live in `benches/peers.rs`: `cargo bench -p filippov-peers`.
//!
//! This library holds what the benchmark and its tests share: the ideal
//! lesson run written as a hand-written diffsol event loop
//! ([`diffsol_lesson`]), and the same run with filippov ([`filippov_lesson`]);
//! the regularized (tanh) lesson with diffsol's BDF ([`diffsol_bdf_lesson`])
//! and with filippov's Rosenbrock methods ([`filippov_stiff_lesson`]).

use std::cell::Cell;

use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason};
use filippov::{Method, Mode, Model, Options, solve, solve_stiff};
use filippov_problems::{WorkedModel, WorkedModelTanh};
use nalgebra::{Const, SMatrix, SVector};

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

/// What one stiff run of the regularized lesson did: the end state and its
/// work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffOutcome {
    /// State at [`T_END`].
    pub x: [f64; 2],
    /// Right-hand-side evaluations (for filippov: those of the steps, of
    /// `∂f/∂t` and of any finite-difference Jacobian).
    pub fevals: usize,
    /// Jacobian work: for diffsol the Jacobian-vector products it asked for
    /// (it forms the 2×2 Jacobian from them); for filippov the Jacobians
    /// formed (analytic or by differences).
    pub jac_evals: usize,
    /// LU factorizations (diffsol: its linear-solver setups).
    pub factorizations: usize,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error-test failures; diffsol's Newton failures are
    /// in [`StiffOutcome::newton_fails`]).
    pub rejected: usize,
    /// Newton convergence failures (diffsol's BDF; 0 for the Rosenbrock
    /// methods, which solve linear stages).
    pub newton_fails: usize,
}

/// The analytic Jacobian `∂f/∂x` of `WorkedModelTanh` at the state
/// `x = (x, x')`, rows first:
/// `[[0, 1], [−(k + 3 k3 x²)/m, −(c + (Fc/vs)·(1 − tanh²(x'/vs)))/m]]`
/// (the saturated input depends on `t` only, so the Jacobian does not).
pub fn tanh_jacobian(model: &WorkedModelTanh, x: [f64; 2]) -> [[f64; 2]; 2] {
    let th = (x[1] / model.vs).tanh();
    [
        [0.0, 1.0],
        [
            -(model.k + 3.0 * model.k3 * x[0] * x[0]) / model.m,
            -(model.c + model.fc / model.vs * (1.0 - th * th)) / model.m,
        ],
    ]
}

/// `WorkedModelTanh` with its analytic Jacobian ([`tanh_jacobian`]) given
/// to the stiff methods through `Model::jacobian` (the bare model leaves
/// it to forward differences). Same field to the last bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TanhWithJacobian(pub WorkedModelTanh);

impl Model for TanhWithJacobian {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn state_names(&self) -> Vec<String> {
        self.0.state_names()
    }
    #[inline]
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        self.0.rhs(t, x, mode, dx);
    }
    fn jacobian(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, jac: &mut SMatrix<f64, 2, 2>) -> bool {
        let j = tanh_jacobian(&self.0, [x[0], x[1]]);
        for (r, row) in j.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                jac[(r, c)] = *v;
            }
        }
        true
    }
}

/// The regularized lesson's reference state at [`T_END`]: filippov's
/// DOP853 at rtol 1e-13, atol 1e-15 (the peers bench's reference for the
/// same model with the explicit peers).
pub fn tanh_reference(model: &WorkedModelTanh) -> [f64; 2] {
    let opts = Options::default().rtol(1e-13).atol(1e-15);
    let sol =
        solve(model, Method::Dop853, (0.0, T_END), SVector::from(WorkedModelTanh::X0), &opts).expect("reference run");
    let (_, x) = sol.last().expect("end point");
    [x[0], x[1]]
}

/// The regularized lesson with filippov's `solve_stiff`: `method` (Ros4 or
/// Rodas5P) at `rtol`, `atol = rtol·1e-2`, over [0, [`T_END`]] from
/// `WorkedModelTanh::X0`, every accepted step stored (the default output);
/// with the analytic Jacobian ([`TanhWithJacobian`]) if `analytic`, else
/// the bare model (forward differences).
pub fn filippov_stiff_lesson(
    model: &WorkedModelTanh,
    method: Method,
    analytic: bool,
    rtol: f64,
) -> Result<StiffOutcome, String> {
    let opts = Options::default().rtol(rtol).atol(rtol * 1e-2);
    let (t_span, x0) = ((0.0, T_END), SVector::from(WorkedModelTanh::X0));
    let sol = if analytic {
        solve_stiff(TanhWithJacobian(*model), method, t_span, x0, &opts)
    } else {
        solve_stiff(*model, method, t_span, x0, &opts)
    }
    .map_err(|e| e.to_string())?;
    let (_, x) = sol.last().ok_or("no output")?;
    let s = &sol.stats;
    Ok(StiffOutcome {
        x: [x[0], x[1]],
        fevals: s.rhs_evals,
        jac_evals: s.jacobians,
        factorizations: s.factorizations,
        steps: s.steps,
        rejected: s.rejected,
        newton_fails: 0,
    })
}

/// The regularized lesson with diffsol 0.20's BDF (variable order 1–5,
/// Newton on the stage equation, LU by nalgebra): `WorkedModelTanh` given
/// through `OdeBuilder::rhs_implicit`, the RHS and the product of its
/// analytic Jacobian ([`tanh_jacobian`]) with a vector, at `rtol`,
/// `atol = rtol·1e-2`, stepped (`step` with a stop time) to [`T_END`]
/// without storing output.
pub fn diffsol_bdf_lesson(model: &WorkedModelTanh, rtol: f64) -> Result<StiffOutcome, String> {
    let p = *model;
    let (nrhs, njac) = (Cell::new(0usize), Cell::new(0usize));
    let problem = OdeBuilder::<NalgebraMat<f64>>::new()
        .rtol(rtol)
        .atol([rtol * 1e-2])
        .rhs_implicit(
            |y: &[f64], _p: &[f64], t: f64, dy: &mut [f64]| {
                nrhs.set(nrhs.get() + 1);
                let u = p.input(t).clamp(-p.umax, p.umax);
                let coulomb = p.fc * (y[1] / p.vs).tanh();
                dy[0] = y[1];
                dy[1] = filippov_problems::worked_model_acceleration(p.m, p.c, p.k, p.k3, p.b * u, y[0], y[1], coulomb);
            },
            |y: &[f64], _p: &[f64], _t: f64, v: &[f64], jv: &mut [f64]| {
                njac.set(njac.get() + 1);
                let j = tanh_jacobian(&p, [y[0], y[1]]);
                jv[0] = j[0][0] * v[0] + j[0][1] * v[1];
                jv[1] = j[1][0] * v[0] + j[1][1] * v[1];
            },
        )
        .init(|_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&WorkedModelTanh::X0), 2)
        .build()
        .map_err(|e| e.to_string())?;
    let mut solver = problem.bdf::<NalgebraLU<f64>>().map_err(|e| e.to_string())?;
    // diffsol's default limit (5,000 steps) ends the run at rtol 1e-10
    // before t = 20 (filippov's `max_steps` default is larger)
    solver.config_mut().maximum_number_timesteps = 10_000_000;
    solver.set_stop_time(T_END).map_err(|e| e.to_string())?;
    loop {
        match solver.step().map_err(|e| e.to_string())? {
            OdeSolverStopReason::InternalTimestep => {}
            OdeSolverStopReason::TstopReached => break,
            OdeSolverStopReason::RootFound(t, _) => return Err(format!("unexpected root at t = {t}")),
        }
    }
    let stats = solver.get_statistics();
    let y = solver.state().y;
    Ok(StiffOutcome {
        x: [y[0], y[1]],
        fevals: nrhs.get(),
        jac_evals: njac.get(),
        factorizations: stats.number_of_linear_solver_setups,
        steps: stats.number_of_steps,
        rejected: stats.number_of_error_test_failures,
        newton_fails: stats.number_of_nonlinear_solver_fails,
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

    /// The analytic Jacobian is the field's: central differences of the RHS
    /// agree to truncation (h²·|f‴|, h = 1e-6 relative) plus rounding
    /// (about 1e-16·|f|/h); 1e-6 relative leaves a wide margin over both.
    #[test]
    fn tanh_jacobian_is_the_fields() {
        let m = WorkedModelTanh::default();
        for (t, x) in [(0.3, [0.4, 0.0]), (2.0, [-0.2, 0.01]), (7.5, [0.9, -0.5]), (13.0, [0.1, 0.03])] {
            let j = tanh_jacobian(&m, x);
            for c in 0..2 {
                let h = 1e-6 * (1.0 + f64::abs(x[c]));
                let (mut xp, mut xm) = (SVector::from(x), SVector::from(x));
                xp[c] += h;
                xm[c] -= h;
                let (mut fp, mut fm) = (SVector::zeros(), SVector::zeros());
                m.rhs(t, &xp, &Mode::smooth(), &mut fp);
                m.rhs(t, &xm, &Mode::smooth(), &mut fm);
                for r in 0..2 {
                    let d = (fp[r] - fm[r]) / (2.0 * h);
                    assert!(
                        (d - j[r][c]).abs() < 1e-6 * (1.0 + j[r][c].abs()),
                        "t {t} x {x:?} ({r},{c}): {d} vs {}",
                        j[r][c]
                    );
                }
            }
        }
    }

    /// diffsol's BDF and filippov's Rosenbrock methods (analytic and
    /// finite-difference Jacobian) solve the same tanh model: end states
    /// within a few hundred times rtol of the DOP853 reference (global
    /// error over 20 s through the stick–slip layers), with the work the
    /// counts say each method does.
    #[test]
    fn bdf_and_rosenbrock_solve_the_tanh_lesson() {
        let model = WorkedModelTanh::default();
        let reference = tanh_reference(&model);
        let err = |x: [f64; 2]| (x[0] - reference[0]).abs().max((x[1] - reference[1]).abs());
        for rtol in [1e-6, 1e-8] {
            let b = diffsol_bdf_lesson(&model, rtol).unwrap();
            assert!(err(b.x) < 1e3 * rtol, "bdf {rtol}: {}", err(b.x));
            assert!(b.fevals > b.steps && b.jac_evals > 0 && b.factorizations > 0, "{b:?}");
            for method in [Method::Ros4, Method::Rodas5P] {
                for analytic in [true, false] {
                    let f = filippov_stiff_lesson(&model, method, analytic, rtol).unwrap();
                    assert!(err(f.x) < 1e3 * rtol, "{} analytic={analytic} {rtol}: {}", method.name(), err(f.x));
                    assert!(f.jac_evals > 0 && f.factorizations >= f.steps, "{f:?}");
                }
            }
        }
    }
}

//! Friction chains of N blocks (issue 18, target 3): the cost of an event
//! in the stuck regime at most linear in N, exits from sliding located
//! from the blocks each surface touches (`Model::rhs_component`) with the
//! same events as the whole-field path, and a component that contradicts
//! the field refused. Surfaces not declared independent (the sparse
//! coupled sliding field): the same events as the independent declaration
//! on chains, as the dense path on a banded (stacked blocks) and a dense
//! (blocks tied to one hub) coupling, work per event at most linear in N.

use filippov::elements::coulomb_force;
use filippov::nalgebra::{DVector, Dyn};
use filippov::{Guard, GuardId, Guards, Method, Mode, Model, Options, RunError, Solution, SolveError, State, solve};
use filippov_problems::FrictionChain;
use proptest::prelude::*;

/// The bench's chain (k = 1, kc = 0.5, Fc = 0.5, Fs = 1, belt 0.2), every
/// block within ±0.005 of the belt speed: all stick at once, then break
/// away one by one (`examples/stuck_chain.rs` with `DV=0.01`).
fn stuck_start(n: usize) -> (FrictionChain, DVector<f64>) {
    let model = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.01);
    (model, x0)
}

fn opts() -> Options {
    Options::default().rtol(1e-8).atol(1e-10)
}

/// The chain with its field by component hidden: every exit is located
/// on the whole sliding field (the engine's path for a model that gives
/// no [`Model::rhs_component`]), or with a wrong component (`scale ≠ 1`).
struct Whole<'a> {
    chain: &'a FrictionChain,
    /// `Some(s)`: components given, the accelerations scaled by `s`.
    component_scale: Option<f64>,
}

impl Model for Whole<'_> {
    type N = filippov::nalgebra::Dyn;
    fn dim(&self) -> Self::N {
        self.chain.dim()
    }
    fn rhs(&self, t: f64, x: &State<Self::N>, mode: &Mode, dx: &mut State<Self::N>) {
        self.chain.rhs(t, x, mode, dx);
    }
    fn rhs_component(&self, t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
        let s = self.component_scale?;
        self.chain.rhs_component(t, x, mode, c).map(|v| if c % 2 == 1 { s * v } else { v })
    }
    fn guards(&self) -> Guards {
        self.chain.guards()
    }
    fn guard(&self, id: GuardId, t: f64, x: &State<Self::N>, mode: &Mode) -> f64 {
        self.chain.guard(id, t, x, mode)
    }
}

fn run(
    model: &impl Model<N = filippov::nalgebra::Dyn>,
    x0: DVector<f64>,
    t_end: f64,
) -> Solution<filippov::nalgebra::Dyn> {
    match solve(model, Method::Dopri5, (0.0, t_end), x0, &opts()) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

/// The work of one event in the stuck regime grows at most linearly with
/// N. Measured in block evaluations (a whole RHS evaluation of the chain
/// is N of them, one component of the field 1): from N = 50 to N = 200,
/// linear growth is ×4; the bound allows ×5 (the per-event RHS counts
/// themselves vary by 25 % with N, as `friction::stuck_chain_…` measures:
/// 1.25 × 4), while quadratic growth (a stuck block costing an evaluation
/// of the chain per event of another block) would be ×16.
#[test]
fn stuck_chain_work_per_event_is_at_most_linear_in_n() {
    let per_event = |n: usize| {
        let (model, x0) = stuck_start(n);
        let sol = run(&model, x0, 5.0);
        let s = sol.stats;
        let events = sol.events.len() as f64;
        assert!(events >= 1.5 * n as f64, "N = {n}: {events} events (every block sticks, most break away)");
        assert!(s.component_evals > 0, "N = {n}: exits located by component");
        let blocks = s.rhs_evals as f64 * n as f64 + s.component_evals as f64;
        println!("N = {n}: {events} events, {:?}, {:.0} block evaluations per event", s, blocks / events);
        blocks / events
    };
    let (w50, w200) = (per_event(50), per_event(200));
    assert!(w200 <= 5.0 * w50, "block evaluations per event: {w50:.0} at N = 50, {w200:.0} at N = 200 (linear: ×4)");
}

/// Locating exits by component changes no event: the same log (times
/// bit for bit, kinds, guards) and the same steps as the whole-field path
/// (the components are the same arithmetic on the same interpolated
/// positions, so every multiplier sample is the same number).
#[test]
fn exits_by_component_give_the_whole_fields_events() {
    let (model, x0) = stuck_start(40);
    let by_component = run(&model, x0.clone(), 5.0);
    let whole = run(&Whole { chain: &model, component_scale: None }, x0, 5.0);
    assert!(by_component.stats.component_evals > 0);
    assert_eq!(whole.stats.component_evals, 0);
    assert!(by_component.stats.rhs_evals < whole.stats.rhs_evals, "fewer whole evaluations");
    assert_eq!(by_component.stats.steps, whole.stats.steps);
    assert_eq!(by_component.events.len(), whole.events.len());
    assert!(by_component.events.len() >= 60, "{} events", by_component.events.len());
    for (a, b) in by_component.events.iter().zip(&whole.events) {
        assert_eq!((a.t, a.guard, a.kind), (b.t, b.guard, b.kind));
    }
    let (xa, xb) = (by_component.last().unwrap().1, whole.last().unwrap().1);
    assert_eq!(xa, xb);
}

/// A component that is not what `rhs` computes (the accelerations
/// doubled) is refused where it would be used: `InvalidGuard` at the end
/// of the first step with an exit, naming the surface.
#[test]
fn a_component_that_contradicts_the_field_is_refused() {
    let (model, x0) = stuck_start(10);
    let wrong = Whole { chain: &model, component_scale: Some(2.0) };
    match solve(&wrong, Method::Dopri5, (0.0, 5.0), x0, &opts()) {
        Err(SolveError::Run(inc)) => match inc.error {
            RunError::InvalidGuard { reason, name, .. } => {
                assert!(reason.contains("rhs_component"), "{reason}");
                assert!(name.starts_with("slip"), "{name}");
            }
            e => panic!("expected InvalidGuard, got {e}"),
        },
        Ok(_) => panic!("a wrong component passed"),
        Err(e) => panic!("{e}"),
    }
}

/// The stuck start of [`stuck_start`] with the surfaces not declared
/// independent.
fn stuck_start_dependent(n: usize) -> (FrictionChain, DVector<f64>) {
    let model = FrictionChain::dependent(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.01);
    (model, x0)
}

/// Same event log (times bit for bit) and end state: the dependent
/// surfaces of a chain give exactly the independent declaration's numbers.
/// Each friction row reads only its own surface, so the probed structure
/// is diagonal, the band solve has p = q = 0 and divides `−r₋` by the
/// same difference of the same rows (`rhs_component` is `rhs`'s
/// arithmetic), and the field adds `α·(f₊ − f₋)` to the same rows.
fn assert_same_run(a: &Solution<Dyn>, b: &Solution<Dyn>, what: &str) {
    assert_eq!(a.events.len(), b.events.len(), "{what}: event count");
    for (ea, eb) in a.events.iter().zip(&b.events) {
        // (the two models' declarations have their own handles: by index)
        assert_eq!((ea.t, ea.guard.index(), ea.kind), (eb.t, eb.guard.index(), eb.kind), "{what}");
    }
    assert_eq!(a.stats.steps, b.stats.steps, "{what}: steps");
    assert_eq!(a.last().unwrap().1, b.last().unwrap().1, "{what}: end state");
}

/// The bench's stuck chain at N = 40: the dependent declaration gives the
/// independent one's run, with fewer whole evaluations than the dense
/// path's `k + 1` per sliding field would need (it makes one, the rows
/// that move come from the components).
#[test]
fn dependent_chain_gives_the_independent_declarations_run() {
    let (ind, x0) = stuck_start(40);
    let (dep, _) = stuck_start_dependent(40);
    let a = run(&ind, x0.clone(), 5.0);
    let b = run(&dep, x0, 5.0);
    assert!(a.events.len() >= 60, "{} events", a.events.len());
    assert_same_run(&a, &b, "N = 40");
    println!("independent {:?}\ndependent {:?}", a.stats, b.stats);
    assert!(b.stats.rhs_evals <= a.stats.rhs_evals, "dependent: no more whole evaluations than independent");
}

proptest! {
    #![proptest_config(crate::properties::config(24))]

    /// Random chains (N ≤ 30; friction, static bound, stiffnesses, belt
    /// and start random): the dependent declaration gives the independent
    /// one's events and end state, bit for bit (see [`assert_same_run`]).
    #[test]
    fn dependent_and_independent_chains_agree(
        n in 1usize..=30,
        fc in 0.2f64..1.0,
        extra in 0.0f64..1.0,
        k in 0.5f64..2.0,
        kc in 0.1f64..1.5,
        vb in 0.05f64..0.5,
        dv in 0.0f64..0.3,
    ) {
        let ind = FrictionChain::new(n, 1.0, k, kc, fc, fc + extra, vb);
        let dep = FrictionChain::dependent(n, 1.0, k, kc, fc, fc + extra, vb);
        let x0 = FrictionChain::spread_start(n, vb, dv);
        let a = run(&ind, x0.clone(), 4.0);
        let b = run(&dep, x0, 4.0);
        assert_same_run(&a, &b, &format!("N = {n}"));
    }
}

/// The dependent stuck chain's work per event grows at most linearly with
/// N (as `stuck_chain_work_per_event_is_at_most_linear_in_n` for the
/// independent one, same measure and bound: ×4 is linear, the dense
/// path's `k + 1` whole evaluations per sliding field would be ×16).
#[test]
fn dependent_stuck_chain_work_per_event_is_at_most_linear_in_n() {
    let per_event = |n: usize| {
        let (model, x0) = stuck_start_dependent(n);
        let sol = run(&model, x0, 5.0);
        let s = sol.stats;
        let events = sol.events.len() as f64;
        assert!(events >= 1.5 * n as f64, "N = {n}: {events} events");
        let blocks = s.rhs_evals as f64 * n as f64 + s.component_evals as f64;
        println!("dependent N = {n}: {events} events, {s:?}, {:.0} block evaluations per event", blocks / events);
        blocks / events
    };
    let (w50, w200) = (per_event(50), per_event(200));
    assert!(w200 <= 5.0 * w50, "block evaluations per event: {w50:.0} at N = 50, {w200:.0} at N = 200 (linear: ×4)");
}

/// Coupled friction surfaces: `n` blocks stacked on a belt, each tied to
/// the wall by a spring `k_i`; surface 0 is block 0 on the belt
/// (`v_0 − vb`), surface `i ≥ 1` block `i` on block `i − 1`
/// (`v_i − v_{i−1}`), whose friction acts on both blocks. Block `i`'s
/// acceleration reads surfaces `i` and `i + 1`, surface `i`'s rate the
/// rows of blocks `i` and `i − 1`: a tridiagonal multiplier matrix.
/// `hub`: every block `i ≥ 1` on block 0 instead (`v_i − v_0`), whose
/// acceleration then reads every surface: a dense matrix (an arrow).
/// `components`: the field given by component (the sparse path), or not
/// (the dense path with `k + 1` whole evaluations).
struct Stack {
    n: usize,
    k: Vec<f64>,
    fc: Vec<f64>,
    fs: Vec<f64>,
    vb: f64,
    hub: bool,
    components: bool,
    guards: Guards,
    slips: Vec<GuardId>,
}

impl Stack {
    fn new(n: usize, hub: bool, seed: u64) -> Self {
        let mut guards = Guards::new();
        // deterministic spread of stiffnesses and friction levels
        let r = |i: usize, salt: u64| ((i as u64 * 0x9E37_79B9 + seed * 7919 + salt) % 1000) as f64 / 1000.0;
        let k: Vec<f64> = (0..n).map(|i| 0.5 + r(i, 1)).collect();
        let fc: Vec<f64> = (0..n).map(|i| 0.3 + 0.4 * r(i, 2)).collect();
        let fs: Vec<f64> = (0..n).map(|i| fc[i] * (1.2 + 0.5 * r(i, 3))).collect();
        let slips = (0..n)
            .map(|i| {
                let grad = match i {
                    0 => vec![(1, 1.0)],
                    _ if hub => vec![(2 * i + 1, 1.0), (1, -1.0)],
                    _ => vec![(2 * i + 1, 1.0), (2 * i - 1, -1.0)],
                };
                guards.add(Guard::switching(format!("slip{i}")).affine(grad).set_valued())
            })
            .collect();
        Stack { n, k, fc, fs, vb: 0.2, hub, components: true, guards, slips }
    }

    fn below(&self, i: usize) -> Option<usize> {
        match i {
            0 => None,
            _ if self.hub => Some(0),
            _ => Some(i - 1),
        }
    }

    fn guard_value(&self, i: usize, x: impl Fn(usize) -> f64) -> f64 {
        x(2 * i + 1) - self.below(i).map_or(self.vb, |b| x(2 * b + 1))
    }

    fn acceleration(&self, i: usize, x: impl Fn(usize) -> f64, mode: &Mode) -> f64 {
        let mut f = -self.k[i] * x(2 * i) - coulomb_force(mode, self.slips[i], self.fc[i], self.fs[i]);
        // the reactions of the surfaces resting on block i
        for j in 1..self.n {
            if self.below(j) == Some(i) {
                f += coulomb_force(mode, self.slips[j], self.fc[j], self.fs[j]);
            }
        }
        f
    }
}

impl Model for Stack {
    type N = Dyn;
    fn dim(&self) -> Dyn {
        Dyn(2 * self.n)
    }
    fn rhs(&self, _t: f64, x: &DVector<f64>, mode: &Mode, dx: &mut DVector<f64>) {
        for i in 0..self.n {
            dx[2 * i] = x[2 * i + 1];
            dx[2 * i + 1] = self.acceleration(i, |j| x[j], mode);
        }
    }
    fn rhs_component(&self, _t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
        if !self.components || c >= 2 * self.n {
            return None;
        }
        Some(if c % 2 == 0 { x(c + 1) } else { self.acceleration(c / 2, x, mode) })
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &DVector<f64>, _mode: &Mode) -> f64 {
        if self.guards.contains(id) { self.guard_value(id.index(), |j| x[j]) } else { f64::NAN }
    }
}

/// Positions spread, every block moving with the belt: all stuck at t0.
fn stack_start(n: usize) -> DVector<f64> {
    let mut x0 = DVector::zeros(2 * n);
    for i in 0..n {
        x0[2 * i] = 0.3 * ((i as f64 * 0.618_033_988_7).fract() - 0.5);
        x0[2 * i + 1] = 0.2;
    }
    x0
}

/// The sparse path against the dense one on a coupled structure. The two
/// assemble the same matrix in different summation orders (`Σ w·(f₊ −
/// f₋)` over a gradient's two rows, against `Σ w·f₊ − Σ w·f₋`), so the
/// multipliers differ by a few ulp; that may change a step-size decision,
/// after which the runs differ by their integration errors (rtol 1e-8,
/// atol 1e-10 over 8 s): event times and states are compared to 1e-6.
fn sparse_matches_dense(n: usize, hub: bool) {
    let sparse = Stack::new(n, hub, 3);
    let dense = Stack { components: false, ..Stack::new(n, hub, 3) };
    let x0 = stack_start(n);
    let a = run(&sparse, x0.clone(), 8.0);
    let b = run(&dense, x0, 8.0);
    let what = format!("n = {n}, hub = {hub}");
    println!("{what}: sparse {:?}\ndense {:?}", a.stats, b.stats);
    assert!(a.events.len() >= n, "{what}: {} events (every surface sticks, some slip)", a.events.len());
    assert!(a.stats.component_evals > 0 && b.stats.component_evals == 0, "{what}: the two paths");
    assert!(a.stats.rhs_evals < b.stats.rhs_evals, "{what}: the sparse path makes fewer whole evaluations");
    assert_eq!(a.events.len(), b.events.len(), "{what}: event count");
    for (ea, eb) in a.events.iter().zip(&b.events) {
        assert_eq!((ea.guard.index(), ea.kind), (eb.guard.index(), eb.kind), "{what}");
        assert!((ea.t - eb.t).abs() <= 1e-6, "{what}: {} vs {}", ea.t, eb.t);
    }
    let (xa, xb) = (a.last().unwrap().1, b.last().unwrap().1);
    assert!((xa - xb).amax() <= 1e-6, "{what}: end states {}", (xa - xb).amax());
}

/// Stacked blocks: a tridiagonal coupling (the band path, p = q = 1).
#[test]
fn stacked_blocks_sparse_coupled_field_matches_the_dense_one() {
    sparse_matches_dense(12, false);
}

/// Every block on one hub block: the hub's row reads every surface (more
/// than the probe lists) and the matrix is dense, solved densely (the
/// fallback), with the same events as the dense path.
#[test]
fn blocks_tied_to_one_hub_sparse_coupled_field_matches_the_dense_one() {
    sparse_matches_dense(10, true);
}

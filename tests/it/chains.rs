//! Friction chains of N blocks (issue 18, target 3): the cost of an event
//! in the stuck regime at most linear in N, exits from sliding located
//! from the blocks each surface touches (`Model::rhs_component`) with the
//! same events as the whole-field path, and a component that contradicts
//! the field refused.

use filippov::nalgebra::DVector;
use filippov::{GuardId, Guards, Method, Mode, Model, Options, RunError, Solution, SolveError, State, solve};
use filippov_problems::FrictionChain;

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

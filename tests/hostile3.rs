//! Hostile tests, round 3: typed guard handles, the split errors, threads
//! and the public surface, attacked as a demanding user would.
//!
//! Every test asserts the correct behaviour; a defect that is not fixed is
//! `#[ignore = "reason"]`.

use std::error::Error as StdError;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use filippov::elements::{DeadZone, Friction, HysteresisRelayBlock, Quantizer, Relay, Saturation};
use filippov::nalgebra::{Const, DVector, Dyn, SVector};
use filippov::{
    Direction, Error, Event, EventKind, EventStates, Guard, GuardId, Guards, Incomplete, Method, Mode, Model,
    OutputError, RunError, Semantics, SetupError, Solution, SolveError, State, solve, solve_stiff,
};
use filippov_problems::{CoulombOscillator, Oscillator};

type Rhs = Box<dyn Fn(f64, &SVector<f64, 2>, &Mode, &mut SVector<f64, 2>) + Send + Sync>;
type GuardFn = Box<dyn Fn(GuardId, f64, &SVector<f64, 2>, &Mode) -> f64 + Send + Sync>;
type GuardsFn = Box<dyn Fn() -> Guards + Send + Sync>;

/// A 2-state model from closures, counting every evaluation of the model.
struct M2 {
    rhs: Rhs,
    guard: GuardFn,
    guards: GuardsFn,
    rhs_calls: AtomicUsize,
    guard_calls: AtomicUsize,
}

impl M2 {
    fn new(
        guards: impl Fn() -> Guards + Send + Sync + 'static,
        rhs: impl Fn(f64, &SVector<f64, 2>, &Mode, &mut SVector<f64, 2>) + Send + Sync + 'static,
        guard: impl Fn(GuardId, f64, &SVector<f64, 2>, &Mode) -> f64 + Send + Sync + 'static,
    ) -> Self {
        M2 {
            rhs: Box::new(rhs),
            guard: Box::new(guard),
            guards: Box::new(guards),
            rhs_calls: AtomicUsize::new(0),
            guard_calls: AtomicUsize::new(0),
        }
    }
    fn evals(&self) -> usize {
        self.rhs_calls.load(Ordering::Relaxed) + self.guard_calls.load(Ordering::Relaxed)
    }
}

impl Model for M2 {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        self.rhs_calls.fetch_add(1, Ordering::Relaxed);
        (self.rhs)(t, x, mode, dx)
    }
    fn guards(&self) -> Guards {
        (self.guards)()
    }
    fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, 2>, mode: &Mode) -> f64 {
        self.guard_calls.fetch_add(1, Ordering::Relaxed);
        (self.guard)(id, t, x, mode)
    }
}

fn x0() -> SVector<f64, 2> {
    SVector::from([1.0, 0.0])
}

fn opts() -> filippov::Options {
    filippov::Options::default().rtol(1e-10).atol(1e-12)
}

/// The run error of a run that must stop early (panics on success or a
/// setup error), with its partial solution.
fn run_err<N: filippov::nalgebra::Dim>(r: Result<Solution<N>, SolveError<N>>) -> Box<Incomplete<N>>
where
    filippov::nalgebra::DefaultAllocator: filippov::nalgebra::allocator::Allocator<N>,
{
    match r {
        Ok(_) => panic!("the run succeeded"),
        Err(SolveError::Setup(e)) => panic!("setup error instead of a run error: {e}"),
        Err(SolveError::Run(inc)) => inc,
    }
}

fn setup_err<N: filippov::nalgebra::Dim>(r: Result<Solution<N>, SolveError<N>>) -> SetupError
where
    filippov::nalgebra::DefaultAllocator: filippov::nalgebra::allocator::Allocator<N>,
{
    match r {
        Ok(_) => panic!("the run succeeded"),
        Err(SolveError::Setup(e)) => e,
        Err(SolveError::Run(inc)) => panic!("run error instead of a setup error: {}", inc.error),
    }
}

/// A relay oscillator `x'' = −sgn(x)` whose rhs reads `read` and whose
/// declaration is `decl()`, `s` its guard.
fn relay_model(decl: impl Fn() -> Guards + Send + Sync + 'static, s: GuardId, read: GuardId) -> M2 {
    M2::new(
        decl,
        move |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -m.sgn(read);
        },
        move |id, _t, x, _m| if id == s { x[0] } else { f64::NAN },
    )
}

// ---------------------------------------------------------------- handles

/// Two models cloned from one template declaration, each adding its own
/// guard after the clone: the two new guards have the same index and the
/// same declaration id, so a handle of one model passes for a guard of the
/// other, and the other model silently reads the wrong surface.
#[test]
fn diverging_clones_of_one_declaration_do_not_alias_handles() {
    let mut base = Guards::new();
    let s = base.add(Guard::switching("s").affine(vec![(0, 1.0)]));
    let mut ga = base.clone();
    let a_only = ga.add(Guard::kink("a_only").affine(vec![(1, 1.0)]));
    let mut gb = base.clone();
    let b_only = gb.add(Guard::kink("b_only").affine(vec![(1, 1.0)]));
    // different guards, different declarations after the divergence
    assert_ne!(ga, gb);
    assert_ne!(a_only, b_only, "two different guards of two diverged declarations share a handle");
    // a model declaring `ga` that reads `b_only` must be caught
    let model = M2::new(
        move || ga.clone(),
        move |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -m.sgn(s) + 0.0 * m.side(b_only);
        },
        move |id, _t, x, _m| {
            if id == s {
                x[0]
            } else if id == a_only {
                x[1]
            } else {
                f64::NAN
            }
        },
    );
    let inc = run_err(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
    assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, .. } if t == 0.0), "{:?}", inc.error);
}

/// `guards()` building a fresh declaration on every call while `rhs`
/// keeps the handles of the constructor's: a typed error at t0.
#[test]
fn a_declaration_rebuilt_per_call_is_caught_at_t0() {
    let mut g = Guards::new();
    let s = g.add(Guard::switching("s").affine(vec![(0, 1.0)]));
    let model = relay_model(
        || {
            let mut fresh = Guards::new();
            fresh.add(Guard::switching("s").affine(vec![(0, 1.0)]));
            fresh
        },
        s,
        s,
    );
    for method in [Method::Dopri5, Method::Rk4, Method::Ros4] {
        let o = if method == Method::Rk4 { opts().fixed_step(1e-3) } else { opts() };
        let inc = run_err(solve_stiff(&model, method, (0.0, 3.0), x0(), &o));
        // guard() compares with the stale handle: the run's guard 0 is not
        // handled (NaN), named, at t0; or the rhs read is foreign
        match &inc.error {
            RunError::NonFiniteGuard { t, guard: 0, name } => assert!(*t == 0.0 && name == "s"),
            RunError::ForeignGuardHandle { t, index: 0 } => assert_eq!(*t, 0.0),
            e => panic!("{method:?}: {e:?}"),
        }
        assert_eq!(inc.solution.guard_name(s), None, "a stale handle has no name in the run");
    }
}

#[test]
fn default_and_none_declarations_get_fresh_ids_on_first_add() {
    let mut a = Guards::default();
    let mut b = Guards::none();
    assert_eq!(a, b, "two empty declarations are equal");
    let ha = a.add(Guard::switching("s").affine(vec![(0, 1.0)]));
    let hb = b.add(Guard::switching("s").affine(vec![(0, 1.0)]));
    assert_ne!(ha, hb, "handles of two declarations must differ");
    assert_ne!(a, b);
    assert!(a.contains(ha) && !a.contains(hb) && b.contains(hb) && !b.contains(ha));
    assert_eq!(a.get(hb), None);
    assert_eq!(a.name(hb), None);
    // a model declaring `a` but reading `b`'s handle
    let a2 = a.clone();
    let model = relay_model(move || a2.clone(), ha, hb);
    let inc = run_err(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
    assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, index: 0 } if t == 0.0), "{:?}", inc.error);
    // and the right handle works
    let model = relay_model(move || a.clone(), ha, ha);
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    assert_eq!(sol.events[0].guard, ha);
    assert!((sol.events[0].t - 2f64.sqrt()).abs() < 1e-9);
}

/// The `FromIterator` path: handles from `id_at` work, handles of a
/// `Guards::new()` with the same guards in the same order do not.
#[test]
fn from_iterator_declarations_are_declarations_of_their_own() {
    let list = vec![Guard::switching("s").affine(vec![(0, 1.0)])];
    let collected: Guards = list.clone().into_iter().collect();
    let again: Guards = list.into_iter().collect();
    let s = collected.id_at(0).unwrap();
    let s_again = again.id_at(0).unwrap();
    assert_ne!(s, s_again);
    assert_eq!(collected.id_at(1), None);
    let c2 = collected.clone();
    let model = relay_model(move || c2.clone(), s, s_again);
    let inc = run_err(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
    assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, .. } if t == 0.0), "{:?}", inc.error);
    // the index path on the same declaration is fine
    let c3 = collected.clone();
    let model = M2::new(
        move || c3.clone(),
        |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -m.sgn_at(0);
        },
        |id, _t, x, _m| if id.index() == 0 { x[0] } else { f64::NAN },
    );
    let sol = solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()).unwrap();
    assert_eq!(sol.events[0].guard, s);
    // the index path beyond the declaration: out of range, with the time
    let c4 = collected.clone();
    let model = M2::new(
        move || c4.clone(),
        |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -m.sgn_at(0) + 0.0 * m.sgn_at(7);
        },
        |id, _t, x, _m| if id.index() == 0 { x[0] } else { f64::NAN },
    );
    let inc = run_err(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
    assert!(
        matches!(inc.error, RunError::GuardIndexOutOfRange { t, index: 7, guards: 1 } if t == 0.0),
        "{:?}",
        inc.error
    );
    assert!(inc.error.to_string().contains("t = 0"), "{}", inc.error);
}

/// The index is valid in the run's declaration, the declaration differs:
/// never read as the run's guard of that index.
#[test]
fn a_valid_index_of_another_declaration_is_foreign_in_every_read() {
    let mut mine = Guards::new();
    let s = mine.add(Guard::switching("s").affine(vec![(0, 1.0)]));
    let mut other = Guards::new();
    let o = other.add(Guard::switching("o").affine(vec![(0, 1.0)]));
    assert_eq!(s.index(), o.index());
    type Read = fn(&Mode, GuardId) -> f64;
    let reads: [Read; 3] = [|m, h| m.sgn(h), |m, h| m.side(h), |m, h| f64::from(u8::from(m.is_sliding(h)))];
    for read in reads {
        let mine = mine.clone();
        let model = M2::new(
            move || mine.clone(),
            move |_t, x, m, dx| {
                dx[0] = x[1];
                dx[1] = -m.sgn(s) + 0.0 * read(m, o);
            },
            move |id, _t, x, _m| if id == s { x[0] } else { f64::NAN },
        );
        let inc = run_err(solve(&model, Method::Dop853, (0.0, 3.0), x0(), &opts()));
        assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, index: 0 } if t == 0.0), "{:?}", inc.error);
        assert!(!inc.solution.is_empty(), "the partial solution keeps t0");
    }
}

/// A foreign read that only happens while sliding (inside the sliding
/// field's model evaluations): caught, at a finite time after t0.
#[test]
fn a_foreign_read_only_while_sliding_is_caught_when_it_happens() {
    let mut mine = Guards::new();
    let s = mine.add(Guard::switching("s").affine(vec![(0, 1.0), (1, 1.0)]));
    let mut other = Guards::new();
    let o = other.add(Guard::switching("o"));
    // sliding-mode controller: reaches s = x1 + x0 = 0, then slides
    let model = M2::new(
        move || mine.clone(),
        move |_t, x, m, dx| {
            dx[0] = x[1];
            let stray = if m.is_sliding(s) { m.sgn(o) } else { 0.0 };
            dx[1] = -2.0 * m.sgn(s) + stray;
        },
        move |id, _t, x, _m| if id == s { x[0] + x[1] } else { f64::NAN },
    );
    let inc = run_err(solve(&model, Method::Dopri5, (0.0, 10.0), SVector::from([1.0, 1.0]), &opts()));
    match inc.error {
        // s = 2 − t − t² reaches 0 at t = 1, where the slide begins: the
        // foreign read of the sliding field is caught there (before the
        // slide is logged)
        RunError::ForeignGuardHandle { t, index: 0 } => {
            assert!((t - 1.0).abs() < 1e-9, "caught at {t}, the slide begins at 1");
            assert!(inc.solution.last().unwrap().0 <= t);
        }
        e => panic!("{e:?}"),
    }
}

/// The model's `guard()` (not `rhs`) reads the mode with a foreign handle
/// (e.g. a moving threshold picked by a stray hysteresis block's side):
/// that read is as wrong as one in `rhs` and must be caught.
#[test]
fn a_foreign_read_inside_guard_is_caught() {
    let mut mine = Guards::new();
    let s = mine.add(Guard::kink("s"));
    let mut other = Guards::new();
    let o = other.add(Guard::kink("o"));
    let model = M2::new(
        move || mine.clone(),
        move |_t, _x, m, dx| {
            dx[0] = 1.0;
            dx[1] = m.side(s);
        },
        // the threshold: 1 on side +, 2 on side −, picked by the wrong handle
        move |id, _t, x, m| if id == s { x[0] - if m.side(o) > 0.0 { 1.0 } else { 2.0 } } else { f64::NAN },
    );
    let r = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.0, 0.0]), &opts());
    let inc = run_err(r);
    assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, .. } if t.is_finite()), "{:?}", inc.error);
}

/// Every element block built against a second declaration is caught when
/// the model's rhs evaluates it.
#[test]
fn every_element_block_against_another_declaration_is_caught() {
    type Eval = Box<dyn Fn(&Mode) -> f64 + Send + Sync>;
    let mut stray = Guards::new();
    let blocks: Vec<(&str, Eval)> = vec![
        ("saturation", {
            let b = Saturation::new(1.0, &mut stray, "sat");
            Box::new(move |m| b.eval(0.5, m))
        }),
        ("deadzone", {
            let b = DeadZone::new(0.1, &mut stray, "dz");
            Box::new(move |m| b.eval(0.5, m))
        }),
        ("relay", {
            let b = Relay::new(1.0, &mut stray, "relay");
            Box::new(move |m| b.eval(m))
        }),
        ("hysteresis", {
            let b = HysteresisRelayBlock::new(0.5, -0.5, 1.0, &mut stray, "hyst");
            Box::new(move |m| b.eval(m))
        }),
        ("friction", {
            let b = Friction::new(0.3, 0.5, &mut stray, "fr", 1);
            Box::new(move |m| b.eval(m))
        }),
        ("quantizer", {
            let b = Quantizer::new(0.1, 3, &mut stray, "q");
            Box::new(move |m| b.eval(m))
        }),
    ];
    for (name, eval) in blocks {
        let mut mine = Guards::new();
        let s = mine.add(Guard::switching("s").affine(vec![(0, 1.0)]));
        // pad so that every stray index is in range of the run's declaration
        for i in 0..12 {
            mine.add(Guard::observer(format!("pad{i}")).affine(vec![(1, 1.0)]));
        }
        let ids: Vec<GuardId> = mine.ids().collect();
        let model = M2::new(
            move || mine.clone(),
            move |_t, x, m, dx| {
                dx[0] = x[1];
                dx[1] = -m.sgn(s) + 1e-3 * eval(m);
            },
            move |id, _t, x, _m| {
                if id == s {
                    x[0]
                } else if ids.contains(&id) {
                    x[1] + 100.0
                } else {
                    f64::NAN
                }
            },
        );
        let inc = run_err(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
        assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, .. } if t == 0.0), "{name}: {:?}", inc.error);
    }
}

/// A model whose `guard()` answers for the wrong handle (two affine guards
/// swapped): the affine declarations contradict it, caught before the run.
#[test]
fn swapped_guard_values_contradict_the_affine_declarations() {
    let mut g = Guards::new();
    let a = g.add(Guard::observer("a").affine(vec![(0, 1.0)]));
    let b = g.add(Guard::observer("b").affine(vec![(1, 1.0)]));
    let model = M2::new(
        move || g.clone(),
        |_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        },
        move |id, _t, x, _m| {
            if id == a {
                x[1] - 0.3
            } else if id == b {
                x[0]
            } else {
                f64::NAN
            }
        },
    );
    match solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.7, 0.2]), &opts()) {
        Err(SolveError::Setup(SetupError::InvalidGuard { name, .. })) => assert!(name == "a" || name == "b"),
        Err(SolveError::Run(inc)) => {
            assert!(matches!(inc.error, RunError::InvalidGuard { t, .. } if t.is_finite()), "{:?}", inc.error)
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("a swapped guard went through"),
    }
}

#[test]
fn solution_lookups_with_foreign_handles_find_nothing() {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.3, 0.3, 0.0);
    let sol = solve(&model, Method::Dopri5, (0.0, 10.0), SVector::from([1.0, 0.0]), &opts()).unwrap();
    assert!(!sol.events.is_empty());
    let slip = model.slip();
    assert_eq!(sol.guard_name(slip), Some("slip"));
    assert_eq!(sol.events_of(slip).count(), sol.events.len());
    // a same-index handle of another declaration, and a twin model's handle
    let mut other = Guards::new();
    let foreign = other.add(Guard::switching("slip"));
    assert_eq!(foreign.index(), slip.index());
    assert_ne!(foreign, slip);
    assert_eq!(sol.guard_name(foreign), None);
    assert_eq!(sol.events_of(foreign).count(), 0);
    let twin = CoulombOscillator::new(1.0, 1.0, 0.0, 0.3, 0.3, 0.0);
    assert_ne!(twin.slip(), slip, "two models built alike have different handles");
    assert_eq!(sol.guard_name(twin.slip()), None);
    // the declaration of a clone of the model is the same declaration
    let g = model.guards();
    assert!(g.contains(slip) && !g.contains(twin.slip()));
    // into_dyn keeps the lookups
    let d = sol.clone().into_dyn();
    assert_eq!(d.guard_name(slip), Some("slip"));
    assert_eq!(d.guard_name(foreign), None);
    // the events CSV: guard column = index, name = declared name
    let mut csv = Vec::new();
    sol.write_events_csv_to(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,guard,kind,name,side_before,side_after,x,xdot"));
    for (line, e) in lines.zip(&sol.events) {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(cols.len(), 8, "{line}");
        assert_eq!(cols[1], e.guard.to_string());
        assert_eq!(cols[2], e.kind.name());
        assert_eq!(cols[3], "slip");
        assert_eq!(cols[0].parse::<f64>().unwrap(), e.t);
    }
}

/// The events CSV header must not depend on whether any event happened:
/// with `EventStates::Never` a run with events has no state columns, and
/// a run without events should not either.
#[test]
fn events_csv_header_does_not_depend_on_whether_events_happened() {
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.3, 0.3, 0.0);
    let o = opts().event_states(EventStates::Never);
    let header = |t_end: f64| {
        let sol = solve(&model, Method::Dopri5, (0.0, t_end), SVector::from([1.0, 0.0]), &o).unwrap();
        let mut csv = Vec::new();
        sol.write_events_csv_to(&mut csv).unwrap();
        (sol.events.len(), String::from_utf8(csv).unwrap().lines().next().unwrap().to_string())
    };
    let (n_short, h_short) = header(0.01);
    let (n_long, h_long) = header(10.0);
    assert_eq!(n_short, 0);
    assert!(n_long > 0);
    assert_eq!(h_short, h_long);
}

#[test]
fn mode_constructors_by_hand_do_not_panic_on_misuse() {
    let mut g = Guards::new();
    let a = g.add(Guard::switching("a"));
    let loose = Mode::from_signs(vec![-1.0, 1.0]);
    assert_eq!(loose.sgn(a), -1.0);
    assert_eq!(loose.sgn_at(5), 0.0);
    assert!(!loose.is_sliding_at(5));
    assert_eq!(loose.side_at(5), 1.0);
    let empty = Mode::from_signs(vec![]);
    assert_eq!(empty.sgn(a), 0.0);
    assert_eq!(empty.label(), "");
    let smooth = Mode::smooth();
    assert!(smooth.is_empty() && !smooth.any_sliding());
    assert_eq!(smooth.sgn(a), 0.0);
    // a NaN sign by hand: side is +1 (documented "+1 for exactly zero";
    // NaN is neither), label does not panic
    let nan = Mode::from_signs(vec![f64::NAN]);
    assert_eq!(nan.label().len(), 1);
}

// ----------------------------------------------------------------- errors

/// A model that must never be evaluated.
fn counting_coulomb() -> M2 {
    let mut g = Guards::new();
    let s = g.add(Guard::switching("s").affine(vec![(1, 1.0)]).set_valued());
    M2::new(
        move || g.clone(),
        move |_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0] - 0.3 * m.sgn(s);
        },
        move |id, _t, x, _m| if id == s { x[1] } else { f64::NAN },
    )
}

fn counting_smooth() -> M2 {
    M2::new(
        Guards::none,
        |_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        },
        |_id, _t, _x, _m| f64::NAN,
    )
}

#[test]
fn every_setup_error_comes_back_before_any_model_evaluation() {
    use filippov::Options;
    let nan = f64::NAN;
    type Case = (&'static str, (f64, f64), SVector<f64, 2>, Options);
    let cases: Vec<Case> = vec![
        ("empty span", (1.0, 1.0), x0(), opts()),
        ("reversed span", (1.0, 0.0), x0(), opts()),
        ("nan t0", (nan, 1.0), x0(), opts()),
        ("inf t_end", (0.0, f64::INFINITY), x0(), opts()),
        ("nan x0", (0.0, 1.0), SVector::from([nan, 0.0]), opts()),
        ("inf x0", (0.0, 1.0), SVector::from([0.0, f64::NEG_INFINITY]), opts()),
        ("nan rtol", (0.0, 1.0), x0(), opts().rtol(nan)),
        ("rtol and atol zero", (0.0, 1.0), x0(), opts().rtol(0.0).atol(0.0)),
        ("rtol below 10 eps", (0.0, 1.0), x0(), opts().rtol(1e-17)),
        ("negative atol", (0.0, 1.0), x0(), opts().atol(-1e-9)),
        ("inf atol", (0.0, 1.0), x0(), opts().atol(f64::INFINITY)),
        ("per-component rtol wrong length", (0.0, 1.0), x0(), opts().rtol(vec![1e-6; 3])),
        ("per-component atol nan", (0.0, 1.0), x0(), opts().atol(vec![1e-9, nan])),
        ("max_step 0", (0.0, 1.0), x0(), opts().max_step(0.0)),
        ("max_step nan", (0.0, 1.0), x0(), opts().max_step(nan)),
        ("min_step > max_step", (0.0, 1.0), x0(), opts().max_step(0.1).min_step(0.2)),
        ("min_step nan", (0.0, 1.0), x0(), opts().min_step(nan)),
        ("first_step 0", (0.0, 1.0), x0(), opts().first_step(0.0)),
        ("first_step inf", (0.0, 1.0), x0(), opts().first_step(f64::INFINITY)),
        ("fixed_step nan", (0.0, 1.0), x0(), opts().fixed_step(nan)),
        ("tanh nan", (0.0, 1.0), x0(), opts().semantics(Semantics::Tanh(nan))),
        ("tanh negative", (0.0, 1.0), x0(), opts().semantics(Semantics::Tanh(-1.0))),
        ("tanh zero", (0.0, 1.0), x0(), opts().semantics(Semantics::Tanh(0.0))),
        ("chatter_span nan", (0.0, 1.0), x0(), opts().chatter_span(nan)),
        ("chatter_span negative", (0.0, 1.0), x0(), opts().chatter_span(-1.0)),
        ("chatter_span inf", (0.0, 1.0), x0(), opts().chatter_span(f64::INFINITY)),
        ("guard_resolution negative", (0.0, 1.0), x0(), opts().guard_resolution(-1.0)),
        ("guard_resolution nan", (0.0, 1.0), x0(), opts().guard_resolution(nan)),
        ("guard_resolution 0", (0.0, 1.0), x0(), opts().guard_resolution(0.0)),
        ("grid unsorted", (0.0, 1.0), x0(), opts().grid(vec![0.5, 0.2])),
        ("grid outside", (0.0, 1.0), x0(), opts().grid(vec![0.5, 2.0])),
        ("grid nan", (0.0, 1.0), x0(), opts().grid(vec![nan])),
        ("uniform grid dt 0", (0.0, 1.0), x0(), opts().uniform_grid(0.0, 1.0, 0.0)),
    ];
    for (what, span, x, o) in cases {
        for guarded in [false, true] {
            for method in [Method::Dopri5, Method::Dop853, Method::Rk4, Method::Ros4] {
                let model = if guarded { counting_coulomb() } else { counting_smooth() };
                let e = setup_err(solve_stiff(&model, method, span, x, &o));
                assert_eq!(model.evals(), 0, "{what} ({method:?}, guarded {guarded}): {e}");
                if method != Method::Ros4 {
                    let model = if guarded { counting_coulomb() } else { counting_smooth() };
                    let e2 = setup_err(solve(&model, method, span, x, &o));
                    assert_eq!(format!("{e:?}"), format!("{e2:?}"), "{what}: solve and solve_stiff disagree");
                    assert_eq!(model.evals(), 0, "{what} ({method:?}): {e2}");
                }
                assert!(!e.to_string().is_empty());
            }
        }
    }
}

/// Public `Options` fields set directly (bypassing the builders).
#[test]
fn options_fields_set_directly_are_checked_too() {
    let model = counting_coulomb();
    let mut o = opts();
    o.chatter_span = f64::NAN;
    assert!(matches!(
        setup_err(solve(&model, Method::Dopri5, (0.0, 1.0), x0(), &o)),
        SetupError::InvalidStep { what: "chatter_span", .. }
    ));
    let mut o = opts();
    o.guard_resolution = Some(-1.0);
    assert!(matches!(
        setup_err(solve(&model, Method::Dopri5, (0.0, 1.0), x0(), &o)),
        SetupError::InvalidStep { what: "guard_resolution", .. }
    ));
    let mut o = opts();
    o.grid = Some(vec![0.0, f64::NAN]);
    assert!(matches!(
        setup_err(solve(&model, Method::Dopri5, (0.0, 1.0), x0(), &o)),
        SetupError::InvalidGrid { index: 1, .. }
    ));
    assert_eq!(model.evals(), 0);
    // budgets of zero: typed run errors with a finite time, never a panic
    let mut o = opts();
    o.max_events = 0;
    let inc = run_err(solve(&model, Method::Dopri5, (0.0, 10.0), x0(), &o));
    assert!(
        matches!(inc.error, RunError::TooManyEvents { t, max_events: 0 } if t.is_finite() && t > 0.0),
        "{:?}",
        inc.error
    );
    assert!(!inc.solution.is_empty());
    let mut o = opts();
    o.max_steps = 0;
    let inc = run_err(solve(&model, Method::Dopri5, (0.0, 10.0), x0(), &o));
    assert!(matches!(inc.error, RunError::TooManySteps { t, .. } if t == 0.0), "{:?}", inc.error);
    assert_eq!(inc.solution.t, vec![0.0]);
    let inc = run_err(solve(counting_smooth(), Method::Dop853, (0.0, 10.0), x0(), &o));
    assert!(matches!(inc.error, RunError::TooManySteps { t, .. } if t == 0.0), "{:?}", inc.error);
    assert_eq!(inc.solution.t, vec![0.0]);
}

#[test]
fn rk4_without_a_fixed_step_is_a_typed_error_not_a_panic() {
    for guarded in [false, true] {
        let model = if guarded { counting_coulomb() } else { counting_smooth() };
        match solve(&model, Method::Rk4, (0.0, 1.0), x0(), &opts()) {
            Ok(sol) => assert!(sol.last().unwrap().0 == 1.0),
            Err(SolveError::Setup(e)) => {
                assert!(matches!(e, SetupError::InvalidStep { .. }), "{e:?}");
                assert_eq!(model.evals(), 0, "{e}");
            }
            Err(SolveError::Run(inc)) => panic!("{}", inc.error),
        }
    }
}

#[test]
fn solve_refuses_ros4_whatever_else_is_wrong() {
    for model in [counting_smooth(), counting_coulomb()] {
        let e = setup_err(solve(&model, Method::Ros4, (0.0, 1.0), x0(), &opts()));
        assert_eq!(e, SetupError::NeedsSolveStiff { method: Method::Ros4 });
        assert!(e.to_string().contains("solve_stiff"), "{e}");
        assert_eq!(model.evals(), 0);
    }
    // a Dyn model as well
    let m = filippov_problems::OscillatorBank { n: 2 };
    let x = DVector::from_vec(vec![1.0, 0.0, 1.0, 0.0]);
    let e = setup_err(solve(&m, Method::Ros4, (0.0, 1.0), x.clone(), &opts()));
    assert!(matches!(e, SetupError::NeedsSolveStiff { .. }));
    // and solve_stiff takes it
    assert!(solve_stiff(&m, Method::Ros4, (0.0, 1.0), x, &opts()).is_ok());
}

/// Every run error observed keeps a finite `t`, the partial solution ends
/// at or before it, and its message names the time.
#[test]
fn run_errors_have_finite_times_partial_solutions_and_timed_messages() {
    let mut failures: Vec<Box<Incomplete<Const<2>>>> = Vec::new();
    // NaN derivative after t = 0.5
    let nanny = M2::new(
        Guards::none,
        |t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = if t > 0.5 { f64::NAN } else { -x[0] };
        },
        |_id, _t, _x, _m| f64::NAN,
    );
    failures.push(run_err(solve(&nanny, Method::Dopri5, (0.0, 1.0), x0(), &opts())));
    // too many steps
    failures.push(run_err(solve(&nanny, Method::Dopri5, (0.0, 1.0), x0(), &opts().max_steps(3))));
    // a guard turning NaN mid-run
    let mut g = Guards::new();
    let s = g.add(Guard::observer("s"));
    let nan_guard = M2::new(
        move || g.clone(),
        |_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        },
        move |id, t, x, _m| if id == s && t < 0.3 { x[0] + 2.0 } else { f64::NAN },
    );
    failures.push(run_err(solve(&nan_guard, Method::Dop853, (0.0, 1.0), x0(), &opts())));
    // foreign handle
    let mut other = Guards::new();
    let o = other.add(Guard::switching("o"));
    let mut mine = Guards::new();
    let ms = mine.add(Guard::switching("s").affine(vec![(0, 1.0)]));
    failures.push(run_err(solve(
        relay_model(move || mine.clone(), ms, o),
        Method::Rk4,
        (0.0, 1.0),
        x0(),
        &opts().fixed_step(0.01),
    )));
    for inc in failures {
        let t = inc.error.t();
        assert!(t.is_finite(), "{:?}", inc.error);
        assert!(!inc.solution.is_empty(), "{:?}: the partial solution is empty", inc.error);
        let (t_last, x_last) = inc.solution.last().unwrap();
        assert!(t_last <= t, "{:?}: solution runs past the error ({t_last} > {t})", inc.error);
        assert!(x_last.iter().all(|v| v.is_finite()));
        let msg = inc.error.to_string();
        assert!(msg.contains("t = "), "message does not name the time: {msg}");
        // SolveError's Display and source
        let se: SolveError<Const<2>> = SolveError::Run(inc.clone());
        assert!(se.to_string().contains(&msg) || se.to_string().contains("t = "), "{se}");
        let src = se.source().expect("a run error has a source");
        assert_eq!(src.to_string(), msg);
        assert!(src.downcast_ref::<RunError>().is_some());
        assert_eq!(se.error().t(), Some(t));
        let top: Error = se.into();
        assert_eq!(top.t(), Some(t));
    }
}

#[test]
fn output_error_chains_to_the_io_error_through_every_wrapper() {
    let sol = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 1.0), x0(), &opts()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no/such/dir/trace.csv");
    let e: OutputError = sol.write_csv(&path).unwrap_err();
    assert_eq!(e.path(), path.as_path());
    assert!(e.to_string().contains("trace.csv"), "{e}");
    let io = e.source().and_then(|s| s.downcast_ref::<std::io::Error>()).expect("io source");
    assert_eq!(io.kind(), e.io_error().kind());
    // through the top-level Error (transparent) and a Box<dyn Error>
    let top: Error = e.clone().into();
    assert_eq!(top.to_string(), e.to_string());
    let chain_has_io = |mut err: &(dyn StdError + 'static)| loop {
        if err.downcast_ref::<std::io::Error>().is_some() {
            return true;
        }
        match err.source() {
            Some(s) => err = s,
            None => return false,
        }
    };
    assert!(chain_has_io(&top), "Error::Output loses the io::Error");
    let boxed: Box<dyn StdError + Send + Sync> = Box::new(top);
    assert!(chain_has_io(&*boxed));
    // events CSV too, and no temporary left behind
    let e2 = sol.write_events_csv(dir.path().join("missing/ev.csv")).unwrap_err();
    assert!(e2.source().is_some());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "a temporary was left behind");
}

#[test]
fn question_mark_into_boxed_errors_for_every_error_type() {
    fn run_const() -> Result<(), Box<dyn StdError + Send + Sync>> {
        let _sol = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (1.0, 0.0), x0(), &opts())?;
        Ok(())
    }
    fn run_dyn() -> Result<(), Box<dyn StdError + Send + Sync>> {
        let m = filippov_problems::OscillatorBank { n: 1 };
        let _sol = solve(&m, Method::Dopri5, (0.0, 1.0), DVector::from_vec(vec![f64::NAN, 0.0]), &opts())?;
        Ok(())
    }
    fn run_top() -> Result<(), Error> {
        let _sol = solve(Oscillator { omega: 1.0 }, Method::Dopri5, (0.0, 1.0), x0(), &opts().max_steps(1))?;
        Ok(())
    }
    fn run_top_boxed() -> Result<(), Box<dyn StdError + Send + Sync + 'static>> {
        run_top()?;
        Ok(())
    }
    let e = run_const().unwrap_err();
    assert!(e.downcast_ref::<SolveError<Const<2>>>().is_some());
    let e = run_dyn().unwrap_err();
    let se = e.downcast_ref::<SolveError<Dyn>>().expect("SolveError<Dyn>");
    assert!(matches!(se.setup_error(), Some(SetupError::NonFiniteInitialState { component: 0, .. })));
    assert!(matches!(run_top(), Err(Error::Run(RunError::TooManySteps { .. }))));
    assert!(run_top_boxed().unwrap_err().downcast_ref::<Error>().is_some());
}

// ---------------------------------------------------------------- threads

const fn assert_send_sync<T: Send + Sync>() {}
const _: () = assert_send_sync::<Solution<Dyn>>();
const _: () = assert_send_sync::<Incomplete<Dyn>>();
const _: () = assert_send_sync::<SolveError<Dyn>>();
const _: () = assert_send_sync::<SolveError<Const<3>>>();
const _: () = assert_send_sync::<Error>();
const _: () = assert_send_sync::<SetupError>();
const _: () = assert_send_sync::<RunError>();
const _: () = assert_send_sync::<OutputError>();
const _: () = assert_send_sync::<Guards>();
const _: () = assert_send_sync::<Guard>();
const _: () = assert_send_sync::<GuardId>();
const _: () = assert_send_sync::<Event>();
const _: () = assert_send_sync::<filippov::Options>();
const _: () = assert_send_sync::<Saturation>();
const _: () = assert_send_sync::<DeadZone>();
const _: () = assert_send_sync::<Relay>();
const _: () = assert_send_sync::<HysteresisRelayBlock>();
const _: () = assert_send_sync::<Friction>();
const _: () = assert_send_sync::<Quantizer>();
const _: () = assert_send_sync::<CoulombOscillator>();
const fn assert_send<T: Send>() {}
// a Mode is handed to the model by reference inside one run; it must at
// least move between threads (a user may build one per worker)
const _: () = assert_send::<Mode>();

#[test]
fn solve_from_many_threads_on_a_shared_guarded_model_gives_identical_answers() {
    let model = Arc::new(CoulombOscillator::new(1.0, 1.0, 0.05, 0.3, 0.5, 0.2));
    let o = Arc::new(opts().dense_output(true));
    let reference = solve(&*model, Method::Dopri5, (0.0, 20.0), x0(), &o).unwrap();
    let handles: Vec<_> = (0..8)
        .map(|i| {
            let (model, o) = (Arc::clone(&model), Arc::clone(&o));
            std::thread::spawn(move || {
                let method = if i % 2 == 0 { Method::Dopri5 } else { Method::Ros4 };
                (method, solve_stiff(&*model, method, (0.0, 20.0), x0(), &o).unwrap())
            })
        })
        .collect();
    for h in handles {
        let (method, sol) = h.join().unwrap();
        if method == Method::Dopri5 {
            assert_eq!(sol.t, reference.t);
            assert_eq!(sol.x, reference.x);
            assert_eq!(sol.events, reference.events);
        }
        assert_eq!(sol.guard_name(model.slip()), Some("slip"));
        assert!(sol.events_of(model.slip()).count() > 0);
    }
}

/// Handles minted concurrently on many threads are all distinct.
#[test]
fn declarations_minted_concurrently_never_share_an_id() {
    let ids: Vec<GuardId> = (0..8)
        .map(|_| {
            std::thread::spawn(|| {
                (0..200)
                    .map(|_| {
                        let mut g = Guards::new();
                        g.add(Guard::kink("k"))
                    })
                    .collect::<Vec<_>>()
            })
        })
        .collect::<Vec<_>>()
        .into_iter()
        .flat_map(|h| h.join().unwrap())
        .collect();
    let mut sorted = ids.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), ids.len());
}

// ------------------------------------------------------------ api surface

#[test]
fn event_guard_comparisons_and_ordering() {
    let mut g = Guards::new();
    let a = g.add(Guard::terminal("a").affine(vec![(0, 1.0)]).direction(Direction::Falling));
    let b = g.add(Guard::observer("b").affine(vec![(1, 1.0)]));
    assert!(a < b, "handles order by index");
    assert_eq!(a.to_string(), "0");
    assert_eq!(b.to_string(), "1");
    let g2 = g.clone();
    let model = M2::new(
        move || g2.clone(),
        |_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        },
        move |id, _t, x, _m| {
            if id == a {
                x[0]
            } else if id == b {
                x[1]
            } else {
                f64::NAN
            }
        },
    );
    let sol = solve(&model, Method::Dop853, (0.0, 10.0), x0(), &opts()).unwrap();
    let (t_stop, which) = sol.terminated.expect("terminated");
    assert_eq!(which, a);
    assert!((t_stop - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    assert!(sol.events.iter().all(|e| e.guard == a || e.guard == b));
    assert_eq!(sol.events_of(a).count(), 1);
    assert_eq!(sol.events.last().unwrap().kind, EventKind::Terminal);
    // eval past the terminal event: None
    assert_eq!(sol.last().unwrap().0, t_stop);
}

/// A generic user function over any dimension calling `solve`: compiles
/// with only `Allocator<N>`.
fn generic_final<M: Model>(m: M, x: State<M::N>) -> Option<State<M::N>>
where
    filippov::nalgebra::DefaultAllocator: filippov::nalgebra::allocator::Allocator<M::N>,
{
    solve(m, Method::Dopri5, (0.0, 1.0), x, &opts()).ok().and_then(|s| s.last().map(|(_, x)| x.clone()))
}

#[test]
fn generic_callers_over_dyn_and_const() {
    assert!(generic_final(Oscillator { omega: 1.0 }, x0()).is_some());
    let m = filippov_problems::OscillatorBank { n: 1 };
    assert!(generic_final(&m, DVector::from_vec(vec![1.0, 0.0])).is_some());
    // wrong Dyn length: a typed setup error
    let e = setup_err(solve(&m, Method::Dopri5, (0.0, 1.0), DVector::from_vec(vec![1.0]), &opts()));
    assert!(matches!(e, SetupError::DimensionMismatch { expected: 2, got: 1, .. }), "{e:?}");
}

/// `Guard`'s public fields set by hand to something invalid: a typed setup
/// error naming the guard, before any model evaluation.
#[test]
fn guard_fields_set_by_hand_are_checked_before_the_run() {
    let cases: Vec<(&str, Guard)> = vec![
        ("gradient index beyond the state", Guard::switching("g").affine(vec![(5, 1.0)])),
        ("nan coefficient", Guard::switching("g").affine(vec![(0, f64::NAN)])),
        ("infinite coefficient", Guard::kink("g").affine(vec![(1, f64::INFINITY)])),
        ("independent without gradient", Guard::switching("g").independent()),
        ("empty gradient", Guard::switching("g").affine(vec![])),
    ];
    for (what, guard) in cases {
        let mut g = Guards::new();
        let id = g.add(guard);
        let model = M2::new(
            move || g.clone(),
            move |_t, x, m, dx| {
                dx[0] = x[1];
                dx[1] = -m.sgn(id);
            },
            move |h, _t, x, _m| if h == id { x[0] } else { f64::NAN },
        );
        match solve(&model, Method::Dopri5, (0.0, 1.0), x0(), &opts()) {
            Err(SolveError::Setup(SetupError::InvalidGuard { guard: 0, name, .. })) => {
                assert_eq!(name, "g", "{what}");
                assert_eq!(model.evals(), 0, "{what}: evaluated before the setup error");
            }
            Err(SolveError::Setup(e)) => panic!("{what}: {e:?}"),
            Err(SolveError::Run(inc)) => {
                // contradicted at t0 (e.g. an empty gradient: h = const): a
                // typed error naming the guard
                assert!(
                    matches!(&inc.error, RunError::InvalidGuard { guard: 0, t, .. } if *t == 0.0),
                    "{what}: {:?}",
                    inc.error
                )
            }
            Ok(_) => panic!("{what}: accepted"),
        }
    }
}

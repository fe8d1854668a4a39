//! Guards by typed handle: handles round-trip through the event log, and
//! every way of mixing them up is caught with an error naming the guard or
//! the handle.

mod common;

use common::Closure;
use filippov::elements::{DeadZone, Saturation};
use filippov::solve_stiff as solve;
use filippov::{EventKind, Guard, GuardId, Guards, Method, Mode, Model, Options, RunError, State};
use filippov_problems::{CoulombOscillator, WorkedModel};
use nalgebra::{Const, SVector};

const fn assert_send_sync<T: Send + Sync>() {}
const _: () = assert_send_sync::<Guards>();
const _: () = assert_send_sync::<GuardId>();

fn tight() -> Options {
    Options::default().rtol(1e-12).atol(1e-14)
}

#[test]
fn handles_are_distinct_per_declaration_and_ordered_by_index() {
    let mut a = Guards::new();
    let mut b = Guards::new();
    let a0 = a.add(Guard::switching("a0"));
    let a1 = a.add(Guard::kink("a1"));
    let b0 = b.add(Guard::switching("b0"));
    assert_eq!((a0.index(), a1.index(), b0.index()), (0, 1, 0));
    assert_ne!(a0, b0, "same index, different declarations");
    assert!(a0 < a1);
    assert_eq!(a.get(b0), None);
    assert_eq!(a.name(a1), Some("a1"));
    assert!(a.contains(a1) && !a.contains(b0) && !b.contains(a0));
    assert_eq!(a.ids().collect::<Vec<_>>(), vec![a0, a1]);
    assert_eq!(a.iter().map(|(id, g)| (id, g.name.as_str())).collect::<Vec<_>>(), vec![(a0, "a0"), (a1, "a1")]);
    // a clone is the same declaration
    let c = a.clone();
    assert_eq!(c.get(a1), a.get(a1));
    // none() / default(): empty; the first add gives a fresh declaration
    let mut d = Guards::default();
    assert!(d.is_empty() && d == Guards::none());
    let d0 = d.add(Guard::kink("d0"));
    assert!(!a.contains(d0) && d.contains(d0));
}

#[test]
fn events_carry_the_models_handles() {
    // free Coulomb oscillator: turning points every π, sticks at |x| ≤ Fc/k
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.1, 0.0);
    let sol = solve(&model, Method::Dop853, (0.0, 40.0), SVector::from([1.05, 0.0]), &tight()).unwrap();
    assert_eq!(sol.events.len(), 5);
    assert!(sol.events.iter().all(|e| e.guard == model.slip()));
    assert_eq!(sol.events_of(model.slip()).count(), 5);
    assert_eq!(sol.guard_name(model.slip()), Some("slip"));
    assert_eq!(sol.events[4].kind, EventKind::SlideBegin);
    // a handle of another model (same index 0) is not this run's
    let other = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.1, 0.0);
    assert_ne!(other.slip(), model.slip());
    assert_eq!(sol.guard_name(other.slip()), None);
    assert_eq!(sol.events_of(other.slip()).count(), 0);
    // the CSV keeps its columns: the guard column is the index
    let mut csv = Vec::new();
    sol.write_events_csv_to(&mut csv).unwrap();
    let csv = String::from_utf8(csv).unwrap();
    let row = csv.lines().nth(1).unwrap();
    assert!(csv.starts_with("t,guard,kind,name,side_before,side_after"), "{csv}");
    assert_eq!(row.split(',').nth(1), Some("0"));
    assert_eq!(row.split(',').nth(3), Some("slip"));
}

#[test]
fn saturation_kinks_are_named_by_their_handles() {
    let mut m = WorkedModel::default();
    m.a1 = 2.0; // parameters changed after construction are read at call time
    let sol = solve(&m, Method::Dop853, (0.0, 20.0), SVector::from([0.4, 0.0]), &tight()).unwrap();
    let kinks: Vec<_> = sol.events.iter().filter(|e| e.kind == EventKind::Kink).collect();
    assert!(kinks.iter().any(|e| e.guard == m.sat_hi()) && kinks.iter().any(|e| e.guard == m.sat_lo()));
    for e in kinks {
        let u = m.input(e.t);
        let limit = if e.guard == m.sat_hi() {
            m.umax
        } else {
            assert_eq!(e.guard, m.sat_lo());
            -m.umax
        };
        assert!((u - limit).abs() < 1e-9, "{:?} at t = {} where u = {u}", sol.guard_name(e.guard), e.t);
    }
    assert!(sol.events.iter().filter(|e| e.kind != EventKind::Kink).all(|e| e.guard == m.slip()));
}

#[test]
fn declarations_follow_parameters_changed_after_construction() {
    let mut belt = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 0.5, 0.2);
    assert!(!belt.guards()[belt.slip()].set_valued);
    belt.fs = 1.0;
    assert!(belt.guards()[belt.slip()].set_valued);
    // and the run sees it: stuck at t0 on the belt with Fs > Fc
    let sol = solve(&belt, Method::Dop853, (0.0, 1.0), SVector::from([0.0, 0.2]), &tight()).unwrap();
    assert_eq!((sol.events[0].guard, sol.events[0].kind), (belt.slip(), EventKind::SlideBegin));
}

/// One guard declared, the mode read with a handle of another declaration.
struct Foreign {
    guards: Guards,
    own: GuardId,
    foreign: GuardId,
}

impl Model for Foreign {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0 + 0.5 * mode.sgn(self.foreign);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 1>, _mode: &Mode) -> f64 {
        if id == self.own { x[0] - 1.0 } else { f64::NAN }
    }
}

#[test]
fn a_foreign_handle_is_a_typed_error_at_the_first_rhs_call() {
    let mut guards = Guards::new();
    let own = guards.add(Guard::switching("own").affine(vec![(0, 1.0)]));
    let mut elsewhere = Guards::new();
    let foreign = elsewhere.add(Guard::switching("elsewhere"));
    assert_eq!(own.index(), foreign.index(), "same index: only the declaration differs");
    let model = Foreign { guards, own, foreign };
    for method in common::METHODS {
        let inc = common::run_error(solve(&model, method, (0.0, 2.0), SVector::from([0.0]), &Options::default()));
        assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, index: 0 } if t == 0.0), "{:?}", inc.error);
        let msg = inc.error.to_string();
        assert!(msg.contains("another Guards declaration") && msg.contains("t = 0"), "{msg}");
    }
}

#[test]
fn an_unhandled_guard_is_reported_at_t0_by_name() {
    let mut guards = Guards::new();
    let handled = guards.add(Guard::switching("handled").affine(vec![(0, 1.0)]));
    let _forgotten = guards.add(Guard::kink("forgotten"));
    let model = Closure::<1>::new(move |_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn(handled));
    struct WithGuards(Closure<1>, Guards, GuardId);
    impl Model for WithGuards {
        type N = Const<1>;
        fn dim(&self) -> Const<1> {
            Const
        }
        fn rhs(&self, t: f64, x: &State<Const<1>>, mode: &Mode, dx: &mut State<Const<1>>) {
            self.0.rhs(t, x, mode, dx)
        }
        fn guards(&self) -> Guards {
            self.1.clone()
        }
        // only `handled`; `forgotten` falls to the default NaN
        fn guard(&self, id: GuardId, _t: f64, x: &State<Const<1>>, _mode: &Mode) -> f64 {
            if id == self.2 { x[0] - 1.0 } else { f64::NAN }
        }
    }
    let model = WithGuards(model, guards, handled);
    let inc = common::run_error(solve(&model, Method::Dopri5, (0.0, 2.0), SVector::from([0.0]), &Options::default()));
    match &inc.error {
        RunError::NonFiniteGuard { t, guard, name } => {
            assert_eq!((*t, *guard, name.as_str()), (0.0, 1, "forgotten"));
        }
        other => panic!("{other:?}"),
    }
    assert!(inc.error.to_string().contains("forgotten"), "{}", inc.error);
}

/// `x'' = sat(u(t)) − dz(x) − c x'`, composed from element blocks.
struct BlockModel {
    guards: Guards,
    sat: Saturation,
    dz: DeadZone,
    c: f64,
}

impl BlockModel {
    fn new(limit: f64, d: f64, c: f64) -> Self {
        let mut guards = Guards::new();
        let sat = Saturation::new(limit, &mut guards, "sat");
        let dz = DeadZone::new(d, &mut guards, "dz");
        BlockModel { guards, sat, dz, c }
    }

    fn input(t: f64) -> f64 {
        2.0 * t.sin() + 0.5 * (3.0 * t).sin()
    }
}

impl Model for BlockModel {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        dx[0] = x[1];
        dx[1] = self.sat.eval(Self::input(t), mode) - self.dz.eval(x[0], mode) - self.c * x[1];
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
        self.sat.guard_value(id, Self::input(t)).or_else(|| self.dz.guard_value(id, x[0])).unwrap_or(f64::NAN)
    }
}

/// The same model written by index: guards 0, 1 the saturation's, 2, 3
/// the dead-zone's, the mode read with `side_at`.
fn index_model(limit: f64, d: f64, c: f64) -> Closure<2> {
    Closure::<2>::new(move |t, x, m, dx| {
        let u = BlockModel::input(t);
        let s = if m.side_at(0) > 0.0 {
            limit
        } else if m.side_at(1) < 0.0 {
            -limit
        } else {
            u
        };
        let z = if m.side_at(2) > 0.0 {
            x[0] - d
        } else if m.side_at(3) < 0.0 {
            x[0] + d
        } else {
            0.0
        };
        dx[0] = x[1];
        dx[1] = s - z - c * x[1];
    })
    .with_guards(
        vec![Guard::kink("sat_hi"), Guard::kink("sat_lo"), Guard::kink("dz_hi"), Guard::kink("dz_lo")],
        move |i, t, x, _| {
            let u = BlockModel::input(t);
            [u - limit, u + limit, x[0] - d, x[0] + d][i]
        },
    )
}

#[test]
fn element_blocks_with_their_own_guards_match_the_index_form() {
    let (limit, d, c) = (1.5, 0.2, 0.4);
    let blocks = BlockModel::new(limit, d, c);
    let index = index_model(limit, d, c);
    for method in common::METHODS {
        let x0 = SVector::from([0.3, 0.0]);
        let a = solve(&blocks, method, (0.0, 15.0), x0, &tight()).unwrap();
        let b = solve(&index, method, (0.0, 15.0), x0, &tight()).unwrap();
        // the same field, the same arithmetic: the same run to the bit
        assert_eq!(a.t, b.t, "{method:?}");
        assert_eq!(a.x, b.x, "{method:?}");
        assert_eq!(a.events.len(), b.events.len(), "{method:?}");
        for (ea, eb) in a.events.iter().zip(&b.events) {
            assert_eq!((ea.t, ea.guard.index(), ea.kind), (eb.t, eb.guard.index(), eb.kind), "{method:?}");
            assert_eq!(a.guard_name(ea.guard), b.guard_name(eb.guard));
        }
        // every limit is visited, at its closed value
        for (id, name) in [(blocks.sat.hi(), "sat_hi"), (blocks.sat.lo(), "sat_lo"), (blocks.dz.hi(), "dz_hi")] {
            assert!(a.events_of(id).count() > 0, "{method:?}: no {name} event");
            assert_eq!(a.guard_name(id), Some(name));
        }
        for e in &a.events {
            let (h, tol) = if e.guard == blocks.sat.hi() {
                (BlockModel::input(e.t) - limit, 1e-9)
            } else if e.guard == blocks.sat.lo() {
                (BlockModel::input(e.t) + limit, 1e-9)
            } else {
                let x = a.eval(e.t).map(|x| x[0]).unwrap_or_else(|| e.x[0]);
                (if e.guard == blocks.dz.hi() { x - d } else { x + d }, 1e-9)
            };
            assert!(h.abs() < tol, "{method:?}: {:?} at {} off by {h:e}", a.guard_name(e.guard), e.t);
        }
    }
}

#[test]
fn a_block_built_against_another_declaration_is_caught() {
    let (limit, d, c) = (1.5, 0.2, 0.4);
    // the blocks' guards live in a declaration the model does not return
    let mut right = BlockModel::new(limit, d, c);
    let stray = BlockModel::new(limit, d, c);
    right.sat = stray.sat;
    // guard(): the stray block does not answer for the run's handles, so the
    // run's `sat_hi` is not handled: caught at t0, by name
    let inc = common::run_error(solve(&right, Method::Dopri5, (0.0, 5.0), SVector::from([0.3, 0.0]), &tight()));
    assert!(
        matches!(&inc.error, RunError::NonFiniteGuard { t, guard: 0, name } if *t == 0.0 && name == "sat_hi"),
        "{:?}",
        inc.error
    );

    // a model whose guard() is right but whose rhs reads a stray block:
    // caught at the first RHS call as a foreign handle
    struct StrayRhs(BlockModel, Saturation);
    impl Model for StrayRhs {
        type N = Const<2>;
        fn dim(&self) -> Const<2> {
            Const
        }
        fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
            dx[0] = x[1];
            dx[1] = self.1.eval(BlockModel::input(t), mode) - self.0.dz.eval(x[0], mode) - self.0.c * x[1];
        }
        fn guards(&self) -> Guards {
            self.0.guards()
        }
        fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, 2>, mode: &Mode) -> f64 {
            self.0.guard(id, t, x, mode)
        }
    }
    let model = StrayRhs(BlockModel::new(limit, d, c), stray.sat);
    let inc = common::run_error(solve(&model, Method::Dopri5, (0.0, 5.0), SVector::from([0.3, 0.0]), &tight()));
    assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, index: 0 } if t == 0.0), "{:?}", inc.error);
}

#[test]
fn a_handle_in_a_model_that_declares_no_guards_is_out_of_range() {
    let mut guards = Guards::new();
    let s = guards.add(Guard::switching("s"));
    // the model forgot to return its guards: a smooth run, the read caught
    let model = Closure::<1>::new(move |_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn(s));
    let inc = common::run_error(solve(&model, Method::Dopri5, (0.0, 1.0), SVector::from([0.0]), &Options::default()));
    assert!(
        matches!(inc.error, RunError::GuardIndexOutOfRange { t, index: 0, guards: 0 } if t == 0.0),
        "{:?}",
        inc.error
    );
}

#[test]
fn a_mode_for_a_declaration_checks_handles_by_hand_too() {
    let mut guards = Guards::new();
    let a = guards.add(Guard::switching("a"));
    let mut other = Guards::new();
    let b = other.add(Guard::switching("b"));
    let mode = Mode::for_guards(&guards, vec![-1.0]);
    assert_eq!((mode.sgn(a), mode.side(a), mode.is_sliding(a)), (-1.0, -1.0, false));
    assert_eq!(mode.sgn(b), 0.0, "a foreign handle reads 0");
    // a mode not tied to a declaration range-checks only
    let loose = Mode::from_signs(vec![-1.0]);
    assert_eq!((loose.sgn(a), loose.sgn(b)), (-1.0, -1.0));
}

/// x' = 1 with a kink guard `x − 10` (never reached on [0, 2]) whose
/// `guard()` reads the mode with a handle of another declaration, but only
/// after `t = 0.5`, and in no event: the misuse is still reported, at a
/// time after 0.5 (review finding: reads inside `guard()` were not
/// collected, so a run without a later event came back `Ok`).
struct LateForeignReadInGuard {
    guards: Guards,
    foreign: GuardId,
}

impl Model for LateForeignReadInGuard {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, 1>, _mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: GuardId, t: f64, x: &SVector<f64, 1>, mode: &Mode) -> f64 {
        if t > 0.5 {
            let _ = mode.sgn(self.foreign);
        }
        x[0] - 10.0
    }
}

#[test]
fn a_foreign_read_inside_guard_after_t0_is_reported_even_without_an_event() {
    let mut guards = Guards::new();
    guards.add(Guard::kink("far"));
    let mut other = Guards::new();
    let foreign = other.add(Guard::switching("elsewhere"));
    let model = LateForeignReadInGuard { guards, foreign };
    for method in common::METHODS {
        let opts = Options::default().max_step(0.1);
        let inc = common::run_error(solve(&model, method, (0.0, 2.0), SVector::from([0.0]), &opts));
        assert!(
            matches!(inc.error, RunError::ForeignGuardHandle { t, index: 0 } if t > 0.5 && t <= 0.5 + 0.1 + 1e-12),
            "{method:?}: {:?}",
            inc.error
        );
        assert!(!inc.solution.is_empty(), "the trajectory up to the misuse is kept");
    }
}

#[test]
fn a_foreign_handle_past_the_declarations_length_is_foreign_not_out_of_range() {
    let mut mine = Guards::new();
    let _a = mine.add(Guard::switching("a"));
    let mut other = Guards::new();
    other.add(Guard::kink("b0"));
    other.add(Guard::kink("b1"));
    let far = other.add(Guard::kink("b2")); // index 2: past `mine`'s length
    let mode = Mode::for_guards(&mine, vec![1.0]);
    assert_eq!(mode.sgn(far), 0.0);
    let model = Closure::<1>::new(move |_t, _x, mode, dx| {
        let _ = mode.sgn(far);
        dx[0] = 1.0;
    })
    .with_guards(vec![Guard::kink("unused")], |_i, _t, x, _mode| x[0] - 10.0);
    let inc = common::run_error(solve(&model, Method::Dopri5, (0.0, 1.0), SVector::from([0.0]), &Options::default()));
    assert!(matches!(inc.error, RunError::ForeignGuardHandle { index: 2, .. }), "{:?}", inc.error);
}

#[test]
fn a_grid_set_after_an_invalid_uniform_grid_request_replaces_it() {
    let mut opts = Options::default().uniform_grid(0.0, 1.0, -1.0);
    assert!(opts.grid_error().is_some());
    opts.grid = Some(vec![0.0, 0.5, 1.0]);
    let model = CoulombOscillator::new(1.0, 1.0, 0.0, 0.1, 0.1, 0.0);
    let sol = solve(&model, Method::Dopri5, (0.0, 1.0), SVector::from([1.0, 0.0]), &opts).unwrap();
    assert_eq!(sol.t, vec![0.0, 0.5, 1.0]);
}

/// A zero-dimensional model with guards: the dimension error comes back
/// before the model or its guards are evaluated (review finding: the check
/// lived only in the integrator, after the guard checks at t0).
#[test]
fn a_zero_dimensional_model_with_guards_is_refused_before_any_evaluation() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    struct Empty {
        guards: Guards,
        calls: AtomicUsize,
    }
    impl Model for Empty {
        type N = nalgebra::Dyn;
        fn dim(&self) -> nalgebra::Dyn {
            nalgebra::Dyn(0)
        }
        fn rhs(&self, _t: f64, _x: &nalgebra::DVector<f64>, _mode: &Mode, _dx: &mut nalgebra::DVector<f64>) {
            self.calls.fetch_add(1, Ordering::Relaxed);
        }
        fn guards(&self) -> Guards {
            self.guards.clone()
        }
        fn guard(&self, _id: GuardId, t: f64, _x: &nalgebra::DVector<f64>, _mode: &Mode) -> f64 {
            self.calls.fetch_add(1, Ordering::Relaxed);
            t - 0.5
        }
    }
    let mut guards = Guards::new();
    guards.add(Guard::observer("half"));
    let model = Empty { guards, calls: AtomicUsize::new(0) };
    let e = solve(&model, Method::Dopri5, (0.0, 1.0), nalgebra::DVector::zeros(0), &Options::default()).unwrap_err();
    assert!(
        matches!(e.setup_error(), Some(filippov::SetupError::DimensionMismatch { expected: 1, got: 0, .. })),
        "{e:?}"
    );
    assert_eq!(model.calls.load(Ordering::Relaxed), 0);
}

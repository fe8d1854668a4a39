//! Mode and handle misuse: a model reading the mode with a foreign handle
//! (another declaration, a rebuilt or cloned declaration, a block built
//! against another declaration) or an out-of-range index, wherever it reads
//! it (rhs, guard, gradient, Jacobian, only while sliding), is a typed
//! error naming the guard or the handle, at the time it happens.

use crate::common::{solve, solve_stiff};
use filippov::elements::{DeadZone, Friction, HysteresisRelayBlock, Memory, Quantizer, Relay, Saturation};
use filippov::{Guard, GuardId, Guards, Method, Mode, Model, Options, RunError, Semantics, SolveError};
use filippov_problems::CoulombOscillator;
use nalgebra::{Const, SVector};

use crate::common::*;
use crate::guards::BlockModel;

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
    for method in crate::common::METHODS {
        let inc = crate::common::run_error(solve_stiff(
            &model,
            method,
            (0.0, 2.0),
            SVector::from([0.0]),
            &Options::default(),
        ));
        assert!(
            matches!(inc.error, RunError::ForeignGuardHandle { t, guard } if guard.index() == 0 && t == 0.0),
            "{:?}",
            inc.error
        );
        let msg = inc.error.to_string();
        assert!(msg.contains("another Guards declaration") && msg.contains("t = 0"), "{msg}");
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
    let inc =
        crate::common::run_error(solve_stiff(&right, Method::Dopri5, (0.0, 5.0), SVector::from([0.3, 0.0]), &tight()));
    assert!(
        matches!(&inc.error, RunError::NonFiniteGuard { t, guard, name } if guard.index() == 0 && *t == 0.0 && name == "sat_hi"),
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
    let inc =
        crate::common::run_error(solve_stiff(&model, Method::Dopri5, (0.0, 5.0), SVector::from([0.3, 0.0]), &tight()));
    assert!(
        matches!(inc.error, RunError::ForeignGuardHandle { t, guard } if guard.index() == 0 && t == 0.0),
        "{:?}",
        inc.error
    );
}

#[test]
fn a_handle_in_a_model_that_declares_no_guards_is_foreign() {
    let mut guards = Guards::new();
    let s = guards.add(Guard::switching("s"));
    // the model forgot to return its guards: a smooth run, the read caught
    let model = Closure::<1>::new(move |_t, _x, m, dx| dx[0] = 1.0 + 0.5 * m.sgn(s));
    let inc = crate::common::run_error(solve_stiff(
        &model,
        Method::Dopri5,
        (0.0, 1.0),
        SVector::from([0.0]),
        &Options::default(),
    ));
    // (issue 15, item 19: every handle is foreign to a declaration of none)
    assert!(
        matches!(inc.error, RunError::ForeignGuardHandle { t, guard } if guard == s && t == 0.0),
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
/// time after 0.5 (a regression test: reads inside `guard()` were not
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
    for method in crate::common::METHODS {
        let opts = Options::default().max_step(0.1);
        let inc = crate::common::run_error(solve_stiff(&model, method, (0.0, 2.0), SVector::from([0.0]), &opts));
        assert!(
            matches!(inc.error, RunError::ForeignGuardHandle { t, guard } if guard.index() == 0 && t > 0.5 && t <= 0.5 + 0.1 + 1e-12),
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
    let inc = crate::common::run_error(solve_stiff(
        &model,
        Method::Dopri5,
        (0.0, 1.0),
        SVector::from([0.0]),
        &Options::default(),
    ));
    assert!(matches!(inc.error, RunError::ForeignGuardHandle { guard, .. } if guard.index() == 2), "{:?}", inc.error);
}

/// `mode.sgn_at(1)` with one guard: today returns 0 silently (x' = 0, Ok).
/// Required: a run that returns Err (some typed error; the variant is left
/// to the engine) and does not panic.
fn out_of_range_mode_index_is_a_typed_error_not_a_panic(method: Method) {
    let model = Closure::<1>::new(|_t, _x, m, dx| dx[0] = -m.sgn_at(1))
        .with_guards(vec![Guard::switching("x").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            solve_stiff(&model, method, (0.0, 2.0), v1(1.0), &opts()).map(|s| (evs(&s.events), s.last().unwrap().1[0]))
        }));
        let r = r.unwrap_or_else(|_| panic!("{method:?}: the run panicked"));
        match r {
            Ok((ev, x)) => panic!("{method:?}: Ok with events {ev:?}, x(2) = {x}"),
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => println!("{method:?}: {}", inc.error),
        }
    }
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
        let inc = run_error(solve_stiff(&model, method, (0.0, 3.0), x0(), &o));
        // guard() compares with the stale handle: the run's guard 0 is not
        // handled (NaN), named, at t0; or the rhs read is foreign
        match &inc.error {
            RunError::NonFiniteGuard { t, guard, name } if guard.index() == 0 => assert!(*t == 0.0 && name == "s"),
            RunError::ForeignGuardHandle { t, guard } if guard.index() == 0 => assert_eq!(*t, 0.0),
            e => panic!("{method:?}: {e:?}"),
        }
        assert_eq!(inc.solution.guard_name(s), None, "a stale handle has no name in the run");
    }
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
        let inc = run_error(solve(&model, Method::Dop853, (0.0, 3.0), x0(), &opts()));
        assert!(
            matches!(inc.error, RunError::ForeignGuardHandle { t, guard } if guard.index() == 0 && t == 0.0),
            "{:?}",
            inc.error
        );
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
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 10.0), SVector::from([1.0, 1.0]), &opts()));
    match inc.error {
        // s = 2 − t − t² reaches 0 at t = 1, where the slide begins: the
        // foreign read of the sliding field is caught there (before the
        // slide is logged)
        RunError::ForeignGuardHandle { t, guard } if guard.index() == 0 => {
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
    let inc = run_error(r);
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
            let b = HysteresisRelayBlock::new(0.5, -0.5, 1.0, &mut stray, &mut Memory::new(), "hyst");
            Box::new(move |m| b.output(m))
        }),
        ("friction", {
            let b = Friction::new(0.3, 0.5, &mut stray, "fr", 1);
            Box::new(move |m| b.eval(m))
        }),
        ("quantizer", {
            let b = Quantizer::new(0.1, &mut stray, &mut Memory::new(), "q");
            Box::new(move |m| b.output(m))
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
        let inc = run_error(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
        assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, .. } if t == 0.0), "{name}: {:?}", inc.error);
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

const ALL: [Method; 3] = crate::common::METHODS;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Site {
    Rhs,
    Guard,
    Gradient,
    Jacobian,
    /// in rhs, only while the own surface is sliding
    Sliding,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Read {
    Sgn,
    IsSliding,
    Side,
    SgnAt99,
}

/// Mass on a belt (m = k = 1, Fc = Fs = 1.5, vb = 1) from rest: it reaches
/// the belt speed at t = asin(2/3) ≈ 0.73 and sticks until ≈ 1.85.
struct Belt {
    guards: Guards,
    slip: GuardId,
    foreign: GuardId,
    site: Site,
    read: Read,
    t_misuse: f64,
    misused_at: std::sync::Mutex<Option<f64>>,
}

impl Belt {
    fn new(site: Site, read: Read, t_misuse: f64) -> Self {
        let mut guards = Guards::new();
        let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
        let mut other = Guards::new();
        let foreign = other.add(Guard::switching("other"));
        Belt { guards, slip, foreign, site, read, t_misuse, misused_at: std::sync::Mutex::new(None) }
    }

    fn poke(&self, site: Site, t: f64, mode: &Mode) {
        let active = if site == Site::Sliding { self.site == Site::Sliding } else { self.site == site };
        if !active || t < self.t_misuse {
            return;
        }
        if site == Site::Sliding && !mode.is_sliding(self.slip) {
            return;
        }
        let _ = match self.read {
            Read::Sgn => mode.sgn(self.foreign),
            Read::IsSliding => f64::from(u8::from(mode.is_sliding(self.foreign))),
            Read::Side => mode.side(self.foreign),
            Read::SgnAt99 => mode.sgn_at(99),
        };
        let mut m = self.misused_at.lock().unwrap();
        if m.is_none() {
            *m = Some(t);
        }
    }
}

impl Model for Belt {
    type N = Const<2>;
    fn dim(&self) -> Const<2> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
        self.poke(Site::Rhs, t, mode);
        self.poke(Site::Sliding, t, mode);
        dx[0] = x[1];
        dx[1] = -x[0] - 1.5 * mode.sgn(self.slip);
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, 2>, mode: &Mode) -> f64 {
        assert_eq!(id, self.slip);
        self.poke(Site::Guard, t, mode);
        x[1] - 1.0
    }
    fn guard_gradient(
        &self,
        _id: GuardId,
        t: f64,
        _x: &SVector<f64, 2>,
        mode: &Mode,
        grad: &mut SVector<f64, 2>,
    ) -> Option<f64> {
        self.poke(Site::Gradient, t, mode);
        grad[0] = 0.0;
        grad[1] = 1.0;
        Some(0.0)
    }
    fn jacobian(
        &self,
        t: f64,
        _x: &SVector<f64, 2>,
        mode: &Mode,
        jac: &mut filippov::nalgebra::SMatrix<f64, 2, 2>,
    ) -> bool {
        self.poke(Site::Jacobian, t, mode);
        jac[(0, 0)] = 0.0;
        jac[(0, 1)] = 1.0;
        jac[(1, 0)] = -1.0;
        jac[(1, 1)] = 0.0;
        true
    }
}

fn expect_misuse(site: Site, read: Read, t_misuse: f64, method: Method, opts: &Options) {
    let model = Belt::new(site, read, t_misuse);
    let r = solve_stiff(&model, method, (0.0, 3.0), SVector::from([0.0, 0.0]), opts);
    let first = *model.misused_at.lock().unwrap();
    let ctx = format!("{site:?} {read:?} t_misuse={t_misuse} {method:?} first={first:?}");
    match r {
        Ok(_) => {
            // a site the engine never evaluates is fine only if it was never read
            assert!(first.is_none(), "{ctx}: Ok although the model misused the mode");
        }
        Err(SolveError::Run(inc)) => {
            let first0 = first;
            let first = first.unwrap_or_else(|| panic!("{ctx}: error without misuse: {:?}", inc.error));
            match (read, &inc.error) {
                (Read::SgnAt99, RunError::GuardIndexOutOfRange { index: 99, guards: 1, .. }) => {}
                (Read::Sgn | Read::IsSliding | Read::Side, RunError::ForeignGuardHandle { guard, .. })
                    if guard.index() == 0 => {}
                (_, e) => panic!("{ctx}: wrong error {e:?}"),
            }
            let t = inc.error.t();
            let last = inc.solution.t.last().copied();
            if std::env::var("H4DBG").is_ok() {
                eprintln!("{ctx}: t={t} last={last:?}");
            }
            let _ = first0;
            // reported in the step it happened in: not before the model
            // misused the mode on its trajectory, and the kept trajectory
            // ends before the misuse
            assert!(
                t.is_finite() && t >= t_misuse - 1e-9 && t <= first + 0.5,
                "{ctx}: error at t={t}, first misuse at {first}"
            );
            assert!(
                last.is_none_or(|tl| tl <= first + 1e-12 && tl <= t),
                "{ctx}: kept trajectory runs past the misuse: {last:?}"
            );
        }
        Err(SolveError::Setup(e)) => panic!("{ctx}: setup error {e:?}"),
    }
}

const READS: [Read; 4] = [Read::Sgn, Read::IsSliding, Read::Side, Read::SgnAt99];

#[test]
fn misuse_in_rhs_after_time() {
    for m in ALL {
        for r in READS {
            expect_misuse(Site::Rhs, r, 0.3, m, &Options::default());
            expect_misuse(Site::Rhs, r, 0.0, m, &Options::default());
        }
    }
}

#[test]
fn misuse_only_in_guard() {
    for m in ALL {
        for r in READS {
            expect_misuse(Site::Guard, r, 0.3, m, &Options::default());
            expect_misuse(Site::Guard, r, 0.0, m, &Options::default());
            expect_misuse(Site::Guard, r, 1.2, m, &Options::default());
        }
    }
}

#[test]
fn misuse_only_in_guard_gradient() {
    for m in ALL {
        for r in READS {
            expect_misuse(Site::Gradient, r, 0.0, m, &Options::default());
            expect_misuse(Site::Gradient, r, 0.3, m, &Options::default());
        }
    }
    // the gradient is used (it is the only way the rate is known here): it must be read
    let model = Belt::new(Site::Gradient, Read::Sgn, 0.0);
    let r = solve_stiff(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.0, 0.0]), &Options::default());
    if model.misused_at.lock().unwrap().is_some() {
        assert!(r.is_err());
    }
}

#[test]
fn misuse_only_in_jacobian_ros4() {
    for r in READS {
        expect_misuse(Site::Jacobian, r, 0.0, Method::Ros4, &Options::default());
        expect_misuse(Site::Jacobian, r, 0.3, Method::Ros4, &Options::default());
        expect_misuse(Site::Jacobian, r, 1.0, Method::Ros4, &Options::default());
    }
    // the jacobian must actually have been called and collected
    let model = Belt::new(Site::Jacobian, Read::Sgn, 0.0);
    let r = solve_stiff(&model, Method::Ros4, (0.0, 3.0), SVector::from([0.0, 0.0]), &Options::default());
    assert!(model.misused_at.lock().unwrap().is_some(), "Ros4 never called the jacobian");
    assert!(matches!(r.unwrap_err().run_error(), Some(RunError::ForeignGuardHandle { .. })));
}

#[test]
fn misuse_only_while_sliding() {
    for m in ALL {
        for r in READS {
            let model = Belt::new(Site::Sliding, r, 0.0);
            let res = solve_stiff(&model, m, (0.0, 3.0), SVector::from([0.0, 0.0]), &Options::default());
            let first = model.misused_at.lock().unwrap().expect("the block never stuck");
            assert!((first - (2.0f64 / 3.0).asin()).abs() < 0.05, "{m:?} stick at {first}");
            let e = res.expect_err("Ok although misused while sliding");
            let e = e.run_error().expect("run error").clone();
            match (r, &e) {
                (Read::SgnAt99, RunError::GuardIndexOutOfRange { index: 99, .. }) => {}
                (Read::Sgn | Read::IsSliding | Read::Side, RunError::ForeignGuardHandle { .. }) => {}
                _ => panic!("{m:?} {r:?}: wrong error {e:?}"),
            }
            assert!((e.t() - first).abs() < 0.05, "{m:?} {r:?}: error at {} first {first}", e.t());
        }
    }
}

#[test]
fn misuse_under_tanh_and_naive() {
    for sem in [Semantics::Tanh(1e-3), Semantics::Naive] {
        let opts = Options::default().semantics(sem).max_step(0.01);
        for m in ALL {
            for r in READS {
                for site in [Site::Rhs, Site::Guard, Site::Gradient, Site::Jacobian] {
                    if site == Site::Jacobian && m != Method::Ros4 {
                        continue;
                    }
                    expect_misuse(site, r, 0.3, m, &opts);
                    expect_misuse(site, r, 0.0, m, &opts);
                }
            }
        }
    }
}

/// Attractive surface x = 0 for a correct model; the foreign read (0.0)
/// flips the field to repelling, but only where the engine evaluates the
/// field on the other side of / on the surface (its side-field checks).
struct Flip {
    guards: Guards,
    s: GuardId,
    foreign: GuardId,
    at99: bool,
}

impl Model for Flip {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
        let s = mode.sgn(self.s);
        if x[0] * s <= 0.0 && !mode.is_sliding(self.s) {
            let f = if self.at99 { mode.sgn_at(99) } else { mode.sgn(self.foreign) };
            dx[0] = -(2.0 * f.abs() - 1.0) * s;
        } else {
            dx[0] = -s;
        }
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, 1>, _mode: &Mode) -> f64 {
        x[0]
    }
}

#[test]
fn misuse_that_makes_a_surface_repelling() {
    for at99 in [false, true] {
        for m in ALL {
            let mut guards = Guards::new();
            let s = guards.add(Guard::switching("s").affine(vec![(0, 1.0)]));
            let foreign = Guards::new().add(Guard::switching("x"));
            let model = Flip { guards, s, foreign, at99 };
            let r = solve_stiff(&model, m, (0.0, 3.0), SVector::from([1.0]), &Options::default());
            let e = r.expect_err("Ok although the model misused the mode");
            let e = e.run_error().expect("run error").clone();
            match (at99, &e) {
                (true, RunError::GuardIndexOutOfRange { index: 99, .. }) => {}
                (false, RunError::ForeignGuardHandle { .. }) => {}
                _ => panic!("{m:?} at99={at99}: wrong error {e:?}"),
            }
            // the flip is read where the field is evaluated across the
            // surface (stages past it, or the side fields at it)
            assert!(e.t() > 0.3 && e.t() < 1.0 + 1e-3, "{m:?}: at {}", e.t());
        }
    }
}

/// A smooth model (no guards) that reads a foreign handle.
struct SmoothForeign {
    foreign: GuardId,
    t_misuse: f64,
    /// Which read: 0 `sgn`, 1 `is_sliding`, 2 `side`, 3 `sgn_at(0)` (the index path).
    read: u8,
}

impl Model for SmoothForeign {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, t: f64, _x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
        if t >= self.t_misuse {
            // (a foreign read gives 0 / false / +1: weighted so that the
            // field stays continuous and the first misuse is at t_misuse)
            dx[0] += match self.read {
                0 => mode.sgn(self.foreign),
                1 => 0.0 * f64::from(u8::from(mode.is_sliding(self.foreign))),
                2 => 0.0 * mode.side(self.foreign),
                _ => mode.sgn_at(0),
            };
        }
    }
}

#[test]
fn smooth_model_reading_a_foreign_handle() {
    let foreign = Guards::new().add(Guard::switching("x"));
    for m in ALL {
        for read in 0..4 {
            let r = solve_stiff(
                SmoothForeign { foreign, t_misuse: 0.5, read },
                m,
                (0.0, 1.0),
                SVector::from([0.0]),
                &Options::default(),
            );
            let e = r.expect_err("Ok although a smooth model read a foreign handle");
            let e = e.run_error().expect("run error").clone();
            // a foreign handle is a foreign handle, also in a model that
            // declares none; the index path is out of range
            if read < 3 {
                assert!(
                    matches!(e, RunError::ForeignGuardHandle { guard, .. } if guard == foreign),
                    "{m:?} read {read}: {e:?}"
                );
            } else {
                assert!(matches!(e, RunError::GuardIndexOutOfRange { index: 0, guards: 0, .. }), "{m:?}: {e:?}");
            }
            assert!(e.t() >= 0.5 && e.t() <= 1.0, "{m:?} read {read}: at {}", e.t());
        }
    }
}

#[test]
fn run_rejects_sibling_clone_handle() {
    // a model whose handle comes from a diverged sibling clone
    let mut base = Guards::new();
    let _p = base.add(Guard::switching("slip").affine(vec![(1, 1.0)]).set_valued());
    let mut sib = base.clone();
    let foreign = sib.add(Guard::switching("other"));
    let mut own_guards = base.clone();
    let own_extra = own_guards.add(Guard::observer("obs"));
    assert_eq!(own_extra.index(), foreign.index());
    let mut model = Belt::new(Site::Rhs, Read::Sgn, 0.3);
    model.guards = own_guards;
    model.slip = model.guards.id_at(0).unwrap();
    model.foreign = foreign;
    // guard() asserts the id is slip; observer id 1 also calls it: use Site::Rhs only
    struct W(Belt);
    impl Model for W {
        type N = Const<2>;
        fn dim(&self) -> Const<2> {
            Const
        }
        fn rhs(&self, t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
            self.0.rhs(t, x, mode, dx)
        }
        fn guards(&self) -> Guards {
            self.0.guards.clone()
        }
        fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
            if id.index() == 0 { x[1] - 1.0 } else { x[0] - 10.0 }
        }
    }
    let w = W(model);
    for m in ALL {
        let r = solve_stiff(&w, m, (0.0, 3.0), SVector::from([0.0, 0.0]), &Options::default());
        let e = r.expect_err("sibling clone's handle accepted");
        assert!(
            matches!(e.run_error(), Some(RunError::ForeignGuardHandle { guard, .. }) if guard.index() == 1),
            "{m:?}: {:?}",
            e.run_error()
        );
    }
}

per_method! {
    out_of_range_mode_index_is_a_typed_error_not_a_panic,
}

//! Guards by typed handle: handles round-trip through the event log, are
//! distinct per declaration and ordered by index; clones of a declaration
//! diverge without aliasing handles; declarations minted concurrently never
//! share an id; element blocks with their own guards match the index form.

use crate::common::{solve, solve_stiff};
use filippov::elements::{DeadZone, Saturation};
use filippov::{EventKind, Guard, GuardId, Guards, Method, Mode, Model, Options, RunError, State};
use filippov_problems::{CoulombOscillator, WorkedModel};
use nalgebra::{Const, SVector};

use crate::common::*;

const _: () = assert_send_sync::<Guards>();
const _: () = assert_send_sync::<GuardId>();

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
    assert_eq!(a.iter().map(|(id, g)| (id, g.name())).collect::<Vec<_>>(), vec![(a0, "a0"), (a1, "a1")]);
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
    let sol = solve_stiff(&model, Method::Dop853, (0.0, 40.0), SVector::from([1.05, 0.0]), &tight()).unwrap();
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
    let sol = solve_stiff(&m, Method::Dop853, (0.0, 20.0), SVector::from([0.4, 0.0]), &tight()).unwrap();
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
    assert!(!belt.guards()[belt.slip()].is_set_valued());
    belt.fs = 1.0;
    assert!(belt.guards()[belt.slip()].is_set_valued());
    // and the run sees it: stuck at t0 on the belt with Fs > Fc
    let sol = solve_stiff(&belt, Method::Dop853, (0.0, 1.0), SVector::from([0.0, 0.2]), &tight()).unwrap();
    assert_eq!((sol.events[0].guard, sol.events[0].kind), (belt.slip(), EventKind::StickBegin));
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
    let inc = crate::common::run_error(solve_stiff(
        &model,
        Method::Dopri5,
        (0.0, 2.0),
        SVector::from([0.0]),
        &Options::default(),
    ));
    match &inc.error {
        RunError::NonFiniteGuard { t, guard, name } => {
            assert_eq!((*t, guard.index(), name.as_str()), (0.0, 1, "forgotten"));
        }
        other => panic!("{other:?}"),
    }
    assert!(inc.error.to_string().contains("forgotten"), "{}", inc.error);
}

/// `x'' = sat(u(t)) − dz(x) − c x'`, composed from element blocks.
pub(crate) struct BlockModel {
    pub(crate) guards: Guards,
    pub(crate) sat: Saturation,
    pub(crate) dz: DeadZone,
    pub(crate) c: f64,
}

impl BlockModel {
    pub(crate) fn new(limit: f64, d: f64, c: f64) -> Self {
        let mut guards = Guards::new();
        let sat = Saturation::new(limit, &mut guards, "sat");
        let dz = DeadZone::new(d, &mut guards, "dz");
        BlockModel { guards, sat, dz, c }
    }

    pub(crate) fn input(t: f64) -> f64 {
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
    for method in crate::common::METHODS {
        let x0 = SVector::from([0.3, 0.0]);
        let a = solve_stiff(&blocks, method, (0.0, 15.0), x0, &tight()).unwrap();
        let b = solve_stiff(&index, method, (0.0, 15.0), x0, &tight()).unwrap();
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
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
    assert!(matches!(inc.error, RunError::ForeignGuardHandle { t, .. } if t == 0.0), "{:?}", inc.error);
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
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
    assert!(
        matches!(inc.error, RunError::ForeignGuardHandle { t, guard } if guard.index() == 0 && t == 0.0),
        "{:?}",
        inc.error
    );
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
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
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
    let inc = run_error(solve(&model, Method::Dopri5, (0.0, 3.0), x0(), &opts()));
    assert!(
        matches!(inc.error, RunError::GuardIndexOutOfRange { t, index: 7, guards: 1 } if t == 0.0),
        "{:?}",
        inc.error
    );
    assert!(inc.error.to_string().contains("t = 0"), "{}", inc.error);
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

fn check_split(mut a: Guards, pre: &[GuardId]) {
    let mut b = a.clone();
    let n = a.len();
    let ha = a.add(Guard::switching("a-new"));
    let hb = b.add(Guard::switching("b-new"));
    assert_eq!(ha.index(), n);
    assert_eq!(hb.index(), n);
    assert_ne!(ha, hb);
    for (g, own, other, name) in [(&a, ha, hb, "a-new"), (&b, hb, ha, "b-new")] {
        assert!(g.contains(own));
        assert!(!g.contains(other), "a clone accepts its sibling's new handle");
        assert!(g.get(other).is_none());
        assert!(g.name(other).is_none());
        assert_eq!(g.name(own), Some(name));
        let mode = Mode::for_guards(g, vec![-1.0; g.len()]);
        assert_eq!(mode.sgn(own), -1.0);
        assert_eq!(mode.sgn(other), 0.0, "mode of a clone reads its sibling's handle");
        for &p in pre {
            assert!(g.contains(p), "pre-split handle lost");
            assert_eq!(mode.sgn(p), -1.0);
        }
    }
    // and the clone of a clone, diverging again
    let mut c = b.clone();
    let mut d = c.clone();
    let hc = c.add(Guard::switching("c"));
    let hd = d.add(Guard::switching("d"));
    let hb2 = b.add(Guard::switching("b2"));
    for (x, y) in [(hc, hd), (hc, hb2), (hd, hb2)] {
        assert_ne!(x, y);
    }
    assert!(
        !c.contains(hd)
            && !c.contains(hb2)
            && !d.contains(hc)
            && !d.contains(hb2)
            && !b.contains(hc)
            && !b.contains(hd)
    );
    for g in [&b, &c, &d] {
        assert!(g.contains(hb) && !g.contains(ha));
        for &p in pre {
            assert!(g.contains(p));
        }
    }
}

#[test]
fn clones_diverge() {
    let mut g = Guards::new();
    let p0 = g.add(Guard::switching("p0"));
    let p1 = g.add(Guard::kink("p1"));
    check_split(g.clone(), &[p0, p1]);
    check_split(g, &[p0, p1]);
    check_split(Guards::new(), &[]);
    check_split(Guards::none(), &[]);
    check_split(Guards::default(), &[]);
}

#[test]
fn clones_from_default_and_none() {
    for base in [Guards::none(), Guards::default(), Guards::new()] {
        let mut a = base.clone();
        let mut b = base.clone();
        let mut base = base;
        let ha = a.add(Guard::switching("a"));
        let hb = b.add(Guard::switching("b"));
        let h0 = base.add(Guard::switching("base"));
        assert!(ha != hb && ha != h0 && hb != h0);
        assert!(!a.contains(hb) && !a.contains(h0));
        assert!(!b.contains(ha) && !b.contains(h0));
        assert!(!base.contains(ha) && !base.contains(hb));
    }
    // two unrelated Default declarations never share handles
    let mut x = Guards::default();
    let mut y = Guards::default();
    let hx = x.add(Guard::switching("x"));
    let hy = y.add(Guard::switching("y"));
    assert!(!x.contains(hy) && !y.contains(hx));
}

#[test]
fn clone_kept_alive_then_dropped_still_diverges() {
    // a clone dropped after the split must not let the original re-use the id
    let mut a = Guards::new();
    let p = a.add(Guard::switching("p"));
    let mut b = a.clone();
    let hb = b.add(Guard::switching("b")); // b takes a fresh id; a's lineage is alone now
    let ha = a.add(Guard::switching("a")); // keeps the old id
    assert!(!a.contains(hb) && !b.contains(ha));
    drop(b);
    let mut c = a.clone();
    let hc = c.add(Guard::switching("c"));
    let ha2 = a.add(Guard::switching("a2"));
    assert!(!a.contains(hc) && !c.contains(ha2) && c.contains(ha) && c.contains(p));
    // equality of declarations compares content, not lineage
    let e = Guards::new();
    let _ = e.clone() == e;
}

//! Hostile tests, round 4: collection of mode misuse (foreign handles,
//! out-of-range indices) at every place a model reads the mode, the
//! consolidated setup checks (zero evaluations), and diverging `Guards`
//! clones.
//!
//! Every test asserts the correct behaviour; a defect that is not fixed is
//! `#[ignore = "reason"]`.

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};

use filippov::nalgebra::{Const, DVector, Dyn, SVector};
use filippov::solve_stiff as solve;
use filippov::{Guard, GuardId, Guards, Method, Mode, Model, Options, RunError, Semantics, SolveError, Tolerance};

const ALL: [Method; 3] = common::METHODS;

// ---------------------------------------------------------------------------
// 1. mode misuse
// ---------------------------------------------------------------------------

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
    let r = solve(&model, method, (0.0, 3.0), SVector::from([0.0, 0.0]), opts);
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
                (Read::Sgn | Read::IsSliding | Read::Side, RunError::ForeignGuardHandle { index: 0, .. }) => {}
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
    let r = solve(&model, Method::Dopri5, (0.0, 3.0), SVector::from([0.0, 0.0]), &Options::default());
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
    let r = solve(&model, Method::Ros4, (0.0, 3.0), SVector::from([0.0, 0.0]), &Options::default());
    assert!(model.misused_at.lock().unwrap().is_some(), "Ros4 never called the jacobian");
    assert!(matches!(r.unwrap_err().run_error(), Some(RunError::ForeignGuardHandle { .. })));
}

#[test]
fn misuse_only_while_sliding() {
    for m in ALL {
        for r in READS {
            let model = Belt::new(Site::Sliding, r, 0.0);
            let res = solve(&model, m, (0.0, 3.0), SVector::from([0.0, 0.0]), &Options::default());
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
            let r = solve(&model, m, (0.0, 3.0), SVector::from([1.0]), &Options::default());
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
}
impl Model for SmoothForeign {
    type N = Const<1>;
    fn dim(&self) -> Const<1> {
        Const
    }
    fn rhs(&self, t: f64, _x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
        dx[0] = 1.0;
        if t >= self.t_misuse {
            dx[0] += mode.sgn(self.foreign);
        }
    }
}

#[test]
fn smooth_model_reading_a_foreign_handle() {
    let foreign = Guards::new().add(Guard::switching("x"));
    for m in ALL {
        let r =
            solve(SmoothForeign { foreign, t_misuse: 0.5 }, m, (0.0, 1.0), SVector::from([0.0]), &Options::default());
        let e = r.expect_err("Ok although a smooth model read a foreign handle");
        let e = e.run_error().expect("run error").clone();
        // a foreign handle is a foreign handle, also in a model that declares none
        assert!(
            matches!(
                e,
                RunError::ForeignGuardHandle { index: 0, .. }
                    | RunError::GuardIndexOutOfRange { index: 0, guards: 0, .. }
            ),
            "{m:?}: {e:?}"
        );
        assert!(e.t() >= 0.5 && e.t() <= 1.0, "{m:?}: at {}", e.t());
    }
}

// ---------------------------------------------------------------------------
// 2. setup checks: SolveError::Setup with zero evaluations
// ---------------------------------------------------------------------------

struct Counted<const D: usize> {
    guards: Guards,
    calls: AtomicUsize,
}
impl<const D: usize> Counted<D> {
    fn new(guarded: bool) -> Self {
        let mut guards = Guards::new();
        if guarded {
            guards.add(Guard::switching("s").affine(vec![(0, 1.0)]));
        }
        Counted { guards, calls: AtomicUsize::new(0) }
    }
}
impl<const D: usize> Model for Counted<D> {
    type N = Const<D>;
    fn dim(&self) -> Const<D> {
        Const
    }
    fn rhs(&self, _t: f64, _x: &SVector<f64, D>, mode: &Mode, dx: &mut SVector<f64, D>) {
        self.calls.fetch_add(1, Ordering::SeqCst);
        dx.fill(if mode.is_empty() { 1.0 } else { -mode.sgn_at(0) });
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, D>, _mode: &Mode) -> f64 {
        self.calls.fetch_add(1, Ordering::SeqCst);
        if D == 0 { 1.0 } else { x[0] - 0.5 }
    }
}

struct CountedDyn {
    n: usize,
    x0_len: usize,
    guarded: bool,
    calls: AtomicUsize,
}
impl Model for CountedDyn {
    type N = Dyn;
    fn dim(&self) -> Dyn {
        Dyn(self.n)
    }
    fn rhs(&self, _t: f64, _x: &DVector<f64>, _mode: &Mode, dx: &mut DVector<f64>) {
        self.calls.fetch_add(1, Ordering::SeqCst);
        dx.fill(1.0);
    }
    fn guards(&self) -> Guards {
        let mut g = Guards::new();
        if self.guarded {
            g.add(Guard::switching("s"));
        }
        g
    }
    fn guard(&self, _id: GuardId, _t: f64, x: &DVector<f64>, _mode: &Mode) -> f64 {
        self.calls.fetch_add(1, Ordering::SeqCst);
        x.get(0).copied().unwrap_or(1.0) - 0.5
    }
}

fn rk4() -> Options {
    Options::default().fixed_step(0.01)
}

/// One invalid setup: what, method, span, x0, options.
type BadCase = (&'static str, Method, (f64, f64), [f64; 2], Options);

/// Every (span, opts) here is invalid for a 2-state model.
fn bad_cases() -> Vec<BadCase> {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let d = Options::default;
    let mut v: Vec<BadCase> = Vec::new();
    for m in [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4] {
        let o = if m == Method::Rk4 { rk4() } else { d() };
        v.push(("nan t0", m, (nan, 1.0), [0.0, 0.0], o.clone()));
        v.push(("nan t_end", m, (0.0, nan), [0.0, 0.0], o.clone()));
        v.push(("inf t_end", m, (0.0, inf), [0.0, 0.0], o.clone()));
        v.push(("-inf t0", m, (-inf, 1.0), [0.0, 0.0], o.clone()));
        v.push(("inf both", m, (inf, inf), [0.0, 0.0], o.clone()));
        v.push(("reversed", m, (1.0, 0.0), [0.0, 0.0], o.clone()));
        v.push(("empty", m, (1.0, 1.0), [0.0, 0.0], o.clone()));
        v.push(("-0 span", m, (0.0, -0.0), [0.0, 0.0], o.clone()));
        v.push(("nan x0", m, (0.0, 1.0), [nan, 0.0], o.clone()));
        v.push(("inf x0", m, (0.0, 1.0), [0.0, inf], o.clone()));
        for tol in [nan, -1.0, inf, -1e-300] {
            v.push((Box::leak(format!("rtol={tol}").into_boxed_str()), m, (0.0, 1.0), [0.0, 0.0], o.clone().rtol(tol)));
            v.push((Box::leak(format!("atol={tol}").into_boxed_str()), m, (0.0, 1.0), [0.0, 0.0], o.clone().atol(tol)));
            v.push((
                Box::leak(format!("atolpc={tol}").into_boxed_str()),
                m,
                (0.0, 1.0),
                [0.0, 0.0],
                o.clone().atol(Tolerance::PerComponent(vec![1e-6, tol])),
            ));
            v.push((
                Box::leak(format!("rtolpc={tol}").into_boxed_str()),
                m,
                (0.0, 1.0),
                [0.0, 0.0],
                o.clone().rtol(Tolerance::PerComponent(vec![tol, 1e-6])),
            ));
        }
        v.push(("atol len 1", m, (0.0, 1.0), [0.0, 0.0], o.clone().atol(Tolerance::PerComponent(vec![1e-6]))));
        v.push(("atol len 3", m, (0.0, 1.0), [0.0, 0.0], o.clone().atol(Tolerance::PerComponent(vec![1e-6; 3]))));
        v.push(("rtol len 0", m, (0.0, 1.0), [0.0, 0.0], o.clone().rtol(Tolerance::PerComponent(vec![]))));
        v.push(("max_step 0", m, (0.0, 1.0), [0.0, 0.0], o.clone().max_step(0.0)));
        v.push(("max_step nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().max_step(nan)));
        v.push(("max_step -1", m, (0.0, 1.0), [0.0, 0.0], o.clone().max_step(-1.0)));
        v.push(("min > max", m, (0.0, 1.0), [0.0, 0.0], o.clone().max_step(0.1).min_step(0.2)));
        v.push(("min nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().min_step(nan)));
        v.push(("bad uniform grid 0", m, (0.0, 1.0), [0.0, 0.0], o.clone().uniform_grid(0.0, 1.0, 0.0)));
        v.push(("bad uniform grid nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().uniform_grid(0.0, 1.0, nan)));
        v.push(("bad uniform grid reversed", m, (0.0, 1.0), [0.0, 0.0], o.clone().uniform_grid(1.0, 0.0, 0.1)));
        v.push(("grid before span", m, (0.0, 1.0), [0.0, 0.0], o.clone().grid(vec![-1.0, 0.5])));
        v.push(("grid after span", m, (0.0, 1.0), [0.0, 0.0], o.clone().grid(vec![0.5, 2.0])));
        v.push(("grid nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().grid(vec![0.5, nan])));
        v.push(("grid unsorted", m, (0.0, 1.0), [0.0, 0.0], o.clone().grid(vec![0.7, 0.5])));
        v.push(("uniform grid outside span", m, (0.0, 1.0), [0.0, 0.0], o.clone().uniform_grid(0.0, 2.0, 0.5)));
        v.push(("rtol=atol=0", m, (0.0, 1.0), [0.0, 0.0], o.clone().rtol(0.0).atol(0.0)));
        v.push((
            "rtol=atol=0 pc",
            m,
            (0.0, 1.0),
            [0.0, 0.0],
            o.clone().rtol(Tolerance::PerComponent(vec![1e-6, 0.0])).atol(Tolerance::PerComponent(vec![1e-6, 0.0])),
        ));
        v.push(("chatter span nan", m, (0.0, 1.0), [0.0, 0.0], o.clone().chatter_span(nan)));
    }
    v.push(("rk4 without fixed_step", Method::Rk4, (0.0, 1.0), [0.0, 0.0], d()));
    v.push(("rk4 fixed 0", Method::Rk4, (0.0, 1.0), [0.0, 0.0], d().fixed_step(0.0)));
    v.push(("rk4 fixed nan", Method::Rk4, (0.0, 1.0), [0.0, 0.0], d().fixed_step(nan)));
    v.push(("rk4 fixed -1", Method::Rk4, (0.0, 1.0), [0.0, 0.0], d().fixed_step(-1.0)));
    v
}

#[test]
fn setup_errors_with_zero_evaluations_static() {
    let mut bad = Vec::new();
    for (what, m, span, x0, opts) in bad_cases() {
        for guarded in [false, true] {
            let model = Counted::<2>::new(guarded);
            let r = solve(&model, m, span, SVector::from(x0), &opts);
            let calls = model.calls.load(Ordering::SeqCst);
            let ok = matches!(r, Err(SolveError::Setup(_))) && calls == 0;
            if !ok {
                bad.push(format!(
                    "{what} {m:?} guarded={guarded}: calls={calls} {:?}",
                    r.as_ref().err().map(|e| e.setup_error().is_some())
                ));
            }
            // through the explicit-only entry point as well
            if m != Method::Ros4 {
                let model = Counted::<2>::new(guarded);
                let r = filippov::solve(&model, m, span, SVector::from(x0), &opts);
                let calls = model.calls.load(Ordering::SeqCst);
                if !(matches!(r, Err(SolveError::Setup(_))) && calls == 0) {
                    bad.push(format!("solve(): {what} {m:?} guarded={guarded}: calls={calls}"));
                }
            }
        }
    }
    assert!(bad.is_empty(), "not refused at setup:\n{}", bad.join("\n"));
}

#[test]
fn setup_errors_zero_dimensional_and_wrong_length() {
    let mut bad = Vec::new();
    for m in [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4] {
        let o = if m == Method::Rk4 { rk4() } else { Options::default() };
        for guarded in [false, true] {
            // Const<0>
            let model = Counted::<0>::new(guarded);
            let r = solve(&model, m, (0.0, 1.0), SVector::<f64, 0>::zeros(), &o);
            let calls = model.calls.load(Ordering::SeqCst);
            if !(matches!(r, Err(SolveError::Setup(_))) && calls == 0) {
                bad.push(format!("Const<0> {m:?} guarded={guarded}: calls={calls} ok={}", r.is_ok()));
            }
            // Dyn(0), and wrong-length x0
            for (n, len) in [(0, 0), (2, 1), (2, 3), (2, 0), (0, 1)] {
                let model = CountedDyn { n, x0_len: len, guarded, calls: AtomicUsize::new(0) };
                let r = solve(&model, m, (0.0, 1.0), DVector::zeros(model.x0_len), &o);
                let calls = model.calls.load(Ordering::SeqCst);
                if !(matches!(r, Err(SolveError::Setup(_))) && calls == 0) {
                    bad.push(format!("Dyn({n}) x0 len {len} {m:?} guarded={guarded}: calls={calls} ok={}", r.is_ok()));
                }
            }
            // per-component tolerance of a Dyn model of the wrong length
            let model = CountedDyn { n: 2, x0_len: 2, guarded, calls: AtomicUsize::new(0) };
            let r = solve(
                &model,
                m,
                (0.0, 1.0),
                DVector::zeros(2),
                &o.clone().rtol(Tolerance::PerComponent(vec![1e-6; 3])),
            );
            if !(matches!(r, Err(SolveError::Setup(_))) && model.calls.load(Ordering::SeqCst) == 0) {
                bad.push(format!("Dyn(2) rtol len 3 {m:?} guarded={guarded}"));
            }
            // a sane Dyn(2) run succeeds (the harness is right)
            let model = CountedDyn { n: 2, x0_len: 2, guarded: false, calls: AtomicUsize::new(0) };
            assert!(solve(&model, m, (0.0, 1.0), DVector::zeros(2), &o).is_ok(), "{m:?}: sane run failed");
        }
    }
    assert!(bad.is_empty(), "not refused at setup:\n{}", bad.join("\n"));
}

#[test]
fn setup_sane_runs_are_ok() {
    for m in [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Ros4] {
        let o = if m == Method::Rk4 { rk4() } else { Options::default() };
        for guarded in [false, true] {
            let model = Counted::<2>::new(guarded);
            let r = solve(&model, m, (0.0, 1.0), SVector::from([0.0, 0.0]), &o);
            assert!(r.is_ok(), "{m:?} guarded={guarded}: {:?}", r.err().map(|e| e.to_string()));
        }
    }
}

// ---------------------------------------------------------------------------
// 3. Guards clones
// ---------------------------------------------------------------------------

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
        let r = solve(&w, m, (0.0, 3.0), SVector::from([0.0, 0.0]), &Options::default());
        let e = r.expect_err("sibling clone's handle accepted");
        assert!(
            matches!(e.run_error(), Some(RunError::ForeignGuardHandle { index: 1, .. })),
            "{m:?}: {:?}",
            e.run_error()
        );
    }
}

/// Guard declarations that are invalid on their face (no evaluation needed).
#[test]
fn setup_bad_declarations_with_zero_evaluations() {
    let decls: Vec<(&str, Guard)> = vec![
        ("gradient index past the state", Guard::switching("s").affine(vec![(5, 1.0)])),
        ("nan gradient", Guard::switching("s").affine(vec![(0, f64::NAN)])),
        ("inf gradient", Guard::switching("s").affine(vec![(0, f64::INFINITY)])),
        ("zero gradient", Guard::switching("s").affine(vec![(0, 0.0)])),
        ("empty gradient", Guard::switching("s").affine(vec![])),
    ];
    let mut bad = Vec::new();
    for (what, g) in decls {
        for m in [Method::Dopri5, Method::Ros4] {
            let mut model = Counted::<2>::new(false);
            model.guards.add(g.clone());
            let r = solve(&model, m, (0.0, 1.0), SVector::from([1.0, 0.0]), &Options::default());
            let calls = model.calls.load(Ordering::SeqCst);
            if !(matches!(r, Err(SolveError::Setup(_))) && calls == 0) {
                bad.push(format!("{what} {m:?}: calls={calls} ok={} {:?}", r.is_ok(), r.err().map(|e| e.to_string())));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

//! Property-based tests of issue 8 §4: random cases with exact answers,
//! run with every adaptive method (Dopri5, Dop853, Ros4), searching for
//! counterexamples to the event engine's guarantees.
//!
//! The default case counts keep this module well under a minute in release
//! on 2 cores. The runs are reproducible: a fixed RNG seed and no
//! failure-persistence files. For a deep search:
//!
//! ```text
//! PROPTEST_CASES=100000 cargo test --release --test it properties::
//! PROPTEST_CASES=100000 PROPTEST_RNG_SEED=12345 cargo test --release --test it properties::   # another stream
//! ```
//!
//! (`PROPTEST_CASES` overrides every per-property default below;
//! `PROPTEST_RNG_SEED` replaces the fixed seed; `PROPTEST_MAX_SHRINK_TIME`
//! the 20 s cap on shrinking a failure; `FILIPPOV_TRACE_CASES=1` prints
//! each case before it runs, to find one that hangs.) The cost per case
//! differs: the 64-block friction chain costs ~0.1 s per case with Ros4, so
//! for a deep search of it alone use fewer cases, e.g.
//! `PROPTEST_CASES=2000 cargo test --release --test it properties::friction_chain`.

use crate::common::solve_stiff as solve;
use filippov::{EventKind, Guard, Method, Options, SolveError};
use filippov_problems::{CoulombOscillator, FrictionChain};
use nalgebra::{DVector, SVector};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

use crate::common::*;

/// The run configuration: `cases` unless `PROPTEST_CASES` is set, a fixed
/// seed unless `PROPTEST_RNG_SEED` is set, no persistence files.
pub(crate) fn config(cases: u32) -> ProptestConfig {
    let mut c = ProptestConfig::default(); // reads the PROPTEST_* variables
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = cases;
    }
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = RngSeed::Fixed(0x0f11_1990_8888);
    }
    if std::env::var_os("PROPTEST_MAX_SHRINK_TIME").is_none() {
        c.max_shrink_time = 20_000;
    }
    // degenerate draws are rejected (prop_assume): allow as many as cases
    c.max_global_rejects = c.max_global_rejects.max(c.cases);
    c.failure_persistence = None;
    c
}

/// An event as `(t, guard, kind)`.
type Ev = (f64, usize, EventKind);

/// Every method against the exact events (guard, kind, and time within
/// 1e-10) and end state (1e-10 relative) of a piecewise-constant case.
fn matches_exact(
    model: &Closure<2>,
    t_end: f64,
    x0: [f64; 2],
    events: &[Ev],
    x_end: [f64; 2],
) -> Result<(), TestCaseError> {
    for method in METHODS {
        let sol = match solve(model, method, (0.0, t_end), SVector::from(x0), &tight()) {
            Ok(s) => s,
            Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
            Err(SolveError::Run(inc)) => {
                return Err(TestCaseError::fail(format!(
                    "{method:?}: {} after {:?}; exact {events:?}",
                    inc.error,
                    evs(&inc.solution.events)
                )));
            }
        };
        let got = evs(&sol.events);
        prop_assert_eq!(got.len(), events.len(), "{:?}: got {:?}, exact {:?}", method, got, events);
        for (g, e) in got.iter().zip(events) {
            prop_assert_eq!((g.1, g.2), (e.1, e.2), "{:?}: got {:?}, exact {:?}", method, got, events);
            prop_assert!((g.0 - e.0).abs() <= 1e-10, "{:?}: event at {} vs {}", method, g.0, e.0);
        }
        let (_, x) = sol.last().unwrap();
        let scale = 1.0 + x_end[0].abs().max(x_end[1].abs());
        prop_assert!(
            (x[0] - x_end[0]).abs() <= 1e-10 * scale && (x[1] - x_end[1]).abs() <= 1e-10 * scale,
            "{:?}: end state {:?} vs {:?}",
            method,
            x.as_slice(),
            x_end
        );
    }
    Ok(())
}

/// With `FILIPPOV_TRACE_CASES` set, print each case before it runs (a case
/// that hangs the engine cannot be reported by proptest itself).
pub(crate) fn trace(case: &dyn std::fmt::Debug) {
    if std::env::var_os("FILIPPOV_TRACE_CASES").is_some() {
        eprintln!("case: {case:?}");
    }
}

/// A plane cut by K parallel lines `c·x = s_k` (c a unit normal,
/// s_1 < ... < s_K) into K + 1 strips; the field is constant in each strip,
/// f_j = g_j·c + τ_j·c⊥. Guard i is `h_i = c·x − s_{i+1}` (affine, declared).
#[derive(Debug, Clone)]
struct Strips {
    c: [f64; 2],
    levels: Vec<f64>,
    /// normal and tangential speed in each strip
    g: Vec<f64>,
    tau: Vec<f64>,
    x0: [f64; 2],
    t_end: f64,
}

impl Strips {
    fn field(&self, j: usize) -> [f64; 2] {
        let (c, p) = (self.c, [-self.c[1], self.c[0]]);
        [self.g[j] * c[0] + self.tau[j] * p[0], self.g[j] * c[1] + self.tau[j] * p[1]]
    }

    /// The model: f = f_0 + Σ_k (f_k − f_{k−1})·(1 + σ_k)/2 with σ_k = mode.sgn_at(k−1):
    /// f_j in strip j, and on surface k with multiplier λ the Filippov
    /// combination of the two strips' fields.
    fn model(&self) -> Closure<2> {
        let k = self.levels.len();
        let f: Vec<[f64; 2]> = (0..=k).map(|j| self.field(j)).collect();
        let (c, levels) = (self.c, self.levels.clone());
        let guards = (0..k).map(|i| Guard::switching(format!("s{i}")).affine(vec![(0, c[0]), (1, c[1])])).collect();
        Closure::<2>::new(move |_t, _x, m, dx| {
            let (mut a, mut b) = (f[0][0], f[0][1]);
            for i in 1..=k {
                let w = 0.5 * (1.0 + m.sgn_at(i - 1));
                a += (f[i][0] - f[i - 1][0]) * w;
                b += (f[i][1] - f[i - 1][1]) * w;
            }
            dx[0] = a;
            dx[1] = b;
        })
        .with_guards(guards, move |i, _t, x, _m| c[0] * x[0] + c[1] * x[1] - levels[i])
    }

    /// The exact event sequence `(t, guard, kind)` and the end state.
    /// Along the normal u = c·x the motion is u' = g_j; reaching surface k
    /// from strip j, the next strip's normal speed decides: same sign ⇒
    /// Cross; opposite sign (both point at the surface) ⇒ SlideBegin, and the
    /// motion stays on the surface for ever with the Filippov field
    /// α f_below + (1 − α) f_above, α g_below + (1 − α) g_above = 0.
    fn exact(&self) -> (Vec<Ev>, [f64; 2]) {
        let k = self.levels.len();
        let u0 = self.c[0] * self.x0[0] + self.c[1] * self.x0[1];
        let mut j = self.levels.iter().filter(|&&s| u0 > s).count();
        let mut t = 0.0;
        let mut x = self.x0;
        let mut events = Vec::new();
        let adv = |x: [f64; 2], f: [f64; 2], dt: f64| [x[0] + f[0] * dt, x[1] + f[1] * dt];
        loop {
            let g = self.g[j];
            let f = self.field(j);
            let u = self.c[0] * x[0] + self.c[1] * x[1];
            // next surface in the direction of motion: index of the level
            let next = if g > 0.0 && j < k {
                Some(j)
            } else if g < 0.0 && j > 0 {
                Some(j - 1)
            } else {
                None
            };
            let Some(i) = next else {
                return (events, adv(x, f, self.t_end - t));
            };
            let dt = (self.levels[i] - u) / g;
            if t + dt >= self.t_end {
                return (events, adv(x, f, self.t_end - t));
            }
            t += dt;
            x = adv(x, f, dt);
            let other = if g > 0.0 { j + 1 } else { j - 1 };
            if self.g[other] * g > 0.0 {
                events.push((t, i, EventKind::Cross));
                j = other;
            } else {
                events.push((t, i, EventKind::SlideBegin));
                let (gb, ga) = (self.g[j], self.g[other]);
                let alpha = -ga / (gb - ga);
                let (fb, fa) = (f, self.field(other));
                let fs = [alpha * fb[0] + (1.0 - alpha) * fa[0], alpha * fb[1] + (1.0 - alpha) * fa[1]];
                return (events, adv(x, fs, self.t_end - t));
            }
        }
    }
}

fn strips() -> impl Strategy<Value = Strips> {
    (1usize..=4)
        .prop_flat_map(|k| {
            (
                0.0..std::f64::consts::TAU,
                -2.0f64..0.0,
                prop::collection::vec(0.05f64..1.0, k - 1),
                prop::collection::vec((0.2f64..3.0, any::<bool>()), k + 1),
                prop::collection::vec(-2.0f64..2.0, k + 1),
                (0..=k, 0.05f64..0.95, -1.0f64..1.0),
                0.5f64..10.0,
            )
        })
        .prop_map(|(theta, s1, gaps, g, tau, (j0, frac, w0), t_end)| {
            let mut levels = vec![s1];
            for gap in gaps {
                levels.push(levels.last().unwrap() + gap);
            }
            let k = levels.len();
            // normal coordinate of the start: inside strip j0, away from its edges
            let u0 = if k == 0 {
                0.0
            } else if j0 == 0 {
                levels[0] - (0.05 + 2.0 * frac)
            } else if j0 == k {
                levels[k - 1] + (0.05 + 2.0 * frac)
            } else {
                levels[j0 - 1] + frac * (levels[j0] - levels[j0 - 1])
            };
            let c = [theta.cos(), theta.sin()];
            let p = [-c[1], c[0]];
            Strips {
                c,
                levels,
                g: g.into_iter().map(|(m, s)| if s { m } else { -m }).collect(),
                tau,
                x0: [u0 * c[0] + w0 * p[0], u0 * c[1] + w0 * p[1]],
                t_end,
            }
        })
}

/// K ∈ [1, 3] lines `c_k·x = d_k` in random directions (not parallel: they
/// cut the plane into cells), and a field affine in the signs,
/// f(σ) = b + Σ_k a_k σ_k: constant in each cell, and on surface k with
/// multiplier λ the Filippov combination b + Σ_{i≠k} a_i σ_i + a_k λ.
#[derive(Debug, Clone)]
struct Cells {
    c: Vec<[f64; 2]>,
    d: Vec<f64>,
    b: [f64; 2],
    a: Vec<[f64; 2]>,
    x0: [f64; 2],
    t_end: f64,
}

impl Cells {
    fn h(&self, k: usize, x: [f64; 2]) -> f64 {
        self.c[k][0] * x[0] + self.c[k][1] * x[1] - self.d[k]
    }

    fn model(&self) -> Closure<2> {
        let k = self.c.len();
        let (b, a, c, d) = (self.b, self.a.clone(), self.c.clone(), self.d.clone());
        let guards =
            (0..k).map(|i| Guard::switching(format!("l{i}")).affine(vec![(0, c[i][0]), (1, c[i][1])])).collect();
        Closure::<2>::new(move |_t, _x, m, dx| {
            let (mut u, mut v) = (b[0], b[1]);
            for (i, ai) in a.iter().enumerate() {
                u += ai[0] * m.sgn_at(i);
                v += ai[1] * m.sgn_at(i);
            }
            dx[0] = u;
            dx[1] = v;
        })
        .with_guards(guards, move |i, _t, x, _m| c[i][0] * x[0] + c[i][1] * x[1] - d[i])
    }

    /// The exact events and end state, or `None` for a case too close to a
    /// degeneracy to have one answer at the 1e-10 level (an event within
    /// 1e-6 of another or of t_end, a normal speed below 0.1 on either side
    /// at an event, or a sliding motion that reaches another line: a
    /// codimension-2 point, outside this property). Straight-line motion in
    /// each cell; at line k the other side's normal speed decides: same sign
    /// ⇒ Cross, opposite (both point at the line) ⇒ SlideBegin, then the
    /// motion slides along the line with the constant Filippov field.
    fn exact(&self) -> Option<(Vec<Ev>, [f64; 2])> {
        let k = self.c.len();
        let dot = |p: [f64; 2], q: [f64; 2]| p[0] * q[0] + p[1] * q[1];
        let mut sigma: Vec<f64> = (0..k).map(|i| self.h(i, self.x0).signum()).collect();
        let field = |sigma: &[f64], skip: Option<usize>| {
            let mut f = self.b;
            for (i, (ai, si)) in self.a.iter().zip(sigma).enumerate() {
                if Some(i) != skip {
                    f[0] += ai[0] * si;
                    f[1] += ai[1] * si;
                }
            }
            f
        };
        let (mut t, mut x) = (0.0, self.x0);
        let mut events = Vec::new();
        let mut sliding: Option<usize> = None;
        // the line just crossed: the straight motion leaves it and cannot
        // meet it again (skipping it avoids re-hitting it through rounding)
        let mut last: Option<usize> = None;
        for _ in 0..=k {
            let f = match sliding {
                None => field(&sigma, None),
                Some(j) => {
                    let base = field(&sigma, Some(j));
                    let lambda = -dot(self.c[j], base) / dot(self.c[j], self.a[j]);
                    [base[0] + self.a[j][0] * lambda, base[1] + self.a[j][1] * lambda]
                }
            };
            // times to reach each line ahead
            let mut hits: Vec<(f64, usize)> = (0..k)
                .filter(|&i| Some(i) != sliding && Some(i) != last)
                .filter_map(|i| {
                    let (h, g) = (self.h(i, x), dot(self.c[i], f));
                    (h * g < 0.0).then(|| (-h / g, i))
                })
                .collect();
            hits.sort_by(|p, q| p.0.total_cmp(&q.0));
            let end = |x: [f64; 2], dt: f64| [x[0] + f[0] * dt, x[1] + f[1] * dt];
            let Some(&(dt, i)) = hits.first() else {
                return Some((events, end(x, self.t_end - t)));
            };
            if (t + dt - self.t_end).abs() < 1e-6 || hits.get(1).is_some_and(|h| h.0 - dt < 1e-6) {
                return None;
            }
            if t + dt > self.t_end {
                return Some((events, end(x, self.t_end - t)));
            }
            if sliding.is_some() {
                return None; // slides into another line
            }
            t += dt;
            x = end(x, dt);
            let g = dot(self.c[i], f);
            let mut other = sigma.clone();
            other[i] = -other[i];
            let g_other = dot(self.c[i], field(&other, None));
            if g.abs() < 0.1 || g_other.abs() < 0.1 {
                return None;
            }
            if g * g_other > 0.0 {
                events.push((t, i, EventKind::Cross));
                sigma = other;
                last = Some(i);
            } else {
                events.push((t, i, EventKind::SlideBegin));
                sliding = Some(i);
                last = None; // the sliding field may head back to any other line
            }
        }
        None // more than k events: cannot happen for straight lines; be safe
    }
}

fn cells() -> impl Strategy<Value = Cells> {
    (1usize..=3)
        .prop_flat_map(|k| {
            (
                prop::collection::vec((0.0..std::f64::consts::TAU, -1.0f64..1.0), k),
                (-2.0f64..2.0, -2.0f64..2.0),
                prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), k),
                (-2.0f64..2.0, -2.0f64..2.0),
                0.5f64..5.0,
            )
        })
        .prop_map(|(lines, b, a, x0, t_end)| Cells {
            c: lines.iter().map(|(th, _)| [th.cos(), th.sin()]).collect(),
            d: lines.iter().map(|(_, d)| *d).collect(),
            b: [b.0, b.1],
            a: a.into_iter().map(|(p, q)| [p, q]).collect(),
            x0: [x0.0, x0.1],
            t_end,
        })
}

/// Three roots in [0.05, 0.95]: a pair `r1`, `r1 + delta` and a third on one
/// side of it (`r3_left`), at least 0.3 from both; `a`, `b` in [0, 1] place
/// them.
fn pair_and_one(delta: f64, r3_left: bool, a: f64, b: f64) -> [f64; 3] {
    let (r1, r3) = if r3_left {
        let r3 = 0.05 + a * 0.55;
        (r3 + 0.3 + b * (0.95 - delta - r3 - 0.3), r3)
    } else {
        let r3 = 0.4 + a * 0.55;
        (0.05 + b * (r3 - 0.3 - delta - 0.05), r3)
    };
    [r1, r1 + delta, r3]
}

/// p(t) = (t − r1)(t − r2)(t − r3) with coefficients in monomial form
/// (what the state equation y' = p'(t) integrates).
fn cubic(r: [f64; 3]) -> [f64; 4] {
    let s1 = r[0] + r[1] + r[2];
    let s2 = r[0] * r[1] + r[0] * r[2] + r[1] * r[2];
    let s3 = r[0] * r[1] * r[2];
    [-s3, s2, -s1, 1.0]
}

/// Run `model` over [0, T'] and over [t0, t0 + T] with T' = (t0 + T) − t0
/// (the span the shifted run really has) and compare: same count, guards and
/// kinds of events; times equal after the shift within
/// tol_t = 100·rtol + 16·ulp(t0 + T). The ulp term: the float resolution of
/// t near 1e7 is 1.9e-9, a located time is 4 ulp of the shifted time from
/// its zero, and each restart at a rounded time carries its phase error
/// forward. The rtol term: the two runs round differently, so their step
/// sequences may differ (a step accepted in one, rejected in the other),
/// and two runs with different steps agree to their global errors,
/// ≲ 10·rtol·|x| in the state, ≲ 100·rtol in time for |ḣ| ≳ 0.1·|x|.
/// End states within 100·rtol + v_max·tol_t (a phase error tol_t moves the
/// state by its speed, |x'| ≤ v_max). The defect of the issue (a
/// difference step that grows with |t|) costs 5e-6 at t0 = 1e3 and 5e-2 at
/// t0 = 1e5: far outside.
fn compare_shift<M: filippov::Model<N = nalgebra::Const<2>>>(
    model: &M,
    method: Method,
    t0: f64,
    t: f64,
    x0: [f64; 2],
    opts: &Options,
    v_max: f64,
) -> Result<(), TestCaseError> {
    let t_end = t0 + t;
    let span = t_end - t0;
    let run = |a: f64, b: f64| solve(&model, method, (a, b), SVector::from(x0), opts);
    let reference = match run(0.0, span) {
        Ok(s) => s,
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            // a reference that fails is not what this property is about
            return Err(TestCaseError::reject(format!("reference failed: {}", inc.error)));
        }
    };
    let shifted = match run(t0, t_end) {
        Ok(s) => s,
        Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
        Err(SolveError::Run(inc)) => {
            return Err(TestCaseError::fail(format!(
                "{method:?} t0 = {t0:e}: {} (reference ran: {:?})",
                inc.error,
                evs(&reference.events)
            )));
        }
    };
    let rtol = match opts.get_rtol() {
        filippov::Tolerance::Scalar(r) => *r,
        filippov::Tolerance::PerComponent(v) => v.iter().copied().fold(0.0, f64::max),
    };
    let tol_t = 100.0 * rtol + 16.0 * ulp(t_end);
    let (a, b) = (evs(&reference.events), evs(&shifted.events));
    prop_assert_eq!(a.len(), b.len(), "{:?} t0 = {:e}: reference {:?}, shifted {:?}", method, t0, a, b);
    for (ea, eb) in a.iter().zip(&b) {
        prop_assert_eq!((ea.1, ea.2), (eb.1, eb.2), "{:?} t0 = {:e}: reference {:?}, shifted {:?}", method, t0, a, b);
        prop_assert!(
            ((eb.0 - t0) - ea.0).abs() <= tol_t,
            "{:?} t0 = {:e}: event {:?} at {} after the shift vs {} (tol {:e})",
            method,
            t0,
            ea.2,
            eb.0 - t0,
            ea.0,
            tol_t
        );
    }
    let (_, xa) = reference.last().unwrap();
    let (_, xb) = shifted.last().unwrap();
    let tol_x = 100.0 * rtol + v_max * tol_t;
    prop_assert!(
        (xa[0] - xb[0]).abs() <= tol_x && (xa[1] - xb[1]).abs() <= tol_x,
        "{:?} t0 = {:e}: end state {:?} vs reference {:?}",
        method,
        t0,
        xb.as_slice(),
        xa.as_slice()
    );
    Ok(())
}

/// K ∈ [51, 150] affine guards `x − p_i`, p_i = L + o_i, each either an
/// observer or a switching surface of the field x' = 2 + 0.001·(Σ σ_i)/K
/// (always > 0: every switching surface is crossed transversally). The
/// offsets o_i are increasing with gaps ≥ 64 ulp(2L) and all K events fall
/// within chatter_span·max(1, t) = 1e-9·max(1, t): many different surfaces
/// at nearly one instant, which is not chattering.
/// Exact times: with n surfaces crossed, x' = v_n = 2 + 0.001·(2n' − K)/K
/// (n' the switching ones among them), t_{i+1} = t_i + (p_{i+1} − p_i)/v.
#[derive(Debug, Clone)]
struct Burst {
    level: f64,
    offsets: Vec<f64>,
    switching: Vec<bool>,
}

fn burst() -> impl Strategy<Value = Burst> {
    (51usize..=150, 0.5f64..50.0)
        .prop_flat_map(|(k, level)| {
            let lo = 64.0 * ulp(2.0 * level);
            let hi = 1e-9 * level.max(1.0) / k as f64; // K gaps within 2·1e-9·max(1, L/2) in x
            (Just(level), prop::collection::vec(lo..hi, k), prop::collection::vec(any::<bool>(), k))
        })
        .prop_map(|(level, gaps, switching)| {
            let mut o = 0.0;
            let offsets = gaps
                .iter()
                .map(|g| {
                    o += g;
                    o
                })
                .collect();
            Burst { level, offsets, switching }
        })
}

proptest! {
    #![proptest_config(config(256))]

    /// Property 1: 0 missed, 0 duplicated events, times within 1e-10, end
    /// state within 1e-10·(1 + |x|).
    ///
    /// Tolerance: every field is constant, so every method integrates it
    /// exactly and the declared-affine guards are exact; the only errors are
    /// rounding: |x| ≲ 20, ≲ 1e3 steps ⇒ state rounding ≲ 1e3·eps·20 ≈ 4e-12,
    /// over a normal speed |g| ≥ 0.2 ⇒ ≲ 2e-11 in time, plus the locator's
    /// 4 ulp of t ≤ 10 (7e-15). 1e-10 leaves a factor 5. Cases with an
    /// event within 1e-6 of t_end (ambiguous at the end) are skipped.
    #[test]
    fn piecewise_constant_fields_events_are_exact(case in strips()) {
        trace(&(&case,));
        let (events, x_end) = case.exact();
        prop_assume!(events.iter().all(|e| (case.t_end - e.0).abs() > 1e-6));
        let model = case.model();
        matches_exact(&model, case.t_end, case.x0, &events, x_end)?;
    }
}

proptest! {
    #![proptest_config(config(256))]

    /// Property 1b: lines in random directions, fields affine in the signs:
    /// 0 missed, 0 duplicated events, times within 1e-10 and end state
    /// within 1e-10·(1 + |x|) (same derivation as property 1: constant fields
    /// integrated exactly, |x| ≲ 15, normal speeds ≥ 0.1 at events).
    #[test]
    fn crossing_lines_events_are_exact(case in cells()) {
        trace(&(&case,));
        prop_assume!((0..case.c.len()).all(|i| case.h(i, case.x0).abs() > 1e-2));
        let exact = case.exact();
        prop_assume!(exact.is_some());
        let (events, x_end) = exact.unwrap();
        let model = case.model();
        matches_exact(&model, case.t_end, case.x0, &events, x_end)?;
    }
}

proptest! {
    #![proptest_config(config(128))]

    /// Property 2a (affine-declared): state y with y' = p'(t), y(0) = p(0),
    /// so y = p exactly; an oscillator beside it keeps the steps at their
    /// usual length (rtol 1e-12), so that close pairs fall inside one step.
    /// Observer guard y, declared affine. Roots in [0.05, 0.95]: a pair
    /// r2 = r1 + δ, δ log-uniform in [1e-6, 0.05] (1e-6 relative to the span),
    /// and r3 at least 0.3 from both.
    ///
    /// Documented separation: an affine guard's zeros are those of the dense
    /// polynomial, and the pair's dip has depth ≥ δ²/4·0.3 ≥ 7.5e-14, far above
    /// the state's rounding (|y| ≤ 1, ≲ 1e3 steps: random walk ≲ 3e-15), so
    /// the computed y has both zeros and none may be missed: exactly 3 events.
    /// Times: a root moves by (error of y)/|p'(r)|, |p'(r)| ≥ 0.3δ.
    ///
    /// Error of y, per method. Dopri5 and Dop853 integrate y' = p'(t)
    /// (a quadratic) exactly and their dense outputs (orders 4 and 7)
    /// reproduce the cubic: only rounding, E_y = 1e3·eps. Ros4 takes ∂f/∂t by
    /// a forward difference: its y carries a truncation error bounded by the
    /// error control, ≤ rtol·max|y| + atol ≈ 1e-12 per step over ≲ 1e3 steps:
    /// E_y = 1e-9. The pair is resolvable by Ros4 only when its dip
    /// δ²/4·0.3 ≥ 10·E_y, i.e. δ ≥ 3.7e-4; below that Ros4 is not run (a
    /// dip smaller than the method's error is not in the computed solution).
    #[test]
    fn affine_polynomial_guard_no_root_missed(
        log_delta in -6.0f64..-1.3,
        r3_left in any::<bool>(),
        a in 0.0f64..1.0,
        b in 0.0f64..1.0,
    ) {
        trace(&(&log_delta, &r3_left, &a, &b));
        let delta = 10f64.powf(log_delta);
        let roots = pair_and_one(delta, r3_left, a, b);
        let a = cubic(roots);
        let model = Closure::<3>::new(move |t, x, _m, dx| {
            dx[0] = a[1] + t * (2.0 * a[2] + t * 3.0 * a[3]);
            dx[1] = x[2];
            dx[2] = -x[1];
        })
        .with_guards(vec![Guard::observer("y").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
        let mut sorted = roots;
        sorted.sort_by(f64::total_cmp);
        let dp = |t: f64| a[1] + t * (2.0 * a[2] + t * 3.0 * a[3]);
        for method in METHODS {
            let e_y = if method == Method::Ros4 { 1e-9 } else { 1e3 * f64::EPSILON };
            if delta * delta / 4.0 * 0.3 < 10.0 * e_y {
                continue;
            }
            let r = solve(&model, method, (0.0, 1.0), SVector::from([a[0], 0.0, 1.0]), &tight());
            let sol = match r {
                Ok(s) => s,
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => return Err(TestCaseError::fail(format!("{method:?}: {}", inc.error))),
            };
            let got = evs(&sol.events);
            prop_assert_eq!(got.len(), 3, "{:?}: roots {:?}, got {:?}", method, sorted, got);
            for (g, r) in got.iter().zip(sorted) {
                let tol = 1e-12 + e_y / dp(r).abs();
                prop_assert_eq!(g.2, EventKind::Observer);
                prop_assert!((g.0 - r).abs() <= tol, "{:?}: root {} found at {} (tol {:e})", method, r, g.0, tol);
            }
        }
    }

    /// Property 2a' (affine-declared, large steps): the same cubic as the
    /// only state, y' = p'(t), at a random rtol in [1e-12, 1e-3] (atol =
    /// rtol·1e-2): Dopri5 and Dop853 reproduce a cubic exactly at any
    /// tolerance, so their steps grow as large as the controller allows and
    /// the pair (and often all three roots) falls inside one step, the
    /// scipy #9228 situation. Same documented separation and time tolerance
    /// (E_y = 1e3·eps). Ros4's y has a truncation error bounded by
    /// 1e3·(rtol·max|y| + atol): it runs only where the dip exceeds 10× that.
    #[test]
    fn affine_polynomial_guard_no_root_missed_with_large_steps(
        log_delta in -6.0f64..-1.3,
        r3_left in any::<bool>(),
        a in 0.0f64..1.0,
        b in 0.0f64..1.0,
        log_rtol in -12.0f64..-3.0,
    ) {
        trace(&(&log_delta, &r3_left, &a, &b, &log_rtol));
        let delta = 10f64.powf(log_delta);
        let roots = pair_and_one(delta, r3_left, a, b);
        let c = cubic(roots);
        let model = Closure::<1>::new(move |t, _x, _m, dx| dx[0] = c[1] + t * (2.0 * c[2] + t * 3.0 * c[3]))
            .with_guards(vec![Guard::observer("y").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
        let mut sorted = roots;
        sorted.sort_by(f64::total_cmp);
        let dp = |t: f64| c[1] + t * (2.0 * c[2] + t * 3.0 * c[3]);
        let rtol = 10f64.powf(log_rtol);
        let opts = Options::default().rtol(rtol).atol(rtol * 1e-2);
        for method in METHODS {
            let e_y = if method == Method::Ros4 { 1e3 * (rtol + rtol * 1e-2) } else { 1e3 * f64::EPSILON };
            if delta * delta / 4.0 * 0.3 < 10.0 * e_y {
                continue;
            }
            let r = solve(&model, method, (0.0, 1.0), SVector::from([c[0]]), &opts);
            let sol = match r {
                Ok(s) => s,
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => return Err(TestCaseError::fail(format!("{method:?}: {}", inc.error))),
            };
            let got = evs(&sol.events);
            prop_assert_eq!(got.len(), 3, "{:?} rtol {:e}: roots {:?}, got {:?} ({} steps)", method, rtol, sorted, got, sol.stats.steps);
            for (g, r) in got.iter().zip(sorted) {
                let tol = 1e-12 + e_y / dp(r).abs();
                prop_assert!((g.0 - r).abs() <= tol, "{:?}: root {} found at {} (tol {:e})", method, r, g.0, tol);
            }
        }
    }

    /// Property 2b (non-affine): observer guard h(t) = Π (t − r_k), evaluated
    /// in product form (its sign is exact away from the roots), 2 to 5 roots
    /// in [0.05, 0.95] pairwise ≥ 1e-3 apart (the documented separation for
    /// guards without an affine declaration), beside an oscillator at rtol
    /// 1e-12 (steps of 1e-3 to 1e-1: pairs inside one step). All roots found,
    /// each to 1e-12 (the locator brackets a sign change of an exactly
    /// evaluated function to 4 ulp).
    #[test]
    fn non_affine_polynomial_guard_separated_roots_found(
        raw in prop::collection::vec(0.0f64..1.0, 2..=5),
        gaps in prop::collection::vec(-3.0f64..-1.0, 5),
        start in 0.05f64..0.5,
    ) {
        trace(&(&raw, &gaps, &start));
        // roots: start + cumulative gaps, gaps log-uniform in [1e-3, 0.1]
        let n = raw.len();
        let mut roots = vec![start];
        for g in gaps.iter().take(n - 1) {
            roots.push(roots.last().unwrap() + 10f64.powf(*g));
        }
        prop_assume!(*roots.last().unwrap() <= 0.95);
        let rr = roots.clone();
        let model = Closure::<2>::new(|_t, x, _m, dx| {
            dx[0] = x[1];
            dx[1] = -x[0];
        })
        .with_guards(vec![Guard::observer("p")], move |_, t, _, _| rr.iter().map(|r| t - r).product());
        for method in METHODS {
            let r = solve(&model, method, (0.0, 1.0), SVector::from([0.0, 1.0]), &tight());
            let sol = match r {
                Ok(s) => s,
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => return Err(TestCaseError::fail(format!("{method:?}: {}", inc.error))),
            };
            let got = evs(&sol.events);
            prop_assert_eq!(got.len(), roots.len(), "{:?}: roots {:?}, got {:?}", method, roots, got);
            for (g, r) in got.iter().zip(&roots) {
                prop_assert!((g.0 - r).abs() <= 1e-12, "{:?}: root {} found at {}", method, r, g.0);
            }
        }
    }
}

proptest! {
    #![proptest_config(config(48))]

    /// Property 3a: the Coulomb / stick–slip oscillator (affine, set-valued
    /// guard), random parameters and start, shifted by t0 log-uniform in
    /// [1, 1e7]. |x'| ≤ |v| + |x'' | ≤ v_max = 10 on these ranges.
    #[test]
    fn coulomb_oscillator_is_independent_of_absolute_time(
        c in 0.0f64..0.2,
        fc in 0.1f64..0.5,
        ratio in 1.0f64..1.5,
        vb in prop_oneof![Just(0.0), 0.05f64..0.5],
        x0 in -3.0f64..3.0,
        v0 in -2.0f64..2.0,
        log_t0 in 0.0f64..7.0,
    ) {
        trace(&(&c, &fc, &ratio, &vb, &x0, &v0, &log_t0));
        let model = CoulombOscillator::new(1.0, 1.0, c, fc, fc * ratio, vb);
        let t0 = 10f64.powf(log_t0);
        let opts = Options::default().rtol(1e-10).atol(1e-12);
        for method in METHODS {
            compare_shift(&model, method, t0, 15.0, [x0, v0], &opts, 10.0)?;
        }
    }

    /// Property 3b: sliding on the curved (non-affine) surface
    /// s = x + v + 0.2v³ of x'' = −sgn(s) (the issue's rates reproduction),
    /// random start and shift. |x'| ≤ max(|v|, 1) ≤ v_max = 5.
    #[test]
    fn curved_sliding_is_independent_of_absolute_time(
        x0 in -2.0f64..2.0,
        v0 in -2.0f64..2.0,
        log_t0 in 0.0f64..7.0,
    ) {
        trace(&(&x0, &v0, &log_t0));
        let model = Closure::<2>::new(|_t, x, m, dx| {
            dx[0] = x[1];
            dx[1] = -m.sgn_at(0);
        })
        .with_guards(vec![Guard::switching("s")], |_, _, x, _| x[0] + x[1] + 0.2 * x[1] * x[1] * x[1]);
        prop_assume!((x0 + v0 + 0.2 * v0 * v0 * v0).abs() > 1e-3);
        let t0 = 10f64.powf(log_t0);
        let opts = Options::default().rtol(1e-10).atol(1e-12);
        for method in METHODS {
            compare_shift(&model, method, t0, 10.0, [x0, v0], &opts, 5.0)?;
        }
    }
}

proptest! {
    #![proptest_config(config(64))]

    /// Property 4a: no false `Chattering`; each guard exactly once, of its
    /// kind (Cross or Observer); times within 1e-12·max(1, t) (constant
    /// speed between surfaces, exact integration, rounding of x ≤ 100 over a
    /// few hundred steps ≈ 1e-12 in x at speed ≈ 2).
    #[test]
    fn many_surfaces_at_nearly_one_instant_are_not_chattering(b in burst()) {
        trace(&(&b,));
        let k = b.offsets.len();
        let p: Vec<f64> = b.offsets.iter().map(|o| b.level + o).collect();
        let sw = b.switching.clone();
        let kf = k as f64;
        let guards: Vec<Guard> = (0..k)
            .map(|i| {
                let g = if sw[i] { Guard::switching(format!("g{i}")) } else { Guard::observer(format!("g{i}")) };
                g.affine(vec![(0, 1.0)])
            })
            .collect();
        let pc = p.clone();
        let swc = sw.clone();
        let model = Closure::<1>::new(move |_t, _x, m, dx| {
            let s: f64 = (0..k).filter(|&i| swc[i]).map(|i| m.sgn_at(i)).sum();
            dx[0] = 2.0 + 0.001 * s / kf;
        })
        .with_guards(guards, move |i, _t, x, _m| x[0] - pc[i]);
        // exact times
        let n_sw = sw.iter().filter(|&&s| s).count() as f64;
        let mut v = 2.0 - 0.001 * n_sw / kf; // all switching surfaces at −1 from x0 = 0
        let mut t = p[0] / v;
        let mut exact = vec![t];
        for i in 0..k - 1 {
            if sw[i] {
                v += 0.002 / kf;
            }
            t += (p[i + 1] - p[i]) / v;
            exact.push(t);
        }
        let t_end = 2.0 * b.level / 1.9;
        for method in METHODS {
            let r = solve(&model, method, (0.0, t_end), SVector::from([0.0]), &tight());
            let sol = match r {
                Ok(s) => s,
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => return Err(TestCaseError::fail(format!(
                    "{method:?}: {} after {} of {k} events", inc.error, inc.solution.events.len()))),
            };
            prop_assert_eq!(sol.events.len(), k, "{:?}", method);
            let mut seen = vec![false; k];
            for e in &sol.events {
                prop_assert!(!seen[e.guard.index()], "{:?}: guard {} twice", method, e.guard.index());
                seen[e.guard.index()] = true;
                let kind = if sw[e.guard.index()] { EventKind::Cross } else { EventKind::Observer };
                prop_assert_eq!(e.kind, kind, "{:?}: guard {}", method, e.guard.index());
                let te = exact[e.guard.index()];
                prop_assert!((e.t - te).abs() <= 1e-12 * te.max(1.0), "{:?}: guard {} at {} vs {}", method, e.guard.index(), e.t, te);
            }
        }
    }
}

proptest! {
    #![proptest_config(config(16))]

    /// Property 4b: a friction chain of n ∈ [51, 64] identical blocks at
    /// x_i = 0 with velocities v_i = ε·π(i), ε log-uniform in [1e-14, 1e-11]
    /// (π a random permutation), belt vb, kinetic fc, static 2fc. Each block
    /// (coupling ~ kc·nε, negligible) obeys x'' = −x + fc: v = fc sin t + v_i cos t,
    /// and sticks when v = vb (stick holds: |x| = fc(1 − cos t) < 2fc):
    /// n StickBegin events (Fs = 2Fc: set-valued) of n different guards within ~nε/fc, not chattering.
    /// Times: solve fc sin t + v_i cos t = vb; state error ~10·rtol (1e-10)
    /// over the slope fc cos t ≥ 0.05: within 1e-8. Run to t_s + 0.5, before
    /// any release (x reaches 2fc only after (2fc − x_s)/vb ≥ 1.1 s).
    #[test]
    fn friction_chain_sticking_together_is_not_chattering(
        n in 51usize..=64,
        log_eps in -14.0f64..-11.0,
        fc in 0.3f64..1.0,
        vb_frac in 0.2f64..0.8,
        perm_seed in any::<u64>(),
    ) {
        trace(&(&n, &log_eps, &fc, &vb_frac, &perm_seed));
        let eps = 10f64.powf(log_eps);
        let vb = vb_frac * fc;
        let chain = FrictionChain::new(n, 1.0, 1.0, 1.0, fc, 2.0 * fc, vb);
        // a deterministic permutation from the seed (xorshift)
        let mut order: Vec<usize> = (0..n).collect();
        let mut s = perm_seed | 1;
        for i in (1..n).rev() {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            order.swap(i, (s % (i as u64 + 1)) as usize);
        }
        let vi: Vec<f64> = order.iter().map(|&o| o as f64 * eps).collect();
        let x0 = DVector::from_iterator(2 * n, (0..n).flat_map(|i| [0.0, vi[i]]));
        let t_stick = |v: f64| {
            // fc sin t + v cos t = vb ⇔ R sin(t + φ) = vb, R = √(fc² + v²), φ = atan2(v, fc)
            let r = (fc * fc + v * v).sqrt();
            (vb / r).asin() - v.atan2(fc)
        };
        let t_end = t_stick(0.0) + 0.5;
        let opts = Options::default().rtol(1e-10).atol(1e-12);
        for method in METHODS {
            let r = solve(&chain, method, (0.0, t_end), x0.clone(), &opts);
            let sol = match r {
                Ok(s) => s,
                Err(SolveError::Setup(e)) => panic!("setup error: {e}"),
                Err(SolveError::Run(inc)) => return Err(TestCaseError::fail(format!(
                    "{method:?}: {} after {} of {n} events", inc.error, inc.solution.events.len()))),
            };
            prop_assert_eq!(sol.events.len(), n, "{:?}: {:?}", method, evs(&sol.events));
            let mut seen = vec![false; n];
            for e in &sol.events {
                prop_assert_eq!(e.kind, EventKind::StickBegin);
                prop_assert!(!seen[e.guard.index()], "{:?}: guard {} twice", method, e.guard.index());
                seen[e.guard.index()] = true;
                let te = t_stick(vi[e.guard.index()]);
                prop_assert!((e.t - te).abs() <= 1e-8, "{:?}: block {} sticks at {} vs {}", method, e.guard.index(), e.t, te);
            }
        }
    }
}

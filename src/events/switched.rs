//! The model as the integrator sees it under a run's switching semantics.
//!
//! [`Switched`] wraps the user's model and is itself a [`Model`]:
//!
//! - **exact**: the mode is frozen; on surfaces where the motion slides it
//!   evaluates the Filippov sliding field. For `k` sliding surfaces it
//!   evaluates the model `k + 1` times, at `λ = −1` for all and with each
//!   `λ_j = +1` in turn, and solves for the multipliers that make every
//!   sliding guard stationary (`Σ_j ∂ḣ_i/∂λ_j μ_j = −ḣ_i`). The field is
//!   the matching convex combination of the evaluated fields: Filippov's
//!   convex combination for one surface, the codimension-k hull for several.
//!   A set-valued law (static friction) enters because the model reads
//!   `mode.is_sliding_at(i)` and uses its sticking law in these evaluations.
//!   Surfaces declared independent take two evaluations and a diagonal
//!   solve; coupled affine surfaces of a model that gives its field by
//!   component take one whole evaluation and the rows that move, found by
//!   probing which surfaces each row reads, with a band solve
//!   ([`Switched::sparse_sliding`]).
//! - **tanh(ε)**: `sgn(h)` of every switching surface becomes
//!   `tanh(h/ε)`, computed live; kinks are evaluated live.
//! - **naive**: `sgn(h)` and kinks evaluated live: no events.
//!
//! Every model evaluation is counted here, so the run's statistics report
//! true model calls (a sliding RHS is `k + 1` of them).

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::error::RunError;
use crate::model::{Guard, GuardId, GuardKind, Guards, Misuse};
use crate::model::{Mode, Model, State};
use crate::options::Semantics;
use crate::solution::MAX_STORED_VALUES;

/// Scratch space of the wrapper (allocated once per run).
struct Scratch<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    mode: Mode,
    base: State<N>,
    sides: Vec<State<N>>,
    tmp: State<N>,
    sliding: Vec<usize>,
    r0: Vec<f64>,
    mat: Vec<f64>,
    alpha: Vec<f64>,
    /// Multipliers of the last sliding evaluation and where it was made.
    last_t: f64,
    last_x: State<N>,
    last_lambda: Vec<f64>,
    /// Attractivity of each sliding surface at the last evaluation:
    /// `q− − q+`, the rate of the guard toward the surface from both sides
    /// (positive: attracting; through zero: the sliding turns repelling).
    last_attract: Vec<f64>,
    /// Per state component: in the gradient of a sliding independent
    /// surface (set and cleared by each independent sliding evaluation).
    covered: Vec<bool>,
    /// The mode the sliding list, `independent` and `mode` were last
    /// prepared from (`valid`: since nothing else wrote `mode`): a step's
    /// stages share one mode, so the O(guards) preparation is made once
    /// per mode, not per evaluation.
    prepared: Mode,
    prepared_valid: bool,
    /// Every sliding surface of the prepared mode takes the diagonal path.
    independent: bool,
    /// Every sliding surface of the prepared mode is affine (the sparse
    /// coupled path needs their gradients).
    all_affine: bool,
    /// Per guard: its position in `sliding` (`u32::MAX`: not sliding).
    slot: Vec<u32>,
    /// The sparse coupled field ([`Switched::sparse_sliding`]): per
    /// component row `c`, `row_start[c]..row_start[c + 1]` indexes
    /// `entries`, the sliding surfaces `b` (positions in `sliding`) whose
    /// side moves that row, with the move `D_b[c] = f_c(b +) − f_c(−)`.
    row_start: Vec<u32>,
    entries: Vec<(u32, f64)>,
    /// The multiplier matrix in band storage (`band_solve`).
    band: Vec<f64>,
}

impl<N: Dim> Scratch<N>
where
    DefaultAllocator: Allocator<N>,
{
    /// Return a matrix buffer taken out for a solve.
    fn put_back(&mut self, banded: bool, store: Vec<f64>) {
        if banded {
            self.band = store;
        } else {
            self.mat = store;
        }
    }
}

/// What [`Switched::probe_rows`] found.
enum Rows {
    /// Every row given, finite and agreeing with the whole field.
    Given,
    /// A row not given, not finite in the `−` mode, or not the whole
    /// field's: the dense path decides.
    NotUsable,
    /// A row not finite on a `+` side (that component).
    NonFinite(usize),
}

/// What an evaluation of the sliding field found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum SlideEval {
    Ok,
    /// The multiplier system is singular (tangent surfaces, or a surface
    /// whose two sides have equal rates).
    Singular,
    /// A side field (or a rate) is NaN or infinite: the model's fault.
    NonFinite {
        component: usize,
    },
    /// The coupled field of this many surfaces would hold more numbers
    /// than [`MAX_STORED_VALUES`] (refused before anything is allocated).
    TooLarge {
        values: f64,
    },
}

/// The numbers the coupled sliding field holds for `k` surfaces of an
/// `n`-component model: one side field per surface and the `k × k`
/// multiplier matrix.
fn coupled_values(k: usize, n: usize) -> f64 {
    // f64: k·(n + k) may exceed usize
    k as f64 * (n as f64 + k as f64)
}

/// The user's model under a run's switching semantics.
pub(crate) struct Switched<M: Model>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// Owned (the caller's `&M` is a model too), so that a run object can
    /// own its whole engine.
    model: M,
    guards: Rc<[Guard]>,
    /// The declaration id of each guard (the handles passed to the model).
    sets: std::sync::Arc<[u32]>,
    semantics: Semantics,
    evals: Cell<usize>,
    /// Guard evaluations: calls of [`Model::guard`], and of
    /// [`Model::guard_gradient`] that gave a gradient.
    guard_calls: Cell<usize>,
    scratch: RefCell<Scratch<M::N>>,
    /// Gradient buffer for models that give guard gradients.
    grad: RefCell<State<M::N>>,
    /// The time scale of the run for difference quotients in time: the
    /// current step size, set by the engine (never |t|).
    time_scale: Cell<f64>,
    /// The first misuse of the mode by the model.
    misuse: Cell<Option<Misuse>>,
    /// The first non-finite result of [`Model::guard_gradient`] (state or
    /// time part): the guard's index and the time it was computed at.
    bad_gradient: Cell<Option<(usize, f64)>>,
    /// The first evaluation of the independent sliding field whose sides
    /// differed outside the sliding surfaces' gradients: the first sliding
    /// guard's index and the time.
    false_independence: Cell<Option<(usize, f64)>>,
    /// Slots of the model's discrete memory.
    memory_slots: Cell<usize>,
    /// The mode of the local sliding evaluations
    /// ([`Switched::local_sliding`]): the run's mode with every sliding
    /// surface on its `−` side, prepared once per step.
    local_mode: RefCell<Mode>,
    /// Components of the field computed alone ([`Model::rhs_component`]).
    component_evals: Cell<usize>,
    /// Per guard with an affine gradient: its largest coefficient's size
    /// and the squared norm in those units ([`Switched::keep_on_surfaces`]).
    surface_norms: Vec<(f64, f64)>,
}

/// Relative agreement of [`Model::rhs_component`] with [`Model::rhs`] on a
/// sliding surface's rates (both sides), where the engine checks them: the
/// same arithmetic gives equal numbers; a different summation order of the
/// row's terms differs by a few ulp of the largest term, far below this
/// (and a row that reads the wrong components, far above).
const COMPONENT_AGREE: f64 = 1e-9;

/// Relative step of the central differences for guard rates (≈ ε^(1/3),
/// which balances truncation O(δ²) against rounding O(ε/δ)).
const FD_REL: f64 = 6e-6;

/// Ratio of successive half-widths in [`Switched::difference_rate`]'s climb
/// (rounding error falls by 8 per rung, truncation error grows by 64).
const LADDER: f64 = 8.0;

/// Relative agreement of two successive differences at which the climb
/// stops early (the rounding error is then below it).
const LADDER_AGREE: f64 = 1e-11;

/// The fewest coupled sliding surfaces for which the sparse coupled field
/// ([`Switched::sparse_sliding`]) is tried. Below it the dense path is
/// cheaper: it costs `k` more whole evaluations (at most 2) and a `k × k`
/// solve, where the sparse path probes every one of the `n` rows and
/// evaluates again each row that reads a surface (on the ideal lesson, one
/// stuck surface: 1.7 % of the run's instructions more than the dense path).
const SPARSE_MIN_SURFACES: usize = 3;

impl<M: Model> Switched<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    pub(crate) fn new(model: M, declared: &Guards, semantics: Semantics) -> Self {
        let dim = model.dim();
        let z = || State::<M::N>::zeros_generic(dim, U1);
        let m = declared.len();
        let sets = declared.sets();
        Switched {
            model,
            guards: Rc::from(declared.as_slice()),
            sets: sets.clone(),
            semantics,
            evals: Cell::new(0),
            guard_calls: Cell::new(0),
            scratch: RefCell::new(Scratch {
                mode: Mode::of_sets(sets.clone()),
                base: z(),
                sides: Vec::new(),
                tmp: z(),
                sliding: Vec::with_capacity(m),
                r0: Vec::new(),
                mat: Vec::new(),
                alpha: Vec::new(),
                last_t: f64::NAN,
                last_x: z(),
                last_lambda: Vec::new(),
                last_attract: Vec::new(),
                covered: vec![false; dim.value()],
                prepared: Mode::of_sets(sets.clone()),
                prepared_valid: false,
                independent: true,
                all_affine: true,
                slot: vec![u32::MAX; m],
                row_start: Vec::new(),
                entries: Vec::new(),
                band: Vec::new(),
            }),
            grad: RefCell::new(z()),
            time_scale: Cell::new(1.0),
            misuse: Cell::new(None),
            bad_gradient: Cell::new(None),
            false_independence: Cell::new(None),
            memory_slots: Cell::new(0),
            local_mode: RefCell::new(Mode::of_sets(sets)),
            component_evals: Cell::new(0),
            surface_norms: declared
                .as_slice()
                .iter()
                .map(|g| {
                    g.gradient.as_ref().map_or((f64::NAN, f64::NAN), |grad| {
                        let scale = grad.iter().fold(0.0_f64, |m, &(_, w)| m.max(w.abs()));
                        let norm2: f64 = grad.iter().map(|&(_, w)| (w / scale) * (w / scale)).sum();
                        (scale, norm2)
                    })
                })
                .collect(),
        }
    }

    /// Components of the field computed alone so far.
    pub(crate) fn component_evals(&self) -> usize {
        self.component_evals.get()
    }

    /// Prepare the local sliding evaluations of [`Switched::local_sliding`]
    /// in `mode` (O(guards), once per step): true when every sliding
    /// surface takes the independent (diagonal) path of the exact
    /// semantics, the only one whose multipliers are local.
    pub(crate) fn prepare_local(&self, mode: &Mode) -> bool {
        if self.semantics != Semantics::Exact {
            return false;
        }
        let mut lm = self.local_mode.borrow_mut();
        lm.copy_from(mode);
        for i in 0..mode.len() {
            if mode.is_sliding_at(i) {
                if !self.is_diagonal(i) {
                    return false;
                }
                lm.set_sgn(i, -1.0);
            }
        }
        true
    }

    /// The rates `(r−, r+)` of independent affine sliding surface `j` on
    /// its two sides at `(t, x(·))`, from the rows of its gradient alone
    /// ([`Model::rhs_component`], in the mode [`Switched::prepare_local`]
    /// made): what [`Switched::sliding_field`]'s independent path computes
    /// from two evaluations of the whole field (the rows of an independent
    /// surface's components move with its own side only). `None` where the
    /// model gives no component.
    pub(crate) fn local_rates(&self, j: usize, t: f64, x: &dyn Fn(usize) -> f64) -> Option<(f64, f64)> {
        let grad = self.guards[j].gradient.as_ref()?;
        let mut lm = self.local_mode.borrow_mut();
        let mut r = [0.0; 2];
        let mut given = true;
        for (side, sgn) in [(0, -1.0), (1, 1.0)] {
            lm.set_sgn(j, sgn);
            // as `rate`: Σ c·f_c in gradient order (from −0, as `sum`)
            let mut acc = -0.0;
            for &(c, w) in grad {
                let v = self.model.rhs_component(t, x, &lm, c);
                self.collect_misuse(&lm);
                match v {
                    Some(v) => {
                        self.component_evals.set(self.component_evals.get() + 1);
                        acc += w * v;
                    }
                    None => given = false,
                }
            }
            if !given {
                break;
            }
            r[side] = acc;
        }
        lm.set_sgn(j, -1.0);
        given.then_some((r[0], r[1]))
    }

    /// The multiplier and attractivity `(λ, A)` of independent affine
    /// sliding surface `j` at `(t, x(·))` from [`Switched::local_rates`]
    /// (the independent path's formulas); `None` where the model gives no
    /// component, or the rates are not finite or equal on both sides (the
    /// caller then evaluates the whole sliding field, which decides those
    /// cases).
    pub(crate) fn local_sliding(&self, j: usize, t: f64, x: &dyn Fn(usize) -> f64) -> Option<(f64, f64)> {
        let (r0, r1) = self.local_rates(j, t, x)?;
        let d = r1 - r0;
        if !d.is_finite() || !r0.is_finite() || d == 0.0 {
            return None;
        }
        let alpha = -r0 / d;
        Some((2.0 * alpha - 1.0, -d))
    }

    /// Does the local evaluation of surface `j` at `(t, x(·))` agree with
    /// `(λ, A)` of the whole sliding field there (to [`COMPONENT_AGREE`] of
    /// its rates)? True where the model gives no component (nothing to
    /// check: the whole field is used).
    pub(crate) fn local_agrees(
        &self,
        j: usize,
        t: f64,
        x: &dyn Fn(usize) -> f64,
        (lambda, attract): (f64, f64),
    ) -> bool {
        let Some((l0, l1)) = self.local_rates(j, t, x) else { return true };
        // the whole field's rates from its λ = 2α − 1 and A = −(r+ − r−)
        let f0 = 0.5 * (lambda + 1.0) * attract;
        let f1 = f0 - attract;
        let scale = f0.abs().max(f1.abs()).max(l0.abs()).max(l1.abs());
        (l0 - f0).abs() <= COMPONENT_AGREE * scale && (l1 - f1).abs() <= COMPONENT_AGREE * scale
    }

    /// Set the time scale for difference quotients (the step size).
    pub(crate) fn set_time_scale(&self, h: f64) {
        if h > 0.0 && h.is_finite() {
            self.time_scale.set(h);
        }
    }

    /// The first misuse of the mode by the model, if any.
    pub(crate) fn take_misuse(&self) -> Option<Misuse> {
        self.misuse.take()
    }

    /// Put back a misuse taken with [`Switched::take_misuse`] (unless a
    /// newer one is recorded).
    pub(crate) fn keep_misuse(&self, m: Option<Misuse>) {
        if let Some(m) = m {
            if self.misuse.get().is_none() {
                self.misuse.set(Some(m));
            }
        }
    }

    /// The first non-finite gradient the model returned (guard index, the
    /// time it was computed at), if any (and reset).
    pub(crate) fn take_bad_gradient(&self) -> Option<(usize, f64)> {
        self.bad_gradient.take()
    }

    /// The first contradiction of an `independent()` declaration seen by
    /// the sliding field (guard index, time), if any (and reset).
    pub(crate) fn take_false_independence(&self) -> Option<(usize, f64)> {
        self.false_independence.take()
    }

    /// The declaration id of each of the run's guards.
    /// The declared guards (shared with the engine).
    pub(crate) fn guard_list(&self) -> Rc<[Guard]> {
        Rc::clone(&self.guards)
    }

    pub(crate) fn sets(&self) -> std::sync::Arc<[u32]> {
        self.sets.clone()
    }

    /// The handle of guard `i` (what the model's `guard()` receives).
    #[inline]
    /// The handle of guard `i` of this run's declaration.
    pub(crate) fn id(&self, i: usize) -> GuardId {
        GuardId::new(i, self.sets[i])
    }

    /// Model evaluations so far.
    pub(crate) fn model_evals(&self) -> usize {
        self.evals.get()
    }

    /// Guard evaluations so far (every call of the model's guard, and every
    /// gradient it gave).
    pub(crate) fn guard_calls(&self) -> usize {
        self.guard_calls.get()
    }

    /// One counted model evaluation in the given mode.
    #[inline]
    pub(crate) fn eval_model(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        self.evals.set(self.evals.get() + 1);
        self.model.rhs(t, x, mode, dx);
        self.collect_misuse(mode);
    }

    /// Move a misuse the model made while reading `mode` (in `rhs`, `guard`
    /// or `guard_gradient`) into the run's record, so that it is reported
    /// at the time it happened.
    #[inline]
    fn collect_misuse(&self, mode: &Mode) {
        self.keep_misuse(mode.take_misuse());
    }

    /// The model's guard `i`, with its misuse of the mode collected.
    #[inline]
    fn call_guard(&self, i: usize, t: f64, x: &State<M::N>, mode: &Mode) -> f64 {
        self.guard_calls.set(self.guard_calls.get() + 1);
        let v = self.model.guard(self.id(i), t, x, mode);
        self.collect_misuse(mode);
        v
    }

    /// The model's discrete memory at the start of a run (its length kept
    /// for error messages).
    pub(crate) fn initial_memory(&self, t0: f64, x0: &State<M::N>) -> Vec<i64> {
        let m = self.model.initial_memory(t0, x0);
        self.memory_slots.set(m.len());
        m
    }

    /// The number of discrete memory slots the model declared.
    pub(crate) fn memory_slots(&self) -> usize {
        self.memory_slots.get()
    }

    /// The model's reset map of reset guard `i` (its misuse of the mode
    /// collected).
    pub(crate) fn reset(&self, i: usize, t: f64, x: &mut State<M::N>, memory: &mut [i64], mode: &Mode) {
        self.model.reset(self.id(i), t, x, memory, mode);
        self.collect_misuse(mode);
    }

    /// The field without the contact forces (the sliding field where
    /// surfaces slide): what the contact multipliers are computed from.
    pub(crate) fn free_field(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        if self.semantics == Semantics::Exact && mode.any_sliding() {
            let _ = self.sliding_field(t, x, mode, dx);
        } else if self.semantics == Semantics::Exact {
            self.eval_model(t, x, mode, dx);
        } else {
            self.rhs_regularized(t, x, mode, dx);
        }
    }

    /// The multiplier `λ` of each closed contact of `mode` (in guard
    /// order) at `(t, x)` from one evaluation of the free field, into `out`;
    /// `f` receives that field.
    pub(crate) fn contact_multipliers(
        &self,
        t: f64,
        x: &State<M::N>,
        mode: &Mode,
        f: &mut State<M::N>,
        out: &mut Vec<f64>,
    ) {
        self.free_field(t, x, mode, f);
        out.clear();
        for (i, g) in self.guards.iter().enumerate() {
            if mode.in_contact_at(i) {
                if let Some(c) = &g.contact {
                    out.push(c.multiplier(f.as_slice()));
                }
            }
        }
    }

    /// Add the force of every closed contact to the free field `dx`.
    fn apply_contacts(&self, mode: &Mode, dx: &mut State<M::N>) {
        for (i, g) in self.guards.iter().enumerate() {
            if mode.in_contact_at(i) {
                if let Some(c) = &g.contact {
                    let lambda = c.multiplier(dx.as_slice());
                    c.apply(lambda, dx.as_mut_slice());
                }
            }
        }
    }

    /// The declared name of guard `i`.
    pub(crate) fn guard_name(&self, i: usize) -> &str {
        &self.guards[i].name
    }

    /// Guard `i` at `(t, x)`.
    #[inline]
    pub(crate) fn guard(&self, i: usize, t: f64, x: &State<M::N>, mode: &Mode) -> f64 {
        self.call_guard(i, t, x, mode)
    }

    /// Rate of change of guard `i` along the field `f` at `(t, x)`:
    /// `∇h·f` exactly for affine guards, `∂h/∂t + ∇h·f` from the model's
    /// [`Model::guard_gradient`] where it gives one, else central
    /// differences along `(1, f)` in `(t, x)` whose half-width fits the
    /// components the guard reads ([`Switched::difference_rate`]), at the
    /// time offsets actually representable: the rate depends neither on
    /// where time starts nor on the size of components the guard never reads.
    pub(crate) fn rate(
        &self,
        i: usize,
        t: f64,
        x: &State<M::N>,
        f: &State<M::N>,
        mode: &Mode,
        tmp: &mut State<M::N>,
    ) -> f64 {
        if let Some(g) = &self.guards[i].gradient {
            return g.iter().map(|&(j, c)| c * f[j]).sum();
        }
        if let Ok(mut grad) = self.grad.try_borrow_mut() {
            // zeroed before every call: a model that writes only the
            // nonzero entries must not inherit another guard's gradient
            grad.fill(0.0);
            let rate = self.model.guard_gradient(self.id(i), t, x, mode, &mut grad);
            self.collect_misuse(mode);
            if let Some(dt) = rate {
                self.guard_calls.set(self.guard_calls.get() + 1);
                if !dt.is_finite() || grad.iter().any(|v| !v.is_finite()) {
                    // reported as the gradient's fault at the time it was
                    // computed (never read as a guard value or a graze)
                    if self.bad_gradient.get().is_none() {
                        self.bad_gradient.set(Some((i, t)));
                    }
                    return f64::NAN;
                }
                return dt + grad.dot(f);
            }
        }
        self.difference_rate(i, t, x, f, mode, tmp)
    }

    /// The central difference of guard `i` along `(1, f)` with half-width
    /// `delta`, at the time offsets that are representable.
    fn central_difference(
        &self,
        i: usize,
        (t, x, f): (f64, &State<M::N>, &State<M::N>),
        delta: f64,
        mode: &Mode,
        tmp: &mut State<M::N>,
    ) -> f64 {
        let (tp, tm) = (t + delta, t - delta);
        let (dp, dm) = (tp - t, t - tm);
        tmp.copy_from(x);
        tmp.axpy(dp, f, 1.0);
        let hp = self.call_guard(i, tp, tmp, mode);
        tmp.copy_from(x);
        tmp.axpy(-dm, f, 1.0);
        let hm = self.call_guard(i, tm, tmp, mode);
        (hp - hm) / (dp + dm)
    }

    /// The rate of guard `i` along `(1, f)` by central differences, with a
    /// half-width that fits the components the guard reads (which the
    /// engine cannot see).
    ///
    /// Two scales bound the choice: `δ_lo` from the *shortest* component
    /// time scale `|x_j|/|f_j|` (or the step size, if longer), which no
    /// component the guard may read varies much on, so its truncation
    /// error is small whatever the guard reads; and `δ_hi` from the whole
    /// state's scale `‖x‖/‖f‖` (the step size, if longer), whose rounding
    /// error is smallest but whose truncation error is unbounded when a
    /// large component the guard never reads sets it (a position of 1e6
    /// beside a velocity guard). When the two are within a factor
    /// [`LADDER`] the difference is taken at `δ_hi`, as always. Otherwise the
    /// half-width climbs from `δ_lo` by [`LADDER`] while successive
    /// differences keep getting closer (rounding error, ∝ 1/δ, still
    /// dominates) and stops where they draw apart (truncation error, ∝ δ²,
    /// takes over: the guard varies on that scale) or agree to
    /// [`LADDER_AGREE`]; it never climbs past `δ_hi`, nor into the
    /// aliased range beyond the guard's own time scale (the truncation
    /// range lies in between and stops the climb first).
    fn difference_rate(
        &self,
        i: usize,
        t: f64,
        x: &State<M::N>,
        f: &State<M::N>,
        mode: &Mode,
        tmp: &mut State<M::N>,
    ) -> f64 {
        let (lo, hi) = self.difference_steps(t, x, f);
        if hi <= LADDER * lo {
            return self.central_difference(i, (t, x, f), hi, mode, tmp);
        }
        let mut delta = lo;
        let mut prev = self.central_difference(i, (t, x, f), delta, mode, tmp);
        let first = prev;
        let mut gap_prev = f64::INFINITY;
        let mut level = 0;
        loop {
            delta = (delta * LADDER).min(hi);
            level += 1;
            let next = self.central_difference(i, (t, x, f), delta, mode, tmp);
            let gap = (next - prev).abs();
            if !gap.is_finite() {
                // a guard not finite this far out: the last finite rung (or,
                // if the first was not finite, that value for the caller to
                // report)
                return prev;
            }
            if gap > gap_prev {
                // the truncation range: the previous difference is the best
                // (at the second level, if the gap grew like δ² already from
                // the first, truncation dominated from the start)
                return if level == 2 && gap > LADDER * gap_prev { first } else { prev };
            }
            if gap <= LADDER_AGREE * next.abs() || delta >= hi {
                return next;
            }
            gap_prev = gap;
            prev = next;
        }
    }

    /// The half-widths `(δ_lo, δ_hi)` of [`Switched::difference_rate`] at
    /// `(t, x)` along `(1, f)`: `FD_REL` times the shortest component time
    /// scale and times the whole state's, each at least the step size (the
    /// time scale where the state or the field is zero: never |t|), and at
    /// least a few ulp of t, so that t ± δ moves.
    fn difference_steps(&self, t: f64, x: &State<M::N>, f: &State<M::N>) -> (f64, f64) {
        let h = self.time_scale.get();
        let (xs, fs) = (x.amax(), f.amax());
        let whole = if xs > 0.0 && fs > 0.0 { (xs / fs).max(h) } else { h };
        let shortest = x
            .iter()
            .zip(f.iter())
            .filter(|(_, fj)| **fj != 0.0)
            .map(|(xj, fj)| (xj / fj).abs())
            .fold(f64::INFINITY, f64::min)
            .max(h)
            .min(whole);
        let floor = 4.0 * f64::EPSILON * t.abs();
        ((FD_REL * shortest).max(floor), (FD_REL * whole).max(floor))
    }

    /// Guard `i` a small step ahead of `(t, x)` along `(1, f)` (the short
    /// half-width of [`Switched::difference_rate`]): where the motion goes
    /// next, for a guard that is exactly zero at `t` (a central difference
    /// would straddle `t` and read a corner or a touch as a crossing).
    pub(crate) fn guard_ahead(
        &self,
        i: usize,
        t: f64,
        x: &State<M::N>,
        f: &State<M::N>,
        mode: &Mode,
        tmp: &mut State<M::N>,
    ) -> f64 {
        // the short step: where the motion goes next on the scale of every
        // component, so a large component the guard never reads cannot
        // stretch it past the guard's own changes
        let tp = t + self.difference_steps(t, x, f).0;
        tmp.copy_from(x);
        tmp.axpy(tp - t, f, 1.0);
        self.call_guard(i, tp, tmp, mode)
    }

    /// Refuse a sliding set whose coupled field would not fit in
    /// [`MAX_STORED_VALUES`], before anything of it is allocated or
    /// evaluated: the surfaces `sliding` (guard indices) at `t`. Surfaces
    /// all declared independent with an affine gradient take the diagonal
    /// path (two evaluations, no k×k storage) and always fit.
    pub(crate) fn check_sliding_set(&self, t: f64, sliding: impl Iterator<Item = usize>) -> Result<(), RunError> {
        let (mut k, mut independent) = (0usize, true);
        for j in sliding {
            k += 1;
            independent &= self.is_diagonal(j);
        }
        let values = coupled_values(k, self.model.dim().value());
        if independent || values <= MAX_STORED_VALUES as f64 {
            return Ok(());
        }
        Err(RunError::SlidingSetTooLarge { t, surfaces: k, values, limit: MAX_STORED_VALUES })
    }

    /// [`Switched::check_sliding_set`] on the surfaces sliding in `mode`
    /// (free unless something slides).
    pub(crate) fn check_sliding_mode(&self, t: f64, mode: &Mode) -> Result<(), RunError> {
        if !mode.any_sliding() {
            return Ok(());
        }
        self.check_sliding_set(t, (0..mode.len()).filter(|&i| mode.is_sliding_at(i)))
    }

    /// Does surface `j` take the independent (diagonal) sliding path?
    fn is_diagonal(&self, j: usize) -> bool {
        self.guards[j].independent && self.guards[j].gradient.is_some()
    }

    /// The sliding field at `(t, x)` for the surfaces marked sliding in
    /// `mode` (costs `k + 1` model evaluations, 2 for independent
    /// surfaces) into `dx`; the multipliers `λ` and attractivities (in the
    /// order of the guard indices) are kept for [`Switched::cached_lambda`].
    /// On failure `dx` holds NaN, so that a step through it is rejected.
    ///
    /// A singular multiplier system at an isolated instant (a surface whose
    /// attractivity is exactly zero at a representable time: both side
    /// fields vanish there, say) is decided by the one-sided limit: the
    /// field, multipliers and attractivities just after `t` (at the same
    /// state, `FD_REL` of the step later), so that a surface turning
    /// repelling there meets the [`Repelling`](crate::options::Repelling)
    /// policy and a touch of zero keeps sliding. Singular just after too
    /// (tangent surfaces): [`SlideEval::Singular`].
    pub(crate) fn sliding_field(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) -> SlideEval {
        let e = self.sliding_field_at(t, x, mode, dx);
        if e != SlideEval::Singular {
            return e;
        }
        let after = t + (FD_REL * self.time_scale.get()).max(4.0 * f64::EPSILON * t.abs());
        let e = self.sliding_field_at(after, x, mode, dx);
        // the limit stands for the field at t (the caches say so)
        self.scratch.borrow_mut().last_t = t;
        e
    }

    /// The sliding field at exactly `(t, x)` (see [`Switched::sliding_field`]).
    fn sliding_field_at(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) -> SlideEval {
        let mut s = self.scratch.borrow_mut();
        let s = &mut *s;
        if !(s.prepared_valid && s.prepared.same_as(mode)) {
            if !s.independent {
                for &j in &s.sliding {
                    s.slot[j] = u32::MAX;
                }
            }
            s.sliding.clear();
            s.sliding.extend((0..mode.len()).filter(|&i| mode.is_sliding_at(i)));
            s.independent = s.sliding.iter().all(|&j| self.is_diagonal(j));
            // the sparse coupled path's positions (not needed, so not
            // made, for independent surfaces)
            if !s.independent {
                for (a, &j) in s.sliding.iter().enumerate() {
                    // positions fit: a mode of more than 2^32 guards is not held
                    s.slot[j] = u32::try_from(a).unwrap_or(u32::MAX);
                }
                s.all_affine = s.sliding.iter().all(|&j| self.guards[j].gradient.is_some());
            }
            s.mode.copy_from(mode);
            s.prepared.copy_from(mode);
            s.prepared_valid = true;
        }
        let k = s.sliding.len();
        let independent = s.independent;
        // a coupled set too large to hold is refused before its side fields
        // and matrix are allocated (or the model evaluated k + 1 times)
        let values = coupled_values(k, x.len());
        if !independent && values > MAX_STORED_VALUES as f64 {
            s.last_lambda.clear();
            s.last_attract.clear();
            return failed(dx, SlideEval::TooLarge { values });
        }
        // the prepared copy differs from `mode` only on the sliding
        // surfaces, whose sides the evaluations below set
        s.mode.set_semantics(mode.semantics());
        for &j in &s.sliding {
            s.mode.set_sgn(j, -1.0);
        }
        s.r0.resize(k, 0.0);
        s.last_lambda.clear();
        s.last_attract.clear();
        s.last_t = t;
        s.last_x.copy_from(x);

        self.eval_model(t, x, &s.mode, &mut s.base);
        if let Some(component) = s.base.iter().position(|v| !v.is_finite()) {
            return failed(dx, SlideEval::NonFinite { component });
        }
        for a in 0..k {
            let j = s.sliding[a];
            // an affine guard's rate inline (what `rate` computes for it)
            s.r0[a] = match &self.guards[j].gradient {
                Some(g) => g.iter().map(|&(c, w)| w * s.base[c]).sum(),
                None => self.rate(j, t, x, &s.base, &s.mode, &mut s.tmp),
            };
        }
        if !independent && s.all_affine && k >= SPARSE_MIN_SURFACES {
            if let Some(e) = self.sparse_sliding(s, t, x, dx) {
                return e;
            }
        }
        // side fields: one for independent surfaces, k otherwise (and the
        // k×k system only then: a 10,000-contact chain must not allocate it)
        let needed = if independent { 1 } else { k };
        while s.sides.len() < needed {
            s.sides.push(s.base.clone());
        }
        if independent { self.independent_sliding(s, t, x, dx) } else { self.coupled_sliding(s, t, x, dx) }
    }

    /// The coupled sliding field from the rows that move, where every
    /// sliding surface is affine and the model gives its field by component
    /// ([`Model::rhs_component`]); `None` where it cannot be used (a row not
    /// given, not finite, or not the whole field's `base` to
    /// [`COMPONENT_AGREE`]): the caller then evaluates the `k` side fields.
    ///
    /// The structure is found on every evaluation, exactly: each row `c`
    /// is evaluated once in the all-`−` mode with the mode's probe on
    /// ([`Mode::probe_start`]), which lists the guards whose `sgn` it read.
    /// A row is a deterministic function of what it read, so flipping one
    /// surface it did not read leaves it unchanged: `D_b[c] = 0`, the same
    /// number the side field `b` of the dense path would give there. Each
    /// listed sliding surface `b` is flipped alone for that row (`k` flips
    /// for a row that read more than the probe lists, or the whole mode).
    /// The multiplier matrix `M[a][b] = Σ_{(c, w) ∈ ∇h_a} w·D_b[c]` is then
    /// sparse with the structure of the coupling; it is solved in band
    /// storage ([`band_solve`], Gaussian elimination with partial
    /// pivoting, the same operations as the dense [`solve_in_place`] on the
    /// band: equal results) with its bandwidths measured from the entries,
    /// or densely where the band is the whole matrix.
    ///
    /// Cost: one whole evaluation (`base`, made by the caller), `n` probed
    /// rows, one row per (row, surface read) pair, the matrix and the
    /// field in O(entries), the solve in O(k·p·(p + q)) for lower and upper
    /// bandwidths p, q: O(n + k) for a chain (p = q = 1, or 0 when each
    /// surface moves only its own rows), against `k + 1` whole evaluations
    /// and O(k³) densely.
    fn sparse_sliding(
        &self,
        s: &mut Scratch<M::N>,
        t: f64,
        x: &State<M::N>,
        dx: &mut State<M::N>,
    ) -> Option<SlideEval> {
        let k = s.sliding.len();
        let n = x.len();
        match self.probe_rows(s, t, x) {
            Rows::Given => {}
            Rows::NotUsable => return None,
            Rows::NonFinite(component) => return Some(failed(dx, SlideEval::NonFinite { component })),
        }
        s.row_start.push(u32::try_from(s.entries.len()).ok()?);
        // the bandwidths of M from the entries (surface a's rate reads
        // the rows of its gradient)
        let (mut p, mut q) = (0usize, 0usize);
        for a in 0..k {
            let grad = self.guards[s.sliding[a]].gradient.as_deref().unwrap_or(&[]);
            for &(c, _) in grad {
                for &(b, _) in &s.entries[s.row_start[c] as usize..s.row_start[c + 1] as usize] {
                    let b = b as usize;
                    p = p.max(a.saturating_sub(b));
                    q = q.max(b.saturating_sub(a));
                }
            }
        }
        let width = 2 * p + q + 1;
        let banded = width < k;
        let (stride, offset) = if banded { (width, p) } else { (k, 0) };
        // element (a, b) of M in the chosen storage: row a, column b
        let at = |a: usize, b: usize| if banded { a * stride + (b + offset - a) } else { a * k + b };
        let store = &mut if banded { std::mem::take(&mut s.band) } else { std::mem::take(&mut s.mat) };
        store.clear();
        store.resize(k * stride, 0.0);
        s.alpha.resize(k, 0.0);
        for a in 0..k {
            let grad = self.guards[s.sliding[a]].gradient.as_deref().unwrap_or(&[]);
            for &(c, w) in grad {
                for &(b, d) in &s.entries[s.row_start[c] as usize..s.row_start[c + 1] as usize] {
                    store[at(a, b as usize)] += w * d;
                }
            }
        }
        if store.iter().chain(&s.r0).any(|v| !v.is_finite()) {
            s.put_back(banded, std::mem::take(store));
            return Some(failed(dx, SlideEval::NonFinite { component: 0 }));
        }
        s.last_attract.extend((0..k).map(|a| -store[at(a, a)]));
        for a in 0..k {
            s.alpha[a] = -s.r0[a];
        }
        let mut ok =
            if banded { band_solve(k, p, q, store, &mut s.alpha) } else { solve_in_place(k, store, &mut s.alpha) };
        s.put_back(banded, std::mem::take(store));
        if !ok && s.r0[..k].iter().all(|&r| r == 0.0) && s.entries.iter().all(|&(_, d)| d == 0.0) {
            // as the dense path: every side the same and tangent to every
            // surface, the field is determined (the midpoint reported)
            s.alpha[..k].fill(0.5);
            ok = true;
        }
        dx.copy_from(&s.base);
        for c in 0..n {
            for &(b, d) in &s.entries[s.row_start[c] as usize..s.row_start[c + 1] as usize] {
                dx[c] += s.alpha[b as usize] * d;
            }
        }
        s.last_lambda.extend(s.alpha[..k].iter().map(|a| 2.0 * a - 1.0));
        if !ok {
            return Some(failed(dx, SlideEval::Singular));
        }
        self.keep_on_surfaces(&s.sliding, dx);
        Some(SlideEval::Ok)
    }

    /// The rows of [`Switched::sparse_sliding`]: each row of the field
    /// probed in the all-`−` mode `s.mode`, checked against `s.base`, and
    /// evaluated again with each sliding surface it read on its `+` side,
    /// into `s.row_start` / `s.entries`.
    fn probe_rows(&self, s: &mut Scratch<M::N>, t: f64, x: &State<M::N>) -> Rows {
        let k = s.sliding.len();
        let n = x.len();
        let xa = |c: usize| x[c];
        s.row_start.clear();
        s.entries.clear();
        let mut evals = 0usize;
        let mut all = true;
        let mut nonfinite = None;
        'rows: for c in 0..n {
            s.row_start.push(u32::try_from(s.entries.len()).unwrap_or(u32::MAX));
            s.mode.probe_start();
            let v = self.model.rhs_component(t, &xa, &s.mode, c);
            let reads = s.mode.probe_take();
            let Some(v) = v else {
                all = false;
                break;
            };
            evals += 1;
            let b0 = s.base[c];
            if !v.is_finite() || (v - b0).abs() > COMPONENT_AGREE * v.abs().max(b0.abs()) {
                all = false;
                break;
            }
            // the sliding surfaces the row read (positions in `sliding`), or
            // every one
            let count = reads.unwrap_or(k);
            for r in 0..count {
                let a = match reads {
                    Some(_) => s.slot.get(s.mode.probe_read(r)).copied().unwrap_or(u32::MAX),
                    None => u32::try_from(r).unwrap_or(u32::MAX),
                };
                if a == u32::MAX {
                    continue;
                }
                let j = s.sliding[a as usize];
                s.mode.set_sgn(j, 1.0);
                let vp = self.model.rhs_component(t, &xa, &s.mode, c);
                s.mode.set_sgn(j, -1.0);
                let Some(vp) = vp else {
                    all = false;
                    break 'rows;
                };
                evals += 1;
                if !vp.is_finite() {
                    nonfinite = Some(c);
                    break 'rows;
                }
                s.entries.push((a, vp - v));
            }
        }
        // (the mode keeps its first misuse: one collection for all rows)
        self.collect_misuse(&s.mode);
        self.component_evals.set(self.component_evals.get() + evals);
        match (nonfinite, all) {
            (Some(c), _) => Rows::NonFinite(c),
            (None, true) => Rows::Given,
            (None, false) => Rows::NotUsable,
        }
    }

    /// The sliding field of independent surfaces: all multipliers at +1 at
    /// once (each only moves its own components, so one evaluation gives
    /// every diagonal rate).
    fn independent_sliding(&self, s: &mut Scratch<M::N>, t: f64, x: &State<M::N>, dx: &mut State<M::N>) -> SlideEval {
        let k = s.sliding.len();
        for &j in &s.sliding {
            s.mode.set_sgn(j, 1.0);
        }
        self.eval_model(t, x, &s.mode, &mut s.sides[0]);
        if let Some(component) = s.sides[0].iter().position(|v| !v.is_finite()) {
            return failed(dx, SlideEval::NonFinite { component });
        }
        self.check_independence(s, t);
        dx.copy_from(&s.base);
        let mut singular = false;
        for a in 0..k {
            let j = s.sliding[a];
            // (a diagonal surface is affine: its rate is the gradient's
            // dot product, as `rate` computes it)
            let r1 = match &self.guards[j].gradient {
                Some(g) => g.iter().map(|&(c, w)| w * s.sides[0][c]).sum(),
                None => self.rate(j, t, x, &s.sides[0], &s.mode, &mut s.tmp),
            };
            let d = r1 - s.r0[a];
            if !d.is_finite() || !s.r0[a].is_finite() {
                return failed(dx, SlideEval::NonFinite { component: 0 });
            }
            // both sides the same on this surface's components: any
            // multiplier gives that field (the midpoint is reported)
            let same = d == 0.0
                && s.r0[a] == 0.0
                && self.guards[j].gradient.as_ref().is_some_and(|g| g.iter().all(|&(c, _)| s.sides[0][c] == s.base[c]));
            singular |= d == 0.0 && !same;
            let alpha = if same { 0.5 } else { -s.r0[a] / d };
            if let Some(grad) = &self.guards[j].gradient {
                for &(c, _) in grad {
                    dx[c] = s.base[c] + alpha * (s.sides[0][c] - s.base[c]);
                }
            }
            s.last_lambda.push(2.0 * alpha - 1.0);
            s.last_attract.push(-d);
        }
        if singular {
            return failed(dx, SlideEval::Singular);
        }
        self.keep_on_surfaces(&s.sliding, dx);
        SlideEval::Ok
    }

    /// The independent sliding field's own check, free with its two
    /// evaluations (all sides `−`, all `+`): a component outside every
    /// sliding gradient must not move with the sides. The field would take
    /// it from the `−` side, silently wrong (issue 15 §6: a coupling that
    /// appears only in part of the state space passes the checks at t0 and
    /// where the sliding began). A coupling into another sliding surface's
    /// components is left to those checks.
    fn check_independence(&self, s: &mut Scratch<M::N>, t: f64) {
        if self.false_independence.get().is_some() {
            return;
        }
        let grads = || s.sliding.iter().filter_map(|&j| self.guards[j].gradient.as_deref());
        for grad in grads() {
            for &(c, _) in grad {
                s.covered[c] = true;
            }
        }
        let (minus, plus) = (&s.base, &s.sides[0]);
        let moved = (0..minus.len()).any(|c| !s.covered[c] && minus[c] != plus[c]);
        for grad in grads() {
            for &(c, _) in grad {
                s.covered[c] = false;
            }
        }
        if moved {
            self.false_independence.set(Some((s.sliding[0], t)));
        }
    }

    /// The sliding field of coupled surfaces: one side field per surface,
    /// the k×k multiplier system.
    fn coupled_sliding(&self, s: &mut Scratch<M::N>, t: f64, x: &State<M::N>, dx: &mut State<M::N>) -> SlideEval {
        let k = s.sliding.len();
        s.mat.resize(k * k, 0.0);
        s.alpha.resize(k, 0.0);
        for b in 0..k {
            let j = s.sliding[b];
            s.mode.set_sgn(j, 1.0);
            self.eval_model(t, x, &s.mode, &mut s.sides[b]);
            s.mode.set_sgn(j, -1.0);
            if let Some(component) = s.sides[b].iter().position(|v| !v.is_finite()) {
                return failed(dx, SlideEval::NonFinite { component });
            }
            for a in 0..k {
                let r = self.rate(s.sliding[a], t, x, &s.sides[b], &s.mode, &mut s.tmp);
                // ∂ḣ_a/∂μ_b with λ_b = −1 + μ_b: the two evaluations are 2 apart in λ.
                s.mat[a * k + b] = r - s.r0[a];
            }
        }
        if s.mat.iter().chain(&s.r0).any(|v| !v.is_finite()) {
            return failed(dx, SlideEval::NonFinite { component: 0 });
        }
        s.last_attract.extend((0..k).map(|a| -s.mat[a * k + a]));
        // mat·α = −r0 with α_b = μ_b/2 the convex weight of side + of surface b.
        for a in 0..k {
            s.alpha[a] = -s.r0[a];
        }
        let mut ok = solve_in_place(k, &mut s.mat, &mut s.alpha);
        if !ok && s.r0[..k].iter().all(|&r| r == 0.0) && s.sides[..k].iter().all(|side| side == &s.base) {
            // every side field the same and tangent to every surface (both
            // vanish, say): the multipliers are undetermined but the field
            // is not, any convex combination is that field; report the
            // midpoint (λ = 0)
            s.alpha[..k].fill(0.5);
            ok = true;
        }
        dx.copy_from(&s.base);
        for b in 0..k {
            let alpha = s.alpha[b];
            let (base, side) = (&s.base, &s.sides[b]);
            for (d, (fb, fs)) in dx.iter_mut().zip(base.iter().zip(side.iter())) {
                *d += alpha * (fs - fb);
            }
        }
        s.last_lambda.extend(s.alpha[..k].iter().map(|a| 2.0 * a - 1.0));
        if !ok {
            return failed(dx, SlideEval::Singular);
        }
        self.keep_on_surfaces(&s.sliding, dx);
        SlideEval::Ok
    }

    /// Remove the rounding left by the multiplier solve from the sliding
    /// field's normal part on each affine sliding surface (`(a/b)·b ≠ a` in
    /// floating point): the state then stays on the surface to rounding,
    /// over any length of stick, instead of creeping by ε per step.
    fn keep_on_surfaces(&self, sliding: &[usize], dx: &mut State<M::N>) {
        for &j in sliding {
            if let Some(grad) = &self.guards[j].gradient {
                // in units of the largest coefficient: 1e-300 squared is 0
                // (both fixed by the declaration: computed once, in `new`)
                let (scale, norm2) = self.surface_norms[j];
                let normal: f64 = grad.iter().map(|&(c, w)| (w / scale) * dx[c]).sum();
                if norm2 > 0.0 && normal.is_finite() {
                    for &(c, w) in grad {
                        dx[c] -= normal * (w / scale) / norm2;
                    }
                }
            }
        }
    }

    /// The multipliers of the last sliding evaluation if it was made at
    /// exactly `(t, x)` (the integrator's last stage of an accepted step is
    /// at the step end, so this is usually free).
    pub(crate) fn cached_lambda(&self, t: f64, x: &State<M::N>, out: &mut Vec<f64>) -> bool {
        let s = self.scratch.borrow();
        if s.last_t == t && s.last_x == *x && s.last_lambda.len() == s.sliding.len() {
            out.clone_from(&s.last_lambda);
            true
        } else {
            false
        }
    }

    /// `[λ.., A..]` of the last sliding evaluation if it was made at
    /// exactly `(t, x)` and succeeded.
    pub(crate) fn cached_sliding(&self, t: f64, x: &State<M::N>, out: &mut Vec<f64>) -> bool {
        let s = self.scratch.borrow();
        let k = s.sliding.len();
        let ok = s.last_t == t
            && s.last_x == *x
            && s.last_lambda.len() == k
            && s.last_attract.len() == k
            && s.last_lambda.iter().chain(&s.last_attract).all(|v| v.is_finite());
        if ok {
            out.clear();
            out.extend_from_slice(&s.last_lambda);
            out.extend_from_slice(&s.last_attract);
        }
        ok
    }

    /// Multipliers and attractivities of the last sliding evaluation
    /// (wherever it was made), appended as `[λ_0.., A_0..]`.
    pub(crate) fn last_sliding(&self, out: &mut Vec<f64>) {
        let s = self.scratch.borrow();
        out.clear();
        out.extend_from_slice(&s.last_lambda);
        out.extend_from_slice(&s.last_attract);
    }
}

impl<M: Model> Switched<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    /// The RHS on a sliding surface or a closed contact, or under the
    /// tanh and naive semantics.
    #[inline(never)]
    fn rhs_switched(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        self.free_field(t, x, mode, dx);
        if mode.any_contact() {
            self.apply_contacts(mode, dx);
        }
    }

    /// The RHS under the tanh and naive semantics (switching surfaces and
    /// kinks evaluated live).
    fn rhs_regularized(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        match self.semantics {
            Semantics::Exact => self.eval_model(t, x, mode, dx),
            Semantics::Naive | Semantics::Tanh(_) => {
                let mut s = self.scratch.borrow_mut();
                s.mode.copy_from(mode);
                // `mode` no longer holds the sliding field's preparation
                s.prepared_valid = false;
                for (i, g) in self.guards.iter().enumerate() {
                    let h = || self.call_guard(i, t, x, mode);
                    let v = match (g.kind, self.semantics) {
                        (GuardKind::Switching, Semantics::Tanh(eps)) => (h() / eps).tanh(),
                        (GuardKind::Switching, _) => {
                            let h = h();
                            if h > 0.0 {
                                1.0
                            } else if h < 0.0 {
                                -1.0
                            } else {
                                0.0
                            }
                        }
                        (GuardKind::Kink, _) => {
                            if h() < 0.0 {
                                -1.0
                            } else {
                                1.0
                            }
                        }
                        (GuardKind::Terminal | GuardKind::Observer | GuardKind::Reset, _) => mode.sgn_at(i),
                    };
                    s.mode.set_sgn(i, v);
                }
                self.eval_model(t, x, &s.mode, dx);
            }
        }
    }
}

/// A failed sliding evaluation: `dx` holds NaN, so that a step through it
/// is rejected.
fn failed<N: Dim>(dx: &mut State<N>, e: SlideEval) -> SlideEval
where
    DefaultAllocator: Allocator<N>,
{
    dx.fill(f64::NAN);
    e
}

/// The relative size of a pivot below which the multiplier system counts as
/// singular: `|pivot| ≤ SINGULAR_PIVOT · max |M_ab|` (the largest entry of
/// the assembled matrix, before elimination; one number for the dense and
/// the band solve, so that the two decide alike).
const SINGULAR_PIVOT: f64 = 1e-14;

/// Gaussian elimination with partial pivoting on a small dense system
/// (`a` row-major k×k, `b` overwritten with the solution). False if singular.
fn solve_in_place(k: usize, a: &mut [f64], b: &mut [f64]) -> bool {
    let scale = a.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for col in 0..k {
        let piv = (col..k).max_by(|&i, &j| a[i * k + col].abs().total_cmp(&a[j * k + col].abs())).unwrap_or(col);
        if a[piv * k + col].abs() <= SINGULAR_PIVOT * scale || a[piv * k + col].is_nan() {
            return false;
        }
        if piv != col {
            for c in 0..k {
                a.swap(piv * k + c, col * k + c);
            }
            b.swap(piv, col);
        }
        for r in col + 1..k {
            let f = a[r * k + col] / a[col * k + col];
            for c in col..k {
                a[r * k + c] -= f * a[col * k + c];
            }
            b[r] -= f * b[col];
        }
    }
    for r in (0..k).rev() {
        let mut v = b[r];
        for c in r + 1..k {
            v -= a[r * k + c] * b[c];
        }
        b[r] = v / a[r * k + r];
    }
    true
}

/// [`solve_in_place`] on a band matrix: lower bandwidth `p`, upper `q`,
/// row `r` of `a` holding columns `r − p ..= r + p + q` (stride `2p + q + 1`,
/// element `(r, c)` at `r·stride + c + p − r`; the `p` extra columns above
/// hold the fill-in of the row exchanges, as LAPACK's `gbtrf`). The same
/// operations in the same order as the dense elimination restricted to
/// where they can change a number: a row below `col + p` has a zero in
/// column `col` (its multiplier is ±0, its update the identity), and row
/// `col`'s entries beyond `col + p + q` are zero (those updates subtract
/// ±0); the pivot is the last of the largest, as `max_by` picks among the
/// dense candidates (the zeros below the band tie only with a zero pivot,
/// singular either way); the singularity threshold is the same
/// ([`SINGULAR_PIVOT`] of the largest entry). So the solution equals the
/// dense one (to the sign of a zero). O(k·p·(p + q)) operations.
fn band_solve(k: usize, p: usize, q: usize, a: &mut [f64], b: &mut [f64]) -> bool {
    if p == 0 && q == 0 {
        // diagonal: the same test and division per row as the general code
        let scale = a.iter().map(|v| v.abs()).fold(0.0, f64::max);
        if a[..k].iter().any(|d| d.abs() <= SINGULAR_PIVOT * scale || d.is_nan()) {
            return false;
        }
        for (v, d) in b[..k].iter_mut().zip(&a[..k]) {
            *v /= d;
        }
        return true;
    }
    let stride = 2 * p + q + 1;
    let at = |r: usize, c: usize| r * stride + c + p - r;
    let scale = a.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for col in 0..k {
        let last = (col + p).min(k - 1);
        let piv = (col..=last).max_by(|&i, &j| a[at(i, col)].abs().total_cmp(&a[at(j, col)].abs())).unwrap_or(col);
        if a[at(piv, col)].abs() <= SINGULAR_PIVOT * scale || a[at(piv, col)].is_nan() {
            return false;
        }
        let right = (col + p + q).min(k - 1);
        if piv != col {
            for c in col..=right {
                a.swap(at(piv, c), at(col, c));
            }
            b.swap(piv, col);
        }
        for r in col + 1..=last {
            let f = a[at(r, col)] / a[at(col, col)];
            for c in col..=right {
                a[at(r, c)] -= f * a[at(col, c)];
            }
            b[r] -= f * b[col];
        }
    }
    for r in (0..k).rev() {
        let mut v = b[r];
        for c in r + 1..=(r + p + q).min(k - 1) {
            v -= a[at(r, c)] * b[c];
        }
        b[r] = v / a[at(r, r)];
    }
    true
}

impl<M: Model> Model for Switched<M>
where
    DefaultAllocator: Allocator<M::N>,
{
    type N = M::N;

    fn dim(&self) -> M::N {
        self.model.dim()
    }

    fn state_names(&self) -> Vec<String> {
        self.model.state_names()
    }

    fn jacobian(&self, t: f64, x: &State<M::N>, mode: &Mode, jac: &mut nalgebra::OMatrix<f64, M::N, M::N>) -> bool
    where
        DefaultAllocator: Allocator<M::N, M::N>,
    {
        // the model's Jacobian is that of its frozen-mode field: valid for an
        // exact run off the sliding surfaces; elsewhere finite differences
        self.semantics == Semantics::Exact && !mode.any_constrained() && self.model.jacobian(t, x, mode, jac)
    }

    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        // the stiff method uses it only where the mode is unconstrained
        self.model.jacobian_bandwidth()
    }

    #[inline]
    fn rhs(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
        // the hot path (exact, nothing sliding, no contact) stays small enough to inline
        if self.semantics == Semantics::Exact && !mode.any_constrained() {
            self.eval_model(t, x, mode, dx);
        } else {
            self.rhs_switched(t, x, mode, dx);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{band_solve, solve_in_place};

    /// A small xorshift (deterministic, no dependency).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// The band solve gives the dense solve's numbers (`==`: equal to the
    /// sign of a zero) and the same singular verdict, on random band
    /// matrices of every small shape, pivoting included (weak diagonals,
    /// exact zeros, a singular row).
    #[test]
    fn band_solve_equals_the_dense_solve() {
        let mut rng = Rng(0x2545_F491_4F6C_DD1D);
        let mut cases = 0;
        for k in 1..=12 {
            for p in 0..k.min(4) {
                for q in 0..k.min(4) {
                    if 2 * p + q + 1 >= k + 3 {
                        continue;
                    }
                    for variant in 0..6 {
                        let stride = 2 * p + q + 1;
                        let mut dense = vec![0.0; k * k];
                        let mut band = vec![0.0; k * stride];
                        for r in 0..k {
                            for c in r.saturating_sub(p)..=(r + q).min(k - 1) {
                                let mut v = rng.next();
                                if variant == 1 && r == c {
                                    v *= 1e-3; // weak diagonal: pivoting
                                }
                                if variant == 2 && (r + c) % 3 == 0 {
                                    v = 0.0;
                                }
                                if variant == 3 && r == k / 2 {
                                    v = 0.0; // a zero row: singular
                                }
                                dense[r * k + c] = v;
                                band[r * stride + c + p - r] = v;
                            }
                        }
                        let rhs: Vec<f64> = (0..k).map(|_| rng.next()).collect();
                        let (mut xd, mut xb) = (rhs.clone(), rhs);
                        let ok_d = solve_in_place(k, &mut dense, &mut xd);
                        let ok_b = band_solve(k, p, q, &mut band, &mut xb);
                        assert_eq!(ok_d, ok_b, "k = {k}, p = {p}, q = {q}, variant {variant}");
                        if ok_d {
                            assert_eq!(xd, xb, "k = {k}, p = {p}, q = {q}, variant {variant}");
                        }
                        cases += 1;
                    }
                }
            }
        }
        assert!(cases > 300, "{cases} cases");
    }
}

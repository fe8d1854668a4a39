//! The model interface: what a user writes.
//!
//! A model is a vector field `x' = f(t, x)` on a nalgebra vector whose
//! dimension type is the model's choice: `Const<N>` (a stack-allocated
//! `SVector`, `Copy`, the fast path) or `Dyn` (sized at run time, e.g. a chain
//! of N blocks read from a config). The integrator never allocates per step
//! for either: it owns a fixed set of work vectors sized once.
//!
//! The right-hand side receives the run's [`Mode`]: the frozen state of the
//! model's switching surfaces. A smooth model ignores it. A nonsmooth model
//! declares its guards once ([`Guards`], each with a [`GuardId`] handle) and
//! writes `mode.sgn(id)` where it would write `sgn(h(t, x))`, so that the
//! same model code runs exact (mode frozen inside each step), regularized or
//! naive: the semantics is a choice of the run, not of the model.

use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, allocator::Allocator};

mod closure;
mod dyn_model;
mod guard;
mod semantics;

pub use closure::{ModelFn, NoGuard, NoJacobian, NoReset};
pub use dyn_model::DynModel;
pub use guard::{Contact, Direction, Guard, GuardId, GuardKind, Guards};
pub use semantics::Semantics;

/// A state vector of dimension `N` (`SVector<f64, K>` for `N = Const<K>`,
/// `DVector<f64>` for `N = Dyn`).
pub type State<N> = OVector<f64, N>;

/// A read of the mode the model should not have made: recorded by the
/// [`Mode`] (no panic inside the solver) and turned into an error by the
/// engine at the time it happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Misuse {
    /// An index (or a handle's index) beyond the model's guards.
    OutOfRange(usize),
    /// A handle of another [`Guards`] declaration than the run's.
    Foreign(GuardId),
    /// A discrete memory slot beyond the model's [`Model::initial_memory`].
    Memory(usize),
}

/// The switching state that a model's right-hand side sees.
///
/// One entry per guard of the model (see [`Model::guards`]), read with the
/// guard's [`GuardId`]. A smooth model has no guards and never looks at it.
/// The event engine freezes it inside each step, so every Runge–Kutta step
/// sees a smooth field.
///
/// - [`Mode::sgn`] stands for `sgn(h)`: `±1` on either side of a
///   switching surface; while sliding (or stuck), the multiplier
///   `λ ∈ [−1, 1]` that keeps the motion on the surface (regularized runs:
///   `tanh(h/ε)`; naive runs: the live `sgn(h)`). [`Mode::multiplier`]
///   reads it under its own name: `Some(λ)` only while sliding or stuck.
/// - [`Mode::is_sliding`] tells a set-valued law (static friction) that the
///   surface is "on": a friction law then reads `Fs·sgn` instead of `Fc·sgn`.
///   [`Mode::is_stuck`] says the same for a set-valued surface only (a
///   friction contact that sticks), `false` on a switching surface.
/// - [`Mode::side`] is the side `±1`, for selecting a branch at a kink.
/// - [`Mode::semantics`] is the run's [`Semantics`]: under
///   [`Semantics::Tanh`] nothing is ever sliding, so a set-valued law reads
///   it to use its smooth regularization (static friction keeps `Fs`).
///
/// A mode belongs to the run's [`Guards`] declaration: a handle of another
/// declaration, or an index beyond the model's guards, reads as `0.0` /
/// `false` and ends the run with an error at that time
/// ([`RunError::ForeignGuardHandle`](crate::RunError::ForeignGuardHandle),
/// [`RunError::GuardIndexOutOfRange`](crate::RunError::GuardIndexOutOfRange)).
///
/// ```
/// use filippov::{Guard, Guards, Mode};
/// let mut guards = Guards::new();
/// let slip = guards.add(Guard::switching("slip"));
/// let sat_hi = guards.add(Guard::kink("sat_hi"));
/// let mode = Mode::for_guards(&guards, vec![-1.0, 1.0]);
/// assert_eq!(mode.sgn(slip), -1.0);
/// assert_eq!(mode.side(sat_hi), 1.0);
/// assert!(!mode.is_sliding(slip) && !mode.is_stuck(slip));
/// assert_eq!(mode.multiplier(slip), None); // not on the surface
/// assert_eq!(mode.sgn_at(0), -1.0); // the low-level index path
/// assert_eq!(mode.label(), "-+");
/// ```
#[derive(Debug, Clone, Default)]
pub struct Mode {
    sgn: Vec<f64>,
    sliding: Vec<bool>,
    /// How many entries of `sliding` are set (the RHS hot path asks).
    n_sliding: usize,
    /// Closed unilateral contacts (reset guards at rest on their surface).
    contact: Vec<bool>,
    /// How many entries of `contact` are set.
    n_contact: usize,
    /// The model's discrete memory ([`Model::initial_memory`]), changed
    /// only by resets and the caller's actions: frozen inside a step.
    memory: Vec<i64>,
    /// The declaration id of each guard of the run's [`Guards`] (what a
    /// native handle carries); `None`: a mode not tied to a declaration
    /// ([`Mode::from_signs`]), which range-checks handles only.
    sets: Option<std::sync::Arc<[u32]>>,
    /// Which guards carry a set-valued law ([`Guard::set_valued`]): where
    /// sliding is sticking. `None`: not known (a mode built from signs).
    set_valued: Option<std::sync::Arc<[bool]>>,
    /// The first misuse since the last check: the engine turns it into an
    /// error instead of letting a silent 0 surface later as a wrong answer.
    misuse: std::cell::Cell<Option<Misuse>>,
    /// The run's semantics, stamped by the entry point before every model
    /// call (a `Cell`: the engine's modes are built and copied below it).
    semantics: std::cell::Cell<Semantics>,
    /// Which guards' `sgn` a model call read, while the engine probes the
    /// structure of a coupled sliding field (off otherwise).
    probe: Probe,
}

/// How many distinct guards a [`Probe`] lists before it reports that the
/// call read them all (a row of a chain reads one or two surfaces; a row
/// that reads many is evaluated against every sliding surface).
const PROBE_IDS: usize = 6;

/// The sliding guards whose `sgn` (the value the sliding evaluations
/// change) a model call read: every read of a side or multiplier goes through
/// [`Mode::sgn_at`], which records it while the probe is on. A read of the
/// whole mode (`label`, `==`, `{:?}`, a clone, which would read on
/// unwatched) counts as a read of every guard. Interior mutability, as the
/// misuse report: the model receives `&Mode`.
///
/// While the probe is on, the mode's values are moved into `saved` and
/// its own `sgn` is empty, so that every read takes `sgn_at`'s cold
/// out-of-range path, which records it: an unprobed read costs nothing
/// beyond the bounds check it always had.
#[derive(Default)]
struct Probe {
    /// 0: off; 1: on; 2: on, every guard counts as read.
    state: std::cell::Cell<u8>,
    count: std::cell::Cell<u8>,
    ids: [std::cell::Cell<u32>; PROBE_IDS],
    /// The mode's `sgn` while the probe is on (empty otherwise).
    saved: Vec<f64>,
}

impl Probe {
    #[cold]
    #[inline(never)]
    fn record_on(&self, i: usize) {
        let n = usize::from(self.count.get());
        let Ok(id) = u32::try_from(i) else {
            self.state.set(2);
            return;
        };
        if self.ids[..n].iter().any(|c| c.get() == id) {
            return;
        }
        if n == PROBE_IDS {
            self.state.set(2);
        } else {
            self.ids[n].set(id);
            self.count.set(self.count.get() + 1);
        }
    }

    /// A read of the whole mode: every guard counts as read.
    fn record_all(&self) {
        if self.state.get() != 0 {
            self.state.set(2);
        }
    }
}

impl Clone for Probe {
    /// A copy is never probed (reads on it are not seen: the original
    /// counts every guard as read).
    fn clone(&self) -> Self {
        self.record_all();
        Probe::default()
    }
}

impl std::fmt::Debug for Probe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.record_all();
        f.write_str("Probe")
    }
}

impl PartialEq for Mode {
    fn eq(&self, other: &Self) -> bool {
        self.probe.record_all();
        other.probe.record_all();
        self.sgn == other.sgn
            && self.sliding == other.sliding
            && self.contact == other.contact
            && self.memory == other.memory
    }
}

impl Mode {
    /// The mode of a model without guards.
    #[must_use]
    pub fn smooth() -> Self {
        Mode::default()
    }

    /// A mode with the given value of `sgn` for each guard (`+1.0` or
    /// `-1.0`), none sliding, not tied to a declaration: handles of any
    /// [`Guards`] are only range-checked. For calling a model's `rhs` by
    /// hand (benchmarks); prefer [`Mode::for_guards`], which checks handles.
    #[must_use]
    pub fn from_signs(sgn: Vec<f64>) -> Self {
        let sliding = vec![false; sgn.len()];
        let contact = sliding.clone();
        Mode {
            sgn,
            sliding,
            n_sliding: 0,
            contact,
            n_contact: 0,
            memory: Vec::new(),
            sets: None,
            set_valued: None,
            misuse: std::cell::Cell::new(None),
            semantics: std::cell::Cell::new(Semantics::Exact),
            probe: Probe::default(),
        }
    }

    /// A mode of the declaration `guards` with the given value of `sgn` for
    /// each guard (in index order), none sliding.
    ///
    /// # Panics
    ///
    /// If `sgn` does not have one entry per guard.
    #[must_use]
    pub fn for_guards(guards: &Guards, sgn: Vec<f64>) -> Self {
        assert_eq!(sgn.len(), guards.len(), "Mode::for_guards: one sign per guard");
        let mut mode = Mode { sets: Some(guards.sets()), ..Mode::from_signs(sgn) };
        mode.mark_set_valued(guards.as_slice());
        mode
    }

    /// Note which of the run's guards are set-valued (the engine, once at
    /// the start: every mode of the run is a copy of that one).
    pub(crate) fn mark_set_valued(&mut self, guards: &[Guard]) {
        self.set_valued = Some(guards.iter().map(|g| g.set_valued).collect());
    }

    /// Does guard `i` carry a set-valued law? (`false` when not known.)
    pub(crate) fn is_set_valued_at(&self, i: usize) -> bool {
        self.set_valued.as_ref().is_some_and(|s| s.get(i).copied().unwrap_or(false))
    }

    /// The engine's mode of a run: the guards of a declaration (their ids
    /// `sets`), all `+`.
    pub(crate) fn of_sets(sets: std::sync::Arc<[u32]>) -> Self {
        let m = sets.len();
        Mode { sets: Some(sets), ..Mode::from_signs(vec![1.0; m]) }
    }

    /// The same mode read under the semantics `s` (for calling a model's
    /// `rhs` by hand as a run under `s` would: a regularized law reads it
    /// through [`Mode::semantics`]).
    #[must_use]
    pub fn with_semantics(self, s: Semantics) -> Self {
        self.semantics.set(s);
        self
    }

    /// The semantics of the run this mode belongs to ([`Semantics::Exact`]
    /// for a mode built by hand, unless [`Mode::with_semantics`]): a law
    /// with a set-valued part (static friction) reads it to regularize
    /// itself under [`Semantics::Tanh`], where no surface is ever sliding.
    ///
    /// ```
    /// use filippov::{Guard, Guards, Mode, Semantics};
    /// let mut guards = Guards::new();
    /// let _slip = guards.add(Guard::switching("slip"));
    /// let mode = Mode::for_guards(&guards, vec![0.5]);
    /// assert_eq!(mode.semantics(), Semantics::Exact);
    /// let mode = mode.with_semantics(Semantics::Tanh(1e-3));
    /// assert_eq!(mode.semantics(), Semantics::Tanh(1e-3));
    /// ```
    #[inline]
    pub fn semantics(&self) -> Semantics {
        self.semantics.get()
    }

    /// Stamp the run's semantics (the entry point, before each model call).
    #[inline]
    pub(crate) fn set_semantics(&self, s: Semantics) {
        self.semantics.set(s);
    }

    /// Number of guards.
    pub fn len(&self) -> usize {
        // (`sliding`, not `sgn`: that is moved aside while probed)
        self.sliding.len()
    }

    /// True for a model without guards.
    pub fn is_empty(&self) -> bool {
        self.sliding.is_empty()
    }

    /// The dense index of a handle, if it belongs to this mode's declaration
    /// (one load and compare; an index out of range is reported at the read).
    #[inline]
    fn slot(&self, id: GuardId) -> Result<usize, Misuse> {
        let i = id.index();
        match &self.sets {
            Some(sets) => {
                let foreign = match sets.get(i) {
                    Some(&set) => set != id.set(),
                    // beyond this declaration: foreign if none of its ids
                    // (every handle is foreign to a declaration of none)
                    None => sets.is_empty() || !sets.contains(&id.set()),
                };
                if foreign { Err(Misuse::Foreign(id)) } else { Ok(i) }
            }
            None => Ok(i),
        }
    }

    /// The value that stands for `sgn(h)` of guard `id` in the field (see
    /// the type docs): `±1` off the surface; on a sliding surface, and on a
    /// stuck friction surface, the multiplier `λ ∈ [−1, 1]` (the same
    /// value as [`Mode::multiplier`], which names it).
    ///
    /// For a handle of another declaration, or beyond the model's guards,
    /// it returns `0.0` and the run ends with an error at that time (no
    /// panic inside the solver, no silent wrong answer).
    #[inline]
    pub fn sgn(&self, id: GuardId) -> f64 {
        match self.slot(id) {
            Ok(i) => self.sgn_at(i),
            Err(m) => self.misused(m, 0.0),
        }
    }

    /// Is the motion on surface `id`: sliding on a switching surface, or
    /// stuck on a set-valued (friction) one? `true` for a stuck friction
    /// contact too, so a law reads one flag for both; [`Mode::is_stuck`]
    /// tells the two apart. (Misuse as for [`Mode::sgn`]: `false` and an
    /// error.)
    #[inline]
    pub fn is_sliding(&self, id: GuardId) -> bool {
        match self.slot(id) {
            Ok(i) => self.is_sliding_at(i),
            Err(m) => self.misused(m, false),
        }
    }

    /// Is the contact of the set-valued surface `id`
    /// ([`Guard::set_valued`]: static friction) stuck? `false` on a
    /// switching surface, sliding or not, and in regularized and naive runs
    /// (nothing is ever on a surface there). (Misuse as for [`Mode::sgn`]:
    /// `false` and an error.)
    ///
    /// ```
    /// use filippov::{solve, EventKind, Guard, GuardId, Guards, Method, Mode, Model, Options};
    /// use filippov::nalgebra::{Const, SVector};
    ///
    /// /// A block on a spring pulled from rest by static friction on a
    /// /// belt at speed 0.2: Fc = 0.5, Fs = 1; it starts stuck.
    /// struct Belt { guards: Guards, slip: GuardId }
    /// impl Model for Belt {
    ///     type N = Const<2>;
    ///     fn dim(&self) -> Const<2> { Const }
    ///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
    ///         let bound = if mode.is_stuck(self.slip) { 1.0 } else { 0.5 };
    ///         dx[0] = x[1];
    ///         dx[1] = -x[0] + bound * mode.sgn(self.slip);
    ///     }
    ///     fn guards(&self) -> Guards { self.guards.clone() }
    ///     fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 { 0.2 - x[1] }
    /// }
    /// let mut guards = Guards::new();
    /// let slip = guards.add(Guard::switching("slip").affine(vec![(1, -1.0)]).set_valued());
    /// let sol = solve(&Belt { guards, slip }, Method::Dopri5, (0.0, 5.0), SVector::from([0.0, 0.2]), &Options::default()).unwrap();
    /// // stuck at t0, slips when the spring force reaches Fs = 1 (x = 1 at t = 5): no slip yet
    /// assert_eq!(sol.events.len(), 1);
    /// assert_eq!(sol.events[0].kind, EventKind::StickBegin);
    /// ```
    #[inline]
    pub fn is_stuck(&self, id: GuardId) -> bool {
        match self.slot(id) {
            Ok(i) => self.is_stuck_at(i),
            Err(m) => self.misused(m, false),
        }
    }

    /// The multiplier `λ ∈ [−1, 1]` of surface `id` while the motion is on
    /// it (sliding, or stuck on a friction surface: the friction force is
    /// `Fs·λ` or `Fc·λ` as the law reads it); `None` off the surface.
    /// [`Mode::sgn`] returns the same value there, and `±1` elsewhere.
    /// (Misuse as for [`Mode::sgn`]: `None` and an error.)
    #[inline]
    pub fn multiplier(&self, id: GuardId) -> Option<f64> {
        match self.slot(id) {
            Ok(i) => self.multiplier_at(i),
            Err(m) => self.misused(m, None),
        }
    }

    /// The side of guard `id`: `+1.0` or `-1.0` (the sign of `sgn`; `+1.0`
    /// for a multiplier of exactly zero). For selecting a branch at a kink.
    #[inline]
    pub fn side(&self, id: GuardId) -> f64 {
        if self.sgn(id) < 0.0 { -1.0 } else { 1.0 }
    }

    /// Low-level: [`Mode::sgn`] of the guard at index `i` (for generated
    /// models and tests that number their guards). An index the model does
    /// not have reads `0.0` and ends the run with
    /// [`RunError::GuardIndexOutOfRange`](crate::RunError::GuardIndexOutOfRange).
    #[inline]
    pub fn sgn_at(&self, i: usize) -> f64 {
        match self.sgn.get(i) {
            Some(&v) => v,
            None => self.sgn_cold(i),
        }
    }

    /// [`Mode::sgn_at`] off its values: a probed read (the values are moved
    /// into the probe, see [`Probe`]), recorded if guard `i` is sliding (only
    /// the sliding surfaces' values change in a probed evaluation), or an
    /// index out of range.
    #[cold]
    #[inline(never)]
    fn sgn_cold(&self, i: usize) -> f64 {
        if self.probe.state.get() != 0 {
            if let Some(&v) = self.probe.saved.get(i) {
                if self.probe.state.get() == 1 && self.sliding.get(i) == Some(&true) {
                    self.probe.record_on(i);
                }
                return v;
            }
        }
        self.misused(Misuse::OutOfRange(i), 0.0)
    }

    /// Low-level: [`Mode::is_sliding`] by index (checked as [`Mode::sgn_at`]).
    #[inline]
    pub fn is_sliding_at(&self, i: usize) -> bool {
        match self.sliding.get(i) {
            Some(&v) => v,
            None => self.misused(Misuse::OutOfRange(i), false),
        }
    }

    /// Low-level: [`Mode::is_stuck`] by index (checked as [`Mode::sgn_at`]).
    #[inline]
    pub fn is_stuck_at(&self, i: usize) -> bool {
        self.is_sliding_at(i) && self.is_set_valued_at(i)
    }

    /// Low-level: [`Mode::multiplier`] by index (checked as [`Mode::sgn_at`]).
    #[inline]
    pub fn multiplier_at(&self, i: usize) -> Option<f64> {
        self.is_sliding_at(i).then(|| self.sgn_at(i))
    }

    /// Low-level: [`Mode::side`] by index (checked as [`Mode::sgn_at`]).
    #[inline]
    pub fn side_at(&self, i: usize) -> f64 {
        if self.sgn_at(i) < 0.0 { -1.0 } else { 1.0 }
    }

    #[cold]
    fn misused<T>(&self, m: Misuse, v: T) -> T {
        if self.misuse.get().is_none() {
            self.misuse.set(Some(m));
        }
        v
    }

    /// The first misuse since the last call (and reset).
    pub(crate) fn take_misuse(&self) -> Option<Misuse> {
        self.misuse.take()
    }

    /// Is any surface sliding?
    #[inline]
    pub fn any_sliding(&self) -> bool {
        self.n_sliding > 0
    }

    /// Is a surface sliding or a contact closed (the field is not the
    /// model's own)?
    #[inline]
    pub(crate) fn any_constrained(&self) -> bool {
        self.n_sliding + self.n_contact > 0
    }

    /// Is any unilateral contact closed?
    #[inline]
    pub(crate) fn any_contact(&self) -> bool {
        self.n_contact > 0
    }

    /// Is the unilateral contact of reset guard `id`
    /// ([`Guard::unilateral`]) closed: at rest on its surface, the contact
    /// force from the constraint? The engine adds that force to the field
    /// itself; a model reads this to report it or to change its own law
    /// while in contact. A foreign handle reads `false` and ends the run
    /// with an error, as for [`Mode::sgn`].
    pub fn in_contact(&self, id: GuardId) -> bool {
        match self.slot(id) {
            Ok(i) if i < self.contact.len() => self.contact[i],
            Ok(i) => self.misused(Misuse::OutOfRange(i), false),
            Err(m) => self.misused(m, false),
        }
    }

    /// [`Mode::in_contact`] by guard index.
    pub(crate) fn in_contact_at(&self, i: usize) -> bool {
        self.contact.get(i).copied().unwrap_or(false)
    }

    /// Is guard `i` on its surface by a constraint (sliding, or a closed
    /// contact): its zeros are not searched, its exit is.
    pub(crate) fn is_constrained_at(&self, i: usize) -> bool {
        self.sliding[i] || self.contact[i]
    }

    pub(crate) fn set_contact(&mut self, i: usize, on: bool) {
        if self.contact[i] != on {
            self.contact[i] = on;
            if on {
                self.n_contact += 1;
            } else {
                self.n_contact -= 1;
            }
        }
    }

    /// Discrete memory slot `k` of the model ([`Model::initial_memory`]):
    /// what its resets last wrote there. A slot beyond the model's memory
    /// reads `0` and ends the run with
    /// [`RunError::MemoryIndexOutOfRange`](crate::RunError::MemoryIndexOutOfRange).
    ///
    /// ```
    /// use filippov::Mode;
    /// let mode = Mode::smooth().with_memory(vec![1, -1]);
    /// assert_eq!(mode.memory(1), -1);
    /// assert_eq!(mode.memories(), &[1, -1]);
    /// ```
    #[inline]
    pub fn memory(&self, k: usize) -> i64 {
        match self.memory.get(k) {
            Some(&v) => v,
            None => self.misused(Misuse::Memory(k), 0),
        }
    }

    /// The whole discrete memory (see [`Mode::memory`]).
    #[must_use]
    pub fn memories(&self) -> &[i64] {
        &self.memory
    }

    /// The same mode with this discrete memory (for calling a model's
    /// `rhs` or `guard` by hand as a run would with that memory).
    #[must_use]
    pub fn with_memory(mut self, memory: Vec<i64>) -> Self {
        self.memory = memory;
        self
    }

    /// Replace the discrete memory (the engine, at a reset).
    pub(crate) fn set_memory(&mut self, memory: &[i64]) {
        self.memory.clear();
        self.memory.extend_from_slice(memory);
    }

    /// Compact label for logs: one character per guard, `+`, `-`, or `s`
    /// (sliding).
    pub fn label(&self) -> String {
        self.probe.record_all();
        (0..self.len())
            .map(|i| {
                if self.sliding[i] {
                    's'
                } else if self.contact[i] {
                    'c'
                } else if self.sgn.get(i).or(self.probe.saved.get(i)).is_some_and(|&v| v < 0.0) {
                    '-'
                } else {
                    '+'
                }
            })
            .collect()
    }

    /// The handle of the guard at index `i` of this mode's declaration.
    pub(crate) fn id(&self, i: usize) -> GuardId {
        GuardId::new(i, self.sets.as_ref().map_or(0, |s| s[i]))
    }

    pub(crate) fn set_sgn(&mut self, i: usize, v: f64) {
        self.sgn[i] = v;
    }

    pub(crate) fn set_sliding(&mut self, i: usize, on: bool) {
        if self.sliding[i] != on {
            self.sliding[i] = on;
            if on {
                self.n_sliding += 1;
            } else {
                self.n_sliding -= 1;
            }
        }
    }

    /// Copy another mode's content without reallocating.
    pub(crate) fn copy_from(&mut self, other: &Mode) {
        self.sgn.clone_from(&other.sgn);
        self.sliding.clone_from(&other.sliding);
        self.n_sliding = other.n_sliding;
        self.contact.clone_from(&other.contact);
        self.n_contact = other.n_contact;
        self.memory.clone_from(&other.memory);
        self.sets.clone_from(&other.sets);
        self.set_valued.clone_from(&other.set_valued);
        self.semantics.set(other.semantics.get());
    }

    /// The same content as `other` ([`PartialEq`]) and the same
    /// declaration (the same shared `sets` and `set_valued`): a copy made
    /// with [`Mode::copy_from`] still stands for it.
    pub(crate) fn same_as(&self, other: &Mode) -> bool {
        let same_arc = |a: &Option<std::sync::Arc<[u32]>>, b: &Option<std::sync::Arc<[u32]>>| match (a, b) {
            (Some(a), Some(b)) => std::sync::Arc::ptr_eq(a, b),
            (None, None) => true,
            _ => false,
        };
        let same_flags = match (&self.set_valued, &other.set_valued) {
            (Some(a), Some(b)) => std::sync::Arc::ptr_eq(a, b),
            (None, None) => true,
            _ => false,
        };
        same_arc(&self.sets, &other.sets) && same_flags && self == other
    }

    /// Side of guard `i` without the misuse check (engine bookkeeping).
    /// `*self = other.clone()` without allocating where `self` has the room
    /// already (the pending misuse report included).
    pub(crate) fn replace_with(&mut self, other: &Mode) {
        self.copy_from(other);
        self.misuse.set(other.misuse.get());
    }

    /// How many guards are sliding (no scan).
    pub(crate) fn sliding_count(&self) -> usize {
        self.n_sliding
    }

    /// A 64-bit key of what makes a mode distinct (each guard's side,
    /// sliding and contact flags, and the discrete memory), for the engine's
    /// per-mode step memory: the flags packed 64 guards to a word and mixed
    /// a word at a time (no allocation, no per-guard hashing).
    pub(crate) fn key(&self) -> u64 {
        let n = self.len();
        let mut h = KeyMix::new(n as u64);
        let mut words = [0u64; 3];
        for i in 0..n {
            let b = i % 64;
            words[0] |= u64::from(self.sgn[i] >= 0.0 || self.sgn[i].is_nan()) << b;
            words[1] |= u64::from(self.sliding[i]) << b;
            words[2] |= u64::from(self.contact[i]) << b;
            if b == 63 || i + 1 == n {
                for w in &mut words {
                    h.add(*w);
                    *w = 0;
                }
            }
        }
        for &m in &self.memory {
            h.add(u64::from_ne_bytes(m.to_ne_bytes()));
        }
        h.finish()
    }

    pub(crate) fn raw_side(&self, i: usize) -> f64 {
        if self.sgn[i] < 0.0 { -1.0 } else { 1.0 }
    }

    /// Start recording which guards' `sgn` the next model call reads
    /// ([`Mode::probe_take`] ends it).
    pub(crate) fn probe_start(&mut self) {
        self.probe.saved = std::mem::take(&mut self.sgn);
        self.probe.state.set(1);
        self.probe.count.set(0);
    }

    /// What the model read since [`Mode::probe_start`] (the probe off
    /// again): `Some(count)` sliding guards, listed by
    /// [`Mode::probe_read`]; `None`: possibly any.
    #[inline]
    pub(crate) fn probe_take(&mut self) -> Option<usize> {
        self.sgn = std::mem::take(&mut self.probe.saved);
        let p = &self.probe;
        let all = p.state.get() != 1;
        p.state.set(0);
        if all { None } else { Some(usize::from(p.count.get())) }
    }

    /// The `n`-th sliding guard the probed call read (`n` below the count
    /// [`Mode::probe_take`] gave; each listed once, in first-read order).
    #[inline]
    pub(crate) fn probe_read(&self, n: usize) -> usize {
        self.probe.ids[n].get() as usize
    }
}

/// A multiplicative word mixer (`FxHash`'s step, each step a bijection of
/// the running value for a fixed word, then the `MurmurHash3` finalizer), for
/// [`Mode::key`].
struct KeyMix(u64);

impl KeyMix {
    const K: u64 = 0x9E37_79B9_7F4A_7C15;
    fn new(seed: u64) -> Self {
        KeyMix(seed.wrapping_mul(Self::K))
    }
    fn add(&mut self, w: u64) {
        self.0 = (self.0.rotate_left(5) ^ w).wrapping_mul(Self::K);
    }
    fn finish(&self) -> u64 {
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        h ^= h >> 33;
        h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
        h ^ (h >> 33)
    }
}

/// A dynamical system `x' = f(t, x)`, written once by the user.
///
/// A smooth model implements `dim` and `rhs`; a nonsmooth one also
/// declares its guards ([`Model::guards`], see [`Guards`] for a complete
/// example with handles) and evaluates them ([`Model::guard`]).
///
/// ```
/// use filippov::{Model, Mode, State};
/// use filippov::nalgebra::{Const, SVector};
///
/// /// Undamped oscillator x'' = -w^2 x.
/// struct Oscillator { w: f64 }
///
/// impl Model for Oscillator {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn state_names(&self) -> Vec<String> { vec!["x".into(), "xdot".into()] }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
///         dx[0] = x[1];
///         dx[1] = -self.w * self.w * x[0];
///     }
/// }
/// # let _ = Oscillator { w: 1.0 };
/// ```
///
/// With a guard: a bouncing-free drop to the floor, stopped by a terminal
/// guard, the handle kept by the model.
///
/// ```
/// use filippov::{solve, Direction, Guard, GuardId, Guards, Method, Mode, Model, Options};
/// use filippov::nalgebra::{Const, SVector};
///
/// struct Drop { guards: Guards, floor: GuardId }
///
/// impl Model for Drop {
///     type N = Const<2>;
///     fn dim(&self) -> Const<2> { Const }
///     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _mode: &Mode, dx: &mut SVector<f64, 2>) {
///         dx[0] = x[1];
///         dx[1] = -9.81;
///     }
///     fn guards(&self) -> Guards { self.guards.clone() }
///     fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
///         if id == self.floor { x[0] } else { f64::NAN }
///     }
/// }
///
/// let mut guards = Guards::new();
/// let floor = guards.add(Guard::terminal("floor").affine(vec![(0, 1.0)]).direction(Direction::Falling));
/// let model = Drop { guards, floor };
/// let sol = solve(&model, Method::Dopri5, (0.0, 10.0), SVector::from([2.0, 0.0]), &Options::default()).unwrap();
/// let (t_stop, guard) = sol.terminated.unwrap();
/// assert_eq!(guard, model.floor);
/// assert!((t_stop - (4.0f64 / 9.81).sqrt()).abs() < 1e-12);
/// ```
pub trait Model
where
    DefaultAllocator: Allocator<Self::N>,
{
    /// The dimension type of the state: `Const<K>` or `Dyn`.
    type N: Dim;

    /// The dimension of the state (for `Const<K>` simply `Const`).
    fn dim(&self) -> Self::N;

    /// One name per state component, used as CSV column headers.
    /// Defaults to `x0, x1, ...`.
    fn state_names(&self) -> Vec<String> {
        (0..self.dim().value()).map(|i| format!("x{i}")).collect()
    }

    /// Evaluate the field: write `f(t, x)` into `dx` with the switching
    /// state `mode` frozen. Must not read `dx` (its content is arbitrary).
    fn rhs(&self, t: f64, x: &State<Self::N>, mode: &Mode, dx: &mut State<Self::N>);

    /// Optional: component `c` of the field alone, `Some(f_c(t, x))`,
    /// reading the state through `x(j)` (component `j`) only where it needs
    /// it. `None` (the default): not given, the engine evaluates
    /// [`Model::rhs`] over the whole state.
    ///
    /// The engine asks for it only for the components in the gradient of a
    /// sliding surface declared [`independent`](crate::Guard::independent)
    /// with an [`affine`](crate::Guard::affine) gradient: the multiplier and
    /// attractivity of such a surface follow from those rows on its two
    /// sides, so that scanning a step for exits from sliding costs the
    /// blocks each surface touches, not the whole state per sample (a
    /// friction chain of N blocks: O(1) per stuck block instead of O(N)).
    /// It must compute what `rhs` writes into `dx[c]` (the same
    /// arithmetic): the engine compares the two at the end of every step
    /// that scans for exits and ends the run with
    /// [`RunError::InvalidGuard`](crate::RunError::InvalidGuard) where they
    /// differ beyond rounding.
    ///
    /// Where sliding surfaces are *not* all declared independent (and all
    /// affine), the engine also builds the coupled sliding field from it:
    /// every row once with the mode watching which sliding surfaces' `sgn`
    /// the row reads, then each row again with each surface it read on its
    /// other side; the multiplier system then has the structure of the
    /// coupling (banded for a chain) and costs O(n + k) instead of `k + 1`
    /// whole evaluations and O(k³). A row that disagrees with `rhs` there
    /// (beyond 1e-9 relative) is not used: that evaluation takes the dense
    /// path.
    fn rhs_component(&self, t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
        let _ = (t, x, mode, c);
        None
    }

    /// The model's guard declarations (called once per run, at its start).
    /// Default: [`Guards::none`], a smooth model.
    ///
    /// A model usually builds its [`Guards`] in its constructor, keeps the
    /// handles, and returns a clone here (a clone is the same declaration:
    /// its handles stay valid). A declaration that depends on parameters
    /// (`set_valued` when `Fs > Fc`) can be adjusted on the clone through
    /// [`Guards::get_mut`].
    fn guards(&self) -> Guards {
        Guards::none()
    }

    /// Value of guard `id` (a handle of the declaration [`Model::guards`]
    /// returned) at `(t, x)` in the given mode (a moving surface, such as a
    /// quantizer's next level, may depend on the mode).
    ///
    /// The default, `NaN`, stands for "not handled": a declared guard that
    /// this function does not handle ends the run at `t0` with
    /// [`RunError::NonFiniteGuard`](crate::RunError::NonFiniteGuard) naming it.
    fn guard(&self, id: GuardId, t: f64, x: &State<Self::N>, mode: &Mode) -> f64 {
        let _ = (id, t, x, mode);
        f64::NAN
    }

    /// The gradient of guard `id` with respect to the state, written into
    /// `grad`, and its partial derivative in time, returned. The engine
    /// uses it for the guard's rate `ḣ = ∂h/∂t + ∇h·f` (which decides
    /// crossing, sliding and the sliding multiplier). `None` (the default):
    /// the rate comes from the declared affine gradient, or else from
    /// central differences along the flow (never scaled to `t`). Their
    /// half-width climbs from the shortest time scale of any component (at
    /// least the step size) toward the whole state's while rounding
    /// dominates, and stops where truncation takes over, so components the
    /// guard does not read cannot spoil it. Accuracy: truncation is that of a
    /// half-width below the guard's own time scale; the rounding error is
    /// at most about `4e-11·T/h` relative (`T` the time scale of what the
    /// guard reads, `h` the step size), about 1e-10 when steps resolve
    /// it. Give the gradient where a guard reads components of very
    /// different sizes and its rate must be exact.
    ///
    /// `grad` is zeroed before each call: write only its nonzero entries.
    /// A NaN or infinite gradient (either part) ends the run with
    /// [`RunError::NonFiniteGuardGradient`](crate::RunError::NonFiniteGuardGradient)
    /// at the time it was computed.
    fn guard_gradient(
        &self,
        id: GuardId,
        t: f64,
        x: &State<Self::N>,
        mode: &Mode,
        grad: &mut State<Self::N>,
    ) -> Option<f64> {
        let _ = (id, t, x, mode, grad);
        None
    }

    /// The Jacobian `∂f/∂x` at `(t, x)` in the given (frozen) mode, for the
    /// stiff method. Return `false` (the default) and the solver uses
    /// forward differences instead. A NaN or infinite entry ends the run
    /// with [`RunError::NonFiniteJacobian`](crate::RunError::NonFiniteJacobian).
    fn jacobian(&self, t: f64, x: &State<Self::N>, mode: &Mode, jac: &mut OMatrix<f64, Self::N, Self::N>) -> bool
    where
        DefaultAllocator: Allocator<Self::N, Self::N>,
    {
        let _ = (t, x, mode, jac);
        false
    }

    /// The bandwidth `(lower, upper)` of the Jacobian `∂f/∂x`, if it is
    /// banded: `∂f_i/∂x_j = 0` whenever `j < i − lower` or `j > i + upper`,
    /// for the field as the run evaluates it (under
    /// [`Semantics::Tanh`](crate::Semantics::Tanh) that includes the
    /// dependence through `tanh(h/ε)` of each switching surface `h`: a
    /// surface read by row `i` must read only components inside row `i`'s
    /// band). Default `None`: dense.
    ///
    /// With a band the stiff methods form a finite-difference Jacobian by
    /// Curtis–Powell–Reid coloring, `lower + upper + 1` evaluations of the
    /// field (the columns `j ≡ c mod (lower + upper + 1)` perturbed
    /// together) instead of `n`, and factor the iteration matrix as a band
    /// (LU with partial pivoting, `O(n·lower·(lower + upper))` instead of
    /// `O(n³)`). A Jacobian from [`Model::jacobian`] is still preferred,
    /// and then factored as a band too; if it has a nonzero entry outside
    /// the declared band, that Jacobian is factored densely instead (a
    /// wrong declaration costs time, never accuracy). A wrong band with
    /// finite differences cannot be seen at that cost: the entries outside
    /// it are taken as zero and the stages solve a different linear system
    /// (still accepted or rejected by the error estimate, but the method
    /// loses its stiffness: the outside attack measured 25–110× the steps
    /// on a stiff 2×2 system declared `(0, 0)`, with the error still
    /// controlled), so declare only a band the field has. The
    /// band is used while nothing is sliding and no contact is closed (there
    /// the field is the model's own); otherwise the Jacobian of that step is
    /// formed and factored densely. A band wider than the state is clipped
    /// to it.
    ///
    /// A chain of blocks with state `[x_0, v_0, x_1, v_1, ...]` coupled to
    /// its neighbours by springs has `x_i' = v_i` (upper 1) and `v_i'`
    /// reading `x_{i−1}, x_i, x_{i+1}`, `v_i` (lower 3, upper 1):
    ///
    /// ```
    /// use filippov::{Mode, Model};
    /// use filippov::nalgebra::{DVector, Dyn};
    /// struct Chain(usize);
    /// impl Model for Chain {
    ///     type N = Dyn;
    ///     fn dim(&self) -> Dyn { Dyn(2 * self.0) }
    ///     fn rhs(&self, _t: f64, x: &DVector<f64>, _m: &Mode, dx: &mut DVector<f64>) {
    ///         let n = self.0;
    ///         for i in 0..n {
    ///             let left = if i > 0 { x[2 * i - 2] - x[2 * i] } else { 0.0 };
    ///             let right = if i + 1 < n { x[2 * i + 2] - x[2 * i] } else { 0.0 };
    ///             dx[2 * i] = x[2 * i + 1];
    ///             dx[2 * i + 1] = -x[2 * i] + left + right - 0.1 * x[2 * i + 1];
    ///         }
    ///     }
    ///     fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
    ///         Some((3, 1))
    ///     }
    /// }
    /// let sol = filippov::solve_stiff(Chain(50), filippov::Method::Rodas5P, (0.0, 1.0),
    ///     DVector::from_element(100, 0.1), &filippov::Options::default()).unwrap();
    /// // Rodas5P: 7 stages per attempt, f(t + h, x_new) per step, and per
    /// // Jacobian 3 + 1 + 1 = 5 colored differences and ∂f/∂t (not 100 + 1)
    /// let s = &sol.stats;
    /// assert_eq!(s.rhs_evals, 2 + 7 * (s.steps + s.rejected) + s.steps + 6 * s.jacobians);
    /// ```
    fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
        None
    }

    /// The discrete memory the run starts with (integers, flags: a relay's
    /// output, a quantizer's level, backlash engaged or free), one slot per
    /// entry, read by the field and the guards through [`Mode::memory`] and
    /// changed only by [`Model::reset`] (and the caller's
    /// [`Run::modify`](crate::Run::modify)), so that it is frozen inside
    /// every step. Called once, at the start, with the initial state.
    /// Default: no memory.
    fn initial_memory(&self, t0: f64, x0: &State<Self::N>) -> Vec<i64> {
        let _ = (t0, x0);
        Vec::new()
    }

    /// The reset map of reset guard `id` ([`Guard::reset`]) at its zero:
    /// `x` holds the state just before the event (on the guard's surface
    /// when the guard is affine), to be overwritten with the state after
    /// it; `memory` the discrete memory, to be updated (its length is
    /// fixed). `mode` is the mode before the event. Several resets at one
    /// instant are applied in declaration order, each to the result of the
    /// one before. Newton restitution at a contact `x[0] ≥ 0`:
    /// `x[1] = -e * x[1]`. A non-finite result ends the run with
    /// [`RunError::NonFiniteReset`](crate::RunError::NonFiniteReset).
    /// Default: nothing changes.
    fn reset(&self, id: GuardId, t: f64, x: &mut State<Self::N>, memory: &mut [i64], mode: &Mode) {
        let _ = (id, t, x, memory, mode);
    }
}

/// A model behind a pointer is a model: `&M` lets the caller keep
/// ownership, `Arc<M>` / `Box<M>` share or own it (a sweep's runs can
/// share one `Arc` of a large model).
macro_rules! forward_model {
    ($($ptr:ty),*) => {$(
        impl<M: Model + ?Sized> Model for $ptr
        where
            DefaultAllocator: Allocator<M::N>,
        {
            type N = M::N;
            #[inline]
            fn dim(&self) -> M::N {
                (**self).dim()
            }
            fn state_names(&self) -> Vec<String> {
                (**self).state_names()
            }
            #[inline]
            fn rhs(&self, t: f64, x: &State<M::N>, mode: &Mode, dx: &mut State<M::N>) {
                (**self).rhs(t, x, mode, dx);
            }
            #[inline]
            fn rhs_component(&self, t: f64, x: &dyn Fn(usize) -> f64, mode: &Mode, c: usize) -> Option<f64> {
                (**self).rhs_component(t, x, mode, c)
            }
            fn initial_memory(&self, t0: f64, x0: &State<M::N>) -> Vec<i64> {
                (**self).initial_memory(t0, x0)
            }
            fn reset(&self, id: GuardId, t: f64, x: &mut State<M::N>, memory: &mut [i64], mode: &Mode) {
                (**self).reset(id, t, x, memory, mode);
            }
            fn guards(&self) -> Guards {
                (**self).guards()
            }
            #[inline]
            fn guard(&self, id: GuardId, t: f64, x: &State<M::N>, mode: &Mode) -> f64 {
                (**self).guard(id, t, x, mode)
            }
            #[inline]
            fn guard_gradient(&self, id: GuardId, t: f64, x: &State<M::N>, mode: &Mode, grad: &mut State<M::N>) -> Option<f64> {
                (**self).guard_gradient(id, t, x, mode, grad)
            }
            fn jacobian(&self, t: f64, x: &State<M::N>, mode: &Mode, jac: &mut OMatrix<f64, M::N, M::N>) -> bool
            where
                DefaultAllocator: Allocator<M::N, M::N>,
            {
                (**self).jacobian(t, x, mode, jac)
            }
            fn jacobian_bandwidth(&self) -> Option<(usize, usize)> {
                (**self).jacobian_bandwidth()
            }
        }
    )*};
}

forward_model!(&M, std::sync::Arc<M>, Box<M>);

#[cfg(test)]
mod probe_tests {
    use super::Mode;

    fn reads(m: &mut Mode) -> Option<Vec<usize>> {
        m.probe_take().map(|n| (0..n).map(|i| m.probe_read(i)).collect())
    }

    fn mode_sliding(n: usize) -> Mode {
        let mut m = Mode::from_signs(vec![-1.0; n]);
        for i in 0..n {
            if i % 2 == 0 {
                m.set_sliding(i, true);
            }
        }
        m
    }

    /// The probe lists each sliding guard read once (any path to its
    /// value), ignores guards not sliding, overflows to `All` past
    /// `PROBE_IDS`, and counts a read of the whole mode as every guard.
    #[test]
    fn probe_records_the_sliding_guards_read() {
        let mut m = mode_sliding(20);
        let label = m.label();
        m.probe_start();
        // a probed read gives the mode's value (moved aside while probed)
        let read = (m.sgn_at(2), m.multiplier_at(2), m.side_at(4), m.sgn_at(1), m.sgn(m.id(0)));
        assert_eq!(read, (-1.0, Some(-1.0), -1.0, -1.0, -1.0));
        assert_eq!((m.len(), m.take_misuse()), (20, None));
        assert_eq!(reads(&mut m), Some(vec![2, 4, 0]));
        // off again: nothing recorded
        let _ = m.sgn_at(6);
        m.probe_start();
        assert_eq!(reads(&mut m), Some(vec![]));
        m.probe_start();
        for i in (0..2 * (super::PROBE_IDS + 1)).step_by(2) {
            let _ = m.sgn_at(i);
        }
        assert_eq!(reads(&mut m), None);
        for whole in 0..4 {
            m.probe_start();
            match whole {
                0 => drop(m.label()),
                1 => drop(m.clone()),
                2 => drop(format!("{m:?}")),
                _ => assert!(m == m.clone()),
            }
            assert_eq!(reads(&mut m), None, "whole read {whole}");
        }
        // every value back, and an index out of range still a misuse
        m.probe_start();
        assert_eq!(m.label(), label);
        let _ = m.sgn_at(20);
        assert!(m.take_misuse().is_some());
        let _ = reads(&mut m);
        assert_eq!((m.label(), m.sgn_at(19)), (label, -1.0));
    }
}

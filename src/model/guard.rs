//! Guard functions: what a model declares at its switching surfaces.
//!
//! A guard is a scalar function `h_i(t, x)` whose sign selects a branch of
//! the model. Its [`GuardKind`] says what a zero of it means:
//!
//! - [`GuardKind::Switching`]: a switching surface of a discontinuous field
//!   (`sgn` of a velocity, a relay). The model reads `mode.sgn(i)`; on the
//!   surface it may slide (Filippov), and with a set-valued law (static
//!   friction `Fs ≥ Fc`) stick.
//! - [`GuardKind::Kink`]: the field is continuous but not smooth there
//!   (saturation limits, dead-zone edges). The event only restarts the
//!   integration so that every step stays smooth.
//! - [`GuardKind::Terminal`]: the run stops at the first zero.
//! - [`GuardKind::Observer`]: the zero is logged, nothing else happens.
//!
//! A guard affine in the state (`h = c·x + d`, the common case: `v = 0`,
//! `x = const`) should say so with [`Guard::affine`]: the event engine then
//! composes it with the dense-output polynomial and isolates every real
//! root inside a step, so that no crossing is missed.

/// What a zero of a guard means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum GuardKind {
    /// A switching surface of a discontinuous field: crossing, sliding, sticking.
    Switching,
    /// A kink of a continuous field: restart the integration there.
    Kink,
    /// Stop the run there.
    Terminal,
    /// Log the zero only.
    Observer,
}

/// Which sign changes count (for terminal and observer guards; switching
/// surfaces and kinks react to both directions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Direction {
    /// Both directions.
    Any,
    /// From negative to positive.
    Rising,
    /// From positive to negative.
    Falling,
}

impl Direction {
    /// Does a change from side `from` to side `to` (±1) count?
    pub(crate) fn admits(self, from: f64, to: f64) -> bool {
        match self {
            Direction::Any => from != to,
            Direction::Rising => from < 0.0 && to > 0.0,
            Direction::Falling => from > 0.0 && to < 0.0,
        }
    }
}

/// The declaration of one guard.
#[derive(Debug, Clone, PartialEq)]
pub struct Guard {
    /// Name for the event log (e.g. `stick`, `sat_hi`).
    pub name: String,
    /// What a zero means.
    pub kind: GuardKind,
    /// Which sign changes count (terminal / observer guards).
    pub direction: Direction,
    /// For guards affine in the state, `h = Σ c_j x_j + d`: the sparse
    /// gradient `(j, c_j)`. `d` may depend on the mode but not on time.
    pub gradient: Option<Vec<(usize, f64)>>,
    /// A switching surface whose field on the surface is set-valued beyond
    /// the Filippov hull of the two sides (static friction `Fs > Fc`): the
    /// model reads [`Mode::is_sliding`](crate::Mode::is_sliding) and uses
    /// the sticking law while sliding.
    pub set_valued: bool,
    /// The surface's multiplier enters only the state components of its
    /// (affine) gradient: friction on its own block's velocity, say. When
    /// every sliding surface is independent, the sliding field costs 2 model
    /// evaluations however many surfaces slide (instead of k + 1 and a k×k
    /// solve): what makes long chains of contacts linear in their length.
    pub independent: bool,
}

impl Guard {
    fn new(name: impl Into<String>, kind: GuardKind) -> Self {
        Guard {
            name: name.into(),
            kind,
            direction: Direction::Any,
            gradient: None,
            set_valued: false,
            independent: false,
        }
    }

    /// A switching surface (discontinuous field).
    #[must_use]
    pub fn switching(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Switching)
    }

    /// A kink (continuous, non-smooth field).
    #[must_use]
    pub fn kink(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Kink)
    }

    /// A terminal event.
    #[must_use]
    pub fn terminal(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Terminal)
    }

    /// An observer event.
    #[must_use]
    pub fn observer(name: impl Into<String>) -> Self {
        Guard::new(name, GuardKind::Observer)
    }

    /// Declare the guard affine in the state with this sparse gradient.
    #[must_use = "the guard is returned, not changed in place"]
    pub fn affine(mut self, gradient: Vec<(usize, f64)>) -> Self {
        self.gradient = Some(gradient);
        self
    }

    /// Count only the given direction of sign change.
    #[must_use = "the guard is returned, not changed in place"]
    pub fn direction(mut self, d: Direction) -> Self {
        self.direction = d;
        self
    }

    /// Mark the surface as carrying a set-valued (sticking) law.
    #[must_use = "the guard is returned, not changed in place"]
    pub fn set_valued(mut self) -> Self {
        self.set_valued = true;
        self
    }

    /// Declare that the surface's multiplier only enters the state
    /// components of its affine gradient (see [`Guard::independent`]).
    #[must_use = "the guard is returned, not changed in place"]
    pub fn independent(mut self) -> Self {
        self.independent = true;
        self
    }
}

//! The built-in model catalogue used by the `filippov` CLI: each model with
//! its parameters (defaults, units), its state names and a default initial
//! state, runnable under any method and switching semantics without knowing
//! its state dimension at compile time.

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::Dim;

use crate::CliError;
use filippov::Method;
use filippov::Options;
use filippov::{DynModel, Model, State};
use filippov::{RunError, SetupError, SolveError};
// re-exported: the catalogue's models, where the CLI's users look for them
use filippov::Solution;
use filippov::solve_stiff;
use filippov_problems::{Backlash2, BouncingBall, CoulombOscillator, ImpactOscillator, SlidingModeController};
pub use filippov_problems::{Pendulum, RelayFeedback, StribeckBelt, TwoMassBelt, WorkedModel};

/// The valid values of a catalogue parameter (always finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Any finite value.
    Any,
    /// `v > 0` (a mass, a length, a stiffness).
    Positive,
    /// `v >= 0` (a damping, a friction force, a decay rate).
    NonNegative,
    /// `lo <= v <= hi`.
    Closed(f64, f64),
}

impl Range {
    /// Is `v` valid?
    pub fn contains(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Range::Any => true,
                Range::Positive => v > 0.0,
                Range::NonNegative => v >= 0.0,
                Range::Closed(lo, hi) => (lo..=hi).contains(&v),
            }
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use crate::output::num;
        match self {
            Range::Any => write!(f, "finite"),
            Range::Positive => write!(f, "> 0"),
            Range::NonNegative => write!(f, ">= 0"),
            Range::Closed(lo, hi) => write!(f, "in [{}, {}]", num(*lo), num(*hi)),
        }
    }
}

/// One parameter of a catalogue model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub default: f64,
    pub unit: &'static str,
    pub doc: &'static str,
    /// The values for which the model means something.
    pub range: Range,
}

const fn p(name: &'static str, default: f64, unit: &'static str, doc: &'static str) -> Param {
    Param { name, default, unit, doc, range: Range::Any }
}

const fn pos(name: &'static str, default: f64, unit: &'static str, doc: &'static str) -> Param {
    Param { name, default, unit, doc, range: Range::Positive }
}

const fn nonneg(name: &'static str, default: f64, unit: &'static str, doc: &'static str) -> Param {
    Param { name, default, unit, doc, range: Range::NonNegative }
}

/// The parameters and states the mass–spring–friction entries share.
const MASS: Param = pos("m", 1.0, "kg", "mass");
const STIFFNESS: Param = pos("k", 1.0, "N/m", "stiffness");
const STATIC_FRICTION: Param = nonneg("Fs", f64::NAN, "N", "static friction (default: Fc)");
const POSITION_VELOCITY: &[&str] = &["x", "xdot"];

/// A catalogue entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    pub name: &'static str,
    pub doc: &'static str,
    pub params: &'static [Param],
    pub states: &'static [&'static str],
    pub init: &'static [f64],
    pub t_end: f64,
    /// Its nonsmoothness is impacts (reset guards), which every switching
    /// semantics keeps: there is nothing for `compare` to regularize.
    pub impacts: bool,
}

/// The catalogue.
pub const CATALOGUE: &[Entry] = &[
    Entry {
        name: "lesson",
        doc: "m x'' + c x' + k x + k3 x^3 + F(x') = b sat(u(t); umax), u = a1 sin t + a3 sin 3t; Coulomb friction Fc (static Fs)",
        params: &[
            MASS,
            nonneg("c", 0.4, "N s/m", "viscous damping"),
            p("k", 4.0, "N/m", "linear stiffness"),
            p("k3", 8.0, "N/m^3", "cubic stiffness"),
            nonneg("Fc", 0.8, "N", "kinetic (Coulomb) friction"),
            STATIC_FRICTION,
            pos("vs", 0.02, "m/s", "tanh smoothing velocity: the width of --semantics tanh (without :EPS)"),
            p("b", 1.0, "N", "input gain"),
            pos("umax", 1.5, "-", "saturation limit of the input"),
            p("a1", 1.2, "-", "input amplitude at 1 rad/s"),
            p("a3", 0.3, "-", "input amplitude at 3 rad/s"),
        ],
        states: POSITION_VELOCITY,
        init: &[0.4, 0.0],
        t_end: 20.0,
        impacts: false,
    },
    Entry {
        name: "coulomb",
        doc: "m x'' + c x' + k x + F(x' - vb) = 0: Coulomb friction (kinetic Fc, static Fs) against a belt at vb",
        params: &[
            MASS,
            STIFFNESS,
            nonneg("c", 0.0, "N s/m", "viscous damping"),
            nonneg("Fc", 0.1, "N", "kinetic friction"),
            STATIC_FRICTION,
            p("vb", 0.0, "m/s", "belt speed"),
        ],
        states: POSITION_VELOCITY,
        init: &[1.0, 0.0],
        t_end: 20.0,
        impacts: false,
    },
    Entry {
        name: "stribeck-belt",
        doc: "m x'' + k x = -sgn(g) Fs/(1 + delta |g|), g = x' - vb: Stribeck friction on a belt, static bound Fs",
        params: &[
            MASS,
            STIFFNESS,
            p("vb", 0.2, "m/s", "belt speed"),
            nonneg("Fs", 1.0, "N", "static friction (and friction at zero slip)"),
            nonneg("delta", 3.0, "s/m", "Stribeck decay (negative: Fs/(1 + delta |g|) is singular)"),
        ],
        states: POSITION_VELOCITY,
        init: &[0.0, 0.2],
        t_end: 40.0,
        impacts: false,
    },
    Entry {
        name: "belt2",
        doc: "two blocks on a belt at vb (issue 16's stick-slip study): m1 x1'' = -k1 x1 - kc (x1 - x2) - c u1 - F(u1), m2 x2'' = -kc (x2 - x1) - c u2 - F(u2), u = x' - vb (states: velocities relative to the belt, so 0 is both stuck)",
        params: &[
            pos("m1", 1.0, "kg", "mass of block 1"),
            pos("m2", 0.5, "kg", "mass of block 2"),
            pos("k1", 1.0, "N/m", "spring from the wall to block 1"),
            nonneg("kc", 2.0, "N/m", "coupling spring between the blocks"),
            nonneg("c", 0.1, "N s/m", "viscous damping relative to the belt"),
            nonneg("Fc", 0.5, "N", "kinetic friction"),
            nonneg("Fs", 1.0, "N", "static friction"),
            p("vb", 0.5, "m/s", "belt speed"),
        ],
        states: &["x1", "u1", "x2", "u2"],
        init: &[0.0, 0.0, 0.0, 0.0],
        t_end: 300.0,
        impacts: false,
    },
    Entry {
        name: "relay",
        doc: "relay feedback x' = A x - b sgn(x1) (Johansson et al.), A = [[-(2 xi w + 1), 1, 0], [-(2 xi w + w^2), 0, 1], [-w^2, 0, 0]], b = (1, -2 sigma, 1)",
        params: &[
            nonneg("xi", 0.05, "-", "damping ratio"),
            pos("omega", 10.0, "rad/s", "natural frequency"),
            p("sigma", -1.0, "-", "zero of the input vector"),
        ],
        states: &["x1", "x2", "x3"],
        init: &[0.1, 0.0, 0.0],
        t_end: 10.0,
        impacts: false,
    },
    Entry {
        name: "smc",
        doc: "sliding-mode controller x1' = x2, x2' = -k sgn(x2 + c x1)",
        params: &[pos("k", 1.0, "m/s^2", "control authority"), pos("c", 1.0, "1/s", "surface slope")],
        states: &["x1", "x2"],
        init: &[1.0, 0.0],
        t_end: 8.0,
        impacts: false,
    },
    Entry {
        name: "pendulum",
        doc: "theta'' + (d/m) theta' + (g/l) sin theta = 0 (smooth)",
        params: &[
            pos("g", 9.81, "m/s^2", "gravity"),
            pos("l", 1.0, "m", "length"),
            nonneg("d", 0.0, "1/s", "damping per unit mass"),
        ],
        states: &["theta", "omega"],
        init: &[1.0, 0.0],
        t_end: 10.0,
        impacts: false,
    },
    Entry {
        name: "bouncing-ball",
        doc: "x'' = -g in flight, v+ = -e v- at each impact on the floor x = 0 (a unilateral contact): the impacts accumulate at t1 (1 + e)/(1 - e) (Zeno), then the ball rests on the floor",
        params: &[
            pos("g", 9.81, "m/s^2", "gravity"),
            Param { range: Range::Closed(0.0, 1.0), ..p("e", 0.7, "-", "coefficient of restitution") },
            nonneg("h0", 2.0, "m", "drop height: the initial x (unless --init x=...)"),
        ],
        states: &["x", "v"],
        init: &[2.0, 0.0],
        t_end: 5.0,
        impacts: true,
    },
    Entry {
        name: "impact-oscillator",
        doc: "m x'' + c x' + k x = F cos(omega t) against a rigid stop at x = d, v+ = -e v- at each impact (the gap d - x a unilateral contact); undamped, a period-1 orbit in closed form",
        params: &[
            MASS,
            nonneg("c", 0.0, "N s/m", "viscous damping"),
            STIFFNESS,
            p("F", 2.0, "N", "forcing amplitude"),
            pos("omega", 2.5, "rad/s", "forcing frequency"),
            p("d", 0.1, "m", "position of the stop"),
            Param { range: Range::Closed(0.0, 1.0), ..p("e", 0.8, "-", "coefficient of restitution") },
        ],
        states: &["x", "v"],
        init: &[0.0, 0.0],
        t_end: 60.0,
        impacts: true,
    },
    Entry {
        name: "backlash",
        doc: "two inertias through a play |x1 - x2| <= b: m1 x1'' = F cos(omega t) - k1 x1 - c v1, m2 x2'' = -k2 x2 - c v2, colliding at either end with restitution e on v1 - v2 (momentum kept)",
        params: &[
            pos("m1", 1.0, "kg", "mass of the driven body"),
            pos("m2", 1.0, "kg", "mass of the load"),
            nonneg("k1", 1.0, "N/m", "spring from the ground to the driven body"),
            nonneg("k2", 1.0, "N/m", "spring from the ground to the load"),
            nonneg("c", 0.05, "N s/m", "viscous damping of each body"),
            p("F", 1.0, "N", "forcing amplitude on the driven body"),
            pos("omega", 1.3, "rad/s", "forcing frequency"),
            pos("b", 0.2, "m", "half the play"),
            Param { range: Range::Closed(0.0, 1.0), ..p("e", 0.5, "-", "coefficient of restitution") },
        ],
        states: &["x1", "v1", "x2", "v2"],
        init: &[0.0, 0.0, 0.0, 0.0],
        t_end: 60.0,
        impacts: true,
    },
];

/// The initial state of `entry` with the resolved `params`: its `init`,
/// with the components that a parameter sets (the bouncing ball's drop
/// height `h0` is its initial `x`). `--init` overrides it.
pub fn initial_state(entry: &Entry, params: &BTreeMap<&'static str, f64>) -> Vec<f64> {
    let mut x0 = entry.init.to_vec();
    if entry.name == "bouncing-ball" {
        if let Some(&h0) = params.get("h0") {
            x0[0] = h0;
        }
    }
    x0
}

/// Whether `x0` is a state the impact model `entry` can start from: on
/// the open side of each stop (the bouncing ball at `x ≥ 0`, the impact
/// oscillator at `x ≤ d`, the backlash's play `|x1 − x2| ≤ b`); every state
/// of the other models is.
///
/// # Errors
///
/// [`CliError::InfeasibleStart`] naming the violated stop.
pub fn check_start(entry: &Entry, params: &BTreeMap<&'static str, f64>, x0: &[f64]) -> Result<(), CliError> {
    let g = |name: &str| params.get(name).copied().unwrap_or(f64::NAN);
    let at = |i: usize| x0.get(i).copied().unwrap_or(f64::NAN);
    let n = crate::output::num;
    let why = match entry.name {
        "bouncing-ball" if at(0).is_nan() || at(0) < 0.0 => Some(format!("x = {} is below the floor x = 0", n(at(0)))),
        "impact-oscillator" if at(0).is_nan() || at(0) > g("d") => {
            Some(format!("x = {} is beyond the stop d = {}", n(at(0)), n(g("d"))))
        }
        "backlash" if (at(0) - at(2)).is_nan() || (at(0) - at(2)).abs() > g("b") => {
            Some(format!("the play x1 - x2 = {} is outside [-b, b], b = {}", n(at(0) - at(2)), n(g("b"))))
        }
        _ => None,
    };
    match why {
        Some(why) => Err(CliError::InfeasibleStart { name: entry.name.to_string(), why }),
        None => Ok(()),
    }
}

/// Look a model up by name.
pub fn entry(name: &str) -> Option<&'static Entry> {
    CATALOGUE.iter().find(|e| e.name == name)
}

/// The name of the parameter that is a model's default regularization
/// width: `--semantics tanh` without a width runs `tanh(h/vs)`.
pub const TANH_WIDTH_PARAM: &str = "vs";

/// The default width of `--semantics tanh` for `entry` with the resolved
/// `params`: its parameter [`TANH_WIDTH_PARAM`] if it declares one.
pub fn default_tanh_width(entry: &Entry, params: &BTreeMap<&'static str, f64>) -> Option<f64> {
    if entry.params.iter().any(|p| p.name == TANH_WIDTH_PARAM) { params.get(TANH_WIDTH_PARAM).copied() } else { None }
}

/// Resolved parameter values of an entry (defaults overridden by `set`).
pub fn resolve(entry: &Entry, set: &BTreeMap<String, f64>) -> Result<BTreeMap<&'static str, f64>, String> {
    for name in set.keys() {
        if !entry.params.iter().any(|p| p.name == name) {
            let known: Vec<&str> = entry.params.iter().map(|p| p.name).collect();
            return Err(format!("model '{}' has no parameter '{name}' (parameters: {})", entry.name, known.join(", ")));
        }
    }
    let mut out = BTreeMap::new();
    for prm in entry.params {
        let v = set.get(prm.name).copied().unwrap_or(prm.default);
        // a NaN default means "derived" (Fs defaults to Fc below)
        let derived = !set.contains_key(prm.name) && v.is_nan();
        if !derived && !prm.range.contains(v) {
            return Err(format!(
                "parameter {} = {} out of range: must be {} ({}, model '{}')",
                prm.name,
                crate::output::num(v),
                prm.range,
                prm.doc,
                entry.name
            ));
        }
        out.insert(prm.name, v);
    }
    // static friction defaults to kinetic
    if let (Some(fs), Some(&fc)) = (out.get("Fs").copied(), out.get("Fc")) {
        if fs.is_nan() {
            out.insert("Fs", fc);
        } else if fs < fc {
            return Err(format!(
                "static friction Fs = {} below kinetic Fc = {}: must be Fs >= Fc",
                crate::output::num(fs),
                crate::output::num(fc)
            ));
        }
    }
    Ok(out)
}

/// A finished (or failed) run of a catalogue model, with the state
/// dimension erased. Dereferences to its [`Solution`].
#[derive(Debug, Clone)]
pub struct Run {
    /// What was computed (all of it, or up to the error).
    pub solution: Solution<nalgebra::Dyn>,
    /// Wall-clock time of the run in seconds.
    pub wall_s: f64,
    /// The error that stopped the run early, if any (the rest is what was
    /// computed before it).
    pub error: Option<RunError>,
}

impl std::ops::Deref for Run {
    type Target = Solution<nalgebra::Dyn>;
    fn deref(&self) -> &Solution<nalgebra::Dyn> {
        &self.solution
    }
}

impl Run {
    fn from_solution<N: nalgebra::Dim>(sol: Solution<N>, wall_s: f64, error: Option<RunError>) -> Self
    where
        nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<N>,
    {
        Run { solution: sol.into_dyn(), wall_s, error }
    }
}

/// What a catalogue run is asked for, whichever model it runs.
struct Job<'a> {
    method: Method,
    t_end: f64,
    x0: &'a [f64],
    opts: &'a Options,
}

impl Job<'_> {
    fn run<M: Model>(&self, m: M) -> Result<Run, CliError>
    where
        nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<M::N> + nalgebra::allocator::Allocator<M::N, M::N>,
    {
        let Job { method, t_end, x0, opts } = *self;
        let n = m.dim().value();
        if x0.len() != n {
            return Err(SetupError::DimensionMismatch { what: "initial state", expected: n, got: x0.len() }.into());
        }
        let x = State::<M::N>::from_iterator_generic(m.dim(), nalgebra::U1, x0.iter().copied());
        let start = Instant::now();
        let r = solve_stiff(m, method, (0.0, t_end), x, opts);
        let wall = start.elapsed().as_secs_f64();
        Ok(match r {
            Ok(sol) => Run::from_solution(sol, wall, None),
            Err(SolveError::Setup(e)) => return Err(e.into()),
            Err(SolveError::Run(inc)) => {
                let inc = *inc;
                Run::from_solution(inc.solution, wall, Some(inc.error))
            }
        })
    }
}

/// Run a catalogue model.
pub fn run(
    entry: &Entry,
    params: &BTreeMap<&'static str, f64>,
    method: Method,
    t_end: f64,
    x0: &[f64],
    opts: &Options,
) -> Result<Run, CliError> {
    check_start(entry, params, x0)?;
    let g = |name: &str| params.get(name).copied().unwrap_or(f64::NAN);
    let job = Job { method, t_end, x0, opts };
    // The lesson model (the main job, `compare`) runs concrete: its field
    // inlines into the stages. Every other model runs behind `DynModel`, so
    // that the program links one engine per state dimension and method for
    // them instead of one per model (the CLI's build time), at +3 % of the
    // instructions of an event-driven run (measured in `DynModel`'s docs).
    match entry.name {
        "lesson" => {
            let mut m = WorkedModel::default();
            (m.m, m.c, m.k, m.k3) = (g("m"), g("c"), g("k"), g("k3"));
            (m.fc, m.fs, m.b, m.umax) = (g("Fc"), g("Fs"), g("b"), g("umax"));
            (m.a1, m.a3) = (g("a1"), g("a3"));
            job.run(m)
        }
        "coulomb" => job.run(DynModel::new(CoulombOscillator::new(g("m"), g("k"), g("c"), g("Fc"), g("Fs"), g("vb")))),
        "stribeck-belt" => job.run(DynModel::new(StribeckBelt::new(g("m"), g("k"), g("vb"), g("Fs"), g("delta")))),
        "belt2" => job.run(DynModel::new(TwoMassBelt::new(
            [g("m1"), g("m2")],
            g("k1"),
            g("kc"),
            g("c"),
            g("Fc"),
            g("Fs"),
            g("vb"),
        ))),
        "relay" => job.run(DynModel::new(RelayFeedback::new(g("xi"), g("omega"), g("sigma")))),
        "smc" => job.run(DynModel::new(SlidingModeController::new(g("k"), g("c")))),
        "pendulum" => job.run(DynModel::new(Pendulum { g: g("g"), l: g("l"), d: g("d") })),
        "bouncing-ball" => job.run(DynModel::new(BouncingBall::new(g("g"), g("e")))),
        "impact-oscillator" => {
            job.run(DynModel::new(ImpactOscillator::new(g("m"), g("c"), g("k"), g("F"), g("omega"), g("d"), g("e"))))
        }
        "backlash" => job.run(DynModel::new(Backlash2::new(
            [g("m1"), g("m2")],
            [g("k1"), g("k2")],
            g("c"),
            g("F"),
            g("omega"),
            g("b"),
            g("e"),
        ))),
        other => Err(CliError::UnknownModel { name: other.to_string() }),
    }
}

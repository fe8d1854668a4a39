//! # filippov
//!
//! Event-driven simulation of nonsmooth dynamical systems — Coulomb friction
//! and stick–slip, saturation, dead-zones, relays, quantizers, impacts — on
//! adaptive Runge–Kutta integrators with dense output.
//!
//! A [`Model`] writes its vector field once, reading `mode.sgn(g)` where the
//! physics has `sgn(h_g(t, x))`, and declares the guard functions `h_g` of its
//! switching surfaces in a [`Guards`] list that hands out typed handles
//! ([`GuardId`]). The run's [`Semantics`] says what `sgn` means:
//!
//! - [`Semantics::Exact`] (the default): the mode is frozen inside every step,
//!   so each step sees a smooth field at full order; zeros of the guards are
//!   found on the dense output, located to a few ulp and classified as
//!   Filippov says — a transversal crossing, entry into sliding (the convex
//!   combination of the two side fields; with static friction above kinetic,
//!   sticking), exit from sliding. No chattering, no tiny steps, and a held
//!   block does not creep.
//! - [`Semantics::Tanh`]`(ε)`: `sgn(h)` read as `tanh(h/ε)`, the regularized
//!   model, for side-by-side comparison; static friction keeps its bound
//!   `Fs` through a smooth stiction law
//!   ([`elements::coulomb_stiction_tanh`]), which a model's own law can
//!   reach through [`Mode::semantics`].
//! - [`Semantics::Naive`]: the live sign, as a plain ODE solver sees it.
//!
//! Hybrid models jump as well: a reset guard ([`Guard::reset`]) maps the
//! state and the model's discrete memory at its zero ([`Model::reset`]:
//! an impact with restitution, a relay that remembers its output), and a
//! unilateral contact ([`Guard::unilateral`]) closes after an accumulation
//! of impacts (Zeno, summed to its limit) and opens where its force changes
//! sign. The caller can act at events too ([`Run::modify`]).
//!
//! A block on a spring with Coulomb friction, released from rest, slides
//! back and forth and sticks once the spring can no longer overcome static
//! friction:
//!
//! ```
//! use filippov::nalgebra::{Const, SVector}; // the nalgebra filippov is built with
//! use filippov::{solve, EventKind, Guard, GuardId, Guards, Method, Mode, Model, Options};
//!
//! /// x'' + x = −F, F = 0.1·sgn(x') while slipping, |F| ≤ 0.1 while stuck.
//! struct Block { guards: Guards, slip: GuardId }
//!
//! impl Model for Block {
//!     type N = Const<2>;
//!     fn dim(&self) -> Const<2> { Const }
//!     fn rhs(&self, _t: f64, x: &SVector<f64, 2>, mode: &Mode, dx: &mut SVector<f64, 2>) {
//!         dx[0] = x[1];
//!         dx[1] = -x[0] - 0.1 * mode.sgn(self.slip);
//!     }
//!     fn guards(&self) -> Guards { self.guards.clone() }
//!     fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, 2>, _mode: &Mode) -> f64 {
//!         x[1] // the only guard: the velocity
//!     }
//! }
//!
//! let mut guards = Guards::new();
//! let slip = guards.add(Guard::switching("slip").affine(vec![(1, 1.0)]));
//! let block = Block { guards, slip };
//!
//! let opts = Options::default().rtol(1e-12).atol(1e-14);
//! let sol = solve(&block, Method::Dop853, (0.0, 40.0), SVector::from([1.05, 0.0]), &opts).unwrap();
//! // turning points every π, the amplitude losing 0.2 each; it sticks at 5π
//! let stick = sol.events.last().unwrap();
//! assert_eq!((stick.guard, stick.kind), (block.slip, EventKind::SlideBegin));
//! assert!((stick.t - 5.0 * std::f64::consts::PI).abs() < 1e-9);
//! assert!((sol.last().unwrap().1[0] + 0.05).abs() < 1e-9); // and stays put at x = −0.05
//! ```
//!
//! ## Where things are
//!
//! Every type is at the crate root (`filippov::Solution`, `filippov::RunError`,
//! ...); the only public module is [`elements`], a namespace of building
//! blocks. By topic:
//!
//! - the model: the [`Model`] trait, the [`Mode`] the field reads, guard
//!   declarations ([`Guard`], [`Guards`], [`GuardId`], [`GuardKind`],
//!   [`Direction`], [`Contact`]), closure models ([`ModelFn`]).
//! - [`elements`]: saturation, dead-zone, relay, hysteresis relay, friction
//!   and quantizer as plain functions and as blocks that declare their own
//!   guards.
//! - the run: [`Options`] (tolerances, step limits, output grid,
//!   [`Semantics`], event budgets), [`Method`], [`solve`] (explicit methods,
//!   any dimension) and [`solve_stiff`] (also the Rosenbrock methods
//!   [`Method::Ros4`] and [`Method::Rodas5P`]).
//! - the result: [`Solution`] (output points, dense output, the event log
//!   of [`Event`]s, counters in [`Stats`], CSV export).
//! - errors: [`SetupError`] (the run could not start), [`RunError`] (it
//!   stopped at a time `t`; the trajectory so far is kept in
//!   [`Incomplete`]), [`OutputError`]; [`SolveError`] is what `solve`
//!   returns, [`Error`](enum@Error) any of them.
//!
//! What the event engine guarantees — which zeros are never missed, to what
//! accuracy they are located — is stated in `docs/guarantees.md` of the
//! repository, with the tests that try to break each claim.
//!
//! ## Features
//!
//! - `csv` (default): CSV export of trajectories and event logs
//!   ([`Solution::write_csv`], [`Solution::write_events_csv`]); pulls in
//!   `csv` and `serde`. Without it the library depends on `nalgebra` and
//!   `thiserror` only.

#![warn(missing_docs)]
// clippy::pedantic is on for the library, with these exceptions:
#![warn(clippy::pedantic)]
#![allow(
    // tableau coefficients are written digit for digit as in Hairer's codes,
    // so that they can be checked against the source
    clippy::unreadable_literal,
    // numerical notation: t, x, h, f, k, θ as in the formulas they implement
    clippy::many_single_char_names,
    // exact comparisons are intended: sides ±1, exact zeros, representable times
    clippy::float_cmp,
    // counts (steps, events, points: far below 2^52) used in formulas
    clippy::cast_precision_loss,
    // the stage-combination kernels of the step loop; inlining them across
    // the generic dimension keeps the loop free of calls
    clippy::inline_always
)]

// The rule for paths: every public type, function and constant is at the
// crate root and nowhere else; a module is public only when it is a
// namespace of its own (`elements`). The modules below are the crate's
// layers (docs/architecture.md, "Dependency rule"; checked by
// `tests::layering` below).
mod display;
pub mod elements;
mod error;
mod events;
mod integration;
mod method;
mod model;
mod options;
mod outcome;
mod reverse;
mod run;
mod solution;
mod solve;
mod sweep;

/// The `nalgebra` this crate is built with (states are its vectors): use it
/// as `filippov::nalgebra` so that the versions always match.
pub use nalgebra;

pub use error::{Error, OutputError, RunError, SetupError};
pub use integration::Stats;
pub use method::{Method, UnknownMethod};
pub use model::{Contact, Direction, DynModel, Guard, GuardId, GuardKind, Guards, Mode, Model, State};
pub use model::{ModelFn, NoGuard, NoJacobian, NoReset};
pub use options::{AUTO_EVENT_STATE_MAX, CHATTER_WINDOW, MAX_GRID_POINTS, MAX_RESOLUTION_SAMPLES};
pub use options::{EventStates, Options, Repelling, Semantics, Tolerance};
pub use outcome::{SolveError, SolveResult};
pub use run::{Advance, Control, Run};
pub use solution::{Comparison, ComparisonSpec, Crossing, Event, EventKind, Extrema, ModeAt, Period, Side, Stuck};
pub use solution::{Ending, Incomplete, MAX_STORED_VALUES, Solution, StopReason, write_atomic};
pub use solution::{compare, detect_period, fraction_of};
pub use solve::{solve, solve_stiff};
pub use sweep::{
    Failure, GridError, MAX_SWEEP_POINTS, Measure, Panicked, Section, Summary, Sweep, cartesian, linspace, sweep,
};

// The README's and the guide's examples are compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

#[cfg(doctest)]
#[doc = include_str!("../docs/guide.md")]
struct GuideDoctests;

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::path::Path;

    /// The crate's layers (docs/architecture.md, "Dependency rule"): a
    /// module may use only modules of a lower layer, so the leaves (layer
    /// 0) use none and the module graph has no cycle.
    const LAYERS: &[(&str, u8)] = &[
        ("display", 0),
        ("method", 0),
        ("model", 0),
        ("error", 1),
        ("options", 2),
        ("elements", 3),
        ("integration", 3),
        ("solution", 4),
        ("outcome", 5),
        ("events", 6),
        ("reverse", 6),
        ("run", 7),
        ("solve", 8),
        ("sweep", 9),
    ];

    fn rs_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                rs_files(&path, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }

    /// The crate modules a line of code names: `crate::module::…`, or a
    /// crate-root item (`crate::Name`, `crate::{A, B}`) through the
    /// re-exports of lib.rs (`roots`).
    fn named_modules(line: &str, roots: &BTreeMap<String, String>) -> Vec<String> {
        let mut found = Vec::new();
        for (k, _) in line.match_indices("crate::") {
            let rest = &line[k + "crate::".len()..];
            let names: Vec<&str> = match rest.strip_prefix('{') {
                Some(list) => list.split('}').next().unwrap_or("").split(',').collect(),
                None => vec![rest],
            };
            for name in names {
                let ident: String = name.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                if ident.is_empty() {
                    continue;
                }
                found.push(roots.get(&ident).cloned().unwrap_or(ident));
            }
        }
        found
    }

    #[test]
    fn layering() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let layer: BTreeMap<&str, u8> = LAYERS.iter().copied().collect();
        // crate-root names → the module that defines them
        let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
        let mut roots = BTreeMap::new();
        for line in lib.lines().filter_map(|l| l.strip_prefix("pub use ")) {
            let Some((module, items)) = line.trim_end_matches(';').split_once("::") else { continue };
            for item in items.trim_matches(|c| c == '{' || c == '}').split(',') {
                roots.insert(item.trim().to_string(), module.to_string());
            }
        }
        let mut files = Vec::new();
        rs_files(&src, &mut files);
        let mut violations = Vec::new();
        for file in files {
            let rel = file.strip_prefix(&src).unwrap();
            let Some(first) = rel.iter().next().and_then(|c| c.to_str()) else { continue };
            let module = first.trim_end_matches(".rs");
            if module == "lib" {
                continue;
            }
            let Some(&own) = layer.get(module) else {
                violations.push(format!("{}: module `{module}` has no layer in LAYERS", rel.display()));
                continue;
            };
            let text = std::fs::read_to_string(&file).unwrap();
            // unit tests (at the end of a file) may use anything
            let code = text.split("#[cfg(test)]\nmod tests").next().unwrap_or("");
            for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
                for used in named_modules(line, &roots) {
                    match layer.get(used.as_str()) {
                        _ if used == module => {}
                        Some(&l) if l < own => {}
                        _ => violations.push(format!("{}: `{module}` uses `{used}`: {}", rel.display(), line.trim())),
                    }
                }
            }
        }
        assert!(violations.is_empty(), "layering violations:\n{}", violations.join("\n"));
    }
}

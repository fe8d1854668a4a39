//! # filippov
//!
//! Event-driven simulation of nonsmooth dynamical systems — Coulomb friction
//! and stick–slip, saturation, dead-zones, relays, quantizers — on top of
//! adaptive Runge–Kutta integrators with dense output.
//!
//! ```
//! use filippov::{solve, Method, Options};
//! use filippov_problems::LessonTanh;
//! use filippov::nalgebra::SVector; // the nalgebra filippov is built with
//!
//! // The lesson's worked example with the lesson's scipy settings.
//! let model = LessonTanh::default();
//! let opts = Options::default().rtol(1e-7).atol(1e-9).max_step(0.01);
//! let sol = solve(&model, Method::Dopri5, (0.0, 20.0), SVector::from(LessonTanh::X0), &opts).unwrap();
//! assert_eq!(sol.names, ["x", "xdot"]);
//! assert!(sol.stats.steps >= 2000); // max_step = 0.01 over 20 s
//! let mut csv = Vec::new();
//! sol.write_csv_to(&mut csv).unwrap();
//! assert!(csv.starts_with(b"t,x,xdot\n"));
//! ```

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

pub mod display;
pub mod elements;
pub mod error;
mod events;
mod integration;
pub mod model;
pub mod options;
pub mod solution;
mod solve;

/// The `nalgebra` this crate is built with (states are its vectors): use it
/// as `filippov::nalgebra` so that the versions always match.
pub use nalgebra;

pub use error::{Error, OutputError, RunError, SetupError, SolveError};
pub use integration::Method;
pub use integration::Stats;
pub use model::{Direction, Guard, GuardId, GuardKind, Guards, Mode, Model, State};
pub use options::{EventStates, Options, Repelling, Semantics, Tolerance};
pub use solution::log::{Event, EventKind, Side};
pub use solution::{Incomplete, Solution, SolveResult};
pub use solve::{solve, solve_stiff};

// The README's and the guide's examples are compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

#[cfg(doctest)]
#[doc = include_str!("../docs/guide.md")]
struct GuideDoctests;

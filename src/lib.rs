//! # filippov
//!
//! Event-driven simulation of nonsmooth dynamical systems — Coulomb friction
//! and stick–slip, saturation, dead-zones, relays, quantizers — on top of
//! adaptive Runge–Kutta integrators with dense output.
//!
//! This release holds the smooth core: the [`Model`] trait, the methods
//! ([`Method::Rk4`], [`Method::Dopri5`], [`Method::Dop853`]) with error
//! control and dense output, the step-by-step [`Integrator`] that the event
//! engine drives, and the [`Solution`] with grid output and CSV export.
//!
//! ```
//! use filippov::{solve, Method, Options, problems::LessonTanh};
//! use nalgebra::SVector;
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

pub mod catalogue;
pub mod compare;
mod controller;
pub mod dense;
pub mod display;
pub mod elements;
mod engine;
pub mod error;
pub mod event_log;
pub mod guard;
pub mod integrator;
pub mod lab;
pub mod method;
pub mod model;
pub mod options;
pub mod plot;
pub mod problems;
pub mod solution;
pub mod solve;
mod switched;

pub use dense::DenseStep;
pub use error::Error;
pub use event_log::{Event, EventKind, Side};
pub use guard::{Direction, Guard, GuardKind};
pub use integrator::Integrator;
pub use method::{Dop853, Dopri5, Method, Rk4, Scheme};
pub use model::{Mode, Model, State};
pub use options::{EventStates, Options, Repelling, Switching, Tolerance};
pub use solution::{Incomplete, Solution, Stats};
pub use solve::{SolveResult, solve};

// The README's and the guide's examples are compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

#[cfg(doctest)]
#[doc = include_str!("../docs/guide.md")]
struct GuideDoctests;

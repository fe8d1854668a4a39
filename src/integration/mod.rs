//! Integration: the Runge–Kutta methods, the step-size controller, the dense
//! output of one step, and the integrator that takes one accepted step at a
//! time. Knows nothing of guards or events: the event engine drives it with
//! the mode frozen inside each step.

pub(crate) mod controller;
pub(crate) mod dense;
pub(crate) mod integrator;
pub(crate) mod method;
mod stats;

pub use stats::Stats;

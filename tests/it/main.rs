//! The library's integration tests, in one test binary (one link of the
//! generic engine), one module per subject. Run a subject alone with e.g.
//! `cargo test --release --test it detection::`.

#[macro_use]
mod common;

mod allocations;
mod analysis;
mod api;
mod attack_hybrid;
mod attack_perf;
mod attack_stiff;
mod attack_zeno;
mod backward;
mod chains;
mod chatter_and_sweep_edges;
mod classification;
mod convergence;
mod declarations;
mod dense_output;
mod detection;
mod elements;
mod friction;
mod guards;
mod impact_oscillator;
mod impacts;
mod invariance;
mod lesson_reference;
mod location;
mod memory;
mod misuse;
mod outputs;
mod progress;
mod properties;
mod resets;
mod run_errors;
mod setup_errors;
mod sliding;
mod solution;
mod stepping;
mod stepping_edges;
mod stiff;
mod sweep;

//! The command-line program's integration tests, in one test binary, one
//! module per subject.

mod commands;
mod fuzz;
mod impacts;
mod lesson_lab;
mod outputs;
mod plots;
mod sweep;

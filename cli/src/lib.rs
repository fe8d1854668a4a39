//! The `filippov` command line as a library: the model catalogue, the
//! ideal-vs-regularized comparison (the main job), SVG plots and the
//! worked model's computational lab. The binary (`src/main.rs`) parses the
//! command line and calls these.

pub mod catalogue;
pub mod compare;
pub mod error;
pub mod lab;
pub mod output;
pub mod plot;
pub mod sweep;

pub use error::CliError;

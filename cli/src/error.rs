//! The command line's errors: the library's, and a model the catalogue
//! does not have.

use filippov::{OutputError, RunError, SetupError};

/// Why a catalogue run or a comparison failed.
#[derive(Debug, Clone, PartialEq)]
pub enum CliError {
    /// An error of the library (setup, run or output).
    Filippov(filippov::Error),
    /// A catalogue run was asked for a model the catalogue does not have.
    UnknownModel { name: String },
    /// `compare` was asked for a model it has nothing to compare on (no
    /// switching surface that a regularization would change).
    NotComparable { name: String, why: &'static str },
    /// An impact model started on the far side of its stop (a ball below
    /// the floor, a play wider than its gap): no motion of the model
    /// starts there.
    InfeasibleStart { name: String, why: String },
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Filippov(e) => e.fmt(f),
            CliError::UnknownModel { name } => write!(f, "unknown model '{name}'"),
            CliError::NotComparable { name, why } => write!(f, "cannot compare model '{name}': {why}"),
            CliError::InfeasibleStart { name, why } => write!(f, "model '{name}' cannot start there: {why}"),
        }
    }
}

impl std::error::Error for CliError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            // transparent: the library error's own source
            CliError::Filippov(e) => e.source(),
            CliError::UnknownModel { .. } | CliError::NotComparable { .. } | CliError::InfeasibleStart { .. } => None,
        }
    }
}

impl From<filippov::Error> for CliError {
    fn from(e: filippov::Error) -> Self {
        CliError::Filippov(e)
    }
}

impl From<SetupError> for CliError {
    fn from(e: SetupError) -> Self {
        CliError::Filippov(e.into())
    }
}

impl From<RunError> for CliError {
    fn from(e: RunError) -> Self {
        CliError::Filippov(e.into())
    }
}

impl From<OutputError> for CliError {
    fn from(e: OutputError) -> Self {
        CliError::Filippov(e.into())
    }
}

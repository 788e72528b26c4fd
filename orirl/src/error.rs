//! The one error type of the crate: every failure on user data is one of these, never a panic.
use thiserror::Error;

/// Errors of the ORIRL engine.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// Inference was asked to learn from no sessions at all.
    #[error("no sessions to learn from")]
    NoSessions,
    /// An observation or request names a task that is not in the task list.
    #[error("unknown task `{0}`")]
    UnknownTask(String),
    /// A log or state names an option that is not in the catalogue.
    #[error("unknown option `{0}`")]
    UnknownOption(String),
    /// A group name that is not one of the eight groups.
    #[error("unknown group `{0}`")]
    UnknownGroup(String),
    /// A variant name other than `standing` / `non_standing`.
    #[error("unknown variant `{0}`")]
    UnknownVariant(String),
    /// A setting, task, catalogue or input value is out of range; `field` names it.
    #[error("invalid {field}: {reason}")]
    Invalid {
        /// The offending field.
        field: String,
        /// Why it is invalid.
        reason: String,
    },
    /// The QP solver did not reach a solution (status as Clarabel reports it).
    #[error("QP solver failed: {status} at constraint-generation iteration {iteration}")]
    Solver {
        /// Clarabel's status, e.g. `MaxIterations`.
        status: String,
        /// Constraint-generation iteration (0-based) at which it failed.
        iteration: usize,
    },
}

impl Error {
    /// Shorthand for the `Invalid` variant.
    pub fn invalid(field: &str, reason: impl Into<String>) -> Error {
        Error::Invalid {
            field: field.to_string(),
            reason: reason.into(),
        }
    }
}

/// `Result` with this crate's [`Error`](enum@Error).
pub type Result<T, E = Error> = std::result::Result<T, E>;

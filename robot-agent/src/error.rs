//! The agent's fatal errors and the process exit code each one maps to.
//!
//! Exit codes are part of the agent's interface (a supervisor such as systemd decides from them
//! whether restarting can help), so each fatal condition has its own, listed in the README.
use std::path::PathBuf;

/// Documented process exit codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Exit {
    /// Done: the requested sessions ran and the outbox is empty.
    Ok = 0,
    /// An unexpected failure (a bug, or an I/O error outside the data directory).
    Internal = 1,
    /// Bad command line (clap's own code).
    Usage = 2,
    /// The server URL is malformed or not http(s).
    BadServerUrl = 3,
    /// No token was given, or the token file cannot be read.
    NoToken = 4,
    /// The server refused the token (401 or 403).
    TokenRefused = 5,
    /// The data directory cannot be created, read or written.
    DataDir = 6,
    /// Another agent holds the data directory.
    DataDirLocked = 7,
    /// The configuration file or the simulated patient's traits are invalid.
    BadConfig = 8,
    /// The run finished, but logs are still queued because the server could not be reached in
    /// time; they are kept on disk and sent by the next run.
    Queued = 75,
}

impl Exit {
    /// The numeric code.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// A condition that stops the agent.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// See [`Exit::BadServerUrl`].
    #[error("bad server URL `{url}`: {reason}")]
    BadServerUrl {
        /// The URL as given.
        url: String,
        /// What is wrong with it.
        reason: String,
    },
    /// See [`Exit::NoToken`].
    #[error("no robot token: {0}")]
    NoToken(String),
    /// See [`Exit::TokenRefused`].
    #[error(
        "the server refused the robot token (HTTP {status}): {message}; check ROBOTA_TOKEN / the token file, or re-register the robot"
    )]
    TokenRefused {
        /// 401 or 403.
        status: u16,
        /// The server's explanation.
        message: String,
    },
    /// See [`Exit::DataDir`].
    #[error("data directory {}: {source}", path.display())]
    DataDir {
        /// The directory or file at fault.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// See [`Exit::DataDirLocked`].
    #[error("data directory {} is in use by another robot-agent", .0.display())]
    DataDirLocked(PathBuf),
    /// See [`Exit::BadConfig`].
    #[error("{0}")]
    BadConfig(String),
    /// See [`Exit::Queued`].
    #[error(
        "{0} session log(s) still queued: the server was not reachable; they will be sent on the next run"
    )]
    Queued(usize),
    /// See [`Exit::Internal`].
    #[error("{0}")]
    Internal(String),
}

impl AgentError {
    /// The exit code for this error.
    pub fn exit(&self) -> Exit {
        match self {
            AgentError::BadServerUrl { .. } => Exit::BadServerUrl,
            AgentError::NoToken(_) => Exit::NoToken,
            AgentError::TokenRefused { .. } => Exit::TokenRefused,
            AgentError::DataDir { .. } => Exit::DataDir,
            AgentError::DataDirLocked(_) => Exit::DataDirLocked,
            AgentError::BadConfig(_) => Exit::BadConfig,
            AgentError::Queued(_) => Exit::Queued,
            AgentError::Internal(_) => Exit::Internal,
        }
    }

    /// Wrap an I/O error on a data-directory path.
    pub fn data_dir(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        AgentError::DataDir {
            path: path.into(),
            source,
        }
    }
}

/// `Result` with [`AgentError`].
pub type Result<T, E = AgentError> = std::result::Result<T, E>;

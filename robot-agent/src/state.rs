//! What the agent remembers about its server between runs, for `status` and the heartbeat.
use std::fs;
use std::io;

use serde::{Deserialize, Serialize};
use time::OffsetDateTime;

use crate::datadir::DataDir;
use crate::durable;

/// `state.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    /// The last time the server answered a request successfully (2xx or 304).
    #[serde(default, with = "time::serde::rfc3339::option")]
    pub last_contact: Option<OffsetDateTime>,
    /// The last time a session log was acknowledged.
    #[serde(default, with = "time::serde::rfc3339::option")]
    pub last_upload: Option<OffsetDateTime>,
    /// The most recent failure, in words (cleared by the next success).
    #[serde(default)]
    pub last_error: Option<String>,
    /// Logs acknowledged by the server, over the agent's life.
    #[serde(default)]
    pub sessions_uploaded: u64,
    /// A plan the agent refused (its version and why), if the latest one was.
    #[serde(default)]
    pub refused_plan: Option<String>,
}

/// Read `state.json`; missing or unreadable state is the default (it is informational only).
pub fn load(dir: &DataDir) -> AgentState {
    fs::read(dir.state_file())
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default()
}

/// Write `state.json` atomically.
pub fn store(dir: &DataDir, state: &AgentState) -> io::Result<()> {
    let bytes = serde_json::to_vec_pretty(state).map_err(io::Error::other)?;
    durable::atomic_write(&dir.state_file(), &bytes)
}

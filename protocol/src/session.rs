//! Session logs uploaded by robots: `POST /api/v1/robot/sessions` (SPEC §5).
use serde::{Deserialize, Serialize};
use time::OffsetDateTime;
use uuid::Uuid;

/// One robot session with a patient, as the robot recorded it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionLog {
    /// Chosen by the robot; uploads are idempotent on it.
    pub session_id: Uuid,
    /// The goal the session ran under.
    pub goal_id: Uuid,
    /// The version of that goal the session ran under.
    pub goal_version: i64,
    /// The plan version the robot ran.
    pub plan_version: i64,
    /// When the session started (RFC 3339).
    #[serde(with = "time::serde::rfc3339")]
    pub started_at: OffsetDateTime,
    /// When the session ended (RFC 3339).
    #[serde(with = "time::serde::rfc3339")]
    pub ended_at: OffsetDateTime,
    /// Why the session ended.
    pub end_reason: EndReason,
    /// The activities performed, in order.
    pub activities: Vec<ActivityRecord>,
    /// Robot events such as the break prompt.
    #[serde(default)]
    pub events: Vec<SessionEvent>,
}

/// Why a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// Elapsed time reached the goal's session length.
    TimeBudget,
    /// The patient chose to stop (a `stop` choice in the MDP).
    PatientStopped,
    /// Cut off (crash, power loss, robot fault): not a patient choice.
    Aborted,
}

impl EndReason {
    /// The wire name, e.g. `time_budget`.
    pub fn as_str(self) -> &'static str {
        match self {
            EndReason::TimeBudget => "time_budget",
            EndReason::PatientStopped => "patient_stopped",
            EndReason::Aborted => "aborted",
        }
    }
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for EndReason {
    type Err = String;

    /// Parses the wire name.
    fn from_str(s: &str) -> Result<Self, String> {
        [
            EndReason::TimeBudget,
            EndReason::PatientStopped,
            EndReason::Aborted,
        ]
        .into_iter()
        .find(|r| r.as_str() == s)
        .ok_or_else(|| format!("unknown end reason `{s}`"))
    }
}

impl TryFrom<String> for EndReason {
    type Error = String;

    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

/// One activity the patient performed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActivityRecord {
    /// Option id such as `back.standing`.
    pub option: String,
    /// When the activity started (RFC 3339).
    #[serde(with = "time::serde::rfc3339")]
    pub started_at: OffsetDateTime,
    /// Measured seconds.
    pub duration_s: f64,
}

/// A robot event during the session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionEvent {
    /// What happened.
    pub kind: EventKind,
    /// When (RFC 3339).
    #[serde(with = "time::serde::rfc3339")]
    pub at: OffsetDateTime,
}

/// Kinds of robot events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The break prompt was shown.
    BreakPrompt,
    /// The greeting was given.
    Greet,
    /// The advice was presented.
    AdvicePresented,
    /// The farewell was given.
    Farewell,
}

/// The server's answer to an accepted upload.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SessionReceipt {
    /// The stored session.
    pub session_id: Uuid,
    /// `false` when this `session_id` had already been stored (idempotent re-upload).
    pub created: bool,
}

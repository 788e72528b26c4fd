//! The robot plan (`GET /api/v1/robot/plan`), on-demand ranking (`POST /api/v1/robot/rank`) and
//! the agent heartbeat.
use serde::{Deserialize, Serialize};
use uuid::Uuid;

use crate::graph::ExecutionGraph;

/// Everything a robot needs to run its next session, offline if need be.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Monotonic per patient; changes whenever goals or the current model change.
    pub plan_version: i64,
    /// The patient this plan belongs to.
    pub patient_id: Uuid,
    /// Today's goal, or `None` when the patient has no active goal (the robot idles).
    pub goal: Option<PlanGoal>,
    /// The compiled execution graph (validated by the server before publishing).
    pub graph: Option<ExecutionGraph>,
    /// Every option for the start state, best first.
    pub ranking: Vec<RankedOption>,
    /// The parameters needed to re-rank locally; `None` before any model exists.
    pub model: Option<PlanModel>,
    /// The activity catalogue the options come from.
    pub catalogue: Vec<CatalogueEntry>,
}

/// The goal a plan runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanGoal {
    /// Goal id.
    pub goal_id: Uuid,
    /// Goal version.
    pub goal_version: i64,
    /// Advice set key, e.g. `pelvic_tilt`.
    pub advice_set: String,
    /// Body-part groups the advice set targets.
    pub target_groups: Vec<String>,
    /// Advice text shown to the patient.
    pub advice_text: String,
    /// Session length in seconds.
    pub session_length_s: f64,
    /// Break prompt time in seconds.
    pub break_time_s: f64,
    /// Sessions per day the goal asks for.
    pub sessions_per_day: i64,
    /// Sessions already done today under this goal.
    pub sessions_done_today: i64,
    /// How the advice weighs in every ranking of this goal, the robot's own re-rankings too
    /// ([`crate::steering::steer`]). Absent (a server before steering): `advised_first`.
    #[serde(default)]
    pub steering: crate::Steering,
}

/// The learned model shipped to the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanModel {
    /// Model version number (per patient).
    pub model_version: i64,
    /// Estimator that produced it, e.g. `likelihood` or `max_margin`.
    pub estimator: String,
    /// Feature names, in the order of `theta` (SPEC §3).
    pub feature_names: Vec<String>,
    /// θ, one weight per feature name.
    pub theta: Vec<f64>,
    /// k for today's advice set.
    pub k: f64,
}

/// One catalogue option.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CatalogueEntry {
    /// Option id, `<group>.<variant>`.
    pub id: String,
    /// Body-part group.
    pub group: String,
    /// `standing` or `non_standing`.
    pub variant: String,
    /// Human-readable title.
    pub title: String,
    /// Instruction text for the patient.
    pub instructions: String,
    /// Optional media link.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub media_url: Option<String>,
}

/// An option with its score and reasons, in ranking order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RankedOption {
    /// Option id.
    pub option: String,
    /// Q-value of its best duration under θ + k·R.
    pub score: f64,
    /// Short reasons in words, largest contribution first.
    pub reasons: Vec<String>,
}

/// A session in progress, for ranking.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SessionState {
    /// Activities done so far, in order.
    pub activities: Vec<StateActivity>,
}

/// One activity done so far in a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateActivity {
    /// Option id.
    pub option: String,
    /// Measured seconds.
    pub duration_s: f64,
}

/// `POST /api/v1/robot/rank` body.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RankRequest {
    /// The current session state.
    pub state: SessionState,
}

/// `POST /api/v1/robot/rank` answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RankResponse {
    /// Plan version the ranking was made under.
    pub plan_version: i64,
    /// Every option, best first.
    pub ranking: Vec<RankedOption>,
}

/// `POST /api/v1/robot/heartbeat` body.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Heartbeat {
    /// The agent's version string.
    pub agent_version: String,
    /// The plan version the agent runs, if any.
    pub plan_version: Option<i64>,
    /// Sessions waiting in the agent's outbox.
    #[serde(default)]
    pub queued_sessions: u32,
}

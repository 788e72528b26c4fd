//! Domain newtypes parsed at the boundary, so handlers and the database see only valid values.
mod audit;
mod goal;
mod ids;
mod job;
mod role;
mod stored;
pub mod text;
pub mod timestamp;

pub use audit::{Action, ActorKind, Entity};
pub use goal::{GoalDraft, GoalSettings, GoalStatus, Steering};
pub use ids::{
    AdviceSetKey, CatalogueName, GoalId, JobId, OptionId, PatientId, RobotId, SessionId,
    SubmissionKey, TokenId, UserId, Username, group_names,
};
pub use job::{JobOutcome, JobReason, JobState};
pub use role::Role;
pub use timestamp::Timestamp;

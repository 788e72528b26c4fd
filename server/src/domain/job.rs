//! An inference job's lifecycle words, stored by name.
use serde::{Deserialize, Serialize};

/// Where a job stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    Queued,
    Running,
    Succeeded,
    Failed,
}

impl JobState {
    /// Whether the job will not change any more.
    pub fn is_finished(self) -> bool {
        matches!(self, JobState::Succeeded | JobState::Failed)
    }
}

/// What a finished job's model became.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobOutcome {
    /// The new model became current.
    Current,
    /// The shadow check kept the previous model.
    KeptPrevious,
    /// A stop cut the job off while a newer one for the patient was queued (state `failed`).
    Superseded,
    /// No session arrived since the newest model: nothing was refitted, no version stored (the
    /// job names that version).
    Unchanged,
}

/// Why a job was queued.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobReason {
    /// New uploads.
    Sessions,
    /// A therapist asked.
    OnDemand,
    /// Demo seeding.
    Demo,
}

/// `as_str` (the stored name) and `Display` for the job words.
macro_rules! names {
    ($t:ident { $($v:ident => $n:literal),* $(,)? }) => {
        impl $t {
            /// The stored name.
            pub fn as_str(self) -> &'static str {
                match self { $($t::$v => $n),* }
            }
        }
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

names!(JobState { Queued => "queued", Running => "running", Succeeded => "succeeded", Failed => "failed" });
names!(JobOutcome { Current => "current", KeptPrevious => "kept_previous", Superseded => "superseded", Unchanged => "unchanged" });
names!(JobReason { Sessions => "sessions", OnDemand => "on_demand", Demo => "demo" });

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stored_names_match_the_wire_names() {
        for s in [
            JobState::Queued,
            JobState::Running,
            JobState::Succeeded,
            JobState::Failed,
        ] {
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
        }
        for o in [
            JobOutcome::Current,
            JobOutcome::KeptPrevious,
            JobOutcome::Superseded,
        ] {
            assert_eq!(serde_json::to_value(o).unwrap(), o.as_str());
        }
        for r in [JobReason::Sessions, JobReason::OnDemand, JobReason::Demo] {
            assert_eq!(serde_json::to_value(r).unwrap(), r.as_str());
        }
    }
}

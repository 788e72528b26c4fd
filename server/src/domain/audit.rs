//! The audit log's vocabulary: who acted ([`ActorKind`]), what they did ([`Action`]) and to
//! what ([`Entity`]). Stored by name (`read`, `goal`, …); the names are the audit log's wire
//! format and never change once written.
use serde::{Deserialize, Serialize};

/// What kind of caller acted.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, sqlx::Type, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
#[sqlx(rename_all = "snake_case")]
pub enum ActorKind {
    /// A staff user (API token or page session).
    User,
    /// A robot (robot token).
    Robot,
    /// The server itself (demo seeding).
    System,
}

/// What was done.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, sqlx::Type, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
#[sqlx(rename_all = "snake_case")]
pub enum Action {
    /// Listed several.
    List,
    /// Read one.
    Read,
    /// Listed a goal's versions.
    ReadVersions,
    /// Read one version of a goal.
    ReadVersion,
    Create,
    Update,
    /// A goal's status changed (a new version).
    UpdateStatus,
    /// A patient record was archived (never deleted).
    Archive,
    /// A staff member was linked to a patient.
    Link,
    Unlink,
    /// A robot was registered for a patient.
    Register,
    Revoke,
    /// A robot uploaded a session.
    Upload,
    /// Demo data was seeded into an empty database.
    SeedDemo,
    /// A user replaced their password (a one-time one at first sign-in, or their own).
    ChangePassword,
    /// A record left the product in a standard form (`entity_id` names the format).
    Export,
}

/// What was read or changed.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, sqlx::Type, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
#[sqlx(rename_all = "snake_case")]
pub enum Entity {
    Patient,
    /// The links between a patient and staff.
    PatientStaff,
    Goal,
    Session,
    Robot,
    InferenceJob,
    Model,
    Plan,
    /// A caregiver or therapist report (`entity_id` names which).
    Report,
    /// The whole database (demo seeding).
    Database,
    /// A staff account (`entity_id` is the user's id).
    User,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_stored_words() {
        let json = serde_json::to_string(&(Action::UpdateStatus, Entity::InferenceJob)).unwrap();
        assert_eq!(json, r#"["update_status","inference_job"]"#);
    }
}

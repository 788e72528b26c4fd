//! The audit log's vocabulary: who acted ([`ActorKind`]), what they did ([`Action`]) and to
//! what ([`Entity`]). Stored by name (`read`, `goal`, …); the names are the audit log's wire
//! format and never change once written.
use serde::{Deserialize, Serialize};

/// What kind of caller acted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ActorKind {
    /// A staff user (API token or page session).
    User,
    /// A robot (robot token).
    Robot,
    /// The server itself (demo seeding).
    System,
}

/// What was done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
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
    /// An admin gave a user a new one-time password.
    ResetPassword,
    /// Downloaded several at once (the sessions CSV) or a record in a standard form (FHIR;
    /// `entity_id` names the format).
    Export,
    /// A catalogue option was retired: kept for history, no longer offered.
    Retire,
}

impl Action {
    /// Every action, for filters.
    pub const ALL: [Action; 18] = [
        Action::List,
        Action::Read,
        Action::ReadVersions,
        Action::ReadVersion,
        Action::Create,
        Action::Update,
        Action::UpdateStatus,
        Action::Archive,
        Action::Link,
        Action::Unlink,
        Action::Register,
        Action::Revoke,
        Action::Upload,
        Action::SeedDemo,
        Action::ChangePassword,
        Action::ResetPassword,
        Action::Export,
        Action::Retire,
    ];

    /// The stored name (`read`, `update_status`, …).
    pub fn name(self) -> String {
        stored_name(self)
    }
}

impl Entity {
    /// The stored name (`patient`, `inference_job`, …).
    pub fn name(self) -> String {
        stored_name(self)
    }
}

/// The name serde stores for a unit variant (one definition: the `rename_all` above).
fn stored_name(v: impl Serialize) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

/// What was read or changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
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
    /// An exercise option of a catalogue (`entity_id` is `catalogue/option`).
    CatalogueOption,
    /// An advice set (`entity_id` is its key).
    AdviceSet,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_stored_words() {
        let json = serde_json::to_string(&(Action::UpdateStatus, Entity::InferenceJob)).unwrap();
        assert_eq!(json, r#"["update_status","inference_job"]"#);
        assert_eq!(Action::ResetPassword.name(), "reset_password");
    }

    #[test]
    fn every_action_is_listed_once() {
        let names: std::collections::HashSet<String> =
            Action::ALL.iter().map(|a| a.name()).collect();
        assert_eq!(names.len(), Action::ALL.len());
        assert!(names.contains("export"));
    }
}

//! Authorisation by role and patient link (SPEC §7).
//!
//! Therapists and caregivers see only patients linked to them; for any other patient they get
//! 404, so they cannot learn it exists. Admins manage patients' records, staff links and robots
//! but do not read clinical data (goals, sessions): they get 403 there.
//!
//! This module holds the rule table; [`crate::service::PatientGuard`] applies it to a caller
//! and a patient.
use crate::db::users::User;
use crate::domain::Role;
use crate::error::{ApiError, Result};

/// What a caller wants to do with a patient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PatientAction {
    /// Read the patient record (name, birth date, notes, linked staff).
    ReadRecord,
    /// Edit or archive the record.
    EditRecord,
    /// Link or unlink staff.
    ManageLinks,
    /// Read goals, sessions and (later) reports.
    ReadClinical,
    /// Create or change goals.
    EditGoals,
    /// List the patient's robots.
    ReadRobots,
    /// Register or revoke robots.
    ManageRobots,
    /// Fetch the plan and upload sessions: robots only, never staff.
    RunSessions,
    /// Export the whole clinical record (FHIR): the patient's therapists only.
    ExportRecord,
    /// Read the model's workings: the robot plan with its scores and reasons, inference jobs,
    /// model versions and their quality. Therapists only: caregivers read the care report,
    /// which says the same in words.
    ReadDiagnostics,
}

/// Whether a role may do an action to a patient it is allowed to see.
pub fn role_allows(role: Role, action: PatientAction) -> bool {
    use PatientAction::*;
    match role {
        Role::Admin => matches!(
            action,
            ReadRecord | EditRecord | ManageLinks | ReadRobots | ManageRobots
        ),
        Role::Therapist => matches!(
            action,
            ReadRecord
                | EditRecord
                | ReadClinical
                | EditGoals
                | ReadRobots
                | ExportRecord
                | ReadDiagnostics
        ),
        Role::Caregiver => matches!(action, ReadRecord | ReadClinical | ReadRobots),
    }
}

/// 403 unless the user has the role.
pub fn require_role(user: &User, role: Role) -> Result<()> {
    if user.role() == role {
        Ok(())
    } else {
        Err(ApiError::forbidden(format!(
            "only a {} may do this",
            role.as_str()
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn caregivers_cannot_edit_goals_but_can_read_them() {
        assert!(role_allows(Role::Caregiver, PatientAction::ReadClinical));
        assert!(!role_allows(Role::Caregiver, PatientAction::EditGoals));
    }

    #[test]
    fn only_therapists_export_the_record() {
        assert!(role_allows(Role::Therapist, PatientAction::ExportRecord));
        assert!(!role_allows(Role::Caregiver, PatientAction::ExportRecord));
        assert!(!role_allows(
            Role::Caregiver,
            PatientAction::ReadDiagnostics
        ));
        assert!(role_allows(Role::Therapist, PatientAction::ReadDiagnostics));
        assert!(!role_allows(Role::Admin, PatientAction::ReadDiagnostics));
        assert!(!role_allows(Role::Admin, PatientAction::ExportRecord));
    }

    #[test]
    fn admins_manage_robots_but_do_not_read_clinical_data() {
        assert!(role_allows(Role::Admin, PatientAction::ManageRobots));
        assert!(!role_allows(Role::Admin, PatientAction::ReadClinical));
    }
}

//! Authorisation by role and patient link (SPEC §7).
//!
//! Therapists and caregivers see only patients linked to them; for any other patient they get
//! 404, so they cannot learn it exists. Admins manage patients' records, staff links and robots
//! but do not read clinical data (goals, sessions): they get 403 there.
use sqlx::SqliteConnection;

use crate::db;
use crate::db::patients::Patient;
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
            ReadRecord | EditRecord | ReadClinical | EditGoals | ReadRobots
        ),
        Role::Caregiver => matches!(action, ReadRecord | ReadClinical | ReadRobots),
    }
}

/// The patient, if `user` may do `action` to it: 404 when unknown or not linked, 403 when the
/// role may not.
pub async fn authorize_patient(
    conn: &mut SqliteConnection,
    user: &User,
    patient_id: &str,
    action: PatientAction,
) -> Result<Patient> {
    let patient = db::patients::get(conn, patient_id)
        .await?
        .ok_or(ApiError::NotFound)?;
    let role = user.role();
    if role != Role::Admin && !db::patients::is_linked(conn, patient_id, &user.id).await? {
        return Err(ApiError::NotFound);
    }
    if !role_allows(role, action) {
        return Err(ApiError::forbidden(format!(
            "a {} may not do this",
            role.as_str()
        )));
    }
    Ok(patient)
}

/// Authorise a read of a patient's clinical data and write its audit row: the opening of every
/// clinical read. `action` is `read` or `list`; `entity` what was read.
pub async fn read_clinical(
    conn: &mut SqliteConnection,
    user: &User,
    patient_id: &str,
    action: &str,
    entity: &str,
    entity_id: Option<&str>,
) -> Result<Patient> {
    let patient = authorize_patient(conn, user, patient_id, PatientAction::ReadClinical).await?;
    db::audit::record(
        conn,
        db::audit::Actor::User(&user.id),
        action,
        Some(patient_id),
        entity,
        entity_id,
    )
    .await?;
    Ok(patient)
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
    fn admins_manage_robots_but_do_not_read_clinical_data() {
        assert!(role_allows(Role::Admin, PatientAction::ManageRobots));
        assert!(!role_allows(Role::Admin, PatientAction::ReadClinical));
    }
}

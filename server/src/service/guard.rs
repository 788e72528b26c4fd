//! The authorised patient guard: the one place where "may this caller touch this patient's
//! data" is decided (SPEC §7) and where reads and changes of it are audited.
//!
//! A request obtains a guard once, from its caller and the patient: [`PatientGuard::staff`]
//! answers 404 for a patient that does not exist or is not linked to a therapist or caregiver
//! (so they cannot learn it exists); [`PatientGuard::robot`] is a robot's own patient. Service
//! functions then take `&PatientGuard`, check the role rule for what they do
//! ([`PatientGuard::allow`], 403) and write the audit row themselves
//! ([`PatientGuard::audit`]), so no handler or page can forget or misname one.
use sqlx::pool::PoolConnection;
use sqlx::{Any, AnyConnection, AnyPool, Transaction};

use super::audit::{self, Actor};
use crate::auth::access::{PatientAction, role_allows};
use crate::db;
use crate::db::patients::Patient;
use crate::db::robots::Robot;
use crate::db::users::User;
use crate::domain::{Action, Entity, PatientId, Role};
use crate::error::{ApiError, Result};

/// A caller's access to one patient, checked.
#[derive(Debug, Clone)]
pub struct PatientGuard {
    actor: Actor,
    /// `None` for a robot.
    role: Option<Role>,
    patient_id: PatientId,
    /// The record, loaded for staff (robots never read it).
    patient: Option<Patient>,
}

impl PatientGuard {
    /// A staff user's access: 404 when the patient is unknown, or (for a therapist or
    /// caregiver) not linked to them.
    pub async fn staff(
        conn: &mut AnyConnection,
        user: &User,
        patient_id: PatientId,
    ) -> Result<PatientGuard> {
        let patient = db::patients::get(conn, patient_id)
            .await?
            .ok_or(ApiError::NotFound)?;
        if user.role != Role::Admin && !db::patients::is_linked(conn, patient_id, user.id).await? {
            return Err(ApiError::NotFound);
        }
        Ok(PatientGuard {
            actor: Actor::User(user.id),
            role: Some(user.role),
            patient_id,
            patient: Some(patient),
        })
    }

    /// The opening of a read of a patient's data: a connection and the staff guard, obtained on
    /// it (API handlers and pages both start here).
    pub async fn open(
        pool: &AnyPool,
        user: &User,
        patient_id: PatientId,
    ) -> Result<(PoolConnection<Any>, PatientGuard)> {
        let mut conn = pool.acquire().await?;
        let guard = PatientGuard::staff(&mut conn, user, patient_id).await?;
        Ok((conn, guard))
    }

    /// The opening of a change to a patient's data: a write transaction (`BEGIN IMMEDIATE`), the
    /// staff guard obtained inside it, and the role rule for `action` (403).
    pub async fn write(
        pool: &AnyPool,
        user: &User,
        patient_id: PatientId,
        action: PatientAction,
    ) -> Result<(Transaction<'static, Any>, PatientGuard)> {
        let mut tx = db::begin_write(pool).await?;
        let guard = PatientGuard::staff(&mut tx, user, patient_id).await?;
        guard.allow(action)?;
        Ok((tx, guard))
    }

    /// A robot's access to its own patient (authentication already tied the two).
    pub fn robot(robot: &Robot) -> PatientGuard {
        PatientGuard {
            actor: Actor::Robot(robot.id),
            role: None,
            patient_id: robot.patient_id,
            patient: None,
        }
    }

    /// Whose data this is.
    pub fn patient_id(&self) -> PatientId {
        self.patient_id
    }

    /// The patient record (staff guards).
    pub fn patient(&self) -> Result<&Patient> {
        self.patient
            .as_ref()
            .ok_or_else(|| ApiError::forbidden("robots do not read patient records"))
    }

    /// Who is acting.
    pub fn actor(&self) -> Actor {
        self.actor
    }

    /// Whether the caller may do `action` to this patient.
    pub fn may(&self, action: PatientAction) -> bool {
        match self.role {
            Some(role) => role_allows(role, action),
            None => action == PatientAction::RunSessions,
        }
    }

    /// 403 unless the caller may do `action` to this patient.
    pub fn allow(&self, action: PatientAction) -> Result<()> {
        if self.may(action) {
            return Ok(());
        }
        Err(match self.role {
            Some(role) => ApiError::forbidden(format!("a {} may not do this", role.as_str())),
            None => ApiError::forbidden("robots may only run sessions"),
        })
    }

    /// 409 when the patient is archived: an archived record takes no new sessions and no goal
    /// changes (its data stays readable). Call it inside the write transaction.
    pub async fn require_not_archived(&self, conn: &mut AnyConnection) -> Result<()> {
        let archived = match &self.patient {
            Some(p) => p.archived_at.is_some(),
            None => db::patients::get(conn, self.patient_id)
                .await?
                .ok_or(ApiError::NotFound)?
                .archived_at
                .is_some(),
        };
        if archived {
            return Err(ApiError::Conflict {
                message: "the patient is archived: no new sessions or goal changes".into(),
                field: None,
            });
        }
        Ok(())
    }

    /// Writes the audit row for `action` on `entity` of this patient.
    pub async fn audit(
        &self,
        conn: &mut AnyConnection,
        action: Action,
        entity: Entity,
        entity_id: Option<String>,
    ) -> Result<()> {
        audit::record(
            conn,
            self.actor,
            action,
            Some(self.patient_id),
            entity,
            entity_id,
        )
        .await
    }

    /// The opening of a read: the role rule, then the audit row.
    pub async fn read(
        &self,
        conn: &mut AnyConnection,
        need: PatientAction,
        action: Action,
        entity: Entity,
        entity_id: Option<String>,
    ) -> Result<()> {
        self.allow(need)?;
        self.audit(conn, action, entity, entity_id).await
    }
}

//! The audit log's SQL: who read or changed which patient's data, and when. Rows are written
//! only through [`crate::service::audit`], which builds them from typed actors and enums.
use serde::Serialize;
use sqlx::SqliteConnection;

use crate::domain::{Action, ActorKind, Entity, PatientId, Timestamp};

/// One audit entry.
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct AuditEntry {
    pub id: String,
    pub at: Timestamp,
    pub actor_kind: ActorKind,
    pub actor_id: Option<String>,
    pub action: Action,
    pub patient_id: Option<PatientId>,
    pub entity: Entity,
    pub entity_id: Option<String>,
}

/// Appends an entry (its id and time are set here).
pub async fn insert(
    conn: &mut SqliteConnection,
    actor: (ActorKind, Option<String>),
    action: Action,
    patient_id: Option<PatientId>,
    entity: Entity,
    entity_id: Option<String>,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO audit_log (id, at, actor_kind, actor_id, action, patient_id, entity, entity_id) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(super::new_id())
    .bind(super::now())
    .bind(actor.0)
    .bind(actor.1)
    .bind(action)
    .bind(patient_id)
    .bind(entity)
    .bind(entity_id)
    .execute(conn)
    .await?;
    Ok(())
}

/// The latest entries, newest first, optionally for one patient.
pub async fn list(
    conn: &mut SqliteConnection,
    patient_id: Option<PatientId>,
    limit: i64,
) -> sqlx::Result<Vec<AuditEntry>> {
    sqlx::query_as(
        "SELECT id, at, actor_kind, actor_id, action, patient_id, entity, entity_id FROM audit_log \
         WHERE (? IS NULL OR patient_id = ?) ORDER BY at DESC, rowid DESC LIMIT ?",
    )
    .bind(patient_id)
    .bind(patient_id)
    .bind(limit)
    .fetch_all(conn)
    .await
}

/// The links and unlinks of a patient's staff, and the account entries (`user` entity) of every
/// user ever linked to the patient, newest first.
pub async fn staff_history(
    conn: &mut SqliteConnection,
    patient_id: PatientId,
    limit: i64,
) -> sqlx::Result<Vec<AuditEntry>> {
    sqlx::query_as(
        "SELECT id, at, actor_kind, actor_id, action, patient_id, entity, entity_id FROM audit_log \
         WHERE (patient_id = ?1 AND entity = 'patient_staff' AND action IN ('link', 'unlink')) \
            OR (entity = 'user' AND entity_id IN ( \
                SELECT entity_id FROM audit_log WHERE patient_id = ?1 \
                AND entity = 'patient_staff' AND action = 'link')) \
         ORDER BY at DESC, rowid DESC LIMIT ?2",
    )
    .bind(patient_id)
    .bind(limit)
    .fetch_all(conn)
    .await
}

//! The audit log's SQL: who read or changed which patient's data, and when. Rows are written
//! only through [`crate::service::audit`], which builds them from typed actors and enums.
use serde::Serialize;
use sqlx::AnyConnection;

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
    conn: &mut AnyConnection,
    actor: (ActorKind, Option<String>),
    action: Action,
    patient_id: Option<PatientId>,
    entity: Entity,
    entity_id: Option<String>,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO audit_log (id, at, actor_kind, actor_id, action, patient_id, entity, entity_id) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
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

/// Which entries a search keeps; `None` keeps all. Times are a half-open range `[from, until)`.
#[derive(Debug, Clone, Default)]
pub struct AuditFilter {
    pub patient_id: Option<PatientId>,
    pub actor_id: Option<String>,
    pub action: Option<Action>,
    pub from: Option<Timestamp>,
    pub until: Option<Timestamp>,
}

/// Entries matching `filter`, newest first, `limit` of them after skipping `offset`.
pub async fn search(
    conn: &mut AnyConnection,
    filter: &AuditFilter,
    limit: i64,
    offset: i64,
) -> sqlx::Result<Vec<AuditEntry>> {
    sqlx::query_as(
        "SELECT id, at, actor_kind, actor_id, action, patient_id, entity, entity_id FROM audit_log \
         WHERE ($1 IS NULL OR patient_id = $1) AND ($2 IS NULL OR actor_id = $2) \
         AND ($3 IS NULL OR action = $3) AND ($4 IS NULL OR at >= $4) AND ($5 IS NULL OR at < $5) \
         ORDER BY at DESC, rowid DESC LIMIT $6 OFFSET $7",
    )
    .bind(filter.patient_id)
    .bind(filter.actor_id.as_deref())
    .bind(filter.action)
    .bind(filter.from)
    .bind(filter.until)
    .bind(limit)
    .bind(offset)
    .fetch_all(conn)
    .await
}

/// The links and unlinks of a patient's staff, and the account entries (`user` entity) of every
/// user ever linked to the patient, newest first.
pub async fn staff_history(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    limit: i64,
) -> sqlx::Result<Vec<AuditEntry>> {
    sqlx::query_as(
        "SELECT id, at, actor_kind, actor_id, action, patient_id, entity, entity_id FROM audit_log \
         WHERE (patient_id = $1 AND entity = 'patient_staff' AND action IN ('link', 'unlink')) \
            OR (entity = 'user' AND entity_id IN ( \
                SELECT entity_id FROM audit_log WHERE patient_id = $1 \
                AND entity = 'patient_staff' AND action = 'link')) \
         ORDER BY at DESC, rowid DESC LIMIT $2",
    )
    .bind(patient_id)
    .bind(limit)
    .fetch_all(conn)
    .await
}

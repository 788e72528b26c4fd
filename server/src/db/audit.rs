//! The audit log: who read or changed which patient's data, and when.
use serde::Serialize;
use sqlx::SqliteConnection;

/// Who acted.
#[derive(Debug, Clone, Copy)]
pub enum Actor<'a> {
    User(&'a str),
    Robot(&'a str),
    System,
}

/// One audit entry.
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct AuditEntry {
    pub id: String,
    pub at: String,
    pub actor_kind: String,
    pub actor_id: Option<String>,
    pub action: String,
    pub patient_id: Option<String>,
    pub entity: String,
    pub entity_id: Option<String>,
}

/// Records that `actor` did `action` (`read`, `create`, `update`, …) to `entity`.
pub async fn record(
    conn: &mut SqliteConnection,
    actor: Actor<'_>,
    action: &str,
    patient_id: Option<&str>,
    entity: &str,
    entity_id: Option<&str>,
) -> sqlx::Result<()> {
    let (kind, id) = match actor {
        Actor::User(id) => ("user", Some(id)),
        Actor::Robot(id) => ("robot", Some(id)),
        Actor::System => ("system", None),
    };
    sqlx::query(
        "INSERT INTO audit_log (id, at, actor_kind, actor_id, action, patient_id, entity, entity_id) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(super::new_id())
    .bind(super::now())
    .bind(kind)
    .bind(id)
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
    patient_id: Option<&str>,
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

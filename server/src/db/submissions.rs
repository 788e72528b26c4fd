//! One-time submission keys of forms: which goal (and version) a key's first submission saved.
use sqlx::AnyConnection;

use crate::domain::{GoalId, PatientId, SubmissionKey, UserId};

/// What the first submission with a key saved.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct Submitted {
    pub patient_id: PatientId,
    pub goal_id: GoalId,
    pub goal_version: i64,
}

/// The goal a user's key already saved, if any.
pub async fn find(
    conn: &mut AnyConnection,
    user_id: UserId,
    key: SubmissionKey,
) -> sqlx::Result<Option<Submitted>> {
    sqlx::query_as(
        "SELECT patient_id, goal_id, goal_version FROM submission_keys WHERE user_id = $1 AND key = $2",
    )
    .bind(user_id)
    .bind(key)
    .fetch_optional(conn)
    .await
}

/// Records the key's first submission (inside the transaction that saved the goal).
pub async fn record(
    conn: &mut AnyConnection,
    user_id: UserId,
    key: SubmissionKey,
    saved: &Submitted,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO submission_keys (user_id, key, patient_id, goal_id, goal_version, created_at) \
         VALUES ($1, $2, $3, $4, $5, $6)",
    )
    .bind(user_id)
    .bind(key)
    .bind(saved.patient_id)
    .bind(saved.goal_id)
    .bind(saved.goal_version)
    .bind(super::now())
    .execute(conn)
    .await?;
    Ok(())
}

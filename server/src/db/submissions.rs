//! One-time submission keys of forms: which goal (and version) a key's first submission saved.
use sqlx::SqliteConnection;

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
    conn: &mut SqliteConnection,
    user_id: UserId,
    key: SubmissionKey,
) -> sqlx::Result<Option<Submitted>> {
    sqlx::query_as(
        "SELECT patient_id, goal_id, goal_version FROM submission_keys WHERE user_id = ? AND key = ?",
    )
    .bind(user_id)
    .bind(key)
    .fetch_optional(conn)
    .await
}

/// Records the key's first submission (inside the transaction that saved the goal).
pub async fn record(
    conn: &mut SqliteConnection,
    user_id: UserId,
    key: SubmissionKey,
    saved: &Submitted,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO submission_keys (user_id, key, patient_id, goal_id, goal_version, created_at) \
         VALUES (?, ?, ?, ?, ?, ?)",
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

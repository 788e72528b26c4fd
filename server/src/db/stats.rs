//! Clinic-wide counts for operations (metrics gauges, readiness): no patient data.
use sqlx::AnyConnection;
use time::OffsetDateTime;

use crate::domain::JobState;

/// How many jobs are in each state.
pub async fn jobs_by_state(conn: &mut AnyConnection) -> sqlx::Result<Vec<(JobState, i64)>> {
    sqlx::query_as("SELECT state, COUNT(*) FROM inference_jobs GROUP BY state")
        .fetch_all(conn)
        .await
}

/// Live robots seen at or after `since`.
pub async fn robots_seen_since(
    conn: &mut AnyConnection,
    since: OffsetDateTime,
) -> sqlx::Result<i64> {
    sqlx::query_scalar(
        "SELECT COUNT(*) FROM robots WHERE revoked_at IS NULL AND last_seen_at >= $1",
    )
    .bind(super::timestamp(since))
    .fetch_one(conn)
    .await
}

/// Live (not revoked) robots.
pub async fn robots_registered(conn: &mut AnyConnection) -> sqlx::Result<i64> {
    sqlx::query_scalar("SELECT COUNT(*) FROM robots WHERE revoked_at IS NULL")
        .fetch_one(conn)
        .await
}

/// The versions of the migrations applied successfully.
pub async fn applied_migrations(conn: &mut AnyConnection) -> sqlx::Result<Vec<i64>> {
    sqlx::query_scalar("SELECT version FROM _sqlx_migrations WHERE success = TRUE")
        .fetch_all(conn)
        .await
}

//! Published plan versions and what robots last fetched.
use sqlx::AnyConnection;

use crate::domain::{GoalId, PatientId, RobotId, Timestamp};

/// The newest published plan of a patient: `(version, content_hash)` (not its JSON: every poll
/// asks this).
pub async fn latest(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Option<(i64, String)>> {
    sqlx::query_as(
        "SELECT version, content_hash FROM plan_versions WHERE patient_id = $1 \
         ORDER BY version DESC LIMIT 1",
    )
    .bind(patient_id)
    .fetch_optional(conn)
    .await
}

/// The newest published plan version of every patient that has one.
pub async fn latest_versions(conn: &mut AnyConnection) -> sqlx::Result<Vec<(PatientId, i64)>> {
    sqlx::query_as("SELECT patient_id, MAX(version) FROM plan_versions GROUP BY patient_id")
        .fetch_all(conn)
        .await
}

/// What a new plan version records.
pub struct NewPlan<'a> {
    pub patient_id: PatientId,
    pub version: i64,
    pub content_hash: &'a str,
    pub goal: Option<(GoalId, i64)>,
    pub model_version: Option<i64>,
    pub plan_json: &'a str,
}

/// Store a new version; false when another request stored this version number first.
pub async fn insert(conn: &mut AnyConnection, p: &NewPlan<'_>) -> sqlx::Result<bool> {
    let done = sqlx::query(
        "INSERT INTO plan_versions (patient_id, version, content_hash, goal_id, goal_version, \
         model_version, plan_json, created_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8) ON CONFLICT DO NOTHING",
    )
    .bind(p.patient_id)
    .bind(p.version)
    .bind(p.content_hash)
    .bind(p.goal.map(|g| g.0))
    .bind(p.goal.map(|g| g.1))
    .bind(p.model_version)
    .bind(p.plan_json)
    .bind(super::now())
    .execute(conn)
    .await?;
    Ok(done.rows_affected() == 1)
}

/// Sessions stored under a goal that started at or after `since` (RFC 3339, UTC).
pub async fn sessions_since(
    conn: &mut AnyConnection,
    goal_id: GoalId,
    since: &str,
) -> sqlx::Result<i64> {
    sqlx::query_scalar("SELECT COUNT(*) FROM session_logs WHERE goal_id = $1 AND started_at >= $2")
        .bind(goal_id)
        .bind(since)
        .fetch_one(conn)
        .await
}

/// Whether a poll fetching `version` at `now` must record it ([`record_fetch`]): when the
/// version changed or the last record (as read with the robot's row) is older than
/// [`super::robots::SEEN_REFRESH`], so an unchanged poll writes nothing.
pub fn fetch_unrecorded(
    robot: &super::robots::Robot,
    version: i64,
    now: time::OffsetDateTime,
) -> bool {
    robot.plan_fetched_version != Some(version)
        || super::robots::seen_is_stale(robot.plan_fetched_at, now)
}

/// Remember which plan version a robot fetched at `now`; returns the time as stored.
pub async fn record_fetch(
    conn: &mut AnyConnection,
    robot: RobotId,
    version: i64,
    now: time::OffsetDateTime,
) -> sqlx::Result<Timestamp> {
    let at = Timestamp(now);
    sqlx::query("UPDATE robots SET plan_fetched_version = $1, plan_fetched_at = $2 WHERE id = $3")
        .bind(version)
        .bind(at)
        .bind(robot)
        .execute(conn)
        .await?;
    Ok(at)
}

/// The live robots of a patient with the plan version each fetched and runs:
/// `(robot_id, name, fetched_version, fetched_at, running_version)`.
pub async fn robot_fetches(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Vec<(RobotId, String, Option<i64>, Option<Timestamp>, Option<i64>)>> {
    sqlx::query_as(
        "SELECT id, name, plan_fetched_version, plan_fetched_at, plan_version FROM robots \
         WHERE patient_id = $1 AND revoked_at IS NULL ORDER BY created_at, id",
    )
    .bind(patient_id)
    .fetch_all(conn)
    .await
}

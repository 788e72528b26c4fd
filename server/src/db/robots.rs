//! Robots registered to patients.
use serde::Serialize;
use sqlx::AnyConnection;

use crate::domain::{PatientId, RobotId, Timestamp};

/// A robot's record (never its token).
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct Robot {
    pub id: RobotId,
    pub patient_id: PatientId,
    pub name: String,
    pub created_at: Timestamp,
    pub revoked_at: Option<Timestamp>,
    pub last_seen_at: Option<Timestamp>,
    pub agent_version: Option<String>,
    pub plan_version: Option<i64>,
    pub queued_sessions: Option<i64>,
    /// The plan version it last fetched and when: read with the row so that a poll can tell
    /// whether the record needs writing (`db::plans::record_fetch`); not part of the API.
    #[serde(skip)]
    pub plan_fetched_version: Option<i64>,
    #[serde(skip)]
    pub plan_fetched_at: Option<Timestamp>,
}

const COLUMNS: &str = "id, patient_id, name, created_at, revoked_at, last_seen_at, agent_version, \
     plan_version, queued_sessions, plan_fetched_version, plan_fetched_at";

pub async fn insert(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    name: &str,
    token_hash: &str,
) -> sqlx::Result<Robot> {
    let robot = Robot {
        id: RobotId::new(),
        patient_id,
        name: name.into(),
        created_at: super::now(),
        revoked_at: None,
        last_seen_at: None,
        agent_version: None,
        plan_version: None,
        queued_sessions: None,
        plan_fetched_version: None,
        plan_fetched_at: None,
    };
    sqlx::query(
        "INSERT INTO robots (id, patient_id, name, token_hash, created_at) VALUES ($1, $2, $3, $4, $5)",
    )
    .bind(robot.id)
    .bind(robot.patient_id)
    .bind(&robot.name)
    .bind(token_hash)
    .bind(robot.created_at)
    .execute(conn)
    .await?;
    Ok(robot)
}

/// The live robot holding a token, marking it seen now.
/// How stale a robot's `last_seen_at` (and the plan version it fetched) may get before one of
/// its requests writes it again. Robots poll every few seconds; writing on every poll made
/// SQLite's single write lock the queue under load (docs/hardening.md), while "online" means
/// seen in the last five minutes and the dashboard shows minutes.
pub const SEEN_REFRESH: time::Duration = time::Duration::seconds(30);

/// Whether a stored "seen at" time is missing, unreadable or older than [`SEEN_REFRESH`].
pub fn seen_is_stale(at: Option<Timestamp>, now: time::OffsetDateTime) -> bool {
    at.is_none_or(|t| now - t.0 >= SEEN_REFRESH)
}

/// The live robot holding this token, its `last_seen_at` refreshed when stale. A read first:
/// most requests then take no write lock at all.
pub async fn authenticate(
    conn: &mut AnyConnection,
    token_hash: &str,
) -> sqlx::Result<Option<Robot>> {
    let found: Option<Robot> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM robots WHERE token_hash = $1 AND revoked_at IS NULL"
    )))
    .bind(token_hash)
    .fetch_optional(&mut *conn)
    .await?;
    let Some(mut robot) = found else {
        return Ok(None);
    };
    let now = time::OffsetDateTime::now_utc();
    if seen_is_stale(robot.last_seen_at, now) {
        robot.last_seen_at = Some(mark_seen(conn, robot.id, now).await?);
    }
    Ok(Some(robot))
}

/// Records that the robot was seen at `now`; returns the time as stored.
pub async fn mark_seen(
    conn: &mut AnyConnection,
    id: RobotId,
    now: time::OffsetDateTime,
) -> sqlx::Result<Timestamp> {
    let at = Timestamp(now);
    sqlx::query("UPDATE robots SET last_seen_at = $1 WHERE id = $2")
        .bind(at)
        .bind(id)
        .execute(conn)
        .await?;
    Ok(at)
}

pub async fn get(conn: &mut AnyConnection, id: RobotId) -> sqlx::Result<Option<Robot>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM robots WHERE id = $1"
    )))
    .bind(id)
    .fetch_optional(conn)
    .await
}

pub async fn list_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Vec<Robot>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM robots WHERE patient_id = $1 ORDER BY created_at, id"
    )))
    .bind(patient_id)
    .fetch_all(conn)
    .await
}

pub async fn list_all(conn: &mut AnyConnection) -> sqlx::Result<Vec<Robot>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM robots ORDER BY created_at, id"
    )))
    .fetch_all(conn)
    .await
}

/// Revokes a robot's token; true if it was live.
pub async fn revoke(conn: &mut AnyConnection, id: RobotId) -> sqlx::Result<bool> {
    let done =
        sqlx::query("UPDATE robots SET revoked_at = $1 WHERE id = $2 AND revoked_at IS NULL")
            .bind(super::now())
            .bind(id)
            .execute(conn)
            .await?;
    Ok(done.rows_affected() == 1)
}

pub async fn record_heartbeat(
    conn: &mut AnyConnection,
    id: RobotId,
    beat: &protocol::Heartbeat,
) -> sqlx::Result<()> {
    sqlx::query(
        "UPDATE robots SET last_seen_at = $1, agent_version = $2, plan_version = $3, \
         queued_sessions = $4 WHERE id = $5",
    )
    .bind(super::now())
    .bind(&beat.agent_version)
    .bind(beat.plan_version)
    .bind(i64::from(beat.queued_sessions))
    .bind(id)
    .execute(conn)
    .await?;
    Ok(())
}

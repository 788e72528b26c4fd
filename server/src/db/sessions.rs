//! Session logs uploaded by robots, stored as a header row plus activity and event rows.
use std::collections::HashMap;

use anyhow::Context;
use protocol::{ActivityRecord, EndReason, EventKind, SessionEvent, SessionLog};
use serde::Serialize;
use sqlx::AnyConnection;

use crate::domain::{GoalId, PatientId, RobotId, SessionId, Timestamp};

use super::timestamp;

/// A stored session: the log as uploaded plus what the server knows about it.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredSession {
    pub log: SessionLog,
    pub patient_id: PatientId,
    pub robot_id: RobotId,
    /// The goal's advice set: the task the session ran under.
    pub advice_set: String,
    /// Position in the order of upload, increasing across the whole database.
    pub upload_seq: i64,
    pub received_at: Timestamp,
}

/// A session's header, as listed to staff.
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct SessionSummary {
    pub session_id: SessionId,
    pub patient_id: PatientId,
    pub robot_id: RobotId,
    pub goal_id: GoalId,
    pub goal_version: i64,
    pub advice_set: String,
    pub plan_version: i64,
    pub started_at: Timestamp,
    pub ended_at: Timestamp,
    #[sqlx(try_from = "String")]
    #[schema(value_type = String)]
    pub end_reason: EndReason,
    pub received_at: Timestamp,
    pub activity_count: i64,
    pub active_seconds: f64,
}

/// Stores a validated log; false (and nothing written) when its id is already stored.
/// Run it inside a transaction so the header, activities and events land together.
pub async fn insert(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    robot_id: RobotId,
    advice_set: &str,
    log: &SessionLog,
) -> sqlx::Result<bool> {
    let id = log.session_id.to_string();
    // The sequence is taken inside the INSERT statement, which holds the write lock.
    let done = sqlx::query(
        "INSERT INTO session_logs (id, upload_seq, patient_id, robot_id, goal_id, goal_version, \
         advice_set, plan_version, started_at, ended_at, end_reason, received_at) \
         SELECT $1, COALESCE(MAX(upload_seq), 0) + 1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11 FROM session_logs \
         WHERE TRUE \
         ON CONFLICT (id) DO NOTHING",
    )
    .bind(&id)
    .bind(patient_id)
    .bind(robot_id)
    .bind(log.goal_id.to_string())
    .bind(log.goal_version)
    .bind(advice_set)
    .bind(log.plan_version)
    .bind(timestamp(log.started_at))
    .bind(timestamp(log.ended_at))
    .bind(log.end_reason.as_str())
    .bind(super::now())
    .execute(&mut *conn)
    .await?;
    if done.rows_affected() == 0 {
        return Ok(false);
    }
    for (i, a) in log.activities.iter().enumerate() {
        sqlx::query(
            "INSERT INTO session_activities (session_id, idx, option_id, started_at, duration_s) \
             VALUES ($1, $2, $3, $4, $5)",
        )
        .bind(&id)
        .bind(i as i64)
        .bind(&a.option)
        .bind(timestamp(a.started_at))
        .bind(a.duration_s)
        .execute(&mut *conn)
        .await?;
    }
    for (i, e) in log.events.iter().enumerate() {
        sqlx::query(
            "INSERT INTO session_events (session_id, idx, kind, at) VALUES ($1, $2, $3, $4)",
        )
        .bind(&id)
        .bind(i as i64)
        .bind(event_kind_name(e.kind))
        .bind(timestamp(e.at))
        .execute(&mut *conn)
        .await?;
    }
    Ok(true)
}

fn event_kind_name(kind: EventKind) -> String {
    serde_json::to_value(kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

/// Session headers of a patient, newest first.
pub async fn list_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    limit: i64,
) -> sqlx::Result<Vec<SessionSummary>> {
    sqlx::query_as(
        "SELECT s.id AS session_id, s.patient_id, s.robot_id, s.goal_id, s.goal_version, \
         s.advice_set, s.plan_version, s.started_at, s.ended_at, s.end_reason, s.received_at, \
         (SELECT COUNT(*) FROM session_activities a WHERE a.session_id = s.id) AS activity_count, \
         (SELECT COALESCE(SUM(a.duration_s), 0.0) FROM session_activities a \
            WHERE a.session_id = s.id) AS active_seconds \
         FROM session_logs s WHERE s.patient_id = $1 ORDER BY s.upload_seq DESC LIMIT $2",
    )
    .bind(patient_id)
    .bind(limit)
    .fetch_all(conn)
    .await
}

#[derive(sqlx::FromRow)]
struct HeaderRow {
    id: String,
    upload_seq: i64,
    patient_id: PatientId,
    robot_id: RobotId,
    goal_id: GoalId,
    goal_version: i64,
    advice_set: String,
    plan_version: i64,
    started_at: Timestamp,
    ended_at: Timestamp,
    #[sqlx(try_from = "String")]
    end_reason: EndReason,
    received_at: Timestamp,
}

#[derive(sqlx::FromRow)]
struct ActivityRow {
    session_id: String,
    option_id: String,
    started_at: Timestamp,
    duration_s: f64,
}

#[derive(sqlx::FromRow)]
struct EventRow {
    session_id: String,
    kind: String,
    at: Timestamp,
}

const HEADER_COLUMNS: &str = "id, upload_seq, patient_id, robot_id, goal_id, goal_version, \
     advice_set, plan_version, started_at, ended_at, end_reason, received_at";

fn assemble(
    headers: Vec<HeaderRow>,
    activities: Vec<ActivityRow>,
    events: Vec<EventRow>,
) -> anyhow::Result<Vec<StoredSession>> {
    let mut acts: HashMap<String, Vec<ActivityRecord>> = HashMap::new();
    for a in activities {
        acts.entry(a.session_id).or_default().push(ActivityRecord {
            option: a.option_id,
            started_at: a.started_at.0,
            duration_s: a.duration_s,
        });
    }
    let mut evs: HashMap<String, Vec<SessionEvent>> = HashMap::new();
    for e in events {
        let kind: EventKind = serde_json::from_value(serde_json::Value::String(e.kind.clone()))
            .with_context(|| format!("stored event kind `{}`", e.kind))?;
        evs.entry(e.session_id)
            .or_default()
            .push(SessionEvent { kind, at: e.at.0 });
    }
    headers
        .into_iter()
        .map(|h| {
            Ok(StoredSession {
                log: SessionLog {
                    session_id: h.id.parse()?,
                    goal_id: h.goal_id.0,
                    goal_version: h.goal_version,
                    plan_version: h.plan_version,
                    started_at: h.started_at.0,
                    ended_at: h.ended_at.0,
                    end_reason: h.end_reason,
                    activities: acts.remove(&h.id).unwrap_or_default(),
                    events: evs.remove(&h.id).unwrap_or_default(),
                },
                patient_id: h.patient_id,
                robot_id: h.robot_id,
                advice_set: h.advice_set,
                upload_seq: h.upload_seq,
                received_at: h.received_at,
            })
        })
        .collect()
}

/// Every stored session of a patient, in upload order (oldest first), for inference.
pub async fn list_stored_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> anyhow::Result<Vec<StoredSession>> {
    let headers: Vec<HeaderRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {HEADER_COLUMNS} FROM session_logs WHERE patient_id = $1 ORDER BY upload_seq"
    )))
    .bind(patient_id)
    .fetch_all(&mut *conn)
    .await?;
    let activities: Vec<ActivityRow> = sqlx::query_as(
        "SELECT a.session_id, a.option_id, a.started_at, a.duration_s FROM session_activities a \
         JOIN session_logs s ON s.id = a.session_id WHERE s.patient_id = $1 \
         ORDER BY a.session_id, a.idx",
    )
    .bind(patient_id)
    .fetch_all(&mut *conn)
    .await?;
    let events: Vec<EventRow> = sqlx::query_as(
        "SELECT e.session_id, e.kind, e.at FROM session_events e \
         JOIN session_logs s ON s.id = e.session_id WHERE s.patient_id = $1 \
         ORDER BY e.session_id, e.idx",
    )
    .bind(patient_id)
    .fetch_all(&mut *conn)
    .await?;
    assemble(headers, activities, events)
}

/// Every session log of a patient, in upload order (oldest first).
pub async fn list_logs_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> anyhow::Result<Vec<SessionLog>> {
    Ok(list_stored_for_patient(conn, patient_id)
        .await?
        .into_iter()
        .map(|s| s.log)
        .collect())
}

/// One stored session.
pub async fn get(
    conn: &mut AnyConnection,
    session_id: SessionId,
) -> anyhow::Result<Option<StoredSession>> {
    let headers: Vec<HeaderRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {HEADER_COLUMNS} FROM session_logs WHERE id = $1"
    )))
    .bind(session_id)
    .fetch_all(&mut *conn)
    .await?;
    if headers.is_empty() {
        return Ok(None);
    }
    let activities: Vec<ActivityRow> = sqlx::query_as(
        "SELECT session_id, option_id, started_at, duration_s FROM session_activities \
         WHERE session_id = $1 ORDER BY idx",
    )
    .bind(session_id)
    .fetch_all(&mut *conn)
    .await?;
    let events: Vec<EventRow> = sqlx::query_as(
        "SELECT session_id, kind, at FROM session_events WHERE session_id = $1 ORDER BY idx",
    )
    .bind(session_id)
    .fetch_all(&mut *conn)
    .await?;
    Ok(assemble(headers, activities, events)?.pop())
}

/// The goal and start of each of a patient's sessions that started at or after `since`.
pub async fn starts_since(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    since: Timestamp,
) -> sqlx::Result<Vec<(GoalId, Timestamp)>> {
    sqlx::query_as(
        "SELECT goal_id, started_at FROM session_logs WHERE patient_id = $1 AND started_at >= $2 \
         ORDER BY started_at",
    )
    .bind(patient_id)
    .bind(since)
    .fetch_all(conn)
    .await
}

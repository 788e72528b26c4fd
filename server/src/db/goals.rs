//! Goals and their versions; an edit or status change appends a version.
use serde::Serialize;
use sqlx::AnyConnection;

use crate::domain::{GoalId, GoalSettings, GoalStatus, PatientId, Steering, Timestamp, UserId};

/// One version of a goal.
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct GoalVersion {
    pub goal_id: GoalId,
    pub version: i64,
    pub advice_text: String,
    pub sessions_per_day: i64,
    pub session_length_s: f64,
    pub break_time_s: f64,
    pub start_date: String,
    pub end_date: Option<String>,
    pub priority: i64,
    /// How the advice weighs in the robot's rankings.
    pub steering: Steering,
    pub status: GoalStatus,
    pub created_by: UserId,
    pub created_at: Timestamp,
}

/// A goal with its current version.
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct Goal {
    pub id: GoalId,
    pub patient_id: PatientId,
    pub advice_set: String,
    #[sqlx(rename = "goal_status")]
    pub status: GoalStatus,
    pub current_version: i64,
    #[sqlx(rename = "goal_created_at")]
    pub created_at: Timestamp,
    #[sqlx(rename = "goal_updated_at")]
    pub updated_at: Timestamp,
    #[sqlx(flatten)]
    pub current: GoalVersion,
}

/// The columns of a [`GoalVersion`] from `goal_versions v` (a macro, so queries can `concat!`
/// it: each query that reads versions names the same columns).
macro_rules! version_columns {
    () => {
        "v.goal_id, v.version, v.advice_text, v.sessions_per_day, v.session_length_s, \
         v.break_time_s, v.start_date, v.end_date, v.priority, v.steering, v.status, \
         v.created_by, v.created_at"
    };
}

const GOAL_COLUMNS: &str = concat!(
    "g.id, g.patient_id, g.advice_set, g.status AS goal_status, g.current_version, \
     g.created_at AS goal_created_at, g.updated_at AS goal_updated_at, ",
    version_columns!()
);

const VERSION_COLUMNS: &str = "goal_id, version, advice_text, sessions_per_day, session_length_s, \
     break_time_s, start_date, end_date, priority, steering, status, created_by, created_at";

async fn insert_version(
    conn: &mut AnyConnection,
    goal_id: GoalId,
    version: i64,
    s: &GoalSettings,
    status: GoalStatus,
    created_by: UserId,
    at: Timestamp,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO goal_versions (goal_id, version, advice_text, sessions_per_day, \
         session_length_s, break_time_s, start_date, end_date, priority, steering, status, \
         created_by, created_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)",
    )
    .bind(goal_id)
    .bind(version)
    .bind(&s.advice_text)
    .bind(s.sessions_per_day)
    .bind(s.session_length_s)
    .bind(s.break_time_s)
    .bind(s.start_date.to_string())
    .bind(s.end_date.map(|d| d.to_string()))
    .bind(s.priority)
    .bind(s.steering)
    .bind(status)
    .bind(created_by)
    .bind(at)
    .execute(conn)
    .await?;
    Ok(())
}

/// Creates a goal at version 1, saved now.
pub async fn insert(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    advice_set: &str,
    s: &GoalSettings,
    status: GoalStatus,
    created_by: UserId,
) -> sqlx::Result<GoalId> {
    insert_saved_at(
        conn,
        patient_id,
        advice_set,
        s,
        status,
        created_by,
        super::now(),
    )
    .await
}

/// Creates a goal at version 1 as saved at `now` (the demo seeds a goal set a week ago, so
/// that its simulated history is judged by it).
pub async fn insert_saved_at(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    advice_set: &str,
    s: &GoalSettings,
    status: GoalStatus,
    created_by: UserId,
    now: Timestamp,
) -> sqlx::Result<GoalId> {
    let id = GoalId::new();
    sqlx::query(
        "INSERT INTO goals (id, patient_id, advice_set, current_version, status, created_at, \
         updated_at) VALUES ($1, $2, $3, 1, $4, $5, $6)",
    )
    .bind(id)
    .bind(patient_id)
    .bind(advice_set)
    .bind(status)
    .bind(now)
    .bind(now)
    .execute(&mut *conn)
    .await?;
    insert_version(conn, id, 1, s, status, created_by, now).await?;
    Ok(id)
}

/// Appends a version and makes it current; returns the new version number.
pub async fn add_version(
    conn: &mut AnyConnection,
    goal_id: GoalId,
    s: &GoalSettings,
    status: GoalStatus,
    created_by: UserId,
) -> sqlx::Result<i64> {
    let now = super::now();
    let version: i64 = sqlx::query_scalar(
        "UPDATE goals SET current_version = current_version + 1, status = $1, updated_at = $2 \
         WHERE id = $3 RETURNING current_version",
    )
    .bind(status)
    .bind(now)
    .bind(goal_id)
    .fetch_one(&mut *conn)
    .await?;
    insert_version(conn, goal_id, version, s, status, created_by, now).await?;
    Ok(version)
}

pub async fn get(conn: &mut AnyConnection, goal_id: GoalId) -> sqlx::Result<Option<Goal>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {GOAL_COLUMNS} FROM goals g JOIN goal_versions v \
         ON v.goal_id = g.id AND v.version = g.current_version WHERE g.id = $1"
    )))
    .bind(goal_id)
    .fetch_optional(conn)
    .await
}

pub async fn list_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Vec<Goal>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {GOAL_COLUMNS} FROM goals g JOIN goal_versions v \
         ON v.goal_id = g.id AND v.version = g.current_version WHERE g.patient_id = $1 \
         ORDER BY g.created_at, g.id"
    )))
    .bind(patient_id)
    .fetch_all(conn)
    .await
}

pub async fn get_version(
    conn: &mut AnyConnection,
    goal_id: GoalId,
    version: i64,
) -> sqlx::Result<Option<GoalVersion>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {VERSION_COLUMNS} FROM goal_versions WHERE goal_id = $1 AND version = $2"
    )))
    .bind(goal_id)
    .bind(version)
    .fetch_optional(conn)
    .await
}

impl GoalVersion {
    /// The version's settings, parsed back (stored values were validated on the way in).
    pub fn settings(&self) -> anyhow::Result<GoalSettings> {
        let fmt = time::macros::format_description!("[year]-[month]-[day]");
        Ok(GoalSettings {
            advice_text: self.advice_text.clone(),
            sessions_per_day: self.sessions_per_day,
            session_length_s: self.session_length_s,
            break_time_s: self.break_time_s,
            start_date: time::Date::parse(&self.start_date, fmt)?,
            end_date: self
                .end_date
                .as_deref()
                .map(|d| time::Date::parse(d, fmt))
                .transpose()?,
            priority: self.priority,
            steering: self.steering,
        })
    }
}

/// A goal version with its goal's advice set.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct PatientGoalVersion {
    pub advice_set: String,
    #[sqlx(flatten)]
    pub version: GoalVersion,
}

/// Every version of every goal of a patient, by goal and version.
pub async fn versions_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Vec<PatientGoalVersion>> {
    sqlx::query_as(concat!(
        "SELECT g.advice_set, ",
        version_columns!(),
        " FROM goal_versions v JOIN goals g ON g.id = v.goal_id \
             WHERE g.patient_id = $1 ORDER BY g.created_at, g.id, v.version"
    ))
    .bind(patient_id)
    .fetch_all(conn)
    .await
}

/// A version with the display name of whoever saved it.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct AuthoredVersion {
    #[sqlx(flatten)]
    pub version: GoalVersion,
    pub saved_by: String,
}

/// Every version of a goal with its author's name, oldest first.
pub async fn list_versions_by(
    conn: &mut AnyConnection,
    goal_id: GoalId,
) -> sqlx::Result<Vec<AuthoredVersion>> {
    sqlx::query_as(concat!(
        "SELECT ",
        version_columns!(),
        ", u.display_name AS saved_by FROM goal_versions v \
             JOIN users u ON u.id = v.created_by WHERE v.goal_id = $1 ORDER BY v.version"
    ))
    .bind(goal_id)
    .fetch_all(conn)
    .await
}

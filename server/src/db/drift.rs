//! Drift checks stored with model versions (`model_drift`, migration 0017), and the session
//! start times the check sets its three-week window by. SQL only.
use crate::db::Json;
use orirl::drift::DriftCheck;
use sqlx::AnyConnection;

use crate::domain::{PatientId, SessionId, Timestamp};

/// A stored check: the engine's record and when the changed behaviour began.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct DriftRow {
    pub version: i64,
    #[sqlx(try_from = "super::Flag")]
    pub significant: bool,
    pub since_at: Option<Timestamp>,
    #[sqlx(rename = "drift_json")]
    pub check: Json<DriftCheck>,
}

/// Store the check of `version` (in the transaction that stores the version).
pub async fn insert(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    version: i64,
    check: &DriftCheck,
    since_at: Option<Timestamp>,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO model_drift (patient_id, version, significant, since_at, drift_json) \
         VALUES ($1, $2, $3, $4, $5)",
    )
    .bind(patient_id)
    .bind(version)
    .bind(check.significant)
    .bind(since_at)
    .bind(Json(check))
    .execute(conn)
    .await?;
    Ok(())
}

/// The check of a version (`None`: a version from before drift checks, or none ran).
pub async fn get(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    version: i64,
) -> sqlx::Result<Option<DriftRow>> {
    sqlx::query_as(
        "SELECT version, CAST(significant AS INTEGER) AS significant, since_at, drift_json FROM model_drift \
         WHERE patient_id = $1 AND version = $2",
    )
    .bind(patient_id)
    .bind(version)
    .fetch_optional(conn)
    .await
}

/// Each of the patient's sessions with its start, in upload order (the engine's order).
pub async fn session_starts(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Vec<(SessionId, Timestamp)>> {
    sqlx::query_as(
        "SELECT id, started_at FROM session_logs WHERE patient_id = $1 ORDER BY upload_seq",
    )
    .bind(patient_id)
    .fetch_all(conn)
    .await
}

/// The check of the patient's current model, if it has one.
pub async fn current(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Option<DriftRow>> {
    sqlx::query_as(
        "SELECT d.version, CAST(d.significant AS INTEGER) AS significant, d.since_at, d.drift_json FROM model_drift d \
         JOIN current_models c ON c.patient_id = d.patient_id AND c.version = d.version \
         WHERE d.patient_id = $1",
    )
    .bind(patient_id)
    .fetch_optional(conn)
    .await
}

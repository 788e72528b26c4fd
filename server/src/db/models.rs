//! Model versions per patient (kept forever) and which one is current. The engine's result,
//! the prediction experiment and the shadow check are JSON columns read and written as typed
//! values (`crate::db::Json`).
use crate::db::Json;
use orirl::inference::InferenceResult;
use orirl::laplace::PosteriorMode;
use orirl::prediction::PredictionPoint;
use sqlx::AnyConnection;

use crate::domain::{JobId, PatientId, SessionId, Timestamp};
use crate::inference::engine::{ShadowCandidate, ShadowCheck};

/// A stored model version.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct ModelRow {
    pub patient_id: PatientId,
    /// Version, job, estimator, shadow check and the rest of what a list shows.
    #[sqlx(flatten)]
    pub summary: ModelSummaryRow,
    /// The sessions it learned from, oldest first.
    pub session_ids: Json<Vec<SessionId>>,
    #[sqlx(rename = "result_json")]
    pub result: Json<InferenceResult>,
    #[sqlx(rename = "prediction_json")]
    pub prediction: Json<Vec<PredictionPoint>>,
    /// Where its shadow candidate ended (the next job's candidate starts there); `None` for a
    /// first model and for versions stored before candidates were kept.
    #[sqlx(rename = "shadow_candidate_json")]
    pub shadow_candidate: Option<Json<ShadowCandidate>>,
    /// Its uncertainty's posterior mode (the next version's search for its own starts there);
    /// `None` for versions without an uncertainty and for those stored before modes were kept.
    #[sqlx(rename = "posterior_mode_json")]
    pub posterior_mode: Option<Json<PosteriorMode>>,
}

/// A model version as listed: everything but the engine's result and the prediction points,
/// which a list does not show and which are the bulk of a row.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct ModelSummaryRow {
    pub version: i64,
    pub job_id: JobId,
    pub estimator: String,
    pub solver_status: String,
    pub sessions_used: i64,
    #[sqlx(rename = "shadow_json")]
    pub shadow: Json<ShadowCheck>,
    #[sqlx(try_from = "super::Flag")]
    pub accepted: bool,
    pub created_at: Timestamp,
}

/// What a new version carries.
pub struct NewModel<'a> {
    pub patient_id: PatientId,
    pub job_id: JobId,
    pub estimator: &'a str,
    pub solver_status: &'a str,
    pub session_ids: &'a [SessionId],
    pub result: &'a InferenceResult,
    pub prediction: &'a [PredictionPoint],
    pub shadow: &'a ShadowCheck,
    pub shadow_candidate: Option<&'a ShadowCandidate>,
    pub posterior_mode: Option<&'a PosteriorMode>,
    pub accepted: bool,
}

const COLUMNS: &str = "patient_id, version, job_id, estimator, solver_status, sessions_used, \
     session_ids, result_json, prediction_json, shadow_json, shadow_candidate_json, \
     posterior_mode_json, accepted, created_at";

/// [`COLUMNS`] as a select list, each with `prefix` (a table alias and its dot); `accepted` read
/// as an integer (see [`super::Flag`]).
fn select_list(prefix: &str) -> String {
    COLUMNS
        .split(", ")
        .map(|c| match c {
            "accepted" => format!("CAST({prefix}accepted AS INTEGER) AS accepted"),
            c => format!("{prefix}{c}"),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Store a new version (the next number for the patient); when `accepted`, make it current.
/// Run inside the transaction that also marks the job succeeded.
pub async fn insert(conn: &mut AnyConnection, m: &NewModel<'_>) -> anyhow::Result<i64> {
    let version: i64 = sqlx::query_scalar(
        "SELECT COALESCE(MAX(version), 0) + 1 FROM model_versions WHERE patient_id = $1",
    )
    .bind(m.patient_id)
    .fetch_one(&mut *conn)
    .await?;
    let now = super::now();
    sqlx::query(
        "INSERT INTO model_versions (patient_id, version, job_id, estimator, solver_status, \
         sessions_used, session_ids, result_json, prediction_json, shadow_json, \
         shadow_candidate_json, posterior_mode_json, accepted, created_at) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14)",
    )
    .bind(m.patient_id)
    .bind(version)
    .bind(m.job_id)
    .bind(m.estimator)
    .bind(m.solver_status)
    .bind(m.session_ids.len() as i64)
    .bind(Json(m.session_ids))
    .bind(Json(m.result))
    .bind(Json(m.prediction))
    .bind(Json(m.shadow))
    .bind(m.shadow_candidate.map(Json))
    .bind(m.posterior_mode.map(Json))
    .bind(m.accepted)
    .bind(now)
    .execute(&mut *conn)
    .await?;
    if m.accepted {
        sqlx::query(
            "INSERT INTO current_models (patient_id, version, updated_at) VALUES ($1, $2, $3) \
             ON CONFLICT (patient_id) DO UPDATE SET version = excluded.version, updated_at = excluded.updated_at",
        )
        .bind(m.patient_id)
        .bind(version)
        .bind(now)
        .execute(conn)
        .await?;
    }
    Ok(version)
}

/// A patient's versions, newest first.
pub async fn list_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Vec<ModelSummaryRow>> {
    sqlx::query_as(
        "SELECT version, job_id, estimator, solver_status, sessions_used, shadow_json, \
         CAST(accepted AS INTEGER) AS accepted, \
         created_at FROM model_versions WHERE patient_id = $1 ORDER BY version DESC",
    )
    .bind(patient_id)
    .fetch_all(conn)
    .await
}

pub async fn get(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    version: i64,
) -> sqlx::Result<Option<ModelRow>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {} FROM model_versions WHERE patient_id = $1 AND version = $2",
        select_list("")
    )))
    .bind(patient_id)
    .bind(version)
    .fetch_optional(conn)
    .await
}

/// The patient's newest version, current or not.
pub async fn newest(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Option<ModelRow>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {} FROM model_versions WHERE patient_id = $1 ORDER BY version DESC LIMIT 1",
        select_list("")
    )))
    .bind(patient_id)
    .fetch_optional(conn)
    .await
}

/// The current model, if the patient has one.
pub async fn current(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<Option<ModelRow>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {} FROM model_versions m JOIN current_models c \
         ON c.patient_id = m.patient_id AND c.version = m.version WHERE m.patient_id = $1",
        select_list("m.")
    )))
    .bind(patient_id)
    .fetch_optional(conn)
    .await
}

pub async fn count_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> sqlx::Result<i64> {
    sqlx::query_scalar("SELECT COUNT(*) FROM model_versions WHERE patient_id = $1")
        .bind(patient_id)
        .fetch_one(conn)
        .await
}

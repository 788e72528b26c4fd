//! Inference jobs and model versions: `POST /patients/{id}/inference`, `GET /jobs/{id}`,
//! `GET /patients/{id}/jobs`, `GET /patients/{id}/models[/current|/{version}]`.
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use serde::Serialize;

use crate::auth::Staff;
use crate::auth::access::{PatientAction, authorize_patient, read_clinical};
use crate::db;
use crate::db::audit::Actor;
use crate::db::jobs::Job;
use crate::db::models::ModelRow;
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients/{patient_id}/inference", post(request_inference))
        .route("/patients/{patient_id}/jobs", get(list_jobs))
        .route("/jobs/{job_id}", get(get_job))
        .route("/patients/{patient_id}/models", get(list_models))
        .route(
            "/patients/{patient_id}/models/current",
            get(get_current_model),
        )
        .route("/patients/{patient_id}/models/{version}", get(get_model))
}

/// Queue an inference job for the patient (coalesced with one already queued). Therapists only.
#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/inference", tag = "inference",
    responses((status = 202, body = Job), (status = 403), (status = 404)))]
pub async fn request_inference(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<(StatusCode, ApiJson<Job>)> {
    let mut tx = db::begin_write(&state.db).await?;
    authorize_patient(&mut tx, &user, &patient_id, PatientAction::EditGoals).await?;
    let job = db::jobs::enqueue(&mut tx, &patient_id, "on_demand", Some(&user.id)).await?;
    db::audit::record(
        &mut tx,
        Actor::User(&user.id),
        "create",
        Some(&patient_id),
        "inference_job",
        Some(&job.id),
    )
    .await?;
    tx.commit().await?;
    state.jobs.wake();
    Ok((StatusCode::ACCEPTED, ApiJson(job)))
}

/// A job's state and progress (`iteration` of `max_iterations`).
#[utoipa::path(get, path = "/api/v1/jobs/{job_id}", tag = "inference",
    responses((status = 200, body = Job), (status = 404)))]
pub async fn get_job(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(job_id): Path<String>,
) -> Result<ApiJson<Job>> {
    let mut conn = state.db.acquire().await?;
    let job = db::jobs::get(&mut conn, &job_id)
        .await?
        .ok_or(ApiError::NotFound)?;
    read_clinical(
        &mut conn,
        &user,
        &job.patient_id,
        "read",
        "inference_job",
        Some(&job.id),
    )
    .await?;
    Ok(ApiJson(job))
}

/// The patient's latest 50 jobs, newest first.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/jobs", tag = "inference",
    responses((status = 200, body = [Job]), (status = 404)))]
pub async fn list_jobs(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<Vec<Job>>> {
    let mut conn = state.db.acquire().await?;
    read_clinical(&mut conn, &user, &patient_id, "list", "inference_job", None).await?;
    Ok(ApiJson(
        db::jobs::list_for_patient(&mut conn, &patient_id, 50).await?,
    ))
}

/// A model version as listed.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ModelSummary {
    pub version: i64,
    pub job_id: String,
    pub estimator: String,
    pub solver_status: String,
    pub sessions_used: i64,
    /// Whether the shadow check let it become current when it was made.
    pub accepted: bool,
    /// Whether it is the current model now.
    pub current: bool,
    pub created_at: String,
    /// The shadow check: both scores and the decision.
    pub shadow: serde_json::Value,
}

/// A model version in full.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ModelView {
    #[serde(flatten)]
    pub summary: ModelSummary,
    pub session_ids: Vec<String>,
    /// The engine's result: θ (by name, raw and block-centred), K by advice set, α, the
    /// per-iteration θ, K, NLL and MSE, the max-margin solution, solver status and timings.
    pub result: serde_json::Value,
    /// Prediction experiment (thesis Fig. 5.3): squared duration error by sessions seen.
    pub prediction: serde_json::Value,
}

fn summary(row: &ModelRow, current: Option<i64>) -> anyhow::Result<ModelSummary> {
    Ok(ModelSummary {
        version: row.version,
        job_id: row.job_id.clone(),
        estimator: row.estimator.clone(),
        solver_status: row.solver_status.clone(),
        sessions_used: row.sessions_used,
        accepted: row.accepted,
        current: current == Some(row.version),
        created_at: row.created_at.clone(),
        shadow: serde_json::from_str(&row.shadow_json)?,
    })
}

pub fn model_view(row: &ModelRow, current: Option<i64>) -> anyhow::Result<ModelView> {
    Ok(ModelView {
        summary: summary(row, current)?,
        session_ids: serde_json::from_str(&row.session_ids)?,
        result: serde_json::from_str(&row.result_json)?,
        prediction: serde_json::from_str(&row.prediction_json)?,
    })
}

async fn current_version(
    conn: &mut sqlx::SqliteConnection,
    patient_id: &str,
) -> sqlx::Result<Option<i64>> {
    Ok(db::models::current(conn, patient_id)
        .await?
        .map(|m| m.version))
}

/// Every model version of the patient, newest first.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/models", tag = "inference",
    responses((status = 200, body = [ModelSummary]), (status = 404)))]
pub async fn list_models(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<Vec<ModelSummary>>> {
    let mut conn = state.db.acquire().await?;
    read_clinical(&mut conn, &user, &patient_id, "list", "model", None).await?;
    let current = current_version(&mut conn, &patient_id).await?;
    let rows = db::models::list_for_patient(&mut conn, &patient_id).await?;
    Ok(ApiJson(
        rows.iter()
            .map(|r| summary(r, current))
            .collect::<anyhow::Result<_>>()?,
    ))
}

/// The model rankings and reports use now; 404 before the first.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/models/current", tag = "inference",
    responses((status = 200, body = ModelView), (status = 404)))]
pub async fn get_current_model(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<ModelView>> {
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadClinical).await?;
    let row = db::models::current(&mut conn, &patient_id)
        .await?
        .ok_or(ApiError::NotFound)?;
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "read",
        Some(&patient_id),
        "model",
        Some(&row.version.to_string()),
    )
    .await?;
    Ok(ApiJson(model_view(&row, Some(row.version))?))
}

/// One model version.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/models/{version}", tag = "inference",
    responses((status = 200, body = ModelView), (status = 404)))]
pub async fn get_model(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path((patient_id, version)): Path<(String, String)>,
) -> Result<ApiJson<ModelView>> {
    let version: i64 = version
        .parse()
        .map_err(|_| ApiError::invalid("version", "a model version is a positive whole number"))?;
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadClinical).await?;
    let row = db::models::get(&mut conn, &patient_id, version)
        .await?
        .ok_or(ApiError::NotFound)?;
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "read",
        Some(&patient_id),
        "model",
        Some(&version.to_string()),
    )
    .await?;
    let current = current_version(&mut conn, &patient_id).await?;
    Ok(ApiJson(model_view(&row, current)?))
}

//! Inference jobs and model versions: `POST /patients/{id}/inference`, `GET /jobs/{id}`,
//! `GET /patients/{id}/jobs`, `GET /patients/{id}/models[/current|/{version}]`. Thin adapters
//! over [`crate::service::models`].
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::{get, post};

use super::StaffPatient;
use crate::auth::Staff;
use crate::db::jobs::Job;
use crate::domain::{JobId, PatientId};
use crate::error::Result;
use crate::extract::{ApiJson, ApiPath};
use crate::service::models::{self as service, ModelSummary, ModelView};
use crate::state::AppState;

/// How many jobs the job list shows.
const JOBS_LISTED: i64 = 50;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/api/v1/patients/{patient_id}/inference",
            post(request_inference),
        )
        .route("/api/v1/patients/{patient_id}/jobs", get(list_jobs))
        .route("/api/v1/jobs/{job_id}", get(get_job))
        .route("/api/v1/patients/{patient_id}/models", get(list_models))
        .route(
            "/api/v1/patients/{patient_id}/models/current",
            get(get_current_model),
        )
        .route(
            "/api/v1/patients/{patient_id}/models/{version}",
            get(get_model),
        )
}

/// Queue an inference job for the patient (coalesced with one already queued). Therapists only.
#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/inference", tag = "inference", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 202, body = Job), (status = 403), (status = 404)))]
pub async fn request_inference(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(patient_id): ApiPath<PatientId>,
) -> Result<(StatusCode, ApiJson<Job>)> {
    let job = service::request_job(&state.db, &user, patient_id).await?;
    state.jobs.wake();
    Ok((StatusCode::ACCEPTED, ApiJson(job)))
}

/// A job's state and progress (`iteration` of `max_iterations`).
#[utoipa::path(get, path = "/api/v1/jobs/{job_id}", tag = "inference", params(("job_id" = crate::domain::JobId, Path)),
    responses((status = 200, body = Job), (status = 404)))]
pub async fn get_job(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(job_id): ApiPath<JobId>,
) -> Result<ApiJson<Job>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::job(&mut conn, &user, job_id).await?))
}

/// The patient's latest 50 jobs, newest first.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/jobs", tag = "inference", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = [Job]), (status = 404)))]
pub async fn list_jobs(mut p: StaffPatient) -> Result<ApiJson<Vec<Job>>> {
    Ok(ApiJson(
        service::jobs(&mut p.conn, &p.guard, JOBS_LISTED).await?,
    ))
}

/// Every model version of the patient, newest first.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/models", tag = "inference", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = [ModelSummary]), (status = 404)))]
pub async fn list_models(mut p: StaffPatient) -> Result<ApiJson<Vec<ModelSummary>>> {
    Ok(ApiJson(service::list(&mut p.conn, &p.guard).await?))
}

/// The model rankings and reports use now; 404 before the first.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/models/current", tag = "inference", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = ModelView), (status = 404)))]
pub async fn get_current_model(mut p: StaffPatient) -> Result<ApiJson<ModelView>> {
    Ok(ApiJson(service::current(&mut p.conn, &p.guard).await?))
}

/// One model version.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/models/{version}", tag = "inference", params(("patient_id" = crate::domain::PatientId, Path), ("version" = i64, Path)),
    responses((status = 200, body = ModelView), (status = 404)))]
pub async fn get_model(
    mut p: StaffPatient,
    ApiPath(path): ApiPath<(PatientId, i64)>,
) -> Result<ApiJson<ModelView>> {
    Ok(ApiJson(service::get(&mut p.conn, &p.guard, path.1).await?))
}

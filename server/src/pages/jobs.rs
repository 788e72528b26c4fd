//! Inference jobs: `POST /patients/{id}/inference` (run again), `GET /jobs/{id}` (progress page,
//! refreshed by a `<noscript>` meta refresh without JavaScript, or in place by `/static/app.js`
//! polling `GET /jobs/{id}/progress`, the cookie-authenticated twin of `GET /api/v1/jobs/{id}`).
use askama::Template;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Form, Json, Router};
use serde::Deserialize;

use super::patients::Nav;
use super::via_api::{args, body, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::api::inference as api;
use crate::api::patients as api_patients;
use crate::auth::web::PageUser;
use crate::db::jobs::Job;
use crate::db::patients::Patient;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients/{patient_id}/inference", post(request_inference))
        .route("/jobs/{job_id}", get(show_job))
        .route("/jobs/{job_id}/progress", get(job_progress))
}

#[derive(Deserialize)]
struct CsrfForm {
    #[serde(default)]
    csrf: String,
}

async fn request_inference(
    State(state): State<AppState>,
    user: PageUser,
    Path(patient_id): Path<String>,
    Form(form): Form<CsrfForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let (s, staff, p) = args(&state, &user, patient_id);
    let (_, crate::extract::ApiJson(job)) = api::request_inference(s, staff, p)
        .await
        .map_err(PageError::from)?;
    Ok(Redirect::to(&format!("/jobs/{}", job.id)).into_response())
}

/// Progress in percent, for the bar.
pub fn percent(job: &Job) -> i64 {
    match job.state.as_str() {
        "succeeded" => 100,
        _ if job.max_iterations > 0 => (job.iteration * 100 / job.max_iterations).clamp(0, 100),
        _ => 0,
    }
}

/// Whether the job may still change.
pub fn live(job: &Job) -> bool {
    matches!(job.state.as_str(), "queued" | "running")
}

#[derive(Template)]
#[template(path = "job.html")]
struct JobPage {
    title: String,
    nav: Nav,
    patient: Patient,
    job: Job,
    percent: i64,
    live: bool,
}

async fn show_job(
    State(state): State<AppState>,
    user: PageUser,
    Path(job_id): Path<String>,
) -> Result<HtmlTemplate<JobPage>, PageError> {
    let (s, staff, p) = args(&state, &user, job_id);
    let job = body(api::get_job(s, staff, p).await)?;
    let (s, staff, p) = args(&state, &user, job.patient_id.clone());
    let patient = body(api_patients::get_patient(s, staff, p).await)?;
    Ok(HtmlTemplate(JobPage {
        title: format!("Inference job · {}", patient.display_name),
        nav: Nav::from(&user),
        percent: percent(&job),
        live: live(&job),
        patient,
        job,
    }))
}

async fn job_progress(
    State(state): State<AppState>,
    user: PageUser,
    Path(job_id): Path<String>,
) -> Result<Json<Job>, PageError> {
    let (s, staff, p) = args(&state, &user, job_id);
    Ok(Json(body(api::get_job(s, staff, p).await)?))
}

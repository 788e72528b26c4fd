//! Inference jobs: `POST /patients/{id}/inference` (run again), `GET /jobs/{id}` (progress page,
//! refreshed by a `<noscript>` meta refresh without JavaScript, or in place by `/static/app.js`
//! polling `GET /jobs/{id}/progress`, the cookie-authenticated twin of `GET /api/v1/jobs/{id}`).
use askama::Template;
use axum::extract::State;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Form, Json, Router};
use serde::Deserialize;

use super::layout::{Nav, PagePath, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::auth::web::PageUser;
use crate::db::jobs::Job;
use crate::db::patients::Patient;
use crate::domain::{JobId, JobState, PatientId};
use crate::service::{models, patients};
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
    PagePath(patient_id): PagePath<PatientId>,
    Form(form): Form<CsrfForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let job = models::request_job(&state.db, &user.user, patient_id).await?;
    state.jobs.wake();
    Ok(Redirect::to(&format!("/jobs/{}", job.id)).into_response())
}

/// Progress in percent, for the bar.
pub fn percent(job: &Job) -> i64 {
    match job.state {
        JobState::Succeeded => 100,
        _ if job.max_iterations > 0 => (job.iteration * 100 / job.max_iterations).clamp(0, 100),
        _ => 0,
    }
}

/// Whether the job may still change.
pub fn live(job: &Job) -> bool {
    !job.state.is_finished()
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
    PagePath(job_id): PagePath<JobId>,
) -> Result<HtmlTemplate<JobPage>, PageError> {
    let mut conn = state.db.acquire().await?;
    let (job, guard) = models::job_and_guard(&mut conn, &user.user, job_id).await?;
    let patient = patients::get(&mut conn, &guard).await?;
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
    PagePath(job_id): PagePath<JobId>,
) -> Result<Json<Job>, PageError> {
    let mut conn = state.db.acquire().await?;
    Ok(Json(models::job(&mut conn, &user.user, job_id).await?))
}

//! Inference jobs: `POST /patients/{id}/inference` (run again), `GET /jobs/{id}` (progress page,
//! refreshed by a `<noscript>` meta refresh without JavaScript, or in place by `/static/app.js`
//! polling `GET /jobs/{id}/progress`, the cookie-authenticated twin of `GET /api/v1/jobs/{id}`
//! with the page's words and local times beside the raw fields, so that a job that finishes
//! while the page is open shows its outcome as a reload would).
use askama::Template;
use axum::extract::State;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Form, Json, Router};
use serde::{Deserialize, Serialize};

use super::layout::{Nav, PagePath, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::auth::web::PageUser;
use crate::db::jobs::Job;
use crate::db::patients::Patient;
use crate::domain::{JobId, JobOutcome, JobReason, JobState, PatientId, Timestamp};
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

/// A job as its page shows it: the stored job, and in words and the patient's local time what
/// the page prints (the progress poll sends the same, so the page updates to what a reload
/// would show).
#[derive(Serialize)]
pub struct JobView {
    #[serde(flatten)]
    pub job: Job,
    pub percent: i64,
    pub live: bool,
    pub reason_words: &'static str,
    pub queued_local: String,
    pub started_local: Option<String>,
    pub finished_local: Option<String>,
    /// What came of it, in a sentence (`None` while it runs).
    pub outcome_words: Option<String>,
    /// "2 of 7 iterations" while it runs; how far it went once finished.
    pub progress_words: String,
}

impl JobView {
    pub fn new(job: Job, timezone: &str) -> JobView {
        let local = |t: Option<Timestamp>| t.map(|t| t.local_second(timezone));
        JobView {
            percent: percent(&job),
            live: live(&job),
            reason_words: match job.reason {
                JobReason::Sessions => "new sessions arrived",
                JobReason::OnDemand => "a therapist asked",
                JobReason::Demo => "demo data",
            },
            queued_local: job.created_at.local_second(timezone),
            started_local: local(job.started_at),
            finished_local: local(job.finished_at),
            outcome_words: outcome_words(&job),
            progress_words: progress_words(&job),
            job,
        }
    }
}

fn outcome_words(job: &Job) -> Option<String> {
    let v = job
        .model_version
        .map(|v| format!("v{v}"))
        .unwrap_or_else(|| "the model".into());
    Some(match (job.state, job.outcome) {
        (JobState::Queued | JobState::Running, _) => return None,
        (_, Some(JobOutcome::Current)) => format!("New model {v} is in use now."),
        (_, Some(JobOutcome::KeptPrevious)) => format!(
            "Model {v} was stored, but the previous model stays in use: it predicted choices better."
        ),
        (_, Some(JobOutcome::Unchanged)) => format!(
            "No new sessions since {v}: there was nothing new to learn, so no new version was made."
        ),
        (_, Some(JobOutcome::Superseded)) => {
            "Stopped by a server restart; a newer job covers its sessions.".into()
        }
        (JobState::Failed, None) => "Failed; the previous model stays in use.".into(),
        (_, None) => "Finished.".into(),
    })
}

fn progress_words(job: &Job) -> String {
    match job.state {
        JobState::Queued => "Waiting for a free worker".into(),
        JobState::Running => format!(
            "{} of at most {} iterations",
            job.iteration, job.max_iterations
        ),
        _ if job.iteration == 0 => "No iterations were needed".into(),
        _ => format!(
            "Finished after {} of at most {} iterations",
            job.iteration, job.max_iterations
        ),
    }
}

#[derive(Template)]
#[template(path = "job.html")]
struct JobPage {
    title: String,
    nav: Nav,
    patient: Patient,
    view: JobView,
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
        view: JobView::new(job, &patient.timezone),
        patient,
    }))
}

async fn job_progress(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(job_id): PagePath<JobId>,
) -> Result<Json<JobView>, PageError> {
    let mut conn = state.db.acquire().await?;
    let (job, guard) = models::job_and_guard(&mut conn, &user.user, job_id).await?;
    let timezone = guard.patient()?.timezone.clone();
    Ok(Json(JobView::new(job, &timezone)))
}

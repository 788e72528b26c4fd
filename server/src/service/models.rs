//! Inference jobs and model versions: therapists queue a job; linked staff follow its progress
//! and read the model versions it stored.
use serde::Serialize;
use sqlx::{AnyConnection, AnyPool};

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::db;
use crate::db::jobs::Job;
use crate::db::models::{ModelRow, ModelSummaryRow};
use crate::db::users::User;
use crate::domain::{Action, Entity, JobId, JobReason, PatientId, SessionId, Timestamp};
use crate::error::{ApiError, Result};
use crate::inference::engine::ShadowCheck;
use orirl::inference::InferenceResult;
use orirl::prediction::PredictionPoint;

/// A model version as listed.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ModelSummary {
    pub version: i64,
    pub job_id: JobId,
    pub estimator: String,
    pub solver_status: String,
    pub sessions_used: i64,
    /// Whether the shadow check let it become current when it was made.
    pub accepted: bool,
    /// Whether it is the current model now.
    pub current: bool,
    pub created_at: Timestamp,
    /// The shadow check: both scores and the decision.
    #[schema(value_type = Object)]
    pub shadow: ShadowCheck,
}

/// A model version in full.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ModelView {
    #[serde(flatten)]
    pub summary: ModelSummary,
    pub session_ids: Vec<SessionId>,
    /// The engine's result: θ (by name, raw and block-centred), K by advice set, α, the
    /// per-iteration θ, K, NLL and MSE, the max-margin solution, solver status and timings.
    #[schema(value_type = Object)]
    pub result: InferenceResult,
    /// Prediction experiment (thesis Fig. 5.3): squared duration error by sessions seen.
    #[schema(value_type = Vec<Object>)]
    pub prediction: Vec<PredictionPoint>,
}

fn summary(row: &ModelSummaryRow, current: Option<i64>) -> ModelSummary {
    ModelSummary {
        version: row.version,
        job_id: row.job_id,
        estimator: row.estimator.clone(),
        solver_status: row.solver_status.clone(),
        sessions_used: row.sessions_used,
        accepted: row.accepted,
        current: current == Some(row.version),
        created_at: row.created_at,
        shadow: row.shadow.0.clone(),
    }
}

fn view(row: ModelRow, current: Option<i64>) -> ModelView {
    ModelView {
        summary: summary(&row.summary, current),
        session_ids: row.session_ids.0,
        result: row.result.0,
        prediction: row.prediction.0,
    }
}

async fn current_version(conn: &mut AnyConnection, patient: PatientId) -> Result<Option<i64>> {
    Ok(db::models::current(conn, patient)
        .await?
        .map(|m| m.summary.version))
}

/// Queues an inference job for the patient (coalesced with one already queued; therapists).
pub async fn request_job(pool: &AnyPool, caller: &User, patient: PatientId) -> Result<Job> {
    let (mut tx, guard) =
        PatientGuard::write(pool, caller, patient, PatientAction::EditGoals).await?;
    let job = db::jobs::enqueue(&mut tx, patient, JobReason::OnDemand, Some(caller.id)).await?;
    guard
        .audit(
            &mut tx,
            Action::Create,
            Entity::InferenceJob,
            Some(job.id.to_string()),
        )
        .await?;
    tx.commit().await?;
    Ok(job)
}

/// A job's state and progress (its patient's linked staff).
pub async fn job(conn: &mut AnyConnection, caller: &User, id: JobId) -> Result<Job> {
    Ok(job_and_guard(conn, caller, id).await?.0)
}

/// A job and the guard of its patient (a page that also shows the patient needs no second
/// authorisation).
pub async fn job_and_guard(
    conn: &mut AnyConnection,
    caller: &User,
    id: JobId,
) -> Result<(Job, PatientGuard)> {
    let job = db::jobs::get(conn, id).await?.ok_or(ApiError::NotFound)?;
    let guard = PatientGuard::staff(conn, caller, job.patient_id).await?;
    guard
        .read(
            conn,
            PatientAction::ReadDiagnostics,
            Action::Read,
            Entity::InferenceJob,
            Some(id.to_string()),
        )
        .await?;
    Ok((job, guard))
}

/// The patient's latest jobs, newest first.
pub async fn jobs(conn: &mut AnyConnection, guard: &PatientGuard, limit: i64) -> Result<Vec<Job>> {
    guard
        .read(
            conn,
            PatientAction::ReadDiagnostics,
            Action::List,
            Entity::InferenceJob,
            None,
        )
        .await?;
    Ok(db::jobs::list_for_patient(conn, guard.patient_id(), limit).await?)
}

/// Every model version of the patient, newest first.
pub async fn list(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<Vec<ModelSummary>> {
    guard
        .read(
            conn,
            PatientAction::ReadDiagnostics,
            Action::List,
            Entity::Model,
            None,
        )
        .await?;
    let current = current_version(conn, guard.patient_id()).await?;
    let rows = db::models::list_for_patient(conn, guard.patient_id()).await?;
    Ok(rows.iter().map(|r| summary(r, current)).collect())
}

/// The model rankings and reports use now; 404 before the first.
pub async fn current(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<ModelView> {
    guard.allow(PatientAction::ReadDiagnostics)?;
    let row = db::models::current(conn, guard.patient_id())
        .await?
        .ok_or(ApiError::NotFound)?;
    guard
        .audit(
            conn,
            Action::Read,
            Entity::Model,
            Some(row.summary.version.to_string()),
        )
        .await?;
    let version = row.summary.version;
    Ok(view(row, Some(version)))
}

/// One model version.
pub async fn get(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
    version: i64,
) -> Result<ModelView> {
    guard.allow(PatientAction::ReadDiagnostics)?;
    let row = db::models::get(conn, guard.patient_id(), version)
        .await?
        .ok_or(ApiError::NotFound)?;
    guard
        .audit(conn, Action::Read, Entity::Model, Some(version.to_string()))
        .await?;
    let current = current_version(conn, guard.patient_id()).await?;
    Ok(view(row, current))
}

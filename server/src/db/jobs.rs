//! Inference jobs: a durable queue in the database, coalesced per patient.
//!
//! At most one job per patient is `queued` (a partial unique index enforces it), so a burst of
//! uploads makes one job; an upload that arrives while a job runs queues exactly one more, which
//! will see the new sessions.
//!
//! A running job holds a lease (`lease_until`) that its worker renews. On SQLite one process
//! owns the queue: a job found `running` at start-up was cut off by a stop and goes back to
//! `queued`. On PostgreSQL replicas share it: workers claim with `FOR UPDATE SKIP LOCKED`, and
//! only a job whose lease ran out (its worker died) goes back to `queued`.
//!
//! A claim is fenced by its attempt number: a worker's writes to its job (progress, lease,
//! outcome) name the attempt it claimed and change nothing once the job was claimed again, so a
//! worker that was only slow (its lease lapsed while it still ran) cannot store a second model
//! or close a job another worker now runs.
use serde::Serialize;
use sqlx::AnyConnection;

use crate::domain::{JobId, JobOutcome, JobReason, JobState, PatientId, Timestamp, UserId};

/// A job as listed and polled.
#[derive(Debug, Clone, sqlx::FromRow, Serialize, utoipa::ToSchema)]
pub struct Job {
    pub id: JobId,
    pub patient_id: PatientId,
    pub state: JobState,
    pub reason: JobReason,
    pub requested_by: Option<UserId>,
    /// Constraint-generation iteration reached (progress: `iteration` of `max_iterations`).
    pub iteration: i64,
    pub max_iterations: i64,
    /// How many times the job was started (more than 1 after a restart cut it off).
    pub attempts: i64,
    pub error: Option<String>,
    /// The model version the job stored, when it succeeded.
    pub model_version: Option<i64>,
    /// `current` (became current), `kept_previous` (shadow check failed), `superseded` (a
    /// stop cut it off while a newer job for the patient was queued; state `failed`),
    /// `unchanged` (no session since the newest model: no new version; `model_version` names
    /// that one) or none yet.
    pub outcome: Option<JobOutcome>,
    pub created_at: Timestamp,
    pub started_at: Option<Timestamp>,
    pub finished_at: Option<Timestamp>,
}

const COLUMNS: &str = "id, patient_id, state, reason, requested_by, iteration, max_iterations, \
     attempts, error, model_version, outcome, created_at, started_at, finished_at";

/// Queue a job for the patient unless one is already queued; returns the queued job either way.
pub async fn enqueue(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    reason: JobReason,
    requested_by: Option<UserId>,
) -> sqlx::Result<Job> {
    sqlx::query(
        "INSERT INTO inference_jobs (id, patient_id, state, reason, requested_by, created_at) \
         VALUES ($1, $2, 'queued', $3, $4, $5) ON CONFLICT DO NOTHING",
    )
    .bind(JobId::new())
    .bind(patient_id)
    .bind(reason)
    .bind(requested_by)
    .bind(super::now())
    .execute(&mut *conn)
    .await?;
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM inference_jobs WHERE patient_id = $1 AND state = 'queued'"
    )))
    .bind(patient_id)
    .fetch_one(conn)
    .await
}

/// Take the oldest queued job whose patient has no running job, marking it running. Call it in
/// a write transaction (`db::begin_write`): the start time is read once the write lock is held,
/// so a job queued by a transaction that held the lock first is never "started" before it was
/// queued. The later of now and `created_at` keeps the order even if the wall clock steps back (a
/// `CASE`: SQLite's two-argument `MAX` is PostgreSQL's `GREATEST`, and neither has the other).
///
/// On PostgreSQL it may run in a plain transaction beside other workers': `SKIP LOCKED` passes
/// over a row another worker is claiming. The outer `state = 'queued'` is not redundant: with
/// the sub-select alone, eight claimers side by side took the same job up to four times, some
/// after it had been closed (`replicas::workers_claiming_side_by_side_never_take_one_job_twice`;
/// first seen as two servers starting together under `scripts/load.sh --db postgres --replicas
/// 2`). PostgreSQL re-checks an `UPDATE`'s own condition on the latest version of the row it
/// changes, so a job another worker claimed (or closed) just before is left alone; the claim
/// then comes back empty, and the worker claims again at its next wake-up (at most 2 s later).
/// A second job of that patient cannot slip through the "none running" test meanwhile: the
/// unique index allows one queued job per patient, and it is the locked one. (SQLite has no
/// `FOR UPDATE`; there the write lock orders the claims.)
pub async fn claim_next(
    conn: &mut AnyConnection,
    lease_until: Timestamp,
) -> sqlx::Result<Option<Job>> {
    let lock = if conn.backend_name().eq_ignore_ascii_case("postgres") {
        " FOR UPDATE SKIP LOCKED"
    } else {
        ""
    };
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "UPDATE inference_jobs SET state = 'running', attempts = attempts + 1, \
         started_at = CASE WHEN $1 > created_at THEN $1 ELSE created_at END, \
         iteration = 0, lease_until = $2 WHERE state = 'queued' AND id = (SELECT q.id \
         FROM inference_jobs q WHERE q.state = 'queued' AND NOT EXISTS (SELECT 1 \
         FROM inference_jobs r WHERE r.patient_id = q.patient_id AND r.state = 'running') \
         ORDER BY q.created_at, q.id LIMIT 1{lock}) RETURNING {COLUMNS}"
    )))
    .bind(super::now())
    .bind(lease_until)
    .fetch_optional(conn)
    .await
}

/// Moves a running job's lease on; false when the job no longer runs as this `attempt`
/// (finished, or queued again after its lease ran out, or claimed again since).
pub async fn renew_lease(
    conn: &mut AnyConnection,
    id: JobId,
    attempt: i64,
    lease_until: Timestamp,
) -> sqlx::Result<bool> {
    let done = sqlx::query(
        "UPDATE inference_jobs SET lease_until = $1 \
         WHERE id = $2 AND state = 'running' AND attempts = $3",
    )
    .bind(lease_until)
    .bind(id)
    .bind(attempt)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() > 0)
}

/// Running jobs whose lease ran out before `now` (none held one: every claim sets it).
pub async fn count_lapsed(conn: &mut AnyConnection, now: Timestamp) -> sqlx::Result<i64> {
    sqlx::query_scalar(
        "SELECT COUNT(*) FROM inference_jobs WHERE state = 'running' \
         AND (lease_until IS NULL OR lease_until < $1)",
    )
    .bind(now)
    .fetch_one(conn)
    .await
}

/// Put jobs cut off by a stop back in the queue: every running one (`lapsed_before` None: the
/// one process owning a SQLite queue, at start-up), or those whose lease ran out before it. If
/// the patient already has a queued job, the cut-off one is failed with a note instead: the
/// queued one will cover its sessions. Run it in a write transaction.
pub async fn requeue_interrupted(
    conn: &mut AnyConnection,
    lapsed_before: Option<Timestamp>,
) -> sqlx::Result<u64> {
    // `$1 IS NULL`: every running job; else those whose lease lapsed before `$1`.
    const CUT_OFF: &str =
        "state = 'running' AND ($1 IS NULL OR lease_until IS NULL OR lease_until < $1)";
    let covered = sqlx::query(sqlx::AssertSqlSafe(format!(
        "UPDATE inference_jobs SET state = 'failed', outcome = 'superseded', finished_at = $2, \
         error = 'interrupted by a server stop; superseded by a queued job' \
         WHERE {CUT_OFF} AND patient_id IN \
         (SELECT patient_id FROM inference_jobs WHERE state = 'queued')"
    )))
    .bind(lapsed_before)
    .bind(super::now())
    .execute(&mut *conn)
    .await?;
    let requeued = sqlx::query(sqlx::AssertSqlSafe(format!(
        "UPDATE inference_jobs SET state = 'queued', lease_until = NULL WHERE {CUT_OFF}"
    )))
    .bind(lapsed_before)
    .execute(conn)
    .await?;
    Ok(covered.rows_affected() + requeued.rows_affected())
}

/// Records a running job's progress (nothing once `attempt` is no longer the running one).
pub async fn set_progress(
    conn: &mut AnyConnection,
    id: JobId,
    attempt: i64,
    iteration: i64,
    max_iterations: i64,
) -> sqlx::Result<()> {
    sqlx::query(
        "UPDATE inference_jobs SET iteration = $1, max_iterations = $2 \
         WHERE id = $3 AND state = 'running' AND attempts = $4",
    )
    .bind(iteration)
    .bind(max_iterations)
    .bind(id)
    .bind(attempt)
    .execute(conn)
    .await?;
    Ok(())
}

/// Marks a job running as `attempt` succeeded, within the transaction that stores its model;
/// false when it no longer runs as that attempt (the caller then rolls the model back).
pub async fn succeed(
    conn: &mut AnyConnection,
    id: JobId,
    attempt: i64,
    model_version: i64,
    outcome: JobOutcome,
) -> sqlx::Result<bool> {
    let done = sqlx::query(
        "UPDATE inference_jobs SET state = 'succeeded', model_version = $1, outcome = $2, \
         finished_at = CASE WHEN $3 > COALESCE(started_at, created_at) THEN $3 \
         ELSE COALESCE(started_at, created_at) END, error = NULL \
         WHERE id = $4 AND state = 'running' AND attempts = $5",
    )
    .bind(model_version)
    .bind(outcome)
    .bind(super::now())
    .bind(id)
    .bind(attempt)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() > 0)
}

/// Marks a job running as `attempt` failed (nothing once it no longer runs as that attempt).
pub async fn fail(
    conn: &mut AnyConnection,
    id: JobId,
    attempt: i64,
    error: &str,
) -> sqlx::Result<()> {
    sqlx::query(
        "UPDATE inference_jobs SET state = 'failed', error = $1, \
         finished_at = CASE WHEN $2 > COALESCE(started_at, created_at) THEN $2 \
         ELSE COALESCE(started_at, created_at) END \
         WHERE id = $3 AND state = 'running' AND attempts = $4",
    )
    .bind(error)
    .bind(super::now())
    .bind(id)
    .bind(attempt)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn get(conn: &mut AnyConnection, id: JobId) -> sqlx::Result<Option<Job>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM inference_jobs WHERE id = $1"
    )))
    .bind(id)
    .fetch_optional(conn)
    .await
}

/// A patient's jobs, newest first.
pub async fn list_for_patient(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    limit: i64,
) -> sqlx::Result<Vec<Job>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM inference_jobs WHERE patient_id = $1 \
         ORDER BY created_at DESC, id DESC LIMIT $2"
    )))
    .bind(patient_id)
    .bind(limit)
    .fetch_all(conn)
    .await
}

/// Jobs waiting or running, for the queue-depth gauge and tests that wait for quiet.
pub async fn count_unfinished(conn: &mut AnyConnection) -> sqlx::Result<i64> {
    sqlx::query_scalar("SELECT COUNT(*) FROM inference_jobs WHERE state IN ('queued', 'running')")
        .fetch_one(conn)
        .await
}

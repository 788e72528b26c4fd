//! Background inference: a pool of workers draining the durable job queue (`db::jobs`).
//!
//! Uploads and staff requests only insert a job row and wake the pool; the CPU work runs on
//! blocking threads (one worker per core by default), never on the async request path. A job
//! stores its model, its outcome and its `succeeded` state in one transaction, so a stop at any
//! moment leaves either no trace of the model or the whole of it; a job cut off by a stop is
//! queued again and runs once more: at start-up on SQLite (one process owns the queue), on
//! PostgreSQL by any replica's worker once the job's lease ([`JobSettings::lease`]) has run out, since
//! replicas share the queue and a running job may be another one's.
pub mod drift;
pub mod engine;
pub mod teaching;

use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use sqlx::AnyPool;
use tokio::sync::Notify;

use crate::db;
use crate::db::jobs::Job;
use crate::db::models::ModelRow;
use crate::domain::{JobId, JobOutcome};

fn lease_end(lease: Duration) -> crate::domain::Timestamp {
    let now = db::now();
    crate::domain::Timestamp(now.0 + lease)
}

/// Handle to wake the workers when a job is queued. Cheap to clone.
#[derive(Clone, Default)]
pub struct JobQueue {
    wake: Arc<Notify>,
}

impl JobQueue {
    /// Tell an idle worker there may be work.
    pub fn wake(&self) {
        self.wake.notify_waiters();
        self.wake.notify_one();
    }
}

/// Engine settings the server applies to every job (from the configuration).
#[derive(Debug, Clone)]
pub struct JobSettings {
    /// Overrides the QP solver's iteration cap (a tiny cap forces solver failures in tests).
    pub solver_max_iter: Option<u32>,
    /// Rungs of the prediction experiment's ladder (thesis Fig. 5.3; see `engine::ladder`):
    /// a fixed set of training sizes, so later jobs reuse earlier points.
    pub prediction_points: usize,
    /// How long a claimed job stays its worker's without a renewal; the worker renews it every
    /// third of this while the job runs (`--job-lease-s`).
    pub lease: Duration,
}

impl JobSettings {
    /// The settings `config` asks for.
    pub fn from_config(config: &crate::config::Config) -> Self {
        JobSettings {
            solver_max_iter: config.solver_max_iter,
            prediction_points: config.prediction_points,
            lease: Duration::from_secs(config.job_lease_s),
        }
    }
}

impl Default for JobSettings {
    fn default() -> Self {
        JobSettings {
            solver_max_iter: None,
            prediction_points: 24,
            lease: Duration::from_secs(60),
        }
    }
}

/// Re-queue jobs a stop cut off, then start `workers` workers. With 0 workers the server only
/// queues jobs (an API-only process beside one that runs them) and leaves running ones alone.
pub async fn start(
    pool: AnyPool,
    queue: JobQueue,
    settings: JobSettings,
    workers: usize,
) -> anyhow::Result<()> {
    if workers == 0 {
        return Ok(());
    }
    // SQLite: this process owns the queue, so every running job was cut off by its stop.
    // PostgreSQL: other replicas' jobs run on; only lapsed leases are taken back.
    let lapsed_before = match db::backend(&pool) {
        db::Backend::Sqlite => None,
        db::Backend::Postgres => Some(db::now()),
    };
    let mut tx = db::begin_write(&pool).await?;
    let requeued = db::jobs::requeue_interrupted(&mut tx, lapsed_before).await?;
    tx.commit().await?;
    if requeued > 0 {
        tracing::info!(requeued, "re-queued inference jobs cut off by a stop");
    }
    for worker in 0..workers {
        tokio::spawn(work(pool.clone(), queue.clone(), settings.clone(), worker));
    }
    queue.wake();
    Ok(())
}

async fn work(pool: AnyPool, queue: JobQueue, settings: JobSettings, worker: usize) {
    loop {
        let claimed = claim(&pool, settings.lease).await;
        match claimed {
            Ok(Some(job)) => {
                let started = std::time::Instant::now();
                let (id, attempt) = (job.id, job.attempts);
                let renewing = tokio::spawn(renew_lease(pool.clone(), id, attempt, settings.lease));
                let result = run_job(&pool, &settings, job).await;
                renewing.abort();
                crate::ops::recorder::job_finished(
                    result.as_ref().map_or("failed", |o| o.as_str()),
                    started.elapsed(),
                );
                match result {
                    Ok(outcome) => tracing::info!(
                        worker, job = %id, outcome = outcome.as_str(), ms = started.elapsed().as_millis() as u64,
                        "inference job finished"
                    ),
                    // The server is stopping: the job stays `running` in the database and
                    // runs again at the next start, so this is not a failure to record.
                    Err(_) if pool.is_closed() => {
                        tracing::info!(worker, job = %id, "server stopped mid-job; it runs again at the next start");
                        return;
                    }
                    Err(e) if e.is::<TakenOver>() => {
                        tracing::warn!(worker, job = %id, attempt, "{e}");
                    }
                    Err(e) => {
                        tracing::warn!(worker, job = %id, error = %format!("{e:#}"), "inference job failed");
                        if let Err(e) = mark_failed(&pool, id, attempt, &format!("{e:#}")).await {
                            tracing::error!(job = %id, error = %e, "could not record job failure");
                        }
                    }
                }
            }
            Ok(None) => {
                // Idle: wait for a wake-up, polling now and then in case one was missed.
                let _ = tokio::time::timeout(Duration::from_secs(2), queue.wake.notified()).await;
            }
            Err(e) => {
                if pool.is_closed() {
                    return;
                }
                tracing::error!(worker, error = %e, "claiming an inference job");
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        }
        if pool.is_closed() {
            return;
        }
    }
}

/// Claims the next job. On SQLite inside the one write lock; on PostgreSQL in a plain
/// transaction (`claim_next` skips rows other workers hold), after taking back jobs whose
/// worker stopped renewing their lease.
async fn claim(pool: &AnyPool, lease: Duration) -> sqlx::Result<Option<Job>> {
    let mut tx = match db::backend(pool) {
        db::Backend::Sqlite => db::begin_write(pool).await?,
        db::Backend::Postgres => {
            let mut conn = pool.acquire().await?;
            if db::jobs::count_lapsed(&mut conn, db::now()).await? > 0 {
                drop(conn);
                let mut tx = db::begin_write(pool).await?;
                let requeued = db::jobs::requeue_interrupted(&mut tx, Some(db::now())).await?;
                tx.commit().await?;
                tracing::warn!(
                    requeued,
                    "re-queued inference jobs whose worker stopped renewing them"
                );
            }
            pool.begin().await?
        }
    };
    let job = db::jobs::claim_next(&mut tx, lease_end(lease)).await?;
    tx.commit().await?;
    Ok(job)
}

/// Renews the lease of job `id`, running as `attempt`, every third of `lease` until aborted or
/// the job no longer runs as that attempt. A failed renewal is retried at the next tick; the
/// lease covers two misses.
async fn renew_lease(pool: AnyPool, id: JobId, attempt: i64, lease: Duration) {
    loop {
        tokio::time::sleep(lease / 3).await;
        let renewed = async {
            let mut conn = pool.acquire().await?;
            db::jobs::renew_lease(&mut conn, id, attempt, lease_end(lease)).await
        }
        .await;
        match renewed {
            Ok(false) => {
                // Finished, or its lease lapsed and another worker took it: the result this
                // worker is computing will be discarded (`TakenOver`).
                tracing::debug!(job = %id, attempt, "lease no longer held");
                return;
            }
            Ok(true) => {}
            Err(e) if !pool.is_closed() => {
                tracing::warn!(job = %id, error = %e, "renewing an inference job's lease")
            }
            Err(_) => return,
        }
    }
}

async fn mark_failed(pool: &AnyPool, id: JobId, attempt: i64, error: &str) -> sqlx::Result<()> {
    let mut conn = pool.acquire().await?;
    db::jobs::fail(&mut conn, id, attempt, error).await
}

/// A job's result arrived after its lease lapsed and the job was claimed again (or closed):
/// nothing of it is stored, and the job is left to whoever holds it now.
#[derive(Debug, thiserror::Error)]
#[error(
    "inference job taken over by another worker after its lease lapsed; this result is discarded"
)]
struct TakenOver;

/// Whether `newest` already learned from exactly these sessions (so a rerun would refit the same
/// model). A diagnostics override of the solver (`--solver-max-iter`) always refits: it exists
/// to make a job run differently.
fn nothing_new(newest: &ModelRow, input: &engine::EngineInput, settings: &JobSettings) -> bool {
    settings.solver_max_iter.is_none()
        && newest.session_ids.len() == input.sessions.len()
        && newest
            .session_ids
            .iter()
            .zip(&input.sessions)
            .all(|(a, (b, _))| a == b)
}

/// What a job computes after `engine::run`, timed into `output.phases`: the uncertainty and
/// next-session figures, then the drift check on the same sessions (`orirl::drift`), judging
/// with the job's own fit of the history when it has one. CPU-bound: off the async runtime.
pub fn after_fit(
    input: &engine::EngineInput,
    settings: &JobSettings,
    starts: &[(crate::domain::SessionId, crate::domain::Timestamp)],
    untried: &[orirl::task::Task],
    newest: Option<&ModelRow>,
    output: &mut engine::EngineOutput,
) -> anyhow::Result<drift::DriftOutput> {
    let engine_settings = engine::settings(settings)?;
    let t = std::time::Instant::now();
    // Any earlier mode of the patient is a start: Newton ends at the same mode from anywhere.
    let start = newest.and_then(|n| n.posterior_mode.as_ref()).map(|m| &m.0);
    let choices = output.choices.take();
    output.posterior_mode = teaching::annotate(
        input,
        &engine_settings,
        untried,
        &mut output.result,
        start,
        choices,
    );
    output.phases.uncertainty = t.elapsed();
    let t = std::time::Instant::now();
    let history_fit = output.history_fit.take();
    let history_fit = history_fit.as_ref().map(|model| orirl::drift::HistoryFit {
        model,
        held_out: output.history_held_out.as_deref(),
    });
    let drift = drift::run(input, starts, &engine_settings, history_fit);
    output.phases.drift = t.elapsed();
    Ok(drift)
}

/// Load the patient's data, run the engine off the runtime, store the result atomically.
async fn run_job(pool: &AnyPool, settings: &JobSettings, job: Job) -> anyhow::Result<JobOutcome> {
    let mut conn = pool.acquire().await?;
    let input = engine::load_input(&mut conn, job.patient_id).await?;
    let newest = db::models::newest(&mut conn, job.patient_id).await?;
    if let Some(n) = newest.as_ref().filter(|n| nothing_new(n, &input, settings)) {
        // The same sessions would fit the same model again: say so, store no second copy.
        let version = n.summary.version;
        if !db::jobs::succeed(
            &mut conn,
            job.id,
            job.attempts,
            version,
            JobOutcome::Unchanged,
        )
        .await?
        {
            return Err(TakenOver.into());
        }
        return Ok(JobOutcome::Unchanged);
    }
    let previous = db::models::current(&mut conn, job.patient_id).await?;
    let starts = db::drift::session_starts(&mut conn, job.patient_id).await?;
    let untried = teaching::untried_tasks(&mut conn, job.patient_id, &input).await?;
    drop(conn);

    let handle = tokio::runtime::Handle::current();
    let progress_pool = pool.clone();
    let (job_id, attempt) = (job.id, job.attempts);
    let settings = settings.clone();
    let (output, drift) = tokio::task::spawn_blocking(move || {
        // The job's planning ends with this closure, however it ends: the planner's pooled
        // table buffers (up to 32 MB) would otherwise stay with this blocking thread.
        struct Release;
        impl Drop for Release {
            fn drop(&mut self) {
                orirl::planner::release_thread_buffers();
            }
        }
        let _release = Release;
        let mut last_written = std::time::Instant::now() - Duration::from_secs(1);
        let mut output = engine::run(
            &input,
            previous.as_ref(),
            newest.as_ref(),
            &settings,
            &mut |iteration, max| {
                // Progress is advisory: write at most a few times a second, ignore failures.
                if last_written.elapsed() >= Duration::from_millis(200) || iteration == max {
                    last_written = std::time::Instant::now();
                    let pool = progress_pool.clone();
                    let id = job_id;
                    let _ = handle.block_on(async move {
                        let mut conn = pool.acquire().await?;
                        db::jobs::set_progress(&mut conn, id, attempt, iteration as i64, max as i64)
                            .await
                    });
                }
            },
        )?;
        let drift = after_fit(
            &input,
            &settings,
            &starts,
            &untried,
            newest.as_ref(),
            &mut output,
        )?;
        anyhow::Ok((output, drift))
    })
    .await
    .context("inference worker panicked")??;
    let ms = |d: Duration| d.as_millis() as u64;
    let p = output.phases;
    tracing::debug!(
        job = %job_id,
        shadow_ms = ms(p.shadow),
        prediction_ms = ms(p.prediction),
        fit_ms = ms(p.fit),
        uncertainty_ms = ms(p.uncertainty),
        drift_ms = ms(p.drift),
        "inference job phases"
    );

    let mut tx = db::begin_write(pool).await?;
    let version = db::models::insert(
        &mut tx,
        &db::models::NewModel {
            patient_id: job.patient_id,
            job_id: job.id,
            estimator: &output.estimator,
            solver_status: &output.solver_status,
            session_ids: &output.session_ids,
            result: &output.result,
            prediction: &output.prediction,
            shadow: &output.shadow,
            shadow_candidate: output.shadow_candidate.as_ref(),
            posterior_mode: output.posterior_mode.as_ref(),
            accepted: output.accepted,
        },
    )
    .await?;
    db::drift::insert(
        &mut tx,
        job.patient_id,
        version,
        &drift.check,
        drift.since_at,
    )
    .await?;
    let outcome = if output.accepted {
        JobOutcome::Current
    } else {
        JobOutcome::KeptPrevious
    };
    if !db::jobs::succeed(&mut tx, job.id, attempt, version, outcome).await? {
        // Dropping the transaction rolls the model back: the job's new owner stores its own.
        return Err(TakenOver.into());
    }
    // Every replica's plan of the patient shows the current model.
    crate::cache::generation::commit_patient(tx, job.patient_id).await?;
    Ok(outcome)
}

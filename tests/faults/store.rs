//! What the fault tests read from the store after the faults, on SQLite or PostgreSQL: through
//! an `AnyPool` with `$1` placeholders, so one count runs on either backend. The physical check
//! differs: SQLite's `PRAGMA integrity_check` on the file the killed server wrote, PostgreSQL's
//! `amcheck` on the database's tables and indexes.
use std::collections::{HashMap, HashSet};
use std::time::{Duration, Instant};

use server::db::{Backend, Location};
use sqlx::AnyPool;

/// A pool over the test's database (the server's own way of opening it; its migrations are
/// applied already, so this changes nothing).
pub async fn open(db: &Location) -> AnyPool {
    server::db::connect(db.clone())
        .await
        .expect("open the test database")
}

pub async fn scalar(pool: &AnyPool, sql: &'static str) -> i64 {
    sqlx::query_scalar(sql).fetch_one(pool).await.unwrap()
}

/// "ok", or what the backend's own checker found wrong.
///
/// On PostgreSQL the killed processes are clients: the database's files are the PostgreSQL
/// server's, which no fault here touches, so this can only fail on a PostgreSQL bug. It still
/// runs (cheaply, on a small database) so the test states the same thing on both backends, and
/// what a client kill can break, the rows' relations, is counted by the callers.
pub async fn integrity(pool: &AnyPool) -> String {
    match server::db::backend(pool) {
        Backend::Sqlite => sqlx::query_scalar("PRAGMA integrity_check")
            .fetch_one(pool)
            .await
            .unwrap(),
        Backend::Postgres => {
            // The test cluster's user is its superuser, who may create the extension.
            sqlx::query("CREATE EXTENSION IF NOT EXISTS amcheck")
                .execute(pool)
                .await
                .expect("amcheck (PostgreSQL's contrib, in Debian's `postgresql`)");
            let bad_tuples = scalar(
                pool,
                "SELECT COUNT(*) FROM pg_class c JOIN pg_namespace n ON n.oid = c.relnamespace, \
                 LATERAL verify_heapam(c.oid, check_toast => true) v \
                 WHERE n.nspname = 'public' AND c.relkind = 'r'",
            )
            .await;
            // `bt_index_check` raises an error on a corrupt index, and with `true` also checks
            // that every heap tuple has its index entry. (Volatile: the planner keeps the call.)
            let indexes = scalar(
                pool,
                "SELECT COUNT(*) FROM (SELECT bt_index_check(c.oid, true) FROM pg_index i \
                 JOIN pg_class c ON c.oid = i.indexrelid JOIN pg_am a ON a.oid = c.relam \
                 JOIN pg_namespace n ON n.oid = c.relnamespace \
                 WHERE n.nspname = 'public' AND a.amname = 'btree') t",
            )
            .await;
            assert!(indexes > 0, "amcheck checked no index");
            match bad_tuples {
                0 => "ok".into(),
                n => format!("verify_heapam found {n} corrupt tuples"),
            }
        }
    }
}

/// Jobs still `queued` or `running`.
pub async fn open_jobs(pool: &AnyPool) -> i64 {
    scalar(
        pool,
        "SELECT COUNT(*) FROM inference_jobs WHERE state IN ('queued', 'running')",
    )
    .await
}

/// Waits until no job is queued or running (at most `limit`).
pub async fn wait_quiet(pool: &AnyPool, limit: Duration) {
    let quiet = Instant::now();
    loop {
        let open = open_jobs(pool).await;
        if open == 0 {
            return;
        }
        assert!(
            quiet.elapsed() < limit,
            "{open} jobs still open after {limit:?}"
        );
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
}

/// Every stored session id.
pub async fn session_ids(pool: &AnyPool) -> HashSet<String> {
    let ids: Vec<String> = sqlx::query_scalar("SELECT id FROM session_logs")
        .fetch_all(pool)
        .await
        .unwrap();
    ids.into_iter().collect()
}

/// Sessions stored since `before`, checked against what the agents reported.
pub struct SessionCount {
    /// Stored since `before` (each once: the id is the key).
    pub stored: usize,
    /// Of those, checked whole against the agent's activity count.
    pub whole: usize,
    pub aborted: usize,
}

/// Asserts every reported session is stored, for one of `patients`, exactly once and whole (as
/// many activity rows as the agent said it had).
pub async fn check_sessions(
    pool: &AnyPool,
    before: &HashSet<String>,
    reported: &HashMap<String, Option<i64>>,
    patients: &[String],
) -> SessionCount {
    let stored: Vec<(String, String, String)> =
        sqlx::query_as("SELECT id, patient_id, end_reason FROM session_logs")
            .fetch_all(pool)
            .await
            .unwrap();
    let new: Vec<&(String, String, String)> = stored
        .iter()
        .filter(|(id, _, _)| !before.contains(id))
        .collect();
    let new_ids: HashSet<&str> = new.iter().map(|(id, _, _)| id.as_str()).collect();
    let lost: Vec<&String> = reported
        .keys()
        .filter(|id| !new_ids.contains(id.as_str()))
        .collect();
    assert!(
        lost.is_empty(),
        "{} reported sessions are not stored: {lost:?}",
        lost.len()
    );
    let mut whole = 0;
    for (id, patient, _) in &new {
        assert!(patients.contains(patient), "session {id} of a stranger");
        let got: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM session_activities WHERE session_id = $1")
                .bind(id)
                .fetch_one(pool)
                .await
                .unwrap();
        if let Some(Some(want)) = reported.get(id) {
            assert_eq!(
                got, *want,
                "session {id} stored with {got} of {want} activities"
            );
            whole += 1;
        }
    }
    SessionCount {
        stored: new.len(),
        whole,
        aborted: new.iter().filter(|(_, _, end)| end == "aborted").count(),
    }
}

/// Asserts the models are the succeeded jobs' own: each succeeded job names a stored version,
/// each that made a new one (every outcome but `unchanged`) is that version's job, and there are
/// no other models; every current model is a stored one. Returns the number of models.
pub async fn check_models(pool: &AnyPool) -> i64 {
    let orphaned = scalar(
        pool,
        "SELECT COUNT(*) FROM inference_jobs j WHERE j.state = 'succeeded' AND NOT EXISTS \
         (SELECT 1 FROM model_versions m WHERE m.patient_id = j.patient_id \
         AND m.version = j.model_version AND (j.outcome = 'unchanged' OR m.job_id = j.id))",
    )
    .await;
    assert_eq!(orphaned, 0, "succeeded jobs without their model");
    let models = scalar(pool, "SELECT COUNT(*) FROM model_versions").await;
    let made = scalar(
        pool,
        "SELECT COUNT(*) FROM inference_jobs WHERE state = 'succeeded' AND outcome <> 'unchanged'",
    )
    .await;
    assert_eq!(
        models, made,
        "models beside the succeeded jobs that made one"
    );
    let dangling = scalar(
        pool,
        "SELECT COUNT(*) FROM current_models c WHERE NOT EXISTS \
         (SELECT 1 FROM model_versions m WHERE m.patient_id = c.patient_id AND m.version = c.version)",
    )
    .await;
    assert_eq!(dangling, 0, "a current model that does not exist");
    models
}

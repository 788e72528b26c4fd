//! The fault campaign: a real demo server and four real agents (`robot-agent run --simulate`
//! with an accelerated clock), and `kill -9` of the server or an agent at random moments, each
//! victim restarted after a random pause. Then quiescence (the agents drain, the server finishes
//! its jobs) and the count:
//!
//! - every session an agent reported finished (or recovered from its journal) is stored,
//!   exactly once, whole (its activity rows match its log);
//! - no agent refused anything (`rejected/` empty) and every outbox is empty;
//! - no inference job is left `queued` or `running`, every succeeded job's model exists and the
//!   number of models never went down between faults;
//! - the store's own check passes after every server kill and at the end (SQLite's
//!   `PRAGMA integrity_check`; PostgreSQL's `amcheck`, see [`store::integrity`]).
//!
//! On SQLite the server owns its file; with `ROBOTA_TEST_DB=postgres` it runs on a fresh
//! database of the test cluster, with a short job lease: a restarted replica takes back the job
//! a kill cut off only once that job's lease has lapsed, as it cannot tell it from another
//! replica's live one.
use std::path::Path;
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use robota_e2e::agent::{Robot, Server, free_port};
use robota_e2e::testdb::{TestBackend, db_for_dir, test_backend};
use tokio::process::Child;

use crate::agents::{PRESETS, Reported, drain, start_agent};
use crate::store;

/// The server over `dir`'s database, started again after a kill.
async fn start(dir: &Path, port: u16) -> Server {
    match test_backend() {
        TestBackend::Sqlite => Server::start_on_sqlite(dir, port).await,
        TestBackend::Postgres => {
            let db = db_for_dir(dir).await;
            Server::start_with(dir, db, port, &["--job-lease-s", "3"], "server.log").await
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_nine_campaign_loses_nothing() {
    let faults: usize = std::env::var("ROBOTA_FAULTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12);
    let seed: u64 = std::env::var("ROBOTA_FAULT_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let mut server = start(dir.path(), port).await;
    let db = db_for_dir(dir.path()).await;
    let robots: Vec<Robot> = (0..4).map(|i| Robot::new(&server, i, dir.path())).collect();
    let patients: Vec<String> = robots.iter().map(|r| r.patient.clone()).collect();
    let before = {
        let pool = store::open(&db).await;
        let ids = store::session_ids(&pool).await;
        pool.close().await;
        ids
    };
    let reported: Reported = Default::default();
    let mut agents: Vec<Option<Child>> = robots
        .iter()
        .enumerate()
        .map(|(i, r)| Some(start_agent(r, PRESETS[i], seed * 100 + i as u64, &reported)))
        .collect();
    let (mut server_kills, mut agent_kills, mut checks) = (0, 0, 0);
    let mut models_seen = 0i64;
    let started = Instant::now();

    for fault in 0..faults {
        tokio::time::sleep(Duration::from_millis(rng.random_range(200..1500))).await;
        // One in three faults hits the server (at most one victim down at a time keeps the
        // campaign moving); the others hit a random agent.
        if rng.random_range(0..3) == 0 {
            server.stop().await; // SIGKILL
            server_kills += 1;
            // While it is down: the store must be sound and no model may have vanished.
            let pool = store::open(&db).await;
            assert_eq!(
                store::integrity(&pool).await,
                "ok",
                "after server kill {server_kills}"
            );
            let models = store::scalar(&pool, "SELECT COUNT(*) FROM model_versions").await;
            assert!(
                models >= models_seen,
                "models went from {models_seen} to {models}"
            );
            models_seen = models;
            pool.close().await;
            checks += 1;
            tokio::time::sleep(Duration::from_millis(rng.random_range(100..2000))).await;
            server = start(dir.path(), port).await;
        } else {
            let i = rng.random_range(0..agents.len());
            if let Some(mut c) = agents[i].take() {
                let _ = c.kill().await; // SIGKILL
                let _ = c.wait().await;
            }
            agent_kills += 1;
            tokio::time::sleep(Duration::from_millis(rng.random_range(50..800))).await;
            agents[i] = Some(start_agent(
                &robots[i],
                PRESETS[i],
                seed * 100 + fault as u64,
                &reported,
            ));
        }
    }

    drain(&mut agents, &robots, &reported).await;
    // The server finishes every job (the ones a kill cut off were queued again: at restart on
    // SQLite, once their lease lapsed on PostgreSQL).
    let pool = store::open(&db).await;
    store::wait_quiet(&pool, Duration::from_secs(600)).await;
    server.stop().await;

    // The count.
    let reported = reported.lock().unwrap().clone();
    let sessions = store::check_sessions(&pool, &before, &reported, &patients).await;
    assert_eq!(store::open_jobs(&pool).await, 0);
    let models = store::check_models(&pool).await;
    assert!(models >= models_seen);
    let jobs = store::scalar(&pool, "SELECT COUNT(*) FROM inference_jobs").await;
    let failed = store::scalar(
        &pool,
        "SELECT COUNT(*) FROM inference_jobs WHERE state = 'failed'",
    )
    .await;
    assert_eq!(store::integrity(&pool).await, "ok");
    let why: Vec<String> = sqlx::query_scalar(
        "SELECT DISTINCT COALESCE(error, '') FROM inference_jobs WHERE state = 'failed'",
    )
    .fetch_all(&pool)
    .await
    .unwrap();
    if !why.is_empty() {
        eprintln!("failed jobs said: {why:?}");
    }
    eprintln!(
        "fault campaign ({:?}): {} faults ({server_kills} server kill -9, {agent_kills} agent kill -9) in {:.0} s; \
         {} sessions reported by agents, {} stored (each once; {} checked whole against the agent's count; {} aborted), 0 lost; \
         {jobs} inference jobs ({failed} failed, 0 stuck), {models} models (never fewer); \
         store check ok {} times",
        test_backend(),
        server_kills + agent_kills,
        started.elapsed().as_secs_f64(),
        reported.len(),
        sessions.stored,
        sessions.whole,
        sessions.aborted,
        checks + 1,
    );
}

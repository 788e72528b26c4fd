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
//! - `PRAGMA integrity_check` is `ok` after every server kill and at the end.
//!
//! CI runs a short campaign (`ROBOTA_FAULTS`, default 12 faults); the full run is
//! `scripts/fault-campaign.sh` (120 faults, release build).
use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use robota_e2e::agent::{Robot, Server, free_port};
use sqlx::SqlitePool;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::Child;

const PRESETS: [&str; 4] = [
    "back_lover",
    "wrist_avoider",
    "variety_seeker",
    "short_sessions",
];

/// Session ids an agent printed as finished (with their activity count) or recovered from its
/// journal (count unknown), over all its runs.
type Reported = Arc<Mutex<HashMap<String, Option<i64>>>>;

fn parse_reported(line: &str) -> Option<(String, Option<i64>)> {
    let rest = line.strip_prefix("robot-agent: session ")?;
    let mut words = rest.split_whitespace();
    let first = words.next()?;
    if let Some((_, after)) = rest.split_once(" done: ") {
        // "session 3/100000 <uuid> done: 5 activities, …"
        let id = words.next()?.to_string();
        let n = after.split_whitespace().next().and_then(|w| w.parse().ok());
        return Some((id, n));
    }
    rest.contains("was cut off")
        .then(|| (first.to_string(), None))
}

fn note(reported: &Reported, line: &str) {
    if let Some((id, n)) = parse_reported(line) {
        let mut r = reported.lock().unwrap();
        let e = r.entry(id).or_insert(n);
        if e.is_none() {
            *e = n;
        }
    }
}

fn start_agent(robot: &Robot, preset: &str, seed: u64, reported: &Reported) -> Child {
    let seed = seed.to_string();
    let mut child = robot
        .cmd(&[
            "run",
            "--simulate",
            preset,
            "--seed",
            &seed,
            "--speed",
            "1000",
            "--sessions",
            "100000",
            "--session-gap",
            "30",
        ])
        .spawn()
        .expect("spawn agent");
    let stderr = child.stderr.take().unwrap();
    let reported = reported.clone();
    tokio::spawn(async move {
        let mut lines = BufReader::new(stderr).lines();
        while let Ok(Some(l)) = lines.next_line().await {
            note(&reported, &l);
        }
    });
    let stdout = child.stdout.take().unwrap();
    tokio::spawn(async move {
        let mut lines = BufReader::new(stdout).lines();
        while let Ok(Some(_)) = lines.next_line().await {}
    });
    child
}

async fn open_db(path: &Path) -> SqlitePool {
    sqlx::sqlite::SqlitePoolOptions::new()
        .max_connections(1)
        .connect_with(
            sqlx::sqlite::SqliteConnectOptions::new()
                .filename(path)
                .busy_timeout(Duration::from_secs(10)),
        )
        .await
        .unwrap()
}

async fn integrity(pool: &SqlitePool) -> String {
    sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_one(pool)
        .await
        .unwrap()
}

async fn scalar(pool: &SqlitePool, sql: &'static str) -> i64 {
    sqlx::query_scalar(sql).fetch_one(pool).await.unwrap()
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
    let mut server = Server::start_on_sqlite(dir.path(), port).await;
    let db_path = dir.path().join("robota.db");
    let robots: Vec<Robot> = (0..4).map(|i| Robot::new(&server, i, dir.path())).collect();
    let patients: Vec<String> = robots.iter().map(|r| r.patient.clone()).collect();
    let before: HashSet<String> = {
        let pool = open_db(&db_path).await;
        let ids: Vec<String> = sqlx::query_scalar("SELECT id FROM session_logs")
            .fetch_all(&pool)
            .await
            .unwrap();
        pool.close().await;
        ids.into_iter().collect()
    };
    let reported: Reported = Arc::default();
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
            // While it is down: the file must be sound and no model may have vanished.
            let pool = open_db(&db_path).await;
            assert_eq!(
                integrity(&pool).await,
                "ok",
                "after server kill {server_kills}"
            );
            let models = scalar(&pool, "SELECT COUNT(*) FROM model_versions").await;
            assert!(
                models >= models_seen,
                "models went from {models_seen} to {models}"
            );
            models_seen = models;
            pool.close().await;
            checks += 1;
            tokio::time::sleep(Duration::from_millis(rng.random_range(100..2000))).await;
            server = Server::start_on_sqlite(dir.path(), port).await;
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

    // Quiescence: stop the session loops, then let each agent drain its outbox with `sync`.
    for c in agents.iter_mut() {
        if let Some(mut c) = c.take() {
            let _ = c.kill().await;
            let _ = c.wait().await;
        }
    }
    for r in &robots {
        // `sync` recovers a journal the last kill cut off and uploads the outbox.
        for _ in 0..30 {
            let (_code, _out, err) = r.run(&["sync"], Duration::from_secs(60)).await;
            err.lines().for_each(|l| note(&reported, l));
            if r.queued() == 0 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(500)).await;
        }
        assert_eq!(r.queued(), 0, "outbox not empty");
        let rejected = std::fs::read_dir(r.data.join("rejected"))
            .map(|d| d.count())
            .unwrap_or(0);
        assert_eq!(
            rejected,
            0,
            "the server refused logs: see {}",
            r.data.join("rejected").display()
        );
    }
    // The server finishes every job (the ones a kill cut off were re-queued at restart).
    let pool = open_db(&db_path).await;
    let quiet = Instant::now();
    loop {
        let open = scalar(
            &pool,
            "SELECT COUNT(*) FROM inference_jobs WHERE state IN ('queued', 'running')",
        )
        .await;
        if open == 0 {
            break;
        }
        assert!(
            quiet.elapsed() < Duration::from_secs(600),
            "{open} jobs still open after 10 minutes"
        );
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    server.stop().await;

    // The count.
    let stored: Vec<(String, String, String)> =
        sqlx::query_as("SELECT id, patient_id, end_reason FROM session_logs")
            .fetch_all(&pool)
            .await
            .unwrap();
    let reported = reported.lock().unwrap().clone();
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
    // Exactly once and whole: one row per id (the key), and as many activity rows as the
    // agent said the session had.
    let mut whole = 0;
    for (id, patient, _) in &new {
        assert!(patients.contains(patient));
        let got: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM session_activities WHERE session_id = ?")
                .bind(id)
                .fetch_one(&pool)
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
    let aborted = new.iter().filter(|(_, _, end)| end == "aborted").count();
    let stuck = scalar(
        &pool,
        "SELECT COUNT(*) FROM inference_jobs WHERE state IN ('queued', 'running')",
    )
    .await;
    assert_eq!(stuck, 0);
    let orphaned = scalar(
        &pool,
        "SELECT COUNT(*) FROM inference_jobs j WHERE j.state = 'succeeded' \
         AND NOT EXISTS (SELECT 1 FROM model_versions m WHERE m.job_id = j.id)",
    )
    .await;
    assert_eq!(orphaned, 0, "succeeded jobs without their model");
    let dangling = scalar(
        &pool,
        "SELECT COUNT(*) FROM current_models c WHERE NOT EXISTS \
         (SELECT 1 FROM model_versions m WHERE m.patient_id = c.patient_id AND m.version = c.version)",
    )
    .await;
    assert_eq!(dangling, 0, "a current model that does not exist");
    let models = scalar(&pool, "SELECT COUNT(*) FROM model_versions").await;
    assert!(models >= models_seen);
    let jobs = scalar(&pool, "SELECT COUNT(*) FROM inference_jobs").await;
    let failed = scalar(
        &pool,
        "SELECT COUNT(*) FROM inference_jobs WHERE state = 'failed'",
    )
    .await;
    assert_eq!(integrity(&pool).await, "ok");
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
        "fault campaign: {} faults ({server_kills} server kill -9, {agent_kills} agent kill -9) in {:.0} s; \
         {} sessions reported by agents, {} stored (each once; {whole} checked whole against the agent's count; {aborted} aborted), 0 lost; \
         {jobs} inference jobs ({failed} failed, 0 stuck), {models} models (never fewer); \
         integrity_check ok {} times",
        server_kills + agent_kills,
        started.elapsed().as_secs_f64(),
        reported.len(),
        new.len(),
        checks + 1,
    );
}

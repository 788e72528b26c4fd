//! Several replicas on one PostgreSQL database (issue 15): demo servers A and B, both running
//! workers, and one `server worker` process W; four real agents, two uploading through A and
//! two through B, each later moved to the other server. A is killed with SIGKILL while it runs
//! a job ([`crate::claims`] tells whose claim a job is), stays down until B or W has taken that
//! job back (its lease lapsed), then comes back. After quiescence:
//!
//! - every session an agent reported is stored exactly once and whole;
//! - every job ended `succeeded`, or `failed` as `superseded` (a job cut off while a newer one
//!   of its patient was queued: `db::jobs::requeue_interrupted`); none is queued or running;
//! - each job was started once, except those running on A when it died: started once more
//!   (`attempts` 2) and finished by B or W, or superseded without another start; no job
//!   finished twice (the processes' logs);
//! - the models are exactly the succeeded jobs' new versions;
//! - a robot's plan is the same through A and B (one ETag: each answers the other's with 304),
//!   and it carries the current model.
//!
//! On SQLite there is nothing to run: one process owns the queue (a start takes back every
//! running job), so replicas over one file are not a supported set-up.
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use robota_e2e::agent::{Robot, Server, free_port};
use robota_e2e::start_worker;
use robota_e2e::testdb::{TestBackend, db_for_dir, test_backend};
use server::db::Location;
use sqlx::AnyPool;
use time::OffsetDateTime;
use tokio::process::Child;

use crate::agents::{PRESETS, Reported, drain, start_agent};
use crate::claims::{Claimer, Claims, LEASE_A, LEASE_OTHERS, Running, claimer, running};
use crate::store;

/// The logs the processes write in the test's directory, A's first.
const LOGS: [&str; 3] = ["server-a.log", "server-b.log", "worker.log"];

/// (Re)starts server A over `db` on `port`.
async fn start_a(dir: &Path, db: &Location, port: u16) -> Server {
    let lease = LEASE_A.to_string();
    let args = ["--workers", "1", "--job-lease-s", &lease];
    Server::start_with(dir, db.clone(), port, &args, LOGS[0]).await
}

/// The jobs A was running when it died, the number of kills it took and when the last was.
struct Kill {
    cut_off: Vec<Running>,
    kills: usize,
    at: Instant,
}

/// Kills A while it runs a job: for 20 s preferably while B or W runs one too and A's job is of
/// a patient whose robot uploads through A (`on_a`) with no newer job queued, since such a
/// robot cannot upload while A is down, so the job is likely to run again rather than be
/// superseded. A kill that finds A's job finished meanwhile (A died idle) is followed by a
/// restart and another try. A stays down.
async fn kill_mid_job(
    a: &mut Server,
    (dir, db): (&Path, &Location),
    pool: &AnyPool,
    claims: &Claims,
    on_a: &[String],
) -> Kill {
    for kills in 1..=5 {
        let looking = Instant::now();
        loop {
            let jobs = running(pool).await;
            let queued: Vec<String> =
                sqlx::query_scalar("SELECT patient_id FROM inference_jobs WHERE state = 'queued'")
                    .fetch_all(pool)
                    .await
                    .unwrap();
            let now = OffsetDateTime::now_utc();
            let mine: Vec<&Running> = jobs
                .iter()
                .filter(|j| claimer(j, now) == Claimer::A)
                .collect();
            let elsewhere = jobs.iter().any(|j| claimer(j, now) == Claimer::Other);
            let rerun = mine
                .iter()
                .any(|j| on_a.contains(&j.patient_id) && !queued.contains(&j.patient_id));
            let waited = looking.elapsed() > Duration::from_secs(20);
            if !mine.is_empty() && ((elsewhere && rerun) || waited) {
                break;
            }
            assert!(
                looking.elapsed() < Duration::from_secs(120),
                "no job ran on A for 2 minutes"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        a.stop().await; // SIGKILL
        let at = Instant::now();
        // A statement A sent just before it died (a commit) ends within moments; after that its
        // running rows stay as they are until their leases lapse, seconds later.
        tokio::time::sleep(Duration::from_millis(300)).await;
        let cut_off: Vec<Running> = running(pool)
            .await
            .into_iter()
            .filter(|j| {
                let by = claims.whose(j);
                assert_ne!(by, Claimer::Unknown, "cannot tell whose claim {j:?} is");
                by == Claimer::A
            })
            .collect();
        if !cut_off.is_empty() {
            return Kill { cut_off, kills, at };
        }
        *a = start_a(dir, db, a.port).await;
    }
    panic!("A had finished its job at each of 5 kills");
}

/// Waits until no job A died with is still running on its claim (B or W took it back).
async fn wait_taken_back(pool: &AnyPool, kill: &Kill) -> Duration {
    loop {
        let jobs = running(pool).await;
        let still = jobs.iter().any(|j| {
            kill.cut_off
                .iter()
                .any(|c| c.id == j.id && c.attempts == j.attempts)
        });
        if !still {
            return kill.at.elapsed();
        }
        assert!(
            kill.at.elapsed() < Duration::from_secs(60),
            "A's jobs still running on a dead server a minute after the kill"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// `GET /robot/plan` through one server: (status, ETag, body).
async fn plan(
    http: &reqwest::Client,
    server: &Server,
    token: &str,
    etag: Option<&str>,
) -> (u16, String, serde_json::Value) {
    let mut r = http
        .get(format!("{}/api/v1/robot/plan", server.url()))
        .bearer_auth(token);
    if let Some(e) = etag {
        r = r.header("If-None-Match", e);
    }
    let r = r.send().await.unwrap();
    let status = r.status().as_u16();
    let tag = r
        .headers()
        .get("etag")
        .map(|v| v.to_str().unwrap().to_string())
        .unwrap_or_default();
    (status, tag, r.json().await.unwrap_or_default())
}

/// Asserts each robot is served one plan through A and B, carrying its patient's current model.
async fn assert_one_plan(a: &Server, b: &Server, robots: &[Robot], pool: &AnyPool) {
    let http = reqwest::Client::new();
    for (i, r) in robots.iter().enumerate() {
        let (token, _) = a.robot(i);
        let (sa, ea, pa) = plan(&http, a, &token, None).await;
        let (sb, eb, pb) = plan(&http, b, &token, None).await;
        assert_eq!((sa, sb), (200, 200));
        assert_eq!(ea, eb, "robot {i}: A and B serve different plans");
        assert_eq!(pa, pb);
        assert_eq!(plan(&http, b, &token, Some(&ea)).await.0, 304);
        assert_eq!(plan(&http, a, &token, Some(&eb)).await.0, 304);
        let current: Option<i64> =
            sqlx::query_scalar("SELECT version FROM current_models WHERE patient_id = $1")
                .bind(&r.patient)
                .fetch_optional(pool)
                .await
                .unwrap();
        assert_eq!(pa["model"]["model_version"].as_i64(), current, "robot {i}");
    }
}

/// A job as it ended.
#[derive(Debug, sqlx::FromRow)]
struct Ended {
    id: String,
    state: String,
    outcome: Option<String>,
    attempts: i64,
    created_at: String,
    started_at: Option<String>,
    finished_at: Option<String>,
}

/// Asserts each job ended once (the module's rules); returns how many of A's jobs ran again
/// and how many were superseded. `logs` are [`LOGS`]' texts.
async fn assert_jobs_ended_once(pool: &AnyPool, kill: &Kill, logs: &[String]) -> (usize, usize) {
    let jobs: Vec<Ended> = sqlx::query_as(
        "SELECT id, state, outcome, attempts, created_at, started_at, finished_at \
         FROM inference_jobs ORDER BY created_at",
    )
    .fetch_all(pool)
    .await
    .unwrap();
    let finished_in = |log: &str, job: &str| {
        log.lines()
            .filter(|l| l.contains("inference job finished") && l.contains(job))
            .count()
    };
    let (mut again, mut superseded) = (0, 0);
    let mut wrong = Vec::new();
    for job in &jobs {
        let finished: usize = logs.iter().map(|l| finished_in(l, &job.id)).sum();
        let cut = kill.cut_off.iter().find(|c| c.id == job.id);
        let fine = match (cut, job.state.as_str(), job.outcome.as_deref()) {
            (Some(c), "succeeded", _) => {
                again += 1;
                job.attempts == c.attempts + 1
                    && finished == 1
                    && finished_in(&logs[0], &job.id) == 0
            }
            (Some(c), "failed", Some("superseded")) => {
                superseded += 1;
                job.attempts == c.attempts && finished == 0
            }
            // At most: A may have died between a job's commit and its log line.
            (None, "succeeded", _) => job.attempts == 1 && finished <= 1,
            _ => false,
        };
        if !fine {
            let said: Vec<String> = LOGS
                .iter()
                .zip(logs)
                .flat_map(|(name, text)| {
                    text.lines()
                        .filter(|l| l.contains(&job.id))
                        .map(move |l| format!("{name}: {l}"))
                })
                .collect();
            wrong.push(format!(
                "job {} {} ({:?}) after {} start(s); created {}, started {:?}, finished {:?}; \
                 finished {finished} time(s) in the logs: {}",
                job.id,
                job.state,
                job.outcome,
                job.attempts,
                job.created_at,
                job.started_at,
                job.finished_at,
                said.join(" | ")
            ));
        }
    }
    assert!(
        wrong.is_empty(),
        "jobs that did not end once each ({} of {}; A died running {:?}):\n{}",
        wrong.len(),
        jobs.len(),
        kill.cut_off,
        wrong.join("\n")
    );
    (again, superseded)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_server_killed_mid_job_loses_nothing_and_only_its_job_is_taken_back() {
    if test_backend() != TestBackend::Postgres {
        // SQLite: one process owns the queue; there are no replicas to share it.
        return;
    }
    let started = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let db = db_for_dir(dir.path()).await;
    let others = LEASE_OTHERS.to_string();
    let worker_log = std::fs::File::create(dir.path().join(LOGS[2])).unwrap();
    // W first: it applies the migrations, then runs the demo's first jobs beside A.
    let mut worker: Child = start_worker(
        &db,
        &["--workers", "1", "--job-lease-s", &others],
        "info,sqlx=warn",
        Stdio::from(worker_log),
    )
    .await;
    let mut a = start_a(dir.path(), &db, free_port()).await;
    let b_args = ["--workers", "1", "--job-lease-s", &others];
    let mut b = Server::start_with(dir.path(), db.clone(), free_port(), &b_args, LOGS[1]).await;
    let pool = store::open(&db).await;
    let before = store::session_ids(&pool).await;
    let (claims, watcher) = crate::claims::watch(pool.clone());

    let mut robots: Vec<Robot> = (0..4).map(|i| Robot::new(&a, i, dir.path())).collect();
    for r in &mut robots[2..] {
        r.server_url = b.url();
    }
    let patients: Vec<String> = robots.iter().map(|r| r.patient.clone()).collect();
    let reported: Reported = Default::default();
    let mut agents: Vec<Option<Child>> = robots
        .iter()
        .enumerate()
        .map(|(i, r)| Some(start_agent(r, PRESETS[i], 500 + i as u64, &reported)))
        .collect();
    tokio::time::sleep(Duration::from_secs(3)).await;

    let kill = kill_mid_job(&mut a, (dir.path(), &db), &pool, &claims, &patients[..2]).await;
    eprintln!("killed A running {:?}", kill.cut_off);
    let taken_back = wait_taken_back(&pool, &kill).await;
    a = start_a(dir.path(), &db, a.port).await;
    tokio::time::sleep(Duration::from_secs(2)).await;
    // Each robot moves to the other server (its agent killed, its outbox kept).
    for (i, r) in robots.iter_mut().enumerate() {
        if let Some(mut c) = agents[i].take() {
            let _ = c.kill().await;
            let _ = c.wait().await;
        }
        r.server_url = if i < 2 { b.url() } else { a.url() };
        agents[i] = Some(start_agent(r, PRESETS[i], 600 + i as u64, &reported));
    }
    tokio::time::sleep(Duration::from_secs(4)).await;

    drain(&mut agents, &robots, &reported).await;
    store::wait_quiet(&pool, Duration::from_secs(300)).await;
    watcher.abort();
    assert_one_plan(&a, &b, &robots, &pool).await;
    a.stop().await;
    b.stop().await;
    let _ = worker.kill().await;

    // The count.
    let reported = reported.lock().unwrap().clone();
    let sessions = store::check_sessions(&pool, &before, &reported, &patients).await;
    let models = store::check_models(&pool).await;
    assert_eq!(store::integrity(&pool).await, "ok");
    let logs: Vec<String> = LOGS
        .iter()
        .map(|f| std::fs::read_to_string(dir.path().join(f)).unwrap())
        .collect();
    let (again, superseded) = assert_jobs_ended_once(&pool, &kill, &logs).await;
    let jobs = store::scalar(&pool, "SELECT COUNT(*) FROM inference_jobs").await;
    let count = |log: &str, what: &str| log.lines().filter(|l| l.contains(what)).count();
    let per_log: Vec<String> = LOGS
        .iter()
        .zip(&logs)
        .map(|(name, l)| {
            format!(
                "{name} {} finished, {} take-backs",
                count(l, "inference job finished"),
                count(l, "whose worker stopped renewing them")
            )
        })
        .collect();
    eprintln!(
        "replicas: {} s; A killed {} time(s), the last mid-job ({} job(s), taken back {:.1} s \
         after the kill: {again} ran again, {superseded} superseded); {} sessions reported, {} \
         stored (each once; {} checked whole), 0 lost; {jobs} jobs, none started twice but A's; \
         {models} models; {}",
        started.elapsed().as_secs(),
        kill.kills,
        kill.cut_off.len(),
        taken_back.as_secs_f64(),
        reported.len(),
        sessions.stored,
        sessions.whole,
        per_log.join(", "),
    );
}

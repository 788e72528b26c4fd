//! Jobs on a shared queue (issue 15): servers that only queue jobs (`--workers 0`) beside
//! `server worker` processes that run them. On PostgreSQL two workers claim side by side
//! (`FOR UPDATE SKIP LOCKED`) and a job whose worker died is taken back once its lease lapses,
//! while another worker's live job is left alone. A worker that was only slow (its job was
//! claimed again meanwhile) stores nothing of its late result.
use std::process::Stdio;
use std::time::{Duration, Instant};

use robota_e2e::testdb::{TestBackend, test_backend};
use robota_e2e::{ServerProcess, TestApp, spawn_app_with, start_worker};
use server::db::Location;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::Child;

use crate::harness::{model_count, simulated_logs, upload_all, wait_for_jobs};

/// `server worker --workers 1` over `db`, once it says it works; killed when dropped.
async fn worker(db: &Location) -> Child {
    start_worker(db, &["--workers", "1"], "warn", Stdio::inherit()).await
}

/// (state, attempts) of a patient's jobs, oldest first.
async fn jobs_of(app: &TestApp, patient: &str) -> Vec<(String, i64)> {
    sqlx::query_as(
        "SELECT state, attempts FROM inference_jobs WHERE patient_id = $1 ORDER BY created_at",
    )
    .bind(patient)
    .fetch_all(&app.pool)
    .await
    .unwrap()
}

#[tokio::test]
async fn jobs_queued_by_an_api_only_server_run_once_each_on_worker_processes() {
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    // SQLite: one process owns the queue (a starting worker takes back every running job).
    let n = match test_backend() {
        TestBackend::Sqlite => 1,
        TestBackend::Postgres => 2,
    };
    let mut workers = Vec::new();
    for _ in 0..n {
        workers.push(worker(&app.db).await);
    }
    for (fixture, seed) in [(&app.a, 1), (&app.b, 2)] {
        let logs = simulated_logs("back_lover", &fixture.goal_id, 8, seed);
        upload_all(&app, &fixture.robot.token, &logs).await;
    }
    for fixture in [&app.a, &app.b] {
        let jobs = wait_for_jobs(&app.pool, &fixture.patient_id).await;
        assert!(
            !jobs.is_empty() && jobs.iter().all(|j| j.1 == "succeeded"),
            "{jobs:?}"
        );
        // Every job was started once: no two workers claimed the same one.
        let attempts = jobs_of(&app, &fixture.patient_id).await;
        assert!(attempts.iter().all(|j| j.1 == 1), "{attempts:?}");
    }
}

#[tokio::test]
async fn a_job_whose_worker_died_runs_again_once_its_lease_lapses_and_a_live_one_is_left_alone() {
    if test_backend() != TestBackend::Postgres {
        // On SQLite one process owns the queue; a start takes back every running job
        // (tests/loop/jobs.rs).
        return;
    }
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    for (fixture, seed) in [(&app.a, 3), (&app.b, 4)] {
        let logs = simulated_logs("back_lover", &fixture.goal_id, 6, seed);
        upload_all(&app, &fixture.robot.token, &logs).await;
    }
    // As if two workers had claimed them: a's died an hour ago, b's renews its lease.
    for (fixture, lease) in [
        (&app.a, "2000-01-01T00:00:00.000000000Z"),
        (&app.b, "2999-01-01T00:00:00.000000000Z"),
    ] {
        sqlx::query(
            "UPDATE inference_jobs SET state = 'running', attempts = 1, started_at = created_at, \
             lease_until = $1 WHERE patient_id = $2",
        )
        .bind(lease)
        .bind(&fixture.patient_id)
        .execute(&app.pool)
        .await
        .unwrap();
    }
    let _worker = worker(&app.db).await;
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
    assert_eq!(
        jobs_of(&app, &app.a.patient_id).await,
        [("succeeded".into(), 2)]
    );
    // b's job is another worker's: still running, never started again.
    let deadline = Instant::now() + Duration::from_secs(3);
    while Instant::now() < deadline {
        assert_eq!(
            jobs_of(&app, &app.b.patient_id).await,
            [("running".into(), 1)]
        );
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
}

#[tokio::test]
async fn a_worker_whose_job_was_claimed_again_stores_nothing_of_its_late_result() {
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    let logs = simulated_logs("back_lover", &app.a.goal_id, 24, 5);
    upload_all(&app, &app.a.robot.token, &logs).await;
    let mut server = ServerProcess::command(&app.db)
        .args(["--workers", "1"])
        .stderr(Stdio::piped())
        .start()
        .await;
    let mut said = BufReader::new(server.take_stderr().unwrap()).lines();
    // Once it runs, the job is claimed again behind the worker's back: as if its lease had
    // lapsed while it was slow and another worker had taken the job over.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let claimed = sqlx::query(
            "UPDATE inference_jobs SET attempts = attempts + 1, \
             lease_until = '2999-01-01T00:00:00.000000000Z' \
             WHERE patient_id = $1 AND state = 'running'",
        )
        .bind(&app.a.patient_id)
        .execute(&app.pool)
        .await
        .unwrap();
        if claimed.rows_affected() == 1 {
            break;
        }
        assert!(Instant::now() < deadline, "the job never started");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let discarded = tokio::time::timeout(Duration::from_secs(300), async {
        while let Some(line) = said.next_line().await.unwrap() {
            if line.contains("taken over by another worker") {
                return true;
            }
        }
        false
    })
    .await;
    assert_eq!(discarded.ok(), Some(true), "the worker never finished");
    // Its model was rolled back and the job is left to its new owner.
    assert_eq!(model_count(&app.pool, &app.a.patient_id).await, 0);
    assert_eq!(
        jobs_of(&app, &app.a.patient_id).await,
        [("running".into(), 2)]
    );
    server.kill().await;
}

#[tokio::test]
async fn workers_claiming_side_by_side_never_take_one_job_twice() {
    if test_backend() != TestBackend::Postgres {
        // SQLite claims under its one write lock (`BEGIN IMMEDIATE`): nothing runs side by side.
        return;
    }
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    const JOBS: usize = 300;
    let now = server::db::now();
    for _ in 0..JOBS {
        let patient = server::domain::PatientId::new();
        sqlx::query(
            "INSERT INTO patients (id, display_name, created_at, updated_at) \
             VALUES ($1, 'Claim test', $2, $2)",
        )
        .bind(patient)
        .bind(now)
        .execute(&app.pool)
        .await
        .unwrap();
        let mut conn = app.pool.acquire().await.unwrap();
        server::db::jobs::enqueue(
            &mut conn,
            patient,
            server::domain::JobReason::OnDemand,
            None,
        )
        .await
        .unwrap();
    }
    // Eight claimers, each as a worker does it (a transaction per claim), closing what they get.
    let claimers: Vec<_> = (0..8)
        .map(|_| {
            let pool = app.pool.clone();
            tokio::spawn(async move {
                let mut claimed = Vec::new();
                let lease = server::domain::Timestamp::parse("2999-01-01T00:00:00Z").unwrap();
                loop {
                    let mut tx = pool.begin().await.unwrap();
                    let job = server::db::jobs::claim_next(&mut tx, lease).await.unwrap();
                    tx.commit().await.unwrap();
                    let Some(job) = job else {
                        // A claim may come back empty while jobs wait (its pick was taken by
                        // another claimer meanwhile); a worker tries again, and so does this.
                        let waiting: i64 = sqlx::query_scalar(
                            "SELECT COUNT(*) FROM inference_jobs WHERE state = 'queued'",
                        )
                        .fetch_one(&pool)
                        .await
                        .unwrap();
                        if waiting == 0 {
                            break;
                        }
                        continue;
                    };
                    let mut conn = pool.acquire().await.unwrap();
                    server::db::jobs::fail(&mut conn, job.id, job.attempts, "claim test")
                        .await
                        .unwrap();
                    claimed.push((job.id.to_string(), job.attempts));
                }
                claimed
            })
        })
        .collect();
    let mut all = Vec::new();
    for c in claimers {
        all.extend(c.await.unwrap());
    }
    let twice: Vec<_> = all.iter().filter(|c| c.1 != 1).collect();
    assert!(twice.is_empty(), "claimed again: {twice:?}");
    all.sort();
    all.dedup();
    assert_eq!(all.len(), JOBS, "every job claimed exactly once");
}

#[tokio::test]
async fn one_session_uploaded_through_two_replicas_at_once_is_stored_once() {
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    let replica = ServerProcess::start(&app.db, &["--workers", "0"]).await;
    let logs = simulated_logs("back_lover", &app.a.goal_id, 12, 7);
    for log in &logs {
        // The same log through both servers at the same moment, as a robot retrying through a
        // load balancer might: one stores it, the other answers as for a retry.
        let through = |base: String| {
            let client = app.client.clone();
            let token = app.a.robot.token.clone();
            async move {
                client
                    .post(format!("{base}/api/v1/robot/sessions"))
                    .bearer_auth(token)
                    .json(log)
                    .send()
                    .await
                    .expect("upload")
                    .status()
                    .as_u16()
            }
        };
        let (a, b) = tokio::join!(through(app.base.clone()), through(replica.base.clone()));
        let mut statuses = [a, b];
        statuses.sort_unstable();
        assert_eq!(statuses, [200, 201], "{}", log["session_id"]);
    }
    let stored: Vec<(String, i64)> = sqlx::query_as(
        "SELECT id, (SELECT COUNT(*) FROM session_activities a WHERE a.session_id = s.id) \
         FROM session_logs s WHERE s.patient_id = $1 ORDER BY id",
    )
    .bind(&app.a.patient_id)
    .fetch_all(&app.pool)
    .await
    .unwrap();
    assert_eq!(stored.len(), logs.len(), "each log stored once");
    for log in &logs {
        let id = log["session_id"].as_str().unwrap();
        let activities = log["activities"].as_array().unwrap().len() as i64;
        assert!(
            stored.contains(&(id.to_string(), activities)),
            "{id} stored whole"
        );
    }
}

//! Inference jobs: queued by uploads and on demand, coalesced, surviving a crash, failing cleanly.
use std::time::Duration;

use robota_e2e::{ServerProcess, client, spawn_app, spawn_app_with};
use serde_json::{Value, json};

use crate::harness::{model_count, simulated_logs, upload_all, wait_for_jobs};

#[tokio::test]
async fn uploads_queue_one_coalesced_job_that_stores_a_current_model() {
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    let logs = simulated_logs("back_lover", &app.a.goal_id, 12, 1);
    upload_all(&app, &app.a.robot.token, &logs).await;
    let queued: i64 =
        sqlx::query_scalar("SELECT COUNT(*) FROM inference_jobs WHERE patient_id = $1")
            .bind(&app.a.patient_id)
            .fetch_one(&app.pool)
            .await
            .unwrap();
    assert_eq!(
        queued, 1,
        "12 uploads with no worker free make one queued job"
    );
    // A re-upload stores nothing and queues nothing new.
    upload_all_again(&app, &logs[0]).await;

    let app2 = server::startup::Application::build(server::config::Config::for_db(&app.db))
        .await
        .unwrap();
    tokio::spawn(app2.run_until(std::future::pending()));
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert_eq!(jobs.len(), 1);
    assert_eq!(jobs[0].1, "succeeded", "{:?}", jobs[0].2);
    assert_eq!(model_count(&app.pool, &app.a.patient_id).await, 1);

    let job: Value = app
        .get(&format!("/api/v1/jobs/{}", jobs[0].0), &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(job["state"], "succeeded");
    assert_eq!(job["model_version"], 1);
    assert!(job["iteration"].as_i64().unwrap() >= 1, "{job}");
    assert!(
        job["iteration"].as_i64() <= job["max_iterations"].as_i64(),
        "{job}"
    );

    let current: Value = app
        .get(
            &format!("/api/v1/patients/{}/models/current", app.a.patient_id),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(current["version"], 1);
    assert_eq!(current["current"], true);
    assert_eq!(current["sessions_used"], 12);
    assert_eq!(
        current["result"]["theta_by_name"]
            .as_object()
            .unwrap()
            .len(),
        54
    );
    assert!(current["result"]["k"]["pelvic_tilt"].is_number());
    assert!(
        !current["result"]["iterations"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    let trained: Vec<u64> = current["prediction"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["n"].as_u64().unwrap())
        .collect();
    assert_eq!(
        trained,
        vec![1, 2, 3, 4, 5, 6, 7, 8, 10],
        "the ladder's rungs below 12 sessions"
    );
    assert_eq!(current["shadow"]["reason"], "first model of this patient");
    let list: Vec<Value> = app
        .get(
            &format!("/api/v1/patients/{}/models", app.a.patient_id),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(list.len(), 1);
    let v1: Value = app
        .get(
            &format!("/api/v1/patients/{}/models/1", app.a.patient_id),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(v1["job_id"], jobs[0].0.as_str());
}

async fn upload_all_again(app: &robota_e2e::TestApp, log: &Value) {
    let r = app.upload(&app.a.robot.token, log).await;
    assert_eq!(r.status(), 200);
    let jobs: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM inference_jobs")
        .fetch_one(&app.pool)
        .await
        .unwrap();
    assert_eq!(jobs, 1);
}

#[tokio::test]
async fn a_session_at_the_activity_limit_is_learned_from() {
    let app = spawn_app().await;
    let mut logs = simulated_logs("back_lover", &app.a.goal_id, 4, 3);
    // One more session of the most activities an upload may hold, 1 s each.
    let mut full = logs[0].clone();
    full["session_id"] = json!(uuid::Uuid::new_v4());
    let rfc3339 = &time::format_description::well_known::Rfc3339;
    let start = time::OffsetDateTime::parse(full["started_at"].as_str().unwrap(), rfc3339).unwrap();
    let n = orirl::trajectory::MAX_ACTIVITIES;
    let at = |s: i64| {
        json!(
            (start + time::Duration::seconds(s))
                .format(rfc3339)
                .unwrap()
        )
    };
    full["activities"] = (0..n)
        .map(|i| json!({ "option": "back.standing", "started_at": at(2 * i as i64), "duration_s": 1.0 }))
        .collect();
    full["events"] = json!([]);
    full["ended_at"] = at(2 * n as i64 + 5);
    full["end_reason"] = json!("patient_stopped");
    logs.push(full);
    upload_all(&app, &app.a.robot.token, &logs).await;
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(!jobs.is_empty());
    assert!(
        jobs.iter().all(|j| j.1 == "succeeded"),
        "every job learns from the accepted logs: {jobs:?}"
    );
}

#[tokio::test]
async fn staff_request_inference_on_demand_and_caregivers_may_not() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}/inference", app.a.patient_id);
    assert_eq!(
        app.post(&path, &app.caregiver.token, &json!({}))
            .await
            .status(),
        403
    );
    assert_eq!(
        app.post(&path, &app.other_therapist.token, &json!({}))
            .await
            .status(),
        404
    );
    assert_eq!(
        app.post(&path, &app.a.robot.token, &json!({}))
            .await
            .status(),
        403,
        "robot tokens are for /robot/* only"
    );
    let r = app.post(&path, &app.therapist.token, &json!({})).await;
    assert_eq!(r.status(), 202);
    let job: Value = r.json().await.unwrap();
    // No sessions yet: the job fails with a clear error and stores no model.
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert_eq!(jobs[0].0, job["id"].as_str().unwrap());
    assert_eq!(jobs[0].1, "failed");
    assert!(
        jobs[0].2.as_deref().unwrap().contains("session"),
        "{:?}",
        jobs[0].2
    );
    assert_eq!(model_count(&app.pool, &app.a.patient_id).await, 0);
    let other = app
        .get(
            &format!("/api/v1/jobs/{}", jobs[0].0),
            &app.other_caregiver.token,
        )
        .await;
    assert_eq!(
        other.status(),
        404,
        "another patient's staff cannot see the job"
    );
}

/// One worker, and a short lease: on PostgreSQL a job cut off by kill -9 runs again once its
/// lease lapses (a start does not take back a job that may be another replica's).
const SHORT_LEASE: &[&str] = &["--workers", "1", "--job-lease-s", "2"];

#[tokio::test]
async fn a_job_cut_off_by_kill_9_runs_again_and_stores_exactly_one_model() {
    // Seed through an in-process server with no workers, so only the real binary runs jobs.
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    let logs = simulated_logs("back_lover", &app.a.goal_id, 40, 2);
    upload_all(&app, &app.a.robot.token, &logs).await;

    let server = ServerProcess::start(&app.db, SHORT_LEASE).await;
    wait_until_running(&app).await;
    server.kill().await;
    assert_eq!(
        model_count(&app.pool, &app.a.patient_id).await,
        0,
        "killed mid-job: no model yet"
    );

    let server = ServerProcess::start(&app.db, SHORT_LEASE).await;
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert_eq!(jobs.len(), 1);
    assert_eq!(jobs[0].1, "succeeded", "{:?}", jobs[0].2);
    let attempts: i64 = sqlx::query_scalar("SELECT attempts FROM inference_jobs WHERE id = $1")
        .bind(&jobs[0].0)
        .fetch_one(&app.pool)
        .await
        .unwrap();
    assert_eq!(attempts, 2, "started once, cut off, started again");
    assert_eq!(model_count(&app.pool, &app.a.patient_id).await, 1);
    server.stop().await;
}

/// Waits until patient A's job is running (the real binary picked it up).
async fn wait_until_running(app: &robota_e2e::TestApp) {
    for _ in 0..2000 {
        let running: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM inference_jobs WHERE patient_id = $1 AND state = 'running'",
        )
        .bind(&app.a.patient_id)
        .fetch_one(&app.pool)
        .await
        .unwrap();
        if running > 0 {
            return;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    panic!("the job never started");
}

#[tokio::test]
async fn a_cut_off_job_with_a_newer_one_queued_is_closed_as_superseded_not_run_twice() {
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    let logs = simulated_logs("back_lover", &app.a.goal_id, 41, 3);
    upload_all(&app, &app.a.robot.token, &logs[..40]).await;
    let server = ServerProcess::start(&app.db, SHORT_LEASE).await;
    wait_until_running(&app).await;
    // A new session while the job runs queues a second job, which covers every session.
    upload_all(&app, &app.a.robot.token, &logs[40..]).await;
    server.kill().await;

    let server = ServerProcess::start(&app.db, SHORT_LEASE).await;
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert_eq!(jobs.len(), 2, "{jobs:?}");
    let states: Vec<(String, Option<String>, i64)> = sqlx::query_as(
        "SELECT state, outcome, attempts FROM inference_jobs WHERE patient_id = $1 \
         ORDER BY created_at, id",
    )
    .bind(&app.a.patient_id)
    .fetch_all(&app.pool)
    .await
    .unwrap();
    assert_eq!(states[0], ("failed".into(), Some("superseded".into()), 1));
    assert_eq!(states[1], ("succeeded".into(), Some("current".into()), 1));
    assert_eq!(model_count(&app.pool, &app.a.patient_id).await, 1);
    server.stop().await;
}

#[tokio::test]
async fn a_forced_solver_failure_keeps_the_previous_model_current() {
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    upload_all(
        &app,
        &app.a.robot.token,
        &simulated_logs("neck_fan", &app.a.goal_id, 10, 3),
    )
    .await;
    let server = ServerProcess::start(&app.db, &[]).await;
    assert_eq!(
        wait_for_jobs(&app.pool, &app.a.patient_id).await[0].1,
        "succeeded"
    );
    server.stop().await;

    let server = ServerProcess::start(&app.db, &["--solver-max-iter", "1"]).await;
    let http = client();
    let r = http
        .post(server.url(&format!("/api/v1/patients/{}/inference", app.a.patient_id)))
        .bearer_auth(&app.therapist.token)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let job: Value = r.json().await.unwrap();
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    let failed = jobs
        .iter()
        .find(|j| j.0 == job["id"].as_str().unwrap())
        .unwrap();
    assert_eq!(failed.1, "failed");
    let error = failed.2.clone().unwrap();
    assert!(error.to_lowercase().contains("solver"), "{error}");
    assert_eq!(model_count(&app.pool, &app.a.patient_id).await, 1);
    let current: Value = http
        .get(server.url(&format!(
            "/api/v1/patients/{}/models/current",
            app.a.patient_id
        )))
        .bearer_auth(&app.therapist.token)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(current["version"], 1);
    server.stop().await;
}

#[tokio::test]
async fn a_rerun_without_new_sessions_says_so_and_makes_no_version() {
    let app = spawn_app().await;
    let logs = simulated_logs("back_lover", &app.a.goal_id, 6, 3);
    upload_all(&app, &app.a.robot.token, &logs).await;
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
    // Uploads during a running job queue more jobs: one or more versions, the newest numbered n.
    let n = model_count(&app.pool, &app.a.patient_id).await;
    assert!(n >= 1);

    let path = format!("/api/v1/patients/{}/inference", app.a.patient_id);
    let r = app.post(&path, &app.therapist.token, &json!({})).await;
    assert_eq!(r.status(), 202);
    let queued: Value = r.json().await.unwrap();
    wait_for_jobs(&app.pool, &app.a.patient_id).await;
    let job: Value = app
        .get(
            &format!("/api/v1/jobs/{}", queued["id"].as_str().unwrap()),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(job["state"], "succeeded");
    assert_eq!(job["outcome"], "unchanged", "{job}");
    assert_eq!(
        job["model_version"], n,
        "it names the model it would have refitted"
    );
    assert_eq!(model_count(&app.pool, &app.a.patient_id).await, n);

    // The job page says it in words; a new session makes the next rerun fit again.
    let client = robota_e2e::web::cookie_client();
    robota_e2e::web::submit_login(&client, &app.base, "therapist", &app.therapist.password).await;
    let html = client
        .get(app.url(&format!("/jobs/{}", queued["id"].as_str().unwrap())))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(html.contains("nothing new to learn"), "job page");
    assert!(!html.contains("this page updates by itself"));
    let more = simulated_logs("back_lover", &app.a.goal_id, 1, 99);
    upload_all(&app, &app.a.robot.token, &more).await;
    wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert_eq!(model_count(&app.pool, &app.a.patient_id).await, n + 1);
}

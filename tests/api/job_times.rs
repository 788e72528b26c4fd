//! Inference job times (issue 12, point 9): a job is never started before it was queued, even
//! when it was queued by a transaction an idle worker was waiting behind; the job page shows the
//! times in the patient's local time, and its poll carries the finished job's outcome in words.
use std::time::{Duration, Instant};

use robota_e2e::spawn_app;
use robota_e2e::web::signed_in;
use serde_json::Value;
use server::domain::{JobReason, PatientId};

#[tokio::test]
async fn a_job_queued_while_a_worker_waits_for_the_write_lock_starts_after_it_was_queued() {
    let app = spawn_app().await;
    let patient: PatientId = app.a.patient_id.parse().unwrap();
    // As an upload does: a write transaction that queues the job at its end. Held long enough
    // for an idle worker's poll (every 2 s) to begin and wait behind it.
    let mut tx = server::db::begin_write(&app.pool).await.unwrap();
    tokio::time::sleep(Duration::from_millis(2600)).await;
    let job = server::db::jobs::enqueue(&mut tx, patient, JobReason::OnDemand, None)
        .await
        .unwrap();
    tx.commit().await.unwrap();
    let path = format!("/api/v1/jobs/{}", job.id);
    let deadline = Instant::now() + Duration::from_secs(60);
    let finished = loop {
        let j: Value = app
            .get(&path, &app.therapist.token)
            .await
            .json()
            .await
            .unwrap();
        if !j["finished_at"].is_null() {
            break j;
        }
        assert!(Instant::now() < deadline, "the job did not finish: {j}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    // Fixed-width UTC text: text order is time order.
    let (queued, started, done) = (
        finished["created_at"].as_str().unwrap(),
        finished["started_at"].as_str().unwrap(),
        finished["finished_at"].as_str().unwrap(),
    );
    assert!(
        queued <= started,
        "started {started} before queued {queued}"
    );
    assert!(started <= done, "finished {done} before started {started}");

    // The page: local times with the zone, the outcome in words; the poll carries the same.
    let client = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let html = client
        .get(app.url(&format!("/jobs/{}", job.id)))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    // The test patient lives in UTC: "15 Dec 2026, 03:56:45 UTC".
    let q = time::OffsetDateTime::parse(queued, &time::format_description::well_known::Rfc3339)
        .expect("queued is RFC 3339");
    let local = format!(
        "{} {} {}, {:02}:{:02}:{:02} UTC",
        q.day(),
        &q.month().to_string()[..3],
        q.year(),
        q.hour(),
        q.minute(),
        q.second()
    );
    assert!(
        html.contains(&format!("data-field=\"queued_local\">{local}</dd>")),
        "{local} in {html}"
    );
    assert!(
        !html.contains("updates by itself"),
        "a finished job is not live"
    );
    assert!(!html.contains(&queued[..19]), "no raw RFC 3339 time");
    let poll: Value = client
        .get(app.url(&format!("/jobs/{}/progress", job.id)))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let outcome = poll["outcome_words"].as_str().expect("an outcome in words");
    assert!(!outcome.is_empty());
    assert!(
        html.contains(outcome),
        "the poll says what the page says: {outcome}"
    );
    assert_eq!(poll["queued_local"], local.as_str());
    assert_eq!(poll["live"], false);
    assert_eq!(poll["state"], finished["state"]);
}

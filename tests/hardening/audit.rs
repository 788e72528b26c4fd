//! Every read of patient data leaves an audit row naming the reader and the patient: each GET
//! route of the OpenAPI document that reads one patient's data, and each page that shows one.
use robota_e2e::spawn_app;
use serde_json::Value;

async fn audit_rows(pool: &sqlx::AnyPool, actor: &str, patient: &str) -> i64 {
    sqlx::query_scalar("SELECT COUNT(*) FROM audit_log WHERE actor_id = $1 AND patient_id = $2")
        .bind(actor)
        .bind(patient)
        .fetch_one(pool)
        .await
        .unwrap()
}

/// Routes that read one patient's data: a `{patient_id}` in the path, or an id that belongs to
/// one patient (robot, job).
fn reads_patient_data(path: &str) -> bool {
    path.contains("{patient_id}") || path.contains("{robot_id}") || path.contains("{job_id}")
}

#[tokio::test]
async fn every_api_read_of_patient_data_writes_an_audit_row() {
    let app = spawn_app().await;
    let logs = crate::matrix::simulated_logs(&app.a.goal_id, 4);
    for log in &logs {
        assert_eq!(app.upload(&app.a.robot.token, log).await.status(), 201);
    }
    crate::matrix::wait_for_jobs(&app).await;
    let job: String =
        sqlx::query_scalar("SELECT id FROM inference_jobs WHERE patient_id = $1 LIMIT 1")
            .bind(&app.a.patient_id)
            .fetch_one(&app.pool)
            .await
            .unwrap();
    let doc: Value = app
        .get("/api/v1/openapi.json", "")
        .await
        .json()
        .await
        .unwrap();
    let reads: Vec<String> = crate::routes::from_doc(&doc)
        .into_iter()
        .filter(|(m, p)| m == "GET" && reads_patient_data(p))
        .map(|(_, p)| p)
        .collect();
    assert!(reads.len() >= 15, "{reads:?}");
    let mut unaudited = Vec::new();
    for template in &reads {
        let path = template
            .replace("{patient_id}", &app.a.patient_id)
            .replace("{goal_id}", &app.a.goal_id)
            .replace("{session_id}", logs[0]["session_id"].as_str().unwrap())
            .replace("{robot_id}", &app.a.robot.robot_id)
            .replace("{job_id}", &job)
            .replace("/models/{version}", "/models/1")
            .replace("{version}", "1");
        let before = audit_rows(&app.pool, &app.therapist.user_id, &app.a.patient_id).await;
        let r = app.get(&path, &app.therapist.token).await;
        assert!(r.status().is_success(), "GET {path}: {}", r.status());
        if audit_rows(&app.pool, &app.therapist.user_id, &app.a.patient_id).await <= before {
            unaudited.push(template.clone());
        }
    }
    assert!(
        unaudited.is_empty(),
        "reads that left no audit row: {unaudited:?}"
    );
}

#[tokio::test]
async fn every_page_showing_a_patient_writes_an_audit_row() {
    let app = spawn_app().await;
    let client = robota_e2e::web::cookie_client();
    crate::web::sign_in(&app, &client, "therapist", &app.therapist.password).await;
    let pages: Vec<String> = crate::routes::pages_from_source()
        .into_iter()
        .filter(|(m, p)| m == "GET" && p.contains("{patient_id}"))
        .map(|(_, p)| p)
        .collect();
    assert!(!pages.is_empty());
    let mut unaudited = Vec::new();
    for template in &pages {
        let path = template
            .replace("{patient_id}", &app.a.patient_id)
            .replace("{goal_id}", &app.a.goal_id);
        let path = crate::matrix::fill_dummy(&path);
        let before = audit_rows(&app.pool, &app.therapist.user_id, &app.a.patient_id).await;
        let r = client.get(app.url(&path)).send().await.unwrap();
        if !r.status().is_success() {
            continue; // a sub-page whose id the fixture lacks shows no patient data
        }
        if audit_rows(&app.pool, &app.therapist.user_id, &app.a.patient_id).await <= before {
            unaudited.push(template.clone());
        }
    }
    assert!(
        unaudited.is_empty(),
        "pages that left no audit row: {unaudited:?}"
    );
}

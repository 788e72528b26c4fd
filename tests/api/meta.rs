//! Health, OpenAPI, and the error shape of framework answers (404, 405, 401).
use robota_e2e::spawn_app;
use serde_json::Value;
use server::db::Location;

#[tokio::test]
async fn health_answers_ok_without_auth() {
    let app = spawn_app().await;
    let r = app.get_anonymous("/api/v1/health").await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Value>().await.unwrap()["status"], "ok");
}

#[tokio::test]
async fn openapi_document_lists_the_robot_session_endpoint() {
    let app = spawn_app().await;
    let r = app.get_anonymous("/api/v1/openapi.json").await;
    assert_eq!(r.status(), 200);
    let doc: Value = r.json().await.unwrap();
    assert!(doc["paths"]["/api/v1/robot/sessions"]["post"].is_object());
    assert!(doc["paths"]["/api/v1/patients/{patient_id}/goals"]["post"].is_object());
}

#[tokio::test]
async fn unknown_api_path_is_a_json_404() {
    let app = spawn_app().await;
    let r = app.get("/api/v1/nothing-here", &app.therapist.token).await;
    assert_eq!(r.status(), 404);
    let body: protocol::ErrorBody = r.json().await.unwrap();
    assert_eq!(body.error, "not_found");
}

#[tokio::test]
async fn wrong_method_is_a_json_405() {
    let app = spawn_app().await;
    let r = app.delete("/api/v1/health", &app.therapist.token).await;
    assert_eq!(r.status(), 405);
    let body: protocol::ErrorBody = r.json().await.unwrap();
    assert_eq!(body.error, "method_not_allowed");
}

#[tokio::test]
async fn missing_or_bad_token_is_a_json_401() {
    let app = spawn_app().await;
    let r = app.get_anonymous("/api/v1/patients").await;
    assert_eq!(r.status(), 401);
    assert_eq!(
        r.json::<protocol::ErrorBody>().await.unwrap().error,
        "unauthorized"
    );
    let r = app.get("/api/v1/patients", "stf_not-a-token").await;
    assert_eq!(r.status(), 401);
}

#[tokio::test]
async fn a_body_that_is_not_json_is_refused_with_415() {
    let app = spawn_app().await;
    let r = app
        .client
        .post(app.url("/api/v1/patients"))
        .bearer_auth(&app.therapist.token)
        .body("display_name=x")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 415);
    assert_eq!(
        r.json::<protocol::ErrorBody>().await.unwrap().error,
        "unsupported_media_type"
    );
}

#[tokio::test]
async fn a_request_over_the_time_limit_is_a_json_408() {
    let app = robota_e2e::spawn_app_with(|c| c.request_timeout_s = 0).await;
    // A login always waits for password hashing on a blocking thread, so it cannot finish
    // within the first poll; a quick handler could, which made this test racy.
    let r = app
        .client
        .post(app.url("/api/v1/auth/login"))
        .json(&serde_json::json!({ "username": app.therapist.username, "password": app.therapist.password }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 408);
    assert_eq!(
        r.json::<protocol::ErrorBody>().await.unwrap().error,
        "timeout"
    );
}

#[tokio::test]
async fn the_database_runs_in_wal_mode_with_foreign_keys_on() {
    let app = spawn_app().await;
    // SQLite's settings; PostgreSQL has no journal mode and always enforces foreign keys.
    if let Location::Sqlite(path) = &app.db {
        let mode: String = sqlx::query_scalar("PRAGMA journal_mode")
            .fetch_one(&app.pool)
            .await
            .unwrap();
        assert_eq!(mode, "wal");
        let fk: i64 = sqlx::query_scalar("PRAGMA foreign_keys")
            .fetch_one(&app.pool)
            .await
            .unwrap();
        assert_eq!(fk, 1);
        assert!(path.exists());
    }
    // On both backends: a row naming a patient that does not exist is refused.
    let orphan = sqlx::query(
        "INSERT INTO patient_staff (patient_id, user_id, created_at) VALUES ($1, $2, $3)",
    )
    .bind(uuid::Uuid::new_v4().to_string())
    .bind(&app.therapist.user_id)
    .bind("2026-01-01T00:00:00.000000000Z")
    .execute(&app.pool)
    .await;
    assert!(orphan.is_err(), "{orphan:?}");
}

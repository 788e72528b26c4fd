//! Helpers shared by the loop tests: simulated sessions and waiting for jobs.
use robota_e2e::TestApp;
use serde_json::Value;
use sqlx::AnyPool;

pub use robota_e2e::simulate::fixture_logs as simulated_logs;

/// Upload logs with a robot token, asserting each is stored.
pub async fn upload_all(app: &TestApp, robot_token: &str, logs: &[Value]) {
    for log in logs {
        let r = app.post("/api/v1/robot/sessions", robot_token, log).await;
        let status = r.status();
        assert_eq!(status, 201, "{}", r.text().await.unwrap());
    }
}

pub use robota_e2e::simulate::wait_for_jobs;

/// Model versions of a patient.
pub async fn model_count(pool: &AnyPool, patient_id: &str) -> i64 {
    sqlx::query_scalar("SELECT COUNT(*) FROM model_versions WHERE patient_id = $1")
        .bind(patient_id)
        .fetch_one(pool)
        .await
        .unwrap()
}

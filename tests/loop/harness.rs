//! Helpers shared by the loop tests: simulated sessions and waiting for jobs.
use std::time::Duration;

use robota_e2e::TestApp;
use serde_json::Value;
use sqlx::SqlitePool;

pub use robota_e2e::sessions::simulated_logs;

/// Upload logs with a robot token, asserting each is stored.
pub async fn upload_all(app: &TestApp, robot_token: &str, logs: &[Value]) {
    for log in logs {
        let r = app.post("/api/v1/robot/sessions", robot_token, log).await;
        let status = r.status();
        assert_eq!(status, 201, "{}", r.text().await.unwrap());
    }
}

/// Wait until the patient has no queued or running job; returns the jobs' final states.
pub async fn wait_for_jobs(
    pool: &SqlitePool,
    patient_id: &str,
) -> Vec<(String, String, Option<String>)> {
    for _ in 0..1200 {
        let open: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM inference_jobs WHERE patient_id = ? AND state IN ('queued', 'running')",
        )
        .bind(patient_id)
        .fetch_one(pool)
        .await
        .unwrap();
        if open == 0 {
            return sqlx::query_as("SELECT id, state, error FROM inference_jobs WHERE patient_id = ? ORDER BY created_at")
                .bind(patient_id)
                .fetch_all(pool)
                .await
                .unwrap();
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("inference jobs did not finish within 120 s");
}

/// Model versions of a patient.
pub async fn model_count(pool: &SqlitePool, patient_id: &str) -> i64 {
    sqlx::query_scalar("SELECT COUNT(*) FROM model_versions WHERE patient_id = ?")
        .bind(patient_id)
        .fetch_one(pool)
        .await
        .unwrap()
}

//! Operations: liveness and readiness, Prometheus metrics, request ids, and a backup that is
//! verified by restoring it.
use robota_e2e::{count_rows, session_log, spawn_app};

#[tokio::test]
async fn healthz_and_readyz_answer_anonymously() {
    let app = spawn_app().await;
    for path in ["/healthz", "/readyz"] {
        let r = app.get_anonymous(path).await;
        assert_eq!(r.status(), 200, "{path}");
        assert!(
            r.headers()["content-type"]
                .to_str()
                .unwrap()
                .starts_with("application/json")
        );
    }
}

#[tokio::test]
async fn readyz_is_503_when_a_migration_is_missing() {
    let app = spawn_app().await;
    sqlx::query(
        "DELETE FROM _sqlx_migrations WHERE version = (SELECT MAX(version) FROM _sqlx_migrations)",
    )
    .execute(&app.pool)
    .await
    .unwrap();
    let r = app.get_anonymous("/readyz").await;
    assert_eq!(r.status(), 503);
    let body: serde_json::Value = r.json().await.unwrap();
    assert_eq!(body["status"], "not_ready");
    // Liveness is unaffected: the process is fine, it is just not ready.
    assert_eq!(app.get_anonymous("/healthz").await.status(), 200);
}

#[tokio::test]
async fn metrics_count_requests_by_route_template_never_by_raw_id() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}", app.a.patient_id);
    for _ in 0..3 {
        assert_eq!(app.get(&path, &app.therapist.token).await.status(), 200);
    }
    let r = app
        .upload(&app.a.robot.token, &session_log(&app.a.goal_id))
        .await;
    assert_eq!(r.status(), 201);
    let r = app.get_anonymous("/metrics").await;
    assert_eq!(r.status(), 200);
    let text = r.text().await.unwrap();
    assert!(text.contains("robota_http_requests_total{"), "{text}");
    assert!(
        text.contains(r#"route="/api/v1/patients/{patient_id}""#),
        "{text}"
    );
    assert!(
        text.contains("robota_http_request_duration_seconds_bucket{"),
        "histogram buckets"
    );
    assert!(text.contains("robota_inference_jobs{state=\"queued\"}"));
    assert!(text.contains("robota_robots_online"));
    for id in [&app.a.patient_id, &app.a.goal_id, &app.a.robot.robot_id] {
        assert!(!text.contains(id.as_str()), "a raw id is in the metrics");
    }
    // Robot a called in the last five minutes; robot b did not.
    let online = text
        .lines()
        .find(|l| l.starts_with("robota_robots_online "))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap();
    assert!(online >= 1.0);
}

#[tokio::test]
async fn inference_job_durations_are_recorded() {
    let app = spawn_app().await;
    for log in crate::matrix::simulated_logs(&app.a.goal_id, 3) {
        assert_eq!(app.upload(&app.a.robot.token, &log).await.status(), 201);
    }
    crate::matrix::wait_for_jobs(&app).await;
    let text = app.get_anonymous("/metrics").await.text().await.unwrap();
    assert!(
        text.contains("robota_inference_job_duration_seconds_bucket{"),
        "{text}"
    );
    assert!(text.contains("robota_inference_jobs_finished_total{"));
}

#[tokio::test]
async fn every_response_carries_a_request_id_and_a_given_one_is_kept() {
    let app = spawn_app().await;
    let r = app.get_anonymous("/api/v1/health").await;
    let id = r.headers()["x-request-id"].to_str().unwrap().to_string();
    assert_eq!(id.len(), 36, "a UUID: {id}");
    let r = app
        .client
        .get(app.url("/api/v1/nope"))
        .header("x-request-id", "trace-me-42")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(r.headers()["x-request-id"], "trace-me-42");
    let r = app.get_anonymous("/login").await;
    assert!(r.headers().contains_key("x-request-id"));
}

#[tokio::test]
async fn an_oversized_or_odd_request_id_is_replaced_not_echoed() {
    let app = spawn_app().await;
    for given in ["x".repeat(8 * 1024), "has space".to_string()] {
        let r = app
            .client
            .get(app.url("/api/v1/health"))
            .header("x-request-id", &given)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        let id = r.headers()["x-request-id"].to_str().unwrap();
        assert_ne!(id, given);
        assert_eq!(id.len(), 36, "a fresh UUID: {id}");
    }
}

fn mode(path: &std::path::Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .permissions()
        .mode()
        & 0o777
}

#[tokio::test]
async fn the_database_its_wal_and_shm_are_owner_only_in_an_owner_only_directory() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let db = data.join("robota.db");
    let app = robota_e2e::spawn_app_with(|c| c.db = db.clone().into()).await;
    // A write, so the WAL and the shared-memory index exist.
    let r = app
        .upload(&app.a.robot.token, &session_log(&app.a.goal_id))
        .await;
    assert_eq!(r.status(), 201);
    assert_eq!(mode(&data), 0o700, "the directory the server created");
    for suffix in ["", "-wal", "-shm"] {
        let file = data.join(format!("robota.db{suffix}"));
        assert_eq!(mode(&file), 0o600, "{}", file.display());
    }
}

#[tokio::test]
async fn an_existing_world_readable_database_is_made_owner_only() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("robota.db");
    drop(server::db::connect(&db).await.unwrap());
    for suffix in ["", "-wal", "-shm"] {
        let file = dir.path().join(format!("robota.db{suffix}"));
        if file.exists() {
            std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o644)).unwrap();
        }
    }
    let pool = server::db::connect(&db).await.unwrap();
    assert_eq!(mode(&db), 0o600);
    for suffix in ["-wal", "-shm"] {
        let file = dir.path().join(format!("robota.db{suffix}"));
        if file.exists() {
            assert_eq!(mode(&file), 0o600, "{}", file.display());
        }
    }
    pool.close().await;
}

#[tokio::test]
async fn a_backup_restores_to_the_same_rows_in_every_table() {
    // `server backup` copies a SQLite database (PostgreSQL has pg_dump).
    let app = robota_e2e::spawn_sqlite_app().await;
    for _ in 0..5 {
        let r = app
            .upload(&app.a.robot.token, &session_log(&app.a.goal_id))
            .await;
        assert_eq!(r.status(), 201);
    }
    crate::matrix::wait_for_jobs(&app).await;
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("backup.db");
    // The real admin command, while the server keeps running (WAL: readers do not block).
    robota_e2e::run_admin(&app.db, &["backup", copy.to_str().unwrap()], "warn").await;
    assert_eq!(mode(&copy), 0o600, "the copy holds health data too");
    // Restore: open the copy as a server database would (migrations are a no-op on it).
    let restored = server::db::connect(&copy)
        .await
        .expect("the backup opens as a database");
    let ok: String = sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_one(&restored)
        .await
        .unwrap();
    assert_eq!(ok, "ok");
    let tables = robota_e2e::table_names(&app.pool).await;
    assert!(tables.len() > 10);
    let mut compared = 0;
    for t in &tables {
        if !t.chars().all(|c| c.is_ascii_lowercase() || c == '_') {
            continue;
        }
        let (live, back) = (
            count_rows(&app.pool, t).await,
            count_rows(&restored, t).await,
        );
        // The live database may have gained audit rows since; nothing else moves here.
        if t == "audit_log" {
            assert!(back <= live && back > 0, "{t}: {back} vs {live}");
        } else {
            assert_eq!(live, back, "rows in {t}");
        }
        compared += 1;
    }
    assert!(compared > 10);
    assert!(count_rows(&restored, "session_logs").await >= 5);
    assert!(count_rows(&restored, "model_versions").await >= 1);
}

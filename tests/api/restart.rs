//! The real `server` binary: demo seeding, data surviving kill -9 and restart, admin commands.
use std::path::Path;

use robota_e2e::{ServerProcess, client, count_rows, run_admin, session_log};
use serde_json::{Value, json};

async fn get_json(http: &reqwest::Client, url: &str, token: &str) -> Value {
    let r = http.get(url).bearer_auth(token).send().await.unwrap();
    assert_eq!(r.status(), 200, "{url}");
    r.json().await.unwrap()
}

fn demo_credentials(db: &Path) -> Value {
    let text = std::fs::read_to_string(db.parent().unwrap().join("demo-credentials.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[tokio::test]
async fn data_written_before_a_crash_is_all_there_after_restart() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("nested").join("robota.db");
    let server = ServerProcess::start(&db, &["--demo"]).await;
    let creds = demo_credentials(&db);
    assert_eq!(creds["base_url"], server.base.as_str());
    let therapist = creds["staff"][1]["api_token"].as_str().unwrap().to_string();
    assert_eq!(creds["staff"][1]["role"], "therapist");
    let robot = creds["robots"][0]["token"].as_str().unwrap().to_string();
    let patient = creds["robots"][0]["patient_id"]
        .as_str()
        .unwrap()
        .to_string();
    let goal = creds["patients"][0]["goal_ids"][0]
        .as_str()
        .unwrap()
        .to_string();
    assert_eq!(creds["patients"][0]["patient_id"], patient.as_str());
    assert_eq!(creds["robots"].as_array().unwrap().len(), 4);

    let http = client();
    let r = http
        .post(server.url(&format!("/api/v1/patients/{patient}/goals")))
        .bearer_auth(&therapist)
        .json(&json!({ "advice_set": "wrist_tension" }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let mut sessions = Vec::new();
    for _ in 0..3 {
        let log = session_log(&goal);
        let r = http
            .post(server.url("/api/v1/robot/sessions"))
            .bearer_auth(&robot)
            .json(&log)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 201);
        sessions.push(log["session_id"].as_str().unwrap().to_string());
    }
    let goals_before = get_json(
        &http,
        &server.url(&format!("/api/v1/patients/{patient}/goals")),
        &therapist,
    )
    .await;
    let sessions_before = get_json(
        &http,
        &server.url(&format!("/api/v1/patients/{patient}/sessions?limit=1000")),
        &therapist,
    )
    .await;
    server.kill().await;

    // A second --demo start must not seed again: the same tokens keep working.
    let server = ServerProcess::start(&db, &["--demo"]).await;
    let goals_after = get_json(
        &http,
        &server.url(&format!("/api/v1/patients/{patient}/goals")),
        &therapist,
    )
    .await;
    assert_eq!(goals_after, goals_before);
    let sessions_after = get_json(
        &http,
        &server.url(&format!("/api/v1/patients/{patient}/sessions?limit=1000")),
        &therapist,
    )
    .await;
    assert_eq!(sessions_after, sessions_before);
    // Newest first: ours are the last three uploads (the demo may have simulated older ones).
    let mut ids: Vec<String> = sessions_after.as_array().unwrap()[..3]
        .iter()
        .map(|s| s["session_id"].as_str().unwrap().to_string())
        .collect();
    ids.reverse();
    assert_eq!(ids, sessions);
    // Re-uploading after the restart is still idempotent.
    let mut again = session_log(&goal);
    again["session_id"] = json!(sessions[0]);
    let r = http
        .post(server.url("/api/v1/robot/sessions"))
        .bearer_auth(&robot)
        .json(&again)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    server.stop().await;
}

#[tokio::test]
async fn admin_commands_create_users_tokens_and_backups() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("robota.db");
    let run = async |args: &[&str]| run_admin(&db, args, "warn").await.0;
    let out = run(&["create-user", "--username", "root", "--role", "admin"]).await;
    assert!(out.contains("one-time password: "), "{out}");
    let token = run(&["create-token", "--username", "root", "--name", "ops"])
        .await
        .trim()
        .to_string();
    assert!(token.starts_with("stf_"));

    let server = ServerProcess::start(&db, &[]).await;
    let r = client()
        .get(server.url("/api/v1/me"))
        .bearer_auth(&token)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    // Backup while the server runs: a consistent copy.
    let copy = dir.path().join("copy.db");
    let out = run(&["backup", copy.to_str().unwrap()]).await;
    assert!(out.contains("backup written"));
    server.stop().await;
    sqlx::any::install_default_drivers();
    let pool = sqlx::AnyPool::connect(&format!("sqlite://{}", copy.display()))
        .await
        .unwrap();
    assert_eq!(count_rows(&pool, "users").await, 1);
    assert_eq!(count_rows(&pool, "catalogue_options").await, 16);
}

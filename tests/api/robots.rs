//! Robots: registration (token once), listing, last seen, heartbeat, revocation.
use robota_e2e::{assert_error, session_log, spawn_app};
use serde_json::{Value, json};

#[tokio::test]
async fn admin_registers_a_robot_whose_token_is_shown_once_and_stored_hashed() {
    let app = spawn_app().await;
    let r = app
        .post(
            &format!("/api/v1/patients/{}/robots", app.a.patient_id),
            &app.admin.token,
            &json!({ "name": "kitchen" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.unwrap();
    let token = body["token"].as_str().unwrap();
    assert!(token.starts_with("rbt_"));
    let stored: Vec<String> = sqlx::query_scalar("SELECT token_hash FROM robots")
        .fetch_all(&app.pool)
        .await
        .unwrap();
    assert!(stored.iter().all(|h| h.len() == 64 && !h.contains(token)));
    let me: Value = app
        .get("/api/v1/robot/me", token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(me["patient_id"], app.a.patient_id.as_str());
    let list: Vec<Value> = app
        .get(
            &format!("/api/v1/patients/{}/robots", app.a.patient_id),
            &app.caregiver.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(list.len(), 2);
    assert!(
        list.iter()
            .all(|r| r.get("token").is_none() && r.get("token_hash").is_none())
    );
    let all: Vec<Value> = app
        .get("/api/v1/robots", &app.admin.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(all.len(), 3);
}

#[tokio::test]
async fn heartbeat_records_agent_version_plan_version_and_last_seen() {
    let app = spawn_app().await;
    let robot = format!("/api/v1/robots/{}", app.a.robot.robot_id);
    let before: Value = app
        .get(&robot, &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert!(before["last_seen_at"].is_null());
    let r = app
        .post(
            "/api/v1/robot/heartbeat",
            &app.a.robot.token,
            &json!({ "agent_version": "0.3.1", "plan_version": 7, "queued_sessions": 2 }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let after: Value = app
        .get(&robot, &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(after["agent_version"], "0.3.1");
    assert_eq!(after["plan_version"], 7);
    assert_eq!(after["queued_sessions"], 2);
    assert!(after["last_seen_at"].is_string());
    let r = app
        .post(
            "/api/v1/robot/heartbeat",
            &app.a.robot.token,
            &json!({ "agent_version": "" }),
        )
        .await;
    assert_error(r, 422, "agent_version").await;
}

#[tokio::test]
async fn a_revoked_robot_token_is_refused_and_uploads_nothing() {
    let app = spawn_app().await;
    let r = app
        .post(
            &format!("/api/v1/robots/{}/revoke", app.a.robot.robot_id),
            &app.therapist.token,
            &json!({}),
        )
        .await;
    assert_eq!(r.status(), 403);
    let r = app
        .post(
            &format!("/api/v1/robots/{}/revoke", app.a.robot.robot_id),
            &app.admin.token,
            &json!({}),
        )
        .await;
    assert_eq!(r.status(), 200);
    assert!(r.json::<Value>().await.unwrap()["revoked_at"].is_string());
    let r = app
        .upload(&app.a.robot.token, &session_log(&app.a.goal_id))
        .await;
    assert_eq!(r.status(), 401);
    assert_eq!(
        r.json::<protocol::ErrorBody>().await.unwrap().error,
        "unauthorized"
    );
    assert_eq!(app.count("session_logs").await, 0);
    assert_eq!(
        app.get("/api/v1/robot/me", &app.a.robot.token)
            .await
            .status(),
        401
    );
    // The other robot is unaffected.
    assert_eq!(
        app.get("/api/v1/robot/me", &app.b.robot.token)
            .await
            .status(),
        200
    );
}

#[tokio::test]
async fn every_robot_request_updates_last_seen() {
    let app = spawn_app().await;
    app.upload(&app.a.robot.token, &session_log(&app.a.goal_id))
        .await;
    let seen: Option<String> = sqlx::query_scalar("SELECT last_seen_at FROM robots WHERE id = $1")
        .bind(&app.a.robot.robot_id)
        .fetch_one(&app.pool)
        .await
        .unwrap();
    assert!(seen.is_some());
}

//! Goals: create, validation, versioned updates, status changes.
use robota_e2e::{assert_error, spawn_app};
use serde_json::{Value, json};

#[tokio::test]
async fn a_therapist_creates_a_goal_with_defaults() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}/goals", app.a.patient_id);
    let r = app
        .post(
            &path,
            &app.therapist.token,
            &json!({ "advice_set": "wrist_tension", "start_date": "2026-02-01" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let g: Value = r.json().await.unwrap();
    assert_eq!(g["advice_set"], "wrist_tension");
    assert_eq!(g["status"], "active");
    assert_eq!(g["current_version"], 1);
    assert_eq!(g["current"]["session_length_s"], 600.0);
    assert_eq!(g["current"]["break_time_s"], 300.0);
    assert!(
        g["current"]["advice_text"]
            .as_str()
            .unwrap()
            .contains("wrist")
    );
    let list: Vec<Value> = app
        .get(&path, &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(list.len(), 2);
}

#[tokio::test]
async fn goal_settings_out_of_range_are_refused_by_field() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}/goals", app.a.patient_id);
    let cases = [
        (json!({ "advice_set": "nope" }), "advice_set"),
        (
            json!({ "advice_set": "pelvic_tilt", "session_length_s": 59 }),
            "session_length_s",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "session_length_s": 3601, "break_time_s": 10 }),
            "session_length_s",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "break_time_s": 600 }),
            "break_time_s",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "sessions_per_day": 0 }),
            "sessions_per_day",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "sessions_per_day": 11 }),
            "sessions_per_day",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "start_date": "2026-05-01", "end_date": "2026-04-01" }),
            "end_date",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "start_date": "tomorrow" }),
            "start_date",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "start_date": "0000-01-01" }),
            "start_date",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "start_date": "2026-05-01", "end_date": "9999-12-31" }),
            "end_date",
        ),
        (
            json!({ "advice_set": "pelvic_tilt", "advice_text": "  " }),
            "advice_text",
        ),
    ];
    let before = app.count("goal_versions").await;
    for (body, field) in cases {
        let r = app.post(&path, &app.therapist.token, &body).await;
        assert_error(r, 422, field).await;
    }
    let r = app
        .post(
            &path,
            &app.therapist.token,
            &json!({ "advice_set": "pelvic_tilt", "status": "done" }),
        )
        .await;
    assert_error(r, 400, "status").await;
    assert_eq!(app.count("goal_versions").await, before);
}

#[tokio::test]
async fn every_update_makes_a_new_version_and_old_versions_stay_readable() {
    let app = spawn_app().await;
    let goal = format!(
        "/api/v1/patients/{}/goals/{}",
        app.a.patient_id, app.a.goal_id
    );
    let r = app
        .patch(
            &goal,
            &app.therapist.token,
            &json!({ "session_length_s": 900, "sessions_per_day": 3 }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let g: Value = r.json().await.unwrap();
    assert_eq!(g["current_version"], 2);
    assert_eq!(g["current"]["session_length_s"], 900.0);
    assert_eq!(g["advice_set"], "pelvic_tilt");
    let r = app
        .patch(&goal, &app.therapist.token, &json!({ "break_time_s": 950 }))
        .await;
    assert_eq!(r.status(), 422);
    let versions: Vec<Value> = app
        .get(&format!("{goal}/versions"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(versions.len(), 2);
    let v1: Value = app
        .get(&format!("{goal}/versions/1"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(v1["session_length_s"], 600.0);
    assert_eq!(v1["sessions_per_day"], 2);
    assert_eq!(
        app.get(&format!("{goal}/versions/9"), &app.caregiver.token)
            .await
            .status(),
        404
    );
    let current: Value = app
        .get(&goal, &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(current["current"]["sessions_per_day"], 3);
}

#[tokio::test]
async fn status_changes_are_versioned() {
    let app = spawn_app().await;
    let goal = format!(
        "/api/v1/patients/{}/goals/{}",
        app.a.patient_id, app.a.goal_id
    );
    for (status, version) in [
        ("paused", 2),
        ("active", 3),
        ("achieved", 4),
        ("cancelled", 5),
    ] {
        let r = app
            .post(
                &format!("{goal}/status"),
                &app.therapist.token,
                &json!({ "status": status }),
            )
            .await;
        assert_eq!(r.status(), 200);
        let g: Value = r.json().await.unwrap();
        assert_eq!(g["status"], status);
        assert_eq!(g["current_version"], version);
    }
    let versions: Vec<Value> = app
        .get(&format!("{goal}/versions"), &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(versions[1]["status"], "paused");
}

#[tokio::test]
async fn a_goal_of_another_patient_is_not_found_under_this_one() {
    let app = spawn_app().await;
    let path = format!(
        "/api/v1/patients/{}/goals/{}",
        app.a.patient_id, app.b.goal_id
    );
    assert_eq!(app.get(&path, &app.therapist.token).await.status(), 404);
}

#[tokio::test]
async fn an_archived_patients_goals_are_closed_to_changes() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}", app.a.patient_id);
    let r = app
        .post(&format!("{path}/archive"), &app.therapist.token, &json!({}))
        .await;
    assert_eq!(r.status(), 200);
    let goals = format!("{path}/goals");
    let goal = format!("{goals}/{}", app.a.goal_id);
    let r = app
        .post(
            &goals,
            &app.therapist.token,
            &json!({ "advice_set": "wrist_tension" }),
        )
        .await;
    assert_error(r, 409, None).await;
    let r = app
        .patch(&goal, &app.therapist.token, &json!({ "priority": 5 }))
        .await;
    assert_error(r, 409, None).await;
    let r = app
        .post(
            &format!("{goal}/status"),
            &app.therapist.token,
            &json!({ "status": "paused" }),
        )
        .await;
    assert_error(r, 409, None).await;
    // Still readable, and unchanged.
    let g: Value = app
        .get(&goal, &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(g["current_version"], 1);
    assert_eq!(g["status"], "active");
}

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

#[tokio::test]
async fn a_repeated_submission_key_creates_one_goal_and_answers_with_it() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}/goals", app.a.patient_id);
    let key = uuid::Uuid::new_v4().to_string();
    let body = json!({ "advice_set": "wrist_tension", "submission_key": key });
    let before = app.count("goals").await;
    let first = app.post(&path, &app.therapist.token, &body).await;
    assert_eq!(first.status(), 201);
    let first: Value = first.json().await.unwrap();
    let again = app.post(&path, &app.therapist.token, &body).await;
    assert_eq!(again.status(), 200, "a resubmission creates nothing");
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["id"], first["id"]);
    assert_eq!(app.count("goals").await, before + 1);
}

#[tokio::test]
async fn a_second_active_goal_with_the_same_advice_set_needs_a_confirmation() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}/goals", app.a.patient_id);
    let before = app.count("goals").await;
    let r = app
        .post(
            &path,
            &app.therapist.token,
            &json!({ "advice_set": "pelvic_tilt" }),
        )
        .await;
    let e = assert_error(r, 409, "advice_set").await;
    assert!(e.message.contains(&app.a.goal_id), "{}", e.message);
    assert!(e.message.contains("confirm_duplicate"), "{}", e.message);
    assert_eq!(app.count("goals").await, before, "nothing stored");
    // A paused one is no second active goal; making it active again asks as well.
    let r = app
        .post(
            &path,
            &app.therapist.token,
            &json!({ "advice_set": "pelvic_tilt", "status": "paused" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let paused: Value = r.json().await.unwrap();
    let status = format!("{path}/{}/status", paused["id"].as_str().unwrap());
    let r = app
        .post(
            &status,
            &app.therapist.token,
            &json!({ "status": "active" }),
        )
        .await;
    assert_error(r, 409, "advice_set").await;
    let r = app
        .post(
            &status,
            &app.therapist.token,
            &json!({ "status": "active", "confirm_duplicate": true }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let r = app
        .post(
            &path,
            &app.therapist.token,
            &json!({ "advice_set": "pelvic_tilt", "confirm_duplicate": true }),
        )
        .await;
    assert_eq!(r.status(), 201, "confirmed, a third is added");
}

#[tokio::test]
async fn an_edit_that_changes_nothing_makes_no_version() {
    let app = spawn_app().await;
    let goal = format!(
        "/api/v1/patients/{}/goals/{}",
        app.a.patient_id, app.a.goal_id
    );
    let same = json!({ "sessions_per_day": 2, "session_length_s": 600, "break_time_s": 300,
        "start_date": "2026-01-01", "priority": 0, "advice_text": "Stretch your back" });
    let r = app.patch(&goal, &app.therapist.token, &same).await;
    assert_eq!(r.status(), 200);
    let g: Value = r.json().await.unwrap();
    assert_eq!(g["current_version"], 1);
    assert_eq!(app.count("goal_versions").await, 2, "one per fixture goal");
    let r = app
        .patch(&goal, &app.therapist.token, &json!({ "priority": 3 }))
        .await;
    let g: Value = r.json().await.unwrap();
    assert_eq!(g["current_version"], 2);
}

#[tokio::test]
async fn every_version_names_who_saved_it_and_when() {
    let app = spawn_app().await;
    let goal = format!(
        "/api/v1/patients/{}/goals/{}",
        app.a.patient_id, app.a.goal_id
    );
    app.patch(&goal, &app.therapist.token, &json!({ "priority": 3 }))
        .await;
    let versions: Vec<Value> = app
        .get(&format!("{goal}/versions"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(versions.len(), 2);
    for v in &versions {
        assert_eq!(v["saved_by"], "therapist", "{v}");
        assert!(v["created_at"].is_string(), "{v}");
    }
    let v2: Value = app
        .get(&format!("{goal}/versions/2"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(v2["saved_by"], "therapist");
    assert_eq!(v2["priority"], 3);
}

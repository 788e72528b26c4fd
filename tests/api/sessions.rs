//! `POST /api/v1/robot/sessions`: storage, idempotency, and every kind of bad input answered
//! 4xx naming the field with nothing stored.
use robota_e2e::{TestApp, assert_error, session_log, spawn_app, spawn_app_with};
use serde_json::{Value, json};

async fn row_counts(app: &TestApp) -> (i64, i64, i64) {
    (
        app.count("session_logs").await,
        app.count("session_activities").await,
        app.count("session_events").await,
    )
}

#[tokio::test]
async fn a_session_log_is_stored_with_its_activities_and_events() {
    let app = spawn_app().await;
    let log = session_log(&app.a.goal_id);
    let r = app.upload(&app.a.robot.token, &log).await;
    assert_eq!(r.status(), 201);
    let receipt: protocol::SessionReceipt = r.json().await.unwrap();
    assert!(receipt.created);
    assert_eq!(
        receipt.session_id.to_string(),
        log["session_id"].as_str().unwrap()
    );
    assert_eq!(row_counts(&app).await, (1, 3, 1));

    // Staff read it back exactly as uploaded.
    let list: Vec<Value> = app
        .get(
            &format!("/api/v1/patients/{}/sessions", app.a.patient_id),
            &app.caregiver.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(list.len(), 1);
    assert_eq!(list[0]["advice_set"], "pelvic_tilt");
    assert_eq!(list[0]["activity_count"], 3);
    assert_eq!(list[0]["active_seconds"], 445.0);
    let one: Value = app
        .get(
            &format!(
                "/api/v1/patients/{}/sessions/{}",
                app.a.patient_id, receipt.session_id
            ),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    let expected: protocol::SessionLog = serde_json::from_value(log).unwrap();
    let got: protocol::SessionLog = serde_json::from_value(one["log"].clone()).unwrap();
    assert_eq!(got, expected);
}

#[tokio::test]
async fn re_uploading_the_same_session_id_succeeds_and_stores_nothing_new() {
    let app = spawn_app().await;
    let log = session_log(&app.a.goal_id);
    assert_eq!(app.upload(&app.a.robot.token, &log).await.status(), 201);
    let counts = row_counts(&app).await;
    // The same log, its times written in another offset: the same content.
    let mut same = log.clone();
    same["started_at"] = json!("2026-03-01T11:00:00+01:00");
    for body in [&log, &same] {
        let r = app.upload(&app.a.robot.token, body).await;
        assert_eq!(r.status(), 200);
        assert!(!r.json::<protocol::SessionReceipt>().await.unwrap().created);
    }
    assert_eq!(row_counts(&app).await, counts);
}

#[tokio::test]
async fn the_same_session_id_with_different_content_is_a_conflict() {
    let app = spawn_app().await;
    let log = session_log(&app.a.goal_id);
    assert_eq!(app.upload(&app.a.robot.token, &log).await.status(), 201);
    let counts = row_counts(&app).await;
    let edits: [fn(&mut Value); 3] = [
        |l| l["activities"] = json!([]),
        |l| l["activities"][0]["duration_s"] = json!(96.0),
        |l| l["end_reason"] = json!("patient_stopped"),
    ];
    for edit in edits {
        let mut changed = log.clone();
        edit(&mut changed);
        let r = app.upload(&app.a.robot.token, &changed).await;
        assert_error(r, 409, "session_id").await;
    }
    assert_eq!(row_counts(&app).await, counts);
    let stored: Value = app
        .get(
            &format!(
                "/api/v1/patients/{}/sessions/{}",
                app.a.patient_id,
                log["session_id"].as_str().unwrap()
            ),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(stored["log"]["activities"].as_array().unwrap().len(), 3);
}

#[tokio::test]
async fn racing_uploads_of_one_id_with_different_content_store_one_and_refuse_the_rest() {
    let app = spawn_app().await;
    let log = session_log(&app.a.goal_id);
    let tasks: Vec<_> = (0..6)
        .map(|i| {
            let mut body = log.clone();
            body["activities"][0]["duration_s"] = json!(90.0 + i as f64);
            let (client, url, token) = (
                app.client.clone(),
                app.url("/api/v1/robot/sessions"),
                app.a.robot.token.clone(),
            );
            tokio::spawn(async move {
                let r = client
                    .post(url)
                    .bearer_auth(token)
                    .json(&body)
                    .send()
                    .await
                    .unwrap();
                let status = r.status().as_u16();
                let field = r.json::<Value>().await.unwrap()["field"].clone();
                (status, field)
            })
        })
        .collect();
    let mut answers = Vec::new();
    for t in tasks {
        answers.push(t.await.unwrap());
    }
    assert_eq!(
        answers.iter().filter(|(s, _)| *s == 201).count(),
        1,
        "{answers:?}"
    );
    assert!(
        answers
            .iter()
            .all(|(s, f)| *s == 201 || (*s == 409 && f == "session_id")),
        "{answers:?}"
    );
    assert_eq!(row_counts(&app).await, (1, 3, 1));
}

#[tokio::test]
async fn an_archived_patient_takes_no_uploads() {
    let app = spawn_app().await;
    let stored = session_log(&app.a.goal_id);
    assert_eq!(app.upload(&app.a.robot.token, &stored).await.status(), 201);
    let r = app
        .post(
            &format!("/api/v1/patients/{}/archive", app.a.patient_id),
            &app.therapist.token,
            &json!({}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let counts = row_counts(&app).await;
    let r = app
        .upload(&app.a.robot.token, &session_log(&app.a.goal_id))
        .await;
    assert_error(r, 409, None).await;
    // A retry of a log stored before the archive is still answered as stored.
    assert_eq!(app.upload(&app.a.robot.token, &stored).await.status(), 200);
    assert_eq!(row_counts(&app).await, counts);
}

#[tokio::test]
async fn concurrent_uploads_of_one_session_store_it_once() {
    let app = spawn_app().await;
    let log = session_log(&app.a.goal_id);
    let tasks: Vec<_> = (0..8)
        .map(|_| {
            let (client, url, token, log) = (
                app.client.clone(),
                app.url("/api/v1/robot/sessions"),
                app.a.robot.token.clone(),
                log.clone(),
            );
            tokio::spawn(async move {
                client
                    .post(url)
                    .bearer_auth(token)
                    .json(&log)
                    .send()
                    .await
                    .unwrap()
                    .status()
                    .as_u16()
            })
        })
        .collect();
    let mut statuses = Vec::new();
    for t in tasks {
        statuses.push(t.await.unwrap());
    }
    assert_eq!(
        statuses.iter().filter(|s| **s == 201).count(),
        1,
        "{statuses:?}"
    );
    assert!(
        statuses.iter().all(|s| *s == 201 || *s == 200),
        "{statuses:?}"
    );
    assert_eq!(row_counts(&app).await, (1, 3, 1));
}

/// Applies `edit` to a valid log, uploads it, and checks the answer names `field`.
async fn refused(app: &TestApp, edit: impl FnOnce(&mut Value), status: u16, field: Option<&str>) {
    let mut log = session_log(&app.a.goal_id);
    edit(&mut log);
    let before = row_counts(app).await;
    let r = app.upload(&app.a.robot.token, &log).await;
    let e = assert_error(r, status, field).await;
    assert!(!e.message.is_empty(), "{log}");
    assert_eq!(row_counts(app).await, before, "nothing stored for {log}");
}

#[tokio::test]
async fn malformed_json_is_refused() {
    let app = spawn_app().await;
    for body in ["{\"session_id\": ", "not json", "[]", ""] {
        let r = app.upload_raw(&app.a.robot.token, body).await;
        assert_eq!(r.status(), 400, "{body:?}");
        assert_eq!(
            r.json::<protocol::ErrorBody>().await.unwrap().error,
            "bad_request"
        );
    }
    assert_eq!(row_counts(&app).await, (0, 0, 0));
}

#[tokio::test]
async fn type_errors_and_missing_fields_name_the_json_path() {
    let app = spawn_app().await;
    refused(
        &app,
        |l| l["activities"][2]["duration_s"] = json!("long"),
        400,
        Some("activities[2].duration_s"),
    )
    .await;
    refused(
        &app,
        |l| l["session_id"] = json!("not-a-uuid"),
        400,
        Some("session_id"),
    )
    .await;
    refused(
        &app,
        |l| l["started_at"] = json!("yesterday"),
        400,
        Some("started_at"),
    )
    .await;
    refused(
        &app,
        |l| l["end_reason"] = json!("bored"),
        400,
        Some("end_reason"),
    )
    .await;
    refused(
        &app,
        |l| l["events"][0]["kind"] = json!("dance"),
        400,
        Some("events[0].kind"),
    )
    .await;
    refused(
        &app,
        |l| l["activities"][1]["colour"] = json!("red"),
        400,
        Some("activities[1].colour"),
    )
    .await;
    refused(
        &app,
        |l| {
            l.as_object_mut().unwrap().remove("goal_id");
        },
        400,
        None,
    )
    .await;
}

#[tokio::test]
async fn an_unknown_option_is_refused() {
    let app = spawn_app().await;
    refused(
        &app,
        |l| l["activities"][1]["option"] = json!("elbows.standing"),
        422,
        Some("activities[1].option"),
    )
    .await;
    refused(
        &app,
        |l| l["activities"][0]["option"] = json!("back"),
        422,
        Some("activities[0].option"),
    )
    .await;
}

#[tokio::test]
async fn negative_or_absurd_durations_are_refused() {
    let app = spawn_app().await;
    refused(
        &app,
        |l| l["activities"][0]["duration_s"] = json!(-1.0),
        422,
        Some("activities[0].duration_s"),
    )
    .await;
    refused(
        &app,
        |l| l["activities"][2]["duration_s"] = json!(4000.0),
        422,
        Some("activities[2].duration_s"),
    )
    .await;
    refused(
        &app,
        |l| l["activities"][2]["duration_s"] = json!(1e300),
        422,
        Some("activities[2].duration_s"),
    )
    .await;
}

#[tokio::test]
async fn a_session_that_ended_before_it_started_is_refused() {
    let app = spawn_app().await;
    refused(
        &app,
        |l| l["ended_at"] = json!("2026-03-01T09:00:00Z"),
        422,
        Some("ended_at"),
    )
    .await;
}

#[tokio::test]
async fn an_activity_or_event_outside_the_session_is_refused() {
    let app = spawn_app().await;
    refused(
        &app,
        |l| l["activities"][0]["started_at"] = json!("2026-03-01T09:59:00Z"),
        422,
        Some("activities[0].started_at"),
    )
    .await;
    // Starts inside but runs past the end.
    refused(
        &app,
        |l| l["activities"][2]["started_at"] = json!("2026-03-01T10:08:00Z"),
        422,
        Some("activities[2].started_at"),
    )
    .await;
    refused(
        &app,
        |l| l["events"][0]["at"] = json!("2026-03-01T11:00:00Z"),
        422,
        Some("events[0].at"),
    )
    .await;
}

/// A log of `n` one-second activities, one every two seconds, in a session long enough.
fn many_activities(goal_id: &str, n: usize) -> Value {
    let mut log = session_log(goal_id);
    let start = time::macros::datetime!(2026-03-01 10:00 UTC);
    let at = |s: i64| {
        (start + time::Duration::seconds(s))
            .format(&time::format_description::well_known::Rfc3339)
            .unwrap()
    };
    log["ended_at"] = json!(at(2 * n as i64 + 10));
    log["activities"] = (0..n)
        .map(|i| json!({ "option": "back.standing", "started_at": at(2 * i as i64 + 1), "duration_s": 1.0 }))
        .collect();
    log["events"] = json!([]);
    log
}

#[tokio::test]
async fn more_activities_than_the_engine_learns_from_are_refused() {
    let app = spawn_app().await;
    let limit = orirl::trajectory::MAX_ACTIVITIES;
    for n in [limit + 1, 10_000] {
        let r = app
            .upload(&app.a.robot.token, &many_activities(&app.a.goal_id, n))
            .await;
        assert_error(r, 422, "activities").await;
    }
    assert_eq!(row_counts(&app).await, (0, 0, 0));
    let r = app
        .upload(&app.a.robot.token, &many_activities(&app.a.goal_id, limit))
        .await;
    assert_eq!(r.status(), 201);
    // An activity longer than the engine's longest is refused by name, even in a long session.
    let mut log = session_log(&app.a.goal_id);
    log["ended_at"] = json!("2026-03-01T15:00:00Z");
    log["activities"][2]["duration_s"] = json!(orirl::trajectory::MAX_ACTIVITY_S + 60.0);
    let r = app.upload(&app.a.robot.token, &log).await;
    assert_error(r, 422, "activities[2].duration_s").await;
    // A ranking's state has the same limit.
    let state = |n: usize| json!({ "state": { "activities": vec![json!({ "option": "back.standing", "duration_s": 1.0 }); n] } });
    let r = app
        .post("/api/v1/robot/rank", &app.a.robot.token, &state(limit + 1))
        .await;
    assert_error(r, 422, "state.activities").await;
    let r = app
        .post("/api/v1/robot/rank", &app.a.robot.token, &state(limit))
        .await;
    assert_eq!(r.status(), 200);
}

#[tokio::test]
async fn times_before_2000_or_past_the_servers_clock_are_refused_by_field() {
    let app = spawn_app().await;
    // Year 0 (here east of UTC: year -1 in UTC) was stored, and made the capability report
    // 105,761 weeks long; issue 13 also saw such a year panic the handler while formatting it
    // for storage, which `db::timestamp` can no longer do.
    refused(
        &app,
        |l| {
            l["started_at"] = json!("0000-01-01T00:30:00+01:00");
            l["ended_at"] = json!("0000-01-01T00:40:00+01:00");
            l["activities"] = json!([]);
            l["events"] = json!([]);
        },
        422,
        Some("started_at"),
    )
    .await;
    refused(
        &app,
        |l| {
            l["started_at"] = json!("0000-01-01T00:00:00Z");
            l["ended_at"] = json!("0000-01-01T00:10:00Z");
            l["activities"] = json!([]);
            l["events"] = json!([]);
        },
        422,
        Some("started_at"),
    )
    .await;
    refused(
        &app,
        |l| {
            l["started_at"] = json!("1999-12-31T23:55:00Z");
            l["ended_at"] = json!("2000-01-01T00:05:00Z");
            l["activities"] = json!([]);
            l["events"] = json!([]);
        },
        422,
        Some("started_at"),
    )
    .await;
    let late = (time::OffsetDateTime::now_utc() + time::Duration::minutes(55))
        .format(&time::format_description::well_known::Rfc3339)
        .unwrap();
    let later = (time::OffsetDateTime::now_utc() + time::Duration::minutes(65))
        .format(&time::format_description::well_known::Rfc3339)
        .unwrap();
    refused(
        &app,
        |l| {
            l["started_at"] = json!(late);
            l["ended_at"] = json!(later);
            l["activities"] = json!([]);
            l["events"] = json!([]);
        },
        422,
        Some("ended_at"),
    )
    .await;
    assert_eq!(
        app.get_anonymous("/healthz").await.status(),
        200,
        "the server is still up"
    );
}

#[tokio::test]
async fn a_goal_of_another_patient_or_an_unknown_version_is_refused() {
    let app = spawn_app().await;
    let other = app.b.goal_id.clone();
    refused(&app, |l| l["goal_id"] = json!(other), 422, Some("goal_id")).await;
    refused(
        &app,
        |l| l["goal_id"] = json!(uuid::Uuid::new_v4()),
        422,
        Some("goal_id"),
    )
    .await;
    refused(
        &app,
        |l| l["goal_version"] = json!(2),
        422,
        Some("goal_version"),
    )
    .await;
    refused(
        &app,
        |l| l["plan_version"] = json!(-1),
        422,
        Some("plan_version"),
    )
    .await;
}

#[tokio::test]
async fn a_session_id_stored_for_another_patient_is_a_conflict() {
    let app = spawn_app().await;
    let log_b = session_log(&app.b.goal_id);
    assert_eq!(app.upload(&app.b.robot.token, &log_b).await.status(), 201);
    let id = log_b["session_id"].clone();
    refused(&app, |l| l["session_id"] = id, 409, Some("session_id")).await;
}

#[tokio::test]
async fn an_oversize_body_is_refused_with_413() {
    let app = spawn_app_with(|c| c.max_body_bytes = 64 * 1024).await;
    let mut log = session_log(&app.a.goal_id);
    let acts: Vec<Value> = (0..2000)
        .map(|_| json!({ "option": "back.standing", "started_at": "2026-03-01T10:00:30Z", "duration_s": 0.1 }))
        .collect();
    log["activities"] = json!(acts);
    let r = app.upload(&app.a.robot.token, &log).await;
    assert_eq!(r.status(), 413);
    assert_eq!(
        r.json::<protocol::ErrorBody>().await.unwrap().error,
        "payload_too_large"
    );
    assert_eq!(row_counts(&app).await, (0, 0, 0));
}

#[tokio::test]
async fn an_empty_session_is_stored() {
    let app = spawn_app().await;
    let mut log = session_log(&app.a.goal_id);
    log["activities"] = json!([]);
    log["end_reason"] = json!("patient_stopped");
    log.as_object_mut().unwrap().remove("events");
    assert_eq!(app.upload(&app.a.robot.token, &log).await.status(), 201);
    assert_eq!(row_counts(&app).await, (1, 0, 0));
}

#[tokio::test]
async fn logs_load_back_per_patient_in_upload_order() {
    let app = spawn_app().await;
    let mut ids = Vec::new();
    for _ in 0..3 {
        let log = session_log(&app.a.goal_id);
        ids.push(log["session_id"].as_str().unwrap().to_string());
        app.upload(&app.a.robot.token, &log).await;
        app.upload(&app.b.robot.token, &session_log(&app.b.goal_id))
            .await;
    }
    let mut conn = app.pool.acquire().await.unwrap();
    let logs =
        server::db::sessions::list_logs_for_patient(&mut conn, app.a.patient_id.parse().unwrap())
            .await
            .unwrap();
    let got: Vec<String> = logs.iter().map(|l| l.session_id.to_string()).collect();
    assert_eq!(got, ids);
    let stored =
        server::db::sessions::list_stored_for_patient(&mut conn, app.a.patient_id.parse().unwrap())
            .await
            .unwrap();
    assert!(
        stored
            .iter()
            .all(|s| s.advice_set == "pelvic_tilt" && s.log.activities.len() == 3)
    );
}

//! Adherence: a day is judged by the goal as it stood that day, in the patient's calendar; an
//! edit or a cancellation changes the days after it, not before; days before a goal existed are
//! not missed; today is in progress. Checked in the API and in what the patient page says.
use robota_e2e::{TestApp, spawn_app};
use serde_json::{Value, json};
use time::format_description::well_known::Rfc3339;
use time::{Duration, OffsetDateTime};

/// A two-activity session of goal `goal` (version `version`) starting at `at`.
fn log_at(goal: &str, version: i64, at: OffsetDateTime) -> Value {
    let t = |s: i64| (at + Duration::seconds(s)).format(&Rfc3339).unwrap();
    json!({
        "session_id": uuid::Uuid::new_v4(),
        "goal_id": goal,
        "goal_version": version,
        "plan_version": 0,
        "started_at": t(0),
        "ended_at": t(300),
        "end_reason": "time_budget",
        "activities": [
            { "option": "back.standing", "started_at": t(10), "duration_s": 95.0 },
            { "option": "neck.non_standing", "started_at": t(120), "duration_s": 100.0 }
        ],
        "events": []
    })
}

/// Backdates the fixture goal (and its first version) by `days`, as if set a while ago.
async fn backdate_goal(app: &TestApp, goal: &str, days: i64) {
    let at = (OffsetDateTime::now_utc() - Duration::days(days))
        .format(&Rfc3339)
        .unwrap();
    for sql in [
        "UPDATE goals SET created_at = $1, updated_at = $1 WHERE id = $2",
        "UPDATE goal_versions SET created_at = $1 WHERE goal_id = $2",
    ] {
        sqlx::query(sql)
            .bind(&at)
            .bind(goal)
            .execute(&app.pool)
            .await
            .unwrap();
    }
}

async fn adherence(app: &TestApp, days: u32) -> Value {
    let r = app
        .get(
            &format!(
                "/api/v1/patients/{}/adherence?days={days}",
                app.a.patient_id
            ),
            &app.caregiver.token,
        )
        .await;
    assert_eq!(r.status(), 200);
    r.json().await.unwrap()
}

fn planned_done_state(day: &Value) -> (i64, i64, String) {
    (
        day["planned"].as_i64().unwrap(),
        day["done"].as_i64().unwrap(),
        day["state"].as_str().unwrap().to_string(),
    )
}

#[tokio::test]
async fn an_edit_and_a_cancellation_change_the_days_after_them_not_before() {
    let app = spawn_app().await;
    let goal = app.a.goal_id.clone();
    backdate_goal(&app, &goal, 10).await;
    // Two sessions (the goal's 2 per day) on each of the six days before today, at noon UTC.
    let noon = OffsetDateTime::now_utc().replace_time(time::macros::time!(12:00));
    for back in 1..=6 {
        for h in [0, 2] {
            let at = noon - Duration::days(back) + Duration::hours(h);
            let r = app.upload(&app.a.robot.token, &log_at(&goal, 1, at)).await;
            assert_eq!(r.status(), 201);
        }
    }
    let before = adherence(&app, 7).await;
    let days = before["days"].as_array().unwrap();
    assert_eq!(days.len(), 7);
    for d in &days[..6] {
        assert_eq!(planned_done_state(d), (2, 2, "done".into()), "{d}");
        assert_eq!(d["goals"][0]["version"], 1);
    }
    assert_eq!(days[6]["state"], "today");

    // 2 → 3 sessions a day: past days still read 2 of 2, today plans 3.
    let path = format!("/api/v1/patients/{}/goals/{goal}", app.a.patient_id);
    let r = app
        .patch(
            &path,
            &app.therapist.token,
            &json!({ "sessions_per_day": 3 }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let after = adherence(&app, 7).await;
    let days = after["days"].as_array().unwrap();
    for d in &days[..6] {
        assert_eq!(planned_done_state(d), (2, 2, "done".into()), "{d}");
    }
    assert_eq!(planned_done_state(&days[6]), (3, 0, "today".into()));
    assert_eq!(days[6]["goals"][0]["version"], 2);

    // The patient page says the same: 12 done of 12 + 3 planned.
    let client = robota_e2e::web::cookie_client();
    let (_, r) =
        robota_e2e::web::submit_login(&client, &app.base, "therapist", &app.therapist.password)
            .await;
    assert!(r.status().is_redirection() || r.status().is_success());
    let html = client
        .get(app.url(&format!("/patients/{}", app.a.patient_id)))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        html.contains("12 of 15 planned sessions"),
        "the patient page's last 7 days"
    );

    // Cancelled: nothing planned from today on; the past keeps its numbers.
    let r = app
        .post(
            &format!("{path}/status"),
            &app.therapist.token,
            &json!({ "status": "cancelled" }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let cancelled = adherence(&app, 7).await;
    let days = cancelled["days"].as_array().unwrap();
    assert_eq!(planned_done_state(&days[5]), (2, 2, "done".into()));
    assert_eq!(days[6]["planned"], 0);
}

#[tokio::test]
async fn days_before_a_goal_existed_are_not_missed_and_today_is_in_progress() {
    let app = spawn_app().await;
    // The fixture goal was created just now.
    let a = adherence(&app, 7).await;
    let days = a["days"].as_array().unwrap();
    for d in &days[..6] {
        assert_eq!(d["state"], "before_start", "{d}");
        assert_eq!(d["planned"], 0);
    }
    assert_eq!(planned_done_state(&days[6]), (2, 0, "today".into()));
    assert_eq!(a["timezone"], "UTC");
}

#[tokio::test]
async fn a_missed_day_and_a_partly_done_day_read_as_such() {
    let app = spawn_app().await;
    let goal = app.a.goal_id.clone();
    backdate_goal(&app, &goal, 5).await;
    let noon = OffsetDateTime::now_utc().replace_time(time::macros::time!(12:00));
    let r = app
        .upload(
            &app.a.robot.token,
            &log_at(&goal, 1, noon - Duration::days(1)),
        )
        .await;
    assert_eq!(r.status(), 201);
    let a = adherence(&app, 3).await;
    let days = a["days"].as_array().unwrap();
    assert_eq!(planned_done_state(&days[0]), (2, 0, "missed".into()));
    assert_eq!(planned_done_state(&days[1]), (2, 1, "partly".into()));
    let bad = app
        .get(
            &format!("/api/v1/patients/{}/adherence?days=0", app.a.patient_id),
            &app.caregiver.token,
        )
        .await;
    robota_e2e::assert_error(bad, 422, Some("days")).await;
}

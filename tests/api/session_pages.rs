//! The session page (`/patients/{id}/sessions/{session_id}`) and the sessions export
//! (`GET /api/v1/patients/{id}/sessions` with `Accept: text/csv`, and the page's download link):
//! what a therapist or caregiver reads there, and who may read it.
use robota_e2e::web::signed_in;
use robota_e2e::{TestApp, session_log, spawn_app};
use serde_json::{Value, json};

/// Stores the standard test session for patient A (10:00-10:10 UTC on 2026-03-01: back
/// standing 95 s, neck seated 150 s, back seated 200 s, a break prompt) with the patient in
/// Amsterdam; returns its id.
async fn one_session(app: &TestApp) -> String {
    let r = app
        .patch(
            &format!("/api/v1/patients/{}", app.a.patient_id),
            &app.therapist.token,
            &json!({"timezone": "Europe/Amsterdam"}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let log = session_log(&app.a.goal_id);
    let r = app.upload(&app.a.robot.token, &log).await;
    assert!(r.status().is_success(), "{}", r.text().await.unwrap());
    log["session_id"].as_str().unwrap().to_string()
}

async fn page(client: &reqwest::Client, app: &TestApp, path: &str) -> (u16, String) {
    let r = client.get(app.url(path)).send().await.unwrap();
    (r.status().as_u16(), r.text().await.unwrap())
}

#[tokio::test]
async fn the_session_page_tells_therapist_and_caregiver_what_was_done_in_words() {
    let app = spawn_app().await;
    let id = one_session(&app).await;
    let path = format!("/patients/{}/sessions/{id}", app.a.patient_id);
    for (who, password) in [
        ("therapist", &app.therapist.password),
        ("caregiver", &app.caregiver.password),
    ] {
        let client = signed_in(&app.base, who, password).await;
        let (status, html) = page(&client, &app, &path).await;
        assert_eq!(status, 200, "{who}");
        // Local time on the patient's clock, with the zone.
        assert!(
            html.contains("Session of 1 Mar 2026, 11:00 CET"),
            "{who}: {html}"
        );
        for words in [
            "Lower back stretch, standing",
            "Neck stretch, seated or lying",
            "Lower back stretch, seated or lying",
            "<td>1.6</td>",
            "<td>2.5</td>",
            "<td>3.3</td>",
            "7.4 minutes of exercise, 2 of them advised",
            "time was used up",
            "Suggested a short break",
            "1 Mar 2026, 11:05 CET",
            "Pelvic tilt</a>, version 1",
            "Robot plan</dt><dd>version 0",
            "10.0 minutes",
        ] {
            assert!(html.contains(words), "{who} reads {words:?}");
        }
        assert_eq!(html.matches(">advised</span>").count(), 2, "{who}");
        assert_eq!(html.matches("not advised").count(), 1, "{who}");
        assert_eq!(html.matches("<td>standing</td>").count(), 1, "{who}");
        assert_eq!(html.matches("<td>seated or lying</td>").count(), 2, "{who}");
        assert!(!html.contains("time_budget"), "no wire names: {who}");
        // The patient page links the session row to it.
        let (_, patient) = page(&client, &app, &format!("/patients/{}", app.a.patient_id)).await;
        assert!(patient.contains(&format!("href=\"{path}\"")), "{who}");
        assert!(
            patient.contains(&format!(
                "href=\"/patients/{}/sessions.csv\"",
                app.a.patient_id
            )),
            "{who}: the download link"
        );
    }
    let audited: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM audit_log WHERE action = 'read' AND entity = 'session' AND entity_id = $1",
    )
    .bind(&id)
    .fetch_one(&app.pool)
    .await
    .unwrap();
    assert_eq!(audited, 2, "each read of the page is audited");
}

#[tokio::test]
async fn the_session_page_is_404_for_others_and_403_for_admins() {
    let app = spawn_app().await;
    let id = one_session(&app).await;
    let path = format!("/patients/{}/sessions/{id}", app.a.patient_id);
    let other = signed_in(&app.base, "other-caregiver", &app.other_caregiver.password).await;
    assert_eq!(page(&other, &app, &path).await.0, 404);
    // Under the other's own patient the session is no session of theirs either.
    let theirs = format!("/patients/{}/sessions/{id}", app.b.patient_id);
    assert_eq!(page(&other, &app, &theirs).await.0, 404);
    let admin = signed_in(&app.base, "admin", &app.admin.password).await;
    assert_eq!(page(&admin, &app, &path).await.0, 403);
    let therapist = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let unknown = format!(
        "/patients/{}/sessions/{}",
        app.a.patient_id,
        uuid::Uuid::new_v4()
    );
    assert_eq!(page(&therapist, &app, &unknown).await.0, 404);
    let garbage = format!("/patients/{}/sessions/not-an-id", app.a.patient_id);
    assert_eq!(page(&therapist, &app, &garbage).await.0, 404);
}

/// The CSV as records of fields (RFC 4180: quoted fields may hold commas, quotes, newlines).
fn parse_csv(text: &str) -> Vec<Vec<String>> {
    let mut rows = vec![];
    let mut row = vec![];
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') => quoted = true,
            (false, ',') => row.push(std::mem::take(&mut field)),
            (false, '\r') => {}
            (false, '\n') => {
                row.push(std::mem::take(&mut field));
                rows.push(std::mem::take(&mut row));
            }
            (false, c) => field.push(c),
        }
    }
    rows
}

async fn csv(app: &TestApp, token: &str) -> reqwest::Response {
    app.client
        .get(app.url(&format!("/api/v1/patients/{}/sessions", app.a.patient_id)))
        .bearer_auth(token)
        .header("accept", "text/csv")
        .send()
        .await
        .unwrap()
}

#[tokio::test]
async fn sessions_export_as_csv_one_row_per_activity_with_quoted_fields() {
    let app = spawn_app().await;
    let r = app
        .post(
            "/api/v1/catalogues/prehab-rsi/options",
            &app.admin.token,
            &json!({"id": "back.standing.wall", "group": "back", "variant": "standing",
                    "title": "Wall slide, \"gentle\", standing", "instructions": "Lean on a wall."}),
        )
        .await;
    assert!(r.status().is_success(), "{}", r.text().await.unwrap());
    let id = one_session(&app).await;
    let mut second = session_log(&app.a.goal_id);
    second["started_at"] = json!("2026-03-02T09:00:00Z");
    second["ended_at"] = json!("2026-03-02T09:10:00Z");
    second["end_reason"] = json!("patient_stopped");
    second["activities"] = json!([
        { "option": "back.standing.wall", "started_at": "2026-03-02T09:00:10Z", "duration_s": 61.0 }
    ]);
    second["events"] = json!([]);
    assert!(
        app.upload(&app.a.robot.token, &second)
            .await
            .status()
            .is_success()
    );
    let mut empty = session_log(&app.a.goal_id);
    empty["started_at"] = json!("2026-03-03T09:00:00Z");
    empty["ended_at"] = json!("2026-03-03T09:00:30Z");
    empty["end_reason"] = json!("patient_stopped");
    empty["activities"] = json!([]);
    empty["events"] = json!([]);
    assert!(
        app.upload(&app.a.robot.token, &empty)
            .await
            .status()
            .is_success()
    );

    let r = csv(&app, &app.caregiver.token).await;
    assert_eq!(r.status(), 200);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/csv")
    );
    let disposition = r.headers()["content-disposition"]
        .to_str()
        .unwrap()
        .to_string();
    assert!(disposition.starts_with("attachment"), "{disposition}");
    assert!(disposition.contains(".csv"), "{disposition}");
    let text = r.text().await.unwrap();
    assert!(
        text.contains(",\"Wall slide, \"\"gentle\"\", standing\","),
        "a title with a comma and quotes is one quoted field: {text}"
    );
    let rows = parse_csv(&text);
    assert_eq!(
        rows[0],
        [
            "session_id",
            "started_local",
            "started_utc",
            "goal_id",
            "goal",
            "goal_version",
            "option_id",
            "option_title",
            "group",
            "variant",
            "standing",
            "minutes",
            "advised",
            "end_reason",
            "end_reason_code"
        ]
    );
    assert_eq!(
        rows.len(),
        1 + 3 + 1 + 1,
        "a header, one row per activity, one for the empty session"
    );
    assert!(
        rows.iter().all(|r| r.len() == 15),
        "every row has every column"
    );
    assert_eq!(
        rows[1],
        [
            id.as_str(),
            "2026-03-01 11:00 CET",
            "2026-03-01T10:00:00.000000000Z",
            app.a.goal_id.as_str(),
            "Pelvic tilt",
            "1",
            "back.standing",
            "Lower back stretch, standing",
            "back",
            "standing",
            "yes",
            "1.58",
            "yes",
            "the session's time was used up",
            "time_budget"
        ]
    );
    assert_eq!(
        rows[2][6..13],
        [
            "neck.non_standing",
            "Neck stretch, seated or lying",
            "neck",
            "non_standing",
            "no",
            "2.50",
            "no"
        ]
    );
    assert_eq!(rows[4][7], "Wall slide, \"gentle\", standing");
    assert_eq!(rows[4][11], "1.02");
    assert_eq!(rows[4][13], "the patient chose to stop");
    assert_eq!(
        rows[5][6..13],
        ["", "", "", "", "", "", ""],
        "the empty session keeps its row"
    );

    // JSON stays the default.
    let r = app
        .get(
            &format!("/api/v1/patients/{}/sessions", app.a.patient_id),
            &app.caregiver.token,
        )
        .await;
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("application/json")
    );
    let list: Vec<Value> = r.json().await.unwrap();
    assert_eq!(list.len(), 3);

    // The page's download link gives the same file to a signed-in caregiver.
    let client = signed_in(&app.base, "caregiver", &app.caregiver.password).await;
    let r = client
        .get(app.url(&format!("/patients/{}/sessions.csv", app.a.patient_id)))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert!(
        r.headers()["content-disposition"]
            .to_str()
            .unwrap()
            .starts_with("attachment")
    );
    assert_eq!(parse_csv(&r.text().await.unwrap()), rows);

    let exports: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM audit_log WHERE action = 'export' AND entity = 'session'",
    )
    .fetch_one(&app.pool)
    .await
    .unwrap();
    assert_eq!(exports, 2, "each export is audited");
}

#[tokio::test]
async fn the_csv_export_keeps_the_role_rules() {
    let app = spawn_app().await;
    one_session(&app).await;
    assert_eq!(csv(&app, &app.other_caregiver.token).await.status(), 404);
    assert_eq!(csv(&app, &app.admin.token).await.status(), 403);
    let other = signed_in(&app.base, "other-therapist", &app.other_therapist.password).await;
    let r = other
        .get(app.url(&format!("/patients/{}/sessions.csv", app.a.patient_id)))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
}

#[tokio::test]
async fn the_openapi_document_describes_the_csv_export() {
    let app = spawn_app().await;
    let doc: Value = app
        .get_anonymous("/api/v1/openapi.json")
        .await
        .json()
        .await
        .unwrap();
    let ok = &doc["paths"]["/api/v1/patients/{patient_id}/sessions"]["get"]["responses"]["200"];
    assert!(ok["content"]["text/csv"].is_object(), "{ok}");
    assert!(ok["content"]["application/json"].is_object(), "{ok}");
    assert!(
        ok["description"]
            .as_str()
            .unwrap()
            .contains("one row per activity")
    );
    assert!(doc["paths"]["/api/v1/users/{user_id}/reset-password"]["post"].is_object());
}

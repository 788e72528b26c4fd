//! The goal pages over HTTP (issue 12): the form refuses empty required fields and shows every
//! error at once, beside its field and in a summary, with the typed values kept and the first bad
//! field focused; one-time submission keys; the duplicate and cancel confirmations; versions
//! with who saved them, in the patient's local time.
use reqwest::Client;
use robota_e2e::web::{hidden_csrf, hidden_value, signed_in};
use robota_e2e::{TestApp, spawn_app};
use serde_json::{Value, json};

/// The new-goal form's hidden fields: the CSRF token and the one-time submission key.
async fn new_form(app: &TestApp, client: &Client) -> (String, String) {
    let html = client
        .get(app.url(&format!("/patients/{}/goals/new", app.a.patient_id)))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let key = hidden_value(&html, "submission_key").expect("a submission key");
    (hidden_csrf(&html), key)
}

/// Posts the new-goal form with `fields` (every field of the form; the rest empty).
async fn post_new(
    app: &TestApp,
    client: &Client,
    csrf: &str,
    key: &str,
    fields: &[(&str, &str)],
) -> reqwest::Response {
    let mut form: Vec<(&str, &str)> = vec![
        ("csrf", csrf),
        ("submission_key", key),
        ("advice_text", ""),
        ("sessions_per_day", ""),
        ("priority", ""),
        ("session_length_s", ""),
        ("break_time_s", ""),
        ("start_date", ""),
        ("end_date", ""),
    ];
    for (name, value) in fields {
        form.retain(|(n, _)| n != name);
        form.push((name, value));
    }
    client
        .post(app.url(&format!("/patients/{}/goals/new", app.a.patient_id)))
        .form(&form)
        .send()
        .await
        .unwrap()
}

/// The `<input …>` tag of field `name`.
fn input_tag<'a>(html: &'a str, name: &str) -> &'a str {
    let at = html
        .find(&format!("id=\"f-{name}\""))
        .unwrap_or_else(|| panic!("no field {name}"));
    let start = html[..at].rfind('<').unwrap();
    let end = at + html[at..].find('>').unwrap();
    &html[start..=end]
}

async fn therapist(app: &TestApp) -> Client {
    signed_in(&app.base, "therapist", &app.therapist.password).await
}

#[tokio::test]
async fn empty_required_fields_are_errors_all_shown_at_once() {
    let app = spawn_app().await;
    let client = therapist(&app).await;
    let (csrf, key) = new_form(&app, &client).await;
    let before = app.count("goals").await;
    let r = post_new(
        &app,
        &client,
        &csrf,
        &key,
        &[("advice_set", "wrist_tension")],
    )
    .await;
    assert_eq!(r.status(), 422);
    let html = r.text().await.unwrap();
    for message in [
        "sessions per day is required",
        "priority is required",
        "session length is required",
        "break time is required",
        "start date is required",
    ] {
        // Once beside the field, once in the summary.
        assert_eq!(html.matches(message).count(), 2, "{message}");
    }
    assert!(
        html.contains("5 things to correct"),
        "the summary counts them"
    );
    assert_eq!(
        app.count("goals").await,
        before,
        "no goal with invented values"
    );
    assert!(input_tag(&html, "sessions_per_day").contains("autofocus"));
    assert!(!input_tag(&html, "priority").contains("autofocus"));
}

#[tokio::test]
async fn bad_values_are_all_reported_and_kept_as_typed() {
    let app = spawn_app().await;
    let client = therapist(&app).await;
    let (csrf, key) = new_form(&app, &client).await;
    let before = app.count("goals").await;
    let r = post_new(
        &app,
        &client,
        &csrf,
        &key,
        &[
            ("advice_set", "wrist_tension"),
            ("advice_text", "Loosen the wrists"),
            ("sessions_per_day", "12"),
            ("priority", "high"),
            ("session_length_s", "30"),
            ("break_time_s", "-5"),
            ("start_date", "2026-02-31"),
            ("end_date", "2101-01-01"),
        ],
    )
    .await;
    assert_eq!(r.status(), 422);
    let html = r.text().await.unwrap();
    for message in [
        "sessions per day must be 1-10",
        "enter a whole number",
        "session length must be 60-3600 seconds",
        "break time must be 0 or more seconds",
        "date must be YYYY-MM-DD",
        "end date must be in 2000-2100",
    ] {
        assert_eq!(html.matches(message).count(), 2, "{message}");
    }
    assert!(html.contains("6 things to correct"));
    // Every value stays as typed; one the browser's date or number input would empty is
    // shown in a text input instead.
    for (field, value) in [
        ("sessions_per_day", "12"),
        ("priority", "high"),
        ("session_length_s", "30"),
        ("break_time_s", "-5"),
        ("start_date", "2026-02-31"),
        ("end_date", "2101-01-01"),
    ] {
        let tag = input_tag(&html, field);
        assert!(tag.contains(&format!("value=\"{value}\"")), "{tag}");
    }
    assert!(input_tag(&html, "start_date").contains("type=\"text\""));
    assert!(input_tag(&html, "priority").contains("type=\"text\""));
    assert!(input_tag(&html, "end_date").contains("type=\"date\""));
    assert!(html.contains("Loosen the wrists"));
    assert!(input_tag(&html, "sessions_per_day").contains("autofocus"));
    assert_eq!(
        html.matches(" autofocus").count(),
        1,
        "one field has the focus"
    );
    assert_eq!(app.count("goals").await, before);
}

#[tokio::test]
async fn the_new_goal_form_shows_its_defaults_and_a_submission_key() {
    let app = spawn_app().await;
    let client = therapist(&app).await;
    let html = client
        .get(app.url(&format!("/patients/{}/goals/new", app.a.patient_id)))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(input_tag(&html, "session_length_s").contains("value=\"600\""));
    assert!(input_tag(&html, "break_time_s").contains("value=\"300\""));
    assert!(
        input_tag(&html, "sessions_per_day").contains("value=\"\""),
        "how often is the therapist's to say"
    );
    let a = hidden_value(&html, "submission_key").unwrap();
    let (_, b) = new_form(&app, &client).await;
    assert_ne!(a, b, "each form gets its own key");
}

#[tokio::test]
async fn resubmitting_the_same_form_creates_one_goal_and_shows_it() {
    let app = spawn_app().await;
    let client = therapist(&app).await;
    let (csrf, key) = new_form(&app, &client).await;
    let fields = [
        ("advice_set", "wrist_tension"),
        ("sessions_per_day", "2"),
        ("priority", "1"),
        ("session_length_s", "600"),
        ("break_time_s", "300"),
        ("start_date", "2026-03-01"),
    ];
    let before = app.count("goals").await;
    let first = post_new(&app, &client, &csrf, &key, &fields).await;
    assert_eq!(first.status(), 303);
    let goal_page = first.headers()["location"].to_str().unwrap().to_string();
    let again = post_new(&app, &client, &csrf, &key, &fields).await;
    assert_eq!(again.status(), 303);
    let shown = again.headers()["location"].to_str().unwrap().to_string();
    assert_eq!(shown, format!("{goal_page}?saved=resubmitted"));
    assert_eq!(app.count("goals").await, before + 1);
    let html = client
        .get(app.url(&shown))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(html.contains("had been submitted already"), "{html}");
}

#[tokio::test]
async fn a_second_goal_with_an_active_advice_set_asks_which_goal_has_it() {
    let app = spawn_app().await;
    let client = therapist(&app).await;
    let (csrf, key) = new_form(&app, &client).await;
    let fields = [
        ("advice_set", "pelvic_tilt"),
        ("sessions_per_day", "1"),
        ("priority", "0"),
        ("session_length_s", "600"),
        ("break_time_s", "300"),
        ("start_date", "2026-03-01"),
    ];
    let before = app.count("goals").await;
    let r = post_new(&app, &client, &csrf, &key, &fields).await;
    assert_eq!(r.status(), 422);
    let html = r.text().await.unwrap();
    assert!(html.contains("already uses this advice set"));
    assert!(html.contains(&format!(
        "/patients/{}/goals/{}",
        app.a.patient_id, app.a.goal_id
    )));
    assert!(input_tag(&html, "confirm_duplicate").contains("autofocus"));
    assert_eq!(app.count("goals").await, before);
    let mut confirmed = fields.to_vec();
    confirmed.push(("confirm_duplicate", "yes"));
    let r = post_new(&app, &client, &csrf, &key, &confirmed).await;
    assert_eq!(r.status(), 303);
    assert_eq!(app.count("goals").await, before + 1);
}

#[tokio::test]
async fn saving_the_edit_form_unchanged_makes_no_version() {
    let app = spawn_app().await;
    let client = therapist(&app).await;
    let edit = format!(
        "/patients/{}/goals/{}/edit",
        app.a.patient_id, app.a.goal_id
    );
    let html = client
        .get(app.url(&edit))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let value = |name: &str| {
        let tag = input_tag(&html, name);
        let at = tag.find("value=\"").unwrap() + 7;
        tag[at..].split('"').next().unwrap().to_string()
    };
    let form = [
        ("csrf", hidden_csrf(&html)),
        (
            "submission_key",
            hidden_value(&html, "submission_key").unwrap(),
        ),
        ("advice_text", "Stretch your back".to_string()),
        ("sessions_per_day", value("sessions_per_day")),
        ("priority", value("priority")),
        ("session_length_s", value("session_length_s")),
        ("break_time_s", value("break_time_s")),
        ("start_date", value("start_date")),
        ("end_date", value("end_date")),
    ];
    let r = client
        .post(app.url(&edit))
        .form(&form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    let to = r.headers()["location"].to_str().unwrap().to_string();
    assert!(to.ends_with("?saved=unchanged"), "{to}");
    assert_eq!(app.count("goal_versions").await, 2, "one per fixture goal");
    let page = client
        .get(app.url(&to))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(page.contains("Nothing changed, so no new version was saved."));
}

#[tokio::test]
async fn the_goal_page_shows_who_saved_each_version_in_local_time() {
    let app = spawn_app().await;
    let patient = format!("/api/v1/patients/{}", app.a.patient_id);
    let r = app
        .patch(
            &patient,
            &app.therapist.token,
            &json!({ "timezone": "Asia/Tokyo" }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let goal = format!("{patient}/goals/{}", app.a.goal_id);
    app.patch(&goal, &app.therapist.token, &json!({ "priority": 4 }))
        .await;
    let v2: Value = app
        .get(&format!("{goal}/versions/2"), &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    let saved = time::OffsetDateTime::parse(
        v2["created_at"].as_str().unwrap(),
        &time::format_description::well_known::Rfc3339,
    )
    .unwrap()
    .to_offset(time::macros::offset!(+9));
    let local = format!(
        "{} {} {}, {:02}:{:02} JST",
        saved.day(),
        &saved.month().to_string()[..3],
        saved.year(),
        saved.hour(),
        saved.minute()
    );
    let client = signed_in(&app.base, "caregiver", &app.caregiver.password).await;
    let html = client
        .get(app.url(&format!(
            "/patients/{}/goals/{}",
            app.a.patient_id, app.a.goal_id
        )))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert_eq!(
        html.matches("<td class=\"saved-by\">therapist</td>")
            .count(),
        2
    );
    assert!(
        html.contains(&format!("<td class=\"saved-at\">{local}</td>")),
        "{local} in {html}"
    );
}

#[tokio::test]
async fn mark_cancelled_asks_first_and_cancels_only_when_confirmed() {
    let app = spawn_app().await;
    let client = therapist(&app).await;
    let page = format!("/patients/{}/goals/{}", app.a.patient_id, app.a.goal_id);
    let html = client
        .get(app.url(&page))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let csrf = hidden_csrf(&html);
    let status = app.url(&format!("{page}/status"));
    let r = client
        .post(&status)
        .form(&[("csrf", csrf.as_str()), ("status", "cancelled")])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let confirm = r.text().await.unwrap();
    assert!(confirm.contains("Cancel this goal?"));
    assert!(confirm.contains("name=\"confirm\" value=\"yes\" required"));
    let goal = format!("/api/v1{page}");
    let g: Value = app
        .get(&goal, &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(g["status"], "active", "not cancelled by the first click");
    let r = client
        .post(&status)
        .form(&[
            ("csrf", csrf.as_str()),
            ("status", "cancelled"),
            ("confirm", "yes"),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    let g: Value = app
        .get(&goal, &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(g["status"], "cancelled");
    // Pausing needs no confirmation.
    let r = client
        .post(&status)
        .form(&[("csrf", csrf.as_str()), ("status", "paused")])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
}

#[tokio::test]
async fn reactivating_beside_an_active_goal_with_its_advice_set_asks_first() {
    let app = spawn_app().await;
    let r = app
        .post(
            &format!("/api/v1/patients/{}/goals", app.a.patient_id),
            &app.therapist.token,
            &json!({ "advice_set": "pelvic_tilt", "status": "paused" }),
        )
        .await;
    let paused: Value = r.json().await.unwrap();
    let page = format!(
        "/patients/{}/goals/{}",
        app.a.patient_id,
        paused["id"].as_str().unwrap()
    );
    let client = therapist(&app).await;
    let html = client
        .get(app.url(&page))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let csrf = hidden_csrf(&html);
    let status = app.url(&format!("{page}/status"));
    let r = client
        .post(&status)
        .form(&[("csrf", csrf.as_str()), ("status", "active")])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let confirm = r.text().await.unwrap();
    assert!(confirm.contains("Make a second active goal?"));
    assert!(confirm.contains(&app.a.goal_id));
    let r = client
        .post(&status)
        .form(&[
            ("csrf", csrf.as_str()),
            ("status", "active"),
            ("confirm_duplicate", "yes"),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    let g: Value = app
        .get(&format!("/api/v1{page}"), &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(g["status"], "active");
}

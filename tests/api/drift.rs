//! Drift (issue 16) through the product: a patient whose liked and disliked groups swap (and
//! standing preference flips) after 20 of 40 sessions is flagged with the current model; the
//! flag reads in plain words on the caregiver's report and with its numbers on the therapist's
//! patient page; the robot's plan ranks with the model of the sessions since the change; and a
//! version without a drift check (stored before migration 0017) ranks and reads as before. The
//! API (`/reports/drift`) says what the pages say.
use orirl::drift::DriftCheck;
use orirl::simulator::Traits;
use protocol::Plan;
use robota_e2e::simulate::{changing_logs, wait_for_jobs};
use robota_e2e::web::signed_in;
use robota_e2e::{TestApp, spawn_app_with};

async fn plan(app: &TestApp) -> Plan {
    let r = app.get("/api/v1/robot/plan", &app.a.robot.token).await;
    assert_eq!(r.status(), 200);
    r.json().await.unwrap()
}

async fn page(app: &TestApp, user: &str, password: &str, path: &str) -> String {
    let client = signed_in(&app.base, user, password).await;
    let r = client.get(app.url(path)).send().await.unwrap();
    assert_eq!(r.status(), 200);
    r.text().await.unwrap()
}

/// `GET /reports/drift` of patient A as the holder of `token` reads it.
async fn drift_json(app: &TestApp, token: &str) -> serde_json::Value {
    let path = format!("/api/v1/patients/{}/reports/drift", app.a.patient_id);
    let r = app.get(&path, token).await;
    assert_eq!(r.status(), 200);
    r.json().await.unwrap()
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
}

#[tokio::test]
async fn a_swapped_patient_is_flagged_in_words_and_ranked_by_the_recent_model() {
    // The 40 sessions are stored before any job runs, so that the current model is the one of
    // all 40 whatever the machine's speed: with workers running during the uploads, which
    // histories the jobs saw depended on timing, and a shadow check that kept an earlier model
    // (of some 25 sessions, whose check only finds the change's first signs) made the test
    // fail under CI load.
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    let before = Traits::preset("neck_fan").unwrap();
    let after = Traits {
        liked_groups: before.disliked_groups.clone(),
        disliked_groups: before.liked_groups.clone(),
        standing_preference: -before.standing_preference,
        ..before.clone()
    };
    let logs = changing_logs(
        &before,
        &after,
        20,
        &app.a.goal_id,
        "pelvic_tilt",
        &["back"],
        40,
        5,
    );
    for log in &logs {
        let r = app.upload(&app.a.robot.token, log).await;
        assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    }
    let settings = server::inference::JobSettings::from_config(&server::config::Config::for_db(
        app.db.clone(),
    ));
    server::inference::start(app.pool.clone(), Default::default(), settings, 1)
        .await
        .unwrap();
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");

    // A boolean column reads as an integer through `Any` on both backends (server::db::Flag).
    let (version, significant, json): (i64, server::db::Flag, String) = sqlx::query_as(
        "SELECT d.version, CAST(d.significant AS INTEGER), d.drift_json FROM model_drift d JOIN current_models c \
         ON c.patient_id = d.patient_id AND c.version = d.version WHERE d.patient_id = $1",
    )
    .bind(&app.a.patient_id)
    .fetch_one(&app.pool)
    .await
    .unwrap();
    let check: DriftCheck = serde_json::from_str(&json).unwrap();
    assert!(significant.0 && check.significant, "{}", check.reason);
    let recent = check.recent.as_ref().expect("the recent model");
    let whole: String = sqlx::query_scalar(
        "SELECT result_json FROM model_versions WHERE patient_id = $1 AND version = $2",
    )
    .bind(&app.a.patient_id)
    .bind(version)
    .fetch_one(&app.pool)
    .await
    .unwrap();
    let whole: orirl::inference::InferenceResult = serde_json::from_str(&whole).unwrap();

    // The robot ranks with the recent model.
    let p = plan(&app).await;
    let m = p.model.as_ref().expect("a model in the plan");
    assert_eq!(m.model_version, version);
    assert!(
        close(&m.theta, &recent.theta),
        "the plan's θ is the recent model's"
    );
    assert!(!close(&m.theta, &whole.theta));

    // A caregiver reads what changed in words, without the numbers.
    let report = page(
        &app,
        "caregiver",
        &app.caregiver.password,
        &format!("/patients/{}/report", app.a.patient_id),
    )
    .await;
    assert!(report.contains("Recent change in choices"), "{report}");
    let since = check.since_session.expect("since when");
    assert!(
        (10..=30).contains(&since),
        "change found at session {}",
        since + 1
    );
    let statement = list_item(&report, "are now picked");
    assert!(statement.contains("than before "), "{statement}");
    for jargon in [
        "NLL",
        "nats",
        "θ",
        "standard errors",
        "reward units",
        "Held-out",
    ] {
        assert!(!report.contains(jargon), "caregiver report says {jargon}");
    }
    // The statements name what the swap changed: neck, shoulder (traps), hamstring or standing.
    assert!(
        [
            "Neck exercises",
            "Shoulder exercises",
            "Hamstring exercises",
            "Standing exercises"
        ]
        .iter()
        .any(|s| report.contains(&format!("{s} are now picked"))),
        "{statement}"
    );
    // A therapist sees the same words and the evidence.
    let patient = page(
        &app,
        "therapist",
        &app.therapist.password,
        &format!("/patients/{}", app.a.patient_id),
    )
    .await;
    assert!(patient.contains(&statement), "{statement}");
    assert!(patient.contains("Held-out NLL") && patient.contains("nats per choice"));
    assert!(patient.contains(&format!("Changed from session {}", since + 1)));

    // The API says the same: words for the caregiver, the evidence too for the therapist, and
    // nothing to staff not linked to the patient.
    let path = format!("/api/v1/patients/{}/reports/drift", app.a.patient_id);
    let v = drift_json(&app, &app.caregiver.token).await;
    assert_eq!(v["drift"]["changed"], true, "{v}");
    assert!(v["drift"]["evidence"].is_null(), "{v}");
    assert!(
        v["drift"]["statements"][0]
            .as_str()
            .unwrap()
            .contains("are now picked")
    );
    let v = drift_json(&app, &app.therapist.token).await;
    assert!(
        v["drift"]["evidence"]["test"]
            .as_str()
            .unwrap()
            .contains("nats per choice"),
        "{v}"
    );
    assert_eq!(
        app.get(&path, &app.other_caregiver.token).await.status(),
        404
    );

    // A version without a check (as stored before drift checks) ranks with its own θ and shows
    // no flag.
    sqlx::query("DELETE FROM model_drift")
        .execute(&app.pool)
        .await
        .unwrap();
    // A write behind the service's back: tell the plan cache, as the service's writes do.
    server::cache::generation::patient_changed(app.a.patient_id.parse().unwrap());
    let p = plan(&app).await;
    assert!(close(&p.model.as_ref().unwrap().theta, &whole.theta));
    let report = page(
        &app,
        "caregiver",
        &app.caregiver.password,
        &format!("/patients/{}/report", app.a.patient_id),
    )
    .await;
    assert!(!report.contains("Recent change in choices"));
    let v = drift_json(&app, &app.therapist.token).await;
    assert!(v["drift"].is_null(), "{v}");
}

/// The list item of `html` holding `needle` (the statement as the page shows it).
fn list_item(html: &str, needle: &str) -> String {
    let at = html
        .find(needle)
        .unwrap_or_else(|| panic!("no `{needle}` in {html}"));
    let start = html[..at].rfind("<li>").map_or(at, |i| i + 4);
    let end = at + html[at..].find("</li>").unwrap_or(needle.len());
    html[start..end].to_string()
}

//! How sure the model is and which advice teaches most (issue 16) through the API: every new
//! model version carries an uncertainty per contrast and per advice set; the preference report
//! lists a like or dislike only when its interval leaves out "no preference" and says how sure
//! in words; `GET /patients/{id}/next-advice` suggests the advice set whose next session would
//! teach the model most (therapists only); versions stored before all this still read.
use robota_e2e::simulate::{fixture_logs, simulated_logs, wait_for_jobs};
use robota_e2e::web::signed_in;
use robota_e2e::{TestApp, spawn_app};
use serde_json::{Value, json};

/// Patient A, a back lover: 8 sessions under the fixture's goal (pelvic tilt, targets back) and
/// 12 under a neck goal, and a third goal (wrist tension) never run yet. (Under pelvic tilt
/// alone, liking back and following the advice are the same choices: the model could not tell
/// them apart, and says so — "likes back exercises" stays "not sure yet".)
async fn learned(app: &TestApp) {
    let mut neck = String::new();
    for (set, priority) in [("forward_head_posture", 6), ("wrist_tension", 5)] {
        let r = app
            .post(
                &format!("/api/v1/patients/{}/goals", app.a.patient_id),
                &app.therapist.token,
                &json!({ "advice_set": set, "priority": priority, "start_date": "2026-01-01" }),
            )
            .await;
        assert_eq!(r.status(), 201);
        if set == "forward_head_posture" {
            neck = r.json::<Value>().await.unwrap()["id"]
                .as_str()
                .unwrap()
                .to_string();
        }
    }
    let mut logs = fixture_logs("back_lover", &app.a.goal_id, 8, 21);
    logs.extend(simulated_logs(
        "back_lover",
        &neck,
        "forward_head_posture",
        &["neck"],
        12,
        22,
    ));
    for log in logs {
        let r = app.upload(&app.a.robot.token, &log).await;
        assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    }
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
}

async fn json_of(app: &TestApp, path: &str, token: &str) -> Value {
    let r = app.get(path, token).await;
    assert_eq!(r.status(), 200, "{path}");
    r.json().await.unwrap()
}

#[tokio::test]
async fn a_model_version_carries_its_uncertainty_and_the_report_says_how_sure_it_is() {
    let app = spawn_app().await;
    learned(&app).await;
    let p = &app.a.patient_id;
    let model = json_of(
        &app,
        &format!("/api/v1/patients/{p}/models/current"),
        &app.therapist.token,
    )
    .await;
    let u = &model["result"]["uncertainty"];
    assert_eq!(u["method"], "laplace", "{u}");
    let contrasts = u["contrasts"].as_array().unwrap();
    assert_eq!(contrasts.len(), 15);
    assert!(contrasts.iter().all(|c| c["sd"].as_f64().unwrap() > 0.0));
    // K of the advice set run and of the one not tried yet; the untried one is less certain.
    let k: Vec<(&str, f64)> = u["k"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| (i["key"].as_str().unwrap(), i["sd"].as_f64().unwrap()))
        .collect();
    let sd = |name: &str| k.iter().find(|x| x.0 == name).unwrap().1;
    assert!(
        sd("wrist_tension") > sd("pelvic_tilt").max(sd("forward_head_posture")),
        "{k:?}"
    );

    // What caregivers read: likes with how sure, nothing listed whose interval spans 0.
    let prefs = json_of(
        &app,
        &format!("/api/v1/patients/{p}/reports/preferences"),
        &app.caregiver.token,
    )
    .await;
    let report = &prefs["report"];
    let likes: Vec<String> = report["likes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            format!(
                "{} — {}",
                s["text"].as_str().unwrap(),
                s["certainty"]["words"].as_str().unwrap()
            )
        })
        .collect();
    assert!(
        likes
            .iter()
            .any(|l| l.starts_with("likes back exercises — ") && !l.ends_with("not sure yet")),
        "{likes:?}"
    );
    for s in report["likes"]
        .as_array()
        .unwrap()
        .iter()
        .chain(report["dislikes"].as_array().unwrap())
    {
        let (lo, hi) = (
            s["certainty"]["low"].as_f64().unwrap(),
            s["certainty"]["high"].as_f64().unwrap(),
        );
        assert!(
            lo * hi > 0.0,
            "a listed statement's interval leaves out 0: {s}"
        );
    }
    for s in report["not_sure_yet"].as_array().unwrap() {
        assert_eq!(s["certainty"]["certainty"], "not_sure_yet", "{s}");
    }
    // Motivation says how sure too, and carries k's interval; an untried advice has neither.
    let m = json_of(
        &app,
        &format!("/api/v1/patients/{p}/reports/motivation"),
        &app.caregiver.token,
    )
    .await;
    for g in m["goals"].as_array().unwrap() {
        let summary = g["summary"].as_str().unwrap();
        if g["advice_set"] == "wrist_tension" {
            assert_eq!(summary, "not enough sessions under this advice yet");
            assert!(g["k_interval"].is_null());
        } else {
            assert!(
                summary.ends_with(" — fairly sure") || summary.ends_with(" — not sure yet"),
                "{g}"
            );
            let (lo, hi) = (
                g["k_interval"][0].as_f64().unwrap(),
                g["k_interval"][1].as_f64().unwrap(),
            );
            assert!(lo < hi, "{g}");
        }
    }
}

/// Every version with an uncertainty keeps the posterior mode its intervals are centred on (the
/// next version's search for its own mode starts there): each k interval's centre is the kept
/// α·K over the version's α.
#[tokio::test]
async fn each_version_keeps_the_posterior_mode_its_intervals_are_centred_on() {
    let app = spawn_app().await;
    learned(&app).await;
    // One session more: a nightly version, whose search starts at the first one's mode.
    for log in fixture_logs("back_lover", &app.a.goal_id, 1, 77) {
        let r = app.upload(&app.a.robot.token, &log).await;
        assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    }
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
    let rows: Vec<(i64, String, Option<String>)> = sqlx::query_as(
        "SELECT version, result_json, posterior_mode_json FROM model_versions \
         WHERE patient_id = $1 ORDER BY version",
    )
    .bind(&app.a.patient_id)
    .fetch_all(&app.pool)
    .await
    .unwrap();
    assert!(rows.len() >= 2, "{} versions", rows.len());
    for (version, result, mode) in rows {
        let result: Value = serde_json::from_str(&result).unwrap();
        let mode: Value = serde_json::from_str(&mode.expect("a kept mode")).unwrap();
        assert_eq!(mode["alpha_theta"].as_array().unwrap().len(), 54);
        let alpha = result["alpha"].as_f64().unwrap();
        let k = result["uncertainty"]["k"].as_array().unwrap();
        assert!(!k.is_empty());
        for i in k {
            let key = i["key"].as_str().unwrap();
            let kept = mode["alpha_k"][key].as_f64().unwrap() / alpha;
            let centre = i["centre"].as_f64().unwrap();
            assert!(
                (kept - centre).abs() <= 1e-9 * (1.0 + centre.abs()),
                "version {version} {key}: kept {kept} vs centre {centre}"
            );
        }
    }
}

#[tokio::test]
async fn the_advice_set_never_tried_is_suggested_to_therapists_only() {
    let app = spawn_app().await;
    learned(&app).await;
    let path = format!("/api/v1/patients/{}/next-advice", app.a.patient_id);
    let next = json_of(&app, &path, &app.therapist.token).await;
    assert_eq!(next["suggestion"]["advice_set"], "wrist_tension", "{next}");
    let words = next["words"].as_str().unwrap();
    assert!(words.starts_with("Schedule “"), "{words}");
    assert!(
        words.contains(next["suggestion"]["title"].as_str().unwrap()),
        "{words}"
    );
    let advice = next["advice"].as_array().unwrap();
    assert_eq!(advice.len(), 3);
    assert!(advice[0]["sd_shrink"].as_f64().unwrap() >= advice[1]["sd_shrink"].as_f64().unwrap());
    assert!(advice.iter().all(|a| a["schedulable"] == true));
    // Caregivers read the care report instead; another patient's therapist sees nothing.
    assert_eq!(app.get(&path, &app.caregiver.token).await.status(), 403);
    assert_eq!(
        app.get(&path, &app.other_therapist.token).await.status(),
        404
    );
    // It is in the API's description.
    let spec = json_of(&app, "/api/v1/openapi.json", &app.therapist.token).await;
    assert!(spec["paths"]["/api/v1/patients/{patient_id}/next-advice"]["get"].is_object());
}

#[tokio::test]
async fn a_version_stored_before_the_uncertainty_still_reads() {
    let app = spawn_app().await;
    learned(&app).await;
    // As stored before issue 16: no uncertainty or next-session figures in the result.
    // Edited in Rust, not with SQLite's json_remove, so it runs on PostgreSQL too.
    let rows: Vec<(String, i64, String)> =
        sqlx::query_as("SELECT patient_id, version, result_json FROM model_versions")
            .fetch_all(&app.pool)
            .await
            .unwrap();
    for (patient, version, json) in rows {
        let mut result: serde_json::Value = serde_json::from_str(&json).unwrap();
        let object = result.as_object_mut().unwrap();
        object.remove("uncertainty");
        object.remove("next_session");
        sqlx::query(
            "UPDATE model_versions SET result_json = $1 WHERE patient_id = $2 AND version = $3",
        )
        .bind(result.to_string())
        .bind(patient)
        .bind(version)
        .execute(&app.pool)
        .await
        .unwrap();
    }
    let p = &app.a.patient_id;
    let model = json_of(
        &app,
        &format!("/api/v1/patients/{p}/models/current"),
        &app.therapist.token,
    )
    .await;
    assert!(model["result"]["uncertainty"].is_null());
    let prefs = json_of(
        &app,
        &format!("/api/v1/patients/{p}/reports/preferences"),
        &app.caregiver.token,
    )
    .await;
    assert!(
        !prefs["report"]["likes"].as_array().unwrap().is_empty(),
        "{prefs}"
    );
    assert!(prefs["report"]["likes"][0]["certainty"].is_null());
    let next = json_of(
        &app,
        &format!("/api/v1/patients/{p}/next-advice"),
        &app.therapist.token,
    )
    .await;
    assert!(next["suggestion"].is_null());
    assert!(
        next["words"]
            .as_str()
            .unwrap()
            .starts_with("No suggestion yet")
    );
    // The pages read it too.
    let therapist = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let page = page(&therapist, &app, &format!("/patients/{p}")).await;
    assert!(page.contains("No suggestion yet"), "{page}");
    let report = page_report(&app, "caregiver", &app.caregiver.password).await;
    assert!(report.contains("likes back exercises"));
    assert!(!report.contains("fairly sure") && !report.contains("not sure yet"));
}

async fn page(client: &reqwest::Client, app: &TestApp, path: &str) -> String {
    let r = client
        .get(format!("{}{path}", app.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200, "{path}");
    r.text().await.unwrap()
}

async fn page_report(app: &TestApp, user: &str, password: &str) -> String {
    let client = signed_in(&app.base, user, password).await;
    page(
        &client,
        app,
        &format!("/patients/{}/report", app.a.patient_id),
    )
    .await
}

/// The text of the element with `id` (up to its tag's first closing tag; tags stripped, spaces
/// collapsed).
fn text_of(html: &str, id: &str) -> String {
    let key = format!("id=\"{id}\"");
    let at = html
        .find(&key)
        .unwrap_or_else(|| panic!("#{id} in the page"));
    let open = html[..at].rfind('<').unwrap();
    let tag: String = html[open + 1..]
        .chars()
        .take_while(|c| c.is_alphanumeric())
        .collect();
    let rest = &html[at..];
    let body = &rest[rest.find('>').unwrap() + 1..rest.find(&format!("</{tag}>")).unwrap()];
    let mut text = String::new();
    let mut in_tag = false;
    for c in body.chars() {
        match c {
            '<' => in_tag = true,
            '>' => {
                in_tag = false;
                text.push(' ');
            }
            c if !in_tag => text.push(c),
            _ => {}
        }
    }
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[tokio::test]
async fn the_pages_show_the_suggestion_to_therapists_and_how_sure_in_words_to_caregivers() {
    let app = spawn_app().await;
    learned(&app).await;
    let p = &app.a.patient_id;
    let therapist = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let html = page(&therapist, &app, &format!("/patients/{p}")).await;
    let words = text_of(&html, "next-advice-words");
    println!("patient page (therapist): {words}");
    assert!(
        words.starts_with("Schedule “Wrist tension”") || words.starts_with("Schedule “"),
        "{words}"
    );
    assert!(words.contains('%'), "{words}");
    assert!(html.contains("id=\"chart-next-advice\""));
    let caregiver = signed_in(&app.base, "caregiver", &app.caregiver.password).await;
    let html = page(&caregiver, &app, &format!("/patients/{p}")).await;
    assert!(
        !html.contains("next-advice"),
        "caregivers read the care report instead"
    );

    let report = page_report(&app, "caregiver", &app.caregiver.password).await;
    let likes = text_of(&report, "likes-list");
    println!("care report likes (caregiver): {likes}");
    assert!(
        likes.contains("likes back exercises — sure")
            || likes.contains("likes back exercises — fairly sure"),
        "{likes}"
    );
    assert!(
        !report.contains("% interval"),
        "caregivers get words, not numbers"
    );
    let report = page_report(&app, "therapist", &app.therapist.password).await;
    assert!(
        report.contains("90 % interval: about "),
        "therapists get the numbers"
    );
}

//! Reports API: preferences in words, motivation per goal, capability per group, model quality.
use robota_e2e::spawn_app;
use serde_json::Value;

use crate::harness::{simulated_logs, upload_all, wait_for_jobs};

#[tokio::test]
async fn reports_describe_a_back_lover_and_are_only_for_linked_staff() {
    let app = spawn_app().await;
    let base = format!("/api/v1/patients/{}/reports", app.a.patient_id);
    // Before any model: an honest empty report.
    let empty: Value = app
        .get(&format!("{base}/preferences"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert!(empty["model_version"].is_null());

    upload_all(
        &app,
        &app.a.robot.token,
        &simulated_logs("back_lover", &app.a.goal_id, 40, 11),
    )
    .await;
    wait_for_jobs(&app.pool, &app.a.patient_id).await;

    let prefs: Value = app
        .get(&format!("{base}/preferences"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    let likes: Vec<&str> = prefs["report"]["likes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["key"].as_str().unwrap())
        .collect();
    let dislikes: Vec<&str> = prefs["report"]["dislikes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["key"].as_str().unwrap())
        .collect();
    assert!(
        likes.contains(&"group.back") || likes.contains(&"standing"),
        "likes {likes:?}"
    );
    // Forty sessions under one advice set leave the wrists' dislike near its interval's edge:
    // it is a dislike or, honestly, "not sure yet", but always read as one leaning that way.
    let unsure: Vec<(&str, &str)> = prefs["report"]["not_sure_yet"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["key"].as_str().unwrap(), s["text"].as_str().unwrap()))
        .collect();
    assert!(
        dislikes.contains(&"group.wrists")
            || unsure.contains(&("group.wrists", "dislikes wrist exercises")),
        "dislikes {dislikes:?}, not sure yet {unsure:?}"
    );
    assert!(!likes.contains(&"group.wrists"));

    let motivation: Value = app
        .get(&format!("{base}/motivation"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(motivation["goals"][0]["goal_id"], app.a.goal_id.as_str());
    assert!(motivation["goals"][0]["k"].is_number(), "{motivation}");

    let cap: Value = app
        .get(&format!("{base}/capability"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(cap["sessions"], 40);
    let groups = cap["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 8);
    let count = |g: &str| {
        groups.iter().find(|x| x["group"] == g).unwrap()["activities"]
            .as_i64()
            .unwrap()
    };
    assert!(
        count("back") > count("wrists"),
        "back {} wrists {}",
        count("back"),
        count("wrists")
    );

    // The model's quality is the therapist's: a caregiver reads the care reports above.
    let refused = app
        .get(&format!("{base}/quality"), &app.caregiver.token)
        .await;
    assert_eq!(refused.status(), 403);
    let quality: Value = app
        .get(&format!("{base}/quality"), &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert!(!quality["prediction"].as_array().unwrap().is_empty());
    assert!(!quality["theta_convergence"].as_array().unwrap().is_empty());
    assert!(
        quality["nll_by_task"]["pelvic_tilt"]
            .as_array()
            .is_some_and(|a| !a.is_empty()),
        "{}",
        quality["nll_by_task"]
    );

    for r in ["preferences", "motivation", "capability", "quality"] {
        let other = app
            .get(&format!("{base}/{r}"), &app.other_caregiver.token)
            .await;
        assert_eq!(other.status(), 404, "{r} of an unlinked patient");
    }
    let audited: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM audit_log WHERE entity = 'report' AND patient_id = $1",
    )
    .bind(&app.a.patient_id)
    .fetch_one(&app.pool)
    .await
    .unwrap();
    assert!(audited >= 5, "every report read is audited ({audited})");
}

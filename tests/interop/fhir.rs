//! The clinical record as a FHIR R4 Bundle: demo-like data (simulated sessions uploaded by the
//! robot, an inference job run on them), exported, validated resource by resource with
//! `fhir.resources` (R4B models), and a session's numbers read back against the upload.
use std::time::Duration;

use robota_e2e::simulate::fixture_logs as simulated_logs;
use robota_e2e::{TestApp, assert_error, spawn_app};
use serde_json::Value;
use server::domain::GoalStatus;

use super::{demo_like_patient, python};

/// Waits until the patient's jobs are done and a model is stored.
async fn wait_for_model(app: &TestApp, patient_id: &str) {
    for _ in 0..1200 {
        let (models, open): (i64, i64) = sqlx::query_as(
            "SELECT (SELECT COUNT(*) FROM model_versions WHERE patient_id = $1), \
             (SELECT COUNT(*) FROM inference_jobs WHERE patient_id = $1 AND state IN ('queued', 'running'))",
        )
        .bind(patient_id)
        .fetch_one(&app.pool)
        .await
        .unwrap();
        if models > 0 && open == 0 {
            return;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("no model within 120 s");
}

/// The Bundle's entries whose resource has this type.
fn resources<'a>(bundle: &'a Value, kind: &str) -> Vec<&'a Value> {
    bundle["entry"]
        .as_array()
        .expect("entries")
        .iter()
        .map(|e| &e["resource"])
        .filter(|r| r["resourceType"] == kind)
        .collect()
}

fn code(concept: &Value, system_suffix: &str) -> Option<String> {
    concept["coding"].as_array()?.iter().find_map(|c| {
        c["system"]
            .as_str()?
            .ends_with(system_suffix)
            .then(|| c["code"].as_str().unwrap_or_default().to_string())
    })
}

#[tokio::test]
async fn the_fhir_export_validates_as_r4_and_round_trips_a_sessions_numbers() {
    let app = spawn_app().await;
    let python = python::venv("fhir", "fhir.resources==8.3.0");
    let (patient_id, goals, token) = demo_like_patient(
        &app,
        "Anna de Vries",
        &[
            ("pelvic_tilt", GoalStatus::Active),
            ("wrist_tension", GoalStatus::Paused),
        ],
    )
    .await;
    let logs = simulated_logs("back_lover", &goals[0], 10, 17);
    for log in &logs {
        let r = app.post("/api/v1/robot/sessions", &token, log).await;
        assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    }
    wait_for_model(&app, &patient_id).await;
    // An edit makes version 2 of the paused goal: the version in force is exported.
    let edit = app
        .patch(
            &format!("/api/v1/patients/{patient_id}/goals/{}", goals[1]),
            &app.therapist.token,
            &serde_json::json!({ "advice_text": "Stretch your wrists after typing." }),
        )
        .await;
    assert_eq!(edit.status(), 200, "{}", edit.text().await.unwrap());

    let r = app
        .get(
            &format!("/api/v1/patients/{patient_id}/fhir"),
            &app.therapist.token,
        )
        .await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "application/fhir+json");
    let bundle: Value = r.json().await.expect("bundle json");
    assert_eq!(bundle["resourceType"], "Bundle");
    assert_eq!(bundle["type"], "collection");

    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bundle.json");
    std::fs::write(&path, bundle.to_string()).expect("write bundle");
    let summary = python::script(&python, "validate_fhir.py", &[&path]);
    let counts = &summary["resources"];
    assert_eq!(counts["Patient"], 1, "{summary}");
    assert_eq!(counts["Goal"], 2, "{summary}");
    assert_eq!(counts["CarePlan"], 1, "{summary}");
    // One per session and one for the model.
    assert_eq!(counts["Observation"], logs.len() + 1, "{summary}");
    eprintln!("FHIR bundle: {summary}");

    // Goals: lifecycle status and the session-length target in minutes.
    let goal_resources = resources(&bundle, "Goal");
    let status_of = |set: &str| {
        goal_resources
            .iter()
            .find(|g| code(&g["description"], "/advice-set").as_deref() == Some(set))
            .map(|g| g["lifecycleStatus"].clone())
    };
    assert_eq!(status_of("pelvic_tilt"), Some("active".into()));
    assert_eq!(status_of("wrist_tension"), Some("on-hold".into()));
    let wrists = goal_resources
        .iter()
        .find(|g| g["id"] == goals[1].as_str())
        .expect("the edited goal");
    assert_eq!(wrists["meta"]["versionId"], "2");
    assert_eq!(
        wrists["description"]["text"],
        "Stretch your wrists after typing."
    );
    let target = &goal_resources[0]["target"][0];
    assert_eq!(
        code(&target["measure"], "loinc.org"),
        Some("55411-3".into())
    );
    assert_eq!(target["detailQuantity"]["value"], 10.0);
    assert_eq!(target["detailQuantity"]["code"], "min");

    // The care plan's activity for the active goal names every session as an outcome.
    let plan = &resources(&bundle, "CarePlan")[0];
    let outcomes: usize = plan["activity"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["outcomeReference"].as_array().map_or(0, Vec::len))
        .sum();
    assert_eq!(outcomes, logs.len());

    // Round trip: each uploaded session's minutes, activities and end reason.
    let observations = resources(&bundle, "Observation");
    for log in &logs {
        let id = log["session_id"].as_str().unwrap();
        let obs = observations
            .iter()
            .find(|o| o["identifier"][0]["value"] == id)
            .unwrap_or_else(|| panic!("no observation of session {id}"));
        let uploaded: Vec<(String, f64)> = log["activities"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| {
                (
                    a["option"].as_str().unwrap().to_string(),
                    a["duration_s"].as_f64().unwrap(),
                )
            })
            .collect();
        let total: f64 = uploaded.iter().map(|(_, s)| s).sum();
        let minutes = obs["valueQuantity"]["value"].as_f64().unwrap();
        assert!(
            (minutes * 60.0 - total).abs() < 1e-6,
            "{minutes} min vs {total} s"
        );
        assert_eq!(obs["valueQuantity"]["system"], "http://unitsofmeasure.org");
        let components = obs["component"].as_array().unwrap();
        let exported: Vec<(String, f64)> = components
            .iter()
            .filter_map(|c| {
                Some((
                    code(&c["code"], "/activity")?,
                    c["valueQuantity"]["value"].as_f64()? * 60.0,
                ))
            })
            .collect();
        assert_eq!(exported.len(), uploaded.len());
        for ((o1, s1), (o2, s2)) in exported.iter().zip(&uploaded) {
            assert_eq!(o1, o2);
            assert!((s1 - s2).abs() < 1e-6, "{o1}: {s1} vs {s2}");
        }
        let reason = components
            .iter()
            .find_map(|c| code(&c["valueCodeableConcept"], "/end-reason"))
            .expect("end reason");
        assert_eq!(reason, log["end_reason"].as_str().unwrap());
    }

    // The model: every preference contrast and K of the advice set the sessions ran under.
    let model = observations
        .iter()
        .find(|o| code(&o["code"], "/robota").as_deref() == Some("preference-model"))
        .expect("model observation");
    let codes: Vec<String> = model["component"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|c| code(&c["code"], "/robota"))
        .collect();
    assert_eq!(
        codes.iter().filter(|c| c.starts_with("contrast.")).count(),
        15
    );
    assert!(
        codes.contains(&"contrast.group.back".to_string()),
        "{codes:?}"
    );
    assert!(codes.contains(&"motivation-k".to_string()), "{codes:?}");
    let current: Value = app
        .get(
            &format!("/api/v1/patients/{patient_id}/models/current"),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(
        model["derivedFrom"].as_array().unwrap().len(),
        current["session_ids"].as_array().unwrap().len()
    );
    let k = model["component"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| code(&c["code"], "/robota").as_deref() == Some("motivation-k"))
        .unwrap();
    assert_eq!(
        k["valueQuantity"]["value"].as_f64(),
        current["result"]["k"]["pelvic_tilt"].as_f64()
    );
}

#[tokio::test]
async fn only_the_patients_therapist_exports_the_record() {
    let app = spawn_app().await;
    let path = format!("/api/v1/patients/{}/fhir", app.a.patient_id);
    assert_error(app.get(&path, &app.caregiver.token).await, 403, None).await;
    assert_error(app.get(&path, &app.admin.token).await, 403, None).await;
    assert_error(app.get(&path, &app.other_therapist.token).await, 404, None).await;
    assert_eq!(app.get_anonymous(&path).await.status(), 401);
    let exports = || async {
        sqlx::query_scalar::<_, i64>(
            "SELECT COUNT(*) FROM audit_log WHERE action = 'export' AND entity_id = 'fhir_r4'",
        )
        .fetch_one(&app.pool)
        .await
        .unwrap()
    };
    assert_eq!(exports().await, 0, "refused exports leave no export row");
    assert_eq!(app.get(&path, &app.therapist.token).await.status(), 200);
    assert_eq!(exports().await, 1, "the export is audited");
}

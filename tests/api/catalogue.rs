//! The activity catalogue and advice sets.
use robota_e2e::{assert_error, spawn_app};
use serde_json::{Value, json};

#[tokio::test]
async fn the_prehab_rsi_catalogue_has_sixteen_options() {
    let app = spawn_app().await;
    let names: Vec<String> = app
        .get("/api/v1/catalogues", &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(names, vec!["prehab-rsi"]);
    let options: Vec<protocol::CatalogueEntry> = app
        .get(
            "/api/v1/catalogues/prehab-rsi/options",
            &app.caregiver.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(options.len(), 16);
    assert_eq!(options[0].id, "neck.standing");
    assert!(
        options
            .iter()
            .all(|o| !o.instructions.is_empty() && !o.title.is_empty())
    );
    assert!(
        options
            .iter()
            .all(|o| o.id == format!("{}.{}", o.group, o.variant))
    );
    assert_eq!(
        app.get("/api/v1/catalogues/nope/options", &app.caregiver.token)
            .await
            .status(),
        404
    );
}

#[tokio::test]
async fn admins_add_options_that_name_group_and_variant() {
    let app = spawn_app().await;
    let option = json!({
        "id": "shoulders.standing", "group": "shoulders", "variant": "standing",
        "title": "Shoulder rolls", "instructions": "Roll your shoulders back slowly."
    });
    let r = app
        .post(
            "/api/v1/catalogues/prehab-rsi/options",
            &app.therapist.token,
            &option,
        )
        .await;
    assert_eq!(r.status(), 403);
    let r = app
        .post(
            "/api/v1/catalogues/prehab-rsi/options",
            &app.admin.token,
            &option,
        )
        .await;
    assert_eq!(r.status(), 201);
    let r = app
        .post(
            "/api/v1/catalogues/prehab-rsi/options",
            &app.admin.token,
            &option,
        )
        .await;
    assert_eq!(r.status(), 409);
    let bad = json!({ "id": "shoulders.sitting", "group": "shoulders", "variant": "sitting", "title": "x", "instructions": "y" });
    let r = app
        .post(
            "/api/v1/catalogues/prehab-rsi/options",
            &app.admin.token,
            &bad,
        )
        .await;
    assert_error(r, 422, "id").await;
    let mismatch = json!({ "id": "hips.standing", "group": "back", "variant": "standing", "title": "x", "instructions": "y" });
    let r = app
        .post(
            "/api/v1/catalogues/prehab-rsi/options",
            &app.admin.token,
            &mismatch,
        )
        .await;
    assert_error(r, 422, "group").await;
    let options: Vec<Value> = app
        .get("/api/v1/catalogues/prehab-rsi/options", &app.admin.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(options.len(), 17);
}

#[tokio::test]
async fn the_six_advice_sets_target_the_groups_of_the_spec() {
    let app = spawn_app().await;
    let sets: Vec<Value> = app
        .get("/api/v1/advice-sets", &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    let pairs: Vec<(String, Vec<String>)> = sets
        .iter()
        .map(|s| {
            (
                s["key"].as_str().unwrap().to_string(),
                s["target_groups"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|g| g.as_str().unwrap().to_string())
                    .collect(),
            )
        })
        .collect();
    let expect = |k: &str, gs: &[&str]| {
        (
            k.to_string(),
            gs.iter().map(|g| g.to_string()).collect::<Vec<_>>(),
        )
    };
    for e in [
        expect("forward_head_posture", &["neck"]),
        expect("kyphotic_posture", &["pecs", "traps"]),
        expect("wrist_tension", &["wrists"]),
        expect("pelvic_tilt", &["back"]),
        expect("hip_knee_flexion", &["hamstrings", "hips"]),
        expect("limited_hallux_dorsiflexion", &["toes"]),
    ] {
        assert!(pairs.contains(&e), "{e:?} missing from {pairs:?}");
    }
    assert_eq!(pairs.len(), 6);
    let one: Value = app
        .get("/api/v1/advice-sets/pelvic_tilt", &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(one["catalogue"], "prehab-rsi");
}

#[tokio::test]
async fn therapists_add_advice_sets_over_existing_groups() {
    let app = spawn_app().await;
    let set = json!({ "key": "desk_worker", "title": "Desk worker", "advice_text": "Move every hour.", "target_groups": ["wrists", "neck"] });
    assert_eq!(
        app.post("/api/v1/advice-sets", &app.caregiver.token, &set)
            .await
            .status(),
        403
    );
    assert_eq!(
        app.post("/api/v1/advice-sets", &app.admin.token, &set)
            .await
            .status(),
        403
    );
    let r = app
        .post("/api/v1/advice-sets", &app.therapist.token, &set)
        .await;
    assert_eq!(r.status(), 201);
    assert_eq!(
        r.json::<Value>().await.unwrap()["target_groups"],
        json!(["neck", "wrists"])
    );
    assert_eq!(
        app.post("/api/v1/advice-sets", &app.therapist.token, &set)
            .await
            .status(),
        409
    );
    let bad = json!({ "key": "odd", "title": "Odd", "advice_text": "x", "target_groups": ["neck", "elbows"] });
    let r = app
        .post("/api/v1/advice-sets", &app.therapist.token, &bad)
        .await;
    assert_error(r, 422, "target_groups[1]").await;
}

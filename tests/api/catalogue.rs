//! The activity catalogue and advice sets.
use robota_e2e::{assert_error, session_log, spawn_app};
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

const OPTIONS: &str = "/api/v1/catalogues/prehab-rsi/options";

fn wall_slide() -> Value {
    json!({
        "id": "back.standing.wall", "group": "back", "variant": "standing",
        "title": "Wall slide", "instructions": "Slide slowly down a wall and back up."
    })
}

#[tokio::test]
async fn admins_add_options_within_the_engines_groups_and_variants() {
    let app = spawn_app().await;
    let r = app.post(OPTIONS, &app.therapist.token, &wall_slide()).await;
    assert_eq!(r.status(), 403);
    let r = app.post(OPTIONS, &app.admin.token, &wall_slide()).await;
    assert_eq!(r.status(), 201);
    let r = app.post(OPTIONS, &app.admin.token, &wall_slide()).await;
    assert_error(r, 409, "id").await;
    let options: Vec<Value> = app
        .get(OPTIONS, &app.admin.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(options.len(), 17);
    assert_eq!(options[16]["id"], "back.standing.wall");
    assert_eq!(options[16]["retired_at"], Value::Null);
}

#[tokio::test]
async fn an_option_of_a_group_or_variant_the_engine_does_not_define_is_refused_by_field() {
    let app = spawn_app().await;
    let option = |id: &str, group: &str, variant: &str| json!({ "id": id, "group": group, "variant": variant, "title": "x", "instructions": "y" });
    for (body, field) in [
        // Once answered 201, then every plan, ranking and job of the clinic failed.
        (option("elbows.standing", "elbows", "standing"), "group"),
        (
            option("shoulders.standing.roll", "shoulders", "standing"),
            "group",
        ),
        (option("back.sitting", "back", "sitting"), "variant"),
        (option("back.standing.x", "back", "kneeling"), "variant"),
        (option("hips.standing.x", "back", "standing"), "group"),
        (option("back.non_standing.x", "back", "standing"), "variant"),
        (option("back.standing.Wall Slide", "back", "standing"), "id"),
        (option("wall", "back", "standing"), "id"),
    ] {
        let r = app.post(OPTIONS, &app.admin.token, &body).await;
        assert_error(r, 422, field).await;
    }
    let options: Vec<Value> = app
        .get(OPTIONS, &app.admin.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(options.len(), 16);
    let plan = app.get("/api/v1/robot/plan", &app.a.robot.token).await;
    assert_eq!(plan.status(), 200);
}

#[tokio::test]
async fn a_retired_option_is_kept_for_old_logs_but_no_longer_offered() {
    let app = spawn_app().await;
    assert_eq!(
        app.post(OPTIONS, &app.admin.token, &wall_slide())
            .await
            .status(),
        201
    );
    let plan: protocol::Plan = app
        .get("/api/v1/robot/plan", &app.a.robot.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(plan.catalogue.len(), 17);
    assert_eq!(plan.ranking.len(), 17);
    let wall = plan.catalogue.iter().find(|o| o.id == "back.standing.wall");
    assert_eq!(wall.map(|o| o.title.as_str()), Some("Wall slide"));
    // Ranked as its group and variant: the fixture goal advises back, so it is near the top.
    let at = |p: &protocol::Plan, id: &str| p.ranking.iter().position(|r| r.option == id);
    assert!(
        at(&plan, "back.standing.wall").unwrap() < 4,
        "{:?}",
        plan.ranking
    );

    let retire = "/api/v1/catalogues/prehab-rsi/options/back.standing.wall/retire";
    let r = app.post(retire, &app.therapist.token, &json!({})).await;
    assert_eq!(r.status(), 403);
    let r = app.post(retire, &app.admin.token, &json!({})).await;
    assert_eq!(r.status(), 200);
    let retired: Value = r.json().await.unwrap();
    assert!(retired["retired_at"].is_string(), "{retired}");
    // Again: nothing changes.
    let again: Value = app
        .post(retire, &app.admin.token, &json!({}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(again["retired_at"], retired["retired_at"]);
    let r = app
        .post(
            "/api/v1/catalogues/prehab-rsi/options/nope.standing/retire",
            &app.admin.token,
            &json!({}),
        )
        .await;
    assert_eq!(r.status(), 404);

    let plan: protocol::Plan = app
        .get("/api/v1/robot/plan", &app.a.robot.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(plan.catalogue.len(), 16);
    assert_eq!(at(&plan, "back.standing.wall"), None);
    assert_eq!(plan.ranking.len(), 16);
    // Still listed for staff, and a log naming it (an old robot plan) is still accepted.
    let options: Vec<Value> = app
        .get(OPTIONS, &app.admin.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(options.len(), 17);
    let mut log = session_log(&app.a.goal_id);
    log["activities"][0]["option"] = json!("back.standing.wall");
    assert_eq!(app.upload(&app.a.robot.token, &log).await.status(), 201);
    // A ranking for a state that holds it answers, without offering it.
    let r = app
        .post(
            "/api/v1/robot/rank",
            &app.a.robot.token,
            &json!({ "state": { "activities": [{ "option": "back.standing.wall", "duration_s": 60.0 }] } }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let ranked: protocol::RankResponse = r.json().await.unwrap();
    assert_eq!(ranked.ranking.len(), 16);
}

#[tokio::test]
async fn even_a_built_in_option_may_be_retired_and_every_plan_still_answers() {
    let app = spawn_app().await;
    let retire = |id: &str| format!("/api/v1/catalogues/prehab-rsi/options/{id}/retire");
    for id in ["back.standing", "back.non_standing", "neck.standing"] {
        let r = app.post(&retire(id), &app.admin.token, &json!({})).await;
        assert_eq!(r.status(), 200, "{id}");
    }
    let plan: protocol::Plan = app
        .get("/api/v1/robot/plan", &app.a.robot.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(plan.catalogue.len(), 13);
    assert_eq!(plan.ranking.len(), 13);
    assert!(plan.ranking.iter().all(|r| !r.option.starts_with("back.")));
    let page = app
        .get(
            &format!("/api/v1/patients/{}/plan", app.a.patient_id),
            &app.therapist.token,
        )
        .await;
    assert_eq!(page.status(), 200);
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

#[tokio::test]
async fn upgrading_retires_an_option_of_an_unknown_group_stored_before_the_fix() {
    // A database as the server left it before migration 0013, holding the option that broke
    // every plan and job.
    let dir = tempfile::tempdir().unwrap();
    let (db, pool) = robota_e2e::database_before(dir.path(), "0013").await;
    sqlx::query(
        "INSERT INTO catalogue_options (catalogue, id, body_group, variant, title, instructions, \
         builtin, created_at) VALUES ('prehab-rsi', 'elbows.standing', 'elbows', 'standing', \
         'Elbow circles', 'Circle your elbows.', FALSE, '2026-06-01T00:00:00.000000000Z')",
    )
    .execute(&pool)
    .await
    .unwrap();
    let pool = robota_e2e::upgraded(&db, pool).await;
    let mut conn = pool.acquire().await.unwrap();
    let offered = server::db::catalogue::list_offered(&mut conn, "prehab-rsi")
        .await
        .unwrap();
    assert_eq!(offered.len(), 16);
    assert!(offered.iter().all(|o| o.id != "elbows.standing"));
    let stored = server::db::catalogue::list_stored(&mut conn, "prehab-rsi")
        .await
        .unwrap();
    let elbows = stored.iter().find(|o| o.entry.id == "elbows.standing");
    assert!(elbows.unwrap().retired_at.is_some(), "kept, but retired");
    // The engine's catalogue leaves it out instead of failing.
    let entries: Vec<_> = stored.into_iter().map(|o| o.entry).collect();
    let engine = server::service::catalogue::engine_catalogue(&entries).unwrap();
    assert_eq!(engine.len(), 16);
}

/// Catalogue changes serve every patient of the clinic: each is in the audit log with who made
/// it, once (retiring a retired option again changes nothing and records nothing).
#[tokio::test]
async fn catalogue_and_advice_set_changes_are_audited() {
    let app = spawn_app().await;
    let r = app.post(OPTIONS, &app.admin.token, &wall_slide()).await;
    assert_eq!(r.status(), 201);
    let retire = "/api/v1/catalogues/prehab-rsi/options/back.standing.wall/retire";
    for _ in 0..2 {
        let r = app.post(retire, &app.admin.token, &json!({})).await;
        assert_eq!(r.status(), 200);
    }
    let set = json!({
        "key": "wall_work", "title": "Wall work", "advice_text": "Use the wall today.",
        "target_groups": ["back"]
    });
    let r = app
        .post("/api/v1/advice-sets", &app.therapist.token, &set)
        .await;
    assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    let log: Value = app
        .get("/api/v1/audit?limit=500", &app.admin.token)
        .await
        .json()
        .await
        .unwrap();
    let rows = |action: &str, entity: &str| -> Vec<Value> {
        log.as_array()
            .unwrap()
            .iter()
            .filter(|e| e["action"] == action && e["entity"] == entity)
            .cloned()
            .collect()
    };
    let created = rows("create", "catalogue_option");
    assert_eq!(created.len(), 1, "{log}");
    assert_eq!(created[0]["entity_id"], "prehab-rsi/back.standing.wall");
    assert_eq!(created[0]["actor_id"], app.admin.user_id.as_str());
    assert_eq!(rows("retire", "catalogue_option").len(), 1, "{log}");
    let sets = rows("create", "advice_set");
    assert_eq!(sets.len(), 1, "{log}");
    assert_eq!(sets[0]["entity_id"], "wall_work");
    assert_eq!(sets[0]["actor_id"], app.therapist.user_id.as_str());
}

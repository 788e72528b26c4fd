//! The robot plan: compiled graph, ranking from the learned model, ETag/304, re-ranking.
use protocol::{Plan, RankResponse};
use robota_e2e::{assert_error, spawn_app};
use serde_json::{Value, json};

use crate::harness::{simulated_logs, upload_all, wait_for_jobs};

async fn fetch_plan(
    app: &robota_e2e::TestApp,
    token: &str,
    etag: Option<&str>,
) -> reqwest::Response {
    let mut req = app
        .client
        .get(app.url("/api/v1/robot/plan"))
        .bearer_auth(token);
    if let Some(e) = etag {
        req = req.header("if-none-match", e);
    }
    req.send().await.unwrap()
}

#[tokio::test]
async fn the_plan_carries_a_valid_graph_and_advised_options_first_before_any_model() {
    let app = spawn_app().await;
    let r = fetch_plan(&app, &app.a.robot.token, None).await;
    assert_eq!(r.status(), 200);
    let plan: Plan = r.json().await.unwrap();
    assert_eq!(plan.patient_id.to_string(), app.a.patient_id);
    let goal = plan.goal.as_ref().expect("today's goal");
    assert_eq!(goal.goal_id.to_string(), app.a.goal_id);
    assert_eq!(goal.target_groups, vec!["back"]);
    let graph = plan.graph.as_ref().expect("graph");
    graph.validate().expect("the served graph validates");
    assert_eq!(graph.version, plan.plan_version);
    assert!(plan.model.is_none());
    assert_eq!(plan.ranking.len(), 16);
    assert_eq!(plan.catalogue.len(), 16);
    let top2: Vec<&str> = plan.ranking[..2]
        .iter()
        .map(|r| r.option.as_str())
        .collect();
    assert!(top2.iter().all(|o| o.starts_with("back.")), "{top2:?}");
    assert!(
        plan.ranking[0]
            .reasons
            .iter()
            .any(|r| r.contains("advised")),
        "{:?}",
        plan.ranking[0].reasons
    );
}

#[tokio::test]
async fn an_unchanged_plan_is_a_304_and_a_goal_edit_changes_the_etag_at_once() {
    let app = spawn_app().await;
    let first = fetch_plan(&app, &app.a.robot.token, None).await;
    let etag = first.headers()["etag"].to_str().unwrap().to_string();
    assert!(
        etag.starts_with('"') && !etag.starts_with("W/"),
        "strong ETag: {etag}"
    );
    let v1: Plan = first.json().await.unwrap();

    let again = fetch_plan(&app, &app.a.robot.token, Some(&etag)).await;
    assert_eq!(again.status(), 304);
    assert_eq!(again.headers()["etag"].to_str().unwrap(), etag);
    assert!(again.bytes().await.unwrap().is_empty());

    let r = app
        .patch(
            &format!(
                "/api/v1/patients/{}/goals/{}",
                app.a.patient_id, app.a.goal_id
            ),
            &app.therapist.token,
            &json!({ "advice_text": "Tilt your pelvis gently, ten times." }),
        )
        .await;
    assert!(r.status().is_success(), "{}", r.text().await.unwrap());

    let changed = fetch_plan(&app, &app.a.robot.token, Some(&etag)).await;
    assert_eq!(changed.status(), 200, "the very next request sees the edit");
    assert_ne!(changed.headers()["etag"].to_str().unwrap(), etag);
    let v2: Plan = changed.json().await.unwrap();
    assert_eq!(v2.plan_version, v1.plan_version + 1);
    assert_eq!(v2.goal.as_ref().unwrap().goal_version, 2);
    assert_eq!(
        v2.goal.as_ref().unwrap().advice_text,
        "Tilt your pelvis gently, ten times."
    );

    // Staff see which version each robot fetched.
    let view: Value = app
        .get(
            &format!("/api/v1/patients/{}/plan", app.a.patient_id),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(view["plan"]["plan_version"], v2.plan_version);
    assert_eq!(view["robots"][0]["fetched_version"], v2.plan_version);
    assert_eq!(view["robots"][0]["up_to_date"], true);
    // Robots are kept to their own patient; staff tokens are not robot tokens.
    let other: Plan = fetch_plan(&app, &app.b.robot.token, None)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(other.patient_id.to_string(), app.b.patient_id);
    assert_eq!(
        fetch_plan(&app, &app.therapist.token, None).await.status(),
        403,
        "staff tokens are not robot tokens"
    );
}

#[tokio::test]
async fn a_back_and_standing_lover_gets_standing_back_above_every_wrist_option() {
    let app = spawn_app().await;
    upload_all(
        &app,
        &app.a.robot.token,
        &simulated_logs("back_lover", &app.a.goal_id, 40, 7),
    )
    .await;
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");

    let plan: Plan = fetch_plan(&app, &app.a.robot.token, None)
        .await
        .json()
        .await
        .unwrap();
    let model = plan.model.as_ref().expect("the plan ships the model");
    assert_eq!(model.theta.len(), 54);
    assert_eq!(model.feature_names.len(), 54);
    let pos = |id: &str| plan.ranking.iter().position(|r| r.option == id).unwrap();
    let back = pos("back.standing");
    for wrist in ["wrists.standing", "wrists.non_standing"] {
        assert!(
            back < pos(wrist),
            "back.standing #{back} vs {wrist} #{}: {:?}",
            pos(wrist),
            plan.ranking
        );
    }
    assert!(
        back < pos("back.non_standing"),
        "standing preferred: {:?}",
        plan.ranking
    );

    // Re-ranking after two back activities: the answer reflects the state.
    let r = app
        .post(
            "/api/v1/robot/rank",
            &app.a.robot.token,
            &json!({ "state": { "activities": [
                { "option": "back.standing", "duration_s": 95.0 },
                { "option": "back.standing", "duration_s": 100.0 } ] } }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let ranked: RankResponse = r.json().await.unwrap();
    assert_eq!(ranked.plan_version, plan.plan_version);
    assert_eq!(ranked.ranking.len(), 16);
    assert_ne!(
        ranked.ranking.iter().map(|r| r.score).collect::<Vec<_>>(),
        plan.ranking.iter().map(|r| r.score).collect::<Vec<_>>()
    );
    let bad = app
        .post("/api/v1/robot/rank", &app.a.robot.token, &json!({ "state": { "activities": [ { "option": "elbow.standing", "duration_s": 10.0 } ] } }))
        .await;
    assert_error(bad, 422, "state.activities[0].option").await;
}

#[tokio::test]
async fn an_added_option_is_ranked_logged_and_learned_from_and_retiring_it_breaks_nothing() {
    let app = spawn_app().await;
    let options = "/api/v1/catalogues/prehab-rsi/options";
    let wall = json!({
        "id": "back.standing.wall", "group": "back", "variant": "standing",
        "title": "Wall slide", "instructions": "Slide slowly down a wall and back up."
    });
    assert_eq!(
        app.post(options, &app.admin.token, &wall).await.status(),
        201
    );
    // Before any model: ranked as its group and variant (advised back, standing).
    let plan: Plan = fetch_plan(&app, &app.a.robot.token, None)
        .await
        .json()
        .await
        .unwrap();
    assert!(
        plan.ranking
            .iter()
            .any(|r| r.option == "back.standing.wall")
    );

    let mut logs = simulated_logs("back_lover", &app.a.goal_id, 6, 11);
    for log in logs.iter_mut().step_by(2) {
        log["activities"][0]["option"] = json!("back.standing.wall");
    }
    upload_all(&app, &app.a.robot.token, &logs).await;
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
    let plan: Plan = fetch_plan(&app, &app.a.robot.token, None)
        .await
        .json()
        .await
        .unwrap();
    assert!(
        plan.model.is_some(),
        "a model learned from logs naming the added option"
    );
    let ranked = |p: &Plan, id: &str| p.ranking.iter().find(|r| r.option == id).map(|r| r.score);
    // Same group and variant, same features: the same score as the built-in back stretch.
    let (a, b) = (
        ranked(&plan, "back.standing.wall").unwrap(),
        ranked(&plan, "back.standing").unwrap(),
    );
    assert!((a - b).abs() < 1e-9, "{a} vs {b}");

    let retire = "/api/v1/catalogues/prehab-rsi/options/back.standing.wall/retire";
    assert_eq!(
        app.post(retire, &app.admin.token, &json!({}))
            .await
            .status(),
        200
    );
    let plan: Plan = fetch_plan(&app, &app.a.robot.token, None)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(ranked(&plan, "back.standing.wall"), None);
    assert!(plan.catalogue.iter().all(|o| o.id != "back.standing.wall"));
    // A late log naming it is still stored and learned from.
    let mut late = simulated_logs("back_lover", &app.a.goal_id, 1, 12);
    late[0]["activities"][0]["option"] = json!("back.standing.wall");
    upload_all(&app, &app.a.robot.token, &late).await;
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
    let r = app
        .post(
            &format!("/api/v1/patients/{}/inference", app.a.patient_id),
            &app.therapist.token,
            &json!({}),
        )
        .await;
    assert_eq!(r.status(), 202);
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
}

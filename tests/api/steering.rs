//! A goal's steering (issue 12, point 2): with `advised_first` the best option of each target
//! group of today's advice is among the first three of every ranking the robot gets (its plan,
//! `POST /robot/rank`, the staff plan page, and the agent's own offline re-ranking); with
//! `preference` the model's order alone. The case is the issue's: a patient whose learned model
//! avoids wrists, today's goal wrist tension.
use protocol::{Plan, RankResponse, RankedOption, SessionState, StateActivity};
use robota_e2e::simulate::{simulated_logs, wait_for_jobs};
use robota_e2e::web::{cookie_client, submit_login};
use robota_e2e::{TestApp, assert_error, spawn_app};
use serde_json::{Value, json};

/// Patient A with a learned model of a wrist avoider and today's goal wrist tension (its
/// steering as created: none given, so the default). Returns the goal id.
async fn wrist_avoider(app: &TestApp) -> String {
    let r = app
        .post(
            &format!("/api/v1/patients/{}/goals", app.a.patient_id),
            &app.therapist.token,
            &json!({ "advice_set": "wrist_tension", "priority": 10, "start_date": "2026-01-01" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let goal: Value = r.json().await.unwrap();
    assert_eq!(goal["current"]["steering"], "advised_first", "{goal}");
    let id = goal["id"].as_str().unwrap().to_string();
    for log in simulated_logs("wrist_avoider", &id, "wrist_tension", &["wrists"], 30, 12) {
        let r = app.upload(&app.a.robot.token, &log).await;
        assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    }
    let jobs = wait_for_jobs(&app.pool, &app.a.patient_id).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
    id
}

async fn plan(app: &TestApp) -> Plan {
    let r = app.get("/api/v1/robot/plan", &app.a.robot.token).await;
    assert_eq!(r.status(), 200);
    r.json().await.unwrap()
}

async fn set_steering(app: &TestApp, goal: &str, steering: &str) -> reqwest::Response {
    app.patch(
        &format!("/api/v1/patients/{}/goals/{goal}", app.a.patient_id),
        &app.therapist.token,
        &json!({ "steering": steering }),
    )
    .await
}

async fn rank(app: &TestApp, state: &SessionState) -> RankResponse {
    let r = app
        .post(
            "/api/v1/robot/rank",
            &app.a.robot.token,
            &json!({ "state": state }),
        )
        .await;
    assert_eq!(r.status(), 200);
    r.json().await.unwrap()
}

/// The best wrist option and where it is.
fn best_wrist(ranking: &[RankedOption]) -> (usize, &RankedOption) {
    ranking
        .iter()
        .enumerate()
        .find(|(_, r)| r.option.starts_with("wrists."))
        .expect("a wrist option")
}

fn ids(ranking: &[RankedOption]) -> Vec<&str> {
    ranking.iter().map(|r| r.option.as_str()).collect()
}

fn two_activities() -> SessionState {
    SessionState {
        activities: vec![
            StateActivity {
                option: "neck.standing".into(),
                duration_s: 95.0,
            },
            StateActivity {
                option: "back.standing".into(),
                duration_s: 120.0,
            },
        ],
    }
}

#[tokio::test]
async fn a_wrist_avoider_is_offered_a_wrist_option_in_the_first_three_unless_steering_is_preference()
 {
    let app = spawn_app().await;
    let goal = wrist_avoider(&app).await;

    // Preference: the model's order alone, and the model buries the advice (the issue's case).
    let r = set_steering(&app, &goal, "preference").await;
    assert_eq!(r.status(), 200);
    let model = plan(&app).await;
    let today = model.goal.as_ref().unwrap();
    assert_eq!(today.advice_set, "wrist_tension");
    assert_eq!(today.steering, protocol::Steering::Preference);
    assert!(model.model.is_some(), "the plan ships the learned model");
    let (buried, _) = best_wrist(&model.ranking);
    assert!(buried >= 3, "the model alone: {:?}", ids(&model.ranking));
    assert!(
        model.ranking.windows(2).all(|w| w[0].score >= w[1].score),
        "preference is the model's order"
    );

    // Advised first: the best wrist option is among the first three, the rest by the model.
    let r = set_steering(&app, &goal, "advised_first").await;
    assert_eq!(r.status(), 200);
    let steered = plan(&app).await;
    assert_eq!(
        steered.goal.as_ref().unwrap().steering,
        protocol::Steering::AdvisedFirst
    );
    let (at, wrist) = best_wrist(&steered.ranking);
    assert!(at < 3, "{:?}", ids(&steered.ranking));
    assert_eq!(wrist.option, model.ranking[buried].option);
    assert!(
        wrist.reasons[0].starts_with("advised today")
            && wrist.reasons[0].ends_with(&format!(
                "moved up from {}",
                protocol::steering::ordinal(buried + 1)
            )),
        "{:?}",
        wrist.reasons
    );
    let without = |r: &[RankedOption]| -> Vec<String> {
        r.iter()
            .filter(|o| o.option != wrist.option)
            .map(|o| o.option.clone())
            .collect()
    };
    assert_eq!(without(&steered.ranking), without(&model.ranking));
    // The options before it are the model's favourites, and it keeps the model's score.
    assert_eq!(ids(&steered.ranking[..at]), ids(&model.ranking[..at]));
    assert_eq!(wrist.score, model.ranking[buried].score);

    // Re-ranking mid-session follows the same rule.
    let mid = rank(&app, &two_activities()).await;
    assert!(best_wrist(&mid.ranking).0 < 3, "{:?}", ids(&mid.ranking));

    // The plan page shows what the robot gets: the wrist option among the first three.
    let client = cookie_client();
    let (_, r) = submit_login(&client, &app.base, "therapist", &app.therapist.password).await;
    assert_eq!(r.status(), 303);
    let html = client
        .get(app.url(&format!("/patients/{}/plan", app.a.patient_id)))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let list = html.split("<ol class=\"ranking\">").nth(1).unwrap();
    let items: Vec<&str> = list.split("<li>").skip(1).take(3).collect();
    assert!(
        items
            .iter()
            .any(|li| li.contains(&format!("<code>{}</code>", wrist.option))
                && li.contains("advised today")),
        "{items:?}"
    );

    // The goal page says which steering the goal has.
    let html = client
        .get(app.url(&format!("/patients/{}/goals/{goal}", app.a.patient_id)))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(html.contains("Advised exercises first"), "{html}");
}

#[tokio::test]
async fn the_agents_offline_re_ranking_agrees_with_the_servers() {
    let app = spawn_app().await;
    wrist_avoider(&app).await;
    let plan = plan(&app).await;
    let mut agent = robot_agent::ranking::Ranker::new(&plan);
    assert!(agent.uses_model());
    let one = SessionState {
        activities: vec![StateActivity {
            option: "hips.standing".into(),
            duration_s: 150.0,
        }],
    };
    for state in [SessionState::default(), one, two_activities()] {
        let server = rank(&app, &state).await.ranking;
        let local = agent.rank(&state);
        assert_eq!(ids(&local), ids(&server), "state {state:?}");
        for (a, b) in local.iter().zip(&server) {
            assert_eq!(a.reasons, b.reasons, "{}", a.option);
            assert!(
                (a.score - b.score).abs() < 1e-6,
                "{} {} {}",
                a.option,
                a.score,
                b.score
            );
        }
        assert!(best_wrist(&local).0 < 3, "{:?}", ids(&local));
    }
}

#[tokio::test]
async fn an_unknown_steering_is_a_422_naming_the_field_and_changes_nothing() {
    let app = spawn_app().await;
    let goals = format!("/api/v1/patients/{}/goals", app.a.patient_id);
    let r = app
        .post(
            &goals,
            &app.therapist.token,
            &json!({ "advice_set": "wrist_tension", "steering": "wrists_first" }),
        )
        .await;
    let body = assert_error(r, 422, "steering").await;
    assert!(
        body.message.contains("advised_first or preference"),
        "{}",
        body.message
    );
    assert_eq!(app.count("goals").await, 2, "nothing stored");

    let goal = format!("{goals}/{}", app.a.goal_id);
    let r = app
        .patch(&goal, &app.therapist.token, &json!({ "steering": "" }))
        .await;
    assert_error(r, 422, "steering").await;
    let g: Value = app
        .get(&goal, &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(g["current_version"], 1, "no version made");
    assert_eq!(g["current"]["steering"], "advised_first", "the default");

    // A valid change is a new version, and the versions say which steering each had.
    let r = app
        .patch(
            &goal,
            &app.therapist.token,
            &json!({ "steering": "preference" }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let versions: Vec<Value> = app
        .get(&format!("{goal}/versions"), &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    let steering: Vec<&str> = versions
        .iter()
        .map(|v| v["steering"].as_str().unwrap())
        .collect();
    assert_eq!(steering, ["advised_first", "preference"]);

    // The API documents it.
    let doc: Value = app
        .get_anonymous("/api/v1/openapi.json")
        .await
        .json()
        .await
        .unwrap();
    let schemas = &doc["components"]["schemas"];
    for s in ["CreateGoal", "UpdateGoal"] {
        assert!(
            schemas[s]["properties"]["steering"].is_object(),
            "{s}: {}",
            schemas[s]
        );
    }
    assert_eq!(
        schemas["Steering"]["enum"],
        json!(["advised_first", "preference"])
    );
}

#[tokio::test]
async fn the_goal_form_sets_the_steering_and_the_goal_page_shows_it() {
    let app = spawn_app().await;
    let client = cookie_client();
    let (_, r) = submit_login(&client, &app.base, "therapist", &app.therapist.password).await;
    assert_eq!(r.status(), 303);
    let new = app.url(&format!("/patients/{}/goals/new", app.a.patient_id));
    let form = client.get(&new).send().await.unwrap().text().await.unwrap();
    assert!(
        form.contains(r#"<option value="advised_first" selected>Advised exercises first</option>"#),
        "the default is selected"
    );
    let csrf = robota_e2e::web::hidden_csrf(&form);
    let post = |steering: &'static str| {
        client.post(&new).form(&[
            ("csrf", csrf.as_str()),
            ("advice_set", "wrist_tension"),
            ("sessions_per_day", "1"),
            ("session_length_s", "600"),
            ("break_time_s", "300"),
            ("start_date", "2026-02-01"),
            ("priority", "0"),
            ("steering", steering),
        ])
    };
    let r = post("sideways").send().await.unwrap();
    assert_eq!(r.status(), 422);
    let html = r.text().await.unwrap();
    assert!(
        html.contains(r#"id="e-steering""#) && html.contains("unknown steering"),
        "the error is shown at the field"
    );
    assert_eq!(app.count("goals").await, 2, "nothing stored");

    let r = post("preference").send().await.unwrap();
    assert_eq!(r.status(), 303);
    let goal = r.headers()["location"].to_str().unwrap().to_string();
    let page = client
        .get(app.url(&goal))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let shown = page.split(r#"<dd id="steering">"#).nth(1).unwrap();
    assert!(
        shown.starts_with("The patient")
            && shown.contains("preference alone decides the order</dd>"),
        "{page}"
    );
    // The edit form comes back with the goal's steering selected.
    let edit = client
        .get(app.url(&format!("{goal}/edit")))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(edit.contains(r#"<option value="preference" selected>"#));
}

#[tokio::test]
async fn goals_stored_before_steering_existed_get_advised_first() {
    // A database as the server left it before migration 0014, with a goal of two versions.
    let dir = tempfile::tempdir().unwrap();
    let (db, pool) = robota_e2e::database_before(dir.path(), "0014").await;
    let (user, patient, goal) = (
        uuid::Uuid::new_v4(),
        uuid::Uuid::new_v4(),
        uuid::Uuid::new_v4(),
    );
    let at = "2026-06-01T00:00:00.000000000Z";
    let version = |v: u8| {
        format!(
            "INSERT INTO goal_versions (goal_id, version, advice_text, sessions_per_day, \
             session_length_s, break_time_s, start_date, end_date, priority, status, created_by, \
             created_at) VALUES ('{goal}', {v}, 'Stretch', 1, 600, 300, '2026-06-01', NULL, 0, \
             'active', '{user}', '{at}');"
        )
    };
    let script = format!(
        "INSERT INTO users (id, username, display_name, role, password_hash, created_at) \
         VALUES ('{user}', 'old-therapist', 'Old', 'therapist', 'x', '{at}'); \
         INSERT INTO patients (id, display_name, created_at, updated_at) \
         VALUES ('{patient}', 'Old', '{at}', '{at}'); \
         INSERT INTO goals (id, patient_id, advice_set, current_version, status, created_at, \
         updated_at) VALUES ('{goal}', '{patient}', 'wrist_tension', 2, 'active', '{at}', '{at}'); \
         {} {}",
        version(1),
        version(2)
    );
    sqlx::raw_sql(sqlx::AssertSqlSafe(script))
        .execute(&pool)
        .await
        .unwrap();
    let pool = robota_e2e::upgraded(&db, pool).await;
    let mut conn = pool.acquire().await.unwrap();
    let id = goal.to_string().parse().unwrap();
    let versions = server::db::goals::list_versions_by(&mut conn, id)
        .await
        .unwrap();
    assert_eq!(versions.len(), 2);
    assert!(
        versions
            .iter()
            .all(|v| v.version.steering == server::domain::Steering::AdvisedFirst)
    );
}

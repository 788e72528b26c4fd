//! The hot path's caches (issue 14). The plan a robot gets from a server that keeps plans in
//! memory is, after every kind of change to what a plan is computed from, byte for byte (body
//! and ETag) the plan a server computing every poll (`--no-cache`) gives over the same
//! database: a missing invalidation leaves the caching server answering the plan from before
//! the change. And a revoked robot token is refused on its very next request although its
//! robot was authenticated from memory just before.
//!
//! The same holds for a replica (issue 15): another server process over the same database,
//! which keeps its own caches, serves the changed plan on its next poll whichever process made
//! the change, and refuses a token another process revoked.
use reqwest::Client;
use robota_e2e::simulate::{fixture_logs, wait_for_jobs};
use robota_e2e::{ServerProcess, TestApp, client, session_log, spawn_app, spawn_app_with};
use serde_json::{Value, json};
use server::config::Config;
use server::startup::Application;
use tokio::sync::oneshot;

/// Another server over the test app's database file, without caches; stops when dropped.
struct Uncached {
    base: String,
    _stop: oneshot::Sender<()>,
}

async fn uncached(app: &TestApp, workers: usize) -> Uncached {
    let mut config = Config::for_db(&app.db);
    config.no_cache = true;
    config.workers = Some(workers);
    let server = Application::build(config).await.expect("second server");
    let base = format!("http://127.0.0.1:{}", server.port());
    let (stop, stopped) = oneshot::channel::<()>();
    tokio::spawn(server.run_until(async {
        let _ = stopped.await;
    }));
    Uncached { base, _stop: stop }
}

/// A plan answer: status, ETag and body bytes.
#[derive(Debug, Clone, PartialEq)]
struct Served {
    status: u16,
    etag: String,
    body: Vec<u8>,
}

async fn poll(client: &Client, base: &str, token: &str) -> Served {
    poll_as(client, base, token, "application/json").await
}

/// A poll asking for the representation `accept` (the JSON plan, or the XML tree).
async fn poll_as(client: &Client, base: &str, token: &str, accept: &str) -> Served {
    let r = client
        .get(format!("{base}/api/v1/robot/plan"))
        .bearer_auth(token)
        .header("accept", accept)
        .send()
        .await
        .expect("poll");
    let status = r.status().as_u16();
    // A 409 (no tree without an active goal) carries no ETag.
    let etag = r
        .headers()
        .get("etag")
        .map_or(String::new(), |v| v.to_str().unwrap().to_string());
    Served {
        status,
        etag,
        body: r.bytes().await.unwrap().to_vec(),
    }
}

/// Polls the caching server at `cached`, then the uncached one, and compares, the JSON plan and
/// the XML tree; `changes`: the change must have given a new plan (so that a stale cache could
/// not pass unnoticed).
async fn same_as_computed(
    app: &TestApp,
    cached: &str,
    fresh: &Uncached,
    before: &mut Served,
    what: &str,
    changes: bool,
) {
    let base = cached;
    let token = &app.a.robot.token;
    let cached = poll(&app.client, base, token).await;
    let computed = poll(&app.client, &fresh.base, token).await;
    assert_eq!(cached.status, 200, "{what}");
    assert_eq!(cached.etag, computed.etag, "{what}: the ETag");
    assert!(
        cached.body == computed.body,
        "{what}: the body\ncached:   {}\ncomputed: {}",
        String::from_utf8_lossy(&cached.body),
        String::from_utf8_lossy(&computed.body)
    );
    if changes {
        assert_ne!(cached.etag, before.etag, "{what} gives a new plan version");
    }
    // The robot holding the new ETag gets its 304 from memory.
    let r = app
        .client
        .get(format!("{base}/api/v1/robot/plan"))
        .bearer_auth(token)
        .header("if-none-match", &cached.etag)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 304, "{what}");
    // The XML tree, drawn from the same cached plan: as computed, and its 304 from memory.
    let xml = "application/xml";
    let tree = poll_as(&app.client, base, token, xml).await;
    assert_eq!(
        tree,
        poll_as(&app.client, &fresh.base, token, xml).await,
        "{what}: the tree"
    );
    if tree.status == 200 {
        assert_ne!(tree.etag, cached.etag, "{what}: the tree's ETag is its own");
        let r = app
            .client
            .get(format!("{base}/api/v1/robot/plan"))
            .bearer_auth(token)
            .header("accept", xml)
            .header("if-none-match", &tree.etag)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 304, "{what}: the tree");
    } else {
        assert_eq!(tree.status, 409, "{what}: no active goal, no tree");
    }
    *before = cached;
}

fn plan_json(s: &Served) -> Value {
    serde_json::from_slice(&s.body).unwrap()
}

#[tokio::test]
async fn the_cached_plan_is_the_computed_plan_after_every_kind_of_change() {
    // No workers here: the model arrives when a worker server is started below, after the
    // caching server has kept the plan without it.
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    every_kind_of_change(&app, &app.base).await;
}

#[tokio::test]
async fn a_replica_serves_the_plan_another_process_changed_on_its_next_poll() {
    let app = spawn_app_with(|c| c.workers = Some(0)).await;
    // Its own process, so its caches share no memory with the test app's: only the database
    // tells it of the changes the test app (and its worker) commit.
    let replica = ServerProcess::start(&app.db, &["--workers", "0"]).await;
    every_kind_of_change(&app, &replica.base).await;
}

/// Every kind of change to what a plan is computed from, made through the test app (the
/// model through a worker server), each followed by a poll of the caching server at `cached`
/// compared with a fresh computation.
async fn every_kind_of_change(app: &TestApp, cached: &str) {
    let fresh = uncached(app, 0).await;
    let (p, therapist, admin) = (&app.a.patient_id, &app.therapist.token, &app.admin.token);
    let goal = format!("/api/v1/patients/{p}/goals/{}", app.a.goal_id);
    let mut before = poll(&app.client, cached, &app.a.robot.token).await;
    same_as_computed(app, cached, &fresh, &mut before, "nothing", false).await;

    // A new current model, stored by an inference worker.
    for log in fixture_logs("wrist_avoider", &app.a.goal_id, 24, 5) {
        assert_eq!(app.upload(&app.a.robot.token, &log).await.status(), 201);
    }
    before = poll(&app.client, cached, &app.a.robot.token).await;
    assert!(plan_json(&before)["model"].is_null());
    let worker = uncached(app, 1).await;
    let jobs = wait_for_jobs(&app.pool, p).await;
    assert!(jobs.iter().all(|j| j.1 == "succeeded"), "{jobs:?}");
    drop(worker);
    same_as_computed(
        app,
        cached,
        &fresh,
        &mut before,
        "a new current model",
        true,
    )
    .await;
    assert!(plan_json(&before)["model"].is_object());

    // Goals: an edit, the steering, a new goal (today's: higher priority), its cancellation.
    let r = app
        .patch(&goal, therapist, &json!({ "advice_text": "Tilt gently" }))
        .await;
    assert_eq!(r.status(), 200);
    same_as_computed(app, cached, &fresh, &mut before, "a goal edit", true).await;
    let r = app
        .patch(&goal, therapist, &json!({ "steering": "preference" }))
        .await;
    assert_eq!(r.status(), 200);
    same_as_computed(app, cached, &fresh, &mut before, "a steering change", true).await;
    let r = app
        .post(
            &format!("/api/v1/patients/{p}/goals"),
            therapist,
            &json!({ "advice_set": "wrist_tension", "priority": 10, "start_date": "2026-01-01" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let wrists: Value = r.json().await.unwrap();
    same_as_computed(app, cached, &fresh, &mut before, "a new goal", true).await;
    assert_eq!(plan_json(&before)["goal"]["advice_set"], "wrist_tension");
    let r = app
        .post(
            &format!(
                "/api/v1/patients/{p}/goals/{}/status",
                wrists["id"].as_str().unwrap()
            ),
            therapist,
            &json!({ "status": "cancelled" }),
        )
        .await;
    assert_eq!(r.status(), 200);
    same_as_computed(app, cached, &fresh, &mut before, "a cancelled goal", true).await;

    // A session today: one more of today's sessions done.
    let now = time::OffsetDateTime::now_utc();
    let at = |s: i64| {
        (now + time::Duration::seconds(s))
            .format(&time::format_description::well_known::Rfc3339)
            .unwrap()
    };
    let mut log = session_log(&app.a.goal_id);
    log["started_at"] = json!(at(0));
    log["ended_at"] = json!(at(60));
    log["activities"] =
        json!([{ "option": "back.standing", "started_at": at(1), "duration_s": 30.0 }]);
    log["events"] = json!([]);
    let r = app.upload(&app.a.robot.token, &log).await;
    assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    same_as_computed(app, cached, &fresh, &mut before, "a session today", true).await;
    assert_eq!(plan_json(&before)["goal"]["sessions_done_today"], 1);

    // The catalogue: an option added and retired, an advice set created (no plan shows it).
    let options = "/api/v1/catalogues/prehab-rsi/options";
    let wall = json!({ "id": "back.standing.wall", "group": "back", "variant": "standing",
        "title": "Wall slide", "instructions": "Slide slowly down a wall and back up." });
    assert_eq!(app.post(options, admin, &wall).await.status(), 201);
    same_as_computed(app, cached, &fresh, &mut before, "an option added", true).await;
    let retire = format!("{options}/back.standing.wall/retire");
    assert_eq!(app.post(&retire, admin, &json!({})).await.status(), 200);
    same_as_computed(app, cached, &fresh, &mut before, "an option retired", true).await;
    let set = json!({ "key": "desk_worker", "title": "Desk worker", "advice_text": "Move every hour.",
        "target_groups": ["wrists", "neck"] });
    assert_eq!(
        app.post("/api/v1/advice-sets", therapist, &set)
            .await
            .status(),
        201
    );
    same_as_computed(app, cached, &fresh, &mut before, "an advice set", false).await;

    // The patient's record: the name the robot greets, the time zone, archiving.
    let patient = format!("/api/v1/patients/{p}");
    let r = app
        .patch(
            &patient,
            therapist,
            &json!({ "display_name": "Patient Anna" }),
        )
        .await;
    assert_eq!(r.status(), 200);
    same_as_computed(app, cached, &fresh, &mut before, "a new name", true).await;
    let r = app
        .patch(
            &patient,
            therapist,
            &json!({ "timezone": "Pacific/Kiritimati" }),
        )
        .await;
    assert_eq!(r.status(), 200);
    same_as_computed(app, cached, &fresh, &mut before, "a new time zone", false).await;
    let r = app
        .post(&format!("{patient}/archive"), therapist, &json!({}))
        .await;
    assert_eq!(r.status(), 200);
    same_as_computed(app, cached, &fresh, &mut before, "archiving", true).await;
    assert!(plan_json(&before)["goal"].is_null());
}

#[tokio::test]
async fn a_revoked_robot_token_is_refused_on_its_very_next_request() {
    let app = spawn_app().await;
    refused_after_revocation(&app, &app.base).await;
}

#[tokio::test]
async fn a_replica_refuses_a_token_another_process_revoked_on_its_very_next_request() {
    let app = spawn_app().await;
    let replica = ServerProcess::start(&app.db, &["--workers", "0"]).await;
    refused_after_revocation(&app, &replica.base).await;
}

/// A's robot token, authenticated from memory by the server at `base`, then revoked through
/// the test app: refused by `base` on its next request; B's token still works.
async fn refused_after_revocation(app: &TestApp, base: &str) {
    let token = &app.a.robot.token;
    let get = |path: &str, token: &str| {
        app.client
            .get(format!("{base}{path}"))
            .bearer_auth(token)
            .send()
    };
    let status = |r: reqwest::Result<reqwest::Response>| r.expect("request").status().as_u16();
    // Authenticated from the database once, then from memory.
    for _ in 0..3 {
        assert_eq!(status(get("/api/v1/robot/me", token).await), 200);
        assert_eq!(status(get("/api/v1/robot/plan", token).await), 200);
    }
    let r = app
        .post(
            &format!("/api/v1/robots/{}/revoke", app.a.robot.robot_id),
            &app.admin.token,
            &json!({}),
        )
        .await;
    assert_eq!(r.status(), 200);
    assert_eq!(status(get("/api/v1/robot/me", token).await), 401);
    assert_eq!(status(get("/api/v1/robot/plan", token).await), 401);
    // Another patient's robot is not affected.
    assert_eq!(
        status(get("/api/v1/robot/me", &app.b.robot.token).await),
        200
    );
}

#[tokio::test]
async fn a_heartbeat_and_a_fetch_are_what_the_next_request_sees() {
    let app = spawn_app().await;
    let token = &app.a.robot.token;
    let me = |r: reqwest::Response| async move { r.json::<Value>().await.unwrap() };
    let first = me(app.get("/api/v1/robot/me", token).await).await;
    let beat = json!({ "agent_version": "test", "plan_version": null, "queued_sessions": 0 });
    let answered = me(app.post("/api/v1/robot/heartbeat", token, &beat).await).await;
    assert_ne!(answered["last_seen_at"], first["last_seen_at"]);
    // /robot/me answers from memory now, with the heartbeat's time.
    let after = me(app.get("/api/v1/robot/me", token).await).await;
    assert_eq!(after["last_seen_at"], answered["last_seen_at"]);
    // The staff see the version the robot fetched.
    let plan = poll(&client(), &app.base, token).await;
    let staff: Value = app
        .get(
            &format!("/api/v1/patients/{}/plan", app.a.patient_id),
            &app.therapist.token,
        )
        .await
        .json()
        .await
        .unwrap();
    let version = plan_json(&plan)["plan_version"].clone();
    assert_eq!(staff["robots"][0]["fetched_version"], version, "{staff}");
    assert_eq!(staff["robots"][0]["up_to_date"], true);
    // Fetching the same version again writes nothing: the fetch is remembered with the token.
    let fetched_at = || async {
        sqlx::query_scalar::<_, Option<String>>("SELECT plan_fetched_at FROM robots WHERE id = $1")
            .bind(&app.a.robot.robot_id)
            .fetch_one(&app.pool)
            .await
            .unwrap()
    };
    let recorded = fetched_at().await;
    assert!(recorded.is_some());
    assert_eq!(poll(&client(), &app.base, token).await.etag, plan.etag);
    assert_eq!(fetched_at().await, recorded);
}

#[tokio::test]
async fn every_plan_version_a_robot_receives_is_audited_once_per_download_burst() {
    let app = spawn_app().await;
    let token = &app.a.robot.token;
    let reads = || async {
        sqlx::query_scalar::<_, String>(
            "SELECT entity_id FROM audit_log WHERE actor_id = $1 AND entity = 'plan' ORDER BY at",
        )
        .bind(&app.a.robot.robot_id)
        .fetch_all(&app.pool)
        .await
        .unwrap()
    };
    let first = poll(&client(), &app.base, token).await;
    let version = plan_json(&first)["plan_version"].to_string();
    assert_eq!(reads().await, std::slice::from_ref(&version));
    // The same version downloaded again at once: the same read.
    poll(&client(), &app.base, token).await;
    assert_eq!(reads().await, std::slice::from_ref(&version));
    // A new version is a new read.
    let goal = format!(
        "/api/v1/patients/{}/goals/{}",
        app.a.patient_id, app.a.goal_id
    );
    let r = app
        .patch(
            &goal,
            &app.therapist.token,
            &json!({ "advice_text": "Tilt gently" }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let second = poll(&client(), &app.base, token).await;
    let next = plan_json(&second)["plan_version"].to_string();
    assert_ne!(next, version);
    assert_eq!(reads().await, [version, next]);
}

//! The authorisation matrix over every documented API route × every kind of caller. The route
//! list comes from `/api/v1/openapi.json` (checked against the router in `routes`); each route
//! must have a rule below, so a new route without one fails
//! `every_documented_route_has_a_rule`. Expected answers follow the README: anonymous 401,
//! robot tokens 403 off `/robot/*` and staff tokens 403 on it, an unlinked therapist or
//! caregiver 404 (they may not learn the patient exists), a linked one 403 for what the role
//! may not do, admins 403 on clinical data, a revoked robot 401.
use std::collections::BTreeSet;

use reqwest::Method;
use robota_e2e::{TestApp, session_log, spawn_app};
use serde_json::{Value, json};

/// Who calls, in the order the calls are made: callers that should be refused go first so that
/// a route that changes state (revoke, unlink, archive) is changed only by the allowed ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Caller {
    Anonymous,
    RevokedRobot,
    RobotOther,
    RobotOwn,
    TherapistUnlinked,
    CaregiverUnlinked,
    CaregiverLinked,
    TherapistLinked,
    Admin,
}

/// The columns of an expectation string.
const COLUMNS: [Caller; 9] = [
    Caller::Anonymous,
    Caller::Admin,
    Caller::TherapistLinked,
    Caller::TherapistUnlinked,
    Caller::CaregiverLinked,
    Caller::CaregiverUnlinked,
    Caller::RobotOwn,
    Caller::RobotOther,
    Caller::RevokedRobot,
];

/// Ids the rules fill path templates and bodies with: everything belongs to patient `a`.
pub struct Ids {
    pub patient: String,
    pub goal: String,
    pub session: String,
    pub robot: String,
    pub job: String,
    pub model_version: i64,
    pub therapist_token_id: String,
    pub caregiver: String,
    pub other_caregiver: String,
    pub therapist_password: String,
}

/// A rule: the expected status per column (anonymous, admin, therapist linked / unlinked,
/// caregiver linked / unlinked, robot own / other patient, revoked robot), and a body.
struct Rule {
    method: &'static str,
    path: &'static str,
    expect: &'static str,
    body: fn(&Ids, Caller) -> Option<Value>,
    /// Changes state that later calls depend on: run it on its own fresh server.
    isolated: bool,
}

fn none(_: &Ids, _: Caller) -> Option<Value> {
    None
}
fn empty(_: &Ids, _: Caller) -> Option<Value> {
    Some(json!({}))
}

// Staff-only, any staff role: 401 anonymous, 2xx every staff token, 403 robot tokens
// (refused by prefix before any lookup, so also for a revoked one).
const ANY_STAFF_GET: &str = "401 200 200 200 200 200 403 403 403";
const ADMIN_ONLY: &str = "401 200 403 403 403 403 403 403 403";
const ANYONE: &str = "200 200 200 200 200 200 200 200 200";
// Clinical reads: linked therapist and caregiver; admin 403; unlinked 404.
const CLINICAL_READ: &str = "401 403 200 404 200 404 403 403 403";
// Clinical changes: linked therapist only.
const CLINICAL_EDIT: &str = "401 403 200 404 403 404 403 403 403";
// The model's workings (plan scores, jobs, models, quality): linked therapist only; a linked
// caregiver reads the care report instead.
const DIAGNOSTIC_READ: &str = CLINICAL_EDIT;
// Patient record reads (not clinical): admin and linked staff.
const RECORD_READ: &str = "401 200 200 404 200 404 403 403 403";
// Robot protocol: robot tokens only; staff tokens 403; a revoked robot 401.
const ROBOT: &str = "401 403 403 403 403 403 200 200 401";

fn rules() -> Vec<Rule> {
    let r = |method, path, expect, body, isolated| Rule {
        method,
        path,
        expect,
        body,
        isolated,
    };
    vec![
        r("GET", "/api/v1/health", ANYONE, none, false),
        r("GET", "/api/v1/openapi.json", ANYONE, none, false),
        // Login ignores any bearer token: it is the way to get one.
        r(
            "POST",
            "/api/v1/auth/login",
            "201 201 201 201 201 201 201 201 201",
            |i, _| Some(json!({ "username": "therapist", "password": i.therapist_password })),
            false,
        ),
        r("GET", "/api/v1/me", ANY_STAFF_GET, none, false),
        // A wrong current password: every staff caller reaches the check (422), nobody else.
        r(
            "POST",
            "/api/v1/me/password",
            "401 422 422 422 422 422 403 403 403",
            |_, _| Some(json!({ "current": "not the password", "new": "tulips by the canal" })),
            false,
        ),
        r("GET", "/api/v1/tokens", ANY_STAFF_GET, none, false),
        r(
            "POST",
            "/api/v1/tokens",
            "401 201 201 201 201 201 403 403 403",
            |_, _| Some(json!({ "name": "matrix" })),
            false,
        ),
        // Own tokens only: the therapist's token id is unknown to everyone else.
        r(
            "DELETE",
            "/api/v1/tokens/{token_id}",
            "401 404 204 404 404 404 403 403 403",
            none,
            true,
        ),
        r("GET", "/api/v1/users", ADMIN_ONLY, none, false),
        r(
            "POST",
            "/api/v1/users",
            "401 201 403 403 403 403 403 403 403",
            |_, c| {
                Some(json!({ "username": format!("u-{c:?}").to_lowercase(), "role": "caregiver" }))
            },
            false,
        ),
        r(
            "PATCH",
            "/api/v1/users/{user_id}",
            ADMIN_ONLY,
            |_, _| Some(json!({ "display_name": "Renamed" })),
            false,
        ),
        // A new one-time password for the other caregiver: their later calls need a new one.
        r(
            "POST",
            "/api/v1/users/{user_id}/reset-password",
            ADMIN_ONLY,
            empty,
            true,
        ),
        // Therapists and caregivers see only linked patients in the list (an empty list for
        // the unlinked ones is still 200).
        r("GET", "/api/v1/patients", ANY_STAFF_GET, none, false),
        r(
            "POST",
            "/api/v1/patients",
            "401 201 201 201 403 403 403 403 403",
            |_, _| Some(json!({ "display_name": "New patient" })),
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}",
            RECORD_READ,
            none,
            false,
        ),
        r(
            "PATCH",
            "/api/v1/patients/{patient_id}",
            "401 200 200 404 403 404 403 403 403",
            |_, _| Some(json!({ "notes": "n" })),
            false,
        ),
        r(
            "POST",
            "/api/v1/patients/{patient_id}/archive",
            "401 200 200 404 403 404 403 403 403",
            empty,
            true,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/staff",
            RECORD_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/staff/history",
            RECORD_READ,
            none,
            false,
        ),
        r(
            "POST",
            "/api/v1/patients/{patient_id}/staff",
            "401 200 403 404 403 404 403 403 403",
            |i, _| Some(json!({ "user_id": i.other_caregiver })),
            true,
        ),
        r(
            "DELETE",
            "/api/v1/patients/{patient_id}/staff/{user_id}",
            "401 204 403 404 403 404 403 403 403",
            none,
            true,
        ),
        r("GET", "/api/v1/catalogues", ANY_STAFF_GET, none, false),
        r(
            "GET",
            "/api/v1/catalogues/{catalogue}/options",
            ANY_STAFF_GET,
            none,
            false,
        ),
        r(
            "POST",
            "/api/v1/catalogues/{catalogue}/options",
            "401 201 403 403 403 403 403 403 403",
            |_, _| {
                Some(
                    json!({ "id": "back.standing.wall", "group": "back", "variant": "standing", "title": "Back stretch against a wall", "instructions": "Lean." }),
                )
            },
            true,
        ),
        r(
            "POST",
            "/api/v1/catalogues/{catalogue}/options/{option_id}/retire",
            "401 200 403 403 403 403 403 403 403",
            none,
            true,
        ),
        r("GET", "/api/v1/advice-sets", ANY_STAFF_GET, none, false),
        r(
            "GET",
            "/api/v1/advice-sets/{key}",
            ANY_STAFF_GET,
            none,
            false,
        ),
        r(
            "POST",
            "/api/v1/advice-sets",
            "401 403 201 201 403 403 403 403 403",
            |_, c| {
                Some(
                    json!({ "key": format!("k_{c:?}").to_lowercase(), "title": "t", "advice_text": "a", "target_groups": ["neck"] }),
                )
            },
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/goals",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "POST",
            "/api/v1/patients/{patient_id}/goals",
            "401 403 201 404 403 404 403 403 403",
            |_, _| Some(json!({ "advice_set": "wrist_tension" })),
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/goals/{goal_id}",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "PATCH",
            "/api/v1/patients/{patient_id}/goals/{goal_id}",
            CLINICAL_EDIT,
            |_, _| Some(json!({ "priority": 5 })),
            false,
        ),
        r(
            "POST",
            "/api/v1/patients/{patient_id}/goals/{goal_id}/status",
            CLINICAL_EDIT,
            |_, _| Some(json!({ "status": "active" })),
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/goals/{goal_id}/versions",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/goals/{goal_id}/versions/{version}",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/sessions",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/adherence",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/sessions/{session_id}",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/robots",
            RECORD_READ,
            none,
            false,
        ),
        r(
            "POST",
            "/api/v1/patients/{patient_id}/robots",
            "401 201 403 404 403 404 403 403 403",
            |_, _| Some(json!({ "name": "spare" })),
            false,
        ),
        r("GET", "/api/v1/robots", ADMIN_ONLY, none, false),
        r("GET", "/api/v1/robots/{robot_id}", RECORD_READ, none, false),
        r(
            "POST",
            "/api/v1/robots/{robot_id}/revoke",
            "401 200 403 404 403 404 403 403 403",
            empty,
            true,
        ),
        r("GET", "/api/v1/audit", ADMIN_ONLY, none, false),
        r(
            "POST",
            "/api/v1/patients/{patient_id}/inference",
            "401 403 202 404 403 404 403 403 403",
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/jobs",
            DIAGNOSTIC_READ,
            none,
            false,
        ),
        r("GET", "/api/v1/jobs/{job_id}", DIAGNOSTIC_READ, none, false),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/models",
            DIAGNOSTIC_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/models/current",
            DIAGNOSTIC_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/models/{version}",
            DIAGNOSTIC_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/next-advice",
            DIAGNOSTIC_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/plan",
            DIAGNOSTIC_READ,
            none,
            false,
        ),
        // The FHIR export: the patient's therapists only (a caregiver reads, never exports).
        r(
            "GET",
            "/api/v1/patients/{patient_id}/fhir",
            CLINICAL_EDIT,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/reports/preferences",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/reports/motivation",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/reports/capability",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/reports/drift",
            CLINICAL_READ,
            none,
            false,
        ),
        r(
            "GET",
            "/api/v1/patients/{patient_id}/reports/quality",
            DIAGNOSTIC_READ,
            none,
            false,
        ),
        // A robot of another patient naming patient a's goal is refused as a bad value: the
        // goal is "no such goal for this robot's patient".
        r(
            "POST",
            "/api/v1/robot/sessions",
            "401 403 403 403 403 403 201 422 401",
            |i, _| Some(session_log(&i.goal)),
            false,
        ),
        r(
            "POST",
            "/api/v1/robot/heartbeat",
            "401 403 403 403 403 403 200 200 401",
            |_, _| {
                Some(
                    json!({ "agent_version": "matrix", "plan_version": null, "queued_sessions": 0 }),
                )
            },
            false,
        ),
        r("GET", "/api/v1/robot/me", ROBOT, none, false),
        r("GET", "/api/v1/robot/plan", ROBOT, none, false),
        r(
            "POST",
            "/api/v1/robot/rank",
            ROBOT,
            |_, _| Some(json!({ "state": { "activities": [] } })),
            false,
        ),
    ]
}

/// A path template with placeholder ids (for probes that only need the route to match).
pub fn fill_dummy(template: &str) -> String {
    let mut out = String::new();
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let close = rest[open..].find('}').map_or(rest.len(), |c| open + c + 1);
        let name = &rest[open + 1..close - 1];
        out.push_str(if name.contains("version") {
            "1"
        } else {
            "00000000-0000-4000-8000-000000000000"
        });
        rest = &rest[close..];
    }
    out.push_str(rest);
    out
}

fn fill(template: &str, ids: &Ids) -> String {
    template
        .replace("{patient_id}", &ids.patient)
        .replace("{goal_id}", &ids.goal)
        .replace("{session_id}", &ids.session)
        .replace("{robot_id}", &ids.robot)
        .replace("{job_id}", &ids.job)
        .replace("{token_id}", &ids.therapist_token_id)
        .replace("{catalogue}", "prehab-rsi")
        .replace("{key}", "pelvic_tilt")
        .replace("{option_id}", "toes.non_standing")
        .replace(
            "{user_id}",
            if template.starts_with("/api/v1/users/") {
                &ids.other_caregiver
            } else {
                &ids.caregiver
            },
        )
        .replace(
            "/models/{version}",
            &format!("/models/{}", ids.model_version),
        )
        .replace("{version}", "1")
}

/// A server with patient data in every table the routes read: sessions, a finished inference
/// job with its model, a revoked robot.
///
/// `with_data: false` skips the sessions and the model (the isolated rules need neither).
async fn prepared(with_data: bool) -> (TestApp, Ids, String) {
    let app = spawn_app().await;
    let logs = if with_data {
        simulated_logs(&app.a.goal_id, 4)
    } else {
        Vec::new()
    };
    for log in &logs {
        let r = app
            .post("/api/v1/robot/sessions", &app.a.robot.token, log)
            .await;
        assert_eq!(r.status(), 201);
    }
    let (mut job, mut model_version) = (String::from("none"), 0);
    if with_data {
        wait_for_jobs(&app).await;
        job = sqlx::query_scalar("SELECT id FROM inference_jobs WHERE patient_id = $1 LIMIT 1")
            .bind(&app.a.patient_id)
            .fetch_one(&app.pool)
            .await
            .expect("a job after uploads");
        model_version =
            sqlx::query_scalar("SELECT MAX(version) FROM model_versions WHERE patient_id = $1")
                .bind(&app.a.patient_id)
                .fetch_one(&app.pool)
                .await
                .expect("a model");
    }
    let token: Value = app
        .post(
            "/api/v1/tokens",
            &app.therapist.token,
            &json!({ "name": "to-revoke" }),
        )
        .await
        .json()
        .await
        .unwrap();
    let revoked: Value = app
        .post(
            &format!("/api/v1/patients/{}/robots", app.a.patient_id),
            &app.admin.token,
            &json!({ "name": "old" }),
        )
        .await
        .json()
        .await
        .unwrap();
    let r = app
        .post(
            &format!(
                "/api/v1/robots/{}/revoke",
                revoked["robot"]["id"].as_str().unwrap()
            ),
            &app.admin.token,
            &json!({}),
        )
        .await;
    assert!(r.status().is_success());
    let ids = Ids {
        patient: app.a.patient_id.clone(),
        goal: app.a.goal_id.clone(),
        session: logs.first().map_or("none".into(), |l| {
            l["session_id"].as_str().unwrap().to_string()
        }),
        robot: app.a.robot.robot_id.clone(),
        job,
        model_version,
        therapist_token_id: token["id"].as_str().unwrap().to_string(),
        caregiver: app.caregiver.user_id.clone(),
        other_caregiver: app.other_caregiver.user_id.clone(),
        therapist_password: app.therapist.password.clone(),
    };
    (app, ids, revoked["token"].as_str().unwrap().to_string())
}

/// Simulated sessions of a patient under goal `goal_id` (enough for inference to run).
pub fn simulated_logs(goal_id: &str, n: usize) -> Vec<Value> {
    use orirl::catalogue::Catalogue;
    use orirl::features::Group;
    use orirl::simulator::{SimulatedPatient, Traits};
    use orirl::task::Task;
    let traits = Traits::preset("back_lover").expect("preset");
    let mut patient = SimulatedPatient::new(traits, Catalogue::prehab_rsi(), 7).expect("patient");
    let task = Task::new("pelvic_tilt", vec![Group::Back], 600.0);
    let goal = goal_id.parse().expect("goal uuid");
    let start = time::OffsetDateTime::now_utc() - time::Duration::days(n as i64);
    (0..n)
        .map(|i| {
            let at = start + time::Duration::hours(12 * i as i64);
            serde_json::to_value(protocol::engine::session_log(
                &patient.run_session(&task),
                goal,
                1,
                0,
                at,
            ))
            .unwrap()
        })
        .collect()
}

/// Waits until no inference job is queued or running.
pub async fn wait_for_jobs(app: &TestApp) {
    for _ in 0..1200 {
        let open: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM inference_jobs WHERE state IN ('queued', 'running')",
        )
        .fetch_one(&app.pool)
        .await
        .unwrap();
        if open == 0 {
            return;
        }
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    panic!("inference jobs did not finish within 120 s");
}

fn token_of<'a>(app: &'a TestApp, revoked: &'a str, c: Caller) -> Option<&'a str> {
    Some(match c {
        Caller::Anonymous => return None,
        Caller::Admin => &app.admin.token,
        Caller::TherapistLinked => &app.therapist.token,
        Caller::TherapistUnlinked => &app.other_therapist.token,
        Caller::CaregiverLinked => &app.caregiver.token,
        Caller::CaregiverUnlinked => &app.other_caregiver.token,
        Caller::RobotOwn => &app.a.robot.token,
        Caller::RobotOther => &app.b.robot.token,
        Caller::RevokedRobot => revoked,
    })
}

/// Runs one rule for every caller; returns the mismatches.
async fn check(app: &TestApp, ids: &Ids, revoked: &str, rule: &Rule) -> Vec<String> {
    let expected: Vec<u16> = rule
        .expect
        .split_whitespace()
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(
        expected.len(),
        COLUMNS.len(),
        "{} {}: expectation needs 9 columns",
        rule.method,
        rule.path
    );
    let order = [
        Caller::Anonymous,
        Caller::RevokedRobot,
        Caller::RobotOther,
        Caller::RobotOwn,
        Caller::TherapistUnlinked,
        Caller::CaregiverUnlinked,
        Caller::CaregiverLinked,
        Caller::TherapistLinked,
        Caller::Admin,
    ];
    let url = app.url(&fill(rule.path, ids));
    let mut wrong = Vec::new();
    for caller in order {
        let want = expected[COLUMNS.iter().position(|c| *c == caller).unwrap()];
        let mut req = app
            .client
            .request(rule.method.parse::<Method>().unwrap(), &url);
        if let Some(t) = token_of(app, revoked, caller) {
            req = req.bearer_auth(t);
        }
        if let Some(body) = (rule.body)(ids, caller) {
            req = req.json(&body);
        }
        let r = req.send().await.unwrap();
        let got = r.status().as_u16();
        if got != want {
            let text = r.text().await.unwrap_or_default();
            wrong.push(format!(
                "{} {} as {caller:?}: expected {want}, got {got} {text:.200}",
                rule.method, rule.path
            ));
        }
    }
    wrong
}

#[tokio::test]
async fn every_documented_route_has_a_rule() {
    let app = spawn_app().await;
    let doc: Value = app
        .client
        .get(app.url("/api/v1/openapi.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let documented = crate::routes::from_doc(&doc);
    let ruled: BTreeSet<(String, String)> = rules()
        .iter()
        .map(|r| (r.method.to_string(), r.path.to_string()))
        .collect();
    let missing: Vec<_> = documented.difference(&ruled).collect();
    let stale: Vec<_> = ruled.difference(&documented).collect();
    assert!(
        missing.is_empty(),
        "routes without an authorisation rule: {missing:?}"
    );
    assert!(
        stale.is_empty(),
        "rules for routes that no longer exist: {stale:?}"
    );
}

#[tokio::test]
async fn every_route_answers_every_caller_as_its_rule_says() {
    let (app, ids, revoked) = prepared(true).await;
    let mut wrong = Vec::new();
    for rule in rules().iter().filter(|r| !r.isolated) {
        wrong.extend(check(&app, &ids, &revoked, rule).await);
    }
    assert!(
        wrong.is_empty(),
        "{} mismatches:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}

#[tokio::test]
async fn routes_that_change_access_answer_every_caller_as_their_rule_says() {
    // Each on a fresh server, so that revoking or unlinking cannot skew another route's answers.
    let mut wrong = Vec::new();
    for rule in rules().iter().filter(|r| r.isolated) {
        let (app, ids, revoked) = prepared(false).await;
        wrong.extend(check(&app, &ids, &revoked, rule).await);
    }
    assert!(
        wrong.is_empty(),
        "{} mismatches:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}

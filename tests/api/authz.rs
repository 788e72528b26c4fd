//! The authorisation matrix: each role × linked / unlinked patient × each resource, and robot
//! tokens against staff routes and against another patient's data.
use reqwest::Method;
use robota_e2e::{TestApp, assert_error, session_log, spawn_app};
use serde_json::{Value, json};

/// One patient-scoped resource and the status each caller gets:
/// `[admin, therapist linked, therapist unlinked, caregiver linked, caregiver unlinked]`.
struct Case {
    name: &'static str,
    method: Method,
    path: fn(&Ids) -> String,
    body: fn(&Ids) -> Option<Value>,
    expect: [u16; 5],
}

struct Ids {
    patient: String,
    goal: String,
    robot: String,
    user_to_link: String,
}

fn cases() -> Vec<Case> {
    use Method as M;
    let none = |_: &Ids| None;
    vec![
        Case {
            name: "read patient",
            method: M::GET,
            path: |i| format!("/api/v1/patients/{}", i.patient),
            body: none,
            expect: [200, 200, 404, 200, 404],
        },
        Case {
            name: "update patient",
            method: M::PATCH,
            path: |i| format!("/api/v1/patients/{}", i.patient),
            body: |_| Some(json!({ "notes": "n" })),
            expect: [200, 200, 404, 403, 404],
        },
        Case {
            name: "list staff links",
            method: M::GET,
            path: |i| format!("/api/v1/patients/{}/staff", i.patient),
            body: none,
            expect: [200, 200, 404, 200, 404],
        },
        Case {
            name: "link staff",
            method: M::POST,
            path: |i| format!("/api/v1/patients/{}/staff", i.patient),
            body: |i| Some(json!({ "user_id": i.user_to_link })),
            expect: [200, 403, 404, 403, 404],
        },
        Case {
            name: "list goals",
            method: M::GET,
            path: |i| format!("/api/v1/patients/{}/goals", i.patient),
            body: none,
            expect: [403, 200, 404, 200, 404],
        },
        Case {
            name: "create goal",
            method: M::POST,
            path: |i| format!("/api/v1/patients/{}/goals", i.patient),
            body: |_| Some(json!({ "advice_set": "wrist_tension" })),
            expect: [403, 201, 404, 403, 404],
        },
        Case {
            name: "read goal",
            method: M::GET,
            path: |i| format!("/api/v1/patients/{}/goals/{}", i.patient, i.goal),
            body: none,
            expect: [403, 200, 404, 200, 404],
        },
        Case {
            name: "update goal",
            method: M::PATCH,
            path: |i| format!("/api/v1/patients/{}/goals/{}", i.patient, i.goal),
            body: |_| Some(json!({ "priority": 5 })),
            expect: [403, 200, 404, 403, 404],
        },
        Case {
            name: "change goal status",
            method: M::POST,
            path: |i| format!("/api/v1/patients/{}/goals/{}/status", i.patient, i.goal),
            body: |_| Some(json!({ "status": "active" })),
            expect: [403, 200, 404, 403, 404],
        },
        Case {
            name: "list goal versions",
            method: M::GET,
            path: |i| format!("/api/v1/patients/{}/goals/{}/versions", i.patient, i.goal),
            body: none,
            expect: [403, 200, 404, 200, 404],
        },
        Case {
            name: "read goal version",
            method: M::GET,
            path: |i| format!("/api/v1/patients/{}/goals/{}/versions/1", i.patient, i.goal),
            body: none,
            expect: [403, 200, 404, 200, 404],
        },
        Case {
            name: "list sessions",
            method: M::GET,
            path: |i| format!("/api/v1/patients/{}/sessions", i.patient),
            body: none,
            expect: [403, 200, 404, 200, 404],
        },
        Case {
            name: "list robots",
            method: M::GET,
            path: |i| format!("/api/v1/patients/{}/robots", i.patient),
            body: none,
            expect: [200, 200, 404, 200, 404],
        },
        Case {
            name: "read robot",
            method: M::GET,
            path: |i| format!("/api/v1/robots/{}", i.robot),
            body: none,
            expect: [200, 200, 404, 200, 404],
        },
        Case {
            name: "register robot",
            method: M::POST,
            path: |i| format!("/api/v1/patients/{}/robots", i.patient),
            body: |_| Some(json!({ "name": "spare" })),
            expect: [201, 403, 404, 403, 404],
        },
        Case {
            name: "archive patient",
            method: M::POST,
            path: |i| format!("/api/v1/patients/{}/archive", i.patient),
            body: |_| Some(json!({})),
            expect: [200, 200, 404, 403, 404],
        },
    ]
}

async fn call(
    app: &TestApp,
    method: Method,
    path: &str,
    token: &str,
    body: Option<Value>,
) -> reqwest::Response {
    let mut req = app.client.request(method, app.url(path)).bearer_auth(token);
    if let Some(b) = body {
        req = req.json(&b);
    }
    req.send().await.unwrap()
}

#[tokio::test]
async fn each_role_gets_the_right_answer_for_linked_and_unlinked_patients() {
    let app = spawn_app().await;
    let ids_a = Ids {
        patient: app.a.patient_id.clone(),
        goal: app.a.goal_id.clone(),
        robot: app.a.robot.robot_id.clone(),
        user_to_link: app.other_caregiver.user_id.clone(),
    };
    let ids_b = Ids {
        patient: app.b.patient_id.clone(),
        goal: app.b.goal_id.clone(),
        robot: app.b.robot.robot_id.clone(),
        user_to_link: app.caregiver.user_id.clone(),
    };
    let mut failures = Vec::new();
    for case in cases() {
        // Non-admins first, so that the admin's link of a caregiver to patient B comes last.
        let callers: [(&str, &str, &Ids, u16); 5] = [
            (
                "therapist linked",
                &app.therapist.token,
                &ids_a,
                case.expect[1],
            ),
            (
                "therapist unlinked",
                &app.therapist.token,
                &ids_b,
                case.expect[2],
            ),
            (
                "caregiver linked",
                &app.caregiver.token,
                &ids_a,
                case.expect[3],
            ),
            (
                "caregiver unlinked",
                &app.caregiver.token,
                &ids_b,
                case.expect[4],
            ),
            ("admin", &app.admin.token, &ids_a, case.expect[0]),
        ];
        for (who, token, ids, want) in callers {
            let r = call(
                &app,
                case.method.clone(),
                &(case.path)(ids),
                token,
                (case.body)(ids),
            )
            .await;
            let got = r.status().as_u16();
            if got != want {
                failures.push(format!("{} as {who}: want {want}, got {got}", case.name));
            } else if got >= 400 {
                let e: protocol::ErrorBody = r.json().await.unwrap();
                assert!(!e.error.is_empty());
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[tokio::test]
async fn staff_only_routes_check_the_role() {
    let app = spawn_app().await;
    let (a, t, c) = (&app.admin.token, &app.therapist.token, &app.caregiver.token);
    for (method, path, body, allowed) in [
        (Method::GET, "/api/v1/users", None, "admin"),
        (
            Method::POST,
            "/api/v1/users",
            Some(json!({ "username": "zed", "role": "caregiver" })),
            "admin",
        ),
        (Method::GET, "/api/v1/robots", None, "admin"),
        (Method::GET, "/api/v1/audit", None, "admin"),
        (
            Method::POST,
            "/api/v1/advice-sets",
            Some(
                json!({ "key": "k1", "title": "t", "advice_text": "a", "target_groups": ["neck"] }),
            ),
            "therapist",
        ),
    ] {
        for (role, token) in [("admin", a), ("therapist", t), ("caregiver", c)] {
            let r = call(&app, method.clone(), path, token, body.clone()).await;
            let ok = r.status().is_success();
            assert_eq!(
                ok,
                role == allowed,
                "{method} {path} as {role}: {}",
                r.status()
            );
            if !ok {
                assert_eq!(r.status(), 403);
            }
        }
    }
}

#[tokio::test]
async fn robot_tokens_are_refused_on_every_staff_route() {
    let app = spawn_app().await;
    let ids = Ids {
        patient: app.a.patient_id.clone(),
        goal: app.a.goal_id.clone(),
        robot: app.a.robot.robot_id.clone(),
        user_to_link: app.other_caregiver.user_id.clone(),
    };
    for case in cases() {
        let r = call(
            &app,
            case.method.clone(),
            &(case.path)(&ids),
            &app.a.robot.token,
            (case.body)(&ids),
        )
        .await;
        assert_eq!(
            r.status(),
            403,
            "{} with the patient's own robot token",
            case.name
        );
    }
    for path in [
        "/api/v1/patients",
        "/api/v1/me",
        "/api/v1/users",
        "/api/v1/advice-sets",
        "/api/v1/catalogues",
    ] {
        assert_eq!(
            app.get(path, &app.a.robot.token).await.status(),
            403,
            "{path}"
        );
    }
}

#[tokio::test]
async fn staff_tokens_are_refused_on_robot_routes() {
    let app = spawn_app().await;
    for token in [&app.admin.token, &app.therapist.token, &app.caregiver.token] {
        let r = app.upload(token, &session_log(&app.a.goal_id)).await;
        assert_eq!(r.status(), 403);
        let r = app
            .post(
                "/api/v1/robot/heartbeat",
                token,
                &json!({ "agent_version": "x" }),
            )
            .await;
        assert_eq!(r.status(), 403);
        assert_eq!(app.get("/api/v1/robot/me", token).await.status(), 403);
    }
    assert_eq!(app.count("session_logs").await, 0);
}

#[tokio::test]
async fn a_robot_reaches_only_its_own_patient() {
    let app = spawn_app().await;
    // B's robot cannot file a session under A's goal.
    let r = app
        .upload(&app.b.robot.token, &session_log(&app.a.goal_id))
        .await;
    assert_error(r, 422, "goal_id").await;
    // A's session cannot be read or overwritten by B's robot.
    let log = session_log(&app.a.goal_id);
    assert_eq!(app.upload(&app.a.robot.token, &log).await.status(), 201);
    let mut stolen = session_log(&app.b.goal_id);
    stolen["session_id"] = log["session_id"].clone();
    assert_eq!(app.upload(&app.b.robot.token, &stolen).await.status(), 409);
    assert_eq!(
        app.get(
            &format!("/api/v1/patients/{}/sessions", app.a.patient_id),
            &app.b.robot.token
        )
        .await
        .status(),
        403
    );
    let me: Value = app
        .get("/api/v1/robot/me", &app.b.robot.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(me["patient_id"], app.b.patient_id.as_str());
}

#[tokio::test]
async fn unknown_patient_ids_are_404_for_everyone() {
    let app = spawn_app().await;
    for token in [&app.admin.token, &app.therapist.token, &app.caregiver.token] {
        let r = app
            .get(&format!("/api/v1/patients/{}", uuid::Uuid::new_v4()), token)
            .await;
        assert_eq!(r.status(), 404);
    }
}

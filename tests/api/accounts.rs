//! Accounts an admin makes: the one-time password must be replaced at the first sign-in (API
//! and page), `POST /me/password`, and the creation and linking are history a patient's
//! therapists can read.
use robota_e2e::web::{cookie_client, hidden_csrf, submit_login};
use robota_e2e::{TestApp, assert_error, spawn_app};
use serde_json::{Value, json};

/// Creates a therapist through the admin API; returns its id and one-time password.
async fn admin_creates(app: &TestApp, username: &str) -> (String, String) {
    let r = app
        .post(
            "/api/v1/users",
            &app.admin.token,
            &json!({ "username": username, "role": "therapist" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["user"]["must_change_password"], true);
    (
        body["user"]["id"].as_str().unwrap().to_string(),
        body["password"].as_str().unwrap().to_string(),
    )
}

async fn login(app: &TestApp, body: Value) -> reqwest::Response {
    app.client
        .post(app.url("/api/v1/auth/login"))
        .json(&body)
        .send()
        .await
        .unwrap()
}

#[tokio::test]
async fn a_one_time_password_gets_no_token_until_the_user_sets_their_own() {
    let app = spawn_app().await;
    let (_, once) = admin_creates(&app, "nina").await;
    let e = assert_error(
        login(&app, json!({ "username": "nina", "password": once })).await,
        403,
        "new_password",
    )
    .await;
    assert_eq!(e.error, "password_change_required");
    for weak in ["short", "nina-is-my-name", "aaaaaaaaaaaaaaaa", &once] {
        let r = login(
            &app,
            json!({ "username": "nina", "password": once, "new_password": weak }),
        )
        .await;
        assert_error(r, 422, "new_password").await;
    }
    let own = "tulips by the canal";
    let r = login(
        &app,
        json!({ "username": "nina", "password": once, "new_password": own }),
    )
    .await;
    assert_eq!(r.status(), 201);
    let token = r.json::<Value>().await.unwrap()["token"]
        .as_str()
        .unwrap()
        .to_string();
    let me: Value = app.get("/api/v1/me", &token).await.json().await.unwrap();
    assert_eq!(me["must_change_password"], false);
    assert_eq!(app.get("/api/v1/patients", &token).await.status(), 200);
    // The password the admin saw is gone.
    let r = login(&app, json!({ "username": "nina", "password": once })).await;
    assert_eq!(r.status(), 401);
    let r = login(&app, json!({ "username": "nina", "password": own })).await;
    assert_eq!(r.status(), 201);
}

#[tokio::test]
async fn a_token_of_a_user_holding_a_one_time_password_reaches_only_their_account() {
    let app = spawn_app().await;
    let (id, once) = admin_creates(&app, "nina").await;
    // A token made beside the API (the command line's create-token).
    let mut conn = app.pool.acquire().await.unwrap();
    let token = server::service::users::issue_token(&mut conn, id.parse().unwrap(), "cli")
        .await
        .unwrap()
        .token;
    drop(conn);
    let e = assert_error(
        app.get("/api/v1/patients", &token).await,
        403,
        "new_password",
    )
    .await;
    assert_eq!(e.error, "password_change_required");
    let me: Value = app.get("/api/v1/me", &token).await.json().await.unwrap();
    assert_eq!(me["must_change_password"], true);
    let r = app
        .post(
            "/api/v1/me/password",
            &token,
            &json!({ "current": once, "new": "tulips by the canal" }),
        )
        .await;
    assert_eq!(r.status(), 204);
    assert_eq!(app.get("/api/v1/patients", &token).await.status(), 200);
}

#[tokio::test]
async fn me_password_checks_the_current_password_and_the_rules() {
    let app = spawn_app().await;
    let t = &app.therapist;
    let r = app
        .post(
            "/api/v1/me/password",
            &t.token,
            &json!({ "current": "not it", "new": "tulips by the canal" }),
        )
        .await;
    assert_error(r, 422, "current").await;
    let r = app
        .post(
            "/api/v1/me/password",
            &t.token,
            &json!({ "current": t.password, "new": "too short" }),
        )
        .await;
    assert_error(r, 422, "new").await;
    let r = app
        .post(
            "/api/v1/me/password",
            &t.token,
            &json!({ "current": t.password, "new": "tulips by the canal" }),
        )
        .await;
    assert_eq!(r.status(), 204);
    let r = login(
        &app,
        json!({ "username": "therapist", "password": t.password }),
    )
    .await;
    assert_eq!(r.status(), 401);
    let r = login(
        &app,
        json!({ "username": "therapist", "password": "tulips by the canal" }),
    )
    .await;
    assert_eq!(r.status(), 201);
}

#[tokio::test]
async fn a_patients_therapists_see_who_was_created_and_linked_to_them() {
    let app = spawn_app().await;
    let (id, _) = admin_creates(&app, "nina").await;
    let patient = format!("/api/v1/patients/{}", app.a.patient_id);
    let r = app
        .post(
            &format!("{patient}/staff"),
            &app.admin.token,
            &json!({ "user_id": id }),
        )
        .await;
    assert_eq!(r.status(), 200);
    let history = format!("{patient}/staff/history");
    let r = app.get(&history, &app.therapist.token).await;
    assert_eq!(r.status(), 200);
    let rows: Vec<Value> = r.json().await.unwrap();
    let has = |action: &str, entity: &str| {
        rows.iter().any(|r| {
            r["action"] == action
                && r["entity"] == entity
                && r["entity_id"] == id.as_str()
                && r["actor_id"] == app.admin.user_id.as_str()
        })
    };
    assert!(has("link", "patient_staff"), "{rows:?}");
    assert!(has("create", "user"), "{rows:?}");
    assert_eq!(rows.len(), 2, "{rows:?}");
    // Another patient's therapist learns nothing; the admin sees it too.
    assert_eq!(
        app.get(&history, &app.other_therapist.token).await.status(),
        404
    );
    assert_eq!(app.get(&history, &app.admin.token).await.status(), 200);
}

#[tokio::test]
async fn signing_in_with_a_one_time_password_leads_to_the_password_form_first() {
    let app = spawn_app().await;
    let (_, once) = admin_creates(&app, "nina").await;
    let browser = cookie_client();
    let (_, r) = submit_login(&browser, &app.base, "nina", &once).await;
    assert_eq!(r.status(), 303);
    assert_eq!(r.headers()["location"], "/password");
    let r = browser.get(app.url("/patients")).send().await.unwrap();
    assert_eq!(r.status(), 303);
    assert_eq!(r.headers()["location"], "/password");
    let page = browser.get(app.url("/password")).send().await.unwrap();
    assert_eq!(page.status(), 200);
    let csrf = hidden_csrf(&page.text().await.unwrap());
    let post = |new: &'static str, confirm: &'static str| {
        browser
            .post(app.url("/password"))
            .form(&[
                ("csrf", csrf.as_str()),
                ("current", once.as_str()),
                ("new", new),
                ("confirm", confirm),
            ])
            .send()
    };
    let r = post("tulips by the canal", "tulips by the canal!")
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let r = post("short", "short").await.unwrap();
    assert_eq!(r.status(), 422);
    assert!(r.text().await.unwrap().contains("12-128 characters"));
    let r = post("tulips by the canal", "tulips by the canal")
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    assert_eq!(r.headers()["location"], "/patients");
    let r = browser.get(app.url("/patients")).send().await.unwrap();
    assert_eq!(r.status(), 200);
}

/// What a page answers a signed-in client: 200, or 303 to /login once its session ended.
async fn patients_page(app: &TestApp, client: &reqwest::Client) -> (u16, String) {
    let r = client.get(app.url("/patients")).send().await.unwrap();
    let status = r.status().as_u16();
    let to = r
        .headers()
        .get("location")
        .and_then(|l| l.to_str().ok())
        .unwrap_or_default()
        .to_string();
    (status, to)
}

/// A changed password signs its user out everywhere else: whoever had the old password (a
/// forgotten browser at the clinic, a thief) loses the session it opened.
#[tokio::test]
async fn changing_a_password_ends_the_users_other_sessions() {
    let app = spawn_app().await;
    let t = &app.therapist;
    let here = robota_e2e::web::signed_in(&app.base, "therapist", &t.password).await;
    let elsewhere = robota_e2e::web::signed_in(&app.base, "therapist", &t.password).await;
    let html = here
        .get(app.url("/password"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let new = "tulips by the canal";
    let r = here
        .post(app.url("/password"))
        .form(&[
            ("csrf", hidden_csrf(&html).as_str()),
            ("current", t.password.as_str()),
            ("new", new),
            ("confirm", new),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303, "{}", r.text().await.unwrap());
    assert_eq!(
        patients_page(&app, &here).await.0,
        200,
        "this session stays"
    );
    assert_eq!(
        patients_page(&app, &elsewhere).await,
        (303, "/login".to_string()),
        "the other session ended"
    );

    // Through the API (token auth): every browser session of the user ends.
    let browser = robota_e2e::web::signed_in(&app.base, "therapist", new).await;
    let r = app
        .post(
            "/api/v1/me/password",
            &t.token,
            &json!({ "current": new, "new": "herons over the polder" }),
        )
        .await;
    assert!(r.status().is_success(), "{}", r.status());
    assert_eq!(patients_page(&app, &browser).await.0, 303);
    assert_eq!(patients_page(&app, &here).await.0, 303);
}

/// A wrong current password is a guess: a stolen session cannot try passwords at
/// `/me/password` faster than at the sign-in (the same limits, 5 per address and user).
#[tokio::test]
async fn guessing_the_current_password_is_limited_like_signing_in() {
    let app = spawn_app().await;
    let t = &app.therapist;
    for i in 0..5 {
        let r = app
            .post(
                "/api/v1/me/password",
                &t.token,
                &json!({ "current": format!("guess number {i}"), "new": "tulips by the canal" }),
            )
            .await;
        assert_error(r, 422, "current").await;
    }
    let r = app
        .post(
            "/api/v1/me/password",
            &t.token,
            &json!({ "current": t.password, "new": "tulips by the canal" }),
        )
        .await;
    assert_eq!(
        r.status(),
        429,
        "the limit holds even for the right password"
    );
    // The sign-in shares the count.
    let r = login(
        &app,
        json!({ "username": "therapist", "password": t.password }),
    )
    .await;
    assert_eq!(r.status(), 429);
}

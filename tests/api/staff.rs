//! Staff accounts and tokens: /auth/login, /me, /tokens, /users.
use robota_e2e::{assert_error, spawn_app};
use serde_json::{Value, json};

#[tokio::test]
async fn login_with_password_gives_a_working_token() {
    let app = spawn_app().await;
    let r = app
        .client
        .post(app.url("/api/v1/auth/login"))
        .json(&json!({ "username": "therapist", "password": app.therapist.password, "token_name": "laptop" }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.unwrap();
    let token = body["token"].as_str().unwrap();
    assert!(token.starts_with("stf_"));
    let me: Value = app.get("/api/v1/me", token).await.json().await.unwrap();
    assert_eq!(me["username"], "therapist");
    assert_eq!(me["role"], "therapist");
}

#[tokio::test]
async fn wrong_password_is_401_and_repeated_failures_are_429() {
    let app = spawn_app().await;
    let attempt = |pw: &'static str| {
        app.client
            .post(app.url("/api/v1/auth/login"))
            .json(&json!({ "username": "caregiver", "password": pw }))
            .send()
    };
    for _ in 0..5 {
        assert_eq!(attempt("wrong").await.unwrap().status(), 401);
    }
    let r = attempt("wrong").await.unwrap();
    assert_eq!(r.status(), 429);
    assert_eq!(
        r.json::<protocol::ErrorBody>().await.unwrap().error,
        "too_many_requests"
    );
    // Even the right password waits out the window.
    let r = app
        .client
        .post(app.url("/api/v1/auth/login"))
        .json(&json!({ "username": "caregiver", "password": app.caregiver.password }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 429);
    // Another username from the same address is not blocked.
    let r = app
        .client
        .post(app.url("/api/v1/auth/login"))
        .json(&json!({ "username": "therapist", "password": app.therapist.password }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
}

#[tokio::test]
async fn tokens_can_be_created_listed_and_revoked() {
    let app = spawn_app().await;
    let r = app
        .post(
            "/api/v1/tokens",
            &app.caregiver.token,
            &json!({ "name": "script" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let new: Value = r.json().await.unwrap();
    let token = new["token"].as_str().unwrap().to_string();
    let id = new["id"].as_str().unwrap().to_string();
    let list: Vec<Value> = app
        .get("/api/v1/tokens", &token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(list.len(), 2);
    assert!(
        list.iter()
            .all(|t| t.get("token").is_none() && t.get("token_hash").is_none())
    );
    let r = app.delete(&format!("/api/v1/tokens/{id}"), &token).await;
    assert_eq!(r.status(), 204);
    assert_eq!(app.get("/api/v1/me", &token).await.status(), 401);
    assert_eq!(
        app.get("/api/v1/me", &app.caregiver.token).await.status(),
        200
    );
}

#[tokio::test]
async fn a_token_used_many_times_a_second_is_marked_used_once_per_refresh() {
    let app = spawn_app().await;
    let token = &app.caregiver.token;
    let marked = || async {
        sqlx::query_scalar::<_, Option<String>>(
            "SELECT t.last_used_at FROM api_tokens t JOIN users u ON u.id = t.user_id \
             WHERE u.username = 'caregiver' AND t.revoked_at IS NULL",
        )
        .fetch_one(&app.pool)
        .await
        .unwrap()
    };
    assert_eq!(app.get("/api/v1/me", token).await.status(), 200);
    let first = marked().await;
    assert!(first.is_some(), "a used token is marked used");
    // Used again at once: the same mark, no write.
    for _ in 0..5 {
        assert_eq!(app.get("/api/v1/me", token).await.status(), 200);
    }
    assert_eq!(marked().await, first);
    // A mark older than the refresh is renewed by the next use, and the token list shows it.
    let old = server::db::timestamp(time::OffsetDateTime::now_utc() - time::Duration::hours(1));
    sqlx::query(
        "UPDATE api_tokens SET last_used_at = $1 WHERE user_id = \
         (SELECT id FROM users WHERE username = 'caregiver')",
    )
    .bind(&old)
    .execute(&app.pool)
    .await
    .unwrap();
    let list: Vec<Value> = app.get("/api/v1/tokens", token).await.json().await.unwrap();
    let renewed = marked().await.expect("marked");
    assert!(renewed > old, "{renewed} after {old}");
    assert_eq!(list[0]["last_used_at"], renewed.as_str(), "{list:?}");
}

#[tokio::test]
async fn admin_creates_lists_and_disables_users() {
    let app = spawn_app().await;
    let r = app
        .post(
            "/api/v1/users",
            &app.admin.token,
            &json!({ "username": "New.Therapist", "role": "therapist", "display_name": "Nina" }),
        )
        .await;
    assert_eq!(r.status(), 201);
    let created: Value = r.json().await.unwrap();
    assert_eq!(created["user"]["username"], "new.therapist");
    let password = created["password"].as_str().unwrap();
    assert!(password.len() >= 16);
    let users: Vec<Value> = app
        .get("/api/v1/users", &app.admin.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(users.len(), 6);
    assert!(users.iter().all(|u| u.get("password_hash").is_none()));

    // The one-time password works once, to set the user's own; then the user is disabled and
    // can no longer use a token.
    let r = app
        .client
        .post(app.url("/api/v1/auth/login"))
        .json(&json!({ "username": "new.therapist", "password": password,
                       "new_password": "a long one of Nina's own" }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let token = r.json::<Value>().await.unwrap()["token"]
        .as_str()
        .unwrap()
        .to_string();
    let id = created["user"]["id"].as_str().unwrap();
    let r = app
        .patch(
            &format!("/api/v1/users/{id}"),
            &app.admin.token,
            &json!({ "disabled": true }),
        )
        .await;
    assert_eq!(r.status(), 200);
    assert_eq!(app.get("/api/v1/me", &token).await.status(), 401);
}

#[tokio::test]
async fn duplicate_username_and_bad_role_are_refused() {
    let app = spawn_app().await;
    let r = app
        .post(
            "/api/v1/users",
            &app.admin.token,
            &json!({ "username": "therapist", "role": "therapist" }),
        )
        .await;
    assert_error(r, 409, "username").await;
    let r = app
        .post(
            "/api/v1/users",
            &app.admin.token,
            &json!({ "username": "x-doc", "role": "doctor" }),
        )
        .await;
    assert_error(r, 400, "role").await;
}

#[tokio::test]
async fn disabling_a_user_ends_their_sessions_and_tokens_for_good() {
    let app = spawn_app().await;
    let browser = robota_e2e::web::cookie_client();
    let (_, r) =
        robota_e2e::web::submit_login(&browser, &app.base, "caregiver", &app.caregiver.password)
            .await;
    assert_eq!(r.status(), 303);
    assert_eq!(
        browser
            .get(app.url("/patients"))
            .send()
            .await
            .unwrap()
            .status(),
        200
    );
    let path = format!("/api/v1/users/{}", app.caregiver.user_id);
    for disabled in [true, false] {
        let r = app
            .patch(&path, &app.admin.token, &json!({ "disabled": disabled }))
            .await;
        assert_eq!(r.status(), 200);
    }
    // Re-enabled, the user signs in afresh: neither the old token nor the old cookie works.
    assert_eq!(
        app.get("/api/v1/me", &app.caregiver.token).await.status(),
        401
    );
    let r = browser.get(app.url("/patients")).send().await.unwrap();
    assert_eq!(r.status(), 303);
    assert_eq!(r.headers()["location"], "/login");
    let live: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM api_tokens WHERE user_id = $1 AND revoked_at IS NULL",
    )
    .bind(&app.caregiver.user_id)
    .fetch_one(&app.pool)
    .await
    .unwrap();
    assert_eq!(live, 0);
    let r = app
        .client
        .post(app.url("/api/v1/auth/login"))
        .json(&json!({ "username": "caregiver", "password": app.caregiver.password }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
}

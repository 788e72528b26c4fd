//! Browser-facing checks: CSRF on every form POST, session fixation, login brute force, and
//! the security headers on pages.
use robota_e2e::web::{cookie_client, hidden_csrf, submit_login};
use robota_e2e::{TestApp, spawn_app};
use serde_json::json;

fn session_cookie(r: &reqwest::Response) -> Option<String> {
    r.headers()
        .get_all("set-cookie")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .find(|v| v.starts_with("robota_session=") && !v.starts_with("robota_session=;"))
        .map(|v| v.split(';').next().unwrap().to_string())
}

/// Signs in through the form with `client`; returns the new session cookie (`name=value`).
pub async fn sign_in(
    app: &TestApp,
    client: &reqwest::Client,
    username: &str,
    password: &str,
) -> String {
    let (_, r) = submit_login(client, &app.base, username, password).await;
    assert_eq!(r.status(), 303, "login failed");
    session_cookie(&r).expect("a session cookie at login")
}

/// Rows in every table but the ones a refused request may legitimately touch.
async fn table_counts(app: &TestApp) -> Vec<(String, i64)> {
    let tables = robota_e2e::table_names(&app.pool).await;
    let mut out = Vec::new();
    for t in tables
        .into_iter()
        .filter(|t| !["audit_log", "web_sessions", "_sqlx_migrations"].contains(&t.as_str()))
    {
        out.push((t.clone(), robota_e2e::count_rows(&app.pool, &t).await));
    }
    out
}

#[tokio::test]
async fn every_form_post_without_the_csrf_token_is_refused_and_changes_nothing() {
    let app = spawn_app().await;
    let client = cookie_client();
    sign_in(&app, &client, "therapist", &app.therapist.password).await;
    let before = table_counts(&app).await;
    let posts: Vec<String> = crate::routes::pages_from_source()
        .into_iter()
        .filter(|(m, _)| m == "POST")
        .map(|(_, p)| p)
        .collect();
    assert!(
        posts.iter().any(|p| p == "/logout"),
        "found page forms: {posts:?}"
    );
    for template in &posts {
        let path = template
            .replace("{patient_id}", &app.a.patient_id)
            .replace("{goal_id}", &app.a.goal_id)
            .replace("{robot_id}", &app.a.robot.robot_id);
        let path = crate::matrix::fill_dummy(&path);
        // A form as the page would send it, minus the token; then with a wrong token.
        let fields = [
            ("status", "paused"),
            ("advice_set", "wrist_tension"),
            ("name", "x"),
            ("advice_text", "x"),
        ];
        for csrf in [None, Some("not-the-token")] {
            let mut form: Vec<(&str, &str)> = fields.to_vec();
            if let Some(c) = csrf {
                form.push(("csrf", c));
            }
            let r = client
                .post(app.url(&path))
                .form(&form)
                .send()
                .await
                .unwrap();
            let s = r.status().as_u16();
            assert!(
                (400..500).contains(&s),
                "POST {template} with csrf {csrf:?}: {s} (must be refused)"
            );
        }
    }
    // And nothing was written (the session still works: logout above was refused too).
    assert_eq!(before, table_counts(&app).await);
    let r = client.get(app.url("/patients")).send().await.unwrap();
    assert_eq!(r.status(), 200, "the session survived the refused logouts");
}

/// Signs in through the login form of a fresh browser session, with the right token and
/// password, sending these `Origin` and `Sec-Fetch-Site` headers.
async fn login_form_from(app: &TestApp, origin: &str, site: &str) -> reqwest::Response {
    let client = cookie_client();
    let page = client.get(app.url("/login")).send().await.unwrap();
    let csrf = hidden_csrf(&page.text().await.unwrap());
    client
        .post(app.url("/login"))
        .header("origin", origin)
        .header("sec-fetch-site", site)
        .form(&[
            ("username", app.therapist.username.as_str()),
            ("password", app.therapist.password.as_str()),
            ("csrf", &csrf),
        ])
        .send()
        .await
        .unwrap()
}

#[tokio::test]
async fn a_form_post_from_another_site_is_refused_even_with_the_token() {
    let app = spawn_app().await;
    // A named other origin; a sandboxed or no-referrer page elsewhere (`null`, cross-site).
    for (origin, site) in [
        ("https://evil.example", "cross-site"),
        ("null", "cross-site"),
    ] {
        let r = login_form_from(&app, origin, site).await;
        assert_eq!(r.status(), 403, "{origin}");
        assert!(session_cookie(&r).is_none(), "no session from {origin}");
    }
    // Our own pages; `Origin: null` is what a browser sends under our no-referrer policy.
    for origin in [app.base.as_str(), "null"] {
        let r = login_form_from(&app, origin, "same-origin").await;
        assert_eq!(r.status(), 303, "{origin} signs in");
    }
}

#[tokio::test]
async fn a_planted_session_id_is_replaced_at_login_and_never_authenticates() {
    let app = spawn_app().await;
    let planted = "robota_session=attacker-chosen-value-0123456789abcdef";
    let client = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let page = client
        .get(app.url("/login"))
        .header("cookie", planted)
        .send()
        .await
        .unwrap();
    let login_csrf = page
        .headers()
        .get_all("set-cookie")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .find(|v| v.starts_with("robota_login_csrf="))
        .map(|v| v.split(';').next().unwrap().to_string())
        .expect("login csrf cookie");
    let csrf = hidden_csrf(&page.text().await.unwrap());
    let r = client
        .post(app.url("/login"))
        .header("cookie", format!("{planted}; {login_csrf}"))
        .form(&[
            ("username", "therapist"),
            ("password", app.therapist.password.as_str()),
            ("csrf", csrf.as_str()),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    let fresh = session_cookie(&r).expect("a new session cookie");
    assert_ne!(fresh, planted);
    // The planted value still leads nowhere; the fresh one works.
    let r = client
        .get(app.url("/patients"))
        .header("cookie", planted)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    let r = client
        .get(app.url("/patients"))
        .header("cookie", &fresh)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    // Stored hashed: the cookie value is not a key in the table.
    let value = fresh.split_once('=').unwrap().1;
    let rows: i64 =
        sqlx::query_scalar("SELECT COUNT(*) FROM web_sessions WHERE id = $1 OR id = $2")
            .bind(value)
            .bind(value)
            .fetch_one(&app.pool)
            .await
            .unwrap_or(0);
    assert_eq!(rows, 0, "session ids are stored hashed");
}

#[tokio::test]
async fn api_login_is_limited_after_five_failures_even_with_the_right_password() {
    let app = spawn_app().await;
    let login = |password: String| {
        let app = &app;
        async move {
            app.client
                .post(app.url("/api/v1/auth/login"))
                .json(&json!({ "username": "therapist", "password": password }))
                .send()
                .await
                .unwrap()
                .status()
                .as_u16()
        }
    };
    for i in 0..5 {
        assert_eq!(login(format!("guess-{i}")).await, 401);
    }
    assert_eq!(login("guess-5".into()).await, 429);
    // Locked out: the right password does not get through during the window either.
    assert_eq!(login(app.therapist.password.clone()).await, 429);
    // Another account from the same address is not locked by this one's failures.
    let r = app
        .client
        .post(app.url("/api/v1/auth/login"))
        .json(&json!({ "username": "caregiver", "password": app.caregiver.password }))
        .send()
        .await
        .unwrap();
    assert!(r.status().is_success(), "{}", r.status());
}

#[tokio::test]
async fn a_thousand_guesses_get_no_further_than_five() {
    let app = spawn_app_with_fast_limit().await;
    let mut refused = 0;
    for i in 0..1000 {
        let s = app
            .client
            .post(app.url("/api/v1/auth/login"))
            .json(&json!({ "username": "admin", "password": format!("p{i}") }))
            .send()
            .await
            .unwrap()
            .status()
            .as_u16();
        assert!(s == 401 || s == 429, "{s}");
        if s == 429 {
            refused += 1;
        }
    }
    assert_eq!(refused, 995, "only the first five guesses are checked");
}

/// Statuses of one wrong-password API login per (local address, username), all sent at once.
async fn wrong_logins(app: &TestApp, attempts: Vec<(std::net::IpAddr, String)>) -> Vec<u16> {
    let mut set = tokio::task::JoinSet::new();
    for (i, (from, username)) in attempts.into_iter().enumerate() {
        let client = reqwest::Client::builder()
            .local_address(from)
            .build()
            .expect("client");
        let url = app.url("/api/v1/auth/login");
        set.spawn(async move {
            client
                .post(url)
                .json(&json!({ "username": username, "password": format!("wrong-{i}") }))
                .send()
                .await
                .expect("login answered")
                .status()
                .as_u16()
        });
    }
    let mut statuses = set.join_all().await;
    statuses.sort_unstable();
    statuses
}

fn checked(statuses: &[u16]) -> usize {
    assert!(
        statuses.iter().all(|s| *s == 401 || *s == 429),
        "{statuses:?}"
    );
    statuses.iter().filter(|s| **s == 401).count()
}

#[tokio::test]
async fn forty_simultaneous_wrong_passwords_get_only_five_checked() {
    let app = spawn_app_with_fast_limit().await;
    let local = "127.0.0.1".parse().unwrap();
    let statuses = wrong_logins(&app, vec![(local, "therapist".to_string()); 40]).await;
    assert_eq!(checked(&statuses), 5, "{statuses:?}");
}

#[tokio::test]
async fn ten_addresses_at_one_username_share_its_limit() {
    let app = spawn_app_with_fast_limit().await;
    let attempts = (1..=10)
        .flat_map(|a| {
            let from: std::net::IpAddr = format!("127.0.0.{a}").parse().unwrap();
            (0..5).map(move |_| (from, "admin".to_string()))
        })
        .collect();
    let statuses = wrong_logins(&app, attempts).await;
    assert_eq!(
        checked(&statuses),
        10,
        "the per-username limit (default 10) holds"
    );
}

#[tokio::test]
async fn one_address_spraying_usernames_is_limited_across_them() {
    let app = spawn_app_with_fast_limit().await;
    let local: std::net::IpAddr = "127.0.0.1".parse().unwrap();
    let mut attempts: Vec<_> = (0..28).map(|i| (local, format!("nobody-{i}"))).collect();
    for user in ["admin", "therapist", "caregiver", "other_therapist"] {
        attempts.push((local, user.to_string()));
    }
    let statuses = wrong_logins(&app, attempts).await;
    assert_eq!(
        checked(&statuses),
        20,
        "the per-address limit (default 20) holds"
    );
}

async fn spawn_app_with_fast_limit() -> TestApp {
    robota_e2e::spawn_app_with(|c| {
        c.login_max_failures = 5;
        c.login_window_s = 3600;
    })
    .await
}

fn assert_page_headers(path: &str, r: &reqwest::Response) {
    let h = r.headers();
    let get = |k: &str| {
        h.get(k)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string()
    };
    let csp = get("content-security-policy");
    assert!(csp.contains("script-src 'self'"), "{path}: CSP {csp}");
    let script = csp
        .split(';')
        .find(|d| d.trim().starts_with("script-src"))
        .unwrap_or("");
    assert!(
        !script.contains("unsafe-inline") && !script.contains("unsafe-eval"),
        "{path}: {script}"
    );
    assert!(csp.contains("frame-ancestors 'none'"), "{path}: {csp}");
    assert!(
        csp.contains("object-src 'none'") && csp.contains("base-uri 'none'"),
        "{path}: {csp}"
    );
    assert_eq!(get("x-frame-options"), "DENY", "{path}");
    assert_eq!(get("x-content-type-options"), "nosniff", "{path}");
    assert_eq!(get("referrer-policy"), "no-referrer", "{path}");
    if get("content-type").starts_with("text/html") {
        assert_eq!(get("cache-control"), "no-store", "{path}");
    }
}

#[tokio::test]
async fn every_page_carries_the_security_headers_and_no_inline_script() {
    let app = spawn_app().await;
    let client = cookie_client();
    // Signed out: the login page, a redirect, an error page.
    for path in ["/login", "/patients", "/no-such-page"] {
        let r = client.get(app.url(path)).send().await.unwrap();
        assert_page_headers(path, &r);
    }
    sign_in(&app, &client, "therapist", &app.therapist.password).await;
    let gets: Vec<String> = crate::routes::pages_from_source()
        .into_iter()
        .filter(|(m, p)| m == "GET" && !p.starts_with("/metrics"))
        .map(|(_, p)| p)
        .collect();
    for template in gets {
        let path = template
            .replace("{patient_id}", &app.a.patient_id)
            .replace("{goal_id}", &app.a.goal_id)
            .replace("{robot_id}", &app.a.robot.robot_id);
        let path = crate::matrix::fill_dummy(&path);
        let r = client.get(app.url(&path)).send().await.unwrap();
        assert_page_headers(&path, &r);
        let html = r.text().await.unwrap();
        // CSP forbids inline script; the pages must not need it (external `src` only).
        let mut rest = html.as_str();
        while let Some(at) = rest.find("<script") {
            let tag_end = rest[at..].find('>').map_or(rest.len(), |e| at + e);
            assert!(
                rest[at..tag_end].contains("src="),
                "{path}: inline <script>"
            );
            rest = &rest[tag_end..];
        }
        for attr in [
            " onclick=",
            " onload=",
            " onsubmit=",
            " onchange=",
            "javascript:",
        ] {
            assert!(!html.contains(attr), "{path}: inline handler {attr}");
        }
    }
}

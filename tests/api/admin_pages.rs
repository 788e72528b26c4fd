//! The admin pages (`/admin/users`, `/admin/robots`, `/admin/audit`), the 403 page that keeps
//! the navigation, the favicon and the patient list's labels: over HTTP with a cookie session.
use robota_e2e::web::{hidden_csrf, signed_in, submit_login};
use robota_e2e::{TestApp, spawn_app};

async fn page(client: &reqwest::Client, app: &TestApp, path: &str) -> (u16, String) {
    let r = client.get(app.url(path)).send().await.unwrap();
    (r.status().as_u16(), r.text().await.unwrap())
}

async fn admin(app: &TestApp) -> (reqwest::Client, String) {
    let client = signed_in(&app.base, "admin", &app.admin.password).await;
    let (_, html) = page(&client, app, "/admin/users").await;
    let csrf = hidden_csrf(&html);
    (client, csrf)
}

async fn post(
    client: &reqwest::Client,
    app: &TestApp,
    path: &str,
    form: &[(&str, &str)],
) -> reqwest::Response {
    client.post(app.url(path)).form(form).send().await.unwrap()
}

/// The one-time password shown on a password page.
fn shown_password(html: &str) -> String {
    let key = "id=\"one-time-password\" class=\"token\" readonly value=\"";
    let at = html.find(key).expect("a one-time password") + key.len();
    html[at..].split('"').next().unwrap().to_string()
}

#[tokio::test]
async fn admin_pages_are_403_for_staff_with_the_navigation_kept() {
    let app = spawn_app().await;
    for (who, password) in [
        ("therapist", &app.therapist.password),
        ("caregiver", &app.caregiver.password),
    ] {
        let client = signed_in(&app.base, who, password).await;
        for path in ["/admin/users", "/admin/robots", "/admin/audit"] {
            let (status, html) = page(&client, &app, path).await;
            assert_eq!(status, 403, "{who} {path}");
            assert!(html.contains("403 · Forbidden"), "{who} {path}");
            assert!(
                html.contains("action=\"/logout\""),
                "{who} {path}: sign-out kept"
            );
            assert!(
                html.contains("<a href=\"/patients\">Patients</a>"),
                "{who} {path}: navigation kept"
            );
            assert!(
                !html.contains("href=\"/admin/users\""),
                "{who}: no admin links"
            );
        }
        let csrf = hidden_csrf(&page(&client, &app, "/patients").await.1);
        let r = post(
            &client,
            &app,
            "/admin/users",
            &[("csrf", &csrf), ("username", "x"), ("role", "admin")],
        )
        .await;
        assert_eq!(r.status(), 403, "{who} cannot create users");
    }
    assert_eq!(app.count("users").await, 5, "nothing was created");
    // Signed out: the sign-in page, as for every page.
    let r = robota_e2e::web::cookie_client()
        .get(app.url("/admin/users"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    // A 404 keeps the navigation too.
    let client = signed_in(&app.base, "caregiver", &app.caregiver.password).await;
    let (status, html) = page(&client, &app, &format!("/patients/{}", app.b.patient_id)).await;
    assert_eq!(status, 404);
    assert!(html.contains("action=\"/logout\""));
}

#[tokio::test]
async fn the_admin_navigation_links_the_admin_pages() {
    let app = spawn_app().await;
    let (client, _) = admin(&app).await;
    let (_, html) = page(&client, &app, "/patients").await;
    for link in ["/admin/users", "/admin/robots", "/admin/audit"] {
        assert!(html.contains(&format!("href=\"{link}\"")), "{link}");
    }
}

#[tokio::test]
async fn an_admin_adds_a_user_who_must_replace_the_one_time_password() {
    let app = spawn_app().await;
    let (client, csrf) = admin(&app).await;
    let r = post(
        &client,
        &app,
        "/admin/users",
        &[
            ("csrf", &csrf),
            ("username", "nina"),
            ("display_name", "Nina de Boer"),
            ("role", "caregiver"),
        ],
    )
    .await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["cache-control"], "no-store");
    let html = r.text().await.unwrap();
    assert!(html.contains("Nina de Boer added"));
    let password = shown_password(&html);
    assert!(password.len() >= 12);
    let (_, list) = page(&client, &app, "/admin/users").await;
    assert!(list.contains("Nina de Boer") && list.contains("one-time password"));
    let nina = robota_e2e::web::cookie_client();
    let (_, r) = submit_login(&nina, &app.base, "nina", &password).await;
    assert_eq!(r.status(), 303);
    assert_eq!(
        r.headers()["location"],
        "/password",
        "the one-time password must be replaced"
    );

    // A taken username is named beside its field, the form keeps what was typed.
    let r = post(
        &client,
        &app,
        "/admin/users",
        &[
            ("csrf", &csrf),
            ("username", "nina"),
            ("display_name", "Another Nina"),
            ("role", "therapist"),
        ],
    )
    .await;
    assert_eq!(r.status(), 422);
    let html = r.text().await.unwrap();
    assert!(html.contains("that username is taken"), "{html}");
    assert!(html.contains("value=\"Another Nina\""));
    assert_eq!(app.count("users").await, 6);
}

#[tokio::test]
async fn an_admin_disables_enables_and_resets_a_user() {
    let app = spawn_app().await;
    let (client, csrf) = admin(&app).await;
    let me = format!("/api/v1/patients/{}", app.a.patient_id);
    assert_eq!(app.get(&me, &app.caregiver.token).await.status(), 200);
    let r = post(
        &client,
        &app,
        &format!("/admin/users/{}/disable", app.caregiver.user_id),
        &[("csrf", &csrf)],
    )
    .await;
    assert_eq!(r.status(), 303);
    assert_eq!(
        app.get(&me, &app.caregiver.token).await.status(),
        401,
        "disabled: tokens stop"
    );
    let (_, html) = page(&client, &app, "/admin/users").await;
    let row = html
        .split("data-user=\"caregiver\"")
        .nth(1)
        .unwrap()
        .split("</tr>")
        .next()
        .unwrap();
    assert!(
        row.contains(">disabled<") && row.contains("/enable"),
        "{row}"
    );
    post(
        &client,
        &app,
        &format!("/admin/users/{}/enable", app.caregiver.user_id),
        &[("csrf", &csrf)],
    )
    .await;
    let (_, html) = page(&client, &app, "/admin/users").await;
    let row = html
        .split("data-user=\"caregiver\"")
        .nth(1)
        .unwrap()
        .split("</tr>")
        .next()
        .unwrap();
    assert!(row.contains(">active<"), "{row}");

    // Reset: the old password stops working, the new one must be replaced at sign-in.
    let therapist = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let r = post(
        &client,
        &app,
        &format!("/admin/users/{}/reset-password", app.therapist.user_id),
        &[("csrf", &csrf)],
    )
    .await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["cache-control"], "no-store");
    let password = shown_password(&r.text().await.unwrap());
    assert_eq!(
        therapist
            .get(app.url("/patients"))
            .send()
            .await
            .unwrap()
            .status(),
        303,
        "the therapist's open session ended"
    );
    let fresh = robota_e2e::web::cookie_client();
    let (_, r) = submit_login(&fresh, &app.base, "therapist", &app.therapist.password).await;
    assert_eq!(r.status(), 401);
    let (_, r) = submit_login(&fresh, &app.base, "therapist", &password).await;
    assert_eq!(r.headers()["location"], "/password");
    let audited: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM audit_log WHERE action = 'reset_password' AND entity_id = $1",
    )
    .bind(&app.therapist.user_id)
    .fetch_one(&app.pool)
    .await
    .unwrap();
    assert_eq!(audited, 1);

    // The API does the same, for admins only, never on oneself.
    let path = format!("/api/v1/users/{}/reset-password", app.caregiver.user_id);
    let r = app
        .post(&path, &app.admin.token, &serde_json::json!({}))
        .await;
    assert_eq!(r.status(), 200);
    let body: serde_json::Value = r.json().await.unwrap();
    assert!(body["password"].as_str().unwrap().len() >= 12);
    assert_eq!(body["user"]["must_change_password"], true);
    robota_e2e::assert_error(
        app.post(&path, &app.other_caregiver.token, &serde_json::json!({}))
            .await,
        403,
        None,
    )
    .await;
    let own = format!("/api/v1/users/{}/reset-password", app.admin.user_id);
    robota_e2e::assert_error(
        app.post(&own, &app.admin.token, &serde_json::json!({}))
            .await,
        422,
        "user_id",
    )
    .await;
    // No disable or reset button on one's own row.
    let (_, html) = page(&client, &app, "/admin/users").await;
    let row = html
        .split("data-user=\"admin\"")
        .nth(1)
        .unwrap()
        .split("</tr>")
        .next()
        .unwrap();
    assert!(
        !row.contains("reset-password") && !row.contains("/disable"),
        "{row}"
    );
}

#[tokio::test]
async fn an_admin_links_and_unlinks_staff_and_patients() {
    let app = spawn_app().await;
    let (client, csrf) = admin(&app).await;
    let patient_a = format!("/api/v1/patients/{}", app.a.patient_id);
    assert_eq!(
        app.get(&patient_a, &app.other_caregiver.token)
            .await
            .status(),
        404
    );
    let link = [
        ("csrf", csrf.as_str()),
        ("patient_id", app.a.patient_id.as_str()),
        ("user_id", app.other_caregiver.user_id.as_str()),
    ];
    let r = post(&client, &app, "/admin/links", &link).await;
    assert_eq!(r.status(), 303);
    assert_eq!(
        app.get(&patient_a, &app.other_caregiver.token)
            .await
            .status(),
        200
    );
    let (_, html) = page(&client, &app, "/admin/users").await;
    let row = html
        .split("data-user=\"other-caregiver\"")
        .nth(1)
        .unwrap()
        .split("</tr>")
        .next()
        .unwrap();
    assert!(
        row.contains("Patient A") && row.contains("Patient B"),
        "{row}"
    );
    let r = post(&client, &app, "/admin/links/remove", &link).await;
    assert_eq!(r.status(), 303);
    assert_eq!(
        app.get(&patient_a, &app.other_caregiver.token)
            .await
            .status(),
        404
    );

    // Nothing chosen: named beside the field; an admin is never linked.
    let r = post(
        &client,
        &app,
        "/admin/links",
        &[
            ("csrf", &csrf),
            ("patient_id", ""),
            ("user_id", &app.caregiver.user_id),
        ],
    )
    .await;
    assert_eq!(r.status(), 422);
    assert!(r.text().await.unwrap().contains("choose a patient"));
    let r = post(
        &client,
        &app,
        "/admin/links",
        &[
            ("csrf", &csrf),
            ("patient_id", &app.a.patient_id),
            ("user_id", &app.admin.user_id),
        ],
    )
    .await;
    assert_eq!(r.status(), 422);
    assert!(
        r.text()
            .await
            .unwrap()
            .contains("admins are not linked to patients")
    );
    let r = post(
        &client,
        &app,
        "/admin/links",
        &[
            ("csrf", "forged"),
            ("patient_id", &app.a.patient_id),
            ("user_id", &app.other_caregiver.user_id),
        ],
    )
    .await;
    assert_eq!(r.status(), 403);
    assert_eq!(
        app.get(&patient_a, &app.other_caregiver.token)
            .await
            .status(),
        404
    );
}

#[tokio::test]
async fn the_robots_page_lists_every_robot_with_patient_contact_and_plan() {
    let app = spawn_app().await;
    let (client, _) = admin(&app).await;
    let (_, html) = page(&client, &app, "/admin/robots").await;
    let row = |html: &str, id: &str| {
        html.split(&format!("data-robot=\"{id}\""))
            .nth(1)
            .unwrap()
            .split("</tr>")
            .next()
            .unwrap()
            .to_string()
    };
    let a = row(&html, &app.a.robot.robot_id);
    assert!(
        a.contains("Patient A") && a.contains("never") && a.contains("never fetched"),
        "{a}"
    );
    assert!(row(&html, &app.b.robot.robot_id).contains("Patient B"));
    // The robot fetches its plan: last contact and the plan version it runs appear.
    let plan: serde_json::Value = app
        .get("/api/v1/robot/plan", &app.a.robot.token)
        .await
        .json()
        .await
        .unwrap();
    let version = plan["plan_version"].as_i64().unwrap();
    let (_, html) = page(&client, &app, "/admin/robots").await;
    let a = row(&html, &app.a.robot.robot_id);
    assert!(
        a.contains(&format!("version {version}")) && a.contains("up to date"),
        "{a}"
    );
    assert!(
        a.contains(" UTC"),
        "the last contact time, with its zone: {a}"
    );
    assert!(a.contains(">online<"), "{a}");
}

#[tokio::test]
async fn the_audit_page_filters_by_actor_patient_action_and_days_and_pages() {
    let app = spawn_app().await;
    for _ in 0..55 {
        app.get(
            &format!("/api/v1/patients/{}", app.a.patient_id),
            &app.therapist.token,
        )
        .await;
    }
    app.get(
        &format!("/api/v1/patients/{}", app.b.patient_id),
        &app.other_therapist.token,
    )
    .await;
    let (client, _) = admin(&app).await;
    let today = time::OffsetDateTime::now_utc().date().to_string();
    let base = format!(
        "/admin/audit?actor_id={}&patient_id={}&action=read&from={today}&to={today}",
        app.therapist.user_id, app.a.patient_id
    );
    let (status, html) = page(&client, &app, &base).await;
    assert_eq!(status, 200);
    let rows = |html: &str| {
        html.split("<tbody>")
            .nth(1)
            .map_or(0, |b| b.matches("<tr>").count())
    };
    assert_eq!(rows(&html), 50, "a page holds 50");
    assert!(
        html.contains("Therapist (therapist)") || html.contains("therapist (therapist)"),
        "actors by name"
    );
    assert!(!html.contains("other-therapist (therapist)</td>"));
    assert!(html.contains(">read<") && html.contains("Patient A</a>"));
    assert!(html.contains("rel=\"next\""));
    let next = html
        .split("rel=\"next\" href=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .replace("&#38;", "&")
        .replace("&amp;", "&");
    assert!(
        next.contains("action=read") && next.contains("page=2"),
        "{next}"
    );
    let (_, html) = page(&client, &app, &next).await;
    assert_eq!(rows(&html), 5, "the rest on page 2 ({next})");
    assert!(html.contains("rel=\"prev\"") && !html.contains("rel=\"next\""));
    // Another day: nothing.
    let (_, html) = page(&client, &app, "/admin/audit?from=2001-01-01&to=2001-01-02").await;
    assert!(html.contains("No entry matches"));
    // A bad day is named beside its field.
    let (status, html) = page(&client, &app, "/admin/audit?from=2026-13-01").await;
    assert_eq!(status, 422);
    assert!(html.contains("a day is written YYYY-MM-DD"));
    // The API filters the same way.
    let r = app
        .get(
            &format!(
                "/api/v1/audit?actor_id={}&action=read&limit=500",
                app.other_therapist.user_id
            ),
            &app.admin.token,
        )
        .await;
    let entries: Vec<serde_json::Value> = r.json().await.unwrap();
    assert_eq!(entries.len(), 1);
    assert_eq!(entries[0]["patient_id"], app.b.patient_id.as_str());
    robota_e2e::assert_error(
        app.get("/api/v1/audit?action=nope", &app.admin.token).await,
        422,
        "action",
    )
    .await;
    robota_e2e::assert_error(
        app.get("/api/v1/audit?action=nope", &app.therapist.token)
            .await,
        403,
        None,
    )
    .await;
}

#[tokio::test]
async fn pages_link_a_favicon_that_is_served() {
    let app = spawn_app().await;
    let (client, _) = admin(&app).await;
    let (_, html) = page(&client, &app, "/patients").await;
    assert!(html.contains("rel=\"icon\" href=\"/static/favicon.svg\""));
    let r = app.get_anonymous("/static/favicon.svg").await;
    assert_eq!(r.status(), 200);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("image/svg+xml")
    );
    let r = app.get_anonymous("/favicon.ico").await;
    assert_eq!(r.status(), 308);
    assert_eq!(r.headers()["location"], "/static/favicon.svg");
}

#[tokio::test]
async fn the_patient_list_labels_every_cell_for_narrow_screens() {
    let app = spawn_app().await;
    let client = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let (_, html) = page(&client, &app, "/patients").await;
    let row = html
        .split("<tbody>")
        .nth(1)
        .unwrap()
        .split("</tr>")
        .next()
        .unwrap();
    for label in ["Patient", "Robots", "Last session", "Last 7 days"] {
        assert!(
            row.contains(&format!("data-label=\"{label}\"")),
            "{label}: {row}"
        );
    }
    let css = app
        .get_anonymous("/static/style.css")
        .await
        .text()
        .await
        .unwrap();
    assert!(css.contains("td[data-label]::before"));
}

//! The browser path: login with CSRF and cookie session, patient pages, HTML errors.
use robota_e2e::web::{cookie_client, hidden_csrf, submit_login};
use robota_e2e::{TestApp, spawn_app};

fn set_cookie(r: &reqwest::Response, name: &str) -> Option<String> {
    r.headers()
        .get_all("set-cookie")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .find(|v| v.starts_with(&format!("{name}=")))
        .map(str::to_owned)
}

/// Signs in through the login form; returns the client and the session cookie header.
async fn sign_in(app: &TestApp, username: &str, password: &str) -> (reqwest::Client, String) {
    let client = cookie_client();
    let (_, r) = submit_login(&client, &app.base, username, password).await;
    assert_eq!(r.status(), 303);
    assert_eq!(r.headers()["location"], "/patients");
    let cookie = set_cookie(&r, "robota_session").expect("session cookie");
    (client, cookie)
}

#[tokio::test]
async fn login_sets_a_strict_http_only_session_cookie_and_shows_patients() {
    let app = spawn_app().await;
    let (client, cookie) = sign_in(&app, "therapist", &app.therapist.password).await;
    assert!(cookie.contains("HttpOnly"), "{cookie}");
    assert!(cookie.contains("SameSite=Strict"), "{cookie}");
    assert!(
        !cookie.contains("Secure"),
        "plain http on 127.0.0.1: {cookie}"
    );
    let page = client.get(app.url("/patients")).send().await.unwrap();
    assert_eq!(page.status(), 200);
    let html = page.text().await.unwrap();
    assert!(html.contains("Patient A"));
    assert!(!html.contains("Patient B"));
    let page = client
        .get(app.url(&format!("/patients/{}", app.a.patient_id)))
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), 200);
    let html = page.text().await.unwrap();
    // The caregiver reads the advice set's title, not its stored key.
    assert!(html.contains("Pelvic tilt") && html.contains("Sessions") && html.contains("Robots"));
    assert!(!html.contains("pelvic_tilt"), "{html}");
}

/// The robot plan (scores and model reasons) and the model's quality are the therapist's; a
/// caregiver of the same patient reads the care report, in words.
#[tokio::test]
async fn caregivers_read_the_care_report_not_the_models_workings() {
    let app = spawn_app().await;
    let plan = app.url(&format!("/patients/{}/plan", app.a.patient_id));
    let report = app.url(&format!("/patients/{}/report", app.a.patient_id));
    let (caregiver, _) = sign_in(&app, "caregiver", &app.caregiver.password).await;
    assert_eq!(caregiver.get(&plan).send().await.unwrap().status(), 403);
    assert_eq!(caregiver.get(&report).send().await.unwrap().status(), 200);
    let patient = caregiver
        .get(app.url(&format!("/patients/{}", app.a.patient_id)))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(!patient.contains("/plan\""), "no plan link for a caregiver");
    let (therapist, _) = sign_in(&app, "therapist", &app.therapist.password).await;
    let r = therapist.get(&plan).send().await.unwrap();
    assert_eq!(r.status(), 200);
    // Today's goal by its advice set's title and in minutes, not `pelvic_tilt` and seconds.
    let html = r.text().await.unwrap();
    assert!(
        html.contains("Today: <strong>Pelvic tilt</strong>") && html.contains("10 min per session"),
        "{html}"
    );
}

#[tokio::test]
async fn another_patients_page_is_an_html_404() {
    let app = spawn_app().await;
    let (client, _) = sign_in(&app, "caregiver", &app.caregiver.password).await;
    let page = client
        .get(app.url(&format!("/patients/{}", app.b.patient_id)))
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), 404);
    assert!(
        page.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/html")
    );
    let page = client.get(app.url("/no/such/page")).send().await.unwrap();
    assert_eq!(page.status(), 404);
    assert!(page.text().await.unwrap().contains("<!doctype html>"));
}

#[tokio::test]
async fn pages_without_a_session_redirect_to_login() {
    let app = spawn_app().await;
    let r = cookie_client()
        .get(app.url("/patients"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    assert_eq!(r.headers()["location"], "/login");
}

#[tokio::test]
async fn login_without_the_csrf_token_is_refused() {
    let app = spawn_app().await;
    let client = cookie_client();
    client.get(app.url("/login")).send().await.unwrap();
    let r = client
        .post(app.url("/login"))
        .form(&[
            ("username", "therapist"),
            ("password", app.therapist.password.as_str()),
            ("csrf", "forged"),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 403);
    assert!(set_cookie(&r, "robota_session").is_none());
}

#[tokio::test]
async fn each_login_gets_a_new_session_id() {
    let app = spawn_app().await;
    let (_, first) = sign_in(&app, "therapist", &app.therapist.password).await;
    let (_, second) = sign_in(&app, "therapist", &app.therapist.password).await;
    assert_ne!(first.split(';').next(), second.split(';').next());
}

#[tokio::test]
async fn wrong_password_on_the_form_is_401_then_429() {
    let app = spawn_app().await;
    let client = cookie_client();
    let mut last = 0;
    for _ in 0..6 {
        let (_, r) = submit_login(&client, &app.base, "therapist", "nope").await;
        last = r.status().as_u16();
        assert!(r.text().await.unwrap().contains("<form"));
    }
    assert_eq!(last, 429);
}

#[tokio::test]
async fn logout_needs_the_csrf_token_and_ends_the_session() {
    let app = spawn_app().await;
    let (client, _) = sign_in(&app, "therapist", &app.therapist.password).await;
    let html = client
        .get(app.url("/patients"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let csrf = hidden_csrf(&html);
    let r = client
        .post(app.url("/logout"))
        .form(&[("csrf", "forged")])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 403);
    assert_eq!(
        client
            .get(app.url("/patients"))
            .send()
            .await
            .unwrap()
            .status(),
        200
    );
    let r = client
        .post(app.url("/logout"))
        .form(&[("csrf", csrf.as_str())])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    assert_eq!(
        client
            .get(app.url("/patients"))
            .send()
            .await
            .unwrap()
            .status(),
        303
    );
    assert_eq!(app.count("web_sessions").await, 0);
}

#[tokio::test]
async fn the_stylesheet_is_served_locally() {
    let app = spawn_app().await;
    let r = app.get_anonymous("/static/style.css").await;
    assert_eq!(r.status(), 200);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/css")
    );
}

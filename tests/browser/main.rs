//! Browser tests: the dashboard in headless Chromium (driven through chromedriver) against the
//! real release `server` binary with `--demo` data. Screenshots of the main pages land in
//! `tests/screenshots/` (gitignored) for a human to look at.
//!
//! Needs Debian's `chromium` and `chromium-driver`; without them the test fails and says so.
mod forms;
mod interop;
mod pages;
mod reports;
mod steering;
mod teaching;
mod webdriver;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use robota_e2e::process::{Bin, Profile, binary};
use robota_e2e::{ServerCommand, ServerProcess};
use serde_json::Value;
use server::demo::DemoCredentials;
use webdriver::Browser;

struct Server {
    process: ServerProcess,
    creds: DemoCredentials,
    _dir: tempfile::TempDir,
}

impl Server {
    async fn start_demo() -> Server {
        let dir = tempfile::tempdir().expect("tempdir");
        let db = dir.path().join("robota.db");
        // The release build: the tests run against what a clinic would run.
        let process = ServerCommand::new(binary(Bin::Server, Profile::Release), &db)
            .arg("--demo")
            .start()
            .await;
        let path = server::demo::credentials_path(&db.clone().into());
        let creds: DemoCredentials =
            serde_json::from_slice(&std::fs::read(&path).expect("demo-credentials.json"))
                .expect("credentials json");
        Server {
            process,
            creds,
            _dir: dir,
        }
    }

    fn url(&self, path: &str) -> String {
        self.process.url(path)
    }

    fn staff(&self, role: &str) -> &server::demo::DemoStaff {
        self.creds
            .staff
            .iter()
            .find(|s| s.role == role)
            .expect("demo staff")
    }

    /// Waits until the demo inference produced a model for the patient (reports need one).
    async fn wait_for_model(&self, patient_id: &str) {
        let http = reqwest::Client::new();
        let token = &self.staff("therapist").api_token;
        let deadline = Instant::now() + Duration::from_secs(180);
        loop {
            let r: Value = http
                .get(self.url(&format!("/api/v1/patients/{patient_id}/reports/quality")))
                .bearer_auth(token)
                .send()
                .await
                .expect("quality")
                .json()
                .await
                .expect("quality json");
            if !r["model_version"].is_null() {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "no model for the demo patient within 180 s"
            );
            tokio::time::sleep(Duration::from_millis(500)).await;
        }
    }
}

fn shot(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("screenshots")
        .join(format!("{name}.png"))
}

/// Opens a page and reports how long the server took to answer it (request start → response
/// end, from the browser's navigation timing).
async fn open(b: &Browser, server: &Server, path: &str) -> f64 {
    b.goto(&server.url(path)).await;
    let ms = b
        .script(
            "const n = performance.getEntriesByType('navigation')[0]; \
             return n ? n.responseEnd - n.requestStart : -1;",
        )
        .await
        .as_f64()
        .unwrap_or(-1.0);
    println!("page {path}: {ms:.1} ms");
    ms
}

async fn login(b: &Browser, server: &Server, role: &str) {
    let s = server.staff(role);
    open(b, server, "/login").await;
    b.fill("input[name=username]", &s.username).await;
    b.fill("input[name=password]", &s.password).await;
    b.click("form[action='/login'] button[type=submit]").await;
    assert!(
        b.current_url().await.ends_with("/patients"),
        "{role} lands on the patient list after signing in"
    );
}

async fn logout(b: &Browser) {
    b.click(".nav form[action='/logout'] button").await;
    // The click returns when the POST is sent; give the redirect a moment on a busy machine.
    let deadline = Instant::now() + Duration::from_secs(10);
    while !b.current_url().await.ends_with("/login") {
        assert!(
            Instant::now() < deadline,
            "signing out leads to /login, not {} ({})",
            b.current_url().await,
            h1(b).await
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn h1(b: &Browser) -> String {
    b.text_of("h1").await
}

/// The id at the end of the current URL's path.
async fn last_segment(b: &Browser) -> String {
    let url = b.current_url().await;
    let path = url.split(['?', '#']).next().unwrap_or_default().to_string();
    path.rsplit('/').next().unwrap_or_default().to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clinic_dashboard_works_end_to_end_in_headless_chromium() {
    let started = Instant::now();
    let server = Server::start_demo().await;
    let linked = server
        .creds
        .patients
        .iter()
        .find(|p| p.caregiver_linked)
        .expect("a patient linked to the caregiver")
        .clone();
    let unlinked = server
        .creds
        .patients
        .iter()
        .find(|p| !p.caregiver_linked)
        .expect("a patient not linked to the caregiver")
        .clone();
    let b = Browser::launch().await;

    // Therapist: patient list, a new patient, a goal with a validation error, then an edit.
    login(&b, &server, "therapist").await;
    assert_eq!(h1(&b).await, "Patients");
    server.wait_for_model(&linked.patient_id).await;
    open(&b, &server, "/patients").await;
    let rows = b.find_all("table.patients tbody tr").await;
    assert_eq!(rows.len(), server.creds.patients.len());
    assert!(
        !b.find_all("table.patients .badge").await.is_empty(),
        "robot badges are shown"
    );
    b.screenshot(&shot("01-patients")).await;
    b.fill("#q", &linked.display_name[..4]).await;
    b.click("form.search button").await;
    assert_eq!(b.find_all("table.patients tbody tr").await.len(), 1);

    open(&b, &server, "/patients/new").await;
    b.fill("#f-display_name", "Eva Janssen-Test").await;
    b.click("form[action='/patients'] button[type=submit]")
        .await;
    assert_eq!(h1(&b).await, "Eva Janssen-Test");
    let new_patient = last_segment(&b).await;

    b.click(&format!("a[href='/patients/{new_patient}/goals/new']"))
        .await;
    b.fill("#f-sessions_per_day", "12").await;
    b.click("form.form-grid button[type=submit]").await;
    let err = b.text_of(".field.invalid .field-error").await;
    assert!(
        err.contains("sessions per day must be 1-10"),
        "the API's validation message is shown beside the field: {err}"
    );
    assert_eq!(
        b.find("#f-sessions_per_day").await.0,
        b.find(".field.invalid input").await.0
    );
    b.screenshot(&shot("02-goal-form-error")).await;
    b.fill("#f-sessions_per_day", "2").await;
    b.click("form.form-grid button[type=submit]").await;
    assert!(b.current_url().await.contains("/goals/"));
    let goal_id = last_segment(&b).await;
    assert_eq!(b.find_all("#versions-h ~ table tbody tr").await.len(), 1);

    b.click("a[href$='/edit']").await;
    b.fill("#f-session_length_s", "900").await;
    b.click("form.form-grid button[type=submit]").await;
    assert_eq!(
        b.find_all("#versions-h ~ table tbody tr").await.len(),
        2,
        "the edit made version 2"
    );
    let changed = b.text_of("table.diff tr.changed").await;
    assert!(changed.contains("Session length"), "{changed}");
    assert_eq!(b.text_of("table.diff tr.changed del").await, "10 min");
    assert_eq!(b.text_of("table.diff tr.changed ins").await, "15 min");
    b.screenshot(&shot("03-goal-versions-diff")).await;

    // A form without its CSRF token is refused.
    b.script(
        "const f = document.querySelector(\"form[action$='/status']\"); \
         f.querySelector('input[name=csrf]').remove(); f.submit();",
    )
    .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(
        h1(&b).await.starts_with("403"),
        "a POST without its CSRF token is refused"
    );
    open(
        &b,
        &server,
        &format!("/patients/{new_patient}/goals/{goal_id}"),
    )
    .await;
    assert_eq!(
        b.find_all("#versions-h ~ table tbody tr").await.len(),
        2,
        "the refused form changed nothing"
    );
    b.click("form[action$='/status'] button").await;
    let mut rows = 0;
    for _ in 0..50 {
        rows = b.find_all("#versions-h ~ table tbody tr").await.len();
        if rows == 3 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(rows, 3, "the status change is version 3");

    // A demo patient: timeline, models, jobs; the plan's execution graph drawn.
    open(&b, &server, &format!("/patients/{}", linked.patient_id)).await;
    assert!(
        !b.find_all(".timeline td.cell.all, .timeline td.cell.some")
            .await
            .is_empty()
    );
    assert!(
        !b.find_all("#model table tbody tr").await.is_empty(),
        "model versions listed"
    );
    b.screenshot(&shot("04-patient")).await;
    open(
        &b,
        &server,
        &format!("/patients/{}/plan", linked.patient_id),
    )
    .await;
    let nodes = b.find_all("svg.graph-diagram [data-node]").await.len();
    assert!(nodes >= 4, "execution graph nodes drawn: {nodes}");
    assert!(!b.find_all("svg.graph-diagram path.edge").await.is_empty());
    b.screenshot(&shot("05-plan-graph")).await;

    open(&b, &server, &format!("/patients/{}", linked.patient_id)).await;
    b.click("form[action$='/inference'] button").await;
    assert!(b.current_url().await.contains("/jobs/"));
    b.screenshot(&shot("06-job")).await;
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let state = b.text_of("[data-field=state]").await;
        if state == "succeeded" || state == "failed" {
            assert_eq!(state, "succeeded", "the rerun finished");
            break;
        }
        assert!(Instant::now() < deadline, "the job did not finish: {state}");
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    logout(&b).await;

    // Admin registers a robot to the new patient; the token is shown once.
    login(&b, &server, "admin").await;
    open(&b, &server, &format!("/patients/{new_patient}")).await;
    b.fill("#robot-name", "Living room").await;
    b.click("form.register button").await;
    let deadline = Instant::now() + Duration::from_secs(10);
    while b.find_all("#robot-token").await.is_empty() {
        assert!(
            Instant::now() < deadline,
            "registering shows the token page, not {} ({})",
            b.current_url().await,
            h1(&b).await
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let token = b
        .script("return document.querySelector('#robot-token').value;")
        .await;
    assert!(
        token.as_str().is_some_and(|t| t.len() > 20),
        "the robot token is shown: {token}"
    );
    b.screenshot(&shot("07-robot-token")).await;
    open(&b, &server, &format!("/patients/{new_patient}")).await;
    assert!(b.text_of("#robots table").await.contains("Living room"));
    logout(&b).await;

    // Caregiver: the report with its charts; no edit controls; other patients are 404.
    login(&b, &server, "caregiver").await;
    let names = b.text_of("table.patients").await;
    assert!(names.contains(&linked.display_name));
    assert!(!names.contains(&unlinked.display_name));
    let report_ms = open(
        &b,
        &server,
        &format!("/patients/{}/report", linked.patient_id),
    )
    .await;
    // The model-quality plots are the therapist's (tests/browser/reports.rs).
    let n = b.find_all("#chart-preferences svg rect.bar").await.len();
    assert!(n > 0, "the preference chart draws its data ({n} bars)");
    assert!(b.find_all("#chart-theta, #chart-nll").await.is_empty());
    assert!(
        !b.find_all(".group-card svg polyline, .group-card svg circle")
            .await
            .is_empty()
    );
    b.screenshot(&shot("08-report")).await;
    b.set_window(820, 1100).await;
    b.screenshot(&shot("09-report-tablet")).await;
    b.set_window(1280, 900).await;

    open(&b, &server, &format!("/patients/{}", linked.patient_id)).await;
    assert!(b.find_all("a[href$='/goals/new']").await.is_empty());
    assert!(b.find_all("form[action$='/inference']").await.is_empty());
    let goal = &linked.goal_ids[0];
    let status = b
        .script(&format!(
            "const csrf = document.querySelector(\"input[name=csrf]\").value; \
             return fetch('/patients/{}/goals/{goal}/status', {{method: 'POST', \
             headers: {{'Content-Type': 'application/x-www-form-urlencoded'}}, \
             body: 'status=paused&csrf=' + encodeURIComponent(csrf)}}).then(r => r.status);",
            linked.patient_id
        ))
        .await;
    assert_eq!(
        status, 403,
        "a caregiver's edit is refused even with a valid form"
    );
    open(&b, &server, &format!("/patients/{}", unlinked.patient_id)).await;
    assert!(h1(&b).await.starts_with("404"));
    open(
        &b,
        &server,
        &format!("/patients/{}/report", unlinked.patient_id),
    )
    .await;
    assert!(h1(&b).await.starts_with("404"));
    b.screenshot(&shot("10-caregiver-404")).await;

    b.quit().await;
    println!(
        "report page {report_ms:.1} ms; whole browser test {:.1} s",
        started.elapsed().as_secs_f64()
    );
}

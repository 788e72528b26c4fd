//! The goal form in Chromium (issue 12): after a refused submit every error shows at once, the
//! cursor is on the first field to correct, and "Mark cancelled" asks before it cancels.
use std::time::{Duration, Instant};

use super::webdriver::Browser;
use super::{Server, h1, login, open, shot};

/// Waits until `css` matches something (a form post's answer has arrived).
async fn wait_for(b: &Browser, css: &str) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while b.find_all(css).await.is_empty() {
        assert!(
            Instant::now() < deadline,
            "{css} did not appear on {} ({})",
            b.current_url().await,
            h1(b).await
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_refused_goal_form_shows_every_error_and_focuses_the_first() {
    let server = Server::start_demo().await;
    let patient = server.creds.patients[0].clone();
    let b = Browser::launch().await;
    login(&b, &server, "therapist").await;
    for (width, name) in [
        (1280, "20-goal-form-errors-1280"),
        (800, "21-goal-form-errors-800"),
    ] {
        b.set_window(width, 1100).await;
        open(
            &b,
            &server,
            &format!("/patients/{}/goals/new", patient.patient_id),
        )
        .await;
        // A new form leaves "sessions per day" to the therapist; empty the length as well.
        b.clear(&b.find("#f-session_length_s").await).await;
        b.click("form.form-grid button[type=submit]").await;
        wait_for(&b, ".error-summary").await;
        let focused = b
            .script("return document.activeElement ? document.activeElement.id : '';")
            .await;
        assert_eq!(focused, "f-sessions_per_day", "the first field to correct");
        let summary = b.text_of(".error-summary").await;
        assert!(
            summary.contains("sessions per day is required")
                && summary.contains("session length is required"),
            "{summary}"
        );
        assert_eq!(
            b.text_of("#e-session_length_s").await,
            "session length is required"
        );
        let kept = b
            .script("return document.querySelector('#f-break_time_s').value;")
            .await;
        assert_eq!(kept, "300", "the other values stay");
        b.screenshot(&shot(name)).await;
    }
    b.set_window(1280, 900).await;

    // "Mark cancelled…" leads to a confirmation; the goal stays active until it is confirmed.
    let goal = patient.goal_ids[0].clone();
    let page = format!("/patients/{}/goals/{goal}", patient.patient_id);
    open(&b, &server, &page).await;
    b.click("form:has(input[name=status][value=cancelled]) button")
        .await;
    wait_for(&b, "input[name=confirm]").await;
    assert_eq!(h1(&b).await, "Cancel this goal?");
    b.screenshot(&shot("22-goal-cancel-confirm")).await;
    b.click("form.confirm a.button.secondary").await;
    wait_for(&b, "#versions-h").await;
    assert!(
        h1(&b).await.contains("active"),
        "not cancelled: {}",
        h1(&b).await
    );
    b.quit().await;
}

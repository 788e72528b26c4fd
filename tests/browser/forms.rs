//! Forms and live pages in Chromium (issue 12): after a refused goal form every error shows at
//! once and the cursor is on the first field to correct; "Mark cancelled" asks before it
//! cancels; a job page shows the finished job's outcome without a reload, times in order.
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_page_shows_the_outcome_without_a_reload_and_times_in_order() {
    let server = Server::start_demo().await;
    // The last demo patient's job is the last to run: most likely still queued or running.
    let patient = server.creds.patients.last().unwrap().clone();
    let b = Browser::launch().await;
    login(&b, &server, "therapist").await;
    open(&b, &server, &format!("/patients/{}", patient.patient_id)).await;
    b.click("form[action$='/inference'] button").await;
    wait_for(&b, "[data-job]").await;
    let live = !b.find_all("[data-job][data-live]").await.is_empty();
    if !live {
        // The job finished before the page loaded (a rerun without new sessions is quick). Put
        // the page back as it was shown while the job ran, and start the page's poll again, as
        // an open page sees the job finish.
        b.script(
            "const el = document.querySelector('[data-job]'); el.setAttribute('data-live', ''); \
             const o = el.querySelector('[data-field=outcome_words]'); o.textContent = ''; \
             o.hidden = true; \
             const p = el.querySelector('[data-field=progress_words]'); \
             p.textContent = '1 of at most 7 iterations'; \
             const note = document.createElement('span'); note.setAttribute('data-live-note', ''); \
             note.textContent = ' · this page updates by itself'; p.after(note); \
             const s = document.createElement('script'); s.src = '/static/app.js'; \
             s.onload = function () { document.dispatchEvent(new Event('DOMContentLoaded')); }; \
             document.body.appendChild(s); return true;",
        )
        .await;
    }
    b.script("window.notReloaded = true; return true;").await;
    let deadline = Instant::now() + Duration::from_secs(240);
    loop {
        let shown = b
            .script(
                "const o = document.querySelector('[data-field=outcome_words]'); \
                 return o && !o.hidden ? o.textContent : '';",
            )
            .await;
        if shown.as_str().is_some_and(|t| !t.is_empty()) {
            println!("outcome: {shown} (the page was live: {live})");
            break;
        }
        assert!(Instant::now() < deadline, "no outcome on the job page");
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    assert_eq!(
        b.script("return window.notReloaded === true;").await,
        true,
        "the outcome came without a reload"
    );
    assert!(b.find_all("[data-live-note]").await.is_empty());
    let progress = b.text_of("[data-field=progress_words]").await;
    assert!(
        !progress.contains("of at most") || progress.starts_with("Finished"),
        "{progress}"
    );
    let (queued, started, finished) = (
        b.text_of("[data-field=queued_local]").await,
        b.text_of("[data-field=started_local]").await,
        b.text_of("[data-field=finished_local]").await,
    );
    // Local times in one zone ("15 Dec 2026, 05:34:21 CET"), in order.
    let (q, s, f) = (local(&queued), local(&started), local(&finished));
    assert!(q <= s && s <= f, "{queued} / {started} / {finished}");
    let zone = queued.rsplit(' ').next().unwrap_or_default();
    assert!(
        !zone.is_empty() && zone.chars().all(|c| c.is_ascii_uppercase()),
        "the patient's zone is named (CET, CEST…): {queued}"
    );
    b.screenshot(&shot("23-job-finished")).await;
    b.quit().await;
}

/// A job page time, "15 Dec 2026, 05:34:21 CET", as a time in its zone (the zone is the same
/// for all of a page's times, so they compare as they are).
fn local(shown: &str) -> time::PrimitiveDateTime {
    let (at, _zone) = shown.rsplit_once(' ').expect("a time and its zone");
    time::PrimitiveDateTime::parse(
        at,
        time::macros::format_description!(
            "[day padding:none] [month repr:short] [year], [hour]:[minute]:[second]"
        ),
    )
    .unwrap_or_else(|e| panic!("not a local time: {shown}: {e}"))
}

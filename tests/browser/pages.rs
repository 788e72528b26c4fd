//! The pages a clinic expects, in headless Chromium on the demo data: the admin pages at 1280
//! and 800 px, the 403 page with its navigation, the patient list's labels at 800 px, the
//! session page as therapist and caregiver, the execution graph's labels, and a console free of
//! errors (the favicon is found).
use super::webdriver::Browser;
use super::{Server, h1, login, logout, open, shot};

/// The text a cell's `::before` shows (its label on narrow screens), without the quotes.
async fn before_label(b: &Browser, css: &str) -> String {
    let v = b
        .script(&format!(
            "const e = document.querySelector({css:?}); \
             return e ? getComputedStyle(e, '::before').content : null;"
        ))
        .await;
    v.as_str().unwrap_or_default().trim_matches('"').to_string()
}

async fn no_console_errors(b: &Browser, page: &str) {
    let errors = b.console_errors().await;
    assert!(errors.is_empty(), "{page}: console errors {errors:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn admin_pages_work_at_1280_and_800_px_and_others_get_a_403_with_navigation() {
    let server = Server::start_demo().await;
    let b = Browser::launch().await;
    login(&b, &server, "admin").await;
    for width in [1280, 800] {
        b.set_window(width, 900).await;
        open(&b, &server, "/admin/users").await;
        assert_eq!(h1(&b).await, "Users");
        let users = b.find_all("table.users tbody tr").await.len();
        assert!(
            users >= server.creds.staff.len(),
            "every account is listed: {users}"
        );
        assert!(b.text_of("table.users").await.contains("therapist"));
        if width == 800 {
            assert_eq!(before_label(&b, "table.users tbody td").await, "Name");
        } else {
            assert_eq!(before_label(&b, "table.users tbody td").await, "none");
        }
        no_console_errors(&b, "/admin/users").await;
        b.screenshot(&shot(&format!("pages-admin-users-{width}")))
            .await;

        open(&b, &server, "/admin/robots").await;
        assert_eq!(
            b.find_all("table.robots tbody tr").await.len(),
            server.creds.robots.len(),
            "every demo robot"
        );
        let first = b.text_of("table.robots tbody tr").await;
        assert!(
            server
                .creds
                .patients
                .iter()
                .any(|p| first.contains(&p.display_name)),
            "a robot names its patient: {first}"
        );
        b.screenshot(&shot(&format!("pages-admin-robots-{width}")))
            .await;

        open(&b, &server, "/admin/audit?action=list").await;
        let did: Vec<String> = b
            .script(
                "return [...document.querySelectorAll('table.audit tbody td[data-label=Did]')]\
                 .map(td => td.textContent.trim());",
            )
            .await
            .as_array()
            .cloned()
            .unwrap_or_default()
            .into_iter()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect();
        assert!(!did.is_empty(), "the demo has list entries");
        assert!(did.iter().all(|d| d == "list"), "the filter holds: {did:?}");
        b.screenshot(&shot(&format!("pages-admin-audit-{width}")))
            .await;
    }
    b.set_window(1280, 900).await;
    logout(&b).await;

    login(&b, &server, "therapist").await;
    open(&b, &server, "/admin/users").await;
    assert!(h1(&b).await.starts_with("403"), "{}", h1(&b).await);
    assert_eq!(
        b.find_all(".nav form[action='/logout'] button").await.len(),
        1,
        "the 403 page keeps the sign-out"
    );
    assert!(b.find_all(".nav a[href='/admin/users']").await.is_empty());
    b.screenshot(&shot("pages-403-therapist")).await;
    // The 403 itself is a console error; nothing else may be.
    let errors = b.console_errors().await;
    assert!(
        errors
            .iter()
            .all(|e| e.contains("/admin/users") && e.contains("403")),
        "{errors:?}"
    );

    // The patient list at 800 px keeps its column labels.
    b.set_window(800, 900).await;
    open(&b, &server, "/patients").await;
    assert_eq!(
        before_label(&b, "table.patients tbody td[data-label='Last 7 days']").await,
        "Last 7 days"
    );
    assert_eq!(
        before_label(&b, "table.patients tbody td[data-label='Robots']").await,
        "Robots"
    );
    no_console_errors(&b, "/patients").await;
    b.screenshot(&shot("pages-patients-800")).await;
    b.quit().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_session_page_reads_in_words_for_therapist_and_caregiver() {
    let server = Server::start_demo().await;
    let linked = server
        .creds
        .patients
        .iter()
        .find(|p| p.caregiver_linked)
        .expect("a patient linked to the caregiver")
        .clone();
    let b = Browser::launch().await;
    for role in ["therapist", "caregiver"] {
        login(&b, &server, role).await;
        open(&b, &server, &format!("/patients/{}", linked.patient_id)).await;
        let href = b
            .script("const a = document.querySelector(\"#timeline a[href*='/sessions/']\"); return a ? a.getAttribute('href') : null;")
            .await;
        let href = href
            .as_str()
            .expect("the session rows link to session pages")
            .to_string();
        open(&b, &server, &href).await;
        assert!(
            h1(&b).await.starts_with("Session of"),
            "{role}: {}",
            h1(&b).await
        );
        let end = b.text_of("#end-reason").await;
        assert!(
            !end.contains('_') && !end.is_empty(),
            "{role}: words, not codes: {end}"
        );
        let positions: Vec<String> = b
            .script(
                "return [...document.querySelectorAll('#activities tbody tr td:nth-child(5)')]\
                 .map(td => td.textContent.trim());",
            )
            .await
            .as_array()
            .cloned()
            .unwrap_or_default()
            .into_iter()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect();
        assert!(
            positions
                .iter()
                .all(|p| p == "standing" || p == "seated or lying"),
            "{role}: {positions:?}"
        );
        assert!(b.text_of("#ran-under").await.contains("version"));
        no_console_errors(&b, "the session page").await;
        b.screenshot(&shot(&format!("pages-session-{role}"))).await;
        if role == "therapist" {
            open(
                &b,
                &server,
                &format!("/patients/{}/plan", linked.patient_id),
            )
            .await;
            // The drawn labels do not overlap one another (their boxes as the browser lays them out).
            let overlaps = b
                .script(
                    "const r = [...document.querySelectorAll('svg.graph-diagram .edge-label rect')]\
                     .map(e => e.getBoundingClientRect()); let n = 0; \
                     for (let i = 0; i < r.length; i++) for (let j = i + 1; j < r.length; j++) \
                     if (r[i].left < r[j].right && r[j].left < r[i].right && r[i].top < r[j].bottom && r[j].top < r[i].bottom) n++; \
                     return [r.length, n];",
                )
                .await;
            assert!(
                overlaps[0].as_u64().unwrap_or(0) >= 6,
                "labels drawn: {overlaps}"
            );
            assert_eq!(overlaps[1], 0, "no two labels overlap");
            b.screenshot(&shot("pages-plan-graph")).await;
        }
        logout(&b).await;
    }
    b.quit().await;
}

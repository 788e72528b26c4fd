//! The patient record's pages over HTTP (issue 12): edit the details from the patient page,
//! archive after a confirmation, an archived patient shown as such.
use robota_e2e::spawn_app;
use robota_e2e::web::{hidden_csrf, signed_in};
use serde_json::Value;

#[tokio::test]
async fn a_therapist_edits_the_details_from_the_patient_page() {
    let app = spawn_app().await;
    let client = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let page = format!("/patients/{}", app.a.patient_id);
    let html = client
        .get(app.url(&page))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        html.contains(&format!("href=\"{page}/edit\"")),
        "an edit link"
    );
    let form = client
        .get(app.url(&format!("{page}/edit")))
        .send()
        .await
        .unwrap();
    assert_eq!(form.status(), 200);
    let html = form.text().await.unwrap();
    assert!(html.contains("value=\"Patient A\"") && html.contains("value=\"1960-01-01\""));
    let csrf = hidden_csrf(&html);
    // A bad zone: the message beside the field, the typed values kept, nothing saved.
    let r = client
        .post(app.url(&format!("{page}/edit")))
        .form(&[
            ("csrf", csrf.as_str()),
            ("display_name", "Anna de Vries"),
            ("date_of_birth", ""),
            ("timezone", "Mars/Olympus"),
            ("notes", "Prefers mornings"),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let html = r.text().await.unwrap();
    assert!(html.contains("timezone must be an IANA name"));
    assert!(html.contains("value=\"Anna de Vries\"") && html.contains("value=\"Mars/Olympus\""));
    let r = client
        .post(app.url(&format!("{page}/edit")))
        .form(&[
            ("csrf", csrf.as_str()),
            ("display_name", "Anna de Vries"),
            ("date_of_birth", ""),
            ("timezone", "Europe/Amsterdam"),
            ("notes", "Prefers mornings"),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    let p: Value = app
        .get(&format!("/api/v1{page}"), &app.caregiver.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(p["display_name"], "Anna de Vries");
    assert_eq!(p["timezone"], "Europe/Amsterdam");
    assert_eq!(p["notes"], "Prefers mornings");
    assert!(
        p["date_of_birth"].is_null(),
        "an emptied date of birth is removed"
    );
}

#[tokio::test]
async fn caregivers_get_no_edit_or_archive_pages() {
    let app = spawn_app().await;
    let client = signed_in(&app.base, "caregiver", &app.caregiver.password).await;
    let page = format!("/patients/{}", app.a.patient_id);
    let html = client
        .get(app.url(&page))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(!html.contains("/edit\"") && !html.contains("/archive\""));
    for path in ["edit", "archive"] {
        let r = client
            .get(app.url(&format!("{page}/{path}")))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 403, "{path}");
    }
}

#[tokio::test]
async fn archiving_asks_first_and_the_patient_then_reads_as_archived() {
    let app = spawn_app().await;
    let client = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let page = format!("/patients/{}", app.a.patient_id);
    let confirm = client
        .get(app.url(&format!("{page}/archive")))
        .send()
        .await
        .unwrap();
    assert_eq!(confirm.status(), 200);
    let html = confirm.text().await.unwrap();
    assert!(html.contains("Archive Patient A?") && html.contains("nothing is deleted"));
    let csrf = hidden_csrf(&html);
    let r = client
        .post(app.url(&format!("{page}/archive")))
        .form(&[("csrf", csrf.as_str())])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422, "not without the box ticked");
    let p: Value = app
        .get(&format!("/api/v1{page}"), &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert!(p["archived_at"].is_null());
    let r = client
        .post(app.url(&format!("{page}/archive")))
        .form(&[("csrf", csrf.as_str()), ("confirm", "yes")])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 303);
    assert_eq!(r.headers()["location"], page.as_str());
    let html = client
        .get(app.url(&page))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(html.contains("Archived on "), "the page says so");
    assert!(
        !html.contains("/goals/new\""),
        "no new goals for an archived patient"
    );
    assert!(!html.contains("/archive\""), "nothing left to archive");
    let list = client
        .get(app.url("/patients"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        !list.contains("Patient A"),
        "archived patients leave the list"
    );
}

/// Every wrong field of the patient form at once, each beside its field, the values kept as
/// typed (a date the browser's date input could not show too) and the cursor on the first.
#[tokio::test]
async fn the_patient_form_shows_every_error_at_once_and_keeps_what_was_typed() {
    let app = spawn_app().await;
    let client = signed_in(&app.base, "therapist", &app.therapist.password).await;
    let html = client
        .get(app.url("/patients/new"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let csrf = hidden_csrf(&html);
    let before: Vec<Value> = app
        .get("/api/v1/patients", &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    let r = client
        .post(app.url("/patients"))
        .form(&[
            ("csrf", csrf.as_str()),
            ("display_name", "   "),
            ("date_of_birth", "1990-02-31"),
            ("timezone", "Mars/Olympus"),
            ("notes", "Prefers mornings"),
        ])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let html = r.text().await.unwrap();
    for message in [
        "display name must be 1-200 characters",
        "date of birth must be YYYY-MM-DD",
        "timezone must be an IANA name",
    ] {
        assert!(html.contains(message), "{message} in {html}");
    }
    assert!(html.contains("marked fields (3)"), "{html}");
    assert!(
        html.contains("name=\"date_of_birth\" type=\"text\" value=\"1990-02-31\""),
        "{html}"
    );
    assert!(html.contains("value=\"Mars/Olympus\"") && html.contains("Prefers mornings"));
    assert_eq!(
        html.matches(" autofocus").count(),
        1,
        "one field has the cursor"
    );
    assert!(html.contains("id=\"f-display_name\" name=\"display_name\""));
    let focused = html
        .split("<input")
        .find(|i| i.contains(" autofocus"))
        .unwrap_or_default();
    assert!(focused.contains("f-display_name"), "{focused}");
    let after: Vec<Value> = app
        .get("/api/v1/patients", &app.therapist.token)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(before.len(), after.len(), "nothing saved");
}

//! How sure the model is and which advice teaches most (issue 16), as people read it in the
//! browser on the demo data: the therapist's patient page suggests the advice set to schedule
//! next in words with its chart; the care report says how sure each statement is in words for
//! the caregiver and with its 90 % interval for the therapist. Screenshots for a human to look at.
use super::webdriver::Browser;
use super::{Server, login, logout, open, shot};

#[tokio::test]
async fn therapists_see_the_advice_to_schedule_next_and_caregivers_how_sure_in_words() {
    let server = Server::start_demo().await;
    let linked = server
        .creds
        .patients
        .iter()
        .find(|p| p.caregiver_linked)
        .expect("a patient linked to the caregiver")
        .clone();
    server.wait_for_model(&linked.patient_id).await;
    let (page, report) = (
        format!("/patients/{}", linked.patient_id),
        format!("/patients/{}/report", linked.patient_id),
    );
    let b = Browser::launch().await;
    b.set_window(1280, 1000).await;

    login(&b, &server, "therapist").await;
    open(&b, &server, &page).await;
    let words = b.text_of("#next-advice-words").await;
    println!("therapist, patient page: {words}");
    assert!(words.starts_with("Schedule “"), "{words}");
    assert!(words.contains('%'), "the figure is in the words: {words}");
    assert_eq!(b.find_all("#chart-next-advice svg").await.len(), 1);
    b.screenshot(&shot("teaching-therapist-patient")).await;
    open(&b, &server, &report).await;
    let prefs = b.text_of("#preferences").await;
    println!("therapist, care report:\n{prefs}");
    assert!(prefs.contains("90 % interval: about "), "{prefs}");
    b.screenshot(&shot("teaching-therapist-report")).await;
    logout(&b).await;

    login(&b, &server, "caregiver").await;
    open(&b, &server, &page).await;
    assert!(
        b.find_all("#next-advice").await.is_empty(),
        "for therapists"
    );
    open(&b, &server, &report).await;
    let listed = b
        .script(
            "return Array.from(document.querySelectorAll('.statements li')).map(e => e.innerText);",
        )
        .await;
    let listed: Vec<String> = listed
        .as_array()
        .cloned()
        .unwrap_or_default()
        .iter()
        .map(|v| v.as_str().unwrap_or_default().to_string())
        .collect();
    println!("caregiver, care report: {listed:#?}");
    assert!(!listed.is_empty());
    for s in &listed {
        assert!(
            [" — sure", " — fairly sure", " — not sure yet"]
                .iter()
                .any(|w| s.contains(w)),
            "every statement says how sure: {s}"
        );
        assert!(!s.contains("interval"), "no numbers for caregivers: {s}");
    }
    let unsure = b
        .script("return Array.from(document.querySelectorAll('.statements.unsure li')).map(e => e.innerText);")
        .await;
    for s in unsure.as_array().cloned().unwrap_or_default() {
        assert!(
            s.as_str().unwrap_or_default().contains("not sure yet"),
            "{s}"
        );
    }
    b.screenshot(&shot("teaching-caregiver-report")).await;
    b.quit().await;
}

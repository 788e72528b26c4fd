//! The robot's menu on the staff pages (issue 12, point 2), in Chromium: a therapist makes the
//! demo patient Anna's wrist-tension goal today's (her learned model avoids wrists) and sees on
//! the plan page that the best wrist exercise is among the first three offered with "advised
//! today"; with the goal's steering set to the patient's preference alone, it is not.
use super::webdriver::Browser;
use super::{Server, h1, login, open, shot};

/// The titles and reasons of the plan page's "Options offered first", in order.
async fn offered(b: &Browser) -> Vec<String> {
    let mut out = Vec::new();
    for li in b.find_all("ol.ranking li").await {
        out.push(b.text(&li).await);
    }
    out
}

fn first_wrist(offered: &[String]) -> Option<usize> {
    offered
        .iter()
        .position(|li| li.starts_with("Wrists stretch"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_plan_page_offers_the_advised_wrist_exercise_first_unless_steering_is_preference() {
    let server = Server::start_demo().await;
    let anna = server
        .creds
        .patients
        .iter()
        .find(|p| p.display_name == "Anna de Vries")
        .expect("the demo's Anna")
        .clone();
    let (patient, wrist_goal) = (&anna.patient_id, &anna.goal_ids[1]);
    let b = Browser::launch().await;
    login(&b, &server, "therapist").await;
    server.wait_for_model(patient).await;

    // Wrist tension becomes today's goal: more important than pelvic tilt, and active.
    open(
        &b,
        &server,
        &format!("/patients/{patient}/goals/{wrist_goal}/edit"),
    )
    .await;
    assert_eq!(
        b.script("return document.querySelector('#f-steering').value;")
            .await,
        "advised_first",
        "an existing goal has the default steering"
    );
    b.fill("#f-priority", "20").await;
    b.screenshot(&shot("steering-01-goal-form")).await;
    b.click("form.form-grid button[type=submit]").await;
    b.click("form[action$='/status'] input[value=active] ~ button")
        .await;
    assert!(
        h1(&b).await.starts_with("Wrist tension"),
        "{}",
        h1(&b).await
    );
    assert!(
        b.text_of("#steering")
            .await
            .starts_with("Advised exercises first"),
        "the goal page says how the menu is ordered"
    );

    open(&b, &server, &format!("/patients/{patient}/plan")).await;
    let steered = offered(&b).await;
    let at = first_wrist(&steered).expect("a wrist exercise is offered first");
    assert!(at < 3, "{steered:#?}");
    assert!(steered[at].contains("advised today"), "{}", steered[at]);
    assert!(
        b.text_of("#plan-steering")
            .await
            .starts_with("Advised exercises first"),
        "the plan page says how the menu is ordered"
    );
    for (w, h) in [(1280, 900), (800, 900)] {
        b.set_window(w, h).await;
        b.screenshot(&shot(&format!("steering-02-plan-advised-{w}")))
            .await;
    }
    b.set_window(1280, 900).await;

    // The patient's preference alone: the model's order, and the wrist exercise falls back.
    open(
        &b,
        &server,
        &format!("/patients/{patient}/goals/{wrist_goal}/edit"),
    )
    .await;
    b.script("document.querySelector('#f-steering').value = 'preference';")
        .await;
    b.click("form.form-grid button[type=submit]").await;
    assert!(
        b.text_of("#steering").await.contains("preference alone"),
        "{}",
        b.text_of("#steering").await
    );
    assert!(
        b.text_of("table.diff tr.changed")
            .await
            .contains("Robot's menu"),
        "the version diff shows the change"
    );
    b.screenshot(&shot("steering-03-goal-preference")).await;
    open(&b, &server, &format!("/patients/{patient}/plan")).await;
    let model = offered(&b).await;
    assert!(first_wrist(&model).is_none_or(|i| i >= 3), "{model:#?}");
    b.screenshot(&shot("steering-04-plan-preference")).await;
    b.quit().await;
}

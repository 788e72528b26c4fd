//! The plan page's BehaviorTree.CPP download (issue 17): the link is on the page under the
//! diagram, and following it in the browser's session gives the XML tree of the plan shown.
use super::webdriver::Browser;
use super::{Server, login, open, shot};

#[tokio::test]
async fn the_plan_page_offers_the_graph_as_a_behavior_tree_download() {
    let server = Server::start_demo().await;
    let patient = server.creds.patients[0].clone();
    let b = Browser::launch().await;
    login(&b, &server, "therapist").await;
    open(
        &b,
        &server,
        &format!("/patients/{}/plan", patient.patient_id),
    )
    .await;
    let link = b.text_of("#behavior-tree-download").await;
    assert_eq!(link, "Download as a BehaviorTree.CPP tree (XML)");
    b.screenshot(&shot("interop-plan-download")).await;
    // The browser's own session fetches what the link names.
    let xml = b
        .script(
            "const a = document.getElementById('behavior-tree-download'); \
             const x = new XMLHttpRequest(); x.open('GET', a.href, false); x.send(); \
             return x.status + ' ' + x.responseText;",
        )
        .await;
    let xml = xml.as_str().expect("response text");
    assert!(
        xml.starts_with("200 <?xml"),
        "{}",
        &xml[..xml.len().min(200)]
    );
    assert!(xml.contains(r#"<root BTCPP_format="4" main_tree_to_execute="RobotaSession">"#));
    assert!(xml.contains(r#"<ChooseActivity name="choose"/>"#));
    b.quit().await;
}

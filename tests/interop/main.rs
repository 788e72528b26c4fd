//! Interoperability (issue 17): the FHIR R4 export checked with the `fhir.resources` package
//! (R4B models) and the BehaviorTree.CPP export ticked with the real BehaviorTree.CPP
//! (`behaviortreepy`), each installed by the test into its own virtual environment.
mod btcpp;
mod fhir;
mod python;

use robota_e2e::TestApp;
use server::db;
use server::domain::GoalStatus;
use server::service::robots;

/// A patient linked to the fixture therapist, with one goal per `(advice set, status)` set up
/// as the demo sets its goals ([`server::demo::goal_settings`]), and one robot. Returns
/// (patient id, goal ids, robot token).
pub async fn demo_like_patient(
    app: &TestApp,
    name: &str,
    goals: &[(&str, GoalStatus)],
) -> (String, Vec<String>, String) {
    let mut conn = app.pool.acquire().await.expect("conn");
    let patient = db::patients::insert(
        &mut conn,
        &db::patients::PatientFields {
            display_name: name.into(),
            date_of_birth: Some("1958-04-12".into()),
            notes: "Interop test patient.".into(),
            timezone: "Europe/Amsterdam".into(),
        },
    )
    .await
    .expect("patient");
    let therapist = app.therapist.user_id.parse().expect("user id");
    db::patients::link(&mut conn, patient.id, therapist)
        .await
        .expect("link");
    let mut ids = vec![];
    for (j, (set, status)) in goals.iter().enumerate() {
        let advice = db::advice_sets::get(&mut conn, set)
            .await
            .expect("advice set")
            .expect("seeded advice set");
        let settings = server::demo::goal_settings(advice.advice_text, j);
        let id = db::goals::insert(&mut conn, patient.id, set, &settings, *status, therapist)
            .await
            .expect("goal");
        ids.push(id.to_string());
    }
    let robot = robots::insert(&mut conn, patient.id, "robota")
        .await
        .expect("robot");
    (patient.id.to_string(), ids, robot.token)
}

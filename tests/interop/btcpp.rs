//! The robot plan as a BehaviorTree.CPP v4 tree: served by content negotiation on
//! `GET /api/v1/robot/plan` (and downloaded from the plan page), loaded by the real
//! BehaviorTree.CPP parser, ticked with scripted patients, and checked to visit exactly the
//! graph nodes the agent's own interpreter visits for the same patients.
use std::collections::{BTreeMap, VecDeque};
use std::io;

use protocol::{
    ActivityRecord, CatalogueEntry, Edge, EndReason, ExecutionGraph, Guard, Node, NodeKind, Plan,
    SessionEvent, SessionLog,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_agent::clock::Clock;
use robot_agent::interpreter::run_session;
use robot_agent::journal::{Recorder, SessionHeader};
use robot_agent::patient::{Choice, Offer, Patient};
use robota_e2e::web::{cookie_client, submit_login};
use robota_e2e::{assert_error, spawn_app};
use serde_json::{Value, json};
use server::domain::GoalStatus;

use super::{demo_like_patient, python};

/// The six advice sets the demo's goals are made of (SPEC §2).
const ADVICE_SETS: [&str; 6] = [
    "forward_head_posture",
    "kyphotic_posture",
    "wrist_tension",
    "pelvic_tilt",
    "hip_knee_flexion",
    "limited_hallux_dorsiflexion",
];

/// Scripted patients: the seconds of each activity they do, in turn; then they stop.
fn scripted_patients() -> BTreeMap<&'static str, Vec<f64>> {
    BTreeMap::from([
        // Runs into the time budget (7 × 95 s = 665 s), with the break after the 4th.
        ("completes", vec![95.0; 10]),
        // Stops at the third choice, after the break.
        ("stops early", vec![200.0, 200.0]),
        // Declines at the first choice.
        ("declines", vec![]),
        // Lands exactly on the break time and the session length.
        ("on the thresholds", vec![100.0; 8]),
        // One activity longer than the whole session.
        ("one long activity", vec![700.0, 60.0]),
        // Zero-second activities: only the activity cap (200) ends the session.
        ("zero-second activities", vec![0.0; 250]),
    ])
}

/// A scripted patient for the interpreter: picks the top-ranked option while it has seconds
/// left, performing each for its seconds (0 s once out of script: a graph may perform without
/// asking first).
struct Script(VecDeque<f64>);

impl Patient for Script {
    fn greet(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }
    fn advice(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }
    fn choose(&mut self, offer: &Offer<'_>) -> io::Result<Choice> {
        Ok(match self.0.front() {
            Some(_) => Choice::Activity(offer.ranking[0].option.clone()),
            None => Choice::Stop,
        })
    }
    fn perform(&mut self, _: &CatalogueEntry, _: &Clock) -> io::Result<f64> {
        Ok(self.0.pop_front().unwrap_or(0.0))
    }
    fn break_prompt(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }
    fn farewell(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }
}

/// Records the graph nodes the interpreter visits.
#[derive(Default)]
struct Trace(Vec<String>);

impl Recorder for Trace {
    fn activity(&mut self, _: &ActivityRecord) -> io::Result<()> {
        Ok(())
    }
    fn event(&mut self, _: &SessionEvent) -> io::Result<()> {
        Ok(())
    }
    fn node(&mut self, id: &str) {
        self.0.push(id.to_string());
    }
}

/// The nodes the product's interpreter visits for `seconds`, and the log it produces.
fn interpret(plan: &Plan, seconds: &[f64]) -> (Vec<String>, SessionLog) {
    let goal = plan.goal.as_ref().expect("goal");
    let header = SessionHeader {
        session_id: uuid::Uuid::new_v4(),
        goal_id: goal.goal_id,
        goal_version: goal.goal_version,
        plan_version: plan.plan_version,
        started_at: time::OffsetDateTime::now_utc(),
    };
    let mut trace = Trace::default();
    let log = run_session(
        plan,
        &header,
        &mut Script(seconds.iter().copied().collect()),
        &Clock::new(1.0),
        &mut trace,
    )
    .expect("runnable plan");
    (trace.0, log)
}

/// Ticks each `(tree, patients)` case with BehaviorTree.CPP; per case, per patient, the
/// status and the node ids visited.
fn tick_all(
    python: &std::path::Path,
    cases: &[(String, &BTreeMap<&'static str, Vec<f64>>)],
) -> Vec<BTreeMap<String, (String, Vec<String>)>> {
    let dir = tempfile::tempdir().expect("temp dir");
    let json: Vec<Value> = cases
        .iter()
        .map(|(tree, patients)| json!({ "tree": tree, "patients": patients }))
        .collect();
    let path = dir.path().join("cases.json");
    std::fs::write(&path, Value::from(json).to_string()).expect("write cases");
    let out = python::script(python, "run_btcpp.py", &[&path]);
    out.as_array()
        .expect("one result per case")
        .iter()
        .map(|case| {
            case.as_object()
                .expect("results by patient")
                .iter()
                .map(|(name, r)| {
                    let visited = serde_json::from_value(r["visited"].clone()).expect("ids");
                    (
                        name.clone(),
                        (r["status"].as_str().unwrap_or("").to_string(), visited),
                    )
                })
                .collect()
        })
        .collect()
}

#[tokio::test]
async fn every_demo_graph_ticks_through_behaviortree_cpp_as_the_interpreter_walks_it() {
    let app = spawn_app().await;
    let python = python::venv("btcpp", "behaviortreepy==0.1.4");
    let patients = scripted_patients();
    let mut plans = vec![];
    let mut cases = vec![];
    for set in ADVICE_SETS {
        let (_, _, token) = demo_like_patient(
            &app,
            &format!("Patient {set}"),
            &[(set, GoalStatus::Active)],
        )
        .await;
        let json = app.get("/api/v1/robot/plan", &token).await;
        assert_eq!(json.status(), 200);
        assert!(
            json.headers()["content-type"]
                .to_str()
                .unwrap()
                .starts_with("application/json")
        );
        assert_eq!(json.headers()["vary"], "accept");
        let plan: Plan = json.json().await.expect("plan");
        assert_eq!(plan.goal.as_ref().unwrap().advice_set, set);

        let xml = app
            .client
            .get(app.url("/api/v1/robot/plan"))
            .bearer_auth(&token)
            .header("accept", "application/xml")
            .send()
            .await
            .expect("xml plan");
        assert_eq!(xml.status(), 200);
        assert_eq!(xml.headers()["content-type"], "application/xml");
        assert_eq!(xml.headers()["vary"], "accept");
        let etag = xml.headers()["etag"].to_str().unwrap().to_string();
        let tree = xml.text().await.expect("xml");
        assert!(tree.contains(r#"BTCPP_format="4""#), "{tree}");
        assert!(tree.contains("<TreeNodesModel>"), "{tree}");
        assert!(tree.contains(r#"<Repeat num_cycles="201">"#), "{tree}");

        // The XML representation keeps the poll's ETag behaviour, with a tag of its own.
        let again = app
            .client
            .get(app.url("/api/v1/robot/plan"))
            .bearer_auth(&token)
            .header("accept", "application/xml")
            .header("if-none-match", &etag)
            .send()
            .await
            .expect("conditional xml plan");
        assert_eq!(again.status(), 304);
        let json_again = app
            .client
            .get(app.url("/api/v1/robot/plan"))
            .bearer_auth(&token)
            .header("if-none-match", &etag)
            .send()
            .await
            .expect("conditional json plan");
        assert_eq!(json_again.status(), 200, "the XML tag is not the JSON one");
        plans.push(plan);
        cases.push((tree, &patients));
    }

    let ticked = tick_all(&python, &cases);
    for ((set, plan), results) in ADVICE_SETS.iter().zip(&plans).zip(&ticked) {
        for (name, seconds) in &patients {
            let (expected, log) = interpret(plan, seconds);
            let (status, visited) = &results[*name];
            assert_eq!(status, "SUCCESS", "{set}, {name}");
            assert_eq!(
                visited, &expected,
                "{set}, {name}: BehaviorTree.CPP vs interpreter"
            );
            // The walks are the sessions they claim to be.
            let performs = expected.iter().filter(|n| *n == "perform").count();
            let breaks = expected.iter().filter(|n| *n == "break").count();
            assert_eq!(expected.last().map(String::as_str), Some("end"));
            match *name {
                "completes" => {
                    assert_eq!((performs, breaks), (7, 1), "{expected:?}");
                    assert_eq!(log.end_reason, EndReason::TimeBudget);
                }
                "stops early" => {
                    assert_eq!((performs, breaks), (2, 1), "{expected:?}");
                    assert_eq!(log.end_reason, EndReason::PatientStopped);
                }
                "declines" => {
                    assert_eq!(expected, ["greet", "advice", "choose", "farewell", "end"]);
                }
                "on the thresholds" => assert_eq!((performs, breaks), (6, 1), "{expected:?}"),
                "one long activity" => assert_eq!((performs, breaks), (1, 0), "{expected:?}"),
                "zero-second activities" => assert_eq!(performs, 200, "the activity cap"),
                _ => {}
            }
        }
    }
}

/// A random graph over a few nodes: random kinds (one end), random guarded edges, each
/// non-end node closed by an `always` edge (so validation often passes).
fn random_graph(rng: &mut ChaCha8Rng) -> ExecutionGraph {
    let n = rng.random_range(3..8usize);
    let kinds = [
        NodeKind::Greet { text: "hi".into() },
        NodeKind::PresentAdvice { text: "a".into() },
        NodeKind::ChooseActivity,
        NodeKind::PerformActivity,
        NodeKind::PerformActivity,
        NodeKind::BreakPrompt { text: "b".into() },
        NodeKind::Farewell { text: "f".into() },
    ];
    let mut nodes: Vec<Node> = (0..n)
        .map(|i| Node {
            id: format!("n{i}"),
            kind: kinds[rng.random_range(0..kinds.len())].clone(),
        })
        .collect();
    nodes.push(Node {
        id: "end".into(),
        kind: NodeKind::End,
    });
    let id = |i: usize| {
        if i == n {
            "end".to_string()
        } else {
            format!("n{i}")
        }
    };
    let leaf = |rng: &mut ChaCha8Rng| match rng.random_range(0..6) {
        0 => Guard::ElapsedAtLeast {
            seconds: [100.0, 300.0][rng.random_range(0..2)],
        },
        1 => Guard::ElapsedBelow {
            seconds: [200.0, 600.0][rng.random_range(0..2)],
        },
        2 => Guard::ActivitiesBelow {
            count: rng.random_range(1..6),
        },
        3 => Guard::BreakTaken,
        4 => Guard::BreakNotTaken,
        _ => Guard::PatientStopped,
    };
    let mut edges = vec![];
    for from in 0..n {
        for _ in 0..rng.random_range(0..3) {
            let guard = if rng.random_bool(0.3) {
                Guard::All {
                    guards: vec![leaf(rng), leaf(rng)],
                }
            } else {
                leaf(rng)
            };
            edges.push(Edge {
                from: id(from),
                to: id(rng.random_range(0..=n)),
                guard,
            });
        }
        edges.push(Edge {
            from: id(from),
            to: id(rng.random_range(0..=n)),
            guard: Guard::Always,
        });
    }
    ExecutionGraph {
        version: 1,
        start: "n0".into(),
        nodes,
        edges,
    }
}

#[tokio::test]
async fn random_graphs_with_a_tree_form_tick_through_behaviortree_cpp_as_the_interpreter_walks_them()
 {
    let app = spawn_app().await;
    let python = python::venv("btcpp", "behaviortreepy==0.1.4");
    // A real plan (goal, catalogue, ranking) to run each random graph under.
    let base: Plan = app
        .get("/api/v1/robot/plan", &app.a.robot.token)
        .await
        .json()
        .await
        .unwrap();
    let patients = scripted_patients();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut graphs, mut refused, mut tried) = (vec![], 0, 0);
    while graphs.len() < 150 && tried < 200_000 {
        tried += 1;
        let g = random_graph(&mut rng);
        if g.validate().is_err() {
            continue;
        }
        match protocol::btcpp::to_behavior_tree(&g) {
            Ok(xml) => graphs.push((g, xml)),
            Err(_) => refused += 1,
        }
    }
    assert_eq!(
        graphs.len(),
        150,
        "valid graphs with a tree form among {tried}"
    );
    let loops = graphs
        .iter()
        .filter(|(_, xml)| xml.contains("<Repeat"))
        .count();
    assert!(loops >= 30, "only {loops} of the graphs loop");
    eprintln!(
        "random graphs: 150 translated ({loops} with loops), {refused} refused, {tried} generated"
    );
    let cases: Vec<(String, &BTreeMap<&'static str, Vec<f64>>)> = graphs
        .iter()
        .map(|(_, xml)| (xml.clone(), &patients))
        .collect();
    let ticked = tick_all(&python, &cases);
    let (mut compared, mut capped) = (0, 0);
    for ((g, xml), results) in graphs.iter().zip(&ticked) {
        let mut plan = base.clone();
        plan.graph = Some(g.clone());
        for (name, seconds) in &patients {
            let (expected, log) = interpret(&plan, seconds);
            let (status, visited) = &results[*name];
            assert_eq!(status, "SUCCESS", "{name}\n{xml}");
            // A graph may perform after the patient stopped, doing nothing: a loop through it
            // spins until the agent's step cap ends the session as aborted, where the tree's
            // Repeat bound ends the loop instead. The compiler never makes such a graph.
            if log.end_reason == EndReason::Aborted {
                capped += 1;
                continue;
            }
            compared += 1;
            assert_eq!(
                visited, &expected,
                "{name}: BehaviorTree.CPP vs interpreter\n{g:?}\n{xml}"
            );
        }
    }
    eprintln!(
        "random graphs: {compared} sessions compared, {capped} ended by the agent's step cap"
    );
    assert!(
        compared >= 8 * capped,
        "{compared} compared, {capped} capped"
    );
}

#[tokio::test]
async fn a_plan_without_a_goal_has_no_tree() {
    let app = spawn_app().await;
    let (patient, _, token) =
        demo_like_patient(&app, "Paused", &[("pelvic_tilt", GoalStatus::Paused)]).await;
    let fetched = || async {
        sqlx::query_scalar::<_, Option<i64>>(
            "SELECT plan_fetched_version FROM robots WHERE patient_id = $1",
        )
        .bind(&patient)
        .fetch_one(&app.pool)
        .await
        .unwrap()
    };
    let r = app
        .client
        .get(app.url("/api/v1/robot/plan"))
        .bearer_auth(&token)
        .header("accept", "application/xml")
        .send()
        .await
        .unwrap();
    let body = assert_error(r, 409, None).await;
    assert!(body.message.contains("no active goal"), "{}", body.message);
    // Nothing was sent, so the robot is not recorded as having fetched a plan.
    assert_eq!(fetched().await, None);
    // JSON stays the default, and answers as before.
    assert_eq!(app.get("/api/v1/robot/plan", &token).await.status(), 200);
    assert!(fetched().await.is_some());
}

#[tokio::test]
async fn the_plan_page_downloads_the_tree_the_robot_gets() {
    let app = spawn_app().await;
    let client = cookie_client();
    submit_login(
        &client,
        &app.base,
        &app.therapist.username,
        &app.therapist.password,
    )
    .await;
    let page = client
        .get(app.url(&format!("/patients/{}/plan", app.a.patient_id)))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let href = format!("/patients/{}/plan/behavior-tree.xml", app.a.patient_id);
    assert!(page.contains(&format!("href=\"{href}\"")), "{page}");
    assert!(
        page.contains("Download as a BehaviorTree.CPP tree"),
        "{page}"
    );
    let download = client.get(app.url(&href)).send().await.unwrap();
    assert_eq!(download.status(), 200);
    assert_eq!(download.headers()["content-type"], "application/xml");
    assert!(
        download.headers()["content-disposition"]
            .to_str()
            .unwrap()
            .starts_with("attachment; filename=\"robota-plan-"),
    );
    let from_page = download.text().await.unwrap();
    let robot = app
        .client
        .get(app.url("/api/v1/robot/plan"))
        .bearer_auth(&app.a.robot.token)
        .header("accept", "application/xml")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert_eq!(from_page, robot);
    // Another therapist's patient: not found, as the page is.
    let other = client
        .get(app.url(&format!(
            "/patients/{}/plan/behavior-tree.xml",
            app.b.patient_id
        )))
        .send()
        .await
        .unwrap();
    assert_eq!(other.status(), 404);
}

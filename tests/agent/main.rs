//! End-to-end tests of the robot agent: the real `server` binary (demo data) and the real
//! `robot-agent` binary on 127.0.0.1, each test with its own database and data directories.
use std::time::Duration;

use robota_e2e::agent::{Robot, Server, reported_sessions};
use serde_json::{Value, json};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};

const MINUTE: Duration = Duration::from_secs(60);

/// The robot's first contact: `robot-agent sync` fetches and caches the plan from
/// `GET /api/v1/robot/plan`.
async fn prime_plan(_server: &Server, robot: &Robot) {
    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    let cached: Value = serde_json::from_slice(
        &std::fs::read(robot.data.join("plan.json")).expect("a cached plan"),
    )
    .unwrap();
    assert!(
        cached["plan"]["goal"].is_object(),
        "the demo robot has an active goal: {cached}"
    );
    assert!(cached["plan"]["graph"].is_object(), "{cached}");
}

fn sorted(mut v: Vec<String>) -> Vec<String> {
    v.sort();
    v
}

#[tokio::test]
async fn ten_simulated_sessions_are_stored_exactly_once() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());
    prime_plan(&server, &robot).await;

    let (code, _, err) = robot
        .run(
            &[
                "run",
                "--simulate",
                "back_lover",
                "--seed",
                "11",
                "--speed",
                "1000",
                "--sessions",
                "10",
            ],
            2 * MINUTE,
        )
        .await;
    assert_eq!(code, 0, "{err}");
    let ran = reported_sessions(&err);
    assert_eq!(ran.len(), 10, "{err}");
    assert_eq!(robot.queued(), 0);
    assert_eq!(
        sorted(server.session_ids(&robot.patient).await),
        sorted(ran.clone())
    );

    // Another sync round re-sends nothing and the server still holds each session once.
    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    assert_eq!(server.session_ids(&robot.patient).await.len(), 10);
    let status = robot.status().await;
    assert_eq!(status["queued_sessions"], 0);
    assert_eq!(status["sessions_uploaded"], 10);
    assert!(status["last_contact"].is_string(), "{status}");

    // The logs arrived as the agent ran them: simulated time, consistent and in the past.
    let log = server.session(&robot.patient, &ran[0]).await;
    assert!(
        ["time_budget", "patient_stopped"].contains(&log["end_reason"].as_str().unwrap()),
        "{log}"
    );
}

#[tokio::test]
async fn sessions_run_while_the_server_is_down_all_arrive_once_after_it_returns() {
    let tmp = tempfile::tempdir().unwrap();
    let mut server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());
    prime_plan(&server, &robot).await;
    // The robot has talked to the server (and cached its plan) before the server goes away.
    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    let port = server.port;
    server.stop().await;

    let child = robot
        .cmd(&[
            "run",
            "--simulate",
            "average",
            "--seed",
            "5",
            "--speed",
            "1000",
            "--sessions",
            "5",
            "--drain-secs",
            "120",
        ])
        .spawn()
        .unwrap();
    // All five sessions run and queue up on disk while the server is unreachable.
    let mut waited = 0;
    while robot.queued() < 5 {
        assert!(
            waited < 600,
            "the agent did not queue 5 sessions while the server was down"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
        waited += 1;
    }
    tokio::time::sleep(Duration::from_secs(2)).await; // a few failed upload attempts
    assert_eq!(robot.queued(), 5);

    let server = Server::start_on(tmp.path(), port).await;
    let out = tokio::time::timeout(2 * MINUTE, child.wait_with_output())
        .await
        .unwrap()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let ran = reported_sessions(&err);
    assert_eq!(ran.len(), 5, "{err}");
    assert!(
        err.contains("upload failed"),
        "uploads were tried while the server was down: {err}"
    );
    assert_eq!(
        sorted(server.session_ids(&robot.patient).await),
        sorted(ran)
    );
    assert_eq!(robot.queued(), 0);
}

#[tokio::test]
async fn an_agent_killed_during_an_upload_delivers_the_log_exactly_once() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());
    prime_plan(&server, &robot).await;

    // The hook stops the agent after the server answered 201 and before the log is removed from
    // the outbox: the worst moment to die.
    let mut child = robot
        .cmd(&[
            "run",
            "--simulate",
            "average",
            "--seed",
            "3",
            "--speed",
            "1000",
            "--sessions",
            "1",
        ])
        .env("ROBOTA_AGENT_TEST_PAUSE_AFTER_ACK", "1")
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut session = None;
    let found = tokio::time::timeout(MINUTE, async {
        while let Some(line) = lines.next_line().await.unwrap() {
            if let Some(id) = reported_sessions(&line).pop() {
                session = Some(id);
            }
            if line.contains("test hook: acknowledged") {
                return true;
            }
        }
        false
    })
    .await
    .unwrap();
    assert!(found, "the agent never reached the upload");
    let session = session.expect("the agent reported its session");
    assert_eq!(
        server.session_ids(&robot.patient).await,
        vec![session.clone()],
        "the server stored it"
    );
    assert_eq!(robot.queued(), 1, "the log is still in the outbox");
    child.kill().await.unwrap(); // SIGKILL
    child.wait().await.unwrap();

    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    assert_eq!(robot.queued(), 0);
    assert_eq!(server.session_ids(&robot.patient).await, vec![session]);
}

#[tokio::test]
async fn a_session_cut_off_by_a_crash_is_uploaded_as_aborted_with_what_was_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());
    prime_plan(&server, &robot).await;

    // At 20× a 600 s session takes 30 s: long enough to pull the plug in the middle.
    let mut child = robot
        .cmd(&[
            "run",
            "--simulate",
            "back_lover",
            "--seed",
            "8",
            "--speed",
            "20",
            "--sessions",
            "1",
        ])
        .spawn()
        .unwrap();
    let journal_dir = robot.data.join("journal");
    let activities_in_journal = || -> usize {
        std::fs::read_dir(&journal_dir)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .filter_map(|e| std::fs::read_to_string(e.path()).ok())
            .map(|t| {
                t.lines()
                    .filter(|l| l.contains("\"entry\":\"activity\""))
                    .count()
            })
            .sum()
    };
    let mut waited = 0;
    while activities_in_journal() < 2 {
        assert!(waited < 600, "no activities were journaled");
        tokio::time::sleep(Duration::from_millis(100)).await;
        waited += 1;
    }
    child.kill().await.unwrap(); // power cut
    child.wait().await.unwrap();
    let recorded = activities_in_journal();
    assert!(server.session_ids(&robot.patient).await.is_empty());

    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    let ids = server.session_ids(&robot.patient).await;
    assert_eq!(ids.len(), 1, "{err}");
    let log = server.session(&robot.patient, &ids[0]).await;
    assert_eq!(log["end_reason"], "aborted");
    assert_eq!(log["activities"].as_array().unwrap().len(), recorded);
}

/// The option lines of one menu ("  2. Wrists stretch, standing"): (number, text).
fn menu_lines(menu: &str) -> Vec<(usize, String)> {
    menu.lines()
        .map_while(|l| {
            let (n, text) = l.trim_start().split_once(". ")?;
            Some((n.parse().ok()?, text.to_string()))
        })
        .collect()
}

#[tokio::test]
async fn a_person_at_the_terminal_reads_a_short_plain_menu_and_the_log_matches_their_choices() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());
    prime_plan(&server, &robot).await;
    let cached: Value =
        serde_json::from_slice(&std::fs::read(robot.data.join("plan.json")).unwrap()).unwrap();
    let catalogue = cached["plan"]["catalogue"].as_array().unwrap().clone();
    let ranking = cached["plan"]["ranking"].as_array().unwrap().clone();
    assert!(ranking.len() > 4, "more options than the short menu shows");

    let mut child = robot
        .cmd(&["run", "--interactive", "--sessions", "1"])
        .stdin(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Start, read the advice, pick the 2nd option and finish it; then "Something else…", the 3rd
    // of the rest, finish it; done.
    let script = "\n\n2\n\n5\n3\n\n0\n";
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(script.as_bytes()).await.unwrap();
    drop(stdin);
    let out = tokio::time::timeout(MINUTE, child.wait_with_output())
        .await
        .unwrap()
        .unwrap();
    let screen = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}\n{screen}");
    for expected in [
        "Advice: ",
        "Choose an exercise",
        "0. I am done for today",
        "Something else…",
        "Other exercises:",
        "Press Enter when you have finished",
    ] {
        assert!(
            screen.contains(expected),
            "missing {expected:?} in:\n{screen}"
        );
    }
    assert!(
        screen.matches("Robot: ").count() >= 2,
        "greeting and farewell:\n{screen}"
    );

    // What the patient reads: titles in words, no ids, scores or model reasons.
    for staff_only in [
        "[",
        "advised today",
        "prefers",
        "likes",
        "dislikes",
        "just did",
        "score",
    ] {
        assert!(
            !screen.contains(staff_only),
            "{staff_only:?} on the patient's screen:\n{screen}"
        );
    }
    for c in &catalogue {
        let id = c["id"].as_str().unwrap();
        assert!(
            !screen.contains(id),
            "option id {id} on the patient's screen:\n{screen}"
        );
    }
    let title_of = |id: &str| -> String {
        let c = catalogue.iter().find(|c| c["id"] == id).unwrap();
        c["title"].as_str().unwrap().to_string()
    };
    let id_of = |text: &str| -> String {
        let c = catalogue
            .iter()
            .find(|c| text.starts_with(c["title"].as_str().unwrap()))
            .unwrap_or_else(|| panic!("{text:?} is no option's title"));
        c["id"].as_str().unwrap().to_string()
    };
    let menus: Vec<&str> = screen.split("Choose an exercise").skip(1).collect();
    assert_eq!(menus.len(), 3, "{screen}");
    // The first menu: the first four of the plan's ranking, then "Something else…".
    let first = menu_lines(menus[0].split_once('\n').unwrap().1);
    let shown: Vec<String> = first.iter().map(|(_, t)| t.clone()).collect();
    let advised: Vec<&str> = cached["plan"]["goal"]["target_groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g.as_str().unwrap())
        .collect();
    let top4: Vec<String> = ranking[..4]
        .iter()
        .map(|r| {
            let id = r["option"].as_str().unwrap();
            let group = id.split('.').next().unwrap();
            let note = if advised.contains(&group) {
                " — today's advice"
            } else {
                ""
            };
            format!("{}{note}", title_of(id))
        })
        .collect();
    assert_eq!(shown[..4], top4[..], "{screen}");
    assert_eq!(shown[4], "Something else…");
    assert_eq!(
        first.len(),
        6,
        "four options, something else, done: {first:?}"
    );
    for (_, text) in &first[..4] {
        assert!(
            ["standing", "seated", "lying"]
                .iter()
                .any(|w| text.contains(w)),
            "posture in words: {text}"
        );
        assert!(
            !text.chars().any(|c| c.is_ascii_digit()),
            "no numbers: {text}"
        );
    }
    let picked_first = id_of(&first[1].1);
    // The second menu's "Something else…" list: the rest of the ranking after that activity.
    let rest = menus[1].split("Other exercises:").nth(1).expect("the rest");
    let rest = menu_lines(rest.split_once('\n').unwrap().1);
    assert!(rest.len() >= 10, "the rest of the options: {rest:?}");
    assert_eq!(rest.last().unwrap().1, "Back to the first choices");
    let picked_second = id_of(&rest[2].1);

    let ids = reported_sessions(&err);
    assert_eq!(ids.len(), 1, "{err}");
    assert_eq!(server.session_ids(&robot.patient).await, ids);
    let log = server.session(&robot.patient, &ids[0]).await;
    let done: Vec<String> = log["activities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["option"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(done, vec![picked_first, picked_second]);
    assert_eq!(log["end_reason"], "patient_stopped");
}

#[tokio::test]
async fn a_refused_token_stops_the_agent_with_its_own_exit_code() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());
    std::fs::write(&robot.token_file, "rbt_not_a_real_token").unwrap();
    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 5, "{err}");
    assert!(err.contains("refused the robot token"), "{err}");
    assert!(
        !err.contains("rbt_not_a_real_token"),
        "the token must never be printed: {err}"
    );
}

#[tokio::test]
async fn configuration_errors_have_distinct_exit_codes() {
    let tmp = tempfile::tempdir().unwrap();
    let robot = Robot {
        data: tmp.path().join("data"),
        token_file: tmp.path().join("token"),
        patient: String::new(),
        server_url: "http://127.0.0.1:9".into(),
    };
    std::fs::write(&robot.token_file, "rbt_x").unwrap();

    let (code, _, err) = robot
        .run(&["--server", "localhost:8080", "sync"], MINUTE)
        .await;
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("bad server URL"), "{err}");

    let (code, _, err) = robot
        .run(&["--token-file", "/nonexistent/token", "sync"], MINUTE)
        .await;
    assert_eq!(code, 4, "{err}");

    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let (code, _, err) = robot
        .run(
            &["--data-dir", file.join("data").to_str().unwrap(), "sync"],
            MINUTE,
        )
        .await;
    assert_eq!(code, 6, "{err}");
    assert!(err.contains("data directory"), "{err}");

    let (code, _, err) = robot
        .run(&["run", "--simulate", "no_such_preset"], MINUTE)
        .await;
    assert_eq!(code, 8, "{err}");
}

#[tokio::test]
async fn a_log_the_server_refuses_is_moved_aside_and_does_not_block_the_queue() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());
    prime_plan(&server, &robot).await;
    // A log naming an option the catalogue does not have, queued ahead of a good session.
    let outbox = robot.data.join("outbox");
    std::fs::create_dir_all(&outbox).unwrap();
    let plan: Value =
        serde_json::from_slice(&std::fs::read(robot.data.join("plan.json")).unwrap()).unwrap();
    let goal = &plan["plan"]["goal"];
    let bad = uuid::Uuid::new_v4();
    let log = json!({"session_id": bad, "goal_id": goal["goal_id"], "goal_version": goal["goal_version"],
        "plan_version": 1, "started_at": "2026-01-01T10:00:00Z", "ended_at": "2026-01-01T10:05:00Z",
        "end_reason": "patient_stopped",
        "activities": [{"option": "elbow.standing", "started_at": "2026-01-01T10:01:00Z", "duration_s": 60.0}],
        "events": []});
    std::fs::write(
        outbox.join(format!("{bad}.json")),
        serde_json::to_vec(&log).unwrap(),
    )
    .unwrap();

    let (code, _, err) = robot
        .run(
            &[
                "run",
                "--simulate",
                "average",
                "--seed",
                "2",
                "--speed",
                "1000",
                "--sessions",
                "1",
            ],
            MINUTE,
        )
        .await;
    assert_eq!(code, 0, "{err}");
    let good = reported_sessions(&err);
    assert_eq!(
        server.session_ids(&robot.patient).await,
        good,
        "the good session got through"
    );
    assert_eq!(robot.queued(), 0);
    let rejected = robot.data.join("rejected");
    assert!(rejected.join(format!("{bad}.json")).is_file());
    let why: Value =
        serde_json::from_slice(&std::fs::read(rejected.join(format!("{bad}.error.json"))).unwrap())
            .unwrap();
    assert_eq!(why["status"], 422, "{why}");
    assert_eq!(why["error"]["field"], "activities[0].option", "{why}");
    assert_eq!(robot.status().await["rejected_sessions"], 1);
}

#[tokio::test]
async fn an_archived_patients_sessions_are_kept_aside_not_retried_forever() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());
    prime_plan(&server, &robot).await;
    // A session run before the archive (the robot was offline), still waiting in the outbox.
    let outbox = robot.data.join("outbox");
    std::fs::create_dir_all(&outbox).unwrap();
    let plan: Value =
        serde_json::from_slice(&std::fs::read(robot.data.join("plan.json")).unwrap()).unwrap();
    let goal = &plan["plan"]["goal"];
    let id = uuid::Uuid::new_v4();
    let log = json!({"session_id": id, "goal_id": goal["goal_id"], "goal_version": goal["goal_version"],
        "plan_version": 1, "started_at": "2026-01-01T10:00:00Z", "ended_at": "2026-01-01T10:05:00Z",
        "end_reason": "patient_stopped",
        "activities": [{"option": "back.standing", "started_at": "2026-01-01T10:01:00Z", "duration_s": 60.0}],
        "events": []});
    std::fs::write(
        outbox.join(format!("{id}.json")),
        serde_json::to_vec(&log).unwrap(),
    )
    .unwrap();
    let (status, body) = server
        .post(&format!("/patients/{}/archive", robot.patient), &json!({}))
        .await;
    assert_eq!(status, 200, "{body}");

    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    assert_eq!(robot.queued(), 0, "not left in the outbox to retry");
    let rejected = robot.data.join("rejected");
    assert!(rejected.join(format!("{id}.json")).is_file());
    let why: Value =
        serde_json::from_slice(&std::fs::read(rejected.join(format!("{id}.error.json"))).unwrap())
            .unwrap();
    assert_eq!(why["status"], 409, "{why}");

    // A later sync sends nothing again; the server stored nothing.
    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains(&id.to_string()), "not sent again: {err}");
    assert_eq!(robot.queued(), 0);
    assert_eq!(robot.status().await["rejected_sessions"], 1);
    assert!(server.session_ids(&robot.patient).await.is_empty());
}

#[tokio::test]
async fn a_goal_edit_reaches_the_next_session_and_unchanged_plans_travel_as_304s() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(tmp.path()).await;
    let robot = Robot::new(&server, 0, tmp.path());

    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    let cached = || -> Value {
        serde_json::from_slice(&std::fs::read(robot.data.join("plan.json")).unwrap()).unwrap()
    };
    let first = cached();
    let etag = first["etag"]
        .as_str()
        .expect("the server sent an ETag")
        .to_string();
    let v1 = first["plan"]["plan_version"].as_i64().unwrap();
    let goal = first["plan"]["goal"].clone();

    // Nothing changed: the next poll is a 304, so the cached plan is not even rewritten.
    let (code, _, err) = robot.run(&["sync"], MINUTE).await;
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        cached()["fetched_at"],
        first["fetched_at"],
        "an unchanged plan came back as a 200"
    );
    let (token, _) = server.robot(0);
    let r = reqwest::Client::new()
        .get(format!("{}/api/v1/robot/plan", server.url()))
        .bearer_auth(&token)
        .header("If-None-Match", &etag)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), reqwest::StatusCode::NOT_MODIFIED);

    // The therapist edits the goal: the next session runs under the new goal version.
    let goal_id = goal["goal_id"].as_str().unwrap();
    let edited = server
        .patch(
            &format!("/patients/{}/goals/{goal_id}", robot.patient),
            &json!({"advice_text": "Keep your back straight while you stretch."}),
        )
        .await;
    let new_version = edited["current_version"].as_i64().unwrap();
    assert!(new_version > goal["goal_version"].as_i64().unwrap());

    let (code, _, err) = robot
        .run(
            &[
                "run",
                "--simulate",
                "average",
                "--seed",
                "4",
                "--speed",
                "1000",
                "--sessions",
                "1",
            ],
            MINUTE,
        )
        .await;
    assert_eq!(code, 0, "{err}");
    let now = cached();
    assert!(now["plan"]["plan_version"].as_i64().unwrap() > v1, "{now}");
    assert_eq!(
        now["plan"]["goal"]["advice_text"],
        "Keep your back straight while you stretch."
    );
    let ids = reported_sessions(&err);
    let log = server.session(&robot.patient, &ids[0]).await;
    assert_eq!(log["goal_version"].as_i64(), Some(new_version));
    // The upload itself may publish a newer plan (a new model), so the session's plan is the
    // post-edit one, not necessarily the latest.
    let ran_under = log["plan_version"].as_i64().unwrap();
    assert!(
        ran_under > v1 && ran_under <= now["plan"]["plan_version"].as_i64().unwrap(),
        "{log}"
    );
}

//! Real agents for the fault tests: `robot-agent run --simulate` with an accelerated clock, the
//! sessions each reports finished (read from its stderr over all its runs), and the drain at the
//! end (`robot-agent sync` until every outbox is empty).
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use robota_e2e::agent::Robot;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::Child;

/// The simulated patients the agents play, one per demo robot.
pub const PRESETS: [&str; 4] = [
    "back_lover",
    "wrist_avoider",
    "variety_seeker",
    "short_sessions",
];

/// Session ids an agent printed as finished (with their activity count) or recovered from its
/// journal (count unknown), over all its runs.
pub type Reported = Arc<Mutex<HashMap<String, Option<i64>>>>;

fn parse_reported(line: &str) -> Option<(String, Option<i64>)> {
    let rest = line.strip_prefix("robot-agent: session ")?;
    let mut words = rest.split_whitespace();
    let first = words.next()?;
    if let Some((_, after)) = rest.split_once(" done: ") {
        // "session 3/100000 <uuid> done: 5 activities, …"
        let id = words.next()?.to_string();
        let n = after.split_whitespace().next().and_then(|w| w.parse().ok());
        return Some((id, n));
    }
    rest.contains("was cut off")
        .then(|| (first.to_string(), None))
}

/// Notes a session an agent's stderr line reports, if it reports one.
pub fn note(reported: &Reported, line: &str) {
    if let Some((id, n)) = parse_reported(line) {
        let mut r = reported.lock().unwrap();
        let e = r.entry(id).or_insert(n);
        if e.is_none() {
            *e = n;
        }
    }
}

/// Starts `robot`'s agent on an endless simulated session loop, noting what it reports.
pub fn start_agent(robot: &Robot, preset: &str, seed: u64, reported: &Reported) -> Child {
    let seed = seed.to_string();
    let mut child = robot
        .cmd(&[
            "run",
            "--simulate",
            preset,
            "--seed",
            &seed,
            "--speed",
            "1000",
            "--sessions",
            "100000",
            "--session-gap",
            "30",
        ])
        .spawn()
        .expect("spawn agent");
    let stderr = child.stderr.take().unwrap();
    let reported = reported.clone();
    tokio::spawn(async move {
        let mut lines = BufReader::new(stderr).lines();
        while let Ok(Some(l)) = lines.next_line().await {
            note(&reported, &l);
        }
    });
    let stdout = child.stdout.take().unwrap();
    tokio::spawn(async move {
        let mut lines = BufReader::new(stdout).lines();
        while let Ok(Some(_)) = lines.next_line().await {}
    });
    child
}

/// Quiescence on the robots' side: stops the session loops, then lets each agent drain its
/// outbox with `sync` (which also recovers a journal the last kill cut off). Asserts every
/// outbox ends empty and the server refused nothing (`rejected/` empty).
pub async fn drain(agents: &mut [Option<Child>], robots: &[Robot], reported: &Reported) {
    for c in agents.iter_mut() {
        if let Some(mut c) = c.take() {
            let _ = c.kill().await;
            let _ = c.wait().await;
        }
    }
    for r in robots {
        for _ in 0..30 {
            let (_code, _out, err) = r.run(&["sync"], Duration::from_secs(60)).await;
            err.lines().for_each(|l| note(reported, l));
            if r.queued() == 0 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(500)).await;
        }
        assert_eq!(r.queued(), 0, "outbox not empty");
        let rejected = std::fs::read_dir(r.data.join("rejected"))
            .map(|d| d.count())
            .unwrap_or(0);
        assert_eq!(
            rejected,
            0,
            "the server refused logs: see {}",
            r.data.join("rejected").display()
        );
    }
}

//! Keeping in step with the server: upload the outbox, poll the plan, send heartbeats.
//!
//! Each kind of request has its own backoff, so a failing plan endpoint does not hold up uploads
//! and the other way round. Only a refused token stops the agent; everything else is retried
//! (or, for a log the server refuses outright, moved aside).
use std::time::{Duration, Instant};

use protocol::Heartbeat;
use time::OffsetDateTime;

use crate::backoff::Backoff;
use crate::client::{Client, HttpError, PlanFetch};
use crate::datadir::DataDir;
use crate::error::{AgentError, Result};
use crate::outbox::{Outbox, Rejection};
use crate::plan_cache::{self, CachedPlan};
use crate::state::{self, AgentState};

/// How often to poll and beat, and how to back off.
#[derive(Debug, Clone)]
pub struct SyncSettings {
    /// Plan poll interval when all is well.
    pub poll: Duration,
    /// Heartbeat interval.
    pub heartbeat: Duration,
    /// First retry delay after a failure.
    pub backoff_base: Duration,
    /// Longest retry delay.
    pub backoff_cap: Duration,
}

impl Default for SyncSettings {
    fn default() -> Self {
        SyncSettings {
            poll: Duration::from_secs(60),
            heartbeat: Duration::from_secs(300),
            backoff_base: Duration::from_secs(1),
            backoff_cap: Duration::from_secs(300),
        }
    }
}

/// What one upload pass did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FlushReport {
    /// Logs acknowledged (new or already stored).
    pub sent: usize,
    /// Logs moved to `rejected/`.
    pub rejected: usize,
    /// Logs still queued.
    pub remaining: usize,
}

/// The sync side of the agent.
pub struct Syncer {
    client: Client,
    dir: DataDir,
    outbox: Outbox,
    settings: SyncSettings,
    plan: Option<CachedPlan>,
    state: AgentState,
    plan_backoff: Backoff,
    upload_backoff: Backoff,
    next_poll: Instant,
    next_heartbeat: Instant,
    /// Set when something the heartbeat reports changed, so the server hears of it promptly.
    heartbeat_due: bool,
    /// Test hook: stop dead after the server acknowledged a log and before it is removed, so a
    /// test can `kill -9` the agent at the worst moment.
    pause_after_ack: bool,
}

impl Syncer {
    /// A syncer over `dir`, starting from the cached plan if there is one.
    pub fn new(client: Client, dir: &DataDir, settings: SyncSettings) -> Self {
        let plan = match plan_cache::load(dir) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("robot-agent: ignoring the cached plan: {e}");
                None
            }
        };
        let now = Instant::now();
        Syncer {
            client,
            dir: dir.clone(),
            outbox: Outbox::new(dir),
            plan_backoff: Backoff::new(settings.backoff_base, settings.backoff_cap),
            upload_backoff: Backoff::new(settings.backoff_base, settings.backoff_cap),
            settings,
            plan,
            state: state::load(dir),
            next_poll: now,
            next_heartbeat: now,
            heartbeat_due: true,
            pause_after_ack: std::env::var_os("ROBOTA_AGENT_TEST_PAUSE_AFTER_ACK").is_some(),
        }
    }

    /// The plan to run the next session with. Callers take it at a session's start and keep their
    /// copy to the end, so a plan is only ever switched between sessions.
    pub fn plan(&self) -> Option<&CachedPlan> {
        self.plan.as_ref()
    }

    /// The outbox.
    pub fn outbox(&self) -> &Outbox {
        &self.outbox
    }

    /// Ask for a heartbeat at the next tick (e.g. after a session was queued).
    pub fn heartbeat_soon(&mut self) {
        self.heartbeat_due = true;
    }

    /// Do whatever is due: upload queued logs, poll the plan, beat. Fails only when the server
    /// refuses the token.
    pub fn tick(&mut self) -> Result<()> {
        if self.upload_backoff.ready() && !self.outbox.is_empty().unwrap_or(true) {
            self.flush()?;
        }
        if Instant::now() >= self.next_poll && self.plan_backoff.ready() {
            self.poll_plan()?;
        }
        if self.heartbeat_due || Instant::now() >= self.next_heartbeat {
            self.beat()?;
        }
        self.save_state();
        Ok(())
    }

    /// How long the caller may sleep before something is due.
    pub fn until_next(&self) -> Duration {
        let now = Instant::now();
        let mut d = self
            .next_poll
            .saturating_duration_since(now)
            .max(self.plan_backoff.remaining());
        d = d.min(self.next_heartbeat.saturating_duration_since(now));
        if !self.outbox.is_empty().unwrap_or(true) {
            d = d.min(self.upload_backoff.remaining());
        }
        d
    }

    fn contact(&mut self) {
        self.state.last_contact = Some(OffsetDateTime::now_utc());
        self.state.last_error = None;
    }

    fn failed(&mut self, what: &str, e: &HttpError) {
        self.state.last_error = Some(format!("{what}: {e}"));
    }

    fn save_state(&self) {
        if let Err(e) = state::store(&self.dir, &self.state) {
            eprintln!(
                "robot-agent: warning: cannot write {}: {e}",
                self.dir.state_file().display()
            );
        }
    }

    /// Upload queued logs oldest first until one fails with a retryable error.
    pub fn flush(&mut self) -> Result<FlushReport> {
        let mut report = FlushReport::default();
        let items = self
            .outbox
            .list()
            .map_err(|e| AgentError::data_dir(self.dir.outbox_dir(), e))?;
        let total = items.len();
        for item in items {
            let log = match self.outbox.read(&item) {
                Ok(l) => l,
                Err(why) => {
                    let r = Rejection {
                        status: None,
                        error: why.into(),
                        at: OffsetDateTime::now_utc(),
                    };
                    self.outbox
                        .reject(&item, &r)
                        .map_err(|e| AgentError::data_dir(&item.path, e))?;
                    report.rejected += 1;
                    continue;
                }
            };
            match self.client.post_session(&log) {
                Ok(_receipt) => {
                    if self.pause_after_ack {
                        eprintln!(
                            "robot-agent: test hook: acknowledged {} and pausing",
                            log.session_id
                        );
                        loop {
                            std::thread::sleep(Duration::from_secs(3600));
                        }
                    }
                    self.outbox
                        .acknowledge(&item)
                        .map_err(|e| AgentError::data_dir(&item.path, e))?;
                    self.contact();
                    self.state.last_upload = Some(OffsetDateTime::now_utc());
                    self.state.sessions_uploaded += 1;
                    self.upload_backoff.reset();
                    self.heartbeat_due = true;
                    report.sent += 1;
                }
                Err(HttpError::Unauthorized { status, message }) => {
                    return Err(AgentError::TokenRefused { status, message });
                }
                Err(HttpError::Refused { status, body }) => {
                    eprintln!(
                        "robot-agent: the server refused session {} (HTTP {status}): {body}; moved to rejected/",
                        log.session_id
                    );
                    let r = Rejection {
                        status: Some(status),
                        error: body,
                        at: OffsetDateTime::now_utc(),
                    };
                    self.outbox
                        .reject(&item, &r)
                        .map_err(|e| AgentError::data_dir(&item.path, e))?;
                    // The server answered: it is reachable, even though it said no.
                    self.state.last_contact = Some(OffsetDateTime::now_utc());
                    self.state.last_error = Some(format!(
                        "session {} refused with HTTP {status}",
                        log.session_id
                    ));
                    self.heartbeat_due = true;
                    report.rejected += 1;
                }
                Err(e) => {
                    let retry_after = match &e {
                        HttpError::Unavailable { retry_after, .. } => *retry_after,
                        _ => None,
                    };
                    let delay = self.upload_backoff.fail(retry_after);
                    self.failed("upload", &e);
                    if self.upload_backoff.failures() <= 1
                        || self.upload_backoff.failures().is_multiple_of(10)
                    {
                        eprintln!(
                            "robot-agent: upload failed ({e}); retrying in {:.1} s",
                            delay.as_secs_f64()
                        );
                    }
                    break;
                }
            }
        }
        report.remaining = total - report.sent - report.rejected;
        Ok(report)
    }

    /// Poll the plan once (conditional on the cached ETag).
    pub fn poll_plan(&mut self) -> Result<()> {
        let etag = self.plan.as_ref().and_then(|p| p.etag.clone());
        match self.client.get_plan(etag.as_deref()) {
            Ok(PlanFetch::NotModified) => {
                self.contact();
                self.plan_backoff.reset();
            }
            Ok(PlanFetch::Fresh { plan, etag }) => {
                self.contact();
                self.plan_backoff.reset();
                match plan_cache::check_plan(&plan) {
                    Ok(()) => {
                        let changed = self.plan.as_ref().is_none_or(|c| c.plan != *plan);
                        let cached = CachedPlan {
                            plan: *plan,
                            etag,
                            fetched_at: OffsetDateTime::now_utc(),
                        };
                        if changed {
                            eprintln!(
                                "robot-agent: plan version {} received",
                                cached.plan.plan_version
                            );
                            self.heartbeat_due = true;
                        }
                        plan_cache::store(&self.dir, &cached)
                            .map_err(|e| AgentError::data_dir(self.dir.plan_file(), e))?;
                        self.plan = Some(cached);
                        self.state.refused_plan = None;
                    }
                    Err(why) => {
                        let msg = format!("plan version {} refused: {why}", plan.plan_version);
                        if self.state.refused_plan.as_deref() != Some(msg.as_str()) {
                            eprintln!("robot-agent: {msg}; keeping the previous plan");
                        }
                        self.state.refused_plan = Some(msg);
                    }
                }
            }
            Err(HttpError::Unauthorized { status, message }) => {
                return Err(AgentError::TokenRefused { status, message });
            }
            Err(e) => {
                let retry_after = match &e {
                    HttpError::Unavailable { retry_after, .. } => *retry_after,
                    _ => None,
                };
                // A refusal (e.g. 404: no plan for this robot yet) is retried at the poll rate.
                let delay = if e.is_retryable() {
                    self.plan_backoff.fail(retry_after)
                } else {
                    self.settings.poll
                };
                if self.plan_backoff.failures() <= 1 {
                    eprintln!(
                        "robot-agent: plan poll failed ({e}); retrying in {:.1} s",
                        delay.as_secs_f64()
                    );
                }
                self.failed("plan", &e);
                self.next_poll = Instant::now() + delay;
                return Ok(());
            }
        }
        self.next_poll = Instant::now() + self.settings.poll;
        Ok(())
    }

    /// Send a heartbeat.
    pub fn beat(&mut self) -> Result<()> {
        let hb = Heartbeat {
            agent_version: env!("CARGO_PKG_VERSION").to_string(),
            plan_version: self.plan.as_ref().map(|p| p.plan.plan_version),
            queued_sessions: self
                .outbox
                .len()
                .unwrap_or(0)
                .try_into()
                .unwrap_or(u32::MAX),
        };
        self.heartbeat_due = false;
        self.next_heartbeat = Instant::now() + self.settings.heartbeat;
        match self.client.heartbeat(&hb) {
            Ok(()) => self.contact(),
            Err(HttpError::Unauthorized { status, message }) => {
                return Err(AgentError::TokenRefused { status, message });
            }
            // A lost heartbeat is not worth a retry: the next one carries the same news.
            Err(e) => self.failed("heartbeat", &e),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    //! The real server cannot be made to serve an invalid graph, a 503 with `Retry-After` or a
    //! 304 before its plan endpoint exists, so these paths are driven by a canned HTTP/1.1
    //! responder on 127.0.0.1. The end-to-end tests run the real server.
    use super::*;
    use crate::client::parse_server_url;
    use crate::outbox::tests::log;
    use crate::plan_cache::tests::plan;
    use std::io::{BufRead, BufReader, Read, Write};
    use std::net::TcpListener;
    use std::sync::{Arc, Mutex};

    type Seen = Arc<Mutex<Vec<String>>>;
    /// A canned answer: status line, extra headers, body.
    type Answer = (&'static str, Vec<(&'static str, String)>, String);

    /// Answers each request with the next canned `(status line, extra headers, body)`; records
    /// the request line and headers of each.
    fn responder(answers: Vec<Answer>) -> (String, Seen) {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let seen: Seen = Arc::default();
        let log = seen.clone();
        std::thread::spawn(move || {
            for (status, headers, body) in answers {
                let Ok((stream, _)) = listener.accept() else {
                    return;
                };
                let mut r = BufReader::new(stream.try_clone().unwrap());
                let mut head = String::new();
                let mut len = 0usize;
                loop {
                    let mut line = String::new();
                    r.read_line(&mut line).unwrap();
                    if line == "\r\n" || line.is_empty() {
                        break;
                    }
                    if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
                        len = v.trim().parse().unwrap();
                    }
                    head.push_str(&line);
                }
                let mut body_in = vec![0; len];
                r.read_exact(&mut body_in).unwrap();
                log.lock().unwrap().push(head);
                let mut w = stream;
                let mut resp = format!(
                    "HTTP/1.1 {status}\r\nconnection: close\r\ncontent-length: {}\r\n",
                    body.len()
                );
                for (k, v) in headers {
                    resp.push_str(&format!("{k}: {v}\r\n"));
                }
                resp.push_str("content-type: application/json\r\n\r\n");
                resp.push_str(&body);
                w.write_all(resp.as_bytes()).unwrap();
            }
        });
        (url, seen)
    }

    fn syncer(url: &str) -> (tempfile::TempDir, DataDir, Syncer) {
        let tmp = tempfile::tempdir().unwrap();
        let dir = DataDir::open(tmp.path()).unwrap();
        let client = Client::new(
            parse_server_url(url).unwrap(),
            "rbt_test",
            Duration::from_secs(5),
        )
        .unwrap();
        let s = Syncer::new(client, &dir, SyncSettings::default());
        (tmp, dir, s)
    }

    #[test]
    fn a_fetched_plan_is_cached_and_then_polled_with_its_etag() {
        let body = serde_json::to_string(&plan(5)).unwrap();
        let (url, seen) = responder(vec![
            ("200 OK", vec![("etag", "\"p5\"".into())], body),
            ("304 Not Modified", vec![], String::new()),
        ]);
        let (_t, dir, mut s) = syncer(&url);
        s.poll_plan().unwrap();
        assert_eq!(s.plan().unwrap().plan.plan_version, 5);
        let on_disk = plan_cache::load(&dir).unwrap().unwrap();
        assert_eq!(on_disk.etag.as_deref(), Some("\"p5\""));
        s.poll_plan().unwrap();
        assert_eq!(
            plan_cache::load(&dir).unwrap().unwrap(),
            on_disk,
            "a 304 leaves the cache alone"
        );
        let second = seen.lock().unwrap()[1].to_ascii_lowercase();
        assert!(second.contains("if-none-match: \"p5\""), "{second}");
        assert!(
            second.contains("authorization: bearer rbt_test"),
            "{second}"
        );
    }

    #[test]
    fn a_plan_with_an_invalid_graph_is_refused_and_the_previous_one_kept() {
        let mut bad = plan(6);
        bad.graph
            .as_mut()
            .unwrap()
            .edges
            .retain(|e| e.from != "bye"); // farewell can get stuck
        let (url, _) = responder(vec![
            (
                "200 OK",
                vec![("etag", "\"p5\"".into())],
                serde_json::to_string(&plan(5)).unwrap(),
            ),
            (
                "200 OK",
                vec![("etag", "\"p6\"".into())],
                serde_json::to_string(&bad).unwrap(),
            ),
        ]);
        let (_t, dir, mut s) = syncer(&url);
        s.poll_plan().unwrap();
        s.poll_plan().unwrap();
        assert_eq!(s.plan().unwrap().plan.plan_version, 5);
        assert_eq!(
            plan_cache::load(&dir).unwrap().unwrap().plan.plan_version,
            5
        );
        s.save_state();
        let st = state::load(&dir);
        assert!(
            st.refused_plan
                .as_deref()
                .is_some_and(|m| m.contains("version 6")),
            "{st:?}"
        );
    }

    #[test]
    fn a_busy_server_keeps_the_log_queued_and_its_retry_after_is_honoured() {
        let (url, _) = responder(vec![(
            "503 Service Unavailable",
            vec![("retry-after", "7".into())],
            "{}".into(),
        )]);
        let (_t, _dir, mut s) = syncer(&url);
        s.outbox()
            .enqueue(&log(OffsetDateTime::now_utc() - time::Duration::hours(1)))
            .unwrap();
        let r = s.flush().unwrap();
        assert_eq!(
            r,
            FlushReport {
                sent: 0,
                rejected: 0,
                remaining: 1
            }
        );
        assert!(
            s.upload_backoff.remaining() > Duration::from_secs(6),
            "{:?}",
            s.upload_backoff.remaining()
        );
    }

    #[test]
    fn a_refused_log_moves_aside_and_the_next_one_still_goes() {
        let refusal =
            r#"{"error":"validation","message":"unknown option","field":"activities[0].option"}"#;
        let receipt = |id: uuid::Uuid| format!(r#"{{"session_id":"{id}","created":true}}"#);
        let (first, second) = (
            log(OffsetDateTime::now_utc() - time::Duration::hours(2)),
            log(OffsetDateTime::now_utc() - time::Duration::hours(1)),
        );
        let (url, _) = responder(vec![
            ("422 Unprocessable Entity", vec![], refusal.into()),
            ("201 Created", vec![], receipt(second.session_id)),
        ]);
        let (_t, _dir, mut s) = syncer(&url);
        s.outbox().enqueue(&first).unwrap();
        std::thread::sleep(Duration::from_millis(20)); // distinct mtimes: oldest first
        s.outbox().enqueue(&second).unwrap();
        let r = s.flush().unwrap();
        assert_eq!(
            r,
            FlushReport {
                sent: 1,
                rejected: 1,
                remaining: 0
            }
        );
        assert_eq!(s.outbox().rejected_count().unwrap(), 1);
    }

    #[test]
    fn a_refused_token_stops_the_agent_and_keeps_the_log() {
        let (url, _) = responder(vec![(
            "401 Unauthorized",
            vec![],
            r#"{"error":"unauthorized","message":"bad token"}"#.into(),
        )]);
        let (_t, _dir, mut s) = syncer(&url);
        s.outbox()
            .enqueue(&log(OffsetDateTime::now_utc() - time::Duration::hours(1)))
            .unwrap();
        let e = s.flush().unwrap_err();
        assert_eq!(e.exit(), crate::error::Exit::TokenRefused);
        assert!(e.to_string().contains("bad token"), "{e}");
        assert_eq!(s.outbox().len().unwrap(), 1);
    }
}

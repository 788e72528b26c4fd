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

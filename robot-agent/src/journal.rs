//! The journal of the session in progress, so a crash or power cut loses nothing recorded.
//!
//! Each step (start, finished activity, robot event) is one JSON line, fsynced before the session
//! goes on. On start-up [`recover`] turns every journal left behind into an `aborted` session log in
//! the outbox with what was recorded. The finished log is queued before its journal is removed, so
//! a crash between the two is harmless: recovery sees the log already queued and only removes the
//! journal.
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use protocol::{ActivityRecord, EndReason, SessionEvent, SessionLog};
use serde::{Deserialize, Serialize};
use time::OffsetDateTime;
use uuid::Uuid;

use crate::datadir::DataDir;
use crate::durable;
use crate::outbox::{Outbox, Queued, Rejection};

/// What a session is running under, written as the journal's first line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionHeader {
    /// The session id (also the upload's idempotency key).
    pub session_id: Uuid,
    /// Goal id.
    pub goal_id: Uuid,
    /// Goal version.
    pub goal_version: i64,
    /// Plan version.
    pub plan_version: i64,
    /// Start time.
    #[serde(with = "time::serde::rfc3339")]
    pub started_at: OffsetDateTime,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(tag = "entry", rename_all = "snake_case")]
enum Entry {
    Start(SessionHeader),
    Activity(ActivityRecord),
    Event(SessionEvent),
}

/// Where a session's steps are recorded as they happen.
pub trait Recorder {
    /// A finished activity.
    fn activity(&mut self, a: &ActivityRecord) -> io::Result<()>;
    /// A robot event.
    fn event(&mut self, e: &SessionEvent) -> io::Result<()>;
    /// The interpreter is at graph node `id` (the end node included). Not journaled: a
    /// recorder that wants the visiting order (the BehaviorTree.CPP export's test compares it
    /// with the exported tree's) overrides this.
    fn node(&mut self, _id: &str) {}
}

/// The on-disk journal of one session.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
}

impl Journal {
    /// Start a journal for a new session.
    pub fn begin(dir: &DataDir, header: &SessionHeader) -> io::Result<Journal> {
        let path = dir
            .journal_dir()
            .join(format!("{}.jsonl", header.session_id));
        let j = Journal { path };
        j.append(&Entry::Start(header.clone()))?;
        Ok(j)
    }

    fn append(&self, e: &Entry) -> io::Result<()> {
        let line = serde_json::to_string(e).map_err(io::Error::other)?;
        durable::append_line_synced(&self.path, &line)
    }

    /// The session's log is safely in the outbox: the journal is no longer needed.
    pub fn finish(self) -> io::Result<()> {
        durable::remove_synced(&self.path)
    }

    /// The journal file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Recorder for Journal {
    fn activity(&mut self, a: &ActivityRecord) -> io::Result<()> {
        self.append(&Entry::Activity(a.clone()))
    }
    fn event(&mut self, e: &SessionEvent) -> io::Result<()> {
        self.append(&Entry::Event(e.clone()))
    }
}

/// Rebuild the log of an interrupted session from its journal text. The last line may be torn by
/// the crash; any line that does not parse ends the readable part.
pub fn rebuild(text: &str) -> Option<SessionLog> {
    let mut lines = text.lines().map(serde_json::from_str::<Entry>);
    let Some(Ok(Entry::Start(h))) = lines.next() else {
        return None;
    };
    let mut log = SessionLog {
        session_id: h.session_id,
        goal_id: h.goal_id,
        goal_version: h.goal_version,
        plan_version: h.plan_version,
        started_at: h.started_at,
        ended_at: h.started_at,
        end_reason: EndReason::Aborted,
        activities: Vec::new(),
        events: Vec::new(),
    };
    for entry in lines {
        match entry {
            Ok(Entry::Activity(a)) => {
                let end = a.started_at + time::Duration::seconds_f64(a.duration_s.max(0.0));
                log.ended_at = log.ended_at.max(end);
                log.activities.push(a);
            }
            Ok(Entry::Event(e)) => {
                log.ended_at = log.ended_at.max(e.at);
                log.events.push(e);
            }
            Ok(Entry::Start(_)) | Err(_) => break,
        }
    }
    Some(log)
}

/// Turn every journal left by a crash into an `aborted` log in the outbox. Returns the ids queued.
/// A journal with no readable header is moved to `rejected/` for a person to inspect.
pub fn recover(dir: &DataDir, outbox: &Outbox) -> io::Result<Vec<Uuid>> {
    let mut queued = Vec::new();
    for entry in fs::read_dir(dir.journal_dir())? {
        let path = entry?.path();
        if path.extension().is_none_or(|x| x != "jsonl") {
            continue;
        }
        let text = String::from_utf8_lossy(&fs::read(&path)?).into_owned();
        match rebuild(&text) {
            Some(log) => {
                if !outbox.contains(log.session_id) {
                    outbox.enqueue(&log)?;
                    queued.push(log.session_id);
                }
                durable::remove_synced(&path)?;
            }
            None => {
                let item = Queued {
                    path: path.clone(),
                    session_id: None,
                };
                outbox.reject(
                    &item,
                    &Rejection {
                        status: None,
                        error: serde_json::json!({"error": "unreadable journal"}),
                        at: OffsetDateTime::now_utc(),
                    },
                )?;
            }
        }
    }
    Ok(queued)
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::EventKind;
    use time::Duration;

    fn header() -> SessionHeader {
        SessionHeader {
            session_id: Uuid::new_v4(),
            goal_id: Uuid::from_u128(7),
            goal_version: 3,
            plan_version: 9,
            started_at: OffsetDateTime::now_utc() - Duration::hours(1),
        }
    }

    fn setup() -> (tempfile::TempDir, DataDir, Outbox) {
        let tmp = tempfile::tempdir().unwrap();
        let dir = DataDir::open(tmp.path()).unwrap();
        let ob = Outbox::new(&dir);
        (tmp, dir, ob)
    }

    #[test]
    fn a_journal_left_by_a_crash_is_queued_as_aborted_with_what_was_recorded() {
        let (_t, dir, ob) = setup();
        let h = header();
        let mut j = Journal::begin(&dir, &h).unwrap();
        j.event(&SessionEvent {
            kind: EventKind::Greet,
            at: h.started_at,
        })
        .unwrap();
        let a = ActivityRecord {
            option: "back.standing".into(),
            started_at: h.started_at + Duration::seconds(10),
            duration_s: 95.0,
        };
        j.activity(&a).unwrap();
        drop(j); // the crash: neither finished nor removed

        assert_eq!(recover(&dir, &ob).unwrap(), vec![h.session_id]);
        let items = ob.list().unwrap();
        let log = ob.read(&items[0]).unwrap();
        assert_eq!(log.end_reason, EndReason::Aborted);
        assert_eq!(log.activities, vec![a]);
        assert_eq!(log.goal_version, 3);
        assert_eq!(log.ended_at, h.started_at + Duration::seconds(105));
        assert_eq!(fs::read_dir(dir.journal_dir()).unwrap().count(), 0);
    }

    #[test]
    fn a_torn_last_line_is_ignored() {
        let h = header();
        let start = serde_json::to_string(&Entry::Start(h.clone())).unwrap();
        let log = rebuild(&format!("{start}\n{{\"entry\":\"activity\",\"opt")).unwrap();
        assert!(log.activities.is_empty());
        assert_eq!(log.session_id, h.session_id);
    }

    #[test]
    fn recovery_after_the_log_was_queued_only_removes_the_journal() {
        let (_t, dir, ob) = setup();
        let h = header();
        let j = Journal::begin(&dir, &h).unwrap();
        let mut finished = rebuild(&fs::read_to_string(j.path()).unwrap()).unwrap();
        finished.end_reason = EndReason::PatientStopped;
        ob.enqueue(&finished).unwrap();
        // crash before j.finish()
        assert!(recover(&dir, &ob).unwrap().is_empty());
        let items = ob.list().unwrap();
        assert_eq!(items.len(), 1);
        assert_eq!(
            ob.read(&items[0]).unwrap().end_reason,
            EndReason::PatientStopped
        );
    }

    #[test]
    fn a_journal_without_a_header_is_moved_aside() {
        let (_t, dir, ob) = setup();
        fs::write(dir.journal_dir().join("junk.jsonl"), b"garbage").unwrap();
        assert!(recover(&dir, &ob).unwrap().is_empty());
        assert_eq!(ob.rejected_count().unwrap(), 1);
        assert!(ob.is_empty().unwrap());
    }
}

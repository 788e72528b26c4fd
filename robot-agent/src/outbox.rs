//! The durable outbox: finished session logs wait on disk until the server acknowledges them.
//!
//! A log is written (fsynced, directory too) before any upload is tried and removed only after a
//! 2xx. Uploads are idempotent on `session_id`, so a crash between the server storing a log and the
//! agent removing it only causes a harmless re-upload. A log the server refuses for good (a 4xx
//! other than 401/429) is moved to `rejected/` with the server's answer so it cannot block the
//! queue, and `status` reports it.
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use protocol::SessionLog;
use serde::{Deserialize, Serialize};
use time::OffsetDateTime;
use uuid::Uuid;

use crate::datadir::DataDir;
use crate::durable;

/// Why a log was moved to `rejected/`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rejection {
    /// HTTP status, or `None` when the file itself could not be read.
    pub status: Option<u16>,
    /// The server's error body, or the local reason.
    pub error: serde_json::Value,
    /// When it was moved aside.
    #[serde(with = "time::serde::rfc3339")]
    pub at: OffsetDateTime,
}

/// A queued item: its path and, once read, its log.
#[derive(Debug, Clone)]
pub struct Queued {
    /// The file.
    pub path: PathBuf,
    /// The session id from the file name.
    pub session_id: Option<Uuid>,
}

/// The outbox in a data directory.
#[derive(Debug, Clone)]
pub struct Outbox {
    dir: DataDir,
}

impl Outbox {
    /// The outbox of `dir`.
    pub fn new(dir: &DataDir) -> Self {
        Outbox { dir: dir.clone() }
    }

    fn path_of(&self, id: Uuid) -> PathBuf {
        self.dir.outbox_dir().join(format!("{id}.json"))
    }

    /// Durably queue a finished log. Timestamps are first moved back if they lie in the future (an
    /// accelerated simulated clock runs ahead of the wall clock), keeping every duration and gap.
    pub fn enqueue(&self, log: &SessionLog) -> io::Result<()> {
        let mut log = log.clone();
        not_in_future(&mut log, OffsetDateTime::now_utc());
        let bytes = serde_json::to_vec_pretty(&log).map_err(io::Error::other)?;
        durable::atomic_write(&self.path_of(log.session_id), &bytes)
    }

    /// Whether a log with this id is queued.
    pub fn contains(&self, id: Uuid) -> bool {
        self.path_of(id).exists()
    }

    /// Queued logs, oldest first.
    pub fn list(&self) -> io::Result<Vec<Queued>> {
        list_json(&self.dir.outbox_dir())
    }

    /// Number of queued logs.
    pub fn len(&self) -> io::Result<usize> {
        Ok(self.list()?.len())
    }

    /// Whether nothing is queued.
    pub fn is_empty(&self) -> io::Result<bool> {
        Ok(self.len()? == 0)
    }

    /// Read a queued log.
    pub fn read(&self, item: &Queued) -> Result<SessionLog, String> {
        let bytes = fs::read(&item.path).map_err(|e| e.to_string())?;
        serde_json::from_slice(&bytes).map_err(|e| format!("unreadable session log: {e}"))
    }

    /// The server acknowledged the log: remove it for good.
    pub fn acknowledge(&self, item: &Queued) -> io::Result<()> {
        durable::remove_synced(&item.path)
    }

    /// Move the log to `rejected/`, with the reason written beside it first.
    pub fn reject(&self, item: &Queued, why: &Rejection) -> io::Result<()> {
        let stem = file_stem(&item.path);
        let rejected = self.dir.rejected_dir();
        let bytes = serde_json::to_vec_pretty(why).map_err(io::Error::other)?;
        durable::atomic_write(&rejected.join(format!("{stem}.error.json")), &bytes)?;
        durable::rename_synced(&item.path, &rejected.join(format!("{stem}.json")))
    }

    /// Number of logs in `rejected/`.
    pub fn rejected_count(&self) -> io::Result<usize> {
        Ok(list_json(&self.dir.rejected_dir())?
            .iter()
            .filter(|q| !q.path.to_string_lossy().ends_with(".error.json"))
            .count())
    }
}

fn file_stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn list_json(dir: &Path) -> io::Result<Vec<Queued>> {
    let mut items: Vec<(SystemTime, Queued)> = Vec::new();
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let entry = entry?;
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        // Temp files of an interrupted atomic write start with a dot; they are not queued logs.
        if name.starts_with('.') || !name.ends_with(".json") {
            continue;
        }
        let mtime = entry
            .metadata()
            .and_then(|m| m.modified())
            .unwrap_or(SystemTime::UNIX_EPOCH);
        let session_id = Uuid::parse_str(&file_stem(&path)).ok();
        items.push((mtime, Queued { path, session_id }));
    }
    items.sort_by(|a, b| a.0.cmp(&b.0).then_with(|| a.1.path.cmp(&b.1.path)));
    Ok(items.into_iter().map(|(_, q)| q).collect())
}

/// Shift every timestamp of `log` back by the same amount so that `ended_at` is not after `now`.
pub fn not_in_future(log: &mut SessionLog, now: OffsetDateTime) {
    let ahead = log.ended_at - now;
    if ahead <= time::Duration::ZERO {
        return;
    }
    log.started_at -= ahead;
    log.ended_at -= ahead;
    for a in &mut log.activities {
        a.started_at -= ahead;
    }
    for e in &mut log.events {
        e.at -= ahead;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use protocol::{ActivityRecord, EndReason, EventKind, SessionEvent};
    use time::Duration;

    pub(crate) fn log(at: OffsetDateTime) -> SessionLog {
        SessionLog {
            session_id: Uuid::new_v4(),
            goal_id: Uuid::from_u128(7),
            goal_version: 1,
            plan_version: 1,
            started_at: at,
            ended_at: at + Duration::seconds(100),
            end_reason: EndReason::PatientStopped,
            activities: vec![ActivityRecord {
                option: "back.standing".into(),
                started_at: at + Duration::seconds(5),
                duration_s: 90.0,
            }],
            events: vec![SessionEvent {
                kind: EventKind::Greet,
                at,
            }],
        }
    }

    fn outbox() -> (tempfile::TempDir, Outbox, DataDir) {
        let tmp = tempfile::tempdir().unwrap();
        let dir = DataDir::open(tmp.path()).unwrap();
        (tmp, Outbox::new(&dir), dir)
    }

    #[test]
    fn an_enqueued_log_stays_until_acknowledged() {
        let (_t, ob, _d) = outbox();
        let l = log(OffsetDateTime::now_utc() - Duration::hours(1));
        ob.enqueue(&l).unwrap();
        assert!(ob.contains(l.session_id));
        let items = ob.list().unwrap();
        assert_eq!(items.len(), 1);
        assert_eq!(ob.read(&items[0]).unwrap(), l);
        ob.acknowledge(&items[0]).unwrap();
        assert!(ob.is_empty().unwrap());
    }

    #[test]
    fn enqueueing_the_same_session_twice_keeps_one_file() {
        let (_t, ob, _d) = outbox();
        let l = log(OffsetDateTime::now_utc() - Duration::hours(1));
        ob.enqueue(&l).unwrap();
        ob.enqueue(&l).unwrap();
        assert_eq!(ob.len().unwrap(), 1);
    }

    #[test]
    fn a_rejected_log_moves_aside_with_its_reason() {
        let (_t, ob, dir) = outbox();
        let l = log(OffsetDateTime::now_utc() - Duration::hours(1));
        ob.enqueue(&l).unwrap();
        let item = ob.list().unwrap().remove(0);
        let why = Rejection {
            status: Some(422),
            error: serde_json::json!({"error": "validation", "field": "activities[0].option"}),
            at: OffsetDateTime::now_utc(),
        };
        ob.reject(&item, &why).unwrap();
        assert!(ob.is_empty().unwrap());
        assert_eq!(ob.rejected_count().unwrap(), 1);
        let saved: Rejection = serde_json::from_slice(
            &fs::read(
                dir.rejected_dir()
                    .join(format!("{}.error.json", l.session_id)),
            )
            .unwrap(),
        )
        .unwrap();
        assert_eq!(saved.status, Some(422));
    }

    #[test]
    fn temp_files_of_an_interrupted_write_are_not_queued() {
        let (_t, ob, dir) = outbox();
        fs::write(dir.outbox_dir().join(".abc.json.tmp"), b"{").unwrap();
        fs::write(dir.outbox_dir().join(".abc.json"), b"{").unwrap();
        assert!(ob.is_empty().unwrap());
    }

    #[test]
    fn a_log_ahead_of_the_wall_clock_is_moved_back_keeping_its_shape() {
        let now = OffsetDateTime::now_utc();
        let mut l = log(now + Duration::seconds(500));
        let before = l.clone();
        not_in_future(&mut l, now);
        assert_eq!(l.ended_at, now);
        assert_eq!(
            l.ended_at - l.started_at,
            before.ended_at - before.started_at
        );
        assert_eq!(
            l.activities[0].started_at - l.started_at,
            Duration::seconds(5)
        );
        assert_eq!(l.activities[0].duration_s, 90.0);
    }

    #[test]
    fn a_log_in_the_past_is_left_alone() {
        let now = OffsetDateTime::now_utc();
        let mut l = log(now - Duration::hours(2));
        let before = l.clone();
        not_in_future(&mut l, now);
        assert_eq!(l, before);
    }
}

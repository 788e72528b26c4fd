//! Sessions: robots upload logs (SPEC §5), staff read them. An upload is idempotent on
//! `session_id`; every field is checked before anything is stored; the log, its activities and
//! events, its audit row and the patient's inference job are stored in one transaction.
use std::collections::{HashMap, HashSet};

use orirl::trajectory::SessionRecord;
use protocol::{ActivityRecord, CatalogueEntry, EndReason, EventKind, SessionLog};
use serde::Serialize;
use sqlx::{AnyConnection, AnyPool};

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::cache::generation;
use crate::db;
use crate::db::goals::GoalVersion;
use crate::db::sessions::SessionSummary;
use crate::domain::{Action, Entity, JobReason, RobotId, SessionId, Timestamp};
use crate::error::{ApiError, Result};

/// The patient's session headers, newest first (`limit` clamped to 1–1000, default 100).
pub async fn list(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
    limit: Option<i64>,
) -> Result<Vec<SessionSummary>> {
    let limit = limit.unwrap_or(100).clamp(1, 1000);
    guard
        .read(
            conn,
            PatientAction::ReadClinical,
            Action::List,
            Entity::Session,
            None,
        )
        .await?;
    Ok(db::sessions::list_for_patient(conn, guard.patient_id(), limit).await?)
}

/// A stored session: the log as uploaded and what the server recorded about it.
#[derive(Debug, Serialize)]
pub struct SessionView {
    pub log: SessionLog,
    pub robot_id: RobotId,
    pub advice_set: String,
    pub received_at: Timestamp,
}

/// One stored session of the patient.
pub async fn get(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
    id: SessionId,
) -> Result<SessionView> {
    guard.allow(PatientAction::ReadClinical)?;
    let stored = db::sessions::get(conn, id)
        .await?
        .filter(|s| s.patient_id == guard.patient_id())
        .ok_or(ApiError::NotFound)?;
    guard
        .audit(conn, Action::Read, Entity::Session, Some(id.to_string()))
        .await?;
    Ok(SessionView {
        log: stored.log,
        robot_id: stored.robot_id,
        advice_set: stored.advice_set,
        received_at: stored.received_at,
    })
}

/// Why a session ended, in the words a caregiver reads (the wire names stay in the JSON).
pub fn end_reason_words(reason: EndReason) -> &'static str {
    match reason {
        EndReason::TimeBudget => "the session's time was used up",
        EndReason::PatientStopped => "the patient chose to stop",
        EndReason::Aborted => "cut off before its end (robot fault or power loss)",
    }
}

/// What the robot did at a moment of the session, in words.
pub fn event_words(kind: EventKind) -> &'static str {
    match kind {
        EventKind::BreakPrompt => "Suggested a short break",
        EventKind::Greet => "Greeted the patient",
        EventKind::AdvicePresented => "Presented today's advice",
        EventKind::Farewell => "Said goodbye",
    }
}

/// One activity of a session in the catalogue's and the goal's terms.
#[derive(Debug, Clone, Serialize)]
pub struct ActivityLine {
    pub option_id: String,
    /// The option's title (its id when the catalogue no longer knows it).
    pub title: String,
    pub group: String,
    pub variant: String,
    pub standing: bool,
    /// The option's group is one the goal's advice set targets.
    pub advised: bool,
    pub started_at: Timestamp,
    pub duration_s: f64,
}

impl ActivityLine {
    pub fn minutes(&self) -> f64 {
        self.duration_s / 60.0
    }
}

/// The catalogue and target groups of one advice set, to describe its sessions' activities.
struct Describer {
    title: String,
    targets: HashSet<String>,
    options: HashMap<String, CatalogueEntry>,
}

impl Describer {
    async fn load(conn: &mut AnyConnection, advice_set: &str) -> Result<Describer> {
        let set = db::advice_sets::get(conn, advice_set)
            .await?
            .ok_or_else(|| anyhow::anyhow!("a session names a missing advice set"))?;
        // Retired options too: old sessions name them.
        let options = db::catalogue::list_options(conn, &set.catalogue)
            .await?
            .into_iter()
            .map(|o| (o.id.clone(), o))
            .collect();
        Ok(Describer {
            title: set.title,
            targets: set.target_groups.into_iter().collect(),
            options,
        })
    }

    fn line(&self, a: &ActivityRecord) -> ActivityLine {
        let entry = self.options.get(&a.option);
        let group = entry.map(|o| o.group.clone()).unwrap_or_default();
        let variant = entry.map(|o| o.variant.clone()).unwrap_or_default();
        ActivityLine {
            option_id: a.option.clone(),
            title: entry.map_or_else(|| a.option.clone(), |o| o.title.clone()),
            advised: self.targets.contains(&group),
            standing: variant == "standing",
            group,
            variant,
            started_at: Timestamp(a.started_at),
            duration_s: a.duration_s,
        }
    }
}

/// A session as its page shows it: the stored log, its activities described, the goal version
/// it ran under and the plan versions (its own and the patient's newest).
#[derive(Debug, Serialize)]
pub struct SessionDetail {
    pub session: SessionView,
    pub advice_title: String,
    pub activities: Vec<ActivityLine>,
    pub goal_version: Option<GoalVersion>,
    pub goal_current_version: Option<i64>,
    pub latest_plan_version: Option<i64>,
}

/// One stored session of the patient with its activities described (audited as a read of the
/// session, like [`get`]).
pub async fn detail(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
    id: SessionId,
) -> Result<SessionDetail> {
    let session = get(conn, guard, id).await?;
    let describer = Describer::load(conn, &session.advice_set).await?;
    let activities = session
        .log
        .activities
        .iter()
        .map(|a| describer.line(a))
        .collect();
    let goal_id = crate::domain::GoalId(session.log.goal_id);
    let goal_version = db::goals::get_version(conn, goal_id, session.log.goal_version).await?;
    let goal_current_version = db::goals::get(conn, goal_id)
        .await?
        .map(|g| g.current_version);
    let latest_plan_version = db::plans::latest(conn, guard.patient_id())
        .await?
        .map(|(v, _)| v);
    Ok(SessionDetail {
        advice_title: describer.title,
        session,
        activities,
        goal_version,
        goal_current_version,
        latest_plan_version,
    })
}

/// The columns of the sessions export, in order.
pub const EXPORT_COLUMNS: [&str; 15] = [
    "session_id",
    "started_local",
    "started_utc",
    "goal_id",
    "goal",
    "goal_version",
    "option_id",
    "option_title",
    "group",
    "variant",
    "standing",
    "minutes",
    "advised",
    "end_reason",
    "end_reason_code",
];

/// Every session of the patient as CSV (RFC 4180, a header row), one row per activity, oldest
/// session first; a session without activities is one row with the activity columns empty, so
/// that no session is missing from the file. Audited as one export of the patient's sessions.
pub async fn export_csv(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<String> {
    guard
        .read(
            conn,
            PatientAction::ReadClinical,
            Action::Export,
            Entity::Session,
            None,
        )
        .await?;
    let timezone = guard.patient()?.timezone.clone();
    let mut sessions = db::sessions::list_stored_for_patient(conn, guard.patient_id()).await?;
    sessions.sort_by_key(|s| (s.log.started_at, s.upload_seq));
    let mut describers: HashMap<String, Describer> = HashMap::new();
    let mut out = String::new();
    csv_row(&mut out, EXPORT_COLUMNS.iter().map(|c| c.to_string()));
    for s in &sessions {
        if !describers.contains_key(&s.advice_set) {
            let d = Describer::load(conn, &s.advice_set).await?;
            describers.insert(s.advice_set.clone(), d);
        }
        let describer = &describers[&s.advice_set];
        let started = Timestamp(s.log.started_at);
        let head = [
            s.log.session_id.to_string(),
            started.local_sortable(&timezone),
            started.to_string(),
            s.log.goal_id.to_string(),
            describer.title.clone(),
            s.log.goal_version.to_string(),
        ];
        let tail = [
            end_reason_words(s.log.end_reason).to_string(),
            s.log.end_reason.as_str().to_string(),
        ];
        let yes_no = |b: bool| if b { "yes" } else { "no" }.to_string();
        let lines: Vec<Option<ActivityLine>> = if s.log.activities.is_empty() {
            vec![None]
        } else {
            s.log
                .activities
                .iter()
                .map(|a| Some(describer.line(a)))
                .collect()
        };
        for line in lines {
            let middle = match line {
                Some(l) => [
                    l.option_id.clone(),
                    l.title.clone(),
                    l.group.clone(),
                    l.variant.clone(),
                    yes_no(l.standing),
                    format!("{:.2}", l.minutes()),
                    yes_no(l.advised),
                ],
                None => Default::default(),
            };
            csv_row(&mut out, head.iter().chain(&middle).chain(&tail).cloned());
        }
    }
    Ok(out)
}

/// Appends one CSV record (CRLF-terminated). A field with a comma, quote or line break is
/// quoted with its quotes doubled; a field a spreadsheet would run as a formula (`=`, `+`, `-`,
/// `@` first) gets a leading apostrophe, since titles are typed by staff.
fn csv_row(out: &mut String, fields: impl Iterator<Item = String>) {
    for (i, f) in fields.enumerate() {
        if i > 0 {
            out.push(',');
        }
        let f = if f.starts_with(['=', '+', '-', '@']) && f.parse::<f64>().is_err() {
            format!("'{f}")
        } else {
            f
        };
        if f.contains([',', '"', '\r', '\n']) {
            out.push('"');
            out.push_str(&f.replace('"', "\"\""));
            out.push('"');
        } else {
            out.push_str(&f);
        }
    }
    out.push_str("\r\n");
}

/// Whether an upload stored a new session or found it stored already.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Upload {
    Stored,
    AlreadyStored,
}

/// Stores a robot's session log for its patient and queues (or joins) the patient's inference
/// job in the same transaction.
pub async fn upload(pool: &AnyPool, guard: &PatientGuard, log: &SessionLog) -> Result<Upload> {
    guard.allow(PatientAction::RunSessions)?;
    let patient = guard.patient_id();
    let session_id = SessionId(log.session_id);
    let mut conn = pool.acquire().await?;
    if let Some(done) = stored_already(&mut conn, guard, log).await? {
        return Ok(done);
    }
    let goal = db::goals::get(&mut conn, crate::domain::GoalId(log.goal_id))
        .await?
        .filter(|g| g.patient_id == patient)
        .ok_or_else(|| ApiError::invalid("goal_id", "no such goal for this robot's patient"))?;
    if db::goals::get_version(&mut conn, goal.id, log.goal_version)
        .await?
        .is_none()
    {
        return Err(ApiError::invalid(
            "goal_version",
            format!("goal has no version {}", log.goal_version),
        ));
    }
    let set = db::advice_sets::get(&mut conn, &goal.advice_set)
        .await?
        .ok_or_else(|| anyhow::anyhow!("goal {} names a missing advice set", goal.id))?;
    let options: HashSet<String> = db::catalogue::list_options(&mut conn, &set.catalogue)
        .await?
        .into_iter()
        .map(|o| o.id)
        .collect();
    validate_log(log, &options, &set.catalogue)?;
    check_clock(log, time::OffsetDateTime::now_utc())?;
    drop(conn);

    let mut tx = db::begin_write(pool).await?;
    let robot = match guard.actor() {
        super::audit::Actor::Robot(id) => id,
        _ => return Err(ApiError::forbidden("only robots upload sessions")),
    };
    guard.require_not_archived(&mut tx).await?;
    if !db::sessions::insert(&mut tx, patient, robot, &goal.advice_set, log).await? {
        // Another upload of the same id won the race: the same answer as if it had come first.
        return stored_already(&mut tx, guard, log)
            .await?
            .ok_or_else(|| anyhow::anyhow!("session {session_id} neither stored nor new").into());
    }
    guard
        .audit(
            &mut tx,
            Action::Upload,
            Entity::Session,
            Some(session_id.to_string()),
        )
        .await?;
    // A new session is new evidence: queue (or join) the patient's inference job atomically.
    db::jobs::enqueue(&mut tx, patient, JobReason::Sessions, None).await?;
    // Today's sessions are in the plan.
    generation::commit_patient(tx, patient).await?;
    Ok(Upload::Stored)
}

/// What an upload answers when its `session_id` is stored: 200 for the same log of the same
/// patient (a retry), 409 naming `session_id` for another patient's or different content
/// (nothing is dropped silently); `None` when the id is new.
async fn stored_already(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
    log: &SessionLog,
) -> Result<Option<Upload>> {
    let Some(stored) = db::sessions::get(conn, SessionId(log.session_id)).await? else {
        return Ok(None);
    };
    let conflict = |message: &str| ApiError::Conflict {
        message: message.into(),
        field: Some("session_id".into()),
    };
    if stored.patient_id != guard.patient_id() {
        return Err(conflict("this session id is already used"));
    }
    if stored.log != *log {
        return Err(conflict(
            "a different log is stored under this session id; give a new session its own id",
        ));
    }
    Ok(Some(Upload::AlreadyStored))
}

/// Clock slack allowed between a log's own timestamps (they come from one robot clock, but
/// are rounded independently).
const SLACK_S: f64 = 2.0;
/// No session lasts longer than this.
const MAX_SESSION_S: f64 = 24.0 * 3600.0;
/// How far past the server's clock a session may start. Robot clocks drift a little; a log
/// that starts hours ahead would count towards a later day's sessions and skew the reports.
const FUTURE_SLACK: time::Duration = time::Duration::hours(1);

fn seconds(d: time::Duration) -> f64 {
    d.as_seconds_f64()
}

/// No robot logged a session before this instant; an earlier time is a robot clock that was
/// never set (year 0, 1970), and would stretch every weekly report back to it.
pub const EARLIEST_LOG_TIME: time::OffsetDateTime = time::macros::datetime!(2000-01-01 00:00 UTC);

/// Refuses a log any of whose times lies after `now` (plus [`FUTURE_SLACK`]): the robot's clock
/// is wrong. The error names the first such field.
pub fn check_clock(log: &SessionLog, now: time::OffsetDateTime) -> Result<()> {
    let latest = now + FUTURE_SLACK;
    let late = |field: String, t: time::OffsetDateTime| {
        if t > latest {
            Err(ApiError::invalid(
                field,
                "the time is over an hour after the server's time: check the robot's clock",
            ))
        } else {
            Ok(())
        }
    };
    late("started_at".into(), log.started_at)?;
    late("ended_at".into(), log.ended_at)?;
    for (i, a) in log.activities.iter().enumerate() {
        late(format!("activities[{i}].started_at"), a.started_at)?;
    }
    for (i, e) in log.events.iter().enumerate() {
        late(format!("events[{i}].at"), e.at)?;
    }
    Ok(())
}

/// Refuses a time before [`EARLIEST_LOG_TIME`], naming `field`.
fn not_too_early(field: impl FnOnce() -> String, t: time::OffsetDateTime) -> Result<()> {
    if t < EARLIEST_LOG_TIME {
        return Err(ApiError::invalid(
            field(),
            "the time is before 2000-01-01: check the robot's clock",
        ));
    }
    Ok(())
}

/// Checks a parsed log against itself, the catalogue and the engine's limits on a session
/// (`orirl`'s [`SessionRecord::check`]: activity count and durations, one definition for both),
/// so that every log accepted is one the engine can learn from; the error names the JSON path
/// of the first offending field.
pub fn validate_log(log: &SessionLog, options: &HashSet<String>, catalogue: &str) -> Result<()> {
    SessionRecord::from(log).check().map_err(|e| match e {
        orirl::Error::Invalid { field, reason } => ApiError::invalid(field, reason),
        other => ApiError::invalid("activities", other.to_string()),
    })?;
    if log.goal_version < 1 {
        return Err(ApiError::invalid(
            "goal_version",
            "goal version starts at 1",
        ));
    }
    if log.plan_version < 0 {
        return Err(ApiError::invalid(
            "plan_version",
            "plan version is negative",
        ));
    }
    not_too_early(|| "started_at".into(), log.started_at)?;
    not_too_early(|| "ended_at".into(), log.ended_at)?;
    let window = seconds(log.ended_at - log.started_at);
    if window < 0.0 {
        return Err(ApiError::invalid(
            "ended_at",
            "the session ended before it started",
        ));
    }
    if window > MAX_SESSION_S {
        return Err(ApiError::invalid(
            "ended_at",
            "the session lasts over a day",
        ));
    }
    for (i, a) in log.activities.iter().enumerate() {
        if !options.contains(&a.option) {
            return Err(ApiError::invalid(
                format!("activities[{i}].option"),
                format!("unknown option `{}` in catalogue {catalogue}", a.option),
            ));
        }
        if !a.duration_s.is_finite() || a.duration_s < 0.0 {
            return Err(ApiError::invalid(
                format!("activities[{i}].duration_s"),
                "duration must be zero or more seconds",
            ));
        }
        if a.duration_s > window + SLACK_S {
            return Err(ApiError::invalid(
                format!("activities[{i}].duration_s"),
                format!(
                    "duration {} s is longer than the session ({window:.0} s)",
                    a.duration_s
                ),
            ));
        }
        not_too_early(|| format!("activities[{i}].started_at"), a.started_at)?;
        let start = seconds(a.started_at - log.started_at);
        if start < -SLACK_S || start + a.duration_s > window + SLACK_S {
            return Err(ApiError::invalid(
                format!("activities[{i}].started_at"),
                "the activity lies outside the session",
            ));
        }
    }
    for (i, e) in log.events.iter().enumerate() {
        not_too_early(|| format!("events[{i}].at"), e.at)?;
        let at = seconds(e.at - log.started_at);
        if at < -SLACK_S || at > window + SLACK_S {
            return Err(ApiError::invalid(
                format!("events[{i}].at"),
                "the event lies outside the session",
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{ActivityRecord, EndReason};
    use time::macros::datetime;

    fn options() -> HashSet<String> {
        ["back.standing".to_string()].into_iter().collect()
    }

    fn log() -> SessionLog {
        SessionLog {
            session_id: uuid::Uuid::nil(),
            goal_id: uuid::Uuid::nil(),
            goal_version: 1,
            plan_version: 0,
            started_at: datetime!(2026-01-01 10:00 UTC),
            ended_at: datetime!(2026-01-01 10:10 UTC),
            end_reason: EndReason::TimeBudget,
            activities: vec![ActivityRecord {
                option: "back.standing".into(),
                started_at: datetime!(2026-01-01 10:01 UTC),
                duration_s: 95.0,
            }],
            events: vec![],
        }
    }

    fn field_of(l: &SessionLog) -> Option<String> {
        validate_log(l, &options(), "prehab-rsi")
            .err()
            .and_then(|e| e.body().field)
    }

    #[test]
    fn csv_fields_with_commas_quotes_or_formulas_are_quoted_or_defused() {
        let mut out = String::new();
        let fields = [
            "plain",
            "Neck, \"gentle\"",
            "line\nbreak",
            "=HYPERLINK(1)",
            "-1.5",
        ];
        csv_row(&mut out, fields.iter().map(|f| f.to_string()));
        assert_eq!(
            out,
            "plain,\"Neck, \"\"gentle\"\"\",\"line\nbreak\",'=HYPERLINK(1),-1.5\r\n"
        );
    }

    #[test]
    fn a_plain_log_is_accepted() {
        assert!(validate_log(&log(), &options(), "prehab-rsi").is_ok());
    }

    #[test]
    fn an_empty_session_is_valid() {
        let l = SessionLog {
            activities: vec![],
            ..log()
        };
        assert!(validate_log(&l, &options(), "prehab-rsi").is_ok());
    }

    #[test]
    fn an_activity_longer_than_the_session_names_its_duration() {
        let mut l = log();
        l.activities[0].duration_s = 5000.0;
        assert_eq!(field_of(&l).as_deref(), Some("activities[0].duration_s"));
    }

    #[test]
    fn a_session_ending_before_it_starts_names_ended_at() {
        let l = SessionLog {
            ended_at: datetime!(2026-01-01 09:00 UTC),
            ..log()
        };
        assert_eq!(field_of(&l).as_deref(), Some("ended_at"));
    }

    #[test]
    fn the_engines_limits_are_the_uploads_limits() {
        let mut l = log();
        let a = l.activities[0].clone();
        l.activities = vec![
            protocol::ActivityRecord {
                duration_s: 1.0,
                ..a.clone()
            };
            orirl::trajectory::MAX_ACTIVITIES
        ];
        assert!(validate_log(&l, &options(), "prehab-rsi").is_ok());
        l.activities.push(a);
        assert_eq!(field_of(&l).as_deref(), Some("activities"));
        let long = SessionLog {
            started_at: datetime!(2026-01-01 00:00 UTC),
            ended_at: datetime!(2026-01-01 05:00 UTC),
            activities: vec![ActivityRecord {
                option: "back.standing".into(),
                started_at: datetime!(2026-01-01 00:00 UTC),
                duration_s: orirl::trajectory::MAX_ACTIVITY_S + 1.0,
            }],
            ..log()
        };
        assert_eq!(field_of(&long).as_deref(), Some("activities[0].duration_s"));
    }

    #[test]
    fn times_before_2000_name_their_field() {
        let year0 = datetime!(0000-01-01 00:00 UTC);
        let l = SessionLog {
            started_at: year0,
            ended_at: year0,
            activities: vec![],
            ..log()
        };
        assert_eq!(field_of(&l).as_deref(), Some("started_at"));
        let edge = datetime!(2000-01-01 00:00 UTC);
        let mut l = SessionLog {
            started_at: edge,
            ended_at: edge + time::Duration::minutes(10),
            ..log()
        };
        l.activities[0].started_at = edge - time::Duration::seconds(1);
        assert_eq!(field_of(&l).as_deref(), Some("activities[0].started_at"));
        l.activities.clear();
        l.events.push(protocol::SessionEvent {
            kind: protocol::EventKind::Greet,
            at: edge - time::Duration::seconds(1),
        });
        assert_eq!(field_of(&l).as_deref(), Some("events[0].at"));
    }

    #[test]
    fn any_time_past_the_servers_clock_names_its_field() {
        let now = datetime!(2026-01-01 09:00 UTC);
        let mut l = SessionLog {
            started_at: datetime!(2026-01-01 09:55 UTC),
            ended_at: datetime!(2026-01-01 10:05 UTC),
            ..log()
        };
        assert_eq!(
            check_clock(&l, now).unwrap_err().body().field.as_deref(),
            Some("ended_at")
        );
        l.ended_at = datetime!(2026-01-01 09:59 UTC);
        l.activities[0].started_at = datetime!(2026-01-01 10:01 UTC);
        assert_eq!(
            check_clock(&l, now).unwrap_err().body().field.as_deref(),
            Some("activities[0].started_at")
        );
    }

    #[test]
    fn a_session_starting_past_the_servers_clock_names_started_at() {
        let now = datetime!(2026-01-01 09:10 UTC);
        // 10:00-10:10 is within the hour's slack of 09:10; a start at 10:11 is not.
        assert!(check_clock(&log(), now).is_ok());
        let late = SessionLog {
            started_at: datetime!(2026-01-01 10:11 UTC),
            ..log()
        };
        let err = check_clock(&late, now).unwrap_err();
        assert_eq!(err.body().field.as_deref(), Some("started_at"));
        // A clock behind the server's (an old log arriving late) is fine.
        assert!(check_clock(&log(), datetime!(2026-06-01 00:00 UTC)).is_ok());
    }
}

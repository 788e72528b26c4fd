//! `POST /robot/sessions`: a robot uploads a session log (SPEC §5). Idempotent on
//! `session_id`; every field is checked before anything is stored; the log, its activities
//! and its events are stored in one transaction.
use std::collections::HashSet;

use axum::extract::State;
use axum::http::StatusCode;
use protocol::{SessionLog, SessionReceipt};

use crate::auth::RobotAuth;
use crate::db;
use crate::db::audit::Actor;
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

/// Clock slack allowed between a log's own timestamps (they come from one robot clock, but
/// are rounded independently).
const SLACK_S: f64 = 2.0;
/// No session lasts longer than this.
const MAX_SESSION_S: f64 = 24.0 * 3600.0;
/// How far past the server's clock a session may start. Robot clocks drift a little; a log
/// that starts hours ahead would count towards a later day's sessions and skew the reports.
const FUTURE_SLACK: time::Duration = time::Duration::hours(1);

#[utoipa::path(post, path = "/api/v1/robot/sessions", tag = "robot",
    request_body(content = serde_json::Value, description = "protocol::SessionLog"),
    responses(
        (status = 201, description = "stored: {session_id, created: true}"),
        (status = 200, description = "already stored (idempotent): {session_id, created: false}"),
        (status = 400, description = "malformed; `field` names the JSON path"),
        (status = 401), (status = 403),
        (status = 409, description = "the session id belongs to another patient"),
        (status = 413),
        (status = 422, description = "a value is not acceptable (also: starts over an hour past the server's clock); `field` names the JSON path")))]
pub async fn upload_session(
    State(state): State<AppState>,
    RobotAuth(robot): RobotAuth,
    ApiJson(log): ApiJson<SessionLog>,
) -> Result<(StatusCode, ApiJson<SessionReceipt>)> {
    let session_id = log.session_id.to_string();
    let already = (
        StatusCode::OK,
        ApiJson(SessionReceipt {
            session_id: log.session_id,
            created: false,
        }),
    );
    let mut conn = state.db.acquire().await?;
    match db::sessions::owner(&mut conn, &session_id).await? {
        Some(owner) if owner == robot.patient_id => return Ok(already),
        Some(_) => {
            return Err(ApiError::Conflict {
                message: "this session id is already used".into(),
                field: Some("session_id".into()),
            });
        }
        None => {}
    }
    let goal = db::goals::get(&mut conn, &log.goal_id.to_string())
        .await?
        .filter(|g| g.patient_id == robot.patient_id)
        .ok_or_else(|| ApiError::invalid("goal_id", "no such goal for this robot's patient"))?;
    if db::goals::get_version(&mut conn, &goal.id, log.goal_version)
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
    validate_log(&log, &options, &set.catalogue)?;
    check_clock(&log, time::OffsetDateTime::now_utc())?;
    drop(conn);

    let mut tx = db::begin_write(&state.db).await?;
    let created = db::sessions::insert(
        &mut tx,
        &robot.patient_id,
        &robot.id,
        &goal.advice_set,
        &log,
    )
    .await?;
    if !created {
        // Another upload of the same id won the race; it stored the log.
        return Ok(already);
    }
    db::audit::record(
        &mut tx,
        Actor::Robot(&robot.id),
        "upload",
        Some(&robot.patient_id),
        "session",
        Some(&session_id),
    )
    .await?;
    // A new session is new evidence: queue (or join) the patient's inference job atomically.
    db::jobs::enqueue(&mut tx, &robot.patient_id, "sessions", None).await?;
    tx.commit().await?;
    state.jobs.wake();
    Ok((
        StatusCode::CREATED,
        ApiJson(SessionReceipt {
            session_id: log.session_id,
            created: true,
        }),
    ))
}

fn seconds(d: time::Duration) -> f64 {
    d.as_seconds_f64()
}

/// Refuses a log that starts after `now` (plus [`FUTURE_SLACK`]): the robot's clock is wrong.
fn check_clock(log: &SessionLog, now: time::OffsetDateTime) -> Result<()> {
    if log.started_at > now + FUTURE_SLACK {
        return Err(ApiError::invalid(
            "started_at",
            "the session starts over an hour after the server's time: check the robot's clock",
        ));
    }
    Ok(())
}

/// Checks a parsed log against itself and the catalogue; the error names the JSON path of
/// the first offending field.
pub fn validate_log(log: &SessionLog, options: &HashSet<String>, catalogue: &str) -> Result<()> {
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
        let start = seconds(a.started_at - log.started_at);
        if start < -SLACK_S || start + a.duration_s > window + SLACK_S {
            return Err(ApiError::invalid(
                format!("activities[{i}].started_at"),
                "the activity lies outside the session",
            ));
        }
    }
    for (i, e) in log.events.iter().enumerate() {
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
    fn a_session_starting_past_the_servers_clock_names_started_at() {
        let now = datetime!(2026-01-01 09:00 UTC);
        // 10:00 is within the hour's slack of 09:00; 10:01 is not.
        assert!(check_clock(&log(), now).is_ok());
        let late = SessionLog {
            started_at: datetime!(2026-01-01 10:01 UTC),
            ..log()
        };
        let err = check_clock(&late, now).unwrap_err();
        assert_eq!(err.body().field.as_deref(), Some("started_at"));
        // A clock behind the server's (an old log arriving late) is fine.
        assert!(check_clock(&log(), datetime!(2026-06-01 00:00 UTC)).is_ok());
    }
}

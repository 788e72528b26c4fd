//! What the patient list and patient page summarise: robot badges (online, offline, stale
//! plan), last session, sessions in the last seven days against the goals, and the sessions
//! timeline per day and goal. Pure functions over rows the pages already read.
use time::{Duration, OffsetDateTime};

use crate::db::goals::Goal;
use crate::db::robots::Robot;
use crate::db::sessions::SessionSummary;
use crate::domain::Timestamp;

/// A robot not heard from for longer than this is shown offline (agents poll every few minutes).
pub const ONLINE_WITHIN: Duration = Duration::minutes(15);

/// How many days the timeline shows.
pub const TIMELINE_DAYS: i64 = 14;

/// A robot's state as a badge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotState {
    Online,
    Offline,
    Revoked,
}

impl RobotState {
    pub fn as_str(self) -> &'static str {
        match self {
            RobotState::Online => "online",
            RobotState::Offline => "offline",
            RobotState::Revoked => "revoked",
        }
    }
}

/// Whether the robot was seen recently.
pub fn robot_state(r: &Robot, now: OffsetDateTime) -> RobotState {
    if r.revoked_at.is_some() {
        return RobotState::Revoked;
    }
    match r.last_seen_at {
        Some(t) if now - t.0 <= ONLINE_WITHIN => RobotState::Online,
        _ => RobotState::Offline,
    }
}

/// A live robot with its badges.
pub struct RobotBadge {
    pub robot: Robot,
    pub state: &'static str,
    /// The plan version the robot last fetched, when it is not the newest published one.
    pub stale: bool,
    pub fetched_version: Option<i64>,
}

/// Robot badges given the newest published plan version (each robot's row carries the version
/// it fetched).
pub fn robot_badges(
    robots: Vec<Robot>,
    latest_plan: Option<i64>,
    now: OffsetDateTime,
) -> Vec<RobotBadge> {
    robots
        .into_iter()
        .map(|robot| {
            let state = robot_state(&robot, now);
            let fetched_version = robot.plan_fetched_version;
            RobotBadge {
                stale: state != RobotState::Revoked
                    && latest_plan.is_some()
                    && fetched_version != latest_plan,
                state: state.as_str(),
                fetched_version,
                robot,
            }
        })
        .collect()
}

/// Sessions of the last seven days against what the active goals ask for.
pub struct WeekProgress {
    pub done: usize,
    pub target: i64,
}

impl WeekProgress {
    pub fn percent(&self) -> i64 {
        if self.target <= 0 {
            return 0;
        }
        ((self.done as i64 * 100) / self.target).min(100)
    }
}

pub fn week_progress(
    goals: &[Goal],
    sessions: &[SessionSummary],
    now: OffsetDateTime,
) -> WeekProgress {
    let since = now - Duration::days(7);
    let done = sessions.iter().filter(|s| s.started_at.0 >= since).count();
    let target = goals
        .iter()
        .filter(|g| g.status == crate::domain::GoalStatus::Active)
        .map(|g| g.current.sessions_per_day * 7)
        .sum();
    WeekProgress { done, target }
}

/// One goal's row of the timeline.
pub struct TimelineRow {
    pub goal_id: String,
    pub advice_set: String,
    pub per_day: i64,
    /// Sessions per day, oldest first, aligned with [`Timeline::days`].
    pub cells: Vec<usize>,
}

impl TimelineRow {
    /// CSS class of a cell: none, some or all of the day's sessions done.
    pub fn level(&self, count: &usize) -> &'static str {
        match *count {
            0 => "none",
            n if (n as i64) < self.per_day => "some",
            _ => "all",
        }
    }
}

/// Sessions per day and goal over the last [`TIMELINE_DAYS`] days (UTC dates).
pub struct Timeline {
    /// `MM-DD` labels, oldest first.
    pub days: Vec<String>,
    pub rows: Vec<TimelineRow>,
}

pub fn timeline(goals: &[Goal], sessions: &[SessionSummary], now: OffsetDateTime) -> Timeline {
    let today = now.date();
    let dates: Vec<time::Date> = (0..TIMELINE_DAYS)
        .rev()
        .map(|i| today - Duration::days(i))
        .collect();
    let rows = goals
        .iter()
        .map(|g| {
            let cells = dates
                .iter()
                .map(|d| {
                    let day = d.to_string();
                    sessions
                        .iter()
                        .filter(|s| s.goal_id == g.id && s.started_at.to_string().starts_with(&day))
                        .count()
                })
                .collect();
            TimelineRow {
                goal_id: g.id.to_string(),
                advice_set: g.advice_set.clone(),
                per_day: g.current.sessions_per_day,
                cells,
            }
        })
        .collect();
    Timeline {
        days: dates
            .iter()
            .map(|d| format!("{:02}-{:02}", u8::from(d.month()), d.day()))
            .collect(),
        rows,
    }
}

/// A stored timestamp shortened for a table (`2026-12-13 09:30`).
pub fn short_time(ts: &Timestamp) -> String {
    ts.minute()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(last_seen: Option<&str>) -> Robot {
        Robot {
            id: crate::domain::RobotId::new(),
            patient_id: crate::domain::PatientId::new(),
            name: "Robbie".into(),
            created_at: Timestamp::parse("2026-01-01T00:00:00Z").unwrap(),
            revoked_at: None,
            last_seen_at: last_seen.map(|s| Timestamp::parse(s).unwrap()),
            agent_version: None,
            plan_version: None,
            queued_sessions: None,
            plan_fetched_version: None,
            plan_fetched_at: None,
        }
    }

    #[test]
    fn a_robot_seen_minutes_ago_is_online_and_one_never_seen_offline() {
        let now = crate::db::parse_timestamp("2026-01-01T12:00:00Z").unwrap();
        assert_eq!(
            robot_state(&robot(Some("2026-01-01T11:55:00Z")), now),
            RobotState::Online
        );
        assert_eq!(
            robot_state(&robot(Some("2026-01-01T10:00:00Z")), now),
            RobotState::Offline
        );
        assert_eq!(robot_state(&robot(None), now), RobotState::Offline);
    }

    #[test]
    fn a_robot_behind_the_newest_plan_is_stale() {
        let now = crate::db::parse_timestamp("2026-01-01T12:00:00Z").unwrap();
        let fetched = |v| Robot {
            plan_fetched_version: Some(v),
            ..robot(None)
        };
        let b = robot_badges(vec![fetched(2)], Some(3), now);
        assert!(b[0].stale);
        let b = robot_badges(vec![fetched(3)], Some(3), now);
        assert!(!b[0].stale);
    }
}

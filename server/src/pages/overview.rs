//! What the patient list and patient page summarise: robot badges (online, offline, stale
//! plan), last session, sessions in the last seven days against the goals, and the sessions
//! timeline per day and goal. Pure functions over rows the pages already read.
use time::{Duration, OffsetDateTime};

use crate::db::goals::Goal;
use crate::db::robots::Robot;
use crate::reports::adherence::{Adherence, DayState};

/// A robot not heard from for longer than this is shown offline (agents poll every few minutes).
pub const ONLINE_WITHIN: Duration = Duration::minutes(15);

/// How many days the timeline shows.
pub const TIMELINE_DAYS: u32 = 14;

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

/// Sessions of the last seven days (today included) against what the goals in force planned.
pub struct WeekProgress {
    pub done: i64,
    pub target: i64,
}

impl WeekProgress {
    pub fn percent(&self) -> i64 {
        if self.target <= 0 {
            return 0;
        }
        ((self.done * 100) / self.target).min(100)
    }
}

/// The last seven days of an adherence report.
pub fn week_progress(a: &Adherence) -> WeekProgress {
    let (done, target) = a.totals(7);
    WeekProgress { done, target }
}

/// One goal on one day of the timeline.
pub struct TimelineCell {
    pub done: i64,
    pub planned: i64,
    pub state: DayState,
}

impl TimelineCell {
    /// The cell's tooltip, in words.
    pub fn title(&self) -> String {
        match self.state {
            DayState::BeforeStart | DayState::NothingPlanned => self.state.words().to_string(),
            _ => format!(
                "{} of {} planned · {}",
                self.done,
                self.planned,
                self.state.words()
            ),
        }
    }
}

/// One goal's row of the timeline.
pub struct TimelineRow {
    pub goal_id: String,
    pub advice_set: String,
    pub per_day: i64,
    /// Oldest first, aligned with [`Timeline::days`].
    pub cells: Vec<TimelineCell>,
}

/// Sessions per day and goal in the patient's calendar, drawn from the adherence report.
pub struct Timeline {
    /// `MM-DD` labels, oldest first.
    pub days: Vec<String>,
    pub rows: Vec<TimelineRow>,
}

/// Every state a cell can show, for the legend.
pub const LEGEND: [DayState; 6] = [
    DayState::Done,
    DayState::Partly,
    DayState::Missed,
    DayState::Today,
    DayState::NothingPlanned,
    DayState::BeforeStart,
];

pub fn timeline(goals: &[Goal], a: &Adherence) -> Timeline {
    let rows = goals
        .iter()
        .map(|g| TimelineRow {
            goal_id: g.id.to_string(),
            advice_set: g.advice_set.clone(),
            per_day: g.current.sessions_per_day,
            cells: a
                .days
                .iter()
                .map(|d| {
                    d.goals.iter().find(|x| x.goal_id == g.id).map_or(
                        TimelineCell {
                            done: 0,
                            planned: 0,
                            state: DayState::BeforeStart,
                        },
                        |x| TimelineCell {
                            done: x.done,
                            planned: x.planned,
                            state: x.state,
                        },
                    )
                })
                .collect(),
        })
        .collect();
    Timeline {
        days: a
            .days
            .iter()
            .map(|d| d.date.get(5..).unwrap_or(&d.date).to_string())
            .collect(),
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Timestamp;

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
        let now = Timestamp::parse("2026-01-01T12:00:00Z").unwrap().0;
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
        let now = Timestamp::parse("2026-01-01T12:00:00Z").unwrap().0;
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

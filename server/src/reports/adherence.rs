//! Adherence per day: what the goals in force on a day planned, what was done, in the
//! patient's own calendar. A goal edit changes the days after it, never the days before: a day
//! is judged by the last version of each goal saved before the day ended. Days before a goal
//! existed (or before its start date) are not missed days, and today is in progress until it is
//! over.
use serde::Serialize;
use time::{Date, Duration, OffsetDateTime};

use crate::domain::{GoalId, GoalStatus};

/// One version of a goal, as adherence needs it.
#[derive(Debug, Clone)]
pub struct VersionFact {
    pub goal_id: GoalId,
    pub advice_set: String,
    pub version: i64,
    pub saved_at: OffsetDateTime,
    pub status: GoalStatus,
    pub sessions_per_day: i64,
    pub start_date: Date,
    pub end_date: Option<Date>,
}

/// How a day (or one goal's day) stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum DayState {
    /// No goal had started yet.
    BeforeStart,
    /// Goals existed but none planned sessions (paused, ended, cancelled).
    NothingPlanned,
    /// Sessions were planned and none was done.
    Missed,
    /// Some of the planned sessions were done.
    Partly,
    /// All planned sessions (or more) were done.
    Done,
    /// Today: in progress until it is over.
    Today,
}

impl DayState {
    /// The CSS class of a timeline cell.
    pub fn css(self) -> &'static str {
        match self {
            DayState::BeforeStart => "before",
            DayState::NothingPlanned => "off",
            DayState::Missed => "none",
            DayState::Partly => "some",
            DayState::Done => "all",
            DayState::Today => "today",
        }
    }

    /// In words, for the cell's title and the legend.
    pub fn words(self) -> &'static str {
        match self {
            DayState::BeforeStart => "before the goal started",
            DayState::NothingPlanned => "no sessions planned",
            DayState::Missed => "missed",
            DayState::Partly => "partly done",
            DayState::Done => "done",
            DayState::Today => "today, in progress",
        }
    }
}

/// One goal on one day: the version in force, what it planned and what was done.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct GoalDay {
    pub goal_id: GoalId,
    pub advice_set: String,
    /// The version in force at the end of the day (`None`: the goal did not exist yet).
    pub version: Option<i64>,
    pub planned: i64,
    pub done: i64,
    pub state: DayState,
}

/// One day of the patient's calendar.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Day {
    /// `YYYY-MM-DD` in the patient's time zone.
    pub date: String,
    pub planned: i64,
    pub done: i64,
    pub state: DayState,
    pub goals: Vec<GoalDay>,
}

/// Adherence over the last days, oldest first.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Adherence {
    pub timezone: String,
    pub days: Vec<Day>,
}

impl Adherence {
    /// Sessions done and planned over the last `n` days (today included).
    pub fn totals(&self, n: usize) -> (i64, i64) {
        self.days
            .iter()
            .rev()
            .take(n)
            .fold((0, 0), |(d, p), day| (d + day.done, p + day.planned))
    }
}

fn state(is_today: bool, exists: bool, planned: i64, done: i64) -> DayState {
    match () {
        _ if !exists => DayState::BeforeStart,
        _ if is_today => DayState::Today,
        _ if planned == 0 => DayState::NothingPlanned,
        _ if done == 0 => DayState::Missed,
        _ if done < planned => DayState::Partly,
        _ => DayState::Done,
    }
}

/// Adherence over the `days` days ending today. `day_of` maps a moment to the patient's date and
/// `end_of` a date to the moment it ends (both in the patient's time zone); `sessions` are
/// (goal, start) pairs.
pub fn adherence(
    timezone: &str,
    today: Date,
    days: u32,
    versions: &[VersionFact],
    sessions: &[(GoalId, OffsetDateTime)],
    day_of: impl Fn(OffsetDateTime) -> Date,
    end_of: impl Fn(Date) -> OffsetDateTime,
) -> Adherence {
    let mut goals: Vec<(GoalId, String)> = vec![];
    for v in versions {
        if !goals.iter().any(|(g, _)| *g == v.goal_id) {
            goals.push((v.goal_id, v.advice_set.clone()));
        }
    }
    let session_days: Vec<(GoalId, Date)> =
        sessions.iter().map(|(g, t)| (*g, day_of(*t))).collect();
    let out = (0..i64::from(days.max(1)))
        .rev()
        .map(|back| {
            let date = today - Duration::days(back);
            let ends = end_of(date);
            let goal_days: Vec<GoalDay> = goals
                .iter()
                .map(|(goal, advice_set)| {
                    let in_force = versions
                        .iter()
                        .filter(|v| v.goal_id == *goal && v.saved_at < ends)
                        .max_by_key(|v| v.version);
                    let started = in_force.is_some_and(|v| v.start_date <= date);
                    let planned = in_force
                        .filter(|v| {
                            v.status == GoalStatus::Active
                                && v.start_date <= date
                                && v.end_date.is_none_or(|e| date <= e)
                        })
                        .map_or(0, |v| v.sessions_per_day);
                    let done = session_days
                        .iter()
                        .filter(|(g, d)| g == goal && *d == date)
                        .count() as i64;
                    GoalDay {
                        goal_id: *goal,
                        advice_set: advice_set.clone(),
                        version: in_force.map(|v| v.version),
                        planned,
                        done,
                        state: state(date == today, started || done > 0, planned, done),
                    }
                })
                .collect();
            let planned = goal_days.iter().map(|g| g.planned).sum();
            let done = goal_days.iter().map(|g| g.done).sum();
            let exists = goal_days.iter().any(|g| g.state != DayState::BeforeStart);
            Day {
                date: date.to_string(),
                planned,
                done,
                state: state(date == today, exists, planned, done),
                goals: goal_days,
            }
        })
        .collect();
    Adherence {
        timezone: timezone.to_string(),
        days: out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use time::macros::{date, datetime};

    fn v(
        goal: GoalId,
        version: i64,
        saved: OffsetDateTime,
        per_day: i64,
        status: GoalStatus,
    ) -> VersionFact {
        VersionFact {
            goal_id: goal,
            advice_set: "pelvic_tilt".into(),
            version,
            saved_at: saved,
            status,
            sessions_per_day: per_day,
            start_date: date!(2026 - 12 - 01),
            end_date: None,
        }
    }

    fn run(versions: &[VersionFact], sessions: &[(GoalId, OffsetDateTime)]) -> Adherence {
        adherence(
            "UTC",
            date!(2026 - 12 - 15),
            7,
            versions,
            sessions,
            |t| t.date(),
            |d| d.next_day().unwrap().midnight().assume_utc(),
        )
    }

    #[test]
    fn an_edit_changes_the_days_after_it_not_before() {
        let g = GoalId::new();
        let versions = [
            v(g, 1, datetime!(2026-12-01 09:00 UTC), 2, GoalStatus::Active),
            v(g, 2, datetime!(2026-12-15 08:00 UTC), 3, GoalStatus::Active),
        ];
        let sessions: Vec<_> = (9..15)
            .flat_map(|d| {
                let day = date!(2026 - 12 - 01).replace_day(d).unwrap();
                [
                    day.with_hms(10, 0, 0).unwrap().assume_utc(),
                    day.with_hms(16, 0, 0).unwrap().assume_utc(),
                ]
            })
            .map(|t| (g, t))
            .collect();
        let a = run(&versions, &sessions);
        assert_eq!(a.days.len(), 7);
        for d in &a.days[..6] {
            assert_eq!(
                (d.planned, d.done, d.state),
                (2, 2, DayState::Done),
                "{}",
                d.date
            );
        }
        let today = a.days.last().unwrap();
        assert_eq!((today.planned, today.state), (3, DayState::Today));
        assert_eq!(a.totals(7), (12, 15));
    }

    #[test]
    fn a_cancelled_goal_plans_nothing_from_the_day_it_was_cancelled() {
        let g = GoalId::new();
        let versions = [
            v(g, 1, datetime!(2026-12-01 09:00 UTC), 2, GoalStatus::Active),
            v(
                g,
                2,
                datetime!(2026-12-12 09:00 UTC),
                2,
                GoalStatus::Cancelled,
            ),
        ];
        let a = run(&versions, &[]);
        let states: Vec<_> = a.days.iter().map(|d| (d.planned, d.state)).collect();
        assert_eq!(states[0], (2, DayState::Missed)); // 12-09
        assert_eq!(states[2], (2, DayState::Missed)); // 12-11
        assert_eq!(states[3], (0, DayState::NothingPlanned)); // 12-12
    }

    #[test]
    fn days_before_a_goal_existed_are_not_missed() {
        let g = GoalId::new();
        let versions = [v(
            g,
            1,
            datetime!(2026-12-15 09:00 UTC),
            2,
            GoalStatus::Active,
        )];
        let a = run(&versions, &[]);
        assert!(a.days[..6].iter().all(|d| d.state == DayState::BeforeStart));
        assert_eq!(a.days[6].state, DayState::Today);
        assert_eq!(a.totals(7), (0, 2));
    }
}

//! Goal settings and status, validated as SPEC §2 and issue 2 ask.
use serde::{Deserialize, Serialize};
use time::Date;

/// Where a goal stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum GoalStatus {
    /// The robot runs it.
    Active,
    /// Kept but not run.
    Paused,
    /// Reached; not run.
    Achieved,
    /// Dropped; not run.
    Cancelled,
}

impl std::fmt::Display for GoalStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl GoalStatus {
    /// Parses the stored name.
    pub fn parse(s: &str) -> Result<GoalStatus, String> {
        match s {
            "active" => Ok(GoalStatus::Active),
            "paused" => Ok(GoalStatus::Paused),
            "achieved" => Ok(GoalStatus::Achieved),
            "cancelled" => Ok(GoalStatus::Cancelled),
            other => Err(format!(
                "unknown status `{other}` (expected active, paused, achieved or cancelled)"
            )),
        }
    }

    /// The stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            GoalStatus::Active => "active",
            GoalStatus::Paused => "paused",
            GoalStatus::Achieved => "achieved",
            GoalStatus::Cancelled => "cancelled",
        }
    }
}

/// How a goal's advice weighs in the robot's rankings (SPEC §5); the rule itself is
/// [`protocol::steer`], shared with the agent. Stored with each goal version.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Steering {
    /// The best option of each target group among the first three (the default).
    #[default]
    AdvisedFirst,
    /// The model's order alone.
    Preference,
}

impl Steering {
    /// Parses the API's name; the error names the accepted ones.
    pub fn parse(s: &str) -> Result<Steering, String> {
        protocol::Steering::parse(s).map(Steering::from)
    }

    /// The API's name.
    pub fn as_str(self) -> &'static str {
        protocol::Steering::from(self).as_str()
    }

    /// What it means, for the goal page.
    pub fn describe(self) -> &'static str {
        protocol::Steering::from(self).describe()
    }
}

impl std::fmt::Display for Steering {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl From<Steering> for protocol::Steering {
    fn from(s: Steering) -> protocol::Steering {
        match s {
            Steering::AdvisedFirst => protocol::Steering::AdvisedFirst,
            Steering::Preference => protocol::Steering::Preference,
        }
    }
}

impl From<protocol::Steering> for Steering {
    fn from(s: protocol::Steering) -> Steering {
        match s {
            protocol::Steering::AdvisedFirst => Steering::AdvisedFirst,
            protocol::Steering::Preference => Steering::Preference,
        }
    }
}

/// The editable part of a goal version, already checked.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalSettings {
    pub advice_text: String,
    pub sessions_per_day: i64,
    pub session_length_s: f64,
    pub break_time_s: f64,
    pub start_date: Date,
    pub end_date: Option<Date>,
    pub priority: i64,
    pub steering: Steering,
}

/// The first day a goal may start or end on.
pub const EARLIEST_GOAL_DATE: Date = time::macros::date!(2000 - 01 - 01);
/// The last day a goal may start or end on.
pub const LATEST_GOAL_DATE: Date = time::macros::date!(2100 - 12 - 31);

impl GoalSettings {
    /// Checks the ranges; the error names the first offending field (in form order).
    pub fn parse(s: GoalSettings) -> Result<GoalSettings, (&'static str, String)> {
        match GoalDraft::from(s.clone()).problems().into_iter().next() {
            Some(problem) => Err(problem),
            None => Ok(s),
        }
    }
}

/// Goal settings being checked, each field `None` where it is missing (a form's blank field,
/// reported as such by whoever read the form), so that every other field is still checked.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GoalDraft {
    pub advice_text: Option<String>,
    pub sessions_per_day: Option<i64>,
    pub session_length_s: Option<f64>,
    pub break_time_s: Option<f64>,
    pub start_date: Option<Date>,
    /// `None`: no end date (or one that could not be read, reported already).
    pub end_date: Option<Date>,
    pub priority: Option<i64>,
    /// Never missing: a request without one keeps the current (or the default) steering.
    pub steering: Steering,
}

impl From<GoalSettings> for GoalDraft {
    fn from(s: GoalSettings) -> Self {
        GoalDraft {
            advice_text: Some(s.advice_text),
            sessions_per_day: Some(s.sessions_per_day),
            session_length_s: Some(s.session_length_s),
            break_time_s: Some(s.break_time_s),
            start_date: Some(s.start_date),
            end_date: s.end_date,
            priority: Some(s.priority),
            steering: s.steering,
        }
    }
}

impl GoalDraft {
    /// The settings when every field but the end date is present and nothing is wrong; else
    /// every problem, a missing field as "… is required".
    pub fn check(self) -> Result<GoalSettings, Vec<(&'static str, String)>> {
        let mut problems = self.problems();
        let missing = [
            ("advice_text", "advice text", self.advice_text.is_none()),
            (
                "sessions_per_day",
                "sessions per day",
                self.sessions_per_day.is_none(),
            ),
            ("priority", "priority", self.priority.is_none()),
            (
                "session_length_s",
                "session length",
                self.session_length_s.is_none(),
            ),
            ("break_time_s", "break time", self.break_time_s.is_none()),
            ("start_date", "start date", self.start_date.is_none()),
        ];
        for (field, words, absent) in missing {
            if absent {
                problems.push((field, format!("{words} is required")));
            }
        }
        match self {
            GoalDraft {
                advice_text: Some(advice_text),
                sessions_per_day: Some(sessions_per_day),
                session_length_s: Some(session_length_s),
                break_time_s: Some(break_time_s),
                start_date: Some(start_date),
                end_date,
                priority: Some(priority),
                steering,
            } if problems.is_empty() => Ok(GoalSettings {
                advice_text,
                sessions_per_day,
                session_length_s,
                break_time_s,
                start_date,
                end_date,
                priority,
                steering,
            }),
            _ => Err(problems),
        }
    }

    /// Every problem with the fields present, at most one per field, in form order; a rule
    /// between two fields (break before the end of the session, end after start) runs when both
    /// are present.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let mut out: Vec<(&'static str, String)> = vec![];
        let mut add = |field: &'static str, message: &str| out.push((field, message.into()));
        if let Some(text) = &self.advice_text {
            if text.trim().is_empty() {
                add("advice_text", "advice text must not be empty");
            } else if let Err(m) = super::text::no_nul(text) {
                add("advice_text", &m);
            } else if text.len() > 4000 {
                add("advice_text", "advice text is longer than 4000 bytes");
            }
        }
        if let Some(n) = self.sessions_per_day
            && !(1..=10).contains(&n)
        {
            add("sessions_per_day", "sessions per day must be 1-10");
        }
        if let Some(n) = self.priority
            && !(0..=100).contains(&n)
        {
            add("priority", "priority must be 0-100");
        }
        // The engine's task limits: a goal it could not plan for would fail every job.
        let lengths = orirl::task::MIN_SESSION_S..=orirl::task::MAX_SESSION_S;
        let length = self
            .session_length_s
            .filter(|l| l.is_finite() && lengths.contains(l));
        if self.session_length_s.is_some() && length.is_none() {
            add("session_length_s", "session length must be 60-3600 seconds");
        }
        if let Some(b) = self.break_time_s {
            if !(b.is_finite() && b >= 0.0) {
                add("break_time_s", "break time must be 0 or more seconds");
            } else if length.is_some_and(|l| b >= l) {
                add(
                    "break_time_s",
                    "break time must be shorter than the session length",
                );
            }
        }
        let in_range = |d: &Date| (EARLIEST_GOAL_DATE..=LATEST_GOAL_DATE).contains(d);
        let start = self.start_date.filter(in_range);
        if self.start_date.is_some() && start.is_none() {
            add("start_date", "start date must be in 2000-2100");
        }
        if let Some(end) = self.end_date {
            if !in_range(&end) {
                add("end_date", "end date must be in 2000-2100");
            } else if start.is_some_and(|s| end < s) {
                add("end_date", "end date is before the start date");
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use time::macros::date;

    fn settings() -> GoalSettings {
        GoalSettings {
            advice_text: "Stretch".into(),
            sessions_per_day: 2,
            session_length_s: 600.0,
            break_time_s: 300.0,
            start_date: date!(2026 - 01 - 01),
            end_date: None,
            priority: 0,
            steering: Steering::AdvisedFirst,
        }
    }

    #[test]
    fn steering_names_are_the_wire_names() {
        for s in protocol::Steering::ALL {
            assert_eq!(Steering::from(s).as_str(), s.as_str());
            assert_eq!(Steering::parse(s.as_str()), Ok(Steering::from(s)));
        }
        assert!(
            Steering::parse("model")
                .unwrap_err()
                .contains("advised_first")
        );
    }

    #[test]
    fn default_goal_settings_are_accepted() {
        assert!(GoalSettings::parse(settings()).is_ok());
    }

    #[test]
    fn a_break_not_shorter_than_the_session_is_refused() {
        let s = GoalSettings {
            break_time_s: 600.0,
            ..settings()
        };
        assert_eq!(GoalSettings::parse(s).unwrap_err().0, "break_time_s");
    }

    #[test]
    fn session_length_outside_one_minute_to_one_hour_is_refused() {
        for len in [59.0, 3601.0, f64::NAN] {
            let s = GoalSettings {
                session_length_s: len,
                break_time_s: 10.0,
                ..settings()
            };
            assert_eq!(GoalSettings::parse(s).unwrap_err().0, "session_length_s");
        }
    }

    #[test]
    fn dates_out_of_order_are_refused() {
        let s = GoalSettings {
            end_date: Some(date!(2025 - 12 - 31)),
            ..settings()
        };
        assert_eq!(GoalSettings::parse(s).unwrap_err().0, "end_date");
    }

    #[test]
    fn dates_outside_2000_to_2100_are_refused() {
        let s = GoalSettings {
            start_date: date!(1999 - 12 - 31),
            ..settings()
        };
        assert_eq!(GoalSettings::parse(s).unwrap_err().0, "start_date");
        let s = GoalSettings {
            start_date: date!(-0001 - 01 - 01),
            ..settings()
        };
        assert_eq!(GoalSettings::parse(s).unwrap_err().0, "start_date");
        let s = GoalSettings {
            end_date: Some(date!(2101 - 01 - 01)),
            ..settings()
        };
        assert_eq!(GoalSettings::parse(s).unwrap_err().0, "end_date");
    }

    #[test]
    fn sessions_per_day_outside_one_to_ten_is_refused() {
        for n in [0, 11] {
            let s = GoalSettings {
                sessions_per_day: n,
                ..settings()
            };
            assert_eq!(GoalSettings::parse(s).unwrap_err().0, "sessions_per_day");
        }
    }

    #[test]
    fn every_problem_is_reported_once_in_form_order() {
        let d = GoalDraft {
            sessions_per_day: Some(12),
            session_length_s: Some(30.0),
            break_time_s: Some(-1.0),
            start_date: Some(date!(1999 - 01 - 01)),
            end_date: Some(date!(2101 - 01 - 01)),
            priority: Some(101),
            ..GoalDraft::default()
        };
        let fields: Vec<_> = d.problems().into_iter().map(|(f, _)| f).collect();
        assert_eq!(
            fields,
            [
                "sessions_per_day",
                "priority",
                "session_length_s",
                "break_time_s",
                "start_date",
                "end_date"
            ]
        );
    }

    #[test]
    fn a_missing_field_skips_the_rules_that_need_it() {
        let d = GoalDraft {
            break_time_s: Some(5000.0),
            end_date: Some(date!(2001 - 01 - 01)),
            ..GoalDraft::default()
        };
        assert!(d.problems().is_empty(), "{:?}", d.problems());
    }
}

//! Goal settings and status, validated as SPEC §2 and issue 2 ask.
use serde::{Deserialize, Serialize};
use time::Date;

/// Where a goal stands.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, sqlx::Type, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
#[sqlx(rename_all = "snake_case")]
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
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, sqlx::Type, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
#[sqlx(rename_all = "snake_case")]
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
    /// Checks the ranges; the error names the offending field.
    pub fn parse(s: GoalSettings) -> Result<GoalSettings, (&'static str, String)> {
        if s.advice_text.trim().is_empty() {
            return Err(("advice_text", "advice text must not be empty".into()));
        }
        if let Err(m) = super::text::no_nul(&s.advice_text) {
            return Err(("advice_text", m));
        }
        if s.advice_text.len() > 4000 {
            return Err((
                "advice_text",
                "advice text is longer than 4000 bytes".into(),
            ));
        }
        if !(1..=10).contains(&s.sessions_per_day) {
            return Err(("sessions_per_day", "sessions per day must be 1-10".into()));
        }
        // The engine's task limits: a goal it could not plan for would fail every job.
        let lengths = orirl::task::MIN_SESSION_S..=orirl::task::MAX_SESSION_S;
        if !(s.session_length_s.is_finite() && lengths.contains(&s.session_length_s)) {
            return Err((
                "session_length_s",
                "session length must be 60-3600 seconds".into(),
            ));
        }
        if !(s.break_time_s.is_finite() && s.break_time_s >= 0.0) {
            return Err((
                "break_time_s",
                "break time must be 0 or more seconds".into(),
            ));
        }
        if s.break_time_s >= s.session_length_s {
            return Err((
                "break_time_s",
                "break time must be shorter than the session length".into(),
            ));
        }
        if !(EARLIEST_GOAL_DATE..=LATEST_GOAL_DATE).contains(&s.start_date) {
            return Err(("start_date", "start date must be in 2000-2100".into()));
        }
        if let Some(end) = s.end_date
            && !(EARLIEST_GOAL_DATE..=LATEST_GOAL_DATE).contains(&end)
        {
            return Err(("end_date", "end date must be in 2000-2100".into()));
        }
        if let Some(end) = s.end_date
            && end < s.start_date
        {
            return Err(("end_date", "end date is before the start date".into()));
        }
        if !(0..=100).contains(&s.priority) {
            return Err(("priority", "priority must be 0-100".into()));
        }
        Ok(s)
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
}

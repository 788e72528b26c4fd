//! The capability report: per body-part group, how often and how long the patient exercises,
//! the trend over weeks, the standing share and its shift, and plain-word flags (SPEC §6).
//!
//! Pure computation over session facts, so it is tested on hand-made sessions with known answers.
use std::collections::BTreeMap;

use serde::Serialize;
use time::{Date, Duration, OffsetDateTime};

/// What the report needs from one stored session.
#[derive(Debug, Clone)]
pub struct SessionFacts {
    /// When the session started.
    pub started_at: OffsetDateTime,
    /// The patient's calendar day it started on, in their zone: what puts it in a week (a
    /// session at 00:30 on a Monday in Amsterdam is that Monday's, not Sunday's in UTC).
    pub local_date: Date,
    /// Groups the session's advice set targeted.
    pub target_groups: Vec<String>,
    /// The activities performed.
    pub activities: Vec<ActivityFacts>,
}

/// One activity of a session.
#[derive(Debug, Clone)]
pub struct ActivityFacts {
    /// Body-part group of the option.
    pub group: String,
    /// Whether it was the standing variant.
    pub standing: bool,
    /// Measured seconds.
    pub duration_s: f64,
}

/// The report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CapabilityReport {
    /// Sessions the report is computed from.
    pub sessions: usize,
    /// Monday of each week covered, oldest first (ISO dates; weeks of the patient's own days).
    pub weeks: Vec<String>,
    /// One entry per group, in catalogue order.
    pub groups: Vec<GroupCapability>,
    /// Flags across groups, in words.
    pub flags: Vec<String>,
}

/// Capability indicators of one group.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct GroupCapability {
    /// Group name.
    pub group: String,
    /// Sessions in which the group was exercised at least once.
    pub sessions_with: usize,
    /// Activities of the group.
    pub activities: usize,
    /// Mean measured seconds per activity (`None` when never done).
    pub mean_duration_s: Option<f64>,
    /// Per week (aligned with `weeks`): activities of the group.
    pub weekly_count: Vec<usize>,
    /// Per week: mean seconds (`None` in weeks without the group).
    pub weekly_mean_duration_s: Vec<Option<f64>>,
    /// Share of this group's activities done standing.
    pub standing_share: Option<f64>,
    /// Standing share of the later half of the sessions minus the earlier half.
    pub standing_shift: Option<f64>,
    /// Sessions whose advice targeted this group.
    pub advised_sessions: usize,
    /// Of those, sessions in which the group was done.
    pub advised_sessions_done: usize,
    /// Flags for this group, in words.
    pub flags: Vec<String>,
}

/// Advised in at least this many sessions before "avoids … even when advised" may be said.
const MIN_ADVISED_FOR_FLAG: usize = 4;
/// Done in fewer than this share of advised sessions counts as avoiding.
const AVOID_SHARE: f64 = 0.25;
/// A standing-share change at least this large is worth a flag.
const SHIFT_FLAG: f64 = 0.25;
/// Activities of the group needed in each half of the history before a shift is flagged.
const MIN_ACTIVITIES_FOR_SHIFT_FLAG: usize = 5;
/// Consecutive weekly falls in mean duration worth a flag.
const FALLING_WEEKS: usize = 3;

fn monday_of(d: Date) -> Date {
    d - Duration::days(i64::from(d.weekday().number_days_from_monday()))
}

fn mean(xs: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (sum, n) = xs
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| sum / n as f64)
}

fn standing_share<'a>(acts: impl IntoIterator<Item = &'a ActivityFacts>) -> Option<f64> {
    mean(acts.into_iter().map(|a| if a.standing { 1.0 } else { 0.0 }))
}

/// Compute the report over `sessions` (any order) for the groups in `groups` (catalogue order).
pub fn capability_report(groups: &[String], sessions: &[SessionFacts]) -> CapabilityReport {
    let mut sessions: Vec<&SessionFacts> = sessions.iter().collect();
    sessions.sort_by_key(|s| s.started_at);
    let weeks: Vec<Date> = match (sessions.first(), sessions.last()) {
        (Some(first), Some(last)) => {
            let (mut w, end) = (monday_of(first.local_date), monday_of(last.local_date));
            let mut weeks = vec![];
            while w <= end {
                weeks.push(w);
                w += Duration::weeks(1);
            }
            weeks
        }
        _ => vec![],
    };
    let week_index: BTreeMap<Date, usize> =
        weeks.iter().enumerate().map(|(i, w)| (*w, i)).collect();
    let half = sessions.len() / 2;
    let mut all_flags = vec![];
    let groups = groups
        .iter()
        .map(|g| {
            let of_group = |s: &&SessionFacts| -> Vec<ActivityFacts> {
                s.activities.iter().filter(|a| &a.group == g).cloned().collect()
            };
            let acts: Vec<ActivityFacts> = sessions.iter().flat_map(of_group).collect();
            let mut weekly: Vec<Vec<f64>> = vec![vec![]; weeks.len()];
            for s in &sessions {
                let w = week_index[&monday_of(s.local_date)];
                weekly[w].extend(of_group(s).iter().map(|a| a.duration_s));
            }
            let weekly_mean: Vec<Option<f64>> = weekly.iter().map(|d| mean(d.iter().copied())).collect();
            let advised: Vec<&&SessionFacts> = sessions.iter().filter(|s| s.target_groups.contains(g)).collect();
            let advised_done = advised.iter().filter(|s| !of_group(s).is_empty()).count();
            let early_acts: Vec<ActivityFacts> = sessions[..half].iter().flat_map(of_group).collect();
            let late_acts: Vec<ActivityFacts> = sessions[half..].iter().flat_map(of_group).collect();
            let early = standing_share(early_acts.iter());
            let late = standing_share(late_acts.iter());
            // A shift seen in a handful of activities is noise, not a change worth a flag.
            let enough_for_flag = early_acts.len().min(late_acts.len()) >= MIN_ACTIVITIES_FOR_SHIFT_FLAG;
            let standing_shift = match (early, late) {
                (Some(e), Some(l)) if half > 0 => Some(l - e),
                _ => None,
            };
            let mut flags = vec![];
            let w = super::group_name_words(g);
            if advised.len() >= MIN_ADVISED_FOR_FLAG
                && (advised_done as f64) < AVOID_SHARE * advised.len() as f64
            {
                flags.push(format!(
                    "avoids {w} exercises even when advised ({advised_done} of {} advised sessions)",
                    advised.len()
                ));
            }
            let observed: Vec<f64> = weekly_mean.iter().rev().map_while(|m| *m).collect();
            if observed.len() > FALLING_WEEKS && observed.windows(2).take(FALLING_WEEKS).all(|w| w[0] < w[1]) {
                flags.push(format!("{w} exercises getting shorter for {FALLING_WEEKS} weeks in a row"));
            }
            if let (Some(shift), Some(e), Some(l)) = (standing_shift, early, late)
                && enough_for_flag
                && shift.abs() >= SHIFT_FLAG
            {
                let way = if shift > 0.0 { "more" } else { "less" };
                flags.push(format!(
                    "does {w} exercises standing {way} often than before ({:.0}% of the time, was {:.0}%)",
                    l * 100.0,
                    e * 100.0
                ));
            }
            all_flags.extend(flags.iter().cloned());
            GroupCapability {
                group: g.clone(),
                sessions_with: sessions.iter().filter(|s| !of_group(s).is_empty()).count(),
                activities: acts.len(),
                mean_duration_s: mean(acts.iter().map(|a| a.duration_s)),
                weekly_count: weekly.iter().map(Vec::len).collect(),
                weekly_mean_duration_s: weekly_mean,
                standing_share: standing_share(acts.iter()),
                standing_shift,
                advised_sessions: advised.len(),
                advised_sessions_done: advised_done,
                flags,
            }
        })
        .collect();
    CapabilityReport {
        sessions: sessions.len(),
        weeks: weeks.iter().map(|w| w.to_string()).collect(),
        groups,
        flags: all_flags,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use time::macros::datetime;

    fn groups() -> Vec<String> {
        ["neck", "wrists", "back"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
    fn act(group: &str, standing: bool, duration_s: f64) -> ActivityFacts {
        ActivityFacts {
            group: group.into(),
            standing,
            duration_s,
        }
    }
    fn session(day: i64, targets: &[&str], activities: Vec<ActivityFacts>) -> SessionFacts {
        let started_at = datetime!(2026-11-02 09:00 UTC) + Duration::days(day);
        SessionFacts {
            started_at,
            local_date: started_at.date(),
            target_groups: targets.iter().map(|s| s.to_string()).collect(),
            activities,
        }
    }

    #[test]
    fn a_session_falls_in_the_week_of_the_patients_own_day() {
        // 23:30 UTC on Sunday 8 Nov is 00:30 on Monday 9 Nov in Amsterdam: that Monday's week.
        let started_at = datetime!(2026-11-08 23:30 UTC);
        let s = vec![SessionFacts {
            started_at,
            local_date: time::macros::date!(2026 - 11 - 09),
            target_groups: vec![],
            activities: vec![act("back", true, 60.0)],
        }];
        let r = capability_report(&groups(), &s);
        assert_eq!(r.weeks, vec!["2026-11-09".to_string()]);
    }

    #[test]
    fn counts_and_means_are_per_group() {
        let s = vec![
            session(
                0,
                &["back"],
                vec![
                    act("back", true, 60.0),
                    act("back", false, 120.0),
                    act("neck", true, 30.0),
                ],
            ),
            session(1, &["back"], vec![act("neck", true, 90.0)]),
        ];
        let r = capability_report(&groups(), &s);
        let back = &r.groups[2];
        assert_eq!((back.activities, back.sessions_with), (2, 1));
        assert_eq!(back.mean_duration_s, Some(90.0));
        assert_eq!(back.standing_share, Some(0.5));
        assert_eq!(r.groups[0].mean_duration_s, Some(60.0));
        assert_eq!(r.groups[1].mean_duration_s, None);
        assert_eq!(r.weeks, vec!["2026-11-02"]);
    }

    #[test]
    fn a_group_skipped_when_advised_is_flagged() {
        let s: Vec<_> = (0..8)
            .map(|d| session(d, &["wrists"], vec![act("neck", true, 60.0)]))
            .collect();
        let r = capability_report(&groups(), &s);
        assert_eq!(r.groups[1].advised_sessions, 8);
        assert_eq!(r.groups[1].advised_sessions_done, 0);
        assert!(
            r.flags
                .iter()
                .any(|f| f.starts_with("avoids wrist exercises even when advised")),
            "{:?}",
            r.flags
        );
        assert!(!r.flags.iter().any(|f| f.contains("neck")), "{:?}", r.flags);
    }

    #[test]
    fn a_group_done_when_advised_is_not_flagged() {
        let s: Vec<_> = (0..8)
            .map(|d| session(d, &["wrists"], vec![act("wrists", true, 60.0)]))
            .collect();
        assert!(capability_report(&groups(), &s).flags.is_empty());
    }

    #[test]
    fn durations_falling_for_three_weeks_are_flagged_and_weeks_line_up() {
        let s: Vec<_> = (0..4)
            .map(|w| {
                session(
                    7 * w,
                    &[],
                    vec![act("back", false, 120.0 - 20.0 * w as f64)],
                )
            })
            .collect();
        let r = capability_report(&groups(), &s);
        assert_eq!(r.weeks.len(), 4);
        assert_eq!(r.groups[2].weekly_count, vec![1, 1, 1, 1]);
        assert_eq!(r.groups[2].weekly_mean_duration_s[3], Some(60.0));
        assert!(
            r.flags
                .contains(&"back exercises getting shorter for 3 weeks in a row".to_string()),
            "{:?}",
            r.flags
        );
        // Two falls are not three.
        let r = capability_report(&groups(), &s[1..]);
        assert!(r.flags.is_empty(), "{:?}", r.flags);
    }

    #[test]
    fn a_shift_towards_standing_is_measured_and_flagged() {
        let mut s: Vec<_> = (0..6)
            .map(|d| session(d, &[], vec![act("neck", false, 60.0)]))
            .collect();
        s.extend((6..12).map(|d| session(d, &[], vec![act("neck", true, 60.0)])));
        let r = capability_report(&groups(), &s);
        assert_eq!(r.groups[0].standing_shift, Some(1.0));
        assert!(
            r.flags
                .iter()
                .any(|f| f
                    == "does neck exercises standing more often than before (100% of the time, was 0%)"),
            "{:?}",
            r.flags
        );
    }

    #[test]
    fn a_shift_in_a_handful_of_activities_is_measured_but_not_flagged() {
        let s = vec![
            session(
                0,
                &[],
                vec![act("neck", false, 60.0), act("neck", false, 60.0)],
            ),
            session(
                1,
                &[],
                vec![act("neck", true, 60.0), act("neck", true, 60.0)],
            ),
        ];
        let r = capability_report(&groups(), &s);
        assert_eq!(r.groups[0].standing_shift, Some(1.0));
        assert!(r.flags.is_empty(), "{:?}", r.flags);
    }

    #[test]
    fn no_sessions_give_an_empty_report() {
        let r = capability_report(&groups(), &[]);
        assert_eq!((r.sessions, r.weeks.len(), r.flags.len()), (0, 0, 0));
        assert_eq!(r.groups[0].standing_shift, None);
    }
}

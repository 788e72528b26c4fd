//! A drift check in words (issue 16): what changed in the patient's choices and since when, for
//! caregivers in plain words ("Back exercises are now picked less than before 24 November
//! 2026."), and for therapists with the evidence in numbers (held-out NLL of the recent window
//! against the whole history, and each contrast and share of activities before and since).
use orirl::drift::{ContrastChange, DriftCheck};
use orirl::features::{DurationBucket, Group};
use serde::Serialize;

use super::group_words;
use crate::domain::Timestamp;

/// Changes named in words (the largest first).
const SHOWN: usize = 4;

/// What the patient page and the report show of a version's drift check.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct DriftFlag {
    /// Whether the patient's choices changed significantly.
    pub changed: bool,
    /// When the changed behaviour began, as a date in the patient's zone ("24 November 2026").
    pub since: Option<String>,
    /// Plain sentences, largest change first (empty without a change).
    pub statements: Vec<String>,
    /// The numbers behind them (therapists only).
    pub evidence: Option<DriftEvidence>,
}

/// The numbers behind a flag.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct DriftEvidence {
    /// The test's outcome: held-out NLL of the window and the whole history, gain, z.
    pub test: String,
    /// Since which session, and what rankings use.
    pub since: Option<String>,
    /// One line per changed contrast: before → since, and shares of activities.
    pub changes: Vec<String>,
}

/// A date in the patient's zone: "24 November 2026".
fn date_words(t: Timestamp, timezone: &str) -> String {
    let zone = jiff::tz::TimeZone::get(timezone).unwrap_or(jiff::tz::TimeZone::UTC);
    match jiff::Timestamp::new(t.0.unix_timestamp(), 0) {
        Ok(ts) => ts.to_zoned_datetime(zone).strftime("%-d %B %Y").to_string(),
        Err(_) => t.minute(),
    }
}

/// The thing a contrast key is about, and whether "picked more/less" reads right for it.
fn subject(key: &str) -> Option<String> {
    if let Some(g) = key.strip_prefix("group.") {
        let w = group_words(Group::parse(g).ok()?);
        return Some(format!("{}{} exercises", w[..1].to_uppercase(), &w[1..]));
    }
    (key == "standing").then(|| "Standing exercises".to_string())
}

fn bucket_words(key: &str) -> Option<&'static str> {
    let b = DurationBucket::ALL
        .into_iter()
        .find(|b| key.strip_prefix("duration.") == Some(b.as_str()))?;
    Some(match b {
        DurationBucket::D0 => "Activities under a minute",
        DurationBucket::D1 => "Activities of one to two minutes",
        DurationBucket::D2 => "Activities of two to three minutes",
        DurationBucket::D3 => "Activities of three minutes or more",
    })
}

/// One change in plain words, e.g. "Back exercises are now picked less than before 24 November
/// 2026."
pub fn change_words(c: &ContrastChange, since: &str) -> Option<String> {
    let up = c.recent > c.before;
    let more = if up { "more" } else { "less" };
    if let Some(s) = subject(&c.key) {
        return Some(format!("{s} are now picked {more} than before {since}."));
    }
    if let Some(b) = bucket_words(&c.key) {
        return Some(format!("{b} are now picked {more} than before {since}."));
    }
    match c.key.as_str() {
        "repetition" if up => Some(format!(
            "Now repeats the same kind of exercise more readily than before {since}."
        )),
        "repetition" => Some(format!("Now looks for more variety than before {since}.")),
        "session_length" if up => Some(format!("Now keeps going longer than before {since}.")),
        "session_length" => Some(format!("Now prefers shorter sessions than before {since}.")),
        _ => None,
    }
}

/// What a contrast compares, for the therapist's lines.
fn label(key: &str) -> String {
    if let Some(s) = subject(key) {
        return if key == "standing" {
            "Standing rather than seated or lying".into()
        } else {
            s
        };
    }
    if let Some(b) = bucket_words(key) {
        return b.to_string();
    }
    match key {
        "repetition" => "Repeating a group in a session".into(),
        "session_length" => "Going on past five minutes".into(),
        other => other.to_string(),
    }
}

fn percent(x: Option<f64>) -> String {
    x.map_or_else(|| "—".into(), |v| format!("{:.0} %", 100.0 * v))
}

/// The flag of a check. `None` when there is nothing to show: no change and no numbers asked
/// for (`diagnostics`: the reader is a therapist), or a check that compared nothing for a
/// caregiver.
pub fn flag(
    check: &DriftCheck,
    since_at: Option<Timestamp>,
    timezone: &str,
    diagnostics: bool,
) -> Option<DriftFlag> {
    let changed = check.significant;
    if !changed && !diagnostics {
        return None;
    }
    let since = since_at.map(|t| date_words(t, timezone));
    let since_text = since.clone().unwrap_or_else(|| "recently".into());
    let mut statements: Vec<String> = if changed {
        check
            .changes
            .iter()
            .filter_map(|c| change_words(c, &since_text))
            .take(SHOWN)
            .collect()
    } else {
        vec![]
    };
    if changed && statements.is_empty() {
        statements.push(format!(
            "The patient's choices have changed since {since_text}."
        ));
    }
    let evidence = diagnostics.then(|| evidence(check, since.as_deref()));
    Some(DriftFlag {
        changed,
        since,
        statements,
        evidence,
    })
}

fn evidence(c: &DriftCheck, since: Option<&str>) -> DriftEvidence {
    let s = &c.settings;
    let test = match (c.whole_nll, c.window_nll, c.gain, c.z) {
        (Some(whole), Some(window), Some(gain), Some(z)) => format!(
            "Held-out NLL on the {} newest sessions ({} choices): the last {} sessions predict them at {window:.2} nats per choice, the whole history ({} sessions) at {whole:.2}; gain {gain:+.2} ({z:+.1} standard errors). A change is flagged at a gain of at least {:.2} and {:.1} standard errors.",
            c.held_out_sessions,
            c.held_out_choices,
            c.window_sessions,
            c.history_sessions,
            s.min_gain,
            s.z
        ),
        _ => format!("Not tested: {}.", c.reason),
    };
    let since = c.since_session.filter(|_| c.significant).map(|i| {
        let sessions = c.recent.as_ref().map_or(0, |r| r.sessions);
        format!(
            "Changed from session {} ({}); rankings use the model of the {sessions} sessions since.",
            i + 1,
            since.unwrap_or("date unknown")
        )
    });
    let changes = if c.significant {
        c.changes
            .iter()
            .map(|x| {
                let shares = if x.share_before.is_some() || x.share_recent.is_some() {
                    format!(
                        "; share of activities {} → {}",
                        percent(x.share_before),
                        percent(x.share_recent)
                    )
                } else {
                    String::new()
                };
                format!(
                    "{}: {:+.2} → {:+.2}{shares}",
                    label(&x.key),
                    x.before,
                    x.recent
                )
            })
            .collect()
    } else {
        vec![]
    };
    DriftEvidence {
        test,
        since,
        changes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use orirl::drift::{DriftSettings, RecentModel};
    use time::macros::datetime;

    fn change(key: &str, before: f64, recent: f64, shares: Option<(f64, f64)>) -> ContrastChange {
        ContrastChange {
            key: key.into(),
            before,
            recent,
            share_before: shares.map(|s| s.0),
            share_recent: shares.map(|s| s.1),
        }
    }

    fn check(significant: bool) -> DriftCheck {
        DriftCheck {
            held_out_sessions: 5,
            held_out_choices: 41,
            window_sessions: 12,
            history_sessions: 35,
            whole_nll: Some(2.863),
            window_nll: Some(2.601),
            gain: Some(0.262),
            z: Some(1.16),
            significant,
            since_session: significant.then_some(20),
            changes: if significant {
                vec![
                    change("group.back", 1.1, -0.9, Some((0.35, 0.06))),
                    change("standing", 0.8, -0.7, Some((0.6, 0.2))),
                    change("session_length", 0.0, -0.8, None),
                    change("repetition", -0.2, -0.9, None),
                    change("duration.d0", -0.1, 0.6, None),
                ]
            } else {
                vec![]
            },
            recent: significant.then(|| RecentModel {
                theta: vec![0.0; 54],
                k: Default::default(),
                alpha: 1.0,
                sessions: 20,
            }),
            tested: true,
            settings: DriftSettings::default(),
            reason: String::new(),
        }
    }

    const SINCE: Timestamp = Timestamp(datetime!(2026-11-23 23:30 UTC));

    #[test]
    fn a_caregiver_reads_what_changed_and_since_when_in_plain_words() {
        // 23:30 UTC is already 24 November in Amsterdam.
        let f = flag(&check(true), Some(SINCE), "Europe/Amsterdam", false).unwrap();
        assert!(f.changed && f.evidence.is_none());
        assert_eq!(f.since.as_deref(), Some("24 November 2026"));
        assert_eq!(
            f.statements,
            vec![
                "Back exercises are now picked less than before 24 November 2026.",
                "Standing exercises are now picked less than before 24 November 2026.",
                "Now prefers shorter sessions than before 24 November 2026.",
                "Now looks for more variety than before 24 November 2026.",
            ]
        );
        for s in &f.statements {
            // No number but the date.
            let words = s.replace("24 November 2026", "");
            assert!(!words.contains(|c: char| c.is_ascii_digit()), "{s}");
            for jargon in ["θ", "NLL", "nats", "contrast", "reward", "model"] {
                assert!(!s.contains(jargon), "{s}");
            }
        }
    }

    #[test]
    fn the_other_directions_and_durations_read_true() {
        let up = |key: &str| change_words(&change(key, -0.5, 0.5, None), "1 May 2026").unwrap();
        assert_eq!(
            up("group.toes"),
            "Toe and foot exercises are now picked more than before 1 May 2026."
        );
        assert_eq!(
            up("duration.d0"),
            "Activities under a minute are now picked more than before 1 May 2026."
        );
        assert_eq!(
            up("repetition"),
            "Now repeats the same kind of exercise more readily than before 1 May 2026."
        );
        assert_eq!(
            up("session_length"),
            "Now keeps going longer than before 1 May 2026."
        );
        assert_eq!(change_words(&change("nonsense", 0.0, 1.0, None), "x"), None);
    }

    #[test]
    fn a_therapist_also_sees_the_numbers() {
        let f = flag(&check(true), Some(SINCE), "UTC", true).unwrap();
        let e = f.evidence.unwrap();
        assert!(e.test.contains("the last 12 sessions predict them at 2.60 nats per choice, the whole history (35 sessions) at 2.86; gain +0.26 (+1.2 standard errors)"), "{}", e.test);
        assert_eq!(
            e.since.as_deref(),
            Some(
                "Changed from session 21 (23 November 2026); rankings use the model of the 20 sessions since."
            )
        );
        assert_eq!(
            e.changes[0],
            "Back exercises: +1.10 → -0.90; share of activities 35 % → 6 %"
        );
        assert_eq!(e.changes[2], "Going on past five minutes: +0.00 → -0.80");
    }

    #[test]
    fn no_change_is_shown_to_therapists_only() {
        assert_eq!(flag(&check(false), None, "UTC", false), None);
        let f = flag(&check(false), None, "UTC", true).unwrap();
        assert!(!f.changed && f.statements.is_empty());
        assert!(f.evidence.unwrap().test.contains("gain +0.26"));
        let untested = DriftCheck::untested(
            DriftSettings::default(),
            "12 sessions: a drift check needs at least 21".into(),
        );
        let f = flag(&untested, None, "UTC", true).unwrap();
        assert_eq!(
            f.evidence.unwrap().test,
            "Not tested: 12 sessions: a drift check needs at least 21."
        );
    }
}

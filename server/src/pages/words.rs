//! Plain words for what pages show caregivers and therapists: advice-set titles instead of
//! keys, why a session ended, lengths in minutes, and times in the patient's own zone. Stored
//! names (`patient_stopped`, `wrist_tension`) and UTC timestamps stay in the JSON API; pages
//! say them the way a person would.
use std::collections::BTreeMap;

use protocol::EndReason;

use crate::db::advice_sets::AdviceSet;
use crate::domain::Timestamp;

/// Why a session ended, as a sentence ending: "Ended because …".
pub fn end_reason(r: EndReason) -> &'static str {
    match r {
        EndReason::TimeBudget => "the session time was up",
        EndReason::PatientStopped => "the patient chose to stop",
        EndReason::Aborted => "it was interrupted",
    }
}

/// Seconds as minutes: "45 s" under a minute, "1.5 min", "10 min".
pub fn minutes(seconds: f64) -> String {
    if !seconds.is_finite() || seconds < 0.0 {
        return "—".into();
    }
    if seconds < 60.0 {
        return format!("{seconds:.0} s");
    }
    let m = seconds / 60.0;
    if m < 10.0 && (m - m.round()).abs() >= 0.05 {
        format!("{m:.1} min")
    } else {
        format!("{m:.0} min")
    }
}

/// A moment in the patient's zone with the zone's abbreviation: "15 Dec 2026, 11:00 CET".
/// An unknown zone falls back to UTC and says so.
pub fn local_time(t: Timestamp, timezone: &str) -> String {
    let zone = jiff::tz::TimeZone::get(timezone).unwrap_or(jiff::tz::TimeZone::UTC);
    match jiff::Timestamp::from_second(t.0.unix_timestamp()) {
        Ok(ts) => ts
            .to_zoned_datetime(zone)
            .strftime("%-d %b %Y, %H:%M %Z")
            .to_string(),
        Err(_) => t.minute(),
    }
}

/// Advice-set titles by key ("Wrist tension" for `wrist_tension`).
#[derive(Debug, Default, Clone)]
pub struct AdviceTitles(BTreeMap<String, String>);

impl AdviceTitles {
    /// From the advice sets the service lists.
    pub fn new(sets: Vec<AdviceSet>) -> AdviceTitles {
        AdviceTitles(sets.into_iter().map(|a| (a.key, a.title)).collect())
    }

    /// The title of `key`; a key without a title (a deleted set) is written as words.
    pub fn title(&self, key: &str) -> String {
        self.0
            .get(key)
            .cloned()
            .unwrap_or_else(|| capitalised(&key.replace(['_', '.'], " ")))
    }
}

/// `s` with its first letter in upper case ("Toe and foot").
pub fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_are_local_with_the_zone() {
        let t = Timestamp::parse("2026-12-15T10:00:00.123456789Z").unwrap();
        assert_eq!(local_time(t, "Europe/Amsterdam"), "15 Dec 2026, 11:00 CET");
        let summer = Timestamp::parse("2026-07-01T10:00:00Z").unwrap();
        assert_eq!(
            local_time(summer, "Europe/Amsterdam"),
            "1 Jul 2026, 12:00 CEST"
        );
        assert_eq!(local_time(t, "Nowhere/Else"), "15 Dec 2026, 10:00 UTC");
    }

    #[test]
    fn lengths_are_minutes() {
        assert_eq!(minutes(600.0), "10 min");
        assert_eq!(minutes(90.0), "1.5 min");
        assert_eq!(minutes(45.0), "45 s");
        assert_eq!(minutes(1200.0), "20 min");
    }

    #[test]
    fn an_unknown_key_is_written_as_words() {
        let t = AdviceTitles::default();
        assert_eq!(
            t.title("limited_hallux_dorsiflexion"),
            "Limited hallux dorsiflexion"
        );
    }
}

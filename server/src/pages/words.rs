//! Plain words for what pages show caregivers and therapists: advice-set titles instead of
//! keys and lengths in minutes. Stored names (`wrist_tension`) stay in the JSON API; pages say
//! them the way a person would. Times in the patient's zone are `Timestamp::local_minute`; why a
//! session ended is `service::sessions::end_reason_words` (the CSV export says it too).
use std::collections::BTreeMap;

use crate::db::advice_sets::AdviceSet;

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

//! The preference report: the patient's strongest likes and dislikes in plain words (SPEC §6).
//!
//! Raw θ entries mislead: several features move together (the first time a group is done,
//! `act.group.g`, `X.g` and `X2.g` are all 1), and a constant shifted between one-hot blocks
//! changes nothing (SPEC §3). So statements are made about *behavioural contrasts* computed from
//! θ, each a difference the patient's choices can actually reveal:
//! - group appeal: the reward of doing a group for the first time, centred over groups;
//! - repetition: the extra reward of doing a group a second time rather than the first;
//! - standing: first standing activity minus first seated one;
//! - duration: the duration-bucket weights, centred over buckets;
//! - session length: late time buckets (≥ 5 min) against early ones.
use serde::Serialize;

const GROUPS: [&str; 8] = [
    "neck",
    "pecs",
    "traps",
    "wrists",
    "back",
    "hips",
    "hamstrings",
    "toes",
];
const BUCKETS: [(&str, &str); 4] = [
    ("d0", "under a minute"),
    ("d1", "one to two minutes"),
    ("d2", "two to three minutes"),
    ("d3", "three minutes or more"),
];
/// Statements weaker than this are not worth a caregiver's attention.
const MIN_WEIGHT: f64 = 0.05;

/// One statement with its weight (positive: likes).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Statement {
    /// Stable key, e.g. `group.back`, `standing`, `repetition`.
    pub key: String,
    /// Plain words, e.g. "likes back exercises".
    pub text: String,
    /// The contrast's weight in reward units.
    pub weight: f64,
}

/// The report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PreferenceReport {
    /// Strongest positive statements, strongest first.
    pub likes: Vec<Statement>,
    /// Strongest negative statements, strongest first.
    pub dislikes: Vec<Statement>,
    /// Every contrast, for charts (same order each time: groups, standing, repetition, durations, length).
    pub all: Vec<Statement>,
    /// How to read the weights.
    pub note: String,
}

/// Build the report from θ given by feature name (unknown names are ignored, missing ones are 0).
pub fn preference_report(theta: &[(String, f64)], strongest: usize) -> PreferenceReport {
    let w = |name: &str| {
        theta
            .iter()
            .find(|(n, _)| n == name)
            .map_or(0.0, |(_, v)| *v)
    };
    let first_time =
        |g: &str| w(&format!("act.group.{g}")) + w(&format!("X.{g}")) + w(&format!("X2.{g}"));
    // Second time: X = 2, X2 = 4, XX = 2·1.
    let second_time = |g: &str| {
        w(&format!("act.group.{g}"))
            + 2.0 * w(&format!("X.{g}"))
            + 4.0 * w(&format!("X2.{g}"))
            + 2.0 * w(&format!("XX.{g}"))
    };
    let appeal: Vec<f64> = GROUPS.iter().map(|g| first_time(g)).collect();
    let mean_appeal = appeal.iter().sum::<f64>() / GROUPS.len() as f64;
    let mut all = vec![];
    for (g, a) in GROUPS.iter().zip(&appeal) {
        let c = a - mean_appeal;
        let text = if c >= 0.0 {
            format!("likes {g} exercises")
        } else {
            format!("dislikes {g} exercises")
        };
        all.push(Statement {
            key: format!("group.{g}"),
            text,
            weight: c,
        });
    }
    let standing = w("act.standing") + w("V.standing") + w("V2.standing")
        - w("V.non_standing")
        - w("V2.non_standing");
    all.push(Statement {
        key: "standing".into(),
        text: if standing >= 0.0 {
            "prefers standing exercises".into()
        } else {
            "prefers seated or lying exercises".into()
        },
        weight: standing,
    });
    let repetition = GROUPS
        .iter()
        .map(|g| second_time(g) - first_time(g))
        .sum::<f64>()
        / GROUPS.len() as f64;
    all.push(Statement {
        key: "repetition".into(),
        text: if repetition >= 0.0 {
            "likes repeating the same exercise".into()
        } else {
            "seeks variety between exercises".into()
        },
        weight: repetition,
    });
    let dur: Vec<f64> = BUCKETS
        .iter()
        .map(|(b, _)| w(&format!("act.dur.{b}")))
        .collect();
    let mean_dur = dur.iter().sum::<f64>() / dur.len() as f64;
    for ((b, words), d) in BUCKETS.iter().zip(&dur) {
        let c = d - mean_dur;
        let verb = if c >= 0.0 { "prefers" } else { "avoids" };
        all.push(Statement {
            key: format!("duration.{b}"),
            text: format!("{verb} activities of {words}"),
            weight: c,
        });
    }
    let t = |i: usize| w(&format!("T.{i}"));
    let late = (5..=10).map(t).sum::<f64>() / 6.0 - (0..5).map(t).sum::<f64>() / 5.0;
    all.push(Statement {
        key: "session_length".into(),
        text: if late >= 0.0 {
            "keeps going past five minutes".into()
        } else {
            "prefers short sessions".into()
        },
        weight: late,
    });
    let strong = |positive: bool| {
        let mut s: Vec<Statement> = all
            .iter()
            .filter(|s| s.weight.abs() >= MIN_WEIGHT && (s.weight > 0.0) == positive)
            .cloned()
            .collect();
        s.sort_by(|a, b| b.weight.abs().total_cmp(&a.weight.abs()));
        s.truncate(strongest);
        s
    };
    PreferenceReport {
        likes: strong(true),
        dislikes: strong(false),
        all: all.clone(),
        note: "Weights are relative: a group's weight compares it with the average group, a duration with the \
               average duration. They come from the patient's own choices; only differences the choices can reveal are shown."
            .into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn theta(entries: &[(&str, f64)]) -> Vec<(String, f64)> {
        entries.iter().map(|(n, v)| (n.to_string(), *v)).collect()
    }

    #[test]
    fn a_liked_group_and_standing_come_first() {
        let r = preference_report(
            &theta(&[
                ("act.group.back", 1.2),
                ("act.standing", 0.6),
                ("act.group.wrists", -0.9),
            ]),
            3,
        );
        assert_eq!(r.likes[0].key, "group.back");
        assert!(
            r.likes
                .iter()
                .any(|s| s.text == "prefers standing exercises"),
            "{:?}",
            r.likes
        );
        assert_eq!(r.dislikes[0].text, "dislikes wrists exercises");
    }

    #[test]
    fn a_constant_added_to_every_group_changes_nothing() {
        let base = theta(&[("act.group.back", 1.0), ("act.group.neck", -0.5)]);
        let mut shifted = base.clone();
        shifted.extend(GROUPS.iter().map(|g| (format!("X.{g}"), 3.0)));
        let a = preference_report(&base, 3);
        let b = preference_report(&shifted, 3);
        for (x, y) in a
            .all
            .iter()
            .zip(&b.all)
            .filter(|(x, _)| x.key.starts_with("group."))
        {
            assert!((x.weight - y.weight).abs() < 1e-12, "{x:?} vs {y:?}");
        }
    }

    #[test]
    fn negative_second_occurrence_reads_as_variety_seeking() {
        let t: Vec<(String, f64)> = GROUPS.iter().map(|g| (format!("XX.{g}"), -0.5)).collect();
        let r = preference_report(&t, 3);
        assert_eq!(r.dislikes[0].key, "repetition");
        assert_eq!(r.dislikes[0].text, "seeks variety between exercises");
        assert!((r.dislikes[0].weight + 1.0).abs() < 1e-12);
    }

    #[test]
    fn weak_statements_are_left_out() {
        let r = preference_report(&theta(&[("act.standing", 0.01)]), 3);
        assert!(r.likes.is_empty() && r.dislikes.is_empty());
        assert_eq!(r.all.len(), 8 + 1 + 1 + 4 + 1);
    }
}

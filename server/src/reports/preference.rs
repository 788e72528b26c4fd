//! The preference report: the patient's strongest likes and dislikes in plain words (SPEC §6).
//!
//! The statements are about the *behavioural contrasts* of θ that `orirl::contrasts` computes
//! (each a difference the patient's choices can actually reveal): group appeal, standing,
//! repetition, duration and session length.
use orirl::contrasts::Contrasts;
use orirl::features::{DurationBucket, Group, N_FEATURES, feature_index};
use serde::Serialize;

/// A duration bucket in words.
fn bucket_words(b: DurationBucket) -> &'static str {
    match b {
        DurationBucket::D0 => "under a minute",
        DurationBucket::D1 => "one to two minutes",
        DurationBucket::D2 => "two to three minutes",
        DurationBucket::D3 => "three minutes or more",
    }
}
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

/// The report of a model's θ (the engine's result names its features).
pub fn model_preference_report(
    result: &orirl::inference::InferenceResult,
    strongest: usize,
) -> PreferenceReport {
    let theta: Vec<(String, f64)> = result
        .feature_names
        .iter()
        .cloned()
        .zip(result.theta.iter().copied())
        .collect();
    preference_report(&theta, strongest)
}

/// Build the report from θ given by feature name (unknown names are ignored, missing ones are 0).
pub fn preference_report(theta: &[(String, f64)], strongest: usize) -> PreferenceReport {
    // θ in SPEC order; the first entry of a name counts.
    let mut th = [0.0; N_FEATURES];
    let mut seen = [false; N_FEATURES];
    for (name, v) in theta {
        if let Some(i) = feature_index(name)
            && !seen[i]
        {
            th[i] = *v;
            seen[i] = true;
        }
    }
    let c = Contrasts::of(&th);
    let mut all = vec![];
    for g in Group::ALL {
        let weight = c.appeal(g);
        let text = if weight >= 0.0 {
            format!("likes {g} exercises")
        } else {
            format!("dislikes {g} exercises")
        };
        all.push(Statement {
            key: format!("group.{g}"),
            text,
            weight,
        });
    }
    all.push(Statement {
        key: "standing".into(),
        text: if c.standing >= 0.0 {
            "prefers standing exercises".into()
        } else {
            "prefers seated or lying exercises".into()
        },
        weight: c.standing,
    });
    all.push(Statement {
        key: "repetition".into(),
        text: if c.repetition >= 0.0 {
            "likes repeating the same exercise".into()
        } else {
            "seeks variety between exercises".into()
        },
        weight: c.repetition,
    });
    for b in DurationBucket::ALL {
        let weight = c.duration_of(b);
        let verb = if weight >= 0.0 { "prefers" } else { "avoids" };
        all.push(Statement {
            key: format!("duration.{}", b.as_str()),
            text: format!("{verb} activities of {}", bucket_words(b)),
            weight,
        });
    }
    all.push(Statement {
        key: "session_length".into(),
        text: if c.session_length >= 0.0 {
            "keeps going past five minutes".into()
        } else {
            "prefers short sessions".into()
        },
        weight: c.session_length,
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
        shifted.extend(Group::ALL.iter().map(|g| (format!("X.{g}"), 3.0)));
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
        let t: Vec<(String, f64)> = Group::ALL
            .iter()
            .map(|g| (format!("XX.{g}"), -0.5))
            .collect();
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

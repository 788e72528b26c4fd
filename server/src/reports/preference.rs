//! The preference report: the patient's strongest likes and dislikes in plain words (SPEC §6).
//!
//! The statements are about the *behavioural contrasts* of θ that `orirl::contrasts` computes
//! (each a difference the patient's choices can actually reveal): group appeal, standing,
//! repetition, duration and session length. Each number is given the meaning the model's own
//! choice rule gives it: the patient picks option a with probability ∝ exp(α·value(a)), so two
//! otherwise equal options whose values differ by a contrast c are picked in the ratio
//! exp(α·|c|) : 1 ("about 3× as likely to pick standing when both are offered").
//!
//! A statement sits under Likes when its contrast is positive and under Dislikes when it is
//! negative, and its words say what the list says ("dislikes standing exercises", never
//! "prefers seated exercises" under Dislikes), so each reads true on its own.
use orirl::contrasts::Contrasts;
use orirl::features::{DurationBucket, Group, N_FEATURES, feature_index};
use serde::Serialize;

use super::certainty::{self, Certainty, StatementCertainty};
use super::group_words;

/// A duration bucket in words.
fn bucket_words(b: DurationBucket) -> &'static str {
    match b {
        DurationBucket::D0 => "under a minute",
        DurationBucket::D1 => "one to two minutes",
        DurationBucket::D2 => "two to three minutes",
        DurationBucket::D3 => "three minutes or more",
    }
}

/// A choice ratio below this (10 % more likely) is not worth a caregiver's attention.
const MIN_FACTOR: f64 = 1.1;

/// One statement with its weight (positive: likes).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Statement {
    /// Stable key, e.g. `group.back`, `standing`, `repetition`.
    pub key: String,
    /// Plain words that read true on their own, e.g. "likes back exercises", "dislikes
    /// standing exercises".
    pub text: String,
    /// What is compared, for a chart: "Back exercises", "Standing rather than seated or lying".
    pub label: String,
    /// The contrast's weight in reward units (positive: the label's side is liked).
    pub weight: f64,
    /// How many times as likely the favoured side is picked when both are offered, by the
    /// model's choice rule: exp(α·|weight|), at least 1.
    pub factor: f64,
    /// `factor` in words, e.g. "about 3× as likely to pick a standing exercise as a seated or
    /// lying one when both are offered".
    pub meaning: String,
    /// Its interval and how sure it is (`None` for model versions stored without uncertainty).
    pub certainty: Option<StatementCertainty>,
}

/// The report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PreferenceReport {
    /// Strongest positive statements, strongest first.
    pub likes: Vec<Statement>,
    /// Strongest negative statements, strongest first.
    pub dislikes: Vec<Statement>,
    /// Statements strong enough to name whose interval spans "no preference", strongest first
    /// (empty for model versions stored without uncertainty).
    pub not_sure_yet: Vec<Statement>,
    /// Every contrast, for charts (same order each time: groups, standing, repetition, durations, length).
    pub all: Vec<Statement>,
    /// The model's choice sharpness α the factors use.
    pub alpha: f64,
    /// How to read the statements.
    pub note: String,
}

/// A choice ratio in words: "about 1.4×", "about 3×", "more than 20×".
pub fn times(factor: f64) -> String {
    if factor >= 20.0 {
        "more than 20×".into()
    } else if factor >= 2.0 {
        format!("about {factor:.0}×")
    } else {
        format!("about {factor:.1}×")
    }
}

/// The words of one contrast: `(text, label, meaning)` for its sign, given "about N×".
fn words(key: Key, liked: bool, n: &str) -> (String, String, String) {
    match key {
        Key::Group(g) => {
            let w = group_words(g);
            let label = format!("{}{} exercises", w[..1].to_uppercase(), &w[1..]);
            if liked {
                (
                    format!("likes {w} exercises"),
                    label,
                    format!("{n} as likely to pick a {w} exercise as one of an average group"),
                )
            } else {
                (
                    format!("dislikes {w} exercises"),
                    label,
                    format!("{n} as likely to pick an exercise of an average group as a {w} one"),
                )
            }
        }
        Key::Standing => {
            let label = "Standing rather than seated or lying".to_string();
            if liked {
                (
                    "prefers standing exercises".into(),
                    label,
                    format!(
                        "{n} as likely to pick a standing exercise as a seated or lying one when both are offered"
                    ),
                )
            } else {
                (
                    "dislikes standing exercises".into(),
                    label,
                    format!(
                        "{n} as likely to pick a seated or lying exercise as a standing one when both are offered"
                    ),
                )
            }
        }
        Key::Repetition => {
            let label = "Repeating an exercise group".to_string();
            if liked {
                (
                    "likes repeating the same exercise".into(),
                    label,
                    format!("{n} as likely to do a group again as to start a new one"),
                )
            } else {
                (
                    "dislikes repeating an exercise; seeks variety".into(),
                    label,
                    format!("{n} as likely to start a new group as to do one again"),
                )
            }
        }
        Key::Duration(b) => {
            let d = bucket_words(b);
            let label = format!("Exercising for {d}");
            if liked {
                (
                    format!("likes exercising for {d} at a time"),
                    label,
                    format!(
                        "{n} as likely to keep an exercise going for {d} as for an average length"
                    ),
                )
            } else {
                (
                    format!("avoids exercising for {d} at a time"),
                    label,
                    format!(
                        "{n} as likely to keep an exercise going for an average length as for {d}"
                    ),
                )
            }
        }
        Key::SessionLength => {
            let label = "Carrying on past five minutes".to_string();
            if liked {
                (
                    "likes longer sessions".into(),
                    label,
                    format!(
                        "after five minutes, the odds of carrying on rather than stopping are {n} higher than before"
                    ),
                )
            } else {
                (
                    "dislikes long sessions".into(),
                    label,
                    format!(
                        "after five minutes, the odds of stopping rather than carrying on are {n} higher than before"
                    ),
                )
            }
        }
    }
}

#[derive(Clone, Copy)]
enum Key {
    Group(Group),
    Standing,
    Repetition,
    Duration(DurationBucket),
    SessionLength,
}

impl Key {
    fn as_string(self) -> String {
        match self {
            Key::Group(g) => format!("group.{g}"),
            Key::Standing => "standing".into(),
            Key::Repetition => "repetition".into(),
            Key::Duration(b) => format!("duration.{}", b.as_str()),
            Key::SessionLength => "session_length".into(),
        }
    }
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
    let mut report = preference_report(&theta, result.alpha, strongest);
    if let Some(u) = &result.uncertainty {
        certainty::apply(&mut report, u, strongest);
    }
    report
}

/// Build the report from θ given by feature name (unknown names are ignored, missing ones are
/// 0) and the model's choice sharpness α (the fitted α of the Boltzmann choice model).
pub fn preference_report(
    theta: &[(String, f64)],
    alpha: f64,
    strongest: usize,
) -> PreferenceReport {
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
    let alpha = if alpha.is_finite() {
        alpha.max(0.0)
    } else {
        0.0
    };
    let c = Contrasts::of(&th);
    let mut contrasts: Vec<(Key, f64)> = Group::ALL
        .iter()
        .map(|&g| (Key::Group(g), c.appeal(g)))
        .collect();
    contrasts.push((Key::Standing, c.standing));
    contrasts.push((Key::Repetition, c.repetition));
    contrasts.extend(
        DurationBucket::ALL
            .iter()
            .map(|&b| (Key::Duration(b), c.duration_of(b))),
    );
    contrasts.push((Key::SessionLength, c.session_length));
    let all: Vec<Statement> = contrasts
        .into_iter()
        .map(|(key, weight)| {
            // Capped so that an extreme weight stays a finite number in the JSON.
            let factor = (alpha * weight.abs()).min(50.0).exp();
            let (text, label, meaning) = words(key, weight >= 0.0, &times(factor));
            Statement {
                key: key.as_string(),
                text,
                label,
                weight,
                factor,
                meaning,
                certainty: None,
            }
        })
        .collect();
    let mut report = PreferenceReport {
        likes: Vec::new(),
        dislikes: Vec::new(),
        not_sure_yet: Vec::new(),
        all,
        alpha,
        note: "Each statement compares two exercises that differ only in that respect, as the model predicts the \
               patient's choice between them. Groups are compared with the average group and lengths with the \
               average length. The model learns this from the patient's own choices."
            .into(),
    };
    report.relist(strongest);
    report
}

impl PreferenceReport {
    /// Fills the likes, dislikes and "not sure yet" lists from `all` (at most `strongest` each,
    /// strongest first): a statement is named when its choice ratio is worth attention, and
    /// listed as a like or dislike unless its interval spans "no preference".
    pub(super) fn relist(&mut self, strongest: usize) {
        let unsure = |s: &Statement| {
            s.certainty
                .as_ref()
                .is_some_and(|c| c.certainty == Certainty::NotSureYet)
        };
        let list = |keep: &dyn Fn(&Statement) -> bool| {
            let mut s: Vec<Statement> = self
                .all
                .iter()
                .filter(|s| s.factor >= MIN_FACTOR && keep(s))
                .cloned()
                .collect();
            s.sort_by(|a, b| b.weight.abs().total_cmp(&a.weight.abs()));
            s.truncate(strongest);
            s
        };
        self.likes = list(&|s| s.weight > 0.0 && !unsure(s));
        self.dislikes = list(&|s| s.weight < 0.0 && !unsure(s));
        self.not_sure_yet = list(&unsure);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use orirl::catalogue::Catalogue;
    use orirl::features::{Counts, Variant};
    use orirl::planner::{Planner, PlannerOptions};

    fn theta(entries: &[(&str, f64)]) -> Vec<(String, f64)> {
        entries.iter().map(|(n, v)| (n.to_string(), *v)).collect()
    }

    /// The model's own choice rule, independently of the report's arithmetic: plan under θ,
    /// take Q* of two options at the start of a session (same group or variant, same length)
    /// and the ratio of their Boltzmann probabilities P ∝ exp(α·Q) when only those two are
    /// offered.
    fn choice_ratio(
        entries: &[(&str, f64)],
        alpha: f64,
        a: (Group, Variant),
        b: (Group, Variant),
    ) -> f64 {
        let mut w = [0.0; N_FEATURES];
        for (n, v) in entries {
            w[feature_index(n).unwrap()] = *v;
        }
        let mut planner = Planner::new(
            &Catalogue::prehab_rsi(),
            600.0,
            &w,
            PlannerOptions::default(),
        )
        .unwrap();
        let q = planner.q_table(&Counts::default());
        let (qa, qb) = (
            q.get(a.0, a.1, DurationBucket::D1),
            q.get(b.0, b.1, DurationBucket::D1),
        );
        let (ea, eb) = ((alpha * qa).exp(), (alpha * qb).exp());
        (ea / (ea + eb)) / (eb / (ea + eb))
    }

    fn find<'a>(r: &'a PreferenceReport, key: &str) -> &'a Statement {
        r.all.iter().find(|s| s.key == key).unwrap()
    }

    #[test]
    fn a_liked_group_and_standing_come_first() {
        let r = preference_report(
            &theta(&[
                ("act.group.back", 1.2),
                ("act.standing", 0.6),
                ("act.group.wrists", -0.9),
            ]),
            1.0,
            3,
        );
        assert_eq!(r.likes[0].key, "group.back");
        assert_eq!(r.likes[0].text, "likes back exercises");
        assert!(
            r.likes
                .iter()
                .any(|s| s.text == "prefers standing exercises"),
            "{:?}",
            r.likes
        );
        assert_eq!(r.dislikes[0].text, "dislikes wrist exercises");
    }

    #[test]
    fn the_factor_is_the_models_own_choice_ratio_between_standing_and_seated() {
        let (entries, alpha) = ([("act.standing", 0.55)], 2.0);
        let r = preference_report(&theta(&entries), alpha, 4);
        let want = choice_ratio(
            &entries,
            alpha,
            (Group::Back, Variant::Standing),
            (Group::Back, Variant::NonStanding),
        );
        assert!((want - 3.0).abs() < 0.05, "e^1.1 ≈ 3: {want}");
        let s = find(&r, "standing");
        assert!((s.factor - want).abs() < 1e-9, "{} vs {want}", s.factor);
        assert_eq!(r.likes[0].text, "prefers standing exercises");
        assert_eq!(
            r.likes[0].meaning,
            "about 3× as likely to pick a standing exercise as a seated or lying one when both are offered"
        );
    }

    #[test]
    fn a_groups_factor_against_another_is_the_models_choice_ratio() {
        let (entries, alpha) = ([("act.group.back", 1.0)], 1.5);
        let r = preference_report(&theta(&entries), alpha, 4);
        let want = choice_ratio(
            &entries,
            alpha,
            (Group::Back, Variant::Standing),
            (Group::Neck, Variant::Standing),
        );
        // Back is liked against the average group, neck disliked against it: together, back
        // against neck.
        let (back, neck) = (find(&r, "group.back"), find(&r, "group.neck"));
        assert!(back.weight > 0.0 && neck.weight < 0.0);
        assert!((back.factor * neck.factor - want).abs() < 1e-9);
        assert_eq!(neck.text, "dislikes neck exercises");
        assert!(
            back.meaning.starts_with(&times(back.factor)),
            "{}",
            back.meaning
        );
    }

    #[test]
    fn a_seated_preference_is_listed_as_a_dislike_of_standing_in_words_that_say_so() {
        let r = preference_report(
            &theta(&[
                ("act.standing", -2.73),
                ("T.8", -1.73),
                ("T.9", -1.73),
                ("act.group.hips", 2.0),
            ]),
            1.0,
            8,
        );
        let standing = r.dislikes.iter().find(|s| s.key == "standing").unwrap();
        assert_eq!(standing.text, "dislikes standing exercises");
        assert!(
            standing
                .meaning
                .contains("seated or lying exercise as a standing one")
        );
        let length = r
            .dislikes
            .iter()
            .find(|s| s.key == "session_length")
            .unwrap();
        assert_eq!(length.text, "dislikes long sessions");
        for s in &r.dislikes {
            assert!(
                s.text.starts_with("dislikes ") || s.text.starts_with("avoids "),
                "a dislike reads as one: {s:?}"
            );
            assert!(s.weight < 0.0);
        }
        for s in &r.likes {
            assert!(
                ["likes ", "prefers "].iter().any(|w| s.text.starts_with(w)),
                "a like reads as one: {s:?}"
            );
            assert!(s.weight > 0.0);
        }
        // The chart's labels name what is compared, not the list's sentences.
        for s in &r.all {
            assert_ne!(s.label, s.text);
        }
    }

    #[test]
    fn a_constant_added_to_every_group_changes_nothing() {
        let base = theta(&[("act.group.back", 1.0), ("act.group.neck", -0.5)]);
        let mut shifted = base.clone();
        shifted.extend(Group::ALL.iter().map(|g| (format!("X.{g}"), 3.0)));
        let a = preference_report(&base, 1.0, 3);
        let b = preference_report(&shifted, 1.0, 3);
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
        let r = preference_report(&t, 1.0, 3);
        assert_eq!(r.dislikes[0].key, "repetition");
        assert_eq!(
            r.dislikes[0].text,
            "dislikes repeating an exercise; seeks variety"
        );
        assert!((r.dislikes[0].weight + 1.0).abs() < 1e-12);
        assert!((r.dislikes[0].factor - 1f64.exp()).abs() < 1e-12);
    }

    #[test]
    fn weak_statements_are_left_out() {
        let r = preference_report(&theta(&[("act.standing", 0.01)]), 1.0, 3);
        assert!(r.likes.is_empty() && r.dislikes.is_empty());
        assert_eq!(r.all.len(), 8 + 1 + 1 + 4 + 1);
    }

    #[test]
    fn ratios_read_plainly() {
        assert_eq!(times(1.04), "about 1.0×");
        assert_eq!(times(2.96), "about 3×");
        assert_eq!(times(150.0), "more than 20×");
    }
}

//! How a goal's advice weighs in a ranking (SPEC §5, a goal's `steering`), written once for the
//! server (plans, `POST /robot/rank`, the staff plan page) and the agent (its offline re-ranking
//! after each activity), so both offer the same menu for the same model and state.
//!
//! [`Steering::AdvisedFirst`] (the default): the best option of each target group of today's
//! advice is among the first [`ADVISED_SLOTS`] of the ranking. The first slots hold those options
//! and, when there are fewer of them than slots, the options the model likes best among the rest;
//! all of them in the model's order, as is everything after. An option moved up says so in its
//! reasons ("advised today …, moved up from 7th"). With more target groups than slots, the best
//! option of every target group comes before any other option, in the model's order: the first
//! three are then the three the model likes best among them.
//!
//! [`Steering::Preference`]: the model's order alone.
use serde::{Deserialize, Serialize};

use crate::{CatalogueEntry, RankedOption};

/// How many of the first options the advice is guaranteed (the patient's short menu shows four,
/// so an advised option is always on it).
pub const ADVISED_SLOTS: usize = 3;

/// How a goal's advice weighs in the ranking the robot gets.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Steering {
    /// The best option of each target group among the first three; the rest by the model.
    #[default]
    AdvisedFirst,
    /// The model's order alone.
    Preference,
}

impl Steering {
    /// Every steering, in the order a form offers them.
    pub const ALL: [Steering; 2] = [Steering::AdvisedFirst, Steering::Preference];

    /// The wire and stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            Steering::AdvisedFirst => "advised_first",
            Steering::Preference => "preference",
        }
    }

    /// Parses the wire name; the error says which names there are.
    pub fn parse(s: &str) -> Result<Steering, String> {
        Steering::ALL
            .into_iter()
            .find(|v| v.as_str() == s)
            .ok_or_else(|| format!("unknown steering `{s}` (expected advised_first or preference)"))
    }

    /// What it means, in words for staff.
    pub fn describe(self) -> &'static str {
        match self {
            Steering::AdvisedFirst => {
                "Advised exercises first: the best exercise of each advised body part is among the first three offered"
            }
            Steering::Preference => "The patient's preference alone decides the order",
        }
    }
}

impl std::fmt::Display for Steering {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `ranking` (the model's order, best first) as `steering` orders it for a goal targeting
/// `target_groups`; `catalogue` gives each option's group (options it does not name belong to no
/// group and are never promoted). Scores are the model's and are left as they are.
pub fn steer(
    ranking: Vec<RankedOption>,
    catalogue: &[CatalogueEntry],
    target_groups: &[String],
    steering: Steering,
) -> Vec<RankedOption> {
    if steering == Steering::Preference {
        return ranking;
    }
    let group_of = |option: &str| {
        catalogue
            .iter()
            .find(|c| c.id == option)
            .map(|c| c.group.as_str())
    };
    // The first (best) option of each target group, by position in the model's order.
    let mut promoted = vec![false; ranking.len()];
    for g in target_groups {
        if let Some(i) = ranking
            .iter()
            .position(|r| group_of(&r.option) == Some(g.as_str()))
        {
            promoted[i] = true;
        }
    }
    let n_promoted = promoted.iter().filter(|p| **p).count();
    // The first slots: every promoted option and the best of the others to fill up.
    let slots = ADVISED_SLOTS.max(n_promoted);
    let mut fill = slots - n_promoted;
    let mut first = vec![false; ranking.len()];
    for i in 0..ranking.len() {
        if promoted[i] {
            first[i] = true;
        } else if fill > 0 {
            first[i] = true;
            fill -= 1;
        }
    }
    let (mut head, mut tail) = (Vec::new(), Vec::new());
    for (i, mut r) in ranking.into_iter().enumerate() {
        if !first[i] {
            tail.push(r);
            continue;
        }
        let at = head.len();
        if promoted[i] && at < i {
            mark_moved(&mut r, i + 1);
        }
        head.push(r);
    }
    head.extend(tail);
    head
}

/// Says on a promoted option that the advice moved it up, and from where (1-based).
fn mark_moved(r: &mut RankedOption, model_place: usize) {
    let moved = format!("moved up from {}", ordinal(model_place));
    match r
        .reasons
        .iter_mut()
        .find(|s| s.starts_with("advised today"))
    {
        Some(s) => *s = format!("{s}, {moved}"),
        None => r.reasons.insert(0, format!("advised today, {moved}")),
    }
}

/// A place in words: 1st, 2nd, 3rd, 4th, … 11th, 12th, 13th, 21st.
pub fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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

    fn catalogue() -> Vec<CatalogueEntry> {
        GROUPS
            .iter()
            .flat_map(|g| {
                ["standing", "non_standing"].map(|v| CatalogueEntry {
                    id: format!("{g}.{v}"),
                    group: g.to_string(),
                    variant: v.to_string(),
                    title: format!("{g} ({v})"),
                    instructions: String::new(),
                    media_url: None,
                })
            })
            .collect()
    }

    fn ranked(ids: &[&str]) -> Vec<RankedOption> {
        let n = ids.len() as f64;
        ids.iter()
            .enumerate()
            .map(|(i, id)| RankedOption {
                option: id.to_string(),
                score: n - i as f64,
                reasons: if id.starts_with("wrists.") {
                    vec![
                        "advised today (+0.3)".into(),
                        "dislikes wrists exercises (-1.2)".into(),
                    ]
                } else {
                    vec![]
                },
            })
            .collect()
    }

    fn ids(r: &[RankedOption]) -> Vec<&str> {
        r.iter().map(|r| r.option.as_str()).collect()
    }

    /// The case: a patient who avoids wrists, today's advice is wrist tension.
    fn wrist_case() -> Vec<RankedOption> {
        ranked(&[
            "back.standing",
            "neck.standing",
            "hips.standing",
            "back.non_standing",
            "neck.non_standing",
            "pecs.standing",
            "wrists.standing",
            "wrists.non_standing",
        ])
    }

    #[test]
    fn advised_first_brings_the_best_wrist_option_into_the_first_three() {
        let r = steer(
            wrist_case(),
            &catalogue(),
            &["wrists".into()],
            Steering::AdvisedFirst,
        );
        assert_eq!(
            ids(&r),
            [
                "back.standing",
                "neck.standing",
                "wrists.standing",
                "hips.standing",
                "back.non_standing",
                "neck.non_standing",
                "pecs.standing",
                "wrists.non_standing"
            ]
        );
        assert_eq!(
            r[2].reasons,
            [
                "advised today (+0.3), moved up from 7th",
                "dislikes wrists exercises (-1.2)"
            ]
        );
        assert_eq!(
            r[7].reasons[0], "advised today (+0.3)",
            "the second wrist option is not moved"
        );
    }

    #[test]
    fn preference_keeps_the_models_order() {
        let r = steer(
            wrist_case(),
            &catalogue(),
            &["wrists".into()],
            Steering::Preference,
        );
        assert_eq!(r, wrist_case());
    }

    #[test]
    fn an_advised_option_already_in_the_first_three_is_left_alone() {
        let model = ranked(&[
            "neck.standing",
            "back.standing",
            "hips.standing",
            "toes.standing",
        ]);
        let r = steer(
            model.clone(),
            &catalogue(),
            &["back".into()],
            Steering::AdvisedFirst,
        );
        assert_eq!(r, model);
    }

    #[test]
    fn steering_names_round_trip_and_unknown_ones_are_refused() {
        for s in Steering::ALL {
            assert_eq!(Steering::parse(s.as_str()), Ok(s));
            assert_eq!(
                serde_json::to_value(s).unwrap(),
                serde_json::json!(s.as_str())
            );
        }
        assert!(
            Steering::parse("advised")
                .unwrap_err()
                .contains("advised_first or preference")
        );
        assert_eq!(Steering::default(), Steering::AdvisedFirst);
    }

    #[test]
    fn ordinals_read_as_english() {
        let got: Vec<String> = [1, 2, 3, 4, 11, 12, 13, 21, 22, 112].map(ordinal).into();
        assert_eq!(
            got,
            [
                "1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "112th"
            ]
        );
    }

    /// A ranking of some of the catalogue's options in any order, and some target groups.
    fn case() -> impl Strategy<Value = (Vec<RankedOption>, Vec<String>)> {
        let cat = catalogue();
        (
            Just(cat.iter().map(|c| c.id.clone()).collect::<Vec<_>>()).prop_shuffle(),
            1usize..=16,
            proptest::sample::subsequence(GROUPS.to_vec(), 0..=8).prop_shuffle(),
        )
            .prop_map(|(all, n, groups)| {
                let chosen: Vec<&str> = all[..n].iter().map(String::as_str).collect();
                (
                    ranked(&chosen),
                    groups.into_iter().map(String::from).collect(),
                )
            })
    }

    proptest! {
        #[test]
        fn the_rule_holds_for_any_ranking((model, targets) in case()) {
            let cat = catalogue();
            let group = |o: &RankedOption| o.option.split('.').next().unwrap().to_string();
            let steered = steer(model.clone(), &cat, &targets, Steering::AdvisedFirst);
            // The same options, nothing lost or doubled.
            let mut a = ids(&model);
            let mut b = ids(&steered);
            a.sort();
            b.sort();
            prop_assert_eq!(a, b);
            // Each target group's best option (in the model's order).
            let best: Vec<&RankedOption> = targets
                .iter()
                .filter_map(|g| model.iter().find(|o| group(o) == *g))
                .collect();
            let place = |id: &str| steered.iter().position(|o| o.option == id).unwrap();
            let slots = ADVISED_SLOTS.max(best.len());
            for b in &best {
                prop_assert!(place(&b.option) < slots, "{} at {}", b.option, place(&b.option));
                if best.len() <= ADVISED_SLOTS {
                    prop_assert!(place(&b.option) < ADVISED_SLOTS);
                }
            }
            // Within the first slots and after them, the model's order (score, best first).
            let (head, tail) = steered.split_at(slots.min(steered.len()));
            for part in [head, tail] {
                prop_assert!(part.windows(2).all(|w| w[0].score > w[1].score), "{:?}", ids(part));
            }
            // With more target groups than slots, the best three of them come first.
            if best.len() > ADVISED_SLOTS {
                for o in &steered[..ADVISED_SLOTS] {
                    prop_assert!(best.iter().any(|b| b.option == o.option));
                }
            }
            // Only promoted options that moved carry the note; the rest keep their reasons.
            for (i, o) in steered.iter().enumerate() {
                let was = model.iter().position(|m| m.option == o.option).unwrap();
                let moved = o.reasons.iter().any(|r| r.contains("moved up from"));
                let is_best = best.iter().any(|b| b.option == o.option);
                prop_assert_eq!(moved, is_best && i < was, "{} {} -> {}", o.option, was, i);
            }
            // Preference changes nothing.
            prop_assert_eq!(steer(model.clone(), &cat, &targets, Steering::Preference), model);
        }
    }
}

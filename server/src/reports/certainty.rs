//! How sure the preference report's statements are: each statement's 90 % interval from the
//! model version's stored uncertainty (`orirl::uncertainty`), as numbers for therapists and in
//! words for caregivers. A statement whose interval spans "no preference" (0) is not listed as a
//! like or dislike: it goes under "not sure yet".
//!
//! The interval is given in the statement's own terms, as the report's factors are: how many
//! times as likely the favoured side is picked, exp(α·c) over the interval of the contrast c in
//! the statement's direction (below 1 means the other side may be the favoured one).
use orirl::uncertainty::{Interval, LEVEL, Uncertainty};
use serde::Serialize;

use super::preference::{PreferenceReport, Statement, times};

/// How sure a statement is, in the words caregivers read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Certainty {
    /// Even the 99 % interval leaves out "no preference".
    Sure,
    /// The 90 % interval leaves it out.
    FairlySure,
    /// The 90 % interval spans it.
    NotSureYet,
}

impl Certainty {
    /// `sure`, `fairly_sure`, `not_sure_yet` (as serialised; for CSS classes).
    pub fn as_str(self) -> &'static str {
        match self {
            Certainty::Sure => "sure",
            Certainty::FairlySure => "fairly_sure",
            Certainty::NotSureYet => "not_sure_yet",
        }
    }

    /// "sure", "fairly sure", "not sure yet".
    pub fn words(self) -> &'static str {
        match self {
            Certainty::Sure => "sure",
            Certainty::FairlySure => "fairly sure",
            Certainty::NotSureYet => "not sure yet",
        }
    }
}

/// The level of the stricter interval that makes a statement "sure".
const SURE_LEVEL: f64 = 0.99;

/// A statement's interval and certainty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatementCertainty {
    /// The interval's level (0.9).
    pub level: f64,
    /// The interval of the contrast (the statement's `weight`, reward units).
    pub low: f64,
    pub high: f64,
    /// The interval as choice ratios in the statement's direction (`factor`'s terms), lower
    /// end first.
    pub factor_low: f64,
    pub factor_high: f64,
    pub certainty: Certainty,
    /// "fairly sure".
    pub words: String,
    /// For therapists: "90 % interval: about 1.6× to 4×".
    pub interval_words: String,
}

/// A choice ratio of an interval's end: [`times`], and below 1 (the other side may be the
/// favoured one) down to "less than 0.1×".
fn ratio(factor: f64) -> String {
    if factor < 0.1 {
        "less than 0.1×".into()
    } else {
        times(factor)
    }
}

/// The certainty of one statement from its contrast's interval and the report's α.
pub fn statement_certainty(s: &Statement, iv: &Interval, alpha: f64) -> StatementCertainty {
    let (low, high) = iv.bounds(LEVEL);
    let (sure_low, sure_high) = iv.bounds(SURE_LEVEL);
    let dir = if s.weight >= 0.0 { 1.0 } else { -1.0 };
    // On the statement's side: the whole interval has the sign of its weight.
    let on_side = |lo: f64, hi: f64| dir * lo > 0.0 && dir * hi > 0.0;
    let certainty = if on_side(sure_low, sure_high) {
        Certainty::Sure
    } else if on_side(low, high) {
        Certainty::FairlySure
    } else {
        Certainty::NotSureYet
    };
    let (a, b) = {
        let (x, y) = (dir * low, dir * high);
        (x.min(y), x.max(y))
    };
    // Capped as the report's factors are, so that the JSON stays finite.
    let factor = |c: f64| (alpha * c).clamp(-50.0, 50.0).exp();
    let (factor_low, factor_high) = (factor(a), factor(b));
    // The model's own figure is shrunk towards "no preference" by its fit's ridge; the interval
    // is about the likelihood's mode (orirl/README.md), so the figure can sit below it.
    let held_back = if s.factor < factor_low {
        "; the model's own figure leans towards no preference"
    } else {
        ""
    };
    let interval_words = format!(
        "{:.0} % interval: {} to {}{held_back}",
        LEVEL * 100.0,
        ratio(factor_low),
        ratio(factor_high).trim_start_matches("about ")
    );
    StatementCertainty {
        level: LEVEL,
        low,
        high,
        factor_low,
        factor_high,
        certainty,
        words: certainty.words().to_string(),
        interval_words,
    }
}

/// "fairly sure" when the whole 90 % interval of a quantity reads in the same `words` as its
/// centre, "not sure yet" otherwise (motivation: "follows this advice strongly").
pub fn same_words<W: PartialEq>(iv: &Interval, words: impl Fn(f64) -> W) -> Certainty {
    let (lo, hi) = iv.bounds(LEVEL);
    let centre = words(iv.centre);
    if words(lo) == centre && words(hi) == centre {
        Certainty::FairlySure
    } else {
        Certainty::NotSureYet
    }
}

/// Gives every statement of `report` its certainty from `uncertainty` and re-lists them: likes
/// and dislikes only when sure or fairly sure, the rest (strong enough to name) under "not sure
/// yet"; at most `strongest` in each list.
pub fn apply(report: &mut PreferenceReport, uncertainty: &Uncertainty, strongest: usize) {
    for s in &mut report.all {
        s.certainty = uncertainty
            .get(&s.key)
            .map(|iv| statement_certainty(s, iv, report.alpha));
    }
    report.relist(strongest);
}

#[cfg(test)]
mod tests {
    use super::*;
    use orirl::uncertainty::Method;

    fn statement(weight: f64) -> Statement {
        Statement {
            key: "group.back".into(),
            text: "likes back exercises".into(),
            label: "Back exercises".into(),
            weight,
            factor: weight.abs().exp(),
            meaning: String::new(),
            certainty: None,
        }
    }

    fn interval(centre: f64, sd: f64) -> Interval {
        Interval {
            key: "group.back".into(),
            estimate: centre,
            centre,
            sd,
        }
    }

    #[test]
    fn an_interval_clear_of_zero_is_fairly_sure_and_one_spanning_it_is_not_sure_yet() {
        // 90 %: ±1.645 sd; 99 %: ±2.576 sd.
        let s = statement(1.0);
        let c = statement_certainty(&s, &interval(1.0, 0.5), 1.0);
        assert_eq!(c.certainty, Certainty::FairlySure);
        assert!((c.low - (1.0 - 1.644_853_6 * 0.5)).abs() < 1e-6);
        assert_eq!(c.words, "fairly sure");
        assert_eq!(
            statement_certainty(&s, &interval(1.0, 0.3), 1.0).certainty,
            Certainty::Sure
        );
        let unsure = statement_certainty(&s, &interval(1.0, 0.7), 1.0);
        assert_eq!(unsure.certainty, Certainty::NotSureYet);
        assert!(unsure.factor_low < 1.0 && unsure.factor_high > 1.0);
        // A dislike's interval is read on its own side: factors of the disliked direction.
        let d = statement_certainty(&statement(-2.0), &interval(-2.0, 0.5), 1.0);
        assert_eq!(d.certainty, Certainty::Sure);
        assert!(d.factor_low > 1.0 && d.factor_low < d.factor_high);
        assert!((d.factor_high - (2.0 + 1.644_853_6 * 0.5f64).exp()).abs() < 1e-4);
        assert!(
            d.interval_words
                .starts_with("90 % interval: about 3× to 17×"),
            "{}",
            d.interval_words
        );
    }

    #[test]
    fn an_interval_above_the_models_own_figure_says_so_and_tiny_ratios_read_plainly() {
        // Weight 0.5 (factor 1.6×), interval centred at 2 ± 0.3: 1.5 … 2.5, above the figure.
        let c = statement_certainty(&statement(0.5), &interval(2.0, 0.3), 1.0);
        assert!(
            c.interval_words
                .ends_with("the model's own figure leans towards no preference")
        );
        let wide = statement_certainty(&statement(0.5), &interval(0.5, 2.0), 1.0);
        assert!(
            wide.interval_words
                .starts_with("90 % interval: less than 0.1× to"),
            "{}",
            wide.interval_words
        );
        assert!(!wide.interval_words.contains("leans"));
    }

    #[test]
    fn a_statement_of_the_wrong_sign_against_its_interval_is_not_sure() {
        let c = statement_certainty(&statement(0.2), &interval(-1.0, 0.1), 1.0);
        assert_eq!(c.certainty, Certainty::NotSureYet);
    }

    #[test]
    fn a_motivation_reads_fairly_sure_only_when_its_interval_keeps_its_words() {
        let words = |k: f64| if k >= 1.5 { "strongly" } else { "follows" };
        assert_eq!(
            same_words(&interval(2.5, 0.3), words),
            Certainty::FairlySure
        );
        assert_eq!(
            same_words(&interval(1.7, 0.3), words),
            Certainty::NotSureYet
        );
    }

    #[test]
    fn unknown_keys_keep_no_certainty() {
        let u = Uncertainty {
            method: Method::Laplace,
            contrasts: vec![interval(1.0, 0.1)],
            k: vec![],
            choices: 10,
            prior_ridge: 0.005,
        };
        assert!(u.get("standing").is_none());
    }

    /// The report of a simulated patient's fitted model, its uncertainty attached as a job does.
    fn simulated_report(preset: &str, sessions: usize) -> PreferenceReport {
        use orirl::catalogue::Catalogue;
        use orirl::inference::{Observation, Settings, infer};
        use orirl::simulator::{SimulatedPatient, Traits};
        use orirl::task::Task;
        use orirl::trajectory::Trajectory;
        let cat = Catalogue::prehab_rsi();
        let tasks = Task::prehab_tasks(600.0);
        let mut p = SimulatedPatient::new(Traits::preset(preset).unwrap(), cat.clone(), 3).unwrap();
        let obs: Vec<Observation> = (0..sessions)
            .map(|i| {
                let t = &tasks[i % tasks.len()];
                Observation {
                    task: t.name.clone(),
                    trajectory: Trajectory::from_record(&p.run_session(t).record, &cat, 600.0)
                        .unwrap(),
                }
            })
            .collect();
        let settings = Settings::default();
        let mut r = infer(&settings, &cat, &tasks, &obs, &mut |_| {}).unwrap();
        orirl::informative::annotate(&settings, &cat, &tasks, &obs, &mut r, None, None).unwrap();
        super::super::preference::model_preference_report(&r, 4)
    }

    /// What a caregiver reads: the sentence with its certainty in words.
    fn read(s: &Statement) -> String {
        format!("{} — {}", s.text, s.certainty.as_ref().unwrap().words)
    }

    #[test]
    fn a_simulated_back_lover_reads_as_liking_back_exercises_and_nothing_listed_spans_no_preference()
     {
        let r = simulated_report("back_lover", 24);
        let likes: Vec<String> = r.likes.iter().map(read).collect();
        let dislikes: Vec<String> = r.dislikes.iter().map(read).collect();
        let unsure: Vec<String> = r.not_sure_yet.iter().map(read).collect();
        println!("likes {likes:?}\ndislikes {dislikes:?}\nnot sure yet {unsure:?}");
        assert!(
            likes
                .iter()
                .any(|l| l == "likes back exercises — sure"
                    || l == "likes back exercises — fairly sure"),
            "{likes:?}"
        );
        // Wrists are truly disliked: never listed as liked; a dislike, or not sure yet (the
        // patient seldom does them, so the model sees little of how much).
        assert!(
            dislikes
                .iter()
                .chain(&unsure)
                .any(|l| l.starts_with("dislikes wrist exercises — ")),
            "{dislikes:?} {unsure:?}"
        );
        assert!(!likes.iter().any(|l| l.contains("wrist")));
        for s in r.likes.iter().chain(&r.dislikes) {
            let c = s.certainty.as_ref().unwrap();
            assert!(c.low * c.high > 0.0 && c.low * s.weight > 0.0, "{s:?}");
            assert_ne!(c.certainty, Certainty::NotSureYet);
        }
        for s in &r.not_sure_yet {
            let c = s.certainty.as_ref().unwrap();
            assert!(
                c.low <= 0.0 && c.high >= 0.0 || c.low * s.weight <= 0.0,
                "{s:?}"
            );
            assert!(read(s).ends_with(" — not sure yet"));
        }
    }

    #[test]
    fn after_two_sessions_little_is_sure_yet() {
        let few = simulated_report("back_lover", 2);
        let many = simulated_report("back_lover", 24);
        let listed = |r: &PreferenceReport| r.likes.len() + r.dislikes.len();
        assert!(listed(&few) < listed(&many), "{few:#?}");
        // Widths in the report's own terms (how many times as likely), which α does not rescale.
        let wide = |r: &PreferenceReport| {
            r.all
                .iter()
                .map(|s| {
                    let c = s.certainty.as_ref().unwrap();
                    (c.factor_high / c.factor_low).ln()
                })
                .sum::<f64>()
        };
        println!(
            "sum of log choice-ratio interval widths: 2 sessions {:.1}, 24 sessions {:.1}",
            wide(&few),
            wide(&many)
        );
        assert!(wide(&few) > wide(&many));
    }
}

//! A person at a terminal: the thesis study's touch screen (Fig. 5.1) as text.
//!
//! The greeting and advice are shown, then a short menu: the first few options of the ranking
//! ([`DEFAULT_MENU_SIZE`], configurable) in plain words — the exercise's title, whether it is
//! done standing or seated, and "today's advice" on the exercises the therapist advised — and
//! "Something else…", which lists the rest the same way. No ids,
//! scores or model reasons: those are for staff pages, not for the patient. The person types a
//! number (or `0`/`q` to finish), does the exercise, and presses Enter when done. The streams
//! are injected so tests drive a session through them. End of input counts as "stop" at a menu
//! and as "done" during an activity, so a closed terminal ends the session cleanly instead of
//! hanging.
use std::io::{self, BufRead, Write};

use protocol::{CatalogueEntry, RankedOption};

use super::{Choice, Offer, Patient};
use crate::clock::Clock;

/// How many options the short menu shows before "Something else…".
pub const DEFAULT_MENU_SIZE: usize = 4;

/// A terminal patient over any input and output.
pub struct Terminal<R, W> {
    input: R,
    output: W,
    menu_size: usize,
}

/// An option's title as the patient reads it, saying whether it is done standing or seated
/// (added options may have titles that do not say).
pub fn plain_title(entry: &CatalogueEntry) -> String {
    let title = entry.title.trim();
    let lower = title.to_lowercase();
    if ["standing", "seated", "sitting", "lying"]
        .iter()
        .any(|w| lower.contains(w))
    {
        return title.to_string();
    }
    let posture = if entry.variant == "standing" {
        "standing"
    } else {
        "seated or lying"
    };
    format!("{title} ({posture})")
}

/// Seconds as a patient would say them.
fn minutes(secs: f64) -> String {
    let m = (secs / 60.0).round() as i64;
    match m {
        ..=0 => "less than a minute".into(),
        1 => "about a minute".into(),
        m => format!("about {m} minutes"),
    }
}

/// What one menu line picks.
#[derive(Clone, Copy)]
enum Item<'a> {
    Option(&'a CatalogueEntry),
    SomethingElse,
}

impl<R: BufRead, W: Write> Terminal<R, W> {
    /// A terminal reading `input` and writing `output`, with the default menu size.
    pub fn new(input: R, output: W) -> Self {
        Terminal {
            input,
            output,
            menu_size: DEFAULT_MENU_SIZE,
        }
    }

    /// Show `n` options (at least one) before "Something else…".
    pub fn with_menu_size(mut self, n: usize) -> Self {
        self.menu_size = n.max(1);
        self
    }

    /// One line of input, trimmed; `None` at end of input.
    fn line(&mut self) -> io::Result<Option<String>> {
        self.output.flush()?;
        let mut buf = String::new();
        if self.input.read_line(&mut buf)? == 0 {
            return Ok(None);
        }
        Ok(Some(buf.trim().to_string()))
    }

    /// Ask whether to start a session: `true` on Enter, `false` on `q` or end of input.
    pub fn ask_start(&mut self, goal_text: &str) -> io::Result<bool> {
        writeln!(self.output, "\n=== RobOTA ===  today: {goal_text}")?;
        write!(self.output, "Press Enter to start a session (q to quit): ")?;
        Ok(matches!(self.line()?, Some(l) if !l.eq_ignore_ascii_case("q")))
    }

    /// Show a line of status text.
    pub fn say(&mut self, text: &str) -> io::Result<()> {
        writeln!(self.output, "{text}")?;
        self.output.flush()
    }

    fn pause(&mut self) -> io::Result<()> {
        write!(self.output, "(press Enter) ")?;
        self.line().map(|_| ())
    }

    /// Shows `items` numbered from 1 and `zero` as 0; returns the item picked, `None` for 0 (or
    /// end of input). Exercises of the `advised` groups say they are today's advice. An option
    /// id typed instead of a number picks that option (for staff trying the robot out; it is
    /// not shown).
    fn pick<'a>(
        &mut self,
        items: &[Item<'a>],
        zero: &str,
        all: &[&'a CatalogueEntry],
        advised: &[String],
    ) -> io::Result<Option<Item<'a>>> {
        for (i, item) in items.iter().enumerate() {
            match item {
                Item::Option(c) => {
                    let note = if advised.contains(&c.group) {
                        " — today's advice"
                    } else {
                        ""
                    };
                    writeln!(self.output, "  {:>2}. {}{note}", i + 1, plain_title(c))?
                }
                Item::SomethingElse => writeln!(self.output, "  {:>2}. Something else…", i + 1)?,
            }
        }
        writeln!(self.output, "   0. {zero}")?;
        loop {
            write!(self.output, "Your choice: ")?;
            let Some(answer) = self.line()? else {
                return Ok(None);
            };
            if answer == "0" || answer.eq_ignore_ascii_case("q") {
                return Ok(None);
            }
            if let Ok(n) = answer.parse::<usize>()
                && (1..=items.len()).contains(&n)
            {
                return Ok(Some(items[n - 1]));
            }
            if let Some(c) = all.iter().find(|c| c.id == answer) {
                return Ok(Some(Item::Option(c)));
            }
            writeln!(
                self.output,
                "Please type a number from 0 to {}.",
                items.len()
            )?;
        }
    }
}

/// The ranked options that are in the catalogue, best first.
fn entries<'a>(
    ranking: &[RankedOption],
    catalogue: &'a [CatalogueEntry],
) -> Vec<&'a CatalogueEntry> {
    ranking
        .iter()
        .filter_map(|r| catalogue.iter().find(|c| c.id == r.option))
        .collect()
}

impl<R: BufRead, W: Write> Patient for Terminal<R, W> {
    fn greet(&mut self, text: &str) -> io::Result<()> {
        writeln!(self.output, "\nRobot: {text}")
    }

    fn advice(&mut self, text: &str) -> io::Result<()> {
        writeln!(self.output, "Advice: {text}")?;
        self.pause()
    }

    fn choose(&mut self, offer: &Offer<'_>) -> io::Result<Choice> {
        let all = entries(offer.ranking, offer.catalogue);
        let (first, rest) = all.split_at(all.len().min(self.menu_size));
        let done = if offer.elapsed_s > 0.0 {
            format!(
                " ({} done of {})",
                minutes(offer.elapsed_s),
                minutes(offer.goal.session_length_s).trim_start_matches("about ")
            )
        } else {
            String::new()
        };
        loop {
            writeln!(self.output, "\nChoose an exercise{done}:")?;
            let mut items: Vec<Item> = first.iter().copied().map(Item::Option).collect();
            if !rest.is_empty() {
                items.push(Item::SomethingElse);
            }
            let advised = &offer.goal.target_groups;
            match self.pick(&items, "I am done for today", &all, advised)? {
                None => return Ok(Choice::Stop),
                Some(Item::Option(c)) => return Ok(Choice::Activity(c.id.clone())),
                Some(Item::SomethingElse) => {
                    writeln!(self.output, "\nOther exercises:")?;
                    let items: Vec<Item> = rest.iter().copied().map(Item::Option).collect();
                    if let Some(Item::Option(c)) =
                        self.pick(&items, "Back to the first choices", &all, advised)?
                    {
                        return Ok(Choice::Activity(c.id.clone()));
                    }
                }
            }
        }
    }

    fn perform(&mut self, option: &CatalogueEntry, clock: &Clock) -> io::Result<f64> {
        writeln!(self.output, "\nNow: {}", plain_title(option))?;
        writeln!(self.output, "{}", option.instructions)?;
        if let Some(url) = &option.media_url {
            writeln!(self.output, "Video: {url}")?;
        }
        write!(self.output, "Press Enter when you have finished. ")?;
        let start = clock.elapsed_s();
        self.line()?;
        let secs = clock.elapsed_s() - start;
        writeln!(self.output, "Well done: that took {}.", minutes(secs))?;
        Ok(secs)
    }

    fn break_prompt(&mut self, text: &str) -> io::Result<()> {
        writeln!(self.output, "\nRobot: {text}")?;
        self.pause()
    }

    fn farewell(&mut self, text: &str) -> io::Result<()> {
        writeln!(self.output, "\nRobot: {text}")?;
        self.output.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan_cache::tests::plan;
    use protocol::SessionState;

    fn offer_with<'a>(p: &'a protocol::Plan, state: &'a SessionState) -> Offer<'a> {
        Offer {
            ranking: &p.ranking,
            catalogue: &p.catalogue,
            goal: p.goal.as_ref().unwrap(),
            state,
            elapsed_s: 0.0,
        }
    }

    fn menu(input: &str, size: usize) -> (Choice, String) {
        let p = plan(1);
        let state = SessionState::default();
        let mut out = Vec::new();
        let choice = Terminal::new(input.as_bytes(), &mut out)
            .with_menu_size(size)
            .choose(&offer_with(&p, &state))
            .unwrap();
        (choice, String::from_utf8(out).unwrap())
    }

    #[test]
    fn the_short_menu_shows_the_first_options_in_plain_words_and_a_number_picks_one() {
        let p = plan(1);
        let (choice, text) = menu("2\n", DEFAULT_MENU_SIZE);
        assert_eq!(choice, Choice::Activity(p.ranking[1].option.clone()));
        let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("  ")).collect();
        assert_eq!(
            lines,
            [
                "   1. neck (standing)",
                "   2. neck (non_standing)",
                "   3. pecs (standing)",
                "   4. pecs (non_standing)",
                "   5. Something else…",
                "   0. I am done for today",
            ]
        );
        for staff_only in ["[", "advised", "neck.standing", "score"] {
            assert!(!text.contains(staff_only), "{staff_only:?} in {text}");
        }
    }

    #[test]
    fn something_else_lists_the_rest_and_zero_goes_back() {
        let p = plan(1);
        // Something else, back, something else, the second of the rest.
        let (choice, text) = menu("5\n0\n5\n2\n", 4);
        assert_eq!(choice, Choice::Activity(p.ranking[5].option.clone()));
        assert_eq!(text.matches("Other exercises:").count(), 2, "{text}");
        assert_eq!(text.matches("Choose an exercise").count(), 2, "{text}");
        let rest = text.split("Other exercises:").nth(1).unwrap();
        let rest = rest.split("Choose an exercise").next().unwrap();
        assert!(rest.contains("   1. traps (standing)\n"), "{rest}");
        assert!(
            rest.contains("   5. back (standing) — today's advice\n"),
            "the advised exercises say so: {rest}"
        );
        assert!(rest.contains("   0. Back to the first choices"), "{rest}");
        assert!(!rest.contains("Something else"), "{rest}");
    }

    #[test]
    fn a_ranking_that_fits_the_menu_has_no_something_else() {
        let (_, text) = menu("", 16);
        assert!(!text.contains("Something else"), "{text}");
        assert!(text.contains("  16. "), "{text}");
    }

    #[test]
    fn nonsense_is_asked_again_and_end_of_input_stops() {
        let (choice, text) = menu("banana\n99\n", 4);
        assert_eq!(choice, Choice::Stop);
        assert_eq!(text.matches("Please type a number").count(), 2, "{text}");
    }

    #[test]
    fn an_option_id_can_be_typed_instead_of_a_number() {
        let (choice, _) = menu("toes.standing\n", 4);
        assert_eq!(choice, Choice::Activity("toes.standing".into()));
    }

    #[test]
    fn a_title_that_says_its_posture_is_kept_as_it_is() {
        let mut p = plan(1);
        let c = &mut p.catalogue[0];
        c.title = "Wrists stretch, seated or lying".into();
        assert_eq!(plain_title(c), "Wrists stretch, seated or lying");
        c.title = "Wall push".into();
        c.variant = "standing".into();
        assert_eq!(plain_title(c), "Wall push (standing)");
    }

    #[test]
    fn enter_finishes_the_activity_and_its_time_is_measured() {
        let p = plan(1);
        let mut out = Vec::new();
        let secs = Terminal::new(&b"\n"[..], &mut out)
            .perform(&p.catalogue[0], &Clock::new(1.0))
            .unwrap();
        assert!((0.0..5.0).contains(&secs), "{secs}");
        assert!(
            String::from_utf8(out)
                .unwrap()
                .contains("Stretch your neck.")
        );
    }
}

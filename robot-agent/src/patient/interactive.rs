//! A person at a terminal: the thesis study's touch screen (Fig. 5.1) as text.
//!
//! The greeting and advice are shown, then a numbered menu of the ranked options with their
//! reasons; the person types a number (or `0`/`q` to finish), does the exercise, and presses Enter
//! when done. The streams are injected so tests drive a session through them. End of input counts
//! as "stop" at a menu and as "done" during an activity, so a closed terminal ends the session
//! cleanly instead of hanging.
use std::io::{self, BufRead, Write};

use protocol::CatalogueEntry;

use super::{Choice, Offer, Patient};
use crate::clock::Clock;

/// How many options the menu shows (the rest are reachable by typing their id).
const MENU_SIZE: usize = 16;

/// A terminal patient over any input and output.
pub struct Terminal<R, W> {
    input: R,
    output: W,
}

impl<R: BufRead, W: Write> Terminal<R, W> {
    /// A terminal reading `input` and writing `output`.
    pub fn new(input: R, output: W) -> Self {
        Terminal { input, output }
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
        let shown = &offer.ranking[..offer.ranking.len().min(MENU_SIZE)];
        writeln!(
            self.output,
            "\nChoose an exercise ({:.0} of {:.0} s done):",
            offer.elapsed_s, offer.goal.session_length_s
        )?;
        for (i, r) in shown.iter().enumerate() {
            let title = offer
                .catalogue
                .iter()
                .find(|c| c.id == r.option)
                .map_or(r.option.as_str(), |c| c.title.as_str());
            let why = if r.reasons.is_empty() {
                String::new()
            } else {
                format!(" — {}", r.reasons.join("; "))
            };
            writeln!(self.output, "  {:>2}. {title} [{}]{why}", i + 1, r.option)?;
        }
        writeln!(self.output, "   0. I am done for today")?;
        loop {
            write!(self.output, "Your choice: ")?;
            let Some(answer) = self.line()? else {
                return Ok(Choice::Stop);
            };
            if answer == "0" || answer.eq_ignore_ascii_case("q") {
                return Ok(Choice::Stop);
            }
            if let Ok(n) = answer.parse::<usize>()
                && (1..=shown.len()).contains(&n)
            {
                return Ok(Choice::Activity(shown[n - 1].option.clone()));
            }
            if let Some(r) = offer.ranking.iter().find(|r| r.option == answer) {
                return Ok(Choice::Activity(r.option.clone()));
            }
            writeln!(
                self.output,
                "Please type a number from 0 to {}.",
                shown.len()
            )?;
        }
    }

    fn perform(&mut self, option: &CatalogueEntry, clock: &Clock) -> io::Result<f64> {
        writeln!(self.output, "\nNow: {}", option.title)?;
        writeln!(self.output, "{}", option.instructions)?;
        if let Some(url) = &option.media_url {
            writeln!(self.output, "Video: {url}")?;
        }
        write!(self.output, "Press Enter when you have finished. ")?;
        let start = clock.elapsed_s();
        self.line()?;
        let secs = clock.elapsed_s() - start;
        writeln!(self.output, "Well done: {secs:.0} s.")?;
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

    #[test]
    fn the_menu_is_numbered_with_reasons_and_a_number_picks_that_option() {
        let p = plan(1);
        let state = SessionState::default();
        let mut out = Vec::new();
        let choice = Terminal::new(&b"2\n"[..], &mut out)
            .choose(&offer_with(&p, &state))
            .unwrap();
        assert_eq!(choice, Choice::Activity(p.ranking[1].option.clone()));
        let text = String::from_utf8(out).unwrap();
        assert!(
            text.contains(" 1. neck (standing) [neck.standing] — advised today"),
            "{text}"
        );
        assert!(text.contains(" 0. I am done for today"), "{text}");
    }

    #[test]
    fn nonsense_is_asked_again_and_end_of_input_stops() {
        let p = plan(1);
        let state = SessionState::default();
        let mut out = Vec::new();
        let choice = Terminal::new(&b"banana\n99\n"[..], &mut out)
            .choose(&offer_with(&p, &state))
            .unwrap();
        assert_eq!(choice, Choice::Stop);
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text.matches("Please type a number").count(), 2, "{text}");
    }

    #[test]
    fn an_option_id_can_be_typed_instead_of_a_number() {
        let p = plan(1);
        let state = SessionState::default();
        let mut out = Vec::new();
        let choice = Terminal::new(&b"toes.standing\n"[..], &mut out)
            .choose(&offer_with(&p, &state))
            .unwrap();
        assert_eq!(choice, Choice::Activity("toes.standing".into()));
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

//! A synthetic patient from orirl's simulator, for demos, tests and load.
//!
//! The patient has hidden traits (a preset or a JSON file) and chooses Boltzmann-rationally among
//! the options the robot offers, through orirl's step API. It is seeded, so the same traits, seed
//! and plan give the same sessions. Its activities take their simulated seconds on the session
//! [`Clock`], so `--speed` shortens them in real time.
use std::io;
use std::path::Path;

use orirl::simulator::{self, SimulatedPatient, Traits};
use orirl::trajectory::SessionSoFar;
use protocol::CatalogueEntry;

use super::{Choice, Offer, Patient};
use crate::clock::Clock;
use crate::error::{AgentError, Result};
use crate::ranking::task_of;

/// Traits from a preset name or a JSON file (any path that exists, or that ends in `.json`).
pub fn load_traits(spec: &str) -> Result<Traits> {
    let traits = if spec.ends_with(".json") || Path::new(spec).is_file() {
        let text = std::fs::read_to_string(spec)
            .map_err(|e| AgentError::BadConfig(format!("cannot read traits file {spec}: {e}")))?;
        serde_json::from_str::<Traits>(&text)
            .map_err(|e| AgentError::BadConfig(format!("traits file {spec}: {e}")))?
    } else {
        Traits::preset(spec).map_err(|e| {
            AgentError::BadConfig(format!(
                "{e}; presets are {}, or give a JSON file",
                Traits::PRESETS.join(", ")
            ))
        })?
    };
    traits
        .validate()
        .map_err(|e| AgentError::BadConfig(format!("traits: {e}")))?;
    Ok(traits)
}

/// A simulated patient behind the [`Patient`] interface.
pub struct Simulated {
    traits: Traits,
    seed: u64,
    /// Built for the catalogue of the plan in use; rebuilt if a new plan brings another catalogue.
    inner: Option<(Vec<String>, SimulatedPatient)>,
    /// Seconds the patient decided to spend on the activity it just chose.
    planned_s: f64,
    rebuilds: u64,
}

impl Simulated {
    /// A patient with `traits`, seeded with `seed`.
    pub fn new(traits: Traits, seed: u64) -> Self {
        Simulated {
            traits,
            seed,
            inner: None,
            planned_s: 0.0,
            rebuilds: 0,
        }
    }

    fn patient(&mut self, catalogue: &[CatalogueEntry]) -> io::Result<&mut SimulatedPatient> {
        let ids: Vec<String> = catalogue.iter().map(|c| c.id.clone()).collect();
        if self.inner.as_ref().is_none_or(|(have, _)| *have != ids) {
            let cat = protocol::engine::catalogue(catalogue).map_err(io::Error::other)?;
            let seed = self.seed.wrapping_add(self.rebuilds);
            self.rebuilds += 1;
            let p =
                SimulatedPatient::new(self.traits.clone(), cat, seed).map_err(io::Error::other)?;
            self.inner = Some((ids, p));
        }
        Ok(&mut self.inner.as_mut().expect("built above").1)
    }
}

impl Patient for Simulated {
    fn greet(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }

    fn advice(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }

    fn choose(&mut self, offer: &Offer<'_>) -> io::Result<Choice> {
        let task = task_of(offer.goal);
        let offered: Vec<String> = offer.ranking.iter().map(|r| r.option.clone()).collect();
        let choice = self
            .patient(offer.catalogue)?
            .choose(&task, &SessionSoFar::from(offer.state), &offered)
            .map_err(io::Error::other)?;
        Ok(match choice {
            simulator::Choice::Activity { option, duration_s } => {
                self.planned_s = duration_s;
                Choice::Activity(option)
            }
            simulator::Choice::Stop => Choice::Stop,
        })
    }

    fn perform(&mut self, _: &CatalogueEntry, clock: &Clock) -> io::Result<f64> {
        clock.sleep(self.planned_s);
        Ok(std::mem::take(&mut self.planned_s))
    }

    fn break_prompt(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }

    fn farewell(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interpreter::run_session;
    use crate::journal::{Recorder, SessionHeader};
    use crate::plan_cache::tests::plan;
    use protocol::{ActivityRecord, SessionEvent, SessionLog};

    struct Nowhere;
    impl Recorder for Nowhere {
        fn activity(&mut self, _: &ActivityRecord) -> io::Result<()> {
            Ok(())
        }
        fn event(&mut self, _: &SessionEvent) -> io::Result<()> {
            Ok(())
        }
    }

    fn session(traits: &str, seed: u64) -> SessionLog {
        let p = plan(1);
        let g = p.goal.as_ref().unwrap();
        let h = SessionHeader {
            session_id: uuid::Uuid::nil(),
            goal_id: g.goal_id,
            goal_version: g.goal_version,
            plan_version: 1,
            started_at: time::OffsetDateTime::UNIX_EPOCH,
        };
        let mut s = Simulated::new(load_traits(traits).unwrap(), seed);
        run_session(&p, &h, &mut s, &Clock::new(1e6), &mut Nowhere).unwrap()
    }

    #[test]
    fn the_same_traits_and_seed_give_the_same_session() {
        let a = session("back_lover", 7);
        let b = session("back_lover", 7);
        let key = |l: &SessionLog| {
            l.activities
                .iter()
                .map(|a| (a.option.clone(), a.duration_s))
                .collect::<Vec<_>>()
        };
        assert_eq!(key(&a), key(&b));
        assert!(!a.activities.is_empty());
    }

    #[test]
    fn a_back_lover_does_back_exercises_most_when_pelvic_tilt_is_advised() {
        let mut back = 0;
        let mut total = 0;
        for seed in 0..5 {
            let l = session("back_lover", seed);
            back += l
                .activities
                .iter()
                .filter(|a| a.option.starts_with("back."))
                .count();
            total += l.activities.len();
        }
        assert!(back * 3 > total, "{back} of {total}");
    }

    #[test]
    fn unknown_presets_name_the_known_ones() {
        let e = load_traits("grumpy").unwrap_err();
        assert!(e.to_string().contains("back_lover"), "{e}");
        assert_eq!(e.exit(), crate::error::Exit::BadConfig);
    }

    #[test]
    fn traits_load_from_a_json_file_with_defaults_for_the_rest() {
        let tmp = tempfile::tempdir().unwrap();
        let f = tmp.path().join("t.json");
        std::fs::write(
            &f,
            r#"{"name": "mine", "liked_groups": ["toes"], "rationality": 5.0}"#,
        )
        .unwrap();
        let t = load_traits(f.to_str().unwrap()).unwrap();
        assert_eq!((t.name.as_str(), t.rationality), ("mine", 5.0));
        std::fs::write(&f, r#"{"colour": "blue"}"#).unwrap();
        assert!(load_traits(f.to_str().unwrap()).is_err());
    }
}

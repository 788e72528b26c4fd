//! A synthetic patient from orirl's simulator, for demos, tests and load.
use std::io;

use protocol::CatalogueEntry;

use super::{Choice, Offer, Patient};
use crate::clock::Clock;
use crate::error::{AgentError, Result};

/// Simulated patient traits.
#[derive(Debug, Clone)]
pub struct Traits;

impl Traits {
    /// A preset name or a JSON file.
    pub fn load(_spec: &str) -> Result<Traits> {
        Err(AgentError::BadConfig("simulator not yet available".into()))
    }
}

/// A simulated patient.
#[derive(Debug)]
pub struct Simulated {
    _traits: Traits,
    _seed: u64,
    next_duration: f64,
}

impl Simulated {
    /// A patient with `traits`, seeded.
    pub fn new(traits: Traits, seed: u64) -> Self {
        Simulated {
            _traits: traits,
            _seed: seed,
            next_duration: 0.0,
        }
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
        self.next_duration = 90.0;
        Ok(Choice::Activity(offer.ranking[0].option.clone()))
    }
    fn perform(&mut self, _: &CatalogueEntry, clock: &Clock) -> io::Result<f64> {
        clock.sleep(self.next_duration);
        Ok(self.next_duration)
    }
    fn break_prompt(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }
    fn farewell(&mut self, _: &str) -> io::Result<()> {
        Ok(())
    }
}

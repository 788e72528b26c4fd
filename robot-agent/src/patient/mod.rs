//! Who the robot runs a session with: a person at a terminal or a simulated patient.
//!
//! The graph interpreter talks to a [`Patient`] only; the two implementations are
//! [`interactive::Terminal`] (the thesis study's touch screen, on a terminal) and
//! [`simulated::Simulated`] (orirl's synthetic patient).
use std::io;

use protocol::{CatalogueEntry, PlanGoal, RankedOption, SessionState};

use crate::clock::Clock;

pub mod interactive;
pub mod simulated;

/// What the patient picked from the menu.
#[derive(Debug, Clone, PartialEq)]
pub enum Choice {
    /// Do this option next.
    Activity(String),
    /// End the session.
    Stop,
}

/// What the robot offers at a choice.
#[derive(Debug, Clone, Copy)]
pub struct Offer<'a> {
    /// Ranked options, best first.
    pub ranking: &'a [RankedOption],
    /// The catalogue the options come from.
    pub catalogue: &'a [CatalogueEntry],
    /// The goal the session runs under.
    pub goal: &'a PlanGoal,
    /// The session so far.
    pub state: &'a SessionState,
    /// Elapsed activity seconds.
    pub elapsed_s: f64,
}

/// The other side of the session.
pub trait Patient {
    /// The robot greets.
    fn greet(&mut self, text: &str) -> io::Result<()>;
    /// The robot presents today's advice.
    fn advice(&mut self, text: &str) -> io::Result<()>;
    /// The robot offers the ranked options; the patient picks one or stops.
    fn choose(&mut self, offer: &Offer<'_>) -> io::Result<Choice>;
    /// The patient performs `option`; returns its measured length in session seconds.
    fn perform(&mut self, option: &CatalogueEntry, clock: &Clock) -> io::Result<f64>;
    /// The robot prompts a break.
    fn break_prompt(&mut self, text: &str) -> io::Result<()>;
    /// The robot says goodbye.
    fn farewell(&mut self, text: &str) -> io::Result<()>;
}

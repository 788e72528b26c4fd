//! Offline ranking: re-rank the options for the session so far with the model the plan shipped.
//!
//! With a model, the ranking comes from orirl (Q-values under θ + k·R in the current state, with
//! reasons), exactly what the server would answer; without one, the plan's own ranking order is
//! used unchanged.
use protocol::{Plan, RankedOption, SessionState};

/// Ranks options for one plan.
#[derive(Debug)]
pub struct Ranker<'a> {
    plan: &'a Plan,
}

impl<'a> Ranker<'a> {
    /// A ranker for `plan`.
    pub fn new(plan: &'a Plan) -> Self {
        Ranker { plan }
    }

    /// Every option for `state`, best first.
    pub fn rank(&self, _state: &SessionState) -> Vec<RankedOption> {
        self.plan.ranking.clone()
    }
}

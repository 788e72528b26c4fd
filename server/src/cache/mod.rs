//! The hot path's memory (issue 14): robots poll their plan every few seconds, so a poll that
//! changes nothing should touch neither the database nor the plan compiler. [`plans`] keeps
//! each patient's served plan, [`robots`] each robot token's record, and [`generation`] holds
//! the change counters that every write to their inputs moves (through its commit helpers), so
//! an entry is served only while it equals what a fresh read would give.
pub mod generation;
pub mod plans;
pub mod robots;

/// The caches of one server.
pub struct Caches {
    pub plans: plans::PlanCache,
    pub robots: robots::RobotCache,
}

impl Caches {
    /// `enabled: false` computes every plan and reads every token from the database (the
    /// tests compare the two); `plans` caps the patients whose plan is kept; `counters` says
    /// whether other processes write the database too (see [`generation`]).
    pub fn new(enabled: bool, plans: usize, counters: generation::Counters) -> Self {
        let changes = std::sync::Arc::new(generation::ChangeFeed::new(counters));
        Caches {
            plans: plans::PlanCache::new(enabled, plans, changes.clone()),
            robots: robots::RobotCache::new(enabled, changes),
        }
    }
}

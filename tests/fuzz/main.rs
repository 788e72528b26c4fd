//! Property-based fuzzing of the validators that face untrusted input: the session-log parser and
//! validator (`ApiJson<SessionLog>` then `server::api::robot::validate_log`; and every log it
//! accepts goes through the engine: `accepted_logs`), the goal-settings
//! validator (`GoalSettings::parse`) and the execution-graph validator
//! (`protocol::ExecutionGraph::validate`). The property everywhere: no panic, and every rejection
//! is a clean error (a 4xx naming a field, or a `GraphError` that says what is wrong).
//!
//! CI runs a few thousand cases per target; the full run is
//! `PROPTEST_CASES=200000 cargo test --release -p robota-e2e --test fuzz -- --nocapture`
//! (or `scripts/fuzz.sh`). Each target prints how many inputs it tried.
mod accepted_logs;
mod catalogue;
mod goal;
mod graph;
mod session_log;
mod timezone;

use proptest::test_runner::{Config, TestRunner};

/// Cases per target: `PROPTEST_CASES`, else 3,000 (the CI run).
pub fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3_000)
}

/// A runner for `cases()` cases that never persists failures to disk (the tree is shared).
pub fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

/// Prints the figure the issue asks for.
pub fn report(target: &str, tried: u64, rejected: u64) {
    eprintln!("fuzz {target}: {tried} inputs tried, {rejected} rejected cleanly, 0 panics");
}

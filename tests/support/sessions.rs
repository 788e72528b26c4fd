//! Simulated sessions for tests that need a patient's history: orirl's synthetic patient run
//! under the fixture goal's task, as session logs a robot would upload.
use orirl::catalogue::Catalogue;
use orirl::features::Group;
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::Task;
use serde_json::Value;
use time::OffsetDateTime;

/// `n` sessions of a simulated patient with `preset` traits under the fixture goal
/// (`pelvic_tilt`, targets back, 600 s), twice a day over the last days.
pub fn simulated_logs(preset: &str, goal_id: &str, n: usize, seed: u64) -> Vec<Value> {
    let traits = Traits::preset(preset).expect("preset");
    let mut patient =
        SimulatedPatient::new(traits, Catalogue::prehab_rsi(), seed).expect("patient");
    let task = Task::new("pelvic_tilt", vec![Group::Back], 600.0);
    let goal = goal_id.parse().expect("goal uuid");
    let start = OffsetDateTime::now_utc() - time::Duration::days(n as i64 / 2 + 1);
    (0..n)
        .map(|i| {
            let at = start + time::Duration::hours(12 * i as i64);
            serde_json::to_value(protocol::engine::session_log(
                &patient.run_session(&task),
                goal,
                1,
                0,
                at,
            ))
            .expect("json")
        })
        .collect()
}

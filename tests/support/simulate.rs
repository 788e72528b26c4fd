//! Session logs of orirl's simulated patients, as a robot would upload them, so that tests get
//! a learned model by the product's own path (upload, inference job, current model).
use std::time::Duration;

use orirl::catalogue::Catalogue;
use orirl::features::Group;
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::Task;
use serde_json::Value;
use sqlx::AnyPool;
use time::OffsetDateTime;

/// `n` 600 s sessions of a simulated patient with `preset` traits under goal `goal_id` (version
/// 1) of `advice_set` targeting `groups`, twice a day over the last days.
pub fn simulated_logs(
    preset: &str,
    goal_id: &str,
    advice_set: &str,
    groups: &[&str],
    n: usize,
    seed: u64,
) -> Vec<Value> {
    let traits = Traits::preset(preset).expect("preset");
    changing_logs(&traits, &traits, n, goal_id, advice_set, groups, n, seed)
}

/// As [`simulated_logs`], by a patient with traits `before` for the first `change` sessions and
/// `after` from then on (drift tests).
#[allow(clippy::too_many_arguments)]
pub fn changing_logs(
    before: &Traits,
    after: &Traits,
    change: usize,
    goal_id: &str,
    advice_set: &str,
    groups: &[&str],
    n: usize,
    seed: u64,
) -> Vec<Value> {
    let mut patient =
        SimulatedPatient::new(before.clone(), Catalogue::prehab_rsi(), seed).expect("patient");
    let mut changed = SimulatedPatient::new(after.clone(), Catalogue::prehab_rsi(), seed ^ 0x5eed)
        .expect("patient");
    let groups = groups
        .iter()
        .map(|g| Group::parse(g).expect("group"))
        .collect();
    let task = Task::new(advice_set, groups, 600.0);
    let goal = goal_id.parse().expect("goal uuid");
    let start = OffsetDateTime::now_utc() - time::Duration::days(n as i64 / 2 + 1);
    (0..n)
        .map(|i| {
            let at = start + time::Duration::hours(12 * i as i64);
            let p = if i < change {
                &mut patient
            } else {
                &mut changed
            };
            serde_json::to_value(protocol::engine::session_log(
                &p.run_session(&task),
                goal,
                1,
                0,
                at,
            ))
            .expect("json")
        })
        .collect()
}

/// [`simulated_logs`] under the test fixture's goal (`pelvic_tilt`, targets back).
pub fn fixture_logs(preset: &str, goal_id: &str, n: usize, seed: u64) -> Vec<Value> {
    simulated_logs(preset, goal_id, "pelvic_tilt", &["back"], n, seed)
}

/// Waits until the patient has no queued or running inference job (at most 120 s); returns the
/// jobs' (id, state, error), oldest first.
pub async fn wait_for_jobs(
    pool: &AnyPool,
    patient_id: &str,
) -> Vec<(String, String, Option<String>)> {
    for _ in 0..1200 {
        let open: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM inference_jobs WHERE patient_id = $1 AND state IN ('queued', 'running')",
        )
        .bind(patient_id)
        .fetch_one(pool)
        .await
        .unwrap();
        if open == 0 {
            return sqlx::query_as(
                "SELECT id, state, error FROM inference_jobs WHERE patient_id = $1 ORDER BY created_at",
            )
            .bind(patient_id)
            .fetch_all(pool)
            .await
            .unwrap();
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("inference jobs did not finish within 120 s");
}

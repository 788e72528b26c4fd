//! Eight days of simulated history for `--demo`: twice-daily sessions per demo patient (the study's
//! protocol, thesis §5.2) from `orirl`'s simulated patients, each patient with different hidden
//! traits, then one inference job per patient, so a newcomer sees real models and reports at once.
use anyhow::Context;
use orirl::catalogue::Catalogue;
use orirl::features::Group;
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::Task;
use sqlx::AnyPool;
use time::{Duration, OffsetDateTime, Time};

use crate::db;
use crate::demo::DemoCredentials;
use crate::domain::{GoalId, JobReason, PatientId, RobotId};
use crate::inference::JobQueue;

/// Days of history and sessions per day. Eight, not seven: seven days before a Monday are one
/// calendar week, and the report's weekly trends need two (a newcomer on a Monday saw "not
/// enough weeks yet" on every card).
pub const DAYS: i64 = 8;
const PER_DAY: [u8; 2] = [9, 17];
/// Hidden traits per demo patient, in the order the demo seeds them.
const PRESETS: [&str; 4] = ["back_lover", "neck_fan", "short_sessions", "wrist_avoider"];

/// Store the simulated history and queue inference; returns the sessions stored.
pub async fn simulate_history(
    pool: &AnyPool,
    creds: &DemoCredentials,
    jobs: &JobQueue,
) -> anyhow::Result<usize> {
    let catalogue = Catalogue::prehab_rsi();
    let today = OffsetDateTime::now_utc().replace_time(Time::MIDNIGHT);
    let mut stored = 0;
    let mut tx = db::begin_write(pool).await?;
    for (i, (patient, robot)) in creds.patients.iter().zip(&creds.robots).enumerate() {
        let goal_id: GoalId = patient
            .goal_ids
            .first()
            .context("demo patient without a goal")?
            .parse()?;
        let patient_id: PatientId = patient.patient_id.parse()?;
        let robot_id: RobotId = robot.robot_id.parse()?;
        let goal = db::goals::get(&mut tx, goal_id)
            .await?
            .context("demo goal")?;
        let set = db::advice_sets::get(&mut tx, &goal.advice_set)
            .await?
            .context("advice set")?;
        let groups = set
            .target_groups
            .iter()
            .map(|g| Group::parse(g))
            .collect::<Result<Vec<_>, _>>()?;
        let task = Task::new(&goal.advice_set, groups, goal.current.session_length_s);
        let traits = Traits::preset(PRESETS[i % PRESETS.len()])?;
        let mut sim = SimulatedPatient::new(traits, catalogue.clone(), 1000 + i as u64)?;
        for day in (1..=DAYS).rev() {
            for hour in PER_DAY {
                let at = today - Duration::days(day) + Duration::hours(hour.into());
                let log = protocol::engine::session_log(
                    &sim.run_session(&task),
                    goal_id.0,
                    goal.current_version,
                    0,
                    at,
                );
                if db::sessions::insert(&mut tx, patient_id, robot_id, &goal.advice_set, &log)
                    .await?
                {
                    stored += 1;
                }
            }
        }
        db::jobs::enqueue(&mut tx, patient_id, JobReason::Demo, None).await?;
    }
    tx.commit().await?;
    jobs.wake();
    Ok(stored)
}

#[cfg(test)]
mod tests {
    use super::DAYS;

    #[test]
    fn the_history_reaches_into_two_calendar_weeks_whatever_the_weekday() {
        let monday = time::macros::date!(2026 - 12 - 21);
        for offset in 0..7 {
            let today = monday + time::Duration::days(offset);
            let weeks: std::collections::BTreeSet<_> = (1..=DAYS)
                .map(|d| {
                    let day = today - time::Duration::days(d);
                    day - time::Duration::days(i64::from(day.weekday().number_days_from_monday()))
                })
                .collect();
            assert!(weeks.len() >= 2, "{today}: {weeks:?}");
        }
    }
}

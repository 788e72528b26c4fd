//! Every log the server accepts, the engine can learn from (issue 13, finding 2). Logs shaped
//! like robots' (and like careless or hostile ones: activity counts around the limit, zero and
//! four-hour durations, a catalogue with an added option) go through the upload validation
//! (`validate_log`, `check_clock`); each one accepted must become a trajectory under any goal's
//! session length, and a few batches of them must fit a model.
use std::cell::Cell;
use std::collections::HashSet;

use orirl::catalogue::Catalogue;
use orirl::inference::{Observation, Settings, infer};
use orirl::task::{MAX_SESSION_S, MIN_SESSION_S, Task};
use orirl::trajectory::{MAX_ACTIVITIES, MAX_ACTIVITY_S};
use proptest::prelude::*;
use protocol::{ActivityRecord, CatalogueEntry, EndReason, SessionLog};
use server::api::robot::validate_log;
use server::service::sessions::check_clock;
use time::{Duration, OffsetDateTime};

/// The server's clock in these runs.
const NOW: i64 = 1_780_000_000;

/// The built-in catalogue plus a second back stretch, as an admin would add it.
fn catalogue_entries() -> Vec<CatalogueEntry> {
    let mut entries = protocol::engine::catalogue_entries(&Catalogue::prehab_rsi());
    entries.push(CatalogueEntry {
        id: "back.standing.wall".into(),
        group: "back".into(),
        variant: "standing".into(),
        title: "Wall slide".into(),
        instructions: "Slide down the wall.".into(),
        media_url: None,
    });
    entries
}

fn duration() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 0.0f64..300.0,
        1 => Just(0.0),
        1 => (MAX_ACTIVITY_S - 5.0)..(MAX_ACTIVITY_S + 5.0),
        1 => 0.0f64..20_000.0,
    ]
}

fn activity_count() -> impl Strategy<Value = usize> {
    prop_oneof![
        4 => 0usize..12,
        2 => (MAX_ACTIVITIES - 3)..=(MAX_ACTIVITIES + 3),
        1 => 0usize..=MAX_ACTIVITIES,
    ]
}

fn end_reason() -> impl Strategy<Value = EndReason> {
    prop_oneof![
        Just(EndReason::TimeBudget),
        Just(EndReason::PatientStopped),
        Just(EndReason::Aborted)
    ]
}

/// A log of consecutive activities starting up to ~12 days before the server's clock.
fn log() -> impl Strategy<Value = SessionLog> {
    let ids: Vec<String> = catalogue_entries().into_iter().map(|e| e.id).collect();
    (
        any::<u128>(),
        0i64..1_000_000,
        end_reason(),
        activity_count().prop_flat_map(move |n| {
            proptest::collection::vec(
                (proptest::sample::select(ids.clone()), duration(), 0i64..30),
                n,
            )
        }),
    )
        .prop_map(|(sid, ago, end_reason, acts)| {
            let started_at = OffsetDateTime::from_unix_timestamp(NOW - ago).unwrap();
            let mut clock = started_at;
            let activities = acts
                .into_iter()
                .map(|(option, duration_s, gap)| {
                    clock += Duration::seconds(gap);
                    let a = ActivityRecord {
                        option,
                        started_at: clock,
                        duration_s,
                    };
                    clock += Duration::seconds_f64(duration_s);
                    a
                })
                .collect();
            SessionLog {
                session_id: uuid::Uuid::from_u128(sid),
                goal_id: uuid::Uuid::nil(),
                goal_version: 1,
                plan_version: 0,
                started_at,
                ended_at: clock + Duration::seconds(5),
                end_reason,
                activities,
                events: vec![],
            }
        })
}

fn session_length() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(MIN_SESSION_S),
        Just(600.0),
        Just(MAX_SESSION_S),
        MIN_SESSION_S..=MAX_SESSION_S,
    ]
}

fn accepted(log: &SessionLog, options: &HashSet<String>) -> bool {
    let now = OffsetDateTime::from_unix_timestamp(NOW).unwrap();
    validate_log(log, options, "prehab-rsi").is_ok() && check_clock(log, now).is_ok()
}

#[test]
fn every_accepted_log_becomes_a_trajectory() {
    let entries = catalogue_entries();
    let catalogue = protocol::engine::catalogue(&entries).unwrap();
    let options: HashSet<String> = entries.into_iter().map(|e| e.id).collect();
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    super::runner()
        .run(&(log(), session_length()), |(log, length)| {
            tried.set(tried.get() + 1);
            if !accepted(&log, &options) {
                rejected.set(rejected.get() + 1);
                return Ok(());
            }
            let t = protocol::engine::trajectory(&log, &catalogue, length);
            prop_assert!(t.is_ok(), "accepted but not learnable: {:?}", t.err());
            let t = t.unwrap();
            prop_assert_eq!(t.steps.len(), log.activities.len());
            prop_assert!(t.choices().len() <= log.activities.len() + 1);
            Ok(())
        })
        .unwrap();
    super::report("accepted logs → trajectories", tried.get(), rejected.get());
}

#[test]
fn the_engine_learns_from_batches_of_accepted_logs() {
    let entries = catalogue_entries();
    let catalogue = protocol::engine::catalogue(&entries).unwrap();
    let options: HashSet<String> = entries.into_iter().map(|e| e.id).collect();
    let settings = Settings::builder()
        .max_iterations(2)
        .likelihood_iterations(1)
        .build()
        .unwrap();
    // Inference costs seconds, not microseconds: a few dozen batches, whatever PROPTEST_CASES.
    let mut runner = proptest::test_runner::TestRunner::new(proptest::test_runner::Config {
        cases: (super::cases() / 100).clamp(8, 64),
        failure_persistence: None,
        ..Default::default()
    });
    let tried = Cell::new(0u64);
    let batch = (proptest::collection::vec(log(), 1..4), session_length());
    runner
        .run(&batch, |(logs, length)| {
            let observations: Vec<Observation> = logs
                .iter()
                .filter(|l| accepted(l, &options))
                .map(|l| Observation {
                    task: "pelvic_tilt".into(),
                    trajectory: protocol::engine::trajectory(l, &catalogue, length).unwrap(),
                })
                .collect();
            if observations.is_empty() {
                return Ok(());
            }
            tried.set(tried.get() + 1);
            let tasks = [Task::new(
                "pelvic_tilt",
                vec![orirl::features::Group::Back],
                length,
            )];
            let fit = infer(&settings, &catalogue, &tasks, &observations, &mut |_| {});
            prop_assert!(fit.is_ok(), "accepted but not learnable: {:?}", fit.err());
            prop_assert!(fit.unwrap().theta.iter().all(|x| x.is_finite()));
            Ok(())
        })
        .unwrap();
    super::report("accepted logs → inference", tried.get(), 0);
}

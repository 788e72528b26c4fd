//! Adapters between the wire and the `orirl` engine (feature `engine`), written once for the
//! server and the agent: session logs and states become the engine's records, catalogue entries
//! its options, its rankings ranked options, and a simulated session a session log.
//!
//! The engine knows nothing of the wire; its records carry only what the MDP reads (option ids,
//! measured seconds, how a session ended). Ids, times and robot events are wire matters and are
//! made here.
use orirl::catalogue::{Catalogue, OptionSpec};
use orirl::features::{Group, Variant};
use orirl::ranking::Ranked;
use orirl::simulator::SimulatedSession;
use orirl::trajectory::{Activity, End, SessionRecord, SessionSoFar, Trajectory};
use time::{Duration, OffsetDateTime};
use uuid::Uuid;

use crate::{
    ActivityRecord, CatalogueEntry, EndReason, EventKind, RankedOption, SessionEvent, SessionLog,
    SessionState, StateActivity,
};

impl From<EndReason> for End {
    fn from(r: EndReason) -> End {
        match r {
            EndReason::PatientStopped => End::Stopped,
            EndReason::TimeBudget => End::TimeBudget,
            EndReason::Aborted => End::Aborted,
        }
    }
}

impl From<End> for EndReason {
    fn from(e: End) -> EndReason {
        match e {
            End::Stopped => EndReason::PatientStopped,
            End::TimeBudget => EndReason::TimeBudget,
            End::Aborted => EndReason::Aborted,
        }
    }
}

impl From<&ActivityRecord> for Activity {
    fn from(a: &ActivityRecord) -> Activity {
        Activity::new(a.option.clone(), a.duration_s)
    }
}

impl From<&StateActivity> for Activity {
    fn from(a: &StateActivity) -> Activity {
        Activity::new(a.option.clone(), a.duration_s)
    }
}

impl From<&SessionLog> for SessionRecord {
    /// The activities (option, measured seconds) and the end of a log; ids, times and events are
    /// not the engine's business.
    fn from(log: &SessionLog) -> SessionRecord {
        SessionRecord {
            activities: log.activities.iter().map(Activity::from).collect(),
            end: log.end_reason.into(),
        }
    }
}

impl From<&SessionState> for SessionSoFar {
    fn from(state: &SessionState) -> SessionSoFar {
        SessionSoFar {
            activities: state.activities.iter().map(Activity::from).collect(),
        }
    }
}

/// A session log as a trajectory of the engine's MDP under a goal's session length (see
/// [`Trajectory::from_record`]: unknown options and implausible durations are refused).
pub fn trajectory(
    log: &SessionLog,
    catalogue: &Catalogue,
    session_length_s: f64,
) -> orirl::Result<Trajectory> {
    Trajectory::from_record(&SessionRecord::from(log), catalogue, session_length_s)
}

impl TryFrom<&CatalogueEntry> for OptionSpec {
    type Error = orirl::Error;

    /// Parses the entry's group and variant names ([`orirl::Error::UnknownGroup`] /
    /// [`orirl::Error::UnknownVariant`] otherwise).
    fn try_from(e: &CatalogueEntry) -> orirl::Result<OptionSpec> {
        Ok(OptionSpec {
            id: e.id.clone(),
            group: Group::parse(&e.group)?,
            variant: Variant::parse(&e.variant)?,
            title: e.title.clone(),
            instructions: e.instructions.clone(),
        })
    }
}

impl From<&OptionSpec> for CatalogueEntry {
    /// The option as a wire entry (no media link: the engine does not keep one).
    fn from(o: &OptionSpec) -> CatalogueEntry {
        CatalogueEntry {
            id: o.id.clone(),
            group: o.group.as_str().to_string(),
            variant: o.variant.as_str().to_string(),
            title: o.title.clone(),
            instructions: o.instructions.clone(),
            media_url: None,
        }
    }
}

/// The engine's catalogue of wire entries: group and variant names parsed, then validated as
/// [`Catalogue::new`] does (non-empty, unique ids).
pub fn catalogue(entries: &[CatalogueEntry]) -> orirl::Result<Catalogue> {
    let options = entries
        .iter()
        .map(OptionSpec::try_from)
        .collect::<orirl::Result<Vec<_>>>()?;
    Catalogue::new(options)
}

/// A catalogue as wire entries, in catalogue order.
pub fn catalogue_entries(catalogue: &Catalogue) -> Vec<CatalogueEntry> {
    catalogue
        .options()
        .iter()
        .map(CatalogueEntry::from)
        .collect()
}

impl From<Ranked> for RankedOption {
    fn from(r: Ranked) -> RankedOption {
        RankedOption {
            option: r.option,
            score: r.score,
            reasons: r.reasons,
        }
    }
}

/// A simulated session as the robot would log it, starting at `started_at`: greeting, advice
/// 20 s later, each activity 5 s after the previous one ended, a break prompt (and 30 s of
/// break) after the activity the simulator names, a farewell 5 s after the last activity. The
/// session id is made of the simulator's random bits.
pub fn session_log(
    sim: &SimulatedSession,
    goal_id: Uuid,
    goal_version: i64,
    plan_version: i64,
    started_at: OffsetDateTime,
) -> SessionLog {
    let mut events = vec![SessionEvent {
        kind: EventKind::Greet,
        at: started_at,
    }];
    let mut clock = started_at + Duration::seconds(20);
    events.push(SessionEvent {
        kind: EventKind::AdvicePresented,
        at: clock,
    });
    let mut activities = Vec::with_capacity(sim.record.activities.len());
    for (i, a) in sim.record.activities.iter().enumerate() {
        clock += Duration::seconds(5);
        activities.push(ActivityRecord {
            option: a.option.clone(),
            started_at: clock,
            duration_s: a.duration_s,
        });
        clock += Duration::milliseconds((a.duration_s * 1000.0) as i64);
        if sim.break_after == Some(i) {
            events.push(SessionEvent {
                kind: EventKind::BreakPrompt,
                at: clock,
            });
            clock += Duration::seconds(30);
        }
    }
    clock += Duration::seconds(5);
    events.push(SessionEvent {
        kind: EventKind::Farewell,
        at: clock,
    });
    SessionLog {
        session_id: Uuid::from_u128(sim.id),
        goal_id,
        goal_version,
        plan_version,
        started_at,
        ended_at: clock,
        end_reason: sim.record.end.into(),
        activities,
        events,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use orirl::simulator::{SimulatedPatient, Traits};
    use orirl::task::Task;
    use time::macros::datetime;

    #[test]
    fn catalogue_entries_round_trip_through_the_engine() {
        let cat = Catalogue::prehab_rsi();
        let entries = catalogue_entries(&cat);
        assert_eq!(entries.len(), 16);
        assert_eq!(entries[0].id, "neck.standing");
        assert_eq!(entries[1].variant, "non_standing");
        assert_eq!(catalogue(&entries).unwrap(), cat);
    }

    #[test]
    fn an_entry_of_an_unknown_group_is_refused() {
        let mut entries = catalogue_entries(&Catalogue::prehab_rsi());
        entries[3].group = "elbows".into();
        assert_eq!(
            catalogue(&entries).unwrap_err(),
            orirl::Error::UnknownGroup("elbows".into())
        );
        assert!(catalogue(&[]).is_err());
    }

    #[test]
    fn a_session_log_becomes_the_engines_record_and_trajectory() {
        let t = datetime!(2026-01-01 10:00 UTC);
        let log = SessionLog {
            session_id: Uuid::nil(),
            goal_id: Uuid::nil(),
            goal_version: 1,
            plan_version: 1,
            started_at: t,
            ended_at: t,
            end_reason: EndReason::PatientStopped,
            activities: vec![ActivityRecord {
                option: "neck.standing".into(),
                started_at: t,
                duration_s: 95.0,
            }],
            events: vec![],
        };
        let record = SessionRecord::from(&log);
        assert_eq!(
            record.activities,
            vec![Activity::new("neck.standing", 95.0)]
        );
        assert_eq!(record.end, End::Stopped);
        let tr = trajectory(&log, &Catalogue::prehab_rsi(), 600.0).unwrap();
        assert_eq!(tr.choices().len(), 2, "the activity and the stop");
        for r in [
            EndReason::TimeBudget,
            EndReason::PatientStopped,
            EndReason::Aborted,
        ] {
            assert_eq!(EndReason::from(End::from(r)), r);
        }
    }

    #[test]
    fn a_session_state_becomes_the_activities_so_far() {
        let state = SessionState {
            activities: vec![StateActivity {
                option: "back.standing".into(),
                duration_s: 60.0,
            }],
        };
        assert_eq!(
            SessionSoFar::from(&state).activities,
            vec![Activity::new("back.standing", 60.0)]
        );
    }

    #[test]
    fn a_simulated_session_is_logged_on_the_robots_clock() {
        let mut p = SimulatedPatient::new(
            Traits::preset("back_lover").unwrap(),
            Catalogue::prehab_rsi(),
            7,
        )
        .unwrap();
        let sim = p.run_session(&Task::prehab_tasks(600.0)[3]);
        let t0 = datetime!(2026-01-01 10:00 UTC);
        let log = session_log(&sim, Uuid::nil(), 2, 3, t0);
        assert_eq!(log.session_id, Uuid::from_u128(sim.id));
        assert_eq!((log.goal_version, log.plan_version), (2, 3));
        assert_eq!(log.end_reason, EndReason::from(sim.record.end));
        assert_eq!(SessionRecord::from(&log), sim.record);
        let a0 = &log.activities[0];
        assert_eq!(a0.started_at, t0 + Duration::seconds(25));
        let kinds: Vec<EventKind> = log.events.iter().map(|e| e.kind).collect();
        let breaks = usize::from(sim.break_after.is_some());
        assert_eq!(kinds.len(), 3 + breaks);
        assert_eq!(kinds[..2], [EventKind::Greet, EventKind::AdvicePresented]);
        assert_eq!(kinds.last(), Some(&EventKind::Farewell));
        assert_eq!(log.events.last().unwrap().at, log.ended_at);
        if let Some(i) = sim.break_after {
            let a = &log.activities[i];
            let end = a.started_at + Duration::milliseconds((a.duration_s * 1000.0) as i64);
            assert_eq!(log.events[2].kind, EventKind::BreakPrompt);
            assert_eq!(log.events[2].at, end);
        }
    }

    #[test]
    fn a_ranked_option_keeps_score_and_reasons() {
        let r = Ranked {
            option: "back.standing".into(),
            score: 1.5,
            best_bucket: orirl::features::DurationBucket::D1,
            reasons: vec!["likes back exercises (+1.0)".into()],
        };
        let o = RankedOption::from(r);
        assert_eq!(o.option, "back.standing");
        assert_eq!(o.score, 1.5);
        assert_eq!(o.reasons, vec!["likes back exercises (+1.0)".to_string()]);
    }
}

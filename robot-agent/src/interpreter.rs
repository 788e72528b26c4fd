//! Runs one session by walking the plan's execution graph node by node.
//!
//! Edge choice is [`protocol::ExecutionGraph::next`], the same function the server's validator
//! reasons about, so the robot never has its own idea of what a guard means. Options are re-ranked
//! after every activity ([`crate::ranking::Ranker`]), which needs no network.
use protocol::{
    ActivityRecord, EndReason, EventKind, ExecutionGraph, GuardContext, NodeKind, Plan, PlanGoal,
    SessionEvent, SessionLog, SessionState, StateActivity,
};

use crate::clock::Clock;
use crate::journal::{Recorder, SessionHeader};
use crate::patient::{Choice, Offer, Patient};
use crate::ranking::Ranker;

/// A validated graph visits at most a few nodes per activity; this cap only guards against a
/// patient who performs zero-second activities forever in a graph bounded by time alone.
const MAX_STEPS: usize = 10_000;

/// Why a session could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotRunnable {
    /// No active goal.
    #[error("the plan has no active goal")]
    NoGoal,
    /// No graph.
    #[error("the plan has no execution graph")]
    NoGraph,
}

/// The goal and graph of a plan that can run a session.
pub fn runnable(plan: &Plan) -> Result<(&PlanGoal, &ExecutionGraph), NotRunnable> {
    let goal = plan.goal.as_ref().ok_or(NotRunnable::NoGoal)?;
    let graph = plan.graph.as_ref().ok_or(NotRunnable::NoGraph)?;
    Ok((goal, graph))
}

/// Run one session of `plan` with `patient`, recording each step in `recorder` as it happens.
/// A failure of the patient's I/O ends the session as `aborted` with what was done so far; a
/// failure to record is reported on stderr and the session goes on (the log is still queued whole
/// at the end).
pub fn run_session(
    plan: &Plan,
    header: &SessionHeader,
    patient: &mut dyn Patient,
    clock: &Clock,
    recorder: &mut dyn Recorder,
) -> Result<SessionLog, NotRunnable> {
    let (goal, graph) = runnable(plan)?;
    let mut ranker = Ranker::new(plan);
    let mut log = SessionLog {
        session_id: header.session_id,
        goal_id: header.goal_id,
        goal_version: header.goal_version,
        plan_version: header.plan_version,
        started_at: header.started_at,
        ended_at: header.started_at,
        end_reason: EndReason::TimeBudget,
        activities: Vec::new(),
        events: Vec::new(),
    };
    let mut ctx = GuardContext::default();
    let mut state = SessionState::default();
    let mut chosen: Option<String> = None;
    let mut node_id = graph.start.clone();
    let mut aborted = false;

    for _ in 0..MAX_STEPS {
        let Some(node) = graph.node(&node_id) else {
            aborted = true; // cannot happen in a validated graph
            break;
        };
        recorder.node(&node.id);
        let step = match &node.kind {
            NodeKind::Greet { text } => {
                event(&mut log, recorder, EventKind::Greet, clock);
                patient.greet(text)
            }
            NodeKind::PresentAdvice { text } => {
                event(&mut log, recorder, EventKind::AdvicePresented, clock);
                // The graph's text is what the server compiled; fall back to the goal's own.
                patient.advice(if text.is_empty() {
                    &goal.advice_text
                } else {
                    text
                })
            }
            NodeKind::ChooseActivity => {
                let ranking = ranker.rank(&state);
                let offer = Offer {
                    ranking: &ranking,
                    catalogue: &plan.catalogue,
                    goal,
                    state: &state,
                    elapsed_s: ctx.elapsed_s,
                };
                let choice = if ranking.is_empty() {
                    Ok(Choice::Stop)
                } else {
                    patient.choose(&offer)
                };
                choice.map(|c| match c {
                    Choice::Activity(o) if plan.catalogue.iter().any(|e| e.id == o) => {
                        ctx.patient_stopped = false;
                        chosen = Some(o);
                    }
                    _ => {
                        ctx.patient_stopped = true;
                        chosen = None;
                    }
                })
            }
            NodeKind::PerformActivity => {
                // A graph may perform without asking first: the robot then offers its best option.
                let option = chosen.take().or_else(|| {
                    (!ctx.patient_stopped)
                        .then(|| ranker.rank(&state).first().map(|r| r.option.clone()))?
                });
                match option.and_then(|o| plan.catalogue.iter().find(|e| e.id == o)) {
                    Some(entry) => {
                        let started_at = clock.now();
                        patient.perform(entry, clock).map(|secs| {
                            let duration_s = if secs.is_finite() { secs.max(0.0) } else { 0.0 };
                            let record = ActivityRecord {
                                option: entry.id.clone(),
                                started_at,
                                duration_s,
                            };
                            if let Err(e) = recorder.activity(&record) {
                                eprintln!(
                                    "robot-agent: warning: could not journal an activity: {e}"
                                );
                            }
                            log.activities.push(record);
                            state.activities.push(StateActivity {
                                option: entry.id.clone(),
                                duration_s,
                            });
                            ctx.elapsed_s += duration_s;
                            ctx.activities_done += 1;
                        })
                    }
                    None => Ok(()),
                }
            }
            NodeKind::BreakPrompt { text } => {
                event(&mut log, recorder, EventKind::BreakPrompt, clock);
                ctx.break_taken = true;
                patient.break_prompt(text)
            }
            NodeKind::Farewell { text } => {
                event(&mut log, recorder, EventKind::Farewell, clock);
                patient.farewell(text)
            }
            NodeKind::End => break,
        };
        if let Err(e) = step {
            eprintln!("robot-agent: the session was cut off: {e}");
            aborted = true;
            break;
        }
        match graph.next(&node_id, &ctx) {
            Some(next) => node_id = next.to_string(),
            None => break,
        }
    }
    if !aborted && !matches!(graph.node(&node_id).map(|n| &n.kind), Some(NodeKind::End)) {
        aborted = true; // hit MAX_STEPS
    }
    log.end_reason = if aborted {
        EndReason::Aborted
    } else if ctx.patient_stopped {
        EndReason::PatientStopped
    } else {
        EndReason::TimeBudget
    };
    log.ended_at = clock.now().max(log.started_at);
    Ok(log)
}

fn event(log: &mut SessionLog, recorder: &mut dyn Recorder, kind: EventKind, clock: &Clock) {
    let e = SessionEvent {
        kind,
        at: clock.now(),
    };
    if let Err(err) = recorder.event(&e) {
        eprintln!("robot-agent: warning: could not journal an event: {err}");
    }
    log.events.push(e);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan_cache::tests::plan;
    use protocol::{ActivityRecord, CatalogueEntry};
    use std::collections::VecDeque;
    use std::io;
    use uuid::Uuid;

    /// A scripted patient: picks the given options in turn (each lasting the given seconds), then
    /// stops; records what it was shown.
    struct Script {
        picks: VecDeque<(Option<usize>, f64)>,
        seen: Vec<String>,
        menus: Vec<Vec<String>>,
    }

    impl Script {
        fn new(picks: &[(Option<usize>, f64)]) -> Self {
            Script {
                picks: picks.iter().copied().collect(),
                seen: Vec::new(),
                menus: Vec::new(),
            }
        }
    }

    impl Patient for Script {
        fn greet(&mut self, t: &str) -> io::Result<()> {
            self.seen.push(format!("greet:{t}"));
            Ok(())
        }
        fn advice(&mut self, t: &str) -> io::Result<()> {
            self.seen.push(format!("advice:{t}"));
            Ok(())
        }
        fn choose(&mut self, offer: &Offer<'_>) -> io::Result<Choice> {
            self.menus
                .push(offer.ranking.iter().map(|r| r.option.clone()).collect());
            Ok(match self.picks.front() {
                Some((Some(i), _)) => Choice::Activity(offer.ranking[*i].option.clone()),
                Some((None, _)) => Choice::Stop,
                None => Choice::Stop,
            })
        }
        fn perform(&mut self, o: &CatalogueEntry, _c: &Clock) -> io::Result<f64> {
            self.seen.push(format!("perform:{}", o.id));
            let (_, secs) = self.picks.pop_front().unwrap();
            Ok(secs)
        }
        fn break_prompt(&mut self, t: &str) -> io::Result<()> {
            self.seen.push(format!("break:{t}"));
            Ok(())
        }
        fn farewell(&mut self, t: &str) -> io::Result<()> {
            self.seen.push(format!("farewell:{t}"));
            Ok(())
        }
    }

    #[derive(Default)]
    struct Memory {
        activities: Vec<ActivityRecord>,
        events: Vec<SessionEvent>,
    }
    impl Recorder for Memory {
        fn activity(&mut self, a: &ActivityRecord) -> io::Result<()> {
            self.activities.push(a.clone());
            Ok(())
        }
        fn event(&mut self, e: &SessionEvent) -> io::Result<()> {
            self.events.push(e.clone());
            Ok(())
        }
    }

    fn header(plan: &Plan) -> SessionHeader {
        let g = plan.goal.as_ref().unwrap();
        SessionHeader {
            session_id: Uuid::new_v4(),
            goal_id: g.goal_id,
            goal_version: g.goal_version,
            plan_version: plan.plan_version,
            started_at: time::OffsetDateTime::now_utc(),
        }
    }

    fn run(picks: &[(Option<usize>, f64)]) -> (SessionLog, Script, Memory) {
        let p = plan(1);
        let mut s = Script::new(picks);
        let mut m = Memory::default();
        let log = run_session(&p, &header(&p), &mut s, &Clock::new(1.0), &mut m).unwrap();
        (log, s, m)
    }

    #[test]
    fn a_patient_who_stops_at_once_gives_a_valid_empty_session() {
        let (log, s, _) = run(&[]);
        assert_eq!(log.end_reason, EndReason::PatientStopped);
        assert!(log.activities.is_empty());
        assert_eq!(
            s.seen,
            [
                "greet:Hello!",
                "advice:Mind your back.",
                "farewell:Well done, goodbye!"
            ]
        );
        let kinds: Vec<_> = log.events.iter().map(|e| e.kind).collect();
        assert_eq!(
            kinds,
            [
                EventKind::Greet,
                EventKind::AdvicePresented,
                EventKind::Farewell
            ]
        );
    }

    #[test]
    fn the_session_ends_on_the_time_budget_with_one_break_prompt() {
        // 4 × 200 s: the break fires after the 2nd (400 ≥ 300), the budget after the 3rd (600).
        let (log, s, m) = run(&[
            (Some(0), 200.0),
            (Some(1), 200.0),
            (Some(2), 200.0),
            (Some(3), 200.0),
        ]);
        assert_eq!(log.end_reason, EndReason::TimeBudget);
        assert_eq!(log.activities.len(), 3);
        let breaks = s.seen.iter().filter(|x| x.starts_with("break:")).count();
        assert_eq!(breaks, 1);
        let at = s.seen.iter().position(|x| x.starts_with("break:")).unwrap();
        assert_eq!(s.seen[at - 1], "perform:neck.non_standing");
        assert_eq!(
            m.activities, log.activities,
            "every activity was journaled as it happened"
        );
        assert_eq!(m.events, log.events);
    }

    #[test]
    fn the_log_records_exactly_what_the_patient_chose_and_for_how_long() {
        let (log, _, _) = run(&[(Some(8), 95.0), (Some(0), 30.5), (None, 0.0)]);
        let done: Vec<_> = log
            .activities
            .iter()
            .map(|a| (a.option.as_str(), a.duration_s))
            .collect();
        assert_eq!(done, [("back.standing", 95.0), ("neck.standing", 30.5)]);
        assert_eq!(log.end_reason, EndReason::PatientStopped);
    }

    #[test]
    fn without_a_model_the_menu_is_the_plans_ranking_order() {
        let p = plan(1);
        let (_, s, _) = run(&[(Some(0), 10.0)]);
        let expected: Vec<_> = p.ranking.iter().map(|r| r.option.clone()).collect();
        assert_eq!(s.menus[0], expected);
    }

    #[test]
    fn a_plan_without_a_goal_does_not_run() {
        let mut p = plan(1);
        p.goal = None;
        let h = SessionHeader {
            session_id: Uuid::nil(),
            goal_id: Uuid::nil(),
            goal_version: 0,
            plan_version: 1,
            started_at: time::OffsetDateTime::now_utc(),
        };
        let r = run_session(
            &p,
            &h,
            &mut Script::new(&[]),
            &Clock::new(1.0),
            &mut Memory::default(),
        );
        assert_eq!(r.unwrap_err(), NotRunnable::NoGoal);
    }

    struct Broken;
    impl Patient for Broken {
        fn greet(&mut self, _: &str) -> io::Result<()> {
            Ok(())
        }
        fn advice(&mut self, _: &str) -> io::Result<()> {
            Err(io::Error::other("screen unplugged"))
        }
        fn choose(&mut self, _: &Offer<'_>) -> io::Result<Choice> {
            unreachable!()
        }
        fn perform(&mut self, _: &CatalogueEntry, _: &Clock) -> io::Result<f64> {
            unreachable!()
        }
        fn break_prompt(&mut self, _: &str) -> io::Result<()> {
            Ok(())
        }
        fn farewell(&mut self, _: &str) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_patient_io_failure_ends_the_session_as_aborted() {
        let p = plan(1);
        let log = run_session(
            &p,
            &header(&p),
            &mut Broken,
            &Clock::new(1.0),
            &mut Memory::default(),
        )
        .unwrap();
        assert_eq!(log.end_reason, EndReason::Aborted);
    }
}

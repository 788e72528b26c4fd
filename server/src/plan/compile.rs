//! The execution-graph compiler: a goal and the session template become a typed graph (SPEC §5).
//!
//! Template: greet → present today's advice → choose activity ⇄ perform activity, with a break
//! prompt the first time elapsed reaches the goal's break time, ending at the session length or
//! when the patient stops, then farewell → end. Every loop is bounded twice: by time (the session
//! length) and by count (a cap on activities, so a run of zero-second activities still ends).
//! The compiled graph is validated before it is returned; a graph that fails is never published.
use protocol::graph::{Edge, ExecutionGraph, GraphError, Guard, Node, NodeKind};

/// Most activities one session may hold, whatever their durations (a safety bound for loops).
pub const MAX_ACTIVITIES_PER_SESSION: u32 = 200;

/// What the compiler needs to know about a goal.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalTemplate {
    /// Patient's display name for the greeting.
    pub patient_name: String,
    /// Advice text shown to the patient.
    pub advice_text: String,
    /// Session length in seconds.
    pub session_length_s: f64,
    /// Break prompt time in seconds (< session length).
    pub break_time_s: f64,
}

/// Compile `goal` into graph `version`, validated.
pub fn compile(goal: &GoalTemplate, version: i64) -> Result<ExecutionGraph, GraphError> {
    let node = |id: &str, kind| Node {
        id: id.into(),
        kind,
    };
    let edge = |from: &str, to: &str, guard| Edge {
        from: from.into(),
        to: to.into(),
        guard,
    };
    let within_session = || Guard::All {
        guards: vec![
            Guard::ElapsedBelow {
                seconds: goal.session_length_s,
            },
            Guard::ActivitiesBelow {
                count: MAX_ACTIVITIES_PER_SESSION,
            },
        ],
    };
    let name = goal.patient_name.trim();
    let greeting = if name.is_empty() {
        "Hello! Let's do today's exercises together.".to_string()
    } else {
        format!("Hello {name}! Let's do today's exercises together.")
    };
    let graph = ExecutionGraph {
        version,
        start: "greet".into(),
        nodes: vec![
            node("greet", NodeKind::Greet { text: greeting }),
            node("advice", NodeKind::PresentAdvice { text: goal.advice_text.clone() }),
            node("choose", NodeKind::ChooseActivity),
            node("perform", NodeKind::PerformActivity),
            node(
                "break",
                NodeKind::BreakPrompt {
                    text: "Time for a short break. Breathe, relax your shoulders, and continue when you are ready."
                        .into(),
                },
            ),
            node(
                "farewell",
                NodeKind::Farewell { text: "Well done! That's all for this session.".into() },
            ),
            node("end", NodeKind::End),
        ],
        edges: vec![
            edge("greet", "advice", Guard::Always),
            edge("advice", "choose", Guard::Always),
            edge("choose", "farewell", Guard::PatientStopped),
            edge("choose", "perform", Guard::Always),
            edge(
                "perform",
                "break",
                Guard::All {
                    guards: vec![
                        Guard::ElapsedAtLeast { seconds: goal.break_time_s },
                        Guard::BreakNotTaken,
                        within_session(),
                    ],
                },
            ),
            edge("perform", "choose", within_session()),
            edge("perform", "farewell", Guard::Always),
            edge("break", "choose", within_session()),
            edge("break", "farewell", Guard::Always),
            edge("farewell", "end", Guard::Always),
        ],
    };
    graph.validate()?;
    Ok(graph)
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::graph::GuardContext;

    fn goal() -> GoalTemplate {
        GoalTemplate {
            patient_name: "Ada".into(),
            advice_text: "Keep your back straight.".into(),
            session_length_s: 600.0,
            break_time_s: 300.0,
        }
    }

    /// Walk the graph with activities of `seconds` each; the patient stops after `stop_after`.
    fn walk(g: &ExecutionGraph, seconds: f64, stop_after: Option<u32>) -> Vec<String> {
        let mut ctx = GuardContext::default();
        let mut at = g.start.clone();
        let mut visited = vec![at.clone()];
        while let Some(next) = {
            if at == "choose" {
                ctx.patient_stopped = stop_after.is_some_and(|n| ctx.activities_done >= n);
            }
            g.next(&at, &ctx)
        } {
            at = next.to_string();
            match at.as_str() {
                "perform" => {
                    ctx.elapsed_s += seconds;
                    ctx.activities_done += 1;
                }
                "break" => ctx.break_taken = true,
                _ => {}
            }
            visited.push(at.clone());
            assert!(visited.len() < 10_000, "the walk did not end");
        }
        visited
    }

    #[test]
    fn the_compiled_graph_is_valid() {
        assert!(compile(&goal(), 3).is_ok());
    }

    #[test]
    fn a_session_breaks_once_and_ends_at_the_session_length() {
        let g = compile(&goal(), 1).unwrap();
        let path = walk(&g, 90.0, None);
        assert_eq!(path.iter().filter(|n| *n == "break").count(), 1);
        // 90 s activities: elapsed reaches 600 after 7 activities (630 s).
        assert_eq!(path.iter().filter(|n| *n == "perform").count(), 7);
        assert_eq!(path.last().map(String::as_str), Some("end"));
        let break_at = path.iter().position(|n| n == "break").unwrap();
        let performs_before = path[..break_at].iter().filter(|n| *n == "perform").count();
        assert_eq!(
            performs_before, 4,
            "break after the activity that passes 300 s (360 s)"
        );
    }

    #[test]
    fn a_patient_who_stops_gets_the_farewell() {
        let g = compile(&goal(), 1).unwrap();
        let path = walk(&g, 60.0, Some(2));
        assert_eq!(path.iter().filter(|n| *n == "perform").count(), 2);
        assert_eq!(&path[path.len() - 2..], ["farewell", "end"]);
    }

    #[test]
    fn zero_second_activities_still_end_by_count() {
        let g = compile(&goal(), 1).unwrap();
        let path = walk(&g, 0.0, None);
        assert_eq!(
            path.iter().filter(|n| *n == "perform").count(),
            MAX_ACTIVITIES_PER_SESSION as usize
        );
    }
}

//! The execution-graph validator (`protocol::ExecutionGraph::validate`), on generated graphs and
//! on arbitrary JSON parsed as a graph. An accepted graph is checked against an independent
//! oracle: every node reachable from the start, an end reachable from every node, and a walk
//! with `ExecutionGraph::next` under advancing time and count always ends.
use std::cell::Cell;
use std::collections::VecDeque;

use proptest::prelude::*;
use protocol::{Edge, ExecutionGraph, Guard, GuardContext, Node, NodeKind};

fn kind() -> impl Strategy<Value = NodeKind> {
    prop_oneof![
        1 => Just(NodeKind::Greet { text: "hi".into() }),
        1 => Just(NodeKind::PresentAdvice { text: "a".into() }),
        3 => Just(NodeKind::ChooseActivity),
        3 => Just(NodeKind::PerformActivity),
        1 => Just(NodeKind::BreakPrompt { text: "b".into() }),
        1 => Just(NodeKind::Farewell { text: "f".into() }),
        2 => Just(NodeKind::End),
    ]
}

fn guard() -> impl Strategy<Value = Guard> {
    let leaf = prop_oneof![
        4 => Just(Guard::Always),
        1 => prop_oneof![0.0f64..1200.0, any::<f64>()].prop_map(|seconds| Guard::ElapsedAtLeast { seconds }),
        // Loop bounds stay small (or invalid) so that the oracle's walk of an accepted graph is short.
        2 => prop_oneof![4 => 0.0f64..1200.0, 1 => Just(f64::NAN), 1 => Just(-1.0), 1 => Just(f64::INFINITY)]
            .prop_map(|seconds| Guard::ElapsedBelow { seconds }),
        2 => (0u32..20).prop_map(|count| Guard::ActivitiesBelow { count }),
        1 => Just(Guard::BreakTaken),
        1 => Just(Guard::BreakNotTaken),
        1 => Just(Guard::PatientStopped),
    ];
    leaf.prop_recursive(3, 12, 4, |inner| {
        proptest::collection::vec(inner, 0..4).prop_map(|guards| Guard::All { guards })
    })
}

fn graph() -> impl Strategy<Value = ExecutionGraph> {
    (1usize..9).prop_flat_map(|n| {
        let ids = move || (0..n + 1).prop_map(|i| format!("n{i}")); // n{n} does not exist
        (
            proptest::collection::vec(kind(), n),
            ids(),
            proptest::collection::vec((0..n, ids(), guard()), 0..(3 * n)),
            any::<bool>(),
        )
            .prop_map(move |(kinds, start, edges, dup)| {
                let mut nodes: Vec<Node> = kinds
                    .into_iter()
                    .enumerate()
                    .map(|(i, kind)| Node {
                        id: format!("n{i}"),
                        kind,
                    })
                    .collect();
                if dup && n > 3 {
                    nodes[1].id = "n0".into();
                }
                ExecutionGraph {
                    version: 1,
                    start,
                    nodes,
                    edges: edges
                        .into_iter()
                        .map(|(from, to, guard)| Edge {
                            from: format!("n{from}"),
                            to,
                            guard,
                        })
                        .collect(),
                }
            })
    })
}

/// A graph in the compiler's shape (greet → advice → choose ⇄ perform → farewell → end), with
/// its guards drawn at random so that many generated graphs are valid.
fn session_shaped() -> impl Strategy<Value = ExecutionGraph> {
    (guard(), guard(), 0.0f64..1200.0, 1u32..30).prop_map(|(g1, g2, secs, count)| {
        let node = |id: &str, kind| Node {
            id: id.into(),
            kind,
        };
        let edge = |from: &str, to: &str, guard| Edge {
            from: from.into(),
            to: to.into(),
            guard,
        };
        ExecutionGraph {
            version: 1,
            start: "greet".into(),
            nodes: vec![
                node("greet", NodeKind::Greet { text: "hi".into() }),
                node("choose", NodeKind::ChooseActivity),
                node("perform", NodeKind::PerformActivity),
                node("bye", NodeKind::Farewell { text: "bye".into() }),
                node("end", NodeKind::End),
            ],
            edges: vec![
                edge("greet", "choose", Guard::Always),
                edge("choose", "bye", g1),
                edge("choose", "perform", Guard::Always),
                edge(
                    "perform",
                    "choose",
                    Guard::All {
                        guards: vec![
                            g2,
                            Guard::ElapsedBelow { seconds: secs },
                            Guard::ActivitiesBelow { count },
                        ],
                    },
                ),
                edge("perform", "bye", Guard::Always),
                edge("bye", "end", Guard::Always),
            ],
        }
    })
}

fn reach(g: &ExecutionGraph, from: &str, forward: bool) -> Vec<String> {
    let mut seen = vec![from.to_string()];
    let mut queue = VecDeque::from([from.to_string()]);
    while let Some(id) = queue.pop_front() {
        for e in &g.edges {
            let (a, b) = if forward {
                (&e.from, &e.to)
            } else {
                (&e.to, &e.from)
            };
            if *a == id && !seen.contains(b) {
                seen.push(b.clone());
                queue.push_back(b.clone());
            }
        }
    }
    seen
}

/// The independent oracle for an accepted graph.
fn check_accepted(g: &ExecutionGraph) -> Result<(), TestCaseError> {
    let from_start = reach(g, &g.start, true);
    let ends: Vec<&str> = g
        .nodes
        .iter()
        .filter(|n| n.kind == NodeKind::End)
        .map(|n| n.id.as_str())
        .collect();
    prop_assert!(!ends.is_empty());
    for n in &g.nodes {
        prop_assert!(from_start.contains(&n.id), "{} unreachable", n.id);
        let back = reach(g, &n.id, true);
        prop_assert!(
            ends.iter().any(|e| back.iter().any(|b| b == e)),
            "no end from {}",
            n.id
        );
    }
    // Walk it: each activity takes 60 s; the patient never stops. A valid graph ends.
    for break_taken in [false, true] {
        let mut ctx = GuardContext {
            break_taken,
            ..GuardContext::default()
        };
        let mut at = g.start.clone();
        let mut steps = 0;
        loop {
            let node = g.node(&at).expect("walk stays on nodes");
            if node.kind == NodeKind::End {
                break;
            }
            if node.kind == NodeKind::PerformActivity {
                ctx.elapsed_s += 60.0;
                ctx.activities_done += 1;
            }
            at = g
                .next(&at, &ctx)
                .expect("a valid non-end node always has a way on")
                .to_string();
            steps += 1;
            prop_assert!(steps < 100_000, "walk did not end");
        }
    }
    Ok(())
}

fn run(name: &str, strategy: impl Strategy<Value = ExecutionGraph>) {
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    super::runner()
        .run(&strategy, |g| {
            tried.set(tried.get() + 1);
            match g.validate() {
                Ok(()) => check_accepted(&g)?,
                Err(e) => {
                    rejected.set(rejected.get() + 1);
                    prop_assert!(!e.to_string().is_empty());
                }
            }
            Ok(())
        })
        .unwrap();
    super::report(name, tried.get(), rejected.get());
}

#[test]
fn random_graphs_are_validated_without_panic_and_accepted_ones_are_sound() {
    run("ExecutionGraph::validate (random graphs)", graph());
}

#[test]
fn session_shaped_graphs_with_random_guards_are_validated_soundly() {
    run(
        "ExecutionGraph::validate (session-shaped graphs)",
        session_shaped(),
    );
}

#[test]
fn arbitrary_json_parsed_as_a_graph_never_panics() {
    let (tried, rejected) = (Cell::new(0u64), Cell::new(0u64));
    let strategy = graph().prop_flat_map(|g| {
        let text = serde_json::to_string(&g).unwrap();
        let len = text.len();
        (
            Just(text),
            0..=len,
            proptest::collection::vec(any::<u8>(), 0..4),
        )
    });
    super::runner()
        .run(&strategy, |(text, cut, junk)| {
            tried.set(tried.get() + 1);
            let mut bytes = text.into_bytes();
            bytes.truncate(cut.max(1));
            bytes.extend(junk);
            match serde_json::from_slice::<ExecutionGraph>(&bytes) {
                Ok(g) => {
                    if g.validate().is_err() {
                        rejected.set(rejected.get() + 1);
                    }
                }
                Err(_) => rejected.set(rejected.get() + 1),
            }
            Ok(())
        })
        .unwrap();
    super::report(
        "ExecutionGraph JSON (cut and spliced)",
        tried.get(),
        rejected.get(),
    );
}

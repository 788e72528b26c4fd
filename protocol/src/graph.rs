//! The execution graph: typed behaviour nodes and guarded edges over session variables (SPEC §5).
//!
//! The graph is data, not code. The server compiles one per patient and validates it before
//! publishing; the robot validates it again before running it and keeps its previous graph when a
//! new one fails. Both sides use [`ExecutionGraph::validate`] and [`ExecutionGraph::next`] from here
//! so that they cannot disagree about what a graph means.
use std::collections::{HashMap, HashSet};
use std::fmt;

use serde::{Deserialize, Serialize};

/// A compiled execution graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExecutionGraph {
    /// Graph version (per patient).
    pub version: i64,
    /// Id of the node the session starts at.
    pub start: String,
    /// The nodes.
    pub nodes: Vec<Node>,
    /// The edges. Out of one node, the first edge (in this order) whose guard holds is taken.
    pub edges: Vec<Edge>,
}

/// A behaviour node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Unique id within the graph.
    pub id: String,
    /// What the robot does at this node.
    #[serde(flatten)]
    pub kind: NodeKind,
}

/// What the robot does at a node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NodeKind {
    /// Say hello.
    Greet {
        /// Words to say.
        text: String,
    },
    /// Present today's advice.
    PresentAdvice {
        /// The advice text.
        text: String,
    },
    /// Offer the ranked options; the patient picks one or stops.
    ChooseActivity,
    /// Perform the chosen activity with a timer.
    PerformActivity,
    /// Prompt the patient to take a break.
    BreakPrompt {
        /// Words to say.
        text: String,
    },
    /// Say goodbye.
    Farewell {
        /// Words to say.
        text: String,
    },
    /// The session is over.
    End,
}

/// A guarded edge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    /// Source node id.
    pub from: String,
    /// Target node id.
    pub to: String,
    /// Condition under which the edge is taken.
    pub guard: Guard,
}

/// A condition over session variables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Guard {
    /// Always holds.
    Always,
    /// Elapsed activity seconds ≥ `seconds`.
    ElapsedAtLeast {
        /// Threshold in seconds.
        seconds: f64,
    },
    /// Elapsed activity seconds < `seconds` (bounds a loop by time).
    ElapsedBelow {
        /// Threshold in seconds.
        seconds: f64,
    },
    /// Activities done < `count` (bounds a loop by count).
    ActivitiesBelow {
        /// Threshold.
        count: u32,
    },
    /// The break prompt has been given.
    BreakTaken,
    /// The break prompt has not been given yet.
    BreakNotTaken,
    /// The patient chose to stop at the last choice.
    PatientStopped,
    /// All of the inner guards hold.
    All {
        /// The conjuncts.
        guards: Vec<Guard>,
    },
}

/// The session variables guards are evaluated over.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GuardContext {
    /// Sum of the activities' measured seconds.
    pub elapsed_s: f64,
    /// Number of activities done.
    pub activities_done: u32,
    /// Whether the break prompt was given.
    pub break_taken: bool,
    /// Whether the patient chose `stop` at the last choice.
    pub patient_stopped: bool,
}

impl Guard {
    /// Whether the guard holds in `ctx`.
    pub fn holds(&self, ctx: &GuardContext) -> bool {
        match self {
            Guard::Always => true,
            Guard::ElapsedAtLeast { seconds } => ctx.elapsed_s >= *seconds,
            Guard::ElapsedBelow { seconds } => ctx.elapsed_s < *seconds,
            Guard::ActivitiesBelow { count } => ctx.activities_done < *count,
            Guard::BreakTaken => ctx.break_taken,
            Guard::BreakNotTaken => !ctx.break_taken,
            Guard::PatientStopped => ctx.patient_stopped,
            Guard::All { guards } => guards.iter().all(|g| g.holds(ctx)),
        }
    }

    /// Whether taking this edge requires time or count to be below a bound, so that a loop
    /// through it cannot run forever.
    fn bounds_loop(&self) -> bool {
        match self {
            Guard::ElapsedBelow { .. } | Guard::ActivitiesBelow { .. } => true,
            Guard::All { guards } => guards.iter().any(Guard::bounds_loop),
            _ => false,
        }
    }

    fn check_numbers(&self) -> Result<(), String> {
        match self {
            Guard::ElapsedAtLeast { seconds } | Guard::ElapsedBelow { seconds }
                if !seconds.is_finite() || *seconds < 0.0 =>
            {
                Err(format!(
                    "guard threshold {seconds} is not a finite non-negative number"
                ))
            }
            Guard::All { guards } => guards.iter().try_for_each(Guard::check_numbers),
            _ => Ok(()),
        }
    }
}

/// Why a graph was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GraphError {
    /// The graph has no nodes.
    Empty,
    /// Two nodes share an id.
    DuplicateNode(String),
    /// The start node does not exist.
    MissingStart(String),
    /// An edge names a node that does not exist.
    DanglingEdge {
        /// Source id.
        from: String,
        /// Target id.
        to: String,
    },
    /// An end node has outgoing edges.
    EdgeFromEnd(String),
    /// A non-end node's outgoing edges can all fail (its last edge must be `always`).
    NoFallback(String),
    /// A guard carries an invalid number.
    BadGuard {
        /// Source id.
        from: String,
        /// What is wrong.
        reason: String,
    },
    /// A node cannot be reached from the start.
    Unreachable(String),
    /// No end node can be reached from this node.
    NoEndReachable(String),
    /// A cycle through these nodes has no edge bounded by time or count.
    UnguardedLoop(Vec<String>),
    /// A loop does not perform any activity, so neither time nor count advances in it.
    LoopWithoutProgress(Vec<String>),
}

impl fmt::Display for GraphError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GraphError::Empty => write!(f, "the graph has no nodes"),
            GraphError::DuplicateNode(id) => write!(f, "node id `{id}` is used twice"),
            GraphError::MissingStart(id) => write!(f, "start node `{id}` does not exist"),
            GraphError::DanglingEdge { from, to } => {
                write!(f, "edge `{from}` → `{to}` names a node that does not exist")
            }
            GraphError::EdgeFromEnd(id) => write!(f, "end node `{id}` has outgoing edges"),
            GraphError::NoFallback(id) => {
                write!(
                    f,
                    "node `{id}` can get stuck: its last edge must be `always`"
                )
            }
            GraphError::BadGuard { from, reason } => write!(f, "edge from `{from}`: {reason}"),
            GraphError::Unreachable(id) => {
                write!(f, "node `{id}` cannot be reached from the start")
            }
            GraphError::NoEndReachable(id) => write!(f, "no end node can be reached from `{id}`"),
            GraphError::UnguardedLoop(ids) => write!(
                f,
                "loop through {} is not bounded by time or count",
                ids.join(", ")
            ),
            GraphError::LoopWithoutProgress(ids) => write!(
                f,
                "loop through {} performs no activity, so its bound never advances",
                ids.join(", ")
            ),
        }
    }
}

impl std::error::Error for GraphError {}

impl ExecutionGraph {
    /// The node with this id.
    pub fn node(&self, id: &str) -> Option<&Node> {
        self.nodes.iter().find(|n| n.id == id)
    }

    /// The node to go to after `from` in `ctx`: the target of the first outgoing edge whose guard
    /// holds. `None` at an end node.
    pub fn next(&self, from: &str, ctx: &GuardContext) -> Option<&str> {
        self.edges
            .iter()
            .filter(|e| e.from == from)
            .find(|e| e.guard.holds(ctx))
            .map(|e| e.to.as_str())
    }

    /// Check the graph: unique ids, existing start and edge endpoints, every node reachable, an
    /// end reachable from every node, no node that can get stuck, and every loop bounded by time
    /// or count through a node that performs an activity.
    pub fn validate(&self) -> Result<(), GraphError> {
        if self.nodes.is_empty() {
            return Err(GraphError::Empty);
        }
        let mut index = HashMap::new();
        for (i, n) in self.nodes.iter().enumerate() {
            if index.insert(n.id.as_str(), i).is_some() {
                return Err(GraphError::DuplicateNode(n.id.clone()));
            }
        }
        let start = *index
            .get(self.start.as_str())
            .ok_or_else(|| GraphError::MissingStart(self.start.clone()))?;
        let n = self.nodes.len();
        let mut out: Vec<Vec<(usize, bool)>> = vec![Vec::new(); n];
        for e in &self.edges {
            let (Some(&a), Some(&b)) = (index.get(e.from.as_str()), index.get(e.to.as_str()))
            else {
                return Err(GraphError::DanglingEdge {
                    from: e.from.clone(),
                    to: e.to.clone(),
                });
            };
            e.guard
                .check_numbers()
                .map_err(|reason| GraphError::BadGuard {
                    from: e.from.clone(),
                    reason,
                })?;
            out[a].push((b, e.guard.bounds_loop()));
        }
        for (i, node) in self.nodes.iter().enumerate() {
            let is_end = matches!(node.kind, NodeKind::End);
            if is_end && !out[i].is_empty() {
                return Err(GraphError::EdgeFromEnd(node.id.clone()));
            }
            if !is_end {
                let last = self.edges.iter().rev().find(|e| e.from == node.id);
                if !matches!(
                    last,
                    Some(Edge {
                        guard: Guard::Always,
                        ..
                    })
                ) {
                    return Err(GraphError::NoFallback(node.id.clone()));
                }
            }
        }
        let reachable = reach(start, &out);
        if let Some(i) = (0..n).find(|&i| !reachable[i]) {
            return Err(GraphError::Unreachable(self.nodes[i].id.clone()));
        }
        let mut reverse: Vec<Vec<(usize, bool)>> = vec![Vec::new(); n];
        for (a, targets) in out.iter().enumerate() {
            for &(b, bounded) in targets {
                reverse[b].push((a, bounded));
            }
        }
        let mut reaches_end = vec![false; n];
        for (i, node) in self.nodes.iter().enumerate() {
            if matches!(node.kind, NodeKind::End) {
                for (j, r) in reach(i, &reverse).into_iter().enumerate() {
                    reaches_end[j] |= r;
                }
            }
        }
        if let Some(i) = (0..n).find(|&i| !reaches_end[i]) {
            return Err(GraphError::NoEndReachable(self.nodes[i].id.clone()));
        }
        // Every cycle must contain a bounded edge: without them the graph must be acyclic.
        let unbounded: Vec<Vec<usize>> = out
            .iter()
            .map(|t| {
                t.iter()
                    .filter(|(_, bounded)| !bounded)
                    .map(|&(b, _)| b)
                    .collect()
            })
            .collect();
        if let Some(cycle) = find_cycle(&unbounded) {
            return Err(GraphError::UnguardedLoop(self.ids(&cycle)));
        }
        // Every cycle must advance time or count, i.e. pass through an activity.
        let all: Vec<Vec<usize>> = out
            .iter()
            .map(|t| t.iter().map(|&(b, _)| b).collect())
            .collect();
        let idle: Vec<Vec<usize>> = all
            .iter()
            .enumerate()
            .map(|(a, t)| {
                if matches!(self.nodes[a].kind, NodeKind::PerformActivity) {
                    Vec::new()
                } else {
                    t.iter()
                        .copied()
                        .filter(|&b| !matches!(self.nodes[b].kind, NodeKind::PerformActivity))
                        .collect()
                }
            })
            .collect();
        if let Some(cycle) = find_cycle(&idle) {
            return Err(GraphError::LoopWithoutProgress(self.ids(&cycle)));
        }
        Ok(())
    }

    fn ids(&self, idx: &[usize]) -> Vec<String> {
        idx.iter().map(|&i| self.nodes[i].id.clone()).collect()
    }
}

fn reach(from: usize, adj: &[Vec<(usize, bool)>]) -> Vec<bool> {
    let mut seen = vec![false; adj.len()];
    let mut stack = vec![from];
    seen[from] = true;
    while let Some(a) = stack.pop() {
        for &(b, _) in &adj[a] {
            if !seen[b] {
                seen[b] = true;
                stack.push(b);
            }
        }
    }
    seen
}

/// A cycle in `adj` as the list of its nodes, if there is one (iterative DFS with colours).
fn find_cycle(adj: &[Vec<usize>]) -> Option<Vec<usize>> {
    let n = adj.len();
    let mut colour = vec![0u8; n]; // 0 new, 1 on stack, 2 done
    for root in 0..n {
        if colour[root] != 0 {
            continue;
        }
        let mut path: Vec<(usize, usize)> = vec![(root, 0)];
        colour[root] = 1;
        while let Some(&mut (a, ref mut next)) = path.last_mut() {
            if *next < adj[a].len() {
                let b = adj[a][*next];
                *next += 1;
                match colour[b] {
                    0 => {
                        colour[b] = 1;
                        path.push((b, 0));
                    }
                    1 => {
                        let at = path.iter().position(|&(x, _)| x == b).unwrap_or(0);
                        let cycle: HashSet<usize> = path[at..].iter().map(|&(x, _)| x).collect();
                        let mut cycle: Vec<usize> = cycle.into_iter().collect();
                        cycle.sort_unstable();
                        return Some(cycle);
                    }
                    _ => {}
                }
            } else {
                colour[a] = 2;
                path.pop();
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(id: &str, kind: NodeKind) -> Node {
        Node {
            id: id.into(),
            kind,
        }
    }
    fn edge(from: &str, to: &str, guard: Guard) -> Edge {
        Edge {
            from: from.into(),
            to: to.into(),
            guard,
        }
    }

    /// The shape the server compiles: choose → perform → (break) → choose, bounded by time.
    fn session_graph() -> ExecutionGraph {
        ExecutionGraph {
            version: 1,
            start: "greet".into(),
            nodes: vec![
                node(
                    "greet",
                    NodeKind::Greet {
                        text: "Hello".into(),
                    },
                ),
                node("choose", NodeKind::ChooseActivity),
                node("perform", NodeKind::PerformActivity),
                node(
                    "break",
                    NodeKind::BreakPrompt {
                        text: "Rest".into(),
                    },
                ),
                node("end", NodeKind::End),
            ],
            edges: vec![
                edge("greet", "choose", Guard::Always),
                edge("choose", "end", Guard::PatientStopped),
                edge("choose", "perform", Guard::Always),
                edge(
                    "perform",
                    "break",
                    Guard::All {
                        guards: vec![
                            Guard::ElapsedAtLeast { seconds: 300.0 },
                            Guard::BreakNotTaken,
                            Guard::ElapsedBelow { seconds: 600.0 },
                        ],
                    },
                ),
                edge("perform", "choose", Guard::ElapsedBelow { seconds: 600.0 }),
                edge("perform", "end", Guard::Always),
                edge("break", "choose", Guard::ElapsedBelow { seconds: 600.0 }),
                edge("break", "end", Guard::Always),
            ],
        }
    }

    #[test]
    fn a_time_bounded_session_graph_is_valid() {
        assert_eq!(session_graph().validate(), Ok(()));
    }

    #[test]
    fn an_unguarded_loop_is_refused() {
        let mut g = session_graph();
        g.edges[4].guard = Guard::BreakNotTaken; // perform → choose no longer bounded
        g.edges[6].guard = Guard::BreakTaken;
        assert!(matches!(g.validate(), Err(GraphError::UnguardedLoop(_))));
    }

    #[test]
    fn an_unreachable_end_is_refused() {
        let mut g = session_graph();
        // After the break the session can only keep performing: no way out to `end`.
        g.nodes.push(node("treadmill", NodeKind::PerformActivity));
        g.edges.retain(|e| e.from != "break");
        g.edges.push(edge("break", "treadmill", Guard::Always));
        g.edges.push(edge("treadmill", "treadmill", Guard::Always));
        assert_eq!(
            g.validate(),
            Err(GraphError::NoEndReachable("break".into()))
        );
    }

    #[test]
    fn an_unreachable_node_is_refused() {
        let mut g = session_graph();
        g.nodes
            .push(node("orphan", NodeKind::Farewell { text: "Bye".into() }));
        g.edges.push(edge("orphan", "end", Guard::Always));
        assert_eq!(g.validate(), Err(GraphError::Unreachable("orphan".into())));
    }

    #[test]
    fn a_loop_without_an_activity_is_refused() {
        let mut g = session_graph();
        g.nodes.push(node(
            "nag",
            NodeKind::BreakPrompt {
                text: "Again".into(),
            },
        ));
        g.edges.insert(
            1,
            edge("choose", "nag", Guard::ElapsedBelow { seconds: 10.0 }),
        );
        g.edges.push(edge("nag", "choose", Guard::Always));
        assert!(matches!(
            g.validate(),
            Err(GraphError::LoopWithoutProgress(_))
        ));
    }

    #[test]
    fn a_node_that_can_get_stuck_is_refused() {
        let mut g = session_graph();
        g.edges
            .retain(|e| !(e.from == "break" && e.guard == Guard::Always));
        assert_eq!(g.validate(), Err(GraphError::NoFallback("break".into())));
    }

    #[test]
    fn dangling_and_duplicate_ids_are_refused() {
        let mut g = session_graph();
        g.edges.push(edge("greet", "nowhere", Guard::Always));
        assert!(matches!(g.validate(), Err(GraphError::DanglingEdge { .. })));
        let mut g = session_graph();
        g.nodes.push(node("greet", NodeKind::End));
        assert_eq!(g.validate(), Err(GraphError::DuplicateNode("greet".into())));
    }

    #[test]
    fn next_takes_the_first_edge_whose_guard_holds() {
        let g = session_graph();
        let mut ctx = GuardContext {
            elapsed_s: 310.0,
            activities_done: 3,
            ..Default::default()
        };
        assert_eq!(g.next("perform", &ctx), Some("break"));
        ctx.break_taken = true;
        assert_eq!(g.next("perform", &ctx), Some("choose"));
        ctx.elapsed_s = 600.0;
        assert_eq!(g.next("perform", &ctx), Some("end"));
        ctx.patient_stopped = true;
        assert_eq!(g.next("choose", &ctx), Some("end"));
        assert_eq!(g.next("end", &ctx), None);
    }

    #[test]
    fn the_graph_round_trips_through_json() {
        let g = session_graph();
        let json = serde_json::to_string(&g).unwrap();
        assert!(json.contains(r#""kind":"choose_activity""#), "{json}");
        assert!(json.contains(r#""op":"elapsed_below""#), "{json}");
        let back: ExecutionGraph = serde_json::from_str(&json).unwrap();
        assert_eq!(back, g);
    }
}

//! The execution graph as a BehaviorTree.CPP v4 XML tree (`BTCPP_format="4"`), for robots
//! built on ROS 2, whose executors run behaviour trees rather than our graphs.
//!
//! The translation keeps the graph's meaning exactly (the end-to-end test ticks the exported
//! tree with the real BehaviorTree.CPP and checks it visits the nodes our interpreter visits):
//!
//! - each graph node becomes one custom action whose type is the node's kind (`Greet`,
//!   `PresentAdvice`, `ChooseActivity`, `PerformActivity`, `BreakPrompt`, `Farewell`, `End`)
//!   and whose `name` is the node's id; its words and the ranked options stay in the JSON plan,
//!   where the robot finds them by that id;
//! - the session variables the guards read live on the blackboard (`elapsed_s`,
//!   `activities_done`, `break_taken`, `patient_stopped`), set to their start values by a
//!   `Script` and written by the actions through the ports `TreeNodesModel` declares;
//! - a node's guarded edges, tried in order, become nested `IfThenElse` nodes whose conditions
//!   are the guards as `ScriptCondition`s (BehaviorTree.CPP's own script evaluates them);
//! - a loop (one entry node, one exit target, as the compiler makes them) becomes a `Repeat`
//!   decorator bounded by the loop's activity cap plus one (the iteration that finds the cap
//!   reached still runs its first node), inside a `ForceSuccess`: an iteration ends with
//!   SUCCESS to go round again and with FAILURE to leave the loop. The bound counts iterations:
//!   it agrees with the graph as long as every iteration that goes round performs an activity,
//!   which fails only where a graph performs after the patient stopped (then the agent spins
//!   to its step cap and aborts, and the tree leaves the loop); the compiler makes no such graph.
//!
//! A graph outside that shape (a loop with two entries or two exits, a loop inside a loop) is
//! refused with [`BtError::Unsupported`] rather than translated approximately.
use std::collections::{HashMap, HashSet};
use std::fmt::{self, Write as _};

use crate::graph::{ExecutionGraph, Guard, NodeKind};

/// The `ID` of the exported tree (and its `main_tree_to_execute`).
pub const TREE_ID: &str = "RobotaSession";

/// A loop without a count bound on its edges repeats at most this often (the agent's own step
/// cap, so that the tree never runs longer than the interpreter would).
pub const UNBOUNDED_LOOP_CYCLES: u32 = 10_000;

/// Trees past this many elements are refused (a graph whose branches duplicate explosively).
const MAX_ELEMENTS: usize = 50_000;

/// Why a graph has no behaviour-tree form.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BtError {
    /// The graph's control flow is not one a tree of sequences, branches and bounded loops
    /// expresses exactly.
    Unsupported(String),
}

impl fmt::Display for BtError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BtError::Unsupported(why) => {
                write!(f, "the graph has no BehaviorTree.CPP form: {why}")
            }
        }
    }
}

impl std::error::Error for BtError {}

/// One custom node type: its `ID`, BehaviorTree.CPP category and ports
/// (direction, name, type, default blackboard entry).
pub struct NodeModel {
    /// The type's `ID`.
    pub id: &'static str,
    /// The graph node kind it stands for (`NodeKind`'s JSON name).
    pub kind: &'static str,
    /// What the robot does.
    pub description: &'static str,
    /// Ports: (`input_port` | `output_port` | `inout_port`, name, C++ type, meaning), each
    /// remapped by default to the blackboard entry of its name.
    pub ports: &'static [(&'static str, &'static str, &'static str, &'static str)],
}

/// Every custom node type the export uses, in the order of [`NodeKind`].
pub const NODE_MODELS: &[NodeModel] = &[
    NodeModel {
        id: "Greet",
        kind: "greet",
        description: "Say hello (the node's text in the JSON plan).",
        ports: &[],
    },
    NodeModel {
        id: "PresentAdvice",
        kind: "present_advice",
        description: "Present today's advice (the node's text, else the goal's advice text).",
        ports: &[],
    },
    NodeModel {
        id: "ChooseActivity",
        kind: "choose_activity",
        description: "Offer the ranked options; write the pick to `option`, or set `patient_stopped`.",
        ports: &[
            ("output_port", "option", "std::string", "the option picked"),
            (
                "output_port",
                "patient_stopped",
                "bool",
                "whether the patient chose to stop",
            ),
        ],
    },
    NodeModel {
        id: "PerformActivity",
        kind: "perform_activity",
        description: "Perform `option` with a timer; add its measured seconds to `elapsed_s` and one to `activities_done`.",
        ports: &[
            (
                "input_port",
                "option",
                "std::string",
                "the option to perform",
            ),
            (
                "inout_port",
                "elapsed_s",
                "double",
                "sum of the activities' measured seconds",
            ),
            (
                "inout_port",
                "activities_done",
                "int",
                "activities done this session",
            ),
        ],
    },
    NodeModel {
        id: "BreakPrompt",
        kind: "break_prompt",
        description: "Prompt a break (the node's text); set `break_taken`.",
        ports: &[(
            "output_port",
            "break_taken",
            "bool",
            "whether the break prompt was given",
        )],
    },
    NodeModel {
        id: "Farewell",
        kind: "farewell",
        description: "Say goodbye (the node's text).",
        ports: &[],
    },
    NodeModel {
        id: "End",
        kind: "end",
        description: "The session is over: upload its log.",
        ports: &[],
    },
];

/// The custom node type of a graph node kind.
pub fn node_type(kind: &NodeKind) -> &'static str {
    match kind {
        NodeKind::Greet { .. } => "Greet",
        NodeKind::PresentAdvice { .. } => "PresentAdvice",
        NodeKind::ChooseActivity => "ChooseActivity",
        NodeKind::PerformActivity => "PerformActivity",
        NodeKind::BreakPrompt { .. } => "BreakPrompt",
        NodeKind::Farewell { .. } => "Farewell",
        NodeKind::End => "End",
    }
}

/// A guard as a BehaviorTree.CPP script expression over the blackboard's session variables.
pub fn guard_script(guard: &Guard) -> String {
    match guard {
        Guard::Always => "true".into(),
        Guard::ElapsedAtLeast { seconds } => format!("elapsed_s >= {seconds}"),
        Guard::ElapsedBelow { seconds } => format!("elapsed_s < {seconds}"),
        Guard::ActivitiesBelow { count } => format!("activities_done < {count}"),
        Guard::BreakTaken => "break_taken".into(),
        Guard::BreakNotTaken => "!break_taken".into(),
        Guard::PatientStopped => "patient_stopped".into(),
        Guard::All { guards } if guards.is_empty() => "true".into(),
        Guard::All { guards } => guards
            .iter()
            .map(|g| match g {
                Guard::All { guards } if guards.len() > 1 => format!("({})", guard_script(g)),
                _ => guard_script(g),
            })
            .collect::<Vec<_>>()
            .join(" && "),
    }
}

/// Start values of the session variables (those of [`crate::GuardContext::default`]).
const INIT_SCRIPT: &str =
    "elapsed_s := 0.0; activities_done := 0; break_taken := false; patient_stopped := false";

/// An XML element of the tree.
#[derive(Debug, Clone, PartialEq)]
struct El {
    tag: &'static str,
    attrs: Vec<(&'static str, String)>,
    children: Vec<El>,
}

impl El {
    fn leaf(tag: &'static str) -> El {
        El {
            tag,
            attrs: vec![],
            children: vec![],
        }
    }
    fn with(tag: &'static str, attr: &'static str, value: String) -> El {
        El {
            tag,
            attrs: vec![(attr, value)],
            children: vec![],
        }
    }
    fn parent(tag: &'static str, children: Vec<El>) -> El {
        El {
            tag,
            attrs: vec![],
            children,
        }
    }
    fn condition(guard: &Guard) -> El {
        El::with("ScriptCondition", "code", guard_script(guard))
    }
    /// A list of steps as one child: a `Sequence` unless it is a single step.
    fn seq(mut steps: Vec<El>) -> El {
        if steps.len() == 1 {
            steps.pop().expect("one step")
        } else {
            El::parent("Sequence", steps)
        }
    }
    fn size(&self) -> usize {
        1 + self.children.iter().map(El::size).sum::<usize>()
    }
    fn write(&self, out: &mut String, depth: usize) {
        let pad = "  ".repeat(depth);
        let _ = write!(out, "{pad}<{}", self.tag);
        for (k, v) in &self.attrs {
            let _ = write!(out, " {k}=\"{}\"", escape(v));
        }
        if self.children.is_empty() {
            out.push_str("/>\n");
        } else {
            out.push_str(">\n");
            for c in &self.children {
                c.write(out, depth + 1);
            }
            let _ = writeln!(out, "{pad}</{}>", self.tag);
        }
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A loop of the graph: its entry node, its members and the one node it leaves to.
struct Loop {
    header: usize,
    members: HashSet<usize>,
    exit: usize,
    cycles: u32,
}

struct Translator<'g> {
    graph: &'g ExecutionGraph,
    /// Out-edges per node index as (target, guard), cut after the first `always`.
    out: Vec<Vec<(usize, &'g Guard)>>,
    /// Loops by header.
    loops: HashMap<usize, Loop>,
}

/// The graph as a BehaviorTree.CPP v4 XML document (see the module documentation).
pub fn to_behavior_tree(graph: &ExecutionGraph) -> Result<String, BtError> {
    graph
        .validate()
        .map_err(|e| BtError::Unsupported(e.to_string()))?;
    let t = Translator::new(graph)?;
    let start = t.index(&graph.start);
    let mut steps = vec![El::with("Script", "code", INIT_SCRIPT.into())];
    steps.extend(t.run_from(start, None)?);
    let tree = El {
        tag: "BehaviorTree",
        attrs: vec![("ID", TREE_ID.into())],
        children: vec![El::parent("Sequence", steps)],
    };
    if tree.size() > MAX_ELEMENTS {
        return Err(BtError::Unsupported(format!(
            "its tree would exceed {MAX_ELEMENTS} elements"
        )));
    }
    let mut xml = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        xml,
        "<!-- RobOTA execution graph version {} as a BehaviorTree.CPP v4 tree. Custom actions are \
         named by graph node id: their words and the ranked options are in the JSON plan \
         (GET /api/v1/robot/plan). -->",
        graph.version
    );
    let _ = writeln!(
        xml,
        "<root BTCPP_format=\"4\" main_tree_to_execute=\"{TREE_ID}\">"
    );
    tree.write(&mut xml, 1);
    xml.push_str("  <TreeNodesModel>\n");
    for m in NODE_MODELS {
        let _ = write!(xml, "    <Action ID=\"{}\"", m.id);
        if m.ports.is_empty() {
            xml.push_str("/>\n");
            continue;
        }
        xml.push_str(">\n");
        for (direction, name, ty, meaning) in m.ports {
            let _ = writeln!(
                xml,
                "      <{direction} name=\"{name}\" type=\"{ty}\" default=\"{{{name}}}\">{meaning}</{direction}>"
            );
        }
        xml.push_str("    </Action>\n");
    }
    xml.push_str("  </TreeNodesModel>\n</root>\n");
    Ok(xml)
}

impl<'g> Translator<'g> {
    fn new(graph: &'g ExecutionGraph) -> Result<Translator<'g>, BtError> {
        let index: HashMap<&str, usize> = graph
            .nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (n.id.as_str(), i))
            .collect();
        let n = graph.nodes.len();
        let mut out: Vec<Vec<(usize, &Guard)>> = vec![Vec::new(); n];
        let mut closed = vec![false; n];
        for e in &graph.edges {
            let a = index[e.from.as_str()];
            if closed[a] {
                continue; // never tried: an earlier `always` edge is taken first
            }
            out[a].push((index[e.to.as_str()], &e.guard));
            closed[a] = e.guard == Guard::Always;
        }
        let mut t = Translator {
            graph,
            out,
            loops: HashMap::new(),
        };
        let start = t.index(&graph.start);
        for scc in sccs(&t.targets()) {
            let single = scc.len() == 1 && !t.out[scc[0]].iter().any(|&(b, _)| b == scc[0]);
            if single {
                continue;
            }
            let members: HashSet<usize> = scc.iter().copied().collect();
            let l = t.shape_loop(start, members)?;
            t.loops.insert(l.header, l);
        }
        Ok(t)
    }

    fn index(&self, id: &str) -> usize {
        self.graph
            .nodes
            .iter()
            .position(|n| n.id == id)
            .expect("validated graph")
    }

    fn id(&self, i: usize) -> &str {
        &self.graph.nodes[i].id
    }

    fn targets(&self) -> Vec<Vec<usize>> {
        self.out
            .iter()
            .map(|t| t.iter().map(|&(b, _)| b).collect())
            .collect()
    }

    /// A strongly connected component as a loop with one entry and one exit, or why not.
    fn shape_loop(&self, start: usize, members: HashSet<usize>) -> Result<Loop, BtError> {
        let mut names: Vec<&str> = members.iter().map(|&i| self.id(i)).collect();
        names.sort_unstable();
        let names = names.join(", ");
        let mut entries: HashSet<usize> = HashSet::new();
        let mut exits: HashSet<usize> = HashSet::new();
        if members.contains(&start) {
            entries.insert(start);
        }
        for (a, targets) in self.out.iter().enumerate() {
            for &(b, _) in targets {
                match (members.contains(&a), members.contains(&b)) {
                    (false, true) => {
                        entries.insert(b);
                    }
                    (true, false) => {
                        exits.insert(b);
                    }
                    _ => {}
                }
            }
        }
        if entries.len() != 1 {
            return Err(BtError::Unsupported(format!(
                "the loop through {names} is entered at {} nodes",
                entries.len()
            )));
        }
        if exits.len() != 1 {
            return Err(BtError::Unsupported(format!(
                "the loop through {names} leaves to {} nodes",
                exits.len()
            )));
        }
        let header = *entries.iter().next().expect("one entry");
        let exit = *exits.iter().next().expect("one exit");
        // Without its edges back to the header, the body must be free of cycles.
        let body: Vec<Vec<usize>> = (0..self.out.len())
            .map(|a| {
                if !members.contains(&a) {
                    return vec![];
                }
                self.out[a]
                    .iter()
                    .map(|&(b, _)| b)
                    .filter(|b| members.contains(b) && *b != header)
                    .collect()
            })
            .collect();
        if sccs(&body)
            .iter()
            .any(|c| c.len() > 1 || body[c[0]].contains(&c[0]))
        {
            return Err(BtError::Unsupported(format!(
                "the loop through {names} holds another loop"
            )));
        }
        // A count bound caps the iterations when every way round crosses an edge that has one:
        // an iteration that goes round again has performed an activity, so iteration i crosses
        // its counted edge with at least i - 1 done; one more iteration may start and find the
        // cap reached. Otherwise the loop is bounded by time alone, and so is the tree's.
        let counted = |a: usize, b: usize, g: &Guard| {
            members.contains(&a) && members.contains(&b) && count_bound(g).is_some()
        };
        let mut seen = HashSet::new();
        let mut stack = vec![header];
        let mut uncounted_cycle = false;
        while let Some(a) = stack.pop() {
            for &(b, g) in &self.out[a] {
                if !members.contains(&b) || counted(a, b, g) {
                    continue;
                }
                if b == header {
                    uncounted_cycle = true;
                } else if seen.insert(b) {
                    stack.push(b);
                }
            }
        }
        let cycles = members
            .iter()
            .flat_map(|&a| self.out[a].iter().map(move |&(b, g)| (a, b, g)))
            .filter(|&(a, b, g)| counted(a, b, g))
            .filter_map(|(_, _, g)| count_bound(g))
            .max()
            .filter(|_| !uncounted_cycle)
            .map_or(UNBOUNDED_LOOP_CYCLES, |c| c.saturating_add(1));
        Ok(Loop {
            header,
            members,
            exit,
            cycles,
        })
    }

    /// The steps that run the graph from node `at`, inside `within` (a loop's header) or not.
    fn run_from(&self, at: usize, within: Option<usize>) -> Result<Vec<El>, BtError> {
        if let Some(h) = within {
            let l = &self.loops[&h];
            if at == h {
                return Ok(vec![El::leaf("AlwaysSuccess")]); // round again
            }
            if !l.members.contains(&at) {
                return Ok(vec![El::leaf("AlwaysFailure")]); // leave the loop (to its exit)
            }
            return self.node_steps(at, within);
        }
        if let Some(l) = self.loops.get(&at) {
            let iteration = El::seq(self.node_steps(at, Some(at))?);
            let repeat = El {
                tag: "Repeat",
                attrs: vec![("num_cycles", l.cycles.to_string())],
                children: vec![iteration],
            };
            let mut steps = vec![El::parent("ForceSuccess", vec![repeat])];
            steps.extend(self.run_from(l.exit, None)?);
            return Ok(steps);
        }
        self.node_steps(at, None)
    }

    /// Node `at`'s action followed by its edges as nested branches.
    fn node_steps(&self, at: usize, within: Option<usize>) -> Result<Vec<El>, BtError> {
        let node = &self.graph.nodes[at];
        let action = El::with(node_type(&node.kind), "name", node.id.clone());
        let mut steps = vec![action];
        if !matches!(node.kind, NodeKind::End) {
            steps.extend(self.branches(&self.out[at], within)?);
        }
        Ok(steps)
    }

    fn branches(
        &self,
        edges: &[(usize, &Guard)],
        within: Option<usize>,
    ) -> Result<Vec<El>, BtError> {
        let Some((&(to, guard), rest)) = edges.split_first() else {
            return Ok(vec![]); // cannot happen: validated graphs end non-end nodes with `always`
        };
        if *guard == Guard::Always || rest.is_empty() {
            return self.run_from(to, within);
        }
        let then = El::seq(self.run_from(to, within)?);
        let otherwise = El::seq(self.branches(rest, within)?);
        let success = El::leaf("AlwaysSuccess");
        let failure = El::leaf("AlwaysFailure");
        // "Round again if the guard holds, else leave" is the guard itself.
        if then == success && otherwise == failure {
            return Ok(vec![El::condition(guard)]);
        }
        Ok(vec![El::parent(
            "IfThenElse",
            vec![El::condition(guard), then, otherwise],
        )])
    }
}

/// The activity count a guard requires to be below, if any.
fn count_bound(g: &Guard) -> Option<u32> {
    match g {
        Guard::ActivitiesBelow { count } => Some(*count),
        Guard::All { guards } => guards.iter().filter_map(count_bound).min(),
        _ => None,
    }
}

/// Strongly connected components (Tarjan, iterative).
fn sccs(adj: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let n = adj.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0; n];
    let mut on_stack = vec![false; n];
    let mut stack = vec![];
    let mut out = vec![];
    let mut next = 0;
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        let mut work: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = next;
        low[root] = next;
        next += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut i)) = work.last_mut() {
            if *i < adj[v].len() {
                let w = adj[v][*i];
                *i += 1;
                if index[w] == usize::MAX {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    work.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                work.pop();
                if let Some(&(u, _)) = work.last() {
                    low[u] = low[u].min(low[v]);
                }
                if low[v] == index[v] {
                    let mut c = vec![];
                    while let Some(w) = stack.pop() {
                        on_stack[w] = false;
                        c.push(w);
                        if w == v {
                            break;
                        }
                    }
                    out.push(c);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{Edge, Node};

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
    fn within() -> Guard {
        Guard::All {
            guards: vec![
                Guard::ElapsedBelow { seconds: 600.0 },
                Guard::ActivitiesBelow { count: 200 },
            ],
        }
    }

    /// The server's template (server/src/plan/compile.rs).
    fn session() -> ExecutionGraph {
        ExecutionGraph {
            version: 4,
            start: "greet".into(),
            nodes: vec![
                node("greet", NodeKind::Greet { text: "Hi".into() }),
                node(
                    "advice",
                    NodeKind::PresentAdvice {
                        text: "Sit \"tall\" & <breathe>".into(),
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
                node("farewell", NodeKind::Farewell { text: "Bye".into() }),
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
                            Guard::ElapsedAtLeast { seconds: 300.0 },
                            Guard::BreakNotTaken,
                            within(),
                        ],
                    },
                ),
                edge("perform", "choose", within()),
                edge("perform", "farewell", Guard::Always),
                edge("break", "choose", within()),
                edge("break", "farewell", Guard::Always),
                edge("farewell", "end", Guard::Always),
            ],
        }
    }

    #[test]
    fn the_session_template_becomes_a_bounded_repeat_between_advice_and_farewell() {
        let xml = to_behavior_tree(&session()).unwrap();
        assert!(xml.contains(r#"<root BTCPP_format="4" main_tree_to_execute="RobotaSession">"#));
        let order = [
            r#"<Greet name="greet"/>"#,
            r#"<PresentAdvice name="advice"/>"#,
            r#"<Repeat num_cycles="201">"#,
            r#"<ChooseActivity name="choose"/>"#,
            r#"<ScriptCondition code="patient_stopped"/>"#,
            r#"<PerformActivity name="perform"/>"#,
            r#"<ScriptCondition code="elapsed_s &gt;= 300 &amp;&amp; !break_taken &amp;&amp; (elapsed_s &lt; 600 &amp;&amp; activities_done &lt; 200)"/>"#,
            r#"<BreakPrompt name="break"/>"#,
            r#"<Farewell name="farewell"/>"#,
            r#"<End name="end"/>"#,
        ];
        let mut from = 0;
        for piece in order {
            let at = xml[from..]
                .find(piece)
                .unwrap_or_else(|| panic!("{piece} missing after byte {from} in\n{xml}"));
            from += at + piece.len();
        }
        // One farewell: the loop's exits all lead to it, so it follows the loop once.
        assert_eq!(xml.matches("<Farewell ").count(), 1, "{xml}");
    }

    #[test]
    fn every_custom_node_type_is_declared_with_its_ports() {
        let xml = to_behavior_tree(&session()).unwrap();
        for m in NODE_MODELS {
            assert!(
                xml.contains(&format!("<Action ID=\"{}\"", m.id)),
                "{}",
                m.id
            );
        }
        assert!(
            xml.contains(r#"<inout_port name="elapsed_s" type="double" default="{elapsed_s}">"#)
        );
        assert!(xml.contains(
            r#"<output_port name="patient_stopped" type="bool" default="{patient_stopped}">"#
        ));
    }

    #[test]
    fn a_loop_entered_at_two_nodes_is_refused() {
        let mut g = session();
        // advice may jump straight to perform: the loop has two entries.
        g.edges
            .insert(1, edge("advice", "perform", Guard::BreakTaken));
        assert!(matches!(
            to_behavior_tree(&g),
            Err(BtError::Unsupported(why)) if why.contains("entered at 2 nodes")
        ));
    }

    #[test]
    fn a_graph_without_loops_is_a_sequence_of_branches() {
        let g = ExecutionGraph {
            version: 1,
            start: "greet".into(),
            nodes: vec![
                node("greet", NodeKind::Greet { text: "Hi".into() }),
                node("perform", NodeKind::PerformActivity),
                node("end", NodeKind::End),
            ],
            edges: vec![
                edge("greet", "end", Guard::PatientStopped),
                edge("greet", "perform", Guard::Always),
                edge("perform", "end", Guard::Always),
            ],
        };
        let xml = to_behavior_tree(&g).unwrap();
        assert!(xml.contains("<IfThenElse>"), "{xml}");
        assert!(!xml.contains("<Repeat"), "{xml}");
        assert_eq!(xml.matches("<End ").count(), 2, "{xml}");
    }
}

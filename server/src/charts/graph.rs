//! The compiled execution graph as a diagram: behaviour nodes in a row in the order a session
//! meets them, forward edges as arcs above, edges back (loops) as arcs below, each labelled with
//! its guard in words. Out of a node with several edges the first whose guard holds is taken, so
//! those labels carry their order.
use std::collections::{HashMap, VecDeque};
use std::fmt::Write;

use protocol::{ExecutionGraph, Guard, NodeKind};

use super::{esc, open_svg};

const NODE_W: f64 = 132.0;
const NODE_H: f64 = 54.0;
const PITCH: f64 = 210.0;
const MARGIN: f64 = 24.0;

/// What a node does, in a word or two.
pub fn node_title(kind: &NodeKind) -> &'static str {
    match kind {
        NodeKind::Greet { .. } => "Greet",
        NodeKind::PresentAdvice { .. } => "Present advice",
        NodeKind::ChooseActivity => "Choose activity",
        NodeKind::PerformActivity => "Perform activity",
        NodeKind::BreakPrompt { .. } => "Break prompt",
        NodeKind::Farewell { .. } => "Farewell",
        NodeKind::End => "End",
    }
}

fn minutes(s: f64) -> String {
    if s >= 60.0 && (s % 60.0).abs() < 1e-9 {
        format!("{} min", s / 60.0)
    } else {
        format!("{s:.0} s")
    }
}

/// A guard in words.
pub fn guard_words(g: &Guard) -> String {
    match g {
        Guard::Always => "otherwise".into(),
        Guard::ElapsedAtLeast { seconds } => format!("time ≥ {}", minutes(*seconds)),
        Guard::ElapsedBelow { seconds } => format!("time < {}", minutes(*seconds)),
        Guard::ActivitiesBelow { count } => format!("fewer than {count} activities"),
        Guard::BreakTaken => "break given".into(),
        Guard::BreakNotTaken => "no break yet".into(),
        Guard::PatientStopped => "patient stops".into(),
        Guard::All { guards } => guards
            .iter()
            .map(guard_words)
            .collect::<Vec<_>>()
            .join(" and "),
    }
}

/// A guard in as few words as fit on an arc of the diagram.
pub fn guard_short(g: &Guard) -> String {
    match g {
        Guard::ElapsedAtLeast { seconds } => format!("≥ {}", minutes(*seconds)),
        Guard::ElapsedBelow { seconds } => format!("< {}", minutes(*seconds)),
        Guard::ActivitiesBelow { count } => format!("< {count} activities"),
        Guard::All { guards } => guards
            .iter()
            .map(guard_short)
            .collect::<Vec<_>>()
            .join(" & "),
        other => guard_words(other),
    }
}

/// Nodes in breadth-first order from the start, then any the walk did not reach.
fn order(g: &ExecutionGraph) -> Vec<usize> {
    let index: HashMap<&str, usize> = g
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| (n.id.as_str(), i))
        .collect();
    let mut seen = vec![false; g.nodes.len()];
    let mut out = vec![];
    let mut queue = VecDeque::new();
    if let Some(&s) = index.get(g.start.as_str()) {
        queue.push_back(s);
        seen[s] = true;
    }
    while let Some(i) = queue.pop_front() {
        out.push(i);
        // End nodes last, so the row reads left to right towards the end.
        for e in g.edges.iter().filter(|e| e.from == g.nodes[i].id) {
            if let Some(&j) = index.get(e.to.as_str())
                && !seen[j]
                && !matches!(g.nodes[j].kind, NodeKind::End)
            {
                seen[j] = true;
                queue.push_back(j);
            }
        }
    }
    for (i, n) in g.nodes.iter().enumerate() {
        if !seen[i] && matches!(n.kind, NodeKind::End) {
            seen[i] = true;
            out.push(i);
        }
    }
    out.extend((0..g.nodes.len()).filter(|i| !seen[*i]));
    out
}

/// The graph as an inline `<svg>`.
pub fn graph_diagram(g: &ExecutionGraph) -> String {
    let order = order(g);
    let slot: HashMap<&str, usize> = order
        .iter()
        .enumerate()
        .map(|(pos, &i)| (g.nodes[i].id.as_str(), pos))
        .collect();
    let n = order.len().max(1);
    // Arc heights grow with span; count arcs per side to size the canvas.
    let mut above = 0.0f64;
    let mut below = 0.0f64;
    for e in &g.edges {
        let (Some(&a), Some(&b)) = (slot.get(e.from.as_str()), slot.get(e.to.as_str())) else {
            continue;
        };
        let h = 30.0 + 30.0 * (a.abs_diff(b).max(1) as f64) + 40.0;
        if b > a {
            above = above.max(h);
        } else if b <= a {
            below = below.max(h);
        }
    }
    let w = MARGIN * 2.0 + PITCH * (n as f64 - 1.0) + NODE_W;
    let row_y = MARGIN + above + 22.0;
    let h = row_y + NODE_H + below + MARGIN + 22.0;
    let cx = |pos: usize| MARGIN + NODE_W / 2.0 + PITCH * pos as f64;
    let mid = row_y + NODE_H / 2.0;

    let mut out = String::new();
    open_svg(
        &mut out,
        w,
        h,
        &format!("Execution graph, version {}", g.version),
        &format!(
            "{} behaviour nodes and {} guarded edges, starting at {}",
            g.nodes.len(),
            g.edges.len(),
            g.start
        ),
        "graph-diagram",
    );
    out.push_str(
        r#"<defs><marker id="arrow" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" orient="auto-start-reverse"><path d="M0,0 L10,5 L0,10 z" class="arrowhead"/></marker></defs>"#,
    );
    let mut labels = String::new();
    let mut lanes: HashMap<(bool, usize), usize> = HashMap::new();
    for (k, e) in g.edges.iter().enumerate() {
        let (Some(&a), Some(&b)) = (slot.get(e.from.as_str()), slot.get(e.to.as_str())) else {
            continue;
        };
        let outs: Vec<usize> = g
            .edges
            .iter()
            .enumerate()
            .filter(|(_, x)| x.from == e.from)
            .map(|(i, _)| i)
            .collect();
        let rank = outs.iter().position(|&i| i == k).unwrap_or(0) + 1;
        let words = guard_short(&e.guard);
        let label = if outs.len() > 1 {
            format!("{rank}. {words}")
        } else if matches!(e.guard, Guard::Always) {
            String::new()
        } else {
            words
        };
        let (x1, x2) = (cx(a), cx(b));
        let (path, lx, ly) = if b == a + 1 && label.is_empty() {
            (
                format!(
                    "M{:.1},{mid:.1} L{:.1},{mid:.1}",
                    x1 + NODE_W / 2.0,
                    x2 - NODE_W / 2.0
                ),
                (x1 + x2) / 2.0,
                mid - 8.0,
            )
        } else {
            let span = a.abs_diff(b).max(1) as f64;
            let forward = b > a;
            let lane = lanes.entry((forward, a.abs_diff(b))).or_insert(0usize);
            let lift = 30.0 + 30.0 * span + 20.0 * *lane as f64;
            *lane += 1;
            let (y0, ctrl) = if forward {
                (row_y, row_y - lift * 1.3)
            } else {
                (row_y + NODE_H, row_y + NODE_H + lift * 1.3)
            };
            let (sx, ex) = if a == b {
                (x1 - 24.0, x1 + 24.0)
            } else if forward {
                (x1 + 18.0, x2 - 18.0)
            } else {
                (x1 - 18.0, x2 + 18.0)
            };
            (
                format!("M{sx:.1},{y0:.1} C{sx:.1},{ctrl:.1} {ex:.1},{ctrl:.1} {ex:.1},{y0:.1}"),
                (sx + ex) / 2.0,
                if forward {
                    row_y - lift + 4.0
                } else {
                    row_y + NODE_H + lift + 4.0
                },
            )
        };
        let _ = write!(
            out,
            r#"<path d="{path}" class="edge" marker-end="url(#arrow)"><title>{} → {}: {}</title></path>"#,
            esc(&e.from),
            esc(&e.to),
            esc(&guard_words(&e.guard))
        );
        if !label.is_empty() {
            let tw = 6.4 * label.chars().count() as f64 + 10.0;
            let _ = write!(
                labels,
                r#"<g class="edge-label"><rect x="{:.1}" y="{:.1}" width="{tw:.1}" height="17" rx="3"/><text x="{lx:.1}" y="{:.1}" text-anchor="middle">{}</text></g>"#,
                lx - tw / 2.0,
                ly - 12.5,
                ly,
                esc(&label)
            );
        }
    }
    for (pos, &i) in order.iter().enumerate() {
        let node = &g.nodes[i];
        let x = cx(pos) - NODE_W / 2.0;
        let class = match node.kind {
            NodeKind::End => "node end",
            NodeKind::PerformActivity | NodeKind::ChooseActivity => "node activity",
            _ => "node",
        };
        let start = if node.id == g.start { " start" } else { "" };
        let detail = match &node.kind {
            NodeKind::Greet { text }
            | NodeKind::PresentAdvice { text }
            | NodeKind::BreakPrompt { text }
            | NodeKind::Farewell { text } => text.clone(),
            _ => String::new(),
        };
        let _ = write!(
            out,
            r#"<g class="{class}{start}" data-node="{id}"><rect x="{x:.1}" y="{row_y:.1}" width="{NODE_W}" height="{NODE_H}" rx="8"/><text x="{tx:.1}" y="{t1:.1}" text-anchor="middle" class="node-title">{title}</text><text x="{tx:.1}" y="{t2:.1}" text-anchor="middle" class="node-id">{id}</text>{tip}</g>"#,
            id = esc(&node.id),
            tx = cx(pos),
            t1 = row_y + 23.0,
            t2 = row_y + 41.0,
            title = node_title(&node.kind),
            tip = if detail.is_empty() {
                String::new()
            } else {
                format!("<title>{}</title>", esc(&detail))
            },
        );
    }
    out.push_str(&labels);
    out.push_str("</svg>");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{Edge, Node};

    fn graph() -> ExecutionGraph {
        let node = |id: &str, kind| Node {
            id: id.into(),
            kind,
        };
        let edge = |f: &str, t: &str, guard| Edge {
            from: f.into(),
            to: t.into(),
            guard,
        };
        ExecutionGraph {
            version: 3,
            start: "greet".into(),
            nodes: vec![
                node("end", NodeKind::End),
                node(
                    "greet",
                    NodeKind::Greet {
                        text: "Hello".into(),
                    },
                ),
                node("choose", NodeKind::ChooseActivity),
                node("perform", NodeKind::PerformActivity),
            ],
            edges: vec![
                edge("greet", "choose", Guard::Always),
                edge("choose", "end", Guard::PatientStopped),
                edge("choose", "perform", Guard::Always),
                edge("perform", "choose", Guard::ElapsedBelow { seconds: 600.0 }),
                edge("perform", "end", Guard::Always),
            ],
        }
    }

    #[test]
    fn every_node_and_edge_is_drawn_starting_from_the_start_node() {
        let svg = graph_diagram(&graph());
        assert_eq!(svg.matches("data-node=").count(), 4);
        assert_eq!(svg.matches("class=\"edge\"").count(), 5);
        let greet = svg.find("data-node=\"greet\"").unwrap();
        let end = svg.find("data-node=\"end\"").unwrap();
        assert!(greet < end, "the start comes first, the end last");
    }

    #[test]
    fn guards_read_as_words_with_their_order() {
        let svg = graph_diagram(&graph());
        assert!(svg.contains("1. &lt; 10 min"));
        assert!(svg.contains("2. otherwise"));
        assert!(svg.contains("1. patient stops"));
    }
}

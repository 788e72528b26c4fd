//! The compiled execution graph as a diagram: behaviour nodes in a row in the order a session
//! meets them (farewell after everything that leads to it), forward edges as lanes above, edges
//! back (loops) as lanes below, each labelled with its guard in words. Out of a node with several
//! edges the first whose guard holds is taken, so those labels carry their order. [`layout`]
//! computes every box, line and label, so tests can check the geometry: no label on a line or
//! another label, no two lines touching.
use std::collections::HashMap;
use std::fmt::Write;

use protocol::{ExecutionGraph, Guard, NodeKind};

use super::{esc, open_svg};

const NODE_W: f64 = 132.0;
const NODE_H: f64 = 54.0;
const PITCH: f64 = 180.0;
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

/// The conditions a guard requires, each in as few words as fit on a line of a diagram label
/// (nested "all of" guards flattened: every part must hold).
pub fn guard_parts(g: &Guard) -> Vec<String> {
    match g {
        Guard::ElapsedAtLeast { seconds } => vec![format!("≥ {}", minutes(*seconds))],
        Guard::ElapsedBelow { seconds } => vec![format!("< {}", minutes(*seconds))],
        Guard::ActivitiesBelow { count } => vec![format!("< {count} activities")],
        Guard::All { guards } => guards.iter().flat_map(guard_parts).collect(),
        other => vec![guard_words(other)],
    }
}

/// A rectangle of the diagram (y grows downwards).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

impl Rect {
    /// Whether the two rectangles share any point (touching counts).
    pub fn meets(&self, o: &Rect) -> bool {
        self.x <= o.x + o.w
            && o.x <= self.x + self.w
            && self.y <= o.y + o.h
            && o.y <= self.y + self.h
    }

    /// Whether the two rectangles share interior points (touching does not count).
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x < o.x + o.w && o.x < self.x + self.w && self.y < o.y + o.h && o.y < self.y + self.h
    }

    fn shifted(self, dy: f64) -> Rect {
        Rect {
            y: self.y + dy,
            ..self
        }
    }
}

/// An axis-parallel piece of an edge's line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub a: (f64, f64),
    pub b: (f64, f64),
}

impl Segment {
    /// The segment as a (zero-width or zero-height) rectangle.
    pub fn bounds(&self) -> Rect {
        let (x0, x1) = (self.a.0.min(self.b.0), self.a.0.max(self.b.0));
        let (y0, y1) = (self.a.1.min(self.b.1), self.a.1.max(self.b.1));
        Rect {
            x: x0,
            y: y0,
            w: x1 - x0,
            h: y1 - y0,
        }
    }

    /// Whether two segments touch or cross (both are axis-parallel, so their bounds say it).
    pub fn meets(&self, o: &Segment) -> bool {
        self.bounds().meets(&o.bounds())
    }
}

/// A node's box and its column.
#[derive(Debug, Clone)]
pub struct PlacedNode {
    /// Index into the graph's `nodes`.
    pub node: usize,
    pub slot: usize,
    pub rect: Rect,
}

/// An edge's line (a polyline of axis-parallel segments ending at its target) and its label.
#[derive(Debug, Clone)]
pub struct PlacedEdge {
    /// Index into the graph's `edges`.
    pub edge: usize,
    pub points: Vec<(f64, f64)>,
    pub label: Option<(Rect, Vec<String>)>,
}

impl PlacedEdge {
    pub fn segments(&self) -> Vec<Segment> {
        self.points
            .windows(2)
            .map(|w| Segment { a: w[0], b: w[1] })
            .collect()
    }
}

/// Where everything of a diagram goes.
#[derive(Debug, Clone)]
pub struct Layout {
    pub width: f64,
    pub height: f64,
    pub nodes: Vec<PlacedNode>,
    pub edges: Vec<PlacedEdge>,
}

/// Nodes in the order a session meets them: each node's column is its longest distance from
/// the start along edges that do not loop back (found by a depth-first walk in edge order), so
/// that a node every path reaches late (farewell, end) stands after all that lead to it. Nodes
/// the walk does not reach come last.
fn order(g: &ExecutionGraph) -> Vec<usize> {
    let index: HashMap<&str, usize> = g
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| (n.id.as_str(), i))
        .collect();
    let n = g.nodes.len();
    let out: Vec<Vec<(usize, usize)>> = (0..n)
        .map(|i| {
            g.edges
                .iter()
                .enumerate()
                .filter(|(_, e)| e.from == g.nodes[i].id)
                .filter_map(|(k, e)| Some((k, *index.get(e.to.as_str())?)))
                .collect()
        })
        .collect();
    // Iterative depth-first walk: 0 unseen, 1 on the path, 2 done.
    let mut state = vec![0u8; n];
    let mut back = vec![false; g.edges.len()];
    let mut post = vec![];
    if let Some(&s) = index.get(g.start.as_str()) {
        let mut stack = vec![(s, 0usize)];
        state[s] = 1;
        while let Some(&mut (i, ref mut next)) = stack.last_mut() {
            if let Some(&(k, j)) = out[i].get(*next) {
                *next += 1;
                match state[j] {
                    0 => {
                        state[j] = 1;
                        stack.push((j, 0));
                    }
                    1 => back[k] = true,
                    _ => {}
                }
            } else {
                state[i] = 2;
                post.push(i);
                stack.pop();
            }
        }
    }
    let topo: Vec<usize> = post.iter().rev().copied().collect();
    let mut rank = vec![0usize; n];
    for &i in &topo {
        for &(k, j) in &out[i] {
            if !back[k] {
                rank[j] = rank[j].max(rank[i] + 1);
            }
        }
    }
    let position: HashMap<usize, usize> = topo.iter().enumerate().map(|(p, &i)| (i, p)).collect();
    let mut reached = topo.clone();
    reached.sort_by_key(|i| (rank[*i], position[i]));
    reached.extend((0..n).filter(|i| state[*i] == 0));
    reached
}

/// Gap between an edge's line and its label, and between stacked lines.
const CLEAR: f64 = 4.0;
/// Height of one label line, and the label's padding.
const LINE_H: f64 = 14.0;
/// Estimated width of one character of label text (11 px, proportional): generous, so text
/// stays inside its box.
const CHAR_W: f64 = 6.6;
/// Ports keep this far from a box's corners, so labels centred in a gap never reach them.
const PORT_INSET: f64 = 22.0;
/// Farthest an edge's line goes from the row before the layout gives up looking for room.
const MAX_REACH: f64 = 900.0;

/// An edge's label lines: its rank among the edges out of its node when there are several
/// (the first whose condition holds is taken), then one line per condition.
fn label_lines(g: &ExecutionGraph, k: usize) -> Vec<String> {
    let e = &g.edges[k];
    let outs: Vec<usize> = g
        .edges
        .iter()
        .enumerate()
        .filter(|(_, x)| x.from == e.from)
        .map(|(i, _)| i)
        .collect();
    if outs.len() <= 1 && matches!(e.guard, Guard::Always) {
        return vec![];
    }
    let mut lines = guard_parts(&e.guard);
    if outs.len() > 1 {
        let rank = outs.iter().position(|&i| i == k).unwrap_or(0) + 1;
        lines[0] = format!("{rank}. {}", lines[0]);
    }
    lines
}

fn label_size(lines: &[String]) -> (f64, f64) {
    let chars = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    (
        CHAR_W * chars as f64 + 10.0,
        LINE_H * lines.len() as f64 + 4.0,
    )
}

/// Which side of the row an arc runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Above,
    Below,
}

/// Lays the graph out in one row: boxes in session order; an unlabelled step to the next box is
/// a straight line; every other edge leaves its box upwards (forward) or downwards (back), runs
/// along a lane and enters its target from the same side. Each end gets its own port on the
/// box, outer arcs on outer ports, and lanes are chosen from the shortest arc out, so arcs nest
/// instead of crossing; each label sits just outside its lane in a gap between boxes, where no
/// port is, and every line and label is checked against those already placed.
pub fn layout(g: &ExecutionGraph) -> Layout {
    let order = order(g);
    let slot: HashMap<&str, usize> = order
        .iter()
        .enumerate()
        .map(|(pos, &i)| (g.nodes[i].id.as_str(), pos))
        .collect();
    let cx = |pos: usize| MARGIN + NODE_W / 2.0 + PITCH * pos as f64;
    // Laid out with the row at y = 0..NODE_H, shifted down at the end.
    let (top, bottom, mid) = (0.0, NODE_H, NODE_H / 2.0);
    let nodes: Vec<PlacedNode> = order
        .iter()
        .enumerate()
        .map(|(pos, &i)| PlacedNode {
            node: i,
            slot: pos,
            rect: Rect {
                x: cx(pos) - NODE_W / 2.0,
                y: top,
                w: NODE_W,
                h: NODE_H,
            },
        })
        .collect();

    // Each edge: its ends' slots, label and side (None: a straight step).
    struct Plan {
        k: usize,
        a: usize,
        b: usize,
        lines: Vec<String>,
        side: Option<Side>,
    }
    let plans: Vec<Plan> = g
        .edges
        .iter()
        .enumerate()
        .filter_map(|(k, e)| {
            let (&a, &b) = (slot.get(e.from.as_str())?, slot.get(e.to.as_str())?);
            let lines = label_lines(g, k);
            let side = if b == a + 1 && lines.is_empty() {
                None
            } else if b > a {
                Some(Side::Above)
            } else {
                Some(Side::Below)
            };
            Some(Plan {
                k,
                a,
                b,
                lines,
                side,
            })
        })
        .collect();

    // Ports: on each box and side, ends toward the left on its left part, ends toward the right
    // on its right part, a loop on the box between. Within a part the farthest arc takes the
    // port nearest the middle: it rises highest, and the nearer arcs' lanes run outwards, away
    // from its line, so they never cross it.
    let mut port: HashMap<(usize, bool), f64> = HashMap::new(); // (plan index, is source end)
    for side in [Side::Above, Side::Below] {
        for pos in 0..order.len() {
            // (part, how far toward the other end, edge), plan index, is source
            let mut ends: Vec<((u8, i64, usize), usize, bool)> = vec![];
            for (pi, p) in plans.iter().enumerate() {
                if p.side != Some(side) {
                    continue;
                }
                for (is_source, here, there) in [(true, p.a, p.b), (false, p.b, p.a)] {
                    if here != pos {
                        continue;
                    }
                    let part = match there.cmp(&pos) {
                        std::cmp::Ordering::Less => 0,
                        std::cmp::Ordering::Equal if is_source => 1,
                        std::cmp::Ordering::Equal => 2,
                        std::cmp::Ordering::Greater => 3,
                    };
                    ends.push(((part, -(there as i64), p.k), pi, is_source));
                }
            }
            ends.sort_by_key(|e| e.0);
            let left = ends;
            let lo = cx(pos) - NODE_W / 2.0 + PORT_INSET;
            let hi = cx(pos) + NODE_W / 2.0 - PORT_INSET;
            let n = left.len();
            for (i, (_, pi, is_source)) in left.into_iter().enumerate() {
                let x = if n == 1 {
                    cx(pos)
                } else {
                    lo + (hi - lo) * i as f64 / (n - 1) as f64
                };
                port.insert((pi, is_source), x);
            }
        }
    }

    let boxes: Vec<Rect> = nodes.iter().map(|n| n.rect).collect();
    let mut placed_segments: Vec<(usize, Segment)> = vec![];
    let mut placed_labels: Vec<Rect> = vec![];
    let mut edges: Vec<PlacedEdge> = vec![];

    // Straight steps first: they are fixed.
    for p in plans.iter().filter(|p| p.side.is_none()) {
        let points = vec![(cx(p.a) + NODE_W / 2.0, mid), (cx(p.b) - NODE_W / 2.0, mid)];
        let e = PlacedEdge {
            edge: p.k,
            points,
            label: None,
        };
        placed_segments.extend(e.segments().into_iter().map(|s| (p.k, s)));
        edges.push(e);
    }
    for side in [Side::Above, Side::Below] {
        let mut todo: Vec<usize> = (0..plans.len())
            .filter(|&i| plans[i].side == Some(side))
            .collect();
        todo.sort_by_key(|&i| {
            let p = &plans[i];
            (p.a.abs_diff(p.b), p.a.min(p.b), p.k)
        });
        for (n_done, &pi) in todo.iter().enumerate() {
            let p = &plans[pi];
            let (xa, xb) = (port[&(pi, true)], port[&(pi, false)]);
            // Ports of arcs on this side not placed yet: their lines will rise through them.
            let pending: Vec<f64> = todo[n_done + 1..]
                .iter()
                .flat_map(|&o| [port[&(o, true)], port[&(o, false)]])
                .collect();
            let (edge_y, sign) = match side {
                Side::Above => (top, -1.0),
                Side::Below => (bottom, 1.0),
            };
            let (lw, lh) = label_size(&p.lines);
            let (lo, hi) = (p.a.min(p.b), p.a.max(p.b));
            // Where along its lane the label may sit: the gaps between the columns the arc
            // passes over first (no port is there), then every few pixels along the lane; the
            // middle first. A loop on one box has its label under the box.
            let middle = (cx(lo) + cx(hi)) / 2.0;
            let by_middle = |u: &f64, v: &f64| (u - middle).abs().total_cmp(&(v - middle).abs());
            let mut gaps: Vec<f64> = (lo..hi).map(|gp| (cx(gp) + cx(gp + 1)) / 2.0).collect();
            gaps.sort_by(by_middle);
            let (x0, x1) = (xa.min(xb) + lw / 2.0, xa.max(xb) - lw / 2.0);
            let mut along: Vec<f64> = (0..)
                .map(|i| x0 + 6.0 * f64::from(i))
                .take_while(|x| *x <= x1)
                .collect();
            along.sort_by(by_middle);
            gaps.extend(along);
            if gaps.is_empty() {
                gaps.push(cx(lo));
            }
            let mut chosen = None;
            let mut reach = 24.0;
            while chosen.is_none() && reach <= MAX_REACH {
                let y = edge_y + sign * reach;
                let points = vec![(xa, edge_y), (xa, y), (xb, y), (xb, edge_y)];
                let segs: Vec<Segment> = points
                    .windows(2)
                    .map(|w| Segment { a: w[0], b: w[1] })
                    .collect();
                let lines_clear = segs.iter().all(|s| {
                    placed_segments.iter().all(|(_, o)| !s.meets(o))
                        && placed_labels.iter().all(|l| !s.bounds().meets(l))
                });
                if lines_clear {
                    let label = if p.lines.is_empty() {
                        Some(None)
                    } else {
                        gaps.iter().find_map(|&gx| {
                            let ly = match side {
                                Side::Above => y - CLEAR - lh,
                                Side::Below => y + CLEAR,
                            };
                            let r = Rect {
                                x: gx - lw / 2.0,
                                y: ly,
                                w: lw,
                                h: lh,
                            };
                            let clear = placed_labels.iter().all(|l| !l.meets(&r))
                                && placed_segments.iter().all(|(_, s)| !s.bounds().meets(&r))
                                && segs.iter().all(|s| !s.bounds().meets(&r))
                                && boxes.iter().all(|b| !b.meets(&r))
                                && pending
                                    .iter()
                                    .all(|&x| x < r.x - 2.0 || x > r.x + r.w + 2.0);
                            clear.then_some(Some(r))
                        })
                    };
                    if let Some(label) = label {
                        chosen = Some((points, label));
                    }
                }
                reach += CLEAR;
            }
            // No room within reach (a graph far larger than any compiled one): draw it at the
            // limit rather than not at all.
            let (points, label) = chosen.unwrap_or_else(|| {
                let y = edge_y + sign * MAX_REACH;
                let r = Rect {
                    x: (xa + xb) / 2.0 - lw / 2.0,
                    y: if sign < 0.0 {
                        y - CLEAR - lh
                    } else {
                        y + CLEAR
                    },
                    w: lw,
                    h: lh,
                };
                (
                    vec![(xa, edge_y), (xa, y), (xb, y), (xb, edge_y)],
                    (!p.lines.is_empty()).then_some(r),
                )
            });
            let e = PlacedEdge {
                edge: p.k,
                points,
                label: label.map(|r| (r, p.lines.clone())),
            };
            placed_segments.extend(e.segments().into_iter().map(|s| (p.k, s)));
            if let Some((r, _)) = &e.label {
                placed_labels.push(*r);
            }
            edges.push(e);
        }
    }
    edges.sort_by_key(|e| e.edge);

    // Canvas: everything plus a margin; shift so the top is at the margin.
    let mut min_y = top;
    let mut max_y = bottom;
    let mut max_x = cx(order.len().saturating_sub(1)) + NODE_W / 2.0;
    for e in &edges {
        for &(x, y) in &e.points {
            min_y = min_y.min(y);
            max_y = max_y.max(y);
            max_x = max_x.max(x);
        }
        if let Some((r, _)) = &e.label {
            min_y = min_y.min(r.y);
            max_y = max_y.max(r.y + r.h);
            max_x = max_x.max(r.x + r.w);
        }
    }
    let dy = MARGIN - min_y;
    Layout {
        width: max_x + MARGIN,
        height: max_y - min_y + 2.0 * MARGIN,
        nodes: nodes
            .into_iter()
            .map(|n| PlacedNode {
                rect: n.rect.shifted(dy),
                ..n
            })
            .collect(),
        edges: edges
            .into_iter()
            .map(|e| PlacedEdge {
                points: e.points.iter().map(|&(x, y)| (x, y + dy)).collect(),
                label: e.label.map(|(r, l)| (r.shifted(dy), l)),
                ..e
            })
            .collect(),
    }
}

/// The graph as an inline `<svg>`.
pub fn graph_diagram(g: &ExecutionGraph) -> String {
    let lay = layout(g);
    let mut out = String::new();
    open_svg(
        &mut out,
        lay.width,
        lay.height,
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
    for pe in &lay.edges {
        let e = &g.edges[pe.edge];
        let d: Vec<String> = pe
            .points
            .iter()
            .enumerate()
            .map(|(i, (x, y))| format!("{}{x:.1},{y:.1}", if i == 0 { "M" } else { "L" }))
            .collect();
        let _ = write!(
            out,
            r#"<path d="{}" class="edge" marker-end="url(#arrow)"><title>{} → {}: {}</title></path>"#,
            d.join(" "),
            esc(&e.from),
            esc(&e.to),
            esc(&guard_words(&e.guard))
        );
        if let Some((r, lines)) = &pe.label {
            let _ = write!(
                labels,
                r#"<g class="edge-label"><rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" rx="3"/><text x="{:.1}" y="{:.1}" text-anchor="middle">"#,
                r.x,
                r.y,
                r.w,
                r.h,
                r.x + r.w / 2.0,
                r.y + 2.0
            );
            for line in lines {
                let _ = write!(
                    labels,
                    r#"<tspan x="{:.1}" dy="{LINE_H}">{}</tspan>"#,
                    r.x + r.w / 2.0,
                    esc(line)
                );
            }
            labels.push_str("</text></g>");
        }
    }
    for pn in &lay.nodes {
        let node = &g.nodes[pn.node];
        let r = pn.rect;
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
            r#"<g class="{class}{start}" data-node="{id}"><rect x="{x:.1}" y="{y:.1}" width="{w}" height="{h}" rx="8"/><text x="{tx:.1}" y="{t1:.1}" text-anchor="middle" class="node-title">{title}</text><text x="{tx:.1}" y="{t2:.1}" text-anchor="middle" class="node-id">{id}</text>{tip}</g>"#,
            id = esc(&node.id),
            x = r.x,
            y = r.y,
            w = r.w,
            h = r.h,
            tx = r.x + r.w / 2.0,
            t1 = r.y + 23.0,
            t2 = r.y + 41.0,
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

    fn compiled() -> ExecutionGraph {
        crate::plan::compile::compile(
            &crate::plan::compile::GoalTemplate {
                patient_name: "Ada".into(),
                advice_text: "Keep your back straight.".into(),
                session_length_s: 600.0,
                break_time_s: 300.0,
            },
            4,
        )
        .unwrap()
    }

    /// Every geometric promise of the diagram, for any graph.
    fn assert_clean(g: &ExecutionGraph) {
        let lay = layout(g);
        let labels: Vec<(usize, Rect)> = lay
            .edges
            .iter()
            .filter_map(|e| e.label.as_ref().map(|(r, _)| (e.edge, *r)))
            .collect();
        for (i, (ea, a)) in labels.iter().enumerate() {
            for (eb, b) in &labels[i + 1..] {
                assert!(
                    !a.meets(b),
                    "labels of edges {ea} and {eb} overlap: {a:?} {b:?}"
                );
            }
            for e in &lay.edges {
                for s in e.segments() {
                    assert!(
                        !s.bounds().meets(a),
                        "the label of edge {ea} lies on a line of edge {}: {a:?} {s:?}",
                        e.edge
                    );
                }
            }
            for n in &lay.nodes {
                assert!(
                    !n.rect.meets(a),
                    "the label of edge {ea} covers node {}",
                    n.node
                );
            }
        }
        for (i, e) in lay.edges.iter().enumerate() {
            for o in &lay.edges[i + 1..] {
                for s in e.segments() {
                    for t in o.segments() {
                        assert!(
                            !s.meets(&t),
                            "edges {} and {} touch or cross: {s:?} {t:?}",
                            e.edge,
                            o.edge
                        );
                    }
                }
            }
            for s in e.segments() {
                for n in &lay.nodes {
                    assert!(
                        !n.rect.overlaps(&s.bounds()),
                        "edge {} runs through node {}",
                        e.edge,
                        n.node
                    );
                }
                let b = s.bounds();
                assert!(
                    b.x >= 0.0 && b.y >= 0.0 && b.x + b.w <= lay.width && b.y + b.h <= lay.height
                );
            }
        }
        assert_eq!(lay.edges.len(), g.edges.len(), "every edge is drawn");
    }

    #[test]
    fn the_compiled_graph_has_no_overlapping_labels_or_touching_lines() {
        assert_clean(&compiled());
        assert_clean(&graph());
    }

    #[test]
    fn every_goal_length_and_break_draws_cleanly() {
        for (length, brk) in [
            (300.0, 120.0),
            (750.0, 290.0),
            (1800.0, 1500.0),
            (3600.0, 1799.0),
        ] {
            let g = crate::plan::compile::compile(
                &crate::plan::compile::GoalTemplate {
                    patient_name: "Ada".into(),
                    advice_text: "Stretch.".into(),
                    session_length_s: length,
                    break_time_s: brk,
                },
                1,
            )
            .unwrap();
            assert_clean(&g);
        }
    }

    #[test]
    fn farewell_comes_after_choose_perform_and_break_and_end_last() {
        let g = compiled();
        let lay = layout(&g);
        let slot = |id: &str| {
            lay.nodes
                .iter()
                .find(|n| g.nodes[n.node].id == id)
                .map(|n| n.slot)
                .unwrap()
        };
        let row: Vec<&str> = {
            let mut v: Vec<_> = lay.nodes.iter().collect();
            v.sort_by_key(|n| n.slot);
            v.iter().map(|n| g.nodes[n.node].id.as_str()).collect()
        };
        assert_eq!(
            row,
            [
                "greet", "advice", "choose", "perform", "break", "farewell", "end"
            ]
        );
        assert!(slot("farewell") > slot("choose") && slot("farewell") > slot("perform"));
    }

    #[test]
    fn each_condition_of_a_label_is_a_line_of_its_own() {
        let g = compiled();
        let lay = layout(&g);
        let to_break = g.edges.iter().position(|e| e.to == "break").unwrap();
        let (_, lines) = lay.edges[to_break].label.clone().unwrap();
        assert_eq!(
            lines,
            ["1. ≥ 5 min", "no break yet", "< 10 min", "< 200 activities"]
        );
    }

    #[test]
    fn guards_read_as_words_with_their_order() {
        let svg = graph_diagram(&graph());
        assert!(svg.contains("1. &lt; 10 min"));
        assert!(svg.contains("2. otherwise"));
        assert!(svg.contains("1. patient stops"));
    }
}

//! The approximate group part beyond the exact lattice cap: a beam search over count vectors,
//! keeping the `width` best partial paths of every length (its gap is measured in
//! `tests/planner.rs`).
use super::lattice::{KeyMap, pack};
use super::reward::CountReward;
use crate::features::GAMMA;

/// A beam node: counts, discounted return so far, and how it was reached.
struct BeamNode {
    counts: [u16; 8],
    f: f64,
    parent: u32,
    arm: u8,
}

/// One beam search: the kept nodes of every layer (best first) up to `horizon` steps.
pub(super) struct BeamRun {
    pub(super) horizon: usize,
    layers: Vec<Vec<BeamNode>>,
}

impl BeamRun {
    /// The best return found over exactly `m` steps (−∞ when the beam has no such path).
    pub(super) fn best(&self, m: usize) -> f64 {
        self.layers[m].first().map_or(f64::NEG_INFINITY, |n| n.f)
    }

    /// The arms of the best `m`-step path found, in order.
    pub(super) fn path(&self, m: usize) -> Vec<usize> {
        let mut out = vec![0; m];
        let mut i = 0usize;
        for layer in (1..=m).rev() {
            let n = &self.layers[layer][i];
            out[layer - 1] = n.arm as usize;
            i = n.parent as usize;
        }
        out
    }
}

impl CountReward {
    /// The best paths of every length up to `horizon` from `root`, `width` kept per layer.
    pub(super) fn beam(&self, root: &[u16; 8], horizon: usize, width: usize) -> BeamRun {
        let mut layers: Vec<Vec<BeamNode>> = vec![vec![BeamNode {
            counts: *root,
            f: 0.0,
            parent: 0,
            arm: 0,
        }]];
        let mut disc = 1.0;
        for _ in 0..horizon {
            let prev = layers.last().expect("layer 0 exists");
            let mut next: Vec<BeamNode> = Vec::with_capacity(prev.len() * self.pick.len());
            let mut seen: KeyMap<u128, usize> = KeyMap::default();
            for (pi, node) in prev.iter().enumerate() {
                let base = self.stationary(&node.counts);
                for &d in &self.pick {
                    let mut c = node.counts;
                    c[d] += 1;
                    let f = node.f + disc * self.step_reward_with(&node.counts, d, base);
                    match seen.get(&pack(&c)) {
                        Some(&i) if next[i].f >= f => {}
                        Some(&i) => {
                            next[i] = BeamNode {
                                counts: c,
                                f,
                                parent: pi as u32,
                                arm: d as u8,
                            }
                        }
                        None => {
                            seen.insert(pack(&c), next.len());
                            next.push(BeamNode {
                                counts: c,
                                f,
                                parent: pi as u32,
                                arm: d as u8,
                            });
                        }
                    }
                }
            }
            next.sort_by(|a, b| b.f.total_cmp(&a.f));
            next.truncate(width.max(1));
            layers.push(next);
            disc *= GAMMA;
        }
        BeamRun { horizon, layers }
    }
}

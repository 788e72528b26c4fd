//! One count part of the planner (the groups, or the variants): G(x, m), the best return of
//! exactly m more steps from counts x, from exact tables where the lattice is small enough and a
//! beam beyond; tables rooted at the states asked about, deepened only as far as the bounds
//! require ([`CountPart::bounded`]).
use serde::{Deserialize, Serialize};

use super::beam::BeamRun;
use super::lattice::{KeyMap, lattice_size, pack};
use super::reward::CountReward;
use super::table::ExactTable;
use crate::features::GAMMA;

/// Planner configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlannerOptions {
    /// Largest group count lattice solved exactly (default 500 000 points: exact up to 15
    /// activities of 8 groups, i.e. sessions up to 675 s, which includes the 600 s default).
    pub max_exact_states: usize,
    /// Beam width of the approximate group planner beyond that (default 256).
    pub beam_width: usize,
}

impl Default for PlannerOptions {
    fn default() -> Self {
        PlannerOptions {
            max_exact_states: 500_000,
            beam_width: 256,
        }
    }
}

/// A part of the reward over counts (groups or variants): exact lattice DP or beam.
pub(super) struct CountPart {
    pub(super) reward: CountReward,
    opts: PlannerOptions,
    tables: Vec<ExactTable>,
    beams: KeyMap<u128, BeamRun>,
    pub(super) used_beam: bool,
    /// When no arm has a count term (a = b = c = 0: the first likelihood round, θ = 0), every
    /// step reward is the same at every count, so G(x, m) does not depend on x: `flat[m]`,
    /// computed by the table kernel's own arithmetic (see [`CountReward::flat_values`]).
    pub(super) flat: Option<Vec<f64>>,
}

impl CountPart {
    pub(super) fn new(reward: CountReward, opts: PlannerOptions) -> CountPart {
        CountPart {
            reward,
            opts,
            tables: Vec::new(),
            beams: KeyMap::default(),
            used_beam: false,
            flat: None,
        }
    }

    /// Switches to [`Self::flat`] values up to `max_need` steps when no arm has a count term.
    pub(super) fn with_flat(mut self, max_need: usize) -> CountPart {
        // Only where exact tables would be used anyway, so that no beam answer changes.
        if self.exact_for(max_need) && self.reward.is_flat() {
            self.flat = Some(self.reward.flat_values(max_need));
        }
        self
    }

    pub(super) fn lookup(&self, x: &[u16; 8], need: usize) -> Option<(usize, usize)> {
        for (ti, t) in self.tables.iter().enumerate() {
            let mut delta = [0u16; 8];
            let Some(sum) = self.reward.steps_from(&t.root, x) else {
                continue;
            };
            if sum + need > t.lat.horizon {
                continue;
            }
            for (j, &d) in self.reward.pick.iter().enumerate() {
                delta[j] = x[d] - t.root[d];
            }
            if let Some(p) = t.lat.point(&delta[..self.reward.pick.len()]) {
                return Some((ti, p));
            }
        }
        None
    }

    /// Whether every `need` up to the full session would be solved by an exact table here (the
    /// bounded planning of [`Planner`] applies only then, so that it never replaces a beam).
    pub(super) fn exact_for(&self, need: usize) -> bool {
        let g = self.reward.pick.len();
        g > 0 && lattice_size(g, need) <= self.opts.max_exact_states as f64
    }

    /// The largest m for which an existing table holds the exact values of `x` (0: none; m = 0
    /// is always known, G(x, 0) = 0).
    pub(super) fn coverage(&self, x: &[u16; 8]) -> usize {
        if let Some(f) = &self.flat {
            return f.len() - 1;
        }
        let mut best = 0;
        for t in &self.tables {
            let Some(sum) = self.reward.steps_from(&t.root, x) else {
                continue;
            };
            if sum <= t.lat.horizon {
                best = best.max(t.lat.horizon - sum);
            }
        }
        best
    }

    /// Exact G(x, m) for m = 0..=upto from the tables (which must cover it), into `out`.
    pub(super) fn exact_values(&self, x: &[u16; 8], upto: usize, out: &mut Vec<f64>) {
        out.clear();
        if let Some(f) = &self.flat {
            out.extend_from_slice(&f[..=upto]);
            return;
        }
        out.push(0.0);
        if upto == 0 {
            return;
        }
        let (ti, p) = self.lookup(x, upto).expect("a table covers x");
        let t = &self.tables[ti];
        let first = t.lat.value_index(p, 1);
        let stride = t.lat.value_index(p, upto.min(2)) - first;
        out.extend((0..upto).map(|m| t.w[first + m * stride]));
    }

    /// Builds a table rooted at `x` with this horizon (unless one already covers it).
    pub(super) fn ensure_exact(&mut self, x: &[u16; 8], horizon: usize) {
        if self.lookup(x, horizon).is_some() {
            return;
        }
        if self.tables.len() > 32 {
            self.tables.truncate(1);
        }
        let t = self.reward.build_table(x, horizon);
        self.tables.push(t);
    }

    /// Makes sure `values(x, need)` is answered from a table or a beam rooted at `x` or above it.
    pub(super) fn ensure(&mut self, x: &[u16; 8], need: usize) {
        if self.flat.as_ref().is_some_and(|f| f.len() > need) || self.lookup(x, need).is_some() {
            return;
        }
        let g = self.reward.pick.len();
        if g == 0 || lattice_size(g, need) <= self.opts.max_exact_states as f64 {
            if self.tables.len() > 32 {
                self.tables.truncate(1);
            }
            let t = self.reward.build_table(x, need);
            self.tables.push(t);
        } else if self.beams.get(&pack(x)).is_none_or(|b| b.horizon < need) {
            self.used_beam = true;
            if self.beams.len() > 4096 {
                self.beams.clear();
            }
            let run = self.reward.beam(x, need, self.opts.beam_width);
            self.beams.insert(pack(x), run);
        }
    }

    /// Best return over exactly m = 0..=need more steps from `x`, into `out`.
    pub(super) fn values(&mut self, x: &[u16; 8], need: usize, out: &mut Vec<f64>) {
        out.clear();
        if let Some(f) = self.flat.as_ref().filter(|f| f.len() > need) {
            out.extend_from_slice(&f[..=need]);
            return;
        }
        let mut found = self.lookup(x, need);
        if found.is_none() {
            self.ensure(x, need);
            found = self.lookup(x, need);
        }
        if let Some((ti, p)) = found {
            let t = &self.tables[ti];
            out.push(0.0);
            if need > 0 {
                let first = t.lat.value_index(p, 1);
                let stride = t.lat.value_index(p, need.min(2)) - first;
                out.extend((0..need).map(|m| t.w[first + m * stride]));
            }
        } else {
            let run = &self.beams[&pack(x)];
            out.extend((0..=need).map(|m| run.best(m)));
        }
    }

    /// An optimal sequence of exactly `m` arms (dims) from `x`.
    pub(super) fn path(&mut self, x: &[u16; 8], m: usize) -> Vec<usize> {
        self.ensure(x, m);
        let flat = self.flat.as_ref().is_some_and(|f| f.len() > m);
        if !flat && self.lookup(x, m).is_none() {
            return self.beams[&pack(x)].path(m);
        }
        let mut out = Vec::with_capacity(m);
        let mut cur = *x;
        // G(successor, left − 1): from the flat values, or by walking the table's successor
        // links from x's point (the entries a lookup of each successor would read: a point's
        // values are the same numbers in every table that holds it).
        let mut at = if flat { None } else { self.lookup(x, m) };
        for left in (1..=m).rev() {
            let base = self.reward.stationary(&cur);
            let mut best = (f64::NEG_INFINITY, self.reward.pick[0], 0usize);
            for (j, &d) in self.reward.pick.iter().enumerate() {
                let (rest, q) = match at {
                    None => (self.flat.as_ref().map_or(0.0, |f| f[left - 1]), 0),
                    Some((ti, p)) => {
                        let lat = &self.tables[ti].lat;
                        let layer = lat.layer_of(p);
                        let q = lat.layer_start[layer + 1] + lat.succ_local[p * lat.g + j] as usize;
                        let rest = if left == 1 {
                            0.0
                        } else {
                            let (lo, hi) = (lat.layer_start[layer + 1], lat.layer_start[layer + 2]);
                            self.tables[ti].w
                                [lat.layer_off[layer + 1] + (left - 2) * (hi - lo) + (q - lo)]
                        };
                        (rest, q)
                    }
                };
                let v = self.reward.step_reward_with(&cur, d, base) + GAMMA * rest;
                if v > best.0 {
                    best = (v, d, q);
                }
            }
            out.push(best.1);
            cur[best.1] += 1;
            if let Some((ti, _)) = at {
                at = Some((ti, best.2));
            }
        }
        out
    }

    /// G(y, m) for every y of `ys` (the state `x` itself, or its successors when `succ`) and
    /// m = 0..=need, into `outs`, exact wherever it can matter and −∞ where it cannot.
    ///
    /// The group part is solved exactly only as deep as needed: a table rooted at `x` gives
    /// G(y, m) for m up to its depth, and for deeper m an upper bound
    /// ([`CountReward::tail_bound`], then the finer bounds) plus the continuation K(m) of every pairing in `ks` (W + D,
    /// −∞ where infeasible) must fall short of the best exact m of that pairing (or of
    /// stopping, worth 0); such an m can be neither the maximum nor the argmax of
    /// G + K, so it is set to −∞. Otherwise the table is deepened. The values kept are those
    /// of the full table (same kernel), so every V*, Q* and optimal continuation is exactly
    /// what the full-depth table gives.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn bounded(
        &mut self,
        x: &[u16; 8],
        succ: bool,
        ys: &[[u16; 8]],
        need: usize,
        ks: &[&[f64]],
        outs: &mut [Vec<f64>],
    ) {
        let off = usize::from(succ);
        let mut ub = vec![0.0; need + 1];
        loop {
            let mut fail: Option<(usize, usize)> = None; // (smallest coverage, largest failing m)
            for (y, out) in ys.iter().zip(outs.iter_mut()) {
                let cov = self.coverage(y).min(need);
                self.exact_values(y, cov, out);
                if cov == need {
                    continue;
                }
                self.reward.tail_bound(y, cov, out[cov], need, &mut ub);
                // The largest m not ruled out (0: none), and which m those are.
                let check = |ub: &[f64]| {
                    let (mut worst, mut open) = (0, 0u64);
                    for k in ks {
                        let top = k.len().min(need + 1);
                        let mut best = 0.0f64;
                        for m in 1..top.min(cov + 1) {
                            best = best.max(out[m] + k[m]);
                        }
                        for m in cov + 1..top {
                            let v = ub[m] + k[m];
                            if v.is_finite() && v >= best - 1e-9 * (1.0 + best.abs() + k[m].abs()) {
                                worst = worst.max(m);
                                open |= 1 << m.min(63);
                            }
                        }
                    }
                    (worst, open)
                };
                // Cheapest bound first; the costlier ones only for the m still open.
                let (mut worst, open) = check(&ub);
                if worst > 0 && need < 64 {
                    self.reward.subset_bound(y, open, need, &mut ub);
                    (worst, _) = check(&ub);
                }
                if worst > 0 {
                    self.reward.refined_bound(y, cov, out[cov], need, &mut ub);
                    (worst, _) = check(&ub);
                }
                if worst > 0 {
                    let (c, w) = fail.unwrap_or((cov, worst));
                    fail = Some((c.min(cov), w.max(worst)));
                } else {
                    out.resize(need + 1, f64::NEG_INFINITY);
                }
            }
            let Some((c, w)) = fail else {
                return;
            };
            // Deepen: first to a shallow table, which is cheap (about 1 % of a full one over
            // 8 groups) and often enough away from a session's start; where that is not
            // enough, straight to the largest failing m. Deepening by a few steps at a time
            // cost a session's first state a table of depth 11 (18 % of the full one) before
            // the full one every time in a month of real sessions: the bounds never ruled out
            // the long continuations there.
            let depth = if w <= c + 4 || c > 0 { w } else { 6 }.min(need);
            self.ensure_exact(x, depth + off);
        }
    }
}

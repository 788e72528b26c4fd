//! Exact tables of a count part: G(x, m) for every point x of a count lattice rooted at a state
//! and every m up to the lattice's horizon, filled by the layer-by-layer dynamic programme.
use std::sync::Arc;

use super::buffers::{give_back, take_buffer};
use super::lattice::{Lattice, lattice};
use super::reward::CountReward;
use crate::features::GAMMA;

/// The values of one table: `w[lat.value_index(p, m)]` is G(root + δ_p, m).
pub(super) struct ExactTable {
    pub(super) root: [u16; 8],
    pub(super) lat: Arc<Lattice>,
    pub(super) w: Vec<f64>,
}

impl Drop for ExactTable {
    fn drop(&mut self) {
        give_back(std::mem::take(&mut self.w));
    }
}

impl CountReward {
    /// The exact table of this reward rooted at `root` with this horizon.
    pub(super) fn build_table(&self, root: &[u16; 8], horizon: usize) -> ExactTable {
        let g = self.pick.len();
        let lat = lattice(g.max(1), horizon);
        let mut w = take_buffer(lat.table_len);
        match (self.arms.len(), g) {
            (_, 0) => w.iter_mut().for_each(|v| *v = f64::NEG_INFINITY),
            (8, 1) => self.fill_table::<1, 8>(root, &lat, &mut w),
            (8, 2) => self.fill_table::<2, 8>(root, &lat, &mut w),
            (8, 3) => self.fill_table::<3, 8>(root, &lat, &mut w),
            (8, 4) => self.fill_table::<4, 8>(root, &lat, &mut w),
            (8, 5) => self.fill_table::<5, 8>(root, &lat, &mut w),
            (8, 6) => self.fill_table::<6, 8>(root, &lat, &mut w),
            (8, 7) => self.fill_table::<7, 8>(root, &lat, &mut w),
            (8, 8) => self.fill_table::<8, 8>(root, &lat, &mut w),
            (2, 1) => self.fill_table::<1, 2>(root, &lat, &mut w),
            (2, 2) => self.fill_table::<2, 2>(root, &lat, &mut w),
            (na, g) => unreachable!(
                "count parts have 8 (groups) or 2 (variants) arms, not {na} ({g} picked)"
            ),
        }
        ExactTable {
            root: *root,
            lat,
            w,
        }
    }

    /// w(p, 1) = max_j r_j(p) and w(p, m) = max_j r_j(p) + γ·w(succ_j(p), m − 1).
    ///
    /// Exactly the arithmetic of [`CountReward::stationary`] and [`CountReward::step_reward_with`] and of the
    /// max over arms in arm order (same operations in the same order per value), but laid
    /// out for the machine: per-count terms tabulated once, and every step a pass over all the
    /// points of a layer (structure of arrays, m-major value blocks, precomputed successors).
    pub(super) fn fill_table<const G: usize, const NA: usize>(
        &self,
        root: &[u16; 8],
        lat: &Lattice,
        w: &mut [f64],
    ) {
        let horizon = lat.horizon;
        assert_eq!(self.arms.len(), NA);
        let na = NA;
        // s_i(root_i + n) for every arm, and (2b + c)·(root_j + n) for the picked arms.
        let top = horizon + 1;
        let mut s_tab = vec![0.0f64; na * top];
        for (i, arm) in self.arms.iter().enumerate() {
            for n in 0..top {
                s_tab[i * top + n] = arm.s((root[i] as usize + n) as f64);
            }
        }
        // Where arm i's increment is in a lattice point: its pick slot, or slot 7, which is 0
        // whenever some arm is not picked (then fewer than 8 are).
        let mut src = [7usize; NA];
        for (j, &d) in self.pick.iter().enumerate() {
            src[d] = j;
        }
        let mut lin = vec![0.0f64; G * top];
        let mut fixed = [0.0f64; G];
        for (j, &d) in self.pick.iter().enumerate() {
            let arm = &self.arms[d];
            for n in 0..top {
                lin[j * top + n] = (2.0 * arm.b + arm.c) * (root[d] as usize + n) as f64;
            }
            fixed[j] = arm.fixed();
        }
        // The value of an empty sum, which `Iterator::sum` starts from.
        let init: f64 = std::iter::empty::<f64>().sum();
        for t in (0..horizon).rev() {
            let (lo, hi) = (lat.layer_start[t], lat.layer_start[t + 1]);
            let n = hi - lo;
            let n_next = lat.layer_start[t + 2] - hi;
            let len = horizon - t;
            let (cur, next) = w.split_at_mut(lat.layer_off[t + 1]);
            let blk = &mut cur[lat.layer_off[t]..lat.layer_off[t] + len * n];
            // Per point: Σ_i s_i(x_i) in arm order, the step rewards r_j, m = 1 (no successor:
            // the rest is worth 0), then m ≥ 2 from the next layer's m − 1 blocks.
            let (m1, rest) = blk.split_at_mut(n);
            for (pl, m1p) in m1.iter_mut().enumerate() {
                let p = lo + pl;
                let d = &lat.delta[p];
                let mut base = init;
                for i in 0..NA {
                    base += s_tab[i * top + d[src[i]] as usize];
                }
                let mut r = [0.0f64; G];
                let mut best = f64::NEG_INFINITY;
                for j in 0..G {
                    let v = base + fixed[j] + lin[j * top + d[j] as usize];
                    r[j] = v;
                    // f64::max of finite values (up to the sign of a zero), without NaN checks.
                    best = if v > best { v } else { best };
                }
                *m1p = best;
                if len < 2 {
                    continue;
                }
                let mut sj = [0usize; G];
                for (j, s) in sj.iter_mut().enumerate() {
                    *s = lat.succ_local[p * G + j] as usize;
                }
                for m in 2..=len {
                    let src = &next[(m - 2) * n_next..(m - 1) * n_next];
                    let mut o = r[0] + GAMMA * src[sj[0]];
                    for j in 1..G {
                        let v = r[j] + GAMMA * src[sj[j]];
                        // Exactly `if v > o { o = v }`, without a branch.
                        o = if v > o { v } else { o };
                    }
                    rest[(m - 2) * n + pl] = o;
                }
            }
        }
    }
}

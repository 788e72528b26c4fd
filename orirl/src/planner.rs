//! V* and Q* of the session MDP under a linear reward w·φ.
//!
//! The reward of SPEC §3 splits into a part that depends only on the sequence of groups
//! (`act.group`, X, X2, XX), one only on the sequence of variants (`act.standing`, V, V2, VV) and
//! one only on the sequence of durations (`act.dur`, T). The parts are coupled only by the number
//! of activities m and by the end, which depends on durations alone. So from a state s
//!
//!   V*(s) = max(0, max_m  G(x, m) + W(v, m) + D(elapsed, m))
//!
//! where G, W and D are each part's best discounted return over exactly m more activities
//! (D only over duration sequences that keep the session running until the m-th activity).
//! G and W are exact dynamic programmes over the count lattice of the groups (variants);
//! D is a dynamic programme over elapsed time on the 15 s grid of the representative seconds.
//! When the group lattice would exceed [`PlannerOptions::max_exact_states`] (sessions longer
//! than about 675 s), G falls back to a beam search whose gap the tests measure.
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{
    ACT_DUR, ACT_GROUP, ACT_STANDING, Counts, DurationBucket, GAMMA, Group, N_FEATURES, T, V, V2,
    VV, Variant, X, X2, XX, time_bucket,
};
use crate::lattice::{KeyMap, Lattice, lattice, lattice_size, pack};
use crate::trajectory::planned_feature_sum;

/// Shortest representative activity, seconds: bounds the number of activities left.
const MIN_ACTIVITY_S: f64 = 45.0;
/// Grid of the representative seconds (45, 90, 150, 210 are multiples of 15).
const GRID_S: f64 = 15.0;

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

/// Maximum number of activities that can still start from `elapsed` (each at least 45 s).
pub fn activities_left(elapsed_s: f64, session_length_s: f64) -> usize {
    if elapsed_s >= session_length_s {
        0
    } else {
        ((session_length_s - elapsed_s) / MIN_ACTIVITY_S).ceil() as usize
    }
}

/// One arm of a count part: s(x) = a·x + (b + c)·x² is its per-step "stationary" reward at
/// count x, and picking it from count x earns `act + s(x+1) − s(x) − c·(x+1)` on top of Σ s.
#[derive(Debug, Clone, Copy, Default)]
struct Arm {
    act: f64,
    a: f64,
    b: f64,
    c: f64,
}

impl Arm {
    fn s(&self, x: f64) -> f64 {
        self.a * x + (self.b + self.c) * x * x
    }
}

struct ExactTable {
    root: [u16; 8],
    lat: Arc<Lattice>,
    w: Vec<f64>,
}

thread_local! {
    /// Value-table buffers of dropped tables: inference builds many tables of the same size,
    /// and fresh multi-megabyte allocations cost a page fault per page.
    static BUFFERS: std::cell::RefCell<Vec<Vec<f64>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A buffer of `len` values (contents unspecified).
fn take_buffer(len: usize) -> Vec<f64> {
    // The smallest pooled buffer that is long enough (no refill), else the longest one.
    let mut v = BUFFERS
        .with(|b| {
            let mut b = b.borrow_mut();
            let fit = (0..b.len())
                .filter(|&i| b[i].len() >= len)
                .min_by_key(|&i| b[i].len())
                .or_else(|| (0..b.len()).max_by_key(|&i| b[i].len()));
            fit.map(|i| b.swap_remove(i))
        })
        .unwrap_or_default();
    v.resize(len, 0.0);
    v.truncate(len);
    v
}

impl Drop for ExactTable {
    fn drop(&mut self) {
        let w = std::mem::take(&mut self.w);
        BUFFERS.with(|b| {
            let mut b = b.borrow_mut();
            if b.len() < 8 {
                b.push(w);
            }
        });
    }
}

struct BeamNode {
    counts: [u16; 8],
    f: f64,
    parent: u32,
    arm: u8,
}

struct BeamRun {
    horizon: usize,
    layers: Vec<Vec<BeamNode>>,
}

/// A part of the reward over counts (groups or variants): exact lattice DP or beam.
struct CountPart {
    arms: Vec<Arm>,
    pick: Vec<usize>,
    is_pick: [bool; 8],
    opts: PlannerOptions,
    tables: Vec<ExactTable>,
    beams: KeyMap<u128, BeamRun>,
    used_beam: bool,
    /// When no arm has a count term (a = b = c = 0: the first likelihood round, θ = 0), every
    /// step reward is the same at every count, so G(x, m) does not depend on x: `flat[m]`,
    /// computed by the table kernel's own arithmetic (see [`CountPart::flat_values`]).
    flat: Option<Vec<f64>>,
}

impl CountPart {
    fn new(arms: Vec<Arm>, pick: Vec<usize>, opts: PlannerOptions) -> CountPart {
        let mut is_pick = [false; 8];
        for &d in &pick {
            is_pick[d] = true;
        }
        CountPart {
            arms,
            pick,
            is_pick,
            opts,
            tables: Vec::new(),
            beams: KeyMap::default(),
            used_beam: false,
            flat: None,
        }
    }

    /// Switches to [`Self::flat`] values up to `max_need` steps when no arm has a count term.
    fn with_flat(mut self, max_need: usize) -> CountPart {
        // Only where exact tables would be used anyway, so that no beam answer changes.
        if self.exact_for(max_need)
            && self
                .arms
                .iter()
                .all(|a| a.a == 0.0 && a.b == 0.0 && a.c == 0.0)
        {
            self.flat = Some(self.flat_values(max_need));
        }
        self
    }

    /// G(·, m) for m = 0..=horizon of a part without count terms, by exactly the operations
    /// of [`Self::fill_table`] at any lattice point: s_i(n) = 0·n + (0 + 0)·n² is the same
    /// number at every count n (and so is (2b + c)·n), so every point's step rewards, and by
    /// induction its values, are those computed here at x = 0.
    fn flat_values(&self, horizon: usize) -> Vec<f64> {
        let x = [0u16; 8];
        let base = self.stationary(&x);
        let r: Vec<f64> = self
            .pick
            .iter()
            .map(|&d| self.step_reward_with(&x, d, base))
            .collect();
        let mut out = vec![0.0];
        for m in 1..=horizon {
            let o = if m == 1 {
                r.iter()
                    .fold(f64::NEG_INFINITY, |b, &v| if v > b { v } else { b })
            } else {
                let prev = out[m - 1];
                let mut o = r[0] + GAMMA * prev;
                for &rj in &r[1..] {
                    let v = rj + GAMMA * prev;
                    o = if v > o { v } else { o };
                }
                o
            };
            out.push(o);
        }
        out
    }

    fn stationary(&self, x: &[u16; 8]) -> f64 {
        self.arms.iter().zip(x).map(|(a, &c)| a.s(c as f64)).sum()
    }

    /// Reward of one step along arm `dim` from counts `x`, given Σ s(x) = `base`:
    /// base + act + s(x+1) − s(x) − c·(x+1) = base + (act + a + b) + (2b + c)·x.
    fn step_reward_with(&self, x: &[u16; 8], dim: usize, base: f64) -> f64 {
        let arm = &self.arms[dim];
        base + arm.act + arm.a + arm.b + (2.0 * arm.b + arm.c) * x[dim] as f64
    }

    fn step_reward(&self, x: &[u16; 8], dim: usize) -> f64 {
        self.step_reward_with(x, dim, self.stationary(x))
    }

    /// How many group activities lead from a table's `root` to `x`: `None` when `x` is not
    /// below the root (a count fell, or a group the table does not pick changed).
    fn steps_from(&self, root: &[u16; 8], x: &[u16; 8]) -> Option<usize> {
        let mut sum = 0usize;
        for d in 0..8 {
            let (c, r) = (x[d], root[d]);
            if c < r || (c != r && !self.is_pick[d]) {
                return None;
            }
            sum += (c - r) as usize;
        }
        Some(sum)
    }

    fn lookup(&self, x: &[u16; 8], need: usize) -> Option<(usize, usize)> {
        for (ti, t) in self.tables.iter().enumerate() {
            let mut delta = [0u16; 8];
            let Some(sum) = self.steps_from(&t.root, x) else {
                continue;
            };
            if sum + need > t.lat.horizon {
                continue;
            }
            for (j, &d) in self.pick.iter().enumerate() {
                delta[j] = x[d] - t.root[d];
            }
            if let Some(p) = t.lat.point(&delta[..self.pick.len()]) {
                return Some((ti, p));
            }
        }
        None
    }

    /// Whether every `need` up to the full session would be solved by an exact table here (the
    /// bounded planning of [`Planner`] applies only then, so that it never replaces a beam).
    fn exact_for(&self, need: usize) -> bool {
        let g = self.pick.len();
        g > 0 && lattice_size(g, need) <= self.opts.max_exact_states as f64
    }

    /// The largest m for which an existing table holds the exact values of `x` (0: none; m = 0
    /// is always known, G(x, 0) = 0).
    fn coverage(&self, x: &[u16; 8]) -> usize {
        if let Some(f) = &self.flat {
            return f.len() - 1;
        }
        let mut best = 0;
        for t in &self.tables {
            let Some(sum) = self.steps_from(&t.root, x) else {
                continue;
            };
            if sum <= t.lat.horizon {
                best = best.max(t.lat.horizon - sum);
            }
        }
        best
    }

    /// Exact G(x, m) for m = 0..=upto from the tables (which must cover it), into `out`.
    fn exact_values(&self, x: &[u16; 8], upto: usize, out: &mut Vec<f64>) {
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
    fn ensure_exact(&mut self, x: &[u16; 8], horizon: usize) {
        if self.lookup(x, horizon).is_some() {
            return;
        }
        if self.tables.len() > 32 {
            self.tables.truncate(1);
        }
        let t = self.build_table(x, horizon);
        self.tables.push(t);
    }

    /// Upper bounds on G(x, m) for the m ≤ `to` whose bit is set in `open`, that see how each
    /// pick moves every later step (each `out[m]` is lowered to them, never raised).
    ///
    /// Summing the stationary part by picks, an m-step path from x is worth exactly
    ///   S(x)·(1 − γ^m)/(1 − γ) + Σ over its picks (i, k) at slots τ of γ^τ·u_i(k) − γ^m·v_i(k),
    /// with v = Δs_i(k)/(1 − γ) (the pick raises S at every later slot) and u = P_i(k) + γ·v.
    /// Its picks are m distinct candidates (i, k), k ∈ [x_i, x_i + to); for any m of them the
    /// slots that maximise Σ γ^τ u are those in decreasing u (rearrangement), so the best
    /// m-subset in that order, found by a knapsack-like pass over the candidates sorted by u,
    /// bounds G(x, m). When every arm wears out (2b + c ≤ 0 and b + c ≤ 0) the best subset
    /// takes each arm's picks in order and the bound is G(x, m) itself (up to the slack).
    fn subset_bound(&self, x: &[u16; 8], open: u64, to: usize, out: &mut [f64]) {
        let base = self.stationary(x);
        let mut cand: Vec<(f64, f64, usize)> = Vec::with_capacity(self.pick.len() * to);
        let mut mag = 0.0f64;
        for &d in &self.pick {
            let arm = &self.arms[d];
            for k in 0..to {
                let y = (x[d] as usize + k) as f64;
                let p = arm.act + arm.a + arm.b + (2.0 * arm.b + arm.c) * y;
                let v = (arm.a + (arm.b + arm.c) * (2.0 * y + 1.0)) / (1.0 - GAMMA);
                let u = p + GAMMA * v;
                mag = mag.max(u.abs() + v.abs());
                cand.push((u, v, k));
            }
        }
        cand.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        let mut pw = vec![1.0f64; to + 1];
        for t in 1..=to {
            pw[t] = pw[t - 1] * GAMMA;
        }
        let mut dp = vec![f64::NEG_INFINITY; to + 1];
        for m in (1..=to).filter(|&m| open & (1 << m) != 0) {
            dp.iter_mut().for_each(|v| *v = f64::NEG_INFINITY);
            dp[0] = 0.0;
            // An m-step path picks an arm at most m times: candidates with k ≥ m cannot occur.
            for (n, &(u, v, _)) in cand.iter().filter(|c| c.2 < m).enumerate() {
                // The (t + 1)-th candidate chosen takes slot t; t falls so each is used once.
                for t in (0..m.min(n + 1)).rev() {
                    let val = dp[t] + pw[t] * u - pw[m] * v;
                    if val > dp[t + 1] {
                        dp[t + 1] = val;
                    }
                }
            }
            let g0 = base * (1.0 - pw[m]) / (1.0 - GAMMA);
            let b = g0 + dp[m] + 1e-9 * (1.0 + g0.abs() + 2.0 * m as f64 * mag);
            if b < out[m] {
                out[m] = b;
            }
        }
    }

    /// Tighter upper bounds than [`Self::tail_bound`] (each `out[m]` is lowered to them, never
    /// raised), for m = from + 1 ..= to.
    ///
    /// A step from counts x + n (Σn = τ picks so far) earns S(x) + (S(x + n) − S(x)) + P_j(·).
    /// The picks of any path are distinct candidates (i, k), k ∈ [x_i, x_i + to), so
    /// S(x + n) − S(x) = Σ over the τ picks of Δs_i(k) is at most the sum of the τ largest
    /// candidate Δs, and (rearrangement, γ^τ decreasing) the P_j(k) of picks at slots
    /// τ₀, τ₀ + 1, … are worth at most the largest candidate P values in that order. With τ₀ = 0
    /// this bounds whole paths; with τ₀ = `from` it bounds the steps after an m₀-step prefix
    /// (worth at most G(x, m₀)). Unlike the plain bound, this sees that repeating an arm wears
    /// out its P and that every pick moves S.
    fn refined_bound(&self, x: &[u16; 8], from: usize, g_from: f64, to: usize, out: &mut [f64]) {
        let base = self.stationary(x);
        let mut p_c: Vec<f64> = Vec::with_capacity(self.pick.len() * to);
        let mut d_c: Vec<f64> = Vec::with_capacity(self.pick.len() * to);
        for &d in &self.pick {
            let arm = &self.arms[d];
            for k in 0..to {
                let y = (x[d] as usize + k) as f64;
                p_c.push(arm.act + arm.a + arm.b + (2.0 * arm.b + arm.c) * y);
                d_c.push(arm.a + (arm.b + arm.c) * (2.0 * y + 1.0));
            }
        }
        p_c.sort_unstable_by(|a, b| b.total_cmp(a));
        d_c.sort_unstable_by(|a, b| b.total_cmp(a));
        // S bound at slot τ: base + Σ_{r<τ} d_c[r].
        let mut s_at = Vec::with_capacity(to);
        let mut acc = base;
        for tau in 0..to {
            s_at.push(acc);
            acc += d_c[tau];
        }
        let (mut whole, mut whole_mag) = (0.0f64, 0.0f64);
        let (mut tail, mut tail_mag) = (g_from, g_from.abs());
        let mut disc = 1.0;
        for tau in 0..to {
            let term = disc * (s_at[tau] + p_c[tau]);
            whole += term;
            whole_mag += term.abs() + disc * (s_at[tau].abs() + p_c[tau].abs());
            if tau >= from {
                let term = disc * (s_at[tau] + p_c[tau - from]);
                tail += term;
                tail_mag += term.abs() + disc * (s_at[tau].abs() + p_c[tau - from].abs());
                let m = tau + 1;
                let b = (whole + 1e-9 * (1.0 + whole_mag)).min(tail + 1e-9 * (1.0 + tail_mag));
                if b < out[m] {
                    out[m] = b;
                }
            }
            disc *= GAMMA;
        }
    }

    /// Upper bounds on G(x, m) for m = from + 1 ..= to, given the exact G(x, from) = `g_from`,
    /// into `out[m]` (`out` must be long enough).
    ///
    /// After l more steps from x the counts are x + n with Σn = l, so the step reward there,
    /// ρ_j(x + n) = S(x + n) + P_j(x_j + n_j) with S = Σ_i s_i and
    /// P_j(y) = act + a + b + (2b + c)·y, is at most
    ///   max_j ρ_j(x) + l·(max_i Δs_i(x_i) + max_j (2b_j + c_j)⁺) + 2l(l − 1)·max_i (b_i + c_i)⁺,
    /// since S grows by Σ_i Σ_{k < n_i} Δs_i(x_i + k), Δs_i(y) = s_i(y + 1) − s_i(y) =
    /// a + (b + c)(2y + 1) ≤ Δs_i(x_i) + 2(l − 1)(b + c)⁺ for y < x_i + l, and P_j by at most
    /// n_j·(2b + c)⁺. An m-step path is an m₀-step path (worth at most G(x, m₀)) followed by
    /// steps l = m₀ … m − 1, each bounded so. A relative slack of 1e-9 covers rounding.
    fn tail_bound(&self, x: &[u16; 8], from: usize, g_from: f64, to: usize, out: &mut [f64]) {
        let base = self.stationary(x);
        let (mut rho, mut ds) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let (mut sig, mut beta) = (0.0f64, 0.0f64);
        for &d in &self.pick {
            let arm = &self.arms[d];
            let xd = x[d] as f64;
            rho = rho.max(self.step_reward_with(x, d, base));
            ds = ds.max(arm.a + (arm.b + arm.c) * (2.0 * xd + 1.0));
            sig = sig.max(2.0 * arm.b + arm.c);
            beta = beta.max(arm.b + arm.c);
        }
        let delta = ds + sig;
        let mut disc = GAMMA.powi(from as i32);
        let (mut acc, mut mag) = (g_from, g_from.abs());
        for l in from..to {
            let lf = l as f64;
            let term = disc * (rho + lf * delta + 2.0 * lf * (lf - 1.0) * beta);
            acc += term;
            mag += term.abs();
            out[l + 1] = acc + 1e-9 * (1.0 + mag);
            disc *= GAMMA;
        }
    }

    /// Makes sure `values(x, need)` is answered from a table or a beam rooted at `x` or above it.
    fn ensure(&mut self, x: &[u16; 8], need: usize) {
        if self.flat.as_ref().is_some_and(|f| f.len() > need) || self.lookup(x, need).is_some() {
            return;
        }
        let g = self.pick.len();
        if g == 0 || lattice_size(g, need) <= self.opts.max_exact_states as f64 {
            if self.tables.len() > 32 {
                self.tables.truncate(1);
            }
            let t = self.build_table(x, need);
            self.tables.push(t);
        } else if self.beams.get(&pack(x)).is_none_or(|b| b.horizon < need) {
            self.used_beam = true;
            if self.beams.len() > 4096 {
                self.beams.clear();
            }
            let run = self.beam(x, need);
            self.beams.insert(pack(x), run);
        }
    }

    fn build_table(&self, root: &[u16; 8], horizon: usize) -> ExactTable {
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

    /// The exact lattice DP for `G` picked arms, layer by layer from the top:
    /// w(p, 1) = max_j r_j(p) and w(p, m) = max_j r_j(p) + γ·w(succ_j(p), m − 1).
    ///
    /// Exactly the arithmetic of [`Self::stationary`] and [`Self::step_reward_with`] and of the
    /// max over arms in arm order (same operations in the same order per value), but laid
    /// out for the machine: per-count terms tabulated once, and every step a pass over all the
    /// points of a layer (structure of arrays, m-major value blocks, precomputed successors).
    fn fill_table<const G: usize, const NA: usize>(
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
        let mut parts = [(0.0f64, 0.0f64, 0.0f64); G];
        for (j, &d) in self.pick.iter().enumerate() {
            let arm = &self.arms[d];
            for n in 0..top {
                lin[j * top + n] = (2.0 * arm.b + arm.c) * (root[d] as usize + n) as f64;
            }
            parts[j] = (arm.act, arm.a, arm.b);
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
                    let (act, a, b) = parts[j];
                    let v = base + act + a + b + lin[j * top + d[j] as usize];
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

    fn beam(&self, root: &[u16; 8], horizon: usize) -> BeamRun {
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
            next.truncate(self.opts.beam_width.max(1));
            layers.push(next);
            disc *= GAMMA;
        }
        BeamRun { horizon, layers }
    }

    /// Best return over exactly m = 0..=need more steps from `x`, into `out`.
    fn values(&mut self, x: &[u16; 8], need: usize, out: &mut Vec<f64>) {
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
            out.extend(
                (0..=need).map(|m| run.layers[m].first().map_or(f64::NEG_INFINITY, |n| n.f)),
            );
        }
    }

    /// An optimal sequence of exactly `m` arms (dims) from `x`.
    fn path(&mut self, x: &[u16; 8], m: usize) -> Vec<usize> {
        self.ensure(x, m);
        let flat = self.flat.as_ref().is_some_and(|f| f.len() > m);
        if !flat && self.lookup(x, m).is_none() {
            let run = &self.beams[&pack(x)];
            let mut out = vec![0; m];
            let mut i = 0usize;
            for layer in (1..=m).rev() {
                let n = &run.layers[layer][i];
                out[layer - 1] = n.arm as usize;
                i = n.parent as usize;
            }
            return out;
        }
        let mut out = Vec::with_capacity(m);
        let mut cur = *x;
        // G(successor, left − 1): from the flat values, or by walking the table's successor
        // links from x's point (the entries a lookup of each successor would read: a point's
        // values are the same numbers in every table that holds it).
        let mut at = if flat { None } else { self.lookup(x, m) };
        for left in (1..=m).rev() {
            let base = self.stationary(&cur);
            let mut best = (f64::NEG_INFINITY, self.pick[0], 0usize);
            for (j, &d) in self.pick.iter().enumerate() {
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
                let v = self.step_reward_with(&cur, d, base) + GAMMA * rest;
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
}

/// The duration part on the 15 s grid from one starting elapsed time.
struct DurTable {
    /// `d[k * (need + 1) + m]`: best return of m more activities from elapsed e0 + 15k.
    d: Vec<f64>,
    need: usize,
}

struct DurationPart {
    w_dur: [f64; 4],
    w_t: [f64; 11],
    length: f64,
    tables: KeyMap<u64, DurTable>,
}

impl DurationPart {
    fn step_reward(&self, elapsed: f64, b: DurationBucket) -> f64 {
        self.w_dur[b.index()] + self.w_t[time_bucket(elapsed + b.representative_seconds())]
    }

    fn table(&mut self, e0: f64) -> &DurTable {
        let key = e0.to_bits();
        if !self.tables.contains_key(&key) {
            if self.tables.len() > 4096 {
                self.tables.clear();
            }
            let need = activities_left(e0, self.length);
            let kmax = if e0 >= self.length {
                1
            } else {
                ((self.length - e0) / GRID_S).ceil() as usize + 1
            };
            let stride = need + 1;
            let mut d = vec![f64::NEG_INFINITY; kmax * stride];
            for k in (0..kmax).rev() {
                let e = e0 + GRID_S * k as f64;
                d[k * stride] = 0.0;
                if e >= self.length {
                    continue;
                }
                for m in 1..=need {
                    let mut best = f64::NEG_INFINITY;
                    for b in DurationBucket::ALL {
                        let step = (b.representative_seconds() / GRID_S) as usize;
                        let r = self.step_reward(e, b);
                        let rest = if m == 1 {
                            0.0
                        } else if e + b.representative_seconds() >= self.length || k + step >= kmax
                        {
                            f64::NEG_INFINITY
                        } else {
                            d[(k + step) * stride + m - 1]
                        };
                        best = best.max(r + GAMMA * rest);
                    }
                    d[k * stride + m] = best;
                }
            }
            self.tables.insert(key, DurTable { d, need });
        }
        &self.tables[&key]
    }

    fn values(&mut self, e0: f64, need: usize, out: &mut Vec<f64>) {
        out.clear();
        let t = self.table(e0);
        out.extend((0..=need).map(|m| {
            if m <= t.need {
                t.d[m]
            } else {
                f64::NEG_INFINITY
            }
        }));
    }

    fn path(&mut self, e0: f64, m: usize) -> Vec<DurationBucket> {
        let length = self.length;
        let w_dur = self.w_dur;
        let w_t = self.w_t;
        let t = self.table(e0);
        let stride = t.need + 1;
        let kmax = t.d.len() / stride;
        let mut out = Vec::with_capacity(m);
        let mut k = 0usize;
        for left in (1..=m).rev() {
            let e = e0 + GRID_S * k as f64;
            let mut best = (f64::NEG_INFINITY, DurationBucket::D0);
            for b in DurationBucket::ALL {
                let step = (b.representative_seconds() / GRID_S) as usize;
                let r = w_dur[b.index()] + w_t[time_bucket(e + b.representative_seconds())];
                let rest = if left == 1 {
                    0.0
                } else if e + b.representative_seconds() >= length || k + step >= kmax {
                    f64::NEG_INFINITY
                } else {
                    t.d[(k + step) * stride + left - 1]
                };
                if r + GAMMA * rest > best.0 {
                    best = (r + GAMMA * rest, b);
                }
            }
            out.push(best.1);
            k += (best.1.representative_seconds() / GRID_S) as usize;
        }
        out
    }
}

/// Q* of every (group, variant, bucket) kind of action in one state; `stop` is worth 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QTable {
    /// `q[group][variant][bucket]`; −∞ for kinds the catalogue lacks.
    pub q: [[[f64; 4]; 2]; 8],
}

impl QTable {
    /// Q* of an activity kind.
    pub fn get(&self, g: Group, v: Variant, b: DurationBucket) -> f64 {
        self.q[g.index()][v.index()][b.index()]
    }
}

/// Q* of one action kind and its discounted feature sum ψ (Q* = w·ψ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionFeatures {
    /// Group of the activity.
    pub group: Group,
    /// Variant of the activity.
    pub variant: Variant,
    /// Duration bucket.
    pub bucket: DurationBucket,
    /// Q*(s, a).
    pub q: f64,
    /// φ(s′) + γ·μ*(s′).
    pub psi: [f64; N_FEATURES],
}

/// Immediate part rewards and successor part values of each action kind.
#[derive(Default, Clone)]
struct Successors {
    g: [(f64, Vec<f64>); 8],
    v: [(f64, Vec<f64>); 2],
    d: [(f64, bool, Vec<f64>); 4],
}

impl Successors {
    /// (m, value) of the best continuation after kind (g, v, b); m = 0 means stop after it.
    fn best_future(&self, g: usize, v: usize, b: usize) -> (usize, f64) {
        let (_, done, d) = &self.d[b];
        let mut best = (0, 0.0);
        if !done {
            for m in 1..d.len() {
                let val = self.g[g].1[m] + self.v[v].1[m] + d[m];
                if val > best.1 {
                    best = (m, val);
                }
            }
        }
        best
    }
}

/// Optimal planning for one reward vector, one catalogue and one session length.
pub struct Planner {
    w: [f64; N_FEATURES],
    length: f64,
    groups: CountPart,
    variants: CountPart,
    durations: DurationPart,
    group_ok: [bool; 8],
    variant_ok: [bool; 2],
    bufs: [Vec<f64>; 3],
    /// Solve the group part only as deep as the answer needs (see [`Planner::bounded_groups`]);
    /// off only in tests, which compare against full tables.
    bounded: bool,
    /// Successor data of recent states: the likelihood estimator asks for the Q-table and
    /// then for ψ of every observed state, which need the same successors.
    succ_cache: KeyMap<(u128, u32, u64), Successors>,
}

impl Planner {
    /// A planner for reward `w·φ` (`w` has [`N_FEATURES`] entries). The catalogue must offer
    /// every variant of every group it has (see [`Catalogue::is_product`]).
    pub fn new(
        catalogue: &Catalogue,
        session_length_s: f64,
        w: &[f64],
        opts: PlannerOptions,
    ) -> Result<Planner> {
        if w.len() != N_FEATURES || w.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid(
                "reward",
                format!("needs {N_FEATURES} finite weights"),
            ));
        }
        if !session_length_s.is_finite() || session_length_s <= 0.0 {
            return Err(Error::invalid("session_length_s", "must be positive"));
        }
        if !catalogue.is_product() {
            return Err(Error::invalid(
                "catalogue",
                "every group must offer every variant the catalogue has",
            ));
        }
        let mut wa = [0.0; N_FEATURES];
        wa.copy_from_slice(w);
        let group_arms = (0..8)
            .map(|g| Arm {
                act: wa[ACT_GROUP + g],
                a: wa[X + g],
                b: wa[X2 + g],
                c: wa[XX + g],
            })
            .collect();
        let variant_arms = (0..2)
            .map(|v| Arm {
                act: if v == 0 { wa[ACT_STANDING] } else { 0.0 },
                a: wa[V + v],
                b: wa[V2 + v],
                c: wa[VV + v],
            })
            .collect();
        let mut group_ok = [false; 8];
        for g in catalogue.groups() {
            group_ok[g.index()] = true;
        }
        let mut variant_ok = [false; 2];
        for v in catalogue.variants() {
            variant_ok[v.index()] = true;
        }
        let mut w_dur = [0.0; 4];
        w_dur.copy_from_slice(&wa[ACT_DUR..ACT_DUR + 4]);
        let mut w_t = [0.0; 11];
        w_t.copy_from_slice(&wa[T..T + 11]);
        let max_need = activities_left(0.0, session_length_s);
        Ok(Planner {
            w: wa,
            length: session_length_s,
            groups: CountPart::new(group_arms, (0..8).filter(|&g| group_ok[g]).collect(), opts)
                .with_flat(max_need),
            variants: CountPart::new(
                variant_arms,
                (0..2).filter(|&v| variant_ok[v]).collect(),
                opts,
            )
            .with_flat(max_need),
            durations: DurationPart {
                w_dur,
                w_t,
                length: session_length_s,
                tables: KeyMap::default(),
            },
            group_ok,
            variant_ok,
            bufs: [Vec::new(), Vec::new(), Vec::new()],
            bounded: true,
            succ_cache: KeyMap::default(),
        })
    }

    /// The reward vector.
    pub fn reward(&self) -> &[f64; N_FEATURES] {
        &self.w
    }

    /// Whether every answer so far was exact (no beam search was needed).
    pub fn is_exact(&self) -> bool {
        !self.groups.used_beam && !self.variants.used_beam
    }

    fn v8(v: &[u16; 2]) -> [u16; 8] {
        let mut o = [0u16; 8];
        o[..2].copy_from_slice(v);
        o
    }

    /// Best (m, value) over m ≥ 1 more activities, or (0, 0) when stopping is best.
    fn best_m(&mut self, s: &Counts) -> (usize, f64) {
        let need = activities_left(s.elapsed_s, self.length);
        if need == 0 {
            return (0, 0.0);
        }
        let [g, v, d] = &mut self.bufs;
        self.variants.values(&Self::v8(&s.v), need, v);
        self.durations.values(s.elapsed_s, need, d);
        if self.bounded && self.groups.exact_for(need) {
            let k: Vec<f64> = v.iter().zip(d.iter()).map(|(a, b)| a + b).collect();
            let mut outs = [std::mem::take(g)];
            Self::bounded_groups(
                &mut self.groups,
                &s.x,
                false,
                &[s.x],
                need,
                &[&k],
                &mut outs,
            );
            let [o] = outs;
            *g = o;
        } else {
            self.groups.values(&s.x, need, g);
        }
        let mut best = (0, 0.0);
        for m in 1..=need {
            let val = g[m] + v[m] + d[m];
            if val > best.1 {
                best = (m, val);
            }
        }
        best
    }

    /// V*(s): 0 in a finished session, else the best of stopping and continuing.
    pub fn value(&mut self, s: &Counts) -> f64 {
        self.best_m(s).1
    }

    /// Immediate rewards and successor part values of every action kind from `s`.
    fn successors(&mut self, s: &Counts) -> Successors {
        let key = (
            pack(&s.x),
            s.v[0] as u32 | (s.v[1] as u32) << 16,
            s.elapsed_s.to_bits(),
        );
        if let Some(hit) = self.succ_cache.get(&key) {
            return hit.clone();
        }
        let out = self.compute_successors(s);
        if self.succ_cache.len() >= 1024 {
            self.succ_cache.clear();
        }
        self.succ_cache.insert(key, out.clone());
        out
    }

    fn compute_successors(&mut self, s: &Counts) -> Successors {
        let need0 = activities_left(s.elapsed_s, self.length);
        let bounded = self.bounded && self.groups.exact_for(need0);
        if !bounded {
            self.groups.ensure(&s.x, need0);
        }
        self.variants.ensure(&Self::v8(&s.v), need0);
        let need = activities_left(s.elapsed_s + MIN_ACTIVITY_S, self.length);
        let mut out = Successors::default();
        let gbase = self.groups.stationary(&s.x);
        for g in 0..8 {
            if !self.group_ok[g] {
                continue;
            }
            out.g[g].0 = self.groups.step_reward_with(&s.x, g, gbase);
            if !bounded {
                let mut n = s.x;
                n[g] += 1;
                self.groups.values(&n, need, &mut out.g[g].1);
            }
        }
        let v8 = Self::v8(&s.v);
        for v in 0..2 {
            if !self.variant_ok[v] {
                continue;
            }
            let mut n = v8;
            n[v] += 1;
            self.variants.values(&n, need, &mut out.v[v].1);
            out.v[v].0 = self.variants.step_reward(&v8, v);
        }
        for b in DurationBucket::ALL {
            let e = s.elapsed_s + b.representative_seconds();
            let slot = &mut out.d[b.index()];
            slot.0 = self.durations.step_reward(s.elapsed_s, b);
            slot.1 = e >= self.length;
            if !slot.1 {
                let n = activities_left(e, self.length);
                self.durations.values(e, n, &mut slot.2);
            }
        }
        if bounded {
            // The continuations W + D each (variant, bucket) pairs with the groups' G.
            let mut ks: Vec<Vec<f64>> = Vec::with_capacity(8);
            for v in 0..2 {
                if !self.variant_ok[v] {
                    continue;
                }
                for (_, done, d) in &out.d {
                    if !done {
                        ks.push(d.iter().zip(&out.v[v].1).map(|(d, w)| w + d).collect());
                    }
                }
            }
            let k_refs: Vec<&[f64]> = ks.iter().map(|k| k.as_slice()).collect();
            let ys: Vec<[u16; 8]> = (0..8)
                .filter(|&g| self.group_ok[g])
                .map(|g| {
                    let mut n = s.x;
                    n[g] += 1;
                    n
                })
                .collect();
            let mut outs: Vec<Vec<f64>> = ys.iter().map(|_| Vec::new()).collect();
            Self::bounded_groups(&mut self.groups, &s.x, true, &ys, need, &k_refs, &mut outs);
            let mut it = outs.into_iter();
            for g in 0..8 {
                if self.group_ok[g] {
                    out.g[g].1 = it.next().expect("one per group");
                }
            }
        }
        out
    }

    /// G(y, m) for every y of `ys` (the state `x` itself, or its successors when `succ`) and
    /// m = 0..=need, into `outs`, exact wherever it can matter and −∞ where it cannot.
    ///
    /// The group part is solved exactly only as deep as needed: a table rooted at `x` gives
    /// G(y, m) for m up to its depth, and for deeper m an upper bound
    /// ([`CountPart::tail_bound`]) plus the continuation K(m) of every pairing in `ks` (W + D,
    /// −∞ where infeasible) must fall short of the best exact m of that pairing (or of
    /// stopping, worth 0); such an m can be neither the maximum nor the argmax of
    /// G + K, so it is set to −∞. Otherwise the table is deepened. The values kept are those
    /// of the full table (same kernel), so every V*, Q* and optimal continuation is exactly
    /// what the full-depth table gives.
    #[allow(clippy::too_many_arguments)]
    fn bounded_groups(
        part: &mut CountPart,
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
                let cov = part.coverage(y).min(need);
                part.exact_values(y, cov, out);
                if cov == need {
                    continue;
                }
                part.tail_bound(y, cov, out[cov], need, &mut ub);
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
                    part.subset_bound(y, open, need, &mut ub);
                    (worst, _) = check(&ub);
                }
                if worst > 0 {
                    part.refined_bound(y, cov, out[cov], need, &mut ub);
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
            // Deepen: to the largest failing m when that is near, else by a few steps (each
            // round is deeper, so this ends at the full depth at the latest).
            let depth = if w <= c + 4 { w } else { (c + 4).max(6) }.min(need);
            part.ensure_exact(x, depth + off);
        }
    }

    /// Q* of every action kind in state `s`.
    pub fn q_table(&mut self, s: &Counts) -> QTable {
        let succ = self.successors(s);
        let mut q = [[[f64::NEG_INFINITY; 4]; 2]; 8];
        for g in 0..8 {
            if !self.group_ok[g] {
                continue;
            }
            for v in 0..2 {
                if !self.variant_ok[v] {
                    continue;
                }
                for b in 0..4 {
                    let (_, future) = succ.best_future(g, v, b);
                    q[g][v][b] = succ.g[g].0 + succ.v[v].0 + succ.d[b].0 + GAMMA * future;
                }
            }
        }
        QTable { q }
    }

    /// For every action kind available in `s`: its Q* and ψ = φ(s′) + γ·μ*(s′), the discounted
    /// feature sum of taking it and continuing optimally, so that Q* = w·ψ. These are the
    /// gradients of Q* with respect to w that the likelihood estimator needs.
    pub fn action_features(&mut self, s: &Counts) -> Vec<ActionFeatures> {
        let succ = self.successors(s);
        let mut gpaths: KeyMap<u64, Vec<usize>> = KeyMap::default();
        let mut vpaths: KeyMap<u64, Vec<usize>> = KeyMap::default();
        let mut dpaths: KeyMap<u64, Vec<DurationBucket>> = KeyMap::default();
        let mut out = Vec::with_capacity(64);
        for g in 0..8 {
            if !self.group_ok[g] {
                continue;
            }
            for v in 0..2 {
                if !self.variant_ok[v] {
                    continue;
                }
                for b in DurationBucket::ALL {
                    let (m, future) = succ.best_future(g, v, b.index());
                    let q = succ.g[g].0 + succ.v[v].0 + succ.d[b.index()].0 + GAMMA * future;
                    let (group, variant) = (Group::ALL[g], Variant::ALL[v]);
                    let secs = b.representative_seconds();
                    let next = s.after(group, variant, secs);
                    let mut psi = [0.0; N_FEATURES];
                    crate::features::add_phi(s, group, variant, b, secs, 1.0, &mut psi);
                    if m > 0 {
                        let key = (m as u64) << 8;
                        let gp = gpaths
                            .entry(key | g as u64)
                            .or_insert_with(|| self.groups.path(&next.x, m))
                            .clone();
                        let vp = vpaths
                            .entry(key | v as u64)
                            .or_insert_with(|| self.variants.path(&Self::v8(&next.v), m))
                            .clone();
                        let dp = dpaths
                            .entry(key | b.index() as u64)
                            .or_insert_with(|| self.durations.path(next.elapsed_s, m))
                            .clone();
                        let steps: Vec<_> = (0..m)
                            .map(|i| (Group::ALL[gp[i]], Variant::ALL[vp[i]], dp[i]))
                            .collect();
                        let cont = planned_feature_sum(&steps, &next);
                        for f in 0..N_FEATURES {
                            psi[f] += GAMMA * cont[f];
                        }
                    }
                    out.push(ActionFeatures {
                        group,
                        variant,
                        bucket: b,
                        q,
                        psi,
                    });
                }
            }
        }
        out
    }

    /// An optimal continuation from `s` as (group, variant, bucket) steps (empty: stop now).
    pub fn optimal_steps(&mut self, s: &Counts) -> Vec<(Group, Variant, DurationBucket)> {
        let (m, _) = self.best_m(s);
        if m == 0 {
            return Vec::new();
        }
        let gp = self.groups.path(&s.x, m);
        let vp = self.variants.path(&Self::v8(&s.v), m);
        let dp = self.durations.path(s.elapsed_s, m);
        (0..m)
            .map(|i| (Group::ALL[gp[i]], Variant::ALL[vp[i]], dp[i]))
            .collect()
    }

    /// Discounted feature sum of the optimal continuation from `s` (relative discount from s).
    pub fn optimal_feature_sum(&mut self, s: &Counts) -> [f64; N_FEATURES] {
        let steps = self.optimal_steps(s);
        planned_feature_sum(&steps, s)
    }
}

/// w·μ.
pub fn dot(w: &[f64], mu: &[f64]) -> f64 {
    w.iter().zip(mu).map(|(a, b)| a * b).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::add_phi;

    /// Brute force: enumerate every action sequence (representative seconds).
    fn brute(cat: &Catalogue, length: f64, w: &[f64], s: &Counts) -> f64 {
        if s.elapsed_s >= length {
            return 0.0;
        }
        let mut best = 0.0f64;
        for o in cat.options() {
            for b in DurationBucket::ALL {
                let mut phi = [0.0; N_FEATURES];
                add_phi(
                    s,
                    o.group,
                    o.variant,
                    b,
                    b.representative_seconds(),
                    1.0,
                    &mut phi,
                );
                let n = s.after(o.group, o.variant, b.representative_seconds());
                best = best.max(dot(w, &phi) + GAMMA * brute(cat, length, w, &n));
            }
        }
        best
    }

    fn tiny_catalogue() -> Catalogue {
        use crate::catalogue::OptionSpec;
        Catalogue::new(vec![
            OptionSpec::new("neck.standing", Group::Neck, Variant::Standing),
            OptionSpec::new("neck.non_standing", Group::Neck, Variant::NonStanding),
            OptionSpec::new("back.standing", Group::Back, Variant::Standing),
            OptionSpec::new("back.non_standing", Group::Back, Variant::NonStanding),
        ])
        .unwrap()
    }

    #[test]
    fn value_matches_brute_force_on_a_fixed_reward() {
        let cat = tiny_catalogue();
        let mut w = vec![0.0; N_FEATURES];
        w[ACT_GROUP + 4] = 1.0;
        w[X2 + 4] = -0.3;
        w[ACT_STANDING] = 0.4;
        w[T + 3] = -2.0;
        w[ACT_DUR] = -0.2;
        let mut p = Planner::new(&cat, 240.0, &w, PlannerOptions::default()).unwrap();
        let s = Counts::default();
        let v = p.value(&s);
        assert!((v - brute(&cat, 240.0, &w, &s)).abs() < 1e-9);
        let mu = p.optimal_feature_sum(&s);
        assert!(
            (dot(&w, &mu) - v).abs() < 1e-9,
            "the planned trajectory achieves V*"
        );
    }

    /// The table kernel against the plain recursion over `step_reward`, value for value
    /// (exactly equal, not within a tolerance), for all and for some of the arms.
    #[test]
    fn lattice_table_equals_the_plain_recursion_exactly() {
        fn naive(
            part: &CountPart,
            x: [u16; 8],
            m: usize,
            memo: &mut KeyMap<(u128, usize), f64>,
        ) -> f64 {
            if let Some(&v) = memo.get(&(pack(&x), m)) {
                return v;
            }
            let r: Vec<f64> = part.pick.iter().map(|&d| part.step_reward(&x, d)).collect();
            let v = if m == 1 {
                r.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            } else {
                let mut o = f64::NEG_INFINITY;
                for (j, &d) in part.pick.iter().enumerate() {
                    let mut n = x;
                    n[d] += 1;
                    let v = r[j] + GAMMA * naive(part, n, m - 1, memo);
                    if j == 0 || v > o {
                        o = v;
                    }
                }
                o
            };
            memo.insert((pack(&x), m), v);
            v
        }
        let arms: Vec<Arm> = (0..8)
            .map(|i| {
                let f = i as f64;
                Arm {
                    act: 0.37 * f - 1.1,
                    a: 0.13 * (f * 1.7).sin(),
                    b: -0.05 * f + 0.11,
                    c: 0.07 * (f * 0.9).cos(),
                }
            })
            .collect();
        for (pick, root) in [
            ((0..8).collect::<Vec<_>>(), [0u16; 8]),
            (vec![1, 3, 6], [0, 2, 0, 1, 0, 0, 3, 0]),
            (vec![0, 1], [1, 0, 0, 0, 0, 0, 0, 0]),
        ] {
            let part = CountPart::new(arms.clone(), pick.clone(), PlannerOptions::default());
            let h = if pick.len() == 8 { 6 } else { 9 };
            let t = part.build_table(&root, h);
            let mut memo = KeyMap::default();
            for p in 0..t.lat.delta.len() {
                let layer = t.lat.layer_of(p);
                let mut x = root;
                for (j, &d) in pick.iter().enumerate() {
                    x[d] += t.lat.delta[p][j];
                }
                for m in 1..=h - layer {
                    let want = naive(&part, x, m, &mut memo);
                    assert_eq!(t.w[t.lat.value_index(p, m)], want, "{x:?} m={m}");
                }
            }
        }
    }

    /// A small deterministic generator for the randomised checks.
    struct Lcg(u64);
    impl Lcg {
        fn unit(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.unit()
        }
    }

    fn random_arms(rng: &mut Lcg) -> Vec<Arm> {
        (0..8)
            .map(|_| Arm {
                act: rng.range(-1.5, 1.5),
                a: rng.range(-0.4, 0.4),
                b: rng.range(-0.3, 0.15),
                c: rng.range(-0.3, 0.15),
            })
            .collect()
    }

    /// Without count terms the per-m values equal every point's table values exactly.
    #[test]
    fn flat_values_equal_the_table_exactly() {
        let mut rng = Lcg(3);
        for pick in [(0..8).collect::<Vec<_>>(), vec![1, 4]] {
            let arms: Vec<Arm> = (0..8)
                .map(|i| Arm {
                    act: if i % 3 == 0 {
                        1.0
                    } else {
                        rng.range(-1.0, 1.0)
                    },
                    ..Arm::default()
                })
                .collect();
            let part = CountPart::new(arms, pick.clone(), PlannerOptions::default());
            let flat = part.flat_values(7);
            let mut root = [0u16; 8];
            root[pick[1]] = 2;
            let t = part.build_table(&root, 7);
            for p in 0..t.lat.delta.len() {
                let layer = t.lat.layer_of(p);
                for m in 1..=7 - layer {
                    assert_eq!(t.w[t.lat.value_index(p, m)], flat[m]);
                }
            }
            let flat_part =
                CountPart::new(part.arms.clone(), pick, PlannerOptions::default()).with_flat(7);
            assert!(flat_part.flat.is_some());
        }
    }

    /// The tail bounds are never below the exact value, whatever the anchor depth.
    #[test]
    fn tail_bound_is_an_upper_bound() {
        let mut rng = Lcg(7);
        for case in 0..12 {
            let pick: Vec<usize> = if case % 3 == 2 {
                vec![0, 2, 5]
            } else {
                (0..8).collect()
            };
            let part = CountPart::new(random_arms(&mut rng), pick, PlannerOptions::default());
            let mut root = [0u16; 8];
            if case % 2 == 1 {
                root[part.pick[0]] = 2;
                root[part.pick[1]] = 1;
            }
            let h = if part.pick.len() == 8 { 6 } else { 10 };
            let t = part.build_table(&root, h);
            let mut ub = vec![0.0; h + 1];
            for p in 0..t.lat.delta.len() {
                let layer = t.lat.layer_of(p);
                let left = h - layer;
                let mut x = root;
                for (j, &d) in part.pick.iter().enumerate() {
                    x[d] += t.lat.delta[p][j];
                }
                let g = |m: usize| {
                    if m == 0 {
                        0.0
                    } else {
                        t.w[t.lat.value_index(p, m)]
                    }
                };
                for from in 0..left {
                    part.tail_bound(&x, from, g(from), left, &mut ub);
                    for m in from + 1..=left {
                        assert!(ub[m] >= g(m), "case {case} {x:?} from {from} m {m}");
                    }
                    ub.iter_mut().for_each(|v| *v = f64::INFINITY);
                    part.refined_bound(&x, from, g(from), left, &mut ub);
                    for m in from + 1..=left {
                        assert!(
                            ub[m] >= g(m),
                            "refined: case {case} {x:?} from {from} m {m}"
                        );
                    }
                    ub.iter_mut().for_each(|v| *v = f64::INFINITY);
                    part.subset_bound(&x, !0u64 << (from + 1), left, &mut ub);
                    for m in from + 1..=left {
                        assert!(ub[m] >= g(m), "subset: case {case} {x:?} from {from} m {m}");
                    }
                }
            }
        }
    }

    /// Planning the group part only as deep as needed gives exactly (bit for bit) the values,
    /// Q*, ψ and optimal continuations of the full-depth tables, along random sessions under
    /// random and realistic rewards.
    #[test]
    fn bounded_planning_equals_full_tables_exactly() {
        use crate::simulator::Traits;
        let cat = Catalogue::prehab_rsi();
        let mut rng = Lcg(11);
        let mut rewards: Vec<Vec<f64>> = Vec::new();
        for name in ["back_lover", "variety_seeker", "neck_fan", "average"] {
            let mut w = Traits::preset(name).unwrap().theta().to_vec();
            w[ACT_GROUP + 3] += 1.0;
            rewards.push(w);
        }
        for _ in 0..6 {
            let mut w = vec![0.0; N_FEATURES];
            for (f, v) in w.iter_mut().enumerate() {
                *v = match f {
                    _ if (X2..XX + 8).contains(&f) => rng.range(-0.25, 0.1),
                    _ if (X..X + 8).contains(&f) => rng.range(-0.3, 0.3),
                    _ => rng.range(-1.5, 1.5),
                };
            }
            rewards.push(w);
        }
        rewards.push(vec![0.0; N_FEATURES]);
        for (i, w) in rewards.iter().enumerate() {
            let length = if i % 4 == 3 { 300.0 } else { 600.0 };
            let mut full = Planner::new(&cat, length, w, PlannerOptions::default()).unwrap();
            full.bounded = false;
            let mut fast = Planner::new(&cat, length, w, PlannerOptions::default()).unwrap();
            let mut s = Counts::default();
            loop {
                assert_eq!(fast.value(&s), full.value(&s), "reward {i} {s:?}");
                assert_eq!(fast.q_table(&s), full.q_table(&s), "reward {i} {s:?}");
                assert_eq!(fast.optimal_steps(&s), full.optimal_steps(&s), "reward {i}");
                assert_eq!(
                    fast.action_features(&s),
                    full.action_features(&s),
                    "reward {i}"
                );
                if s.elapsed_s >= length {
                    break;
                }
                let g = Group::ALL[(rng.unit() * 8.0) as usize % 8];
                let v = Variant::ALL[(rng.unit() * 2.0) as usize % 2];
                s = s.after(g, v, rng.range(20.0, 200.0).round());
            }
        }
    }

    #[test]
    fn activities_left_counts_starts_before_the_end() {
        assert_eq!(activities_left(0.0, 600.0), 14);
        assert_eq!(activities_left(15.0, 60.0), 1);
        assert_eq!(activities_left(60.0, 60.0), 0);
    }
}

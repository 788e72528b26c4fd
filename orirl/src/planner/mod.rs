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
//!
//! Parts of the planner, each in its own module:
//! - `reward`: a count part's reward as arms, the arithmetic tables, beam and bounds share;
//! - `lattice`: the count lattices (shared, built once per shape);
//! - `table`: exact tables over a lattice (the layer-by-layer DP kernel);
//! - `buffers`: the per-thread pool of table buffers;
//! - `beam`: the beam search beyond the exact cap;
//! - `bounds`: upper bounds on G that let tables stay shallow;
//! - `count`: a count part (groups or variants): tables, beams and the bounded deepening;
//! - `durations`: the duration part D and [`activities_left`].
mod beam;
mod bounds;
mod buffers;
mod count;
mod durations;
mod lattice;
mod reward;
mod table;
#[cfg(test)]
mod tests;

pub use buffers::release as release_thread_buffers;
pub use count::PlannerOptions;
pub use durations::activities_left;

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{
    ACT_DUR, ACT_GROUP, ACT_STANDING, Counts, DurationBucket, GAMMA, Group, N_FEATURES, T, V, V2,
    VV, Variant, X, X2, XX, add_phi_duration, add_phi_group, add_phi_variant,
};
use crate::trajectory::planned_feature_sum;
use count::CountPart;
use durations::{DurationPart, MIN_ACTIVITY_S};
use lattice::{KeyMap, pack};
use reward::{Arm, CountReward};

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
    /// Solve the group part only as deep as the answer needs (see [`CountPart::bounded`]);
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
            groups: CountPart::new(
                CountReward::new(group_arms, (0..8).filter(|&g| group_ok[g]).collect()),
                opts,
            )
            .with_flat(max_need),
            variants: CountPart::new(
                CountReward::new(variant_arms, (0..2).filter(|&v| variant_ok[v]).collect()),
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
            self.groups
                .bounded(&s.x, false, &[s.x], need, &[&k], &mut outs);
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
        let gbase = self.groups.reward.stationary(&s.x);
        for g in 0..8 {
            if !self.group_ok[g] {
                continue;
            }
            out.g[g].0 = self.groups.reward.step_reward_with(&s.x, g, gbase);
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
            out.v[v].0 = self.variants.reward.step_reward(&v8, v);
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
            self.groups
                .bounded(&s.x, true, &ys, need, &k_refs, &mut outs);
            let mut it = outs.into_iter();
            for g in 0..8 {
                if self.group_ok[g] {
                    out.g[g].1 = it.next().expect("one per group");
                }
            }
        }
        out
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
        // φ(s′) and the continuation's feature sum, part by part: the groups', the variants'
        // and the durations' features each follow from that part's own sequence (see
        // `add_phi`), so each part's sums are computed once per group, variant or bucket (and
        // per length m) rather than for each of the 64 kinds. Every feature gets the same
        // operations in the same order as from `planned_feature_sum` of the whole
        // continuation; the other parts only add zeros.
        let mut phi_g = [[0.0; N_FEATURES]; 8];
        let mut phi_v = [[0.0; N_FEATURES]; 2];
        let mut phi_d = [[0.0; N_FEATURES]; 4];
        for g in Group::ALL {
            add_phi_group(&s.x, g, 1.0, &mut phi_g[g.index()]);
        }
        for v in Variant::ALL {
            add_phi_variant(&s.v, v, 1.0, &mut phi_v[v.index()]);
        }
        for b in DurationBucket::ALL {
            let secs = b.representative_seconds();
            add_phi_duration(s.elapsed_s, b, secs, 1.0, &mut phi_d[b.index()]);
        }
        let mut gsums: KeyMap<u64, [f64; N_FEATURES]> = KeyMap::default();
        let mut vsums: KeyMap<u64, [f64; N_FEATURES]> = KeyMap::default();
        let mut dsums: KeyMap<u64, [f64; N_FEATURES]> = KeyMap::default();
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
                    let next = s.after(group, variant, b.representative_seconds());
                    let mut psi = [0.0; N_FEATURES];
                    let (pg, pv, pd) = (&phi_g[g], &phi_v[v], &phi_d[b.index()]);
                    for f in 0..N_FEATURES {
                        psi[f] += pg[f] + pv[f] + pd[f];
                    }
                    if m > 0 {
                        let key = (m as u64) << 8;
                        let cg = *gsums
                            .entry(key | g as u64)
                            .or_insert_with(|| self.groups_sum(&next.x, m));
                        let cv = *vsums
                            .entry(key | v as u64)
                            .or_insert_with(|| self.variants_sum(&next.v, m));
                        let cd = *dsums
                            .entry(key | b.index() as u64)
                            .or_insert_with(|| self.durations_sum(next.elapsed_s, m));
                        for f in 0..N_FEATURES {
                            psi[f] += GAMMA * (cg[f] + cv[f] + cd[f]);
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

    /// The groups' features of an optimal sequence of exactly `m` groups from counts `x`,
    /// discounted from its first step.
    fn groups_sum(&mut self, x: &[u16; 8], m: usize) -> [f64; N_FEATURES] {
        let mut mu = [0.0; N_FEATURES];
        let (mut x, mut w) = (*x, 1.0);
        for g in self.groups.path(&x, m) {
            add_phi_group(&x, Group::ALL[g], w, &mut mu);
            x[g] = x[g].saturating_add(1);
            w *= GAMMA;
        }
        mu
    }

    /// The variants' features of an optimal sequence of exactly `m` variants from counts `v`.
    fn variants_sum(&mut self, v: &[u16; 2], m: usize) -> [f64; N_FEATURES] {
        let mut mu = [0.0; N_FEATURES];
        let (mut v, mut w) = (*v, 1.0);
        for i in self.variants.path(&Self::v8(&v), m) {
            add_phi_variant(&v, Variant::ALL[i], w, &mut mu);
            v[i] = v[i].saturating_add(1);
            w *= GAMMA;
        }
        mu
    }

    /// The durations' features of an optimal sequence of exactly `m` buckets from `elapsed_s`.
    fn durations_sum(&mut self, elapsed_s: f64, m: usize) -> [f64; N_FEATURES] {
        let mut mu = [0.0; N_FEATURES];
        let (mut e, mut w) = (elapsed_s, 1.0);
        for b in self.durations.path(elapsed_s, m) {
            let secs = b.representative_seconds();
            add_phi_duration(e, b, secs, w, &mut mu);
            e += secs;
            w *= GAMMA;
        }
        mu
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

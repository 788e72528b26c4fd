//! The reward of one count part (the groups, or the variants) as arms: each arm's per-step
//! "stationary" reward s(x) = a·x + (b + c)·x² at count x and the reward of picking it, which
//! the exact tables, the beam and the bounds all compute with exactly this arithmetic.
use crate::features::GAMMA;

/// One arm of a count part: s(x) = a·x + (b + c)·x² is its per-step "stationary" reward at
/// count x, and picking it from count x earns `act + s(x+1) − s(x) − c·(x+1)` on top of Σ s.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Arm {
    pub(super) act: f64,
    pub(super) a: f64,
    pub(super) b: f64,
    pub(super) c: f64,
}

impl Arm {
    #[inline]
    pub(super) fn s(&self, x: f64) -> f64 {
        self.a * x + (self.b + self.c) * x * x
    }

    /// The part of a step's reward that does not depend on the count: act + a + b.
    #[inline]
    pub(super) fn fixed(&self) -> f64 {
        self.act + self.a + self.b
    }
}

/// The arms of a count part and which of them the catalogue offers (the picks).
pub(super) struct CountReward {
    pub(super) arms: Vec<Arm>,
    pub(super) pick: Vec<usize>,
    pub(super) is_pick: [bool; 8],
}

impl CountReward {
    pub(super) fn new(arms: Vec<Arm>, pick: Vec<usize>) -> CountReward {
        let mut is_pick = [false; 8];
        for &d in &pick {
            is_pick[d] = true;
        }
        CountReward {
            arms,
            pick,
            is_pick,
        }
    }

    /// Whether no arm has a count term (a = b = c = 0: the first likelihood round, θ = 0).
    pub(super) fn is_flat(&self) -> bool {
        self.arms
            .iter()
            .all(|a| a.a == 0.0 && a.b == 0.0 && a.c == 0.0)
    }

    /// G(·, m) for m = 0..=horizon of a part without count terms, by exactly the operations
    /// of [`CountReward::fill_table`] at any lattice point: s_i(n) = 0·n + (0 + 0)·n² is the same
    /// number at every count n (and so is (2b + c)·n), so every point's step rewards, and by
    /// induction its values, are those computed here at x = 0.
    pub(super) fn flat_values(&self, horizon: usize) -> Vec<f64> {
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

    #[inline]
    pub(super) fn stationary(&self, x: &[u16; 8]) -> f64 {
        self.arms.iter().zip(x).map(|(a, &c)| a.s(c as f64)).sum()
    }

    /// Reward of one step along arm `dim` from counts `x`, given Σ s(x) = `base`:
    /// base + act + s(x+1) − s(x) − c·(x+1) = base + (act + a + b) + (2b + c)·x, with the
    /// count-free part (act + a + b) added as one number, which the table kernel computes once
    /// per arm rather than three additions per point.
    #[inline]
    pub(super) fn step_reward_with(&self, x: &[u16; 8], dim: usize, base: f64) -> f64 {
        let arm = &self.arms[dim];
        base + arm.fixed() + (2.0 * arm.b + arm.c) * x[dim] as f64
    }

    #[inline]
    pub(super) fn step_reward(&self, x: &[u16; 8], dim: usize) -> f64 {
        self.step_reward_with(x, dim, self.stationary(x))
    }

    /// How many group activities lead from a table's `root` to `x`: `None` when `x` is not
    /// below the root (a count fell, or a group the table does not pick changed).
    #[inline]
    pub(super) fn steps_from(&self, root: &[u16; 8], x: &[u16; 8]) -> Option<usize> {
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
}

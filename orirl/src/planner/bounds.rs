//! Upper bounds on G(x, m), the best return of exactly m more count-part steps from x, which let
//! the planner solve the group part only as deep as the answer needs (proofs beside each bound;
//! each keeps a 1e-9 relative slack for rounding). Cheapest first: [`CountReward::tail_bound`],
//! [`CountReward::subset_bound`], [`CountReward::refined_bound`].
use super::reward::CountReward;
use crate::features::GAMMA;

impl CountReward {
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
    pub(super) fn subset_bound(&self, x: &[u16; 8], open: u64, to: usize, out: &mut [f64]) {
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
    pub(super) fn refined_bound(
        &self,
        x: &[u16; 8],
        from: usize,
        g_from: f64,
        to: usize,
        out: &mut [f64],
    ) {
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
    pub(super) fn tail_bound(
        &self,
        x: &[u16; 8],
        from: usize,
        g_from: f64,
        to: usize,
        out: &mut [f64],
    ) {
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
}

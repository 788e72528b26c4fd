//! The multinomial-logit objective of the likelihood estimator: each observed choice is a
//! choice among action kinds with utility θ′·ψ′_j + k_i·r_j (plus the log number of options of the
//! kind); the objective is the negative log-likelihood plus a ridge over z = [θ′, K], with its
//! gradient and, for Newton's method, its Hessian.
use crate::features::N_FEATURES;
use crate::planner::{ActionFeatures, dot};

/// One observed choice for the likelihood estimator: ψ of every kind (scaled), R_i·ψ, and the
/// observed kind. Utility of kind j is θ′·ψ′_j + k_i·r_j.
pub(crate) struct MnlChoice {
    pub task: usize,
    pub r: Vec<f64>,
    pub log_mult: Vec<f64>,
    pub obs: usize,
    /// ψ′ of kinds 4b … 4b + 3 interleaved by feature (`psi4[b][f][l]` = ψ′_{4b+l}[f]), so the
    /// four sums of a block read one contiguous group of four per feature.
    psi4: Vec<[[Psi; 4]; N_FEATURES]>,
    /// ψ′ of the kinds after the last whole block of four. ψ′ is stored once, in [`Psi`]
    /// precision (it is most of a job's memory: ~7.5 MB for 520 choices × 65 kinds);
    /// [`MnlChoice::psi`] reads one kind.
    tail: Vec<[Psi; N_FEATURES]>,
}

/// How ψ′ is stored: single precision, every sum over it in double. ψ′ is a feature count
/// discounted and divided by its block's scale (of order 1); its seventh digit moves a
/// choice's utility by about 1e-7, far below anything the fits resolve (their tolerances are
/// 1e-5 and more), and halves the memory the fit's data (two rounds' of them at a time when
/// the kept round's are handed on, see `laplace::ModelChoices`) and every pass over them take.
type Psi = f32;

impl MnlChoice {
    pub fn new(
        task: usize,
        psi: Vec<[f64; N_FEATURES]>,
        r: Vec<f64>,
        log_mult: Vec<f64>,
        obs: usize,
    ) -> MnlChoice {
        let blocks = psi.chunks_exact(4);
        let tail = blocks
            .remainder()
            .iter()
            .map(|p| p.map(|v| v as Psi))
            .collect();
        let psi4 = blocks
            .map(|c| {
                let mut b = [[0.0; 4]; N_FEATURES];
                for (f, v) in b.iter_mut().enumerate() {
                    *v = [c[0][f], c[1][f], c[2][f], c[3][f]].map(|x| x as Psi);
                }
                b
            })
            .collect();
        MnlChoice {
            task,
            r,
            log_mult,
            obs,
            psi4,
            tail,
        }
    }

    /// The choice of task `task` among the action kinds `af` and stop (last), `observed` the
    /// index of the kind chosen: ψ′ = ψ / `scale`, r = `reward`·ψ, and `log_mult` (the log
    /// number of options of each kind, stop's last). One definition for the fit's refit data
    /// and the posterior's, which the fit hands on to it (`laplace::ModelChoices`) in place
    /// of its own: the two must agree bit for bit.
    pub fn of_features(
        task: usize,
        af: &[ActionFeatures],
        reward: &[f64; N_FEATURES],
        scale: &[f64; N_FEATURES],
        log_mult: Vec<f64>,
        observed: usize,
    ) -> MnlChoice {
        let mut psi: Vec<[f64; N_FEATURES]> = af
            .iter()
            .map(|a| std::array::from_fn(|f| a.psi[f] / scale[f]))
            .collect();
        let mut r: Vec<f64> = af.iter().map(|a| dot(reward, &a.psi)).collect();
        psi.push([0.0; N_FEATURES]);
        r.push(0.0);
        MnlChoice::new(task, psi, r, log_mult, observed)
    }

    /// Number of kinds.
    pub fn kinds(&self) -> usize {
        4 * self.psi4.len() + self.tail.len()
    }

    /// ψ′ of kind `j`.
    pub fn psi(&self, j: usize) -> [f64; N_FEATURES] {
        let (b, l) = (j / 4, j % 4);
        match self.psi4.get(b) {
            Some(blk) => std::array::from_fn(|f| f64::from(blk[f][l])),
            None => self.tail[j - 4 * self.psi4.len()].map(f64::from),
        }
    }
}

/// Negative log-likelihood plus ridge, and its gradient, over z = [θ′, K].
pub(crate) fn mnl_objective(
    data: &[MnlChoice],
    n_tasks: usize,
    ridge: f64,
    z: &[f64],
    grad: &mut [f64],
) -> f64 {
    grad.iter_mut().for_each(|g| *g = 0.0);
    let mut f = 0.0;
    let mut u = Vec::new();
    let mut e = Vec::new();
    let th = &z[..N_FEATURES];
    for c in data {
        let k = z[N_FEATURES + c.task];
        let nj = c.kinds();
        u.clear();
        u.resize(nj, 0.0);
        // Utilities four kinds at a time: four independent dot products (each summed in
        // feature order, as one at a time would) keep the floating-point units busy.
        let mut j = 0;
        for blk in &c.psi4 {
            let mut s = [0.0; 4];
            for (l, v) in s.iter_mut().enumerate() {
                *v = k * c.r[j + l] + c.log_mult[j + l];
            }
            for (&t, p) in th.iter().zip(blk) {
                let p = p.map(f64::from);
                s[0] += t * p[0];
                s[1] += t * p[1];
                s[2] += t * p[2];
                s[3] += t * p[3];
            }
            u[j..j + 4].copy_from_slice(&s);
            j += 4;
        }
        for (j, uj) in u.iter_mut().enumerate().skip(j) {
            let mut s = k * c.r[j] + c.log_mult[j];
            for (t, p) in th.iter().zip(&c.psi(j)) {
                s += t * p;
            }
            *uj = s;
        }
        let max = u.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        e.clear();
        e.extend(u.iter().map(|v| (v - max).exp()));
        let z_sum: f64 = e.iter().sum();
        f += max + z_sum.ln() - (u[c.obs] - c.log_mult[c.obs]);
        // The gradient is Σ_j (p_j − [j observed])·x_j; read ψ′ four kinds at a time as the
        // utilities do (one contiguous group per feature), not kind by kind across the groups.
        let w = |j: usize| e[j] / z_sum - if j == c.obs { 1.0 } else { 0.0 };
        let mut gk = 0.0;
        for (b, blk) in c.psi4.iter().enumerate() {
            let p = [w(4 * b), w(4 * b + 1), w(4 * b + 2), w(4 * b + 3)];
            for (g, x) in grad[..N_FEATURES].iter_mut().zip(blk) {
                let x = x.map(f64::from);
                *g += p[0] * x[0] + p[1] * x[1] + p[2] * x[2] + p[3] * x[3];
            }
            gk += p[0] * c.r[4 * b]
                + p[1] * c.r[4 * b + 1]
                + p[2] * c.r[4 * b + 2]
                + p[3] * c.r[4 * b + 3];
        }
        for (i, x) in c.tail.iter().enumerate() {
            let j = 4 * c.psi4.len() + i;
            let p = w(j);
            if p == 0.0 {
                continue;
            }
            for (g, &x) in grad[..N_FEATURES].iter_mut().zip(x) {
                *g += p * f64::from(x);
            }
            gk += p * c.r[j];
        }
        grad[N_FEATURES + c.task] += gk;
    }
    for i in 0..N_FEATURES + n_tasks {
        f += ridge * z[i] * z[i];
        grad[i] += 2.0 * ridge * z[i];
    }
    f
}

/// [`mnl_objective`] with, when `hess` is given, its Hessian over z = [θ′, K]: for every choice
/// the covariance of x_j = (ψ′_j, r_j in its task's k slot) under the choice probabilities, plus
/// 2·ridge·I. Row-major, both triangles filled.
pub(crate) fn mnl_objective_hessian(
    data: &[MnlChoice],
    n_tasks: usize,
    ridge: f64,
    z: &[f64],
    grad: &mut [f64],
    hess: Option<&mut [f64]>,
) -> f64 {
    let f = mnl_objective(data, n_tasks, ridge, z, grad);
    let Some(hess) = hess else {
        return f;
    };
    const M: usize = N_FEATURES + 1;
    let d = N_FEATURES + n_tasks;
    // Per task, the lower triangle over (θ′, k_task).
    let mut acc = vec![vec![0.0; M * M]; n_tasks];
    let th = &z[..N_FEATURES];
    let (mut p, mut xbar) = (Vec::new(), [0.0; M]);
    let (mut active, mut weighted, mut local) = (Vec::with_capacity(M), Vec::new(), Vec::new());
    let mut rows: Vec<[f64; N_FEATURES]> = Vec::new();
    for c in data {
        let k = z[N_FEATURES + c.task];
        rows.clear();
        rows.extend((0..c.kinds()).map(|j| c.psi(j)));
        let psi_rows = &rows;
        p.clear();
        p.extend(psi_rows.iter().enumerate().map(|(j, psi)| {
            k * c.r[j] + c.log_mult[j] + th.iter().zip(psi).map(|(t, x)| t * x).sum::<f64>()
        }));
        let max = p.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        p.iter_mut().for_each(|u| *u = (*u - max).exp());
        let total: f64 = p.iter().sum();
        p.iter_mut().for_each(|v| *v /= total);
        xbar.fill(0.0);
        for (j, &pj) in p.iter().enumerate() {
            for (m, x) in xbar[..N_FEATURES].iter_mut().zip(&psi_rows[j]) {
                *m += pj * x;
            }
            xbar[N_FEATURES] += pj * c.r[j];
        }
        // Only the coordinates that differ between the kinds of this choice contribute (in the
        // others every x_j equals x̄, so x_j − x̄ is zero).
        active.clear();
        active.extend((0..M).filter(|&i| {
            if i < N_FEATURES {
                psi_rows.iter().any(|psi| psi[i] != psi_rows[0][i])
            } else {
                c.r.iter().any(|&r| r != c.r[0])
            }
        }));
        let na = active.len();
        if na == 0 {
            // Every kind has the same features: the choice carries no curvature.
            continue;
        }
        // Σ_j p_j (x_j − x̄)(x_j − x̄)ᵀ over the active coordinates, as a sum of outer products
        // of the compact rows √p_j (x_j − x̄): contiguous loops the compiler vectorises, four
        // rows per pass over the triangle so that it is read and written once per four kinds.
        local.clear();
        local.resize(na * na, 0.0);
        weighted.clear();
        for (j, &pj) in p.iter().enumerate() {
            if pj == 0.0 {
                continue;
            }
            let w = pj.sqrt();
            weighted.extend(active.iter().map(|&i| {
                let x = if i < N_FEATURES {
                    psi_rows[j][i]
                } else {
                    c.r[j]
                };
                w * (x - xbar[i])
            }));
        }
        let mut quads = weighted.chunks_exact(4 * na);
        for q in &mut quads {
            let (r0, rest) = q.split_at(na);
            let (r1, rest) = rest.split_at(na);
            let (r2, r3) = rest.split_at(na);
            for r in 0..na {
                let (v0, v1, v2, v3) = (r0[r], r1[r], r2[r], r3[r]);
                let h = &mut local[r * na..r * na + r + 1];
                for (s, h) in h.iter_mut().enumerate() {
                    *h += v0 * r0[s] + v1 * r1[s] + v2 * r2[s] + v3 * r3[s];
                }
            }
        }
        for row in quads.remainder().chunks_exact(na) {
            for (r, &v) in row.iter().enumerate() {
                for (h, &u) in local[r * na..r * na + r + 1].iter_mut().zip(&row[..=r]) {
                    *h += v * u;
                }
            }
        }
        let a = &mut acc[c.task];
        for (r, &ir) in active.iter().enumerate() {
            for (s, &is) in active[..=r].iter().enumerate() {
                a[ir * M + is] += local[r * na + s];
            }
        }
    }
    hess.fill(0.0);
    let slot = |i: usize, t: usize| if i < N_FEATURES { i } else { N_FEATURES + t };
    for (t, a) in acc.iter().enumerate() {
        for r in 0..M {
            for s in 0..=r {
                hess[slot(r, t) * d + slot(s, t)] += a[r * M + s];
            }
        }
    }
    for i in 0..d {
        hess[i * d + i] += 2.0 * ridge;
        for j in 0..i {
            hess[j * d + i] = hess[i * d + j];
        }
    }
    f
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// A small random multinomial-logit problem over two tasks.
    pub(crate) fn problem(seed: u64) -> Vec<MnlChoice> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..60)
            .map(|i| {
                let kinds = 3 + i % 5;
                let psi: Vec<[f64; N_FEATURES]> = (0..kinds)
                    .map(|_| {
                        std::array::from_fn(|f| {
                            if f % 7 == 0 {
                                rng.random_range(-2.0..2.0)
                            } else {
                                0.0
                            }
                        })
                    })
                    .collect();
                let r: Vec<f64> = (0..kinds).map(|_| rng.random_range(-1.0..1.0)).collect();
                let log_mult: Vec<f64> = (0..kinds).map(|_| rng.random_range(0.0..1.0)).collect();
                let obs = rng.random_range(0..kinds);
                MnlChoice::new(i % 2, psi, r, log_mult, obs)
            })
            .collect()
    }

    #[test]
    fn a_choice_whose_kinds_all_have_the_same_features_adds_no_curvature() {
        // Its kinds differ only in their count of options: no coordinate varies.
        let same = MnlChoice::new(0, vec![[0.5; N_FEATURES]; 6], vec![0.2; 6], vec![0.0; 6], 1);
        let d = N_FEATURES + 1;
        let (z, mut g, mut h) = (vec![0.1; d], vec![0.0; d], vec![0.0; d * d]);
        mnl_objective_hessian(&[same], 1, 0.3, &z, &mut g, Some(&mut h));
        for i in 0..d {
            for j in 0..d {
                let ridge = if i == j { 0.6 } else { 0.0 };
                assert_eq!(h[i * d + j], ridge, "H[{i},{j}]");
            }
        }
    }

    #[test]
    fn psi_is_stored_in_single_precision_and_the_objective_is_that_of_the_exact_psi() {
        // 65 kinds (a month's choices have 64 and stop): ψ′ takes 4 bytes a value, not 8.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let psi: Vec<[f64; N_FEATURES]> = (0..65)
            .map(|_| std::array::from_fn(|_| rng.random_range(-3.0..3.0)))
            .collect();
        let r: Vec<f64> = (0..65).map(|_| rng.random_range(-1.0..1.0)).collect();
        let c = MnlChoice::new(0, psi.clone(), r.clone(), vec![0.0; 65], 7);
        let bytes = std::mem::size_of_val(&c.psi4[..]) + std::mem::size_of_val(&c.tail[..]);
        assert_eq!(bytes, 65 * N_FEATURES * 4);
        // The NLL from the exact ψ in double precision, against the stored one's.
        let z: Vec<f64> = (0..=N_FEATURES)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect();
        let u: Vec<f64> = (0..65)
            .map(|j| z[N_FEATURES] * r[j] + (0..N_FEATURES).map(|f| z[f] * psi[j][f]).sum::<f64>())
            .collect();
        let max = u.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let exact = max + u.iter().map(|v| (v - max).exp()).sum::<f64>().ln() - u[7];
        let mut g = vec![0.0; N_FEATURES + 1];
        let stored = mnl_objective(&[c], 1, 0.0, &z, &mut g);
        assert!(
            (stored - exact).abs() < 1e-6 * exact.abs(),
            "{stored} vs {exact}"
        );
        assert_ne!(stored, exact, "rounded, not exact");
    }

    #[test]
    fn the_hessian_is_the_derivative_of_the_gradient() {
        let data = problem(1);
        let d = N_FEATURES + 2;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let z: Vec<f64> = (0..d).map(|_| rng.random_range(-0.5..0.5)).collect();
        let (mut g, mut h) = (vec![0.0; d], vec![0.0; d * d]);
        mnl_objective_hessian(&data, 2, 0.3, &z, &mut g, Some(&mut h));
        let eps = 1e-6;
        for i in 0..d {
            let (mut zp, mut zm) = (z.clone(), z.clone());
            zp[i] += eps;
            zm[i] -= eps;
            let (mut gp, mut gm) = (vec![0.0; d], vec![0.0; d]);
            mnl_objective(&data, 2, 0.3, &zp, &mut gp);
            mnl_objective(&data, 2, 0.3, &zm, &mut gm);
            for j in 0..d {
                let fd = (gp[j] - gm[j]) / (2.0 * eps);
                assert!(
                    (fd - h[j * d + i]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "H[{j},{i}] {} vs {fd}",
                    h[j * d + i]
                );
            }
        }
    }
}

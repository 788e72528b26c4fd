//! Newton's method for the likelihood fit. The objective is a ridge-penalised multinomial-logit
//! negative log-likelihood over z = [θ′, K] (54 + one per task parameters): strictly convex and
//! smooth, so Newton steps with Armijo backtracking converge globally and, near the optimum,
//! quadratically. `infer` starts each fit with L-BFGS (cheap steps, converged within 60 on the
//! 40-session benchmark) and hands over to Newton when L-BFGS has not converged within its
//! budget: on long histories the ψ′ features of many choices make the problem badly
//! conditioned, and after 1 000 L-BFGS iterations the gradient of a 533-session patient's fit
//! was still 20–800. Newton then needs a handful of steps, each one Hessian (choices × kinds ×
//! the varying coordinates² / 2 multiply-adds) and a 55 × 55 Cholesky solve.
use crate::features::N_FEATURES;
use crate::likelihood::{MnlChoice, mnl_objective};
use crate::planner::dot;

/// Minimises `f` from `x0` by damped Newton steps. `f(x, grad, hess)` returns the value and
/// writes the gradient and, when asked, the Hessian (row-major n × n, lower triangle read).
/// Stops when the predicted decrease λ²/2 (λ² = gᵀH⁻¹g, the Newton decrement) is at most
/// `tol·(1 + |f|)` or no step decreases `f` any more (both converged), or after `max_iter` steps
/// (not converged).
pub(crate) fn newton(
    mut f: impl FnMut(&[f64], &mut [f64], Option<&mut [f64]>) -> f64,
    x0: Vec<f64>,
    max_iter: usize,
    tol: f64,
) -> (Vec<f64>, bool) {
    let n = x0.len();
    let mut x = x0;
    let mut g = vec![0.0; n];
    let mut h = vec![0.0; n * n];
    let mut xn = vec![0.0; n];
    let mut gn = vec![0.0; n];
    let mut fx = f(&x, &mut g, Some(&mut h));
    for it in 0..=max_iter {
        if !fx.is_finite() {
            return (x, false);
        }
        let Some(d) = cholesky_solve(&mut h, &g) else {
            return (x, false);
        };
        let decrement = dot(&g, &d);
        if decrement / 2.0 <= tol * (1.0 + fx.abs()) {
            return (x, true);
        }
        if it == max_iter {
            break;
        }
        let mut step = 1.0;
        let mut accepted = false;
        for _ in 0..40 {
            for i in 0..n {
                xn[i] = x[i] - step * d[i];
            }
            let fnew = f(&xn, &mut gn, None);
            if fnew.is_finite() && fnew <= fx - 1e-4 * step * decrement {
                accepted = true;
                break;
            }
            step *= 0.5;
        }
        if !accepted {
            // Rounding, not the model, limits further progress.
            return (x, true);
        }
        x.copy_from_slice(&xn);
        fx = f(&x, &mut g, Some(&mut h));
    }
    (x, false)
}

/// Solves H·d = g for a symmetric positive definite H (row-major; its lower triangle is read and
/// overwritten by the Cholesky factor). `None` when H is not positive definite.
fn cholesky_solve(h: &mut [f64], g: &[f64]) -> Option<Vec<f64>> {
    let n = g.len();
    for j in 0..n {
        let mut s = h[j * n + j];
        for k in 0..j {
            s -= h[j * n + k] * h[j * n + k];
        }
        if s.is_nan() || s <= 0.0 {
            return None;
        }
        let l = s.sqrt();
        h[j * n + j] = l;
        for i in j + 1..n {
            let mut s = h[i * n + j];
            for k in 0..j {
                s -= h[i * n + k] * h[j * n + k];
            }
            h[i * n + j] = s / l;
        }
    }
    let mut y = g.to_vec();
    for i in 0..n {
        for k in 0..i {
            y[i] -= h[i * n + k] * y[k];
        }
        y[i] /= h[i * n + i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= h[k * n + i] * y[k];
        }
        y[i] /= h[i * n + i];
    }
    Some(y)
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
    let (mut active, mut row, mut local) =
        (Vec::with_capacity(M), Vec::with_capacity(M), Vec::new());
    for c in data {
        let k = z[N_FEATURES + c.task];
        p.clear();
        p.extend(c.psi.iter().enumerate().map(|(j, psi)| {
            k * c.r[j] + c.log_mult[j] + th.iter().zip(psi).map(|(t, x)| t * x).sum::<f64>()
        }));
        let max = p.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        p.iter_mut().for_each(|u| *u = (*u - max).exp());
        let total: f64 = p.iter().sum();
        p.iter_mut().for_each(|v| *v /= total);
        xbar.fill(0.0);
        for (j, &pj) in p.iter().enumerate() {
            for (m, x) in xbar[..N_FEATURES].iter_mut().zip(&c.psi[j]) {
                *m += pj * x;
            }
            xbar[N_FEATURES] += pj * c.r[j];
        }
        // Only the coordinates that differ between the kinds of this choice contribute (in the
        // others every x_j equals x̄, so x_j − x̄ is zero).
        active.clear();
        active.extend((0..M).filter(|&i| {
            if i < N_FEATURES {
                c.psi.iter().any(|psi| psi[i] != c.psi[0][i])
            } else {
                c.r.iter().any(|&r| r != c.r[0])
            }
        }));
        let na = active.len();
        // Σ_j p_j (x_j − x̄)(x_j − x̄)ᵀ over the active coordinates, as a sum of outer products
        // of the compact rows √p_j (x_j − x̄): contiguous loops the compiler vectorises.
        local.clear();
        local.resize(na * na, 0.0);
        for (j, &pj) in p.iter().enumerate() {
            if pj == 0.0 {
                continue;
            }
            let w = pj.sqrt();
            row.clear();
            row.extend(active.iter().map(|&i| {
                let x = if i < N_FEATURES { c.psi[j][i] } else { c.r[j] };
                w * (x - xbar[i])
            }));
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
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// A small random multinomial-logit problem over two tasks.
    fn problem(seed: u64) -> Vec<MnlChoice> {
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

    #[test]
    fn newton_reaches_the_optimum() {
        let data = problem(3);
        let d = N_FEATURES + 2;
        let objective = |z: &[f64], g: &mut [f64], h: Option<&mut [f64]>| {
            mnl_objective_hessian(&data, 2, 0.1, z, g, h)
        };
        let (z, ok) = newton(objective, vec![0.0; d], 50, 1e-14);
        assert!(ok);
        // Strictly convex: a zero gradient is the unique minimum.
        let mut g = vec![0.0; d];
        let f = mnl_objective(&data, 2, 0.1, &z, &mut g);
        assert!(
            g.iter().all(|v| v.abs() < 1e-7),
            "gradient at Newton's answer {g:?}"
        );
        // And no nearby point is lower.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for _ in 0..200 {
            let near: Vec<f64> = z
                .iter()
                .map(|v| v + rng.random_range(-1e-2..1e-2))
                .collect();
            assert!(mnl_objective(&data, 2, 0.1, &near, &mut g) >= f);
        }
        // A cap of one step does not reach it.
        assert!(!newton(objective, vec![0.0; d], 1, 1e-14).1);
    }

    #[test]
    fn cholesky_solves_a_positive_definite_system_and_refuses_an_indefinite_one() {
        let mut h = vec![4.0, 2.0, 2.0, 3.0];
        let d = cholesky_solve(&mut h, &[2.0, 1.0]).unwrap();
        assert!((4.0 * d[0] + 2.0 * d[1] - 2.0).abs() < 1e-12);
        assert!((2.0 * d[0] + 3.0 * d[1] - 1.0).abs() < 1e-12);
        let mut bad = vec![1.0, 2.0, 2.0, 1.0];
        assert!(cholesky_solve(&mut bad, &[1.0, 1.0]).is_none());
    }
}

//! Newton's method for the likelihood fit. The objective is a ridge-penalised multinomial-logit
//! negative log-likelihood over z = [θ′, K] (54 + one per task parameters): strictly convex and
//! smooth, so Newton steps with Armijo backtracking converge globally and, near the optimum,
//! quadratically. `infer` starts each fit with L-BFGS (cheap steps, converged within 60 on the
//! 40-session benchmark) and hands over to Newton when L-BFGS has not converged within its
//! budget: on long histories the ψ′ features of many choices make the problem badly
//! conditioned, and after 1 000 L-BFGS iterations the gradient of a 533-session patient's fit
//! was still 20–800. Newton then needs a handful of steps, each one Hessian (choices × kinds ×
//! the varying coordinates² / 2 multiply-adds) and a 55 × 55 Cholesky solve.
use crate::planner::dot;

/// Minimises `f` from `x0` by damped Newton steps. `f(x, grad, hess)` returns the value and
/// writes the gradient and, when asked, the Hessian (row-major n × n, lower triangle read).
/// Stops when the predicted decrease λ²/2 (λ² = gᵀH⁻¹g, the Newton decrement) is at most
/// `tol·(1 + |f|)` or no step decreases `f` any more (both converged), or after `max_iter` steps
/// (not converged).
pub(crate) fn newton(
    f: impl FnMut(&[f64], &mut [f64], Option<&mut [f64]>) -> f64,
    x0: Vec<f64>,
    max_iter: usize,
    tol: f64,
) -> (Vec<f64>, bool) {
    let end = newton_to_end(f, x0, max_iter, tol);
    (end.x, end.converged)
}

/// Where [`newton_to_end`] stopped.
pub(crate) struct NewtonEnd {
    pub x: Vec<f64>,
    pub converged: bool,
    /// `f`'s Hessian at `x` as `f` wrote it (what a caller would otherwise compute again).
    pub hessian: Vec<f64>,
    /// Hessians evaluated.
    pub hessians: usize,
    /// Evaluations of the value and gradient alone (line searches, steps on an older Hessian).
    pub gradients: usize,
}

/// [`newton`], also returning the Hessian at the answer and how many it evaluated.
pub(crate) fn newton_to_end(
    mut f: impl FnMut(&[f64], &mut [f64], Option<&mut [f64]>) -> f64,
    x0: Vec<f64>,
    max_iter: usize,
    tol: f64,
) -> NewtonEnd {
    let n = x0.len();
    let mut x = x0;
    let mut g = vec![0.0; n];
    let mut hessian = vec![0.0; n * n];
    let mut h = vec![0.0; n * n];
    let mut xn = vec![0.0; n];
    let mut gn = vec![0.0; n];
    let mut fx = f(&x, &mut g, Some(&mut hessian));
    let mut hessians = 1;
    let mut gradients = 0;
    let end = |x, converged, hessian, hessians, gradients| NewtonEnd {
        x,
        converged,
        hessian,
        hessians,
        gradients,
    };
    for it in 0..=max_iter {
        if !fx.is_finite() {
            return end(x, false, hessian, hessians, gradients);
        }
        // Factored in a copy: the Hessian at x is kept for the caller.
        h.copy_from_slice(&hessian);
        let Some(d) = cholesky_solve(&mut h, &g) else {
            return end(x, false, hessian, hessians, gradients);
        };
        let decrement = dot(&g, &d);
        if decrement / 2.0 <= tol * (1.0 + fx.abs()) {
            return end(x, true, hessian, hessians, gradients);
        }
        if it == max_iter {
            break;
        }
        if backtrack(
            &mut f,
            &x,
            &d,
            fx,
            decrement,
            &mut xn,
            &mut gn,
            &mut gradients,
        )
        .is_none()
        {
            // Rounding, not the model, limits further progress.
            return end(x, true, hessian, hessians, gradients);
        }
        x.copy_from_slice(&xn);
        fx = f(&x, &mut g, Some(&mut hessian));
        hessians += 1;
    }
    end(x, false, hessian, hessians, gradients)
}

/// [`newton_to_end`]'s answer (the same stopping rule, checked with the Hessian at the
/// returned point, which it returns) in fewer Hessians: each Hessian is factored once and reused
/// for steps (chord steps, one gradient each) while they still shrink the decrement fast, and a
/// new one is computed only when they stop doing so or to confirm the end. A Hessian costs many
/// gradients (a pass over the varying coordinates squared of every kind of every choice, not
/// once over them), and near the answer one stays a good model of the curvature: the Laplace
/// posterior of a month of sessions took 4 Hessians instead of 8 from the model and 3 instead of
/// 5 from the previous version's mode, about 15 % less time.
pub(crate) fn newton_reusing_hessians(
    mut f: impl FnMut(&[f64], &mut [f64], Option<&mut [f64]>) -> f64,
    x0: Vec<f64>,
    max_iter: usize,
    tol: f64,
) -> NewtonEnd {
    let n = x0.len();
    let mut x = x0;
    let mut g = vec![0.0; n];
    let mut hessian = vec![0.0; n * n];
    let mut factor = vec![0.0; n * n];
    let mut xn = vec![0.0; n];
    let mut gn = vec![0.0; n];
    let (mut fx, mut factored) = curvature_at(&mut f, &x, &mut g, &mut hessian, &mut factor);
    let mut hessians = 1;
    // Whether `hessian` (and its factor) is the Hessian at x.
    let mut fresh = true;
    let mut gradients = 0;
    let end = |x, converged, hessian, hessians, gradients| NewtonEnd {
        x,
        converged,
        hessian,
        hessians,
        gradients,
    };
    // The decrement before the last step (read only after a step on an older Hessian).
    let mut last_decrement = f64::INFINITY;
    let mut steps = 0;
    loop {
        if !fx.is_finite() {
            return end(x, false, hessian, hessians, gradients);
        }
        let step = factored.then(|| {
            let d = solve_factored(&factor, &g);
            let decrement = dot(&g, &d);
            (d, decrement)
        });
        // A stale Hessian's decrement is only an estimate: its steps go on (one gradient each)
        // to a thousandth of the tolerance, about where Newton's last quadratic step lands,
        // and then the Hessian there confirms the end (and is the one returned). Slow progress
        // (less than halving the decrement per step), or an old curvature that does not
        // factor, asks for a new Hessian sooner.
        let renew = !fresh
            && step.as_ref().is_none_or(|&(_, decrement)| {
                decrement / 2.0 <= 1e-3 * tol * (1.0 + fx.abs()) || decrement > last_decrement / 2.0
            });
        if renew {
            (fx, factored) = curvature_at(&mut f, &x, &mut g, &mut hessian, &mut factor);
            hessians += 1;
            fresh = true;
            continue;
        }
        let Some((d, decrement)) = step else {
            return end(x, false, hessian, hessians, gradients);
        };
        if fresh && decrement / 2.0 <= tol * (1.0 + fx.abs()) {
            return end(x, true, hessian, hessians, gradients);
        }
        if steps == max_iter {
            return end(x, false, hessian, hessians, gradients);
        }
        steps += 1;
        last_decrement = decrement;
        match backtrack(
            &mut f,
            &x,
            &d,
            fx,
            decrement,
            &mut xn,
            &mut gn,
            &mut gradients,
        ) {
            Some(fnew) => {
                fx = fnew;
                x.copy_from_slice(&xn);
                g.copy_from_slice(&gn);
                fresh = false;
            }
            // Rounding, not the model, limits further progress.
            None if fresh => return end(x, true, hessian, hessians, gradients),
            // The stale curvature may be what fails: retry with the Hessian here.
            None => {
                (fx, factored) = curvature_at(&mut f, &x, &mut g, &mut hessian, &mut factor);
                hessians += 1;
                fresh = true;
            }
        }
    }
}

/// The value, gradient and Hessian of `f` at `x`, the Hessian also factored into `factor`;
/// returns the value and whether the Hessian is positive definite.
fn curvature_at(
    f: &mut impl FnMut(&[f64], &mut [f64], Option<&mut [f64]>) -> f64,
    x: &[f64],
    g: &mut [f64],
    hessian: &mut [f64],
    factor: &mut [f64],
) -> (f64, bool) {
    let fx = f(x, g, Some(&mut *hessian));
    factor.copy_from_slice(hessian);
    (fx, cholesky(factor, x.len()))
}

/// Armijo backtracking along −d from `x` (value `fx`, decrement gᵀd): the first of the steps
/// 1, ½, ¼, … (at most 40) that lowers `f` by at least 1e-4 of the decrease it predicts, into `xn`
/// (its gradient in `gn`, its value returned); `None` when none does. Counts `f`'s evaluations.
#[allow(clippy::too_many_arguments)]
fn backtrack(
    f: &mut impl FnMut(&[f64], &mut [f64], Option<&mut [f64]>) -> f64,
    x: &[f64],
    d: &[f64],
    fx: f64,
    decrement: f64,
    xn: &mut [f64],
    gn: &mut [f64],
    evaluations: &mut usize,
) -> Option<f64> {
    let mut step = 1.0;
    for _ in 0..40 {
        for ((v, &xi), &di) in xn.iter_mut().zip(x).zip(d) {
            *v = xi - step * di;
        }
        let fnew = f(xn, gn, None);
        *evaluations += 1;
        if fnew.is_finite() && fnew <= fx - 1e-4 * step * decrement {
            return Some(fnew);
        }
        step *= 0.5;
    }
    None
}

/// Solves H·d = g for a symmetric positive definite H (row-major; its lower triangle is read and
/// overwritten by the Cholesky factor). `None` when H is not positive definite.
fn cholesky_solve(h: &mut [f64], g: &[f64]) -> Option<Vec<f64>> {
    cholesky(h, g.len()).then(|| solve_factored(h, g))
}

/// Overwrites the lower triangle of the symmetric n × n matrix `h` (row-major) with its Cholesky
/// factor L (H = L·Lᵀ); false when H is not positive definite.
pub(crate) fn cholesky(h: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut s = h[j * n + j];
        for k in 0..j {
            s -= h[j * n + k] * h[j * n + k];
        }
        if s.is_nan() || s <= 0.0 {
            return false;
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
    true
}

/// Solves L·Lᵀ·d = g with the factor [`cholesky`] left in the lower triangle of `l`.
pub(crate) fn solve_factored(l: &[f64], g: &[f64]) -> Vec<f64> {
    let n = g.len();
    let mut y = g.to_vec();
    for i in 0..n {
        for k in 0..i {
            y[i] -= l[i * n + k] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= l[k * n + i] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::N_FEATURES;
    use crate::mnl::tests::problem;
    use crate::mnl::{mnl_objective, mnl_objective_hessian};
    use rand::{RngExt, SeedableRng};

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
    fn reusing_hessians_ends_where_newton_does_with_the_hessian_there_and_computes_fewer() {
        let data = problem(5);
        let d = N_FEATURES + 2;
        let objective = |z: &[f64], g: &mut [f64], h: Option<&mut [f64]>| {
            mnl_objective_hessian(&data, 2, 0.01, z, g, h)
        };
        let exact = newton_to_end(objective, vec![0.0; d], 50, 1e-14);
        assert!(exact.converged);
        // From far (zero) and from near (a perturbed optimum, as one session later).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let near: Vec<f64> = exact
            .x
            .iter()
            .map(|v| v + rng.random_range(-0.3..0.3))
            .collect();
        for (start, what) in [(vec![0.0; d], "far"), (near, "near")] {
            let plain = newton_to_end(objective, start.clone(), 50, 1e-14);
            let reusing = newton_reusing_hessians(objective, start, 50, 1e-14);
            assert!(reusing.converged, "{what}");
            let gap = reusing
                .x
                .iter()
                .zip(&exact.x)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(gap < 1e-6, "{what}: {gap}");
            // The Hessian it returns is the one at its answer (the Laplace precision).
            let (mut g, mut h) = (vec![0.0; d], vec![0.0; d * d]);
            objective(&reusing.x, &mut g, Some(&mut h));
            assert_eq!(reusing.hessian, h, "{what}");
            assert!(
                reusing.hessians < plain.hessians,
                "{what}: {} Hessians against Newton's {}",
                reusing.hessians,
                plain.hessians
            );
        }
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

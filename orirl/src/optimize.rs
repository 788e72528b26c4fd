//! A small L-BFGS minimiser with Armijo backtracking, for the smooth likelihood objectives.
use crate::planner::dot;

/// Minimises `f` (which returns the value and writes the gradient) from `x0`.
/// Stops when the gradient max-norm falls below `tol·(1 + |f|)` or no step improves `f` any
/// more (both count as converged), or after `max_iter` iterations (not converged).
///
/// The initial inverse Hessian is a scaled identity, or with `precondition` `H₀⁻¹` for an
/// approximate Hessian `H₀` given by its Cholesky factor (`crate::newton::cholesky`'s lower
/// triangle, n × n): on a badly conditioned problem whose curvature is known (the likelihood
/// rounds' Hessian of an earlier round) the first step is then a Newton step and a few more
/// finish (7–9 evaluations instead of 23–33 on a month of sessions).
pub(crate) fn lbfgs(
    mut f: impl FnMut(&[f64], &mut [f64]) -> f64,
    x0: Vec<f64>,
    max_iter: usize,
    tol: f64,
    precondition: Option<&[f64]>,
) -> (Vec<f64>, bool) {
    const HISTORY: usize = 8;
    let n = x0.len();
    let mut x = x0;
    let mut g = vec![0.0; n];
    let mut fx = f(&x, &mut g);
    let mut s_hist: Vec<Vec<f64>> = Vec::new();
    let mut y_hist: Vec<Vec<f64>> = Vec::new();
    let mut xn = vec![0.0; n];
    let mut gn = vec![0.0; n];
    for _ in 0..max_iter {
        if !fx.is_finite() {
            return (x, false);
        }
        if g.iter().fold(0.0f64, |m, v| m.max(v.abs())) < tol * (1.0 + fx.abs()) {
            return (x, true);
        }
        // Two-loop recursion for the search direction d = −H·g.
        let mut d: Vec<f64> = g.iter().map(|v| -v).collect();
        let k = s_hist.len();
        let mut alphas = vec![0.0; k];
        for i in (0..k).rev() {
            let rho = 1.0 / dot(&y_hist[i], &s_hist[i]);
            alphas[i] = rho * dot(&s_hist[i], &d);
            axpy(-alphas[i], &y_hist[i], &mut d);
        }
        if let Some(l) = precondition {
            d = crate::newton::solve_factored(l, &d);
        } else if k > 0 {
            let gamma = dot(&s_hist[k - 1], &y_hist[k - 1]) / dot(&y_hist[k - 1], &y_hist[k - 1]);
            d.iter_mut().for_each(|v| *v *= gamma);
        } else {
            let gn = g.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
            d.iter_mut().for_each(|v| *v /= gn);
        }
        for i in 0..k {
            let rho = 1.0 / dot(&y_hist[i], &s_hist[i]);
            let beta = rho * dot(&y_hist[i], &d);
            axpy(alphas[i] - beta, &s_hist[i], &mut d);
        }
        let mut slope = dot(&g, &d);
        if slope >= 0.0 {
            d = g.iter().map(|v| -v).collect();
            slope = dot(&g, &d);
            s_hist.clear();
            y_hist.clear();
        }
        let mut step = 1.0;
        let mut accepted = false;
        for _ in 0..40 {
            for i in 0..n {
                xn[i] = x[i] + step * d[i];
            }
            let fnew = f(&xn, &mut gn);
            if fnew.is_finite() && fnew <= fx + 1e-4 * step * slope {
                let s: Vec<f64> = (0..n).map(|i| xn[i] - x[i]).collect();
                let y: Vec<f64> = (0..n).map(|i| gn[i] - g[i]).collect();
                if dot(&s, &y) > 1e-12 {
                    if s_hist.len() == HISTORY {
                        s_hist.remove(0);
                        y_hist.remove(0);
                    }
                    s_hist.push(s);
                    y_hist.push(y);
                }
                let improvement = fx - fnew;
                x.copy_from_slice(&xn);
                g.copy_from_slice(&gn);
                fx = fnew;
                accepted = true;
                if improvement.abs() < 1e-13 * (1.0 + fx.abs()) {
                    return (x, true);
                }
                break;
            }
            step *= 0.5;
        }
        if !accepted {
            return (x, true);
        }
    }
    let converged = g.iter().fold(0.0f64, |m, v| m.max(v.abs())) < tol * (1.0 + fx.abs());
    (x, converged)
}

fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lbfgs_finds_the_minimum_of_the_rosenbrock_valley() {
        let f = |x: &[f64], g: &mut [f64]| {
            let (a, b) = (x[0], x[1]);
            g[0] = -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
            g[1] = 200.0 * (b - a * a);
            (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2)
        };
        let (x, ok) = lbfgs(f, vec![-1.2, 1.0], 500, 1e-12, None);
        assert!(ok);
        assert!(
            (x[0] - 1.0).abs() < 1e-4 && (x[1] - 1.0).abs() < 1e-4,
            "{x:?}"
        );
    }
}

//! The max-margin ORIRL quadratic programme (thesis eq. 4.5–4.6), solved with Clarabel.
//!
//! Variables z = [θ′ (54, scaled), K (one per task), ξ (one per task)];
//! minimise ‖θ′‖² + B‖K − 1‖² + C·Σξ subject to, for each generated constraint j of task i,
//! θ′·Δμ′_j + k_i·(R_i·Δμ_j) + ξ_i ≥ m_j, and ξ ≥ 0.
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};

use crate::features::N_FEATURES;

/// One margin constraint.
#[derive(Debug, Clone)]
pub(crate) struct Constraint {
    pub task: usize,
    /// Δμ′ = (μ̂_i − μ_π) in scaled units.
    pub dmu_scaled: [f64; N_FEATURES],
    /// R_i·(μ̂_i − μ_π).
    pub dr: f64,
    /// Required margin.
    pub margin: f64,
}

/// The solution of one QP.
pub(crate) struct QpSolution {
    pub theta_scaled: Vec<f64>,
    pub k: Vec<f64>,
    pub xi: Vec<f64>,
    pub status: String,
}

/// Solves the QP; `Err(status)` when Clarabel does not reach a (possibly reduced-accuracy) solution.
pub(crate) fn solve(
    n_tasks: usize,
    cons: &[Constraint],
    b: f64,
    c: f64,
    max_iter: u32,
) -> Result<QpSolution, String> {
    let nt = N_FEATURES;
    let n = nt + 2 * n_tasks;
    // Clarabel minimises ½zᵀPz + qᵀz with P upper triangular; P is diagonal here.
    let mut pi = Vec::new();
    let mut pv = Vec::new();
    for i in 0..nt {
        pi.push(i);
        pv.push(2.0);
    }
    for i in 0..n_tasks {
        pi.push(nt + i);
        pv.push(2.0 * b);
    }
    let p = CscMatrix::new_from_triplets(n, n, pi.clone(), pi, pv);
    let mut q = vec![0.0; n];
    for i in 0..n_tasks {
        q[nt + i] = -2.0 * b;
        q[nt + n_tasks + i] = c;
    }
    // Rows: −(θ′·Δμ′ + k_i·dr + ξ_i) ≤ −m, then −ξ_i ≤ 0.
    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    let mut rhs = Vec::with_capacity(cons.len() + n_tasks);
    for (r, con) in cons.iter().enumerate() {
        for f in 0..nt {
            if con.dmu_scaled[f] != 0.0 {
                ai.push(r);
                aj.push(f);
                av.push(-con.dmu_scaled[f]);
            }
        }
        if con.dr != 0.0 {
            ai.push(r);
            aj.push(nt + con.task);
            av.push(-con.dr);
        }
        ai.push(r);
        aj.push(nt + n_tasks + con.task);
        av.push(-1.0);
        rhs.push(-con.margin);
    }
    for i in 0..n_tasks {
        ai.push(cons.len() + i);
        aj.push(nt + n_tasks + i);
        av.push(-1.0);
        rhs.push(0.0);
    }
    let rows = rhs.len();
    let a = CscMatrix::new_from_triplets(rows, n, ai, aj, av);
    let settings = DefaultSettings {
        verbose: false,
        max_iter,
        ..DefaultSettings::default()
    };
    let cones = [NonnegativeConeT(rows)];
    let mut solver = DefaultSolver::new(&p, &q, &a, &rhs, &cones, settings)
        .map_err(|e| format!("setup: {e}"))?;
    solver.solve();
    let sol = &solver.solution;
    let status = format!("{:?}", sol.status);
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(QpSolution {
            theta_scaled: sol.x[..nt].to_vec(),
            k: sol.x[nt..nt + n_tasks].to_vec(),
            xi: sol.x[nt + n_tasks..].to_vec(),
            status,
        }),
        _ => Err(status),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_constraint_on_one_feature_gives_the_known_minimum() {
        // min θ₀² + B(k−1)² + Cξ  s.t. θ₀·2 + ξ ≥ 1 (dr = 0): θ₀ = 0.5 when C is large.
        let mut d = [0.0; N_FEATURES];
        d[0] = 2.0;
        let cons = [Constraint {
            task: 0,
            dmu_scaled: d,
            dr: 0.0,
            margin: 1.0,
        }];
        let s = solve(1, &cons, 1.0, 100.0, 200).unwrap();
        assert!(
            (s.theta_scaled[0] - 0.5).abs() < 1e-6,
            "{}",
            s.theta_scaled[0]
        );
        assert!((s.k[0] - 1.0).abs() < 1e-6);
        assert!(s.xi[0].abs() < 1e-6);
    }

    #[test]
    fn cheap_slack_is_used_instead_of_weights() {
        // With C = 0.1 paying slack (0.1·1) is cheaper than θ₀ = 0.5 (0.25).
        let mut d = [0.0; N_FEATURES];
        d[0] = 2.0;
        let cons = [Constraint {
            task: 0,
            dmu_scaled: d,
            dr: 0.0,
            margin: 1.0,
        }];
        let s = solve(1, &cons, 1.0, 0.1, 200).unwrap();
        // On ξ = 1 − 2θ > 0 the objective is θ² + C(1 − 2θ), minimal at θ = C.
        assert!(
            (s.theta_scaled[0] - 0.1).abs() < 1e-5,
            "{}",
            s.theta_scaled[0]
        );
        assert!((s.xi[0] - 0.8).abs() < 1e-5);
    }

    #[test]
    fn an_iteration_cap_of_one_fails_with_max_iterations() {
        let mut d = [0.0; N_FEATURES];
        d[0] = 2.0;
        let cons = [Constraint {
            task: 0,
            dmu_scaled: d,
            dr: 0.5,
            margin: 1.0,
        }];
        assert_eq!(
            solve(1, &cons, 1.0, 100.0, 1).err().as_deref(),
            Some("MaxIterations")
        );
    }
}

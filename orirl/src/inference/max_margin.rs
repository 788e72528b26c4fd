//! The max-margin phase (thesis eq. 4.5–4.6): each iteration plans the optimal policy of every
//! task under the current ω_i, adds its feature sums as a constraint when violated by more than
//! the tolerance, and re-solves the QP over θ, K, ξ with Clarabel.
use std::time::Instant;

use super::job::{Estimate, Job};
use super::result::{IterationRecord, Progress};
use super::settings::{Estimator, Margin};
use crate::error::{Error, Result};
use crate::features::N_FEATURES;
use crate::planner::dot;
use crate::qp::{Constraint, solve};

/// Runs constraint generation from `est` until nothing is violated or the iteration cap, leaving
/// the last QP solution in `est`.
pub(super) fn run(
    job: &mut Job<'_>,
    est: &mut Estimate,
    progress: &mut dyn FnMut(Progress),
) -> Result<()> {
    let settings = job.settings;
    let nt = job.tasks.len();
    let mut xi = vec![0.0; nt];
    let mut constraints: Vec<Constraint> = Vec::new();
    let mut iteration = 0usize;
    loop {
        progress(Progress {
            iteration: iteration + 1,
            max_iterations: job.max_total,
        });
        // Per task: Q* at its choices, then its optimal policy's feature sums.
        let mut per_obs = vec![Vec::new(); job.obs.len()];
        let mut mu_pi = vec![None; nt];
        let (theta, k) = (est.theta.clone(), est.k.clone());
        job.each_planner(&theta, &k, |job, ti, p| {
            job.qs_of(ti, p, &mut per_obs);
            mu_pi[ti] = Some(p.optimal_feature_sum(&Default::default()));
        })?;
        let rep = job.diagnostics(per_obs);
        est.records.push(IterationRecord {
            iteration,
            phase: Estimator::MaxMargin,
            theta: est.theta.clone(),
            k: job.k_map(&est.k),
            nll: rep,
            mse_to_final: 0.0,
            constraints: constraints.len(),
        });
        if iteration >= settings.max_iterations {
            break;
        }
        let t0 = Instant::now();
        let added = generate_constraints(job, &mu_pi, est, &xi, iteration, &mut constraints);
        job.timings.planning_ms += t0.elapsed().as_secs_f64() * 1e3;
        if added == 0 {
            est.converged = true;
            break;
        }
        let t0 = Instant::now();
        let sol = solve(
            nt,
            &constraints,
            settings.b,
            settings.c,
            settings.solver_max_iter,
        )
        .map_err(|status| Error::Solver { status, iteration })?;
        job.timings.qp_ms += t0.elapsed().as_secs_f64() * 1e3;
        est.status = sol.status;
        est.theta = sol
            .theta_scaled
            .iter()
            .zip(&job.scale)
            .map(|(t, s)| t / s)
            .collect();
        est.k = sol.k;
        xi = sol.xi;
        iteration += 1;
    }
    Ok(())
}

/// Constraint generation: the optimal policy of each task under the current ω_i (its feature
/// sums `mu_pi`), added as a constraint when it violates its margin by more than the tolerance
/// (always in iteration 0). Returns how many were added.
fn generate_constraints(
    job: &Job<'_>,
    mu_pi: &[Option<[f64; N_FEATURES]>],
    est: &Estimate,
    xi: &[f64],
    iteration: usize,
    constraints: &mut Vec<Constraint>,
) -> usize {
    let settings = job.settings;
    let (scale, tasks) = (&job.scale, job.tasks);
    let mut added = 0;
    for ti in 0..tasks.len() {
        let (Some(mu_pi), Some(mh)) = (mu_pi[ti].as_ref(), job.mu_hat[ti].as_ref()) else {
            continue;
        };
        let mut dmu = [0.0; N_FEATURES];
        let mut dmu_scaled = [0.0; N_FEATURES];
        for f in 0..N_FEATURES {
            dmu[f] = mh[f] - mu_pi[f];
            dmu_scaled[f] = dmu[f] / scale[f];
        }
        let dr = dot(&tasks[ti].reward(), &dmu);
        let m = match settings.margin_kind {
            Margin::Constant => settings.margin,
            Margin::FeatureDistance => {
                settings.margin * dmu_scaled.iter().map(|v| v * v).sum::<f64>().sqrt()
            }
        };
        let achieved = dot(&est.theta, &dmu) + est.k[ti] * dr;
        if iteration == 0 || m - achieved - xi[ti] > settings.tolerance {
            constraints.push(Constraint {
                task: ti,
                dmu_scaled,
                dr,
                margin: m,
            });
            added += 1;
        }
    }
    added
}

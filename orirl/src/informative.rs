//! Which advice set teaches the model most: for each advice set, the expected reduction of the
//! model's uncertainty from one more session under it, from the model's own predictive
//! distribution.
//!
//! The Fisher information of a multinomial-logit choice, Cov_p(x), does not depend on which kind
//! is chosen, only on the state and the model's choice probabilities; a session's information is
//! the sum over the states it visits. So the expected information of one session under advice
//! set i is the mean, over sessions the model itself simulates under ω_i = θ + k_i·R_i (its
//! Boltzmann choices with its α, durations at their buckets' representative seconds), of the sum
//! of Cov_p(x) over the states visited. Added to the Laplace precision of
//! [`crate::laplace::Posterior`] it gives the expected posterior after that session.
//!
//! The quantities it is judged on are the ones advice sets are about: every advice set's k and
//! the appeal of every group some advice set targets. The figure is the expected information
//! gain ½·(log det Σ_Q − log det Σ′_Q) in nats (how much the joint uncertainty of those
//! quantities shrinks), also as the share by which their geometric-mean standard deviation
//! shrinks; each advice set also lists its own quantities (its k, its target groups) before and
//! after.
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{Counts, Group, N_FEATURES};
use crate::inference::{InferenceResult, Observation, Settings};
use crate::laplace::{ModelChoices, ModelPlanners, Posterior, method};
use crate::mnl::{MnlChoice, mnl_objective_hessian};
use crate::newton::cholesky;
use crate::task::Task;
use crate::trajectory::MAX_ACTIVITIES;
use crate::uncertainty::{AdviceInformation, NextSession, QuantityChange};

/// Sessions simulated per advice set.
pub const SESSIONS_SIMULATED: usize = 8;
/// Seed of the simulated sessions (the same model always gives the same figures).
const SEED: u64 = 16;

/// The quantities advice sets are about (every k, every targeted group's appeal) as rows over
/// the posterior's z, and a linearly independent subset of them (the appeals are centred over
/// groups, so when every group is targeted one of them is fixed by the others).
pub struct Quantities {
    /// `k.<advice set>`, `group.<group>`.
    pub keys: Vec<String>,
    rows: Vec<Vec<f64>>,
    basis: Vec<usize>,
}

impl Quantities {
    /// The quantities of the posterior's advice sets.
    pub fn of(posterior: &Posterior) -> Result<Quantities> {
        let mut keys = Vec::new();
        let mut rows = Vec::new();
        for t in &posterior.tasks {
            keys.push(format!("k.{}", t.name));
            rows.push(posterior.k_row(&t.name).expect("a task of the posterior"));
        }
        for g in Group::ALL {
            if posterior.tasks.iter().any(|t| t.targets(g)) {
                keys.push(format!("group.{g}"));
                rows.push(posterior.appeal_row(g));
            }
        }
        let cov = posterior.covariance(&rows, None).ok_or_else(singular)?;
        let basis = independent(&cov, rows.len());
        Ok(Quantities { keys, rows, basis })
    }

    /// The covariance of every quantity (q × q), with `extra` information added.
    fn covariance(&self, posterior: &Posterior, extra: Option<&[f64]>) -> Result<Vec<f64>> {
        posterior.covariance(&self.rows, extra).ok_or_else(singular)
    }

    /// ½·log det of the covariance of the independent quantities, from the covariance of all.
    fn half_log_det(&self, cov: &[f64]) -> Result<f64> {
        let q = self.rows.len();
        let b = self.basis.len();
        let mut sub = vec![0.0; b * b];
        for (i, &r) in self.basis.iter().enumerate() {
            for (j, &c) in self.basis.iter().enumerate() {
                sub[i * b + j] = cov[r * q + c];
            }
        }
        if !cholesky(&mut sub, b) {
            return Err(singular());
        }
        Ok((0..b).map(|i| sub[i * b + i].ln()).sum())
    }

    /// The geometric-mean standard deviation of the independent quantities (behavioural units),
    /// with `extra` information added to the posterior.
    pub fn geometric_sd(&self, posterior: &Posterior, extra: Option<&[f64]>) -> Result<f64> {
        let h = self.half_log_det(&self.covariance(posterior, extra)?)?;
        Ok((h / self.basis.len().max(1) as f64).exp())
    }
}

fn singular() -> Error {
    Error::Solver {
        status: "Laplace precision not positive definite".into(),
        iteration: 0,
    }
}

/// Indices of a linearly independent subset of the quantities with covariance `cov` (q × q),
/// taken in order: a quantity joins when its variance given those before it is not negligible.
fn independent(cov: &[f64], q: usize) -> Vec<usize> {
    let mut basis: Vec<usize> = Vec::new();
    // Rows of the Cholesky factor of the chosen quantities' covariance.
    let mut l: Vec<Vec<f64>> = Vec::new();
    for i in 0..q {
        let mut li = Vec::with_capacity(basis.len());
        for (j, &bj) in basis.iter().enumerate() {
            let s: f64 = (0..j).map(|m| li[m] * l[j][m]).sum();
            li.push((cov[i * q + bj] - s) / l[j][j]);
        }
        let rest = cov[i * q + i] - li.iter().map(|v| v * v).sum::<f64>();
        if rest > 1e-9 * cov[i * q + i].max(f64::MIN_POSITIVE) {
            li.push(rest.sqrt());
            l.push(li);
            basis.push(i);
        }
    }
    basis
}

/// The expected information (d × d over the posterior's z) of one session under task `t`, from
/// `sessions` sessions the model simulates.
fn session_information(
    posterior: &Posterior,
    planners: &mut ModelPlanners<'_>,
    t: usize,
    sessions: usize,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<f64>> {
    let task = &posterior.tasks[t];
    let mut data: Vec<MnlChoice> = Vec::new();
    for _ in 0..sessions {
        let mut s = Counts::default();
        while s.elapsed_s < task.session_length_s && s.activities() < MAX_ACTIVITIES {
            let af = planners.get(t)?.action_features(&s);
            let c = planners.choice(t, &af, &posterior.scale, 0);
            // The model's own choice rule: utility z·x + log(options of the kind).
            let u: Vec<f64> = (0..c.kinds())
                .map(|j| {
                    let psi = c.psi(j);
                    let th: f64 = (0..N_FEATURES).map(|f| posterior.z_model[f] * psi[f]).sum();
                    th + posterior.z_model[N_FEATURES + t] * c.r[j] + c.log_mult[j]
                })
                .collect();
            let max = u.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let total: f64 = u.iter().map(|v| (v - max).exp()).sum();
            let mut draw = rng.random::<f64>() * total;
            let mut pick = u.len() - 1;
            for (j, v) in u.iter().enumerate() {
                draw -= (v - max).exp();
                if draw <= 0.0 {
                    pick = j;
                    break;
                }
            }
            data.push(c);
            let Some(a) = af.get(pick) else {
                break; // stop
            };
            s = s.after(a.group, a.variant, a.bucket.representative_seconds());
        }
    }
    let d = posterior.dim();
    let (mut g, mut h) = (vec![0.0; d], vec![0.0; d * d]);
    mnl_objective_hessian(
        &data,
        posterior.tasks.len(),
        0.0,
        &posterior.z_mode,
        &mut g,
        Some(&mut h),
    );
    h.iter_mut().for_each(|v| *v /= sessions.max(1) as f64);
    Ok(h)
}

/// Every advice set of the posterior's model ranked by the expected information of one more
/// session under it (see the module documentation).
pub fn next_session(
    settings: &Settings,
    catalogue: &Catalogue,
    posterior: &Posterior,
) -> Result<NextSession> {
    let quantities = Quantities::of(posterior)?;
    let q = quantities.keys.len();
    let before = quantities.covariance(posterior, None)?;
    let h_before = quantities.half_log_det(&before)?;
    let n = quantities.basis.len().max(1) as f64;
    let mut planners = ModelPlanners::new(
        settings,
        catalogue,
        &posterior.tasks,
        &posterior.theta,
        &posterior.k,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut advice = Vec::with_capacity(posterior.tasks.len());
    for (t, task) in posterior.tasks.iter().enumerate() {
        let info = session_information(posterior, &mut planners, t, SESSIONS_SIMULATED, &mut rng)?;
        // One planner alive at a time: each holds tables of several MB.
        planners.release(t);
        let after = quantities.covariance(posterior, Some(&info))?;
        let gain = (h_before - quantities.half_log_det(&after)?).max(0.0);
        let own = quantities
            .keys
            .iter()
            .enumerate()
            .filter(|(_, k)| {
                **k == format!("k.{}", task.name)
                    || task
                        .target_groups
                        .iter()
                        .any(|g| **k == format!("group.{g}"))
            })
            .map(|(i, k)| QuantityChange {
                key: k.clone(),
                sd_before: before[i * q + i].max(0.0).sqrt() / posterior.alpha,
                sd_after: after[i * q + i].max(0.0).sqrt() / posterior.alpha,
            })
            .collect();
        advice.push(AdviceInformation {
            advice_set: task.name.clone(),
            information_gain: gain,
            sd_shrink: 1.0 - (-gain / n).exp(),
            own,
        });
    }
    advice.sort_by(|a, b| b.information_gain.total_cmp(&a.information_gain));
    Ok(NextSession {
        quantities: quantities.keys,
        sessions_simulated: SESSIONS_SIMULATED,
        advice,
    })
}

/// Fills a job's result with its uncertainty ([`crate::laplace`]) and the next-session
/// suggestion, from the observations it learned from; returns the posterior. Its mode is
/// searched from `start` when given (an earlier version's), and `choices`, the fit's data at
/// the result when it kept them, spare planning the observed states again (see
/// [`Posterior::of_result_from`]).
pub fn annotate(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    result: &mut InferenceResult,
    start: Option<&crate::laplace::PosteriorMode>,
    choices: Option<ModelChoices>,
) -> Result<Posterior> {
    let posterior = Posterior::of_result_from(
        settings,
        catalogue,
        tasks,
        observations,
        result,
        start,
        choices,
    )?;
    result.uncertainty = Some(posterior.uncertainty(method(result.estimator))?);
    result.next_session = Some(next_session(settings, catalogue, &posterior)?);
    Ok(posterior)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quantity_fixed_by_the_others_is_left_out_of_the_basis() {
        // x, y, and x + y (dependent), z.
        let cov = [
            1.0, 0.2, 1.2, 0.0, //
            0.2, 2.0, 2.2, 0.1, //
            1.2, 2.2, 3.4, 0.1, //
            0.0, 0.1, 0.1, 0.5,
        ];
        assert_eq!(independent(&cov, 4), vec![0, 1, 3]);
        assert_eq!(independent(&[1.0, 0.0, 0.0, 1.0], 2), vec![0, 1]);
    }
}

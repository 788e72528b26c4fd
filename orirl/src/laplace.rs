//! How sure a model is ([`crate::uncertainty`]): a Laplace approximation of the posterior over
//! the behavioural parameters u = [α·θ, α·K] of the Boltzmann choice model
//! P(a|s) ∝ exp(α·Q*(s,a)), at a fitted model.
//!
//! Only α·θ and α·K are identified by choices (the likelihood estimator absorbs α into them), so
//! the approximation is over u, computed in the fit's scaled units z = [θ′, K] (θ′_f = θ_f·s_f).
//! Q*(s,a) = ω·ψ(s,a) with ψ the discounted feature sum of taking a and continuing optimally; ψ
//! is piecewise constant in ω, so around the model the NLL is exactly the multinomial logit with
//! ψ fixed at the model's continuations, and its Hessian is the sum over observed choices of
//! Cov_p(x) with x_j = (ψ′_j, R_i·ψ_j) (it does not depend on which kind was chosen: the same
//! matrix is the expected Fisher information of a choice, which [`crate::informative`] adds for
//! simulated sessions).
//!
//! The prior is the fit's ridge weakened [`PRIOR_WEIGHT`] times: read as a prior, the fit's own
//! ridge is far narrower than the preferences it shrinks, and intervals around the shrunk model
//! missed the truth (calibration in `orirl/README.md`). The weak prior only keeps directions no
//! choice reveals (an advice set without sessions, a time bucket never reached) finite. The
//! posterior's mode (Newton from the model, ψ fixed) is each interval's `centre`; its precision
//! there gives the standard deviations.
//!
//! Identifiable directions: the unrevealable directions of SPEC §3 (a constant moved between the
//! one-hot blocks `act.group`, `act.dur` and `T`; V = +c, X = −c) are null directions of every ψ;
//! in the fit's scaled units they are eigenvectors of the precision with the prior's eigenvalue
//! alone, and the fit sets them to zero. Group appeal, standing, durations and session length are
//! invariant to them; the repetition contrast is not (it reads `X.*`). So every reported row is
//! projected onto the complement of the null directions (in scaled units, where the fit's estimate
//! has no component along them, so the estimate is unchanged): its variance then involves only
//! directions the choices reveal, not the prior's spread along directions they never can.
//!
//! Reported: each contrast of [`crate::contrasts::Contrasts`] (the statements of the preference
//! report) and each k with its standard deviation, in the units reports use (θ and K, i.e. u/α̂).
use std::collections::BTreeMap;

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{ACT_DUR, ACT_GROUP, Group, N_FEATURES, N_TIME_BUCKETS, T, V, X};
use crate::inference::{Estimator, InferenceResult, Observation, Settings, block_scales};
use crate::likelihood::{kind_index, kinds};
use crate::mnl::{MnlChoice, mnl_objective_hessian};
use crate::newton::{cholesky, newton_reusing_hessians, solve_factored};
use crate::observation::check_observations;
use crate::planner::{ActionFeatures, Planner, dot};
use crate::task::{Task, omega};
use crate::uncertainty::{
    Interval, Method, N_CONTRASTS, Uncertainty, contrast_keys, contrast_rows,
};
use serde::{Deserialize, Serialize};

/// Weight of the prior of the uncertainty relative to the fit's ridge (see `orirl/README.md`).
pub const PRIOR_WEIGHT: f64 = 0.01;

/// Newton steps of the likelihood around the model (ψ fixed at the model's continuations).
const NEWTON_STEPS: usize = 50;

/// The Laplace posterior at one model, over the fit's scaled units z = [α·θ∘s, α·K].
#[derive(Debug, Clone)]
pub struct Posterior {
    /// The model's z.
    pub(crate) z_model: Vec<f64>,
    /// The mode of the likelihood with the weak prior, ψ fixed at the model's continuations.
    pub(crate) z_mode: Vec<f64>,
    /// α of the model (u / α is what reports show).
    pub(crate) alpha: f64,
    /// The precision at the mode (Hessian of NLL + prior), row-major d × d, d = 54 + tasks.
    pub(crate) precision: Vec<f64>,
    /// The tasks in the order of z's k entries.
    pub(crate) tasks: Vec<Task>,
    /// Observed choices.
    pub(crate) choices: usize,
    /// The fit's feature-block scales s.
    pub(crate) scale: [f64; N_FEATURES],
    /// The prior's ridge over z.
    pub(crate) ridge: f64,
    /// The model's θ (SPEC units) and k per task, for its planners.
    pub(crate) theta: Vec<f64>,
    pub(crate) k: Vec<f64>,
    /// Hessians the mode search evaluated, and evaluations of the objective and gradient alone.
    newton_hessians: usize,
    newton_gradients: usize,
    /// Whether it planned the observed states itself (not handed the fit's [`ModelChoices`]).
    planned: bool,
}

/// The observed choices as the posterior's multinomial logit reads them at one model: ψ of
/// every kind at every observed state under the model's continuations, in the fit's scaled
/// units, with R_i·ψ. A likelihood fit computes exactly these for the round it keeps (as the
/// refit's data), so a job hands them on ([`crate::inference::infer_keeping_choices`]) and the
/// posterior at that model does not plan every observed state again. They are used only for
/// the model they were computed at, bit for bit (θ, K, scales and tasks), and for the same
/// choices in the same order (each one's task and observed kind); anything else plans.
pub struct ModelChoices {
    pub(crate) theta: Vec<f64>,
    /// k of each of `tasks`, in their order.
    pub(crate) k: Vec<f64>,
    pub(crate) tasks: Vec<String>,
    pub(crate) scale: [f64; N_FEATURES],
    pub(crate) data: Vec<MnlChoice>,
}

impl ModelChoices {
    /// The data, when they are those of the model (θ, `kv` for `tasks`) under `scale`: the
    /// tasks they were computed for must be the first of `tasks` (a posterior may add advice
    /// sets without sessions, which contribute no choices).
    fn of_model(
        self,
        theta: &[f64],
        kv: &[f64],
        tasks: &[Task],
        scale: &[f64; N_FEATURES],
    ) -> Option<Vec<MnlChoice>> {
        let n = self.tasks.len();
        let same_bits = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        let ok = same_bits(&self.theta, theta)
            && n <= tasks.len()
            && same_bits(&self.k, &kv[..n])
            && same_bits(&self.scale, scale)
            && self.tasks.iter().zip(tasks).all(|(a, t)| *a == t.name);
        ok.then_some(self.data)
    }
}

/// The model a posterior is taken at: θ (SPEC units), K by task name, α.
struct ModelAt<'a> {
    theta: &'a [f64],
    k: &'a BTreeMap<String, f64>,
    alpha: f64,
}

/// A posterior's mode u = [α·θ, α·K] in SPEC units, kept with a model version so that the next
/// version's posterior searches from there (see [`Posterior::of_result_from`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PosteriorMode {
    /// α·θ, in feature order.
    pub alpha_theta: Vec<f64>,
    /// α·K by advice set.
    pub alpha_k: BTreeMap<String, f64>,
}

impl PosteriorMode {
    /// The mode in a posterior's scaled units; `fallback` (the model's z) for what it lacks.
    fn z(&self, tasks: &[Task], scale: &[f64; N_FEATURES], fallback: &[f64]) -> Vec<f64> {
        if self.alpha_theta.len() != N_FEATURES || self.alpha_theta.iter().any(|v| !v.is_finite()) {
            return fallback.to_vec();
        }
        let theta = self.alpha_theta.iter().zip(scale).map(|(u, s)| u * s);
        let k = tasks.iter().zip(&fallback[N_FEATURES..]).map(|(t, &f)| {
            self.alpha_k
                .get(&t.name)
                .copied()
                .filter(|v| v.is_finite())
                .unwrap_or(f)
        });
        theta.chain(k).collect()
    }
}

impl Posterior {
    /// The Laplace posterior at the model (θ, K by task name, α) given the observations it was
    /// learned from (the same `settings` for the ridge, feature scaling and planner).
    pub fn laplace(
        settings: &Settings,
        catalogue: &Catalogue,
        tasks: &[Task],
        observations: &[Observation],
        theta: &[f64],
        k: &BTreeMap<String, f64>,
        alpha: f64,
    ) -> Result<Posterior> {
        let model = ModelAt { theta, k, alpha };
        Posterior::laplace_from(settings, catalogue, tasks, observations, model, None, None)
    }

    fn laplace_from(
        settings: &Settings,
        catalogue: &Catalogue,
        tasks: &[Task],
        observations: &[Observation],
        model: ModelAt<'_>,
        start: Option<&PosteriorMode>,
        choices: Option<ModelChoices>,
    ) -> Result<Posterior> {
        let ModelAt { theta, k, alpha } = model;
        if theta.len() != N_FEATURES || theta.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("theta", "must be 54 finite numbers"));
        }
        if !alpha.is_finite() || alpha <= 0.0 {
            return Err(Error::invalid("alpha", "must be positive"));
        }
        let obs = check_observations(catalogue, tasks, observations)?;
        let nt = tasks.len();
        let kv: Vec<f64> = tasks
            .iter()
            .map(|t| k.get(&t.name).copied().unwrap_or(1.0))
            .collect();
        let scale = scales(settings, tasks, &obs);
        let handed = choices
            .and_then(|c| c.of_model(theta, &kv, tasks, &scale))
            .filter(|d| choices_of(catalogue, &obs, d));
        let planned = handed.is_none();
        let data = match handed {
            Some(d) => d,
            None => model_choices(settings, catalogue, tasks, &obs, theta, &kv, &scale)?,
        };
        let z_model: Vec<f64> = theta
            .iter()
            .zip(&scale)
            .map(|(t, s)| alpha * t * s)
            .chain(kv.iter().map(|v| alpha * v))
            .collect();
        let ridge = settings.ridge * PRIOR_WEIGHT;
        let objective = |z: &[f64], g: &mut [f64], h: Option<&mut [f64]>| {
            mnl_objective_hessian(&data, nt, ridge, z, g, h)
        };
        // The objective is strictly convex, so Newton ends at the one mode from any start; from
        // an earlier posterior's mode (one session back in a nightly job) it takes fewer steps
        // than from the model, which the weak prior lets the mode move far from.
        let z0 = match start {
            Some(m) => m.z(tasks, &scale, &z_model),
            None => z_model.clone(),
        };
        let end = newton_reusing_hessians(objective, z0, NEWTON_STEPS, 1e-10);
        Ok(Posterior {
            z_model,
            z_mode: end.x,
            alpha,
            // Newton's last Hessian is the one at the mode.
            precision: end.hessian,
            newton_hessians: end.hessians,
            newton_gradients: end.gradients,
            planned,
            tasks: tasks.to_vec(),
            choices: data.len(),
            scale,
            ridge,
            theta: theta.to_vec(),
            k: kv,
        })
    }

    /// The posterior at a job's reported model (the likelihood estimate, or the max-margin point
    /// with its fitted α).
    pub fn of_result(
        settings: &Settings,
        catalogue: &Catalogue,
        tasks: &[Task],
        observations: &[Observation],
        result: &InferenceResult,
    ) -> Result<Posterior> {
        Posterior::of_result_from(settings, catalogue, tasks, observations, result, None, None)
    }

    /// [`Posterior::of_result`], its mode searched from `start` (an earlier posterior's mode,
    /// see [`Posterior::mode`]) when given: the same posterior within Newton's tolerance, found
    /// with fewer Hessians when the start is near. `choices`, the fit's own data at `result`
    /// ([`ModelChoices`]), spare planning the observed states again: the same posterior bit
    /// for bit.
    pub fn of_result_from(
        settings: &Settings,
        catalogue: &Catalogue,
        tasks: &[Task],
        observations: &[Observation],
        result: &InferenceResult,
        start: Option<&PosteriorMode>,
        choices: Option<ModelChoices>,
    ) -> Result<Posterior> {
        let model = ModelAt {
            theta: &result.theta,
            k: &result.k,
            alpha: result.alpha,
        };
        Posterior::laplace_from(
            settings,
            catalogue,
            tasks,
            observations,
            model,
            start,
            choices,
        )
    }

    /// The mode, in units that do not depend on this fit's feature scales: what a later
    /// posterior of the same patient starts its search from.
    pub fn mode(&self) -> PosteriorMode {
        let u = &self.z_mode;
        PosteriorMode {
            alpha_theta: u[..N_FEATURES]
                .iter()
                .zip(&self.scale)
                .map(|(z, s)| z / s)
                .collect(),
            alpha_k: self
                .tasks
                .iter()
                .zip(&u[N_FEATURES..])
                .map(|(t, &v)| (t.name.clone(), v))
                .collect(),
        }
    }

    /// Hessians the search for the mode evaluated (the last one, at the mode, is the precision).
    pub fn newton_hessians(&self) -> usize {
        self.newton_hessians
    }

    /// Evaluations of the objective and its gradient alone that the search for the mode made.
    pub fn newton_gradients(&self) -> usize {
        self.newton_gradients
    }

    /// Whether it planned every observed state at the model itself, rather than taking the
    /// fit's data there ([`ModelChoices`]).
    pub fn planned_choices(&self) -> bool {
        self.planned
    }

    /// Number of parameters (54 + one k per task).
    pub fn dim(&self) -> usize {
        self.z_mode.len()
    }

    /// A row over θ as a row over z, projected onto the identifiable directions (see the module
    /// documentation).
    fn identifiable(&self, row: &[f64; N_FEATURES]) -> Vec<f64> {
        // u_f = z_f / s_f, so a·u = b·z with b = a/s; the null directions in z are s∘n.
        let mut b: Vec<f64> = row.iter().zip(&self.scale).map(|(a, s)| a / s).collect();
        let mut basis: Vec<Vec<f64>> = Vec::new();
        for n in null_directions() {
            let mut v: Vec<f64> = n.iter().zip(&self.scale).map(|(n, s)| n * s).collect();
            for e in &basis {
                let c = dot(&v, e);
                v.iter_mut().zip(e).for_each(|(x, y)| *x -= c * y);
            }
            let norm = dot(&v, &v).sqrt();
            v.iter_mut().for_each(|x| *x /= norm);
            basis.push(v);
        }
        for e in &basis {
            let c = dot(&b, e);
            b.iter_mut().zip(e).for_each(|(x, y)| *x -= c * y);
        }
        b.resize(self.dim(), 0.0);
        b
    }

    /// The rows (over z) of the reported contrasts, then of every k.
    pub fn reported_rows(&self) -> Vec<Vec<f64>> {
        let d = self.dim();
        let mut rows: Vec<Vec<f64>> = contrast_rows()
            .iter()
            .map(|r| self.identifiable(r))
            .collect();
        rows.extend((0..self.tasks.len()).map(|t| unit(d, N_FEATURES + t)));
        rows
    }

    /// The row of one task's k (`None`: not a task of this model).
    pub fn k_row(&self, task: &str) -> Option<Vec<f64>> {
        let t = self.tasks.iter().position(|x| x.name == task)?;
        Some(unit(self.dim(), N_FEATURES + t))
    }

    /// The row of a group's appeal contrast.
    pub fn appeal_row(&self, g: Group) -> Vec<f64> {
        self.identifiable(&contrast_rows()[g.index()])
    }

    /// The covariance (q × q, row-major) of the linear functionals `rows` of z, with the extra
    /// information `extra` (d × d, e.g. an expected session's) added to the precision. `None`
    /// when the precision is not positive definite (it always is with a positive ridge).
    pub fn covariance(&self, rows: &[Vec<f64>], extra: Option<&[f64]>) -> Option<Vec<f64>> {
        let d = self.dim();
        let mut h = self.precision.clone();
        if let Some(e) = extra {
            h.iter_mut().zip(e).for_each(|(a, b)| *a += b);
        }
        if !cholesky(&mut h, d) {
            return None;
        }
        let solved: Vec<Vec<f64>> = rows.iter().map(|r| solve_factored(&h, r)).collect();
        let q = rows.len();
        let mut out = vec![0.0; q * q];
        for i in 0..q {
            for j in 0..q {
                out[i * q + j] = dot(&rows[i], &solved[j]);
            }
        }
        Some(out)
    }

    /// The reported uncertainty: every contrast and k with its standard deviation in θ and K
    /// units (u/α).
    pub fn uncertainty(&self, method: Method) -> Result<Uncertainty> {
        let rows = self.reported_rows();
        let cov = self.covariance(&rows, None).ok_or_else(|| Error::Solver {
            status: "Laplace precision not positive definite".into(),
            iteration: 0,
        })?;
        let q = rows.len();
        let keys = contrast_keys()
            .into_iter()
            .chain(self.tasks.iter().map(|t| t.name.clone()));
        let intervals: Vec<Interval> = keys
            .enumerate()
            .map(|(i, key)| Interval {
                key,
                estimate: dot(&rows[i], &self.z_model) / self.alpha,
                centre: dot(&rows[i], &self.z_mode) / self.alpha,
                sd: cov[i * q + i].max(0.0).sqrt() / self.alpha,
            })
            .collect();
        let (contrasts, k) = intervals.split_at(N_CONTRASTS);
        Ok(Uncertainty {
            method,
            contrasts: contrasts.to_vec(),
            k: k.to_vec(),
            choices: self.choices,
            prior_ridge: self.ridge,
        })
    }
}

/// The model's planner of each task (built when first asked) and the multinomial-logit choice
/// it makes of a state's action features.
pub(crate) struct ModelPlanners<'a> {
    settings: &'a Settings,
    catalogue: &'a Catalogue,
    tasks: &'a [Task],
    theta: &'a [f64],
    k: &'a [f64],
    planners: Vec<Option<Planner>>,
    log_mult: Vec<f64>,
}

impl<'a> ModelPlanners<'a> {
    pub(crate) fn new(
        settings: &'a Settings,
        catalogue: &'a Catalogue,
        tasks: &'a [Task],
        theta: &'a [f64],
        k: &'a [f64],
    ) -> ModelPlanners<'a> {
        let (_, mut log_mult) = kinds(catalogue);
        log_mult.push(0.0);
        ModelPlanners {
            settings,
            catalogue,
            tasks,
            theta,
            k,
            planners: (0..tasks.len()).map(|_| None).collect(),
            log_mult,
        }
    }

    /// Task `t`'s planner under ω = θ + k_t·R_t.
    pub(crate) fn get(&mut self, t: usize) -> Result<&mut Planner> {
        if self.planners[t].is_none() {
            let w = omega(self.theta, self.k[t], &self.tasks[t]);
            self.planners[t] = Some(Planner::new(
                self.catalogue,
                self.tasks[t].session_length_s,
                &w,
                self.settings.planner,
            )?);
        }
        Ok(self.planners[t].as_mut().expect("built above"))
    }

    /// Drops task `t`'s planner (its table buffers go back to the thread's pool for the next).
    pub(crate) fn release(&mut self, t: usize) {
        self.planners[t] = None;
    }

    /// The choice among the kinds `af` and stop (last) of task `t`, in scaled units.
    pub(crate) fn choice(
        &self,
        t: usize,
        af: &[ActionFeatures],
        scale: &[f64; N_FEATURES],
        observed: usize,
    ) -> MnlChoice {
        let r = self.tasks[t].reward();
        MnlChoice::of_features(t, af, &r, scale, self.log_mult.clone(), observed)
    }
}

/// Whether `data` are the choices of `obs` in their order: each one's task and observed kind.
fn choices_of(catalogue: &Catalogue, obs: &[(usize, &Observation)], data: &[MnlChoice]) -> bool {
    let (kind_list, _) = kinds(catalogue);
    let mut next = data.iter();
    let all = obs.iter().all(|&(ti, o)| {
        o.trajectory.choices().iter().all(|c| {
            let kind = kind_index(catalogue, &kind_list, &c.action);
            next.next().is_some_and(|d| d.task == ti && d.obs == kind)
        })
    });
    all && next.next().is_none()
}

/// The observed choices of `obs` at the model θ, `kv` (one k per task) in units `scale`:
/// task by task, one planner alive at a time (each holds tables of several MB), each
/// observation's choices in its place so that the data keep observation order.
fn model_choices(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    obs: &[(usize, &Observation)],
    theta: &[f64],
    kv: &[f64],
    scale: &[f64; N_FEATURES],
) -> Result<Vec<MnlChoice>> {
    let mut planners = ModelPlanners::new(settings, catalogue, tasks, theta, kv);
    let (kind_list, _) = kinds(catalogue);
    let mut per_obs: Vec<Vec<MnlChoice>> = Vec::new();
    per_obs.resize_with(obs.len(), Vec::new);
    for t in 0..tasks.len() {
        for (slot, &(ti, o)) in per_obs.iter_mut().zip(obs) {
            if ti != t {
                continue;
            }
            for c in o.trajectory.choices() {
                let af = planners.get(ti)?.action_features(&c.state);
                let observed = kind_index(catalogue, &kind_list, &c.action);
                slot.push(planners.choice(ti, &af, scale, observed));
            }
        }
        planners.release(t);
    }
    Ok(per_obs.into_iter().flatten().collect())
}

/// The uncertainty of a job's result (the method follows its estimator).
pub fn of_result(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    result: &InferenceResult,
) -> Result<Uncertainty> {
    Posterior::of_result(settings, catalogue, tasks, observations, result)?
        .uncertainty(method(result.estimator))
}

/// The method for a model of `estimator`.
pub fn method(estimator: Estimator) -> Method {
    match estimator {
        Estimator::Likelihood => Method::Laplace,
        Estimator::MaxMargin => Method::LaplaceAtMaxMargin,
    }
}

fn unit(d: usize, i: usize) -> Vec<f64> {
    let mut v = vec![0.0; d];
    v[i] = 1.0;
    v
}

/// The directions of θ no choice reveals (SPEC §3): a constant moved from `act.group` to
/// `act.dur`, and to `T`; V = +1, X = −1.
fn null_directions() -> [[f64; N_FEATURES]; 3] {
    let mut out = [[0.0; N_FEATURES]; 3];
    for g in 0..8 {
        out[0][ACT_GROUP + g] = 1.0;
        out[1][ACT_GROUP + g] = 1.0;
        out[2][X + g] = -1.0;
    }
    for b in 0..4 {
        out[0][ACT_DUR + b] = -1.0;
    }
    for t in 0..N_TIME_BUCKETS {
        out[1][T + t] = -1.0;
    }
    out[2][V] = 1.0;
    out[2][V + 1] = 1.0;
    out
}

/// The fit's feature-block scales s (θ′ = θ∘s) of these observations.
pub(crate) fn scales(
    settings: &Settings,
    tasks: &[Task],
    obs: &[(usize, &Observation)],
) -> [f64; N_FEATURES] {
    let nt = tasks.len();
    let mut mu_hat: Vec<Option<[f64; N_FEATURES]>> = vec![None; nt];
    let mut counts = vec![0usize; nt];
    for (ti, o) in obs {
        let acc = mu_hat[*ti].get_or_insert([0.0; N_FEATURES]);
        acc.iter_mut()
            .zip(o.trajectory.feature_sum())
            .for_each(|(a, m)| *a += m);
        counts[*ti] += 1;
    }
    for (m, &c) in mu_hat.iter_mut().zip(&counts) {
        if let Some(m) = m {
            m.iter_mut().for_each(|v| *v /= c as f64);
        }
    }
    block_scales(&mu_hat, settings.scale_features)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::DurationBucket;

    #[test]
    fn the_null_directions_change_no_choice_and_the_reported_rows_ignore_them() {
        // A null direction changes no φ difference between two actions of one state.
        let s0 = crate::features::Counts::default().after(
            Group::Back,
            crate::features::Variant::Standing,
            70.0,
        );
        for n in null_directions() {
            let mut q = Vec::new();
            for g in Group::ALL {
                for v in crate::features::Variant::ALL {
                    let mut phi = [0.0; N_FEATURES];
                    crate::features::add_phi(&s0, g, v, DurationBucket::D2, 150.0, 1.0, &mut phi);
                    q.push(dot(&n, &phi));
                }
            }
            assert!(q.iter().all(|x| (x - q[0]).abs() < 1e-12), "{q:?}");
        }
        let scale: [f64; N_FEATURES] = std::array::from_fn(|i| 1.0 + (i % 7) as f64);
        let post = Posterior {
            z_model: vec![0.0; N_FEATURES + 1],
            z_mode: vec![0.0; N_FEATURES + 1],
            alpha: 1.0,
            precision: vec![0.0; (N_FEATURES + 1).pow(2)],
            tasks: vec![Task::new("t", vec![Group::Back], 600.0)],
            choices: 0,
            scale,
            ridge: 0.0,
            theta: vec![0.0; N_FEATURES],
            k: vec![1.0],
            newton_hessians: 0,
            newton_gradients: 0,
            planned: true,
        };
        let rows = post.reported_rows();
        for n in null_directions() {
            let nz: Vec<f64> = n.iter().zip(&scale).map(|(a, s)| a * s).collect();
            for r in &rows {
                assert!(dot(&r[..N_FEATURES], &nz).abs() < 1e-9);
            }
        }
        // Contrasts already invariant are unchanged by the projection; repetition is not.
        let raw = contrast_rows();
        let rep = contrast_keys()
            .iter()
            .position(|k| k == "repetition")
            .unwrap();
        for (i, r) in raw.iter().enumerate() {
            let diff: f64 = r
                .iter()
                .zip(&scale)
                .zip(&rows[i])
                .map(|((a, s), b)| (a / s - b).abs())
                .sum();
            assert_eq!(diff > 1e-9, i == rep, "{}", contrast_keys()[i]);
        }
    }
}

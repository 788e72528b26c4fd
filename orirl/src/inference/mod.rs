//! ORIRL inference with two estimators sharing the structure ω_i = θ + k_i·R_i:
//!
//! - **max-margin** (thesis eq. 4.5–4.6): Clarabel QP over θ, K, ξ with constraint generation —
//!   each iteration plans the optimal policy of every task under the current ω_i (exact planner),
//!   adds its feature sums as a constraint when violated by more than the tolerance, re-solves;
//! - **likelihood** (default): maximises the Boltzmann likelihood of the observed choices,
//!   P(a|s) ∝ exp(Q*(s,a)), over θ and K (α is absorbed into their scale). Q* is convex and
//!   piecewise linear in ω; with the optimal continuations held fixed, Q*(s,a) = ω·ψ(s,a) is
//!   linear and the likelihood concave, so each round re-plans the continuations (ψ) under the
//!   current ω and refits (L-BFGS, finished by Newton when it is slow); the first round, from
//!   θ = 0, uses the myopic ψ = φ(s′). Rounds stop when the training NLL improves by less than
//!   0.001 per action. The round with the best training NLL (true Q*) is kept.
//!
//! Both record per iteration θ, K, per-task NLL at the ML-fitted α, and MSE to the final θ.
//!
//! Feature scaling: the QP and the likelihood fit work in scaled units θ′_f = θ_f·s_b, where s_b
//! is the largest |μ̂| of feature block b over the tasks, so that the ridge ‖θ′‖² weighs each
//! block by its effect on returns rather than by its units (X2 reaches ~100, act.standing ≤ 1).
//! θ is always reported in the units of SPEC §3. The unrevealable directions (SPEC §3) have zero
//! effect on every constraint and every likelihood term, so the ridge sets them to zero; reports
//!
//! The job is written one module per part: `settings` (estimator, margin, caps, builder),
//! `result` (what a job reports), `job` (shared state: μ̂, scales, planners, diagnostics),
//! `max_margin` and `likelihood_rounds` (the two phases); [`infer`] runs them in turn.
//! Observations are [`crate::observation`]'s, the multinomial-logit objective is in `mnl`.
use std::time::Instant;

mod job;
mod likelihood_rounds;
mod max_margin;
mod result;
mod settings;
mod warm;

pub use crate::observation::Observation;
pub use result::{InferenceResult, IterationRecord, Progress, Timings};
pub use settings::{Estimator, Margin, Settings, SettingsBuilder};
pub use warm::{StartPoint, infer_from};

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{FEATURE_NAMES, N_FEATURES, centre};
use crate::laplace::ModelChoices;
use crate::observation::check_observations;
use crate::task::Task;
pub(crate) use job::block_scales;
use job::{Estimate, Job};

/// Runs one inference job from θ = 0, K = 1. `progress` is called before every iteration.
pub fn infer(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    progress: &mut dyn FnMut(Progress),
) -> Result<InferenceResult> {
    let (result, _) = run(
        settings,
        catalogue,
        tasks,
        observations,
        None,
        false,
        progress,
    )?;
    Ok(result)
}

/// [`infer`], or [`infer_from`] when `from` is given, also handing on the observed choices at
/// the returned model when the fit computed them (the likelihood estimator's kept round, unless
/// it was the last round a cap allows): what the Laplace posterior at that model needs
/// ([`crate::laplace::Posterior::of_result_from`]). Keeping them costs one more round's data
/// (~7.5 MB on a month of sessions) while the fit runs.
pub fn infer_keeping_choices(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    from: Option<&StartPoint>,
    progress: &mut dyn FnMut(Progress),
) -> Result<(InferenceResult, Option<ModelChoices>)> {
    run(
        settings,
        catalogue,
        tasks,
        observations,
        from,
        true,
        progress,
    )
}

/// One job from θ = 0, K = 1, or from `from` (see [`infer_from`]); with the kept model's
/// choice data when `keep_choices` and the fit has them.
fn run(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    from: Option<&StartPoint>,
    keep_choices: bool,
    progress: &mut dyn FnMut(Progress),
) -> Result<(InferenceResult, Option<ModelChoices>)> {
    let start = Instant::now();
    settings.validate()?;
    if observations.is_empty() {
        return Err(Error::NoSessions);
    }
    let obs = check_observations(catalogue, tasks, observations)?;
    if !catalogue.is_product() {
        return Err(Error::invalid(
            "catalogue",
            "every group must offer every variant the catalogue has",
        ));
    }
    let mut job = Job::new(settings, catalogue, tasks, obs);
    job.keep_choices = keep_choices;
    let mut est = Estimate::start(tasks.len());
    let warm_alpha = warm::start(&mut job, &mut est, from);
    let run_mm =
        settings.estimator == Estimator::MaxMargin || (settings.likelihood_warm_start && !job.warm);
    if run_mm {
        max_margin::run(&mut job, &mut est, progress)?;
    }
    let mm = run_mm.then(|| (est.theta.clone(), est.k.clone()));
    let mut alpha = warm_alpha.unwrap_or_else(|| est.records.last().map_or(1.0, |r| r.nll.alpha));
    if settings.estimator == Estimator::Likelihood {
        likelihood_rounds::run(&mut job, &mut est, &mut alpha, progress)?;
    }
    let choices = est.choices.take().map(|data| ModelChoices {
        theta: est.theta.clone(),
        k: est.k.clone(),
        tasks: tasks.iter().map(|t| t.name.clone()).collect(),
        scale: job.scale,
        data,
    });
    Ok((finish(job, est, mm, alpha, start), choices))
}

/// The result: each record's distance to its phase's final θ, timings, and the final model.
fn finish(
    mut job: Job<'_>,
    est: Estimate,
    mm: Option<(Vec<f64>, Vec<f64>)>,
    alpha: f64,
    start: Instant,
) -> InferenceResult {
    let Estimate {
        theta,
        k,
        mut records,
        converged,
        status,
        choices: _,
    } = est;
    // Each phase's convergence is measured against that phase's own final θ (thesis Fig. 5.4).
    let final_c = centre(&theta).theta;
    let final_mm = mm
        .as_ref()
        .map_or_else(|| final_c.clone(), |m| centre(&m.0).theta);
    for r in &mut records {
        let c = centre(&r.theta).theta;
        let final_c = if r.phase == Estimator::MaxMargin {
            &final_mm
        } else {
            &final_c
        };
        r.mse_to_final = c
            .iter()
            .zip(final_c.iter())
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            / N_FEATURES as f64;
    }
    job.timings.total_ms = start.elapsed().as_secs_f64() * 1e3;
    let choices = job
        .obs
        .iter()
        .map(|(_, o)| o.trajectory.choices().len())
        .sum();
    InferenceResult {
        estimator: job.settings.estimator,
        feature_names: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        theta_by_name: FEATURE_NAMES
            .iter()
            .zip(&theta)
            .map(|(n, v)| (n.to_string(), *v))
            .collect(),
        theta_centred: centre(&theta),
        theta,
        k: job.k_map(&k),
        alpha,
        iterations: records,
        max_margin_k: mm.as_ref().map(|m| job.k_map(&m.1)),
        max_margin_theta: mm.map(|m| m.0),
        converged,
        solver_status: status,
        exact_planning: job.exact,
        sessions: job.obs.len(),
        choices,
        timings: job.timings,
        uncertainty: None,
        next_session: None,
    }
}

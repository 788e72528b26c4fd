//! One inference job's shared state: the validated observations with their mean feature sums
//! and block scales, a planner per task for each iterate, the diagnostics every iteration
//! records, and the estimate carried from phase to phase.
use std::collections::BTreeMap;
use std::time::Instant;

use super::result::{IterationRecord, Timings};
use super::settings::{Estimator, Settings};
use crate::catalogue::Catalogue;
use crate::error::Result;
use crate::features::N_FEATURES;
use crate::likelihood::{ChoiceQ, NllReport, fit_alpha, observation_qs, report};
use crate::mnl::MnlChoice;
use crate::observation::Observation;
use crate::planner::Planner;
use crate::task::{Task, omega};

/// Feature-block scales s_b (see the module documentation).
pub(crate) fn block_scales(mu_hat: &[Option<[f64; N_FEATURES]>], on: bool) -> [f64; N_FEATURES] {
    const BLOCKS: [(usize, usize); 10] = [
        (0, 8),
        (8, 4),
        (12, 1),
        (13, 2),
        (15, 2),
        (17, 2),
        (19, 8),
        (27, 8),
        (35, 8),
        (43, 11),
    ];
    let mut s = [1.0; N_FEATURES];
    if !on {
        return s;
    }
    for (start, len) in BLOCKS {
        let m = mu_hat
            .iter()
            .flatten()
            .flat_map(|mu| mu[start..start + len].iter())
            .fold(0.0f64, |a, v| a.max(v.abs()));
        let m = if m > 1e-9 { m } else { 1.0 };
        s[start..start + len].iter_mut().for_each(|x| *x = m);
    }
    s
}

/// The inputs of a job and what it accumulates across phases.
pub(super) struct Job<'a> {
    pub(super) settings: &'a Settings,
    pub(super) catalogue: &'a Catalogue,
    pub(super) tasks: &'a [Task],
    pub(super) obs: Vec<(usize, &'a Observation)>,
    /// Mean observed feature sum μ̂ of each task (`None`: no sessions of it).
    pub(super) mu_hat: Vec<Option<[f64; N_FEATURES]>>,
    /// Feature-block scales s_b.
    pub(super) scale: [f64; N_FEATURES],
    /// Tasks with sessions (the others get no planner).
    active: Vec<bool>,
    pub(super) timings: Timings,
    /// Whether every plan so far was exact.
    pub(super) exact: bool,
    /// The most iterations this job can take (for progress).
    pub(super) max_total: usize,
    /// Whether the estimate starts from an earlier model (see `warm`): the likelihood rounds
    /// then skip the myopic round and may settle after one refit.
    pub(super) warm: bool,
    /// Whether to keep the kept round's choice data for the posterior (see
    /// [`crate::laplace::ModelChoices`]): they cost a round's data (~7.5 MB on a month of
    /// sessions) from that round to the end of the fit.
    pub(super) keep_choices: bool,
}

impl<'a> Job<'a> {
    /// The job for validated observations (pairs of task index and observation): the mean
    /// observed feature sum μ̂ of every task and the feature-block scales.
    pub(super) fn new(
        settings: &'a Settings,
        catalogue: &'a Catalogue,
        tasks: &'a [Task],
        obs: Vec<(usize, &'a Observation)>,
    ) -> Job<'a> {
        let nt = tasks.len();
        let mut mu_hat: Vec<Option<[f64; N_FEATURES]>> = vec![None; nt];
        let mut counts = vec![0usize; nt];
        for (ti, o) in &obs {
            let mu = o.trajectory.feature_sum();
            let acc = mu_hat[*ti].get_or_insert([0.0; N_FEATURES]);
            for f in 0..N_FEATURES {
                acc[f] += mu[f];
            }
            counts[*ti] += 1;
        }
        for (m, &c) in mu_hat.iter_mut().zip(&counts) {
            if let Some(m) = m {
                m.iter_mut().for_each(|v| *v /= c as f64);
            }
        }
        let scale = block_scales(&mu_hat, settings.scale_features);
        let active: Vec<bool> = counts.iter().map(|&c| c > 0).collect();
        let max_total = match (settings.estimator, settings.likelihood_warm_start) {
            (Estimator::MaxMargin, _) => settings.max_iterations + 1,
            (Estimator::Likelihood, false) => settings.likelihood_iterations + 1,
            (Estimator::Likelihood, true) => {
                settings.max_iterations + settings.likelihood_iterations + 1
            }
        };
        Job {
            settings,
            catalogue,
            tasks,
            obs,
            mu_hat,
            scale,
            active,
            timings: Timings::default(),
            exact: true,
            max_total,
            warm: false,
            keep_choices: false,
        }
    }

    /// Plans every task with sessions under θ, K and calls `visit(job, task, planner)`, one
    /// planner at a time: each holds tables of tens of MB on long sessions of short activities,
    /// and six of them alive at once were most of a job's memory. Each planner's questions come
    /// in the order they did when all were built first, so its answers are the same.
    pub(super) fn each_planner(
        &mut self,
        theta: &[f64],
        k: &[f64],
        mut visit: impl FnMut(&Job<'a>, usize, &mut Planner),
    ) -> Result<()> {
        let t0 = Instant::now();
        let mut exact = true;
        let job: &Job<'a> = self;
        for (i, t) in job.tasks.iter().enumerate() {
            if !job.active[i] {
                continue;
            }
            let w = omega(theta, k[i], t);
            let mut p = Planner::new(job.catalogue, t.session_length_s, &w, job.settings.planner)?;
            visit(job, i, &mut p);
            exact &= p.is_exact();
        }
        self.exact &= exact;
        self.timings.planning_ms += t0.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    /// Q* at every choice of task `ti`'s observations, into their slots of `per_obs` (one per
    /// observation, so that flattening gives observation order).
    pub(super) fn qs_of(&self, ti: usize, p: &mut Planner, per_obs: &mut [Vec<ChoiceQ>]) {
        for (slot, &(t, o)) in per_obs.iter_mut().zip(&self.obs) {
            if t == ti {
                *slot = observation_qs(self.catalogue, p, t, o);
            }
        }
    }

    /// The training NLL report of choice Q-values (in observation order) at the fitted α.
    pub(super) fn diagnostics(&mut self, per_obs: Vec<Vec<ChoiceQ>>) -> NllReport {
        let t0 = Instant::now();
        let qs: Vec<ChoiceQ> = per_obs.into_iter().flatten().collect();
        let alpha = self.settings.alpha.unwrap_or_else(|| fit_alpha(&qs));
        let rep = report(&qs, alpha, self.tasks);
        self.timings.planning_ms += t0.elapsed().as_secs_f64() * 1e3;
        rep
    }

    pub(super) fn k_map(&self, k: &[f64]) -> BTreeMap<String, f64> {
        self.tasks
            .iter()
            .zip(k)
            .map(|(t, &v)| (t.name.clone(), v))
            .collect()
    }
}

/// The estimate carried from phase to phase and the iterations recorded so far.
pub(super) struct Estimate {
    /// θ in SPEC units.
    pub(super) theta: Vec<f64>,
    /// K per task.
    pub(super) k: Vec<f64>,
    pub(super) records: Vec<IterationRecord>,
    /// Whether constraint generation stopped because nothing was violated.
    pub(super) converged: bool,
    /// The last solver's status.
    pub(super) status: String,
    /// The choice data at `theta`, `k`, when the job keeps them (see `Job::keep_choices`).
    pub(super) choices: Option<Vec<MnlChoice>>,
}

impl Estimate {
    /// θ = 0, K = 1, nothing recorded.
    pub(super) fn start(n_tasks: usize) -> Estimate {
        Estimate {
            theta: vec![0.0; N_FEATURES],
            k: vec![1.0; n_tasks],
            records: Vec::new(),
            converged: false,
            status: String::from("Unsolved"),
            choices: None,
        }
    }
}

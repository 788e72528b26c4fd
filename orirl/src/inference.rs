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
//! additionally use [`crate::features::centre`].
use std::collections::BTreeMap;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{CentredTheta, FEATURE_NAMES, N_FEATURES, add_phi, centre};
use crate::likelihood::{
    ChoiceQ, MnlChoice, NllReport, choice_qs, fit_alpha, kind_index, kinds, mnl_objective, report,
};
use crate::newton::{mnl_objective_hessian, newton};
use crate::optimize::lbfgs;
use crate::planner::{Planner, PlannerOptions, dot};
use crate::qp::{Constraint, solve};
use crate::task::{Task, omega};
use crate::trajectory::Trajectory;

/// L-BFGS steps of a likelihood round before Newton takes over (see `infer`).
const LBFGS_STEPS: usize = 60;

/// Which estimator produced (or should produce) a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// The thesis's max-margin ORIRL (eq. 4.5–4.6).
    MaxMargin,
    /// Max-margin refined by maximising the Boltzmann likelihood over θ, K (default: it predicts
    /// held-out choices better; see the quality tests).
    #[default]
    Likelihood,
}

impl Estimator {
    /// Wire name, `max_margin` or `likelihood`.
    pub fn as_str(self) -> &'static str {
        match self {
            Estimator::MaxMargin => "max_margin",
            Estimator::Likelihood => "likelihood",
        }
    }
}

/// The margin m(μ̂, μ(π)) of the max-margin constraints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Margin {
    /// m = `margin` for every generated policy.
    Constant,
    /// m = `margin`·‖μ̂ − μ(π)‖₂ in scaled units: far-away policies must lose by more (the
    /// structured margin of thesis §4.3; it also predicts held-out choices better).
    #[default]
    FeatureDistance,
}

/// Inference settings; build with [`Settings::builder`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Estimator (default likelihood).
    pub estimator: Estimator,
    /// B, weight of ‖K − 1‖² (default 1.0).
    pub b: f64,
    /// C, weight of the slacks Σξ (default 10.0).
    pub c: f64,
    /// Margin size (default 1.0).
    pub margin: f64,
    /// Margin function (default feature_distance).
    pub margin_kind: Margin,
    /// Boltzmann α for the reported NLL; `None` fits it by maximum likelihood (default None).
    pub alpha: Option<f64>,
    /// A constraint counts as violated when it is short by more than this (default 1e-3).
    pub tolerance: f64,
    /// Cap on constraint-generation iterations (default 15).
    pub max_iterations: usize,
    /// Likelihood rounds (each re-plans the continuations, then refits) (default 6).
    pub likelihood_iterations: usize,
    /// Ridge on scaled θ′ and K in the likelihood fit (default 0.5).
    pub ridge: f64,
    /// Start the likelihood fit from the max-margin solution instead of θ = 0 (default false).
    pub likelihood_warm_start: bool,
    /// Rescale feature blocks inside the QP and the fit (default true).
    pub scale_features: bool,
    /// Planner options (exactness cap, beam width).
    pub planner: PlannerOptions,
    /// Iteration cap of the numerical solver: Clarabel for the max-margin QP, the likelihood
    /// fit's steps (at most 60 L-BFGS steps, then Newton steps up to the cap) (default 200). A
    /// QP that stops at the cap fails the job with [`Error::Solver`] `{ status: "MaxIterations",
    /// .. }`; a likelihood fit that stops at it keeps its (improved) point and says so in
    /// `solver_status`, except that a cap of 0 or 1 always fails. So `solver_max_iter(1)` deterministically
    /// makes any inference fail, whichever the estimator: the way to force a failed job.
    pub solver_max_iter: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            estimator: Estimator::Likelihood,
            b: 1.0,
            c: 10.0,
            margin: 1.0,
            margin_kind: Margin::FeatureDistance,
            alpha: None,
            tolerance: 1e-3,
            max_iterations: 15,
            likelihood_iterations: 6,
            ridge: 0.5,
            likelihood_warm_start: false,
            scale_features: true,
            planner: PlannerOptions::default(),
            solver_max_iter: 200,
        }
    }
}

impl Settings {
    /// A builder starting from the defaults.
    pub fn builder() -> SettingsBuilder {
        SettingsBuilder(Settings::default())
    }

    /// Checks every value is in range.
    pub fn validate(&self) -> Result<()> {
        let pos = |f: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(f, format!("{v} must be positive")))
            }
        };
        pos("b", self.b)?;
        pos("c", self.c)?;
        pos("margin", self.margin)?;
        pos("tolerance", self.tolerance)?;
        if let Some(a) = self.alpha {
            pos("alpha", a)?;
        }
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::invalid("ridge", "must be ≥ 0"));
        }
        if self.max_iterations == 0 {
            return Err(Error::invalid("max_iterations", "must be at least 1"));
        }
        if self.planner.beam_width == 0 {
            return Err(Error::invalid("planner.beam_width", "must be at least 1"));
        }
        Ok(())
    }
}

/// Builder for [`Settings`].
#[derive(Debug, Clone)]
pub struct SettingsBuilder(Settings);

macro_rules! setter {
    ($name:ident, $t:ty, $doc:literal) => {
        #[doc = $doc]
        pub fn $name(mut self, v: $t) -> Self {
            self.0.$name = v;
            self
        }
    };
}

impl SettingsBuilder {
    setter!(estimator, Estimator, "Sets the estimator.");
    setter!(b, f64, "Sets B.");
    setter!(c, f64, "Sets C.");
    setter!(margin, f64, "Sets the margin size.");
    setter!(margin_kind, Margin, "Sets the margin function.");
    setter!(alpha, Option<f64>, "Fixes α (or `None` to fit it).");
    setter!(tolerance, f64, "Sets the violation tolerance.");
    setter!(max_iterations, usize, "Sets the constraint-generation cap.");
    setter!(
        likelihood_iterations,
        usize,
        "Sets the likelihood refinement rounds."
    );
    setter!(ridge, f64, "Sets the likelihood ridge.");
    setter!(
        likelihood_warm_start,
        bool,
        "Warm-starts the likelihood fit at the max-margin solution."
    );
    setter!(
        scale_features,
        bool,
        "Turns feature-block scaling on or off."
    );
    setter!(planner, PlannerOptions, "Sets the planner options.");
    setter!(
        solver_max_iter,
        u32,
        "Sets Clarabel's iteration cap (0/1 forces a solver failure)."
    );

    /// Validates and returns the settings.
    pub fn build(self) -> Result<Settings> {
        self.0.validate()?;
        Ok(self.0)
    }
}

/// One observed session: the task it ran under and its trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Task (advice set) name.
    pub task: String,
    /// The session.
    pub trajectory: Trajectory,
}

/// Progress of a running inference, reported once per iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Progress {
    /// 1-based iteration about to run.
    pub iteration: usize,
    /// The most iterations this job can take.
    pub max_iterations: usize,
}

/// Diagnostics of one iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// 0-based index over all iterations of the job.
    pub iteration: usize,
    /// Which estimator's phase produced it.
    pub phase: Estimator,
    /// θ (SPEC units, raw).
    pub theta: Vec<f64>,
    /// K by task name.
    pub k: BTreeMap<String, f64>,
    /// Boltzmann NLL of the training choices at the ML-fitted (or fixed) α.
    pub nll: NllReport,
    /// MSE of the block-centred θ to its phase's final block-centred θ (max-margin iterations
    /// against the max-margin result, likelihood rounds against the final result).
    pub mse_to_final: f64,
    /// Max-margin constraints so far (0 in the likelihood phase).
    pub constraints: usize,
}

/// Wall-clock timings in milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Whole job.
    pub total_ms: f64,
    /// Planning and Q-values.
    pub planning_ms: f64,
    /// QP solves.
    pub qp_ms: f64,
    /// Likelihood fits.
    pub likelihood_ms: f64,
}

/// The outcome of one inference job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InferenceResult {
    /// The estimator of `theta` and `k`.
    pub estimator: Estimator,
    /// Feature names in the order of the θ vectors.
    pub feature_names: Vec<String>,
    /// θ in SPEC units (what the planner and ranking use), in feature order.
    pub theta: Vec<f64>,
    /// θ by feature name.
    pub theta_by_name: BTreeMap<String, f64>,
    /// θ block-centred for reports (SPEC §3) with the per-activity constant kept aside.
    pub theta_centred: CentredTheta,
    /// K by task name.
    pub k: BTreeMap<String, f64>,
    /// α fitted by maximum likelihood on the training choices (or the fixed one).
    pub alpha: f64,
    /// Per-iteration diagnostics (max-margin iterations, then likelihood rounds).
    pub iterations: Vec<IterationRecord>,
    /// The thesis's max-margin θ, when max-margin ran (as the estimator or as warm start).
    pub max_margin_theta: Option<Vec<f64>>,
    /// The max-margin K, when max-margin ran.
    pub max_margin_k: Option<BTreeMap<String, f64>>,
    /// Whether constraint generation stopped because nothing was violated (not at the cap).
    pub converged: bool,
    /// Clarabel's status of the last QP.
    pub solver_status: String,
    /// Whether every plan was exact (no beam search).
    pub exact_planning: bool,
    /// Sessions learned from.
    pub sessions: usize,
    /// Observed choices learned from.
    pub choices: usize,
    /// Timings.
    pub timings: Timings,
}

impl InferenceResult {
    /// k of a task (1 when the task was not in the job).
    pub fn k_of(&self, task: &str) -> f64 {
        self.k.get(task).copied().unwrap_or(1.0)
    }
}

/// Validates observations against tasks and catalogue; returns (task index, observation).
pub(crate) fn check_observations<'a>(
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &'a [Observation],
) -> Result<Vec<(usize, &'a Observation)>> {
    for t in tasks {
        t.validate()?;
    }
    observations
        .iter()
        .map(|o| {
            let ti = tasks
                .iter()
                .position(|t| t.name == o.task)
                .ok_or_else(|| Error::UnknownTask(o.task.clone()))?;
            if o.trajectory.steps.len() > crate::trajectory::MAX_ACTIVITIES {
                return Err(Error::invalid("trajectory.steps", "too many activities"));
            }
            for s in &o.trajectory.steps {
                if !s.duration_s.is_finite()
                    || !(0.0..=crate::trajectory::MAX_ACTIVITY_S).contains(&s.duration_s)
                {
                    return Err(Error::invalid(
                        "trajectory.steps.duration_s",
                        format!("{} is not a plausible duration", s.duration_s),
                    ));
                }
                let spec = catalogue
                    .options()
                    .get(s.option)
                    .ok_or_else(|| Error::UnknownOption(format!("#{}", s.option)))?;
                if spec.group != s.group || spec.variant != s.variant {
                    return Err(Error::UnknownOption(spec.id.clone()));
                }
            }
            Ok((ti, o))
        })
        .collect()
}

/// Feature-block scales s_b (see the module documentation).
fn block_scales(mu_hat: &[Option<[f64; N_FEATURES]>], on: bool) -> [f64; N_FEATURES] {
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

struct Job<'a> {
    settings: &'a Settings,
    catalogue: &'a Catalogue,
    tasks: &'a [Task],
    obs: Vec<(usize, &'a Observation)>,
    active: Vec<bool>,
    timings: Timings,
    exact: bool,
}

impl Job<'_> {
    fn planners(&mut self, theta: &[f64], k: &[f64]) -> Result<Vec<Option<Planner>>> {
        let t0 = Instant::now();
        let mut out = Vec::with_capacity(self.tasks.len());
        for (i, t) in self.tasks.iter().enumerate() {
            if self.active[i] {
                let w = omega(theta, k[i], t);
                out.push(Some(Planner::new(
                    self.catalogue,
                    t.session_length_s,
                    &w,
                    self.settings.planner,
                )?));
            } else {
                out.push(None);
            }
        }
        self.timings.planning_ms += t0.elapsed().as_secs_f64() * 1e3;
        Ok(out)
    }

    fn diagnostics(&mut self, planners: &mut [Option<Planner>]) -> (Vec<ChoiceQ>, NllReport) {
        let t0 = Instant::now();
        let qs = choice_qs(self.catalogue, planners, &self.obs);
        let alpha = self.settings.alpha.unwrap_or_else(|| fit_alpha(&qs));
        let rep = report(&qs, alpha, self.tasks);
        self.exact &= planners.iter().flatten().all(|p| p.is_exact());
        self.timings.planning_ms += t0.elapsed().as_secs_f64() * 1e3;
        (qs, rep)
    }

    fn k_map(&self, k: &[f64]) -> BTreeMap<String, f64> {
        self.tasks
            .iter()
            .zip(k)
            .map(|(t, &v)| (t.name.clone(), v))
            .collect()
    }
}

/// ψ = φ(s′) of every action kind (no continuation), for the first likelihood round.
fn myopic_features(
    catalogue: &Catalogue,
    s: &crate::features::Counts,
) -> Vec<crate::planner::ActionFeatures> {
    let mut out = Vec::with_capacity(64);
    for g in catalogue.groups() {
        for v in catalogue.variants() {
            for b in crate::features::DurationBucket::ALL {
                let mut psi = [0.0; N_FEATURES];
                add_phi(s, g, v, b, b.representative_seconds(), 1.0, &mut psi);
                out.push(crate::planner::ActionFeatures {
                    group: g,
                    variant: v,
                    bucket: b,
                    q: 0.0,
                    psi,
                });
            }
        }
    }
    out
}

/// Runs one inference job. `progress` is called before every iteration.
pub fn infer(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    progress: &mut dyn FnMut(Progress),
) -> Result<InferenceResult> {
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
    let mut job = Job {
        settings,
        catalogue,
        tasks,
        obs,
        active,
        timings: Timings::default(),
        exact: true,
    };
    let max_total = match (settings.estimator, settings.likelihood_warm_start) {
        (Estimator::MaxMargin, _) => settings.max_iterations + 1,
        (Estimator::Likelihood, false) => settings.likelihood_iterations + 1,
        (Estimator::Likelihood, true) => {
            settings.max_iterations + settings.likelihood_iterations + 1
        }
    };

    let mut theta = vec![0.0; N_FEATURES];
    let mut k = vec![1.0; nt];
    let mut xi = vec![0.0; nt];
    let mut constraints: Vec<Constraint> = Vec::new();
    let mut records: Vec<IterationRecord> = Vec::new();
    let mut converged = false;
    let mut status = String::from("Unsolved");
    let mut iteration = 0usize;
    let run_mm = settings.estimator == Estimator::MaxMargin || settings.likelihood_warm_start;
    if run_mm {
        loop {
            progress(Progress {
                iteration: iteration + 1,
                max_iterations: max_total,
            });
            let mut planners = job.planners(&theta, &k)?;
            let (_, rep) = job.diagnostics(&mut planners);
            records.push(IterationRecord {
                iteration,
                phase: Estimator::MaxMargin,
                theta: theta.clone(),
                k: job.k_map(&k),
                nll: rep,
                mse_to_final: 0.0,
                constraints: constraints.len(),
            });
            if iteration >= settings.max_iterations {
                break;
            }
            // Constraint generation: the optimal policy of each task under the current ω_i.
            let t0 = Instant::now();
            let mut added = 0;
            for ti in 0..nt {
                let (Some(p), Some(mh)) = (planners[ti].as_mut(), mu_hat[ti].as_ref()) else {
                    continue;
                };
                let mu_pi = p.optimal_feature_sum(&Default::default());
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
                let achieved = dot(&theta, &dmu) + k[ti] * dr;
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
            job.timings.planning_ms += t0.elapsed().as_secs_f64() * 1e3;
            if added == 0 {
                converged = true;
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
            status = sol.status;
            theta = sol
                .theta_scaled
                .iter()
                .zip(&scale)
                .map(|(t, s)| t / s)
                .collect();
            k = sol.k;
            xi = sol.xi;
            iteration += 1;
        }
    }
    let mm = run_mm.then(|| (theta.clone(), k.clone()));
    let mut alpha = records.last().map_or(1.0, |r| r.nll.alpha);

    if settings.estimator == Estimator::Likelihood {
        let t0 = Instant::now();
        // Start at zero, or at the max-margin solution at its fitted α (α is absorbed into θ, K).
        let mut z: Vec<f64> = if settings.likelihood_warm_start {
            let a0 = if alpha > 0.0 { alpha } else { 1.0 };
            theta
                .iter()
                .zip(&scale)
                .map(|(t, s)| a0 * t * s)
                .chain(k.iter().map(|v| a0 * v))
                .collect()
        } else {
            vec![0.0; N_FEATURES]
                .into_iter()
                .chain(std::iter::repeat_n(1.0, nt))
                .collect()
        };
        let mut best: Option<(f64, Vec<f64>, Vec<f64>, f64)> = None;
        let (kind_list, log_mult) = kinds(catalogue);
        let first = records.len();
        for round in 0..=settings.likelihood_iterations {
            progress(Progress {
                iteration: records.len() + 1,
                max_iterations: max_total,
            });
            let th: Vec<f64> = z[..N_FEATURES]
                .iter()
                .zip(&scale)
                .map(|(t, s)| t / s)
                .collect();
            let kk = z[N_FEATURES..].to_vec();
            let mut planners = job.planners(&th, &kk)?;
            let mut settled = false;
            if round > 0 || first == 0 {
                let (_, rep) = job.diagnostics(&mut planners);
                let total = rep.total.sum;
                // Settled: the training NLL no longer improves by 0.001 per action.
                settled = best
                    .as_ref()
                    .is_some_and(|b| b.0 - total < 1e-3 * rep.total.actions.max(1) as f64)
                    && round > 1;
                if best.as_ref().is_none_or(|b| total < b.0) {
                    best = Some((total, th.clone(), kk.clone(), rep.alpha));
                }
                records.push(IterationRecord {
                    iteration: records.len(),
                    phase: Estimator::Likelihood,
                    theta: th,
                    k: job.k_map(&kk),
                    nll: rep,
                    mse_to_final: 0.0,
                    constraints: 0,
                });
            }
            if round == settings.likelihood_iterations || settled {
                break;
            }
            // ψ of every action kind at every observed choice, under the current continuations:
            // with them fixed, Q* = ω·ψ is linear and the choice likelihood is concave.
            let tp = Instant::now();
            // From θ = 0 the first continuations (plans under ω = R alone) say little about the
            // patient, so the first round fits the myopic model Q ≈ ω·φ(s′) to get a sensible
            // start; every later round uses the optimal continuations.
            let myopic = round == 0 && !settings.likelihood_warm_start;
            let mut data = Vec::new();
            for &(ti, o) in &job.obs {
                let Some(p) = planners[ti].as_mut() else {
                    continue;
                };
                let r = tasks[ti].reward();
                for c in o.trajectory.choices() {
                    let af = if myopic {
                        myopic_features(catalogue, &c.state)
                    } else {
                        p.action_features(&c.state)
                    };
                    let mut psi: Vec<[f64; N_FEATURES]> = af
                        .iter()
                        .map(|a| {
                            let mut x = a.psi;
                            x.iter_mut().zip(&scale).for_each(|(v, s)| *v /= s);
                            x
                        })
                        .collect();
                    let mut rr: Vec<f64> = af.iter().map(|a| dot(&r, &a.psi)).collect();
                    psi.push([0.0; N_FEATURES]);
                    rr.push(0.0);
                    let mut lm = log_mult.clone();
                    lm.push(0.0);
                    data.push(MnlChoice::new(
                        ti,
                        psi,
                        rr,
                        lm,
                        kind_index(catalogue, &kind_list, &c.action),
                    ));
                }
            }
            job.timings.planning_ms += tp.elapsed().as_secs_f64() * 1e3;
            let ridge = settings.ridge;
            // L-BFGS first: cheap steps, and enough on well-conditioned data. Where it has not
            // converged within LBFGS_STEPS (long histories make the problem badly conditioned),
            // Newton steps finish from its point. A cap of 0 or 1 is kept as is so that it
            // deterministically forces a failure.
            let cap = settings.solver_max_iter as usize;
            let before = z.clone();
            let objective = |x: &[f64], g: &mut [f64]| mnl_objective(&data, nt, ridge, x, g);
            let (z1, converged) = lbfgs(objective, z, cap.min(LBFGS_STEPS), 1e-5);
            let (znew, ok) = if converged || cap <= 1 {
                (z1, converged)
            } else {
                newton(
                    |x, g, h| mnl_objective_hessian(&data, nt, ridge, x, g, h),
                    z1,
                    cap,
                    1e-10,
                )
            };
            if !ok && cap <= 1 {
                return Err(Error::Solver {
                    status: "MaxIterations".into(),
                    iteration: records.len(),
                });
            }
            // Beyond a forced cap, an unconverged fit still improved the likelihood; keep it and say so.
            status = if ok {
                "Solved".into()
            } else {
                "MaxIterations (likelihood fit stopped at its cap)".into()
            };
            z = znew;
            let change = z
                .iter()
                .zip(&before)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if change < 1e-5 {
                break;
            }
        }
        if let Some(b) = best {
            theta = b.1;
            k = b.2;
            alpha = b.3;
        }
        job.timings.likelihood_ms += t0.elapsed().as_secs_f64() * 1e3;
    }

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
    Ok(InferenceResult {
        estimator: settings.estimator,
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
    })
}

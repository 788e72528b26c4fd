//! What an inference job reports: progress, per-iteration diagnostics, timings and the result.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::settings::Estimator;
use crate::features::CentredTheta;
use crate::likelihood::NllReport;
use crate::uncertainty::{NextSession, Uncertainty};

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
    /// How sure the model is (`orirl::informative::annotate` fills it for stored versions;
    /// absent from versions stored before it).
    #[serde(default)]
    pub uncertainty: Option<Uncertainty>,
    /// Which advice set's next session is expected to teach the model most (filled likewise).
    #[serde(default)]
    pub next_session: Option<NextSession>,
}

impl InferenceResult {
    /// k of a task (1 when the task was not in the job).
    pub fn k_of(&self, task: &str) -> f64 {
        self.k.get(task).copied().unwrap_or(1.0)
    }
}

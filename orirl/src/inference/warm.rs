//! Warm starts: a job that starts from an earlier model of the same patient (the current model,
//! one session older, in the nightly job; the previous rung of the prediction experiment)
//! instead of θ = 0, K = 1.
//!
//! The likelihood rounds start at the earlier θ, K times its α (the fit absorbs α into the
//! scale of θ, K; the reported α is the one the true Q* fits best), skip the myopic round and
//! may settle after one refit: the same stopping rule then decides the end. tests/warm_start.rs
//! checks the held-out NLL of a warm-started model against a cold one's (within 0.005 nats per
//! choice on a month of sessions).
//!
//! Max-margin starts cold whatever it is given. Its QP's solution depends only on the constraint
//! set, not on the iterate it started from, and constraint generation stops at its cap on a
//! month of sessions: seeded with an earlier θ alone it ends at another, not closer, point
//! (held-out NLL 0.08 nats per choice away from the cold fit's in that test). Warm-starting it
//! would mean carrying the earlier job's constraints (its policies' feature sums) in the model.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::job::{Estimate, Job};
use super::{InferenceResult, Observation, Progress, Settings};
use crate::catalogue::Catalogue;
use crate::error::Result;
use crate::features::N_FEATURES;
use crate::task::Task;

/// Where a warm start begins: an earlier model's θ (SPEC units), K by task name and α. It is
/// all of an [`InferenceResult`] a start reads, so a caller can keep a model to start a later
/// job from (the server keeps its shadow candidate's) without the rest of the result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartPoint {
    /// θ in SPEC units, in feature order.
    pub theta: Vec<f64>,
    /// K by task name.
    pub k: BTreeMap<String, f64>,
    /// The fitted α.
    pub alpha: f64,
}

impl StartPoint {
    /// k of a task (1 for a task the model did not learn).
    pub fn k_of(&self, task: &str) -> f64 {
        self.k.get(task).copied().unwrap_or(1.0)
    }
}

impl From<&InferenceResult> for StartPoint {
    fn from(r: &InferenceResult) -> StartPoint {
        StartPoint {
            theta: r.theta.clone(),
            k: r.k.clone(),
            alpha: r.alpha,
        }
    }
}

/// Runs one inference job starting from `from`, an earlier model (of other or fewer
/// observations) of the same catalogue: θ in `from.theta`, K by task name (1 for tasks it did
/// not learn), α. A cold start for max-margin (see the module documentation) and when `from`
/// is not finite.
pub fn infer_from(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    from: impl Into<StartPoint>,
    progress: &mut dyn FnMut(Progress),
) -> Result<InferenceResult> {
    let from: StartPoint = from.into();
    let (result, _) = super::run(
        settings,
        catalogue,
        tasks,
        observations,
        Some(&from),
        false,
        progress,
    )?;
    Ok(result)
}

/// Seeds `est` from `from` for the likelihood phase (setting `job.warm`); returns the α it
/// starts with (`None`: a cold start).
pub(super) fn start(
    job: &mut Job<'_>,
    est: &mut Estimate,
    from: Option<&StartPoint>,
) -> Option<f64> {
    use super::Estimator::*;
    if job.settings.estimator == MaxMargin {
        return None;
    }
    let from = from.filter(|f| {
        f.theta.len() == N_FEATURES
            && f.theta.iter().chain(f.k.values()).all(|v| v.is_finite())
            && f.alpha.is_finite()
            && f.alpha > 0.0
    })?;
    est.theta = from.theta.clone();
    est.k = job.tasks.iter().map(|t| from.k_of(&t.name)).collect();
    job.warm = true;
    Some(from.alpha)
}

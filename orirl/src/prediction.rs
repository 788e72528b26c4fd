//! The prediction experiment of thesis Fig. 5.3: for n = 1 … N−1, learn from the first n
//! sessions and predict session n+1's total duration as that of the optimal policy for its task.
use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::Counts;
use crate::inference::{InferenceResult, Settings, infer, infer_from};
use crate::observation::Observation;
use crate::planner::Planner;
use crate::task::{Task, omega};

/// The prediction for one session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictionPoint {
    /// Sessions learned from.
    pub n: usize,
    /// Task of the predicted session.
    pub task: String,
    /// Duration of the optimal policy, seconds (representative bucket seconds).
    pub predicted_s: f64,
    /// Measured duration of the session, seconds.
    pub actual_s: f64,
    /// (predicted − actual)².
    pub squared_error: f64,
}

/// Total seconds of the optimal policy for `task` under a learned model, from the start state.
pub fn predicted_duration(
    catalogue: &Catalogue,
    task: &Task,
    model: &InferenceResult,
    settings: &Settings,
) -> Result<f64> {
    let w = omega(&model.theta, model.k_of(&task.name), task);
    let mut p = Planner::new(catalogue, task.session_length_s, &w, settings.planner)?;
    Ok(p.optimal_steps(&Counts::default())
        .iter()
        .map(|s| s.2.representative_seconds())
        .sum())
}

/// Runs the experiment over `observations` in order; one point per n = 1 … N−1.
pub fn prediction_experiment(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
) -> Result<Vec<PredictionPoint>> {
    if observations.len() < 2 {
        return Err(Error::NoSessions);
    }
    let all: Vec<usize> = (1..observations.len()).collect();
    prediction_experiment_at(settings, catalogue, tasks, observations, &all)
}

/// The experiment at chosen training sizes only (each n in 1 … N−1), for long histories where
/// every n would make the experiment quadratic in the sessions.
pub fn prediction_experiment_at(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    points: &[usize],
) -> Result<Vec<PredictionPoint>> {
    experiment(
        settings,
        catalogue,
        tasks,
        observations,
        points,
        None,
        false,
    )
    .map(|r| r.0)
}

/// [`prediction_experiment_at`] with warm starts (see [`infer_from`]): the model of each point
/// starts from the previous point's (the first from `from`, or cold without it), which learned
/// from a prefix of the same sessions. Also returns the last point's model, a start for a fit on
/// the whole history.
pub fn prediction_experiment_chained(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    points: &[usize],
    from: Option<&InferenceResult>,
) -> Result<(Vec<PredictionPoint>, Option<InferenceResult>)> {
    experiment(settings, catalogue, tasks, observations, points, from, true)
}

fn experiment(
    settings: &Settings,
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &[Observation],
    points: &[usize],
    from: Option<&InferenceResult>,
    chained: bool,
) -> Result<(Vec<PredictionPoint>, Option<InferenceResult>)> {
    let mut out = Vec::with_capacity(points.len());
    let mut last: Option<InferenceResult> = None;
    for &n in points {
        if n == 0 || n >= observations.len() {
            return Err(Error::invalid(
                "points",
                format!("{n} is not in 1 … {}", observations.len().saturating_sub(1)),
            ));
        }
        let train = &observations[..n];
        let start = if chained {
            last.as_ref().or(from)
        } else {
            None
        };
        let model = match start {
            Some(s) => infer_from(settings, catalogue, tasks, train, s, &mut |_| {})?,
            None => infer(settings, catalogue, tasks, train, &mut |_| {})?,
        };
        let next = &observations[n];
        let task = tasks
            .iter()
            .find(|t| t.name == next.task)
            .ok_or_else(|| Error::UnknownTask(next.task.clone()))?;
        let predicted_s = predicted_duration(catalogue, task, &model, settings)?;
        let actual_s = next.trajectory.total_duration_s();
        out.push(PredictionPoint {
            n,
            task: task.name.clone(),
            predicted_s,
            actual_s,
            squared_error: (predicted_s - actual_s).powi(2),
        });
        last = Some(model);
    }
    Ok((out, last))
}

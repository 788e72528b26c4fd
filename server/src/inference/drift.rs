//! The drift check of a job ([`orirl::drift`]) and the model rankings use because of it.
//!
//! A job runs the check after its fit, on the same sessions, with the window set by the
//! sessions' start times (the last three weeks, 8 to 12 sessions: see `orirl/README.md`). Its
//! record is stored with the version (`db::drift`); when the change is significant, the
//! version's *ranking θ* — what the robot's plan and `POST /robot/rank` rank with — is the
//! model of the sessions since the change rather than the whole history's. [`ranking_theta`] is
//! that rule, written once.
use std::collections::BTreeMap;

use orirl::drift::{DriftCheck, DriftSettings, HistoryFit};
use orirl::inference::{InferenceResult, Observation, Settings};
use sqlx::AnyConnection;

use super::engine::EngineInput;
use crate::db;
use crate::db::models::ModelRow;
use crate::domain::{SessionId, Timestamp};

/// What a job stores of its check.
#[derive(Debug, Clone)]
pub struct DriftOutput {
    pub check: DriftCheck,
    /// Start of the first session of the changed behaviour, when significant.
    pub since_at: Option<Timestamp>,
}

/// Day numbers of the input's sessions from their starts (`starts` in upload order): a session
/// uploaded late counts from its place in that order (the running maximum), as the engine reads
/// sessions in that order.
fn days(input: &EngineInput, starts: &[(SessionId, Timestamp)]) -> Option<Vec<f64>> {
    let by_id: BTreeMap<SessionId, Timestamp> = starts.iter().copied().collect();
    let mut last = f64::NEG_INFINITY;
    input
        .sessions
        .iter()
        .map(|(id, _)| {
            let t = by_id.get(id)?;
            last = last.max(t.0.unix_timestamp() as f64 / 86_400.0);
            Some(last)
        })
        .collect()
}

/// The check of a job (CPU-bound: call it off the async runtime), with the job's fit of all
/// but its newest sessions as the whole-history model (with its NLLs on them, as the shadow
/// check scored it), or a model of fewer of them to start that fit from, when it has one
/// ([`super::engine::EngineOutput::history_fit`]). It never
/// fails the job: a check that cannot
/// run is stored as not tested, with why.
pub fn run(
    input: &EngineInput,
    starts: &[(SessionId, Timestamp)],
    settings: &Settings,
    history_fit: Option<HistoryFit<'_>>,
) -> DriftOutput {
    let observations: Vec<Observation> = input.sessions.iter().map(|(_, o)| o.clone()).collect();
    let days = days(input, starts);
    let drift = DriftSettings::default();
    let check = orirl::drift::check(
        settings,
        &drift,
        &input.catalogue,
        &input.tasks,
        &observations,
        days.as_deref(),
        history_fit,
    )
    .unwrap_or_else(|e| DriftCheck::untested(drift, format!("the check could not run: {e}")));
    let since_at = check
        .since_session
        .filter(|_| check.significant)
        .and_then(|i| starts.iter().find(|(id, _)| *id == input.sessions[i].0))
        .map(|(_, t)| *t);
    DriftOutput { check, since_at }
}

/// θ and K a model version ranks with ([`DriftCheck::ranking_model`]: the recent model's when
/// its drift check found a significant change, else the version's own).
#[derive(Debug, Clone, PartialEq)]
pub struct RankingTheta {
    pub theta: Vec<f64>,
    pub k: BTreeMap<String, f64>,
    /// Whether it is the recent model (a significant change) rather than the whole history's.
    pub drift_aware: bool,
}

impl RankingTheta {
    /// k of an advice set (1 when the model has none).
    pub fn k_of(&self, advice_set: &str) -> f64 {
        self.k.get(advice_set).copied().unwrap_or(1.0)
    }
}

/// The ranking θ of a stored version (reads its drift check; a version without one ranks with
/// its own θ).
pub async fn ranking_theta(conn: &mut AnyConnection, row: &ModelRow) -> sqlx::Result<RankingTheta> {
    let drift = db::drift::get(conn, row.patient_id, row.summary.version).await?;
    let whole: &InferenceResult = &row.result;
    let untested = DriftCheck::untested(DriftSettings::default(), String::new());
    let check = drift.as_ref().map_or(&untested, |d| &d.check.0);
    let m = check.ranking_model(whole);
    Ok(RankingTheta {
        theta: m.theta.to_vec(),
        k: m.k.clone(),
        drift_aware: m.drift_aware,
    })
}

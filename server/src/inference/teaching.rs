//! After a job's fit: how sure the model is and which advice set's next session would teach it
//! most (issue 16; `orirl::informative::annotate`), stored inside the version's engine result.
//!
//! The advice sets judged are those of the patient's sessions (the fit's tasks) and those of
//! the patient's running or paused goals that have no session yet: an advice set never tried is
//! the one the model knows least about (its k rests on the prior alone), and it can be scheduled.
//! Untried sets join only this step, not the fit, whose K they would not change.
use anyhow::Context;
use orirl::features::Group;
use orirl::inference::{InferenceResult, Observation, Settings};
use orirl::laplace::{ModelChoices, PosteriorMode};
use orirl::task::Task;
use sqlx::AnyConnection;

use super::engine::EngineInput;
use crate::db;
use crate::domain::{GoalStatus, PatientId};

/// The advice sets of the patient's running or paused goals that no session has used yet.
pub async fn untried_tasks(
    conn: &mut AnyConnection,
    patient: PatientId,
    input: &EngineInput,
) -> anyhow::Result<Vec<Task>> {
    let mut out: Vec<Task> = Vec::new();
    for g in db::goals::list_for_patient(conn, patient).await? {
        let runnable = matches!(g.status, GoalStatus::Active | GoalStatus::Paused);
        let known = input
            .tasks
            .iter()
            .chain(&out)
            .any(|t| t.name == g.advice_set);
        if !runnable || known {
            continue;
        }
        let set = db::advice_sets::get(conn, &g.advice_set)
            .await?
            .with_context(|| format!("advice set {} missing", g.advice_set))?;
        let groups = set
            .target_groups
            .iter()
            .map(|x| Group::parse(x))
            .collect::<Result<Vec<_>, _>>()
            .with_context(|| format!("advice set {}", g.advice_set))?;
        out.push(Task::new(g.advice_set, groups, g.current.session_length_s));
    }
    Ok(out)
}

/// Fills `result`'s uncertainty and next-session figures from the job's sessions, judging the
/// fit's advice sets and `untried` ones. The model itself does not depend on them: when they
/// cannot be computed (a precision that is not positive definite) the version is stored without
/// them, reads as one stored before them did, and the failure is logged (no patient data).
/// Returns the posterior's mode to keep with the version; the search for it starts at `start`
/// (the newest version's) when there is one. `choices` are the fit's data at `result`, when it
/// kept them: the posterior then plans none of the observed states again.
pub fn annotate(
    input: &EngineInput,
    settings: &Settings,
    untried: &[Task],
    result: &mut InferenceResult,
    start: Option<&PosteriorMode>,
    choices: Option<ModelChoices>,
) -> Option<PosteriorMode> {
    let tasks: Vec<Task> = input.tasks.iter().chain(untried).cloned().collect();
    let observations: Vec<Observation> = input.sessions.iter().map(|(_, o)| o.clone()).collect();
    let annotated = orirl::informative::annotate(
        settings,
        &input.catalogue,
        &tasks,
        &observations,
        result,
        start,
        choices,
    );
    match annotated {
        Ok(posterior) => Some(posterior.mode()),
        Err(e) => {
            tracing::warn!(error = %e, "model stored without its uncertainty");
            result.uncertainty = None;
            result.next_session = None;
            None
        }
    }
}

//! The bridge between stored sessions and the `orirl` engine: loading a patient's data into
//! engine inputs, and one job's computation (shadow check, final fit, prediction experiment).
//!
//! `run` is synchronous and CPU-bound; the worker calls it on a blocking thread.
use std::collections::BTreeMap;

use anyhow::Context;
use orirl::catalogue::Catalogue;
use orirl::features::Group;
use orirl::inference::{InferenceResult, Observation, Settings, infer};
use orirl::prediction::{PredictionPoint, prediction_experiment_at};
use orirl::task::Task;
use orirl::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use sqlx::SqliteConnection;

use super::JobSettings;
use crate::db;
use crate::db::models::ModelRow;

/// The catalogue every built-in advice set uses.
pub const CATALOGUE: &str = protocol::CATALOGUE_PREHAB_RSI;
/// Most recent sessions held out for the shadow check (at most), and the share of sessions.
const SHADOW_MAX_HELD_OUT: usize = 5;
/// A candidate may be this much worse (mean NLL per action, nats) and still become current:
/// noise on a handful of sessions should not freeze the model.
pub const SHADOW_TOLERANCE: f64 = 0.05;

/// Everything a job needs, loaded from the database before the CPU work starts.
pub struct EngineInput {
    pub catalogue: Catalogue,
    pub tasks: Vec<Task>,
    /// Session ids and observations, oldest first.
    pub sessions: Vec<(String, Observation)>,
}

/// What a job stores.
pub struct EngineOutput {
    pub estimator: String,
    pub solver_status: String,
    pub session_ids: Vec<String>,
    pub result_json: String,
    pub prediction_json: String,
    pub shadow_json: String,
    pub accepted: bool,
}

/// The shadow check's record (stored with every version).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShadowCheck {
    /// The previous model's version, if there was one.
    pub previous_version: Option<i64>,
    /// Sessions held out (the most recent ones).
    pub held_out_sessions: usize,
    /// Mean NLL per action of the candidate (trained without the held-out sessions).
    pub candidate_nll: Option<f64>,
    /// Mean NLL per action of the previous model on the same sessions.
    pub previous_nll: Option<f64>,
    pub tolerance: f64,
    pub accepted: bool,
    /// Why, in words.
    pub reason: String,
}

/// Load a patient's sessions, tasks and catalogue.
pub async fn load_input(
    conn: &mut SqliteConnection,
    patient_id: &str,
) -> anyhow::Result<EngineInput> {
    let entries = db::catalogue::list_options(conn, CATALOGUE).await?;
    let catalogue = Catalogue::from_protocol(&entries).context("building the catalogue")?;
    let stored = db::sessions::list_stored_for_patient(conn, patient_id).await?;
    let mut lengths: BTreeMap<String, f64> = BTreeMap::new();
    let mut sessions = Vec::with_capacity(stored.len());
    for s in &stored {
        let goal = db::goals::get_version(conn, &s.log.goal_id.to_string(), s.log.goal_version)
            .await?
            .with_context(|| format!("session {}: goal version missing", s.log.session_id))?;
        // The task's session length is the latest one its goals asked for.
        lengths.insert(s.advice_set.clone(), goal.session_length_s);
        let trajectory = Trajectory::from_log(&s.log, &catalogue, goal.session_length_s)
            .with_context(|| format!("session {}", s.log.session_id))?;
        sessions.push((
            s.log.session_id.to_string(),
            Observation {
                task: s.advice_set.clone(),
                trajectory,
            },
        ));
    }
    let mut tasks = Vec::with_capacity(lengths.len());
    for (key, length) in lengths {
        let set = db::advice_sets::get(conn, &key)
            .await?
            .with_context(|| format!("advice set {key} missing"))?;
        let groups = set
            .target_groups
            .iter()
            .map(|g| Group::parse(g))
            .collect::<Result<Vec<_>, _>>()
            .with_context(|| format!("advice set {key}"))?;
        tasks.push(Task::new(key, groups, length));
    }
    Ok(EngineInput {
        catalogue,
        tasks,
        sessions,
    })
}

/// The engine settings of a job.
pub fn settings(job: &JobSettings) -> anyhow::Result<Settings> {
    let mut b = Settings::builder();
    if let Some(cap) = job.solver_max_iter {
        b = b.solver_max_iter(cap);
    }
    Ok(b.build()?)
}

/// One job: shadow-check a candidate against `previous`, fit on every session, run the
/// prediction experiment. `progress(iteration, max)` is called as the final fit advances.
pub fn run(
    input: &EngineInput,
    previous: Option<&ModelRow>,
    job: &JobSettings,
    progress: &mut dyn FnMut(usize, usize),
) -> anyhow::Result<EngineOutput> {
    let settings = settings(job)?;
    let observations: Vec<Observation> = input.sessions.iter().map(|(_, o)| o.clone()).collect();
    let shadow = shadow_check(input, &settings, &observations, previous)?;
    let result = infer(
        &settings,
        &input.catalogue,
        &input.tasks,
        &observations,
        &mut |p| progress(p.iteration, p.max_iterations),
    )?;
    let prediction = prediction_experiment(input, &settings, &observations, job.prediction_points)?;
    Ok(EngineOutput {
        estimator: result.estimator.as_str().to_string(),
        solver_status: result.solver_status.clone(),
        session_ids: input.sessions.iter().map(|(id, _)| id.clone()).collect(),
        result_json: serde_json::to_string(&result)?,
        prediction_json: serde_json::to_string(&prediction)?,
        shadow_json: serde_json::to_string(&shadow)?,
        accepted: shadow.accepted,
    })
}

/// The engine result stored in a model row.
pub fn stored_result(row: &ModelRow) -> anyhow::Result<InferenceResult> {
    serde_json::from_str(&row.result_json).context("stored model result")
}

fn shadow_check(
    input: &EngineInput,
    settings: &Settings,
    observations: &[Observation],
    previous: Option<&ModelRow>,
) -> anyhow::Result<ShadowCheck> {
    let n = observations.len();
    let held = SHADOW_MAX_HELD_OUT.min(n / 5);
    let Some(previous) = previous else {
        return Ok(ShadowCheck {
            previous_version: None,
            held_out_sessions: 0,
            candidate_nll: None,
            previous_nll: None,
            tolerance: SHADOW_TOLERANCE,
            accepted: true,
            reason: "first model of this patient".into(),
        });
    };
    let scored =
        |held: usize, cand: Option<f64>, prev: Option<f64>, accepted: bool, reason: String| {
            ShadowCheck {
                previous_version: Some(previous.version),
                held_out_sessions: held,
                candidate_nll: cand,
                previous_nll: prev,
                tolerance: SHADOW_TOLERANCE,
                accepted,
                reason,
            }
        };
    let (train, test) = observations.split_at(n - held);
    if held == 0 || test.iter().all(|o| o.trajectory.choices().is_empty()) {
        return Ok(scored(
            held,
            None,
            None,
            true,
            "too few sessions to hold any out".into(),
        ));
    }
    let candidate = infer(settings, &input.catalogue, &input.tasks, train, &mut |_| {})?;
    let prev = stored_result(previous)?;
    let nll = |r: &InferenceResult| -> anyhow::Result<f64> {
        Ok(orirl::likelihood::boltzmann_nll(
            &input.catalogue,
            &input.tasks,
            &r.theta,
            &r.k,
            test,
            Some(r.alpha),
            settings.planner,
        )?
        .total
        .mean_per_action)
    };
    let (c, p) = (nll(&candidate)?, nll(&prev)?);
    let accepted = c <= p + SHADOW_TOLERANCE;
    let reason = if accepted {
        format!("candidate {c:.3} vs previous {p:.3} nats per choice on the {held} newest sessions")
    } else {
        format!(
            "candidate worse ({c:.3} vs {p:.3} nats per choice on the {held} newest sessions): previous model kept"
        )
    };
    Ok(scored(held, Some(c), Some(p), accepted, reason))
}

fn prediction_experiment(
    input: &EngineInput,
    settings: &Settings,
    observations: &[Observation],
    max_points: usize,
) -> anyhow::Result<Vec<PredictionPoint>> {
    let n = observations.len();
    if n < 2 || max_points == 0 {
        return Ok(vec![]);
    }
    let points: Vec<usize> = if n - 1 <= max_points {
        (1..n).collect()
    } else if max_points == 1 {
        vec![n - 1]
    } else {
        let mut p: Vec<usize> = (0..max_points)
            .map(|i| 1 + i * (n - 2) / (max_points - 1))
            .collect();
        p.dedup();
        p
    };
    Ok(prediction_experiment_at(
        settings,
        &input.catalogue,
        &input.tasks,
        observations,
        &points,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use orirl::simulator::{SimulatedPatient, Traits};
    use time::OffsetDateTime;

    fn observations(preset: &str, n: usize, seed: u64) -> Vec<(String, Observation)> {
        let catalogue = Catalogue::prehab_rsi();
        let task = Task::new("pelvic_tilt", vec![Group::Back], 600.0);
        let mut sim =
            SimulatedPatient::new(Traits::preset(preset).unwrap(), catalogue.clone(), seed)
                .unwrap();
        (0..n)
            .map(|i| {
                let log =
                    sim.run_session(&task, uuid::Uuid::new_v4(), 1, 0, OffsetDateTime::now_utc());
                let trajectory = Trajectory::from_log(&log, &catalogue, 600.0).unwrap();
                (
                    format!("{preset}-{i}"),
                    Observation {
                        task: "pelvic_tilt".into(),
                        trajectory,
                    },
                )
            })
            .collect()
    }

    fn input(sessions: Vec<(String, Observation)>) -> EngineInput {
        EngineInput {
            catalogue: Catalogue::prehab_rsi(),
            tasks: vec![Task::new("pelvic_tilt", vec![Group::Back], 600.0)],
            sessions,
        }
    }

    fn row(version: i64, output: &EngineOutput) -> ModelRow {
        ModelRow {
            patient_id: "p".into(),
            version,
            job_id: "j".into(),
            estimator: output.estimator.clone(),
            solver_status: output.solver_status.clone(),
            sessions_used: output.session_ids.len() as i64,
            session_ids: "[]".into(),
            result_json: output.result_json.clone(),
            prediction_json: output.prediction_json.clone(),
            shadow_json: output.shadow_json.clone(),
            accepted: output.accepted,
            created_at: String::new(),
        }
    }

    #[test]
    fn a_first_model_becomes_current_and_records_why() {
        let out = run(
            &input(observations("back_lover", 8, 1)),
            None,
            &JobSettings::default(),
            &mut |_, _| {},
        )
        .unwrap();
        assert!(out.accepted);
        let shadow: ShadowCheck = serde_json::from_str(&out.shadow_json).unwrap();
        assert_eq!(shadow.previous_version, None);
        let prediction: Vec<PredictionPoint> = serde_json::from_str(&out.prediction_json).unwrap();
        assert_eq!(
            prediction.iter().map(|p| p.n).collect::<Vec<_>>(),
            (1..8).collect::<Vec<_>>()
        );
    }

    /// The shadow-check tests need no prediction experiment.
    fn quick() -> JobSettings {
        JobSettings {
            prediction_points: 0,
            ..JobSettings::default()
        }
    }

    #[test]
    fn the_prediction_experiment_spreads_its_points_over_the_history() {
        let job = JobSettings {
            prediction_points: 4,
            ..quick()
        };
        let out = run(
            &input(observations("average", 11, 8)),
            None,
            &job,
            &mut |_, _| {},
        )
        .unwrap();
        let prediction: Vec<PredictionPoint> = serde_json::from_str(&out.prediction_json).unwrap();
        assert_eq!(
            prediction.iter().map(|p| p.n).collect::<Vec<_>>(),
            vec![1, 4, 7, 10]
        );
        assert!(
            prediction
                .iter()
                .all(|p| (p.squared_error - (p.predicted_s - p.actual_s).powi(2)).abs() < 1e-6)
        );
    }

    #[test]
    fn a_candidate_that_predicts_the_newest_sessions_worse_is_not_made_current() {
        // The previous model knows the patient's current behaviour (back lover); the candidate
        // is trained mostly on old sessions of a different behaviour and held out from the
        // newest five, which it therefore predicts badly.
        let previous = run(
            &input(observations("back_lover", 30, 2)),
            None,
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let mut sessions = observations("neck_fan", 25, 3);
        sessions.extend(observations("back_lover", 5, 4));
        let out = run(
            &input(sessions),
            Some(&row(1, &previous)),
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let shadow: ShadowCheck = serde_json::from_str(&out.shadow_json).unwrap();
        assert_eq!(shadow.held_out_sessions, 5);
        let (c, p) = (shadow.candidate_nll.unwrap(), shadow.previous_nll.unwrap());
        assert!(c > p + SHADOW_TOLERANCE, "candidate {c} previous {p}");
        assert!(!out.accepted && !shadow.accepted);
        assert!(
            shadow.reason.contains("previous model kept"),
            "{}",
            shadow.reason
        );
    }

    #[test]
    fn a_candidate_as_good_as_the_previous_model_becomes_current() {
        let previous = run(
            &input(observations("back_lover", 20, 5)),
            None,
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let out = run(
            &input(observations("back_lover", 30, 6)),
            Some(&row(1, &previous)),
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let shadow: ShadowCheck = serde_json::from_str(&out.shadow_json).unwrap();
        assert!(shadow.accepted, "{shadow:?}");
        assert!(out.accepted);
    }

    #[test]
    fn a_forced_solver_failure_is_an_error_not_a_model() {
        let job = JobSettings {
            solver_max_iter: Some(1),
            ..quick()
        };
        let err = run(
            &input(observations("back_lover", 6, 7)),
            None,
            &job,
            &mut |_, _| {},
        )
        .err()
        .expect("fails");
        assert!(
            format!("{err:#}").to_lowercase().contains("solver"),
            "{err:#}"
        );
    }
}

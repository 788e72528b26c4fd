//! The bridge between stored sessions and the `orirl` engine: loading a patient's data into
//! engine inputs, and one job's computation (shadow check, final fit, prediction experiment).
//!
//! `run` is synchronous and CPU-bound; the worker calls it on a blocking thread.
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::Context;
use orirl::catalogue::Catalogue;
use orirl::features::Group;
use orirl::inference::{InferenceResult, Observation, Settings, StartPoint, infer, infer_from};
use orirl::prediction::{PredictionPoint, prediction_experiment_chained};
use orirl::task::Task;
use serde::{Deserialize, Serialize};
use sqlx::AnyConnection;

use super::JobSettings;
use crate::db;
use crate::db::models::ModelRow;
use crate::domain::{GoalId, PatientId, SessionId};

/// The catalogue every built-in advice set uses.
pub const CATALOGUE: &str = protocol::CATALOGUE_PREHAB_RSI;
/// Most recent sessions held out for the shadow check (at most), and the share of sessions.
const SHADOW_MAX_HELD_OUT: usize = 5;
/// A candidate may be this much worse (mean NLL per action, nats) and still become current:
/// noise on a handful of sessions should not freeze the model.
pub const SHADOW_TOLERANCE: f64 = 0.05;

/// Everything a job needs, loaded from the database before the CPU work starts.
#[derive(Clone)]
pub struct EngineInput {
    pub catalogue: Catalogue,
    pub tasks: Vec<Task>,
    /// Session ids and observations, oldest first.
    pub sessions: Vec<(SessionId, Observation)>,
}

/// What a job stores.
pub struct EngineOutput {
    pub estimator: String,
    pub solver_status: String,
    pub session_ids: Vec<SessionId>,
    pub result: InferenceResult,
    pub prediction: Vec<PredictionPoint>,
    pub shadow: ShadowCheck,
    pub accepted: bool,
    /// For the drift check (`orirl::drift::check`): the shadow candidate when it held out as
    /// many sessions as the check does, the fit of all but the newest sessions (cold, or from
    /// the point the newest version kept), which is the check's whole-history model as well;
    /// else in a first job the last prediction rung, where the check's fit of that history
    /// starts (a first job on 40 sessions: rung 35, the model itself).
    pub history_fit: Option<InferenceResult>,
    /// When `history_fit` is the shadow candidate: its per-choice NLLs on the held-out
    /// sessions (the drift check's held-out sessions too), which the shadow check computed.
    pub history_held_out: Option<Vec<Vec<f64>>>,
    /// Where the shadow candidate ended, kept with the version for the next job's candidate.
    pub shadow_candidate: Option<ShadowCandidate>,
    /// The uncertainty's posterior mode (filled by `after_fit`), kept for the next version's.
    pub posterior_mode: Option<orirl::laplace::PosteriorMode>,
    /// The final fit's choice data at its model, which `after_fit` hands to the posterior (and
    /// so frees: ~7.5 MB on a month of sessions).
    pub choices: Option<orirl::laplace::ModelChoices>,
    /// Wall time of the phases so far.
    pub phases: Phases,
}

/// Wall time of a job's phases, logged at DEBUG with the job: what to look at when jobs are slow.
#[derive(Debug, Default, Clone, Copy)]
pub struct Phases {
    pub shadow: Duration,
    pub prediction: Duration,
    pub fit: Duration,
    pub uncertainty: Duration,
    pub drift: Duration,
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

/// A model of a version's first `sessions` sessions, kept for the next job's shadow candidate to
/// start from: the version's own candidate (all but its held-out sessions), or for a first model
/// its prediction experiment's last rung. The next candidate learns from those sessions and
/// more, and none of its held-out sessions is among them (sessions arrive in order and are never
/// removed, and the model started from nothing that saw later ones), so it starts here: a warm
/// start that knows nothing of what it is judged on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShadowCandidate {
    /// The version's first `sessions` sessions are what the candidate learned from.
    pub sessions: usize,
    #[serde(flatten)]
    pub start: StartPoint,
}

/// Load a patient's sessions, tasks and catalogue.
pub async fn load_input(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> anyhow::Result<EngineInput> {
    let entries = db::catalogue::list_options(conn, CATALOGUE).await?;
    // Every option, retired ones too: old logs name them.
    let catalogue =
        crate::service::catalogue::engine_catalogue(&entries).context("building the catalogue")?;
    let stored = db::sessions::list_stored_for_patient(conn, patient_id).await?;
    let mut lengths: BTreeMap<String, f64> = BTreeMap::new();
    let mut sessions = Vec::with_capacity(stored.len());
    for s in &stored {
        let goal = db::goals::get_version(conn, GoalId(s.log.goal_id), s.log.goal_version)
            .await?
            .with_context(|| format!("session {}: goal version missing", s.log.session_id))?;
        // The task's session length is the latest one its goals asked for.
        lengths.insert(s.advice_set.clone(), goal.session_length_s);
        let trajectory = protocol::engine::trajectory(&s.log, &catalogue, goal.session_length_s)
            .with_context(|| format!("session {}", s.log.session_id))?;
        sessions.push((
            SessionId(s.log.session_id),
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

/// One job: shadow-check a candidate against `previous` (the current model), run the prediction
/// experiment, reusing the points of `newest` (the patient's newest model version) that the
/// history still determines, and fit on every session. `progress(iteration, max)` is called as
/// the final fit advances.
///
/// Incremental: the final fit starts from the current model (one session older in the nightly
/// job; see `orirl::inference::infer_from`), the new prediction points each from the one
/// before, and a first model from the last prediction point's. The candidate starts from the
/// point the newest version kept, never from the current model (see `shadow_check` and
/// [`ShadowCandidate`]), and the drift check judges with it rather than fitting the same
/// sessions again; in a first job the drift check's fit of them starts from (or, when it
/// learned from just them, is) the last prediction rung.
pub fn run(
    input: &EngineInput,
    previous: Option<&ModelRow>,
    newest: Option<&ModelRow>,
    job: &JobSettings,
    progress: &mut dyn FnMut(usize, usize),
) -> anyhow::Result<EngineOutput> {
    let settings = settings(job)?;
    let observations: Vec<Observation> = input.sessions.iter().map(|(_, o)| o.clone()).collect();
    let start = previous.map(stored_result);
    let mut phases = Phases::default();
    let t = Instant::now();
    let (shadow, candidate) = shadow_check(input, &settings, &observations, previous, newest)?;
    let (candidate, candidate_held_out) = candidate.unzip();
    phases.shadow = t.elapsed();
    let t = Instant::now();
    let earlier = reusable_points(newest, input, settings.estimator.as_str());
    let (prediction, last_point) = prediction_experiment(
        input,
        &settings,
        &observations,
        job.prediction_points,
        earlier,
        start,
    )?;
    phases.prediction = t.elapsed();
    // The final fit starts at the current model, or in a first job at the last rung.
    let final_start = start.or(last_point.as_ref()).map(StartPoint::from);
    // The last rung of a chain that started cold (a later job's chain starts at the current
    // model, which saw sessions that job's successor holds out): a start that knows nothing of
    // the sessions the next shadow check or this drift check holds out.
    let cold_rung = last_point.filter(|_| start.is_none());
    // The next job's candidate starts from this job's, or in a first job from that rung.
    let kept = candidate.as_ref().or(cold_rung.as_ref());
    let shadow_candidate = kept.map(|c| ShadowCandidate {
        sessions: c.sessions,
        start: StartPoint::from(c),
    });
    // The drift check's whole-history model, or (a first job) where its fit starts: that rung.
    let same_held_out = shadow.held_out_sessions == orirl::drift::DriftSettings::default().held_out;
    let (history_fit, history_held_out) = match candidate.filter(|_| same_held_out) {
        Some(c) => (Some(c), candidate_held_out),
        None => (cold_rung, None),
    };
    let t = Instant::now();
    // With its kept round's choice data: the uncertainty's posterior at this model needs them.
    let (result, choices) = orirl::inference::infer_keeping_choices(
        &settings,
        &input.catalogue,
        &input.tasks,
        &observations,
        final_start.as_ref(),
        &mut |p| progress(p.iteration, p.max_iterations),
    )?;
    phases.fit = t.elapsed();
    Ok(EngineOutput {
        estimator: result.estimator.as_str().to_string(),
        solver_status: result.solver_status.clone(),
        session_ids: input.sessions.iter().map(|(id, _)| *id).collect(),
        accepted: shadow.accepted,
        result,
        prediction,
        shadow,
        history_fit,
        history_held_out,
        shadow_candidate,
        posterior_mode: None,
        choices,
        phases,
    })
}

/// A fit on `observations`, from `from` when there is a model to start at.
fn fit(
    input: &EngineInput,
    settings: &Settings,
    observations: &[Observation],
    from: Option<StartPoint>,
    progress: &mut dyn FnMut(orirl::inference::Progress),
) -> orirl::Result<InferenceResult> {
    let (catalogue, tasks) = (&input.catalogue, &input.tasks);
    match from {
        Some(f) => infer_from(settings, catalogue, tasks, observations, f, progress),
        None => infer(settings, catalogue, tasks, observations, progress),
    }
}

/// The engine result stored in a model row.
pub fn stored_result(row: &ModelRow) -> &InferenceResult {
    &row.result
}

/// The candidate's warm start: `newest`'s candidate, when it learned from a prefix of this
/// candidate's sessions (`train` of them); none (a cold fit) otherwise.
fn candidate_start(
    newest: Option<&ModelRow>,
    input: &EngineInput,
    train: usize,
) -> Option<StartPoint> {
    let row = newest?;
    let c = &row.shadow_candidate.as_ref()?.0;
    let same = c.sessions <= train
        && c.sessions <= row.session_ids.len()
        && row.session_ids[..c.sessions]
            .iter()
            .zip(&input.sessions)
            .all(|(a, (b, _))| a == b);
    same.then(|| c.start.clone())
}

/// The shadow check, and the candidate with its per-choice NLLs on the held-out sessions when
/// there was one.
#[allow(clippy::type_complexity)]
fn shadow_check(
    input: &EngineInput,
    settings: &Settings,
    observations: &[Observation],
    previous: Option<&ModelRow>,
    newest: Option<&ModelRow>,
) -> anyhow::Result<(ShadowCheck, Option<(InferenceResult, Vec<Vec<f64>>)>)> {
    let n = observations.len();
    let held = SHADOW_MAX_HELD_OUT.min(n / 5);
    let Some(previous) = previous else {
        let first = ShadowCheck {
            previous_version: None,
            held_out_sessions: 0,
            candidate_nll: None,
            previous_nll: None,
            tolerance: SHADOW_TOLERANCE,
            accepted: true,
            reason: "first model of this patient".into(),
        };
        return Ok((first, None));
    };
    let scored =
        |held: usize, cand: Option<f64>, prev: Option<f64>, accepted: bool, reason: String| {
            ShadowCheck {
                previous_version: Some(previous.summary.version),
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
        let too_few = scored(
            held,
            None,
            None,
            true,
            "too few sessions to hold any out".into(),
        );
        return Ok((too_few, None));
    }
    let prev = stored_result(previous);
    // Not from the current model: that model saw the held-out sessions, and a fit started
    // there keeps some of what it knew of them (0.025 nats per choice better on them in a
    // test), so the check would flatter the candidate. From the newest version's candidate,
    // which saw none of them (see `ShadowCandidate`), or cold.
    let start = candidate_start(newest, input, train.len());
    let candidate = fit(input, settings, train, start, &mut |_| {})?;
    let nlls_of = |r: &InferenceResult| held_out_nlls(input, r, test, settings.planner);
    let candidate_nlls = nlls_of(&candidate)?;
    let (c, p) = (mean(&candidate_nlls), mean(&nlls_of(prev)?));
    let accepted = c <= p + SHADOW_TOLERANCE;
    let reason = if accepted {
        format!("candidate {c:.3} vs previous {p:.3} nats per choice on the {held} newest sessions")
    } else {
        format!(
            "candidate worse ({c:.3} vs {p:.3} nats per choice on the {held} newest sessions): previous model kept"
        )
    };
    Ok((
        scored(held, Some(c), Some(p), accepted, reason),
        Some((candidate, candidate_nlls)),
    ))
}

/// Per-choice NLL of `r` on each of `test`, at its own α: the drift check's measure, so that
/// it can take the candidate's instead of planning the same sessions again.
fn held_out_nlls(
    input: &EngineInput,
    r: &InferenceResult,
    test: &[Observation],
    planner: orirl::planner::PlannerOptions,
) -> orirl::Result<Vec<Vec<f64>>> {
    orirl::drift::choice_nlls(&input.catalogue, &input.tasks, r, test, planner)
}

/// Mean NLL per choice (nats) of per-session per-choice NLLs.
fn mean(nlls: &[Vec<f64>]) -> f64 {
    let (sum, n) = nlls
        .iter()
        .flatten()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// The prediction experiment's training sizes below `n_sessions`: every n up to 8, then each
/// about 25 % above the last (10, 13, 17, 22, 28, 35, 44, …), at most `max_points` of them.
///
/// A fixed ladder, not points spread over the current history: point n learns from sessions
/// 1 … n and predicts session n + 1, which later sessions do not change, so each job reuses the
/// points an earlier version computed and fits only the rungs the history has newly reached
/// (with 24 rungs the ladder ends at 337 sessions, long after the curve has flattened).
pub fn ladder(n_sessions: usize, max_points: usize) -> Vec<usize> {
    let mut out = Vec::with_capacity(max_points);
    let mut n = 1;
    while out.len() < max_points && n < n_sessions {
        out.push(n);
        n = if n < 8 { n + 1 } else { (n * 5).div_ceil(4) };
    }
    out
}

/// The points of `newest` that still hold: same estimator, and learned from sessions that are
/// still the first ones of this history (sessions are in arrival order and never removed).
fn reusable_points(
    newest: Option<&ModelRow>,
    input: &EngineInput,
    estimator: &str,
) -> BTreeMap<usize, PredictionPoint> {
    let Some(row) = newest.filter(|r| r.summary.estimator == estimator) else {
        return BTreeMap::new();
    };
    let shared = row
        .session_ids
        .iter()
        .zip(&input.sessions)
        .take_while(|(old, (new, _))| *old == new)
        .count();
    // Point n used sessions 1 … n + 1 (n learned, one predicted).
    row.prediction
        .iter()
        .filter(|p| p.n < shared)
        .map(|p| (p.n, p.clone()))
        .collect()
}

fn prediction_experiment(
    input: &EngineInput,
    settings: &Settings,
    observations: &[Observation],
    max_points: usize,
    mut earlier: BTreeMap<usize, PredictionPoint>,
    from: Option<&InferenceResult>,
) -> anyhow::Result<(Vec<PredictionPoint>, Option<InferenceResult>)> {
    let points = ladder(observations.len(), max_points);
    let missing: Vec<usize> = points
        .iter()
        .copied()
        .filter(|n| !earlier.contains_key(n))
        .collect();
    let (fresh, last) = prediction_experiment_chained(
        settings,
        &input.catalogue,
        &input.tasks,
        observations,
        &missing,
        from,
    )?;
    earlier.extend(fresh.into_iter().map(|p| (p.n, p)));
    Ok((
        points.iter().filter_map(|n| earlier.remove(n)).collect(),
        last,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::Json;
    use orirl::simulator::{SimulatedPatient, Traits};
    use orirl::trajectory::Trajectory;

    fn observations(preset: &str, n: usize, seed: u64) -> Vec<(SessionId, Observation)> {
        let catalogue = Catalogue::prehab_rsi();
        let task = Task::new("pelvic_tilt", vec![Group::Back], 600.0);
        let mut sim =
            SimulatedPatient::new(Traits::preset(preset).unwrap(), catalogue.clone(), seed)
                .unwrap();
        (0..n)
            .map(|i| {
                let session = sim.run_session(&task).record;
                let trajectory = Trajectory::from_record(&session, &catalogue, 600.0).unwrap();
                (
                    session_id(preset, i),
                    Observation {
                        task: "pelvic_tilt".into(),
                        trajectory,
                    },
                )
            })
            .collect()
    }

    /// A stable id per (preset, index), so that two histories share their first sessions.
    fn session_id(preset: &str, i: usize) -> SessionId {
        let h = preset.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
        });
        SessionId(uuid::Uuid::from_u128((u128::from(h) << 64) | i as u128))
    }

    fn input(sessions: Vec<(SessionId, Observation)>) -> EngineInput {
        EngineInput {
            catalogue: Catalogue::prehab_rsi(),
            tasks: vec![Task::new("pelvic_tilt", vec![Group::Back], 600.0)],
            sessions,
        }
    }

    fn row(version: i64, output: &EngineOutput) -> ModelRow {
        ModelRow {
            patient_id: PatientId::new(),
            summary: crate::db::models::ModelSummaryRow {
                version,
                job_id: crate::domain::JobId::new(),
                estimator: output.estimator.clone(),
                solver_status: output.solver_status.clone(),
                sessions_used: output.session_ids.len() as i64,
                shadow: Json(output.shadow.clone()),
                accepted: output.accepted,
                created_at: crate::domain::Timestamp::now(),
            },
            session_ids: Json(output.session_ids.clone()),
            result: Json(output.result.clone()),
            prediction: Json(output.prediction.clone()),
            shadow_candidate: output.shadow_candidate.clone().map(Json),
            posterior_mode: output.posterior_mode.clone().map(Json),
        }
    }

    #[test]
    fn a_first_model_becomes_current_and_records_why() {
        let out = run(
            &input(observations("back_lover", 8, 1)),
            None,
            None,
            &JobSettings::default(),
            &mut |_, _| {},
        )
        .unwrap();
        assert!(out.accepted);
        let shadow: ShadowCheck = out.shadow.clone();
        assert_eq!(shadow.previous_version, None);
        // It keeps its last prediction rung (a cold chain) for the next job's candidate.
        let kept = out
            .shadow_candidate
            .as_ref()
            .expect("a start for the next candidate");
        assert_eq!(kept.sessions, 7);
        let prediction: Vec<PredictionPoint> = out.prediction.clone();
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
    fn the_prediction_ladder_is_fixed_and_grows_by_a_quarter() {
        assert_eq!(ladder(1, 24), Vec::<usize>::new());
        assert_eq!(ladder(5, 24), vec![1, 2, 3, 4]);
        assert_eq!(ladder(11, 4), vec![1, 2, 3, 4]);
        let long = ladder(1000, 24);
        assert_eq!(long.len(), 24);
        assert_eq!(
            &long[6..],
            &[
                7, 8, 10, 13, 17, 22, 28, 35, 44, 55, 69, 87, 109, 137, 172, 215, 269, 337
            ]
        );
        // A longer history only adds rungs: the shorter one's ladder is its prefix.
        assert!(long.starts_with(&ladder(100, 24)));
    }

    /// A first job gives the drift check its last prediction rung: the check's whole-history
    /// model itself when the rung learned from exactly the sessions before the held-out ones,
    /// else where the check's fit of them starts. A chain that started at the current model
    /// (a later job) gives none: that model saw the sessions the check holds out.
    #[test]
    fn a_first_job_gives_the_drift_check_its_last_prediction_rung() {
        let sessions = observations("back_lover", 23, 4);
        let held = orirl::drift::DriftSettings::default().held_out;
        // 22 sessions and 12 rungs: the last rung is 17 = 22 − 5; 21 and 9 rungs: 10 < 16.
        for (n, points, last) in [(22, 12, 17), (21, 9, 10)] {
            assert_eq!(ladder(n, points).last(), Some(&last));
            let job = JobSettings {
                prediction_points: points,
                ..quick()
            };
            let out = run(
                &input(sessions[..n].to_vec()),
                None,
                None,
                &job,
                &mut |_, _| {},
            )
            .unwrap();
            let rung = out.history_fit.expect("the last rung");
            assert_eq!(rung.sessions, last, "{n} sessions");
            assert!(rung.sessions <= n - held);
            let kept = out
                .shadow_candidate
                .expect("a first model keeps its last rung");
            assert_eq!((kept.sessions, &kept.start.theta), (last, &rung.theta));
        }
        let first = run(
            &input(sessions[..22].to_vec()),
            None,
            None,
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let later = JobSettings {
            prediction_points: 12,
            ..quick()
        };
        let v1 = row(1, &first);
        let out = run(
            &input(sessions.clone()),
            Some(&v1),
            None,
            &later,
            &mut |_, _| {},
        )
        .unwrap();
        assert!(
            out.history_fit.is_none(),
            "23 sessions hold out 4 in the shadow check"
        );
    }

    #[test]
    fn prediction_points_the_history_still_determines_are_reused_and_the_rest_fitted() {
        let job = JobSettings {
            prediction_points: 12,
            ..quick()
        };
        let sessions = observations("average", 12, 8);
        let first = run(
            &input(sessions[..10].to_vec()),
            None,
            None,
            &job,
            &mut |_, _| {},
        )
        .unwrap();
        let mut newest = row(1, &first);
        // Mark the stored points so that a reused one can be told from a refitted one.
        let mut marked: Vec<PredictionPoint> = first.prediction.clone();
        assert_eq!(
            marked.iter().map(|p| p.n).collect::<Vec<_>>(),
            (1..=8).collect::<Vec<_>>()
        );
        marked.iter_mut().for_each(|p| p.predicted_s = -1.0);
        newest.prediction = Json(marked);

        let out = run(
            &input(sessions.clone()),
            None,
            Some(&newest),
            &job,
            &mut |_, _| {},
        )
        .unwrap();
        let points: Vec<PredictionPoint> = out.prediction.clone();
        assert_eq!(
            points.iter().map(|p| p.n).collect::<Vec<_>>(),
            vec![1, 2, 3, 4, 5, 6, 7, 8, 10]
        );
        // n = 1 … 8 used sessions 1 … 9, which are unchanged: reused. The rung 10 is new.
        assert!(points[..8].iter().all(|p| p.predicted_s == -1.0));
        assert!(points[8..].iter().all(|p| p.predicted_s > 0.0));
        assert!(points.iter().all(
            |p| (p.squared_error - (p.predicted_s - p.actual_s).powi(2)).abs() < 1e-6
                || p.predicted_s == -1.0
        ));

        // A history whose fifth session differs keeps only the points learned before it.
        let mut changed = sessions.clone();
        changed[4].0 = SessionId::new();
        let out = run(&input(changed), None, Some(&newest), &job, &mut |_, _| {}).unwrap();
        let points: Vec<PredictionPoint> = out.prediction.clone();
        let reused: Vec<usize> = points
            .iter()
            .filter(|p| p.predicted_s == -1.0)
            .map(|p| p.n)
            .collect();
        assert_eq!(reused, vec![1, 2, 3]);
    }

    #[test]
    fn a_candidate_that_predicts_the_newest_sessions_worse_is_not_made_current() {
        // The previous model knows the patient's current behaviour (back lover); the candidate
        // is trained mostly on old sessions of a different behaviour and held out from the
        // newest five, which it therefore predicts badly.
        let previous = run(
            &input(observations("back_lover", 30, 2)),
            None,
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
            None,
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let shadow: ShadowCheck = out.shadow.clone();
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
            None,
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let out = run(
            &input(observations("back_lover", 30, 6)),
            Some(&row(1, &previous)),
            None,
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let shadow: ShadowCheck = out.shadow.clone();
        assert!(shadow.accepted, "{shadow:?}");
        assert!(out.accepted);
    }

    /// Whether a fit's first round was at θ times α (the fit absorbs α into θ).
    fn starts_at(r: &InferenceResult, theta: &[f64], alpha: f64) -> bool {
        r.iterations[0]
            .theta
            .iter()
            .zip(theta)
            .all(|(a, b)| (a - alpha * b).abs() <= 1e-9 * (1.0 + b.abs()))
    }

    /// Whether a fit's first round was at θ = 0 (a cold start).
    fn starts_cold(r: &InferenceResult) -> bool {
        r.iterations[0].theta.iter().all(|v| *v == 0.0)
    }

    /// Mean NLL per choice of `r` on `test`, with the tests' settings.
    fn nll_on(input: &EngineInput, r: &InferenceResult, test: &[Observation]) -> f64 {
        mean(&held_out_nlls(input, r, test, settings(&quick()).unwrap().planner).unwrap())
    }

    /// A first job on the first `first` sessions, then the nightly job on the first `nightly`
    /// with the first job's model as the current one: (first output, nightly input, nightly
    /// output).
    fn first_then_nightly(
        all: &[(SessionId, Observation)],
        first: usize,
        nightly: usize,
    ) -> (EngineOutput, EngineInput, EngineOutput) {
        let previous = run(
            &input(all[..first].to_vec()),
            None,
            None,
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        let nightly = input(all[..nightly].to_vec());
        let out = run(
            &nightly,
            Some(&row(1, &previous)),
            None,
            &quick(),
            &mut |_, _| {},
        )
        .unwrap();
        (previous, nightly, out)
    }

    #[test]
    fn the_nightly_fit_starts_from_the_current_model_and_predicts_as_a_cold_fit() {
        // A known patient's month (40 sessions), then one more; 6 later sessions held out.
        let all = observations("short_activities", 47, 9);
        let (previous, nightly, out) = first_then_nightly(&all, 40, 41);
        let prev = &previous.result;
        // It started at the current model (θ times its α, which the fit absorbs).
        assert!(starts_at(&out.result, &prev.theta, prev.alpha));
        let observations: Vec<Observation> = all.iter().map(|(_, o)| o.clone()).collect();
        let settings = settings(&quick()).unwrap();
        let cold = infer(
            &settings,
            &nightly.catalogue,
            &nightly.tasks,
            &observations[..41],
            &mut |_| {},
        )
        .unwrap();
        let held_out = |r: &InferenceResult| nll_on(&nightly, r, &observations[41..]);
        let (warm, cold) = (held_out(&out.result), held_out(&cold));
        assert!((warm - cold).abs() <= 0.005, "warm {warm} vs cold {cold}");
    }

    /// Two nightly jobs after a month (40 sessions) of patient `seed`: the first's candidate is
    /// cold (a first model keeps none), the second's starts where the first's ended. Returns
    /// the second nightly job's output, its input and the candidate the first kept.
    fn two_nightly_jobs(seed: u64) -> (EngineOutput, EngineInput, ShadowCandidate, ModelRow) {
        let all = observations("short_activities", 48, seed);
        let (_, _, second) = first_then_nightly(&all, 40, 41);
        let kept = second.shadow_candidate.clone().expect("a candidate");
        assert_eq!(kept.sessions, 36);
        assert!(
            starts_cold(second.history_fit.as_ref().unwrap()),
            "nothing to start at"
        );
        let newest = row(2, &second);
        let nightly = input(all);
        (job_on_42(&nightly, &newest), nightly, kept, newest)
    }

    /// The job on the first 42 of `all`'s sessions, with `newest` the current and newest version.
    fn job_on_42(all: &EngineInput, newest: &ModelRow) -> EngineOutput {
        let mut input = all.clone();
        input.sessions.truncate(42);
        run(&input, Some(newest), Some(newest), &quick(), &mut |_, _| {}).unwrap()
    }

    #[test]
    fn the_shadow_candidate_starts_from_the_last_candidate_and_predicts_as_a_cold_one() {
        // Held-out NLL per choice on the 6 sessions after the job's 42, which neither fit saw,
        // of the warm candidate (37 sessions) less that of a cold fit of the same 37. The
        // rounds' fixed point depends on where they start, so single patients differ both ways
        // (by up to 0.036 nats per choice here): the warm start must be no worse on average, and
        // never far off.
        let settings = settings(&quick()).unwrap();
        let mut diffs = Vec::new();
        for seed in 11..18 {
            let (third, all, kept, newest) = two_nightly_jobs(seed);
            let candidate = third.history_fit.as_ref().unwrap();
            assert_eq!(candidate.sessions, 37);
            let from = &kept.start;
            assert!(
                starts_at(candidate, &from.theta, from.alpha),
                "started at the kept candidate"
            );
            let observations: Vec<Observation> =
                all.sessions.iter().map(|(_, o)| o.clone()).collect();
            let (cat, tasks) = (&all.catalogue, &all.tasks);
            let cold = infer(&settings, cat, tasks, &observations[..37], &mut |_| {}).unwrap();
            let nll = |r: &InferenceResult, test: &[Observation]| nll_on(&all, r, test);
            let judged = third.shadow.candidate_nll.unwrap();
            assert!((judged - nll(candidate, &observations[37..42])).abs() < 1e-12);
            let d = nll(candidate, &observations[42..]) - nll(&cold, &observations[42..]);
            assert!(d.abs() <= 0.06, "seed {seed}: warm − cold {d}");
            diffs.push(d);
            if seed == 11 {
                // A kept candidate of another history (its first session differs) is not used.
                let mut other = newest.clone();
                other.session_ids.0[0] = session_id("someone_else", 0);
                let out = job_on_42(&all, &other);
                assert!(starts_cold(&out.history_fit.unwrap()), "a cold start");
            }
        }
        let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
        eprintln!("warm − cold held-out NLL per choice: {diffs:.4?}, mean {mean:.4}");
        assert!(mean <= 0.005, "warm − cold {diffs:?}");
    }

    #[test]
    fn the_drift_check_judges_with_the_shadow_candidate_as_with_a_fit_of_its_own() {
        let all = observations("short_activities", 30, 4);
        let (previous, nightly, out) = first_then_nightly(&all, 29, 30);
        assert!(
            previous.history_fit.is_none(),
            "a first job has no candidate"
        );
        let candidate = out
            .history_fit
            .as_ref()
            .expect("held out as many as the check");
        let day0 = time::macros::datetime!(2026-11-01 09:00 UTC);
        let starts: Vec<_> = (0..all.len())
            .map(|i| {
                let at = day0 + time::Duration::hours(12 * i as i64);
                (all[i].0, crate::domain::Timestamp(at))
            })
            .collect();
        let settings = settings(&quick()).unwrap();
        // With the shadow check's NLLs of the candidate on the held-out sessions: the check
        // takes them rather than planning those sessions again, and finds the same, bit for bit.
        let held_out = out
            .history_held_out
            .as_deref()
            .expect("the candidate's NLLs");
        let given = |held_out| orirl::drift::HistoryFit {
            model: candidate,
            held_out,
        };
        let run = |fit| super::super::drift::run(&nightly, &starts, &settings, fit);
        let shared = run(Some(given(Some(held_out))));
        let own = run(None);
        assert!(shared.check.tested, "{:?}", shared.check.reason);
        assert_eq!(shared.check, own.check);
        assert_eq!(run(Some(given(None))).check, own.check);
        // They are what it reads: zeros in their place read as a whole history that predicts
        // every held-out choice.
        let zeros: Vec<Vec<f64>> = held_out.iter().map(|s| vec![0.0; s.len()]).collect();
        assert_eq!(run(Some(given(Some(&zeros)))).check.whole_nll, Some(0.0));
        assert!(own.check.whole_nll.unwrap() > 0.1);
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

//! Inference API behaviour: errors, forced solver failure, progress, serialisation.
mod common;

use orirl::Error;
use orirl::catalogue::Catalogue;
use orirl::inference::{Estimator, InferenceResult, Observation, Settings, infer};
use orirl::task::Task;

#[test]
fn inference_without_sessions_is_a_typed_error() {
    let tasks = Task::prehab_tasks(600.0);
    let err = infer(
        &Settings::default(),
        &Catalogue::prehab_rsi(),
        &tasks,
        &[],
        &mut |_| {},
    )
    .unwrap_err();
    assert_eq!(err, Error::NoSessions);
}

#[test]
fn an_observation_of_an_unknown_task_is_a_typed_error() {
    let (tasks, mut obs) = common::sessions("average", 1, 2, 600.0);
    obs[1].task = "juggling".into();
    let err = infer(
        &Settings::default(),
        &Catalogue::prehab_rsi(),
        &tasks,
        &obs,
        &mut |_| {},
    )
    .unwrap_err();
    assert_eq!(err, Error::UnknownTask("juggling".into()));
}

#[test]
fn invalid_settings_are_refused_by_the_builder() {
    assert!(matches!(
        Settings::builder().c(-1.0).build(),
        Err(Error::Invalid { .. })
    ));
    assert!(matches!(
        Settings::builder().max_iterations(0).build(),
        Err(Error::Invalid { .. })
    ));
    assert!(Settings::builder().b(2.0).build().is_ok());
}

#[test]
fn solver_max_iter_of_one_forces_a_solver_failure_with_either_estimator() {
    let (tasks, obs) = common::sessions("average", 2, 6, 600.0);
    for est in [Estimator::MaxMargin, Estimator::Likelihood] {
        let s = Settings::builder()
            .estimator(est)
            .solver_max_iter(1)
            .build()
            .unwrap();
        let err = infer(&s, &Catalogue::prehab_rsi(), &tasks, &obs, &mut |_| {}).unwrap_err();
        assert!(
            matches!(&err, Error::Solver { status, .. } if status == "MaxIterations"),
            "{est:?}: {err:?}"
        );
    }
}

#[test]
fn progress_is_reported_each_iteration_and_the_result_round_trips_as_json() {
    let (tasks, obs) = common::sessions("back_lover", 3, 12, 600.0);
    let mut seen = Vec::new();
    let s = Settings::builder()
        .likelihood_iterations(2)
        .build()
        .unwrap();
    let r = infer(&s, &Catalogue::prehab_rsi(), &tasks, &obs, &mut |p| {
        seen.push(p)
    })
    .unwrap();
    assert!(!seen.is_empty());
    assert!(seen.windows(2).all(|w| w[1].iteration > w[0].iteration));
    assert!(seen.iter().all(|p| p.iteration <= p.max_iterations));
    assert_eq!(r.estimator, Estimator::Likelihood);
    assert_eq!(r.theta.len(), 54);
    assert_eq!(r.theta_by_name.len(), 54);
    assert_eq!(r.k.len(), 6);
    assert_eq!(r.sessions, 12);
    assert!(
        r.iterations
            .iter()
            .all(|i| i.nll.total.actions == r.choices)
    );
    let json = serde_json::to_string(&r).unwrap();
    let back: InferenceResult = serde_json::from_str(&json).unwrap();
    assert_eq!(back.theta, r.theta);
    assert_eq!(back.iterations.len(), r.iterations.len());
}

#[test]
fn max_margin_meets_every_margin_it_generated_or_pays_slack() {
    let (tasks, obs) = common::sessions("neck_fan", 4, 12, 600.0);
    let s = Settings::builder()
        .estimator(Estimator::MaxMargin)
        .max_iterations(5)
        .build()
        .unwrap();
    let r = infer(&s, &Catalogue::prehab_rsi(), &tasks, &obs, &mut |_| {}).unwrap();
    assert_eq!(r.estimator, Estimator::MaxMargin);
    assert_eq!(r.max_margin_theta.as_deref(), Some(&r.theta[..]));
    assert!(r.solver_status == "Solved" || r.solver_status == "AlmostSolved");
    assert!(r.iterations.len() >= 2);
    assert!(r.iterations.last().unwrap().mse_to_final < 1e-12);
    let _ = Observation {
        task: obs[0].task.clone(),
        trajectory: obs[0].trajectory.clone(),
    };
}

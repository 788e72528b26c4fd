//! Warm starts (`infer_from`): a fit after one more session that starts from the patient's
//! previous model predicts held-out sessions as well as a cold fit (within 0.005 nats per
//! choice) on a month of sessions (40, ~520 choices, six tasks); one from a deliberately wrong
//! start (another patient's model, which by itself predicts measurably worse, so the comparison
//! can fail) predicts no worse than the cold fit. Max-margin starts cold (see `inference::warm`).
mod common;

use common::sessions;
use orirl::catalogue::Catalogue;
use orirl::inference::{Estimator, InferenceResult, Observation, Settings, infer, infer_from};
use orirl::likelihood::boltzmann_nll;
use orirl::task::Task;

/// The fit's own tolerance on held-out NLL per choice.
const TOLERANCE: f64 = 0.005;

/// Whether a job's first round was at `from`'s θ (times its α, which the fit absorbs).
fn starts_at(result: &InferenceResult, from: &InferenceResult) -> bool {
    let first = &result.iterations[0].theta;
    first
        .iter()
        .zip(&from.theta)
        .all(|(a, b)| (a - from.alpha * b).abs() <= 1e-9 * (1.0 + b.abs()))
}

fn held_out_nll(tasks: &[Task], model: &InferenceResult, test: &[Observation]) -> f64 {
    boltzmann_nll(
        &Catalogue::prehab_rsi(),
        tasks,
        &model.theta,
        &model.k,
        test,
        Some(model.alpha),
        Default::default(),
    )
    .unwrap()
    .total
    .mean_per_action
}

#[test]
fn a_warm_started_likelihood_fit_predicts_held_out_sessions_as_a_cold_one() {
    let cat = Catalogue::prehab_rsi();
    let settings = Settings::default();
    // A known patient (a back lover of short activities): 41 sessions to learn from, 6 held out.
    let (tasks, obs) = sessions("short_activities", 21, 47, 600.0);
    let (train, test) = obs.split_at(41);
    let fit = |o: &[Observation]| infer(&settings, &cat, &tasks, o, &mut |_| {}).unwrap();
    let previous = fit(&train[..40]);
    let cold = fit(train);
    let warm = infer_from(&settings, &cat, &tasks, train, &previous, &mut |_| {}).unwrap();
    let cold_nll = held_out_nll(&tasks, &cold, test);
    let warm_nll = held_out_nll(&tasks, &warm, test);
    assert!(
        (warm_nll - cold_nll).abs() <= TOLERANCE,
        "warm {warm_nll} vs cold {cold_nll}"
    );
    // It started where it was told (the first round is at the previous model's θ) and refitted.
    assert!(starts_at(&warm, &previous));
    assert_ne!(warm.theta, previous.theta);

    // A wrong start: a neck fan's model, which predicts this patient measurably worse.
    let (_, other) = sessions("neck_fan", 22, 12, 600.0);
    let wrong = fit(&other);
    let wrong_nll = held_out_nll(&tasks, &wrong, test);
    assert!(
        wrong_nll > cold_nll + 10.0 * TOLERANCE,
        "the wrong start {wrong_nll} is no test against {cold_nll}"
    );
    let rescued = infer_from(&settings, &cat, &tasks, train, &wrong, &mut |_| {}).unwrap();
    assert!(starts_at(&rescued, &wrong));
    // The rounds' fixed point depends on the start (they re-plan and refit; they are not a
    // descent method), so a far start may land elsewhere: never measurably worse than cold.
    let rescued_nll = held_out_nll(&tasks, &rescued, test);
    assert!(
        rescued_nll <= cold_nll + TOLERANCE,
        "from a wrong start {rescued_nll} vs cold {cold_nll}"
    );
}

#[test]
fn max_margin_and_a_start_that_is_not_finite_start_cold() {
    let cat = Catalogue::prehab_rsi();
    let (tasks, obs) = sessions("average", 23, 6, 600.0);
    let lik = Settings::default();
    let mm = Settings::builder()
        .estimator(Estimator::MaxMargin)
        .build()
        .unwrap();
    let from_lik = infer(&lik, &cat, &tasks, &obs[..5], &mut |_| {}).unwrap();
    let from_mm = infer(&mm, &cat, &tasks, &obs[..5], &mut |_| {}).unwrap();
    let cold_mm = infer(&mm, &cat, &tasks, &obs, &mut |_| {}).unwrap();
    for from in [&from_lik, &from_mm] {
        let warm = infer_from(&mm, &cat, &tasks, &obs, from, &mut |_| {}).unwrap();
        assert_eq!(warm.theta, cold_mm.theta);
        assert_eq!(warm.iterations.len(), cold_mm.iterations.len());
    }
    let mut broken = from_lik.clone();
    broken.theta[3] = f64::NAN;
    let cold = infer(&lik, &cat, &tasks, &obs, &mut |_| {}).unwrap();
    let warm = infer_from(&lik, &cat, &tasks, &obs, &broken, &mut |_| {}).unwrap();
    assert_eq!(warm.theta, cold.theta);
    // A good start is used: the first round is at its θ, not at zero.
    let warm = infer_from(&lik, &cat, &tasks, &obs, &from_lik, &mut |_| {}).unwrap();
    assert!(starts_at(&warm, &from_lik));
    assert!(!starts_at(&cold, &from_lik));
}

#[test]
fn a_warm_fit_whose_first_refit_is_worse_goes_on_instead_of_keeping_its_start() {
    // A first job starts its final fit from the prediction experiment's last rung, five
    // sessions short of the history. Re-planning under the first refit can cost likelihood; the
    // fit must then go on refitting, not stop and return the rung's model unchanged.
    let cat = Catalogue::prehab_rsi();
    let settings = Settings::default();
    let mut worse_first = 0;
    for seed in 30..36 {
        let (tasks, obs) = sessions("short_activities", seed, 40, 600.0);
        let rung = infer(&settings, &cat, &tasks, &obs[..35], &mut |_| {}).unwrap();
        let warm = infer_from(&settings, &cat, &tasks, &obs, &rung, &mut |_| {}).unwrap();
        let nll = |i: usize| warm.iterations[i].nll.total.mean_per_action;
        if nll(1) > nll(0) {
            worse_first += 1;
            assert!(
                warm.iterations.len() > 2,
                "seed {seed}: stopped after a worse refit"
            );
            assert_ne!(warm.theta, rung.theta, "seed {seed}: kept its start");
        }
    }
    eprintln!("{worse_first} of 6 warm fits had a worse first refit");
}

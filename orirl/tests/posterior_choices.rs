//! A fit hands the Laplace posterior the data its kept round computed
//! (`infer_keeping_choices`, `laplace::ModelChoices`): ψ of every kind at every observed state
//! under the model's continuations. The posterior then plans none of those states, and it is the
//! posterior planned afresh bit for bit, for a cold fit, a nightly warm fit and with an advice set
//! without sessions added (as the server judges one). Data of another model, or of other
//! observations, are not used.
mod common;

use common::sessions;
use orirl::catalogue::Catalogue;
use orirl::features::Group;
use orirl::inference::{
    Estimator, InferenceResult, Observation, Settings, StartPoint, infer_keeping_choices,
};
use orirl::laplace::{ModelChoices, Posterior, method};
use orirl::task::Task;

/// Every figure a report reads of the two posteriors, compared exactly.
fn assert_same(a: &Posterior, b: &Posterior, estimator: Estimator, what: &str) {
    let m = method(estimator);
    let (ua, ub) = (a.uncertainty(m).unwrap(), b.uncertainty(m).unwrap());
    assert_eq!(ua, ub, "{what}: uncertainty");
    assert_eq!(a.mode(), b.mode(), "{what}: mode");
    assert_eq!(a.newton_hessians(), b.newton_hessians(), "{what}");
    assert_eq!(a.newton_gradients(), b.newton_gradients(), "{what}");
}

fn fit(
    settings: &Settings,
    tasks: &[Task],
    obs: &[Observation],
    from: Option<&InferenceResult>,
) -> (InferenceResult, Option<ModelChoices>) {
    let cat = Catalogue::prehab_rsi();
    let from = from.map(StartPoint::from);
    infer_keeping_choices(settings, &cat, tasks, obs, from.as_ref(), &mut |_| {}).unwrap()
}

#[test]
fn the_fits_own_data_give_the_posterior_planned_afresh_bit_for_bit() {
    let cat = Catalogue::prehab_rsi();
    let settings = Settings::default();
    for (preset, seed, n) in [("back_lover", 5, 19), ("short_activities", 21, 25)] {
        let (mut tasks, obs) = sessions(preset, seed, n, 600.0);
        let (previous, _) = fit(&settings, &tasks, &obs[..n - 1], None);
        let (cold, cold_choices) = fit(&settings, &tasks, &obs, None);
        let (warm, warm_choices) = fit(&settings, &tasks, &obs, Some(&previous));
        // An advice set no session used joins the posterior after the fit's tasks.
        let fitted = tasks.clone();
        tasks.push(Task::new("untried", vec![Group::Neck], 600.0));
        for (name, model, choices) in [
            ("cold", &cold, cold_choices),
            ("nightly", &warm, warm_choices),
        ] {
            let choices = choices.unwrap_or_else(|| panic!("{preset} {name}: no data kept"));
            for ts in [&fitted, &tasks] {
                let what = format!("{preset} {name}, {} tasks", ts.len());
                let fresh = Posterior::of_result(&settings, &cat, ts, &obs, model).unwrap();
                assert!(fresh.planned_choices());
                let (_, again) = fit(
                    &settings,
                    &fitted,
                    &obs,
                    (name == "nightly").then_some(&previous),
                );
                let handed =
                    Posterior::of_result_from(&settings, &cat, ts, &obs, model, None, again)
                        .unwrap();
                assert!(!handed.planned_choices(), "{what}: the data were not used");
                assert_same(&fresh, &handed, model.estimator, &what);
            }
            // Nor for other observations (two sessions of different tasks swapped).
            let (_, again) = fit(
                &settings,
                &fitted,
                &obs,
                (name == "nightly").then_some(&previous),
            );
            let mut swapped = obs.clone();
            swapped.swap(n - 1, n - 2);
            let p =
                Posterior::of_result_from(&settings, &cat, &fitted, &swapped, model, None, again)
                    .unwrap();
            assert!(
                p.planned_choices(),
                "{preset} {name}: data of other observations used"
            );
            // The data of another model (the other fit's) are not used for this one.
            let other = if name == "cold" { &warm } else { &cold };
            assert_ne!(other.theta, model.theta);
            let fresh = Posterior::of_result(&settings, &cat, &fitted, &obs, other).unwrap();
            let p = Posterior::of_result_from(
                &settings,
                &cat,
                &fitted,
                &obs,
                other,
                None,
                Some(choices),
            )
            .unwrap();
            assert!(
                p.planned_choices(),
                "{preset} {name}: another model's data were used"
            );
            assert_same(
                &fresh,
                &p,
                other.estimator,
                &format!("{preset} {name} for another model"),
            );
        }
    }
}

#[test]
fn max_margin_and_a_capped_last_round_keep_no_data() {
    let (tasks, obs) = sessions("back_lover", 5, 13, 600.0);
    let mm = Settings::builder()
        .estimator(Estimator::MaxMargin)
        .build()
        .unwrap();
    assert!(fit(&mm, &tasks, &obs, None).1.is_none());
    // One likelihood round only: its model is the myopic fit's, planned but never refitted.
    let one = Settings::builder()
        .likelihood_iterations(1)
        .build()
        .unwrap();
    let (r, choices) = fit(&one, &tasks, &obs, None);
    assert_eq!(r.estimator, Estimator::Likelihood);
    assert!(choices.is_none());
}

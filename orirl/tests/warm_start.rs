//! Warm starts (`infer_from`): a fit after one more session that starts from the patient's
//! previous model predicts held-out sessions as well as a cold fit (within 0.005 nats per
//! choice) on a month of sessions (40, ~520 choices, six tasks); one from a deliberately wrong
//! start (another patient's model, which by itself predicts measurably worse, so the comparison
//! can fail) predicts no worse than the cold fit. Max-margin starts cold (see `inference::warm`).
//! The Laplace posterior of the nightly model, its mode searched from the previous version's
//! mode, is the posterior searched from the model, in fewer Newton steps.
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

/// A nightly fit (one session on top of 40, from the previous model) stops, from its second
/// refit on, at the first round whose gain on the best training NLL is below re-planning's noise
/// (0.005 nats per choice): seen from its rounds' records, every earlier round from the second
/// refit on gained at least that, and on some patient the last round gained less than that but
/// more than the 0.001 that settles a cold fit (where the rounds would have gone on without the
/// noise rule).
#[test]
fn a_nightly_fit_settles_when_its_gains_are_re_planning_noise() {
    let cat = Catalogue::prehab_rsi();
    let settings = Settings::default();
    let mut stopped_by_noise = 0;
    for seed in 31..41 {
        let (tasks, obs) = sessions("short_activities", seed, 41, 600.0);
        let previous = infer(&settings, &cat, &tasks, &obs[..40], &mut |_| {}).unwrap();
        let warm = infer_from(&settings, &cat, &tasks, &obs, &previous, &mut |_| {}).unwrap();
        let sums: Vec<f64> = warm.iterations.iter().map(|i| i.nll.total.sum).collect();
        let actions = warm.iterations[0].nll.total.actions as f64;
        let mut best = sums[0];
        for (r, &v) in sums.iter().enumerate().skip(1) {
            let gain = best - v;
            best = best.min(v);
            let last = r + 1 == sums.len();
            if r >= 2 && !last {
                assert!(gain >= 0.005 * actions, "seed {seed} round {r}: {sums:?}");
            }
            if r >= 2 && last && sums.len() < settings.likelihood_iterations + 1 {
                assert!(gain < 0.005 * actions, "seed {seed}: {sums:?}");
                if gain >= 0.001 * actions {
                    stopped_by_noise += 1;
                }
            }
        }
        eprintln!("seed {seed}: {sums:.2?} over {actions} choices");
    }
    assert!(stopped_by_noise > 0, "no fit settled on noise");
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

/// The nightly job's posterior, its mode searched from the previous version's posterior mode,
/// is the one searched from the model: every reported interval's centre and standard deviation
/// within a thousandth of the standard deviation (both are Newton's answers within its
/// tolerance, which leaves the mode some freedom along directions the choices barely reveal;
/// reports show two digits); and it took less work (over three patients, fewer Hessians and
/// fewer gradient evaluations). Also a mode of other advice sets (or nonsense) falls back to
/// the model's values.
#[test]
fn the_posterior_searched_from_the_previous_mode_is_the_same_posterior_in_fewer_steps() {
    use orirl::laplace::{Posterior, method};
    let cat = Catalogue::prehab_rsi();
    let settings = Settings::default();
    let (mut saved_hessians, mut saved_gradients) = (0, 0i64);
    for (i, preset) in ["back_lover", "variety_seeker", "neck_fan"]
        .iter()
        .enumerate()
    {
        let (tasks, obs) = sessions(preset, 70 + i as u64, 31, 600.0);
        let previous = infer(&settings, &cat, &tasks, &obs[..30], &mut |_| {}).unwrap();
        let before = Posterior::of_result(&settings, &cat, &tasks, &obs[..30], &previous).unwrap();
        let model = infer_from(&settings, &cat, &tasks, &obs, &previous, &mut |_| {}).unwrap();
        let cold = Posterior::of_result(&settings, &cat, &tasks, &obs, &model).unwrap();
        let mode = before.mode();
        let warm =
            Posterior::of_result_from(&settings, &cat, &tasks, &obs, &model, Some(&mode), None)
                .unwrap();
        let m = method(model.estimator);
        let (a, b) = (cold.uncertainty(m).unwrap(), warm.uncertainty(m).unwrap());
        let worst =
            |f: &dyn Fn(&orirl::uncertainty::Interval, &orirl::uncertainty::Interval) -> f64| {
                a.contrasts
                    .iter()
                    .chain(&a.k)
                    .zip(b.contrasts.iter().chain(&b.k))
                    .map(|(x, y)| f(x, y))
                    .fold(0.0, f64::max)
            };
        println!(
            "{preset}: centres within {:.1e} sd, sds within {:.1e} of themselves",
            worst(&|x, y| (x.centre - y.centre).abs() / x.sd),
            worst(&|x, y| (x.sd - y.sd).abs() / x.sd)
        );
        for (x, y) in a
            .contrasts
            .iter()
            .chain(&a.k)
            .zip(b.contrasts.iter().chain(&b.k))
        {
            assert_eq!(x.key, y.key);
            assert_eq!(x.estimate, y.estimate);
            assert!(
                (x.centre - y.centre).abs() <= 1e-3 * x.sd,
                "{preset} {}: centre {} vs {} (sd {})",
                x.key,
                x.centre,
                y.centre,
                x.sd
            );
            assert!(
                (x.sd - y.sd).abs() <= 1e-3 * x.sd,
                "{preset} {}: sd {} vs {}",
                x.key,
                x.sd,
                y.sd
            );
        }
        println!(
            "{preset}: {} Hessians and {} gradients from the model, {} and {} from the previous mode",
            cold.newton_hessians(),
            cold.newton_gradients(),
            warm.newton_hessians(),
            warm.newton_gradients()
        );
        assert!(warm.newton_hessians() <= cold.newton_hessians(), "{preset}");
        saved_hessians += cold.newton_hessians() - warm.newton_hessians();
        saved_gradients += cold.newton_gradients() as i64 - warm.newton_gradients() as i64;
        // A mode that names other advice sets, or is not a mode at all, starts from the model.
        let mut other = mode.clone();
        other.alpha_k = [("elsewhere".to_string(), 3.0)].into();
        let mut nonsense = mode.clone();
        nonsense.alpha_theta = vec![f64::NAN; 3];
        for start in [other, nonsense] {
            let p = Posterior::of_result_from(
                &settings,
                &cat,
                &tasks,
                &obs,
                &model,
                Some(&start),
                None,
            )
            .unwrap();
            let u = p.uncertainty(m).unwrap();
            for (x, y) in a.contrasts.iter().zip(&u.contrasts) {
                assert!(
                    (x.centre - y.centre).abs() <= 1e-3 * x.sd,
                    "{preset} {}",
                    x.key
                );
            }
        }
    }
    // Each Hessian is reused while it still serves (see `newton_reusing_hessians`), so from
    // either start only a few are computed: the previous mode saves some of them, and the steps
    // between them (one gradient each).
    assert!(
        saved_hessians >= 1 && saved_gradients > 0,
        "the previous mode saved {saved_hessians} Hessians and {saved_gradients} gradients over three patients"
    );
}
